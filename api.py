"""The Python front door: solve a point, build a grid, run or open a census.

    import loopsweep as ls
    sol = ls.solve(alpha=1024, C=0.43, convention="table", seed="acorn")   # a core Solution
    grid = ls.Grid(x=("alpha", [16, 64]), y=("C", [0.3, 0.43]), nmode=16)  # or Grid.builtin / from_file
    census = ls.run(grid, store="aC.parquet", jobs=2)                      # store=None: a temporary folder
    census = ls.open("aC.parquet")                                         # a finished or partial store
    census.branches, census.ground_states(), census.at(alpha=64, C=0.43), census.to_xarray()
    ls.plots.phase_map(census)                                             # the figures take a Census

The command line is this module with argument parsing in front and printing behind:
``loopsweep grid`` builds its grid with :func:`grid_from` and runs it with :func:`run`, so
both validate alike and raise the errors of ``loopsweep.errors`` (the CLI maps them to exit
statuses).  Nothing here prints: the status lines of a run go to the ``notify`` callback and
the progress to the ``progress`` factory, both silent by default.
"""

from __future__ import annotations

import builtins
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from .core import kernels, sqp, terms
from .core.params import AXES, PARAM, Params
from .core.seeds import seed_names
from .core.solve import Solution
from .core.solve import solve as core_solve
from .errors import GridError, GridValueError, OutputError, ParamError
from .plots import flow as flow_figure
from .sweep import grid as grid_mod
from .sweep.engine import ProgressFactory, Summary, Sweep
from .sweep.executors import make_executor
from .sweep.io import flowfile
from .sweep.io import store as store_io  # module-qualified: tests replace the reader
from .sweep.io.dataset import to_dataset
from .sweep.limits import check_grid_size, check_nmode
from .sweep.plane import Plane, ShowState, axis_coord, plane, states_at

__all__ = ["Census", "Grid", "grid_from", "open", "plot_flow", "run", "run_store", "solve"]

# α and C name the point: never defaulted in a grid (as in `solve`), the others take Params' default
REQUIRED = ("alpha", "C")
STORE_SUFFIXES = (".parquet", ".pq")
COMPILING = "compiling the numerical kernels (once per installation, ~30-60 s)..."
# said in the run's first status line when neither an override nor the grid file chose the
# energy convention (in that line, so that a refused or interrupted run still says one line after it)
CONVENTION_NOTE = (
    "note: not chosen, so the paper's equations; the paper's figure grids use --convention table, "
    "which puts the same shapes at twice the alpha — see docs/numerics.md"
)


# ---- one point ---------------------------------------------------------------------------------
def solve(
    alpha: float,
    C: float,
    *,
    seed: str | Sequence[str] = "circle",
    solver: str = "newton",
    tol: float = 1e-8,
    allow_large: bool = False,
    **params,
) -> Solution | list[Solution]:
    """Minimise, certify and classify the energy at one parameter point (``loopsweep solve``).

    Parameters
    ----------
    alpha, C : float
        The point: the line tension α and the mean concentration C.
    seed : str or sequence of str
        One seed name (``core.seeds.SEED_NAMES``) → one Solution; a list of names, or
        ``"all"`` → a list of Solutions in that order.
    solver : str
        A name of ``core.solve.SOLVERS``.
    tol : float
        KKT tolerance (> 0).
    allow_large : bool
        Accept nmode above ``sweep.limits.MAX_NMODE`` (as ``--allow-large``).
    **params
        Any other ``Params`` field: beta, eps, kappa0, m, dbend, area, nmode, nx,
        convention (``"equations"``, the default, or ``"table"``), closure.

    Returns
    -------
    Solution or list of Solution
        ``.E``, ``.status``, ``.stable``, ``.min_eig``, ``.info["N"]``, ``.x`` and
        ``.summary()`` (the record's flat row).  A failed solve is a status, not an error.

    Raises
    ------
    ParamError
        A bad parameter value, an unknown seed, a bad tol — the messages of ``loopsweep solve``.
    """
    try:
        p = Params(alpha=alpha, C=C, **params)
    except TypeError as e:  # an unknown keyword
        raise ParamError(str(e)) from None
    check_nmode(p.nmode, allow_large)
    if not (isinstance(tol, (int, float)) and tol > 0 and math.isfinite(tol)):
        raise ParamError(f"--tol must be a positive number, got {tol!r}")
    names = seed_names(seed)
    sols = [core_solve(p, name, solver=solver, tol=tol) for name in names]
    return sols[0] if isinstance(seed, str) and seed != "all" else sols


