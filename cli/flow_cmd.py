"""``loopsweep flow``: gradient-flow dynamics from a seed, a saved state or a stored branch.

The flow file's format is documented in ``sweep/io/flowfile.py``; it is written atomically.
An existing -o file is refused (exit 2, before integrating) unless --force is given, and
even then only a flow file is replaced, never a results store or a foreign file.  The check
is repeated after integrating; if the file may not be written then, the flow goes to a
fresh file beside it (exit 1), so nothing computed is lost.
"""

from __future__ import annotations

import math
import os
import tempfile

import click
from click.core import ParameterSource

from ..core import flow as core_flow  # module-qualified: tests replace run_flow (the package loads it on use)
from ..core.flow.settings import FlowSettings
from ..core.params import PARAMETERS, Params, from_row
from ..errors import OK, GridValueError, OutputError, ParamError, RunError, StoreError
from .app import cli
from .helptext import PROFILES, SEED_HELP, SEED_NAMES, START_SEEDS
from .options import FLOW_DEFAULTS as FS
from .options import model_options, resolution_auto

# NumPy, the integrator, the solvers and the file readers are imported by the functions that
# use them, when the command runs: `loopsweep flow --help` loads no numerics

# the numeric parameters a row is matched on (--at) and read by (every numeric row of the table)
PARAM_NAMES = tuple(q.name for q in PARAMETERS if q.kind not in ("str", "bool"))


