"""The integrate loop: adaptive (or fixed) steps, energy check, snapshots, events, stop reasons."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .. import constraints as _cons
from ..energy import PARTS, energy_parts
from ..geometry import FINE, count_interfaces
from ..newton import project
from ..params import Params
from ..result import FlowStop
from .grid import dyn
from .mobility import rhs
from .settings import FlowSettings
from .stepper import _extrapolate, _field_norm, _lte_factor, _Stepper

# A step may raise E by at most this much (relative to 1 + |E|) and still count as
# non-increasing: E is a sum of Nx = 128 positive terms, so two evaluations differ by at most
# ~Nx·eps·E ≈ 3e-14·E from round-off alone (measured: 5e-14 at E = 1.77 once stationary);
# any physical change we resolve is far larger.
ENERGY_SLACK = 2e-14
MAX_REJECT_STREAK = 60  # stop ('stalled') after this many rejected attempts in a row
# With a reaction (k > 0) the forces ∇E − Jᵀλ do not vanish at a stationary state (they balance
# the reaction), so the mobility frozen at the extrapolation is an explicit part with its own
# stability limit, ~1/k: past it the controller hovers at the limit and max|ẋ| stalls at
# 1e-2…1 instead of decaying.  Measured at α = 256, C = 0.5, ε = 0.05, k = 150 from the noisy
# start: adaptive steps capped at 5/k reach max|ẋ| ≤ 1e-7 by t = 2.8, at 15/k max|ẋ| is 0.4 at
# t = 20; the cap REACT_DT/k keeps a factor 2.5 below the first.
REACT_DT = 2.0


@dataclass
class FlowResult:
    """The outcome of ``run_flow``.

    Parameters
    ----------
    params, settings : Params, FlowSettings
        What was integrated.
    series : dict
        Column (``SERIES``) → ndarray, one entry per accepted step (t = 0 first).
    snapshots : list
        (row index, t, x) at the snapshot times, events and the end.
    events : list
        {t, t_prev, step, N_from, N_to, kind}: changes of the interface count N.
    x : ndarray
        Final state.
    stop : FlowStop
        Why the integration ended.
    stats : dict
        Step counts, rejections, work and the largest residuals.
    """

    params: Params
    settings: FlowSettings
    series: dict  # column -> np.ndarray, one entry per recorded step (t = 0 first)
    snapshots: list  # [(row index, t, x)]
    events: list  # [{t, step, N_from, N_to, kind}]
    x: np.ndarray  # final state
    stop: FlowStop  # why the integration ended
    stats: dict = field(default_factory=dict)

    @property
    def t(self) -> float:
        """The final time."""
        return float(self.series["t"][-1])


SERIES = (
    "step",
    "t",
    "dt",
    "order",
    "E",
    *PARTS,
    "dEdt",
    "dEdt_fd",
    "dissipation",
    "N",
    "res_turning",
    "res_mass",
    "res_closure",
    "h_min",
    "vel",
    "rate",
    "newton",
    "err",
)


def run_flow(p: Params, x0: np.ndarray, fs: FlowSettings, callback: Callable[[dict], None] | None = None) -> FlowResult:
    """Integrate the gradient flow (eq. evolution_gkc with eqs. vt_vn) from x0.

    Variable-step semi-implicit BDF2 (``_Stepper``) with a local-error controller and an
    energy check (a step raising E beyond ``ENERGY_SLACK`` is redone as BDF1, then halved);
    steps land on the snapshot times and on t_end.

    Parameters
    ----------
    p : Params
        Model parameters.
    x0 : ndarray
        Start (projected onto the constraints first).
    fs : FlowSettings
        Time stepping, filters, stopping rules, snapshots.
    callback : callable, optional
        Called with each accepted step's row (a dict of the ``SERIES`` columns).

    Returns
    -------
    FlowResult

    Raises
    ------
    ParamError
        If p holds a parameter the flow does not model (``settings.check_params``: an area).
    ValueError
        If x0 cannot be projected onto the constraints.
    """
    t_wall = time.perf_counter()
    st = _Stepper(p, fs)
    o = st.o
    nc = o.nc
    x0p, ok = project(st.prob, np.asarray(x0, float))
    if not ok:
        raise ValueError("the start could not be projected onto the constraints")
    Bf = o.fine(FINE)
    snap_times = list(np.geomspace(min(fs.snap_t0, fs.t_end), fs.t_end, fs.snapshots)) if fs.snapshots else []
    snap_times = sorted(set(float(s) for s in snap_times if 0 < s <= fs.t_end) | {fs.t_end})

    series: dict[str, list] = {k: [] for k in SERIES}
    snapshots: list = []
    events: list = []

    def N_of(x):
        return count_interfaces(Bf @ x[2 * nc :])

    def record(step, t, dt, order, x, dEdt, dEdt_fd, diss, vel, rate, newton, err, snap):
        e = energy_parts(x, p)
        g = _cons.constraints(x, p)
        row = {
            "step": step,
            "t": t,
            "dt": dt,
            "order": order,
            "E": e["E"],
            **{k: e[k] for k in PARTS},
            "dEdt": dEdt,
            "dEdt_fd": dEdt_fd,
            "dissipation": diss,
            "N": N_of(x),
            "res_turning": abs(g[0]),
            "res_mass": abs(g[1]),
            "res_closure": float(np.hypot(g[2], g[3])) if p.closure else 0.0,
            "h_min": float(np.min(Bf @ x[:nc])),
            "vel": vel,
            "rate": rate,
            "newton": newton,
            "err": err,
        }
        for kk in SERIES:
            series[kk].append(row[kk])
        if snap:
            snapshots.append((len(series["t"]) - 1, t, np.array(x)))
        return row

    def vel_rate(v, h, xdot):
        vt, vn, fl = v
        vel = math.sqrt(float(np.sum(h * (vt**2 + vn**2 + fl**2)) / np.sum(h)))
        return vel, float(np.max(_field_norm(xdot, o.B)))

    r0 = rhs(x0p, p, fs)
    v0, rt0 = vel_rate((r0.vt, r0.vn, r0.flux), r0.h, r0.xdot)
    row = record(0, 0.0, 0.0, 0, x0p, r0.dEdt, math.nan, r0.dissipation, v0, rt0, 0, 0.0, True)
    N_prev = row["N"]
    E_prev = row["E"]
    xs, ts = [x0p], [0.0]
    lam = r0.lam
    t = 0.0
    dt_max = min(fs.dt_max, REACT_DT / fs.react) if fs.react > 0 else fs.dt_max
    k = fs.dt if fs.dt is not None else min(fs.dt0, dt_max, fs.t_end)  # dt is None iff adaptive
    nstep = 0
    rej_err = rej_energy = rej_newton = 0
    stop = FlowStop.MAX_STEPS
    snap_i = 0
    xdot0 = r0.xdot
    streak = 0  # consecutive rejections
    while nstep < fs.max_steps:
        if streak >= MAX_REJECT_STREAK:
            stop = FlowStop.STALLED
            break
        # adaptive: land exactly on snapshot times and t_end, and near a target split the rest
        # in two so that no step is much shorter than its predecessor (BDF2 ratios stay ≤ 2);
        # fixed: every step is dt except the last, which lands on t_end, and a snapshot is the
        # first step at or past its time
        while snap_i < len(snap_times) and snap_times[snap_i] <= t * (1 + 1e-12):
            snap_i += 1
        target = (snap_times[snap_i] if snap_i < len(snap_times) else fs.t_end) if fs.adaptive else fs.t_end
        kk, snap_hit = k, False
        if t + kk >= target * (1 - 1e-12):
            kk, snap_hit = target - t, True
        elif fs.adaptive and t + 2 * kk > target:
            kk = 0.5 * (target - t)
        order = 2 if len(xs) >= 2 else 1
        out = st.step(xs, ts, kk, order, lam)
        if out is None:
            rej_newton += 1
            streak += 1
            if not fs.adaptive or kk < 1e-14 * max(1.0, t):
                stop = FlowStop.NEWTON_FAILED if not fs.adaptive else FlowStop.STEP_UNDERFLOW
                break
            k = 0.25 * kk
            continue
        y, lam_y, nit = out
        E_y = float(energy_parts(y, p)["E"])
        h_min = float(np.min(Bf @ y[:nc]))
        slack = ENERGY_SLACK * (1 + abs(E_prev))
        # energy check: a BDF2 step that raises E is redone as BDF1 (minimising movement).
        # With the stress filter the flow is not a gradient flow and E may rise: no check.
        # With a reaction term there is no energy the flow decreases either.
        check_E = fs.energy_check and fs.filter_P == 0 and fs.react == 0
        if (check_E and E_y > E_prev + slack) or h_min <= 0:
            if order == 2:
                out1 = st.step(xs, ts, kk, 1, lam)
                if out1 is not None:
                    y1, l1, nit1 = out1
                    E1 = float(energy_parts(y1, p)["E"])
                    h1 = float(np.min(Bf @ y1[:nc]))
                    if (not check_E or E1 <= E_prev + slack) and h1 > 0:
                        y, lam_y, nit, E_y, h_min, order = y1, l1, nit + nit1, E1, h1, 1
            if (check_E and E_y > E_prev + slack) or h_min <= 0:
                rej_energy += 1
                streak += 1
                if not fs.adaptive:
                    stop = FlowStop.ENERGY_RISE if h_min > 0 else FlowStop.H_NONPOSITIVE
                    break
                if kk < 1e-14 * max(1.0, t):
                    stop = FlowStop.STEP_UNDERFLOW
                    break
                k = 0.5 * kk
                continue
        # local error
        err = 0.0
        if fs.adaptive:
            fac, q = _lte_factor(ts, kk, order)
            pred = xs[-1] + kk * xdot0 if q == 0 else _extrapolate(xs[-(q + 1) :], ts[-(q + 1) :], t + kk)
            scale = 1.0 + _field_norm(y, o.B)
            err = float(np.max(fac * _field_norm(y - pred, o.B) / (fs.tol * scale)))
            if err > 1.0:
                rej_err += 1
                streak += 1
                k = kk * max(0.2, 0.9 * err ** (-1.0 / (order + 1)))
                if k < 1e-14 * max(1.0, t):
                    stop = FlowStop.STEP_UNDERFLOW
                    break
                continue
        # accept
        nstep += 1
        streak = 0
        t = target if snap_hit else t + kk
        xs.append(y)
        ts.append(t)
        if len(xs) > 3:
            xs.pop(0)
            ts.pop(0)
        ry = rhs(y, p, fs)  # the exact semi-discrete right-hand side at the new state
        st.nmob += 1
        vel, rate = vel_rate((ry.vt, ry.vn, ry.flux), ry.h, ry.xdot)
        N_y = N_of(y)
        is_event = N_y != N_prev
        crossed = not fs.adaptive and snap_i < len(snap_times) and t >= snap_times[snap_i] * (1 - 1e-12)
        row = record(
            nstep,
            t,
            kk,
            order,
            y,
            ry.dEdt,
            (E_y - E_prev) / kk,
            ry.dissipation,
            vel,
            rate,
            nit,
            err,
            snap_hit or is_event or crossed,
        )
        if is_event:
            events.append(
                {
                    "t": t,
                    "t_prev": t - kk,
                    "step": nstep,
                    "N_from": int(N_prev),
                    "N_to": int(N_y),
                    "kind": "merger" if N_y < N_prev else "creation",
                }
            )
        N_prev, E_prev, lam = N_y, E_y, lam_y
        if callback is not None:
            callback(row)
        if t >= fs.t_end * (1 - 1e-12):
            stop = FlowStop.T_END
            break
        if fs.react > 0:
            # driven: at a stationary state the velocities balance the reaction, only ẋ vanishes
            if nstep >= 3 and rate <= fs.stat_vel:
                stop = FlowStop.STATIONARY
                break
        elif nstep >= 3 and abs(ry.dEdt) <= fs.stat_dE * max(1.0, abs(E_y)) and vel <= fs.stat_vel:
            stop = FlowStop.STATIONARY
            break
        if fs.adaptive:
            grow = 2.0 if err == 0 else min(2.0, max(0.2, 0.9 * err ** (-1.0 / (order + 1))))
            k = min(kk * grow, dt_max)
    if not snapshots or snapshots[-1][0] != len(series["t"]) - 1:
        snapshots.append((len(series["t"]) - 1, series["t"][-1], np.array(xs[-1])))
    ser = {kk: np.asarray(v) for kk, v in series.items()}
    stats = {
        "steps": nstep,
        "rejected_error": rej_err,
        "rejected_energy": rej_energy,
        "rejected_newton": rej_newton,
        "mobility_builds": st.nmob,
        "newton_iterations": st.nnewton,
        "factorisations": st.nlu,
        "velocity_grid": dyn(p, fs).mg,
        "projection_of_start": float(np.max(np.abs(x0p - np.asarray(x0, float)))),
        "wall_s": time.perf_counter() - t_wall,
        "max_res_turning": float(np.max(ser["res_turning"])),
        "max_res_mass": float(np.max(ser["res_mass"])),
        "max_res_closure": float(np.max(ser["res_closure"])),
        "max_energy_rise": float(np.max(np.diff(ser["E"]))) if ser["E"].size > 1 else 0.0,
    }
    return FlowResult(p, fs, ser, snapshots, events, np.array(xs[-1]), stop, stats)
