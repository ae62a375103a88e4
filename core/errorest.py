"""An estimate of the discretisation error of a solution's energy, and resolution ladders.

At a minimum the energy error from truncating at N modes is second order in the neglected
residual (DESIGN-NOTES, "An error estimate that is honest and cheap").  ``error_estimate``
prolongs the solution to M = factor·N modes (zero padding; quadrature nx_M = 4·M, de-aliased),
re-projects it onto the constraints at M and takes ``steps`` Newton steps there; the energy
drop from E_N to that finer-space energy estimates E(N) − E(∞) as long as M resolves the state:

    E_error = |E_N − E_M| / |E_M|.

``steps = 0`` measures only the quadrature (aliasing) part of the error, ``steps ≥ 1`` the
truncation part too.  ``benchmarks/error_estimate.py`` measures the variants against the true
error (a high-N_mode re-solve) over a zoo of hard cases; the default (factor 1.5, one step) is
the cheapest one within a factor 3 of the truth everywhere the truth exceeds 1e-10 (factor
1.5, one step: 0.74–1.00 of the truth over the zoo).
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from .energy import energy_parts
from .newton import newton_sqp, project
from .params import Params, default_nx
from .problem import Problem
from .state import resample

# The measured choice (benchmarks/error_estimate.py, 21 rows with true error > 1e-10: the
# Table point at N_mode 16–64, α = 64, ε = 0.02, 0.01, 0.005, branches N = 2 and 4):
#   re-projection only (steps 0)   E_error/true 4e-10 … 5e-4   (sees only aliasing: useless)
#   tail² model                    2e-3 … 2.1                  (9/21 within 3×)
#   M = 1.5N, 1 step               0.74 … 1.00   median cost 0.09× a solve
#   M = 2N, 1 step                 0.86 … 1.00   median cost 0.18× a solve
#   M = 2N, 2 steps                0.93 … 1.00   median cost 0.22× a solve
# All three Newton variants are within 3× everywhere; 1.5N with one step is the cheapest (one
# factorisation at 1.5N ≈ 3.4× one at N, against 8× at 2N) and still within 0.74× where 1.5N
# barely resolves the state (ε = 0.01 at N_mode 48, ε = 0.005 at 96).
FACTOR = 1.5
STEPS = 1


class ErrorEstimate(NamedTuple):
    """The estimate of E's relative discretisation error, with the finer space it came from."""

    E_error: float  # |E_N − E_M| / |E_M|
    E_fine: float  # the finer-space energy E_M
    nmode_fine: int
    status: str  # of the fine-space step(s): converged / max_iter / infeasible / ...
    wall_s: float


def prolong(x: np.ndarray, p: Params, nmode: int, nx: int | None = None) -> tuple[np.ndarray, Params]:
    """The state at another N_mode: coefficients zero-padded (or truncated), nx = 4·nmode by default.

    Parameters
    ----------
    x : ndarray
        State vector at p.nmode.
    p : Params
        Its parameters.
    nmode : int
        Target number of modes.
    nx : int, optional
        Target quadrature points (default ``default_nx(nmode)``).

    Returns
    -------
    (ndarray, Params)
        The resampled state (not re-projected) and the parameters at the new resolution.
    """
    q = p.with_(nmode=int(nmode), nx=nx if nx is not None else default_nx(int(nmode)))
    return resample(np.asarray(x, float), p.n_coef, q.nmode), q


def fine_nmode(nmode: int, factor: float = FACTOR) -> int:
    """The comparison resolution round(factor·nmode), at least nmode + 2.

    Parameters
    ----------
    nmode : int
        The solution's N_mode.
    factor : float
        The refinement factor (default 1.5, chosen by measurement: module docstring).

    Returns
    -------
    int
    """
    return max(int(round(factor * nmode)), nmode + 2)


def error_estimate(
    x: np.ndarray, p: Params, E: float | None = None, factor: float = FACTOR, steps: int = STEPS, nx: int | None = None
) -> ErrorEstimate:
    """Estimate the relative energy error of a solution from discretisation.

    Parameters
    ----------
    x : ndarray
        A solution at p (a converged state).
    p : Params
        Its parameters (N_mode, nx).
    E : float, optional
        Its energy at p (computed when not given).
    factor : float
        The finer resolution is M = round(factor·N_mode).
    steps : int
        Newton steps taken at M after the prolongation and the re-projection (0: re-projection only).
    nx : int, optional
        Quadrature points at M (default 4·M).

    Returns
    -------
    ErrorEstimate
        E_error = |E_N − E_M| / |E_M| and the bookkeeping; E_error is NaN when the prolonged
        state cannot be projected at M.
    """
    t0 = time.perf_counter()
    if E is None:
        E = energy_parts(x, p)["E"]
    M = fine_nmode(p.nmode, factor)
    xf, q = prolong(x, p, M, nx)
    prob = Problem(q)
    xf, ok = project(prob, xf)
    if not ok:
        return ErrorEstimate(float("nan"), float("nan"), M, "infeasible", time.perf_counter() - t0)
    status = "projected"
    if steps > 0:
        r = newton_sqp(prob, xf, max_iter=steps)
        xf, status = (
            r.x,
            ("converged" if r.status == "converged" else "stepped" if r.status == "max_iter" else r.status),
        )
        Ef = r.energies["E"]
    else:
        Ef = prob.energy(xf)
    err = abs(E - Ef) / max(abs(Ef), 1e-300)
    return ErrorEstimate(float(err), float(Ef), M, status, time.perf_counter() - t0)
