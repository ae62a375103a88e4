"""Exact parameter derivatives of a branch's energy at a stationary point (envelope theorem).

Along a branch x*(p) of constrained stationary points, with the Lagrangian L = E − λᵀg and
∇E = Jᵀλ at x*, the total derivative of E(x*(p), p) is the partial derivative of L at fixed
state (the state's own change drops out):

    dE/dp = ∂E/∂p − λᵀ ∂g/∂p.

For the model's parameters (paper eq. energy_full_nd, constraints turning, c_total_nd):

    α   E_well and E_interface are linear in α              dE/dα  = (E_well + E_interface)/α
    ε   E_interface ∝ ε²                                    dE/dε  = 2 E_interface/ε
    β   E_metric ∝ β                                        dE/dβ  = E_metric/β
    κ0  E_bend = f_b Σ w b(c)(κ − κ0 c)² h                  dE/dκ0 = −2 f_b Σ w b(c)(κ − κ0 c) c h
    Δb  b(c) = 1 + Δb c                                     dE/dΔb = f_b Σ w c (κ − κ0 c)² h
    C   only the mass constraint g1 = (1/2π)Σ w c h − C    dE/dC  = λ_mass (∂g1/∂C = −1)

``tests/test_boundaries.py`` checks each against finite differences of direct solves.
"""

from __future__ import annotations

import numpy as np

from .energy import energy_parts
from .params import Params
from .spectral import ops
from .state import on_grid

PARAMETERS = ("alpha", "eps", "beta", "kappa0", "C", "dbend")
MASS = 1  # the mass constraint's row in ``core.constraints.NAMES``


def energy_derivative(x: np.ndarray, lam: np.ndarray, p: Params, name: str) -> float:
    """dE/dp along the branch through the stationary point x (module docstring).

    Parameters
    ----------
    x : ndarray
        A converged state [ĥ, κ̂, ĉ] at p.
    lam : ndarray
        Its multipliers (``Result.lam``: ∇E = Jᵀλ).
    p : Params
        The parameters x solves.
    name : str
        One of ``PARAMETERS``.

    Returns
    -------
    float
        The derivative of the branch's energy with respect to that parameter.
    """
    if name == "C":
        return float(lam[MASS])
    parts = energy_parts(x, p)
    if name == "alpha":
        return (parts["E_well"] + parts["E_interface"]) / p.alpha
    if name == "eps":
        return 2.0 * parts["E_interface"] / p.eps
    if name == "beta":
        return parts["E_metric"] / p.beta
    if name in ("kappa0", "dbend"):
        o = ops(p.nmode, p.nx)
        g = on_grid(np.asarray(x, float), o)
        u = g.k - p.kappa0 * g.c
        if name == "dbend":
            # ∂/∂Δb of f_b Σ w (1 + Δb c) u² h = f_b Σ w c u² h
            return float(p.bend_factor * o.w * np.sum(g.c * u * u * g.h))
        # ∂/∂κ0 of f_b Σ w b u² h = −2 f_b Σ w b u c h
        return float(-2.0 * p.bend_factor * o.w * np.sum((1 + p.dbend * g.c) * u * g.c * g.h))
    raise ValueError(f"no energy derivative for {name!r}; choose from {', '.join(PARAMETERS)}")
