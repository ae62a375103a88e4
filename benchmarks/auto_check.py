"""Issue 9's check of the N_mode ladder: at α = 1024, ε = 0.02, C = 0.24 (equations convention)
``solve_auto(rtol=1e-6)`` must match a fixed N_mode = 192 solve (nx = 768) to 1e-6 relative, for
the N = 2 and the N = 4 branch.

    .venv/bin/python benchmarks/auto_check.py
"""

from __future__ import annotations

import time

from loopsweep.core import Params
from loopsweep.core.auto import solve_auto
from loopsweep.core.errorest import prolong
from loopsweep.core.solve import solve

P = Params(alpha=1024.0, eps=0.02, C=0.24)


def main():
    for seed_name in ("acorn", "peanut"):
        t0 = time.perf_counter()
        a = solve_auto(P, seed_name, rtol=1e-6)
        ta = time.perf_counter() - t0
        for n, E, err, st in a.history:
            print(f"  {seed_name} rung nmode={n:>3} E={E:.12g} E_error={err:.2e} {st}")
        # the fixed-192 reference on the same branch: the seed at 192 (as a user would run it),
        # and the auto solution continued to 192 (same branch by construction)
        t0 = time.perf_counter()
        ref = solve(P.with_(nmode=192, nx=768), seed_name)
        tr = time.perf_counter() - t0
        x, q = prolong(a.solution.x, a.solution.params, 192)
        cont = solve(q, x, max_escapes=0)
        s = a.solution
        for name, r in (("seed@192", ref), ("auto continued@192", cont)):
            rel = abs(s.E - r.E) / abs(r.E)
            print(
                f"{seed_name}: auto nmode={a.nmode} N={s.info['N']} E={s.E:.12g} status={a.status} E_error={a.E_error:.2e} "
                f"({ta:.1f} s) | {name}: N={r.info['N']} E={r.E:.12g} {r.status} | rel diff {rel:.2e} "
                f"{'OK' if rel <= 1e-6 and r.info['N'] == s.info['N'] else 'MISMATCH'}",
                flush=True,
            )
        print(f"  (fixed-192 solve from the seed: {tr:.1f} s)")


if __name__ == "__main__":
    main()
