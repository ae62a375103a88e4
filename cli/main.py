"""The ``loopsweep`` entry point: runs a command, prints the one line and returns the status
that ``loopsweep.errors.exit_status`` maps its ending to (the table of statuses is there):
0 done, 1 a run that did not fully succeed on fine input, 2 bad input, 130 SIGINT, 143 SIGTERM.

Signals.  SIGINT and SIGTERM are taken over before anything heavy is imported: in the
``loopsweep`` process itself (its script, or ``python -m loopsweep``) at the top of this module,
before click; in a caller of ``main`` when it starts.  Until the command starts, a signal is only
recorded, and ``main`` then ends with its status at once; while the command runs, the first
raises ``CtrlC`` (a ``KeyboardInterrupt``; ``Terminated`` for SIGTERM) in the main thread, which the command
unwinds (pools stopped, the lock released, the resume hint); a repeat within ``REPEAT_GRACE``
seconds is ignored so that the unwinding ends in 130/143 and not in a death by signal; once
the command has returned, signals change nothing (its status stands; in the command process
they are then ignored until it exits).  What stays uncovered is the interpreter's own start-up
(its ``site`` imports) before this module runs: ~10-20 ms on a quiet machine.
"""

from __future__ import annotations

# Only modules the interpreter has loaded already (built in, or loaded by its start-up) come
# before the signal handlers; everything else is imported after them.
import os
import signal
import sys
import time

REPEAT_GRACE = 5.0  # s after the first signal during which a repeat is ignored (the unwinding runs)
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class SignalGuard:
    """SIGINT/SIGTERM for one command's life: recorded before it starts, raised once while it
    runs (``KeyboardInterrupt``, or ``Terminated`` for SIGTERM), ignored when repeated within
    ``REPEAT_GRACE`` s of the first and after the command has returned.

    Attributes
    ----------
    first : int or None
        The first signal received.
    phase : str
        "starting" (record only), "running" (raise) or "done" (ignore).
    """

    def __init__(self):
        self.first: int | None = None
        self.at = 0.0
        self.phase = "starting"
        self.previous: dict[int, object] = {}

    def install(self) -> SignalGuard:
        """Take over both signals (from the main thread), remembering the handlers it replaces."""
        for sig in SIGNALS:
            self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def restore(self) -> None:
        """Give the signals back to the handlers found by ``install``."""
        for sig, h in self.previous.items():
            signal.signal(sig, h)
        self.previous = {}

    def start(self) -> None:
        """The command starts: signals raise from now on; one recorded before is raised now."""
        self.phase = "running"
        if self.first is not None:
            raise self.exception(self.first)

    def done(self, exiting: bool) -> None:
        """The command has returned; ``exiting``: the process ends now, so both signals are set
        to be ignored (Python's finalisation puts its own handlers back to the default, which
        would kill it; an ignored signal it leaves alone)."""
        self.phase = "done"
        if exiting:
            for sig in SIGNALS:
                signal.signal(sig, signal.SIG_IGN)

    @staticmethod
    def exception(signum: int) -> KeyboardInterrupt:
        """The exception a signal raises: ``Terminated`` for SIGTERM, ``CtrlC`` (a ``KeyboardInterrupt``) for SIGINT."""
        return Terminated() if signum == signal.SIGTERM else CtrlC()

    def _handle(self, signum, frame):
        now = time.monotonic()
        if self.phase == "done":
            return
        if self.first is not None and now - self.at < REPEAT_GRACE:
            return  # the first one is being unwound: let it end in its status
        if self.first is None:
            self.first, self.at = signum, now
        if self.phase == "running":
            raise self.exception(signum)


def _the_command_process() -> bool:
    """Whether this interpreter runs the ``loopsweep`` command (its script, or ``python -m loopsweep``)."""
    top = sys.modules.get("__main__")
    spec = getattr(top, "__spec__", None)
    if spec is not None and spec.name == f"{__package__.rpartition('.')[0]}.__main__":
        return True
    return os.path.basename(getattr(top, "__file__", None) or "") == "loopsweep"


_GUARD: SignalGuard | None = None
if _the_command_process():
    try:
        _GUARD = SignalGuard().install()  # before click and the command table load
    except ValueError:  # not the main thread: the signals stay as they are
        _GUARD = None

# Pin BLAS to one thread per process before numpy loads: problems of this size
# (≈200 unknowns) run 3-6x slower with two threads on two cores.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import atexit  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import traceback  # noqa: E402
from itertools import takewhile  # noqa: E402


def _writable(path: str) -> bool:
    """``path`` can be written, or created (its nearest existing parent can be written)."""
    while path and not os.path.exists(path):
        parent = os.path.dirname(path)
        if parent == path:
            break
        path = parent
    return os.access(path, os.W_OK)


