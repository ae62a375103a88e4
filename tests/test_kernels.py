"""The compiled kernels (core/kernels.py) against the NumPy functions they replace.

Both paths compute the same sums in another order (and the Gram matrices by a DFT product
instead of the FFT), so they agree to round-off: an entry that is a sum of Nx = 128 terms
differs by ≲ Nx·ulp·Σ|terms| ≈ 1.5e-14 of the largest entry, and RTOL = 1e-12 leaves a
factor ~100 while a wrong or missing term is off by O(1).  The NumPy path itself is checked
against finite differences (tests/test_derivatives.py) — and, through ``Problem``, so is the
kernel path there.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

import loopsweep.core.newton as nw
from loopsweep.core import kernels, sqp
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.seeds import seed
from loopsweep.core.stability import shift_generator

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")

RTOL = 1e-12

CASES = [
    Params(alpha=1024.0, C=0.43, convention="table", nmode=32, nx=128),  # the Table point
    Params(alpha=64, C=0.43, nmode=4, nx=16),
    Params(alpha=1024, C=0.3, eps=0.05, kappa0=-3, nmode=8, nx=24, convention="table"),  # aliased (nx < 4N)
    Params(alpha=5, C=0.6, eps=0.15, kappa0=2, beta=3, nmode=16, nx=64, closure=False),
    Params(alpha=256, C=0.55, nmode=12, nx=33, m=2),  # odd nx
]
IDS = [f"N{p.nmode}-nx{p.nx}-{p.convention}-closure{p.closure}" for p in CASES]


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


def pair(p, monkeypatch):
    """(kernel Problem, NumPy Problem) for p."""
    monkeypatch.setattr(kernels, "ENABLED", True)
    pk = Problem(p)
    monkeypatch.setattr(kernels, "ENABLED", False)
    pn = Problem(p)
    monkeypatch.setattr(kernels, "ENABLED", True)
    assert pk._kern is not None and pn._kern is None
    return pk, pn


def state(p, rng):
    """A seed with a random perturbation (h > 0 kept)."""
    x = seed("acorn", p)
    return x + 0.01 * rng.standard_normal(x.size)


@pytest.mark.parametrize("p", CASES, ids=IDS)
def test_evaluations_agree(p, monkeypatch):
    pk, pn = pair(p, monkeypatch)
    rng = np.random.default_rng(p.nmode)
    x = state(p, rng)
    lam = rng.standard_normal(p.n_constraints)
    Ek, gk = pk.energy_grad(x)
    En, gn = pn.energy_grad(x)
    assert Ek == pytest.approx(En, rel=RTOL) and rel(gk, gn) < RTOL
    assert rel(pk.constraints(x), pn.constraints(x)) < RTOL
    assert rel(pk.jacobian(x), pn.jacobian(x)) < RTOL
    assert rel(pk.lagrangian_hess(x, lam), pn.lagrangian_hess(x, lam)) < RTOL
    assert pk.min_h(x) == pytest.approx(pn.min_h(x), rel=RTOL)
    J = pn.jacobian(x)
    t = shift_generator(x, pn)
    lk, kk, sk = pk.kkt(x, gn, J, t)
    ln, kn, sn = pn.kkt(x, gn, J, t)
    # the KKT residual is a difference of O(‖∇E‖) terms: compare on that scale
    scale = float(np.max(np.abs(gn)))
    assert rel(lk, ln) < RTOL and abs(kk - kn) < RTOL * scale and abs(sk - sn) < RTOL * scale
    # the augmented system and the step bounds
    HL = pn.lagrangian_hess(x, lam)
    g = pn.constraints(x)
    for pin in (True, False):
        a = pk.augment(HL.copy(), J, g, t, x, pin)
        b = nw._augment(HL.copy(), J, g, t, x, pin)
        assert a is not None
        for u, v in zip(a[:5], b[:5], strict=True):
            assert np.shape(u) == np.shape(v) and rel(u, v) < RTOL
        assert rel(a[5][1:], b[5][1:]) < RTOL  # the rows of Jaᵀ (row 0 is the caller's)
    step = 0.05 * rng.standard_normal(x.size)
    c = sqp.CONSTANTS
    hk, tk = pk.step_bounds(x, step, c.h_keep, c.dc_max)
    hn, tn = nw._step_bounds(pn, x, step, c.h_keep, c.dc_max)
    assert hk == pytest.approx(hn, rel=RTOL) and tk == pytest.approx(tn, rel=RTOL)


@pytest.mark.parametrize("p", CASES, ids=IDS)
def test_the_reversed_hessian_and_its_augmentation_are_the_same_numbers(p, monkeypatch):
    """the compiled iteration assembles ∇²L straight into reversed order and augments it in place; the
    entries are computed by the same operations, so equality is exact (no tolerance)."""
    pk, _ = pair(p, monkeypatch)
    rng = np.random.default_rng(p.nmode + 1)
    x = state(p, rng)
    lam = rng.standard_normal(p.n_constraints)
    kp = pk._kern
    ops = (kp.pars, kp.P, kp.B, kp.D, kp.A, kp.Cm, kp.Sm, kp.g0, kp.g1, kp.dperm, kp.dscale, p.closure)
    HL = kernels.lagrangian_hess(x, lam, *ops)
    HLr = kernels._lagrangian_hess(x, lam, *ops, True)
    assert np.array_equal(HLr, HL[::-1, ::-1])
    J, g, t = pk.jacobian(x), pk.constraints(x), shift_generator(x, pk)
    for pin in (True, False):
        a = kernels.augment(HL, J, g, t, x, pin)
        b = kernels.augment_reversed(HLr.copy(), J, g, t, x, pin)
        for u, v in zip(a[:5], b[:5], strict=True):
            assert np.array_equal(u, v)
        assert np.array_equal(a[5][1:], b[5][1:])
    # the certificate's symmetric part, read from the C- or the Fortran-ordered matrix
    M = rng.standard_normal((x.size, x.size))
    for k0 in (0, 5):
        ref = 0.5 * (M[k0:, k0:] + M[k0:, k0:].T)
        assert np.array_equal(kernels.symmetric_part(M, k0), ref)
        assert np.array_equal(kernels.symmetric_part(np.asfortranarray(M).T, k0), ref.T)


@pytest.mark.parametrize("p", CASES, ids=IDS)
def test_chord_projection_takes_the_same_steps(p, monkeypatch):
    pk, pn = pair(p, monkeypatch)
    rng = np.random.default_rng(10 + p.nmode)
    x0 = seed("acorn", p)
    J0 = pn.jacobian(x0)  # stale for the perturbed starts: the chord stalls and J is refreshed
    refreshed = 0
    for amp in (0.01, 0.3, 1.0):
        x = x0 + amp * rng.standard_normal(x0.size)
        for J, Jp in ((None, None), (J0, None), (J0, nw._pinv_t(J0))):
            for max_iter in (3, 30):
                pk.ncev = pn.ncev = pk.njev = pn.njev = 0
                xk, gk, okk = nw._project(pk, x, J, max_iter, Jp=Jp)
                xn, gn, okn = nw._project(pn, x, J, max_iter, Jp=Jp)
                # the same chord steps, halvings, Jacobian refreshes and verdict
                assert (okk, pk.ncev, pk.njev) == (okn, pn.ncev, pn.njev)
                # the states agree to the round-off of the steps taken (a state of norm ~1-10)
                assert rel(xk, xn) < 1e-8
                refreshed += pn.njev > (J is None)
    assert refreshed > 0  # the refresh path ran (the test can tell a kernel that never refreshes)


@pytest.mark.parametrize("name", ["acorn", "peanut"])
def test_a_solve_is_the_same_with_and_without_kernels(name, monkeypatch):
    p = CASES[0]
    monkeypatch.setattr(kernels, "ENABLED", True)
    a = nw.newton_sqp(Problem(p), seed(name, p))
    monkeypatch.setattr(kernels, "ENABLED", False)
    b = nw.newton_sqp(Problem(p), seed(name, p))
    assert a.status == b.status == "converged" and a.nit == b.nit
    # a strict minimum (smallest reduced eigenvalue O(1) here) converged to KKT ≤ 1e-8: E to
    # ~r² and the state to ~r/λ_min, far inside these bounds
    assert a.energies["E"] == pytest.approx(b.energies["E"], rel=1e-12)
    assert rel(a.x, b.x) < 1e-7


def test_a_zero_of_h_gives_the_same_non_finite_values(monkeypatch):
    """h = 1 + cos σ vanishes at the grid point σ = π: the energy's p²/h and the Hessian's 1/h³
    are inf or nan there on both paths (the compiled one raised ZeroDivisionError before
    error_model="numpy")."""
    p = Params(alpha=4.0, C=0.4, nmode=8, nx=32)
    pk, pn = pair(p, monkeypatch)
    nc = 2 * p.nmode + 1
    x = np.zeros(3 * nc)
    x[0], x[1] = 1.0, 1.0  # h = 1 + cos σ
    x[nc] = 1.0  # κ = 1
    x[2 * nc], x[2 * nc + 2] = p.C, 0.1  # c with a gradient, so p²/h is 0/0 or x/0
    lam = np.ones(p.n_constraints)
    with np.errstate(divide="ignore", invalid="ignore"):  # the NumPy path warns, as it should
        (Ek, gk), (En, gn) = pk.energy_grad(x), pn.energy_grad(x)
        Hk, Hn = pk.lagrangian_hess(x, lam), pn.lagrangian_hess(x, lam)
    # non-finite on both paths (which entries are inf and which nan differs: the FFT and the
    # DFT product mix the inf into other entries differently — any non-finite value ends a solve)
    assert not np.isfinite(En) and not np.isfinite(Ek)
    assert not np.all(np.isfinite(gn)) and not np.all(np.isfinite(gk))
    assert not np.all(np.isfinite(Hn)) and not np.all(np.isfinite(Hk))


def test_numba_disable_jit_selects_the_numpy_path():
    """NUMBA_DISABLE_JIT=1 would run the kernels' loops as plain Python: the NumPy path runs instead."""
    code = (
        "from loopsweep.core import kernels\n"
        "from loopsweep.core.params import Params\n"
        "from loopsweep.core.problem import Problem\n"
        "from loopsweep.core.solve import solve\n"
        "p = Params(alpha=4.0, C=0.4, nmode=8, nx=32)\n"
        "print(kernels.AVAILABLE, Problem(p)._kern is None, solve(p, 'acorn').status)\n"
    )
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True", "converged"]


