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

from loopsweep.cli import plots as F
from loopsweep.cli.plots import style
from loopsweep.core.geometry import fine_fields
from loopsweep.errors import FigureError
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


def test_census_marks_branches_found_by_deflation_only(loaded):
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
    assert "found by deflation only" in labels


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
    from loopsweep.cli.plots import flow as flow_figure

    _flow_file(tmp_path / "f.parquet")
    calls = []
    fake = lambda path, outdir, fmt, dpi: calls.append((path, outdir, fmt, dpi)) or [f"{outdir}/flow.{fmt}"]  # noqa: E731
    monkeypatch.setattr(flow_figure, "plot_flow", fake)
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
        "params": {"alpha": 64.0, "C": 0.43, "nmode": 4, "nx": 16},
    }
    t = pa.table({"t": [0.0], "snapshot": [True], "coef_h": [[1.0] * 9], "coef_k": [[1.0] * 9], "coef_c": [[0.4] * 7]})
    pq.write_table(t.replace_schema_metadata({b"loopsweep": json.dumps(meta).encode()}), tmp_path / "b.parquet")
    _one_line_error(
        *run(["plot", str(tmp_path / "b.parquet"), "-o", str(tmp_path / "o")]),
        "snapshot at t=0 has 7 coef_c coefficients, expected 9",
    )
    assert not list(tmp_path.rglob("*.png"))
