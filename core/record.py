"""The result record: every field loopsweep records about a solve, declared once.

``FIELDS`` is the one declaration of the columns of a result: the attempt journal's and the
branch table's Parquet columns (``sweep.io.store`` builds both Arrow schemas from it), the
keys of ``Solution.summary`` and of ``loopsweep solve --json``, the summary of a state file
(``sweep.io.statefile`` checks its types by it), and the null row of an attempt that raised.
Each ``Field`` says

    name      the column / key
    kind      'real' (float64), 'int' (int32), 'str', 'bool' or 'reals' (a list of float64)
    text      what it is, with its unit or range
    where     which of SUMMARY, JSON, STATE (a state file's summary), BRANCH (the branch
              table) and JOURNAL (the attempt journal) hold it
    nullable  a value may be missing (null; NaN in a summary): False only for values every
              written row has
    required  every results file and journal part loopsweep ever wrote has it and its readers
              cannot do without it: a file lacking it is refused; any other column a file
              lacks reads as null
    empty     its value in an attempt that raised (nothing computed): None but for the flags
              and counters
    get       how it is read off a ``Solution`` (None: the sweep fills it from the task or the
              census)

The parameter columns are the rows of ``core.params.PARAMETERS`` and the energy columns (and
the branch table's fractions ``f_<part>``) the names of ``core.energy.PARTS``, so a new
parameter or energy term is a new column without a line here; any other new column is one
``Field`` below with its ``get`` (``area_enclosed`` is one: its Field and its function), and
every table, key list, reader and the null row follow.  A store written before a column existed
reads it as null (``sweep.io.store.conform``); ``params_of`` takes a null parameter as its
default.  ``describe`` lists the record, one line per field.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .energy import PARTS
from .params import PARAMETERS, Params, from_row
from .result import Info, Result
from .spectral import ops
from .stability import EIG_REL

SUMMARY, JSON, STATE, BRANCH, JOURNAL = "summary", "json", "state", "branch", "journal"
PLACES = (SUMMARY, JSON, STATE, BRANCH, JOURNAL)
KINDS = ("real", "int", "str", "bool", "reals")
# the parts of the paper's energy: every results file of every format version has their columns
# (required); a part a later energy term adds reads as null from a file written before it
PAPER_PARTS = ("E_bend", "E_well", "E_interface", "E_metric")
# the resolution a solve ran at (``--nmode auto`` picks it): also in a solve's summary
RESOLUTION = ("nmode", "nx")


class Solved(Protocol):
    """What a field reads from a solve (``core.solve.Solution``)."""

    params: Params
    result: Result
    stable: bool
    min_eig: float
    escapes: int
    info: Info
    wall_s: float
    solver: str


@dataclass(frozen=True)
class Field:
    """One column of the result record (the module docstring says what each attribute is)."""

    name: str
    kind: str
    text: str
    where: frozenset[str]
    nullable: bool = True
    required: bool = False
    empty: Any = None
    get: Callable[[Solved], Any] | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"field {self.name}: unknown kind {self.kind!r}")  # pragma: no cover
        if not self.where <= set(PLACES):
            bad = sorted(self.where - set(PLACES))
            raise ValueError(f"field {self.name}: unknown place(s) {bad}")  # pragma: no cover


def _at(*places: str) -> frozenset[str]:
    return frozenset(places)


_EVERYWHERE = _at(SUMMARY, JSON, STATE, BRANCH, JOURNAL)
_TABLES = _at(BRANCH, JOURNAL)
_NAN = float("nan")


def _real(v: Any) -> float:
    """A float, NaN for a value not computed."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return _NAN


def _int(v: Any) -> int | None:
    return None if v is None else int(v)


def _solved(s: Solved) -> bool:
    return bool(s.result.success) and bool(np.all(np.isfinite(s.result.x)))


def _coef(k: int) -> Callable[[Solved], list[float] | None]:
    """The coefficients of field k (0 h, 1 κ, 2 c) of a converged state; None otherwise."""

    def get(s: Solved) -> list[float] | None:
        if not _solved(s):
            return None
        nc = s.params.n_coef
        return np.asarray(s.result.x[k * nc : (k + 1) * nc], float).tolist()

    return get


def _part(name: str) -> Callable[[Solved], float]:
    return lambda s: _real(s.result.energies.get(name))


