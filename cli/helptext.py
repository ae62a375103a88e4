"""The values the commands' ``--help`` shows that are defined in heavy modules, written out here.

The modules that define them load numba, SciPy or pyarrow when imported (the seed and solver
registries fill as ``core.solve`` loads the solvers; ``sweep.grid`` loads the store), and
``loopsweep COMMAND --help`` must answer without them.  Each value is a copy;
tests/test_cli_lazy.py checks every one against its source, so a change there fails the test
until it is made here too.  The parameter table itself (``core.params``) is read directly: it
imports NumPy alone.
"""

from __future__ import annotations

# core.seeds: SEED_NAMES (minimiser seeds, registration order), START_SEEDS (flow starts), PROFILES, seed_help()
SEED_NAMES = ("circle", "acorn", "peanut", "polygon")
START_SEEDS = ("circle", "acorn", "peanut", "polygon", "uniform")
PROFILES = ("sharp", "cosine")
SEED_HELP = (
    "circle: the best uniform state, h, κ = m/h, c = C/h constant; acorn: c = C + a cos σ on the round curve, "
    "N = 2; peanut: c = C + a cos 2σ, κ = m + κ0 a cos 2σ, N = 4; polygon: c = C + a cos 3σ, "
    "κ = m + κ0 a cos 3σ, N = 6; uniform: h ≡ 1, κ ≡ m, c ≡ C"
)

# core.solve.SOLVERS (registration order) and core.solvers.solver_help()
SOLVERS = ("newton", "trust-constr", "trust-constr-bfgs", "slsqp")
SOLVER_HELP = (
    "newton = fast Newton SQP (default); trust-constr = the paper's method (SciPy trust-constr, exact "
    "Hessians); trust-constr-bfgs = trust-constr with BFGS Hessians; slsqp = SciPy SLSQP (objective scaled "
    "by 1/max(1, |E(x0)|))"
)

# core.auto.LADDER: the N_mode rungs of --nmode auto
LADDER = (16, 24, 32, 48, 64, 96, 128, 192, 256)

# sweep.grid: DEFAULT_RTOL and the defaults of SweepSettings' fields
DEFAULT_RTOL = 1e-6
SWEEP_DEFAULTS = {
    "seeds": SEED_NAMES,
    "perturbation": 0.01,
    "max_passes": 30,
    "solver": "newton",
    "tol": 1e-08,
    "max_escapes": 2,
    "e_tol": 1e-05,
    "verify_eig": 0.05,
    "verify_factor": 2,
    "deflate": False,
    "rtol": None,
}

# sweep.bench: the scenes' names, and the defaults of --nmode and --seed
BENCH_SCENES = ("table", "alpha64", "eps0.02", "eps0.01")
BENCH_NMODES = (16, 32, 64)
BENCH_SEEDS = ("acorn", "peanut", "circle")

# sweep.boundaries: DEFAULT_TOL, DEFAULT_STEPS; sweep.io.boundaries: KINDS
BOUNDARY_TOL = 1e-4
BOUNDARY_STEPS = 4
BOUNDARY_KINDS = ("crossing", "stability_limit", "existence_limit", "not_found")
