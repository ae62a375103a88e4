"""Energy barriers between two certified minima of one parameter point: a minimum-energy path
on the constraint manifold and the index-1 saddle at its top.

Method.  The path is found by the simplified string method (E, Ren & Vanden-Eijnden 2007):
images x_0 … x_{n−1} with fixed ends (the two minima) take a preconditioned steepest-descent
step on the manifold g = 0,

    x_i ← P_g( x_i − Δt · Z_i (Z_iᵀ M Z_i)⁻¹ Z_iᵀ ∇E(x_i) )

(Z_i an orthonormal basis of the tangent space null(J(x_i)) ⊥ t(x_i), t the σ-shift generator,
P_g the min-norm projection onto g = 0 of ``core.newton.project``), then are redistributed
at equal arc length along the polyline through them (linear interpolation) and projected
again.  A string rather than a nudged elastic band because (i) there is no spring constant
to tune — the reparametrisation keeps the images apart, whatever the stiffness of the
spectral coefficients (bending and interface terms grow like k² – k⁴), (ii) the projection
onto g = 0 after the redistribution is the same projection the Newton code uses, and (iii)
the top image only has to be close to the saddle: it is refined by Newton below, so the
climbing image of CI-NEB buys nothing.

The metric M is fixed: ½(|∇²L(x_a)| + |∇²L(x_b)|), the absolute-value (eigenvalue-modulus)
Lagrangian Hessians at the two minima, floored at ``METRIC_FLOOR``·max|eig|.  A fixed metric
makes the path a minimum-energy path of the Riemannian metric M (the saddle and the two
minima are metric-independent critical points; only the path between them depends on M), and
preconditioning by a Hessian makes Δt ~ 0.3 stable where plain gradient steps would need
Δt ~ 1/‖∇²E‖ (~1e-4 at the paper's α = 1024).

Alignment.  The far end is first replaced by its image under O(2) (σ-shift and reversal,
``core.distance.match``) nearest to the near end, so the path does not wander along a
symmetry orbit.

Saddle.  The highest interior image is refined by Newton on the KKT system with the reduced
Hessian's inertia prescribed as one negative eigenvalue (eigenvector following): with
Hr = Zᵀ∇²L Z = V diag(μ) Vᵀ and the reduced gradient components γ = VᵀZᵀ∇E, the step is

    s_j = +γ_j / |μ_j|   for the one "uphill" mode j = u,    s_j = −γ_j / |μ_j|   for j ≠ u,

(|μ_j| floored), capped in length by a trust radius, mapped back as Z V s and projected onto
g = 0.  The uphill mode is the one overlapping most with the previous one (the path's tangent
at the start).  Where Hr has exactly one negative eigenvalue and it is mode u this is the
pure Newton step, so the convergence is quadratic.  The result is certified by
``core.stability.certificate``: exactly one reduced eigenvalue below −tol and KKT residual
≤ ``newton.kkt_tol``.

Everything here is pure: arrays and ``Params`` in, a ``Barrier`` out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import cho_factor, cho_solve, eigh

from .distance import match, reverse, shift
from .geometry import count_interfaces, fine_fields
from .newton import kkt_tol, project
from .params import Params
from .problem import Problem
from .stability import certificate, eig_tol, shift_generator

# images of the string, ends included
N_IMAGES = 17
# the string's preconditioned time step (M ≈ ∇²L: Δt = 1 would be Newton's step near a minimum;
# 0.3 keeps the explicit step stable where the path's curvature exceeds the ends' by 3×)
STRING_DT = 0.3
# stop the string when no image moves more than this (per unit Δt, coefficient norm)
STRING_TOL = 1e-4
STRING_MAX_ITER = 600
# |Δc| on the grid per string step and per saddle step at most (a trust radius in the state)
DC_MAX = 0.05
# eigenvalue floor of the metric and of the saddle step, relative to the largest |eigenvalue|
METRIC_FLOOR = 1e-6
SADDLE_MAX_ITER = 80
# the saddle search's trust radius on the M-norm of a step (M ≈ ∇²L, so ½‖Δx‖²_M ≈ the energy
# change a step can make): start, smallest, largest; the largest gain 1/|μ| of a mode
TRUST0, TRUST_MIN, TRUST_MAX = 0.3, 1e-6, 3.0
GAIN_MAX = 1e6
# the push off a higher-index critical point along its second mode (max |Δc| on the grid)
PUSH_DC = 0.05


@dataclass
class Saddle:
    """The outcome of ``saddle_search``."""

    x: np.ndarray
    E: float
    kkt: float
    converged: bool
    n_negative: int  # reduced eigenvalues below −tol (the certificate's dense spectrum)
    eigs: np.ndarray  # the certificate's smallest reduced eigenvalues
    direction: np.ndarray  # unit unstable direction (x-space)
    nit: int
    message: str
    shift_eig: float = float("nan")  # curvature along the σ-shift where the certificate keeps it

    @property
    def certified(self) -> bool:
        """Converged to tol with exactly one negative reduced eigenvalue."""
        return self.converged and self.n_negative == 1


@dataclass
class Barrier:
    """A minimum-energy path between two minima and its transition state.

    ``status`` is one of ``certified`` (index-1 saddle, KKT at tol), ``not_index1`` (converged,
    but the Hessian's inertia is not one negative eigenvalue), ``saddle_failed`` (the Newton
    refinement did not converge), ``no_barrier`` (the path's highest image is an end: the
    higher end is not separated from the lower by a barrier on this path), ``bad_ends`` (an
    end is not a certified minimum, or the projection failed).
    """

    params: Params
    status: str
    message: str
    E_a: float = float("nan")
    E_b: float = float("nan")
    E_saddle: float = float("nan")
    saddle: np.ndarray | None = None
    unstable: np.ndarray | None = None  # the saddle's unit negative-curvature direction
    saddle_eigs: np.ndarray = field(default_factory=lambda: np.zeros(0))
    saddle_kkt: float = float("nan")
    saddle_shift_eig: float = float("nan")  # the curvature along the σ-shift (Saddle.shift_eig)
    x_a: np.ndarray | None = None
    x_b: np.ndarray | None = None  # the far end's O(2) image nearest to x_a
    path: np.ndarray | None = None  # (n_images, n) images
    path_E: np.ndarray = field(default_factory=lambda: np.zeros(0))
    path_N: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    string_nit: int = 0
    saddle_nit: int = 0
    n_maxima: int = 0  # interior local maxima of the path's energy profile

    @property
    def barrier_a(self) -> float:
        """E_saddle − E_a: the barrier out of the first minimum."""
        return self.E_saddle - self.E_a

    @property
    def barrier_b(self) -> float:
        """E_saddle − E_b: the barrier out of the second minimum."""
        return self.E_saddle - self.E_b

    @property
    def certified(self) -> bool:
        """The saddle is a certified index-1 saddle."""
        return self.status == "certified"


def tangent_basis(prob: Problem, x: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
    """An orthonormal basis Z of the tangent space null(J(x)) ⊥ t(x) (t the σ-shift generator,
    left out when it vanishes, as for a uniform state).

    Parameters
    ----------
    prob : Problem
        The problem.
    x : ndarray
        State.
    J : ndarray, optional
        ∂g/∂x at x.

    Returns
    -------
    ndarray
        (n, n − rank) with orthonormal columns.
    """
    J = prob.jacobian(x) if J is None else J
    t = shift_generator(x, prob)
    A = J.T
    if np.linalg.norm(t) > 1e-10 * max(1.0, float(np.linalg.norm(x))):
        A = np.hstack([A, t[:, None]])
    Q, _ = np.linalg.qr(A, mode="complete")
    return Q[:, A.shape[1] :]


def _abs_hessian(prob: Problem, x: np.ndarray) -> np.ndarray:
    """|∇²L(x)| = V|Λ|Vᵀ with the least-squares multipliers at x, |Λ| floored at
    METRIC_FLOOR·max|Λ|."""
    _, grad = prob.energy_grad(x)
    J = prob.jacobian(x)
    lam = prob.multipliers(grad, J)
    HL = prob.lagrangian_hess(x, lam)
    mu, V = np.linalg.eigh(0.5 * (HL + HL.T))
    a = np.abs(mu)
    a = np.maximum(a, METRIC_FLOOR * float(a.max()))
    # V diag(a) Vᵀ
    return (V * a) @ V.T


def metric(prob: Problem, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """The string's fixed metric M = ½(|∇²L(xa)| + |∇²L(xb)|) (module docstring).

    Parameters
    ----------
    prob : Problem
        The problem.
    xa, xb : ndarray
        The two ends.

    Returns
    -------
    ndarray
        (n, n), symmetric positive definite.
    """
    return 0.5 * (_abs_hessian(prob, xa) + _abs_hessian(prob, xb))


def _constraint_normals(prob: Problem, x: np.ndarray) -> np.ndarray:
    """A = [Jᵀ, t] (t the σ-shift generator, left out when it vanishes): the directions the
    tangent space is orthogonal to."""
    J = prob.jacobian(x)
    t = shift_generator(x, prob)
    if np.linalg.norm(t) > 1e-10 * max(1.0, float(np.linalg.norm(x))):
        return np.hstack([J.T, t[:, None]])
    return J.T


def descent(prob: Problem, x: np.ndarray, Mc: tuple) -> np.ndarray:
    """The M-gradient of E within the tangent space, d = M⁻¹(∇E − Aν) with Aᵀd = 0.

    The minimiser of ½dᵀMd − ∇Eᵀd over Aᵀd = 0 (A = [Jᵀ, t]) with the sign reversed:
    ν = (AᵀM⁻¹A)⁻¹AᵀM⁻¹∇E; −d is the preconditioned steepest-descent direction on the manifold.

    Parameters
    ----------
    prob : Problem
        The problem.
    x : ndarray
        A feasible state.
    Mc : tuple
        ``scipy.linalg.cho_factor(M)``.

    Returns
    -------
    ndarray
    """
    _, grad = prob.energy_grad(x)
    A = _constraint_normals(prob, x)
    u = cho_solve(Mc, grad)
    W = cho_solve(Mc, A)
    # d = M⁻¹∇E − M⁻¹A (AᵀM⁻¹A)⁻¹ AᵀM⁻¹∇E
    return u - W @ np.linalg.solve(A.T @ W, A.T @ u)


def _cap(prob: Problem, x: np.ndarray, step: np.ndarray, dc_max: float) -> np.ndarray:
    """step scaled so that |Δc| ≤ dc_max on the grid and h stays ≥ ½h."""
    hmin_tmax = prob.step_bounds(x, step, 0.5, dc_max)
    if hmin_tmax is None:
        o = prob.o
        nc = o.nc
        h = o.B @ x[:nc]
        dh = o.B @ step[:nc]
        neg = dh < 0
        tmax = min(1.0, float(np.min(0.5 * h[neg] / -dh[neg]))) if np.any(neg) else 1.0
        dc = float(np.max(np.abs(o.B @ step[2 * nc :])))
        if dc > dc_max:
            tmax = min(tmax, dc_max / dc)
    else:
        tmax = hmin_tmax[1]
    return step * tmax


def _redistribute(path: np.ndarray) -> np.ndarray:
    """The images moved to equal arc length along the polyline through them (ends fixed)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return path.copy()
    target = np.linspace(0.0, s[-1], path.shape[0])
    out = np.empty_like(path)
    for j in range(path.shape[1]):  # linear interpolation, coordinate by coordinate
        out[:, j] = np.interp(target, s, path[:, j])
    return out


