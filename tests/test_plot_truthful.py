"""The figures draw what the files hold: every located crossing on the phase and fraction maps (a
phase the grid misses between two grid points included); ΔE to the ground state in the energy
cuts; the concentration colour map and a colour bar on the flow figure; true-scale shapes.

A real sweep on a tiny (α, C) grid (3 × 3 points at N_mode = 12, a few seconds) supplies the
branches; the boundaries are rows of the boundaries file's schema written here, so that the test
knows every located point independently of the code that draws it.
"""

import re

import numpy as np
import pandas as pd
import pytest

from loopsweep import plots as F
from loopsweep.sweep import plane as SP
from loopsweep.sweep.io.boundaries import COLUMNS
from loopsweep.sweep.io.store import Store, read_results

ALPHAS = [64.0, 256.0, 1024.0]
CS = [0.2, 0.3, 0.45]
# the drawn links pass through the located points themselves: a point is "on" the figure's
# boundary geometry when it is within float rounding of it (plot coordinates are O(10))
ON_CURVE = 1e-9


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    from loopsweep.sweep.engine import Sweep
    from loopsweep.sweep.grid import make_grid

    path = tmp_path_factory.mktemp("truthful") / "tiny.parquet"
    g = make_grid(
        "alpha",
        "C",
        {"alpha": ALPHAS, "C": CS},
        {"eps": 0.15, "beta": 20, "kappa0": 3, "m": 1, "nmode": 12, "nx": 48, "convention": "table"},
    )
    with Store(path).open(g.config()) as st:
        assert Sweep(g, st.store).run(journal=st.attempts).complete
    return path


@pytest.fixture(scope="module")
def loaded(store):
    return read_results(store)


def bframe(rows):
    return pd.DataFrame([{c: r.get(c) for c in COLUMNS} for r in rows], columns=COLUMNS)


def _lerp(axis, a, b, t):
    return a * (b / a) ** t if axis == "alpha" else a + t * (b - a)


def _row(pl, a, b, s, kind, na, nb):
    (ia, ja), (ib, jb) = a, b
    xa, ya, xb, yb = pl.xv[ia], pl.yv[ja], pl.xv[ib], pl.yv[jb]
    return dict(kind=kind, source="ground", axis=pl.x_axis if ja == jb else pl.y_axis, i_a=ia, j_a=ja, i_b=ib,
                j_b=jb, x_a=xa, y_a=ya, x_b=xb, y_b=yb, s=s, x=_lerp(pl.x_axis, xa, xb, s),
                y=_lerp(pl.y_axis, ya, yb, s), N_a=na, N_b=nb, E_a=1.0, E_b=1.0, iterations=3, wall_s=0.1,
                status="ok", message="synthetic")  # fmt: skip


def sliver_boundaries(pl):
    """A located point on every cell-edge boundary of the plane: on every other one a phase the grid
    misses (two crossings, N_a -> o -> N_b, o the N of {0, 2, 4} that is neither, as ``boundaries``
    writes them for a sliver), on the others one crossing (every third a stability limit)."""
    rows = []
    for n, s in enumerate(SP.boundaries(pl)):
        na, nb = int(pl.ground[s.a]), int(pl.ground[s.b])
        if n % 2 == 0:
            (o,) = {0, 2, 4} - {na, nb}
            rows += [_row(pl, s.a, s.b, 0.35, "crossing", na, o), _row(pl, s.a, s.b, 0.7, "crossing", o, nb)]
        else:
            rows.append(_row(pl, s.a, s.b, 0.5, "stability_limit" if n % 3 == 0 else "crossing", na, nb))
    return rows


