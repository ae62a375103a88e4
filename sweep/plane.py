"""The data model the figures read: a results store's grid, its ground states, boundaries and census.

Pure numpy/pandas (no matplotlib): everything a figure draws from a store is computed here,
so that it can be tested, and used by other tools, without drawing.

Conventions.  A grid cell (i, j) is the point (x_values[i], y_values[j]); arrays returned
here are indexed [i, j] the same way.  Plot coordinates are the parameter values, except
that α is drawn on a log₂ axis (coordinate log₂ α).  Cell edges lie half-way (in plot
coordinates) between neighbouring grid values; the outer edges half a spacing beyond the
last value.  A phase boundary is a cell edge whose two cells both have a ground state and
their ground-state N differ; its kind is the pair (N_low, N_high).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import record
from ..core.energy import PARTS
from ..core.params import PARAMETERS, Params
from ..core.sharp import boundary_C, boundary_C_bend, boundary_C_stretched, energy_sharp
from ..core.terms import W
from ..errors import FigureError, ParamError

LOG2_AXES = tuple(q.name for q in PARAMETERS if q.axis and q.log)  # drawn as log₂ (the table's log axes)
DEFAULT_ALPHA_CUTS = (128.0, 256.0, 512.0, 1024.0)
COEF_COLUMNS = ("coef_h", "coef_k", "coef_c")
ENERGY_COLUMNS = ("E", *PARTS)  # E and one part per energy term
UNCONFIRMED = ("moved", "saddle", "failed")
# the columns the figures need: a store lacking one is refused with its name (the record's
# required columns, core.record; any other column a store lacks reads as null)
NEEDED_COLUMNS = list(record.required(record.BRANCH))


def axis_coord(axis: str, values) -> np.ndarray:
    """Plot coordinates of grid values.

    Parameters
    ----------
    axis : str
        The axis name; α (``LOG2_AXES``) is drawn as log₂ α when every value is positive.
    values : array_like
        The grid values.

    Returns
    -------
    numpy.ndarray
        The coordinates, float.
    """
    v = np.asarray(values, float)
    if axis in LOG2_AXES and np.all(v > 0):
        return np.log2(v)
    return v


def cell_edges(t: np.ndarray) -> np.ndarray:
    """Edges between sorted plot coordinates.

    Parameters
    ----------
    t : numpy.ndarray
        Sorted plot coordinates (``axis_coord``).

    Returns
    -------
    numpy.ndarray
        ``len(t) + 1`` edges: the midpoints, and half a spacing beyond each end.
    """
    t = np.asarray(t, float)
    if t.size == 1:
        h = 0.5 if t[0] == 0 else 0.5 * max(abs(t[0]) * 0.2, 1e-3)
        return np.array([t[0] - h, t[0] + h])
    mid = 0.5 * (t[1:] + t[:-1])
    return np.concatenate([[t[0] - (mid[0] - t[0])], mid, [t[-1] + (t[-1] - mid[-1])]])


@dataclass(frozen=True)
class Segment:
    """One phase-boundary segment: the edge between cells a and b (grid indices)."""

    kind: tuple[int, int]
    a: tuple[int, int]
    b: tuple[int, int]
    p0: tuple[float, float]
    p1: tuple[float, float]


@dataclass
class Plane:
    """A results store's grid and its ground states (built by :func:`plane`)."""

    df: object
    meta: dict
    x_axis: str
    y_axis: str
    xv: np.ndarray
    yv: np.ndarray
    fixed: dict
    ground: np.ndarray  # (nx, ny) ground-state N, -1 where the point has no branch
    ground_idx: dict  # (i, j) -> DataFrame index label of the ground-state row
    complete: bool

    @property
    def shape(self):
        return len(self.xv), len(self.yv)

    @property
    def xt(self):
        return axis_coord(self.x_axis, self.xv)

    @property
    def yt(self):
        return axis_coord(self.y_axis, self.yv)

    @property
    def xe(self):
        return cell_edges(self.xt)

    @property
    def ye(self):
        return cell_edges(self.yt)

    def ground_row(self, i: int, j: int):
        k = self.ground_idx.get((i, j))
        return None if k is None else self.df.loc[k]

    def rows_at(self, i: int, j: int):
        d = self.df
        return d[(d["i"] == i) & (d["j"] == j)]


