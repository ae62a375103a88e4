"""The one journaled runner (sweep.runner, sweep.io.journal) under both runs, and the one
mapping of outcomes to exit statuses (errors.exit_status)."""

import errno
import json
import re
from pathlib import Path

import click
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from clirun import run
from test_boundaries import _rows, _Stop, coarse  # noqa: F401 - the module's census fixture

from loopsweep.core.params import PARAMETERS
from loopsweep.errors import (
    BAD_INPUT,
    FAILED,
    INTERRUPTED,
    OK,
    TERMINATED,
    GridError,
    Interrupted,
    OutputError,
    RunError,
    StoreError,
    Terminated,
    exit_status,
    run_status,
)
from loopsweep.sweep.boundaries import TRACEABLE, locate
from loopsweep.sweep.executors import SerialExecutor
from loopsweep.sweep.io.journal import Lock, Parts, record_path
from loopsweep.sweep.runner import replay, run_batches

SCHEMA = pa.schema([("task_key", pa.string()), ("v", pa.int64())])


def _parts(tmp_path):
    out = tmp_path / "o.parquet"
    p = Parts(out, SCHEMA, lambda q: pq.read_table(q).cast(SCHEMA))
    p.open()
    return p


# ---- the journal ------------------------------------------------------------------------------
def test_a_task_in_two_parts_counts_once_with_the_rows_of_the_first(tmp_path):
    p = _parts(tmp_path)
    p.append([{"task_key": "a", "v": 1}, {"task_key": "a", "v": 2}, {"task_key": "b", "v": 3}], "p000")
    p.append([{"task_key": "a", "v": 9}, {"task_key": "c", "v": 4}], "p000")  # 'a' again: ignored
    j = p.load()
    assert sorted(j) == ["a", "b", "c"]
    assert (
        [r["v"] for r in j.rows("a")] == [1, 2]
        and j["a"]["v"] == 1
        and j.take(["c", "b"])
        == [
            {"task_key": "c", "v": 4},
            {"task_key": "b", "v": 3},
        ]
    )
    # compaction merges a tag's parts into one file and keeps what load saw
    assert p.compact("p000") == 2
    assert [q.name for q in p.files()] == ["part-p000-all.parquet"]
    assert [r["v"] for r in p.load().rows("a")] == [1, 2]
    # a reopened journal numbers its next part after the ones there
    p.append([{"task_key": "d", "v": 5}])
    q = _parts(tmp_path)
    q.append([{"task_key": "e", "v": 6}])
    assert len(q.files()) == 3 and sorted(q.load()) == list("abcde")


def test_replay_and_run_batches_journal_each_batch_before_it_is_seen(tmp_path):
    tasks = [{"key": k} for k in "abcdef"]
    known, todo = replay(tasks, {"b": 1, "e": 2})
    assert [t["key"] for t in known] == ["b", "e"] and [t["key"] for t in todo] == list("acdf")
    journaled = []

    def fn(chunk, settings):
        return [{"task_key": t["key"], "v": settings["v"]} for t in chunk]

    for rows in run_batches(SerialExecutor(), todo, {"v": 7}, journal=journaled.append, fn=fn, most=1):
        assert journaled[-1] is rows  # written before the caller sees it
    assert [r["task_key"] for b in journaled for r in b] == list("acdf")


def test_a_second_lock_is_refused_with_the_holders_pid(tmp_path):
    out = tmp_path / "o.parquet"
    with Lock(out):
        assert "pid" in Path(str(out) + ".lock").read_text()
        with pytest.raises(StoreError, match="in use by another loopsweep run \\(pid "):
            Lock(out).acquire()
    assert Path(str(out) + ".lock").read_text() == ""
    with Lock(out):  # free again
        pass


# ---- boundaries on it ---------------------------------------------------------------------------
def test_traceable_axes_are_read_from_the_parameter_table():
    assert set(TRACEABLE) == {q.name for q in PARAMETERS if q.axis and q.envelope is not None}
    assert {"alpha", "C"} <= set(TRACEABLE) and "m" not in TRACEABLE


def test_a_journal_of_an_earlier_loopsweep_resumes(coarse, tmp_path):  # noqa: F811
    """An interrupted run's journal without its configuration record (the layout before the
    record) is read: the rerun reuses it and writes the uninterrupted run's rows."""
    res, out, _ = coarse
    new = tmp_path / "b.parquet"
    with pytest.raises(KeyboardInterrupt):
        locate(res, new, executor=SerialExecutor(), progress=_Stop)
    rec = record_path(new)
    assert json.loads(rec.read_text())["config"]["tol"] == 1e-4
    rec.unlink()
    s = locate(res, new, executor=SerialExecutor())
    assert s.reused >= 1 and s.solved == s.tasks - s.reused and rec.exists()
    pd.testing.assert_frame_equal(_rows(new), _rows(out))


