"""``--backend dask``: the census of loky exactly, on a local cluster or at a scheduler's
address; BLAS pinned to one thread on the workers; one-line refusals, nothing written.

dask.distributed comes with the test extra; it is imported here at the top on purpose, so
that an install without it fails this file instead of skipping it.
"""

import logging
import os
import sys

import dask
import distributed
import pandas as pd
import pytest
from clirun import run
from threadpoolctl import threadpool_info

from loopsweep.sweep.executors import DaskExecutor, make_executor

# a 2 × 3 plane at N_mode = 8 (ε = 0.15 is well resolved there): two passes, ~50 solves
SMALL = [
    "grid",
    "alpha",
    "C",
    "--alpha",
    "16,64",
    "--C",
    "0.3,0.4,0.5",
    "--eps",
    "0.15",
    "--nmode",
    "8",
    "--nx",
    "32",
    "-q",
]


def _frame(path):
    """The branch table without its timings (the only column that may differ)."""
    return pd.read_parquet(path).drop(columns=["wall_s"])


def _store_files(folder):
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture(scope="module")
def loky_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("loky") / "l.parquet"
    code, _, se = run(SMALL + ["--backend", "loky", "--jobs", "2", "-o", str(out)])
    assert code == 0, se
    return out


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """A scheduler with one single-threaded worker whose BLAS starts with two threads (the
    environment it is spawned with says so), as a worker started by hand without pinning
    would: the executor must pin it.  (The parent's own value wins over dask's default of 1.)
    Its scratch space is a folder of this test session's (not $TMPDIR/dask-scratch-space,
    which the soak's leftover check watches)."""
    scratch = str(tmp_path_factory.mktemp("dask-scratch"))
    with dask.config.set({"temporary-directory": scratch}):
        with pytest.MonkeyPatch.context() as mp, dask.config.set({"distributed.nanny.pre-spawn-environ": {}}):
            mp.setenv("OPENBLAS_NUM_THREADS", "2")
            cluster = distributed.LocalCluster(
                n_workers=1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                local_directory=scratch,
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # 8787 may be taken: a warning
                silence_logs=logging.ERROR,
            )
        client = distributed.Client(cluster, set_as_default=False)
        yield cluster, client
        client.close()
        cluster.close()


def _blas_threads(client) -> list[int]:
    """The thread count of every BLAS library loaded by every worker."""
    info = client.run(threadpool_info)
    return [lib["num_threads"] for libs in info.values() for lib in libs if lib["user_api"] == "blas"]


def test_local_cluster_gives_the_loky_census(loky_run, tmp_path, monkeypatch):
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    out = tmp_path / "d.parquet"
    code, so, se = run(SMALL + ["--backend", "dask", "--jobs", "2", "-o", str(out)])
    assert code == 0, se
    assert "dask local cluster of 2 worker(s)" in se
    pd.testing.assert_frame_equal(_frame(out), _frame(loky_run))
    # the same solves were journaled (task keys are content hashes), each once
    jd, jl = pd.read_parquet(str(out) + ".journal"), pd.read_parquet(str(loky_run) + ".journal")
    assert sorted(jd["task_key"]) == sorted(jl["task_key"]) and jd["task_key"].is_unique


def test_a_scheduler_by_address_and_its_worker_blas_pinned(scheduler, loky_run, tmp_path):
    cluster, client = scheduler
    before = _blas_threads(client)
    if (os.cpu_count() or 1) >= 2:  # OpenBLAS caps its threads at the core count
        assert before and max(before) == 2  # the worker really started multi-threaded
    out = tmp_path / "s.parquet"
    code, _, se = run(SMALL + ["--backend", "dask", "--scheduler", cluster.scheduler_address, "-o", str(out)])
    assert code == 0, se
    assert f"dask scheduler {cluster.scheduler_address}" in se
    pd.testing.assert_frame_equal(_frame(out), _frame(loky_run))
    after = _blas_threads(client)
    assert after and set(after) == {1}  # pinned before its first batch, numpy's and scipy's alike


def test_unreachable_scheduler_from_the_environment_is_one_line(tmp_path, monkeypatch):
    # a port nothing listens on: refused until the connect timeout (5 s) runs out
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:9")
    code, so, se = run(SMALL + ["--backend", "dask", "-o", str(tmp_path / "u.parquet")])
    assert code == 2
    assert se.startswith("loopsweep: error: cannot reach the dask scheduler at tcp://127.0.0.1:9 (")
    assert len(se.strip().splitlines()) == 1 and so == ""
    assert _store_files(tmp_path) == []  # refused before the store is touched


def test_malformed_scheduler_address_is_one_line(tmp_path):
    code, _, se = run(SMALL + ["--backend", "dask", "--scheduler", "nonsense", "-o", str(tmp_path / "m.parquet")])
    assert code == 2 and "cannot reach the dask scheduler at nonsense" in se
    assert len(se.strip().splitlines()) == 1
    assert _store_files(tmp_path) == []


def test_dask_not_installed_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `from distributed import ...` now fails
    code, _, se = run(SMALL + ["--backend", "dask", "-o", str(tmp_path / "n.parquet")])
    assert code == 2
    assert se.strip() == (
        "loopsweep: error: --backend dask needs dask.distributed, which is not installed: "
        "pip install 'loopsweep[cluster]'"
    )
    assert _store_files(tmp_path) == []


def test_scheduler_needs_the_dask_backend(tmp_path):
    code, _, se = run(SMALL + ["--scheduler", "tcp://127.0.0.1:8786", "-o", str(tmp_path / "x.parquet")])
    assert code == 2 and "--scheduler needs --backend dask" in se
    assert _store_files(tmp_path) == []


def test_the_scheduler_address_option_wins_over_the_environment(monkeypatch):
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://10.0.0.1:8786")
    assert DaskExecutor(2).scheduler == "tcp://10.0.0.1:8786"
    assert DaskExecutor(2, scheduler="tcp://10.0.0.2:8786").scheduler == "tcp://10.0.0.2:8786"
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS")
    ex = make_executor("dask", 3)
    assert isinstance(ex, DaskExecutor) and ex.scheduler is None and ex.jobs == 3


def test_boundaries_on_a_local_cluster_give_the_loky_rows(loky_run, tmp_path, monkeypatch):
    """`loopsweep boundaries --backend dask`: the same rows as loky (the segment tasks are the
    same pure functions of the census, wherever they run)."""
    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    batches = []
    real_map = DaskExecutor.map

    def counted(self, *args, **kwargs):  # the dask run must go through the dask executor
        for out in real_map(self, *args, **kwargs):
            batches.append(len(out))
            yield out

    monkeypatch.setattr(DaskExecutor, "map", counted)
    rows = {}
    for backend in ("loky", "dask"):
        out = tmp_path / f"{backend}.boundaries.parquet"
        code, _, se = run(["boundaries", str(loky_run), "-q", "--jobs", "2", "--backend", backend, "-o", str(out)])
        assert code == 0, se
        rows[backend] = pd.read_parquet(out).drop(columns=["wall_s"])
    assert sum(batches) == len(rows["dask"])  # every segment task ran on the cluster
    assert (rows["loky"]["kind"] == "crossing").sum() == 2  # the plane has boundaries to locate
    pd.testing.assert_frame_equal(rows["dask"], rows["loky"])
