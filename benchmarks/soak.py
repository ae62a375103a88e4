"""Soak test of the installed `loopsweep` command (not run in CI; tests/test_soak.py runs a short version).

Black box: it only runs `loopsweep` as a subprocess, reads its outputs with pandas/pyarrow and
looks at the filesystem and the process table; it never imports loopsweep.

A. Crash safety.  A reference run of a grid (default: the built-in demo) gives the reference
   census.  Then N trials: the same run into a fresh folder, `kill -9` of its whole process group
   at an instant drawn uniformly over the reference run's wall time, a resume (the same command,
   run to completion), and the census compared with the reference (point_id, branch, N, E to
   1e-9 relative).  Counted: identical censuses, rows lost, rows duplicated, `.tmp-*` files left
   in the output folder or journal, joblib memmapping folders left in /dev/shm, and processes of
   the killed run still alive 5 s after the kill.  Targeted trials: a kill while the journal's
   first configuration record is written, a kill during a results rewrite, SIGTERM and SIGINT of the
   main process, `kill -9` of the main process only, and `kill -9` of one worker.
B. Bad inputs.  A table (data, `CASES`) of distinct bad inputs to solve, grid, plot, show and
   flow; each is run in its own scratch folder, and classified: clean one-liner (exit 2, exactly
   one non-empty stderr line, no traceback, no RuntimeWarning), traceback, other exit code, hung,
   warning, multi-line; and whether a pre-existing file was altered or deleted.
C. A summary:
   trials 20 / identical 20 / rows lost 0 / rows duplicated 0 / leftover temp files 0 / orphan processes 0
   bad inputs 63 / clean one-liners 63 / tracebacks 0 / files altered 0

Processes of a run are found by session: every run starts in a new session (its main pid is the
session id) and loky workers and resource trackers inherit it, also once orphaned.  Matching on
"loky" in the command line alone would count other users' runs on a shared machine.

    python benchmarks/soak.py --trials 20            # ~ 20 demo runs and the targeted ones
    python benchmarks/soak.py --quick                # 3 trials, tiny grid
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import contextlib
import dataclasses
import fcntl
import hashlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

TINY_GRID = """# a 2 x 3 grid at low resolution: a whole run takes a few seconds
[grid]
x = "alpha"
y = "C"
name = "tiny"
[axes]
alpha = [1, 4]
C = [0.3, 0.4, 0.5]
[params]
nmode = 16
nx = 64
"""
TINY_AT = "alpha=4,C=0.4"  # a point of TINY_GRID
STORE = "S.parquet"  # the store's name inside every scratch folder
E_RTOL = 1e-9  # census energies agree to this relative tolerance (the census is deterministic)


def loopsweep_cmd() -> list[str]:
    """The installed `loopsweep` command: the one beside this interpreter, else on PATH."""
    exe = Path(sys.executable).parent / "loopsweep"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("loopsweep")
    if not found:
        sys.exit("soak: no `loopsweep` command found (pip install -e . first)")
    return [found]


LS = loopsweep_cmd()


# -- processes ------------------------------------------------------------------------------------
def proc_table() -> list[dict]:
    """Every live (non-zombie) process: pid, ppid, session, start time (clock ticks), cmdline."""
    out = []
    for d in os.scandir("/proc"):
        if not d.name.isdigit():
            continue
        try:
            stat = Path(d.path, "stat").read_text()
            cmd = Path(d.path, "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue
        f = stat.rsplit(")", 1)[1].split()
        if f[0] in ("Z", "X"):
            continue
        out.append({"pid": int(d.name), "ppid": int(f[1]), "sid": int(f[3]), "start": int(f[19]), "cmd": cmd})
    return out


def session_procs(sid: int, folder: Path | None = None) -> list[dict]:
    """Live processes of session ``sid`` (a run we started), or whose command line names ``folder``."""
    me = os.getpid()
    return [p for p in proc_table() if p["pid"] != me and (p["sid"] == sid or (folder and str(folder) in p["cmd"]))]


def kill_session(sid: int) -> None:
    """SIGKILL every process of a session we started (cleanup after a trial, by id)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(sid, signal.SIGKILL)
    for p in session_procs(sid):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(p["pid"], signal.SIGKILL)


def shm_folders(pids) -> list[str]:
    """joblib memmapping folders in /dev/shm made by any of ``pids`` (the name carries the pid)."""
    pids = {str(p) for p in pids}
    try:
        names = os.listdir("/dev/shm")
    except OSError:
        return []
    return [n for n in names if n.startswith("joblib_memmapping_folder_") and n.split("_")[3] in pids]


def loky_semaphores(pids) -> list[str]:
    """loky's named semaphores in /dev/shm made by any of ``pids`` (``sem.loky-<pid>-<random>``)."""
    pids = {str(p) for p in pids}
    try:
        names = os.listdir("/dev/shm")
    except OSError:
        return []
    return [n for n in names if n.startswith("sem.loky-") and n.split("-")[1] in pids]


def dask_leftovers(pids) -> list[str]:
    """What dask runs of ``pids`` left in the temporary folder: loopsweep's private scratch folders
    (``loopsweep-dask-<pid>-*``) and lock files in a shared ``dask-scratch-space``."""
    tmp = Path(tempfile.gettempdir())
    pids = {str(p) for p in pids}
    out = [n.name for n in tmp.glob("loopsweep-dask-*") if n.name.split("-")[2] in pids]
    shared = tmp / "dask-scratch-space"
    if shared.is_dir():
        out += [str(q.relative_to(tmp)) for q in shared.rglob("*.lock") if q.stat().st_mtime >= _T0]
    return out


_T0 = time.time()  # a shared dask-scratch-space lock file older than this soak is not its runs'


