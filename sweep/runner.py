"""The journaled runner both runs share: the sweep's passes (``sweep.engine``) and the boundary
location (``sweep.boundaries``).

Every task is a dict with a ``key``, the content hash of what it computes; a task's rows carry
it as ``task_key``.  The rule of a resumed run is one: the tasks whose key the journal holds
are replayed from it (``replay``), the rest run on the executor batch by batch, and every
finished batch is journaled before anything else sees it (``run_batches``), so a run killed at
any instant loses at most the batches in flight.  Where the tasks run (serial, loky, dask) is
the executor's business (``sweep.executors``); the lock, the journal's parts and the
configuration record beside the output are ``sweep.io.journal``'s.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping

from .executors import ChunkFn, Executor, batches


def replay(tasks: list[dict], journal: Mapping) -> tuple[list[dict], list[dict]]:
    """The one resume rule: which tasks the journal answers and which must run.

    Parameters
    ----------
    tasks : list of dict
        This run's tasks (each with its ``key``), in order.
    journal : Mapping
        The journaled rows by task key (``sweep.io.journal.Journal``).

    Returns
    -------
    (list of dict, list of dict)
        The tasks the journal holds, and the tasks to run, each in task order.
    """
    known = [t for t in tasks if t["key"] in journal]
    todo = [t for t in tasks if t["key"] not in journal]
    return known, todo


def run_batches(
    executor: Executor,
    todo: list[dict],
    settings: dict,
    journal: Callable[[list[dict]], None],
    fn: ChunkFn | None = None,
    most: int = 24,
) -> Iterator[list[dict]]:
    """Run tasks on an (entered) executor in batches, journaling each batch as it finishes.

    Parameters
    ----------
    executor : Executor
        Where the batches run; its ``jobs`` sizes them (``sweep.executors.batches``).
    todo : list of dict
        The tasks to run.
    settings : dict
        Shared by every task (``fn``'s second argument).
    journal : callable
        ``journal(rows)`` writes one finished batch's rows (each with its ``task_key``),
        before the rows are yielded.
    fn : callable, optional
        The picklable batch runner, ``fn(chunk, settings)`` → rows (default the executor's
        own, ``sweep.tasks.run_chunk``: the sweep's solves; an executor that runs only those
        needs no ``fn`` argument).
    most : int
        The largest batch.

    Returns
    -------
    iterator of list of dict
        Each finished batch's rows, journaled already, in the order the batches finish.
    """
    chunks = batches(todo, executor.jobs, most=most)
    for rows in executor.map(chunks, settings) if fn is None else executor.map(chunks, settings, fn=fn):
        journal(rows)
        yield rows
