"""`loopsweep plot` / `loopsweep show`: the content of the figures, checked against the store.

A real sweep on a tiny (α, C) grid (3 × 3 points at N_mode = 12, a few seconds) supplies the
store; edge cases are synthetic stores written through the real ``Store.write_results``.
"""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from clirun import run

from loopsweep import plots as F
from loopsweep.core.geometry import fine_fields
from loopsweep.core.params import Params
from loopsweep.errors import FigureError
from loopsweep.plots import style
from loopsweep.sweep import plane as SP
from loopsweep.sweep.io.store import Store, read_results

ALPHAS = [64.0, 256.0, 1024.0]
CS = [0.2, 0.3, 0.45]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    from loopsweep.sweep.engine import Sweep
    from loopsweep.sweep.grid import make_grid

    path = tmp_path_factory.mktemp("plots") / "tiny.parquet"
    g = make_grid(
        "alpha",
        "C",
        {"alpha": ALPHAS, "C": CS},
        {"eps": 0.15, "beta": 20, "kappa0": 3, "m": 1, "nmode": 12, "nx": 48, "convention": "table"},
    )
    with Store(path).open(g.config()) as st:
        summ = Sweep(g, st.store).run(journal=st.attempts)
    assert summ.complete
    return path


@pytest.fixture(scope="module")
def loaded(store):
    return read_results(store)


def ground_rows(df):
    g = df[df["is_ground_state"]]
    return {(int(r.i), int(r.j)): r for r in g.itertuples()}


def edges(t):
    t = np.asarray(t, float)
    mid = (t[1:] + t[:-1]) / 2
    return np.concatenate([[2 * t[0] - mid[0]], mid, [2 * t[-1] - mid[-1]]])


def write_synthetic(path, df, meta):
    """Rewrite (a modified) branch table through the real store writer."""
    rows = df.to_dict("records")
    for r in rows:
        for k, v in r.items():
            if isinstance(v, float) and v != v:  # NaN (pandas' null in int columns too) -> null
                r[k] = None
        for k in ("coef_h", "coef_k", "coef_c"):
            r[k] = [float(v) for v in r[k]]
    m = {k: v for k, v in meta.items() if k not in ("format", "version")}
    Store(path).write_results(rows, m)


# ---- 1. phase map ---------------------------------------------------------------------------
def test_phase_map_draws_one_shape_per_cell_inside_its_cell(loaded):
    df, meta = loaded
    res = F.phase_map(df, meta)
    drawn = [c for c in res.ax.collections if (c.get_gid() or "").startswith("shape ")]
    assert len(drawn) == res.n_shapes == len(ALPHAS) * len(CS)
    xe, ye = edges(np.log2(ALPHAS)), edges(CS)
    G = ground_rows(df)
    for lc in drawn:
        _, i, j = lc.get_gid().split()
        i, j = int(i), int(j)
        P = np.concatenate(lc.get_segments())
        assert xe[i] < P[:, 0].min() and P[:, 0].max() < xe[i + 1]
        assert ye[j] < P[:, 1].min() and P[:, 1].max() < ye[j + 1]
        # coloured by the stored ground state's c (mean of c at the segment ends)
        r = G[(i, j)]
        x = np.concatenate([r.coef_h, r.coef_k, r.coef_c])
        _, _, c = F.curve(x, SP.row_params(df.loc[r.Index]), F.SHAPE_POINTS)
        assert np.allclose(lc.get_array(), 0.5 * (c + np.roll(c, -1)))
    # the N = 0 cells are the shaded ones
    assert sorted(res.n0_cells) == sorted(k for k, r in G.items() if r.N == 0)


def test_boundaries_lie_on_the_edges_where_ground_N_differs(loaded):
    df, meta = loaded
    res = F.phase_map(df, meta)
    G = {k: int(r.N) for k, r in ground_rows(df).items()}
    expected = set()
    for (i, j), n in G.items():
        for nb in ((i + 1, j), (i, j + 1)):
            if nb in G and G[nb] != n:
                expected.add(((i, j), nb))
    assert len(expected) >= 3, "the tiny grid should have phase boundaries"
    assert {(s.a, s.b) for s in res.segments} == expected
    xe, ye = edges(np.log2(ALPHAS)), edges(CS)
    for s in res.segments:
        (i, j), (i2, _) = s.a, s.b
        assert s.kind == tuple(sorted((G[s.a], G[s.b])))
        if i2 == i + 1:  # vertical edge between horizontal neighbours
            assert s.p0 == pytest.approx((xe[i + 1], ye[j]), abs=1e-12)
            assert s.p1 == pytest.approx((xe[i + 1], ye[j + 1]), abs=1e-12)
        else:
            assert s.p0 == pytest.approx((xe[i], ye[j + 1]), abs=1e-12)
            assert s.p1 == pytest.approx((xe[i + 1], ye[j + 1]), abs=1e-12)
    # what is drawn is exactly these segments, one colour per kind of boundary
    colours = {}
    drawn = []
    for lc in res.ax.collections:
        gid = lc.get_gid() or ""
        if gid.startswith("boundary"):
            colours[gid] = tuple(np.round(lc.get_colors()[0], 6))
            drawn += [tuple(map(tuple, np.round(seg, 9))) for seg in lc.get_segments()]
    want = [(tuple(np.round(s.p0, 9)), tuple(np.round(s.p1, 9))) for s in res.segments]
    assert sorted(drawn) == sorted(want)
    assert len(set(colours.values())) == len(colours) == len({s.kind for s in res.segments})