def test_a_journal_of_another_tolerance_is_refused_in_one_line(coarse, tmp_path):  # noqa: F811
    res, _, _ = coarse
    new = tmp_path / "t.parquet"
    with pytest.raises(KeyboardInterrupt):
        locate(res, new, executor=SerialExecutor(), progress=_Stop)
    with pytest.raises(OutputError, match="another census or tolerance") as e:
        locate(res, new, tol=1e-3, executor=SerialExecutor())
    assert "\n" not in str(e.value)


def test_a_held_lock_refuses_a_boundaries_run(coarse, tmp_path):  # noqa: F811
    res, _, _ = coarse
    new = tmp_path / "l.parquet"
    with Lock(new), pytest.raises(StoreError, match="in use by another loopsweep run"):
        locate(res, new, executor=SerialExecutor())
    assert not new.exists()


# ---- exit statuses ------------------------------------------------------------------------------
def test_every_outcome_has_one_status_and_one_line():
    assert exit_status(GridError("bad axis")) == (BAD_INPUT, "loopsweep: error: bad axis")
    assert exit_status(RunError("a worker died"))[0] == FAILED
    assert exit_status(KeyboardInterrupt()) == (INTERRUPTED, "loopsweep: interrupted")
    assert exit_status(Terminated()) == (TERMINATED, "loopsweep: terminated")
    hint = "finished solves are kept in r.parquet.journal — rerun the same command to resume"
    assert exit_status(Interrupted("grid", hint, KeyboardInterrupt())) == (
        INTERRUPTED,
        f"loopsweep grid: interrupted; {hint}",
    )
    assert exit_status(Interrupted("boundaries", "x", Terminated()))[0] == TERMINATED
    code, line = exit_status(OSError(errno.ENOSPC, "No space left on device", "r.parquet"))
    assert code == FAILED and "writing r.parquet" in line and "rerun the same command" in line
    assert exit_status(OSError(errno.EACCES, "denied")) is None  # not an outcome: a traceback
    assert exit_status(ValueError("a bug")) is None
    # click's own: a usage error is bad input, an abort is the interrupt it came from
    assert exit_status(click.UsageError("no such option"))[0] == BAD_INPUT
    try:
        try:
            raise Terminated()
        except KeyboardInterrupt as e:
            raise click.exceptions.Abort() from e
    except click.exceptions.Abort as abort:
        assert exit_status(abort) == (TERMINATED, "loopsweep: terminated")
    assert exit_status(click.exceptions.Exit(0)) == (OK, None)
    assert [run_status(*a) for a in ((True, 0), (True, 3), (False, 0))] == [OK, FAILED, FAILED]


def test_no_command_decides_an_exit_status_by_number():
    """Every status comes from errors: no command module returns or compares a bare number."""
    cli = Path(__file__).resolve().parents[1] / "cli"
    for f in sorted(cli.glob("*_cmd.py")) + [cli / "main.py"]:
        text = f.read_text()
        assert not re.search(r"\breturn (1|2|130|143)\b|exit_code = \d", text), f.name


@pytest.mark.parametrize("target", ["victim.txt", "nowhere.txt"], ids=["existing", "dangling"])
def test_a_symlinked_lock_file_is_refused_and_not_written_through(tmp_path, target):
    """A symbolic link planted at OUT.lock is refused in one line (exit 2): the file it points
    to keeps its content, and a dangling link's target is not created."""
    (tmp_path / "victim.txt").write_text("precious\n")
    (tmp_path / "X.parquet.lock").symlink_to(tmp_path / target)
    code, _, err = run(["grid", "alpha", "C", "--alpha", "16", "--C", "0.3", "--nmode", "8", "-j", "1", "-q",
                        "-o", str(tmp_path / "X.parquet")])  # fmt: skip
    assert code == 2 and len(err.strip().splitlines()) == 1 and "symbolic link" in err
    assert (tmp_path / "victim.txt").read_text() == "precious\n"
    assert not (tmp_path / "nowhere.txt").exists() and not (tmp_path / "X.parquet").exists()


