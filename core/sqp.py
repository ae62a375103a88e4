"""One iteration of the feasible-path Newton SQP (``core.newton``), written once.

``iteration`` is the whole algorithm of one step from a feasible x: J, the σ-shift generator t,
the least-squares λ and the KKT test; ∇²L, the augmented K and the inertia-corrected Cholesky
trials with the leading-block bound (or a chord step with the last factor); the step [p, ν] from
K⁻¹[∇E, Jaᵀ]; the step bounds; the backtracking Armijo search with every trial projected back
onto g = 0; with a deflation, the deflated step, its own step limit and merit.  It is plain
Python in the subset numba compiles, and it reaches every evaluation through a module-global
name (``energy_grad``, ``jacobian``, ``hessian``, ``augment``, ``cholesky``, ``project``, …,
the names in ``BINDINGS``) applied to an opaque operand ``ev``.

The same source runs two ways:

- compiled (``compiled_iteration``, ``numba.njit(cache=True)`` of ``iteration``; called from
  Python through ``run_compiled``): the names are this module's globals, thin compiled wrappers
  of ``core.kernels``, and ``ev`` is the kernels' operand record (``kernels.KernelOperands``).
  This is the paper's constraint sets without deflation: one compiled call per iteration, no
  Python in between.
- in Python (``bind``): *the same code object* run with another globals mapping, in which the
  names are NumPy implementations (``core.newton``'s, which call the ``Problem``, kernels or not)
  and ``ev`` is the ``Problem``.  This is the equivalent of ``NUMBA_DISABLE_JIT=1`` for this one
  function (which, set, makes ``core.kernels`` select the NumPy path anyway): the bytecode is
  the one numba compiles, only the functions it calls differ.  It runs a deflated iteration,
  a constraint set the kernels do not implement (the enclosed area), kernels switched off, and
  the rare iteration whose small system the compiled one refuses (a singular JJᵀ).

Why this design rather than one compiled function with callbacks or a Python loop over compiled
blocks: a numba function cannot call a Python object (the deflation's symmetry matching, the
area constraint) without leaving compiled code, and a Python loop over compiled blocks costs
~20–100 µs of call overhead per iteration; rebinding the globals keeps the compiled path free of
any Python while the algorithm — every test, trial sequence, bound and acceptance rule — exists
once.  Deflation is data to the iteration (``deflated`` and the opaque ``dfl``; the compiled
bindings of its four functions are inert and the compiled path is never called with it), early
stops and the deflation's exit test sit outside it in ``newton.newton_sqp``'s loop, between
iterations.

The constants are the fields of one record, ``SQPConstants`` (``CONSTANTS``: the values used),
which both paths receive as the same NamedTuple; the outcome is an ``IterationOutcome``.
"""

from __future__ import annotations

import hashlib
import types
from typing import Any, NamedTuple

import numpy as np

from . import kernels as _k
from .kernels import _constraint_rows as _k_constraint_rows
from .kernels import _jit, _lagrangian_hess, _potrf, _potrs, augment_reversed
from .kernels import energy_grad as _k_energy_grad
from .kernels import jacobian as _k_jacobian
from .kernels import kkt as _k_kkt
from .kernels import min_h as _k_min_h
from .kernels import project as _k_project
from .kernels import step_bounds as _k_step_bounds

EPS = float(np.finfo(float).eps)


