"""Phase boundaries below the grid spacing: energy crossings, stability and existence limits.

For every pair of neighbouring grid points (along either axis) whose ground-state N differ,
both ground-state branches are continued along the segment joining them (natural-parameter
continuation, warm starts from the stored coefficients; the segment parameter s ∈ [0, 1]
runs linearly in log α for α, linearly otherwise) and the first of these is located:

    crossing          E_a(s) = E_b(s) where both branches are minima (``crossing``)
    stability_limit   a branch stops being a minimum before they cross: its certificate
                      finds a negative eigenvalue (loss of stability), or the warm-started
                      solve no longer lands on it (a fold: it fails, changes N, or moves
                      further than a continued state can, ``core.continuation.JUMP_DC``)

The numerics are ``core.continuation``'s: the crossing is predicted with no solve from the
nodes of the continuation — at each, E and its exact derivative dE/ds from the envelope
theorem (``core.envelope``) — by a cubic Hermite model of each branch, and polished by
safeguarded Newton iterations on E_a(s) − E_b(s), to ``s_tol`` in s; a limit is bracketed by
the continuation and bisected to ``s_tol``.  This module plans the segments and turns the
tracks into rows.  Segments run only along an axis whose parameter the envelope theorem
differentiates (``core.params.PARAMETERS``, ``envelope`` not None: ``TRACEABLE``).

Existence limits of metastable branches: every stable branch at a point whose neighbour
along an axis holds no branch of its N is continued towards that neighbour, and where it
ends is located the same way (``existence_limit``; ``not_found`` with status ``continues``
if it reaches the neighbour after all).

Segment tasks are plain dicts (``plan``) keyed by a content hash, run by ``run_task`` on the
sweep's runner (``sweep.runner``: any executor, every finished batch journaled at once) with
the sweep's lock, journal parts and configuration record beside OUT (``sweep.io.journal``),
so an interrupted run resumes by the sweep's rule and reproduces the same rows.  Nothing here
prints: ``locate`` reports through an injected progress callback.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core import continuation as cont
from ..core.continuation import Node, SegmentPath, Track
from ..core.params import PARAMETERS, Params
from ..errors import OutputError, ParamError, StoreError
from .executors import Executor
from .io.boundaries import (
    COLUMNS,
    META_KIND,
    default_output,
    journal_parts,
    make_meta,
    read_boundaries,
    write_boundaries,
)
from .io.journal import check_paths, journal_dir, read_record, record_path
from .io.store import read_results
from .plane import plane, row_params, state_x
from .runner import run_journalled

ALGORITHM = 2  # part of every task key: a change of the method never reuses old rows
DEFAULT_TOL = 1e-4  # in s, i.e. relative to the segment's length (in log α for α)
DEFAULT_STEPS = 4  # continuation steps across a segment before any bisection
# the axes a segment can run along: a continuous parameter with an exact dE/dp
TRACEABLE = tuple(q.name for q in PARAMETERS if q.axis and q.envelope is not None)

__all__ = ["ALGORITHM", "TRACEABLE", "BoundarySummary", "Node", "SegmentPath", "Track", "locate", "plan", "run_task"]


# ---- a segment task -----------------------------------------------------------------------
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
        tr = cont.follow(path, Params(**b["params"]), b["N"], np.asarray(b["x"], float), s0, s1, settings)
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
    ta = cont.follow(path, Params(**a["params"]), a["N"], np.asarray(a["x"], float), 0.0, 1.0, settings)
    tb = cont.follow(path, Params(**b["params"]), b["N"], np.asarray(b["x"], float), 1.0, 0.0, settings)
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
    roots = cont.roots(ta, tb, lo, hi) if lo <= hi else []
    if roots:
        blo, bhi, pred = roots[0]
        s, na, nb, pit, msg = cont.polish(path, ta, tb, blo, bhi, pred, settings)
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
        e_other, it = cont.energy_at(other, path, tr.limit, settings)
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
        to = cont.follow(path, Params(**o["params"]), o["N"], np.asarray(o["x"], float), s0, s1, settings)
        its += to.iterations
        if not to.nodes or not to.covers(s_star):
            continue
        e, it = cont.energy_at(to, path, s_star, settings)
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
        roots = cont.roots(left, right, lo, hi)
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
        s, na, nb, pit, msg = cont.polish(path, left, right, blo, bhi, pred, settings)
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
    """``run_task`` over a batch (the unit an executor ships): the journal's rows.

    Parameters
    ----------
    tasks : list of dict
    settings : dict

    Returns
    -------
    list of dict
        Every task's rows, each with its ``task_key``, in task order (a task has at least one).
    """
    return [{"task_key": t["key"], **r} for t in tasks for r in run_task(t, settings)]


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
    pairs = [q for q in pairs if q[4] in TRACEABLE]  # no segment along m (an integer) or the like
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
        Naming the refusal (``StoreError`` for the paths every journaled output refuses,
        ``sweep.io.journal.check_paths``; both are bad input, exit status 2).
    """
    if out.resolve() == results.resolve():
        raise OutputError(f"-o {out} is the results file itself; name another file")
    check_paths(out, hint=f"-o {default_output(results).name}")
    j = journal_dir(out)
    config = journal_config(config_hash, tol)
    stored = read_record(out)
    if stored is not None and stored["config"] != config:
        raise OutputError(
            f"{j} holds the boundaries of another census or tolerance (config_hash "
            f"{stored['config'].get('config_hash')}, tol {stored['config'].get('tol')}); choose another -o, "
            f"or delete it and {record_path(out).name} to start over"
        )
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


def journal_config(config_hash: str, tol: float) -> dict:
    """What a boundaries journal is of (its record ``OUT.journal.json``): a census and a tolerance.

    Every task key hashes the rest (the settings, the segment, the branches, ``ALGORITHM``), so
    runs with other ``--steps`` or ``--metastable`` share a journal and reuse each other's tasks.

    Parameters
    ----------
    config_hash : str
        The results file's configuration hash.
    tol : float
        The tolerance in s.

    Returns
    -------
    dict
    """
    return {"kind": META_KIND, "config_hash": config_hash, "tol": float(tol)}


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
    if meta.get("x_axis") not in TRACEABLE and meta.get("y_axis") not in TRACEABLE:
        raise ParamError(
            f"boundaries are traced along a continuous parameter with an exact dE/dp ({', '.join(TRACEABLE)}); "
            f"neither axis of {results.name} ({meta.get('x_axis')}, {meta.get('y_axis')}) is one"
        )
    h = str(meta.get("config_hash", ""))
    existing = check_output(out, results, h, float(tol))
    settings = settings_of(meta, float(tol), steps)
    tasks = plan(df, meta, settings, metastable)
    summ = BoundarySummary(tasks=len(tasks), output=str(out))
    keys = [t["key"] for t in tasks]
    if existing is not None and not journal_dir(out).exists() and existing.get("task_keys") == keys:
        # a finished file copied without its journal: nothing to redo and nothing to lose (the
        # results store's rule, ``Store.open``'s ``finished``), so nothing is locked or written
        summ.nothing_to_do = True
        bdf, _ = read_boundaries(out)
        summ.rows_by_kind = dict(Counter(bdf["kind"]))
        summ.wall_s = time.perf_counter() - t0
        return summ
    config = journal_config(h, float(tol))

    def write(rows: list[dict]) -> None:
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

    summ.reused, summ.solved = run_journalled(
        out, tasks, settings, journal_parts(out), config, read_record(out), run_chunk, COLUMNS, write, executor,
        progress, most=8,
    )  # fmt: skip
    return summ