def test_empty_cell_and_self_intersection_are_marked(loaded, tmp_path):
    df, meta = loaded
    d = df[~((df["i"] == 0) & (df["j"] == 0))].copy()
    k = d.index[(d["i"] == 2) & (d["j"] == 2) & d["is_ground_state"]][0]
    d.loc[k, "self_intersect"] = True
    write_synthetic(tmp_path / "s.parquet", d, meta)
    d2, m2 = read_results(tmp_path / "s.parquet")
    res = F.phase_map(d2, m2)
    assert res.n_shapes == len(ALPHAS) * len(CS) - 1
    assert res.empty_cells == [(0, 0)]
    assert all((0, 0) not in (s.a, s.b) for s in res.segments)
    assert res.self_intersecting == [(2, 2)]
    mark = [l for l in res.ax.lines if l.get_gid() == "self-intersecting"][0]
    xe, ye = edges(np.log2(ALPHAS)), edges(CS)
    x, y = mark.get_xdata()[0], mark.get_ydata()[0]
    assert xe[2] < x < xe[3] and ye[2] < y < ye[3]


# ---- 2.-4. energy fractions, census, cuts ------------------------------------------------------
def test_fraction_heatmaps_equal_the_stored_ratios(loaded):
    df, meta = loaded
    res = F.energy_fractions(df, meta)
    G = ground_rows(df)
    for key, part in (("bend", "E_bend"), ("metric", "E_metric")):
        A = res.arrays[key]
        assert A.shape == (len(ALPHAS), len(CS))
        for (i, j), r in G.items():
            assert A[i, j] == pytest.approx(getattr(r, part) / r.E, rel=1e-12)
        mesh = [c for ax in res.axes for c in ax.collections if c.get_gid() == f"heatmap {key}"][0]
        assert np.allclose(np.asarray(mesh.get_array()).reshape(len(CS), len(ALPHAS)), A.T)
    assert {(s.a, s.b) for s in res.segments} == {(s.a, s.b) for s in F.phase_map(df, meta).segments}


def test_branch_census_light_and_dark(loaded):
    df, meta = loaded
    res = F.branch_census(df, meta)
    assert sorted(res.arrays) == sorted(set(df["N"]))
    for N, A in res.arrays.items():
        for i in range(len(ALPHAS)):
            for j in range(len(CS)):
                here = df[(df["i"] == i) & (df["j"] == j)]
                ground = here[here["is_ground_state"]]["N"].iloc[0] == N
                mine = here[here["N"] == N]
                present = len(mine) > 0
                # 3: every branch of this N here failed the 2x-N_mode resolution check
                unconfirmed = present and mine["verify_status"].isin(["moved", "saddle", "failed"]).all()
                assert A[i, j] == (2 if ground else 3 if unconfirmed else 1 if present else 0)


def test_census_marks_branches_the_resolution_check_rejected(loaded):
    """A point whose only N-branch failed the 2x-N_mode check is drawn as 3 (unconfirmed) in
    the N panel, and as 1 (metastable) once confirmed; the expected codes are read off the
    frame, not off the census."""
    df, meta = loaded
    df = df.copy()
    ground_N = {(int(r.i), int(r.j)): int(r.N) for r in df[df["is_ground_state"]].itertuples()}
    per_point = df.groupby(["i", "j", "N"]).size()
    # a metastable branch alone of its N at its point, at a point whose ground state has another N
    cand = [
        k
        for k, r in df[~df["is_ground_state"]].iterrows()
        if per_point[(r["i"], r["j"], r["N"])] == 1 and ground_N[(int(r["i"]), int(r["j"]))] != int(r["N"])
    ]
    assert cand, "the tiny store has metastable branches (fixture changed?)"
    k = cand[0]
    i, j, N = int(df.loc[k, "i"]), int(df.loc[k, "j"]), int(df.loc[k, "N"])
    df["verify_status"] = "confirmed"
    before = SP.census_arrays(SP.plane(df, meta))[N]
    assert before[i, j] == 1
    for status in ("moved", "saddle", "failed"):
        df.loc[k, "verify_status"] = status
        after = SP.census_arrays(SP.plane(df, meta))[N]
        assert after[i, j] == 3
        changed = np.argwhere(after != before)
        assert changed.tolist() == [[i, j]]  # no other cell of the panel changes