def _default_signals() -> None:
    """In the child: default SIGINT/SIGTERM (a shell's background job inherits SIGINT ignored,
    and Python then never raises KeyboardInterrupt).  Run is only used from the main thread."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class Run:
    """One `loopsweep` subprocess in its own session, with stdout/stderr in files."""

    def __init__(self, argv: list[str], cwd: Path, tag: str = "run"):
        self.cwd, self.tag = Path(cwd), tag
        self.out, self.err = self.cwd / f".soak-{tag}.out", self.cwd / f".soak-{tag}.err"
        self.t0 = time.monotonic()
        with open(self.out, "wb") as o, open(self.err, "wb") as e:
            self.p = subprocess.Popen(
                LS + argv,
                cwd=cwd,
                stdout=o,
                stderr=e,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
                preexec_fn=_default_signals,
            )
        self.pid = self.p.pid  # = its session id and process group id

    def wait(self, timeout: float) -> int | None:
        """Exit code, or None after killing the whole session at the timeout."""
        try:
            return self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            kill_session(self.pid)
            self.p.wait()
            return None

    def elapsed(self) -> float:
        return time.monotonic() - self.t0

    def stderr(self, since: int = 0) -> str:
        """What the run wrote on stderr, from byte ``since`` on."""
        return self.err.read_bytes()[since:].decode(errors="replace")

    def mark(self) -> int:
        """The current length of stderr (lines written before a signal are not its answer)."""
        return self.err.stat().st_size

    def children(self) -> list[dict]:
        return [p for p in session_procs(self.pid) if p["pid"] != self.pid]


# -- the census ------------------------------------------------------------------------------------
def census(path: Path) -> pd.DataFrame | None:
    """The census as (point_id, branch, N, E) sorted; None if it cannot be read."""
    try:
        df = pd.read_parquet(path, columns=["point_id", "branch", "N", "E"])
    except Exception:  # noqa: BLE001 - any unreadable store is "no census"
        return None
    return df.sort_values(["point_id", "branch"]).reset_index(drop=True)


def compare(ref: pd.DataFrame, got: pd.DataFrame | None) -> dict:
    """identical (bool), lost and duplicated rows of ``got`` against ``ref``."""
    if got is None:
        return {"identical": False, "lost": len(ref), "dup": 0}
    key = lambda df: collections.Counter(zip(df.point_id, df.N, (f"{e:.8e}" for e in df.E), strict=True))  # noqa: E731
    a, b = key(ref), key(got)
    lost = sum((a - b).values())
    dup = sum((b - a).values())
    same = (
        len(ref) == len(got)
        and (ref.point_id.values == got.point_id.values).all()
        and (ref.branch.values == got.branch.values).all()
        and (ref.N.values == got.N.values).all()
        and ((ref.E - got.E).abs() <= E_RTOL * ref.E.abs().clip(lower=1.0)).all()
    )
    return {"identical": bool(same), "lost": lost, "dup": dup}


def temp_files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".tmp-*"))


# -- part A: crash safety ---------------------------------------------------------------------------
@dataclasses.dataclass
class Soak:
    grid: str  # --grid NAME|FILE
    jobs: int
    root: Path
    ref: pd.DataFrame | None = None
    ref_wall: float = 0.0
    n: int = 0
    grace: float = 5.0  # s after a group kill before the process table is scanned for survivors
    backend: str = "loky"

    def argv(self) -> list[str]:
        return ["grid", "--grid", self.grid, "-o", STORE, "-q", "--jobs", str(self.jobs), "--backend", self.backend]

    def folder(self, kind: str) -> Path:
        self.n += 1
        d = self.root / f"{self.n:03d}-{kind}"
        d.mkdir(parents=True)
        return d

    def timeout(self) -> float:
        return 5 * self.ref_wall + 120

    def reference(self) -> None:
        d = self.folder("reference")
        r = Run(self.argv(), d, "ref")
        rc = r.wait(3600)
        self.ref_wall = r.elapsed()
        if rc != 0:
            sys.exit(f"soak: the reference run failed (exit {rc}): {r.stderr().strip()[-500:]}")
        self.ref = census(d / STORE)
        self.ref_path = d / STORE

    def resume(self, d: Path, res: dict) -> dict:
        """Rerun to completion; census, temp files and shm folders into ``res``."""
        r = Run(self.argv(), d, "resume")
        rc = r.wait(self.timeout())
        time.sleep(1)  # workers of a finished run get a moment to exit
        res["resume_exit"] = rc
        if rc != 0:
            lines = [ln for ln in r.stderr().splitlines() if ln.strip()]
            res["why"].append(f"resume exit {rc}: {lines[-1] if lines else ''}")
        res.update(compare(self.ref, census(d / STORE) if rc == 0 else None))
        res["temps"] = temp_files(d)
        res["orphans"] += [p["cmd"][:80] for p in session_procs(r.pid, d)]
        kill_session(r.pid)
        res["shm"] = shm_folders(res["pids"] + [r.pid])
        for n in res["shm"]:  # do not let one trial's leftovers pile up in shared memory
            shutil.rmtree(Path("/dev/shm", n), ignore_errors=True)
        # what the killed run left and the resume (which reclaims a dead run's) did not remove
        res["sems"] = loky_semaphores(res["pids"])
        res["dask"] = dask_leftovers(res["pids"])
        if res["sems"]:
            res["why"].append(f"{len(res['sems'])} loky semaphore(s) of the killed run left in /dev/shm")
        if res["dask"]:
            res["why"].append(f"dask leftovers: {', '.join(res['dask'][:3])}")
        if not res["identical"]:
            res["why"].append(f"census differs: {res['lost']} lost, {res['dup']} duplicated")
        if res["temps"]:
            res["why"].append(f"temp files left: {', '.join(res['temps'])}")
        if res["shm"]:
            res["why"].append(f"{len(res['shm'])} joblib memmapping folder(s) left in /dev/shm")
        if res["orphans"]:
            res["why"].append(f"{len(res['orphans'])} orphan process(es): {'; '.join(res['orphans'][:3])}")
        res["ok"] = not res["why"]
        return res

    def _start(self, kind: str) -> tuple[Path, Run, dict]:
        d = self.folder(kind)
        r = Run(self.argv(), d, "run")
        return d, r, {"kind": kind, "folder": str(d), "pids": [r.pid], "orphans": [], "why": []}

    def _group_kill(self, r: Run, res: dict) -> None:
        res["pids"] += [p["pid"] for p in r.children()]  # the workers too: their semaphores are counted
        with contextlib.suppress(ProcessLookupError):
            os.killpg(r.pid, signal.SIGKILL)
        r.p.wait()
        res["killed_at"] = round(r.elapsed(), 2)
        res["left_sems"] = len(loky_semaphores(res["pids"]))  # before the resume reclaims them
        res["left_dask"] = len(dask_leftovers(res["pids"]))
        time.sleep(self.grace)
        res["orphans"] += [p["cmd"][:80] for p in session_procs(r.pid)]
        kill_session(r.pid)

    def random_kill(self, rng: random.Random) -> dict:
        """kill -9 of the whole group at a uniform instant of the reference wall time, then resume."""
        at = rng.uniform(0, self.ref_wall)
        d, r, res = self._start("random")
        res["target"] = round(at, 2)
        try:
            r.p.wait(at)  # finished before the instant (a loaded machine is slower): still a trial
            res["killed_at"] = None
        except subprocess.TimeoutExpired:
            self._group_kill(r, res)
        return self.resume(d, res)

    def _poll_kill(self, r: Run, found, budget: float) -> bool:
        """Poll (as fast as Python can) until ``found()``; then kill -9 the group.  True if caught."""
        end = time.monotonic() + budget
        while time.monotonic() < end and r.p.poll() is None:
            if found():
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(r.pid, signal.SIGKILL)
                return True
        return False

    def config_write_kill(self, attempts: int = 3) -> dict:
        """(i) kill -9 while the journal's first configuration record is written: a
        ``.tmp-S.parquet.journal.json-*`` beside the store (older layouts: a .tmp-*.json inside
        the journal folder, then ``_config.json``)."""
        for _ in range(attempts):
            d, r, res = self._start("config-write")
            j, cfg = d / (STORE + ".journal"), d / (STORE + ".journal.json")

            def writing(d=d, j=j, cfg=cfg) -> bool:
                return (
                    any(d.glob(f".tmp-{cfg.name}-*"))
                    or cfg.exists()
                    or any(j.glob(".tmp-*.json"))
                    or (j / "_config.json").exists()
                )

            caught = self._poll_kill(r, writing, self.timeout())
            if caught and not cfg.exists() and not (j / "_config.json").exists():
                res["caught"] = "during the configuration write"
                break
            kill_session(r.pid)
            r.p.wait()
        else:  # too fast to catch: kill at the first instant the journal folder exists
            d, r, res = self._start("config-write")
            j = d / (STORE + ".journal")
            self._poll_kill(r, j.exists, self.timeout())
            res["caught"] = "as soon as the journal folder existed (the write was too fast to catch)"
        r.p.wait()
        res["killed_at"] = round(r.elapsed(), 2)
        time.sleep(self.grace)
        res["orphans"] += [p["cmd"][:80] for p in session_procs(r.pid)]
        kill_session(r.pid)
        return self.resume(d, res)

    def rewrite_kill(self, attempts: int = 2) -> dict:
        """(ii) kill -9 while the results file is being rewritten (a .tmp-*.parquet beside the store)."""
        for _ in range(attempts):
            d, r, res = self._start("results-rewrite")
            caught = self._poll_kill(r, lambda d=d: any(d.glob(".tmp-*.parquet")), self.timeout())
            r.p.wait()
            res["killed_at"] = round(r.elapsed(), 2)
            if caught:
                res["caught"] = "during a results rewrite"
                break
        else:
            res["caught"] = "never (the run finished without a visible rewrite)"
            res["why"].append("no results rewrite caught")
        time.sleep(self.grace)
        res["orphans"] += [p["cmd"][:80] for p in session_procs(r.pid)]
        kill_session(r.pid)
        return self.resume(d, res)

    def _mid_run(self, r: Run, frac: float = 0.4) -> bool:
        """Wait until ``frac`` of the reference wall time has passed and workers run; False if it ended."""
        # frac of the reference run, at least 0.5 s: a floor of 2 s outlasted the whole run of the
        # tiny grid (2.2 s) on a fast machine, so every mid-run trial found it finished
        while r.elapsed() < max(frac * self.ref_wall, 0.5) or not r.children():
            if r.p.poll() is not None:
                return False
            if r.elapsed() > self.timeout():
                return False
            time.sleep(0.05)
        return True

    def signal_main(self, sig: int) -> dict:
        """(iii) SIGTERM / SIGINT of the main process only: clean stop, one line saying how to resume."""
        d, r, res = self._start(f"{signal.Signals(sig).name}-main")
        if not self._mid_run(r):
            res["why"].append("the run ended before the signal could be sent")
        else:
            mark = r.mark()
            os.kill(r.pid, sig)
            res["killed_at"] = round(r.elapsed(), 2)
            rc = r.wait(60)
            res["exit"] = rc
            err = r.stderr(mark)
            lines = [ln for ln in err.splitlines() if ln.strip()]
            res["stderr"] = lines[-3:]
            if rc is None:
                res["why"].append("did not stop within 60 s")
            elif rc == 0:
                res["why"].append("exit 0 after the signal")
            said = lines[0] if lines else ""
            if len(lines) != 1 or "Traceback" in err or not re.search(r"resum|rerun|re-run", said, re.I):
                res["why"].append(
                    f"stderr is not one line saying how to resume ({len(lines)} lines: "
                    f"{' | '.join(lines[-2:])[:160]!r})"
                )
            time.sleep(10)
            res["orphans"] += [p["cmd"][:80] for p in session_procs(r.pid)]
        kill_session(r.pid)
        r.p.wait()
        return self.resume(d, res)

    def kill_main(self, grace: float = 30.0) -> dict:
        """(iv) kill -9 of the main process only: no worker may outlive it by more than ``grace`` s."""
        d, r, res = self._start("kill9-main")
        if not self._mid_run(r):
            res["why"].append("the run ended before the kill")
        else:
            os.kill(r.pid, signal.SIGKILL)
            r.p.wait()
            res["killed_at"] = round(r.elapsed(), 2)
            time.sleep(grace)
            res["orphans"] += [p["cmd"][:80] for p in session_procs(r.pid)]
        kill_session(r.pid)
        return self.resume(d, res)

    def kill_worker(self) -> dict:
        """(v) kill -9 of one loky worker (as the OOM killer would): one line, no traceback."""
        d, r, res = self._start("kill9-worker")
        if not self._mid_run(r):
            res["why"].append("the run ended before a worker could be killed")
        else:
            workers = [p for p in r.children() if "loky" in p["cmd"] and "resource_tracker" not in p["cmd"]]
            if not workers:
                res["why"].append("no loky worker found")
            else:
                mark = r.mark()
                os.kill(workers[0]["pid"], signal.SIGKILL)
                res["killed_at"] = round(r.elapsed(), 2)
                rc = r.wait(120)
                err = r.stderr(mark)
                lines = [ln for ln in err.splitlines() if ln.strip()]
                res["exit"], res["stderr"] = rc, lines[-2:]
                if rc is None:
                    res["why"].append("hung after the worker died")
                elif rc != 0 and (len(lines) != 1 or "Traceback" in err):
                    tb = " (traceback)" if "Traceback" in err else ""
                    res["why"].append(f"exit {rc} with {len(lines)} stderr lines{tb}")
                time.sleep(10)
                res["orphans"] += [p["cmd"][:80] for p in session_procs(r.pid)]
        kill_session(r.pid)
        r.p.wait()
        return self.resume(d, res)


def trial_line(res: dict) -> str:
    at = res.get("killed_at")
    head = f"{res['kind']:<16} killed at {at if at is not None else '-':>6} s"
    if "exit" in res:
        head += f"  exit {res['exit']}"
    return f"{head}  {'ok' if res['ok'] else 'FAIL: ' + '; '.join(res['why'])}"


def crash_safety(
    soak: Soak, trials: int, seed: int, targeted: bool = True, log=print, dask_trials: int = 0, corruptions: int = 0
) -> dict:
    soak.reference()
    log(f"reference: {len(soak.ref)} branches, {soak.ref_wall:.1f} s wall ({soak.root})")
    rng = random.Random(seed)
    rand = []
    for k in range(trials):
        rand.append(soak.random_kill(rng))
        log(f"  trial {k + 1:>3}: {trial_line(rand[-1])}")
    if dask_trials:  # the same kill -9 of the group, of a run on a local dask cluster
        dk = dataclasses.replace(soak, backend="dask", n=soak.n + 500, root=soak.root)
        dk.reference()
        for k in range(dask_trials):
            rand.append(dk.random_kill(rng))
            rand[-1]["kind"] = "random-dask"
            log(f"  trial {trials + k + 1:>3}: {trial_line(rand[-1])}")
    corrupt = []
    for k in range(corruptions):
        corrupt.append(corruption_trial(soak, rng))
        r = corrupt[-1]
        log(
            f"  corruption {k + 1:>3}: {r['target']:<36} {r['how'][:40]:<40} exit {r['exit']}  {r['outcome']}"
            f"{'  ' + r.get('line', '')[:90] if r.get('line') else ''}"
        )
    tgt = []
    if targeted:
        for fn in (
            soak.config_write_kill,
            soak.rewrite_kill,
            lambda: soak.signal_main(signal.SIGTERM),
            lambda: soak.signal_main(signal.SIGINT),
            soak.kill_main,
            soak.kill_worker,
        ):
            tgt.append(fn())
            log(f"  targeted: {trial_line(tgt[-1])}")
    return {"random": rand, "targeted": tgt, "corrupt": corrupt}


def crash_totals(results: list[dict]) -> dict:
    return {
        "trials": len(results),
        "identical": sum(r["identical"] for r in results),
        "lost": sum(r["lost"] for r in results),
        "dup": sum(r["dup"] for r in results),
        "temps": sum(len(r["temps"]) + len(r["shm"]) for r in results),
        "tmp_files": sum(len(r["temps"]) for r in results),
        "shm": sum(len(r["shm"]) for r in results),
        "orphans": sum(len(r["orphans"]) for r in results),
        "killed": sum(r.get("killed_at") is not None for r in results),
        "left_sems": sum(r.get("left_sems", 0) for r in results),
        "left_dask": sum(r.get("left_dask", 0) for r in results),
        "sems": sum(len(r.get("sems", [])) for r in results),
        "dask": sum(len(r.get("dask", [])) for r in results),
    }


def crash_line(t: dict) -> str:
    return (
        f"trials {t['trials']} / identical {t['identical']} / rows lost {t['lost']} / rows duplicated {t['dup']}"
        f" / leftover temp files {t['temps']} / orphan processes {t['orphans']}"
        f"   (temp files: {t['tmp_files']} .tmp-* in the output folders,"
        f" {t['shm']} joblib memmapping folders in /dev/shm)\n"
        f"kill -9 of the group {t['killed']}: loky semaphores left by the kills {t['left_sems']}, after the resume"
        f" {t['sems']} / dask scratch folders and lock files left {t['left_dask']}, after the resume {t['dask']}"
    )


# -- part A2: journal corruption ----------------------------------------------------------------------
def _flip(path: Path, rng: random.Random) -> str:
    data = bytearray(path.read_bytes())
    k = rng.randrange(len(data))
    bit = 1 << rng.randrange(8)
    data[k] ^= bit
    path.write_bytes(bytes(data))
    return f"bit {bit:#04x} of byte {k}/{len(data)}"


def _edit(path: Path, rng: random.Random) -> str:
    """One value of the table changed, its schema metadata (the checksum with it) kept."""
    t = pq.read_table(path)
    cols = [c for c in ("E", "N", "kkt", "min_eig", "E_bend") if c in t.column_names]
    for _ in range(50):
        col = rng.choice(cols)
        vals = t[col].to_pylist()
        rows = [i for i, v in enumerate(vals) if v is not None]
        if rows:
            break
    else:
        return _flip(path, rng)
    i = rng.choice(rows)
    old = vals[i]
    vals[i] = old + 2 if col == "N" else old * 0.5 if old else 1.0
    t = t.set_column(t.schema.get_field_index(col), t.schema.field(col), pa.array(vals, t.schema.field(col).type))
    pq.write_table(t.replace_schema_metadata(t.schema.metadata), path)
    return f"{col}[{i}] {old!r} -> {vals[i]!r}"


def corruption_trial(soak: Soak, rng: random.Random) -> dict:
    """A copy of the reference store with one journal part (the results file removed, so the
    journal is replayed) or the results file itself (its journal intact) corrupted — one bit
    flipped or one value edited — then the same command: refused in one line (exit 2), or
    exit 0 with the reference census (the damage set aside and recomputed); never exit 0 with
    another census."""
    d = soak.folder("corrupt")
    src = soak.ref_path.parent
    for name in (STORE, STORE + ".journal.json"):
        if (src / name).exists():
            shutil.copy2(src / name, d / name)
    shutil.copytree(src / (STORE + ".journal"), d / (STORE + ".journal"))
    parts = sorted((d / (STORE + ".journal")).glob("*.parquet"))
    if rng.random() < 0.75 and parts:
        target = rng.choice(parts)
        (d / STORE).unlink()
    else:
        target = d / STORE
    how = (_flip if rng.random() < 0.5 else _edit)(target, rng)
    r = Run(soak.argv(), d, "rerun")
    rc = r.wait(soak.timeout())
    err = r.stderr()
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("loopsweep grid: starting")]
    res = {"kind": "corrupt", "target": str(target.relative_to(d)), "how": how, "exit": rc, "why": []}
    if rc == 0:
        rep = compare(soak.ref, census(d / STORE))
        res["outcome"] = "same census" if rep["identical"] else "SILENTLY DIFFERENT"
        if not rep["identical"]:
            res["why"].append(f"exit 0 with another census ({rep['lost']} lost, {rep['dup']} new)")
    elif rc == 2 and len(lines) == 1 and "Traceback" not in err:
        res["outcome"] = "refused"
        res["line"] = lines[0]
    else:
        res["outcome"] = f"exit {rc}"
        res["why"].append(f"exit {rc}, {len(lines)} stderr lines{' (traceback)' if 'Traceback' in err else ''}")
    kill_session(r.pid)
    res["ok"] = not res["why"]
    return res


def corruption_line(res: list[dict]) -> str:
    c = collections.Counter(r["outcome"] for r in res)
    return (
        f"journal corruptions {len(res)} / refused in one line {c['refused']} / same census {c['same census']}"
        f" / silently different censuses {c['SILENTLY DIFFERENT']}"
        f" / other {sum(v for k, v in c.items() if k.startswith('exit'))}"
    )


# -- part B: bad inputs -----------------------------------------------------------------------------
def _state_doc(fx: Path) -> dict:
    return json.loads((fx / "st.json").read_text())


def _with_meta(src: Path, dst: Path, value: bytes | None) -> None:
    """A copy of a Parquet file with its `loopsweep` metadata set to ``value`` (None: removed)."""
    t = pq.read_table(src)
    meta = dict(t.schema.metadata or {})
    meta.pop(b"loopsweep", None)
    if value is not None:
        meta[b"loopsweep"] = value
    pq.write_table(t.replace_schema_metadata(meta), dst)


def _copy_store(fx: Path, d: Path, name: str = STORE) -> Path:
    shutil.copy2(fx / STORE, d / name)
    shutil.copytree(fx / (STORE + ".journal"), d / (name + ".journal"))
    if (fx / (STORE + ".journal.json")).exists():
        shutil.copy2(fx / (STORE + ".journal.json"), d / (name + ".journal.json"))
    if (fx / (STORE + ".lock")).exists():
        shutil.copy2(fx / (STORE + ".lock"), d / (name + ".lock"))
    return d / name


def mk_state(edit):
    """A state file built from the fixture's, edited by ``edit(doc)``."""

    def make(fx: Path, d: Path, name: str) -> None:
        doc = _state_doc(fx)
        edit(doc)
        (d / name).write_text(json.dumps(doc))

    return make


