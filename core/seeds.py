"""Initial states: named seeds, the uniform-state solve, constraint-compliant warm starts.

circle   the best uniform state (SPEC §6 / issue): h, κ, c constant with κ = m/h and
         c = C/h (turning and mass), closure automatic; h minimises the 1-D energy
             e(h) = 2π [ f_b (m − κ0 C)²/h + f_m (h − 1)² + α h W(C/h) ].
         At α = 1024, C = 0.43 ('table') the minimiser is h ≈ 0.45, where c = C/h lies
         outside the spinodal; the naive c ≡ C, h ≡ 1 is spinodal there.
acorn / peanut / polygon
         c = C + a cos kσ, k = 1, 2, 3 (targets N = 2, 4, 6), h ≡ 1 and, for k ≥ 2, the
         sharp-interface optimal curvature κ = m + κ0 (c − C) (paper eq. optimal_kappa);
         every seed satisfies all four constraints exactly.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .energy import W, dW
from .params import Params
from .spectral import ops

SEEDS = {"circle": 0, "acorn": 1, "peanut": 2, "polygon": 3}
SEED_NAMES = tuple(SEEDS)


def uniform_energy(h: np.ndarray | float, p: Params) -> np.ndarray | float:
    """Energy of the uniform state with stretch h: 2π[f_b(m−κ0C)²/h + f_m(h−1)² + α h W(C/h)]."""
    h = np.asarray(h, float)
    return 2 * np.pi * (p.bend_factor * (p.m - p.kappa0 * p.C) ** 2 / h + p.metric_factor * (h - 1) ** 2 + p.alpha * h * W(p.C / h))


def uniform_denergy(h: np.ndarray | float, p: Params) -> np.ndarray | float:
    """de/dh = 2π[−f_b(m−κ0C)²/h² + 2f_m(h−1) + α(W(c) − c W'(c))], c = C/h."""
    h = np.asarray(h, float)
    c = p.C / h
    return 2 * np.pi * (-p.bend_factor * (p.m - p.kappa0 * p.C) ** 2 / h**2 + 2 * p.metric_factor * (h - 1)
                        + p.alpha * (W(c) - c * dW(c)))


def uniform_h(p: Params) -> float:
    """Global minimiser of the uniform-state energy over h > 0: a dense scan for the
    best basin, then the root of de/dh in its bracket (Brent), so the uniform state is a
    KKT point of the full problem to round-off."""
    hs = np.geomspace(1e-3, 20.0, 4000)
    e = uniform_energy(hs, p)
    i = int(np.argmin(e))
    lo, hi = hs[max(i - 1, 0)], hs[min(i + 1, hs.size - 1)]
    flo, fhi = uniform_denergy(lo, p), uniform_denergy(hi, p)
    if flo < 0 < fhi:
        return float(brentq(lambda h: float(uniform_denergy(h, p)), lo, hi, xtol=1e-15, rtol=1e-15))
    r = minimize_scalar(lambda h: float(uniform_energy(h, p)), bounds=(lo, hi), method="bounded", options={"xatol": 1e-13})
    return float(r.x) if r.fun <= e[i] else float(hs[i])


def seed(name: str, p: Params, amplitude: float | None = None) -> np.ndarray:
    """Coefficient vector of a named seed (not yet projected onto the constraints)."""
    if name not in SEEDS:
        raise ValueError(f"unknown seed {name!r}; choose from {', '.join(SEED_NAMES)} or all")
    o = ops(p.nmode, p.nx)
    nc = o.nc
    x = np.zeros(3 * nc)
    k = SEEDS[name]
    if k == 0:
        h = uniform_h(p)
        x[0], x[nc], x[2 * nc] = h, p.m / h, p.C / h
        return x
    a = amplitude if amplitude is not None else 0.9 * min(p.C, 1 - p.C)
    x[0] = 1.0
    x[2 * nc] = p.C
    x[2 * nc + k] = a  # cos kσ
    x[nc] = p.m
    if k >= 2:
        # κ = m + κ0 a cos kσ closes by symmetry for k ≥ 2 (θ = σ + (κ0 a/k) sin kσ, and
        # Jacobi–Anger leaves no e^{0iσ} term); for k = 1 it would not, so the acorn seed
        # starts from the round curve and lets the solver bend it.
        x[nc + k] = p.kappa0 * a
    return x


def comply(x: np.ndarray, p: Params) -> np.ndarray:
    """A warm start made constraint-compliant at p (paper App. D.1).

    Resample to p.nmode, set the zero mode of c so that (1/2π)∫ c h dσ = C, rescale κ so
    that ∫ κ h dσ = 2πm; higher modes are kept.  Closure is left to the solver's projection.
    """
    from .state import resample

    o = ops(p.nmode, p.nx)
    nc_from = (x.size // 3)
    if nc_from != o.nc:
        x = resample(x, nc_from, p.nmode)
    x = np.array(x, float)
    nc = o.nc
    h = o.B @ x[:nc]
    c = o.B @ x[2 * nc :]
    k = o.B @ x[nc : 2 * nc]
    w = o.w
    # mass: shift ĉ0 so Σ w (c + s) h / 2π = C
    Hs = w * np.sum(h)
    x[2 * nc] += (2 * np.pi * p.C - w * np.sum(c * h)) / Hs
    # turning: scale κ so Σ w κ h = 2πm
    turn = w * np.sum(k * h)
    if abs(turn) > 1e-12:
        x[nc : 2 * nc] *= 2 * np.pi * p.m / turn
    return x