def test_census_marks_branches_found_by_the_deflation_pass(loaded):
    """A branch whose found_by is "deflation" gets a ◇ marker at its cell of its N panel, and
    only there; a store without such a branch draws none (and no legend entry)."""
    df, meta = loaded
    res = F.branch_census(df, meta)
    assert res.deflated == {}
    assert not [ln for ax in res.axes.values() for ln in ax.lines if str(ln.get_gid()).startswith("deflated")]
    df = df.copy()
    k = df.index[len(df) // 2]
    i, j, N = int(df.loc[k, "i"]), int(df.loc[k, "j"]), int(df.loc[k, "N"])
    df.loc[k, "found_by"] = "deflation"
    res = F.branch_census(df, meta)
    assert list(res.deflated) == [N] and np.argwhere(res.deflated[N]).tolist() == [[i, j]]
    (ln,) = [ln for ln in res.axes[N].lines if ln.get_gid() == f"deflated {N}"]
    SP_pl = SP.plane(df, meta)
    assert np.allclose(ln.get_xydata(), [[SP_pl.xt[i], SP_pl.yt[j]]])
    others = [ln for M, ax in res.axes.items() if M != N for ln in ax.lines if str(ln.get_gid()).startswith("deflated")]
    assert not others
    labels = [t.get_text() for t in res.fig.legends[0].get_texts()]
    assert "found by the deflation pass" in labels


def test_energy_cuts_follow_the_store(loaded):
    df, meta = loaded
    res = F.energy_cuts(df, meta)
    assert res.along == "C" and res.across == "alpha"
    assert res.values == [256.0, 1024.0]  # of the defaults 128, 256, 512, 1024, those on the grid
    for a, per_n in res.curves.items():
        i = ALPHAS.index(a)
        for N, (_, E, gs) in per_n.items():
            for j in range(len(CS)):
                sel = df[(df["i"] == i) & (df["j"] == j) & (df["N"] == N)]
                if len(sel):
                    assert E[j] == pytest.approx(sel["E"].min())
                    assert gs[j] == bool(sel.sort_values("E")["is_ground_state"].iloc[0])
                else:
                    assert np.isnan(E[j])
    for ax in res.axes:
        cstar = [l for l in ax.lines if l.get_gid() == "C*"]
        assert len(cstar) == 1 and cstar[0].get_xdata()[0] == pytest.approx(1 / 3)


# ---- 5. show --------------------------------------------------------------------------------
def test_show_draws_one_column_per_branch(loaded):
    df, meta = loaded
    counts = df.groupby(["i", "j"]).size()
    (i, j) = counts.idxmax()
    assert counts.max() >= 2
    pl = SP.plane(df, meta)
    states = SP.states_at(pl, int(i), int(j))
    res = F.show_states(states, "t")
    here = df[(df["i"] == i) & (df["j"] == j)]
    assert len(res.columns) == len(here)
    assert [s.N for s in res.states] == sorted(here["N"])
    for (top, bot), st, d in zip(res.columns, res.states, res.data, strict=True):
        assert f"N={st.N}" in top.get_title().replace("$", "")
        assert len(bot.lines) >= 3  # c, κ, g
        _, h, k, c = fine_fields(st.x, st.params, 512)
        assert np.allclose(d["c"], c) and np.allclose(d["kappa"], k) and np.allclose(d["g"], h**2)
        for ln, want in zip(bot.lines[:3], (c, k, h**2), strict=True):
            assert np.allclose(ln.get_ydata(), want)
        curve = [c_ for c_ in top.collections if c_.get_gid() == "state curve"]
        assert len(curve) == 1 and np.allclose(curve[0].get_array(), 0.5 * (c + np.roll(c, -1)))
        assert f"{st.parts['E']:.4g}" in top.get_title()


def test_plot_and_show_cli(store, tmp_path):
    code, out, err = run(["plot", str(store), "-o", str(tmp_path / "figs")])
    assert code == 0, err
    paths = out.split()
    assert [p.rsplit("-", 1)[1] for p in paths] == [
        "phase_map.png",
        "energy_fractions.png",
        "branch_census.png",
        "energy_cuts.png",
    ]
    for p in paths:
        with open(p, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    code, out, err = run(
        ["plot", str(store), "-o", str(tmp_path / "svg"), "--format", "svg", "--only", "cuts", "--cut", "alpha=64"]
    )
    assert code == 0, err
    assert out.split()[0].endswith("tiny-energy_cuts.svg")
    code, out, err = run(["show", str(store), "--at", "alpha=256,C=0.3", "-o", str(tmp_path / "s.png")])
    assert code == 0, err
    df, _ = read_results(store)
    n_here = int(((df["i"] == 1) & (df["j"] == 1)).sum())
    assert len([l for l in out.splitlines() if l.startswith("N=")]) == n_here
    code, out, err = run(
        ["show", str(store), "--at", "C=0.3,alpha=256", "--branch", "2", "-o", str(tmp_path / "b.pdf")]
    )
    assert code == 0, err
    assert [l.split()[0] for l in out.splitlines() if l.startswith("N=")] == ["N=2"] * int(
        ((df["i"] == 1) & (df["j"] == 1) & (df["N"] == 2)).sum()
    )


def test_show_a_state_file(tmp_path):
    st = tmp_path / "s.json"
    code, _, err = run(["solve", "--alpha", "64", "--C", "0.5", "--nmode", "12", "--nx", "48", "--save", str(st)])
    assert code == 0, err
    code, out, err = run(["show", str(st), "-o", str(tmp_path / "s.png")])
    assert code == 0, err
    doc = json.loads(st.read_text())
    distinct = []  # same N and E to 1e-5 is one branch (the σ-shift copies of a state)
    for s in doc["states"]:
        n, e = s["summary"]["N"], s["summary"]["E"]
        if not any(n == n2 and abs(e - e2) <= 1e-5 * max(1, abs(e)) for n2, e2 in distinct):
            distinct.append((n, e))
    assert len(doc["states"]) == 4
    shown = [l for l in out.splitlines() if l.startswith("N=")]
    assert len(shown) == len(distinct)
    Ns = [int(l.split()[0][2:]) for l in shown]
    assert Ns == sorted(Ns)


# ---- bad input: one line naming the problem, exit status 2 ------------------------------------
def _one_line_error(code, out, err, needle):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("loopsweep: error: "), err
    assert needle in lines[0], lines[0]


def test_bad_stores(store, tmp_path):
    t = pq.read_table(store)
    pq.write_table(t.drop(["E_metric"]).replace_schema_metadata(t.schema.metadata), tmp_path / "cut.parquet")
    _one_line_error(*run(["plot", str(tmp_path / "cut.parquet"), "-o", str(tmp_path)]), "missing column(s) E_metric")
    pd.DataFrame({"a": [1, 2]}).to_parquet(tmp_path / "foreign.parquet")
    _one_line_error(
        *run(["plot", str(tmp_path / "foreign.parquet"), "-o", str(tmp_path)]), "not a loopsweep results file"
    )
    (tmp_path / "notes.txt").write_text("hello\n")
    _one_line_error(*run(["plot", str(tmp_path / "notes.txt"), "-o", str(tmp_path)]), "not a Parquet file")
    _one_line_error(*run(["plot", str(tmp_path / "nothere.parquet")]), "no such file")
    _one_line_error(
        *run(["show", str(tmp_path / "foreign.parquet"), "--at", "alpha=64,C=0.2"]), "not a loopsweep results file"
    )
    _one_line_error(*run(["show", str(tmp_path / "notes.txt")]), "not a loopsweep state file")
    assert not list(tmp_path.glob("*.png"))


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--at", "alpha=100,C=0.3"], "alpha=100 is not a grid value"),
        (["--at", "alpha=256,C=0.33"], "C=0.33 is not a grid value"),
        (["--at", "alpha=256"], "missing C"),
        (["--at", "kappa0=3,alpha=256,C=0.3"], ""),  # a fixed parameter at its value is accepted
        (["--at", "kappa0=2,alpha=256,C=0.3"], "kappa0 is fixed at 3"),
        (["--at", "beta2=1,alpha=256,C=0.3"], "beta2 is not an axis"),
        (["--at", "alpha=abc,C=0.3"], "is not a number"),
        (["--at", "alpha=256,C=0.3", "--branch", "6"], "no N=6 branch"),
    ],
)
def test_show_bad_points(store, tmp_path, args, needle):
    code, out, err = run(["show", str(store), "-o", str(tmp_path / "x.png")] + args)
    if needle == "":
        assert code == 0, err
    else:
        _one_line_error(code, out, err, needle)
        assert not (tmp_path / "x.png").exists()


