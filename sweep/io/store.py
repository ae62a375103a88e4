"""The results store: a Parquet branch table, an attempt journal, a lock, provenance.

For ``-o results.parquet`` loopsweep writes

    results.parquet           the branch census: one row per (grid point, metastable branch),
                              rewritten atomically (temporary file, then os.replace) after
                              every pass; file metadata key ``loopsweep`` holds JSON provenance
                              (format, version, the run's configuration and its hash, the
                              versions of loopsweep/numpy/scipy, start/end times, passes,
                              complete).  Columns: see BRANCH_SCHEMA and README.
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
import datetime as _dt
import fcntl
import hashlib
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import scipy

from ... import __version__
from ...errors import StoreError
from .atomic import clean_temporaries, write_table, write_text

FORMAT = "loopsweep-results"
VERSION = 1
META_KEY = b"loopsweep"


_F, _I, _S, _B = pa.float64(), pa.int32(), pa.string(), pa.bool_()
_L = pa.list_(pa.float64())

POINT_FIELDS = [
    ("point_id", _S),
    ("i", _I),
    ("j", _I),
    ("x_value", _F),
    ("y_value", _F),
    ("alpha", _F),
    ("beta", _F),
    ("eps", _F),
    ("kappa0", _F),
    ("m", _I),
    ("C", _F),
    ("nmode", _I),
    ("nx", _I),
    ("convention", _S),
    ("closure", _B),
]
STATE_FIELDS = [
    ("N", _I),
    ("morphology", _S),
    ("E", _F),
    ("E_bend", _F),
    ("E_well", _F),
    ("E_interface", _F),
    ("E_metric", _F),
    ("kkt", _F),
    ("kkt_shift", _F),
    ("max_residual", _F),
    ("min_eig", _F),
    ("stable", _B),
    ("self_intersect", _B),
    ("under_resolved", _B),
    ("tail_ratio", _F),
    # issue 9: the same diagnostics as `solve --json` (core.solve.Solution.summary)
    ("E_error", _F),
    ("aliased", _B),
    ("marginal", _B),
    ("coef_h", _L),
    ("coef_k", _L),
    ("coef_c", _L),
    ("solver", _S),
    ("iterations", _I),
    ("escapes", _I),
    ("wall_s", _F),
    ("status", _S),
]
ORIGIN_FIELDS = [("found_by", _S), ("source_i", _I), ("source_j", _I), ("source_uid", _S), ("pass", _I)]

BRANCH_SCHEMA = pa.schema(
    POINT_FIELDS
    + [
        ("branch", _I),
        ("branch_uid", _S),
        ("is_ground_state", _B),
        ("stability", _S),
        ("f_bend", _F),
        ("f_well", _F),
        ("f_interface", _F),
        ("f_metric", _F),
    ]
    + STATE_FIELDS
    + ORIGIN_FIELDS
    + [("verify_nmode", _I), ("verify_status", _S), ("verify_N", _I), ("verify_E", _F), ("verify_min_eig", _F)]
)
ATTEMPT_SCHEMA = pa.schema([("task_key", _S)] + POINT_FIELDS + STATE_FIELDS + ORIGIN_FIELDS + [("message", _S)])

REQUIRED_COLUMNS = [f.name for f in BRANCH_SCHEMA]


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def versions() -> dict:
    """The versions recorded in every file loopsweep writes.

    Returns
    -------
    dict
        ``{"loopsweep", "numpy", "scipy", "pyarrow"}`` → version strings.
    """
    return {"loopsweep": __version__, "numpy": np.__version__, "scipy": scipy.__version__, "pyarrow": pa.__version__}


def hash_config(config: dict) -> str:
    """The short content hash of a run configuration (as recorded in the store).

    Parameters
    ----------
    config : dict
        A JSON-serialisable configuration (``Grid.config()``).

    Returns
    -------
    str
        16 hex digits of the SHA-256 of its sorted-key JSON.
    """
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def read_meta(path: str | Path) -> dict:
    """Provenance of a results file.

    Parameters
    ----------
    path : str or Path
        The results file.

    Returns
    -------
    dict
        The JSON provenance under the file metadata key ``loopsweep``.

    Raises
    ------
    StoreError
        Naming what is wrong if ``path`` is not a results file of this format version.
    """
    path = Path(path)
    if not path.exists():
        raise StoreError(f"{path}: no such file")
    if path.is_dir():
        raise StoreError(f"{path}: is a directory, not a loopsweep results file")
    try:
        md = pq.read_schema(path).metadata or {}
    except (pa.ArrowInvalid, OSError) as e:
        raise StoreError(f"{path}: not a Parquet file ({str(e).splitlines()[0][:80]})") from None
    if META_KEY not in md:
        raise StoreError(f"{path}: a Parquet file, but not a loopsweep results file (no loopsweep metadata)")
    try:
        meta = json.loads(md[META_KEY])
    except json.JSONDecodeError:
        raise StoreError(f"{path}: corrupt loopsweep metadata") from None
    if meta.get("format") == "loopsweep-flow":
        raise StoreError(f"{path}: a loopsweep flow file, not a results file")
    if meta.get("format") != FORMAT:
        raise StoreError(f"{path}: not a loopsweep results file (format {meta.get('format')!r})")
    if meta.get("version") != VERSION:
        raise StoreError(
            f"{path}: results format version {meta.get('version')!r} is not supported (expected {VERSION})"
        )
    return meta


def read_results(path: str | Path, columns: list[str] | None = None):
    """The branch table of a results file.

    Parameters
    ----------
    path : str or Path
        The results file.
    columns : list of str, optional
        Columns that must be present (default: every column of ``BRANCH_SCHEMA``).

    Returns
    -------
    (pandas.DataFrame, dict)
        One row per (grid point, branch), and the provenance (``read_meta``).

    Raises
    ------
    StoreError
        Naming what is wrong: not a results file, a missing column, a corrupt row.
    """
    meta = read_meta(path)
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as e:
        raise StoreError(f"{path}: unreadable ({str(e).splitlines()[0][:80]})") from None
    missing = [c for c in (columns or REQUIRED_COLUMNS) if c not in table.column_names]
    if missing:
        raise StoreError(f"{path}: missing column(s) {', '.join(missing)}")
    df = table.to_pandas()
    _check_rows(df, path)
    return df, meta


def _check_rows(df, path) -> None:
    """Refuse rows no loopsweep run writes: non-finite energies, coefficient lists of the
    wrong length for their N_mode."""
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
        ``"key: store A vs this run B"`` per differing key, in key order.
    """
    out = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k, "<absent>"), b.get(k, "<absent>")
        if isinstance(va, dict) and isinstance(vb, dict):
            out += config_diff(va, vb, prefix + k + ".")
        elif va != vb:
            sa, sb = json.dumps(va), json.dumps(vb)
            if len(sa) > 40:
                sa = sa[:37] + "..."
            if len(sb) > 40:
                sb = sb[:37] + "..."
            out.append(f"{prefix}{k}: store {sa} vs this run {sb}")
    return out


