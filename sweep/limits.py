"""Size limits of a run, checked before any allocation (overridable with ``--allow-large``,
``allow_large=True`` in the API): what the CLI and the Python API both refuse."""

from __future__ import annotations

from ..errors import GridError, ParamError

# Size limits, overridable with --allow-large.  Newton's step works on the dense Hessian of
# 3·(2·N_mode+1) unknowns, 9·(2·N_mode+1)² doubles, factorised at O((6·N_mode)³) flops per
# iteration: at N_mode = 1024 that is 302 MB and about a minute per iteration, already far
# beyond any converged state the paper needs (N_mode ≤ 64).  A grid keeps per-point task and
# census state in memory before its first solve (measured: 5.6 GB at 10^7 points, about
# 0.6 kB a point); 10^5 points is 50 times the paper's largest plane (13 × 20).
MAX_NMODE = 1024
MAX_GRID_POINTS = 100_000
# measured: the paper's (α, C) plane, 220 points at N_mode = 32, 60 s on 2 cores (README)
CPU_S_PER_POINT_NMODE32 = 0.55


def _bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"


def hessian_bytes(nmode: int) -> float:
    """Bytes of one dense Hessian at ``nmode``: 9·(2·N_mode+1)² doubles.

    Returns
    -------
    float
    """
    return 8.0 * 9 * (2 * nmode + 1) ** 2


def check_nmode(nmode: int, allow_large: bool) -> None:
    """Refuse ``nmode`` above MAX_NMODE (ParamError with the estimated memory) unless allowed.

    Parameters
    ----------
    nmode : int
    allow_large : bool
        ``--allow-large``: accept it anyway.
    """
    if nmode > MAX_NMODE and not allow_large:
        raise ParamError(
            f"nmode={nmode} is above {MAX_NMODE}: the dense Hessian alone needs 9·(2·{nmode}+1)² doubles = "
            f"{_bytes(hessian_bytes(nmode))}; pass --allow-large to try anyway"
        )


def check_grid_size(n_points: int, nmode: int, jobs: int, allow_large: bool) -> None:
    """Refuse a grid above MAX_GRID_POINTS (GridError with estimated memory and time) unless allowed.

    Parameters
    ----------
    n_points : int
    nmode : int
    jobs : int
        Workers, for the time estimate.
    allow_large : bool
        ``--allow-large``: accept it anyway.
    """
    check_nmode(nmode, allow_large)
    if n_points > MAX_GRID_POINTS and not allow_large:
        cpu_s = n_points * CPU_S_PER_POINT_NMODE32 * (nmode / 32) ** 3
        hours = cpu_s / max(1, jobs) / 3600
        raise GridError(
            f"the grid has {n_points:,} points, above {MAX_GRID_POINTS:,}: about {_bytes(600.0 * n_points)} of "
            f"memory before the first solve and roughly {hours:.3g} h on {jobs} job(s); "
            "pass --allow-large to run it anyway"
        )