def _flag(key: str) -> Callable[[Solved], bool]:
    return lambda s: bool(s.info.get(key, False))


def _number(key: str) -> Callable[[Solved], float]:
    return lambda s: _real(s.info.get(key))


def _refined(attr: str) -> Callable[[Solved], Any]:
    """One attribute of the certificate re-checked at a finer resolution (``core.solve.Refined``);
    None where it was not re-checked."""

    def get(s: Solved) -> Any:
        r = getattr(s, "refined", None)
        return None if r is None else getattr(r, attr)

    return get


def _eig_scale(s: Solved) -> float:
    """The certificate's Hessian scale max|diag ∇²L| (its tolerance eig_tol over EIG_REL)."""
    return _real(s.info.get("eig_tol")) / EIG_REL


def _param(name: str) -> Callable[[Solved], Any]:
    return lambda s: getattr(s.params, name)


def area_enclosed(x: np.ndarray, p: Params) -> float:
    """A/π = (1/2π)∮(x dy − y dx) of the curve reconstructed from the state x, from its tangent
    (u, v) = h(cos θ, sin θ), θ = ∫κh dσ, on the quadrature grid: with x̂ₖ = ûₖ/(ik), A = ∮x v dσ =
    (4π/m²) Σₖ Im(ûₖ v̂ₖ*)/k by Parseval — the trapezoid rule of a smooth periodic integrand
    (the same value to 1e-15 on 4096 points for the paper's states).

    Parameters
    ----------
    x : ndarray
        State [ĥ, κ̂, ĉ] at ``p.nmode``.
    p : Params
        Its parameters (``closure`` on: an open curve encloses nothing, NaN).

    Returns
    -------
    float
    """
    if not p.closure or not np.all(np.isfinite(x)):
        return _NAN
    o = ops(p.nmode, p.nx)
    h, k = x[: 2 * o.nc].reshape(2, o.nc) @ o.BT
    m = h.size
    q = np.fft.rfft(k * h)
    n = np.arange(1, q.size - (m % 2 == 0))  # the Nyquist mode left out
    dq = np.zeros_like(q)
    dq[n] = q[n] / (1j * n)
    per = np.fft.irfft(dq, m)
    theta = per - per[0] + q[0].real / m * o.sigma  # θ(0) = 0
    u, v = np.fft.rfft(h * np.cos(theta)), np.fft.rfft(h * np.sin(theta))
    return float(4.0 / m**2 * np.sum((u[n] * np.conj(v[n])).imag / n))


def _area_enclosed(s: Solved) -> float:
    """``area_enclosed`` of a converged solve (NaN, like the coefficients, for any other)."""
    return area_enclosed(s.result.x, s.params) if _solved(s) else _NAN


def area_of_row(row: Any) -> float | None:
    """``area_enclosed`` of a stored branch row, from its coefficients and parameters (None for a
    row without coefficients or with an open curve).  The branch table derives the column here,
    once per branch, rather than every attempt of the journal computing it (~70 µs each, ~0.3 s
    of CPU over the paper census's 4000 attempts for 413 branches).

    Parameters
    ----------
    row : mapping
        A branch row: ``coef_h``, ``coef_k`` and the parameter columns.

    Returns
    -------
    float or None
    """
    h, k = row.get("coef_h"), row.get("coef_k")
    if h is None or k is None:
        return None
    p = from_row(row)
    a = area_enclosed(np.concatenate([np.asarray(h, float), np.asarray(k, float), np.zeros(p.n_coef)]), p)
    return None if math.isnan(a) else a


def params_of(row: Any) -> Params:
    """The :class:`Params` of a row of either table (``core.params.from_row``): one value per row
    of the parameter table; a null or missing value is its default only for a parameter that is
    absent at its default (a file that predates ``dbend``/``area``) and for nx (4·nmode); any
    other missing parameter is an error, never a silent default.

    Parameters
    ----------
    row : mapping
        A branch-table or journal row (a dict, or a pandas row).

    Returns
    -------
    Params
    """
    return from_row(row)


def fraction_name(part: str) -> str:
    """The branch table's column of a part's share of E: ``E_bend`` → ``f_bend``.

    Parameters
    ----------
    part : str
        A name in ``core.energy.PARTS``.

    Returns
    -------
    str
    """
    return "f_" + part.removeprefix("E_")


