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
from typing import NamedTuple, cast

import numpy as np

from . import geometry, record
from . import reference as _reference  # noqa: F401  (registers the SciPy reference solvers)
from .deflation import deflated_newton
from .distance import NearKnown, match
from .errorest import error_estimate, prolong
from .newton import EarlyStop, EnergyBelow, FirstOf, kkt_tol, newton_sqp, project
from .params import Params
from .problem import Problem
from .result import Info, Result, Status
from .seeds import comply, seed
from .solvers import SOLVER_REGISTRY, get_solver
from .stability import EIG_FLOOR, certificate

# A small push: large enough to leave the saddles neighbourhood, small enough that the
# re-minimisation lands in the nearest minimum rather than jumping branches.
ESCAPE_DC = 0.005
# The two escape starts x ± s·d count as images of each other under O(2) when they are this
# close modulo shift and reversal (relative to the state's norm).  Measured over the 227
# escapes of the paper's (α, C) polygon and circle seed solves: 109 pairs agree to < 1e-12
# (images to round-off — as many as the circle seed's escapes: a reflection of the uniform
# circle reverses its unstable directions), none in 1e-12–1e-10, 2 in 1e-10–1e-8, the rest
# 1e-8–1e-2; 1e-11 sits in the empty decade, so only round-off images count.  (``match``
# locates the shift to ~√ulp, so an exact image can measure ~1e-10 and is then run twice:
# a lost saving, never a false skip, since the distance is recomputed as a norm.)
MIRROR_RTOL = 1e-11

SOLVERS = tuple(SOLVER_REGISTRY)  # newton, trust-constr, trust-constr-bfgs, slsqp (registration order)

# A state is under-resolved when its coefficient tail does not decay (geometry.TAIL_TOL) *or*
# its energy's estimated relative discretisation error exceeds E_ERROR_TOL (issue 23: at
# α = 256, C = 0.3, ε = 0.004, N_mode 256 the peanut's E_error is 1.65e-3, true 1.69e-3, with a
# tail ratio of 0.0024 < 0.01).  1e-4: the solve table prints E to five digits, and an error
# above 1e-4 changes them; it is 100× the default --rtol of --nmode auto.
E_ERROR_TOL = 1e-4

# -- issue 23: a certificate that survives refinement ----------------------------------------
# A minimum's verdict is re-checked at REFINE_FACTOR·N_mode (the state prolonged, re-projected,
# solved there from itself with no saddle escape, then certified: the census's resolution check) when
# its smallest reduced eigenvalue is small enough that the discretisation may have its sign:
#
#     min_eig < max(REFINE_EIG, REFINE_REL·‖∇²L‖, REFINE_ERR·E_error·‖∇²L‖)
#
# (‖∇²L‖ the certificate's scale, max|diag ∇²L|).  REFINE_EIG = 0.05 is the old resolution
# check's threshold (grid-pinned N = 6 polygons at 2.6e-3, genuine minima at ε = 0.05 ≳ 0.05).
# The other two terms scale with the problem: an eigenvalue is a second derivative, perturbed
# by the truncation at least as much, relatively, as E (E_error is relative), so an eigenvalue
# below E_error·‖∇²L‖ is not resolved to its own size.  REFINE_ERR = 1: the α = 1024, C = 0.43,
# κ0 = 0 peanut at N_mode 32 (min_eig 0.0568, E_error 1.36e-5, ‖∇²L‖ ≈ 9.26e3: 0.0568 < 0.126)
# is a saddle at 48–128 modes (−2e-4).  REFINE_REL = 1e-6 catches an eigenvalue at round-off
# distance from zero where E_error is not known (docs/numerics.md, "A certificate that survives
# refinement", has the measured cost).
REFINE_FACTOR = 2
REFINE_EIG = 0.05
REFINE_REL = 1e-6
REFINE_ERR = 1.0
# same N and E within REFINE_DE·max(1, |E|): the state stayed (the old resolution check's 1e-3:
# confirmed branches of the (α, C) census moved ≤ 1.8e-5 at ε = 0.05, rejected ones ≥ 1e-2)
REFINE_DE = 1e-3


