"""Initial states: the seed registry, the uniform-state solve, constraint-compliant starts.

circle   the best uniform state (SPEC §6 / issue): h, κ, c constant with κ = m/h and
         c = C/h (turning and mass), closure automatic; h minimises the 1-D energy
             e(h) = 2π [ f_b (m − κ0 C)²/h + f_m (h − 1)² + α h W(C/h) ].
         At α = 1024, C = 0.43 ('table') the minimiser is h ≈ 0.45, where c = C/h lies
         outside the spinodal; the naive c ≡ C, h ≡ 1 is spinodal there.  With a prescribed
         area (m = 1) the uniform circle is fixed by it: h = √area.
acorn / peanut / polygon
         c = C + a cos kσ, k = 1, 2, 3 (targets N = 2, 4, 6), h ≡ 1 and, for k ≥ 2, the
         sharp-interface optimal curvature κ = m + κ0 (c − C) (paper eq. optimal_kappa)
         unless k divides m (then κ ≡ m, see seed()); every seed satisfies all four
         constraints exactly, for every turning number m.  They enclose A/π = 1 (acorn) or a
         little less; with a prescribed area the solver's projection onto g = 0 (min-norm
         Gauss–Newton steps) brings them to it (area ∈ [0.6, 1] tested).
uniform  (a flow start only) h ≡ 1, κ ≡ m, c ≡ C: the paper's near-uniform start.

Every seed is one ``SeedDef`` registered once in ``REGISTRY``; ``solve``, the sweep grid, the
flow and the CLI choices read the names from there.  A new seed is one ``register(...)`` call
in this file.  The flow's 'sharp' profile (``sharp_state``) is derived from a seed's number of
c-domains, so it needs no definition of its own.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..errors import ParamError
from .energy import W, dW
from .newton import project
from .params import Params
from .problem import Problem
from .spectral import ops
from .state import resample

SeedBuilder = Callable[[Params, "float | None"], np.ndarray]


@dataclass(frozen=True)
class SeedDef:
    """One named start.

    Parameters
    ----------
    name : str
        The name used by ``solve``, grid files and ``--seed``.
    domains : int
        Number of c ≈ 1 domains of the start (0: uniform c); the seed targets N = 2·domains
        interfaces.  Starts with ``domains ≥ 1`` also have the flow's 'sharp' profile.
    description : str
        One line for ``--help``.
    build : callable
        ``build(p, amplitude)`` → coefficient vector x = [ĥ, κ̂, ĉ] (not yet projected onto the
        constraints); ``amplitude`` is the cosine amplitude of c where that means something.
    minimiser : bool
        Offered as a minimiser seed (``solve``, grid files); False for a flow start only.
    """

    name: str
    domains: int
    description: str
    build: SeedBuilder
    minimiser: bool = True


REGISTRY: dict[str, SeedDef] = {}


def register(d: SeedDef) -> SeedDef:
    """Add a seed to ``REGISTRY`` (names are unique).

    Parameters
    ----------
    d : SeedDef
        The definition.

    Returns
    -------
    SeedDef
        ``d`` itself.
    """
    if d.name in REGISTRY:
        raise ValueError(f"seed {d.name!r} is already registered")
    REGISTRY[d.name] = d
    return d


# -- the uniform state ----------------------------------------------------------------------------
def uniform_energy(h: np.ndarray | float, p: Params) -> np.ndarray:
    """Energy of the uniform state with stretch h.

    e(h) = 2π[f_b b(C/h)(m−κ0C)²/h + f_m(h−1)² + α h W(C/h)] (paper eq. energy_full_nd with h,
    κ = m/h, c = C/h constant; b(c) = 1 + Δb·c).

    Parameters
    ----------
    h : float or ndarray
        Uniform stretch(es), > 0.
    p : Params
        Model parameters.

    Returns
    -------
    ndarray
        e(h), same shape as ``h``.
    """
    h = np.asarray(h, float)
    return (
        2
        * np.pi
        * (
            # b(c) = 1 + Δb·C/h: exactly 1 at the paper's Δb = 0
            p.bend_factor * (p.m - p.kappa0 * p.C) ** 2 * (1 + p.dbend * p.C / h) / h
            + p.metric_factor * (h - 1) ** 2
            + p.alpha * h * W(p.C / h)
        )
    )


def uniform_denergy(h: np.ndarray | float, p: Params) -> np.ndarray:
    """de/dh = 2π[−f_b(m−κ0C)²(1 + 2ΔbC/h)/h² + 2f_m(h−1) + α(W(c) − c W'(c))], c = C/h.

    Parameters
    ----------
    h : float or ndarray
        Uniform stretch(es), > 0.
    p : Params
        Model parameters.

    Returns
    -------
    ndarray
        de/dh, same shape as ``h``.
    """
    h = np.asarray(h, float)
    c = p.C / h
    return (
        2
        * np.pi
        * (
            -p.bend_factor * (p.m - p.kappa0 * p.C) ** 2 * (1 + 2 * p.dbend * p.C / h) / h**2
            + 2 * p.metric_factor * (h - 1)
            + p.alpha * (W(c) - c * dW(c))
        )
    )


def uniform_h(p: Params) -> float:
    """Global minimiser of the uniform-state energy e(h) over h > 0.

    A dense scan for the best basin, then the root of de/dh in its bracket (Brent), so the
    uniform state is a KKT point of the full problem to round-off.

    Parameters
    ----------
    p : Params
        Model parameters.

    Returns
    -------
    float
        argmin e(h).
    """
    hs = np.geomspace(1e-3, 20.0, 4000)
    e = uniform_energy(hs, p)
    i = int(np.argmin(e))
    lo, hi = hs[max(i - 1, 0)], hs[min(i + 1, hs.size - 1)]
    flo, fhi = uniform_denergy(lo, p), uniform_denergy(hi, p)
    if flo < 0 < fhi:
        return float(brentq(lambda h: float(uniform_denergy(h, p)), lo, hi, xtol=1e-15, rtol=1e-15))
    r = minimize_scalar(
        lambda h: float(uniform_energy(h, p)), bounds=(lo, hi), method="bounded", options={"xatol": 1e-13}
    )
    return float(r.x) if r.fun <= e[i] else float(hs[i])


# -- builders -------------------------------------------------------------------------------------
def _circle(p: Params, amplitude: float | None = None) -> np.ndarray:
    """The best uniform state: h = uniform_h(p), κ = m/h, c = C/h; with a prescribed area the
    only uniform closed curve that encloses it, the circle of radius h = √area (A = πh²)."""
    nc = p.n_coef
    x = np.zeros(3 * nc)
    h = uniform_h(p) if p.area is None else float(np.sqrt(p.area))
    x[0], x[nc], x[2 * nc] = h, p.m / h, p.C / h
    return x


def _flat(p: Params, amplitude: float | None = None) -> np.ndarray:
    """h ≡ 1, κ ≡ m, c ≡ C (c = C may be spinodal)."""
    nc = p.n_coef
    x = np.zeros(3 * nc)
    x[0], x[nc], x[2 * nc] = 1.0, float(p.m), p.C
    return x


def cosine_seed(p: Params, k: int, amplitude: float | None = None) -> np.ndarray:
    """c = C + a cos kσ, h ≡ 1, κ = m (k = 1) or κ = m + κ0 a cos kσ (k ≥ 2, eq. optimal_kappa).

    Parameters
    ----------
    p : Params
        Model parameters.
    k : int
        Wavenumber = number of c-domains, ≥ 1.
    amplitude : float, optional
        a; default 0.9·min(C, 1 − C), so that 0 < c < 1.

    Returns
    -------
    ndarray
        The coefficient vector; it satisfies turning, mass and (by symmetry, or for k = 1 as
        the round curve) closure exactly.
    """
    nc = p.n_coef
    x = np.zeros(3 * nc)
    a = amplitude if amplitude is not None else 0.9 * min(p.C, 1 - p.C)
    x[0] = 1.0
    x[2 * nc] = p.C
    x[2 * nc + k] = a  # cos kσ
    x[nc] = p.m
    if k >= 2 and p.m % k != 0:
        # κ = m + κ0 a cos kσ gives θ = mσ + b sin kσ (b = κ0 a/k) and, by Jacobi–Anger,
        # ∫ e^{iθ} dσ = 2π Σ_n J_n(b) [m + nk = 0]: closed exactly when k does not divide m
        # (every k ≥ 2 for m = ±1).  When k divides m (k = 1 always; the peanut at m = ±2, the
        # polygon at m = ±3) the seed starts from the round, m-times covered curve (κ ≡ m,
        # θ = mσ, closed) and lets the solver bend it.
        x[nc + k] = p.kappa0 * a
    return x


def _cosine(k: int) -> SeedBuilder:
    def build(p: Params, amplitude: float | None = None) -> np.ndarray:
        return cosine_seed(p, k, amplitude)

    return build


register(SeedDef("circle", 0, "the best uniform state, h, κ = m/h, c = C/h constant", _circle))
register(SeedDef("acorn", 1, "c = C + a cos σ on the round curve, N = 2", _cosine(1)))
register(SeedDef("peanut", 2, "c = C + a cos 2σ, κ = m + κ0 a cos 2σ, N = 4", _cosine(2)))
register(SeedDef("polygon", 3, "c = C + a cos 3σ, κ = m + κ0 a cos 3σ, N = 6", _cosine(3)))
register(SeedDef("uniform", 0, "h ≡ 1, κ ≡ m, c ≡ C", _flat, minimiser=False))

SEED_NAMES = tuple(n for n, d in REGISTRY.items() if d.minimiser)  # solve / grid seeds
START_SEEDS = tuple(REGISTRY)  # flow starts: the minimiser seeds and the flow-only ones
PROFILES = ("sharp", "cosine")  # c profile of the flow's multi-domain starts


def seed_names(given) -> list[str]:
    """The minimiser seeds named by one name, ``"all"``, or a list of them, in order, each once.

    Parameters
    ----------
    given : str or iterable of str

    Returns
    -------
    list of str

    Raises
    ------
    ParamError
        An unknown name, or none.
    """
    names: list[str] = []
    for s in [given] if isinstance(given, str) else list(given):
        if s == "all":
            names.extend(SEED_NAMES)
        elif s in SEED_NAMES:
            names.append(s)
        else:
            raise ParamError(f"unknown seed {s!r}; choose from {', '.join(SEED_NAMES)} or all")
    if not names:
        raise ParamError(f"no seed given; choose from {', '.join(SEED_NAMES)} or all")
    return list(dict.fromkeys(names))


def seed_help(names: tuple[str, ...] = START_SEEDS) -> str:
    """'name: description; ...' for the given seeds (``--help`` text).

    Parameters
    ----------
    names : tuple of str
        Registered seed names (default: every flow start).

    Returns
    -------
    str
    """
    return "; ".join(f"{n}: {REGISTRY[n].description}" for n in names)


def seed(name: str, p: Params, amplitude: float | None = None) -> np.ndarray:
    """Coefficient vector of a named minimiser seed (not yet projected onto the constraints).

    Parameters
    ----------
    name : str
        One of ``SEED_NAMES``.
    p : Params
        Model parameters.
    amplitude : float, optional
        Cosine amplitude of c (see ``cosine_seed``).

    Returns
    -------
    ndarray
        x = [ĥ, κ̂, ĉ].
    """
    if name not in SEED_NAMES:
        raise ValueError(f"unknown seed {name!r}; choose from {', '.join(SEED_NAMES)} or all")
    return REGISTRY[name].build(p, amplitude)


def comply(x: np.ndarray, p: Params) -> np.ndarray:
    """A warm start made constraint-compliant at p (paper App. D.1).

    Resample to p.nmode, set the zero mode of c so that (1/2π)∫ c h dσ = C (eq. c_total_nd),
    rescale κ so that ∫ κ h dσ = 2πm (eq. turning); higher modes are kept.  Closure is left
    to the solver's projection.

    Parameters
    ----------
    x : ndarray
        Coefficient vector at any N_mode.
    p : Params
        Target parameters.

    Returns
    -------
    ndarray
        A new coefficient vector at p.nmode.
    """
    o = ops(p.nmode, p.nx)
    nc_from = x.size // 3
    if nc_from != o.nc:
        x = resample(x, nc_from, p.nmode)
    x = np.array(x, float)
    nc = o.nc
    h = o.B @ x[:nc]
    c = o.B @ x[2 * nc :]
    k = o.B @ x[nc : 2 * nc]
    w = o.w
    # mass: shift ĉ0 so Σ w (c + s) h / 2π = C
    Hs = w * np.sum(h)
    x[2 * nc] += (2 * np.pi * p.C - w * np.sum(c * h)) / Hs
    # turning: scale κ so Σ w κ h = 2πm
    turn = w * np.sum(k * h)
    if abs(turn) > 1e-12:
        x[nc : 2 * nc] *= 2 * np.pi * p.m / turn
    return x


# -- the flow's starts ----------------------------------------------------------------------------
def sharp_profile(p: Params, domains: int) -> np.ndarray:
    """c on the quadrature grid with ``domains`` equal sharp domains.

    ``domains`` equal, equally spaced c ≈ 1 arcs of total length 2πC with the equilibrium
    interface profile ½[1 + tanh(d/(2√2 ε))] of W = ¼c²(1−c)² (arcs centred at
    σ = π + 2πj/domains, so σ = 0 sits in the c ≈ 0 phase).

    Parameters
    ----------
    p : Params
        Model parameters (C, ε, grid).
    domains : int
        Number of domains, ≥ 1.

    Returns
    -------
    ndarray
        c at the Nx grid points.
    """
    o = ops(p.nmode, p.nx)
    half = np.pi * p.C / domains
    wd = 2 * np.sqrt(2) * p.eps
    c = np.zeros(o.nx)
    for j in range(domains):
        d = np.angle(np.exp(1j * (o.sigma - np.pi - 2 * np.pi * j / domains)))  # wrapped distance
        c += 0.5 * (np.tanh((d + half) / wd) - np.tanh((d - half) / wd))
    return c


def sharp_state(p: Params, domains: int) -> np.ndarray:
    """The 'sharp' flow start with ``domains`` c-domains.

    c = ``sharp_profile``, h ≡ 1 and the sharp-interface curvature κ = m + κ0(c − c̄)
    (eq. optimal_kappa; closed by symmetry) for ≥ 2 domains, the round curve κ ≡ m for one.

    Parameters
    ----------
    p : Params
        Model parameters.
    domains : int
        Number of domains, ≥ 1.

    Returns
    -------
    ndarray
        Coefficient vector (mass and turning not yet exact: see ``comply``).
    """
    o = ops(p.nmode, p.nx)
    nc = o.nc
    c = sharp_profile(p, domains)
    x = np.zeros(3 * nc)
    x[0] = 1.0
    x[2 * nc :] = o.from_grid(c)
    x[nc : 2 * nc] = o.from_grid(p.m + (p.kappa0 * (c - c.mean()) if domains >= 2 else 0.0 * c))
    return x


def start_state(
    p: Params, start: str | np.ndarray, perturb: float = 0.0, rng_seed: int = 0, profile: str = "sharp"
) -> np.ndarray:
    """A constraint-compliant start for the gradient flow.

    ``start`` is a seed name (``START_SEEDS``) or a coefficient vector.  'uniform' = h ≡ 1,
    κ ≡ m, c ≡ C (the paper's near-uniform start; c = C may be spinodal), 'circle' = the
    relaxed uniform state, and the multi-domain seeds (acorn / peanut / polygon with
    1 / 2 / 3 c-domains, N = 2, 4, 6): profile 'cosine' is the minimiser's seed verbatim
    (c = C + a cos kσ — a broad profile whose middle is spinodal, so the flow splits it into
    extra domains), 'sharp' (default) is ``sharp_state`` on the same number of domains.  Then
    an optional Gaussian perturbation of standard deviation ``perturb`` on every non-zero c
    mode (paper App. D), the zero mode of c reset to the mass, and the state projected onto
    g = 0.

    Parameters
    ----------
    p : Params
        Model parameters.
    start : str or ndarray
        Seed name or coefficient vector (any N_mode).
    perturb : float
        Standard deviation of the perturbation of the c modes (0 = none).
    rng_seed : int
        Seed of that perturbation.
    profile : str
        'sharp' or 'cosine' (``PROFILES``).

    Returns
    -------
    ndarray
        A coefficient vector with g(x) = 0 and h > 0.
    """
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    o = ops(p.nmode, p.nx)
    nc = o.nc
    if isinstance(start, str):
        if start not in START_SEEDS:
            raise ValueError(f"unknown seed {start!r}; choose from {', '.join(START_SEEDS)}")
        d = REGISTRY[start]
        x = sharp_state(p, d.domains) if profile == "sharp" and d.domains >= 1 else d.build(p, None)
    else:
        x = np.asarray(start, float)
    x = comply(x, p)
    if perturb > 0:
        rng = np.random.default_rng(rng_seed)
        x[2 * nc + 1 :] += perturb * rng.standard_normal(nc - 1)
        x = comply(x, p)
    xp, ok = project(Problem(p), x)
    if not ok or float(np.min(o.B @ xp[:nc])) <= 0:
        raise ValueError("the start could not be projected onto the constraints")
    return xp
