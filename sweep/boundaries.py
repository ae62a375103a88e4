"""Phase boundaries below the grid spacing: energy crossings, stability and existence limits.

For every pair of neighbouring grid points (along either axis) whose ground-state N differ,
both ground-state branches are continued along the segment joining them (natural-parameter
continuation, warm starts from the stored coefficients; the segment parameter s ∈ [0, 1]
runs linearly in log α for α, linearly otherwise) and the first of these is located:

    crossing          E_a(s) = E_b(s) where both branches are minima (``crossing``)
    stability_limit   a branch stops being a minimum before they cross: its certificate
                      finds a negative eigenvalue (loss of stability), or the warm-started
                      solve no longer lands on it (a fold: it fails, changes N, or moves
                      further than a continued state can, ``JUMP_DC``)

The crossing is predicted with no solve from the nodes of the continuation — at each, E and
its exact derivative dE/ds from the envelope theorem (``core.envelope``) — by a cubic
Hermite model of each branch, and polished by safeguarded Newton iterations on
E_a(s) − E_b(s) (two warm-started solves per iteration; the derivative is exact again), to
``s_tol`` in s.  A limit is bracketed by the continuation and bisected to ``s_tol``.

Existence limits of metastable branches: every stable branch at a point whose neighbour
along an axis holds no branch of its N is continued towards that neighbour, and where it
ends is located the same way (``existence_limit``; ``not_found`` with status ``continues``
if it reaches the neighbour after all).

Segment tasks are plain dicts (``plan``), run by ``run_task`` on any executor
(``sweep.executors``), journaled per finished batch (``sweep.io.boundaries``) and keyed by a
content hash, so an interrupted run resumes and reproduces the same rows.  Nothing here
prints: ``locate`` reports through an injected progress callback.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.envelope import energy_derivative
from ..core.params import Params
from ..core.solve import solve
from ..core.spectral import ops
from ..core.state import on_grid
from ..errors import OutputError, ParamError, StoreError
from .executors import Executor, SerialExecutor, batches
from .grid import LOG_AXES
from .io.boundaries import (
    JournalWriter,
    default_output,
    journal_path,
    load_journal,
    make_meta,
    read_boundaries,
    write_boundaries,
)
from .io.store import read_results
from .plane import plane, row_params, state_x

ALGORITHM = 2  # part of every task key: a change of the method never reuses old rows
DEFAULT_TOL = 1e-4  # in s, i.e. relative to the segment's length (in log α for α)
DEFAULT_STEPS = 4  # continuation steps across a segment before any bisection
# a warm-started solve that moves c by more than this anywhere on the grid (against the
# linear extrapolation of the last two continuation nodes) has left the branch: at the
# continuation's step sizes a branch's c changes by ≲ 0.1, a jump to another state by O(1)
JUMP_DC = 0.3
POLISH_MAX = 12  # Newton/bisection iterations polishing a crossing


# ---- the path of a segment --------------------------------------------------------------
@dataclass(frozen=True)
class SegmentPath:
    """p(s) along one segment: ``axis`` from ``v_a`` (s = 0) to ``v_b`` (s = 1), log-linear for α.

    Parameters
    ----------
    axis : str
        The parameter that varies.
    v_a, v_b : float
        Its values at the two ends.
    """

    axis: str
    v_a: float
    v_b: float

    @property
    def log(self) -> bool:
        return self.axis in LOG_AXES and self.v_a > 0 and self.v_b > 0

    def value(self, s: float) -> float:
        """The parameter's value at s.

        Parameters
        ----------
        s : float

        Returns
        -------
        float
            Exactly ``v_a`` at s = 0 and ``v_b`` at s = 1.
        """
        if s == 0:
            return self.v_a
        if s == 1:
            return self.v_b
        if self.log:
            return float(math.exp((1 - s) * math.log(self.v_a) + s * math.log(self.v_b)))
        return float((1 - s) * self.v_a + s * self.v_b)

    def dvalue(self, s: float) -> float:
        """dp/ds at s.

        Parameters
        ----------
        s : float

        Returns
        -------
        float
        """
        if self.log:
            return self.value(s) * math.log(self.v_b / self.v_a)
        return self.v_b - self.v_a

    def s_of(self, v: float) -> float:
        """The inverse of ``value``.

        Parameters
        ----------
        v : float

        Returns
        -------
        float
        """
        if self.log:
            return math.log(v / self.v_a) / math.log(self.v_b / self.v_a)
        return (v - self.v_a) / (self.v_b - self.v_a)


# ---- one branch followed along a segment ------------------------------------------------
@dataclass
class Node:
    """A converged, certified state of the followed branch at segment parameter s."""

    s: float
    x: np.ndarray
    E: float
    dE: float  # dE/ds, envelope theorem
    min_eig: float


@dataclass
class Track:
    """One branch followed from ``s0`` towards ``s1``.

    ``nodes`` are ordered from s0 on; ``limit`` is None if the branch reached s1, else the
    located end (the midpoint of the last good s and the first failed one, within s_tol)
    and ``reason`` says why it ends there.
    """

    s0: float
    s1: float
    N: int
    params: Params
    nodes: list[Node] = field(default_factory=list)
    limit: float | None = None
    reason: str = ""
    why: str = ""  # "unstable" (a saddle there) or "fold" (no nearby state), or a start failure
    iterations: int = 0

    @property
    def reach(self) -> float:
        """The furthest s the branch exists at (its last node)."""
        return self.nodes[-1].s if self.nodes else self.s0

    def covers(self, s: float) -> bool:
        """Whether s lies between s0 and the branch's last node."""
        lo, hi = sorted((self.s0, self.reach))
        return lo - 1e-15 <= s <= hi + 1e-15

    def nearest(self, s: float) -> Node:
        """The node nearest to s."""
        return min(self.nodes, key=lambda n: abs(n.s - s))

    def hermite(self, s: float) -> float:
        """E at s from the piecewise cubic Hermite model through the nodes (E and dE/ds)."""
        ns = sorted(self.nodes, key=lambda n: n.s)
        if len(ns) == 1:
            return ns[0].E + ns[0].dE * (s - ns[0].s)
        k = int(np.clip(np.searchsorted([n.s for n in ns], s) - 1, 0, len(ns) - 2))
        a, b = ns[k], ns[k + 1]
        h = b.s - a.s
        t = (s - a.s) / h
        h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
        return h00 * a.E + h10 * h * a.dE + h01 * b.E + h11 * h * b.dE