def mk_text(text: str):
    return lambda fx, d, name: (d / name).write_text(text)


def mk_bytes(data: bytes):
    return lambda fx, d, name: (d / name).write_bytes(data)


def mk_copy(src: str):
    return lambda fx, d, name: shutil.copy2(fx / src, d / name)


def mk_store(fx: Path, d: Path, name: str) -> None:
    _copy_store(fx, d, name)


def mk_store_meta(value: bytes | None):
    def make(fx: Path, d: Path, name: str) -> None:
        _copy_store(fx, d, name)
        _with_meta(fx / STORE, d / name, value)

    return make


def mk_store_truncated(fx: Path, d: Path, name: str) -> None:
    p = _copy_store(fx, d, name)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


def mk_store_edit(edit):
    """A store whose journal configuration (``NAME.journal.json``) is edited by ``edit(cfg)``
    (None: made corrupt)."""

    def make(fx: Path, d: Path, name: str) -> None:
        p = _copy_store(fx, d, name)
        cfg = p.parent / (name + ".journal.json")
        if edit is None:
            cfg.write_text("{not json")
        else:
            doc = json.loads(cfg.read_text())
            edit(doc)
            cfg.write_text(json.dumps(doc))

    return make


def mk_store_drop_column(col: str):
    def make(fx: Path, d: Path, name: str) -> None:
        _copy_store(fx, d, name)
        t = pq.read_table(fx / STORE)
        pq.write_table(t.drop([col]), d / name)

    return make


