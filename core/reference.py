"""Reference solvers from SciPy, kept to check and to benchmark the default Newton SQP.

trust-constr        the paper's method (Sec. IV A) with the exact Hessians of E and of the
                    constraints (``hess`` and ``NonlinearConstraint.hess``)
trust-constr-bfgs   the same with quasi-Newton (BFGS) Hessians, as many users would run it
slsqp               SciPy SLSQP; the objective is scaled by 1/max(1, |E(x0)|), without
                    which its first step leaves h > 0 and diverges

None of them keeps h > 0: from a uniform seed trust-constr and SLSQP can step to h < 0,
where E is unbounded below, and "converge" to E → −∞ or NaN.  Such a run is reported
with status ``h_nonpositive`` or ``nan`` by ``Result.finish``, never as converged.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy.optimize import BFGS, NonlinearConstraint, minimize

from .energy import energy_hess
from .newton import project
from .problem import Problem
from .result import Result


def scipy_solve(prob: Problem, x0: np.ndarray, solver: str, tol: float = 1e-8, max_iter: int = 3000) -> Result:
    t0 = time.perf_counter()
    x, ok = project(prob, x0)
    if not ok:
        return Result.failed(x, "infeasible", "could not project the start onto the constraints", prob, t0)
    p = prob.p
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if solver.startswith("trust-constr"):
                exact = solver == "trust-constr"
                con = NonlinearConstraint(
                    prob.constraints, 0.0, 0.0, jac=prob.jacobian,
                    hess=(lambda x, v: prob.constraint_hess(x, v)) if exact else BFGS(),
                )
                r = minimize(prob.energy_grad, x, jac=True, method="trust-constr",
                             hess=(lambda x: energy_hess(x, p)) if exact else BFGS(),
                             constraints=[con],
                             options={"gtol": tol, "xtol": 1e-14, "maxiter": max_iter})
                status = "converged" if r.status in (1, 2) else ("max_iter" if r.status == 0 else "solver_error")
                nit = int(r.nit)
            elif solver == "slsqp":
                scale = 1.0 / max(1.0, abs(prob.energy(x)))

                def fg(z):
                    E, g = prob.energy_grad(z)
                    return E * scale, g * scale

                r = minimize(fg, x, jac=True, method="SLSQP",
                             constraints=[{"type": "eq", "fun": prob.constraints, "jac": prob.jacobian}],
                             options={"ftol": tol * 1e-4, "maxiter": max_iter})
                status = "converged" if r.status == 0 else ("max_iter" if r.status == 9 else "solver_error")
                nit = int(r.nit)
            else:
                raise ValueError(f"unknown solver {solver!r}")
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as e:
            if "unknown solver" in str(e):
                raise
            return Result.failed(x, "solver_error", f"{type(e).__name__}: {e}", prob, t0)
    res = Result.finish(r.x, status, str(r.message), nit, prob, t0)
    # trust-constr and SLSQP stop on their own (scaled) criteria; hold them to ours within a
    # decade (KKT ≤ 10·tol, residual ≤ 1e-8), else report "not_converged"
    if res.status == "converged" and (res.kkt > 10 * tol or res.max_residual > 1e-8):
        res.status = "not_converged"
        res.message += f" (but KKT {res.kkt:.1e}, residual {res.max_residual:.1e})"
    return res
