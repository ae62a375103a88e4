"""The results store on disk: crash leftovers, damaged files, growing a store, the
journal's compaction and layout, nulls for values not computed, file modes."""

import json
import os
import re
import shutil
import sys
import threading
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from clirun import run

from loopsweep.errors import StoreError
from loopsweep.sweep.engine import Sweep
from loopsweep.sweep.grid import compare_configs, make_grid
from loopsweep.sweep.io import atomic
from loopsweep.sweep.io.journal import with_checksum
from loopsweep.sweep.io.store import Store, config_diff, read_meta, read_results

# two points at N_mode = 12 with wide interfaces: a whole run takes a few seconds
PARAMS = {"eps": 0.15, "beta": 20, "kappa0": 3, "m": 1, "nmode": 12, "nx": 48, "convention": "table"}
CLI_TINY = ["grid", "alpha", "C", "--alpha", "64", "--C", "0.3,0.4", "--eps", "0.15", "--nmode", "12"]
CLI_TINY += ["--nx", "48", "--convention", "table", "-j", "1", "-q"]


def grid(alpha=(64.0,), C=(0.3, 0.4), **sweep):
    return make_grid("alpha", "C", {"alpha": list(alpha), "C": list(C)}, PARAMS, sweep)


def sweep(path, g, compare=compare_configs):
    with Store(path).open(g.config(), compare=compare) as st:
        summ = Sweep(g, st.store).run(started=st.started, journal=st.attempts)
    return summ


