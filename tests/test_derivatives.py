"""Every analytic derivative against central finite differences, on random states."""

import numpy as np
import pytest

from loopsweep.core import constraints as cons
from loopsweep.core import energy
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.spectral import ops

# Central differences with step 1e-6 have truncation error ~h²·f''' ≈ 1e-12 relative and
# round-off ~1e-16/h ≈ 1e-10 relative: a correct derivative agrees to ~1e-9, a wrong term
# (a missing factor or sign) is off by O(1).  The bar is 1e-6.
STEP = 1e-6
RTOL = 1e-6


def random_state(p, rng, amp=0.08):
    o = ops(p.nmode, p.nx)
    x = np.zeros(3 * o.nc)
    x[0], x[o.nc], x[2 * o.nc] = 1.0, 1.0, p.C
    decay = 1.0 / (1.0 + np.tile(o.freq, 3)) ** 1.5
    return x + amp * rng.normal(size=x.size) * decay


def fd_jac(f, x):
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = STEP
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * STEP))
    return np.array(cols).T


def rel_err(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


CASES = [
    Params(alpha=64, C=0.43, nmode=4, nx=16),
    Params(alpha=1024, C=0.3, eps=0.05, kappa0=-3, nmode=8, nx=40, convention="table"),
    Params(alpha=5, C=0.6, eps=0.15, kappa0=2, beta=3, nmode=16, nx=64, closure=False),
    Params(alpha=256, C=0.55, nmode=12, nx=48, m=2),
]


@pytest.mark.parametrize("p", CASES, ids=lambda p: f"N{p.nmode}-{p.convention}-closure{p.closure}")
def test_energy_gradient_and_hessian(p):
    rng = np.random.default_rng(p.nmode)
    x = random_state(p, rng)
    E, g = energy.energy_grad(x, p)
    assert E == pytest.approx(energy.energy(x, p), rel=1e-14)
    assert rel_err(g, fd_jac(lambda z: energy.energy(z, p), x)) < RTOL
    H = energy.energy_hess(x, p)
    assert rel_err(H, fd_jac(lambda z: energy.energy_grad(z, p)[1], x)) < RTOL
    assert np.allclose(H, H.T, atol=1e-12 * np.max(np.abs(H)))


@pytest.mark.parametrize("p", CASES, ids=lambda p: f"N{p.nmode}-{p.convention}-closure{p.closure}")
def test_constraint_jacobian_and_hessian(p):
    rng = np.random.default_rng(100 + p.nmode)
    x = random_state(p, rng)
    J = cons.jacobian(x, p)
    assert J.shape == (p.n_constraints, x.size)
    assert rel_err(J, fd_jac(lambda z: cons.constraints(z, p), x)) < RTOL
    lam = rng.normal(size=p.n_constraints)
    prob = Problem(p)
    HL = prob.constraint_hess(x, lam)
    assert rel_err(HL, fd_jac(lambda z: lam @ cons.jacobian(z, p), x)) < RTOL
    # and the full Lagrangian Hessian used by the solver
    full = prob.lagrangian_hess(x, lam)
    fd = fd_jac(lambda z: energy.energy_grad(z, p)[1] - cons.jacobian(z, p).T @ lam, x)
    assert rel_err(full, fd) < RTOL


def test_energy_parts_independent_quadrature():
    """The four parts against a direct evaluation of the paper's integrals on a 4x finer grid."""
    p = Params(alpha=100, C=0.4, eps=0.1, nmode=6, nx=32)
    rng = np.random.default_rng(3)
    x = random_state(p, rng, amp=0.1)
    M = 512
    s = np.arange(M) * 2 * np.pi / M
    n = np.arange(1, 7)

    def field(b):
        return b[0] + np.cos(np.outer(s, n)) @ b[1:7] + np.sin(np.outer(s, n)) @ b[7:]

    def dfield(b):
        return -np.sin(np.outer(s, n)) @ (n * b[1:7]) + np.cos(np.outer(s, n)) @ (n * b[7:])

    h, k, c = (field(b) for b in x.reshape(3, 13))
    cp = dfield(x.reshape(3, 13)[2])
    w = 2 * np.pi / M
    ref = {
        "E_bend": 0.5 * w * np.sum((k - p.kappa0 * c) ** 2 * h),
        "E_metric": p.beta / 2 * w * np.sum((h - 1) ** 2),
        "E_well": p.alpha * w * np.sum(0.25 * c**2 * (1 - c) ** 2 * h),
        "E_interface": p.alpha * w * np.sum(p.eps**2 / 2 * (cp / h) ** 2 * h),
    }
    got = energy.energy_parts(x, p)
    for key, v in ref.items():
        # the integrands are not band-limited (1/h), so the 32-point rule differs from the
        # 512-point rule by its spectral truncation error, ~1e-9 for this smooth state
        assert got[key] == pytest.approx(v, rel=1e-7), key


def test_convention_relation():
    """E_table(α) = 2·E_equations(α/2), part by part (SPEC §2)."""
    rng = np.random.default_rng(4)
    pe = Params(alpha=512, C=0.43, nmode=8, nx=40)
    pt = pe.with_(alpha=1024, convention="table")
    x = random_state(pe, rng)
    a, b = energy.energy_parts(x, pt), energy.energy_parts(x, pe)
    for key in ("E", "E_bend", "E_well", "E_interface", "E_metric"):
        assert a[key] == pytest.approx(2 * b[key], rel=1e-13)
