"""The free energy (paper eq. energy_full_nd), its four parts, gradient and exact Hessian.

With u = κ − κ0 c, W(c) = ¼c²(1−c)², p = ∂σc and the trapezoid rule Σ_j w(·)_j:

    E_bend      = f_b  Σ w u² h                 f_b = ½ ('equations') or 1 ('table')
    E_metric    = f_m  Σ w (h − 1)²             f_m = β/2 ('equations') or β ('table')
    E_well      = α    Σ w W(c) h
    E_interface = α ε²/2 Σ w p² / h             (= α ∫ (ε²/2)(∂s c)² ds, ∂s = h⁻¹∂σ)

Every term is a pointwise function e(h, κ, c, p) on the grid, so the Hessian in grid
variables is a 4×4 block per point and the coefficient Hessian is a sum of Gram matrices
Bᵀ diag(w ∂²e) B (with D = B·Dc for the p-terms).
"""

from __future__ import annotations

import numpy as np

from .params import Params
from .spectral import Ops, ops
from .state import Grid, on_grid

PARTS = ("E_bend", "E_well", "E_interface", "E_metric")


def W(c):
    """Double well W(c) = ¼c²(1−c)² (paper eq. cahn).

    Parameters
    ----------
    c : float or ndarray
        Coverage.

    Returns
    -------
    float or ndarray
    """
    return 0.25 * c * c * (1 - c) ** 2


def dW(c):
    """W'(c) = ½ c(1−c)(1−2c).

    Parameters
    ----------
    c : float or ndarray
        Coverage.

    Returns
    -------
    float or ndarray
    """
    return 0.5 * c * (1 - c) * (1 - 2 * c)


def d2W(c):
    """W''(c) = ½(1 − 6c + 6c²); negative on the spinodal interval.

    Parameters
    ----------
    c : float or ndarray
        Coverage.

    Returns
    -------
    float or ndarray
    """
    return 0.5 * (1 - 6 * c + 6 * c * c)


def parts_on_grid(g: Grid, p: Params, w: float) -> dict[str, float]:
    """The four parts of E from grid values (module docstring; paper eq. energy_full_nd).

    Parameters
    ----------
    g : Grid
        h, κ, c, ∂σc on the quadrature grid.
    p : Params
        Model parameters (convention included).
    w : float
        Trapezoid weight 2π/Nx.

    Returns
    -------
    dict
        E_bend, E_well, E_interface, E_metric.
    """
    u = g.k - p.kappa0 * g.c
    return {
        "E_bend": p.bend_factor * w * float(np.sum(u * u * g.h)),
        "E_well": p.alpha * w * float(np.sum(W(g.c) * g.h)),
        "E_interface": 0.5 * p.alpha * p.eps**2 * w * float(np.sum(g.cp**2 / g.h)),
        "E_metric": p.metric_factor * w * float(np.sum((g.h - 1) ** 2)),
    }


def energy_parts(x: np.ndarray, p: Params) -> dict[str, float]:
    """The four parts of the discrete energy and their sum (paper eq. energy_full_nd).

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.

    Returns
    -------
    dict
        E_bend, E_well, E_interface, E_metric and E.
    """
    o = ops(p.nmode, p.nx)
    d = parts_on_grid(on_grid(x, o), p, o.w)
    d["E"] = sum(d[k] for k in PARTS)
    return d


def energy(x: np.ndarray, p: Params) -> float:
    """The discrete energy E(x) (paper eq. energy_full_nd), summed in one pass.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.

    Returns
    -------
    float
    """
    o = ops(p.nmode, p.nx)
    return _energy_grid(on_grid(x, o), p, o.w)


def _energy_grid(g: Grid, p: Params, w: float) -> float:
    u = g.k - p.kappa0 * g.c
    a2 = 0.5 * p.alpha * p.eps**2
    # e = f_b u² h + f_m (h−1)² + α W(c) h + a2 p²/h
    e = p.bend_factor * u * u * g.h + p.metric_factor * (g.h - 1) ** 2 + p.alpha * W(g.c) * g.h + a2 * g.cp**2 / g.h
    return w * float(np.sum(e))


