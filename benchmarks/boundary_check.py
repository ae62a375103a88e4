"""The N = 2|4 crossing in C at α = 256 ('equations' convention, the paper's ε = 0.05, β = 20,
κ0 = 3, m = 1, N_mode = 32): `loopsweep boundaries` against the root of E_2(C) − E_4(C) from
direct `loopsweep solve` calls (every seed from scratch at each C, no continuation), found by
brentq.

    python benchmarks/boundary_check.py [--keep DIR] [--tol 1e-4]

Runs `loopsweep grid alpha C --alpha 128,256,512 --C ... --refine` on a 3 × 4 piece of the
(α, C) plane (C = C_total/2π, C_total = 1.2 … 2.1), takes the crossing rows along C at
α = 256, and for each brackets the root of E_2 − E_4 on the same segment; E_N(C) is the
lowest certified minimum with N interfaces among `loopsweep solve --json`'s seeds.  Prints
both roots, |ΔC| and |Δs| (s = the segment parameter, in which --tol is set).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import tempfile
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

from scipy.optimize import brentq  # noqa: E402  (after BLAS is pinned)

from loopsweep.cli.main import main as cli_main  # noqa: E402
from loopsweep.sweep.io.boundaries import default_output, read_boundaries  # noqa: E402

ALPHA = "128,256,512"
C = "0.1909859317,0.2387324146,0.2864788976,0.3342253805"
MODEL = ["--eps", "0.05", "--beta", "20", "--kappa0", "3", "--m", "1", "--nmode", "32", "--convention", "equations"]


def cli(args: list[str]) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        code = cli_main(args)
    return code, buf.getvalue()


def energy(alpha: float, c: float, n: int) -> float:
    """The lowest certified minimum with N = n among the seeds of one `loopsweep solve` call."""
    code, out = cli(["solve", "--alpha", repr(alpha), "--C", repr(c), *MODEL, "--json"])
    rows = [r for r in json.loads(out) if r["N"] == n and r["stable"] and r["status"] == "converged"]
    if not rows:
        raise RuntimeError(f"no seed gives an N = {n} minimum at alpha={alpha}, C={c}")
    return min(r["E"] for r in rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--keep", default=None, help="write the census and boundaries into this folder and keep them")
    ap.add_argument("--jobs", type=int, default=1)
    a = ap.parse_args()
    d = a.keep or tempfile.mkdtemp(prefix="loopsweep-bnd-")
    os.makedirs(d, exist_ok=True)
    res = os.path.join(d, "a256.parquet")
    t = time.perf_counter()
    code, out = cli(
        ["grid", "alpha", "C", "--alpha", ALPHA, "--C", C, *MODEL, "-o", res, "--jobs", str(a.jobs), "-q", "--refine"]
    )
    print(f"# grid --refine: exit {code}, {time.perf_counter() - t:.1f} s (census + boundaries)")
    print("\n".join("#   " + line for line in out.strip().splitlines()[-3:]))
    if not default_output(res).exists():  # exit 1 alone (failed solves recorded) still refines
        return code or 1
    df, meta = read_boundaries(default_output(res))
    rows = df[(df.kind == "crossing") & (df.axis == "C") & (df.x_a == 256.0)]
    rows = rows[rows.apply(lambda r: {int(r.N_a), int(r.N_b)} == {2, 4}, axis=1)]
    if rows.empty:
        print("no N = 2|4 crossing along C at alpha = 256", file=sys.stderr)
        return 1
    print(f"# tol {meta['tol']:g} in s; E_N(C) = min over seeds of `loopsweep solve` (N = 2, 4), brentq xtol 1e-10")
    print("segment C_a..C_b              C (boundaries)     C (brentq, solve)   |dC|       |ds|      solve calls")
    worst = 0.0
    for r in rows.itertuples():
        calls = [0]

        def f(c, r=r, calls=calls):
            calls[0] += 1
            return energy(256.0, c, int(r.N_a)) - energy(256.0, c, int(r.N_b))

        root = brentq(f, r.y_a, r.y_b, xtol=1e-10, rtol=1e-14)
        dc = abs(root - r.y)
        ds = dc / abs(r.y_b - r.y_a)
        worst = max(worst, ds)
        print(f"{r.y_a:.6f}..{r.y_b:.6f}   {r.y:.10f}     {root:.10f}      {dc:.2e}   {ds:.2e}   {calls[0]}")
    print(f"# max |ds| = {worst:.2e}  ({'within' if worst <= meta['tol'] else 'OUTSIDE'} tol {meta['tol']:g})")
    return 0 if worst <= meta["tol"] else 1


if __name__ == "__main__":
    sys.exit(main())
