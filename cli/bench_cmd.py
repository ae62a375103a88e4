"""``loopsweep bench``: speed against error, every solver × N_mode on a few scenes (sweep.bench)."""

from __future__ import annotations

import json
import math
import os

import click

from ..core.params import Params
from ..errors import OK, ParamError
from .app import cli
from .helptext import BENCH_NMODES, BENCH_SCENES, BENCH_SEEDS, SEED_NAMES, SOLVERS

# sweep.bench (the solvers) is imported when the command runs: `bench --help` loads no numerics


@cli.command()
@click.option(
    "--scene",
    "scenes",
    multiple=True,
    type=click.Choice(BENCH_SCENES),
    help="a built-in scene (repeatable)  [default: all, unless --alpha/--C name a scene of your own]",
)
@click.option("--alpha", type=float, default=None, help="your own scene: α (with --C)")
@click.option("--C", "C", type=float, default=None, help="your own scene: C (with --alpha)")
@click.option("--eps", type=float, default=None, help="your own scene: ε")
@click.option("--beta", type=float, default=None, help="your own scene: β")
@click.option("--kappa0", type=float, default=None, help="your own scene: κ0")
@click.option(
    "--convention", type=click.Choice(["equations", "table"]), default=None, help="your own scene's convention"
)
@click.option(
    "--nmode",
    "nmodes",
    type=int,
    multiple=True,
    help=f"N_mode (repeatable)  [default: {' '.join(map(str, BENCH_NMODES))}]",
)
@click.option(
    "--solver",
    "solvers",
    type=click.Choice(SOLVERS),
    multiple=True,
    help="solver (repeatable)  [default: all up to 64 modes, newton alone above]",
)
@click.option(
    "--seed",
    "seeds",
    type=click.Choice(SEED_NAMES),
    multiple=True,
    help=f"seed (repeatable)  [default: {' '.join(BENCH_SEEDS)}]",
)
@click.option(
    "--repeat", type=int, default=3, show_default=True, help="solves per row; the median wall time is reported"
)
@click.option(
    "--ref-nmode",
    type=int,
    default=None,
    help="the reference N_mode of the true error  [default: 2 × the largest --nmode]",
)
@click.option("--json", "as_json", is_flag=True, help="print the rows as a JSON object (rows, speedups, settings)")
def bench(scenes, alpha, C, eps, beta, kappa0, convention, nmodes, solvers, seeds, repeat, ref_nmode, as_json):
    """Speed against error: median wall time, iterations, KKT, E_error and the true error.

    The true error is |E − E_ref| / |E_ref| against a Newton solution at --ref-nmode on the same
    branch (the seed's solution at the largest N_mode, continued); '-' where a solve ended on
    another branch.  Times are per solve (minimisation, certificate, saddle escapes), one BLAS
    thread; on a loaded machine compare ratios, not absolute times.

    \b
    Examples:
      loopsweep bench                                   # the four scenes, 16 32 64 modes
      loopsweep bench --scene table --nmode 32 --solver newton --json
      loopsweep bench --alpha 256 --eps 0.03 --C 0.3 --nmode 48 --nmode 96
    """
    from ..sweep.bench import NMODES, SCENES, SEEDS, run_bench, speedups

    if repeat < 1:
        raise ParamError(f"--repeat must be >= 1, got {repeat}")
    picked = {name: Params(**SCENES[name]) for name in scenes}
    own = {
        k: v for k, v in (("eps", eps), ("beta", beta), ("kappa0", kappa0), ("convention", convention)) if v is not None
    }
    if alpha is not None or C is not None or own:
        if alpha is None or C is None:
            raise ParamError("a scene of your own needs both --alpha and --C")
        picked[
            f"alpha={alpha:g},C={C:g}"
            + "".join(f",{k}={v:g}" if isinstance(v, float) else f",{k}={v}" for k, v in own.items())
        ] = Params(alpha=alpha, C=C, **own)
    if not picked:
        picked = {name: Params(**kw) for name, kw in SCENES.items()}
    nm = tuple(nmodes) or NMODES
    for n in nm:
        Params(nmode=n)  # a bad N_mode fails before any work
    if ref_nmode is not None:
        Params(nmode=ref_nmode)
        if ref_nmode <= max(nm):
            raise ParamError(f"--ref-nmode {ref_nmode} must exceed the largest --nmode {max(nm)}")

    def progress(r):
        if not as_json:
            click.echo(
                f"  {r['scene']} {r['seed']} {r['solver']} nmode={r['nmode']}: {1e3 * r['wall_s']:.0f} ms", err=True
            )

    rows = run_bench(picked, nm, tuple(solvers) or None, tuple(seeds) or SEEDS, repeat, ref_nmode, progress=progress)
    sp = speedups(rows)
    if as_json:
        settings = {"nmodes": list(nm), "repeat": repeat, "scenes": {k: p.to_dict() for k, p in picked.items()}}
        settings["loadavg"] = list(os.getloadavg())
        click.echo(
            json.dumps(
                {"settings": settings, "rows": [_plain(r) for r in rows], "speedups": [_plain(r) for r in sp]}, indent=1
            )
        )
        return OK
    click.echo(_table(rows, repeat))
    click.echo("")
    click.echo("# median wall time over the acorn and peanut rows, and the ratio to newton")
    for r in sp:
        click.echo(
            f"{r['scene']:<10} nmode {r['nmode']:>3}  {r['solver']:<18} {1e3 * r['wall_s']:>9.1f} ms"
            f"  ×{r['vs_newton']:.2f}"
        )
    click.echo(f"# load average {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    return OK


def _plain(r: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()}


def _table(rows: list[dict], repeat: int) -> str:
    head = (
        f"{'scene':<10} {'seed':<7} {'solver':<18} {'nmode':>5} {'wall_ms':>9} {'iter':>5} {'kkt':>8} "
        f"{'N':>2} {'E':>13} {'E_error':>8} {'true_err':>8}  status"
    )
    out = [
        f"# median of {repeat}; true error against Newton at N_mode "
        f"{rows[0]['ref_nmode'] if rows else '-'} (same branch)"
    ]
    for part, keep in (
        ("acorn and peanut", lambda r: r["seed"] != "circle"),
        ("circle", lambda r: r["seed"] == "circle"),
    ):
        sel = [r for r in rows if keep(r)]
        if not sel:
            continue
        out += ["", f"## {part}", head]
        for r in sel:
            te = "-" if not math.isfinite(r["true_error"]) else f"{r['true_error']:.1e}"
            ee = "-" if not math.isfinite(r["E_error"]) else f"{r['E_error']:.1e}"
            out.append(
                f"{r['scene']:<10} {r['seed']:<7} {r['solver']:<18} {r['nmode']:>5} {1e3 * r['wall_s']:>9.1f} "
                f"{r['iterations']:>5} {r['kkt']:>8.1e} {r['N']:>2} {r['E']:>13.8g} {ee:>8} {te:>8}  {r['status']}"
                + ("" if r["stable"] or r["status"] != "converged" else " (saddle)")
            )
    return "\n".join(out)
