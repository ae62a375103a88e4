"""core.barrier: minimum-energy paths and index-1 saddles between two certified minima.

The saddle is checked against what it must be, not against numbers it produced: pushed off
along its unstable direction and minimised it falls into the two minima it connects
(self-consistency, two points); the string's descent direction is tangent to the constraint
manifold and its slope matches a finite difference of E; the far end's alignment is an exact
symmetry of the discrete problem; and at κ0 = 0 the barrier agrees with an independent
finite-difference computation of the 1-D Cahn–Hilliard ring (test_kappa0_ring_oracle).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from loopsweep.core import barrier as B
from loopsweep.core.distance import distance
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.solve import minimise, solve

# the paper's Table point (table convention) and a second point of the (α, C) plane where the
# acorn (N = 2) and the peanut (N = 4) are both certified minima at N_mode 16
POINTS = [(1024.0, 0.43), (512.0, 0.43)]


@lru_cache(maxsize=4)
def _pair(alpha: float, C: float):
    p = Params(alpha=alpha, C=C, convention="table", nmode=16)
    sa, sb = solve(p, "acorn"), solve(p, "peanut")
    assert sa.stable and sb.stable and sa.info["N"] == 2 and sb.info["N"] == 4
    return p, sa.x, sb.x, B.barrier(p, sa.x, sb.x)


@pytest.mark.parametrize("alpha,C", POINTS)
def test_saddle_certified_and_connects_the_two_minima(alpha, C):
    p, xa, xb, r = _pair(alpha, C)
    assert r.status == "certified", r.message
    assert r.saddle is not None and r.unstable is not None
    # exactly one negative reduced eigenvalue, the next one positive
    assert r.saddle_eigs[0] < 0 < r.saddle_eigs[1]
    # the saddle lies above both minima and the path's highest image does not exceed it by more
    # than the string's resolution (the saddle is a maximum along the path, up to the images'
    # spacing: the top image sits near, not at, it)
    assert r.barrier_a > 0 and r.barrier_b > 0
    assert r.path_E[0] == pytest.approx(r.E_a) and r.path_E[-1] == pytest.approx(r.E_b)
    # the path changes interface count from 2 to 4
    assert r.path_N[0] == 2 and r.path_N[-1] == 4
    prob = Problem(p)
    o = prob.o
    # push ±ε along the unstable direction (scaled to max |Δc| = 0.01 on the grid, twice the
    # saddle escape's push of core.solve) and minimise with core's solver
    d = r.unstable
    s = 0.01 / float(np.max(np.abs(o.B @ d[2 * o.nc :])))
    ends = []
    for sign in (1.0, -1.0):
        m = minimise(p, r.saddle + sign * s * d, prob=prob)
        assert m.success, m.message
        ends.append(m.x)
    da = [distance(x, xa, o.nc) / np.linalg.norm(xa) for x in ends]
    db = [distance(x, xb, o.nc) / np.linalg.norm(xb) for x in ends]
    # one side ends on each minimum.  1e-3 (relative, modulo O(2)): measured 3e-5 and 1.2e-5 at
    # the Table point — the acorn's smallest reduced eigenvalue is 6.6e-4, so a KKT residual of
    # 1e-8 leaves ~1.5e-5 in the state — while the two minima are > 0.7 apart (relative)
    hit_a, hit_b = (int(np.argmin(da)), int(np.argmin(db)))
    assert {hit_a, hit_b} == {0, 1}
    assert min(da) < 1e-3 and min(db) < 1e-3
    assert max(da) > 0.1 and max(db) > 0.1


def test_descent_direction_is_tangent_and_matches_a_finite_difference():
    p, xa, xb, r = _pair(*POINTS[0])
    prob = Problem(p)
    assert r.path is not None
    x = r.path[len(r.path) // 2]
    M = B.metric(prob, xa, r.x_b)
    from scipy.linalg import cho_factor

    d = B.descent(prob, x, cho_factor(M))
    A = B._constraint_normals(prob, x)
    # Aᵀd = 0: tangent to g = 0 and orthogonal to the σ-shift (round-off relative to ‖A‖‖d‖)
    assert np.max(np.abs(A.T @ d)) < 1e-10 * np.linalg.norm(A) * np.linalg.norm(d)
    # Md − ∇E lies in range(A) (the KKT condition of the projected quadratic model)
    _, grad = prob.energy_grad(x)
    res = M @ d - grad
    coef = np.linalg.lstsq(A, res, rcond=None)[0]
    assert np.linalg.norm(res - A @ coef) < 1e-8 * np.linalg.norm(grad)
    # slope of E along the projected path x(h) = P_g(x − h d) against ∇E·d by a central
    # difference: the projection is second order in h (d is tangent), the difference's error
    # O(h²·E''') ≈ 1e-6 relative at h = 1e-4
    h = 1e-4 / np.linalg.norm(d)
    from loopsweep.core.newton import project

    Ep = prob.energy(project(prob, x + h * d)[0])
    Em = prob.energy(project(prob, x - h * d)[0])
    slope = (Ep - Em) / (2 * h)
    assert slope == pytest.approx(float(grad @ d), rel=1e-5)
    assert float(grad @ d) > 0  # −d is a descent direction


def test_alignment_is_an_exact_symmetry():
    p, xa, xb, _ = _pair(*POINTS[0])
    prob = Problem(p)
    xi = B.align(xa, xb, p)
    # a whole-grid-step shift (and the reversal) permutes the quadrature nodes: same energy to
    # round-off, and the image is at least as near to xa as xb itself (up to the shift's rounding)
    assert prob.energy(xi) == pytest.approx(prob.energy(xb), rel=1e-13)
    assert np.linalg.norm(xi - xa) <= np.linalg.norm(xb - xa) + 1e-12
    step = np.pi / p.nx  # half a grid step: the largest rounding of the optimal shift
    assert np.linalg.norm(xi - xa) <= distance(xa, xb, p.n_coef) + step * np.linalg.norm(xb) * p.nmode


def test_bad_end_is_a_status_not_a_crash():
    p, xa, _, r = _pair(*POINTS[0])
    # the certified saddle itself as an end: not a minimum, so refused with a status
    bad = B.barrier(p, xa, r.saddle)
    assert bad.status == "bad_ends"
    assert "not a minimum" in bad.message


# -- κ0 = 0: the Cahn–Hilliard ring, by an independent finite-difference computation ---------
# With κ0 = 0 the bending energy ½∫κ²h dσ under ∫κh dσ = 2π is least, by Cauchy–Schwarz, for the
# circle κ ≡ 2π/L (L = ∫h dσ), which is closed; so every critical point of the filament is a
# circle carrying (h, c), and E reduces to the 1-D functional of the ring
#     F[h, c] = ½(2π)²/L + β/2 ∫(h−1)² + α∫W(c)h + α(ε²/2)∫(∂σc)²/h,   (1/2π)∫ch = C
# (equations convention).  Below it is discretised by finite differences on n uniform points
# (one-sided differences on the staggered midpoints, h averaged there: second order), and its
# critical points are found by Newton on the KKT system with a finite-difference Jacobian, the
# σ-translation pinned by ∫c sin σ = 0 (the states are centred at σ = π first).  Nothing of core
# is used but the starting guesses (the spectral states, interpolated), so the energies compare
# two discretisations of one functional.


def _ring(n: int, alpha: float, beta: float, eps: float):
    ds = 2 * np.pi / n

    def F(z):
        h, c = z[:n], z[n:]
        L = ds * h.sum()
        D = (np.roll(c, -1) - c) / ds  # ∂σc at the midpoints
        hm = 0.5 * (h + np.roll(h, -1))
        W = 0.25 * c**2 * (1 - c) ** 2
        E = (
            0.5 * (2 * np.pi) ** 2 / L
            + 0.5 * beta * ds * np.sum((h - 1) ** 2)
            + alpha * ds * np.sum(W * h)
            + 0.5 * alpha * eps**2 * ds * np.sum(D**2 / hm)
        )
        dW = 0.5 * c * (1 - c) * (1 - 2 * c)
        q = D**2 / hm**2
        gh = (
            -0.5 * (2 * np.pi) ** 2 / L**2 * ds
            + beta * ds * (h - 1)
            + alpha * ds * W
            - 0.25 * alpha * eps**2 * ds * (q + np.roll(q, 1))
        )
        r = D / hm
        gc = alpha * ds * dW * h + alpha * eps**2 * (np.roll(r, 1) - r)
        return E, np.concatenate([gh, gc])

    return F, np.arange(n) * ds, ds


def _ring_critical(n: int, F, sig, ds, C: float, z0: np.ndarray):
    """(E, max KKT residual, reduced eigenvalues) of the critical point Newton finds from z0."""
    gp = np.concatenate([np.zeros(n), ds * np.sin(sig)])  # the translation pin's gradient

    def gm(z):
        return ds * np.concatenate([z[n:], z[:n]]) / (2 * np.pi)

    def R(u):
        z, lam, mu = u[: 2 * n], u[2 * n], u[2 * n + 1]
        return np.concatenate([F(z)[1] - lam * gm(z) - mu * gp, [ds * (z[:n] @ z[n:]) / (2 * np.pi) - C, gp @ z]])

    lm = np.linalg.lstsq(np.stack([gm(z0), gp], 1), F(z0)[1], rcond=None)[0]
    u = np.concatenate([z0, lm])
    I = np.eye(u.size)
    for _ in range(30):
        r = R(u)
        if np.max(np.abs(r)) < 1e-11:
            break
        Jc = np.stack([(R(u + 1e-7 * e) - R(u - 1e-7 * e)) / 2e-7 for e in I], 1)
        u = u - np.linalg.solve(Jc, r)
    z = u[: 2 * n]
    I2 = np.eye(2 * n)
    H = np.stack([(F(z + 1e-6 * e)[1] - F(z - 1e-6 * e)[1]) / 2e-6 for e in I2], 1)
    H[:n, n:] -= u[2 * n] * ds / (2 * np.pi) * np.eye(n)  # − λ∇²g of the mass constraint
    H[n:, :n] -= u[2 * n] * ds / (2 * np.pi) * np.eye(n)
    Q, _ = np.linalg.qr(np.stack([gm(z), gp], 1), mode="complete")
    Z = Q[:, 2:]
    Hr = Z.T @ H @ Z
    return F(z)[0], float(np.max(np.abs(R(u)))), np.linalg.eigvalsh(0.5 * (Hr + Hr.T))


def _centred(x: np.ndarray, p: Params, n: int) -> np.ndarray:
    """(h, c) of a spectral state on n points, shifted so c's first Fourier mode peaks at σ = π."""
    from loopsweep.core.geometry import fine_fields

    s, _, _, c = fine_fields(x, p, n)
    ph = np.angle(np.sum((c - c.mean()) * np.exp(1j * s)))
    S, hh, _, cc = fine_fields(x, p, 4096)
    ss = (s + ph - np.pi) % (2 * np.pi)
    return np.concatenate([np.interp(ss, S, hh, period=2 * np.pi), np.interp(ss, S, cc, period=2 * np.pi)])