def mk_foreign_parquet(fx: Path, d: Path, name: str) -> None:
    pq.write_table(pa.table({"a": [1, 2, 3]}), d / name)


def mk_dir(fx: Path, d: Path, name: str) -> None:
    (d / name).mkdir()
    (d / name / "keep.txt").write_text("mine\n")


def mk_journal_file(fx: Path, d: Path, name: str) -> None:
    (d / name).write_text("not a folder\n")


def mk_plot_dir_with_foreign(fx: Path, d: Path, name: str) -> None:
    (d / name).mkdir()
    (d / name / f"{Path(STORE).stem}-phase_map.png").write_bytes(b"my own picture, not a figure\n")


def mk_grid_copy(fx: Path, d: Path, name: str) -> None:
    shutil.copy2(fx / "T.toml", d / name)


LONG_C = [round(0.3 + 0.001 * k, 3) for k in range(40)]  # a long axis: a config diff must show where it differs


def mk_journal_long_c(fx: Path, d: Path, name: str) -> None:
    """The journal of a run killed after its config write, whose C axis is LONG_C."""
    (d / name).mkdir()
    doc = json.loads((fx / (STORE + ".journal.json")).read_text())
    doc["config"]["y_values"] = list(LONG_C)
    (d / (name + ".json")).write_text(json.dumps(doc, indent=1))


@dataclasses.dataclass(frozen=True)
class Case:
    name: str  # short, distinct
    item: str  # where the promise comes from: "README" or "#10.K"
    argv: tuple  # `loopsweep` arguments; relative paths live in the case's scratch folder
    files: tuple = ()  # (filename, maker(fixtures, folder, filename)) made before the run
    lock: str | None = None  # hold an flock on this file during the run (another run's lock)
    recover: bool = False  # exit 0 is also right (a repair), and the store may then change
    mention: str | None = None  # regex the error line must match
    codes: tuple = (2,)  # the right exit codes
    timeout: float = 60.0


def G(*extra) -> tuple:  # the fixture store's own grid command (resumes S.parquet)
    return ("grid", "--grid", "T.toml", "-o", STORE, "-q", "--jobs", "1", *extra)


SOLVE = ("solve", "--alpha", "4", "--C", "0.4", "--nmode", "16", "--nx", "64", "--seed", "acorn")
FLOW = ("flow", "--alpha", "4", "--C", "0.4", "--nmode", "16", "--nx", "64", "--seed", "acorn", "--t-end", "0.01", "-q")
TOML_HEAD = '[grid]\nx = "alpha"\ny = "C"\n'
TG = ("T.toml", mk_grid_copy)
ST = ("st.json", mk_copy("st.json"))

