"""loopsweep.core — the mathematics, pure and silent.

Arrays and a frozen ``Params`` in, arrays or a structured result out: nothing here prints,
writes files, reads the environment or imports plotting, pandas, joblib or click.

Entry points: ``Params``, ``solve`` (one point, one start → ``Solution``), ``seed``,
``energy_parts``, ``classify``, ``certificate``.  Registries: ``SEED_REGISTRY`` (seeds.py) and
``SOLVER_REGISTRY`` (solvers.py; filled by newton.py and reference.py); outcomes are ``Status``.
"""

from .constraints import NAMES as CONSTRAINT_NAMES
from .energy import PARTS, energy_grad, energy_hess, energy_parts
from .geometry import classify, count_interfaces, embedding, morphology
from .params import CONVENTIONS, Params
from .problem import Problem
from .result import FLOW_STOP_MESSAGES, STATUS_MESSAGES, FlowStop, Result, Status
from .seeds import REGISTRY as SEED_REGISTRY
from .seeds import SEED_NAMES, SeedDef, comply, seed, uniform_h
from .solve import SOLVERS, Solution, solve
from .solvers import SOLVER_REGISTRY, SolverDef
from .stability import certificate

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
