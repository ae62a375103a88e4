"""Shared click options: the model parameters, their defaults read from ``Params`` itself.

Imported for every command's ``--help``: only click, the parameter table (``core.params``,
NumPy alone) and ``cli.helptext`` (the values of heavier modules, copied and tested).
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import fields

import click

from ..core.flow.settings import FlowSettings
from ..core.params import CONVENTIONS, PARAMETERS, Params
from ..errors import GridError, ParamError
from ..sweep.limits import (  # noqa: F401 - re-exported: the commands and tests read them here
    CPU_S_PER_POINT_NMODE32,
    MAX_GRID_POINTS,
    MAX_NMODE,
    check_grid_size,
    check_nmode,
    hessian_bytes,
)
from .helptext import DEFAULT_RTOL, LADDER, SWEEP_DEFAULTS  # noqa: F401 - SWEEP_DEFAULTS: for grid and solve

# every default is the dataclass's own: defined once, in core/ and sweep/ (SweepSettings' are
# copied in cli.helptext, checked against it by tests/test_cli_lazy.py)
PARAM_DEFAULTS = {f.name: f.default for f in fields(Params)}
FLOW_DEFAULTS = {f.name: f.default for f in fields(FlowSettings)}

PARAM_HELP = {q.name: q.text for q in PARAMETERS}  # the parameter table's words
POINT = ("alpha", "C")  # the parameter point is always named: no CLI default


class NModeType(click.ParamType):
    """``--nmode``: an integer, or ``auto`` (the smallest rung of ``core.auto.LADDER`` meeting --rtol)."""

    name = "INTEGER|auto"

    def convert(self, value, param, ctx):
        if isinstance(value, int) or value == "auto":
            return value
        try:
            return int(str(value).strip())
        except ValueError:
            if str(value).strip().lower() == "auto":
                return "auto"
            self.fail(f"{value!r} is neither an integer nor 'auto'", param, ctx)


NMODE_AUTO_HELP = (
    "Fourier modes per field (N_mode), or 'auto': the smallest of "
    + ", ".join(map(str, LADDER))
    + " whose E_error ≤ --rtol"
)
RTOL_HELP = f"with --nmode auto: the target relative energy error E_error  [default: {DEFAULT_RTOL:g}]"


def resolution_auto(kw: dict, default_auto: bool = True) -> float | None:
    """Pop ``rtol`` from CLI values and resolve ``nmode = "auto"`` (in place).

    Returns the rtol when N_mode is 'auto' (``kw['nmode']`` is then the ladder's first rung and
    ``kw['nx']`` None), None for a fixed N_mode.  An N_mode not given (None) is 'auto' when
    ``default_auto`` (issue 23: the resolution a scene needs, by default) and stays None
    otherwise (a start that carries its own, e.g. a state file).  --rtol with a fixed --nmode
    is refused rather than silently ignored; so is --nx with --nmode auto (every rung uses
    nx = 4·N_mode), given or by default.
    """
    rtol = kw.pop("rtol", None)
    if kw.get("nmode") is None and default_auto:
        if kw.get("nx") is not None:
            raise ParamError("--nx needs a fixed --nmode (the default, --nmode auto, uses nx = 4·N_mode on every rung)")
        kw["nmode"] = "auto"
    if kw.get("nmode") != "auto":
        if rtol is not None:
            raise ParamError("--rtol needs --nmode auto (a fixed --nmode has no error target)")
        return None
    if kw.get("nx") is not None:
        raise ParamError("--nx cannot be combined with --nmode auto (every rung uses nx = 4·N_mode)")
    rtol = DEFAULT_RTOL if rtol is None else rtol
    if not (rtol > 0 and math.isfinite(rtol)):
        raise ParamError(f"--rtol must be a positive number, got {rtol:g}")
    kw["nmode"] = LADDER[0]
    return float(rtol)


def model_options(required=POINT, skip=(), auto=False, auto_default="auto"):
    """Decorator adding one option per numeric row of the parameter table (--alpha --beta --eps
    --kappa0 --m --C --dbend --area --nmode --nx), then --convention and --no-closure (with
    ``auto``: --nmode also accepts 'auto', its default is 'auto' (``auto_default``: the help's
    words for it), --nx needs a fixed --nmode, and --rtol is added)."""

    def deco(f):
        opts = []
        for q in PARAMETERS:
            name = q.name
            if name in skip or q.kind in ("str", "bool"):
                continue
            typ = {"int": int, "real": float, "real?": float}[q.kind]
            hlp = PARAM_HELP[name]
            if auto and name == "nmode":
                typ, hlp = NModeType(), NMODE_AUTO_HELP + f"  [default: {auto_default}]"
            if auto and name == "nx":
                hlp = hlp + ", with a fixed --nmode"
            if name in required:
                opts.append(click.option(f"--{name}", name, type=typ, required=True, help=hlp))
            else:
                # --nmode auto is the default where it is offered (resolution_auto)
                default = None if name in POINT or (auto and name == "nmode") else PARAM_DEFAULTS[name]
                opts.append(click.option(f"--{name}", name, type=typ, default=default, help=hlp))
            if auto and name == "nmode":
                opts.append(click.option("--rtol", "rtol", type=float, default=None, help=RTOL_HELP))
        if "convention" not in skip:
            opts.append(
                click.option(
                    "--convention",
                    type=click.Choice(CONVENTIONS),
                    default=PARAM_DEFAULTS["convention"],
                    help="energy convention: 'equations' = the paper's formulas (½ on bending and "
                    "stretching); 'table' = no ½, reproduces the paper's Table 1",
                )
            )
        if "closure" not in skip:
            opts.append(
                click.option(
                    "--no-closure",
                    "no_closure",
                    is_flag=True,
                    help="impose only turning number and mass (the paper's closure comparison)",
                )
            )
        for o in reversed(opts):
            f = o(f)
        return f

    return deco


def make_params(**kw) -> Params:
    """Params from CLI values (a bad value raises ParamError: one line, exit status 2)."""
    closure = not kw.pop("no_closure", False)
    return Params(closure=closure, **kw)


allow_large_option = click.option(
    "--allow-large",
    is_flag=True,
    help=f"accept nmode above {MAX_NMODE}, more --jobs than cores (and, for grid, more than {MAX_GRID_POINTS:,} "
    "points)",
)


def executor_options(f):
    """-j/--jobs, --backend and --scheduler: where the solves run (``grid`` and ``boundaries``;
    ``sweep.executors.make_executor`` takes them)."""
    opts = [
        click.option("-j", "--jobs", type=int, default=2, show_default=True, help="worker processes"),
        click.option(
            "--backend",
            type=click.Choice(["loky", "dask"]),
            default="loky",
            show_default=True,
            help="where solves run: loky processes on this machine, or a dask cluster (see README)",
        ),
        click.option(
            "--scheduler",
            default=None,
            metavar="ADDRESS",
            help="dask scheduler to use, e.g. tcp://10.0.0.5:8786  "
            "[default: $DASK_SCHEDULER_ADDRESS, else a local cluster of --jobs workers]",
        ),
    ]
    for opt in reversed(opts):
        f = opt(f)

    @functools.wraps(f)
    def checked(*args, **kw):
        ctx = click.get_current_context(silent=True)
        chosen = ctx is None or ctx.get_parameter_source("jobs") is not click.core.ParameterSource.DEFAULT
        check_workers(kw.get("jobs") if chosen else None, kw.get("backend"), kw.get("scheduler"), kw.get("allow_large"))
        return f(*args, **kw)

    return checked


def cores_available() -> int:
    """The cores this process may run on (its CPU affinity; else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def check_workers(jobs, backend, scheduler, allow_large) -> None:
    """Refuse, before any work, an empty ``--scheduler`` and (without ``--allow-large``) more
    local workers than the cores available.

    More worker processes than cores do not run faster: they share the cores, and each
    holds its own copy of the compiled kernels and a solve's memory (``--jobs 1000`` spawned
    39 workers in 14 s before this check).  The cap is refused rather than silently lowered,
    so that the run does what its command line says.  Workers of a remote dask scheduler
    (``--scheduler`` or ``$DASK_SCHEDULER_ADDRESS``) are not this machine's: not capped.

    Parameters
    ----------
    jobs : int or None
        None: not chosen (the default, 2, is never refused).
    backend : str or None
    scheduler : str or None
    allow_large : bool or None
        None: the command has no ``--allow-large`` (the message then names none).

    Raises
    ------
    GridError
    """
    if scheduler is not None and not str(scheduler).strip():
        raise GridError(
            "--scheduler is empty: give a dask scheduler ADDRESS (e.g. tcp://10.0.0.5:8786), "
            "or leave --scheduler out for a local cluster"
        )
    remote = backend == "dask" and (scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS"))
    if isinstance(jobs, int) and not remote and not allow_large:
        cores = cores_available()
        if jobs > cores:
            how = "; pass --allow-large to start them anyway" if allow_large is not None else ""
            raise GridError(
                f"--jobs {jobs} is more than the {cores} core(s) this process may use: more workers "
                f"only share the cores, each with its own memory (use --jobs {cores}){how}"
            )
