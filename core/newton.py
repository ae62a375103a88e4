"""The fast default solver: a feasible-path Newton SQP with the exact Lagrangian Hessian.

Each iteration, at a feasible x (g(x) = 0 to round-off):

    λ   = argmin ‖∇E − Jᵀλ‖                       (least-squares multipliers)
    K   = ∇²L + ρ JᵀJ + δ I                       (augmented Hessian; Cholesky succeeds
                                                   iff the reduced Hessian + δ is SPD for
                                                   ρ large enough — inertia correction:
                                                   δ = 0 first, else grown ×4 until it does)
    [K  Jᵀ][p]   [−∇E]
    [J  0 ][ν] = [−g ]                            (ρJᵀJ does not change p when Jp = −g)

with one more row in J for the step only: tᵀp = 0, t the σ-shift generator (the shift is an
exact zero mode of E and g; pinning the phase of the step keeps K well conditioned),
then a fraction-to-boundary cap keeps h ≥ 0.5·h on the grid (E is unbounded below once
h < 0), a step cap keeps |Δc| ≤ 0.3 on the grid (a trust radius: near a saddle the
regularised step can be huge along the negative-curvature direction), and a backtracking
Armijo search on E along x + t p, each trial point projected
back onto g = 0 by min-norm Gauss–Newton (chord) steps x ← x − Jᵀ(JJᵀ)⁻¹g(x).  Because
every iterate is feasible, E itself is the merit function and the constraint residuals at
the end are at round-off.

Convergence: ‖P(∇E − Jᵀλ)‖∞ ≤ tol (P removes the σ-shift component, see Problem.kkt)
and ‖g‖∞ ≤ ctol.  Near a solution the steps are pure
Newton steps (t = 1, δ → δ_min) and convergence is quadratic.

The iteration is written once, in ``core.sqp`` (its constants: ``sqp.SQPConstants``; its
outcome: ``sqp.IterationOutcome``), and runs compiled (``Problem.sqp_iteration``) or as the same
code over this module's NumPy bindings (``python_iteration``).  This module holds the solve
around it — the projected start, early stops, the deflation's exit test, statuses — and the
projection onto g = 0.
"""

from __future__ import annotations

import time
from functools import partial
from typing import Protocol

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs

from . import sqp as _sqp
from .problem import Problem
from .result import Result, Status
from .solvers import SolverDef, register
from .stability import shift_generator

# the iteration's constants are the fields of one record, sqp.SQPConstants (sqp.CONSTANTS)
_NO_FACTOR = np.empty((0, 0))  # newton_sqp's chord state before any factorisation


def _outcome(code: int, kkt_test: float, tol_eff: float, hmin: float = float("nan")) -> tuple[Status, str]:
    """The status and message of an iteration that ends the solve: ``code`` one of
    ``sqp.CONVERGED, NAN, SINGULAR, COLLAPSE, NO_DECREASE`` (hmin for COLLAPSE)."""
    if code == _sqp.CONVERGED:
        return Status.CONVERGED, f"KKT residual {kkt_test:.2e} <= {tol_eff:.3g}"
    if code == _sqp.NAN:
        return Status.NAN, "energy or gradient is not finite"
    if code == _sqp.SINGULAR:
        return Status.SINGULAR, "inertia correction failed"
    if code == _sqp.COLLAPSE:
        return Status.H_COLLAPSE, f"min h = {hmin:.2e} < {_sqp.CONSTANTS.h_collapse:g}: the filament pinches"
    # never "converged" above tol: a stall is a recorded failure (it did not occur in the 3738
    # solves of the paper's (α, C) census)
    return Status.LINE_SEARCH_FAILED, f"no decrease along the Newton direction (KKT {kkt_test:.2e} > {tol_eff:.3g})"


def kkt_tol(tol: float, hscale: float | None, x: np.ndarray) -> float:
    """The KKT stopping tolerance relative to the problem's scale (``sqp.SQPConstants.kkt_ulps``).

    Parameters
    ----------
    tol : float
        The requested (absolute) tolerance.
    hscale : float or None
        max|diag ∇²L| at (or near) x; None gives tol.
    x : ndarray
        The state.

    Returns
    -------
    float
        max(tol, kkt_ulps · ulp · hscale · max(1, ‖x‖∞)).
    """
    if hscale is None or not np.isfinite(hscale):
        return tol
    ulps = _sqp.CONSTANTS.kkt_ulps * _sqp.EPS
    return max(tol, ulps * hscale * max(1.0, float(np.max(np.abs(x)))))


