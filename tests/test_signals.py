"""SIGINT and SIGTERM at any instant of a command's start-up end in one line and 130/143, a
second signal 0.1-0.4 s after the first included (issue 24, item 4).

The handlers are installed at the top of cli/main.py, before click and every command's imports
(checked on the source), and from then on a signal ends the command in its status.  The process
trials find that instant without timing it: they wait until the run's /proc/PID/status shows
SIGTERM caught (no Python process catches SIGTERM by default, so the bit is the guard's), then
send the signal at several delays within the next second, while the command is still loading
NumPy, numba, pandas and its kernels.
"""

from __future__ import annotations

import ast
import contextlib
import os
import random
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
from clirun import LOOPSWEEP

from loopsweep.cli import main as entry
from loopsweep.errors import Terminated

TINY = '[grid]\nx = "alpha"\ny = "C"\n[axes]\nalpha = [1, 4]\nC = [0.3, 0.4, 0.5]\n[params]\nnmode = 16\nnx = 64\n'
COMMANDS = {
    "solve": ["solve", "--alpha", "64", "--C", "0.43"],  # ~1 s of imports, then a few solves
    "grid": ["grid", "--grid", "t.toml", "-o", "S.parquet", "-q", "--jobs", "2"],  # a journalled run
}
DELAYS = (0.0, 0.1, 0.3, 0.7)  # s after the handlers are in place: all inside the command's imports
STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}
HANG = 120.0  # s: a hang detector only (a run stops within a second or two of the signal)
# the status lines a run may print besides its one answer: grid's first line says what it starts
STATUS_LINE = re.compile(r"^loopsweep grid: starting ")


def _caught(pid: int) -> set[int]:
    """The signals process ``pid`` has a handler for (SigCgt of /proc/PID/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            mask = int(line.split()[1], 16)
            return {s for s in range(1, 65) if mask >> (s - 1) & 1}
    return set()


def _defaults():
    """In the child: both signals at their default (a background shell job starts with SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _trial(cwd: Path, argv: list[str], sig: int, delay: float, second: float | None) -> tuple[int | None, str, float]:
    """Start ``loopsweep ARGV``, wait for its handlers, signal it ``delay`` s later (and again
    ``second`` s after that); (exit status, stderr, s from the start to the handlers)."""
    t0 = time.monotonic()
    p = subprocess.Popen(
        [*LOOPSWEEP, *argv],
        cwd=cwd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=_defaults,
    )
    try:
        while p.poll() is None and signal.SIGTERM not in _caught(p.pid):
            if time.monotonic() - t0 > HANG:
                break
            time.sleep(0.002)
        ready = time.monotonic() - t0
        time.sleep(delay)
        p.send_signal(sig)
        if second is not None:
            time.sleep(second)
            with contextlib.suppress(ProcessLookupError):
                p.send_signal(sig)
        try:
            _, err = p.communicate(timeout=HANG)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            _, err = p.communicate()
            return None, err, ready
        return p.returncode, err, ready
    finally:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(p.pid, signal.SIGKILL)


def _trials():
    rng = random.Random(24)  # the second signal's delay, drawn in 0.1-0.4 s
    out = []
    for name in COMMANDS:
        for sig in STATUS:
            for delay in DELAYS:
                for twice in (False, True):
                    second = round(rng.uniform(0.1, 0.4), 3) if twice else None
                    out.append(pytest.param(name, sig, delay, second, id=f"{name}-{sig.name}-{delay}-{second}"))
    return out


@pytest.mark.parametrize("name, sig, delay, second", _trials())
def test_a_signal_while_loading_ends_in_one_line_and_its_status(tmp_path, name, sig, delay, second):
    (tmp_path / "t.toml").write_text(TINY)
    code, err, ready = _trial(tmp_path, COMMANDS[name], sig, delay, second)
    assert code is not None, f"hung; stderr: {err[-300:]!r}"
    assert code == STATUS[sig], f"exit {code} (handlers after {ready:.3f} s); stderr: {err[-500:]!r}"
    assert "Traceback" not in err and "Exception ignored" not in err, err[-800:]
    lines = [ln for ln in err.splitlines() if ln.strip() and not STATUS_LINE.match(ln)]
    what = "terminated" if sig == signal.SIGTERM else "interrupted"
    assert len(lines) == 1 and re.match(rf"^loopsweep( {name})?: {what}\b", lines[0]), lines
    if name == "grid":  # a journalled command says how to resume, wherever it was stopped
        assert re.search(r"rerun the same command|the same command starts or resumes it", lines[0]), lines


def test_the_handlers_are_installed_before_anything_but_the_standard_start_up_is_imported():
    """In cli/main.py the guard's install comes before every import but os, signal, sys and time
    (modules the interpreter has already loaded, or built in)."""
    tree = ast.parse(Path(entry.__file__).read_text(encoding="utf-8"))
    install = next(
        n.lineno
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == "install"
    )
    before = set()
    for n in tree.body:
        if isinstance(n, (ast.Import, ast.ImportFrom)) and n.lineno < install:
            before |= {a.name for a in n.names} if isinstance(n, ast.Import) else {n.module or ""}
    assert before <= {"__future__", "os", "signal", "sys", "time"}, before
    imports_after = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom)) and n.lineno > install]
    assert any(isinstance(n, ast.Import) and n.names[0].name == "click" for n in imports_after)