_PARAM_KIND = {"real": "real", "int": "int", "str": "str", "bool": "bool", "real?": "real"}


def _parameter_fields() -> list[Field]:
    out = []
    for q in PARAMETERS:
        where = _TABLES | (_at(SUMMARY, JSON, STATE) if q.name in RESOLUTION else frozenset())
        out.append(
            Field(
                q.name,
                _PARAM_KIND[q.kind],
                q.text + ("; null: its default (so in a file written before the column existed)" if q.absent else ""),
                where,
                nullable=q.kind == "real?" or q.absent,
                required=not q.absent,
                get=_param(q.name),
            )
        )
    return out


FIELDS: tuple[Field, ...] = (
    Field("task_key", "str", "content hash of (point, start, source branch): the journal's key", _at(JOURNAL),
          nullable=False, required=True),
    # -- the grid point ------------------------------------------------------------------------
    Field("point_id", "str", "content hash of the point's parameters", _TABLES, nullable=False, required=True),
    Field("i", "int", "grid index along the x axis", _TABLES, nullable=False, required=True),
    Field("j", "int", "grid index along the y axis", _TABLES, nullable=False, required=True),
    Field("x_value", "real", "the x axis's value at the point", _TABLES, nullable=False, required=True),
    Field("y_value", "real", "the y axis's value at the point", _TABLES, nullable=False, required=True),
    *_parameter_fields(),
    # -- the branch (census) -------------------------------------------------------------------
    Field("branch", "int", "rank by E at the point (0: the ground state)", _at(BRANCH), nullable=False,
          required=True),
    Field("branch_uid", "str", "the branch's id", _at(BRANCH), nullable=False, required=True),
    Field("is_ground_state", "bool", "the lowest-E branch at its point", _at(BRANCH), nullable=False, required=True),
    Field("stability", "str", "'minimum' (the table holds certified minima only)", _at(BRANCH)),
    *(
        Field(fraction_name(k), "real", f"{k}/E", _at(BRANCH))
        for k in PARTS
    ),
    # -- the solved state ----------------------------------------------------------------------
    Field("N", "int", "interface count (null: not classified)", _EVERYWHERE, required=True,
          get=lambda s: _int(s.info.get("N"))),
    Field("morphology", "str", "shape name, from N alone", _EVERYWHERE,
          get=lambda s: None if s.info.get("morphology") is None else str(s.info.get("morphology"))),
    Field("E", "real", "free energy (nondimensional)", _EVERYWHERE, required=True, get=_part("E")),
    *(
        Field(k, "real", f"the {k.removeprefix('E_')} term of E", _EVERYWHERE, required=k in PAPER_PARTS,
              get=_part(k))
        for k in PARTS
    ),
    Field("kkt", "real", "KKT residual ‖P(∇E − Jᵀλ)‖∞", _EVERYWHERE, get=lambda s: _real(s.result.kkt)),
    Field("kkt_shift", "real", "|(∇E − Jᵀλ)·t̂|, the residual along the σ-shift (grid pinning force)",
          _EVERYWHERE, get=lambda s: _real(s.result.kkt_shift)),
    Field("max_residual", "real", "‖g(x)‖∞, the constraint residual", _EVERYWHERE,
          get=lambda s: _real(s.result.max_residual)),
    Field("min_eig", "real", "smallest reduced-Hessian eigenvalue (the certificate)", _EVERYWHERE, required=True,
          get=lambda s: _real(s.min_eig)),
    Field("stable", "bool", "a certified minimum", _EVERYWHERE, nullable=False, required=True, empty=False,
          get=lambda s: bool(s.stable and s.result.success)),
    Field("eig_scale", "real", "the certificate's Hessian scale max|diag ∇²L| (its tolerances are relative to it)",
          _EVERYWHERE, get=_eig_scale),
    Field("stable_at_refined", "bool", "the minimum's certificate re-checked at twice N_mode (core.solve.refine_"
          "certificate): true confirmed there, false a saddle or gone there; null: not re-checked (min_eig not "
          "small, core.solve.needs_refinement)", _EVERYWHERE, get=_refined("stable")),
    Field("refined_status", "str", "outcome of that re-check (confirmed, saddle, moved, failed)",
          _at(SUMMARY, JSON, STATE), get=_refined("status")),
    Field("refined_nmode", "int", "N_mode of that re-check", _at(SUMMARY, JSON, STATE), get=_refined("nmode")),
    Field("refined_min_eig", "real", "min_eig at the re-check's resolution", _at(SUMMARY, JSON, STATE),
          get=lambda s: _real(_refined("min_eig")(s))),
    Field("self_intersect", "bool", "the curve crosses itself", _at(SUMMARY, STATE, BRANCH, JOURNAL),
          nullable=False, required=True, empty=False, get=_flag("self_intersect")),
    Field("under_resolved", "bool", "coefficient tail above TAIL_TOL", _EVERYWHERE, nullable=False, empty=False,
          get=_flag("under_resolved")),
    Field("tail_ratio", "real", "coefficient-tail ratio (resolution indicator)", _EVERYWHERE,
          get=_number("tail_ratio")),
    Field("E_error", "real", "relative discretisation error of E (core.errorest)", _EVERYWHERE,
          get=_number("E_error")),
    Field("aliased", "bool", "below the 3/2 rule, or the σ-shift symmetry measurably broken", _EVERYWHERE,
          nullable=False, empty=False, get=_flag("aliased")),
    Field("marginal", "bool", "stable, with a negative eigenvalue within the tolerance", _EVERYWHERE,
          nullable=False, empty=False, get=_flag("marginal")),
    Field("area_enclosed", "real", "enclosed area / π, ½∮(x dy − y dx)/π of the closed curve, counted with its "
          "winding (converged states with closure): compare the parameter area; a branch's is derived from its "
          "coefficients (record.area_of_row), so the journal holds none", _at(SUMMARY, JSON, STATE, BRANCH),
          get=_area_enclosed),
    *(
        Field(f"coef_{v}", "reals", f"Fourier coefficients of {sym} [a0, a1..aN, b1..bN] (converged states)",
              _TABLES, required=True, get=_coef(k))
        for k, (v, sym) in enumerate((("h", "h"), ("k", "κ"), ("c", "c")))
    ),
    Field("solver", "str", "the solver's name", _TABLES),
    Field("iterations", "int", "iterations of the last minimisation", _EVERYWHERE, nullable=False, empty=0,
          get=lambda s: int(s.result.nit)),
    Field("escapes", "int", "saddle escapes", _EVERYWHERE, nullable=False, empty=0, get=lambda s: int(s.escapes)),
    Field("wall_s", "real", "wall time of the solve, s (--nmode auto: every rung, its error estimates and the "
          "re-check)", _EVERYWHERE, nullable=False, empty=0.0, get=lambda s: float(s.wall_s)),
    Field("rungs", "reals", "--nmode auto: every N_mode solved at, in order (null: a fixed N_mode)", _EVERYWHERE,
          get=lambda s: [float(n) for n in getattr(s, "rungs", ())] or None),
    Field("status", "str", "outcome (core.result.Status, or rtol_not_met, or error)", _EVERYWHERE, nullable=False,
          required=True, get=lambda s: str(s.result.status)),
    # -- how it was found --------------------------------------------------------------------------
    Field("found_by", "str", "seed:NAME, neighbour, deflation or verify", _TABLES, nullable=False, required=True),
    Field("source_i", "int", "grid index i of the branch a warm start came from", _TABLES),
    Field("source_j", "int", "grid index j of the branch a warm start came from", _TABLES),
    Field("source_uid", "str", "uid of the branch a warm start came from", _TABLES),
    Field("pass", "int", "the pass that solved it", _TABLES, nullable=False),
    # -- the resolution check (census) ---------------------------------------------------------
    Field("verify_nmode", "int", "N_mode of the re-solve", _at(BRANCH)),
    Field("verify_status", "str", "outcome of the re-solve (confirmed, moved, saddle, failed)", _at(BRANCH)),
    Field("verify_N", "int", "N after the re-solve", _at(BRANCH)),
    Field("verify_E", "real", "E after the re-solve", _at(BRANCH)),
    Field("verify_min_eig", "real", "min_eig after the re-solve", _at(BRANCH)),
    Field("message", "str", "the solver's detail", _at(JOURNAL)),
)  # fmt: skip
FIELD = {f.name: f for f in FIELDS}
_FIELDS_AT = {place: tuple(f for f in FIELDS if place in f.where) for place in PLACES}
# the (name, get) pairs ``values`` reads, per place (a solve's row is built ~4000 times a census)
_GETTERS_AT = {place: tuple((f.name, f.get) for f in fs if f.get is not None) for place, fs in _FIELDS_AT.items()}
PARAMETER_NAMES = frozenset(q.name for q in PARAMETERS)


