"""Compiled kernels (numba) for the Newton iteration: E and ∇E, g, ∂g/∂x, ∇²L, the chord
projection, the KKT residual, the augmented system, the step bounds, the Cholesky factorisation
and solve (the blocks ``core.sqp.compiled_iteration`` is compiled over); for the certificate,
``symmetric_part`` and ``lowest_eig_spd`` (Lanczos with a Cholesky proof); for the
classification, ``self_intersects``.

Each kernel computes what the NumPy function it names computes, with the same formulas and the
same steps, in one compiled call instead of 20–100 NumPy calls: at N_mode = 32 (195 unknowns)
an iteration was otherwise two thirds call overhead (``benchmarks/iteration_floor.py``: 1.56 ms
against a 0.51 ms floor of its dense algebra; 0.70–0.82 ms against 0.46–0.50 ms now).
The dense products stay BLAS calls; the sums run in another order, and the Gram matrices of
the energy come from a real DFT written as a product (F = (w d/2)·[cos kσ, −sin kσ],
8×128·128×65) where ``Ops.gram`` calls the FFT, so the two paths agree to round-off, not bit
for bit (tests/test_kernels.py).

``Problem`` uses them when numba imports and ``NUMBA_DISABLE_JIT`` is not set (``AVAILABLE``)
and ``ENABLED`` is true; otherwise the NumPy functions run.  The first call of each kernel
compiles it (~30 s for all of them, once per machine and source change: ``cache=True`` keeps
the machine code next to this file, in ``__pycache__``; a process then loads them in ~0.7 s).
The energy's densities are not written here: the pointwise loops of ``energy_grad`` and
``_lagrangian_hess`` call the functions of ``core.terms`` (the source the NumPy path runs),
summed by two small functions generated from ``terms.TERMS``; numba's cache does not see a
change of core/terms.py, so ``terms_cache_fresh`` guards it with a hash of that file.
"""

from __future__ import annotations

import hashlib
from typing import NamedTuple

import numpy as np

from . import energy as _energy
from . import terms as _terms

try:
    import numba

    # NUMBA_DISABLE_JIT=1 would run these loops as plain Python (~100x slower than NumPy): it
    # selects the NumPy path instead (no compilation, ~0.7 s less start-up per process)
    AVAILABLE = not getattr(numba.config, "DISABLE_JIT", 0)
except ImportError:
    AVAILABLE = False

TWO_PI = 2.0 * np.pi


def _jit(f):
    """numba.njit when numba is there, else the plain function (never called then).

    error_model="numpy": a division by zero gives inf/nan as in NumPy (numba's default raises
    ZeroDivisionError), so a state with h = 0 somewhere evaluates to non-finite values and gets
    the same status on both paths."""
    return numba.njit(cache=True, nogil=True, error_model="numpy")(f) if AVAILABLE else f


class KernelOperands(NamedTuple):
    """The arrays ``core.kernels`` takes, contiguous, for one (Params) (``problem._kernel_operands``),
    and whether the closure pair is constrained: the operand of the compiled iteration (``core.sqp``)."""

    pars: np.ndarray  # (f_b, f_m, α, κ0, αε²/2, w, m, C)
    P: np.ndarray  # the energy terms' coefficients (core.terms.coefficients)
    B: np.ndarray
    D: np.ndarray
    A: np.ndarray
    Cm: np.ndarray  # cos kσ on the grid, k = 0..Nx/2 (the DFT of the Gram weights)
    Sm: np.ndarray  # sin kσ
    g0: np.ndarray
    g1: np.ndarray
    dperm: np.ndarray
    dscale: np.ndarray
    closure: bool  # the closure pair is in the constraint set


# -- LAPACK and BLAS, bound by name ----------------------------------------------------------
# dpotrf, dpotrs and dsyrk, the routines scipy.linalg.lapack / .blas call: the address SciPy
# exports for each is registered with LLVM as a symbol at import, and the compiled code calls the
# symbol, so it is resolved again whenever the cached machine code is loaded (a ctypes pointer
# would be baked into the code, and numba refuses to cache that).  Fortran convention: every
# argument by address.  Without the binding (an unusual SciPy or numba) no kernel is used.
if AVAILABLE:
    try:
        import llvmlite.binding as _llvm
        from numba.core.extending import get_cython_function_address

        def _fortran(module: str, name: str, nargs: int):
            _llvm.add_symbol("loopsweep_" + name, get_cython_function_address(module, name))
            return numba.types.ExternalFunction("loopsweep_" + name, numba.types.void(*[numba.types.voidptr] * nargs))

        _dpotrf = _fortran("scipy.linalg.cython_lapack", "dpotrf", 5)  # (uplo, n, a, lda, info)
        _dpotrs = _fortran("scipy.linalg.cython_lapack", "dpotrs", 8)  # (uplo, n, nrhs, a, lda, b, ldb, info)
        _dsyrk = _fortran("scipy.linalg.cython_blas", "dsyrk", 10)  # (uplo, trans, n, k, α, a, lda, β, c, ldc)
    except Exception:  # pragma: no cover - an unusual SciPy or numba
        AVAILABLE = False

