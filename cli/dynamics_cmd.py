"""``loopsweep dynamics``: the gradient flow from several starts at every point of a plane, resumable.

A command of its own rather than ``grid --method flow``: its output is not a branch census (one
row per point and start, not per branch; saddles and unfinished flows are rows too), it needs a
census to be checked against, and its options (starts, time limit, reaction) are not a
minimiser's.  Light at import: click alone at module level, the numerics inside the command.
"""

from __future__ import annotations

import click

from ..errors import OK, Interrupted
from .app import cli
from .progress import task_bar

# the axes of a plane (core.params.AXES; tests/test_dynamics.py checks the two agree) — named
# here so that --help imports no numerics
AXES = ("alpha", "beta", "eps", "kappa0", "m", "C", "dbend", "area")
DEFAULT_STARTS = "noisy:4,acorn,peanut"


def _axis_options(f):
    for name in reversed(AXES):
        f = click.option(
            f"--{name}",
            name,
            type=str,
            default=None,
            help=f"{name}: axis values if swept (e.g. 1:1024:11:log, 0.1,0.5), else its fixed value",
        )(f)
    return f


_Bar = task_bar("dynamics", "flow")


def census_name(output: str) -> str:
    """The default census of a dynamics file: ``aCdyn.parquet`` → ``aCdyn.census.parquet``.

    Parameters
    ----------
    output : str

    Returns
    -------
    str
    """
    return output[: -len(".parquet")] + ".census.parquet" if output.endswith(".parquet") else output + ".census.parquet"


