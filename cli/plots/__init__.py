"""The paper's figures, drawn from a results store (or a state file, or a flow file) alone.

Each figure function takes the store's DataFrame and provenance (``read_results``) and
returns a small result object holding the matplotlib ``Figure`` plus what was drawn — the
boundary segments, heatmap arrays, shape counts — so that tests can check the content of a
figure, not merely that a file appeared.  The data they draw (the ``Plane``: grid, ground
states, boundaries, census) is ``loopsweep.sweep.plane``, free of matplotlib.

    phase.phase_map(df, meta)            paper Figs. phase_diagrams_alphaC / phase_diagrams_k0C
    fractions.energy_fractions(df, meta) paper Fig. energy_decomp
    census.branch_census(df, meta)       paper Fig. metastable_phasediagram, top row
    cuts.energy_cuts(df, meta, cuts)     paper Fig. metastable_phasediagram, bottom row
    show.show_states(states, title)      paper Fig. metastables (one column per branch)
    flow.plot_flow(path, outdir, fmt)    paper Fig. PDE_solution (from a flow file)

Shared style (colours, tick labels, axes, the lazy matplotlib import, ``save``) is ``style``.
"""

from __future__ import annotations

from .census import Census, branch_census
from .cuts import Cuts, energy_cuts
from .fractions import Fractions, energy_fractions
from .phase import SHAPE_POINTS, PhaseMap, align, curve, phase_map
from .show import Show, show_states
from .style import params_text, save

__all__ = [
    "Census",
    "Cuts",
    "Fractions",
    "PhaseMap",
    "SHAPE_POINTS",
    "Show",
    "align",
    "branch_census",
    "curve",
    "energy_cuts",
    "energy_fractions",
    "params_text",
    "phase_map",
    "save",
    "show_states",
]
