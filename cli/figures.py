"""The paper's figures, drawn from a results store alone (no re-solving).

Each figure function takes the store's DataFrame and provenance (``read_results``) and
returns a small result object holding the matplotlib ``Figure`` plus what was drawn — the
boundary segments, heatmap arrays, shape counts — so that tests can check the content of a
figure, not merely that a file appeared.

    phase_map(df, meta)          paper Figs. phase_diagrams_alphaC / phase_diagrams_k0C
    energy_fractions(df, meta)   paper Fig. energy_decomp
    branch_census(df, meta)      paper Fig. metastable_phasediagram, top row
    energy_cuts(df, meta, cuts)  paper Fig. metastable_phasediagram, bottom row
    show_states(states, title)   paper Fig. metastables (one column per branch)

Conventions.  A grid cell (i, j) is the point (x_values[i], y_values[j]); arrays returned
here are indexed [i, j] the same way.  Plot coordinates are the parameter values, except
that α is drawn on a log₂ axis (coordinate log₂ α).  Cell edges lie half-way (in plot
coordinates) between neighbouring grid values; the outer edges half a spacing beyond the
last value.  A phase boundary is a cell edge whose two cells both have a ground state and
their ground-state N differ; its kind is the pair (N_low, N_high).

matplotlib is imported here and nowhere in the numerical code; figures are built on
``matplotlib.figure.Figure`` (Agg canvas, no pyplot state), so this module is safe to use in
a test process or a worker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import FigureError

LOG2_AXES = ("alpha",)
AXIS_TEX = {"alpha": r"\alpha", "C": "C", "kappa0": r"\kappa_0", "eps": r"\varepsilon", "beta": r"\beta",
            "m": "m"}
# Okabe & Ito's colour-blind-safe palette
OI = {"orange": "#E69F00", "sky": "#56B4E9", "green": "#009E73", "yellow": "#F0E442", "blue": "#0072B2",
      "vermillion": "#D55E00", "purple": "#CC79A7", "black": "#000000"}
N_COLORS = {0: OI["orange"], 2: OI["green"], 4: OI["vermillion"], 6: OI["blue"], 8: OI["purple"], 10: OI["sky"]}
# phase-boundary kinds (N_low, N_high): green/red for the N=2 and N=4 phases as in the paper
PAIR_COLORS = {(0, 2): OI["green"], (0, 4): OI["vermillion"], (2, 4): OI["blue"], (4, 6): OI["purple"],
               (2, 6): OI["orange"], (0, 6): OI["sky"]}
_EXTRA = [OI["black"], OI["sky"], OI["purple"], OI["orange"]]
N0_SHADE = OI["yellow"]
SHAPE_POINTS = 192  # points per drawn curve in the phase map
DEFAULT_ALPHA_CUTS = (128.0, 256.0, 512.0, 1024.0)
PART_TEX = {"E_bend": r"E_\mathrm{bend}", "E_well": r"E_\mathrm{well}", "E_interface": r"E_\mathrm{int}",
            "E_metric": r"E_\mathrm{metric}"}


def _mpl():
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    matplotlib.rcParams.update({"font.size": 9, "axes.titlesize": 9, "axes.labelsize": 10,
                                "xtick.labelsize": 8, "ytick.labelsize": 8, "legend.fontsize": 8,
                                "mathtext.fontset": "dejavusans"})
    return matplotlib, Figure


def n_color(N: int) -> str:
    return N_COLORS.get(int(N), _EXTRA[(int(N) // 2) % len(_EXTRA)])


def pair_color(kind: tuple[int, int]) -> str:
    return PAIR_COLORS.get(tuple(kind), _EXTRA[hash(tuple(kind)) % len(_EXTRA)])


def morph_name(N: int) -> str:
    from ..core.geometry import morphology

    return morphology(int(N))


# ---------------------------------------------------------------------------------------------
# the plane: grid, transforms, ground states
# ---------------------------------------------------------------------------------------------
def axis_coord(axis: str, values) -> np.ndarray:
    v = np.asarray(values, float)
    if axis in LOG2_AXES and np.all(v > 0):
        return np.log2(v)
    return v


def cell_edges(t: np.ndarray) -> np.ndarray:
    """Edges between sorted plot coordinates t (midpoints; half a spacing beyond each end)."""
    t = np.asarray(t, float)
    if t.size == 1:
        h = 0.5 if t[0] == 0 else 0.5 * max(abs(t[0]) * 0.2, 1e-3)
        return np.array([t[0] - h, t[0] + h])
    mid = 0.5 * (t[1:] + t[:-1])
    return np.concatenate([[t[0] - (mid[0] - t[0])], mid, [t[-1] + (t[-1] - mid[-1])]])


@dataclass(frozen=True)
class Segment:
    """One phase-boundary segment: the edge between cells a and b (grid indices)."""

    kind: tuple[int, int]
    a: tuple[int, int]
    b: tuple[int, int]
    p0: tuple[float, float]
    p1: tuple[float, float]


@dataclass
class Plane:
    df: object
    meta: dict
    x_axis: str
    y_axis: str
    xv: np.ndarray
    yv: np.ndarray
    fixed: dict
    ground: np.ndarray  # (nx, ny) ground-state N, -1 where the point has no branch
    ground_idx: dict  # (i, j) -> DataFrame index label of the ground-state row
    complete: bool

    @property
    def shape(self):
        return len(self.xv), len(self.yv)

    @property
    def xt(self):
        return axis_coord(self.x_axis, self.xv)

    @property
    def yt(self):
        return axis_coord(self.y_axis, self.yv)

    @property
    def xe(self):
        return cell_edges(self.xt)

    @property
    def ye(self):
        return cell_edges(self.yt)

    def ground_row(self, i: int, j: int):
        k = self.ground_idx.get((i, j))
        return None if k is None else self.df.loc[k]

    def rows_at(self, i: int, j: int):
        d = self.df
        return d[(d["i"] == i) & (d["j"] == j)]


def plane(df, meta: dict) -> Plane:
    """The grid and its ground states; FigureError if the store's grid is inconsistent."""
    try:
        xa, ya = meta["x_axis"], meta["y_axis"]
        xv = np.asarray(meta["x_values"], float)
        yv = np.asarray(meta["y_values"], float)
    except (KeyError, TypeError, ValueError):
        raise FigureError("the store's metadata lacks its grid (x_axis, y_axis, x_values, y_values)") from None
    if xv.ndim != 1 or yv.ndim != 1 or xv.size == 0 or yv.size == 0:
        raise FigureError("the store's metadata has an empty grid")
    nx, ny = xv.size, yv.size
    if len(df):
        if df["i"].min() < 0 or df["i"].max() >= nx or df["j"].min() < 0 or df["j"].max() >= ny:
            raise FigureError(f"the store has rows outside its {nx} × {ny} grid")
        check_rows(df, xa, ya, xv, yv)
    ground = np.full((nx, ny), -1, int)
    gidx: dict = {}
    g = df[df["is_ground_state"].astype(bool)]
    if len(g):
        g = g.sort_values("E", kind="stable")
        for idx, i, j, N in zip(g.index, g["i"].to_numpy(), g["j"].to_numpy(), g["N"].to_numpy()):
            key = (int(i), int(j))
            if key not in gidx:
                gidx[key] = idx
                ground[key] = int(N)
    fixed = dict((meta.get("config") or {}).get("fixed") or {})
    return Plane(df, meta, xa, ya, xv, yv, fixed, ground, gidx, bool(meta.get("complete", False)))


