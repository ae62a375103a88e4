"""The energy terms of core/terms.py: c2ca47b's formulas bit for bit at Δb = 0, finite-difference
checks of the gradient and the Hessian with Δb ≠ 0 (the whole energy and each term), the uniform
circle's closed form with b(C), the envelope derivative dE/dΔb against solves, a certified
solve with Δb ≠ 0, and the guard of the compiled kernels' cache."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from loopsweep.core import energy as en
from loopsweep.core import kernels
from loopsweep.core import terms as tm
from loopsweep.core.envelope import energy_derivative
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem, _kernel_operands
from loopsweep.core.sharp import sharp_parts
from loopsweep.core.solve import solve
from loopsweep.core.spectral import ops
from loopsweep.core.state import on_grid
from loopsweep.errors import ParamError

ROOT = Path(__file__).resolve().parents[1]


def _state(p, rng, amp=0.05):
    """A smooth random state near the unit circle (h ≈ 1, κ ≈ m, c ≈ C)."""
    nc = p.n_coef
    x = np.zeros(3 * nc)
    x[0], x[nc], x[2 * nc] = 1.0, float(p.m), p.C
    decay = 1.0 / (1.0 + np.arange(nc) // 2) ** 2  # smooth fields: modes decaying as k⁻²
    x += amp * rng.standard_normal(3 * nc) * np.tile(decay, 3)
    return x


# -- c2ca47b's formulas, written out here as the oracle (core/energy.py at c2ca47b) -------------
def _old_energy(g, p, w):
    u = g.k - p.kappa0 * g.c
    a2 = 0.5 * p.alpha * p.eps**2
    W = 0.25 * g.c * g.c * (1 - g.c) ** 2
    e = p.bend_factor * u * u * g.h + p.metric_factor * (g.h - 1) ** 2 + p.alpha * W * g.h + a2 * g.cp**2 / g.h
    return w * float(np.sum(e))


def _old_parts(g, p, w):
    u = g.k - p.kappa0 * g.c
    W = 0.25 * g.c * g.c * (1 - g.c) ** 2
    return {
        "E_bend": p.bend_factor * w * float(np.sum(u * u * g.h)),
        "E_well": p.alpha * w * float(np.sum(W * g.h)),
        "E_interface": 0.5 * p.alpha * p.eps**2 * w * float(np.sum(g.cp**2 / g.h)),
        "E_metric": p.metric_factor * w * float(np.sum((g.h - 1) ** 2)),
    }


def _old_grad(g, p, o):
    fb, fm, al, k0 = p.bend_factor, p.metric_factor, p.alpha, p.kappa0
    a2 = 0.5 * al * p.eps**2
    u = g.k - k0 * g.c
    W = 0.25 * g.c * g.c * (1 - g.c) ** 2
    dW = 0.5 * g.c * (1 - g.c) * (1 - 2 * g.c)
    eh = fb * u * u + 2 * fm * (g.h - 1) + al * W - a2 * g.cp**2 / g.h**2
    ek = 2 * fb * u * g.h
    ec = -2 * fb * k0 * u * g.h + al * dW * g.h
    ep = 2 * a2 * g.cp / g.h
    G = o.w * np.stack([eh, ek, ec]) @ o.B
    G[2] += o.w * (ep @ o.D)
    return G.ravel()


def _old_hess(g, p, o, lag):
    fb, fm, al, k0 = p.bend_factor, p.metric_factor, p.alpha, p.kappa0
    a2 = 0.5 * al * p.eps**2
    u = g.k - k0 * g.c
    h, c = g.h, g.c
    dW = 0.5 * c * (1 - c) * (1 - 2 * c)
    d2W = 0.5 * (1 - 6 * c + 6 * c * c)
    ehh = 2 * fm + 2 * a2 * g.cp**2 / h**3
    ehk = 2 * fb * u - lag[0]
    ehc = -2 * fb * k0 * u + al * dW - lag[1]
    ekk = 2 * fb * h
    ekc = -2 * fb * k0 * h
    ecc = 2 * fb * k0 * k0 * h + al * d2W * h
    ehp = -2 * a2 * g.cp / h**2
    epp = 2 * a2 / h
    S = o.gram(np.stack([ehh, ehk, ehc, ekk, ekc, ecc, ehp, epp]))
    hc = S[2] + o.times_Dc(S[6])
    cc = S[5] + o.times_Dc(o.times_Dc(S[7]).T)
    hh, hk, kk, kc = S[0], S[1], S[3], S[4]
    return np.block([[hh, hk, hc], [hk.T, kk, kc], [hc.T, kc.T, cc]])


CASES = [
    Params(alpha=64.0, nmode=16),
    Params(alpha=1024.0, kappa0=-2.5, eps=0.1, beta=5.0, convention="table", nmode=12),
    Params(alpha=8.0, kappa0=0.0, C=0.2, m=2, nmode=10, nx=48),
]


@pytest.mark.parametrize("p", CASES)
def test_numpy_path_is_c2ca47b_bit_for_bit_at_dbend_zero(p):
    """E, its parts, ∇E and ∇²E (with the constraints' Gram coefficients, i.e. ∇²L's energy part)
    equal the old formulas exactly (np.array_equal: not to round-off) at seeded random states."""
    rng = np.random.default_rng(21)
    o = ops(p.nmode, p.nx)
    for _ in range(3):
        g = on_grid(_state(p, rng), o)
        assert en._energy_grid(g, p, o.w) == _old_energy(g, p, o.w)
        parts, old = en.parts_on_grid(g, p, o.w), _old_parts(g, p, o.w)
        assert {k: parts[k] for k in old} == old
        # a term added since (its parameter absent at its default) is exactly 0 in the paper's model
        assert all(parts[k] == 0.0 for k in parts if k not in old)
        assert list(parts) == list(en.PARTS) and list(en.PARTS)[:4] == ["E_bend", "E_well", "E_interface", "E_metric"]
        x = np.concatenate([np.linalg.lstsq(o.B, v, rcond=None)[0] for v in (g.h, g.k, g.c)])
        g = on_grid(x, o)
        assert np.array_equal(en.energy_grad(x, p)[1], _old_grad(g, p, o))
        lag = (rng.standard_normal(o.nx), rng.standard_normal(o.nx))
        assert np.array_equal(en._hess_grid(g, p, o, lag), _old_hess(g, p, o, lag))
        assert np.array_equal(en.energy_hess(x, p), _old_hess(g, p, o, (0.0, 0.0)))


if kernels.AVAILABLE:
    import numba

    @numba.njit(cache=False, error_model="numpy")
    def _old_kernel_pointwise(h, k, c, cp, pars):
        """c2ca47b's compiled pointwise loops (kernels.energy_grad and _lagrangian_hess), written
        out: the oracle of the compiled path."""
        fb, fm, al, k0, a2 = pars[0], pars[1], pars[2], pars[3], pars[4]
        nx = h.size
        e = 0.0
        G = np.empty((4, nx))
        Wt = np.empty((8, nx))
        for i in range(nx):
            hi, ci, pi = h[i], c[i], cp[i]
            u = k[i] - k0 * ci
            Wc = 0.25 * ci * ci * (1 - ci) ** 2
            e += fb * u * u * hi + fm * (hi - 1) ** 2 + al * Wc * hi + a2 * pi * pi / hi
            G[0, i] = fb * u * u + 2 * fm * (hi - 1) + al * Wc - a2 * pi * pi / (hi * hi)
            G[1, i] = 2 * fb * u * hi
            G[2, i] = -2 * fb * k0 * u * hi + al * (0.5 * ci * (1 - ci) * (1 - 2 * ci)) * hi
            G[3, i] = 2 * a2 * pi / hi
            Wt[0, i] = 2 * fm + 2 * a2 * pi * pi / (hi * hi * hi)
            Wt[1, i] = 2 * fb * u
            Wt[2, i] = -2 * fb * k0 * u + al * (0.5 * ci * (1 - ci) * (1 - 2 * ci))
            Wt[3, i] = 2 * fb * hi
            Wt[4, i] = -2 * fb * k0 * hi
            Wt[5, i] = 2 * fb * k0 * k0 * hi + al * (0.5 * (1 - 6 * ci + 6 * ci * ci)) * hi
            Wt[6, i] = -2 * a2 * pi / (hi * hi)
            Wt[7, i] = 2 * a2 / hi
        return e, G, Wt

    @numba.njit(cache=False, error_model="numpy")
    def _new_kernel_pointwise(h, k, c, cp, P):
        nx = h.size
        e = 0.0
        G = np.empty((4, nx))
        Wt = np.empty((kernels._NG, nx))
        for i in range(nx):
            ei, a, b, cc, d = kernels._pointwise1(h[i], k[i], c[i], cp[i], P)
            e += ei
            G[0, i], G[1, i], G[2, i], G[3, i] = a, b, cc, d
            d2 = kernels._pointwise2(h[i], k[i], c[i], cp[i], P)
            for q in range(kernels._NG):
                Wt[q, i] = d2[q]
        return e, G, Wt


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
@pytest.mark.parametrize("p", CASES)
def test_compiled_pointwise_densities_are_c2ca47b_bit_for_bit(p):
    """The compiled loops' densities (the terms through kernels._pointwise1/2) equal c2ca47b's
    compiled formulas exactly, and the Gram rows are its eight in its order."""
    assert en.gram_slots() == ("hh", "hk", "hc", "kk", "kc", "cc", "hp", "pp")
    rng = np.random.default_rng(5)
    o = ops(p.nmode, p.nx)
    kp = _kernel_operands(p)
    for _ in range(3):
        g = on_grid(_state(p, rng), o)
        args = (
            np.ascontiguousarray(g.h),
            np.ascontiguousarray(g.k),
            np.ascontiguousarray(g.c),
            np.ascontiguousarray(g.cp),
        )
        e0, G0, W0 = _old_kernel_pointwise(*args, kp.pars)
        e1, G1, W1 = _new_kernel_pointwise(*args, kp.P)
        assert e0 == e1 and np.array_equal(G0, G1) and np.array_equal(W0, W1)


# -- Δb ≠ 0: finite differences ----------------------------------------------------------------
def _grad_of(terms, x, p):
    o = ops(p.nmode, p.nx)
    g = on_grid(x, o)
    eh, ek, ec, ep = en.grid_gradient(g, p, terms)
    G = o.w * np.stack([eh, ek, ec]) @ o.B
    G[2] += o.w * (ep @ o.D)
    return G.ravel()


def _energy_of(terms, x, p):
    o = ops(p.nmode, p.nx)
    return en._energy_grid(on_grid(x, o), p, o.w, terms)


def _hess_of(terms, x, p):
    o = ops(p.nmode, p.nx)
    return en._hess_grid(on_grid(x, o), p, o, None, terms)


# a term that no model uses, with the κp and cp couplings no model term has: e = γ κ c p with
# γ = α/100 (P[AL]), so the generic (κ, c) and (c, c) p-couplings of the assembly are exercised
def _test_e(h, k, c, p, P):
    return 0.01 * P[tm.AL] * k * c * p


def _test_d1(h, k, c, p, P):
    g = 0.01 * P[tm.AL]
    return 0.0, g * c * p, g * k * p, g * k * c


def _test_d2(h, k, c, p, P):
    g = 0.01 * P[tm.AL]
    return 0.0, 0.0, 0.0, 0.0, 0.0, g * p, g * c, 0.0, g * k, 0.0


def _test_shape(h, k, c, p, P):
    return 0.01 * k * c * p


COUPLED = tm.Term(
    "E_test", "E_t", ("alpha",), _test_e, _test_d1, _test_d2, ("k", "c", "p"), ("kc", "kp", "cp"), tm.AL, _test_shape, 4
)
PDB = Params(alpha=64.0, kappa0=2.0, dbend=0.8, C=0.35, nmode=8, nx=40)
TERM_SETS = (
    [("all", tm.TERMS)]
    + [(t.name, (t,)) for t in tm.TERMS]
    + [("coupled", (COUPLED,)), ("all+coupled", tm.TERMS + (COUPLED,))]
)


@pytest.mark.parametrize("label,terms", TERM_SETS, ids=[s[0] for s in TERM_SETS])
def test_gradient_and_hessian_against_finite_differences_with_dbend(label, terms):
    """Central differences, δ = 1e-6 on an O(1) state: truncation δ²·|E'''| ~ 1e-12·α and round-off
    ε·|E|/δ ~ 1e-16·1e2/1e-6 = 1e-8, so 1e-6 relative to the largest entry is a wide margin that a
    wrong coefficient (an O(1) relative error in some entry) cannot meet."""
    rng = np.random.default_rng(3)
    x = _state(PDB, rng, 0.1)
    d = 1e-6
    G = _grad_of(terms, x, PDB)
    fd = np.array(
        [(_energy_of(terms, x + d * e, PDB) - _energy_of(terms, x - d * e, PDB)) / (2 * d) for e in np.eye(x.size)]
    )
    assert np.max(np.abs(G - fd)) <= 1e-6 * max(1.0, np.max(np.abs(G)))
    H = _hess_of(terms, x, PDB)
    assert np.array_equal(H, H.T) or np.max(np.abs(H - H.T)) <= 1e-12 * np.max(np.abs(H))
    fdH = np.array(
        [(_grad_of(terms, x + d * e, PDB) - _grad_of(terms, x - d * e, PDB)) / (2 * d) for e in np.eye(x.size)]
    )
    assert np.max(np.abs(H - fdH)) <= 1e-6 * max(1.0, np.max(np.abs(H)))


def _lively(p: Params) -> Params:
    """p with every parameter a term reads that is still at its absent default (0: no such term)
    set to 0.37, so that every term's declared derivatives are live."""
    from loopsweep.core.params import PARAM

    live = {
        n: 0.37
        for t in tm.TERMS
        for n in t.reads
        if PARAM[n].absent and PARAM[n].kind == "real" and getattr(p, n) == PARAM[n].default
    }
    return p.with_(**live)


def test_declared_zero_derivatives_are_zero_and_the_parts_match_the_densities():
    """Each term's undeclared slots are exactly 0 at a random state (the assembly never adds
    them), its declared ones are not identically 0, and factor·shape is its density to
    round-off (the parts are reported as factor·w·Σ shape)."""
    rng = np.random.default_rng(8)
    p = _lively(PDB.with_(kappa0=1.5))
    o = ops(p.nmode, p.nx)
    g = on_grid(_state(p, rng, 0.1), o)
    P = tm.coefficients(p)
    a = (g.h, g.k, g.c, g.cp, P)
    for t in tm.TERMS:
        d1, d2 = t.d1(*a), t.d2(*a)
        for slots, vals, names in ((t.first, d1, tm.FIRST), (t.second, d2, tm.SECOND)):
            for s, v in zip(names, vals, strict=True):
                assert (np.any(np.asarray(v) != 0)) == (s in slots), (t.name, s)
        # factor·shape = e: the same products in another order, so to a few ulps of e
        assert np.allclose(P[t.factor] * t.shape(*a), t.e(*a), rtol=1e-14, atol=0)
    assert tm.coefficients(p)[tm.DB] == p.dbend


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
def test_compiled_path_with_dbend_matches_numpy():
    """With Δb ≠ 0 the kernels agree with the NumPy path to round-off (the Gram matrices come
    from a DFT product there and an FFT here: ~1e-12 relative, as tests/test_kernels.py)."""
    rng = np.random.default_rng(9)
    p = PDB.with_(nmode=16, nx=None)
    x = _state(p, rng)
    lam = rng.standard_normal(4)
    kernels.ENABLED = False
    try:
        a = Problem(p)
        Ea, Ga, Ha = *a.energy_grad(x), a.lagrangian_hess(x, lam)
    finally:
        kernels.ENABLED = True
    b = Problem(p)
    Eb, Gb, Hb = *b.energy_grad(x), b.lagrangian_hess(x, lam)
    assert Eb == pytest.approx(Ea, rel=1e-13)
    assert np.max(np.abs(Gb - Ga)) <= 1e-12 * np.max(np.abs(Ga))
    assert np.max(np.abs(Hb - Ha)) <= 1e-11 * np.max(np.abs(Ha))


# -- closed forms and independent checks -----------------------------------------------------
@pytest.mark.parametrize("conv", ["equations", "table"])
@pytest.mark.parametrize("db", [0.0, 0.7, -0.6])
def test_uniform_circle_energy_closed_form(conv, db):
    """Unit circle h = 1, κ = m, c = C: E_bend = f_b·2π·(1 + Δb C)(m − κ0 C)², E_well =
    α·2π·C²(1−C)²/4, the others 0; the trapezoid rule is exact for constants (to round-off)."""
    p = Params(alpha=32.0, kappa0=2.5, C=0.3, m=2, dbend=db, convention=conv, nmode=8)
    nc = p.n_coef
    x = np.zeros(3 * nc)
    x[0], x[nc], x[2 * nc] = 1.0, p.m, p.C
    d = en.energy_parts(x, p)
    fb = 0.5 if conv == "equations" else 1.0
    assert d["E_bend"] == pytest.approx(fb * 2 * np.pi * (1 + db * p.C) * (p.m - p.kappa0 * p.C) ** 2, rel=1e-13)
    assert d["E_well"] == pytest.approx(p.alpha * 2 * np.pi * p.C**2 * (1 - p.C) ** 2 / 4, rel=1e-13)
    assert d["E_interface"] == 0.0 and d["E_metric"] == 0.0
    # the sharp theory's uniform circle (N = 0) is the same closed form
    s = sharp_parts(0, p.alpha, p.eps, p.kappa0, p.C, p.m, conv, db)
    assert s["E_bend"] == pytest.approx(d["E_bend"], rel=1e-13)


@pytest.mark.parametrize("db", [0.0, 0.9, -0.5])
def test_stretched_uniform_circle_with_dbend(db):
    """The stretched uniform circle (h, κ = m/h, c = C/h) that seeds and the finite-β sharp theory
    use: ``seeds.uniform_energy`` against the declared terms evaluated on that state (the
    trapezoid rule is exact for constants: rel 1e-13 is round-off), and ``uniform_denergy``
    against a central difference (step 1e-6: truncation ~1e-12 relative)."""
    from loopsweep.core.seeds import uniform_denergy, uniform_energy

    p = Params(alpha=32.0, kappa0=2.5, C=0.3, dbend=db, nmode=8)
    nc = p.n_coef
    for h in (0.8, 1.0, 1.3):
        x = np.zeros(3 * nc)
        x[0], x[nc], x[2 * nc] = h, p.m / h, p.C / h
        assert float(uniform_energy(h, p)) == pytest.approx(en.energy(x, p), rel=1e-13)
        d = 1e-6
        fd = (float(uniform_energy(h + d, p)) - float(uniform_energy(h - d, p))) / (2 * d)
        assert float(uniform_denergy(h, p)) == pytest.approx(fd, rel=1e-7, abs=1e-7)


def test_sharp_bending_floor_is_the_harmonic_modulus():
    """N ≥ 4: b = 1 on the c = 0 arcs (length 2π(1−C)) and 1 + Δb on the c = 1 arcs (2πC); the
    least f_b Σ b_i L_i u_i² with Σ L_i u_i = 2πλ, minimised here numerically over the split of
    the turning between the two phases, is the closed form f_b 2π λ² b_h."""
    from scipy.optimize import minimize_scalar

    C, db, lam, fb = 0.3, 1.5, 1.0 - 3.0 * 0.3, 0.5
    L1, L0 = 2 * np.pi * C, 2 * np.pi * (1 - C)

    def bend(u1):
        u0 = (2 * np.pi * lam - L1 * u1) / L0
        return fb * ((1 + db) * L1 * u1**2 + L0 * u0**2)

    best = minimize_scalar(bend, bracket=(-5, 5), tol=1e-12).fun
    s = sharp_parts(4, 64.0, 0.05, 3.0, C, 1, "equations", db)
    assert s["E_bend"] == pytest.approx(best, rel=1e-9)  # Brent's minimum to ~√ε·(scale)
    assert sharp_parts(4, 64.0, 0.05, 3.0, C, 1, "equations", 0.0)["E_bend"] == fb * 2 * np.pi * lam**2


def test_sharp_boundary_with_dbend():
    """At Δb = 0 the scanned roots are boundary_C's closed form (Brent to 1e-12; 1e-9 leaves room
    for the scan's bracket); any contrast Δb ≠ 0 lowers the separated state's bending relative
    to the circle's (b_h, a harmonic mean, is below the arithmetic b(C)), so N = 4 wins on a
    wider C interval, for either sign of Δb."""
    from loopsweep.core.sharp import boundary_C, boundary_C_bend

    p = Params(eps=0.05, alpha=64.0, kappa0=3.0)
    lo, hi = boundary_C(p.eps)
    r0 = boundary_C_bend(p)
    assert len(r0) == 2 and r0[0] == pytest.approx(lo, abs=1e-9) and r0[1] == pytest.approx(hi, abs=1e-9)
    for db in (1.0, -0.5):
        r1 = boundary_C_bend(p.with_(dbend=db))
        assert len(r1) == 2 and r1[0] < lo and r1[1] > hi


def test_envelope_dbend_against_solves_and_a_certified_minimum():
    """A separated state at Δb = 0.5 converges with a positive-definite reduced Hessian (the
    certificate proves the smallest eigenvalue > 0), and dE/dΔb = f_b Σ w c u² h equals the
    central difference of converged solves at Δb ± 1e-4 (truncation h²E'''/6 ~ 1e-9 relative;
    the solves' energy error is quadratic in their KKT residual ≤ 1e-8)."""
    p = Params(alpha=16.0, C=0.3, nmode=16, eps=0.15, nx=64, dbend=0.5)
    sol = solve(p, "acorn")
    assert sol.result.success and sol.stable
    assert sol.min_eig > 0 and not sol.info["marginal"]
    d = energy_derivative(sol.x, sol.result.lam, p, "dbend")
    h = 1e-4
    e = [solve(p.with_(dbend=p.dbend + k * h), sol.x, max_escapes=0, estimate_error=False).E for k in (1, -1)]
    assert d == pytest.approx((e[0] - e[1]) / (2 * h), rel=1e-6)
    # and κ0's derivative now carries b(c)
    dk = energy_derivative(sol.x, sol.result.lam, p, "kappa0")
    hk = 1e-4 * p.kappa0
    ek = [solve(p.with_(kappa0=p.kappa0 + k * hk), sol.x, max_escapes=0, estimate_error=False).E for k in (1, -1)]
    assert dk == pytest.approx((ek[0] - ek[1]) / (2 * hk), rel=1e-6)


