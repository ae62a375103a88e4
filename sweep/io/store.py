"""The results store: a Parquet branch table, an attempt journal, a lock, provenance.

For ``-o results.parquet`` loopsweep writes

    results.parquet           the branch census: one row per (grid point, metastable branch),
                              rewritten atomically (temporary file, then os.replace) after
                              every pass; file metadata key ``loopsweep`` holds JSON provenance
                              (format, version, the run's configuration and its hash, the
                              versions of loopsweep/numpy/scipy, start/end times, passes,
                              complete).  Columns: the result record (core.record),
                              BRANCH_SCHEMA; a reader takes any file whose columns differ
                              (``conform``: a column it lacks reads as null, one the record
                              does not know is kept).
    results.parquet.journal/  every solve attempt, one Parquet part file per finished batch
                              (written atomically); ``_config.json`` holds the configuration.
                              This is the source of truth for resuming: a rerun replays it and
                              solves only what it lacks.  Saddles and failed solves are here
                              (``status``, ``stable``), never in the branch table.
    results.parquet.lock      an advisory lock (flock) held while a run is writing; the file
                              stays afterwards (only a held flock counts).

Both Parquet tables read with pandas, pyarrow or duckdb without loopsweep installed
(``pd.read_parquet("results.parquet")``, ``pd.read_parquet("results.parquet.journal")``).
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import scipy

from ... import __version__
from ...core import record
from ...core.params import AXES, PARAM
from ...errors import StoreError
from .atomic import write_table
from .journal import Journal, Lock, Parts, check_paths, hash_config, held, read_record, verify_checksum, with_checksum
from .statefile import MAX_COEF

FORMAT = "loopsweep-results"
# 2: values not computed are nulls (verify_* of unchecked branches, source_* of seeds,
# energies of failed solves), not ''/-1/NaN sentinels; version-1 files read as version 2
VERSION = 2
READABLE_VERSIONS = (1, 2)
META_KEY = b"loopsweep"


# the Arrow type of each kind of field of the result record (core.record)
ARROW_TYPES = {
    "real": pa.float64(),
    "int": pa.int32(),
    "str": pa.string(),
    "bool": pa.bool_(),
    "reals": pa.list_(pa.float64()),
}


def arrow_schema(place: str) -> pa.Schema:
    """The Arrow schema of one table of the result record (``core.record``), in record order.

    Parameters
    ----------
    place : str
        ``record.BRANCH`` or ``record.JOURNAL``.

    Returns
    -------
    pyarrow.Schema
    """
    return pa.schema([(f.name, ARROW_TYPES[f.kind]) for f in record.fields(place)])


BRANCH_SCHEMA = arrow_schema(record.BRANCH)
ATTEMPT_SCHEMA = arrow_schema(record.JOURNAL)
# the columns a results file must have (any other column it lacks reads as null)
REQUIRED_COLUMNS = list(record.required(record.BRANCH))
JOURNAL_REQUIRED = list(record.required(record.JOURNAL))


def versions() -> dict:
    """The versions recorded in every file loopsweep writes.

    Returns
    -------
    dict
        ``{"loopsweep", "numpy", "scipy", "pyarrow"}`` → version strings.
    """
    return {"loopsweep": __version__, "numpy": np.__version__, "scipy": scipy.__version__, "pyarrow": pa.__version__}


class DamagedStore(StoreError):
    """A results file that is not readable as one (truncated, or its provenance torn) — as
    opposed to a readable file of another kind.  A run whose journal is intact rebuilds it."""


def _reason(e: BaseException) -> str:
    """The first sentence of a reader's error, never cut mid-word."""
    line = (str(e).splitlines() or [""])[0].strip()
    return line.split(". ")[0].rstrip(".") or type(e).__name__


