"""``loopsweep grid``: the branch census of a parameter plane, resumable."""

from __future__ import annotations

import os
import time

import click
from tqdm import tqdm

from ..core import kernels
from ..core.params import AXES, PARAM
from ..core.solve import solve as core_solve
from ..errors import OK, GridError, Interrupted, OutputError, run_status
from ..sweep.boundaries import DEFAULT_STEPS, DEFAULT_TOL
from ..sweep.engine import Sweep
from ..sweep.executors import make_executor
from ..sweep.grid import compare_configs, make_grid, parse_axis, read_grid_file, resolve_grid_path
from ..sweep.io.store import Store
from .app import cli
from .boundaries_cmd import run_boundaries
from .options import NMODE_AUTO_HELP, POINT, RTOL_HELP, NModeType, allow_large_option, check_grid_size, executor_options
from .options import PARAM_DEFAULTS as P
from .options import SWEEP_DEFAULTS as S

AXIS_OPTS = AXES  # every parameter that can be an axis (core.params.PARAMETERS) has an option
# α and C name the point: never defaulted in a grid (as in `solve`), the others take Params' default
REQUIRED = POINT


def _axis_help(q) -> str:
    """--NAME's help, from the parameter's row of the table."""
    ex = "1,2" if q.integer else "1:1024:11:log" if q.log else "0.05:0.95:19"
    if q.paper is None:
        default = "no axis default: give the values"
    elif q.name == "C":
        default = "axis default C_total/2π, C_total = 0.3..6.0"
    else:
        default = f"axis default {min(q.paper):g}..{max(q.paper):g}"
    fixed = (
        ""
        if q.name in REQUIRED
        else f"fixed default {P[q.name]}; "
        if P[q.name] is not None
        else "fixed default unset; "
    )
    return f"{q.text}: axis values if swept (e.g. {ex}), else its fixed value  [{fixed}{default}]"


def _axis_options(f):
    for q in reversed([PARAM[a] for a in AXIS_OPTS]):
        f = click.option(f"--{q.name}", q.name, type=str, default=None, help=_axis_help(q))(f)
    return f


def _fixed_value(name: str, val: str):
    """A non-swept axis option's single value, as its parameter's type."""
    q = PARAM[name]
    text = str(val).strip()
    if q.kind == "real?" and text.lower() in ("none", "off", ""):
        return None
    try:
        return int(text) if q.integer else float(text)
    except ValueError:
        kind = "an integer" if q.integer else "a single number"
        raise GridError(f"--{name} must be {kind} when {name} is not an axis, got {val!r}") from None


