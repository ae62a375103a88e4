"""The nonlinear program  min E(x)  s.t.  g(x) = 0, bundled for the solvers.

One object per (Params) holds the cached operators and counts evaluations, so every solver
reports comparable work.  Lagrangian convention: L = E − λᵀg, ∇²L = ∇²E − Σ λ_j ∇²g_j.
"""

from __future__ import annotations

import numpy as np

from . import constraints as _cons
from . import energy as _en
from .params import Params
from .spectral import ops
from .state import on_grid


class Problem:
    def __init__(self, p: Params):
        self.p = p
        self.o = ops(p.nmode, p.nx)
        self.n = 3 * self.o.nc
        self.m = p.n_constraints
        self.nfev = 0  # energy (+ gradient) evaluations
        self.ncev = 0  # constraint evaluations
        self.njev = 0  # constraint Jacobians
        self.nhev = 0  # Hessians

    # -- objective -----------------------------------------------------------------
    def energy(self, x: np.ndarray) -> float:
        self.nfev += 1
        return _en._energy_grid(on_grid(x, self.o), self.p, self.o.w)

    def energy_grad(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        self.nfev += 1
        return _en.energy_grad(x, self.p)

    # -- constraints ---------------------------------------------------------------
    def constraints(self, x: np.ndarray) -> np.ndarray:
        self.ncev += 1
        return _cons._values(on_grid(x, self.o), self.p, self.o)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        self.njev += 1
        return _cons.jacobian(x, self.p)

    # -- second order ----------------------------------------------------------------
    def constraint_hess(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Σ λ_j ∇²g_j."""
        g = on_grid(x, self.o)
        cl = _cons._closure_geom(g, self.o, True) if self.p.closure else None
        return _cons.lagrangian_hess(g, np.asarray(lam, float), self.p, self.o, cl)

    def lagrangian_hess(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """∇²E − Σ λ_j ∇²g_j."""
        self.nhev += 1
        return _en.energy_hess(x, self.p) - self.constraint_hess(x, lam)

    def multipliers(self, grad: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Least-squares λ with Jᵀλ ≈ ∇E."""
        return np.linalg.lstsq(J.T, grad, rcond=None)[0]

    def min_h(self, x: np.ndarray) -> float:
        return float(np.min(self.o.B @ x[: self.o.nc]))

    def counts(self) -> dict[str, int]:
        return {"nfev": self.nfev, "ncev": self.ncev, "njev": self.njev, "nhev": self.nhev}
