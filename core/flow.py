"""Gradient-flow dynamics of the filament (paper eqs. evolution_gkc, vt_vn, P_stress; SPEC §7).

The semi-discrete flow is built so that it is *exactly* a gradient flow of the discrete energy
the minimiser uses (``energy.energy_grad``, convention included), on the minimiser's discrete
constraint manifold (``constraints.constraints``):

Kinematics.  A velocity field (v_t, v_n) and a coverage flux J, given on a de-aliased grid of
Mg ≥ 3/2·Nx points, change the state x = [ĥ, κ̂, ĉ] by (paper eqs. ht, gtkt, c_t)

    ∂t h = h(∂s v_t − κ v_n)
    ∂t κ = (∂s² + κ²) v_n + (∂s κ) v_t
    ∂t c = −c(∂s v_t − κ v_n) − ∂s J,                     ∂s = h⁻¹ ∂σ,

products taken pointwise on the grid, ∂σ spectral, the result projected onto the N_mode
retained modes: ẋ = K(x)·v, a linear map.  With these grid operations turning ∫κh dσ and mass
∫ch dσ are conserved *exactly* by any velocity (Σ w ∂σ(·) = 0 and the skew-symmetry of the
grid derivative); closure only up to truncation (paper App. D.2).

Forces.  They are the adjoint of the kinematics applied to the gradient of the discrete
energy: δE = ∇E·K v = ∫(F_t v_t + F_n v_n) ds + ∫ μ δc ds.  In terms of the band-limited
variational derivatives E_h, E_κ, E_c of the discrete energy (per dσ; coefficients of ∇E
divided by ∫φ_n² dσ) and μ = E_c/h,

    F_t = h⁻¹[ −∂σ E_h + (∂σκ) E_κ/h + ∂σ(c μ) ]
    F_n = −κ E_h + ∂s²(E_κ/h) + κ² E_κ/h + κ c μ .

In the continuum E_h = f_b u² + 2 f_m (h−1) + α W − (αε²/2) c_s², E_κ = 2 f_b u h,
μ = α μ_field − 2 f_b κ0 u (u = κ − κ0 c) and these reduce algebraically to the paper's
forces: −F_t = 2f_b κ0 c ∂s u + ∂s T, −F_n = −2f_b(∂s² u + ½κu²) + κ T with the line tension
T = 2 f_m (h−1) − α P, P = c μ_field − f + ε²(∂s c)²  (f_b = ½, f_m = β/2 in the
'equations' convention are exactly eqs. vt_vn; ``paper_velocities`` evaluates that literal
form and the tests compare the two).  The arrangement above is the one whose discrete chain
rule closes exactly, so dE/dt = −dissipation holds to round-off, not only to truncation.

Velocities (overdamped, ζ = 1):  v_t = −F_t,  v_n = −h^{-1/2} Φ_n (h^{1/2} F_n),
J = −M ∂s μ.  Φ_n is the optional low-pass filter on v_n (a positive Fourier multiplier, so
the dissipation stays a sum of squares); the optional filter Φ_P on the stress replaces P by
Φ_P P inside the forces exactly as the paper does — that one is *not* variational and adds an
explicit term that breaks the exact energy identity by the filtered part of P (off by
default; not needed for stability here).

Constraints.  ẋ = −𝓜(∇E − Jᵀλ) + f_P, with the mobility 𝓜 = K Q Kᵀ + s Π_N (Q the velocity
metric above, Π_N the orthogonal projector onto the four constraint normals, s a scale) and
λ fixed by J ẋ = 0.  Because K already conserves turning and mass exactly and closure to
truncation, the λ-terms only remove the truncation-level closure drift; a stationary point
(ẋ = 0) is exactly a KKT point of the minimiser (∇E = Jᵀλ), so ``solve``'s minima are
fixed points and the flow ends on them.

Time stepping (SPEC §7: the stiffness sits in the coupled fourth-order terms, so they are all
implicit).  Variable-step BDF2 (the paper's SBDF2 family, Wang & Ruuth 2008 coefficients),
semi-implicit: the mobility 𝓜 (all state-dependent coefficients of the kinematics, the
filters) is frozen at the second-order extrapolation x̃ — the explicit part — while the whole
variational derivative ∇E and the constraints are implicit:

    𝓜̃⁻¹ (a0 x_{n+1} + a1 x_n + a2 x_{n−1})/Δt + ∇E(x_{n+1}) − J(x_{n+1})ᵀλ = 𝓜̃⁻¹ f_P(x̃),
    g(x_{n+1}) = 0,

solved by Newton with the exact Hessian of the Lagrangian (the Jacobian of the whole
right-hand side with frozen mobility: 3·(2N_mode+1) + 4 unknowns, dense).  The BDF1 variant of
this step is the constrained minimising movement min E + |x − x_n|²_{𝓜̃⁻¹}/(2Δt), which cannot
raise E.  Step sizes are adaptive: a local-error estimate (BDF2 solution against the quadratic
extrapolation of the last three steps) and an energy check (a step that raises E beyond
round-off is retried as a BDF1 step, then halved).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, fields
from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from . import constraints as _cons
from .energy import PARTS, W, dW, energy_grad, energy_parts
from .geometry import FINE, count_interfaces
from .params import Params
from .problem import Problem
from .seeds import SEED_NAMES, comply, seed
from .spectral import ops

START_SEEDS = SEED_NAMES + ("uniform",)
# A step may raise E by at most this much (relative to 1 + |E|) and still count as
# non-increasing: E is a sum of Nx = 128 positive terms, so two evaluations differ by at most
# ~Nx·eps·E ≈ 3e-14·E from round-off alone (measured: 5e-14 at E = 1.77 once stationary);
# any physical change we resolve is far larger.
ENERGY_SLACK = 2e-14
NEWTON_TOL = 1e-11  # Newton stops when the update is below this (max-norm on the grid)
CTOL = 1e-12  # and the constraint residuals are below this (they are O(1) sums; ~1e4 ulp)
MAX_REJECT_STREAK = 60  # stop ('stalled') after this many rejected attempts in a row


# -- settings -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class FlowSettings:
    """Everything the dynamics needs beyond ``Params`` (validated on construction).

    M            mobility of the Cahn–Hilliard flux J = −M ∂s μ (paper: M = 1)
    t_end        integrate to this time
    dt           fixed step (None = adaptive)
    dt0          first step of an adaptive run
    dt_max       largest adaptive step
    tol          local-error tolerance per step (absolute on the grid fields, scaled by 1 + max|field|)
    filter_P     strength s of the low-pass filter exp(−s (k/N)^q) on the stress P (0 = off)
    filter_vn    strength of the same filter on v_n (0 = off)
    filter_order q of both filters
    dealias      velocity grid Mg = dealias·Nx (rounded up to even); 1.5 = the 3/2 rule
    stat_dE      stationary when |dE/dt| ≤ stat_dE·max(1, |E|) ...
    stat_vel     ... and the RMS velocity (v_t, v_n, J) ≤ stat_vel
    max_steps    give up after this many accepted steps
    energy_check reject steps that raise E beyond round-off (ignored with filter_P > 0: the
                 stress filter is not variational, E may rise)
    snapshots    number of log-spaced snapshot times in [snap_t0, t_end] (plus t = 0, events, end)
    snap_t0      first log-spaced snapshot time
    """

    M: float = 1.0
    t_end: float = 2.0
    dt: float | None = None
    dt0: float = 1e-7
    dt_max: float = math.inf
    tol: float = 1e-4
    filter_P: float = 0.0
    filter_vn: float = 0.0
    filter_order: int = 16
    dealias: float = 1.5
    stat_dE: float = 1e-10
    stat_vel: float = 1e-7
    max_steps: int = 1_000_000
    energy_check: bool = True
    snapshots: int = 40
    snap_t0: float = 1e-5

    def __post_init__(self) -> None:
        def num(name, lo=None, strict=True, allow_inf=False):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or math.isnan(v) or (math.isinf(v) and not allow_inf):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
            if lo is not None and (v <= lo if strict else v < lo):
                raise ValueError(f"{name} must be {'>' if strict else '>='} {lo:g}, got {v:g}")
            object.__setattr__(self, name, float(v))

        num("M", 0.0)
        num("t_end", 0.0)
        if self.dt is not None:
            num("dt", 0.0)
        num("dt0", 0.0)
        num("dt_max", 0.0, allow_inf=True)
        num("tol", 0.0)
        num("filter_P", 0.0, strict=False)
        num("filter_vn", 0.0, strict=False)
        num("stat_dE", 0.0, strict=False)
        num("stat_vel", 0.0, strict=False)
        num("snap_t0", 0.0)
        num("dealias", 1.0, strict=False)
        for name in ("filter_order", "max_steps", "snapshots"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < (1 if name != "snapshots" else 0):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        object.__setattr__(self, "energy_check", bool(self.energy_check))

    @property
    def adaptive(self) -> bool:
        return self.dt is None

    def to_dict(self) -> dict:
        d = asdict(self)
        if math.isinf(d["dt_max"]):
            d["dt_max"] = None
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "FlowSettings":
        names = {f.name for f in fields(cls)}
        d = {k: v for k, v in d.items() if k in names}
        if d.get("dt_max") is None:
            d["dt_max"] = math.inf
        return cls(**d)


# -- operators on the velocity grid -------------------------------------------------------------
@dataclass(frozen=True)
class DynOps:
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


def _dyn(p: Params, fs: FlowSettings) -> DynOps:
    return dyn_ops(p.nmode, p.nx, fs.dealias, fs.filter_P, fs.filter_vn, fs.filter_order)


class Fields:
    """h, κ, c and their σ-derivatives on the velocity grid."""

    def __init__(self, x: np.ndarray, d: DynOps):
        X = x.reshape(3, -1)
        self.h, self.k, self.c = X @ d.B.T
        self.kp = d.D @ X[1]
        self.cp = d.D @ X[2]


# -- the mobility -------------------------------------------------------------------------------
class Mobility:
    """K(x), the velocity metric, 𝓜 = K Q Kᵀ + s Π_N and the constraint Jacobian at one state."""

    def __init__(self, x: np.ndarray, p: Params, fs: FlowSettings):
        d = _dyn(p, fs)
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
        """(F_t, F_n, ∂σμ) on the velocity grid: y = Kᵀ z divided by the grid measure."""
        mg, wm, h = self.d.mg, self.d.wm, self.f.h
        y = self.K.T @ z
        return y[:mg] / (wm * h), y[mg : 2 * mg] / (wm * h), y[2 * mg :] / wm

    def velocities(self, z: np.ndarray, dF: tuple | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(v_t, v_n, J) = −Q Kᵀ z, plus the stress-filter correction dF = (δF_t, δF_n)."""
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
        """ẋ = K v."""
        return self.K @ np.concatenate(v)

    def _filter_P_term(self) -> np.ndarray:
        """f_P = K·(velocity change caused by replacing P with Φ_P P in the forces)."""
        dF = self.stress_filter_dF()
        h = self.f.h
        dvt = -dF[0]
        dvn = -dF[1] if self.d.phi_vn_half is None else -self._filter_vn(dF[1])
        return self.rate((dvt, dvn, np.zeros_like(h)))

    def stress_filter_dF(self) -> tuple[np.ndarray, np.ndarray]:
        f, p, d = self.f, self.p, self.d
        P = stress(f, p, d)
        dP = d.phi_P @ P - P
        return p.alpha * (d.Dg @ dP) / f.h, p.alpha * f.k * dP


