"""The kinematics K(x), the mobility 𝓜 = K Q Kᵀ + s Π_N and the semi-discrete right-hand side.

ẋ = K(x)·v (paper eqs. ht, gtkt, c_t) for a velocity field v = (v_t, v_n, J) on the velocity
grid; the velocities are −Q Kᵀ(∇E − Jᵀλ) (eqs. vt_vn with ζ = 1, J = −M ∂s μ), and λ keeps
J ẋ = 0 (see the package docstring).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import constraints as _cons
from ..energy import energy_grad
from ..params import Params
from .forces import stress
from .grid import Fields, dyn
from .settings import FlowSettings


class Mobility:
    """K(x), the velocity metric, 𝓜 = K Q Kᵀ + s Π_N and the constraint Jacobian at one state.

    K maps a velocity (v_t, v_n, J) on the velocity grid to ẋ (eqs. ht, gtkt, c_t); Q is the
    metric of the dissipation (ζ = 1, filter Φ_n on v_n, M on J); Π_N projects onto the
    constraint normals.

    Parameters
    ----------
    x : ndarray
        The state at which the mobility is frozen.
    p : Params
        Model parameters.
    fs : FlowSettings
        Mobility M, velocity grid, filters.
    """

    def __init__(self, x: np.ndarray, p: Params, fs: FlowSettings):
        d = dyn(p, fs)
        self.p, self.fs, self.d = p, fs, d
        self.x = np.array(x, float)
        f = self.f = Fields(x, d)
        h, k, c = f.h, f.k, f.c
        P, Dg = d.P, d.Dg
        nc, mg = P.shape
        ih = 1.0 / h
        K = np.zeros((3 * nc, 3 * mg))
        K[:nc, :mg] = P @ Dg
        K[:nc, mg : 2 * mg] = P * (-h * k)
        K[nc : 2 * nc, :mg] = P * (f.kp * ih)
        K[nc : 2 * nc, mg : 2 * mg] = ((P * ih) @ Dg * ih) @ Dg + P * (k * k)
        K[2 * nc :, :mg] = (P * (-c * ih)) @ Dg
        K[2 * nc :, mg : 2 * mg] = P * (c * k)
        K[2 * nc :, 2 * mg :] = (P * (-ih)) @ Dg
        self.K = K
        # velocity metric Q = Q½ Q½ᵀ: ξ: 1/(w h); η: h^-½ Φ_n h^-½ / w; J: M/(w h)
        qx = 1.0 / np.sqrt(d.wm * h)
        Kq = np.empty_like(K)
        Kq[:, :mg] = K[:, :mg] * qx
        if d.phi_vn_half is None:
            Kq[:, mg : 2 * mg] = K[:, mg : 2 * mg] * qx
        else:
            Kq[:, mg : 2 * mg] = (K[:, mg : 2 * mg] * qx) @ d.phi_vn_half
        Kq[:, 2 * mg :] = K[:, 2 * mg :] * (qx * math.sqrt(fs.M))
        G = Kq @ Kq.T
        self.G = 0.5 * (G + G.T)
        J = _cons.jacobian(x, p)
        self.J = J
        Qn, _ = np.linalg.qr(J.T)
        self.s = float(np.median(np.diag(self.G)))
        self.Mob = self.G + self.s * (Qn @ Qn.T)
        self.fP = self._filter_P_term() if d.phi_P is not None else None

    # velocities from a covector z (the gradient of E or of the Lagrangian)
    def forces(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F_t, F_n, ∂σμ) on the velocity grid: y = Kᵀ z divided by the grid measure.

        Parameters
        ----------
        z : ndarray
            A covector in coefficient space (∇E or ∇E − Jᵀλ).

        Returns
        -------
        tuple of ndarray
        """
        mg, wm, h = self.d.mg, self.d.wm, self.f.h
        y = self.K.T @ z
        return y[:mg] / (wm * h), y[mg : 2 * mg] / (wm * h), y[2 * mg :] / wm

    def velocities(self, z: np.ndarray, dF: tuple | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v_t, v_n, J) = −Q Kᵀ z, plus the stress-filter correction dF = (δF_t, δF_n).

        Parameters
        ----------
        z : ndarray
            A covector in coefficient space.
        dF : tuple, optional
            Force corrections of the stress filter.

        Returns
        -------
        tuple of ndarray
        """
        Ft, Fn, dmu = self.forces(z)
        if dF is not None:
            Ft, Fn = Ft + dF[0], Fn + dF[1]
        h = self.f.h
        vn = -Fn if self.d.phi_vn_half is None else -self._filter_vn(Fn)
        return -Ft, vn, -self.fs.M * dmu / h

    def _filter_vn(self, Fn):
        sh = np.sqrt(self.f.h)
        ph = self.d.phi_vn_half
        return (ph @ (ph @ (sh * Fn))) / sh

    def rate(self, v: tuple) -> np.ndarray:
        """ẋ = K v.

        Parameters
        ----------
        v : tuple of ndarray
            (v_t, v_n, J) on the velocity grid.

        Returns
        -------
        ndarray
        """
        return self.K @ np.concatenate(v)

    def _filter_P_term(self) -> np.ndarray:
        """f_P = K·(velocity change caused by replacing P with Φ_P P in the forces)."""
        dF = self.stress_filter_dF()
        h = self.f.h
        dvt = -dF[0]
        dvn = -dF[1] if self.d.phi_vn_half is None else -self._filter_vn(dF[1])
        return self.rate((dvt, dvn, np.zeros_like(h)))

    def stress_filter_dF(self) -> tuple[np.ndarray, np.ndarray]:
        """(δF_t, δF_n): the force change from replacing P by Φ_P P (paper's stress filter).

        Returns
        -------
        tuple of ndarray
        """
        f, p, d = self.f, self.p, self.d
        P = stress(f, p, d)
        dP = d.phi_P @ P - P
        return p.alpha * (d.Dg @ dP) / f.h, p.alpha * f.k * dP


# -- the reaction term ---------------------------------------------------------------------------
def reaction(x: np.ndarray, p: Params, fs: FlowSettings) -> np.ndarray | None:
    """f_R = −k (c − C) on the c coefficients (zero on h and κ); None when k = 0.

    c is band-limited, so the pointwise term is exact on the coefficients: ĉ_j → −k (ĉ_j − C δ_j0).
    The flow adds f_R to ẋ and keeps J ẋ = 0 through λ: the mass ∫ c h dσ = 2πC stays enforced,
    the multiplier absorbing the net production −k ∫ (c − C) h dσ = −k C (2π − L) (L = ∫ h dσ;
    it vanishes on a curve of length 2π and on every mode q ≥ 1, which have zero mean).

    Parameters
    ----------
    x : ndarray
        State.
    p : Params
        Model parameters (C).
    fs : FlowSettings
        ``react`` = k.

    Returns
    -------
    ndarray or None
    """
    if fs.react == 0:
        return None
    nc = p.n_coef
    f = np.zeros_like(np.asarray(x, float))
    # f_c = −k (ĉ − C e_0)
    f[2 * nc :] = -fs.react * x[2 * nc :]
    f[2 * nc] += fs.react * p.C
    return f


# -- the semi-discrete right-hand side ----------------------------------------------------------
@dataclass
class RHS:
    """The semi-discrete right-hand side at one state and its diagnostics (fields as commented)."""

    xdot: np.ndarray
    lam: np.ndarray
    dEdt: float  # ∇E·ẋ (chain rule)
    dissipation: float  # (∇E − Jᵀλ)ᵀ 𝓜 (∇E − Jᵀλ) ≥ 0
    vt: np.ndarray
    vn: np.ndarray
    flux: np.ndarray
    E: float
    h: np.ndarray  # h on the velocity grid (the measure of the velocities)


def rhs(x: np.ndarray, p: Params, fs: FlowSettings, mob: Mobility | None = None) -> RHS:
    """ẋ = −𝓜(∇E − Jᵀλ) + f_P + f_R with λ fixed by J ẋ = 0, and the diagnostics that go with it.

    Parameters
    ----------
    x : ndarray
        State.
    p : Params
        Model parameters.
    fs : FlowSettings
        Flow settings.
    mob : Mobility, optional
        Reuse a mobility built at x.

    Returns
    -------
    RHS
        ẋ, λ, dE/dt = ∇E·ẋ, dissipation, the velocities, E and h on the velocity grid.
    """
    mob = mob or Mobility(x, p, fs)
    E, grad = energy_grad(x, p)
    J, Mob = mob.J, mob.Mob
    fP = mob.fP if mob.fP is not None else 0.0
    fR = reaction(x, p, fs)
    if fR is not None:  # an explicit forcing as f_P is: λ keeps J ẋ = 0
        fP = fP + fR
    forced = mob.fP is not None or fR is not None
    MJ = Mob @ J.T
    lam = np.linalg.solve(J @ MJ, J @ (Mob @ grad) - (J @ fP if forced else 0.0))
    r = grad - J.T @ lam
    xdot = -Mob @ r + fP
    # J ẋ = 0 holds to round-off times ‖𝓜‖ (entries up to ~k⁴); remove that normal component,
    # which would otherwise reach ∇E·ẋ multiplied by λ
    xdot -= J.T @ np.linalg.solve(J @ J.T, J @ xdot)
    dF = mob.stress_filter_dF() if mob.fP is not None else None
    vt, vn, flux = mob.velocities(r, dF)
    return RHS(xdot, lam, float(grad @ xdot), float(r @ (Mob @ r)), vt, vn, flux, E, mob.f.h)
