"""One unit of sweep work: a start at a grid point → one attempt row.

A task is a plain dict (picklable, cheap to ship to a worker):
    key        content hash of (point, start, source branch) — the journal key and the RNG seed
    params     the point's Params as a dict;  i, j, point_id, x_value, y_value
    start      "seed:<name>", "neighbour", "verify" (re-solve a branch at a finer N_mode) or
               "deflation" (from "seed" or x0, with the states in "deflate" deflated)
    x0         the source branch's coefficients (warm starts only)
    E0         (verify tasks) the branch's energy: the re-solve stops, status "duplicate", once
               its energy is below ``core.solve.moved_floor(E0)`` (it has moved)
    source     (i, j, uid) of the source branch, or (-1, -1, "")
    pass       the pass number
    seed, kick, deflate  (deflation tasks only) the seed name or None; the c-mode kick [k, a]
               off a known branch or None (``core.deflation.kick_start``); the point's
               known branches
    known, e_tol   (neighbour and deflation tasks, optional) the branches the point held when the pass
               was issued, as [uid, N, E, coefficients], and the duplicate test's tolerance:
               the solve stops early (status "duplicate") once its iterate is in the basin of
               one of them (``core.distance.NearKnown``), and a converged minimum that matches
               one by the census's duplicate test (``core.distance.same_branch``) gets no
               E_error (it cannot join the census; issue 14)

Warm starts are made constraint-compliant at the centre's parameters (``core.seeds.comply``)
and then perturbed by a Gaussian of standard deviation ``perturbation`` on the non-zero
c modes (paper App. D), drawn from an RNG seeded by the task key: a rerun is bit-for-bit
the same whatever the number of workers.
"""

from __future__ import annotations

import hashlib
import json
import time

import numpy as np

from ..core import record
from ..core.auto import LADDER, solve_auto
from ..core.distance import NearKnown, same_branch
from ..core.errorest import error_estimate, prolong
from ..core.newton import EnergyBelow
from ..core.params import PARAMETERS, Params
from ..core.seeds import comply
from ..core.solve import Solution, moved_floor, set_error, solve
from ..core.state import resample

# the statuses of a solved state: "rtol_not_met" (--nmode auto) is a converged, certified
# solution at the top of the N_mode ladder whose E_error still exceeds rtol — kept, flagged
SOLVED = ("converged", "rtol_not_met")
# a warm start stopped early in the basin of a branch its point already holds (issue 14):
# neither a failure nor a saddle, and never a new branch
DUPLICATE = "duplicate"


# -- a coarse start for the slowest seed (issue 14) -------------------------------------------
# The polygon seed (N = 6, a 3-fold c modulation) starts farthest from every equilibrium: on the
# paper's (α, C) census its cold solves take a median 58 ms against 10–12 ms for the other seeds,
# most of it in saddle escapes.  Solved first at half the N_mode (and half the quadrature points:
# the same de-aliasing), certified and escaped there, then from that minimum prolonged to the
# task's N_mode, it ended in the same state at all 220 points of that plane (the same N and
# stability, E within 1e-9) in 30 % less time (16.2 s -> 11.4 s on one core).  The acorn and
# peanut seeds gain nothing that way, and the acorn ends on another branch at 7 of the 220 points,
# so only the polygon starts coarse.  The coarse level must still resolve the interfaces:
# ε·N_mode/2 ≥ COARSE_RESOLVED (ε = 0.05 at N_mode 16, the coarsest level measured).  The
# coarse path is trusted only where it leads to a clean minimum at the task's N_mode
# (converged, stable, not marginal); otherwise the seed is solved at the task's N_mode as
# without it (in the census the coarse path once ended on a marginal N = 6 state, min_eig
# −2e-7 after two escapes, where the direct solve reaches the N = 4 minimum).
COARSE_SEEDS = ("polygon",)
COARSE_RESOLVED = 0.8