def stress(f: Fields, p: Params, d: DynOps) -> np.ndarray:
    """The chemical stress P = c μ_field − f + ε²(∂s c)² on the velocity grid (eq. P_stress)."""
    cs = f.cp / f.h
    css = (d.Dg @ cs) / f.h
    mu_f = dW(f.c) - p.eps**2 * css
    fdens = W(f.c) + 0.5 * p.eps**2 * cs * cs
    return f.c * mu_f - fdens + p.eps**2 * cs * cs


# -- the semi-discrete right-hand side ----------------------------------------------------------
@dataclass
class RHS:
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
    """ẋ = −𝓜(∇E − Jᵀλ) + f_P with J ẋ = 0, and the diagnostics that go with it."""
    mob = mob or Mobility(x, p, fs)
    E, grad = energy_grad(x, p)
    J, Mob = mob.J, mob.Mob
    fP = mob.fP if mob.fP is not None else 0.0
    MJ = Mob @ J.T
    lam = np.linalg.solve(J @ MJ, J @ (Mob @ grad) - (J @ fP if mob.fP is not None else 0.0))
    r = grad - J.T @ lam
    xdot = -Mob @ r + fP
    # J ẋ = 0 holds to round-off times ‖𝓜‖ (entries up to ~k⁴); remove that normal component,
    # which would otherwise reach ∇E·ẋ multiplied by λ
    xdot -= J.T @ np.linalg.solve(J @ J.T, J @ xdot)
    dF = mob.stress_filter_dF() if mob.fP is not None else None
    vt, vn, flux = mob.velocities(r, dF)
    return RHS(xdot, lam, float(grad @ xdot), float(r @ (Mob @ r)), vt, vn, flux, E, mob.f.h)