def test_plot_bad_cut(store, tmp_path):
    _one_line_error(
        *run(["plot", str(store), "-o", str(tmp_path), "--cut", "alpha=100"]), "alpha=100 is not a grid value"
    )
    _one_line_error(*run(["plot", str(store), "-o", str(tmp_path), "--cut", "C=0.3"]), "use --cut alpha=VALUE")
    _one_line_error(*run(["plot", str(store), "-o", str(tmp_path), "--only", "maps"]), "unknown figure 'maps'")


def test_grid_values_match_to_the_digits_given():
    from loopsweep.sweep.lookup import match_value

    paper_C = [0.3 * k / (2 * np.pi) for k in range(1, 21)]
    assert match_value("C", "0.43", paper_C) == 8  # 0.4297: C_total = 2.7
    assert match_value("C", "0.4297183463", paper_C) == 8
    assert match_value("alpha", "64", [16.0, 63.999999999999986, 256.0]) == 1
    # "0.4" rounds both 0.382 and 0.4297 to one digit, but neither is within 1 % of 0.4
    with pytest.raises(Exception, match="C=0.4 is not a grid value"):
        match_value("C", "0.4", paper_C)
    with pytest.raises(Exception, match="ambiguous"):
        match_value("C", "0.43", [0.4297, 0.4302])


def test_at_values_name_a_grid_value_only_within_one_percent():
    """To the digits written is not enough: 0.4775 rounds to 0.5 at one digit but is 4.5 %
    off, so C=0.5 must not name it (it used to)."""
    from loopsweep.sweep.lookup import match_value

    grid = [0.382, 0.4775, 0.573]
    with pytest.raises(Exception, match="C=0.5 is not a grid value"):
        match_value("C", "0.5", grid)
    assert match_value("C", "0.48", grid) == 1  # 0.5 % off, and 0.4775 -> 0.48 at two digits
    assert match_value("C", "0.573", grid) == 2
    assert match_value("C", "5.73e-1", grid) == 2
    # the paper's C_total/2π grid near 0.5: 0.4775 (k = 10) and 0.5252 (k = 11)
    paper_C = [0.3 * k / (2 * np.pi) for k in range(1, 21)]
    with pytest.raises(Exception, match="C=0.5 is not a grid value"):
        match_value("C", "0.5", paper_C)
    assert match_value("C", "0.525", paper_C) == 10


# ---- flow files are handed to the flow plotter -------------------------------------------------
def _flow_file(path):
    t = pa.table({"t": [0.0, 1.0]})
    pq.write_table(t.replace_schema_metadata({b"loopsweep": json.dumps({"format": "loopsweep-flow"}).encode()}), path)


def test_flow_file_dispatch(tmp_path, monkeypatch):
    from loopsweep import api

    _flow_file(tmp_path / "f.parquet")
    calls = []
    fake = lambda path, outdir, fmt, dpi: calls.append((path, outdir, fmt, dpi)) or [f"{outdir}/flow.{fmt}"]  # noqa: E731
    monkeypatch.setattr(api, "plot_flow", fake)
    code, out, err = run(["plot", str(tmp_path / "f.parquet"), "-o", str(tmp_path / "o"), "--format", "pdf"])
    assert code == 0, err
    assert calls == [(str(tmp_path / "f.parquet"), str(tmp_path / "o"), "pdf", 130)]  # the flow default
    assert out.strip() == f"{tmp_path / 'o'}/flow.pdf"
    code, out, err = run(["plot", str(tmp_path / "f.parquet"), "-o", str(tmp_path / "o2"), "--dpi", "72"])
    assert code == 0, err
    assert calls[-1] == (str(tmp_path / "f.parquet"), str(tmp_path / "o2"), "png", 72)  # --dpi is honoured