# ---- grids ---------------------------------------------------------------------------------------
def _fixed_value(name: str, val):
    """A non-swept parameter's single value as its parameter's type (a string as the CLI gives it)."""
    q = PARAM[name]
    if not isinstance(val, str):
        if isinstance(val, (list, tuple)):
            raise GridError(f"--{name} must be a single number when {name} is not an axis, got {val!r}")
        return val
    text = val.strip()
    if q.kind == "real?" and text.lower() in ("none", "off", ""):
        return None
    try:
        return int(text) if q.integer else float(text)
    except ValueError:
        kind = "an integer" if q.integer else "a single number"
        raise GridError(f"--{name} must be {kind} when {name} is not an axis, got {val!r}") from None


def grid_from(
    x: str | None = None, y: str | None = None, file: str | Path | None = None, *, nmode_default="auto", **overrides
) -> Grid:
    """A grid from two axis names and/or a grid file, with overrides — what ``loopsweep grid`` runs.

    Parameters
    ----------
    x, y : str, optional
        The swept axes (``AXES``); a grid file gives them when omitted, and must agree when not.
    file : str or Path, optional
        A TOML grid file, or the name of a built-in grid (``loopsweep grids``).
    **overrides
        An axis name → its values (a list, or a string ``"16:1024:5:log"``, ``"0.3,0.43"`` as
        the CLI parses it); any other parameter (``Params`` field) → its fixed value; any
        ``[sweep]`` key (seeds, perturbation, max_passes, deflate, rtol, solver, tol, ...) →
        that setting.  ``None`` values are ignored.  ``nmode="auto"`` drops a grid file's nx.
    nmode_default : int or "auto"
        The N_mode when neither the grid file nor an override gives one (nor nx): ``"auto"``
        (the resolution each state needs, issue 23), or a fixed one (``loopsweep dynamics``
        integrates at one N_mode per grid).

    Returns
    -------
    Grid

    Raises
    ------
    GridError, ParamError
        One line naming the problem (the same as ``loopsweep grid``'s).
    """
    file_spec: dict = {"axes": {}, "params": {}, "sweep": {}, "name": ""}
    if file is not None:
        file_spec = grid_mod.read_grid_file(grid_mod.resolve_grid_path(str(file)))
        for given, name in ((x, file_spec["x"]), (y, file_spec["y"])):
            if given is not None and given != name:
                raise GridError(f"axes {x} {y} do not match the grid file's {file_spec['x']} {file_spec['y']}")
        x, y = file_spec["x"], file_spec["y"]
    if x is None or y is None:
        raise GridError("name two axes (e.g. 'loopsweep grid alpha C') or a grid file with --grid")
    for a in (x, y):
        if a not in AXES:
            raise GridError(f"unknown axis {a!r}; choose from {', '.join(AXES)}")
    if x == y:
        raise GridError(f"the two axes must differ, got {x} twice")
    overrides = {k: v for k, v in overrides.items() if v is not None}
    unknown = [k for k in overrides if k not in grid_mod.PARAM_KEYS and k not in grid_mod.SWEEP_KEYS]
    if unknown:
        raise GridError(
            f"unknown grid setting(s) {', '.join(unknown)}; give parameters ({', '.join(grid_mod.PARAM_KEYS)}) "
            f"or sweep settings ({', '.join(grid_mod.SWEEP_KEYS)})"
        )
    axes = dict(file_spec["axes"])
    params = dict(file_spec["params"])
    for name in AXES:
        if name not in overrides:
            continue
        if name in (x, y):
            axes[name] = grid_mod.parse_axis(name, overrides[name])
        else:
            params[name] = _fixed_value(name, overrides[name])
    for name in (x, y):
        params.pop(name, None)
    for a in REQUIRED:
        if a not in (x, y) and a not in params:
            raise GridError(f"{a} is not an axis: give its value with --{a}")
    for name in grid_mod.PARAM_KEYS:
        if name not in AXES and name in overrides:
            params[name] = overrides[name]
    if overrides.get("nmode") == "auto" and "nx" not in overrides:
        params.pop("nx", None)  # nmode auto over a grid file: every rung uses nx = 4·nmode
    if "nmode" not in params:
        # issue 23: the resolution a scene needs, by default (every built-in grid file pins its own)
        if nmode_default == "auto" and "nx" in params:
            raise GridError("nx needs a fixed nmode (without one the resolution is auto: nx = 4·nmode on every rung)")
        params["nmode"] = nmode_default
    sweep_kw = dict(file_spec["sweep"])
    for name in grid_mod.SWEEP_KEYS:
        if name in overrides:
            v = overrides[name]
            sweep_kw[name] = (v,) if name == "seeds" and isinstance(v, str) else v
    spec = grid_mod.make_grid(x, y, axes, params, sweep_kw, name=file_spec.get("name", ""))
    return Grid._wrap(spec, convention_chosen="convention" in params)


