"""`--nmode auto --rtol R` for solve, grid and flow: the rung used, its E_error, the statuses,
deterministic point identities, and the issue's check against a fixed N_mode = 192 solve."""

import json

import numpy as np
import pandas as pd
import pytest
from clirun import run

import loopsweep.sweep.tasks as tasks_mod
from loopsweep import api
from loopsweep.core import Params
from loopsweep.core.auto import LADDER
from loopsweep.sweep.census import Census
from loopsweep.sweep.grid import make_grid
from loopsweep.sweep.io.flowfile import read_flow
from loopsweep.sweep.io.store import read_results
from loopsweep.sweep.tasks import point_id, run_task, start_rung

# wide interfaces: ε = 0.15 is resolved to E_error ~1e-8 already at 16 modes, so an rtol of
# 1e-10 makes the climb take at least one more rung while every solve stays cheap
WIDE = ["--alpha", "16", "--C", "0.43", "--eps", "0.15"]


def _json(args):
    code, so, se = run(["solve", *args, "--json"])
    assert code == 0, se
    return json.loads(so)


def test_solve_auto_meets_rtol_and_agrees_with_a_finer_fixed_solve():
    (r,) = _json(WIDE + ["--seed", "acorn", "--nmode", "auto", "--rtol", "1e-10"])
    assert r["status"] == "converged" and r["nmode"] in LADDER and r["nmode"] > LADDER[0]
    assert r["nx"] == 4 * r["nmode"] and r["E_error"] <= 1e-10
    # independent: a fixed solve from the seed at twice the rung used; E_error is within 3× of
    # the true error (core/errorest.py) and the finer solve's own error is ≪ 1e-10, so the two
    # energies agree to 3·rtol (plus the 1e-12 of the KKT tolerance on E)
    (f,) = _json(WIDE + ["--seed", "acorn", "--nmode", str(2 * r["nmode"])])
    assert f["N"] == r["N"]
    assert abs(r["E"] - f["E"]) <= 3e-10 * abs(f["E"]) + 1e-12


def test_solve_auto_table_says_the_rung_and_its_error():
    code, so, se = run(["solve", *WIDE, "--seed", "circle", "--nmode", "auto", "--rtol", "1e-6"])
    assert code == 0, se
    head, cols, row = so.splitlines()[:3]
    assert "nmode=auto rtol=1e-06" in head
    assert "nmode" in cols.split() and "E_error" in cols.split()
    assert row.split()[-1] == "converged"


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--nmode", "32", "--rtol", "1e-6"], "--rtol needs --nmode auto"),
        (["--nx", "64"], "--nx needs a fixed --nmode"),  # the default is auto (issue 23)
        (["--nmode", "auto", "--nx", "64"], "--nx cannot be combined"),
        (["--nmode", "auto", "--rtol", "0"], "--rtol must be a positive number"),
        (["--nmode", "sixteen"], "neither an integer nor 'auto'"),
    ],
)
def test_solve_auto_bad_input(args, needle):
    code, _, se = run(["solve", *WIDE, "--seed", "circle", *args])
    assert code == 2 and needle in se


def test_start_rung_is_just_below_the_source():
    assert LADDER[start_rung(16)] == 16 and LADDER[start_rung(24)] == 16
    assert LADDER[start_rung(64)] == 48 and LADDER[start_rung(50)] == 48


def test_point_identity_is_auto_and_rtol_not_the_rung():
    p = Params(alpha=16, C=0.43, eps=0.15, nmode=16)
    a = point_id(p, 1e-6)
    assert a == point_id(p.with_(nmode=48, nx=None), 1e-6)  # the rung is not identity
    assert a != point_id(p, 1e-7) and a != point_id(p)  # rtol and auto/fixed are
    g = make_grid("alpha", "C", {"alpha": [16, 64], "C": [0.3, 0.5]}, {"eps": 0.15, "nmode": "auto"})
    assert g.settings.rtol == 1e-6 and g.config()["fixed"]["nmode"] == "auto"
    assert Census(g).pid == Census(g).pid
    # a fixed-N_mode grid's configuration is unchanged by the feature: no rtol key
    assert "rtol" not in make_grid("alpha", "C", params={"eps": 0.15}).config()["sweep"]


