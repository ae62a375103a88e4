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
"""

from __future__ import annotations

import time
from functools import partial
from typing import Protocol

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs

from . import kernels as _k
from .problem import Problem
from .result import Result, Status
from .solvers import SolverDef, register
from .stability import shift_generator

# largest change of c on the grid in one step (c lives in [0, 1]); 0.1 cost 15 % more
# iterations from seeds, with the same minima
DC_MAX = 0.3
DELTA_DECAY, DELTA_GROW = 16.0, 4.0  # inertia-correction restart and growth factors
SKIP_ZERO, ZERO_RETRY = True, 1e-5
H_KEEP = 0.5  # a step may at most halve h at any grid point (fraction to the boundary h = 0)
# h this small somewhere means the iteration is pinching the filament (κ ~ 1/h, Hessian
# ~ 1/h³): a recorded failure, not something to iterate on; physical minima at β = 20 have
# h within a factor ~3 of 1
H_COLLAPSE = 1e-3
CTOL = 1e-11  # constraint residual target: the g_j are O(1) sums of Nx terms, so 1e-11 is ~1e4 ulp
# -- relative KKT tolerance (issue 9) ------------------------------------------------------
# ∇E is a sum of terms of size ~‖∇²E‖·‖x‖ that cancel at a solution (e.g. 2 f_m (h − 1) with
# f_m = β/2), so its computed value carries an absolute round-off ~ulp·‖∇²L‖·‖x‖∞ — at
# β = 1e8 (‖∇²L‖ ≈ 6.3e8) the KKT residual stalls at 5e-8–8e-8 against an absolute 1e-8.  The
# stopping tolerance is therefore max(tol, KKT_ULPS·ulp·‖∇²L‖·max(1, ‖x‖∞)), ‖∇²L‖ the largest
# |diagonal| entry.  64 ulp puts the floor well above the measured stall (1.6e-5 at β = 1e8)
# and far below 1e-8 on the paper's plane (‖∇²L‖ ≈ 9.5e3 at the Table point: floor 2.4e-10),
# so paper-grid solves stop exactly where they did.  A residual r moves E by at most ~r²/min_eig:
# at β = 1e8 (min_eig 0.64, E = 1.77) the floor costs ≤ 2e-10 relative in E.
KKT_ULPS = 64.0
# -- skipping Cholesky trials that must fail ----------------------------------------------
# dpotrf stops at the first column whose leading minor is not positive, so a failed trial
# names a leading block Kₗ of K; K + δI is then indefinite for every δ < −λ_min(Kₗ).  A
# Cholesky that succeeds is exact for K + δI + E with ‖E‖₂ ≲ c·k²·ulp·‖Kₗ‖ (k ≤ LEAD_MAX, so
# ≲ 1e-12‖Kₗ‖_F with c of order 1); LEAD_MARGIN = 1e-8 leaves four orders of magnitude, so a
# skipped δ could not have succeeded and the δ accepted — hence every iterate — is the
# one the full trial sequence gives.  A cold start's first iteration fails ~15 trials at the
# 27th column (the double-well c block), each ~25 µs, against ~75 µs for the 27 × 27
# eigenvalues: the bound is taken once per iteration, at its second failure (a single failed
# δ = 0 trial is the common case and needs none).  Deeper failures are tried as before.
LEAD_MAX = 64
LEAD_MARGIN = 1e-8
DELTA_MIN = 1e-12  # the inertia correction's first δ > 0 is at least 100·DELTA_MIN·scale
# -- chord steps (issue 14) --------------------------------------------------------------
# Once a pure Newton step (t = 1, δ = 0) has cut the KKT residual by CHORD_RATIO or more, the
# iteration is deep in the quadratic regime, and the next step is taken with the factor of K
# the last one used (a chord, or simplified-Newton, step: no ∇²L, no Cholesky, ~0.5 ms less at
# N_mode 32).  Its contraction is ~‖ΔK‖/λ_min, of the size of the last step, so the ratio is
# tested again at every step and a new K is taken as soon as it fails; a chord step whose line
# search finds no decrease is redone with a new K.  The point it converges to satisfies the
# same KKT test.  It must be < 1: a chain continues only while every step cuts the residual by
# that factor (at 1 a chord step that barely helps would keep the old K: from the acorn seed
# ratio 1 took 106 iterations, and 1e6 ran to max_iter).  Measured from the acorn seed at the Table point: the
# residuals 1.7e-3 → 4.0e-6 (Newton) → 6.3e-9 (chord, within tol: converged), where Newton
# took a new ∇²L for 2.6e-12; from a step that cut it by only 0.015 the chord needs 7 steps
# to Newton's 2 (hence 1e-2).  0 turns chord steps off.
CHORD_RATIO = 1e-2


def _kernel_consts() -> np.ndarray:
    """The constants above in the order ``core.kernels.sqp_iteration`` reads them (built at each
    solve from the module's values, so the two iterations always use the same ones)."""
    if not 0.0 <= CHORD_RATIO < 1.0:
        raise ValueError(f"CHORD_RATIO must be in [0, 1), not {CHORD_RATIO}")
    return np.array(
        [CTOL, KKT_ULPS * np.finfo(float).eps, DELTA_MIN, DELTA_DECAY, DELTA_GROW, float(SKIP_ZERO), ZERO_RETRY]
        + [LEAD_MAX, LEAD_MARGIN, H_KEEP, DC_MAX, H_COLLAPSE, CHORD_RATIO]
    )


def _lead_bound(lead: np.ndarray) -> float:
    """The δ below which lead + δI (a leading block of K) is certainly indefinite (LEAD_MAX)."""
    lmin = float(np.linalg.eigvalsh(lead, UPLO="U")[0])  # the triangle dpotrf reads (K.T lower)
    return -lmin - LEAD_MARGIN * float(np.linalg.norm(lead))


_NO_FACTOR = np.empty((0, 0))  # newton_sqp's chord state before any factorisation


def _outcome(code: int, kkt_test: float, tol_eff: float, hmin: float = float("nan")) -> tuple[Status, str]:
    """The status and message of an iteration that ends the solve, on either iteration: ``code``
    one of ``kernels.CONVERGED, NAN, SINGULAR, H_COLLAPSE, NO_DECREASE`` (hmin for H_COLLAPSE)."""
    if code == _k.CONVERGED:
        return Status.CONVERGED, f"KKT residual {kkt_test:.2e} <= {tol_eff:.3g}"
    if code == _k.NAN:
        return Status.NAN, "energy or gradient is not finite"
    if code == _k.SINGULAR:
        return Status.SINGULAR, "inertia correction failed"
    if code == _k.H_COLLAPSE:
        return Status.H_COLLAPSE, f"min h = {hmin:.2e} < {H_COLLAPSE:g}: the filament pinches"
    # never "converged" above tol: a stall is a recorded failure (it did not occur in the 3738
    # solves of the paper's (α, C) census)
    return Status.LINE_SEARCH_FAILED, f"no decrease along the Newton direction (KKT {kkt_test:.2e} > {tol_eff:.3g})"


def kkt_tol(tol: float, hscale: float | None, x: np.ndarray) -> float:
    """The KKT stopping tolerance relative to the problem's scale (comment on KKT_ULPS).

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
        max(tol, KKT_ULPS · ulp · hscale · max(1, ‖x‖∞)).
    """
    if hscale is None or not np.isfinite(hscale):
        return tol
    return max(tol, KKT_ULPS * np.finfo(float).eps * hscale * max(1.0, float(np.max(np.abs(x)))))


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
        ‖g‖∞ ≤ CTOL reached with h > 0.
    """
    x, _, ok = _project(prob, x, J, max_iter)
    return x, ok


def _pinv_t(J: np.ndarray) -> np.ndarray:
    """Jᵀ(JJᵀ)⁻¹, the min-norm chord operator of ``_project`` for the Jacobian J."""
    return np.linalg.solve(J @ J.T, J).T


def _project(
    prob: Problem, x: np.ndarray, J: np.ndarray | None, max_iter: int = 30, Jp: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, bool]:
    """project(), also returning g at the returned x (the solver's next iterate needs it);
    ``Jp`` = ``_pinv_t(J)`` for the given J, so every line-search trial need not rebuild it.
    With the compiled kernels (``Problem.chord_project``) the same steps run in one call."""
    x = np.array(x, dtype=float)
    done = prob.chord_project(x, J, Jp, max_iter, CTOL)
    if done is not None:
        return done
    g = prob.constraints(x)
    norm = np.max(np.abs(g))
    fresh = J is None
    built = Jp is not None  # Jp = Jᵀ(JJᵀ)⁻¹ for the current J
    for _ in range(max_iter):
        if not np.isfinite(norm):
            return x, g, False
        if norm <= CTOL:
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
    return x, g, bool(norm <= CTOL)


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


def _factorised_k(
    prob: Problem,
    x: np.ndarray,
    lam: np.ndarray,
    J: np.ndarray,
    g: np.ndarray,
    t_shift: np.ndarray,
    pin_shift: bool,
    delta: float,
    last_delta: float,
) -> tuple | None:
    """∇²L at x, the augmented K and its inertia-corrected Cholesky factor (``newton_sqp``).

    Returns
    -------
    tuple or None
        (factor, Fortran-ordered as dpotrf leaves it; scale; Ja; ga; R; the δ accepted), or
        None if no δ up to 1e6·scale gives a factorisation.
    """
    n = prob.n
    HL = prob.lagrangian_hess(x, lam)
    # the σ-shift orbit is an exact zero mode of the reduced Hessian: pin the step's phase
    # with the extra linear condition tᵀp = 0 (t the shift generator), or round-off
    # drives the step along the orbit once δ is small; K = ∇²L + ρ JaᵀJa (_augment)
    Kr, diag, scale, Ja, ga, R = prob.augment(HL, J, g, t_shift, x, pin_shift) or _augment(
        HL, J, g, t_shift, x, pin_shift
    )
    # inertia correction (after IPOPT): δ = 0 first; if K is not SPD, restart from
    # the last δ that worked / 16 (or δ_min) and grow ×4 until the Cholesky succeeds.
    # After a step that needed δ > 0, skip the δ = 0 trial while δ is still sizeable:
    # it nearly always fails there and a failed Cholesky costs as much as a solve
    skip_zero = SKIP_ZERO and last_delta > ZERO_RETRY * scale
    K = np.empty((n, n))  # factorised in place (K.T, Fortran order)
    d_fail, fails = -np.inf, 0  # every δ below d_fail provably fails (the leading-block bound)
    d_try = 0.0
    for trial in range(int(skip_zero), 60):
        if trial == 0:
            d_try = 0.0
        elif trial == 1:
            d_try = max(DELTA_MIN * scale * 100, delta / DELTA_DECAY)
        else:
            d_try *= DELTA_GROW
        if d_try > 1e6 * scale:
            break
        if d_try < d_fail:  # the same δ sequence, without the factorisations bound to fail
            continue
        np.copyto(K, Kr)  # (again after a failed, partial factorisation)
        K.flat[:: n + 1] = diag + d_try  # K + δI without an identity temporary
        # LAPACK directly (no cho_factor wrapper or copies): K.T is Fortran-ordered, so it
        # is factorised in place (its lower triangle = K's upper; K is symmetric to round-off)
        c, info = dpotrf(K.T, lower=1, clean=0, overwrite_a=1)
        prob.nchol += 1
        if info == 0:
            return c, scale, Ja, ga, R, d_try
        if info < 0:
            raise ValueError(f"dpotrf: illegal argument {-info}")
        fails += 1
        if fails == 2 and info <= LEAD_MAX:  # δ is growing: bound it once (LEAD_MAX)
            d_fail = _lead_bound(Kr[:info, :info])
    return None


def _step_bounds(prob: Problem, x: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """(min h on the grid, the largest step length t ≤ 1 along p) (``core.kernels.step_bounds``).

    t keeps h + t·dh ≥ H_KEEP·h on the grid (a fraction to the boundary h = 0) and |Δc| ≤
    DC_MAX on the grid: a trust radius in the state, so a step taken with a strongly
    regularised Hessian near a saddle cannot jump to another basin.
    """
    nc = prob.o.nc
    h = prob.o.B @ x[:nc]
    dh = prob.o.B @ p[:nc]
    neg = dh < 0
    tmax = min(1.0, float(np.min((1 - H_KEEP) * h[neg] / -dh[neg]))) if np.any(neg) else 1.0
    dcmax = float(np.max(np.abs(prob.o.B @ p[2 * nc :])))
    if dcmax > DC_MAX:
        tmax = min(tmax, DC_MAX / dcmax)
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
        to the Hessian scale) and ‖g‖∞ ≤ CTOL.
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
    n = prob.n
    x, ok = project(prob, x0)
    if not ok or prob.min_h(x) <= 0:
        return Result.failed(
            x, Status.INFEASIBLE, "could not project the start onto the constraints with h > 0", prob, t0
        )
    delta = 0.0
    last_delta = 0.0
    nit = 0
    E, grad = prob.energy_grad(x)
    status, message = Status.MAX_ITER, f"no convergence in {max_iter} iterations"
    evals = None
    hscale = None  # max|diag ∇²L| of the last Hessian (the KKT tolerance's scale)
    g = None  # g(x), carried over from the line search's projection
    pure = False  # the last step was a pure Newton step (t = 1, δ = 0)
    # chord steps: the factor of K the last step used (C-ordered, 0×0 for none), the KKT
    # residual before it, and whether the next iteration may use it again (the step was pure)
    Kf, kkt_prev, chord_ok = _NO_FACTOR, np.nan, False
    # the plain iteration (no deflation) runs as one compiled call when the kernels are there
    compiled = deflation is None and prob.sqp_compiled
    consts = _kernel_consts()
    for nit in range(1, max_iter + 1):
        if stop is not None and nit > 1:
            why = stop(x, E, pure)
            if why is not None:
                status, message = Status.DUPLICATE, why
                nit -= 1
                break
        if compiled:
            if g is None:
                g = prob.constraints(x)
            state = (np.nan if hscale is None else hscale, delta, last_delta, Kf, kkt_prev, chord_ok)
            try:
                out = prob.sqp_iteration(x, E, grad, g, state, tol, pin_shift, consts)
            except np.linalg.LinAlgError:  # a singular small system: the Python iteration handles it
                out = None
            if out is not None:
                code, xn, En, gn, gcn, lam, kkt, kkt_shift, tol_eff, hscale, delta, last_delta, v, Kn, _ = out
                kkt_test = kkt if pin_shift else max(kkt, kkt_shift)
                if code == _k.STEP:
                    x, E, grad, g = xn, float(En), gn, gcn
                    pure = v == 1.0 and last_delta == 0.0
                    Kf, kkt_prev, chord_ok = Kn, kkt_test, pure
                    continue
                status, message = _outcome(code, kkt_test, tol_eff, v)
                if code == _k.CONVERGED:
                    nit -= 1
                    evals = (E, grad, g, lam, kkt, kkt_shift)
                break
        J = prob.jacobian(x)
        if g is None:
            g = prob.constraints(x)
        t_shift = shift_generator(x, prob)  # for the KKT split and the step's phase pin
        lam, kkt, kkt_shift = prob.kkt(x, grad, J, t_shift)
        if not (np.isfinite(E) and np.isfinite(kkt)):
            status, message = _outcome(_k.NAN, kkt, np.nan)
            break
        kkt_test = kkt if pin_shift else max(kkt, kkt_shift)  # the shift kept when unpinned
        tol_eff = kkt_tol(tol, hscale, x)  # relative to the Hessian scale (kkt_tol)
        if kkt_test <= tol_eff and np.max(np.abs(g)) <= CTOL:
            status, message = _outcome(_k.CONVERGED, kkt_test, tol_eff)
            nit -= 1
            # E, ∇E, g, J and λ at this x are final: Result.finish need not recompute them
            evals = (E, grad, g, lam, kkt, kkt_shift)
            break
        # a chord step (CHORD_RATIO): the last factor of K again, after a pure step that cut
        # the KKT residual by CHORD_RATIO or more (never with deflation)
        chord = deflation is None and chord_ok and Kf.shape[0] == n and kkt_test <= CHORD_RATIO * kkt_prev
        failure = None
        for _attempt in range(2):
            failure = None
            if chord:
                Ja, ga, R = _constraint_rows(J, g, t_shift, x, pin_shift)
                cf = Kf.T  # the factor, Fortran-ordered, as dpotrf left it
                d_used = 0.0
            else:
                got = _factorised_k(prob, x, lam, J, g, t_shift, pin_shift, delta, last_delta)
                if got is None:
                    failure = _outcome(_k.SINGULAR, kkt_test, tol_eff)
                    break
                cf, hscale, Ja, ga, R, d_try = got
                delta = d_try if d_try > 0 else delta
                d_used = d_try
            R[0] = grad[::-1]
            UV = dpotrs(cf, R.T, lower=1)[0][::-1]  # K⁻¹[∇E, Jaᵀ] (R: their rows, reversed)
            u, V = UV[:, 0], UV[:, 1:]
            nu = np.linalg.solve(Ja @ V, ga - Ja @ u)
            p = -u - V @ nu
            # -- deflation hook (core/deflation.py): the deflated step is τ·p, and the line search
            # asks for a decrease of the deflated residual M·‖P r‖∞ instead of E --
            merit0 = 0.0
            if deflation is not None:
                p = deflation.factor(x, p) * p
                merit0 = deflation.log_m(x) + float(np.log(max(kkt, 1e-300)))
            # fraction to the boundary h = 0 and the |Δc| cap (_step_bounds)
            hmin, tmax = prob.step_bounds(x, p, H_KEEP, DC_MAX) or _step_bounds(prob, x, p)
            if hmin < H_COLLAPSE:  # min h at x itself: the same verdict with any K
                failure = _outcome(_k.H_COLLAPSE, kkt_test, tol_eff, hmin)
                break
            if deflation is not None:  # the deflation's own limits (an h floor, a trust radius)
                tmax = min(tmax, deflation.max_step(prob, x, p))
            slope = float(grad @ p)
            t = tmax
            accepted = False
            Jp = _pinv_t(J)  # the chord operator at x, shared by every trial point
            while t > 1e-10:
                xt, gc, okp = _project(prob, x + t * p, J, Jp=Jp)
                if okp and prob.min_h(xt) > 0:
                    Et, gt = prob.energy_grad(xt)
                    if deflation is not None:
                        if np.isfinite(Et) and _deflated_merit(prob, deflation, xt, gt) <= merit0 + np.log1p(-1e-4 * t):
                            accepted = True
                            break
                    elif np.isfinite(Et) and Et <= E + 1e-4 * t * min(slope, 0.0) + 1e-13 * abs(E):
                        accepted = True
                        break
                t *= 0.5
            if accepted:
                break
            failure = _outcome(_k.NO_DECREASE, kkt_test, tol_eff)
            if not chord:
                break
            chord = False  # a new K at the same x
        if failure is not None:
            status, message = failure
            break
        last_delta = d_used
        x, E, grad, g = xt, Et, gt, gc
        pure = t == 1.0 and last_delta == 0.0
        Kf, kkt_prev, chord_ok = np.ascontiguousarray(cf.T), kkt_test, pure
        if deflation is not None and deflation.leave(x):
            status, message = Status.MAX_ITER, f"left the deflation region after {nit} iterations"
            break
    return Result.finish(x, status, message, nit, prob, t0, evals)


def _deflated_merit(prob: Problem, deflation: StepHook, x: np.ndarray, grad: np.ndarray) -> float:
    """log(M(x)·‖P r(x)‖∞): the line-search merit of a deflated iteration."""
    kkt = prob.kkt(x, grad, prob.jacobian(x))[1]
    if not np.isfinite(kkt):
        return float("inf")
    return deflation.log_m(x) + float(np.log(max(kkt, 1e-300)))


register(SolverDef("newton", "fast Newton SQP (default)", newton_sqp, unpinned=partial(newton_sqp, pin_shift=False)))