@cli.command()
@model_options(
    required=(), auto=True, auto_default="auto from a minimiser seed; 32 from --seed uniform; a stored state's own"
)
@click.option("--seed", "seed_name", default=None, help="start from a named seed: " + SEED_HELP)
@click.option(
    "--profile",
    type=click.Choice(PROFILES),
    default="sharp",
    help="c profile of the acorn/peanut/polygon seeds: sharp tanh domains, or solve's cosine seed",
)
@click.option(
    "--state",
    "state_file",
    default=None,
    type=click.Path(dir_okay=False),
    help="start from a state written by 'loopsweep solve --save' (parameters taken from it)",
)
@click.option("--index", "state_index", type=int, default=0, help="which state of --state (0-based)")
@click.option(
    "--from",
    "results_file",
    default=None,
    type=click.Path(dir_okay=False),
    help="start from a branch of a results file (with --at and --branch or --branch-index)",
)
@click.option(
    "--at",
    "at_spec",
    default=None,
    help="parameter point in --from, e.g. alpha=64,C=0.43 (as in `show`: a value names the stored value "
    "equal to it to the digits given and within 1 %)",
)
@click.option(
    "--branch",
    "branch_N",
    type=int,
    default=None,
    metavar="N",
    help="the lowest-energy branch with N interfaces at that point (as in `loopsweep show`)",
)
@click.option(
    "--branch-index",
    "branch",
    type=int,
    default=None,
    help="instead of --branch: the store's branch index at that point (0 = lowest energy)",
)
@click.option(
    "--perturb", type=float, default=0.0, help="std of a Gaussian added to every non-zero c mode (paper: 0.01)"
)
@click.option("--rng-seed", type=int, default=0, help="seed of that perturbation")
@click.option("--M", "mobility", type=float, default=FS["M"], help="mobility M of the coverage flux J = −M ∂s μ")
@click.option("--t-end", type=float, default=FS["t_end"], help="integrate to this time")
@click.option("--dt", type=float, default=FS["dt"], help="fixed time step (default: adaptive)")
@click.option("--dt0", type=float, default=FS["dt0"], help="first step of an adaptive run")
@click.option("--dt-max", type=float, default=None, help="largest adaptive step (default: none)")
@click.option("--tol", type=float, default=FS["tol"], help="local-error tolerance per step (on the grid fields)")
@click.option(
    "--filter-P",
    "filter_P",
    type=float,
    default=FS["filter_P"],
    help="strength s of the low-pass filter exp(−s(k/N)^q) on the stress P (0 = off; not variational)",
)
@click.option(
    "--filter-vn",
    type=float,
    default=FS["filter_vn"],
    help="strength of the same filter on v_n (0 = off; keeps dE/dt ≤ 0)",
)
@click.option("--filter-order", type=int, default=FS["filter_order"], help="order q of both filters")
@click.option(
    "--dealias", type=float, default=FS["dealias"], help="velocity grid = dealias × nx points (1.5 = the 3/2 rule)"
)
@click.option("--stat-tol", type=float, default=FS["stat_dE"], help="stationary when |dE/dt| ≤ stat-tol·max(1,|E|) ...")
@click.option("--vel-tol", type=float, default=FS["stat_vel"], help="... and the RMS velocity ≤ vel-tol")
@click.option("--max-steps", type=int, default=FS["max_steps"], help="stop after this many steps")
@click.option(
    "--snapshots", type=int, default=FS["snapshots"], help="log-spaced snapshot times (plus t=0, events and the end)"
)
@click.option(
    "--react",
    type=float,
    default=FS["react"],
    help="rate k of the reaction −k(c − C) in the c equation (0 = the gradient flow; > 0: no energy is "
    "decreased, stationary when max|dx/dt| ≤ vel-tol)",
)
@click.option("--no-energy-check", is_flag=True, help="do not reject steps that raise E")
@click.option(
    "-o",
    "--output",
    default="flow.parquet",
    type=click.Path(dir_okay=False),
    help="the flow file (Parquet); an existing file is refused unless --force",
)
@click.option(
    "--force",
    is_flag=True,
    help="replace an existing -o file; only ever a loopsweep flow file, never a results store or any other file",
)
@click.option("-q", "--quiet", is_flag=True, help="no progress lines on stderr")
@click.pass_context
def flow(
    ctx,
    seed_name,
    profile,
    state_file,
    state_index,
    results_file,
    at_spec,
    branch,
    branch_N,
    perturb,
    rng_seed,
    mobility,
    t_end,
    dt,
    dt0,
    dt_max,
    tol,
    filter_P,
    filter_vn,
    filter_order,
    dealias,
    stat_tol,
    vel_tol,
    max_steps,
    snapshots,
    react,
    no_energy_check,
    output,
    force,
    quiet,
    **kw,
):
    """Integrate the coupled h, κ, c gradient flow (paper eqs. evolution_gkc, vt_vn).

    The forces are those of the energy 'solve' minimises (same discretisation and
    convention), so the flow's fixed points are solve's minima.  Time stepping is adaptive
    variable-step BDF2 with all stiff terms implicit (see README).  Stops at --t-end or when
    stationary; changes of the interface count N are reported as merger/creation events.

    \b
    Examples (the paper's Fig. PDE_solution):
      loopsweep flow --alpha 64 --C 0.43 --seed acorn --perturb 0.01 --t-end 20 -o left.parquet
      loopsweep flow --alpha 256 --C 0.55 --seed uniform --perturb 0.001 --t-end 5 -o right.parquet
      loopsweep flow --state states.json --index 2 --t-end 1
      loopsweep flow --from results.parquet --at alpha=64,C=0.43 --branch 2

    An existing -o file is never replaced unless --force is given, and then only if it is
    a flow file itself: a results store or any other file is refused.
    """
    import numpy as np

    from ..core.state import resample
    from ..sweep.io.flowfile import write_flow
    from ..sweep.io.statefile import read_states

    for name, v in (
        ("--t-end", t_end),
        ("--dt", dt),
        ("--dt0", dt0),
        ("--dt-max", dt_max),
        ("--tol", tol),
        ("--M", mobility),
    ):
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise ParamError(f"{name} must be a positive number, got {v:g}")
    if not (perturb >= 0 and math.isfinite(perturb)):
        raise ParamError(f"--perturb must be >= 0, got {perturb:g}")
    sources = [s for s in (seed_name and "--seed", state_file and "--state", results_file and "--from") if s]
    if len(sources) != 1:
        raise ParamError(
            "give exactly one start: --seed NAME, --state FILE or --from RESULTS"
            + (f" (got {' and '.join(sources)})" if sources else "")
        )
    try:
        fs = FlowSettings(
            M=mobility,
            t_end=t_end,
            dt=dt,
            dt0=dt0,
            dt_max=math.inf if dt_max is None else dt_max,
            tol=tol,
            filter_P=filter_P,
            filter_vn=filter_vn,
            filter_order=filter_order,
            dealias=dealias,
            stat_dE=stat_tol,
            stat_vel=vel_tol,
            max_steps=max_steps,
            energy_check=not no_energy_check,
            snapshots=snapshots,
            react=react,
        )
    except ValueError as e:  # core/flow.py raises a plain ValueError here (not a ParamError)
        raise ParamError(f"flow setting: {e}") from None

    if kw.get("no_closure"):
        raise ParamError("--no-closure has no meaning for the flow: the kinematics of a closed curve keep it closed")
    # None: a fixed N_mode.  Not given: a minimiser seed's is --nmode auto (the rung its
    # minimum needs); a stored state's is its own; the uniform start (no minimum to resolve,
    # the paper's noisy start) keeps the fixed default, 32 (the paper's Nx = 128)
    rtol = resolution_auto(kw, default_auto=seed_name in SEED_NAMES)
    explicit = {k: v for k, v in kw.items() if _given(ctx, k) and not (rtol is not None and k in ("nmode", "rtol"))}
    start_info = {"perturb": perturb, "rng_seed": rng_seed}
    if seed_name:
        if seed_name not in START_SEEDS:  # before --nmode auto's solve from it
            raise ParamError(f"unknown seed {seed_name!r}; choose from {', '.join(START_SEEDS)}")
        if kw.get("alpha") is None or kw.get("C") is None:
            raise ParamError("--seed needs --alpha and --C")
        p = _params(None, kw)
        start = seed_name
        start_info.update(kind="seed", seed=seed_name, profile=profile)
    elif state_file:
        states = read_states(state_file)
        if not 0 <= state_index < len(states):
            raise ParamError(f"--index {state_index} out of range: {state_file} holds {len(states)} state(s)")
        st = states[state_index]
        p = _params(st["params"], explicit)
        start = np.asarray(st["x"], float)
        if p.nmode != st["params"].nmode:
            start = resample(start, st["params"].n_coef, p.nmode)
        start_info.update(kind="state", file=os.path.abspath(state_file), index=state_index, seed=st.get("seed", ""))
    else:
        if not at_spec:
            raise GridValueError("--from needs --at, e.g. --at alpha=64,C=0.43")
        if (branch is None) == (branch_N is None):
            raise GridValueError("--from needs exactly one of --branch (interface count) or --branch-index")
        row_params, start, info = _from_results(results_file, at_spec, branch, branch_N)
        p = _params(row_params, explicit)
        if p.nmode != row_params.nmode:
            start = resample(start, row_params.n_coef, p.nmode)
        start_info.update(kind="results", file=os.path.abspath(results_file), at=at_spec, **info)

    core_flow.check_params(p)  # a prescribed area: refused before any solve or start is built
    if rtol is not None:
        p, start = _auto_nmode(p, start, rtol, quiet)
    try:
        x0 = core_flow.start_state(p, start, perturb=perturb, rng_seed=rng_seed, profile=profile)
    except ValueError as e:  # core/flow.py raises a plain ValueError here (not a ParamError)
        raise ParamError(str(e)) from None
    check_output(output, force, probe=True)  # fail fast: before any integrating

    def progress(row):
        if not quiet and row["step"] % 200 == 0:
            click.echo(
                f"  step {row['step']:6d}  t={row['t']:.4g}  dt={row['dt']:.3g}  E={row['E']:.8g}  N={row['N']}",
                err=True,
            )

    res = core_flow.run_flow(p, x0, fs, callback=progress)
    # the output is checked again: the file may have appeared (or changed kind) during the run
    try:
        check_output(output, force)
        problem = None
    except OutputError as e:
        problem = str(e)
    if problem is None:
        try:
            meta = write_flow(output, res, start_info)
            click.echo(_summary(res, meta, output))
            return OK
        except OSError as e:
            problem = f"cannot write {output} ({e.strerror or e})"
    # nothing computed is lost: the flow goes to a fresh file, and the run reports the problem
    rescue, meta = _write_elsewhere(output, res, start_info)
    click.echo(_summary(res, meta, rescue))
    raise RunError(f"{problem}; the flow was saved to {rescue} instead")


