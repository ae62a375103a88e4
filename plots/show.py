"""Paper Fig. metastables: one column per branch — the real-space curve coloured by c over the
rest circle, and c, κ, g = h² against σ."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.geometry import embedding, fine_fields
from ..errors import FigureError
from ..sweep.plane import ShowState
from .style import C_CMAP, OI, PART_TEX, _mpl, closed_segments, math_num, morph_name


@dataclass
class Show:
    fig: object
    columns: list  # (top Axes, bottom Axes) per state, in drawing order
    states: list  # ShowState, in drawing order
    data: list  # per column: dict sigma, c, kappa, g, X, Y


def _parts_text(p: dict) -> str:
    """Every energy part the state has (PART_TEX's order, the terms'), two to a line."""
    items = [rf"${PART_TEX[k]}={math_num(p[k])}$" for k in PART_TEX if k in p]
    return "\n".join(", ".join(items[i : i + 2]) for i in range(0, len(items), 2))


def show_states(states: list[ShowState], title: str = "") -> Show:
    """Paper Fig. metastables: one column per state (``Census.states``, a state file's states), in order.

    Top, the real-space curve coloured by c, the rest circle dashed and a dot at σ = 0; bottom,
    c, κ and g = h² against σ; E and its parts head each column.  ``title`` heads the figure.
    """
    mpl, Figure = _mpl()
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    if not states:
        raise FigureError("no state to show")
    n = len(states)
    fig = Figure(figsize=(n * 2.45 + 0.9, 5.6), layout="constrained")
    gs = fig.add_gridspec(2, n, height_ratios=[1.15, 1.0])
    cmap, norm = mpl.colormaps[C_CMAP], Normalize(0.0, 1.0)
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
    for col, (st, (X, Y), d) in enumerate(zip(states, curves, data, strict=True)):
        top = fig.add_subplot(gs[0, col], sharex=top0, sharey=top0)
        top0 = top0 or top
        bot = fig.add_subplot(gs[1, col])
        t = np.linspace(0, 2 * np.pi, 200)
        top.plot(np.cos(t), np.sin(t), ls="--", color="0.6", lw=1.0, zorder=1)
        cm = 0.5 * (d["c"] + np.roll(d["c"], -1))
        top.add_collection(
            LineCollection(
                closed_segments(X, Y),
                array=cm,
                cmap=cmap,
                norm=norm,
                linewidths=2.4,
                capstyle="round",
                zorder=2,
                gid="state curve",
            )
        )
        top.plot([X[0]], [Y[0]], "o", color="k", ms=4.5, zorder=3)
        top.set_aspect("equal")
        top.set_xlim(-R, R)
        top.set_ylim(-R, R)
        top.tick_params(labelsize=7)
        p = st.parts
        extra = f" — {st.note}" if st.note else ""
        top.set_title(
            f"$N={st.N}$ ({morph_name(st.N)}){extra}\n$E={math_num(p['E'])}$\n" + _parts_text(p),
            fontsize=8,
        )
        s = d["sigma"]
        bot.plot(s, d["c"], color=OI["vermillion"], lw=1.6, label="$c$")
        bot.plot(s, d["kappa"], color=OI["orange"], lw=1.4, ls="--", label=r"$\kappa$")
        bot.plot(s, d["g"], color=OI["green"], lw=1.4, ls="-.", label="$g=h^2$")
        bot.axhline(0, color="0.8", lw=0.6, zorder=0)
        bot.set_xlim(0, 2 * np.pi)
        bot.set_xticks(np.arange(5) * np.pi / 2, ["0", r"$\pi/2$", r"$\pi$", r"$3\pi/2$", r"$2\pi$"])
        bot.set_xlabel(r"$\sigma$")
        columns.append((top, bot))
    columns[0][1].legend(
        handles=[
            Line2D([], [], color=OI["vermillion"], lw=1.6, label="$c$"),
            Line2D([], [], color=OI["orange"], lw=1.4, ls="--", label=r"$\kappa$"),
            Line2D([], [], color=OI["green"], lw=1.4, ls="-.", label="$g=h^2$"),
        ],
        loc="best",
        frameon=False,
        fontsize=8,
    )
    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=[c[0] for c in columns], shrink=0.8, pad=0.02)
    cb.set_label("$c$")
    if title:
        fig.suptitle(title, fontsize=9)
    return Show(fig, columns, list(states), data)