def energy_forces(x: np.ndarray, p: Params, fs: FlowSettings | None = None) -> dict:
    """Forces of the discrete energy alone (no multipliers): F_t, F_n, μ, ∂σμ on the velocity
    grid, from the explicit formulas of the module docstring (independent of the matrix K)."""
    fs = fs or FlowSettings()
    d = _dyn(p, fs)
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
    """The paper's literal velocity formulas (eqs. vt_vn, P_stress, chemical_potential_nd),
    generalised to the energy convention (½ -> f_b, β/2 -> f_m), evaluated pseudo-spectrally
    on m uniform points (default 4·Nx, fine enough that products are resolved):

        v_t = 2 f_b κ0 c ∂s u + ∂s T,   v_n = −2 f_b (∂s² u + ½ κ u²) + κ T,
        T = 2 f_m (h − 1) − α P,  μ = α μ_field − 2 f_b κ0 u,  u = κ − κ0 c.
    """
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


# -- starts -------------------------------------------------------------------------------------
PROFILES = ("sharp", "cosine")


def sharp_profile(p: Params, domains: int) -> np.ndarray:
    """c on the quadrature grid: ``domains`` equal, equally spaced c ≈ 1 arcs of total length
    2πC with the equilibrium interface profile ½[1 + tanh(d/(2√2 ε))] of W = ¼c²(1−c)²
    (arcs centred at σ = π + 2πj/domains, so σ = 0 sits in the c ≈ 0 phase)."""
    o = ops(p.nmode, p.nx)
    half = np.pi * p.C / domains
    wd = 2 * np.sqrt(2) * p.eps
    c = np.zeros(o.nx)
    for j in range(domains):
        d = np.angle(np.exp(1j * (o.sigma - np.pi - 2 * np.pi * j / domains)))  # wrapped distance
        c += 0.5 * (np.tanh((d + half) / wd) - np.tanh((d - half) / wd))
    return c


