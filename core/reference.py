"""Reference solvers from SciPy, kept to check and to benchmark the default Newton SQP.

trust-constr        the paper's method (Sec. IV A) with the exact Hessians of E and of the
                    constraints (``hess`` and ``NonlinearConstraint.hess``)
trust-constr-bfgs   the same with quasi-Newton (BFGS) Hessians, as many users would run it
slsqp               SciPy SLSQP; the objective is scaled by 1/max(1, |E(x0)|), without
                    which its first step leaves h > 0 and diverges

None of them keeps h > 0: from a uniform seed trust-constr and SLSQP can step to h < 0,
where E is unbounded below, and "converge" to E → −∞ or NaN.  Such a run is reported
with status ``h_nonpositive`` or ``nan`` by ``Result.finish``, never as converged.

Each is registered once at the bottom of this module (``solvers.register``).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from scipy.optimize import BFGS, NonlinearConstraint, minimize

from .energy import energy_hess
from .newton import project
from .problem import Problem
from .result import Result, Status
from .solvers import SolverDef, register

MAX_ITER = 3000

# one SciPy run: (prob, projected start, tol, max_iter) -> (OptimizeResult, status, iterations)
ScipyRun = Callable[[Problem, np.ndarray, float, int], tuple[Any, Status, int]]


def _trust_constr(prob: Problem, x: np.ndarray, tol: float, max_iter: int, exact: bool) -> tuple[Any, Status, int]:
    p = prob.p
    con = NonlinearConstraint(
        prob.constraints,
        0.0,
        0.0,
        jac=prob.jacobian,
        hess=(lambda x, v: prob.constraint_hess(x, v)) if exact else BFGS(),
    )
    r = minimize(
        prob.energy_grad,
        x,
        jac=True,
        method="trust-constr",
        hess=(lambda x: energy_hess(x, p)) if exact else BFGS(),
        constraints=[con],
        options={"gtol": tol, "xtol": 1e-14, "maxiter": max_iter},
    )
    status = Status.CONVERGED if r.status in (1, 2) else (Status.MAX_ITER if r.status == 0 else Status.SOLVER_ERROR)
    return r, status, int(r.nit)


def _slsqp(prob: Problem, x: np.ndarray, tol: float, max_iter: int) -> tuple[Any, Status, int]:
    scale = 1.0 / max(1.0, abs(prob.energy(x)))

    def fg(z):
        E, g = prob.energy_grad(z)
        return E * scale, g * scale

    r = minimize(
        fg,
        x,
        jac=True,
        method="SLSQP",
        constraints=[{"type": "eq", "fun": prob.constraints, "jac": prob.jacobian}],
        options={"ftol": tol * 1e-4, "maxiter": max_iter},
    )
    status = Status.CONVERGED if r.status == 0 else (Status.MAX_ITER if r.status == 9 else Status.SOLVER_ERROR)
    return r, status, int(r.nit)


def scipy_solve(prob: Problem, x0: np.ndarray, method: ScipyRun, tol: float = 1e-8, max_iter: int = MAX_ITER) -> Result:
    """Run one SciPy method from x0 (projected first) and hold it to our convergence test.

    Parameters
    ----------
    prob : Problem
        The program.
    x0 : ndarray
        Start.
    method : callable
        ``method(prob, x, tol, max_iter)`` → (OptimizeResult, status, iterations), e.g.
        ``_slsqp``.
    tol : float
        KKT tolerance handed to SciPy; a "converged" run with KKT > 10·tol or a residual
        > 1e-8 is reported as not_converged.
    max_iter : int
        Iteration limit.

    Returns
    -------
    Result
    """
    t0 = time.perf_counter()
    x, ok = project(prob, x0)
    if not ok:
        return Result.failed(x, Status.INFEASIBLE, "could not project the start onto the constraints", prob, t0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            r, status, nit = method(prob, x, tol, max_iter)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as e:
            return Result.failed(x, Status.SOLVER_ERROR, f"{type(e).__name__}: {e}", prob, t0)
    res = Result.finish(r.x, status, str(r.message), nit, prob, t0)
    # trust-constr and SLSQP stop on their own (scaled) criteria; hold them to ours within a
    # decade (KKT ≤ 10·tol, residual ≤ 1e-8), else report "not_converged"
    if res.status == Status.CONVERGED and (res.kkt > 10 * tol or res.max_residual > 1e-8):
        res.status = Status.NOT_CONVERGED
        res.message += f" (but KKT {res.kkt:.1e}, residual {res.max_residual:.1e})"
    return res


def _reference(method: ScipyRun) -> Callable[[Problem, np.ndarray, float], Result]:
    def run(prob: Problem, x0: np.ndarray, tol: float) -> Result:
        return scipy_solve(prob, x0, method, tol=tol)

    return run


register(
    SolverDef(
        "trust-constr",
        "the paper's method (SciPy trust-constr, exact Hessians)",
        _reference(partial(_trust_constr, exact=True)),
        reference=True,
    )
)
register(
    SolverDef(
        "trust-constr-bfgs",
        "trust-constr with BFGS Hessians",
        _reference(partial(_trust_constr, exact=False)),
        reference=True,
    )
)
register(SolverDef("slsqp", "SciPy SLSQP (objective scaled by 1/max(1, |E(x0)|))", _reference(_slsqp), reference=True))
