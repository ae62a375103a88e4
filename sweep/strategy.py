"""Sweep strategies: what work a phase of the sweep asks for, and how its results are merged.

The engine runs a list of strategies in turn; each is asked for the tasks of its next pass
until it has none (its fixed point).  A later strategy runs only if every earlier one
reached its fixed point.  A new way of finding branches (deflation, boundary refinement)
is a new class here with the ``Strategy`` methods, not an edit of the pass loop.

    NeighbourSeeding   paper App. D: pass 0 every point from every default seed; pass k every
                       point from every branch at its 3×3 neighbours not yet used there;
                       stop when a pass adds no branch (the fixed point)
    Deflation          (``deflate = true``) after the neighbour fixed point: every point
                       again, with all its branches deflated, from each default seed that
                       is one of them (kicked off it) and each neighbour branch that is no
                       continuation of one; neighbour passes from what it finds; until
                       nothing new appears
    ResolutionCheck    re-solve every weakly stable branch at verify_factor × N_mode from its
                       own coefficients and record the outcome (verify_* fields); the census
                       itself is not changed
"""

from __future__ import annotations

import hashlib
from typing import Protocol

import numpy as np

from ..core import record
from ..core.deflation import KICK_RADIUS, kicks_for
from ..core.deflation import Deflation as CoreDeflation
from ..core.distance import distance, same_branch
from ..core.errorest import error_estimate
from ..core.seeds import seed
from ..core.solve import E_ERROR_TOL, REFINE_DE, needs_refinement
from ..core.state import resample
from .census import Branch, Census, Summary
from .grid import SweepSettings
from .tasks import DUPLICATE, SOLVED, run_task, task_key

# a neighbour branch within this distance (modulo symmetry) of a branch of the point is the
# continuation of that branch, not a deflation start.  Measured on the paper's (α, C) plane
# (equations convention, N_mode 32, plain census): of the 3013 (point, neighbour branch)
# pairs, all 2454 within 0.5 of a branch of the point have that branch's N; of the 286
# between 0.5 and core.deflation.RADIUS = 1, a quarter do not
CONTINUATION = 0.5


class Strategy(Protocol):
    """One phase of a sweep.

    Attributes
    ----------
    census_pass : bool
        Its steps are passes of the census: counted in ``passes``, their attempts in the
        saddle/failure counts, the store rewritten after each, progress shown with branch
        counts.
    max_steps : int or None
        Stop after this many steps without a fixed point (the run is then not complete).
    batch : int
        The largest batch of its tasks sent to a worker at once.
    """

    census_pass: bool
    max_steps: int | None
    batch: int

    def label(self, k: int) -> str:
        """The progress label of the step run as pass ``k``."""
        ...

    def tasks(self, census: Census, k: int) -> list[dict]:
        """The tasks of the next step, run as pass ``k``; none at the fixed point.

        Parameters
        ----------
        census : Census
            The branches so far (read only here).
        k : int
            The pass number the tasks carry (and the journal records).

        Returns
        -------
        list of dict
            Task dicts (``Census.task``); empty when this strategy has no more work.
        """
        ...

    def merge(self, census: Census, rows: list[dict], k: int) -> int:
        """Take the step's attempt rows into the census.

        Parameters
        ----------
        census : Census
            Extended in place.
        rows : list of dict
            One attempt row per task of the step, in task order.
        k : int
            The pass number.

        Returns
        -------
        int
            How many branches were added.
        """
        ...

    def summarise(self, summary: Summary) -> None:
        """Add this strategy's own counts to the run summary."""
        ...


