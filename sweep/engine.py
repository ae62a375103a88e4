"""The sweep: neighbour-seeded continuation over a 2-D parameter grid (paper App. D).

    pass 0   every point, every default seed (circle, acorn, peanut, polygon)
    pass k   every point P, every neighbour Q in P's 3×3 neighbourhood, every branch b at Q
             not yet used to seed P: warm start from b at P's parameters (made compliant,
             perturbed), minimise
    merge    results in task-key order; a certified minimum joins P's census unless a branch
             with the same N and |ΔE| ≤ e_tol·max(1, |E|) is there already (two copies of one
             branch differ by the σ-shift, so coefficients are not compared)
    stop     when a pass adds no branch: the next pass would have no work (the fixed point)

Passes are Jacobi-style — every task of pass k sees the census at the end of pass k−1 —
and every random draw is seeded by the task's key, so the census does not depend on the
number of workers, on batching, or on being interrupted and resumed: a resumed run replays
the journal, regenerates the same tasks, and solves only those it has no record of.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from .grid import Grid
from .io.store import Store, _now, versions
from .tasks import point_id, task_key


@dataclass
class Branch:
    uid: str
    row: dict  # the attempt row that found it
    x: np.ndarray
    found_pass: int
    verify: dict | None = None  # the resolution check, if the branch was weakly stable


@dataclass
class Summary:
    passes: int = 0
    complete: bool = False
    solves: int = 0  # solved in this run
    reused: int = 0  # taken from the journal
    saddles: int = 0
    failures: int = 0
    branches_by_N: dict = field(default_factory=dict)
    solves_per_pass: list = field(default_factory=list)
    wall_s: float = 0.0
    ground_map: str = ""
    failure_statuses: dict = field(default_factory=dict)
    escapes: int = 0  # saddles left by a push along their negative mode (inside solves)
    verified: dict = field(default_factory=dict)  # verify_status -> count


def _chunks(tasks: list[dict], jobs: int) -> list[list[dict]]:
    """Batches small enough to balance two workers, large enough that pool overhead
    (≈1 ms a batch) stays below ~5 % of the solve time."""
    if not tasks:
        return []
    size = max(1, min(24, math.ceil(len(tasks) / (4 * max(jobs, 1)))))
    return [tasks[k : k + size] for k in range(0, len(tasks), size)]


class Sweep:
    def __init__(self, grid: Grid, store: Store, jobs: int = 2, progress: bool = True):
        self.grid = grid
        self.store = store
        self.jobs = jobs
        self.progress = progress
        self.s = grid.settings
        self.settings = {"solver": self.s.solver, "tol": self.s.tol, "perturbation": self.s.perturbation,
                         "max_escapes": self.s.max_escapes}
        self.census: dict[tuple[int, int], list[Branch]] = {pt: [] for pt in grid.points()}
        self.tried: dict[tuple[int, int], set[str]] = {pt: set() for pt in grid.points()}
        self.pid = {pt: point_id(grid.params(*pt)) for pt in grid.points()}

    # -- tasks ---------------------------------------------------------------------------
    def _task(self, pt, start: str, k: int, x0=None, source=(-1, -1, ""), params=None) -> dict:
        """One task dict (see sweep.tasks); ``params`` overrides the point's (verification)."""
        i, j = pt
        p = params or self.grid.params(i, j)
        return {"key": task_key(self.pid[pt], start, source[2]),
                "params": p.to_dict(), "i": i, "j": j, "point_id": self.pid[pt],
                "x_value": float(self.grid.x_values[i]), "y_value": float(self.grid.y_values[j]),
                "start": start, "x0": None if x0 is None else x0.tolist(), "source": source, "pass": k}

    def tasks_for_pass(self, k: int) -> list[dict]:
        out = []
        if k == 0:
            for pt in self.grid.points():
                for s in self.s.seeds:
                    out.append(self._task(pt, f"seed:{s}", 0))
            return out
        for pt in self.grid.points():
            for q in self.grid.neighbours(*pt):
                for b in self.census[q]:
                    if b.uid in self.tried[pt]:
                        continue
                    self.tried[pt].add(b.uid)
                    out.append(self._task(pt, "neighbour", k, b.x, (q[0], q[1], b.uid)))
        return out

    # -- merging -------------------------------------------------------------------------
    def merge(self, rows: list[dict], k: int) -> int:
        new = 0
        for r in sorted(rows, key=lambda r: r["task_key"]):
            if not (r["status"] == "converged" and r["stable"]):
                continue
            pt = (r["i"], r["j"])
            E = r["E"]
            tol = self.s.e_tol * max(1.0, abs(E))
            if any(b.row["N"] == r["N"] and abs(b.row["E"] - E) <= tol for b in self.census[pt]):
                continue
            x = np.concatenate([r["coef_h"], r["coef_k"], r["coef_c"]])
            self.census[pt].append(Branch(r["task_key"], r, x, k))
            new += 1
        return new

    # -- output --------------------------------------------------------------------------
    def branch_rows(self) -> list[dict]:
        rows = []
        for pt in self.grid.points():
            for rank, b in enumerate(sorted(self.census[pt], key=lambda b: (b.row["E"], b.uid))):
                r = dict(b.row)
                r.pop("task_key", None)
                r.pop("message", None)
                E = r["E"]
                v = b.verify or {}
                rows.append({**r, "branch": rank, "branch_uid": b.uid, "is_ground_state": rank == 0,
                             "stability": "minimum", "pass": b.found_pass,
                             "verify_nmode": v.get("nmode", 0), "verify_status": v.get("status", ""),
                             "verify_N": v.get("N", -1), "verify_E": v.get("E", math.nan),
                             "verify_min_eig": v.get("min_eig", math.nan),
                             **{f"f_{n}": (r[f"E_{n}"] / E if E else math.nan)
                                for n in ("bend", "well", "interface", "metric")}})
        return rows

    def ground_map(self) -> str:
        g = self.grid
        nx, ny = g.shape
        lines = [f"ground-state N ({g.y_axis} down the side, {g.x_axis} across; '.' = no minimum found)"]
        for j in reversed(range(ny)):
            cells = []
            for i in range(nx):
                br = self.census[(i, j)]
                cells.append(str(min(br, key=lambda b: b.row["E"]).row["N"]) if br else ".")
            lines.append(f"{g.y_axis}={g.y_values[j]:<8.4g} " + " ".join(f"{c:>2}" for c in cells))
        lines.append(" " * (len(g.y_axis) + 10) + " ".join(f"{_short(v):>2}" for v in g.x_values)
                     + f"   ({g.x_axis})")
        return "\n".join(lines)

    # -- the run -------------------------------------------------------------------------
    def run(self, started: str | None = None, journal: dict | None = None) -> Summary:
        """Passes to the fixed point, then the resolution check; ``started`` carries the
        first run's start time through a resume; ``journal`` the attempts already loaded."""
        from .parallel import Executor

        t0 = time.perf_counter()
        started = started or _now()
        cfg, h = self.grid.config(), self.grid.config_hash()
        if journal is None:
            journal = self.store.load_attempts()
        summ = Summary()
        all_rows: dict[str, dict] = {}
        with Executor(self.jobs) as ex:
            for k in range(self.s.max_passes):
                tasks = self.tasks_for_pass(k)
                if not tasks:
                    summ.complete = True
                    break
                done = {t["key"]: journal[t["key"]] for t in tasks if t["key"] in journal}
                todo = [t for t in tasks if t["key"] not in journal]
                summ.reused += len(done)
                bar = _bar(len(tasks), len(done), k, self.progress)
                nb = sum(len(v) for v in self.census.values())
                fails = 0
                for rows in ex.map(_chunks(todo, self.jobs), self.settings):
                    self.store.append(k, rows)
                    for r in rows:
                        done[r["task_key"]] = r
                        fails += r["status"] != "converged"
                    summ.solves += len(rows)
                    if bar is not None:
                        bar.update(len(rows))
                        bar.set_postfix(branches=nb, failures=fails, refresh=False)
                rows = [done[t["key"]] for t in tasks]
                all_rows.update(done)
                new = self.merge(rows, k)
                summ.solves_per_pass.append(len(tasks))
                summ.passes = k + 1
                if bar is not None:
                    bar.set_postfix(branches=nb + new, new=new, failures=fails, refresh=False)
                    bar.close()
                self._write(cfg, h, started, summ, complete=False)
            if summ.complete and self.s.verify_eig > 0:
                self._verify(ex, journal, summ)
        for r in all_rows.values():
            summ.escapes += int(r.get("escapes") or 0)
            if r["status"] != "converged":
                summ.failures += 1
                summ.failure_statuses[r["status"]] = summ.failure_statuses.get(r["status"], 0) + 1
            elif not r["stable"]:
                summ.saddles += 1
        summ.branches_by_N = dict(sorted(Counter(b.row["N"] for v in self.census.values() for b in v).items()))
        summ.wall_s = time.perf_counter() - t0
        summ.ground_map = self.ground_map()
        self._write(cfg, h, started, summ, complete=summ.complete)
        return summ

    def _verify(self, ex, journal, summ: Summary) -> None:
        """Re-solve every weakly stable branch at verify_factor × N_mode from its own
        coefficients; record whether it stays (confirmed), goes elsewhere (moved), is a
        saddle there (saddle) or fails (failed).  The census itself is not changed."""
        f = self.s.verify_factor
        tasks, owners = [], {}
        k = summ.passes
        for pt in self.grid.points():
            for b in self.census[pt]:
                if not (b.row["min_eig"] < self.s.verify_eig):
                    continue
                p = self.grid.params(*pt)
                pf = p.with_(nmode=p.nmode * f, nx=p.nx * f)
                t = self._task(pt, "verify", k, b.x, (pt[0], pt[1], b.uid), params=pf)
                tasks.append(t)
                owners[t["key"]] = b
        if not tasks:
            return
        done = {t["key"]: journal[t["key"]] for t in tasks if t["key"] in journal}
        todo = [t for t in tasks if t["key"] not in journal]
        summ.reused += len(done)
        bar = _bar(len(tasks), len(done), k, self.progress)
        if bar is not None:
            bar.set_description(f"verify ×{f} modes")
        for rows in ex.map(_chunks(todo, self.jobs), self.settings):
            self.store.append(k, rows)
            for r in rows:
                done[r["task_key"]] = r
            summ.solves += len(rows)
            if bar is not None:
                bar.update(len(rows))
        if bar is not None:
            bar.close()
        for key, b in owners.items():
            r = done[key]
            E0 = b.row["E"]
            if r["status"] != "converged":
                st = "failed"
            elif not r["stable"]:
                st = "saddle"
            # same N and E within 1e-3: at ε = 0.05 the confirmed branches of the paper's (α, C)
            # census moved by ≤ 1.8e-5 (the N_mode = 32 discretisation error), the rejected
            # ones by ≥ 1e-2 (they slid to another state)
            elif r["N"] == b.row["N"] and abs(r["E"] - E0) <= 1e-3 * max(1.0, abs(E0)):
                st = "confirmed"
            else:
                st = "moved"
            b.verify = {"nmode": r["nmode"], "status": st, "N": r["N"], "E": r["E"], "min_eig": r["min_eig"]}
            summ.verified[st] = summ.verified.get(st, 0) + 1
        summ.solves_per_pass.append(len(tasks))

    def _write(self, cfg, h, started, summ: Summary, complete: bool) -> None:
        meta = {"config": cfg, "config_hash": h, "versions": versions(), "started": started, "finished": _now(),
                "passes": summ.passes, "complete": complete, "x_axis": self.grid.x_axis, "y_axis": self.grid.y_axis,
                "x_values": cfg["x_values"], "y_values": cfg["y_values"], "grid_name": self.grid.name,
                "solves_per_pass": summ.solves_per_pass}
        self.store.write_results(self.branch_rows(), meta)


def _short(v: float) -> str:
    return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"


def _bar(total: int, initial: int, k: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=f"pass {k}", unit="solve", leave=True, dynamic_ncols=True)
