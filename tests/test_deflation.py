"""Deflation on problems whose minima are known.

κ0 = 0, large β: the coverage does not couple to the curvature, so the filament stays a
near-circle and c solves the 1-D Cahn–Hilliard problem on a ring with fixed mass.  Its
stationary states are the uniform state and the k-domain states (N = 2k interfaces); only the
uniform state (outside the spinodal, c = C/h ≈ 0.15 here) and the single domain (N = 2) are
minima — the k ≥ 2 domain states coarsen (saddles; paper §III: "any multi-domain state is
connected by a path of strictly decreasing E to one with just one domain of each type").  So
deflation from the circle seed alone must find exactly two minima, N = 0 and N = 2, and no
copy (modulo shift and reversal) twice.  Inside the spinodal (C = 0.5, c ≈ 0.5) the uniform
state is a saddle and the single domain is the only minimum.

The Table 1 point (α = 1024, C = 0.43, table convention): the plain solver from the acorn and
peanut seeds gives the N = 2 and N = 4 minima, the circle seed the N = 0 one; deflation from
the circle seed alone must find all three.
"""

import numpy as np
import pytest

from loopsweep.core.deflation import H_FLOOR, KICK_C, KICKS, Deflation, deflated_newton, kick_start, kicks_for
from loopsweep.core.distance import distance
from loopsweep.core.multistart import deflated_search
from loopsweep.core.newton import newton_sqp
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.seeds import seed, sharp_state
from loopsweep.core.solve import solve

# N_mode 32: at 16 the one-domain state is under-resolved (its coefficients do not decay) and
# only weakly stable (smallest eigenvalue 6e-6); at 32 it is resolved, eigenvalue 3.2
P = Params(alpha=64.0, beta=80.0, eps=0.05, kappa0=0.0, C=0.15, nmode=32, nx=128)
TABLE = Params(alpha=1024.0, C=0.43, convention="table", nmode=32, nx=128)


def _distinct(found):
    return [f.solution for f in found if f.new]


def _no_duplicates(found, minima, nc):
    # no duplicate: distinct minima are far apart modulo the symmetry group (‖x‖ ~ 1) …
    for a in range(len(minima)):
        for b in range(a):
            assert distance(minima[a].x, minima[b].x, nc) > 0.1
    # … and any further stable minimum a deflated solve converged to is one of them, at
    # round-off distance (1e-3: both are converged to KKT 1e-8, a different branch is ≥ 0.1 away)
    for f in found:
        s = f.solution
        if s.result.success and s.stable and not f.new:
            assert min(distance(s.x, m.x, nc) for m in minima) < 1e-3
            assert f.nearest < 1e-3  # reported as the duplicate it is


def test_deflation_finds_the_known_minima_once():
    found = deflated_search(P, ["circle"])
    minima = _distinct(found)
    assert sorted(m.info["N"] for m in minima) == [0, 2]
    # every state deflation reports as a minimum is certified like any other solve, and
    # resolved (not a grid artefact)
    assert all(m.stable and m.result.success and not m.info["under_resolved"] for m in minima)
    assert min(m.min_eig for m in minima) > 1.0
    _no_duplicates(found, minima, P.n_coef)
    # the circle seed is itself the uniform minimum: the one-domain state came from a kick
    two = next(f for f in found if f.new and f.solution.info["N"] == 2)
    assert two.kick is not None and two.deflated == 1
    # independent check: the N = 2 minimum is the one the plain solver finds from a sharp
    # one-domain profile, up to shift and reversal (1e-5: both are converged to KKT 1e-8)
    ref = solve(P, sharp_state(P, 1))
    assert ref.stable and ref.info["N"] == 2
    assert distance(two.solution.x, ref.x, P.n_coef) < 1e-5
    assert abs(two.solution.E - ref.E) <= 1e-9 * abs(ref.E)


