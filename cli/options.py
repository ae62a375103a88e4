"""Shared click options: the model parameters, their defaults read from ``Params`` itself."""

from __future__ import annotations

from dataclasses import fields

import click

from ..core.flow import FlowSettings
from ..core.params import CONVENTIONS, Params
from ..sweep.grid import SweepSettings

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


def model_options(required=POINT, skip=()):
    """Decorator adding --alpha --beta --eps --kappa0 --m --C --nmode --nx --convention --no-closure."""

    def deco(f):
        opts = []
        for name in ("alpha", "beta", "eps", "kappa0", "m", "C", "nmode", "nx"):
            if name in skip:
                continue
            typ = int if name == "nx" else type(PARAM_DEFAULTS[name])  # nx's default None: 4·nmode
            if name in required:
                opts.append(click.option(f"--{name}", name, type=typ, required=True, help=PARAM_HELP[name]))
            else:
                default = None if name in POINT else PARAM_DEFAULTS[name]
                opts.append(click.option(f"--{name}", name, type=typ, default=default, help=PARAM_HELP[name]))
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