COEF_COLUMNS = ("coef_h", "coef_k", "coef_c")
ENERGY_COLUMNS = ("E", "E_bend", "E_well", "E_interface", "E_metric")


def check_rows(df, x_axis: str, y_axis: str, xv, yv) -> None:
    """FigureError naming the first row (by its grid point and branch) whose coefficient
    lists do not hold 2·N_mode + 1 values each, or whose E, E parts or coefficients are not
    finite: such a row cannot be drawn (no loopsweep run writes one)."""
    n = len(df)
    want = 2 * df["nmode"].to_numpy(float) + 1 if "nmode" in df.columns else None

    def where(k: int) -> str:
        r = df.iloc[k]
        try:
            txt = f"{x_axis}={xv[int(r['i'])]:.6g}, {y_axis}={yv[int(r['j'])]:.6g}"
        except (KeyError, TypeError, ValueError, IndexError):
            txt = f"row {k}"
        extra = []
        for name in ("branch", "N"):
            try:
                extra.append(f"{name} {int(r[name])}" if name == "branch" else f"N={int(r[name])}")
            except (KeyError, TypeError, ValueError):
                pass
        return txt + (f" ({', '.join(extra)})" if extra else "")

    for col in COEF_COLUMNS:
        if col not in df.columns:
            continue
        vals = df[col].to_numpy(object)
        size = np.array([-1 if v is None else len(v) for v in vals])
        if want is not None:
            bad = np.flatnonzero(size != want)
            if bad.size:
                k = int(bad[0])
                got = "no" if size[k] < 0 else str(size[k])
                raise FigureError(f"corrupt row at {where(k)}: {col} has {got} coefficients, expected "
                                  f"{want[k]:.0f} (2·nmode+1 for nmode={df['nmode'].iloc[k]})")
        fin = np.array([size[k] >= 0 and bool(np.all(np.isfinite(np.asarray(vals[k], float)))) for k in range(n)])
        if not fin.all():
            raise FigureError(f"corrupt row at {where(int(np.flatnonzero(~fin)[0]))}: non-finite {col} coefficients")
    for col in ENERGY_COLUMNS:
        if col not in df.columns:
            continue
        v = df[col].to_numpy(float)
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            k = int(bad[0])
            raise FigureError(f"corrupt row at {where(k)}: {col} = {v[k]:g}")


def boundaries(pl: Plane) -> list[Segment]:
    """Every cell edge where the ground-state N changes (both cells having a ground state)."""
    nx, ny = pl.shape
    xe, ye, G = pl.xe, pl.ye, pl.ground
    out = []
    for i in range(nx):
        for j in range(ny):
            a = G[i, j]
            if a < 0:
                continue
            if i + 1 < nx and G[i + 1, j] >= 0 and G[i + 1, j] != a:
                b = G[i + 1, j]
                out.append(Segment((min(a, b), max(a, b)), (i, j), (i + 1, j),
                                   (float(xe[i + 1]), float(ye[j])), (float(xe[i + 1]), float(ye[j + 1]))))
            if j + 1 < ny and G[i, j + 1] >= 0 and G[i, j + 1] != a:
                b = G[i, j + 1]
                out.append(Segment((min(a, b), max(a, b)), (i, j), (i, j + 1),
                                   (float(xe[i]), float(ye[j + 1])), (float(xe[i + 1]), float(ye[j + 1]))))
    return out