ENABLED = AVAILABLE  # tests switch it off to compare the two paths
# newton_sqp's whole iteration in one compiled call (core.sqp.compiled_iteration); tests switch
# it off to compare it with the same iteration run in Python over the kernels
ITERATE = AVAILABLE


def active() -> bool:
    """True when the kernels are compiled and switched on (``AVAILABLE`` and ``ENABLED``).

    Returns
    -------
    bool
    """
    return AVAILABLE and ENABLED


# -- the energy's density, from the terms of core.terms ----------------------------------------
# The pointwise loops below call two functions generated here from ``terms.TERMS`` (the terms'
# own functions, compiled by numba from the source NumPy runs): _pointwise1 returns
# (e, e_h, e_κ, e_c, e_p) and _pointwise2 the second derivatives of ``energy.gram_slots``, each
# a sum over the terms in rank order of the slots they declare, as ``energy`` sums them.
def _pointwise_source(terms: tuple) -> tuple[str, dict]:
    ts = _terms.summed(terms)
    env: dict = {}
    l1 = ["def _pointwise1(h, k, c, p, P):"]
    l2 = ["def _pointwise2(h, k, c, p, P):"]
    for j, t in enumerate(ts):
        env[f"e_{j}"], env[f"d1_{j}"], env[f"d2_{j}"] = t.e, t.d1, t.d2
        l1.append(f"    t{j} = d1_{j}(h, k, c, p, P)  # {t.name}")
        l2.append(f"    t{j} = d2_{j}(h, k, c, p, P)  # {t.name}")

    def total(slots, slot, nz):
        i = slots.index(slot)
        parts = [f"t{j}[{i}]" for j, t in enumerate(ts) if slot in nz(t)]
        return " + ".join(parts) if parts else "0.0"

    e = " + ".join(f"e_{j}(h, k, c, p, P)" for j in range(len(ts)))
    first = [total(_terms.FIRST, s, lambda t: t.first) for s in _terms.FIRST]
    l1.append(f"    return ({e}, {', '.join(first)})")
    second = [total(_terms.SECOND, s, lambda t: t.second) for s in _energy.gram_slots(terms)]
    l2.append(f"    return ({', '.join(second)},)")
    return "\n".join(l1) + "\n\n" + "\n".join(l2) + "\n", env


POINTWISE_SOURCE, _env = _pointwise_source(_terms.TERMS)
exec(compile(POINTWISE_SOURCE, "<core.kernels: pointwise densities of core.terms>", "exec"), _env)
_pointwise1 = _terms._jitable(_env["_pointwise1"])
_pointwise2 = _terms._jitable(_env["_pointwise2"])
# the Gram rows of _lagrangian_hess (-1: not formed), compile-time constants
_SLOTS = _energy.gram_slots(_terms.TERMS)
_NG = len(_SLOTS)
_HH, _HK, _HC, _KK, _KC, _CC, _HP, _PP, _KP, _CP = (
    _SLOTS.index(s) if s in _SLOTS else -1 for s in ("hh", "hk", "hc", "kk", "kc", "cc", "hp", "pp", "kp", "cp")
)

# -- the guard of the on-disk cache against a change of core/terms.py ------------------------
# numba keys a cached kernel on the source of the file it is defined in (this one), not on the
# files of the functions it calls: a kernel compiled before core/terms.py changed would be loaded
# with the old densities.  _terms_stamp returns, from its cached machine code, the hash of
# core/terms.py it was compiled with; ``terms_cache_fresh`` compares it with the file's hash now
# and on a mismatch empties the cache of every kernel here (Dispatcher.recompile), so each is
# compiled again from the current terms at its next call.  It runs before the first kernel
# operands are built (``core.problem._kernel_operands``), i.e. before any kernel that reads
# the terms is called in the process.  (A process that imported the old terms and compiles a
# kernel only after the file changed could still write an old kernel after the check of a newer
# process: edit core/terms.py with no run in progress.)
with open(_terms.__file__, "rb") as _f:
    TERMS_HASH = int(hashlib.sha256(_f.read() + POINTWISE_SOURCE.encode()).hexdigest()[:15], 16)
