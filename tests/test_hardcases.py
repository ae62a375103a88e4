"""The hard-case zoo of issue 9: each defect rerun and asserted against something independent.

No saddle or non-stationary point may be labelled minimum/converged; seeds are closed for
every turning number; tolerances relative to the problem's scale; E_error within 3× of the
true error (a higher-N_mode solve, continued along the branch)."""

import numpy as np
import pytest
from test_solve import independent_min_eig

from loopsweep.core import Params, seed, solve
from loopsweep.core.auto import solve_auto
from loopsweep.core.constraints import constraints
from loopsweep.core.errorest import error_estimate, prolong
from loopsweep.core.newton import kkt_tol
from loopsweep.core.problem import Problem
from loopsweep.core.seeds import SEED_NAMES
from loopsweep.core.symmetry import SYM_TOL, generator, shift_measure

TABLE = dict(alpha=1024, C=0.43, convention="table")


def full_kkt(sol) -> float:
    """‖∇E − Jᵀλ‖∞ with nothing projected out, recomputed from the state (not the solver's value)."""
    prob = Problem(sol.params)
    _, g = prob.energy_grad(sol.x)
    J = prob.jacobian(sol.x)
    return float(np.max(np.abs(g - J.T @ prob.multipliers(g, J))))


def shift_curvature(sol, h: float = 1e-4) -> float:
    """Second difference of E along the shift orbit projected back onto the constraints — the
    energy's own curvature along t, independent of the Hessian code; per unit ‖t‖²."""
    from loopsweep.core.newton import project

    prob = Problem(sol.params)
    t = generator(sol.x, prob.o)
    tn = np.linalg.norm(t)
    E = [prob.energy(project(prob, sol.x + s * h * t / tn)[0]) for s in (-1, 0, 1)]
    return (E[0] - 2 * E[1] + E[2]) / h**2


# -- 1. certificate without holes --------------------------------------------------------------
ALIASED = [
    ("table nx66 peanut", dict(TABLE, nx=66), "peanut"),
    ("a64 nx66 circle", dict(alpha=64, C=0.43, nx=66), "circle"),
    ("eps0.01 table peanut", dict(TABLE, eps=0.01), "peanut"),
    ("nmode3 nx12 polygon", dict(alpha=64, C=0.43, nmode=3, nx=12), "polygon"),
]


@pytest.mark.parametrize("name,kw,start", ALIASED, ids=[a[0] for a in ALIASED])
def test_broken_symmetry_is_never_a_silent_minimum(name, kw, start):
    sol = solve(Params(**kw), start)
    assert sol.info["aliased"]  # flagged
    assert sol.info["shift_kept"]  # and the shift direction kept in the certificate
    if sol.status == "converged":
        # stationary along every direction, the shift included (the issue: 5.6e-4 and 2.2 before);
        # tolerance: the solver's own relative KKT tolerance
        assert full_kkt(sol) <= kkt_tol(1e-8, 1e4, sol.x)
    if sol.stable:
        # independent: no negative curvature along the shift orbit (finite differences of E;
        # the issue measured −0.45 at nx = 66), beyond the FD error ~1e-4·‖H‖·h² ≲ 1e-3 ...
        assert shift_curvature(sol) >= -1e-3 * abs(sol.min_eig) - 1e-4
        # ... and the FD reduced Hessian (null space of J, shift kept) agrees it is a minimum;
        # FD error in eigenvalues ~1e-6 of the Hessian scale (≤ 1e4 here)
        assert independent_min_eig(sol) >= -1e-2


def test_symmetric_problem_measures_round_off():
    """At the paper's resolution the σ-shift symmetry holds to round-off: the certificate removes
    the shift as before (the census depends on it)."""
    p = Params(**TABLE)
    sol = solve(p, "peanut")
    prob = Problem(p)
    E, g = prob.energy_grad(sol.x)
    J = prob.jacobian(sol.x)
    lam = prob.multipliers(g, J)
    sm = shift_measure(sol.x, prob.o, g, J, lam, prob.lagrangian_hess(sol.x, lam))
    assert sm.value < SYM_TOL / 100 and not sm.broken  # measured 1e-11 (SYM_TOL comment)
    assert not sol.info["aliased"] and not sol.info["shift_kept"] and sol.stable


@pytest.mark.parametrize("alpha", [0.03, 1e-8])
def test_small_alpha_negative_eigenvalue_gets_an_escape(alpha):
    """min_eig −8.9e-7 at α = 0.03 was a 'minimum' with no escape: now the tolerance scales with
    ‖∇²L‖ and every negative eigenvalue beyond round-off gets an escape attempt."""
    sol = solve(Params(alpha=alpha, C=0.43), "polygon")
    assert sol.status == "converged" and sol.escapes >= 1
    if sol.stable:
        assert sol.min_eig >= -sol.info["eig_tol"]
        assert sol.info["marginal"] == (sol.min_eig < 0)  # honest label for a negative within tol