def solve_seed(p: Params, name: str, kw: dict) -> Solution:
    """``core.solve.solve`` from the seed ``name`` at p, through a coarse start where it pays
    (COARSE_SEEDS, the comment above); no E_error.

    Parameters
    ----------
    p : Params
        The task's parameters.
    name : str
        The seed.
    kw : dict
        ``solve`` keywords (solver, tol, max_escapes).

    Returns
    -------
    Solution
        The solve at p.  Its wall time and saddle escapes include those of the coarse stage
        (and of a polish that was rejected); its iterations are those of its last minimisation
        at p, as for any solve; the end of its message says how the coarse start went.
    """
    nc = p.nmode // 2
    if name not in COARSE_SEEDS or p.nmode % 2 or p.nx % 2 or p.eps * nc < COARSE_RESOLVED:
        return solve(p, name, estimate_error=False, **kw)
    q = p.with_(nmode=nc, nx=p.nx // 2)  # nx/N_mode kept, so q is de-aliased where p is
    t0 = time.perf_counter()
    escapes, why = 0, ""
    try:
        c = solve(q, name, estimate_error=False, **kw)
        escapes += c.escapes
        if not (c.result.success and c.stable):
            why = f"the coarse solve ended {c.status}" if not c.result.success else "the coarse solve ended on a saddle"
        else:
            sol = solve(p, prolong(c.x, q, p.nmode, p.nx)[0], estimate_error=False, **kw)
            escapes += sol.escapes
            if sol.result.success and sol.stable and not sol.info.get("marginal"):
                sol.wall_s = time.perf_counter() - t0
                sol.escapes = escapes
                sol.result.message += (
                    f" (from the seed's minimum at N_mode {nc}: {c.result.nit} iterations, {c.escapes} escapes there)"
                )
                return sol
            why = "its polished state is " + (
                "marginal" if sol.info.get("marginal") else f"{sol.status}, not a minimum"
            )
    except Exception as e:  # the coarse start is an optimisation: any failure of it falls back
        why = f"{type(e).__name__}: {e}"[:80]
    sol = solve(p, name, estimate_error=False, **kw)
    sol.wall_s = time.perf_counter() - t0
    sol.escapes += escapes
    sol.result.message += f" (a start from the seed's minimum at N_mode {nc} was rejected: {why})"
    return sol


def is_known(N, E, x, known: list, e_tol: float) -> bool:
    """The census's duplicate test against a point's known branches (``core.distance.same_branch``).

    Parameters
    ----------
    N : int or None
        The solution's interface count.
    E : float
        Its energy.
    x : ndarray
        Its coefficients.
    known : list
        [uid, N, E, coefficients] of each known branch.
    e_tol : float
        Relative energy tolerance of the pre-filter.

    Returns
    -------
    bool
        Some known branch has the same N, |ΔE| ≤ e_tol·max(1, |E|) and is the same state
        modulo shift and reversal.
    """
    return any(same_branch(N, E, x, kN, kE, np.asarray(kx, float), e_tol) for _, kN, kE, kx in known)


def point_id(p: Params, rtol: float | None = None) -> str:
    """The content-addressed id of a parameter point: hash of its sorted-JSON ``Params``.

    Parameters
    ----------
    p : Params
    rtol : float, optional
        With ``--nmode auto``: the point's identity is (its model parameters, "auto", rtol),
        never the rung a solve ends on (p's nmode/nx are placeholders then).

    Returns
    -------
    str
        12 hex digits of the SHA-256.
    """
    d = p.to_dict()
    if rtol is not None:
        d.update(nmode="auto", nx=None, rtol=float(rtol))
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]


def start_rung(nmode: int, ladder: tuple[int, ...] = LADDER) -> int:
    """Where a warm start's climb begins: the rung just below the source's N_mode.

    One rung below (not the source's own) so that the resolution may fall back where the
    scene is easier than at the neighbour; the first rung if there is none below.

    Parameters
    ----------
    nmode : int
        The source branch's N_mode.
    ladder : tuple of int

    Returns
    -------
    int
        An index into ``ladder``.
    """
    below = [k for k, n in enumerate(ladder) if n < nmode]
    return below[-1] if below else 0


def task_key(pid: str, start: str, source_uid: str) -> str:
    """The journal key of one solve: its point, its start and the branch it starts from.

    Parameters
    ----------
    pid : str
        ``point_id`` of the point (resolution included).
    start : str
        ``seed:NAME``, ``neighbour`` or ``verify``.
    source_uid : str
        The uid of the branch it warm-starts from ('' for a seed).

    Returns
    -------
    str
        20 hex digits of the SHA-256; it also seeds the task's random perturbation.
    """
    return hashlib.sha256(f"{pid}|{start}|{source_uid}".encode()).hexdigest()[:20]


