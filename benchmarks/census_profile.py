"""Where a census's time goes: every part of the work, timed exclusively, and the iterations'
dense-algebra floor.

Runs a census in this process (one worker, so every part is seen; two workers take about
half its wall time) with a timer around each part of the work.  A part's time excludes the
parts timed inside it (a saddle escape's Newton iterations count as iterations, not as the
escape), so the rows add up to the census's wall time:

    Newton iterations   the compiled iterations (``core.sqp.run_compiled``), by resolution
    certificate         the reduced-Hessian eigenvalue test of each converged state
    escapes             a saddle escape's own work (pushes, projections) outside its iterations
    error estimate      E_error's prolonged Newton step (1.5·N_mode)
    duplicate test      the early-duplicate stop's distance tests (``core.distance.NearKnown``)
    classification      interface count and morphology
    task set-up, rest   the rest of a task: Params, the warm start's projection and perturbation,
                        the Newton loop's bookkeeping, the result's diagnostics and row
    census (main)       tasks issued, rows merged, branch rows built (the main process)
    I/O                 journal parts, their merge and the results file (``Store``)

and by kind of task (seed starts, neighbour warm starts, the resolution check): tasks,
iterations and time.  The floor is what the iterations' dense linear algebra alone costs
(``benchmarks/iteration_floor.py``'s parts, timed at each resolution the census used, times the
evaluation counts of every iteration): the time a perfect implementation of the same
iterations would still need.

    python benchmarks/census_profile.py [--alpha 1,4,16,64,256,1024] [--C ...] [--eps 0.05]
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402
from iteration_floor import floor_parts  # noqa: E402

import loopsweep as ls  # noqa: E402
from loopsweep.core.params import Params  # noqa: E402
from loopsweep.core.problem import Problem  # noqa: E402
from loopsweep.core.seeds import seed  # noqa: E402

EXCL: dict[str, float] = defaultdict(float)  # exclusive seconds per part
BACKGROUND: dict[str, float] = defaultdict(float)  # seconds on other threads (overlapped)
_local = threading.local()  # each thread's stack of [part, start, time of timed parts inside]


def timed(part: str, f):
    """f with its exclusive time added to EXCL[part] (BACKGROUND[part] off the main thread)."""

    def g(*a, **k):
        stack = _local.__dict__.setdefault("stack", [])
        stack.append([part, time.perf_counter(), 0.0])
        try:
            return f(*a, **k)
        finally:
            name, t0, inner = stack.pop()
            dt = time.perf_counter() - t0
            main = threading.current_thread() is threading.main_thread()
            (EXCL if main else BACKGROUND)[name] += dt - inner
            if stack:
                stack[-1][2] += dt

    return g


def patch(module: str, name: str, part: str, owner=None) -> None:
    """Time ``module.name`` (or ``owner.name``) as ``part``."""
    m = owner if owner is not None else importlib.import_module(module)
    setattr(m, name, timed(part, getattr(m, name)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--alpha", default=None, help="α values (default: the paper's 1..1024, 11 values)")
    ap.add_argument("--C", dest="C", default=None, help="C values (default: the paper's 20 values)")
    ap.add_argument("--eps", type=float, default=0.05)
    ap.add_argument("--nmode", type=int, default=32)
    a = ap.parse_args()
    sqp = importlib.import_module("loopsweep.core.sqp")
    solve_mod = importlib.import_module("loopsweep.core.solve")
    tasks_mod = importlib.import_module("loopsweep.sweep.tasks")
    strategy = importlib.import_module("loopsweep.sweep.strategy")
    census_mod = importlib.import_module("loopsweep.sweep.census")
    store_mod = importlib.import_module("loopsweep.sweep.io.store")
    dist = importlib.import_module("loopsweep.core.distance")

    # the iterations, with their evaluation counts by resolution (nc coefficients per field)
    counts: dict[int, np.ndarray] = defaultdict(lambda: np.zeros(6))
    orig_rc = sqp.run_compiled

    def run_compiled(ev, *args):
        out = orig_rc(ev, *args)
        counts[ev.B.shape[1]] += np.r_[1, out.counts]
        return out

    sqp.run_compiled = timed("Newton iterations", run_compiled)
    patch("", "certificate", "certificate", solve_mod)
    patch("", "_escape", "escapes", solve_mod)
    patch("", "classify", "classification", solve_mod.geometry)
    patch("", "error_estimate", "error estimate", tasks_mod)
    patch("", "__call__", "duplicate test", dist.NearKnown)
    # by kind of task: inclusive time, tasks, iterations
    kinds: dict[str, list] = defaultdict(lambda: [0, 0.0, 0])
    orig_task = tasks_mod.run_task

    def run_task(task, settings):
        t0 = time.perf_counter()
        row = timed("task set-up, rest", orig_task)(task, settings)
        k = kinds[task["start"].split(":")[0] if task["start"] != "seed:polygon" else "seed:polygon"]
        k[0] += 1
        k[1] += time.perf_counter() - t0
        k[2] += int(row.get("iterations") or 0)
        return row

    tasks_mod.run_task = run_task
    for cls in (strategy.NeighbourSeeding, strategy.ResolutionCheck):
        patch("", "tasks", "census (main)", cls)
        patch("", "merge", "census (main)", cls)
    patch("", "branch_rows", "census (main)", census_mod.Census)
    for name in ("append", "compact", "write_results"):
        patch("", name, "I/O", store_mod.Store)

    over = {"eps": a.eps, "nmode": a.nmode}
    x = ("alpha", a.alpha) if a.alpha else "alpha"
    y = ("C", a.C) if a.C else "C"
    grid = ls.Grid(x, y, **over)
    ls.solve(alpha=64, C=0.43, seed="acorn")  # the kernels loaded before the clock starts
    EXCL.clear()
    BACKGROUND.clear()
    counts.clear()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        c = ls.run(grid, store=Path(tmp) / "p.parquet", jobs=1)
        wall = time.perf_counter() - t0
    EXCL["other (engine, progress)"] = wall - sum(EXCL.values())
    print(f"# census {grid.spec.x_axis} × {grid.spec.y_axis}, ε = {a.eps}, N_mode {a.nmode}, one worker")
    print(f"# wall {wall:.2f} s, {len(c.branches)} branches; load average {os.getloadavg()[0]:.2f}")
    print("| part | s | share |")
    print("|---|---|---|")
    for part, s in sorted(EXCL.items(), key=lambda kv: -kv[1]):
        print(f"| {part} | {s:.2f} | {100 * s / wall:.1f} % |")
    for part, s in BACKGROUND.items():
        print(f"| {part}, on a background thread (overlapped, not in the wall time) | {s:.2f} | |")
    print()
    print("| task kind | tasks | iterations | s (inclusive) |")
    print("|---|---|---|---|")
    for k, (n, s, it) in sorted(kinds.items(), key=lambda kv: -kv[1][1]):
        print(f"| {k} | {n} | {it} | {s:.2f} |")
    print()
    # the floor of the iterations: their dense algebra alone, at each resolution used
    floor, spent = 0.0, EXCL["Newton iterations"]
    print("| nc | iterations | Hessians | Cholesky | energies | constraints | Jacobians | floor s |")
    print("|---|---|---|---|---|---|---|---|")
    for nc, (it, ne, ng, nj, nh, nch) in sorted(counts.items()):
        nmode = (nc - 1) // 2
        p = Params(alpha=1024.0, C=0.43, convention="table", nmode=nmode)
        f = floor_parts(Problem(p), seed("acorn", p), 5)
        fl = nh * f["hessian"] + ne * f["energy"] + ng * f["constraint"] + nj * f["jacobian"]
        floor += fl
        print(f"| {nc} | {int(it)} | {int(nh)} | {int(nch)} | {int(ne)} | {int(ng)} | {int(nj)} | {fl:.2f} |")
    print(f"\niterations {spent:.2f} s against a dense-algebra floor of {floor:.2f} s (ratio {spent / floor:.2f})")


if __name__ == "__main__":
    main()