_checked = False


@_jit
def _terms_stamp():
    return TERMS_HASH


def terms_cache_fresh() -> bool:
    """Check once per process that the cached kernels were compiled from the current
    core/terms.py, and flush every kernel's cache if not (the comment above).

    Returns
    -------
    bool
        True if the cache was fresh (or already checked, or there are no kernels); False if it
        was flushed.
    """
    global _checked
    if _checked or not AVAILABLE:
        return True
    _checked = True
    if _terms_stamp() == TERMS_HASH:
        return True
    for d in _dispatchers():
        d.recompile()  # no signature in memory: this only empties its cache
    return False


def _dispatchers() -> list:
    """Every compiled function of this module (the numba dispatchers among its globals)."""
    return [v for v in globals().values() if isinstance(v, numba.core.registry.CPUDispatcher)]


@_jit
def energy_grad(x, pars, P, B, D):
    """(E, ∂E/∂x): ``energy.energy_grad`` (the densities of ``core.terms`` at the coefficients
    P = ``terms.coefficients``; pars = (f_b, f_m, α, κ0, αε²/2, w, m, C)).

    Returns
    -------
    tuple
        (E, ∂E/∂x).
    """
    w = pars[5]
    nc = B.shape[1]
    nx = B.shape[0]
    h = B @ x[:nc]
    k = B @ x[nc : 2 * nc]
    c = B @ x[2 * nc :]
    cp = D @ x[2 * nc :]
    G3 = np.empty((3, nx))
    ep = np.empty(nx)
    e = 0.0
    for i in range(nx):
        # e = Σ_t e_t and its first derivatives at point i
        ei, eh, ek, ec, epi = _pointwise1(h[i], k[i], c[i], cp[i], P)
        e += ei
        G3[0, i] = w * eh
        G3[1, i] = w * ek
        G3[2, i] = w * ec
        ep[i] = w * epi
    G = G3 @ B  # Bᵀ(w ∂e), (3, nc)
    G[2] += ep @ D  # + Dᵀ(w ∂e/∂p)
    return w * e, G.ravel()


@_jit
def constraints(x, pars, B, A, closure):
    """g(x): ``constraints._values`` (turning, mass and, with ``closure``, the closure pair).

    Returns
    -------
    ndarray
        g, length 4 (2 without closure).
    """
    w, m, C = pars[5], pars[6], pars[7]
    nc = B.shape[1]
    h = B @ x[:nc]
    k = B @ x[nc : 2 * nc]
    c = B @ x[2 * nc :]
    q = k * h
    g = np.empty(4 if closure else 2)
    g[0] = w * q.sum() - TWO_PI * m
    g[1] = w * (c @ h) / TWO_PI - C
    if closure:
        th = A @ q
        g[2] = w * (h @ np.cos(th))
        g[3] = w * (h @ np.sin(th))
    return g


@_jit
def min_h(x, B):
    """min h on the grid: ``Problem.min_h``.

    Returns
    -------
    float
    """
    return (B @ x[: B.shape[1]]).min()


@_jit
def jacobian(x, pars, B, A, closure):
    """∂g/∂x: ``constraints._jacobian``.

    Returns
    -------
    ndarray
        (n_constraints, 3nc).
    """
    w = pars[5]
    nc = B.shape[1]
    h = B @ x[:nc]
    k = B @ x[nc : 2 * nc]
    c = B @ x[2 * nc :]
    J = np.zeros((4 if closure else 2, 3 * nc))
    J[0, :nc] = (w * k) @ B
    J[0, nc : 2 * nc] = (w * h) @ B
    J[1, :nc] = (w * c) @ B / TWO_PI
    J[1, 2 * nc :] = (w * h) @ B / TWO_PI
    if closure:
        th = A @ (k * h)
        ct, st = np.cos(th), np.sin(th)
        for row in range(2):
            val, dval = (ct, -st) if row == 0 else (st, ct)
            # ∂/∂θ of Σ w h ψ(θ), pulled back through θ = A q
            r = (w * h * dval) @ A
            J[2 + row, :nc] = (w * val + r * k) @ B
            J[2 + row, nc : 2 * nc] = (r * h) @ B
    return J


