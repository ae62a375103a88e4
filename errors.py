"""The one family of user-facing errors, and the one mapping of outcomes to exit statuses.

Every failure that is the user's to fix — a parameter out of range, a malformed grid
file, a store or state file that is corrupt or of another kind, a grid value that names
no point, a figure that cannot be drawn — raises a subclass of :class:`LoopsweepError`.

Exit statuses are decided here and nowhere else (``exit_status`` for what ends a command by
an exception, ``run_status`` for a run that ended by itself); ``loopsweep.cli.main`` prints
the one line and returns the status, the commands return ``OK``/``FAILED`` or raise:

    OK           0    done
    FAILED       1    the input was fine but the run did not fully succeed: a grid that
                      finished with failed solves or without a fixed point, a ``solve`` in
                      which every seed failed, a run stopped by its environment (a worker
                      killed: ``RunError``; the disk full: ``DISK_FULL``) — what was
                      journalled is kept and the same command resumes
    BAD_INPUT    2    every ``LoopsweepError`` and click's usage errors: one line naming the
                      problem, nothing written (``loopsweep --debug ...``: the traceback)
    INTERRUPTED  130  SIGINT (Ctrl-C)                 } a journaled run says how to resume
    TERMINATED   143  SIGTERM (``Terminated``)        } (``Interrupted``)

Each error class also derives from ``ValueError`` so that library callers who catch
``ValueError`` keep working.  This module is pure: no I/O, no imports of the package.
"""

from __future__ import annotations

import errno
import os

OK, FAILED, BAD_INPUT, INTERRUPTED, TERMINATED = 0, 1, 2, 130, 143
# a full disk or a file-size limit (`ulimit -f`): the run's own fault, not the input's
DISK_FULL = frozenset({errno.ENOSPC, errno.EFBIG, errno.EDQUOT})


class LoopsweepError(ValueError):
    """Base of every user-facing failure: reported as one line, exit status ``exit_code`` (2)."""

    exit_code = BAD_INPUT


class ParamError(LoopsweepError):
    """A model parameter or numerical setting outside its domain (ε ≤ 0, C ∉ (0, 1), …)."""


class GridError(LoopsweepError):
    """A malformed grid definition: unknown axis, bad range, bad grid file or setting."""


class StoreError(LoopsweepError):
    """A results store or journal that is missing, corrupt, locked, foreign or mismatched."""


class StateFileError(LoopsweepError):
    """A state file (``solve --save``) that is missing, corrupt or of another kind."""


class FlowFileError(LoopsweepError):
    """A flow file (``loopsweep flow -o``) that is missing, corrupt or of another kind."""


class GridValueError(LoopsweepError):
    """A grid value (``--at``, ``--cut``) that names no grid point, or more than one."""


class FigureError(LoopsweepError):
    """A figure that cannot be drawn from the data given (missing columns, empty plane, …)."""


class OutputError(LoopsweepError):
    """An output path that cannot be written without overwriting or losing something."""


class RunError(LoopsweepError):
    """A run stopped by its environment, not its input: a worker killed, the disk full.

    What was journalled is kept and the same command resumes; exit status 1, not 2.
    """

    exit_code = FAILED


class ExecutorError(LoopsweepError):
    """An executor back end that cannot start: dask.distributed not installed, a scheduler
    that cannot be reached."""


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM (``cli.main``), so every command unwinds as on Ctrl-C."""


class CtrlC(KeyboardInterrupt):
    """Raised in the main thread on SIGINT by ``cli.main``'s handler, where Python's own handler
    raises a plain ``KeyboardInterrupt``.

    A subclass because Python, when a plain ``KeyboardInterrupt`` has left code run through
    ``PyRun_String`` (an extension module's import does that), ends the process by SIGINT at
    exit whatever status the command returned; for a subclass it keeps the status (130).
    """


class Interrupted(Exception):
    """A journaled run stopped by SIGINT or SIGTERM, with how to resume it.

    Raised by a command from the ``KeyboardInterrupt`` (or ``Terminated``) it caught, after
    everything inside has unwound (pools stopped, the lock released).

    Parameters
    ----------
    command : str
        The command's name ("grid", "boundaries").
    hint : str
        What is kept and how to resume ("finished solves are kept in X — rerun ...").
    signal : KeyboardInterrupt
        The interrupt (a ``Terminated`` for SIGTERM).
    """

    def __init__(self, command: str, hint: str, signal: KeyboardInterrupt):
        self.command, self.hint, self.signal = command, hint, signal
        super().__init__(f"{command}: {hint}")

    @property
    def terminated(self) -> bool:
        """SIGTERM rather than SIGINT."""
        return isinstance(self.signal, Terminated)


def exit_status(e: BaseException) -> tuple[int, str | None] | None:
    """The exit status and the line for stderr of an exception that ends a command.

    Parameters
    ----------
    e : BaseException
        What reached the entry point.  Click's own exceptions are recognised by their
        attributes (``exit_code``, ``format_message``; an ``Abort`` by the interrupt it was
        raised from), so this module needs no click.

    Returns
    -------
    (int, str or None) or None
        The status and the line (None: print nothing), or None for an exception that is no
        outcome of the mapping (a bug: the caller lets it show its traceback).
    """
    if isinstance(e, Interrupted):
        what = "terminated" if e.terminated else "interrupted"
        return (TERMINATED if e.terminated else INTERRUPTED), f"loopsweep {e.command}: {what}; {e.hint}"
    if isinstance(e, Terminated):
        return TERMINATED, "loopsweep: terminated"
    if isinstance(e, KeyboardInterrupt):
        return INTERRUPTED, "loopsweep: interrupted"
    if isinstance(e, LoopsweepError):
        return e.exit_code, f"loopsweep: error: {e}"
    if isinstance(e, OSError) and e.errno in DISK_FULL:
        where = f" writing {e.filename}" if e.filename else ""
        return FAILED, (
            f"loopsweep: error: {os.strerror(e.errno)}{where}; every finished write is kept (a results "
            "store's journal included): free some space and rerun the same command"
        )
    if isinstance(e.__cause__, KeyboardInterrupt):  # click's Abort, raised from the interrupt
        return exit_status(e.__cause__)
    code = getattr(e, "exit_code", None)
    if isinstance(code, int):  # click's UsageError (2), ClickException (1), Exit (its code, no line)
        fmt = getattr(e, "format_message", None)
        return code, (f"loopsweep: error: {fmt()}" if callable(fmt) else None)
    return None


def run_status(complete: bool, failures: int) -> int:
    """The status of a run that ended by itself: ``OK`` only if it is complete without failures.

    Parameters
    ----------
    complete : bool
        It reached its fixed point (not stopped at a pass limit).
    failures : int
        Failed tasks it recorded.

    Returns
    -------
    int
        ``OK`` or ``FAILED``.
    """
    return OK if complete and not failures else FAILED
