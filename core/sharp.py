"""The sharp-interface, inextensible limit of the model (paper §Sharp-interface limit, eq. energy_sharp).

As ε → 0 and β → ∞ (SPEC §8; paper Appendix "Formal Sharp Interface Analysis"):

* Cahn–Hilliard tension.  E_well + E_interface = α∫[W(c) + (ε²/2)(∂s c)²] ds is minimised
  across one interface by the equipartition profile (ε²/2)c'² = W(c), so per interface

      γ = α ∫₀¹ √(2W(c)) ε dc = α ε ∫₀¹ c(1−c)/√2 dc = α ε /(6√2),

  half of it in E_well and half in E_interface.  Both conventions (core.params) share E_well and
  E_interface, so γ does not depend on the convention.
* Bending floor (Proposition optimal_kappa).  With L = 2π (inextensible, h ≡ 1), κ̄ = 2πm/L = m
  and c̄ = C₀/L = C (C₀ = 2πC), the turning constraint leaves κ − κ0 c ≡ λ = (2πm − κ0 C₀)/L
  = m − κ0 C, so E_bend = f_b L λ² with f_b = ½ ('equations') or 1 ('table').
* N = 0 (the uniform circle, derived from eq. energy_full_nd with h ≡ 1, κ ≡ m, c ≡ C, no
  interface): E_0 = f_b L (m − κ0 C)² + α L W(C).  Its mismatch m − κ0 C is the same λ as above.
* N = 4 (and any even N ≥ 4, which close generically): E_N = f_b L λ² + γ N (eq. energy_sharp);
  no well energy (c ∈ {0, 1}).  N = 2 does not close generically (it pays extra bending that
  this limit does not give), so it has no sharp energy here.
* The N = 0|4 boundary.  E_0 − E_4 = α L W(C) − 4γ: both bending floors are the same and both
  remaining terms scale with α, so the boundary does not depend on α, κ0, m or the convention:

      W(C*) = 4γ/(α L) = √2 ε /(6π),   C*(1 − C*) = 2 √(√2 ε /(6π)),

  two roots C*_lo < ½ < C*_hi = 1 − C*_lo, with N = 0 the sharp ground state outside
  [C*_lo, C*_hi] and N = 4 inside; no root (N = 0 everywhere) when ε > 6π/(64√2) ≈ 0.208.

Composition-dependent bending modulus b(c) = 1 + Δb·c (``Params.dbend``; core.terms).  The
uniform circle has b(C) everywhere: E_bend = f_b L b(C) λ².  The sharp N ≥ 4 state has b = 1
on its c = 0 domains (length L(1 − C)) and b = 1 + Δb on its c = 1 domains (length LC); with
the turning constraint the bending f_b Σ b_i ∫ u_i² ds is least for u_i = μ/b_i (2 f_b b_i u_i
= μ, one multiplier), so E_bend = f_b (Lλ)² / Σ_i (L_i/b_i) = f_b L λ² b_h with the harmonic
mean b_h = 1/(1 − C Δb/(1 + Δb)) ≤ b(C).  Both are 1 at Δb = 0 (exactly, in floating point).
The N = 0|4 boundary ``boundary_C`` is that of Δb = 0; with Δb ≠ 0 the bending floors differ by
f_b L λ²(b(C) − b_h) > 0 and the boundary (``boundary_C_bend``) depends on α, κ0 and m as well.

At finite β (``energy_sharp_stretched``, ``boundary_C_stretched``) the same ε → 0 limit keeps the
stretch: both states then have one uniform stretch h (for N ≥ 4, Σ ℓ_k (h_k − 1)² at fixed total
length L = 2πh is least for equal h_k), the bending floor becomes f_b 2π λ²/h (λ fixed by the
turning number and the mass, L = 2πh), the interfaces still cost γ each (in arclength), and

    E_0(β) = min_h 2π[f_b λ²/h + f_m (h − 1)² + α h W(C/h)]     (the circle seed, core.seeds)
    E_N(β) = min_h 2π[f_b λ²/h + f_m (h − 1)²] + γ N,           f_m = β/2 or β (convention).

Everything else here is a closed form: arrays broadcast, nothing is solved.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from ..errors import ParamError
from .energy import W
from .params import CONVENTIONS, Params
from .seeds import uniform_energy, uniform_h

L0 = 2.0 * math.pi  # the rest length: inextensible, h ≡ 1


def tension(alpha, eps):
    """Cahn–Hilliard interfacial tension γ = α ε /(6√2) of one interface (SPEC §8).

    Parameters
    ----------
    alpha : float or ndarray
        Mixing strength α.
    eps : float or ndarray
        Interface width ε.

    Returns
    -------
    float or ndarray
        γ, the same in both energy conventions (module docstring).
    """
    return np.asarray(alpha, float) * np.asarray(eps, float) / (6.0 * math.sqrt(2.0))


def _bend_factor(convention: str) -> float:
    if convention not in CONVENTIONS:
        raise ParamError(f"convention must be one of {', '.join(CONVENTIONS)}, got {convention!r}")
    return 0.5 if convention == "equations" else 1.0


def mismatch(kappa0, C, m: int = 1):
    """λ = κ̄ − κ0 c̄ = (2πm − κ0 C₀)/L with L = 2π, C₀ = 2πC (Proposition optimal_kappa).

    Parameters
    ----------
    kappa0 : float or ndarray
        Spontaneous-curvature coupling κ0.
    C : float or ndarray
        Total coverage.
    m : int
        Turning number.

    Returns
    -------
    float or ndarray
        λ = m − κ0 C.
    """
    return m - np.asarray(kappa0, float) * np.asarray(C, float)


def bend_moduli(C, dbend=0.0):
    """The effective bending moduli (b(C), b_h) of the uniform circle and of a sharp N ≥ 4 state
    (module docstring): b(C) = 1 + Δb C and b_h = 1/(1 − C Δb/(1 + Δb)).

    Parameters
    ----------
    C : float or ndarray
        Coverage.
    dbend : float or ndarray
        Δb (> −1).

    Returns
    -------
    tuple
        (b(C), b_h), each exactly 1 at Δb = 0.
    """
    C = np.asarray(C, float)
    db = np.asarray(dbend, float)
    return 1 + db * C, 1 / (1 - C * db / (1 + db))


def sharp_parts(N: int, alpha, eps, kappa0, C, m: int = 1, convention: str = "equations", dbend=0.0) -> dict:
    """The four energy parts and E in the sharp-interface, inextensible limit (eq. energy_sharp).

    Parameters
    ----------
    N : int
        Number of interfaces: 0 (uniform circle) or an even N ≥ 4.
    alpha, eps, kappa0, C : float or ndarray
        Model parameters (broadcast together).
    m : int
        Turning number.
    convention : str
        'equations' (E_bend = ½∫b(c)(κ−κ0c)²) or 'table' (no ½; core.params).
    dbend : float or ndarray
        Δb of the bending modulus b(c) = 1 + Δb c (``bend_moduli``).

    Returns
    -------
    dict
        E_bend, E_well, E_interface, E_metric (0: inextensible) and E.  N = 0: E_bend =
        f_b L b(C) λ², E_well = α L W(C), E_interface = 0.  N ≥ 4: E_bend = f_b L b_h λ², E_well =
        E_interface = γN/2 (equipartition).

    Raises
    ------
    ParamError
        For N = 2 (no generic closed sharp state), odd or negative N, or an unknown convention.
    """
    fb = _bend_factor(convention)
    N = int(N)
    if N != 0 and (N < 4 or N % 2):
        raise ParamError(f"the sharp-interface limit gives energies for N = 0 and even N >= 4, not N = {N}")
    lam = mismatch(kappa0, C, m)
    a = np.asarray(alpha, float)
    b_circle, b_sharp = bend_moduli(C, dbend)
    zero = np.zeros(np.broadcast(lam, a, np.asarray(eps, float), b_circle).shape)
    # f_b L b λ², b = b(C) for the circle and b_h for the sharp state (1.0 at Δb = 0)
    bend = fb * L0 * lam**2 * (b_circle if N == 0 else b_sharp) + zero
    if N == 0:
        well = a * L0 * W(np.asarray(C, float)) + zero
        inter = zero.copy()
    else:
        well = 0.5 * N * tension(alpha, eps) + zero
        inter = well.copy()
    out = {"E_bend": bend, "E_well": well, "E_interface": inter, "E_metric": zero.copy()}
    out = {k: (float(v) if np.ndim(v) == 0 else v) for k, v in out.items()}
    out["E"] = out["E_bend"] + out["E_well"] + out["E_interface"]
    return out


def energy_sharp(N: int, alpha, eps, kappa0, C, m: int = 1, convention: str = "equations", dbend=0.0):
    """E_sharp of the N-interface state (paper eq. energy_sharp; N = 0 from eq. energy_full_nd).

    Parameters
    ----------
    N : int
        0 or an even N ≥ 4.
    alpha, eps, kappa0, C : float or ndarray
        Model parameters (broadcast together).
    m : int
        Turning number.
    convention : str
        'equations' or 'table'.
    dbend : float or ndarray
        Δb of b(c) = 1 + Δb c.

    Returns
    -------
    float or ndarray
        f_b L b(C) λ² + α L W(C) (N = 0) or f_b L b_h λ² + γ N (N ≥ 4), L = 2π.
    """
    return sharp_parts(N, alpha, eps, kappa0, C, m, convention, dbend)["E"]


def energy_sharp_params(N: int, p: Params) -> float:
    """``energy_sharp`` at the model parameters of ``p`` (β, N_mode, closure are not used).

    Parameters
    ----------
    N : int
        0 or an even N ≥ 4.
    p : Params
        Model parameters.

    Returns
    -------
    float
    """
    return float(energy_sharp(N, p.alpha, p.eps, p.kappa0, p.C, p.m, p.convention, p.dbend))


# ε above which W(C) < 4γ/(αL) for every C (max W = 1/64 at C = ½): no N = 0|4 boundary
EPS_NO_BOUNDARY = 6.0 * math.pi / (64.0 * math.sqrt(2.0))


def boundary_C(eps: float) -> tuple[float, ...]:
    """The predicted N = 0|4 boundary: the C where E_0 = E_4 in the sharp limit (module docstring).

    Parameters
    ----------
    eps : float
        Interface width ε (> 0).

    Returns
    -------
    tuple of float
        (C_lo, C_hi) with C_hi = 1 − C_lo: N = 4 is the lower of the two for C_lo < C < C_hi.
        Independent of α, κ0, m and the convention.  Empty when ε ≥ ``EPS_NO_BOUNDARY`` (N = 0
        lower everywhere; at equality the two roots merge at ½ and N = 4 never wins).
    """
    eps = float(eps)
    if not eps > 0 or not math.isfinite(eps):
        raise ParamError(f"eps must be a finite number > 0, got {eps!r}")
    if eps >= EPS_NO_BOUNDARY:
        return ()
    q = 2.0 * math.sqrt(math.sqrt(2.0) * eps / (6.0 * math.pi))  # C(1 − C)
    r = math.sqrt(1.0 - 4.0 * q)
    lo = 2.0 * q / (1.0 + r)  # = (1 − r)/2, without cancellation at small ε
    return (lo, 1.0 - lo)


def _roots_in_C(f, n: int) -> tuple[float, ...]:
    """The roots of f(C) on C ∈ [0.001, 0.999]: sign changes of a scan of n points, each
    polished by Brent's method to 1e-12 (a scan point where f is exactly 0 is a root)."""
    cs = np.linspace(1e-3, 1.0 - 1e-3, int(n))
    fs = [f(c) for c in cs]
    out = []
    for k in range(len(cs) - 1):
        if fs[k] == 0.0:
            out.append(float(cs[k]))
        elif fs[k] * fs[k + 1] < 0:
            out.append(float(brentq(f, cs[k], cs[k + 1], xtol=1e-12, rtol=1e-12)))
    return tuple(out)


