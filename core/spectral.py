"""Truncated real Fourier series on the material circle σ ∈ [0, 2π), and their operators.

A field is F(σ) = a0 + Σ_{n=1..N} (a_n cos nσ + b_n sin nσ)  (paper Sec. IV A); its
coefficient vector is ordered [a0, a1..aN, b1..bN] (length 2N+1).  Integrals are the
trapezoid rule on Nx uniform points σ_j = 2πj/Nx with weight w = 2π/Nx, which is exact for
trigonometric polynomials of degree < Nx.

Operators are built once per (N_mode, Nx) and cached (``ops(nmode, nx)``); every array they
hold is read-only.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@dataclass(frozen=True)
class Ops:
    """Read-only operators of the truncated Fourier basis for one (N_mode, Nx) (build with ``ops``).

    Parameters
    ----------
    nmode, nx : int
        Modes per field and quadrature points.
    sigma, w, freq, B, D, Dc, P, BT, A, dperm, dscale, gidx
        Grid, weight and matrices, as in the field comments.
    """

    nmode: int
    nx: int
    sigma: np.ndarray  # (Nx,) grid points
    w: float  # trapezoid weight 2π/Nx
    freq: np.ndarray  # (2N+1,) n of each basis function
    B: np.ndarray  # (Nx, 2N+1) basis on the grid: F = B @ a
    D: np.ndarray  # (Nx, 2N+1) σ-derivative on the grid: F' = D @ a
    Dc: np.ndarray  # (2N+1, 2N+1) derivative in coefficient space: D = B @ Dc
    P: np.ndarray  # (2N+1, Nx) grid -> coefficients (exact on the span): a = P @ F
    BT: np.ndarray  # (2N+1, Nx) contiguous transpose of B
    A: np.ndarray  # (Nx, Nx) antiderivative matrix: θ = A q (same map as antiderivative)
    dperm: np.ndarray  # M @ Dc == M[:, dperm] * dscale (Dc has one non-zero per column)
    dscale: np.ndarray
    gidx: np.ndarray  # (2, nc²) gather indices of gram() into [Re F, Im F, −Re F, −Im F]

    @property
    def nc(self) -> int:
        """Coefficients per field, 2·N_mode + 1."""
        return 2 * self.nmode + 1

    # -- transforms ----------------------------------------------------------------
    def to_grid(self, a: np.ndarray) -> np.ndarray:
        """F(σ_j) = B a (works on the last axis of a stack of coefficient vectors).

        Parameters
        ----------
        a : ndarray
            Coefficients, shape (..., nc).

        Returns
        -------
        ndarray
            Grid values, shape (..., Nx).
        """
        return a @ self.B.T

    def from_grid(self, F: np.ndarray) -> np.ndarray:
        """Coefficients of the trigonometric interpolant, truncated to N modes.

        Parameters
        ----------
        F : ndarray
            Grid values, shape (..., Nx).

        Returns
        -------
        ndarray
            Coefficients, shape (..., nc).
        """
        return F @ self.P.T

    # -- integration ---------------------------------------------------------------
    def antiderivative(self, q: np.ndarray, axis: int = 0) -> np.ndarray:
        """θ(σ_j) = ∫_0^{σ_j} q dσ', spectrally, for grid data q (along ``axis``).

        θ = q̂_0 σ + Σ_{k≠0} q̂_k (e^{ikσ} − 1)/(ik): the linear part (mean of q)·σ plus the
        periodic antiderivative of q − mean, shifted so θ(0) = 0 (SPEC §3; paper eq. theta).  The
        Nyquist mode (Nx even) has no resolved antiderivative and is dropped.

        Parameters
        ----------
        q : ndarray
            Grid data.
        axis : int
            The grid axis.

        Returns
        -------
        ndarray
            θ on the grid, same shape as q.
        """
        return _antiderivative(q, self.nx, axis)

    def gram(self, d: np.ndarray) -> np.ndarray:
        """S(d)_ij = Σ_x w d(x) φ_i(x) φ_j(x) = (Bᵀ diag(w d) B)_ij, for d of shape (Nx,) or (K, Nx).

        Toeplitz-plus-Hankel from one real FFT, F_k = Σ_x (w d/2) e^{−ikσ}: cos m cos n =
        ½[cos(m−n) + cos(m+n)] etc., so every entry is ±Re F ± Im F at m ± n (exact, since
        m + n ≤ 2N < Nx); two gathers with precomputed indices (_gram_index), 3x faster
        than the batched BLAS product Bᵀ((w d) B) at N_mode = 32.

        Parameters
        ----------
        d : ndarray
            Pointwise weights, shape (Nx,) or (K, Nx).

        Returns
        -------
        ndarray
            Shape (nc, nc) or (K, nc, nc).
        """
        d = np.asarray(d, dtype=float)
        F = np.fft.rfft((0.5 * self.w) * d, axis=-1)
        L = F.shape[-1]
        V = np.empty(d.shape[:-1] + (4 * L,))
        V[..., :L], V[..., L : 2 * L] = F.real, F.imag
        np.negative(V[..., : 2 * L], out=V[..., 2 * L :])
        S = np.take(V, self.gidx[0], axis=-1)
        S += np.take(V, self.gidx[1], axis=-1)
        return S.reshape(d.shape[:-1] + (self.nc, self.nc))

    def times_Dc(self, M: np.ndarray) -> np.ndarray:
        """M @ Dc without the dense product (Dc is a signed column permutation).

        Parameters
        ----------
        M : ndarray
            Shape (k, nc).

        Returns
        -------
        ndarray
            M @ Dc.
        """
        return M[:, self.dperm] * self.dscale

    def fine(self, m: int) -> np.ndarray:
        """The basis evaluated on m uniform points (for plotting and counting).

        Parameters
        ----------
        m : int
            Number of points.

        Returns
        -------
        ndarray
            Shape (m, nc).
        """
        return _fine_basis(self.nmode, m)


def _gram_index(nmode: int, nx: int) -> np.ndarray:
    """Indices for Ops.gram into V = [Re F_k, Im F_k, −Re F_k, −Im F_k] (k = 0..Nx/2 each).

    With C_k = Re F_k = Σ (w d/2) cos kσ and S_k = −Im F_k = Σ (w d/2) sin kσ:
    cos m·cos n = C_{m−n} + C_{m+n},  sin m·sin n = C_{m−n} − C_{m+n},
    cos m·sin n = S_{n+m} + S_{n−m};  F_{−k} = conj F_k folds k into 0..Nx/2.
    """
    L = nx // 2 + 1
    n = np.arange(1, nmode + 1)
    fr = np.concatenate([[0], n, n])
    sn = np.concatenate([np.zeros(nmode + 1, bool), np.ones(nmode, bool)])
    m_, n_ = fr[:, None], fr[None, :]
    sm, sj = sn[:, None], sn[None, :]

    def at(imag, k, sign):  # index of sign·(Re or Im) F_k
        k = k % nx
        mirror = k > nx // 2
        k = np.where(mirror, nx - k, k)
        sign = np.where(mirror & imag, -sign, sign)
        return np.where(imag, L, 0) + k + np.where(sign < 0, 2 * L, 0)

    even = sm == sj  # cos·cos or sin·sin: Re parts
    i1 = np.where(even, at(False, m_ - n_, 1), np.where(sj, at(True, n_ + m_, -1), at(True, m_ + n_, -1)))
    i2 = np.where(
        even, at(False, m_ + n_, np.where(sm, -1, 1)), np.where(sj, at(True, n_ - m_, -1), at(True, m_ - n_, -1))
    )
    return np.stack([i1.ravel(), i2.ravel()])


def _antiderivative(q: np.ndarray, nx: int, axis: int) -> np.ndarray:
    q = np.moveaxis(np.asarray(q, dtype=float), axis, 0)
    qh = np.fft.rfft(q, axis=0)
    k = np.arange(qh.shape[0], dtype=float)
    sigma = np.arange(nx) * (2 * np.pi / nx)
    mean = qh[0].real / nx
    inv = np.zeros_like(k, dtype=complex)
    inv[1:] = 1.0 / (1j * k[1:])
    if nx % 2 == 0:
        inv[-1] = 0.0  # Nyquist mode: not resolvable
    per = np.fft.irfft(qh * inv.reshape((-1,) + (1,) * (q.ndim - 1)), n=nx, axis=0)
    theta = per - per[0] + np.multiply.outer(sigma, mean) if q.ndim > 1 else per - per[0] + mean * sigma
    return np.moveaxis(theta, 0, axis)


def _basis(nmode: int, sigma: np.ndarray):
    n = np.arange(1, nmode + 1)
    ns = np.outer(sigma, n)
    B = np.hstack([np.ones((sigma.size, 1)), np.cos(ns), np.sin(ns)])
    D = np.hstack([np.zeros((sigma.size, 1)), -n * np.sin(ns), n * np.cos(ns)])
    return B, D


@lru_cache(maxsize=32)
def _fine_basis(nmode: int, m: int) -> np.ndarray:
    """The basis on m uniform points, built once per (N_mode, m) and read-only (classify asks
    for it at every solve: rebuilding it cost ~8 % of a Table-point solve)."""
    B = _basis(nmode, np.arange(m) * (2 * np.pi / m))[0]
    B.setflags(write=False)
    return B


@lru_cache(maxsize=32)
def ops(nmode: int, nx: int) -> Ops:
    """The cached operator set for (N_mode, Nx).

    Parameters
    ----------
    nmode : int
        Modes per field.
    nx : int
        Quadrature points, ≥ 2·nmode + 2.

    Returns
    -------
    Ops
    """
    if nx < 2 * nmode + 2:
        raise ValueError(f"nx={nx} cannot resolve nmode={nmode} (need nx >= {2 * nmode + 2})")
    sigma = np.arange(nx) * (2 * np.pi / nx)
    w = 2 * np.pi / nx
    B, D = _basis(nmode, sigma)
    nc = 2 * nmode + 1
    freq = np.concatenate([[0], np.arange(1, nmode + 1), np.arange(1, nmode + 1)])
    # d/dσ: a_n cos nσ -> -n a_n sin nσ ; b_n sin nσ -> n b_n cos nσ
    Dc = np.zeros((nc, nc))
    for n in range(1, nmode + 1):
        Dc[nmode + n, n] = -n
        Dc[n, nmode + n] = n
    # projection onto coefficients: a0 = mean, a_n = (2/Nx) Σ F cos, b_n = (2/Nx) Σ F sin
    scale = np.full(nc, 2.0 / nx)
    scale[0] = 1.0 / nx
    P = scale[:, None] * B.T
    BT = np.ascontiguousarray(B.T)
    A = _antiderivative(np.eye(nx), nx, 0)
    # (M Dc)[:, n] = −n M[:, N+n] and (M Dc)[:, N+n] = n M[:, n]: a signed column permutation
    dperm = np.concatenate([[0], np.arange(nmode + 1, nc), np.arange(1, nmode + 1)])
    dscale = np.concatenate([[0.0], -np.arange(1, nmode + 1.0), np.arange(1, nmode + 1.0)])
    gidx = _gram_index(nmode, nx)
    arrays = [sigma, freq, B, D, Dc, P, BT, A, dperm, dscale, gidx]
    for a in arrays:
        a.setflags(write=False)
    return Ops(nmode, nx, sigma, w, freq, B, D, Dc, P, BT, A, dperm, dscale, gidx)