class NeighbourSeeding:
    """Neighbour-seeded continuation to the fixed point (paper App. D).

    Passes are Jacobi-style: every task of pass k sees the census at the end of pass k−1.
    A certified minimum joins its point's census unless the point holds that branch already:
    same N, |ΔE| ≤ e_tol·max(1, |E|) (a pre-filter) and the same state modulo the σ-shift and
    the reversal (``core.distance.same_branch``; distinct minima of one point can lie within
    1e-6 in E); rows merge in task-key order.

    Parameters
    ----------
    seeds : tuple of str
        The default seeds of the first pass.
    e_tol : float
        The relative energy tolerance of the duplicate test.
    max_passes : int
        Stop after this many passes even without a fixed point.
    settings : dict, optional
        The sweep's solve settings (``Sweep.settings``).  Given (solver newton), a
        neighbour warm start carries the branches its point holds and stops early, status
        "duplicate", once its iterate is in the basin of one of them (issue 14); a journaled
        duplicate of a branch this run does not hold at the point (a grown store replays its
        passes over a new grid) is re-solved here in full, so the census stays the one a fresh
        run gives.
    """

    census_pass = True
    batch = 24  # a warm start is ~4 ms: 24 keep the pool's ~1 ms a batch below 1 %

    def __init__(self, seeds: tuple[str, ...], e_tol: float, max_passes: int, settings: dict | None = None):
        self.seeds = tuple(seeds)
        self.e_tol = e_tol
        self.max_steps: int | None = max_passes
        self._started = False
        self.tried: dict[tuple[int, int], set[str]] = {}
        self.settings = settings
        # the early duplicate stop (newton only); with --nmode auto on every rung, against the
        # known states resampled to it (sweep.tasks)
        self.early = settings is not None and settings.get("solver") == "newton"
        self._issued: dict[str, dict] = {}  # this pass's early-stopping tasks, by key
        self.resolved = 0  # journaled duplicates re-solved in full (their branch not held here)

    def label(self, k: int) -> str:
        return f"pass {k}"

    def tasks(self, census: Census, k: int) -> list[dict]:
        grid = census.grid
        out = []
        if not self._started:
            self._started = True
            self.tried = {pt: set() for pt in grid.points()}
            for pt in grid.points():
                for s in self.seeds:
                    out.append(census.task(pt, f"seed:{s}", k))
            return out
        self._issued = {}
        for pt in grid.points():
            # the branches the point holds now (the end of the last pass): the early stop's targets
            known = [[b.uid, b.row["N"], b.row["E"], b.x.tolist()] for b in census.branches[pt]] if self.early else []
            for q in grid.neighbours(*pt):
                for b in census.branches[q]:
                    if b.uid in self.tried[pt]:
                        continue
                    self.tried[pt].add(b.uid)
                    t = census.task(pt, "neighbour", k, b.x, (q[0], q[1], b.uid))
                    if known:  # not hashed into the key: the outcome it changes is never a branch
                        t["known"], t["e_tol"] = known, self.e_tol
                        self._issued[t["key"]] = t
                    out.append(t)
        return out

    def merge(self, census: Census, rows: list[dict], k: int) -> int:
        new = 0
        for r in sorted(rows, key=lambda r: r["task_key"]):
            pt = (r["i"], r["j"])
            if r["status"] == DUPLICATE and not self._holds(census, pt, r):
                r = self._full(r)  # a journaled early stop near a branch this run does not hold
            if not (r["status"] in SOLVED and r["stable"]):
                continue
            x = np.concatenate([r["coef_h"], r["coef_k"], r["coef_c"]])
            if any(
                same_branch(r["N"], r["E"], x, b.row["N"], b.row["E"], b.x, self.e_tol) for b in census.branches[pt]
            ):
                continue
            if r["E_error"] is None and r["status"] == "converged" and self.early:
                # skipped by the worker as a duplicate of a branch this run does not hold here
                # (a grown store's replay): computed now, as the worker would have
                p = record.params_of(r)
                xr = np.concatenate([r["coef_h"], r["coef_k"], r["coef_c"]])
                ee = error_estimate(xr, p, r["E"]).E_error
                r = {
                    **r,
                    "E_error": None if np.isnan(ee) else float(ee),
                    "under_resolved": bool(r["under_resolved"] or ee > E_ERROR_TOL),  # core.solve.set_error
                }
            census.branches[pt].append(Branch(r["task_key"], r, x, k))
            new += 1
        return new

    def _holds(self, census: Census, pt: tuple[int, int], r: dict) -> bool:
        """Whether the point holds the branch an early-stopped row names ("duplicate of UID: ...")."""
        uid = str(r.get("message") or "").removeprefix("duplicate of ").split(":")[0]
        return any(b.uid == uid for b in census.branches[pt])

    def _full(self, r: dict) -> dict:
        """Re-solve the task of an early-stopped row without the early stop."""
        t = self._issued.get(r["task_key"])
        if t is None or self.settings is None:  # not this pass's task: nothing to re-solve
            return r
        self.resolved += 1
        return run_task({k: v for k, v in t.items() if k not in ("known", "e_tol")}, self.settings)

    def summarise(self, summary: Summary) -> None:
        summary.duplicates_resolved += self.resolved


