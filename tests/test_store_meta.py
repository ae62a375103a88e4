"""A results file's grid metadata must agree with its rows: an axis that is not one, the same axis
twice, values that are not numbers or that disagree with the rows (reversed x_values would draw
and name the wrong points) are refused by every reader in one line, exit status 2."""

import json
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from clirun import run

STORE = Path(__file__).parent / "fixtures" / "c2ca47b" / "small.parquet"


def _with_grid(tmp_path, **changes) -> Path:
    """A copy of the fixture store (alpha × C = [16, 64] × [0.1, 0.3]) with its metadata changed;
    no journal beside it, so nothing can rebuild it."""
    t = pq.read_table(STORE)
    md = dict(t.schema.metadata)
    meta = json.loads(md[b"loopsweep"])
    meta.update(changes)
    md[b"loopsweep"] = json.dumps(meta).encode()
    out = tmp_path / "s.parquet"
    pq.write_table(t.replace_schema_metadata(md), out)
    return out


def _refused(code, err, needle):
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1 and needle in lines[0], err


@pytest.mark.parametrize(
    "changes, needle",
    [
        ({"x_axis": "gamma"}, "x_axis 'gamma' is not a grid axis"),
        ({"y_axis": "alpha"}, "x_axis and y_axis are both 'alpha'"),
        ({"x_values": [64.0, 16.0]}, "x_values[0] = 64 but the row there has alpha = 16"),
        ({"y_values": ["a", "b"]}, "y_values is not a list of finite numbers"),
        ({"x_values": [16.0]}, "outside the metadata's 1 x_values"),
    ],
    ids=["unknown-axis", "same-axis", "reversed", "not-numbers", "too-few"],
)
@pytest.mark.parametrize("command", [["info"], ["show", "--at", "alpha=16,C=0.1"], ["boundaries"], ["plot"]])
def test_grid_metadata_that_disagrees_with_the_rows_is_refused(tmp_path, changes, needle, command):
    out = _with_grid(tmp_path, **changes)
    extra = ["-o", str(tmp_path / "fig")] if command == ["plot"] else []
    if command[0] == "show":
        extra = ["-o", str(tmp_path / "show.png")]
    code, _, err = run([command[0], str(out), *command[1:], *extra])
    _refused(code, err, needle)


def test_the_fixture_itself_reads(tmp_path):
    """The check passes a store whose metadata is its own (the refusals above are the edits)."""
    out = tmp_path / "s.parquet"
    shutil.copy(STORE, out)
    code, text, err = run(["info", str(out)])
    assert code == 0, err
