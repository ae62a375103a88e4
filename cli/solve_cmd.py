"""``loopsweep solve``: one parameter point from one or more seeds."""

from __future__ import annotations

import contextlib
import json
import math
import os

import click
from click.core import ParameterSource

from ..errors import DISK_FULL, FAILED, OK, OutputError, ParamError, StateFileError
from .app import cli
from .helptext import SEED_NAMES, SOLVER_HELP, SOLVERS
from .options import SWEEP_DEFAULTS, allow_large_option, check_nmode, make_params, model_options, resolution_auto

# The numerics are imported when the command runs (in _run and the helpers), not with the
# module: `loopsweep solve --help` loads click and the parameter table alone.

# a minimum whose smallest reduced-Hessian eigenvalue is below this gets a note: the threshold
# below which `grid`'s resolution check re-solves a branch at twice N_mode (README)
WEAK_EIG = SWEEP_DEFAULTS["verify_eig"]

# Up to this N_mode, a solve without deflation or --nmode auto runs the NumPy path: loading the
# compiled kernels costs ~0.5 s of CPU in a fresh process, more than they save on up to the four
# seeds (measured at N_mode 32: 0.02-0.3 s a seed either way, all four 0.43 s NumPy against 0.70 s
# compiled with the load).  The two paths agree to round-off (tests/test_kernels.py).
NUMPY_MAX_NMODE = 32

# said on stderr when --convention was not given (docs/numerics.md: E_table(α) = 2·E_equations(α/2))
CONVENTION_NOTE = (
    "loopsweep solve: note: convention=equations (the paper's equations); the paper's Table 1 uses "
    "--convention table, which puts the same shapes at twice the alpha — see docs/numerics.md"
)


def json_keys() -> tuple[str, ...]:
    """The keys of ``--json``'s objects: the seed, then the record's JSON fields (core.record)."""
    from ..core import record

    return ("seed", *record.names(record.JSON))


def __getattr__(name: str):
    """``JSON_KEYS`` (= ``json_keys()``), computed on first use: it needs core.record's numerics."""
    if name == "JSON_KEYS":
        return json_keys()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@cli.command()
@model_options(auto=True)
@click.option(
    "--seed", "seeds", multiple=True, default=("all",), help=f"start: {', '.join(SEED_NAMES)} or all (repeatable)"
)
@click.option("--solver", type=click.Choice(SOLVERS), default="newton", help=SOLVER_HELP)
@click.option("--tol", type=float, default=1e-8, help="stop at this KKT residual ‖∇E − Jᵀλ‖∞")
@click.option("--json", "as_json", is_flag=True, help="print a JSON array, one object per seed")
@click.option(
    "--save",
    type=click.Path(dir_okay=False),
    default=None,
    help="write the solved states (parameters + coefficients, JSON) to this file",
)
@click.option("--force", is_flag=True, help="with --save: replace an existing loopsweep state file")
@allow_large_option
@click.option(
    "--deflate",
    is_flag=True,
    help="from every seed, then from every minimum found (kicked off it along c-modes), solve with "
    "all the states found so far deflated, until no start is left (newton only)",
)
@click.pass_context
def solve(ctx, seeds, solver, tol, as_json, save, force, allow_large, deflate, **kw):
    """Minimise the energy at one parameter point from each seed.

    Every result is certified: 'minimum' means the reduced Hessian (constraint null space,
    σ-shift removed) is positive definite; a saddle is never reported as a minimum.

    \b
    Example (the paper's Table 1 point):
      loopsweep solve --alpha 1024 --C 0.43 --convention table --nmode 64 --nx 256
      loopsweep solve --alpha 1024 --eps 0.02 --C 0.24 --nmode auto --rtol 1e-6
    """
    rtol = resolution_auto(kw)  # None: a fixed N_mode
    p = make_params(**kw)
    check_nmode(p.nmode, allow_large)
    if not (tol > 0 and math.isfinite(tol)):
        raise ParamError(f"--tol must be a positive number, got {tol:g}")
    if save is not None:
        _check_save_path(save, force)
    from ..core.seeds import seed_names

    names = seed_names([part.strip() for s in seeds for part in s.split(",")])
    if deflate and solver != "newton":
        raise ParamError(f"--deflate needs --solver newton, not {solver}")
    if deflate and rtol is not None:
        # the deflated search runs at one fixed N_mode: the largest rung --nmode auto picks for
        # any of the seeds (the uniform circle is resolved at the first rung, the interfaces of
        # the others need more: the first seed's alone put the whole search at 16 modes)
        from ..core.auto import solve_auto

        rungs = {name: solve_auto(p, name, rtol, solve_kw={"solver": solver, "tol": tol}).nmode for name in names}
        n = max(rungs.values())
        p = p.with_(nmode=n, nx=4 * n)
        picked = ", ".join(f"{k} {v}" for k, v in rungs.items())
        click.echo(
            f"loopsweep solve: --deflate at nmode={n}, the largest rung --nmode auto (rtol {rtol:g}) picks for the "
            f"seeds ({picked})",
            err=True,
        )
        rtol = None
    note = ctx.get_parameter_source("convention") in (ParameterSource.DEFAULT, ParameterSource.DEFAULT_MAP)
    small = not deflate and rtol is None and p.nmode <= NUMPY_MAX_NMODE
    with _numpy_path() if small else contextlib.nullcontext():
        return _run(p, names, solver, tol, as_json, save, deflate, rtol, note)