def file_meta(path: Path, what: str, hint: str = "") -> dict:
    """The JSON object under the Parquet metadata key ``loopsweep`` of a loopsweep file.

    Parameters
    ----------
    path : Path
        The file.
    what : str
        Its expected kind, for the messages ("results", "boundaries").
    hint : str
        Appended to the message of a damaged file (how to rebuild it).

    Returns
    -------
    dict

    Raises
    ------
    StoreError
        A missing file or a folder, a Parquet file without loopsweep metadata;
        ``DamagedStore`` if it is not readable Parquet or its metadata is not a JSON object.
    """
    if not path.exists():
        raise StoreError(f"{path}: no such file")
    if path.is_dir():
        raise StoreError(f"{path}: is a directory, not a loopsweep {what} file")
    try:
        md = pq.read_schema(path).metadata or {}
    except (pa.ArrowInvalid, OSError) as e:
        raise DamagedStore(f"{path}: not a Parquet file, or a damaged one ({_reason(e)}){hint}") from None
    if META_KEY not in md:
        raise StoreError(f"{path}: a Parquet file, but not a loopsweep {what} file (no loopsweep metadata)")
    try:
        meta = json.loads(md[META_KEY])
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise DamagedStore(f"{path}: corrupt loopsweep metadata (not JSON){hint}") from None
    if not isinstance(meta, dict):
        raise DamagedStore(f"{path}: corrupt loopsweep metadata (a JSON {type(meta).__name__}, not an object){hint}")
    return meta


def read_meta(path: str | Path) -> dict:
    """Provenance of a results file.

    Parameters
    ----------
    path : str or Path
        The results file.

    Returns
    -------
    dict
        The JSON provenance under the file metadata key ``loopsweep`` (an object with at
        least ``format``, ``version`` and, for a run's store, ``config``).

    Raises
    ------
    StoreError
        Naming what is wrong if ``path`` is not a results file of a supported format
        version; ``DamagedStore`` (a StoreError) if it is not readable Parquet or its
        provenance is torn.  If the store's journal is beside it, the message says how to
        rebuild the file from it.
    """
    path = Path(path)
    journal = Path(str(path) + ".journal")
    hint = (
        f"; its journal {journal.name} is beside it: rerun the `loopsweep grid` command that wrote it "
        "to rebuild the file from the journal (nothing is re-solved)"
        if journal.is_dir()
        else ""
    )
    meta = file_meta(path, "results", hint)
    if meta.get("format") == "loopsweep-flow":
        raise StoreError(f"{path}: a loopsweep flow file, not a results file")
    if meta.get("kind") == "boundaries":  # sweep.io.boundaries.META_KIND (that module imports this one)
        raise StoreError(
            f"{path}: a loopsweep boundaries file, not a results file (located from {meta.get('results', '?')})"
        )
    if meta.get("format") != FORMAT:
        raise StoreError(f"{path}: not a loopsweep results file (format {meta.get('format')!r})")
    if meta.get("version") not in READABLE_VERSIONS:
        raise StoreError(
            f"{path}: results format version {meta.get('version')!r} is not supported (expected {VERSION})"
        )
    for key, kind in (("config", dict), ("complete", bool), ("started", str)):
        if key in meta and not isinstance(meta[key], kind):
            raise DamagedStore(f"{path}: corrupt loopsweep metadata ({key} is not a {kind.__name__}){hint}")
    return meta


def read_results(path: str | Path, columns: list[str] | None = None):
    """The branch table of a results file, in the record's columns (``conform``).

    Parameters
    ----------
    path : str or Path
        The results file.
    columns : list of str, optional
        Columns the caller needs.  Those of the record are served as any other (a required
        one missing is refused, any other reads as null); a column the record does not know
        must be in the file.

    Returns
    -------
    (pandas.DataFrame, dict)
        One row per (grid point, branch): every column of ``BRANCH_SCHEMA`` (nulls where the
        file lacks one), then the file's columns the record does not know; and the
        provenance (``read_meta``).

    Raises
    ------
    StoreError
        Naming what is wrong: not a results file, a missing required column, a column of the
        wrong type, a corrupt row.
    """
    meta = read_meta(path)
    try:
        raw = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as e:
        raise DamagedStore(f"{path}: unreadable, damaged ({_reason(e)})") from None
    need = REQUIRED_COLUMNS + [c for c in (columns or []) if c not in BRANCH_SCHEMA.names]
    try:
        table = nullify(conform(raw, BRANCH_SCHEMA, need))
    except Unconforming as e:
        raise StoreError(f"{path}: {e}") from None
    verify_checksum(path, raw, "results file")  # after the structural checks, which say more
    df = table.to_pandas()
    _check_rows(df, path)
    _check_grid(df, meta, path)
    return df, meta


