"""A patterned state that exists only with the reaction: the flow from one noisy start at k = 0
and at k > 0, its end state, and (with --plot) a figure of c(σ, t) and the final shapes.

With ∂t c = … − ∂s J − k (c − C), coarsening is arrested (microphase separation, as in
Oono–Puri's and Ohta–Kawasaki's models).  For each k the table gives the stop reason, the final
time, N at the end, max|ẋ| (the driven flow's stationarity measure, ≤ stat_vel = 1e-7), the
mergers after the spinodal, and two scales from theory: the linear unstable band of
ω(q) = −M q² α (W''(C) + ε² q²) − k (docs/flow.md; κ0 = 0 and h frozen) in mode numbers j = q
on the circle of length 2π, and N_OK = 4π/d with d³ = 384 γ M / k, γ = α ε /(6√2) — the period
that minimises interface plus reaction (Ohta–Kawasaki) energy per length for a sharp
square wave at C = 1/2, with no bending.  BLAS is pinned to one thread.

    python benchmarks/arrest.py [--alpha 256] [--C 0.5] [--k 0,40] [--t-end 50] [--plot docs/flow-arrest.png]
"""

from __future__ import annotations

import argparse
import math
import os
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402

from loopsweep.core import Params  # noqa: E402
from loopsweep.core.energy import d2W  # noqa: E402
from loopsweep.core.flow import FlowSettings, run_flow, start_state  # noqa: E402
from loopsweep.core.geometry import embedding, fine_fields  # noqa: E402


def unstable_band(p: Params, k: float, M: float = 1.0) -> tuple[float, float] | None:
    """The mode numbers (q on the circle of length 2π) with ω(q) > 0, or None when the band is closed.

    Parameters
    ----------
    p : Params
    k : float
        Reaction rate.
    M : float
        Mobility.

    Returns
    -------
    (float, float) or None
        (q_lo, q_hi); q_lo = 0 at k = 0.
    """
    w2 = float(d2W(p.C))
    # ω > 0  ⇔  ε² Q² + W'' Q + k/(Mα) < 0  with Q = q²
    disc = w2 * w2 - 4 * p.eps**2 * k / (M * p.alpha)
    if w2 >= 0 or disc <= 0:
        return None
    lo, hi = (-w2 - math.sqrt(disc)) / (2 * p.eps**2), (-w2 + math.sqrt(disc)) / (2 * p.eps**2)
    return math.sqrt(max(lo, 0.0)), math.sqrt(hi)


