"""``loopsweep boundaries``: phase boundaries and metastability limits between grid points, resumable."""

from __future__ import annotations

from typing import TYPE_CHECKING

import click

from ..errors import OK, GridError, Interrupted
from .app import cli
from .helptext import BOUNDARY_KINDS as KINDS
from .helptext import BOUNDARY_STEPS as DEFAULT_STEPS
from .helptext import BOUNDARY_TOL as DEFAULT_TOL
from .options import allow_large_option, executor_options
from .progress import task_bar

# Continuation steps across one segment: each is a solve (~0.05-0.5 s), and every segment of the
# census's boundaries takes them all before it bisects; the default is 4, and 1000 steps already
# put a segment's steps 250 times closer together than the default's.
MAX_STEPS = 1000

if TYPE_CHECKING:
    from ..sweep.boundaries import BoundarySummary

# sweep.boundaries, the executors and tqdm are imported when the command runs: `--help` (and
# `grid`, which imports run_boundaries from here) loads no numerics with this module


_Bar = task_bar("boundaries", "segment")


def executor_for(backend: str, jobs: int, scheduler: str | None):
    """The executor of ``--backend``/``--jobs``/``--scheduler`` (as ``loopsweep grid`` makes it).

    Parameters
    ----------
    backend : str
        "loky" or "dask".
    jobs : int
        Worker processes.
    scheduler : str or None
        A dask scheduler address.

    Returns
    -------
    Executor
    """
    if jobs < 1:
        raise GridError(f"--jobs must be >= 1, got {jobs}")
    if scheduler is not None and backend != "dask":
        raise GridError("--scheduler needs --backend dask")
    from ..sweep.executors import make_executor

    if backend == "dask":
        ex = make_executor("dask", jobs, scheduler=scheduler)
        ex.check()
        return ex
    return make_executor("auto", jobs)


def summary_line(s: BoundarySummary) -> str:
    """The one-line summary: rows by kind, tasks run and reused, wall time, the file.

    Parameters
    ----------
    s : BoundarySummary

    Returns
    -------
    str
    """
    kinds = ", ".join(f"{k} {s.rows_by_kind.get(k, 0)}" for k in KINDS)
    what = "nothing to do (complete)" if s.nothing_to_do else f"{s.solved} segment task(s) run, {s.reused} reused"
    n = sum(s.rows_by_kind.values())
    return f"boundaries: {n} rows ({kinds}); {s.tasks} tasks: {what}; {s.wall_s:.1f} s -> {s.output}"


def run_boundaries(results, output, tol, steps, metastable, jobs, backend, scheduler, quiet) -> int:
    """Locate, print the summary; the exit status (``OK``; an interrupt raises ``Interrupted``).

    Parameters
    ----------
    results, output : str or None
        The results file and the boundaries file (None: the default name).
    tol : float
    steps : int
    metastable : bool
    jobs : int
    backend : str
    scheduler : str or None
    quiet : bool
        No progress bar.

    Returns
    -------
    int
    """
    from ..sweep.boundaries import locate

    ex = executor_for(backend, jobs, scheduler)
    try:
        s = locate(
            results, output, tol=tol, steps=steps, metastable=metastable, executor=ex, progress=None if quiet else _Bar
        )
    except KeyboardInterrupt as e:  # SIGINT, or SIGTERM (cli.main raises Terminated)
        raise Interrupted(
            "boundaries", "finished segments are journalled — rerun the same command to resume", e
        ) from None
    click.echo(summary_line(s))
    return OK


TOL_HELP = (
    "tolerance of every located point in the segment parameter s (relative to the segment's length; in log α for α)"
)
STEPS_HELP = "continuation steps across a segment before bisection"


@cli.command()
@click.argument("results", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    default=None,
    type=click.Path(dir_okay=False),
    help="the boundaries file  [default: RESULTS with .parquet replaced by .boundaries.parquet]",
)
@click.option("--tol", type=float, default=DEFAULT_TOL, show_default=True, help=TOL_HELP)
@click.option("--steps", type=int, default=DEFAULT_STEPS, show_default=True, help=STEPS_HELP)
@click.option(
    "--metastable/--no-metastable",
    default=True,
    show_default=True,
    help="also locate the existence limits of metastable branches (a branch with no branch of its N at a neighbour)",
)
@executor_options
@click.option("-q", "--quiet", is_flag=True, help="no progress bar")
@allow_large_option
def boundaries(results, output, tol, steps, metastable, jobs, backend, scheduler, quiet, allow_large):
    """Locate the phase boundaries of a complete census below the grid spacing.

    For every pair of neighbouring grid points whose ground-state N differ, both
    ground-state branches are continued along the segment between them and the energy
    crossing (or the stability limit of the branch that stops being a minimum first) is
    located to --tol.  With --metastable, also where each metastable branch that has no
    branch of its N at a neighbour ends.  One row per located point in OUTPUT (Parquet;
    columns in README); finished segments are journalled in OUTPUT.journal/, so the same
    command resumes and an interrupted run loses nothing.

    \b
    Examples:
      loopsweep boundaries aC.parquet                  # -> aC.boundaries.parquet
      loopsweep boundaries aC.parquet --tol 1e-5 -o aC.fine.boundaries.parquet

    Exit status: 0 done; 2 bad input (not a complete census, an output of another kind);
    130/143 interrupted.
    """
    check_steps(steps, allow_large)
    return run_boundaries(results, output, tol, steps, metastable, jobs, backend, scheduler, quiet)


def check_steps(steps: int, allow_large: bool) -> None:
    """Refuse, before the results file is read, more than ``MAX_STEPS`` continuation steps
    across a segment (each step is a solve) unless ``allow_large``.

    Raises
    ------
    GridError
    """
    if steps > MAX_STEPS and not allow_large:
        raise GridError(
            f"--steps {steps} is above the cap of {MAX_STEPS} continuation steps per segment (each step is a "
            "solve, every segment takes them all before bisecting); pass --allow-large to run them anyway"
        )