def frame(path):
    """The branch table without timings, in a stable order."""
    d = pd.read_parquet(path).drop(columns=["wall_s"])
    return d.sort_values(["i", "j", "branch"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """One finished tiny store (copied by the tests that alter it)."""
    path = tmp_path_factory.mktemp("done") / "t.parquet"
    summ = sweep(path, grid())
    assert summ.complete
    return path, summ


def copy_store(src, dst):
    shutil.copy(src, dst)
    shutil.copytree(str(src) + ".journal", str(dst) + ".journal")
    shutil.copy(str(src) + ".journal.json", str(dst) + ".journal.json")


# ---- #10 item 1: a kill during the first configuration write -----------------------------
def test_journal_holding_only_temporaries_is_a_fresh_journal(tmp_path):
    """A kill while the first configuration record was written leaves a journal folder
    (older layout) or the store's folder holding only a temporary file: the next run
    starts afresh instead of refusing the store for good."""
    path = tmp_path / "k.parquet"
    j = Path(str(path) + ".journal")
    j.mkdir()
    (j / ".tmp-_config.json-abcd_123.json").write_text('{"conf')  # the torn write (older layout)
    beside = tmp_path / ".tmp-k.parquet.journal.json-zz9_abcd.json"
    beside.write_text('{"con')  # the torn write (this layout)
    summ = sweep(path, grid())
    assert summ.complete and summ.solves > 0
    assert not beside.exists() and not any(j.glob(".tmp-*"))
    assert json.loads(Path(str(path) + ".journal.json").read_text())["config"] == grid().config()


def test_empty_journal_folder_is_fresh_but_foreign_files_are_refused(tmp_path):
    path = tmp_path / "e.parquet"
    Path(str(path) + ".journal").mkdir()
    assert sweep(path, grid()).complete
    other = tmp_path / "f.parquet"
    Path(str(other) + ".journal").mkdir()
    (Path(str(other) + ".journal") / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="not a loopsweep journal"):
        sweep(other, grid())


# ---- #10 item 2: temporaries of a killed results rewrite ---------------------------------
def test_open_removes_this_stores_temporaries_only(done, tmp_path):
    src, _ = done
    path = tmp_path / "t.parquet"
    copy_store(src, path)
    ours = [tmp_path / ".tmp-t.parquet-a1b2c3d4.parquet", Path(str(path) + ".journal") / ".tmp-part-x-q1w2e3r4.parquet"]
    theirs = [tmp_path / ".tmp-t.parquet-old.parquet-a1b2c3d4.parquet", tmp_path / ".tmp-u.parquet-a1b2c3d4.parquet"]
    for f in ours + theirs:
        f.write_bytes(b"PAR1 torn")
    summ = sweep(path, grid())
    assert summ.solves == 0
    assert not any(f.exists() for f in ours)
    assert all(f.exists() for f in theirs)  # another store's writer may still be at work


# ---- #10 item 3: refusals leave the lock file as it was -----------------------------------
def test_corrupt_configuration_refusal_leaves_the_lock_file(done, tmp_path):
    src, _ = done
    path = tmp_path / "c.parquet"
    copy_store(src, path)
    Path(str(path) + ".journal.json").write_text('{"config": 3}')
    lock = Path(str(path) + ".lock")
    lock.write_text("pid 1 since earlier\n")
    code, _, se = run(CLI_TINY + ["-o", str(path)])
    assert code == 2 and "journal.json is corrupt" in se and len(se.strip().splitlines()) == 1
    assert lock.read_text() == "pid 1 since earlier\n"


# ---- #10 item 6: provenance that is not an object -----------------------------------------
@pytest.mark.parametrize(
    "value", [b"[1, 2]", b"null", b"\xff\xfegarbage", b'"text"', b'{"format": "loopsweep-results"']
)
def test_bad_provenance_is_a_one_line_error_everywhere(done, tmp_path, value):
    src, _ = done
    path = tmp_path / "m.parquet"
    t = pq.read_table(src)
    pq.write_table(t.replace_schema_metadata({b"loopsweep": value}), path)
    with pytest.raises(StoreError, match="corrupt loopsweep metadata"):
        read_meta(path)
    for args in (
        ["plot", str(path), "-o", str(tmp_path / "figs")],
        ["show", str(path), "--at", "alpha=64,C=0.3"],
        [
            "flow",
            "--from",
            str(path),
            "--at",
            "alpha=64,C=0.3",
            "--branch-index",
            "0",
            "-o",
            str(tmp_path / "f.parquet"),
        ],
        CLI_TINY + ["-o", str(path)],
    ):
        before = path.read_bytes()
        code, _, se = run(args)
        assert code == 2 and "corrupt loopsweep metadata" in se and len(se.strip().splitlines()) == 1, (args, se)
        assert path.read_bytes() == before


def test_provenance_with_a_config_that_is_not_an_object(done, tmp_path):
    src, _ = done
    path = tmp_path / "n.parquet"
    t = pq.read_table(src)
    meta = json.loads(t.schema.metadata[b"loopsweep"])
    meta["config"] = [1, 2]
    pq.write_table(t.replace_schema_metadata({b"loopsweep": json.dumps(meta).encode()}), path)
    with pytest.raises(StoreError, match="config is not a dict"):
        read_meta(path)


# ---- #10 item 9: the configuration diff names the first differing element -----------------
def test_config_diff_shows_the_first_differing_list_element():
    a = {"x_values": [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0, 512.0, 1024.0]}
    b = {"x_values": [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0, 512.0, 1000.0]}
    (line,) = config_diff(a, b)
    assert line == "x_values: [10] store 1024.0 vs this run 1000.0"
    (line,) = config_diff(a, {"x_values": a["x_values"][:-1]})
    assert line == "x_values: [10] only in store: 1024.0 (11 values in the store, 10 in this run)"
    assert config_diff({"eps": 0.1}, {"eps": 0.2}) == ["eps: store 0.1 vs this run 0.2"]


# ---- #10 item 10: a damaged results file beside an intact journal is rebuilt ---------------
def test_truncated_results_are_rebuilt_from_the_journal(tmp_path):
    path = tmp_path / "r.parquet"
    code, so, se = run(CLI_TINY + ["-o", str(path)])
    assert code == 0, se
    ref = frame(path)
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])  # truncated
    code, _, se = run(["plot", str(path), "-o", str(tmp_path / "figs")])
    assert code == 2 and len(se.strip().splitlines()) == 1
    assert "not a Parquet file, or a damaged one (" in se and "to rebuild the file from the journal" in se
    assert "Either the file is corrupted or this is" not in se  # no sentence cut in the middle
    code, so, se = run(CLI_TINY + ["-o", str(path)])
    assert code == 0, se
    assert "rebuilding it from the journal" in se
    assert "0 solves in this run" in so
    pd.testing.assert_frame_equal(frame(path), ref)


def test_damaged_file_without_its_journal_is_still_refused(tmp_path):
    path = tmp_path / "r.parquet"
    path.write_bytes(b"PAR1 half a file")
    code, _, se = run(CLI_TINY + ["-o", str(path)])
    assert code == 2 and "refusing to overwrite it" in se
    assert path.read_bytes() == b"PAR1 half a file"