def test_deflation_inside_the_spinodal_finds_only_the_single_domain():
    p = P.with_(C=0.5)
    found = deflated_search(p, ["circle"])
    minima = _distinct(found)
    assert [m.info["N"] for m in minima] == [2]
    _no_duplicates(found, minima, p.n_coef)
    ref = solve(p, sharp_state(p, 1))
    assert abs(minima[0].E - ref.E) <= 1e-9 * abs(ref.E)


def test_table_point_from_the_circle_alone_finds_n0_n2_n4():
    found = deflated_search(TABLE, ["circle"])
    minima = _distinct(found)
    assert sorted(m.info["N"] for m in minima) == [0, 2, 4]
    _no_duplicates(found, minima, TABLE.n_coef)
    # the same states as the plain solver from the seeds made for them (1e-5 modulo
    # symmetry, energies to 1e-9 relative: all converged to KKT 1e-8)
    for name in ("circle", "acorn", "peanut"):
        ref = solve(TABLE, name)
        m = next(m for m in minima if m.info["N"] == ref.info["N"])
        assert distance(m.x, ref.x, TABLE.n_coef) < 1e-5
        assert abs(m.E - ref.E) <= 1e-9 * abs(ref.E)


def test_no_roots_is_the_plain_solver():
    prob_a, prob_b = Problem(TABLE), Problem(TABLE)
    x0 = seed("acorn", TABLE)
    a, b = newton_sqp(prob_a, x0, 1e-8), deflated_newton(prob_b, x0, 1e-8, ())
    assert np.array_equal(a.x, b.x) and a.nit == b.nit


def test_a_start_off_every_root_is_not_deflated():
    # the acorn seed at the Table point is ≥ RADIUS from the uniform state: the plain solver
    root = solve(TABLE, "circle").x
    x0 = seed("acorn", TABLE)
    defl = Deflation([root], TABLE.n_coef)
    assert defl.leave(x0)
    a = newton_sqp(Problem(TABLE), x0, 1e-8)
    b = deflated_newton(Problem(TABLE), x0, 1e-8, [root])
    assert np.array_equal(a.x, b.x)


def test_max_step_keeps_the_h_floor_and_the_trust_radius():
    prob = Problem(TABLE)
    nc = TABLE.n_coef
    x = np.zeros(3 * nc)
    x[0], x[nc], x[2 * nc] = 0.5, 2.0, 0.86  # uniform h = 0.5
    defl = Deflation([x + 1.0], nc, trust=10.0)
    p = np.zeros(3 * nc)
    p[0] = -1.0  # dh = −1 everywhere: h reaches the floor at t = 0.5 − H_FLOOR
    assert defl.max_step(prob, x, p) == pytest.approx(0.5 - H_FLOOR, rel=1e-12)
    p[0] = 1.0  # h grows: only the trust radius limits, ‖t p‖ ≤ trust
    big = 100.0 * p
    assert defl.max_step(prob, x, big) == pytest.approx(10.0 / 100.0, rel=1e-12)
    h = prob.o.B @ (x + 0.5 * p)[:nc]
    assert h.min() >= H_FLOOR


def test_kicks():
    nc = TABLE.n_coef
    prob = Problem(TABLE)
    root = solve(TABLE, "circle").x  # uniform
    assert kicks_for(root, nc) == tuple(k for k in KICKS if k[1] > 0)  # one sign per mode
    acorn = solve(TABLE, "acorn").x
    assert kicks_for(acorn, nc) == KICKS
    defl = Deflation([root], nc)
    for k, a in kicks_for(root, nc):
        xk = kick_start(prob, root, defl, (k, a))
        # on g = 0 again, and its c has the cos kσ mode the kick gave it (the projection onto
        # the constraints moves it by far less than the kick: 10 %)
        assert np.max(np.abs(prob.constraints(xk))) < 1e-10
        assert xk[2 * nc + k] == pytest.approx(a, rel=0.1)
        assert 1e-2 * KICK_C < defl.nearest(xk) < 10 * KICK_C
    # a start that is no known root is left alone
    x0 = seed("acorn", TABLE)
    assert kick_start(prob, x0, defl) is x0
