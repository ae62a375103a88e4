"""Every minimum one point yields to deflation: from every start, solve again and again with
all the stationary points found so far deflated, until no start gives a new minimum.

Each solve is an ordinary ``core.solve.solve`` (certificate, saddle escape, classification)
with ``deflate=`` the states found so far; every certified minimum found becomes a start as
well.  Two minima are one branch when N agrees and |ΔE| ≤ e_tol·max(1, |E|), the census's
duplicate test (``sweep.grid.SweepSettings.e_tol``); their distance modulo symmetry
(``core.distance``) is reported with them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .params import Params
from .solve import Solution, solve

E_TOL = 1e-5  # the census's duplicate test (SweepSettings.e_tol)


@dataclass
class Found:
    """One solve of ``deflated_search``.

    Attributes
    ----------
    start : str
        The seed name, or "branch <k>" for a start from the k-th minimum found.
    round : int
        How many solves that start had before this one (0: undeflated unless roots known).
    deflated : int
        How many states were deflated.
    solution : Solution
        The outcome.
    new : bool
        A certified minimum not found before.
    """

    start: str
    round: int
    deflated: int
    solution: Solution
    new: bool


def is_known(sol: Solution, minima: Sequence[Solution], e_tol: float = E_TOL) -> bool:
    """Whether a minimum duplicates one of ``minima`` (same N, |ΔE| ≤ e_tol·max(1, |E|)).

    Parameters
    ----------
    sol : Solution
        A certified minimum.
    minima : sequence of Solution
        Those known.
    e_tol : float
        Relative energy tolerance.

    Returns
    -------
    bool
    """
    E, N = sol.E, sol.info.get("N")
    return any(m.info.get("N") == N and abs(m.E - E) <= e_tol * max(1.0, abs(E)) for m in minima)


def deflated_search(
    p: Params,
    starts: Sequence[str | np.ndarray],
    tol: float = 1e-8,
    max_rounds: int = 8,
    max_solves: int = 64,
) -> list[Found]:
    """Solve from every start, repeatedly, with every stationary point found so far deflated.

    A start is retried while it gives a new certified minimum (at most ``max_rounds``
    times); every new minimum is appended to the starts.  Converged saddles are deflated
    too (they are roots of the KKT residual), but only minima are starts and results.

    Parameters
    ----------
    p : Params
        The point.
    starts : sequence of str or ndarray
        Seed names or coefficient vectors.
    tol : float
        KKT tolerance.
    max_rounds : int
        Solves per start at most.
    max_solves : int
        Solves in all at most.

    Returns
    -------
    list of Found
        Every solve in order; ``[f.solution for f in out if f.new]`` are the distinct minima.
    """
    queue: list[tuple[str, str | np.ndarray]] = [(s if isinstance(s, str) else "warm", s) for s in starts]
    roots: list[np.ndarray] = []
    minima: list[Solution] = []
    out: list[Found] = []
    i = 0
    while i < len(queue) and len(out) < max_solves:
        label, start = queue[i]
        i += 1
        for rnd in range(max_rounds):
            if len(out) >= max_solves:
                break
            sol = solve(p, start, tol=tol, deflate=tuple(roots))
            conv = sol.result.success
            new = bool(conv and sol.stable and not is_known(sol, minima))
            out.append(Found(label, rnd, len(roots), sol, new))
            if conv:
                roots.append(np.array(sol.x))
            if not new:
                break
            minima.append(sol)
            queue.append((f"branch {len(minima) - 1}", np.array(sol.x)))
    return out
