"""Forces of the discrete energy on the velocity grid, and the paper's literal velocity formulas.

F_t = h⁻¹[−∂σ E_h + (∂σκ) E_κ/h + ∂σ(c μ)],  F_n = −κ E_h + ∂s²(E_κ/h) + κ² E_κ/h + κ c μ
(the adjoint of the kinematics applied to ∇E; see the package docstring), the chemical
stress P (eq. P_stress) and ``paper_velocities`` (eqs. vt_vn, chemical_potential_nd), which
the tests compare with the first.

The forces come from ∇E itself (``energy.energy_grad``), so every term of ``core.terms`` is in
them as it is in the minimiser, the bending modulus b(c) = 1 + Δb·c included (its c-dependence
enters μ = E_c/h); the literal formulas have b ≡ 1 and refuse dbend ≠ 0.  The optional stress
filter acts on P, the Cahn–Hilliard stress alone, as in the paper.
"""

from __future__ import annotations

import numpy as np

from ...errors import ParamError
from ..energy import W, dW, energy_grad
from ..params import Params
from ..spectral import ops
from .grid import DynOps, Fields, dyn
from .settings import FlowSettings


def stress(f: Fields, p: Params, d: DynOps) -> np.ndarray:
    """The chemical stress P = c μ_field − f + ε²(∂s c)² on the velocity grid (eq. P_stress).

    Parameters
    ----------
    f : Fields
        Fields on the velocity grid.
    p : Params
        Model parameters.
    d : DynOps
        Velocity-grid operators.

    Returns
    -------
    ndarray
        P, length Mg.
    """
    cs = f.cp / f.h
    css = (d.Dg @ cs) / f.h
    mu_f = dW(f.c) - p.eps**2 * css
    fdens = W(f.c) + 0.5 * p.eps**2 * cs * cs
    return f.c * mu_f - fdens + p.eps**2 * cs * cs


def energy_forces(x: np.ndarray, p: Params, fs: FlowSettings | None = None) -> dict:
    """Forces of the discrete energy alone (no multipliers) on the velocity grid.

    From the explicit formulas of the package docstring (independent of the matrix K):
    F_t = h⁻¹[−∂σE_h + (∂σκ)E_κ/h + ∂σ(cμ)], F_n = −κE_h + ∂s²(E_κ/h) + κ²E_κ/h + κcμ, μ = E_c/h.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.
    fs : FlowSettings, optional
        Velocity grid and filters (defaults if omitted).

    Returns
    -------
    dict
        sigma, h, F_t, F_n, mu, dmu (∂σμ) and the grid weight w.
    """
    fs = fs or FlowSettings()
    d = dyn(p, fs)
    f = Fields(x, d)
    _, grad = energy_grad(x, p)
    Ec = (grad.reshape(3, -1) * d.riesz) @ d.B.T  # E_h, E_κ, E_c on the grid
    Eh, Ek, Ecc = Ec
    h, k, c, Dg = f.h, f.k, f.c, d.Dg
    mu = Ecc / h
    Ft = (-(Dg @ Eh) + f.kp * Ek / h + Dg @ (c * mu)) / h
    Fn = -k * Eh + (Dg @ ((Dg @ (Ek / h)) / h)) / h + k * k * Ek / h + k * c * mu
    return {"sigma": np.arange(d.mg) * d.wm, "h": h, "F_t": Ft, "F_n": Fn, "mu": mu, "dmu": Dg @ mu, "w": d.wm}


def paper_velocities(x: np.ndarray, p: Params, M: float = 1.0, m: int | None = None) -> dict:
    """The paper's literal velocity formulas (eqs. vt_vn, P_stress, chemical_potential_nd).

    Generalised to the energy convention (½ -> f_b, β/2 -> f_m), evaluated pseudo-spectrally
    on m uniform points (default 4·Nx, fine enough that products are resolved):

        v_t = 2 f_b κ0 c ∂s u + ∂s T,   v_n = −2 f_b (∂s² u + ½ κ u²) + κ T,
        T = 2 f_m (h − 1) − α P,  μ = α μ_field − 2 f_b κ0 u,  u = κ − κ0 c.

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ].
    p : Params
        Model parameters.
    M : float
        Mobility of the flux J = −M ∂s μ.
    m : int, optional
        Number of points.

    Returns
    -------
    dict
        sigma, v_t, v_n, mu, J, P on the m points.

    Raises
    ------
    ParamError
        With dbend ≠ 0 (these formulas have b ≡ 1; ``energy_forces`` has b(c)).
    """
    if p.dbend != 0.0:
        raise ParamError(
            f"paper_velocities are the paper's literal formulas for b(c) = 1; with dbend = {p.dbend:g} "
            "use energy_forces (the flow's own forces, derived from the energy with b(c))"
        )
    o = ops(p.nmode, p.nx)
    m = m or 4 * p.nx
    Bf = o.fine(m)
    sig = np.arange(m) * 2 * np.pi / m
    X = x.reshape(3, -1)
    h, k, c = X @ Bf.T
    kk = np.fft.rfftfreq(m, 1.0 / m)

    def ds(q):
        qh = np.fft.rfft(q) * 1j * kk
        if m % 2 == 0:
            qh[-1] = 0
        return np.fft.irfft(qh, n=m) / h

    fb, fm = p.bend_factor, p.metric_factor
    u = k - p.kappa0 * c
    cs = ds(c)
    mu_f = dW(c) - p.eps**2 * ds(cs)
    fdens = W(c) + 0.5 * p.eps**2 * cs**2
    P = c * mu_f - fdens + p.eps**2 * cs**2
    T = 2 * fm * (h - 1) - p.alpha * P
    us = ds(u)
    vt = 2 * fb * p.kappa0 * c * us + ds(T)
    vn = -2 * fb * (ds(us) + 0.5 * k * u * u) + k * T
    mu = p.alpha * mu_f - 2 * fb * p.kappa0 * u
    return {"sigma": sig, "v_t": vt, "v_n": vn, "mu": mu, "J": -M * ds(mu), "P": P}
