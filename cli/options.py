"""Shared click options: the model parameters, their defaults read from ``Params`` itself."""

from __future__ import annotations

import math
from dataclasses import fields

import click

from ..core.auto import LADDER
from ..core.flow import FlowSettings
from ..core.params import CONVENTIONS, Params
from ..errors import ParamError
from ..sweep.grid import DEFAULT_RTOL, SweepSettings

# every default is the dataclass's own: defined once, in core/ and sweep/
PARAM_DEFAULTS = {f.name: f.default for f in fields(Params)}
FLOW_DEFAULTS = {f.name: f.default for f in fields(FlowSettings)}
SWEEP_DEFAULTS = {f.name: f.default for f in fields(SweepSettings)}

PARAM_HELP = {
    "alpha": "mixing strength α",
    "beta": "stretching stiffness β",
    "eps": "interface width ε (> 0)",
    "kappa0": "spontaneous-curvature coupling κ0",
    "m": "turning number",
    "C": "total coverage C = (1/2π)∫c h dσ, in (0, 1)",
    "nmode": "Fourier modes per field (N_mode)",
    "nx": "quadrature points (≥ 2·nmode + 2; default 4·nmode)",
}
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


def resolution_auto(kw: dict) -> float | None:
    """Pop ``rtol`` from CLI values and resolve ``nmode = "auto"`` (in place).

    Returns the rtol when N_mode is 'auto' (``kw['nmode']`` is then the ladder's first rung and
    ``kw['nx']`` None), None for a fixed N_mode.  --rtol without --nmode auto is refused rather
    than silently ignored; so is --nx with --nmode auto (every rung uses nx = 4·N_mode).
    """
    rtol = kw.pop("rtol", None)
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


def model_options(required=POINT, skip=(), auto=False):
    """Decorator adding --alpha --beta --eps --kappa0 --m --C --nmode --nx --convention --no-closure
    (with ``auto``: --nmode also accepts 'auto', and --rtol is added)."""

    def deco(f):
        opts = []
        for name in ("alpha", "beta", "eps", "kappa0", "m", "C", "nmode", "nx"):
            if name in skip:
                continue
            typ = int if name == "nx" else type(PARAM_DEFAULTS[name])  # nx's default None: 4·nmode
            hlp = PARAM_HELP[name]
            if auto and name == "nmode":
                typ, hlp = NModeType(), NMODE_AUTO_HELP
            if name in required:
                opts.append(click.option(f"--{name}", name, type=typ, required=True, help=hlp))
            else:
                default = None if name in POINT else PARAM_DEFAULTS[name]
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
