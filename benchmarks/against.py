"""Speed of this checkout against another one (a pinned earlier commit), measured back to back.

Machines here differ ≈2.5× in speed, so an absolute time alone proves little: this script
alternates the two installations run by run — census A, census B, census A, … — on the same
machine and prints each run, the medians and the ratio B/A.  Two figures:

    census   ``loopsweep grid alpha C --eps 0.05`` (the paper's (α, C) plane, equations
             convention, N_mode 32, 2 workers) from scratch into a temporary folder: whole
             process wall time, compile/load included (the kernels' cache is warmed first);
    solve    ``loopsweep bench --scene table --nmode 32 --solver newton --json``: the median
             per-solve time of the acorn and peanut seeds at the Table point (one BLAS thread).

Set up the reference once, e.g. for c2ca47b (the commit the model-as-data change was
measured against):

    git worktree add --detach ../ref c2ca47b
    python3 -m venv ../ref/.venv && ../ref/.venv/bin/pip install -e '../ref[test]'
    python benchmarks/against.py --ref ../ref/.venv/bin/loopsweep --pairs 3

It also checks that the two censuses found the same branches (``census_diff.py``, modulo the
σ-shift and reversal) and prints any difference.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
CENSUS = ["grid", "alpha", "C", "--eps", "0.05", "--nmode", "32", "-j", "2", "-q"]
SOLVE = ["bench", "--scene", "table", "--nmode", "32", "--solver", "newton", "--repeat", "5", "--json"]


def _cpu() -> float:
    """User + system CPU seconds of every finished child process so far (workers included)."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _census(exe: str, out: Path) -> tuple[float, float]:
    """(wall s, CPU s) of one census from scratch; CPU time is the figure that a loaded machine
    disturbs least (it counts the work, not the waiting)."""
    c0, t0 = _cpu(), time.perf_counter()
    r = subprocess.run([exe, *CENSUS, "-o", str(out)], capture_output=True, text=True, env={**os.environ, **ONE_THREAD})
    dt = time.perf_counter() - t0
    if r.returncode not in (0, 1):
        sys.exit(f"{exe} grid failed ({r.returncode}): {r.stderr.strip().splitlines()[-1:]}")
    return dt, _cpu() - c0


def _solve(exe: str) -> dict[str, float]:
    r = subprocess.run([exe, *SOLVE], capture_output=True, text=True, env={**os.environ, **ONE_THREAD}, check=True)
    rows = json.loads(r.stdout)["rows"]
    return {row["seed"]: 1e3 * float(row["wall_s"]) for row in rows if row["seed"] in ("acorn", "peanut")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ref", required=True, help="the reference installation's loopsweep executable")
    ap.add_argument("--new", default=shutil.which("loopsweep") or "loopsweep", help="this checkout's loopsweep")
    ap.add_argument("--pairs", type=int, default=2, help="alternations of each figure")
    ap.add_argument("--no-census", action="store_true", help="per-solve figure only")
    a = ap.parse_args()
    exes = {"ref": a.ref, "new": a.new}
    tmp = Path(tempfile.mkdtemp(prefix="against-"))
    try:
        for exe in exes.values():  # warm the compiled kernels' cache of both
            subprocess.run([exe, "solve", "--alpha", "64", "--C", "0.43", "--seed", "acorn"], capture_output=True)
        times: dict[str, list[tuple[float, float]]] = {"ref": [], "new": []}
        solves: dict[str, list[dict[str, float]]] = {"ref": [], "new": []}
        for k in range(a.pairs):
            for who, exe in exes.items():
                solves[who].append(_solve(exe))
                print(f"pair {k}: {who:3s} solve {solves[who][-1]}", flush=True)
            if a.no_census:
                continue
            for who, exe in exes.items():
                out = tmp / f"{who}{k}.parquet"
                times[who].append(_census(exe, out))
                wall, cpu = times[who][-1]
                load = os.getloadavg()[0]
                print(f"pair {k}: {who:3s} census {wall:.1f} s wall, {cpu:.1f} s CPU (load {load:.2f})", flush=True)
        for seed in ("acorn", "peanut"):
            med = {w: statistics.median(s[seed] for s in solves[w]) for w in exes}
            print(
                f"solve {seed}: ref {med['ref']:.2f} ms, new {med['new']:.2f} ms, new/ref {med['new'] / med['ref']:.3f}"
            )
        if not a.no_census:
            for i, what in ((0, "wall"), (1, "CPU")):
                med = {w: statistics.median(t[i] for t in times[w]) for w in exes}
                print(
                    f"census {what}: ref {med['ref']:.1f} s, new {med['new']:.1f} s, new/ref {med['new'] / med['ref']:.3f}"
                )
            diff = Path(__file__).with_name("census_diff.py")
            r = subprocess.run([sys.executable, str(diff), str(tmp / "ref0.parquet"), str(tmp / "new0.parquet")])
            print("census comparison modulo symmetry:", "identical branch set" if r.returncode == 0 else "DIFFERENT")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
