"""The model's new pieces end to end through the CLI: dbend and area as options and grid axes,
m as an integer axis, the flow's refusal of an area, boundaries and figures on such planes."""

import json

import numpy as np
import pandas as pd
import pytest
from clirun import run

SMALL = ["--nmode", "12", "--nx", "48", "-j", "1", "-q"]


def test_solve_with_a_bending_contrast_and_an_area():
    """solve --dbend / --area: converged certified minima; the area one encloses the prescribed
    area (A/π in the record, to the constraint tolerance 1e-9) and the header names both."""
    args = [
        "solve",
        "--alpha",
        "64",
        "--C",
        "0.43",
        "--dbend",
        "0.8",
        "--area",
        "0.8",
        "--seed",
        "peanut",
        "--nmode",
        "16",
    ]
    code, out, err = run([*args, "--json"])
    assert code == 0, err
    (row,) = json.loads(out)
    assert row["status"] == "converged" and row["stable"] is True
    assert row["area_enclosed"] == pytest.approx(0.8, abs=1e-9)
    code, out, err = run(args)
    assert code == 0 and "dbend=0.8" in out.splitlines()[0] and "area=0.8" in out.splitlines()[0]


@pytest.mark.parametrize("axis, values", [("dbend", "0,1.5"), ("area", "0.7,0.95")], ids=["dbend", "area"])
def test_grid_boundaries_and_plot_along_a_new_axis(tmp_path, axis, values):
    """grid X C over a new parameter stores it per point, boundaries locates along it (dE/dp by
    the envelope rule of the table), plot draws it with its TeX label."""
    out = tmp_path / f"{axis}.parquet"
    code, _, err = run(
        ["grid", axis, "C", f"--{axis}", values, "--C", "0.2,0.45", "--alpha", "64", *SMALL, "-o", str(out)]
    )
    assert code in (0, 1), err  # 1: a warm start may fail (recorded), the census is complete
    df = pd.read_parquet(out)
    assert sorted(set(df[axis])) == [float(v) for v in values.split(",")]
    if axis == "area":  # every branch encloses its point's prescribed area
        assert np.allclose(df["area_enclosed"], df["area"], atol=1e-9)
    code, _, err = run(["boundaries", str(out), "-j", "1", "-q"])
    assert code == 0, err
    code, _, err = run(["plot", str(out), "-o", str(tmp_path / "fig"), "--only", "phase", "--dpi", "40"])
    assert code == 0, err


def test_the_turning_number_is_an_integer_axis(tmp_path):
    """grid m C: m = 1 and 2 side by side, every branch at its own m (no warm start crosses m);
    a log range or a fractional m is refused in one line with exit 2."""
    out = tmp_path / "m.parquet"
    code, _, err = run(["grid", "m", "C", "--m", "1,2", "--C", "0.3,0.43", "--alpha", "64", *SMALL, "-o", str(out)])
    assert code == 0, err
    df = pd.read_parquet(out)
    assert sorted(set(df["m"])) == [1, 2]
    # no warm start crossed m: every journalled start from a branch came from a branch of its m
    j = pd.read_parquet(str(out) + ".journal")
    uid_m = dict(zip(df["branch_uid"], df["m"], strict=True))
    warm = j[j["source_uid"].notna() & j["source_uid"].isin(list(uid_m))]
    assert len(warm) and all(uid_m[u] == m for u, m in zip(warm["source_uid"], warm["m"], strict=True))
    for bad in ("1:2:2:log", "1.5,2"):
        code, _, err = run(
            ["grid", "m", "C", "--m", bad, "--C", "0.3", "--alpha", "64", *SMALL, "-o", str(tmp_path / "b.parquet")]
        )
        assert code == 2 and len(err.strip().splitlines()) == 1 and "axis m" in err


def test_flow_refuses_an_area_in_one_line(tmp_path):
    code, _, err = run(["flow", "--alpha", "64", "--C", "0.43", "--area", "0.8", "--seed", "acorn", "--t-end", "0.1",
                        "-o", str(tmp_path / "f.parquet")])  # fmt: skip
    assert code == 2 and len(err.strip().splitlines()) == 1 and "area" in err
    assert not (tmp_path / "f.parquet").exists()
