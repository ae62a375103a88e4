"""``loopsweep plot`` and ``loopsweep show``: the paper's figures from a results file.

Nothing here re-solves: every figure is drawn from the store (or state file) alone.
matplotlib is imported only inside the commands (via ``figures``), so ``loopsweep grid``
and ``loopsweep solve`` never pay for it.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import click

from ..sweep.io.sniff import Kind, sniff
from .main import BadInput, cli

FIGURES = ("phase", "fractions", "census", "cuts")
FILE_NAMES = {"phase": "phase_map", "fractions": "energy_fractions", "census": "branch_census", "cuts": "energy_cuts"}
FORMATS = ("png", "pdf", "svg")


def _make_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise BadInput(f"-o {out}: cannot create the folder ({e.strerror or e})") from None


def _save(F, fig, path: str, dpi: int) -> None:
    try:
        F.save(fig, path, dpi=dpi)
    except OSError as e:
        raise BadInput(f"cannot write {path} ({e.strerror or e})") from None


# the columns the figures read; a store lacking one is refused with its name (other columns
# may come and go between versions without breaking plotting)
NEEDED_COLUMNS = ["i", "j", "alpha", "beta", "eps", "kappa0", "m", "C", "nmode", "nx", "convention", "closure",
                  "branch", "is_ground_state", "N", "E", "E_bend", "E_well", "E_interface", "E_metric",
                  "self_intersect", "coef_h", "coef_k", "coef_c"]


def _read_store(path: str):
    from ..sweep.io.store import StoreError, read_results

    try:
        return read_results(path, columns=NEEDED_COLUMNS)
    except StoreError as e:
        raise BadInput(str(e)) from None


AT_REL_TOL = 0.01  # a value written with few digits still names a grid value only within 1 %


def match_value(axis: str, text: str, values) -> int:
    """Index of the grid value named by ``text``.

    A value v names a grid value u when u equals v to the digits written *and* lies within
    1 % of it (|u − v| ≤ 0.01·|v|): "0.43" names 0.4297 (C_total/2π grids print rounded),
    "64" names 63.99999999999999, but "0.5" does not name 0.4775 (which rounds to 0.5 at
    one digit, yet is 4.5 % off).  A value in e-notation names u within 1e-6 relative; any
    value names a grid value equal to it within 1e-9.  A value that matches none, or more
    than one, is an error naming the grid."""
    try:
        v = float(text)
    except ValueError:
        raise BadInput(f"{axis}={text!r} is not a number") from None
    if not math.isfinite(v):
        raise BadInput(f"{axis}={text!r} is not a finite number")
    vals = [float(u) for u in values]
    exact = [k for k, u in enumerate(vals) if abs(u - v) <= 1e-9 * max(1.0, abs(u))]
    if len(exact) == 1:
        return exact[0]
    t = text.strip().lower()
    if "e" in t:
        cand = [k for k, u in enumerate(vals) if abs(u - v) <= 1e-6 * max(1.0, abs(u))]
    else:
        d = len(t.split(".", 1)[1]) if "." in t else 0
        half = 0.5 * 10.0**-d * (1 + 1e-9)
        rel = AT_REL_TOL * abs(v) * (1 + 1e-9)
        cand = [k for k, u in enumerate(vals) if abs(u - v) <= min(half, rel)]
    grid = ", ".join(f"{u:.4g}" for u in vals)
    if not cand:
        raise BadInput(f"{axis}={text} is not a grid value (the {axis} grid: {grid})")
    if len(cand) > 1:
        raise BadInput(f"{axis}={text} is ambiguous (matches {', '.join(f'{vals[k]:.6g}' for k in cand)}); "
                       "give more digits")
    return cand[0]


def _parse_pairs(spec: str, what: str) -> list[tuple[str, str]]:
    out = []
    for part in spec.split(","):
        part = part.strip()
        if not part:
            continue
        if "=" not in part:
            if out:  # a comma list of values for the previous name: alpha=128,256
                out.append((out[-1][0], part))
                continue
            raise BadInput(f"{what} must look like NAME=VALUE[,NAME=VALUE], got {spec!r}")
        k, v = part.split("=", 1)
        out.append((k.strip(), v.strip()))
    if not out:
        raise BadInput(f"{what} is empty")
    return out


def _cut_indices(pl, cuts: tuple[str, ...]):
    from .figures import cut_axes

    if not cuts:
        return None
    along, across = cut_axes(pl)
    vals = pl.xv if across == pl.x_axis else pl.yv
    idx = []
    for spec in cuts:
        for name, val in _parse_pairs(spec, "--cut"):
            if name != across:
                raise BadInput(f"--cut {name}=...: the cuts of this store are at fixed {across} "
                               f"(E against {along}); use --cut {across}=VALUE")
            k = match_value(across, val, vals)
            if k not in idx:
                idx.append(k)
    return idx


@cli.command()
@click.argument("results", metavar="RESULTS", type=click.Path(dir_okay=False))
@click.option("-o", "--outdir", default=".", show_default=True, type=click.Path(file_okay=False),
              help="directory for the figures (created if missing)")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="png", help="image format")
@click.option("--cut", "cuts", multiple=True, metavar="AXIS=V[,V..]",
              help="energy cuts at these values of the non-C axis (repeatable)  [default: alpha=128,256,512,1024 "
                   "where present, else up to 4 grid values]")
@click.option("--only", default=",".join(FIGURES), show_default=True,
              help="which figures, comma-separated, out of " + ", ".join(FIGURES))
@click.option("--dpi", type=int, default=200, help="resolution of png output")
def plot(results, outdir, fmt, cuts, only, dpi):
    """Draw the paper's figures from a results store (no re-solving).

    \b
    <stem>-phase_map        ground-state curve in every cell, coloured by c; N = 0 shaded;
                            phase boundaries on the cell edges, one colour per kind
    <stem>-energy_fractions E_bend/E and E_metric/E of the ground state, boundaries dashed
    <stem>-branch_census    per N: light = local minimum above the ground state, dark = ground state
    <stem>-energy_cuts      E of each branch against C at fixed α (markers: local minima), C* dotted

    A gradient-flow file (from loopsweep flow) is handed to the flow plotter instead.

    \b
    Example:
      loopsweep plot aC.parquet -o figs/ --cut alpha=256,1024
    """
    if dpi < 20 or dpi > 1200:
        raise BadInput(f"--dpi must be between 20 and 1200, got {dpi}")
    want = [w.strip() for w in only.split(",") if w.strip()]
    for w in want:
        if w not in FIGURES:
            raise BadInput(f"--only: unknown figure {w!r}; choose from {', '.join(FIGURES)}")
    if not want:
        raise BadInput("--only names no figure")
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise BadInput(f"{outdir} exists and is not a directory")

    if sniff(results) is Kind.FLOW:
        if cuts or only != ",".join(FIGURES):
            raise BadInput(f"{results} is a flow file: --cut and --only apply to results stores only")
        try:
            from .figures_flow import plot_flow
        except ModuleNotFoundError as e:
            if e.name and e.name.endswith("figures_flow"):
                raise BadInput(f"{results} is a flow file, and this loopsweep has no flow plotter "
                               "(loopsweep.cli.figures_flow is missing)") from None
            raise
        from ..errors import FlowFileError

        _make_dir(out)
        try:
            paths = plot_flow(results, str(out), fmt)
        except FlowFileError as e:
            raise BadInput(str(e)) from None
        except OSError as e:
            raise BadInput(f"{results}: cannot write its figure in {out} ({e.strerror or e})") from None
        for p in paths:
            click.echo(p)
        return 0

    t0 = time.perf_counter()
    df, meta = _read_store(results)
    from . import figures as F

    try:
        pl = F.plane(df, meta)
        if len(df) == 0:
            raise BadInput(f"{results}: holds no branches yet (is the run still starting?)")
        idx = _cut_indices(pl, cuts)
    except F.FigureError as e:
        raise BadInput(f"{results}: {e}") from None
    if not meta.get("complete", False):
        click.echo(f"loopsweep: warning: {results} is not complete (a run in progress or interrupted); "
                   "drawing what it holds", err=True)
    _make_dir(out)
    stem = Path(results).name
    for suf in (".parquet", ".pq"):
        if stem.endswith(suf):
            stem = stem[: -len(suf)]
    makers = {"phase": lambda: F.phase_map(df, meta), "fractions": lambda: F.energy_fractions(df, meta),
              "census": lambda: F.branch_census(df, meta), "cuts": lambda: F.energy_cuts(df, meta, idx)}
    written = []
    for w in want:
        try:
            res = makers[w]()
        except F.FigureError as e:
            raise BadInput(f"{results}: {e}") from None
        path = out / f"{stem}-{FILE_NAMES[w]}.{fmt}"
        _save(F, res.fig, str(path), dpi)
        written.append(str(path))
        click.echo(str(path))
    nx, ny = pl.shape
    click.echo(f"loopsweep plot: {len(written)} figure(s) of {pl.x_axis} × {pl.y_axis} = {nx} × {ny} points, "
               f"{len(df)} branches, in {time.perf_counter() - t0:.1f} s", err=True)
    return 0


@cli.command()
@click.argument("source", metavar="RESULTS|STATE", type=click.Path(dir_okay=False))
@click.option("--at", "at", default=None, metavar="X=V,Y=V",
              help="the grid point of a results store, e.g. alpha=1024,C=0.43 (a value names the grid value "
                   "equal to it to the digits given and within 1 %)")
@click.option("--branch", "branch_n", type=int, default=None, metavar="N",
              help="only the branch(es) with N interfaces")
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False),
              help="figure file  [default: <stem>-show[-<point>].<format> in the current directory]")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="png", help="image format (without -o)")
@click.option("--dpi", type=int, default=200, help="resolution of png output")
def show(source, at, branch_n, output, fmt, dpi):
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
        raise BadInput(f"--dpi must be between 20 and 1200, got {dpi}")
    if not os.path.exists(source):
        raise BadInput(f"{source}: no such file")
    if output is not None:
        ext = Path(output).suffix.lower().lstrip(".")
        if ext not in FORMATS:
            raise BadInput(f"-o {output}: name a .png, .pdf or .svg file")
        d = os.path.dirname(os.path.abspath(output))
        if not os.path.isdir(d):
            raise BadInput(f"-o {output}: the folder {d} does not exist")
    stem = Path(source).stem
    if at is not None:
        states, title, tag = _states_from_store(source, at, branch_n)
    else:
        kind = sniff(source)
        if kind in (Kind.RESULTS, Kind.FLOW, Kind.PARQUET):
            if kind is Kind.RESULTS:
                raise BadInput(f"{source} is a results store: choose a grid point with --at X=V,Y=V")
            _read_store(source)  # names the problem (flow file, foreign Parquet, ...)
        states, title, tag = _states_from_file(source, branch_n)
    from . import figures as F

    try:
        res = F.show_states(states, title)
    except F.FigureError as e:
        raise BadInput(f"{source}: {e}") from None
    path = output or f"{stem}-show{tag}.{fmt}"
    if os.path.isdir(path):
        raise BadInput(f"{path} is a directory; name a file with -o")
    _save(F, res.fig, path, dpi)
    for st in states:
        p = st.parts
        click.echo(f"N={st.N:<2} E={p['E']:.6g}  E_bend={p['E_bend']:.4g}  E_well={p['E_well']:.4g}  "
                   f"E_interface={p['E_interface']:.4g}  E_metric={p['E_metric']:.4g}"
                   + (f"  ({st.note})" if st.note else ""))
    click.echo(path)
    return 0


def _keep_branch(states, branch_n, missing: str):
    """The states with N = branch_n (all if None); a one-line error naming what is present."""
    if branch_n is None:
        return states
    have = sorted({s.N for s in states})
    kept = [s for s in states if s.N == branch_n]
    if not kept:
        raise BadInput(f"--branch {branch_n}: {missing} (present: N = {', '.join(map(str, have))})")
    return kept


def _states_from_store(source: str, at: str, branch_n):
    df, meta = _read_store(source)
    from . import figures as F

    try:
        pl = F.plane(df, meta)
    except F.FigureError as e:
        raise BadInput(f"{source}: {e}") from None
    pairs = _parse_pairs(at, "--at")
    got = {}
    for name, val in pairs:
        if name in got:
            raise BadInput(f"--at names {name} twice")
        if name == pl.x_axis:
            got[name] = match_value(name, val, pl.xv)
        elif name == pl.y_axis:
            got[name] = match_value(name, val, pl.yv)
        elif name in pl.fixed and name not in ("convention", "closure"):
            try:
                ok = abs(float(val) - float(pl.fixed[name])) <= 1e-9 * max(1.0, abs(float(pl.fixed[name])))
            except ValueError:
                ok = False
            if not ok:
                raise BadInput(f"--at {name}={val}: {name} is fixed at {pl.fixed[name]:g} in {source}")
        else:
            raise BadInput(f"--at {name}=...: {name} is not an axis of {source} (its axes: {pl.x_axis}, {pl.y_axis})")
    for a in (pl.x_axis, pl.y_axis):
        if a not in got:
            raise BadInput(f"--at must give both axes of {source}: {pl.x_axis}=V,{pl.y_axis}=V (missing {a})")
    i, j = got[pl.x_axis], got[pl.y_axis]
    states = F.states_at(pl, i, j)
    where = f"{pl.x_axis}={pl.xv[i]:.6g}, {pl.y_axis}={pl.yv[j]:.6g}"
    if not states:
        raise BadInput(f"{source}: no branch was found at {where}")
    states = _keep_branch(states, branch_n, f"no N={branch_n} branch at {where}")
    title = "Branches at " + F.params_text(states[0].params) + f"   [{Path(source).name}]"
    tag = f"-{pl.x_axis}{pl.xv[i]:.4g}-{pl.y_axis}{pl.yv[j]:.4g}"
    return states, title, tag


def _states_from_file(source: str, branch_n):
    import numpy as np

    from ..sweep.io.statefile import StateFileError, read_states
    from . import figures as F

    try:
        raw = read_states(source)
    except StateFileError as e:
        raise BadInput(str(e)) from None
    from ..core import classify, energy_parts

    states, seeds = [], []
    for n, s in enumerate(raw):
        p, x, summ = s["params"], s["x"], s.get("summary") or {}
        where = (f"state {n}" + (f" (seed {s['seed']})" if s.get("seed") else "")
                 + f" at alpha={p.alpha:g}, C={p.C:g}")
        if not np.all(np.isfinite(x)):
            raise BadInput(f"{source}: {where} has non-finite coefficients ({int(np.sum(~np.isfinite(x)))} of "
                           f"{x.size}); it cannot be drawn")
        try:
            parts = {k: float(summ[k]) for k in ("E", "E_bend", "E_well", "E_interface", "E_metric") if k in summ}
        except (TypeError, ValueError):
            raise BadInput(f"{source}: {where} has a summary energy that is not a number") from None
        if len(parts) < 5:
            parts = {k: float(v) for k, v in energy_parts(x, p).items()}
        bad = [k for k, v in parts.items() if not math.isfinite(v)]
        if bad:
            raise BadInput(f"{source}: {where} has non-finite {', '.join(bad)}; it cannot be drawn")
        N = int(summ["N"]) if "N" in summ else int(classify(x, p)["N"])
        note = []
        if summ.get("status") not in (None, "converged"):
            note.append(str(summ["status"]))
        elif summ.get("stable") is False:
            note.append("saddle")
        if summ.get("self_intersect"):
            note.append("self-intersecting")
        dup = next((k for k, t in enumerate(states) if t.N == N and t.params == p
                    and abs(t.parts["E"] - parts["E"]) <= 1e-5 * max(1.0, abs(parts["E"]))), None)
        if dup is not None:  # the same branch again (σ-shift copy): count its seed only
            if s.get("seed"):
                seeds[dup].append(s["seed"])
            continue
        states.append(F.ShowState(p, x, N, parts, ", ".join(note)))
        seeds.append([s["seed"]] if s.get("seed") else [])
    for st, sd in zip(states, seeds):
        if sd:
            st.note = ", ".join(([st.note] if st.note else []) + [("seeds " if len(sd) > 1 else "seed ") + ", ".join(sd)])
    states = _keep_branch(states, branch_n, f"{source} has no N={branch_n} state")
    states.sort(key=lambda s: (s.N, s.parts["E"]))
    ps = {s.params for s in states}
    title = (("States at " + F.params_text(states[0].params)) if len(ps) == 1 else "States") + f"   [{Path(source).name}]"
    return states, title, ""
