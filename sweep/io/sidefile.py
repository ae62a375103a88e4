"""The files a command writes beside a results store — boundaries, barriers, dynamics — share one
shape: a table of one schema, its provenance under ``store.META_KEY`` with a ``kind`` and a
``format``, the content checksum of ``journal.with_checksum``, written atomically; and a journal
of parts holding exactly the journal schema.  Here once, each file's module naming its schema,
kind and words."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ...errors import StoreError
from .atomic import write_table
from .journal import verify_checksum, with_checksum
from .store import META_KEY

# the ``kind`` in the provenance of a side file whose reader lives above sweep/io (sweep.dynamics):
# named here so that ``sniff`` can tell the file apart without importing the numerics
DYNAMICS_KIND = "dynamics"


def write_rows(path: str | Path, rows: list[dict], schema: pa.Schema, meta: dict, kind: str, fmt: int) -> None:
    """Write ``rows`` (missing fields null) atomically as a file of ``schema``, with ``meta`` and
    its ``kind`` and ``format`` as provenance and the content checksum.

    Parameters
    ----------
    path : str or Path
    rows : list of dict
    schema : pyarrow.Schema
    meta : dict
    kind : str
    fmt : int
    """
    table = pa.Table.from_pylist([{c: r.get(c) for c in schema.names} for r in rows], schema=schema)
    md = {META_KEY: json.dumps({**meta, "kind": kind, "format": fmt}, sort_keys=True).encode()}
    write_table(Path(path), with_checksum(table.replace_schema_metadata(md)))


def read_checked(path: Path, what: str) -> pa.Table:
    """The table of ``path``, its checksum verified (``what`` names the file in a refusal).

    Returns
    -------
    pyarrow.Table

    Raises
    ------
    StoreError
        Unreadable, or its content changed since it was written.
    """
    try:
        return verify_checksum(path, pq.read_table(path), what)
    except (pa.ArrowInvalid, OSError) as e:
        raise StoreError(f"{path}: unreadable, damaged ({str(e).splitlines()[0][:120]})") from None


def part_reader(schema: pa.Schema):
    """The reader of a journal part that must hold exactly ``schema``'s columns (``journal.Parts``).

    Returns
    -------
    callable
        ``read(part)`` → the part's table cast to ``schema``; a StoreError naming it otherwise.
    """

    def read(part: Path) -> pa.Table:
        try:
            table = verify_checksum(part, pq.read_table(part))
            if table.schema.names != schema.names:
                raise ValueError
            return table.cast(schema)
        except StoreError:
            raise
        except (pa.ArrowInvalid, OSError, ValueError):
            raise StoreError(f"{part}: corrupt or foreign journal part; delete it and rerun") from None

    return read
