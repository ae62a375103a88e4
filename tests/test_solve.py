"""Minimiser outcomes against independent facts: the paper's Table 1, sharp-interface
theory, a circle's analytic energy, N_mode convergence, constraint invariants, the
stability certificate, the closure comparison and the issue's hard cases."""

import json
import math

import numpy as np
import pytest

from loopsweep.core import SEED_NAMES, SEED_REGISTRY, SOLVER_REGISTRY, SOLVERS, Params, solve
from loopsweep.core.energy import W
from loopsweep.core.geometry import count_interfaces, fine_fields
from loopsweep.core.newton import project
from loopsweep.core.problem import Problem
from loopsweep.core.result import STATUS_MESSAGES, Status
from loopsweep.core.seeds import PROFILES, START_SEEDS, seed, sharp_state, start_state, uniform_energy, uniform_h
from loopsweep.core.sqp import CONSTANTS

TABLE_POINT = dict(alpha=1024, beta=20, eps=0.05, kappa0=3, C=0.43, m=1)


def independent_min_eig(sol) -> float:
    """Smallest eigenvalue of the reduced Lagrangian Hessian built independently of the
    certificate: the Hessian by central differences of ∇E − Jᵀλ, the null space of
    [J; shift generator] by SVD (the certificate uses the analytic Hessian and Householder
    reflections).  Agreement checks both; a wrong sign would flag a saddle called minimum.
    Where the discrete problem breaks the shift symmetry the certificate keeps the shift
    direction (info["shift_kept"]), and so does this check (null space of J alone)."""
    from loopsweep.core.stability import shift_generator

    prob = Problem(sol.params)
    x = sol.x
    E, g = prob.energy_grad(x)
    J = prob.jacobian(x)
    lam = prob.multipliers(g, J)
    h = 1e-6
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        gp = prob.energy_grad(x + e)[1] - prob.jacobian(x + e).T @ lam
        gm = prob.energy_grad(x - e)[1] - prob.jacobian(x - e).T @ lam
        cols.append((gp - gm) / (2 * h))
    H = np.array(cols).T
    H = 0.5 * (H + H.T)
    A = J
    t = shift_generator(x, prob)
    if np.linalg.norm(t) > 1e-8 and not sol.info.get("shift_kept", False):
        A = np.vstack([J, t])
    _, sv, Vt = np.linalg.svd(A)
    Z = Vt[A.shape[0] :].T
    return float(np.linalg.eigvalsh(Z.T @ H @ Z)[0])


def assert_certificate_agrees(sol):
    """FD error in the eigenvalues is ~1e-6 of the Hessian scale (≤ 1e3 here), so allow
    1e-3 absolute; a sign disagreement beyond that is a real failure."""
    lam = independent_min_eig(sol)
    assert abs(lam - sol.min_eig) <= 1e-3 + 1e-3 * abs(sol.min_eig), (lam, sol.min_eig)
    if sol.stable:
        assert lam >= -1e-3
    else:
        assert lam < 0


# Paper Table 1 (rounded to two digits by the paper).
TABLE1 = {
    0: dict(E=4.1e1, E_bend=1.2e0, E_well=1.8e0, E_interface=0.0, E_metric=3.8e1),
    2: dict(E=2.3e1, E_bend=1.0e1, E_well=6.6e0, E_interface=5.8e0, E_metric=2.6e-2),
    4: dict(E=2.5e1, E_bend=5.2e-1, E_well=1.2e1, E_interface=1.2e1, E_metric=5.4e-4),
    6: dict(E=3.7e1, E_bend=5.2e-1, E_well=1.8e1, E_interface=1.8e1, E_metric=5.4e-4),
}
# the minimiser seed aiming at each interface count N = 2·domains (circle, acorn, peanut, polygon)
SEED_FOR = {2 * d.domains: name for name, d in SEED_REGISTRY.items() if d.minimiser}


@pytest.fixture(scope="module")
def table_solutions():
    p = Params(**TABLE_POINT, nmode=64, nx=256, convention="table")
    out = {N: solve(p, SEED_FOR[N]) for N in (0, 2, 4)}
    # The cosine N = 6 seed converges to a mirror-symmetric stationary point; keep it
    # (no saddle escape) to compare with the paper's N = 6 row — see test_table1 below.
    out[6] = solve(p, "polygon", max_escapes=0)
    return out


