"""E_error against the true discretisation error, over a zoo of hard cases (issue 9).

For each scene and branch: solve at the lowest N_mode from a seed, continue (prolonged
coefficients) up the N_modes listed and to a reference N_ref; the true relative error at N is
|E_N − E_ref| / |E_ref|.  Each estimator variant of core.errorest (zero-padding to
M = factor·N, re-projection, k Newton steps at M) and the old tail model (error ≈ tail²)
is evaluated at every row, with its cost relative to a solve from the seed at that N.

    .venv/bin/python benchmarks/error_estimate.py [--quick] [--json out.json]

Prints one table per variant column set; "ratio" is E_error / true error.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from loopsweep.core import Params
from loopsweep.core.errorest import error_estimate, prolong
from loopsweep.core.geometry import tail_ratio
from loopsweep.core.solve import solve

TABLE = dict(alpha=1024.0, C=0.43, convention="table")
# (name, params, seed, N_modes, N_ref)
SCENES = [
    ("table", TABLE, "acorn", (16, 24, 32, 48, 64), 192),
    ("table", TABLE, "peanut", (16, 24, 32, 48, 64), 192),
    ("table", TABLE, "circle", (16,), 32),
    ("table", TABLE, "polygon", (32,), 128),
    ("a64", dict(alpha=64.0, C=0.43), "peanut", (16, 32), 128),
    ("eps0.02", dict(alpha=1024.0, C=0.24, eps=0.02), "acorn", (32, 64, 128), 384),
    ("eps0.02", dict(alpha=1024.0, C=0.24, eps=0.02), "peanut", (32, 64, 128), 384),
    ("eps0.01", dict(TABLE, eps=0.01), "peanut", (48, 64, 128), 384),
    ("eps0.005", dict(TABLE, eps=0.005), "peanut", (96, 128), 512),
]
QUICK = [s for s in SCENES if s[0] in ("table", "a64")]
VARIANTS = [("pad1.5", 1.5, 0), ("pad2", 2.0, 0), ("step1.5", 1.5, 1), ("step2", 2.0, 1), ("step2x2", 2.0, 2)]


def rows_for(name, kw, seed_name, nmodes, nref):
    out = []
    p0 = Params(nmode=nmodes[0], nx=None, **kw)
    sol = solve(p0, seed_name)
    sols = {}
    for n in sorted(set(nmodes) | {nref}):
        if n != p0.nmode:
            # continuation along the branch: no saddle escapes, so the reference is the same state
            x, q = prolong(sol.x, sol.params, n)
            sol = solve(q, x, max_escapes=0)
        sols[n] = sol
    ref = sols[nref]
    for n in nmodes:
        s = sols[n]
        solve(s.params, seed_name)  # warm the operator cache
        t0 = time.perf_counter()
        solve(s.params, seed_name)
        t_solve = time.perf_counter() - t0
        true = abs(s.E - ref.E) / abs(ref.E)
        row = {
            "point": f"{name}/{seed_name}",
            "N": s.info["N"],
            "N_ref": ref.info["N"],
            "nmode": n,
            "nx": s.params.nx,
            "E": s.E,
            "true": true,
            "status": s.status,
            "stable": s.stable,
            "solve_ms": 1e3 * t_solve,
            "tail2": tail_ratio(s.x, s.params) ** 2,
            "nref": nref,
        }
        for vname, f, k in VARIANTS:
            error_estimate(s.x, s.params, s.E, factor=f, steps=k)  # warm the operator cache (first use builds it)
            est = error_estimate(s.x, s.params, s.E, factor=f, steps=k)
            row[vname] = est.E_error
            row[vname + "_ms"] = 1e3 * est.wall_s
        out.append(row)
        print(_fmt(row), flush=True)
    return out


def _fmt(r):
    s = f"{r['point']:<16} N={r['N']}/{r['N_ref']} {r['nmode']:>4} {r['nx']:>4} {r['E']:>14.10g} true={r['true']:9.2e} tail²={r['tail2']:8.1e}"
    for vname, _, _ in VARIANTS:
        ratio = r[vname] / r["true"] if r["true"] > 0 else float("nan")
        s += f" | {vname} {r[vname]:8.2e} x{ratio:6.2f} {r[vname + '_ms'] / r['solve_ms']:5.2f}"
    return s + f" | solve {r['solve_ms']:.0f} ms"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rows = []
    print(
        "point            N/N_ref nmode  nx  E  true  tail² | variant E_error ×ratio cost(rel. to a solve from the seed)"
    )
    for sc in QUICK if a.quick else SCENES:
        rows += rows_for(*sc)
    print("\nworst ratio over rows with true error > 1e-10 (ideal 1; within 3x = [1/3, 3]):")
    sel = [r for r in rows if r["true"] > 1e-10 and r["N"] == r["N_ref"]]
    for vname, _, _ in VARIANTS + [("tail2", 0, 0)]:
        rat = np.array([r[vname] / r["true"] for r in sel])
        cost = np.median([r.get(vname + "_ms", 0.0) / r["solve_ms"] for r in sel])
        print(
            f"  {vname:<8} min {rat.min():8.3g}  max {rat.max():8.3g}  within 3x: {np.sum((rat >= 1 / 3) & (rat <= 3))}/{rat.size}"
            f"  median cost {cost:.2f}× a solve"
        )
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