def moved_floor(E: float) -> float:
    """The energy below which a re-check of a minimum of energy E has already moved.

    The Newton iteration descends E along the constraint set (Armijo; E rises by at most
    ~1e-13·|E| a step, ``core.newton.EnergyBelow``), so a re-solve whose energy falls below
    E − REFINE_DE·max(1, |E|) − 1e-10·max(1, |E|) ends more than REFINE_DE below E wherever it
    converges: a minimum it reaches is "moved" (``refined_outcome``).  It is stopped there and
    reported "moved" whatever it would have reached — also where the rest of the run would have
    ended on a saddle ("saddle") or failed ("failed"): either way the branch is not confirmed,
    and it has left the state.  The 1e-10 margin is 5× the Armijo slack of the ≤ 200 steps a
    run takes (200 × 1e-13), as ``EnergyBelow`` asks (issue 25: on the paper's (α, C) census
    the resolution check's grid-pinned N = 6 polygons took 30–84 Newton steps at 2·N_mode to
    slide to N = 4; the stop saves a fifth of the check's steps).

    Parameters
    ----------
    E : float
        The minimum's energy at its own resolution.

    Returns
    -------
    float
    """
    return E - (REFINE_DE + 1e-10) * max(1.0, abs(E))


class Refined(NamedTuple):
    """The certificate of a minimum re-evaluated at a finer resolution (``refine``).

    status is "confirmed" (converged there, same N, E within REFINE_DE, a minimum), "saddle"
    (converged, not a minimum), "moved" (a minimum elsewhere: other N or E; or stopped once its
    energy fell below ``moved_floor``, N None, E where it stopped, min_eig NaN) or "failed" (not
    converged); ``stable`` is True for "confirmed" only.
    """

    nmode: int
    nx: int
    status: str
    stable: bool
    min_eig: float
    N: int | None
    E: float
    wall_s: float


@dataclass
class Solution:
    """A minimisation outcome with its certificate and classification."""

    params: Params
    result: Result
    stable: bool
    min_eig: float
    escapes: int
    info: Info  # classify(): N, morphology, self_intersect, tail_ratio, under_resolved, ...; the certificate's flags
    wall_s: float
    solver: str
    refined: Refined | None = None  # the certificate at a finer resolution, where it was re-checked
    rungs: tuple[int, ...] = ()  # --nmode auto: every N_mode solved at, in order (core.auto)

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
        """One flat row: the record's summary fields (``core.record``: the resolution, N,
        morphology, E and its parts, certificate, residuals, flags, work, status as a plain str),
        NaN for a number not computed.

        Returns
        -------
        dict
        """
        return record.values(self, record.SUMMARY)


