"""Geometry and classification against constructed shapes."""

import numpy as np
import pytest

from loopsweep.core import Params, kernels
from loopsweep.core.geometry import count_interfaces, embedding, self_intersects
from loopsweep.core.spectral import ops


def test_self_intersection_of_known_curves():
    t = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    assert not self_intersects(np.cos(t), np.sin(t))  # circle
    r = 1 + 0.3 * np.cos(2 * t)  # peanut-like
    assert not self_intersects(r * np.cos(t), r * np.sin(t))
    assert self_intersects(np.sin(t), np.sin(t) * np.cos(t))  # lemniscate (figure 8)
    # limaçon with an inner loop: r = 0.5 + cos t crosses itself at the origin
    r = 0.5 + np.cos(t)
    assert self_intersects(r * np.cos(t), r * np.sin(t))


def _polylines():
    """Closed polylines, simple and crossing, for the compiled test against the NumPy one:
    random stars (simple), random walks closed up (mostly crossing), limaçons either side of
    their cusp, figure 8s with noise, 3- and 4-gons, a NaN vertex."""
    rng = np.random.default_rng(14)
    t = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    out = []
    for _ in range(40):
        r = 1 + 0.4 * rng.uniform(-1, 1) * np.cos(rng.integers(2, 9) * t + rng.uniform(0, 6))
        out.append((r * np.cos(t), r * np.sin(t)))
    for n in (3, 4, 7, 30, 100):
        for _ in range(8):
            w = np.cumsum(rng.standard_normal((n, 2)), 0)
            w -= np.linspace(0, 1, n)[:, None] * w[-1]  # closed up: the last vertex meets the first
            out.append((w[:, 0], w[:, 1]))
    for b in (0.9, 0.99, 1.0, 1.01, 1.1):  # limaçon r = b + cos t: an inner loop for b < 1
        r = b + np.cos(t)
        out.append((r * np.cos(t), r * np.sin(t)))
    for _ in range(8):
        out.append((np.sin(t) + 1e-3 * rng.standard_normal(256), np.sin(t) * np.cos(t)))
    X = np.cos(t)
    X[17] = np.nan
    out.append((X, np.sin(t)))
    return out


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba not available")
def test_compiled_self_intersection_matches_numpy(monkeypatch):
    found = []
    for X, Y in _polylines():
        monkeypatch.setattr(kernels, "ENABLED", False)
        ref = self_intersects(X, Y)
        monkeypatch.setattr(kernels, "ENABLED", True)
        assert self_intersects(X, Y) is ref
        found.append(ref)
    assert 10 < sum(found) < len(found) - 10  # both verdicts are well represented


def test_interface_count_hysteresis():
    s = np.linspace(0, 2 * np.pi, 512, endpoint=False)
    assert count_interfaces(0.5 + 0.4 * np.cos(2 * s)) == 4
    assert count_interfaces(0.5 + 0.4 * np.cos(3 * s)) == 6
    assert count_interfaces(np.full(512, 0.3)) == 0
    # ripples of amplitude below the hysteresis band (0.02) around ½ are not interfaces...
    rng = np.random.default_rng(0)
    ripple = 0.015 * rng.uniform(-1, 1, 512)
    assert count_interfaces(0.5 + ripple) == 0
    # ...and do not add crossings to a real N = 2 profile, while a band of 0 would flicker
    assert count_interfaces(0.5 + 0.4 * np.cos(s) + ripple) == 2
    assert count_interfaces(0.5 + ripple, band=0.0) > 10


def test_embedding_of_a_circle_closes():
    p = Params(alpha=1, C=0.3, nmode=8, nx=32)
    o = ops(8, 32)
    x = np.zeros(3 * o.nc)
    x[0], x[o.nc], x[2 * o.nc] = 1.0, 1.0, 0.3  # h = 1, κ = 1: the unit circle
    X, Y = embedding(x, p, 64)
    # points lie on the unit circle centred at (0, 1) (x(0) = 0, θ(0) = 0)
    assert np.allclose(X**2 + (Y - 1) ** 2, 1, atol=1e-12)