def _c_grid(x: np.ndarray, p: Params) -> np.ndarray:
    return on_grid(np.asarray(x, float), ops(p.nmode, p.nx)).c


def _attempt(path: SegmentPath, base: Params, N: int, x0: np.ndarray, s: float, settings: dict, pred=None):
    """One warm-started solve of the followed branch at s: (Node or None, why, iterations)."""
    p = base.with_(**{path.axis: path.value(s)})
    sol = solve(
        p, x0, solver=settings["solver"], tol=settings["tol"], max_escapes=0, certify=True, estimate_error=False
    )
    it = int(sol.result.nit)
    if not sol.result.success:
        return None, f"fold: the warm-started solve failed ({sol.status})", it
    n = sol.info.get("N")
    if n != N:
        return None, f"fold: the warm-started solve left the branch (N = {N} -> {n})", it
    ref = x0 if pred is None else pred
    dc = float(np.max(np.abs(_c_grid(sol.x, p) - _c_grid(ref, p))))
    if dc > JUMP_DC:
        return None, f"fold: the warm-started solve moved c by {dc:.2f} (> {JUMP_DC}): another state", it
    if not (sol.stable and sol.min_eig > 0):
        return None, f"unstable: the certificate's smallest eigenvalue is {sol.min_eig:.3g}", it
    dE = energy_derivative(sol.x, sol.result.lam, p, path.axis) * path.dvalue(s)
    return Node(s, sol.x.copy(), float(sol.E), float(dE), float(sol.min_eig)), "", it