@cli.command()
@click.argument("x_axis", required=False, metavar="X")
@click.argument("y_axis", required=False, metavar="Y")
@click.option("--grid", "grid_file", default=None, metavar="FILE|NAME", help="a TOML grid file or a built-in grid")
@_axis_options
@click.option("--nmode", type=int, default=None, help="Fourier modes per field  [default: the grid's]")
@click.option("--nx", type=int, default=None, help="quadrature points  [default: 4 × nmode]")
@click.option("--convention", type=click.Choice(["equations", "table"]), default=None, help="energy convention")
@click.option(
    "--starts",
    default=DEFAULT_STARTS,
    show_default=True,
    help="the starts at every point: noisy:K (the near-uniform state with K perturbation seeds 0..K-1), "
    "acorn, peanut, polygon (sharp 1/2/3-domain profiles), circle (the relaxed uniform state)",
)
@click.option("--noise", type=float, default=0.01, show_default=True, help="std of the noisy start's c-mode noise")
@click.option(
    "--react",
    type=float,
    default=0.0,
    show_default=True,
    help="rate k of the reaction −k(c − C) in the c equation (0: the gradient flow; > 0: no energy, "
    "no certificate, no census match)",
)
@click.option("--t-end", type=float, default=50.0, show_default=True, help="time limit of each flow")
@click.option(
    "--t-scale",
    type=click.Choice(["none", "alpha"]),
    default="none",
    show_default=True,
    help="alpha: the time limit at a point is t-end·alpha-ref/α (the slow time scale goes like 1/α)",
)
@click.option(
    "--alpha-ref", type=float, default=64.0, show_default=True, help="the α at which --t-scale alpha gives t-end"
)
@click.option("--tol", type=float, default=1e-4, show_default=True, help="local-error tolerance of the time steps")
@click.option(
    "--stat-tol", type=float, default=1e-10, show_default=True, help="stationary: |dE/dt| ≤ stat-tol·max(1,|E|) ..."
)
@click.option("--vel-tol", type=float, default=1e-7, show_default=True, help="... and the RMS velocity ≤ vel-tol")
@click.option("--max-steps", type=int, default=20000, show_default=True, help="steps per flow at most")
@click.option(
    "--census",
    default=None,
    type=click.Path(dir_okay=False),
    help="a results store of the same grid to match endpoints against  "
    "[default: the minimisation census of this grid, run (or resumed) into OUTPUT's .census.parquet]",
)
@click.option(
    "-o",
    "--output",
    default="dynamics.parquet",
    show_default=True,
    type=click.Path(dir_okay=False),
    help="the dynamics file (a rerun of the same command resumes it)",
)
@click.option(
    "--plot",
    "plot_file",
    default=None,
    type=click.Path(dir_okay=False),
    help="also draw the basin and kinetic-trapping maps (plots/basins.py) to this PNG",
)
@click.option("-j", "--jobs", type=int, default=2, show_default=True, help="worker processes")
@click.option("--backend", type=click.Choice(["loky", "dask"]), default="loky", show_default=True)
@click.option("--scheduler", default=None, metavar="ADDRESS", help="dask scheduler address (with --backend dask)")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar")
def dynamics(
    x_axis,
    y_axis,
    grid_file,
    nmode,
    nx,
    convention,
    starts,
    noise,
    react,
    t_end,
    t_scale,
    alpha_ref,
    tol,
    stat_tol,
    vel_tol,
    max_steps,
    census,
    output,
    plot_file,
    jobs,
    backend,
    scheduler,
    quiet,
    **axes,
):
    """Map which state the gradient flow reaches from each start over a plane.

    At every point of the grid (as `loopsweep grid` takes it) the flow runs from each start
    until stationary (|dE/dt| and the RMS velocity below tolerances) or --t-end; the end
    state's N is classified, the state polished by Newton and certified, and matched to a
    branch of the census (same N, energy within the census's tolerance 1e-5).  One row per
    point and start in OUTPUT (Parquet); every finished batch is journalled in
    OUTPUT.journal/, so the same command resumes and an interrupted run loses nothing.

    \b
    Examples:
      loopsweep dynamics alpha C --eps 0.05 -o aCdyn.parquet
      loopsweep dynamics alpha C --alpha 16,64 --C 0.3,0.5 --nmode 16 --starts noisy:2,acorn
      loopsweep dynamics alpha C --eps 0.05 --census aC.parquet --plot basins.png -o aCdyn.parquet

    Exit status: 0 done; 2 bad input; 130/143 interrupted.
    """
    from .. import api
    from ..core.params import Params
    from ..errors import GridError
    from ..sweep import dynamics as dyn
    from ..sweep.executors import make_executor

    if not output.endswith((".parquet", ".pq")):
        raise GridError(f"-o {output}: the dynamics file is Parquet, named *.parquet")
    start_list = dyn.parse_starts(starts)
    if t_scale == "alpha" and not alpha_ref > 0:  # NaN too
        raise GridError(f"--alpha-ref must be > 0, got {alpha_ref:g}")
    settings = dyn.check_settings(
        {
            "t_end": t_end,
            "t_alpha_ref": alpha_ref if t_scale == "alpha" else 0.0,
            "noise": noise,
            "react": react,
            "tol": tol,
            "stat_dE": stat_tol,
            "stat_vel": vel_tol,
            "max_steps": max_steps,
        }
    )
    api.check_executor(jobs, backend, scheduler)
    overrides = {k: v for k, v in axes.items() if v is not None}
    overrides.update({k: v for k, v in (("nmode", nmode), ("nx", nx), ("convention", convention)) if v is not None})
    # the flows integrate at one N_mode per grid: without --nmode, the grid file's or Params' 32
    g = api.grid_from(x_axis, y_axis, file=grid_file, nmode_default=Params.nmode, **overrides)

    def executor():
        if backend == "dask":
            ex = make_executor("dask", jobs, scheduler=scheduler)
            ex.check()
            return ex
        return make_executor("auto", jobs)

    say = (lambda line: None) if quiet else (lambda line: click.echo(f"loopsweep dynamics: {line}", err=True))
    try:
        if census is None and react == 0:
            census = census_name(output)
            say(f"the minimisation census of this grid -> {census}")
            api.run_store(g, census, jobs=jobs, backend=backend, scheduler=scheduler, notify=say)
        nx_, ny_ = g.shape
        say(f"{g.x_axis} × {g.y_axis} = {nx_} × {ny_} points × {len(start_list)} starts, {jobs} job(s) -> {output}")
        summ = dyn.run(
            g.spec,
            output,
            start_list,
            settings,
            census if react == 0 else None,
            executor=executor(),
            progress=None if quiet else _Bar,
        )
    except KeyboardInterrupt as e:  # SIGINT, or SIGTERM (cli.main raises Terminated)
        raise Interrupted("dynamics", f"finished flows are kept in {output}.journal — rerun to resume", e) from None
    by = ", ".join(f"{k} {summ.by_status[k]}" for k in dyn.STATUSES if k in summ.by_status)
    click.echo(
        f"dynamics: {summ.tasks} flows ({by}); {summ.solved} run, {summ.reused} reused; "
        f"{summ.wall_s:.1f} s -> {summ.output}"
    )
    if plot_file:
        from ..plots.basins import basin_figure

        df, meta = dyn.read_dynamics(output)
        basin_figure(df, meta).savefig(plot_file, dpi=120)
        click.echo(f"wrote {plot_file}")
    return OK
