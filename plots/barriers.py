"""The barrier map (not a paper figure): per grid cell, the lowest certified energy barrier out of
the ground state and the lowest out of any metastable branch (``loopsweep barriers``' rows)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import FigureError
from ..sweep.plane import boundaries, plane
from .style import _mpl, draw_boundaries, fixed_text, format_axes, panel_size, pcolor


@dataclass
class BarrierMap:
    fig: object
    axes: list
    arrays: dict  # "ground" / "metastable" -> (nx, ny) lowest certified barrier (NaN: none)


def barrier_arrays(shape: tuple[int, int], bdf) -> dict:
    """The two (nx, ny) arrays of the map from a barriers table: min barrier_a (out of the
    ground state) and min barrier_b (out of a metastable branch) over the certified pairs of
    each cell.

    Parameters
    ----------
    shape : (int, int)
        The plane's grid shape.
    bdf : pandas.DataFrame
        Rows of a barriers file (``sweep.barriers.read_barriers``).

    Returns
    -------
    dict
    """
    out = {"ground": np.full(shape, np.nan), "metastable": np.full(shape, np.nan)}
    ok = bdf[bdf["status"] == "certified"]
    for (i, j), g in ok.groupby(["i", "j"]):
        out["ground"][int(i), int(j)] = float(g["barrier_a"].min())
        out["metastable"][int(i), int(j)] = float(g["barrier_b"].min())
    return out


def barrier_map(df, meta, bdf=None) -> BarrierMap:
    """Draw the two barrier panels over the census' plane, its phase boundaries on top.

    Parameters
    ----------
    df, meta
        The results store (``read_results``).
    bdf : pandas.DataFrame
        A barriers file's rows of the same census (``loopsweep barriers RESULTS``).

    Returns
    -------
    BarrierMap
    """
    if bdf is None:
        raise FigureError("the barrier map needs a barriers file: run `loopsweep barriers RESULTS` first")
    mpl, Figure = _mpl()
    pl = plane(df, meta)
    w, h = panel_size(pl)
    fig = Figure(figsize=(2 * (w + 1.55) + 0.2, h + 1.25), layout="constrained")
    axes = fig.subplots(1, 2)
    arrays = barrier_arrays(pl.shape, bdf)
    segs = boundaries(pl)
    titles = {
        "ground": "lowest barrier out of the ground state",
        "metastable": "lowest barrier out of a metastable branch",
    }
    for ax, key in zip(axes, ("ground", "metastable"), strict=True):
        A = arrays[key]
        # barriers span five decades (1e-5 near a fold to ~15 out of the α = 1024 ground state): a
        # log colour scale, non-positive values (none certified) left empty
        fin = A[np.isfinite(A) & (A > 0)]
        lo = float(fin.min()) if fin.size else 1e-3
        hi = float(fin.max()) if fin.size else 1.0
        norm = mpl.colors.LogNorm(vmin=lo, vmax=max(hi, lo * 10))
        qm = pcolor(ax, pl, np.where(A > 0, A, np.nan), cmap="magma", norm=norm, gid=f"heatmap {key}")
        draw_boundaries(ax, segs, dashed=True, by_kind=False, lw=1.6)
        format_axes(ax, pl, max_x=int(w / 0.33), max_y=int(h / 0.2))
        cb = fig.colorbar(qm, ax=ax, shrink=0.9, pad=0.02)
        cb.set_label(r"$\Delta E$")
        ax.set_title(titles[key], fontsize=9)
    fig.suptitle("Energy barriers (certified index-1 saddles); dashed: phase boundaries\n" + fixed_text(pl), fontsize=9)
    return BarrierMap(fig, list(axes), arrays)