def boundary_C_bend(p: Params, n: int = 200) -> tuple[float, ...]:
    """The N = 0|4 boundary in C of the inextensible sharp limit with the bending modulus of
    ``p`` (module docstring): the roots of E_0 − E_4 = f_b L λ²(b(C) − b_h(C)) + α L W(C) − 4γ.

    At Δb = 0 the bending terms cancel and these are ``boundary_C(p.eps)``; with Δb ≠ 0 (either
    sign) the separated state's harmonic modulus b_h < b(C) favours it and the roots depend on
    α, κ0, m and the convention too.

    Parameters
    ----------
    p : Params
        Model parameters (its C is not used).
    n : int
        Points of the scan of C ∈ [0.001, 0.999] for sign changes.

    Returns
    -------
    tuple of float
        The roots, increasing (each to 1e-12 by Brent's method).
    """

    def f(C: float) -> float:
        q = p.with_(C=float(C))
        return energy_sharp_params(0, q) - energy_sharp_params(4, q)

    return _roots_in_C(f, n)


def stretch_sharp(p: Params) -> float:
    """The uniform stretch h of the sharp N ≥ 4 state at finite β: the root of
    −f_b λ²/h² + 2 f_m (h − 1) = 0 (module docstring), in [1, 1 + f_b λ²/(2 f_m)].

    Parameters
    ----------
    p : Params
        Model parameters (β, κ0, m, C and the convention are used).

    Returns
    -------
    float
        h ≥ 1 (1 when λ = 0).
    """
    return 1.0 + _stretch_excess(p)