@pytest.mark.parametrize("N", [0, 2, 4, 6])
def test_table1(table_solutions, N):
    """Each of the 20 entries within 3 % (the `table` convention, N_mode = 64, Nx = 256).

    The N = 0 interface energy is 0 in the Table and ~1e-32 here (round-off).
    Measured deviations, all within 3 %: N=0 −1.3, −3.0 (1.1643 vs 1.2: the Table's rounding
    of 1.16; the uniform state is the exact 1-D optimum, test below), +0.6, −1.4 %;
    N=2 −1.0, +2.7, +0.1, +1.2, −1.1 %; N=4 −1.3, +1.4, +0.6, +0.6, +2.0 %;
    N=6 −0.7, +1.4, +0.6, +0.5, +1.9 %.
    The N = 6 row: the state the cosine seed converges to is a saddle (certified below,
    eigenvalue ≈ −1.6e-3); the Table's numbers match that stationary point.
    """
    sol = table_solutions[N]
    assert sol.status == "converged"
    assert sol.info["N"] == N
    e = sol.result.energies
    for key, ref in TABLE1[N].items():
        if ref == 0.0:
            assert abs(e[key]) < 1e-20
            continue
        assert abs(e[key] - ref) / ref <= 0.03, f"N={N} {key}: {e[key]:.4g} vs Table {ref:.2g}"


def test_table_saddle_and_minima_certified(table_solutions):
    for N in (0, 2, 4):
        assert table_solutions[N].stable and table_solutions[N].min_eig > 0
    s6 = table_solutions[6]
    assert not s6.stable
    # the measurement: ≈ −1.6e-3 at N_mode = 64; the sign is what matters and the
    # magnitude is checked to 20 % as an independent cross-check of the reduced Hessian
    assert s6.min_eig == pytest.approx(-1.6e-3, rel=0.2)


def test_saddle_direction_really_descends(table_solutions):
    """Independent of the eigen-solver: pushing the saddle along its negative mode and
    re-projecting lowers E; random feasible pushes of a certified minimum raise E."""
    from loopsweep.core.stability import certificate

    s6 = table_solutions[6]
    prob = Problem(s6.params)
    cert = certificate(prob, s6.x)
    E0 = prob.energy(s6.x)
    # second order: E(proj(x + s d)) − E0 ≈ ½ s² λ_min.  s = 1e-3 keeps the quartic term
    # (the saddle is mirror-symmetric, so E is even in s) below 5 % of the quadratic one,
    # and the predicted drop 8e-10 is 10^5 times the round-off of E ≈ 37.
    s = 1e-3
    xt, ok = project(prob, s6.x + s * cert.direction)
    assert ok
    assert prob.energy(xt) - E0 == pytest.approx(0.5 * s * s * cert.min_eig, rel=0.1)
    s4 = table_solutions[4]
    prob4 = Problem(s4.params)
    rng = np.random.default_rng(0)
    for _ in range(5):
        d = rng.normal(size=s4.x.size) / (1 + np.tile(np.arange(129) % 65, 3))
        xt, ok = project(prob4, s4.x + 1e-3 * d / np.linalg.norm(d))
        assert ok and prob4.energy(xt) > s4.E


def test_saddle_escape_never_labels_a_saddle_minimum():
    p = Params(**TABLE_POINT, nmode=32, nx=128, convention="table")
    sol = solve(p, "polygon")
    assert sol.status == "converged" and sol.stable
    assert sol.escapes >= 1  # the symmetric stationary point was left
    assert_certificate_agrees(sol)


@pytest.mark.parametrize("N", [4, 6])
def test_sharp_interface_tension(N):
    """E_well ≈ E_interface ≈ Nγ/2, γ = αε/(6√2), for N = 4, 6 at α = 1024, ε = 0.05.

    Finite ε and curvature shift the parts by O(ε) relative; 1 % covers it (the measured
    deviation is 0.2 %)."""
    p = Params(**TABLE_POINT, nmode=48, nx=192, convention="equations")
    sol = solve(p, SEED_FOR[N], max_escapes=0)
    assert sol.info["N"] == N
    gamma = p.alpha * p.eps / (6 * math.sqrt(2))
    e = sol.result.energies
    assert e["E_well"] == pytest.approx(N * gamma / 2, rel=0.01)
    assert e["E_interface"] == pytest.approx(N * gamma / 2, rel=0.01)