@_jit
def _syrk(Q, alpha, beta, C):
    """C ← α·QᵀQ + β·C on the upper triangle of the C-ordered square C (dsyrk on the Fortran
    views, lower: Q's Fortran view is Qᵀ), the strict lower triangle left as it was."""
    ints = np.empty(4, np.int32)
    ints[0], ints[1], ints[2], ints[3] = ord("L"), ord("N"), C.shape[0], Q.shape[0]
    ab = np.array([alpha, beta])
    n = ints[2:].ctypes
    _dsyrk(ints[0:].ctypes, ints[1:].ctypes, n, ints[3:].ctypes, ab[0:].ctypes, Q.ctypes, n, ab[1:].ctypes, C.ctypes, n)


@_jit
def lagrangian_hess(x, lam, pars, P, B, D, A, Cm, Sm, g0, g1, dperm, dscale, closure):
    """∇²E − Σ λ_j ∇²g_j: ``Problem.lagrangian_hess`` (``energy._hess_grid`` with the Gram
    coefficients of ``constraints.gram_coeffs``, then ``constraints.add_closure_dense``).

    Cm, Sm: cos kσ, sin kσ on the grid (k = 0..Nx/2) for the DFT of the Gram weights; g0, g1,
    dperm, dscale: ``Ops.gidx`` and the signed permutation of ``Ops.times_Dc``.

    Returns
    -------
    ndarray
        (3nc, 3nc), symmetric.
    """
    return _lagrangian_hess(x, lam, pars, P, B, D, A, Cm, Sm, g0, g1, dperm, dscale, closure, False)