class Grid:
    """A plane of two swept parameters, the fixed ones and the sweep settings (validated at once).

    ``Grid(x, y, **overrides)``: ``x`` and ``y`` each an axis name (the paper's values) or a
    pair (name, values) — values a list or a range string as the CLI takes it
    (``"1:1024:11:log"``, ``"0.05:0.95:19"``, ``"16,64"``); the overrides as in
    :func:`grid_from` (alpha and C must be given when they are not axes).
    ``Grid.builtin(name, **overrides)`` and ``Grid.from_file(path, **overrides)`` start
    from a grid file instead.  Without ``nmode`` (given here or pinned by the grid file, as every
    built-in one does: 32) the resolution is ``"auto"`` with rtol 1e-6, as ``loopsweep grid``'s.

    Attributes
    ----------
    spec : sweep.grid.Grid
        The engine's frozen grid (axes, values, ``base`` Params, ``settings``).
    convention_chosen : bool
        Whether the energy convention was set (by an override or the grid file) rather than
        left at Params' default ``equations``.
    """

    def __init__(self, x, y, **overrides):
        xa, xv = _axis_pair(x, overrides, "x")
        ya, yv = _axis_pair(y, overrides, "y")
        over = dict(overrides)
        for a, v in ((xa, xv), (ya, yv)):
            if v is not None:
                over[a] = v
        g = grid_from(xa, ya, **over)
        self.spec, self.convention_chosen = g.spec, g.convention_chosen

    @classmethod
    def _wrap(cls, spec: grid_mod.Grid, convention_chosen: bool) -> Grid:
        g = cls.__new__(cls)
        g.spec, g.convention_chosen = spec, convention_chosen
        return g

    @classmethod
    def builtin(cls, name: str, **overrides) -> Grid:
        """A built-in grid (``loopsweep grids`` lists them: demo, alphaC_eps005, ...) with overrides."""
        if name not in grid_mod.builtin_grids():
            raise GridError(f"no built-in grid {name!r} (built-in: {', '.join(grid_mod.builtin_grids())})")
        return grid_from(file=grid_mod.builtin_grids()[name], **overrides)

    @classmethod
    def from_file(cls, path: str | Path, **overrides) -> Grid:
        """A TOML grid file (format: ``sweep.grid``) with overrides."""
        return grid_from(file=path, **overrides)

    @property
    def x_axis(self) -> str:
        """The first swept parameter (the figures' horizontal axis)."""
        return self.spec.x_axis

    @property
    def y_axis(self) -> str:
        """The second swept parameter (the figures' vertical axis)."""
        return self.spec.y_axis

    @property
    def x_values(self) -> tuple[float, ...]:
        """The x axis' values, ascending."""
        return self.spec.x_values

    @property
    def y_values(self) -> tuple[float, ...]:
        """The y axis' values, ascending."""
        return self.spec.y_values

    @property
    def shape(self) -> tuple[int, int]:
        """(number of x values, number of y values)."""
        return self.spec.shape

    @property
    def params(self) -> Params:
        """The fixed parameters (the axis fields hold the first point's values)."""
        return self.spec.base

    def config(self) -> dict:
        """The configuration a store records and a resume compares (``sweep.grid.Grid.config``)."""
        return self.spec.config()

    def __repr__(self) -> str:
        nx, ny = self.shape
        return (
            f"Grid({self.x_axis} × {self.y_axis} = {nx} × {ny}, nmode="
            f"{self.params.nmode if self.spec.settings.rtol is None else f'auto (rtol {self.spec.settings.rtol:g})'}, "
            f"convention={self.params.convention}{', ' + self.spec.name if self.spec.name else ''})"
        )


