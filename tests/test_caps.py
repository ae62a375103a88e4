"""Every cap is applied before any work (issue 24, item 5), and inputs that used to be read as
something else are refused (item 7: an empty --scheduler): one line, exit 2."""

import os

import pytest
from clirun import run

from loopsweep.cli import options

TINY = '[grid]\nx = "alpha"\ny = "C"\n[axes]\nalpha = [1, 4]\nC = [0.3, 0.4]\n[params]\nnmode = 16\nnx = 64\n'


def one_line(code, err, needle):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def two_cores(monkeypatch):
    monkeypatch.setattr(options, "cores_available", lambda: 2)


@pytest.mark.parametrize("command", ["grid", "boundaries", "barriers"])
def test_more_jobs_than_cores_is_refused_before_any_work(tmp_path, two_cores, command):
    args = {
        "grid": ["grid", "--grid", str(tmp_path / "t.toml"), "-o", str(tmp_path / "o.parquet")],
        "boundaries": ["boundaries", str(tmp_path / "none.parquet")],
        "barriers": ["barriers", str(tmp_path / "none.parquet")],
    }[command]
    (tmp_path / "t.toml").write_text(TINY)
    code, _, err = run([*args, "--jobs", "1000", "-q"])
    line = one_line(code, err, "--jobs 1000 is more than the 2 core(s)")
    assert ("--allow-large" in line) == (command != "barriers")  # offered only where the option exists
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.toml"]  # nothing written


def test_allow_large_and_a_remote_scheduler_lift_the_jobs_cap(two_cores):
    options.check_workers(1000, "loky", None, True)
    options.check_workers(1000, "dask", "tcp://10.0.0.5:8786", False)  # its workers are not this machine's
    options.check_workers(2, "loky", None, False)  # at the cap
    with pytest.raises(options.GridError, match="--jobs 3 is more than the 2"):
        options.check_workers(3, "loky", None, False)
    with pytest.raises(options.GridError, match="--jobs 3"):
        options.check_workers(3, "dask", None, False)  # a local dask cluster is this machine's


def test_the_default_jobs_is_never_refused(tmp_path, monkeypatch):
    """On a one-core machine the default --jobs 2 runs: the refusal is for a number asked for."""
    monkeypatch.setattr(options, "cores_available", lambda: 1)
    (tmp_path / "t.toml").write_text(TINY)
    code, _, err = run(["grid", "--grid", str(tmp_path / "t.toml"), "-o", str(tmp_path / "no" / "o.parquet")])
    one_line(code, err, "does not exist")  # the run got past the jobs check to the output's folder


@pytest.mark.parametrize("value", ["", "  "])
def test_an_empty_scheduler_is_refused_not_read_as_a_local_cluster(tmp_path, value):
    (tmp_path / "t.toml").write_text(TINY)
    code, _, err = run(
        ["grid", "--grid", str(tmp_path / "t.toml"), "-o", str(tmp_path / "o.parquet"), "--backend", "dask"]
        + ["--scheduler", value, "--jobs", "1"]
    )
    one_line(code, err, "--scheduler is empty")
    code, _, err = run(["boundaries", str(tmp_path / "none.parquet"), "--backend", "dask", "--scheduler", value])
    one_line(code, err, "--scheduler is empty")


def test_boundaries_steps_above_the_cap_are_refused_before_the_file_is_read(tmp_path):
    code, _, err = run(["boundaries", str(tmp_path / "none.parquet"), "--steps", "1000000000"])
    one_line(code, err, "--steps 1000000000 is above the cap of 1000")
    # at the cap the steps pass, and the missing file is what is refused
    code, _, err = run(["boundaries", str(tmp_path / "none.parquet"), "--steps", "1000"])
    assert code == 2 and "no such file" in err and "--steps" not in err, err


def test_a_grid_file_axis_count_above_the_cap_is_refused_before_allocation(tmp_path):
    (tmp_path / "g.toml").write_text('[grid]\nx = "alpha"\ny = "C"\n[axes]\nalpha = "1:1024:100000000"\n')
    code, _, err = run(["grid", "--grid", str(tmp_path / "g.toml"), "-o", str(tmp_path / "o.parquet")])
    one_line(code, err, "COUNT 100,000,000 is above")


def test_the_dask_executor_refuses_an_empty_address():
    from loopsweep.errors import ExecutorError
    from loopsweep.sweep.executors import DaskExecutor

    with pytest.raises(ExecutorError, match="address is empty"):
        DaskExecutor(2, scheduler="")
    assert DaskExecutor(2, scheduler=None).scheduler in (None, os.environ.get("DASK_SCHEDULER_ADDRESS"))
