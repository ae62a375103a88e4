"""The paper's figures, drawn from a census (or a state file, or a flow file) alone.

Each figure function takes a ``Census`` (``loopsweep.open``, ``loopsweep.run``), or the
branch table and provenance it holds (``read_results``) given apart, and
returns a small result object holding the matplotlib ``Figure`` plus what was drawn — the
boundary segments, heatmap arrays, shape counts — so that tests can check the content of a
figure, not merely that a file appeared.  The data they draw (the ``Plane``: grid, ground
states, boundaries, census) is ``loopsweep.sweep.plane``, free of matplotlib.

    phase.phase_map(census)              paper Figs. phase_diagrams_alphaC / phase_diagrams_k0C
    fractions.energy_fractions(census)   paper Fig. energy_decomp
    census.branch_census(census)         paper Fig. metastable_phasediagram, top row
    cuts.energy_cuts(census, cuts)       paper Fig. metastable_phasediagram, bottom row
    show.show_states(states, title)      paper Fig. metastables (one column per branch);
    show_point(census, alpha=.., C=..)   the same for one grid point of a census
    flow.plot_flow(path, outdir, fmt)    paper Fig. PDE_solution (from a flow file)
    area.area_map(census)                A/π of the ground state (not a paper figure)

``FIGURES`` is the registry ``loopsweep plot`` draws from (``--only`` names, file names);
``draw(census, name)`` draws any of its figures.  Each result's ``.fig`` is the matplotlib
``Figure`` (``.ax`` or ``.axes`` its axes); ``save(fig, path)`` writes it.

Shared style (colours, tick labels, axes, the lazy matplotlib import, ``save``) is ``style``.

Importing the package loads none of the figure modules (nor numpy): the registry names its
figures by module, and each name below resolves on first use (module ``__getattr__``), so
``loopsweep plot --help`` can list the figures without loading the numerics.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from ..errors import FigureError

# name -> the module of this package that defines it (loaded on first access)
_NAMES = {
    **dict.fromkeys(("AreaMap", "area_map"), "area"),
    **dict.fromkeys(("Census", "branch_census"), "census"),
    **dict.fromkeys(("Cuts", "energy_cuts"), "cuts"),
    **dict.fromkeys(("Fractions", "energy_fractions"), "fractions"),
    **dict.fromkeys(("SHAPE_POINTS", "PhaseMap", "align", "curve", "phase_map"), "phase"),
    **dict.fromkeys(("Show", "show_states"), "show"),
    **dict.fromkeys(("census_data", "params_text", "save"), "style"),
}
_MODULES = ("area", "census", "cuts", "flow", "fractions", "phase", "show", "style")


def _module(name: str):
    return importlib.import_module(f"{__name__}.{name}")


def __getattr__(name: str):
    if name in _NAMES:
        return getattr(_module(_NAMES[name]), name)
    if name in _MODULES:
        return _module(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class FigureDef:
    """One figure of ``loopsweep plot``: its ``--only`` name, its file name, and how it is drawn.

    ``function`` of ``module`` (this package's) draws it from (df, meta) and the keywords
    named in ``uses`` (of bounds, sharp, cut_indices, relative, true_scale); ``default``: drawn
    when ``--only`` is not given."""

    name: str
    file: str
    module: str
    function: str
    uses: tuple[str, ...] = ("bounds",)
    default: bool = True

    def draw(
        self,
        df,
        meta,
        bounds=None,
        sharp: bool = False,
        cuts: list[int] | None = None,
        relative: bool = False,
        true_scale: bool = False,
    ):
        """The figure's result object (``.fig`` the matplotlib Figure) of a branch table and its provenance."""
        given = {"bounds": bounds, "sharp": sharp, "cut_indices": cuts, "relative": relative, "true_scale": true_scale}
        return getattr(_module(self.module), self.function)(df, meta, **{k: given[k] for k in self.uses})


# the registry `loopsweep plot` reads: a new figure is a module here and one entry
FIGURES: dict[str, FigureDef] = {
    f.name: f
    for f in (
        FigureDef("phase", "phase_map", "phase", "phase_map", ("bounds", "sharp", "true_scale")),
        FigureDef("fractions", "energy_fractions", "fractions", "energy_fractions"),
        FigureDef("census", "branch_census", "census", "branch_census"),
        FigureDef("cuts", "energy_cuts", "cuts", "energy_cuts", ("cut_indices", "bounds", "sharp", "relative")),
        # A/π of the ground state (the area_enclosed column): not among the paper's figures
        FigureDef("area", "area_map", "area", "area_map", default=False),
    )
}


def draw(
    census,
    name: str,
    bounds=None,
    sharp: bool = False,
    cuts: list[int] | None = None,
    relative: bool = False,
    true_scale: bool = False,
):
    """The figure ``name`` of the registry (``FIGURES``: phase, fractions, census, cuts, area) of a census.

    Parameters
    ----------
    census : Census
        ``loopsweep.open(...)`` or ``loopsweep.run(...)``.
    name : str
        A key of ``FIGURES``.
    bounds : pandas.DataFrame, optional
        A boundaries file's rows (``loopsweep boundaries``), drawn as located curves.
    sharp : bool
        Also draw the sharp-interface prediction (phase map, energy cuts).
    cuts : list of int, optional
        The energy cuts' indices along the non-C axis (default: up to four grid values).
    relative : bool
        Energy cuts: ΔE = E − E_ground of each branch at each point instead of E.
    true_scale : bool
        Phase map: every cell's shape drawn at one length scale (default: each fitted to its cell).

    Returns
    -------
    The figure's result object; ``.fig`` the matplotlib Figure.
    """
    if name not in FIGURES:
        raise FigureError(f"unknown figure {name!r}; choose from {', '.join(FIGURES)}")
    df, meta = _module("style").census_data(census)
    return FIGURES[name].draw(df, meta, bounds, sharp, cuts, relative, true_scale)


def show_point(census, title: str | None = None, **point):
    """Paper Fig. metastables at the grid point of ``census`` nearest to ``point`` (``Census.states``):
    one column per branch, ordered by N; ``title`` defaults to the point's parameters."""
    states = census.states(**point)
    if not states:
        raise FigureError(f"no branch at {', '.join(f'{k}={v}' for k, v in point.items())}")
    style = _module("style")
    return _module("show").show_states(
        states, title if title is not None else "Branches at " + style.params_text(states[0].params)
    )


__all__ = ["FIGURES", "FigureDef", "draw", "show_point", *_NAMES, *_MODULES]
