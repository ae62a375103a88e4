"""Where task batches run: behind one protocol, so a new back end is one class in this file.

    SerialExecutor   in this process, one batch after another
    LokyExecutor     joblib's loky process pool
    DaskExecutor     a dask.distributed cluster: a scheduler given by address, or a
                     LocalCluster of ``jobs`` single-threaded worker processes

Loky workers inherit the parent's environment, where the CLI has pinned BLAS to one thread
(OPENBLAS_NUM_THREADS=1 etc.) before numpy loaded; loky additionally caps inner thread
pools at cpu_count // n_jobs.  Dask workers may run anywhere, so each pins its own BLAS
(``pin_blas``) before its first batch.  Batches come back as they finish (unordered); the
engine merges them in a fixed order, so scheduling never changes a result.  Only the driver
(the engine) writes the journal and the store: workers need no shared filesystem.

A new executor is a class with ``jobs``, ``__enter__``/``__exit__`` and ``map`` here, and
one entry in ``EXECUTORS``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import os
import shutil
import tempfile
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from typing import Protocol

from ..errors import ExecutorError, RunError
from . import scratch
from .tasks import run_chunk

BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
# how often a loky worker checks that the process that started it is still alive
PARENT_POLL_S = 0.5
_watchdog: threading.Thread | None = None
# what a worker runs on one batch: (chunk, settings) -> rows
ChunkFn = Callable[[list[dict], dict], list[dict]]  # per worker process: started by its initializer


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

    def map(self, chunks: list[list[dict]], settings: dict, fn: ChunkFn = run_chunk) -> Iterator[list[dict]]:
        """Run every chunk through ``fn`` (default ``sweep.tasks.run_chunk``).

        Parameters
        ----------
        chunks : list of list of dict
            Batches of task dicts (see ``sweep.tasks``).
        settings : dict
            Solver settings shared by every task.
        fn : callable
            ``fn(chunk, settings)`` -> list of dict, a picklable module-level function (the
            boundaries locator passes ``sweep.boundaries.run_chunk``).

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

    def map(self, chunks: list[list[dict]], settings: dict, fn: ChunkFn = run_chunk) -> Iterator[list[dict]]:
        """See ``Executor.map``."""
        for c in chunks:
            yield fn(c, settings)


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
        # what killed runs left (their semaphores), and no tracker warnings if this one is killed
        scratch.reclaim()
        scratch.quiet_resource_tracker()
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
            par, self._par = self._par, None
            try:
                par.__exit__(*exc)
            except Exception as e:
                # a pool caught half-way through its start-up by an interrupt may fail to shut
                # down (see ``map``): the interrupt, not that failure, is what happened — the one
                # being unwound (exc) propagates as it is, one behind the failure is raised
                if isinstance(exc[1], KeyboardInterrupt):
                    return False
                interrupt = _interrupt_behind(e)
                if interrupt is not None:
                    raise interrupt from None
                raise
        return False

    def map(self, chunks: list[list[dict]], settings: dict, fn: ChunkFn = run_chunk) -> Iterator[list[dict]]:
        """See ``Executor.map``."""
        if not chunks:
            return
        from joblib import delayed  # lazy, as above
        from joblib.externals.loky.process_executor import TerminatedWorkerError  # lazy, as above

        gen = None
        try:
            # inside the try: the call itself dispatches the first batches to the workers
            gen = self._par(delayed(fn)(c, settings) for c in chunks)
            # not `yield from`: that would close gen itself, outside the filter below
            for rows in gen:  # noqa: UP028
                yield rows
        except Exception as e:
            # A Ctrl-C or SIGTERM that lands while loky starts its manager thread interrupts
            # Thread.start(); joblib then aborts the pool, whose shutdown joins the thread that
            # never started and raises RuntimeError over the KeyboardInterrupt.  The run was
            # interrupted: re-raise the interrupt (Terminated for SIGTERM) for the CLI to report
            interrupt = _interrupt_behind(e)
            if interrupt is not None:
                raise interrupt from None
            if isinstance(e, TerminatedWorkerError):
                raise RunError(
                    "a worker process died (killed by a signal, e.g. the out-of-memory killer); every "
                    "batch finished before it is journalled: rerun the same command to resume"
                ) from None
            raise
        finally:
            # closed early (Ctrl-C, SIGTERM, an error): joblib warns that finished or running
            # tasks were dropped; they are not lost (unjournalled work is redone on resume)
            if gen is not None:
                with warnings.catch_warnings(), contextlib.suppress(TerminatedWorkerError):
                    warnings.simplefilter("ignore", UserWarning)
                    gen.close()


