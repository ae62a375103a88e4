"""Paper Fig. metastable_phasediagram, top row: per N, light = local minimum above the ground
state, dark = ground state."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import FigureError
from ..sweep.plane import (
    Segment,
    boundaries,
    census_arrays,
    existence_limits,
    found_by_deflation,
    plane,
    refined_boundaries,
)
from .style import (
    OI,
    _mpl,
    census_data,
    draw_boundaries,
    draw_located,
    fixed_text,
    format_axes,
    morph_name,
    n_color,
    panel_size,
    pcolor,
    tint,
)


@dataclass
class Census:
    fig: object
    axes: dict  # N -> Axes
    arrays: dict  # N -> (nx, ny) int: 0 no such branch, 1 local minimum above the ground state, 2 ground state
    segments: list[Segment]
    crossed: dict  # N -> (nx, ny) bool: every branch of that N at the point self-intersects (drawn ×)
    deflated: (
        dict  # N -> (nx, ny) bool: a branch of that N at the point was found first by the deflation pass (drawn ◇)
    )
    limits: dict = field(default_factory=dict)  # N -> sweep.plane.Limits drawn (with a boundaries file)
    located: object = None  # sweep.plane.Located when a boundaries file was given


def branch_census(df, meta=None, bounds=None) -> Census:
    """The branch census of a Census (or of a branch table ``df`` with its ``meta``).

    ``bounds`` (a boundaries file's rows) adds each N's existence limits
    (curves through the located points) and draws the refined phase boundaries."""
    df, meta = census_data(df, meta)  # a Census, or its branch table and provenance apart
    mpl, Figure = _mpl()
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    pl = plane(df, meta)
    arrays = census_arrays(pl)
    if not arrays:
        raise FigureError("the store holds no branches")
    w, h = panel_size(pl)
    w = min(w, 2.6)
    n = len(arrays)
    fig = Figure(figsize=(n * (w + 0.45) + 0.5, h + 1.5), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, n, sharey=True))
    segs = boundaries(pl)
    deflated = found_by_deflation(pl)
    loc = refined_boundaries(pl, bounds) if bounds is not None else None
    limits = existence_limits(pl, bounds) if bounds is not None else {}
    axes, crossed = {}, {}
    for N in arrays:
        X = np.zeros(pl.shape, bool)
        sub = pl.df[pl.df["N"] == N]
        for (i, j), g in sub.groupby(["i", "j"]):
            X[int(i), int(j)] = bool(g["self_intersect"].astype(bool).all())
        crossed[N] = X
    for k, (ax, (N, A)) in enumerate(zip(axs, arrays.items(), strict=True)):
        col = n_color(N)
        cmap = ListedColormap(["white", tint(col, 0.35), col, "0.88"])
        pcolor(ax, pl, A.astype(float), cmap=cmap, vmin=-0.5, vmax=3.5, gid=f"census {N}")
        if loc is None:
            draw_boundaries(ax, segs, dashed=True, by_kind=False, lw=1.4)
        else:
            draw_boundaries(ax, loc.steps, dashed=True, by_kind=False, lw=1.4)
            draw_located(ax, loc, dashed=True, by_kind=False, lw=1.4, markers=False)
        if N in limits:
            draw_limits(ax, limits[N], N)
        format_axes(ax, pl, max_x=int(w / 0.33), max_y=int(h / 0.2), secondary=(k == n - 1), ylabel=(k == 0))
        ci, cj = np.nonzero(crossed[N])
        if ci.size:
            ax.plot(pl.xt[ci], pl.yt[cj], "x", color="k", ms=4, mew=0.9, ls="none", zorder=4, gid=f"crossed {N}")
        di, dj = np.nonzero(deflated.get(N, np.zeros(pl.shape, bool)))
        if di.size:
            ax.plot(
                pl.xt[di],
                pl.yt[dj],
                "D",
                mfc="none",
                mec=OI["black"],
                ms=5,
                mew=1.0,
                ls="none",
                zorder=5,
                gid=f"deflated {N}",
            )
        nu = int((A == 3).sum())
        ax.set_title(
            f"$N={N}$ ({morph_name(N)})\n{int((A == 1).sum())} metastable, {int((A == 2).sum())} ground"
            + (f", {nu} unconfirmed" if nu else "")
        )
        axes[N] = ax
    handles = [
        Patch(facecolor=tint(OI["black"], 0.3), edgecolor="0.5", label="local minimum above the ground state"),
        Patch(facecolor=OI["black"], label="ground state (dark)"),
        Patch(facecolor="white", edgecolor="0.5", label="not a minimum / not found"),
    ]
    if any(X.any() for X in crossed.values()):
        handles.append(
            Line2D([], [], color="k", marker="x", ls="none", ms=4, label="self-intersecting (no self-avoidance)")
        )
    if any(X.any() for X in deflated.values()):
        handles.append(
            Line2D(
                [], [], color=OI["black"], marker="D", mfc="none", ls="none", ms=5, label="found by the deflation pass"
            )
        )
    if any(N in limits for N in arrays):
        handles.append(
            Line2D([], [], color="k", lw=1.2, marker="s", ms=3, mfc="white", label="existence limit (located)")
        )
    if any((A == 3).any() for A in arrays.values()):
        handles.append(Patch(facecolor="0.88", edgecolor="0.5", label="not confirmed at 2× N_mode (grid artifact)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), frameon=False)
    fig.suptitle(
        "Branch census (light: metastable, dark: ground state; dashed: phase boundaries)\n" + fixed_text(pl), fontsize=9
    )
    return Census(fig, axes, arrays, segs, crossed, deflated, {N: v for N, v in limits.items() if N in arrays}, loc)


def draw_limits(ax, lim, N: int):
    """One N's existence limits: a solid curve through the located points, the points as squares."""
    from matplotlib.collections import LineCollection

    if lim.links:
        ax.add_collection(
            LineCollection(lim.links, colors="k", linewidths=1.2, capstyle="round", zorder=5, gid=f"existence {N}")
        )
    ax.plot(
        lim.points[:, 0],
        lim.points[:, 1],
        "s",
        ms=3,
        mfc="white",
        mec="k",
        mew=0.7,
        ls="none",
        zorder=6,
        gid=f"existence points {N}",
    )
