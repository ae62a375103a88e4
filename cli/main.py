"""The ``loopsweep`` entry point; exit codes and error messages are decided here.

Exit status: 0 success; 1 a run that did not fully succeed although its input was fine: a grid
that finished with failed solves or without a fixed point, a `solve` in which every seed
failed, or a run stopped by its environment (a worker killed, the disk full: ``RunError``;
what was journalled is kept and the same command resumes); 2 bad input (one line on stderr
naming the problem; nothing is written; ``loopsweep --debug ...`` shows the traceback
instead); 130 interrupted by SIGINT, 143 by SIGTERM (both with one line saying how to resume).
"""

from __future__ import annotations

import errno
import os
import signal
import sys
import threading
import traceback
from itertools import takewhile

# Pin BLAS to one thread per process before numpy loads: problems of this size
# (≈200 unknowns) run 3-6x slower with two threads on two cores.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import click  # noqa: E402

from ..errors import LoopsweepError  # noqa: E402
from . import (  # noqa: E402, F401 - each registers its command(s)
    bench_cmd,
    boundaries_cmd,
    flow_cmd,
    grid_cmd,
    grids_cmd,
    info_cmd,
    plot_cmd,
    solve_cmd,
)
from .app import Terminated, cli  # noqa: E402

# a full disk or a file-size limit (`ulimit -f`): the run's own fault, not the input's
DISK_FULL = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT}


def _debug(args: list[str]) -> bool:
    """--debug among the group's own options (the flags before the command name)."""
    return "--debug" in takewhile(lambda a: a.startswith("-"), args)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    if threading.current_thread() is not threading.main_thread():  # signals go to the main thread only
        return _main(args)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return _main(args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _terminate(signum, frame):
    """SIGTERM: unwind like Ctrl-C (commands catch KeyboardInterrupt to say how to resume)."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second TERM must not break the unwinding
    raise Terminated()


def _main(args: list[str]) -> int:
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
        return getattr(e, "exit_code", 2)
    except OSError as e:
        if e.errno not in DISK_FULL or _debug(args):
            raise
        where = f" writing {e.filename}" if e.filename else ""
        click.echo(
            f"loopsweep: error: {os.strerror(e.errno)}{where}; every finished write is kept (a results "
            "store's journal included): free some space and rerun the same command",
            err=True,
        )
        return 1
    except Terminated:
        click.echo("loopsweep: terminated", err=True)
        return 143
    except click.exceptions.Abort as e:  # click turns KeyboardInterrupt into Abort
        if isinstance(e.__cause__, Terminated):
            click.echo("loopsweep: terminated", err=True)
            return 143
        click.echo("loopsweep: interrupted", err=True)
        return 130
    except click.exceptions.Exit as e:
        return e.exit_code
    except KeyboardInterrupt:
        click.echo("loopsweep: interrupted", err=True)
        return 130
    return rv if isinstance(rv, int) else 0