class Unconforming(ValueError):
    """A table that is not one of the record's (``conform``): a required column missing, or a
    column of the wrong type; the message says which."""


def _compatible(have: pa.DataType, want: pa.DataType) -> bool:
    """A column of type ``have`` can hold values of the record's type ``want``: the same kind of
    value, maybe of another width (the cast checks range and, float to integer, whole numbers)."""
    t = pa.types
    if have == want or t.is_null(have):
        return True
    if t.is_integer(want):  # a float column of whole numbers (pandas writes an int column with nulls so)
        return t.is_integer(have) or t.is_floating(have)
    if t.is_floating(want):
        return t.is_floating(have) or t.is_integer(have)
    if t.is_string(want):
        return t.is_string(have) or t.is_large_string(have)
    if t.is_list(want):
        return (t.is_list(have) or t.is_large_list(have)) and _compatible(have.value_type, want.value_type)
    return False


def conform(table: pa.Table, schema: pa.Schema, required: list[str]) -> pa.Table:
    """A table read from a file, in the record's columns: tolerant of what the file lacks and of
    what it has beyond them.

    Every column of ``schema`` in its order and type (an integer or float column of another
    width is cast), a null column of the right type where the file lacks it; then the file's
    columns the schema does not name, unchanged (a file written by a later loopsweep keeps
    them).  The file's metadata is kept.

    Parameters
    ----------
    table : pyarrow.Table
        As read from a file.
    schema : pyarrow.Schema
        ``BRANCH_SCHEMA`` or ``ATTEMPT_SCHEMA``.
    required : list of str
        Columns the file must have.

    Returns
    -------
    pyarrow.Table

    Raises
    ------
    Unconforming
        A required column missing; a column of ``schema`` whose type holds other values (text
        where a number belongs, ...) or whose values do not fit it; a column named twice.
    """
    have = table.column_names
    twice = sorted({n for n in have if have.count(n) > 1})
    if twice:
        raise Unconforming(f"column {twice[0]} appears twice")
    missing = [c for c in dict.fromkeys(required) if c not in have]
    if missing:
        raise Unconforming(f"missing column(s) {', '.join(missing)}")
    cols, fields = [], []
    for f in schema:
        if f.name in have:
            col = table.column(f.name)
            if not _compatible(col.type, f.type):
                raise Unconforming(f"column {f.name} holds {col.type}, expected {f.type}")
            if col.type != f.type:
                try:
                    col = col.cast(f.type)
                except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as e:
                    raise Unconforming(f"column {f.name} does not fit {f.type} ({_reason(e)})") from None
        else:
            col = pa.chunked_array([pa.nulls(len(table), f.type)], f.type)
        cols.append(col)
        fields.append(f)
    for n in have:
        if n not in schema.names:
            cols.append(table.column(n))
            fields.append(table.schema.field(n))
    return pa.Table.from_arrays(cols, schema=pa.schema(fields, metadata=table.schema.metadata))


# the sentinels version 1 wrote for "not computed" (read back as nulls)
_INT_SENTINEL = {"source_i": -1, "source_j": -1, "N": -1, "verify_N": -1, "verify_nmode": 0}
_TEXT_SENTINEL = ("source_uid", "morphology", "verify_status")
_COEFS = ("coef_h", "coef_k", "coef_c")


