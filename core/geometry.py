"""Geometry and classification of a state: θ, the embedding, interface count, morphology,
self-intersection, and a resolution indicator.

θ(σ) = ∫_0^σ κ h dσ' and x(σ) = ∫_0^σ (cos θ, sin θ) h dσ' (paper eqs. theta,
reconstruction_sigma), evaluated spectrally on a fine uniform grid (the coefficient series
is exact there), so shapes are smooth and crossings are located precisely.
"""

from __future__ import annotations

import numpy as np

from . import kernels as _k
from .params import Params
from .spectral import _antiderivative, ops

FINE = 512  # points for classification and drawing; > 8 N_mode at N_mode = 64
SCHMITT = 0.02  # hysteresis half-band around c = ½ for counting interfaces (see count_interfaces)
# Coefficient-tail ratio above which a state is flagged under-resolved.  Measured (table
# convention, α = 1024): ε = 0.05 at N_mode = 32 has tails ≤ 2.8e-3 with an energy error of
# 2e-5 against N_mode = 64; ε = 0.02 has 3e-2 at N_mode = 32 (energy error 1.2 %) and 4e-3
# at N_mode = 64.  The energy error scales like the tail squared, so 1e-2 (≈1e-4 in E)
# separates the two.
TAIL_TOL = 1e-2


def fine_fields(x: np.ndarray, p: Params, m: int = FINE) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(σ, h, κ, c) on m uniform points, from the coefficient series (exact there).

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters (N_mode).
    m : int
        Number of points.

    Returns
    -------
    tuple of ndarray
        σ, h, κ, c, each of length m.
    """
    o = ops(p.nmode, p.nx)
    Bf = o.fine(m)
    X = x.reshape(3, o.nc)
    h, k, c = X @ Bf.T
    return np.arange(m) * (2 * np.pi / m), h, k, c


def embedding(x: np.ndarray, p: Params, m: int = FINE) -> tuple[np.ndarray, np.ndarray]:
    """Curve points from θ = ∫κh dσ and x = ∫(cos θ, sin θ) h dσ (eqs. theta, reconstruction_sigma).

    x(0) = 0 and θ(0) = 0.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.
    m : int
        Number of uniform σ points.

    Returns
    -------
    X, Y : ndarray
        Coordinates, each of length m.
    """
    _, h, k, _ = fine_fields(x, p, m)
    theta = _antiderivative(k * h, m, 0)
    X = _antiderivative(np.cos(theta) * h, m, 0)
    Y = _antiderivative(np.sin(theta) * h, m, 0)
    return X, Y


def count_interfaces(c: np.ndarray, band: float = SCHMITT) -> int:
    """Number of crossings of c through ½ around the loop, with hysteresis.

    A crossing counts only when c passes from below ½ − band to above ½ + band (or back),
    so a profile that only grazes ½ (diffuse interfaces at large ε, or noise on a
    near-uniform state) does not make the count flicker.  The count is cyclic, hence even.

    Parameters
    ----------
    c : ndarray
        c on a uniform grid around the loop.
    band : float
        Hysteresis half-band.

    Returns
    -------
    int
        The interface count N.
    """
    lo = c < 0.5 - band
    hi = c > 0.5 + band
    state = np.where(hi, 1, np.where(lo, -1, 0))
    s = state[state != 0]
    if s.size == 0:
        return 0
    return int(np.count_nonzero(s != np.roll(s, 1)))


def morphology(N: int) -> str:
    """The shape name of an interface count: circle (0), acorn (2), peanut (4), polygon (≥ 6).

    Parameters
    ----------
    N : int
        Interface count.

    Returns
    -------
    str
        The name (``N<k>`` for other counts).
    """
    return {0: "circle", 2: "acorn", 4: "peanut"}.get(N, "polygon" if N >= 6 else f"N{N}")


def self_intersects(X: np.ndarray, Y: np.ndarray) -> bool:
    """True if two non-adjacent segments of the closed polyline cross (figure-8 shapes).

    Bounding boxes prune the pairs (an n×n boolean test), then orientation signs decide the
    few candidates: O(n²) cheap comparisons instead of O(n²) orientation tests.

    Parameters
    ----------
    X, Y : ndarray
        Vertices of the closed polyline.

    Returns
    -------
    bool
    """
    if np.shape(X) != np.shape(Y) or np.ndim(X) != 1:
        raise ValueError(f"X and Y must be 1-d and of one length, not {np.shape(X)} and {np.shape(Y)}")
    if _k.active():  # the same test pair by pair, compiled (kernels.self_intersects)
        return bool(_k.self_intersects(np.ascontiguousarray(X, float), np.ascontiguousarray(Y, float)))
    P = np.stack([X, Y], 1)
    if not np.all(np.isfinite(P)):
        return False
    Q = np.roll(P, -1, 0)
    n = P.shape[0]
    lo, hi = np.minimum(P, Q), np.maximum(P, Q)
    ov = (
        (lo[:, None, 0] <= hi[None, :, 0])
        & (lo[None, :, 0] <= hi[:, None, 0])
        & (lo[:, None, 1] <= hi[None, :, 1])
        & (lo[None, :, 1] <= hi[:, None, 1])
    )
    ov = np.triu(ov, k=2)
    ov[0, n - 1] = False  # the first and last segments share a vertex
    i, j = np.nonzero(ov)
    if i.size == 0:
        return False
    a, b, c, d = P[i], Q[i], P[j], Q[j]

    def orient(p, q, r):
        return np.sign((q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0]))

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    return bool(np.any((o1 * o2 < 0) & (o3 * o4 < 0)))


def tail_ratio(x: np.ndarray, p: Params) -> float:
    """Spectral-decay indicator of a state.

    For κ and c, the largest mode amplitude in the top quarter of the modes divided by the
    field's scale max(|a0|, largest amplitude); the larger of the two.  (h is left out: its
    modulation is a tiny response, ~1e-4 of its mean.)

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.

    Returns
    -------
    float
        Compared with ``TAIL_TOL`` by ``classify``.
    """
    o = ops(p.nmode, p.nx)
    N = p.nmode
    worst = 0.0
    for blk in x.reshape(3, o.nc)[1:]:
        amp = np.hypot(blk[1 : N + 1], blk[N + 1 :])
        scale = max(abs(blk[0]), amp.max())
        if scale < 1e-12:
            continue
        worst = max(worst, float(amp[int(0.75 * N) :].max() / scale))
    return worst


def classify(x: np.ndarray, p: Params) -> dict:
    """Interface count, morphology, self-intersection and resolution flags of a state.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.

    Returns
    -------
    dict
        N, morphology, self_intersect, tail_ratio, under_resolved, c_min, c_max, h_min.
    """
    _, h, k, c = fine_fields(x, p)
    N = count_interfaces(c)
    tr = tail_ratio(x, p)
    # a closed curve whose tangent turns monotonically (κh > 0) through 2π is convex, hence
    # simple; only the others need the O(n²) segment test, on 256 points
    if p.m == 1 and np.all(k * h > 0):
        crossing = False
    else:
        X, Y = embedding(x, p, 256)
        crossing = self_intersects(X, Y)
    return {
        "N": N,
        "morphology": morphology(N),
        "self_intersect": crossing,
        "tail_ratio": tr,
        "under_resolved": bool(tr > TAIL_TOL),
        "c_min": float(c.min()),
        "c_max": float(c.max()),
        "h_min": float(h.min()),
    }