def _draw_boundaries(ax, segs: list[Segment], dashed: bool, by_kind: bool = True, lw: float = 2.2):
    from matplotlib.collections import LineCollection

    kinds = sorted({s.kind for s in segs})
    artists = {}
    groups = [(k, [s for s in segs if s.kind == k]) for k in kinds] if by_kind else [("all", segs)]
    for k, ss in groups:
        if not ss:
            continue
        lc = LineCollection([[s.p0, s.p1] for s in ss],
                            colors=pair_color(k) if (by_kind and not dashed) else "k",
                            linewidths=lw, linestyles=(0, (3.0, 1.6)) if dashed else "solid",
                            capstyle="projecting", zorder=5, gid=f"boundary {k}")
        ax.add_collection(lc)
        artists[k] = lc
    return artists


def _param_tex(name: str, v) -> str:
    if name == "convention":
        return f"{v} convention"
    if name == "closure":
        return "" if v else "no closure"
    if name == "nmode":
        return rf"$N_\mathrm{{mode}}={int(v)}$"
    if name == "nx":
        return rf"$N_x={int(v)}$"
    if name in AXIS_TEX:
        return rf"${AXIS_TEX[name]}={_num(v)}$"
    return f"{name}={v}"


def fixed_text(pl: Plane) -> str:
    f = pl.fixed
    order = [k for k in ("alpha", "beta", "eps", "kappa0", "m", "C") if k in f and k not in (pl.x_axis, pl.y_axis)]
    first = ", ".join(_param_tex(k, f[k]) for k in order)
    second = ", ".join(s for s in (_param_tex(k, f[k]) for k in ("nmode", "nx", "convention", "closure") if k in f) if s)
    txt = first + ("; " + second if second else "")
    if not pl.complete:
        txt += "  [store incomplete]"
    return txt


def _num(v) -> str:
    v = float(v)
    if v == int(v) and abs(v) < 1e6:
        return str(int(v))
    return f"{v:.4g}"


def _tick_label(axis: str, v: float) -> str:
    if axis in LOG2_AXES and v > 0:
        k = math.log2(v)
        if abs(k - round(k)) < 1e-9:
            return rf"$2^{{{int(round(k))}}}$"
        return f"{v:.3g}"
    if axis == "C":
        return f"{v:.2f}"
    return _num(v)


def _ctotal_helps(yv: np.ndarray) -> bool:
    """A C_total = 2πC label helps when the grid is round in C_total but not in C."""
    ct = 2 * np.pi * np.asarray(yv)
    return bool(np.max(np.abs(ct - np.round(ct, 2))) < 1e-6 and np.max(np.abs(yv - np.round(yv, 2))) > 1e-6)


def _format_axes(ax, pl: Plane, max_x: int = 12, max_y: int = 20, secondary: bool = True,
                 xlabel: bool = True, ylabel: bool = True):
    from matplotlib.ticker import FixedLocator, NullFormatter

    ax.set_xlim(pl.xe[0], pl.xe[-1])
    ax.set_ylim(pl.ye[0], pl.ye[-1])
    for which, axis, vals, t, mx in (("x", pl.x_axis, pl.xv, pl.xt, max_x), ("y", pl.y_axis, pl.yv, pl.yt, max_y)):
        stride = max(1, math.ceil(len(vals) / mx))
        major = list(range(0, len(vals), stride))
        a = ax.xaxis if which == "x" else ax.yaxis
        a.set_major_locator(FixedLocator([t[k] for k in major]))
        a.set_ticklabels([_tick_label(axis, vals[k]) for k in major])
        a.set_minor_locator(FixedLocator(list(t)))
        a.set_minor_formatter(NullFormatter())
    if xlabel:
        ax.set_xlabel(f"${AXIS_TEX.get(pl.x_axis, pl.x_axis)}$" + (r"  (log$_2$ axis)" if pl.x_axis in LOG2_AXES else ""))
    if ylabel:
        ax.set_ylabel(f"${AXIS_TEX.get(pl.y_axis, pl.y_axis)}$" + (r"  (log$_2$ axis)" if pl.y_axis in LOG2_AXES else ""))
    sec = None
    if secondary:
        for which, axis, vals, mx in (("y", pl.y_axis, pl.yv, max_y), ("x", pl.x_axis, pl.xv, max_x)):
            if axis == "C" and _ctotal_helps(vals):
                two_pi = 2 * np.pi
                if which == "y":
                    sec = ax.secondary_yaxis("right", functions=(lambda c: two_pi * c, lambda t: t / two_pi))
                else:
                    sec = ax.secondary_xaxis("top", functions=(lambda c: two_pi * c, lambda t: t / two_pi))
                stride = max(1, math.ceil(len(vals) / mx))
                ct = [two_pi * vals[k] for k in range(0, len(vals), stride)]
                sa = sec.yaxis if which == "y" else sec.xaxis
                sa.set_major_locator(FixedLocator(ct))
                sa.set_ticklabels([f"{c:.2g}" if c < 1 else f"{c:.1f}" for c in ct])
                (sec.set_ylabel if which == "y" else sec.set_xlabel)(r"$C_\mathrm{total}=2\pi C$")
                break
    return sec


