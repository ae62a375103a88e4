"""Energy barriers between the branches of a census: one minimum-energy path per pair of
neighbouring minima at a grid point (``core.barrier``), journalled and resumable.

Which pairs.  At every point the stable branches are reduced to one per interface count N
(the lowest of that N: the morphology's representative), and each metastable one is paired
with the ground state.  That pair is the one the branch's lifetime is about — the barrier
out of a metastable branch towards the ground state is the activation energy of its decay —
and the lowest barrier out of the ground state over these pairs is the smallest push that
leaves it for any branch.  A path between a metastable branch and the ground state that
passes near a third minimum is still found by the string (its highest saddle is the
mountain pass), so pairing every branch with every other would add cost (quadratic in the
branches) and no new barrier of this kind.

The file.  ``OUT`` (default ``RESULTS`` with ``.parquet`` → ``.barriers.parquet``) holds one
row per pair (``BARRIER_SCHEMA``: the point, both branch uids and N, E of both minima and of
the saddle, the barrier from each side, the saddle's coefficients and two lowest reduced
eigenvalues, its KKT residual, the path's energies and interface counts, status, message);
the Parquet key-value metadata key ``loopsweep`` holds the provenance (``META_KIND``).  Every
finished batch of pair tasks is journalled in ``OUT.journal/`` under the sweep's lock and
configuration record (``sweep.io.journal``), run by ``sweep.runner`` on any executor, so an
interrupted run resumes by the sweep's rule.  Nothing here prints.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..core.barrier import barrier
from ..core.params import Params
from ..core.state import resample
from ..errors import OutputError, StoreError
from .executors import Executor
from .io.journal import (
    Parts,
    check_paths,
    journal_dir,
    read_record,
    record_path,
)
from .io.sidefile import part_reader, read_side, write_rows
from .io.store import read_results, versions
from .lookup import rows_at
from .plane import row_params, state_x
from .runner import run_journalled

META_KIND = "barriers"
FORMAT = 1
SUFFIX = ".barriers.parquet"
ALGORITHM = 2  # part of every task key: a change of the method never reuses old rows
STATUSES = ("certified", "not_index1", "saddle_failed", "no_barrier", "bad_ends", "error")

_F, _I, _S = pa.float64(), pa.int32(), pa.string()
BARRIER_SCHEMA = pa.schema(
    [
        ("i", _I),
        ("j", _I),
        ("x", _F),
        ("y", _F),
        ("params", _S),
        ("branch_uid_a", _S),
        ("branch_uid_b", _S),
        ("N_a", _I),
        ("N_b", _I),
        ("E_a", _F),
        ("E_b", _F),
        ("E_saddle", _F),
        ("barrier_a", _F),
        ("barrier_b", _F),
        ("saddle_x", pa.list_(_F)),
        ("saddle_eig0", _F),
        ("saddle_eig1", _F),
        ("saddle_kkt", _F),
        ("path_E", pa.list_(_F)),
        ("path_N", pa.list_(_I)),
        ("string_nit", _I),
        ("saddle_nit", _I),
        ("wall_s", _F),
        ("status", _S),
        ("message", _S),
    ]
)
COLUMNS = [f.name for f in BARRIER_SCHEMA]
JOURNAL_SCHEMA = pa.schema([("task_key", _S)] + list(BARRIER_SCHEMA))


def default_output(results: str | Path) -> Path:
    """``aC.parquet`` → ``aC.barriers.parquet`` (a name without ``.parquet`` gets the suffix).

    Parameters
    ----------
    results : str or Path

    Returns
    -------
    Path
    """
    p = Path(results)
    if p.name.endswith(".parquet"):
        return p.with_name(p.name[: -len(".parquet")] + SUFFIX)
    return p.with_name(p.name + SUFFIX)


# ---- a pair task --------------------------------------------------------------------------
def _nan(v) -> float:
    return float(v) if v is not None and np.isfinite(v) else float("nan")


def run_task(task: dict, settings: dict) -> dict:
    """The barrier row of one pair task (never raises for a numerical failure).

    Parameters
    ----------
    task : dict
        From ``plan``: the point, its Params, the two branches (uid, N, coefficients).
    settings : dict
        tol (KKT), images.

    Returns
    -------
    dict
        A ``BARRIER_SCHEMA`` row.
    """
    t0 = time.perf_counter()
    a, b = task["branches"]
    row = {k: task[k] for k in ("i", "j", "x", "y")}
    row["params"] = json.dumps(task["params"], sort_keys=True)
    row.update(branch_uid_a=a["uid"], branch_uid_b=b["uid"], N_a=a["N"], N_b=b["N"])
    try:
        p = Params.from_dict(task["params"])
        r = barrier(p, np.asarray(a["x"]), np.asarray(b["x"]), tol=settings["tol"], n_images=settings["images"])
        eig = list(r.saddle_eigs) + [float("nan")] * 2
        row.update(
            E_a=_nan(r.E_a),
            E_b=_nan(r.E_b),
            E_saddle=_nan(r.E_saddle),
            barrier_a=_nan(r.barrier_a),
            barrier_b=_nan(r.barrier_b),
            saddle_x=None if r.saddle is None else [float(v) for v in r.saddle],
            saddle_eig0=_nan(eig[0]),
            saddle_eig1=_nan(eig[1]),
            saddle_kkt=_nan(r.saddle_kkt),
            path_E=[float(v) for v in r.path_E],
            path_N=[int(v) for v in r.path_N],
            string_nit=r.string_nit,
            saddle_nit=r.saddle_nit,
            status=r.status,
            message=r.message[:300],
        )
    except Exception as e:  # a failed path is an outcome, never a crash of the run
        row.update(status="error", message=f"{type(e).__name__}: {e}"[:300])
    row["wall_s"] = time.perf_counter() - t0
    return row


def run_chunk(tasks: list[dict], settings: dict) -> list[dict]:
    """``run_task`` over a batch (the unit an executor ships), each row with its ``task_key``.

    Parameters
    ----------
    tasks : list of dict
    settings : dict

    Returns
    -------
    list of dict
    """
    return [{"task_key": t["key"], **run_task(t, settings)} for t in tasks]


# ---- planning -----------------------------------------------------------------------------
def _branch(row) -> dict:
    return {"uid": str(row["branch_uid"]), "N": int(row["N"]), "E": float(row["E"]), "x": state_x(row).tolist()}


def plan(df, meta: dict, settings: dict, at: str | None = None) -> list[dict]:
    """The pair tasks: at each point, the ground state with the lowest stable branch of every
    other N (module docstring).

    Parameters
    ----------
    df : pandas.DataFrame
        The branch table (``read_results``).
    meta : dict
        Its provenance (axes, config_hash).
    settings : dict
        As ``run_task`` takes them (part of every key).
    at : str, optional
        ``--at NAME=V,...``: only the point(s) it names.

    Returns
    -------
    list of dict
        By grid index (i, then j), then by the metastable branch's energy.
    """
    xa, ya = str(meta.get("x_axis")), str(meta.get("y_axis"))
    if at is not None:
        df = df[rows_at(df, at, (xa, ya))]
    stable = df[df["stable"].astype(bool)]
    h = str(meta.get("config_hash", ""))
    tasks = []
    for (i, j), g in stable.groupby(["i", "j"], sort=True):
        reps = g.sort_values("E", kind="stable").groupby("N", sort=False).head(1).sort_values("E", kind="stable")
        if len(reps) < 2:
            continue
        ground = reps.iloc[0]
        for k in range(1, len(reps)):
            other = reps.iloc[k]
            # an --nmode auto store holds each branch at its own N_mode: the path runs at the
            # finer of the two, both ends zero-padded to it (exact on the coarser span; the padded
            # end is then stationary to its own E_error ≤ rtol, and certified there as usual)
            p = row_params(ground)
            ends = [_branch(ground), _branch(other)]
            n = max(int(ground["nmode"]), int(other["nmode"]))
            if n != p.nmode:
                p = p.with_(nmode=n, nx=int(other["nx"]))
            for b in ends:
                b["x"] = resample(np.asarray(b["x"], float), len(b["x"]) // 3, n).tolist()
            t = {
                "i": int(i),
                "j": int(j),
                "x": float(ground[xa]),
                "y": float(ground[ya]),
                "params": p.to_dict(),
                "branches": ends,
            }
            d = {k2: v for k2, v in t.items() if k2 not in ("branches", "params")}
            d.update(uids=[b["uid"] for b in t["branches"]], config_hash=h, algorithm=ALGORITHM, settings=settings)
            t["key"] = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:20]
            tasks.append(t)
    return tasks


# ---- the file and its journal ---------------------------------------------------------------
def write_barriers(path: str | Path, rows: list[dict], meta: dict) -> None:
    """Write the barriers file atomically (``BARRIER_SCHEMA``, provenance under ``META_KEY``).

    Parameters
    ----------
    path : str or Path
    rows : list of dict
    meta : dict
    """
    write_rows(path, rows, BARRIER_SCHEMA, meta, META_KIND, FORMAT)


def read_barriers(path: str | Path):
    """A barriers file's rows and provenance.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    (pandas.DataFrame, dict)

    Raises
    ------
    StoreError
        Not a barriers file (missing, not Parquet, another kind, missing columns).
    """
    return read_side(path, "barriers", META_KIND, (FORMAT,), "loopsweep barriers RESULTS", COLUMNS)


def journal_parts(out: str | Path) -> Parts:
    """The journal ``OUT.journal/`` of a barriers file: one part per finished batch.

    Parameters
    ----------
    out : str or Path

    Returns
    -------
    Parts
    """
    return Parts(out, JOURNAL_SCHEMA, part_reader(JOURNAL_SCHEMA))


@dataclass
class BarrierSummary:
    """What a ``compute`` run did."""

    tasks: int = 0
    solved: int = 0
    reused: int = 0
    by_status: dict | None = None
    wall_s: float = 0.0
    output: str = ""


def compute(
    results: str | Path,
    out: str | Path | None = None,
    at: str | None = None,
    images: int = 17,
    executor: Executor | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> BarrierSummary:
    """The barriers of every planned pair of a census, written to OUT (resumable).

    Parameters
    ----------
    results : str or Path
        A results store (``loopsweep grid``).
    out : str or Path, optional
        The barriers file (default ``default_output(results)``).
    at : str, optional
        Only the point(s) ``--at`` names.
    images : int
        Images of each string (≥ 5).
    executor : Executor, optional
        Where batches run (default serial); entered here.
    progress : callable, optional
        ``progress(total, initial)`` → an object with ``update(n)`` and ``close()``.

    Returns
    -------
    BarrierSummary

    Raises
    ------
    StoreError, OutputError, GridValueError
        Bad input: not a results store, an OUT that may not be written, a bad ``--at``.
    """
    t0 = time.perf_counter()
    results = Path(results)
    out = Path(out) if out is not None else default_output(results)
    if not (isinstance(images, int) and images >= 5):
        raise OutputError(f"--images must be an integer >= 5, got {images!r}")
    df, meta = read_results(results)
    if out.resolve() == results.resolve():
        raise OutputError(f"-o {out} is the results file itself; name another file")
    check_paths(out, hint=f"-o {default_output(results).name}")
    h = str(meta.get("config_hash", ""))
    sw = (meta.get("config") or {}).get("sweep") or {}
    settings = {"tol": float(sw.get("tol", 1e-8)), "images": images}
    config = {"kind": META_KIND, "config_hash": h}
    stored = read_record(out)
    if stored is not None and stored["config"] != config:
        raise OutputError(
            f"{journal_dir(out)} holds the barriers of another census; choose another -o, "
            f"or delete it and {record_path(out).name} to start over"
        )
    if out.exists():
        try:
            _, om = read_barriers(out)
        except StoreError as e:
            raise OutputError(f"{e}; refusing to overwrite it (choose another -o)") from None
        if om.get("config_hash") != h:
            raise OutputError(f"{out} holds the barriers of another census; choose another -o")
    tasks = plan(df, meta, settings, at)
    summ = BarrierSummary(tasks=len(tasks), output=str(out))
    keys = [t["key"] for t in tasks]

    def write(rows: list[dict]) -> None:
        summ.by_status = dict(Counter(r["status"] for r in rows))
        summ.wall_s = time.perf_counter() - t0
        md = {
            "results": str(results),
            "config_hash": h,
            "x_axis": meta.get("x_axis"),
            "y_axis": meta.get("y_axis"),
            "x_values": [float(v) for v in meta.get("x_values", [])],
            "y_values": [float(v) for v in meta.get("y_values", [])],
            "at": at,
            "settings": settings,
            "algorithm": ALGORITHM,
            "by_status": summ.by_status,
            "task_keys": keys,
            "versions": versions(),
        }
        write_barriers(out, rows, md)

    summ.reused, summ.solved = run_journalled(
        out, tasks, settings, journal_parts(out), config, stored, run_chunk, COLUMNS, write, executor, progress
    )
    return summ


def saddle_states(df) -> list[dict]:
    """State-file entries (``sweep.io.statefile.write_states``) of a barriers table's saddles.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of a barriers file (``read_barriers``); those without a saddle are skipped.

    Returns
    -------
    list of dict
    """
    out = []
    for _, r in df.iterrows():
        if r["saddle_x"] is None or r["params"] is None:
            continue
        out.append(
            {
                "params": json.loads(r["params"]),
                "seed": f"saddle {r['N_a']}-{r['N_b']}",
                "x": np.asarray(r["saddle_x"], float),
                "summary": {"E": float(r["E_saddle"]), "stable": False, "min_eig": float(r["saddle_eig0"])},
            }
        )
    return out
