"""The polygon seed's coarse start (sweep.tasks.solve_seed, issue 14): solved first at half the
N_mode and polished at the task's, it must end where the direct solve from the seed ends — the
direct solve is the independent reference here."""

import pytest

from loopsweep.core.params import Params
from loopsweep.core.solve import solve
from loopsweep.sweep import tasks

KW = {"solver": "newton", "tol": 1e-8, "max_escapes": 2}  # the sweep's defaults (sweep.grid)


def paper(alpha, C, eps=0.05):
    """A point of the paper's (α, C) plane (grids/alphaC_eps005.toml), or another ε."""
    return Params(alpha=alpha, C=C, eps=eps, beta=20, kappa0=3, m=1, nmode=32, nx=128, convention="table")


@pytest.mark.parametrize("alpha, C", [(1024.0, 0.4297183463), (64.0, 0.1909859317), (8.0, 0.8594366927)])
def test_the_coarse_start_ends_where_the_direct_solve_ends(alpha, C):
    p = paper(alpha, C)
    a = tasks.solve_seed(p, "polygon", KW)
    b = solve(p, "polygon", estimate_error=False, **KW)
    assert "from the seed's minimum at N_mode 16" in a.result.message  # the coarse path was taken
    assert a.escapes >= 0 and a.wall_s > 0
    assert a.status == b.status == "converged" and a.stable and b.stable
    assert a.info["N"] == b.info["N"]
    # both are KKT points (residual ≤ 1e-8) of one strict minimum: E agrees to ~r²/λ_min,
    # far below 1e-9 — another minimum of this plane differs by ≥ 1e-3 relative
    assert a.E == pytest.approx(b.E, rel=1e-9)


@pytest.mark.parametrize("failure", ["marginal", "raises"])
def test_a_rejected_coarse_path_falls_back_to_the_direct_solve(monkeypatch, failure):
    # the polish at the task's N_mode (the solve from an array) made marginal, or raising: the
    # task must give exactly the direct solve's result, and say that the coarse start was rejected
    # (in the census this happened at α = 4, C = 0.525: a marginal N = 6 state after two
    # escapes, min_eig −2e-7, where the direct solve reaches the N = 4 minimum)
    real = tasks.solve

    def polish_fails(p, start, **kw):
        if isinstance(start, str):
            return real(p, start, **kw)
        if failure == "raises":
            raise FloatingPointError("forced")
        sol = real(p, start, **kw)
        sol.info["marginal"] = True
        return sol

    p = paper(64.0, 0.1909859317)
    monkeypatch.setattr(tasks, "solve", polish_fails)
    a = tasks.solve_seed(p, "polygon", KW)
    monkeypatch.setattr(tasks, "solve", real)
    b = solve(p, "polygon", estimate_error=False, **KW)
    assert (
        "was rejected" in a.result.message and ("marginal" if failure == "marginal" else "forced") in a.result.message
    )
    assert a.info["N"] == b.info["N"] and a.stable == b.stable
    assert a.E == b.E and a.result.nit == b.result.nit  # the same computation, bit for bit
    assert a.escapes >= b.escapes  # the coarse stage's escapes are counted too


@pytest.mark.parametrize(
    "p, name",
    [
        (paper(64.0, 0.43), "acorn"),  # not a coarse seed
        (paper(64.0, 0.43, eps=0.02), "polygon"),  # ε·N_mode/2 = 0.32 < 0.8: 16 modes do not resolve ε
        (paper(64.0, 0.43).with_(nmode=15, nx=60), "polygon"),  # odd N_mode
    ],
)
def test_no_coarse_start_where_it_is_not_measured(p, name):
    a = tasks.solve_seed(p, name, KW)
    b = solve(p, name, estimate_error=False, **KW)
    assert "from the seed's minimum" not in a.result.message
    assert a.status == b.status and a.info["N"] == b.info["N"]
    assert a.E == b.E  # the same computation, bit for bit