def plane(df, meta: dict) -> Plane:
    """The grid and its ground states.

    Parameters
    ----------
    df : pandas.DataFrame
        The store's branch table (``read_results``).
    meta : dict
        The store's provenance (its grid: x_axis, y_axis, x_values, y_values; config.fixed).

    Returns
    -------
    Plane

    Raises
    ------
    FigureError
        If the metadata lacks its grid, the grid is empty, or a row lies outside the grid
        or cannot be drawn (:func:`check_rows`).
    """
    try:
        xa, ya = meta["x_axis"], meta["y_axis"]
        xv = np.asarray(meta["x_values"], float)
        yv = np.asarray(meta["y_values"], float)
    except (KeyError, TypeError, ValueError):
        raise FigureError("the store's metadata lacks its grid (x_axis, y_axis, x_values, y_values)") from None
    if xv.ndim != 1 or yv.ndim != 1 or xv.size == 0 or yv.size == 0:
        raise FigureError("the store's metadata has an empty grid")
    nx, ny = xv.size, yv.size
    if len(df):
        if df["i"].min() < 0 or df["i"].max() >= nx or df["j"].min() < 0 or df["j"].max() >= ny:
            raise FigureError(f"the store has rows outside its {nx} × {ny} grid")
        check_rows(df, xa, ya, xv, yv)
    ground = np.full((nx, ny), -1, int)
    gidx: dict = {}
    g = df[df["is_ground_state"].astype(bool)]
    if len(g):
        g = g.sort_values("E", kind="stable")
        for idx, i, j, N in zip(g.index, g["i"].to_numpy(), g["j"].to_numpy(), g["N"].to_numpy(), strict=True):
            key = (int(i), int(j))
            if key not in gidx:
                gidx[key] = idx
                ground[key] = int(N)
    fixed = dict((meta.get("config") or {}).get("fixed") or {})
    return Plane(df, meta, xa, ya, xv, yv, fixed, ground, gidx, bool(meta.get("complete", False)))


def check_rows(df, x_axis: str, y_axis: str, xv, yv) -> None:
    """Refuse rows that cannot be drawn (no loopsweep run writes one).

    Parameters
    ----------
    df : pandas.DataFrame
        The branch table.
    x_axis, y_axis : str
        The grid's axes, to name a row by its grid point.
    xv, yv : array_like
        The grid values.

    Raises
    ------
    FigureError
        Naming the first row (by its grid point and branch) whose coefficient lists do not
        hold 2·N_mode + 1 values each, or whose E, E parts or coefficients are not finite.  A
        part null in every row (a term the store predates) is set to 0 instead, in place.
    """
    n = len(df)
    want = 2 * df["nmode"].to_numpy(float) + 1 if "nmode" in df.columns else None

    def where(k: int) -> str:
        r = df.iloc[k]
        try:
            txt = f"{x_axis}={xv[int(r['i'])]:.6g}, {y_axis}={yv[int(r['j'])]:.6g}"
        except (KeyError, TypeError, ValueError, IndexError):
            txt = f"row {k}"
        extra = []
        for name in ("branch", "N"):
            try:
                extra.append(f"{name} {int(r[name])}" if name == "branch" else f"N={int(r[name])}")
            except (KeyError, TypeError, ValueError):
                pass
        return txt + (f" ({', '.join(extra)})" if extra else "")

    for col in COEF_COLUMNS:
        if col not in df.columns:
            continue
        vals = df[col].to_numpy(object)
        size = np.array([-1 if v is None else len(v) for v in vals])
        if want is not None:
            bad = np.flatnonzero(size != want)
            if bad.size:
                k = int(bad[0])
                got = "no" if size[k] < 0 else str(size[k])
                raise FigureError(
                    f"corrupt row at {where(k)}: {col} has {got} coefficients, expected "
                    f"{want[k]:.0f} (2·nmode+1 for nmode={df['nmode'].iloc[k]})"
                )
        fin = np.array([size[k] >= 0 and bool(np.all(np.isfinite(np.asarray(vals[k], float)))) for k in range(n)])
        if not fin.all():
            raise FigureError(f"corrupt row at {where(int(np.flatnonzero(~fin)[0]))}: non-finite {col} coefficients")
    for col in ENERGY_COLUMNS:
        if col not in df.columns:
            continue
        v = df[col].to_numpy(float)
        if col not in record.PAPER_PARTS and col != "E" and n and np.all(np.isnan(v)):
            # the part of a term the store predates (null in every row): not in the model that
            # wrote it, so it contributed nothing
            df[col] = 0.0
            continue
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            k = int(bad[0])
            raise FigureError(f"corrupt row at {where(k)}: {col} = {v[k]:g}")


