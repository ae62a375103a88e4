"""The parameter table and the frozen parameters object built from it.

``PARAMETERS`` is the one declaration of every parameter of a minimisation problem: its name,
TeX symbol, words for ``--help``, default, domain (the only validator), whether it is a model
parameter or a discretisation choice, whether it can be a grid axis (and on which scale), which
energy convention scales it, the paper's values along an axis, and how the envelope theorem
obtains dE/dp.  ``Params`` (a frozen dataclass, one typed field per row) validates itself by
the table on construction, with a message naming the bad value
(``loopsweep.errors.ParamError``, a ``ValueError``); the CLI's options, the grid axes and grid-file
keys, the store's columns, the figures' labels and ``boundaries`` all read the table.

Energy convention (SPEC §2): ``equations`` uses the paper's formulas
E_bend = ½∫b(c)(κ−κ0 c)² h dσ and E_metric = β/2 ∫(h−1)² dσ; ``table`` drops both ½ factors,
which is what the paper's Table 1 fits.  The two are related by
E_table(α) = 2·E_equations(α/2), so they place the same shapes at α a factor 2 apart.

Two parameters extend the paper's model (Sohn, Tseng, Li, Voigt & Lowengrub, "Dynamics of
multicomponent vesicles in a viscous fluid", J. Comput. Phys. 229 (2010); the paper's outlook):
``dbend`` = Δb, a composition-dependent bending modulus b(c) = 1 + Δb·c (0: the paper's model),
and ``area`` = A/π, a prescribed enclosed area relative to the rest-length circle's π (None: no
area constraint).  Both are *absent* at their defaults: ``Params.to_dict`` leaves them out, so
every content hash (point ids, task keys, grid configurations) of the paper's model is the one
it was before they existed, and stores written then resume.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

from ..errors import ParamError

CONVENTIONS = ("equations", "table")
# Largest magnitude accepted for α, β and κ0.  The energy's terms scale as α, β and κ0²; beyond
# 1e6 (κ0² = 1e12) they differ from the O(1) geometric terms by more than twelve orders of
# magnitude, so double precision no longer resolves a minimum (and κ0 ~ 1e154 overflows E to
# inf).  The paper's planes use α ≤ 1024, β = 20, |κ0| ≤ 6; the flow checks use β = 1e5.
# β is the exception: a stiff metric drives h − 1 ~ tension/β to zero, so E_metric ~ 1/β
# shrinks instead of growing, and β = 1e8 converges to the β = 20 shape
# (tests/test_hardcases.py); up to 1e10, h − 1 stays six orders above h's round-off.
MAX_MAGNITUDE = 1e6
MAX_BETA = 1e10
# Δb: b(c) = 1 + Δb·c must stay positive on c ∈ [0, 1] (Δb > −1); above 1e3 the c-rich phase is
# a thousand times stiffer than the c-poor one and its bending energy dominates every other term
MAX_DBEND = 1e3
# area = A/π: a closed curve of length L encloses at most L²/4π, and h ≈ 1 gives L ≈ 2π, so the
# rest-length circle's A/π = 1 is the natural top; up to 4 allows a stretched (h ≈ 2) circle.
# Below 0.05 the curve must fold to a sliver far beyond the metric's reach.
AREA_RANGE = (0.05, 4.0)
LARGE_NMODE = 1024  # above this a single Hessian is > 7·10⁷ entries (sweep.limits.check_grid_size)


def default_nx(nmode: int) -> int:
    """Quadrature points when none are given: 4·N_mode (the paper's 128 at N_mode = 32, 256 at 64).

    Parameters
    ----------
    nmode : int
        Fourier modes per field.

    Returns
    -------
    int
        4·nmode, above the 3/2 de-aliasing rule (3·N_mode) with a margin for the quartic and
        non-polynomial integrands (W(c)h, (∂σc)²/h, cos θ).
    """
    return 4 * int(nmode)


def _np(*names: str) -> tuple[Any, ...]:
    """NumPy's scalar types ``numpy.<name>`` if NumPy is loaded, else none.

    A NumPy value cannot exist before NumPy is imported, so the domains below accept NumPy
    scalars as they did with ``import numpy`` here, while the parameter table stays importable
    without NumPy (every command's ``--help`` reads it; NumPy is ~0.1-0.2 s of a 0.3 s budget).
    """
    np = sys.modules.get("numpy")
    return tuple(getattr(np, n) for n in names) if np is not None else ()


# ---- domains: each returns the canonical value or raises ParamError naming the problem ----------
def _real(name: str, v: Any) -> float:
    real = isinstance(v, (int, float)) or isinstance(v, _np("integer", "floating"))
    if not real or isinstance(v, (bool, *_np("bool_"))):
        raise ParamError(f"{name} must be a finite number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ParamError(f"{name} must be a finite number, got {v!r}")
    return v


def _positive(top: float) -> Callable[[str, Any], float]:
    def check(name: str, v: Any) -> float:
        v = _real(name, v)
        if v <= 0:
            raise ParamError(f"{name} must be > 0, got {v:g}")
        if v > top:
            raise ParamError(
                f"{name}={v:g} is beyond the supported range |{name}| <= {top:g} "
                "(the energy's terms would differ by more than double precision resolves)"
            )
        return v

    return check


def _any_real(top: float) -> Callable[[str, Any], float]:
    def check(name: str, v: Any) -> float:
        v = _real(name, v)
        if abs(v) > top:
            raise ParamError(
                f"{name}={v:g} is beyond the supported range |{name}| <= {top:g} "
                "(the energy's terms would differ by more than double precision resolves)"
            )
        return v

    return check


def _coverage(name: str, v: Any) -> float:
    v = _real(name, v)
    if not 0.0 < v < 1.0:
        raise ParamError(f"{name} must lie in (0, 1), got {v:g}")
    return v


def _dbend(name: str, v: Any) -> float:
    v = _real(name, v)
    if not -1.0 < v <= MAX_DBEND:
        raise ParamError(
            f"{name} must lie in (-1, {MAX_DBEND:g}] (the bending modulus 1 + {name}·c must stay positive), got {v:g}"
        )
    return v


def _area(name: str, v: Any) -> float | None:
    if v is None:
        return None
    v = _real(name, v)
    lo, hi = AREA_RANGE
    if not lo <= v <= hi:
        raise ParamError(f"{name} (enclosed area / π) must lie in [{lo:g}, {hi:g}], got {v:g}")
    return v


def _integer(name: str, v: Any, lo: int | None = None, nonzero: bool = False, what: str = "an integer") -> int:
    ok = isinstance(v, (int, float, *_np("integer", "floating"))) and not isinstance(v, (bool, *_np("bool_")))
    ok = ok and math.isfinite(float(v)) and int(v) == v
    if ok and lo is not None:
        ok = int(v) >= lo
    if ok and nonzero:
        ok = int(v) != 0
    if not ok:
        raise ParamError(f"{name} must be {what}, got {v!r}")
    return int(v)


def _turning(name: str, v: Any) -> int:
    return _integer(name, v, nonzero=True, what="a non-zero integer (turning number)")


def _nmode(name: str, v: Any) -> int:
    return _integer(name, v, lo=3, what="an integer >= 3")


def _convention(name: str, v: Any) -> str:
    if not isinstance(v, str) or v not in CONVENTIONS:
        raise ParamError(f"{name} must be one of {', '.join(CONVENTIONS)}, got {v!r}")
    return v


def _flag(name: str, v: Any) -> bool:
    if not isinstance(v, (bool, *_np("bool_"))):
        raise ParamError(f"{name} must be true or false, got {v!r}")
    return bool(v)


@dataclass(frozen=True)
class Parameter:
    """One row of the parameter table.

    name        the ``Params`` field, CLI option (``--name``), grid-file key and store column
    symbol      TeX, for figure labels
    text        words for ``--help`` and error messages
    default     the value when none is given
    check       the domain: ``check(name, value)`` returns the canonical value or raises ParamError
    kind        'real', 'int', 'str', 'bool' or 'real?' (a real or None): the store column's type
    model       a parameter of the model (False: a discretisation or formulation choice)
    axis        can be a grid axis
    log         a log-scaled axis by default (and in figures)
    integer     an integer axis (never log-spaced: 'm' would be meaningless between integers)
    scaled      the convention multiplies its term ('table' drops a ½): β and the bending prefactor
    paper       the paper's values along an axis (None: none given in the paper)
    envelope    how dE/dp is obtained along a branch (``core.envelope``): 'exact' (an analytic
                partial derivative of L at fixed state), 'multiplier' (minus the multiplier of the
                constraint it fixes) or None (not continuous: no boundary tracing along it)
    absent      a default that means "not in the model": left out of ``Params.to_dict`` (and so of
                every content hash) while it holds
    """

    name: str
    symbol: str
    text: str
    default: Any
    check: Callable[[str, Any], Any]
    kind: str = "real"
    model: bool = True
    axis: bool = True
    log: bool = False
    integer: bool = False
    scaled: bool = False
    paper: tuple | None = None
    envelope: str | None = "exact"
    absent: bool = False


def _paper_C() -> tuple:
    # C = C_total/2π with C_total = 0.3, 0.6, …, 6.0 (SPEC §8)
    return tuple(round(0.3 * k, 10) / (2 * math.pi) for k in range(1, 21))


PARAMETERS: tuple[Parameter, ...] = (
    Parameter(
        "alpha", r"\alpha", "mixing strength α", 64.0, _positive(MAX_MAGNITUDE),
        log=True, paper=tuple(2.0**k for k in range(11)),
    ),
    Parameter(
        "beta", r"\beta", "stretching stiffness β", 20.0, _positive(MAX_BETA),
        scaled=True, paper=(5.0, 10.0, 20.0, 40.0, 80.0),
    ),
    Parameter(
        "eps", r"\varepsilon", "interface width ε (> 0)", 0.05, _positive(math.inf),
        paper=(0.02, 0.05, 0.1, 0.15, 0.2),
    ),
    Parameter(
        "kappa0", r"\kappa_0", "spontaneous-curvature coupling κ0", 3.0, _any_real(MAX_MAGNITUDE),
        paper=tuple(float(k) for k in range(-6, 7)),
    ),
    Parameter(
        "m", "m", "turning number (non-zero integer)", 1, _turning,
        kind="int", integer=True, paper=(1.0, 2.0), envelope=None,
    ),
    Parameter(
        "C", "C", "total coverage C = (1/2π)∫c h dσ, in (0, 1)", 0.43, _coverage,
        paper=_paper_C(), envelope="multiplier",
    ),
    Parameter(
        "dbend", r"\Delta b", "bending-modulus contrast Δb: b(c) = 1 + Δb·c (> -1; 0: the paper's model)",
        0.0, _dbend, absent=True, paper=None,
    ),
    Parameter(
        "area", "A/\\pi", "prescribed enclosed area A/π (rest-length circle: 1); unset: no area constraint",
        None, _area, kind="real?", absent=True, envelope="multiplier",
    ),
    Parameter(
        "nmode", "N_{mode}", "Fourier modes per field (N_mode)", 32, _nmode,
        kind="int", model=False, axis=False, envelope=None,
    ),
    Parameter(
        "nx", "N_x", "quadrature points (≥ 2·nmode + 2; default 4·nmode)", None, _nmode,
        kind="int", model=False, axis=False, envelope=None,
    ),
    Parameter(
        "convention", "", "energy convention: 'equations' (the paper's formulas) or 'table' (its Table 1)",
        "equations", _convention, kind="str", model=False, axis=False, envelope=None,
    ),
    Parameter(
        "closure", "", "impose the closure pair (true) or only turning + mass (false)", True, _flag,
        kind="bool", model=False, axis=False, envelope=None,
    ),
)  # fmt: skip
PARAM = {q.name: q for q in PARAMETERS}
AXES = tuple(q.name for q in PARAMETERS if q.axis)  # every parameter that can be a grid axis
MODEL = tuple(q.name for q in PARAMETERS if q.model)  # the model's parameters (no discretisation)


@dataclass(frozen=True)
class Params:
    """Nondimensional model parameters plus discretisation: one typed field per row of
    ``PARAMETERS`` (whose ``text`` says what each is), validated by the table on construction.

    nx = None (the default) means 4·N_mode (``default_nx``), so an instance always holds an int.
    """

    alpha: float = PARAM["alpha"].default
    beta: float = PARAM["beta"].default
    eps: float = PARAM["eps"].default
    kappa0: float = PARAM["kappa0"].default
    m: int = PARAM["m"].default
    C: float = PARAM["C"].default
    dbend: float = PARAM["dbend"].default
    area: float | None = PARAM["area"].default
    nmode: int = PARAM["nmode"].default
    nx: int = None  # type: ignore[assignment]
    convention: str = PARAM["convention"].default
    closure: bool = PARAM["closure"].default

    def __post_init__(self) -> None:
        # convention first: a bad one is named before any number is looked at
        order = ["convention"] + [q.name for q in PARAMETERS if q.name not in ("convention", "nx")]
        for name in order:
            object.__setattr__(self, name, PARAM[name].check(name, getattr(self, name)))
        if self.nx is None:
            object.__setattr__(self, "nx", default_nx(self.nmode))
        nx = self.nx
        ok = isinstance(nx, (int, float, *_np("integer"))) and not isinstance(nx, (bool, *_np("bool_")))
        if not ok or int(nx) != nx or nx < 2 * self.nmode + 2:
            raise ParamError(
                f"nx must be an integer >= 2*nmode+2 = {2 * self.nmode + 2} for nmode={self.nmode}, got {nx!r}"
            )
        object.__setattr__(self, "nx", int(nx))
        if self.area is not None:
            # the shoelace area of a curve that is not closed, or that winds m ≠ 1 times, is not
            # an enclosed area
            if not self.closure:
                raise ParamError("area needs the closure constraint (an open curve encloses no area)")
            if self.m != 1:
                raise ParamError(f"area needs turning number m = 1 (m = {self.m} winds the curve over itself)")

    # -- derived -------------------------------------------------------------------
    @property
    def bend_factor(self) -> float:
        """Prefactor f_b of ∫b(c)(κ−κ0c)²h dσ: ½ ('equations', eq. bend) or 1 ('table')."""
        return 0.5 if self.convention == "equations" else 1.0

    @property
    def metric_factor(self) -> float:
        """Prefactor f_m of ∫(h−1)² dσ: β/2 ('equations', eq. E_metric) or β ('table')."""
        return 0.5 * self.beta if self.convention == "equations" else self.beta

    @property
    def dealiased(self) -> bool:
        """nx ≥ 3·N_mode (the 3/2 rule on the 2·N_mode-wide spectrum): products of two fields are
        integrated without aliasing.  Below it the discrete problem can break the σ-shift
        symmetry visibly (solutions are then flagged ``aliased``)."""
        return self.nx >= 3 * self.nmode

    @property
    def constraint_names(self) -> tuple[str, ...]:
        """The equality constraints, in the order of g: turning, mass, then with closure the
        closure pair, then with ``area`` the enclosed area."""
        names: tuple[str, ...] = ("turning", "mass")
        if self.closure:
            names += ("closure_x", "closure_y")
        if self.area is not None:
            names += ("area",)
        return names

    @property
    def n_constraints(self) -> int:
        """Number of equality constraints (``constraint_names``): 4 with closure, 2 without, one
        more with ``area``."""
        return len(self.constraint_names)

    @property
    def n_coef(self) -> int:
        """Coefficients per field, 2·N_mode + 1."""
        return 2 * self.nmode + 1

    def model_text(self) -> str:
        """The model's parameters as ``name=value`` words in the table's order (an absent one —
        dbend 0, no area — left out), e.g. ``alpha=64 beta=20 eps=0.05 kappa0=3 m=1 C=0.43``.

        Returns
        -------
        str
        """
        d = self.to_dict()
        return " ".join(f"{q.name}={d[q.name]:g}" for q in PARAMETERS if q.model and q.name in d)

    def with_(self, **changes) -> Params:
        """A copy with some fields changed (validated again); pass nx=None for 4·nmode.

        Parameters
        ----------
        **changes
            Field values.

        Returns
        -------
        Params
        """
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as a plain dict (``from_dict`` inverts it), without the parameters that are
        absent at their default (``Parameter.absent``): the dict — and every hash of it — of a
        paper-model point is the one it was before those parameters existed.

        Returns
        -------
        dict
        """
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        for q in PARAMETERS:
            if q.absent and d[q.name] == q.default:
                del d[q.name]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Params:
        """Params from a dict of fields as ``to_dict`` writes it: a parameter absent at its default
        (dbend, area) or nx may be missing; any other missing key, or an unknown one, raises
        ``ParamError``.

        Parameters
        ----------
        d : dict
            Field values.

        Returns
        -------
        Params
        """
        unknown = set(d) - set(PARAM)
        if unknown:
            raise ParamError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
        # a file's parameters name every one that is not absent at its default: a missing one
        # (a hand-edited state file without alpha) is an error, never a silent default
        missing = [q.name for q in PARAMETERS if q.name not in d and not q.absent and q.name != "nx"]
        if missing:
            raise ParamError(f"missing parameter(s): {', '.join(missing)}")
        return cls(**d)


def _is_null(v: Any) -> bool:
    return v is None or ((isinstance(v, float) or isinstance(v, _np("floating"))) and math.isnan(v))


def from_row(row: Any) -> Params:
    """The ``Params`` of a stored row (a branch-table or journal row, a mapping or a pandas Series).

    Every row of the table is read by its ``kind``; a parameter the row lacks, or holds as null,
    takes its default when it is ``absent`` at that default (a store written before ``dbend`` and
    ``area`` existed has no such columns), and is an error otherwise.

    Parameters
    ----------
    row : mapping
        Column values.

    Returns
    -------
    Params
        ParamError names a missing or bad value.
    """
    d: dict[str, Any] = {}
    for q in PARAMETERS:
        v = row[q.name] if q.name in row else None
        if _is_null(v):
            if q.absent or q.name == "nx":
                continue
            raise ParamError(f"{q.name} is missing")
        if q.kind == "int":
            v = _integer(q.name, v)
        elif q.kind in ("real", "real?"):
            v = _real(q.name, v)
        elif q.kind == "str":
            v = str(v)
        elif q.kind == "bool":
            v = _flag(q.name, v)
        d[q.name] = v
    return Params(**d)


def _check_table() -> None:
    """The table and the dataclass name the same parameters in the same order."""
    names = tuple(f.name for f in fields(Params))
    if names != tuple(PARAM):
        raise RuntimeError(f"Params fields {names} differ from PARAMETERS {tuple(PARAM)}")  # pragma: no cover


_check_table()
