"""What the process pools leave on disk, owned by the run that made it and reclaimed by a later one.

loky names its POSIX semaphores ``/dev/shm/sem.loky-<pid>-<random>`` after the process that
created them, and its resource tracker unlinks them when that process ends — unless the tracker
dies with it (``kill -9`` of the whole process group), when they stay for good.  dask's
``LocalCluster`` keeps its lock files and worker folders in a ``dask-scratch-space`` folder of
its ``local_directory``; by default that folder is shared by every run under ``$TMPDIR``
(a predictable path another user can plant a link at) and is never emptied.

Here: each dask run gets a private folder ``$TMPDIR/loopsweep-dask-<pid>-<random>``
(``tempfile.mkdtemp``: created by this user alone, mode 0700, no link followed) removed when the
run ends; and every run, before it starts a pool, removes the loky semaphores and the
loopsweep dask folders whose creating process is gone (``reclaim``), so what a killed run
left is reclaimed by the next one.  A name whose pid is alive is never touched (pid reuse can
only keep a leftover longer, never remove a live run's).
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

SHM = Path("/dev/shm")
LOKY_SEMAPHORE = re.compile(r"^sem\.loky-(\d+)-[A-Za-z0-9_]+$")
DASK_PREFIX = "loopsweep-dask-"
DASK_FOLDER = re.compile(rf"^{DASK_PREFIX}(\d+)-[A-Za-z0-9_]+$")


def _alive(pid: int) -> bool:
    """True if a process ``pid`` exists (ours or another user's)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def _dead_owner(name: str, pattern: re.Pattern) -> bool:
    m = pattern.match(name)
    return bool(m) and not _alive(int(m.group(1)))


def reclaim_semaphores(shm: Path = SHM) -> list[str]:
    """Unlink the loky semaphores of processes that are gone.

    Parameters
    ----------
    shm : Path
        Where named semaphores live (Linux: /dev/shm).

    Returns
    -------
    list of str
        The names removed.
    """
    removed = []
    try:
        names = os.listdir(shm)
    except OSError:  # no /dev/shm (not Linux): loky's semaphores live elsewhere
        return removed
    for name in names:
        if _dead_owner(name, LOKY_SEMAPHORE):
            try:
                os.unlink(shm / name)  # a link itself, never its target
                removed.append(name)
            except OSError:  # another user's, or removed meanwhile
                pass
    return removed


def reclaim_dask_folders(tmp: str | None = None) -> list[str]:
    """Remove the private dask folders (``dask_folder``) of runs whose process is gone.

    Parameters
    ----------
    tmp : str, optional
        The temporary folder (default ``tempfile.gettempdir()``).

    Returns
    -------
    list of str
        The folder names removed.
    """
    tmp = tmp or tempfile.gettempdir()
    removed = []
    try:
        names = os.listdir(tmp)
    except OSError:
        return removed
    for name in names:
        path = os.path.join(tmp, name)
        # a real folder of this user only: a link or another user's folder is left alone
        if not _dead_owner(name, DASK_FOLDER) or os.path.islink(path) or not os.path.isdir(path):
            continue
        try:
            if os.stat(path, follow_symlinks=False).st_uid != os.getuid():
                continue
        except OSError:
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(name)
    return removed


def reclaim() -> list[str]:
    """What killed runs left: their loky semaphores and dask folders (see the module docstring).

    Returns
    -------
    list of str
        The names removed (semaphores, then folders).
    """
    return reclaim_semaphores() + reclaim_dask_folders()


def dask_folder() -> str:
    """A new private folder for one dask run's scratch space (``tempfile.mkdtemp``: mode 0700,
    created exclusively), named after this process so a later run can reclaim it.

    Returns
    -------
    str
    """
    return tempfile.mkdtemp(prefix=f"{DASK_PREFIX}{os.getpid()}-")


def quiet_resource_tracker() -> None:
    """Keep loky's resource tracker from printing its 'leaked semaphore objects' warnings when the
    main process is killed alone: the tracker unlinks them anyway (and ``reclaim`` does if the
    tracker dies too), so they tell the user nothing.  The tracker is a child process started
    with the pool: it inherits this filter through PYTHONWARNINGS (message prefix
    'resource_tracker', category UserWarning).

    Returns
    -------
    None
        ``os.environ["PYTHONWARNINGS"]`` holds the rule once.
    """
    rule = "ignore:resource_tracker:UserWarning"
    have = os.environ.get("PYTHONWARNINGS", "")
    if rule not in have.split(","):
        os.environ["PYTHONWARNINGS"] = f"{have},{rule}" if have else rule
