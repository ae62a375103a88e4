"""loopsweep.core — the mathematics, pure and silent.

Arrays and a frozen ``Params`` in, arrays or a structured result out: nothing here prints,
writes files, reads the environment or imports plotting, pandas, joblib or click.

Entry points: ``Params``, ``solve`` (one point, one start → ``Solution``), ``seed``,
``energy_parts``, ``classify``, ``certificate``.  Registries: ``SEED_REGISTRY`` (seeds.py) and
``SOLVER_REGISTRY`` (solvers.py; filled by newton.py and reference.py); outcomes are ``Status``.
"""

import importlib
import sys
import types

# name -> (the submodule defining it, its name there).  Loaded on first use (PEP 562): importing
# one submodule (``loopsweep.core.params`` for the CLI's help) runs this file, which must not
# load the numerics (numba, SciPy) of all the others.
_EXPORTS = {
    "CONSTRAINT_NAMES": ("constraints", "NAMES"),
    "CONVENTIONS": ("params", "CONVENTIONS"),
    "FLOW_STOP_MESSAGES": ("result", "FLOW_STOP_MESSAGES"),
    "FlowStop": ("result", "FlowStop"),
    "PARTS": ("energy", "PARTS"),
    "Params": ("params", "Params"),
    "Problem": ("problem", "Problem"),
    "Result": ("result", "Result"),
    "SEED_NAMES": ("seeds", "SEED_NAMES"),
    "SEED_REGISTRY": ("seeds", "REGISTRY"),
    "SOLVERS": ("solve", "SOLVERS"),
    "SOLVER_REGISTRY": ("solve", "SOLVER_REGISTRY"),  # through solve.py, which fills it (newton, reference)
    "STATUS_MESSAGES": ("result", "STATUS_MESSAGES"),
    "SeedDef": ("seeds", "SeedDef"),
    "Solution": ("solve", "Solution"),
    "SolverDef": ("solvers", "SolverDef"),
    "Status": ("result", "Status"),
    "certificate": ("stability", "certificate"),
    "classify": ("geometry", "classify"),
    "comply": ("seeds", "comply"),
    "count_interfaces": ("geometry", "count_interfaces"),
    "embedding": ("geometry", "embedding"),
    "energy_grad": ("energy", "energy_grad"),
    "energy_hess": ("energy", "energy_hess"),
    "energy_parts": ("energy", "energy_parts"),
    "morphology": ("geometry", "morphology"),
    "seed": ("seeds", "seed"),
    "solve": ("solve", "solve"),
    "uniform_h": ("seeds", "uniform_h"),
}


def __getattr__(name: str):
    """The exported ``name`` from its submodule, imported on first access (then a plain attribute)."""
    try:
        module, attr = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"{__name__}.{module}"), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


class _Package(types.ModuleType):
    """This package's module type: the import system binds every submodule it loads as an
    attribute of the package; the submodule ``solve`` must not shadow the function ``solve``
    exported under the same name (with the eager imports, the later binding won)."""

    def __setattr__(self, name, value):
        if name in _EXPORTS and isinstance(value, types.ModuleType):
            return  # the submodule stays in sys.modules; the name means the export
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


__all__ = [
    "CONSTRAINT_NAMES",
    "CONVENTIONS",
    "FLOW_STOP_MESSAGES",
    "FlowStop",
    "PARTS",
    "Params",
    "Problem",
    "Result",
    "SEED_NAMES",
    "SEED_REGISTRY",
    "SOLVERS",
    "SOLVER_REGISTRY",
    "STATUS_MESSAGES",
    "SeedDef",
    "Solution",
    "SolverDef",
    "Status",
    "certificate",
    "classify",
    "comply",
    "count_interfaces",
    "embedding",
    "energy_grad",
    "energy_hess",
    "energy_parts",
    "morphology",
    "seed",
    "solve",
    "uniform_h",
]