def _distance(P, segs) -> float:
    """The distance from the point P to the nearest of the segments segs ((m, 2, 2); inf if none)."""
    S = np.asarray(segs, float).reshape(-1, 2, 2)
    if not len(S):
        return np.inf
    a, d = S[:, 0], S[:, 1] - S[:, 0]
    # the foot of the perpendicular from P on each segment, clamped to its ends
    t = np.clip(np.einsum("ij,ij->i", P - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
    return float(np.min(np.hypot(*(a + t[:, None] * d - P).T)))


def _gid(artist) -> str:
    """An artist's gid with a pair of N spelt as plain integers ("refined (0, 4)", whichever integer
    type the figure's code used)."""
    return re.sub(r"np\.int\d+\((-?\d+)\)", r"\1", str(artist.get_gid()))


def _plot_point(r):
    return np.array([np.log2(r["x"]), r["y"]])  # α is drawn on a log₂ axis


def test_every_located_crossing_appears_in_the_phase_map_and_the_fraction_map(loaded):
    df, meta = loaded
    pl = SP.plane(df, meta)
    rows = sliver_boundaries(pl)
    assert any(r["N_a"] != pl.ground[r["i_a"], r["j_a"]] for r in rows), "no sliver made (grid changed?)"
    b = bframe(rows)
    res = F.phase_map(df, meta, bounds=b)
    drawn = {_gid(c): c.get_segments() for c in res.ax.collections if hasattr(c, "get_segments")}
    fr = F.energy_fractions(df, meta, bounds=b)
    for r in rows:
        P = _plot_point(r)
        kind = tuple(sorted((r["N_a"], r["N_b"])))
        # on the phase map: on a drawn curve of its own pair of N (its colour), and drawn as a marker
        assert _distance(P, drawn.get(f"refined {kind}", [])) <= ON_CURVE, (kind, r["i_a"], r["j_a"], r["s"])
        marks = [ln for ln in res.ax.lines if _gid(ln) == f"located {r['kind']} {kind}"]
        assert any(np.min(np.hypot(*(np.asarray(m.get_xydata()) - P).T)) <= ON_CURVE for m in marks)
        # on both panels of the fraction map: on the dashed curves
        for ax in fr.axes:
            segs = [s for c in ax.collections if str(c.get_gid()).startswith("refined ") for s in c.get_segments()]
            assert _distance(P, segs) <= ON_CURVE
    # every located pair is refined: no cell-edge step is left on any of them
    located = {((r["i_a"], r["j_a"]), (r["i_b"], r["j_b"])) for r in rows}
    assert res.located.refined == located
    assert not res.located.steps and not [k for k in drawn if k.startswith("boundary ")]


def test_a_sliver_through_a_plaquette_is_a_band_of_two_curves():
    # the demo grid near (α, C) = (2⁷, 0.9): three grid points N = 4, one N = 0, and an N = 2 phase
    # found between the grid points on both segments to the N = 0 point (two crossings on each)
    xv, yv = np.array([64.0, 256.0]), np.array([0.76, 0.86])
    G = np.array([[4, 4], [4, 0]])  # [i, j]: i along α, j along C
    pl = SP.Plane(None, {}, "alpha", "C", xv, yv, {}, G, {}, True)
    right, top = ((1, 0), (1, 1)), ((0, 1), (1, 1))
    rows = [
        _row(pl, *right, 0.14, "crossing", 4, 2),
        _row(pl, *right, 0.63, "crossing", 2, 0),
        _row(pl, *top, 0.39, "crossing", 4, 2),
        _row(pl, *top, 0.62, "crossing", 2, 0),
    ]
    loc = SP.refined_boundaries(pl, bframe(rows))
    assert loc.refined == {right, top} and not loc.steps
    P = [tuple(_plot_point(r)) for r in rows]
    inside = {k: sorted(tuple(sorted(ls)) for ls in v if all(pl.xe[0] < p[0] < pl.xe[-1] and pl.ye[0] < p[1]
                                                              < pl.ye[-1] for p in ls))
              for k, v in loc.links.items()}  # fmt: skip
    # across the plaquette: 4|2 joins 4|2 and 2|0 joins 2|0 (no junction: the sliver passes through)
    assert inside == {(2, 4): [tuple(sorted((P[0], P[2])))], (0, 2): [tuple(sorted((P[1], P[3])))]}
    # each located point is marked as a crossing of its own pair
    assert np.allclose(sorted(map(tuple, loc.points[(2, 4)]["crossing"])), sorted([P[0], P[2]]))
    assert np.allclose(sorted(map(tuple, loc.points[(0, 2)]["crossing"])), sorted([P[1], P[3]]))


def test_rows_that_are_not_a_chain_between_the_ground_states_are_not_a_sliver():
    xv, yv = np.array([64.0, 256.0]), np.array([0.76, 0.86])
    pl = SP.Plane(None, {}, "alpha", "C", xv, yv, {}, np.array([[4, 4], [0, 0]]), {}, True)
    seg = ((0, 0), (1, 0))
    # 4 -> 2, then 6 -> 0: the second does not start where the first ends; and out of order in s
    for bad in (
        [_row(pl, *seg, 0.3, "crossing", 4, 2), _row(pl, *seg, 0.6, "crossing", 6, 0)],
        [_row(pl, *seg, 0.6, "crossing", 4, 2), _row(pl, *seg, 0.3, "crossing", 2, 0)],
    ):
        loc = SP.refined_boundaries(pl, bframe(bad))
        assert seg not in loc.refined and seg in {(s.a, s.b) for s in loc.steps}


# ---- the flow figure's insets: the concentration colour map, and a colour bar -------------------
def test_flow_insets_use_the_concentration_colour_map_and_have_a_colour_bar(loaded):
    from loopsweep.core.terms import TERMS
    from loopsweep.plots import flow, style

    df, _ = loaded
    # three of the tiny store's branches at one point as the snapshots of a flow (the figure only
    # draws what it is given: the states need not be a real flow)
    at = df[(df["i"] == 2) & (df["j"] == 0)].sort_values("E").head(3)
    assert len(at) == 3
    rows = at.assign(t=[0.0, 0.1, 1.0], snapshot=True, dEdt=-1.0).reset_index(drop=True)
    rows = rows[["t", "snapshot", "dEdt", "N", "E", *(t.name for t in TERMS), "coef_h", "coef_k", "coef_c"]]
    res = flow.pde_solution(rows, {"params": SP.row_params(at.iloc[0]).to_dict(), "flow": {"M": 1.0}, "events": []})
    assert len(res.insets) == 3
    for ax in res.insets:
        (lc,) = [c for c in ax.collections if c.get_gid() == "inset curve"]
        assert lc.get_cmap().name == style.C_CMAP == "RdBu_r"  # the phase map's and show's colour map
    # the colour bar: its own axes in the figure, the same colour map over c in [0, 1]
    cb = res.colorbar
    assert cb is not None and cb.ax in res.fig.axes and cb.ax not in res.insets
    assert cb.mappable.get_cmap().name == style.C_CMAP
    assert (cb.mappable.norm.vmin, cb.mappable.norm.vmax) == (0.0, 1.0)
    assert cb.ax.get_ylabel() == "$c$"
    # and the phase map and show draw c with that map too
    assert F.phase_map(*loaded).shapes[(0, 0)].get_cmap().name == style.C_CMAP


# ---- ΔE to the ground state in the energy cuts ----------------------------------------------
def test_delta_e_cuts_plot_e_minus_the_lowest_e_at_each_point(loaded):
    df, meta = loaded
    cu = F.energy_cuts(df, meta, relative=True)
    raw = F.energy_cuts(df, meta)
    assert cu.relative and not raw.relative and cu.values == raw.values
    for ax, v in zip(cu.axes, cu.values, strict=True):
        k = ALPHAS.index(v)  # the cuts run along C at each α of the grid
        here = df[df["i"] == k]
        for N, (_, dE, _) in cu.curves[v].items():
            for j in range(len(CS)):
                at = here[here["j"] == j]
                mine = at[at["N"] == N]
                # independent of the figure: the lowest E of that N at the point minus the lowest E there
                want = mine["E"].min() - at["E"].min() if len(mine) else np.nan
                assert dE[j] == pytest.approx(want, rel=0, abs=1e-12) if len(mine) else np.isnan(dE[j])
            # the line drawn is that data; the raw cuts keep E itself
            (ln,) = [x for x in ax.lines if x.get_gid() == f"cut N={N}"]
            assert np.array_equal(ln.get_ydata(), dE, equal_nan=True)
            assert np.allclose(raw.curves[v][N][1] - cu.ground[v], dE, rtol=0, atol=1e-12, equal_nan=True)
        # the ground state is at ΔE = 0 at every point of the cut
        lows = np.nanmin(np.array([d for _, d, _ in cu.curves[v].values()]), axis=0)
        assert np.all(lows == 0.0)
    assert cu.axes[0].get_ylabel().startswith(r"$\Delta E")


def test_delta_e_marks_a_located_crossing_at_its_height_above_the_lower_branch(loaded):
    df, meta = loaded
    pl = SP.plane(df, meta)
    s = next(s for s in SP.boundaries(pl) if s.a[0] == s.b[0])  # a segment along C
    r = _row(pl, s.a, s.b, 0.5, "crossing", int(pl.ground[s.a]), int(pl.ground[s.b]))
    # the mark is drawn at E (E_a) above the lower of E_a, E_b: 0 when a is the lower, else the gap
    for (ea, eb), want in (((20.0, 20.5), 0.0), ((20.5, 20.0), 0.5)):
        r.update(E_a=ea, E_b=eb)
        cu = F.energy_cuts(df, meta, cut_indices=[s.a[0]], bounds=bframe([r]), relative=True)
        (ln,) = [x for x in cu.axes[0].lines if x.get_gid() == "located crossing"]
        assert list(ln.get_ydata()) == [want]
        # without relative, at E_a itself
        cu = F.energy_cuts(df, meta, cut_indices=[s.a[0]], bounds=bframe([r]))
        (ln,) = [x for x in cu.axes[0].lines if x.get_gid() == "located crossing"]
        assert list(ln.get_ydata()) == [ea]


# ---- true-scale shapes on the phase map -----------------------------------------------------
def _drawn_area_in2(res, ij) -> float:
    """The area enclosed by a cell's drawn shape, in square inches of the figure (shoelace)."""
    ax = res.ax
    pos = ax.get_position()
    w_in, h_in = res.fig.get_size_inches()
    kx = pos.width * w_in / np.ptp(ax.get_xlim())  # inches per data unit
    ky = pos.height * h_in / np.ptp(ax.get_ylim())
    P = np.asarray(res.shapes[ij].get_segments())[:, 0]
    x, y = P[:, 0] * kx, P[:, 1] * ky
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def test_true_scale_draws_sizes_in_the_ratio_of_the_shapes_areas(loaded):
    df, meta = loaded
    g = df[df["is_ground_state"] & ~df["self_intersect"].astype(bool)]
    area = {(int(r.i), int(r.j)): float(r.area_enclosed) for r in g.itertuples()}  # A/π, from the solver
    true = F.phase_map(df, meta, true_scale=True)
    assert true.true_scale and len(set(true.scale.values())) == 1
    # inches per unit length of every shape: sqrt(drawn area / A); one value for all cells.  The
    # drawn polygon has SHAPE_POINTS = 192 vertices: its area is short of the curve's by
    # O((2π/192)²) ≈ 1e-3 relative at most, so lengths agree to 1e-3
    k = {ij: np.sqrt(_drawn_area_in2(true, ij) / (np.pi * a)) for ij, a in area.items()}
    ref = k[(0, 0)]
    for ij, v in k.items():
        assert v == pytest.approx(ref, rel=1e-3), ij
    # the small circle at α = 1024 (A/π ≈ 0.22) against the rest-size one at α = 64: drawn in
    # the ratio of their sizes at true scale, about the same size when each fills its cell
    small, big = (2, 2), (0, 0)
    assert area[small] < 0.5 * area[big]
    ratio = np.sqrt(area[small] / area[big])
    got = np.sqrt(_drawn_area_in2(true, small) / _drawn_area_in2(true, big))
    assert got == pytest.approx(ratio, rel=1e-3)
    fit = F.phase_map(df, meta)
    assert not fit.true_scale
    assert np.sqrt(_drawn_area_in2(fit, small) / _drawn_area_in2(fit, big)) > 1.5 * ratio
    # every shape still inside its own cell at true scale
    for (i, j), lc in true.shapes.items():
        P = np.asarray(lc.get_segments())[:, 0]
        xe, ye = SP.cell_edges(np.log2(ALPHAS)), SP.cell_edges(CS)
        assert (
            xe[i] < P[:, 0].min() and P[:, 0].max() < xe[i + 1] and ye[j] < P[:, 1].min() and P[:, 1].max() < ye[j + 1]
        )


# ---- the command line ------------------------------------------------------------------------
def test_plot_delta_e_and_true_scale_options(store, tmp_path):
    from clirun import run

    code, out, err = run(
        ["plot", str(store), "-o", str(tmp_path / "o"), "--only", "phase,cuts", "--delta-e", "--true-scale"]
    )
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["tiny-energy_cuts.png", "tiny-phase_map.png"]
    code, out, err = run(["plot", str(store), "-o", str(tmp_path / "p"), "--only", "cuts", "--delta-e", "--sharp"])
    assert code == 0 and "--delta-e: the energy cuts leave out the sharp-limit energies" in err
    # a flow file has neither cuts nor a phase map: one line, exit 2, nothing drawn
    import json

    import pyarrow as pa
    import pyarrow.parquet as pq

    t = pa.table({"t": [0.0]})
    pq.write_table(t.replace_schema_metadata({b"loopsweep": json.dumps({"format": "loopsweep-flow"}).encode()}),
                   tmp_path / "f.parquet")  # fmt: skip
    for opt in ("--delta-e", "--true-scale"):
        code, out, err = run(["plot", str(tmp_path / "f.parquet"), "-o", str(tmp_path / "q"), opt])
        assert code == 2 and err.strip().splitlines() == [
            f"loopsweep: error: {tmp_path / 'f.parquet'} is a flow file: --delta-e and --true-scale apply to "
            "results stores only"
        ]
    assert not (tmp_path / "q").exists()
