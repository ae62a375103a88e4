"""State files: solved states written by ``loopsweep solve --save`` and read back by
``loopsweep flow`` and ``loopsweep show``.

Format (JSON, UTF-8):

    {"format": "loopsweep-state", "version": 1, "loopsweep": "<version>",
     "states": [{"params": {<Params fields>}, "seed": "peanut",
                 "x": [3·(2·N_mode+1) Fourier coefficients: ĥ, κ̂, ĉ, each [a0, a1..aN, b1..bN]],
                 "summary": {the record's STATE fields (core.record): nmode, nx, N, morphology,
                             E and its parts, ..., stable, min_eig, status}}, ...]}

Written atomically (temporary file, fsync, then ``os.replace``).
"""

from __future__ import annotations

import json

import numpy as np

from ... import __version__
from ...core import record
from ...core.params import LARGE_NMODE, Params
from ...errors import StateFileError
from .atomic import write_text

FORMAT = "loopsweep-state"
VERSION = 1
# The largest |Fourier coefficient| a state file may hold.  Solved states have coefficients of
# order 1-100 (h ≈ 1, κ ≈ m plus O(κ0·N) modes, c in [0, 1]); 1e6 leaves four orders of margin
# and keeps every energy integral (squares and products of the fields) far from overflow.
MAX_COEF = 1e6
# a state's summary: the record's STATE fields (core.record), each checked by its kind; a key
# the record does not know (a later loopsweep's, or the seed an earlier one repeated there) is
# kept as it is, and one it lacks is simply absent
SUMMARY_FIELDS = record.fields(record.STATE)


def write_states(path: str, states: list[dict]) -> None:
    """Write solved states as a state file (atomically).

    Parameters
    ----------
    path : str
        The file to create or replace (the caller decides whether it may be replaced).
    states : list of dict
        ``{"params": dict, "seed": str, "x": array of 3·(2·N_mode+1) coefficients,
        "summary": dict}`` each.
    """
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "loopsweep": __version__,
        "states": [
            {
                "params": s["params"],
                "seed": s.get("seed", ""),
                "x": [float(v) for v in np.asarray(s["x"])],
                "summary": _plain(s.get("summary", {})),
            }
            for s in states
        ],
    }
    write_text(path, json.dumps(doc, indent=1))


def read_states(path: str) -> list[dict]:
    """The states of a state file.

    Parameters
    ----------
    path : str
        The state file.

    Returns
    -------
    list of dict
        ``{"params": Params, "seed": str, "x": ndarray, "summary": dict}`` each, at least one.

    Raises
    ------
    StateFileError
        Naming what is wrong: not JSON, another format or version, a malformed state.
    """
    try:
        with open(path) as f:
            doc = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        # RecursionError: JSON nested deeper than the parser's stack (no state file is)
        raise StateFileError(f"{path}: not a loopsweep state file ({type(e).__name__})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise StateFileError(f"{path}: not a loopsweep state file (format is {got!r})")
    if doc.get("version") != VERSION:
        raise StateFileError(f"{path}: state file version {doc.get('version')!r} is not supported (expected {VERSION})")
    states = doc.get("states", [])
    if not isinstance(states, list):
        raise StateFileError(f"{path}: 'states' must be a list of states, got {_kind(states)}")
    out = []
    for i, s in enumerate(states):
        if not isinstance(s, dict):
            raise StateFileError(f"{path}: state {i} must be an object, got {_kind(s)}")
        try:
            p = Params.from_dict(s["params"])
            x = np.asarray(s["x"], float)
        except (KeyError, TypeError, ValueError) as e:
            raise StateFileError(f"{path}: state {i} is malformed ({e})") from None
        if p.nmode > LARGE_NMODE:  # the CLI's cap, before any operator of that size is built
            raise StateFileError(f"{path}: state {i} has nmode = {p.nmode}, above {LARGE_NMODE}")
        if x.ndim != 1:
            raise StateFileError(f"{path}: state {i}: 'x' must be a flat list of numbers")
        if not np.all(np.isfinite(x)):
            raise StateFileError(f"{path}: state {i} has non-finite coefficients")
        big = float(np.max(np.abs(x), initial=0.0))
        if big > MAX_COEF:
            raise StateFileError(
                f"{path}: state {i} has a coefficient of magnitude {big:.3g}, above {MAX_COEF:g}; "
                "not a state loopsweep could have solved"
            )
        if x.size != 3 * p.n_coef:
            raise StateFileError(
                f"{path}: state {i} has {x.size} coefficients, expected {3 * p.n_coef} for nmode={p.nmode}"
            )
        seed = s.get("seed", "")
        if not isinstance(seed, str):
            raise StateFileError(f"{path}: state {i}: 'seed' must be a string, got {_kind(seed)}")
        summary = s.get("summary", {})
        if summary is None:
            summary = {}
        _check_summary(path, i, summary)
        out.append({"params": p, "seed": seed, "x": x, "summary": summary})
    if not out:
        raise StateFileError(f"{path}: holds no states")
    return out


def _kind(v) -> str:
    return "null" if v is None else f"{type(v).__name__} {json.dumps(v)[:40]}"


def _check_summary(path: str, i: int, summary) -> None:
    """A state's summary: an object whose record fields (``SUMMARY_FIELDS``) hold values of
    their kinds (a null allowed)."""
    if not isinstance(summary, dict):
        raise StateFileError(f"{path}: state {i}: 'summary' must be an object, got {_kind(summary)}")
    for f in SUMMARY_FIELDS:
        v = summary.get(f.name)
        what = record.check_value(f, v)
        if what is not None:
            raise StateFileError(f"{path}: state {i}: summary {f.name} must be {what}, got {_kind(v)}")


def _plain(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, (np.floating, np.integer, np.bool_)):
            v = v.item()
        out[k] = v
    return out
