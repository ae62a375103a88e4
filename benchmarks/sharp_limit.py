"""Issue 13: the computed N = 0|4 boundary at α = 1 against the sharp-interface prediction.

For each ε the ground-state crossing C* in C is the root of E_0(C) − E_4(C) from direct solves
(equations convention, the paper's β = 20, κ0 = 3, m = 1):

* E_0: ``solve`` from the circle seed (the best uniform state, certified a minimum);
* E_4: ``solve`` warm-started along the N = 4 branch: the peanut seed at C = 0.25, continued
  down in C (each solve starts from the nearest N = 4 state already found), a bracket where
  E_0 − E_4 changes sign, then Brent's method (xtol 1e-7) on that bracket;
* every N = 4 state used is checked to have N = 4 and to be a certified minimum; if the branch
  is lost before E_0 − E_4 changes sign, the boundary there is the N = 4 existence limit, and the
  script says so instead of printing a crossing.

Resolution: a fixed N_mode per ε (32, 64, 128 for ε = 0.05, 0.02, 0.01), checked by doubling: at
C* both branches are re-solved at 2·N_mode (warm from the prolonged states) and C* is moved by
−Δf/f'(C*) (f = E_0 − E_4, f' from the bracket), i.e. the crossing at 2·N_mode to first order.

The prediction (core.sharp.boundary_C) is the inextensible sharp limit: W(C*) = √2 ε /(6π),
independent of α, κ0 and β.  Beside it, core.sharp.boundary_C_stretched: the same ε → 0 limit at
the finite β of the solves (both states keep a uniform stretch), which separates the ε-effect
from the β-effect.

    .venv/bin/python benchmarks/sharp_limit.py [--eps 0.05,0.02,0.01] [--alpha 1] [--beta 20]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import brentq

from loopsweep.core import Params
from loopsweep.core.errorest import prolong
from loopsweep.core.sharp import boundary_C, boundary_C_stretched, energy_sharp_params
from loopsweep.core.solve import solve

NMODE = {0.05: 32, 0.02: 64, 0.01: 128}
C_START = 0.25  # the peanut seed gives N = 4 here for every ε of the table (inside the spinodal)


class Lost(Exception):
    """The N = 4 branch is not a minimum at this C (it relaxed to another N or is a saddle)."""


class Branch4:
    """The N = 4 branch at one (α, ε, N_mode), warm-started from the nearest state found."""

    def __init__(self, p: Params):
        self.p = p
        self.states: dict[float, np.ndarray] = {}
        self.nsolve = 0
        self.wall = 0.0

    def solve(self, C: float):
        q = self.p.with_(C=float(C))
        start = "peanut" if not self.states else self.states[min(self.states, key=lambda c: abs(c - C))]
        t0 = time.perf_counter()
        s = solve(q, start)
        self.wall += time.perf_counter() - t0
        self.nsolve += 1
        if s.status != "converged" or s.info.get("N") != 4 or not s.stable:
            raise Lost(f"C={C:.6f}: {s.status}, N={s.info.get('N')}, stable={s.stable}")
        self.states[float(C)] = s.x
        return s


def circle(p: Params, C: float):
    s = solve(p.with_(C=float(C)), "circle")
    if s.status != "converged" or s.info.get("N") != 0 or not s.stable:
        raise RuntimeError(f"the circle is not a minimum at C={C}: {s.status}, N={s.info.get('N')}")
    return s


def crossing(p: Params, step: float = 0.01):
    """C* where E_0 = E_4, the bracket, f'(C*), the two solutions there, and the work."""
    b = Branch4(p)
    f = {}

    def fC(C: float) -> float:
        v = circle(p, C).E - b.solve(C).E
        f[float(C)] = v
        return v

    pred = boundary_C(p.eps)[0]
    # continue the N = 4 branch down from C_START to just above the prediction, then step down to a sign change
    C = C_START
    b.solve(C)
    while C - 0.02 > pred + 0.02:
        C -= 0.02
        b.solve(C)
    hi = C
    fhi = fC(hi)
    if fhi <= 0:
        raise RuntimeError(f"E_0 <= E_4 already at C={hi:.4f}: start higher")
    lo = hi
    while True:
        lo = hi - step
        try:
            flo = fC(lo)
        except Lost as e:
            return {"lost": str(e), "last_N4": hi, "f_last": fhi, "branch": b}
        if flo < 0:
            break
        hi, fhi = lo, flo
    Cs = brentq(fC, lo, hi, xtol=1e-7, rtol=1e-12)
    slope = (fhi - flo) / (hi - lo)
    s4 = b.solve(Cs)
    s0 = circle(p, Cs)
    return {"C": Cs, "slope": slope, "s0": s0, "s4": s4, "branch": b, "bracket": (lo, hi)}


