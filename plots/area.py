"""The enclosed area A/π of the ground state on the plane (the ``area_enclosed`` column), phase
boundaries dashed: how far each ground state is squeezed from the rest-length circle's A/π = 1."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sweep.plane import Segment, boundaries, ground_array, plane, refined_boundaries
from .style import _mpl, census_data, draw_boundaries, draw_located, fixed_text, format_axes, panel_size, pcolor


@dataclass
class AreaMap:
    fig: object
    ax: object
    array: np.ndarray  # (nx, ny) A/π of the ground state (NaN: none, or a store that predates the column)
    segments: list[Segment]
    located: object = None  # sweep.plane.Located when a boundaries file was given


def _area(r) -> float:
    v = r.get("area_enclosed")
    return float(v) if v is not None and np.isfinite(v) else np.nan


def area_map(df, meta=None, bounds=None) -> AreaMap:
    """The map of A/π of a Census (or of a branch table ``df`` with its ``meta``).

    ``bounds`` (a boundaries file's rows) draws refined boundaries."""
    df, meta = census_data(df, meta)  # a Census, or its branch table and provenance apart
    mpl, Figure = _mpl()
    pl = plane(df, meta)
    w, h = panel_size(pl)
    fig = Figure(figsize=(w + 1.75, h + 1.25), layout="constrained")
    ax = fig.subplots(1, 1)
    A = ground_array(pl, _area)
    fin = A[np.isfinite(A)]
    lo, hi = (float(fin.min()), float(fin.max())) if fin.size else (0.0, 1.0)
    qm = pcolor(ax, pl, A, cmap="viridis", vmin=lo, vmax=max(hi, lo + 1e-12), gid="heatmap area")
    segs = boundaries(pl)
    loc = refined_boundaries(pl, bounds) if bounds is not None else None
    if loc is None:
        draw_boundaries(ax, segs, dashed=True, by_kind=False, lw=1.6)
    else:
        draw_boundaries(ax, loc.steps, dashed=True, by_kind=False, lw=1.6)
        draw_located(ax, loc, dashed=True, by_kind=False, lw=1.6)
    format_axes(ax, pl, max_x=int(w / 0.33), max_y=int(h / 0.2))
    cb = fig.colorbar(qm, ax=ax, shrink=0.9, pad=0.02)
    cb.set_label(r"$A/\pi$ of the ground state")
    note = "" if fin.size else "  [the store has no area_enclosed column]"
    fig.suptitle("Enclosed area; dashed: phase boundaries" + note + "\n" + fixed_text(pl), fontsize=9)
    return AreaMap(fig, ax, A, segs, loc)