def minimise(
    p: Params,
    x0: np.ndarray,
    solver: str = "newton",
    tol: float = 1e-8,
    prob: Problem | None = None,
    pin_shift: bool = True,
    deflate: Sequence[np.ndarray] = (),
    stop: EarlyStop | None = None,
    kick: tuple[int, float] | None = None,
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
    pin_shift : bool
        False: no phase condition on the σ-shift and the full KKT residual tested (where the
        discrete problem breaks the shift symmetry).
    deflate : sequence of ndarray
        Known solutions to deflate (``core.deflation``; solver newton only).
    stop : EarlyStop, optional
        An early-stop test for the plain Newton iteration (``newton_sqp``'s ``stop``; with
        ``deflate``, for its plain phase); ignored by the other solvers.
    kick : (k, a), optional
        With ``deflate``: the kick c → c + a cos kσ of a start that is a known solution.

    Returns
    -------
    Result
    """
    prob = prob or Problem(p)
    if len(deflate):
        return deflated_newton(prob, x0, tol, deflate, kick, pin_shift, stop=stop if solver == "newton" else None)
    if stop is not None and solver == "newton":
        return newton_sqp(prob, x0, tol, pin_shift=pin_shift, stop=stop)
    return get_solver(solver).runner(pin_shift)(prob, x0, tol)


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
    estimate_error: bool = True,
    deflate: Sequence[np.ndarray] = (),
    stop: EarlyStop | None = None,
    kick: tuple[int, float] | None = None,
    refine: bool = True,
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
    estimate_error : bool
        Put ``E_error`` (``core.errorest``: the relative discretisation error of E) in
        ``info`` for a converged result (NaN otherwise); it costs ~0.1–0.2 of a solve.
    deflate : sequence of ndarray
        Known solutions to deflate in the first minimisation (Farrell et al. 2015,
        ``core.deflation``: deflated steps leave them, the plain solver finishes; solver
        newton only).  The re-minimisations after it (saddle escapes, the unpinned shift) are
        plain: they start where the deflation already left the known states.  What it
        returns is certified and classified like any other solve.
    stop : EarlyStop, optional
        Early duplicate detection for the first minimisation (solver newton; with ``deflate``
        its plain phase):
        when it fires the result has status ``duplicate`` and is neither certified, escaped,
        classified (N is None) nor error-estimated.  Saddle escapes run without it.
    kick : (k, a), optional
        With ``deflate``: how a start that is one of the deflated states is kicked off it
        (``core.deflation.kick_start``; default ``KICKS[0]``).
    refine : bool
        Re-check a minimum's certificate at REFINE_FACTOR·N_mode where ``needs_refinement``
        says its smallest eigenvalue may owe its sign to the discretisation (``refine``): the
        verdict there is ``Solution.refined``; ``stable`` stays this resolution's verdict.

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
    res = minimise(p, x0, solver, tol, prob, deflate=deflate, stop=stop, kick=kick)
    if res.status == Status.DUPLICATE:  # a known branch's basin: nothing more to learn here
        res.nfev, res.njev, res.nhev = prob.nfev, prob.njev, prob.nhev
        info: Info = {"N": None, "morphology": None, "E_error": float("nan")}
        return Solution(p, res, False, float("nan"), 0, info, time.perf_counter() - t0, solver)
    escapes = 0
    stable, min_eig = False, float("nan")
    # -- issue 9: the σ-shift kept where the discrete problem breaks the symmetry ------------
    pin = True  # Newton pins the step's phase while the problem is shift symmetric
    cert = None
    while res.success and certify:
        cert = certificate(prob, res.x, res.lam)
        if cert.shift_kept and pin and cert.shift is not None:
            # the shift is a real direction of this discrete problem: every later minimisation
            # converges along it too, and a point not stationary along it is not converged
            pin = False
            if cert.shift.kkt_shift > kkt_tol(tol, cert.scale, res.x):
                if get_solver(solver).unpinned is not None:
                    res = minimise(p, res.x, solver, tol, prob, pin_shift=False)
                else:  # a solver that cannot converge along the shift: honestly not converged
                    res.status = Status.NOT_CONVERGED
                    res.message += f" (KKT along the σ-shift {cert.shift.kkt_shift:.1e}: symmetry broken)"
                continue
        stable, min_eig = cert.stable, cert.min_eig
        # a negative eigenvalue within the tolerance still gets an escape attempt (only
        # round-off zeros, above −EIG_FLOOR·‖∇²L‖, do not)
        if (stable and min_eig >= -EIG_FLOOR * cert.scale) or escapes >= max_escapes:
            break
        escapes += 1
        pushed = _escape(prob, res, cert.direction, solver, tol, pin)
        if pushed is None:  # neither side leads lower: the saddle is what this start gives
            break
        res = pushed
    info = cast(Info, geometry.classify(res.x, p) if np.all(np.isfinite(res.x)) else {"N": -1, "morphology": "failed"})
    sm = cert.shift if cert is not None else None
    info["shift_asymmetry"] = float(sm.value) if sm is not None else float("nan")
    # aliased: below the 3/2 rule, or the shift symmetry measurably broken at the state
    info["aliased"] = bool(not p.dealiased or (sm is not None and sm.broken))
    info["marginal"] = bool(cert is not None and stable and min_eig < -EIG_FLOOR * cert.scale)
    info["eig_tol"] = float(cert.tol) if cert is not None else float("nan")
    info["shift_kept"] = bool(cert is not None and cert.shift_kept)  # the certificate kept the shift direction
    info["E_error"] = float("nan")
    if estimate_error and res.success:
        est = error_estimate(res.x, p, res.energies["E"])
        set_error(info, est.E_error)
        info["E_error_nmode"] = est.nmode_fine
    if not res.success:
        stable = False
    refined = None
    if refine and stable and cert is not None and needs_refinement(min_eig, cert.scale, info["E_error"]):
        refined = refine_certificate(p, res.x, info.get("N"), res.energies["E"], solver, tol)
    # a result total count covers all escapes: take them from the shared problem counters
    res.nfev, res.njev, res.nhev = prob.nfev, prob.njev, prob.nhev
    return Solution(p, res, stable, min_eig, escapes, info, time.perf_counter() - t0, solver, refined)


def set_error(info: Info, E_error: float) -> None:
    """Record a state's E_error in its ``info``, and flag it ``under_resolved`` when E_error > E_ERROR_TOL.

    Parameters
    ----------
    info : Info
        The solution's classification (its tail-based ``under_resolved`` kept when set).
    E_error : float
        The relative discretisation error of E (``core.errorest``; NaN: not estimated).
    """
    info["E_error"] = float(E_error)
    info["under_resolved"] = bool(info.get("under_resolved", False) or E_error > E_ERROR_TOL)


def needs_refinement(min_eig: float, scale: float, E_error: float = float("nan"), floor: float = REFINE_EIG) -> bool:
    """Whether a minimum's smallest eigenvalue is small enough to be re-checked at a finer resolution.

    min_eig < max(floor, REFINE_REL·scale, REFINE_ERR·E_error·scale) (the comment on the
    constants says why); an E_error not estimated (NaN) drops its term, and so does a scale
    not known (NaN).

    Parameters
    ----------
    min_eig : float
        The certificate's smallest reduced eigenvalue.
    scale : float
        Its Hessian scale, max|diag ∇²L| (``Certificate.scale``).
    E_error : float
        The relative discretisation error of E (NaN: unknown).
    floor : float
        The absolute threshold (REFINE_EIG; the census's ``verify_eig``).

    Returns
    -------
    bool
    """
    bound = floor
    if np.isfinite(scale):
        bound = max(bound, REFINE_REL * scale)
        if np.isfinite(E_error):
            bound = max(bound, REFINE_ERR * E_error * scale)
    return bool(min_eig < bound)


def refine_certificate(
    p: Params,
    x: np.ndarray,
    N: int | None,
    E: float,
    solver: str = "newton",
    tol: float = 1e-8,
    factor: int = REFINE_FACTOR,
) -> Refined:
    """The certificate of a minimum x at factor·N_mode (and factor·nx).

    x is prolonged (zero-padded) and solved there from itself with no saddle escape (the
    Newton iteration from a resolved state converges in a few steps), then certified; the
    outcome is read as in ``Refined`` (``refined_outcome``).

    Parameters
    ----------
    p : Params
        The parameters x solves.
    x : ndarray
        A certified minimum at p.
    N : int or None
        Its interface count.
    E : float
        Its energy at p.
    solver : str
        A name in ``SOLVERS``.
    tol : float
        KKT tolerance.
    factor : int
        The refinement factor of N_mode and nx.

    Returns
    -------
    Refined
    """
    t0 = time.perf_counter()
    xf, q = prolong(x, p, factor * p.nmode, factor * p.nx)
    # the census's resolution check: a plain solve from the prolonged state, no saddle escape
    # (the question is whether it stays put), no error estimate, no refinement of its own;
    # stopped once it has moved (``moved_floor``)
    stop = EnergyBelow(moved_floor(E)) if np.isfinite(E) else None
    sol = solve(q, xf, solver, tol, max_escapes=0, estimate_error=False, refine=False, stop=stop)
    return refined_outcome(sol, N, E, time.perf_counter() - t0)


def refined_outcome(sol: Solution, N: int | None, E: float, wall_s: float | None = None) -> Refined:
    """A finer-resolution re-solve of a minimum (N, E) read as a ``Refined`` verdict.

    Parameters
    ----------
    sol : Solution
        The re-solve at the finer resolution.
    N : int or None
        The minimum's interface count at its own resolution.
    E : float
        Its energy there.
    wall_s : float, optional
        The re-check's wall time (default the re-solve's).

    Returns
    -------
    Refined
    """
    q = sol.params
    w = sol.wall_s if wall_s is None else wall_s
    if sol.result.status == Status.DUPLICATE:  # stopped below ``moved_floor``: moved, end not computed
        return Refined(q.nmode, q.nx, "moved", False, float("nan"), None, float(sol.E), w)
    if not sol.result.success:
        return Refined(q.nmode, q.nx, "failed", False, float(sol.min_eig), None, float("nan"), w)
    Nf = sol.info.get("N")
    if not sol.stable:
        st = "saddle"
    elif Nf == N and abs(sol.E - E) <= REFINE_DE * max(1.0, abs(E)):
        st = "confirmed"
    else:
        st = "moved"
    return Refined(q.nmode, q.nx, st, st == "confirmed", float(sol.min_eig), Nf, float(sol.E), w)


def _escape(
    prob: Problem,
    res: Result,
    d: np.ndarray,
    solver: str,
    tol: float,
    pin: bool = True,
) -> Result | None:
    """Re-minimise from res.x pushed along ±d (scaled to a c-change of ESCAPE_DC on the grid)."""
    o = prob.o
    dc = np.max(np.abs(o.B @ d[2 * o.nc :]))
    s = ESCAPE_DC / max(dc, 1e-3)
    best = None
    starts = [_push(prob, res.x, sign * d, s) for sign in (1.0, -1.0)]
    (x0, ok0), (x1, ok1) = starts
    if ok0 and ok1 and match(x1, x0, o.nc).distance <= MIRROR_RTOL * max(1.0, float(np.linalg.norm(x0))):
        # the two starts are images of each other under O(2) (a symmetric saddle whose unstable
        # direction the symmetry reverses): the Newton iteration is equivariant, so the second
        # side's run would be the image of the first's, ending on the same state — run one
        starts = starts[:1]
    for xt, ok in starts:
        if not ok:
            continue
        # the second side can only win by ending above the first side's minimum (its E), and E
        # does not rise along a plain Newton run beyond 1e-13·|E| a step: once it is 1e-9·|E|
        # below, it is stopped (issue 14: this side often runs 70 steps into a deeper basin),
        # and the choice is the one the full run gives (escapes are plain, deflation or not).
        # It is also stopped once it comes within NEAR_RTOL of the first side's minimum after a
        # pure Newton step: that is the minimum's basin (core.distance), so it would end on the
        # same state, which cannot replace the first side.  On the paper's (α, C) plane 102 of the
        # 109 second sides that ran to convergence ended there (within 2.3e-6 modulo O(2),
        # 5,267 Newton steps); the first side's copy is now kept where the second's used to win
        # by round-off in E
        stop: EarlyStop | None = None
        if best is not None:
            Eb = best.energies["E"]
            stop = FirstOf(
                EnergyBelow(Eb - 1e-9 * max(1.0, abs(Eb))), NearKnown([best.x], ["the first side's minimum"], o.nc)
            )
        r = minimise(prob.p, xt, solver, tol, prob, pin_shift=pin, stop=stop)
        # of the two sides keep the nearest minimum (smallest energy drop): the saddle's own
        # neighbourhood, not the deepest basin somewhere else (the sweep finds those anyway)
        if (
            r.success
            and r.energies["E"] < res.energies["E"] - 1e-12 * abs(res.energies["E"])
            and (best is None or r.energies["E"] > best.energies["E"])
        ):
            best = r
    return best


def _push(prob: Problem, x: np.ndarray, d: np.ndarray, s: float) -> tuple[np.ndarray, bool]:
    """The start of one escape side: x + s·d projected onto g = 0; False when that fails or h ≤ 0."""
    xt, ok = project(prob, x + s * d)
    return xt, bool(ok and prob.min_h(xt) > 0)