def _axis_pair(a, overrides: dict, which: str):
    """(name, values or None) of ``Grid``'s x or y argument."""
    if isinstance(a, str):
        return a, None
    if isinstance(a, (tuple, list)) and len(a) == 2 and isinstance(a[0], str):
        if a[0] in overrides:
            raise GridError(f"values for {a[0]} given twice: in {which}= and as {a[0]}=")
        return a[0], a[1]
    raise GridError(f"{which} must be an axis name or a pair (name, values), got {a!r}")


# ---- running a census ------------------------------------------------------------------------------
def check_store_name(path: str | Path) -> None:
    """A results store is Parquet: refuse a name with another suffix (``loopsweep export`` writes those)."""
    suffix = os.path.splitext(str(path))[1].lower()
    if suffix not in STORE_SUFFIXES:
        raise OutputError(
            f"-o {path}: a results store is Parquet, named *.parquet or *.pq, not *{suffix or ' (no suffix)'}; "
            "write the store, then `loopsweep export STORE -o X.csv|X.nc|X.parquet` for another format"
        )


def run(
    grid: Grid,
    store: str | Path | None = None,
    *,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    progress: ProgressFactory | None = None,
    notify: Callable[[str], None] | None = None,
    allow_large: bool = False,
) -> Census:
    """Run (or resume, or grow) the branch census of a grid, as ``loopsweep grid`` does.

    Parameters
    ----------
    grid : Grid
    store : str or Path, optional
        The results store (``*.parquet``; its journal beside it).  Rerunning the same grid on
        it resumes where it stopped and solves nothing twice; a grid holding every stored
        point (more values, another max_passes) grows it.  None: the census runs in a
        temporary folder, deleted afterwards, and is returned in memory (``Census.path`` None).
    jobs : int
        Worker processes (1: in this process).
    backend : str
        ``"loky"`` (local processes) or ``"dask"`` (with ``scheduler``, a dask.distributed address).
    progress : callable, optional
        The engine's progress factory ``progress(total, initial, label)`` → an object with
        ``update(n, **info)`` and ``close(**info)``, one per pass; None shows nothing.
    notify : callable, optional
        ``notify(line)`` receives each status line (starting/resuming, with a note when
        the energy convention was left at its default; a rebuilt store; the one-off compile);
        None shows nothing.
    allow_large : bool
        Accept a grid above ``sweep.limits.MAX_GRID_POINTS`` points or nmode above ``MAX_NMODE``.

    Returns
    -------
    Census
        The census, ``summary`` the run's ``sweep.census.Summary`` (None when the store was
        already a complete census of this grid without its journal: nothing was run).

    Raises
    ------
    OutputError, GridError, StoreError, ExecutorError
        A refused store name or store, a bad executor setting; before anything is solved.
    KeyboardInterrupt
        Interrupted: what was solved is in the store's journal; the same call resumes it.
    """
    say = notify or (lambda line: None)
    tmp = None
    if store is None:
        tmp = tempfile.mkdtemp(prefix="loopsweep-")
        path = Path(tmp) / "census.parquet"
    else:
        path = Path(store)
    try:
        summ = run_store(
            grid,
            path,
            jobs=jobs,
            backend=backend,
            scheduler=scheduler,
            progress=progress,
            notify=say,
            allow_large=allow_large,
        )
        census = open(path)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    census.summary = summ
    if tmp is not None:
        census.path = None
    return census


