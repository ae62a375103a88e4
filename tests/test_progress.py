"""`loopsweep grid`'s whole-run estimate beside the pass bars (cli/grid_cmd.py ``Census``)."""

from loopsweep.cli.grid_cmd import Census


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_no_total_while_the_passes_grow_then_a_geometric_tail():
    clock = Clock()
    c = Census(clock)
    bar = c(100, 0, "pass 0")
    bar.bar.disable = True
    clock.t = 100.0
    c.solved = 100
    assert c.text(100) == "1:40"  # one pass: elapsed only
    c(200, 0, "pass 1")
    assert c.text(0) == "1:40"  # growing: elapsed only
    c(50, 0, "pass 2")  # r = 1/4: 50/3 more solves after this pass
    c.solved = 300
    clock.t = 300.0  # 1 s a solve, pass 2 not started
    assert c.expected_tasks() == 100 + 200 + 50 + 50 / 3
    assert c.text(0) == f"5:00 of ~{(300 + 50 + 50 / 3) // 60:.0f}:{round(300 + 50 + 50 / 3) % 60:02d}"


def test_journaled_tasks_count_as_done_but_not_in_the_rate():
    clock = Clock()
    c = Census(clock)
    c(100, 0, "pass 0")
    c(10, 0, "pass 1")  # r = 0.1: 10/9 more
    c.solved, clock.t = 10, 10.0  # 10 solves in 10 s; the other 100 tasks came from the journal
    total = c.expected_tasks()
    assert total == 110 + 10 / 9
    assert c.text(10) == "0:10 of ~0:11"
