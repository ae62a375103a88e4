"""The result record (core.record): every table, key list and reader generated from it; reading
tolerant of a missing and an unknown column; the store and state file c2ca47b wrote
(tests/fixtures/c2ca47b) read, drawn, continued and resumed under the current code."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from clirun import run

from loopsweep.cli.solve_cmd import JSON_KEYS
from loopsweep.core import record
from loopsweep.core.energy import PARTS
from loopsweep.core.geometry import embedding
from loopsweep.core.params import PARAMETERS, Params
from loopsweep.core.solve import solve
from loopsweep.errors import StateFileError, StoreError
from loopsweep.sweep.io import statefile
from loopsweep.sweep.io.store import ATTEMPT_SCHEMA, BRANCH_SCHEMA, Store, read_results
from loopsweep.sweep.plane import row_params
from loopsweep.sweep.tasks import point_id, run_task, task_key

FIXTURES = Path(__file__).parent / "fixtures" / "c2ca47b"
OLD_STORE = FIXTURES / "small.parquet"
OLD_STATES = FIXTURES / "states.json"
# the command that wrote the fixture (tests/fixtures/README.md)
OLD_GRID = ["grid", "alpha", "C", "--alpha", "16,64", "--C", "0.1,0.3", "--eps", "0.05", "--nmode", "16", "-j", "1"]
SETTINGS = {"solver": "newton", "tol": 1e-8, "perturbation": 0.01, "max_escapes": 2}


def _copy_old_store(dst: Path) -> Path:
    """The c2ca47b store, its journal and configuration, copied into dst (never written in place)."""
    out = dst / OLD_STORE.name
    shutil.copy(OLD_STORE, out)
    shutil.copytree(str(OLD_STORE) + ".journal", str(out) + ".journal")
    shutil.copy(str(OLD_STORE) + ".journal.json", str(out) + ".journal.json")
    return out


def _one_line(code, err, needle):
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("loopsweep: error: "), err
    assert needle in lines[0], lines[0]


def _task(p: Params, start: str = "seed:peanut") -> dict:
    pid = "p" * 12
    return {
        "key": task_key(pid, start, ""),
        "params": p.to_dict(),
        "i": 0,
        "j": 1,
        "point_id": pid,
        "x_value": p.alpha,
        "y_value": p.C,
        "start": start,
        "x0": None,
        "source": (-1, -1, ""),
        "pass": 0,
    }


# ---- the record and what is generated from it ---------------------------------------------------
def test_names_are_unique_and_every_place_is_generated_from_the_record():
    assert len(record.FIELDS) == len(record.FIELD)
    assert BRANCH_SCHEMA.names == list(record.names(record.BRANCH))
    assert ATTEMPT_SCHEMA.names == list(record.names(record.JOURNAL))
    assert list(JSON_KEYS) == ["seed", *record.names(record.JSON)]
    assert [f.name for f in statefile.SUMMARY_FIELDS] == list(record.names(record.STATE))
    for f in record.FIELDS:
        assert f.where, f.name  # every field is somewhere
        if {record.SUMMARY, record.JSON, record.STATE} & f.where:
            assert f.get is not None, f.name  # a summary value is read off the solve
    # the parameter table and the energy parts, not hand lists
    for q in PARAMETERS:
        for schema in (BRANCH_SCHEMA, ATTEMPT_SCHEMA):
            assert q.name in schema.names
        want = pa.int32() if q.kind == "int" else pa.string() if q.kind == "str" else None
        want = pa.bool_() if q.kind == "bool" else want or pa.float64()
        assert BRANCH_SCHEMA.field(q.name).type == want, q.name
        assert record.FIELD[q.name].required == (not q.absent)
    for k in PARTS:
        assert k in record.names(record.JSON) and k in ATTEMPT_SCHEMA.names
        assert record.fraction_name(k) in BRANCH_SCHEMA.names
    assert set(record.PAPER_PARTS) <= set(PARTS)


def test_summary_json_and_state_file_of_a_solve(tmp_path):
    code, out, err = run(
        ["solve", "--alpha", "64", "--C", "0.43", "--nmode", "12", "--nx", "48", "--seed", "peanut", "--json"]
        + ["--save", str(tmp_path / "s.json")]
    )
    assert code == 0, err
    (row,) = json.loads(out)
    assert set(row) == set(JSON_KEYS)
    (state,) = json.loads((tmp_path / "s.json").read_text())["states"]
    assert set(state["summary"]) == set(record.names(record.STATE))
    for f in statefile.SUMMARY_FIELDS:
        assert record.check_value(f, state["summary"][f.name]) is None, f.name
    # the same solve in-process: the summary is the record's summary fields, read off it
    sol = solve(Params(alpha=64, C=0.43, nmode=12, nx=48), "peanut")
    s = sol.summary()
    assert list(s) == list(record.names(record.SUMMARY))
    assert s["N"] == sol.info["N"] == row["N"] and s["E"] == sol.result.energies["E"]
    assert s["nmode"] == 12 and s["self_intersect"] is bool(sol.info["self_intersect"])
    assert math.isclose(row["E"], s["E"], rel_tol=1e-12)


def test_a_journal_row_and_a_raised_attempt_have_the_record_columns():
    p = Params(alpha=64, C=0.43, nmode=12, nx=48)
    row = run_task(_task(p), SETTINGS)
    assert set(row) == set(ATTEMPT_SCHEMA.names)
    assert row["status"] == "converged" and row["stable"] and len(row["coef_c"]) == p.n_coef
    assert row["dbend"] == 0.0 and row["area"] is None  # the parameters as solved, not the hash's dict
    table = pa.Table.from_pylist([row], schema=ATTEMPT_SCHEMA)
    for f in record.fields(record.JOURNAL):
        if not f.nullable:
            assert table.column(f.name).null_count == 0, f.name
    # a start that raises: the record's null row (flags False, counters 0), status error
    bad = run_task(_task(p, "seed:no-such-seed"), SETTINGS)
    assert set(bad) == set(ATTEMPT_SCHEMA.names) and bad["status"] == "error" and "no-such-seed" in bad["message"]
    assert bad["E"] is None and bad["coef_h"] is None and bad["N"] is None
    assert "area_enclosed" not in bad  # a branch's is derived from its coefficients (record.area_of_row)
    assert bad["stable"] is False and bad["aliased"] is False and bad["iterations"] == 0
    assert bad["solver"] == row["solver"] == "newton" and bad["alpha"] == 64 and bad["nmode"] == 12
    pa.Table.from_pylist([bad], schema=ATTEMPT_SCHEMA)


def test_area_enclosed_is_the_area_of_the_reconstructed_curve():
    """The column added through the record alone: on the uniform circle A/π = h0² (a circle of
    circumference 2πh0); on a peanut the polygon areas of the embedding at 4096 and 8192 points,
    Richardson-extrapolated (their error is O(n⁻²)), agree; an open curve has none."""
    p = Params(alpha=16, C=0.1, nmode=16)
    circle = solve(p, "circle")
    assert circle.info["N"] == 0 and np.allclose(circle.x[1 : p.n_coef], 0, atol=1e-12)
    assert circle.summary()["area_enclosed"] == pytest.approx(circle.x[0] ** 2, rel=1e-12)
    q = Params(alpha=64, C=0.43, nmode=16)
    peanut = solve(q, "peanut")
    assert peanut.info["N"] == 4

    def polygon(n):
        X, Y = embedding(peanut.x, q, n)
        return 0.5 * np.sum(X * np.roll(Y, -1) - np.roll(X, -1) * Y) / np.pi

    want = (4 * polygon(8192) - polygon(4096)) / 3
    got = peanut.summary()["area_enclosed"]
    assert got == pytest.approx(want, rel=1e-10) and 0.3 < got < 0.9  # a peanut encloses less than the circle
    # the branch table derives it from a row's coefficients: the same number
    row = run_task(_task(q), SETTINGS)
    assert row["status"] == "converged" and "area_enclosed" not in row
    # the same seed at the same point, solved to KKT 1e-8 by run_task: the state agrees to ~1e-8
    assert record.area_of_row(row) == pytest.approx(got, rel=1e-6)
    opened = solve(q.with_(closure=False), "peanut")
    assert opened.result.success and math.isnan(opened.summary()["area_enclosed"])  # NaN: not computed
    assert record.area_of_row({**row, "closure": False}) is None


def test_the_old_journal_rows_give_back_their_points_parameters():
    """params_of on every attempt c2ca47b journaled (no dbend, no area column): the Params whose
    content hash is the point_id that run wrote (a verify attempt runs at a finer N_mode)."""
    rows = list(Store(OLD_STORE).load_attempts().values())
    assert rows and all(r["dbend"] is None and r["area"] is None for r in rows)
    plain = [r for r in rows if r["found_by"] != "verify"]
    assert plain and all(point_id(record.params_of(r)) == r["point_id"] for r in plain)
    for r in rows:
        assert record.params_of(r).nmode == r["nmode"]


def test_row_params_takes_a_null_as_the_default():
    p = Params(alpha=16, C=0.3, kappa0=-2, nmode=12, nx=48, convention="table", closure=False)
    row = {q.name: getattr(p, q.name) for q in PARAMETERS}
    assert row_params(row) == p
    row.update(dbend=float("nan"), area=None)  # as read from a store written before those columns
    assert row_params(row) == p
    assert row_params({**row, "dbend": 0.5}) == p.with_(dbend=0.5)


def test_a_missing_model_parameter_is_an_error_never_a_default(tmp_path):
    """A row or a state file without alpha is refused (it ran with α = 64 before); only a
    parameter absent at its default (dbend, area) and nx may be missing.  A state file with an
    nmode above the CLI's cap, or JSON nested past the parser's stack, is refused in one line."""
    from loopsweep.errors import ParamError

    p = Params(alpha=16, C=0.3, nmode=12)
    row = {q.name: getattr(p, q.name) for q in PARAMETERS}
    del row["alpha"]
    with pytest.raises(ParamError, match="alpha"):
        row_params(row)
    d = p.to_dict()
    del d["alpha"]
    with pytest.raises(ParamError, match="missing parameter"):
        Params.from_dict(d)
    good = json.loads(OLD_STATES.read_text())
    bad = json.loads(OLD_STATES.read_text())
    del bad["states"][0]["params"]["alpha"]
    (tmp_path / "noalpha.json").write_text(json.dumps(bad))
    with pytest.raises(StateFileError, match="alpha"):
        statefile.read_states(str(tmp_path / "noalpha.json"))
    big = json.loads(OLD_STATES.read_text())
    big["states"][0]["params"].update(nmode=5000, nx=None)
    (tmp_path / "big.json").write_text(json.dumps(big))
    with pytest.raises(StateFileError, match="nmode = 5000"):
        statefile.read_states(str(tmp_path / "big.json"))
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(StateFileError, match="not a loopsweep state file"):
        statefile.read_states(str(tmp_path / "deep.json"))
    assert statefile.read_states(str(OLD_STATES)) and good["states"]


# ---- tolerant reading, built with pyarrow -------------------------------------------------------
def _rewrite(src: Path, dst: Path, change) -> pa.Table:
    t = pq.read_table(src)
    t = change(t)
    pq.write_table(t.replace_schema_metadata(pq.read_schema(src).metadata), dst)
    return t


def test_a_missing_column_reads_as_null_and_an_unknown_one_is_kept(tmp_path):
    old = pq.read_table(OLD_STORE)
    extra = pa.array(np.arange(old.num_rows, dtype=float) / 7)

    def change(t):
        t = t.drop_columns(["tail_ratio", "verify_E"]).append_column("E_future", extra)
        k = t.column_names.index("N")  # as pandas writes an integer column with nulls: float64
        return t.set_column(k, "N", t.column("N").cast(pa.float64()))

    _rewrite(OLD_STORE, tmp_path / "r.parquet", change)
    df, meta = read_results(tmp_path / "r.parquet")
    assert meta["version"] == 2
    assert list(df.columns[: len(BRANCH_SCHEMA)]) == BRANCH_SCHEMA.names and df.columns[-1] == "E_future"
    np.testing.assert_array_equal(df["E_future"].to_numpy(), extra.to_numpy())
    for c in ("tail_ratio", "verify_E", "dbend", "area"):  # dropped here, or never written by c2ca47b
        assert df[c].isna().all() and df[c].dtype == np.float64, c
    same = [c for c in old.column_names if c not in ("tail_ratio", "verify_E")]
    pd.testing.assert_frame_equal(df[same], read_results(OLD_STORE)[0][same])
    # `info` tells what was missing and what was kept
    code, out, err = run(["info", str(tmp_path / "r.parquet"), "--json"])
    assert code == 0, err
    d = json.loads(out)
    assert {"tail_ratio", "verify_E", "dbend", "area"} <= set(d["columns_missing"])
    assert d["columns_extra"] == ["E_future"] and d["branches"] == old.num_rows
    code, _, err = run(["plot", str(tmp_path / "r.parquet"), "-o", str(tmp_path / "figs")])
    assert code == 0 and len(list((tmp_path / "figs").iterdir())) == 4, err
    # whole numbers only, in an integer column
    _rewrite(
        tmp_path / "r.parquet",
        tmp_path / "f.parquet",
        lambda t: t.set_column(t.column_names.index("N"), "N", pa.array(np.arange(t.num_rows) + 0.5)),
    )
    with pytest.raises(StoreError, match="column N does not fit int32"):
        read_results(tmp_path / "f.parquet")


def test_a_journal_part_with_a_missing_and_an_unknown_column(tmp_path):
    out = _copy_old_store(tmp_path)
    jdir = Path(str(out) + ".journal")
    parts = sorted(jdir.glob("part-*.parquet"))
    first = pq.read_table(parts[0])
    note = pa.array([f"note {k}" for k in range(first.num_rows)])
    _rewrite(parts[0], parts[0], lambda t: t.drop_columns(["kkt_shift"]).append_column("note", note))
    attempts = Store(out).load_attempts()
    rows = pq.read_table(jdir).num_rows  # every part, as any Parquet reader sees the folder
    assert len(attempts) == len(set(pq.read_table(jdir, columns=["task_key"]).column(0).to_pylist())) <= rows
    key = first.column("task_key")[0].as_py()
    a = attempts[key]
    assert a["note"] == "note 0" and a["kkt_shift"] is None and a["dbend"] is None
    assert a["E"] == first.column("E")[0].as_py()
    other = pq.read_table(parts[1]).column("task_key")[0].as_py()
    assert attempts[other]["note"] is None and attempts[other]["kkt_shift"] is not None


def test_a_foreign_or_mistyped_table_is_refused_in_one_line(tmp_path):
    def text_E(t):
        k = t.column_names.index("E")
        return t.set_column(k, "E", pa.array([str(v) for v in t.column("E").to_pylist()]))

    _rewrite(OLD_STORE, tmp_path / "t.parquet", text_E)
    with pytest.raises(StoreError, match="column E holds string, expected double"):
        read_results(tmp_path / "t.parquet")
    code, _, err = run(["info", str(tmp_path / "t.parquet")])
    _one_line(code, err, "column E holds string")
    _rewrite(OLD_STORE, tmp_path / "m.parquet", lambda t: t.drop_columns(["coef_c", "N"]))
    code, _, err = run(["plot", str(tmp_path / "m.parquet"), "-o", str(tmp_path / "figs")])
    _one_line(code, err, "missing column(s) N, coef_c")
    pd.DataFrame({"E": [1.0]}).to_parquet(tmp_path / "foreign.parquet")
    code, _, err = run(["info", str(tmp_path / "foreign.parquet")])
    _one_line(code, err, "not a loopsweep results file")
    # a journal part whose required column holds text: the resume refuses before any work
    out = _copy_old_store(tmp_path)
    part = sorted(Path(str(out) + ".journal").glob("part-*.parquet"))[0]
    _rewrite(part, part, text_E)
    code, _, err = run(OLD_GRID + ["-q", "-o", str(out)])
    _one_line(code, err, "corrupt or foreign journal part (column E holds string")


def test_a_state_file_summary_is_checked_by_the_record(tmp_path):
    doc = json.loads(OLD_STATES.read_text())
    doc["states"][0]["summary"]["future_key"] = {"kept": True}  # unknown: kept as it is
    (tmp_path / "ok.json").write_text(json.dumps(doc))
    (s, _) = statefile.read_states(str(tmp_path / "ok.json"))
    assert s["summary"]["future_key"] == {"kept": True}
    for key, bad in (("iterations", "many"), ("E_well", True), ("aliased", 1), ("nmode", 1.5)):
        d = json.loads(OLD_STATES.read_text())
        d["states"][1]["summary"][key] = bad
        (tmp_path / "bad.json").write_text(json.dumps(d))
        with pytest.raises(StateFileError, match=f"state 1: summary {key} must be"):
            statefile.read_states(str(tmp_path / "bad.json"))


# ---- what c2ca47b wrote, under the current code ---------------------------------------------------
def test_the_old_files_lack_the_new_columns():
    """The premise of the tests below (so that they fail where tolerance is missing)."""
    names = pq.read_schema(OLD_STORE).names
    assert "dbend" not in names and "area" not in names and set(names) < set(BRANCH_SCHEMA.names)
    part = sorted(Path(str(OLD_STORE) + ".journal").glob("part-*.parquet"))[0]
    assert set(pq.read_schema(part).names) < set(ATTEMPT_SCHEMA.names)
    assert all("dbend" not in s["params"] for s in json.loads(OLD_STATES.read_text())["states"])


def test_info_plot_show_boundaries_and_flow_answer_on_the_old_store(tmp_path):
    out = _copy_old_store(tmp_path)
    old = pq.read_table(OLD_STORE).to_pandas()
    code, text, err = run(["info", str(out), "--json"])
    assert code == 0, err
    d = json.loads(text)
    assert d["branches"] == len(old) and d["complete"] and d["journal"]["attempts"] > 0
    assert d["branches_by_N"] == {str(int(n)): int(c) for n, c in old["N"].value_counts().sort_index().items()}
    code, text, err = run(["info", str(out)])
    assert code == 0 and f"branches: {len(old)} at 4 of 4 points" in text, err
    figs = tmp_path / "figs"
    code, _, err = run(["plot", str(out), "-o", str(figs)])
    assert code == 0, err
    assert sorted(q.suffix for q in figs.iterdir()) == [".png"] * 4
    assert all(q.stat().st_size > 10_000 for q in figs.iterdir())
    code, text, err = run(["show", str(out), "--at", "alpha=64,C=0.3", "-o", str(tmp_path / "show.png")])
    assert code == 0, err
    here = old[(old["alpha"] == 64) & np.isclose(old["C"], 0.3)]
    assert sorted(int(line.split()[0][2:]) for line in text.splitlines() if line.startswith("N=")) == sorted(here["N"])
    assert (tmp_path / "show.png").stat().st_size > 10_000
    bnd = tmp_path / "b.parquet"
    code, text, err = run(["boundaries", str(out), "-o", str(bnd)])
    assert code == 0, err
    b = pd.read_parquet(bnd)
    assert len(b) > 0 and b["N_a"].notna().all()
    code, _, err = run(["plot", str(out), "-o", str(tmp_path / "figs2"), "--boundaries", str(bnd)])
    assert code == 0, err
    n4 = here[here["N"] == 4].sort_values("E").iloc[0]
    code, text, err = run(
        ["flow", "--from", str(out), "--at", "alpha=64,C=0.3", "--branch", "4", "--t-end", "0.01"]
        + ["-o", str(tmp_path / "f.parquet"), "-q"]
    )
    assert code == 0, err
    E0 = float(next(line for line in text.splitlines() if line.startswith("E: ")).split()[1])
    assert math.isclose(E0, n4["E"], rel_tol=1e-9), text  # it started from the stored branch


def test_show_and_flow_answer_on_the_old_state_file(tmp_path):
    doc = json.loads(OLD_STATES.read_text())
    code, text, err = run(["show", str(OLD_STATES), "-o", str(tmp_path / "s.png")])
    assert code == 0, err
    Ns = {s["summary"]["N"] for s in doc["states"]}
    assert {int(line.split()[0][2:]) for line in text.splitlines() if line.startswith("N=")} == Ns
    code, text, err = run(["flow", "--state", str(OLD_STATES), "--t-end", "0.01", "-o", str(tmp_path / "f.parquet")])
    assert code == 0, err
    assert (tmp_path / "f.parquet").exists()


def test_resuming_the_old_store_continues_and_replays_the_same_census(tmp_path):
    out = _copy_old_store(tmp_path)
    code, text, err = run(OLD_GRID + ["-q", "-o", str(out)])
    assert code == 0, err
    assert "0 solves in this run" in text, text  # the same configuration hash: every solve replayed
    new, meta = read_results(out)
    old = pq.read_table(OLD_STORE).to_pandas()
    assert meta["config_hash"] == json.loads(pq.read_schema(OLD_STORE).metadata[b"loopsweep"])["config_hash"]
    assert set(old.columns) < set(new.columns)
    key = ["i", "j", "branch"]
    a = old.sort_values(key).reset_index(drop=True)
    b = new[list(old.columns)].sort_values(key).reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b, check_dtype=False)
    assert new["dbend"].isna().all()  # solved before the column existed: null, the default
    # derived from each branch's coefficients (record.area_of_row), the old branches' included:
    # the polygon area of the embedding, Richardson-extrapolated (O(n⁻²) error) — 1e-8 is far
    # above the extrapolated polygon's error (1e-10 in the test of the column above)
    for _, b in new.iterrows():
        pb = row_params(b)
        x = np.concatenate([b["coef_h"], b["coef_k"], b["coef_c"]])

        def polygon(n, x=x, pb=pb):
            X, Y = embedding(x, pb, n)
            return 0.5 * np.sum(X * np.roll(Y, -1) - np.roll(X, -1) * Y) / np.pi

        assert b["area_enclosed"] == pytest.approx((4 * polygon(8192) - polygon(4096)) / 3, rel=1e-8)
    # a different configuration is refused in one line that names the version that wrote it
    code, _, err = run(OLD_GRID[:-2] + ["--kappa0", "2", "-j", "1", "-q", "-o", str(out)])
    _one_line(code, err, "written by loopsweep ")
    assert "results format 2" in err


def test_growing_the_old_store_keeps_its_branches(tmp_path):
    out = _copy_old_store(tmp_path)
    grown = ["--alpha", "16,32,64"] + OLD_GRID[5:]
    code, text, err = run(OLD_GRID[:3] + grown + ["-q", "-o", str(out)])
    assert code == 0, err
    new, _ = read_results(out)
    old = pq.read_table(OLD_STORE).to_pandas()
    assert sorted(new["alpha"].unique()) == [16, 32, 64]
    for _, b in old.iterrows():  # every branch of the old census is still there
        same = new[(new["alpha"] == b["alpha"]) & (new["C"] == b["C"]) & (new["N"] == b["N"])]
        assert np.isclose(same["E"], b["E"], rtol=1e-5, atol=0).sum() == 1, (b["alpha"], b["C"], b["N"])
    kept = new[new["branch_uid"].isin(old["branch_uid"])]  # found by the same solve as then
    assert len(kept) > 0 and kept["dbend"].isna().all()  # solved by c2ca47b: null
    fresh = new[new["alpha"] == 32]
    assert len(fresh) > 0 and (fresh["dbend"] == 0.0).all() and fresh["area_enclosed"].notna().all()


def test_a_later_terms_part_null_in_an_old_store_is_not_in_its_model(monkeypatch):
    """A part a later energy term adds reads as null from a store written before it: the figures'
    row check takes it as 0 (not in the model that wrote it) instead of a corrupt row, while a
    paper part that is null is still refused."""
    import pandas as pd

    from loopsweep.errors import FigureError
    from loopsweep.sweep import plane as SP

    df, meta = read_results(OLD_STORE)
    monkeypatch.setattr(SP, "ENERGY_COLUMNS", (*SP.ENERGY_COLUMNS, "E_later"))
    df = df.assign(E_later=pd.Series([None] * len(df), dtype="float64"))
    SP.check_rows(df, meta["config"]["x_axis"], meta["config"]["y_axis"], [16.0, 64.0], [0.1, 0.3])
    assert (df["E_later"] == 0.0).all()
    bad = df.assign(E_bend=np.nan)
    with pytest.raises(FigureError, match="E_bend"):
        SP.check_rows(bad, meta["config"]["x_axis"], meta["config"]["y_axis"], [16.0, 64.0], [0.1, 0.3])
