"""A short soak (benchmarks/soak.py): two random-instant kill -9 trials on a tiny grid, and every
bad input of the soak's table as its own test case.  Black box, like the soak: the installed
`loopsweep` command runs as a subprocess.

The xfail marks name the item of issue #10 that each failing case waits for; remove a mark when
its fix lands (strict=False, so a fixed case shows as XPASS until then).
"""

import importlib.util
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest

_path = Path(__file__).resolve().parents[1] / "benchmarks" / "soak.py"
_spec = importlib.util.spec_from_file_location("loopsweep_soak", _path)
soak = importlib.util.module_from_spec(_spec)
sys.modules["loopsweep_soak"] = soak  # dataclasses look the module up by name
_spec.loader.exec_module(soak)

# Bad inputs that fail today, with the issue #10 item whose fix they wait for.
FAILING: dict[str, str] = {}  # bad inputs that still fail, by name -> the issue item they wait for

# A bad input is refused as soon as the command has started (its imports: ~1 s on a quiet
# machine, 2.5-5 s on a loaded one).  The time-out is a hang detector, not a speed test: a
# multiple of the start-up measured on this machine now, and never below the floor.
CASE_TIMEOUT_FLOOR = 10.0  # s
CASE_TIMEOUT_STARTUPS = 10  # start-ups a refused input may take before it counts as "hung"
# bad inputs refused after each command's full start-up (its modules imported), no solving
STARTUP_PROBES = (("solve", "--alpha", "64", "--C", "2"), ("grid", "alpha", "alpha"), ("plot", "no-such.parquet"))


def case_timeout(startup_s: float) -> float:
    """The time-out of one bad-input case, from the measured start-up of the command."""
    return max(CASE_TIMEOUT_FLOOR, CASE_TIMEOUT_STARTUPS * startup_s)


@pytest.fixture(scope="module")
def startup_s(tmp_path_factory):
    """The slowest wall time of a few refused inputs, run as processes (the start-up alone)."""
    cwd = tmp_path_factory.mktemp("startup")
    worst = 0.0
    for args in STARTUP_PROBES:
        t0 = time.monotonic()
        p = subprocess.run([sys.executable, "-m", "loopsweep", *args], cwd=cwd, capture_output=True, timeout=600)
        assert p.returncode == 2, p.stderr
        worst = max(worst, time.monotonic() - t0)
    return worst


def test_the_case_timeout_scales_with_the_start_up_and_has_a_floor():
    assert case_timeout(0.2) == CASE_TIMEOUT_FLOOR
    assert case_timeout(4.8) == pytest.approx(48.0)


@pytest.fixture(scope="module")
def bench(tmp_path_factory, startup_s):
    """The tiny grid's reference run (also the bad inputs' store), the fixtures, and every bad input's outcome."""
    root = tmp_path_factory.mktemp("soak")
    (root / "tiny.toml").write_text(soak.TINY_GRID)
    s = soak.Soak(str(root / "tiny.toml"), 2, root / "crash", grace=2.0)  # a group kill leaves nothing to wait for
    s.reference()
    fx = root / "fixtures"
    soak.make_fixtures(fx, store=s.ref_path)
    results = soak.bad_inputs(
        fx, root / "bad", log=lambda _: None, workers=os.cpu_count() or 2, timeout=case_timeout(startup_s)
    )
    return s, {r["name"]: r for r in results}


@pytest.fixture(scope="module")
def kills(bench):
    """Two kill -9 trials of the whole process group at random instants, each resumed."""
    rng = random.Random(1)
    return [bench[0].random_kill(rng) for _ in range(2)]


def test_random_kills_resume_to_the_reference_census(bench, kills):
    assert len(bench[0].ref) > 0
    for r in kills:
        assert r["resume_exit"] == 0, r["why"]
        assert r["identical"] and r["lost"] == 0 and r["dup"] == 0, r["why"]
        assert r["temps"] == [] and r["orphans"] == [], r["why"]


def test_random_kills_leave_nothing_in_shared_memory(kills):
    assert [r["shm"] for r in kills] == [[], []]
    # loky semaphores of a killed group (its tracker dies with it) are reclaimed by the resume
    assert [r["sems"] for r in kills] == [[], []] and [r["dask"] for r in kills] == [[], []]


def test_journal_corruptions_are_refused_or_recomputed_never_a_different_census(bench):
    """Random bit flips and value edits of journal parts (the results file removed, so the
    journal is replayed) and of the results file: exit 2 in one line, or the reference census."""
    rng = random.Random(7)
    res = [soak.corruption_trial(bench[0], rng) for _ in range(6)]
    assert [r["outcome"] for r in res if r["outcome"] not in ("refused", "same census")] == [], res
    assert any(r["target"].startswith(soak.STORE + ".journal") for r in res)  # parts were hit, not only the file


def test_a_corruption_trial_sees_a_silently_different_census(bench, tmp_path):
    """The check can fail: a census compared with itself minus one row is not the reference."""
    ref = bench[0].ref
    assert not soak.compare(ref, ref.iloc[1:].reset_index(drop=True))["identical"]
    assert soak.compare(ref, ref.copy())["identical"]


def _param(case):
    item = FAILING.get(case.name)
    marks = [pytest.mark.xfail(strict=False, reason=f"issue #10 item {item}")] if item else []
    return pytest.param(case.name, id=case.name, marks=marks)


def test_the_table_has_distinct_bad_inputs_over_every_command_that_reads_input():
    """The original 60-odd over five commands, and issue 24's: caps (grid --jobs, boundaries
    --steps and --jobs, a grid file's axis COUNT), inputs read as something else (--scheduler '',
    solve --save '', a coefficient of 1e300) and bad results files for all six readers (so info,
    boundaries and export join the commands)."""
    names = [c.name for c in soak.CASES]
    assert len(set(names)) == len(names) >= 60 + 38
    assert {c.argv[0] for c in soak.CASES} == {"solve", "grid", "plot", "show", "flow", "info", "boundaries", "export"}
    assert {c.item for c in soak.CASES} >= {"#24.5", "#24.6", "#24.7"}
    assert set(FAILING) <= set(names)


@pytest.mark.parametrize("name", [_param(c) for c in soak.CASES])
def test_bad_input_gets_one_line_and_exit_2_and_alters_nothing(bench, name):
    r = bench[1][name]
    assert r["class"] in ("clean", "recovered"), f"{r['class']} (exit {r['exit']}): {r['line']}"
    assert r["altered"] == []