def _bend_floor(p: Params) -> float:
    # b_h λ² of the sharp N ≥ 4 state (λ² at Δb = 0: b_h is exactly 1 there)
    return float(mismatch(p.kappa0, p.C, p.m)) ** 2 * float(bend_moduli(p.C, p.dbend)[1])


def _stretch_excess(p: Params) -> float:
    # u = h − 1 solves 2 f_m u (1 + u)² = f_b λ² (no cancellation in h − 1 at large β)
    fb, fm = p.bend_factor, p.metric_factor
    lam2 = _bend_floor(p)
    if lam2 == 0.0:
        return 0.0
    hi = fb * lam2 / (2.0 * fm)
    return float(brentq(lambda u: 2.0 * fm * u * (1.0 + u) ** 2 - fb * lam2, 0.0, hi, xtol=1e-300, rtol=1e-15))


def energy_sharp_stretched(N: int, p: Params) -> float:
    """E in the sharp-interface limit ε → 0 at the finite β of ``p`` (module docstring).

    Parameters
    ----------
    N : int
        0 (the uniform circle, the exact minimum over its stretch) or an even N ≥ 4.
    p : Params
        Model parameters.

    Returns
    -------
    float
        E_0(β) or E_N(β); both tend to ``energy_sharp`` as β → ∞.

    Raises
    ------
    ParamError
        For N = 2 or an odd or negative N.
    """
    N = int(N)
    if N != 0 and (N < 4 or N % 2):
        raise ParamError(f"the sharp-interface limit gives energies for N = 0 and even N >= 4, not N = {N}")
    if N == 0:
        return float(uniform_energy(uniform_h(p), p))  # b(C/h) included
    u = _stretch_excess(p)
    lam2 = _bend_floor(p)
    return L0 * (p.bend_factor * lam2 / (1.0 + u) + p.metric_factor * u**2) + N * float(tension(p.alpha, p.eps))


def boundary_C_stretched(p: Params, n: int = 50) -> tuple[float, ...]:
    """The N = 0|4 boundary in C at ε → 0 and the finite β of ``p``: the roots of E_0(β) − E_4(β).

    Parameters
    ----------
    p : Params
        Model parameters (its C is not used).
    n : int
        Points of the scan of C ∈ [0.001, 0.999] for sign changes (the two roots lie far apart:
        near C*_lo and C*_hi of ``boundary_C``, moved by the stretch).

    Returns
    -------
    tuple of float
        The roots, increasing (each to 1e-12 by Brent's method).  At β = 20 (κ0 = 3, m = 1) the
        upper one moves much more than the lower: there |λ| = |1 − κ0C| is large, and so is the
        circle's stretch.
    """

    def f(C: float) -> float:
        q = p.with_(C=float(C))
        return energy_sharp_stretched(0, q) - energy_sharp_stretched(4, q)

    return _roots_in_C(f, n)
