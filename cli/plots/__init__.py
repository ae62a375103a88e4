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
    area.area_map(df, meta)              A/π of the ground state (not a paper figure)

``FIGURES`` is the registry ``loopsweep plot`` draws from (``--only`` names, file names).

Shared style (colours, tick labels, axes, the lazy matplotlib import, ``save``) is ``style``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from .area import AreaMap, area_map
from .census import Census, branch_census
from .cuts import Cuts, energy_cuts
from .fractions import Fractions, energy_fractions
from .phase import SHAPE_POINTS, PhaseMap, align, curve, phase_map
from .show import Show, show_states
from .style import params_text, save


@dataclass(frozen=True)
class FigureDef:
    """One figure of ``loopsweep plot``: its ``--only`` name, its file name, and how it is drawn.

    draw(df, meta, bounds, sharp, cuts) returns the figure's result object (``.fig`` the
    matplotlib Figure); ``default``: drawn when ``--only`` is not given."""

    name: str
    file: str
    draw: Callable
    default: bool = True


# the registry `loopsweep plot` reads: a new figure is a module here and one entry
FIGURES: dict[str, FigureDef] = {
    f.name: f
    for f in (
        FigureDef(
            "phase", "phase_map", lambda df, meta, bounds, sharp, cuts: phase_map(df, meta, bounds=bounds, sharp=sharp)
        ),
        FigureDef(
            "fractions", "energy_fractions", lambda df, meta, bounds, sharp, cuts: energy_fractions(df, meta, bounds)
        ),
        FigureDef("census", "branch_census", lambda df, meta, bounds, sharp, cuts: branch_census(df, meta, bounds)),
        FigureDef(
            "cuts",
            "energy_cuts",
            lambda df, meta, bounds, sharp, cuts: energy_cuts(df, meta, cuts, bounds=bounds, sharp=sharp),
        ),
        # A/π of the ground state (the area_enclosed column): not among the paper's figures
        FigureDef("area", "area_map", lambda df, meta, bounds, sharp, cuts: area_map(df, meta, bounds), default=False),
    )
}

__all__ = [
    "FIGURES",
    "AreaMap",
    "Census",
    "FigureDef",
    "Cuts",
    "Fractions",
    "PhaseMap",
    "SHAPE_POINTS",
    "Show",
    "align",
    "area_map",
    "branch_census",
    "curve",
    "energy_cuts",
    "energy_fractions",
    "params_text",
    "phase_map",
    "save",
    "show_states",
]