def boundaries(pl: Plane) -> list[Segment]:
    """The phase boundaries: every cell edge where the ground-state N changes.

    Parameters
    ----------
    pl : Plane

    Returns
    -------
    list of Segment
        One per edge whose two cells both have a ground state and whose ground-state N differ.
    """
    nx, ny = pl.shape
    xe, ye, G = pl.xe, pl.ye, pl.ground
    out = []
    for i in range(nx):
        for j in range(ny):
            a = G[i, j]
            if a < 0:
                continue
            if i + 1 < nx and G[i + 1, j] >= 0 and G[i + 1, j] != a:
                b = G[i + 1, j]
                out.append(
                    Segment(
                        (min(a, b), max(a, b)),
                        (i, j),
                        (i + 1, j),
                        (float(xe[i + 1]), float(ye[j])),
                        (float(xe[i + 1]), float(ye[j + 1])),
                    )
                )
            if j + 1 < ny and G[i, j + 1] >= 0 and G[i, j + 1] != a:
                b = G[i, j + 1]
                out.append(
                    Segment(
                        (min(a, b), max(a, b)),
                        (i, j),
                        (i, j + 1),
                        (float(xe[i]), float(ye[j + 1])),
                        (float(xe[i + 1]), float(ye[j + 1])),
                    )
                )
    return out


def ground_array(pl: Plane, fn) -> np.ndarray:
    """A value of the ground state in every cell.

    Parameters
    ----------
    pl : Plane
    fn : callable
        Row (pandas Series) -> float.

    Returns
    -------
    numpy.ndarray
        (nx, ny), NaN where the point has no ground state.
    """
    A = np.full(pl.shape, np.nan)
    for (i, j), idx in pl.ground_idx.items():
        A[i, j] = fn(pl.df.loc[idx])
    return A


def census_arrays(pl: Plane) -> dict:
    """The branch census, per N.

    Parameters
    ----------
    pl : Plane

    Returns
    -------
    dict
        N -> (nx, ny) int array: 0 no minimum, 1 metastable, 2 ground state, 3 metastable
        at the store's N_mode but not confirmed by the sweep's resolution check (re-solved
        at 2× the modes it moved to another state, was a saddle, or failed — a grid-pinning
        artifact).
    """
    df = pl.df
    has_verify = "verify_status" in df.columns
    out = {}
    for N in sorted(int(n) for n in df["N"].unique()):
        A = np.zeros(pl.shape, int)
        sub = df[df["N"] == N]
        for (i, j), g in sub.groupby(["i", "j"]):
            bad = has_verify and g["verify_status"].isin(UNCONFIRMED).all()
            A[int(i), int(j)] = 3 if bad else 1
        A[pl.ground == N] = 2
        out[N] = A
    return out


def found_by_deflation(pl: Plane) -> dict:
    """Where the branch census holds branches that only the deflation pass found.

    Parameters
    ----------
    pl : Plane

    Returns
    -------
    dict
        N -> (nx, ny) bool array: some branch of that N at the point has ``found_by =
        "deflation"`` (no seed or neighbour start reached it first); empty when the store has
        no such branch (or no ``found_by`` column).
    """
    df = pl.df
    if "found_by" not in df.columns:
        return {}
    sub = df[df["found_by"].astype(str) == "deflation"]
    out = {}
    for N, g in sub.groupby("N"):
        A = np.zeros(pl.shape, bool)
        A[g["i"].astype(int).to_numpy(), g["j"].astype(int).to_numpy()] = True
        out[int(N)] = A
    return out


def cut_axes(pl: Plane) -> tuple[str, str]:
    """(along, across) of the energy cuts: E is drawn against ``along`` (C when C is swept)
    at fixed values of ``across``.

    Parameters
    ----------
    pl : Plane

    Returns
    -------
    tuple of str
    """
    along = "C" if "C" in (pl.x_axis, pl.y_axis) else pl.y_axis
    across = pl.x_axis if along == pl.y_axis else pl.y_axis
    return along, across


def default_cuts(pl: Plane) -> list[int]:
    """Indices on the across axis: α = 128, 256, 512, 1024 where present, else ≤ 4 spread values.

    Parameters
    ----------
    pl : Plane

    Returns
    -------
    list of int
    """
    _, across = cut_axes(pl)
    vals = pl.xv if across == pl.x_axis else pl.yv
    if across == "alpha":
        idx = [k for a in DEFAULT_ALPHA_CUTS for k, v in enumerate(vals) if abs(v - a) <= 1e-6 * a]
        if idx:
            return idx
    n = len(vals)
    if n <= 4:
        return list(range(n))
    return sorted({int(round(t)) for t in np.linspace(0, n - 1, 4)})


def state_x(row) -> np.ndarray:
    """The state vector [coef_h, coef_k, coef_c] of a branch row.

    Parameters
    ----------
    row : mapping
        A branch row of the store.

    Returns
    -------
    ndarray
    """
    return np.concatenate(
        [np.asarray(row["coef_h"], float), np.asarray(row["coef_k"], float), np.asarray(row["coef_c"], float)]
    )


def row_params(row) -> Params:
    """The :class:`Params` of a branch row: one value per row of the parameter table, a null
    (a column the store predates, or a parameter left unset) meaning its default.

    Parameters
    ----------
    row : mapping
        A branch row of the store.

    Returns
    -------
    Params
    """
    return record.params_of(row)


