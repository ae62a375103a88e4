"""Issue #10 (items 4, 5, 7, 8, 11, 13, 14, 15): one line for every bad input, no leaked
process or folder, honest exit codes, and figures that mark what is not a confirmed,
physical minimum."""

import contextlib
import json
import os
import resource
import signal
import subprocess
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from clirun import LOOPSWEEP, run, wait_for

from loopsweep.cli import grid_cmd, options
from loopsweep.cli.app import Terminated
from loopsweep.core.params import Params
from loopsweep.errors import GridError, ParamError, RunError
from loopsweep.plots import branch_census, energy_cuts
from loopsweep.sweep import plane as SP
from loopsweep.sweep.census import Census
from loopsweep.sweep.engine import Summary
from loopsweep.sweep.grid import make_grid
from loopsweep.sweep.io.store import read_results

ROOT = Path(__file__).resolve().parents[1]
TINY = """[grid]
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
SOLVE = ["solve", "--alpha", "4", "--C", "0.4", "--nmode", "8", "--nx", "32", "--seed", "circle"]


def one_line(code, err, needle, status=2):
    assert code == status, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "Warning" not in err
    assert needle in lines[0], lines[0]


# ---- item 5: malformed state files ----------------------------------------------------------
@pytest.fixture(scope="module")
def state_doc(tmp_path_factory):
    path = tmp_path_factory.mktemp("state") / "s.json"
    code, _, err = run([*SOLVE, "--save", str(path)])
    assert code == 0, err
    return json.loads(path.read_text())


BAD_STATES = {
    "states null": (lambda d: d.update(states=None), "'states' must be a list"),
    "states 5": (lambda d: d.update(states=5), "'states' must be a list"),
    "state not an object": (lambda d: d.update(states=[7]), "state 0 must be an object"),
    "summary [1,2]": (lambda d: d["states"][0].update(summary=[1, 2]), "'summary' must be an object"),
    "N abc": (lambda d: d["states"][0]["summary"].update(N="abc"), "summary N must be an integer"),
    "E text": (lambda d: d["states"][0]["summary"].update(E="low"), "summary E must be a number"),
    "seed list": (lambda d: d["states"][0].update(seed=["a"]), "'seed' must be a string"),
    "coefficient 1e308": (lambda d: d["states"][0]["x"].__setitem__(1, 1e308), "above 1e+06"),
    "x nested": (lambda d: d["states"][0].update(x=[[1.0]]), "flat list"),
}


@pytest.mark.parametrize("case", sorted(BAD_STATES))
@pytest.mark.parametrize("command", ["show", "flow"])
def test_malformed_state_files_get_one_line(state_doc, tmp_path, case, command):
    edit, needle = BAD_STATES[case]
    doc = json.loads(json.dumps(state_doc))
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    args = ["show", str(path)] if command == "show" else ["flow", "--state", str(path), "-o", str(tmp_path / "f.pq")]
    code, _, err = run(args)
    one_line(code, err, needle)
    assert sorted(os.listdir(tmp_path)) == ["bad.json"]  # nothing written


# ---- items 7 and 8: sizes and magnitudes refused before anything runs -----------------------
def test_huge_nmode_is_refused_with_its_memory_unless_allowed():
    code, _, err = run(["solve", "--alpha", "4", "--C", "0.4", "--nmode", "100000", "--nx", "200002"])
    one_line(code, err, "9·(2·100000+1)² doubles = 2.88 TB")  # 8 B · 9 · 200001² = 2.88e12 B
    options.check_nmode(options.MAX_NMODE, False)  # the limit itself is accepted
    options.check_nmode(10 * options.MAX_NMODE, True)  # and --allow-large lifts it


def test_huge_grid_is_refused_with_memory_and_time_unless_allowed(tmp_path):
    out = tmp_path / "o.parquet"
    args = ["grid", "alpha", "C", "--alpha", "1:1024:10000:log", "--C", "0.05:0.95:1000", "-o", str(out), "-q"]
    code, _, err = run(args)
    one_line(code, err, "10,000,000 points, above 100,000")
    assert "GB of memory" in err and " h on 2 job(s)" in err
    assert not out.exists() and not Path(str(out) + ".journal").exists()
    options.check_grid_size(options.MAX_GRID_POINTS, 32, 2, False)
    with pytest.raises(GridError):
        options.check_grid_size(options.MAX_GRID_POINTS + 1, 32, 2, False)
    options.check_grid_size(10**7, 32, 2, True)


def test_absurd_magnitudes_are_refused():
    for name, v in (("alpha", 1e7), ("beta", 1e11), ("kappa0", 1e7)):
        with pytest.raises(ParamError, match="supported range"):
            Params(**{name: v})
    Params(kappa0=-1e6, alpha=1e6, beta=1e10)  # the bounds themselves are accepted
    code, _, err = run(["solve", "--alpha", "4", "--C", "0.4", "--kappa0", "1e300"])
    one_line(code, err, "kappa0=1e+300 is beyond the supported range")


def test_non_finite_axis_gives_one_line_and_no_runtime_warning(tmp_path):
    # in a subprocess: a RuntimeWarning would be printed on stderr there (here pytest raises it)
    p = subprocess.run(
        [*LOOPSWEEP, "grid", "alpha", "C", "--alpha", "1:inf:3", "-o", str(tmp_path / "o.parquet")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    one_line(p.returncode, p.stderr, "values must be finite")
    g = tmp_path / "g.toml"
    g.write_text(TINY.replace("alpha = [1, 4]", 'alpha = "1:inf:3"'))
    p = subprocess.run(
        [*LOOPSWEEP, "grid", "--grid", str(g), "-o", str(tmp_path / "o.parquet")], capture_output=True, text=True
    )
    one_line(p.returncode, p.stderr, "values must be finite")


# ---- item 11: no silent overwrite, honest exit codes -----------------------------------------
@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiny")
    (d / "t.toml").write_text(TINY)
    code, _, err = run(["grid", "--grid", str(d / "t.toml"), "-o", str(d / "t.parquet"), "-q", "-j", "1"])
    assert code == 0, err
    return d / "t.parquet"


def test_show_and_plot_refuse_existing_files_unless_forced(tiny_store, tmp_path):
    mine = tmp_path / "mine.png"
    mine.write_bytes(b"my picture")
    code, _, err = run(["show", str(tiny_store), "--at", "alpha=4,C=0.4", "-o", str(mine)])
    one_line(code, err, "exists; use --force")
    assert mine.read_bytes() == b"my picture"
    code, _, err = run(["show", str(tiny_store), "--at", "alpha=4,C=0.4", "-o", str(mine), "--force"])
    assert code == 0, err and mine.read_bytes().startswith(b"\x89PNG")
    fig = tmp_path / "t-phase_map.png"
    fig.write_bytes(b"mine too")
    code, _, err = run(["plot", str(tiny_store), "-o", str(tmp_path), "--only", "phase,cuts"])
    one_line(code, err, "t-phase_map.png exists")
    assert fig.read_bytes() == b"mine too" and not (tmp_path / "t-energy_cuts.png").exists()  # nothing drawn
    code, _, err = run(["plot", str(tiny_store), "-o", str(tmp_path), "--only", "phase", "--force"])
    assert code == 0, err
    assert fig.read_bytes().startswith(b"\x89PNG")


def test_show_warns_on_an_incomplete_store(tiny_store, tmp_path):
    t = pq.read_table(tiny_store)
    meta = json.loads(t.schema.metadata[b"loopsweep"])
    meta["complete"] = False
    inc = tmp_path / "inc.parquet"
    pq.write_table(t.replace_schema_metadata({**t.schema.metadata, b"loopsweep": json.dumps(meta).encode()}), inc)
    code, _, err = run(["show", str(inc), "--at", "alpha=4,C=0.4", "-o", str(tmp_path / "s.png")])
    assert code == 0
    assert err.count("warning") == 1 and "not complete" in err


def test_solve_exits_1_when_every_seed_fails():
    # κ0 = 100: the peanut seed ends max_iter (issue #9's hard case).  (A --tol below round-off no
    # longer fails: the KKT tolerance has a floor relative to the Hessian's scale.)
    code, _, err = run(
        ["solve", "--alpha", "64", "--C", "0.43", "--kappa0", "100", "--seed", "peanut", "--nmode", "16"]
    )
    assert code == 1
    assert "every seed failed" in err


def test_grid_exit_status_says_whether_it_fully_succeeded(tiny_store, monkeypatch):
    def fake_run(failures, complete):
        s = Summary()
        s.complete, s.failures, s.passes, s.solves_per_pass = complete, failures, 2, [10, 3, 2]
        s.failure_statuses = {"max_iter": failures} if failures else {}
        return lambda self, **kw: s

    base = ["grid", "--grid", str(tiny_store.parent / "t.toml"), "-o", str(tiny_store.parent / "x.parquet"), "-q"]
    for failures, complete, want in ((0, True, 0), (1, True, 1), (0, False, 1)):
        monkeypatch.setattr(grid_cmd.Sweep, "run", fake_run(failures, complete))
        code, out, err = run([*base, "-j", "1"])
        assert code == want, (failures, complete, err)
        # the resolution check's solves are not a pass
        assert "solves per pass: 10, 3; resolution check: 2 solves" in out


# ---- item 4: signals, killed workers and main, full disk -------------------------------------
def _session(sid: int) -> list[int]:
    """Live pids of session ``sid`` (a run started with start_new_session: loky workers keep it)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                out.append(int(d))
    return out


