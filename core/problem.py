"""The nonlinear program  min E(x)  s.t.  g(x) = 0, bundled for the solvers.

One object per (Params) holds the cached operators and counts evaluations, so every solver
reports comparable work.  Lagrangian convention: L = E − λᵀg, ∇²L = ∇²E − Σ λ_j ∇²g_j.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import constraints as _cons
from . import energy as _en
from . import kernels as _k
from . import sqp as _sqp
from . import terms as _terms
from .params import Params
from .spectral import ops
from .state import on_grid


class Problem:
    """min E(x) s.t. g(x) = 0 at one ``Params``, with cached operators and evaluation counters.

    The evaluations run compiled (``core.kernels``) when numba is there and the constraint set is
    one the kernels implement (``constraints.COMPILED_SETS``: the paper's, with and without
    closure); any other set — the enclosed area — runs all of them, energy included, on the
    NumPy path (``constraints.ConstraintSet``), with no compiled iteration (``compiled`` False).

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
        self.nchol = 0  # Cholesky factorisations (newton_sqp's inertia-correction trials)
        # the constraint objects (core.constraints), built once from p.constraint_names
        self.cs = _cons.active(p)
        # the compiled evaluations (core.kernels) and their operands, when numba is there and the
        # constraint set is one the kernels implement (the paper's two, ``COMPILED_SETS``); any
        # other set (the enclosed area) runs every evaluation on the NumPy path, with no
        # compiled iteration, projection or KKT solve
        self.compiled = _k.ENABLED and p.constraint_names in _cons.COMPILED_SETS
        self._kern = _kernel_operands(p) if self.compiled else None
        # newton_sqp's whole iteration as one compiled call (core.sqp.compiled_iteration)
        self.sqp_compiled = self._kern is not None and _k.ITERATE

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
        if self._kern is not None:
            kp = self._kern
            return _k.energy_grad(_f64(x), kp.pars, kp.P, kp.B, kp.D)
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
        if self._kern is not None:
            kp = self._kern
            return _k.constraints(_f64(x), kp.pars, kp.B, kp.A, self.p.closure)
        return self.cs.values(self.cs.geometry(on_grid(x, self.o)))

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """∂g/∂x; the constraint geometry it builds is kept for a Hessian at the same x.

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
        if self._kern is not None:
            kp = self._kern
            return _k.jacobian(_f64(x), kp.pars, kp.B, kp.A, self.p.closure)
        # θ only: the Jacobian needs no dθ/dx (Q is built by the Hessian, _geom)
        geo = self.cs.geometry(on_grid(x, self.o))
        self._memo = (np.array(x), geo)
        return self.cs.jacobian(geo)

    def chord_project(
        self, x: np.ndarray, J: np.ndarray | None, Jp: np.ndarray | None, max_iter: int, ctol: float
    ) -> tuple[np.ndarray, np.ndarray, bool] | None:
        """``newton._project`` in one compiled call (``core.kernels.project``), or None without the
        kernels (the caller then runs its own loop).

        Parameters
        ----------
        x : ndarray
            State (a float copy the caller owns).
        J, Jp : ndarray or None
            A Jacobian to reuse and its chord operator Jᵀ(JJᵀ)⁻¹ (built from J if None).
        max_iter : int
            Step limit.
        ctol : float
            Target ‖g‖∞.

        Returns
        -------
        tuple or None
            (x, g(x), ok) as ``newton._project``; the evaluations are counted.
        """
        if self._kern is None:
            return None
        kp = self._kern
        has_J, has_Jp = J is not None, J is not None and Jp is not None
        Jz = _f64(J) if J is not None else np.zeros((self.m, self.n))
        Jpz = _f64(Jp) if has_Jp else np.zeros((self.n, self.m))
        x, g, ok, ncev, njev = _k.project(
            x, Jz, Jpz, has_J, has_Jp, int(max_iter), float(ctol), kp.pars, kp.B, kp.A, self.p.closure
        )
        self.ncev += ncev
        self.njev += njev
        return x, g, bool(ok)

    # -- second order ----------------------------------------------------------------
    def _geom(self, x: np.ndarray) -> _cons.Geometry:
        """The constraints' geometry with dθ/dx at x (reusing the Jacobian's grid values and θ)."""
        memo = getattr(self, "_memo", None)
        if memo is not None and np.array_equal(memo[0], x):
            geo = memo[1]
            if geo.theta is not None and geo.Q is None:
                geo = self.cs.geometry(geo.g, True)
                self._memo = (memo[0], geo)
            return geo
        return self.cs.geometry(on_grid(x, self.o), True)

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
        return self.cs.hessian(self._geom(x), np.asarray(lam, float))

    def lagrangian_hess(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """∇²E − Σ λ_j ∇²g_j, assembled in one matrix.

        The Gram-type constraint terms join the energy's batched Gram product, the dense ones
        (closure, area) are subtracted in place.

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
        if self._kern is not None:
            kp = self._kern
            return _k.lagrangian_hess(
                _f64(x),
                _f64(lam),
                kp.pars,
                kp.P,
                kp.B,
                kp.D,
                kp.A,
                kp.Cm,
                kp.Sm,
                kp.g0,
                kp.g1,
                kp.dperm,
                kp.dscale,
                self.p.closure,
            )
        geo = self._geom(x)
        terms = self.cs.hess_terms(geo, lam)
        H = _en._hess_grid(geo.g, self.p, self.o, self.cs.gram_coeffs(geo, terms))
        self.cs.add_dense(H, geo, terms, -1.0)
        return H

    def augment(
        self, HL: np.ndarray, J: np.ndarray, g: np.ndarray, t: np.ndarray, x: np.ndarray, pin: bool
    ) -> tuple | None:
        """``newton._augment`` in one compiled call (``core.kernels.augment``, which leaves HL as it is),
        or None without the kernels.

        Parameters
        ----------
        HL : ndarray
            ∇²L at x.
        J, g : ndarray
            Constraint Jacobian and values at x.
        t : ndarray
            The σ-shift generator at x.
        x : ndarray
            The state.
        pin : bool
            Pin the step's phase (tᵀp = 0).

        Returns
        -------
        tuple or None
            (K reversed, its diagonal, scale, Ja, ga, R) as ``newton._augment``.
        """
        if self._kern is None:
            return None
        return _k.augment(_f64(HL), _f64(J), _f64(g), _f64(t), _f64(x), bool(pin))

    def sqp_iteration(
        self,
        x: np.ndarray,
        E: float,
        grad: np.ndarray,
        g: np.ndarray,
        state: _sqp.Carry,
        tol: float,
        pin: bool,
        consts: _sqp.SQPConstants,
    ) -> _sqp.IterationOutcome | None:
        """One plain ``newton.newton_sqp`` iteration in one compiled call
        (``core.sqp.run_compiled``), or None without it; the evaluations are counted.

        Parameters
        ----------
        x, grad, g : ndarray
            The feasible iterate, ∇E and g there.
        E : float
            E(x).
        state : sqp.Carry
            What the last iteration left (its factor C-ordered, as an iteration leaves it).
        tol : float
            The requested KKT tolerance.
        pin : bool
            Pin the step's phase (tᵀp = 0) and leave the shift out of the KKT test.
        consts : sqp.SQPConstants
            The solver's constants.

        Returns
        -------
        sqp.IterationOutcome or None
        """
        kp = self._kern
        if kp is None or not self.sqp_compiled:
            return None
        out = _sqp.run_compiled(kp, _f64(x), float(E), _f64(grad), _f64(g), state, float(tol), bool(pin), consts)
        nf, nce, nje, nhe, nch = (int(v) for v in out.counts)
        self.nfev += nf
        self.ncev += nce
        self.njev += nje
        self.nhev += nhe
        self.nchol += nch
        return out

    def step_bounds(self, x: np.ndarray, p: np.ndarray, h_keep: float, dc_max: float) -> tuple[float, float] | None:
        """``newton._step_bounds`` in one compiled call (``core.kernels.step_bounds``), or None.

        Parameters
        ----------
        x, p : ndarray
            The state and the step.
        h_keep, dc_max : float
            The fraction of h a step may keep at least, and the largest |Δc| on the grid.

        Returns
        -------
        tuple or None
            (min h, t_max).
        """
        if self._kern is None:
            return None
        hmin, tmax = _k.step_bounds(_f64(x), _f64(p), self._kern.B, h_keep, dc_max)
        return float(hmin), float(tmax)

    def multipliers(self, grad: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Least-squares λ with Jᵀλ ≈ ∇E.

        The normal equations (J Jᵀ)λ = J∇E (J has 2–5 well-conditioned rows, so this is as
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
        if t is None:
            t = np.concatenate([self.o.Dc @ blk for blk in x.reshape(3, self.o.nc)])
        if self._kern is not None:
            try:
                lam, k, ks = _k.kkt(_f64(x), _f64(grad), _f64(J), _f64(t))
                return lam, float(k), float(ks)
            except np.linalg.LinAlgError:  # JJᵀ singular: the least-squares λ below
                pass
        lam = self.multipliers(grad, J)
        r = grad - J.T @ lam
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
        if self._kern is not None:
            return float(_k.min_h(_f64(x), self._kern.B))
        return float(np.min(self.o.B @ x[: self.o.nc]))

    def counts(self) -> dict[str, int]:
        """The evaluation counters.

        Returns
        -------
        dict
            nfev, ncev, njev, nhev, nchol.
        """
        return {"nfev": self.nfev, "ncev": self.ncev, "njev": self.njev, "nhev": self.nhev, "nchol": self.nchol}


def _f64(a) -> np.ndarray:
    """a as a writable, C-contiguous float64 array: the one array type the kernels are compiled
    for (a read-only or strided argument would compile another specialisation mid-run, ~5 s)."""
    a = np.ascontiguousarray(a, dtype=float)
    return a if a.flags.writeable else a.copy()


@lru_cache(maxsize=32)
def _grid_operands(nmode: int, nx: int) -> tuple:
    o = ops(nmode, nx)
    kk = np.arange(nx // 2 + 1)
    c = np.ascontiguousarray
    return (
        c(o.B),
        c(o.D),
        c(o.A),
        c(np.cos(np.outer(o.sigma, kk))),
        c(np.sin(np.outer(o.sigma, kk))),
        c(o.gidx[0]),
        c(o.gidx[1]),
        c(o.dperm),
        c(o.dscale),
    )


def _kernel_operands(p: Params) -> _k.KernelOperands:
    _k.terms_cache_fresh()  # before the first kernel that reads the terms runs (core.kernels)
    _sqp.cache_fresh()  # and the compiled iteration built from them (core.sqp)
    pars = np.array(
        [p.bend_factor, p.metric_factor, p.alpha, p.kappa0, 0.5 * p.alpha * p.eps**2, 2 * np.pi / p.nx, p.m, p.C]
    )
    return _k.KernelOperands._make((pars, _terms.coefficients(p), *_grid_operands(p.nmode, p.nx), bool(p.closure)))