def fields(place: str) -> tuple[Field, ...]:
    """The fields of one place, in record order.

    Parameters
    ----------
    place : str
        One of ``PLACES``.

    Returns
    -------
    tuple of Field
    """
    try:
        return _FIELDS_AT[place]
    except KeyError:
        raise ValueError(f"unknown place {place!r}; one of {', '.join(PLACES)}") from None


def names(place: str) -> tuple[str, ...]:
    """The column names (keys) of one place, in record order.

    Parameters
    ----------
    place : str
        One of ``PLACES``.

    Returns
    -------
    tuple of str
    """
    return tuple(f.name for f in fields(place))


def required(place: str) -> tuple[str, ...]:
    """The columns of ``place`` a file must have (``Field.required``).

    Parameters
    ----------
    place : str
        BRANCH or JOURNAL.

    Returns
    -------
    tuple of str
    """
    return tuple(f.name for f in fields(place) if f.required)


def values(sol: Solved, place: str) -> dict[str, Any]:
    """The fields of ``place`` read off a solve (the fields with a ``get``), in record order.

    A real that was not computed is NaN here (``nulls`` makes it None for a table).

    Parameters
    ----------
    sol : Solution
        The solve.
    place : str
        One of ``PLACES``.

    Returns
    -------
    dict
    """
    getters = _GETTERS_AT.get(place)
    if getters is None:
        fields(place)  # raises: an unknown place
    return {name: get(sol) for name, get in getters or ()}