CASES: list[Case] = [
    # solve: parameters (README: eps <= 0, C outside (0,1), --nmode 2, nx too small, seed, solver)
    Case("solve eps=0", "README", ("solve", "--alpha", "4", "--C", "0.4", "--eps", "0")),
    Case("solve eps<0", "README", ("solve", "--alpha", "4", "--C", "0.4", "--eps", "-0.1")),
    Case("solve C=0", "README", ("solve", "--alpha", "4", "--C", "0")),
    Case("solve C=1", "README", ("solve", "--alpha", "4", "--C", "1")),
    Case("solve C=1.5", "README", ("solve", "--alpha", "4", "--C", "1.5")),
    Case("solve C<0", "README", ("solve", "--alpha", "4", "--C", "-0.2")),
    Case("solve nmode=2", "README", ("solve", "--alpha", "4", "--C", "0.4", "--nmode", "2")),
    Case("solve nx too small", "README", ("solve", "--alpha", "4", "--C", "0.4", "--nmode", "32", "--nx", "40")),
    Case("solve unknown seed", "README", ("solve", "--alpha", "4", "--C", "0.4", "--seed", "blob")),
    Case("solve unknown solver", "README", ("solve", "--alpha", "4", "--C", "0.4", "--solver", "magic")),
    Case("solve alpha=abc", "README", ("solve", "--alpha", "abc", "--C", "0.4")),
    Case("solve alpha=nan", "README", ("solve", "--alpha", "nan", "--C", "0.4")),
    Case("solve alpha=inf", "README", ("solve", "--alpha", "inf", "--C", "0.4")),
    Case("solve tol<0", "README", ("solve", "--alpha", "4", "--C", "0.4", "--tol", "-1")),
    Case("solve kappa0=1e300", "#10.8", ("solve", "--alpha", "4", "--C", "0.4", "--kappa0", "1e300")),
    Case(
        "solve every seed fails",
        "#10.11",
        ("solve", "--alpha", "64", "--C", "0.43", "--kappa0", "100", "--seed", "peanut", "--nmode", "16"),
        codes=(1, 2),
    ),
    Case("solve nmode 1e5", "#10.7", ("solve", "--alpha", "4", "--C", "0.4", "--nmode", "100000", "--nx", "200002")),
    Case(
        "solve --save foreign file",
        "#10.11",
        (*SOLVE, "--save", "mine.json"),
        files=(("mine.json", mk_text('{"my": "data"}\n')),),
    ),
    Case(
        "solve --save foreign --force",
        "#10.11",
        (*SOLVE, "--save", "mine.json", "--force"),
        files=(("mine.json", mk_text('{"my": "data"}\n')),),
    ),
    Case("solve --save no such dir", "README", (*SOLVE, "--save", "nodir/st.json")),
    # grid: axes and options
    Case("grid unknown axis", "README", ("grid", "alpha", "gamma", "-o", "o.parquet")),
    Case("grid same axis twice", "README", ("grid", "alpha", "alpha", "-o", "o.parquet")),
    Case("grid axis 1:inf:3", "#10.8", ("grid", "alpha", "C", "--alpha", "1:inf:3", "-o", "o.parquet")),
    Case("grid axis count 0", "README", ("grid", "alpha", "C", "--alpha", "1:1024:0", "-o", "o.parquet")),
    Case("grid axis not numbers", "README", ("grid", "alpha", "C", "--alpha", "a,b", "-o", "o.parquet")),
    Case("grid log axis from 0", "README", ("grid", "alpha", "C", "--alpha", "0:10:3:log", "-o", "o.parquet")),
    Case("grid C axis beyond 1", "README", ("grid", "alpha", "C", "--C", "0.5:1.5:3", "-o", "o.parquet")),
    Case(
        "grid eps axis with 0", "README", ("grid", "alpha", "eps", "--eps", "0,0.05", "--C", "0.4", "-o", "o.parquet")
    ),
    Case(
        "grid 10^7 points",
        "#10.7",
        ("grid", "alpha", "C", "--alpha", "1:1024:10000:log", "--C", "0.05:0.95:1000", "-o", "o.parquet", "-q"),
    ),
    Case("grid unknown grid name", "README", ("grid", "--grid", "nosuchgrid", "-o", "o.parquet")),
    Case("grid --nmode 2", "README", ("grid", "--grid", "T.toml", "--nmode", "2", "-o", "o.parquet"), files=(TG,)),
    Case("grid --jobs 0", "README", ("grid", "--grid", "T.toml", "--jobs", "0", "-o", "o.parquet"), files=(TG,)),
    Case(
        "grid --seeds unknown",
        "README",
        ("grid", "--grid", "T.toml", "--seeds", "blob", "-o", "o.parquet"),
        files=(TG,),
    ),
    Case(
        "grid --perturbation<0",
        "README",
        ("grid", "--grid", "T.toml", "--perturbation", "-1", "-o", "o.parquet"),
        files=(TG,),
    ),
    # grid: malformed grid files
    Case(
        "gridfile TOML syntax",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text("[grid\nx = alpha\n")),),
    ),
    Case("gridfile empty", "README", ("grid", "--grid", "g.toml", "-o", "o.parquet"), files=(("g.toml", mk_text("")),)),
    Case(
        "gridfile binary",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00garbage")),),
    ),
    Case(
        "gridfile no [grid]",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text("[params]\neps = 0.05\n")),),
    ),
    Case(
        "gridfile unknown key",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text(TOML_HEAD + "colour = 'red'\n")),),
    ),
    Case(
        "gridfile x = 5",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text('[grid]\nx = 5\ny = "C"\n')),),
    ),
    Case(
        "gridfile axis is text",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text(TOML_HEAD + '[axes]\nalpha = "abc"\n')),),
    ),
    Case(
        "gridfile axis nested list",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text(TOML_HEAD + "[axes]\nalpha = [[1, 2], [3]]\n")),),
    ),
    Case(
        "gridfile eps = -1",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text(TOML_HEAD + "[params]\neps = -1\n")),),
    ),
    Case(
        "gridfile nmode = 'big'",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text(TOML_HEAD + "[params]\nnmode = 'big'\n")),),
    ),
    Case(
        "gridfile unknown param",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text(TOML_HEAD + "[params]\ngamma = 1\n")),),
    ),
    Case(
        "gridfile unknown seed",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text(TOML_HEAD + "[sweep]\nseeds = ['nope']\n")),),
    ),
    Case(
        "gridfile max_passes -1",
        "README",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text(TOML_HEAD + "[sweep]\nmax_passes = -1\n")),),
    ),
    Case(
        "gridfile is a folder", "README", ("grid", "--grid", "g.toml", "-o", "o.parquet"), files=(("g.toml", mk_dir),)
    ),
    Case(
        "gridfile coefficient 1e308",
        "#10.8",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(
            (
                "g.toml",
                mk_text(
                    TOML_HEAD + "[axes]\nalpha = [1, 4]\nC = [0.3, 0.4]\n"
                    "[params]\nkappa0 = 1e308\nnmode = 16\nnx = 64\n"
                ),
            ),
        ),
    ),
    # grid: the output store
    Case("grid -o foreign text file", "README", G(), files=(TG, (STORE, mk_text("my notes\n")))),
    Case("grid -o foreign Parquet", "README", G(), files=(TG, (STORE, mk_foreign_parquet))),
    Case("grid -o flow file", "README", G(), files=(TG, (STORE, mk_copy("fl.parquet")))),
    Case("grid -o truncated Parquet", "README", G(), files=(TG, (STORE, mk_bytes(b"PAR1" + b"\0" * 100)))),
    # a results file whose metadata is torn, beside its intact journal, is rebuilt from the
    # journal (#10.10's recovery): the census must come out identical
    Case("grid -o meta [1,2]", "#10.6", G(), files=(TG, (STORE, mk_store_meta(b"[1,2]"))), recover=True),
    Case("grid -o meta null", "#10.6", G(), files=(TG, (STORE, mk_store_meta(b"null"))), recover=True),
    Case("grid -o meta garbage", "#10.6", G(), files=(TG, (STORE, mk_store_meta(b"\xff{garbage"))), recover=True),
    Case("grid -o store in use", "README", G(), files=(TG, (STORE, mk_store)), lock=STORE + ".lock"),
    Case("grid -o other config", "README", G("--beta", "10"), files=(TG, (STORE, mk_store))),
    Case(
        "grid -o config diff in long list",
        "#10.9",
        (
            "grid",
            "alpha",
            "C",
            "--alpha",
            "1,4",
            "--C",
            ",".join(map(str, LONG_C[:-1] + [0.9])),
            "--nmode",
            "16",
            "--nx",
            "64",
            "-o",
            STORE,
            "-q",
            "--jobs",
            "1",
        ),
        files=((STORE + ".journal", mk_journal_long_c),),
        mention=r"0\.9\b|0\.339",
    ),
    Case("grid -o corrupt journal config", "#10.3", G(), files=(TG, (STORE, mk_store_edit(None)))),
    Case(
        "grid -o journal is a file",
        "README",
        G(),
        files=(TG, (STORE, mk_foreign_parquet), (STORE + ".journal", mk_journal_file)),
    ),
    Case("grid -o journal foreign folder", "#10.1", G(), files=(TG, (STORE + ".journal", mk_dir))),
    Case("grid -o is a folder", "README", G(), files=(TG, (STORE, mk_dir))),
    Case("grid -o no such folder", "README", ("grid", "--grid", "T.toml", "-o", "nodir/o.parquet"), files=(TG,)),
    Case(
        "grid -o truncated store, journal intact",
        "#10.10",
        G(),
        files=(TG, (STORE, mk_store_truncated)),
        recover=True,
        mention=r"journal|rebuil",
    ),
    # plot
    Case("plot no such file", "README", ("plot", "none.parquet", "-o", "figs")),
    Case("plot text file", "README", ("plot", "x.parquet", "-o", "figs"), files=(("x.parquet", mk_text("hello\n")),)),
    Case("plot truncated store", "README", ("plot", STORE, "-o", "figs"), files=((STORE, mk_store_truncated),)),
    Case(
        "plot foreign Parquet",
        "README",
        ("plot", "x.parquet", "-o", "figs"),
        files=(("x.parquet", mk_foreign_parquet),),
    ),
    Case("plot meta [1,2]", "#10.6", ("plot", STORE, "-o", "figs"), files=((STORE, mk_store_meta(b"[1,2]")),)),
    Case("plot meta null", "#10.6", ("plot", STORE, "-o", "figs"), files=((STORE, mk_store_meta(b"null")),)),
    Case("plot meta garbage", "#10.6", ("plot", STORE, "-o", "figs"), files=((STORE, mk_store_meta(b"\xffgarbage")),)),
    Case("plot missing column E", "README", ("plot", STORE, "-o", "figs"), files=((STORE, mk_store_drop_column("E")),)),
    Case(
        "plot --cut off grid", "README", ("plot", STORE, "-o", "figs", "--cut", "alpha=999"), files=((STORE, mk_store),)
    ),
    Case("plot --cut syntax", "README", ("plot", STORE, "-o", "figs", "--cut", "bogus"), files=((STORE, mk_store),)),
    Case("plot --only unknown", "README", ("plot", STORE, "-o", "figs", "--only", "pie"), files=((STORE, mk_store),)),
    Case("plot --dpi 0", "README", ("plot", STORE, "-o", "figs", "--dpi", "0"), files=((STORE, mk_store),)),
    Case("plot a state file", "README", ("plot", "st.json", "-o", "figs"), files=(ST,)),
    Case(
        "plot -o over foreign figure",
        "#10.11",
        ("plot", STORE, "-o", "figs", "--only", "phase"),
        files=((STORE, mk_store), ("figs", mk_plot_dir_with_foreign)),
    ),
    Case(
        "plot -o is a file",
        "README",
        ("plot", STORE, "-o", "figs"),
        files=((STORE, mk_store), ("figs", mk_text("not a folder\n"))),
    ),
    # show: state files
    Case(
        "show states null",
        "#10.5",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d.update(states=None))),),
    ),
    Case(
        "show states 5",
        "#10.5",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d.update(states=5))),),
    ),
    Case(
        "show states []",
        "README",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d.update(states=[]))),),
    ),
    Case(
        "show summary [1,2]",
        "#10.5",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d["states"][0].update(summary=[1, 2]))),),
    ),
    Case(
        "show N abc",
        "#10.5",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d["states"][0]["summary"].update(N="abc"))),),
    ),
    Case(
        "show seed ['a']",
        "#10.5",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d["states"][0].update(seed=["a"]))),),
    ),
    Case(
        "show coefficient 1e308",
        "#10.8",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d["states"][0]["x"].__setitem__(1, 1e308))),),
    ),
    Case(
        "show state x too short",
        "README",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d["states"][0].update(x=[0.0, 1.0]))),),
    ),
    Case(
        "show state params bad",
        "README",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d["states"][0]["params"].update(eps=-1))),),
    ),
    Case(
        "show state wrong format",
        "README",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d.update(format="other"))),),
    ),
    Case("show state not JSON", "README", ("show", "s.json", "-o", "f.png"), files=(("s.json", mk_text("{oops")),)),
    # show: stores
    Case("show store without --at", "README", ("show", STORE, "-o", "f.png"), files=((STORE, mk_store),)),
    Case(
        "show --at off grid",
        "README",
        ("show", STORE, "--at", "alpha=3,C=0.4", "-o", "f.png"),
        files=((STORE, mk_store),),
    ),
    Case("show --at syntax", "README", ("show", STORE, "--at", "alpha:4", "-o", "f.png"), files=((STORE, mk_store),)),
    Case("show --at one axis", "README", ("show", STORE, "--at", "alpha=4", "-o", "f.png"), files=((STORE, mk_store),)),
    Case(
        "show --at unknown axis",
        "README",
        ("show", STORE, "--at", "gamma=4,C=0.4", "-o", "f.png"),
        files=((STORE, mk_store),),
    ),
    Case(
        "show --branch absent",
        "README",
        ("show", STORE, "--at", TINY_AT, "--branch", "9", "-o", "f.png"),
        files=((STORE, mk_store),),
    ),
    Case(
        "show --at meta [1,2]",
        "#10.6",
        ("show", STORE, "--at", TINY_AT, "-o", "f.png"),
        files=((STORE, mk_store_meta(b"[1,2]")),),
    ),
    Case(
        "show --at meta null",
        "#10.6",
        ("show", STORE, "--at", TINY_AT, "-o", "f.png"),
        files=((STORE, mk_store_meta(b"null")),),
    ),
    Case(
        "show truncated store",
        "#10.10",
        ("show", STORE, "--at", TINY_AT, "-o", "f.png"),
        files=((STORE, mk_store_truncated),),
    ),
    Case(
        "show a flow file",
        "README",
        ("show", "fl.parquet", "-o", "f.png"),
        files=(("fl.parquet", mk_copy("fl.parquet")),),
    ),
    Case(
        "show -o over foreign file",
        "#10.11",
        ("show", STORE, "--at", TINY_AT, "-o", "mine.png"),
        files=((STORE, mk_store), ("mine.png", mk_bytes(b"my holiday photo\n"))),
    ),
    # flow
    Case(
        "flow states null",
        "#10.5",
        ("flow", "--state", "s.json", "-q", "-o", "o.parquet"),
        files=(("s.json", mk_state(lambda d: d.update(states=None))),),
    ),
    Case(
        "flow states 5",
        "#10.5",
        ("flow", "--state", "s.json", "-q", "-o", "o.parquet"),
        files=(("s.json", mk_state(lambda d: d.update(states=5))),),
    ),
    Case(
        "flow summary [1,2]",
        "#10.5",
        ("flow", "--state", "s.json", "-q", "-o", "o.parquet", "--t-end", "0.01"),
        files=(("s.json", mk_state(lambda d: d["states"][0].update(summary=[1, 2]))),),
    ),
    Case(
        "flow N abc",
        "#10.5",
        ("flow", "--state", "s.json", "-q", "-o", "o.parquet", "--t-end", "0.01"),
        files=(("s.json", mk_state(lambda d: d["states"][0]["summary"].update(N="abc"))),),
    ),
    Case(
        "flow seed ['a']",
        "#10.5",
        ("flow", "--state", "s.json", "-q", "-o", "o.parquet", "--t-end", "0.01"),
        files=(("s.json", mk_state(lambda d: d["states"][0].update(seed=["a"]))),),
    ),
    Case(
        "flow coefficient 1e308",
        "#10.8",
        ("flow", "--state", "s.json", "-q", "-o", "o.parquet", "--t-end", "0.01"),
        files=(("s.json", mk_state(lambda d: d["states"][0]["x"].__setitem__(1, 1e308))),),
    ),
    Case(
        "flow --index 99",
        "README",
        ("flow", "--state", "st.json", "--index", "99", "-q", "-o", "o.parquet"),
        files=(ST,),
    ),
    Case(
        "flow --from meta [1,2]",
        "#10.6",
        ("flow", "--from", STORE, "--at", TINY_AT, "--branch", "4", "-q", "-o", "o.parquet"),
        files=((STORE, mk_store_meta(b"[1,2]")),),
    ),
    Case(
        "flow --from meta null",
        "#10.6",
        ("flow", "--from", STORE, "--at", TINY_AT, "--branch", "4", "-q", "-o", "o.parquet"),
        files=((STORE, mk_store_meta(b"null")),),
    ),
    Case(
        "flow --from no branch",
        "README",
        ("flow", "--from", STORE, "--at", TINY_AT, "-q", "-o", "o.parquet"),
        files=((STORE, mk_store),),
    ),
    Case(
        "flow --from a flow file",
        "README",
        ("flow", "--from", "fl.parquet", "--at", TINY_AT, "--branch", "4", "-q", "-o", "o.parquet"),
        files=(("fl.parquet", mk_copy("fl.parquet")),),
    ),
    Case("flow --dt 0", "README", (*FLOW, "--dt", "0", "-o", "o.parquet")),
    Case("flow --t-end -1", "README", (*FLOW[:-3], "--t-end", "-1", "-q", "-o", "o.parquet")),
    Case("flow --tol 0", "README", (*FLOW, "--tol", "0", "-o", "o.parquet")),
    Case("flow --M 0", "README", (*FLOW, "--M", "0", "-o", "o.parquet")),
    Case("flow --no-closure", "README", (*FLOW, "--no-closure", "-o", "o.parquet")),
    Case("flow no start", "README", ("flow", "--alpha", "4", "--C", "0.4", "-q", "-o", "o.parquet")),
    Case("flow two starts", "README", (*FLOW, "--state", "st.json", "-o", "o.parquet"), files=(ST,)),
    Case(
        "flow unknown seed", "README", ("flow", "--alpha", "4", "--C", "0.4", "--seed", "blob", "-q", "-o", "o.parquet")
    ),
    Case("flow -o foreign file", "README", (*FLOW, "-o", "mine.parquet"), files=(("mine.parquet", mk_text("mine\n")),)),
    Case("flow -o store --force", "README", (*FLOW, "-o", STORE, "--force"), files=((STORE, mk_store),)),
    Case(
        "flow -o foreign Parquet --force",
        "README",
        (*FLOW, "-o", "mine.parquet", "--force"),
        files=(("mine.parquet", mk_foreign_parquet),),
    ),
    Case(
        "flow eps=0",
        "README",
        ("flow", "--alpha", "4", "--C", "0.4", "--eps", "0", "--seed", "acorn", "-q", "-o", "o.parquet"),
    ),
]