def _pcolor(ax, pl: Plane, A: np.ndarray, **kw):
    """A cell map of A[i, j] on the cell edges (NaN/masked cells left empty)."""
    M = np.ma.masked_invalid(np.asarray(A, float).T)
    return ax.pcolormesh(pl.xe, pl.ye, M, shading="flat", **kw)


def c_star_line(ax, pl: Plane, **kw):
    """C* = m/κ0 on a plane with a C axis: a line if κ0 is fixed, a curve if κ0 is the other axis."""
    if "C" not in (pl.x_axis, pl.y_axis):
        return None
    other = pl.y_axis if pl.x_axis == "C" else pl.x_axis
    m = float(pl.fixed.get("m", 1))
    style = dict(color="k", lw=1.0, ls=":", zorder=4)
    style.update(kw)
    if other == "kappa0":
        k = np.linspace(pl.xe[0] if pl.x_axis == "kappa0" else pl.ye[0],
                        pl.xe[-1] if pl.x_axis == "kappa0" else pl.ye[-1], 400)
        with np.errstate(divide="ignore", invalid="ignore"):
            cs = np.where(np.abs(k) > 1e-9, m / k, np.nan)
        cs[(cs <= 0) | (cs >= 1)] = np.nan
        if np.all(np.isnan(cs)):
            return None
        return ax.plot(k, cs, **style)[0] if pl.x_axis == "kappa0" else ax.plot(cs, k, **style)[0]
    k0 = pl.fixed.get("kappa0")
    if k0 is None or k0 == 0:
        return None
    cs = m / float(k0)
    if not (0 < cs < 1):
        return None
    return ax.axhline(cs, **style) if pl.y_axis == "C" else ax.axvline(cs, **style)


# ---------------------------------------------------------------------------------------------
# 1. the phase map
# ---------------------------------------------------------------------------------------------
@dataclass
class PhaseMap:
    fig: object
    ax: object
    segments: list[Segment]
    shapes: dict  # (i, j) -> LineCollection of that cell's ground-state curve
    n_shapes: int
    empty_cells: list
    self_intersecting: list
    n0_cells: list
    boundary_artists: dict = field(default_factory=dict)


def _state_x(row) -> np.ndarray:
    return np.concatenate([np.asarray(row["coef_h"], float), np.asarray(row["coef_k"], float),
                           np.asarray(row["coef_c"], float)])


def row_params(row):
    from ..core.params import Params

    return Params(alpha=float(row["alpha"]), beta=float(row["beta"]), eps=float(row["eps"]),
                  kappa0=float(row["kappa0"]), m=int(row["m"]), C=float(row["C"]), nmode=int(row["nmode"]),
                  nx=int(row["nx"]), convention=str(row["convention"]), closure=bool(row["closure"]))


def curve(x: np.ndarray, p, m: int):
    """(X, Y, c) of a state on m points."""
    from ..core.geometry import embedding, fine_fields

    X, Y = embedding(x, p, m)
    _, _, _, c = fine_fields(x, p, m)
    return X, Y, c


def align(X, Y):
    """The curve rotated rigidly about its centroid so its long (principal) axis is horizontal.

    The embedding is fixed only up to a rigid motion (θ(0) = 0, x(0) = 0 pin it to σ = 0,
    which the σ-shift symmetry places anywhere), so a common orientation makes neighbouring
    cells comparable; shape and size are untouched."""
    P = np.stack([X - X.mean(), Y - Y.mean()])
    w, V = np.linalg.eigh(P @ P.T)
    if w[1] - w[0] <= 1e-9 * max(w[1], 1e-300):  # round: keep as it is
        return X, Y
    v = V[:, 1]
    ang = math.atan2(v[1], v[0])
    ca, sa = math.cos(-ang), math.sin(-ang)
    return ca * P[0] - sa * P[1], sa * P[0] + ca * P[1]


def _closed_segments(X, Y):
    P = np.stack([X, Y], 1)
    return np.stack([P, np.roll(P, -1, 0)], 1)