class SQPConstants(NamedTuple):
    """Every constant of the Newton-SQP iteration (``CONSTANTS`` holds the values in use)."""

    # constraint residual target: the g_j are O(1) sums of Nx terms, so 1e-11 is ~1e4 ulp
    ctol: float = 1e-11
    # -- relative KKT tolerance (issue 9) --------------------------------------------------
    # ∇E is a sum of terms of size ~‖∇²E‖·‖x‖ that cancel at a solution (e.g. 2 f_m (h − 1) with
    # f_m = β/2), so its computed value carries an absolute round-off ~ulp·‖∇²L‖·‖x‖∞ — at
    # β = 1e8 (‖∇²L‖ ≈ 6.3e8) the KKT residual stalls at 5e-8–8e-8 against an absolute 1e-8.  The
    # stopping tolerance is therefore max(tol, kkt_ulps·ulp·‖∇²L‖·max(1, ‖x‖∞)), ‖∇²L‖ the
    # largest |diagonal| entry.  64 ulp puts the floor well above the measured stall (1.6e-5 at
    # β = 1e8) and far below 1e-8 on the paper's plane (‖∇²L‖ ≈ 9.5e3 at the Table point: floor
    # 2.4e-10), so paper-grid solves stop exactly where they did.  A residual r moves E by at
    # most ~r²/min_eig: at β = 1e8 (min_eig 0.64, E = 1.77) the floor costs ≤ 2e-10 relative in E.
    kkt_ulps: float = 64.0
    # the inertia correction's first δ > 0 is at least 100·delta_min·scale
    delta_min: float = 1e-12
    # inertia-correction restart and growth factors: δ restarts from the last δ that worked /
    # delta_decay and grows ×delta_grow until the Cholesky succeeds
    delta_decay: float = 16.0
    delta_grow: float = 4.0
    # after a step that needed δ > zero_retry·scale, skip the δ = 0 trial (it nearly always
    # fails there, and a failed Cholesky costs as much as a solve)
    skip_zero: bool = True
    zero_retry: float = 1e-5
    # -- skipping Cholesky trials that must fail ------------------------------------------
    # dpotrf stops at the first column whose leading minor is not positive, so a failed trial
    # names a leading block Kₗ of K; K + δI is then indefinite for every δ < −λ_min(Kₗ).  A
    # Cholesky that succeeds is exact for K + δI + E with ‖E‖₂ ≲ c·k²·ulp·‖Kₗ‖ (k ≤ lead_max, so
    # ≲ 1e-12‖Kₗ‖_F with c of order 1); lead_margin = 1e-8 leaves four orders of magnitude, so
    # a skipped δ could not have succeeded and the δ accepted — hence every iterate — is the one
    # the full trial sequence gives.  A cold start's first iteration fails ~15 trials at the
    # 27th column (the double-well c block), each ~25 µs, against ~75 µs for the 27 × 27
    # eigenvalues: the bound is taken once per iteration, at its second failure (a single
    # failed δ = 0 trial is the common case and needs none).  Deeper failures are tried as before.
    lead_max: int = 64
    lead_margin: float = 1e-8
    # a step may at most halve h at any grid point (fraction to the boundary h = 0)
    h_keep: float = 0.5
    # largest change of c on the grid in one step (c lives in [0, 1]); 0.1 cost 15 % more
    # iterations from seeds, with the same minima
    dc_max: float = 0.3
    # h this small somewhere means the iteration is pinching the filament (κ ~ 1/h, Hessian
    # ~ 1/h³): a recorded failure, not something to iterate on; physical minima at β = 20 have
    # h within a factor ~3 of 1
    h_collapse: float = 1e-3
    # -- chord steps (issue 14) ----------------------------------------------------------
    # Once a pure Newton step (t = 1, δ = 0) has cut the KKT residual by chord_ratio or more,
    # the iteration is deep in the quadratic regime, and the next step is taken with the factor
    # of K the last one used (a chord, or simplified-Newton, step: no ∇²L, no Cholesky, ~0.5 ms
    # less at N_mode 32).  Its contraction is ~‖ΔK‖/λ_min, of the size of the last step, so the
    # ratio is tested again at every step and a new K is taken as soon as it fails; a chord step
    # whose line search finds no decrease is redone with a new K.  The point it converges to
    # satisfies the same KKT test.  It must be < 1: a chain continues only while every step cuts
    # the residual by that factor (at 1 a chord step that barely helps would keep the old K:
    # from the acorn seed ratio 1 took 106 iterations, and 1e6 ran to max_iter).  Measured from
    # the acorn seed at the Table point: the residuals 1.7e-3 → 4.0e-6 (Newton) → 6.3e-9 (chord,
    # within tol: converged), where Newton took a new ∇²L for 2.6e-12; from a step that cut it
    # by only 0.015 the chord needs 7 steps to Newton's 2 (hence 1e-2).  0 turns chord steps off.
    chord_ratio: float = 1e-2

    def checked(self) -> SQPConstants:
        """The record with every field of its declared type (a compiled iteration is specialised
        on the types: an int where a float belongs would compile another one), validated.

        Returns
        -------
        SQPConstants
        """
        if not 0.0 <= self.chord_ratio < 1.0:
            raise ValueError(f"chord_ratio must be in [0, 1), not {self.chord_ratio}")
        kinds = [type(SQPConstants._field_defaults[f]) for f in self._fields]
        return SQPConstants(*(k(v) for k, v in zip(kinds, self, strict=True)))