@dataclass
class ShowState:
    """One state to show: its parameters, coefficients, N, energy parts and a note."""

    params: object  # Params
    x: np.ndarray
    N: int
    parts: dict  # E, E_bend, E_well, E_interface, E_metric
    note: str = ""  # e.g. "saddle", "self-intersecting", "seed peanut"


def states_at(pl: Plane, i: int, j: int, branch_N: int | None = None) -> list[ShowState]:
    """The stored branches at one grid point.

    Parameters
    ----------
    pl : Plane
    i, j : int
        The grid point.
    branch_N : int, optional
        Only the branches with this N.

    Returns
    -------
    list of ShowState
        Ordered by N then E.
    """
    rows = pl.rows_at(i, j)
    if branch_N is not None:
        rows = rows[rows["N"] == branch_N]
    rows = rows.sort_values(["N", "E"], kind="stable")
    out = []
    for _, r in rows.iterrows():
        notes = []
        if bool(r["is_ground_state"]):
            notes.append("ground state")
        if bool(r["self_intersect"]):
            notes.append("self-intersecting")
        if str(r.get("verify_status", "")) in UNCONFIRMED:
            notes.append(f"not confirmed at 2× N_mode: {r['verify_status']}")
        out.append(
            ShowState(
                row_params(r), state_x(r), int(r["N"]), {k: float(r[k]) for k in ENERGY_COLUMNS}, ", ".join(notes)
            )
        )
    return out


def admissible_ground(df):
    """The branch table with the ground state taken among branches that do not self-intersect.

    A self-intersecting curve is a minimum of the model's energy but not a physical filament
    (the model has no self-avoidance).  This moves ``is_ground_state`` at every point to its
    lowest-E branch whose curve does not cross itself; a point whose every branch crosses
    itself is left without a ground state (drawn as "no minimum").

    Parameters
    ----------
    df : pandas.DataFrame
        A branch table (columns i, j, E, self_intersect, is_ground_state).

    Returns
    -------
    pandas.DataFrame
        A copy, ``is_ground_state`` replaced (the ``branch`` ranks are left as stored).
    """
    out = df.copy()
    ok = out[~out["self_intersect"].astype(bool)]
    first = ok.sort_values(["i", "j", "E"], kind="stable").groupby(["i", "j"]).head(1).index
    out["is_ground_state"] = out.index.isin(first)
    return out


# ---- refined boundaries (a boundaries file, issue 13) ---------------------------------------
GROUND_KINDS = ("crossing", "stability_limit")


@dataclass
class Located:
    """The refined phase boundaries of a plane, in plot coordinates (built by :func:`refined_boundaries`)."""

    links: dict  # (N_lo, N_hi) -> list of ((x0, y0), (x1, y1)): the curves through the located points
    points: dict  # (N_lo, N_hi) -> {"crossing": (n, 2) array, "stability_limit": (n, 2) array}
    steps: list[Segment]  # the cell-edge segments of the pairs not refined (drawn as before)
    refined: set  # {(a, b)}: the grid pairs whose boundary was located


def _plot_xy(pl: Plane, x, y) -> tuple[float, float]:
    tx = float(np.log2(x)) if pl.x_axis in LOG2_AXES and np.all(pl.xv > 0) else float(x)
    ty = float(np.log2(y)) if pl.y_axis in LOG2_AXES and np.all(pl.yv > 0) else float(y)
    return tx, ty


def _finite(v) -> bool:
    try:
        return v is not None and bool(np.isfinite(float(v)))
    except (TypeError, ValueError):
        return False


def _pair(r) -> tuple[tuple[int, int], tuple[int, int]]:
    return (int(r["i_a"]), int(r["j_a"])), (int(r["i_b"]), int(r["j_b"]))


def _sides(i: int, j: int):
    """The four grid segments around the plaquette with lower-left grid point (i, j), in order
    bottom, right, top, left (each as (a, b), a the lower index along its axis)."""
    return (
        ((i, j), (i + 1, j)),
        ((i + 1, j), (i + 1, j + 1)),
        ((i, j + 1), (i + 1, j + 1)),
        ((i, j), (i, j + 1)),
    )


def _perimeter(i: int, j: int, pts: dict) -> list:
    """The located points on the four sides of the plaquette with lower-left grid point (i, j), in
    order around it (counter-clockwise: bottom and right sides forwards, top and left backwards),
    each as (key, (x, y))."""
    out = []
    for n, side in enumerate(_sides(i, j)):
        along = 0 if n in (0, 2) else 1  # bottom and top run along x, right and left along y
        out.extend(sorted(pts.get(side, ()), key=lambda kp: kp[1][along], reverse=n >= 2))
    return out


