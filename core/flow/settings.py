"""Flow settings: everything the dynamics needs beyond ``Params`` (SPEC §7)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from ...errors import ParamError
from ..params import Params

# The kinematics (core.flow package docstring) conserve turning and mass exactly and closure to
# truncation; the enclosed area is not among them, and the BDF step's constraint rows would
# enforce it by a pressure the velocity metric knows nothing of: no dynamics is claimed for it.
AREA_REFUSAL = (
    "the gradient flow conserves mass and turning but not enclosed area; solve or grid with --area, flow without it"
)


def check_params(p: Params) -> None:
    """Refuse parameters the flow does not model (a prescribed enclosed area), in one line.

    Parameters
    ----------
    p : Params
        Model parameters.

    Returns
    -------
    None

    Raises
    ------
    ParamError
        With ``AREA_REFUSAL`` when ``p.area`` is set.
    """
    if p.area is not None:
        raise ParamError(AREA_REFUSAL)


@dataclass(frozen=True)
class FlowSettings:
    """Everything the dynamics needs beyond ``Params`` (validated on construction).

    M            mobility of the Cahn–Hilliard flux J = −M ∂s μ (paper: M = 1)
    t_end        integrate to this time
    dt           fixed step (None = adaptive)
    dt0          first step of an adaptive run
    dt_max       largest adaptive step
    tol          local-error tolerance per step (absolute on the grid fields, scaled by 1 + max|field|)
    filter_P     strength s of the low-pass filter exp(−s (k/N)^q) on the stress P (0 = off)
    filter_vn    strength of the same filter on v_n (0 = off)
    filter_order q of both filters
    dealias      velocity grid Mg = dealias·Nx (rounded up to even); 1.5 = the 3/2 rule
    stat_dE      stationary when |dE/dt| ≤ stat_dE·max(1, |E|) ...
    stat_vel     ... and the RMS velocity (v_t, v_n, J) ≤ stat_vel
    max_steps    give up after this many accepted steps
    energy_check reject steps that raise E beyond round-off (ignored with filter_P > 0: the
                 stress filter is not variational, E may rise)
    snapshots    number of log-spaced snapshot times in [snap_t0, t_end] (plus t = 0, events, end)
    snap_t0      first log-spaced snapshot time
    react        rate k of the linear reaction −k (c − C) added to the c equation (0 = the
                 gradient flow, bit for bit).  It breaks detailed balance: there is no energy
                 the flow decreases, so no energy check, and stationarity is judged on ẋ
                 (max field norm of ẋ ≤ stat_vel) instead of on dE/dt and the velocities.
                 The mass constraint stays enforced (see core.flow.mobility.reaction)
    """

    M: float = 1.0
    t_end: float = 2.0
    dt: float | None = None
    dt0: float = 1e-7
    dt_max: float = math.inf
    tol: float = 1e-4
    filter_P: float = 0.0
    filter_vn: float = 0.0
    filter_order: int = 16
    dealias: float = 1.5
    stat_dE: float = 1e-10
    stat_vel: float = 1e-7
    max_steps: int = 1_000_000
    energy_check: bool = True
    snapshots: int = 40
    snap_t0: float = 1e-5
    react: float = 0.0

    def __post_init__(self) -> None:
        def num(name, lo=None, strict=True, allow_inf=False):
            v = getattr(self, name)
            if (
                not isinstance(v, (int, float))
                or isinstance(v, bool)
                or math.isnan(v)
                or (math.isinf(v) and not allow_inf)
            ):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
            if lo is not None and (v <= lo if strict else v < lo):
                raise ValueError(f"{name} must be {'>' if strict else '>='} {lo:g}, got {v:g}")
            object.__setattr__(self, name, float(v))

        num("M", 0.0)
        num("t_end", 0.0)
        if self.dt is not None:
            num("dt", 0.0)
        num("dt0", 0.0)
        num("dt_max", 0.0, allow_inf=True)
        num("tol", 0.0)
        num("filter_P", 0.0, strict=False)
        num("filter_vn", 0.0, strict=False)
        num("stat_dE", 0.0, strict=False)
        num("stat_vel", 0.0, strict=False)
        num("snap_t0", 0.0)
        num("react", 0.0, strict=False)
        num("dealias", 1.0, strict=False)
        for name in ("filter_order", "max_steps", "snapshots"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < (1 if name != "snapshots" else 0):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        object.__setattr__(self, "energy_check", bool(self.energy_check))

    @property
    def adaptive(self) -> bool:
        """True when the step size is adaptive (``dt`` is None)."""
        return self.dt is None

    def to_dict(self) -> dict:
        """All fields as a JSON-able dict (dt_max = ∞ is written as None).

        Returns
        -------
        dict
        """
        d = asdict(self)
        if math.isinf(d["dt_max"]):
            d["dt_max"] = None
        return d

    @classmethod
    def from_dict(cls, d: dict) -> FlowSettings:
        """FlowSettings from a dict (unknown keys ignored; dt_max None = ∞).

        Parameters
        ----------
        d : dict
            Field values.

        Returns
        -------
        FlowSettings
        """
        names = {f.name for f in fields(cls)}
        d = {k: v for k, v in d.items() if k in names}
        if d.get("dt_max") is None:
            d["dt_max"] = math.inf
        return cls(**d)
