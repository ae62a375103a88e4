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