def test_sharp_interface_bending_floor():
    """N = 4 bending ≈ ½ L λ², λ = (2πm − κ0 C0)/L (paper eq. energy_sharp): 0.2642.

    The diffuse interfaces (ε = 0.05) add a little; 2 % covers it (measured 0.2 %)."""
    p = Params(**TABLE_POINT, nmode=48, nx=192, convention="equations")
    sol = solve(p, "peanut")
    L = 2 * math.pi
    lam = (2 * math.pi * p.m - p.kappa0 * 2 * math.pi * p.C) / L
    assert sol.info["N"] == 4
    assert sol.result.energies["E_bend"] == pytest.approx(0.5 * L * lam**2, rel=0.02)


@pytest.mark.parametrize("conv", ["equations", "table"])
def test_circle_analytic(conv):
    """A uniform circle: E = 2π[f_b(m−κ0C)²/h + f_m(h−1)² + αhW(C/h)] at the 1-D optimum,
    which must also be stationary for the full problem (zero-iteration convergence)."""
    # C = 0.1: c = C/h lies outside the spinodal, so the circle is a genuine minimum
    p = Params(alpha=7.0, C=0.1, nmode=16, nx=64, convention=conv)
    h = uniform_h(p)
    e = float(uniform_energy(h, p))
    sol = solve(p, "circle")
    assert sol.status == "converged" and sol.info["N"] == 0 and sol.stable
    assert sol.result.nit == 0  # the 1-D optimum is already a KKT point
    assert sol.E == pytest.approx(e, rel=1e-12)
    # and an independent check of the 1-D optimum: its derivative vanishes
    d = (uniform_energy(h * (1 + 1e-6), p) - uniform_energy(h * (1 - 1e-6), p)) / (2e-6 * h)
    assert abs(d) < 1e-6 * max(1.0, e)


def test_uniform_seed_at_spinodal_point():
    """At α = 1024, C = 0.43 (table) the best uniform state has h ≈ 0.45 (c = C/h ≈ 0.95,
    outside the spinodal), while the naive c ≡ C, h ≡ 1 is spinodal (W''(0.43) < 0)."""
    p = Params(**TABLE_POINT, nmode=32, nx=128, convention="table")
    h = uniform_h(p)
    assert h == pytest.approx(0.45, abs=0.01)

    def d2W_fd(c: float) -> float:
        # W'' by a central second difference of the model's W (not its coded d2W); the O(δ²)
        # error is ~1e-6 and round-off ~eps/δ² ~ 1e-8, while |W''| ≥ 0.2 at both points
        d = 1e-4
        return float((W(c + d) - 2 * W(c) + W(c - d)) / d**2)

    assert d2W_fd(p.C) < -0.1  # W''(0.43) = ½(1 − 6c + 6c²) = −0.235: spinodal
    assert d2W_fd(p.C / h) > 0.1  # c = C/h ≈ 0.95: outside the spinodal (W'' ≈ 0.37)
    sol = solve(p, "circle")
    assert sol.stable and sol.info["N"] == 0 and sol.info["h_min"] > 0


def test_constraint_residuals_at_convergence():
    p = Params(alpha=256, C=0.55, nmode=32, nx=128)
    for s in ("acorn", "peanut", "polygon"):
        sol = solve(p, s)
        assert sol.status == "converged"
        assert sol.result.max_residual <= 1e-10
        assert sol.result.kkt <= 1e-8


def test_energy_converges_geometrically_in_nmode():
    """E(N_mode) − E(48) shrinks geometrically (spectral accuracy) for a smooth N = 4 state.

    The peanut has the symmetry of cos 2σ and a mirror, so only modes 2, 6, 10, ... are
    present and the error drops in steps of 4 modes (measured: 1.0e-3, 9.7e-6, 7.7e-8,
    5e-10 at N_mode = 6, 10, 14, 18)."""
    base = dict(alpha=64, C=0.5, eps=0.15, kappa0=3)
    E = {n: solve(Params(**base, nmode=n, nx=4 * n), "peanut").E for n in (6, 10, 14, 18, 48)}
    err = [abs(E[n] - E[48]) for n in (6, 10, 14, 18)]
    assert err[0] > 1e-5
    # each +4 modes cuts the error by ≥ 20x (measured ~100x); algebraic convergence of
    # order k would give (n/(n+4))^k, under 10x for k ≤ 4 at these n
    for a, b in zip(err, err[1:], strict=False):
        assert b < a / 20 or b < 1e-12


