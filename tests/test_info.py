"""``loopsweep info STORE`` and ``loopsweep grids``: checked against the store's own tables
and the grid files, never against numbers copied from an earlier output."""

import json
import shutil

import pandas as pd
import pyarrow.parquet as pq
import pytest
from clirun import run

from loopsweep.sweep.grid import builtin_grids, paper_default, read_grid_file
from loopsweep.sweep.io.store import Store

# a 1 × 2 plane at N_mode = 12 with wide interfaces: a few seconds
TINY = ["grid", "alpha", "C", "--alpha", "64", "--C", "0.3,0.4", "--eps", "0.15"]
TINY += ["--nmode", "12", "--nx", "48", "--convention", "table", "-q", "--jobs", "1"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A finished tiny store, plus one journaled failure (a copy of a real attempt under a
    new key, status 'maxiter'), so that failures by status have something to count."""
    path = tmp_path_factory.mktemp("info") / "t.parquet"
    code, _, se = run(TINY + ["-o", str(path)])
    assert code == 0, se
    row = dict(next(iter(Store(path).load_attempts().values())))
    row.update(task_key="f" * 20, status="maxiter", stable=False)
    Store(path).append(99, [row])
    return path


def _meta(path):
    return json.loads(pq.read_schema(path).metadata[b"loopsweep"])


def _json(path):
    code, so, se = run(["info", str(path), "--json"])
    assert code == 0, se
    return json.loads(so)


def test_info_json_matches_the_store(store):
    d, df, meta = _json(store), pd.read_parquet(store), _meta(store)
    jr = pd.read_parquet(str(store) + ".journal")
    cfg = meta["config"]
    assert [a["name"] for a in d["axes"]] == [cfg["x_axis"], cfg["y_axis"]]
    for a, vals in zip(d["axes"], (cfg["x_values"], cfg["y_values"]), strict=True):
        assert (a["count"], a["min"], a["max"], a["values"]) == (len(vals), min(vals), max(vals), vals)
    assert d["points"] == len(cfg["x_values"]) * len(cfg["y_values"])
    assert d["fixed"] == cfg["fixed"] and d["sweep"] == cfg["sweep"]
    assert d["config_hash"] == meta["config_hash"]
    assert (d["complete"], d["passes"], d["solves_per_pass"]) == (
        meta["complete"],
        meta["passes"],
        meta["solves_per_pass"],
    )
    assert d["branches"] == len(df)
    assert d["points_with_branches"] == len(df[["i", "j"]].drop_duplicates())
    assert d["branches_by_N"] == {str(k): int(v) for k, v in df["N"].value_counts().items()}
    gs = df[df["is_ground_state"]]
    assert d["ground_states_by_N"] == {str(k): int(v) for k, v in gs["N"].value_counts().items()}
    # found_by is "seed:<name>", "neighbour" or "deflation": counted by the part before ':'
    method = df["found_by"].str.partition(":")[0]
    assert d["branches_by_method"] == {k: int(v) for k, v in method.value_counts().items()}
    assert sum(d["branches_by_method"].values()) == len(df)
    assert d["journal"]["attempts"] == len(jr)
    conv = jr["status"] == "converged"
    assert d["journal"]["minima"] == int((conv & jr["stable"]).sum())
    assert d["journal"]["saddles"] == int((conv & ~jr["stable"]).sum())
    dup = jr["status"] == "duplicate"  # warm starts stopped early in a held branch's basin
    assert d["journal"]["duplicates"] == int(dup.sum()) > 0
    assert d["journal"]["failures"] == int((~conv & ~dup).sum()) == 1
    assert d["journal"]["failures_by_status"] == {"maxiter": 1}
    checked = df["verify_status"][df["verify_status"].notna() & (df["verify_status"] != "")]
    assert d["verify"] == {k: int(v) for k, v in checked.value_counts().items()}
    assert d["versions"] == meta["versions"]
    assert (d["started"], d["finished"]) == (meta["started"], meta["finished"])


def test_info_text_is_a_few_lines_from_the_same_numbers(store):
    code, so, se = run(["info", str(store)])
    assert code == 0 and se == ""
    lines = so.strip().splitlines()
    assert len(lines) <= 10
    d, df = _json(store), pd.read_parquet(store)
    text = so
    (xa, ya) = d["axes"]
    assert f"{xa['name']} × {ya['name']} = {xa['count']} × {ya['count']} = {d['points']} points" in text
    assert f"convention {d['fixed']['convention']}, nmode {d['fixed']['nmode']}, nx {d['fixed']['nx']}" in text
    assert lines[4].startswith("complete: " if d["complete"] else "NOT complete")
    assert f"{d['passes']} pass(es), solves per pass {', '.join(map(str, d['solves_per_pass']))}" in text
    assert f"branches: {len(df)} at {d['points_with_branches']} of {d['points']} points" in text
    by_n = ", ".join(f"N={n}: {c}" for n, c in sorted(df["N"].value_counts().items()))
    assert f"by N: {by_n};" in text
    assert "found by: " + ", ".join(f"{m} {c}" for m, c in d["branches_by_method"].items()) in text
    j = d["journal"]
    assert (
        f"attempts: {j['minima']} minima, {j['saddles']} saddles, {j['duplicates']} stopped early as duplicates, "
        f"failures: {j['failures']} (maxiter 1)"
    ) in text
    assert f"loopsweep {d['versions']['loopsweep']}" in text and d["started"] in text


def test_info_of_an_unfinished_store_and_of_one_without_its_journal(store, tmp_path):
    part = tmp_path / "p.parquet"
    code, _, se = run(TINY + ["--max-passes", "1", "-o", str(part)])
    assert code == 1, se  # stopped at the pass limit
    d = _json(part)
    assert d["complete"] is False and d["passes"] == 1
    code, so, _ = run(["info", str(part)])
    assert "NOT complete: 1 pass(es)" in so
    alone = tmp_path / "alone.parquet"
    shutil.copy(store, alone)  # the branch table copied without its journal
    assert _json(alone)["journal"] is None
    code, so, _ = run(["info", str(alone)])
    assert code == 0 and "journal not present" in so and "no journal beside the file" in so


@pytest.mark.parametrize("kind", ["missing", "folder", "foreign", "garbage", "corrupt journal"])
def test_info_bad_input_is_one_line_exit_2(kind, store, tmp_path):
    target = tmp_path / "x.parquet"
    if kind == "folder":
        target.mkdir()
    elif kind == "foreign":
        pd.DataFrame({"a": [1, 2]}).to_parquet(target)
    elif kind == "garbage":
        target.write_bytes(b"not a parquet file at all")
    elif kind == "corrupt journal":
        shutil.copy(store, target)
        shutil.copytree(str(store) + ".journal", str(target) + ".journal")
        (tmp_path / "x.parquet.journal" / "part-p000-999999-1.parquet").write_bytes(b"garbage")
    code, so, se = run(["info", str(target)])
    assert code == 2 and so == ""
    assert se.startswith("loopsweep: error: ") and len(se.strip().splitlines()) == 1


def test_grids_lists_every_builtin_grid_from_its_file():
    code, so, se = run(["grids"])
    assert code == 0 and se == ""
    lines = so.strip().splitlines()
    files = builtin_grids()
    assert [ln.split()[0] for ln in lines] == list(files)
    for ln, path in zip(lines, files.values(), strict=True):
        spec = read_grid_file(path)
        nx = len(spec["axes"].get(spec["x"]) or paper_default(spec["x"]))
        ny = len(spec["axes"].get(spec["y"]) or paper_default(spec["y"]))
        assert f"{spec['x']} × {spec['y']}" in ln
        assert f"{nx} × {ny} = {nx * ny}" in ln
        assert f" {spec['params'].get('convention', 'equations')} " in ln
        assert f"nmode {spec['params'].get('nmode', 32)}" in ln
    assert "README's main-job grid" in so  # the demo's description, from its comment
    code, so, _ = run(["grids", "--json"])
    rows = json.loads(so)
    assert [r["name"] for r in rows] == list(files)
    assert all(r["size"] == r["x_count"] * r["y_count"] for r in rows)


# -- a dynamics file ------------------------------------------------------------------------------
# the same plane as TINY, matched against its store; t_end 2 keeps it to seconds (the flows need
# not be stationary: the counts are checked against the file's own rows)
DYN = ["dynamics", "alpha", "C", "--alpha", "64", "--C", "0.3,0.4", "--eps", "0.15", "--nmode", "12"]
DYN += ["--nx", "48", "--convention", "table", "--starts", "noisy:2,peanut", "--t-end", "2", "-j", "1", "-q"]


@pytest.mark.parametrize("react", [0.0, 5.0])
def test_info_of_a_dynamics_file_says_what_it_is_and_counts_its_rows(store, tmp_path, react):
    from loopsweep.sweep.dynamics import read_dynamics
    from loopsweep.sweep.io.sniff import Kind, sniff

    out = tmp_path / "d.parquet"
    extra = ["--census", str(store)] if react == 0 else ["--react", f"{react:g}"]
    code, _, se = run(DYN + extra + ["-o", str(out)])
    assert code == 0, se
    df, meta = read_dynamics(out)
    assert sniff(out) is Kind.DYNAMICS and sniff(store) is Kind.RESULTS
    d = _json(out)
    assert d["kind"] == "dynamics" and d["flows"] == len(df) == 2 * 3  # 2 points × 3 starts
    assert [a["name"] for a in d["axes"]] == ["alpha", "C"] and d["points"] == 2
    assert d["starts"] == "noisy:2,peanut" and d["starts_per_point"] == 3
    assert d["stationary"] == int(df["stationary"].sum()) and d["not_stationary"] == len(df) - d["stationary"]
    assert d["matched"] == int((df["status"] == "matched").sum())
    assert d["by_status"] == df["status"].value_counts().to_dict()
    assert d["N_end"] == {str(int(k)): int(v) for k, v in df["N_end"].value_counts().items()}  # JSON keys
    assert d["react"] == react and d["certified"] is (react == 0) and d["settings"]["t_end"] == 2
    code, so, se = run(["info", str(out)])
    assert code == 0 and se == ""
    text = so.splitlines()
    assert text[0] == f"{out}: loopsweep dynamics file (gradient-flow endpoints, one row per point and start)"
    assert "plane: alpha × C = 1 × 2 = 2 points; alpha 64 … 64, C 0.3 … 0.4" in text
    assert f"flows: 6: {d['stationary']} stationary, {d['not_stationary']} not stationary; " in so
    if react == 0:
        assert any(line.startswith("certified: endpoints polished by Newton") and str(store) in line for line in text)
    else:
        assert set(df["status"]) == {"no_energy"}
        assert "NOT certified: reaction k = 5, no energy is minimised, no census match claimed" in text