def follow(path: SegmentPath, base: Params, N: int, x: np.ndarray, s0: float, s1: float, settings: dict) -> Track:
    """Continue one branch from its stored state at s0 towards s1 (natural parameter s).

    Steps of ``1/settings['steps']``; a failed step (``_attempt``: the solve fails, changes
    N, jumps, or lands on a saddle) is bisected against the last good node until the two are
    within ``settings['s_tol']``, then retried from there (a step too long for Newton's basin
    is not an end); a failure at that distance is the branch's end.

    Parameters
    ----------
    path : SegmentPath
        The segment.
    base : Params
        The branch's parameters (its row's; the axis is overwritten per s).
    N : int
        The branch's interface count.
    x : ndarray
        Its stored coefficients at s0.
    s0, s1 : float
        Where it starts and where it is followed to (0 and 1, or 1 and 0).
    settings : dict
        solver, tol (KKT), steps, s_tol.

    Returns
    -------
    Track
        Its nodes (E, dE/ds, min_eig at each), and where and why it ends if it does.
    """
    tr = Track(s0, s1, N, base)
    node, why, it = _attempt(path, base, N, x, s0, settings)
    tr.iterations += it
    if node is None:
        tr.limit, tr.reason, tr.why = s0, f"the stored state does not re-solve as itself ({why})", "start"
        return tr
    tr.nodes.append(node)
    d = 1.0 if s1 > s0 else -1.0
    h0, tol = 1.0 / settings["steps"], settings["s_tol"]
    fail, fail_why = None, ""
    while True:
        last = tr.nodes[-1]
        if abs(s1 - last.s) <= 1e-15:
            return tr
        if fail is None:
            t = last.s + d * min(h0, abs(s1 - last.s))
        elif abs(fail - last.s) <= tol:
            # bracketed to s_tol: retry the failed point itself from this close state once
            t = fail
        else:
            t = 0.5 * (last.s + fail)
        pred = None
        if len(tr.nodes) >= 2:  # linear extrapolation of the last two nodes (the jump test's reference)
            a, b = tr.nodes[-2], tr.nodes[-1]
            pred = b.x + (b.x - a.x) * (t - b.s) / (b.s - a.s)
        node, why, it = _attempt(path, base, N, last.x, t, settings, pred)
        tr.iterations += it
        if node is not None:
            tr.nodes.append(node)
            if fail is not None and abs(fail - t) <= 1e-15:
                fail = None  # the retry went through: not an end
            continue
        if fail is not None and abs(fail - last.s) <= tol:
            tr.limit = 0.5 * (last.s + fail)
            tr.reason = why if t == fail else fail_why
            tr.why = "unstable" if tr.reason.startswith("unstable") else "fold"
            return tr
        fail, fail_why = t, why


# ---- a segment task -----------------------------------------------------------------------
def _polish(path: SegmentPath, ta: Track, tb: Track, lo: float, hi: float, s_pred: float, settings: dict):
    """Safeguarded Newton on f(s) = E_a(s) − E_b(s) in the bracket [lo, hi] (f(lo)·f(hi) ≤ 0).

    Returns (s, node_a, node_b, iterations, message) or (None, ..., message) when a polish
    solve leaves either branch."""
    tol = settings["s_tol"]
    s, its = s_pred, 0
    f_lo = ta.hermite(lo) - tb.hermite(lo)
    for _ in range(POLISH_MAX):
        na, wa, ia = _attempt(path, ta.params, ta.N, ta.nearest(s).x, s, settings)
        nb, wb, ib = _attempt(path, tb.params, tb.N, tb.nearest(s).x, s, settings)
        its += ia + ib
        if na is None or nb is None:
            return None, None, None, its, f"a polish solve at s = {s:.6g} left a branch ({wa or wb})"
        f, fp = na.E - nb.E, na.dE - nb.dE
        if f == 0:
            return s, na, nb, its, ""
        if np.sign(f) == np.sign(f_lo):
            lo, f_lo = s, f
        else:
            hi = s
        step = -f / fp if fp != 0 else math.inf
        new = s + step
        if abs(step) <= 0.1 * tol and min(lo, hi) - 1e-15 <= s <= max(lo, hi) + 1e-15:
            return s, na, nb, its, ""  # the Newton correction is below the tolerance
        if not (min(lo, hi) < new < max(lo, hi)):
            new = 0.5 * (lo + hi)  # outside the bracket: bisect instead
        if abs(hi - lo) <= 0.1 * tol:
            return 0.5 * (lo + hi), na, nb, its, ""
        s = new
    return None, None, None, its, f"the crossing's polish did not converge in {POLISH_MAX} iterations"


