"""The journaled output: the lock, the journal of atomic Parquet parts, the configuration record.

Both journaled runs — the sweep (``sweep.io.store.Store``: ``OUT`` a results store) and the
boundary location (``sweep.boundaries``: ``OUT`` a boundaries file) — keep beside ``OUT``

    OUT.lock           an advisory flock held while a run writes (``Lock``); the file stays,
                       holding "pid P since T" while held and nothing after
    OUT.journal/       every finished batch of tasks as one Parquet part, written atomically
                       (``Parts``); rows carry their ``task_key``, the content hash of what the
                       task computes, so a rerun replays what is journaled and runs the rest
    OUT.journal.json   the run's configuration and its hash (``read_record``/``write_record``),
                       written atomically before the journal folder is made

and refuse the same paths the same way (``check_paths``).  ``held`` opens one for a run in
the one order that a kill at any instant cannot break: lock, remove the temporaries a kill
left, write the record, create the journal, load it, and only then write the pid.  A part is named
``part-[TAG]SEQ-PID.parquet`` (TAG e.g. ``p003-``, the sweep's pass); ``Parts.compact`` merges
a tag's parts into ``part-[TAG]all.parquet`` crash-safely.  A task key found in two parts (a
compaction a kill interrupted) counts once, with the rows of the first part that holds it.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import hashlib
import json
import os
import re
import stat
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc

from ...errors import StoreError
from .atomic import clean_temporaries, write_table, write_text

KEY = "task_key"  # the column every journal row carries
_PART = re.compile(r"part-(?:(p\d+)-)?(\d+|all)(?:-\d+)?\.parquet\Z")


def now() -> str:
    """The current UTC time, ISO 8601 to the second.

    Returns
    -------
    str
    """
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def is_part(name: str) -> bool:
    """Whether a file name is a journal part's (``part-*.parquet``).

    Parameters
    ----------
    name : str

    Returns
    -------
    bool
    """
    return name.startswith("part-") and name.endswith(".parquet")


def lock_path(out: str | Path) -> Path:
    """``OUT.lock``.

    Parameters
    ----------
    out : str or Path

    Returns
    -------
    Path
    """
    return Path(str(out) + ".lock")


def journal_dir(out: str | Path) -> Path:
    """``OUT.journal`` (the folder of parts).

    Parameters
    ----------
    out : str or Path

    Returns
    -------
    Path
    """
    return Path(str(out) + ".journal")


def record_path(out: str | Path) -> Path:
    """``OUT.journal.json`` (the configuration record).

    Parameters
    ----------
    out : str or Path

    Returns
    -------
    Path
    """
    return Path(str(out) + ".journal.json")


# ---- content checksums -------------------------------------------------------------------------
# Every journal part and results file carries the SHA-256 of its rows under this schema-metadata
# key, written with it and verified on every load: a part whose content changed after it was
# written (a flipped bit in a page that still decodes, an edited value) is refused in one line
# naming it, never merged — the user deletes it and the rerun recomputes exactly its tasks
# (the journal is the source of truth).  Refusing rather than silently recomputing keeps a
# failing disk visible.  A file without the key (written before checksums) is read as before.
CHECKSUM_KEY = b"loopsweep_sha256"


def content_digest(table: pa.Table) -> bytes:
    """SHA-256 of a table's rows and column types (not its metadata), canonical whatever a
    reader's chunking or the bytes under null slots (undefined in Arrow): the columns combined
    into one chunk, a list's child field named 'item' (Parquet reads it back as 'element'), the
    null slots of a column filled by one fixed value (its validity hashed apart), then the
    whole batch serialised once (Arrow IPC).

    Parameters
    ----------
    table : pyarrow.Table

    Returns
    -------
    bytes
        The hex digest, as written under ``CHECKSUM_KEY``.
    """
    h = hashlib.sha256()
    cols = []
    for col in table.columns:
        arr = pa.concat_arrays(col.chunks) if col.num_chunks else pa.array([], col.type)
        if pa.types.is_list(arr.type):
            arr = arr.cast(pa.list_(arr.type.value_type))
        elif arr.null_count and not pa.types.is_null(arr.type):
            h.update(arr.is_valid().to_numpy(zero_copy_only=False).tobytes())
            fill = False if pa.types.is_boolean(arr.type) else "" if pa.types.is_string(arr.type) else 0
            arr = pc.fill_null(arr, pa.scalar(fill, arr.type))
        cols.append(arr)
    batch = pa.RecordBatch.from_arrays(cols, names=table.column_names)
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, batch.schema) as w:
        w.write_batch(batch)
    h.update(sink.getvalue().to_pybytes())
    return h.hexdigest().encode()


def with_checksum(table: pa.Table) -> pa.Table:
    """The table with ``CHECKSUM_KEY`` added to its schema metadata (the rest kept).

    Parameters
    ----------
    table : pyarrow.Table

    Returns
    -------
    pyarrow.Table
    """
    md = dict(table.schema.metadata or {})
    md.pop(CHECKSUM_KEY, None)
    return table.replace_schema_metadata({**md, CHECKSUM_KEY: content_digest(table)})


def verify_checksum(path: Path | str, table: pa.Table, what: str = "journal part") -> pa.Table:
    """The table as read from ``path``, its checksum (if it has one) verified.

    Parameters
    ----------
    path : Path or str
        The file it was read from (named in the error).
    table : pyarrow.Table
        As read, schema metadata included.
    what : str
        What the file is, for the message.

    Returns
    -------
    pyarrow.Table
        The table without the checksum key in its metadata.

    Raises
    ------
    StoreError
        The rows differ from those written: one line naming the file and what to do.
    """
    md = dict(table.schema.metadata or {})
    want = md.pop(CHECKSUM_KEY, None)
    if want is None:
        return table  # written before checksums
    rows = table.replace_schema_metadata(md)
    if content_digest(rows) != want:
        hint = "delete it and rerun to recompute its solves" if what == "journal part" else "delete it and rerun"
        raise StoreError(f"{path}: {what} fails its checksum (its content changed after it was written); {hint}")
    return rows


def _open_lock(path: Path):
    """The lock file, opened read-write without following a link and without truncating it:
    a symbolic link planted at OUT.lock (to a file of the user's, or dangling) is refused
    instead of being written through, and so is anything but a regular file (a FIFO would
    block, a device be written)."""
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as e:
        if e.errno == errno.ELOOP or os.path.islink(path):
            raise StoreError(
                f"the lock file {path} is a symbolic link; loopsweep does not write through it (remove it)"
            ) from None
        raise StoreError(f"cannot open the lock file {path} ({e.strerror})") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise StoreError(f"the lock file {path} is not a regular file (remove it)")
    os.set_blocking(fd, True)
    return os.fdopen(fd, "r+")


class Lock:
    """The exclusive flock on ``OUT.lock``.

    The lock file is created if missing and never deleted: unlinking it on release would
    let a second run lock the old inode while a third creates a new one.  ``acquire`` takes
    the flock alone (a refusal after it leaves the file's content as it was); ``stamp``
    writes this run's pid into it, ``release`` clears the pid (if stamped) and unlocks.

    Parameters
    ----------
    out : str or Path
        The output the lock guards.
    """

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.path = lock_path(out)
        self._f = None
        self._stamped = False

    @property
    def held(self) -> bool:
        """Whether this object holds the flock."""
        return self._f is not None

    def acquire(self) -> None:
        """Take the flock (non-blocking).

        Raises
        ------
        StoreError
            The lock file cannot be opened, or another run holds the lock (naming its pid).
        """
        f = _open_lock(self.path)
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            who = f.read().strip()
            f.close()
            raise StoreError(
                f"{self.out} is in use by another loopsweep run ({who or 'unknown pid'}); "
                "wait for it to finish or choose another -o"
            ) from None
        self._f = f

    def stamp(self) -> None:
        """Write "pid P since T" into the held lock file (what a refused second run reports)."""
        f = self._f
        if f is None:
            return
        f.seek(0)
        f.truncate()
        f.write(f"pid {os.getpid()} since {now()}\n")
        f.flush()
        self._stamped = True

    def release(self) -> None:
        """Clear the pid (if this run wrote it) and unlock; a no-op if not held."""
        f, self._f = self._f, None
        if f is None:
            return
        try:
            if self._stamped:
                f.seek(0)
                f.truncate()
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)
        finally:
            f.close()
            self._stamped = False

    def __enter__(self) -> Lock:
        self.acquire()
        self.stamp()
        return self

    def __exit__(self, *exc) -> bool:
        self.release()
        return False


def check_paths(out: Path, parts_allowed: tuple[str, ...] = (), hint: str = "-o results.parquet") -> None:
    """The refusals every journaled output shares, before anything is touched.

    Parameters
    ----------
    out : Path
        The output file.
    parts_allowed : tuple of str
        Names besides parts and temporaries a journal folder may hold (a legacy record).
    hint : str
        An example of a file name, for the refusal of a folder.

    Raises
    ------
    StoreError
        ``out`` is a folder or its folder is missing; the lock path is not a file; the
        journal path is not a folder, or holds a file that is not a part.
    """
    if out.exists() and out.is_dir():
        raise StoreError(f"{out} is a directory; name a file, e.g. {hint}")
    if not out.parent.exists():
        raise StoreError(f"{out.parent} does not exist")
    lock = lock_path(out)
    if lock.exists() and not lock.is_file():
        raise StoreError(f"{lock} exists and is not a lock file; remove it or choose another -o")
    j = journal_dir(out)
    if j.exists() and not j.is_dir():
        raise StoreError(f"{j} exists and is not a journal folder; refusing to touch it")
    if j.is_dir():
        foreign = [q.name for q in j.iterdir() if not (is_part(q.name) or q.name.startswith(".tmp-"))]
        foreign = [n for n in foreign if n not in parts_allowed]
        if foreign:
            raise StoreError(f"{j} exists but is not a loopsweep journal ({foreign[0]} in it); refusing to use it")


def hash_config(config: dict) -> str:
    """The short content hash of a run configuration (as recorded in the store).

    Parameters
    ----------
    config : dict
        A JSON-serialisable configuration (``Grid.config()``).

    Returns
    -------
    str
        16 hex digits of the SHA-256 of its sorted-key JSON.
    """
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def read_record(out: Path, *legacy: Path) -> dict | None:
    """The configuration record of ``out`` ({config, config_hash, created, ...}).

    Parameters
    ----------
    out : Path
        The output: its record is ``OUT.journal.json``.
    *legacy : Path
        Older places to look in after it, in order.

    Returns
    -------
    dict or None
        None if none of them exists.

    Raises
    ------
    StoreError
        A record that is not a file or not a JSON object with a ``config`` object.
    """
    for f in (record_path(out), *legacy):
        if not f.exists():
            continue
        if not f.is_file():
            raise StoreError(f"{f} exists and is not a file; refusing to touch it")
        try:
            rec = json.loads(f.read_text())
            if not isinstance(rec, dict) or not isinstance(rec.get("config"), dict):
                raise ValueError
        except (OSError, UnicodeDecodeError, ValueError):
            raise StoreError(f"{f} is corrupt; delete {journal_dir(out)} and {f.name} to start over") from None
        return rec
    return None


def write_record(out: Path, config: dict, config_hash: str, stored: dict | None = None) -> None:
    """Write ``OUT.journal.json`` atomically unless it already holds ``config``.

    Parameters
    ----------
    out : Path
        The output.
    config : dict
        This run's configuration.
    config_hash : str
        Its hash.
    stored : dict, optional
        The record found (None: a new journal).  Its creation time is kept; if its
        configuration differs (a grown store), its hash is appended to ``grown_from``.
    """
    f = record_path(out)
    if stored is not None and stored.get("config") == config and f.exists():
        return
    rec = {"config": config, "config_hash": config_hash, "created": now()}
    if stored is not None:
        rec["created"] = stored.get("created", rec["created"])
        if stored.get("config") != config:
            rec["grown_from"] = list(stored.get("grown_from", [])) + [
                stored.get("config_hash") or hash_config(stored["config"])
            ]
        elif "grown_from" in stored:
            rec["grown_from"] = stored["grown_from"]
    write_text(f, json.dumps(rec, indent=1, sort_keys=True))


class Journal(Mapping):
    """Journaled rows by task key: one columnar table in memory, dicts built on demand.

    A task has one row (a sweep attempt) or several (a boundaries segment task).

    Parameters
    ----------
    table : pyarrow.Table
        Rows with a ``task_key`` column, duplicates across parts already dropped
        (``Parts.load``).
    """

    def __init__(self, table: pa.Table):
        index: dict[str, list[int]] = {}
        for q, key in enumerate(table.column(KEY).to_pylist()):
            index.setdefault(key, []).append(q)
        self.table = table
        self._index = index

    def __getitem__(self, key: str) -> dict:
        return self.table.slice(self._index[key][0], 1).to_pylist()[0]

    def __contains__(self, key) -> bool:
        return key in self._index

    def __iter__(self):
        return iter(self._index)

    def __len__(self) -> int:
        return len(self._index)

    def take(self, keys: list[str]) -> list[dict]:
        """The (first) row of each of ``keys`` (all journaled), in that order.

        Parameters
        ----------
        keys : list of str

        Returns
        -------
        list of dict
        """
        if not keys:
            return []
        return self.table.take(pa.array([self._index[k][0] for k in keys], pa.int64())).to_pylist()

    def rows(self, key: str) -> list[dict]:
        """Every row of one task, in journal order, without the key column.

        Parameters
        ----------
        key : str

        Returns
        -------
        list of dict
        """
        rs = self.table.take(pa.array(self._index[key], pa.int64())).to_pylist()
        for r in rs:
            r.pop(KEY, None)
        return rs


class _Vanished(Exception):
    """A part listed by ``Parts.load`` was removed before it was read (a concurrent compaction)."""


class Parts:
    """The journal folder ``OUT.journal/``: atomic Parquet parts, one per finished batch.

    Parameters
    ----------
    out : str or Path
        The output file.
    schema : pyarrow.Schema
        The parts' schema (a ``task_key`` column first).
    read : callable
        ``read(part)`` → its table in ``schema``, raising StoreError for a corrupt or
        foreign part (the caller's column rules).
    """

    def __init__(self, out: str | Path, schema: pa.Schema, read: Callable[[Path], pa.Table]):
        self.dir = journal_dir(out)
        self.schema = schema
        self.read = read
        self._seq = 0

    def files(self, tag: str | None = None) -> list[Path]:
        """The part files, sorted (of one tag only if given, e.g. "p003").

        Parameters
        ----------
        tag : str, optional

        Returns
        -------
        list of Path
        """
        if not self.dir.is_dir():
            return []
        out = sorted(self.dir.glob("part-*.parquet"))
        if tag is not None:
            out = [q for q in out if (m := _PART.match(q.name)) and m[1] == tag]
        return out

    def open(self) -> None:
        """Create the folder (idempotent) and remove the temporaries a killed writer left.
        Call it holding the lock."""
        if self.dir.is_dir():
            clean_temporaries(self.dir)
        self.dir.mkdir(exist_ok=True)
        names = [_PART.match(q.name) for q in self.files()]
        self._seq = max((int(m[2]) for m in names if m and m[2] != "all"), default=0)

    def load(self) -> Journal:
        """Every journaled row; a task key in two parts keeps the rows of the first.

        Returns
        -------
        Journal

        Raises
        ------
        StoreError
            From ``read``: a corrupt or foreign part.
        """
        for _ in range(4):
            try:
                return self._load(self.files())
            except _Vanished:  # a writer's compaction merged and removed a part while we listed
                continue
        return self._load(self.files())

    def _load(self, files: list[Path]) -> Journal:
        tables, seen = [], None
        for q in files:
            try:
                t = self.read(q)
            except StoreError:
                if not q.exists():  # not corrupt: gone since the listing (its rows are in the merge)
                    raise _Vanished(q) from None
                raise
            if seen is not None and t.num_rows:
                t = t.filter(pc.invert(pc.is_in(t.column(KEY), value_set=seen)))
            tables.append(t)
            if t.num_rows:
                keys = pc.unique(t.column(KEY))
                keys = keys.combine_chunks() if isinstance(keys, pa.ChunkedArray) else keys
                seen = keys if seen is None else pa.concat_arrays([seen, keys])
        return Journal(pa.concat_tables(tables, promote_options="default") if tables else self.schema.empty_table())

    def append(self, rows: list[dict], tag: str = "") -> None:
        """Journal one finished batch as a new part (atomically); nothing for no rows.

        Parameters
        ----------
        rows : list of dict
            Rows of ``schema`` (missing fields are nulls).
        tag : str
            The part's tag (e.g. "p003"), or "".
        """
        if not rows:
            return
        table = pa.Table.from_pylist(rows, schema=self.schema)
        self._seq += 1
        name = f"part-{tag + '-' if tag else ''}{self._seq:06d}-{os.getpid()}.parquet"
        write_table(self.dir / name, with_checksum(table))

    def compact(self, tag: str) -> int:
        """Merge the parts of one tag into ``part-TAG-all.parquet``.

        Crash-safe in this order: the merged file is written atomically (replacing an
        earlier merge of the tag, which it includes), then the parts it holds are deleted.
        A kill in between leaves rows in two files, which ``load`` counts once.

        Parameters
        ----------
        tag : str

        Returns
        -------
        int
            How many files were merged (0 if the tag has at most one file already).
        """
        files = self.files(tag)
        target = self.dir / f"part-{tag}-all.parquet"
        if len(files) < 2 and (not files or files[0] == target):
            return 0
        write_table(target, with_checksum(self._load(files).table))
        for f in files:
            if f != target:
                f.unlink()
        return len(files)


@contextlib.contextmanager
def held(
    lock: Lock, parts: Parts, config: dict, config_hash: str, stored: dict | None, moved: tuple[Path, ...] = ()
) -> Iterator[Journal]:
    """Hold a journaled output for one run; the lock is released on leaving.

    In order: take the flock; remove the temporaries of OUT and of its record a kill left
    (and, in ``Parts.open``, those in the journal); write the record atomically *before* the
    journal folder is made, so a kill leaves no journal or one with its record; remove the
    records it replaces (``moved``); create the journal and load every part (a corrupt one is
    refused before any work); only then write this run's pid into the lock file, so a
    refusal leaves an existing lock file as it was.

    Parameters
    ----------
    lock : Lock
        OUT's lock (not held).
    parts : Parts
        OUT's journal.
    config : dict
        This run's configuration.
    config_hash : str
        Its hash.
    stored : dict or None
        The record found (``read_record``).
    moved : tuple of Path
        Older records to delete once the record is written.

    Returns
    -------
    context manager of Journal
        Every journaled row, by task key.
    """
    lock.acquire()
    try:
        out = lock.out
        clean_temporaries(out.parent, out.name)  # a rewrite of OUT a kill interrupted
        clean_temporaries(out.parent, record_path(out).name)
        write_record(out, config, config_hash, stored)
        for f in moved:
            if f.exists():
                f.unlink()
        parts.open()
        journal = parts.load()
        lock.stamp()
        yield journal
    finally:
        lock.release()