def nullify(table: pa.Table) -> pa.Table:
    """Values that were not computed as nulls: the version-1 sentinels (-1, 0, '', NaN, [])
    of ``_INT_SENTINEL``, ``_TEXT_SENTINEL``, float and coefficient columns become null.

    Parameters
    ----------
    table : pyarrow.Table
        A branch table or journal part (of either version; version 2 has no sentinels).

    Returns
    -------
    pyarrow.Table
        The same table with nulls in their place (schema and metadata unchanged).
    """
    for k, name in enumerate(table.column_names):
        col = table.column(name)
        if name in _INT_SENTINEL:
            mask = pc.equal(col, _INT_SENTINEL[name])
        elif name in _TEXT_SENTINEL:
            mask = pc.equal(col, "")
        elif name in _COEFS:
            mask = pc.equal(pc.list_value_length(col), 0)
        elif pa.types.is_floating(col.type):
            mask = pc.is_nan(col)
        else:
            continue
        if pc.any(mask).as_py():
            table = table.set_column(k, table.field(k), pc.if_else(mask, pa.scalar(None, col.type), col))
    return table


# columns every row of a census has a value in: the record's required, non-nullable ones
NOT_NULL = tuple(f.name for f in record.fields(record.BRANCH) if f.required and not f.nullable)


def _at(df, mask) -> str:
    """Where the first row of ``mask`` is: its grid indices."""
    bad = df[mask].iloc[0]
    return f"at i={bad.get('i')}, j={bad.get('j')}"


def _check_rows(df, path) -> None:
    """Refuse rows no loopsweep run writes: a null in a required column the record says is never
    null (grid indices, branch, ...), N null in every row, non-finite
    energies, coefficient lists of the wrong length for their N_mode, and coefficients that are
    not finite or beyond ``statefile.MAX_COEF`` (1e6) in magnitude (``coef_h = 1e300`` drew with
    overflow RuntimeWarnings and exited 0)."""
    for col in NOT_NULL:
        if col in df.columns and len(df) and df[col].isna().any():
            miss = df[col].isna().to_numpy()
            where = "" if col in ("i", "j") else f" {_at(df, miss)}"
            raise StoreError(f"{path}: corrupt row ({col} is missing{where}; {int(miss.sum())} of {len(df)} rows)")
    # N may be null in a row (not classified), never in all of them: `N` all null drew as
    # "cannot convert float NaN to integer" tracebacks in plot, show and boundaries
    if "N" in df.columns and len(df) and df["N"].isna().all():
        raise StoreError(f"{path}: corrupt results (N is missing in all {len(df)} rows: no branch is classified)")
    if "E" in df.columns and len(df) and not np.all(np.isfinite(df["E"].to_numpy(float))):
        bad = df[~np.isfinite(df["E"].to_numpy(float))].iloc[0]
        raise StoreError(f"{path}: corrupt row (non-finite E at i={bad.get('i')}, j={bad.get('j')})")
    if "nmode" in df.columns and len(df):
        want = 2 * df["nmode"].to_numpy(int) + 1
        for col in ("coef_h", "coef_k", "coef_c"):
            if col in df.columns:
                n = df[col].map(lambda v: -1 if v is None else len(v)).to_numpy()
                if np.any(n != want):
                    k = int(np.argmax(n != want))
                    raise StoreError(f"{path}: corrupt row {k} ({col} has {n[k]} coefficients, expected {want[k]})")
    for col in ("coef_h", "coef_k", "coef_c"):
        if col in df.columns and len(df):
            big = df[col].map(lambda v: 0.0 if v is None or not len(v) else _magnitude(v)).to_numpy(float)
            bad = ~(big <= MAX_COEF)  # NaN (a non-finite coefficient) included
            if bad.any():
                k = int(np.argmax(bad))
                what = f"a coefficient of magnitude {big[k]:.3g}" if np.isfinite(big[k]) else "a non-finite coefficient"
                raise StoreError(
                    f"{path}: corrupt row ({col} has {what} {_at(df, bad)}, above {MAX_COEF:g}; "
                    "not a state loopsweep could have solved)"
                )


