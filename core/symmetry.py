"""How far the discrete problem is from σ-shift symmetric at a state.

The continuous problem is invariant under σ → σ + s, which acts on each Fourier pair
(a_k, b_k) as a rotation by k·s; its generator at x is t = (Dc ĥ, Dc κ̂, Dc ĉ).  For an exactly
invariant discrete problem, E(T_s x) and g(T_s x) do not depend on s, so at EVERY x

    ∇E·t = 0,   J t = 0,

and at a KKT point (r = ∇E − Jᵀλ = 0) also ∇²L t = L r = 0 (L the generator matrix), so the
shift is an exact zero mode of the reduced Hessian.  The trapezoid rule integrates the
non-polynomial integrands ((∂σc)²/h, cos θ) and, when nx is small, the polynomial ones
(W(c)h is degree 5·N_mode) inexactly; the quadrature then depends on the phase and these
identities fail.  ``shift_measure`` reports by how much, scaled so that round-off gives
~1e-14 whatever the units:

    grad = |∇E·t| / (‖∇E‖ ‖t‖)          (symmetry breaking of E, at any x)
    cons = ‖J t‖ / (‖J‖_F ‖t‖)           (of the constraints, at any x)
    curv = |tᵀ ∇²L t + r·Lt| / (‖∇²L‖ ‖t‖²)   (curvature along the shift)

The r·Lt term is what an exactly symmetric problem gives away from a KKT point
(d²/ds² L(T_s x) = tᵀ∇²L t + ∇L·Lt = 0, with ∇L = r and Lt = L²x): without it a nearly
uniform state (tiny t) would show a large "curvature" r·Lt/‖t‖² made of its KKT residual.

A state whose measure exceeds ``SYM_TOL`` is ``aliased``: the shift direction is a real
direction of the discrete problem and must be kept in the stationarity test and in the
stability certificate (core.stability, core.solve).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .spectral import Ops

# Symmetry broken "beyond round-off".  Measured on the 106 branches of the demo census (the
# paper's (α, C) plane at N_mode = 32, nx = 128, table convention): modulated states have
# grad ≤ 2.2e-10, cons ≤ 1.4e-13, curv ≤ 2.9e-11 (aliasing of the non-polynomial integrands);
# nearly uniform ones (‖t‖ ≤ 1e-6‖x‖) stay below 1e-3 of the round-off floor applied in
# shift_measure; none is broken.  The hard cases (nx = 66 at N_mode 32 for the Table
# point and α = 64, ε = 0.01 at nx = 128, N_mode 3 at nx 12) give curv ≥ 1.2e-5 (grad alone can
# vanish there: a mirror-symmetric state is stationary along the shift whatever the
# quadrature).  1e-8 sits 45× above the largest census value and 1000× below the hard cases.
SYM_TOL = 1e-8


class ShiftMeasure(NamedTuple):
    """How far the discrete problem is from σ-shift symmetric at a state (scaled measures)."""

    grad: float  # |∇E·t̂| / ‖∇E‖
    cons: float  # ‖J t̂‖ / ‖J‖_F
    curv: float  # |t̂ᵀ ∇²L t̂| / ‖∇²L‖ (∇²L's largest |diagonal| as its scale)
    curv_abs: float  # t̂ᵀ ∇²L t̂ (signed)
    kkt_shift: float  # |(∇E − Jᵀλ)·t̂|
    broken: bool  # max(grad, cons, curv) > SYM_TOL

    @property
    def value(self) -> float:
        """The largest of the three scaled measures."""
        return max(self.grad, self.cons, self.curv)


def generator(x: np.ndarray, o: Ops) -> np.ndarray:
    """The σ-shift generator t = (Dc ĥ, Dc κ̂, Dc ĉ) at x (zero for a uniform state).

    Parameters
    ----------
    x : ndarray
        State vector [ĥ, κ̂, ĉ].
    o : Ops
        Spectral operators of the state's (N_mode, Nx).

    Returns
    -------
    ndarray
        d/ds of T_s x at s = 0.
    """
    return np.concatenate([o.Dc @ blk for blk in x.reshape(3, o.nc)])


def is_uniform(t: np.ndarray, x: np.ndarray) -> bool:
    """True when the shift generator vanishes (a uniform state: the shift acts trivially).

    Parameters
    ----------
    t : ndarray
        The shift generator at x.
    x : ndarray
        The state.

    Returns
    -------
    bool
    """
    return float(np.linalg.norm(t)) <= 1e-10 * max(1.0, float(np.linalg.norm(x)))


def shift_measure(
    x: np.ndarray, o: Ops, grad: np.ndarray, J: np.ndarray, lam: np.ndarray, HL: np.ndarray | None = None
) -> ShiftMeasure:
    """How far the discrete problem is from σ-shift symmetric at x.

    Parameters
    ----------
    x : ndarray
        State vector.
    o : Ops
        Its spectral operators.
    grad : ndarray
        ∇E at x.
    J : ndarray
        Constraint Jacobian at x.
    lam : ndarray
        Multipliers at x (L = E − λᵀg).
    HL : ndarray, optional
        ∇²L at x; without it the curvature terms are reported as 0.

    Returns
    -------
    ShiftMeasure
        The scaled measures (module docstring), the pinning force |r·t̂| and ``broken``.
        A uniform state (t = 0) has all measures 0.
    """
    t = generator(x, o)
    if is_uniform(t, x):
        return ShiftMeasure(0.0, 0.0, 0.0, 0.0, 0.0, False)
    tn = float(np.linalg.norm(t))
    Lt = generator(t, o) / tn**2  # for the curvature identity, in the units of t̂ᵀ∇²L t̂
    t = t / tn
    gn = float(np.linalg.norm(grad))
    gt = float(grad @ t)
    g_rel = abs(gt) / gn if gn > 0 else 0.0
    Jt = J @ t
    jn = float(np.linalg.norm(J))
    c_rel = float(np.linalg.norm(Jt)) / jn if jn > 0 else 0.0
    kkt_shift = abs(gt - float(lam @ Jt))
    curv = curv_rel = 0.0
    if HL is not None:
        curv = float(t @ HL @ t)
        r = grad - J.T @ lam
        scale = float(np.max(np.abs(np.diag(HL))))
        curv_rel = abs(curv + float(r @ Lt)) / scale if scale > 0 else 0.0
    # t is computed from x, so t̂ carries a relative round-off ~ ulp·‖x‖/‖t‖; for a nearly uniform
    # state (‖t‖ ~ 1e-9 ‖x‖) that alone gives measures ~1e-7 (cons 2e-8 measured at α = 1024,
    # C = 0.77): the threshold is raised to that floor (1e-13 ≈ 500 ulp)
    broken = max(g_rel, c_rel, curv_rel) > max(SYM_TOL, 1e-13 * float(np.linalg.norm(x)) / tn)
    return ShiftMeasure(g_rel, c_rel, curv_rel, curv, kkt_shift, bool(broken))
