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
from .store import META_KEY, file_meta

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


def read_side(path: str | Path, name: str, kind: str, formats, make: str, columns=()):
    """A side file's table (as pandas) and provenance, everything checked that the file itself can say.

    Refused, in one line each: not a loopsweep file (``store.file_meta``), another ``kind`` (with
    the other file's format named when it has one, and ``make``, how to make this kind), a
    ``format`` not in ``formats``, a content checksum that fails (``read_checked``), any of
    ``columns`` missing.

    Parameters
    ----------
    path : str or Path
    name : str
        The kind in words ("boundaries", "barriers", "dynamics").
    kind : str
        The ``kind`` its provenance must hold.
    formats : collection of int
        The readable formats.
    make : str
        The command that makes one (quoted in a refusal).
    columns : sequence of str
        Columns it must have.

    Returns
    -------
    (pandas.DataFrame, dict)

    Raises
    ------
    StoreError
    """
    path = Path(path)
    meta = file_meta(path, name)
    if meta.get("kind") != kind:
        other = meta.get("format")
        raise StoreError(
            f"{path}: not a loopsweep {name} file"
            + (f" (a {other} file)" if isinstance(other, str) else "")
            + f"; make one with `{make}`"
        )
    if meta.get("format") not in formats:
        raise StoreError(f"{path}: {name} format {meta.get('format')!r} is not supported (expected {max(formats)})")
    table = read_checked(path, f"{name} file")
    missing = [c for c in columns if c not in table.column_names]
    if missing:
        raise StoreError(f"{path}: missing column(s) {', '.join(missing)}")
    return table.to_pandas(), meta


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