def test_closure_comparison():
    """Paper Fig. closure_compare: α = 64, C = 0.5 — with closure the lowest minimum has N = 4,
    with turning + mass only it has N = 2 (holds in both conventions)."""
    for conv in ("table", "equations"):
        for closure, expect in ((True, 4), (False, 2)):
            p = Params(alpha=64, C=0.5, nmode=32, nx=128, convention=conv, closure=closure)
            sols = [solve(p, s) for s in ("circle", "acorn", "peanut", "polygon")]
            stable = [s for s in sols if s.stable]
            best = min(stable, key=lambda s: s.E)
            assert best.info["N"] == expect, (conv, closure, [(s.info["N"], s.E) for s in sols])
            if not closure:
                # without closure the curve does not close: the embedding's end misses its start
                from loopsweep.core.geometry import embedding

                X, Y = embedding(best.x, p)
                step = np.hypot(X[0] - X[-1], Y[0] - Y[-1])
                assert step > 1e-3


HARD = [
    ("eps=0.15", dict(alpha=64, C=0.5, eps=0.15)),
    ("kappa0=-3", dict(alpha=64, C=0.5, kappa0=-3)),
    ("C=0.05", dict(alpha=1, C=0.05)),
    ("C=0.95", dict(alpha=64, C=0.95)),
    ("alpha=1024,C=0.24", dict(alpha=1024, C=0.24)),
]


@pytest.mark.parametrize("name,kw", HARD, ids=[h[0] for h in HARD])
def test_hard_cases_are_clean(name, kw):
    """Every seed ends converged with h > 0, finite energy, residuals at round-off, and a
    certificate that agrees with an independent finite-difference reduced Hessian."""
    p = Params(**kw, nmode=16, nx=64)
    for s in ("circle", "acorn", "peanut", "polygon"):
        sol = solve(p, s)
        assert sol.status == "converged", (name, s, sol.result.message)
        assert sol.info["h_min"] > 0 and np.isfinite(sol.E)
        assert sol.result.max_residual <= 1e-10
        assert sol.info["N"] % 2 == 0
        assert_certificate_agrees(sol)


def test_diffuse_profile_count_is_stable():
    """ε = 0.15: the N count of the minimum does not depend on resolution or the
    hysteresis band (no flicker on a diffuse profile)."""
    counts = set()
    for n in (16, 32):
        p = Params(alpha=64, C=0.5, eps=0.15, nmode=n, nx=4 * n)
        sol = solve(p, "peanut")
        _, _, _, c = fine_fields(sol.x, p)
        counts |= {count_interfaces(c, band) for band in (0.0, 0.02, 0.05)}
    assert counts == {4}


def test_eps_002_under_resolution_flag():
    """ε = 0.02 at α = 1024, C = 0.24: N_mode = 32 under-resolves the interfaces (the tool
    says so); against N_mode = 96, the N_mode = 64 energy is within 3e-4 (measured 1.2e-4)
    while 32 is off by more than 0.5 % (measured 1.2 %).  Issue 23: the flag is also set by
    E_error > E_ERROR_TOL = 1e-4, so 64 modes, whose coefficient tail decays (tail ratio 0.0036
    < TAIL_TOL: the old flag was off) but whose true error is 1.2e-4, are flagged now; 96 are not."""
    from loopsweep.core.geometry import TAIL_TOL
    from loopsweep.core.solve import E_ERROR_TOL

    base = dict(alpha=1024, C=0.24, eps=0.02, convention="table")
    sols = {n: solve(Params(**base, nmode=n, nx=4 * n), "acorn") for n in (32, 64, 96)}
    assert sols[32].info["under_resolved"]
    assert sols[64].info["N"] == sols[96].info["N"]
    true64 = abs(sols[64].E - sols[96].E) / sols[96].E
    assert true64 < 3e-4
    # the flag follows the true error (the 96-mode energy, independent of E_error) across 1e-4
    assert sols[64].info["tail_ratio"] < TAIL_TOL  # the tail test alone does not fire
    assert sols[64].info["under_resolved"] == (true64 > E_ERROR_TOL)
    assert not sols[96].info["under_resolved"]
    assert abs(sols[32].E - sols[96].E) / sols[96].E > 5e-3


