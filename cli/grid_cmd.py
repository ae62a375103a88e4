"""``loopsweep grid``: the branch census of a parameter plane, resumable."""

from __future__ import annotations

import time

import click

from ..core.params import AXES, PARAM
from ..errors import OK, Interrupted, run_status
from .app import cli
from .options import NMODE_AUTO_HELP, POINT, RTOL_HELP, NModeType, allow_large_option, executor_options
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
@click.option(
    "--nmode",
    type=NModeType(),
    default=None,
    help=f"{NMODE_AUTO_HELP}  [default: the grid file's (the built-in ones pin 32, the paper's), else auto]",
)
@click.option("--rtol", type=float, default=None, help=RTOL_HELP)
@click.option("--nx", type=int, default=None, help="quadrature points, with a fixed --nmode  [default: 4·nmode]")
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
    from .. import api  # the numerics load when the command runs, not for --help

    overrides = {name: opts.get(name) for name in AXIS_OPTS}
    for name in ("nmode", "nx", "convention", "perturbation", "max_passes", "rtol"):
        overrides[name] = opts.get(name)
    if opts.get("no_closure"):
        overrides["closure"] = False
    if opts.get("seeds") is not None:
        overrides["seeds"] = tuple(s.strip() for s in opts["seeds"].split(",") if s.strip())
    if opts.get("deflate"):
        overrides["deflate"] = True
    api.check_store_name(output)  # before the grid file is read, as always
    api.check_executor(jobs, backend, scheduler)
    g = api.grid_from(x_axis, y_axis, file=grid_file, **overrides)
    try:
        summ = api.run_store(
            g,
            output,
            jobs=jobs,
            backend=backend,
            scheduler=scheduler,
            progress=None if quiet else Census(),
            notify=lambda line: click.echo(f"loopsweep grid: {line}", err=True),
            allow_large=allow_large,
        )
    except KeyboardInterrupt as e:  # SIGINT, or SIGTERM (cli.main raises Terminated)
        hint = f"finished solves are kept in {output}.journal — rerun the same command to resume"
        raise Interrupted("grid", hint, e) from None
    if summ is None:  # the store was already a complete census of this grid
        return _refine(refine, output, jobs, backend, scheduler, quiet, OK)
    click.echo(_summary(summ, output))
    code = run_status(summ.complete, summ.failures)
    if not summ.complete:
        return code
    return _refine(refine, output, jobs, backend, scheduler, quiet, code)


def __getattr__(name: str):
    """``Sweep``: the engine's class, loaded on first use (tests patch ``grid_cmd.Sweep.run``)."""
    if name == "Sweep":
        from ..sweep.engine import Sweep

        return Sweep
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _refine(refine: bool, output, jobs, backend, scheduler, quiet, code: int) -> int:
    """``--refine``: the boundaries of the finished census (its exit status wins if not OK)."""
    if not refine:
        return code
    from ..sweep.boundaries import DEFAULT_STEPS, DEFAULT_TOL
    from .boundaries_cmd import run_boundaries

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
        from tqdm import tqdm  # when a bar runs: `grid --help` does not load it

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
        "resolution check (fragile certificates re-checked at 2× N_mode): "
        + (", ".join(f"{k} {v}" for k, v in sorted(s.verified.items())) or "none needed"),
        s.ground_map,
        f"results: {output}",
    ]
    return "\n".join(lines)