# ---- the guard's rules, in this process -----------------------------------------------------------
@pytest.fixture
def guard():
    g = entry.SignalGuard().install()
    yield g
    g.restore()


def _deliver(sig: int) -> None:
    """Send ``sig`` to this process and give the handler its chance to run (the next bytecodes)."""
    os.kill(os.getpid(), sig)
    for _ in range(1000):
        time.sleep(0)


def test_a_signal_before_the_command_starts_is_raised_when_it_starts(guard):
    _deliver(signal.SIGTERM)  # recorded, not raised
    assert guard.first == signal.SIGTERM
    with pytest.raises(Terminated):
        guard.start()


def test_a_repeat_within_the_grace_is_ignored_and_one_after_it_raises(guard, monkeypatch):
    guard.start()
    with pytest.raises(KeyboardInterrupt) as first:
        _deliver(signal.SIGINT)
    assert not isinstance(first.value, Terminated)
    _deliver(signal.SIGINT)  # the unwinding of the first goes on: nothing raised
    _deliver(signal.SIGTERM)
    monkeypatch.setattr(guard, "at", time.monotonic() - entry.REPEAT_GRACE - 1)  # the grace has passed
    with pytest.raises(Terminated):
        _deliver(signal.SIGTERM)


def test_after_the_command_returned_signals_change_nothing(guard):
    guard.start()
    guard.done(exiting=False)
    _deliver(signal.SIGINT)
    _deliver(signal.SIGTERM)
    assert guard.first is None


def test_main_gives_a_caller_its_handlers_back():
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    assert entry.main(["--version"]) == 0
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


# ---- a read-only package with no writable HOME: numba's cache falls back to a private folder -------
def test_numba_cache_falls_back_to_a_private_folder_only_when_nothing_is_writable(monkeypatch, tmp_path):
    """Root passes every access check, so the unwritable places are simulated by os.access."""
    writable = {str(tmp_path)}
    monkeypatch.setattr(entry.os, "access", lambda p, mode: str(p) in writable)
    env = {"XDG_CACHE_HOME": str(tmp_path / "cache")}  # under tmp_path: creatable
    assert entry.numba_cache_fallback(env) is None and "NUMBA_CACHE_DIR" not in env
    writable.clear()  # neither the package folder nor the user's cache can be written
    folder = entry.numba_cache_fallback(env)
    try:
        assert folder and env["NUMBA_CACHE_DIR"] == folder and Path(folder).is_dir()
        assert Path(folder).stat().st_mode & 0o777 == 0o700  # private (mkdtemp)
        assert entry.numba_cache_fallback(env) is None  # set already: left alone
    finally:
        Path(folder).rmdir()


@pytest.mark.parametrize(
    "interrupt, code, what", [(KeyboardInterrupt(), 130, "interrupted"), (Terminated(), 143, "terminated")]
)
def test_an_error_raised_from_an_interrupt_still_says_how_to_resume(capsys, interrupt, code, what):
    """A pool caught starting up raises RuntimeError over the interrupt (sweep.executors): a
    journalled command still ends in its status with the resume hint, not a bare 'interrupted'."""
    try:
        try:
            raise interrupt
        except KeyboardInterrupt as k:
            raise RuntimeError("cannot join thread before it is started") from k
    except RuntimeError as e:
        got = entry._report(e, ["grid", "--grid", "t.toml", "-o", "S.parquet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert got == code and len(err) == 1, err
    assert err[0].startswith(f"loopsweep grid: {what}; ") and "the same command starts or resumes it" in err[0]
    # a command that journals nothing keeps the bare line
    try:
        raise RuntimeError("x") from interrupt
    except RuntimeError as e:
        assert entry._report(e, ["solve", "--alpha", "64"]) == code
    assert capsys.readouterr().err.strip() == f"loopsweep: {what}"
