"""docs/glossary.md explains every word a run prints: the terms are read from the code that
prints them (the format strings of `grid`'s summary, the progress labels, the statuses, the
flags of `solve`'s table), so a new word there fails this test until the glossary has it."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import loopsweep
from loopsweep.core.result import Status

ROOT = Path(loopsweep.__file__).resolve().parent
GLOSSARY = ROOT / "docs" / "glossary.md"


def _function(path: Path, name: str) -> ast.FunctionDef:
    """The function ``name`` ("f", or "Class.method") of the module at ``path``."""
    tree: ast.AST = ast.parse(path.read_text(encoding="utf-8"))
    *owner, name = name.split(".")
    if owner:
        tree = next(n for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name == owner[0])
    found = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == name]
    assert len(found) == 1, f"{path.name}: {len(found)} functions named {name}"
    return found[0]


def _strings(node: ast.AST) -> list[str]:
    """Every string constant under ``node``, the literal parts of f-strings included; not the
    docstring, nor format specifications (the ``.4g`` of ``{v:.4g}``)."""
    skip = {
        id(n)
        for f in ast.walk(node)
        if isinstance(f, ast.FormattedValue) and f.format_spec
        for n in ast.walk(f.format_spec)
    }
    body = getattr(node, "body", None)
    if isinstance(body, list) and body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        skip.add(id(body[0].value))
    return [
        n.value
        for n in ast.walk(node)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in skip
    ]


def phrases(strings: list[str]) -> set[str]:
    """The words of format strings: each literal piece between punctuation (, ; : ( ) = and
    newlines), stripped, with at least four characters and a letter (drops ', ', '.1f', 's')."""
    out = set()
    for s in strings:
        for piece in re.split(r"[,;:()=\n]", s):
            piece = piece.strip()
            if len(piece) >= 4 and re.search(r"[A-Za-z]", piece):
                out.add(piece)
    return out


def summary_terms() -> set[str]:
    """The words `loopsweep grid`'s summary can print (cli/grid_cmd.py ``_summary``) and those of
    the ground-state map it ends with (sweep/census.py ``Census.ground_map``)."""
    terms = phrases(_strings(_function(ROOT / "cli" / "grid_cmd.py", "_summary")))
    terms |= phrases(_strings(_function(ROOT / "sweep" / "census.py", "Census.ground_map")))
    return terms


def verify_statuses() -> set[str]:
    """The resolution check's outcomes: the values ``ResolutionCheck.merge`` assigns to ``st``."""
    merge = _function(ROOT / "sweep" / "strategy.py", "ResolutionCheck.merge")
    return {
        n.value.value
        for n in ast.walk(merge)
        if isinstance(n, ast.Assign)
        and [t.id for t in n.targets if isinstance(t, ast.Name)] == ["st"]
        and isinstance(n.value, ast.Constant)
    }


def progress_terms() -> set[str]:
    """The progress bars' labels (every strategy's ``label``, k written as 'k') and the keys the
    engine shows beside the count."""
    from loopsweep.cli.options import SWEEP_DEFAULTS as S
    from loopsweep.sweep.strategy import Deflation, NeighbourSeeding, ResolutionCheck

    nb = NeighbourSeeding(S["seeds"], S["e_tol"], S["max_passes"])
    labels = {nb.label(7), ResolutionCheck(S["verify_eig"], S["verify_factor"]).label(7)}
    src = (ROOT / "sweep" / "strategy.py").read_text(encoding="utf-8")
    for kind in set(re.findall(r'self\._kind = "(\w+)"', src)):
        d = Deflation(nb, 1)
        d._kind = kind
        labels.add(d.label(7))
    keys = {"census"}  # cli/grid_cmd.py's bar adds it to the engine's keys
    engine = ast.parse((ROOT / "sweep" / "engine.py").read_text(encoding="utf-8"))
    for call in ast.walk(engine):
        if (
            isinstance(call, ast.Call)
            and isinstance(call.func, ast.Attribute)
            and call.func.attr in ("update", "close")
        ):
            for kw in call.keywords:
                if kw.arg is None:  # **{...}
                    keys |= {k for k in _strings(kw.value) if k.isidentifier()}
    return {label.replace("7", "k") for label in labels} | keys


def solve_terms() -> set[str]:
    """Every status a solve can end with (``core.result.Status``, and ``rtol_not_met`` of
    --nmode auto, as solve_cmd tests it) and the words of solve's table: its stability column
    and the flags after the status (cli/solve_cmd.py ``_table``)."""
    src = (ROOT / "cli" / "solve_cmd.py").read_text(encoding="utf-8")
    statuses = {str(s) for s in Status} | set(re.findall(r'\["status"\] == "(\w+)"', src))
    table = _strings(_function(ROOT / "cli" / "solve_cmd.py", "_table"))
    flags = {s.strip() for s in table if re.fullmatch(r" [a-z-]+", s)}
    stability = {s for s in table if s in ("minimum", "saddle")}
    return statuses | flags | stability


def glossary_terms() -> list[str]:
    """The glossary's terms: every `code span` of docs/glossary.md."""
    return re.findall(r"`([^`]+)`", GLOSSARY.read_text(encoding="utf-8"))


def missing(terms: set[str], defined: list[str]) -> list[str]:
    """The terms no code span of the glossary contains (case-insensitive)."""
    low = [d.lower() for d in defined]
    return sorted(t for t in terms if not any(t.lower() in d for d in low))


def test_the_terms_are_read_from_the_code():
    """The parsers find the words a reader meets (so an empty parse cannot pass vacuously)."""
    s = summary_terms()
    assert {"saddles left", "saddles escaped inside solves", "warm starts stopped early as duplicates"} <= s
    check = {"resolution check", "fragile certificates re-checked at 2× N_mode", "none needed"}
    assert check | {"seed", "neighbour", "deflation"} <= s
    assert verify_statuses() == {"confirmed", "moved", "saddle", "failed"}
    p = progress_terms()
    assert {"pass k", "verify ×2 modes", "pass k (deflation)", "pass k (neighbour)", "branches", "new"} <= p
    t = solve_terms()
    assert {"h_collapse", "duplicate", "rtol_not_met", "marginal", "under-resolved", "minimum"} <= t


def test_missing_reports_a_term_the_glossary_lacks():
    assert missing({"saddles left", "a word nobody defined"}, ["saddles left"]) == ["a word nobody defined"]
    assert missing({"moved"}, ["`moved`"]) == []


@pytest.mark.parametrize(
    "source", [summary_terms, verify_statuses, progress_terms, solve_terms], ids=lambda f: f.__name__
)
def test_the_glossary_explains_every_printed_word(source):
    gaps = missing(source(), glossary_terms())
    assert not gaps, f"docs/glossary.md has no entry for: {', '.join(gaps)}"