def phase_map(df, meta, cell_in: float | None = None) -> PhaseMap:
    mpl, Figure = _mpl()
    from matplotlib.collections import LineCollection
    from matplotlib.colors import ListedColormap, Normalize
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    pl = plane(df, meta)
    nx, ny = pl.shape
    cell = cell_in or float(np.clip(min(0.55, 6.0 / nx, 8.4 / ny), 0.22, 0.55))
    mw, mh = cell * nx, cell * ny
    L, R, B, T = 0.85, 1.75, 0.62, 0.80
    W, H = L + mw + R, B + mh + T
    H = max(H, 3.6)
    fig = Figure(figsize=(W, H))
    ax = fig.add_axes((L / W, B / H, mw / W, mh / H))
    xe, ye = pl.xe, pl.ye
    kx = mw / (xe[-1] - xe[0])  # inches per plot unit
    ky = mh / (ye[-1] - ye[0])
    cmap, norm = mpl.colormaps["RdBu_r"], Normalize(0.0, 1.0)

    n0 = [(i, j) for i in range(nx) for j in range(ny) if pl.ground[i, j] == 0]
    if n0:
        A = np.where(pl.ground == 0, 1.0, np.nan)
        _pcolor(ax, pl, A, cmap=ListedColormap([N0_SHADE]), vmin=0, vmax=1, alpha=0.45, zorder=0,
                edgecolors="none", gid="N0 shading")
    empty = [(i, j) for i in range(nx) for j in range(ny) if pl.ground[i, j] < 0]
    if empty:
        A = np.where(pl.ground < 0, 1.0, np.nan)
        _pcolor(ax, pl, A, cmap=ListedColormap(["#DDDDDD"]), vmin=0, vmax=1, zorder=0, edgecolors="none",
                gid="empty cells")

    shapes, crossing = {}, []
    lw = 1.1 if cell < 0.45 else 1.4
    for (i, j), idx in sorted(pl.ground_idx.items()):
        row = df.loc[idx]
        X, Y, c = curve(_state_x(row), row_params(row), SHAPE_POINTS)
        X, Y = align(X, Y)
        w, h = X.max() - X.min(), Y.max() - Y.min()
        cw, ch = (xe[i + 1] - xe[i]) * kx, (ye[j + 1] - ye[j]) * ky
        s = 0.8 * min(cw / max(w, 1e-12), ch / max(h, 1e-12))  # inches per unit length
        xc, yc = 0.5 * (xe[i] + xe[i + 1]), 0.5 * (ye[j] + ye[j + 1])
        Xd = xc + (X - 0.5 * (X.max() + X.min())) * s / kx
        Yd = yc + (Y - 0.5 * (Y.max() + Y.min())) * s / ky
        cm = 0.5 * (c + np.roll(c, -1))
        lc = LineCollection(_closed_segments(Xd, Yd), array=cm, cmap=cmap, norm=norm, linewidths=lw,
                            capstyle="round", zorder=3, gid=f"shape {i} {j}")
        ax.add_collection(lc)
        shapes[(i, j)] = lc
        if bool(row["self_intersect"]):
            crossing.append((i, j))
    if crossing:
        px = [xe[i + 1] - 0.13 * (xe[i + 1] - xe[i]) for i, _ in crossing]
        py = [ye[j + 1] - 0.13 * (ye[j + 1] - ye[j]) for _, j in crossing]
        ax.plot(px, py, ls="none", marker="x", ms=4.0, mew=1.1, color="k", zorder=6, gid="self-intersecting")
    segs = boundaries(pl)
    arts = _draw_boundaries(ax, segs, dashed=False, lw=2.4 if cell >= 0.35 else 1.8)
    _format_axes(ax, pl, max_x=int(mw / 0.3), max_y=int(mh / 0.22))
    names = {pl.x_axis, pl.y_axis}
    ax.set_title(f"Ground states on the $({AXIS_TEX.get(pl.x_axis)}, {AXIS_TEX.get(pl.y_axis)})$ plane\n"
                 + fixed_text(pl), fontsize=9, loc="left")
    del names
    # colour bar and legend in the right margin
    cb_ax = fig.add_axes(((L + mw + 0.75) / W, (B + 0.52 * mh) / H, 0.14 / W, 0.45 * mh / H))
    from matplotlib.cm import ScalarMappable

    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cb_ax)
    cb.set_label("$c$")
    handles = [Line2D([], [], color=pair_color(k), lw=2.4, label=f"$N$: {k[0]}|{k[1]}") for k in sorted(arts)]
    if n0:
        handles.append(Patch(facecolor=N0_SHADE, alpha=0.45, label="$N=0$"))
    if crossing:
        handles.append(Line2D([], [], ls="none", marker="x", color="k", label="self-\nintersecting"))
    if empty:
        handles.append(Patch(facecolor="#DDDDDD", label="no minimum"))
    if handles:
        fig.legend(handles=handles, loc="upper left", bbox_to_anchor=((L + mw + 0.58) / W, (B + 0.48 * mh) / H),
                   frameon=False, title="boundaries" if arts else None, handlelength=1.4, borderaxespad=0)
    return PhaseMap(fig, ax, segs, shapes, len(shapes), empty, crossing, n0, arts)


# ---------------------------------------------------------------------------------------------
# 2. energy fractions of the ground state
# ---------------------------------------------------------------------------------------------
@dataclass
class Fractions:
    fig: object
    axes: list
    arrays: dict  # "bend" / "metric" -> (nx, ny) array of E_part/E of the ground state (NaN: none)
    segments: list[Segment]


def ground_array(pl: Plane, fn) -> np.ndarray:
    A = np.full(pl.shape, np.nan)
    for (i, j), idx in pl.ground_idx.items():
        A[i, j] = fn(pl.df.loc[idx])
    return A


def _ratio(part):
    def f(r):
        E = float(r["E"])
        return float(r[part]) / E if E != 0 else np.nan

    return f


def _panel_size(pl: Plane) -> tuple[float, float]:
    nx, ny = pl.shape
    w = float(np.clip(0.24 * nx, 2.0, 3.0))
    h = float(np.clip(0.2 * ny, 2.2, 3.6))
    return w, h


