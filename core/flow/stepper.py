"""One semi-implicit variable-step BDF step (SBDF2 family) and the step-size controller's pieces.

(a0 x_{n+1} + a1 x_n + a2 x_{n−1})/Δt = −𝓜̃ (∇E(x_{n+1}) − J(x_{n+1})ᵀλ) + f_P(x̃),  g(x_{n+1}) = 0,
the mobility frozen at the extrapolation x̃, solved by Newton with the exact Hessian of the
Lagrangian; BDF coefficients after Wang & Ruuth 2008, the local-error estimate from the
quadratic extrapolation of the last three steps.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from ..energy import energy_grad
from ..params import Params
from ..problem import Problem
from ..spectral import ops
from .mobility import Mobility, reaction
from .settings import FlowSettings, check_params

NEWTON_TOL = 1e-11  # Newton stops when the update is below this (max-norm on the grid)
CTOL = 1e-12  # and the constraint residuals are below this (they are O(1) sums; ~1e4 ulp)


def _bdf_coef(omega: float | None) -> tuple[float, float, float]:
    """(a0, a1, a2) of variable-step BDF2 with step ratio ω = k_n/k_{n−1} (Wang & Ruuth 2008); BDF1 for None."""
    if omega is None:
        return 1.0, -1.0, 0.0
    return (1 + 2 * omega) / (1 + omega), -(1 + omega), omega * omega / (1 + omega)


def _field_norm(dx: np.ndarray, B: np.ndarray) -> np.ndarray:
    """max |field| on the grid, per field."""
    return np.max(np.abs(dx.reshape(3, -1) @ B.T), axis=1)


class _Stepper:
    """The BDF step of the package docstring at one (Params, FlowSettings), with work counters."""

    def __init__(self, p: Params, fs: FlowSettings):
        check_params(p)  # the flow's set-up: parameters it does not model are refused here
        self.p, self.fs = p, fs
        self.prob = Problem(p)
        self.o = ops(p.nmode, p.nx)
        self.n = 3 * self.o.nc
        self.m = p.n_constraints
        self.nmob = 0
        self.nnewton = 0
        self.nlu = 0

    def step(
        self, xs: list, ts: list, k: float, order: int, lam0: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, int] | None:
        """One BDF step of size k from the history (xs, ts) (latest last).

        Parameters
        ----------
        xs, ts : list
            The last (up to three) accepted states and their times.
        k : float
            Step size.
        order : int
            2 (variable-step BDF2, needs two history points) or 1 (BDF1).
        lam0 : ndarray
            Starting multipliers.

        Returns
        -------
        tuple or None
            (y, λ, Newton iterations), or None when Newton fails.
        """
        xn = xs[-1]
        if order == 2 and len(xs) >= 2:
            k1 = ts[-1] - ts[-2]
            om = k / k1
            a0, a1, a2 = _bdf_coef(om)
            xt = xn + om * (xn - xs[-2])
            xnm1 = xs[-2]
        else:
            a0, a1, a2 = _bdf_coef(None)
            xt = xn
            xnm1 = xn
        y = _extrapolate(xs, ts, ts[-1] + k)
        mob = Mobility(xt, self.p, self.fs)
        self.nmob += 1
        Mob = mob.Mob
        base = a1 * xn + a2 * xnm1
        if mob.fP is not None:
            base = base - k * mob.fP
        lam = np.array(lam0, float)
        n, m = self.n, self.m
        react = self.fs.react > 0

        def fR(z):
            return reaction(z, self.p, self.fs)

        A = lu = None
        prev = math.inf
        for it in range(1, 21):
            E, grad = energy_grad(y, self.p)
            J = self.prob.jacobian(y)
            g = self.prob.constraints(y)
            # k·𝓜·R1 = a0 y + base + k 𝓜 (∇E − Jᵀλ)
            R1 = a0 * y + base + k * (Mob @ (grad - J.T @ lam))
            if react:  # the reaction f_R(y) = −k_r (ĉ − C e0), implicit (linear): R1 −= k f_R(y)
                R1 = R1 - k * fR(y)
            if not np.all(np.isfinite(R1)):
                return None
            if lu is None:
                HL = self.prob.lagrangian_hess(y, lam)
                A = np.zeros((n + m, n + m))
                A[:n, :n] = a0 * np.eye(n) + k * (Mob @ HL)
                if react:  # ∂(−k f_R)/∂ĉ = k k_r I on the c block
                    ic = np.arange(2 * self.o.nc, n)
                    A[ic, ic] += k * self.fs.react
                A[:n, n:] = -k * (Mob @ J.T)
                A[n:, :n] = J
                try:
                    lu = sla.lu_factor(A, check_finite=False)
                except (ValueError, sla.LinAlgError):
                    return None
                self.nlu += 1
            sol = sla.lu_solve(lu, -np.concatenate([R1, g]), check_finite=False)
            if not np.all(np.isfinite(sol)):
                return None
            dy, dl = sol[:n], sol[n:]
            y = y + dy
            lam = lam + dl
            self.nnewton += 1
            size = float(np.max(_field_norm(dy, self.o.B)))
            if size <= NEWTON_TOL * (1 + float(np.max(_field_norm(y, self.o.B)))):
                if float(np.max(np.abs(self.prob.constraints(y)))) <= CTOL:
                    return y, lam, it
            if it >= 4 and size > prev:  # diverging
                return None
            if size > 0.1 * prev:  # the chord contracts slowly: refresh the Hessian (full Newton)
                lu = None
            prev = size
        return None


def _extrapolate(xs: list, ts: list, t: float) -> np.ndarray:
    """Polynomial (degree ≤ 2) through the last points of the history, at t."""
    q = min(len(xs), 3)
    T, X = ts[-q:], xs[-q:]
    out = np.zeros_like(X[-1])
    for i in range(q):
        li = 1.0
        for j in range(q):
            if j != i:
                li *= (t - T[j]) / (T[i] - T[j])
        out += li * X[i]
    return out


def _lte_factor(ts: list, k: float, order: int) -> tuple[float, int]:
    """LTE ≈ factor·(y − predictor), predictor of degree q through the last q+1 points."""
    q = min(len(ts), 3) - 1  # predictor degree
    if order == 2 and q >= 2:
        k1, k2 = ts[-1] - ts[-2], ts[-2] - ts[-3]
        om = k / k1
        return k * k * (1 + om) ** 2 / (om * (1 + 2 * om) * (k + k1) * (k + k1 + k2)), 2
    if q >= 1:
        k1 = ts[-1] - ts[-2]
        # BDF1: LTE = k²ẍ/2, y − linear predictor = k(k+k1)ẍ/2; for BDF2 with only a linear
        # predictor this over-estimates (LTE is O(k³)): conservative for the first steps.
        return k / (k + k1), 1
    return 0.5, 0  # first step: compare with the explicit Euler predictor (see run)
