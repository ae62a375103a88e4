"""Inertia correction without the Cholesky trials bound to fail (issue 14): the leading-block
bound is a true bound, and skipping the trials below it leaves every iterate unchanged."""

import numpy as np
import pytest
from scipy.linalg.lapack import dpotrf

import loopsweep.core.newton as nw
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
        d = nw._lead_bound(A)
        assert d < -lmin  # a bound, never above the exact threshold
        # independent check with the factorisation itself: just below the bound it fails,
        # 1e-6 relative above the exact threshold it succeeds (so the bound is not loose)
        assert not _chol_ok(A + d * (1 - 1e-12) * np.eye(k))
        assert _chol_ok(A + (-lmin) * (1 + 1e-6) * np.eye(k))
        assert -lmin - d < 1e-6 * np.linalg.norm(A)


@pytest.mark.parametrize("name", ["acorn", "peanut"])
def test_skipping_trials_keeps_the_iterates_bit_for_bit(monkeypatch, name):
    # the Table point, where a cold start's first iteration fails ~15 trials in the c block
    p = Params(alpha=1024.0, C=0.43, convention="table", nmode=16)
    calls = []
    real = nw.dpotrf

    def counted(a, **kw):
        c, info = real(a, **kw)
        calls.append(info)
        return c, info

    monkeypatch.setattr(nw, "dpotrf", counted)
    skip = nw.newton_sqp(Problem(p), seed(name, p))
    n_skip = len(calls)
    calls.clear()
    monkeypatch.setattr(nw, "LEAD_MAX", 0)  # never bound: the full trial sequence
    full = nw.newton_sqp(Problem(p), seed(name, p))
    assert skip.status == full.status == "converged"
    assert skip.nit == full.nit and np.array_equal(skip.x, full.x)
    assert n_skip < len(calls)  # and trials were skipped
