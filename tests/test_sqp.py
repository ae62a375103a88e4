"""The Newton-SQP iteration written once (core.sqp): the compiled run and the Python run are the
same code, give the same outcome field by field and the same solves, and its constants live in
one record."""

import pathlib
import re

import numpy as np
import pytest

import loopsweep.core.newton as nw
from loopsweep.core import kernels, sqp
from loopsweep.core.params import Params
from loopsweep.core.problem import Problem
from loopsweep.core.seeds import seed

TABLE = Params(alpha=1024.0, C=0.43, convention="table", nmode=32)
PAPER = [TABLE, Params(alpha=64.0, C=0.3, nmode=32), Params(alpha=256.0, C=0.6, nmode=32)]
CORE = pathlib.Path(sqp.__file__).parent

needs_kernels = pytest.mark.skipif(not kernels.ITERATE, reason="numba's LAPACK binding is not there")


def test_the_python_run_is_the_compiled_functions_code():
    # the equivalent of NUMBA_DISABLE_JIT for this one function: the bytecode numba compiles,
    # other functions behind its global names
    assert nw.python_iteration.__code__ is sqp.iteration.__code__
    if kernels.AVAILABLE:
        assert sqp.compiled_iteration.py_func is sqp.iteration
    assert set(sqp.BINDINGS) <= set(sqp.iteration.__code__.co_names)
    for name in sqp.BINDINGS:
        assert nw.python_iteration.__globals__[name] is not sqp.iteration.__globals__[name]


def _outcomes(p, x0, steps, run, pin):
    """The outcomes of ``steps`` iterations from the projected x0, each fed the previous carry."""
    prob = Problem(p)
    x, _ = nw.project(prob, x0)
    E, grad = prob.energy_grad(x)
    g = prob.constraints(x)
    st = sqp.Carry(np.nan, 0.0, 0.0, nw._NO_FACTOR, np.nan, False)
    outs = []
    for _ in range(steps):
        out = run(prob, x, E, grad, g, st)
        outs.append(out)
        if out.code != sqp.STEP:
            break
        x, E, grad, g = out.x, float(out.E), out.grad, out.g
        st = sqp.Carry(
            out.scale, out.delta, out.last_delta, out.factor, out.kkt, out.step == 1.0 and out.last_delta == 0
        )
    return outs


@needs_kernels
@pytest.mark.parametrize("pin", [True, False])
@pytest.mark.parametrize("name", ["acorn", "peanut"])
def test_compiled_and_python_outcomes_agree_field_by_field(name, pin):
    c = sqp.CONSTANTS

    def compiled(prob, x, E, grad, g, st):
        return sqp.run_compiled(prob._kern, x, E, grad, g, st, 1e-8, pin, c)

    def python(prob, x, E, grad, g, st):
        return nw.python_iteration(prob, None, False, x, E, grad, g, st, 1e-8, pin, c)

    a = _outcomes(TABLE, seed(name, TABLE), 30, compiled, pin)
    b = _outcomes(TABLE, seed(name, TABLE), 30, python, pin)
    assert len(a) == len(b) > 3 and a[-1].code == sqp.CONVERGED
    assert any(o.chord for o in a) == (name == "acorn")  # the acorn's last step is a chord step
    for oa, ob in zip(a, b, strict=True):
        assert isinstance(oa, sqp.IterationOutcome) and isinstance(ob, sqp.IterationOutcome)
        for field in sqp.IterationOutcome._fields:
            u, v = getattr(oa, field), getattr(ob, field)
            if field in ("code", "chord"):
                assert u == v, field
            elif field == "counts":
                assert np.array_equal(u, v), field
            elif field == "factor":
                assert u.shape == v.shape and np.allclose(
                    np.triu(u), np.triu(v), rtol=1e-9, atol=1e-9 * np.abs(u).max()
                )
            else:
                u, v = np.asarray(u, float), np.asarray(v, float)
                # the kernels sum in another order than NumPy: round-off (test_kernels.RTOL)
                tol = 1e-9 * max(1.0, float(np.max(np.abs(v)))) if v.size else 0.0
                if field in ("kkt", "kkt_shift"):  # differences of O(‖∇E‖) terms
                    tol = 1e-9 * max(1.0, float(np.max(np.abs(oa.grad))))
                assert u.shape == v.shape and np.all(np.abs(u - v) <= tol), field


@needs_kernels
@pytest.mark.parametrize("p", PAPER, ids=["table", "a64-C0.3", "a256-C0.6"])
def test_compiled_and_python_solves_take_the_same_iterations(p, monkeypatch):
    # not the polygon at (256, 0.6): it creeps for ~130 iterations to the uniform state along a
    # path that round-off steers (c2ca47b's two iterations took 132 and 106 there; these 132, 133)
    names = ("acorn", "peanut") if p is PAPER[2] else ("acorn", "peanut", "polygon")
    for name in names:
        res = []
        for it in (True, False):
            monkeypatch.setattr(kernels, "ITERATE", it)
            prob = Problem(p)
            assert prob.sqp_compiled == it
            res.append((nw.newton_sqp(prob, seed(name, p)), prob.counts()))
        (a, ca), (b, cb) = res
        assert a.status == b.status and a.nit == b.nit and ca == cb, name
        assert a.energies["E"] == pytest.approx(b.energies["E"], rel=1e-12), name


def test_the_constants_record_is_the_only_definition():
    fields = sqp.SQPConstants._fields
    old = ["CTOL", "KKT_ULPS", "DELTA_MIN", "DELTA_DECAY", "DELTA_GROW", "SKIP_ZERO", "ZERO_RETRY", "LEAD_MAX"]
    old += ["LEAD_MARGIN", "H_KEEP", "DC_MAX", "H_COLLAPSE", "CHORD_RATIO"]
    assert sorted(f.upper() for f in fields) == sorted(old)
    # a name bound to a literal value (a module constant, a default, a record field)
    literal = r"\s*(?::\s*\w+\s*)?=\s*(?:[-+]?[\d.]|True|False)"
    assigned = re.compile(r"^\s*(" + "|".join(old + list(fields)) + r")" + literal, re.M)
    for path in ("newton.py", "kernels.py", "problem.py", "deflation.py", "sqp.py"):
        text = (CORE / path).read_text()
        hits = assigned.findall(text)
        if path == "sqp.py":  # the record's own fields, once each
            assert sorted(hits) == sorted(fields)
        else:
            assert not hits, (path, hits)
        assert "_kernel_consts" not in text and "consts[" not in text, path
    # the iteration reads each constant by name from the record
    for f in fields:
        assert f"c.{f}" in (CORE / "sqp.py").read_text(), f


def test_constants_are_checked_and_typed():
    c = sqp.SQPConstants(h_collapse=10, lead_max=0.0).checked()  # type: ignore[arg-type]
    assert type(c.h_collapse) is float and type(c.lead_max) is int
    with pytest.raises(ValueError, match="chord_ratio"):
        sqp.SQPConstants(chord_ratio=1.0).checked()
    with pytest.raises(ValueError, match="exactly"):
        sqp.bind(jacobian=len)
