"""Deflated Newton SQP: push a start away from solutions already known (Farrell, Birkisson &
Funke, SIAM J. Sci. Comput. 37 (2015) A2026), then minimise the energy from where it lands.

The KKT residual F(x) = P(∇E − Jᵀλ) (feasible path, so g = 0 throughout) is multiplied by
the shifted deflation operator

    M(x) = Π_i (d(x, r_i)^−p + σ)

over the known solutions r_i, with d the distance modulo the O(2) symmetry of the discrete
problem (``core.distance``: σ-shift and reversal), so every image of a known branch is
deflated too.  M F has the roots of F except the r_i (for p ≥ 1 it stays away from 0 near
them), and far from every r_i it is σ^n·F.  Newton's step for M F is the undeflated step δ
scaled (Sherman–Morrison on M J + F ∇Mᵀ):

    δ_M = τ δ,   τ = 1 / (1 − ∇(log M)·δ),

so the factorisation of the plain step is reused; near a known root τ ≈ 1/(1 − p) < 0 sends
the iterate away from it.  The line search asks for a decrease of M·‖F‖ (E is no merit
any more: leaving a known minimum raises it).  ∇d = (x − g* r)/d at the nearest image g* r
(envelope theorem: the minimisation over the group is stationary there).

**Hybrid.**  Residual-merit Newton on an energy landscape is drawn to saddles, to stalls of
the merit (measured at the Table 1 point: the deflated iteration from the kicked circle
stalls at d ≈ 0.4–0.5 with KKT ≈ 5) and to the h → 0 singularity (the old fully deflated
solve ended there).  So deflation is used only to *leave* the known roots: the deflated
iteration runs while the iterate is within ``RADIUS`` of some known root (at most
``MAX_DEFLATED`` iterations), with an absolute floor ``H_FLOOR`` on h and a trust radius
``TRUST`` on the step; from wherever it stops the plain energy-descent Newton SQP (E as the
merit, robust, ends at minima) finishes.  What that returns may be a known root again: the
caller's duplicate test (same N and E, or distance modulo symmetry) says so; deflation never
relabels.

A start that *is* a known root (d < KICK_RADIUS) is first kicked along a c-mode,
c → c + a cos kσ (``KICKS``: the seeds' shapes, k = 1, 2, 3 for N = 2, 4, 6, a = ±KICK_C;
deterministic), and projected back onto g = 0.  For a uniform root the ± kicks of one k are
images of each other under the σ-shift by π/k, so only one sign is tried (``kicks_for``).

A deflated solve can converge to any stationary point: ``core.solve.solve(..., deflate=...)``
certifies, escapes and classifies what it returns exactly like any other solve.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .distance import match
from .newton import EarlyStop, newton_sqp, project
from .problem import Problem
from .result import Result, Status
from .state import resample

# The constants below were measured with ``deflated_search`` from the circle seed alone at
# the Table 1 point (N_mode 32), one change at a time from these values, which find the
# N = 0, 2 and 4 minima in 16 solves (387 Newton iterations in all):
# p = 2 (Farrell et al.'s default) and σ = 1 (the common default, DESIGN-NOTES).  Both matter:
# σ = 0.1, σ = 10 and p = 3 each found the N = 0 minimum only (every kick fell back onto it)
POWER = 2.0
SHIFT = 1.0
# the deflated iteration stops once the iterate is this far (modulo symmetry) from every
# known root, and the plain solver takes over.  Distinct minima at the Table 1 point are
# 1.74–2.45 apart (N = 0/2/4); 1 is about half of that.  0.5 and 2 found the same three
# minima (319 and 351 iterations)
RADIUS = 1.0
# … or after this many deflated iterations (the merit can stall at d ≈ 0.2–0.5, see the
# module docstring): 8 and 30 found the same three minima (252 and 485 iterations)
MAX_DEFLATED = 15
# an absolute floor on h for the deflated steps (the fraction-to-boundary rule of the plain
# solver alone let them pinch the filament, h → 0): most minima at β = 20 have h within a
# factor ~3 of 1 (the uniform state at the Table 1 point: h ≈ 0.45); for a start already
# below it the floor is half the start's smallest h (``deflated_newton``).  A floor of 0.1
# found an N = 6 minimum as well, in 22 solves and 635 iterations
H_FLOOR = 0.25
# a trust radius on a deflated step (Euclidean norm of the coefficient change): |τ| can be
# large where 1 − ∇log M·δ → 0.  0.5 found the same three minima (309 iterations); 0.1 only
# the N = 0 one (the steps too short to leave before the merit stalls)
TRUST = 0.25
# a start this close (modulo symmetry) to a known root is that root: F = 0 there and the
# deflated step 0·∞ is undefined, so the start is first kicked
KICK_RADIUS = 1e-4
# c → c + a cos kσ, k = 1, 2, 3, a = ±KICK_C.  Measured at the Table 1 point (N_mode 32): from
# the circle (circle deflated) k = 1, a = 0.05 reached N = 2 where a = 0.2 fell back (the
# deflated iteration stalls sooner); from N = 2 (both deflated) k = 3, a = −0.05 reached N = 4.
# The softest reduced-Hessian modes of the circle are curvature modes (c hardly moves): the
# plain solver pushed along them by up to 0.8 went back to the circle every time
KICK_C = 0.05
KICKS: tuple[tuple[int, float], ...] = tuple((k, s * KICK_C) for k in (1, 2, 3) for s in (1.0, -1.0))


@dataclass
class Deflation:
    """The deflation operator M(x) = Π_i (d(x, r_i)^−p + σ) over the known states r_i.

    Parameters
    ----------
    roots : sequence of ndarray
        The known solutions (any N_mode: resampled to ``nc`` coefficients per field).
    nc : int
        Coefficients per field of the problem, 2·N_mode + 1.
    power : float
        p > 0.
    shift : float
        σ ≥ 0 (σ = 0 is the unshifted operator, which shrinks every residual far away).
    reversal : bool
        Deflate the reversed images too (False: modulo the σ-shift only).
    radius : float
        ``leave`` is true once every known root is at least this far.
    h_floor : float
        ``max_step`` keeps h ≥ h_floor on the grid.
    trust : float
        ``max_step`` keeps ‖t·p‖ ≤ trust.
    """

    roots: Sequence[np.ndarray]
    nc: int
    power: float = POWER
    shift: float = SHIFT
    reversal: bool = True
    radius: float = RADIUS
    h_floor: float = H_FLOOR
    trust: float = TRUST
    _r: list[np.ndarray] = field(default_factory=list, init=False, repr=False)
    # the last state's terms: the Newton iteration asks for log M, ∇log M (the step factor) and
    # the nearest root (leave) at the same iterate, each a matching over the O(2) images
    _last: tuple[np.ndarray, list] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.power > 0:
            raise ValueError(f"deflation power must be > 0, got {self.power!r}")
        if not self.shift >= 0:
            raise ValueError(f"deflation shift must be >= 0, got {self.shift!r}")
        nmode = (self.nc - 1) // 2
        self._r = [
            np.asarray(r, float)
            if np.size(r) == 3 * self.nc
            else resample(np.asarray(r, float), np.size(r) // 3, nmode)
            for r in self.roots
        ]

    def _terms(self, x: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """(d_i, x − g*r_i) for every root (the last state's kept: see ``_last``)."""
        if self._last is not None and np.array_equal(self._last[0], x):
            return self._last[1]
        out = []
        for r in self._r:
            m = match(x, r, self.nc, self.reversal)
            out.append((max(m.distance, 1e-300), x - m.image))
        self._last = (np.array(x, float), out)
        return out

    def log_m(self, x: np.ndarray) -> float:
        """log M(x).

        Parameters
        ----------
        x : ndarray
            State.

        Returns
        -------
        float
        """
        return float(sum(np.log(d**-self.power + self.shift) for d, _ in self._terms(x)))

    def grad_log_m(self, x: np.ndarray) -> np.ndarray:
        """∇ log M(x) = Σ_i −p d_i^(−p−2) (x − g*r_i) / (d_i^−p + σ).

        Parameters
        ----------
        x : ndarray
            State.

        Returns
        -------
        ndarray
        """
        gr = np.zeros_like(np.asarray(x, float))
        for d, v in self._terms(x):
            dp = d**-self.power
            gr -= (self.power * dp / (d * d * (dp + self.shift))) * v
        return gr

    def nearest(self, x: np.ndarray) -> float:
        """min_i d(x, r_i) (inf with no roots).

        Parameters
        ----------
        x : ndarray
            State.

        Returns
        -------
        float
        """
        return min((d for d, _ in self._terms(x)), default=float("inf"))

    def max_step(self, prob: Problem, x: np.ndarray, p: np.ndarray) -> float:
        """The largest t with h + t·Δh ≥ h_floor on the grid and ‖t·p‖ ≤ trust.

        Parameters
        ----------
        prob : Problem
            The program (its grid operators).
        x : ndarray
            The iterate.
        p : ndarray
            The (deflated) step.

        Returns
        -------
        float
        """
        nc = prob.o.nc
        h, dh = prob.o.B @ x[:nc], prob.o.B @ p[:nc]
        t = float("inf")
        neg = dh < 0
        if np.any(neg):
            t = float(np.min(np.maximum(h[neg] - self.h_floor, 0.0) / -dh[neg]))
        pn = float(np.linalg.norm(p))
        if pn > self.trust:
            t = min(t, self.trust / pn)
        return t

    def leave(self, x: np.ndarray) -> bool:
        """Whether every known root is at least ``radius`` from x (modulo symmetry).

        Parameters
        ----------
        x : ndarray
            The accepted iterate.

        Returns
        -------
        bool
        """
        return self.nearest(x) >= self.radius

    def factor(self, x: np.ndarray, p: np.ndarray) -> float:
        """τ = 1 / (1 − ∇(log M)·p): the deflated Newton step is τ·p (module docstring).

        Parameters
        ----------
        x : ndarray
            The iterate.
        p : ndarray
            The undeflated step.

        Returns
        -------
        float
        """
        if not self._r:
            return 1.0
        den = 1.0 - float(self.grad_log_m(x) @ p)
        # den → 0 is a step to infinity along p; cap |τ| (the step caps of the solver then
        # shorten it further)
        if abs(den) < 1e-8:
            den = 1e-8 if den >= 0 else -1e-8
        return 1.0 / den


def deflated_newton(
    prob: Problem,
    x0: np.ndarray,
    tol: float,
    roots: Sequence[np.ndarray],
    kick: tuple[int, float] | None = None,
    pin_shift: bool = True,
    max_iter: int = 200,
    stop: EarlyStop | None = None,
) -> Result:
    """Leave the known ``roots`` by deflated Newton SQP steps, then minimise E plainly (the
    hybrid of the module docstring).

    Parameters
    ----------
    prob : Problem
        The program.
    x0 : ndarray
        Start.  If it lies on a known root it is kicked first (``kick``).
    tol : float
        KKT tolerance (on the undeflated residual: a root of M F is a root of F).
    roots : sequence of ndarray
        The known solutions; none gives the plain solver.
    kick : (k, a), optional
        The kick c → c + a cos kσ for a start on a root (default ``KICKS[0]``).
    pin_shift : bool
        As for ``newton_sqp``.
    max_iter : int
        Iteration limit of the plain phase.
    stop : EarlyStop, optional
        An early-stop test for the plain phase only (``newton_sqp``'s ``stop``; the sweep's
        ``core.distance.NearKnown`` on the deflated states: a plain phase that runs back
        into a known state's basin ends as ``duplicate`` instead of converging onto it).

    Returns
    -------
    Result
        The plain phase's result (its ``nit`` counts the deflated iterations too); the
        deflated phase's if it converged on its own or left no feasible state.
    """
    if len(roots) == 0:
        return newton_sqp(prob, x0, tol, max_iter, pin_shift, stop=stop)
    defl = Deflation(roots, prob.o.nc, radius=RADIUS, h_floor=H_FLOOR, trust=TRUST)
    x0 = kick_start(prob, x0, defl, kick)
    # a start with h below the floor somewhere (the uniform minima at α = 1024, C ≤ 0.19 have
    # h = 0.11–0.2) keeps the fraction-to-boundary rule's half of its own h instead
    defl.h_floor = min(H_FLOOR, 0.5 * prob.min_h(x0))
    if defl.leave(x0):  # out of every root's reach already: nothing to deflate
        return newton_sqp(prob, x0, tol, max_iter, pin_shift, stop=stop)
    r1 = newton_sqp(prob, x0, tol, MAX_DEFLATED, pin_shift, deflation=defl)
    if r1.status == Status.CONVERGED or not np.all(np.isfinite(r1.x)) or prob.min_h(r1.x) <= 0:
        return r1
    r2 = newton_sqp(prob, r1.x, tol, max_iter, pin_shift, stop=stop)
    r2.nit += r1.nit
    r2.wall_s += r1.wall_s
    return r2


def kicks_for(x: np.ndarray, nc: int) -> tuple[tuple[int, float], ...]:
    """The kicks worth trying from the root x: ``KICKS``, one sign per k if x is uniform.

    Parameters
    ----------
    x : ndarray
        A known root.
    nc : int
        Coefficients per field.

    Returns
    -------
    tuple of (k, a)
    """
    X = np.asarray(x, float).reshape(3, nc)
    if float(np.max(np.abs(X[:, 1:]))) < 1e-10:  # uniform: invariant under every shift
        return tuple(kk for kk in KICKS if kk[1] > 0)
    return KICKS


def kick_start(prob: Problem, x0: np.ndarray, defl: Deflation, kick: tuple[int, float] | None = None) -> np.ndarray:
    """x0 itself, or, if it lies on a known root (d < KICK_RADIUS), x0 with c → c + a cos kσ
    projected back onto g = 0.

    Parameters
    ----------
    prob : Problem
        The program.
    x0 : ndarray
        Start.
    defl : Deflation
        The known roots.
    kick : (k, a), optional
        Mode and amplitude (default ``KICKS[0]``).

    Returns
    -------
    ndarray
    """
    x, ok = project(prob, x0)
    if not ok or defl.nearest(x) >= KICK_RADIUS:
        return x0
    k, a = KICKS[0] if kick is None else kick
    nc = prob.o.nc
    xk = x.copy()
    xk[2 * nc + k] += a  # the cos kσ coefficient of c
    xk, ok = project(prob, xk)
    return xk if ok and prob.min_h(xk) > 0 else x0
