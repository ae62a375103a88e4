"""Write docs/api.md, the Python API's reference, from the docstrings (standard library only).

    python docs/make_api.py            # rewrite docs/api.md
    python docs/make_api.py --check    # exit 1 if docs/api.md is not what this script writes

tests/test_examples.py checks that docs/api.md is current, so a changed signature or docstring
without a regenerated reference fails the suite.
"""

from __future__ import annotations

import importlib
import inspect
import sys
from pathlib import Path

OUT = Path(__file__).resolve().parent / "api.md"

# (module, names in the order the reference shows them)
SECTIONS = (
    ("loopsweep.api", ("solve", "Grid", "grid_from", "run", "open", "Census")),
    (
        "loopsweep.plots",
        (
            "draw",
            "show_point",
            "phase_map",
            "energy_fractions",
            "branch_census",
            "energy_cuts",
            "area_map",
            "show_states",
            "save",
        ),
    ),
)
HEADER = """# Python API reference

[← README](../README.md) · runnable examples: [docs/examples/](examples/)

Generated from the docstrings by `python docs/make_api.py` (do not edit by hand;
`tests/test_examples.py` fails when this page is stale).  `import loopsweep as ls` makes every
name below reachable as `ls.<name>` (the API) and `ls.plots.<name>` (the figures); importing the
package loads none of the numerics until a name is used.
"""


def _doc(obj) -> str:
    doc = inspect.getdoc(obj) or "(no docstring)"
    return "```text\n" + doc + "\n```\n"


class _Plain(str):
    """An annotation shown as written (the modules use postponed annotations: strings)."""

    def __repr__(self) -> str:
        return str(self)


def _signature(name: str, obj, method: bool = False) -> str:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return name
    params = list(sig.parameters.values())[1 if method else 0 :]  # a method's self / cls
    plain = lambda a: (
        a if a is inspect.Parameter.empty else _Plain(a if isinstance(a, str) else inspect.formatannotation(a))
    )
    sig = sig.replace(
        parameters=[p.replace(annotation=plain(p.annotation)) for p in params],
        return_annotation=plain(sig.return_annotation),
    )
    return f"{name}{sig}"


def _members(cls) -> list[tuple[str, object]]:
    """Public methods, class methods and properties defined on ``cls`` itself, in source order."""
    out = []
    for name, member in cls.__dict__.items():
        if name.startswith("_"):
            continue
        if isinstance(member, (classmethod, staticmethod)):
            out.append((name, member.__func__))
        elif isinstance(member, property) or inspect.isfunction(member):
            out.append((name, member))
    return out


def render() -> str:
    """The text of docs/api.md."""
    parts = [HEADER]
    pkg = importlib.import_module("loopsweep")
    parts.append("## `loopsweep`\n\n" + _doc(pkg))
    for modname, names in SECTIONS:
        mod = importlib.import_module(modname)
        parts.append(f"## `{modname}`\n\n" + _doc(mod))
        if modname == "loopsweep.plots":
            rows = "\n".join(
                f"| `{f.name}` | `{f.module}.{f.function}` | `<stem>-{f.file}` | {'yes' if f.default else 'no'} |"
                for f in mod.FIGURES.values()
            )
            parts.append(
                "The figure registry `FIGURES` (`loopsweep plot --only` names; `draw(census, name)` draws any):\n\n"
                "| name | function | file | drawn by default |\n|---|---|---|---|\n" + rows + "\n"
            )
        for name in names:
            obj = getattr(mod, name)
            kind = "class" if inspect.isclass(obj) else "function"
            parts.append(f"### {kind} `{_signature(name, obj)}`\n\n" + _doc(obj))
            if inspect.isclass(obj):
                for mname, member in _members(obj):
                    if isinstance(member, property):
                        parts.append(f"#### property `{name}.{mname}`\n\n" + _doc(member))
                    else:
                        parts.append(f"#### `{name}.{_signature(mname, member, method=True)}`\n\n" + _doc(member))
    return "\n".join(parts)


def main(argv: list[str]) -> int:
    text = render()
    if "--check" in argv:
        current = OUT.read_text(encoding="utf-8") if OUT.exists() else ""
        if current != text:
            print(f"{OUT} is stale: run python docs/make_api.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text, encoding="utf-8")
    print(OUT)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