def _magnitude(v) -> float:
    """The largest |coefficient| of one list, NaN if any is not finite."""
    a = np.abs(np.asarray(v, float))
    return float(a.max()) if np.all(np.isfinite(a)) else float("nan")


def _check_grid(df, meta: dict, path) -> None:
    """Refuse grid metadata that disagrees with the rows: an axis that is not a parameter that can
    be one (``core.params.AXES``), the same axis twice, values that are not a list of finite
    numbers, a row whose grid index lies outside them, or a row whose parameter value is not the
    metadata's value at its index (metadata with reversed ``x_values`` would otherwise draw, and
    name, the wrong points).  A file without grid metadata (none is written without one) is let
    through for the readers that need none."""
    if "x_axis" not in meta and "y_axis" not in meta:
        return
    axes = []
    for a in ("x", "y"):
        name, vals = meta.get(f"{a}_axis"), meta.get(f"{a}_values")
        if name not in AXES:
            raise DamagedStore(f"{path}: corrupt loopsweep metadata ({a}_axis {name!r} is not a grid axis)")
        try:
            v = np.asarray(vals, float)
        except (TypeError, ValueError):
            v = np.array([np.nan])
        if v.ndim != 1 or not v.size or not np.all(np.isfinite(v)):
            raise DamagedStore(f"{path}: corrupt loopsweep metadata ({a}_values is not a list of finite numbers)")
        axes.append((a, name, v, "i" if a == "x" else "j"))
    if axes[0][1] == axes[1][1]:
        raise DamagedStore(f"{path}: corrupt loopsweep metadata (x_axis and y_axis are both {axes[0][1]!r})")
    if not len(df):
        return
    for a, name, v, idx in axes:
        k = df[idx].to_numpy(int)
        if k.min() < 0 or k.max() >= v.size:
            raise DamagedStore(f"{path}: a row's grid index {idx} lies outside the metadata's {v.size} {a}_values")
        if name not in df.columns:
            continue  # a parameter the file predates (its default everywhere): nothing to compare
        got = df[name].to_numpy(float)
        want = v[k]
        # the metadata holds the very floats the rows were solved at (JSON round-trips a double
        # exactly); 1e-12 only allows for a value re-parsed from its decimal text
        bad = ~(np.isclose(got, want, rtol=1e-12, atol=0) | (np.isnan(got) & (PARAM[name].default == want)))
        if np.any(bad):
            r = int(np.argmax(bad))
            raise DamagedStore(
                f"{path}: corrupt loopsweep metadata ({a}_values[{k[r]}] = {want[r]:.6g} but the row there has "
                f"{name} = {got[r]:.6g})"
            )


def _written_by(meta: dict | None) -> str:
    """' (written by loopsweep V, results format N; this is loopsweep W)' from a results file's
    provenance ('' without one): a refusal to resume names the version that wrote the store."""
    if not meta:
        return ""
    v = (meta.get("versions") or {}).get("loopsweep", "?")
    return f" (written by loopsweep {v}, results format {meta.get('version', '?')}; this is loopsweep {__version__})"


def config_diff(a: dict, b: dict, prefix: str = "") -> list[str]:
    """The differences between two configurations, one short line each.

    Parameters
    ----------
    a, b : dict
        The stored configuration and this run's (nested dicts are compared key by key).
    prefix : str
        Dotted path of ``a`` and ``b`` inside the whole configuration.

    Returns
    -------
    list of str
        ``"key: store A vs this run B"`` per differing key, in key order; for lists
        ``"key: [k] store A vs this run B"``, the first differing element.
    """
    out = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k, "<absent>"), b.get(k, "<absent>")
        if isinstance(va, dict) and isinstance(vb, dict):
            out += config_diff(va, vb, prefix + k + ".")
        elif va != vb:
            out.append(f"{prefix}{k}: " + _differ(va, vb))
    return out


