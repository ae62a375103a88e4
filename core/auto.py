"""Resolution chosen per scene: ``solve_auto`` climbs an N_mode ladder until the error estimate
(core.errorest) meets a relative tolerance, each rung warm-started from the previous one.

Ladder 16, 24, 32, 48, 64, 96, 128, 192, 256 (ratios ≤ 1.5, so a prolonged solution is a
good start and each rung costs at most ~3.4× the previous one's factorisations).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ..errors import ParamError
from .errorest import error_estimate, prolong
from .newton import EarlyStop
from .params import Params
from .solve import Solution, needs_refinement, refine_certificate, solve
from .stability import EIG_REL

LADDER = (16, 24, 32, 48, 64, 96, 128, 192, 256)


class AutoResult(NamedTuple):
    """The outcome of ``solve_auto``: the solution at the rung used, its E_error, and the climb."""

    solution: Solution  # at the rung used
    E_error: float
    nmode: int
    status: str  # "converged" (E_error ≤ rtol), "rtol_not_met" (top of the ladder), or the solve's failure
    history: list  # (nmode, E, E_error, status) per rung tried


def solve_auto(
    p: Params,
    start="circle",
    rtol: float = 1e-6,
    ladder: tuple[int, ...] = LADDER,
    solve_kw: dict | None = None,
    nx_ratio: int = 4,
    stop_for: Callable[[Params], EarlyStop | None] | None = None,
) -> AutoResult:
    """Solve at the smallest rung of the N_mode ladder whose E_error ≤ rtol.

    Parameters
    ----------
    p : Params
        Model parameters; its nmode/nx are replaced by the ladder's (nx = nx_ratio·nmode).
    start : str or ndarray
        Seed name or coefficient vector for the first rung.
    rtol : float
        Target relative energy error.
    ladder : tuple of int
        Increasing N_mode values.
    solve_kw : dict, optional
        Passed to ``core.solve.solve`` (solver, tol, max_escapes, certify, refine).  The
        certificate's re-check at a finer resolution (``refine``, default on) runs once, on the
        rung used, not on every rung.
    nx_ratio : int
        Quadrature points per mode on every rung.
    stop_for : callable, optional
        ``stop_for(q)`` → the early stop (``core.newton.EarlyStop``) of the rung at parameters q
        (e.g. ``core.distance.NearKnown`` on known states resampled to that rung), or None; a
        rung stopped early ends the climb with status "duplicate".

    Returns
    -------
    AutoResult
        The solution at the rung used with its E_error.  Each rung after the first starts
        from the previous rung's solution prolonged (zero-padded) to it, not from the seed.
        status "rtol_not_met" when the top rung's E_error still exceeds rtol; a failed solve
        (status other than converged) stops the climb with that status.  The solution's
        ``wall_s`` is the whole climb (every rung, its error estimates and the re-check) and
        its ``rungs`` every N_mode solved at, in order.
    """
    kw = dict(solve_kw or {})
    refine = bool(kw.pop("refine", True))
    hist: list[tuple] = []
    x = start
    sol = None
    err = float("nan")
    t0 = time.perf_counter()

    def done(sol: Solution, err: float, n: int, status: str) -> AutoResult:
        if refine and sol.stable and needs_refinement(sol.min_eig, sol.info.get("eig_tol", np.nan) / EIG_REL, err):
            sol.refined = refine_certificate(sol.params, sol.x, sol.info.get("N"), sol.E, kw.get("solver", "newton"),
                                             kw.get("tol", 1e-8))  # fmt: skip
        sol.wall_s = time.perf_counter() - t0  # issue 23: the whole climb, not its last rung
        sol.rungs = tuple(int(h[0]) for h in hist)
        return AutoResult(sol, err, n, status, hist)

    for n in ladder:
        q = p.with_(nmode=int(n), nx=nx_ratio * int(n))
        if not isinstance(x, str):
            x, _ = prolong(x, sol.params if sol is not None else p, q.nmode, q.nx)
        sol = solve(q, x, **kw, refine=False, stop=stop_for(q) if stop_for is not None else None)
        if sol.status != "converged":
            hist.append((n, sol.E, float("nan"), sol.status))
            return done(sol, float("nan"), n, sol.status)
        err = sol.info.get("E_error", float("nan"))
        if not np.isfinite(err):
            err = error_estimate(sol.x, q, sol.E).E_error
        hist.append((n, sol.E, err, sol.status))
        if err <= rtol:
            return done(sol, err, n, "converged")
        x = sol.x
    if sol is None:  # an empty ladder
        raise ParamError("the N_mode ladder is empty")
    return done(sol, err, sol.params.nmode, "rtol_not_met")
