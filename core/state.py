"""The state vector: Fourier coefficients of (h, κ, c) stacked as x = [ĥ, κ̂, ĉ].

Each block has 2·N_mode + 1 entries in the order of ``spectral`` ([a0, a1..aN, b1..bN]),
so x has 3·(2·N_mode + 1) entries — the unknowns of the paper's minimisation (Sec. IV A).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .spectral import Ops


class Grid(NamedTuple):
    """The fields on the quadrature grid: h, κ, c and ∂σc."""

    h: np.ndarray
    k: np.ndarray
    c: np.ndarray
    cp: np.ndarray


def on_grid(x: np.ndarray, o: Ops) -> Grid:
    """Grid values: (h, κ, c) = B·(ĥ, κ̂, ĉ), ∂σc = D·ĉ.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    o : Ops
        Spectral operators.

    Returns
    -------
    Grid
    """
    X = x.reshape(3, o.nc)
    G = X @ o.BT  # (3, Nx)
    return Grid(G[0], G[1], G[2], o.D @ X[2])


def resample(x: np.ndarray, nc_from: int, nmode_to: int) -> np.ndarray:
    """Change N_mode by zero-padding or truncating each field's coefficients.

    Parameters
    ----------
    x : ndarray
        State with 3·nc_from entries.
    nc_from : int
        Its coefficients per field.
    nmode_to : int
        Target N_mode.

    Returns
    -------
    ndarray
        State with 3·(2·nmode_to + 1) entries.
    """
    n_from = (nc_from - 1) // 2
    out = []
    for blk in x.reshape(3, nc_from):
        a = np.zeros(nmode_to)
        b = np.zeros(nmode_to)
        n = min(n_from, nmode_to)
        a[:n] = blk[1 : 1 + n]
        b[:n] = blk[1 + n_from : 1 + n_from + n]
        out.append(np.concatenate([[blk[0]], a, b]))
    return np.concatenate(out)