def _roots(ta: Track, tb: Track, lo: float, hi: float) -> list[tuple[float, float, float]]:
    """Sign changes of the Hermite models' E_a − E_b on [lo, hi]: (bracket lo, hi, prediction)."""
    if hi <= lo:
        return []
    knots = sorted({lo, hi, *(n.s for n in ta.nodes + tb.nodes if lo < n.s < hi)})
    grid = np.unique(np.concatenate([np.linspace(a, b, 33) for a, b in zip(knots[:-1], knots[1:], strict=True)]))
    f = np.array([ta.hermite(s) - tb.hermite(s) for s in grid])
    out = []
    for k in range(len(grid) - 1):
        if f[k] == 0 or np.sign(f[k]) != np.sign(f[k + 1]):
            a, b = grid[k], grid[k + 1]
            pred = a if f[k] == 0 else a - f[k] * (b - a) / (f[k + 1] - f[k])
            out.append((float(a), float(b), float(pred)))
    return out


def _row(task: dict, path: SegmentPath, kind: str, s: float | None, **kw) -> dict:
    """A boundaries row for this task (``sweep.io.boundaries.BOUNDARY_SCHEMA``)."""
    x = y = None
    if s is not None:
        v = path.value(s)
        x = v if task["axis"] == task["x_axis"] else task["x_a"]
        y = v if task["axis"] == task["y_axis"] else task["y_a"]
    row = {c: task[c] for c in ("source", "axis", "i_a", "j_a", "i_b", "j_b", "x_a", "y_a", "x_b", "y_b")}
    row.update(kind=kind, s=s, x=x, y=y, status="ok", message="")
    row.update(kw)
    return row


def _energy_at(tr: Track, path: SegmentPath, s: float, settings: dict) -> tuple[float | None, int]:
    """E of a followed branch at s by a warm-started solve (None where it does not exist there)."""
    if not tr.nodes or not tr.covers(s):
        return None, 0
    node, _, it = _attempt(path, tr.params, tr.N, tr.nearest(s).x, s, settings)
    return (node.E if node is not None else tr.hermite(s)), it


def run_task(task: dict, settings: dict) -> list[dict]:
    """Locate the boundary (or the limit) of one segment task (never raises for a numerical failure).

    Parameters
    ----------
    task : dict
        From ``plan``: the segment, its source (``ground``: the two ground-state branches;
        ``metastable``: one branch and the end it lives at), the branches' parameters,
        coefficients, N and uids.
    settings : dict
        solver, tol (KKT), steps, s_tol.

    Returns
    -------
    list of dict
        The task's rows (at least one; ``not_found`` with a status when nothing is located).
    """
    t0 = time.perf_counter()
    path = SegmentPath(task["axis"], task["v_a"], task["v_b"])
    try:
        rows = _run(task, path, settings)
    except Exception as e:  # a failed solve is an outcome, never a crash of the run
        rows = [_row(task, path, "not_found", None, status="error", message=f"{type(e).__name__}: {e}"[:300])]
    wall = time.perf_counter() - t0
    for r in rows:
        r["wall_s"] = wall / len(rows)
        r.setdefault("iterations", 0)
    return rows


def _run(task: dict, path: SegmentPath, settings: dict) -> list[dict]:
    br = {b["end"]: b for b in task["branches"]}
    if task["source"] == "metastable":
        end = task["branches"][0]["end"]
        b = br[end]
        s0, s1 = (0.0, 1.0) if end == "a" else (1.0, 0.0)
        tr = follow(path, Params(**b["params"]), b["N"], np.asarray(b["x"], float), s0, s1, settings)
        # "continues": the census has no branch of this N at the neighbour, yet it reaches it
        common = {"N_a": b["N"], "branch_uid_a": b["uid"], "limited": end, "iterations": tr.iterations}
        if tr.limit is None:
            return [
                _row(
                    task,
                    path,
                    "not_found",
                    None,
                    **common,
                    status="continues",
                    message=f"the N = {b['N']} branch reaches the neighbour (no branch of its N there in the census)",
                )
            ]
        e = tr.nodes[-1].E if tr.nodes else None
        return [
            _row(
                task,
                path,
                "existence_limit",
                tr.limit,
                **common,
                E_a=e,
                message=f"the N = {b['N']} branch ends here ({tr.reason})",
            )
        ]
    a, b = br["a"], br["b"]
    ta = follow(path, Params(**a["params"]), a["N"], np.asarray(a["x"], float), 0.0, 1.0, settings)
    tb = follow(path, Params(**b["params"]), b["N"], np.asarray(b["x"], float), 1.0, 0.0, settings)
    ids = {"N_a": a["N"], "N_b": b["N"], "branch_uid_a": a["uid"], "branch_uid_b": b["uid"]}
    rows, its = _pair(task, path, ta, tb, ids, settings)
    its += ta.iterations + tb.iterations
    if len(rows) == 1 and rows[0]["kind"] == "crossing" and task.get("others"):
        more, it = _hidden(task, path, ta, tb, rows[0], settings)
        its += it
        rows = more or rows
    rows[0]["iterations"] = its
    return rows


