"""Shared click options: the model parameters with the paper's defaults."""

from __future__ import annotations

import click

PARAM_HELP = {
    "alpha": "mixing strength α",
    "beta": "stretching stiffness β",
    "eps": "interface width ε (> 0)",
    "kappa0": "spontaneous-curvature coupling κ0",
    "m": "turning number",
    "C": "total coverage C = (1/2π)∫c h dσ, in (0, 1)",
    "nmode": "Fourier modes per field (N_mode)",
    "nx": "quadrature points (≥ 2·nmode + 2)",
}
DEFAULTS = {"beta": 20.0, "eps": 0.05, "kappa0": 3.0, "m": 1, "nmode": 32, "nx": 128}


def model_options(required=("alpha", "C"), skip=()):
    """Decorator adding --alpha --beta --eps --kappa0 --m --C --nmode --nx --convention --no-closure."""

    def deco(f):
        opts = []
        for name in ("alpha", "beta", "eps", "kappa0", "m", "C", "nmode", "nx"):
            if name in skip:
                continue
            typ = int if name in ("m", "nmode", "nx") else float
            if name in required:
                opts.append(click.option(f"--{name}", name, type=typ, required=True, help=PARAM_HELP[name]))
            else:
                opts.append(click.option(f"--{name}", name, type=typ, default=DEFAULTS.get(name), help=PARAM_HELP[name]))
        if "convention" not in skip:
            opts.append(click.option("--convention", type=click.Choice(["equations", "table"]), default="equations",
                                     help="energy convention: 'equations' = the paper's formulas (½ on bending and "
                                          "stretching); 'table' = no ½, reproduces the paper's Table 1"))
        if "closure" not in skip:
            opts.append(click.option("--no-closure", "no_closure", is_flag=True,
                                     help="impose only turning number and mass (the paper's closure comparison)"))
        for o in reversed(opts):
            f = o(f)
        return f

    return deco


def make_params(**kw):
    """Params from CLI values; a ValueError becomes a one-line error with exit status 2."""
    from ..core.params import Params

    from .main import BadInput

    closure = not kw.pop("no_closure", False)
    try:
        return Params(closure=closure, **kw)
    except ValueError as e:
        raise BadInput(str(e)) from None
