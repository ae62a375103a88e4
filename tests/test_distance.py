"""The exact symmetries of the discrete problem, the distance modulo them, and the deflated step."""

import numpy as np
import pytest

from loopsweep.core.deflation import Deflation
from loopsweep.core.distance import amplitudes, distance, match, reverse, shift
from loopsweep.core.newton import project
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.seeds import seed

P = Params(alpha=64.0, C=0.43, nmode=12, nx=48)


def _state(p=P, seed_=3):
    """A feasible state with no symmetry of its own: the peanut seed with random c modes."""
    prob = Problem(p)
    x = seed("peanut", p)
    nc = p.n_coef
    x[2 * nc + 1 :] += np.random.default_rng(seed_).normal(0, 0.02, nc - 1)
    x, ok = project(prob, x)
    assert ok
    return prob, x


def test_reversal_is_exact():
    prob, x = _state()
    y = reverse(x, P.n_coef)
    # reversal permutes the trapezoid nodes σ_j → σ_{Nx−j}: energy and constraints agree to
    # round-off (E ~ 10, 1e-12 is ~50 ulp)
    assert abs(prob.energy(y) - prob.energy(x)) <= 1e-12 * abs(prob.energy(x))
    assert np.max(np.abs(prob.constraints(y))) < 1e-10
    assert np.linalg.norm(y - x) > 1e-2  # it is a different state (the test can fail)


@pytest.mark.parametrize("s", [2 * np.pi * 5 / 48, 0.3, 1.234])
def test_shift_invariance(s):
    prob, x = _state()
    y = shift(x, s, P.n_coef)
    # on-grid shifts are exact permutations; off-grid ones only up to quadrature aliasing of
    # the non-polynomial integrands, measured ≲ 1e-8 relative at N_mode = 12, Nx = 48
    on_grid = abs(s * 48 / (2 * np.pi) - round(s * 48 / (2 * np.pi))) < 1e-12
    tol = 1e-12 if on_grid else 1e-6
    assert abs(prob.energy(y) - prob.energy(x)) <= tol * abs(prob.energy(x))
    assert np.max(np.abs(prob.constraints(y))) < (1e-10 if on_grid else 1e-6)


def test_shift_matches_grid_translation():
    """T_s with s = 2π·3/Nx is the translation of the grid values by 3 nodes (independent of
    the rotation formula)."""
    _, x = _state()
    o = Problem(P).o
    y = shift(x, 2 * np.pi * 3 / 48, P.n_coef)
    for b in range(3):
        F = o.B @ x.reshape(3, -1)[b]
        G = o.B @ y.reshape(3, -1)[b]
        assert np.allclose(G, np.roll(F, -3), atol=1e-13)


def test_m_sign_with_kappa0_sign():
    prob, x = _state()
    pm = P.with_(m=-1, kappa0=-P.kappa0)
    y = x.reshape(3, -1).copy()
    y[1] *= -1
    y = y.ravel()
    probm = Problem(pm)
    assert abs(probm.energy(y) - prob.energy(x)) <= 1e-12 * abs(prob.energy(x))
    assert np.max(np.abs(probm.constraints(y))) < 1e-10


def test_distance_of_images_is_zero():
    _, x = _state()
    nc = P.n_coef
    for y in (shift(x, 0.77, nc), reverse(shift(x, 2.1, nc), nc), shift(reverse(x, nc), 5.0, nc)):
        # 1e-10: the Newton refinement in s converges to round-off; ‖x‖ ~ 3
        assert distance(y, x, nc) < 1e-10
    # without the reversal a reversed copy is not an image
    assert distance(reverse(x, nc), x, nc, reversal=False) > 1e-3


def test_distance_against_brute_force():
    _, x = _state(seed_=1)
    _, r = _state(seed_=2)
    nc = P.n_coef
    m = match(x, r, nc, reversal=False)
    ss = np.linspace(0, 2 * np.pi, 20001)
    brute = min(np.linalg.norm(x - shift(r, s, nc)) for s in ss)
    # the grid minimum is within (Δs)²·max|f''| of the true one; the refined value is below it
    assert m.distance <= brute + 1e-12
    assert m.distance >= brute - 1e-6
    assert np.isclose(np.linalg.norm(x - shift(r, m.shift, nc)), m.distance, atol=1e-12)


def test_distance_is_a_metric_on_orbits():
    nc = P.n_coef
    xs = [_state(seed_=k)[1] for k in range(3)]
    d01, d12, d02 = distance(xs[0], xs[1], nc), distance(xs[1], xs[2], nc), distance(xs[0], xs[2], nc)
    assert d02 <= d01 + d12 + 1e-12
    assert abs(d01 - distance(xs[1], xs[0], nc)) < 1e-10  # symmetric


def test_sherman_morrison_step():
    """τ·δ solves the Newton system of the deflated residual M(x)F(x) for F(x) = A(x − x*)
    (the full Jacobian M A + F ∇Mᵀ assembled and solved directly)."""
    nc = 7
    rng = np.random.default_rng(0)
    n = 3 * nc
    A = rng.normal(size=(n, n)) + n * np.eye(n)
    xs = rng.normal(size=n)
    roots = [rng.normal(size=n), rng.normal(size=n)]
    d = Deflation(roots, nc, power=2.0, shift=1.0, reversal=True)
    x = rng.normal(size=n)
    F = A @ (x - xs)
    delta = -np.linalg.solve(A, F)
    M = np.exp(d.log_m(x))
    gM = M * d.grad_log_m(x)
    full = -np.linalg.solve(M * A + np.outer(F, gM), M * F)
    assert np.allclose(d.factor(x, delta) * delta, full, rtol=1e-9, atol=1e-12)
    # ∇ log M against central differences (envelope theorem through the min over the group)
    h = 1e-6
    fd = np.array([(d.log_m(x + h * e) - d.log_m(x - h * e)) / (2 * h) for e in np.eye(n)])
    assert np.allclose(fd, d.grad_log_m(x), rtol=1e-5, atol=1e-7)


def test_amplitudes_are_invariant_and_bound_the_distance_from_below():
    """The O(2)-invariant amplitudes (the early-duplicate test's pre-filter) are unchanged by the
    shift and the reversal, and their difference never exceeds the distance modulo O(2): a
    pre-filter that skipped a pair within the radius would change which warm starts stop early."""
    rng = np.random.default_rng(7)
    nc = 2 * 12 + 1
    worst = 0.0
    for trial in range(200):
        x = rng.normal(size=3 * nc)
        s = rng.uniform(0, 2 * np.pi)
        img = shift(reverse(x, nc) if trial % 2 else x, s, nc)
        # invariance to round-off: the maps are rotations of each pair (a few ulp of |x|)
        assert np.allclose(amplitudes(img, nc), amplitudes(x, nc), rtol=0, atol=1e-12 * np.linalg.norm(x))
        # a nearby state (the regime of the test) and an unrelated one
        for r in (img + rng.normal(scale=10.0 ** rng.uniform(-6, 0), size=3 * nc), rng.normal(size=3 * nc)):
            lb = float(np.linalg.norm(amplitudes(x, nc) - amplitudes(r, nc)))
            d = distance(x, r, nc)
            # d comes from a refined correlation maximum: exact to ~1e-12 relative to ‖x‖
            assert lb <= d + 1e-10 * np.linalg.norm(x)
            worst = max(worst, lb / d if d > 0 else 0.0)
    # the bound is not vacuous: for some pair it is a sizeable fraction of the distance
    assert worst > 0.3
