"""Grid definitions: two swept axes, fixed parameters and sweep settings; TOML grid files.

Axis values are written as
    "1:1024:11:log"     11 log-spaced values from 1 to 1024 (both ends included, > 0)
    "0.05:0.95:19"      19 evenly spaced values (":lin" may be added)
    "1,2,4,8"           an explicit list (or a TOML array)
An integer parameter (the turning number m) takes integer values only, and never a log range.
A grid file (TOML):

    [grid]                      # required
    x = "alpha"                 # the two swept axes: any parameter of core.params.PARAMETERS
    y = "C"                     # that can be an axis (alpha, beta, eps, kappa0, m, C, dbend, area)
    [axes]                      # optional: values per swept axis (default: the paper's)
    alpha = "1:1024:11:log"
    [params]                    # optional: fixed parameters (defaults: the paper's)
    eps = 0.05                  # any row of core.params.PARAMETERS (nmode, nx, convention, closure too)
    nmode = 32                  # or "auto": per task the smallest rung of core.auto.LADDER whose
                                # E_error <= [sweep] rtol (default 1e-6); nx is then 4·nmode
    [sweep]                     # optional: algorithm settings
    seeds = ["circle", "acorn", "peanut", "polygon"]
    perturbation = 0.01         # std of the Gaussian on the non-zero c modes of a warm start
    max_passes = 30
    deflate = false             # true: deflation passes after the neighbour passes

Every key is checked; an unknown one is an error naming it.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.auto import LADDER
from ..core.params import AXES, PARAM, PARAMETERS, Params
from ..core.seeds import SEED_NAMES
from ..core.solve import SOLVERS
from ..errors import GridError
from .io.store import config_diff, hash_config

DEFAULT_RTOL = 1e-6  # nmode = "auto" without rtol
# values one axis may hold, checked before the axis is built: 10⁶ is 8 MB of values and 50 000
# times the paper's longest axis; the grid's size (the product) has its own, overridable cap
# (sweep.limits.check_grid_size)
MAX_AXIS_VALUES = 1_000_000
LOG_AXES = tuple(q.name for q in PARAMETERS if q.axis and q.log)
INTEGER_AXES = tuple(q.name for q in PARAMETERS if q.axis and q.integer)


def _unknown_axis(axis: str) -> GridError:
    return GridError(f"unknown axis {axis!r}; choose from {', '.join(AXES)}")


def paper_default(axis: str) -> list[float]:
    """The paper's values of one axis (``Parameter.paper`` in ``core.params.PARAMETERS``).

    Parameters
    ----------
    axis : str
        One of ``AXES``.

    Returns
    -------
    list of float
        α = 2⁰…2¹⁰; C = C_total/2π with C_total = 0.3, 0.6, …, 6.0; κ0 = −6…6; ε, β and m their
        paper values.  A parameter the paper never swept (dbend, area) has none: its values
        must be given.
    """
    if axis not in AXES:
        raise _unknown_axis(axis)
    vals = PARAM[axis].paper
    if vals is None:
        raise GridError(f"axis {axis} has no default values (the paper never swept it): give them, e.g. --{axis} A:B:N")
    return [float(v) for v in vals]


def parse_axis(axis: str, spec) -> list[float]:
    """Values of one axis from a range string, a comma list, or a list of numbers.

    Parameters
    ----------
    axis : str
        One of ``AXES`` (the values' model domain is checked later, by ``Params``).
    spec : str or sequence of float
        ``START:STOP:COUNT[:log]``, ``v1,v2,…`` or a list of numbers.

    Returns
    -------
    list of float
        The values, snapped to 12 significant digits, finite, distinct and sorted.
    """
    if axis not in AXES:
        raise _unknown_axis(axis)
    integer = axis in INTEGER_AXES
    if isinstance(spec, (list, tuple)):
        if len(spec) > MAX_AXIS_VALUES:
            raise GridError(f"axis {axis}: {len(spec):,} values, above {MAX_AXIS_VALUES:,} per axis")
        if any(isinstance(v, (bool, str)) or not isinstance(v, (int, float)) for v in spec):
            raise GridError(f"axis {axis}: values must be numbers, got {spec!r}")
        vals = [float(v) for v in spec]
    elif isinstance(spec, (int, float)) and not isinstance(spec, bool):
        vals = [float(spec)]
    elif isinstance(spec, str):
        s = spec.strip()
        if len(s) > 100_000:  # a comma list this long holds more values than an axis may
            raise GridError(f"axis {axis}: the value list is {len(s):,} characters long; give a range START:STOP:COUNT")
        if ":" in s:
            parts = s.split(":")
            kind = "lin"
            if parts[-1] in ("log", "lin"):
                kind = parts.pop()
            if len(parts) != 3:
                raise GridError(f"axis {axis}: range must be START:STOP:COUNT[:log|lin], got {spec!r}")
            try:
                a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            except ValueError:
                raise GridError(f"axis {axis}: range must be START:STOP:COUNT[:log|lin], got {spec!r}") from None
            if n < 1:
                raise GridError(f"axis {axis}: range {spec!r} is empty (COUNT must be >= 1)")
            if n > MAX_AXIS_VALUES:  # before any array is built (a huge COUNT would allocate first)
                raise GridError(f"axis {axis}: COUNT {n:,} is above {MAX_AXIS_VALUES:,} values per axis")
            if not (math.isfinite(a) and math.isfinite(b)):  # before linspace, which would warn on inf
                raise GridError(f"axis {axis}: values must be finite")
            if kind == "log":
                if integer:
                    raise GridError(
                        f"axis {axis}: an integer parameter takes no log range (its values between integers mean "
                        f"nothing); give START:STOP:COUNT with integer steps or a list, e.g. 1,2"
                    )
                if a <= 0 or b <= 0:
                    raise GridError(f"axis {axis}: a log range needs START, STOP > 0, got {spec!r}")
                vals = list(np.geomspace(a, b, n)) if n > 1 else [a]
            else:
                vals = list(np.linspace(a, b, n)) if n > 1 else [a]
        else:
            try:
                vals = [float(v) for v in s.split(",") if v.strip()]
            except ValueError:
                raise GridError(f"axis {axis}: cannot read values {spec!r}") from None
    else:
        raise GridError(f"axis {axis}: cannot read values {spec!r}")
    # snap to 12 significant digits: geomspace(1, 1024, 11) gives 7.999999999999999 for 8,
    # which would make `--at alpha=8` and axis labels miss by an ulp
    vals = [float(f"{float(v):.12g}") for v in vals]
    if not vals:
        raise GridError(f"axis {axis}: no values")
    if any(not math.isfinite(v) for v in vals):
        raise GridError(f"axis {axis}: values must be finite")
    if len(set(vals)) != len(vals):
        raise GridError(f"axis {axis}: repeated values")
    if integer:
        bad = [v for v in vals if v != int(v)]
        if bad:
            raise GridError(f"axis {axis} is an integer parameter: {bad[0]:g} is not an integer")
    return sorted(vals)


@dataclass(frozen=True)
class SweepSettings:
    """How a sweep searches (seeds, perturbation, passes, solver, tolerances, resolution check); frozen, hashed."""

    seeds: tuple[str, ...] = SEED_NAMES
    perturbation: float = 0.01
    max_passes: int = 30
    solver: str = "newton"
    tol: float = 1e-8
    max_escapes: int = 2
    # two minima are one branch when N agrees, |ΔE| ≤ e_tol·max(1, |E|) and they are one state
    # modulo shift and reversal (core.distance.same_branch; energy is the pre-filter only).
    # Converged energies (KKT ≤ 1e-8) of one state agree to ~1e-12, but the grid breaks the
    # σ-shift symmetry slightly (aliasing), so copies of one branch pinned at different phases
    # differ by up to ~1e-6 relative at N_mode = 16; 1e-5 lets those through to the distance
    e_tol: float = 1e-5
    # resolution check: every branch whose smallest reduced-Hessian eigenvalue is below
    # verify_eig is re-solved from its own coefficients at verify_factor × N_mode.  Grid
    # pinning (aliasing) can make a state that is a saddle, or not stationary at all, in the
    # resolved problem look weakly stable at N_mode = 32: the N = 6 polygon at the Table
    # point has min_eig 2.6e-3 at N_mode = 32 and slides to N = 4 at 48, 64 and 96 modes.
    # Genuine minima measured at ε = 0.05 have min_eig ≳ 0.05, so 0.05 catches the suspects
    # (0 switches the check off).
    verify_eig: float = 0.05
    verify_factor: int = 2
    # after the neighbour passes' fixed point, deflation passes (sweep.strategy.Deflation)
    deflate: bool = False
    # --nmode auto: the target E_error of every task (None: the fixed N_mode of the params)
    rtol: float | None = None

    def __post_init__(self):
        if isinstance(self.seeds, str) or not isinstance(self.seeds, (tuple, list)):
            raise GridError(f"seeds must be a list of seed names, got {self.seeds!r}")
        bad = [str(s) for s in self.seeds if s not in SEED_NAMES]
        if bad or not self.seeds:
            raise GridError(f"unknown seed(s) {', '.join(bad) or '(none given)'}; choose from {', '.join(SEED_NAMES)}")
        object.__setattr__(self, "seeds", tuple(self.seeds))
        if self.solver not in SOLVERS:
            raise GridError(f"unknown solver {self.solver!r}; choose from {', '.join(SOLVERS)}")

        def number(name, lo, strict=False, integer=False):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            ok = ok and (v > lo if strict else v >= lo) and (not integer or int(v) == v)
            if not ok:
                kind = "an integer" if integer else "a number"
                raise GridError(f"{name} must be {kind} {'>' if strict else '>='} {lo:g}, got {v!r}")
            object.__setattr__(self, name, int(v) if integer else float(v))

        number("perturbation", 0)
        number("max_passes", 1, integer=True)
        number("tol", 0, strict=True)
        number("max_escapes", 0, integer=True)
        number("e_tol", 0)
        number("verify_eig", 0)
        number("verify_factor", 1, integer=True)
        if not isinstance(self.deflate, bool):
            raise GridError(f"deflate must be true or false, got {self.deflate!r}")
        if self.deflate and self.solver != "newton":
            raise GridError(f"deflate needs the newton solver, not {self.solver!r}")
        if self.rtol is not None:
            number("rtol", 0, strict=True)


@dataclass(frozen=True)
class Grid:
    """A 2-D parameter grid: two axes, their values, the fixed parameters (``base``) and the sweep settings."""

    x_axis: str
    y_axis: str
    x_values: tuple[float, ...]
    y_values: tuple[float, ...]
    base: Params  # the fixed parameters; the axis fields are overwritten per point
    settings: SweepSettings = field(default_factory=SweepSettings)
    name: str = ""

    def __post_init__(self):
        for a in (self.x_axis, self.y_axis):
            if a not in AXES:
                raise _unknown_axis(a)
        if self.x_axis == self.y_axis:
            raise GridError(f"the two axes must differ, got {self.x_axis} twice")
        # validate every point up front: a bad value fails before anything runs
        for xv in (self.x_values[0], self.x_values[-1]):
            for yv in (self.y_values[0], self.y_values[-1]):
                try:
                    self.params_at_values(xv, yv)
                except ValueError as e:
                    raise GridError(f"grid point {self.x_axis}={xv:g}, {self.y_axis}={yv:g}: {e}") from None

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.x_values), len(self.y_values)

    def params_at_values(self, xv: float, yv: float) -> Params:
        return replace(
            self.base, **{self.x_axis: _axis_value(self.x_axis, xv), self.y_axis: _axis_value(self.y_axis, yv)}
        )

    def params(self, i: int, j: int) -> Params:
        return self.params_at_values(self.x_values[i], self.y_values[j])

    def points(self):
        for i in range(len(self.x_values)):
            for j in range(len(self.y_values)):
                yield i, j

    def neighbours(self, i: int, j: int):
        """The 3×3 neighbourhood of (i, j) on the grid, without (i, j) itself.  Along an integer
        axis (the turning number m) there is none: a state of one m is no continuation of a
        state of another (the turning constraint ∮κ ds = 2πm cannot be reached by projection),
        so each value of m is its own line of 1-D continuation along the other axis."""
        nx, ny = self.shape
        steps_x = (0,) if self.x_axis in INTEGER_AXES else (-1, 0, 1)
        steps_y = (0,) if self.y_axis in INTEGER_AXES else (-1, 0, 1)
        for di in steps_x:
            for dj in steps_y:
                if (di or dj) and 0 <= i + di < nx and 0 <= j + dj < ny:
                    yield i + di, j + dj

    def config(self) -> dict:
        """Everything that determines the census (not the number of workers)."""
        base = self.base.to_dict()
        for a in (self.x_axis, self.y_axis):
            base.pop(a, None)  # an absent parameter (dbend = 0 placeholder) is not in the dict
        sweep = _sweep_config(self.settings)
        if self.settings.rtol is not None:
            base.update(nmode="auto", nx=None)  # the rung is per task, not configuration
        return {
            "x_axis": self.x_axis,
            "y_axis": self.y_axis,
            "x_values": [float(v) for v in self.x_values],
            "y_values": [float(v) for v in self.y_values],
            "fixed": base,
            "sweep": sweep,
            # the code version is part of the configuration: a store is never resumed by a
            # different loopsweep, whose solves could differ from the journalled ones
            "algorithm": 1,
            "loopsweep": __version__,
        }

    def config_hash(self) -> str:
        """The content hash of ``config()`` (``sweep.io.store.hash_config``)."""
        return hash_config(self.config())


# ---- growing a store --------------------------------------------------------------------
# A store may be rerun with another configuration when every task the old one ran is a task
# the new one could run with the same outcome.  Journal keys are content hashes of the
# point's parameters, the start and the source branch, and a solve depends on nothing else
# but the sweep's solver settings, so:
#   may change   sweep.max_passes (higher continues a run that stopped at the limit; lower
#                replays the journal and stops earlier) and the axis values x_values /
#                y_values as supersets of the stored ones (a finer or wider grid holding
#                every old point);
#   refused      everything else: the axes themselves, a fixed model parameter (alpha, beta,
#                eps, kappa0, m, C, nmode, nx, closure), the convention, the seeds, the
#                solver, tol, perturbation, max_escapes, e_tol, verify_eig, verify_factor,
#                the algorithm and the loopsweep version — and dropping an axis value.
# The census of a grown store is the one a fresh run of the new configuration gives: the
# passes are replayed from the start over the new grid and every task whose key is
# journalled is reused instead of solved.
GROWABLE_SWEEP = ("max_passes",)
GROWABLE_AXES = ("x_values", "y_values")


def compare_configs(stored: dict, config: dict) -> list[str]:
    """The differences between a store's configuration and this run's that forbid reusing it.

    Parameters
    ----------
    stored : dict
        The store's configuration (``Grid.config()`` of the run that wrote it).
    config : dict
        This run's.

    Returns
    -------
    list of str
        One short line per refused difference (see the rule above); empty if the store
        can grow into ``config`` (or they are equal).
    """
    a = {k: v for k, v in stored.items() if k not in GROWABLE_AXES}
    b = {k: v for k, v in config.items() if k not in GROWABLE_AXES}
    for d in (a, b):
        if isinstance(d.get("sweep"), dict):
            d["sweep"] = {k: v for k, v in d["sweep"].items() if k not in GROWABLE_SWEEP}
    out = config_diff(a, b)
    for k in GROWABLE_AXES:
        old, new = stored.get(k), config.get(k)
        if not (isinstance(old, list) and isinstance(new, list)):
            if old != new:
                out += config_diff({k: old}, {k: new})
            continue
        dropped = [v for v in old if v not in set(new)]
        if dropped:
            out.append(
                f"{k}: this run drops {len(dropped)} of the store's values (first {dropped[0]!r}); a store only grows"
            )
    return sorted(out)


def _sweep_config(s: SweepSettings) -> dict:
    """The sweep settings of ``Grid.config``; ``deflate`` only when on and ``rtol`` only when
    set, so a store written before the settings existed keeps its configuration hash.

    Parameters
    ----------
    s : SweepSettings

    Returns
    -------
    dict
    """
    d = {**asdict(s), "seeds": list(s.seeds)}
    if not d["deflate"]:
        del d["deflate"]
    if d["rtol"] is None:
        del d["rtol"]  # a fixed-N_mode grid's configuration (and hash) as before
    return d


def _axis_value(axis: str, v: float) -> float | int:
    """An axis value as its parameter's type (the turning number m is an int)."""
    return int(v) if axis in INTEGER_AXES else float(v)


PARAM_KEYS = tuple(PARAM)  # every row of the parameter table is a grid-file [params] key
SWEEP_KEYS = (
    "seeds",
    "perturbation",
    "max_passes",
    "solver",
    "tol",
    "max_escapes",
    "e_tol",
    "verify_eig",
    "verify_factor",
    "deflate",
    "rtol",
)


def builtin_grids() -> dict[str, Path]:
    """The grid files shipped in ``loopsweep/grids``.

    Returns
    -------
    dict
        {name (file stem): path}, sorted by name.
    """
    d = Path(__file__).resolve().parent.parent / "grids"
    return {p.stem: p for p in sorted(d.glob("*.toml"))}


def resolve_grid_path(name_or_path: str) -> Path:
    """A path (ends in .toml or names a folder) is a file; a bare name is a built-in grid
    first, then a file of that name — so a folder called 'demo' does not hide the demo.

    Parameters
    ----------
    name_or_path : str
        A built-in grid name or a path to a TOML grid file.

    Returns
    -------
    Path
        The grid file (GridError if there is none).
    """
    p = Path(name_or_path)
    grids = builtin_grids()
    is_path = p.suffix == ".toml" or "/" in name_or_path or "\\" in name_or_path
    if not is_path and name_or_path in grids:
        return grids[name_or_path]
    if p.is_file():
        return p
    if p.suffix == ".toml" or is_path:
        raise GridError(f"grid file {name_or_path} does not exist")
    raise GridError(f"no grid file {name_or_path!r} and no built-in grid of that name (built-in: {', '.join(grids)})")


def read_grid_file(path: str | Path) -> dict:
    """Parse and check a grid file (format in this module's docstring).

    Parameters
    ----------
    path : str or Path
        A TOML grid file.

    Returns
    -------
    dict
        {x, y, axes: {axis: values}, params: {}, sweep: {}, name}; GridError names any problem.
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise GridError(f"{path}: malformed TOML ({e})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise GridError(f"{path}: cannot read ({e})") from None
    unknown = set(doc) - {"grid", "axes", "params", "sweep"}
    if unknown:
        raise GridError(f"{path}: unknown section(s) {', '.join(sorted(unknown))}")
    g = doc.get("grid")
    if not isinstance(g, dict):
        raise GridError(f"{path}: missing [grid] section with x and y")
    unknown = set(g) - {"x", "y", "name"}
    if unknown:
        raise GridError(f"{path}: unknown key(s) in [grid]: {', '.join(sorted(unknown))}")
    if "x" not in g or "y" not in g:
        raise GridError(f"{path}: [grid] needs both x and y")
    out = {"x": g["x"], "y": g["y"], "name": g.get("name", path.stem), "axes": {}, "params": {}, "sweep": {}}
    for sec, keys in (("axes", AXES), ("params", PARAM_KEYS), ("sweep", SWEEP_KEYS)):
        d = doc.get(sec, {})
        if not isinstance(d, dict):
            raise GridError(f"{path}: [{sec}] must be a table")
        unknown = set(d) - set(keys)
        if unknown:
            raise GridError(f"{path}: unknown key(s) in [{sec}]: {', '.join(sorted(unknown))}")
        out[sec] = dict(d)
    for a, v in out["axes"].items():
        out["axes"][a] = parse_axis(a, v)
    if "seeds" in out["sweep"]:
        s = out["sweep"]["seeds"]
        if isinstance(s, str):
            s = [s]
        if not isinstance(s, list):
            raise GridError(f"{path}: [sweep] seeds must be a list of seed names, got {s!r}")
        out["sweep"]["seeds"] = tuple(s)
    return out


def make_grid(
    x: str, y: str, axes: dict | None = None, params: dict | None = None, sweep: dict | None = None, name: str = ""
) -> Grid:
    """Build a :class:`Grid`, with the paper's default values for an axis not given.

    Parameters
    ----------
    x, y : str
        The two axes (distinct, from ``AXES``).
    axes : dict, optional
        {axis: values or range spec}.
    params : dict, optional
        The fixed model parameters and resolution (``Params`` fields).
    sweep : dict, optional
        ``SweepSettings`` fields.
    name : str
        The grid's name (a grid file's stem), kept in the configuration.

    Returns
    -------
    Grid
        GridError (or ParamError) names any bad value.
    """
    for a in (x, y):
        if a not in AXES:
            raise _unknown_axis(a)
    if x == y:
        raise GridError(f"the two axes must differ, got {x} twice")
    axes = axes or {}
    for a in axes:
        if a not in (x, y):
            raise GridError(f"values given for axis {a!r}, which is not swept (the axes are {x} and {y})")
    xv = axes.get(x) or paper_default(x)
    yv = axes.get(y) or paper_default(y)
    params = dict(params or {})
    sweep = dict(sweep or {})
    if params.get("nmode") == "auto":
        # per task the ladder decides; the base carries its first rung as a placeholder
        if params.get("nx") is not None:
            raise GridError("nx cannot be given with nmode = 'auto' (every rung uses nx = 4·nmode)")
        params.update(nmode=LADDER[0], nx=4 * LADDER[0])
        if sweep.get("rtol") is None:
            sweep["rtol"] = DEFAULT_RTOL
    elif sweep.get("rtol") is not None:
        raise GridError("rtol needs nmode = 'auto' (a fixed nmode has no error target)")
    for a in (x, y):  # placeholders, overwritten per point
        params[a] = _axis_value(a, {"x": xv, "y": yv}["x" if a == x else "y"][0])
    try:
        base = Params(**params)
    except TypeError as e:
        raise GridError(str(e)) from None
    except ValueError as e:
        raise GridError(str(e)) from None
    try:
        settings = SweepSettings(**sweep)
    except TypeError as e:
        raise GridError(str(e)) from None
    except ValueError as e:
        if isinstance(e, GridError):
            raise
        raise GridError(str(e)) from None
    return Grid(x, y, tuple(xv), tuple(yv), base, settings, name)