@dataclass
class Opened:
    """What ``Store.open`` found, for the run that holds the store.

    Attributes
    ----------
    store : Store
        The store (locked unless ``finished``).
    meta : dict or None
        Provenance of the existing results file, or None if there is none yet.
    attempts : dict
        Every journaled attempt, by task key (empty if ``finished``).
    finished : bool
        The results file is a complete census of this configuration and its journal is
        not there: nothing to redo and nothing to lose, so nothing was locked or created.
    resuming : bool
        A results file or journal parts were there already.
    """

    store: Store
    meta: dict | None
    attempts: dict[str, dict]
    finished: bool
    resuming: bool


class Store:
    """One results store on disk.  ``open()`` validates and locks; use as a context manager.

    Parameters
    ----------
    path : str or Path
        The results file; the journal is ``path.journal/``, the lock ``path.lock``.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.journal = Path(str(self.path) + ".journal")
        self.lockfile = Path(str(self.path) + ".lock")
        self._lock = None
        self._stamped = False
        self._seq = 0

    @contextlib.contextmanager
    def open(self, config: dict, config_hash: str | None = None) -> Iterator[Opened]:
        """Check, lock, create or replay the store of one run; unlock on leaving.

        In order: refuse a foreign file, a foreign or corrupt journal, an unfinished run
        without its journal or a different configuration (``check``); a complete census
        without its journal is handed back as ``finished`` untouched; otherwise take the
        flock, create the journal (``init_journal``), load every journaled attempt (a
        corrupt part is refused before any work) and only then write this run's pid into
        the lock file, so a refusal leaves an existing lock file as it was.

        Parameters
        ----------
        config : dict
            The run's configuration (``Grid.config()``).
        config_hash : str, optional
            Its hash (default ``hash_config(config)``).

        Returns
        -------
        context manager of Opened
            What was found; the lock is released when the ``with`` block ends.

        Raises
        ------
        StoreError
            One line naming the refusal (see ``check``, ``lock``, ``load_attempts``).
        """
        meta = self.check(config, config_hash)
        if meta is not None and meta.get("complete") and not self.journal.exists():
            yield Opened(self, meta, {}, finished=True, resuming=True)
            return
        self._acquire()
        try:
            self.init_journal(config, config_hash or hash_config(config))
            attempts = self.load_attempts()
            self._stamp()
            resuming = meta is not None or any(self.journal.glob("part-*.parquet"))
            yield Opened(self, meta, attempts, finished=False, resuming=resuming)
        finally:
            self.unlock()

    def check(self, config: dict, config_hash: str | None = None) -> dict | None:
        """Refuse a foreign file or a different configuration.

        Parameters
        ----------
        config : dict
            This run's configuration.
        config_hash : str, optional
            Unused (kept for callers that pass it).

        Returns
        -------
        dict or None
            The existing results file's provenance, or None if there is no file yet.

        Raises
        ------
        StoreError
            A folder or foreign file at the path, a missing folder, an odd lock path, a
            foreign or corrupt journal, an unfinished run without its journal, or a
            different configuration in the file or the journal.
        """
        if self.path.exists() and self.path.is_dir():
            raise StoreError(f"{self.path} is a directory; name a file for the results, e.g. -o results.parquet")
        if not self.path.parent.exists():
            raise StoreError(f"{self.path.parent} does not exist")
        meta = None
        if self.path.exists():
            try:
                meta = read_meta(self.path)
            except StoreError as e:
                raise StoreError(f"{e}; refusing to overwrite it (choose another -o)") from None
        stored_cfg = None
        if self.lockfile.exists() and not self.lockfile.is_file():
            raise StoreError(f"{self.lockfile} exists and is not a lock file; remove it or choose another -o")
        if self.journal.exists() and not self.journal.is_dir():
            raise StoreError(f"{self.journal} exists and is not a journal folder; refusing to touch it")
        if (self.journal / "_config.json").exists():
            try:
                stored_cfg = json.loads((self.journal / "_config.json").read_text())
                if not isinstance(stored_cfg, dict) or not isinstance(stored_cfg.get("config"), dict):
                    raise ValueError
            except (OSError, UnicodeDecodeError, ValueError):
                raise StoreError(
                    f"{self.journal}/_config.json is corrupt; delete {self.journal} to start over"
                ) from None
        elif self.journal.exists() and any(self.journal.iterdir()):
            raise StoreError(f"{self.journal} exists but is not a loopsweep journal; refusing to use it")
        if meta is not None and stored_cfg is None and not meta.get("complete"):
            raise StoreError(
                f"{self.path} is an unfinished run whose journal {self.journal} is missing; "
                "delete the file to start over, or choose another -o"
            )
        for cfg in (stored_cfg["config"] if stored_cfg else None, meta.get("config") if meta else None):
            if cfg is not None and cfg != config:
                diff = config_diff(cfg, config)
                raise StoreError(
                    f"{self.path} holds a different configuration ({'; '.join(diff[:3])}"
                    f"{'; ...' if len(diff) > 3 else ''}); use -o NEW.parquet, or delete "
                    f"{self.path.name} and {self.journal.name} to start over"
                )
        return meta

    def lock(self) -> None:
        """Take the exclusive flock on OUTPUT.lock and write this run's pid into it.

        Raises
        ------
        StoreError
            The lock file cannot be opened, or another run holds the lock.
        """
        self._acquire()
        self._stamp()

    def _acquire(self) -> None:
        """The flock alone (the lock file is created if missing, its content untouched).
        The file itself is never deleted: unlinking it on release would let a second run
        lock the old inode while a third creates a new one."""
        try:
            f = open(self.lockfile, "a+")
        except OSError as e:
            raise StoreError(f"cannot open the lock file {self.lockfile} ({e.strerror})") from None
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            who = f.read().strip()
            f.close()
            raise StoreError(
                f"{self.path} is in use by another loopsweep run ({who or 'unknown pid'}); "
                "wait for it to finish or choose another -o"
            ) from None
        self._lock = f

    def _stamp(self) -> None:
        """Write "pid P since T" into the held lock file (what a refused second run reports)."""
        f = self._lock
        f.seek(0)
        f.truncate()
        f.write(f"pid {os.getpid()} since {_now()}\n")
        f.flush()
        self._stamped = True

    def unlock(self) -> None:
        """Release the lock (clearing the pid if this run wrote it); a no-op if not held."""
        if self._lock is not None:
            try:
                if self._stamped:
                    self._lock.seek(0)
                    self._lock.truncate()
                fcntl.flock(self._lock.fileno(), fcntl.LOCK_UN)
            finally:
                self._lock.close()
                self._lock = None
                self._stamped = False

    def init_journal(self, config: dict, config_hash: str) -> None:
        """Create the journal (idempotent) and clear temporary files left by a kill.

        Parameters
        ----------
        config : dict
            The configuration, written to ``_config.json`` if the journal is new.
        config_hash : str
            Its hash, written beside it.
        """
        self.journal.mkdir(exist_ok=True)
        clean_temporaries(self.journal)  # parts a kill interrupted mid-write (never renamed)
        cfg = self.journal / "_config.json"
        if not cfg.exists():
            write_text(
                cfg,
                json.dumps({"config": config, "config_hash": config_hash, "created": _now()}, indent=1, sort_keys=True),
            )
        self._seq = len(list(self.journal.glob("part-*.parquet")))

    # -- the journal ----------------------------------------------------------------------
    def load_attempts(self) -> dict[str, dict]:
        """Every journaled attempt.

        Returns
        -------
        dict
            Task key → attempt row (``ATTEMPT_SCHEMA`` fields); a later part wins.

        Raises
        ------
        StoreError
            A corrupt or foreign part file, naming it.
        """
        out = {}
        for part in sorted(self.journal.glob("part-*.parquet")):
            try:
                table = pq.read_table(part)
                if table.schema.names != ATTEMPT_SCHEMA.names:
                    raise ValueError
                rows = table.to_pylist()
            except (pa.ArrowInvalid, OSError, ValueError):
                raise StoreError(
                    f"{part}: corrupt or foreign journal part; delete it and rerun to recompute its solves"
                ) from None
            for r in rows:
                out[r["task_key"]] = r
        return out

    def append(self, pass_no: int, rows: list[dict]) -> None:
        """Journal one finished batch of attempts as a new part file (atomically).

        Parameters
        ----------
        pass_no : int
            The pass the batch belongs to (in the part's name).
        rows : list of dict
            Attempt rows (``ATTEMPT_SCHEMA``); nothing is written for none.
        """
        if not rows:
            return
        table = pa.Table.from_pylist(rows, schema=ATTEMPT_SCHEMA)
        self._seq += 1
        name = f"part-p{pass_no:03d}-{self._seq:06d}-{os.getpid()}.parquet"
        write_table(self.journal / name, table)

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
        write_table(self.path, table.replace_schema_metadata(md))
