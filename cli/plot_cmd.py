"""``loopsweep plot`` and ``loopsweep show``: the paper's figures from a results file.

Nothing here re-solves: every figure is drawn from the store (or state file) alone.
matplotlib is imported only when a figure is drawn (``plots.style._mpl``), so
``loopsweep grid`` and ``loopsweep solve`` never pay for it.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import click

from .. import plots  # the registry only: the figure modules load when a figure is drawn
from ..errors import OK, FigureError, GridValueError, OutputError, StateFileError, StoreError
from .app import cli

FIGURES = tuple(plots.FIGURES)  # every figure --only can name (the registry, plots/__init__.py)
DEFAULT_FIGURES = ",".join(f.name for f in plots.FIGURES.values() if f.default)
FILE_NAMES = {f.name: f.file for f in plots.FIGURES.values()}
FORMATS = ("png", "pdf", "svg")


def _make_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"-o {out}: cannot create the folder ({e.strerror or e})") from None


def _save(fig, path: str, dpi: int) -> None:
    try:
        plots.save(fig, path, dpi=dpi)
    except OSError as e:
        raise OutputError(f"cannot write {path} ({e.strerror or e})") from None


def _refuse_existing(paths, force: bool) -> None:
    """Before drawing anything: an existing output file is replaced only with --force."""
    if force:
        return
    # a folder in the way is not replaced by anything: saving there fails with its own line
    there = [str(p) for p in paths if os.path.lexists(p) and not os.path.isdir(p)]
    if there:
        more = f" (and {len(there) - 1} more)" if len(there) > 1 else ""
        raise OutputError(f"{there[0]} exists{more}; use --force to replace it, or choose another -o")


def _read_store(path: str):
    """The store as an API Census (the reader refuses a missing, foreign or damaged file in one line)."""
    from .. import api
    from ..sweep.plane import NEEDED_COLUMNS

    return api.open(path, columns=NEEDED_COLUMNS)


def _in(source: str, fn, *args):
    """fn(*args), a FigureError naming ``source`` (the figures' data model does not know the path)."""
    try:
        return fn(*args)
    except FigureError as e:
        raise FigureError(f"{source}: {e}") from None


def _belongs(bmeta: dict, meta: dict) -> str | None:
    """None if a boundaries file was located from this results file, else why not."""
    import numpy as np

    h, hb = meta.get("config_hash"), bmeta.get("config_hash")
    if not h or h != hb:
        return f"it was located from a results file with config_hash {hb!r}, this one has {h!r}"
    for k in ("x_axis", "y_axis"):
        if bmeta.get(k) != meta.get(k):
            return f"its {k} is {bmeta.get(k)!r}, the results file's {meta.get(k)!r}"
    for k in ("x_values", "y_values"):
        a, b = bmeta.get(k), meta.get(k)
        if a is None or b is None or len(a) != len(b) or not np.allclose(a, b, rtol=1e-12, atol=0):
            return f"its {k} differ from the results file's"
    return None


def _boundaries_for(results: str, meta: dict, path: str | None, ignore: bool):
    """The boundaries file's rows for RESULTS: ``--boundaries FILE`` (refused if foreign), else the
    default-named file beside RESULTS if it exists and belongs to it (a foreign one is ignored
    with a warning), else None."""
    if ignore:
        return None
    from ..sweep.io import boundaries as boundaries_io

    if path is not None:
        bdf, bmeta = boundaries_io.read_boundaries(path)
        why = _belongs(bmeta, meta)
        if why:
            raise FigureError(f"--boundaries {path}: not the boundaries of {results}: {why}")
        return bdf
    default = boundaries_io.default_output(results)
    if not default.exists():
        return None
    try:
        bdf, bmeta = boundaries_io.read_boundaries(default)
    except StoreError as e:
        click.echo(f"loopsweep: warning: ignoring {default}: {e}", err=True)
        return None
    why = _belongs(bmeta, meta)
    if why:
        click.echo(f"loopsweep: warning: ignoring {default}: {why}", err=True)
        return None
    return bdf


@cli.command()
@click.argument("results", metavar="RESULTS", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--outdir",
    default=".",
    show_default=True,
    type=click.Path(file_okay=False),
    help="directory for the figures (created if missing)",
)
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="png", help="image format")
@click.option(
    "--cut",
    "cuts",
    multiple=True,
    metavar="AXIS=V[,V..]",
    help="energy cuts at these values of the non-C axis (repeatable)  [default: alpha=128,256,512,1024 "
    "where present, else up to 4 grid values]",
)
@click.option(
    "--only",
    default=DEFAULT_FIGURES,
    show_default=True,
    help="which figures, comma-separated, out of " + ", ".join(FIGURES) + " (area: A/π of the ground state)",
)
@click.option("--dpi", type=int, default=None, help="resolution of png output  [default: 200; 130 for a flow file]")
@click.option("--force", is_flag=True, help="replace figure files that already exist")
@click.option(
    "--admissible",
    is_flag=True,
    help="take as ground state the lowest branch that does not self-intersect (column is_admissible_ground_state)",
)
@click.option(
    "--boundaries",
    "boundaries_file",
    default=None,
    type=click.Path(dir_okay=False),
    help="the boundaries file to draw (from loopsweep boundaries)  [default: RESULTS with .parquet replaced by "
    ".boundaries.parquet, when it exists and was located from RESULTS]",
)
@click.option("--no-boundaries", is_flag=True, help="ignore any boundaries file: cell-edge boundaries only")
@click.option(
    "--sharp",
    is_flag=True,
    help="also draw the sharp-interface prediction (eps -> 0): E_sharp of N = 0 and 4 (inextensible) in the "
    "energy cuts; on the phase map the N = 0|4 boundary, inextensible (dash-dot) and at the plane's beta (dotted)",
)
@click.option(
    "--delta-e",
    "delta_e",
    is_flag=True,
    help="energy cuts: plot dE = E - E_ground of each branch at each point instead of E, so near-degenerate "
    "branches are told apart (the sharp-limit energies are then left out)",
)
@click.option(
    "--true-scale",
    is_flag=True,
    help="phase map: draw every cell's shape at one length scale, so sizes compare across the plane  "
    "[default: each shape fitted to its cell]",
)
def plot(
    results, outdir, fmt, cuts, only, dpi, force, admissible, boundaries_file, no_boundaries, sharp, delta_e, true_scale
):
    """Draw the paper's figures from a results store (no re-solving).

    \b
    <stem>-phase_map        ground-state curve in every cell, coloured by c; N = 0 shaded;
                            phase boundaries on the cell edges, one colour per kind
    <stem>-energy_fractions E_bend/E and E_metric/E of the ground state, boundaries dashed
    <stem>-branch_census    per N: light = local minimum above the ground state, dark = ground state
    <stem>-energy_cuts      E of each branch against C at fixed α (markers: local minima), C* dotted

    With a boundaries file (loopsweep boundaries; RESULTS.boundaries.parquet is picked up when it
    belongs to RESULTS) the phase and fraction maps draw the located boundaries as curves through
    the located points (steps remain for pairs not refined), the census the existence limits of
    the metastable branches, and the cuts mark the located crossings.

    A gradient-flow file (from loopsweep flow) is handed to the flow plotter instead.

    \b
    Example:
      loopsweep plot aC.parquet -o figs/ --cut alpha=256,1024
    """
    if dpi is not None and (dpi < 20 or dpi > 1200):
        raise OutputError(f"--dpi must be between 20 and 1200, got {dpi}")
    want = [w.strip() for w in only.split(",") if w.strip()]
    for w in want:
        if w not in FIGURES:
            raise FigureError(f"--only: unknown figure {w!r}; choose from {', '.join(FIGURES)}")
    if not want:
        raise FigureError("--only names no figure")
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{outdir} exists and is not a directory")
    from ..sweep.io.sniff import Kind, sniff

    if sniff(results) is Kind.FLOW:
        from .. import api
        from ..plots import flow as flow_figure

        if cuts or only != DEFAULT_FIGURES:
            raise FigureError(f"{results} is a flow file: --cut and --only apply to results stores only")
        if admissible:
            raise FigureError(f"{results} is a flow file: --admissible applies to results stores only")
        if boundaries_file or no_boundaries or sharp:
            raise FigureError(f"{results} is a flow file: --boundaries and --sharp apply to results stores only")
        if delta_e or true_scale:
            raise FigureError(f"{results} is a flow file: --delta-e and --true-scale apply to results stores only")
        _refuse_existing([out / name for name in flow_figure.figure_names(results, fmt)], force)
        _make_dir(out)
        try:
            paths = api.plot_flow(results, str(out), fmt, dpi=dpi or flow_figure.DPI)
        except OSError as e:
            raise OutputError(f"{results}: cannot write its figure in {out} ({e.strerror or e})") from None
        for p in paths:
            click.echo(p)
        return OK

    from ..sweep.lookup import cut_indices
    from ..sweep.plane import admissible_ground

    t0 = time.perf_counter()
    census = _read_store(results)
    df, meta = census.branches, census.meta
    pl = _in(results, lambda: census.plane)
    if len(df) == 0:
        raise FigureError(f"{results}: holds no branches yet (is the run still starting?)")
    idx = cut_indices(pl, cuts)
    if not meta.get("complete", False):
        click.echo(
            f"loopsweep: warning: {results} is not complete (a run in progress or interrupted); drawing what it holds",
            err=True,
        )
    stem = Path(results).name
    for suf in (".parquet", ".pq"):
        if stem.endswith(suf):
            stem = stem[: -len(suf)]
    _refuse_existing([out / f"{stem}-{FILE_NAMES[w]}.{fmt}" for w in want], force)
    if boundaries_file is not None and no_boundaries:
        raise FigureError("--boundaries and --no-boundaries exclude each other")
    bdf = _boundaries_for(results, meta, boundaries_file, no_boundaries)
    if admissible:
        df = admissible_ground(df)
    _make_dir(out)
    written = []
    for w in want:
        res = _in(results, plots.FIGURES[w].draw, df, meta, bdf, bool(sharp), idx, bool(delta_e), bool(true_scale))
        path = out / f"{stem}-{FILE_NAMES[w]}.{fmt}"
        _save(res.fig, str(path), dpi or 200)
        written.append(str(path))
        click.echo(str(path))
        if sharp and w == "phase" and not res.sharp_lines:
            click.echo(
                "loopsweep: note: --sharp: the predicted N = 0|4 boundary (it depends on eps and C only) "
                "does not cross this plane",
                err=True,
            )
        if sharp and delta_e and w == "cuts":
            click.echo(
                "loopsweep: note: --delta-e: the energy cuts leave out the sharp-limit energies (there is no "
                "ground-state energy between grid points to subtract)",
                err=True,
            )
    nx, ny = pl.shape
    click.echo(
        f"loopsweep plot: {len(written)} figure(s) of {pl.x_axis} × {pl.y_axis} = {nx} × {ny} points, "
        f"{len(df)} branches, in {time.perf_counter() - t0:.1f} s",
        err=True,
    )
    return OK