def _short_json(v, limit: int = 40) -> str:
    s = json.dumps(v)
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _differ(va, vb) -> str:
    """How two differing values differ, in one short phrase: for lists, the first element
    that differs (by index, with both values) and the lengths if they differ."""
    if isinstance(va, list) and isinstance(vb, list):
        n = min(len(va), len(vb))
        k = next((q for q in range(n) if va[q] != vb[q]), n)
        if k < n:
            at = f"[{k}] store {_short_json(va[k])} vs this run {_short_json(vb[k])}"
        else:
            longer, who = (va, "store") if len(va) > len(vb) else (vb, "this run")
            at = f"[{k}] only in {who}: {_short_json(longer[k])}"
        if len(va) != len(vb):
            at += f" ({len(va)} values in the store, {len(vb)} in this run)"
        return at
    return f"store {_short_json(va)} vs this run {_short_json(vb)}"


def same_config(stored: dict, config: dict) -> list[str]:
    """The default rule of ``Store.open``: a store is resumed only by its own configuration.

    Parameters
    ----------
    stored, config : dict
        The store's configuration and this run's.

    Returns
    -------
    list of str
        The refused differences (``config_diff``); empty if they are equal.
    """
    return config_diff(stored, config)


@dataclass
class Opened:
    """What ``Store.open`` found, for the run that holds the store.

    Attributes
    ----------
    store : Store
        The store (locked unless ``finished``).
    meta : dict or None
        Provenance of the existing results file, or None if there is none yet (or it is
        damaged and being rebuilt).
    attempts : Journal
        Every journaled attempt, by task key (empty if ``finished``).
    finished : bool
        The results file is a complete census of this configuration and its journal is
        not there: nothing to redo and nothing to lose, so nothing was locked or created.
    resuming : bool
        A results file or journal parts were there already.
    grown : bool
        The store held another, compatible configuration (more axis values, another
        ``max_passes``): its journal is reused and the stored configuration is now this one.
    rebuilt : str or None
        The results file was damaged (this is why) and is rebuilt from the journal.
    started : str or None
        The start time of the store's first run (from the results file or the journal).
    """

    store: Store
    meta: dict | None
    attempts: Journal
    finished: bool
    resuming: bool
    grown: bool = False
    rebuilt: str | None = None
    started: str | None = None


LEGACY_CONFIG = "_config.json"  # the journal's configuration inside the journal (until 0.x)