def string_path(
    prob: Problem,
    xa: np.ndarray,
    xb: np.ndarray,
    n_images: int = N_IMAGES,
    dt: float = STRING_DT,
    tol: float = STRING_TOL,
    max_iter: int = STRING_MAX_ITER,
) -> tuple[np.ndarray, int, bool]:
    """A minimum-energy path from xa to xb on g = 0 by the simplified string method
    (module docstring).

    Parameters
    ----------
    prob : Problem
        The problem.
    xa, xb : ndarray
        The two ends (minima, xb already aligned to xa); kept fixed.
    n_images : int
        Images, ends included.
    dt : float
        Preconditioned time step.
    tol : float
        Stop once no image moves more than tol·dt in an iteration.
    max_iter : int
        Iteration limit.

    Returns
    -------
    (ndarray, int, bool)
        The images (n_images, n), the iterations taken, and whether the string converged.
    """
    M = metric(prob, xa, xb)
    Mc = cho_factor(M)
    # the straight line between the ends, each image projected onto g = 0
    lam = np.linspace(0.0, 1.0, n_images)[:, None]
    path = (1 - lam) * xa[None, :] + lam * xb[None, :]
    for i in range(1, n_images - 1):
        path[i] = project(prob, path[i])[0]
    converged = False
    it = 0
    for k in range(1, max_iter + 1):
        it = k
        new = path.copy()
        for i in range(1, n_images - 1):
            x = path[i]
            step = -dt * descent(prob, x, Mc)
            new[i] = x + _cap(prob, x, step, DC_MAX)
        new = _redistribute(new)
        for i in range(1, n_images - 1):
            new[i] = project(prob, new[i])[0]
        move = float(np.max(np.linalg.norm(new - path, axis=1)))
        path = new
        if move <= tol * dt:
            converged = True
            break
    return path, it, converged