def check_executor(jobs: int, backend: str = "loky", scheduler: str | None = None) -> None:
    """Refuse a bad number of jobs, an unknown backend, or a scheduler without the dask backend (GridError)."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise GridError(f"--jobs must be >= 1, got {jobs}")
    if backend not in ("loky", "dask"):
        raise GridError(f"unknown backend {backend!r}; choose from loky, dask")
    if scheduler is not None and backend != "dask":
        raise GridError("--scheduler needs --backend dask")


def run_store(
    grid: Grid,
    store: str | Path,
    *,
    jobs: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    progress: ProgressFactory | None = None,
    notify: Callable[[str], None] | None = None,
    allow_large: bool = False,
) -> Summary | None:
    """The census of ``grid`` run into ``store`` without reading it back (what ``loopsweep grid`` calls).

    The store's protocol: refuse a bad name, executor or size, and a store of another
    configuration; hand back a complete census without its journal untouched; otherwise lock
    it, replay its journal and run the engine (the parameters as in :func:`run`).

    Returns
    -------
    Summary or None
        What the run did (``sweep.census.Summary``); None when the store was already a complete
        census of this grid without its journal (nothing was run).
    """
    path = Path(store)
    say = notify or (lambda line: None)
    check_store_name(path)
    check_executor(jobs, backend, scheduler)
    g = grid.spec
    check_grid_size(g.shape[0] * g.shape[1], g.base.nmode, jobs, allow_large)
    if backend == "dask":
        executor = make_executor("dask", jobs, scheduler=scheduler)
        # a refused store is refused before any cluster starts
        store_io.Store(path).check(g.config(), compare=grid_mod.compare_configs)
        executor.check()  # dask missing, or no scheduler there: refused before the store is touched
        where = executor.describe()
    else:
        executor, where = make_executor("auto", jobs), f"{jobs} job(s)"
    with store_io.Store(path).open(g.config(), g.config_hash(), compare=grid_mod.compare_configs) as st:
        if st.finished:
            # a finished census copied without its journal: nothing to redo, nothing to lose
            say(f"{path} is a complete census of this configuration (its journal is not here); nothing to do")
            return None
        nx, ny = g.shape
        if st.rebuilt:
            say(f"{path} is damaged ({st.rebuilt}); rebuilding it from the journal")
        res = g.base.nmode if g.settings.rtol is None else f"auto (rtol {g.settings.rtol:g})"
        conv = g.base.convention if grid.convention_chosen else f"{g.base.convention} ({CONVENTION_NOTE})"
        say(
            f"{'growing' if st.grown else 'resuming' if st.resuming else 'starting'} "
            f"{g.x_axis} × {g.y_axis} = {nx} × {ny} points, nmode={res}, convention={conv}, "
            f"{where} -> {path}"
        )
        if backend != "dask":  # a cluster's workers compile on their own machines
            prepare_kernels(g, say)
        return Sweep(g, st.store, executor=executor, progress=progress).run(started=st.started, journal=st.attempts)


def _warm_marker() -> str | None:
    """The file that says "a grid solve has run with the kernels as they are now": it sits in
    numba's cache folder of core.kernels and names, in the file's name, the hash of the energy terms and
    the numba version, and, in its content, the size and mtime of every source file the compiled
    code comes from.  None if numba's cache cannot be located this way."""
    try:
        folder = kernels._terms_stamp._cache._cache_path
    except AttributeError:  # another numba's cache layout
        return None
    return os.path.join(folder, f"loopsweep-warm-{kernels.TERMS_HASH:x}-{kernels.numba.__version__}.txt")


def _sources_stamp() -> str:
    files = (kernels.__file__, sqp.__file__, terms.__file__)
    return "\n".join(f"{os.path.basename(f)} {os.stat(f).st_size} {os.stat(f).st_mtime_ns}" for f in files)


def kernels_cached() -> bool:
    """True when a grid solve has already run with the current kernels (``_warm_marker`` holds
    the stamp of their sources now), so numba's on-disk cache holds what a worker's solve needs.

    The marker, not numba's own index files, is the test: some kernels are only ever compiled by
    paths a grid does not take (``kernels.augment``, the Python iteration's), so "every kernel
    indexed" stayed false and each run paid a solve in the parent (~0.5 s wall, measured on a
    2 × 2 grid); and reading it loads no machine code."""
    path = _warm_marker()
    try:
        with builtins.open(path) as f:  # type: ignore[arg-type]
            return f.read() == _sources_stamp()
    except (OSError, TypeError):
        return False


def _mark_warm() -> None:
    path = _warm_marker()
    if path is None:
        return
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        tmp = f"{path}.{os.getpid()}.tmp"
        with builtins.open(tmp, "w") as f:
            f.write(_sources_stamp())
        os.replace(tmp, path)
    except OSError:  # a read-only installation: numba then caches elsewhere, and we ask again next run
        pass


def prepare_kernels(g: grid_mod.Grid, say: Callable[[str], None]) -> None:
    """With a cold cache: compile the kernels in this process with one solve at the grid's first
    point, saying so through ``say``, before the workers start — they then load the cached machine
    code instead of each compiling it.  With a warm cache nothing is done here: loading the kernels
    in the parent too would cost every run ~0.5 s (measured on a 2 × 2 grid) for nothing."""
    if not kernels.active() or kernels_cached():
        return
    say(COMPILING)
    core_solve(g.params(0, 0), g.settings.seeds[0], solver=g.settings.solver, refine=False)
    _mark_warm()


