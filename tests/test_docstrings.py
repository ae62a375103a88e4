"""Every public function and class of core/ and sweep/ is documented: a class has a docstring,
a function one with a Parameters or Returns section (numpydoc), as the style guide asks."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import loopsweep

ROOT = Path(loopsweep.__file__).resolve().parent
FILES = sorted(p for d in ("core", "sweep") for p in (ROOT / d).rglob("*.py"))


def undocumented(path: Path) -> list[str]:
    """The public top-level definitions of ``path`` that lack the documentation asked for."""
    out = []
    for node in ast.parse(path.read_text()).body:
        if not isinstance(node, ast.FunctionDef | ast.ClassDef) or node.name.startswith("_"):
            continue
        doc = ast.get_docstring(node) or ""
        if isinstance(node, ast.ClassDef):
            if not doc:
                out.append(f"class {node.name} (line {node.lineno})")
        elif "Parameters" not in doc and "Returns" not in doc:
            out.append(f"{node.name} (line {node.lineno})")
    return out


def test_the_check_finds_an_undocumented_function(tmp_path):
    f = tmp_path / "m.py"
    f.write_text('def f(x):\n    """One line only."""\n\n\ndef _private(x):\n    pass\n\n\nclass A:\n    pass\n')
    assert undocumented(f) == ["f (line 1)", "class A (line 9)"]


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_public_definitions_are_documented(path):
    missing = undocumented(path)
    assert not missing, f"{path.relative_to(ROOT)}: " + ", ".join(missing)
