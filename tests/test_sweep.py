"""The sweep engine and its store: fixed point, resume, kill -9, determinism, refusals."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from clirun import run

from loopsweep.core import Params
from loopsweep.core.distance import same_state
from loopsweep.core.errorest import error_estimate
from loopsweep.sweep.grid import make_grid

# A 3 × 4 plane at N_mode = 16 with wide interfaces (ε = 0.15, well resolved at 16 modes)
SMALL = [
    "grid",
    "alpha",
    "C",
    "--alpha",
    "16,64,256",
    "--C",
    "0.3,0.4,0.5,0.6",
    "--eps",
    "0.15",
    "--nmode",
    "16",
    "--nx",
    "64",
    "-q",
]


def census(path):
    """The branch set: (i, j, N, E rounded to 1e-9) — independent of timings."""
    d = pd.read_parquet(path)
    return sorted((int(r.i), int(r.j), int(r.N), round(float(r.E), 9)) for r in d.itertuples())


def journal(path):
    return pd.read_parquet(str(path) + ".journal")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("small")
    out = d / "r.parquet"
    code, so, se = run(SMALL + ["-o", str(out), "--jobs", "1"])
    assert code == 0, se
    return out, so


def test_fixed_point_and_summary(small_run):
    out, so = small_run
    d = pd.read_parquet(out)
    meta = json.loads(__import__("pyarrow.parquet", fromlist=["x"]).read_schema(out).metadata[b"loopsweep"])
    assert meta["complete"] is True
    assert meta["passes"] == len(meta["solves_per_pass"])
    # the fixed point: replaying the engine's rule, the last pass found nothing new —
    # every branch's origin pass is earlier than the last pass
    assert meta["passes"] > 1  # this grid needs neighbour passes (pass 0 alone is no fixed point test)
    assert d["pass"].max() < meta["passes"] - 1
    assert "complete:" in so and "ground-state N" in so
    # every grid point has at least the uniform state or a phase-separated minimum
    assert len(d.groupby(["i", "j"])) == 12


def test_branches_distinct_and_ground_state_lowest(small_run):
    out, _ = small_run
    d = pd.read_parquet(out)
    assert d["stable"].all() and (d["status"] == "converged").all()
    assert (d["min_eig"] >= -1e-6).all()
    for (_, _), g in d.groupby(["i", "j"]):
        gs = g[g.is_ground_state]
        assert len(gs) == 1
        assert gs.E.iloc[0] == g.E.min()
        assert list(g.sort_values("branch").E) == sorted(g.E)
        # no two branches of one N are the same state (issue 23: the duplicate test is the
        # distance modulo shift and reversal, energy its pre-filter; two distinct minima may
        # lie within 1e-5 in E)
        for _n, gn in g.groupby("N"):
            xs = [np.concatenate([r.coef_h, r.coef_k, r.coef_c]) for r in gn.itertuples()]
            for a in range(len(xs)):
                for b in range(a + 1, len(xs)):
                    assert not same_state(xs[a], xs[b])


def test_stored_coefficients_reproduce_energies(small_run):
    from loopsweep.core import Params, energy_parts

    out, _ = small_run
    d = pd.read_parquet(out)
    for r in d.head(10).itertuples():
        p = Params(
            alpha=r.alpha,
            beta=r.beta,
            eps=r.eps,
            kappa0=r.kappa0,
            m=r.m,
            C=r.C,
            nmode=r.nmode,
            nx=r.nx,
            convention=r.convention,
            closure=r.closure,
        )
        x = np.concatenate([r.coef_h, r.coef_k, r.coef_c])
        assert energy_parts(x, p)["E"] == pytest.approx(r.E, rel=1e-12)


def test_rerun_does_no_new_solve(small_run):
    out, _ = small_run
    before = census(out)
    nparts = len(list(Path(str(out) + ".journal").glob("part-*")))
    code, so, se = run(SMALL + ["-o", str(out), "--jobs", "1"])
    assert code == 0, se
    assert "0 solves in this run" in so
    assert len(list(Path(str(out) + ".journal").glob("part-*"))) == nparts
    assert census(out) == before


def test_parallel_run_identical_apart_from_timings(small_run, tmp_path):
    out, _ = small_run
    out2 = tmp_path / "r2.parquet"
    code, _, se = run(SMALL + ["-o", str(out2), "--jobs", "2"])
    assert code == 0, se
    a, b = pd.read_parquet(out), pd.read_parquet(out2)
    drop = ["wall_s"]
    a = a.drop(columns=drop).sort_values(["i", "j", "branch"]).reset_index(drop=True)
    b = b.drop(columns=drop).sort_values(["i", "j", "branch"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)


def test_kill_9_then_resume_gives_the_same_census(small_run, tmp_path):
    out, _ = small_run
    ref = census(out)
    out3 = tmp_path / "k.parquet"
    cmd = [sys.executable, "-m", "loopsweep"] + SMALL + ["-o", str(out3), "--jobs", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    jdir = Path(str(out3) + ".journal")
    deadline = time.time() + 120
    # kill once some, but not all, batches of the second pass are on disk
    while time.time() < deadline and proc.poll() is None:
        parts = list(jdir.glob("part-p001-*")) if jdir.exists() else []
        if len(parts) >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the run finished before it could be killed; the test grid is too small"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_rows = len(journal(out3))
    code, so, se = run(SMALL + ["-o", str(out3), "--jobs", "1"])
    assert code == 0, se
    import re

    reused = int(re.search(r"\((\d+) reused from the journal\)", so).group(1))
    assert reused > 0  # the journal survived and was used
    assert census(out3) == ref
    # the resume journaled what the kill had left unsolved (rows, not files: every pass's
    # parts are merged into one file when the pass ends)
    assert len(journal(out3)) > killed_rows
    assert journal(out3)["task_key"].is_unique


def test_configuration_mismatch_refused(small_run):
    out, _ = small_run
    before = out.read_bytes()
    args = [a if a != "0.15" else "0.1" for a in SMALL]
    code, so, se = run(args + ["-o", str(out)])
    assert code == 2
    line = se.strip()
    assert "\n" not in line and "different configuration" in line and "eps" in line
    assert "-o NEW.parquet" in line
    assert out.read_bytes() == before


def test_second_run_on_a_locked_store_refuses(tmp_path):
    import fcntl

    out = tmp_path / "l.parquet"
    lock = open(str(out) + ".lock", "a+")
    fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    try:
        code, _, se = run(SMALL + ["-o", str(out)])
    finally:
        lock.close()
    assert code == 2 and "in use by another loopsweep run" in se
    assert not out.exists()


BAD = [
    (["grid", "alpha", "gamma"], "unknown axis 'gamma'"),
    (["grid", "C", "C"], "the two axes must differ"),
    (["grid", "alpha", "C", "--alpha", "1:1024:0:log"], "is empty"),
    (["grid", "alpha", "C", "--alpha", "0:1024:5:log"], "log range needs START, STOP > 0"),
    (["grid", "alpha", "C", "--eps", "0"], "eps must be > 0"),
    (["grid", "alpha", "C", "--eps", "-0.1"], "eps must be > 0"),
    (["grid", "alpha", "C", "--C", "0.5,1.2"], "C must lie in (0, 1)"),
    (["grid", "alpha", "eps", "--C", "0"], "C must lie in (0, 1)"),
    (["grid", "kappa0", "C"], "alpha is not an axis: give its value with --alpha"),
    (["grid", "alpha", "C", "--jobs", "0"], "--jobs must be >= 1"),
]


@pytest.mark.parametrize("args,needle", BAD, ids=[b[1][:24] for b in BAD])
def test_bad_input(args, needle, tmp_path):
    out = tmp_path / "x.parquet"
    code, so, se = run(args + ["-o", str(out)])
    assert code == 2, se
    assert len(se.strip().splitlines()) == 1 and needle in se, se
    assert not out.exists() and not Path(str(out) + ".journal").exists()


@pytest.mark.parametrize(
    "text,needle",
    [
        ("[grid\nx = 'alpha'", "malformed TOML"),
        ("[grid]\nx = 'alpha'\ny = 'C'\n[params]\nepsilon = 0.1\n", "unknown key(s) in [params]: epsilon"),
        ("[grid]\nx = 'alpha'\ny = 'C'\n[colour]\n", "unknown section(s) colour"),
        ("[grid]\nx = 'alpha'\n", "[grid] needs both x and y"),
        ("[grid]\nx = 'alpha'\ny = 'C'\n[axes]\nalpha = 'a:b:c'\n", "range must be START:STOP:COUNT"),
        # [sweep] settings are validated too
        ("[grid]\nx = 'alpha'\ny = 'C'\n[sweep]\nseeds = 3\n", "seeds must be a list of seed names"),
        ("[grid]\nx = 'alpha'\ny = 'C'\n[sweep]\nsolver = 'foo'\n", "unknown solver 'foo'"),
        ("[grid]\nx = 'alpha'\ny = 'C'\n[sweep]\nmax_escapes = 'x'\n", "max_escapes must be an integer"),
        ("[grid]\nx = 'alpha'\ny = 'C'\n[sweep]\ne_tol = -1\n", "e_tol must be a number >= 0"),
        ("[grid]\nx = 'alpha'\ny = 'C'\n[sweep]\ntol = 'abc'\n", "tol must be a number > 0"),
    ],
)
def test_bad_grid_file(text, needle, tmp_path):
    f = tmp_path / "g.toml"
    f.write_text(text)
    out = tmp_path / "x.parquet"
    code, _, se = run(["grid", "--grid", str(f), "-o", str(out)])
    assert code == 2 and needle in se and len(se.strip().splitlines()) == 1, se
    assert not out.exists()


def test_foreign_output_never_overwritten(tmp_path):
    out = tmp_path / "notes.parquet"
    out.write_bytes(b"my precious data")
    code, _, se = run(SMALL + ["-o", str(out)])
    assert code == 2 and "not a Parquet file" in se and "refusing to overwrite" in se
    assert out.read_bytes() == b"my precious data"
    # a Parquet file that is not a loopsweep store
    pd.DataFrame({"a": [1, 2]}).to_parquet(out)
    before = out.read_bytes()
    code, _, se = run(SMALL + ["-o", str(out)])
    assert code == 2 and "not a loopsweep results file" in se
    assert out.read_bytes() == before


def test_builtin_grids_parse():
    from loopsweep.sweep.grid import builtin_grids, make_grid, read_grid_file

    names = builtin_grids()
    assert {"demo", "alphaC_eps005", "alphaC_eps015", "k0C_alpha1", "k0C_alpha64", "k0C_alpha256"} <= set(names)
    for name, path in names.items():
        spec = read_grid_file(path)
        g = make_grid(spec["x"], spec["y"], spec["axes"], spec["params"], spec["sweep"])
        if name.startswith(("alphaC", "k0C")):
            assert g.base.convention == "table"
            assert g.shape[1] == 20 and abs(g.y_values[0] - 0.3 / (2 * np.pi)) < 1e-9


def test_resolution_check_fields(small_run):
    """Weakly stable branches (min_eig < verify_eig) carry the result of a re-solve at twice
    the modes; the others are not re-solved."""
    out, _ = small_run
    d = pd.read_parquet(out)
    weak = d[d.min_eig < 0.05]
    strong = d[d.min_eig >= 0.05]
    # not re-solved: nulls (no ''/0 sentinels)
    assert strong.verify_status.isna().all() and strong.verify_nmode.isna().all() and strong.verify_E.isna().all()
    assert weak.verify_status.isin(["confirmed", "moved", "saddle", "failed"]).all()
    assert (weak.verify_nmode == 2 * weak.nmode).all()
    conf = weak[weak.verify_status == "confirmed"]
    assert (conf.verify_N == conf.N).all()
    assert np.allclose(conf.verify_E, conf.E, rtol=1e-3)


def test_verify_task_exposes_the_table_point_polygon_artifact():
    """The N = 6 'minimum' found at N_mode = 32 at the Table point (min_eig ≈ 2.6e-3) is a
    grid-pinning artifact: re-solved at N_mode = 64 from its own coefficients it slides to
    the N = 4 peanut, E ≈ 24.66 (paper Table 1: 25)."""
    from loopsweep.core import Params, solve
    from loopsweep.sweep.tasks import run_task

    p = Params(alpha=1024, C=0.43, nmode=32, nx=128, convention="table")
    s = solve(p, "polygon")
    assert s.info["N"] == 6 and s.stable and s.min_eig < 0.05
    pf = p.with_(nmode=64, nx=256)
    task = {
        "key": "0" * 20,
        "params": pf.to_dict(),
        "i": 0,
        "j": 0,
        "point_id": "x",
        "x_value": 0.0,
        "y_value": 0.0,
        "start": "verify",
        "x0": s.x.tolist(),
        "source": (0, 0, "u"),
        "pass": 9,
    }
    r = run_task(task, {"solver": "newton", "tol": 1e-8, "perturbation": 0.01, "max_escapes": 2})
    assert r["status"] == "converged" and r["stable"] and r["N"] == 4
    assert r["E"] == pytest.approx(24.66, abs=0.01)


def test_builtin_grid_name_not_hidden_by_a_folder(tmp_path, monkeypatch):
    from loopsweep.sweep.grid import builtin_grids, resolve_grid_path

    monkeypatch.chdir(tmp_path)
    (tmp_path / "demo").mkdir()
    assert resolve_grid_path("demo") == builtin_grids()["demo"]
    (tmp_path / "mine.toml").write_text("[grid]\nx='alpha'\ny='C'\n")
    # a name ending in .toml is a path, taken as given (relative to the working folder)
    assert resolve_grid_path("mine.toml") == Path("mine.toml")
    assert resolve_grid_path("mine.toml").resolve() == (tmp_path / "mine.toml").resolve()


def _copy_store(src, dst):
    import shutil

    shutil.copy(src, dst)
    shutil.copytree(str(src) + ".journal", str(dst) + ".journal")
    shutil.copy(str(src) + ".journal.json", str(dst) + ".journal.json")  # the journal's configuration


def test_corrupt_or_foreign_journal_is_a_one_line_error(small_run, tmp_path):
    out, _ = small_run
    dst = tmp_path / "c.parquet"
    _copy_store(out, dst)
    jdir = Path(str(dst) + ".journal")
    parts = sorted(jdir.glob("part-*"))
    before = dst.read_bytes()
    parts[0].write_bytes(parts[0].read_bytes()[:100])  # truncated
    lock = Path(str(dst) + ".lock")
    lock.write_text("pid 1 since earlier\n")
    code, _, se = run(SMALL + ["-o", str(dst)])
    assert code == 2 and "corrupt or foreign journal part" in se and len(se.strip().splitlines()) == 1
    assert dst.read_bytes() == before
    assert lock.read_text() == "pid 1 since earlier\n"  # the refusal leaves the lock file as it was
    parts[0].unlink()
    pd.DataFrame({"a": [1]}).to_parquet(jdir / "part-zzz.parquet")  # foreign parquet
    code, _, se = run(SMALL + ["-o", str(dst)])
    assert code == 2 and "corrupt or foreign journal part" in se


def test_corrupt_config_and_odd_lock_path(tmp_path):
    out = tmp_path / "z.parquet"
    jdir = Path(str(out) + ".journal")
    jdir.mkdir()
    (jdir / "_config.json").write_text('{"no": "config"}')
    code, _, se = run(SMALL + ["-o", str(out)])
    assert code == 2 and "_config.json is corrupt" in se
    out2 = tmp_path / "y.parquet"
    Path(str(out2) + ".lock").mkdir()
    code, _, se = run(SMALL + ["-o", str(out2)])
    assert code == 2 and "is not a lock file" in se


def test_closure_must_be_a_boolean_in_grid_files(tmp_path):
    f = tmp_path / "g.toml"
    f.write_text("[grid]\nx = 'alpha'\ny = 'C'\n[params]\nclosure = 'false'\n")
    code, _, se = run(["grid", "--grid", str(f), "-o", str(tmp_path / "x.parquet")])
    assert code == 2 and "closure must be true or false" in se


def test_complete_store_without_journal_is_not_recomputed(small_run, tmp_path):
    import shutil

    out, _ = small_run
    dst = tmp_path / "nj.parquet"
    shutil.copy(out, dst)
    before = dst.read_bytes()
    code, _, se = run(SMALL + ["-o", str(dst)])
    assert code == 0 and "nothing to do" in se
    assert dst.read_bytes() == before and not Path(str(dst) + ".journal").exists()


def test_code_version_is_part_of_the_configuration(small_run, monkeypatch):
    """A store is never resumed by another loopsweep version (its solves could differ)."""
    import loopsweep
    import loopsweep.sweep.grid as G

    out, _ = small_run
    monkeypatch.setattr(G, "__version__", "9.9.9")
    code, _, se = run(SMALL + ["-o", str(out)])
    assert code == 2 and "loopsweep" in se and "9.9.9" in se and loopsweep.__version__ in se


# ---- Store.open, executors, strategies, sniff ------------------------------------------------
TINY_AXES = {"alpha": [64.0], "C": [0.3, 0.4]}
TINY_PARAMS = {"eps": 0.15, "beta": 20, "kappa0": 3, "m": 1, "nmode": 12, "nx": 48, "convention": "table"}


def _tiny_grid():
    from loopsweep.sweep.grid import make_grid

    return make_grid("alpha", "C", TINY_AXES, TINY_PARAMS)


def _tiny_store(path, executor=None):
    from loopsweep.sweep.engine import Sweep
    from loopsweep.sweep.io.store import Store

    g = _tiny_grid()
    with Store(path).open(g.config()) as st:
        assert not st.finished and not st.resuming and st.attempts == {}
        summ = Sweep(g, st.store, executor=executor).run(journal=st.attempts)
    assert summ.complete
    return summ


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("tiny") / "t.parquet"
    return path, _tiny_store(path)


def test_store_open_resumes_and_refuses(tiny_store):
    from loopsweep.errors import StoreError
    from loopsweep.sweep.io.store import Store

    path, summ = tiny_store
    g = _tiny_grid()
    with Store(path).open(g.config()) as st:
        assert st.resuming and not st.finished
        assert len(st.attempts) == summ.solves  # every solve of the first run is journaled
        assert st.meta["complete"] is True
        assert Path(str(path) + ".lock").read_text().startswith(f"pid {os.getpid()} since ")
        with pytest.raises(StoreError, match="in use by another loopsweep run"):
            with Store(path).open(g.config()):
                pass
    assert Path(str(path) + ".lock").read_text() == ""  # released: the pid is cleared
    other = _tiny_grid().config()
    other["fixed"]["eps"] = 0.1
    with pytest.raises(StoreError, match="different configuration"):
        with Store(path).open(other):
            pass


class _Reversed:
    """An executor that hands batches back in the reverse order (as an unordered pool may)."""

    jobs = 3

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map(self, chunks, settings):
        from loopsweep.sweep.tasks import run_chunk

        for c in reversed(chunks):
            yield run_chunk(c, settings)


def test_the_census_does_not_depend_on_the_executor(tiny_store, tmp_path):
    path, summ = tiny_store
    other = tmp_path / "rev.parquet"
    summ2 = _tiny_store(other, executor=_Reversed())
    assert summ2.solves_per_pass == summ.solves_per_pass and summ2.passes == summ.passes
    a, b = pd.read_parquet(path), pd.read_parquet(other)
    pd.testing.assert_frame_equal(a.drop(columns=["wall_s"]), b.drop(columns=["wall_s"]))


def test_make_executor():
    from loopsweep.sweep.executors import LokyExecutor, SerialExecutor, make_executor

    assert isinstance(make_executor("auto", 1), SerialExecutor)
    ex = make_executor("auto", 3)
    assert isinstance(ex, LokyExecutor) and ex.jobs == 3
    with pytest.raises(ValueError, match="unknown executor 'dusk'"):
        make_executor("dusk", 2)


def test_progress_is_reported_per_pass(tmp_path):
    from loopsweep.sweep.engine import Sweep
    from loopsweep.sweep.io.store import Store

    calls = []

    class Rec:
        def __init__(self, total, initial, label):
            calls.append([label, total, initial, 0, None])

        def update(self, n, **info):
            calls[-1][3] += n

        def close(self, **info):
            calls[-1][4] = info

    g = _tiny_grid()
    with Store(tmp_path / "p.parquet").open(g.config()) as st:
        summ = Sweep(g, st.store, progress=Rec).run(journal=st.attempts)
    census = [c for c in calls if c[0].startswith("pass ")]
    assert [c[0] for c in census] == [f"pass {k}" for k in range(summ.passes)]
    assert [c[1] for c in calls] == summ.solves_per_pass
    assert all(c[3] == c[1] and c[2] == 0 for c in calls)  # a fresh store: every task solved here
    assert census[-1][4]["new"] == 0  # the fixed point: the last pass added no branch
    if len(calls) > len(census):
        assert calls[-1][0] == "verify ×2 modes" and calls[-1][4] == {}


def test_sniff_tells_every_kind_apart(tiny_store, tmp_path):
    from loopsweep.core import Params, solve
    from loopsweep.sweep.io.sniff import Kind, sniff
    from loopsweep.sweep.io.statefile import write_states

    path, _ = tiny_store
    flow = tmp_path / "f.parquet"
    code, _, se = run(
        [
            "flow",
            "--alpha",
            "64",
            "--C",
            "0.43",
            "--nmode",
            "8",
            "--nx",
            "32",
            "--seed",
            "circle",
            "--t-end",
            "1e-3",
            "-q",
            "-o",
            str(flow),
        ]
    )
    assert code == 0, se
    p = Params(alpha=64, C=0.43, nmode=8, nx=32)
    st = tmp_path / "s.json"
    write_states(str(st), [{"params": p.to_dict(), "seed": "circle", "x": solve(p, "circle").x}])
    foreign = tmp_path / "foreign.parquet"
    pd.DataFrame({"a": [1, 2]}).to_parquet(foreign)
    text = tmp_path / "notes.txt"
    text.write_text("my precious data")
    json_other = tmp_path / "other.json"
    json_other.write_text('{"format": "something-else"}')
    broken = tmp_path / "broken.parquet"
    broken.write_bytes(path.read_bytes()[:100])  # starts as Parquet does, unreadable
    folder = tmp_path / "d"
    folder.mkdir()
    from loopsweep.sweep.io.boundaries import make_meta, write_boundaries

    bnd = tmp_path / "b.boundaries.parquet"
    write_boundaries(bnd, [], make_meta(path, "h", "alpha", "C", [1.0], [0.5], 1e-4))
    assert sniff(bnd) is Kind.BOUNDARIES
    before = bnd.read_bytes()
    code, _, se = run(
        ["flow", "--alpha", "64", "--C", "0.43", "--nmode", "8", "--nx", "32", "--seed", "circle"]
        + ["--t-end", "1e-3", "-q", "-o", str(bnd)]
    )
    assert code == 2 and "exists and is a loopsweep boundaries file" in se and bnd.read_bytes() == before
    assert sniff(path) is Kind.RESULTS
    assert sniff(str(path) + ".journal") is Kind.JOURNAL
    assert sniff(flow) is Kind.FLOW
    assert sniff(st) is Kind.STATE
    assert sniff(foreign) is Kind.PARQUET
    assert sniff(broken) is Kind.PARQUET
    assert sniff(text) is Kind.FILE
    assert sniff(json_other) is Kind.FILE
    assert sniff(folder) is Kind.FOLDER
    assert sniff(tmp_path / "nothing.parquet") is Kind.MISSING


def test_store_has_the_solve_json_diagnostics(small_run):
    """The branch table and the journal carry the diagnostics `solve --json` prints; every branch
    has a finite E_error, and it agrees with an independent re-estimate from its coefficients."""
    out, _ = small_run
    d, j = pd.read_parquet(out), journal(out)
    cols = ("E_error", "nmode", "nx", "under_resolved", "tail_ratio", "escapes", "kkt_shift", "aliased", "marginal")
    for c in cols:
        assert c in d.columns and c in j.columns, c
    conv = j[j.status == "converged"]
    # E_error is computed for exactly the solves that can become branches (issue 14): every
    # branch has one, and a converged row without one is a saddle, a resolution check or a
    # duplicate of a branch its point already held
    assert len(conv) and np.isfinite(d.E_error).all() and (d.E_error >= 0).all()
    stored = j[j.task_key.isin(set(d.branch_uid))]
    assert len(stored) == len(d) and np.isfinite(stored.E_error).all()
    skipped = conv[conv.E_error.isna()]
    assert not skipped.task_key.isin(set(d.branch_uid)).any()
    for r in skipped[skipped.stable & (skipped.found_by != "verify")].to_dict("records"):
        held = d[(d.i == r["i"]) & (d.j == r["j"]) & (d["pass"] < r["pass"])]  # held when its pass began
        assert ((held.N == r["N"]) & (abs(held.E - r["E"]) <= 1e-5 * max(1.0, abs(r["E"])))).any()  # e_tol
    r = d.iloc[0]
    keys = ("alpha", "beta", "eps", "kappa0", "m", "C", "nmode", "nx", "convention", "closure")
    p = Params(**{k: (r[k].item() if hasattr(r[k], "item") else r[k]) for k in keys})
    x = np.concatenate([r.coef_h, r.coef_k, r.coef_c])
    # the same estimator on the same state: equal up to the Newton step's round-off
    assert error_estimate(x, p).E_error == pytest.approx(r.E_error, rel=1e-6, abs=1e-13)


DEFL = SMALL[:4] + ["16,64"] + SMALL[5:6] + ["0.3,0.5"] + SMALL[7:]


def test_deflation_pass_keeps_every_branch_and_resumes(tmp_path):
    plain, defl = tmp_path / "p.parquet", tmp_path / "d.parquet"
    code, _, se = run(DEFL + ["-o", str(plain), "--jobs", "1"])
    assert code == 0, se
    code, so, se = run(DEFL + ["--deflate", "-o", str(defl), "--jobs", "1"])
    # exit 1 means a complete census with failed solves recorded: deflated solves that stall
    # are recorded outcomes (the summary counts them), never a crash
    assert code in (0, 1) and "NOT complete" not in so, se
    assert code == 0 or "failures: 0" not in so
    assert "branches found by: seed" in so and "deflation" in so
    a, b = census(plain), census(defl)
    assert set(a) <= set(b)  # deflation only adds
    d = pd.read_parquet(defl)
    assert set(d.found_by) <= {"seed:circle", "seed:acorn", "seed:peanut", "seed:polygon", "neighbour", "deflation"}
    att = journal(defl)
    assert (att.found_by == "deflation").any()  # the deflation pass ran
    # every deflation minimum passed the same certificate as any other branch
    assert d[d.found_by == "deflation"].stable.all()
    # resumable and deterministic: a rerun solves nothing and gives the same census
    code, so, se = run(DEFL + ["--deflate", "-o", str(defl), "--jobs", "1"])
    assert code in (0, 1) and "NOT complete" not in so, se
    assert "0 solves in this run" in so
    assert census(defl) == b


def test_deflate_setting_leaves_the_plain_configuration_hash():
    g0 = make_grid("alpha", "C", params={"eps": 0.05})
    g1 = make_grid("alpha", "C", params={"eps": 0.05}, sweep={"deflate": True})
    assert "deflate" not in g0.config()["sweep"]  # stores written before the setting resume
    assert g1.config()["sweep"]["deflate"] is True and g0.config_hash() != g1.config_hash()
