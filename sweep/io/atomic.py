"""Atomic file writes: a temporary file in the same folder, fsync, then os.replace.

A reader (or a run killed at any instant) sees either the old file or the new one, never
a torn one.  Temporary names start with ".tmp-", which pyarrow's dataset discovery and the
journal reader skip, and which ``clean_temporaries`` removes.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pyarrow.parquet as pq


def _replace_with(path: Path, write) -> None:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=path.suffix, dir=path.parent)
    try:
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


def clean_temporaries(folder: str | Path) -> int:
    """Remove the ".tmp-*" files a killed writer left in ``folder``.

    Parameters
    ----------
    folder : str or Path
        The folder to clean (not recursive).

    Returns
    -------
    int
        How many files were removed.
    """
    n = 0
    for t in Path(folder).glob(".tmp-*"):
        try:
            t.unlink()
            n += 1
        except OSError:
            pass
    return n