def test_kappa0_ring_oracle():
    # κ0 = 0, C = 0.15 (W''(C) > 0: the uniform state is metastable), ε = 0.1 so that a
    # second-order finite-difference grid of 512 points resolves the interface (Δσ/ε = 0.12)
    from loopsweep.core.seeds import sharp_state

    p = Params(alpha=256.0, C=0.15, eps=0.1, kappa0=0.0, nmode=32)
    dom, uni = solve(p, sharp_state(p, 1)), solve(p, "circle")
    assert dom.stable and uni.stable and dom.info["N"] == 2 and uni.info["N"] == 0
    r = B.barrier(p, dom.x, uni.x)
    assert r.status == "certified", r.message
    E = {}
    for n in (128, 256, 512):
        F, sig, ds = _ring(n, p.alpha, p.beta, p.eps)
        for name, x in (("domain", dom.x), ("uniform", uni.x), ("saddle", r.saddle)):
            e, res, mu = _ring_critical(n, F, sig, ds, p.C, _centred(x, p, n))
            assert res < 1e-9  # a critical point of the ring
            # its index: the saddle has one negative eigenvalue, the minima none
            assert int(np.sum(mu < -1e-6)) == (1 if name == "saddle" else 0)
            E[name, n] = e
    for name, spectral in (("domain", r.E_a), ("uniform", r.E_b), ("saddle", r.E_saddle)):
        # Richardson extrapolation of the O(Δσ²) energies, twice: the difference of the two
        # extrapolations bounds the error left (O(Δσ⁴)); the tolerance is 10× it plus the
        # spectral state's own truncation (N_mode 32 at ε = 0.1: < 1e-7 in E)
        r1 = (4 * E[name, 256] - E[name, 128]) / 3
        r2 = (4 * E[name, 512] - E[name, 256]) / 3
        tol = 10 * abs(r2 - r1) + 1e-7
        assert spectral == pytest.approx(r2, abs=tol), (name, spectral, r1, r2)
    fd_barrier = (4 * E["saddle", 512] - E["saddle", 256]) / 3 - E["uniform", 512]
    assert r.barrier_b == pytest.approx(fd_barrier, rel=1e-4)