def _pair(task: dict, path: SegmentPath, ta: Track, tb: Track, ids: dict, settings: dict) -> tuple[list[dict], int]:
    """The crossing of tracks a and b, or the limit of the one that ends first: (rows, iterations)."""
    its = 0
    for tr, name in ((ta, "a"), (tb, "b")):
        if tr.why == "start":
            return [
                _row(
                    task,
                    path,
                    "not_found",
                    None,
                    **ids,
                    status="start_failed",
                    message=f"branch {name}: {tr.reason}",
                )
            ], its
    lo, hi = tb.reach, ta.reach  # the overlap: a exists on [0, ta.reach], b on [tb.reach, 1]
    roots = _roots(ta, tb, lo, hi) if lo <= hi else []
    if roots:
        blo, bhi, pred = roots[0]
        s, na, nb, pit, msg = _polish(path, ta, tb, blo, bhi, pred, settings)
        its += pit
        if s is None:
            return [_row(task, path, "not_found", None, **ids, status="polish_failed", message=msg)], its
        return [
            _row(
                task,
                path,
                "crossing",
                s,
                **ids,
                E_a=na.E,
                E_b=nb.E,
                message=f"E(N = {ta.N}) = E(N = {tb.N}) here; both branches are minima",
            )
        ], its
    rows = []
    # no crossing where both exist: the branch that is lower there ends first (or they do not overlap)
    f_lo = ta.hermite(lo) - tb.hermite(lo) if lo <= hi else None
    limited = []
    if lo > hi:
        limited = [(ta, "a"), (tb, "b")]
    elif f_lo < 0 and ta.limit is not None:
        limited = [(ta, "a")]
    elif f_lo > 0 and tb.limit is not None:
        limited = [(tb, "b")]
    if not limited:
        lower = "a" if (f_lo or 0) < 0 else "b"
        return [
            _row(
                task,
                path,
                "not_found",
                None,
                **ids,
                status="no_crossing",
                message=f"branch {lower} stays the lower one across the whole segment (the census ground state "
                "at the other end is another branch)",
            )
        ], its
    for tr, name in limited:
        other = tb if name == "a" else ta
        e_other, it = _energy_at(other, path, tr.limit, settings)
        its += it
        e_self = tr.nodes[-1].E
        what = "loses stability" if tr.why == "unstable" else "ends (a fold)"
        rows.append(
            _row(
                task,
                path,
                "stability_limit",
                tr.limit,
                **ids,
                E_a=e_self if name == "a" else e_other,
                E_b=e_other if name == "a" else e_self,
                limited=name,
                message=f"the N = {tr.N} branch ({name}) {what} before the branches cross: {tr.reason}",
            )
        )
    return rows, its


