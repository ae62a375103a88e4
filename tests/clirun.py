"""The test suites' way to run the real `loopsweep` entry point, in-process (``run``) or as a
process (``LOOPSWEEP``, with ``wait_for`` to poll it)."""

import contextlib
import io
import sys
import time

from loopsweep.cli.main import main

# the real entry point as a separate process (for signals and kills)
LOOPSWEEP = [sys.executable, "-m", "loopsweep"]


def run(args):
    """(exit code, stdout, stderr) of `loopsweep ARGS`, through cli.main.main."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(args)
    return code, out.getvalue(), err.getvalue()


def wait_for(pred, limit=120.0):
    """Poll pred() every 0.1 s until it is true (True) or ``limit`` seconds pass (False)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        if pred():
            return True
        time.sleep(0.1)
    return False
