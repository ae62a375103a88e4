"""The progress bar of a command that runs one list of tasks (boundaries, barriers, dynamics):
one tqdm bar on stderr, made by the runner as ``factory(total, initial)``.  tqdm is imported
when a bar starts, so a command's ``--help`` does not load it."""

from __future__ import annotations

from functools import partial


class TaskBar:
    """One tqdm bar over a run's tasks.

    Parameters
    ----------
    total, initial : int
        Tasks in all, and those the journal already holds.
    desc, unit : str
        The bar's label and its unit ("segment", "pair", "flow").
    """

    def __init__(self, total: int, initial: int, desc: str, unit: str):
        from tqdm import tqdm

        self.bar = tqdm(total=total, initial=initial, desc=desc, unit=unit, leave=True, dynamic_ncols=True)

    def update(self, n: int) -> None:
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()


def task_bar(desc: str, unit: str):
    """The runner's progress factory for a bar labelled ``desc`` counting ``unit``s."""
    return partial(TaskBar, desc=desc, unit=unit)