@cli.command()
@click.argument("x_axis", required=False, metavar="X")
@click.argument("y_axis", required=False, metavar="Y")
@click.option(
    "--grid",
    "grid_file",
    default=None,
    metavar="FILE|NAME",
    help="read the grid from a TOML file, or a built-in grid by name (demo, alphaC_eps005, ...)",
)
@_axis_options
@click.option("--nmode", type=NModeType(), default=None, help=f"{NMODE_AUTO_HELP}  [default: {P['nmode']}]")
@click.option("--rtol", type=float, default=None, help=RTOL_HELP)
@click.option("--nx", type=int, default=None, help=f"quadrature points  [default: {P['nx']}]")
@click.option(
    "--convention",
    type=click.Choice(["equations", "table"]),
    default=None,
    help=f"energy convention (see README)  [default: {P['convention']}; the paper-figure grids use table]",
)
@click.option("--no-closure", "no_closure", is_flag=True, default=None, help="drop the closure constraint")
@click.option(
    "--seeds", default=None, help=f"default seeds at every point, comma-separated  [default: {','.join(S['seeds'])}]"
)
@click.option(
    "--perturbation",
    type=float,
    default=None,
    help=f"std of the Gaussian on the c modes of warm starts  [default: {S['perturbation']:g}]",
)
@click.option(
    "--max-passes",
    type=int,
    default=None,
    help=f"stop after this many passes even without a fixed point  [default: {S['max_passes']}]",
)
@click.option(
    "--deflate",
    "deflate",
    is_flag=True,
    default=None,
    help="after the neighbour passes, deflation passes: every point again, with its known branches "
    "deflated, from each seed that is one of them (kicked off it) and each neighbour branch that "
    "is no continuation of one (unperturbed), until nothing new appears",
)
@click.option(
    "-o",
    "--output",
    default="results.parquet",
    show_default=True,
    type=click.Path(dir_okay=False),
    help="the results store (a rerun of the same command resumes it)",
)
@executor_options
@click.option(
    "--refine",
    is_flag=True,
    help="once the census is complete, locate its phase boundaries and metastability limits below the grid "
    "spacing, as `loopsweep boundaries OUTPUT` does with its defaults (-> OUTPUT's .boundaries.parquet)",
)
@click.option("-q", "--quiet", is_flag=True, help="no progress bars")
@allow_large_option
@click.pass_context
def grid(ctx, x_axis, y_axis, grid_file, output, jobs, quiet, allow_large, backend, scheduler, refine, **opts):
    """Map every metastable branch over a plane of two parameters X, Y.

    X and Y are two of alpha, beta, eps, kappa0, m, C, dbend, area.  Every point starts from the default
    seeds; then passes of warm starts from every branch at every 3×3 neighbour (made
    constraint-compliant, perturbed) run until a pass finds no new branch.  Every
    certified minimum is stored in OUTPUT (Parquet, one row per point and branch); every
    attempt, saddles and failures included, in OUTPUT.journal/.  Interrupt it at any time:
    the same command resumes where it stopped and solves nothing twice.

    \b
    Examples:
      loopsweep grid --grid demo -o demo.parquet          # built-in demo, under a minute
      loopsweep grid --grid alphaC_eps005 -o aC.parquet   # the paper's (α, C) plane, as it ran it
      loopsweep grid alpha C --eps 0.05 -o aCeq.parquet    # same axes, default equations convention
      loopsweep grid --grid k0C_alpha64 -o k0C.parquet       # the paper's (κ0, C) plane at α = 64
      loopsweep grid alpha C --alpha 1:1024:6:log --C 0.1:0.7:7 --nmode 24
      loopsweep grid --grid alphaC_eps005 --nmode auto --rtol 1e-6 -o aC_auto.parquet

    Exit status: 0 complete without failed solves; 1 complete with failed solves recorded,
    or stopped at --max-passes without a fixed point; 2 bad input; 130/143 interrupted.
    """
    check_store_suffix(output)
    if jobs < 1:
        raise GridError(f"--jobs must be >= 1, got {jobs}")
    if scheduler is not None and backend != "dask":
        raise GridError("--scheduler needs --backend dask")
    file_spec = {"axes": {}, "params": {}, "sweep": {}, "name": ""}
    if grid_file is not None:
        file_spec = read_grid_file(resolve_grid_path(grid_file))
        for given, name in ((x_axis, file_spec["x"]), (y_axis, file_spec["y"])):
            if given is not None and given != name:
                raise GridError(
                    f"axes {x_axis} {y_axis} do not match the grid file's {file_spec['x']} {file_spec['y']}"
                )
        x_axis, y_axis = file_spec["x"], file_spec["y"]
    if x_axis is None or y_axis is None:
        raise GridError("name two axes (e.g. 'loopsweep grid alpha C') or a grid file with --grid")
    for a in (x_axis, y_axis):
        if a not in AXES:
            raise GridError(f"unknown axis {a!r}; choose from {', '.join(AXES)}")
    if x_axis == y_axis:
        raise GridError(f"the two axes must differ, got {x_axis} twice")
    axes = dict(file_spec["axes"])
    params = dict(file_spec["params"])
    for name in AXIS_OPTS:
        val = opts.get(name)
        if val is None:
            continue
        if name in (x_axis, y_axis):
            axes[name] = parse_axis(name, val)
        else:
            params[name] = _fixed_value(name, val)
    for name in (x_axis, y_axis):
        params.pop(name, None)
    for a in REQUIRED:
        if a not in (x_axis, y_axis) and a not in params:
            raise GridError(f"{a} is not an axis: give its value with --{a}")
    for name in ("nmode", "nx", "convention"):
        if opts.get(name) is not None:
            params[name] = opts[name]
    if opts.get("nmode") == "auto" and opts.get("nx") is None:
        params.pop("nx", None)  # --nmode auto over a grid file: every rung uses nx = 4·nmode
    if opts.get("no_closure"):
        params["closure"] = False
    sweep = dict(file_spec["sweep"])
    if opts.get("seeds") is not None:
        sweep["seeds"] = tuple(s.strip() for s in opts["seeds"].split(",") if s.strip())
    if opts.get("perturbation") is not None:
        sweep["perturbation"] = opts["perturbation"]
    if opts.get("max_passes") is not None:
        sweep["max_passes"] = opts["max_passes"]
    if opts.get("deflate"):
        sweep["deflate"] = True
    if opts.get("rtol") is not None:
        sweep["rtol"] = opts["rtol"]
    g = make_grid(x_axis, y_axis, axes, params, sweep, name=file_spec.get("name", ""))
    check_grid_size(g.shape[0] * g.shape[1], g.base.nmode, jobs, allow_large)
    if backend == "dask":
        executor = make_executor("dask", jobs, scheduler=scheduler)
        Store(output).check(g.config(), compare=compare_configs)  # a refused -o is refused before any cluster starts
        executor.check()  # dask missing, or no scheduler there: refused before the store is touched
        where = executor.describe()
    else:
        executor, where = make_executor("auto", jobs), f"{jobs} job(s)"

    with Store(output).open(g.config(), g.config_hash(), compare=compare_configs) as st:
        if st.finished:
            # a finished census copied without its journal: nothing to redo, nothing to lose
            click.echo(
                f"loopsweep grid: {output} is a complete census of this configuration "
                "(its journal is not here); nothing to do",
                err=True,
            )
            return _refine(refine, output, jobs, backend, scheduler, quiet, OK)
        nx, ny = g.shape
        if st.rebuilt:
            click.echo(f"loopsweep grid: {output} is damaged ({st.rebuilt}); rebuilding it from the journal", err=True)
        res = g.base.nmode if g.settings.rtol is None else f"auto (rtol {g.settings.rtol:g})"
        click.echo(
            f"loopsweep grid: {'growing' if st.grown else 'resuming' if st.resuming else 'starting'} "
            f"{g.x_axis} × {g.y_axis} = "
            f"{nx} × {ny} points, nmode={res}, convention={g.base.convention}, {where} "
            f"-> {output}",
            err=True,
        )
        if backend != "dask":  # a cluster's workers compile on their own machines
            _prepare_kernels(g)
        try:
            summ = Sweep(g, st.store, executor=executor, progress=None if quiet else Census()).run(
                started=st.started, journal=st.attempts
            )
        except KeyboardInterrupt as e:  # SIGINT, or SIGTERM (cli.main raises Terminated)
            hint = f"finished solves are kept in {st.store.journal} — rerun the same command to resume"
            raise Interrupted("grid", hint, e) from None
    click.echo(_summary(summ, output))
    code = run_status(summ.complete, summ.failures)
    if not summ.complete:
        return code
    return _refine(refine, output, jobs, backend, scheduler, quiet, code)


