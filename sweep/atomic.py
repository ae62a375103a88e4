"""Atomic file writes: a temporary file in the same folder, fsync, then os.replace.

A reader (or a run killed at any instant) sees either the old file or the new one, never
a torn one.  Temporary names start with ".tmp-", which pyarrow's dataset discovery and the
journal reader skip, and which ``clean_temporaries`` removes.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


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


def write_bytes(path, data: bytes) -> None:
    _replace_with(Path(path), lambda f: f.write(data))


def write_text(path, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def write_table(path, table) -> None:
    """A pyarrow Table to Parquet, atomically."""
    import pyarrow.parquet as pq

    _replace_with(Path(path), lambda f: pq.write_table(table, f))


def clean_temporaries(folder) -> int:
    """Remove ".tmp-*" files left in ``folder`` by a killed writer; returns how many."""
    n = 0
    for t in Path(folder).glob(".tmp-*"):
        try:
            t.unlink()
            n += 1
        except OSError:
            pass
    return n