def test_paper_velocities_refuse_dbend():
    from loopsweep.core.flow import paper_velocities

    p = Params(nmode=8, dbend=0.3)
    x = _state(p, np.random.default_rng(0))
    with pytest.raises(ParamError, match="dbend"):
        paper_velocities(x, p)


# -- the cache guard ---------------------------------------------------------------------------
GUARD_SCRIPT = """
import numpy as np
from loopsweep.core import kernels
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
p = Params(nmode=4, nx=16, alpha=8.0)
x = np.zeros(3 * p.n_coef); x[0] = 1.2; x[p.n_coef] = 1.0; x[2 * p.n_coef] = 0.4
pr = Problem(p)
print(repr(pr.energy_grad(x)[0]), kernels._checked)
"""


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
def test_cache_guard_recompiles_after_terms_change(tmp_path):
    """In a copy of the package (its own numba cache): run, edit core/terms.py (the metric term
    doubled), run again — the compiled E must follow the edit (numba alone would load the old
    kernel from its cache, since only kernels.py's own source is in its key)."""
    pkg = tmp_path / "loopsweep"
    shutil.copytree(
        ROOT,
        pkg,
        ignore=shutil.ignore_patterns(".venv", ".git", "tests", "docs", "__pycache__", "*.parquet", "benchmarks"),
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def run():
        r = subprocess.run(
            [sys.executable, "-c", GUARD_SCRIPT], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600
        )
        assert r.returncode == 0, r.stderr
        return float(r.stdout.split()[0])

    e1 = run()
    assert run() == e1  # loaded from the cache, the same value
    src = pkg / "core" / "terms.py"
    text = src.read_text()
    old = "    return P[FM] * (h - 1) ** 2\n"
    assert text.count(old) == 1
    src.write_text(text.replace(old, "    return 2 * P[FM] * (h - 1) ** 2\n"))
    e2 = run()
    # the expected value from the NumPy path of the edited copy
    check = GUARD_SCRIPT.replace("pr = Problem(p)", "kernels.ENABLED = False\npr = Problem(p)")
    r = subprocess.run(
        [sys.executable, "-c", check], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600
    )
    assert r.returncode == 0, r.stderr
    e2_numpy = float(r.stdout.split()[0])
    assert e2 != e1
    assert e2 == pytest.approx(e2_numpy, rel=1e-13)


# -- the flow with b(c) ------------------------------------------------------------------------
def test_flow_forces_carry_the_bending_modulus():
    """The flow's forces are the variational derivative of the energy with Δb ≠ 0 (as
    tests/test_flow.py checks at Δb = 0): δE along a random deformation and flux by a
    fourth-order central difference of ``energy_parts`` equals ∫(F_t ξ + F_n η) ds + ∫ μ δc ds.
    Tolerance as there: truncation ~4e-10 relative at s = 1e-4, round-off ~1e-11; a force without
    b(c) is off by O(Δb·E_bend), far above it.  Then dE/dt = −dissipation (round-off, 1e-10)."""
    from test_flow import LEFT, random_velocity, smooth_state

    from loopsweep.core.flow import FlowSettings, Mobility, energy_forces, rhs

    p = LEFT.with_(dbend=0.8)
    x = smooth_state(p)
    fs = FlowSettings()
    mob = Mobility(x, p, fs)
    F = energy_forces(x, p, fs)
    xi, eta, J = random_velocity(mob, np.random.default_rng(7))
    dx = mob.rate((xi, eta, J))
    w, h = F["w"], F["h"]
    predicted = np.sum(w * h * (F["F_t"] * xi + F["F_n"] * eta)) + np.sum(w * F["dmu"] * J)

    def fd(s, q):
        e = [en.energy_parts(x + j * s * dx, q)["E"] for j in (-2, -1, 1, 2)]
        return (e[0] - 8 * e[1] + 8 * e[2] - e[3]) / (12 * s)

    assert abs(fd(1e-4, p) - predicted) <= 1e-8 * abs(predicted)
    # the same deformation at Δb = 0 changes E by a visibly different amount: the test can fail
    assert abs(fd(1e-4, p.with_(dbend=0.0)) - predicted) > 1e-4 * abs(predicted)
    r = rhs(x, p, fs)
    assert r.dissipation > 1e-3 and abs(r.dEdt + r.dissipation) <= 1e-10 * r.dissipation
