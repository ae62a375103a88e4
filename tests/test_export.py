"""`loopsweep export`: CSV, NetCDF and plain Parquet of a results store, each read back against
the store (the same N and E at every point), and the outputs it refuses."""

import json
import sys

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from clirun import run

from loopsweep.sweep.io.store import read_results

TINY = ["grid", "alpha", "C", "--alpha", "16,64", "--C", "0.3,0.4", "--eps", "0.15", "--nmode", "12"]
TINY += ["--nx", "48", "--convention", "table", "-j", "1", "-q"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "S.parquet"
    code, _, err = run([*TINY, "-o", str(path)])
    assert code == 0, err
    return path


def _key(df):
    return df.sort_values(["i", "j", "E"], kind="stable").reset_index(drop=True)


def test_csv_round_trip(store, tmp_path):
    out = tmp_path / "b.csv"
    code, _, err = run(["export", str(store), "-o", str(out)])
    assert code == 0, err
    df, _ = read_results(store)
    back = pd.read_csv(out)
    a, b = _key(df), _key(back)
    assert len(a) == len(b) > 0
    assert (a[["i", "j", "N"]].to_numpy() == b[["i", "j", "N"]].to_numpy()).all()
    np.testing.assert_allclose(b["E"], a["E"], rtol=1e-15)  # written at full precision
    coef = [json.loads(t) for t in b["coef_c"]]  # the coefficient lists as JSON text
    np.testing.assert_array_equal(np.array(coef[0]), np.asarray(a["coef_c"][0]))
    code, _, _ = run(["export", str(store), "-o", str(out), "--force", "--no-coefficients"])
    assert code == 0
    assert not {"coef_h", "coef_k", "coef_c"} & set(pd.read_csv(out).columns)


def test_netcdf_round_trip_on_the_grid_axes(store, tmp_path):
    xr = pytest.importorskip("xarray")
    out = tmp_path / "c.nc"
    code, _, err = run(["export", str(store), "-o", str(out)])
    assert code == 0, err
    df, meta = read_results(store)
    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert ds["ground_N"].dims == ("alpha", "C") and ds["N"].dims == ("alpha", "C", "branch")
        np.testing.assert_array_equal(ds["alpha"].values, meta["x_values"])
        np.testing.assert_array_equal(ds["C"].values, meta["y_values"])
        assert json.loads(ds.attrs["loopsweep"])["config_hash"] == meta["config_hash"]
        g = df[df["is_ground_state"]]
        assert len(g) == ds["ground_N"].size  # every point of the tiny grid has a ground state
        for r in g.itertuples():
            assert int(ds["ground_N"][r.i, r.j]) == r.N
            assert float(ds["ground_E"][r.i, r.j]) == r.E
        for (i, j), rows in df.groupby(["i", "j"]):
            rows = rows.sort_values("E", kind="stable")
            k = len(rows)
            assert int(ds["n_branches"][i, j]) == k
            np.testing.assert_array_equal(ds["E"][i, j, :k].values, rows["E"].to_numpy())
            np.testing.assert_array_equal(ds["N"][i, j, :k].values, rows["N"].to_numpy())
            assert (ds["N"][i, j, k:].values == -1).all()


def test_parquet_is_a_plain_copy_of_the_branch_table(store, tmp_path):
    out = tmp_path / "p.parquet"
    assert run(["export", str(store), "-o", str(out)])[0] == 0
    t = pq.read_table(out)
    assert not t.schema.metadata  # no loopsweep (nor pandas) metadata
    df, _ = read_results(store)
    assert t.num_rows == len(df) and t.column_names == list(df.columns)
    code, _, err = run(["info", str(out)])
    assert code == 2  # not a loopsweep store any more


def test_refusals(store, tmp_path):
    code, _, err = run(["export", str(store), "-o", str(tmp_path / "x.txt")])
    assert code == 2 and "choose the format by the suffix" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "x.csv").write_text("mine\n")
    code, _, err = run(["export", str(store), "-o", str(tmp_path / "x.csv")])
    assert code == 2 and "--force" in err
    assert (tmp_path / "x.csv").read_text() == "mine\n"
    code, _, err = run(["export", str(tmp_path / "none.parquet"), "-o", str(tmp_path / "y.csv")])
    assert code == 2 and not (tmp_path / "y.csv").exists()


def test_netcdf_without_xarray_names_the_extra(store, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)  # as if it were not installed
    code, _, err = run(["export", str(store), "-o", str(tmp_path / "z.nc")])
    assert code == 2 and "loopsweep[export]" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("name", ["out.csv", "out.nc", "out", "out.parquet.tmp"])
def test_grid_refuses_an_output_that_is_not_parquet(tmp_path, name):
    code, _, err = run([*TINY, "-o", str(tmp_path / name)])
    assert code == 2 and "loopsweep export" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []
