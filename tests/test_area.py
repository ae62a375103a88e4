"""The prescribed enclosed area: its value on circles and ellipses, the multiplier (the pressure)
on the uniform circle against its closed form, the stiff-metric limit, a converged non-trivial
state checked by an independent polygon area, the seeds across area ∈ [0.6, 1] and the flow's
refusal."""

import numpy as np
import pytest

from loopsweep.core import constraints as cons
from loopsweep.core.flow import AREA_REFUSAL, FlowSettings, run_flow
from loopsweep.core.geometry import embedding
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.solve import solve
from loopsweep.core.spectral import ops
from loopsweep.core.stability import certificate
from loopsweep.errors import ParamError


def uniform_circle(p, R):
    """h = R, κ = 1/R (turning 2π), c = C/R (mass (1/2π)∫c h dσ = C)."""
    nc = p.n_coef
    x = np.zeros(3 * nc)
    x[0], x[nc], x[2 * nc] = R, 1.0 / R, p.C / R
    return x


def W(c):
    return 0.25 * c * c * (1 - c) ** 2


def dW(c):
    return 0.5 * c * (1 - c) * (1 - 2 * c)


@pytest.mark.parametrize("nmode", [4, 16, 32])
def test_the_area_of_a_circle_is_pi_r_squared(nmode):
    for R in (0.5, 0.77, 1.0, 1.6):
        p = Params(nmode=nmode, area=0.8)
        x = uniform_circle(p, R)
        # θ = σ, X = R sin σ, Y = R(1 − cos σ): the trapezoid sums are exact (degree 2 < Nx), so
        # A/π = R² to round-off on O(1) numbers
        assert cons.enclosed_area(x, p) == pytest.approx(R * R, rel=1e-14, abs=1e-14)
        assert cons.constraints(x, p)[4] == pytest.approx(R * R - 0.8, abs=1e-14)


def test_the_area_of_an_ellipse_converges_spectrally_to_pi_ab():
    """x = a cos σ, y = b sin σ: h = |z'| and κ = ab/h³ projected onto N modes (on a 4096-point
    grid, where the aliasing of these analytic fields is far below round-off)."""
    a, b = 1.2, 0.9
    M = 4096
    s = np.arange(M) * 2 * np.pi / M
    h = np.sqrt(a * a * np.sin(s) ** 2 + b * b * np.cos(s) ** 2)
    k = a * b / h**3
    errs = []
    for N in (4, 8, 12, 16, 24):
        o = ops(N, M)
        x = np.concatenate([o.from_grid(h), o.from_grid(k), o.from_grid(0.4 + 0 * s)])
        errs.append(abs(cons.enclosed_area(x, Params(nmode=N)) - a * b))
    # h² = a²sin² + b²cos² vanishes at Im σ = atanh(b/a) ≈ 0.97, so the coefficients decay like
    # e^{−0.97 n}: each 4 modes gain ~e^{−3.9} ≈ 50x until round-off (~1e-15 on ab ≈ 1)
    assert errs[0] > 1e-7  # N = 4 truncates visibly: the test can see a wrong area
    for e0, e1 in zip(errs[:3], errs[1:4], strict=True):
        assert e1 < e0 / 20
    assert max(errs[3:]) < 1e-13


@pytest.mark.parametrize("convention", ["equations", "table"])
@pytest.mark.parametrize("area", [0.6, 0.8, 1.0, 1.5])
def test_the_pressure_on_the_uniform_circle_is_the_closed_form(area, convention):
    """The uniform circle of radius R = √area is a KKT point at any area (σ-shift symmetry puts ∇E
    and every Jacobian row but the closure pair in the zero modes, where turning, mass and area
    fix (ĥ0, κ̂0, ĉ0)).  Along the family of uniform circles, which keeps turning, mass and
    closure, E(R) = 2π[f_b (1 − κ0 C)²/R + f_m (R − 1)² + α R W(C/R)] (c = C/R: the mass
    constraint holds only with c h = C) and g_area = R² − area, so with L = E − λᵀg and
    ∇E = Jᵀλ, dE/dR = λ_area·2R: λ_area = E'(R)/(2R)."""
    p = Params(alpha=64, C=0.3, kappa0=2.0, beta=20, nmode=8, area=area, convention=convention)
    R = np.sqrt(area)
    x = uniform_circle(p, R)
    prob = Problem(p)
    _, grad = prob.energy_grad(x)
    J = prob.jacobian(x)
    lam, kkt, _ = prob.kkt(x, grad, J)
    assert np.max(np.abs(prob.constraints(x))) < 1e-14
    # an exact KKT point: the residual is round-off of ∇E's O(10) entries
    assert kkt < 1e-12
    fb, fm, al, k0, C = p.bend_factor, p.metric_factor, p.alpha, p.kappa0, p.C
    c = C / R
    dE = 2 * np.pi * (-fb * (1 - k0 * C) ** 2 / R**2 + 2 * fm * (R - 1) + al * (W(c) - c * dW(c)))
    # λ from the 5×5 normal equations on O(10) entries of ∇E: round-off ~1e-14, so 1e-11 is far
    # below any wrong factor (2R, π, the sign) and above round-off
    assert lam[4] == pytest.approx(dE / (2 * R), rel=1e-11, abs=1e-11)
    # (λ_x, λ_y are not 0: off the closure manifold a(x) depends on the origin X(0) = Y(0) = 0 by
    # X0 g_y − Y0 g_x (core.area), so the area row carries a part along the closure rows, and
    # those multipliers take it up; λ_area and the residual do not depend on it)


