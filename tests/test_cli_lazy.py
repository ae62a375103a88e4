"""The command group loads a command's module only when the command is used: its table of
commands (cli/app.py ``COMMANDS``) names every command and its summary as the command says it."""

import json
import subprocess
import sys

import click
import pytest

from loopsweep.cli.app import COMMANDS, cli
from loopsweep.cli.main import main


def test_every_command_is_in_the_table_with_its_own_summary():
    ctx = click.Context(cli)
    for name, (module, summary) in COMMANDS.items():
        cmd = cli.get_command(ctx, name)
        assert cmd is not None, name
        assert cmd.callback.__module__ == f"loopsweep.cli.{module}"
        assert cmd.get_short_help_str(10**6) == summary, name
    assert set(cli.commands) == set(COMMANDS)  # no command registered outside the table


def _modules_after(args):
    code = (
        "import json, sys, contextlib, io\n"
        "from loopsweep.cli.main import main\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
        f"    rc = main({args!r})\n"
        "print(json.dumps([rc, sorted(sys.modules)]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=True)
    rc, mods = json.loads(out.stdout.strip().splitlines()[-1])
    return rc, set(mods)


def test_the_group_help_imports_no_numerics():
    rc, mods = _modules_after(["--help"])
    assert rc == 0
    assert not {"numpy", "pandas", "numba", "scipy", "loopsweep.cli.solve_cmd"} & mods


@pytest.mark.parametrize("name", ["solve", "grid"])
def test_a_command_imports_neither_plotting_nor_the_others_modules(name):
    rc, mods = _modules_after([name, "--help"])
    assert rc == 0
    assert f"loopsweep.cli.{COMMANDS[name][0]}" in mods
    assert "matplotlib" not in mods and "loopsweep.cli.plot_cmd" not in mods


def test_an_unknown_command_is_refused():
    assert main(["nosuchcommand"]) == 2


@pytest.mark.parametrize("name", ["plot", "show"])
def test_the_figure_commands_help_imports_no_numerics(name):
    """plot and show list the figure registry (loopsweep.plots, lazy) without loading a figure module."""
    rc, mods = _modules_after([name, "--help"])
    assert rc == 0 and "loopsweep.cli.plot_cmd" in mods and "loopsweep.plots" in mods
    assert not {"numpy", "pandas", "numba", "scipy", "matplotlib", "loopsweep.plots.phase"} & mods