def doubled(p: Params, r: dict) -> tuple[float, float]:
    """C* at 2·N_mode to first order: both branches re-solved at C* there, warm from the prolonged states."""
    Cs, s4 = r["C"], r["s4"]
    x, q = prolong(s4.x, s4.params, 2 * p.nmode)
    t4 = solve(q, x)
    if t4.status != "converged" or t4.info.get("N") != 4:
        return float("nan"), float("nan")
    t0 = solve(q, "circle")
    df = (t0.E - t4.E) - (r["s0"].E - s4.E)
    return Cs - df / r["slope"], max(abs(t4.E - s4.E) / abs(t4.E), abs(t0.E - r["s0"].E) / abs(t0.E))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--eps", default="0.05,0.02,0.01")
    ap.add_argument("--alpha", type=float, default=1.0)
    ap.add_argument("--beta", type=float, default=20.0)
    ap.add_argument("--no-double", action="store_true", help="skip the 2·N_mode check")
    a = ap.parse_args()
    rows = []
    for eps in (float(e) for e in a.eps.split(",")):
        n = NMODE.get(eps, 32 if eps >= 0.05 else 64 if eps >= 0.02 else 128)
        p = Params(alpha=a.alpha, beta=a.beta, eps=eps, kappa0=3.0, m=1, C=C_START, nmode=n)
        pred = boundary_C(eps)[0]
        t0 = time.perf_counter()
        r = crossing(p)
        wall = time.perf_counter() - t0
        if "lost" in r:
            print(
                f"eps={eps}: no N=0|4 crossing: the N=4 branch is lost below C={r['last_N4']:.4f} "
                f"(E_0 - E_4 = {r['f_last']:.3e} there) — {r['lost']}; predicted C*={pred:.5f}",
                flush=True,
            )
            continue
        Cs, s4, s0 = r["C"], r["s4"], r["s0"]
        C2, dE2 = (float("nan"), float("nan")) if a.no_double else doubled(p, r)
        err = max(s4.info.get("E_error", np.nan), s0.info.get("E_error", np.nan))
        E4s = energy_sharp_params(4, s4.params)
        predb = boundary_C_stretched(p)[0]
        rows.append((eps, Cs, pred, Cs - pred, n, err, C2, predb, wall, r["branch"].nsolve))
        print(
            f"eps={eps}: C*={Cs:.6f} predicted {pred:.6f} diff {Cs - pred:+.2e} (at beta: {predb:.6f}, "
            f"diff {Cs - predb:+.2e}) nmode={n} E_error={err:.1e} "
            f"| C* at 2·nmode {C2:.6f} (rel dE {dE2:.1e}) | E_4(C*)={s4.E:.6f} E_sharp,4(C*)={E4s:.6f} "
            f"| {r['branch'].nsolve} N=4 solves, {wall:.0f} s",
            flush=True,
        )
    print()
    print(f"alpha = {a.alpha:g}, beta = {a.beta:g}, kappa0 = 3, m = 1, equations convention")
    print(
        "| ε | computed C* | predicted C* (β → ∞) | difference | predicted C* (β) | difference | N_mode | E_error "
        "| C* at 2·N_mode |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for eps, Cs, pred, d, n, err, C2, predb, *_ in rows:
        print(
            f"| {eps:g} | {Cs:.6f} | {pred:.6f} | {d:+.2e} | {predb:.6f} | {Cs - predb:+.2e} | {n} | {err:.1e} "
            f"| {C2:.6f} |"
        )


if __name__ == "__main__":
    main()
