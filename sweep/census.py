"""The census a sweep builds: the metastable branches found at every grid point.

It is what the strategies read and extend (``sweep.strategy``) and what the engine writes
to the store after every pass (``branch_rows``), plus the run's summary.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import record
from .grid import Grid
from .tasks import point_id, task_key


@dataclass
class Branch:
    """One certified minimum at one grid point.

    Attributes
    ----------
    uid : str
        The task key of the attempt that found it (seeds the tasks it starts).
    row : dict
        That attempt row.
    x : ndarray
        Its coefficients (ĥ, κ̂, ĉ concatenated).
    found_pass : int
        The pass that found it.
    verify : dict or None
        The resolution check, if its certificate was re-checked (``sweep.strategy.ResolutionCheck``).
    """

    uid: str
    row: dict  # the attempt row that found it
    x: np.ndarray
    found_pass: int
    verify: dict | None = None  # the resolution check, if its certificate was re-checked


@dataclass
class Summary:
    """What a run did (printed by ``loopsweep grid``)."""

    passes: int = 0
    complete: bool = False
    solves: int = 0  # solved in this run
    reused: int = 0  # taken from the journal
    saddles: int = 0
    failures: int = 0
    branches_by_N: dict = field(default_factory=dict)
    solves_per_pass: list = field(default_factory=list)
    wall_s: float = 0.0
    ground_map: str = ""
    failure_statuses: dict = field(default_factory=dict)
    escapes: int = 0  # saddles left by a push along their negative mode (inside solves)
    verified: dict = field(default_factory=dict)  # verify_status -> count (confirmed: stable_at_refined)
    found_by: dict = field(default_factory=dict)  # seed / neighbour / deflation -> branches
    deflation_passes: int = 0
    deflation_solves: int = 0
    duplicates: int = 0  # warm starts stopped early in the basin of a branch their point held
    duplicates_resolved: int = 0  # journaled early stops re-solved in full (a grown store)


class Census:
    """The branches at every point of a grid, and the task dicts that start from them.

    Parameters
    ----------
    grid : Grid
        The plane swept.
    """

    def __init__(self, grid: Grid):
        self.grid = grid
        self.branches: dict[tuple[int, int], list[Branch]] = {pt: [] for pt in grid.points()}
        self.pid = {pt: point_id(grid.params(*pt), grid.settings.rtol) for pt in grid.points()}

    def task(
        self,
        pt: tuple[int, int],
        start: str,
        k: int,
        x0: np.ndarray | None = None,
        source: tuple = (-1, -1, ""),
        params=None,
    ) -> dict:
        """One task dict (see ``sweep.tasks``).

        Parameters
        ----------
        pt : (int, int)
            The grid point (i, j).
        start : str
            "seed:<name>", "neighbour" or "verify".
        k : int
            The pass it belongs to.
        x0 : ndarray, optional
            Warm-start coefficients.
        source : (int, int, str)
            (i, j, uid) of the source branch, or (-1, -1, "").
        params : Params, optional
            Overrides the point's parameters (the resolution check's finer N_mode).

        Returns
        -------
        dict
            The task; its key hashes (point, start, source uid).
        """
        i, j = pt
        p = params or self.grid.params(i, j)
        return {
            "key": task_key(self.pid[pt], start, source[2]),
            "params": p.to_dict(),
            "i": i,
            "j": j,
            "point_id": self.pid[pt],
            "x_value": float(self.grid.x_values[i]),
            "y_value": float(self.grid.y_values[j]),
            "start": start,
            "x0": None if x0 is None else x0.tolist(),
            "source": source,
            "pass": k,
        }

    def size(self) -> int:
        """How many branches, over all points."""
        return sum(len(v) for v in self.branches.values())

    def branch_rows(self) -> list[dict]:
        """The branch table: per point, branches by (E, uid), rank 0 the ground state.

        Returns
        -------
        list of dict
            One row per (point, branch), ``BRANCH_SCHEMA`` fields.
        """
        rows = []
        for pt in self.grid.points():
            for rank, b in enumerate(sorted(self.branches[pt], key=lambda b: (b.row["E"], b.uid))):
                r = dict(b.row)
                r.pop("task_key", None)
                r.pop("message", None)
                v = b.verify or {}
                rows.append(
                    {
                        **r,
                        "branch": rank,
                        "branch_uid": b.uid,
                        "is_ground_state": rank == 0,
                        "stability": "minimum",
                        "pass": b.found_pass,
                        # a branch the resolution check did not re-solve: nulls
                        "verify_nmode": v.get("nmode"),
                        "verify_status": v.get("status"),
                        "verify_N": v.get("N"),
                        "verify_E": v.get("E"),
                        "verify_min_eig": v.get("min_eig"),
                        "area_enclosed": record.area_of_row(r),
                        # the certificate at the re-check's resolution (core.solve.Refined)
                        "stable_at_refined": None if not v else v.get("status") == "confirmed",
                        **record.fractions(r),
                    }
                )
        return rows

    def ground_map(self) -> str:
        """The ground-state N of every point as a text table (C down the side, α across)."""
        g = self.grid
        nx, ny = g.shape
        lines = [f"ground-state N ({g.y_axis} down the side, {g.x_axis} across; '.' = no minimum found)"]
        w = max(2, *(len(_short(v)) for v in g.x_values))  # one column width: labels like 1024 stay aligned
        for j in reversed(range(ny)):
            cells = []
            for i in range(nx):
                br = self.branches[(i, j)]
                cells.append(str(min(br, key=lambda b: b.row["E"]).row["N"]) if br else ".")
            lines.append(f"{g.y_axis}={g.y_values[j]:<8.4g} " + " ".join(f"{c:>{w}}" for c in cells))
        lines.append(
            " " * (len(g.y_axis) + 10) + " ".join(f"{_short(v):>{w}}" for v in g.x_values) + f"   ({g.x_axis})"
        )
        return "\n".join(lines)


def _short(v: float) -> str:
    return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