def start_state(p: Params, start, perturb: float = 0.0, rng_seed: int = 0, profile: str = "sharp") -> np.ndarray:
    """A constraint-compliant start.

    ``start`` is a seed name or a coefficient vector.  Seeds: 'uniform' = h ≡ 1, κ ≡ m, c ≡ C
    (the paper's near-uniform start; c = C may be spinodal), 'circle' = the relaxed uniform
    state of ``seeds``, and acorn / peanut / polygon with 1 / 2 / 3 c-domains (N = 2, 4, 6).
    For those three, profile 'cosine' is the ``seeds`` start verbatim (c = C + a cos kσ — a
    broad profile whose middle is spinodal, so the flow splits it into extra domains), and
    'sharp' (default) puts equilibrium tanh interfaces on the same number of domains, with the
    sharp-interface curvature κ = m + κ0(c − C) for 2 and 3 domains (closed by symmetry) and
    the round curve for one.  Then an optional Gaussian perturbation of standard deviation
    ``perturb`` on every non-zero c mode (paper App. D), the zero mode of c reset to the mass,
    and the state projected onto g = 0.
    """
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    o = ops(p.nmode, p.nx)
    nc = o.nc
    if isinstance(start, str):
        if start not in START_SEEDS:
            raise ValueError(f"unknown seed {start!r}; choose from {', '.join(START_SEEDS)}")
        if start == "uniform":
            x = np.zeros(3 * nc)
            x[0], x[nc], x[2 * nc] = 1.0, float(p.m), p.C
        elif start != "circle" and profile == "sharp":
            k = {"acorn": 1, "peanut": 2, "polygon": 3}[start]
            c = sharp_profile(p, k)
            x = np.zeros(3 * nc)
            x[0] = 1.0
            x[2 * nc :] = o.from_grid(c)
            x[nc : 2 * nc] = o.from_grid(p.m + (p.kappa0 * (c - c.mean()) if k >= 2 else 0.0 * c))
        else:
            x = seed(start, p)
    else:
        x = np.asarray(start, float)
    x = comply(x, p)
    if perturb > 0:
        rng = np.random.default_rng(rng_seed)
        x[2 * nc + 1 :] += perturb * rng.standard_normal(nc - 1)
        x = comply(x, p)
    from .newton import project

    xp, ok = project(Problem(p), x)
    if not ok or float(np.min(o.B @ xp[:nc])) <= 0:
        raise ValueError("the start could not be projected onto the constraints")
    return xp


