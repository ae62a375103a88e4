"""The enclosed area of the reconstructed curve, its exact gradient and exact Hessian.

The curve is rebuilt from the state as the paper draws it (eqs. theta, reconstruction_sigma):
θ = A q with q = κ h, and the tangent z' = (u, v) = (h cos θ, h sin θ), so the position is
X = A u, Y = A v (A the spectral antiderivative ``Ops.A``, X(0) = Y(0) = 0).  The shoelace
integral ½∮(x ẏ − y ẋ) dσ on the trapezoid rule is then

    a(x) = ½ Σ w (X v − Y u) = ½ w (vᵀA u − uᵀA v) = w uᵀ M v,      M = ½(Aᵀ − A),

a bilinear form in (u, v) with a fixed antisymmetric Nx × Nx matrix M.  This a is the function
evaluated everywhere, closed curve or not, so what follows is its exact derivative.  (Moving the
origin, X → X + X0, changes a by X0·Σ w v − Y0·Σ w u = X0 g_y − Y0 g_x: nothing on the closure
manifold, and the choice X(0) = 0 is a fixed one off it.)

Gradient.  With F_u = ∂a/∂u = w M v and F_v = ∂a/∂v = wMᵀu = −w M u (grid covectors) and the
pointwise chain rule through u(h, θ), v(h, θ),

    a_h = F_u cos θ + F_v sin θ,       a_θ = F_v u − F_u v,

and θ = A(κh): δθ = A(κ δh + h δκ), so with r = Aᵀ a_θ

    ∂a/∂ĥ = Bᵀ(a_h + r κ),      ∂a/∂κ̂ = Bᵀ(r h),      ∂a/∂ĉ = 0.

Hessian.  Let Q = dθ/d(ĥ, κ̂) = A [diag(κ)B, diag(h)B] (Nx × 2nc), B_h = [B, 0], and
U = du/d(ĥ, κ̂) = diag(cos θ)B_h − diag(v)Q, V = dv/d(ĥ, κ̂) = diag(sin θ)B_h + diag(u)Q.  The
second variation of a = w uᵀMv is

    δ²a = 2w δuᵀ M δv + F_u·δ²u + F_v·δ²v,

with the pointwise second derivatives u_hθ = −sin θ, u_θθ = −u, v_hθ = cos θ, v_θθ = −v
(u_hh = v_hh = 0) and δ²θ = A(2 δκ δh).  Collecting terms on the (ĥ, κ̂) block:

    ∇²a = w(UᵀMV + VᵀMᵀU)                                 the nonlocal bilinear part
        + B_hᵀ diag(c_hθ) Q + Qᵀ diag(c_hθ) B_h + Qᵀ diag(c_θθ) Q
        + [Bᵀ diag(r) B in the (h, κ) and (κ, h) blocks]    (from a_θ·δ²θ)

    c_hθ = −F_u sin θ + F_v cos θ,      c_θθ = −(F_u u + F_v v).

VᵀMᵀU = (UᵀMV)ᵀ, so the first term is w(P + Pᵀ) with P = UᵀMV.  The last term is pointwise
in (h, κ): it is a Gram matrix of B with weight r/w per unit quadrature weight (the same place
the closure pair's a_θ·δ²θ term goes, ``constraints.ThetaSum``).

On a circle of radius R (h = R, κ = 1/R: θ = σ, X = R sin σ, Y = R(1 − cos σ)) a = πR²
exactly on any grid with Nx > 2.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .spectral import Ops, ops
from .state import Grid


@lru_cache(maxsize=32)
def skew(nmode: int, nx: int) -> np.ndarray:
    """M = ½(Aᵀ − A) for the antiderivative matrix of (nmode, nx), read-only.

    Parameters
    ----------
    nmode, nx : int
        The operator set (``spectral.ops``).

    Returns
    -------
    ndarray
        (Nx, Nx), antisymmetric.
    """
    A = ops(nmode, nx).A
    M = 0.5 * (A.T - A)
    M.setflags(write=False)
    return M


def area(g: Grid, cos: np.ndarray, sin: np.ndarray, o: Ops) -> float:
    """a = w uᵀ M v, the shoelace area of the reconstructed curve (module docstring).

    Parameters
    ----------
    g : Grid
        Grid values.
    cos, sin : ndarray
        cos θ, sin θ on the grid, θ = A(κh).
    o : Ops
        Spectral operators.

    Returns
    -------
    float
    """
    M = skew(o.nmode, o.nx)
    u, v = g.h * cos, g.h * sin
    return o.w * float(u @ (M @ v))


def _forces(g: Grid, cos: np.ndarray, sin: np.ndarray, o: Ops):
    """(u, v, F_u, F_v, a_h, a_θ, r) of the module docstring."""
    M = skew(o.nmode, o.nx)
    u, v = g.h * cos, g.h * sin
    # F_u = w M v, F_v = −w M u
    Fu = o.w * (M @ v)
    Fv = -o.w * (M @ u)
    ah = Fu * cos + Fv * sin
    ath = Fv * u - Fu * v
    r = ath @ o.A  # Aᵀ a_θ
    return u, v, Fu, Fv, ah, ath, r


def area_row(g: Grid, cos: np.ndarray, sin: np.ndarray, o: Ops, scale: float, out: np.ndarray) -> None:
    """out = scale · ∂a/∂x (one Jacobian row, written in place; the c part is left as it is).

    Parameters
    ----------
    g : Grid
        Grid values.
    cos, sin : ndarray
        cos θ, sin θ on the grid.
    o : Ops
        Spectral operators.
    scale : float
        Factor on the row (1/π for g_area = a/π − area).
    out : ndarray
        The row, length 3nc.

    Returns
    -------
    None
    """
    nc = o.nc
    _, _, _, _, ah, _, r = _forces(g, cos, sin, o)
    # ∂a/∂ĥ = Bᵀ(a_h + r κ), ∂a/∂κ̂ = Bᵀ(r h)
    out[:nc] = scale * ((ah + r * g.k) @ o.B)
    out[nc : 2 * nc] = scale * ((r * g.h) @ o.B)


def area_hess_terms(
    g: Grid, cos: np.ndarray, sin: np.ndarray, Q: np.ndarray, o: Ops, scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """scale · ∇²a split as the module docstring: (the Gram weight r/w of the (h, κ) block, the
    rest as a dense (2nc, 2nc) matrix on the (ĥ, κ̂) block).

    Parameters
    ----------
    g : Grid
        Grid values.
    cos, sin : ndarray
        cos θ, sin θ on the grid.
    Q : ndarray
        dθ/d(ĥ, κ̂), (Nx, 2nc).
    o : Ops
        Spectral operators.
    scale : float
        Factor on the Hessian (λ/π for λ·g_area).

    Returns
    -------
    tuple
        (d_hκ of length Nx, per unit weight; dense (2nc, 2nc), symmetric).
    """
    nc = o.nc
    M = skew(o.nmode, o.nx)
    u, v, Fu, Fv, _, _, r = _forces(g, cos, sin, o)
    # U = diag(cos θ) B_h − diag(v) Q,  V = diag(sin θ) B_h + diag(u) Q
    U = -v[:, None] * Q
    U[:, :nc] += cos[:, None] * o.B
    V = u[:, None] * Q
    V[:, :nc] += sin[:, None] * o.B
    # w(P + Pᵀ), P = Uᵀ M V
    P = U.T @ (M @ V)
    H = (scale * o.w) * (P + P.T)
    # B_hᵀ diag(c_hθ) Q + its transpose + Qᵀ diag(c_θθ) Q
    chq = -Fu * sin + Fv * cos
    cqq = -(Fu * u + Fv * v)
    Hhq = o.BT @ ((scale * chq)[:, None] * Q)
    H[:nc, :] += Hhq
    H[:, :nc] += Hhq.T
    H += Q.T @ ((scale * cqq)[:, None] * Q)
    return scale * r / o.w, H
