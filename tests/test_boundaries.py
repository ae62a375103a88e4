"""`loopsweep boundaries`: located crossings against a twice-finer grid and against direct
solves, the envelope-theorem derivatives, resume, refusals."""

import json
import math
import os
import re
import signal
import subprocess

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from clirun import LOOPSWEEP, run, wait_for
from scipy.optimize import brentq

from loopsweep.core import Params
from loopsweep.core.constraints import enclosed_area
from loopsweep.core.envelope import PARAMETERS, energy_derivative
from loopsweep.core.solve import solve
from loopsweep.errors import StoreError
from loopsweep.sweep.boundaries import Node, SegmentPath, Track, locate
from loopsweep.sweep.executors import SerialExecutor
from loopsweep.sweep.io.boundaries import COLUMNS, default_output, read_boundaries
from loopsweep.sweep.io.store import read_results
from loopsweep.sweep.plane import row_params, state_x

TOL = 1e-4  # the default --tol
# A 2 × 3 piece of the paper's (α, C) plane (ε = 0.05, table convention, N_mode = 32) holding
# three N = 2|4 boundaries: along C at α = 128 and at α = 256, along α at C = 0.191.
ALPHA = [128.0, 256.0]
C = [0.1432394488, 0.1909859317, 0.2387324146]
# twice as fine in both directions: the log-midpoint in α, the midpoints in C
ALPHA2 = [128.0, 181.019335984, 256.0]
C2 = [0.1432394488, 0.16711269025, 0.1909859317, 0.21485917315, 0.2387324146]
MODEL = ["--eps", "0.05", "--beta", "20", "--kappa0", "3", "--nmode", "32", "--convention", "table"]


def grid_args(alpha, c):
    return ["grid", "alpha", "C", "--alpha", ",".join(map(str, alpha)), "--C", ",".join(map(str, c)), *MODEL]


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """The census of the small plane and its boundaries, by `grid --refine` (the default OUT)."""
    d = tmp_path_factory.mktemp("coarse")
    out = d / "r.parquet"
    code, so, se = run(grid_args(ALPHA, C) + ["-o", str(out), "--jobs", "1", "-q", "--refine"])
    assert code == 0, se
    return out, default_output(out), so


@pytest.fixture(scope="module")
def fine(tmp_path_factory):
    d = tmp_path_factory.mktemp("fine")
    out = d / "r.parquet"
    code, _, se = run(grid_args(ALPHA2, C2) + ["-o", str(out), "--jobs", "1", "-q"])
    assert code == 0, se
    code, so, se = run(["boundaries", str(out), "--jobs", "1", "-q"])
    assert code == 0, se
    return out, default_output(out)


def test_refine_writes_the_default_file_with_every_boundary(coarse):
    res, out, so = coarse
    assert out.name == "r.boundaries.parquet" and out.exists()
    df, meta = read_boundaries(out)
    assert list(df.columns[: len(COLUMNS)]) == COLUMNS
    assert meta["kind"] == "boundaries" and meta["format"] == 1 and meta["tol"] == TOL
    assert meta["config_hash"] == read_results(res)[1]["config_hash"]
    g = df[df.source == "ground"]
    # every neighbouring pair whose ground-state N differ is a task with a located point
    assert len(g) >= 3 and (g.kind != "not_found").all()
    assert set(zip(g.axis, g.i_a, g.j_a, g.i_b, g.j_b, strict=True)) == {
        ("C", 0, 0, 0, 1),
        ("C", 1, 1, 1, 2),
        ("alpha", 0, 1, 1, 1),
    }
    assert "boundaries:" in so and "crossing" in so


def _line_value(r):
    """(fixed coordinate, located value, segment ends) of a row, in the segment's own scale."""
    if r.axis == "C":
        return ("C", r.x_a), r.y, (r.y_a, r.y_b)
    return ("alpha", r.y_a), math.log(r.x), (math.log(r.x_a), math.log(r.x_b))


