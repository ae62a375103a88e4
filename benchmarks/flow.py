"""Gradient flow: wall time and steps to the paper's left-panel final state, adaptive against
fixed Δt, with constraint residuals and the final energy against solve's minimum; and the
right panel's merger times.

Left panel (paper Fig. PDE_solution): α = 64, C = 0.43, β = 20, ε = 0.05, κ0 = 3, M = 1,
N_mode = 32, Nx = 128 ('equations' convention), from the two-domain acorn (sharp profile)
with a Gaussian perturbation (std 0.01) of the c modes, run until stationary.  Right panel:
α = 256, C = 0.55 from the near-uniform state (h ≡ 1, κ ≡ 1, c ≡ C plus the perturbation).
BLAS is pinned to one thread.

    python benchmarks/flow.py [--fixed 1e-3,1e-2] [--right-t-end 5] [--skip-right]
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402

from loopsweep.core import Params, solve  # noqa: E402
from loopsweep.core.flow import FlowSettings, run_flow, start_state  # noqa: E402

LEFT = Params(alpha=64, C=0.43)
RIGHT = Params(alpha=256, C=0.55)


def row(label, res, E_ref, wall):
    s, st = res.series, res.stats
    ev = ", ".join(f"{e['N_from']}->{e['N_to']}@{e['t']:.4g}" for e in res.events) or "-"
    rise = float(np.max(np.diff(s["E"]))) if s["E"].size > 1 else 0.0
    rejected = st["rejected_error"] + st["rejected_energy"] + st["rejected_newton"]
    return (
        f"{label:<22} {wall:8.1f} {st['steps']:7d} {rejected:5d} "
        f"{s['t'][-1]:8.4g} {res.stop:<11} {s['N'][-1]:2d} {s['E'][-1]:.12f} {abs(s['E'][-1] - E_ref) / E_ref:9.1e} "
        f"{rise:9.1e} {st['max_res_turning']:8.1e} {st['max_res_mass']:8.1e} {st['max_res_closure']:8.1e}  {ev}"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fixed", default="1e-3,1e-2", help="fixed steps to compare (comma-separated)")
    ap.add_argument("--tols", default="1e-4,1e-6", help="adaptive tolerances")
    ap.add_argument("--right-t-end", type=float, default=5.0)
    ap.add_argument("--skip-right", action="store_true")
    a = ap.parse_args()

    t = time.perf_counter()
    peanut = solve(LEFT, "peanut")
    print(
        f"# solve N=4 minimum at the left-panel point: E = {peanut.E:.12f} (stable={peanut.stable}, "
        f"{time.perf_counter() - t:.2f} s)"
    )
    x0 = start_state(LEFT, "acorn", perturb=0.01, rng_seed=0)
    hdr = (
        f"{'run':<22} {'wall_s':>8} {'steps':>7} {'rej':>5} {'t_final':>8} {'stop':<11} {'N':>2} {'E_final':<14} "
        f"{'|dE|/E_min':>9} {'max dE':>9} {'res_turn':>8} {'res_mass':>8} {'res_clos':>8}  events"
    )
    print(hdr)
    t_stat = None
    for tol in [float(v) for v in a.tols.split(",") if v]:
        t = time.perf_counter()
        res = run_flow(LEFT, x0, FlowSettings(t_end=50.0, tol=tol))
        wall = time.perf_counter() - t
        print(row(f"adaptive tol={tol:g}", res, peanut.E, wall), flush=True)
        t_stat = t_stat or res.t
    for dt in [float(v) for v in a.fixed.split(",") if v]:
        t = time.perf_counter()
        # fixed steps run to the adaptive run's stationary time (or stop earlier when stationary);
        # the energy check is off so nothing but Δt controls the run
        res = run_flow(LEFT, x0, FlowSettings(t_end=max(t_stat or 10.0, 10 * dt), dt=dt, energy_check=False))
        wall = time.perf_counter() - t
        wall / max(res.stats["steps"], 1)
        print(row(f"fixed dt={dt:g}", res, peanut.E, wall), flush=True)
    # the paper's Δt = 1e-7: time a short stretch and extrapolate to the stationary time
    t = time.perf_counter()
    res = run_flow(LEFT, x0, FlowSettings(t_end=2e-4, dt=1e-7, energy_check=False, snapshots=0))
    per7 = (time.perf_counter() - t) / res.stats["steps"]
    n7 = (t_stat or 5.5) / 1e-7
    print(
        f"# paper's fixed dt=1e-7: {res.stats['steps']} steps timed, {1e3 * per7:.2f} ms/step -> "
        f"{n7:.2g} steps and ~{n7 * per7 / 3600:.0f} h to t={t_stat or 5.5:.3g} (not run)"
    )

    if a.skip_right:
        return
    print(f"\n# right panel: alpha=256, C=0.55 from the near-uniform state; t_end={a.right_t_end:g}")
    poly = solve(RIGHT, "polygon")
    print(f"# solve N=6 state at this point: E = {poly.E:.10f} (stable={poly.stable}, min_eig={poly.min_eig:.2g})")
    print(hdr)
    for pert, rs in ((0.01, 0), (0.001, 0), (0.01, 1)):
        xr = start_state(RIGHT, "uniform", perturb=pert, rng_seed=rs)
        t = time.perf_counter()
        res = run_flow(RIGHT, xr, FlowSettings(t_end=a.right_t_end))
        wall = time.perf_counter() - t
        print(row(f"perturb={pert:g} seed={rs}", res, poly.E, wall), flush=True)
        # coarsening mergers: those after the last creation event (earlier count changes are
        # the initial noise on c ≈ C straddling ½ and decaying, then the spinodal domains forming)
        last = max((i for i, e in enumerate(res.events) if e["kind"] == "creation"), default=-1)
        mergers = [
            f"{e['N_from']}->{e['N_to']} at t={e['t']:.3g} (after {e['t_prev']:.3g})"
            for e in res.events[last + 1 :]
            if e["kind"] == "merger"
        ]
        peak = res.events[last]["N_to"] if last >= 0 else int(res.series["N"][0])
        print(f"    coarsening mergers from N={peak}: " + "; ".join(mergers))


if __name__ == "__main__":
    main()
