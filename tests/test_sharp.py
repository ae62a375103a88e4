"""core.sharp, the sharp-interface limit (paper §Sharp-interface limit, eq. energy_sharp), against
things computed independently of its formulas: a direct minimisation of the 1-D Cahn–Hilliard
interface, quadrature of the tanh profile, the model's own energy (core.energy) at the uniform
state, the circle seed's solve, and computed N = 4 branches as ε decreases."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize

from loopsweep.core.energy import energy_parts
from loopsweep.core.params import Params
from loopsweep.core.sharp import (
    EPS_NO_BOUNDARY,
    boundary_C,
    boundary_C_stretched,
    energy_sharp,
    energy_sharp_params,
    energy_sharp_stretched,
    sharp_parts,
    stretch_sharp,
    tension,
)
from loopsweep.core.solve import solve
from loopsweep.errors import ParamError


def W(c):  # the paper's double well, written out again here (eq. cahn)
    return 0.25 * c * c * (1 - c) ** 2


def interface_energy_1d(alpha, eps, half=1.0, n=4001):
    """min α∫[W(c) + (ε²/2)c'²]dx over c on [−half, half] with c = 0 and 1 at the ends, by finite
    differences and L-BFGS from a profile three times too wide (nothing of the tanh answer used)."""
    x = np.linspace(-half, half, n)
    dx = x[1] - x[0]

    def full(ci):
        return np.concatenate([[0.0], ci, [1.0]])

    def f(ci):
        c = full(ci)
        d = np.diff(c) / dx
        cm = 0.5 * (c[1:] + c[:-1])
        # midpoint rule for W on each cell: second order, like the gradient term
        e = alpha * dx * (np.sum(W(cm)) + 0.5 * eps**2 * np.sum(d * d))
        dWm = 0.5 * cm * (1 - cm) * (1 - 2 * cm)
        g = np.zeros_like(c)
        g[1:] += 0.5 * dWm
        g[:-1] += 0.5 * dWm
        g[1:] += eps**2 * d / dx
        g[:-1] -= eps**2 * d / dx
        return e, alpha * dx * g[1:-1]

    c0 = 0.5 * (1 + np.tanh(x / (6 * eps)))[1:-1]
    r = minimize(f, c0, jac=True, method="L-BFGS-B", options={"maxiter": 20000, "gtol": 1e-12, "ftol": 1e-15})
    return r.fun


def test_tension_is_the_minimal_energy_of_one_straight_interface():
    for alpha, eps in ((1.0, 0.05), (64.0, 0.02)):
        e = interface_energy_1d(alpha, eps, half=25 * eps)
        # finite differences at dx = ε/80 (half = 25ε, n = 4001): the relative truncation error is
        # O((dx/ε)²) ≈ 2e-4; the tails beyond ±25ε weigh exp(−25/√2) ≈ 2e-8
        assert e == pytest.approx(float(tension(alpha, eps)), rel=1e-3)


def test_tension_is_the_integral_of_the_tanh_profile_split_equally():
    alpha, eps = 3.0, 0.05
    w = 2 * math.sqrt(2) * eps  # c = ½(1 + tanh(x/w)) solves ε²c'' = W'(c)
    c = lambda x: 0.5 * (1 + math.tanh(x / w))
    dc = lambda x: 0.5 / w / math.cosh(x / w) ** 2
    # beyond ±40w both integrands are below e^-80 of their peak: the infinite line to round-off
    well = alpha * quad(lambda x: W(c(x)), -40 * w, 40 * w, epsabs=1e-15, limit=200)[0]
    grad = alpha * quad(lambda x: 0.5 * eps**2 * dc(x) ** 2, -40 * w, 40 * w, epsabs=1e-15, limit=200)[0]
    g = float(tension(alpha, eps))
    assert well + grad == pytest.approx(g, rel=1e-10)  # quadrature to round-off
    assert well == pytest.approx(g / 2, rel=1e-10) and grad == pytest.approx(g / 2, rel=1e-10)
    parts = sharp_parts(4, alpha, eps, 3.0, 0.4)
    assert parts["E_well"] == parts["E_interface"] == pytest.approx(2 * g, rel=1e-14)


@pytest.mark.parametrize("convention", ["equations", "table"])
@pytest.mark.parametrize(
    ("alpha", "kappa0", "C", "m"), [(1.0, 3.0, 0.14, 1), (256.0, -2.0, 0.6, 1), (8.0, 5.0, 0.3, 2)]
)
def test_sharp_N0_is_the_model_energy_of_the_uniform_unstretched_circle(convention, alpha, kappa0, C, m):
    p = Params(alpha=alpha, kappa0=kappa0, C=C, m=m, eps=0.05, nmode=8, convention=convention)
    nc = p.n_coef
    x = np.zeros(3 * nc)
    x[0], x[nc], x[2 * nc] = 1.0, float(m), C  # h ≡ 1, κ ≡ m, c ≡ C: turning, mass and closure hold
    got = energy_parts(x, p)
    want = sharp_parts(0, alpha, 0.05, kappa0, C, m, convention)
    for k in ("E", "E_bend", "E_well", "E_interface", "E_metric"):
        # the integrands are constant: the trapezoid rule is exact, so only round-off differs
        assert got[k] == pytest.approx(want[k], rel=1e-12, abs=1e-13), k


def test_sharp_N0_at_finite_beta_is_the_circle_seeds_solve():
    for beta in (20.0, 1e8):
        p = Params(alpha=1.0, beta=beta, eps=0.05, C=0.14, nmode=16)
        s = solve(p, "circle")
        assert s.status == "converged" and s.info["N"] == 0 and s.stable
        # the circle is the exact uniform minimum: the two agree to the solver's tolerance
        assert s.E == pytest.approx(energy_sharp_stretched(0, p), rel=1e-9)
    # and β → ∞ is the inextensible formula: h − 1 ~ λ²/(2β) = 1e-9, E changes by as much
    assert s.E == pytest.approx(energy_sharp_params(0, p), rel=1e-7)


def test_stretched_N4_tends_to_the_inextensible_limit():
    p = Params(alpha=64.0, eps=0.05, C=0.2, beta=20.0)
    h = stretch_sharp(p)
    lam2 = (1 - 3 * 0.2) ** 2
    assert -0.5 * lam2 / h**2 + 20.0 * (h - 1) == pytest.approx(0.0, abs=1e-13)  # stationary in h
    assert energy_sharp_stretched(4, p) < energy_sharp_params(4, p)  # stretching relieves bending
    q = p.with_(beta=1e9)
    assert energy_sharp_stretched(4, q) == pytest.approx(energy_sharp_params(4, q), rel=1e-8)
    assert stretch_sharp(p.with_(C=1 / 3)) == 1.0  # λ = 0: nothing to relieve


def test_predicted_boundary_is_where_the_sharp_energies_cross():
    for eps in (0.01, 0.05, 0.15):
        lo, hi = boundary_C(eps)
        assert hi == pytest.approx(1 - lo, abs=1e-15) and 0 < lo < 0.5
        assert W(lo) == pytest.approx(math.sqrt(2) * eps / (6 * math.pi), rel=1e-12)
        # independent of α, κ0, m and the convention (module docstring)
        for alpha, kappa0, m, conv in ((1.0, 3.0, 1, "equations"), (500.0, -4.0, 2, "table")):
            for c in (lo, hi):
                e0 = energy_sharp(0, alpha, eps, kappa0, c, m, conv)
                e4 = energy_sharp(4, alpha, eps, kappa0, c, m, conv)
                assert e0 - e4 == pytest.approx(0.0, abs=1e-12 * alpha)
            assert energy_sharp(4, alpha, eps, kappa0, 0.5, m, conv) < energy_sharp(0, alpha, eps, kappa0, 0.5, m, conv)
            assert energy_sharp(4, alpha, eps, kappa0, lo / 2, m, conv) > energy_sharp(
                0, alpha, eps, kappa0, lo / 2, m, conv
            )
    assert boundary_C(EPS_NO_BOUNDARY * 1.01) == ()
    # at finite β the root moves a little (the circle dilutes c by stretching) and tends back as β → ∞
    p = Params(alpha=1.0, eps=0.02)
    (cb,) = boundary_C_stretched(p)[:1]
    assert 0 < cb - boundary_C(0.02)[0] < 2e-3
    assert boundary_C_stretched(p.with_(beta=1e8))[0] == pytest.approx(boundary_C(0.02)[0], abs=1e-7)


def test_sharp_energies_refuse_what_the_limit_does_not_give():
    for N in (2, 3, -4):
        with pytest.raises(ParamError, match="N = 0 and even N >= 4"):
            energy_sharp(N, 1.0, 0.05, 3.0, 0.3)
    with pytest.raises(ParamError, match="convention"):
        energy_sharp(0, 1.0, 0.05, 3.0, 0.3, convention="paper")
    with pytest.raises(ParamError, match="eps"):
        boundary_C(0.0)
    E = energy_sharp(6, np.array([1.0, 2.0]), 0.05, 3.0, np.array([0.2, 0.3]))
    assert E.shape == (2,)


@pytest.mark.slow
def test_computed_N4_energies_approach_the_sharp_limit_as_eps_decreases():
    """The peanut branch at α = 64, C = 0.3 (β = 20): (E_4 − E_sharp)/(4γ) against the ε → 0
    limit at the same β.  Measured: −7.8e-3 (ε = 0.1), −1.5e-3 (0.08), −3.4e-7 (0.04) — the
    finite-width correction decays exponentially in 1/ε (interfaces interact through their tails)."""
    rel = {}
    for eps, nmode in ((0.1, 24), (0.08, 32), (0.04, 64)):
        p = Params(alpha=64.0, eps=eps, C=0.3, nmode=nmode)
        s = solve(p, "peanut")
        assert s.status == "converged" and s.info["N"] == 4 and s.stable
        # each resolution is enough: E_error ≤ 1e-7 puts the discretisation 1e4 below the
        # ε-effect at ε = 0.08 and below 1e-6 of 4γ at ε = 0.04 (E/(4γ) ≈ 0.8)
        assert s.info["E_error"] < 1e-7
        rel[eps] = (s.E - energy_sharp_stretched(4, p)) / (4 * float(tension(64.0, eps)))
        # the inextensible formula differs from the finite-β one by ~1e-6 relative here
        assert s.E == pytest.approx(energy_sharp_params(4, p), rel=abs(rel[eps]) * 1.5 + 1e-5)
    assert abs(rel[0.1]) < 0.02  # the diffuse N = 4 state is the sharp one to 2 % of its interface cost
    assert abs(rel[0.1]) > abs(rel[0.08]) > abs(rel[0.04])
    # faster than any power: halving ε from 0.08 gains far more than the 2× of a linear approach
    assert abs(rel[0.04]) < 1e-5 and abs(rel[0.04]) < 1e-2 * abs(rel[0.08])
