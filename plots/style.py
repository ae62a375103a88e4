"""The figures' shared style: colours (Okabe & Ito), tick labels, axis formatting, the lazy
matplotlib import and saving.

matplotlib is imported only inside :func:`_mpl` (and the drawing functions), so importing the
figure package costs nothing for ``loopsweep grid`` or ``solve``; figures are built on
``matplotlib.figure.Figure`` (Agg canvas, no pyplot state), so they are safe in a test
process or a worker.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.geometry import morphology
from ..core.params import PARAMETERS
from ..core.terms import TERMS
from ..errors import FigureError
from ..sweep.plane import GROUND_KINDS, LOG2_AXES, Located, Plane, Segment

AXIS_TEX = {q.name: q.symbol for q in PARAMETERS if q.model}  # the parameter table's TeX symbols
MODEL_ORDER = tuple(q.name for q in PARAMETERS if q.model)
# Okabe & Ito's colour-blind-safe palette
OI = {
    "orange": "#E69F00",
    "sky": "#56B4E9",
    "green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "purple": "#CC79A7",
    "black": "#000000",
}
N_COLORS = {0: OI["orange"], 2: OI["green"], 4: OI["vermillion"], 6: OI["blue"], 8: OI["purple"], 10: OI["sky"]}
# phase-boundary kinds (N_low, N_high): green/red for the N=2 and N=4 phases as in the paper
PAIR_COLORS = {
    (0, 2): OI["green"],
    (0, 4): OI["vermillion"],
    (2, 4): OI["blue"],
    (4, 6): OI["purple"],
    (2, 6): OI["orange"],
    (0, 6): OI["sky"],
}
EXTRA = [OI["black"], OI["sky"], OI["purple"], OI["orange"]]
N0_SHADE = OI["yellow"]
C_CMAP = "RdBu_r"  # the concentration c in [0, 1] on every curve drawn coloured by c (phase map, show, flow)
PART_TEX = {t.name: t.tex for t in TERMS}  # each term's own TeX label (core/terms.py)

# the flow figure (paper Fig. PDE_solution) keeps matplotlib's default colours
FLOW_COLORS = {"c": "#d62728", "k": "#ff7f0e", "g": "#2ca02c"}
# E, then one line per energy term (matplotlib's default colour cycle after black)
_PART_COLORS = ("#ff7f0e", "#1f77b4", "#9467bd", "#2ca02c", "#8c564b", "#e377c2", "#7f7f7f")
ENERGY_STYLE = [("E", "E", "k", "-")] + [
    (t.name, t.name, _PART_COLORS[i % len(_PART_COLORS)], "-") for i, t in enumerate(TERMS)
]


def _mpl():
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    matplotlib.rcParams.update(
        {
            "font.size": 9,
            "axes.titlesize": 9,
            "axes.labelsize": 10,
            "xtick.labelsize": 8,
            "ytick.labelsize": 8,
            "legend.fontsize": 8,
            "mathtext.fontset": "dejavusans",
        }
    )
    return matplotlib, Figure


def n_color(N: int) -> str:
    return N_COLORS.get(int(N), EXTRA[(int(N) // 2) % len(EXTRA)])


def pair_color(kind: tuple[int, int]) -> str:
    return PAIR_COLORS.get(tuple(kind), EXTRA[hash(tuple(kind)) % len(EXTRA)])


def morph_name(N: int) -> str:
    return morphology(int(N))


def draw_boundaries(ax, segs: list[Segment], dashed: bool, by_kind: bool = True, lw: float = 2.2):
    kinds = sorted({s.kind for s in segs})
    artists = {}
    groups = [(k, [s for s in segs if s.kind == k]) for k in kinds] if by_kind else [("all", segs)]
    for k, ss in groups:
        if not ss:
            continue
        artists[k] = _boundary_lines(ax, [[s.p0, s.p1] for s in ss], k, dashed, by_kind, lw, "projecting", "boundary")
    return artists


def _boundary_lines(ax, lines, k, dashed: bool, by_kind: bool, lw: float, capstyle: str, what: str):
    """One LineCollection of boundary lines of pair kind k (its pair colour, or black when
    dashed or not by kind), added to ax; ``gid`` "<what> <k>"."""
    from matplotlib.collections import LineCollection

    lc = LineCollection(
        lines,
        colors=pair_color(k) if (by_kind and not dashed) else "k",
        linewidths=lw,
        linestyles=(0, (3.0, 1.6)) if dashed else "solid",
        capstyle=capstyle,
        zorder=5,
        gid=f"{what} {k}",
    )
    ax.add_collection(lc)
    return lc


LOCATED_MARKERS = {"crossing": "o", "stability_limit": "^"}
LOCATED_LABELS = {"crossing": "located crossing", "stability_limit": "stability limit"}
SHARP_STYLE = dict(color="k", lw=1.3, ls=(0, (6.0, 2.0, 1.2, 2.0)), zorder=6)
SHARP_BETA_STYLE = dict(color="k", lw=1.3, ls=(0, (1.0, 1.6)), zorder=6)


def draw_located(ax, loc: Located, dashed: bool, by_kind: bool = True, lw: float = 2.2, markers: bool = True):
    """The refined boundaries: a curve through the located points per kind, and the points."""
    artists = {
        k: _boundary_lines(ax, loc.links[k], k, dashed, by_kind, lw, "round", "refined") for k in sorted(loc.links)
    }
    if markers:
        for k in sorted(loc.points):
            for g in GROUND_KINDS:
                P = loc.points[k][g]
                if len(P):
                    ax.plot(
                        P[:, 0],
                        P[:, 1],
                        LOCATED_MARKERS[g],
                        ms=3.2,
                        mfc="white" if g == "stability_limit" else (pair_color(k) if by_kind and not dashed else "k"),
                        mec="k",
                        mew=0.6,
                        ls="none",
                        zorder=6,
                        gid=f"located {g} {k}",
                    )
    return artists


def located_handles(loc: Located) -> list:
    """Legend entries for the located points that are drawn."""
    from matplotlib.lines import Line2D

    out = []
    for g in GROUND_KINDS:
        if any(len(d[g]) for d in loc.points.values()):
            mfc = "white" if g == "stability_limit" else "0.4"
            out.append(
                Line2D([], [], ls="none", marker=LOCATED_MARKERS[g], ms=4, mfc=mfc, mec="k", label=LOCATED_LABELS[g])
            )
    return out


def draw_sharp_boundary(ax, lines: list, stretched: bool = False) -> list:
    """The predicted sharp-limit N = 0|4 boundary (``sweep.plane.sharp_boundary``; with
    ``stretched``, ``sweep.plane.sharp_boundary_stretched``)."""
    style, gid = (SHARP_BETA_STYLE, "sharp N=0|4 beta") if stretched else (SHARP_STYLE, "sharp N=0|4")
    return [ax.plot(P[:, 0], P[:, 1], gid=gid, **style)[0] for P in lines]


def sharp_boundary_handle(stretched: bool = False):
    """The legend entry of the predicted boundary."""
    from matplotlib.lines import Line2D

    if stretched:
        return Line2D([], [], label="sharp limit at\nthis $\\beta$", **SHARP_BETA_STYLE)
    return Line2D([], [], label="sharp limit\n$N$: 0|4", **SHARP_STYLE)


def param_tex(name: str, v) -> str:
    if name == "convention":
        return f"{v} convention"
    if name == "closure":
        return "" if v else "no closure"
    if name == "nmode":  # "auto" (--nmode auto): the rung is per branch
        return r"$N_\mathrm{mode}$ auto" if v == "auto" else rf"$N_\mathrm{{mode}}={int(v)}$"
    if name == "nx":
        return "" if v is None else rf"$N_x={int(v)}$"
    if name in AXIS_TEX:
        return rf"${AXIS_TEX[name]}={num(v)}$"
    return f"{name}={v}"


def fixed_text(pl: Plane) -> str:
    f = pl.fixed
    # the model's parameters in the table's order; an absent one (dbend 0, no area) is not shown
    absent = {q.name: q.default for q in PARAMETERS if q.absent}
    order = [
        k
        for k in MODEL_ORDER
        if k in f and k not in (pl.x_axis, pl.y_axis) and not (k in absent and _same(f[k], absent[k]))
    ]
    first = ", ".join(param_tex(k, f[k]) for k in order)
    second = ", ".join(s for s in (param_tex(k, f[k]) for k in ("nmode", "nx", "convention", "closure") if k in f) if s)
    txt = first + ("; " + second if second else "")
    if not pl.complete:
        txt += "  [store incomplete]"
    return txt


def num(v) -> str:
    v = float(v)
    if v == int(v) and abs(v) < 1e6:
        return str(int(v))
    return f"{v:.4g}"


def tick_label(axis: str, v: float) -> str:
    if axis in LOG2_AXES and v > 0:
        k = math.log2(v)
        if abs(k - round(k)) < 1e-9:
            return rf"$2^{{{int(round(k))}}}$"
        return f"{v:.3g}"
    if axis == "C":
        return f"{v:.2f}"
    return num(v)


def ctotal_helps(yv: np.ndarray) -> bool:
    """A C_total = 2πC label helps when the grid is round in C_total but not in C."""
    ct = 2 * np.pi * np.asarray(yv)
    return bool(np.max(np.abs(ct - np.round(ct, 2))) < 1e-6 and np.max(np.abs(yv - np.round(yv, 2))) > 1e-6)


def format_axes(
    ax, pl: Plane, max_x: int = 12, max_y: int = 20, secondary: bool = True, xlabel: bool = True, ylabel: bool = True
):
    from matplotlib.ticker import FixedLocator, NullFormatter

    ax.set_xlim(pl.xe[0], pl.xe[-1])
    ax.set_ylim(pl.ye[0], pl.ye[-1])
    for which, axis, vals, t, mx in (("x", pl.x_axis, pl.xv, pl.xt, max_x), ("y", pl.y_axis, pl.yv, pl.yt, max_y)):
        stride = max(1, math.ceil(len(vals) / mx))
        major = list(range(0, len(vals), stride))
        a = ax.xaxis if which == "x" else ax.yaxis
        a.set_major_locator(FixedLocator([t[k] for k in major]))
        a.set_ticklabels([tick_label(axis, vals[k]) for k in major])
        a.set_minor_locator(FixedLocator(list(t)))
        a.set_minor_formatter(NullFormatter())
    if xlabel:
        ax.set_xlabel(
            f"${AXIS_TEX.get(pl.x_axis, pl.x_axis)}$" + (r"  (log$_2$ axis)" if pl.x_axis in LOG2_AXES else "")
        )
    if ylabel:
        ax.set_ylabel(
            f"${AXIS_TEX.get(pl.y_axis, pl.y_axis)}$" + (r"  (log$_2$ axis)" if pl.y_axis in LOG2_AXES else "")
        )
    sec = None
    if secondary:
        two_pi = 2 * np.pi
        for which, axis, vals, mx in (("y", pl.y_axis, pl.yv, max_y), ("x", pl.x_axis, pl.xv, max_x)):
            if axis == "C" and ctotal_helps(vals):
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


def pcolor(ax, pl: Plane, A: np.ndarray, **kw):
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
        k = np.linspace(
            pl.xe[0] if pl.x_axis == "kappa0" else pl.ye[0], pl.xe[-1] if pl.x_axis == "kappa0" else pl.ye[-1], 400
        )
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


def closed_segments(X, Y):
    P = np.stack([X, Y], 1)
    return np.stack([P, np.roll(P, -1, 0)], 1)


def panel_size(pl: Plane) -> tuple[float, float]:
    nx, ny = pl.shape
    w = float(np.clip(0.24 * nx, 2.0, 3.0))
    h = float(np.clip(0.2 * ny, 2.2, 3.6))
    return w, h


def tint(color: str, f: float) -> tuple:
    from matplotlib.colors import to_rgb

    r = np.array(to_rgb(color))
    return tuple(1 - f * (1 - r))


def math_num(v: float) -> str:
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


def _same(v, default) -> bool:
    """A stored value equal to an absent parameter's default (None and NaN read as None)."""
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return default is None
    return v == default


def params_text(p, keys=("alpha", "C", "beta", "eps", "kappa0", "m", "dbend", "area")) -> str:
    d = p.to_dict()  # without the parameters absent at their default
    first = ", ".join(param_tex(k, d[k]) for k in keys if k in d)
    second = ", ".join(s for s in (param_tex(k, d[k]) for k in ("nmode", "nx", "convention", "closure")) if s)
    return first + "\n" + second


def save(fig, path: str, dpi: int = 200) -> str:
    """Write a figure to ``path`` (its suffix names the format: png, pdf, svg) at ``dpi``; returns the path."""
    fig.savefig(path, dpi=dpi, bbox_inches="tight", pad_inches=0.04)
    return path


def census_data(src, meta=None):
    """(branch table, provenance) of what a figure is given: a ``loopsweep.api.Census`` (its
    ``branches`` and ``meta``), or a branch table with its provenance given apart (``meta``)."""
    if meta is not None:
        return src, meta
    try:
        return src.branches, src.meta
    except AttributeError:
        raise FigureError("a figure takes a Census (loopsweep.open), or a branch table and its meta") from None