def saddle_search(
    prob: Problem,
    x0: np.ndarray,
    guide: np.ndarray | None = None,
    tol: float = 1e-8,
    max_iter: int | None = None,
    M: np.ndarray | None = None,
) -> Saddle:
    """Refine x0 to an index-1 saddle of E on g = 0 by eigenvector following (module docstring).

    The reduced Hessian is diagonalised relative to the metric: Hr v = μ Mr v with
    Mr = ZᵀMZ (so μ ≈ 1 near a minimum whatever the stiffness of the coefficients); with
    γ = VᵀZᵀ∇E the step is s_j = −γ_j/|μ_j| and s_u = +γ_u/|μ_u| along the tracked uphill
    mode u, each gain capped at GAIN_MAX, the whole step capped at a trust radius in the
    M-norm that adapts to the reduced gradient's M⁻¹-norm.

    Parameters
    ----------
    prob : Problem
        The problem.
    x0 : ndarray
        Start (projected onto g = 0 first).
    guide : ndarray, optional
        A direction the unstable mode should follow at the start (the path's tangent); the
        lowest reduced mode without it.
    tol : float
        KKT tolerance (``newton.kkt_tol``'s floor applies).
    max_iter : int, optional
        Iteration limit (``SADDLE_MAX_ITER``).
    M : ndarray, optional
        The metric (symmetric positive definite); |∇²L(x0)| without it.

    Returns
    -------
    Saddle
        With the certificate's count of negative reduced eigenvalues at the final state.
    """
    max_iter = SADDLE_MAX_ITER if max_iter is None else max_iter
    x, ok = project(prob, x0)
    if not ok:
        return Saddle(x, float("nan"), float("nan"), False, -1, np.zeros(0), np.zeros_like(x), 0, "projection failed")
    if M is None:
        M = _abs_hessian(prob, x)
    up = None if guide is None else guide / max(float(np.sqrt(guide @ M @ guide)), 1e-300)
    radius = TRUST0
    merit_old = np.inf
    kkt = np.inf
    nit = 0
    converged = False
    message = f"no convergence in {max_iter} iterations"
    for nit in range(1, max_iter + 1):
        E, grad = prob.energy_grad(x)
        J = prob.jacobian(x)
        t = shift_generator(x, prob)
        lam, kkt, _ = prob.kkt(x, grad, J, t)
        HL = prob.lagrangian_hess(x, lam)
        scale = float(np.max(np.abs(np.diag(HL))))
        if kkt <= kkt_tol(tol, scale, x):
            converged = True
            message = f"KKT residual {kkt:.2e} after {nit - 1} Newton steps"
            break
        Z = tangent_basis(prob, x, J)
        Hr = Z.T @ HL @ Z
        Mr = Z.T @ M @ Z
        # Hr V = Mr V diag(μ), Vᵀ Mr V = I
        mu, V = eigh(0.5 * (Hr + Hr.T), 0.5 * (Mr + Mr.T))
        gam = V.T @ (Z.T @ grad)
        modes = Z @ V  # the reduced eigenvectors in x-space, M-orthonormal
        # the uphill mode: the one along the previous uphill direction (mode tracking), else the lowest
        u = 0 if up is None else int(np.argmax(np.abs(modes.T @ (M @ up))))
        gain = np.minimum(1.0 / np.maximum(np.abs(mu), 1e-300), GAIN_MAX)
        s = -gam * gain
        s[u] = gam[u] * gain[u]
        # the M-norm of the step is ‖s‖ (M-orthonormal modes); the merit ‖γ‖ = ‖Zᵀ∇E‖ in M⁻¹
        merit = float(np.linalg.norm(gam))
        if merit < 0.5 * merit_old:
            radius = min(TRUST_MAX, 2.0 * radius)
        elif merit > merit_old:
            radius = max(TRUST_MIN, 0.25 * radius)
        merit_old = merit
        n = float(np.linalg.norm(s))
        if n > radius:
            s *= radius / n
        step = _cap(prob, x, modes @ s, DC_MAX)
        v = modes[:, u]
        up = v if up is None or float(v @ M @ up) >= 0 else -v
        xn, ok = project(prob, x + step, J)
        if not ok or prob.min_h(xn) <= 0:
            message = "projection onto the constraints failed"
            break
        x = xn
    return _certify(prob, x, kkt, converged, nit, message)