# -- issue 24: caps before work, inputs read as something else, bad results files ------------------
def mk_results_edit(col: str, make):
    """A copy of the fixture's results file (no journal beside it) whose column ``col`` is
    ``make(table)``, without a checksum (a file edited by a user's tool)."""

    def maker(fx: Path, d: Path, name: str) -> None:
        t = pq.read_table(fx / STORE)
        md = {k: v for k, v in (t.schema.metadata or {}).items() if k != b"loopsweep_sha256"}
        t = t.set_column(t.schema.get_field_index(col), col, make(t)).replace_schema_metadata(md)
        pq.write_table(t, d / name)

    return maker


BAD_RESULTS = {
    "N as strings": ("N", lambda t: pa.array([str(v) for v in t["N"].to_pylist()])),
    "N all null": ("N", lambda t: pa.nulls(t.num_rows, pa.int32())),
    "E as strings": ("E", lambda t: pa.array([str(v) for v in t["E"].to_pylist()])),
    "coef_h as strings": ("coef_h", lambda t: pa.array([str(v) for v in t["coef_h"].to_pylist()])),
    "coef_h 1e300": ("coef_h", lambda t: pa.array([[1e300] * len(v) for v in t["coef_h"].to_pylist()])),
}
READERS = {
    "info": ("info", "r.parquet"),
    "plot": ("plot", "r.parquet", "-o", "figs", "--only", "phase"),
    "show": ("show", "r.parquet", "--at", TINY_AT, "-o", "f.png"),
    "flow --from": ("flow", "--from", "r.parquet", "--at", TINY_AT, "--branch", "4", "-q", "-o", "o.parquet"),
    "boundaries": ("boundaries", "r.parquet", "-q", "-j", "1"),
    "export": ("export", "r.parquet", "-o", "x.csv"),
}
BIG_AXIS = TOML_HEAD + '[axes]\nalpha = "1:1024:100000000"\n'

