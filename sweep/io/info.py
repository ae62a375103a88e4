"""What a results store holds, as plain data (``loopsweep info``), and the built-in grids
(``loopsweep grids``).

Everything is read through ``sweep.io.store``'s readers (``read_results`` for the branch
table and its provenance, ``Store.load_attempts`` for the journal) and ``sweep.grid``'s
grid-file reader; nothing is written, and no lock is taken.
"""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq

from ...core.params import Params
from ..grid import builtin_grids, paper_default, read_grid_file
from ..tasks import DUPLICATE
from .store import BRANCH_SCHEMA, Store, read_results


def _axis(name: str, values: list) -> dict:
    vals = [float(v) for v in values]
    return {"name": name, "count": len(vals), "min": min(vals), "max": max(vals), "values": vals}


def _counts(series) -> dict:
    """Value → count, keys sorted, for a column (nulls and '' left out)."""
    s = series[series.notna()]
    s = s[s.astype(str) != ""]
    return {
        (int(k) if isinstance(k, (int, float)) and float(k).is_integer() else k): int(v)
        for k, v in sorted(Counter(s.tolist()).items())
    }


def store_info(path: str | Path) -> dict:
    """A summary of one results store: configuration, progress, census, journal, provenance.

    Parameters
    ----------
    path : str or Path
        The results file (its journal is ``path.journal/``, read if present).

    Returns
    -------
    dict
        JSON-serialisable: ``path, grid_name, config_hash, axes`` (two dicts: name, count,
        min, max, values), ``points, fixed, sweep, complete, passes, solves_per_pass,
        branches, points_with_branches, branches_by_N, ground_states_by_N, branches_by_method
        (seed / neighbour / deflation → count), verify``
        (verify_status → count over the branches checked), ``journal`` (None if absent, else
        ``attempts, minima, saddles, failures, failures_by_status``), ``format_version``,
        ``columns_missing`` (the record's columns the file lacks: they read as nulls),
        ``columns_extra`` (its columns the record does not know: kept), ``versions, started,
        finished``.

    Raises
    ------
    StoreError
        The file is missing, not a loopsweep results file, or corrupt; the journal is corrupt.
    """
    df, meta = read_results(path)
    written = set(pq.read_schema(path).names)
    cfg = meta.get("config") or {}
    xa, ya = cfg.get("x_axis", meta.get("x_axis")), cfg.get("y_axis", meta.get("y_axis"))
    xv, yv = cfg.get("x_values", meta.get("x_values", [])), cfg.get("y_values", meta.get("y_values", []))
    store = Store(path)
    journal = None
    if store.journal.is_dir():
        attempts = store.load_attempts()
        rows = pd.DataFrame.from_records(list(attempts.values()), columns=["status", "stable", "found_by"])
        conv = rows["status"] == "converged"
        dup = rows["status"] == DUPLICATE  # stopped early in a known branch's basin: not a failure
        # a resolution-check re-solve stopped once it had moved (core.solve.moved_floor): its
        # outcome is the branch's verify_status, neither a duplicate warm start nor a failure
        moved = dup & (rows["found_by"] == "verify")
        dup = dup & ~moved
        journal = {
            "attempts": len(rows),
            "minima": int((conv & rows["stable"].fillna(False).astype(bool)).sum()),
            "saddles": int((conv & ~rows["stable"].fillna(False).astype(bool)).sum()),
            "duplicates": int(dup.sum()),
            "rechecks_moved": int(moved.sum()),
            "failures": int((~conv & ~dup & ~moved).sum()),
            "failures_by_status": _counts(rows.loc[~conv & ~dup & ~moved, "status"]),
        }
    return {
        "path": str(path),
        "grid_name": meta.get("grid_name") or "",
        "config_hash": meta.get("config_hash", ""),
        "axes": [_axis(xa, xv), _axis(ya, yv)],
        "points": len(xv) * len(yv),
        "fixed": cfg.get("fixed", {}),
        "sweep": cfg.get("sweep", {}),
        "complete": bool(meta.get("complete")),
        "passes": int(meta.get("passes", 0)),
        "solves_per_pass": [int(n) for n in meta.get("solves_per_pass", [])],
        "branches": len(df),
        "points_with_branches": int(df.groupby(["i", "j"]).ngroups) if len(df) else 0,
        "branches_by_N": _counts(df["N"]),
        "ground_states_by_N": _counts(df.loc[df["is_ground_state"].astype(bool), "N"]),
        "branches_by_method": _methods(df),
        "verify": _counts(df["verify_status"]),
        "journal": journal,
        "format_version": meta.get("version"),
        # the record's columns this file was written without (read as nulls), and its columns
        # the record does not know (kept)
        "columns_missing": [c for c in BRANCH_SCHEMA.names if c not in written],
        "columns_extra": [c for c in df.columns if c not in BRANCH_SCHEMA.names],
        "versions": meta.get("versions", {}),
        "started": meta.get("started", ""),
        "finished": meta.get("finished", ""),
    }


def _methods(df: pd.DataFrame) -> dict:
    """Branches by the method that found them first: seed, neighbour or deflation (the
    ``found_by`` column without its ``:seed-name`` tail), in that order, then any other."""
    if not len(df) or "found_by" not in df:
        return {}
    c = _counts(df["found_by"].fillna("unknown").astype(str).str.split(":").str[0])
    order = [m for m in ("seed", "neighbour", "deflation") if m in c] + sorted(
        set(c) - {"seed", "neighbour", "deflation"}
    )
    return {m: c[m] for m in order}


def grid_description(path: str | Path, width: int = 72) -> str:
    """The first clause of a grid file's leading comment (up to its first ':' or the end of
    its first sentence), shortened to ``width`` characters; the file's name if it has none.

    Parameters
    ----------
    path : str or Path
        A grid file.
    width : int
        The longest description returned.

    Returns
    -------
    str
    """
    lines = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    text = " ".join(lines).strip()
    if not text:
        return Path(path).stem
    text = re.split(r":\s|\.\s{2}|\.$", text, maxsplit=1)[0].strip()
    return text if len(text) <= width else text[: width - 1].rstrip() + "…"


def builtin_grid_infos() -> list[dict]:
    """One summary per built-in grid (``grids/*.toml``), by name.

    Returns
    -------
    list of dict
        ``name, x, y, x_count, y_count, size, convention, nmode, nx, description, path``;
        a setting the file leaves out is the model default (``core.params.Params``).
    """
    default = Params()
    out = []
    for name, path in builtin_grids().items():
        spec = read_grid_file(path)
        x, y = spec["x"], spec["y"]
        nx_, ny_ = len(spec["axes"].get(x) or paper_default(x)), len(spec["axes"].get(y) or paper_default(y))
        p = spec["params"]
        out.append(
            {
                "name": name,
                "x": x,
                "y": y,
                "x_count": nx_,
                "y_count": ny_,
                "size": nx_ * ny_,
                "convention": p.get("convention", default.convention),
                "nmode": int(p.get("nmode", default.nmode)),
                "nx": int(p.get("nx", default.nx)),
                "description": grid_description(path),
                "path": str(path),
            }
        )
    return out