def _hidden(task: dict, path: SegmentPath, ta: Track, tb: Track, row: dict, settings: dict):
    """A third branch lower than both at the a|b crossing (a phase between them the grid misses).

    Every other branch of the task (``others``: the lowest stable branch of each other N at
    either end) is followed across the segment; if one is lower than a and b at their
    crossing s*, the ground-state boundaries are a|o before s* and o|b after it, and those
    two crossings replace the row.  Returns (rows or [], iterations)."""
    s_star, e_star = row["s"], min(row["E_a"], row["E_b"])
    its, best = 0, None
    for o in task["others"]:
        s0, s1 = (0.0, 1.0) if o["end"] == "a" else (1.0, 0.0)
        to = follow(path, Params(**o["params"]), o["N"], np.asarray(o["x"], float), s0, s1, settings)
        its += to.iterations
        if not to.nodes or not to.covers(s_star):
            continue
        e, it = _energy_at(to, path, s_star, settings)
        its += it
        if e is not None and e < e_star - 1e-9 * abs(e_star) and (best is None or e < best[0]):
            best = (e, to, o)
    if best is None:
        return [], its
    _, to, o = best
    out = []
    for left, right, name in ((ta, to, "a"), (to, tb, "b")):
        if name == "a":
            ids = {"N_a": ta.N, "N_b": to.N, "branch_uid_a": row["branch_uid_a"], "branch_uid_b": o["uid"]}
        else:
            ids = {"N_a": to.N, "N_b": tb.N, "branch_uid_a": o["uid"], "branch_uid_b": row["branch_uid_b"]}
        # where both exist, on the side of s* this crossing lies
        lo = max(min(left.s0, left.reach), min(right.s0, right.reach), 0.0 if name == "a" else s_star)
        hi = min(max(left.s0, left.reach), max(right.s0, right.reach), s_star if name == "a" else 1.0)
        roots = _roots(left, right, lo, hi)
        if not roots:
            return [
                _row(
                    task,
                    path,
                    "not_found",
                    None,
                    N_a=ta.N,
                    N_b=tb.N,
                    branch_uid_a=row["branch_uid_a"],
                    branch_uid_b=row["branch_uid_b"],
                    status="hidden_phase",
                    message=f"an N = {to.N} branch is lower than both at their crossing, and its own crossings "
                    "with them were not bracketed",
                )
            ], its
        blo, bhi, pred = roots[-1] if name == "a" else roots[0]
        s, na, nb, pit, msg = _polish(path, left, right, blo, bhi, pred, settings)
        its += pit
        if s is None:
            return [_row(task, path, "not_found", None, **ids, status="polish_failed", message=msg)], its
        out.append(
            _row(
                task,
                path,
                "crossing",
                s,
                **ids,
                E_a=na.E,
                E_b=nb.E,
                message=f"E(N = {left.N}) = E(N = {right.N}) here: an N = {to.N} phase lies between the "
                f"grid points' N = {ta.N} and N = {tb.N}",
            )
        )
    return out, its


def run_chunk(tasks: list[dict], settings: dict) -> list[dict]:
    """``run_task`` over a batch: every task's key with its rows (the unit an executor ships).

    Parameters
    ----------
    tasks : list of dict
    settings : dict

    Returns
    -------
    list of dict
        ``{"key": task key, "rows": [...]}`` per task, in task order.
    """
    return [{"key": t["key"], "rows": run_task(t, settings)} for t in tasks]


# ---- planning -----------------------------------------------------------------------------
def _branch(row, end: str) -> dict:
    return {
        "end": end,
        "N": int(row["N"]),
        "uid": str(row["branch_uid"]),
        "params": row_params(row).to_dict(),
        "x": state_x(row).tolist(),
    }


def _key(config_hash: str, settings: dict, task: dict) -> str:
    d = {k: v for k, v in task.items() if k not in ("branches", "others", "key")}
    d["branches"] = [(b["end"], b["uid"], b["N"]) for b in task["branches"]]
    d["others"] = [(b["end"], b["uid"], b["N"]) for b in task.get("others", [])]
    d.update(config_hash=config_hash, algorithm=ALGORITHM, settings=settings)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:20]


