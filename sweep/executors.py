"""Where task batches run: behind one protocol, so a new back end is one class in this file.

    SerialExecutor   in this process, one batch after another
    LokyExecutor     joblib's loky process pool

Workers inherit the parent's environment, where the CLI has pinned BLAS to one thread
(OPENBLAS_NUM_THREADS=1 etc.) before numpy loaded; loky additionally caps inner thread
pools at cpu_count // n_jobs.  Batches come back as they finish (unordered); the engine
merges them in a fixed order, so scheduling never changes a result.

A new executor (say dask.distributed) is a class with ``jobs``, ``__enter__``/``__exit__``
and ``map`` here, and one entry in ``EXECUTORS``.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
import time
import warnings
from collections.abc import Iterator
from typing import Protocol

from ..errors import RunError
from .tasks import run_chunk

# how often a loky worker checks that the process that started it is still alive
PARENT_POLL_S = 0.5
_watchdog: threading.Thread | None = None  # per worker process: started by its initializer


class Executor(Protocol):
    """Runs batches of tasks; a context manager that owns its workers.

    Attributes
    ----------
    jobs : int
        How many batches run at once (the engine sizes its batches by it).
    """

    jobs: int

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc) -> bool: ...

    def map(self, chunks: list[list[dict]], settings: dict) -> Iterator[list[dict]]:
        """Run every chunk through ``sweep.tasks.run_chunk``.

        Parameters
        ----------
        chunks : list of list of dict
            Batches of task dicts (see ``sweep.tasks``).
        settings : dict
            Solver settings shared by every task.

        Returns
        -------
        iterator of list of dict
            One list of attempt rows per chunk, in the order the chunks finish.
        """
        ...


class SerialExecutor:
    """Every batch in this process, in order.

    Parameters
    ----------
    jobs : int
        Ignored (always 1); accepted so that every executor is made the same way.
    """

    def __init__(self, jobs: int = 1):
        self.jobs = 1

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc) -> bool:
        return False

    def map(self, chunks: list[list[dict]], settings: dict) -> Iterator[list[dict]]:
        """See ``Executor.map``."""
        for c in chunks:
            yield run_chunk(c, settings)


class LokyExecutor:
    """Batches on a joblib loky pool of ``jobs`` worker processes, results as they finish.

    Parameters
    ----------
    jobs : int
        Worker processes (at least 1).
    """

    def __init__(self, jobs: int = 2):
        self.jobs = max(1, int(jobs))
        self._par = None

    def __enter__(self) -> LokyExecutor:
        # joblib is imported here, not at the top: a serial run (and every command but
        # `grid -j N`) never pays for it (≈0.1 s)
        from joblib import Parallel
        from joblib.parallel import LokyBackend

        # max_nbytes=None: no array is ever memory-mapped (batches are a few kB), and an explicit
        # temp_folder keeps joblib from creating its memmapping folder in /dev/shm up front,
        # which a kill -9 of the whole run would leave behind.  Every worker, from its start,
        # ends itself once this process is gone (_watch_parent)
        backend = LokyBackend(initializer=_watch_parent, initargs=(os.getpid(),))
        self._par = Parallel(
            n_jobs=self.jobs,
            backend=backend,
            return_as="generator_unordered",
            batch_size=1,
            pre_dispatch="2*n_jobs",
            max_nbytes=None,
            temp_folder=tempfile.gettempdir(),
        )
        self._par.__enter__()
        return self

    def __exit__(self, *exc) -> bool:
        if self._par is not None:
            self._par.__exit__(*exc)
            self._par = None
        return False

    def map(self, chunks: list[list[dict]], settings: dict) -> Iterator[list[dict]]:
        """See ``Executor.map``."""
        if not chunks:
            return
        from joblib import delayed  # lazy, as above
        from joblib.externals.loky.process_executor import TerminatedWorkerError  # lazy, as above

        gen = None
        try:
            # inside the try: the call itself dispatches the first batches to the workers
            gen = self._par(delayed(run_chunk)(c, settings) for c in chunks)
            # not `yield from`: that would close gen itself, outside the filter below
            for rows in gen:  # noqa: UP028
                yield rows
        except TerminatedWorkerError:
            raise RunError(
                "a worker process died (killed by a signal, e.g. the out-of-memory killer); every batch "
                "finished before it is journalled: rerun the same command to resume"
            ) from None
        finally:
            # closed early (Ctrl-C, SIGTERM, an error): joblib warns that finished or running
            # tasks were dropped; they are not lost (unjournalled work is redone on resume)
            if gen is not None:
                with warnings.catch_warnings(), contextlib.suppress(TerminatedWorkerError):
                    warnings.simplefilter("ignore", UserWarning)
                    gen.close()


def _watch_parent(parent: int) -> None:
    """Loky worker initializer: a daemon thread that ends the worker once ``parent`` is gone.

    A ``kill -9`` of the main process alone would otherwise leave the workers (and, through
    them, loky's resource trackers, which end when their last client does) alive, waiting
    for work that never comes.

    Parameters
    ----------
    parent : int
        The pid of the process that owns the pool.
    """
    global _watchdog
    if _watchdog is None and parent != os.getpid():
        _watchdog = threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True)
        _watchdog.start()


def _exit_with_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(1)  # the parent died: nothing here is worth keeping (results go through it)


EXECUTORS: dict[str, type] = {"serial": SerialExecutor, "loky": LokyExecutor}


def make_executor(name: str = "auto", jobs: int = 1) -> Executor:
    """An executor by name.

    Parameters
    ----------
    name : str
        A key of ``EXECUTORS``, or "auto": serial for one job, loky for more.
    jobs : int
        Batches at once.

    Returns
    -------
    Executor
        Not yet entered (use it as a context manager, or hand it to ``Sweep``).
    """
    if name == "auto":
        name = "serial" if jobs <= 1 else "loky"
    if name not in EXECUTORS:
        raise ValueError(f"unknown executor {name!r}; choose from auto, {', '.join(EXECUTORS)}")
    return EXECUTORS[name](jobs)
