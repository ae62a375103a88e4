"""The structured outcome of one minimisation (after SciPy's OptimizeResult).

``status`` is a ``Status`` (converged, max_iter, line_search_failed, singular, infeasible, nan,
h_nonpositive, h_collapse, solver_error, not_converged, error, duplicate; ``STATUS_MESSAGES`` says what
each means).  A failure is an outcome, not an exception: the sweep records it and moves on.
``FlowStop`` lists the reasons a gradient flow ends.  Both are ``StrEnum``: a member *is* its
string (``==``, ``str()``, f-strings, JSON and Parquet all see the plain value).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TypedDict

import numpy as np

from .energy import energy_parts
from .problem import Problem


class Status(StrEnum):
    """Outcome of one minimisation (the ``status`` column of a results store)."""

    CONVERGED = "converged"
    MAX_ITER = "max_iter"
    LINE_SEARCH_FAILED = "line_search_failed"
    SINGULAR = "singular"
    INFEASIBLE = "infeasible"
    NAN = "nan"
    H_NONPOSITIVE = "h_nonpositive"
    H_COLLAPSE = "h_collapse"
    SOLVER_ERROR = "solver_error"
    NOT_CONVERGED = "not_converged"
    ERROR = "error"
    DUPLICATE = "duplicate"


STATUS_MESSAGES: dict[Status, str] = {
    Status.CONVERGED: "KKT residual and constraint residuals below tolerance",
    Status.MAX_ITER: "the iteration limit was reached before convergence",
    Status.LINE_SEARCH_FAILED: "no decrease of E along the Newton direction",
    Status.SINGULAR: "the inertia correction could not make the Newton matrix positive definite",
    Status.INFEASIBLE: "the start could not be projected onto the constraints with h > 0",
    Status.NAN: "non-finite energy or state",
    Status.H_NONPOSITIVE: "h <= 0 somewhere on the grid (E is unbounded below there)",
    Status.H_COLLAPSE: "h fell below 1e-3: the filament pinches",
    Status.SOLVER_ERROR: "the SciPy solver stopped with an error",
    Status.NOT_CONVERGED: "a SciPy reference solver stopped above 10·tol (KKT) or 1e-8 (residual)",
    Status.ERROR: "an exception, recorded by the sweep",
    Status.DUPLICATE: "stopped early: the iterate came within tolerance of a known branch (modulo shift and reversal)",
}


class FlowStop(StrEnum):
    """Why a gradient flow (``run_flow``) ended."""

    T_END = "t_end"
    STATIONARY = "stationary"
    MAX_STEPS = "max_steps"
    STEP_UNDERFLOW = "step_underflow"
    STALLED = "stalled"
    NEWTON_FAILED = "newton_failed"
    ENERGY_RISE = "energy_rise"
    H_NONPOSITIVE = "h_nonpositive"


FLOW_STOP_MESSAGES: dict[FlowStop, str] = {
    FlowStop.T_END: "reached t_end",
    FlowStop.STATIONARY: "|dE/dt| and the RMS velocity fell below the stationarity thresholds",
    FlowStop.MAX_STEPS: "max_steps accepted steps",
    FlowStop.STEP_UNDERFLOW: "the adaptive step fell below 1e-14·max(1, t)",
    FlowStop.STALLED: "too many rejected attempts in a row",
    FlowStop.NEWTON_FAILED: "a fixed step's Newton iteration failed",
    FlowStop.ENERGY_RISE: "a fixed step raised E beyond round-off",
    FlowStop.H_NONPOSITIVE: "a fixed step made h <= 0 on the grid",
}

OK_STATUSES = (Status.CONVERGED,)


class Info(TypedDict, total=False):
    """What ``core.solve.solve`` learns about a final state beside the minimisation itself
    (``Solution.info``): the classification (``core.geometry.classify``), the certificate's
    flags and the discretisation error.  A key is missing where it was not computed (a duplicate
    stopped early has only N, morphology and E_error)."""

    N: int | None  # interface count (None: not classified; -1: a non-finite state)
    morphology: str | None  # named by N alone
    self_intersect: bool
    tail_ratio: float  # coefficient-tail ratio
    under_resolved: bool  # tail_ratio > geometry.TAIL_TOL
    c_min: float
    c_max: float
    h_min: float
    shift_asymmetry: float  # the certificate's measure of the broken σ-shift symmetry
    aliased: bool  # below the 3/2 rule, or the shift symmetry measurably broken
    marginal: bool  # stable, with a negative eigenvalue within the tolerance
    eig_tol: float  # the certificate's eigenvalue tolerance
    shift_kept: bool  # the certificate kept the shift direction
    E_error: float  # relative discretisation error of E (NaN: not estimated)
    E_error_nmode: int  # the finer N_mode it was estimated at


@dataclass
class Result:
    """Outcome of one minimisation with diagnostics evaluated independently of the solver.

    Parameters
    ----------
    x : ndarray
        Final state [ĥ, κ̂, ĉ].
    status : Status
        Outcome; ``success`` iff converged.
    message : str
        Human-readable detail.
    nit, nfev, njev, nhev : int
        Iterations and evaluation counts (energy, Jacobian, Hessian).
    kkt, max_residual, residuals, lam, wall_s, energies, min_h, kkt_shift
        Diagnostics at x (see the field comments).
    """

    x: np.ndarray
    status: Status
    message: str
    nit: int
    nfev: int
    njev: int
    nhev: int
    kkt: float  # ‖P(∇E − Jᵀλ)‖∞ at x, P removing the σ-shift direction (Problem.kkt)
    max_residual: float  # ‖g(x)‖∞
    residuals: np.ndarray  # g(x)
    lam: np.ndarray  # least-squares multipliers at x
    wall_s: float
    energies: dict = field(default_factory=dict)  # E and its four parts
    min_h: float = float("nan")
    kkt_shift: float = float("nan")  # |(∇E − Jᵀλ)·t̂|: the aliasing pinning force along the shift

    @property
    def success(self) -> bool:
        """True iff the status is converged."""
        return self.status in OK_STATUSES

    @classmethod
    def finish(
        cls,
        x: np.ndarray,
        status: Status | str,
        message: str,
        nit: int,
        prob: Problem,
        t0: float,
        evals: tuple | None = None,
    ) -> Result:
        """Evaluate the final diagnostics independently of the solver's own bookkeeping.

        A non-finite state is 'nan' and h ≤ 0 on the grid is 'h_nonpositive', whatever the
        solver claimed.

        Parameters
        ----------
        x : ndarray
            Final state.
        status : Status or str
            The solver's verdict (a valid ``Status`` value).
        message : str
            Its detail.
        nit : int
            Iterations.
        prob : Problem
            The problem (its evaluation counters are reported).
        t0 : float
            ``time.perf_counter()`` at the start (for ``wall_s``).
        evals : tuple, optional
            (E, grad, g, lam, kkt, kkt_shift), exactly as Problem computed them at this x:
            skips re-evaluating them (the Newton loop's converged iterate).

        Returns
        -------
        Result
        """
        status = Status(status)
        x = np.asarray(x, float)
        with np.errstate(all="ignore"):
            if evals is not None:
                E, grad, g, lam, kkt, kkt_shift = evals
            else:
                E, grad = prob.energy_grad(x)
                g = prob.constraints(x)
                J = prob.jacobian(x)
                if np.all(np.isfinite(J)) and np.all(np.isfinite(grad)) and np.all(np.isfinite(x)):
                    lam, kkt, kkt_shift = prob.kkt(x, grad, J)
                else:
                    lam, kkt, kkt_shift = np.full(prob.m, np.nan), np.nan, np.nan
            parts = energy_parts(x, prob.p)
        mh = prob.min_h(x)
        if not (np.isfinite(E) and np.all(np.isfinite(x))):
            status, message = Status.NAN, "non-finite energy or state"
        elif mh <= 0:
            status, message = Status.H_NONPOSITIVE, f"min h = {mh:.3g} <= 0 on the grid"
        c = prob.counts()
        return cls(
            x,
            status,
            message,
            nit,
            c["nfev"],
            c["njev"],
            c["nhev"],
            kkt,
            float(np.max(np.abs(g))),
            g,
            lam,
            time.perf_counter() - t0,
            parts,
            mh,
            kkt_shift,
        )

    @classmethod
    def failed(cls, x: np.ndarray, status: Status, message: str, prob: Problem, t0: float) -> Result:
        """A failure before any iteration: diagnostics at x, ``status`` kept as given.

        Parameters
        ----------
        x : ndarray
            The state the failure left.
        status : Status
            The failure.
        message : str
            Its detail.
        prob : Problem
            The problem.
        t0 : float
            ``time.perf_counter()`` at the start.

        Returns
        -------
        Result
        """
        r = cls.finish(x, status, message, 0, prob, t0)
        r.status, r.message = Status(status), message
        return r