class ResolutionCheck:
    """Re-solve every branch whose certificate may owe its sign to the discretisation at
    ``factor`` × N_mode (issue 23: ``core.solve.needs_refinement`` with ``verify_eig`` as its
    absolute floor: min_eig < max(verify_eig, 1e-6·‖∇²L‖, E_error·‖∇²L‖)).

    Each such branch gets ``verify`` = {nmode, status, N, E, min_eig}, status "confirmed"
    (same N, E within 1e-3, a minimum there), "moved" (it went elsewhere), "saddle" or
    "failed" — the verdict of ``core.solve.refine_certificate`` — and the branch row's
    ``stable_at_refined`` says whether it was confirmed.  A branch row written before
    ``eig_scale`` existed (a journal replayed from an older store) is checked by the absolute
    floor alone.  One step.

    Parameters
    ----------
    verify_eig : float
        Branches with a smaller reduced-Hessian eigenvalue are re-solved (0 switches the check off).
    factor : int
        N_mode and the quadrature points are multiplied by it.
    """

    census_pass = False
    # a re-solve at 2× N_mode costs 30–500 ms: two a batch, so the pass does not end on one
    # worker's batch of ten (paper (α, C) census: 0.75 s of one worker idle at the end of the
    # check's 2.6 s with batches of eleven)
    batch = 2
    max_steps: int | None = None

    def __init__(self, verify_eig: float, factor: int):
        self.verify_eig = verify_eig
        self.factor = factor
        self._owners: dict[str, Branch] = {}
        self._done = False
        self.verified: dict[str, int] = {}

    def label(self, k: int) -> str:
        return f"verify ×{self.factor} modes"

    def tasks(self, census: Census, k: int) -> list[dict]:
        if self._done:
            return []
        self._done = True
        f = self.factor
        out = []
        for pt in census.grid.points():
            for b in census.branches[pt]:
                if not self.needs(b.row):
                    continue
                p = census.grid.params(*pt)
                # the branch's own resolution (with --nmode auto it is per branch)
                pf = p.with_(nmode=int(b.row["nmode"]) * f, nx=int(b.row["nx"]) * f)
                t = census.task(pt, "verify", k, b.x, (pt[0], pt[1], b.uid), params=pf)
                t["E0"] = float(b.row["E"])  # the re-solve stops once below core.solve.moved_floor(E0)
                out.append(t)
                self._owners[t["key"]] = b
        return out

    def needs(self, row: dict) -> bool:
        """Whether a branch is re-checked (``core.solve.needs_refinement``, floor ``verify_eig``)."""
        scale = row.get("eig_scale")
        scale = np.nan if scale is None else float(scale)
        err = row.get("E_error")
        err = np.nan if err is None else float(err)
        if not np.isfinite(scale):  # an older row: the absolute floor alone
            return bool(row["min_eig"] < self.verify_eig)
        return needs_refinement(row["min_eig"], scale, err, floor=self.verify_eig)

    def merge(self, census: Census, rows: list[dict], k: int) -> int:
        done = {r["task_key"]: r for r in rows}
        for key, b in self._owners.items():
            r = done[key]
            E0 = b.row["E"]
            if r["status"] == DUPLICATE:  # stopped below core.solve.moved_floor(E0): moved, wherever it ends
                st = "moved"
            elif r["status"] != "converged":
                st = "failed"
            elif not r["stable"]:
                st = "saddle"
            # same N and E within REFINE_DE = 1e-3 (core.solve.refined_outcome's rule): at ε = 0.05
            # the confirmed branches of the paper's (α, C) census moved by ≤ 1.8e-5 (the N_mode = 32
            # discretisation error), the rejected ones by ≥ 1e-2 (they slid to another state)
            elif r["N"] == b.row["N"] and abs(r["E"] - E0) <= REFINE_DE * max(1.0, abs(E0)):
                st = "confirmed"
            else:
                st = "moved"
            b.verify = {"nmode": r["nmode"], "status": st, "N": r["N"], "E": r["E"], "min_eig": r["min_eig"]}
            self.verified[st] = self.verified.get(st, 0) + 1
        return 0

    def summarise(self, summary: Summary) -> None:
        for st, n in self.verified.items():
            summary.verified[st] = summary.verified.get(st, 0) + n


