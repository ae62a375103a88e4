"""`loopsweep barriers`: one row per (ground state, metastable branch) pair at a point, journalled
and resumable, errors as one line with exit status 2."""

import numpy as np
import pytest

from loopsweep.sweep.barriers import default_output, read_barriers
from loopsweep.sweep.io.statefile import read_states
from loopsweep.sweep.io.store import read_results
from tests.clirun import run

# two points of the (α, C) plane at N_mode 16 (table convention), the Table point among them
GRID = ["grid", "alpha", "C", "--alpha", "1024", "--C", "0.4,0.43", "--convention", "table", "--nmode", "16"]


@pytest.fixture(scope="module")
def census(tmp_path_factory):
    d = tmp_path_factory.mktemp("census")
    out = d / "r.parquet"
    code, _, se = run(GRID + ["-o", str(out), "--jobs", "1", "-q"])
    assert code == 0, se
    return out


def test_barriers_at_a_point_rows_states_and_resume(census, tmp_path):
    out = tmp_path / "t.barriers.parquet"
    st = tmp_path / "saddles.json"
    args = ["barriers", str(census), "--at", "alpha=1024,C=0.43", "-o", str(out), "--jobs", "1", "-q"]
    code, so, se = run(args + ["--states", str(st)])
    assert code == 0, se
    df, meta = read_barriers(out)
    res, _ = read_results(census)
    here = res[(res["C"] == 0.43) & res["stable"].astype(bool)]
    ground = here.sort_values("E").iloc[0]
    # one row per stable N other than the ground state's, each paired with the ground state
    assert len(df) == here["N"].nunique() - 1
    assert set(df["branch_uid_a"]) == {ground["branch_uid"]}
    assert sorted(df["N_b"]) == sorted(set(here["N"]) - {ground["N"]})
    for _, r in df.iterrows():
        b = here[here["branch_uid"] == r["branch_uid_b"]].iloc[0]
        # the ends' energies are the stored branches' (the alignment is an exact symmetry)
        assert r["E_a"] == pytest.approx(ground["E"], rel=1e-12)
        assert r["E_b"] == pytest.approx(b["E"], rel=1e-12)
        if r["status"] == "certified":
            assert r["barrier_a"] == pytest.approx(r["E_saddle"] - r["E_a"])
            assert r["barrier_b"] > 0 and r["barrier_a"] > 0
            assert r["saddle_eig0"] < 0 < r["saddle_eig1"]
            assert len(r["saddle_x"]) == 3 * 33
            assert r["path_N"][0] == ground["N"] and r["path_N"][-1] == b["N"]
    assert "certified" in set(df["status"])  # the acorn -> peanut pair at least
    # the state file holds the certified saddles, with the energies of the rows
    states = read_states(str(st))
    cert = df[df["status"] == "certified"]
    assert len(states) == len(cert)
    assert sorted(s["summary"]["E"] for s in states) == pytest.approx(sorted(cert["E_saddle"]))
    # a rerun reuses every pair from the journal and writes the same rows
    code, so2, se = run(args)
    assert code == 0, se
    assert f"0 run, {len(df)} reused" in so2
    df2, _ = read_barriers(out)
    assert np.array_equal(df2["E_saddle"].to_numpy(), df["E_saddle"].to_numpy(), equal_nan=True)


def test_bad_input_is_one_line_and_exit_2(census, tmp_path):
    code, _, se = run(["barriers", str(tmp_path / "nosuch.parquet")])
    assert code == 2 and len(se.strip().splitlines()) == 1
    code, _, se = run(["barriers", str(census), "--at", "alpha=7"])
    assert code == 2 and "alpha" in se and len(se.strip().splitlines()) == 1
    code, _, se = run(["barriers", str(census), "-o", str(census)])
    assert code == 2 and len(se.strip().splitlines()) == 1


def test_default_output_name():
    assert default_output("a/aC.parquet").name == "aC.barriers.parquet"
    assert default_output("x").name == "x.barriers.parquet"


def test_barrier_map_draws_the_lowest_certified_barriers(census, tmp_path):
    from loopsweep.plots.barriers import barrier_map

    out = tmp_path / "all.barriers.parquet"
    code, _, se = run(["barriers", str(census), "-o", str(out), "--jobs", "1", "-q"])
    assert code == 0, se
    bdf, _ = read_barriers(out)
    df, meta = read_results(census)
    m = barrier_map(df, meta, bdf)
    ok = bdf[bdf["status"] == "certified"]
    for (i, j), g in ok.groupby(["i", "j"]):
        assert m.arrays["ground"][i, j] == pytest.approx(g["barrier_a"].min())
        assert m.arrays["metastable"][i, j] == pytest.approx(g["barrier_b"].min())
    # a cell with no certified pair is left empty
    assert np.isnan(m.arrays["ground"]).sum() == m.arrays["ground"].size - ok.groupby(["i", "j"]).ngroups
    m.fig.savefig(tmp_path / "map.png")


def test_an_auto_store_pairs_branches_of_different_n_mode_at_the_finer_one(tmp_path):
    """--nmode auto stores each branch at its own N_mode (the uniform circle at 16, the acorn
    and peanut at 48 at the Table point): a pair runs at the finer of its two, both ends
    zero-padded to it, and is certified (before: a reshape error for every such pair)."""
    from loopsweep.core.state import resample
    from loopsweep.sweep.barriers import plan

    out = tmp_path / "t.parquet"
    code, _, se = run(
        ["grid", "alpha", "C", "--alpha", "1024", "--C", "0.43", "--convention", "table", "-q", "-o", str(out)]
    )
    assert code == 0, se
    df, meta = read_results(out)
    assert df.nmode.nunique() > 1  # the scene the test is about: mixed resolutions at one point
    tasks = plan(df, meta, {})
    assert tasks
    for t in tasks:
        n = t["params"]["nmode"]
        for b in t["branches"]:
            assert len(b["x"]) == 3 * (2 * n + 1)
            row = df[df.branch_uid == b["uid"]].iloc[0]
            x0 = np.concatenate([row.coef_h, row.coef_k, row.coef_c])
            # the padding is exact: restricted back to its own N_mode it is the stored state
            assert np.array_equal(resample(np.asarray(b["x"]), 2 * n + 1, int(row.nmode)), x0)
    code, so, se = run(["barriers", str(out), "-q", "-o", str(tmp_path / "b.parquet")])
    assert code == 0, se
    assert (read_barriers(tmp_path / "b.parquet")[0].status == "certified").all()