def energy_fractions(df, meta) -> Fractions:
    mpl, Figure = _mpl()
    pl = plane(df, meta)
    w, h = _panel_size(pl)
    fig = Figure(figsize=(2 * (w + 1.55) + 0.2, h + 1.25), layout="constrained")
    axes = fig.subplots(1, 2)
    segs = boundaries(pl)
    arrays = {}
    for ax, (key, part, cmap) in zip(axes, (("bend", "E_bend", "viridis"), ("metric", "E_metric", "cividis"))):
        A = ground_array(pl, _ratio(part))
        arrays[key] = A
        fin = A[np.isfinite(A)]
        vmax = float(fin.max()) if fin.size else 1.0
        qm = _pcolor(ax, pl, A, cmap=cmap, vmin=0.0, vmax=max(vmax, 1e-12), gid=f"heatmap {key}")
        _draw_boundaries(ax, segs, dashed=True, by_kind=False, lw=1.6)
        c_star_line(ax, pl, color="w", lw=1.0)
        _format_axes(ax, pl, max_x=int(w / 0.33), max_y=int(h / 0.2))
        cb = fig.colorbar(qm, ax=ax, shrink=0.9, pad=0.02)
        cb.set_label(rf"${PART_TEX[part]}/E$")
        ax.set_title(rf"${PART_TEX[part]}/E$ of the ground state")
    fig.suptitle("Energy fractions; dashed: phase boundaries" + ("; dotted: $C^*=m/\\kappa_0$"
                 if "C" in (pl.x_axis, pl.y_axis) else "") + "\n" + fixed_text(pl), fontsize=9)
    return Fractions(fig, list(axes), arrays, segs)


# ---------------------------------------------------------------------------------------------
# 3. the branch census
# ---------------------------------------------------------------------------------------------
@dataclass
class Census:
    fig: object
    axes: dict  # N -> Axes
    arrays: dict  # N -> (nx, ny) int: 0 no such branch, 1 local minimum above the ground state, 2 ground state
    segments: list[Segment]


UNCONFIRMED = ("moved", "saddle", "failed")


def census_arrays(pl: Plane) -> dict:
    """Per N: 0 no minimum, 1 metastable, 2 ground state, 3 metastable at the store's N_mode
    but not confirmed by the sweep's resolution check (re-solved at 2× the modes it moved
    to another state, was a saddle, or failed — a grid-pinning artifact)."""
    df = pl.df
    has_verify = "verify_status" in df.columns
    out = {}
    for N in sorted(int(n) for n in df["N"].unique()):
        A = np.zeros(pl.shape, int)
        sub = df[df["N"] == N]
        for (i, j), g in sub.groupby(["i", "j"]):
            bad = has_verify and g["verify_status"].isin(UNCONFIRMED).all()
            A[int(i), int(j)] = 3 if bad else 1
        A[pl.ground == N] = 2
        out[N] = A
    return out


def _tint(color: str, f: float) -> tuple:
    from matplotlib.colors import to_rgb

    r = np.array(to_rgb(color))
    return tuple(1 - f * (1 - r))