def _match(keys: list) -> list | None:
    """Pairs of positions of ``keys`` (points in order around a plaquette) that join every point to a
    neighbour of the same key, or None if they cannot all be joined so.

    Two points adjacent around the plaquette with the same key (N_lo, N_hi) bound one arc of a single
    phase, so the link between them cuts that phase off without crossing any other link; removing
    them leaves the same situation, so pairs are taken greedily."""
    left = list(range(len(keys)))
    pairs = []
    while len(left) >= 2:
        n = len(left)
        k = next((k for k in range(n) if keys[left[k]] == keys[left[(k + 1) % n]]), None)
        if k is None:
            return None
        a, b = left[k], left[(k + 1) % n]
        pairs.append((a, b))
        left = [q for q in left if q not in (a, b)]
    return pairs if not left else None


def _links(pl: Plane, pts: dict, steps: dict) -> list:
    """Curves through located points: per plaquette of four grid points, join its located points.

    ``pts``: (a, b) -> the located points on the grid segment a–b, a list of (key, (x, y)) (or one
    such pair); ``steps``: (a, b) -> key of boundary segments drawn as cell-edge steps (they end at
    the plaquette's centre, the cell corner).  A segment can hold several points: a phase the grid
    misses lies between them (a sliver).  Four points of one key (a saddle): the pairing of
    adjacent sides that is shorter; otherwise, when every point can be joined to a neighbour around
    the plaquette of the same key (:func:`_match`: a boundary, or the two sides of a sliver, passing
    through), straight links; otherwise (a junction of kinds, or a step): every located point is
    joined to the centre (with a step) or to the mean of the located points.  A point on a segment
    at the plane's border also gets a stub to the border, along the cell edge it replaces.
    Returns a list of (key, p0, p1).
    """
    pts = {s: (v if isinstance(v, list) else [v]) for s, v in pts.items()}
    nx, ny = pl.shape
    xe, ye = pl.xe, pl.ye
    out = []
    for i in range(nx - 1):
        for j in range(ny - 1):
            here = _perimeter(i, j, pts)
            if not here:
                continue
            st = [s for s in _sides(i, j) if s in steps]
            keys = [k for k, _ in here]
            P = [np.asarray(p, float) for _, p in here]
            if not st and len(here) == 4 and len(set(keys)) == 1:
                d01 = np.hypot(*(P[0] - P[1])) + np.hypot(*(P[2] - P[3]))
                d03 = np.hypot(*(P[0] - P[3])) + np.hypot(*(P[1] - P[2]))
                pairs = ((0, 1), (2, 3)) if d01 <= d03 else ((0, 3), (1, 2))
                out.extend((keys[0], tuple(P[a]), tuple(P[b])) for a, b in pairs)
                continue
            pairs = None if st else _match(keys)
            if pairs:
                out.extend((keys[a], tuple(P[a]), tuple(P[b])) for a, b in pairs)
                continue
            if len(here) + len(st) < 2:
                continue
            J = np.array([xe[i + 1], ye[j + 1]]) if st else np.mean(P, axis=0)
            out.extend((k, tuple(p), tuple(J)) for k, p in zip(keys, P, strict=True))
    for (a, b), located in pts.items():
        for k, p in located:
            if a[1] == b[1]:  # along x: the replaced edge is vertical; border stubs at j = 0, ny − 1
                ends = ([ye[0]] if a[1] == 0 else []) + ([ye[-1]] if a[1] == ny - 1 else [])
                out.extend((k, tuple(p), (p[0], float(e))) for e in ends)
            else:  # along y: the replaced edge is horizontal; stubs at i = 0, nx − 1
                ends = ([xe[0]] if a[0] == 0 else []) + ([xe[-1]] if a[0] == nx - 1 else [])
                out.extend((k, tuple(p), (float(e), p[1])) for e in ends)
    return out


def _sliver(rows: list, na: int, nb: int) -> list | None:
    """The crossing rows of one grid segment as a chain from its ground state N = na (at a) to
    N = nb (at b) through phases between them, or None if they are not one.

    ``rows``: the segment's usable rows.  A chain is two or more ``crossing`` rows which, in order of
    s, step N_a -> N_b from na to nb, each starting where the one before ends (``boundaries``
    writes one for a phase lower than both grid points' ground states between them)."""
    cr = sorted((r for r in rows if r["kind"] == "crossing" and _finite(r["s"])), key=lambda r: float(r["s"]))
    if len(cr) < 2:
        return None
    chain = [(int(r["N_a"]), int(r["N_b"])) for r in cr]
    if chain[0][0] != na or chain[-1][1] != nb or any(a == b for a, b in chain):
        return None
    if any(chain[n][1] != chain[n + 1][0] for n in range(len(chain) - 1)):
        return None
    return cr


