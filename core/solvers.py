"""The solver registry: name → ``SolverDef``.

A solver is a function ``run(prob, x0, tol) -> Result`` that minimises E on g = 0 from x0
(projecting it first) and reports a ``Result`` whose status comes from ``Result.finish``.
Each implementation registers itself once, next to its code (``newton.py``: newton;
``reference.py``: the SciPy references); ``solve``, the sweep settings and the CLI's
``--solver`` choices read the names and descriptions from ``SOLVERS``.  A new solver is one
``register(SolverDef(...))`` beside its implementation (a new module is imported once by
``core/solve.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .problem import Problem
from .result import Result

SolverRun = Callable[[Problem, np.ndarray, float], Result]


@dataclass(frozen=True)
class SolverDef:
    """One named minimiser.

    Parameters
    ----------
    name : str
        The name used by ``solve``, grid files and ``--solver``.
    description : str
        One line for ``--help``.
    run : callable
        ``run(prob, x0, tol)`` → ``Result``: minimise E subject to g = 0 from x0 until the
        KKT residual is ≤ tol.
    reference : bool
        True for the reference solvers kept to check and benchmark the default.
    unpinned : callable, optional
        The same solver without a phase condition on the σ-shift, testing the full KKT
        residual (shift component included): used where the discrete problem breaks the shift
        symmetry (``core.symmetry``).  None: ``run`` already treats the shift as any other
        direction.
    """

    name: str
    description: str
    run: SolverRun
    reference: bool = False
    unpinned: SolverRun | None = None

    def runner(self, pin_shift: bool = True) -> SolverRun:
        """The run function for a pinned (default) or unpinned σ-shift.

        Parameters
        ----------
        pin_shift : bool
            False where the discrete problem is not shift symmetric.

        Returns
        -------
        callable
            ``run(prob, x0, tol) -> Result``.
        """
        return self.run if pin_shift or self.unpinned is None else self.unpinned


SOLVER_REGISTRY: dict[str, SolverDef] = {}


def register(d: SolverDef) -> SolverDef:
    """Add a solver to the registry (names are unique).

    Parameters
    ----------
    d : SolverDef
        The definition.

    Returns
    -------
    SolverDef
        ``d`` itself.
    """
    if d.name in SOLVER_REGISTRY:
        raise ValueError(f"solver {d.name!r} is already registered")
    SOLVER_REGISTRY[d.name] = d
    return d


def get_solver(name: str) -> SolverDef:
    """The definition of a registered solver.

    Parameters
    ----------
    name : str
        Solver name.

    Returns
    -------
    SolverDef

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones).
    """
    try:
        return SOLVER_REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown solver {name!r}; choose from {', '.join(SOLVER_REGISTRY)}") from None


def solver_help() -> str:
    """'name = description; ...' for every registered solver (the ``--solver`` help text).

    Returns
    -------
    str
    """
    return "; ".join(f"{d.name} = {d.description}" for d in SOLVER_REGISTRY.values())