def project(prob: Problem, x: np.ndarray, J: np.ndarray | None = None, max_iter: int = 30) -> tuple[np.ndarray, bool]:
    """Move x onto g(x) = 0 by min-norm Gauss–Newton steps x ← x − Jᵀ(JJᵀ)⁻¹g(x).

    With J given it is reused (chord iteration, cheap for the small corrections of a line
    search); otherwise, and whenever the chord stalls, J is re-evaluated.

    Parameters
    ----------
    prob : Problem
        The problem.
    x : ndarray
        State.
    J : ndarray, optional
        A Jacobian to reuse.
    max_iter : int
        Step limit.

    Returns
    -------
    x : ndarray
        The projected state.
    ok : bool
        ‖g‖∞ ≤ ctol (``sqp.SQPConstants``) reached with h > 0.
    """
    x, _, ok = _project(prob, x, J, max_iter)
    return x, ok


def _pinv_t(J: np.ndarray) -> np.ndarray:
    """Jᵀ(JJᵀ)⁻¹, the min-norm chord operator of ``_project`` for the Jacobian J."""
    return np.linalg.solve(J @ J.T, J).T


def _project(
    prob: Problem,
    x: np.ndarray,
    J: np.ndarray | None,
    max_iter: int = 30,
    Jp: np.ndarray | None = None,
    ctol: float | None = None,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """project(), also returning g at the returned x (the solver's next iterate needs it);
    ``Jp`` = ``_pinv_t(J)`` for the given J, so every line-search trial need not rebuild it;
    ``ctol`` the target (``sqp.CONSTANTS.ctol`` by default).  With the compiled kernels
    (``Problem.chord_project``) the same steps run in one call."""
    if ctol is None:
        ctol = _sqp.CONSTANTS.ctol
    x = np.array(x, dtype=float)
    done = prob.chord_project(x, J, Jp, max_iter, ctol)
    if done is not None:
        return done
    g = prob.constraints(x)
    norm = np.max(np.abs(g))
    fresh = J is None
    built = Jp is not None  # Jp = Jᵀ(JJᵀ)⁻¹ for the current J
    for _ in range(max_iter):
        if not np.isfinite(norm):
            return x, g, False
        if norm <= ctol:
            return x, g, True
        if J is None:
            J = prob.jacobian(x)
            built = False
        if not built or Jp is None:
            Jp, built = _pinv_t(J), True  # Jᵀ(JJᵀ)⁻¹, reused by every chord step with this J
        dx = Jp @ g
        t = 1.0
        while True:
            xt = x - t * dx
            gt = prob.constraints(xt)
            nt = np.max(np.abs(gt))
            if np.isfinite(nt) and nt < norm and prob.min_h(xt) > 0:
                break
            t *= 0.5
            if t < 1e-4:
                break
        if t < 1e-4 or nt > 0.5 * norm:  # poor progress: refresh the Jacobian
            if fresh and t < 1e-4:
                return x, g, False
            J, fresh = None, True
            if t < 1e-4:
                continue
        x, g, norm = xt, gt, nt
    return x, g, bool(norm <= ctol)


class StepHook(Protocol):
    """A deflation of the Newton iteration (``core.deflation.Deflation`` implements it)."""

    def log_m(self, x: np.ndarray) -> float:
        """log M(x) of the deflation operator M multiplying the KKT residual."""
        ...

    def factor(self, x: np.ndarray, p: np.ndarray) -> float:
        """τ such that τ·p is the Newton step of the deflated residual M(x)·F(x)."""
        ...

    def max_step(self, prob: Problem, x: np.ndarray, p: np.ndarray) -> float:
        """The largest step length t along the (deflated) step p the deflation allows."""
        ...

    def leave(self, x: np.ndarray) -> bool:
        """True once the accepted iterate x is out of the deflation's reach: the deflated
        iteration stops there (the caller hands over to the plain solver)."""
        ...


class EarlyStop(Protocol):
    """A test that ends the iteration early: its outcome is already known (``core.distance.NearKnown``,
    ``EnergyBelow``)."""

    def __call__(self, x: np.ndarray, E: float, pure: bool) -> str | None:
        """The reason to stop at the iterate x of energy E (status ``duplicate``), or None to go on;
        ``pure``: the step that led to x was a pure Newton step (t = 1, δ = 0)."""
        ...


class EnergyBelow:
    """Stop once E < ``floor``: the result could not be used (a saddle escape's second side,
    ``core.solve._escape``, once it is below the first side's minimum).

    E never rises along the iteration by more than the Armijo test's round-off slack,
    1e-13·|E| a step, so a run stopped at E < floor would have ended below floor too as long
    as the floor sits more than 200 such slacks under the value it guards (the caller's margin).

    Parameters
    ----------
    floor : float
        The energy below which the iteration stops.
    """

    def __init__(self, floor: float):
        self.floor = floor

    def __call__(self, x: np.ndarray, E: float, pure: bool) -> str | None:
        """The reason to stop (E below the floor), or None.

        Parameters
        ----------
        x : ndarray
            The iterate (unused).
        E : float
            Its energy.
        pure : bool
            Unused.

        Returns
        -------
        str or None
        """
        return f"E = {E:.12g} below {self.floor:.12g}" if E < self.floor else None


def _augment(
    HL: np.ndarray, J: np.ndarray, g: np.ndarray, t: np.ndarray, x: np.ndarray, pin: bool
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray, np.ndarray]:
    """The augmented system of a Newton step (``core.kernels.augment`` computes the same).

    scale = max(1, max|diag ∇²L|); with ``pin`` and t ≠ 0, Ja = [J; t·(max_j ‖J_j‖/‖t‖)] and
    ga = [g; 0] (the phase pin tᵀp = 0), else Ja = J, ga = g; ρ = 10·scale / λ_min(Ja Jaᵀ);
    K = ∇²L + ρ JaᵀJa (∇²L is overwritten).

    Returns
    -------
    tuple
        (K in reversed index order, factorised that way — an indefinite K then fails within the
        first columns, the c block, where the double well has W'' < 0, instead of after the
        whole (h, κ) part: at the Table point this cut the columns factorised by 40 %; its
        diagonal; scale; Ja; ga; R, whose rows 1.. are Ja's rows reversed and row 0 is left for
        the reversed ∇E: the right-hand sides of K⁻¹[∇E, Jaᵀ]).
    """
    scale = max(1.0, float(np.max(np.abs(np.diag(HL)))))
    Ja, ga, R = _constraint_rows(J, g, t, x, pin)
    JJ = Ja @ Ja.T
    rho = 10.0 * scale / max(float(np.min(np.linalg.eigvalsh(JJ))), 1e-12)
    HL += Ja.T @ (rho * Ja)
    Kr = HL[::-1, ::-1]
    return Kr, np.diag(Kr).copy(), scale, Ja, ga, R


def _constraint_rows(
    J: np.ndarray, g: np.ndarray, t: np.ndarray, x: np.ndarray, pin: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ja, ga, R) of ``_augment`` without K: what a chord step needs (``kernels._constraint_rows``)."""
    Ja, ga = J, g
    tn = float(np.linalg.norm(t))
    if pin and tn > 1e-8 * max(1.0, float(np.linalg.norm(x))):
        rn = float(np.max(np.linalg.norm(J, axis=1)))
        Ja = np.vstack([J, t * (rn / tn)])
        ga = np.concatenate([g, [0.0]])
    R = np.empty((Ja.shape[0] + 1, J.shape[1]))
    R[1:] = Ja[:, ::-1]
    return Ja, ga, R


def _step_bounds(prob: Problem, x: np.ndarray, p: np.ndarray, h_keep: float, dc_max: float) -> tuple[float, float]:
    """(min h on the grid, the largest step length t ≤ 1 along p) (``core.kernels.step_bounds``).

    t keeps h + t·dh ≥ h_keep·h on the grid (a fraction to the boundary h = 0) and |Δc| ≤
    dc_max on the grid: a trust radius in the state, so a step taken with a strongly
    regularised Hessian near a saddle cannot jump to another basin.
    """
    nc = prob.o.nc
    h = prob.o.B @ x[:nc]
    dh = prob.o.B @ p[:nc]
    neg = dh < 0
    tmax = min(1.0, float(np.min((1 - h_keep) * h[neg] / -dh[neg]))) if np.any(neg) else 1.0
    dcmax = float(np.max(np.abs(prob.o.B @ p[2 * nc :])))
    if dcmax > dc_max:
        tmax = min(tmax, dc_max / dcmax)
    return float(h.min()), tmax


class FirstOf:
    """Several early-stop tests asked in turn: the first that fires ends the iteration.

    Parameters
    ----------
    *stops : EarlyStop
        The tests, in the order they are asked.
    """

    def __init__(self, *stops: EarlyStop):
        self.stops = stops

    def __call__(self, x: np.ndarray, E: float, pure: bool) -> str | None:
        """The first test's reason to stop, or None when none fires.

        Parameters
        ----------
        x : ndarray
            The iterate.
        E : float
            Its energy.
        pure : bool
            The step to x was a pure Newton step.

        Returns
        -------
        str or None
        """
        for s in self.stops:
            why = s(x, E, pure)
            if why is not None:
                return why
        return None


def newton_sqp(
    prob: Problem,
    x0: np.ndarray,
    tol: float = 1e-8,
    max_iter: int = 200,
    pin_shift: bool = True,
    deflation: StepHook | None = None,
    stop: EarlyStop | None = None,
) -> Result:
    """Minimise E on g = 0 from x0 by the feasible-path Newton SQP of the module docstring.

    Parameters
    ----------
    prob : Problem
        The program (parameters, operators, evaluation counters).
    x0 : ndarray
        Start; projected onto g = 0 first.
    tol : float
        Stop when the KKT residual ≤ ``kkt_tol(tol, …)`` (tol, with a round-off floor relative
        to the Hessian scale) and ‖g‖∞ ≤ ctol (``sqp.SQPConstants``).
    max_iter : int
        Iteration limit.
    pin_shift : bool
        True: the phase condition tᵀp = 0 pins the σ-shift and the KKT test leaves the shift
        component out.  False: no pin, and the full residual is tested, shift included — for a
        discrete problem whose σ-shift symmetry is broken (``core.symmetry``) the shift is a
        real direction to converge along.
    deflation : StepHook, optional
        Deflate known solutions (``core.deflation``): the step is scaled by the hook's factor,
        its length is further limited by the hook's ``max_step`` (an h floor, a trust
        radius), the line search asks for a decrease of the deflated residual
        M(x)·‖P r(x)‖∞ instead of E, and the iteration stops (status max_iter) as soon as
        the hook's ``leave`` is true at an accepted iterate.  None (the default) is the
        plain solver, untouched by all of this.
    stop : EarlyStop, optional
        Asked after every accepted step whether to stop: a message ends the iteration with
        status ``duplicate`` (the sweep's early duplicate detection and the saddle escape's
        second side, issue 14).  Until it fires the iterates are exactly the plain solver's.

    Returns
    -------
    Result
        Status converged, max_iter, line_search_failed, singular, h_collapse, nan,
        h_nonpositive, infeasible or (with ``stop``) duplicate.
    """
    t0 = time.perf_counter()
    x, ok = project(prob, x0)
    if not ok or prob.min_h(x) <= 0:
        return Result.failed(
            x, Status.INFEASIBLE, "could not project the start onto the constraints with h > 0", prob, t0
        )
    consts = _sqp.constants()  # read at each solve (tests vary them)
    nit = 0
    E, grad = prob.energy_grad(x)
    g = prob.constraints(x)
    status, message = Status.MAX_ITER, f"no convergence in {max_iter} iterations"
    evals = None
    pure = False  # the last step was a pure Newton step (t = 1, δ = 0)
    st = _sqp.Carry(np.nan, 0.0, 0.0, _NO_FACTOR, np.nan, False)
    # the plain iteration (no deflation) runs as one compiled call when the kernels are there;
    # otherwise the same iteration's code runs over the NumPy bindings (sqp.bind)
    compiled = deflation is None and prob.sqp_compiled
    for nit in range(1, max_iter + 1):
        if stop is not None and nit > 1:
            why = stop(x, E, pure)
            if why is not None:
                status, message = Status.DUPLICATE, why
                nit -= 1
                break
        out = None
        if compiled:
            try:
                out = prob.sqp_iteration(x, E, grad, g, st, tol, pin_shift, consts)
            except np.linalg.LinAlgError:  # a singular small system: the Python binding handles it
                out = None
        if out is None:
            out = python_iteration(prob, deflation, deflation is not None, x, E, grad, g, st, tol, pin_shift, consts)
            prob.nchol += int(out.counts[4])  # the Problem counted the evaluations itself
        kkt_test = out.kkt if pin_shift else max(out.kkt, out.kkt_shift)  # the shift kept when unpinned
        if out.code == _sqp.STEP:
            x, E, grad, g = out.x, float(out.E), out.grad, out.g
            pure = out.step == 1.0 and out.last_delta == 0.0
            st = _sqp.Carry(out.scale, out.delta, out.last_delta, out.factor, kkt_test, pure)
            if deflation is not None and deflation.leave(x):
                status, message = Status.MAX_ITER, f"left the deflation region after {nit} iterations"
                break
            continue
        status, message = _outcome(out.code, kkt_test, out.tol, out.step)
        if out.code == _sqp.CONVERGED:
            nit -= 1
            # E, ∇E, g, J and λ at this x are final: Result.finish need not recompute them
            evals = (E, grad, g, out.lam, out.kkt, out.kkt_shift)
        break
    return Result.finish(x, status, message, nit, prob, t0, evals)


# -- the NumPy bindings of sqp.iteration: its names over a Problem (kernels or not) -----------
def _np_augment(prob, H, J, g, t, x, pin):
    return prob.augment(H, J, g, t, x, pin) or _augment(H, J, g, t, x, pin)


def _np_cholesky(K, Kr, diag, d, ints):
    """K ← the Cholesky factor of Kr + δI in K's upper triangle (its Fortran view, lower), as the
    compiled binding leaves it; LAPACK's info."""
    n = K.shape[0]
    np.copyto(K, Kr)  # (again after a failed, partial factorisation)
    K.flat[:: n + 1] = diag + d  # K + δI without an identity temporary
    # LAPACK directly (no cho_factor wrapper or copies): K.T is Fortran-ordered, so it is
    # factorised in place (its lower triangle = K's upper; K is symmetric to round-off)
    c, info = dpotrf(K.T, lower=1, clean=0, overwrite_a=1)
    if info == 0 and not np.shares_memory(c, K):
        K.T[...] = c
    return info


