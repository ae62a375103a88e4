"""Every minimum one point yields to deflation: solve from every start with all the states
found so far deflated; every new minimum becomes a start too, until the queue is empty.

Each solve is an ordinary ``core.solve.solve`` (certificate, saddle escape, classification)
with ``deflate=`` the converged states found so far (``core.deflation``: deflated steps leave
them, the plain solver finishes).  A start that is a known state (a minimum found, or a seed
that is itself a minimum, like the uniform circle) is kicked off it along each c-mode of
``core.deflation.kicks_for``, one solve per kick.  Two minima are one branch when N agrees,
|ΔE| ≤ e_tol·max(1, |E|) (a pre-filter) and their distance modulo shift and reversal is within
``core.distance.SAME_RTOL`` of their norm: the census's duplicate test (``core.distance.same_branch``);
a solve that falls back onto a known minimum is reported as that duplicate (``new`` False,
``nearest`` its distance modulo symmetry, ``core.distance``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .deflation import KICK_RADIUS, kicks_for
from .distance import distance, same_branch
from .params import Params
from .solve import Solution, solve, start_vector

E_TOL = 1e-5  # the census's duplicate test (SweepSettings.e_tol)


@dataclass
class Found:
    """One solve of ``deflated_search``.

    Attributes
    ----------
    start : str
        The seed name, or "branch <k>" for a start from the k-th minimum found.
    kick : (k, a) or None
        The c-mode kick c → c + a cos kσ off the known state the start is (None: the start
        is no known state and was not kicked).
    deflated : int
        How many states were deflated.
    solution : Solution
        The outcome.
    new : bool
        A certified minimum not found before.
    nearest : float
        Distance modulo symmetry from the final state to the nearest minimum found before
        (inf if none).
    """

    start: str
    kick: tuple[int, float] | None
    deflated: int
    solution: Solution
    new: bool
    nearest: float = float("inf")


def is_known(sol: Solution, minima: Sequence[Solution], e_tol: float = E_TOL) -> bool:
    """Whether a minimum duplicates one of ``minima`` (``core.distance.same_branch``: same N, E
    within e_tol, the same state modulo shift and reversal).

    Parameters
    ----------
    sol : Solution
        A certified minimum.
    minima : sequence of Solution
        Those known.
    e_tol : float
        Relative energy tolerance of the pre-filter.

    Returns
    -------
    bool
    """
    E, N = sol.E, sol.info.get("N")
    return any(same_branch(N, E, sol.x, m.info.get("N"), m.E, m.x, e_tol) for m in minima)


def deflated_search(
    p: Params,
    starts: Sequence[str | np.ndarray],
    tol: float = 1e-8,
    max_solves: int = 64,
) -> list[Found]:
    """Solve from every start with every converged state found so far deflated.

    A start that is no known state is solved once; one that is a known state (after its
    first solve, e.g. the circle seed) is solved once per kick of ``kicks_for``.  Every new
    certified minimum is appended to the starts.  Converged saddles are deflated too (they
    are roots of the KKT residual), but only minima are starts and results.

    Parameters
    ----------
    p : Params
        The point.
    starts : sequence of str or ndarray
        Seed names or coefficient vectors.
    tol : float
        KKT tolerance.
    max_solves : int
        Solves in all at most.

    Returns
    -------
    list of Found
        Every solve in order; ``[f.solution for f in out if f.new]`` are the distinct minima.
    """
    nc = p.n_coef
    queue: list[tuple[str, str | np.ndarray]] = [(s if isinstance(s, str) else "warm", s) for s in starts]
    roots: list[np.ndarray] = []
    minima: list[Solution] = []
    out: list[Found] = []

    def on_root(x: np.ndarray) -> np.ndarray | None:
        near = [(distance(x, r, nc), k) for k, r in enumerate(roots)]
        d, k = min(near, default=(np.inf, -1))
        return roots[k] if d < KICK_RADIUS else None

    i = 0
    while i < len(queue) and len(out) < max_solves:
        label, start = queue[i]
        i += 1
        x0 = start_vector(p, start)
        root = on_root(x0)
        tries: list[tuple[int, float] | None] = list(kicks_for(root, nc)) if root is not None else [None]
        j = 0
        while j < len(tries) and len(out) < max_solves:
            kick = tries[j]
            j += 1
            sol = solve(p, x0, tol=tol, deflate=tuple(roots), kick=kick)
            conv = sol.result.success
            nearest = min((distance(sol.x, m.x, nc) for m in minima), default=float("inf"))
            new = bool(conv and sol.stable and not is_known(sol, minima))
            out.append(Found(label, kick, len(roots), sol, new, nearest))
            if conv and on_root(sol.x) is None:
                roots.append(np.array(sol.x))
            if kick is None and root is None and (r := on_root(x0)) is not None:
                # the start was itself a state (a seed that is a minimum, like the uniform
                # circle): kick it off here rather than queue it again as a branch
                root = r
                tries += list(kicks_for(r, nc))
                if new:
                    minima.append(sol)
                continue
            if new:
                minima.append(sol)
                queue.append((f"branch {len(minima) - 1}", np.array(sol.x)))
    return out