@_jit
def _lagrangian_hess(x, lam, pars, P, B, D, A, Cm, Sm, g0, g1, dperm, dscale, closure, rev):
    """``lagrangian_hess``; with ``rev`` written in reversed index order, H[n−1−i, n−1−j] = ∇²L_ij
    (the order the Newton step factorises in, so ``augment_reversed`` needs no reversed copy);
    every entry is computed as without it, bit for bit."""
    w = pars[5]
    nx, nc = B.shape
    L = Cm.shape[1]
    h = B @ x[:nc]
    k = B @ x[nc : 2 * nc]
    c = B @ x[2 * nc :]
    cp = D @ x[2 * nc :]
    # turning λ0 -> (h, κ) block; mass λ1/2π -> (h, c) block; closure: gq/w = Aᵀ(h ψ') in (h, κ)
    dk = np.full(nx, lam[0])
    psi = np.zeros(nx)
    dpsi = np.zeros(nx)
    if closure:
        th = A @ (k * h)
        ct, st = np.cos(th), np.sin(th)
        psi = lam[2] * ct + lam[3] * st
        dpsi = -lam[2] * st + lam[3] * ct
        dk = dk + (h * dpsi) @ A
    dc = lam[1] / TWO_PI
    # the Gram weights: the density's second derivatives of energy.gram_slots at each point,
    # minus the constraints' d_hκ and d_hc
    Wt = np.empty((_NG, nx))
    for i in range(nx):
        d2 = _pointwise2(h[i], k[i], c[i], cp[i], P)
        for q in range(_NG):
            Wt[q, i] = d2[q]
        Wt[_HK, i] = Wt[_HK, i] - dk[i]  # e_hκ − d_hκ
        Wt[_HC, i] = Wt[_HC, i] - dc  # e_hc − d_hc
    # Gram matrices S(d) = Bᵀ diag(w d) B by Toeplitz-plus-Hankel (Ops.gram), F = DFT of w d/2
    Wh = Wt * (0.5 * w)
    FR = Wh @ Cm
    FI = -(Wh @ Sm)
    V = np.empty((_NG, 4 * L))
    V[:, :L] = FR
    V[:, L : 2 * L] = FI
    V[:, 2 * L : 3 * L] = -FR
    V[:, 3 * L :] = -FI
    Sf = np.empty((_NG, nc * nc))
    for q in range(_NG):
        Vq, Sq = V[q], Sf[q]
        for e in range(nc * nc):
            Sq[e] = Vq[g0[e]] + Vq[g1[e]]
    S = Sf.reshape((_NG, nc, nc))
    n = 3 * nc
    H = np.empty((n, n))
    # index a of ∇²L is stored at o + sg·a: a itself, or n − 1 − a with rev
    o = n - 1 if rev else 0
    sg = -1 if rev else 1
    for i in range(nc):
        hi, ki, ci = o + sg * i, o + sg * (nc + i), o + sg * (2 * nc + i)
        for j in range(nc):
            hj, kj, cj = o + sg * j, o + sg * (nc + j), o + sg * (2 * nc + j)
            H[hi, hj] = S[_HH, i, j] if _HH >= 0 else 0.0
            H[hi, kj] = S[_HK, i, j]
            H[ki, hj] = S[_HK, j, i]
            H[ki, kj] = S[_KK, i, j] if _KK >= 0 else 0.0
            # Bᵀ diag(·) D = S Dc and Dᵀ diag(·) D = Dcᵀ S Dc (Dc a signed permutation)
            kc = S[_KC, i, j] if _KC >= 0 else 0.0
            ck = S[_KC, j, i] if _KC >= 0 else 0.0
            if _KP >= 0:
                kc = kc + S[_KP, i, dperm[j]] * dscale[j]
                ck = ck + S[_KP, j, dperm[i]] * dscale[i]
            H[ki, cj] = kc
            H[ci, kj] = ck
            hc = S[_HC, i, j]
            if _HP >= 0:
                hc = hc + S[_HP, i, dperm[j]] * dscale[j]
            H[hi, cj] = hc
            H[cj, hi] = hc
            cc = S[_CC, i, j] if _CC >= 0 else 0.0
            if _CP >= 0:
                cc = cc + S[_CP, i, dperm[j]] * dscale[j] + S[_CP, j, dperm[i]] * dscale[i]
            if _PP >= 0:
                cc = cc + dscale[i] * S[_PP, dperm[i], dperm[j]] * dscale[j]
            H[ci, cj] = cc
    if closure:
        # Q = dθ/d(ĥ, κ̂) = A [diag(κ) B, diag(h) B]
        KB = np.empty((nx, 2 * nc))
        for i in range(nx):
            for j in range(nc):
                KB[i, j] = k[i] * B[i, j]
                KB[i, nc + j] = h[i] * B[i, j]
        Q = A @ KB
        m2 = 2 * nc
        # T1 = dθᵀ diag(w h ψ'') dθ, subtracted: + Qᵀ diag(a) Q with a = w h ψ (ψ'' = −ψ), as
        # two rank-k updates (dsyrk: half the flops of the GEMM), the rows of Q with a > 0 scaled
        # by √a, those with a ≤ 0 by √−a and subtracted; T1's upper triangle
        a = w * h * psi
        npos = 0
        for i in range(nx):
            npos += a[i] > 0
        Qp = np.empty((npos, m2))
        Qm = np.empty((nx - npos, m2))
        ip, im = 0, 0
        for i in range(nx):
            if a[i] > 0:
                Qp[ip] = np.sqrt(a[i]) * Q[i]
                ip += 1
            else:
                Qm[im] = np.sqrt(-a[i]) * Q[i]
                im += 1
        T1 = np.empty((m2, m2))
        _syrk(Qp, 1.0, 0.0, T1)
        _syrk(Qm, -1.0, 1.0, T1)
        # T2 = 2 dh·diag(w ψ')·dθ = (diag(−w ψ') B)ᵀ Q, both triangles
        bB = np.empty((nx, nc))
        for i in range(nx):
            bi = -w * dpsi[i]
            for j in range(nc):
                bB[i, j] = bi * B[i, j]
        T2 = bB.T @ Q
        for i in range(m2):
            ri = o + sg * i
            H[ri, ri] += T1[i, i]
            for j in range(i + 1, m2):
                rj = o + sg * j
                H[ri, rj] += T1[i, j]
                H[rj, ri] += T1[i, j]
        for i in range(nc):
            ri = o + sg * i
            for j in range(m2):
                rj = o + sg * j
                H[ri, rj] += T2[i, j]
                H[rj, ri] += T2[i, j]
    return H