class Store:
    """One results store on disk.  ``open()`` validates and locks; use as a context manager.

    Parameters
    ----------
    path : str or Path
        The results file; the journal is ``path.journal/`` (Parquet parts only, a dataset
        any Parquet reader takes as a folder), its configuration ``path.journal.json``, the
        lock ``path.lock``.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.journal = Path(str(self.path) + ".journal")
        self.config_file = Path(str(self.path) + ".journal.json")
        self._lock = Lock(self.path)
        self.lockfile = self._lock.path
        self.parts = Parts(self.path, ATTEMPT_SCHEMA, self._read_part)

    @contextlib.contextmanager
    def open(
        self,
        config: dict,
        config_hash: str | None = None,
        compare: Callable[[dict, dict], list[str]] = same_config,
    ) -> Iterator[Opened]:
        """Check, lock, create or replay the store of one run; unlock on leaving.

        In order: refuse a foreign file, a foreign or corrupt journal, an unfinished run
        without its journal or an incompatible configuration (``check``); a complete census
        without its journal is handed back as ``finished`` untouched; otherwise take the
        flock, remove this store's temporary files a kill left (beside it and in the
        journal), write the configuration (atomically, before the journal folder exists)
        and create the journal, load every journaled attempt (a corrupt part is refused
        before any work) and only then write this run's pid into the lock file, so a
        refusal leaves an existing lock file as it was.

        Parameters
        ----------
        config : dict
            The run's configuration (``Grid.config()``).
        config_hash : str, optional
            Its hash (default ``hash_config(config)``).
        compare : callable, optional
            ``compare(stored, config)`` → the refused differences (empty: compatible).
            Default ``same_config`` (identical only); ``sweep.grid.compare_configs``
            allows a store to grow.

        Returns
        -------
        context manager of Opened
            What was found; the lock is released when the ``with`` block ends.

        Raises
        ------
        StoreError
            One line naming the refusal (see ``check``, ``lock``, ``load_attempts``).
        """
        meta, stored, damaged = self._check(config, compare)
        grown = any(c is not None and c != config for c in ((stored or {}).get("config"), (meta or {}).get("config")))
        has_journal = stored is not None or self.journal.exists()
        if meta is not None and meta.get("complete") and not has_journal:
            if grown:
                raise StoreError(
                    f"{self.path} is a complete census of another configuration and its journal "
                    f"{self.journal.name} is not here: growing a store needs its journal; use -o NEW.parquet"
                )
            yield Opened(self, meta, Journal(ATTEMPT_SCHEMA.empty_table()), True, True, started=meta.get("started"))
            return
        h = config_hash or hash_config(config)
        # the record inside the journal (older stores) is moved out: rewritten beside it first
        with held(self._lock, self.parts, config, h, stored, moved=(self.journal / LEGACY_CONFIG,)) as attempts:
            resuming = meta is not None or damaged is not None or len(attempts) > 0
            started = (meta or {}).get("started") or (stored or {}).get("created")
            yield Opened(self, meta, attempts, False, resuming, grown, damaged, started)

    def check(
        self, config: dict, config_hash: str | None = None, compare: Callable[[dict, dict], list[str]] = same_config
    ) -> dict | None:
        """Refuse a foreign file or a configuration ``compare`` refuses (default ``same_config``).

        Parameters
        ----------
        config : dict
            This run's configuration.
        config_hash : str, optional
            Unused (kept for callers that pass it).
        compare : callable, optional
            As in ``open``.

        Returns
        -------
        dict or None
            The existing results file's provenance, or None if there is no file yet.

        Raises
        ------
        StoreError
            See ``_check``.
        """
        return self._check(config, compare)[0]

    def _read_config(self) -> dict | None:
        """The journal's configuration record ({config, config_hash, created}), from
        ``path.journal.json`` or, in a store of an older loopsweep, ``path.journal/_config.json``."""
        return read_record(self.path, self.journal / LEGACY_CONFIG)

    def _check(self, config: dict, compare) -> tuple[dict | None, dict | None, str | None]:
        """Refuse a foreign file, a foreign or corrupt journal, an unfinished run without
        its journal, or a configuration ``compare`` refuses.

        Returns (the results file's provenance or None, the journal's configuration record
        or None, why the results file is damaged — then rebuilt — or None).
        """
        check_paths(self.path, (LEGACY_CONFIG,), "-o results.parquet")
        stored = self._read_config()
        if stored is None and self._parts():
            raise StoreError(
                f"{self.journal} holds journal parts but its configuration {self.config_file.name} "
                "is missing; refusing to use it"
            )
        meta, damaged = None, None
        if self.path.exists():
            try:
                meta = read_meta(self.path)
            except DamagedStore as e:
                if stored is None or compare(stored["config"], config):
                    raise StoreError(f"{e}; refusing to overwrite it (choose another -o)") from None
                damaged = str(e).split(": ", 1)[-1].split("; its journal")[0]
            except StoreError as e:
                raise StoreError(f"{e}; refusing to overwrite it (choose another -o)") from None
        if meta is not None and stored is None and not meta.get("complete"):
            raise StoreError(
                f"{self.path} is an unfinished run whose journal {self.journal} is missing; "
                "delete the file to start over, or choose another -o"
            )
        for cfg in (stored["config"] if stored else None, meta.get("config") if meta else None):
            if cfg is not None and cfg != config:
                diff = compare(cfg, config)
                if diff:
                    fixed = cfg.get("fixed", {}).get("nmode")
                    # a store of the former default resolution (a fixed 32), rerun without --nmode
                    hint = (
                        f"; it was made at --nmode {fixed}: add --nmode {fixed} to resume or grow it (without "
                        "--nmode, or a grid file that pins it, the resolution is now auto)"
                        if isinstance(fixed, int) and config.get("fixed", {}).get("nmode") == "auto"
                        else ""
                    )
                    raise StoreError(
                        f"{self.path} holds a different configuration{_written_by(meta)} ({'; '.join(diff[:3])}"
                        f"{'; ...' if len(diff) > 3 else ''}){hint}; use -o NEW.parquet, or delete "
                        f"{self.path.name}, {self.journal.name} and {self.config_file.name} to start over"
                    )
        return meta, stored, damaged

    def lock(self) -> None:
        """Take the exclusive flock on OUTPUT.lock and write this run's pid into it (``journal.Lock``).

        Raises
        ------
        StoreError
            The lock file cannot be opened, or another run holds the lock.
        """
        self._lock.acquire()
        self._lock.stamp()

    def unlock(self) -> None:
        """Release the lock (clearing the pid if this run wrote it); a no-op if not held."""
        self._lock.release()

    def _parts(self) -> list[Path]:
        """Every part file (``part-*.parquet``; one of another name is refused by ``check``)."""
        return self.parts.files()

    # -- the journal ----------------------------------------------------------------------
    def _read_part(self, part: Path, columns: list[str] | None = None) -> pa.Table:
        """One journal part, in the record's columns (``conform``: nulls where it lacks one,
        its unknown columns kept) unless only some ``columns`` are asked for."""
        try:
            table = pq.read_table(part, columns=columns)
            if columns is not None:
                return table
            out = nullify(conform(table, ATTEMPT_SCHEMA, JOURNAL_REQUIRED))
            verify_checksum(part, table)  # the whole part: its rows as written
            return out
        except StoreError:
            raise
        except (pa.ArrowInvalid, OSError, ValueError) as e:
            why = f" ({e})" if isinstance(e, Unconforming) else ""
            raise StoreError(
                f"{part}: corrupt or foreign journal part{why}; delete it and rerun to recompute its solves"
            ) from None

    def load_attempts(self) -> Journal:
        """Every journaled attempt, as one columnar table.

        Returns
        -------
        Journal
            Task key → attempt row (``ATTEMPT_SCHEMA`` fields); a key in two files (an
            interrupted compaction) counts once.

        Raises
        ------
        StoreError
            A corrupt or foreign part file, naming it.
        """
        return self.parts.load()

    def append(self, pass_no: int, rows: list[dict]) -> None:
        """Journal one finished batch of attempts as a new part file (atomically).

        Parameters
        ----------
        pass_no : int
            The pass the batch belongs to (in the part's name).
        rows : list of dict
            Attempt rows (``ATTEMPT_SCHEMA``); nothing is written for none.
        """
        self.parts.append(rows, f"p{pass_no:03d}")

    def compact(self, pass_no: int) -> int:
        """Merge the parts of one pass into one file, ``part-pNNN-all.parquet``.

        Crash-safe in this order: the merged file is written atomically (replacing an
        earlier merge of the pass, which it includes), then the parts it holds are deleted.
        A kill in between leaves rows in two files, which the loader counts once; a kill
        before leaves the parts as they were.

        Parameters
        ----------
        pass_no : int
            The pass.

        Returns
        -------
        int
            How many files were merged (0 if the pass has at most one file already).
        """
        return self.parts.compact(f"p{pass_no:03d}")

    # -- the branch table -----------------------------------------------------------------
    def write_results(self, rows: list[dict], meta: dict) -> None:
        """Rewrite the branch table atomically.

        Parameters
        ----------
        rows : list of dict
            One row per (grid point, branch), ``BRANCH_SCHEMA`` fields.
        meta : dict
            Provenance; ``format`` and ``version`` are added.
        """
        table = pa.Table.from_pylist(rows, schema=BRANCH_SCHEMA)
        md = {META_KEY: json.dumps({"format": FORMAT, "version": VERSION, **meta}, sort_keys=True).encode()}
        write_table(self.path, with_checksum(table.replace_schema_metadata(md)))
