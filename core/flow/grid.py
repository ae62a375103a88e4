"""Operators on the velocity (de-aliased) grid and the fields on it.

The kinematics and the forces of the flow are evaluated pointwise on a grid of
Mg ≥ dealias·Nx points (products de-aliased), with ∂σ spectral there; the optional low-pass
filters Φ_n (on v_n) and Φ_P (on the stress) are Fourier multipliers on that grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..params import Params
from ..spectral import ops
from .settings import FlowSettings


@dataclass(frozen=True)
class DynOps:
    """Read-only operators on the velocity grid (build with ``dyn_ops``); fields as commented."""

    mg: int  # velocity (de-aliased) grid size
    wm: float  # its trapezoid weight
    B: np.ndarray  # (Mg, nc) basis on the velocity grid
    D: np.ndarray  # (Mg, nc) σ-derivative of the basis
    P: np.ndarray  # (nc, Mg) grid -> coefficients
    Dg: np.ndarray  # (Mg, Mg) spectral derivative of grid functions (Nyquist dropped; antisymmetric)
    riesz: np.ndarray  # (nc,) 1/∫φ_n² dσ: coefficient gradient -> L² derivative coefficients
    phi_vn_half: np.ndarray | None  # (Mg, Mg) Φ_n^{1/2} on the grid, or None
    phi_P: np.ndarray | None  # (Mg, Mg) Φ_P on the grid, or None


def _multiplier_matrix(mg: int, mult) -> np.ndarray:
    """Grid matrix of the real Fourier multiplier k -> mult(k) (symmetric)."""
    k = np.arange(mg // 2 + 1, dtype=float)
    return np.fft.irfft(np.fft.rfft(np.eye(mg), axis=0) * mult(k)[:, None], n=mg, axis=0)


@lru_cache(maxsize=16)
def dyn_ops(nmode: int, nx: int, dealias: float, filter_P: float, filter_vn: float, order: int) -> DynOps:
    """The cached velocity-grid operators.

    Mg = max(⌈dealias·Nx⌉, 2·N_mode + 2), rounded up to even; Dg is the spectral derivative
    on that grid (Nyquist dropped, made exactly antisymmetric); the filters are
    exp(−s (k/N)^q) (Φ_n^{1/2} for v_n, Φ_P for the stress), None when their strength is 0.

    Parameters
    ----------
    nmode, nx : int
        Resolution of the state.
    dealias : float
        Velocity-grid factor (1.5 = the 3/2 rule).
    filter_P, filter_vn : float
        Filter strengths s (0 = off).
    order : int
        Filter order q.

    Returns
    -------
    DynOps
    """
    mg = max(int(math.ceil(dealias * nx)), 2 * nmode + 2)
    mg += mg % 2
    o = ops(nmode, mg)
    kk = np.arange(mg // 2 + 1, dtype=float)

    def deriv(k):
        m = 1j * k
        m[-1] = 0.0  # Nyquist: no real derivative
        return m

    Dg = np.fft.irfft(np.fft.rfft(np.eye(mg), axis=0) * deriv(kk)[:, None], n=mg, axis=0)
    Dg = 0.5 * (Dg - Dg.T)  # exact antisymmetry (it is, up to round-off)
    riesz = np.full(o.nc, 1.0 / np.pi)
    riesz[0] = 1.0 / (2 * np.pi)

    def filt(s, power):
        return lambda k: np.exp(-s * power * (k / nmode) ** order)

    phv = _multiplier_matrix(mg, filt(filter_vn, 0.5)) if filter_vn > 0 else None
    phP = _multiplier_matrix(mg, filt(filter_P, 1.0)) if filter_P > 0 else None
    arrs = [o.B, o.D, o.P, Dg, riesz] + [a for a in (phv, phP) if a is not None]
    for a in arrs:
        a.setflags(write=False)
    return DynOps(mg, 2 * np.pi / mg, o.B, o.D, o.P, Dg, riesz, phv, phP)


def dyn(p: Params, fs: FlowSettings) -> DynOps:
    """``dyn_ops`` for one (Params, FlowSettings).

    Parameters
    ----------
    p : Params
        Model parameters (resolution).
    fs : FlowSettings
        Dealiasing and filters.

    Returns
    -------
    DynOps
    """
    return dyn_ops(p.nmode, p.nx, fs.dealias, fs.filter_P, fs.filter_vn, fs.filter_order)


class Fields:
    """h, κ, c and the σ-derivatives κ', c' on the velocity grid.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    d : DynOps
        Velocity-grid operators.
    """

    def __init__(self, x: np.ndarray, d: DynOps):
        X = x.reshape(3, -1)
        self.h, self.k, self.c = X @ d.B.T
        self.kp = d.D @ X[1]
        self.cp = d.D @ X[2]
