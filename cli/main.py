"""The ``loopsweep`` command group; exit codes and error messages are decided here.

Exit status: 0 success, 1 a run that finished with failures it recorded (never used for
bad input), 2 bad input (one line on stderr naming the problem; nothing is written),
130 interrupted.
"""

from __future__ import annotations

import os

# Pin BLAS to one thread per process before numpy loads: problems of this size
# (≈200 unknowns) run 3-6x slower with two threads on two cores.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import click  # noqa: E402

from .. import __version__  # noqa: E402
from ..errors import LoopsweepError  # noqa: E402


class BadInput(click.ClickException):
    """Bad input from the user: reported as one line, exit status 2."""

    exit_code = 2


CONTEXT = {"help_option_names": ["-h", "--help"], "show_default": True, "max_content_width": 100}


@click.group(context_settings=CONTEXT)
@click.version_option(__version__, prog_name="loopsweep")
def cli():
    """Phase diagrams of a closed elastic filament with a phase-separating coverage field.

    \b
    loopsweep solve  --alpha 1024 --C 0.43 --convention table   one point, every seed
    loopsweep grid   alpha C -o results.parquet                 a parameter plane (resumable)
    loopsweep plot   results.parquet -o figs/                   the paper's figures
    loopsweep show   results.parquet --at alpha=1024,C=0.43     the branches at one point
    loopsweep flow   --alpha 64 --C 0.43 --seed acorn           gradient-flow dynamics

    Model and method: Wang, Adhikari & Cates, "Coupling between phase separation and
    geometry on a closed elastic curve".  Run any command with --help for its options.
    """


def _register() -> None:
    from . import solve_cmd  # noqa: F401

    for name in ("grid_cmd", "plot_cmd", "flow_cmd"):
        try:
            __import__(f"{__package__}.{name}")
        except ModuleNotFoundError as e:  # a command still being written
            if e.name != f"{__package__}.{name}":
                raise


def main(argv: list[str] | None = None) -> int:
    _register()
    try:
        rv = cli.main(args=argv, prog_name="loopsweep", standalone_mode=False)
    except click.UsageError as e:
        click.echo(f"loopsweep: error: {e.format_message()}", err=True)
        return 2
    except click.ClickException as e:
        click.echo(f"loopsweep: error: {e.format_message()}", err=True)
        return e.exit_code
    except LoopsweepError as e:  # every user-facing failure: one line, exit 2
        click.echo(f"loopsweep: error: {e}", err=True)
        return 2
    except click.exceptions.Abort:
        click.echo("loopsweep: interrupted", err=True)
        return 130
    except click.exceptions.Exit as e:
        return e.exit_code
    except KeyboardInterrupt:
        click.echo("loopsweep: interrupted", err=True)
        return 130
    return rv if isinstance(rv, int) else 0

