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
    """min E(x) s.t. g(x) = 0 at one ``Params``, with cached operators and evaluation counters.

    Parameters
    ----------
    p : Params
        Model parameters and resolution.
    """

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
        """E(x) (counted as an energy evaluation).

        Parameters
        ----------
        x : ndarray
            State.

        Returns
        -------
        float
        """
        self.nfev += 1
        return _en._energy_grid(on_grid(x, self.o), self.p, self.o.w)

    def energy_grad(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """(E, ∂E/∂x) (counted as an energy evaluation).

        Parameters
        ----------
        x : ndarray
            State.

        Returns
        -------
        tuple
            (float, ndarray)
        """
        self.nfev += 1
        return _en.energy_grad(x, self.p)

    # -- constraints ---------------------------------------------------------------
    def constraints(self, x: np.ndarray) -> np.ndarray:
        """g(x) (counted).

        Parameters
        ----------
        x : ndarray
            State.

        Returns
        -------
        ndarray
            Length n_constraints.
        """
        self.ncev += 1
        return _cons._values(on_grid(x, self.o), self.p, self.o)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """∂g/∂x; the closure geometry it builds is kept for a Hessian at the same x.

        Parameters
        ----------
        x : ndarray
            State.

        Returns
        -------
        ndarray
            (n_constraints, 3nc).
        """
        self.njev += 1
        g = on_grid(x, self.o)
        # θ only: the Jacobian needs no dθ/dx (Qh, Qk are built by the Hessian, _geom)
        cl = _cons._closure_geom(g, self.o, False) if self.p.closure else None
        self._memo = (np.array(x), g, cl)
        return _cons._jacobian(g, self.p, self.o, cl)

    # -- second order ----------------------------------------------------------------
    def _geom(self, x: np.ndarray):
        """Grid values and closure geometry with dθ/dx at x (reusing the Jacobian's)."""
        memo = getattr(self, "_memo", None)
        if memo is not None and np.array_equal(memo[0], x):
            g, cl = memo[1], memo[2]
            if cl is not None and cl.Qh is None:
                cl = _cons._closure_geom(g, self.o, True)
                self._memo = (memo[0], g, cl)
        else:
            g = on_grid(x, self.o)
            cl = _cons._closure_geom(g, self.o, True) if self.p.closure else None
        return g, cl

    def constraint_hess(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Σ λ_j ∇²g_j.

        Parameters
        ----------
        x : ndarray
            State.
        lam : ndarray
            Multipliers.

        Returns
        -------
        ndarray
            (3nc, 3nc).
        """
        g, cl = self._geom(x)
        return _cons.lagrangian_hess(g, np.asarray(lam, float), self.p, self.o, cl)

    def lagrangian_hess(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """∇²E − Σ λ_j ∇²g_j, assembled in one matrix.

        The Gram-type constraint terms join the energy's batched Gram product, the dense closure
        terms are subtracted in place.

        Parameters
        ----------
        x : ndarray
            State.
        lam : ndarray
            Multipliers.

        Returns
        -------
        ndarray
            (3nc, 3nc), symmetric.
        """
        self.nhev += 1
        lam = np.asarray(lam, float)
        g, cl = self._geom(x)
        H = _en._hess_grid(g, self.p, self.o, _cons.gram_coeffs(g, lam, self.p, self.o, cl))
        if self.p.closure:
            _cons.add_closure_dense(H, g, lam, self.o, cl, -1.0)
        return H

    def multipliers(self, grad: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Least-squares λ with Jᵀλ ≈ ∇E.

        The normal equations (J Jᵀ)λ = J∇E (J has 2–4 well-conditioned rows, so this is as
        accurate as an SVD and 5x cheaper).

        Parameters
        ----------
        grad : ndarray
            ∇E.
        J : ndarray
            Constraint Jacobian.

        Returns
        -------
        ndarray
            λ.
        """
        try:
            return np.linalg.solve(J @ J.T, J @ grad)
        except np.linalg.LinAlgError:
            return np.linalg.lstsq(J.T, grad, rcond=None)[0]

    def kkt(
        self, x: np.ndarray, grad: np.ndarray, J: np.ndarray, t: np.ndarray | None = None
    ) -> tuple[np.ndarray, float, float]:
        """(λ, ‖P r‖∞, |r·t̂|) for the Lagrangian gradient r = ∇E − Jᵀλ.

        r is split into its part orthogonal to the σ-shift generator t and its component along t.
        The continuous problem is exactly shift-invariant, so r·t̂ = 0 there; on the grid the
        quadrature of the non-polynomial integrands (W(c)h, (∂σc)²/h) aliases and leaves a tiny
        pinning force along t (≈1e-7 at N_mode = 16, α = 256).  It measures discretisation, not
        convergence, so the stopping test uses the orthogonal part.

        Parameters
        ----------
        x : ndarray
            State.
        grad : ndarray
            ∇E at x.
        J : ndarray
            Constraint Jacobian at x.
        t : ndarray, optional
            The σ-shift generator at x (``core.stability.shift_generator``) if the caller has it.

        Returns
        -------
        tuple
            (λ, KKT residual, shift component).
        """
        lam = self.multipliers(grad, J)
        r = grad - J.T @ lam
        if t is None:
            t = np.concatenate([self.o.Dc @ blk for blk in x.reshape(3, self.o.nc)])
        tn = np.linalg.norm(t)
        if tn > 1e-8 * max(1.0, float(np.linalg.norm(x))):
            t = t / tn
            rs = float(r @ t)
            r = r - rs * t
        else:
            rs = 0.0
        return lam, float(np.max(np.abs(r))), abs(rs)

    def min_h(self, x: np.ndarray) -> float:
        """min h on the quadrature grid.

        Parameters
        ----------
        x : ndarray
            State.

        Returns
        -------
        float
        """
        return float(np.min(self.o.B @ x[: self.o.nc]))

    def counts(self) -> dict[str, int]:
        """The evaluation counters.

        Returns
        -------
        dict
            nfev, ncev, njev, nhev.
        """
        return {"nfev": self.nfev, "ncev": self.ncev, "njev": self.njev, "nhev": self.nhev}
