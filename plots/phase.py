"""Paper Figs. phase_diagrams_alphaC / phase_diagrams_k0C: the ground-state curve in every cell,
coloured by c; N = 0 shaded; phase boundaries on the cell edges, one colour per kind."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.geometry import embedding, fine_fields
from ..sweep.plane import (
    Segment,
    boundaries,
    plane,
    refined_boundaries,
    row_params,
    sharp_boundary,
    sharp_boundary_stretched,
    state_x,
)
from .style import (
    AXIS_TEX,
    C_CMAP,
    N0_SHADE,
    _mpl,
    census_data,
    closed_segments,
    draw_boundaries,
    draw_located,
    draw_sharp_boundary,
    fixed_text,
    format_axes,
    located_handles,
    pair_color,
    pcolor,
    sharp_boundary_handle,
)

SHAPE_POINTS = 192  # points per drawn curve in the phase map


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
    located: object = None  # sweep.plane.Located when a boundaries file was given
    located_artists: dict = field(default_factory=dict)  # (N_lo, N_hi) -> LineCollection of the refined curve
    sharp_lines: list = field(default_factory=list)  # the predicted N = 0|4 boundary, plot coordinates
    sharp_beta_lines: list = field(default_factory=list)  # the same limit at the plane's β
    scale: dict = field(default_factory=dict)  # (i, j) -> inches per unit length of that cell's shape
    true_scale: bool = False  # one length scale for every cell (else each shape fitted to its cell)


def curve(x: np.ndarray, p, m: int):
    """(X, Y, c) of a state on m points."""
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


def phase_map(
    df, meta=None, cell_in: float | None = None, bounds=None, sharp: bool = False, true_scale: bool = False
) -> PhaseMap:
    """The phase map of a Census (or of a branch table ``df`` with its ``meta``).

    ``bounds`` (a boundaries file's rows) draws refined boundaries as curves
    through the located points (cell-edge steps stay for the pairs not refined); ``sharp`` draws
    the predicted sharp-limit N = 0|4 boundary.  Without either the figure is as before.
    Each cell's ground-state shape is fitted to its cell (80 % of it); with ``true_scale`` every
    shape is drawn at one length scale, the largest at which each fits its cell, so that sizes
    compare across the plane (a circle shrinking with α, for one)."""
    df, meta = census_data(df, meta)  # a Census, or its branch table and provenance apart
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
    cmap, norm = mpl.colormaps[C_CMAP], Normalize(0.0, 1.0)

    n0 = [(i, j) for i in range(nx) for j in range(ny) if pl.ground[i, j] == 0]
    if n0:
        A = np.where(pl.ground == 0, 1.0, np.nan)
        pcolor(
            ax,
            pl,
            A,
            cmap=ListedColormap([N0_SHADE]),
            vmin=0,
            vmax=1,
            alpha=0.45,
            zorder=0,
            edgecolors="none",
            gid="N0 shading",
        )
    empty = [(i, j) for i in range(nx) for j in range(ny) if pl.ground[i, j] < 0]
    if empty:
        A = np.where(pl.ground < 0, 1.0, np.nan)
        pcolor(
            ax, pl, A, cmap=ListedColormap(["#DDDDDD"]), vmin=0, vmax=1, zorder=0, edgecolors="none", gid="empty cells"
        )

    shapes, crossing = {}, []
    lw = 1.1 if cell < 0.45 else 1.4
    drawn, scale = {}, {}
    for (i, j), idx in sorted(pl.ground_idx.items()):
        row = df.loc[idx]
        X, Y, c = curve(state_x(row), row_params(row), SHAPE_POINTS)
        X, Y = align(X, Y)
        w, h = X.max() - X.min(), Y.max() - Y.min()
        cw, ch = (xe[i + 1] - xe[i]) * kx, (ye[j + 1] - ye[j]) * ky
        drawn[(i, j)] = (row, X, Y, c)
        scale[(i, j)] = 0.8 * min(cw / max(w, 1e-12), ch / max(h, 1e-12))  # inches per unit length
    if true_scale and scale:
        scale = dict.fromkeys(scale, min(scale.values()))  # the one scale at which every shape fits
    for (i, j), (row, X, Y, c) in drawn.items():
        s = scale[(i, j)]
        xc, yc = 0.5 * (xe[i] + xe[i + 1]), 0.5 * (ye[j] + ye[j + 1])
        Xd = xc + (X - 0.5 * (X.max() + X.min())) * s / kx
        Yd = yc + (Y - 0.5 * (Y.max() + Y.min())) * s / ky
        cm = 0.5 * (c + np.roll(c, -1))
        lc = LineCollection(
            closed_segments(Xd, Yd),
            array=cm,
            cmap=cmap,
            norm=norm,
            linewidths=lw,
            capstyle="round",
            zorder=3,
            gid=f"shape {i} {j}",
        )
        ax.add_collection(lc)
        shapes[(i, j)] = lc
        if bool(row["self_intersect"]):
            crossing.append((i, j))
    if crossing:
        px = [xe[i + 1] - 0.13 * (xe[i + 1] - xe[i]) for i, _ in crossing]
        py = [ye[j + 1] - 0.13 * (ye[j + 1] - ye[j]) for _, j in crossing]
        ax.plot(px, py, ls="none", marker="x", ms=4.0, mew=1.1, color="k", zorder=6, gid="self-intersecting")
    segs = boundaries(pl)
    blw = 2.4 if cell >= 0.35 else 1.8
    loc, larts, sharp_lines, sharp_beta = None, {}, [], []
    if bounds is None:
        arts = draw_boundaries(ax, segs, dashed=False, lw=blw)
    else:
        loc = refined_boundaries(pl, bounds)
        arts = draw_boundaries(ax, loc.steps, dashed=False, lw=blw)
        larts = draw_located(ax, loc, dashed=False, lw=blw)
    if sharp:
        sharp_lines = sharp_boundary(pl)
        draw_sharp_boundary(ax, sharp_lines)
        sharp_beta = sharp_boundary_stretched(pl)
        draw_sharp_boundary(ax, sharp_beta, stretched=True)
    format_axes(ax, pl, max_x=int(mw / 0.3), max_y=int(mh / 0.22))
    names = {pl.x_axis, pl.y_axis}
    ax.set_title(
        f"Ground states on the $({AXIS_TEX.get(pl.x_axis)}, {AXIS_TEX.get(pl.y_axis)})$ plane"
        + ("; shapes at one length scale" if true_scale else "")
        + "\n"
        + fixed_text(pl),
        fontsize=9,
        loc="left",
    )
    del names
    # colour bar and legend in the right margin
    cb_ax = fig.add_axes(((L + mw + 0.75) / W, (B + 0.52 * mh) / H, 0.14 / W, 0.45 * mh / H))
    from matplotlib.cm import ScalarMappable

    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cb_ax)
    cb.set_label("$c$")
    handles = [
        Line2D([], [], color=pair_color(k), lw=2.4, label=f"$N$: {k[0]}|{k[1]}") for k in sorted(set(arts) | set(larts))
    ]
    if loc is not None:
        handles += located_handles(loc)
    if sharp_lines:
        handles.append(sharp_boundary_handle())
    if sharp_beta:
        handles.append(sharp_boundary_handle(stretched=True))
    if n0:
        handles.append(Patch(facecolor=N0_SHADE, alpha=0.45, label="$N=0$"))
    if crossing:
        handles.append(Line2D([], [], ls="none", marker="x", color="k", label="self-\nintersecting"))
    if empty:
        handles.append(Patch(facecolor="#DDDDDD", label="no minimum"))
    if handles:
        fig.legend(
            handles=handles,
            loc="upper left",
            bbox_to_anchor=((L + mw + 0.58) / W, (B + 0.48 * mh) / H),
            frameon=False,
            title="boundaries" if (arts or larts) else None,
            handlelength=1.4,
            borderaxespad=0,
        )
    return PhaseMap(
        fig,
        ax,
        segs,
        shapes,
        len(shapes),
        empty,
        crossing,
        n0,
        arts,
        loc,
        larts,
        sharp_lines,
        sharp_beta,
        scale,
        bool(true_scale),
    )
