"""The dynamics sweep: at every point of a grid, the gradient flow from a set of starts, each end
state classified, polished by the Newton solver, certified and matched to the census.

Per (grid point, start) one task, keyed by the content hash of what it computes (the point's
parameters, the start, the flow settings, the census branches it is matched against and
``ALGORITHM``).  A task:

1. builds the start (``core.seeds.start_state``): ``noisy`` is the paper's near-uniform start
   (h ≡ 1, κ ≡ m, c ≡ C plus a Gaussian of std ``noise`` on every non-zero c mode, seeded by
   the recorded ``rng_seed``); acorn / peanut / polygon / circle are the flow's sharp
   profiles (1 / 2 / 3 tanh domains) and the relaxed uniform state;
2. integrates the flow (``core.flow.run_flow``) until **stationary** — at an accepted step
   |dE/dt| ≤ ``stat_dE``·max(1, |E|) and the RMS velocity (v_t, v_n, J) ≤ ``stat_vel`` — or
   ``t_end``; the N(t) history gives the merger/creation events and their times;
3. polishes the end state with Newton (``core.solve.solve`` from it, no saddle escapes: a
   flow that slowed at a saddle must be reported as one, not pushed off it) and certifies it
   (the reduced-Hessian certificate);
4. matches the polished state to the census branches at the same point: **same N and
   |E − E_branch| ≤ e_tol·max(1, |E|)** (the census's own duplicate rule, ``e_tol`` = 1e-5 by
   default); the distance modulo σ-shift and reversal to that branch is recorded beside it.

With a reaction term (k > 0) there is no energy the flow decreases: no polish, no certificate,
no census match is claimed (status ``no_energy``).

The journal, the lock and the configuration record are the sweep's (``sweep.io.journal``,
``sweep.runner``): a killed run loses at most the batches in flight, a rerun runs only the
tasks the journal lacks, and the final Parquet is written atomically.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from ..core.distance import distance
from ..core.energy import PARTS
from ..core.flow import FlowSettings, run_flow, start_state
from ..core.params import Params
from ..core.result import FlowStop
from ..core.seeds import START_SEEDS
from ..core.solve import solve
from ..errors import GridError, OutputError, StoreError
from .executors import Executor
from .io.journal import (
    Parts,
    check_paths,
    journal_dir,
    read_record,
    record_path,
)
from .io.sidefile import DYNAMICS_KIND, part_reader, read_side, write_rows
from .io.store import read_results, versions
from .plane import row_params, state_x
from .runner import run_journalled

ALGORITHM = 1  # part of every task key: a change of the method never reuses old rows
META_KIND = DYNAMICS_KIND
FORMAT = 1
NOISY = "noisy"  # the near-uniform start with a seeded perturbation
START_NAMES = (NOISY, *(s for s in START_SEEDS if s != "uniform"))

# the settings of a dynamics run (every one is part of every task key)
DEFAULTS = {
    "t_end": 50.0,  # time limit of each flow
    "noise": 0.01,  # std of the perturbation of the noisy start's c modes (paper App. D)
    "react": 0.0,  # reaction rate k of −k (c − C) (0: the gradient flow)
    "M": 1.0,
    "tol": 1e-4,  # local-error tolerance of the time stepping
    "stat_dE": 1e-10,  # stationary: |dE/dt| ≤ stat_dE·max(1, |E|) ...
    "stat_vel": 1e-7,  # ... and RMS velocity ≤ stat_vel
    "max_steps": 20000,
    "kkt_tol": 1e-8,  # the polish's KKT tolerance (the census's)
    "e_tol": 1e-5,  # the census's branch tolerance
    # > 0: the time limit scales with the slow time scale 1/α, t_end·t_alpha_ref/α at a point
    # (``--t-scale alpha --alpha-ref A``); 0: t_end everywhere
    "t_alpha_ref": 0.0,
}
# settings that enter the task keys and the journal record only when not at their default, so
# that runs made before they existed resume
_NEW_SETTINGS = {"t_alpha_ref": 0.0}

STATUSES = (
    "matched",  # a certified minimum that is a census branch
    "new_minimum",  # a certified minimum the census does not hold
    "saddle",  # polished to a KKT point that is not a minimum: the flow slowed at a saddle
    "not_stationary",  # not stationary by t_end (or max_steps): polished anyway, not claimed
    "polish_failed",  # Newton from the end state did not converge
    "flow_failed",  # the integration stopped early (step underflow, Newton, ...)
    "no_energy",  # a reaction term: no energy, no certificate, no census match claimed
    "error",  # an exception (recorded, never raised)
)

_F, _I, _S, _B = pa.float64(), pa.int32(), pa.string(), pa.bool_()
DYNAMICS_SCHEMA = pa.schema(
    [
        ("i", _I),
        ("j", _I),
        ("x", _F),
        ("y", _F),
        ("start", _S),
        ("rng_seed", _I),
        ("noise", _F),
        ("react", _F),
        ("N_start", _I),
        ("N_end", _I),
        ("stop", _S),
        ("stationary", _B),
        ("t_final", _F),
        ("t_stationary", _F),
        ("events", _S),  # JSON list of {t, N_from, N_to, kind}
        ("n_mergers", _I),
        ("n_creations", _I),
        ("E_flow", _F),
        *[(f"flow_{k}", _F) for k in PARTS],
        ("dEdt", _F),
        ("vel", _F),
        ("E_polished", _F),
        ("N_polished", _I),
        ("polish_status", _S),
        ("polish_move", _F),  # ‖x_polished − x_end‖ modulo symmetry, relative to ‖x_polished‖
        ("stable", _B),
        ("min_eig", _F),
        ("branch_uid", _S),
        ("branch_N", _I),
        ("branch_E", _F),
        ("dE_branch", _F),
        ("d_branch", _F),  # distance modulo σ-shift/reversal to that branch, relative
        ("ground", _B),  # the branch is the census ground state of the point
        ("steps", _I),
        ("wall_s", _F),
        ("status", _S),
        ("message", _S),
        ("coef_end", pa.list_(_F)),  # the flow's end state [ĥ, κ̂, ĉ]
    ]
)
COLUMNS = [f.name for f in DYNAMICS_SCHEMA]
JOURNAL_SCHEMA = pa.schema([("task_key", _S)] + list(DYNAMICS_SCHEMA))


# ---- starts ---------------------------------------------------------------------------------
def parse_starts(spec: str) -> list[tuple[str, int | None]]:
    """The starts of ``--starts``: ``noisy:K`` (K perturbation seeds 0..K−1), ``noisy`` (one) and
    seed names, comma-separated.

    Parameters
    ----------
    spec : str
        E.g. ``"noisy:4,acorn,peanut"``.

    Returns
    -------
    list of (str, int or None)
        (start name, rng seed) in order; the seed is None for a start without noise.

    Raises
    ------
    GridError
        An unknown name, a bad count, or a start given twice.
    """
    out: list[tuple[str, int | None]] = []
    for part in (s.strip() for s in str(spec).split(",")):
        if not part:
            continue
        name, _, count = part.partition(":")
        if name == NOISY:
            try:
                n = int(count) if count else 1
            except ValueError:
                n = 0
            if n < 1:
                raise GridError(f"--starts: '{part}' needs a positive count of seeds, e.g. noisy:4")
            out += [(NOISY, k) for k in range(n)]
        elif count:
            raise GridError(f"--starts: only noisy takes a count, got '{part}'")
        elif name in START_NAMES:
            out.append((name, None))
        else:
            raise GridError(f"--starts: unknown start {name!r}; choose from {', '.join(START_NAMES)} (noisy:K)")
    if not out:
        raise GridError("--starts: no start given")
    if len(set(out)) != len(out):
        raise GridError("--starts: a start is given twice")
    return out


def check_settings(settings: dict) -> dict:
    """The settings of a run (``DEFAULTS`` with the given ones over them), validated.

    Parameters
    ----------
    settings : dict
        Overrides (None values ignored).

    Returns
    -------
    dict

    Raises
    ------
    GridError
        An unknown key or a value out of range.
    """
    s = dict(DEFAULTS)
    for k, v in settings.items():
        if k not in DEFAULTS:
            raise GridError(f"unknown dynamics setting {k!r}")
        if v is not None:
            s[k] = v
    for k, v in s.items():
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise GridError(f"--{k.replace('_', '-')} must be a finite number, got {v!r}")
        if v < 0 or (v == 0 and k not in ("react", "noise", "stat_dE", "stat_vel", "t_alpha_ref")):
            raise GridError(f"--{k.replace('_', '-')} must be {'>= 0' if k == 'react' else '> 0'}, got {v:g}")
    s["max_steps"] = int(s["max_steps"])
    return {k: (float(v) if k != "max_steps" else v) for k, v in s.items()}


# ---- one task -------------------------------------------------------------------------------
def _events(res) -> list[dict]:
    return [{"t": float(e["t"]), "N_from": e["N_from"], "N_to": e["N_to"], "kind": e["kind"]} for e in res.events]


def run_task(task: dict, settings: dict) -> dict:
    """Integrate, classify, polish, certify and match one (point, start); never raises.

    Parameters
    ----------
    task : dict
        From ``plan``: i, j, x, y, params, start, rng_seed, branches (the census's at the point).
    settings : dict
        ``check_settings``'s.

    Returns
    -------
    dict
        One ``DYNAMICS_SCHEMA`` row.
    """
    t0 = time.perf_counter()
    row: dict = {k: task[k] for k in ("i", "j", "x", "y", "start", "rng_seed")}
    row.update(noise=settings["noise"] if task["start"] == NOISY else 0.0, react=settings["react"], message="")
    try:
        _run(task, settings, row)
    except Exception as e:  # a failed solve is a recorded outcome, never a crash of the run
        row.update(status="error", message=f"{type(e).__name__}: {e}"[:300])
    row["wall_s"] = time.perf_counter() - t0
    return row


def keyed(settings: dict) -> dict:
    """The settings as they enter task keys and the journal record: those of ``_NEW_SETTINGS``
    left out at their defaults (a run made before they existed keeps its keys).

    Parameters
    ----------
    settings : dict

    Returns
    -------
    dict
    """
    return {k: v for k, v in settings.items() if not (k in _NEW_SETTINGS and v == _NEW_SETTINGS[k])}


def t_limit(settings: dict, alpha: float) -> float:
    """The time limit of a flow at ``alpha``: t_end, or t_end·α_ref/α with ``t_alpha_ref`` = α_ref > 0.

    The slow (Cahn–Hilliard) time scale goes like 1/(Mα): scaled, every point gets the same
    limit in units of its own coarsening time.

    Parameters
    ----------
    settings : dict
        ``check_settings``'s.
    alpha : float

    Returns
    -------
    float
    """
    ref = settings.get("t_alpha_ref", 0.0)
    # t_lim = t_end · α_ref / α
    return settings["t_end"] * ref / alpha if ref > 0 else settings["t_end"]


def flow_settings(settings: dict, alpha: float | None = None):
    """The ``FlowSettings`` of a dynamics run (no snapshots kept).

    Parameters
    ----------
    settings : dict
    alpha : float, optional
        The point's α, for a time limit scaled by it (``t_limit``); None: ``t_end`` as given.

    Returns
    -------
    FlowSettings
    """
    return FlowSettings(
        M=settings["M"],
        t_end=settings["t_end"] if alpha is None else t_limit(settings, alpha),
        tol=settings["tol"],
        stat_dE=settings["stat_dE"],
        stat_vel=settings["stat_vel"],
        max_steps=settings["max_steps"],
        snapshots=0,
        react=settings["react"],
    )


def _run(task: dict, settings: dict, row: dict) -> None:
    p = Params(**task["params"])
    nc = p.n_coef
    if task["start"] == NOISY:
        x0 = start_state(p, "uniform", perturb=settings["noise"], rng_seed=int(task["rng_seed"]))
    else:
        x0 = start_state(p, task["start"])
    res = run_flow(p, x0, flow_settings(settings, p.alpha))
    s = res.series
    ev = _events(res)
    stationary = res.stop == FlowStop.STATIONARY
    row.update(
        N_start=int(s["N"][0]),
        N_end=int(s["N"][-1]),
        stop=str(res.stop),
        stationary=stationary,
        t_final=float(s["t"][-1]),
        t_stationary=float(s["t"][-1]) if stationary else None,
        events=json.dumps(ev),
        n_mergers=sum(e["kind"] == "merger" for e in ev),
        n_creations=sum(e["kind"] == "creation" for e in ev),
        E_flow=float(s["E"][-1]),
        dEdt=float(s["dEdt"][-1]),
        vel=float(s["vel"][-1]),
        steps=int(res.stats["steps"]),
        coef_end=[float(v) for v in res.x],
        **{f"flow_{k}": float(s[k][-1]) for k in PARTS},
    )
    if settings["react"] > 0:
        row.update(status="no_energy", message="a reaction term: no energy is minimised, no certificate claimed")
        return
    if res.stop not in (FlowStop.STATIONARY, FlowStop.T_END, FlowStop.MAX_STEPS):
        row.update(status="flow_failed", message=f"the flow stopped early ({res.stop})")
        return
    sol = solve(p, res.x, tol=settings["kkt_tol"], max_escapes=0, estimate_error=False)
    row.update(polish_status=str(sol.status))
    if not sol.result.success:
        row.update(status="polish_failed", message=f"Newton from the end state: {sol.status}")
        return
    xp = sol.x
    row.update(
        E_polished=float(sol.E),
        N_polished=int(sol.info["N"]),
        polish_move=float(distance(res.x, xp, nc) / max(np.linalg.norm(xp), 1e-300)),
        stable=bool(sol.stable),
        min_eig=float(sol.min_eig),
    )
    if not stationary:
        status = "not_stationary"
    elif not sol.stable:
        status = "saddle"
    else:
        status = "new_minimum"
    E, N = float(sol.E), int(sol.info["N"])
    best = None
    for b in task["branches"]:
        dE = abs(b["E"] - E)
        if b["N"] == N and dE <= settings["e_tol"] * max(1.0, abs(E)) and (best is None or dE < best[1]):
            best = (b, dE)
    if best is not None:
        b, dE = best
        xb = np.asarray(b["x"], float)
        row.update(
            branch_uid=b["uid"],
            branch_N=b["N"],
            branch_E=b["E"],
            dE_branch=E - b["E"],
            d_branch=float(distance(xp, xb, nc) / max(np.linalg.norm(xb), 1e-300)) if xb.size == xp.size else None,
            ground=bool(b["ground"]),
        )
        if status == "new_minimum":
            status = "matched"
    row["status"] = status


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


# ---- planning -------------------------------------------------------------------------------
def census_branches(df, grid) -> dict[tuple[int, int], list[dict]]:
    """The census branches at every point of ``grid``: {(i, j): [{uid, N, E, x, ground}]}.

    The census must be of the same plane: its rows' (i, j) are looked up by the axis values,
    and every parameter of a row must equal the grid's at that point (resolution included).

    Parameters
    ----------
    df : pandas.DataFrame
        The census's branch table (``read_results``).
    grid : sweep.grid.Grid

    Returns
    -------
    dict

    Raises
    ------
    GridError
        A census row whose parameters differ from the grid's at its point.
    """
    out: dict[tuple[int, int], list[dict]] = {pt: [] for pt in grid.points()}
    xv = np.asarray(grid.x_values, float)
    yv = np.asarray(grid.y_values, float)
    for _, r in df.iterrows():
        pr = row_params(r)
        a, b = float(getattr(pr, grid.x_axis)), float(getattr(pr, grid.y_axis))
        ii = np.flatnonzero(np.isclose(xv, a, rtol=1e-12, atol=0))
        jj = np.flatnonzero(np.isclose(yv, b, rtol=1e-12, atol=0))
        if not (ii.size and jj.size):
            continue  # a point of the census outside this grid
        i, j = int(ii[0]), int(jj[0])
        mine = grid.params(i, j).to_dict()
        theirs = pr.to_dict()
        diff = [k for k in mine if k in theirs and mine[k] != theirs[k]]
        if diff:
            # a census of the default --nmode auto holds each branch at its own N_mode; the flows
            # integrate at one N_mode per grid
            hint = (
                f"; the flows run at one N_mode: make the census with --nmode {mine['nmode']} (one made"
                " with --nmode auto, the default off the grid files, holds each branch at its own)"
                if "nmode" in diff
                else ""
            )
            raise GridError(
                f"the census differs from this grid at {grid.x_axis}={a:g}, {grid.y_axis}={b:g}: "
                + ", ".join(f"{k} {theirs[k]} (census) vs {mine[k]}" for k in diff)
                + hint
            )
        out[(i, j)].append({"uid": str(r["branch_uid"]), "N": int(r["N"]), "E": float(r["E"]), "x": state_x(r)})
    for lst in out.values():
        lst.sort(key=lambda b: b["E"])
        for k, b in enumerate(lst):
            b["ground"] = k == 0
    return out


def plan(grid, starts: list[tuple[str, int | None]], settings: dict, branches: dict) -> list[dict]:
    """The tasks of a dynamics run, point by point (x index, then y), start by start.

    Parameters
    ----------
    grid : sweep.grid.Grid
    starts : list of (str, int or None)
        ``parse_starts``'s.
    settings : dict
        ``check_settings``'s (part of every key).
    branches : dict
        ``census_branches``'s (each task carries its point's list; part of its key).

    Returns
    -------
    list of dict
    """
    tasks = []
    for i, j in grid.points():
        p = grid.params(i, j)
        brs = [{**b, "x": [float(v) for v in b["x"]]} for b in branches.get((i, j), [])]
        for name, seed in starts:
            t = {
                "i": i,
                "j": j,
                "x": float(grid.x_values[i]),
                "y": float(grid.y_values[j]),
                "params": p.to_dict(),
                "start": name,
                "rng_seed": seed,
                "branches": brs,
            }
            ident = {k: v for k, v in t.items() if k != "branches"}
            ident["branches"] = [(b["uid"], b["N"], b["E"]) for b in brs]
            ident.update(settings=keyed(settings), algorithm=ALGORITHM)
            t["key"] = hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:20]
            tasks.append(t)
    return tasks


# ---- the file -------------------------------------------------------------------------------
def journal_parts(out: str | Path) -> Parts:
    """The journal of a dynamics file, ``OUT.journal/`` (one part per finished batch).

    Parameters
    ----------
    out : str or Path

    Returns
    -------
    Parts
    """
    return Parts(out, JOURNAL_SCHEMA, part_reader(JOURNAL_SCHEMA))


def write_dynamics(path: str | Path, rows: list[dict], meta: dict) -> None:
    """Write the dynamics file atomically (``DYNAMICS_SCHEMA``; provenance under ``loopsweep``).

    Parameters
    ----------
    path : str or Path
    rows : list of dict
    meta : dict
    """
    write_rows(path, rows, DYNAMICS_SCHEMA, meta, META_KIND, FORMAT)


def read_dynamics(path: str | Path):
    """A dynamics file's rows and provenance.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    (pandas.DataFrame, dict)

    Raises
    ------
    StoreError
        Not a loopsweep dynamics file, or a damaged one.
    """
    return read_side(path, "dynamics", META_KIND, (FORMAT,), "loopsweep dynamics")


# ---- the run --------------------------------------------------------------------------------
@dataclass
class DynamicsSummary:
    """What a ``run`` did."""

    tasks: int = 0
    solved: int = 0
    reused: int = 0
    by_status: dict = field(default_factory=dict)
    wall_s: float = 0.0
    output: str = ""


def journal_config(grid, starts, settings: dict, census_hash: str) -> dict:
    """What a dynamics journal is of (its record ``OUT.journal.json``).

    Parameters
    ----------
    grid : sweep.grid.Grid
    starts : list
    settings : dict
    census_hash : str
        The census's configuration hash ("" without one).

    Returns
    -------
    dict
    """
    cfg = grid.config()
    return {
        "kind": META_KIND,
        "x_axis": cfg["x_axis"],
        "y_axis": cfg["y_axis"],
        "x_values": cfg["x_values"],
        "y_values": cfg["y_values"],
        "fixed": cfg["fixed"],
        "starts": [list(s) for s in starts],
        "settings": keyed(settings),
        "census": census_hash,
        "algorithm": ALGORITHM,
    }


def run(
    grid,
    out: str | Path,
    starts: list[tuple[str, int | None]],
    settings: dict,
    census: str | Path | None,
    executor: Executor | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> DynamicsSummary:
    """Run (or resume) the dynamics sweep of ``grid`` into ``out``.

    Parameters
    ----------
    grid : sweep.grid.Grid
    out : str or Path
        The dynamics file (Parquet; journal ``OUT.journal/``, lock ``OUT.lock`` beside it).
    starts : list of (str, int or None)
    settings : dict
        ``check_settings``'s.
    census : str or Path or None
        A results store of the same grid to match against (None: no census, nothing matched).
    executor : Executor, optional
        Default serial.
    progress : callable, optional
        ``progress(total, initial)`` → an object with ``update(n)`` and ``close()``.

    Returns
    -------
    DynamicsSummary

    Raises
    ------
    OutputError, StoreError, GridError
        Bad input, before anything is integrated.
    """
    t0 = time.perf_counter()
    out = Path(out)
    check_paths(out, hint="-o dynamics.parquet")
    if out.exists():
        try:
            read_dynamics(out)
        except StoreError as e:
            raise OutputError(f"{e}; refusing to overwrite it (choose another -o)") from None
    branches: dict = {}
    chash = ""
    if census is not None:
        df, meta = read_results(census)
        chash = str(meta.get("config_hash", ""))
        branches = census_branches(df, grid)
    tasks = plan(grid, starts, settings, branches)
    config = journal_config(grid, starts, settings, chash)
    stored = read_record(out)
    if stored is not None and stored["config"] != config:
        raise OutputError(
            f"{journal_dir(out)} holds a dynamics run of another grid, starts, settings or census; choose another -o, "
            f"or delete it and {record_path(out).name} to start over"
        )
    summ = DynamicsSummary(tasks=len(tasks), output=str(out))
    keys = [t["key"] for t in tasks]

    def write(rows: list[dict]) -> None:
        summ.by_status = dict(Counter(r["status"] for r in rows))
        summ.wall_s = time.perf_counter() - t0
        md = {
            **config,
            "census_file": None if census is None else str(census),
            "by_status": summ.by_status,
            "task_keys": keys,
            "versions": versions(),
            "certified": settings["react"] == 0,
        }
        write_dynamics(out, rows, md)

    summ.reused, summ.solved = run_journalled(
        out, tasks, settings, journal_parts(out), config, stored, run_chunk, COLUMNS, write, executor, progress
    )
    return summ


# ---- what a file holds (``loopsweep info``) --------------------------------------------------
def _starts_text(starts: list) -> str:
    """``[["noisy", 0], ["noisy", 1], ["acorn", None]]`` → ``noisy:2, acorn`` (as ``--starts`` takes it)."""
    names = [str(s[0]) for s in starts]
    out = []
    for name in dict.fromkeys(names):
        k = names.count(name)
        out.append(f"{name}:{k}" if name == NOISY and k > 1 else name)
    return ",".join(out)


def dynamics_info(path: str | Path) -> dict:
    """A summary of one dynamics file: its plane, starts, settings, census and outcome counts.

    Parameters
    ----------
    path : str or Path
        The dynamics file (``read_dynamics``; its journal ``OUT.journal/`` is looked for, not read).

    Returns
    -------
    dict
        JSON-serialisable: ``path, kind`` ("dynamics"), ``axes`` (two dicts: name, count, min,
        max), ``points, fixed, starts`` (as ``--starts`` takes them), ``starts_per_point,
        settings, react, certified`` (False with a reaction term: no energy, no certificate),
        ``census_file, census_hash, flows, stationary, not_stationary, matched, by_status``
        (``STATUSES`` order), ``N_end`` (N of the end states → count), ``ground`` (matched
        endpoints in the point's ground state), ``journal`` (whether ``OUT.journal/`` is
        beside the file), ``versions``.

    Raises
    ------
    StoreError
        Not a loopsweep dynamics file, or a damaged one.
    """
    df, meta = read_dynamics(path)
    xv, yv = [float(v) for v in meta.get("x_values", [])], [float(v) for v in meta.get("y_values", [])]

    def axis(name, vals):
        return {"name": name, "count": len(vals), "min": min(vals, default=None), "max": max(vals, default=None)}

    starts = meta.get("starts", [])
    status = Counter(df["status"].astype(str)) if len(df) else Counter()
    stationary = int(df["stationary"].fillna(False).astype(bool).sum()) if len(df) else 0
    matched = df["status"] == "matched"
    settings = meta.get("settings", {})
    return {
        "path": str(path),
        "kind": META_KIND,
        "axes": [axis(meta.get("x_axis"), xv), axis(meta.get("y_axis"), yv)],
        "points": len(xv) * len(yv),
        "fixed": meta.get("fixed", {}),
        "starts": _starts_text(starts),
        "starts_per_point": len(starts),
        "settings": settings,
        "react": float(settings.get("react", 0.0)),
        "certified": bool(meta.get("certified")),
        "census_file": meta.get("census_file"),
        "census_hash": meta.get("census", ""),
        "flows": len(df),
        "stationary": stationary,
        "not_stationary": len(df) - stationary,
        "matched": int(matched.sum()),
        "ground": int((matched & df["ground"].fillna(False).astype(bool)).sum()) if len(df) else 0,
        "by_status": {k: status[k] for k in (*STATUSES, *sorted(set(status) - set(STATUSES))) if status[k]},
        "N_end": {int(k): int(v) for k, v in sorted(Counter(df["N_end"].dropna().astype(int)).items())},
        "journal": journal_dir(path).is_dir(),
        "versions": meta.get("versions", {}),
    }