def test_located_points_agree_with_a_twice_finer_grid(coarse, fine):
    """The issue's must-show: each boundary point of the coarse grid is found again from the
    grid twice as fine, within the tolerance.  Each is within TOL (in its own segment's s) of
    the true point, a fine segment is half a coarse one: they agree to 1.5·TOL in coarse s."""
    dc, _ = read_boundaries(coarse[1])
    df, _ = read_boundaries(fine[1])
    dc, df = dc[dc.source == "ground"], df[(df.source == "ground") & (df.kind != "not_found")]
    for r in dc.itertuples():
        line, v, (lo, hi) = _line_value(r)
        near = []
        for q in df.itertuples():
            ql, qv, _ = _line_value(q)
            if q.kind == r.kind and q.axis == r.axis and np.isclose(ql[1], line[1]) and lo <= qv <= hi:
                near.append(qv)
        assert near, f"no fine-grid point for {r.kind} on {line}"
        ds = min(abs(qv - v) for qv in near) / (hi - lo)
        assert ds <= 1.5 * TOL, (r.kind, line, ds)


def _end_state(df, i, j):
    g = df[(df.i == i) & (df.j == j) & df.is_ground_state]
    r = g.iloc[0]
    return row_params(r), state_x(r), int(r.N)


def test_a_crossing_is_where_direct_solves_have_equal_energies(coarse):
    """Independent of the continuation: E_a − E_b from solves at each C warm-started straight
    from the two end states (no continuation nodes, no envelope derivatives), root by brentq
    to 1e-10 in s; the located s must lie within TOL of it."""
    res, out, _ = coarse
    cen, _ = read_results(res)
    b, _ = read_boundaries(out)
    r = b[(b.kind == "crossing") & (b.axis == "C") & (b.i_a == 1)].iloc[0]
    pa, xa, na = _end_state(cen, r.i_a, r.j_a)
    pb, xb, nb = _end_state(cen, r.i_b, r.j_b)
    path = SegmentPath("C", r.y_a, r.y_b)

    def energy(p, x, n, s):
        sol = solve(p.with_(C=path.value(s)), x, max_escapes=0, estimate_error=False)
        assert sol.result.success and sol.stable and sol.info["N"] == n  # still the same branch
        return sol.E

    f = lambda s: energy(pa, xa, na, s) - energy(pb, xb, nb, s)  # noqa: E731
    root = brentq(f, max(0.0, r.s - 0.05), min(1.0, r.s + 0.05), xtol=1e-10)
    assert abs(root - r.s) <= TOL
    # and the row's energies are the two branches' at the located point
    assert r.E_a == pytest.approx(energy(pa, xa, na, r.s), rel=1e-9)
    assert r.E_b == pytest.approx(energy(pb, xb, nb, r.s), rel=1e-9)


@pytest.mark.parametrize("name", PARAMETERS)
def test_envelope_derivatives_match_finite_differences(coarse, name):
    """dE/dp of a branch against central differences of direct solves at p ± h (warm-started
    from the branch).  Truncation error ~h²E'''/6 ≈ 1e-8 relative at h = 1e-4·p, and the
    solves' energy error is quadratic in the KKT residual (≤ 1e-8): far below rtol 1e-6.
    For the area, 0.05 below the branch's own enclosed area is prescribed: the branch continues
    into the constrained problem, where dE/d(area) is its area multiplier, of order 1 (at its own
    area the multiplier is ~0 and the differences' round-off, ~1e-12·E/h, would dominate)."""
    cen, _ = read_results(coarse[0])
    p, x, n = _end_state(cen, 0, 1)
    if name == "area":
        p = p.with_(area=round(enclosed_area(x, p) - 0.05, 6))
    sol = solve(p, x, max_escapes=0, estimate_error=False)
    d = energy_derivative(sol.x, sol.result.lam, p, name)
    v = getattr(p, name)
    h = 1e-4 * (abs(v) or 1.0)  # dbend: v = 0 at the paper model

    def E(t):
        return solve(p.with_(**{name: t}), sol.x, max_escapes=0, estimate_error=False).E

    try:
        p.with_(**{name: v - h})
        fd = (E(v + h) - E(v - h)) / (2 * h)
    except ValueError:  # v at the edge of its domain (a parameter that must be >= 0): one-sided,
        fd = (-3 * E(v) + 4 * E(v + h) - E(v + 2 * h)) / (2 * h)  # also second order
    assert d == pytest.approx(fd, rel=1e-6, abs=1e-9)


def test_the_mass_multiplier_sign_is_checked_against_a_different_point():
    """dE/dC = +λ_mass (the mass constraint is (1/2π)∫ch − C): at a second point, other convention."""
    p = Params(alpha=16, C=0.3, nmode=16, eps=0.15, nx=64)
    sol = solve(p, "acorn")
    h = 1e-5
    e = [solve(p.with_(C=p.C + k * h), sol.x, max_escapes=0, estimate_error=False).E for k in (1, -1)]
    assert energy_derivative(sol.x, sol.result.lam, p, "C") == pytest.approx((e[0] - e[1]) / (2 * h), rel=1e-6)


