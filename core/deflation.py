"""Deflated Newton SQP: push a start away from solutions already known (Farrell, Birkisson &
Funke, SIAM J. Sci. Comput. 37 (2015) A2026).

The KKT residual F(x) = P(∇E − Jᵀλ) (feasible path, so g = 0 throughout) is multiplied by
the shifted deflation operator

    M(x) = Π_i (d(x, r_i)^−p + σ)

over the known solutions r_i, with d the distance modulo the O(2) symmetry of the discrete
problem (``core.distance``: σ-shift and reversal), so every image of a known branch is
deflated too.  M F has the roots of F except the r_i (for p ≥ 1 it stays away from 0 near
them), and far from every r_i it is σ^n·F.  Newton's step for M F is the undeflated step δ
scaled (Sherman–Morrison on M J + F ∇Mᵀ):

    δ_M = τ δ,   τ = 1 / (1 − ∇(log M)·δ),

so the factorisation of the plain step is reused; near a known root τ < 0 sends the
iterate away from it.  The line search then asks for a decrease of M·‖F‖ (E is no merit
any more: leaving a known minimum raises it).  ∇d = (x − g* r)/d at the nearest image g* r
(envelope theorem: the minimisation over the group is stationary there).

A deflated solve can converge to any stationary point: ``core.solve.solve(..., deflate=...)``
certifies, escapes and classifies what it returns exactly like any other solve.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .distance import match
from .newton import newton_sqp, project
from .problem import Problem
from .result import Result
from .state import resample

# p = 2 (Farrell et al.'s default) and σ = 0.1, by measurement at the Table 1 point
# (N_mode 32, circle seed, circle deflated): σ = 1 puts the merit's stall ring d = σ^(−1/p)
# at d = 1, inside the circle's basin, and no new state was found (p = 2 and p = 3); σ = 0.3
# and 0.1 reached the N = 2 minimum in ~40 iterations
POWER = 2.0
SHIFT = 0.1
# a deflated iteration that has not converged by then is lost (it creeps along a stall of
# the merit); the N = 2 minimum above took 40-43 iterations
MAX_ITER = 80
# a start this close (modulo symmetry) to a known root is that root: F = 0 there and the
# deflated step 0·∞ is undefined, so the start is first kicked by a fixed pseudo-random
# perturbation of the non-constant c coefficients (std KICK_C/√j on the j-th, so the kick is
# smooth; the RNG seed is fixed, so a solve is deterministic) and projected back onto g = 0.
# Measured at the Table 1 point: a kick along the softest reduced-Hessian mode (a shape mode,
# c hardly changes there) only led the deflated iteration round the known minimum
KICK_RADIUS = 1e-4
KICK_C = 0.05
KICK_SEED = 20150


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
    """

    roots: Sequence[np.ndarray]
    nc: int
    power: float = POWER
    shift: float = SHIFT
    reversal: bool = True
    _r: list[np.ndarray] = field(default_factory=list, init=False, repr=False)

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
        """(d_i, x − g*r_i) for every root."""
        out = []
        for r in self._r:
            m = match(x, r, self.nc, self.reversal)
            out.append((max(m.distance, 1e-300), x - m.image))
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
    power: float = POWER,
    shift: float = SHIFT,
) -> Result:
    """The Newton SQP (``core.newton.newton_sqp``) with the known ``roots`` deflated.

    Parameters
    ----------
    prob : Problem
        The program.
    x0 : ndarray
        Start.
    tol : float
        KKT tolerance (on the undeflated residual: a root of M F is a root of F).
    roots : sequence of ndarray
        The known solutions; none gives the plain solver.
    power, shift : float
        p and σ of M.

    Returns
    -------
    Result
    """
    if len(roots) == 0:
        return newton_sqp(prob, x0, tol)
    defl = Deflation(roots, prob.o.nc, power, shift)
    x0 = kick(prob, x0, defl)
    return newton_sqp(prob, x0, tol, MAX_ITER, deflation=defl)


def kick(prob: Problem, x0: np.ndarray, defl: Deflation) -> np.ndarray:
    """x0 itself, or, if it lies on a known root (d < KICK_RADIUS), x0 with the fixed kick of
    the c coefficients (KICK_C, KICK_SEED) projected back onto g = 0.

    Parameters
    ----------
    prob : Problem
        The program.
    x0 : ndarray
        Start.
    defl : Deflation
        The known roots.

    Returns
    -------
    ndarray
    """
    x, ok = project(prob, x0)
    if not ok or min((d for d, _ in defl._terms(x)), default=np.inf) >= KICK_RADIUS:
        return x0
    nc = prob.o.nc
    rng = np.random.default_rng(KICK_SEED)
    xk = x.copy()
    xk[2 * nc + 1 :] += rng.normal(0.0, KICK_C, nc - 1) / np.sqrt(np.arange(1, nc))
    xk, ok = project(prob, xk)
    return xk if ok and prob.min_h(xk) > 0 else x0