def test_a_huge_axis_is_refused_before_it_is_built():
    """COUNT is checked before any value is allocated (a 10⁹-value axis was 7.45 GiB)."""
    from loopsweep.errors import GridError
    from loopsweep.sweep.grid import MAX_AXIS_VALUES, parse_axis

    with pytest.raises(GridError, match="above"):
        parse_axis("alpha", f"1:1024:{10 * MAX_AXIS_VALUES}")
    with pytest.raises(GridError, match="above"):
        parse_axis("C", [0.5] * (MAX_AXIS_VALUES + 1))
    assert len(parse_axis("C", "0.1:0.9:5")) == 5


def _census(path):
    df = pd.read_parquet(path)
    return sorted(zip(df["i"], df["j"], df["N"], df["E"].round(12), strict=True))


def test_a_corrupted_journal_part_never_changes_the_census_silently(tmp_path):
    """Journal parts carry a checksum of their rows: an edited value (one E halved, the defect
    that gave 17 branches for 16) and random single-bit flips anywhere in a part are either
    refused in one line naming the part (exit 2) or — a flip in bytes that decode to the same
    rows — leave the census exactly as it was.  Never a different census with exit 0/1."""
    import random
    import shutil

    args = ["grid", "alpha", "C", "--alpha", "16,64", "--C", "0.2,0.43", "--nmode", "8", "-j", "1", "-q"]
    ref = tmp_path / "ref" / "X.parquet"
    ref.parent.mkdir()
    assert run([*args, "-o", str(ref)])[0] in (0, 1)
    want = _census(ref)
    parts = sorted((ref.parent / "X.parquet.journal").glob("part-*.parquet"))
    assert parts and all(b"loopsweep_sha256" in pq.read_schema(p).metadata for p in parts)

    def trial(k, corrupt):
        d = tmp_path / f"t{k}"
        shutil.copytree(ref.parent, d)
        (d / "X.parquet").unlink()  # the rerun rebuilds the census from the journal alone
        part = d / "X.parquet.journal" / parts[k % len(parts)].name
        corrupt(part)
        code, _, err = run([*args, "-o", str(d / "X.parquet")])
        if code == 2:
            assert len(err.strip().splitlines()) == 1 and part.name in err
            return "refused"
        assert code in (0, 1) and _census(d / "X.parquet") == want, "a silently different census"
        return "same"

    def halve_one_E(part):
        t = pq.read_table(part)
        E = t.column("E").to_pylist()
        i = next(k for k, v in enumerate(E) if v)
        E[i] /= 2
        t = t.set_column(t.schema.get_field_index("E"), "E", pa.array(E, pa.float64()))
        pq.write_table(t, part)  # the metadata, checksum included, kept as it was

    assert trial(0, halve_one_E) == "refused"
    rng = random.Random(24)

    def flip(part):
        b = bytearray(part.read_bytes())
        i = rng.randrange(len(b))
        b[i] ^= 1 << rng.randrange(8)
        part.write_bytes(bytes(b))

    outcomes = [trial(k, flip) for k in range(1, 31)]  # 30 random single-bit corruptions
    # measured 18 of 30 refused: the rest hit bytes that decode to the same rows (column statistics,
    # footer text), and then the census is the same — the assertion inside trial(); a third is a
    # floor that still fails if verification were off (then a flip in data changes the census)
    assert outcomes.count("refused") >= 10


def test_a_part_removed_by_a_concurrent_compaction_is_not_called_corrupt(tmp_path):
    """A reader (``info`` on a store being written) that lists the parts, then finds one gone —
    merged and removed by the writer's compaction in between — lists again instead of calling
    the part corrupt (it was 4 in 140 reads)."""
    from loopsweep.sweep.io.journal import Parts
    from loopsweep.sweep.io.store import ATTEMPT_SCHEMA, Store

    st = Store(tmp_path / "X.parquet")
    parts = Parts(tmp_path / "X.parquet", ATTEMPT_SCHEMA, st._read_part)
    parts.open()
    rows = [{"task_key": f"k{i}", "point_id": "p", "i": 0, "j": 0, "x_value": 1.0, "y_value": 1.0} for i in range(4)]
    parts.append(rows[:2], "p000")
    parts.append(rows[2:], "p000")
    first = parts.files()[0]
    real = parts.read
    calls = {"n": 0}

    def racing(q):
        calls["n"] += 1
        if calls["n"] == 1:  # the writer compacts between our listing and our first read
            parts.compact("p000")
            assert not first.exists()
        return real(q)

    parts.read = racing
    assert sorted(parts.load().keys()) == [f"k{i}" for i in range(4)]