# -- the integrator -----------------------------------------------------------------------------
@dataclass
class FlowResult:
    params: Params
    settings: FlowSettings
    series: dict  # column -> np.ndarray, one entry per recorded step (t = 0 first)
    snapshots: list  # [(row index, t, x)]
    events: list  # [{t, step, N_from, N_to, kind}]
    x: np.ndarray  # final state
    stop: str  # t_end | stationary | max_steps | step_underflow | stalled | newton_failed | energy_rise | h_nonpositive
    stats: dict = field(default_factory=dict)

    @property
    def t(self) -> float:
        return float(self.series["t"][-1])


SERIES = ("step", "t", "dt", "order", "E", *PARTS, "dEdt", "dEdt_fd", "dissipation", "N", "res_turning",
          "res_mass", "res_closure", "h_min", "vel", "rate", "newton", "err")


def _bdf_coef(omega: float | None) -> tuple[float, float, float]:
    if omega is None:
        return 1.0, -1.0, 0.0
    return (1 + 2 * omega) / (1 + omega), -(1 + omega), omega * omega / (1 + omega)


def _field_norm(dx: np.ndarray, B: np.ndarray) -> np.ndarray:
    """max |field| on the grid, per field."""
    return np.max(np.abs(dx.reshape(3, -1) @ B.T), axis=1)