def n_ok(p: Params, k: float, M: float = 1.0) -> float:
    """4π/d, d³ = 384 γ M / k: the Ohta–Kawasaki sharp-interface period at C = 1/2 as N (∞ at k = 0)."""
    if k == 0:
        return math.inf
    gamma = p.alpha * p.eps / (6 * math.sqrt(2))
    return 4 * math.pi / (384 * gamma * M / k) ** (1 / 3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alpha", type=float, default=256.0)
    ap.add_argument("--C", type=float, default=0.5)
    ap.add_argument("--eps", type=float, default=0.05)
    ap.add_argument("--nmode", type=int, default=32)
    ap.add_argument("--k", default="0,40", help="reaction rates, comma-separated")
    ap.add_argument("--t-end", type=float, default=50.0)
    ap.add_argument("--noise", type=float, default=0.01)
    ap.add_argument("--rng-seed", type=int, default=0)
    ap.add_argument("--plot", default=None, help="draw the figure to this PNG")
    a = ap.parse_args()
    p = Params(alpha=a.alpha, C=a.C, eps=a.eps, nmode=a.nmode)
    x0 = start_state(p, "uniform", perturb=a.noise, rng_seed=a.rng_seed)
    print(
        f"alpha={p.alpha:g} C={p.C:g} eps={p.eps:g} kappa0={p.kappa0:g} beta={p.beta:g} nmode={p.nmode} "
        f"noisy start (std {a.noise:g}, rng seed {a.rng_seed}), t_end {a.t_end:g}"
    )
    print(
        f"{'k':>6} {'stop':>10} {'t':>7} {'N':>3} {'max|xdot|':>9} {'band j':>11} {'N_OK':>5} {'wall':>6}  N changes after t = 1e-3"
    )
    runs = []
    for k in (float(v) for v in a.k.split(",")):
        t0 = time.perf_counter()
        fs = FlowSettings(t_end=a.t_end, snapshots=80, snap_t0=1e-3, react=k, max_steps=50000)
        r = run_flow(p, x0, fs)
        wall = time.perf_counter() - t0
        band = unstable_band(p, k)
        bt = "closed" if band is None else f"{band[0]:.2f}-{band[1]:.2f}"
        ev = ", ".join(f"{e['N_from']}->{e['N_to']} {e['t']:.3g}" for e in r.events if e["t"] > 1e-3)
        s = r.series
        print(
            f"{k:6g} {r.stop!s:>10} {s['t'][-1]:7.3g} {s['N'][-1]:3d} {s['rate'][-1]:9.2e} {bt:>11} "
            f"{n_ok(p, k):5.1f} {wall:5.0f}s  {ev}"
        )
        runs.append((k, r))
    if a.plot:
        draw(p, runs, a.plot)
        print(f"wrote {a.plot} ({os.path.getsize(a.plot) / 1024:.0f} kB)")


def draw(p: Params, runs: list, path: str) -> None:
    """c(σ, t) against log t for each run (one row each) and its final shape coloured by c.

    Parameters
    ----------
    p : Params
    runs : list of (float, FlowResult)
    path : str
        The PNG.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    fig, axes = plt.subplots(
        len(runs),
        2,
        figsize=(8.0, 2.8 * len(runs)),
        gridspec_kw={"width_ratios": [2.3, 1]},
        squeeze=False,
        layout="constrained",
    )
    for (k, r), (ax, axs) in zip(runs, axes, strict=True):
        snaps = [(t, x) for _, t, x in r.snapshots if t >= 1e-3]
        T = np.array([t for t, _ in snaps])
        sig = fine_fields(snaps[0][1], p, 256)[0]
        Cmat = np.array([fine_fields(x, p, 256)[3] for _, x in snaps])
        im = ax.pcolormesh(sig / (2 * np.pi), T, Cmat, shading="nearest", cmap="viridis", vmin=0, vmax=1)
        ax.set_yscale("log")
        ax.set_ylim(T[0], T[-1])
        ax.set_xlabel(r"$\sigma / 2\pi$")
        ax.set_ylabel("t")
        for e in r.events:
            if e["t"] > 1e-3 and e["kind"] == "merger":
                ax.axhline(e["t"], color="w", lw=0.6, ls=":")
        s = r.series
        state = "stationary" if r.stop == "stationary" else f"not stationary, max|dx/dt| = {s['rate'][-1]:.1e}"
        ax.set_title(f"k = {k:g}: N = {s['N'][-1]} at t = {s['t'][-1]:.3g} ({state})", fontsize=9)
        xy = np.column_stack(embedding(r.x, p, 512))
        c = fine_fields(r.x, p, 512)[3]
        seg = np.stack([xy, np.roll(xy, -1, axis=0)], axis=1)
        lc = LineCollection(seg, cmap="viridis", norm=plt.Normalize(0, 1), linewidths=3)
        lc.set_array(c)
        axs.add_collection(lc)
        axs.set_xlim(xy[:, 0].min() - 0.2, xy[:, 0].max() + 0.2)
        axs.set_ylim(xy[:, 1].min() - 0.2, xy[:, 1].max() + 0.2)
        axs.set_aspect("equal")
        axs.set_axis_off()
        axs.set_title("end state", fontsize=9)
    fig.colorbar(im, ax=axes[:, 1].tolist(), label="c", fraction=0.05, pad=0.02)
    fig.suptitle(
        rf"reaction $-k(c-C)$ arrests coarsening: $\alpha$ = {p.alpha:g}, C = {p.C:g}, $\varepsilon$ = {p.eps:g}, "
        rf"$\kappa_0$ = {p.kappa0:g}, one noisy start",
        fontsize=10,
    )
    fig.savefig(path, dpi=90)


if __name__ == "__main__":
    main()
