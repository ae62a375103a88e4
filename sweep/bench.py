"""Speed against error: every solver × N_mode on a few scenes (``loopsweep bench``).

For each scene and seed a reference is computed once: a Newton solve from the seed at the
largest N_mode asked for, continued (prolonged coefficients, no saddle escapes, so the same
branch) to ``ref_nmode`` (default 2 × the largest N_mode).  Then each solver × N_mode solves
from the seed ``repeat`` times; a row holds the median wall time of the solve (minimisation,
certificate and saddle escapes; not the error estimate), the iterations, the KKT residual,
E_error (core.errorest) and the true error |E − E_ref| / |E_ref| — NaN when the solve ended on
another branch (another N) than the reference, since the error is then not a discretisation
error.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable

from ..core.errorest import error_estimate, prolong
from ..core.params import Params
from ..core.solve import SOLVERS, solve

TABLE = {"alpha": 1024.0, "C": 0.43, "convention": "table"}
# the scenes (the same as benchmarks/error_estimate.py): the Table point, α = 64,
# ε = 0.02 at α = 1024 (C = 0.24, where N = 2 and N = 4 branches exist) and ε = 0.01
SCENES: dict[str, dict] = {
    "table": TABLE,
    "alpha64": {"alpha": 64.0, "C": 0.43},
    "eps0.02": {"alpha": 1024.0, "C": 0.24, "eps": 0.02},
    "eps0.01": {**TABLE, "eps": 0.01},
}
SEEDS = ("acorn", "peanut", "circle")
NMODES = (16, 32, 64)
# trust-constr and SLSQP cost 10–100× Newton's time above 64 modes (README's speed table):
# by default only Newton runs there
ALL_SOLVERS_UP_TO = 64


def default_solvers(nmode: int) -> tuple[str, ...]:
    """Every registered solver up to ``ALL_SOLVERS_UP_TO`` modes, Newton alone above.

    Parameters
    ----------
    nmode : int

    Returns
    -------
    tuple of str
    """
    return tuple(SOLVERS) if nmode <= ALL_SOLVERS_UP_TO else ("newton",)


def reference(p: Params, seed_name: str, nmode: int, ref_nmode: int):
    """The high-N_mode Newton solution of a seed's branch.

    Parameters
    ----------
    p : Params
        The scene (its nmode/nx are replaced).
    seed_name : str
    nmode : int
        The Newton solve from the seed runs here (the largest N_mode benched) ...
    ref_nmode : int
        ... and is continued to this one.

    Returns
    -------
    Solution
        At ``ref_nmode`` (status and N say whether it is usable).
    """
    # no certificate re-check at 2·N_mode (core.solve.refine_certificate): a reference is an energy
    sol = solve(p.with_(nmode=nmode, nx=None), seed_name, refine=False)
    if sol.status != "converged":
        return sol
    x, q = prolong(sol.x, sol.params, ref_nmode)
    return solve(q, x, max_escapes=0, refine=False)


def run_bench(
    scenes: dict[str, Params],
    nmodes: tuple[int, ...] = NMODES,
    solvers: tuple[str, ...] | None = None,
    seeds: tuple[str, ...] = SEEDS,
    repeat: int = 3,
    ref_nmode: int | None = None,
    tol: float = 1e-8,
    progress: Callable[[dict], None] | None = None,
) -> list[dict]:
    """The speed-against-error rows.

    Parameters
    ----------
    scenes : dict
        {name: Params} (resolution fields ignored).
    nmodes : tuple of int
        The N_modes benched (nx = 4·N_mode).
    solvers : tuple of str, optional
        Solvers at every N_mode (default ``default_solvers``).
    seeds : tuple of str
        Seeds, each its own row (and reference).
    repeat : int
        Solves per row; the wall time is their median.
    ref_nmode : int, optional
        The reference resolution (default 2 × max(nmodes)).
    tol : float
        KKT tolerance of every solve.
    progress : callable, optional
        Called with each finished row.

    Returns
    -------
    list of dict
        scene, seed, solver, nmode, nx, wall_s, iterations, kkt, max_residual, N, E, status,
        E_error, true_error, ref_nmode, ref_N, ref_E.
    """
    nmodes = tuple(sorted(set(int(n) for n in nmodes)))
    ref_n = int(ref_nmode or 2 * nmodes[-1])
    rows = []
    for name, p in scenes.items():
        for s in seeds:
            ref = reference(p, s, nmodes[-1], ref_n)
            ref_ok = ref.status == "converged"
            for n in nmodes:
                q = p.with_(nmode=n, nx=None)
                for sv in solvers or default_solvers(n):
                    walls, sol = [], None
                    for _ in range(max(1, repeat)):
                        t0 = time.perf_counter()
                        # the solver's time alone, without the certificate's re-check at 2·N_mode
                        sol = solve(q, s, solver=sv, tol=tol, estimate_error=False, refine=False)
                        walls.append(time.perf_counter() - t0)
                    assert sol is not None
                    ok = sol.status == "converged"
                    err = error_estimate(sol.x, q, sol.E).E_error if ok else math.nan
                    N = int(sol.info.get("N", -1))
                    same = ok and ref_ok and N == ref.info.get("N")
                    true = abs(sol.E - ref.E) / abs(ref.E) if same else math.nan
                    row = {
                        "scene": name,
                        "seed": s,
                        "solver": sv,
                        "nmode": n,
                        "nx": q.nx,
                        "wall_s": statistics.median(walls),
                        "iterations": int(sol.result.nit),
                        "kkt": float(sol.result.kkt),
                        "max_residual": float(sol.result.max_residual),
                        "N": N,
                        "E": float(sol.E),
                        "status": str(sol.status),
                        "stable": bool(sol.stable),
                        "E_error": float(err),
                        "true_error": float(true),
                        "ref_nmode": ref_n,
                        "ref_N": int(ref.info.get("N", -1)),
                        "ref_E": float(ref.E) if ref_ok else math.nan,
                    }
                    rows.append(row)
                    if progress is not None:
                        progress(row)
    return rows


def speedups(rows: list[dict]) -> list[dict]:
    """Per (scene, N_mode, solver): the median wall time over the seeds (circle excluded) and
    its ratio to Newton's.

    Parameters
    ----------
    rows : list of dict
        From ``run_bench``.

    Returns
    -------
    list of dict
        scene, nmode, solver, wall_s, vs_newton.
    """
    groups: dict[tuple, list[float]] = {}
    for r in rows:
        if r["seed"] != "circle":
            groups.setdefault((r["scene"], r["nmode"], r["solver"]), []).append(r["wall_s"])
    out = []
    for (sc, n, sv), w in groups.items():
        newton = groups.get((sc, n, "newton"))
        med = statistics.median(w)
        ratio = med / statistics.median(newton) if newton else math.nan
        out.append({"scene": sc, "nmode": n, "solver": sv, "wall_s": med, "vs_newton": float(ratio)})
    return out