COMPILING = "loopsweep grid: compiling the numerical kernels (once per installation, ~30-60 s)..."


def _warm_marker() -> str | None:
    """The file that says "a grid solve has run with the kernels as they are now": it sits in
    numba's cache folder of core.kernels and names, in the file's name, the hash of the energy terms and
    the numba version, and, in its content, the size and mtime of every source file the compiled
    code comes from.  None if numba's cache cannot be located this way."""
    try:
        folder = kernels._terms_stamp._cache._cache_path
    except AttributeError:  # another numba's cache layout
        return None
    return os.path.join(folder, f"loopsweep-warm-{kernels.TERMS_HASH:x}-{kernels.numba.__version__}.txt")


def _sources_stamp() -> str:
    from ..core import sqp, terms

    files = (kernels.__file__, sqp.__file__, terms.__file__)
    return "\n".join(f"{os.path.basename(f)} {os.stat(f).st_size} {os.stat(f).st_mtime_ns}" for f in files)


def kernels_cached() -> bool:
    """True when a grid solve has already run with the current kernels (``_warm_marker`` holds
    the stamp of their sources now), so numba's on-disk cache holds what a worker's solve needs.

    The marker, not numba's own index files, is the test: some kernels are only ever compiled by
    paths a grid does not take (``kernels.augment``, the Python iteration's), so "every kernel
    indexed" stayed false and each run paid a solve in the parent (~0.5 s wall, measured on a
    2 × 2 grid); and reading it loads no machine code."""
    path = _warm_marker()
    try:
        with open(path) as f:  # type: ignore[arg-type]
            return f.read() == _sources_stamp()
    except (OSError, TypeError):
        return False


def _mark_warm() -> None:
    path = _warm_marker()
    if path is None:
        return
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        tmp = f"{path}.{os.getpid()}.tmp"
        with open(tmp, "w") as f:
            f.write(_sources_stamp())
        os.replace(tmp, path)
    except OSError:  # a read-only installation: numba then caches elsewhere, and we ask again next run
        pass


def _prepare_kernels(g) -> None:
    """With a cold cache: compile the kernels in this process with one solve at the grid's first
    point, saying so on stderr, before the workers start — they then load the cached machine code
    instead of each compiling it.  With a warm cache nothing is done here: loading the kernels in
    the parent too would cost every run ~0.5 s (measured on a 2 × 2 grid) for nothing."""
    if not kernels.active() or kernels_cached():
        return
    click.echo(COMPILING, err=True)
    core_solve(g.params(0, 0), g.settings.seeds[0], solver=g.settings.solver)
    _mark_warm()


STORE_SUFFIXES = (".parquet", ".pq")


