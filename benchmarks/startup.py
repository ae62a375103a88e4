"""Start-up latency of the `loopsweep` command: wall and CPU time of whole processes, and the
import time Python reports (docs/benchmarks.md, "Start-up latency").

    python benchmarks/startup.py [--bin PATH/TO/loopsweep] [--runs 7] [--grid]

For each command (``--help``, ``solve --help``, one Table-point solve): ``--runs`` runs as
subprocesses, their wall time (perf_counter around the run) and user+sys CPU time (the child's
rusage), min / median / max; then one run under ``python -X importtime`` of the same
interpreter, whose total is the sum of the cumulative column over the top-level imports (the
lines not indented under another import: every module the process imported counted once).
With ``--grid``: the time from starting ``loopsweep grid --grid demo -o X.parquet`` to its
first progress line ("pass 0", printed as the first solves are handed to the workers), to the
first solve started in a worker and to the first in any process (the parent's one-off compile
solve included), and the whole run's wall time, ``--runs`` times in a fresh folder each.  The
solves are timed by a ``sitecustomize`` put on PYTHONPATH for the run (inherited by the
workers), which wraps ``loopsweep.core.solve.solve`` as the module loads to note the time and
process of each call: nothing in the installed package is changed.
Black box: it runs the installed command and never imports loopsweep.  The load average
(os.getloadavg) is printed beside the figures: the machine may be shared.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMANDS = {
    "loopsweep --help": ["--help"],
    "loopsweep solve --help": ["solve", "--help"],
    # --nmode 32: the same work in both installations (the default became --nmode auto)
    "loopsweep solve --alpha 1024 --C 0.43 --convention table --seed acorn --nmode 32": [
        "solve",
        "--alpha",
        "1024",
        "--C",
        "0.43",
        "--convention",
        "table",
        "--seed",
        "acorn",
        "--nmode",
        "32",
    ],
}


def timed(argv: list[str], **kw) -> tuple[float, float]:
    """(wall s, user+sys s) of one run of ``argv`` (its output discarded)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True, **kw)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def import_total(python: str, args: list[str]) -> tuple[float, int]:
    """(seconds, modules) of ``python -X importtime -m loopsweep ARGS``: the cumulative
    microseconds of every top-level import line summed (nested lines are inside them)."""
    out = subprocess.run(
        [python, "-X", "importtime", "-m", "loopsweep", *args], capture_output=True, text=True, check=True
    )
    total, n = 0, 0
    for line in out.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cumulative, name = line.split("|", 2)
        n += 1
        if not name[1:].startswith(" "):  # top level: one space after the bar, no indentation
            total += int(cumulative)
    return total / 1e6, n


# wraps loopsweep.core.solve.solve, as the module is first imported, to append "time pid" to
# $LOOPSWEEP_SOLVE_TIMES at each call
SITECUSTOMIZE = """
import importlib.abc, importlib.util, os, sys, time

class _Wrap(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != "loopsweep.core.solve":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            solve = module.solve

            def timed_solve(*a, **k):
                with open(os.environ["LOOPSWEEP_SOLVE_TIMES"], "a") as f:
                    f.write(f"{time.time()} {os.getpid()}\\n")
                return solve(*a, **k)

            module.solve = timed_solve

        spec.loader.exec_module = exec_module
        return spec

if os.environ.get("LOOPSWEEP_SOLVE_TIMES"):
    sys.meta_path.insert(0, _Wrap())
"""


def first_progress(argv: list[str], times: str | None = None) -> tuple[float, float, float, float]:
    """(s to the first stderr line naming "pass 0", s to the first solve in a worker, s to the
    first solve in any process, s to the end) of one run of ``argv``; with ``times`` (a folder)
    the solves are timed through SITECUSTOMIZE, else those two are nan."""
    env = dict(os.environ)
    log = None
    if times is not None:
        Path(times, "sitecustomize.py").write_text(SITECUSTOMIZE)
        log = os.path.join(times, "solves.txt")
        env["PYTHONPATH"] = times + os.pathsep + env.get("PYTHONPATH", "")
        env["LOOPSWEEP_SOLVE_TIMES"] = log
    start = time.time()
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, bufsize=1, env=env)
    first = float("nan")
    assert p.stderr is not None
    buf = ""
    while True:
        ch = p.stderr.read(1)  # tqdm ends its lines with \r: read characters, not lines
        if not ch:
            break
        buf += ch
        if first != first and "pass 0" in buf:
            first = time.perf_counter() - t0
    p.wait()
    end = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(argv)}: exit status {p.returncode}\n{buf[-2000:]}")
    worker = anywhere = float("nan")
    if log is not None and os.path.exists(log):
        calls = [(float(t), int(pid)) for t, pid in (line.split() for line in Path(log).read_text().splitlines())]
        anywhere = min(t for t, _ in calls) - start
        in_workers = [t for t, pid in calls if pid != p.pid]
        worker = min(in_workers) - start if in_workers else float("nan")
    return first, worker, anywhere, end


def spread(values: list[float]) -> str:
    return f"{min(values):.3f} / {statistics.median(values):.3f} / {max(values):.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=str(Path(sys.executable).with_name("loopsweep")), help="the loopsweep command")
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--grid", action="store_true", help="also time grid --grid demo to its first progress line")
    a = ap.parse_args()
    exe = str(Path(a.bin).resolve())
    python = str(Path(a.bin).with_name("python"))
    print(f"# {exe}, {a.runs} runs each; load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print("# command | wall s min / median / max | user+sys s min / median / max | -X importtime total s (modules)")
    for text, args in COMMANDS.items():
        timed([exe, *args])  # one warm-up run: file cache, numba's index
        runs = [timed([exe, *args]) for _ in range(a.runs)]
        imp, n = import_total(python, args)
        print(f"{text} | {spread([w for w, _ in runs])} | {spread([c for _, c in runs])} | {imp:.3f} ({n})")
    if a.grid:
        rows = []
        for _ in range(a.runs):
            with tempfile.TemporaryDirectory() as d:
                rows.append(first_progress([exe, "grid", "--grid", "demo", "-o", os.path.join(d, "X.parquet")], d))
        cols = [[r[i] for r in rows] for i in range(4)]
        print(
            f"loopsweep grid --grid demo -o X.parquet | to 'pass 0' {spread(cols[0])} | to the first solve in a "
            f"worker {spread(cols[1])} | in any process {spread(cols[2])} | whole run {spread(cols[3])}"
        )
    print(f"# load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
