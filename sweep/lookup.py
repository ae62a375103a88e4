"""Naming grid values: ``--at alpha=1024,C=0.43`` and ``--cut alpha=256,1024``.

One parser (:func:`parse_pairs`) and one matcher (:func:`match_value`), used by
``plot --cut``, ``show --at`` and ``flow --from --at``.  A value written with few digits
names the grid value equal to it to the digits written and within 1 %; anything that names
no grid value, or more than one, raises :class:`~loopsweep.errors.GridValueError` naming
the grid.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import GridValueError
from .plane import Plane, cut_axes

AT_REL_TOL = 0.01  # a value written with few digits still names a grid value only within 1 %


def match_value(axis: str, text: str, values) -> int:
    """Index of the grid value named by ``text``.

    A value v names a grid value u when u equals v to the digits written *and* lies within
    1 % of it (|u − v| ≤ 0.01·|v|): "0.43" names 0.4297 (C_total/2π grids print rounded),
    "64" names 63.99999999999999, but "0.5" does not name 0.4775 (which rounds to 0.5 at
    one digit, yet is 4.5 % off).  A value in e-notation names u within 1e-6 relative; any
    value names a grid value equal to it within 1e-9.

    Parameters
    ----------
    axis : str
        The axis name (for messages).
    text : str
        The value as the user wrote it.
    values : sequence of float
        The grid values.

    Returns
    -------
    int
        The index into ``values``.

    Raises
    ------
    GridValueError
        If ``text`` is not a finite number, or matches no grid value or more than one.
    """
    try:
        v = float(text)
    except ValueError:
        raise GridValueError(f"{axis}={text!r} is not a number") from None
    if not math.isfinite(v):
        raise GridValueError(f"{axis}={text!r} is not a finite number")
    vals = [float(u) for u in values]
    if not vals:
        raise GridValueError(f"{axis}={text}: the store has no {axis} values yet (no branch has been stored)")
    exact = [k for k, u in enumerate(vals) if abs(u - v) <= 1e-9 * max(1.0, abs(u))]
    if len(exact) == 1:
        return exact[0]
    t = text.strip().lower()
    if "e" in t:
        cand = [k for k, u in enumerate(vals) if abs(u - v) <= 1e-6 * max(1.0, abs(u))]
    else:
        d = len(t.split(".", 1)[1]) if "." in t else 0
        half = 0.5 * 10.0**-d * (1 + 1e-9)
        rel = AT_REL_TOL * abs(v) * (1 + 1e-9)
        cand = [k for k, u in enumerate(vals) if abs(u - v) <= min(half, rel)]
    grid = ", ".join(f"{u:.4g}" for u in vals)
    if not cand:
        raise GridValueError(f"{axis}={text} is not a grid value (the {axis} grid: {grid})")
    if len(cand) > 1:
        raise GridValueError(
            f"{axis}={text} is ambiguous (matches {', '.join(f'{vals[k]:.6g}' for k in cand)}); give more digits"
        )
    return cand[0]


def parse_pairs(spec: str, what: str) -> list[tuple[str, str]]:
    """[(name, text)] of ``NAME=V[,V..][,NAME=V..]``.

    Parameters
    ----------
    spec : str
        The option's value; a bare value continues the previous name (``alpha=128,256``).
    what : str
        The option (for messages), e.g. ``"--at"``.

    Returns
    -------
    list of (str, str)
        Names and value texts, in order (the texts are matched by :func:`match_value`).

    Raises
    ------
    GridValueError
        If the first item has no ``=`` or nothing is given.
    """
    out: list[tuple[str, str]] = []
    for part in spec.split(","):
        part = part.strip()
        if not part:
            continue
        if "=" not in part:
            if out:  # a comma list of values for the previous name: alpha=128,256
                out.append((out[-1][0], part))
                continue
            raise GridValueError(f"{what} must look like NAME=VALUE[,NAME=VALUE], got {spec!r}")
        k, v = part.split("=", 1)
        out.append((k.strip(), v.strip()))
    if not out:
        raise GridValueError(f"{what} is empty")
    return out


def cut_indices(pl: Plane, cuts: tuple[str, ...]) -> list[int] | None:
    """Indices on the across axis (:func:`~loopsweep.sweep.plane.cut_axes`) named by ``--cut`` values.

    Parameters
    ----------
    pl : Plane
    cuts : tuple of str
        The ``--cut`` values (each ``AXIS=V[,V..]``).

    Returns
    -------
    list of int or None
        The indices, without repeats, in the order named; None when no cut is given.

    Raises
    ------
    GridValueError
        If a cut names the wrong axis or a value that is not a grid value.
    """
    if not cuts:
        return None
    along, across = cut_axes(pl)
    vals = pl.xv if across == pl.x_axis else pl.yv
    idx: list[int] = []
    for spec in cuts:
        for name, val in parse_pairs(spec, "--cut"):
            if name != across:
                raise GridValueError(
                    f"--cut {name}=...: the cuts of this store are at fixed {across} "
                    f"(E against {along}); use --cut {across}=VALUE"
                )
            k = match_value(across, val, vals)
            if k not in idx:
                idx.append(k)
    return idx


def grid_point(pl: Plane, spec: str, source: str) -> tuple[int, int]:
    """The grid point (i, j) named by ``--at X=V,Y=V`` on a store's plane.

    A fixed parameter may be named too, at its value.

    Parameters
    ----------
    pl : Plane
    spec : str
        The ``--at`` value.
    source : str
        The store's path (for messages).

    Returns
    -------
    (int, int)

    Raises
    ------
    GridValueError
        If a name is repeated, not an axis, a fixed parameter at another value, an axis is
        missing, or a value names no grid value.
    """
    got: dict[str, int] = {}
    for name, val in parse_pairs(spec, "--at"):
        if name in got:
            raise GridValueError(f"--at names {name} twice")
        if name == pl.x_axis:
            got[name] = match_value(name, val, pl.xv)
        elif name == pl.y_axis:
            got[name] = match_value(name, val, pl.yv)
        elif name in pl.fixed and name not in ("convention", "closure"):
            try:
                ok = abs(float(val) - float(pl.fixed[name])) <= 1e-9 * max(1.0, abs(float(pl.fixed[name])))
            except ValueError:
                ok = False
            if not ok:
                raise GridValueError(f"--at {name}={val}: {name} is fixed at {pl.fixed[name]:g} in {source}")
        else:
            raise GridValueError(
                f"--at {name}=...: {name} is not an axis of {source} (its axes: {pl.x_axis}, {pl.y_axis})"
            )
    for a in (pl.x_axis, pl.y_axis):
        if a not in got:
            raise GridValueError(f"--at must give both axes of {source}: {pl.x_axis}=V,{pl.y_axis}=V (missing {a})")
    return got[pl.x_axis], got[pl.y_axis]


def rows_at(df, spec: str, names: tuple[str, ...]) -> np.ndarray:
    """Which rows of a branch table lie at the parameter point ``--at NAME=V,...``.

    Each value names one of the column's stored values (:func:`match_value`).

    Parameters
    ----------
    df : pandas.DataFrame
        A branch table.
    spec : str
        The ``--at`` value.
    names : tuple of str
        The parameters that may be named (columns of ``df``).

    Returns
    -------
    numpy.ndarray
        Boolean mask over the rows.

    Raises
    ------
    GridValueError
        If a name is repeated or not one of ``names``, a value is not a number or names no
        stored value.
    """
    pairs = parse_pairs(spec, "--at")
    for n, (k, v) in enumerate(pairs):
        if any(k == other for other, _ in pairs[:n]):
            raise GridValueError(f"--at names {k} twice")
        if k not in names:
            raise GridValueError(f"--at: unknown parameter {k!r}; use {', '.join(names)}")
        try:
            float(v)
        except ValueError:
            raise GridValueError(f"--at: {k} must be a number, got {v!r}") from None
    mask = np.ones(len(df), bool)
    for k, text in pairs:
        col = df[k].to_numpy(float)
        values = np.unique(col)
        mask &= col == values[match_value(k, text, values)]
    return mask