class Deflation:
    """Deflation passes (Farrell, Birkisson & Funke 2015) alternating with neighbour passes.

    Runs after ``NeighbourSeeding`` reached its fixed point and shares its bookkeeping: while
    the neighbour seeding has work (branches it has not started from), the step is a
    neighbour pass; otherwise it is a deflation pass.  At every point that holds a branch it
    starts, with every branch of the point deflated (``core.deflation``: deflated steps
    leave the known branches, the plain solver finishes), from

    - each default seed that *is* one of the point's branches (the uniform circle where it is
      a minimum), once per c-mode kick of ``core.deflation.kicks_for``.  The other seeds are
      not started again: on the paper's (α, C) plane the ~460 deflated solves from seeds
      within ``core.deflation.RADIUS`` of a branch found nothing new and cost about 0.3× the
      plain census, which the budget (≤ 1× the plain census) could not spare;
    - each branch at its 3×3 neighbours at least ``continuation`` from every branch of the
      point, unperturbed (``sweep.tasks``).  One nearer is the continuation of a branch the
      point holds (the neighbour pass solved from it already) and is skipped.  Beyond
      ``RADIUS`` the deflation does not act and the solve is the plain one from the
      unperturbed neighbour state.

    A (point, start, kick, deflated set) is solved once: its task key hashes them, so a point
    is revisited only when its branches or its neighbours' have changed.  New minima join the census
    through the neighbour seeding's duplicate test with ``found_by = "deflation"``.  Stops
    when a deflation pass and the neighbour passes after it add nothing.

    Parameters
    ----------
    neighbour : NeighbourSeeding
        The census's neighbour seeding (its fixed point reached).
    max_steps : int
        Stop after this many passes (deflation and neighbour) without a fixed point.
    continuation : float
        The distance of the continuation test above.
    """

    census_pass = True
    batch = 24  # a warm start is ~4 ms: 24 keep the pool's ~1 ms a batch below 1 %

    def __init__(self, neighbour: NeighbourSeeding, max_steps: int, continuation: float = CONTINUATION):
        self.nb = neighbour
        self.max_steps: int | None = max_steps
        self.continuation = continuation
        self._issued: set[str] = set()
        self._kind = "deflation"
        self._seeds: dict[tuple[int, int], dict[str, np.ndarray]] = {}
        self.passes = 0
        self.solves = 0

    def label(self, k: int) -> str:
        return f"pass {k} ({self._kind})"

    def _seed_vectors(self, census: Census, pt: tuple[int, int]) -> dict[str, np.ndarray]:
        if pt not in self._seeds:
            p = census.grid.params(*pt)
            self._seeds[pt] = {s: seed(s, p) for s in self.nb.seeds}
        return self._seeds[pt]

    def tasks(self, census: Census, k: int) -> list[dict]:
        out = self.nb.tasks(census, k)
        if out:
            self._kind = "neighbour"
            return out
        self._kind = "deflation"
        grid = census.grid
        for pt in grid.points():
            known = census.branches[pt]
            if not known:  # nothing to deflate: the seeds' plain solves are pass 0
                continue
            p = grid.params(*pt)
            nc = p.n_coef
            uids = sorted(b.uid for b in known)
            dset = hashlib.sha256("|".join(uids).encode()).hexdigest()[:16]
            by_uid = {b.uid: b for b in known}
            roots = [by_uid[u].x for u in uids]
            defl = CoreDeflation(roots, nc)
            # the point's branches once, shared by all its tasks (and by "known" and "deflate":
            # the same lists, so a pickled batch carries the coefficients once)
            deflate = [r.tolist() for r in roots]
            known_rows = (
                [[u, by_uid[u].row["N"], by_uid[u].row["E"], xs] for u, xs in zip(uids, deflate, strict=True)]
                if self.nb.early
                else []
            )
            # (name, x0 or None for the seed, source, kick)
            starts: list[tuple[str, np.ndarray | None, tuple, tuple[int, float] | None]] = []
            for s, xs in self._seed_vectors(census, pt).items():
                d = defl.nearest(xs)
                if d < KICK_RADIUS:  # the seed is a branch of the point: kick it off
                    root = min(roots, key=lambda r: distance(xs, r, nc))
                    starts += [(f"seed:{s}", None, (-1, -1, ""), kk) for kk in kicks_for(root, nc)]
            for q in grid.neighbours(*pt):
                for b in census.branches[q]:
                    xb = b.x if b.x.size == 3 * nc else resample(b.x, b.x.size // 3, p.nmode)
                    if defl.nearest(xb) >= self.continuation:
                        starts.append((b.uid, b.x, (q[0], q[1], b.uid), None))
            for name, x0, source, kick in starts:
                tag = f"deflation:{name}" + ("" if kick is None else f"~{kick[0]}{kick[1]:+g}")
                key = task_key(census.pid[pt], tag, dset)
                if key in self._issued:
                    continue
                self._issued.add(key)
                t = census.task(pt, "deflation", k, x0, source)
                t["key"] = key
                t["seed"] = name[5:] if x0 is None else None
                t["kick"] = None if kick is None else [int(kick[0]), float(kick[1])]
                t["deflate"] = deflate
                if known_rows:  # the plain phase's early stop (not hashed: it makes no branch)
                    t["known"], t["e_tol"] = known_rows, self.nb.e_tol
                out.append(t)
        if out:
            self.passes += 1
            self.solves += len(out)
        return out

    def merge(self, census: Census, rows: list[dict], k: int) -> int:
        return self.nb.merge(census, rows, k)

    def summarise(self, summary: Summary) -> None:
        summary.deflation_passes = self.passes
        summary.deflation_solves = self.solves


def solve_settings(s: SweepSettings) -> dict:
    """The settings every task is solved with (``run_task``), from the grid's sweep settings.

    Parameters
    ----------
    s : SweepSettings

    Returns
    -------
    dict
        solver, tol, perturbation, max_escapes, rtol.
    """
    return {
        "solver": s.solver,
        "tol": s.tol,
        "perturbation": s.perturbation,
        "max_escapes": s.max_escapes,
        "rtol": s.rtol,  # None: the fixed N_mode; a number: --nmode auto
    }


def default_strategies(s: SweepSettings) -> list[Strategy]:
    """Today's sweep: neighbour seeding, deflation (if ``deflate``), then (if ``verify_eig`` > 0)
    the resolution check.

    Parameters
    ----------
    s : SweepSettings
        The grid's sweep settings.

    Returns
    -------
    list of Strategy
        In the order they run.
    """
    nb = NeighbourSeeding(s.seeds, s.e_tol, s.max_passes, solve_settings(s))
    out: list[Strategy] = [nb]
    if s.deflate:
        out.append(Deflation(nb, s.max_passes))
    if s.verify_eig > 0:
        out.append(ResolutionCheck(s.verify_eig, s.verify_factor))
    return out