def test_trust_constr_reference_agrees():
    """The paper's method (trust-constr, exact Hessians) lands on the same minimum."""
    p = Params(alpha=64, C=0.5, nmode=12, nx=48)
    a = solve(p, "peanut", solver="newton")
    b = solve(p, "peanut", solver="trust-constr", tol=1e-8)
    assert b.status == "converged", b.result.message
    # KKT ≤ 1e-8 (newton) and ≤ 1e-7 (trust-constr): E errors are second order in the
    # KKT residual, so the energies agree far below 1e-9 relative
    assert a.E == pytest.approx(b.E, rel=1e-9)
    assert a.info["N"] == b.info["N"] == 4


def test_a_state_with_h_below_zero_is_never_converged():
    """The guard itself: whatever a solver claims, Result.finish re-evaluates the state and
    calls h ≤ 0 on the grid 'h_nonpositive' and a NaN state 'nan'."""
    from loopsweep.core.result import Result

    p = Params(**TABLE_POINT, nmode=8, nx=32, convention="table")
    prob = Problem(p)
    x = seed("peanut", p)
    x[1] = 1.5  # h = 1 + 1.5 cos σ dips to −0.5
    r = Result.finish(x, "converged", "claimed", 1, prob, 0.0)
    assert r.status == "h_nonpositive" and not r.success
    x2 = seed("peanut", p)
    x2[5] = np.nan
    assert Result.finish(x2, "converged", "claimed", 1, prob, 0.0).status == "nan"


def test_h_stays_positive_where_scipy_fails():
    """From the uniform-c start at a spinodal point (c ≡ C, h ≡ 1) Newton keeps h > 0 and
    converges to a certified minimum; every reference solver either reaches a state with
    h > 0 and finite E at KKT ≤ 10·tol, or reports a failure status."""
    p = Params(**TABLE_POINT, nmode=16, nx=64, convention="table")
    x0 = seed("peanut", p, amplitude=1e-3)  # nearly uniform, spinodal c ≈ 0.43
    a = solve(p, x0)
    assert a.status == "converged" and a.info["h_min"] > 0 and a.stable
    for solver in ("slsqp", "trust-constr"):
        b = solve(p, x0, solver=solver, certify=False)
        if b.status == "converged":
            assert b.info["h_min"] > 0 and np.isfinite(b.E) and b.result.kkt <= 1e-7
        else:
            assert not b.result.success


# -- every registered solver and seed on problems with known answers -------------------------------
@pytest.mark.parametrize("solver", SOLVERS)
def test_every_solver_finds_the_analytic_circle(solver):
    """From the flat state h ≡ 1, κ ≡ m, c ≡ C (not a KKT point: de/dh ≠ 0 there) every solver
    reaches the circle of the 1-D analytic optimum uniform_h (C = 0.1: c = C/h outside the
    spinodal, so the circle is the minimum; see test_circle_analytic).

    E is second order in the KKT residual: even SLSQP's 3e-7 moves E by ≲ 1e-13 relative
    (measured ≤ 1.2e-14 for all four), so rel 1e-9 leaves four decades and still catches a
    solver stopping on a wrong h (a 1e-4 change of h moves E by ~1e-8 relative).  SLSQP stops
    on its own ftol slightly above 10·tol in KKT; its status then says not_converged, which is
    the honest verdict and is accepted for the reference solvers only (KKT ≤ 1e-6)."""
    p = Params(alpha=7.0, C=0.1, nmode=8, nx=32)
    x0 = SEED_REGISTRY["uniform"].build(p, None)
    sol = solve(p, x0, solver=solver)
    if solver == "newton":
        assert sol.status == Status.CONVERGED
    else:
        assert SOLVER_REGISTRY[solver].reference
        assert sol.status in (Status.CONVERGED, Status.NOT_CONVERGED), sol.result.message
        assert sol.result.kkt <= 1e-6
    assert sol.E == pytest.approx(float(uniform_energy(uniform_h(p), p)), rel=1e-9)
    assert sol.info["N"] == 0 and sol.info["h_min"] > 0
    assert sol.result.max_residual <= 1e-10  # constraint residuals at round-off (O(1) sums)
    assert sol.status != Status.CONVERGED or sol.stable