@cli.command()
@click.argument("source", metavar="RESULTS|STATE", type=click.Path(dir_okay=False))
@click.option(
    "--at",
    "at",
    default=None,
    metavar="X=V,Y=V",
    help="the grid point of a results store, e.g. alpha=1024,C=0.43 (a value names the grid value "
    "equal to it to the digits given and within 1 %)",
)
@click.option("--branch", "branch_n", type=int, default=None, metavar="N", help="only the branch(es) with N interfaces")
@click.option(
    "-o",
    "--output",
    default=None,
    type=click.Path(dir_okay=False),
    help="figure file  [default: <stem>-show[-<point>].<format> in the current directory]",
)
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="png", help="image format (without -o)")
@click.option("--dpi", type=int, default=200, help="resolution of png output")
@click.option("--force", is_flag=True, help="replace the figure file if it exists")
def show(source, at, branch_n, output, fmt, dpi, force):
    """The branches at one point, as in the paper's Fig. metastables.

    One column per branch, ordered by N: top, the real-space curve coloured by c, the rest
    circle dashed and a dot at σ = 0; bottom, c, κ and g = h² against σ.  E and its parts
    head each column.  RESULTS|STATE is a results store (give --at) or a state file from
    ``loopsweep solve --save`` (every distinct state in it: same N and E counts once).

    \b
    Examples:
      loopsweep show aC.parquet --at alpha=1024,C=0.43
      loopsweep solve --alpha 1024 --C 0.43 --convention table --save t1.json && loopsweep show t1.json
    """
    if dpi < 20 or dpi > 1200:
        raise OutputError(f"--dpi must be between 20 and 1200, got {dpi}")
    if not os.path.exists(source):
        raise StateFileError(f"{source}: no such file")
    if output is not None:
        ext = Path(output).suffix.lower().lstrip(".")
        if ext not in FORMATS:
            raise OutputError(f"-o {output}: name a .png, .pdf or .svg file")
        d = os.path.dirname(os.path.abspath(output))
        if not os.path.isdir(d):
            raise OutputError(f"-o {output}: the folder {d} does not exist")
    stem = Path(source).stem
    if at is not None:
        states, title, tag = _states_from_store(source, at, branch_n)
    else:
        from ..sweep.io.sniff import Kind, sniff

        kind = sniff(source)
        if kind is Kind.RESULTS:
            raise StateFileError(f"{source} is a results store: choose a grid point with --at X=V,Y=V")
        if kind in (Kind.FLOW, Kind.BOUNDARIES, Kind.DYNAMICS, Kind.PARQUET):
            _read_store(source)  # names the problem (flow file, foreign Parquet, ...)
        states, title, tag = _states_from_file(source, branch_n)
    res = _in(source, plots.show_states, states, title)
    path = output or f"{stem}-show{tag}.{fmt}"
    if os.path.isdir(path):
        raise OutputError(f"{path} is a directory; name a file with -o")
    _refuse_existing([path], force)
    _save(res.fig, path, dpi)
    from ..core.energy import PARTS

    for st in states:
        p = st.parts
        parts = "  ".join(f"{k}={p[k]:.4g}" for k in PARTS if k in p)
        click.echo(f"N={st.N:<2} E={p['E']:.6g}  {parts}" + (f"  ({st.note})" if st.note else ""))
    click.echo(path)
    return OK


