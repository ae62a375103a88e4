"""Continuation of one branch along a segment of parameter space, and the crossing of two.

A segment joins two parameter points that differ in one parameter (``SegmentPath``: its
parameter s ∈ [0, 1] runs linearly in log p for a log-scaled parameter, linearly otherwise).
``follow`` continues a branch from a converged state along it (natural-parameter
continuation: warm-started, certified solves at steps of s, a failed step bisected against
the last good node); each node carries E and its exact derivative dE/ds from the envelope
theorem (``core.envelope``), so ``Track.hermite`` models E(s) by cubic Hermite pieces with no
further solve.  ``roots`` brackets the sign changes of E_a − E_b between two tracks and
``polish`` refines one by safeguarded Newton iterations (two warm-started solves each, the
derivative exact again) to ``settings['s_tol']`` in s.

A step fails (``attempt``) where the solve fails, lands on another N, moves c further than a
continued state can (``JUMP_DC``: a fold, the branch is gone) or lands on a saddle (loss of
stability); a failure bracketed to ``s_tol`` is where the branch ends.

Pure and silent: Params and arrays in, tracks and numbers out; no files, no printing.
``settings`` is a dict: ``solver`` and ``tol`` (the KKT tolerance of every solve), ``steps``
(continuation steps across a segment), ``s_tol`` (the tolerance in s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .envelope import energy_derivative
from .params import PARAM, Params
from .solve import solve
from .spectral import ops
from .state import on_grid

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
        return PARAM[self.axis].log and self.v_a > 0 and self.v_b > 0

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


def attempt(
    path: SegmentPath,
    base: Params,
    N: int,
    x0: np.ndarray,
    s: float,
    settings: dict,
    pred: np.ndarray | None = None,
) -> tuple[Node | None, str, int]:
    """One warm-started solve of the followed branch at s.

    Parameters
    ----------
    path : SegmentPath
        The segment.
    base : Params
        The branch's parameters (the axis is set to its value at s).
    N : int
        The branch's interface count: a solve that lands on another N has left it.
    x0 : ndarray
        The warm start.
    s : float
        Where on the segment.
    settings : dict
        solver, tol (KKT).
    pred : ndarray, optional
        The predicted state at s (the jump test's reference; default ``x0``).

    Returns
    -------
    (Node or None, str, int)
        The certified node (None if the step failed), why it failed ("fold: ..." or
        "unstable: ..."; "" if it did not), and the solver's iterations.
    """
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
    node, why, it = attempt(path, base, N, x, s0, settings)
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
        node, why, it = attempt(path, base, N, last.x, t, settings, pred)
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


def polish(
    path: SegmentPath, ta: Track, tb: Track, lo: float, hi: float, s_pred: float, settings: dict
) -> tuple[float | None, Node | None, Node | None, int, str]:
    """Safeguarded Newton on f(s) = E_a(s) − E_b(s) in the bracket [lo, hi] (f(lo)·f(hi) ≤ 0).

    Parameters
    ----------
    path : SegmentPath
        The segment.
    ta, tb : Track
        The two followed branches (warm starts from their nearest nodes).
    lo, hi : float
        The bracket (``roots``).
    s_pred : float
        The first iterate (the Hermite models' root).
    settings : dict
        solver, tol (KKT), s_tol.

    Returns
    -------
    (float or None, Node, Node, int, str)
        The crossing s with both branches' nodes there, the iterations, ""; or None, None,
        None, the iterations and why, when a polish solve leaves either branch or the
        iteration does not converge in ``POLISH_MAX`` steps.
    """
    tol = settings["s_tol"]
    s, its = s_pred, 0
    f_lo = ta.hermite(lo) - tb.hermite(lo)
    for _ in range(POLISH_MAX):
        na, wa, ia = attempt(path, ta.params, ta.N, ta.nearest(s).x, s, settings)
        nb, wb, ib = attempt(path, tb.params, tb.N, tb.nearest(s).x, s, settings)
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


def roots(ta: Track, tb: Track, lo: float, hi: float) -> list[tuple[float, float, float]]:
    """Sign changes of the Hermite models' E_a − E_b on [lo, hi] (no solve).

    Parameters
    ----------
    ta, tb : Track
        Two followed branches.
    lo, hi : float
        Where both exist.

    Returns
    -------
    list of (float, float, float)
        (bracket lo, bracket hi, the linear prediction inside it), in increasing s.
    """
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


def energy_at(tr: Track, path: SegmentPath, s: float, settings: dict) -> tuple[float | None, int]:
    """E of a followed branch at s by a warm-started solve from its nearest node.

    Parameters
    ----------
    tr : Track
        The branch.
    path : SegmentPath
        The segment.
    s : float
        Where.
    settings : dict
        solver, tol (KKT).

    Returns
    -------
    (float or None, int)
        E there (the Hermite model's if the solve fails; None where the branch does not
        reach), and the solver's iterations.
    """
    if not tr.nodes or not tr.covers(s):
        return None, 0
    node, _, it = attempt(path, tr.params, tr.N, tr.nearest(s).x, s, settings)
    return (node.E if node is not None else tr.hermite(s)), it
