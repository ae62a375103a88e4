"""The energy's terms, each declared once: its density e(h, κ, c, p; P) and its derivatives.

The energy is a sum of pointwise densities on the quadrature grid (trapezoid weight w),

    E = Σ_terms w Σ_j e_t(h_j, κ_j, c_j, p_j; P),      p = ∂σc,

so its gradient and exact Hessian follow from each density's first derivatives (e_h, e_κ, e_c,
e_p) and its symmetric 4×4 block of second derivatives (hh, hκ, hc, hp, κκ, κc, κp, cc, cp,
pp) alone (``core.energy`` assembles them; ``core.kernels`` compiles the same functions).  With
u = κ − κ0 c, b(c) = 1 + Δb·c and W(c) = ¼c²(1−c)²:

    E_bend      e = f_b b(c) u² h                 f_b = ½ ('equations') or 1 ('table')
    E_well      e = α W(c) h
    E_interface e = (αε²/2) p²/h                  (= α ∫ (ε²/2)(∂s c)² ds, ∂s = h⁻¹∂σ)
    E_metric    e = f_m (h − 1)²                  f_m = β/2 ('equations') or β ('table')

P is the flat coefficient vector (``coefficients``): f_b, f_m, α, κ0, αε²/2, Δb at the indices
FB, FM, AL, K0, A2, DB.

Each function is plain arithmetic on its arguments: called from Python on NumPy arrays it is
the vectorised NumPy path; ``register_jitable`` makes the *same* function callable from the
compiled kernels on scalars.  Two products are written through helpers because c2ca47b's two
paths evaluated them in different orders and both are kept bit for bit: ``scaled_sq(a, x)`` is
a·(x·x) in NumPy and (a·x)·x compiled; ``x**3`` is libm's pow in NumPy and x·x·x compiled
(numba expands small integer powers).  A term's zero derivatives are declared (``first``,
``second``: the nonzero slots) and never evaluated or added: the assembly skips them, and skips
a Gram product no term needs.  ``rank`` is the position of a term in the pointwise sum (the
order of c2ca47b's formula e = bend + metric + well + interface, which fixes the rounding); the
terms are listed in the order of the parts (``core.energy.PARTS``).

The compiled kernels are cached on disk by numba, which does not notice a change of this file
(only of the file a kernel is defined in): ``core.kernels`` guards its cache with a hash of
this file's source (``core.kernels.terms_cache_fresh``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

try:
    from numba.extending import overload, register_jitable

    # error_model numpy: a division by zero gives inf/nan as NumPy does (core.kernels._jit)
    _jitable = register_jitable(error_model="numpy")
except ImportError:  # pragma: no cover - without numba only the NumPy path runs
    overload = None  # type: ignore[assignment]

    def _jitable(f):
        return f


# indices of the coefficient vector P
FB, FM, AL, K0, A2, DB = range(6)
NCOEF = 6
FIRST = ("h", "k", "c", "p")  # the slots of a first derivative e_h, e_κ, e_c, e_p
SECOND = ("hh", "hk", "hc", "hp", "kk", "kc", "kp", "cc", "cp", "pp")  # of a second derivative


def coefficients(p) -> np.ndarray:
    """The coefficient vector P the terms read, from ``Params`` (the one place it is built).

    Parameters
    ----------
    p : Params
        Model parameters (convention included).

    Returns
    -------
    ndarray
        (f_b, f_m, α, κ0, αε²/2, Δb) at FB, FM, AL, K0, A2, DB.
    """
    return np.array([p.bend_factor, p.metric_factor, p.alpha, p.kappa0, 0.5 * p.alpha * p.eps**2, p.dbend])


# -- helpers: the same source on both paths -----------------------------------------------------
def scaled_sq(a, x):
    """a·x²: a·(x·x) in NumPy, (a·x)·x compiled (the orders of c2ca47b's two paths).

    Parameters
    ----------
    a, x : float or ndarray

    Returns
    -------
    float or ndarray
    """
    return a * x**2


if overload is not None:

    @overload(scaled_sq, jit_options={"error_model": "numpy"})
    def _scaled_sq(a, x):
        def impl(a, x):
            return a * x * x

        return impl


@_jitable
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


@_jitable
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


@_jitable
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


# -- E_bend = f_b Σ w b(c) u² h,  u = κ − κ0 c,  b = 1 + Δb c ---------------------------------
@_jitable
def _bend_e(h, k, c, p, P):
    """e = f_b b u² h."""
    u = k - P[K0] * c
    b = 1 + P[DB] * c
    # e = f_b b u² h
    return P[FB] * b * u * u * h


@_jitable
def _bend_shape(h, k, c, p, P):
    """e / f_b = b u² h."""
    u = k - P[K0] * c
    b = 1 + P[DB] * c
    # e / f_b = b u² h
    return b * u * u * h


@_jitable
def _bend_d1(h, k, c, p, P):
    """(e_h, e_κ, e_c, e_p) = (f_b b u², 2 f_b b u h, f_b (Δb u − 2κ0 b) u h, 0)."""
    fb, k0, db = P[FB], P[K0], P[DB]
    u = k - k0 * c
    b = 1 + db * c
    eh = fb * b * u * u  # f_b b u²
    ek = 2 * fb * b * u * h  # 2 f_b b u h
    ec = fb * (db * u - 2 * b * k0) * u * h  # f_b (Δb u − 2 κ0 b) u h
    return eh, ek, ec, 0.0


@_jitable
def _bend_d2(h, k, c, p, P):
    """The nonzero second derivatives hκ, hc, κκ, κc, cc (each line's comment)."""
    fb, k0, db = P[FB], P[K0], P[DB]
    u = k - k0 * c
    b = 1 + db * c
    ehk = 2 * fb * b * u  # 2 f_b b u
    ehc = fb * (db * u - 2 * b * k0) * u  # f_b (Δb u − 2 κ0 b) u
    ekk = 2 * fb * b * h  # 2 f_b b h
    ekc = 2 * fb * (db * u - b * k0) * h  # 2 f_b (Δb u − κ0 b) h
    ecc = 2 * fb * (b * k0 - 2 * db * u) * k0 * h  # 2 f_b (κ0 b − 2 Δb u) κ0 h
    return 0.0, ehk, ehc, 0.0, ekk, ekc, 0.0, ecc, 0.0, 0.0


# -- E_well = α Σ w W(c) h -------------------------------------------------------------------
@_jitable
def _well_e(h, k, c, p, P):
    """e = α W(c) h."""
    # e = α W(c) h
    return P[AL] * W(c) * h


@_jitable
def _well_shape(h, k, c, p, P):
    """e / α = W(c) h."""
    return W(c) * h


@_jitable
def _well_d1(h, k, c, p, P):
    """(e_h, e_κ, e_c, e_p) = (α W, 0, α W' h, 0)."""
    al = P[AL]
    # (α W, 0, α W' h, 0)
    return al * W(c), 0.0, al * dW(c) * h, 0.0


@_jitable
def _well_d2(h, k, c, p, P):
    """hc = α W', cc = α W'' h."""
    al = P[AL]
    # hc = α W', cc = α W'' h
    return 0.0, 0.0, al * dW(c), 0.0, 0.0, 0.0, 0.0, al * d2W(c) * h, 0.0, 0.0


# -- E_interface = (αε²/2) Σ w p²/h ----------------------------------------------------------
@_jitable
def _interface_e(h, k, c, p, P):
    """e = (αε²/2) p²/h."""
    # e = a2 p²/h
    return scaled_sq(P[A2], p) / h


@_jitable
def _interface_shape(h, k, c, p, P):
    """e / (αε²/2) = p²/h."""
    return p**2 / h


@_jitable
def _interface_d1(h, k, c, p, P):
    """(e_h, e_κ, e_c, e_p) = (−a2 p²/h², 0, 0, 2 a2 p/h), a2 = αε²/2."""
    a2 = P[A2]
    # (−a2 p²/h², 0, 0, 2 a2 p/h)
    return -(scaled_sq(a2, p) / (h * h)), 0.0, 0.0, 2 * a2 * p / h


@_jitable
def _interface_d2(h, k, c, p, P):
    """hh = 2 a2 p²/h³, hp = −2 a2 p/h², pp = 2 a2/h."""
    a2 = P[A2]
    ehh = scaled_sq(2 * a2, p) / h**3  # 2 a2 p²/h³
    ehp = -2 * a2 * p / (h * h)  # −2 a2 p/h²
    epp = 2 * a2 / h  # 2 a2/h
    return ehh, 0.0, 0.0, ehp, 0.0, 0.0, 0.0, 0.0, 0.0, epp


# -- E_metric = f_m Σ w (h − 1)² ---------------------------------------------------------------
@_jitable
def _metric_e(h, k, c, p, P):
    """e = f_m (h − 1)²."""
    # e = f_m (h − 1)²
    return P[FM] * (h - 1) ** 2


@_jitable
def _metric_shape(h, k, c, p, P):
    """e / f_m = (h − 1)²."""
    return (h - 1) ** 2


@_jitable
def _metric_d1(h, k, c, p, P):
    """(e_h, e_κ, e_c, e_p) = (2 f_m (h − 1), 0, 0, 0)."""
    # (2 f_m (h − 1), 0, 0, 0)
    return 2 * P[FM] * (h - 1), 0.0, 0.0, 0.0


@_jitable
def _metric_d2(h, k, c, p, P):
    """hh = 2 f_m (a constant: the assembly broadcasts it)."""
    return 2 * P[FM], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@dataclass(frozen=True)
class Term:
    """One energy term: E_t = factor(P) · w Σ shape = w Σ e (the two agree to round-off).

    name      its part's name (``core.energy.PARTS``, store columns, ``solve --json``)
    tex       TeX label for figures
    reads     the ``Params`` fields its coefficients come from
    e         the density e(h, κ, c, p, P)
    d1        (e_h, e_κ, e_c, e_p), zeros where ``first`` does not name the slot
    d2        the ten second derivatives in ``SECOND``'s order, zeros outside ``second``
    first     the slots of ``FIRST`` where e's first derivative is not identically zero
    second    the slots of ``SECOND`` where e's second derivative is not identically zero
    factor    index in P of the coefficient the part is reported with (E_t = P[factor]·w Σ shape,
              the arithmetic of c2ca47b's ``parts_on_grid``)
    shape     e / P[factor]
    rank      position in the pointwise sum of the densities (module docstring)
    """

    name: str
    tex: str
    reads: tuple[str, ...]
    e: Callable[..., Any]
    d1: Callable[..., Any]
    d2: Callable[..., Any]
    first: tuple[str, ...]
    second: tuple[str, ...]
    factor: int
    shape: Callable[..., Any]
    rank: int


TERMS: tuple[Term, ...] = (
    Term(
        "E_bend", r"E_{\rm bend}", ("convention", "kappa0", "dbend"), _bend_e, _bend_d1, _bend_d2,
        ("h", "k", "c"), ("hk", "hc", "kk", "kc", "cc"), FB, _bend_shape, 0,
    ),
    Term(
        "E_well", r"E_{\rm well}", ("alpha",), _well_e, _well_d1, _well_d2,
        ("h", "c"), ("hc", "cc"), AL, _well_shape, 2,
    ),
    Term(
        "E_interface", r"E_{\rm int}", ("alpha", "eps"), _interface_e, _interface_d1, _interface_d2,
        ("h", "p"), ("hh", "hp", "pp"), A2, _interface_shape, 3,
    ),
    Term(
        "E_metric", r"E_{\rm metric}", ("beta", "convention"), _metric_e, _metric_d1, _metric_d2,
        ("h",), ("hh",), FM, _metric_shape, 1,
    ),
)  # fmt: skip


def summed(terms: tuple[Term, ...] = TERMS) -> tuple[Term, ...]:
    """The terms in the order their densities are added (``rank``).

    Parameters
    ----------
    terms : tuple of Term

    Returns
    -------
    tuple of Term
    """
    return tuple(sorted(terms, key=lambda t: t.rank))