# -- 4. seeds valid for any m -----------------------------------------------------------------------
@pytest.mark.parametrize("m", [-3, -2, -1, 1, 2, 3])
def test_every_seed_satisfies_the_constraints(m):
    for conv in ("equations", "table"):
        p = Params(alpha=64, C=0.43, m=m, convention=conv)
        for name in SEED_NAMES:
            # the g_j are O(1) sums of Nx terms: 1e-13 is ~500 ulp
            assert np.max(np.abs(constraints(seed(name, p), p))) <= 1e-13, (m, name)


def test_m1_seeds_unchanged():
    """The census depends on the m = 1 seeds: the peanut/polygon curvature is still m + κ0 a cos kσ."""
    p = Params(alpha=64, C=0.43)
    for k, name in ((2, "peanut"), (3, "polygon")):
        x = seed(name, p)
        a = 0.9 * min(p.C, 1 - p.C)
        assert x[p.n_coef + k] == p.kappa0 * a and x[2 * p.n_coef + k] == a


@pytest.mark.parametrize("m", [2, -2])
def test_peanut_at_m2_converges(m):
    sol = solve(Params(alpha=64, C=0.43, m=m), "peanut")
    assert sol.status == "converged"
    assert np.max(np.abs(sol.result.residuals)) <= 1e-10


# -- 5. tolerances on valid input ------------------------------------------------------------------
def test_large_beta_converges():
    """β = 1e8: the KKT residual stalls at ~5e-8 by round-off; the relative tolerance accepts it."""
    sol = solve(Params(alpha=64, C=0.43, beta=1e8), "peanut")
    assert sol.status == "converged" and sol.stable and sol.info["N"] == 4
    # the same shape as at β = 20 to the metric's tiny share: E_metric → 0, E within 1e-3
    ref = solve(Params(alpha=64, C=0.43), "peanut")
    assert sol.E == pytest.approx(ref.E, rel=1e-3)


def test_large_kappa0_is_converged_or_honest():
    sol = solve(Params(alpha=64, C=0.43, kappa0=100), "peanut")
    assert sol.status in ("converged", "max_iter", "line_search_failed", "singular", "h_collapse")
    if sol.status == "converged":
        assert sol.result.kkt <= kkt_tol(1e-8, 1e6, sol.x)
    else:
        assert not sol.stable


# -- 1. nx default ---------------------------------------------------------------------------------
def test_nx_defaults_to_four_nmode():
    assert Params(nmode=64).nx == 256 and Params().nx == 128
    assert Params(nmode=32) == Params(nmode=32, nx=128)
    assert Params().to_dict() == Params(nx=128).to_dict()  # stores hash the explicit value
    assert Params(nmode=32, nx=66).dealiased is False and Params().dealiased


# -- 2. E_error against the true error -------------------------------------------------------------
@pytest.mark.parametrize("kw,start", [(TABLE, "peanut"), (dict(alpha=64, C=0.43), "peanut")])
def test_error_estimate_within_3x(kw, start):
    sol = solve(Params(nmode=16, **kw), start)
    # the truth: the same branch continued to N_mode 48 (its own error < 3e-8, measured)
    x, q = prolong(sol.x, sol.params, 48)
    ref = solve(q, x, max_escapes=0, estimate_error=False)
    true = abs(sol.E - ref.E) / abs(ref.E)
    assert true > 1e-4  # a case that matters
    assert true / 3 <= sol.info["E_error"] <= 3 * true
    # the estimate is reproducible from the state alone
    assert error_estimate(sol.x, sol.params, sol.E).E_error == pytest.approx(sol.info["E_error"], rel=1e-12)


# -- 3. the N_mode ladder --------------------------------------------------------------------------
def test_solve_auto_climbs_and_meets_rtol():
    p = Params(alpha=64, C=0.43)
    a = solve_auto(p, "peanut", rtol=1e-5, ladder=(16, 24, 32, 48))
    assert a.status == "converged" and a.E_error <= 1e-5
    assert [h[0] for h in a.history] == [16, 24, 32, 48][: len(a.history)] and len(a.history) >= 2
    x, q = prolong(a.solution.x, a.solution.params, 96)
    ref = solve(q, x, max_escapes=0, estimate_error=False)
    assert abs(a.solution.E - ref.E) / abs(ref.E) <= 3e-5  # rtol within the estimator's factor 3


def test_solve_auto_says_when_the_ladder_is_too_short():
    a = solve_auto(Params(alpha=64, C=0.43), "peanut", rtol=1e-12, ladder=(16,))
    assert a.status == "rtol_not_met" and a.nmode == 16 and a.E_error > 1e-12
