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

from ..core.params import Params
from ..errors import FigureError

LOG2_AXES = ("alpha",)
DEFAULT_ALPHA_CUTS = (128.0, 256.0, 512.0, 1024.0)
COEF_COLUMNS = ("coef_h", "coef_k", "coef_c")
ENERGY_COLUMNS = ("E", "E_bend", "E_well", "E_interface", "E_metric")
UNCONFIRMED = ("moved", "saddle", "failed")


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
        hold 2·N_mode + 1 values each, or whose E, E parts or coefficients are not finite.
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
    """The :class:`Params` of a branch row.

    Parameters
    ----------
    row : mapping
        A branch row of the store.

    Returns
    -------
    Params
    """
    return Params(
        alpha=float(row["alpha"]),
        beta=float(row["beta"]),
        eps=float(row["eps"]),
        kappa0=float(row["kappa0"]),
        m=int(row["m"]),
        C=float(row["C"]),
        nmode=int(row["nmode"]),
        nx=int(row["nx"]),
        convention=str(row["convention"]),
        closure=bool(row["closure"]),
    )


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