CONSTANTS = SQPConstants()
_last_checked: tuple[SQPConstants, SQPConstants] | None = None  # (CONSTANTS, its checked record)


def constants() -> SQPConstants:
    """``CONSTANTS`` checked (``SQPConstants.checked``), once per value it takes.

    Returns
    -------
    SQPConstants
    """
    global _last_checked
    if _last_checked is None or _last_checked[0] is not CONSTANTS:
        _last_checked = (CONSTANTS, CONSTANTS.checked())
    return _last_checked[1]


class Carry(NamedTuple):
    """What one iteration hands the next."""

    hscale: float  # max|diag ∇²L| of the last Hessian (the KKT tolerance's scale), NaN for none
    delta: float  # the last δ > 0 the inertia correction accepted (its next restart point)
    last_delta: float  # the δ the last step used
    factor: np.ndarray  # the factor of K the last step used (C-ordered, 0×0 for none)
    kkt_prev: float  # the KKT residual before the last step (NaN for none)
    chord_ok: bool  # the last step was pure (t = 1, δ = 0): its factor may be used again


# the outcome codes (``newton.newton_sqp`` turns them into a Status and a message)
STEP, CONVERGED, NAN, SINGULAR, COLLAPSE, NO_DECREASE = 0, 1, 2, 3, 4, 5


class IterationOutcome(NamedTuple):
    """The outcome of one iteration."""

    code: int  # STEP, CONVERGED, NAN, SINGULAR, COLLAPSE or NO_DECREASE
    x: np.ndarray  # the new iterate for STEP, the given one otherwise
    E: float  # E, ∇E and g at that x
    grad: np.ndarray
    g: np.ndarray
    lam: np.ndarray  # the least-squares multipliers at the given x
    kkt: float  # ‖P r‖∞ at the given x, r = ∇E − Jᵀλ, P removing the σ-shift component
    kkt_shift: float  # |r·t̂|
    tol: float  # the KKT tolerance used (kkt_tol)
    scale: float  # max(1, max|diag ∇²L|) of the K the step used (the carried one for a chord)
    delta: float  # Carry.delta for the next iteration
    last_delta: float  # the δ this step used
    step: float  # the step length for STEP, min h for COLLAPSE, else 0
    factor: np.ndarray  # the factor of K the step used
    chord: bool  # the step was a chord step
    counts: np.ndarray  # [energies, constraints, Jacobians, Hessians, Cholesky factorisations]


