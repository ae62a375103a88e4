"""Paper Fig. metastable_phasediagram, bottom row: E of each branch against C at fixed α
(markers: local minima), C* dotted; or, with ``relative``, ΔE = E − E_ground of each branch."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import FigureError
from ..sweep.plane import LOG2_AXES, UNCONFIRMED, cut_axes, cut_marks, default_cuts, plane, sharp_cut
from .style import AXIS_TEX, _mpl, census_data, fixed_text, n_color, num


@dataclass
class Cuts:
    fig: object
    axes: list
    along: str  # the axis E is plotted against (C when C is swept)
    across: str  # the axis held fixed in each panel
    values: list  # the fixed values, one panel each
    # panel value -> {N: (along values, E, is_ground)} (NaN where no such minimum; E − E_ground if relative)
    curves: dict
    unconfirmed: dict  # panel value -> {N: bool array}: the resolution check did not confirm it
    marks: dict = field(default_factory=dict)  # panel value -> located boundaries on it (sweep.plane.cut_marks)
    sharp: dict = field(default_factory=dict)  # panel value -> {N: (along, E_sharp)} (sweep.plane.sharp_cut)
    relative: bool = False  # curves and marks are E − E_ground at each point
    ground: dict = field(default_factory=dict)  # panel value -> E_ground at each along value (NaN: no branch)


MARK_STYLE = {"crossing": dict(marker="D", ms=5), "stability_limit": dict(marker="v", ms=5.5)}


def energy_cuts(
    df, meta=None, cut_indices: list[int] | None = None, bounds=None, sharp: bool = False, relative: bool = False
) -> Cuts:
    """The energy cuts of a Census (or of a branch table ``df`` with its ``meta``).

    ``bounds`` (a boundaries file's rows) marks the located crossings (and
    stability limits) on each cut; ``sharp`` draws the sharp-limit energies of N = 0 and N = 4
    (``core.sharp``) beside the computed branches, within the computed energies' range.
    ``relative`` plots ΔE = E − E_ground instead: at each grid point of a cut, the energy of each
    branch above that point's ground state (``is_ground_state``; the lowest E where no row is
    marked), so branches a fraction of a percent apart are told apart; a located point is drawn at
    its E above the lower of its two branches there, and the sharp-limit energies are left out
    (there is no ground energy between grid points to subtract)."""
    df, meta = census_data(df, meta)  # a Census, or its branch table and provenance apart
    mpl, Figure = _mpl()
    from matplotlib.lines import Line2D

    pl = plane(df, meta)
    along, across = cut_axes(pl)
    along_is_y = along == pl.y_axis
    avals = pl.yv if along_is_y else pl.xv
    cvals = pl.xv if along_is_y else pl.yv
    idx = list(cut_indices) if cut_indices is not None else default_cuts(pl)
    if not idx:
        raise FigureError("no cut to draw")
    Ns = sorted(int(n) for n in df["N"].unique())
    n = len(idx)
    fig = Figure(figsize=(n * 2.55 + 0.6, 3.4), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, n, sharey=False))
    curves, unconfirmed, marks, sharps, grounds = {}, {}, {}, {}, {}
    has_verify = "verify_status" in df.columns
    m = float(pl.fixed.get("m", 1))
    for ax, k in zip(axs, idx, strict=True):
        sel = df[(df["i"] == k)] if along_is_y else df[(df["j"] == k)]
        pos = "j" if along_is_y else "i"
        per_n, per_n_unc = {}, {}
        # E_ground at each point of the cut: the ground-state row's E (the lowest where none is marked)
        Eg = np.full(len(avals), np.nan)
        at_p, e_all, g_all = sel[pos].to_numpy(int), sel["E"].to_numpy(float), sel["is_ground_state"].to_numpy(bool)
        for p in np.unique(at_p):
            here = at_p == p
            Eg[p] = e_all[here & g_all].min() if np.any(here & g_all) else e_all[here].min()
        grounds[float(cvals[k])] = Eg
        for N in Ns:
            E = np.full(len(avals), np.nan)
            gs = np.zeros(len(avals), bool)
            unc = np.zeros(len(avals), bool)
            s = sel[sel["N"] == N]
            vs = s["verify_status"].isin(UNCONFIRMED).to_numpy() if has_verify else np.zeros(len(s), bool)
            for p, e, g, u in zip(
                s[pos].to_numpy(), s["E"].to_numpy(), s["is_ground_state"].to_numpy(), vs, strict=True
            ):
                p = int(p)
                if not (e >= E[p]):  # lowest E of that N at the point (NaN compares False)
                    E[p] = e
                    gs[p] = bool(g)
                    unc[p] = bool(u)
            if relative:
                E = E - Eg  # ΔE = E − E_ground, point by point
            if np.any(np.isfinite(E)):
                per_n[N] = (np.asarray(avals, float), E, gs)
                per_n_unc[N] = unc
                col = n_color(N)
                ax.plot(avals, E, "-", color=col, lw=1.3, zorder=2, gid=f"cut N={N}")
                fin = np.isfinite(E)
                # a branch the resolution check did not confirm (a grid artifact): hollow grey
                ax.plot(
                    np.asarray(avals)[fin & unc],
                    E[fin & unc],
                    "o",
                    ms=4,
                    mfc="white",
                    mec="0.6",
                    mew=1.2,
                    ls="none",
                    zorder=3,
                    gid=f"unconfirmed N={N}",
                )
                fin = fin & ~unc
                ax.plot(
                    np.asarray(avals)[fin & ~gs],
                    E[fin & ~gs],
                    "o",
                    ms=4,
                    mfc="white",
                    mec=col,
                    mew=1.2,
                    ls="none",
                    zorder=3,
                )
                ax.plot(np.asarray(avals)[fin & gs], E[fin & gs], "o", ms=4, color=col, ls="none", zorder=3)
        curves[float(cvals[k])] = per_n
        unconfirmed[float(cvals[k])] = per_n_unc
        if bounds is not None:
            mk = cut_marks(pl, bounds, k)
            for kind, st in MARK_STYLE.items():
                sel = [d for d in mk if d["kind"] == kind]
                if sel:
                    ax.plot(
                        [d["at"] for d in sel],
                        [d["E"] - d["E_low"] if relative else d["E"] for d in sel],
                        ls="none",
                        mfc="none",
                        mec="k",
                        mew=1.1,
                        zorder=4,
                        gid=f"located {kind}",
                        **st,
                    )
            marks[float(cvals[k])] = mk
        if sharp and not relative:
            ylim = ax.get_ylim()
            sc = sharp_cut(pl, k)
            for N, (t, E) in sc.items():
                ax.plot(t, E, color=n_color(N), ls="--", lw=1.0, zorder=1.5, gid=f"sharp N={N}")
            ax.set_ylim(ylim)  # the inextensible limit may lie far off (β = 20): the computed range rules
            sharps[float(cvals[k])] = sc
        if along == "C":
            k0 = float(cvals[k]) if across == "kappa0" else pl.fixed.get("kappa0")
            if k0:
                cs = m / float(k0)
                if avals.min() - 0.05 <= cs <= avals.max() + 0.05:
                    ax.axvline(cs, color="k", ls=":", lw=1.1, zorder=1, gid="C*")
        ax.set_xlabel(f"${AXIS_TEX.get(along, along)}$")
        if along in LOG2_AXES:
            ax.set_xscale("log", base=2)
        ax.set_title(f"${AXIS_TEX.get(across, across)}={num(cvals[k])}$")
        ax.grid(alpha=0.25, lw=0.5)
    axs[0].set_ylabel(r"$\Delta E=E-E_\mathrm{ground}$" if relative else "$E$")
    handles = [Line2D([], [], color=n_color(N), marker="o", lw=1.3, ms=4, label=f"$N={N}$") for N in Ns]
    handles += [
        Line2D([], [], color="0.3", marker="o", mfc="white", ls="none", ms=4, label="local minimum"),
        Line2D([], [], color="0.3", marker="o", ls="none", ms=4, label="ground state"),
    ]
    if any(u.any() for d in unconfirmed.values() for u in d.values()):
        handles.append(
            Line2D(
                [], [], color="0.6", marker="o", mfc="white", ls="none", ms=4, label="not confirmed at 2× $N_{mode}$"
            )
        )
    if along == "C":
        handles.append(Line2D([], [], color="k", ls=":", label="$C^*=m/\\kappa_0$"))
    for kind, label in (("crossing", "located crossing"), ("stability_limit", "stability limit")):
        if any(d["kind"] == kind for mk in marks.values() for d in mk):
            handles.append(Line2D([], [], ls="none", mfc="none", mec="k", label=label, **MARK_STYLE[kind]))
    if sharps:
        handles.append(Line2D([], [], color="0.3", ls="--", lw=1.0, label="sharp limit $N=0, 4$"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 7), frameon=False)
    what = "Energy of each branch" + (" above the ground state" if relative else "")
    fig.suptitle(
        f"{what} against ${AXIS_TEX.get(along, along)}$ (markers: local minima)\n" + fixed_text(pl),
        fontsize=9,
    )
    values = [float(cvals[k]) for k in idx]
    return Cuts(fig, list(axs), along, across, values, curves, unconfirmed, marks, sharps, relative, grounds)
