"""The free energy (paper eq. energy_full_nd), its parts, gradient and exact Hessian, assembled
from the terms of ``core.terms``.

With the pointwise densities e_t(h, κ, c, p; P) of the terms (p = ∂σc) and the trapezoid
rule Σ_j w(·)_j:

    E = w Σ_j e(h_j, κ_j, c_j, p_j),   e = Σ_t e_t          (the terms in ``rank`` order)
    E_t = P[factor_t] · w Σ_j shape_t                        (each part as c2ca47b reported it)
    ∂E/∂x = Bᵀ(w e_h; w e_κ; w e_c) + [0; 0; Dᵀ(w e_p)]        (D = B·Dc = ∂σ on the grid)

Every term is pointwise, so the Hessian in grid variables is a symmetric 4×4 block per point and
the coefficient Hessian is a sum of Gram matrices S(d) = Bᵀ diag(w d) B of the second
derivatives d = e_ab: for a, b ∈ {h, κ, c} directly, and through D = B·Dc for the p-couplings,

    (h,c) += S(e_hp) Dc,  (κ,c) += S(e_κp) Dc,  (c,c) += S(e_cp) Dc + (S(e_cp) Dc)ᵀ + Dcᵀ S(e_pp) Dc

(``Ops.gram``).  Only the products some term declares nonzero are formed (``gram_slots``,
decided once from the terms' declarations).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import terms as _t
from .params import Params
from .spectral import Ops, ops
from .state import Grid, on_grid
from .terms import TERMS, Term, W, d2W, dW  # noqa: F401  (W, dW, d2W: the double well, re-exported)

PARTS = tuple(t.name for t in TERMS)
# the Gram products of ∇²E in the order they are formed (c2ca47b's eight first); hk and hc are
# always formed (the constraints' Gram coefficients of ∇²L go there, ``_hess_grid``'s lag)
GRAM_ORDER = ("hh", "hk", "hc", "kk", "kc", "cc", "hp", "pp", "kp", "cp")
_ALWAYS = ("hk", "hc")


@lru_cache(maxsize=8)
def gram_slots(terms: tuple[Term, ...] = TERMS) -> tuple[str, ...]:
    """The second-derivative slots whose Gram products ∇²E needs, in ``GRAM_ORDER``.

    Parameters
    ----------
    terms : tuple of Term

    Returns
    -------
    tuple of str
        Every slot some term declares nonzero, and hk, hc.
    """
    used = {s for t in terms for s in t.second} | set(_ALWAYS)
    return tuple(s for s in GRAM_ORDER if s in used)


_SUMMED = _t.summed(TERMS)


def _order(terms: tuple[Term, ...]) -> tuple[Term, ...]:
    """The terms in summation order (precomputed for the model's own terms)."""
    return _SUMMED if terms is TERMS else _t.summed(terms)


def _total(values):
    """Σ of the values in order (a left fold, the order of a written-out sum), or 0.0 for none."""
    if not values:
        return 0.0
    acc = values[0]
    for v in values[1:]:
        acc = acc + v
    return acc


def _args(g: Grid, P: np.ndarray) -> tuple:
    return g.h, g.k, g.c, g.cp, P


def parts_on_grid(g: Grid, p: Params, w: float, terms: tuple[Term, ...] = TERMS) -> dict[str, float]:
    """The parts of E from grid values: E_t = P[factor]·w·Σ shape_t (module docstring).

    Parameters
    ----------
    g : Grid
        h, κ, c, ∂σc on the quadrature grid.
    p : Params
        Model parameters (convention included).
    w : float
        Trapezoid weight 2π/Nx.
    terms : tuple of Term
        The energy's terms (``core.terms.TERMS``).

    Returns
    -------
    dict
        One entry per term, in the terms' order.
    """
    P = _t.coefficients(p)
    a = _args(g, P)
    # E_t = P[factor] w Σ_j shape_t
    return {t.name: float(P[t.factor]) * w * float(np.sum(t.shape(*a))) for t in terms}


def energy_parts(x: np.ndarray, p: Params) -> dict[str, float]:
    """The parts of the discrete energy and their sum (paper eq. energy_full_nd).

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.

    Returns
    -------
    dict
        The parts (``PARTS``) and E.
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


def _energy_grid(g: Grid, p: Params, w: float, terms: tuple[Term, ...] = TERMS) -> float:
    a = _args(g, _t.coefficients(p))
    # e = Σ_t e_t (in rank order);  E = w Σ_j e_j
    e = _total([t.e(*a) for t in _order(terms)])
    return w * float(np.sum(e))


def grid_gradient(g: Grid, p: Params, terms: tuple[Term, ...] = TERMS) -> tuple[np.ndarray, ...]:
    """Pointwise ∂e/∂h, ∂e/∂κ, ∂e/∂c, ∂e/∂p of the energy density (without the weight w).

    Parameters
    ----------
    g : Grid
        Grid values.
    p : Params
        Model parameters.
    terms : tuple of Term
        The energy's terms.

    Returns
    -------
    tuple of ndarray
        (e_h, e_κ, e_c, e_p), each of length Nx.
    """
    a = _args(g, _t.coefficients(p))
    ts = _order(terms)
    d1 = [t.d1(*a) for t in ts]
    nx = g.h.size
    out = []
    for i, s in enumerate(_t.FIRST):
        # e_s = Σ_t (e_t)_s over the terms that declare it
        v = _total([d[i] for t, d in zip(ts, d1, strict=True) if s in t.first])
        out.append(np.full(nx, v) if np.ndim(v) == 0 else v)
    return tuple(out)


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


def grid_second(g: Grid, p: Params, terms: tuple[Term, ...] = TERMS) -> dict[str, np.ndarray]:
    """The pointwise second derivatives e_ab of the density that ∇²E needs (``gram_slots``).

    Parameters
    ----------
    g : Grid
        Grid values.
    p : Params
        Model parameters.
    terms : tuple of Term
        The energy's terms.

    Returns
    -------
    dict
        slot -> array of length Nx (zeros for hk, hc when no term has them).
    """
    a = _args(g, _t.coefficients(p))
    ts = _order(terms)
    d2 = [t.d2(*a) for t in ts]
    nx = g.h.size
    out = {}
    for s in gram_slots(terms):
        i = _t.SECOND.index(s)
        # e_s = Σ_t (e_t)_s over the terms that declare it
        v = _total([d[i] for t, d in zip(ts, d2, strict=True) if s in t.second])
        out[s] = np.full(nx, float(v)) if np.ndim(v) == 0 else v
    return out


def _hess_grid(g: Grid, p: Params, o: Ops, lag: tuple | None = None, terms: tuple[Term, ...] = TERMS) -> np.ndarray:
    """∂²E/∂x²; with lag = (d_hκ, d_hc) the Gram matrices S(d) are subtracted from the (h, κ)
    and (h, c) blocks (the constraint terms of ∇²L, one batched Gram product with the others)."""
    d = grid_second(g, p, terms)
    if lag is not None:
        d["hk"] = d["hk"] - lag[0]
        d["hc"] = d["hc"] - lag[1]
    slots = tuple(d)
    S = dict(zip(slots, o.gram(np.stack([d[s] for s in slots])), strict=True))
    nc = o.nc
    zero = np.zeros((nc, nc))

    def get(s):
        return S[s] if s in S else zero

    # Bᵀ diag(·) D = S Dc and Dᵀ diag(·) D = Dcᵀ S Dc, Dc a signed permutation
    hc = get("hc")
    if "hp" in S:
        hc = hc + o.times_Dc(S["hp"])
    kc = get("kc")
    if "kp" in S:
        kc = kc + o.times_Dc(S["kp"])
    cc = get("cc")
    if "cp" in S:
        cpD = o.times_Dc(S["cp"])
        cc = cc + cpD + cpD.T
    if "pp" in S:
        cc = cc + o.times_Dc(o.times_Dc(S["pp"]).T)
    hh, hk, kk = get("hh"), get("hk"), get("kk")
    H = np.empty((3 * nc, 3 * nc))
    blocks = ((hh, hk, hc), (hk.T, kk, kc), (hc.T, kc.T, cc))
    for i in range(3):
        for j in range(3):
            H[i * nc : (i + 1) * nc, j * nc : (j + 1) * nc] = blocks[i][j]
    return H