def test_grid_command_does_not_import_matplotlib():
    code = (
        "import sys; from loopsweep.cli.main import cli; "
        "import loopsweep.sweep.engine, loopsweep.sweep.io.store; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# ---- corrupt rows, non-finite values, unwritable outputs: one line, exit 2 --------------------
def _lax_reader(monkeypatch):
    """Read stores without the store reader's own row checks, so that these tests exercise
    the figures' checks (which must hold whatever the reader lets through)."""
    from loopsweep.sweep.io import store as S

    def lax(path, columns=None):
        return pq.read_table(path).to_pandas(), S.read_meta(path)

    monkeypatch.setattr(S, "read_results", lax)


def _corrupt(df, what):
    d = df.copy()
    k = d.index[(d["i"] == 1) & (d["j"] == 2)][0]
    if what == "short":
        d.at[k, "coef_k"] = np.asarray(d.at[k, "coef_k"])[:-3]
    elif what == "long":
        d.at[k, "coef_c"] = np.concatenate([d.at[k, "coef_c"], [0.0, 0.0]])
    elif what == "nan_coef":
        c = np.array(d.at[k, "coef_h"], float)
        c[2] = np.nan
        d.at[k, "coef_h"] = c
    elif what == "nan_E":
        d.loc[k, "E"] = np.nan
    elif what == "inf_part":
        d.loc[k, "E_well"] = np.inf
    return d, k


CORRUPTIONS = [
    ("short", "coef_k has 22 coefficients, expected 25"),
    ("long", "coef_c has 27 coefficients"),
    ("nan_coef", "non-finite coef_h"),
    ("nan_E", "E = nan"),
    ("inf_part", "E_well = inf"),
]


@pytest.mark.parametrize("what,needle", CORRUPTIONS)
def test_plane_refuses_rows_it_cannot_draw(loaded, what, needle):
    df, meta = loaded
    d, k = _corrupt(df, what)
    where = f"alpha=256, C=0.45 (branch {int(d.loc[k, 'branch'])}, N={int(d.loc[k, 'N'])})"
    with pytest.raises(FigureError, match="corrupt row at ") as e:
        SP.plane(d, meta)
    assert where in str(e.value) and needle in str(e.value)
    for fn in (F.phase_map, F.energy_fractions, F.branch_census, F.energy_cuts):
        with pytest.raises(FigureError):
            fn(d, meta)


@pytest.mark.parametrize("what,needle", CORRUPTIONS)
def test_plot_and_show_refuse_corrupt_stores(loaded, tmp_path, monkeypatch, what, needle):
    df, meta = loaded
    d, _ = _corrupt(df, what)
    t = pa.Table.from_pandas(d, preserve_index=False)
    md = {b"loopsweep": json.dumps(meta).encode()}
    bad = tmp_path / "bad.parquet"
    pq.write_table(t.replace_schema_metadata(md), bad)
    _lax_reader(monkeypatch)
    _one_line_error(*run(["plot", str(bad), "-o", str(tmp_path / "figs")]), needle)
    _one_line_error(*run(["show", str(bad), "--at", "alpha=64,C=0.2", "-o", str(tmp_path / "s.png")]), needle)
    assert not list(tmp_path.rglob("*.png"))
    monkeypatch.undo()  # the store reader proper refuses these too (in its own words)
    code, _, err = run(["plot", str(bad), "-o", str(tmp_path / "figs")])
    assert code == 2 and err.count("\n") == 1, err


def test_fmt_of_a_non_finite_number_is_text():
    assert style.math_num(float("nan")) == r"\mathrm{nan}" and style.math_num(float("inf")) == r"\mathrm{inf}"


def test_show_refuses_non_finite_states(tmp_path, monkeypatch):
    st = tmp_path / "s.json"
    code, _, err = run(
        [
            "solve",
            "--alpha",
            "64",
            "--C",
            "0.5",
            "--nmode",
            "8",
            "--nx",
            "32",
            "--seed",
            "peanut",
            "--seed",
            "acorn",
            "--save",
            str(st),
        ]
    )
    assert code == 0, err
    doc = json.loads(st.read_text())
    doc["states"][1]["summary"]["E"] = float("nan")
    (tmp_path / "nanE.json").write_text(json.dumps(doc))
    _one_line_error(
        *run(["show", str(tmp_path / "nanE.json"), "-o", str(tmp_path / "a.png")]),
        "state 1 (seed acorn) at alpha=64, C=0.5 has non-finite E",
    )
    del doc["states"][1]["summary"]["E"]  # E recomputed from the coefficients ...
    doc["states"][1]["x"][4] = float("nan")  # ... which are NaN
    (tmp_path / "nanx.json").write_text(json.dumps(doc))
    _one_line_error(*run(["show", str(tmp_path / "nanx.json"), "-o", str(tmp_path / "b.png")]), "nanx.json: state 1")
    # whatever the state-file reader lets through, show checks the coefficients itself
    from loopsweep.sweep.io import statefile

    real = statefile.read_states

    def lax(path):
        out = real(str(st))
        out[0]["x"] = out[0]["x"].copy()
        out[0]["x"][3] = np.nan
        return out

    monkeypatch.setattr(statefile, "read_states", lax)
    _one_line_error(
        *run(["show", str(st), "-o", str(tmp_path / "c.png")]),
        "state 0 (seed peanut) at alpha=64, C=0.5 has non-finite coefficients",
    )
    assert not list(tmp_path.glob("*.png"))


def test_unwritable_figure_paths(store, tmp_path):
    (tmp_path / "afile").write_text("not a folder\n")
    _one_line_error(
        *run(["plot", str(store), "-o", str(tmp_path / "afile" / "figs")]),
        f"-o {tmp_path / 'afile' / 'figs'}: cannot create the folder",
    )
    _one_line_error(
        *run(["show", str(store), "--at", "alpha=64,C=0.2", "-o", str(tmp_path / "nothere" / "x.png")]),
        f"the folder {tmp_path / 'nothere'} does not exist",
    )
    # a figure path taken by a folder: savefig's OSError becomes one line naming the path
    (tmp_path / "out" / "tiny-phase_map.png").mkdir(parents=True)
    _one_line_error(
        *run(["plot", str(store), "-o", str(tmp_path / "out"), "--only", "phase"]),
        f"cannot write {tmp_path / 'out' / 'tiny-phase_map.png'}",
    )
    assert (tmp_path / "afile").read_text() == "not a folder\n"


def test_flow_files_of_another_version_or_with_bad_snapshots(tmp_path):
    _flow_file(tmp_path / "old.parquet")  # format only: no version
    _one_line_error(
        *run(["plot", str(tmp_path / "old.parquet"), "-o", str(tmp_path / "o")]),
        "flow file version None is not supported",
    )
    meta = {
        "format": "loopsweep-flow",
        "version": 1,
        "flow": {"M": 1.0},
        # every parameter, as a flow file holds them (a missing one is an error of its own)
        "params": Params(alpha=64.0, C=0.43, nmode=4, nx=16).to_dict(),
    }
    t = pa.table({"t": [0.0], "snapshot": [True], "coef_h": [[1.0] * 9], "coef_k": [[1.0] * 9], "coef_c": [[0.4] * 7]})
    pq.write_table(t.replace_schema_metadata({b"loopsweep": json.dumps(meta).encode()}), tmp_path / "b.parquet")
    _one_line_error(
        *run(["plot", str(tmp_path / "b.parquet"), "-o", str(tmp_path / "o")]),
        "snapshot at t=0 has 7 coef_c coefficients, expected 9",
    )
    assert not list(tmp_path.rglob("*.png"))


# ---- issue 13: refined boundaries, existence limits, the sharp-interface prediction ------------
def _lerp(axis, a, b, t):
    return a * (b / a) ** t if axis == "alpha" else a + t * (b - a)


def synthetic_boundaries(df, meta, drop=0):
    """Rows of the boundaries schema for the store: a located point on every cell-edge boundary but
    the ``drop``-th (at s = 0.3 or 0.7, crossings and every third a stability limit, E = the end a
    ground state's E) and an existence limit at s = 0.5 on every segment where an N appears."""
    pl = SP.plane(df, meta)
    rows = []
    for n, s in enumerate(SP.boundaries(pl)):
        if n == drop:
            continue
        (ia, ja), (ib, jb) = s.a, s.b
        axis = pl.x_axis if ja == jb else pl.y_axis
        t = 0.3 + 0.4 * (n % 2)
        xa, ya, xb, yb = pl.xv[ia], pl.yv[ja], pl.xv[ib], pl.yv[jb]
        E = float(pl.ground_row(ia, ja)["E"])
        rows.append(
            dict(kind="crossing" if n % 3 else "stability_limit", source="ground", axis=axis, i_a=ia, j_a=ja,
                 i_b=ib, j_b=jb, x_a=xa, y_a=ya, x_b=xb, y_b=yb, s=t, x=_lerp(pl.x_axis, xa, xb, t),
                 y=_lerp(pl.y_axis, ya, yb, t), N_a=int(pl.ground[ia, ja]), N_b=int(pl.ground[ib, jb]), E_a=E,
                 E_b=E, iterations=3, wall_s=0.1, status="ok", message="synthetic")
        )  # fmt: skip
    for N, A in SP.census_arrays(pl).items():
        nx, ny = A.shape
        for i in range(nx):
            for j in range(ny):
                for i2, j2 in ((i + 1, j), (i, j + 1)):
                    if i2 < nx and j2 < ny and (A[i, j] > 0) != (A[i2, j2] > 0):
                        axis = pl.x_axis if j == j2 else pl.y_axis
                        xa, ya, xb, yb = pl.xv[i], pl.yv[j], pl.xv[i2], pl.yv[j2]
                        rows.append(
                            dict(kind="existence_limit", source="metastable", axis=axis, i_a=i, j_a=j, i_b=i2,
                                 j_b=j2, x_a=xa, y_a=ya, x_b=xb, y_b=yb, s=0.5, x=_lerp(pl.x_axis, xa, xb, 0.5),
                                 y=_lerp(pl.y_axis, ya, yb, 0.5), N_a=N, N_b=None, E_a=1.0, E_b=None,
                                 limited="a" if A[i, j] > 0 else "b", iterations=1, wall_s=0.0, status="ok",
                                 message="synthetic")
                        )  # fmt: skip
    return rows


def write_boundaries_file(path, rows, meta, config_hash=None):
    from loopsweep.sweep.io.boundaries import make_meta, write_boundaries

    h = meta["config_hash"] if config_hash is None else config_hash
    write_boundaries(path, rows, make_meta("x", h, meta["x_axis"], meta["y_axis"], meta["x_values"],
                                           meta["y_values"], 1e-4))  # fmt: skip


def bframe(rows):
    from loopsweep.sweep.io.boundaries import COLUMNS

    return pd.DataFrame([{c: r.get(c) for c in COLUMNS} for r in rows], columns=COLUMNS)


def test_refined_boundaries_pass_through_the_located_points(loaded):
    df, meta = loaded
    pl = SP.plane(df, meta)
    rows = synthetic_boundaries(df, meta, drop=0)
    segs = SP.boundaries(pl)
    loc = SP.refined_boundaries(pl, bframe(rows))
    ground = [r for r in rows if r["source"] == "ground"]
    # every located pair is refined, the dropped one keeps its cell-edge step
    assert loc.refined == {((r["i_a"], r["j_a"]), (r["i_b"], r["j_b"])) for r in ground}
    assert [(s.a, s.b) for s in loc.steps] == [(segs[0].a, segs[0].b)]
    ends = [tuple(np.round(p, 12)) for ls in loc.links.values() for seg in ls for p in seg]
    for r in ground:
        kind = tuple(sorted((r["N_a"], r["N_b"])))
        P = (np.log2(r["x"]), r["y"])  # α is drawn on a log₂ axis
        got = loc.points[kind][r["kind"]]
        assert np.any(np.all(np.isclose(got, P, rtol=0, atol=1e-12), axis=1))
        # each located point is on the curve: an end of at least one of its kind's links
        assert ends.count(tuple(np.round(P, 12))) >= 1
        assert any(np.allclose(p, P, atol=1e-12) for seg in loc.links[kind] for p in seg)
    # a row whose pair of N disagrees with the plane's ground states is not used: a step again
    bad = [dict(r) for r in ground]
    bad[0]["N_b"] = 6
    loc2 = SP.refined_boundaries(pl, bframe(bad))
    first = ((bad[0]["i_a"], bad[0]["j_a"]), (bad[0]["i_b"], bad[0]["j_b"]))
    assert first not in loc2.refined and first in {(s.a, s.b) for s in loc2.steps}
    # nothing located (only not_found rows): every segment stays a step
    nf = [dict(r, kind="not_found", s=None, x=None, y=None) for r in ground]
    assert SP.refined_boundaries(pl, bframe(nf)).steps == segs


def test_plaquette_links_join_two_points_and_reach_the_border():
    # a 2 × 2 plane, one vertical boundary: the left column N = 0, the right one N = 4
    xv, yv = np.array([1.0, 2.0]), np.array([0.2, 0.4])
    pl = SP.Plane(None, {}, "kappa0", "C", xv, yv, {}, np.array([[0, 0], [4, 4]]), {}, True)
    pts = {((0, 0), (1, 0)): ((0, 4), (1.3, 0.2)), ((0, 1), (1, 1)): ((0, 4), (1.6, 0.4))}
    links = SP._links(pl, pts, {})
    xe, ye = SP.cell_edges(xv), SP.cell_edges(yv)
    # the straight link through the plaquette, and a stub from each point to the border it faces
    assert ((0, 4), (1.3, 0.2), (1.6, 0.4)) in links
    assert ((0, 4), (1.3, 0.2), (1.3, ye[0])) in links and ((0, 4), (1.6, 0.4), (1.6, ye[-1])) in links
    assert len(links) == 3
    # with one pair left as a step, the located point joins the plaquette centre (the step's end)
    links = SP._links(pl, dict(list(pts.items())[:1]), {((0, 1), (1, 1)): (0, 4)})
    assert ((0, 4), (1.3, 0.2), (xe[1], ye[1])) in links


def test_figures_draw_refined_boundaries_limits_and_crossings(loaded):
    df, meta = loaded
    pl = SP.plane(df, meta)
    rows = synthetic_boundaries(df, meta, drop=0)
    b = bframe(rows)
    loc = SP.refined_boundaries(pl, b)
    res = F.phase_map(df, meta, bounds=b)
    drawn = {c.get_gid(): c for c in res.ax.collections}
    for k, ls in loc.links.items():
        assert np.allclose(np.asarray(drawn[f"refined {k}"].get_segments()), np.asarray(ls))
    steps = [seg for k, c in drawn.items() if k.startswith("boundary ") for seg in c.get_segments()]
    assert np.allclose(np.asarray(steps), [[s.p0, s.p1] for s in loc.steps])
    fr = F.energy_fractions(df, meta, bounds=b)
    assert fr.located.refined == loc.refined
    # the census: each N's existence limits at the located points
    ce = F.branch_census(df, meta, bounds=b)
    ex = [r for r in rows if r["kind"] == "existence_limit"]
    for N, lim in ce.limits.items():
        want = sorted((np.log2(r["x"]), r["y"]) for r in ex if r["N_a"] == N)
        assert np.allclose(sorted(map(tuple, lim.points)), want)
        line = [ln for ln in ce.axes[N].lines if ln.get_gid() == f"existence points {N}"][0]
        assert np.allclose(sorted(zip(line.get_xdata(), line.get_ydata(), strict=True)), want)
    assert set(ce.limits) == {r["N_a"] for r in ex}
    # the cuts: the crossings along C at each cut's α, drawn at (C, E)
    cu = F.energy_cuts(df, meta, bounds=b)
    for ax, v in zip(cu.axes, cu.values, strict=True):
        want = sorted(
            (r["y"], r["E_a"], r["kind"]) for r in rows if r["source"] == "ground" and r["axis"] == "C" and r["x"] == v
        )
        assert sorted((d["at"], d["E"], d["kind"]) for d in cu.marks[v]) == want
        for kind in ("crossing", "stability_limit"):
            ln = [x for x in ax.lines if x.get_gid() == f"located {kind}"]
            pts = sorted((a, e) for a, e, k in want if k == kind)
            got = sorted(zip(*(ln[0].get_data() if ln else ([], [])), strict=True))
            assert np.allclose(np.asarray(got, float).reshape(-1, 2), np.asarray(pts, float).reshape(-1, 2))


def test_sharp_prediction_on_the_phase_map_and_the_cuts(loaded):
    from loopsweep.core.sharp import boundary_C

    df, meta = loaded
    res = F.phase_map(df, meta, sharp=True)
    C_lo, C_hi = boundary_C(0.15)  # the store's ε
    ye = edges(CS)
    want = [c for c in (C_lo, C_hi) if ye[0] <= c <= ye[-1]]
    assert want, "the tiny grid should hold the predicted boundary"
    assert [float(P[0, 1]) for P in res.sharp_lines] == pytest.approx(want)
    assert all(np.all(P[:, 1] == P[0, 1]) for P in res.sharp_lines)  # a line across the plane at fixed C
    drawn = [ln for ln in res.ax.lines if ln.get_gid() == "sharp N=0|4"]
    assert len(drawn) == len(want)
    # the same limit at the store's β = 20: on every point of the curve (α = 2^x) E_0 = E_4
    from loopsweep.core.params import Params
    from loopsweep.core.sharp import energy_sharp_stretched

    assert res.sharp_beta_lines
    for P in res.sharp_beta_lines:
        assert np.all(np.diff(P[:, 0]) > 0) and ye[0] <= P[:, 1].min() and P[:, 1].max() <= ye[-1]
        for t, C in P[::5]:
            q = Params(alpha=2.0**t, beta=20, eps=0.15, kappa0=3, m=1, C=C, convention="table")
            e0, e4 = energy_sharp_stretched(0, q), energy_sharp_stretched(4, q)
            assert e0 - e4 == pytest.approx(0.0, abs=1e-9 * abs(e4))  # Brent to 1e-12 in C
    assert len([ln for ln in res.ax.lines if ln.get_gid() == "sharp N=0|4 beta"]) == len(res.sharp_beta_lines)
    cu = F.energy_cuts(df, meta, sharp=True)
    for ax, v in zip(cu.axes, cu.values, strict=True):
        for N in (0, 4):
            C, E = cu.sharp[v][N]
            # table convention (E_bend = ∫u², no ½), L = 2π, λ = m − κ0C, γ = αε/(6√2)
            bend = 2 * np.pi * (1 - 3 * C) ** 2
            extra = v * 2 * np.pi * 0.25 * C**2 * (1 - C) ** 2 if N == 0 else 4 * v * 0.15 / (6 * np.sqrt(2))
            assert E == pytest.approx(bend + extra, rel=1e-12)
            ln = [x for x in ax.lines if x.get_gid() == f"sharp N={N}"][0]
            assert np.allclose(ln.get_ydata(), E)


def test_plot_picks_up_its_boundaries_file_and_only_its_own(store, tmp_path):
    import shutil

    from loopsweep.sweep.io.boundaries import default_output

    res = tmp_path / "s.parquet"
    shutil.copy(store, res)
    df, meta = read_results(res)

    def render(name, *extra):
        code, out, err = run(["plot", str(res), "-o", str(tmp_path / name), "--only", "fractions", *extra])
        assert code == 0, err
        return (tmp_path / name / "s-energy_fractions.png").read_bytes(), err

    plain, _ = render("plain")
    bfile = default_output(res)
    # a file that locates nothing changes nothing: the figure is byte-identical
    nf = [dict(r, kind="not_found", s=None, x=None, y=None) for r in synthetic_boundaries(df, meta)]
    write_boundaries_file(bfile, nf, meta)
    assert render("nf")[0] == plain
    # the default-named file of this RESULTS is drawn; --no-boundaries ignores it
    write_boundaries_file(bfile, synthetic_boundaries(df, meta), meta)
    refined, err = render("refined")
    assert refined != plain and "warning" not in err
    assert render("ignored", "--no-boundaries")[0] == plain
    # a file at the default name located from another results file is ignored, with a warning
    write_boundaries_file(bfile, synthetic_boundaries(df, meta), meta, config_hash="0" * 16)
    other, err = render("foreign")
    assert other == plain and "warning: ignoring" in err and "config_hash" in err
    # ... and refused when named
    _one_line_error(
        *run(["plot", str(res), "-o", str(tmp_path / "x"), "--only", "fractions", "--boundaries", str(bfile)]),
        "not the boundaries of",
    )
    _one_line_error(*run(["plot", str(res), "-o", str(tmp_path / "y"), "--boundaries", str(res)]), "boundaries file")
    # --boundaries FILE at another name is drawn
    named = tmp_path / "elsewhere.parquet"
    write_boundaries_file(named, synthetic_boundaries(df, meta), meta)
    assert render("named", "--boundaries", str(named))[0] == refined


def test_sharp_boundary_on_other_planes():
    from loopsweep.core.sharp import boundary_C

    def pl(xa, ya, xv, yv, fixed):
        return SP.Plane(None, {}, xa, ya, np.asarray(xv, float), np.asarray(yv, float), fixed, np.zeros((2, 2)), {}, 1)

    # (α, κ0) at fixed C and ε: the prediction depends on neither axis, nothing to draw
    assert SP.sharp_boundary(pl("alpha", "kappa0", [1, 4], [2, 3], {"C": 0.3, "eps": 0.05})) == []
    # (ε, C): two curves C_lo(ε), C_hi(ε) where they lie on the plane
    lines = SP.sharp_boundary(pl("eps", "C", [0.02, 0.1], [0.05, 0.95], {}))
    assert len(lines) == 2
    for r, P in enumerate(lines):
        assert np.allclose(P[:, 1], [boundary_C(e)[r] for e in P[:, 0]], rtol=0, atol=1e-14)
    # (ε, κ0) at fixed C: the line ε = 3√2π W(C), where W(C) = √2ε/(6π)
    (P,) = SP.sharp_boundary(pl("eps", "kappa0", [0.01, 0.1], [2, 4], {"C": 0.15}))
    assert P[0, 0] == P[1, 0] and boundary_C(P[0, 0])[0] == pytest.approx(0.15, rel=1e-12)


def test_sharp_boundary_with_a_bending_contrast():
    """On a (Δb, C) plane the predicted N = 0|4 boundary is ``boundary_C_bend`` at every Δb
    drawn (Brent's roots to 1e-12; atol 1e-10), not ``boundary_C(ε)``, which ignores the
    bending terms (they cancel only at Δb = 0)."""
    from loopsweep.core.params import Params
    from loopsweep.core.sharp import boundary_C, boundary_C_bend

    fixed = {"alpha": 1024.0, "beta": 20.0, "eps": 0.05, "kappa0": 3.0, "m": 1, "convention": "table"}
    plane = SP.Plane(
        None, {}, "dbend", "C", np.array([0.0, 2.0]), np.array([0.05, 0.95]), fixed, np.zeros((2, 2)), {}, 1
    )
    lines = SP.sharp_boundary(plane)
    assert lines, "a (dbend, C) plane draws the bending-aware prediction"
    for P in lines:
        for db, c in P:
            roots = boundary_C_bend(Params(**fixed, dbend=float(db)))
            assert min(abs(c - r) for r in roots) <= 1e-10
    # unlike boundary_C(ε)'s flat lines, the prediction moves with Δb (by ≳ 0.01 in C over 0..2)
    assert max(float(np.ptp(P[:, 1])) for P in lines) > 1e-2
    assert all(0.0 < c < 1.0 for P in lines for c in P[:, 1])
    assert len(boundary_C(0.05)) == 2  # the flat lines exist at this ε: the plane drew others


def test_area_map_draws_each_ground_states_enclosed_area(loaded):
    """The area figure (registered in ``plots.FIGURES``, drawn only when named): each cell is its
    ground state's A/π, checked against an independent shoelace polygon of the state's drawn
    curve (``geometry.embedding`` on 4096 points: the polygon's error ~(2π/4096)² ≈ 2e-6 relative,
    hence rel 1e-4)."""
    from loopsweep import plots
    from loopsweep.core.geometry import embedding
    from loopsweep.sweep.plane import row_params, state_x

    df, meta = loaded
    assert not plots.FIGURES["area"].default and "area" in plots.FIGURES
    res = plots.FIGURES["area"].draw(df, meta, None, False, None)
    for i, j in ground_rows(df):
        row = df.loc[(df.i == i) & (df.j == j) & df.is_ground_state].iloc[0]
        X, Y = embedding(state_x(row), row_params(row), m=4096)
        shoelace = 0.5 * float(np.sum(X * np.roll(Y, -1) - np.roll(X, -1) * Y)) / np.pi
        assert res.array[i, j] == pytest.approx(shoelace, rel=1e-4)
