"""Atomic file writes: a temporary file in the same folder, fsync, then os.replace.

A reader (or a run killed at any instant) sees either the old file or the new one, never
a torn one.  The temporary file of ``NAME`` is ``.tmp-NAME-XXXXXXXX<suffix>``: the leading
dot hides it from pyarrow's dataset discovery (and the journal reader), and the target's
name in it lets ``clean_temporaries`` remove the leftovers of one store without touching
another writer's files in the same folder.  The finished file gets the mode an ordinary
``open()`` would give it (0o666 minus the umask), not mkstemp's 0600.
"""

from __future__ import annotations

import os
import re
import tempfile
import threading
from pathlib import Path

import pyarrow.parquet as pq

# the umask is read by setting and restoring it (there is no getter); the sweep writes from two
# threads (a pass's journal merge runs beside the next pass, sweep.engine), and two interleaved
# set/restore pairs would return 0o077 or leave it set for the whole process
_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process umask (read by setting and restoring it under a lock: there is no getter).

    Returns
    -------
    int
        The umask bits, e.g. 0o022.
    """
    with _UMASK_LOCK:
        mask = os.umask(0o077)
        os.umask(mask)
    return mask


def _replace_with(path: Path, write) -> None:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".tmp-{path.name}-", suffix=path.suffix, dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~current_umask())  # honour the umask, as open() would
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : str or Path
        The file to create or replace; its folder must exist.
    data : bytes
        The whole new content.
    """
    _replace_with(Path(path), lambda f: f.write(data))


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    Parameters
    ----------
    path : str or Path
        The file to create or replace; its folder must exist.
    text : str
        The whole new content.
    """
    write_bytes(path, text.encode("utf-8"))


def write_table(path: str | Path, table) -> None:
    """Write a pyarrow Table to ``path`` as Parquet, atomically.

    Parameters
    ----------
    path : str or Path
        The file to create or replace; its folder must exist.
    table : pyarrow.Table
        The table, schema metadata included.
    """
    _replace_with(Path(path), lambda f: pq.write_table(table, f))


def temporaries(folder: str | Path, target: str | None = None) -> list[Path]:
    """The temporary files of unfinished atomic writes in ``folder``.

    Parameters
    ----------
    folder : str or Path
        The folder to look in (not recursive).
    target : str, optional
        Only those of the file of this name (``.tmp-TARGET-XXXXXXXX<suffix>``); default all
        ``.tmp-*`` files.

    Returns
    -------
    list of Path
        The files, sorted.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    if target is None:
        return sorted(folder.glob(".tmp-*"))
    # mkstemp's random part is 8 characters of [a-z0-9_], never "-": a store named
    # "r.parquet" does not claim the temporaries of "r.parquet-old.parquet"
    pat = re.compile(r"\.tmp-" + re.escape(target) + r"-[a-z0-9_]{8}" + re.escape(Path(target).suffix) + r"\Z")
    return sorted(p for p in folder.glob(".tmp-*") if pat.match(p.name))


def clean_temporaries(folder: str | Path, target: str | None = None) -> int:
    """Remove the temporary files a killed writer left in ``folder``.

    Call it only while holding whatever lock guards the target: a live writer's temporary
    file would go too.

    Parameters
    ----------
    folder : str or Path
        The folder to clean (not recursive).
    target : str, optional
        Only the temporaries of the file of this name (see ``temporaries``).

    Returns
    -------
    int
        How many files were removed.
    """
    n = 0
    for t in temporaries(folder, target):
        try:
            t.unlink()
            n += 1
        except OSError:
            pass
    return n
