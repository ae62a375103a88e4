"""``loopsweep barriers``: the energy barrier between neighbouring branches at every point, resumable."""

from __future__ import annotations

import click

from ..errors import OK, Interrupted
from .app import cli
from .boundaries_cmd import executor_for
from .options import executor_options
from .progress import task_bar

# sweep.barriers, the state-file writer and tqdm are imported when the command runs: `--help`
# loads no numerics with this module


_Bar = task_bar("barriers", "pair")


def run_barriers(results, output, at, images, states, jobs, backend, scheduler, quiet) -> int:
    """Compute, print the summary (and write the saddles' state file); the exit status.

    Parameters
    ----------
    results, output : str or None
        The results store and the barriers file (None: the default name).
    at : str or None
        ``--at``: only that point.
    images : int
        Images of each string.
    states : str or None
        A state file to write the certified saddles to (``loopsweep show --state`` draws it).
    jobs : int
    backend : str
    scheduler : str or None
    quiet : bool
        No progress bar.

    Returns
    -------
    int
    """
    from ..sweep.barriers import compute, read_barriers, saddle_states
    from ..sweep.io.statefile import write_states

    ex = executor_for(backend, jobs, scheduler)
    try:
        s = compute(results, output, at=at, images=images, executor=ex, progress=None if quiet else _Bar)
    except KeyboardInterrupt as e:
        raise Interrupted("barriers", "finished pairs are journalled — rerun the same command to resume", e) from None
    by = ", ".join(f"{k} {v}" for k, v in sorted((s.by_status or {}).items()))
    click.echo(
        f"barriers: {s.tasks} pair(s) ({by or 'none'}); {s.solved} run, {s.reused} reused; "
        f"{s.wall_s:.1f} s -> {s.output}"
    )
    df, _ = read_barriers(s.output)
    for _, r in df.iterrows():
        click.echo(
            f"  ({r['x']:g}, {r['y']:g})  N {r['N_a']} -> {r['N_b']}  E {r['E_a']:.6f} / {r['E_b']:.6f}  "
            f"saddle {r['E_saddle']:.6f}  barrier {r['barrier_a']:.6f} / {r['barrier_b']:.6f}  {r['status']}"
        )
    if states is not None:
        sts = saddle_states(df[df["status"] == "certified"])
        if sts:
            write_states(states, sts)
            click.echo(f"{len(sts)} certified saddle(s) -> {states}")
    return OK


@cli.command()
@click.argument("results", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    default=None,
    type=click.Path(dir_okay=False),
    help="the barriers file  [default: RESULTS with .parquet replaced by .barriers.parquet]",
)
@click.option("--at", default=None, metavar="X=V,Y=V", help="only this point of the plane (e.g. alpha=1024,C=0.43)")
@click.option("--images", type=int, default=17, show_default=True, help="images of each string, ends included")
@click.option(
    "--states",
    default=None,
    type=click.Path(dir_okay=False),
    help="also write the certified saddles as a state file (draw with `loopsweep show --state`)",
)
@executor_options
@click.option("-q", "--quiet", is_flag=True, help="no progress bar")
def barriers(results, output, at, images, states, jobs, backend, scheduler, quiet):
    """Energy barriers between the ground state and each metastable branch at every point.

    At each point of RESULTS the lowest stable branch of every N is paired with the ground
    state; a minimum-energy path (string method) joins the two and its highest image is
    refined to a certified index-1 saddle.  One row per pair in OUTPUT (Parquet: the point,
    both branch uids, the barrier from each side, the saddle's energy and coefficients, the
    path's energies and interface counts, status); finished pairs are journalled in
    OUTPUT.journal/, so the same command resumes.

    \b
    Examples:
      loopsweep barriers aC.parquet                               # -> aC.barriers.parquet
      loopsweep barriers aC.parquet --at alpha=1024,C=0.43 -o table.barriers.parquet --states saddles.json

    Exit status: 0 done; 2 bad input (not a results store, an output of another kind, a bad
    --at); 130/143 interrupted.
    """
    return run_barriers(results, output, at, images, states, jobs, backend, scheduler, quiet)