CASES += [
    Case(
        "grid --jobs 1000",
        "#24.5",
        ("grid", "--grid", "T.toml", "--jobs", "1000", "-o", "o.parquet"),
        files=(TG,),
        mention=r"core",
    ),
    Case(
        "boundaries --jobs 1000",
        "#24.5",
        ("boundaries", STORE, "--jobs", "1000"),
        files=((STORE, mk_store),),
        mention=r"core",
    ),
    Case(
        "boundaries --steps 1e9",
        "#24.5",
        ("boundaries", STORE, "--steps", "1000000000"),
        files=((STORE, mk_store),),
        mention=r"cap of \d+",
    ),
    Case(
        "gridfile alpha COUNT 1e8",
        "#24.5",
        ("grid", "--grid", "g.toml", "-o", "o.parquet"),
        files=(("g.toml", mk_text(BIG_AXIS)),),
        mention=r"COUNT",
    ),
    Case(
        "grid --scheduler ''",
        "#24.7",
        ("grid", "--grid", "T.toml", "--backend", "dask", "--scheduler", "", "-o", "o.parquet"),
        files=(TG,),
        mention=r"scheduler",
    ),
    Case("solve --save ''", "#24.7", (*SOLVE, "--save", ""), mention=r"--save"),
    Case(
        "show state coef_h 1e300",
        "#24.7",
        ("show", "s.json", "-o", "f.png"),
        files=(("s.json", mk_state(lambda d: d["states"][0]["x"].__setitem__(0, 1e300))),),
    ),
    Case(
        "flow state coef_h 1e300",
        "#24.7",
        ("flow", "--state", "s.json", "-q", "-o", "o.parquet", "--t-end", "0.01"),
        files=(("s.json", mk_state(lambda d: d["states"][0]["x"].__setitem__(0, 1e300))),),
    ),
] + [
    Case(
        f"{reader} results {bad}",
        "#24.6",
        argv,
        files=(("r.parquet", mk_results_edit(*BAD_RESULTS[bad])),),
        mention=BAD_RESULTS[bad][0],
    )
    for bad in BAD_RESULTS
    for reader, argv in READERS.items()
]


def make_fixtures(fx: Path, store: Path | None = None, log=print) -> None:
    """The valid inputs the bad ones are made from: a tiny store, a state file, a flow file, a grid file."""
    fx.mkdir(parents=True, exist_ok=True)
    (fx / "T.toml").write_text(TINY_GRID)
    if store is not None:
        shutil.copy2(store, fx / STORE)
        shutil.copytree(Path(str(store) + ".journal"), fx / (STORE + ".journal"))
        if Path(str(store) + ".journal.json").exists():
            shutil.copy2(str(store) + ".journal.json", fx / (STORE + ".journal.json"))
    runs = [] if store is not None else [("grid", "--grid", "T.toml", "-o", STORE, "-q", "--jobs", "2")]
    runs += [(*SOLVE, "--save", "st.json"), (*FLOW, "-o", "fl.parquet")]
    procs = [Run(list(a), fx, f"fixture{k}") for k, a in enumerate(runs)]
    for p, a in zip(procs, runs, strict=True):
        if p.wait(600) != 0:
            sys.exit(f"soak: fixture `loopsweep {' '.join(a)}` failed: {p.stderr().strip()[-400:]}")


