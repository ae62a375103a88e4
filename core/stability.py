"""Stability certificate: the spectrum of the reduced Lagrangian Hessian.

At a KKT point x with multipliers λ, x is a strict local minimum on the constraint
manifold iff Zᵀ ∇²L Z is positive definite, Z an orthonormal basis of null(J).  The rigid
σ-shift σ → σ + a leaves E and g unchanged, so its generator t = (∂σ ĥ, ∂σ κ̂, ∂σ ĉ)
is an exact zero mode; it is removed by taking Z ⊥ t as well.  (For a uniform state
t = 0 and nothing is removed.)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

from .problem import Problem

# A state is a minimum when the smallest reduced eigenvalue is ≥ −EIG_TOL.  Converged
# states (KKT ≤ 1e-8) have eigenvalues accurate to ~1e-9, and the shallowest genuine saddle
# measured (the cosine-seeded N = 6 polygon at the Table point) sits at −1.6e-3: 1e-6 is
# three decades from each.  On the other side, "minimum" with 0 ≤ min_eig ≲ 1e-2 means
# weakly stable — such states are often grid-pinned (aliasing) rather than physical, and the
# sweep re-solves them at twice N_mode (SweepSettings.verify_eig).  α > 0 and β > 0 are
# required (Params) because α = 0 or β = 0 makes whole families of states degenerate.
EIG_TOL = 1e-6


class Certificate(NamedTuple):
    """The verdict of ``certificate``: smallest reduced eigenvalues, stability, lowest mode."""

    min_eig: float
    eigs: np.ndarray  # a few smallest eigenvalues, ascending
    stable: bool
    direction: np.ndarray  # unit vector in x-space along the lowest mode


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
        Number of smallest eigenvalues to return.

    Returns
    -------
    Certificate
        min_eig, eigs, stable (min_eig ≥ −EIG_TOL) and the unit direction of the lowest mode.
    """
    _, grad = prob.energy_grad(x)
    J = prob.jacobian(x)
    if lam is None:
        lam = prob.multipliers(grad, J)
    HL = prob.lagrangian_hess(x, lam)
    t = shift_generator(x, prob)
    A = J.T
    if np.linalg.norm(t) > 1e-10 * max(1.0, float(np.linalg.norm(x))):
        A = np.hstack([A, t[:, None]])
    # Zᵀ ∇²L Z by Householder reflections (LAPACK ormqr on both sides, O(k n²)) instead of
    # forming Z: 10x cheaper than two dense GEMMs at N_mode = 32
    k0 = A.shape[1]
    (qr, tau), _ = sla.qr(A, mode="raw", check_finite=False)
    n = HL.shape[0]
    M = sla.lapack.dormqr("L", "T", qr, tau, HL, n)[0]
    M = sla.lapack.dormqr("R", "N", qr, tau, M, n)[0]
    Hr = M[k0:, k0:]
    Hr = 0.5 * (Hr + Hr.T)
    k = min(k, Hr.shape[0])
    vals, vecs = sla.eigh(Hr, subset_by_index=[0, k - 1], check_finite=False)
    v = np.zeros((n, 1))
    v[k0:, 0] = vecs[:, 0]
    d = sla.lapack.dormqr("L", "N", qr, tau, v, 1)[0][:, 0]
    return Certificate(float(vals[0]), vals, bool(vals[0] >= -EIG_TOL), d / np.linalg.norm(d))
