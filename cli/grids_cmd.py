"""``loopsweep grids``: the built-in grids, one line each."""

from __future__ import annotations

import json

import click

from ..errors import OK
from .app import cli


@cli.command()
@click.option("--json", "as_json", is_flag=True, help="the same as a JSON list")
def grids(as_json):
    """The built-in grids (run one with `loopsweep grid --grid NAME`): name, axes, size,
    energy convention, N_mode, and what it is."""
    from ..sweep.io.info import builtin_grid_infos  # the store and grid readers: when the command runs

    rows = builtin_grid_infos()
    if as_json:
        click.echo(json.dumps(rows, indent=1))
        return OK
    w = max(len(r["name"]) for r in rows)
    for r in rows:
        axes = f"{r['x']} × {r['y']}"
        size = f"{r['x_count']} × {r['y_count']} = {r['size']}"
        click.echo(
            f"{r['name']:<{w}}  {axes:<11}  {size:<14}  {r['convention']:<9}  nmode {r['nmode']:<3}  {r['description']}"
        )
    return OK
