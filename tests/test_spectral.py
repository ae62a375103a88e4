"""Spectral operators against closed forms."""

import numpy as np
import pytest

from loopsweep.core.spectral import ops


@pytest.mark.parametrize("nmode,nx", [(8, 32), (32, 128), (64, 256)])
def test_theta_closed_form(nmode, nx):
    o = ops(nmode, nx)
    s = o.sigma
    # q = κh = 1 + 0.3 cos 3σ − 0.2 sin 5σ  ->  θ = σ + 0.1 sin 3σ + 0.04 (cos 5σ − 1)
    q = 1 + 0.3 * np.cos(3 * s) - 0.2 * np.sin(5 * s)
    exact = s + 0.1 * np.sin(3 * s) + 0.04 * (np.cos(5 * s) - 1)
    # exact for band-limited data: only round-off (~10 ulp of 2π) remains
    assert np.max(np.abs(o.antiderivative(q) - exact)) < 1e-13
    assert np.max(np.abs(o.A @ q - exact)) < 1e-13


def test_roundtrip_derivative_and_gram():
    o = ops(16, 64)
    rng = np.random.default_rng(0)
    a = rng.normal(size=o.nc)
    assert np.allclose(o.from_grid(o.to_grid(a)), a, atol=1e-13)
    # D a equals the derivative of the series evaluated independently
    s = o.sigma
    n = np.arange(1, 17)
    F_prime = (-(a[1:17] * n) * np.sin(np.outer(s, n)) + (a[17:] * n) * np.cos(np.outer(s, n))).sum(1)
    assert np.allclose(o.D @ a, F_prime, atol=1e-12)
    d = rng.normal(size=o.nx)
    assert np.allclose(o.gram(d), o.B.T @ np.diag(o.w * d) @ o.B, atol=1e-13)
    # the Gram matrix of ones is the L2 inner product: diag(2π, π, ..., π)
    G = o.gram(np.ones(o.nx))
    assert np.allclose(G, np.diag([2 * np.pi] + [np.pi] * 32), atol=1e-13)
