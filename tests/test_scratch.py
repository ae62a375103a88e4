"""What the pools leave on disk: a killed run's loky semaphores and dask folders are reclaimed by
the next run (only those whose creating process is gone, never through a link), and a dask
run's scratch space is a private folder removed when it ends."""

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from loopsweep.sweep import scratch


def _dead_pid() -> int:
    """The pid of a process that has ended (reaped)."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_semaphores_of_ended_processes_are_unlinked_and_no_link_is_followed(tmp_path):
    shm = tmp_path / "shm"
    shm.mkdir()
    dead, mine = _dead_pid(), os.getpid()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (shm / f"sem.loky-{dead}-abc123").write_bytes(b"")
    (shm / f"sem.loky-{mine}-def456").write_bytes(b"")  # a live run's: kept
    (shm / f"sem.mp-{dead}-x1").write_bytes(b"")  # not loky's: kept
    (shm / f"sem.loky-{dead}-lnk9").symlink_to(victim)  # the link goes, its target stays
    removed = scratch.reclaim_semaphores(shm)
    assert sorted(removed) == sorted([f"sem.loky-{dead}-abc123", f"sem.loky-{dead}-lnk9"])
    assert sorted(os.listdir(shm)) == sorted([f"sem.loky-{mine}-def456", f"sem.mp-{dead}-x1"])
    assert victim.read_text() == "keep me"


def test_dask_folders_of_ended_runs_are_removed_never_through_a_link(tmp_path):
    dead, mine = _dead_pid(), os.getpid()
    old = tmp_path / f"loopsweep-dask-{dead}-k3j2"
    (old / "dask-scratch-space").mkdir(parents=True)
    (old / "dask-scratch-space" / "global.lock").write_text("")
    live = tmp_path / f"loopsweep-dask-{mine}-a1b2"
    live.mkdir()
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "data.txt").write_text("keep me")
    (tmp_path / f"loopsweep-dask-{dead}-link").symlink_to(victim, target_is_directory=True)
    removed = scratch.reclaim_dask_folders(str(tmp_path))
    assert removed == [old.name]
    assert not old.exists() and live.is_dir() and (victim / "data.txt").read_text() == "keep me"


def test_the_resource_tracker_warning_is_silenced_in_child_processes(monkeypatch):
    """The filter reaches a child through PYTHONWARNINGS (as loky's tracker is started); another
    UserWarning still prints."""
    monkeypatch.delenv("PYTHONWARNINGS", raising=False)
    scratch.quiet_resource_tracker()
    scratch.quiet_resource_tracker()  # idempotent: one rule
    assert os.environ["PYTHONWARNINGS"] == "ignore:resource_tracker:UserWarning"
    code = (
        "import warnings\n"
        "warnings.warn('resource_tracker: There appear to be 8 leaked semaphore objects', UserWarning)\n"
        "warnings.warn('something else', UserWarning)\n"
    )
    err = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stderr
    assert "leaked semaphore" not in err and "something else" in err


@pytest.mark.skipif(not Path("/dev/shm").is_dir(), reason="named semaphores live in /dev/shm on Linux only")
def test_a_loky_run_killed_with_its_group_leaves_semaphores_the_next_run_reclaims(tmp_path):
    out = tmp_path / "k.parquet"
    cmd = [sys.executable, "-m", "loopsweep", "grid", "alpha", "C", "--alpha", "16,32,64,128", "--C", "0.3,0.4,0.5"]
    cmd += ["--nmode", "16", "-j", "2", "-q", "-o", str(out)]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    pattern = f"sem.loky-{proc.pid}-"
    deadline = time.monotonic() + 300  # a hang detector: the pool starts within seconds
    while time.monotonic() < deadline and proc.poll() is None:
        if any(n.startswith(pattern) for n in os.listdir("/dev/shm")):
            break
        time.sleep(0.05)
    if proc.poll() is not None:
        pytest.skip("the run ended before its pool was seen (a very fast machine)")
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)  # the run, its workers and loky's resource tracker
    proc.wait()
    time.sleep(0.5)
    left = [n for n in os.listdir("/dev/shm") if n.startswith(pattern)]
    assert left, "kill -9 of the group left no semaphore: nothing to reclaim (loky changed?)"
    scratch.reclaim_semaphores()
    assert not [n for n in os.listdir("/dev/shm") if n.startswith(pattern)]


def test_a_local_dask_cluster_keeps_its_scratch_in_a_private_folder_removed_after(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    from loopsweep.sweep.executors import DaskExecutor

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    ex = DaskExecutor(jobs=1)
    with ex:
        (folder,) = [p for p in tmp_path.iterdir() if p.name.startswith(f"loopsweep-dask-{os.getpid()}-")]
        assert folder.stat().st_mode & 0o077 == 0  # this user's alone
        assert ex.client.submit(sum, [1, 2, 3]).result(timeout=120) == 6
    assert not folder.exists()
    assert not (tmp_path / "dask-scratch-space").exists()
