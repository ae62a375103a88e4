"""The one family of user-facing errors.

Every failure that is the user's to fix — a parameter out of range, a malformed grid
file, a store or state file that is corrupt or of another kind, a grid value that names
no point, a figure that cannot be drawn — raises a subclass of :class:`LoopsweepError`.
``loopsweep.cli.main`` maps the whole family to exit status 2 and one line on stderr
(``--debug`` shows the traceback); nothing else in the code decides an exit status.

Each subclass also derives from ``ValueError`` so that library callers who catch
``ValueError`` keep working.  This module is pure: no I/O, no imports of the package.
"""

from __future__ import annotations


class LoopsweepError(ValueError):
    """Base of every user-facing failure: reported as one line, exit status 2."""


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

    exit_code = 1


class ExecutorError(LoopsweepError):
    """An executor back end that cannot start: dask.distributed not installed, a scheduler
    that cannot be reached."""
