"""State files: solved states written by ``loopsweep solve --save`` and read back by
``loopsweep flow`` and ``loopsweep show``.

Format (JSON, UTF-8):

    {"format": "loopsweep-state", "version": 1, "loopsweep": "<version>",
     "states": [{"params": {<Params fields>}, "seed": "peanut",
                 "x": [3·(2·N_mode+1) Fourier coefficients: ĥ, κ̂, ĉ, each [a0, a1..aN, b1..bN]],
                 "summary": {N, morphology, E, E_bend, ..., stable, min_eig, status}}, ...]}

Written atomically (temporary file, fsync, then ``os.replace``).
"""

from __future__ import annotations

import json

import numpy as np

from ... import __version__
from ...core.params import Params
from ...errors import StateFileError
from .atomic import write_text

FORMAT = "loopsweep-state"
VERSION = 1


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
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise StateFileError(f"{path}: not a loopsweep state file ({type(e).__name__})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise StateFileError(f"{path}: not a loopsweep state file (format is {got!r})")
    if doc.get("version") != VERSION:
        raise StateFileError(f"{path}: state file version {doc.get('version')!r} is not supported (expected {VERSION})")
    out = []
    for i, s in enumerate(doc.get("states", [])):
        try:
            p = Params.from_dict(s["params"])
            x = np.asarray(s["x"], float)
        except (KeyError, TypeError, ValueError) as e:
            raise StateFileError(f"{path}: state {i} is malformed ({e})") from None
        if not np.all(np.isfinite(x)):
            raise StateFileError(f"{path}: state {i} has non-finite coefficients")
        if x.size != 3 * p.n_coef:
            raise StateFileError(
                f"{path}: state {i} has {x.size} coefficients, expected {3 * p.n_coef} for nmode={p.nmode}"
            )
        out.append({"params": p, "seed": s.get("seed", ""), "x": x, "summary": s.get("summary", {})})
    if not out:
        raise StateFileError(f"{path}: holds no states")
    return out


def _plain(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, (np.floating, np.integer, np.bool_)):
            v = v.item()
        out[k] = v
    return out
