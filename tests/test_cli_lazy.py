"""The command group loads a command's module only when the command is used: its table of
commands (cli/app.py ``COMMANDS``) names every command and its summary as the command says it;
a command's ``--help`` imports none of the numerics (a structural check on ``sys.modules``, never
a wall time), and the values the help copies from heavy modules (cli/helptext.py) are theirs."""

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


HEAVY = ("numba", "scipy", "pandas", "pyarrow", "matplotlib")


# the two commands whose modules are made lazy on another branch of the same change
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_a_commands_help_imports_no_numerics(name):
    rc, mods = _modules_after([name, "--help"])
    assert rc == 0
    assert f"loopsweep.cli.{COMMANDS[name][0]}" in mods  # the help was the command's own
    loaded = sorted(m for m in mods if m.split(".")[0] in HEAVY)
    assert not loaded, f"`loopsweep {name} --help` imported " + ", ".join(loaded[:8])


def test_the_check_sees_a_heavy_import():
    """The same subprocess check reports SciPy when a command does load it: flow from a seed
    builds its start (core.seeds, SciPy) before it refuses the -o in a missing folder."""
    args = ["flow", "--alpha", "64", "--C", "0.43", "--seed", "acorn", "-o", "/nonexistent/x.parquet"]
    rc, mods = _modules_after(args)
    assert rc == 2
    assert "scipy" in mods


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_a_commands_help_imports_neither_numpy_nor_tqdm(name):
    """NumPy (0.1-0.2 s) and tqdm stay out of a command's --help as well: the parameter table
    checks NumPy scalars without importing NumPy, and the progress bars load when they run."""
    rc, mods = _modules_after([name, "--help"])
    assert rc == 0
    assert not {"numpy", "tqdm"} & mods


def test_the_help_values_are_the_values_of_their_modules():
    from dataclasses import fields

    from loopsweep.cli import helptext as h
    from loopsweep.core.auto import LADDER
    from loopsweep.core.seeds import PROFILES, SEED_NAMES, START_SEEDS, seed_help
    from loopsweep.core.solve import SOLVERS
    from loopsweep.core.solvers import solver_help
    from loopsweep.sweep import bench, boundaries
    from loopsweep.sweep.grid import DEFAULT_RTOL, SweepSettings
    from loopsweep.sweep.io.boundaries import KINDS

    assert (h.SEED_NAMES, h.PROFILES, h.SEED_HELP) == (SEED_NAMES, PROFILES, seed_help())
    assert h.START_SEEDS == START_SEEDS
    assert (h.SOLVERS, h.SOLVER_HELP) == (SOLVERS, solver_help())
    assert (h.LADDER, h.DEFAULT_RTOL) == (LADDER, DEFAULT_RTOL)
    assert h.SWEEP_DEFAULTS == {f.name: f.default for f in fields(SweepSettings)}
    assert (h.BENCH_SCENES, h.BENCH_NMODES, h.BENCH_SEEDS) == (tuple(bench.SCENES), bench.NMODES, bench.SEEDS)
    assert (h.BOUNDARY_TOL, h.BOUNDARY_STEPS, h.BOUNDARY_KINDS) == (
        boundaries.DEFAULT_TOL,
        boundaries.DEFAULT_STEPS,
        KINDS,
    )


@pytest.mark.parametrize("package", ["loopsweep.core", "loopsweep.core.flow"])
def test_a_lazy_package_exports_what_it_lists(package):
    """Every name of the package's ``__all__`` resolves (from its submodule, on first use)."""
    import importlib

    mod = importlib.import_module(package)
    assert set(mod.__all__) == set(mod._EXPORTS)
    for name in mod.__all__:
        assert getattr(mod, name) is not None, name
    with pytest.raises(AttributeError):
        mod.no_such_name  # noqa: B018


def test_the_core_function_solve_is_not_shadowed_by_its_module():
    """``loopsweep.core.solve`` is the function, whether or not the submodule of that name has
    been imported (the import system binds submodules on their package)."""
    code = (
        "import inspect\n"
        "from loopsweep.core.solve import SOLVERS  # binds the submodule on the package\n"
        "import loopsweep.core as c\n"
        "print(inspect.isfunction(c.solve))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=True)
    assert out.stdout.split() == ["True"]


def test_an_unknown_command_is_refused():
    assert main(["nosuchcommand"]) == 2


@pytest.mark.parametrize("name", ["plot", "show"])
def test_the_figure_commands_help_imports_no_numerics(name):
    """plot and show list the figure registry (loopsweep.plots, lazy) without loading a figure module."""
    rc, mods = _modules_after([name, "--help"])
    assert rc == 0 and "loopsweep.cli.plot_cmd" in mods and "loopsweep.plots" in mods
    assert not {"numpy", "pandas", "numba", "scipy", "matplotlib", "loopsweep.plots.phase"} & mods