def iteration(ev, dfl, deflated, x, E, grad, g, st, tol, pin, c):
    """One Newton-SQP iteration from the feasible x (E, ∇E and g at x given).

    Parameters
    ----------
    ev : opaque
        The evaluations' operand: the kernels' operand record when compiled, the Problem when not.
    dfl : opaque
        The deflation (``core.deflation.Deflation``) when ``deflated``; ignored otherwise.
    deflated : bool
        Deflate: the step is τ·p (``deflation_factor``), limited further by ``deflation_max_step``,
        and the line search asks for a decrease of the deflated residual M·‖P r‖∞ instead of E;
        no chord steps.
    x, grad, g : ndarray
        The iterate, ∇E and g there; E : float, E(x).
    st : Carry
        The state the last iteration left.
    tol : float
        The requested KKT tolerance.
    pin : bool
        Pin the step's phase (tᵀp = 0) and leave the shift out of the KKT test.
    c : SQPConstants
        The constants.

    Returns
    -------
    IterationOutcome
    """
    counts = np.zeros(5, np.int64)
    n = x.size
    J = jacobian(ev, x)
    counts[2] += 1
    t = shift_generator(ev, x)  # for the KKT split and the step's phase pin
    lam, kk, ks = kkt(ev, x, grad, J, t)
    ktest = kk if pin else max(kk, ks)  # the shift kept when unpinned
    # the KKT tolerance relative to the Hessian scale (SQPConstants.kkt_ulps; newton.kkt_tol)
    tol_eff = tol
    if np.isfinite(st.hscale):
        tol_eff = max(tol, c.kkt_ulps * EPS * st.hscale * max(1.0, np.max(np.abs(x))))
    K = st.factor
    if not (np.isfinite(E) and np.isfinite(kk)):
        return IterationOutcome(
            NAN, x, E, grad, g, lam, kk, ks, tol_eff, st.hscale, st.delta, st.last_delta, 0.0, K, False, counts
        )
    if ktest <= tol_eff and np.max(np.abs(g)) <= c.ctol:
        return IterationOutcome(
            CONVERGED, x, E, grad, g, lam, kk, ks, tol_eff, st.hscale, st.delta, st.last_delta, 0.0, K, False, counts
        )
    # a chord step (SQPConstants.chord_ratio): after a pure step that cut the KKT residual by
    # chord_ratio or more, the last factor of K again instead of a new ∇²L and Cholesky; should
    # its line search find no decrease, the iteration is redone with a new one (never deflated)
    chord = not deflated and st.chord_ok and K.shape[0] == n and ktest <= c.chord_ratio * st.kkt_prev
    ints = np.zeros(4, np.int32)  # LAPACK's integer arguments (the compiled bindings)
    scale = st.hscale
    delta = st.delta
    d_used = st.last_delta
    for _attempt in range(2):
        if chord:  # K is the carried factor
            Ja, ga, R = constraint_rows(J, g, t, x, pin)
            d_used = 0.0
        else:
            # the σ-shift orbit is an exact zero mode of the reduced Hessian: the step's phase is
            # pinned by the extra linear condition tᵀp = 0 (a row of Ja), or round-off drives
            # the step along the orbit once δ is small; K = ∇²L + ρ JaᵀJa, in reversed order
            H = hessian(ev, x, lam)
            counts[3] += 1
            Kr, diag, scale, Ja, ga, R = augment(ev, H, J, g, t, x, pin)
            # inertia correction (after IPOPT): δ = 0 first; if K is not SPD, restart from the
            # last δ that worked / delta_decay (or 100·delta_min·scale) and grow ×delta_grow
            # until the Cholesky succeeds; after a step that needed a sizeable δ, no δ = 0 trial
            K = np.empty((n, n))  # factorised in place (its Fortran view, lower)
            first = 1 if (c.skip_zero and st.last_delta > c.zero_retry * scale) else 0
            d_fail, fails, ok = -np.inf, 0, False  # every δ below d_fail provably fails
            d_try = 0.0
            for trial in range(first, 60):
                if trial == 0:
                    d_try = 0.0
                elif trial == 1:
                    d_try = max(c.delta_min * scale * 100, delta / c.delta_decay)
                else:
                    d_try *= c.delta_grow
                if d_try > 1e6 * scale:
                    break
                if d_try < d_fail:  # the same δ sequence, without the factorisations bound to fail
                    continue
                info = cholesky(K, Kr, diag, d_try, ints)  # K ← the factor of Kr + δI
                counts[4] += 1
                if info == 0:
                    ok = True
                    break
                if info < 0:
                    raise ValueError("dpotrf: illegal argument")
                fails += 1
                if fails == 2 and info <= c.lead_max:  # δ is growing: bound it once
                    d_fail = lead_bound(Kr, info, c.lead_margin)
            if not ok:
                return IterationOutcome(
                    SINGULAR, x, E, grad, g, lam, kk, ks, tol_eff, scale, delta, st.last_delta, 0.0, K, False, counts
                )
            if d_try > 0:
                delta = d_try
            d_used = d_try
        R[0] = grad[::-1]
        u, V = cholesky_solve(K, R, ints)  # K⁻¹∇E and K⁻¹Jaᵀ (R: their rows, reversed)
        nu = np.linalg.solve(Ja @ V, ga - Ja @ u)
        p = -u - V @ nu
        merit0 = 0.0
        if deflated:  # the deflated step is τ·p; its merit log(M·‖P r‖∞)
            p = deflation_factor(dfl, x, p) * p
            merit0 = deflation_log_m(dfl, x) + np.log(max(kk, 1e-300))
        # the fraction to the boundary h = 0 and the |Δc| cap (h_keep, dc_max)
        hmin, tmax = step_bounds(ev, x, p, c.h_keep, c.dc_max)
        if hmin < c.h_collapse:  # min h at x itself: the same verdict with any K
            return IterationOutcome(
                COLLAPSE, x, E, grad, g, lam, kk, ks, tol_eff, scale, delta, d_used, hmin, K, False, counts
            )
        if deflated:  # the deflation's own limits (an h floor, a trust radius)
            tmax = min(tmax, deflation_max_step(dfl, ev, x, p))
        slope = grad @ p
        Jp = pinv_t(J)  # Jᵀ(JJᵀ)⁻¹, the chord operator of every trial's projection
        tt = tmax
        while tt > 1e-10:
            xt, gc, okp, ncev, njev = project(ev, x + tt * p, J, Jp, c.ctol)
            counts[1] += ncev
            counts[2] += njev
            if okp and min_h(ev, xt) > 0:
                Et, gt = energy_grad(ev, xt)
                counts[0] += 1
                if deflated:
                    accept = np.isfinite(Et) and deflated_merit(dfl, ev, xt, gt) <= merit0 + np.log1p(-1e-4 * tt)
                else:
                    accept = np.isfinite(Et) and Et <= E + 1e-4 * tt * min(slope, 0.0) + 1e-13 * abs(E)
                if accept:
                    return IterationOutcome(
                        STEP, xt, Et, gt, gc, lam, kk, ks, tol_eff, scale, delta, d_used, tt, K, chord, counts
                    )
            tt *= 0.5
        if chord:  # a new K at the same x
            chord = False
            continue
        return IterationOutcome(
            NO_DECREASE, x, E, grad, g, lam, kk, ks, tol_eff, scale, delta, d_used, 0.0, K, False, counts
        )
    # not reached (the second attempt is never a chord step): for the compiler, which needs it
    return IterationOutcome(
        NO_DECREASE, x, E, grad, g, lam, kk, ks, tol_eff, scale, delta, d_used, 0.0, K, False, counts
    )


