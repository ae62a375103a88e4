"""Gradient-flow dynamics (core/flow.py, `loopsweep flow`, the PDE_solution figure).

Every check compares against an independent fact: finite differences of the minimiser's
energy, the paper's literal force formulas, exact discrete conservation laws, linear
stability theory of 1-D Cahn–Hilliard, and `solve`'s minima.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from loopsweep.core import Params, energy_parts, solve
from loopsweep.core import constraints as cons
from loopsweep.core.energy import d2W, energy_grad
from loopsweep.core.flow import (
    ENERGY_SLACK,
    FlowSettings,
    Mobility,
    energy_forces,
    paper_velocities,
    rhs,
    run_flow,
    start_state,
)
from loopsweep.core.seeds import uniform_h

LEFT = Params(alpha=64, C=0.43)  # the paper's left panel (β = 20, ε = 0.05, κ0 = 3, m = 1)


def smooth_state(p: Params, seed: int = 1, amp: float = 0.02, modes: int = 6, closed: bool = True) -> np.ndarray:
    """A non-stationary state: the cosine 2-domain seed plus random modes ≤ ``modes`` in all
    three fields.  ``closed``: projected back onto g = 0 (which adds tiny, ~1e-7, high modes);
    otherwise strictly band-limited (modes ≤ 6), so every product is resolved."""
    rng = np.random.default_rng(seed)
    x = start_state(p, "peanut", profile="cosine")
    nc, N = p.n_coef, p.nmode
    for b in range(3):
        x[b * nc + 1 : b * nc + 1 + modes] += amp * rng.standard_normal(modes)
        x[b * nc + N + 1 : b * nc + N + 1 + modes] += amp * rng.standard_normal(modes)
    return start_state(p, x) if closed else x


def random_velocity(mob: Mobility, rng, modes: int = 8):
    sig = np.arange(mob.d.mg) * mob.d.wm

    def field():
        return sum(rng.standard_normal() * np.cos(j * sig + rng.uniform(0, 2 * np.pi)) for j in range(modes))

    return field(), field(), field()


from clirun import run as run_cli  # noqa: E402


# -- the forces are minus the variational derivative of the minimiser's energy ---------------------
@pytest.mark.parametrize("convention", ["equations", "table"])
def test_forces_are_the_variational_derivative_of_the_discrete_energy(convention):
    """δE along a random deformation δx = (ξ, η) and a random flux J, by central finite
    differences of ``energy_parts`` (the minimiser's function), equals
    ∫(F_t ξ + F_n η) ds + ∫ μ δc ds with the forces of ``energy_forces``."""
    p = LEFT.with_(convention=convention)
    x = smooth_state(p)
    fs = FlowSettings()
    mob = Mobility(x, p, fs)
    F = energy_forces(x, p, fs)
    rng = np.random.default_rng(7)
    xi, eta, J = random_velocity(mob, rng)
    dx = mob.rate((xi, eta, J))  # δh = h(∂sξ − κη), δκ = (∂s² + κ²)η + κ_s ξ, δc = −c(∂sξ − κη) − ∂sJ
    w, h = F["w"], F["h"]
    # ∫ μ δc_diff ds with δc_diff = −∂s J  ->  Σ w h μ (−h⁻¹ ∂σJ) = Σ w (∂σμ) J
    predicted = np.sum(w * h * (F["F_t"] * xi + F["F_n"] * eta)) + np.sum(w * F["dmu"] * J)

    def fd(s):  # fourth-order central difference: error ~ s⁴ |E⁽⁵⁾| / 30
        e = [energy_parts(x + j * s * dx, p)["E"] for j in (-2, -1, 1, 2)]
        return (e[0] - 8 * e[1] + 8 * e[2] - e[3]) / (12 * s)

    e3, e4 = abs(fd(2e-4) - predicted), abs(fd(1e-4) - predicted)
    # the error must fall ~16× when s halves (it would level off at the mismatch if the forces
    # were off); at s = 1e-4 the truncation is ~4e-10 relative (δx carries ∂σ²η, so it is
    # large), round-off ~1e-16·E/s ≈ 1e-11
    assert e4 <= 1e-8 * abs(predicted)
    assert e4 <= 0.15 * e3 or e4 <= 1e-10 * abs(predicted)
    # the flow's velocities are exactly minus these forces (v_n unfiltered, J = −M ∂sμ)
    _, grad = energy_grad(x, p)
    vt, vn, flux = mob.velocities(grad)
    scale = np.max(np.abs(F["F_n"]))
    assert np.max(np.abs(vt + F["F_t"])) <= 1e-11 * scale  # two evaluation orders of the same sums
    assert np.max(np.abs(vn + F["F_n"])) <= 1e-11 * scale
    assert np.max(np.abs(flux + fs.M * F["dmu"] / h)) <= 1e-11 * scale


@pytest.mark.parametrize("convention", ["equations", "table"])
def test_forces_are_the_papers_formulas(convention):
    """The adjoint-form forces equal the paper's literal v_t, v_n (eq. vt_vn with P_stress,
    ½ -> f_b, β/2 -> f_m) evaluated pseudo-spectrally on a 4× finer grid."""
    p = LEFT.with_(convention=convention)
    x = smooth_state(p, closed=False)
    F = energy_forces(x, p)
    ref = paper_velocities(x, p, m=4 * F["sigma"].size)
    sub = slice(None, None, 4)  # fine grid points that coincide with the velocity grid
    for mine, theirs in ((-F["F_t"], ref["v_t"][sub]), (-F["F_n"], ref["v_n"][sub]), (F["mu"], ref["mu"][sub])):
        # differences come only from truncating the products' spectra (the adjoint form
        # projects E_h, E_κ, E_c onto N_mode modes); for fields of degree ≤ 6 the products'
        # tails beyond mode 32 are ≲1e-10 of the field (measured 2e-10)
        assert np.max(np.abs(mine - theirs)) <= 1e-8 * np.max(np.abs(theirs))


def test_chain_rule_dissipation_and_exact_invariants():
    """dE/dt = ∇E·ẋ = −(dissipation) < 0; J ẋ = 0; and the kinematics conserve turning and
    mass exactly for *any* velocity (App. D.2: Σ w ∂σ(·) = 0 on the grid)."""
    p = LEFT
    x = smooth_state(p, seed=3)
    fs = FlowSettings()
    r = rhs(x, p, fs)
    assert r.dissipation > 1e-3  # a genuinely moving state
    # ∇E·ẋ and the quadratic form are different sums of O(|∇E||ẋ|) terms: round-off ~1e-13
    assert abs(r.dEdt + r.dissipation) <= 1e-10 * r.dissipation
    J = cons.jacobian(x, p)
    assert np.max(np.abs(J @ r.xdot)) <= 1e-12 * np.max(np.abs(r.xdot))
    mob = Mobility(x, p, fs)
    JK = J @ mob.K
    size = np.max(np.abs(J)) * np.max(np.abs(mob.K))
    assert np.max(np.abs(JK[0])) <= 1e-14 * size  # turning: exact (round-off only)
    assert np.max(np.abs(JK[1])) <= 1e-14 * size  # mass: exact
    # closure is conserved only up to truncation: small but not round-off (this is what the
    # multipliers remove), so the flow does not rely on it
    assert 1e-14 * size < np.max(np.abs(JK[2:])) <= 1e-3 * size


def test_filters_keep_the_structure():
    """With the v_n filter the dissipation stays a sum of squares (dE/dt = −diss ≤ 0); the
    stress filter is not variational and shows up as a small mismatch, never as a NaN."""
    p = LEFT
    x = smooth_state(p, seed=4)
    r0 = rhs(x, p, FlowSettings())
    r1 = rhs(x, p, FlowSettings(filter_vn=36.0))
    assert abs(r1.dEdt + r1.dissipation) <= 1e-10 * r1.dissipation
    assert 0 < r1.dissipation < r0.dissipation  # the filter only removes mobility
    r2 = rhs(x, p, FlowSettings(filter_P=36.0))
    assert np.all(np.isfinite(r2.xdot))
    assert r2.dEdt < 0


# -- the paper's left panel: acorn -> peanut, ending on solve's minimum -----------------------------
@pytest.fixture(scope="module")
def left_run():
    x0 = start_state(LEFT, "acorn", perturb=0.01, rng_seed=0)
    return run_flow(LEFT, x0, FlowSettings(t_end=20.0))


@pytest.fixture(scope="module")
def peanut():
    sol = solve(LEFT, "peanut")
    assert sol.stable and sol.info["N"] == 4
    return sol


def test_left_panel_ends_on_the_peanut_minimum(left_run, peanut):
    s = left_run.series
    assert left_run.stop == "stationary"
    assert s["N"][0] == 2 and s["N"][-1] == 4
    assert [(e["N_from"], e["N_to"], e["kind"]) for e in left_run.events] == [(2, 4, "creation")]
    # the issue asks for 1e-4; flow and minimiser share the discrete energy and constraints,
    # so the fixed point is the same KKT point and they agree to the stationarity tolerance
    assert s["E"][-1] == pytest.approx(peanut.E, rel=1e-9)
    e_flow, e_min = energy_parts(left_run.x, LEFT), peanut.result.energies
    for k in ("E_bend", "E_well", "E_interface", "E_metric"):
        assert e_flow[k] == pytest.approx(e_min[k], rel=1e-6, abs=1e-12)  # parts: shape agrees too


def test_energy_never_rises_and_invariants_hold(left_run):
    s = left_run.series
    dE = np.diff(s["E"])
    assert np.all(dE <= ENERGY_SLACK * (1 + np.abs(s["E"][:-1])))  # round-off only
    assert left_run.stats["rejected_energy"] == 0  # ... and never because a step was rejected for it
    assert np.all(s["dEdt"] <= 0)  # chain rule at every recorded state
    assert np.all(np.abs(s["dEdt"] + s["dissipation"]) <= 1e-9 * s["dissipation"] + 1e-12)
    for col in ("res_turning", "res_mass", "res_closure"):  # the bound; the paper has 1e-4
        assert np.max(s[col]) <= 1e-6
    assert np.min(s["h_min"]) > 0.5


def test_fixed_step_decreases_energy_without_the_controller():
    """With a fixed step and the energy check off, E still decreases at every step: the
    implicit step itself is dissipative, not the step-size controller."""
    x0 = start_state(LEFT, "acorn", perturb=0.01, rng_seed=0)
    res = run_flow(LEFT, x0, FlowSettings(t_end=0.3, dt=1e-3, energy_check=False, snapshots=0))
    s = res.series
    assert res.stop == "t_end" and s["t"][-1] == pytest.approx(0.3)
    assert np.all(np.diff(s["E"]) <= ENERGY_SLACK * (1 + np.abs(s["E"][:-1])))
    assert np.max(s["res_closure"]) <= 1e-6


def test_a_minimiser_from_solve_stays_put(peanut):
    x = peanut.x
    res = run_flow(LEFT, x, FlowSettings(t_end=10.0, snapshots=0))
    # at solve's KKT point (residual ≤ 1e-8) the flow's stationarity test fires at once
    assert res.stop == "stationary" and res.stats["steps"] <= 10
    drift = np.max(np.abs(res.x - x))
    assert drift <= 1e-7  # velocity ~ mobility·KKT residual ≈ 1e-8, over the few steps taken
    assert res.series["E"][-1] == pytest.approx(peanut.E, rel=1e-12)


def test_a_perturbed_minimiser_relaxes_back(peanut):
    x0 = start_state(LEFT, peanut.x, perturb=2e-3, rng_seed=5)
    E0 = energy_parts(x0, LEFT)["E"]
    assert E0 > peanut.E + 1e-4  # the perturbation really moved it
    res = run_flow(LEFT, x0, FlowSettings(t_end=50.0, snapshots=0))
    assert res.stop == "stationary" and res.series["N"][-1] == 4
    assert res.series["E"][-1] == pytest.approx(peanut.E, rel=1e-9)


# -- 1-D Cahn–Hilliard limit: linear growth rates ---------------------------------------------------
def test_cahn_hilliard_linear_growth_rates():
    """κ0 = 0 decouples c from bending and large β freezes h, so small c modes on the
    uniform state grow like 1-D Cahn–Hilliard: ω(k) = −M q² α (W''(c0) + ε² q²), q = k/h0."""
    p = Params(alpha=16, beta=1e5, eps=0.1, kappa0=0.0, C=0.5, nmode=16, nx=64)
    M = 0.7
    h0 = uniform_h(p)
    c0 = p.C / h0
    nc, N = p.n_coef, p.nmode
    x = np.zeros(3 * nc)
    x[0], x[nc], x[2 * nc] = h0, p.m / h0, c0
    ks = np.arange(1, 7)
    phase = np.random.default_rng(0).uniform(0, 2 * np.pi, ks.size)
    # small enough that the cubic term (W'''' = 6) acting through the grown k = 3, 4 modes
    # shifts even the near-neutral k = 5 rate by only ~5e-7 (it scales like a²; measured 5e-5
    # at a = 1e-5); W'''(c0) ≈ 0 at c0 ≈ ½ removes the quadratic coupling
    a = 1e-6
    x[2 * nc + ks] = a * np.cos(phase)
    x[2 * nc + N + ks] = a * np.sin(phase)
    # tol is absolute on O(1) fields: 1e-13 resolves the 1e-6 modes to ~1e-7 per step
    res = run_flow(p, x, FlowSettings(M=M, t_end=0.2, tol=1e-13, snapshots=20, snap_t0=1e-3))
    T = np.array([s[1] for s in res.snapshots])
    X = np.array([s[2] for s in res.snapshots])
    amp = np.hypot(X[:, 2 * nc + ks], X[:, 2 * nc + N + ks])
    q = ks / h0
    theory = -M * q**2 * p.alpha * (d2W(c0) + p.eps**2 * q**2)
    i1 = int(np.argmin(np.abs(T - 0.02)))  # after the fast (rate ~βk²) stretch transient
    measured = []
    for j, th in enumerate(theory):
        # a decaying mode is followed only while it is ≥ e⁻³ of its start (≥ 5e-8, far above
        # the step tolerance 1e-12 that bounds its absolute error)
        i2 = len(T) - 1 if th > -1 else int(np.searchsorted(T, T[i1] + 3.0 / -th))
        i2 = min(i2, len(T) - 1)
        measured.append(np.log(amp[i2, j] / amp[i1, j]) / (T[i2] - T[i1]))
    assert theory[0] > 0 and theory[-1] < 0  # growing and decaying modes are both tested
    # residual coupling through h is O(α c0² |W''|/β) ≈ 1e-5 relative (measured 1e-5; the
    # decaying k = 6 3e-5); k = 5 is nearly neutral (ω ≈ 3.5e-4), so it gets an absolute bound
    for k, th, me in zip(ks, theory, measured, strict=True):
        assert abs(me - th) <= 1e-4 * abs(th) + 2e-6, (k, th, me)


# -- the command line, the flow file, the figure ----------------------------------------------------
def test_cli_flow_file_and_figure(tmp_path):
    out = tmp_path / "f.parquet"
    code, stdout, err = run_cli(
        [
            "flow",
            "--alpha",
            "64",
            "--C",
            "0.43",
            "--nmode",
            "12",
            "--nx",
            "48",
            "--seed",
            "acorn",
            "--perturb",
            "0.01",
            "--t-end",
            "0.05",
            "-o",
            str(out),
            "-q",
        ]
    )
    assert code == 0, err
    assert "t: 0 -> 0.05 (t_end)" in stdout
    from loopsweep.sweep.io.flowfile import read_flow

    df, meta = read_flow(str(out))
    assert meta["format"] == "loopsweep-flow" and meta["version"] == 1
    assert meta["params"]["alpha"] == 64 and meta["flow"]["M"] == 1.0 and "events" in meta
    assert {
        "t",
        "E",
        "E_bend",
        "E_well",
        "E_interface",
        "E_metric",
        "dEdt",
        "N",
        "res_turning",
        "res_mass",
        "res_closure",
        "h_min",
        "dt",
    } <= set(df.columns)
    p = Params.from_dict(meta["params"])
    snaps = df[df["snapshot"]]
    assert len(snaps) >= 3 and snaps["t"].iloc[0] == 0 and snaps["t"].iloc[-1] == pytest.approx(0.05)
    for _, r in snaps.iterrows():  # the stored coefficients are the states the energies belong to
        x = np.concatenate([np.asarray(r[c], float) for c in ("coef_h", "coef_k", "coef_c")])
        assert energy_parts(x, p)["E"] == pytest.approx(r["E"], rel=1e-13)
    from loopsweep.api import plot_flow

    paths = plot_flow(str(out), str(tmp_path / "figs"))
    assert len(paths) == 1 and paths[0].endswith("-pde_solution.png")  # '-' as in a store's figure names
    with open(paths[0], "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_cli_flow_with_a_reaction_records_it_and_stops_on_the_driven_criterion(tmp_path):
    """--react k reaches the flow (tests/test_dynamics.py's arrested six-domain state, seconds at
    N_mode 16) and is recorded in the file; a negative rate is one line, exit 2."""
    from loopsweep.sweep.io.flowfile import read_flow

    out = tmp_path / "r.parquet"
    args = ["flow", "--alpha", "64", "--C", "0.5", "--eps", "0.1", "--nmode", "16", "--seed", "uniform"]
    args += ["--perturb", "0.01", "--t-end", "30", "-q"]
    code, stdout, err = run_cli([*args, "--react", "30", "-o", str(out)])
    assert code == 0, err
    assert "react=30 (no energy decreased)" in stdout and "(stationary)" in stdout
    df, meta = read_flow(str(out))
    assert meta["flow"]["react"] == 30.0 and meta["stop"] == "stationary"
    assert df["rate"].iloc[-1] <= meta["flow"]["stat_vel"] and df["N"].iloc[-1] >= 4
    # stationary although the velocities balancing the reaction do not vanish: the reaction ran
    assert df["vel"].iloc[-1] > 1e-4
    code, stdout, err = run_cli([*args, "--react", "-1", "-o", str(tmp_path / "bad.parquet")])
    assert code == 2 and stdout == "" and "react must be >= 0" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad.parquet").exists()


def test_cli_flow_from_a_saved_state_and_a_results_file(tmp_path):
    st = tmp_path / "s.json"
    code, _, err = run_cli(
        [
            "solve",
            "--alpha",
            "64",
            "--C",
            "0.43",
            "--nmode",
            "12",
            "--nx",
            "48",
            "--seed",
            "peanut",
            "--save",
            str(st),
            "--json",
        ]
    )
    assert code == 0, err
    code, stdout, err = run_cli(["flow", "--state", str(st), "--t-end", "1", "-o", str(tmp_path / "a.parquet"), "-q"])
    assert code == 0, err
    assert "(stationary)" in stdout and "N: 4 -> 4" in stdout  # a minimum stays put
    # a one-branch results file with the store's schema, written by the store itself
    import pyarrow as pa
    import pyarrow.parquet as pq

    from loopsweep.sweep.io.statefile import read_states
    from loopsweep.sweep.io.store import BRANCH_SCHEMA, FORMAT, META_KEY, VERSION

    s = read_states(str(st))[0]
    p, x = s["params"], s["x"]
    nc = p.n_coef
    row = {f.name: None for f in BRANCH_SCHEMA}
    row.update(
        p.to_dict(),
        # the columns a loopsweep run never leaves null (the reader refuses a row without them)
        point_id="p0",
        i=0,
        j=0,
        x_value=p.alpha,
        y_value=p.C,
        branch_uid="b0",
        is_ground_state=True,
        stable=True,
        self_intersect=False,
        under_resolved=False,
        aliased=False,
        marginal=False,
        iterations=0,
        escapes=0,
        wall_s=0.0,
        status="converged",
        found_by="seed:peanut",
        **{"pass": 0},
        branch=0,
        N=4,
        E=s["summary"]["E"],
        coef_h=list(x[:nc]),
        coef_k=list(x[nc : 2 * nc]),
        coef_c=list(x[2 * nc :]),
    )
    table = pa.Table.from_pylist([row], schema=BRANCH_SCHEMA)
    table = table.replace_schema_metadata({META_KEY: json.dumps({"format": FORMAT, "version": VERSION}).encode()})
    res = tmp_path / "r.parquet"
    pq.write_table(table, res)
    code, stdout, err = run_cli(
        [
            "flow",
            "--from",
            str(res),
            "--at",
            "alpha=64,C=0.43",
            "--branch",
            "4",
            "--t-end",
            "1",
            "-o",
            str(tmp_path / "b.parquet"),
            "-q",
        ]
    )
    assert code == 0, err
    assert "branch 0 (N=4)" in stdout and "N: 4 -> 4" in stdout
    code, _, err = run_cli(
        ["flow", "--from", str(res), "--at", "alpha=65", "--branch-index", "0", "-o", str(tmp_path / "c.parquet")]
    )
    assert code == 2 and "alpha=65 is not a grid value" in err
    # the same --at rule as `show`: to the digits written and within 1 % (0.43 is 7 % off 0.4)
    code, _, err = run_cli(
        ["flow", "--from", str(res), "--at", "alpha=64,C=0.4", "--branch", "4", "-o", str(tmp_path / "c.parquet")]
    )
    assert code == 2 and err.count("\n") == 1 and "C=0.4 is not a grid value" in err
    assert not (tmp_path / "c.parquet").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--dt", "0"], "--dt must be a positive number"),
        (["--dt", "-1e-3"], "--dt must be a positive number"),
        (["--t-end", "0"], "--t-end must be a positive number"),
        (["--t-end", "-2"], "--t-end must be a positive number"),
    ],
)
def test_bad_numbers_exit_2(tmp_path, args, message):
    code, out, err = run_cli(
        ["flow", "--alpha", "64", "--C", "0.43", "--seed", "acorn", "-o", str(tmp_path / "x.parquet")] + args
    )
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err
    assert not (tmp_path / "x.parquet").exists()


def test_a_state_file_of_another_kind_exits_2(tmp_path):
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "loopsweep-results", "version": 1}))
    code, out, err = run_cli(["flow", "--state", str(other), "-o", str(tmp_path / "x.parquet")])
    assert code == 2 and err.count("\n") == 1 and "not a loopsweep state file" in err
    # a flow file is not a state file, nor a results file
    flow_file = tmp_path / "f.parquet"
    code, _, err = run_cli(
        [
            "flow",
            "--alpha",
            "64",
            "--C",
            "0.43",
            "--nmode",
            "8",
            "--nx",
            "32",
            "--seed",
            "circle",
            "--t-end",
            "1e-3",
            "-o",
            str(flow_file),
            "-q",
        ]
    )
    assert code == 0, err
    code, _, err = run_cli(["flow", "--state", str(flow_file)])
    assert code == 2 and err.count("\n") == 1 and "not a loopsweep state file" in err
    code, _, err = run_cli(["flow", "--from", str(flow_file), "--at", "alpha=64", "--branch-index", "0"])
    assert code == 2 and err.count("\n") == 1 and "not a results file" in err
    code, _, err = run_cli(["flow", "--alpha", "64", "--C", "0.43"])
    assert code == 2 and "give exactly one start" in err


# -- the output file: never replaced silently, never a results store or a foreign file --------------
QUICK = [
    "flow",
    "--alpha",
    "64",
    "--C",
    "0.43",
    "--nmode",
    "8",
    "--nx",
    "32",
    "--seed",
    "circle",
    "--t-end",
    "1e-3",
    "-q",
]


def _results_store(path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from loopsweep.sweep.io.store import BRANCH_SCHEMA, FORMAT, META_KEY, VERSION

    t = pa.Table.from_pylist([], schema=BRANCH_SCHEMA)
    pq.write_table(
        t.replace_schema_metadata({META_KEY: json.dumps({"format": FORMAT, "version": VERSION}).encode()}), path
    )


def _no_integration(monkeypatch):
    import loopsweep.core.flow as cf

    def boom(*a, **k):
        raise AssertionError("integrated although the output was refused")

    monkeypatch.setattr(cf, "run_flow", boom)


def test_an_existing_output_is_replaced_only_with_force_and_only_if_a_flow_file(tmp_path, monkeypatch):
    import pandas as pd

    out = tmp_path / "f.parquet"
    code, _, err = run_cli(QUICK + ["-o", str(out)])
    assert code == 0, err
    first = out.read_bytes()
    store, text, foreign = tmp_path / "r.parquet", tmp_path / "notes.txt", tmp_path / "other.parquet"
    _results_store(store)
    text.write_text("precious\n")
    pd.DataFrame({"a": [1]}).to_parquet(foreign)
    kept = {p: p.read_bytes() for p in (store, text, foreign)}
    with monkeypatch.context() as m:
        _no_integration(m)  # every refusal comes before the integration
        code, stdout, err = run_cli(QUICK + ["-o", str(out)])
        assert code == 2 and stdout == "" and err.count("\n") == 1
        assert "exists (a loopsweep flow file); give --force" in err
        for path, what in (
            (store, "a loopsweep results store"),
            (text, "not a loopsweep flow file"),
            (foreign, "a Parquet file that is not a loopsweep flow file"),
        ):
            for extra in ([], ["--force"]):
                code, stdout, err = run_cli(QUICK + ["-o", str(path)] + extra)
                assert code == 2 and stdout == "" and err.count("\n") == 1, err
                assert f"exists and is {what}; refusing to replace it" in err
        code, _, err = run_cli(QUICK + ["-o", str(tmp_path / "nothere" / "f.parquet")])
        assert code == 2 and err.count("\n") == 1 and f"the folder {tmp_path / 'nothere'} does not exist" in err
    assert out.read_bytes() == first and {p: p.read_bytes() for p in kept} == kept
    assert not (tmp_path / "nothere").exists()
    code, stdout, err = run_cli(QUICK[:-3] + ["--t-end", "2e-3", "-q", "-o", str(out), "--force"])
    assert code == 0, err
    from loopsweep.sweep.io.flowfile import read_flow

    _, meta = read_flow(str(out))
    assert meta["flow"]["t_end"] == 2e-3  # replaced
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


def test_the_flow_file_is_written_by_the_shared_atomic_writer(tmp_path, monkeypatch):
    import loopsweep.sweep.io.atomic as atomic
    from loopsweep.sweep.io.store import versions

    calls = []
    real = atomic.write_table
    monkeypatch.setattr(atomic, "write_table", lambda path, table: calls.append(str(path)) or real(path, table))
    out = tmp_path / "f.parquet"
    code, _, err = run_cli(QUICK + ["-o", str(out)])
    assert code == 0, err
    assert calls == [str(out)]
    from loopsweep.sweep.io.flowfile import read_flow

    assert read_flow(str(out))[1]["versions"] == versions()


def test_a_file_that_appears_during_the_run_is_not_replaced(tmp_path, monkeypatch):
    """The output is checked again after integrating: a results store written there in the
    meantime is kept, and the flow goes to a fresh file beside it (nothing is lost)."""
    import loopsweep.core.flow as cf
    from loopsweep.sweep.io.flowfile import read_flow

    out = tmp_path / "f.parquet"
    real = cf.run_flow

    def run_and_collide(*a, **k):
        res = real(*a, **k)
        _results_store(out)
        return res

    monkeypatch.setattr(cf, "run_flow", run_and_collide)
    code, stdout, err = run_cli(QUICK + ["-o", str(out), "--force"])
    assert code == 1 and err.count("\n") == 1, err
    assert "exists and is a loopsweep results store" in err and "the flow was saved to" in err
    rescue = err.strip().rsplit("saved to ", 1)[1].split(" instead")[0]
    assert f"wrote {rescue} " in stdout
    assert read_flow(rescue)[1]["format"] == "loopsweep-flow"
    from loopsweep.sweep.io.store import read_meta

    assert read_meta(out)["format"] == "loopsweep-results"


def test_a_failed_write_saves_the_flow_elsewhere(tmp_path, monkeypatch):
    import loopsweep.sweep.io.atomic as atomic
    from loopsweep.sweep.io.flowfile import read_flow

    out = tmp_path / "f.parquet"
    real = atomic.write_table

    def failing(path, table):
        if str(path) == str(out):
            raise OSError(28, "No space left on device")
        return real(path, table)

    monkeypatch.setattr(atomic, "write_table", failing)
    code, stdout, err = run_cli(QUICK + ["-o", str(out)])
    assert code == 1 and err.count("\n") == 1, err
    assert f"cannot write {out} (No space left on device); the flow was saved to" in err
    rescue = err.strip().rsplit("saved to ", 1)[1].split(" instead")[0]
    assert read_flow(rescue)[1]["format"] == "loopsweep-flow" and not out.exists()
