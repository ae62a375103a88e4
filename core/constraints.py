"""The equality constraints (SPEC §3), their Jacobian and the Hessian of λ·g.

    g0 turning:   Σ w κ h − 2π m                         = 0
    g1 mass:      (1/2π) Σ w c h − C                     = 0
    g2 closure x: Σ w h cos θ                            = 0
    g3 closure y: Σ w h sin θ                            = 0,   θ = A(κ h)

A is the spectral antiderivative with θ(0) = 0 (``Ops.antiderivative``), a linear map on
grid values, so dθ/dĥ = A diag(κ) B =: Qh and dθ/dκ̂ = A diag(h) B =: Qk.  With
closure switched off only g0, g1 are imposed (the paper's Fig. closure_compare).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .params import Params
from .spectral import Ops, ops
from .state import Grid, on_grid

NAMES = ("turning", "mass", "closure_x", "closure_y")


class _Closure(NamedTuple):
    theta: np.ndarray
    Qh: np.ndarray | None  # (Nx, nc) dθ/dĥ (None when built without derivatives)
    Qk: np.ndarray | None  # (Nx, nc) dθ/dκ̂
    Q: np.ndarray | None = None  # (Nx, 2nc) dθ/d(ĥ, κ̂) = [Qh, Qk] (Qh, Qk are views of it)


def _closure_geom(g: Grid, o: Ops, with_derivs: bool) -> _Closure:
    theta = o.A @ (g.k * g.h)
    if not with_derivs:
        return _Closure(theta, None, None)
    # one GEMM with the dense antiderivative matrix (faster than column FFTs at Nx = 128); its
    # right-hand side [diag(κ)B, diag(h)B] written in place (no hstack of two temporaries)
    nc = o.nc
    KB = np.empty((o.nx, 2 * nc))
    np.multiply(g.k[:, None], o.B, out=KB[:, :nc])
    np.multiply(g.h[:, None], o.B, out=KB[:, nc:])
    Q = o.A @ KB
    return _Closure(theta, Q[:, :nc], Q[:, nc:], Q)


def constraints(x: np.ndarray, p: Params) -> np.ndarray:
    """The constraint residuals g(x): turning, mass and closure (eqs. turning, c_total_nd, closure).

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters (``closure`` decides whether the closure pair is imposed).

    Returns
    -------
    ndarray
        g, length 4 (2 without closure), ordered as ``NAMES``.
    """
    o = ops(p.nmode, p.nx)
    return _values(on_grid(x, o), p, o)


def _values(g: Grid, p: Params, o: Ops, theta: np.ndarray | None = None) -> np.ndarray:
    w = o.w
    q = g.k * g.h
    out = [w * q.sum() - 2 * np.pi * p.m, w * (g.c @ g.h) / (2 * np.pi) - p.C]
    if p.closure:
        if theta is None:
            theta = o.A @ q
        out += [w * (g.h @ np.cos(theta)), w * (g.h @ np.sin(theta))]
    return np.array(out)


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
    o = ops(p.nmode, p.nx)
    g = on_grid(x, o)
    return _jacobian(g, p, o, _closure_geom(g, o, p.closure) if p.closure else None)


def _jacobian(g: Grid, p: Params, o: Ops, cl: _Closure | None) -> np.ndarray:
    w, nc = o.w, o.nc
    J = np.zeros((p.n_constraints, 3 * nc))
    J[0, :nc] = w * g.k @ o.B
    J[0, nc : 2 * nc] = w * g.h @ o.B
    J[1, :nc] = w * g.c @ o.B / (2 * np.pi)
    J[1, 2 * nc :] = w * g.h @ o.B / (2 * np.pi)
    if p.closure:
        assert cl is not None  # built whenever p.closure
        ct, st = np.cos(cl.theta), np.sin(cl.theta)
        for row, (val, dval) in ((2, (ct, -st)), (3, (st, ct))):
            # ∂/∂θ of Σ w h ψ(θ), pulled back through θ = A q: r·Qh = ((Aᵀr)κ)·B, r·Qk = ((Aᵀr)h)·B
            r = (w * g.h * dval) @ o.A
            J[row, :nc] = (w * val + r * g.k) @ o.B
            J[row, nc : 2 * nc] = (r * g.h) @ o.B
    return J


def lagrangian_hess(g: Grid, lam: np.ndarray, p: Params, o: Ops, cl: _Closure | None) -> np.ndarray:
    """Σ_j λ_j ∂²g_j/∂x², the constraint part of the Lagrangian Hessian.

    Parameters
    ----------
    g : Grid
        Grid values at x.
    lam : ndarray
        Multipliers λ.
    p : Params
        Model parameters.
    o : Ops
        Spectral operators.
    cl : _Closure or None
        Closure geometry with derivatives (None without closure).

    Returns
    -------
    ndarray
        Symmetric (3nc, 3nc).
    """
    nc = o.nc
    H = np.zeros((3 * nc, 3 * nc))
    dk, dc = gram_coeffs(g, lam, p, o, cl)
    S = o.gram(np.stack([dk, dc]))
    H[:nc, nc : 2 * nc] = S[0]
    H[nc : 2 * nc, :nc] = S[0].T
    H[:nc, 2 * nc :] = S[1]
    H[2 * nc :, :nc] = S[1].T
    if p.closure:
        assert cl is not None
        add_closure_dense(H, g, lam, o, cl, 1.0)
    return H


def gram_coeffs(g: Grid, lam: np.ndarray, p: Params, o: Ops, cl: _Closure | None) -> tuple[np.ndarray, np.ndarray]:
    """Pointwise d_hκ, d_hc whose Gram matrices are the (h, κ) and (h, c) blocks of Σ λ_j ∇²g_j.

    The dense closure terms are not included (``add_closure_dense``).

    Parameters
    ----------
    g : Grid
        Grid values at x.
    lam : ndarray
        Multipliers λ.
    p : Params
        Model parameters.
    o : Ops
        Spectral operators.
    cl : _Closure or None
        Closure geometry (None without closure).

    Returns
    -------
    tuple of ndarray
        (d_hκ, d_hc), each of length Nx (per unit weight).
    """
    # turning λ0 Σ w κ h -> (h, κ) block λ0 Bᵀ diag(w) B; mass λ1/2π Σ w c h -> (h, c) block
    dk = np.full(o.nx, float(lam[0]))
    dc = np.full(o.nx, lam[1] / (2 * np.pi))
    if p.closure:
        assert cl is not None
        # ∂Φ/∂q · d²q with d²q = 2 dh dκ pointwise -> (h, κ) block Bᵀ diag(gq) B, where
        # Φ = Σ w h ψ(θ), ψ = λx cos θ + λy sin θ, θ = A q, q = κ h and gq = ∂Φ/∂q = Aᵀ(w h ψ')
        dpsi = -lam[2] * np.sin(cl.theta) + lam[3] * np.cos(cl.theta)
        dk += (g.h * dpsi) @ o.A  # gq / w
    return dk, dc


def add_closure_dense(H: np.ndarray, g: Grid, lam: np.ndarray, o: Ops, cl: _Closure, sign: float) -> None:
    """H += sign · (the closure terms of Σ λ_j ∇²g_j that are not Gram matrices of B), in place.

    Parameters
    ----------
    H : ndarray
        (3nc, 3nc) matrix, modified in place.
    g : Grid
        Grid values at x.
    lam : ndarray
        Multipliers (λ_x, λ_y are lam[2], lam[3]).
    o : Ops
        Spectral operators.
    cl : _Closure
        Closure geometry with derivatives.
    sign : float
        +1 or −1.

    Returns
    -------
    None
    """
    w, nc = o.w, o.nc
    ct, st = np.cos(cl.theta), np.sin(cl.theta)
    psi = lam[2] * ct + lam[3] * st  # ψ'' = −ψ
    dpsi = -lam[2] * st + lam[3] * ct
    assert cl.Q is not None  # the Hessian path builds the derivatives
    Q = cl.Q  # dθ/d(ĥ, κ̂), (Nx, 2nc): the product _closure_geom built (no hstack copy)
    # dθᵀ diag(w h ψ'') dθ
    H[: 2 * nc, : 2 * nc] += Q.T @ ((-sign * w * g.h * psi)[:, None] * Q)
    # 2 dh·diag(w ψ')·dθ  (h appears outside and inside θ)
    Hhq = o.BT @ ((sign * w * dpsi)[:, None] * Q)
    H[:nc, : 2 * nc] += Hhq
    H[: 2 * nc, :nc] += Hhq.T