@_jit
def project(x, J, Jp, has_J, has_Jp, max_iter, ctol, pars, B, A, closure):
    """``newton._project``, step for step: min-norm chord steps x ← x − Jᵀ(JJᵀ)⁻¹g(x), halved
    until ‖g‖∞ falls with h > 0, the Jacobian refreshed when progress is poor.  J, Jp are used
    only when has_J, has_Jp.  Returns (x, g, ok, constraint evaluations, Jacobians).

    Returns
    -------
    tuple
        (x, g(x), ok, constraint evaluations, Jacobian evaluations).
    """
    ncev, njev = 1, 0
    g = constraints(x, pars, B, A, closure)
    norm = np.max(np.abs(g))
    fresh = not has_J
    built = has_Jp
    for _ in range(max_iter):
        if not np.isfinite(norm):
            return x, g, False, ncev, njev
        if norm <= ctol:
            return x, g, True, ncev, njev
        if not has_J:
            J = jacobian(x, pars, B, A, closure)
            njev += 1
            has_J, built = True, False
        if not built:
            Jp = np.ascontiguousarray(np.linalg.solve(J @ J.T, J).T)  # Jᵀ(JJᵀ)⁻¹
            built = True
        dx = Jp @ g
        t = 1.0
        xt, gt, nt = x, g, norm
        while True:
            xt = x - t * dx
            gt = constraints(xt, pars, B, A, closure)
            ncev += 1
            nt = np.max(np.abs(gt))
            if np.isfinite(nt) and nt < norm and min_h(xt, B) > 0:
                break
            t *= 0.5
            if t < 1e-4:
                break
        if t < 1e-4 or nt > 0.5 * norm:  # poor progress: refresh the Jacobian
            if fresh and t < 1e-4:
                return x, g, False, ncev, njev
            has_J, fresh = False, True
            if t < 1e-4:
                continue
        x, g, norm = xt, gt, nt
    return x, g, norm <= ctol, ncev, njev


@_jit
def kkt(x, grad, J, t):
    """``Problem.kkt`` for a given shift generator t: (λ, ‖P r‖∞, |r·t̂|), r = ∇E − Jᵀλ with the
    least-squares λ of the normal equations (JJᵀ)λ = J∇E.  A singular JJᵀ raises (the caller
    then takes the NumPy path, which falls back to lstsq).

    Returns
    -------
    tuple
        (λ, KKT residual, shift component).
    """
    lam = np.linalg.solve(J @ J.T, J @ grad)
    r = grad - J.T @ lam
    tn = np.sqrt(t @ t)
    rs = 0.0
    if tn > 1e-8 * max(1.0, np.sqrt(x @ x)):
        th = t / tn
        rs = r @ th
        r = r - rs * th
    return lam, np.max(np.abs(r)), abs(rs)


@_jit
def augment(HL, J, g, t, x, pin):
    """The augmented system of ``newton.newton_sqp``, from ∇²L (left as it is):

        scale = max(1, max|diag ∇²L|),  Ja = [J; t·(max_j ‖J_j‖/‖t‖)] (the phase pin, if ``pin``
        and t ≠ 0),  ρ = 10·scale / max(λ_min(Ja Jaᵀ), 1e-12),  K = ∇²L + ρ JaᵀJa,

    returned as (K reversed in both indices, contiguous; its diagonal; scale; Ja; ga = [g; 0];
    R = [∇E-slot left empty, Jaᵀ] reversed, as rows: R[1:] = Ja[:, ::-1] (R[0] is for ∇E)).

    Returns
    -------
    tuple
        (K reversed, its diagonal, scale, Ja, ga, R).
    """
    n = HL.shape[0]
    Kr = np.empty((n, n))
    for i in range(n):  # HL reversed in both indices
        src = HL[n - 1 - i]
        dst = Kr[i]
        for j in range(n):
            dst[j] = src[n - 1 - j]
    return augment_reversed(Kr, J, g, t, x, pin)


@_jit
def _constraint_rows(J, g, t, x, pin):
    """(Ja, ga, R) of ``augment``: J with the phase-pin row (if ``pin`` and t ≠ 0), g with its
    0, and R whose rows 1.. are Ja's rows reversed (row 0 is left for the reversed ∇E)."""
    n = J.shape[1]
    m = J.shape[0]
    tn = np.sqrt(t @ t)
    pinned = pin and tn > 1e-8 * max(1.0, np.sqrt(x @ x))
    ma = m + 1 if pinned else m
    Ja = np.empty((ma, n))
    ga = np.zeros(ma)
    Ja[:m] = J
    ga[:m] = g
    if pinned:
        rn = 0.0
        for j in range(m):
            rn = max(rn, np.sqrt(J[j] @ J[j]))
        Ja[m] = t * (rn / tn)
    R = np.empty((ma + 1, n))
    for j in range(ma):
        for i in range(n):
            R[1 + j, i] = Ja[j, n - 1 - i]
    return Ja, ga, R