class _Stepper:
    def __init__(self, p: Params, fs: FlowSettings):
        self.p, self.fs = p, fs
        self.prob = Problem(p)
        self.o = ops(p.nmode, p.nx)
        self.n = 3 * self.o.nc
        self.m = p.n_constraints
        self.nmob = 0
        self.nnewton = 0
        self.nlu = 0

    def step(self, xs: list, ts: list, k: float, order: int, lam0: np.ndarray):
        """One BDF step of size k from the history (xs, ts) (latest last).  Returns
        (y, λ, ẋ_bdf, mob, newton iterations) or None when Newton fails."""
        xn = xs[-1]
        if order == 2 and len(xs) >= 2:
            k1 = ts[-1] - ts[-2]
            om = k / k1
            a0, a1, a2 = _bdf_coef(om)
            xt = xn + om * (xn - xs[-2])
            xnm1 = xs[-2]
        else:
            a0, a1, a2 = _bdf_coef(None)
            xt = xn
            xnm1 = xn
        y = _extrapolate(xs, ts, ts[-1] + k)
        mob = Mobility(xt, self.p, self.fs)
        self.nmob += 1
        Mob = mob.Mob
        base = a1 * xn + a2 * xnm1
        if mob.fP is not None:
            base = base - k * mob.fP
        lam = np.array(lam0, float)
        n, m = self.n, self.m
        A = lu = None
        prev = math.inf
        for it in range(1, 21):
            E, grad = energy_grad(y, self.p)
            J = self.prob.jacobian(y)
            g = self.prob.constraints(y)
            # k·𝓜·R1 = a0 y + base + k 𝓜 (∇E − Jᵀλ)
            R1 = a0 * y + base + k * (Mob @ (grad - J.T @ lam))
            if not np.all(np.isfinite(R1)):
                return None
            if lu is None:
                HL = self.prob.lagrangian_hess(y, lam)
                A = np.zeros((n + m, n + m))
                A[:n, :n] = a0 * np.eye(n) + k * (Mob @ HL)
                A[:n, n:] = -k * (Mob @ J.T)
                A[n:, :n] = J
                try:
                    lu = sla.lu_factor(A, check_finite=False)
                except (ValueError, sla.LinAlgError):
                    return None
                self.nlu += 1
            sol = sla.lu_solve(lu, -np.concatenate([R1, g]), check_finite=False)
            if not np.all(np.isfinite(sol)):
                return None
            dy, dl = sol[:n], sol[n:]
            y = y + dy
            lam = lam + dl
            self.nnewton += 1
            size = float(np.max(_field_norm(dy, self.o.B)))
            if size <= NEWTON_TOL * (1 + float(np.max(_field_norm(y, self.o.B)))):
                if float(np.max(np.abs(self.prob.constraints(y)))) <= CTOL:
                    xdot = (a0 * y + a1 * xn + a2 * xnm1) / k
                    return y, lam, xdot, mob, it
            if it >= 4 and size > prev:  # diverging
                return None
            if size > 0.1 * prev:  # the chord contracts slowly: refresh the Hessian (full Newton)
                lu = None
            prev = size
        return None


def _extrapolate(xs: list, ts: list, t: float) -> np.ndarray:
    """Polynomial (degree ≤ 2) through the last points of the history, at t."""
    q = min(len(xs), 3)
    T, X = ts[-q:], xs[-q:]
    out = np.zeros_like(X[-1])
    for i in range(q):
        li = 1.0
        for j in range(q):
            if j != i:
                li *= (t - T[j]) / (T[i] - T[j])
        out += li * X[i]
    return out


def _lte_factor(ts: list, k: float, order: int) -> tuple[float, int]:
    """LTE ≈ factor·(y − predictor), predictor of degree q through the last q+1 points."""
    q = min(len(ts), 3) - 1  # predictor degree
    if order == 2 and q >= 2:
        k1, k2 = ts[-1] - ts[-2], ts[-2] - ts[-3]
        om = k / k1
        return k * k * (1 + om) ** 2 / (om * (1 + 2 * om) * (k + k1) * (k + k1 + k2)), 2
    if q >= 1:
        k1 = ts[-1] - ts[-2]
        # BDF1: LTE = k²ẍ/2, y − linear predictor = k(k+k1)ẍ/2; for BDF2 with only a linear
        # predictor this over-estimates (LTE is O(k³)): conservative for the first steps.
        return k / (k + k1), 1
    return 0.5, 0  # first step: compare with the explicit Euler predictor (see run)