def run_task(task: dict, settings: dict) -> dict:
    """Solve one task (never raises for a numerical failure: that is a row with a status).

    Parameters
    ----------
    task : dict
        From ``Census.task``: key, point, parameters, start, source and warm-start state.
    settings : dict
        solver, tol, perturbation, max_escapes; rtol (not None: ``--nmode auto``, the task
        climbs ``core.auto.LADDER`` with ``solve_auto``; a verify task stays at its N_mode).

    Returns
    -------
    dict
        One attempt row of the journal (schema in ``sweep.io.store``).
    """
    p = Params(**task["params"])
    si, sj, suid = task["source"]
    if not suid:  # a seed has no source branch: nulls, not (-1, -1, "")
        si = sj = suid = None
    base = {
        "task_key": task["key"],
        "point_id": task["point_id"],
        "i": task["i"],
        "j": task["j"],
        "x_value": task["x_value"],
        "y_value": task["y_value"],
        **{q.name: getattr(p, q.name) for q in PARAMETERS},
        "found_by": task["start"],
        "source_i": si,
        "source_j": sj,
        "source_uid": suid,
        "pass": task["pass"],
        "solver": settings["solver"],
    }
    rtol = settings.get("rtol")
    auto = rtol is not None and task["start"] != "verify"
    ladder = LADDER
    status = None
    try:
        escapes = settings["max_escapes"]
        deflate = tuple(np.asarray(r, float) for r in task.get("deflate") or ())
        if auto and not task["start"].startswith("seed:"):
            # --nmode auto: the neighbour's coefficients restricted/prolonged to the rung just
            # below its N_mode, where the climb starts
            x = np.asarray(task["x0"], float)
            ladder = LADDER[start_rung((x.size // 3 - 1) // 2) :]
            p = p.with_(nmode=ladder[0], nx=4 * ladder[0])
            task = {**task, "x0": resample(x, x.size // 3, p.nmode)}
        if task["start"].startswith("seed:"):
            start = task["start"][5:]
        elif task["start"] == "deflation" and task.get("seed"):
            start = task["seed"]
        elif task["start"] == "verify":
            # the branch's own coefficients, zero-padded to the finer resolution; no
            # perturbation and no saddle escape: the question is whether it stays put
            x = np.asarray(task["x0"], float)
            start = resample(x, x.size // 3, p.nmode)
            escapes = 0
        else:
            x0 = comply(np.asarray(task["x0"], float), p)
            # a deflation task starts from the neighbour's coefficients as they are: the
            # deflation (or, for a start that is a known branch, the kick) breaks the symmetry
            # the perturbation is there for, and the perturbation is what made the plain
            # neighbour solves from the low-h uniform branches at α = 1024 pinch (README)
            std = 0.0 if task["start"] == "deflation" else settings["perturbation"]
            if std > 0:
                rng = np.random.default_rng(int(task["key"], 16))
                nc = p.n_coef
                x0[2 * nc + 1 : 3 * nc] += rng.normal(0.0, std, nc - 1)
            start = x0
        # no certificate re-check inside a task: the census re-checks each branch once, in its
        # resolution check (sweep.strategy.ResolutionCheck), not every copy of it
        kw = {"solver": settings["solver"], "tol": settings["tol"], "max_escapes": escapes, "refine": False}
        known = task.get("known") or []
        kick = task.get("kick")
        kick = None if kick is None else (int(kick[0]), float(kick[1]))
        if auto:
            # a neighbour warm start stops early in a known branch's basin on any rung: the
            # known states resampled to the rung (issue 25; without it every neighbour task
            # climbed to convergence, 1.9x the fixed-32 census's time at ε = 0.05)
            stop_for = None
            if known and task["start"] == "neighbour":

                def stop_for(q: Params) -> NearKnown:
                    xs = [resample(np.asarray(k[3], float), len(k[3]) // 3, q.nmode) for k in known]
                    return NearKnown(xs, [k[0] for k in known], q.n_coef)

            # deflation and the N_mode ladder are not combined: a deflated task solves at its rung
            a = solve_auto(
                p, start, rtol, ladder=ladder, solve_kw={**kw, "deflate": deflate, "kick": kick}, stop_for=stop_for
            )
            sol, status = a.solution, a.status  # the row's nmode, nx: the rung used (sol.params)
        else:
            stop = None
            # neighbour warm starts, and the plain phase of a deflation task (its known
            # branches are the deflated states)
            if known and task["start"] in ("neighbour", "deflation"):
                stop = NearKnown([k[3] for k in known], [k[0] for k in known], p.n_coef)
            # the resolution check stops once the re-solve has moved (core.solve.moved_floor)
            if task["start"] == "verify" and task.get("E0") is not None:
                stop = EnergyBelow(moved_floor(float(task["E0"])))
            # E_error only for a solve that can become a branch (below), not inside solve
            if task["start"].startswith("seed:"):
                sol = solve_seed(p, start, kw)
            else:
                sol = solve(p, start, deflate=deflate, stop=stop, kick=kick, estimate_error=False, **kw)
            res = sol.result
            if (
                res.success
                and sol.stable
                and task["start"] != "verify"  # the resolution check records no E_error
                and not (known and is_known(sol.info.get("N"), res.energies["E"], res.x, known, task["e_tol"]))
            ):
                est = error_estimate(res.x, sol.params, res.energies["E"])
                set_error(sol.info, est.E_error)
    except Exception as e:  # a failed solve is an outcome, never a crash of the sweep
        return {**base, **_empty(), "status": "error", "message": f"{type(e).__name__}: {e}"[:300]}
    row = {**base, **record.nulls(record.values(sol, record.JOURNAL)), "message": sol.result.message[:300]}
    if status is not None:
        row["status"] = status
    return row


def run_chunk(tasks: list[dict], settings: dict) -> list[dict]:
    """``run_task`` over a batch (the unit an executor ships to a worker).

    Parameters
    ----------
    tasks : list of dict
    settings : dict

    Returns
    -------
    list of dict
        The attempt rows, in task order.
    """
    return [run_task(t, settings) for t in tasks]


def _empty() -> dict:
    """The fields of an attempt that raised: nothing was computed, so nulls (not sentinels),
    and False/0 for the flags and counters (``core.record.Field.empty``)."""
    return record.empty(record.JOURNAL)