# what an existing -o file is, by its sweep.io.sniff.Kind's name
_KIND_TEXT = {
    "RESULTS": "a loopsweep results store",
    "BOUNDARIES": "a loopsweep boundaries file",
    "DYNAMICS": "a loopsweep dynamics file",
    "PARQUET": "a Parquet file that is not a loopsweep flow file",
}


def check_output(output: str, force: bool, probe: bool = False) -> None:
    """OutputError unless ``output`` may be written: its folder exists (and, with ``probe``,
    takes a file), and an existing file there is replaced only with --force and only if it
    is a loopsweep flow file."""
    path = os.path.abspath(output)
    d = os.path.dirname(path)
    if not os.path.isdir(d):
        raise OutputError(f"-o {output}: the folder {d} does not exist")
    if os.path.isdir(path):
        raise OutputError(f"-o {output} is a directory; name a file, e.g. -o flow.parquet")
    if os.path.lexists(path):
        from ..sweep.io.sniff import Kind, sniff

        kind = sniff(path)
        if kind is not Kind.FLOW:
            what = _KIND_TEXT.get(kind.name, "not a loopsweep flow file")
            raise OutputError(f"-o {output} exists and is {what}; refusing to replace it (choose another -o)")
        if not force:
            raise OutputError(
                f"-o {output} exists (a loopsweep flow file); give --force to replace it, or choose another -o"
            )
    if probe:
        try:
            fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".parquet", dir=d)
            os.close(fd)
            os.unlink(tmp)
        except OSError as e:
            raise OutputError(f"-o {output}: cannot write in {d} ({e.strerror or e})") from None


