"""Branch identity by state (issue 23): two minima are one branch when they are one state modulo
the σ-shift and the reversal, not when their energies agree."""

from types import SimpleNamespace

import numpy as np
import pytest

from loopsweep.core import record
from loopsweep.core.distance import SAME_RTOL, reverse, same_branch, same_state, shift
from loopsweep.core.multistart import is_known
from loopsweep.core.newton import project
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.seeds import seed
from loopsweep.core.solve import solve
from loopsweep.core.state import resample
from loopsweep.sweep import tasks
from loopsweep.sweep.strategy import NeighbourSeeding


def _state(p, k=3):
    """A feasible state with no symmetry of its own (peanut seed, random c modes)."""
    x = seed("peanut", p)
    nc = p.n_coef
    x[2 * nc + 1 :] += np.random.default_rng(k).normal(0, 0.02, nc - 1)
    x, ok = project(Problem(p), x)
    assert ok
    return x


def _spectrum(x, nc):
    """|F̂_k|² of each field, k = 0..N: invariant under every shift and the reversal, so two
    states with different spectra are different states modulo O(2) (independent of distance())."""
    X = np.asarray(x).reshape(3, nc)
    n = (nc - 1) // 2
    return np.concatenate([X[:, :1] ** 2, X[:, 1 : n + 1] ** 2 + X[:, n + 1 :] ** 2], axis=1)


def test_same_state_modulo_shift_reversal_and_resolution():
    p = Params(alpha=64.0, C=0.43, nmode=12, nx=48)
    nc = p.n_coef
    x = _state(p)
    img = reverse(shift(x, 1.234, nc), nc)
    assert same_state(x, img) and same_state(img, x)
    # the same state zero-padded to 24 modes is the same state
    assert same_state(resample(img, nc, 24), x)
    # a change of 10·SAME_RTOL·‖x‖ in one c-mode is another state; its spectrum says so too
    y = x.copy()
    y[2 * nc + 2] += 10 * SAME_RTOL * np.linalg.norm(x)
    assert not same_state(x, y)
    assert not np.allclose(_spectrum(x, nc), _spectrum(y, nc), rtol=0, atol=1e-6)


@pytest.fixture(scope="module")
def close_minima():
    """The issue's point α = 64, C = 0.3, κ0 = 20 (N_mode 32): the circle and polygon seeds end on
    two distinct N = 4 minima 2.2e-6 apart in E (docs/numerics.md, "Branch identity")."""
    p = Params(alpha=64.0, C=0.3, kappa0=20.0)
    a, b = solve(p, "circle"), solve(p, "polygon")
    return p, a, b


def test_distinct_minima_within_the_energy_rule_are_two_branches(close_minima):
    p, a, b = close_minima
    nc = p.n_coef
    assert a.stable and b.stable and a.info["N"] == b.info["N"] == 4
    # the property: the old rule (same N, |ΔE| ≤ 1e-5·max(1, |E|)) merged them
    assert abs(a.E - b.E) <= 1e-5 * max(1.0, abs(a.E))
    # independent evidence that they are different states modulo O(2): their shift- and
    # reversal-invariant power spectra differ by far more than a converged state's round-off
    sa, sb = _spectrum(a.x, nc), _spectrum(b.x, nc)
    assert np.max(np.abs(sa - sb)) > 1e-2 * np.max(sa)
    assert not same_state(a.x, b.x)
    assert not is_known(b, [a]) and not is_known(a, [b])
    known = [["a", a.info["N"], a.E, a.x.tolist()]]
    assert not tasks.is_known(b.info["N"], b.E, b.x, known, 1e-5)
    # a copy of a (re-solved from a shifted, reversed image of it) is a's branch
    c = solve(p, reverse(shift(a.x, 0.777, nc), nc))
    assert c.stable and is_known(c, [a])
    assert tasks.is_known(c.info["N"], c.E, c.x, known, 1e-5)
    # energy is still the pre-filter: the same state with E off by more than e_tol is another branch
    assert not same_branch(4, a.E, a.x, 4, a.E * (1 + 2e-5), a.x, 1e-5)


def test_census_merge_keeps_both(close_minima):
    """NeighbourSeeding.merge: the two minima become two branches, a copy of one joins none."""
    p, a, b = close_minima
    nc = p.n_coef
    c = solve(p, shift(b.x, 2.5, nc))

    def row(sol, key):
        return {**record.values(sol, record.JOURNAL), "task_key": key, "i": 0, "j": 0, "found_by": "seed:x"}

    census = SimpleNamespace(branches={(0, 0): []})
    nb = NeighbourSeeding(("circle",), 1e-5, 3)
    added = nb.merge(census, [row(a, "k1"), row(b, "k2"), row(c, "k3")], 0)
    assert added == 2
    assert sorted(br.uid for br in census.branches[(0, 0)]) == ["k1", "k2"]