# ---- #10 item 12: files honour the umask -----------------------------------------------------
@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077])
def test_written_files_honour_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        atomic.write_text(tmp_path / "a.txt", "x")
        atomic.write_table(tmp_path / "a.parquet", pa.table({"a": [1]}))
    finally:
        os.umask(old)
    for name in ("a.txt", "a.parquet"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o666 & ~mask


def test_reading_the_umask_from_two_threads_leaves_it_as_it_was():
    """The journal merge writes on a thread beside the main one (sweep.engine): the umask's
    set-and-restore read must not interleave (unlocked, two threads returned 0o077 and left it
    set at a switch interval of 1e-6 s)."""
    old = os.umask(0o022)
    interval = sys.getswitchinterval()
    seen: set[int] = set()

    def hammer():
        for _ in range(20000):
            seen.add(atomic.current_umask())

    try:
        sys.setswitchinterval(1e-6)  # switch threads as often as possible
        threads = [threading.Thread(target=hammer) for _ in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        left = os.umask(0o022)
    finally:
        sys.setswitchinterval(interval)
        os.umask(old)
    assert seen == {0o022} and left == 0o022


def test_store_files_are_readable_by_the_group_under_umask_022(tmp_path):
    old = os.umask(0o022)
    try:
        path = tmp_path / "u.parquet"
        sweep(path, grid())
    finally:
        os.umask(old)
    files = [path, Path(str(path) + ".journal.json"), *Path(str(path) + ".journal").iterdir()]
    assert files and all(f.stat().st_mode & 0o777 == 0o644 for f in files)


# ---- #11 item 2: growing a store ----------------------------------------------------------
def test_higher_max_passes_continues_and_equals_one_run(done, tmp_path):
    ref, full = done
    path = tmp_path / "g.parquet"
    first = sweep(path, grid(max_passes=1))
    assert not first.complete and first.passes == 1
    with pytest.raises(StoreError, match="different configuration"):  # the default rule: identical only
        with Store(path).open(grid().config()):
            pass
    second = sweep(path, grid(max_passes=30))
    assert second.complete
    assert second.reused == first.solves and second.solves == full.solves - first.solves
    pd.testing.assert_frame_equal(frame(path), frame(ref))
    rec = json.loads(Path(str(path) + ".journal.json").read_text())
    assert rec["config"] == grid().config() and rec["grown_from"] == [grid(max_passes=1).config_hash()]
    assert read_meta(path)["config"] == grid().config()


def test_a_grid_extended_by_one_alpha_reuses_every_old_solve(done, tmp_path):
    src, small = done
    path = tmp_path / "x.parquet"
    copy_store(src, path)
    wide = grid(alpha=(16.0, 64.0))  # the new value comes first: every old i shifts by one
    grown = sweep(path, wide)
    fresh_path = tmp_path / "fresh.parquet"
    fresh = sweep(fresh_path, wide)
    assert grown.complete and fresh.reused == 0
    # on this grid every old task recurs in the wider one (the old points' branches are the
    # same), so all of the old run's solves are reused and only the rest is solved
    assert grown.reused == small.solves
    assert grown.solves + grown.reused == fresh.solves
    pd.testing.assert_frame_equal(frame(path), frame(fresh_path))


def test_incompatible_changes_are_refused(done):
    path, _ = done
    base = grid().config()
    for change, needle in (
        (lambda c: c["fixed"].update(eps=0.1), "fixed.eps"),
        (lambda c: c["sweep"].update(tol=1e-9), "sweep.tol"),
        (lambda c: c["sweep"].update(perturbation=0.02), "sweep.perturbation"),
        (lambda c: c["fixed"].update(convention="equations"), "fixed.convention"),
        (lambda c: c.update(y_values=[0.3]), "drops 1 of the store's values"),
    ):
        c = json.loads(json.dumps(base))
        change(c)
        diff = compare_configs(base, c)
        assert diff and needle in diff[0], diff
        with pytest.raises(StoreError, match=re.escape(needle)):
            with Store(path).open(c, compare=compare_configs):
                pass
    grown = json.loads(json.dumps(base))
    grown["sweep"]["max_passes"] = 3
    grown["x_values"] = [1.0] + base["x_values"]
    assert compare_configs(base, grown) == []


def test_a_complete_store_without_its_journal_cannot_grow(done, tmp_path):
    src, _ = done
    path = tmp_path / "nj.parquet"
    shutil.copy(src, path)
    with pytest.raises(StoreError, match="growing a store needs its journal"):
        sweep(path, grid(alpha=(16.0, 64.0)))


# ---- #11 item 3: compaction ----------------------------------------------------------------
def test_journal_holds_one_file_per_pass(done):
    path, summ = done
    names = sorted(q.name for q in Path(str(path) + ".journal").iterdir())
    assert names == [f"part-p{k:03d}-all.parquet" for k in range(len(summ.solves_per_pass))]


def test_a_kill_mid_compaction_loses_and_duplicates_nothing(done, tmp_path):
    """Compaction writes the merged file, then deletes the parts: a kill in between leaves
    every row twice on disk, which the loader counts once."""
    src, summ = done
    path = tmp_path / "mc.parquet"
    copy_store(src, path)
    j = Path(str(path) + ".journal")
    merged = j / "part-p000-all.parquet"
    t = pq.read_table(merged)
    half = t.num_rows // 2
    # the parts still there, each with the checksum of its own rows (as the journal writes them)
    pq.write_table(with_checksum(t.slice(0, half)), j / "part-p000-000001-1.parquet")
    pq.write_table(with_checksum(t.slice(half)), j / "part-p000-000002-1.parquet")
    st = Store(path)
    assert len(st.load_attempts()) == summ.solves
    again = sweep(path, grid())
    assert again.solves == 0 and again.reused == summ.solves
    pd.testing.assert_frame_equal(frame(path), frame(src))
    assert not (j / "part-p000-000001-1.parquet").exists()  # merged again, and the parts gone


# ---- #11 item 5: the journal as a plain dataset, nulls for what was not computed -----------
def test_journal_folder_is_a_plain_parquet_dataset(done):
    path, summ = done
    j = str(path) + ".journal"
    assert all(q.suffix == ".parquet" for q in Path(j).iterdir())
    assert len(pd.read_parquet(j)) == summ.solves
    duckdb = pytest.importorskip("duckdb")
    assert duckdb.sql(f"select count(*) from read_parquet('{j}/*.parquet')").fetchall() == [(summ.solves,)]
    polars = pytest.importorskip("polars")
    assert polars.read_parquet(j + "/").height == summ.solves


def test_values_not_computed_are_nulls(done):
    path, _ = done
    d, _ = read_results(path)
    seeds = d[d.found_by.str.startswith("seed:")]
    assert len(seeds) and seeds.source_i.isna().all() and seeds.source_j.isna().all()
    assert seeds.source_uid.isna().all()
    warm = d[d.found_by == "neighbour"]
    assert warm.source_i.notna().all() and (warm.source_uid.str.len() == 20).all()
    unchecked = d[d.min_eig >= 0.05]  # no resolution check (verify_eig = 0.05)
    for c in ("verify_nmode", "verify_status", "verify_N", "verify_E", "verify_min_eig"):
        assert unchecked[c].isna().all(), c
    # no sentinel left anywhere in the branch table
    assert not (d.select_dtypes("number") == -1).any().any()
    text = ["point_id", "morphology", "solver", "status", "found_by", "source_uid", "branch_uid", "verify_status"]
    assert not any((d[c] == "").any() for c in text)


def test_version_1_sentinels_read_as_nulls(done, tmp_path):
    """A store written before nulls (format version 1) reads with nulls in their place."""
    src, _ = done
    t = pq.read_table(src)
    meta = json.loads(t.schema.metadata[b"loopsweep"])
    meta["version"] = 1
    d = t.to_pandas()
    d["verify_status"] = d.verify_status.fillna("")
    d["verify_N"] = d.verify_N.fillna(-1)
    d["source_i"] = d.source_i.fillna(-1)
    d["verify_E"] = d.verify_E.astype(float)
    old = pa.Table.from_pandas(d, schema=t.schema, preserve_index=False)
    path = tmp_path / "v1.parquet"
    pq.write_table(old.replace_schema_metadata({b"loopsweep": json.dumps(meta).encode()}), path)
    got, _ = read_results(path)
    ref, _ = read_results(src)
    pd.testing.assert_frame_equal(got, ref)
