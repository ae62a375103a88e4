"""What a path holds: one answer for every command that must tell loopsweep's files apart.

``sniff`` only recognises; it does not validate.  A results store, flow file or state file
of another format version is still that kind (the readers ``read_results``, ``read_flow``
and ``read_states`` name what is wrong with it).
"""

from __future__ import annotations

import enum
import json
from pathlib import Path

import pyarrow.parquet as pq

from .boundaries import META_KIND as BOUNDARIES_KIND
from .flowfile import FORMAT as FLOW_FORMAT
from .sidefile import DYNAMICS_KIND
from .statefile import FORMAT as STATE_FORMAT
from .store import FORMAT as RESULTS_FORMAT
from .store import META_KEY

PARQUET_MAGIC = b"PAR1"


class Kind(enum.Enum):
    """The kinds of path ``sniff`` tells apart."""

    MISSING = "missing"  # nothing there (or a dangling link)
    FOLDER = "folder"  # a folder that is not a journal
    JOURNAL = "journal"  # a results journal folder (X.journal beside X.journal.json, or holding _config.json)
    RESULTS = "results"  # a loopsweep results store (Parquet, metadata format loopsweep-results)
    FLOW = "flow"  # a loopsweep flow file (Parquet, metadata format loopsweep-flow)
    BOUNDARIES = "boundaries"  # a loopsweep boundaries file (Parquet, metadata kind boundaries)
    DYNAMICS = "dynamics"  # a loopsweep dynamics file (Parquet, metadata kind dynamics)
    STATE = "state"  # a loopsweep state file (JSON, format loopsweep-state)
    PARQUET = "parquet"  # any other file that starts as Parquet does (foreign, unreadable, other metadata)
    FILE = "file"  # any other file


def sniff(path: str | Path) -> Kind:
    """Tell what ``path`` holds, by its content (never by its name).

    Parameters
    ----------
    path : str or Path
        Any path.

    Returns
    -------
    Kind
        MISSING, FOLDER, JOURNAL, RESULTS, FLOW, BOUNDARIES, DYNAMICS, STATE, PARQUET or FILE.  Any version of a
        loopsweep format counts as that format; anything unreadable as PARQUET (if it starts
        with the Parquet magic bytes) or FILE.
    """
    path = Path(path)
    if not path.exists():
        return Kind.MISSING
    if path.is_dir():
        is_journal = Path(str(path) + ".json").is_file() or (path / "_config.json").is_file()
        return Kind.JOURNAL if is_journal else Kind.FOLDER
    try:
        with open(path, "rb") as f:
            magic = f.read(len(PARQUET_MAGIC))
    except OSError:
        return Kind.FILE
    if magic == PARQUET_MAGIC:
        meta = _parquet_meta(path)  # one read of the footer for both tests
        if meta.get("kind") == BOUNDARIES_KIND:
            return Kind.BOUNDARIES
        if meta.get("kind") == DYNAMICS_KIND:
            return Kind.DYNAMICS
        return {RESULTS_FORMAT: Kind.RESULTS, FLOW_FORMAT: Kind.FLOW}.get(_format(meta), Kind.PARQUET)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return Kind.FILE
    return Kind.STATE if isinstance(doc, dict) and doc.get("format") == STATE_FORMAT else Kind.FILE


def _format(meta: dict) -> str | None:
    """The metadata's ``format`` if it is a string (a loopsweep Parquet format name), else None."""
    fmt = meta.get("format")
    return fmt if isinstance(fmt, str) else None


def _parquet_meta(path: str | Path) -> dict:
    """A Parquet file's loopsweep metadata, or {} (unreadable, none, or not a JSON object)."""
    try:
        md = pq.read_schema(path).metadata or {}
        meta = json.loads(md[META_KEY])
    except Exception:  # noqa: BLE001 - unreadable or foreign metadata: not a file of ours
        return {}
    return meta if isinstance(meta, dict) else {}
