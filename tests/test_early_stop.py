"""Early duplicate detection (issue 14): a warm start stops once it is in a known branch's basin,
and the census does not change."""

import importlib

import numpy as np
import pandas as pd
import pytest

from loopsweep.core.distance import NEAR_RTOL, NearKnown, distance, reverse, shift
from loopsweep.core.newton import EnergyBelow, newton_sqp
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.result import Status
from loopsweep.core.solve import solve

# wide interfaces, well resolved at 12 modes (the shift symmetry holds to round-off there)
P = Params(alpha=64.0, C=0.43, eps=0.15, nmode=12, nx=48)


@pytest.fixture(scope="module")
def minimum():
    sol = solve(P, "peanut")
    assert sol.status == "converged" and sol.stable
    return sol.x


def _warm(x, std=0.01, seed=1):
    """The minimum with a Gaussian on its non-zero c modes (as a sweep's warm start)."""
    nc = P.n_coef
    y = x.copy()
    y[2 * nc + 1 :] += np.random.default_rng(seed).normal(0.0, std, nc - 1)
    return y


def test_near_known_modulo_shift_and_reversal(minimum):
    nc = P.n_coef
    image = reverse(shift(minimum, 0.7, nc), nc)  # the same branch, moved by O(2)
    rad = NEAR_RTOL * max(1.0, float(np.linalg.norm(minimum)))
    d = np.random.default_rng(0).normal(size=minimum.size)
    d /= np.linalg.norm(d)
    near = NearKnown([minimum], ["u1"], nc)
    assert near(image + 0.5 * rad * d) is not None and near.hit == "u1"
    assert "duplicate of u1" in near(image + 0.5 * rad * d)
    assert NearKnown([minimum], ["u1"], nc)(image + 2.0 * rad * d) is None  # outside the radius
    # another state entirely (the state itself is not near when the radius is tiny)
    assert NearKnown([minimum], ["u1"], nc, rtol=1e-12)(_warm(minimum)) is None


def test_newton_with_stop_follows_the_plain_iterates_then_stops(minimum):
    x0 = _warm(minimum)
    plain = newton_sqp(Problem(P), x0)
    assert plain.status == "converged" and plain.nit >= 3
    r = newton_sqp(Problem(P), x0, stop=NearKnown([minimum], ["u1"], P.n_coef))
    assert r.status == Status.DUPLICATE and "duplicate of u1" in r.message
    assert 1 <= r.nit < plain.nit
    # until the stop fires the iterates are the plain solver's, bit for bit
    same = newton_sqp(Problem(P), x0, max_iter=r.nit)
    assert np.array_equal(same.x, r.x)
    # and the plain iteration converges to the known minimum (modulo O(2)): to the solver's
    # tolerance, a KKT residual ≤ 1e-8 over curvatures ≳ 0.1 puts the state within ~1e-7
    assert NearKnown([minimum], ["u1"], P.n_coef, rtol=1e-6)(plain.x) is not None


def test_solve_with_stop_skips_certificate_and_classification(minimum):
    sol = solve(P, _warm(minimum), stop=NearKnown([minimum], ["u1"], P.n_coef))
    assert sol.status == "duplicate" and not sol.stable and sol.info["N"] is None
    assert np.isnan(sol.min_eig) and np.isnan(sol.info["E_error"])


TINY_AXES = {"alpha": [64.0, 256.0], "C": [0.3, 0.4]}
TINY_PARAMS = {"eps": 0.15, "beta": 20, "kappa0": 3, "m": 1, "nmode": 12, "nx": 48, "convention": "table"}


def _run(path, strategies=None):
    from loopsweep.sweep.engine import Sweep
    from loopsweep.sweep.grid import make_grid
    from loopsweep.sweep.io.store import Store

    g = make_grid("alpha", "C", TINY_AXES, TINY_PARAMS)
    with Store(path).open(g.config()) as st:
        summ = Sweep(g, st.store, strategies=strategies(g.settings) if strategies else None).run(journal=st.attempts)
    assert summ.complete
    return summ, pd.read_parquet(path), pd.read_parquet(str(path) + ".journal")


