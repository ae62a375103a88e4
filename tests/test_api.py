"""The Python front door (api.py): the same census as the command line, the same refusals, and
the census' views (ground states, a point's branches, the xarray Dataset) checked against the
branch table they come from.  Every grid is 2 × 2 at nmode 16 (a few seconds each)."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from clirun import run

import loopsweep as ls
from loopsweep.core.params import Params
from loopsweep.core.solve import solve as core_solve
from loopsweep.errors import GridError, GridValueError, LoopsweepError, OutputError, ParamError, StoreError
from loopsweep.sweep.grid import builtin_grids

AXES = {"alpha": [16.0, 64.0], "C": [0.3, 0.43]}
CLI_ARGS = ["grid", "alpha", "C", "--alpha", "16,64", "--C", "0.3,0.43", "--nmode", "16", "-j", "1", "-q"]
TIMES = ("wall_s",)  # the only columns that depend on the machine's load, not on the census


def api_grid(**kw):
    return ls.Grid(x=("alpha", AXES["alpha"]), y=("C", AXES["C"]), nmode=16, **kw)


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """The same 2 × 2 census from the CLI and from the API: (cli path, api Census)."""
    d = tmp_path_factory.mktemp("api")
    code, out, err = run([*CLI_ARGS, "-o", str(d / "cli.parquet")])
    assert code == 0, err
    census = ls.run(api_grid(), store=d / "api.parquet")
    return d / "cli.parquet", census, err


def test_the_api_and_the_cli_give_the_same_census(stores):
    cli_path, census, _ = stores
    cli = ls.open(cli_path)
    assert cli.meta["config_hash"] == census.meta["config_hash"]
    assert census.complete and cli.complete
    a = cli.branches.drop(columns=list(TIMES))
    b = census.branches.drop(columns=list(TIMES))
    assert list(a.columns) == list(b.columns) and len(a) == len(b) > 0
    for col in a.columns:
        # exactly: the census is deterministic (every random draw is seeded by the task's key)
        if col.startswith("coef_"):  # the coefficient lists, element by element
            assert all(np.array_equal(u, v) for u, v in zip(a[col], b[col], strict=True)), col
        else:
            assert a[col].equals(b[col]), col


class Bar:
    """A progress display that records what the engine told it."""

    passes: list = []

    def __init__(self, total, initial, label):
        self.rec = {"total": total, "initial": initial, "label": label, "done": 0, "closed": False}
        Bar.passes.append(self.rec)

    def update(self, n, **info):
        self.rec["done"] += n

    def close(self, **info):
        self.rec["closed"] = True


def test_a_census_in_memory_is_the_stored_one_and_reports_its_progress(stores):
    _, census, _ = stores
    Bar.passes = []
    mem = ls.run(api_grid(), progress=Bar)
    assert mem.path is None and mem.summary is not None and mem.summary.complete
    assert mem.meta["config_hash"] == census.meta["config_hash"]
    cols = ["i", "j", "N", "branch_uid", "is_ground_state"]
    assert mem.branches[cols].equals(census.branches[cols])
    np.testing.assert_array_equal(mem.branches["E"], census.branches["E"])
    # one display per pass, each run to its total and closed; every task solved here (no journal)
    assert Bar.passes and all(p["closed"] and p["initial"] + p["done"] == p["total"] for p in Bar.passes)
    assert sum(p["total"] for p in Bar.passes) == mem.summary.solves


def test_a_rerun_resumes_and_solves_nothing(stores):
    _, census, _ = stores
    lines = []
    again = ls.run(api_grid(), store=census.path, notify=lines.append)
    assert again.summary.solves == 0 and again.summary.reused > 0
    assert any(line.startswith("resuming alpha × C = 2 × 2 points") for line in lines)


@pytest.mark.parametrize(
    "args, call",
    [
        (["grid", "alpha", "alpha"], lambda: ls.Grid("alpha", "alpha")),
        (["grid", "alpha", "nope"], lambda: ls.Grid("alpha", "nope", C=0.3)),
        (["grid", "alpha", "C", "--alpha", "1:2:x"], lambda: ls.Grid(("alpha", "1:2:x"), "C")),
        (["grid", "eps", "C", "--eps", "0.05,0.1", "--C", "0.3"], lambda: ls.Grid(("eps", [0.05, 0.1]), "C", C=0.3)),
        (["grid", "alpha", "C", "--eps", "-1"], lambda: ls.Grid("alpha", "C", eps=-1)),
        (["grid", "alpha", "C", "--seeds", "nope"], lambda: ls.Grid("alpha", "C", seeds=("nope",))),
        (["grid", "--grid", "nosuchgrid"], lambda: ls.Grid.from_file("nosuchgrid")),
        (["grid", "alpha", "C", "-o", "out.csv"], lambda: ls.run(api_grid(), store="out.csv")),
        (["grid", "alpha", "C", "-j", "0"], lambda: ls.run(api_grid(), store="x.parquet", jobs=0)),
        (
            ["grid", "alpha", "C", "--alpha", "1:2:400", "--C", "0.1:0.5:300"],
            lambda: ls.run(ls.Grid(("alpha", "1:2:400"), ("C", "0.1:0.5:300")), store="x.parquet", jobs=2),
        ),
    ],
)
def test_a_bad_input_is_refused_by_the_api_with_the_clis_message(args, call, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(args)
    assert code == 2
    with pytest.raises(LoopsweepError) as e:
        call()
    assert err.strip().splitlines()[-1] == f"loopsweep: error: {e.value}"
    assert not list(tmp_path.iterdir())  # nothing written by either


def test_solve_is_the_cores_solve_and_refuses_as_the_cli():
    sol = ls.solve(alpha=1024, C=0.43, convention="table", seed="acorn", nmode=16)
    ref = core_solve(Params(alpha=1024, C=0.43, convention="table", nmode=16), "acorn")
    assert sol.E == ref.E and sol.info["N"] == ref.info["N"] and sol.stable == ref.stable
    both = ls.solve(alpha=1024, C=0.43, convention="table", seed=["acorn", "circle"], nmode=16)
    assert [s.E for s in both][0] == sol.E and len(both) == 2
    code, _, err = run(["solve", "--alpha", "-1", "--C", "0.43"])
    with pytest.raises(ParamError) as e:
        ls.solve(alpha=-1, C=0.43)
    assert code == 2 and err.strip().splitlines()[-1] == f"loopsweep: error: {e.value}"
    code, _, err = run(["solve", "--alpha", "64", "--C", "0.43", "--seed", "nope"])
    with pytest.raises(ParamError) as e:
        ls.solve(alpha=64, C=0.43, seed="nope")
    assert code == 2 and err.strip().splitlines()[-1] == f"loopsweep: error: {e.value}"


def test_grids_from_files_and_overrides():
    demo = ls.Grid.builtin("demo", nmode=16)
    assert demo.params.nmode == 16 and demo.params.convention == "table" and demo.convention_chosen
    assert (demo.x_axis, demo.y_axis) == ("alpha", "C") and demo.x_values == (1, 4, 16, 64, 256, 1024)
    again = ls.Grid.from_file(builtin_grids()["demo"], nmode=16)
    assert again.config() == demo.config()
    narrowed = ls.Grid.builtin("demo", alpha="16,64", nmode=16)
    assert narrowed.x_values == (16.0, 64.0) and narrowed.y_values == demo.y_values
    spec = ls.Grid(("alpha", "16,64"), ("C", "0.3,0.43"), nmode=16)
    assert spec.config() == api_grid().config() and not spec.convention_chosen
    with pytest.raises(GridError, match="unknown grid setting"):
        ls.Grid("alpha", "C", nmodes=16)


def test_the_cli_notes_a_convention_left_at_its_default(stores, tmp_path):
    """A note in the run's first stderr line when neither --convention nor a grid file chose the
    convention (in that line: the harden tests read a refused or interrupted run's second line as
    its only message).  Each case resumes a copy of the same store and journal (the same configuration: nothing is
    solved again), so only the note can differ."""
    cli_path, _, err = stores
    note = "points, nmode=16, convention=equations (note: not chosen, so the paper's equations; the paper's figure"
    first = err.splitlines()[0]
    assert first.startswith("loopsweep grid: starting alpha × C") and note in first and "docs/numerics.md" in first
    assert err.count("note:") == 1
    toml = tmp_path / "g.toml"
    toml.write_text(
        '[grid]\nx = "alpha"\ny = "C"\n[axes]\nalpha = [16, 64]\nC = [0.3, 0.43]\n'
        '[params]\nnmode = 16\nconvention = "equations"\n'
    )
    cases = (
        (CLI_ARGS, True),
        ([*CLI_ARGS, "--convention", "equations"], False),
        (["grid", "--grid", str(toml), "-j", "1", "-q"], False),
    )
    for n, (args, noted) in enumerate(cases):
        copy = tmp_path / f"copy{n}.parquet"
        shutil.copy(cli_path, copy)
        shutil.copytree(f"{cli_path}.journal", f"{copy}.journal")
        shutil.copy(f"{cli_path}.journal.json", f"{copy}.journal.json")
        code, out, err2 = run([*args, "-o", str(copy)])
        assert code == 0 and "resuming alpha × C" in err2, err2
        assert "0 solves in this run" in out
        assert (note in err2) == noted, args
    # a refused run says only its one-line error (the note comes when a run starts)
    big = ["--alpha", "1:2:400", "--C", "0.1:0.5:300"]
    code, _, err3 = run(["grid", "alpha", "C", *big, "-o", str(tmp_path / "b.parquet")])
    assert code == 2 and len(err3.strip().splitlines()) == 1


def test_open_a_partial_store(tmp_path):
    census = ls.run(api_grid(max_passes=1), store=tmp_path / "part.parquet")
    assert not census.summary.complete
    part = ls.open(tmp_path / "part.parquet")
    assert not part.complete and len(part.branches) > 0
    assert "NOT complete" in repr(part)
    # the same grid with the passes it needs resumes (grows) it to the complete census
    full = ls.run(api_grid(), store=tmp_path / "part.parquet")
    assert full.complete and full.summary.reused > 0


def test_open_refuses_a_foreign_file_as_the_cli_does(tmp_path):
    path = tmp_path / "foreign.parquet"
    pq.write_table(pa.table({"a": [1, 2]}), path)
    code, _, err = run(["plot", str(path), "-o", str(tmp_path / "figs")])
    with pytest.raises(StoreError) as e:
        ls.open(path)
    assert code == 2 and err.strip().splitlines()[-1] == f"loopsweep: error: {e.value}"
    with pytest.raises(StoreError, match="no such file"):
        ls.open(tmp_path / "missing.parquet")


def test_ground_states_are_the_lowest_branch_of_each_point(stores):
    _, census, _ = stores
    g = census.ground_states()
    b = census.branches
    assert len(g) == b.groupby(["i", "j"]).ngroups == 4
    lowest = b.groupby(["i", "j"])["E"].min()
    for r in g.itertuples():
        assert r.E == lowest[(r.i, r.j)]


def test_at_takes_the_nearest_grid_point(stores):
    _, census, _ = stores
    b = census.branches
    here = census.at(alpha=64, C=0.43)
    assert len(here) == len(b[(b.i == 1) & (b.j == 1)]) > 0
    assert (here["x_value"] == 64).all() and (here["y_value"] == 0.43).all()
    assert list(here["E"]) == sorted(here["E"])
    # α is compared in log2: 36 is nearer 64 (log2 distance 0.83) than 16 (1.17), though not linearly
    assert (census.at(alpha=36, C=0.3)["x_value"] == 64).all()
    assert (census.at(alpha=1e6, C=-5)[["x_value", "y_value"]].to_numpy() == [64, 0.3]).all()  # the ends
    with pytest.raises(GridValueError, match="missing C"):
        census.at(alpha=64)
    with pytest.raises(GridValueError, match="fixed at 0.05"):
        census.at(alpha=64, C=0.3, eps=0.1)
    assert len(census.at(alpha=64, C=0.3, eps=0.05)) > 0


def test_to_xarray_is_on_the_grids_axes(stores):
    _, census, _ = stores
    ds = census.to_xarray()
    assert ds["alpha"].values.tolist() == AXES["alpha"] and ds["C"].values.tolist() == AXES["C"]
    assert ds["ground_E"].dims == ("alpha", "C")
    for r in census.ground_states().itertuples():
        assert ds["ground_E"].values[r.i, r.j] == r.E and ds["ground_N"].values[r.i, r.j] == r.N
    assert json.loads(ds.attrs["loopsweep"])["config_hash"] == census.meta["config_hash"]


def test_provenance(stores):
    _, census, _ = stores
    p = census.provenance
    assert p["version"] == ls.__version__ and p["complete"] is True
    assert p["config"]["fixed"]["nmode"] == 16 and p["config"]["x_values"] == AXES["alpha"]
    assert "commit" in p and set(p["versions"]) >= {"loopsweep", "numpy"}


def test_every_figure_of_the_registry_is_drawn_from_a_census(stores):
    _, census, _ = stores
    for name in ls.plots.FIGURES:
        res = ls.plots.draw(census, name)
        assert res.fig.axes, name
    pm = ls.plots.phase_map(census)
    assert pm.n_shapes == 4  # one ground-state curve per point
    show = ls.plots.show_point(census, alpha=64, C=0.43)
    assert len(show.columns) == len(show.states) == len(census.at(alpha=64, C=0.43))  # a column per branch


def test_importing_the_package_loads_no_numerics():
    code = (
        "import sys, json, loopsweep as ls, loopsweep.plots\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('numpy', 'numba', 'pandas', 'scipy', 'matplotlib', 'pyarrow'))\n"
        "import loopsweep.sweep.engine\n"  # the subpackage loopsweep.sweep does not hide ls.run
        "print(json.dumps([heavy, callable(ls.run), ls.Grid.__module__]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=600)
    heavy, run_ok, where = json.loads(out.stdout.strip().splitlines()[-1])
    assert heavy == [] and run_ok and where == "loopsweep.api"


def test_a_missing_name_is_an_attribute_error():
    with pytest.raises(AttributeError):
        ls.no_such_name  # noqa: B018
    with pytest.raises(OutputError):
        ls.api.check_store_name("x.nc")
