"""A certificate that survives refinement (issue 23): a minimum whose smallest reduced eigenvalue
may owe its sign to the discretisation is re-checked at twice N_mode, and a verdict that flips
is reported (``stable_at_refined``), never silently a minimum."""

import importlib
import math

import numpy as np
import pytest

from loopsweep.core import record
from loopsweep.core.errorest import prolong
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.solve import REFINE_DE, REFINE_EIG, moved_floor, needs_refinement, refine_certificate, solve
from loopsweep.core.stability import EIG_REL, certificate
from loopsweep.sweep.strategy import ResolutionCheck
from loopsweep.sweep.tasks import solve_seed

solve_mod = importlib.import_module("loopsweep.core.solve")


def _truth(sol, nmode):
    """The smallest reduced eigenvalue of the same state solved at ``nmode`` (independent of the
    re-check: another resolution, the full solve with its own certificate, no escape)."""
    x, q = prolong(sol.x, sol.params, nmode)
    s = solve(q, x, max_escapes=0, estimate_error=False, refine=False)
    assert s.result.success and s.info["N"] == sol.info["N"]
    assert abs(s.E - sol.E) <= 1e-3 * abs(sol.E)  # the same state, resolved
    return s.min_eig


@pytest.fixture(scope="module")
def peanut():
    """α = 1024, C = 0.43, κ0 = 0, the peanut seed at N_mode 32: N = 4, min_eig +0.0568."""
    return solve(Params(alpha=1024.0, C=0.43, kappa0=0.0), "peanut")


def test_a_minimum_at_32_modes_that_is_a_saddle_at_64_is_reported(peanut):
    s = peanut
    assert s.stable and s.info["N"] == 4
    # the property: above the old 0.05 floor, so the old weak-stability rule let it pass
    assert s.min_eig > REFINE_EIG
    assert s.refined is not None and s.refined.nmode == 64
    assert s.refined.status == "saddle" and not s.refined.stable and s.refined.min_eig < 0
    # the verdict at 64 is the converged one: at 96 modes the same state is a saddle too
    assert _truth(s, 96) < 0
    row = s.summary()
    assert row["stable"] is True and row["stable_at_refined"] is False  # reported, not hidden
    assert row["refined_status"] == "saddle" and row["refined_nmode"] == 64
    # it was re-checked because of its E_error against the Hessian's scale, not the floor
    scale = s.info["eig_tol"] / EIG_REL
    assert needs_refinement(s.min_eig, scale, s.info["E_error"])
    assert not needs_refinement(s.min_eig, scale, float("nan"))


def test_a_weak_minimum_that_is_one_at_finer_resolution_is_confirmed():
    """α = 64, C = 0.3, κ0 = 20 from the circle: min_eig 2.6e-3 at 32 modes, a minimum at 96 too."""
    s = solve(Params(alpha=64.0, C=0.3, kappa0=20.0), "circle")
    assert s.stable and s.min_eig < REFINE_EIG
    assert s.refined is not None and s.refined.status == "confirmed" and s.refined.stable
    assert s.summary()["stable_at_refined"] is True
    assert _truth(s, 96) > 0


def test_a_well_conditioned_minimum_is_not_rechecked():
    s = solve(Params(alpha=1024.0, C=0.43, kappa0=0.0), "acorn")
    assert s.stable and s.info["N"] == 2
    # min_eig 3.2 against max(0.05, 1e-6·scale, E_error·scale): nothing to re-check
    assert s.refined is None and s.summary()["stable_at_refined"] is None
    # the rule's inputs, recomputed from a fresh certificate (independent of solve's)
    c = certificate(Problem(s.params), s.x)
    assert c.min_eig == pytest.approx(s.min_eig, rel=1e-6)
    assert not needs_refinement(c.min_eig, c.scale, s.info["E_error"])


def test_the_rule_scales_with_the_hessian_and_the_error():
    assert needs_refinement(0.04, 1e3)  # below the floor
    assert not needs_refinement(0.06, 1e3)
    assert needs_refinement(0.06, 1e5)  # 1e-6·scale = 0.1
    assert needs_refinement(0.06, 1e3, 1e-4)  # E_error·scale = 0.1
    assert not needs_refinement(0.06, float("nan"), 1e-4)  # no scale: the floor alone


def test_the_census_rechecks_by_the_same_rule_and_old_rows_by_the_floor(peanut):
    row = record.values(peanut, record.JOURNAL)
    rc = ResolutionCheck(0.05, 2)
    assert row["eig_scale"] > 0 and rc.needs(row)
    old = {**row, "eig_scale": None}  # a row written before eig_scale existed
    assert not rc.needs(old)
    assert rc.needs({**old, "min_eig": 0.01})


def test_a_store_and_a_state_file_written_before_the_new_fields_read_them_as_null():
    """c2ca47b's files (tests/fixtures) lack eig_scale, stable_at_refined, rungs: null, not refused."""
    from pathlib import Path

    import pyarrow.parquet as pq

    from loopsweep.sweep.io import statefile
    from loopsweep.sweep.io.store import read_results

    fx = Path(__file__).parent / "fixtures" / "c2ca47b"
    new = ("eig_scale", "stable_at_refined", "rungs")
    assert not set(new) & set(pq.read_schema(fx / "small.parquet").names)  # the premise
    df, _ = read_results(str(fx / "small.parquet"))
    for c in new:
        assert c in df.columns and df[c].isna().all()
    states = statefile.read_states(str(fx / "states.json"))
    assert states and all(s["summary"].get("stable_at_refined") is None for s in states)


def test_a_recheck_stopped_once_it_has_moved_gives_the_full_runs_verdict(monkeypatch):
    """A grid-pinned N = 6 polygon (α = 1, C = 0.4297, ε = 0.05, N_mode 32: min_eig ~3e-6) slides
    to N = 4 at 64 modes.  The re-check stops once its energy is below ``moved_floor`` (issue 25)
    and says "moved" — the verdict of the same re-check run to convergence, which ends more than
    REFINE_DE below (the independent check: the full run, the stop switched off)."""
    p = Params(alpha=1.0, C=0.3 * 9 / (2 * math.pi), eps=0.05)
    s = solve_seed(p, "polygon", {"solver": "newton", "tol": 1e-8, "max_escapes": 4, "refine": False})
    assert s.stable and s.info["N"] == 6
    stopped = refine_certificate(p, s.result.x, 6, s.E)
    assert stopped.status == "moved" and not stopped.stable and stopped.N is None
    assert stopped.E < moved_floor(s.E)
    monkeypatch.setattr(solve_mod, "moved_floor", lambda E: -np.inf)  # no stop: run to the end
    full = refine_certificate(p, s.result.x, 6, s.E)
    assert full.status == "moved" and full.N != 6
    assert full.E <= stopped.E  # a descent: the full run ends below where the stop fired
    assert abs(full.E - s.E) > REFINE_DE * max(1.0, abs(s.E))
