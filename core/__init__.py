"""loopsweep.core — the mathematics, pure and silent.

Arrays and a frozen ``Params`` in, arrays or a structured result out: nothing here prints,
writes files, reads the environment or imports plotting, pandas, joblib or click.

Entry points: ``Params``, ``solve`` (one point, one start → ``Solution``), ``seed``,
``energy_parts``, ``classify``, ``certificate``.
"""

from .constraints import NAMES as CONSTRAINT_NAMES
from .energy import PARTS, energy_grad, energy_hess, energy_parts
from .geometry import classify, count_interfaces, embedding, morphology
from .params import CONVENTIONS, Params
from .problem import Problem
from .seeds import SEED_NAMES, comply, seed, uniform_h
from .solve import SOLVERS, Solution, solve
from .stability import certificate

__all__ = [
    "CONSTRAINT_NAMES", "CONVENTIONS", "PARTS", "Params", "Problem", "SEED_NAMES", "SOLVERS",
    "Solution", "certificate", "classify", "comply", "count_interfaces", "embedding",
    "energy_grad", "energy_hess", "energy_parts", "morphology",
    "seed", "solve", "uniform_h",
]