def test_at_area_one_with_a_stiff_metric_the_circle_stays_and_gains_a_multiplier():
    """β = 1e5 holds h at 1 + O(1/β): the free circle's radius, so A/π = 1 costs the uniform
    circle only an O(1/β) change of h and a multiplier E'(1)/2.  (α W''(C) = 15 > 0 keeps c
    uniform; at α = 1, C = 0.1 the constrained circle buckles instead: the curvature coupling
    κ0 c pays for a wrinkle that takes up the extra length.)"""
    p = Params(alpha=64, C=0.1, beta=1e5, nmode=16)
    free = solve(p, "circle")
    fixed = solve(p.with_(area=1.0), "circle")
    for s in (free, fixed):
        assert s.status == "converged" and s.stable
    nc = p.n_coef
    X = fixed.x
    assert np.max(np.abs(np.delete(X, [0, nc, 2 * nc]))) < 1e-12  # still the uniform circle
    assert X[0] == pytest.approx(1.0, abs=1e-12)  # R = √area exactly
    # the free circle is off by the metric's compliance: measured 3.5e-5 at β = 1e4 and 3.5e-7
    # at 1e6 (∝ 1/β); 1/β leaves a factor 3
    assert 0 < np.max(np.abs(X - free.x)) < 1.0 / p.beta
    assert abs(fixed.E - free.E) < 1.0 / p.beta
    fb, al, k0, C = p.bend_factor, p.alpha, p.kappa0, p.C
    dE = 2 * np.pi * (-fb * (1 - k0 * C) ** 2 + al * (W(C) - C * dW(C)))  # E'(1), f_m term 0
    # the circle seed is this KKT point (0 iterations, KKT 1e-15 measured): λ is the normal
    # equations' round-off away from the closed form; 1e-9 leaves room for a converged iterate
    assert fixed.result.lam[4] == pytest.approx(dE / 2, rel=1e-9)
    # the other multipliers move by O(1/β) only
    assert np.max(np.abs(fixed.result.lam[:2] - free.result.lam[:2])) < 1e3 / p.beta


def polygon_area(X, Y):
    return 0.5 * float(np.sum(X * np.roll(Y, -1) - np.roll(X, -1) * Y))


def test_a_converged_state_at_area_0_8_and_an_independent_area():
    """The peanut seed at A/π = 0.8 converges to a non-circular N = 4 minimum; its area is checked
    by the shoelace polygon through the curve as it is drawn (``geometry.embedding``), not by the
    quadratic form the constraint uses, and the multiplier by the envelope theorem
    dE*/d(area) = λ_area (∂g_area/∂area = −1) against solves at area ± δ."""
    p = Params(alpha=64, C=0.43, nmode=32, area=0.8)
    sol = solve(p, "peanut")
    r = sol.result
    assert r.status == "converged" and r.kkt <= 1e-8 and r.max_residual <= 1e-10
    assert sol.stable and sol.info["N"] == 4
    prob = Problem(p)
    cert = certificate(prob, sol.x, r.lam)
    assert cert.stable and cert.min_eig > 0
    J = prob.jacobian(sol.x)
    assert J.shape[0] == 5 and np.max(np.abs(J @ cert.direction)) < 1e-10  # on the null space of J
    # polygon error ∝ m⁻² (measured: 2.4e-7 at m = 2048); Richardson on m, 2m leaves O(m⁻⁴)
    a1 = polygon_area(*embedding(sol.x, p, 2048)) / np.pi
    a2 = polygon_area(*embedding(sol.x, p, 4096)) / np.pi
    assert abs(a1 - 0.8) > 1e-9  # the plain polygon is visibly off: the extrapolation matters
    assert (4 * a2 - a1) / 3 == pytest.approx(0.8, abs=1e-10)
    # not a circle: the curve's radius from its centroid varies by O(1)
    X, Y = embedding(sol.x, p, 512)
    rad = np.hypot(X - X.mean(), Y - Y.mean())
    assert rad.max() - rad.min() > 0.1
    d = 1e-3
    Ep, Em = (solve(p.with_(area=0.8 + s * d), sol.x).E for s in (1.0, -1.0))
    # central difference: error ~d²E'''/6, E''' = O(10) here: ≤ 1e-5 against λ ≈ 3.5
    assert (Ep - Em) / (2 * d) == pytest.approx(r.lam[4], abs=1e-4)


@pytest.mark.parametrize("seed", ["circle", "acorn", "peanut"])
def test_the_seeds_reach_every_area(seed):
    """The seeds enclose A/π ≈ 1 (the circle is built at √area); the projection onto g = 0 brings
    the others to the requested area."""
    for area in (0.6, 0.8, 1.0):
        p = Params(alpha=64, C=0.43, nmode=16, area=area)
        sol = solve(p, seed)
        r = sol.result
        assert r.status == "converged" and r.max_residual <= 1e-10, (seed, area, r.message)
        # the projection stops at ‖g‖∞ ≤ CTOL = 1e-11, and g_area = A/π − area
        assert cons.enclosed_area(sol.x, p) == pytest.approx(area, abs=1e-10)


def test_the_flow_refuses_an_area():
    p = Params(alpha=64, C=0.43, nmode=8, area=0.8)
    with pytest.raises(ParamError) as err:
        run_flow(p, uniform_circle(p, np.sqrt(0.8)), FlowSettings(t_end=1e-3))
    assert str(err.value) == AREA_REFUSAL and "\n" not in AREA_REFUSAL and "area" in AREA_REFUSAL
