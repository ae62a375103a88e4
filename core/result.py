"""The structured outcome of one minimisation (after SciPy's OptimizeResult).

``status`` is one of: converged, max_iter, line_search_failed, singular, infeasible, nan,
h_nonpositive, h_collapse, solver_error, not_converged (a SciPy reference solver stopped
above 10·tol), error (an exception, recorded by the sweep).  A failure is an outcome, not an exception: the sweep records
it and moves on.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .energy import energy_parts
from .problem import Problem

OK_STATUSES = ("converged",)


@dataclass
class Result:
    x: np.ndarray
    status: str
    message: str
    nit: int
    nfev: int
    njev: int
    nhev: int
    kkt: float  # ‖P(∇E − Jᵀλ)‖∞ at x, P removing the σ-shift direction (Problem.kkt)
    max_residual: float  # ‖g(x)‖∞
    residuals: np.ndarray  # g(x)
    lam: np.ndarray  # least-squares multipliers at x
    wall_s: float
    energies: dict = field(default_factory=dict)  # E and its four parts
    min_h: float = float("nan")
    kkt_shift: float = float("nan")  # |(∇E − Jᵀλ)·t̂|: the aliasing pinning force along the shift

    @property
    def success(self) -> bool:
        return self.status in OK_STATUSES

    @classmethod
    def finish(cls, x: np.ndarray, status: str, message: str, nit: int, prob: Problem, t0: float,
               evals: tuple | None = None) -> "Result":
        """Evaluate the final diagnostics independently of the solver's own bookkeeping.

        ``evals`` = (E, grad, g, lam, kkt, kkt_shift), exactly as Problem computed them at
        this x, skips re-evaluating them (the Newton loop's converged iterate)."""
        x = np.asarray(x, float)
        with np.errstate(all="ignore"):
            if evals is not None:
                E, grad, g, lam, kkt, kkt_shift = evals
            else:
                E, grad = prob.energy_grad(x)
                g = prob.constraints(x)
                J = prob.jacobian(x)
                if np.all(np.isfinite(J)) and np.all(np.isfinite(grad)) and np.all(np.isfinite(x)):
                    lam, kkt, kkt_shift = prob.kkt(x, grad, J)
                else:
                    lam, kkt, kkt_shift = np.full(prob.m, np.nan), np.nan, np.nan
            parts = energy_parts(x, prob.p)
        mh = prob.min_h(x)
        if not (np.isfinite(E) and np.all(np.isfinite(x))):
            status, message = "nan", "non-finite energy or state"
        elif mh <= 0:
            status, message = "h_nonpositive", f"min h = {mh:.3g} <= 0 on the grid"
        c = prob.counts()
        return cls(x, status, message, nit, c["nfev"], c["njev"], c["nhev"], kkt, float(np.max(np.abs(g))), g, lam,
                   time.perf_counter() - t0, parts, mh, kkt_shift)

    @classmethod
    def failed(cls, x, status: str, message: str, prob: Problem, t0: float) -> "Result":
        r = cls.finish(x, status, message, 0, prob, t0)
        r.status, r.message = status, message
        return r