def numba_cache_fallback(environ=os.environ) -> str | None:
    """A private folder for numba's cache when neither place numba caches in can be written.

    numba caches compiled kernels beside the package's sources, else in the user's cache
    folder (``$XDG_CACHE_HOME`` or ``~/.cache``); with both read-only (an installed package
    and no writable HOME) every ``cache=True`` kernel fails at import ("cannot cache function
    ...: no locator available"), so every command would fail.  Then ``NUMBA_CACHE_DIR`` is set
    to a new private folder (``tempfile.mkdtemp``, mode 0700), removed at exit: the kernels
    compile in each run (30-90 s) instead of failing.  Nothing changes when either place can
    be written or ``NUMBA_CACHE_DIR`` is set.

    Returns
    -------
    str or None
        The folder set, or None.
    """
    if environ.get("NUMBA_CACHE_DIR"):
        return None
    package = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    user = environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    if _writable(package) or _writable(user):
        return None
    folder = tempfile.mkdtemp(prefix="loopsweep-numba-")
    environ["NUMBA_CACHE_DIR"] = folder
    atexit.register(shutil.rmtree, folder, True)
    return folder


import click  # noqa: E402

from ..errors import OK, CtrlC, Interrupted, LoopsweepError, Terminated, exit_status  # noqa: E402 - pure, no imports
from .app import cli  # noqa: E402 - loads each command's module when the command is used

JOURNALLED = ("barriers", "boundaries", "grid")  # commands that journal their work and resume it


def _debug(args: list[str]) -> bool:
    """--debug among the group's own options (the flags before the command name)."""
    return "--debug" in takewhile(lambda a: a.startswith("-"), args)


def main(argv: list[str] | None = None) -> int:
    """Run ``loopsweep ARGV`` (default: ``sys.argv[1:]``) and return its exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``loopsweep``.

    Returns
    -------
    int
        The status (``loopsweep.errors``): 0, 1, 2, 130 or 143.
    """
    global _GUARD
    args = sys.argv[1:] if argv is None else list(argv)
    numba_cache_fallback()
    if threading.current_thread() is not threading.main_thread():  # signals go to the main thread only
        return _main(args, None)
    guard, own = _GUARD, _GUARD is None
    _GUARD = None  # a second call in the same process takes the signals over afresh
    if guard is None:
        guard = SignalGuard().install()
    try:
        return _main(args, guard)
    finally:
        guard.done(exiting=not own)  # the command has returned: a late signal no longer changes its status
        if own:
            guard.restore()  # a library caller gets its handlers back


def _main(args: list[str], guard: SignalGuard | None) -> int:
    try:
        if guard is not None:
            guard.start()
        rv = cli.main(args=args, prog_name="loopsweep", standalone_mode=False)
    except click.exceptions.Abort as e:  # click's KeyboardInterrupt (or EOF at a prompt)
        return _report(e.__cause__ if isinstance(e.__cause__, KeyboardInterrupt) else KeyboardInterrupt(), args)
    except (Exception, KeyboardInterrupt) as e:
        if isinstance(e, SystemError) and guard is not None and guard.first is not None:
            # the handler's interrupt, raised as a compiled (numba) call returned, reaches Python
            # as "returned a result with an exception set" with the interrupt itself lost: the
            # signal is what ended the command (seen in `solve` with SIGINT at 0.6–0.7 s)
            e = guard.exception(guard.first)
        return _report(e, args)
    return rv if isinstance(rv, int) else OK


def _interrupt_behind(e: BaseException) -> KeyboardInterrupt | None:
    """``e`` if it is an interrupt, else the interrupt it was raised from (its ``__cause__``
    chain, as ``errors.exit_status`` follows it), else None."""
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return e
        seen.add(id(e))
        e = e.__cause__
    return None


def _report(e: BaseException, args: list[str]) -> int:
    """The status of ``e`` (``exit_status``) with its one line on stderr; ``--debug`` shows the
    traceback instead; an exception no status is mapped to (a bug) is raised as it is."""
    command = next((a for a in args if not a.startswith("-")), None)
    interrupt = _interrupt_behind(e)
    if interrupt is not None and not isinstance(e, Interrupted) and command in JOURNALLED:
        # stopped outside its journalled run (while loading, before it began or after it ended),
        # the interrupt itself or an error raised from it (a pool caught starting up, say)
        e = Interrupted(command, "nothing journalled is lost — the same command starts or resumes it", interrupt)
    status = exit_status(e)
    if status is None:
        raise e
    code, line = status
    if _debug(args) and isinstance(e, (LoopsweepError, OSError)):
        traceback.print_exception(e, file=sys.stderr)
    elif line:
        click.echo(line, err=True)
    return code