@contextlib.contextmanager
def _numpy_path():
    """Inside the block, solve on the NumPy path (``core.kernels.ENABLED`` off), as before after."""
    from ..core import kernels

    saved = kernels.ENABLED
    kernels.ENABLED = False
    try:
        yield
    finally:
        kernels.ENABLED = saved


def _run(p, names, solver, tol, as_json, save, deflate, rtol, note=False) -> int:
    from ..core import record
    from ..core.solve import solve as core_solve

    rows, states = [], []
    if deflate:
        from ..core.multistart import deflated_search

        found = deflated_search(p, names, tol=tol)
        runs = [(f"{f.start}{_kick(f.kick)}/d{f.deflated}" + ("*" if f.new else ""), f.solution, None) for f in found]
    elif rtol is None:
        runs = [(name, core_solve(p, name, solver=solver, tol=tol), None) for name in names]
    else:  # the smallest rung of the ladder whose E_error ≤ rtol, each continued from the last
        from ..core.auto import solve_auto

        autos = [(name, solve_auto(p, name, rtol, solve_kw={"solver": solver, "tol": tol})) for name in names]
        runs = [(name, a.solution, a.status) for name, a in autos]
    for name, sol, auto_status in runs:
        row = {"seed": name, **sol.summary()}
        if auto_status is not None:
            row["status"] = auto_status
        rows.append(row)
        summary = {k: row[k] for k in record.names(record.STATE)}
        states.append({"params": sol.params.to_dict(), "seed": name, "x": sol.x, "summary": summary})
    if as_json:
        click.echo(json.dumps([{k: _j(r[k]) for k in json_keys()} for r in rows], indent=1))
    else:
        click.echo(_table(p, rows, solver, rtol))
        if deflate:
            new = [r for r in rows if r["seed"].endswith("*")]
            click.echo(
                f"deflation: {len(new)} distinct minimum(s) in {len(rows)} solves (start~kick/dK: kicked off "
                "the known state by c += ±0.05 cos kσ, K states deflated, * = new minimum): "
                + ", ".join(f"N={r['N']} E={r['E']:.6g}" for r in new)
            )
    for r in rows:
        # a failed solve's state means nothing; with --nmode auto E_error says it instead
        if r["under_resolved"] and r["status"] == "converged" and rtol is None:
            click.echo(
                f"loopsweep: warning: seed {r['seed']}: under-resolved at nmode={p.nmode} "
                f"(E_error {r['E_error']:.2g}, coefficient tail ratio {r['tail_ratio']:.2g}); "
                "rerun with a larger --nmode",
                err=True,
            )
    for r in rows:
        if r["stable"] and r["stable_at_refined"] is False:
            click.echo(
                f"loopsweep: warning: seed {r['seed']}: the N={r['N']} minimum at nmode={r['nmode']} is not one at "
                f"nmode={r['refined_nmode']} ({r['refined_status']}, min_eig {r['refined_min_eig']:.2g} there): "
                "its certificate is a discretisation artefact; rerun with a larger --nmode",
                err=True,
            )
        elif r["stable"] and r["stable_at_refined"] is None and r["min_eig"] < WEAK_EIG:
            click.echo(
                f"loopsweep: note: seed {r['seed']}: the N={r['N']} minimum is only weakly stable "
                f"(min_eig {r['min_eig']:.2g} < {WEAK_EIG:g}) and may be grid pinning; "
                f"check it at --nmode {2 * r['nmode']} --nx {2 * r['nx']}",
                err=True,
            )
        if r["status"] == "rtol_not_met":
            click.echo(
                f"loopsweep: warning: seed {r['seed']}: E_error {r['E_error']:.2g} > rtol {rtol:g} at the top "
                f"of the ladder (nmode={r['nmode']}); the result is a minimum, not resolved to rtol",
                err=True,
            )
    if save:
        from ..sweep.io.statefile import write_states  # (pyarrow, through the atomic writer): only to save

        try:
            write_states(save, states)
        except OSError as e:
            if e.errno in DISK_FULL:  # the run's environment, not the input: errors.py's status 1
                raise
            raise OutputError(
                f"--save: cannot write {save} ({e.strerror or e}); the results above were printed, no state was saved"
            ) from None
        click.echo(f"saved {len(states)} state(s) to {save}", err=True)
    if not any(r["status"] in ("converged", "rtol_not_met") for r in rows):
        click.echo(f"loopsweep solve: every seed failed ({', '.join(sorted({r['status'] for r in rows}))})", err=True)
        return FAILED
    if note:  # with the results only: a refused input or a run that failed prints its one line alone
        click.echo(CONVENTION_NOTE, err=True)
    return OK


