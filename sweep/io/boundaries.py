"""The boundaries file: phase boundaries and metastability limits located between grid points.

``loopsweep boundaries RESULTS [-o OUT]`` writes OUT (default ``default_output(RESULTS)``:
``aC.parquet`` -> ``aC.boundaries.parquet``) atomically, and journals every finished
segment task in ``OUT.journal/`` (one Parquet part per finished batch, rows carrying their
``task_key``; ``journal_parts``), so that a rerun solves only what the journal lacks.  The
lock ``OUT.lock`` and the configuration record ``OUT.journal.json`` are the results store's
(``sweep.io.journal``); a journal of an earlier loopsweep has no record and is read as it is.  The Parquet key-value
metadata key ``loopsweep`` holds JSON provenance (``META_KIND``, ``FORMAT``, the results file,
its ``config_hash``, the grid, ``tol``, the versions).  One row per located point; the
columns are ``BOUNDARY_SCHEMA`` (the contract in README, section "loopsweep boundaries").

Read back with pandas, an integer column with nulls (N_b) is float with NaN, a string
column's nulls are None.  For an ``existence_limit`` row the branch is ``a`` (N_a, E_a,
branch_uid_a) whichever end it lives at; ``limited`` names that end ("a": the branch is
the one at (i_a, j_a) and ends on the way to (i_b, j_b); "b": the other way round).
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa

from ...errors import StoreError
from .journal import Parts
from .sidefile import part_reader, read_side, write_rows
from .store import versions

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
    write_rows(path, rows, BOUNDARY_SCHEMA, meta, META_KIND, FORMAT)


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
    df, meta = read_side(path, "boundaries", META_KIND, READABLE_FORMATS, "loopsweep boundaries RESULTS", COLUMNS)
    bad = df[~df["kind"].isin(KINDS)]
    if len(bad):
        raise StoreError(f"{path}: corrupt row {int(bad.index[0])} (kind {bad['kind'].iloc[0]!r})")
    return df, meta


# ---- the journal ------------------------------------------------------------------------
def journal_parts(out: str | Path) -> Parts:
    """The journal of a boundaries file, ``OUT.journal/`` (``sweep.io.journal.Parts``).

    Parts are ``part-SEQ-PID.parquet``, one per finished batch of segment tasks, every row
    a ``BOUNDARY_SCHEMA`` row with its ``task_key`` (a task that located nothing journals one
    ``not_found`` row); the layout of every earlier loopsweep, so their journals still resume.

    Parameters
    ----------
    out : str or Path
        The boundaries file.

    Returns
    -------
    Parts
    """
    return Parts(out, JOURNAL_SCHEMA, part_reader(JOURNAL_SCHEMA))