@pytest.mark.slow
def test_gradient_flow_from_the_saddle_ends_in_the_two_minima():
    # the same push as above, but relaxed by the coupled h, κ, c gradient flow (core.flow: an
    # exact gradient flow of the discrete energy) instead of Newton; at κ0 = 0 (the ring) the
    # flow is fast enough to reach both minima by t = 5 (measured: relative distances 1e-8 to
    # the uniform state and 2e-7 to the one-domain state, E equal to 1e-13)
    from loopsweep.core.flow import FlowSettings
    from loopsweep.core.flow.integrate import run_flow
    from loopsweep.core.seeds import sharp_state

    p = Params(alpha=256.0, C=0.15, eps=0.1, kappa0=0.0, nmode=32)
    dom, uni = solve(p, sharp_state(p, 1)), solve(p, "circle")
    r = B.barrier(p, dom.x, uni.x)
    assert r.status == "certified", r.message
    o = Problem(p).o
    d = r.unstable
    s = 0.01 / float(np.max(np.abs(o.B @ d[2 * o.nc :])))
    ends = [run_flow(p, r.saddle + sign * s * d, FlowSettings(t_end=5.0, snapshots=0)).x for sign in (1.0, -1.0)]
    dd = [distance(x, dom.x, o.nc) / np.linalg.norm(dom.x) for x in ends]
    du = [distance(x, uni.x, o.nc) / np.linalg.norm(uni.x) for x in ends]
    # one side each; 1e-4 relative leaves a factor 500 over the measured 2e-7 (the flow's stopping
    # at t_end, not at a KKT tolerance), the two minima are 0.27 apart
    assert {int(np.argmin(dd)), int(np.argmin(du))} == {0, 1}
    assert min(dd) < 1e-4 and min(du) < 1e-4


