"""The dynamics sweep (sweep/dynamics.py, `loopsweep dynamics`) and the flow's reaction term.

Independent facts checked: at κ0 = 0 the field is decoupled from the shape, so the only minima
are the uniform circle (whose energy is a 1-D closed form, ``seeds.uniform_energy``) and the
one-domain state; a stationary end state lies within the Newton KKT point's basin radius; a
resumed run re-solves nothing; the reaction's linear growth rates are 1-D Cahn–Hilliard's
shifted by −k.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from clirun import run as run_cli

from loopsweep import api
from loopsweep.core import Params
from loopsweep.core import constraints as cons
from loopsweep.core.energy import d2W
from loopsweep.core.flow import FlowSettings, run_flow, start_state
from loopsweep.core.flow.mobility import rhs
from loopsweep.core.flow.stepper import _field_norm
from loopsweep.core.params import AXES
from loopsweep.core.seeds import uniform_energy, uniform_h
from loopsweep.core.spectral import ops
from loopsweep.errors import GridError
from loopsweep.sweep import dynamics as dyn
from loopsweep.sweep.executors import SerialExecutor

# κ0 = 0: c is decoupled from bending.  ε = 0.3 makes the fastest spinodal mode k = 1 on the
# circle (q_max = √(−W''/2)/ε ≈ 1.2), so the noisy start coarsens to one domain within t ≲ 20
# instead of the exponentially slow 1-D coarsening of several domains at small ε.
DECOUPLED = {"alpha": [16, 64], "C": [0.2, 0.5], "kappa0": 0.0, "eps": 0.3, "nmode": 16}
STARTS = "noisy:2,acorn"


@pytest.fixture(scope="module")
def decoupled(tmp_path_factory):
    d = tmp_path_factory.mktemp("dyn")
    g = api.Grid("alpha", "C", **DECOUPLED)
    census = d / "census.parquet"
    api.run_store(g, census)
    out = d / "dyn.parquet"
    settings = dyn.check_settings({})
    summ = dyn.run(g.spec, out, dyn.parse_starts(STARTS), settings, census)
    df, meta = dyn.read_dynamics(out)
    return g, census, out, settings, summ, df, meta


def test_the_command_names_every_axis():
    from loopsweep.cli.dynamics_cmd import AXES as CLI_AXES

    assert CLI_AXES == AXES


def test_the_help_loads_no_numerics():
    from test_cli_lazy import _modules_after

    rc, mods = _modules_after(["dynamics", "--help"])
    assert rc == 0 and "loopsweep.cli.dynamics_cmd" in mods
    assert not {"numpy", "pandas", "numba", "scipy", "matplotlib", "loopsweep.sweep.dynamics"} & mods


@pytest.mark.parametrize(
    "args, words",
    [
        (["--starts", "noisy:0"], "positive count"),
        (["--starts", "blob"], "unknown start"),
        (["--t-end", "-1"], "--t-end must be > 0"),
        (["--react", "-1"], "--react must be >= 0"),
        (["--t-scale", "alpha", "--alpha-ref", "0"], "--alpha-ref must be > 0"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, words):
    code, _, err = run_cli(
        ["dynamics", "alpha", "C", "--alpha", "16", "--C", "0.3", "-o", str(tmp_path / "d.parquet"), *args]
    )
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())  # refused before anything is written


def test_a_time_limit_scaled_by_alpha():
    """--t-scale alpha: each flow stops at t_end·α_ref/α; off, the settings key the tasks and
    the journal exactly as before the option existed (so older runs resume)."""
    s = dyn.check_settings({"t_end": 0.01, "t_alpha_ref": 16.0})
    assert dyn.t_limit(s, 16.0) == 0.01 and dyn.t_limit(s, 64.0) == pytest.approx(0.01 * 16 / 64, rel=1e-15)
    assert "t_alpha_ref" not in dyn.keyed(dyn.check_settings({})) and dyn.keyed(s)["t_alpha_ref"] == 16.0
    g = api.Grid("alpha", "C", alpha=[16, 64], C=[0.5], kappa0=0.0, eps=0.3, nmode=12)
    rows = [dyn.run_task(t, s) for t in dyn.plan(g.spec, [("acorn", None)], s, {})]
    assert [r["stop"] for r in rows] == ["t_end", "t_end"], [r["message"] for r in rows]
    # the flow lands its last step on t_end (integrate.py), to round-off
    assert [r["t_final"] for r in rows] == pytest.approx([0.01, 0.0025], rel=1e-12)


def test_parse_starts():
    assert dyn.parse_starts("noisy:3,acorn") == [("noisy", 0), ("noisy", 1), ("noisy", 2), ("acorn", None)]
    for bad in ("noisy:0", "acorn:2", "blob", "", "acorn,acorn"):
        with pytest.raises(GridError):
            dyn.parse_starts(bad)


def test_decoupled_endpoints_are_the_uniform_or_the_one_domain_minimum(decoupled):
    g, _, _, _, summ, df, _ = decoupled
    assert summ.tasks == len(df) == 4 * 3 and summ.solved == 12
    assert set(df["status"]) == {"matched"}
    assert set(df["N_polished"]) <= {0, 2} and set(df["N_polished"]) == {0, 2}  # both minima are reached
    # the polished energy is the census branch's at the same point, to 1e-8 (both are Newton
    # KKT points to 1e-8 of one state; measured ≤ 4e-12)
    assert np.all(np.abs(df["E_polished"] - df["branch_E"]) <= 1e-8)
    assert df["ground"].all()
    # and the uniform endpoints have the uniform circle's closed-form energy e(h*) (seeds.uniform_energy,
    # minimised over h by Brent to 1e-15): independent of both the flow and the census
    for _, r in df[df["N_polished"] == 0].iterrows():
        p = g.spec.params(int(r["i"]), int(r["j"]))
        assert r["E_polished"] == pytest.approx(float(uniform_energy(uniform_h(p), p)), abs=1e-8)
    # the noisy start's rng seeds are recorded, and a merger history is parsed back
    noisy = df[df["start"] == "noisy"]
    assert sorted(set(noisy["rng_seed"].astype(int))) == [0, 1] and df[df["start"] == "acorn"]["rng_seed"].isna().all()
    for _, r in df.iterrows():
        ev = json.loads(r["events"])
        assert r["n_mergers"] == sum(e["kind"] == "merger" for e in ev)
        if ev:
            assert ev[-1]["N_to"] == r["N_end"] and all(a["t"] <= b["t"] for a, b in zip(ev[:-1], ev[1:], strict=True))


def test_stationary_end_states_are_at_the_kkt_point(decoupled):
    """The criterion (|dE/dt| ≤ 1e-10·max(1,|E|) and RMS velocity ≤ 1e-7) stops within ~vel/λ_min
    of the minimum: the Newton polish moves the end state by ≤ 1e-6 relative (measured ≤ 4e-8;
    λ_min ≳ 0.1 here, so 1e-7/0.1 = 1e-6 is the bound the criterion implies)."""
    df = decoupled[5]
    st = df[df["stationary"]]
    assert len(st) == len(df)
    assert np.all(st["polish_move"] <= 1e-6)
    assert np.all(st["t_stationary"] == st["t_final"]) and np.all(st["t_final"] < dyn.DEFAULTS["t_end"])


def test_a_flow_stopped_early_is_not_claimed(decoupled):
    """A time limit far below the relaxation time: the end state is not stationary, the row says so."""
    g = decoupled[0]
    p = g.spec.params(0, 1)  # α = 16, C = 0.5: the noisy start coarsens over t ~ 10
    s = dyn.check_settings({"t_end": 0.05})
    task = dyn.plan(g.spec, [("noisy", 0)], s, {})[0 * 2 + 1]
    assert task["params"] == p.to_dict()
    row = dyn.run_task(task, s)
    assert row["stationary"] is False and row["t_stationary"] is None
    assert row["status"] == "not_stationary" and row.get("branch_uid") is None


def test_resume_solves_nothing_twice(decoupled, monkeypatch):
    g, census, out, settings, _, df, _ = decoupled
    monkeypatch.setattr(dyn, "run_task", lambda task, s: pytest.fail("a journaled task was solved again"))
    out.unlink()  # the final file is rebuilt from the journal alone
    summ = dyn.run(g.spec, out, dyn.parse_starts(STARTS), settings, census)
    assert summ.solved == 0 and summ.reused == 12
    df2, _ = dyn.read_dynamics(out)
    assert df2.drop(columns=["coef_end"]).equals(df.drop(columns=["coef_end"]))


class _Killed(SerialExecutor):
    """Runs the first batch, then raises KeyboardInterrupt (a kill between batches)."""

    def map(self, chunks, settings, fn=None):
        for k, rows in enumerate(super().map(chunks, settings, fn=fn)):
            if k == 1:
                raise KeyboardInterrupt
            yield rows


def test_an_interrupted_run_resumes_where_it_stopped(tmp_path):
    g = api.Grid("alpha", "C", alpha=[16], C=[0.2, 0.5], kappa0=0.0, eps=0.3, nmode=16)
    out = tmp_path / "d.parquet"
    s = dyn.check_settings({})
    starts = dyn.parse_starts("noisy:3")
    with pytest.raises(KeyboardInterrupt):
        dyn.run(g.spec, out, starts, s, None, executor=_Killed())
    assert not out.exists()
    summ = dyn.run(g.spec, out, starts, s, None)
    # 6 tasks on one worker: batches of ceil(6/4) = 2 (executors.batches); the first was journaled
    assert summ.tasks == 6 and summ.reused == 2 and summ.solved == 4
    df, _ = dyn.read_dynamics(out)
    assert len(df) == 6 and df["branch_uid"].isna().all()  # no census given: nothing matched
    assert set(df["status"]) <= {"new_minimum"}


def test_another_configuration_is_refused(decoupled):
    from loopsweep.errors import OutputError

    g, census, out, settings, *_ = decoupled
    with pytest.raises(OutputError):
        dyn.run(g.spec, out, dyn.parse_starts("noisy:1"), settings, census)


# -- the reaction term ------------------------------------------------------------------------------
def test_reaction_zero_is_the_gradient_flow_bit_for_bit():
    p = Params(alpha=64, C=0.43, nmode=12)
    x0 = start_state(p, "acorn", perturb=0.01, rng_seed=3)
    a = run_flow(p, x0, FlowSettings(t_end=0.5, snapshots=3))
    b = run_flow(p, x0, FlowSettings(t_end=0.5, snapshots=3, react=0.0))
    for k in a.series:
        assert np.array_equal(a.series[k], b.series[k], equal_nan=True), k
    assert np.array_equal(a.x, b.x)


def test_reaction_keeps_the_constraints_and_stops_on_a_stationary_driven_state():
    """With k > 0 the mass ∫c h dσ = 2πC is held by the multiplier (not relaxed), and the run
    stops when ẋ vanishes though the velocities balancing the reaction do not."""
    p = Params(alpha=64, C=0.43, nmode=12)
    x0 = start_state(p, "peanut")
    # the default stat_vel = 1e-7 on max|ẋ|: with steps capped at REACT_DT/k the run gets there
    # by t ≈ 8 (measured); uncapped, the controller hovered at the explicit mobility's stability
    # limit and max|ẋ| was still above 1e-7 at t = 200
    res = run_flow(p, x0, FlowSettings(t_end=200.0, snapshots=0, react=2.0))
    g = cons.constraints(res.x, p)
    assert np.max(np.abs(g)) <= 1e-10  # the step's constraint rows: CTOL = 1e-12 per step
    assert res.stop == "stationary" and res.series["rate"][-1] <= 1e-7
    assert res.series["vel"][-1] > 1e-4  # the driven state is not a gradient-flow fixed point


def test_reaction_growth_rates_are_cahn_hilliard_shifted_by_k():
    """κ0 = 0 and β = 1e5 (h frozen): δc_q ∝ e^{ωt}, ω(q) = −M q² α (W''(c0) + ε² q²) − k,
    q = mode/h0 (docs/flow.md); to 1e-3 relative."""
    k_r = 2.0
    p = Params(alpha=16, beta=1e5, eps=0.1, kappa0=0.0, C=0.5, nmode=16, nx=64)
    M = 0.7
    h0 = uniform_h(p)
    c0 = p.C / h0
    nc, N = p.n_coef, p.nmode
    x = np.zeros(3 * nc)
    x[0], x[nc], x[2 * nc] = h0, p.m / h0, c0
    ks = np.arange(1, 7)
    phase = np.random.default_rng(0).uniform(0, 2 * np.pi, ks.size)
    a = 1e-6  # linear regime (the cubic coupling shifts rates by ~a², test_flow's argument)
    x[2 * nc + ks] = a * np.cos(phase)
    x[2 * nc + N + ks] = a * np.sin(phase)
    res = run_flow(p, x, FlowSettings(M=M, t_end=0.2, tol=1e-13, snapshots=20, snap_t0=1e-3, react=k_r))
    T = np.array([s[1] for s in res.snapshots])
    X = np.array([s[2] for s in res.snapshots])
    amp = np.hypot(X[:, 2 * nc + ks], X[:, 2 * nc + N + ks])
    q = ks / h0
    theory = -M * q**2 * p.alpha * (d2W(c0) + p.eps**2 * q**2) - k_r
    i1 = int(np.argmin(np.abs(T - 0.02)))  # after the fast stretch transient (rate ~βk²)
    assert theory[0] > 0 and theory[4] < 0 and theory[-1] < -10  # growing, reaction-damped, CH-damped
    for j, th in enumerate(theory):
        i2 = len(T) - 1 if th > -1 else min(int(np.searchsorted(T, T[i1] + 3.0 / -th)), len(T) - 1)
        me = np.log(amp[i2, j] / amp[i1, j]) / (T[i2] - T[i1])
        # the k = 0 flow matches the closed form to 1e-4 (test_flow); the reaction is exact on
        # the c modes, so the same residual coupling through h bounds it here
        assert abs(me - th) <= 1e-3 * abs(th), (ks[j], th, me)


def test_a_patterned_state_exists_only_with_the_reaction():
    """From one noisy start, k = 30 arrests coarsening on a stationary six-domain state while
    k = 0 coarsens past it; the arrested wavelength is one the linearised flow amplifies, and
    the arrested state is not a fixed point of the gradient flow (benchmarks/arrest.py, the
    same at the paper's α = 256)."""
    # ε = 0.1 and N_mode 16 keep it to seconds (measured: k = 30 stationary on N = 6 at t = 8.8;
    # k = 0 merges 6 → 4 at t = 5.7 and is stationary on N = 4 at t = 15.4)
    p = Params(alpha=64, C=0.5, eps=0.1, nmode=16)
    x0 = start_state(p, "uniform", perturb=0.01, rng_seed=0)
    k_r = 30.0
    react = run_flow(p, x0, FlowSettings(t_end=30.0, snapshots=0, react=k_r))
    free = run_flow(p, x0, FlowSettings(t_end=30.0, snapshots=0))
    n_react, n_free = int(react.series["N"][-1]), int(free.series["N"][-1])
    assert react.stop == "stationary" and react.series["rate"][-1] <= 1e-7  # the driven criterion, stat_vel
    assert n_react >= 4 and n_free < n_react
    # the selected mode j = N/2 (the c pattern's Fourier peak) lies in the unstable band of
    # ω(q) = −M q² α (W''(C) + ε² q²) − k: ε² Q² + W'' Q + k/(Mα) < 0 with Q = q², q = j on the
    # circle (κ0 = 0, h frozen; the band at k = 30 is j ∈ (1.43, 4.79), j = 3 in its middle, so
    # the coupling's shift of the edges does not decide it)
    nc, N = p.n_coef, p.nmode
    amp = np.hypot(react.x[2 * nc + 1 : 2 * nc + N + 1], react.x[2 * nc + N + 1 : 2 * nc + 2 * N + 1])
    j = int(np.argmax(amp)) + 1
    assert j == n_react // 2
    Q = float(j) ** 2
    assert p.eps**2 * Q**2 + d2W(p.C) * Q + k_r / p.alpha < 0
    # without the reaction the arrested state moves: max|ẋ| of the gradient flow there is far
    # above the stationarity threshold (measured 11; 1e-3 leaves four decades)
    xdot = rhs(react.x, p, FlowSettings()).xdot
    assert float(np.max(_field_norm(xdot, ops(p.nmode, p.nx).B))) > 1e-3


# -- the basin and trapping maps --------------------------------------------------------------------
def test_basin_arrays_count_what_the_rows_say():
    """A hand-made file: at cell (0, 0) two noisy starts, one in the ground state (N = 4) and one
    trapped in a metastable N = 2 branch; at (1, 0) one noisy start at a saddle (uncertified)."""
    import pandas as pd

    from loopsweep.plots.basins import basin_arrays

    rows = [
        dict(i=0, j=0, start="noisy", N_polished=4, N_end=4, stationary=True, status="matched", ground=True),
        dict(i=0, j=0, start="noisy", N_polished=2, N_end=2, stationary=True, status="matched", ground=False),
        dict(i=0, j=0, start="acorn", N_polished=2, N_end=2, stationary=True, status="matched", ground=False),
        dict(i=1, j=0, start="noisy", N_polished=6, N_end=6, stationary=True, status="saddle", ground=None),
        # still coarsening at t_end: the flow's N (8), not where Newton took it (4)
        dict(i=1, j=0, start="acorn", N_polished=4, N_end=8, stationary=False, status="not_stationary", ground=None),
    ]
    meta = {"x_axis": "alpha", "y_axis": "C", "x_values": [16.0, 64.0], "y_values": [0.4]}
    b = basin_arrays(pd.DataFrame(rows), meta)
    assert b.noisy_fraction[4][0, 0] == 0.5 and b.noisy_fraction[2][0, 0] == 0.5
    assert b.noisy_fraction[6][1, 0] == 1.0 and b.noisy_fraction[6][0, 0] == 0.0
    assert b.trapped[0, 0] == 0.5 and b.trapped[1, 0] == 0.0
    assert b.uncertified[0, 0] == 0.0 and b.uncertified[1, 0] == 1.0
    assert b.named["acorn"][0, 0] == 2 and b.named["acorn"][1, 0] == 8


def test_basin_figure_of_the_decoupled_run(decoupled, tmp_path):
    from loopsweep.plots.basins import basin_figure

    df, meta = decoupled[5], decoupled[6]
    fig = basin_figure(df, meta)
    b = fig.basins
    # at κ0 = 0 nothing is trapped: every noisy start ends in the ground state
    assert np.all(b.trapped == 0) and np.all(b.uncertified == 0)
    for N, frac in b.noisy_fraction.items():
        ground = df[df["ground"] & (df["N_polished"] == N)]
        assert set(zip(ground["i"], ground["j"], strict=True)) == set(zip(*np.nonzero(frac == 1), strict=True))
    out = tmp_path / "b.png"
    fig.savefig(out)
    assert out.stat().st_size > 0


def test_the_command_runs_the_census_resumes_and_plots(tmp_path):
    out, png = tmp_path / "d.parquet", tmp_path / "b.png"
    args = ["dynamics", "alpha", "C", "--alpha", "16", "--C", "0.2,0.5", "--kappa0", "0", "--eps", "0.3"]
    args += ["--nmode", "16", "--starts", "noisy:1", "-j", "1", "-q", "-o", str(out), "--plot", str(png)]
    code, stdout, _ = run_cli(args)
    assert code == 0, stdout
    assert "2 flows (matched 2); 2 run, 0 reused" in stdout and png.stat().st_size > 0
    assert (tmp_path / "d.census.parquet").exists()  # no --census: the grid's own census was run
    code, stdout, _ = run_cli(args)
    assert code == 0 and "0 run, 2 reused" in stdout