def plan(df, meta: dict, settings: dict, metastable: bool = True) -> list[dict]:
    """The segment tasks of a complete census.

    Parameters
    ----------
    df : pandas.DataFrame
        The branch table (``read_results``).
    meta : dict
        Its provenance (grid and config_hash).
    settings : dict
        As ``run_task`` takes them (part of every key).
    metastable : bool
        Also the existence limits of metastable branches.

    Returns
    -------
    list of dict
        Ground-state segments first (along x then y, by grid index), then existence tasks.
    """
    pl = plane(df, meta)
    nx, ny = pl.shape
    h = str(meta.get("config_hash", ""))
    tasks = []

    def base(i, j, i2, j2, axis):
        return {
            "axis": axis,
            "x_axis": pl.x_axis,
            "y_axis": pl.y_axis,
            "i_a": i,
            "j_a": j,
            "i_b": i2,
            "j_b": j2,
            "x_a": float(pl.xv[i]),
            "y_a": float(pl.yv[j]),
            "x_b": float(pl.xv[i2]),
            "y_b": float(pl.yv[j2]),
            "v_a": float(pl.xv[i] if axis == pl.x_axis else pl.yv[j]),
            "v_b": float(pl.xv[i2] if axis == pl.x_axis else pl.yv[j2]),
        }

    stable = df[df["stable"].astype(bool)]
    stable_at = {(int(i), int(j)): g for (i, j), g in stable.groupby(["i", "j"])}
    pairs = [(i, j, i + 1, j, pl.x_axis) for i in range(nx - 1) for j in range(ny)]
    pairs += [(i, j, i, j + 1, pl.y_axis) for i in range(nx) for j in range(ny - 1)]
    for i, j, i2, j2, axis in pairs:
        ga, gb = pl.ground[i, j], pl.ground[i2, j2]
        if ga < 0 or gb < 0 or ga == gb:
            continue
        t = base(i, j, i2, j2, axis)
        t.update(source="ground", branches=[_branch(pl.ground_row(i, j), "a"), _branch(pl.ground_row(i2, j2), "b")])
        # the candidates for a phase between the two: the lowest stable branch of every other N at either end
        others = []
        for (pi, pj), end in (((i, j), "a"), ((i2, j2), "b")):
            here = stable_at.get((pi, pj))
            if here is None:
                continue
            for n, g in here.groupby("N"):
                if int(n) not in (ga, gb):
                    others.append(_branch(g.sort_values("E", kind="stable").iloc[0], end))
        t["others"] = others
        tasks.append(t)
    if metastable:
        Ns = {(int(i), int(j)): set(g["N"].astype(int)) for (i, j), g in df.groupby(["i", "j"])}
        for i, j, i2, j2, axis in pairs:
            for (pi, pj), (qi, qj), end in (((i, j), (i2, j2), "a"), ((i2, j2), (i, j), "b")):
                here = stable[(stable["i"] == pi) & (stable["j"] == pj)].sort_values(["N", "E"], kind="stable")
                for _, r in here.iterrows():
                    if int(r["N"]) in Ns.get((qi, qj), set()):
                        continue
                    t = base(i, j, i2, j2, axis)
                    t.update(source="metastable", branches=[_branch(r, end)])
                    tasks.append(t)
    for t in tasks:
        t["key"] = _key(h, settings, t)
    return tasks


# ---- the run ------------------------------------------------------------------------------
@dataclass
class BoundarySummary:
    """What a ``locate`` run did."""

    tasks: int = 0
    solved: int = 0  # tasks run now
    reused: int = 0  # tasks taken from the journal
    rows_by_kind: dict = field(default_factory=dict)
    wall_s: float = 0.0
    output: str = ""
    nothing_to_do: bool = False


def settings_of(meta: dict, tol: float, steps: int) -> dict:
    """The solver settings a boundaries run uses: the census's own solver and KKT tolerance.

    Parameters
    ----------
    meta : dict
        The results file's provenance (``config.sweep``).
    tol : float
        The tolerance in s.
    steps : int
        Continuation steps across a segment.

    Returns
    -------
    dict
    """
    sw = (meta.get("config") or {}).get("sweep") or {}
    return {"solver": str(sw.get("solver", "newton")), "tol": float(sw.get("tol", 1e-8)), "steps": steps, "s_tol": tol}


@contextlib.contextmanager
def _locked(out: Path):
    lock = Path(str(out) + ".lock")
    try:
        f = open(lock, "a+")
    except OSError as e:
        raise OutputError(f"cannot open the lock file {lock} ({e.strerror})") from None
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise OutputError(
            f"{out} is in use by another loopsweep boundaries run; wait for it or choose another -o"
        ) from None
    try:
        yield
    finally:
        fcntl.flock(f.fileno(), fcntl.LOCK_UN)
        f.close()


def check_output(out: Path, results: Path, config_hash: str, tol: float) -> dict | None:
    """Refuse an OUT that a run may not write: a folder, a file of another kind, or the
    boundaries of another census or tolerance.

    Parameters
    ----------
    out : Path
        The boundaries file to write.
    results : Path
        The results file read.
    config_hash : str
        Its configuration hash.
    tol : float
        This run's tolerance.

    Returns
    -------
    dict or None
        The existing boundaries file's provenance, or None if there is none.

    Raises
    ------
    OutputError
        Naming the refusal.
    """
    if out.resolve() == results.resolve():
        raise OutputError(f"-o {out} is the results file itself; name another file")
    if not out.parent.exists():
        raise OutputError(f"{out.parent} does not exist")
    if out.is_dir():
        raise OutputError(f"{out} is a directory; name a file, e.g. -o {default_output(results).name}")
    j = journal_path(out)
    if j.exists() and not j.is_dir():
        raise OutputError(f"{j} exists and is not a journal folder; refusing to touch it")
    if not out.exists():
        return None
    try:
        _, meta = read_boundaries(out)
    except StoreError as e:
        raise OutputError(f"{e}; refusing to overwrite it (choose another -o)") from None
    if meta.get("config_hash") != config_hash or meta.get("tol") != tol:
        raise OutputError(
            f"{out} holds the boundaries of another census or tolerance (config_hash {meta.get('config_hash')}, "
            f"tol {meta.get('tol')}); choose another -o, or delete it and {j.name} to start over"
        )
    return meta


