"""Closed-loop Floquet analysis of scenarios 4 and 5 on flat ground."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from .. import terrain as terrain_mod
from ..control.paper import paper_controller
from ..errors import ParameterError
from .assembly import initial_state, load_scenario_gait, tracked_gait_speed
from .presets import scenario
from .run import run_scenario


def scenario_floquet(n: int, *, speed_cm_s: float | None = None, gait_family: str | None = None,
                     step: float = 1e-5, control_rate_hz: float = 1000.0,
                     settle_s: float = 30.0, u_frozen: float | None = None, **overrides):
    """Closed-loop Floquet multipliers of scenario 4 or 5 on flat ground (the latter with
    the regulator frozen at u: `u_frozen`, or the u it settles at after `settle_s`).

    The apex map restarts the controller at every evaluation with its memory synchronized
    to the apex (the modifier's clock at the nominal apex time, its transition memory
    anchored on the start state), so the map depends on the start state only. It is
    linearized on the closed loop's own periodic orbit, found by Newton from the apex after
    `settle_s` of hopping. Returns (FloquetResult, info)."""
    from ..gaits.floquet import ApexSection, fixed_point, monodromy
    from ..simulator.result import EVENT_CODES

    if n not in (4, 5):
        raise ParameterError("scenario", n, "Floquet analysis is for scenarios 4 and 5")
    sc = scenario(n)
    g_speed = tracked_gait_speed(n, speed_cm_s)
    gait = load_scenario_gait(sc, family=gait_family, speed_cm_s=g_speed)
    p = gait.robot_params
    sf = p.units.factor("speed_cm")
    v_des = speed_cm_s / sf if (n == 5 and speed_cm_s is not None) else None
    info: dict[str, Any] = {}
    if n == 5:
        if u_frozen is None:
            run = run_scenario(5, duration_s=settle_s, speed_cm_s=speed_cm_s,
                               gait_family=gait_family, friction=math.inf, **overrides)
            u_frozen = float(run.decisions()["u"][-1])
        info["u_frozen"] = u_frozen
        overrides = {**overrides, "learn": False, "u0": u_frozen, "regulator": True,
                     "du_scale": 0.0}
    cfg = replace(sc.config, **overrides) if overrides else sc.config
    if v_des is not None:
        cfg = cfg.replace(v_des=v_des)
    t_apex = float(gait.info["t_apex"])

    def factory():
        return paper_controller(gait, cfg, t_start=t_apex, name=f"scenario {n} (Floquet)")

    # the closed loop's own orbit: hop for settle_s, take the last apex state
    from ..simulator import simulate

    res = simulate(p, None, factory(), duration_s=settle_s,
                   initial_state=initial_state(gait, terrain_mod.Flat()),
                   control_rate_hz=control_rate_hz)
    if res.failed:
        raise ParameterError("scenario", n, f"falls on flat ground ({res.failure_reason})")
    code = EVENT_CODES["apex"]
    z_apex = res.ev_z[res.ev_kind == code][-1][:12]
    # force level: the motor positions do not act on the dynamics (tau = cmd), so they are
    # no coordinates of the map (they would only add neutral multipliers 1); with the motor
    # velocity held over a tick they set the spring's force within it: coordinates
    motors = cfg.actuation == "motor"
    section = ApexSection(p, include_motors=motors, x=float(z_apex[0]),
                          u=(float(z_apex[10]), float(z_apex[11])))
    r0 = section.reduce(z_apex)
    duration = 1.5 * gait.period + 0.2
    kw = dict(section=section, duration=duration, control_rate_hz=control_rate_hz)
    try:
        r0, hist = fixed_point(p, factory, r0, step=step, **kw)
        info["newton_residuals"] = hist
        info["refined"] = True
    except Exception as exc:  # noqa: BLE001 - report and linearize where it settled
        info["refined"] = False
        info["refine_error"] = str(exc)
    fr = monodromy(p, factory, r0, step=step, **kw)
    info.update(scenario=n, gait_family=gait.info.get("family"), gait_speed_cm_s=gait.speed_cm_s,
                settle_s=settle_s)
    return fr, info