def run_flow(p: Params, x0: np.ndarray, fs: FlowSettings, callback=None) -> FlowResult:
    """Integrate the gradient flow from x0 (projected onto the constraints first)."""
    t_wall = time.perf_counter()
    st = _Stepper(p, fs)
    o = st.o
    nc = o.nc
    from .newton import project

    x0p, ok = project(st.prob, np.asarray(x0, float))
    if not ok:
        raise ValueError("the start could not be projected onto the constraints")
    Bf = o.fine(FINE)
    snap_times = list(np.geomspace(min(fs.snap_t0, fs.t_end), fs.t_end, fs.snapshots)) if fs.snapshots else []
    snap_times = sorted(set(float(s) for s in snap_times if 0 < s <= fs.t_end) | {fs.t_end})

    series = {k: [] for k in SERIES}
    snapshots = []
    events = []

    def N_of(x):
        return count_interfaces(Bf @ x[2 * nc :])

    def record(step, t, dt, order, x, dEdt, dEdt_fd, diss, vel, rate, newton, err, snap):
        e = energy_parts(x, p)
        g = _cons.constraints(x, p)
        row = {"step": step, "t": t, "dt": dt, "order": order, "E": e["E"], **{k: e[k] for k in PARTS},
               "dEdt": dEdt, "dEdt_fd": dEdt_fd, "dissipation": diss, "N": N_of(x),
               "res_turning": abs(g[0]), "res_mass": abs(g[1]),
               "res_closure": float(np.hypot(g[2], g[3])) if p.closure else 0.0,
               "h_min": float(np.min(Bf @ x[:nc])), "vel": vel, "rate": rate, "newton": newton, "err": err}
        for kk in SERIES:
            series[kk].append(row[kk])
        if snap:
            snapshots.append((len(series["t"]) - 1, t, np.array(x)))
        return row

    def vel_rate(v, h, xdot):
        vt, vn, fl = v
        vel = math.sqrt(float(np.sum(h * (vt**2 + vn**2 + fl**2)) / np.sum(h)))
        return vel, float(np.max(_field_norm(xdot, o.B)))

    r0 = rhs(x0p, p, fs)
    v0, rt0 = vel_rate((r0.vt, r0.vn, r0.flux), r0.h, r0.xdot)
    row = record(0, 0.0, 0.0, 0, x0p, r0.dEdt, math.nan, r0.dissipation, v0, rt0, 0, 0.0, True)
    N_prev = row["N"]
    E_prev = row["E"]
    xs, ts = [x0p], [0.0]
    lam = r0.lam
    t = 0.0
    k = fs.dt if not fs.adaptive else min(fs.dt0, fs.dt_max, fs.t_end)
    nstep = 0
    rej_err = rej_energy = rej_newton = 0
    stop = "max_steps"
    snap_i = 0
    xdot0 = r0.xdot
    streak = 0  # consecutive rejections
    while nstep < fs.max_steps:
        if streak >= MAX_REJECT_STREAK:
            stop = "stalled"
            break
        # adaptive: land exactly on snapshot times and t_end, and near a target split the rest
        # in two so that no step is much shorter than its predecessor (BDF2 ratios stay ≤ 2);
        # fixed: every step is dt except the last, which lands on t_end, and a snapshot is the
        # first step at or past its time
        while snap_i < len(snap_times) and snap_times[snap_i] <= t * (1 + 1e-12):
            snap_i += 1
        target = (snap_times[snap_i] if snap_i < len(snap_times) else fs.t_end) if fs.adaptive else fs.t_end
        kk, snap_hit = k, False
        if t + kk >= target * (1 - 1e-12):
            kk, snap_hit = target - t, True
        elif fs.adaptive and t + 2 * kk > target:
            kk = 0.5 * (target - t)
        order = 2 if len(xs) >= 2 else 1
        out = st.step(xs, ts, kk, order, lam)
        if out is None:
            rej_newton += 1
            streak += 1
            if not fs.adaptive or kk < 1e-14 * max(1.0, t):
                stop = "newton_failed" if not fs.adaptive else "step_underflow"
                break
            k = 0.25 * kk
            continue
        y, lam_y, xdot, mob, nit = out
        E_y = float(energy_parts(y, p)["E"])
        h_min = float(np.min(Bf @ y[:nc]))
        slack = ENERGY_SLACK * (1 + abs(E_prev))
        # energy check: a BDF2 step that raises E is redone as BDF1 (minimising movement).
        # With the stress filter the flow is not a gradient flow and E may rise: no check.
        check_E = fs.energy_check and fs.filter_P == 0
        if (check_E and E_y > E_prev + slack) or h_min <= 0:
            if order == 2:
                out1 = st.step(xs, ts, kk, 1, lam)
                if out1 is not None:
                    y1, l1, xd1, mob1, nit1 = out1
                    E1 = float(energy_parts(y1, p)["E"])
                    h1 = float(np.min(Bf @ y1[:nc]))
                    if (not check_E or E1 <= E_prev + slack) and h1 > 0:
                        y, lam_y, xdot, mob, nit, E_y, h_min, order = y1, l1, xd1, mob1, nit + nit1, E1, h1, 1
            if (check_E and E_y > E_prev + slack) or h_min <= 0:
                rej_energy += 1
                streak += 1
                if not fs.adaptive:
                    stop = "energy_rise" if h_min > 0 else "h_nonpositive"
                    break
                if kk < 1e-14 * max(1.0, t):
                    stop = "step_underflow"
                    break
                k = 0.5 * kk
                continue
        # local error
        err = 0.0
        if fs.adaptive:
            fac, q = _lte_factor(ts, kk, order)
            pred = xs[-1] + kk * xdot0 if q == 0 else _extrapolate(xs[-(q + 1):], ts[-(q + 1):], t + kk)
            scale = 1.0 + _field_norm(y, o.B)
            err = float(np.max(fac * _field_norm(y - pred, o.B) / (fs.tol * scale)))
            if err > 1.0:
                rej_err += 1
                streak += 1
                k = kk * max(0.2, 0.9 * err ** (-1.0 / (order + 1)))
                if k < 1e-14 * max(1.0, t):
                    stop = "step_underflow"
                    break
                continue
        # accept
        nstep += 1
        streak = 0
        t = target if snap_hit else t + kk
        xs.append(y)
        ts.append(t)
        if len(xs) > 3:
            xs.pop(0)
            ts.pop(0)
        ry = rhs(y, p, fs)  # the exact semi-discrete right-hand side at the new state
        st.nmob += 1
        vel, rate = vel_rate((ry.vt, ry.vn, ry.flux), ry.h, ry.xdot)
        N_y = N_of(y)
        is_event = N_y != N_prev
        crossed = (not fs.adaptive and snap_i < len(snap_times) and t >= snap_times[snap_i] * (1 - 1e-12))
        row = record(nstep, t, kk, order, y, ry.dEdt, (E_y - E_prev) / kk, ry.dissipation, vel, rate, nit, err,
                     snap_hit or is_event or crossed)
        if is_event:
            events.append({"t": t, "t_prev": t - kk, "step": nstep, "N_from": int(N_prev), "N_to": int(N_y),
                           "kind": "merger" if N_y < N_prev else "creation"})
        N_prev, E_prev, lam = N_y, E_y, lam_y
        if callback is not None:
            callback(row)
        if t >= fs.t_end * (1 - 1e-12):
            stop = "t_end"
            break
        if nstep >= 3 and abs(ry.dEdt) <= fs.stat_dE * max(1.0, abs(E_y)) and vel <= fs.stat_vel:
            stop = "stationary"
            break
        if fs.adaptive:
            grow = 2.0 if err == 0 else min(2.0, max(0.2, 0.9 * err ** (-1.0 / (order + 1))))
            k = min(kk * grow, fs.dt_max)
    if not snapshots or snapshots[-1][0] != len(series["t"]) - 1:
        snapshots.append((len(series["t"]) - 1, series["t"][-1], np.array(xs[-1])))
    ser = {kk: np.asarray(v) for kk, v in series.items()}
    stats = {"steps": nstep, "rejected_error": rej_err, "rejected_energy": rej_energy, "rejected_newton": rej_newton,
             "mobility_builds": st.nmob, "newton_iterations": st.nnewton, "factorisations": st.nlu,
             "velocity_grid": _dyn(p, fs).mg, "projection_of_start": float(np.max(np.abs(x0p - np.asarray(x0, float)))),
             "wall_s": time.perf_counter() - t_wall,
             "max_res_turning": float(np.max(ser["res_turning"])), "max_res_mass": float(np.max(ser["res_mass"])),
             "max_res_closure": float(np.max(ser["res_closure"])),
             "max_energy_rise": float(np.max(np.diff(ser["E"]))) if ser["E"].size > 1 else 0.0}
    return FlowResult(p, fs, ser, snapshots, events, np.array(xs[-1]), stop, stats)
