"""Why saddle escapes and some warm starts take 50–150 Newton steps: the slow path they follow.

At the paper's α = 16, C_total = 3.3 (C = 0.5252, 'table' convention, ε = 0.05) the polygon
seed converges in a few steps to an N = 6 saddle; its escape then dissolves one of the three c
domains and ends on the N = 4 minimum.  This script reruns that escape side (the push of
``core.solve._escape``, first sign) with an observer on every accepted Newton iterate and prints

  * per iterate: the energy drop, the step ‖Δx‖ and the interface positions (arc length where
    c crosses ½) — during the dissolution they move by 0.003–0.02 a step, well under the
    interface width ε;
  * for a sample of iterates: E along the secant x_k + m (x_k − x_{k−1}), projected onto the
    constraints, for m = 1, 2, 4, 8 — if longer steps along the path helped, these would be
    below E(x_k); they are above it (the path bends at the scale of one step);
  * the iterations of the saddle run and both escape sides at N_mode 24–96 (the same count at
    every resolution: the slow path is the model's, not the discretisation's).

    python benchmarks/creep.py [--alpha 16] [--Ctotal 3.3] [--every 6]
"""

from __future__ import annotations

import argparse
import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402

from loopsweep.core.newton import newton_sqp, project  # noqa: E402
from loopsweep.core.params import Params  # noqa: E402
from loopsweep.core.problem import Problem  # noqa: E402
from loopsweep.core.seeds import seed  # noqa: E402
from loopsweep.core.solve import ESCAPE_DC  # noqa: E402
from loopsweep.core.spectral import ops  # noqa: E402
from loopsweep.core.stability import certificate  # noqa: E402


class Observer:
    """An early-stop test that never stops: it records every accepted iterate and its energy."""

    def __init__(self):
        self.xs: list[np.ndarray] = []
        self.Es: list[float] = []

    def __call__(self, x, E, pure):
        self.xs.append(np.array(x))
        self.Es.append(float(E))
        return None


def interfaces(x: np.ndarray, p: Params, m: int = 2048) -> np.ndarray:
    """Arc-length positions where c crosses ½ (on m points)."""
    o = ops(p.nmode, p.nx)
    F = o.fine(m)
    nc = o.nc
    c, h = F @ x[2 * nc :], F @ x[:nc]
    s = np.cumsum(h) * (2 * np.pi / m)
    sgn = np.sign(c - 0.5)
    return s[np.nonzero(sgn != np.roll(sgn, -1))[0]]


def escape_runs(p: Params, observe: bool):
    """The saddle run from the polygon seed, then both escape sides; (iterations, observer)."""
    prob = Problem(p)
    r0 = newton_sqp(prob, seed("polygon", p))
    cert = certificate(prob, r0.x, r0.lam)
    o = prob.o
    d = cert.direction
    s = ESCAPE_DC / max(float(np.max(np.abs(o.B @ d[2 * o.nc :]))), 1e-3)
    its, first = [r0.nit], None
    for sign in (1.0, -1.0):
        x0, _ = project(prob, r0.x + sign * s * d)
        obs = Observer() if observe and first is None else None
        r = newton_sqp(prob, x0, stop=obs)
        its.append(r.nit)
        first = first or obs
    return its, cert.min_eig, first, prob


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--alpha", type=float, default=16.0)
    ap.add_argument("--Ctotal", type=float, default=3.3)
    ap.add_argument("--every", type=int, default=6, help="print every k-th iterate")
    a = ap.parse_args()
    p = Params(alpha=a.alpha, C=a.Ctotal / (2 * np.pi), eps=0.05, nmode=32, convention="table")
    its, min_eig, obs, prob = escape_runs(p, True)
    print(f"# alpha = {a.alpha:g}, C = {p.C:.4f}, N_mode 32: saddle min_eig {min_eig:.2e}")
    print(f"# Newton steps: saddle {its[0]}, escape side 1 {its[1]}, side 2 {its[2]}")
    print("#  k   E_k - E_{k+1}    |dx|     interfaces (arc length)")
    xs, Es = obs.xs, obs.Es
    for k in range(1, len(xs), a.every):
        dE = Es[k - 1] - Es[k]
        dx = float(np.linalg.norm(xs[k] - xs[k - 1]))
        print(f"{k:4d}  {dE:12.2e}  {dx:8.2e}   " + " ".join(f"{v:.3f}" for v in interfaces(xs[k], p)))
    print("# E(secant extrapolation) - E(x_k), m = 1 2 4 8 (positive: no gain from a longer step)")
    for k in range(2, len(xs) - 10, a.every):
        x0, x1 = xs[k - 1], xs[k]
        row = []
        for m in (1, 2, 4, 8):
            y, ok = project(prob, x1 + m * (x1 - x0))
            row.append(prob.energy(y) - Es[k] if ok and prob.min_h(y) > 0 else float("nan"))
        print(f"{k:4d}  " + " ".join(f"{v:10.2e}" for v in row))
    print("# Newton steps (saddle, side 1, side 2) against N_mode")
    for nm in (24, 32, 48, 64, 96):
        its, min_eig, _, _ = escape_runs(p.with_(nmode=nm, nx=4 * nm), False)
        print(f"N_mode {nm:3d}: {its}  (saddle min_eig {min_eig:.2e})")


if __name__ == "__main__":
    main()