def empty(place: str) -> dict[str, Any]:
    """The solve's fields of ``place`` for an attempt that raised: ``Field.empty`` each (the
    parameters, which the task knows, left out).

    Parameters
    ----------
    place : str
        BRANCH or JOURNAL.

    Returns
    -------
    dict
    """
    return {f.name: f.empty for f in fields(place) if f.get is not None and f.name not in PARAMETER_NAMES}


def nulls(row: dict[str, Any]) -> dict[str, Any]:
    """The row with NaN as None (a null in a table): 'not computed' is a null, never NaN.

    Parameters
    ----------
    row : dict

    Returns
    -------
    dict
    """
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}


def fractions(row: dict[str, Any]) -> dict[str, float | None]:
    """The branch table's part fractions ``f_<part>`` = part/E of a row (None where E is 0 or
    a value is missing).

    Parameters
    ----------
    row : dict
        A row with E and the ``PARTS`` columns.

    Returns
    -------
    dict
    """
    E = row.get("E")
    return {fraction_name(k): (row[k] / E if E and row.get(k) is not None else None) for k in PARTS}


def check_value(f: Field, v: Any) -> str | None:
    """None if ``v`` is a value of field ``f`` (a null included where nullable), else what it is
    not.

    Parameters
    ----------
    f : Field
    v : Any

    Returns
    -------
    str or None
        "a number", "an integer", "true or false", "a string" or "a list of numbers".
    """
    if v is None:
        return None
    if f.kind == "real":
        ok = isinstance(v, (int, float)) and not isinstance(v, bool)
        return None if ok else "a number"
    if f.kind == "int":
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and float(v).is_integer()
        return None if ok else "an integer"
    if f.kind == "bool":
        return None if isinstance(v, bool) else "true or false"
    if f.kind == "str":
        return None if isinstance(v, str) else "a string"
    ok = isinstance(v, list) and all(isinstance(q, (int, float)) and not isinstance(q, bool) for q in v)
    return None if ok else "a list of numbers"


def describe(place: str | None = None) -> Iterable[str]:
    """One line per field: name, kind, places, meaning (for documentation).

    Parameters
    ----------
    place : str, optional
        Only this place's fields.

    Yields
    ------
    str
    """
    for f in fields(place) if place else FIELDS:
        kind = f.kind + ("" if f.nullable else ", never null") + (", required" if f.required else "")
        yield f"{f.name} ({kind}; {', '.join(p for p in PLACES if p in f.where)}): {f.text}"