def test_grid_auto_stores_the_rung_per_branch_and_resumes(tmp_path):
    out = tmp_path / "a.parquet"
    args = ["grid", "alpha", "C", "--alpha", "16,64", "--C", "0.3,0.5", "--eps", "0.15"]
    args += ["--nmode", "auto", "--rtol", "1e-10", "-q", "-j", "1", "-o", str(out)]
    code, _, se = run(args)
    assert code == 0, se
    d, j = pd.read_parquet(out), pd.read_parquet(str(out) + ".journal")
    assert len(d) and d.nmode.isin(LADDER).all() and (d.nx == 4 * d.nmode).all()
    assert (d.nmode > LADDER[0]).any()  # 1e-10 is not met everywhere at 16 modes
    ok = d[d.status == "converged"]
    assert (ok.E_error <= 1e-10).all()
    assert (d[d.status == "rtol_not_met"].E_error > 1e-10).all()
    # every stored coefficient list has the length of its own row's N_mode
    assert (d.coef_c.map(len) == 2 * d.nmode + 1).all()
    # point ids: one per grid point, whatever rung its branches ended on
    assert d.groupby(["i", "j"]).point_id.nunique().max() == 1
    # a rerun of the same command solves nothing again (task keys deterministic)
    code, _, se = run(args)
    assert code == 0, se
    assert len(pd.read_parquet(str(out) + ".journal")) == len(j)
    # the figures read such a store (N_mode per branch, "auto" in the configuration)
    code, so, se = run(["plot", str(out), "-o", str(tmp_path / "figs")])
    assert code == 0, se
    assert len(list((tmp_path / "figs").glob("*.png"))) == 4


def test_grid_auto_refusals(tmp_path):
    base = ["grid", "alpha", "C", "--alpha", "16,64", "--C", "0.3,0.5", "-o", str(tmp_path / "x.parquet")]
    code, _, se = run(base + ["--nmode", "32", "--rtol", "1e-6"])
    assert code == 2 and "rtol needs nmode" in se
    code, _, se = run(base + ["--nmode", "auto", "--nx", "64"])
    assert code == 2 and "nx cannot be given" in se


def test_rtol_not_met_is_a_flagged_minimum(monkeypatch):
    """At the top of a (shortened) ladder with an unreachable rtol the task is a certified
    minimum with status rtol_not_met, its E_error above rtol, its rung the top one."""
    monkeypatch.setattr(tasks_mod, "LADDER", (16, 24))
    g = make_grid("alpha", "C", {"alpha": [16, 64], "C": [0.3, 0.5]}, {"eps": 0.15, "nmode": "auto"}, {"rtol": 1e-15})
    t = Census(g).task((0, 1), "seed:acorn", 0)
    settings = {"solver": "newton", "tol": 1e-8, "perturbation": 0.0, "max_escapes": 2, "rtol": 1e-15}
    r = run_task(t, settings)
    assert r["status"] == "rtol_not_met" and r["stable"] and r["nmode"] == 24 and r["E_error"] > 1e-15
    assert len(r["coef_c"]) == 2 * 24 + 1


def test_flow_auto_runs_at_the_rung_solve_auto_chooses(tmp_path):
    (r,) = _json(WIDE + ["--seed", "acorn", "--nmode", "auto", "--rtol", "1e-10"])
    out = tmp_path / "f.parquet"
    code, _, se = run(["flow", *WIDE, "--seed", "acorn", "--nmode", "auto", "--rtol", "1e-10"]
                      + ["--t-end", "0.001", "-q", "-o", str(out)])  # fmt: skip
    assert code == 0, se
    _, meta = read_flow(str(out))
    assert meta["params"]["nmode"] == r["nmode"] and meta["params"]["nx"] == 4 * r["nmode"]


@pytest.mark.slow
def test_issue9_auto_matches_a_fixed_192_solve():
    """α = 1024, ε = 0.02, C = 0.24: `--nmode auto --rtol 1e-6` against `--nmode 192`, for the
    N = 2 (acorn) and N = 4 (peanut) branches.  The issue asks for agreement to 1e-6; the
    192-mode solve's own error is ~1e-10 (E_error of the 128 rung is ~1e-8 and the error falls
    spectrally), so the bound tests the ladder's stopping rule, not the reference."""
    args = ["--alpha", "1024", "--eps", "0.02", "--C", "0.24", "--seed", "acorn,peanut"]
    auto = _json(args + ["--nmode", "auto", "--rtol", "1e-6"])
    fixed = _json(args + ["--nmode", "192"])
    for a, f in zip(auto, fixed, strict=True):
        assert a["status"] == f["status"] == "converged"
        assert a["N"] == f["N"] and a["N"] in (2, 4)
        assert abs(a["E"] - f["E"]) <= 1e-6 * abs(f["E"])
    assert sorted(a["N"] for a in auto) == [2, 4]
    assert np.all([a["E_error"] <= 1e-6 for a in auto])