# ---- reading a census ----------------------------------------------------------------------------------
def open(path: str | Path, columns: list[str] | None = None) -> Census:
    """A results store, finished or partial (a run in progress writes it after every pass).

    Parameters
    ----------
    path : str or Path
        The results file (``*.parquet``).
    columns : list of str, optional
        Columns the caller needs beyond the record's (``sweep.io.store.read_results``).

    Raises
    ------
    StoreError
        One line if the file is missing, foreign (another Parquet, a flow or boundaries file),
        damaged or of an unsupported format version — as every command that reads a store.
    """
    df, meta = store_io.read_results(path, columns=columns)
    return Census(df, meta, path=Path(path))


class Census:
    """The branches of a census: one row per (grid point, branch), with the store's provenance.

    Attributes
    ----------
    branches : pandas.DataFrame
        The branch table (``core.record`` columns: i, j, x_value, y_value, N, E, its parts,
        stable, min_eig, is_ground_state, coef_h/k/c, ...), in the store's order.
    meta : dict
        The store's provenance as written (config, config_hash, versions, started, finished,
        complete, passes, the axes and their values).
    path : Path or None
        The store it was read from (None for a census run in a temporary folder).
    summary : sweep.census.Summary or None
        What the run that returned it did (``run``); None when read with ``open``.
    """

    def __init__(self, branches, meta: dict, path: Path | None = None, summary: Summary | None = None):
        self.branches = branches
        self.meta = meta
        self.path = path
        self.summary = summary
        self._plane: Plane | None = None

    # the grid
    @property
    def x_axis(self) -> str:
        """The first swept parameter (the figures' horizontal axis)."""
        return self.meta["x_axis"]

    @property
    def y_axis(self) -> str:
        """The second swept parameter (the figures' vertical axis)."""
        return self.meta["y_axis"]

    @property
    def x_values(self) -> np.ndarray:
        """The x axis' values, ascending (row index ``i`` of the branch table)."""
        return np.asarray(self.meta["x_values"], float)

    @property
    def y_values(self) -> np.ndarray:
        """The y axis' values, ascending (column index ``j`` of the branch table)."""
        return np.asarray(self.meta["y_values"], float)

    @property
    def shape(self) -> tuple[int, int]:
        """(number of x values, number of y values)."""
        return self.x_values.size, self.y_values.size

    @property
    def complete(self) -> bool:
        """False for a run in progress or interrupted (its points may still gain branches)."""
        return bool(self.meta.get("complete", False))

    @property
    def provenance(self) -> dict:
        """Who computed it and how: the loopsweep version, its commit if the store recorded one
        (None otherwise), the library versions, the configuration (axes, fixed parameters, sweep
        settings) and its hash, the start and end of the run, and whether it is complete."""
        versions = self.meta.get("versions") or {}
        config = self.meta.get("config") or {}
        return {
            "version": versions.get("loopsweep", config.get("loopsweep")),
            "commit": self.meta.get("commit"),
            "versions": versions,
            "config": config,
            "config_hash": self.meta.get("config_hash"),
            "started": self.meta.get("started"),
            "finished": self.meta.get("finished"),
            "complete": self.complete,
        }

    @property
    def plane(self) -> Plane:
        """The grid with its ground states (``sweep.plane.Plane``), the data the figures draw."""
        if self._plane is None:
            self._plane = plane(self.branches, self.meta)
        return self._plane

    # the branches
    def ground_states(self):
        """One row per grid point that holds a branch: its ground state (lowest E), by (i, j).

        Returns
        -------
        pandas.DataFrame
            Rows of ``branches`` with ``is_ground_state``; a point without any branch has no row.
        """
        d = self.branches
        g = d[d["is_ground_state"].astype(bool)].sort_values(["i", "j", "E"], kind="stable")
        return g[~g.duplicated(["i", "j"])].reset_index(drop=True)

    def index(self, **point) -> tuple[int, int]:
        """(i, j) of the grid point nearest to ``point`` (both axes by name).

        Off the grid each axis takes its nearest grid value, measured in the coordinate the
        figures use (log₂ for α, linear for the others); a value outside the axis' range takes
        its end.  A fixed parameter may be named at its value.

        Raises
        ------
        GridValueError
            An axis missing, a name that is neither an axis nor a fixed parameter at that value.
        """
        fixed = (self.meta.get("config") or {}).get("fixed") or {}
        got = {}
        for name, v in point.items():
            if name in (self.x_axis, self.y_axis):
                values = self.x_values if name == self.x_axis else self.y_values
                t = axis_coord(name, np.append(values, float(v)))  # log2 α only if every value is > 0
                got[name] = int(np.argmin(np.abs(t[:-1] - t[-1])))
            elif name in fixed and not isinstance(fixed[name], (str, bool)) and fixed[name] is not None:
                if abs(float(v) - float(fixed[name])) > 1e-9 * max(1.0, abs(float(fixed[name]))):
                    raise GridValueError(f"{name}={v}: {name} is fixed at {fixed[name]:g} in this census")
            else:
                raise GridValueError(
                    f"{name}=...: {name} is not an axis of this census (its axes: {self.x_axis}, {self.y_axis})"
                )
        for a in (self.x_axis, self.y_axis):
            if a not in got:
                raise GridValueError(f"give both axes: {self.x_axis}=V, {self.y_axis}=V (missing {a})")
        return got[self.x_axis], got[self.y_axis]

    def at(self, **point):
        """The branches at the grid point nearest to ``point`` (see ``index``), by increasing E.

        Returns
        -------
        pandas.DataFrame
            Its rows of ``branches`` (empty if the point holds none yet); the point's grid
            values are its ``x_value`` and ``y_value`` columns.
        """
        i, j = self.index(**point)
        d = self.branches
        return d[(d["i"] == i) & (d["j"] == j)].sort_values("E", kind="stable").reset_index(drop=True)

    def states(self, **point) -> list[ShowState]:
        """The branches at the nearest grid point as states (params, coefficients, N, energy parts),
        ordered by N — what ``plots.show_states`` draws."""
        i, j = self.index(**point)
        return states_at(self.plane, i, j)

    def to_xarray(self, source: str = ""):
        """The census as an ``xarray.Dataset`` on the grid's axes (as ``loopsweep export -o X.nc``).

        Dims: the two axes (coordinates the grid values) and ``branch`` (the branches at a
        point by increasing E); ground_N, ground_E, ground_<part>, n_branches per point; N, E,
        stable and each energy part per branch; the provenance as attributes.  Needs xarray
        (``pip install 'loopsweep[export]'``).
        """
        try:
            import xarray
        except ImportError:
            raise ImportError("Census.to_xarray needs xarray: pip install 'loopsweep[export]'") from None
        name = source or (self.path.name if self.path is not None else "")
        return to_dataset(self.branches, self.meta, xarray, source=name)

    def __repr__(self) -> str:
        nx, ny = self.shape
        where = f" from {self.path}" if self.path is not None else ""
        state = "" if self.complete else ", NOT complete"
        return f"Census({self.x_axis} × {self.y_axis} = {nx} × {ny}, {len(self.branches)} branches{state}{where})"


# ---- a gradient flow's figure ------------------------------------------------------------------------
def plot_flow(
    path: str | Path,
    outdir: str | Path,
    fmt: str = "png",
    inset_times=None,
    curves: int = 12,
    dpi: int = flow_figure.DPI,
) -> list[str]:
    """Fig. PDE_solution of a flow file (``loopsweep flow``) written into ``outdir``.

    Parameters
    ----------
    path : str or Path
        The flow file.
    outdir : str or Path
        The folder for the figure (created if missing).
    fmt : str
        png, pdf or svg.
    inset_times, curves
        As in ``plots.flow.pde_solution``.
    dpi : int
        Resolution of png output.

    Returns
    -------
    list of str
        The figure's path (``<stem>-pde_solution.<fmt>``).

    Raises
    ------
    FlowFileError
        Not a readable flow file, or one that cannot be drawn.
    """
    df, meta = flowfile.read_flow(path)
    res = flow_figure.pde_solution(df, meta, str(path), inset_times=inset_times, curves=curves)
    os.makedirs(outdir, exist_ok=True)
    out = os.path.join(str(outdir), flow_figure.figure_names(str(path), fmt)[0])
    res.fig.savefig(out, dpi=dpi)
    return [out]
