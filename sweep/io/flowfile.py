"""Flow files: the trajectory written by ``loopsweep flow`` and read by ``loopsweep plot``.

The flow file (Parquet) holds one row per accepted time step (t = 0 first):

    step, t, dt, order       step number, time, step size, BDF order used (1 or 2)
    E, E_bend, E_well, E_interface, E_metric    the energy and its four parts (minimiser's functions)
    dEdt                     ∇E·ẋ, the chain rule along the step's velocity
    dEdt_fd                  (E_n − E_{n−1})/dt
    dissipation              (∇E − Jᵀλ)ᵀ𝓜(∇E − Jᵀλ) ≥ 0   (dEdt = −dissipation without the P filter)
    N                        interface count
    res_turning, res_mass, res_closure   |constraint residuals| (closure: length of the pair)
    h_min, vel, rate         min h on a fine grid, RMS velocity (v_t, v_n, J), max |∂t field|
    newton, err              Newton iterations of the step, its local-error estimate / tol
    snapshot                 true on rows that carry the state:
    coef_h, coef_k, coef_c   its Fourier coefficients ([a0, a1..aN, b1..bN]), else null

and file metadata key ``loopsweep``: JSON {"format": "loopsweep-flow", "version": 1,
"params", "flow" (settings), "start", "events" [{t, step, N_from, N_to, kind}], "stop",
"stats", "final", "versions"}.

The file is written atomically (``sweep.io.atomic.write_table``); whether an existing file
may be replaced is the caller's decision (``loopsweep flow`` replaces only a flow file, and
only with --force; see ``sniff``).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ...core.energy import PARTS, energy_parts
from ...core.flow import SERIES
from ...errors import FlowFileError
from . import atomic  # looked up at call time: one shared writer for every file
from .store import versions

FORMAT = "loopsweep-flow"
VERSION = 1
META_KEY = b"loopsweep"


def write_flow(path: str, res, start_info: dict) -> dict:
    """Write a flow result as a Parquet flow file (atomically: temporary file, fsync, os.replace).

    Parameters
    ----------
    path : str
        The file to create or replace (the caller decides whether it may be replaced).
    res : core.flow.FlowResult
        The integrated flow: series, snapshots, events, stop reason, stats, final state.
    start_info : dict
        How the flow was started (seed, state file or results branch; perturbation),
        stored as metadata ``start``.

    Returns
    -------
    dict
        The metadata written under the file metadata key ``loopsweep``.
    """
    s = res.series
    n = s["t"].size
    nc = res.params.n_coef
    coefs = {c: [None] * n for c in ("coef_h", "coef_k", "coef_c")}
    snap = np.zeros(n, bool)
    for idx, _, x in res.snapshots:
        snap[idx] = True
        for j, c in enumerate(("coef_h", "coef_k", "coef_c")):
            coefs[c][idx] = [float(v) for v in x[j * nc : (j + 1) * nc]]
    cols = {}
    for k in SERIES:
        arr = np.asarray(s[k])
        if k in ("step", "order", "N", "newton"):
            cols[k] = pa.array(arr.astype(np.int64))
        else:
            cols[k] = pa.array(arr.astype(float))
    cols["snapshot"] = pa.array(snap)
    for c in ("coef_h", "coef_k", "coef_c"):
        cols[c] = pa.array(coefs[c], type=pa.list_(pa.float64()))
    table = pa.table(cols)
    e = energy_parts(res.x, res.params)
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "params": res.params.to_dict(),
        "flow": res.settings.to_dict(),
        "start": _plain(start_info),
        "events": _plain(res.events),
        "stop": res.stop,
        "stats": _plain(res.stats),
        "final": {"t": float(s["t"][-1]), "N": int(s["N"][-1]), "E": e["E"], **{k: e[k] for k in PARTS}},
        "versions": versions(),
    }
    table = table.replace_schema_metadata({META_KEY: json.dumps(meta).encode()})
    atomic.write_table(path, table)
    return meta


def read_flow(path: str):
    """The trajectory of a flow file.

    Parameters
    ----------
    path : str
        The flow file.

    Returns
    -------
    (pandas.DataFrame, dict)
        One row per accepted step (columns above), and the metadata.

    Raises
    ------
    FlowFileError
        Naming what is wrong: not Parquet, not a flow file, another format version.
    """
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowInvalid) as e:
        raise FlowFileError(f"{path}: not a Parquet file ({str(e).splitlines()[0][:80]})") from None
    raw = (table.schema.metadata or {}).get(META_KEY)
    try:
        meta = json.loads(raw) if raw else {}
    except json.JSONDecodeError:
        meta = {}
    if meta.get("format") != FORMAT:
        raise FlowFileError(f"{path}: not a loopsweep flow file (format {meta.get('format')!r})")
    if meta.get("version") != VERSION:
        raise FlowFileError(f"{path}: flow file version {meta.get('version')!r} is not supported (expected {VERSION})")
    return table.to_pandas(), meta


def _plain(o):
    """JSON-ready copy: numpy scalars to Python, non-finite floats to None (recursively)."""
    if isinstance(o, dict):
        return {k: _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o