def _write_elsewhere(output: str, res, start_info: dict):
    """Write the flow to a fresh file beside ``output`` (else in the temporary folder)."""
    from ..sweep.io.flowfile import write_flow

    stem = os.path.splitext(os.path.basename(output))[0] or "flow"
    for d in (os.path.dirname(os.path.abspath(output)), tempfile.gettempdir()):
        try:
            fd, path = tempfile.mkstemp(prefix=f"{stem}-", suffix=".parquet", dir=d)
            os.close(fd)
        except OSError:
            continue
        try:
            return path, write_flow(path, res, start_info)
        except OSError:
            try:
                os.unlink(path)
            except OSError:
                pass
    raise RunError(f"cannot write {output} nor a file beside it or in {tempfile.gettempdir()}; the flow is lost")


def _auto_nmode(p: Params, start, rtol: float, quiet: bool):
    """--nmode auto for a flow: the N_mode at which the minimum the start relaxes to (a solve
    from the unperturbed start, as `solve --nmode auto`) has E_error ≤ rtol.  The flow's fixed
    points are the solve's minima, so that is the resolution its end state needs; transients on
    the way (mergers, sharp fronts) are not checked."""
    import numpy as np

    from ..core.auto import solve_auto
    from ..core.state import resample

    q = p.with_(nmode=p.nmode, nx=None)
    a = solve_auto(q, start if isinstance(start, str) else np.asarray(start, float), rtol)
    if a.status not in ("converged", "rtol_not_met"):
        raise ParamError(
            f"--nmode auto: the solve from the start that chooses N_mode ended {a.status} at nmode={a.nmode}; "
            "give a fixed --nmode"
        )
    n = a.nmode
    if a.status == "rtol_not_met":
        click.echo(
            f"loopsweep flow: warning: E_error {a.E_error:.2g} > rtol {rtol:g} even at nmode={n} (the ladder's top)",
            err=True,
        )
    elif not quiet:
        click.echo(f"loopsweep flow: --nmode auto: nmode={n} (E_error {a.E_error:.2g} ≤ rtol {rtol:g})", err=True)
    if not isinstance(start, str):
        start = resample(np.asarray(start, float), p.n_coef, n)
    return p.with_(nmode=n, nx=4 * n), start


def _given(ctx, name: str) -> bool:
    src = ctx.get_parameter_source(name)
    return src is not None and src not in (ParameterSource.DEFAULT, ParameterSource.DEFAULT_MAP)


def _params(base, overrides: dict):
    """Params from a base (Params or None) with CLI values over it (ParamError on a bad value)."""
    d = base.to_dict() if base is not None else {}
    for k, v in overrides.items():
        if k == "no_closure":
            if v or base is None:
                d["closure"] = not v
        elif v is not None:
            d[k] = v
    return Params(**d)


