"""Paper Fig. energy_decomp: E_bend/E and E_metric/E of the ground state, phase boundaries dashed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sweep.plane import Segment, boundaries, ground_array, plane, refined_boundaries
from .style import (
    PART_TEX,
    _mpl,
    c_star_line,
    census_data,
    draw_boundaries,
    draw_located,
    fixed_text,
    format_axes,
    panel_size,
    pcolor,
)


@dataclass
class Fractions:
    fig: object
    axes: list
    arrays: dict  # "bend" / "metric" -> (nx, ny) array of E_part/E of the ground state (NaN: none)
    segments: list[Segment]
    located: object = None  # sweep.plane.Located when a boundaries file was given


def _ratio(part):
    def f(r):
        E = float(r["E"])
        return float(r[part]) / E if E != 0 else np.nan

    return f


def energy_fractions(df, meta=None, bounds=None) -> Fractions:
    """The energy-fraction maps of a Census (or of a branch table ``df`` with its ``meta``).

    ``bounds`` (a boundaries file's rows) draws refined boundaries
    (dashed curves through the located points; steps for the pairs not refined)."""
    df, meta = census_data(df, meta)  # a Census, or its branch table and provenance apart
    mpl, Figure = _mpl()
    pl = plane(df, meta)
    w, h = panel_size(pl)
    fig = Figure(figsize=(2 * (w + 1.55) + 0.2, h + 1.25), layout="constrained")
    axes = fig.subplots(1, 2)
    segs = boundaries(pl)
    loc = refined_boundaries(pl, bounds) if bounds is not None else None
    arrays = {}
    panels = (("bend", "E_bend", "viridis"), ("metric", "E_metric", "cividis"))
    for ax, (key, part, cmap) in zip(axes, panels, strict=True):
        A = ground_array(pl, _ratio(part))
        arrays[key] = A
        fin = A[np.isfinite(A)]
        vmax = float(fin.max()) if fin.size else 1.0
        qm = pcolor(ax, pl, A, cmap=cmap, vmin=0.0, vmax=max(vmax, 1e-12), gid=f"heatmap {key}")
        if loc is None:
            draw_boundaries(ax, segs, dashed=True, by_kind=False, lw=1.6)
        else:
            draw_boundaries(ax, loc.steps, dashed=True, by_kind=False, lw=1.6)
            draw_located(ax, loc, dashed=True, by_kind=False, lw=1.6)
        c_star_line(ax, pl, color="w", lw=1.0)
        format_axes(ax, pl, max_x=int(w / 0.33), max_y=int(h / 0.2))
        cb = fig.colorbar(qm, ax=ax, shrink=0.9, pad=0.02)
        cb.set_label(rf"${PART_TEX[part]}/E$")
        ax.set_title(rf"${PART_TEX[part]}/E$ of the ground state")
    fig.suptitle(
        "Energy fractions; dashed: phase boundaries"
        + ("; dotted: $C^*=m/\\kappa_0$" if "C" in (pl.x_axis, pl.y_axis) else "")
        + "\n"
        + fixed_text(pl),
        fontsize=9,
    )
    return Fractions(fig, list(axes), arrays, segs, loc)
