"""Inertia correction without the Cholesky trials bound to fail (issue 14): the leading-block
bound is a true bound, and skipping the trials below it leaves every iterate unchanged."""

import numpy as np
import pytest
from scipy.linalg.lapack import dpotrf
from test_kernels import compiled_calls

import loopsweep.core.newton as nw
from loopsweep.core import kernels, sqp
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.seeds import seed


def _chol_ok(A: np.ndarray) -> bool:
    return dpotrf(np.array(A, order="F"), lower=1)[1] == 0


def test_lead_bound_is_below_the_first_delta_that_factorises():
    rng = np.random.default_rng(3)
    for k in (5, 27, 64):
        X = rng.standard_normal((k, k))
        A = X @ np.diag(np.linspace(-2.0, 5.0, k)) @ X.T  # indefinite
        lmin = np.linalg.eigvalsh(A)[0]
        d = sqp.lead_bound(A, k, sqp.CONSTANTS.lead_margin)
        assert d < -lmin  # a bound, never above the exact threshold
        # independent check with the factorisation itself: just below the bound it fails,
        # 1e-6 relative above the exact threshold it succeeds (so the bound is not loose)
        assert not _chol_ok(A + d * (1 - 1e-12) * np.eye(k))
        assert _chol_ok(A + (-lmin) * (1 + 1e-6) * np.eye(k))
        assert -lmin - d < 1e-6 * np.linalg.norm(A)


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("name", ["acorn", "peanut"])
def test_skipping_trials_keeps_the_iterates_bit_for_bit(monkeypatch, name, compiled):
    # the Table point, where a cold start's first iteration fails ~15 trials in the c block;
    # both runs of the iteration: in Python (newton.python_iteration) and compiled
    if compiled and not kernels.ITERATE:
        pytest.skip("the compiled iteration needs numba")
    monkeypatch.setattr(kernels, "ITERATE", compiled and kernels.ITERATE)
    p = Params(alpha=1024.0, C=0.43, convention="table", nmode=16)
    calls = compiled_calls(monkeypatch)  # the compiled iteration must really run (no fall-back)
    prob = Problem(p)
    assert prob.sqp_compiled == compiled
    skip = nw.newton_sqp(prob, seed(name, p))
    n_skip = prob.nchol
    assert (set(calls) == {"ok"} and len(calls) >= skip.nit) if compiled else not calls
    monkeypatch.setattr(sqp, "CONSTANTS", sqp.SQPConstants(lead_max=0))  # never bound: the full trial sequence
    prob = Problem(p)
    full = nw.newton_sqp(prob, seed(name, p))
    assert set(calls) == ({"ok"} if compiled else set())
    assert skip.status == full.status == "converged"
    assert skip.nit == full.nit and np.array_equal(skip.x, full.x)
    assert n_skip < prob.nchol  # and trials were skipped


def test_cholesky_count_is_every_factorisation(monkeypatch):
    # the counter the test above reads counts what LAPACK was asked (the Python path's calls)
    monkeypatch.setattr(kernels, "ITERATE", False)
    p = Params(alpha=1024.0, C=0.43, convention="table", nmode=16)
    calls = []
    real = nw.dpotrf

    def counted(a, **kw):
        calls.append(1)
        return real(a, **kw)

    monkeypatch.setattr(nw, "dpotrf", counted)
    prob = Problem(p)
    nw.newton_sqp(prob, seed("acorn", p))
    assert prob.nchol == len(calls) > prob.nhev  # failed trials included
