"""Exact parameter derivatives of a branch's energy at a stationary point (envelope theorem).

Along a branch x*(p) of constrained stationary points, with the Lagrangian L = E − λᵀg and
∇E = Jᵀλ at x*, the total derivative of E(x*(p), p) is the partial derivative of L at fixed
state (the state's own change drops out):

    dE/dp = ∂E/∂p − λᵀ ∂g/∂p.

Which rule applies is the parameter table's ``envelope`` entry (``core.params.PARAMETERS``):

    'exact'       ∂E/∂p at fixed state, the constraints not depending on p:
        α   E_well and E_interface are linear in α              dE/dα  = (E_well + E_interface)/α
        ε   E_interface ∝ ε²                                    dE/dε  = 2 E_interface/ε
        β   E_metric ∝ β                                        dE/dβ  = E_metric/β
        κ0  E_bend = f_b Σ w b(c)(κ − κ0 c)² h                  dE/dκ0 = −2 f_b Σ w b(c)(κ − κ0 c) c h
        Δb  b(c) = 1 + Δb·c                                     dE/dΔb = f_b Σ w c (κ − κ0 c)² h
        any other 'exact' parameter (one a new energy term reads): ∂E/∂p by a central difference
        at fixed state (``_partial``), so a new term's parameter is traceable with no code here
    'multiplier'  p enters only a constraint g_j = G_j(x) − p (∂g_j/∂p = −1): dE/dp = λ_j
        C     the mass constraint g1 = (1/2π)Σ w c h − C
        area  the area constraint g = A/π − area
    None          not continuous (the turning number m): no derivative, no boundary tracing.

``tests/test_boundaries.py`` checks each against finite differences of direct solves.
"""

from __future__ import annotations

import numpy as np

from .energy import energy, energy_parts
from .params import PARAM, Params
from .params import PARAMETERS as _TABLE
from .spectral import ops
from .state import on_grid

# the parameters with a derivative, in the table's order
PARAMETERS = tuple(q.name for q in _TABLE if q.envelope is not None)
# 'multiplier' parameters: the constraint (``Params.constraint_names``) each one fixes
CONSTRAINT_OF = {"C": "mass", "area": "area"}


def energy_derivative(x: np.ndarray, lam: np.ndarray, p: Params, name: str) -> float:
    """dE/dp along the branch through the stationary point x (module docstring).

    Parameters
    ----------
    x : ndarray
        A converged state [ĥ, κ̂, ĉ] at p.
    lam : ndarray
        Its multipliers (``Result.lam``: ∇E = Jᵀλ), ordered as ``p.constraint_names``.
    p : Params
        The parameters x solves.
    name : str
        One of ``PARAMETERS``.

    Returns
    -------
    float
        The derivative of the branch's energy with respect to that parameter.
    """
    q = PARAM.get(name)
    if q is None or q.envelope is None:
        raise ValueError(f"no energy derivative for {name!r}; choose from {', '.join(PARAMETERS)}")
    if q.envelope == "multiplier":
        row = CONSTRAINT_OF[name]
        if row not in p.constraint_names:
            raise ValueError(f"no {row} constraint at these parameters: dE/d{name} is not defined")
        return float(lam[p.constraint_names.index(row)])
    if name == "alpha":
        parts = energy_parts(x, p)
        return (parts["E_well"] + parts["E_interface"]) / p.alpha
    if name == "eps":
        return 2.0 * energy_parts(x, p)["E_interface"] / p.eps
    if name == "beta":
        return energy_parts(x, p)["E_metric"] / p.beta
    o = ops(p.nmode, p.nx)
    g = on_grid(np.asarray(x, float), o)
    u = g.k - p.kappa0 * g.c
    if name == "kappa0":
        b = 1.0 + p.dbend * g.c
        return float(-2.0 * p.bend_factor * o.w * np.sum(b * u * g.c * g.h))
    if name == "dbend":
        return float(p.bend_factor * o.w * np.sum(g.c * u * u * g.h))
    return _partial(x, p, name)


def _partial(x: np.ndarray, p: Params, name: str) -> float:
    """∂E/∂p at fixed state by a central difference, for an 'exact' parameter without a closed
    form above (a parameter a new energy term reads): E is smooth in p, so with the step
    δ = 1e-5·max(1, |p|) the truncation error δ²·E‴/6 is ~1e-10 relative and the round-off
    ~ulp·E/δ ~1e-11, far below the boundaries' tolerance (1e-4 in s)."""
    v = float(getattr(p, name))
    d = 1e-5 * max(1.0, abs(v))
    lo, hi = v - d, v + d
    try:
        p.with_(**{name: lo})
    except ValueError:  # at the edge of the domain (a parameter that must be >= 0): one-sided
        lo = v
    return (energy(x, p.with_(**{name: hi})) - energy(x, p.with_(**{name: lo}))) / (hi - lo)
