"""The ``loopsweep`` entry point; exit codes and error messages are decided here.

Exit status: 0 success, 1 a run that finished with failures it recorded (never used for
bad input), 2 bad input (one line on stderr naming the problem; nothing is written;
``loopsweep --debug ...`` shows the traceback instead), 130 interrupted.
"""

from __future__ import annotations

import os
import sys
import traceback
from itertools import takewhile

# Pin BLAS to one thread per process before numpy loads: problems of this size
# (≈200 unknowns) run 3-6x slower with two threads on two cores.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import click  # noqa: E402

from ..errors import LoopsweepError  # noqa: E402
from . import bench_cmd, flow_cmd, grid_cmd, plot_cmd, solve_cmd  # noqa: E402, F401 - each registers its command(s)
from .app import cli  # noqa: E402


def _debug(args: list[str]) -> bool:
    """--debug among the group's own options (the flags before the command name)."""
    return "--debug" in takewhile(lambda a: a.startswith("-"), args)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    try:
        rv = cli.main(args=args, prog_name="loopsweep", standalone_mode=False)
    except click.UsageError as e:
        click.echo(f"loopsweep: error: {e.format_message()}", err=True)
        return 2
    except click.ClickException as e:
        click.echo(f"loopsweep: error: {e.format_message()}", err=True)
        return e.exit_code
    except LoopsweepError as e:  # every user-facing failure: one line, exit 2
        if _debug(args):
            traceback.print_exc(file=sys.stderr)
        else:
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
