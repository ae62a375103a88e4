"""The ``loopsweep`` click group; every command module registers itself on it.

The group loads a command's module only when that command runs or its help is shown
(``LazyGroup``): ``loopsweep --help`` imports click alone, and ``loopsweep solve`` never
imports pandas or the plotting code.  The commands' one-line summaries for the group's help
are in ``COMMANDS`` (tests/test_cli_lazy.py checks them against the commands' docstrings).

Exit statuses and their messages are mapped in ``loopsweep.errors`` alone (``exit_status``),
printed by ``loopsweep.cli.main``.
"""

from __future__ import annotations

import importlib

import click

from .. import __version__
from ..errors import Terminated

__all__ = ["COMMANDS", "CONTEXT", "LazyGroup", "Terminated", "cli"]

CONTEXT = {"help_option_names": ["-h", "--help"], "show_default": True, "max_content_width": 100}


# command -> (the module that defines it, the first line of its docstring)
COMMANDS = {
    "barriers": ("barriers_cmd", "Energy barriers between the ground state and each metastable branch at every point."),
    "bench": (
        "bench_cmd",
        "Speed against error: median wall time, iterations, KKT, E_error and the true error.",
    ),
    "boundaries": ("boundaries_cmd", "Locate the phase boundaries of a complete census below the grid spacing."),
    "dynamics": ("dynamics_cmd", "Map which state the gradient flow reaches from each start over a plane."),
    "export": ("export_cmd", "Write a results store as CSV, NetCDF (xarray) or plain Parquet."),
    "flow": (
        "flow_cmd",
        "Integrate the coupled h, κ, c gradient flow (paper eqs. evolution_gkc, vt_vn).",
    ),
    "grid": ("grid_cmd", "Map every metastable branch over a plane of two parameters X, Y."),
    "grids": (
        "grids_cmd",
        "The built-in grids (run one with `loopsweep grid --grid NAME`): name, axes, size, "
        "energy convention, N_mode, and what it is.",
    ),
    "info": (
        "info_cmd",
        "What the results store STORE holds: its configuration, how far the run got, the branches "
        "by N, failures by status, the resolution check, versions and times.",
    ),
    "plot": ("plot_cmd", "Draw the paper's figures from a results store (no re-solving)."),
    "show": ("plot_cmd", "The branches at one point, as in the paper's Fig. metastables."),
    "solve": ("solve_cmd", "Minimise the energy at one parameter point from each seed."),
}


class LazyGroup(click.Group):
    """A click group that imports ``cli/<module>.py`` of ``COMMANDS`` when the command is
    looked up (to run it or show its help), and lists the commands from the table."""

    def list_commands(self, ctx):
        return sorted(set(COMMANDS) | set(self.commands))

    def get_command(self, ctx, cmd_name):
        if cmd_name not in self.commands and cmd_name in COMMANDS:
            importlib.import_module(f"{__package__}.{COMMANDS[cmd_name][0]}")  # registers it on the group
        return self.commands.get(cmd_name)

    def format_commands(self, ctx, formatter):
        """The command list of ``--help`` from the table, shortened as click shortens a command's help."""
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            if name in COMMANDS:
                rows.append((name, click.Command(name, help=COMMANDS[name][1]).get_short_help_str(limit)))
            else:  # registered without an entry in the table (a test's or a plug-in's command)
                rows.append((name, self.commands[name].get_short_help_str(limit)))
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings=CONTEXT)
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