def refined_boundaries(pl: Plane, bdf) -> Located:
    """The phase boundaries of a plane with the located points of a boundaries file put in.

    A cell-edge boundary segment (:func:`boundaries`) between grid points a and b is refined when
    the file has a ``crossing`` or ``stability_limit`` row of source ``ground`` for the pair
    (a, b) with the same pair of ground-state N as the plane (a row the plane's ground states
    disagree with, e.g. under ``--admissible``, is not used) and a finite located point, or when
    its ``crossing`` rows step from the one ground state to the other through phases the grid
    misses (a sliver between the grid points, :func:`_sliver`: every one of its crossings is put
    in, each of its own pair of N).  Refined pairs are drawn as curves through their located
    points (:func:`_links`); the others keep their cell-edge step.

    Parameters
    ----------
    pl : Plane
        The results file's plane.
    bdf : pandas.DataFrame
        The boundaries file's rows (``sweep.io.boundaries.read_boundaries``; the columns of its
        schema: kind, source, i_a, j_a, i_b, j_b, x, y, N_a, N_b).

    Returns
    -------
    Located
    """
    segs = boundaries(pl)
    by_pair = {(s.a, s.b): s for s in segs}
    rows_of: dict = {}
    if bdf is not None and len(bdf):
        sel = bdf[(bdf["source"] == "ground") & bdf["kind"].isin(GROUND_KINDS)]
        for _, r in sel.iterrows():
            key = _pair(r)
            if key in by_pair and all(_finite(r[c]) for c in ("x", "y", "N_a", "N_b")):
                rows_of.setdefault(key, []).append(r)
    pts: dict = {}  # (a, b) -> [(kind of boundary, plot point, kind of row)]
    for key, rows in rows_of.items():
        s = by_pair[key]
        chain = _sliver(rows, int(pl.ground[s.a]), int(pl.ground[s.b]))
        if chain is None:
            # a crossing wins over a stability limit on the same pair (one point per pair)
            rank = {k: n for n, k in enumerate(GROUND_KINDS)}
            same = [r for r in rows if tuple(sorted((int(r["N_a"]), int(r["N_b"])))) == s.kind]
            chain = sorted(same, key=lambda r: rank[r["kind"]])[:1]
        if chain:
            pts[key] = [
                (tuple(sorted((int(r["N_a"]), int(r["N_b"])))), _plot_xy(pl, r["x"], r["y"]), str(r["kind"]))
                for r in chain
            ]
    steps = {(s.a, s.b): s.kind for s in segs if (s.a, s.b) not in pts}
    links: dict = {}
    for k, p0, p1 in _links(pl, {key: [(k, p) for k, p, _ in v] for key, v in pts.items()}, steps):
        links.setdefault(k, []).append((p0, p1))
    points: dict = {}
    for located in pts.values():
        for k, p, row_kind in located:
            points.setdefault(k, {g: [] for g in GROUND_KINDS})[row_kind].append(p)
    points = {k: {g: np.asarray(v, float).reshape(-1, 2) for g, v in d.items()} for k, d in points.items()}
    return Located(links, points, [s for s in segs if (s.a, s.b) not in pts], set(pts))


@dataclass
class Limits:
    """The existence limits of the metastable branches of one N, in plot coordinates."""

    points: np.ndarray  # (n, 2)
    links: list  # ((x0, y0), (x1, y1)): the curve through them


def existence_limits(pl: Plane, bdf) -> dict:
    """Where each metastable branch stops existing: the ``existence_limit`` rows, per N.

    Parameters
    ----------
    pl : Plane
    bdf : pandas.DataFrame
        The boundaries file's rows (columns kind, source, i_a, j_a, i_b, j_b, x, y, N_a).

    Returns
    -------
    dict
        N (the branch's, column N_a) -> Limits: the located points and a curve through them
        (joined per plaquette as the phase boundaries, :func:`_links`).  One point per grid pair
        and N (the first row).
    """
    out: dict = {}
    if bdf is None or not len(bdf):
        return out
    sel = bdf[(bdf["source"] == "metastable") & (bdf["kind"] == "existence_limit")]
    nx, ny = pl.shape
    per_n: dict = {}
    for _, r in sel.iterrows():
        if not (_finite(r["x"]) and _finite(r["y"]) and _finite(r["N_a"])):
            continue
        a, b = _pair(r)
        if not (0 <= min(a[0], b[0]) and max(a[0], b[0]) < nx and 0 <= min(a[1], b[1]) and max(a[1], b[1]) < ny):
            continue
        per_n.setdefault(int(r["N_a"]), {}).setdefault((a, b), (int(r["N_a"]), _plot_xy(pl, r["x"], r["y"])))
    for N, pts in sorted(per_n.items()):
        links = [(p0, p1) for _, p0, p1 in _links(pl, pts, {})]
        out[N] = Limits(np.asarray([p for _, p in pts.values()], float).reshape(-1, 2), links)
    return out


