"""The runnable examples of docs/examples/ run as they are (a subprocess each, as a user runs
them), so they cannot rot; their output is checked against a census read back through the API."""

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import loopsweep as ls

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"
PNG = b"\x89PNG\r\n\x1a\n"


def _run(name: str, *args: str) -> str:
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=900, check=False
    )  # the time-out only detects a hang: the example takes seconds
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_phase_map_example_writes_a_png_of_the_census(tmp_path):
    target = tmp_path / "pm.png"
    out = _run("phase_map.py", str(target))
    assert target.read_bytes()[:8] == PNG
    assert out.strip().splitlines()[-1] == str(target)
    assert out.startswith("Census(alpha × C = 3 × 3,")
    # the printed ground states: one row per point, N and E as numbers
    rows = [line.split() for line in out.splitlines()[2:-1]]
    assert len(rows) == 9 and all(int(r[2]) in (0, 2, 4, 6) and float(r[4]) > 0 for r in rows)


def test_branches_at_point_example_prints_the_points_branches_lowest_first():
    out = _run("branches_at_point.py")
    head, cols, *rows = out.strip().splitlines()
    n = int(re.match(r"(\d+) metastable branch", head).group(1))
    assert len(rows) == n >= 1 and cols.split()[:3] == ["N", "morphology", "E"]
    energies = [float(r.split()[2]) for r in rows]
    assert energies == sorted(energies)
    assert rows[0].split()[7] == "True" and all(r.split()[7] == "False" for r in rows[1:])  # the ground state first
    # the same grid through the API (a deterministic census) holds the same branches there
    grid = ls.Grid(x=("alpha", [64, 256]), y=("C", [0.3, 0.43]), nmode=16, convention="table")
    here = ls.run(grid).at(alpha=256, C=0.43)
    assert [int(r.split()[0]) for r in rows] == here["N"].tolist()
    assert energies == [float(f"{e:.5g}") for e in here["E"]]


def test_the_api_reference_is_what_make_api_writes_now():
    """docs/api.md is generated from the docstrings: a changed signature or docstring must come
    with the regenerated page (python docs/make_api.py)."""
    spec = importlib.util.spec_from_file_location("make_api", EXAMPLES.parent / "make_api.py")
    make_api = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_api)
    text = make_api.render()
    assert "### function `solve(" in text and "#### `Census.at(**point)`" in text  # the page is not empty
    assert (EXAMPLES.parent / "api.md").read_text(encoding="utf-8") == text, "stale: run python docs/make_api.py"
