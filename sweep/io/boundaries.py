"""The boundaries file: phase boundaries and metastability limits located between grid points.

``loopsweep boundaries RESULTS [-o OUT]`` writes OUT (default ``default_output(RESULTS)``:
``aC.parquet`` -> ``aC.boundaries.parquet``) atomically, and journals every finished
segment task in ``OUT.journal/`` (one Parquet part per finished batch, rows carrying their
``task_key``), so that a rerun solves only what the journal lacks.  The Parquet key-value
metadata key ``loopsweep`` holds JSON provenance (``META_KIND``, ``FORMAT``, the results file,
its ``config_hash``, the grid, ``tol``, the versions).  One row per located point; the
columns are ``BOUNDARY_SCHEMA`` (the contract in README, section "loopsweep boundaries").

Read back with pandas, an integer column with nulls (N_b) is float with NaN, a string
column's nulls are None.  For an ``existence_limit`` row the branch is ``a`` (N_a, E_a,
branch_uid_a) whichever end it lives at; ``limited`` names that end ("a": the branch is
the one at (i_a, j_a) and ends on the way to (i_b, j_b); "b": the other way round).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ...errors import StoreError
from .atomic import clean_temporaries, write_table
from .store import META_KEY, file_meta, versions

META_KIND = "boundaries"
FORMAT = 1
READABLE_FORMATS = (1,)
SUFFIX = ".boundaries.parquet"

# row kinds and sources
KINDS = ("crossing", "stability_limit", "existence_limit", "not_found")
SOURCES = ("ground", "metastable")

_F, _I, _S = pa.float64(), pa.int32(), pa.string()
BOUNDARY_SCHEMA = pa.schema(
    [
        ("kind", _S),
        ("source", _S),
        ("axis", _S),
        ("i_a", _I),
        ("j_a", _I),
        ("i_b", _I),
        ("j_b", _I),
        ("x_a", _F),
        ("y_a", _F),
        ("x_b", _F),
        ("y_b", _F),
        ("s", _F),
        ("x", _F),
        ("y", _F),
        ("N_a", _I),
        ("N_b", _I),
        ("E_a", _F),
        ("E_b", _F),
        ("limited", _S),
        ("branch_uid_a", _S),
        ("branch_uid_b", _S),
        ("iterations", _I),
        ("wall_s", _F),
        ("status", _S),
        ("message", _S),
    ]
)
COLUMNS = [f.name for f in BOUNDARY_SCHEMA]
JOURNAL_SCHEMA = pa.schema([("task_key", _S)] + list(BOUNDARY_SCHEMA))


def default_output(results: str | Path) -> Path:
    """The default boundaries file of a results file: ``.parquet`` replaced by ``.boundaries.parquet``.

    Parameters
    ----------
    results : str or Path
        The results file.

    Returns
    -------
    Path
        ``aC.parquet`` -> ``aC.boundaries.parquet``; a name without ``.parquet`` gets the suffix appended.
    """
    p = Path(results)
    if p.name.endswith(".parquet"):
        return p.with_name(p.name[: -len(".parquet")] + SUFFIX)
    return p.with_name(p.name + SUFFIX)


def journal_path(out: str | Path) -> Path:
    """The journal folder of a boundaries file, ``OUT.journal/``.

    Parameters
    ----------
    out : str or Path

    Returns
    -------
    Path
    """
    return Path(str(out) + ".journal")


def make_meta(results: str | Path, config_hash: str, x_axis: str, y_axis: str, xv, yv, tol: float, **extra) -> dict:
    """The provenance of a boundaries file.

    Parameters
    ----------
    results : str or Path
        The results file the boundaries were located from.
    config_hash : str
        That file's ``config_hash``.
    x_axis, y_axis : str
        Its axes.
    xv, yv : sequence of float
        Its axis values.
    tol : float
        The relative tolerance in the segment parameter.
    **extra
        Further JSON-serialisable keys (counts, wall time, metastable, ...).

    Returns
    -------
    dict
    """
    return {
        "kind": META_KIND,
        "format": FORMAT,
        "results": str(results),
        "config_hash": config_hash,
        "x_axis": x_axis,
        "y_axis": y_axis,
        "x_values": [float(v) for v in xv],
        "y_values": [float(v) for v in yv],
        "tol": float(tol),
        "versions": versions(),
        **extra,
    }


def write_boundaries(path: str | Path, rows: list[dict], meta: dict) -> None:
    """Write the boundaries file atomically.

    Parameters
    ----------
    path : str or Path
        The file (its folder must exist).
    rows : list of dict
        One per located point, ``BOUNDARY_SCHEMA`` fields (missing ones are nulls).
    meta : dict
        Provenance (``make_meta``); ``kind`` and ``format`` are set.
    """
    table = pa.Table.from_pylist([{c: r.get(c) for c in COLUMNS} for r in rows], schema=BOUNDARY_SCHEMA)
    md = {META_KEY: json.dumps({**meta, "kind": META_KIND, "format": FORMAT}, sort_keys=True).encode()}
    write_table(Path(path), table.replace_schema_metadata(md))


def read_boundaries(path: str | Path):
    """A boundaries file's rows and provenance.

    Parameters
    ----------
    path : str or Path
        The file ``loopsweep boundaries`` wrote.

    Returns
    -------
    (pandas.DataFrame, dict)
        One row per located point (``COLUMNS``, nullable columns as pandas NA/NaN/None), and
        the provenance (``make_meta``).

    Raises
    ------
    StoreError
        A missing file, a folder, a file that is not Parquet, a Parquet file of another kind
        (a results store, a flow file, a foreign file), an unsupported format, missing columns
        or a row of an unknown kind.
    """
    path = Path(path)
    meta = file_meta(path, "boundaries")
    if meta.get("kind") != META_KIND:
        what = meta.get("format")
        raise StoreError(
            f"{path}: not a loopsweep boundaries file"
            + (f" (a {what} file)" if isinstance(what, str) else "")
            + "; make one with `loopsweep boundaries RESULTS`"
        )
    if meta.get("format") not in READABLE_FORMATS:
        raise StoreError(f"{path}: boundaries format {meta.get('format')!r} is not supported (expected {FORMAT})")
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as e:
        raise StoreError(f"{path}: unreadable, damaged ({str(e).splitlines()[0][:120]})") from None
    missing = [c for c in COLUMNS if c not in table.column_names]
    if missing:
        raise StoreError(f"{path}: missing column(s) {', '.join(missing)}")
    df = table.to_pandas()
    bad = df[~df["kind"].isin(KINDS)]
    if len(bad):
        raise StoreError(f"{path}: corrupt row {int(bad.index[0])} (kind {bad['kind'].iloc[0]!r})")
    return df, meta


# ---- the journal ------------------------------------------------------------------------
def load_journal(out: str | Path) -> dict[str, list[dict]]:
    """Every journaled segment task's rows, by task key.

    Parameters
    ----------
    out : str or Path
        The boundaries file (its journal is ``journal_path(out)``).

    Returns
    -------
    dict
        task key -> its rows (a task that located nothing journals one ``not_found`` row).

    Raises
    ------
    StoreError
        The journal path is not a folder, or holds a file that is not one of its parts.
    """
    j = journal_path(out)
    if not j.exists():
        return {}
    if not j.is_dir():
        raise StoreError(f"{j} exists and is not a journal folder; refusing to touch it")
    out_rows: dict[str, list[dict]] = {}
    for part in sorted(j.iterdir()):
        if part.name.startswith(".tmp-"):
            continue
        if not (part.name.startswith("part-") and part.name.endswith(".parquet")):
            raise StoreError(f"{j} is not a loopsweep boundaries journal ({part.name} in it); refusing to use it")
        try:
            table = pq.read_table(part)
            if table.schema.names != JOURNAL_SCHEMA.names:
                raise ValueError
            rows = table.cast(JOURNAL_SCHEMA).to_pylist()
        except (pa.ArrowInvalid, OSError, ValueError):
            raise StoreError(f"{part}: corrupt or foreign journal part; delete it and rerun") from None
        seen: dict[str, list[dict]] = {}
        for r in rows:
            seen.setdefault(r.pop("task_key"), []).append(r)
        out_rows.update(seen)  # a key in two parts (never written twice) counts once
    return out_rows


class JournalWriter:
    """Appends finished segment tasks to ``OUT.journal/`` as atomic Parquet parts.

    Parameters
    ----------
    out : str or Path
        The boundaries file.
    """

    def __init__(self, out: str | Path):
        self.dir = journal_path(out)
        self._seq = 0

    def open(self) -> None:
        """Create the folder (idempotent) and remove the temporaries a killed writer left."""
        self.dir.mkdir(exist_ok=True)
        clean_temporaries(self.dir)
        nums = [int(m[1]) for q in self.dir.glob("part-*.parquet") if (m := re.match(r"part-(\d+)-", q.name))]
        self._seq = max(nums, default=0)

    def append(self, tasks: dict[str, list[dict]]) -> None:
        """Journal finished tasks (one part file).

        Parameters
        ----------
        tasks : dict
            task key -> its rows.
        """
        rows = [{"task_key": k, **{c: r.get(c) for c in COLUMNS}} for k, rs in tasks.items() for r in rs]
        if not rows:
            return
        self._seq += 1
        name = f"part-{self._seq:06d}-{os.getpid()}.parquet"
        write_table(self.dir / name, pa.Table.from_pylist(rows, schema=JOURNAL_SCHEMA))