def _interrupt_behind(e: BaseException) -> KeyboardInterrupt | None:
    """The KeyboardInterrupt (or ``Terminated``) during whose handling ``e`` was raised, if any."""
    seen = e.__context__
    while seen is not None:
        if isinstance(seen, KeyboardInterrupt):
            return seen
        seen = seen.__context__
    return None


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


_PINNED = False  # this process has pinned its BLAS (a dask worker, after its first batch)


def pin_blas() -> bool:
    """Pin the BLAS of this process to one thread (a dask worker's, before it solves).

    Problems of this size (≈200 unknowns) run several times slower with threaded BLAS.  The
    environment variables reach libraries loaded later and child processes; threadpoolctl
    (in the ``cluster`` extra) limits the libraries already loaded — numpy's and scipy's
    are, since this module imports the solver.

    Returns
    -------
    bool
        True if threadpoolctl applied the limit, False if only the environment was set.
    """
    global _PINNED
    for var in BLAS_THREAD_VARS:
        os.environ[var] = "1"
    try:
        # lazy: only dask workers pin at run time (the CLI pins through the environment)
        from threadpoolctl import threadpool_limits
    except ImportError:
        _PINNED = True
        return False
    threadpool_limits(limits=1)
    _PINNED = True
    return True


def run_chunk_pinned(chunk: list[dict], settings: dict, fn: ChunkFn = run_chunk) -> list[dict]:
    """``fn`` (default ``sweep.tasks.run_chunk``) after pinning this process's BLAS once (the dask task).

    Parameters
    ----------
    chunk : list of dict
        Task dicts.
    settings : dict
        Solver settings.
    fn : callable
        The chunk runner.

    Returns
    -------
    list of dict
        One attempt row per task.
    """
    if not _PINNED:
        pin_blas()
    return fn(chunk, settings)


def _distributed():
    """``(Client, LocalCluster)`` of dask.distributed, or a one-line error if it is missing."""
    try:
        # lazy: dask.distributed is optional (the `cluster` extra) and takes ~1 s to import
        from distributed import Client, LocalCluster
    except ImportError:
        raise ExecutorError(
            "--backend dask needs dask.distributed, which is not installed: pip install 'loopsweep[cluster]'"
        ) from None
    return Client, LocalCluster


async def _handshake(address: str, timeout: float) -> None:
    """Open and close one dask comm to ``address`` (its handshake proves a dask peer)."""
    from distributed.comm import connect  # lazy, as above

    comm = await connect(address, timeout=timeout)
    await comm.close()