def cut_marks(pl: Plane, bdf, k: int) -> list[dict]:
    """The located ground-state boundaries on one energy cut (:func:`cut_axes`, index k across).

    Parameters
    ----------
    pl : Plane
    bdf : pandas.DataFrame
        The boundaries file's rows.
    k : int
        The index of the cut on the across axis.

    Returns
    -------
    list of dict
        One per ``crossing`` / ``stability_limit`` row of source ``ground`` on a segment along the
        cut: ``at`` (the value on the along axis), ``E`` (E_a, or E_b where E_a is null), ``E_low``
        (the lower of E_a and E_b that are not null: the ground-state energy there), ``kind``,
        ``N`` (N_a, N_b).
    """
    if bdf is None or not len(bdf):
        return []
    along, _ = cut_axes(pl)
    along_is_y = along == pl.y_axis
    sel = bdf[(bdf["source"] == "ground") & bdf["kind"].isin(GROUND_KINDS) & (bdf["axis"] == along)]
    out = []
    for _, r in sel.iterrows():
        (ia, ja), (ib, jb) = _pair(r)
        on = (ia == ib == k) if along_is_y else (ja == jb == k)
        at = r["y"] if along_is_y else r["x"]
        E = r["E_a"] if _finite(r["E_a"]) else r["E_b"]
        if not (on and _finite(at) and _finite(E)):
            continue
        N = tuple(int(v) if _finite(v) else -1 for v in (r["N_a"], r["N_b"]))
        low = min(float(e) for e in (r["E_a"], r["E_b"]) if _finite(e))
        out.append({"at": float(at), "E": float(E), "E_low": low, "kind": str(r["kind"]), "N": N})
    return sorted(out, key=lambda d: d["at"])


# ---- the sharp-interface prediction (core.sharp) --------------------------------------------
SHARP_N = (0, 4)


def _sharp_param(pl: Plane, name: str):
    if name in pl.fixed and pl.fixed[name] is not None:
        return pl.fixed[name]
    raise FigureError(f"--sharp: the store's fixed parameters lack {name}")


def sharp_boundary(pl: Plane, n: int = 400) -> list[np.ndarray]:
    """The predicted N = 0|4 boundary on the plane (``core.sharp.boundary_C``), in plot coordinates.

    The prediction depends on ε and C only: on a plane with a C axis it is C = C_lo, C_hi (lines
    across the plane, or curves if ε is the other axis); with an ε axis and C fixed it is the line
    ε = 3√2π W(C); on a plane with neither axis there is nothing to draw.

    Parameters
    ----------
    pl : Plane
    n : int
        Points per curve when ε is an axis.

    Returns
    -------
    list of numpy.ndarray
        Polylines ((m, 2) arrays), clipped to the plane's extent; empty if the boundary is
        outside it or does not depend on the plane's axes.
    """
    axes = (pl.x_axis, pl.y_axis)
    if "C" in axes and ("dbend" in axes or _dbend(pl) != 0.0):
        # with b(c) = 1 + Δb·c the bending terms no longer cancel: the roots depend on α, κ0, m
        # and the convention as well (``core.sharp.boundary_C_bend``), curves across the plane
        return _sharp_curves(pl, 60, boundary_C_bend)
    lo_hi = {"x": (pl.xe[0], pl.xe[-1]), "y": (pl.ye[0], pl.ye[-1])}
    lines: list[np.ndarray] = []
    if "C" in axes:
        c_is_y = pl.y_axis == "C"
        other = pl.x_axis if c_is_y else pl.y_axis
        t0, t1 = lo_hi["x" if c_is_y else "y"]
        c0, c1 = lo_hi["y" if c_is_y else "x"]
        if other == "eps":
            t = np.linspace(t0, t1, n)
            roots = [boundary_C(e) if e > 0 else () for e in t]
            for r in (0, 1):
                c = np.array([b[r] if b else np.nan for b in roots])
                c[(c < c0) | (c > c1)] = np.nan
                ok = np.isfinite(c)
                if ok.sum() >= 2:
                    lines.append(np.stack([t[ok], c[ok]], 1) if c_is_y else np.stack([c[ok], t[ok]], 1))
        else:
            for c in boundary_C(float(_sharp_param(pl, "eps"))):
                if c0 <= c <= c1:
                    seg = np.array([[t0, c], [t1, c]]) if c_is_y else np.array([[c, t0], [c, t1]])
                    lines.append(seg)
    elif "eps" in axes:
        C = float(_sharp_param(pl, "C"))
        e_is_y = pl.y_axis == "eps"
        e = 3.0 * np.sqrt(2.0) * np.pi * W(C)  # W(C) = √2 ε/(6π)
        e0, e1 = lo_hi["y" if e_is_y else "x"]
        t0, t1 = lo_hi["x" if e_is_y else "y"]
        if e0 <= e <= e1:
            lines.append(np.array([[t0, e], [t1, e]]) if e_is_y else np.array([[e, t0], [e, t1]]))
    return lines