def compiled_calls(monkeypatch) -> list:
    """Record every call of sqp.run_compiled as "ok" or the exception it raised: newton_sqp
    falls back to its Python iteration when the kernel raises, so a test of the compiled
    iteration must see that it ran (and never fell back), not only that the result is right."""
    real, calls = sqp.run_compiled, []

    def counted(*a):
        try:
            out = real(*a)
        except Exception as e:
            calls.append(type(e).__name__)
            raise
        calls.append("ok")
        return out

    monkeypatch.setattr(sqp, "run_compiled", counted)
    return calls


def _both_iterations(monkeypatch, p, x0, **kw):
    """newton_sqp from x0 with the compiled iteration and with the Python one (both over the
    kernels), with their Problems; the compiled run is checked to have taken every iteration
    in the kernel (one call per iteration, and one more for the final test unless it stopped)."""
    if not kernels.ITERATE:
        pytest.skip("numba's LAPACK binding is not there")
    out = []
    for it in (True, False):
        monkeypatch.setattr(kernels, "ITERATE", it)
        calls = compiled_calls(monkeypatch)
        prob = Problem(p)
        assert prob.sqp_compiled == it
        r = nw.newton_sqp(prob, x0, **kw)
        if it:
            assert calls and set(calls) == {"ok"}, calls  # no fall-back to the Python iteration
            assert r.nit <= len(calls) <= r.nit + 1
        else:
            assert not calls
        out += [r, prob]
    monkeypatch.setattr(kernels, "ITERATE", True)
    return out


