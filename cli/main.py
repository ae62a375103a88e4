"""The ``loopsweep`` entry point: runs a command, prints the one line and returns the status
that ``loopsweep.errors.exit_status`` maps its ending to (the table of statuses is there):
0 done, 1 a run that did not fully succeed on fine input, 2 bad input, 130 SIGINT, 143 SIGTERM.
"""

from __future__ import annotations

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

from ..errors import OK, LoopsweepError, Terminated, exit_status  # noqa: E402
from .app import cli  # noqa: E402 - loads each command's module when the command is used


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
    except click.exceptions.Abort as e:  # click's KeyboardInterrupt (or EOF at a prompt)
        return _report(e if isinstance(e.__cause__, KeyboardInterrupt) else KeyboardInterrupt(), args)
    except (Exception, KeyboardInterrupt) as e:
        return _report(e, args)
    return rv if isinstance(rv, int) else OK


def _report(e: BaseException, args: list[str]) -> int:
    """The status of ``e`` (``exit_status``) with its one line on stderr; ``--debug`` shows the
    traceback instead; an exception no status is mapped to (a bug) is raised as it is."""
    status = exit_status(e)
    if status is None:
        raise e
    code, line = status
    if _debug(args) and isinstance(e, (LoopsweepError, OSError)):
        traceback.print_exception(e, file=sys.stderr)
    elif line:
        click.echo(line, err=True)
    return code