@pytest.mark.slow
def test_barrier_vanishes_at_a_fold_like_the_three_halves_power(tmp_path):
    # Independent of the barrier's own numbers: near a saddle-node (the one-domain ring branch at
    # κ0 = 0 ending as C decreases) the minimum and the saddle merge, and normal-form theory gives
    # barrier ∝ (C − C_fold)^{3/2}.  The fold is located here by warm-started continuation and
    # bisection of the branch's existence (the rule of `loopsweep boundaries`' existence limits);
    # the saddle is followed by the saddle search alone, warm started.
    from scipy.optimize import curve_fit

    from loopsweep.core.geometry import count_interfaces, fine_fields
    from loopsweep.core.seeds import sharp_state

    base = dict(alpha=256.0, eps=0.1, kappa0=0.0, nmode=32)
    p = Params(C=0.13, **base)
    dom, uni = solve(p, sharp_state(p, 1)), solve(p, "circle")
    r = B.barrier(p, dom.x, uni.x)
    assert r.status == "certified", r.message
    xd, xs, C, dC = dom.x, r.saddle, 0.13, 0.0025
    pts = []
    while dC > 2e-6:
        q = Params(C=C - dC, **base)
        sd = solve(q, xd)
        ok = sd.stable and count_interfaces(fine_fields(sd.x, q)[3]) == 2
        if ok:
            prob = Problem(q)
            sa = B.saddle_search(prob, xs, None, 1e-9, M=B.metric(prob, sd.x, sd.x))
            ok = sa.certified
        if ok:
            C, xd, xs = C - dC, sd.x, sa.x
            pts.append((C, sa.E - sd.E))
        else:
            dC /= 2
    Cs, bar = np.array(pts).T
    m = bar < 4e-2  # the approach to the fold (the power law is its leading order)
    assert m.sum() >= 5

    def model(c, lnA, cf, g):
        return lnA + g * np.log(np.maximum(c - cf, 1e-300))

    (lnA, cf, g), _ = curve_fit(model, Cs[m], np.log(bar[m]), p0=(0.0, C - 1e-6, 1.5))
    # measured: exponent 1.4993, C_fold 0.12189800 inside the existence bracket [C − 2dC, C];
    # 0.02 leaves room for the next order of the normal form over the fitted range
    assert g == pytest.approx(1.5, abs=0.02)
    assert C - 4 * dC <= cf <= C

    # the same fold from the other side: a census of the two grid points around it (the
    # one-domain branch found by deflation at C = 0.125 only) and `loopsweep boundaries`'
    # existence limit between them (measured 0.12189804 against the fit's 0.12189800)
    import pandas as pd
    from clirun import run

    out = tmp_path / "fold.parquet"
    grid = ["grid", "alpha", "C", "--alpha", "256", "--C", "0.12,0.125", "--eps", "0.1", "--kappa0", "0"]
    code, _, err = run([*grid, "--nmode", "32", "--deflate", "-j", "1", "-q", "-o", str(out)])
    assert code == 0, err
    code, _, err = run(["boundaries", str(out), "-j", "1", "-q"])
    assert code == 0, err
    b = pd.read_parquet(tmp_path / "fold.boundaries.parquet")
    (lim,) = b[(b["kind"] == "existence_limit") & (b["N_a"] == 2)]["y"]
    # boundaries locates to --tol 1e-4 of its segment (0.005 in C): 5e-7, plus the fit's own
    # uncertainty (its bracket, 4·dC < 1e-5, is wider; the fit itself lands within ~1e-7)
    assert lim == pytest.approx(cf, abs=6e-7)