def _certify(prob: Problem, x: np.ndarray, kkt: float, converged: bool, nit: int, message: str) -> Saddle:
    """The Saddle record at x: the reduced spectrum on null(J) ⊥ t (the shift left out, as the
    continuous problem's exact zero mode), negative eigenvalues counted below −eig_tol; the
    certificate's verdict with the shift kept (where quadrature aliasing breaks the symmetry,
    ``core.stability``) is kept beside it as ``shift_eig``."""
    E = prob.energy(x)
    _, grad = prob.energy_grad(x)
    J = prob.jacobian(x)
    lam = prob.multipliers(grad, J)
    HL = prob.lagrangian_hess(x, lam)
    Z = tangent_basis(prob, x, J)
    Hr = Z.T @ HL @ Z
    mu, V = np.linalg.eigh(0.5 * (Hr + Hr.T))
    tol = eig_tol(HL)
    n_neg = int(np.sum(mu < -tol))
    d = Z @ V[:, 0]
    cert = certificate(prob, x, lam)
    shift_eig = float("nan")
    if cert.shift_kept:
        # the shift's own curvature: the Rayleigh quotient of ∇²L along the normalised generator
        # made tangent (its component along Jᵀ removed)
        t = shift_generator(x, prob)
        Q, _ = np.linalg.qr(J.T)
        t = t - Q @ (Q.T @ t)
        if np.linalg.norm(t) > 0:
            t /= np.linalg.norm(t)
            shift_eig = float(t @ HL @ t)
    return Saddle(
        x, float(E), float(kkt), converged, n_neg, mu[:4].copy(), d / np.linalg.norm(d), nit, message, shift_eig
    )


