"""The package's import structure: no import cycle, and no import inside a function body.

The graph is read from the source (the AST of every module of the installed package), not
from a running interpreter, so that an import that only works because of the order in which
modules happen to load is still seen as the cycle it is.  An edge a -> b is a module-level
``import``/``from`` statement of a naming b (relative imports resolved; ``from p import x``
is an edge to p.x when x is a module, else to p; importing p.q.r also runs p and p.q, unless
the importer lives inside them).
"""

from __future__ import annotations

import ast
import importlib.util
import pkgutil
from pathlib import Path

import pytest

import loopsweep

# imports allowed inside a function body, with the reason
LAZY_ALLOWED = {
    "matplotlib": "figures only: `loopsweep grid` and `solve` never pay for it",
    "joblib": "optional/heavy executor backends, imported when the executor starts",
    "dask": "optional/heavy executor backends, imported when the executor starts",
    "distributed": "optional/heavy executor backends, imported when the executor starts",
    "threadpoolctl": "dask workers pin their BLAS at run time; the driver pins through the environment",
    "xarray": "optional export extra: `loopsweep export -o X.nc` alone needs it",
    "h5netcdf": "optional export extra: `loopsweep export -o X.nc` alone needs it",
    "h5py": "optional export extra: `loopsweep export -o X.nc` alone needs it",
    "tqdm": "a progress bar, imported when one starts (cli/progress.py): a command's --help does not load it",
}
# cli/ command modules may import inside a command's body (the group loads a command's module
# only when it is used, and a command's body loads only what that command runs); nothing else may
_COMMANDS = ("barriers", "bench", "boundaries", "dynamics", "export", "flow", "grid", "grids", "info", "plot", "solve")
LAZY_MODULES = tuple(f"loopsweep.cli.{m}_cmd" for m in _COMMANDS)
# modules whose function-body imports are being removed on the core/ and sweep/ branches of
# the same issue; strict, so that each entry fails (XPASS) as soon as its module is clean
# and must then be deleted here
PENDING: set[str] = set()


def package_sources(pkg) -> dict[str, tuple[Path, bool]]:
    """{module name: (source path, is a package)} of every module under ``pkg``."""
    out = {pkg.__name__: (Path(pkg.__file__), True)}
    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        spec = importlib.util.find_spec(info.name)
        if spec is not None and spec.origin and spec.origin.endswith(".py"):
            out[info.name] = (Path(spec.origin), info.ispkg)
    return out


def _resolve(module: str, is_pkg: bool, level: int, name: str | None) -> str:
    """The absolute name of ``from <level dots><name> import ...`` written in ``module``."""
    if level == 0:
        return name or ""
    base = module.split(".")
    base = base if is_pkg else base[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _module_level(tree: ast.Module):
    """Import statements outside any function or class body."""
    stack = list(tree.body)
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            stack.extend(ast.iter_child_nodes(node))


def import_graph(sources: dict[str, tuple[Path, bool]]) -> dict[str, set[str]]:
    """{module: modules of ``sources`` it imports at module level}."""
    graph: dict[str, set[str]] = {m: set() for m in sources}

    def add(src: str, target: str) -> None:
        parts = target.split(".")
        for n in range(1, len(parts) + 1):
            t = ".".join(parts[:n])
            inside = src == t or src.startswith(t + ".")  # the importer's own packages are already running
            if t in sources and t != src and not inside:
                graph[src].add(t)

    for mod, (path, is_pkg) in sources.items():
        for node in _module_level(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                for a in node.names:
                    add(mod, a.name)
            else:
                base = _resolve(mod, is_pkg, node.level, node.module)
                for a in node.names:
                    full = f"{base}.{a.name}" if base else a.name
                    add(mod, full if full in sources else base)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle [a, b, ..., a] of the graph, or None."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    path: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        path.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return path[path.index(m) :] + [m]
            if m not in state:
                c = visit(m)
                if c:
                    return c
        path.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            c = visit(n)
            if c:
                return c
    return None


def function_body_imports(path: Path, module: str, is_pkg: bool) -> list[tuple[int, str]]:
    """(line, absolute module) of every import inside a function body."""
    out = []
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    for f in ast.walk(tree):
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            for node in ast.walk(f):
                if isinstance(node, ast.Import):
                    out += [(node.lineno, a.name) for a in node.names]
                elif isinstance(node, ast.ImportFrom):
                    out.append((node.lineno, _resolve(module, is_pkg, node.level, node.module)))
    return sorted(set(out))


SOURCES = package_sources(loopsweep)


def test_the_walk_sees_the_whole_package():
    for name in (
        "loopsweep.errors",
        "loopsweep.cli.main",
        "loopsweep.plots.style",
        "loopsweep.api",
        "loopsweep.core.params",
        "loopsweep.sweep.plane",
        "loopsweep.sweep.lookup",
    ):
        assert name in SOURCES


def test_no_import_cycle():
    graph = import_graph(SOURCES)
    assert graph["loopsweep.cli.main"] >= {"loopsweep.cli.app", "loopsweep.errors"}  # the graph is not empty
    assert graph["loopsweep.api"] >= {"loopsweep.sweep.engine", "loopsweep.core.solve"}
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_cycle_finder_finds_an_injected_cycle(tmp_path):
    """The same graph builder on a small package where a imports b imports c imports a
    (relative and absolute), beside acyclic imports of the parent package."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from . import a\n")
    (pkg / "sub" / "a.py").write_text("from .b import thing\n")
    (pkg / "sub" / "b.py").write_text("import pkg.sub.c\nthing = 1\n")
    (pkg / "sub" / "c.py").write_text("def f():\n    import os\n\nif True:\n    from ..sub import a\n")
    sources = {"pkg": (pkg / "__init__.py", True), "pkg.sub": (pkg / "sub" / "__init__.py", True)}
    sources.update({f"pkg.sub.{m}": (pkg / "sub" / f"{m}.py", False) for m in "abc"})
    graph = import_graph(sources)
    assert graph["pkg.sub"] == {"pkg.sub.a"}  # a package importing its own module is no cycle by itself
    cycle = find_cycle(graph)
    assert cycle is not None and set(cycle) == {"pkg.sub.a", "pkg.sub.b", "pkg.sub.c"}
    (pkg / "sub" / "c.py").write_text("def f():\n    from . import a\n")  # inside a function: not an edge
    assert find_cycle(import_graph(sources)) is None
    assert function_body_imports(pkg / "sub" / "c.py", "pkg.sub.c", False) == [(2, "pkg.sub")]


@pytest.mark.parametrize("module", sorted(SOURCES))
def test_no_import_inside_a_function_body(module, request):
    if module in PENDING:
        request.applymarker(pytest.mark.xfail(strict=True, reason="being cleaned on the core/ and sweep/ branches"))
    path, is_pkg = SOURCES[module]
    if module in LAZY_MODULES:
        return
    bad = [
        (line, name)
        for line, name in function_body_imports(path, module, is_pkg)
        if name.split(".")[0] not in LAZY_ALLOWED
    ]
    assert not bad, f"{path}: imports inside a function body: " + ", ".join(f"line {n}: {m}" for n, m in bad)