def test_segment_path_and_hermite_model():
    path = SegmentPath("alpha", 128.0, 256.0)
    assert path.value(0) == 128.0 and path.value(1) == 256.0
    assert path.value(0.5) == pytest.approx(128 * math.sqrt(2), rel=1e-14)
    assert path.s_of(path.value(0.3)) == pytest.approx(0.3, rel=1e-12)
    assert path.dvalue(0.5) == pytest.approx(path.value(0.5) * math.log(2), rel=1e-14)
    lin = SegmentPath("C", 0.2, 0.3)
    assert lin.value(0.5) == pytest.approx(0.25) and lin.dvalue(0.2) == pytest.approx(0.1)
    # a cubic is reproduced exactly by the Hermite model through two nodes
    E = lambda s: 1 - 2 * s + 3 * s**2 - 4 * s**3  # noqa: E731
    dE = lambda s: -2 + 6 * s - 12 * s**2  # noqa: E731
    tr = Track(0.0, 1.0, 2, Params())
    tr.nodes = [Node(s, np.zeros(1), E(s), dE(s), 1.0) for s in (0.0, 0.6)]
    for s in (0.1, 0.33, 0.59):
        assert tr.hermite(s) == pytest.approx(E(s), abs=1e-13)


class _Stop:
    """A progress display that interrupts the run after its first finished batch."""

    def __init__(self, total, initial):
        self.n = 0

    def update(self, n):
        self.n += n
        raise KeyboardInterrupt

    def close(self):
        pass


def _rows(path):
    df, _ = read_boundaries(path)
    return df.drop(columns=["wall_s"])


def test_resume_after_an_interruption_gives_the_same_rows(coarse, tmp_path):
    res, out, _ = coarse
    new = tmp_path / "b.parquet"
    with pytest.raises(KeyboardInterrupt):
        locate(res, new, executor=SerialExecutor(), progress=_Stop)
    assert not new.exists() and any((tmp_path / "b.parquet.journal").iterdir())
    s = locate(res, new, executor=SerialExecutor())
    assert s.reused >= 1 and s.solved == s.tasks - s.reused
    pd.testing.assert_frame_equal(_rows(new), _rows(out))
    # a third run solves nothing and rewrites the same file
    before = pq.read_table(new).to_pandas()
    s = locate(res, new, executor=SerialExecutor())
    assert s.solved == 0 and s.reused == s.tasks
    pd.testing.assert_frame_equal(pq.read_table(new).to_pandas(), before)


