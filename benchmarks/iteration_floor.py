"""How far a Newton iteration is from its BLAS/LAPACK floor (what a compiled kernel could gain).

At the Table point (α = 1024, C = 0.43, 'table', N_mode 32, Nx 128; 195 unknowns) this times
plain Newton solves from the acorn and peanut seeds and, with the evaluation counts of those
solves, the dense linear algebra they cannot avoid — run alone on arrays of the same shapes:

    per Hessian      Q = A·[κB, hB] (128×128·128×130), Qᵀ diag(a) Q (130×128·128×130),
                     Bᵀ diag(b) Q (65×128·128×130), one Cholesky of the 195×195 K and one
                     solve with 6 right-hand sides, the real FFT of the 8 Gram weights
    per energy       the (3×128)·(128×65) product of the gradient
    per constraint   θ = A q (128×128 matrix-vector)
    per Jacobian     two (128)·(128×128) and four (128)·(128×65) products

The rest of an iteration — NumPy call overhead, elementwise work, small solves, the line
search's bookkeeping — is what a kernel without Python overhead (compiled) could remove;
the floor is a lower bound on its time (failed Cholesky trials and cache effects excluded).

    python benchmarks/iteration_floor.py [--repeat 11]
"""

from __future__ import annotations

import argparse
import os
import time

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import numpy as np  # noqa: E402
from scipy.linalg.lapack import dpotrf, dpotrs  # noqa: E402

from loopsweep.core.newton import newton_sqp  # noqa: E402
from loopsweep.core.params import Params  # noqa: E402
from loopsweep.core.problem import Problem  # noqa: E402
from loopsweep.core.seeds import seed  # noqa: E402


def best_of(f, repeat: int, number: int = 1) -> float:
    """The fastest of ``repeat`` timings of ``number`` calls, per call (s)."""
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            f()
        out.append((time.perf_counter() - t) / number)
    return min(out)


def floor_parts(prob: Problem, x: np.ndarray, repeat: int) -> dict[str, float]:
    """Seconds per call of the unavoidable dense algebra, on arrays shaped as prob's and x."""
    o = prob.o
    rng = np.random.default_rng(0)
    nx, nc, n = o.nx, o.nc, prob.n
    KB = rng.standard_normal((nx, 2 * nc))
    Q = o.A @ KB
    a, b = rng.standard_normal(nx), rng.standard_normal(nx)
    M = rng.standard_normal((n, n))
    K = M @ M.T + n * np.eye(n)
    R = rng.standard_normal((n, 6))
    W = rng.standard_normal((8, nx))
    X3 = x.reshape(3, nc)
    v = rng.standard_normal(nx)

    def hess():
        o.A @ KB
        Q.T @ (a[:, None] * Q)
        o.BT @ (b[:, None] * Q)
        c, _ = dpotrf(K, lower=1, clean=0)
        dpotrs(c, R, lower=1)
        np.fft.rfft(W, axis=-1)

    def energy():
        X3 @ o.BT
        v[None, :] @ o.B

    return {
        "hessian": best_of(hess, repeat, 50),
        "energy": best_of(energy, repeat, 200),
        "constraint": best_of(lambda: o.A @ v, repeat, 500),
        "jacobian": best_of(lambda: (v @ o.A, v @ o.A, v @ o.B, v @ o.B, v @ o.B, v @ o.B), repeat, 200),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=11)
    a = ap.parse_args()
    p = Params(alpha=1024.0, C=0.43, convention="table", nmode=32, nx=128)
    print(f"# Table point, N_mode {p.nmode}, Nx {p.nx}, one BLAS thread; best of {a.repeat}")
    f = floor_parts(Problem(p), seed("acorn", p), a.repeat)  # depends on the shapes only: timed once
    for name in ("acorn", "peanut"):
        x0 = seed(name, p)
        prob = Problem(p)
        r = newton_sqp(prob, x0)
        counts = prob.counts()
        t_solve = best_of(lambda: newton_sqp(Problem(p), x0), a.repeat)  # noqa: B023
        t_floor = (
            counts["nhev"] * f["hessian"]
            + counts["nfev"] * f["energy"]
            + counts["ncev"] * f["constraint"]
            + counts["njev"] * f["jacobian"]
        )
        it = max(r.nit, 1)
        print(
            f"{name:6s}: {r.nit} iterations ({counts['nhev']} Hessians, {counts['nfev']} energies, "
            f"{counts['ncev']} constraint and {counts['njev']} Jacobian evaluations)"
        )
        print(
            f"        solve {1e3 * t_solve:.1f} ms = {1e3 * t_solve / it:.2f} ms/iteration; dense-algebra floor "
            f"{1e3 * t_floor:.1f} ms = {1e3 * t_floor / it:.2f} ms/iteration; ratio {t_solve / t_floor:.2f}"
        )
    print(
        f"# floor parts (µs per call): Hessian {1e6 * f['hessian']:.0f}, energy {1e6 * f['energy']:.1f}, "
        f"constraint {1e6 * f['constraint']:.1f}, Jacobian {1e6 * f['jacobian']:.1f}"
    )


if __name__ == "__main__":
    main()