def sharp_boundary_stretched(pl: Plane, n: int = 24) -> list[np.ndarray]:
    """The N = 0|4 boundary of the ε → 0 limit at the plane's finite β
    (``core.sharp.boundary_C_stretched``), on a plane with a C axis, in plot coordinates.

    Parameters
    ----------
    pl : Plane
    n : int
        Values of the other axis (evenly spaced in plot coordinates across the plane).

    Returns
    -------
    list of numpy.ndarray
        One polyline per root (lower and upper boundary) where it lies on the plane; empty on a
        plane without a C axis.

    Raises
    ------
    FigureError
        If a model parameter is neither an axis nor fixed, or a value is not a valid parameter.
    """
    return _sharp_curves(pl, n, boundary_C_stretched)


def _dbend(pl: Plane) -> float:
    """The plane's fixed Δb (0 for a store that predates it, or where it is the paper's)."""
    v = pl.fixed.get("dbend")
    return 0.0 if v is None or (isinstance(v, float) and np.isnan(v)) else float(v)


def _sharp_curves(pl: Plane, n: int, roots_of) -> list[np.ndarray]:
    """Polylines of the two roots C(t) = ``roots_of(Params at t)`` across the other axis t of a
    plane with a C axis (evenly spaced in plot coordinates), clipped to the plane."""
    if "C" not in (pl.x_axis, pl.y_axis):
        return []
    c_is_y = pl.y_axis == "C"
    other = pl.x_axis if c_is_y else pl.y_axis
    te = pl.xe if c_is_y else pl.ye
    ce = pl.ye if c_is_y else pl.xe
    t = np.linspace(te[0], te[-1], n)
    vals = 2.0**t if other in LOG2_AXES and np.all((pl.xv if c_is_y else pl.yv) > 0) else t
    model = ("alpha", "beta", "eps", "kappa0", "m", "convention")
    base = {k: _sharp_param(pl, k) for k in model if k != other}
    if other != "dbend":
        base["dbend"] = _dbend(pl)
    ov = pl.xv if c_is_y else pl.yv
    vlo, vhi = float(np.min(ov)), float(np.max(ov))
    roots = []
    for v in vals:
        try:
            q = Params(**base, **{other: float(v) if other != "m" else int(round(v))})
        except ParamError as e:
            if vlo <= v <= vhi:  # a grid value the model refuses: say so
                raise FigureError(f"--sharp: {e}") from None
            roots.append(())  # the half cell beyond the last value leaves the domain (Δb ≤ −1)
            continue
        roots.append(roots_of(q))
    lines = []
    for r in (0, 1):
        c = np.array([b[r] if len(b) == 2 else np.nan for b in roots])
        c[(c < ce[0]) | (c > ce[-1])] = np.nan
        ok = np.isfinite(c)
        if ok.sum() >= 2:
            lines.append(np.stack([t[ok], c[ok]], 1) if c_is_y else np.stack([c[ok], t[ok]], 1))
    return lines


def sharp_cut(pl: Plane, k: int, n: int = 300) -> dict:
    """E_sharp of N = 0 and N = 4 along one energy cut (``core.sharp.energy_sharp``).

    Parameters
    ----------
    pl : Plane
    k : int
        The index of the cut on the across axis (:func:`cut_axes`).
    n : int
        Points along the cut.

    Returns
    -------
    dict
        N -> (along values, E_sharp): the inextensible sharp-interface limit at the plane's
        fixed parameters, the cut's across value and the along values (geometric spacing on a
        log₂ α axis).

    Raises
    ------
    FigureError
        If a parameter the prediction needs (α, ε, κ0, C, m) is neither an axis nor fixed.
    """
    along, across = cut_axes(pl)
    avals = pl.yv if along == pl.y_axis else pl.xv
    cval = float((pl.xv if across == pl.x_axis else pl.yv)[k])
    lo, hi = float(np.min(avals)), float(np.max(avals))
    t = np.geomspace(lo, hi, n) if along in LOG2_AXES and lo > 0 else np.linspace(lo, hi, n)
    args: dict = {}
    for name in ("alpha", "eps", "kappa0", "C", "m"):
        args[name] = t if name == along else cval if name == across else _sharp_param(pl, name)
    args["dbend"] = t if along == "dbend" else cval if across == "dbend" else _dbend(pl)
    if np.ndim(args["m"]) != 0:
        raise FigureError("--sharp: the sharp energies are not drawn against m")
    conv = str(pl.fixed.get("convention") or "equations")
    out = {}
    for N in SHARP_N:
        E = energy_sharp(N, args["alpha"], args["eps"], args["kappa0"], args["C"], int(args["m"]), conv, args["dbend"])
        out[N] = (t, np.broadcast_to(np.asarray(E, float), t.shape).copy())
    return out