@_jit
def augment_reversed(Kr, J, g, t, x, pin):
    """``augment`` from ∇²L already in reversed index order (``_lagrangian_hess`` with rev),
    adding ρ JaᵀJa to it in place: the same K, bit for bit, without the reversed copy.

    Returns
    -------
    tuple
        (K reversed (Kr itself), its diagonal, scale, Ja, ga, R).
    """
    n = Kr.shape[0]
    dmax = np.max(np.abs(np.diag(Kr)))  # NaN if the diagonal holds one, as np.max
    scale = dmax if dmax > 1.0 else 1.0  # max(1.0, dmax) in Python: 1.0 when dmax is NaN
    Ja, ga, R = _constraint_rows(J, g, t, x, pin)
    ma = Ja.shape[0]
    JJ = Ja @ Ja.T
    rho = 10.0 * scale / max(np.linalg.eigvalsh(JJ)[0], 1e-12)
    # Kr = (∇²L + ρ JaᵀJa) reversed in both indices, row by row: the reversed row of ∇²L plus
    # ρ·Ja_ri·(row r of Ja, reversed) = R[1 + r] for each constraint row r
    for i in range(n):
        dst = Kr[i]
        for r in range(ma):
            c = rho * R[1 + r, i]
            Rr = R[1 + r]
            for j in range(n):
                dst[j] += c * Rr[j]
    diag = np.empty(n)
    for i in range(n):
        diag[i] = Kr[i, i]
    return Kr, diag, scale, Ja, ga, R


@_jit
def step_bounds(x, p, B, h_keep, dc_max):
    """(min h, t_max) of ``newton.newton_sqp``: the fraction to the boundary h + t·dh ≥ h_keep·h
    on the grid and the cap |Δc| ≤ dc_max, for the step p from x.

    Returns
    -------
    tuple
        (min h, t_max).
    """
    nc = B.shape[1]
    h = B @ x[:nc]
    dh = B @ p[:nc]
    tmax = 1.0
    for i in range(h.size):
        if dh[i] < 0:
            tmax = min(tmax, (1 - h_keep) * h[i] / -dh[i])
    dcmax = np.max(np.abs(B @ p[2 * nc :]))
    if dcmax > dc_max:
        tmax = min(tmax, dc_max / dcmax)
    return h.min(), tmax


@_jit
def _potrf(K, ints):
    """dpotrf on the Fortran view of the C-ordered K, lower (K's upper triangle), in place:
    LAPACK's info (0, or the first column whose leading minor is not positive).  ints: an int32
    work array of 4."""
    ints[0] = ord("L")
    ints[1] = K.shape[0]
    _dpotrf(ints[0:].ctypes, ints[1:].ctypes, K.ctypes, ints[1:].ctypes, ints[3:].ctypes)
    return ints[3]


@_jit
def _potrs(K, R, ints):
    """dpotrs with _potrf's factor: K⁻¹ applied to every row of R (C-ordered rows are the
    columns of its Fortran view), returned as a new array of rows."""
    Y = R.copy()
    ints[0] = ord("L")
    ints[1] = K.shape[0]
    ints[2] = R.shape[0]
    n = ints[1:].ctypes
    _dpotrs(ints[0:].ctypes, n, ints[2:].ctypes, K.ctypes, n, Y.ctypes, n, ints[3:].ctypes)
    return Y


@_jit
def self_intersects(X, Y):
    """``geometry.self_intersects``: True if two non-adjacent segments of the closed polyline
    (X, Y) cross; False for non-finite vertices.  The same bounding-box test and the same
    orientation signs, o = (q − p) × (r − p), evaluated pair by pair with the same operations
    (no fused multiply-add: numba does not contract without fastmath), so both paths agree bit
    for bit; the loop ends at the first crossing instead of building the n×n candidate mask.

    Returns
    -------
    bool
    """
    n = X.shape[0]
    for i in range(n):
        if not (np.isfinite(X[i]) and np.isfinite(Y[i])):
            return False
    for i in range(n):
        i1 = i + 1 if i + 1 < n else 0
        ax, ay, bx, by = X[i], Y[i], X[i1], Y[i1]
        lox, hix = min(ax, bx), max(ax, bx)
        loy, hiy = min(ay, by), max(ay, by)
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:  # the first and last segments share a vertex
                continue
            j1 = j + 1 if j + 1 < n else 0
            cx, cy, dx, dy = X[j], Y[j], X[j1], Y[j1]
            if not (lox <= max(cx, dx) and min(cx, dx) <= hix and loy <= max(cy, dy) and min(cy, dy) <= hiy):
                continue
            o1 = np.sign((bx - ax) * (cy - ay) - (by - ay) * (cx - ax))
            o2 = np.sign((bx - ax) * (dy - ay) - (by - ay) * (dx - ax))
            o3 = np.sign((dx - cx) * (ay - cy) - (dy - cy) * (ax - cx))
            o4 = np.sign((dx - cx) * (by - cy) - (dy - cy) * (bx - cx))
            if o1 * o2 < 0 and o3 * o4 < 0:
                return True
    return False