# -- the compiled bindings: the names ``iteration`` calls, over the kernels' operand record ----
BINDINGS = (
    "jacobian", "shift_generator", "kkt", "hessian", "augment", "constraint_rows", "cholesky",
    "lead_bound", "cholesky_solve", "pinv_t", "step_bounds", "project", "min_h", "energy_grad",
    "deflation_factor", "deflation_log_m", "deflation_max_step", "deflated_merit",
)  # fmt: skip


@_jit
def lead_bound(Kr, info, margin):
    """The δ below which the leading block Kr[:info, :info] + δI of K is certainly indefinite
    (SQPConstants.lead_max): −λ_min − margin·‖·‖_F of the triangle dpotrf reads (K's upper).
    The same source in both runs of the iteration (compiled, and its ``py_func``).

    Returns
    -------
    float
    """
    lead = np.ascontiguousarray(Kr[:info, :info].T)
    return -np.linalg.eigvalsh(lead)[0] - margin * np.linalg.norm(lead)


@_jit
def jacobian(ev, x):
    """∂g/∂x (``kernels.jacobian``).

    Returns
    -------
    ndarray
    """
    return _k_jacobian(x, ev.pars, ev.B, ev.A, ev.closure)


@_jit
def shift_generator(ev, x):
    """The σ-shift generator t = Dc·(each block of x) (``stability.shift_generator``); Dc is the
    signed permutation with M·Dc = M[:, dperm]·dscale and Dcᵀ = −Dc, so Dc·v = −v[dperm]·dscale.

    Returns
    -------
    ndarray
    """
    n = x.size
    nc = ev.B.shape[1]
    t = np.empty(n)
    for b in range(3):
        v = x[b * nc : (b + 1) * nc]
        for i in range(nc):
            t[b * nc + i] = -v[ev.dperm[i]] * ev.dscale[i]
    return t


