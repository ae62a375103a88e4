"""The exact symmetries of the discrete problem (σ-shift, reversal), and the distance between
states modulo them (deflation, duplicate tests).  How far a state breaks the shift symmetry
through quadrature is ``core.symmetry``'s business.

Two maps leave the energy (paper eq. energy_full_nd) and every constraint (turning, mass,
closure) of the discretised problem unchanged at fixed parameters:

    shift      T_s: F(σ) → F(σ + s) on all three fields.  On each Fourier pair it is the
               rotation (a_k, b_k) → (a_k cos ks + b_k sin ks, b_k cos ks − a_k sin ks), i.e.
               F̂_k → F̂_k e^{iks} with F̂_k = a_k − i b_k.  Exact for the continuous problem;
               on the quadrature grid exact for s a multiple of 2π/Nx and up to aliasing
               (≈1e-7 relative) in between.
    reversal   R: F(σ) → F(−σ) on all three fields (b_k → −b_k): the mirror image of the
               curve traversed the other way, same m, same energy.  Exact on the grid
               (σ_j → σ_{Nx−j} is a permutation of the trapezoid nodes).

Together they form O(2).  m → −m with κ0 → −κ0 (κ → −κ) is exact too, but it changes the
parameters, so it is not a symmetry of one point.  ``tests/test_distance.py`` checks all of
this numerically.

The distance modulo O(2) is d(x, r) = min over s and {1, R} of ‖x − T_s g r‖ (Euclidean
norm of the coefficient vectors).  With c_k = Σ_fields x̂_k conj(r̂_k),

    ‖x − T_s r‖² = ‖x‖² + ‖r‖² − 2 Σ_fields a0ˣ a0ʳ − 2 Σ_k Re(c_k e^{−iks}),

the cross-correlation; it is evaluated for all s on a fine grid by one FFT, and its best
grid value refined by a few Newton steps in s.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .state import resample

# the s-grid of the cross-correlation: 8 points per wavelength of the highest mode, so the
# grid maximum lies within 1/16 of a wavelength of the true one, inside Newton's basin
GRID_PER_MODE = 8
NEWTON_STEPS = 6


class Match(NamedTuple):
    """The nearest image of r to x: d = ‖x − T_s g r‖, g = R if ``reversed``."""

    distance: float
    shift: float
    reversed: bool
    image: np.ndarray  # T_s g r


def _blocks(x: np.ndarray, nc: int) -> np.ndarray:
    return np.asarray(x, float).reshape(3, nc)


def shift(x: np.ndarray, s: float, nc: int) -> np.ndarray:
    """T_s x: every field F(σ) → F(σ + s).

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ] with ``nc`` = 2·N_mode + 1 coefficients per field.
    s : float
        Shift in σ.
    nc : int
        Coefficients per field.

    Returns
    -------
    ndarray
        The shifted state.
    """
    X = _blocks(x, nc)
    n = (nc - 1) // 2
    k = np.arange(1, n + 1)
    cs, sn = np.cos(k * s), np.sin(k * s)
    a, b = X[:, 1 : n + 1], X[:, n + 1 :]
    out = X.copy()
    out[:, 1 : n + 1] = a * cs + b * sn
    out[:, n + 1 :] = b * cs - a * sn
    return out.ravel()


def reverse(x: np.ndarray, nc: int) -> np.ndarray:
    """R x: every field F(σ) → F(−σ), i.e. b_k → −b_k.

    Parameters
    ----------
    x : ndarray
        State.
    nc : int
        Coefficients per field.

    Returns
    -------
    ndarray
        The reversed state (the mirror image, same turning number).
    """
    X = _blocks(x, nc).copy()
    n = (nc - 1) // 2
    X[:, n + 1 :] *= -1.0
    return X.ravel()


def _best_shift(x: np.ndarray, r: np.ndarray, nc: int) -> tuple[float, float]:
    """(s*, correlation f(s*)) maximising f(s) = Σ_fields [a0ˣa0ʳ + Σ_k Re(c_k e^{−iks})]."""
    n = (nc - 1) // 2
    X, Rr = _blocks(x, nc), _blocks(r, nc)
    f0 = float(X[:, 0] @ Rr[:, 0])
    if n == 0:
        return 0.0, f0
    xh = X[:, 1 : n + 1] - 1j * X[:, n + 1 :]
    rh = Rr[:, 1 : n + 1] - 1j * Rr[:, n + 1 :]
    c = np.concatenate([[0.0], (xh * np.conj(rh)).sum(axis=0)])  # c_0 = 0: the a0 part is f0
    L = GRID_PER_MODE * max(n, 1)
    f = np.fft.fft(c, L).real  # f[j] = Σ_k Re(c_k e^{−2πi jk/L})
    j = int(np.argmax(f))
    s = 2 * np.pi * j / L
    k = np.arange(n + 1)
    for _ in range(NEWTON_STEPS):
        e = c * np.exp(-1j * k * s)
        d1 = float(np.sum((-1j * k * e).real))
        d2 = float(np.sum((-(k**2) * e).real))
        if d2 >= 0:  # not a maximum's basin: keep the grid value
            break
        step = -d1 / d2
        s += step
        if abs(step) < 1e-14:
            break
    val = float(np.sum((c * np.exp(-1j * k * s)).real))
    if val < f[j]:  # Newton wandered off: the grid point is better
        s, val = 2 * np.pi * j / L, float(f[j])
    return float(s % (2 * np.pi)), f0 + val


def match(x: np.ndarray, r: np.ndarray, nc: int, reversal: bool = True) -> Match:
    """The image of r under O(2) (shift, and reversal if ``reversal``) nearest to x.

    Parameters
    ----------
    x, r : ndarray
        States with the same ``nc``.
    nc : int
        Coefficients per field.
    reversal : bool
        Also try the reversed images R r.

    Returns
    -------
    Match
        distance, shift, reversed, image.
    """
    x = np.asarray(x, float)
    nn = float(x @ x)
    best: Match | None = None
    for rev in (False, True) if reversal else (False,):
        rr = reverse(r, nc) if rev else np.asarray(r, float)
        s, f = _best_shift(x, rr, nc)
        d2 = max(nn + float(rr @ rr) - 2.0 * f, 0.0)
        if best is None or d2 < best.distance**2:
            best = Match(float(np.sqrt(d2)), s, rev, shift(rr, s, nc))
    assert best is not None
    # recompute the norm from the image: the correlation formula loses digits when d ≪ ‖x‖
    return best._replace(distance=float(np.linalg.norm(x - best.image)))


def distance(x: np.ndarray, r: np.ndarray, nc: int, reversal: bool = True) -> float:
    """d(x, r) = min over the O(2) images g r of ‖x − g r‖ (module docstring).

    Parameters
    ----------
    x, r : ndarray
        States with the same ``nc``.
    nc : int
        Coefficients per field.
    reversal : bool
        Include the reversal (False: modulo shift only).

    Returns
    -------
    float
    """
    return match(x, r, nc, reversal).distance


def amplitudes(x: np.ndarray, nc: int) -> np.ndarray:
    """The O(2)-invariant amplitudes of a state: per field a0 and |F̂_k| = √(a_k² + b_k²).

    Both maps leave them unchanged (the shift multiplies F̂_k by e^{iks}, the reversal conjugates
    it), and per mode |x̂_k − e^{iks} r̂_k| ≥ | |x̂_k| − |r̂_k| |, so

        ‖amplitudes(x) − amplitudes(r)‖ ≤ d(x, r)

    for every image: a lower bound on the distance modulo O(2) that costs no correlation
    (issue 25: it rules out most of the early-duplicate test's candidates).

    Parameters
    ----------
    x : ndarray
        State with ``nc`` coefficients per field.
    nc : int
        Coefficients per field.

    Returns
    -------
    ndarray
        3·(N_mode + 1) amplitudes: each field's a0, then its |F̂_1| … |F̂_N|.
    """
    X = _blocks(x, nc)
    n = (nc - 1) // 2
    out = np.empty((3, n + 1))
    out[:, 0] = X[:, 0]
    out[:, 1:] = np.hypot(X[:, 1 : n + 1], X[:, n + 1 :])
    return out.ravel()


# -- early duplicate detection (issue 14) --------------------------------------------------
# A warm start whose iterate is this close (relative to the branch's norm, modulo O(2)) to a
# certified minimum of the same point, right after a pure Newton step, is in that minimum's
# quadratic basin.  Measured on 927 neighbour warm starts of the paper's (α, C) census (every
# third point, each run to convergence with the distances logged): every run that came
# within 3e-2 of a branch after a pure step converged to that branch; the nearest approach
# (after a pure step) to a branch a run did *not* end on was 5.7e-2, the next 0.14.  1e-2
# keeps a factor 5.7 from that; those runs then need 4626 iterations up to the stop, against
# 5286 at 1e-3 (of 8323 run to convergence).  Distinct branches of one point are ≥ 0.4 apart
# there.
NEAR_RTOL = 1e-2


class NearKnown:
    """An early-stop test for a Newton iteration: is x within ``rtol`` of a known state?

    The distance is taken modulo the shift and the reversal (``distance``); both maps keep
    the Euclidean norm, so a state whose norm differs from ‖r‖ by more than the radius is
    skipped without the correlation (|‖x‖ − ‖r‖| ≤ d(x, r)), and so is one whose O(2)-invariant
    amplitudes differ from r's by more (``amplitudes``: a lower bound on d too).

    Parameters
    ----------
    states : sequence of ndarray
        The known states (coefficient vectors with ``nc`` coefficients per field).
    labels : sequence of str
        A name for each (the branch uid), quoted in the message.
    nc : int
        Coefficients per field.
    rtol : float
        The radius relative to max(1, ‖r‖).
    """

    def __init__(self, states, labels, nc: int, rtol: float = NEAR_RTOL):
        self.states = [np.asarray(r, float) for r in states]
        self.labels = list(labels)
        self.nc = nc
        self.norms = [float(np.linalg.norm(r)) for r in self.states]
        self.radii = [rtol * max(1.0, n) for n in self.norms]
        self.amps = [amplitudes(r, nc) for r in self.states]
        self.hit: str | None = None  # the label of the state matched last

    def __call__(self, x: np.ndarray, E: float = float("nan"), pure: bool = True) -> str | None:
        """The reason to stop (which state x is near, and how near), or None.

        Asked by the Newton iteration after every step; it answers only after a pure step
        (t = 1, δ = 0: a Newton step, or a chord step, which follows only a pure step that cut
        the KKT residual a hundredfold), where the iteration is in the quadratic regime.

        Parameters
        ----------
        x : ndarray
            The current iterate.
        E : float
            Its energy (unused).
        pure : bool
            The step to x was a pure Newton step.

        Returns
        -------
        str or None
        """
        if not pure:
            return None
        nx = float(np.linalg.norm(x))
        ax = None
        for r, lab, n, rad, ar in zip(self.states, self.labels, self.norms, self.radii, self.amps, strict=True):
            if r.size != x.size or abs(nx - n) > rad:
                continue
            if ax is None:
                ax = amplitudes(x, self.nc)
            if float(np.linalg.norm(ax - ar)) > rad:  # a lower bound on d(x, r) (``amplitudes``)
                continue
            d = distance(x, r, self.nc)
            if d <= rad:
                self.hit = lab
                return f"duplicate of {lab}: within {d:.1e} of it (modulo shift and reversal)"
        return None


# -- branch identity (issue 23) -------------------------------------------------------------
# Two certified minima of one point are one branch when their distance modulo O(2) is at most
# SAME_RTOL·max(1, ‖x‖, ‖r‖).  Energies alone cannot say it: distinct N = 4 minima of one point
# lie within 2.2e-6 relative in E and 10.3 apart (‖x‖ = 10.7) at α = 64, C = 0.3, κ0 = 20.
# Measured (distances relative to max(1, ‖x‖, ‖r‖)):
#   copies of one minimum, re-solved from shifted (s = 0.1234, 1, 2.5) and reversed images of
#   itself at four points (N_mode 32)                                   ≤ 9.6e-8
#   every converged minimum of the paper's (α, C) census (ε = 0.05, N_mode 32) and of the
#   (κ0, C) census at α = 64 within the old energy rule (same N, |ΔE| ≤ 1e-5·max(1, |E|)) of a
#   branch of its point: 2,452 of 2,595 within 1.5e-7 of it, the other 143 at ≥ 0.26 (distinct
#   states the energy rule merged), nothing in between
#   distinct branches of one point with the same N (both censuses)   ≥ 0.68
# 1e-3 sits in the empty range, four decades above the copies (the KKT residual left, ≲ 1e-8,
# moves a state by ~tol/λ_min ≲ 1e-5 even at λ_min = 1e-3) and 260× below the nearest distinct
# state.  Energy stays a pre-filter: |ΔE| > e_tol·max(1, |E|) is two branches without a distance.
SAME_RTOL = 1e-3


def common(x: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Both states at the larger of their two resolutions (zero-padded coefficients).

    Parameters
    ----------
    x, r : ndarray
        States [ĥ, κ̂, ĉ], each with 3·(2·N_mode + 1) entries (N_mode may differ).

    Returns
    -------
    (ndarray, ndarray, int)
        x and r at the common N_mode, and its coefficients per field.
    """
    x, r = np.asarray(x, float), np.asarray(r, float)
    if x.size == r.size:
        return x, r, x.size // 3
    nc = max(x.size, r.size) // 3
    n = (nc - 1) // 2
    return resample(x, x.size // 3, n), resample(r, r.size // 3, n), nc


def same_state(x: np.ndarray, r: np.ndarray, rtol: float = SAME_RTOL) -> bool:
    """Whether x and r are one state modulo the σ-shift and the reversal.

    d(x, r) ≤ rtol·max(1, ‖x‖, ‖r‖) (``distance``; the comment on SAME_RTOL says why 1e-3),
    compared at the finer of their resolutions; both maps keep the norm, so states whose norms
    differ by more than the radius are told apart without the correlation.

    Parameters
    ----------
    x, r : ndarray
        States (any N_mode each).
    rtol : float
        The radius relative to max(1, ‖x‖, ‖r‖).

    Returns
    -------
    bool
    """
    x, r, nc = common(x, r)
    nx, nr = float(np.linalg.norm(x)), float(np.linalg.norm(r))
    rad = rtol * max(1.0, nx, nr)
    if abs(nx - nr) > rad or float(np.linalg.norm(amplitudes(x, nc) - amplitudes(r, nc))) > rad:
        return False  # both are lower bounds on d(x, r)
    return distance(x, r, nc) <= rad


def same_branch(N, E: float, x: np.ndarray, N2, E2: float, x2: np.ndarray, e_tol: float) -> bool:
    """The duplicate test of two certified minima: same N, |ΔE| ≤ e_tol·max(1, |E|) (a pre-filter)
    and ``same_state``.

    Parameters
    ----------
    N, E, x : int, float, ndarray
        The interface count, energy and coefficients of one minimum.
    N2, E2, x2 : int, float, ndarray
        The other's.
    e_tol : float
        The energy pre-filter's relative tolerance (``sweep.grid.SweepSettings.e_tol``).

    Returns
    -------
    bool
    """
    return N == N2 and abs(E - E2) <= e_tol * max(1.0, abs(E)) and same_state(x, x2)
