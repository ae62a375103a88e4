"""The journaled runner every run shares: the sweep's passes (``sweep.engine``), and the side
files' runs — boundaries, barriers, dynamics (``run_journalled``).

Every task is a dict with a ``key``, the content hash of what it computes; a task's rows carry
it as ``task_key``.  The rule of a resumed run is one: the tasks whose key the journal holds
are replayed from it (``replay``), the rest run on the executor batch by batch, and every
finished batch is journaled before anything else sees it (``run_batches``), so a run killed at
any instant loses at most the batches in flight.  Where the tasks run (serial, loky, dask) is
the executor's business (``sweep.executors``); the lock, the journal's parts and the
configuration record beside the output are ``sweep.io.journal``'s.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

from .executors import ChunkFn, Executor, SerialExecutor, batches
from .io.journal import Lock, Parts, hash_config, held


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


def run_journalled(
    out: Path,
    tasks: list[dict],
    settings: dict,
    parts: Parts,
    config: dict,
    stored: dict | None,
    fn: ChunkFn,
    columns: Sequence[str],
    write: Callable[[list[dict]], None],
    executor: Executor | None = None,
    progress: Callable[[int, int], object] | None = None,
    most: int = 4,
) -> tuple[int, int]:
    """A side file's run (boundaries, barriers, dynamics): every task to its rows, journaled,
    resumable, and the file written from them while OUT's lock is held.

    Under ``Lock(out)`` and the journal ``parts`` (configuration ``config``, its record
    ``stored`` as read beside OUT): the journaled tasks are replayed (``replay``), the rest run
    on ``executor`` (default serial; entered here) batch by batch (``run_batches``), each new
    row kept to ``columns``; then ``write(rows)`` gets every task's rows in task order.

    Parameters
    ----------
    out : Path
    tasks : list of dict
    settings : dict
        Every task's second argument to ``fn``.
    parts : journal.Parts
    config : dict
    stored : dict or None
    fn : callable
        The picklable batch runner, ``fn(chunk, settings)`` → rows with their ``task_key``.
    columns : sequence of str
    write : callable
        ``write(rows)``: writes the file (called once, under the lock).
    executor : Executor, optional
    progress : callable, optional
        ``progress(total, initial)`` → an object with ``update(n)`` and ``close()`` (n: tasks).
    most : int
        The largest batch.

    Returns
    -------
    (int, int)
        Tasks reused from the journal, tasks run.
    """
    keys = [t["key"] for t in tasks]
    solved = 0
    with held(Lock(out), parts, config, hash_config(config), stored) as journal:
        known, todo = replay(tasks, journal)
        done = {t["key"]: journal.rows(t["key"]) for t in known}
        reused = len(done)
        ex = executor if executor is not None else SerialExecutor()
        bar = progress(len(tasks), reused) if progress is not None else None
        try:
            with ex:
                for rows in run_batches(ex, todo, settings, journal=parts.append, fn=fn, most=most):
                    got: dict[str, list[dict]] = {}
                    for r in rows:
                        got.setdefault(r["task_key"], []).append({c: r.get(c) for c in columns})
                    done.update(got)
                    solved += len(got)
                    if bar is not None:
                        bar.update(len(got))
        finally:
            if bar is not None:
                bar.close()
        write([r for k in keys for r in done[k]])
    return reused, solved