def _children(pid: int) -> list[int]:
    return [
        p
        for p in _session(pid)
        if p != pid and Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[1] == str(pid)
    ]


@pytest.fixture
def started():
    """Runs started by a test; whatever a failing test leaves running is killed and reaped."""
    procs = []
    yield procs
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        for q in _session(p.pid):
            with contextlib.suppress(ProcessLookupError):
                os.kill(q, signal.SIGKILL)


def _default_sigint():
    """In the child: SIGINT back to its default disposition.  A shell starts a background job
    (`cmd &` without job control, e.g. `nohup bash -c '.ci/run' &`) with SIGINT ignored, every
    descendant inherits that, and Python then installs no KeyboardInterrupt handler — so the run
    would ignore the test's SIGINT (as a background job should ignore Ctrl-C) and finish with 0."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_grid(tmp_path, started, jobs=2):
    (tmp_path / "t.toml").write_text(TINY)
    p = subprocess.Popen(
        [*LOOPSWEEP, "grid", "--grid", "t.toml", "-o", "S.parquet", "-q", "-j", str(jobs)],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=_default_sigint,
    )
    started.append(p)
    return p


def _shm(pid: int) -> list:
    """joblib memmapping folders of the run whose main process is ``pid`` (joblib names them
    joblib_memmapping_folder_<pid>_...; other runs on the machine have their own)."""
    return sorted(Path("/dev/shm").glob(f"joblib_memmapping_folder_{pid}_*")) if Path("/dev/shm").exists() else []


@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_sigterm_and_sigint_stop_cleanly_with_a_resume_hint(tmp_path, started, sig, status):
    p = _start_grid(tmp_path, started)
    assert wait_for(lambda: len(_children(p.pid)) >= 2), "no workers started"
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    one_line(
        p.returncode,
        err.split("\n", 1)[1] if err.startswith("loopsweep grid: starting") else err,
        "rerun the same command to resume",
        status,
    )
    assert wait_for(lambda: _session(p.pid) == [], 60), "processes of the run still alive"
    assert _shm(p.pid) == []
    assert (
        subprocess.run([*LOOPSWEEP, "grid", "--grid", "t.toml", "-o", "S.parquet", "-q"], cwd=tmp_path).returncode == 0
    )


class _StartUpInterrupted:
    """A stand-in for joblib's Parallel caught as loky starts its manager thread: the interrupt
    lands in Thread.start(), and the pool's shutdown then raises RuntimeError over it (the
    race a SIGINT right after the workers spawn hit in CI)."""

    def __init__(self, interrupt):
        self.interrupt = interrupt

    def _fail(self):
        if self.interrupt is None:
            raise RuntimeError("a pool that fails on its own")
        try:
            raise self.interrupt
        except KeyboardInterrupt:
            raise RuntimeError("cannot join thread before it is started") from None

    def __call__(self, tasks):
        self._fail()

    def __exit__(self, *exc):
        self._fail()


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt(), Terminated()], ids=["SIGINT", "SIGTERM"])
def test_an_interrupt_during_pool_start_up_stays_an_interrupt(interrupt):
    from loopsweep.sweep.executors import LokyExecutor

    ex = LokyExecutor(2)
    ex._par = _StartUpInterrupted(interrupt)
    with pytest.raises(KeyboardInterrupt) as caught:
        list(ex.map([[{}]], {}))
    assert caught.value is interrupt  # the same object: Terminated stays Terminated (exit 143)
    assert ex.__exit__(KeyboardInterrupt, interrupt, None) is False  # no RuntimeError over it
    # an interrupt behind a failed shutdown on a normal exit is raised, not lost
    ex._par = _StartUpInterrupted(interrupt)
    with pytest.raises(KeyboardInterrupt) as caught:
        ex.__exit__(None, None, None)
    assert caught.value is interrupt
    # a failure with no interrupt behind it is not hidden
    ex._par = _StartUpInterrupted(None)
    with pytest.raises(RuntimeError, match="on its own"):
        list(ex.map([[{}]], {}))
    with pytest.raises(RuntimeError, match="on its own"):
        ex.__exit__(None, None, None)


def test_kill_9_of_the_main_process_only_takes_the_workers_with_it(tmp_path, started):
    p = _start_grid(tmp_path, started)
    assert wait_for(lambda: len(_children(p.pid)) >= 2), "no workers started"
    os.kill(p.pid, signal.SIGKILL)
    p.communicate(timeout=60)
    # the workers notice within PARENT_POLL_S, and loky's resource trackers end when they do;
    # 60 s is a generous bound on a loaded machine, not a timing claim
    assert wait_for(lambda: _session(p.pid) == [], 60), [
        Path(f"/proc/{q}/cmdline").read_text() for q in _session(p.pid)
    ]


def test_a_killed_worker_gives_one_line_and_the_run_resumes(tmp_path, started):
    p = _start_grid(tmp_path, started)
    assert wait_for(lambda: len(_children(p.pid)) >= 2 and any((tmp_path / "S.parquet.journal").glob("*.parquet")))
    workers = [q for q in _children(p.pid) if "popen_loky" in Path(f"/proc/{q}/cmdline").read_text()]
    assert workers
    os.kill(workers[0], signal.SIGKILL)
    _, err = p.communicate(timeout=120)
    if p.returncode == 0:  # the worker was idle at the end of the run: nothing was lost either
        return
    err = err.split("\n", 1)[1]
    one_line(p.returncode, err, "a worker process died", 1)
    assert (
        subprocess.run([*LOOPSWEEP, "grid", "--grid", "t.toml", "-o", "S.parquet", "-q"], cwd=tmp_path).returncode == 0
    )


def test_full_disk_gives_one_line(tmp_path):
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (30 * 1024, 30 * 1024))  # `ulimit -f 30`

    (tmp_path / "t.toml").write_text(TINY)
    p = subprocess.run(
        [*LOOPSWEEP, "grid", "--grid", "t.toml", "-o", "S.parquet", "-q", "-j", "1"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        preexec_fn=limit,
    )
    err = p.stderr.split("\n", 1)[1] if p.stderr.startswith("loopsweep grid: starting") else p.stderr
    one_line(p.returncode, err, "rerun the same command", 1)
    assert (
        subprocess.run(
            [*LOOPSWEEP, "grid", "--grid", "t.toml", "-o", "S.parquet", "-q", "-j", "1"], cwd=tmp_path
        ).returncode
        == 0
    )


def test_run_error_is_exit_1_not_bad_input():
    assert RunError("x").exit_code == 1


# ---- items 13 and 14: unconfirmed and self-intersecting branches are marked --------------------
def test_unconfirmed_branches_are_marked_in_cuts_and_show(tiny_store):
    df, meta = read_results(tiny_store)
    df = df.copy()
    df["verify_status"] = "confirmed"
    k = int(np.flatnonzero(df["N"] == df["N"].max())[0])
    df.loc[k, "verify_status"] = "moved"
    res = energy_cuts(df, meta, [int(df.loc[k, "i"])])
    (panel,) = res.unconfirmed.values()
    assert panel[int(df.loc[k, "N"])][int(df.loc[k, "j"])]
    assert sum(u.sum() for u in panel.values()) == 1  # only that one
    pl = SP.plane(df, meta)
    notes = [s.note for s in SP.states_at(pl, int(df.loc[k, "i"]), int(df.loc[k, "j"]))]
    assert sum("not confirmed at 2× N_mode: moved" in n for n in notes) == 1


def test_solve_notes_a_weakly_stable_minimum():
    # the N = 6 polygon at the Table 1 point, N_mode = 32: min_eig ≈ 2.6e-3 < 0.05 (README), and
    # it slides to N = 4 at 48, 64 and 96 modes (sweep.grid's comment on verify_eig).  Issue 23:
    # solve re-checks it at 64 modes itself, so instead of a note asking for that check it warns
    # that the minimum is not one there, and the table says "moved-at-64"
    code, out, err = run(
        ["solve", "--alpha", "1024", "--C", "0.43", "--convention", "table", "--seed", "polygon", "--nmode", "32"]
    )
    assert code == 0
    assert "N=6 minimum at nmode=32 is not one at nmode=64 (moved" in err
    assert "moved-at-64" in out


def test_admissible_ground_state_skips_self_intersecting_branches(tiny_store, tmp_path):
    df, meta = read_results(tiny_store)
    df = df.copy()
    two = df.groupby(["i", "j"]).filter(lambda g: len(g) >= 2)
    i, j = int(two.iloc[0]["i"]), int(two.iloc[0]["j"])
    at = (df["i"] == i) & (df["j"] == j)
    g0 = df.index[at & df["is_ground_state"]][0]
    df.loc[g0, "self_intersect"] = True
    adm = SP.admissible_ground(df)
    new = adm[at & adm["is_ground_state"]]
    assert len(new) == 1 and new.index[0] != g0
    assert new.iloc[0]["E"] == df[at & ~df["self_intersect"]]["E"].min()
    clean = ~at & ~df.groupby(["i", "j"])["self_intersect"].transform("any")  # points left as they were
    assert (adm.loc[clean, "is_ground_state"] == df.loc[clean, "is_ground_state"]).all()
    code, out, err = run(["plot", str(tiny_store), "-o", str(tmp_path), "--only", "phase", "--admissible"])
    assert code == 0, err


# ---- item 15: README, grids, .gitignore, the summary and the ground-state table ---------------
def test_readme_grid_examples_write_distinct_files_and_match_the_grid_files():
    text = (ROOT / "README.md").read_text()
    block = text.split("## `loopsweep grid`", 1)[1].split("```", 2)[1]
    outs = [line.split(" -o ")[1].split()[0] for line in block.splitlines() if line.startswith("loopsweep grid")]
    assert len(outs) == 4 and len(set(outs)) == 4
    assert "--grid k0C_alpha64" in block
    head = (ROOT / "grids" / "alphaC_eps015.toml").read_text().split("[grid]")[0]
    assert "0.05" not in head and "ε = 0.15" in head
    assert "*.parquet.journal/" in (ROOT / ".gitignore").read_text().split()


def test_ground_state_table_columns_line_up():
    g = make_grid("alpha", "C", {"alpha": [1, 16, 1024], "C": [0.3, 0.4]}, {"nmode": 8, "nx": 32})
    lines = Census(g).ground_map().splitlines()[1:]
    widths = {len(line.rstrip()) for line in lines[:-1]}
    assert len(widths) == 1  # every row of cells equally long
    labels = lines[-1].split("   (")[0]
    assert len(labels.rstrip()) == widths.pop()  # the α labels end where the cells end


def test_census_figure_marks_self_intersecting_branches(tiny_store):
    df, meta = read_results(tiny_store)
    df = df.copy()
    df["self_intersect"] = False
    r = df.iloc[0]
    at = (df["i"] == r["i"]) & (df["j"] == r["j"]) & (df["N"] == r["N"])
    df.loc[at, "self_intersect"] = True
    res = branch_census(df, meta)
    N = int(r["N"])
    assert res.crossed[N][int(r["i"]), int(r["j"])] and res.crossed[N].sum() == 1
    assert sum(X.sum() for X in res.crossed.values()) == 1
    drawn = [ln for ax in res.axes.values() for ln in ax.lines if (ln.get_gid() or "").startswith("crossed")]
    assert len(drawn) == 1


# ---- issue 24: solve --save that would save nothing, or cannot write -------------------------------
@pytest.mark.parametrize("name", ["", "   "])
def test_solve_save_to_an_empty_name_is_refused_before_the_solve(name):
    code, out, err = run([*SOLVE, "--save", name])
    one_line(code, err, "--save needs a file name")
    assert out == ""  # refused before any solve


def test_solve_save_that_cannot_write_says_the_results_were_printed(tmp_path, monkeypatch):
    """A folder that refuses the write (read-only, as a non-root user sees it: root passes the
    access check, so the write itself fails) after the solve: one line, exit 2, the table printed."""
    from loopsweep.sweep.io import statefile

    def refuse(path, states):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(statefile, "write_states", refuse)
    code, out, err = run([*SOLVE, "--save", str(tmp_path / "st.json")])
    lines = [ln for ln in err.splitlines() if ln.startswith("loopsweep: error")]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert "cannot write" in lines[0] and "Permission denied" in lines[0] and "results above were printed" in lines[0]
    assert "circle" in out  # the solve's table is on stdout
    assert not (tmp_path / "st.json").exists()


# ---- issue 24, item 6: results files with wrong types, nulls, absurd coefficients ------------------
def _edited(src, dst, col, make):
    """A copy of results file ``src`` whose column ``col`` is ``make(table)`` (no checksum: an
    edited file, as a user's tool would write it)."""
    import pyarrow as pa

    t = pq.read_table(src)
    md = {k: v for k, v in (t.schema.metadata or {}).items() if k != b"loopsweep_sha256"}
    t = t.set_column(t.schema.get_field_index(col), col, make(t, pa)).replace_schema_metadata(md)
    pq.write_table(t, dst)


BAD_RESULTS = {
    "N as strings": ("N", lambda t, pa: pa.array([str(v) for v in t["N"].to_pylist()])),
    "N all null": ("N", lambda t, pa: pa.nulls(t.num_rows, pa.int32())),
    "E as strings": ("E", lambda t, pa: pa.array([str(v) for v in t["E"].to_pylist()])),
    "coef_h as strings": ("coef_h", lambda t, pa: pa.array([str(v) for v in t["coef_h"].to_pylist()])),
    "coef_h 1e300": ("coef_h", lambda t, pa: pa.array([[1e300] * len(v) for v in t["coef_h"].to_pylist()])),
    "coef_c NaN": ("coef_c", lambda t, pa: pa.array([[float("nan")] * len(v) for v in t["coef_c"].to_pylist()])),
    "branch null": ("branch", lambda t, pa: pa.nulls(t.num_rows, pa.int32())),
}
READERS = {
    "info": lambda f, d: ["info", f],
    "plot": lambda f, d: ["plot", f, "-o", str(d / "figs"), "--only", "phase"],
    "show": lambda f, d: ["show", f, "--at", "alpha=4,C=0.4", "-o", str(d / "s.png")],
    "flow --from": lambda f, d: (
        ["flow", "--from", f, "--at", "alpha=4,C=0.4", "--branch", "4", "-q"]
        + ["-o", str(d / "fl.parquet"), "--t-end", "0.01"]
    ),
    "boundaries": lambda f, d: ["boundaries", f, "-o", str(d / "b.parquet"), "-q", "-j", "1"],
    "export": lambda f, d: ["export", f, "-o", str(d / "x.csv")],
}


@pytest.mark.parametrize("bad", sorted(BAD_RESULTS))
def test_every_reader_refuses_a_bad_results_file_in_one_line(tiny_store, tmp_path, bad):
    col, make = BAD_RESULTS[bad]
    f = tmp_path / "bad.parquet"
    _edited(tiny_store, f, col, make)
    for reader, argv in READERS.items():
        code, _, err = run(argv(str(f), tmp_path))
        assert code == 2, f"{reader}: exit {code}: {err[-400:]}"
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and "Traceback" not in err and "Warning" not in err, f"{reader}: {err[-400:]}"
        assert "bad.parquet" in lines[0] and col in lines[0], f"{reader}: {lines[0]}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.parquet"]  # nothing written


def test_the_unedited_copy_is_read_by_every_reader(tiny_store, tmp_path):
    """The same edit with the column unchanged: every reader accepts it (the refusals above are the edits')."""
    f = tmp_path / "ok.parquet"
    _edited(tiny_store, f, "N", lambda t, pa: t["N"])
    for reader, argv in READERS.items():
        code, _, err = run(argv(str(f), tmp_path))
        assert code == 0, f"{reader}: exit {code}: {err[-400:]}"
