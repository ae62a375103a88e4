"""A saddle escape whose two starts are O(2) images of each other runs one side (issue 14):
the equivariant iteration would give the other side the image of the same minimum."""

import numpy as np
import pytest

from loopsweep.core.distance import distance
from loopsweep.core.params import Params

SOLVE = __import__("loopsweep.core.solve", fromlist=["solve"])


def _p(alpha: float, C: float) -> Params:
    return Params(alpha=alpha, C=C, eps=0.05, beta=20, kappa0=3, m=1, nmode=32, nx=128, convention="table")


def _solve_counting(monkeypatch, p, seed):
    """solve(p, seed) and the number of minimisations it ran (first one + every escape side)."""
    calls = []
    real = SOLVE.minimise

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(SOLVE, "minimise", counted)
    sol = SOLVE.solve(p, seed, estimate_error=False)
    monkeypatch.setattr(SOLVE, "minimise", real)
    return sol, len(calls)


# the uniform circle at α = 16, C = 0.43 is a saddle whose unstable direction a reflection of
# the circle reverses: the two pushed starts agree modulo O(2) to ~1e-15
CIRCLE = _p(16.0, 0.43)


def test_mirror_escape_runs_one_side_and_finds_what_both_sides_find(monkeypatch):
    one, n_one = _solve_counting(monkeypatch, CIRCLE, "circle")
    monkeypatch.setattr(SOLVE, "MIRROR_RTOL", -1.0)  # never skip: both sides run
    both, n_both = _solve_counting(monkeypatch, CIRCLE, "circle")
    assert one.escapes == both.escapes == 1
    assert n_one == 2 and n_both == 3  # the first minimisation, then one side against two
    assert one.status == both.status == "converged" and one.stable and both.stable
    assert one.info["N"] == both.info["N"]
    # the two sides are images to round-off: E equal to a few ulps of the sum's terms, and
    # the states, each converged to KKT ≤ 1e-8 at min_eig ~ 0.05, within ~1e-7 modulo O(2)
    assert abs(one.result.energies["E"] - both.result.energies["E"]) <= 1e-12 * abs(both.result.energies["E"])
    assert distance(one.x, both.x, CIRCLE.n_coef) <= 1e-6 * np.linalg.norm(both.x)


@pytest.mark.parametrize("alpha, C", [(64.0, 0.2)])
def test_asymmetric_escape_runs_both_sides(monkeypatch, alpha, C):
    """The polygon seed's saddle at α = 64, C = 0.2: its two starts differ by ~1e-6 modulo O(2)
    (not images), so both sides run."""
    sol, n = _solve_counting(monkeypatch, _p(alpha, C), "polygon")
    assert sol.escapes == 1 and n == 3
