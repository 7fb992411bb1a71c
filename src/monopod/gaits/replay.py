"""Open-loop, motor-level replay of a gait in the simulator (docs/gaits.md, "Validation").

The simulator's motor-level controller sets the motor positions to u(t_k) at every control
tick and holds the motor velocity over the tick. Holding u'(t_k) would bias the SEA damper
force b (u' - q') by b u'' dt / 2 on average over a tick (first order in dt); holding the
velocity at the tick's midpoint, u'(t_k + dt/2), makes that error zero-mean (second order).
The command table is computed once (the replay is open loop) and read by a compiled
controller, so a replay runs entirely inside the simulator's compiled loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..params import RobotParams
from .gait import Gait, gait_motor_command


@njit(cache=True)
def _table_step(t, q, qd, u, phase, params, state, cmd):
    # params = [dt, n, u0, u1, ud0, ud1 (tick 0), u0, u1, ud0, ud1 (tick 1), ...]
    dt = params[0]
    n = int(params[1])
    k = int(t / dt + 0.5)
    if k > n - 1:
        k = n - 1
    base = 2 + 4 * k
    for i in range(4):
        cmd[i] = params[base + i]


def motor_command_table(gait: Gait, t_start: float, duration: float, dt: float,
                        *, midpoint: bool = True) -> np.ndarray:
    """(n_ticks, 4) rows [u(t_k), u'(t_k + dt/2)] (or u'(t_k)) for t_k = t_start + k dt."""
    n = int(math.ceil(duration / dt - 1e-9)) + 1
    tk = t_start + dt * np.arange(n)
    u, _ = gait_motor_command(gait, tk)
    _, ud = gait_motor_command(gait, tk + (0.5 * dt if midpoint else 0.0))
    return np.hstack([u, ud])


def replay_controller(gait: Gait, duration: float, *, t_start: float = 0.0,
                      control_rate_hz: float = 1000.0, midpoint: bool = True):
    """A compiled motor-level controller replaying `gait` from stride time `t_start` for
    `duration` (normalized), for `monopod.simulate(..., control_rate_hz=...)`."""
    from ..simulator import CompiledController

    params = RobotParams.from_dict(gait.params)
    dt = 1.0 / control_rate_hz / params.units.time_s
    table = motor_command_table(gait, t_start, duration, dt, midpoint=midpoint)
    flat = np.concatenate([[dt, table.shape[0]], table.ravel()])
    return CompiledController(_table_step, flat, np.zeros(1), actuation="motor",
                              name="gait replay", info={"t_start": t_start,
                                                        "midpoint_velocity": midpoint})


@dataclass
class ReplayResult:
    """One stride replayed open loop from the apex: errors against the gait."""

    max_position_error: float  # max over the logged ticks of |q - q_gait|
    max_velocity_error: float  # same for q'
    end_error: float  # |[q, q'] - gait| at the end (apex after one period)
    touchdown_time_error: float
    liftoff_time_error: float
    failed: bool
    failure: str
    events: list


def replay_stride(gait: Gait, *, control_rate_hz: float = 1000.0, midpoint: bool = True,
                  strides: int = 1) -> ReplayResult:
    """Simulate `strides` strides open loop from the gait's flight apex and compare."""
    from ..simulator import State, simulate

    params = RobotParams.from_dict(gait.params)
    ta = float(gait.info["t_apex"])
    duration = strides * gait.period
    q0, qd0 = gait.state(ta)
    u0, _ = gait_motor_command(gait, ta)
    ctrl = replay_controller(gait, duration, t_start=ta, control_rate_hz=control_rate_hz,
                             midpoint=midpoint)
    res = simulate(params, controller=ctrl, duration=duration, control_rate_hz=control_rate_hz,
                   initial_state=State(q=tuple(q0), qd=tuple(qd0), u=tuple(u0)))
    qg, qdg = gait.state(ta + res.t)
    # the logged row of a tick with an impact inside holds the pre-impact state; compare
    # rows away from the gait's own switch times only where the phases agree
    phase_g = np.array([0 if gait.phase_of(t) == "flight" else 1 for t in ta + res.t])
    ok = phase_g == res.phase
    ep = float(np.abs(res.q - qg)[ok].max())
    ev = float(np.abs(res.qd - qdg)[ok].max())
    zg = np.concatenate(gait.state(ta + duration))
    end = float(np.abs(res.final_state[:10] - zg).max())
    td = res.event_times("touchdown")
    lo = res.event_times("liftoff")
    td_g = gait.durations["flight"] - ta
    lo_g = gait.period - ta
    return ReplayResult(
        max_position_error=ep, max_velocity_error=ev, end_error=end,
        touchdown_time_error=float(abs(td[0] - td_g)) if td.size else math.inf,
        liftoff_time_error=float(abs(lo[0] - lo_g)) if lo.size else math.inf,
        failed=res.failed, failure=res.failure_reason,
        events=[(e["kind"], e["t"]) for e in res.events()],
    )
