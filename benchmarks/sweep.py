"""The full census of the paper's (α, C) plane at ε = 0.05 (grids/alphaC_eps005.toml:
11 × 20 points, N_mode = 32, 'table' convention) on 2 workers, from scratch.

Prints: wall time, passes, solves per pass, solves per second, branches by N, saddles,
failures, the ground-state map; and per start kind the median solve time.

    python benchmarks/sweep.py [--grid alphaC_eps005] [--jobs 2] [--keep DIR]
    python benchmarks/sweep.py --nmode auto --rtol 1e-6 --compare   # auto, then the grid's
                                                                    # own N_mode, back to back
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
    ap.add_argument("--nmode", default=None, help="override the grid's N_mode (an integer or 'auto')")
    ap.add_argument("--rtol", default=None, help="with --nmode auto: the target E_error")
    ap.add_argument("--alpha", default=None, help="override the grid's α values (e.g. a subsample: 1,4,16,64,256,1024)")
    ap.add_argument("--C", dest="C", default=None, help="override the grid's C values")
    ap.add_argument(
        "--compare", action="store_true", help="then run the grid at its own N_mode in the same process (wall ratio)"
    )
    a = ap.parse_args()
    axes = (["--alpha", a.alpha] if a.alpha else []) + (["--C", a.C] if a.C else [])
    extra = (["--nmode", a.nmode] if a.nmode else []) + (["--rtol", a.rtol] if a.rtol else [])
    runs = [("given", extra + axes)] + ([("grid's own nmode", axes)] if a.compare else [])
    walls = {}
    code = 0
    for label, opts in runs:
        w, code_i, nb = run_one(a, opts, label)
        walls[label] = (w, nb)
        code = code or code_i
    if a.compare:
        (w1, b1), (w0, b0) = walls["given"], walls["grid's own nmode"]
        print(
            f"# wall {' '.join(extra)}: {w1:.1f} s, {b1} branches; own nmode: {w0:.1f} s, {b0} branches; ratio {w1 / w0:.2f}"
        )
        print(f"# load average at the end: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    return code


def run_one(a, extra, label):
    import pandas as pd

    from loopsweep.cli.main import main as cli_main

    d = a.keep or tempfile.mkdtemp(prefix="loopsweep-bench-")
    os.makedirs(d, exist_ok=True)
    out = os.path.join(d, f"{a.grid}{'-' + label.replace(' ', '_').replace(chr(39), '') if a.compare else ''}.parquet")
    if os.path.exists(out) or os.path.exists(out + ".journal"):
        sys.exit(f"{out} exists; the benchmark runs from scratch — choose an empty --keep folder")
    buf = io.StringIO()
    t = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        code = cli_main(["grid", "--grid", a.grid, "-o", out, "--jobs", str(a.jobs), "-q", *extra])
    wall = time.perf_counter() - t
    report = buf.getvalue()
    j = pd.read_parquet(out + ".journal")
    print(f"# grid {a.grid} {' '.join(extra)} ({label}), {a.jobs} jobs, exit {code}")
    print(f"load average       {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    print(f"wall time          {wall:.1f} s")
    print(f"solves             {len(j)}  ({len(j) / wall:.1f} solves/s on {a.jobs} workers)")
    print(f"per-solve median   {1e3 * j.wall_s.median():.1f} ms, mean {1e3 * j.wall_s.mean():.1f} ms (in-worker)")
    kind = j.found_by.where(j.found_by.str.startswith("seed"), "neighbour")
    print(
        "median by start    " + ", ".join(f"{k} {1e3 * v:.0f} ms" for k, v in j.groupby(kind).wall_s.median().items())
    )
    b = pd.read_parquet(out)
    print(f"branches           {len(b)}  by N {b.groupby('N').size().to_dict()}")
    print(f"N_mode used        {b.groupby('nmode').size().to_dict()} (branches per rung)")
    print(f"status             {b.groupby('status').size().to_dict()}")
    print(report, flush=True)
    if not a.keep:
        shutil.rmtree(d)
    return wall, code, len(b)


if __name__ == "__main__":
    sys.exit(main())