@_jit
def kkt(ev, x, grad, J, t):
    """(λ, ‖P r‖∞, |r·t̂|) (``kernels.kkt``; a singular JJᵀ raises LinAlgError).

    Returns
    -------
    tuple
    """
    return _k_kkt(x, grad, J, t)


@_jit
def hessian(ev, x, lam):
    """∇²L straight into reversed index order (what ``augment`` takes here; ``kernels._lagrangian_hess``).

    Returns
    -------
    ndarray
    """
    return _lagrangian_hess(
        x, lam, ev.pars, ev.P, ev.B, ev.D, ev.A, ev.Cm, ev.Sm, ev.g0, ev.g1, ev.dperm, ev.dscale, ev.closure, True
    )


@_jit
def augment(ev, H, J, g, t, x, pin):
    """(K reversed, its diagonal, scale, Ja, ga, R) from ``hessian``'s reversed ∇²L, in place
    (``kernels.augment_reversed``).

    Returns
    -------
    tuple
    """
    return augment_reversed(H, J, g, t, x, pin)


@_jit
def constraint_rows(J, g, t, x, pin):
    """(Ja, ga, R) without K, for a chord step (``kernels._constraint_rows``).

    Returns
    -------
    tuple
    """
    return _k_constraint_rows(J, g, t, x, pin)


@_jit
def cholesky(K, Kr, diag, d, ints):
    """K ← the Cholesky factor of Kr + d·I (diag: Kr's diagonal) in K's upper triangle, i.e. its
    Fortran view, lower (``kernels._potrf``); ints: an int32 work array of 4.

    Returns
    -------
    int
        LAPACK's info (0, or the first column whose leading minor is not positive).
    """
    K[:, :] = Kr
    for i in range(K.shape[0]):
        K[i, i] = diag[i] + d
    return _potrf(K, ints)


@_jit
def cholesky_solve(K, R, ints):
    """(u, V) = (K⁻¹∇E, K⁻¹Jaᵀ) with ``cholesky``'s factor, from R = [∇E, Jaᵀ] as rows in reversed
    index order (``kernels._potrs``).

    Returns
    -------
    tuple
        (u, V), contiguous.
    """
    Y = _potrs(K, R, ints)
    return np.ascontiguousarray(Y[0, ::-1]), np.ascontiguousarray(Y[1:, ::-1].T)


@_jit
def pinv_t(J):
    """Jᵀ(JJᵀ)⁻¹, contiguous (``newton._pinv_t``).

    Returns
    -------
    ndarray
    """
    return np.ascontiguousarray(np.linalg.solve(J @ J.T, J).T)


@_jit
def step_bounds(ev, x, p, h_keep, dc_max):
    """(min h, the largest step length along p) (``kernels.step_bounds``).

    Returns
    -------
    tuple
    """
    return _k_step_bounds(x, p, ev.B, h_keep, dc_max)


@_jit
def project(ev, x, J, Jp, ctol):
    """(x, g, ok, constraint evaluations, Jacobians): chord steps onto g = 0 with J and
    Jp = Jᵀ(JJᵀ)⁻¹ (``kernels.project``, at most 30 steps).

    Returns
    -------
    tuple
    """
    return _k_project(x, J, Jp, True, True, 30, ctol, ev.pars, ev.B, ev.A, ev.closure)


@_jit
def min_h(ev, x):
    """min h on the grid (``kernels.min_h``).

    Returns
    -------
    float
    """
    return _k_min_h(x, ev.B)


@_jit
def energy_grad(ev, x):
    """(E, ∇E) (``kernels.energy_grad``).

    Returns
    -------
    tuple
    """
    return _k_energy_grad(x, ev.pars, ev.P, ev.B, ev.D)