def test_auto_wall_time_is_the_whole_climb_and_lists_its_rungs(monkeypatch):
    """Issue 23: wall_s under --nmode auto covers every rung (it counted the last one only)."""
    import loopsweep.core.auto as auto

    per_rung = []
    real = auto.solve

    def spy(*a, **k):
        s = real(*a, **k)
        per_rung.append((s.params.nmode, s.wall_s))
        return s

    monkeypatch.setattr(auto, "solve", spy)
    a = auto.solve_auto(Params(alpha=64.0, C=0.43), "peanut", rtol=1e-9, ladder=(16, 24, 32))
    sol = a.solution
    assert sol.rungs == tuple(h[0] for h in a.history) == tuple(n for n, _ in per_rung)
    assert len(sol.rungs) >= 2  # the test can fail: a one-rung climb would not show it
    # the total is at least the sum of the rungs' own solves (plus error estimates between them)
    assert sol.wall_s >= sum(w for _, w in per_rung)
    assert sol.summary()["rungs"] == [float(n) for n in sol.rungs]


def test_the_default_resolution_is_auto_off_the_grid_files(tmp_path):
    """Issue 23: without --nmode, `solve` and `grid` with command-line axes climb the ladder to
    rtol 1e-6 (the same result as asking for auto), while a grid file keeps the N_mode it pins."""
    (d,) = _json(WIDE + ["--seed", "acorn", "--rtol", "1e-10"])
    (a,) = _json(WIDE + ["--seed", "acorn", "--nmode", "auto", "--rtol", "1e-10"])
    assert d["nmode"] == a["nmode"] > LADDER[0] and d["E"] == a["E"] and d["E_error"] <= 1e-10
    code, so, _ = run(["solve", *WIDE, "--seed", "acorn"])
    assert code == 0 and "nmode=auto rtol=1e-06" in so.splitlines()[0]
    out = tmp_path / "g.parquet"
    code, _, se = run(["grid", "alpha", "C", "--alpha", "16", "--C", "0.3,0.43", "--eps", "0.15", "-q", "-o", str(out)])
    assert code == 0, se
    df, meta = read_results(out)
    assert meta["config"]["fixed"]["nmode"] == "auto" and meta["config"]["sweep"]["rtol"] == 1e-6
    assert set(df.nmode) <= set(LADDER)
    assert api.grid_from(file="demo").spec.base.nmode == 32  # the grid file's own
    assert api.grid_from(file="demo").spec.settings.rtol is None


def test_default_auto_keeps_the_fixed_resolution_where_there_is_no_minimum_to_resolve(tmp_path):
    """flow --seed uniform (the paper's noisy start, no minimum to resolve) keeps N_mode 32 by
    default; --nx alone is refused by grid as by solve; rerunning an old fixed-32 store without
    --nmode says how to resume it; solve --deflate searches at the largest rung of its seeds."""
    out = tmp_path / "u.parquet"
    code, _, se = run(["flow", *WIDE, "--seed", "uniform", "--perturb", "0.001", "--t-end", "1e-5"]
                      + ["--max-steps", "3", "-q", "-o", str(out)])  # fmt: skip
    assert code == 0, se
    assert read_flow(str(out))[1]["params"]["nmode"] == 32
    g = ["grid", "alpha", "C", "--alpha", "16", "--C", "0.3", "--eps", "0.15", "-q"]
    code, _, se = run(g + ["--nx", "80", "-o", str(tmp_path / "nx.parquet")])
    assert code == 2 and "nx needs a fixed nmode" in se
    old = str(tmp_path / "old.parquet")
    assert run(g + ["--nmode", "32", "-o", old])[0] == 0
    code, _, se = run(g + ["-o", old])
    assert code == 2 and "add --nmode 32 to resume or grow it" in se and len(se.strip().splitlines()) == 1
    assert run(g + ["--nmode", "32", "-o", old])[0] == 0  # and so it does
    # at the Table point the uniform circle is resolved at 16 modes and the acorn needs 48: the
    # search must not run at the first seed's rung
    table = ["--alpha", "1024", "--C", "0.43", "--convention", "table"]
    rungs = {s: _json(table + ["--seed", s])[0]["nmode"] for s in ("circle", "acorn")}
    assert rungs["circle"] < rungs["acorn"]  # the scene the check needs
    code, _, se = run(["solve", *table, "--seed", "circle", "--seed", "acorn", "--deflate"])
    assert code == 0 and f"--deflate at nmode={rungs['acorn']}," in se