def branch_census(df, meta) -> Census:
    mpl, Figure = _mpl()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    pl = plane(df, meta)
    arrays = census_arrays(pl)
    if not arrays:
        raise FigureError("the store holds no branches")
    w, h = _panel_size(pl)
    w = min(w, 2.6)
    n = len(arrays)
    fig = Figure(figsize=(n * (w + 0.45) + 0.5, h + 1.5), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, n, sharey=True))
    segs = boundaries(pl)
    axes = {}
    for k, (ax, (N, A)) in enumerate(zip(axs, arrays.items())):
        col = n_color(N)
        cmap = ListedColormap(["white", _tint(col, 0.35), col, "0.88"])
        _pcolor(ax, pl, A.astype(float), cmap=cmap, vmin=-0.5, vmax=3.5, gid=f"census {N}")
        _draw_boundaries(ax, segs, dashed=True, by_kind=False, lw=1.4)
        _format_axes(ax, pl, max_x=int(w / 0.33), max_y=int(h / 0.2), secondary=(k == n - 1), ylabel=(k == 0))
        nu = int((A == 3).sum())
        ax.set_title(f"$N={N}$ ({morph_name(N)})\n{int((A == 1).sum())} metastable, {int((A == 2).sum())} ground"
                     + (f", {nu} unconfirmed" if nu else ""))
        axes[N] = ax
    handles = [Patch(facecolor=_tint(OI["black"], 0.3), edgecolor="0.5", label="local minimum above the ground state"),
               Patch(facecolor=OI["black"], label="ground state (dark)"),
               Patch(facecolor="white", edgecolor="0.5", label="not a minimum / not found")]
    if any((A == 3).any() for A in arrays.values()):
        handles.append(Patch(facecolor="0.88", edgecolor="0.5", label="not confirmed at 2× N_mode (grid artifact)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), frameon=False)
    fig.suptitle("Branch census (light: metastable, dark: ground state; dashed: phase boundaries)\n"
                 + fixed_text(pl), fontsize=9)
    return Census(fig, axes, arrays, segs)


# ---------------------------------------------------------------------------------------------
# 4. energy cuts
# ---------------------------------------------------------------------------------------------
@dataclass
class Cuts:
    fig: object
    axes: list
    along: str  # the axis E is plotted against (C when C is swept)
    across: str  # the axis held fixed in each panel
    values: list  # the fixed values, one panel each
    curves: dict  # panel value -> {N: (along values, E, is_ground)} (NaN where no such minimum)


def cut_axes(pl: Plane) -> tuple[str, str]:
    along = "C" if "C" in (pl.x_axis, pl.y_axis) else pl.y_axis
    across = pl.x_axis if along == pl.y_axis else pl.y_axis
    return along, across


def default_cuts(pl: Plane) -> list[int]:
    """Indices on the across axis: α = 128, 256, 512, 1024 where present, else ≤ 4 spread values."""
    _, across = cut_axes(pl)
    vals = pl.xv if across == pl.x_axis else pl.yv
    if across == "alpha":
        idx = [k for a in DEFAULT_ALPHA_CUTS for k, v in enumerate(vals) if abs(v - a) <= 1e-6 * a]
        if idx:
            return idx
    n = len(vals)
    if n <= 4:
        return list(range(n))
    return sorted({int(round(t)) for t in np.linspace(0, n - 1, 4)})


def energy_cuts(df, meta, cut_indices: list[int] | None = None) -> Cuts:
    mpl, Figure = _mpl()
    from matplotlib.lines import Line2D

    pl = plane(df, meta)
    along, across = cut_axes(pl)
    along_is_y = along == pl.y_axis
    avals = pl.yv if along_is_y else pl.xv
    cvals = pl.xv if along_is_y else pl.yv
    idx = list(cut_indices) if cut_indices is not None else default_cuts(pl)
    if not idx:
        raise FigureError("no cut to draw")
    Ns = sorted(int(n) for n in df["N"].unique())
    n = len(idx)
    fig = Figure(figsize=(n * 2.55 + 0.6, 3.4), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, n, sharey=False))
    curves = {}
    m = float(pl.fixed.get("m", 1))
    for ax, k in zip(axs, idx):
        sel = df[(df["i"] == k)] if along_is_y else df[(df["j"] == k)]
        pos = "j" if along_is_y else "i"
        per_n = {}
        for N in Ns:
            E = np.full(len(avals), np.nan)
            gs = np.zeros(len(avals), bool)
            s = sel[sel["N"] == N]
            for p, e, g in zip(s[pos].to_numpy(), s["E"].to_numpy(), s["is_ground_state"].to_numpy()):
                p = int(p)
                if not (e >= E[p]):  # lowest E of that N at the point (NaN compares False)
                    E[p] = e
                    gs[p] = bool(g)
            if np.any(np.isfinite(E)):
                per_n[N] = (np.asarray(avals, float), E, gs)
                col = n_color(N)
                ax.plot(avals, E, "-", color=col, lw=1.3, zorder=2, gid=f"cut N={N}")
                fin = np.isfinite(E)
                ax.plot(np.asarray(avals)[fin & ~gs], E[fin & ~gs], "o", ms=4, mfc="white", mec=col, mew=1.2,
                        ls="none", zorder=3)
                ax.plot(np.asarray(avals)[fin & gs], E[fin & gs], "o", ms=4, color=col, ls="none", zorder=3)
        curves[float(cvals[k])] = per_n
        if along == "C":
            k0 = float(cvals[k]) if across == "kappa0" else pl.fixed.get("kappa0")
            if k0:
                cs = m / float(k0)
                if avals.min() - 0.05 <= cs <= avals.max() + 0.05:
                    ax.axvline(cs, color="k", ls=":", lw=1.1, zorder=1, gid="C*")
        ax.set_xlabel(f"${AXIS_TEX.get(along, along)}$")
        if along in LOG2_AXES:
            ax.set_xscale("log", base=2)
        ax.set_title(f"${AXIS_TEX.get(across, across)}={_num(cvals[k])}$")
        ax.grid(alpha=0.25, lw=0.5)
    axs[0].set_ylabel("$E$")
    handles = [Line2D([], [], color=n_color(N), marker="o", lw=1.3, ms=4, label=f"$N={N}$") for N in Ns]
    handles += [Line2D([], [], color="0.3", marker="o", mfc="white", ls="none", ms=4, label="local minimum"),
                Line2D([], [], color="0.3", marker="o", ls="none", ms=4, label="ground state")]
    if along == "C":
        handles.append(Line2D([], [], color="k", ls=":", label="$C^*=m/\\kappa_0$"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 7), frameon=False)
    fig.suptitle(f"Energy of each branch against ${AXIS_TEX.get(along, along)}$ (markers: local minima)\n"
                 + fixed_text(pl), fontsize=9)
    return Cuts(fig, list(axs), along, across, [float(cvals[k]) for k in idx], curves)


# ---------------------------------------------------------------------------------------------
# 5. the states at one point (paper Fig. metastables)
# ---------------------------------------------------------------------------------------------
@dataclass
class ShowState:
    params: object  # Params
    x: np.ndarray
    N: int
    parts: dict  # E, E_bend, E_well, E_interface, E_metric
    note: str = ""  # e.g. "saddle", "self-intersecting", "seed peanut"


@dataclass
class Show:
    fig: object
    columns: list  # (top Axes, bottom Axes) per state, in drawing order
    states: list  # ShowState, in drawing order
    data: list  # per column: dict sigma, c, kappa, g, X, Y


def _fmt(v: float) -> str:
    """A number for math text: 4 significant digits, or a×10^k outside [0.01, 10⁴)."""
    v = float(v)
    if not math.isfinite(v):
        return rf"\mathrm{{{v}}}"
    if v == 0:
        return "0"
    if 1e-2 <= abs(v) < 1e4:
        return f"{v:.4g}"
    mant, exp = f"{v:.2e}".split("e")
    return rf"{mant}\times10^{{{int(exp)}}}"


def params_text(p, keys=("alpha", "C", "beta", "eps", "kappa0", "m")) -> str:
    d = p.to_dict()
    first = ", ".join(_param_tex(k, d[k]) for k in keys)
    second = ", ".join(s for s in (_param_tex(k, d[k]) for k in ("nmode", "nx", "convention", "closure")) if s)
    return first + "\n" + second


def show_states(states: list[ShowState], title: str = "") -> Show:
    mpl, Figure = _mpl()
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    from ..core.geometry import embedding, fine_fields

    if not states:
        raise FigureError("no state to show")
    n = len(states)
    fig = Figure(figsize=(n * 2.45 + 0.9, 5.6), layout="constrained")
    gs = fig.add_gridspec(2, n, height_ratios=[1.15, 1.0])
    cmap, norm = mpl.colormaps["RdBu_r"], Normalize(0.0, 1.0)
    data, columns = [], []
    curves = []
    for st in states:
        sig, h, k, c = fine_fields(st.x, st.params, 512)
        X, Y = embedding(st.x, st.params, 512)
        # centre on the arc-length-weighted centroid, so the rest circle (radius 1) sits around it
        cx, cy = float(np.sum(X * h) / np.sum(h)), float(np.sum(Y * h) / np.sum(h))
        curves.append((X - cx, Y - cy))
        data.append({"sigma": sig, "c": c, "kappa": k, "g": h**2, "X": X, "Y": Y})
    R = 1.08 * max(1.0, max(max(np.abs(X).max(), np.abs(Y).max()) for X, Y in curves))
    top0 = None
    for col, (st, (X, Y), d) in enumerate(zip(states, curves, data)):
        top = fig.add_subplot(gs[0, col], sharex=top0, sharey=top0)
        top0 = top0 or top
        bot = fig.add_subplot(gs[1, col])
        t = np.linspace(0, 2 * np.pi, 200)
        top.plot(np.cos(t), np.sin(t), ls="--", color="0.6", lw=1.0, zorder=1)
        cm = 0.5 * (d["c"] + np.roll(d["c"], -1))
        top.add_collection(LineCollection(_closed_segments(X, Y), array=cm, cmap=cmap, norm=norm, linewidths=2.4,
                                          capstyle="round", zorder=2, gid="state curve"))
        top.plot([X[0]], [Y[0]], "o", color="k", ms=4.5, zorder=3)
        top.set_aspect("equal")
        top.set_xlim(-R, R)
        top.set_ylim(-R, R)
        top.tick_params(labelsize=7)
        p = st.parts
        extra = f" — {st.note}" if st.note else ""
        top.set_title(f"$N={st.N}$ ({morph_name(st.N)}){extra}\n$E={_fmt(p['E'])}$\n"
                      + rf"${PART_TEX['E_bend']}={_fmt(p['E_bend'])}$, ${PART_TEX['E_well']}={_fmt(p['E_well'])}$"
                      + "\n" + rf"${PART_TEX['E_interface']}={_fmt(p['E_interface'])}$, "
                      + rf"${PART_TEX['E_metric']}={_fmt(p['E_metric'])}$", fontsize=8)
        s = d["sigma"]
        bot.plot(s, d["c"], color=OI["vermillion"], lw=1.6, label="$c$")
        bot.plot(s, d["kappa"], color=OI["orange"], lw=1.4, ls="--", label=r"$\kappa$")
        bot.plot(s, d["g"], color=OI["green"], lw=1.4, ls="-.", label="$g=h^2$")
        bot.axhline(0, color="0.8", lw=0.6, zorder=0)
        bot.set_xlim(0, 2 * np.pi)
        bot.set_xticks(np.arange(5) * np.pi / 2, ["0", r"$\pi/2$", r"$\pi$", r"$3\pi/2$", r"$2\pi$"])
        bot.set_xlabel(r"$\sigma$")
        columns.append((top, bot))
    columns[0][1].legend(handles=[Line2D([], [], color=OI["vermillion"], lw=1.6, label="$c$"),
                                  Line2D([], [], color=OI["orange"], lw=1.4, ls="--", label=r"$\kappa$"),
                                  Line2D([], [], color=OI["green"], lw=1.4, ls="-.", label="$g=h^2$")],
                         loc="best", frameon=False, fontsize=8)
    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=[c[0] for c in columns], shrink=0.8, pad=0.02)
    cb.set_label("$c$")
    if title:
        fig.suptitle(title, fontsize=9)
    return Show(fig, columns, list(states), data)


def states_at(pl: Plane, i: int, j: int, branch_N: int | None = None) -> list[ShowState]:
    """The stored branches at grid point (i, j), ordered by N then E."""
    rows = pl.rows_at(i, j)
    if branch_N is not None:
        rows = rows[rows["N"] == branch_N]
    rows = rows.sort_values(["N", "E"], kind="stable")
    out = []
    for _, r in rows.iterrows():
        notes = []
        if bool(r["is_ground_state"]):
            notes.append("ground state")
        if bool(r["self_intersect"]):
            notes.append("self-intersecting")
        out.append(ShowState(row_params(r), _state_x(r), int(r["N"]),
                             {k: float(r[k]) for k in ("E", "E_bend", "E_well", "E_interface", "E_metric")},
                             ", ".join(notes)))
    return out


def save(fig, path: str, dpi: int = 200) -> str:
    fig.savefig(path, dpi=dpi, bbox_inches="tight", pad_inches=0.04)
    return path