def test_census_identical_with_and_without_the_early_stop(tmp_path):
    from loopsweep.sweep.strategy import NeighbourSeeding, ResolutionCheck

    def plain(s):  # today's strategies without the early stop (no solve settings given)
        return [NeighbourSeeding(s.seeds, s.e_tol, s.max_passes), ResolutionCheck(s.verify_eig, s.verify_factor)]

    s0, b0, j0 = _run(tmp_path / "plain.parquet", plain)
    s1, b1, j1 = _run(tmp_path / "early.parquet")
    assert s1.duplicates > 0 and s0.duplicates == 0  # the early stop fired (the test can fail)
    assert (j1.status == "duplicate").sum() == s1.duplicates
    assert s1.solves_per_pass == s0.solves_per_pass and s1.saddles == s0.saddles
    assert j1.iterations.sum() < j0.iterations.sum()
    # every column of every branch, bit for bit, apart from the timing
    pd.testing.assert_frame_equal(b0.drop(columns=["wall_s"]), b1.drop(columns=["wall_s"]))
    # each early stop lands where the full solve of the same task landed: a branch its point held
    m = j1[j1.status == "duplicate"].merge(j0, on="task_key", suffixes=("", "_full"))
    assert len(m) == s1.duplicates and (m.status_full == "converged").all() and m.stable_full.all()
    for r in m.to_dict("records"):
        held = b0[(b0.i == r["i"]) & (b0.j == r["j"]) & (b0["pass"] < r["pass"])]
        uid = r["message"].removeprefix("duplicate of ").split(":")[0]
        b = held[held.branch_uid == uid]
        assert len(b) == 1 and b.N.iloc[0] == r["N_full"]
        assert abs(b.E.iloc[0] - r["E_full"]) <= 1e-5 * max(1.0, abs(r["E_full"]))  # the census's e_tol


def test_a_journaled_duplicate_of_a_branch_not_held_is_solved_in_full():
    """A grown store replays its passes over a new grid: a point may then not hold the branch
    a journaled early stop names, and the row must not hide the branch the full solve finds."""
    from loopsweep.sweep.census import Census
    from loopsweep.sweep.grid import make_grid
    from loopsweep.sweep.strategy import NeighbourSeeding, solve_settings
    from loopsweep.sweep.tasks import run_task

    g = make_grid("alpha", "C", TINY_AXES, TINY_PARAMS)
    s = g.settings
    nb = NeighbourSeeding(s.seeds, s.e_tol, s.max_passes, solve_settings(s))
    c = Census(g)
    nb.merge(c, [run_task(t, solve_settings(s)) for t in nb.tasks(c, 0)], 0)
    tasks = nb.tasks(c, 1)
    rows = [run_task(t, solve_settings(s)) for t in tasks]
    dup = next(r for r in rows if r["status"] == "duplicate")
    pt = (dup["i"], dup["j"])
    uid = dup["message"].removeprefix("duplicate of ").split(":")[0]
    gone = next(b for b in c.branches[pt] if b.uid == uid)
    c.branches[pt].remove(gone)  # as if this run had not found it (yet)
    assert nb.merge(c, [dup], 1) == 1 and nb.resolved == 1
    added = next(b for b in c.branches[pt] if b.uid == dup["task_key"])
    assert added.row["status"] == "converged" and added.row["N"] == gone.row["N"]
    assert added.row["E"] == pytest.approx(gone.row["E"], rel=1e-9)  # the same branch, found again
    assert np.isfinite(added.row["E_error"])


def _with_and_without(monkeypatch, name, stop, p):
    """The polygon seed solved at p twice: with core.solve's early-stop class ``name`` (a subclass
    of ``stop``) counting when it fires, then never firing — the solve before that stop existed.

    Returns (with, without, list of fired flags)."""
    S = importlib.import_module("loopsweep.core.solve")
    fired = []

    class Counting(stop):
        def __call__(self, *args):
            why = super().__call__(*args)
            fired.append(why is not None)
            return why

    class Never(stop):
        def __call__(self, *args):
            return None

    monkeypatch.setattr(S, name, Counting)
    a = S.solve(p, "polygon", estimate_error=False)
    monkeypatch.setattr(S, name, Never)
    b = S.solve(p, "polygon", estimate_error=False)
    return a, b, fired


def test_escape_second_side_stopped_below_the_first_gives_the_same_result(monkeypatch):
    """At α = 64, C = 0.43 the polygon seed converges to a saddle; of the two pushed sides the
    second runs ~70 steps into a deeper basin, which the first side's minimum already rules out."""
    p = Params(alpha=64.0, C=0.43, convention="table", nmode=32, nx=128)
    a, b, fired = _with_and_without(monkeypatch, "EnergyBelow", EnergyBelow, p)
    assert a.escapes == b.escapes == 1 and any(fired)  # the stop fired (the test can fail)
    assert a.result.nhev < b.result.nhev  # and saved work
    # the chosen side is the same, bit for bit
    assert np.array_equal(a.x, b.x) and a.E == b.E and a.min_eig == b.min_eig and a.info["N"] == b.info["N"]


