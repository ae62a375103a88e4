"""``loopsweep info``: what a results store holds, in a few lines (or JSON)."""

from __future__ import annotations

import json

import click

from ..errors import OK
from .app import cli


@cli.command()
@click.argument("store", metavar="STORE", type=click.Path(dir_okay=True))
@click.option("--json", "as_json", is_flag=True, help="the same as one JSON object")
def info(store, as_json):
    """What the results store STORE holds: its configuration, how far the run got, the
    branches by N, failures by status, the resolution check, versions and times.  Of a
    dynamics file (`loopsweep dynamics -o`): its plane, starts and settings, the flows by
    outcome (stationary, matched to the census, not stationary) and whether it is certified.

    \b
    Examples:
      loopsweep info demo.parquet
      loopsweep info demo.parquet --json | jq .branches_by_N
      loopsweep info aCdyn.parquet
    """
    from ..sweep.io.sniff import Kind, sniff  # pyarrow: when the command runs

    if sniff(store) is Kind.DYNAMICS:
        from ..sweep.dynamics import dynamics_info

        d = dynamics_info(store)
        lines = format_dynamics_info(d)
    else:
        from ..sweep.io.info import store_info  # pandas and pyarrow: when the command runs

        d = store_info(store)
        lines = format_info(d)
    click.echo(json.dumps(d, indent=1, sort_keys=True) if as_json else "\n".join(lines))
    return OK


def _g(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _by(d: dict, prefix: str = "", sep: str = ": ") -> str:
    return ", ".join(f"{prefix}{k}{sep}{v}" for k, v in d.items()) or "none"


def format_info(d: dict) -> list[str]:
    """The text of ``loopsweep info`` from ``store_info``'s dict, one line per topic."""
    (xa, ya), fixed, sw = d["axes"], dict(d["fixed"]), d["sweep"]
    conv, nmode, nx = fixed.pop("convention", "?"), fixed.pop("nmode", "?"), fixed.pop("nx", "?")
    spp = d["solves_per_pass"]
    j = d["journal"]
    lines = [
        f"{d['path']}: loopsweep results"
        + (f" of grid {d['grid_name']!r}" if d["grid_name"] else "")
        + f", configuration {d['config_hash']}",
        f"plane: {xa['name']} × {ya['name']} = {xa['count']} × {ya['count']} = {d['points']} points; "
        f"{xa['name']} {_g(xa['min'])} … {_g(xa['max'])}, {ya['name']} {_g(ya['min'])} … {_g(ya['max'])}",
        "fixed: "
        + " ".join(f"{k}={_g(v)}" for k, v in sorted(fixed.items()))
        + f"; convention {conv}, nmode {nmode}, nx {nx}",
        "sweep: " + ", ".join(f"{k} {','.join(v) if isinstance(v, list) else _g(v)}" for k, v in sorted(sw.items())),
        ("complete" if d["complete"] else "NOT complete")
        + f": {d['passes']} pass(es), solves per pass {', '.join(map(str, spp)) or 'none'} ({sum(spp)} in all)"
        + (f", {j['attempts']} attempts journaled" if j else ", journal not present"),
        f"branches: {d['branches']} at {d['points_with_branches']} of {d['points']} points; "
        f"by N: {_by(d['branches_by_N'], 'N=')}; ground states by N: {_by(d['ground_states_by_N'], 'N=')}",
        "found by: " + _by(d.get("branches_by_method", {}), sep=" "),
        (
            f"attempts: {j['minima']} minima, {j['saddles']} saddles, "
            + (f"{j['duplicates']} stopped early as duplicates, " if j.get("duplicates") else "")
            + f"failures: {j['failures']}"
            + (f" ({_by(j['failures_by_status'], sep=' ')})" if j["failures_by_status"] else "")
            if j
            else "attempts: unknown (no journal beside the file)"
        ),
        "resolution check (fragile certificates re-checked at 2× N_mode): "
        + (_by(d["verify"], sep=" ") if d["verify"] else "none needed"),
        "versions: "
        + ", ".join(f"{k} {v}" for k, v in sorted(d["versions"].items()))
        + f"; started {d['started'] or '?'}, finished {d['finished'] or '?'}",
    ]
    return lines


def format_dynamics_info(d: dict) -> list[str]:
    """The text of ``loopsweep info`` on a dynamics file, from ``dynamics_info``'s dict."""
    (xa, ya), fixed, st = d["axes"], dict(d["fixed"]), d["settings"]
    conv, nmode, nx = fixed.pop("convention", "?"), fixed.pop("nmode", "?"), fixed.pop("nx", "?")
    if d["certified"]:
        cert = "certified: endpoints polished by Newton, certified by the reduced Hessian, matched against census " + (
            f"{d['census_file']} (configuration {d['census_hash']})" if d["census_file"] else "none"
        )
    else:
        cert = f"NOT certified: reaction k = {_g(d['react'])}, no energy is minimised, no census match claimed"
    return [
        f"{d['path']}: loopsweep dynamics file (gradient-flow endpoints, one row per point and start)",
        f"plane: {xa['name']} × {ya['name']} = {xa['count']} × {ya['count']} = {d['points']} points; "
        f"{xa['name']} {_g(xa['min'])} … {_g(xa['max'])}, {ya['name']} {_g(ya['min'])} … {_g(ya['max'])}",
        "fixed: "
        + " ".join(f"{k}={_g(v)}" for k, v in sorted(fixed.items()))
        + f"; convention {conv}, nmode {nmode}, nx {nx}",
        f"starts: {d['starts']} ({d['starts_per_point']} per point)",
        "settings: " + ", ".join(f"{k} {_g(v)}" for k, v in sorted(st.items())),
        f"flows: {d['flows']}: {d['stationary']} stationary, {d['not_stationary']} not stationary; "
        f"{d['matched']} matched a census branch ({d['ground']} of them the point's ground state)",
        f"by status: {_by(d['by_status'], sep=' ')}; end states by N: {_by(d['N_end'], 'N=')}",
        cert,
        "versions: "
        + ", ".join(f"{k} {v}" for k, v in sorted(d["versions"].items()))
        + ("" if d["journal"] else "; journal not present"),
    ]
