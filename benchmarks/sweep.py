"""The full census of the paper's (α, C) plane at ε = 0.05 (grids/alphaC_eps005.toml:
11 × 20 points, N_mode = 32, 'table' convention) on 2 workers, from scratch.

Prints: wall time, passes, solves per pass, solves per second, branches by N, saddles,
failures, the ground-state map; and per start kind the median solve time.

    python benchmarks/sweep.py [--grid alphaC_eps005] [--jobs 2] [--keep DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import shutil
import sys
import tempfile
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grid", default="alphaC_eps005")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--keep", default=None, help="write the store into this folder and keep it")
    a = ap.parse_args()
    import pandas as pd

    from loopsweep.cli.main import main as cli_main

    d = a.keep or tempfile.mkdtemp(prefix="loopsweep-bench-")
    os.makedirs(d, exist_ok=True)
    out = os.path.join(d, f"{a.grid}.parquet")
    if os.path.exists(out) or os.path.exists(out + ".journal"):
        sys.exit(f"{out} exists; the benchmark runs from scratch — choose an empty --keep folder")
    buf = io.StringIO()
    t = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        code = cli_main(["grid", "--grid", a.grid, "-o", out, "--jobs", str(a.jobs), "-q"])
    wall = time.perf_counter() - t
    report = buf.getvalue()
    j = pd.read_parquet(out + ".journal")
    print(f"# grid {a.grid}, {a.jobs} jobs, exit {code}")
    print(f"wall time          {wall:.1f} s")
    print(f"solves             {len(j)}  ({len(j) / wall:.1f} solves/s on {a.jobs} workers)")
    print(f"per-solve median   {1e3 * j.wall_s.median():.1f} ms, mean {1e3 * j.wall_s.mean():.1f} ms (in-worker)")
    kind = j.found_by.where(j.found_by.str.startswith("seed"), "neighbour")
    print(
        "median by start    " + ", ".join(f"{k} {1e3 * v:.0f} ms" for k, v in j.groupby(kind).wall_s.median().items())
    )
    print(report)
    if not a.keep:
        shutil.rmtree(d)
    return code


if __name__ == "__main__":
    sys.exit(main())