def test_kill_9_then_rerun_gives_the_same_rows(coarse, tmp_path):
    """`loopsweep boundaries` killed with SIGKILL (no cleanup runs) after its first journaled
    segments: the rerun reuses them and writes the rows of the uninterrupted run."""
    res, out, _ = coarse
    new = tmp_path / "k.parquet"
    journal = tmp_path / "k.parquet.journal"
    cmd = [*LOOPSWEEP, "boundaries", str(res), "-o", str(new), "--jobs", "1", "-q"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        # 120 s: a generous bound on a loaded machine, not a timing claim
        wait_for(lambda: p.poll() is not None or (journal.is_dir() and any(journal.glob("part-*.parquet"))))
        killed = p.poll() is None
        if killed:
            os.killpg(p.pid, signal.SIGKILL)
    finally:
        p.communicate(timeout=60)
    assert killed, "the run ended before its first journaled segment could be interrupted"
    assert not new.exists()  # killed before the end: only the journal holds its work
    parts = len(list(journal.glob("part-*.parquet")))
    assert parts >= 1
    done = subprocess.run([a for a in cmd if a != "-q"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    reused = re.search(r"(\d+) reused", done.stdout + done.stderr)
    assert reused and int(reused.group(1)) >= 1, done.stdout + done.stderr  # resumed, not redone
    pd.testing.assert_frame_equal(_rows(new), _rows(out))


def test_bad_input_is_one_line_and_exit_2(coarse, tmp_path):
    res, out, _ = coarse
    foreign = tmp_path / "x.parquet"
    foreign.write_text("not parquet")
    cases = [
        [str(tmp_path / "missing.parquet")],
        [str(foreign)],
        [str(res), "-o", str(res)],
        [str(res), "-o", str(foreign)],
        [str(res), "-o", str(out), "--tol", "1e-3"],  # the boundaries of another tolerance
        [str(res), "--tol", "0"],
        [str(res), "--steps", "0"],
        [str(res), "--jobs", "0"],
    ]
    stamp = out.stat().st_mtime_ns
    for args in cases:
        code, so, se = run(["boundaries", *args, "-q"])
        assert code == 2, (args, se)
        assert se.startswith("loopsweep: error:") and len(se.strip().splitlines()) == 1, se
    assert foreign.read_text() == "not parquet" and out.stat().st_mtime_ns == stamp


def test_an_unfinished_census_is_refused(tmp_path):
    res = tmp_path / "r.parquet"
    code, _, _ = run(grid_args(ALPHA, C[:2]) + ["-o", str(res), "--jobs", "1", "-q", "--max-passes", "1"])
    assert code == 1 and not read_results(res)[1]["complete"]
    code, _, se = run(["boundaries", str(res), "-q"])
    assert code == 2 and "not a complete census" in se


def test_read_boundaries_refuses_other_files(coarse, tmp_path):
    res, out, _ = coarse
    with pytest.raises(StoreError, match="not a loopsweep boundaries file"):
        read_boundaries(res)  # a results store
    with pytest.raises(StoreError, match="no such file"):
        read_boundaries(tmp_path / "nothing.parquet")
    t = pq.read_table(out)
    md = json.loads(t.schema.metadata[b"loopsweep"])
    pq.write_table(t.replace_schema_metadata({b"loopsweep": json.dumps({**md, "format": 99}).encode()}), tmp_path / "f")
    with pytest.raises(StoreError, match="format 99"):
        read_boundaries(tmp_path / "f")
    # and the other way round: a boundaries file given where a results store is expected
    with pytest.raises(StoreError, match="a loopsweep boundaries file, not a results file"):
        read_results(out)
    code, _, err = run(["plot", str(out), "-o", str(tmp_path / "figs")])
    assert code == 2 and "a loopsweep boundaries file, not a results file" in err and len(err.strip().splitlines()) == 1


# An N = 2 sliver between N = 4 and N = 0 at C = 0.764: on the α line 256 → 512 the two
# grid points' ground states are N = 4 and N = 0, the N = 2 phase lies in between (found
# by neighbour seeding, so the plane needs its C neighbours too).
HC = [0.7161972439, 0.7639437268, 0.8116902097]


def test_a_phase_between_two_grid_points_is_located_as_two_crossings(tmp_path):
    """The coarse segment's two crossings (4|2, then 2|0) are the plain crossings of the grid
    with the α midpoint added (where N = 2 is the ground state), to 1.5·TOL in coarse s."""
    located = {}
    for name, alpha in (("coarse", [256.0, 512.0]), ("fine", [256.0, 362.038671968, 512.0])):
        out = tmp_path / f"{name}.parquet"
        code, _, se = run(grid_args(alpha, HC) + ["-o", str(out), "--jobs", "1", "-q", "--refine"])
        assert code == 0, se
        df, _ = read_boundaries(default_output(out))
        on = df[(df.axis == "alpha") & (df.j_a == 1) & (df.kind == "crossing")]
        located[name] = sorted((math.log(r.x), int(r.N_a), int(r.N_b)) for r in on.itertuples())
    c, f = located["coarse"], located["fine"]
    assert [n for _, *n in c] == [[4, 2], [2, 0]] == [n for _, *n in f]
    span = math.log(512.0 / 256.0)
    for (vc, *_), (vf, *_) in zip(c, f, strict=True):
        assert abs(vc - vf) / span <= 1.5 * TOL


def test_generic_partial_derivative_matches_every_closed_form():
    """The central difference at fixed state that an 'exact' parameter without a closed form gets
    (a new term's parameter) against each closed form of core.envelope, at a converged acorn:
    its error is ~1e-10 relative (truncation δ²E'''/6, round-off ulp·E/δ), so rel 1e-7 (abs 1e-9
    for dE/dβ ~1e-5, whose difference of two E ~10 loses five digits)."""
    from loopsweep.core.envelope import _partial

    p = Params(alpha=64, C=0.43, nmode=16, dbend=0.3)
    sol = solve(p, "acorn")
    for name in ("alpha", "eps", "beta", "kappa0", "dbend"):
        exact = energy_derivative(sol.x, sol.result.lam, p, name)
        assert _partial(sol.x, p, name) == pytest.approx(exact, rel=1e-7, abs=1e-9), name
