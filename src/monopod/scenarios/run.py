"""A run of one of Table I's scenarios (`run_scenario`) and its summary in SI: the steady
speed and the energy per stride over the run's second half beside the tracked gait's."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import terrain as terrain_mod
from ..control.paper import replay_decisions
from ..describe import terrain_text
from ..errors import check_range
from .assembly import (
    build_controller,
    check_controller,
    initial_state,
    load_scenario_gait,
    tracked_gait_speed,
)
from .presets import Scenario, scenario


@dataclass
class ScenarioRun:
    """A finished scenario run: the simulation result, its summary (SI) and what it ran."""

    scenario: Scenario
    gait: Any
    controller: Any
    result: Any
    summary: dict[str, Any]

    def decisions(self) -> dict[str, np.ndarray]:
        """The controller's per-tick decisions (q_des, ...; `paper.replay_decisions`); for
        the open-loop replay, the gait's state on the replay clock."""
        if "tuned" in self.controller.info:
            from ..control.tuned import replay_tuned

            return replay_tuned(self.controller, self.result)
        if self.scenario.open_loop:
            q, qd = self.gait.state(float(self.gait.info["t_apex"]) + self.result.t)
            return {"q_des": q, "qd_des": qd}
        return replay_decisions(self.controller, self.result)


def steady_speed(result) -> tuple[float, float, int]:
    """(average speed over the second half of the run, std of the per-stride speeds of the
    strides that start in it, their count), normalized."""
    t_end = result.end_time
    t_half = 0.5 * t_end
    t, x = result.t, result.q[:, 0]
    if t.size < 2:
        return math.nan, math.nan, 0
    k = int(np.searchsorted(t, t_half))
    k = min(k, t.size - 2)
    x_end = float(result.final_state[0])
    v = (x_end - x[k]) / (t_end - t[k]) if t_end > t[k] else math.nan
    st = result.strides()
    sel = st["t_start"] >= t_half
    sp = st["speed"][sel]
    return v, float(np.std(sp)) if sp.size else math.nan, int(sp.size)


def add_steady_energy(summary: dict, res, gait) -> None:
    """Into a run's summary: the positive motor work per stride over the second half
    [J] and its excess over the tracked gait's optimum (a run without strides there: none)."""
    if summary["energy_per_stride_J"] is None or not summary["strides"]:
        return
    st = res.strides()
    sel = st["t_start"] >= 0.5 * res.end_time
    if np.any(sel):
        e = float(np.mean(st["positive_work"][sel]) * res.params.units.energy_J)
        summary["steady_energy_per_stride_J"] = e
        summary["steady_energy_vs_gait"] = e / gait.work_positive_J - 1.0


def run_scenario(n: int, *, terrain: terrain_mod.Terrain | None = None,
                 duration_s: float = 150.0, speed_cm_s: float | None = None,
                 gait_family: str | None = None, gait_speed_cm_s: float | None = None,
                 friction: float | None = 1.0, control_rate_hz: float = 1000.0,
                 rtol: float = 1e-9, progress: bool = False, log_rate_hz: float | None = None,
                 max_memory_mb: float | None = None, robot=None, knobs=None,
                 controller: str = "paper", tuned=None,
                 **overrides) -> ScenarioRun:
    """Run Table I's scenario n on `terrain` (default flat) for `duration_s` seconds.

    speed_cm_s: scenario 5's desired speed (default the gait's); for 1-4 the library speed
    of the tracked gait (default the preset's). gait_family / gait_speed_cm_s override the
    tracked gait. friction: Coulomb coefficient of the contact (None: no slip). overrides:
    PaperConfig fields (scenarios 2-5). log_rate_hz: the stored log's rate (`simulate`;
    default every control tick); max_memory_mb: its memory budget (`simulate`'s). robot:
    the simulated robot's RobotParams (default the
    gait's, which stays the controller's model). knobs: `robust.Knobs` (sensor noise,
    delay, saturation, model mismatch) applied to the controller the loop runs; the
    returned run's `controller` is the bare law (its `decisions` replay it on the true
    state). controller: "paper" (Table I's law, the default) or "tuned" (the same law inside
    the levers of `tuned`, a `tuned.TunedConfig`; default the tuned preset; the tracked
    gait's family is the levers' when they name one)."""
    from ..simulator import simulate

    sc = scenario(n)
    check_controller(controller, n, tuned)
    if controller == "tuned":
        from ..control.tuned import tuned_preset

        tuned = tuned if tuned is not None else tuned_preset(scenario=n)
        if gait_family is None and tuned.gait_family is not None:
            gait_family = tuned.gait_family
    check_range("duration_s", duration_s, 0.0, 1e5, lo_open=True, unit="s")
    ter = terrain if terrain is not None else terrain_mod.Flat()
    if speed_cm_s is not None:
        check_range("speed_cm_s", speed_cm_s, -100.0, 100.0, unit="cm/s")
    g_speed = tracked_gait_speed(n, speed_cm_s, gait_speed_cm_s)
    gait = load_scenario_gait(sc, family=gait_family, speed_cm_s=g_speed)
    p = gait.robot_params
    sf = p.units.factor("speed_cm")
    v_des = (speed_cm_s / sf) if (n == 5 and speed_cm_s is not None) else gait.speed
    duration = duration_s / p.units.time_s
    ctl = build_controller(sc, gait, duration=duration + 1.0,
                           desired_speed=v_des if n == 5 else None,
                           control_rate_hz=control_rate_hz, controller=controller,
                           tuned=tuned, terrain=ter, **overrides)
    loop_ctl = ctl if knobs is None else knobs.apply(ctl, p, robot)
    if robot is not None:
        p = robot
    state = initial_state(gait, ter)
    res = simulate(p, ter, loop_ctl, duration=duration, initial_state=state,
                   control_rate_hz=control_rate_hz, friction=friction, rtol=rtol,
                   progress=progress, log_rate_hz=log_rate_hz,
                   **({} if max_memory_mb is None else {"max_memory_mb": max_memory_mb}))
    s = res.summary()
    v_st, v_sd, n_st = steady_speed(res)
    s.update({
        "scenario": n,
        "scenario_feature": sc.feature,
        "gait": {"family": gait.info.get("family"), "speed_cm_s": gait.speed_cm_s,
                 "period_s": gait.period * p.units.time_s, "why": sc.why},
        "gait_energy_per_stride_J": gait.work_positive_J,
        "desired_speed_cm_s": v_des * sf,
        "steady_speed_cm_s": v_st * sf,
        "speed_std_cm_s": v_sd * sf,
        "steady_strides": n_st,
        "terrain": terrain_text(ter, p.units, short=True),
        "friction_mu": friction,
        "control_rate_hz": control_rate_hz,
        "controller_kind": controller,
        "wall_s": res.wall_s,  # the run's stepping; the first run's compiling apart:
        "compile_s": res.compile_s,
    })
    add_steady_energy(s, res, gait)
    if not sc.open_loop:
        s["controller"] = {k: ctl.info[k] for k in (
            "raibert_mu", "psi", "gamma0", "v_des", "t_start")}
        s["controller"]["actuation"] = ctl.actuation  # (the tuned law's may hold motors)
        s["controller"]["gain_design"] = ctl.info["gain_design"]
        if "tuned" in ctl.info:
            s["controller"]["tuned_levers"] = ctl.info["tuned"]["levers"]
    return ScenarioRun(sc, gait, ctl, res, s)
