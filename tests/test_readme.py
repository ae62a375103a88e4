"""README's Python block runs as a new user would run it (in an empty folder, a subprocess), and
what it prints is what the README says it prints."""

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_python_block_runs_and_prints_what_it_says(tmp_path):
    (block,) = _python_blocks()
    # a hang detector only: the block maps a 3 × 3 grid at N_mode 16 (seconds on 2 cores)
    r = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    first = r.stdout.splitlines()[0].split()
    # the comment on the print line: N, E to the digits shown, certified
    claim = re.search(r"print\(sol.*#\s*(\S+) (\S+)\.\.\. (\S+)", block).groups()
    assert first[0] == claim[0] and first[1].startswith(claim[1]) and first[2] == claim[2], (first, claim)
    assert (tmp_path / "aC.parquet").is_file() and (tmp_path / "aC-phase_map.png").stat().st_size > 0
    assert "alpha" in r.stdout and "min_eig" in r.stdout
