"""Chord steps of newton_sqp (sqp.SQPConstants.chord_ratio): the last factor of K used again once the
iteration is in the quadratic regime — fewer Hessians, the same minimum, the same steps on the
compiled and the Python iteration, and a new factor when a chord step fails."""

import numpy as np
import pytest

import loopsweep.core.newton as nw
from loopsweep.core import kernels, sqp
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.seeds import seed

TABLE = Params(alpha=1024.0, C=0.43, convention="table", nmode=32)


def _solve(p, name, monkeypatch, ratio=sqp.CONSTANTS.chord_ratio, iterate=kernels.ITERATE, record=None):
    monkeypatch.setattr(sqp, "CONSTANTS", sqp.SQPConstants(chord_ratio=ratio))
    monkeypatch.setattr(kernels, "ITERATE", iterate)
    prob = Problem(p)
    return nw.newton_sqp(prob, seed(name, p), 1e-8, stop=record), prob


@pytest.mark.parametrize("iterate", [False, True], ids=["python", "compiled"])
def test_chord_steps_save_hessians_and_keep_the_minimum(iterate, monkeypatch):
    if iterate and not kernels.AVAILABLE:
        pytest.skip("numba is not installed")
    for name in ("acorn", "peanut", "polygon"):
        plain, _ = _solve(TABLE, name, monkeypatch, ratio=0.0, iterate=iterate)
        chord, _ = _solve(TABLE, name, monkeypatch, iterate=iterate)
        assert plain.status == chord.status == "converged"
        assert plain.nhev == plain.nit  # without chords: one ∇²L per iteration
        assert chord.nhev <= plain.nhev and chord.nit <= plain.nit + 1
        # both satisfy KKT ≤ tol = 1e-8 at the same minimum, so they are ≤ ~2·tol/min_eig apart
        # (min_eig ≥ 2.6e-3 here: ≤ 1e-5), and E, stationary there, agrees to ~tol² relative
        assert np.max(np.abs(chord.x - plain.x)) <= 1e-5
        assert chord.energies["E"] == pytest.approx(plain.energies["E"], rel=1e-12)
    # the acorn's last step is a chord step: 11 Hessians for 12 iterations (measured: the
    # residual 3.95e-6 after a step that cut it from 1.7e-3, then 6.3e-9 ≤ tol)
    acorn, _ = _solve(TABLE, "acorn", monkeypatch, iterate=iterate)
    assert acorn.nhev == acorn.nit - 1


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
def test_the_compiled_iteration_takes_the_python_chord_steps(monkeypatch):
    # a perturbed acorn seed at a second point, run to convergence on both iterations
    for p in (TABLE, Params(alpha=64.0, C=0.3, nmode=16)):
        paths = []
        for iterate in (False, True):
            xs: list = []

            def record(x, E, pure, xs=xs):
                xs.append(x.copy())

            res, prob = _solve(p, "acorn", monkeypatch, iterate=iterate, record=record)
            paths.append((res, prob.counts(), xs))
        (rp, cp, xp), (rc, cc, xc) = paths
        assert rp.nhev < rp.nit  # a chord step was taken
        assert cp == cc and len(xp) == len(xc)
        # iterate by iterate to round-off (the two paths sum in another order; test_kernels.RTOL)
        for a, b in zip(xp, xc, strict=True):
            assert np.max(np.abs(a - b)) <= 1e-9 * max(1.0, float(np.max(np.abs(b))))


@pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
def test_the_compiled_iteration_redoes_a_failed_chord_step(monkeypatch):
    """A chord step with an absurd factor (K = 1e-12·I: a step ~1e12 times too long, which the
    line search cannot shorten to a decrease) must be redone with a new K: the outcome is then
    the plain iteration's, bit for bit."""
    prob = Problem(TABLE)
    x, _ = nw.project(prob, seed("acorn", TABLE))
    E, grad = prob.energy_grad(x)
    g = prob.constraints(x)
    consts = sqp.CONSTANTS
    plain = prob.sqp_iteration(
        x, E, grad, g, sqp.Carry(np.nan, 0.0, 0.0, nw._NO_FACTOR, np.nan, False), 1e-8, True, consts
    )
    bogus = np.ascontiguousarray(1e-6 * np.eye(prob.n))  # the Cholesky factor of 1e-12·I
    redone = prob.sqp_iteration(x, E, grad, g, sqp.Carry(1e4, 0.0, 0.0, bogus, 1e300, True), 1e-8, True, consts)
    assert plain is not None and redone is not None
    assert plain.code == redone.code == sqp.STEP and redone.chord is False  # not a chord step
    for a, b in zip(plain[1:5], redone[1:5], strict=True):
        assert np.array_equal(a, b)


def test_a_failed_chord_step_is_redone_with_a_new_factor(monkeypatch):
    """On the Python iteration: every projection fails while a chord step is being tried, so
    each chord attempt finds no decrease and the iteration must take a new K at the same x."""
    seen = {"chord": 0, "redone": 0}
    trying, factorising = [False], [False]
    rows, factorise, project = nw._constraint_rows, nw._np_augment, nw._project

    def chord_rows(*a):
        if not factorising[0]:  # a chord step's rows (the NumPy augmentation builds its own too)
            seen["chord"] += 1
            trying[0] = True
        return rows(*a)

    def new_factor(*a):
        if trying[0]:
            seen["redone"] += 1
        trying[0] = False
        factorising[0] = True
        try:
            return factorise(*a)
        finally:
            factorising[0] = False

    def failing_project(prob, x, J=None, max_iter=30, Jp=None, ctol=None):
        if trying[0]:
            return x, prob.constraints(x), False
        return project(prob, x, J, max_iter, Jp, ctol)

    monkeypatch.setattr(nw, "_constraint_rows", chord_rows)
    monkeypatch.setattr(nw, "_np_augment", new_factor)
    monkeypatch.setattr(nw, "_project", failing_project)
    res, _ = _solve(TABLE, "acorn", monkeypatch, iterate=False)
    assert seen["chord"] >= 1 and seen["redone"] == seen["chord"]
    monkeypatch.setattr(nw, "_constraint_rows", rows)
    monkeypatch.setattr(nw, "_np_augment", factorise)
    monkeypatch.setattr(nw, "_project", project)
    plain, _ = _solve(TABLE, "acorn", monkeypatch, ratio=0.0, iterate=False)
    # every chord step redone as a Newton step: the plain iteration's iterates exactly
    assert res.status == "converged" and np.array_equal(res.x, plain.x) and res.nhev == plain.nhev