def grid_gradient(g: Grid, p: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pointwise ∂e/∂h, ∂e/∂κ, ∂e/∂c, ∂e/∂p of the energy density (without the weight w).

    Parameters
    ----------
    g : Grid
        Grid values.
    p : Params
        Model parameters.

    Returns
    -------
    tuple of ndarray
        (e_h, e_κ, e_c, e_p), each of length Nx.
    """
    fb, fm, al, k0 = p.bend_factor, p.metric_factor, p.alpha, p.kappa0
    a2 = 0.5 * al * p.eps**2
    u = g.k - k0 * g.c
    eh = fb * u * u + 2 * fm * (g.h - 1) + al * W(g.c) - a2 * g.cp**2 / g.h**2
    ek = 2 * fb * u * g.h
    ec = -2 * fb * k0 * u * g.h + al * dW(g.c) * g.h
    ep = 2 * a2 * g.cp / g.h
    return eh, ek, ec, ep


def energy_grad(x: np.ndarray, p: Params) -> tuple[float, np.ndarray]:
    """E and its gradient ∂E/∂x in coefficient space.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.

    Returns
    -------
    E : float
    grad : ndarray
        ∂E/∂x, same shape as x.
    """
    o = ops(p.nmode, p.nx)
    g = on_grid(x, o)
    eh, ek, ec, ep = grid_gradient(g, p)
    G = o.w * np.stack([eh, ek, ec]) @ o.B  # (3, nc): Bᵀ(w ∂e)
    G[2] += o.w * (ep @ o.D)  # + Dᵀ(w ∂e/∂p)
    return _energy_grid(g, p, o.w), G.ravel()


def energy_hess(x: np.ndarray, p: Params) -> np.ndarray:
    """The exact Hessian ∂²E/∂x² (sum of Gram matrices, module docstring).

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.

    Returns
    -------
    ndarray
        Symmetric (3nc, 3nc).
    """
    o = ops(p.nmode, p.nx)
    return _hess_grid(on_grid(x, o), p, o)


def _hess_grid(g: Grid, p: Params, o: Ops, lag: tuple | None = None) -> np.ndarray:
    """∂²E/∂x²; with lag = (d_hκ, d_hc) the Gram matrices S(d) are subtracted from the (h, κ)
    and (h, c) blocks (the constraint terms of ∇²L, one batched Gram product for both)."""
    fb, fm, al, k0 = p.bend_factor, p.metric_factor, p.alpha, p.kappa0
    a2 = 0.5 * al * p.eps**2
    u = g.k - k0 * g.c
    h = g.h
    # pointwise second derivatives of e(h, κ, c, p)
    ehh = 2 * fm + 2 * a2 * g.cp**2 / h**3
    ehk = 2 * fb * u
    ehc = -2 * fb * k0 * u + al * dW(g.c)
    ekk = 2 * fb * h
    ekc = -2 * fb * k0 * h
    ecc = 2 * fb * k0 * k0 * h + al * d2W(g.c) * h
    ehp = -2 * a2 * g.cp / h**2
    epp = 2 * a2 / h
    if lag is not None:
        ehk = ehk - lag[0]
        ehc = ehc - lag[1]
    S = o.gram(np.stack([ehh, ehk, ehc, ekk, ekc, ecc, ehp, epp]))
    nc = o.nc
    H = np.empty((3 * nc, 3 * nc))
    # Bᵀ diag(·) D = S Dc and Dᵀ diag(·) D = Dcᵀ S Dc, Dc a signed permutation
    hc = S[2] + o.times_Dc(S[6])
    cc = S[5] + o.times_Dc(o.times_Dc(S[7]).T)
    hh, hk, kk, kc = S[0], S[1], S[3], S[4]
    blocks = ((hh, hk, hc), (hk.T, kk, kc), (hc.T, kc.T, cc))
    for i in range(3):
        for j in range(3):
            H[i * nc : (i + 1) * nc, j * nc : (j + 1) * nc] = blocks[i][j]
    return H
