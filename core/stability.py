"""Stability certificate: the spectrum of the reduced Lagrangian Hessian.

At a KKT point x with multipliers λ, x is a strict local minimum on the constraint
manifold iff Zᵀ ∇²L Z is positive definite, Z an orthonormal basis of null(J).  The rigid
σ-shift σ → σ + a leaves E and g unchanged, so its generator t = (∂σ ĥ, ∂σ κ̂, ∂σ ĉ)
is an exact zero mode of the continuous problem; it is removed by taking Z ⊥ t as well, but
only while the discrete problem is shift symmetric at x to round-off (core.symmetry): when
quadrature aliasing or truncation breaks the symmetry the shift direction can carry negative
curvature (−0.11 at nx = 66 at the Table point) and is kept.  (For a uniform state t = 0 and
nothing is removed.)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from . import kernels as _k
from .problem import Problem
from .symmetry import ShiftMeasure, shift_measure

# A state is a minimum when the smallest reduced eigenvalue is ≥ −tol with tol = EIG_REL·‖∇²L‖
# (‖∇²L‖ taken as its largest |diagonal| entry, the scale every eigenvalue is computed
# against).  The eigenvalues of a converged state are perturbed by round-off (~1e-13‖∇²L‖)
# and by the KKT residual left (≤ 1e-8: eigenvalues accurate to ~1e-9 at ‖∇²L‖ ~ 1e3); the
# shallowest genuine saddle measured (the cosine-seeded N = 6 polygon at the Table point,
# ‖∇²L‖ ≈ 9e3) sits at −1.6e-3 = −1.7e-7‖∇²L‖.  1e-9 is the old absolute 1e-6 at the paper's
# scale (‖∇²L‖ ~ 1e3) and shrinks with the problem: at α = 0.03 (‖∇²L‖ ≈ 63) tol is 6e-8, so
# min_eig = −8.9e-7 is a saddle (an absolute 1e-6 called it a minimum).  A negative eigenvalue
# within the tolerance still gets an escape attempt (core.solve).  On the other side,
# "minimum" with 0 ≤ min_eig ≲ 1e-2 means weakly stable — such states are often grid-pinned
# (aliasing) rather than physical, and the sweep re-solves them at twice N_mode
# (SweepSettings.verify_eig).  α > 0 and β > 0 are required (Params) because α = 0 or β = 0
# makes whole families of states degenerate.
EIG_REL = 1e-9
EIG_TOL = 1e-6  # the old absolute tolerance, kept for callers that print it
# eigenvalues above −EIG_FLOOR·‖∇²L‖ are round-off zeros (~500 ulp): no escape is tried from them
EIG_FLOOR = 1e-13


# the lowest eigenpair of a positive definite reduced Hessian by Lanczos (kernels.lowest_eig_spd)
# instead of LAPACK's eigh, whose tridiagonalisation alone is 1.1 ms at n = 190 (N_mode 32).
# Lanczos on H⁻¹ converges to 1/λ₁ in 12 steps at the acorn and peanut (λ₂/λ₁ ≈ 2 and 1.3) and
# 6 at the N = 6 polygon; the circle's lowest eigenvalue, a degenerate pair 0.6 % below the
# next, takes 26 (0.99 ms, against eigh's 0.94).  A spectrum that needs more than LANCZOS_STEPS
# takes the dense path, as does every matrix not provably positive definite
LANCZOS_STEPS = 32
_STARTS: dict[int, np.ndarray] = {}


def _lanczos_start(m: int) -> np.ndarray:
    """A fixed start vector per size (seeded): the certificate is the same on every run."""
    if m not in _STARTS:
        _STARTS[m] = np.random.default_rng(20261216).standard_normal(m)
    return _STARTS[m]


def lowest_spd(Hr: np.ndarray, tol: float) -> tuple[float, np.ndarray] | None:
    """The smallest eigenvalue and unit eigenvector of Hr, proved positive; None if not proved.

    ``kernels.lowest_eig_spd`` with residual tolerance ``tol`` and margin ``tol``: the value is
    then the Rayleigh quotient θ of a vector with ‖Hr v − θv‖ ≤ tol, so λ₁ ≤ θ, and λ₁ > θ −
    ‖Hr v − θv‖ − tol ≥ θ − 2 tol is proved by a Cholesky factorisation of that shift.  In practice θ is
    λ₁ to ‖Hr v − θv‖²/gap, round-off (tests/test_stability_lanczos.py: within 1e-12 of eigh).
    None (the caller takes the dense eigh) without the kernels, for a matrix that is not
    positive definite, a Ritz pair not converged in LANCZOS_STEPS, or a bound not proved.

    Parameters
    ----------
    Hr : ndarray
        Symmetric, C-ordered.
    tol : float
        The certificate's eigenvalue tolerance (``eig_tol``).

    Returns
    -------
    (float, ndarray) or None
    """
    if not _k.active() or Hr.shape[0] < 2:
        return None
    code, theta, _, v, _ = _k.lowest_eig_spd(
        np.ascontiguousarray(Hr), _lanczos_start(Hr.shape[0]), LANCZOS_STEPS, tol, tol
    )
    return (float(theta), v) if code == 0 else None


def eig_tol(HL: np.ndarray) -> float:
    """Eigenvalue tolerance of the stability test for the Lagrangian Hessian HL.

    Parameters
    ----------
    HL : ndarray
        ∇²L at the state.

    Returns
    -------
    float
        EIG_REL · max|diag ∇²L| (see the comment on EIG_REL).
    """
    return EIG_REL * float(np.max(np.abs(np.diag(HL))))


class Certificate(NamedTuple):
    """The verdict of ``certificate``: smallest reduced eigenvalues, stability, lowest mode."""

    min_eig: float
    eigs: np.ndarray  # a few smallest eigenvalues, ascending (the lowest alone from lowest_spd)
    stable: bool
    direction: np.ndarray  # unit vector in x-space along the lowest mode
    tol: float = EIG_TOL  # the eigenvalue tolerance used (eig_tol)
    shift: ShiftMeasure | None = None  # symmetry measure at the state (core.symmetry)
    shift_kept: bool = False  # the shift direction was kept in the spectrum (symmetry broken)
    scale: float = float("nan")  # max|diag ∇²L|, the Hessian scale the tolerances are relative to


def shift_generator(x: np.ndarray, prob: Problem) -> np.ndarray:
    """The generator t = (∂σĥ, ∂σκ̂, ∂σĉ) of the rigid σ-shift, an exact zero mode of E and g.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    prob : Problem
        The problem (its operators).

    Returns
    -------
    ndarray
        t, same shape as x (zero for a uniform state).
    """
    Dc = prob.o.Dc
    return np.concatenate([Dc @ blk for blk in x.reshape(3, prob.o.nc)])


def certificate(prob: Problem, x: np.ndarray, lam: np.ndarray | None = None, k: int = 4) -> Certificate:
    """Stability certificate: the smallest eigenvalues of Zᵀ∇²L Z (module docstring).

    Parameters
    ----------
    prob : Problem
        The problem.
    x : ndarray
        A KKT point.
    lam : ndarray, optional
        Its multipliers (least-squares ones if omitted).
    k : int
        Number of smallest eigenvalues to return when the dense eigh runs (a provably positive
        definite reduced Hessian returns its lowest one alone, ``lowest_spd``).

    Returns
    -------
    Certificate
        min_eig, eigs, stable (min_eig ≥ −eig_tol) and the unit direction of the lowest mode.
        The shift direction t is removed from the null space of J only while the discrete
        problem is shift symmetric at x to round-off (``shift_measure(...).broken`` false);
        otherwise it is a real direction of the discrete problem and stays (``shift_kept``),
        so a negative curvature along it makes the state a saddle.
    """
    _, grad = prob.energy_grad(x)
    J = prob.jacobian(x)
    if lam is None:
        lam = prob.multipliers(grad, J)
    HL = prob.lagrangian_hess(x, lam)
    sm = shift_measure(x, prob.o, grad, J, lam, HL)
    tol = eig_tol(HL)
    t = shift_generator(x, prob)
    A = J.T
    keep = sm.broken
    if not keep and np.linalg.norm(t) > 1e-10 * max(1.0, float(np.linalg.norm(x))):
        A = np.hstack([A, t[:, None]])
    # Zᵀ ∇²L Z by Householder reflections (LAPACK ormqr on both sides, O(k n²)) instead of
    # forming Z: 10x cheaper than two dense GEMMs at N_mode = 32
    k0 = A.shape[1]
    (qr, tau), _ = sla.qr(A, mode="raw", check_finite=False)
    n = HL.shape[0]
    M = sla.lapack.dormqr("L", "T", qr, tau, HL, n)[0]
    M = sla.lapack.dormqr("R", "N", qr, tau, M, n)[0]
    if _k.active():  # the same ½(H + Hᵀ) in one compiled pass
        # dormqr returns M in Fortran order: Mᵀ is C-ordered, and ½(Hᵀ + H) is ½(H + Hᵀ) bit for bit
        Hr = _k.symmetric_part(M.T if M.flags.f_contiguous else np.ascontiguousarray(M), k0)
    else:
        Hr = M[k0:, k0:]
        Hr = 0.5 * (Hr + Hr.T)
    fast = lowest_spd(Hr, tol)
    v = np.zeros((n, 1))
    if fast is not None:  # positive definite, λ₁ proved to within tol: the lowest pair only
        vals = np.array([fast[0]])
        v[k0:, 0] = fast[1]
    else:
        k = min(k, Hr.shape[0])
        vals, vecs = sla.eigh(Hr, subset_by_index=[0, k - 1], check_finite=False)
        v[k0:, 0] = vecs[:, 0]
    d = sla.lapack.dormqr("L", "N", qr, tau, v, 1)[0][:, 0]
    return Certificate(
        float(vals[0]),
        vals,
        bool(vals[0] >= -tol),
        d / np.linalg.norm(d),
        tol,
        sm,
        keep,
        float(np.max(np.abs(np.diag(HL)))),
    )