def _check_save_path(path: str, force: bool) -> None:
    """Before any solving: the folder must exist, and an existing file is replaced only with
    --force and only if it is a loopsweep state file (never a store or a foreign file)."""
    if not path.strip():
        raise OutputError("--save needs a file name (got an empty one): nothing would be saved")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise OutputError(f"--save: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise OutputError(f"--save: folder {folder} is not writable")
    if os.path.isdir(path):
        raise OutputError(f"--save: {path} is a folder")
    if os.path.exists(path):
        from ..sweep.io.statefile import read_states

        if not force:
            raise OutputError(f"--save: {path} exists; use --force to replace it, or choose another name")
        try:
            read_states(path)
        except StateFileError:
            raise OutputError(
                f"--save: {path} exists and is not a loopsweep state file; refusing to replace it"
            ) from None


def _j(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _table(p, rows, solver, rtol=None) -> str:
    from ..core.energy import PARTS

    res = f"nmode={p.nmode} nx={p.nx}" if rtol is None else f"nmode=auto rtol={rtol:g} nx=4·nmode"
    head = f"{p.model_text()} {res} convention={p.convention} closure={'on' if p.closure else 'off'} solver={solver}"
    cols = [
        ("seed", "{:<8}"),
        ("N", "{:>2}"),
        ("morphology", "{:<10}"),
        ("E", "{:>11.5g}"),
        *((k, f"{{:>{max(10, len(k))}.4g}}") for k in PARTS),
        ("stability", "{:<9}"),
        ("min_eig", "{:>10.3g}"),
        ("kkt", "{:>9.2g}"),
        ("max_residual", "{:>12.2g}"),
        ("iter", "{:>4}"),
        ("esc", "{:>3}"),
        ("wall_ms", "{:>8.1f}"),
        ("status", "{}"),
    ]
    if rtol is not None:  # --nmode auto: the rung used and its error estimate, per seed
        cols[-1:-1] = [("nmode", "{:>5}"), ("E_error", "{:>8.2g}")]
    body = []
    for r in rows:
        vals = {
            **r,
            "stability": "minimum" if r["stable"] else "saddle" if r["status"] == "converged" else "-",
            "iter": r["iterations"],
            "esc": r["escapes"],
            "wall_ms": 1e3 * r["wall_s"],
        }
        flags = (" self-intersecting" if r["self_intersect"] else "") + (
            " under-resolved" if r["under_resolved"] else ""
        )
        flags += (" aliased" if r.get("aliased") else "") + (" marginal" if r.get("marginal") else "")
        if r.get("stable_at_refined") is False:  # a minimum here, not at the re-check's resolution
            flags += f" {r['refined_status']}-at-{r['refined_nmode']}"
        body.append([f.format(vals[c]) for c, f in cols[:-1]] + [vals["status"] + flags])
    table = [[c for c, _ in cols]] + body
    widths = [max(len(row[i]) for row in table) for i in range(len(cols))]
    out = [head]
    for row in table:
        cells = enumerate(zip(row, widths, strict=True))
        left = (0, 2, 8, len(cols) - 1)  # text columns
        out.append("  ".join(s.ljust(w) if i in left else s.rjust(w) for i, (s, w) in cells).rstrip())
    return "\n".join(out)


def _kick(kick: tuple[int, float] | None) -> str:
    """'~k+' / '~k-' for the kick c → c ± a cos kσ off a known state, '' for none."""
    return "" if kick is None else f"~{kick[0]}{'+' if kick[1] > 0 else '-'}"