def _keep_branch(states, branch_n, missing: str):
    """The states with N = branch_n (all if None); a one-line error naming what is present."""
    if branch_n is None:
        return states
    have = sorted({s.N for s in states})
    kept = [s for s in states if s.N == branch_n]
    if not kept:
        raise GridValueError(f"--branch {branch_n}: {missing} (present: N = {', '.join(map(str, have))})")
    return kept


def _states_from_store(source: str, at: str, branch_n):
    from ..sweep.lookup import grid_point
    from ..sweep.plane import states_at

    census = _read_store(source)
    pl = _in(source, lambda: census.plane)
    if len(census.branches) == 0:
        raise FigureError(f"{source}: holds no branches yet (is the run still starting?)")
    if not census.complete:
        click.echo(
            f"loopsweep: warning: {source} is not complete (a run in progress or interrupted); "
            "the point may gain branches",
            err=True,
        )
    i, j = grid_point(pl, at, source)
    states = states_at(pl, i, j)
    where = f"{pl.x_axis}={pl.xv[i]:.6g}, {pl.y_axis}={pl.yv[j]:.6g}"
    if not states:
        raise GridValueError(f"{source}: no branch was found at {where}")
    states = _keep_branch(states, branch_n, f"no N={branch_n} branch at {where}")
    title = "Branches at " + plots.params_text(states[0].params) + f"   [{Path(source).name}]"
    tag = f"-{pl.x_axis}{pl.xv[i]:.4g}-{pl.y_axis}{pl.yv[j]:.4g}"
    return states, title, tag