def _from_results(path: str, spec: str, branch, N):
    """(Params, x, info) of one branch of a results file.  --at values name stored values to
    the digits given and within 1 % (as in `loopsweep show`: C=0.43 names 0.4297, C=0.5 does
    not name 0.4775);
    --branch-index picks the store's branch index (0 = lowest E at the point), --branch N the
    lowest-energy branch with N interfaces."""
    import numpy as np

    from ..sweep.io.store import read_results
    from ..sweep.lookup import rows_at

    df, _ = read_results(path)
    match = [k for k in PARAM_NAMES if k in df.columns]  # a store written before dbend/area lacks them
    sub = df[rows_at(df, spec, match)]  # the same matching as `loopsweep show --at`
    if sub.empty:
        raise GridValueError(f"{path}: no branch at {spec}")
    keys = match + ["convention", "closure"]
    points = sub[keys].drop_duplicates()
    if len(points) > 1:
        free = [k for k in keys if sub[k].nunique() > 1]
        raise GridValueError(f"{path}: {len(points)} parameter points match {spec}; add {', '.join(free)} to --at")
    if branch is not None:
        pick = sub[sub["branch"] == branch]
        if pick.empty:
            raise GridValueError(
                f"{path}: no branch index {branch} at {spec} (indices: {sorted(sub['branch'].tolist())})"
            )
    else:
        pick = sub[sub["N"] == N].sort_values("E")
        if pick.empty:
            raise GridValueError(
                f"{path}: no branch with N={N} at {spec} (N present: {sorted(set(sub['N'].tolist()))})"
            )
    row = pick.iloc[0]
    try:
        p = from_row(row)
    except ParamError as e:
        raise StoreError(f"{path}: bad parameters in the chosen row ({e})") from None
    x = np.concatenate([np.asarray(row[c], float) for c in ("coef_h", "coef_k", "coef_c")])
    if x.size != 3 * p.n_coef:
        raise StoreError(f"{path}: the chosen row has {x.size} coefficients, expected {3 * p.n_coef}")
    return p, x, {"branch": int(row["branch"]), "N": int(row["N"]), "E_stored": float(row["E"])}


def _summary(res, meta, output) -> str:
    from ..core.energy import PARTS

    p, s, st = res.params, res.series, res.stats
    lines = [
        f"{p.model_text()} nmode={p.nmode} nx={p.nx} convention={p.convention} "
        f"closure={'on' if p.closure else 'off'} M={res.settings.M:g}"
        + (f" react={res.settings.react:g} (no energy decreased)" if res.settings.react > 0 else ""),
        f"start: {_start_text(meta['start'])}",
        f"t: 0 -> {s['t'][-1]:.6g} ({res.stop}) in {st['steps']} steps "
        f"({st['rejected_error']} rejected by error, {st['rejected_energy']} by energy, "
        f"{st['rejected_newton']} by Newton), {st['wall_s']:.1f} s",
        f"E: {s['E'][0]:.10g} -> {s['E'][-1]:.10g}   N: {s['N'][0]} -> {s['N'][-1]}   "
        f"max energy rise {st['max_energy_rise']:.2g}",
        "final parts: "
        + " ".join(f"{k}={s[k][-1]:.6g}" for k in PARTS if k in s)
        + f"  dE/dt={s['dEdt'][-1]:.3g} vel={s['vel'][-1]:.3g}"
        + (f" max|dx/dt|={s['rate'][-1]:.3g}" if res.settings.react > 0 else ""),
        f"max residuals: turning {st['max_res_turning']:.2g}, mass {st['max_res_mass']:.2g}, "
        f"closure {st['max_res_closure']:.2g}",
    ]
    if res.events:
        lines.append(f"events ({len(res.events)}):")
        for e in res.events:
            lines.append(f"  t={e['t']:<12.6g} {e['kind']:<8} N {e['N_from']} -> {e['N_to']}")
    else:
        lines.append("events: none (N constant)")
    lines.append(f"wrote {output} ({s['t'].size} rows, {len(res.snapshots)} snapshots)")
    return "\n".join(lines)


def _start_text(si: dict) -> str:
    kind = si.get("kind")
    if kind == "seed":
        txt = f"seed {si['seed']}" + (f" ({si['profile']})" if si["seed"] in ("acorn", "peanut", "polygon") else "")
    elif kind == "state":
        txt = f"state {si['index']} of {si['file']}"
    else:
        txt = f"branch {si.get('branch')} (N={si.get('N')}) at {si.get('at')} of {si.get('file')}"
    if si.get("perturb"):
        txt += f", c modes perturbed (std {si['perturb']:g}, rng seed {si['rng_seed']})"
    return txt