def locate(
    results: str | Path,
    out: str | Path | None = None,
    tol: float = DEFAULT_TOL,
    steps: int = DEFAULT_STEPS,
    metastable: bool = True,
    executor: Executor | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> BoundarySummary:
    """Locate every boundary of a complete census and write the boundaries file (resumable).

    Parameters
    ----------
    results : str or Path
        A complete results store (``loopsweep grid``).
    out : str or Path, optional
        The boundaries file (default ``default_output(results)``).
    tol : float
        Tolerance in the segment parameter s (relative to the segment's length), in (0, 0.1].
    steps : int
        Continuation steps across a segment (≥ 1).
    metastable : bool
        Also the existence limits of metastable branches.
    executor : Executor, optional
        Where task batches run (default serial); entered here.
    progress : callable, optional
        ``progress(total, initial)`` → an object with ``update(n)`` and ``close()``.

    Returns
    -------
    BoundarySummary

    Raises
    ------
    StoreError
        The results file is not a readable, complete census.
    OutputError
        OUT cannot be written without overwriting something else (``check_output``).
    ParamError
        A bad tol or steps.
    """
    t0 = time.perf_counter()
    results = Path(results)
    out = Path(out) if out is not None else default_output(results)
    if not (isinstance(tol, (int, float)) and 0 < tol <= 0.1):
        raise ParamError(f"--tol must lie in (0, 0.1], got {tol!r}")
    if not (isinstance(steps, int) and steps >= 1):
        raise ParamError(f"--steps must be an integer >= 1, got {steps!r}")
    df, meta = read_results(results)
    if not meta.get("complete"):
        raise StoreError(f"{results} is not a complete census; finish it with the `loopsweep grid` command first")
    h = str(meta.get("config_hash", ""))
    existing = check_output(out, results, h, float(tol))
    settings = settings_of(meta, float(tol), steps)
    tasks = plan(df, meta, settings, metastable)
    summ = BoundarySummary(tasks=len(tasks), output=str(out))
    keys = [t["key"] for t in tasks]
    with _locked(out):
        journal = load_journal(out)
        if existing is not None and not journal_path(out).exists() and existing.get("task_keys") == keys:
            summ.nothing_to_do = True  # a finished file copied without its journal
            bdf, _ = read_boundaries(out)
            summ.rows_by_kind = dict(Counter(bdf["kind"]))
            summ.wall_s = time.perf_counter() - t0
            return summ
        done = {k: journal[k] for k in keys if k in journal}
        todo = [t for t in tasks if t["key"] not in done]
        summ.reused = len(done)
        writer = JournalWriter(out)
        writer.open()
        ex = executor if executor is not None else SerialExecutor()
        bar = progress(len(tasks), len(done)) if progress is not None else None
        try:
            with ex:
                for batch in ex.map(batches(todo, ex.jobs, most=8), settings, fn=run_chunk):
                    got = {r["key"]: r["rows"] for r in batch}
                    writer.append(got)
                    done.update(got)
                    summ.solved += len(got)
                    if bar is not None:
                        bar.update(len(got))
        finally:
            if bar is not None:
                bar.close()
        rows = [r for k in keys for r in done[k]]
        summ.rows_by_kind = dict(Counter(r["kind"] for r in rows))
        summ.wall_s = time.perf_counter() - t0
        md = make_meta(
            results,
            h,
            meta["x_axis"],
            meta["y_axis"],
            meta["x_values"],
            meta["y_values"],
            float(tol),
            steps=steps,
            metastable=bool(metastable),
            solver=settings["solver"],
            kkt_tol=settings["tol"],
            algorithm=ALGORITHM,
            rows_by_kind=summ.rows_by_kind,
            task_keys=keys,
        )
        write_boundaries(out, rows, md)
    return summ
