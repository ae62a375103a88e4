"""Paper Fig. metastable_phasediagram, top row: per N, light = local minimum above the ground
state, dark = ground state."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import FigureError
from ...sweep.plane import Segment, boundaries, census_arrays, found_by_deflation, plane
from .style import OI, _mpl, draw_boundaries, fixed_text, format_axes, morph_name, n_color, panel_size, pcolor, tint


@dataclass
class Census:
    fig: object
    axes: dict  # N -> Axes
    arrays: dict  # N -> (nx, ny) int: 0 no such branch, 1 local minimum above the ground state, 2 ground state
    segments: list[Segment]
    crossed: dict  # N -> (nx, ny) bool: every branch of that N at the point self-intersects (drawn ×)
    deflated: dict  # N -> (nx, ny) bool: a branch of that N at the point was found by deflation only (drawn ◇)


def branch_census(df, meta) -> Census:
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
        draw_boundaries(ax, segs, dashed=True, by_kind=False, lw=1.4)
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
            Line2D([], [], color=OI["black"], marker="D", mfc="none", ls="none", ms=5, label="found by deflation only")
        )
    if any((A == 3).any() for A in arrays.values()):
        handles.append(Patch(facecolor="0.88", edgecolor="0.5", label="not confirmed at 2× N_mode (grid artifact)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), frameon=False)
    fig.suptitle(
        "Branch census (light: metastable, dark: ground state; dashed: phase boundaries)\n" + fixed_text(pl), fontsize=9
    )
    return Census(fig, axes, arrays, segs, crossed, deflated)