@pytest.mark.parametrize("solver", SOLVERS)
def test_every_solver_holds_the_table1_peanut(table_solutions, solver):
    """Table 1, N = 4 (α = 1024, C = 0.43, 'table', N_mode = 64): every solver, started on the
    Newton minimum, accepts it — status converged by our own KKT test (≤ 10·tol), not only by
    the solver's — and stays there: the same energy to 1e-12 relative (a KKT point moves by
    O(KKT) at most, E by O(KKT²)) and the Table's rounded entries within the 3 % of
    test_table1.  (From a perturbed start the quasi-Newton references need hundreds of
    iterations at 387 unknowns, ~10 s each; their search is checked on the analytic circle
    above, trust-constr's also in test_trust_constr_reference_agrees.)"""
    ref = table_solutions[4]
    sol = solve(ref.params, ref.x, solver=solver, certify=False)
    assert sol.status == Status.CONVERGED, sol.result.message
    assert sol.info["N"] == 4
    assert sol.E == pytest.approx(ref.E, rel=1e-12)
    for key, tab in TABLE1[4].items():
        assert abs(sol.result.energies[key] - tab) / tab <= 0.03, (key, sol.result.energies[key], tab)


SEED_P = [Params(**TABLE_POINT, nmode=16, nx=64, convention="table"), Params(alpha=64, C=0.55, nmode=16, nx=64)]


@pytest.mark.parametrize("name", START_SEEDS)
@pytest.mark.parametrize("pi", range(len(SEED_P)))
def test_every_seed_keeps_its_promises(name, pi):
    """Every registered seed satisfies all four constraints as built (turning, mass and closure
    by construction: uniform c, the round curve, or symmetry), and has the number of c-domains
    its definition states, counted independently on the fine grid (N = 2·domains).

    The constraint values are O(1) sums of Nx = 64 terms: round-off is ~Nx·eps ≈ 1e-14
    (measured ≤ 2e-15); 1e-13 would still catch any construction error, all of which are
    O(amplitude) = O(0.1)."""
    p = SEED_P[pi]
    d = SEED_REGISTRY[name]
    x = d.build(p, None)
    assert np.max(np.abs(Problem(p).constraints(x))) <= 1e-13
    _, h, _, c = fine_fields(x, p)
    assert np.all(h > 0) and count_interfaces(c) == 2 * d.domains
    if d.domains:
        _, _, _, cs = fine_fields(sharp_state(p, d.domains), p)
        assert count_interfaces(cs) == 2 * d.domains


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("name", START_SEEDS)
def test_every_flow_start_is_on_the_constraints(name, profile):
    """start_state (the flow's starts, every seed and profile) returns a state with h > 0 and
    g = 0 to the projection's target ctol (1e-11, ~1e4 ulp of the O(1) constraint sums)."""
    p = SEED_P[1]
    x = start_state(p, name, perturb=0.01, profile=profile)
    assert np.max(np.abs(Problem(p).constraints(x))) <= CONSTANTS.ctol
    assert Problem(p).min_h(x) > 0


def test_registries_are_what_the_names_say():
    """The derived name tuples come from the registries, and a status is its plain string."""
    assert SEED_NAMES == tuple(n for n, d in SEED_REGISTRY.items() if d.minimiser)
    assert set(SEED_NAMES) < set(START_SEEDS) == set(SEED_REGISTRY)
    assert SOLVERS == tuple(SOLVER_REGISTRY) and SOLVERS[0] == "newton"
    assert set(STATUS_MESSAGES) == set(Status)
    with pytest.raises(ValueError, match="unknown solver"):
        solve(SEED_P[0], "circle", solver="nope")
    with pytest.raises(ValueError, match="unknown seed"):
        seed("uniform", SEED_P[0])  # a flow start only, not a minimiser seed


def test_status_is_stored_as_a_plain_string():
    """summary()['status'] is a plain str, and the enum member itself prints, formats and
    JSON-encodes exactly as its value (what the store and the CLI write)."""
    sol = solve(SEED_P[0], "circle")
    assert type(sol.summary()["status"]) is str and sol.summary()["status"] == "converged"
    st = sol.status
    assert isinstance(st, Status) and st == "converged"
    assert (str(st), f"{st}", json.dumps(st)) == ("converged", "converged", '"converged"')
