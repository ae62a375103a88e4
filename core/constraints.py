"""The equality constraints (SPEC §3) as objects: values, Jacobian rows and Σλ∇²g.

    turning:   Σ w κ h − 2π m                         = 0
    mass:      (1/2π) Σ w c h − C                     = 0
    closure_x: Σ w h cos θ                            = 0
    closure_y: Σ w h sin θ                            = 0,   θ = A(κ h)
    area:      a(x)/π − area                          = 0,   a = ½ Σ w (X v − Y u)  (core.area)

A is the spectral antiderivative with θ(0) = 0 (``Ops.antiderivative``), a linear map on
grid values, so dθ/dĥ = A diag(κ) B =: Qh and dθ/dκ̂ = A diag(h) B =: Qk.

Each constraint is one ``Constraint`` object in ``REGISTRY`` (the order of ``NAMES``); the set
a problem imposes is built once from ``Params.constraint_names`` (``active``): with closure
switched off only turning and mass (the paper's Fig. closure_compare), with ``area`` the
enclosed area joins the closed curve's four.  Each object gives its value, its Jacobian row and
its share of the Lagrangian Hessian Σ λ_j ∇²g_j, split the way it is assembled:

* pointwise Gram coefficients d_hκ, d_hc — Σλ∇²g has (h, κ) block Bᵀ diag(w d_hκ) B and (h, c)
  block Bᵀ diag(w d_hc) B — which join the energy's batched Gram product (``energy._hess_grid``);
* dense nonlocal terms on the (ĥ, κ̂) block, through Q = [Qh, Qk]: the closure pair (θ-sums
  Σ w h ψ(θ), whose λ-weighted ψ's are summed first so both rows share one product) and the area.

The compiled kernels (``core.kernels``) implement the two paper sets (``COMPILED_SETS``); any
other set runs on these objects (``Problem``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from . import area as _area
from .params import Params
from .spectral import Ops, ops
from .state import Grid, on_grid


class Geometry(NamedTuple):
    """What the constraints read at one state: grid values and, when a constraint needs it,
    θ = A(κh), cos θ, sin θ and (for a Hessian) Q = dθ/d(ĥ, κ̂)."""

    g: Grid
    o: Ops
    theta: np.ndarray | None = None
    cos: np.ndarray | None = None
    sin: np.ndarray | None = None
    Q: np.ndarray | None = None  # (Nx, 2nc) = [Qh, Qk]


class HessTerms:
    """Accumulators for Σ λ_j ∇²g_j while the constraints add their shares.

    dk, dc are the Gram coefficients d_hκ, d_hc (per unit weight); psi, dpsi, d2psi the summed
    Ψ = Σ λ_j ψ_j of the θ-sums and its θ-derivatives; ``dense`` the other terms, each a
    function adding its (2nc, 2nc) (ĥ, κ̂)-block contribution times a sign to H.
    """

    def __init__(self, nx: int):
        self.dk = np.zeros(nx)
        self.dc = np.zeros(nx)
        self.psi: np.ndarray | None = None
        self.dpsi: np.ndarray | None = None
        self.d2psi: np.ndarray | None = None
        self.dense: list[Callable[[np.ndarray, float], None]] = []

    def add_theta_sum(self, lam: float, psi: np.ndarray, dpsi: np.ndarray, d2psi: np.ndarray) -> None:
        """Ψ += λψ, Ψ' += λψ', Ψ'' += λψ'' for one θ-sum Σ w h ψ(θ)."""
        if self.psi is None or self.dpsi is None or self.d2psi is None:
            self.psi, self.dpsi, self.d2psi = np.zeros(psi.size), np.zeros(psi.size), np.zeros(psi.size)
        self.psi += lam * psi
        self.dpsi += lam * dpsi
        self.d2psi += lam * d2psi


class Constraint:
    """One equality constraint g_j(x) = 0 (subclasses define the three methods).

    Attributes
    ----------
    name : str
        Its name in ``Params.constraint_names``.
    theta : bool
        It reads θ = A(κh) (and, for its Hessian, Q).
    """

    name: str = ""
    theta: bool = False

    def value(self, geo: Geometry, p: Params) -> float:
        """g_j at the state."""
        raise NotImplementedError

    def row(self, geo: Geometry, p: Params, out: np.ndarray) -> None:
        """Write ∂g_j/∂x into ``out`` (a zero row of length 3nc)."""
        raise NotImplementedError

    def hess(self, lam: float, geo: Geometry, p: Params, terms: HessTerms) -> None:
        """Add λ ∇²g_j to ``terms`` (Gram coefficients, θ-sum coefficients or dense terms)."""
        raise NotImplementedError


class Turning(Constraint):
    """Σ w κ h − 2π m (eq. turning): bilinear in (h, κ), Hessian λ Bᵀ diag(w) B in (h, κ)."""

    name = "turning"

    def value(self, geo: Geometry, p: Params) -> float:
        g, o = geo.g, geo.o
        q = g.k * g.h
        return o.w * q.sum() - 2 * np.pi * p.m

    def row(self, geo: Geometry, p: Params, out: np.ndarray) -> None:
        g, o = geo.g, geo.o
        nc = o.nc
        out[:nc] = o.w * g.k @ o.B
        out[nc : 2 * nc] = o.w * g.h @ o.B

    def hess(self, lam: float, geo: Geometry, p: Params, terms: HessTerms) -> None:
        terms.dk += lam


class Mass(Constraint):
    """(1/2π) Σ w c h − C (eq. c_total_nd): Hessian λ/2π Bᵀ diag(w) B in (h, c)."""

    name = "mass"

    def value(self, geo: Geometry, p: Params) -> float:
        g, o = geo.g, geo.o
        return o.w * (g.c @ g.h) / (2 * np.pi) - p.C

    def row(self, geo: Geometry, p: Params, out: np.ndarray) -> None:
        g, o = geo.g, geo.o
        nc = o.nc
        out[:nc] = o.w * g.c @ o.B / (2 * np.pi)
        out[2 * nc :] = o.w * g.h @ o.B / (2 * np.pi)

    def hess(self, lam: float, geo: Geometry, p: Params, terms: HessTerms) -> None:
        terms.dc += lam / (2 * np.pi)


class ThetaSum(Constraint):
    """g = Σ w h ψ(θ), θ = A(κh) (eq. closure: ψ = cos for x, sin for y).

    Jacobian: ∂/∂θ of Σ w h ψ(θ) pulled back through θ = A q: with r = Aᵀ(w h ψ'),
    ∂g/∂ĥ = Bᵀ(w ψ + r κ), ∂g/∂κ̂ = Bᵀ(r h).

    Hessian (Φ = Σ w h Ψ(θ), Ψ = Σ λ_j ψ_j over every θ-sum of the set, ``HessTerms``):
    ∂Φ/∂q · d²q with d²q = 2 dh dκ pointwise gives the (h, κ) Gram coefficient Aᵀ(h Ψ');
    dθᵀ diag(w h Ψ'') dθ and 2 dh·diag(w Ψ')·dθ (h appears outside and inside θ) are dense.

    Parameters
    ----------
    name : str
        Its name.
    psi : callable
        ``psi(geo)`` → (ψ, ψ', ψ'') on the grid.
    """

    theta = True

    def __init__(self, name: str, psi: Callable[[Geometry], tuple[np.ndarray, np.ndarray, np.ndarray]]):
        self.name = name
        self.psi = psi

    def value(self, geo: Geometry, p: Params) -> float:
        val, _, _ = self.psi(geo)
        return geo.o.w * (geo.g.h @ val)

    def row(self, geo: Geometry, p: Params, out: np.ndarray) -> None:
        g, o = geo.g, geo.o
        nc, w = o.nc, o.w
        val, dval, _ = self.psi(geo)
        # ∂/∂θ of Σ w h ψ(θ), pulled back through θ = A q: r·Qh = ((Aᵀr)κ)·B, r·Qk = ((Aᵀr)h)·B
        r = (w * g.h * dval) @ o.A
        out[:nc] = (w * val + r * g.k) @ o.B
        out[nc : 2 * nc] = (r * g.h) @ o.B

    def hess(self, lam: float, geo: Geometry, p: Params, terms: HessTerms) -> None:
        terms.add_theta_sum(lam, *self.psi(geo))


def _psi_x(geo: Geometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    assert geo.cos is not None and geo.sin is not None
    return geo.cos, -geo.sin, -geo.cos


def _psi_y(geo: Geometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    assert geo.cos is not None and geo.sin is not None
    return geo.sin, geo.cos, -geo.sin


class Area(Constraint):
    """a(x)/π − area: the enclosed area relative to the rest-length circle's (``core.area``,
    where the exact gradient and Hessian are derived)."""

    name = "area"
    theta = True

    def value(self, geo: Geometry, p: Params) -> float:
        assert geo.cos is not None and geo.sin is not None and p.area is not None
        return _area.area(geo.g, geo.cos, geo.sin, geo.o) / np.pi - p.area

    def row(self, geo: Geometry, p: Params, out: np.ndarray) -> None:
        assert geo.cos is not None and geo.sin is not None
        _area.area_row(geo.g, geo.cos, geo.sin, geo.o, 1.0 / np.pi, out)

    def hess(self, lam: float, geo: Geometry, p: Params, terms: HessTerms) -> None:
        assert geo.cos is not None and geo.sin is not None and geo.Q is not None
        dk, D = _area.area_hess_terms(geo.g, geo.cos, geo.sin, geo.Q, geo.o, lam / np.pi)
        terms.dk += dk
        nc2 = 2 * geo.o.nc

        def add(H: np.ndarray, sign: float) -> None:
            H[:nc2, :nc2] += sign * D

        terms.dense.append(add)


REGISTRY: dict[str, Constraint] = {
    c.name: c for c in (Turning(), Mass(), ThetaSum("closure_x", _psi_x), ThetaSum("closure_y", _psi_y), Area())
}
NAMES = tuple(REGISTRY)  # every constraint, in the order g takes them
# the sets core.kernels implements (its ``closure`` flag): the paper's, with and without closure
COMPILED_SETS = (("turning", "mass", "closure_x", "closure_y"), ("turning", "mass"))


class ConstraintSet:
    """The constraints one ``Params`` imposes (``Params.constraint_names``), in the order of g.

    Parameters
    ----------
    p : Params
        Model parameters (closure and area choose the set).
    """

    def __init__(self, p: Params):
        self.p = p
        self.o = ops(p.nmode, p.nx)
        self.items = tuple(REGISTRY[n] for n in p.constraint_names)
        self.names = p.constraint_names
        self.theta = any(c.theta for c in self.items)

    def geometry(self, g: Grid, with_derivs: bool = False) -> Geometry:
        """θ, cos θ, sin θ (and Q with ``with_derivs``) when a constraint of the set needs them.

        Parameters
        ----------
        g : Grid
            Grid values at x.
        with_derivs : bool
            Also build Q = dθ/d(ĥ, κ̂) (the Hessian needs it, values and Jacobian do not).

        Returns
        -------
        Geometry
        """
        o = self.o
        if not self.theta:
            return Geometry(g, o)
        theta = o.A @ (g.k * g.h)
        Q = None
        if with_derivs:
            # one GEMM with the dense antiderivative matrix (faster than column FFTs at Nx = 128);
            # its right-hand side [diag(κ)B, diag(h)B] written in place (no hstack of two temporaries)
            nc = o.nc
            KB = np.empty((o.nx, 2 * nc))
            np.multiply(g.k[:, None], o.B, out=KB[:, :nc])
            np.multiply(g.h[:, None], o.B, out=KB[:, nc:])
            Q = o.A @ KB
        return Geometry(g, o, theta, np.cos(theta), np.sin(theta), Q)

    def values(self, geo: Geometry) -> np.ndarray:
        """g, ordered as ``names``."""
        return np.array([c.value(geo, self.p) for c in self.items])

    def jacobian(self, geo: Geometry) -> np.ndarray:
        """∂g/∂x, shape (n_constraints, 3nc)."""
        J = np.zeros((len(self.items), 3 * self.o.nc))
        for j, c in enumerate(self.items):
            c.row(geo, self.p, J[j])
        return J

    def hess_terms(self, geo: Geometry, lam: np.ndarray) -> HessTerms:
        """Σ λ_j ∇²g_j as accumulated terms (``gram_coeffs`` and ``add_dense`` read them).

        Parameters
        ----------
        geo : Geometry
            With Q if a constraint of the set reads θ.
        lam : ndarray
            Multipliers, ordered as ``names``.

        Returns
        -------
        HessTerms
        """
        terms = HessTerms(self.o.nx)
        for lj, c in zip(lam, self.items, strict=True):
            c.hess(lj, geo, self.p, terms)
        return terms

    def gram_coeffs(self, geo: Geometry, terms: HessTerms) -> tuple[np.ndarray, np.ndarray]:
        """Pointwise d_hκ, d_hc whose Gram matrices are the (h, κ) and (h, c) blocks of Σ λ_j ∇²g_j
        (the dense terms are not included: ``add_dense``).

        Parameters
        ----------
        geo : Geometry
            Geometry at x.
        terms : HessTerms
            From ``hess_terms``.

        Returns
        -------
        tuple of ndarray
            (d_hκ, d_hc), each of length Nx (per unit weight).
        """
        dk = terms.dk
        if terms.dpsi is not None:
            # the θ-sums' ∂Φ/∂q·d²q: gq/w = Aᵀ(h Ψ') (ThetaSum)
            dk = dk + (geo.g.h * terms.dpsi) @ self.o.A
        return dk, terms.dc

    def add_dense(self, H: np.ndarray, geo: Geometry, terms: HessTerms, sign: float) -> None:
        """H += sign · (the terms of Σ λ_j ∇²g_j that are not Gram matrices of B), in place.

        Parameters
        ----------
        H : ndarray
            (3nc, 3nc) matrix, modified in place.
        geo : Geometry
            With Q.
        terms : HessTerms
            From ``hess_terms``.
        sign : float
            +1 or −1.

        Returns
        -------
        None
        """
        o = self.o
        w, nc = o.w, o.nc
        if terms.psi is not None:
            assert geo.Q is not None and terms.dpsi is not None and terms.d2psi is not None
            Q = geo.Q  # dθ/d(ĥ, κ̂), (Nx, 2nc)
            # dθᵀ diag(w h Ψ'') dθ
            H[: 2 * nc, : 2 * nc] += Q.T @ ((sign * w * geo.g.h * terms.d2psi)[:, None] * Q)
            # 2 dh·diag(w Ψ')·dθ  (h appears outside and inside θ)
            Hhq = o.BT @ ((sign * w * terms.dpsi)[:, None] * Q)
            H[:nc, : 2 * nc] += Hhq
            H[: 2 * nc, :nc] += Hhq.T
        for add in terms.dense:
            add(H, sign)

    def hessian(self, geo: Geometry, lam: np.ndarray) -> np.ndarray:
        """Σ_j λ_j ∂²g_j/∂x², the constraint part of the Lagrangian Hessian.

        Parameters
        ----------
        geo : Geometry
            With Q if a constraint of the set reads θ.
        lam : ndarray
            Multipliers λ.

        Returns
        -------
        ndarray
            Symmetric (3nc, 3nc).
        """
        nc = self.o.nc
        H = np.zeros((3 * nc, 3 * nc))
        terms = self.hess_terms(geo, lam)
        dk, dc = self.gram_coeffs(geo, terms)
        S = self.o.gram(np.stack([dk, dc]))
        H[:nc, nc : 2 * nc] = S[0]
        H[nc : 2 * nc, :nc] = S[0].T
        H[:nc, 2 * nc :] = S[1]
        H[2 * nc :, :nc] = S[1].T
        self.add_dense(H, geo, terms, 1.0)
        return H


def active(p: Params) -> ConstraintSet:
    """The constraint set of p.

    Parameters
    ----------
    p : Params
        Model parameters.

    Returns
    -------
    ConstraintSet
    """
    return ConstraintSet(p)


def constraints(x: np.ndarray, p: Params) -> np.ndarray:
    """The constraint residuals g(x) (eqs. turning, c_total_nd, closure and the area).

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters (``constraint_names`` is the set).

    Returns
    -------
    ndarray
        g, ordered as ``p.constraint_names``.
    """
    cs = active(p)
    return cs.values(cs.geometry(on_grid(x, cs.o)))


def jacobian(x: np.ndarray, p: Params) -> np.ndarray:
    """The constraint Jacobian ∂g/∂x.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.

    Returns
    -------
    ndarray
        Shape (n_constraints, 3nc).
    """
    cs = active(p)
    return cs.jacobian(cs.geometry(on_grid(x, cs.o)))


def hessian(x: np.ndarray, lam: np.ndarray, p: Params) -> np.ndarray:
    """Σ_j λ_j ∂²g_j/∂x² at x.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    lam : ndarray
        Multipliers, ordered as ``p.constraint_names``.
    p : Params
        Model parameters.

    Returns
    -------
    ndarray
        Symmetric (3nc, 3nc).
    """
    cs = active(p)
    return cs.hessian(cs.geometry(on_grid(x, cs.o), True), np.asarray(lam, float))


def enclosed_area(x: np.ndarray, p: Params) -> float:
    """A/π of the reconstructed curve (``core.area``), with or without an area constraint.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters (resolution).

    Returns
    -------
    float
    """
    o = ops(p.nmode, p.nx)
    g = on_grid(x, o)
    theta = o.A @ (g.k * g.h)
    return _area.area(g, np.cos(theta), np.sin(theta), o) / np.pi
