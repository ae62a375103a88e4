"""The ``loopsweep`` click group; every command module registers itself on it.

Exit statuses and their messages are mapped in ``loopsweep.errors`` alone (``exit_status``),
printed by ``loopsweep.cli.main``.
"""

from __future__ import annotations

import click

from .. import __version__
from ..errors import Terminated

__all__ = ["CONTEXT", "Terminated", "cli"]

CONTEXT = {"help_option_names": ["-h", "--help"], "show_default": True, "max_content_width": 100}


@click.group(context_settings=CONTEXT)
@click.version_option(__version__, prog_name="loopsweep")
@click.option("--debug", is_flag=True, help="on an error, show the full traceback instead of one line")
def cli(debug):
    """Phase diagrams of a closed elastic filament with a phase-separating coverage field.

    \b
    loopsweep solve  --alpha 1024 --C 0.43 --convention table   one point, every seed
    loopsweep grid   alpha C -o results.parquet                 a parameter plane (resumable)
    loopsweep plot   results.parquet -o figs/                   the paper's figures
    loopsweep show   results.parquet --at alpha=1024,C=0.43     the branches at one point
    loopsweep flow   --alpha 64 --C 0.43 --seed acorn           gradient-flow dynamics

    Model and method: Wang, Adhikari & Cates, "Coupling between phase separation and
    geometry on a closed elastic curve".  Run any command with --help for its options.
    """  # --debug is read by loopsweep.cli.main, which maps the errors
