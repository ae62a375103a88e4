"""Fewer Newton iterations off nearly degenerate saddles (issue 14): the lengthened escape push
(core.solve.ESCAPE_DOUBLINGS) and the doubled steps where the quadratic model underestimates
the decrease (core.newton.EXPAND_RATIO) reach the state the plain iteration reaches, in fewer
Hessian evaluations."""

import numpy as np
import pytest

from loopsweep.core import newton
from loopsweep.core.distance import distance
from loopsweep.core.newton import newton_sqp
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.solve import _push, solve

SOLVE = __import__("loopsweep.core.solve", fromlist=["solve"])
# a point of the paper's (α, C) plane where the polygon seed converges to a saddle with
# min_eig ≈ −1.5e-5 and the plain escape creeps ~60 Newton steps (domains sliding apart);
# the polygon seed at α = 1, C = 0.382 of the census
CREEP = Params(alpha=1.0, C=0.3819718634, eps=0.05, beta=20, kappa0=3, m=1, nmode=32, nx=128, convention="table")


def _plain(monkeypatch):
    """The iteration of before issue 14's step changes: single push, no doubled steps."""
    monkeypatch.setattr(SOLVE, "ESCAPE_DOUBLINGS", 0)
    monkeypatch.setattr(newton, "EXPAND_RATIO", float("inf"))


@pytest.fixture(scope="module")
def lengthened():
    return solve(CREEP, "polygon", estimate_error=False)


def test_same_state_in_fewer_hessians(lengthened, monkeypatch):
    _plain(monkeypatch)
    plain = solve(CREEP, "polygon", estimate_error=False)
    a, b = lengthened, plain
    assert a.status == b.status == "converged" and a.stable and b.stable and a.escapes >= 1
    assert a.info["N"] == b.info["N"]
    # two converged solves of one minimum: KKT ≤ 1e-8 over min_eig ≈ 0.04 moves the state by
    # ≲ 1e-6 and E (stationary) by ≲ 1e-12 relative; another branch is ≥ 0.4 away
    assert abs(a.result.energies["E"] - b.result.energies["E"]) <= 1e-10 * abs(b.result.energies["E"])
    assert distance(a.x, b.x, CREEP.n_coef) <= 1e-5 * np.linalg.norm(b.x)
    # fewer Hessians over the whole solve (first minimisation and every escape side): 114
    # against 131 when written; round-off alone moves such counts by a step or two, so ≤ 0.9×
    # is a statement about the change
    assert a.result.nhev <= 0.9 * b.result.nhev, (a.result.nhev, b.result.nhev)


def test_push_descends_and_keeps_h(lengthened):
    """_push from a saddle along its unstable direction: E below the single push's, h kept."""
    from loopsweep.core.newton import project
    from loopsweep.core.stability import certificate

    prob = Problem(CREEP)
    saddle = newton_sqp(prob, SOLVE.start_vector(CREEP, "polygon"))
    cert = certificate(prob, saddle.x, saddle.lam)
    assert not cert.stable  # the polygon seed's symmetric saddle
    d = cert.direction
    s = SOLVE.ESCAPE_DC / float(np.max(np.abs(prob.o.B @ d[2 * prob.o.nc :])))
    one, ok1 = project(prob, saddle.x + s * d)
    far, ok = _push(prob, saddle.x, d, s)
    assert ok and ok1
    assert prob.energy(far) <= prob.energy(one) < saddle.energies["E"]
    assert prob.min_h(far) >= 0.5 * prob.min_h(saddle.x)
    # on the constraints to the projection's target (CTOL = 1e-11, with round-off margin)
    assert np.max(np.abs(prob.constraints(far))) <= 1e-10


def test_doubled_steps_only_where_the_model_underestimates(monkeypatch):
    """From a warm start near a well-curved minimum (the quadratic regime) the doubled steps
    never fire: the iterates are the plain iteration's, bit for bit."""
    p = Params(alpha=64.0, C=0.43, eps=0.15, nmode=12, nx=48)
    x = solve(p, "peanut").x
    nc = p.n_coef
    y = x.copy()
    y[2 * nc + 1 :] += np.random.default_rng(3).normal(0.0, 1e-4, nc - 1)
    a = newton_sqp(Problem(p), y)
    monkeypatch.setattr(newton, "EXPAND_RATIO", float("inf"))
    b = newton_sqp(Problem(p), y)
    assert a.status == b.status == "converged" and a.nit == b.nit
    assert np.array_equal(a.x, b.x)