@pytest.mark.parametrize("amp", [0.01, 0.05])  # 0.05: steps backtrack (more energies than iterations)
@pytest.mark.parametrize("pin", [True, False])
@pytest.mark.parametrize("p", CASES, ids=IDS)
def test_the_compiled_iteration_takes_the_python_iterations_steps(p, pin, amp, monkeypatch):
    """sqp.compiled_iteration against the same iteration run in Python, iterate by iterate: after k
    iterations from the same perturbed seed (k = 1..4, and to the end) both hold the same
    iterate — the same δ sequence and line search, so the same evaluations and Cholesky trials.
    The arithmetic differs only where the kernels sum in another order than NumPy (the σ-shift
    generator, KKT tolerance) and where dpotrs meets the same factor: round-off, ≲ 1e-13 of the
    state after 4 iterations here; 1e-10 allows for its growth through a few ill-conditioned
    steps while a wrong δ, step length or stop would move the state by ≥ 1e-4.  At the end
    (k = 200: converged, or the same 200 iterations) the states are both KKT points to 1e-8
    and may differ along a soft mode (the unpinned shift) by ~KKT/λ_min: 1e-7, as in the
    whole-solve test above."""
    rng = np.random.default_rng(7)
    x = seed("acorn", p)
    x0 = x + amp * rng.standard_normal(x.size)
    for k in (1, 2, 3, 4, 200):
        a, pa, b, pb = _both_iterations(monkeypatch, p, x0, max_iter=k, pin_shift=pin)
        assert a.status == b.status and a.nit == b.nit, (k, a.message, b.message)
        assert pa.counts() == pb.counts(), k
        assert rel(a.x, b.x) < (1e-10 if k < 200 else 1e-7), k


@pytest.mark.parametrize(
    "const, value, status",
    [
        ("delta_min", 1e5, "singular"),  # the first δ > 0 is above 1e6·scale: no trial left
        ("dc_max", 1e-14, "line_search_failed"),  # no step length above 1e-10 is allowed
        ("h_collapse", 10.0, "h_collapse"),  # every h is "pinched"
    ],
)
def test_the_compiled_iteration_fails_as_the_python_one(const, value, status, monkeypatch):
    # a cold start at the Table point (its first K is indefinite, so δ = 0 fails)
    p = CASES[0]
    monkeypatch.setattr(sqp, "CONSTANTS", sqp.SQPConstants(**{const: value}))
    a, _, b, _ = _both_iterations(monkeypatch, p, seed("acorn", p))
    assert a.status == b.status == status
    assert a.message == b.message and a.nit == b.nit
    assert np.array_equal(a.x, b.x)  # both stop at the projected start