class DaskExecutor:
    """Batches on a dask.distributed cluster, each submitted as one task, results as they finish.

    With a scheduler address (``scheduler``, else the environment's
    ``DASK_SCHEDULER_ADDRESS``) it connects to that cluster and ``jobs`` becomes the number
    of worker threads there (``jobs`` as given if it has no worker yet); with neither it
    starts a ``distributed.LocalCluster`` of ``jobs`` worker processes, one thread each, and
    stops it on leaving.  Workers must have the same loopsweep installed; they need no shared
    filesystem, since every result comes back to this process, which alone writes.
    ``check()`` fails early (before any file is touched) on what entering would fail on.

    Parameters
    ----------
    jobs : int
        Local worker processes (at least 1); sizes the batches.
    scheduler : str, optional
        A scheduler address such as ``tcp://10.0.0.5:8786``.
    timeout : float
        Seconds to wait for the scheduler before giving up.

    Raises
    ------
    ExecutorError
        On entering: dask.distributed is not installed, or the scheduler cannot be reached.
    """

    def __init__(self, jobs: int = 2, scheduler: str | None = None, timeout: float = 5.0):
        self.jobs = max(1, int(jobs))
        if scheduler is not None and not str(scheduler).strip():  # not a local cluster in disguise
            raise ExecutorError("the dask scheduler address is empty: give one (tcp://HOST:PORT) or None")
        self.scheduler = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
        self.timeout = timeout
        self.client = None
        self._cluster = None
        self._scratch: str | None = None
        self._config = None  # dask.config.set's undo, while the private scratch folder is in use

    def describe(self) -> str:
        """Where the batches run, for a progress line."""
        if self.scheduler:
            return f"dask scheduler {self.scheduler}"
        return f"dask local cluster of {self.jobs} worker(s)"

    def check(self) -> None:
        """Fail before any work: dask.distributed is importable and the scheduler, if one is
        named, answers within ``timeout`` (the connection is closed again).

        Raises
        ------
        ExecutorError
            As on entering.
        """
        _distributed()
        if self.scheduler:
            self._client_at(self.scheduler).close()

    def _client_at(self, address: str):
        """A client of the scheduler at ``address``, after a bare handshake with it: a
        ``Client`` that fails to connect blocks for 2 × timeout more when it is collected."""
        Client, _ = _distributed()
        try:
            asyncio.run(_handshake(address, self.timeout))
        except Exception as e:  # refused, timed out, a malformed address, or no dask peer there
            known = isinstance(e, (OSError, TimeoutError, ValueError)) and str(e)
            msg = str(e).splitlines()[0][:120] if known else "no dask scheduler answers there"
            raise ExecutorError(f"cannot reach the dask scheduler at {address} ({msg})") from None
        return Client(address, timeout=self.timeout, set_as_default=False)

    def __enter__(self) -> DaskExecutor:
        Client, LocalCluster = _distributed()
        try:
            if self.scheduler:
                self.client = self._client_at(self.scheduler)
                threads = sum(self.client.nthreads().values())
                if threads:
                    self.jobs = threads
            else:
                # a private scratch folder (not the shared, predictable $TMPDIR/dask-scratch-space),
                # removed on leaving; what a killed run left is reclaimed first (sweep.scratch)
                scratch.reclaim()
                self._scratch = scratch.dask_folder()
                import dask  # lazy, as distributed; the scheduler's workspace follows this setting

                self._config = dask.config.set({"temporary-directory": self._scratch})
                self._cluster = LocalCluster(
                    n_workers=self.jobs,
                    local_directory=self._scratch,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    # its bare HTTP server on a free local port: the default 8787 may be taken
                    # (a warning), and this cluster serves no one else
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                    silence_logs=logging.ERROR,  # no shutdown chatter ("still alive after 4 s, killing")
                )
                self.client = Client(self._cluster, set_as_default=False)
        except BaseException:
            self._close()
            raise
        return self

    def __exit__(self, *exc) -> bool:
        self._close()
        return False

    def _close(self) -> None:
        client, cluster, folder, config = self.client, self._cluster, self._scratch, self._config
        self.client = self._cluster = self._scratch = self._config = None
        try:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        finally:
            if config is not None:
                config.__exit__(None, None, None)
            if folder is not None:
                shutil.rmtree(folder, ignore_errors=True)

    def map(self, chunks: list[list[dict]], settings: dict, fn: ChunkFn = run_chunk) -> Iterator[list[dict]]:
        """See ``Executor.map``: every chunk submitted at once, yielded as it completes, so a
        slow batch holds back only the end of its own pass."""
        if not chunks:
            return
        from distributed import as_completed  # lazy, as above

        futures = [self.client.submit(run_chunk_pinned, c, settings, fn, pure=False) for c in chunks]
        try:
            for fut in as_completed(futures, loop=self.client.loop):
                yield fut.result()
        finally:
            self.client.cancel([f for f in futures if not f.done()])


def batches(tasks: list[dict], jobs: int, most: int = 24) -> list[list[dict]]:
    """Batches small enough to balance the workers (about four per worker), large enough that
    pool overhead (≈1 ms a batch) stays below ~5 % of the solve time.

    Parameters
    ----------
    tasks : list of dict
        The tasks, in order.
    jobs : int
        Workers.
    most : int
        The largest batch (24 sweep solves; a boundary segment task is many solves, so fewer).

    Returns
    -------
    list of list of dict
        Consecutive slices of ``tasks``.
    """
    if not tasks:
        return []
    size = max(1, min(most, math.ceil(len(tasks) / (4 * max(jobs, 1)))))
    return [tasks[k : k + size] for k in range(0, len(tasks), size)]


EXECUTORS: dict[str, type] = {"serial": SerialExecutor, "loky": LokyExecutor, "dask": DaskExecutor}


def make_executor(name: str = "auto", jobs: int = 1, **options) -> Executor:
    """An executor by name.

    Parameters
    ----------
    name : str
        A key of ``EXECUTORS``, or "auto": serial for one job, loky for more.
    jobs : int
        Batches at once.
    **options
        Passed to the executor's class (``scheduler=`` for dask).

    Returns
    -------
    Executor
        Not yet entered (use it as a context manager, or hand it to ``Sweep``).
    """
    if name == "auto":
        name = "serial" if jobs <= 1 else "loky"
    if name not in EXECUTORS:
        raise ValueError(f"unknown executor {name!r}; choose from auto, {', '.join(EXECUTORS)}")
    return EXECUTORS[name](jobs, **options)