def _lower_index(prob: Problem, sd: Saddle, tol: float, M: np.ndarray) -> Saddle | None:
    """From a converged critical point of index ≥ 2: the saddle search restarted from it pushed
    ±PUSH_DC (in max |Δc| on the grid) along its second-lowest reduced mode, following its
    lowest; the first certified index-1 saddle, or None."""
    x = sd.x
    Z = tangent_basis(prob, x)
    _, grad = prob.energy_grad(x)
    lam = prob.multipliers(grad, prob.jacobian(x))
    HL = prob.lagrangian_hess(x, lam)
    Hr = Z.T @ HL @ Z
    mu, V = np.linalg.eigh(0.5 * (Hr + Hr.T))
    v1, v2 = Z @ V[:, 0], Z @ V[:, 1]
    o = prob.o
    dc = float(np.max(np.abs(o.B @ v2[2 * o.nc :])))
    for sign in (1.0, -1.0):
        start = x + sign * (PUSH_DC / max(dc, 1e-12)) * v2
        out = saddle_search(prob, start, v1, tol, M=M)
        if out.certified:
            return out
    return None


def interface_counts(path: np.ndarray, p: Params) -> np.ndarray:
    """The interface count N (``geometry.count_interfaces`` on the fine grid) of every image.

    Parameters
    ----------
    path : ndarray
        (k, n) states.
    p : Params
        Parameters.

    Returns
    -------
    ndarray of int
    """
    return np.array([count_interfaces(fine_fields(x, p)[3]) for x in path], dtype=int)


