"""The paper's Fig. PDE_solution from a flow file's data: the waterfall of c (red), κ (orange) and
g = h² (green) against σ at a sequence of times, inset loop shapes at chosen times (A, B, ...;
coloured by c with the concentration colour map of every figure, ``style.C_CMAP``, and one colour
bar), and the energy components against log t.  ``pde_solution(df, meta)`` draws the rows and
provenance ``sweep.io.flowfile.read_flow`` returns; ``loopsweep.api.plot_flow`` reads a flow
file and writes the figure."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..core.geometry import embedding, fine_fields
from ..core.params import Params
from ..errors import FlowFileError
from .style import C_CMAP, ENERGY_STYLE
from .style import FLOW_COLORS as COLORS


def _choose(ts: np.ndarray, n: int, must=()) -> list[int]:
    """Indices into ts (ascending): ``must`` first, then filled log-evenly in t to n in all."""
    idx = set(int(i) for i in must)
    if len(ts) <= n:
        return list(range(len(ts)))
    pos = ts[ts > 0]
    if pos.size:
        for t in np.geomspace(pos.min(), pos.max(), n):
            if len(idx) >= n:
                break
            j = int(np.argmin(np.abs(np.log(np.maximum(ts, pos.min() * 1e-3)) - np.log(t))))
            idx.add(j)
    return sorted(idx)[: max(n, len(must))]


DPI = 130  # default resolution of the flow figure (a store's figures default to 200)


def figure_names(path: str, fmt: str = "png") -> list[str]:
    """The file names ``plot_flow`` writes for the flow file ``path``: ``<stem>-pde_solution.<fmt>``."""
    stem = os.path.splitext(os.path.basename(path))[0]
    return [f"{stem}-pde_solution.{fmt}"]


@dataclass
class PDESolution:
    """Fig. PDE_solution: the matplotlib ``Figure``, the snapshot times drawn, the insets' axes and
    the colour bar of c they share."""

    fig: object
    inset_times: list  # the inset shapes' times, A, B, ... in order
    waterfall_times: list  # the waterfall curves' times, bottom to top
    insets: list = field(default_factory=list)  # the insets' Axes, A, B, ... in order
    colorbar: object = None  # the Colorbar of c beside the insets (the concentration colour map, style.C_CMAP)


def pde_solution(df, meta: dict, source: str = "", inset_times=None, curves: int = 12) -> PDESolution:
    """Draw Fig. PDE_solution from a flow file's rows and provenance (``read_flow``).

    Parameters
    ----------
    df : pandas.DataFrame
        The flow's rows (t, energies, dEdt, snapshot flags and coefficients, N).
    meta : dict
        Its provenance (params, flow settings, events).
    source : str
        The file's name, for messages.
    inset_times : sequence of float, optional
        Times for the inset shapes (nearest snapshots); default t = 0, the events, the end,
        filled log-evenly to five.
    curves : int
        Number of waterfall curves.

    Returns
    -------
    PDESolution

    Raises
    ------
    FlowFileError
        Malformed provenance, no snapshot rows, or a snapshot's coefficients of the wrong
        length or not finite.
    """
    import matplotlib
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    path = source or "the flow file"
    try:
        p = Params.from_dict(meta["params"])
        snaps = df[df["snapshot"].astype(bool)].reset_index(drop=True)
        ts = snaps["t"].to_numpy(float)
    except (KeyError, TypeError, ValueError) as e:
        raise FlowFileError(f"{path}: malformed flow file ({type(e).__name__}: {e})") from None
    if snaps.empty:
        raise FlowFileError(f"{path}: holds no snapshot rows")
    X = []
    for n, r in snaps.iterrows():
        parts = [np.asarray(r[c] if r[c] is not None else [], float) for c in ("coef_h", "coef_k", "coef_c")]
        for c, a in zip(("coef_h", "coef_k", "coef_c"), parts, strict=True):
            if a.size != p.n_coef:
                raise FlowFileError(
                    f"{path}: snapshot at t={ts[n]:.6g} has {a.size} {c} coefficients, expected "
                    f"{p.n_coef} (2·nmode+1 for nmode={p.nmode})"
                )
            if not np.all(np.isfinite(a)):
                raise FlowFileError(f"{path}: snapshot at t={ts[n]:.6g} has non-finite {c} coefficients")
        X.append(np.concatenate(parts))
    events = meta.get("events", [])
    ev_idx = [int(np.argmin(np.abs(ts - e["t"]))) for e in events]

    # inset choice: start, events (spread over at most 3), end
    if inset_times is None:
        must = [0, len(ts) - 1]
        # prefer the coarsening mergers (after the last creation), else any events
        last = max((n for n, e in enumerate(events) if e["kind"] == "creation"), default=-1)
        chosen = [ev_idx[n] for n, e in enumerate(events) if n > last and e["kind"] == "merger"] or ev_idx
        if chosen:
            pick = np.unique(np.linspace(0, len(chosen) - 1, min(3, len(chosen))).round().astype(int))
            must += [chosen[i] for i in pick]
        ins = _choose(ts, 5, must)
    else:
        ins = sorted({int(np.argmin(np.abs(ts - t))) for t in inset_times})
    wf = sorted(set(_choose(ts, curves, [0, len(ts) - 1])) | set(ins))
    letters = {i: chr(ord("A") + n) for n, i in enumerate(ins)}

    fig = Figure(figsize=(10, 12), constrained_layout=True)
    gs = fig.add_gridspec(3, len(ins), height_ratios=[1.25, 4.2, 2.6])
    # -- insets, coloured by c as every other figure's curves (style.C_CMAP), one colour bar for all
    cmap, norm = matplotlib.colormaps[C_CMAP], Normalize(0, 1)
    insets = []
    for n, i in enumerate(ins):
        ax = fig.add_subplot(gs[0, n])
        insets.append(ax)
        xs, ys = embedding(X[i], p, 512)
        _, _, _, c = fine_fields(X[i], p, 512)
        xs, ys = xs - xs.mean(), ys - ys.mean()
        pts = np.stack([np.append(xs, xs[0]), np.append(ys, ys[0])], 1)
        segs = np.stack([pts[:-1], pts[1:]], 1)
        lc = LineCollection(segs, cmap=cmap, norm=norm, linewidths=2.2, gid="inset curve")
        lc.set_array(np.clip(c, 0, 1))
        ax.add_collection(lc)
        th = np.linspace(0, 2 * np.pi, 200)
        ax.plot(np.cos(th), np.sin(th), "--", color="0.6", lw=0.8)
        ax.plot([xs[0]], [ys[0]], "o", ms=4, mfc="none", mec="k")
        r = 1.15 * max(1.0, np.max(np.abs(pts)))
        ax.set_xlim(-r, r)
        ax.set_ylim(-r, r)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"{letters[i]}: t = {ts[i]:.3g}, N = {int(snaps['N'][i])}", fontsize=9)
    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=insets, shrink=0.85, pad=0.01, aspect=12)
    cb.set_label("$c$")
    # -- waterfall
    ax = fig.add_subplot(gs[1, :])
    fields = [fine_fields(X[i], p, 512) for i in wf]
    lo = min(min(f[3].min(), f[2].min(), (f[1] ** 2).min()) for f in fields)
    hi = max(max(f[3].max(), f[2].max(), (f[1] ** 2).max()) for f in fields)
    step = 0.55 * (hi - lo)
    for row, (i, (sig, h, k, c)) in enumerate(zip(wf, fields, strict=True)):
        off = row * step
        ax.plot(sig, c + off, color=COLORS["c"], lw=1.3, label="c" if row == 0 else None)
        ax.plot(sig, k + off, color=COLORS["k"], lw=1.1, label="κ" if row == 0 else None)
        ax.plot(sig, h * h + off, color=COLORS["g"], lw=1.1, label="g = h²" if row == 0 else None)
        ax.text(2 * np.pi * 1.01, off + 0.5, f"t = {ts[i]:.3g}", fontsize=8, va="center")
        if i in letters:
            ax.text(-0.12, off + 0.5, letters[i], fontsize=11, fontweight="bold", va="center", ha="right")
    ax.set_xlim(0, 2 * np.pi)
    ax.set_xticks(np.linspace(0, 2 * np.pi, 5), ["0", "π/2", "π", "3π/2", "2π"])
    ax.set_xlabel("σ")
    ax.set_yticks([])
    ax.set_ylabel("")  # curves are stacked upwards in time; their t is on the right
    ax.legend(loc="upper left", fontsize=9, ncol=3)
    ax.set_title(
        f"gradient flow: α={p.alpha:g}, β={p.beta:g}, ε={p.eps:g}, κ0={p.kappa0:g}, C={p.C:g}, "
        f"M={meta['flow']['M']:g} ({p.convention} convention)",
        fontsize=10,
    )
    # -- energies against log t
    ax = fig.add_subplot(gs[2, :])
    t = df["t"].to_numpy(float)
    keep = t > 0
    for col, lab, colr, ls in ENERGY_STYLE:
        y = df[col].to_numpy(float)
        ax.plot(t[keep], np.maximum(y[keep], 1e-300), ls, color=colr, lw=1.6 if col == "E" else 1.1, label=lab)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("t")
    ax.set_ylabel("energy")
    for e in events:
        ax.axvline(e["t"], color="0.75", lw=0.7, ls=":")
    ax2 = ax.twinx()
    dedt = -df["dEdt"].to_numpy(float)
    ok = keep & (dedt > 0)
    ax2.plot(t[ok], dedt[ok], color="0.55", lw=0.8, label="−dE/dt")
    ax2.set_yscale("log")
    ax2.set_ylabel("−dE/dt", color="0.45")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, ncol=3, loc="lower left")
    return PDESolution(fig, [float(ts[i]) for i in ins], [float(ts[i]) for i in wf], insets, cb)