def test_escape_second_side_stopped_at_the_first_sides_minimum(monkeypatch):
    """At α = 8, C = 0.2387 the polygon seed's saddle has two escape sides that end on the same
    minimum modulo O(2); the second is stopped once it is within NEAR_RTOL of the first's, and
    the result is that minimum — as when the second side runs to convergence."""
    p = Params(alpha=8.0, C=0.238732, convention="table", nmode=32, nx=128)
    a, b, fired = _with_and_without(monkeypatch, "NearKnown", NearKnown, p)
    assert a.escapes == b.escapes == 1 and any(fired)  # the stop fired (the test can fail)
    assert a.result.nhev < b.result.nhev  # and saved work
    assert a.stable and b.stable and a.info["N"] == b.info["N"]
    # the same minimum: E to 1e-12 (both sides converged to a KKT residual ≤ 1e-8 at a minimum
    # with min_eig ≈ 0.14, so E agrees to ~r²/min_eig ~ 1e-15, far inside), the state to 1e-6
    # modulo O(2) (r/min_eig ~ 1e-7, with a margin)
    assert a.E == pytest.approx(b.E, rel=1e-12)
    assert distance(a.x, b.x, p.n_coef) < 1e-6 * max(1.0, float(np.linalg.norm(b.x)))


AUTO_PARAMS = {"eps": 0.05, "beta": 20, "kappa0": 3, "m": 1, "nmode": "auto", "convention": "table"}


def _run_auto(path, strategies=None):
    from loopsweep.sweep.engine import Sweep
    from loopsweep.sweep.grid import make_grid
    from loopsweep.sweep.io.store import Store

    g = make_grid("alpha", "C", TINY_AXES, AUTO_PARAMS, {"rtol": 1e-6})
    with Store(path).open(g.config()) as st:
        summ = Sweep(g, st.store, strategies=strategies(g.settings) if strategies else None).run(journal=st.attempts)
    assert summ.complete
    return summ, pd.read_parquet(path), pd.read_parquet(str(path) + ".journal")


def test_auto_census_identical_with_and_without_the_early_stop(tmp_path):
    """--nmode auto (issue 25): a neighbour warm start stops early on whichever rung of the
    N_mode ladder it is in a known branch's basin (the known states resampled to that rung),
    and the census is the same as with every task climbing to convergence."""
    from loopsweep.sweep.strategy import NeighbourSeeding, ResolutionCheck

    def plain(s):  # no solve settings given: no early stop
        return [NeighbourSeeding(s.seeds, s.e_tol, s.max_passes), ResolutionCheck(s.verify_eig, s.verify_factor)]

    s0, b0, j0 = _run_auto(tmp_path / "plain.parquet", plain)
    s1, b1, j1 = _run_auto(tmp_path / "early.parquet")
    assert s1.duplicates > 0 and s0.duplicates == 0  # the early stop fired (the test can fail)
    assert s1.solves_per_pass == s0.solves_per_pass
    # fewer rungs solved (a row's iterations count its last rung only, so they do not compare)
    assert sum(len(r) for r in j1.rungs) < sum(len(r) for r in j0.rungs)
    pd.testing.assert_frame_equal(b0.drop(columns=["wall_s"]), b1.drop(columns=["wall_s"]))
    # each early stop names a branch its point held, which the same task's full climb reached
    m = j1[j1.status == "duplicate"].merge(j0, on="task_key", suffixes=("", "_full"))
    assert len(m) == s1.duplicates and (m.status_full == "converged").all()
    below = 0
    for r in m.to_dict("records"):
        held = b0[(b0.i == r["i"]) & (b0.j == r["j"]) & (b0["pass"] < r["pass"])]
        b = held[held.branch_uid == r["message"].removeprefix("duplicate of ").split(":")[0]]
        assert len(b) == 1 and b.N.iloc[0] == r["N_full"]
        assert abs(b.E.iloc[0] - r["E_full"]) <= 1e-5 * max(1.0, abs(r["E_full"]))  # the census's e_tol
        below += r["nmode"] < b.nmode.iloc[0]
    assert below > 0  # some stopped on a rung below their branch's N_mode: the resampled states were used
