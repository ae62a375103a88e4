"""`loopsweep solve` end to end: output, JSON contract, state files, bad input."""

import json
import subprocess
import sys

import pytest
from clirun import run

from loopsweep.core.energy import PARTS

JSON_KEYS = [
    "seed",
    "N",
    "morphology",
    "E",
    *PARTS,  # one key per energy term (core/terms.py)
    "stable",
    "min_eig",
    "kkt",
    "max_residual",
    "iterations",
    "wall_s",
    "status",
    "E_error",
    "nmode",
    "nx",
    "under_resolved",
    "tail_ratio",
    "escapes",
    "kkt_shift",
    "aliased",
    "marginal",
    "area_enclosed",
    "eig_scale",  # issue 23: the certificate's scale, its re-check at twice N_mode, the auto rungs
    "stable_at_refined",
    "refined_status",
    "refined_nmode",
    "refined_min_eig",
    "rungs",
]


def test_json_has_exactly_the_documented_keys(tmp_path):
    code, out, err = run(
        [
            "solve",
            "--alpha",
            "64",
            "--C",
            "0.5",
            "--nmode",
            "12",
            "--nx",
            "48",
            "--json",
            "--seed",
            "circle",
            "--seed",
            "peanut",
            "--save",
            str(tmp_path / "s.json"),
        ]
    )
    assert code == 0, err
    rows = json.loads(out)
    assert [r["seed"] for r in rows] == ["circle", "peanut"]
    for r in rows:
        assert list(r)[0] == "seed" and sorted(r) == sorted(JSON_KEYS)  # a JSON object's keys: a set
        assert r["status"] == "converged"
    assert rows[1]["N"] == 4 and rows[1]["stable"] is True
    # the state file reads back to the same energies
    from loopsweep.core import energy_parts
    from loopsweep.sweep.io.statefile import read_states

    states = read_states(str(tmp_path / "s.json"))
    assert len(states) == 2
    for st, r in zip(states, rows, strict=True):
        assert energy_parts(st["x"], st["params"])["E"] == pytest.approx(r["E"], rel=1e-12)


def test_table_output():
    code, out, _ = run(["solve", "--alpha", "1", "--C", "0.3", "--nmode", "8", "--nx", "32"])
    assert code == 0
    lines = out.strip().splitlines()
    assert lines[0].startswith("alpha=1 beta=20 eps=0.05 kappa0=3 m=1 C=0.3 nmode=8 nx=32 convention=equations")
    assert lines[1].split()[:4] == ["seed", "N", "morphology", "E"]
    assert [l.split()[0] for l in lines[2:]] == ["circle", "acorn", "peanut", "polygon"]


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--eps", "-1"], "eps must be > 0"),
        (["--C", "1.5"], "C must lie in (0, 1)"),
        (["--nmode", "2"], "nmode must be an integer >= 3"),
        (["--nmode", "32", "--nx", "40"], "nx must be an integer >= 2*nmode+2"),
        (["--seed", "blob"], "unknown seed 'blob'"),
        (["--solver", "magic"], "'magic' is not one of"),
        (["--tol", "0"], "--tol must be a positive number"),
    ],
)
def test_bad_input_one_line_exit_2(args, needle, tmp_path):
    base = ["solve", "--alpha", "64", "--C", "0.5"]
    if "--C" in args:
        base = ["solve", "--alpha", "64"]
    save = tmp_path / "never.json"
    code, out, err = run(base + args + ["--save", str(save)])
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err
    assert not save.exists()


def test_console_script_exit_status():
    """The installed console script (not just the function) returns 2 on bad input."""
    r = subprocess.run(
        [sys.executable, "-m", "loopsweep", "solve", "--alpha", "1", "--C", "2"], capture_output=True, text=True
    )
    assert r.returncode == 2
    assert r.stderr.strip() == "loopsweep: error: C must lie in (0, 1), got 2"


def test_save_never_clobbers(tmp_path):
    """--save checks its path before solving: a missing folder, an existing file without
    --force, or (even with --force) a file that is not a loopsweep state file → exit 2."""
    base = ["solve", "--alpha", "64", "--C", "0.5", "--nmode", "8", "--nx", "32", "--seed", "circle"]
    code, out, err = run(base + ["--save", str(tmp_path / "no" / "x.json")])
    assert code == 2 and "does not exist" in err and out == ""
    precious = tmp_path / "notes.json"
    precious.write_text("my notes")
    for extra in ([], ["--force"]):
        code, out, err = run(base + ["--save", str(precious)] + extra)
        assert code == 2 and out == "" and precious.read_text() == "my notes"
    good = tmp_path / "s.json"
    assert run(base + ["--save", str(good)])[0] == 0
    assert run(base + ["--save", str(good)])[0] == 2
    assert run(base + ["--save", str(good), "--force"])[0] == 0


