"""`loopsweep bench`: a tiny run parsed from --json, its true error checked independently."""

import json

import pytest
from clirun import run

from loopsweep.core import Params
from loopsweep.core.solve import solve


def test_bench_json_true_error_against_an_independent_finer_solve():
    code, so, se = run(["bench", "--scene", "alpha64", "--nmode", "8", "--solver", "newton"]
                       + ["--seed", "peanut", "--repeat", "1", "--json"])  # fmt: skip
    assert code == 0, se
    doc = json.loads(so)
    (r,) = doc["rows"]
    assert (r["scene"], r["seed"], r["solver"], r["nmode"], r["ref_nmode"]) == ("alpha64", "peanut", "newton", 8, 16)
    assert r["status"] == "converged" and r["wall_s"] > 0 and r["iterations"] > 0 and r["kkt"] <= 1e-8
    # independent: the seed solved afresh at the reference's 16 modes (not continued from 8)
    ind = solve(Params(alpha=64.0, C=0.43, nmode=16), "peanut")
    assert ind.info["N"] == r["N"] == r["ref_N"]
    # one branch reached two ways: at 16 modes the grid breaks the σ-shift symmetry, so copies
    # of one branch pinned at different phases differ by up to ~1e-6 relative (the reason for
    # SweepSettings.e_tol = 1e-5); measured here 3e-7
    assert r["ref_E"] == pytest.approx(ind.E, rel=1e-5)
    # a true error of ~7e-2 moves by at most 1e-5/7e-2 ≈ 1.5e-4 relative with that reference
    assert r["true_error"] == pytest.approx(abs(r["E"] - ind.E) / abs(ind.E), rel=1e-3)
    # and the error estimate is within the factor 3 core/errorest.py is calibrated to
    assert r["true_error"] / 3 <= r["E_error"] <= 3 * r["true_error"]
    (sp,) = doc["speedups"]
    assert sp["solver"] == "newton" and sp["vs_newton"] == 1.0


def test_bench_table_and_bad_input():
    code, so, se = run(["bench", "--alpha", "64", "--C", "0.43", "--eps", "0.15", "--nmode", "8"]
                       + ["--solver", "newton", "--seed", "circle", "--repeat", "1"])  # fmt: skip
    assert code == 0, se
    assert "## circle" in so and "alpha=64,C=0.43,eps=0.15" in so and "## acorn" not in so
    code, _, se = run(["bench", "--alpha", "64", "--nmode", "8"])
    assert code == 2 and "needs both --alpha and --C" in se
    code, _, se = run(["bench", "--nmode", "8", "--ref-nmode", "8"])
    assert code == 2 and "must exceed" in se