# Lanczos steps at which lowest_eig_spd tests its Ritz pair (each test: a small eigh and a
# product with H); between them it only extends the basis
_RITZ_AT = (4, 6, 8, 10, 12, 15, 18, 22, 26, 31, 36, 42, 48)


@_jit
def lowest_eig_spd(H, start, max_steps, rtol, margin):
    """The smallest eigenpair of a symmetric H that is positive definite, without the full
    eigendecomposition: Lanczos on H⁻¹ (its largest eigenvalue is 1/λ₁) through a Cholesky
    factor, with full reorthogonalisation, from ``start``.

    The Ritz vector v is accepted once ‖Hv − θv‖ ≤ rtol, θ = vᵀHv; an eigenvalue of H then lies
    within ‖Hv − θv‖ of θ (and θ is within ‖Hv − θv‖²/gap of it).  That it is the smallest is
    then proved, not assumed: H − sI is factorised with s = θ − ‖Hv − θv‖ − margin, and its
    Cholesky succeeds only if every eigenvalue exceeds s (to the factorisation's backward error,
    ~n·ulp·‖H‖, which ``margin`` must exceed).  θ, a Rayleigh quotient, is ≥ λ₁: so λ₁ ∈ (s, θ].

    Returns
    -------
    (code, θ, s, v, steps)
        code 0: proved (and s > 0); 1: H is not positive definite (its Cholesky fails);
        2: no Ritz pair within rtol in ``max_steps`` steps; 3: H − sI is not positive definite
        (an eigenvalue below s was missed); 4: s ≤ 0 (θ too close to 0 to prove it positive).
    """
    m = H.shape[0]
    ints = np.zeros(4, np.int32)
    L = H.copy()
    v = start / np.sqrt(start @ start)
    if _potrf(L, ints) != 0:
        return 1, np.nan, np.nan, v, 0
    steps = min(max_steps, m)
    Q = np.zeros((steps + 1, m))
    al = np.zeros(steps)
    be = np.zeros(steps)
    Q[0] = v
    theta, rn = np.nan, np.inf
    nxt = 0
    for j in range(steps):
        w = _potrs(L, Q[j : j + 1], ints)[0]  # H⁻¹ q_j
        al[j] = w @ Q[j]
        for _ in range(2):  # full reorthogonalisation: classical Gram–Schmidt, twice
            w -= (Q[: j + 1] @ w) @ Q[: j + 1]
        b = np.sqrt(w @ w)
        be[j] = b
        last = j == steps - 1 or b <= 1e-14 * abs(al[j])  # the end, or an invariant subspace
        while nxt < len(_RITZ_AT) and _RITZ_AT[nxt] < j + 1:
            nxt += 1
        if last or (nxt < len(_RITZ_AT) and _RITZ_AT[nxt] == j + 1):
            k = j + 1
            T = np.zeros((k, k))  # the Lanczos tridiagonal T_k = Q_kᵀ H⁻¹ Q_k
            for i in range(k):
                T[i, i] = al[i]
                if i + 1 < k:
                    T[i, i + 1] = be[i]
                    T[i + 1, i] = be[i]
            _, S = np.linalg.eigh(T)
            v = S[:, k - 1] @ Q[:k]  # the Ritz vector of the largest Ritz value of H⁻¹
            v /= np.sqrt(v @ v)
            Hv = H @ v
            theta = v @ Hv  # its Rayleigh quotient in H
            r = Hv - theta * v
            rn = np.sqrt(r @ r)
            if rn <= rtol:
                s = theta - rn - margin
                if s <= 0:
                    return 4, theta, s, v, k
                K = H.copy()
                for i in range(m):
                    K[i, i] -= s
                if _potrf(K, ints) != 0:
                    return 3, theta, s, v, k
                return 0, theta, s, v, k
        if last:
            break
        Q[j + 1] = w / b
    return 2, theta, np.nan, v, steps


@_jit
def symmetric_part(M, k0):
    """½(Mₖₖ + Mₖₖᵀ) of the trailing block Mₖₖ = M[k0:, k0:], contiguous: the certificate's
    reduced Hessian, as NumPy's 0.5 * (H + H.T) computes it, bit for bit, in one pass.

    Returns
    -------
    ndarray
    """
    m = M.shape[0] - k0
    H = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            H[i, j] = 0.5 * (M[k0 + i, k0 + j] + M[k0 + j, k0 + i])
    return H