def test_debug_shows_the_traceback_instead_of_one_line():
    code, out, err = run(["solve", "--alpha", "64", "--C", "1.5"])
    assert code == 2 and out == "" and err == "loopsweep: error: C must lie in (0, 1), got 1.5\n"
    code, out, err = run(["--debug", "solve", "--alpha", "64", "--C", "1.5"])
    assert code == 2 and out == ""
    assert err.startswith("Traceback (most recent call last):")
    assert err.rstrip().endswith("loopsweep.errors.ParamError: C must lie in (0, 1), got 1.5")
    # --debug is the group's option: after the command name it is the command's (unknown) option
    code, _, err = run(["solve", "--debug", "--alpha", "64", "--C", "0.5"])
    assert code == 2 and "No such option '--debug'" in err and "Traceback" not in err


def test_option_defaults_are_the_dataclass_defaults():
    """Each default is defined once, on Params / FlowSettings: the commands' click defaults
    (as shown by --help) are those fields' values, whatever they are."""
    from dataclasses import fields

    import click

    from loopsweep.cli.app import cli
    from loopsweep.core.flow import FlowSettings
    from loopsweep.core.params import Params

    P = {f.name: f.default for f in fields(Params)}
    F = {f.name: f.default for f in fields(FlowSettings)}
    ctx = click.Context(cli)  # the group loads a command's module when it is looked up
    for cmd in ("solve", "flow"):
        opts = {p.name: p.default for p in cli.get_command(ctx, cmd).params}
        for name in ("beta", "eps", "kappa0", "m", "nx", "convention"):
            assert opts[name] == P[name], (cmd, name)
        # N_mode is not a Params default there: none given means --nmode auto (issue 23)
        assert opts["nmode"] is None, cmd
    opts = {p.name: p.default for p in cli.get_command(ctx, "flow").params}
    for opt, field in (
        ("mobility", "M"),
        ("t_end", "t_end"),
        ("dt", "dt"),
        ("dt0", "dt0"),
        ("tol", "tol"),
        ("filter_P", "filter_P"),
        ("filter_vn", "filter_vn"),
        ("filter_order", "filter_order"),
        ("dealias", "dealias"),
        ("stat_tol", "stat_dE"),
        ("vel_tol", "stat_vel"),
        ("max_steps", "max_steps"),
        ("snapshots", "snapshots"),
    ):
        assert opts[opt] == F[field], opt


def test_deflate_finds_both_minima_of_the_decoupled_circle():
    # κ0 = 0: uniform and one-domain states are the only minima (tests/test_deflation.py)
    args = "solve --deflate --seed circle --alpha 64 --beta 80 --kappa0 0 --C 0.15 --nmode 16 --nx 64"
    code, out, err = run(args.split())
    assert code == 0, err
    assert "deflation: 2 distinct minimum(s)" in out
    assert "N=0" in out and "N=2" in out


def test_deflate_needs_newton():
    code, out, err = run("solve --deflate --solver slsqp --alpha 64 --C 0.4 --nmode 8 --nx 32".split())
    assert code == 2 and "--deflate needs --solver newton" in err


def test_a_solve_without_convention_says_which_one_it_used():
    """Without --convention the energy is the paper's equations', and stderr says so in one line
    after the results (the Table's numbers need --convention table); given explicitly, either
    one, no note."""
    args = ["solve", "--alpha", "64", "--C", "0.43", "--seed", "circle", "--nmode", "8"]
    code, out, err = run(args)
    notes = [line for line in err.splitlines() if "note: convention=" in line]
    assert code == 0 and len(notes) == 1
    assert "convention=equations" in notes[0] and "--convention table" in notes[0]
    assert "convention=equations" in out.splitlines()[0]  # the note names the convention solve used
    for convention in ("equations", "table"):
        code, out, err = run([*args, "--convention", convention])
        assert code == 0 and "note: convention=" not in err
        assert f"convention={convention}" in out.splitlines()[0]
    # a run whose every seed fails ends with its one line, without the note (as a refused input)
    code, _, err = run(
        ["solve", "--alpha", "64", "--C", "0.43", "--kappa0", "100", "--seed", "peanut", "--nmode", "16"]
    )
    assert code == 1 and err.strip().splitlines() == ["loopsweep solve: every seed failed (max_iter)"]
