"""One parameter point, one start: minimise, certify, escape saddles, classify.

``solve(p, start)`` is the single entry point the CLI and the sweep use.  A start is a
seed name or a coefficient vector (a warm start, made constraint-compliant first).  If the
solver converges to a saddle — cosine seeds keep every iterate mirror-symmetric and so can
converge to symmetric saddles — the state is pushed along the negative-curvature direction
(both signs tried) and re-minimised, up to ``max_escapes`` times.  A saddle is never
reported as a minimum: ``stable`` is the certificate's verdict on the returned state.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import geometry
from . import reference as _reference  # noqa: F401  (registers the SciPy reference solvers)
from .deflation import deflated_newton
from .newton import project
from .params import Params
from .problem import Problem
from .result import Result, Status
from .seeds import comply, seed
from .solvers import SOLVER_REGISTRY, get_solver
from .stability import certificate

# A small push: large enough to leave the saddles neighbourhood, small enough that the
# re-minimisation lands in the nearest minimum rather than jumping branches.
ESCAPE_DC = 0.005

SOLVERS = tuple(SOLVER_REGISTRY)  # newton, trust-constr, trust-constr-bfgs, slsqp (registration order)


@dataclass
class Solution:
    """A minimisation outcome with its certificate and classification."""

    params: Params
    result: Result
    stable: bool
    min_eig: float
    escapes: int
    info: dict  # classify(): N, morphology, self_intersect, tail_ratio, under_resolved, ...
    wall_s: float
    solver: str

    @property
    def x(self) -> np.ndarray:
        """The final state."""
        return self.result.x

    @property
    def status(self) -> Status:
        """The minimisation outcome (a str enum)."""
        return self.result.status

    @property
    def E(self) -> float:
        """The final energy (NaN if there is none)."""
        return self.result.energies.get("E", float("nan"))

    def summary(self) -> dict:
        """One flat row: N, morphology, E and its parts, certificate, residuals, work, status (plain str).

        Returns
        -------
        dict
        """
        r = self.result
        e = r.energies
        return {
            "N": self.info.get("N", -1),
            "morphology": self.info.get("morphology", ""),
            "E": e.get("E", np.nan),
            "E_bend": e.get("E_bend", np.nan),
            "E_well": e.get("E_well", np.nan),
            "E_interface": e.get("E_interface", np.nan),
            "E_metric": e.get("E_metric", np.nan),
            "stable": bool(self.stable),
            "min_eig": float(self.min_eig),
            "kkt": float(r.kkt),
            "max_residual": float(r.max_residual),
            "iterations": int(r.nit),
            "wall_s": float(self.wall_s),
            "status": str(r.status),
        }


def minimise(
    p: Params,
    x0: np.ndarray,
    solver: str = "newton",
    tol: float = 1e-8,
    prob: Problem | None = None,
    deflate: Sequence[np.ndarray] = (),
) -> Result:
    """One run of a registered solver (no certificate, no saddle escape).

    Parameters
    ----------
    p : Params
        Model parameters.
    x0 : ndarray
        Start (projected onto g = 0 by the solver).
    solver : str
        A name in ``SOLVERS``.
    tol : float
        KKT tolerance.
    prob : Problem, optional
        Reuse this problem (and its evaluation counters).
    deflate : sequence of ndarray
        Known solutions to deflate (``core.deflation``; solver newton only).

    Returns
    -------
    Result
    """
    prob = prob or Problem(p)
    if len(deflate):
        return deflated_newton(prob, x0, tol, deflate)
    return get_solver(solver).run(prob, x0, tol)


def start_vector(p: Params, start: str | np.ndarray) -> np.ndarray:
    """The coefficient vector of a start: a seed name, or a warm start made compliant.

    Parameters
    ----------
    p : Params
        Model parameters.
    start : str or ndarray
        A name in ``SEED_NAMES`` or a coefficient vector (any N_mode).

    Returns
    -------
    ndarray
    """
    if isinstance(start, str):
        return seed(start, p)
    return comply(np.asarray(start, float), p)


def solve(
    p: Params,
    start: str | np.ndarray = "circle",
    solver: str = "newton",
    tol: float = 1e-8,
    max_escapes: int = 4,
    certify: bool = True,
    deflate: Sequence[np.ndarray] = (),
) -> Solution:
    """Minimise, certify, escape saddles and classify at one parameter point.

    Parameters
    ----------
    p : Params
        Model parameters and resolution.
    start : str or ndarray
        A seed name (``SEED_NAMES``) or a warm-start coefficient vector.
    solver : str
        A name in ``SOLVERS``.
    tol : float
        KKT tolerance.
    max_escapes : int
        At most this many pushes off a certified saddle.
    certify : bool
        Compute the stability certificate (and escape saddles); False leaves ``stable`` False.
    deflate : sequence of ndarray
        Known solutions to deflate in every minimisation of this solve, escapes included
        (Farrell et al. 2015, ``core.deflation``; solver newton only).  What it returns is
        certified and classified like any other solve.

    Returns
    -------
    Solution
    """
    get_solver(solver)  # unknown names fail before any work
    if len(deflate) and solver != "newton":
        raise ValueError(f"deflation needs the newton solver, not {solver!r}")
    t0 = time.perf_counter()
    prob = Problem(p)
    x0 = start_vector(p, start)
    res = minimise(p, x0, solver, tol, prob, deflate)
    escapes = 0
    stable, min_eig = False, float("nan")
    while res.success and certify:
        cert = certificate(prob, res.x, res.lam)
        stable, min_eig = cert.stable, cert.min_eig
        if stable or escapes >= max_escapes:
            break
        escapes += 1
        pushed = _escape(prob, res, cert.direction, solver, tol, deflate)
        if pushed is None:  # neither side leads lower: the saddle is what this start gives
            break
        res = pushed
    info = geometry.classify(res.x, p) if np.all(np.isfinite(res.x)) else {"N": -1, "morphology": "failed"}
    if not res.success:
        stable = False
    # a result total count covers all escapes: take them from the shared problem counters
    res.nfev, res.njev, res.nhev = prob.nfev, prob.njev, prob.nhev
    return Solution(p, res, stable, min_eig, escapes, info, time.perf_counter() - t0, solver)


def _escape(
    prob: Problem, res: Result, d: np.ndarray, solver: str, tol: float, deflate: Sequence[np.ndarray] = ()
) -> Result | None:
    """Re-minimise from res.x pushed along ±d (scaled to a c-change of ESCAPE_DC on the grid)."""
    o = prob.o
    dc = np.max(np.abs(o.B @ d[2 * o.nc :]))
    s = ESCAPE_DC / max(dc, 1e-3)
    best = None
    for sign in (1.0, -1.0):
        xt, ok = project(prob, res.x + sign * s * d)
        if not ok or prob.min_h(xt) <= 0:
            continue
        r = minimise(prob.p, xt, solver, tol, prob, deflate)
        # of the two sides keep the nearest minimum (smallest energy drop): the saddle's own
        # neighbourhood, not the deepest basin somewhere else (the sweep finds those anyway)
        if (
            r.success
            and r.energies["E"] < res.energies["E"] - 1e-12 * abs(res.energies["E"])
            and (best is None or r.energies["E"] > best.energies["E"])
        ):
            best = r
    return best