def _states_from_file(source: str, branch_n):
    import numpy as np

    from ..core import classify, energy_parts
    from ..core.energy import PARTS
    from ..sweep.io import statefile  # module-qualified: tests replace the reader
    from ..sweep.plane import ShowState

    raw = statefile.read_states(source)
    states, seeds = [], []
    for n, s in enumerate(raw):
        p, x, summ = s["params"], s["x"], s.get("summary") or {}
        where = f"state {n}" + (f" (seed {s['seed']})" if s.get("seed") else "") + f" at alpha={p.alpha:g}, C={p.C:g}"
        if not np.all(np.isfinite(x)):
            raise StateFileError(
                f"{source}: {where} has non-finite coefficients ({int(np.sum(~np.isfinite(x)))} of "
                f"{x.size}); it cannot be drawn"
            )
        try:
            parts = {k: float(summ[k]) for k in ("E", *PARTS) if k in summ}
        except (TypeError, ValueError):
            raise StateFileError(f"{source}: {where} has a summary energy that is not a number") from None
        if len(parts) < 1 + len(PARTS):  # a state file that predates a part: all recomputed
            parts = {k: float(v) for k, v in energy_parts(x, p).items()}
        bad = [k for k, v in parts.items() if not math.isfinite(v)]
        if bad:
            raise StateFileError(f"{source}: {where} has non-finite {', '.join(bad)}; it cannot be drawn")
        N = int(summ["N"]) if "N" in summ else int(classify(x, p)["N"])
        note = []
        if summ.get("status") not in (None, "converged"):
            note.append(str(summ["status"]))
        elif summ.get("stable") is False:
            note.append("saddle")
        if summ.get("self_intersect"):
            note.append("self-intersecting")
        dup = next(
            (
                k
                for k, t in enumerate(states)
                if t.N == N and t.params == p and abs(t.parts["E"] - parts["E"]) <= 1e-5 * max(1.0, abs(parts["E"]))
            ),
            None,
        )
        if dup is not None:  # the same branch again (σ-shift copy): count its seed only
            if s.get("seed"):
                seeds[dup].append(s["seed"])
            continue
        states.append(ShowState(p, x, N, parts, ", ".join(note)))
        seeds.append([s["seed"]] if s.get("seed") else [])
    for st, sd in zip(states, seeds, strict=True):
        if sd:
            seeds_text = ("seeds " if len(sd) > 1 else "seed ") + ", ".join(sd)
            st.note = ", ".join(([st.note] if st.note else []) + [seeds_text])
    states = _keep_branch(states, branch_n, f"{source} has no N={branch_n} state")
    states.sort(key=lambda s: (s.N, s.parts["E"]))
    ps = {s.params for s in states}
    title = (
        ("States at " + plots.params_text(states[0].params)) if len(ps) == 1 else "States"
    ) + f"   [{Path(source).name}]"
    return states, title, ""