def _np_cholesky_solve(K, R, ints):
    UV = dpotrs(K.T, R.T, lower=1)[0][::-1]  # K⁻¹[∇E, Jaᵀ] (R: their rows, reversed)
    return UV[:, 0], UV[:, 1:]


def _np_step_bounds(prob, x, p, h_keep, dc_max):
    return prob.step_bounds(x, p, h_keep, dc_max) or _step_bounds(prob, x, p, h_keep, dc_max)


def _np_project(prob, x, J, Jp, ctol):
    nc, nj = prob.ncev, prob.njev
    xt, gc, ok = _project(prob, x, J, Jp=Jp, ctol=ctol)
    return xt, gc, ok, prob.ncev - nc, prob.njev - nj


# each name looks its function up at call time (tests replace them to watch the iteration)
python_iteration = _sqp.bind(
    jacobian=lambda prob, x: prob.jacobian(x),
    shift_generator=lambda prob, x: shift_generator(x, prob),
    kkt=lambda prob, x, grad, J, t: prob.kkt(x, grad, J, t),
    hessian=lambda prob, x, lam: prob.lagrangian_hess(x, lam),
    augment=lambda *a: _np_augment(*a),
    constraint_rows=lambda J, g, t, x, pin: _constraint_rows(J, g, t, x, pin),
    cholesky=lambda *a: _np_cholesky(*a),
    lead_bound=getattr(_sqp.lead_bound, "py_func", _sqp.lead_bound),
    cholesky_solve=lambda *a: _np_cholesky_solve(*a),
    pinv_t=lambda J: _pinv_t(J),
    step_bounds=lambda *a: _np_step_bounds(*a),
    project=lambda *a: _np_project(*a),
    min_h=lambda prob, x: prob.min_h(x),
    energy_grad=lambda prob, x: prob.energy_grad(x),
    deflation_factor=lambda dfl, x, p: dfl.factor(x, p),
    deflation_log_m=lambda dfl, x: dfl.log_m(x),
    deflation_max_step=lambda dfl, prob, x, p: dfl.max_step(prob, x, p),
    deflated_merit=lambda dfl, prob, x, grad: _deflated_merit(prob, dfl, x, grad),
)


def _deflated_merit(prob: Problem, deflation: StepHook, x: np.ndarray, grad: np.ndarray) -> float:
    """log(M(x)·‖P r(x)‖∞): the line-search merit of a deflated iteration."""
    kkt = prob.kkt(x, grad, prob.jacobian(x))[1]
    if not np.isfinite(kkt):
        return float("inf")
    return deflation.log_m(x) + float(np.log(max(kkt, 1e-300)))


register(SolverDef("newton", "fast Newton SQP (default)", newton_sqp, unpinned=partial(newton_sqp, pin_shift=False)))
