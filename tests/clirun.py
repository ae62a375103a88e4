"""The test suites' way to run the real `loopsweep` entry point in-process."""

import contextlib
import io

from loopsweep.cli.main import main


def run(args):
    """(exit code, stdout, stderr) of `loopsweep ARGS`, through cli.main.main."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(args)
    return code, out.getvalue(), err.getvalue()
