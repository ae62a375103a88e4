"""loopsweep: phase diagrams of a closed elastic filament with a phase-separating field.

The Python front door (``loopsweep.api``; reference in docs/api.md)::

    import loopsweep as ls
    sol = ls.solve(alpha=1024, C=0.43, convention="table", seed="acorn")   # a certified Solution
    grid = ls.Grid(x=("alpha", [16, 64]), y=("C", [0.3, 0.43]), nmode=16)  # or ls.Grid.builtin("demo")
    census = ls.run(grid, store="aC.parquet", jobs=2)                      # store=None: in memory
    census = ls.open("aC.parquet")                                         # a finished or partial store
    census.branches; census.ground_states(); census.at(alpha=64, C=0.43); census.to_xarray()
    ls.plots.phase_map(census)                                             # every figure of plots.FIGURES

Subpackages: ``loopsweep.core`` (pure numerics), ``loopsweep.sweep`` (batch engine and
Parquet store), ``loopsweep.plots`` (the figures), ``loopsweep.cli`` (the ``loopsweep`` command).

(The census is run by ``ls.run``: ``loopsweep.sweep`` is the engine's subpackage.)

Importing the package loads nothing else: the names above resolve on first use (module
``__getattr__``), so ``loopsweep --help`` never pays for numba, pandas, scipy or matplotlib.
"""

import importlib

__version__ = "0.1.0"

# name -> the module that defines it (loaded on first access)
_API = {"solve": "api", "Grid": "api", "run": "api", "open": "api", "Census": "api"}
_SUBMODULES = ("api", "plots", "errors")

__all__ = ["Census", "Grid", "__version__", "open", "plots", "run", "solve"]


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module(f"{__name__}.{_API[name]}"), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # resolved once
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