def snapshot(folder: Path) -> dict[str, tuple]:
    snap = {}
    for p in folder.rglob("*"):
        if p.is_file() and not p.name.startswith(".soak-"):
            snap[str(p.relative_to(folder))] = (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
    return snap


MEM_LIMIT_KB = 4 << 20  # address-space cap of a bad-input run: a runaway allocation fails instead of swamping the box


def run_case(case: Case, fx: Path, root: Path, timeout: float | None = None) -> dict:
    """Make the case's inputs in a fresh folder, run it (at most ``timeout`` s), classify the outcome."""
    d = root / f"{re.sub(r'[^A-Za-z0-9]+', '_', case.name)}-{hashlib.sha1(case.name.encode()).hexdigest()[:6]}"
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    for name, make in case.files:
        make(fx, d, name)
    before = snapshot(d)
    held = None
    if case.lock:
        held = open(d / case.lock, "a+")
        fcntl.flock(held.fileno(), fcntl.LOCK_EX)
        before = snapshot(d)
    t0 = time.monotonic()
    try:
        argv = ["/bin/sh", "-c", f'ulimit -v {MEM_LIMIT_KB} && exec "$@"', "sh", *LS, *case.argv]
        p = subprocess.run(
            argv,
            cwd=d,
            capture_output=True,
            text=True,
            errors="replace",
            timeout=min(case.timeout, timeout or case.timeout),
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        rc, err = p.returncode, p.stderr
    except subprocess.TimeoutExpired as e:
        rc, err = None, (e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or ""))
    finally:
        if held:
            held.close()
    wall = time.monotonic() - t0
    (d / ".soak-stderr").write_text(err)
    after = snapshot(d)
    changed = [k for k, v in before.items() if after.get(k) != v]
    new = sorted(set(after) - set(before))
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if rc is None:
        cls = "hung"
    elif "Traceback" in err:
        cls = "traceback"
    elif case.recover and rc == 0:
        rep = compare(census(fx / STORE), census(d / STORE))
        cls = "recovered" if rep["identical"] else "bad repair"
    elif rc not in case.codes:
        cls = f"exit {rc}"
    elif "RuntimeWarning" in err:
        cls = "warning"
    elif len(lines) != 1:
        cls = f"{len(lines)} lines"
    elif case.mention and not re.search(case.mention, lines[0]):
        cls = "vague"
    else:
        cls = "clean"
    altered = [] if cls == "recovered" else changed
    ok = cls in ("clean", "recovered") and not altered
    return {
        "name": case.name,
        "item": case.item,
        "cmd": case.argv[0],
        "exit": rc,
        "class": cls,
        "altered": altered,
        "new": new,
        "ok": ok,
        "wall": wall,
        "line": lines[0] if len(lines) == 1 else (lines[-1] if lines else ""),
    }


def bad_inputs(
    fx: Path, root: Path, cases=CASES, log=print, workers: int = 1, timeout: float | None = None
) -> list[dict]:
    """Every case, ``workers`` at a time (each is a subprocess); results in table order."""
    with concurrent.futures.ThreadPoolExecutor(max(1, workers)) as ex:
        out = list(ex.map(lambda c: run_case(c, fx, root, timeout), cases))
    for r in out:
        log(
            f"  {r['name']:<38} {r['cmd']:<5} {str(r['exit']):>4}  {r['class']:<10}"
            f"{' ALTERED ' + ','.join(r['altered']) if r['altered'] else ''}  {r['line'][:110]}"
        )
    return out


def bad_totals(res: list[dict]) -> dict:
    return {
        "tried": len(res),
        "clean": sum(r["class"] in ("clean", "recovered") for r in res),
        "tracebacks": sum(r["class"] == "traceback" for r in res),
        "altered": sum(bool(r["altered"]) for r in res),
    }


def bad_line(t: dict) -> str:
    return (
        f"bad inputs {t['tried']} / clean one-liners {t['clean']} / tracebacks {t['tracebacks']}"
        f" / files altered {t['altered']}"
    )


# -- main -------------------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--trials", type=int, default=20, help="random-instant kill -9 trials (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the kill instants (default 0)")
    ap.add_argument("--jobs", type=int, default=2, help="--jobs of the grid runs (default 2)")
    ap.add_argument("--grid", default="demo", help="grid of the crash trials, name or TOML file (default demo)")
    ap.add_argument("--keep", metavar="DIR", help="work in DIR and keep it (default: a temporary folder, removed)")
    ap.add_argument("--quick", action="store_true", help="3 trials on a tiny 2 x 3 grid (a minute or so)")
    ap.add_argument("--workers", type=int, default=2, help="bad inputs run this many at a time (default 2)")
    ap.add_argument("--no-targeted", action="store_true", help="skip the targeted crash trials")
    ap.add_argument(
        "--dask-trials", type=int, default=2, help="random kill -9 trials of a --backend dask run (default 2)"
    )
    ap.add_argument(
        "--corruptions", type=int, default=30, help="random journal/results corruptions, each rerun (default 30)"
    )
    ap.add_argument("--no-crash", action="store_true", help="bad inputs only")
    ap.add_argument("--no-bad", action="store_true", help="crash trials only")
    a = ap.parse_args(argv)
    root = Path(a.keep).resolve() if a.keep else Path(tempfile.mkdtemp(prefix="loopsweep-soak-"))
    root.mkdir(parents=True, exist_ok=True)
    grid = a.grid
    if a.quick:
        a.trials = min(a.trials, 3)
        (root / "tiny.toml").write_text(TINY_GRID)
        grid = str(root / "tiny.toml")
    elif Path(grid).exists():
        grid = str(Path(grid).resolve())
    print(f"loopsweep soak: {' '.join(LS)}; work folder {root}", flush=True)
    ok = True
    try:
        lines = []
        if not a.no_crash:
            soak = Soak(grid, a.jobs, root / "crash")
            cr = crash_safety(
                soak,
                a.trials,
                a.seed,
                targeted=not a.no_targeted,
                log=lambda s: print(s, flush=True),
                dask_trials=a.dask_trials,
                corruptions=a.corruptions,
            )
            lines.append(crash_line(crash_totals(cr["random"])))
            if cr["corrupt"]:
                lines.append(corruption_line(cr["corrupt"]))
                ok &= all(r["ok"] for r in cr["corrupt"])
            if cr["targeted"]:
                lines.append("targeted: " + crash_line(crash_totals(cr["targeted"])))
                lines.append(
                    f"targeted trials {len(cr['targeted'])} / passed {sum(r['ok'] for r in cr['targeted'])}: "
                    + ", ".join(f"{r['kind']} {'ok' if r['ok'] else 'FAIL'}" for r in cr["targeted"])
                )
            ok &= all(r["ok"] for r in cr["random"] + cr["targeted"])
        if not a.no_bad:
            fx = root / "fixtures"
            print("bad inputs:", flush=True)
            print(f"  {'input':<38} {'cmd':<5} {'exit':>4}  {'class':<10}  stderr", flush=True)
            make_fixtures(fx)
            res = bad_inputs(fx, root / "bad", log=lambda s: print(s, flush=True), workers=a.workers)
            lines.append(bad_line(bad_totals(res)))
            ok &= all(r["ok"] for r in res)
            bad = [r for r in res if not r["ok"]]
            if bad:
                print("failing bad inputs:")
                for r in bad:
                    alt = " altered " + ",".join(r["altered"]) if r["altered"] else ""
                    print(f"  [{r['item']}] {r['name']}: {r['class']}{alt}")
        print()
        print("\n".join(lines))
    finally:
        if not a.keep:
            shutil.rmtree(root, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