def check_store_suffix(output: str) -> None:
    """A results store is Parquet: refuse an -o named as another format (``loopsweep export`` writes those)."""
    suffix = os.path.splitext(str(output))[1].lower()
    if suffix not in STORE_SUFFIXES:
        raise OutputError(
            f"-o {output}: a results store is Parquet, named *.parquet or *.pq, not *{suffix or ' (no suffix)'}; "
            "write the store, then `loopsweep export STORE -o X.csv|X.nc|X.parquet` for another format"
        )


def _refine(refine: bool, output, jobs, backend, scheduler, quiet, code: int) -> int:
    """``--refine``: the boundaries of the finished census (its exit status wins if not OK)."""
    if not refine:
        return code
    rc = run_boundaries(output, None, DEFAULT_TOL, DEFAULT_STEPS, True, jobs, backend, scheduler, quiet)
    return rc or code


class Census:
    """The whole run's progress, shown beside each pass's bar as ``census=ELAPSED of ~TOTAL``.

    TOTAL extrapolates the passes' sizes so far: once a pass is smaller than the one before,
    the passes still to come are taken to shrink by the same ratio r (a geometric tail,
    last·r/(1−r) more solves), at the mean time per solve of this run.  While the passes
    still grow (the first two, usually) no total is claimed, only the elapsed time.
    """

    def __init__(self, clock=time.monotonic):
        self.clock = clock
        self.t0 = clock()
        self.sizes: list[int] = []  # tasks of each pass so far
        self.before = 0  # tasks of the finished passes
        self.solved = 0  # solves run by this process (journaled tasks excluded)

    def __call__(self, total: int, initial: int, label: str) -> _Bar:
        """The engine's progress factory: one bar for the next pass."""
        if self.sizes:
            self.before += self.sizes[-1]
        self.sizes.append(total)
        return _Bar(self, total, initial, label)

    def expected_tasks(self) -> float | None:
        s = self.sizes
        if len(s) < 2 or s[-2] <= 0 or s[-1] >= s[-2]:
            return None
        r = s[-1] / s[-2]
        return sum(s) + s[-1] * r / (1 - r)

    def text(self, position: int) -> str:
        """``position``: tasks done in the current pass (journaled ones included)."""
        elapsed = self.clock() - self.t0
        out = _clock(elapsed)
        total = self.expected_tasks()
        if total is not None and self.solved > 0:
            left = max(0.0, total - self.before - position)
            out += f" of ~{_clock(elapsed + left * elapsed / self.solved)}"
        return out


def _clock(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class _Bar:
    """A tqdm bar per pass, for the engine's progress callback, with the whole run's ``Census``."""

    def __init__(self, census: Census, total: int, initial: int, label: str):
        self.census = census
        self.position = initial
        self.bar = tqdm(total=total, initial=initial, desc=label, unit="solve", leave=True, dynamic_ncols=True)

    def update(self, n: int, **info) -> None:
        self.position += n
        self.census.solved += n
        self.bar.update(n)
        self.bar.set_postfix(**info, census=self.census.text(self.position), refresh=False)

    def close(self, **info) -> None:
        self.bar.set_postfix(**info, census=self.census.text(self.position), refresh=False)
        self.bar.close()


def _summary(s, output) -> str:
    by_n = ", ".join(f"N={n}: {c}" for n, c in s.branches_by_N.items()) or "none"
    fails = ", ".join(f"{k} {v}" for k, v in sorted(s.failure_statuses.items()))
    census, check = s.solves_per_pass[: s.passes], s.solves_per_pass[s.passes :]
    lines = [
        f"{'complete' if s.complete else 'NOT complete (max passes reached)'}: {s.passes} pass(es), "
        f"{s.solves} solves in this run ({s.reused} reused from the journal), {s.wall_s:.1f} s",
        f"solves per pass: {', '.join(map(str, census))}"
        + (f"; resolution check: {sum(check)} solves" if check else ""),
        f"branches by N: {by_n}",
        f"saddles left: {s.saddles}   saddles escaped inside solves: {s.escapes}   "
        f"failures: {s.failures}{' (' + fails + ')' if fails else ''}"
        + (f"   warm starts stopped early as duplicates: {s.duplicates}" if s.duplicates else ""),
        "branches found by: "
        + ", ".join(f"{m} {s.found_by.get(m, 0)}" for m in ("seed", "neighbour", "deflation"))
        + (f"   (deflation: {s.deflation_passes} pass(es), {s.deflation_solves} solves)" if s.deflation_passes else ""),
        "resolution check of weakly stable branches: "
        + (", ".join(f"{k} {v}" for k, v in sorted(s.verified.items())) or "none needed"),
        s.ground_map,
        f"results: {output}",
    ]
    return "\n".join(lines)