# a deflation never reaches the compiled iteration (newton_sqp runs it through ``bind``)
@_jit
def deflation_factor(dfl, x, p):
    """The deflated step's factor τ: 1 (no deflation here).

    Returns
    -------
    float
    """
    return 1.0


@_jit
def deflation_log_m(dfl, x):
    """log M(x): 0 (no deflation here).

    Returns
    -------
    float
    """
    return 0.0


@_jit
def deflation_max_step(dfl, ev, x, p):
    """The deflation's step limit: none (no deflation here).

    Returns
    -------
    float
    """
    return np.inf


@_jit
def deflated_merit(dfl, ev, x, grad):
    """The deflated line-search merit: 0 (no deflation here).

    Returns
    -------
    float
    """
    return 0.0


compiled_iteration = _jit(iteration)


@_jit
def _flat(evt, x, E, grad, g, st, tol, pin, c):
    # numba's dispatcher types a plain tuple of arrays in C but a NamedTuple through Python's
    # typeof, and boxes a NamedTuple result by calling its class: ~4 µs each way per call
    ev = _k.KernelOperands(*evt)
    return compiled_iteration(ev, 0, False, x, E, grad, g, Carry(*st), tol, pin, SQPConstants(*c))[:]


def run_compiled(
    ev: _k.KernelOperands,
    x: np.ndarray,
    E: float,
    grad: np.ndarray,
    g: np.ndarray,
    st: Carry,
    tol: float,
    pin: bool,
    c: SQPConstants,
) -> IterationOutcome:
    """``compiled_iteration`` (no deflation) from Python, its records passed as plain tuples
    across the call (the comment in ``_flat``).

    Parameters
    ----------
    ev : kernels.KernelOperands
        The kernels' operands.
    x, E, grad, g, st, tol, pin, c
        As ``iteration``.

    Returns
    -------
    IterationOutcome
    """
    return IterationOutcome._make(_flat(tuple(ev), x, E, grad, g, tuple(st), tol, pin, tuple(c)))


def bind(**functions: Any) -> types.FunctionType:
    """``iteration``'s code run with other functions behind its names (``BINDINGS``): the same
    bytecode numba compiles, with ``functions`` (NumPy implementations) in its globals.

    Parameters
    ----------
    **functions
        One function per name of ``BINDINGS`` (all of them).

    Returns
    -------
    function
        Called as ``iteration``.
    """
    if set(functions) != set(BINDINGS):
        raise ValueError(f"bind needs exactly {BINDINGS}, got {tuple(functions)}")
    env = {**iteration.__globals__, **functions}
    return types.FunctionType(iteration.__code__, env, "iteration", iteration.__defaults__, iteration.__closure__)


# -- the guard of the on-disk cache against a change of core/kernels.py ----------------------
# numba keys the cached ``compiled_iteration`` on this file only, but the machine code holds the
# kernels it calls (core/kernels.py, and core/terms.py through them): ``_stamp`` returns, from
# its cached code, the hash of those sources it was compiled with, and ``cache_fresh`` flushes
# every compiled function here when it differs from the hash now (as ``kernels.terms_cache_fresh``).
with open(_k.__file__, "rb") as _f:
    SOURCES_HASH = int(hashlib.sha256(_f.read() + str(_k.TERMS_HASH).encode()).hexdigest()[:15], 16)
_checked = False


@_jit
def _stamp():
    return SOURCES_HASH


def cache_fresh() -> bool:
    """Check once per process that the cached compiled iteration was built from the current
    kernels, and flush this module's compiled functions if not.

    Returns
    -------
    bool
        True if the cache was fresh (or already checked, or there are no kernels).
    """
    global _checked
    if _checked or not _k.AVAILABLE:
        return True
    _checked = True
    if _stamp() == SOURCES_HASH:
        return True
    for v in list(globals().values()):
        if hasattr(v, "py_func") and hasattr(v, "recompile"):  # a numba dispatcher
            v.recompile()
    return False
