"""Basin and kinetic-trapping maps of a dynamics file (``loopsweep dynamics``).

``basin_arrays`` computes, from the rows alone (numpy, no matplotlib), the per-cell data:

- for every named start (acorn, peanut, ...), the N of the state its flow reached (polished N if
  stationary, else the flow's N at its end);
- for the noisy starts, the fraction ending in each N;
- the trapping fraction: how many of the noisy starts end in a certified census branch that
  is *not* the point's ground state (a metastable branch the flow was caught in);
- the fraction whose endpoint is not certified (a saddle, not stationary, failed).

``basin_figure`` draws them: one panel per named start, one per N the noisy starts reach, and
the trapping map.  In the trapping map a dot marks a cell where some endpoint is not certified.
This module is not in ``FIGURES``, whose figures are drawn from a results store: a dynamics file is
another kind, and ``loopsweep dynamics --plot FILE`` draws it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sweep.dynamics import NOISY
from ..sweep.plane import axis_coord, cell_edges
from .style import _mpl, n_color

CERTIFIED = ("matched", "new_minimum")


@dataclass
class BasinData:
    """The per-cell arrays of a dynamics file; every array is (nx, ny), NaN where there is no row."""

    x_axis: str
    y_axis: str
    xv: np.ndarray
    yv: np.ndarray
    named: dict  # start name -> N reached (polished N where polished, else the flow's N)
    noisy_fraction: dict  # N -> fraction of the noisy starts ending in N
    trapped: np.ndarray  # fraction of noisy starts ending in a certified non-ground census branch
    uncertified: np.ndarray  # fraction of all starts whose endpoint is not certified
    noisy_count: np.ndarray


def _end_N(r) -> float:
    """The polished N of a stationary endpoint, else the flow's own N at its end: Newton from a
    state still coarsening can land far away (the paper (α, C) run: median move 0.86 relative),
    so its N says nothing about where the flow was going."""
    v = r.get("N_polished")
    if bool(r.get("stationary")) and v is not None and np.isfinite(v):
        return float(v)
    v = r.get("N_end")
    return float(v) if v is not None and np.isfinite(v) else np.nan


def basin_arrays(df, meta: dict) -> BasinData:
    """The basin and trapping data of a dynamics file's rows.

    Parameters
    ----------
    df : pandas.DataFrame
        ``read_dynamics``'s rows.
    meta : dict
        Its provenance (axes and values).

    Returns
    -------
    BasinData
    """
    xv = np.asarray(meta["x_values"], float)
    yv = np.asarray(meta["y_values"], float)
    shape = (xv.size, yv.size)
    named: dict[str, np.ndarray] = {}
    noisy_N: dict[int, np.ndarray] = {}
    nn = np.zeros(shape)
    trapped = np.zeros(shape)
    unc = np.zeros(shape)
    total = np.zeros(shape)
    for _, r in df.iterrows():
        i, j = int(r["i"]), int(r["j"])
        N = _end_N(r)
        total[i, j] += 1
        if r["status"] not in CERTIFIED:
            unc[i, j] += 1
        if r["start"] == NOISY:
            nn[i, j] += 1
            if np.isfinite(N):
                noisy_N.setdefault(int(N), np.zeros(shape))[i, j] += 1
            if r["status"] == "matched" and not bool(r["ground"]):
                trapped[i, j] += 1
        else:
            named.setdefault(str(r["start"]), np.full(shape, np.nan))[i, j] = N
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = {N: np.where(nn > 0, a / nn, np.nan) for N, a in sorted(noisy_N.items())}
        tr = np.where(nn > 0, trapped / nn, np.nan)
        un = np.where(total > 0, unc / total, np.nan)
    return BasinData(meta["x_axis"], meta["y_axis"], xv, yv, named, frac, tr, un, nn)


def _label(axis: str) -> str:
    return {"alpha": r"$\log_2\alpha$", "kappa0": r"$\kappa_0$", "C": r"$C$"}.get(axis, axis)


def basin_figure(df, meta: dict):
    """The basin and kinetic-trapping maps (a matplotlib Figure, no pyplot).

    Parameters
    ----------
    df : pandas.DataFrame
    meta : dict

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.basins`` holds the ``BasinData`` drawn.
    """
    bd = basin_arrays(df, meta)
    mpl, Figure = _mpl()
    from matplotlib.colors import BoundaryNorm, ListedColormap

    xe = cell_edges(axis_coord(bd.x_axis, bd.xv))
    ye = cell_edges(axis_coord(bd.y_axis, bd.yv))
    panels = [("named", k) for k in bd.named] + [("frac", N) for N in bd.noisy_fraction] + [("trap", None)]
    ncol = min(4, len(panels))
    nrow = -(-len(panels) // ncol)
    fig = Figure(figsize=(3.2 * ncol, 2.8 * nrow), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    allN = sorted({int(v) for a in bd.named.values() for v in a[np.isfinite(a)]} | set(bd.noisy_fraction))
    for ax, (kind, what) in zip(axes, panels, strict=False):
        if kind == "named":
            arr = bd.named[what]
            levels = allN or [0]
            cmap = ListedColormap([n_color(n) for n in levels])
            norm = BoundaryNorm([n - 1 for n in levels] + [levels[-1] + 1], len(levels))
            qm = ax.pcolormesh(xe, ye, np.ma.masked_invalid(arr).T, cmap=cmap, norm=norm)
            cb = fig.colorbar(qm, ax=ax, ticks=levels, shrink=0.9)
            cb.set_label("N reached")
            ax.set_title(f"from {what}")
        elif kind == "frac":
            qm = ax.pcolormesh(xe, ye, np.ma.masked_invalid(bd.noisy_fraction[what]).T, cmap="Greys", vmin=0, vmax=1)
            fig.colorbar(qm, ax=ax, shrink=0.9).set_label("fraction")
            ax.set_title(f"noisy starts ending in N = {what}")
        else:
            qm = ax.pcolormesh(xe, ye, np.ma.masked_invalid(bd.trapped).T, cmap="Reds", vmin=0, vmax=1)
            fig.colorbar(qm, ax=ax, shrink=0.9).set_label("fraction trapped")
            ax.set_title("kinetic trapping: noisy starts in a\nmetastable branch (dot: uncertified endpoint)")
            xc, yc = axis_coord(bd.x_axis, bd.xv), axis_coord(bd.y_axis, bd.yv)
            ii, jj = np.nonzero(np.nan_to_num(bd.uncertified) > 0)
            ax.plot(xc[ii], yc[jj], "k.", ms=3)
        ax.set_xlabel(_label(bd.x_axis))
        ax.set_ylabel(_label(bd.y_axis))
    for ax in axes[len(panels) :]:
        ax.set_visible(False)
    fig.basins = bd
    return fig
