"""Per-solve speed against error: Newton SQP vs SciPy trust-constr (exact and BFGS Hessians).

At the paper's Table 1 point (α = 1024, β = 20, ε = 0.05, κ0 = 3, C = 0.43, 'table'
convention), for every seed and N_mode = 16, 32, 64 (Nx = 4·N_mode), each solver runs
from the same seed; printed side by side in one run: median wall time of the
minimisation (over --repeat runs), iterations, final KKT residual, largest constraint
residual, and the energy error against an N_mode = 96 Newton solution of the same seed
(the same branch, so the error is discretisation + solver error).  BLAS is pinned to one
thread (two threads make problems of this size 3-6x slower).

    python benchmarks/solve.py [--repeat 5] [--nmodes 16,32,64] [--no-bfgs]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402

from loopsweep.core import Params  # noqa: E402
from loopsweep.core.problem import Problem  # noqa: E402
from loopsweep.core.seeds import seed  # noqa: E402
from loopsweep.core.solve import minimise, solve  # noqa: E402

POINT = dict(alpha=1024, beta=20, eps=0.05, kappa0=3, C=0.43, m=1, convention="table")
SEEDS = ("circle", "acorn", "peanut", "polygon")


def timed(p, x0, solver, repeat):
    walls, res = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        res = minimise(p, x0, solver, 1e-8, Problem(p))
        walls.append(time.perf_counter() - t)
    return statistics.median(walls), res


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--nmodes", default="16,32,64")
    ap.add_argument("--no-bfgs", action="store_true", help="skip trust-constr with BFGS Hessians (slow)")
    a = ap.parse_args()
    nmodes = [int(v) for v in a.nmodes.split(",")]
    solvers = ["newton", "trust-constr"] + ([] if a.no_bfgs else ["trust-constr-bfgs"])
    ref = {s: solve(Params(**POINT, nmode=96, nx=384), s, max_escapes=0).E for s in SEEDS}
    print(f"# Table 1 point {POINT}; reference: N_mode=96 Newton per seed; median of {a.repeat}")
    hdr = (
        f"{'nmode':>5} {'seed':<8} {'solver':<18} {'wall_ms':>9} {'iter':>5} {'kkt':>9} {'resid':>9} {'E':>12} "
        f"{'|dE|/E96':>9} {'status':<12}"
    )
    print(hdr)
    ratios = {}
    for nm in nmodes:
        p = Params(**POINT, nmode=nm, nx=4 * nm)
        for s in SEEDS:
            x0 = seed(s, p)
            for sv in solvers:
                rep = a.repeat if sv != "trust-constr-bfgs" else max(1, a.repeat // 5)
                w, r = timed(p, x0, sv, rep)
                E = r.energies.get("E", np.nan)
                err = abs(E - ref[s]) / abs(ref[s])
                ratios.setdefault((nm, sv), []).append(w)
                print(
                    f"{nm:>5} {s:<8} {sv:<18} {1e3 * w:>9.1f} {r.nit:>5} {r.kkt:>9.1e} {r.max_residual:>9.1e} "
                    f"{E:>12.6f} {err:>9.1e} {r.status:<12}",
                    flush=True,
                )
    print("\n# median wall time over seeds, and speed-up of newton")
    for nm in nmodes:
        med = {sv: statistics.median(ratios[(nm, sv)]) for sv in solvers}
        parts = [f"{sv} {1e3 * med[sv]:.1f} ms" for sv in solvers]
        sp = [f"x{med[sv] / med['newton']:.1f} vs {sv}" for sv in solvers if sv != "newton"]
        print(f"nmode {nm}: " + ", ".join(parts) + "  |  newton " + ", ".join(sp))


if __name__ == "__main__":
    sys.exit(main())