def align(xa: np.ndarray, xb: np.ndarray, p: Params) -> np.ndarray:
    """The image of xb under the grid's exact symmetries nearest to xa: the reversal if it helps
    and the σ-shift nearest to ``core.distance.match``'s rounded to a multiple of 2π/Nx.

    An arbitrary shift is a symmetry of the discrete problem only up to quadrature aliasing
    (``core.distance``): at N_mode 16 it turned the peanut's smallest reduced eigenvalue
    (3.2e-3) into −1.9e-3.  A shift by whole grid steps permutes the quadrature nodes, so the
    image is a minimum with the very same energy and spectrum.

    Parameters
    ----------
    xa, xb : ndarray
        States.
    p : Params
        Their parameters (N_mode, Nx).

    Returns
    -------
    ndarray
    """
    nc = p.n_coef
    m = match(np.asarray(xa, float), np.asarray(xb, float), nc)
    step = 2 * np.pi / p.nx
    r = reverse(xb, nc) if m.reversed else np.asarray(xb, float)
    return shift(r, step * round(m.shift / step), nc)


def barrier(
    p: Params,
    xa: np.ndarray,
    xb: np.ndarray,
    tol: float = 1e-8,
    n_images: int = N_IMAGES,
    prob: Problem | None = None,
) -> Barrier:
    """The minimum-energy path between two minima of one point and its index-1 saddle.

    Parameters
    ----------
    p : Params
        The parameter point (both states are solutions of it).
    xa, xb : ndarray
        Two certified minima (coefficient vectors of p's resolution).
    tol : float
        KKT tolerance of the saddle.
    n_images : int
        Images of the string, ends included.
    prob : Problem, optional
        Reuse this problem.

    Returns
    -------
    Barrier
        Heights from both sides (``barrier_a``, ``barrier_b``), the saddle state and its
        certificate, the path's energies and interface counts, a status and a message.
    """
    prob = prob or Problem(p)
    xa = np.asarray(xa, float)
    xb = align(xa, xb, p)
    ends = []
    for name, x in (("a", xa), ("b", xb)):
        xp, ok = project(prob, x)
        if not ok:
            return Barrier(p, "bad_ends", f"end {name} could not be projected onto the constraints")
        cert = certificate(prob, xp)
        if not cert.stable:
            return Barrier(p, "bad_ends", f"end {name} is not a minimum (min reduced eigenvalue {cert.min_eig:.3g})")
        ends.append(xp)
    xa, xb = ends
    Ea, Eb = prob.energy(xa), prob.energy(xb)
    path, snit, sconv = string_path(prob, xa, xb, n_images)
    pE = np.array([prob.energy(x) for x in path])
    pN = interface_counts(path, p)
    inner = pE[1:-1]
    n_max = int(np.sum((inner > pE[:-2]) & (inner > pE[2:])))
    base = Barrier(p, "", "", Ea, Eb, x_a=xa, x_b=xb, path=path, path_E=pE, path_N=pN, string_nit=snit, n_maxima=n_max)
    top = int(np.argmax(pE))
    if top in (0, n_images - 1):
        base.status = "no_barrier"
        base.message = f"the path's highest image is end {'a' if top == 0 else 'b'}"
        return base
    guide = path[top + 1] - path[top - 1]
    sd = saddle_search(prob, path[top], guide, tol, M=metric(prob, xa, xb))
    string = f"string {'converged' if sconv else 'not converged'} in {snit} iterations"
    if sd.converged and sd.n_negative >= 2:
        # a higher-index critical point (a symmetric one: the position of a nucleating domain
        # relative to the others is a near-zero mode, which the symmetric place can make
        # negative): pushed off it along the second mode, the search descends along that mode
        better = _lower_index(prob, sd, tol, metric(prob, xa, xb))
        if better is not None:
            sd = better
    base.saddle, base.unstable, base.E_saddle = sd.x, sd.direction, sd.E
    base.saddle_eigs, base.saddle_kkt, base.saddle_nit = sd.eigs, sd.kkt, sd.nit
    base.saddle_shift_eig = sd.shift_eig
    if not sd.converged:
        base.status, base.message = "saddle_failed", f"{sd.message}; {string}"
    elif sd.n_negative != 1:
        base.status = "not_index1"
        base.message = f"{sd.n_negative} negative reduced eigenvalues (want 1); {string}"
    else:
        base.status = "certified"
        base.message = f"index-1 saddle, {sd.message}; {string}"
    return base
