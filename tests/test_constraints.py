"""The constraint objects: the set each Params imposes, and every object's Jacobian row and Hessian
share against central finite differences (the area included)."""

import numpy as np
import pytest

from loopsweep.core import constraints as cons
from loopsweep.core import energy
from loopsweep.core import kernels as _k
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.spectral import ops
from loopsweep.core.state import on_grid

# Central differences with step 1e-6: truncation ~h²·f''' ≈ 1e-12 and round-off ~1e-16/h ≈ 1e-10
# relative, so a correct derivative agrees to ~1e-9 and a wrong term (a factor, a sign, a missing
# piece of the chain rule through θ = A(κh)) is off by O(1); 1e-6 separates the two
# (tests/test_derivatives.py uses the same bar).
STEP = 1e-6
RTOL = 1e-6

CASES = [
    Params(alpha=64, C=0.43, nmode=6, nx=28, area=0.8),
    Params(alpha=1024, C=0.3, kappa0=-3, nmode=8, nx=40, convention="table", area=1.0),
    Params(alpha=5, C=0.6, eps=0.15, nmode=12, nx=48, area=0.6),
    Params(alpha=64, C=0.43, nmode=6, nx=28),
    Params(alpha=64, C=0.43, nmode=6, nx=28, closure=False),
]
IDS = [f"N{p.nmode}-closure{p.closure}-area{p.area}" for p in CASES]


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


def test_the_set_is_the_params_choice():
    assert cons.NAMES == ("turning", "mass", "closure_x", "closure_y", "area")
    for p, names in (
        (Params(), ("turning", "mass", "closure_x", "closure_y")),
        (Params(closure=False), ("turning", "mass")),
        (Params(area=0.8), ("turning", "mass", "closure_x", "closure_y", "area")),
    ):
        cs = cons.active(p)
        assert tuple(c.name for c in cs.items) == names == p.constraint_names
        x = random_state(p, np.random.default_rng(0))
        assert cons.constraints(x, p).shape == (len(names),)
        assert cons.jacobian(x, p).shape == (len(names), x.size)


def test_problem_takes_the_numpy_path_for_a_set_the_kernels_do_not_implement():
    for p in (Params(area=0.8), Params(area=0.8, nmode=8)):
        prob = Problem(p)
        assert prob._kern is None and not prob.sqp_compiled and not prob.compiled
    for p in (Params(), Params(closure=False)):
        prob = Problem(p)
        assert prob.compiled == _k.ENABLED
        assert (prob._kern is not None) == _k.ENABLED


@pytest.mark.parametrize("p", CASES, ids=IDS)
def test_every_row_and_every_hessian_share_against_finite_differences(p):
    rng = np.random.default_rng(7 + p.nmode)
    x = random_state(p, rng)
    cs = cons.active(p)
    J = cons.jacobian(x, p)
    Jfd = fd_jac(lambda z: cons.constraints(z, p), x)
    for j, name in enumerate(p.constraint_names):
        # each row on its own scale (the area row is ~10x the closure rows)
        assert rel_err(J[j], Jfd[j]) < RTOL, name
        # each object's share of Σλ∇²g alone (λ = e_j): the θ-sums' summed Ψ and the area's
        # dense part are exercised one at a time
        e = np.zeros(len(cs.items))
        e[j] = 1.0
        Hj = cons.hessian(x, e, p)
        Hfd = fd_jac(lambda z, j=j: cons.jacobian(z, p)[j], x)
        assert rel_err(Hj, Hfd) < RTOL, name
        assert rel_err(Hj, Hj.T) < 1e-13, name  # symmetric to round-off of the products
    lam = rng.normal(size=len(cs.items))
    H = cons.hessian(x, lam, p)
    assert rel_err(H, fd_jac(lambda z: lam @ cons.jacobian(z, p), x)) < RTOL
    # the solver's Lagrangian Hessian ∇²E − Σλ∇²g (the Gram shares join the energy's product)
    full = Problem(p).lagrangian_hess(x, lam)
    fd = fd_jac(lambda z: energy.energy_grad(z, p)[1] - cons.jacobian(z, p).T @ lam, x)
    assert rel_err(full, fd) < RTOL


@pytest.mark.parametrize("p", CASES[:2], ids=IDS[:2])
def test_the_split_into_gram_and_dense_terms_adds_up(p, monkeypatch):
    """Problem's ∇²L assembles the Gram shares inside the energy's Gram product and subtracts the
    dense ones; it must equal ∇²E − Σλ∇²g assembled separately (to round-off of the sums)."""
    monkeypatch.setattr(_k, "ENABLED", False)
    rng = np.random.default_rng(3)
    x = random_state(p, rng)
    lam = rng.normal(size=p.n_constraints)
    prob = Problem(p)
    prob.jacobian(x)  # leaves θ without Q in the memo: the Hessian must rebuild it
    HL = prob.lagrangian_hess(x, lam)
    ref = energy.energy_hess(x, p) - cons.hessian(x, lam, p)
    assert rel_err(HL, ref) < 1e-12


def test_values_are_the_paper_formulas():
    """g on a random state against the formulas written out on the grid (eqs. turning,
    c_total_nd, closure), independently of the objects."""
    p = Params(alpha=64, C=0.43, nmode=6, nx=28, area=0.9)
    o = ops(p.nmode, p.nx)
    x = random_state(p, np.random.default_rng(11))
    g = on_grid(x, o)
    w = 2 * np.pi / p.nx
    theta = o.antiderivative(g.k * g.h)  # the FFT antiderivative, not the matrix A
    ref = [
        w * np.sum(g.k * g.h) - 2 * np.pi * p.m,
        w * np.sum(g.c * g.h) / (2 * np.pi) - p.C,
        w * np.sum(g.h * np.cos(theta)),
        w * np.sum(g.h * np.sin(theta)),
    ]
    got = cons.constraints(x, p)
    # the matrix and the FFT antiderivative agree to round-off (~1e-15 on O(1) values)
    assert np.max(np.abs(got[:4] - ref)) < 1e-13
