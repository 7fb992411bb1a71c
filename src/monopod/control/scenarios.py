"""The five scenarios of the paper's Table I as named presets, and their runs.

| scenario | 1 | 2 | 3 | 4 | 5 |
|---|---|---|---|---|---|
| feature | open loop | pure feed-forward | + feedback | + trajectory modifier | + regulator |
| trajectory interpolation | - | spline | spline | linear | linear |
| stance controller | - | fwd | fwd + fb | fwd + fb | fwd + fb |
| flight controller | - | fwd | fwd + fb | fb | fb |
| soft transitions | - | no | no | yes | yes |
| Raibert's law | no | no | no | yes | yes |
| arc-shaped foot path | no | no | no | yes | yes |
| speed regulator | no | no | no | no | yes |

Scenario 1 is the open-loop motor-level replay of the gait (`gaits.replay`); 2-5 are the
paper's controller (`paper.paper_controller`) with the blocks of the table switched on.
Without the trajectory modifier (2, 3) the desired trajectory runs on the clock from the
gait's apex, phase after phase ("recorded trajectories replicated for multiple periods");
the inverse dynamics still uses the sensed contact phase.

Every run starts at the tracked gait's flight apex (its state, hip height above the terrain
under it) and lasts `duration_s` (the paper: 150 s). The tracked gaits (library families,
`gaits.library`):

* 1-3: ``standard`` at 14.5 cm/s, the flat-ground energy optimum at the paper's nominal
  speed (open-loop unstable: the gait Fig. 3 replays);
* 4: ``clear8cm`` at 3.2 cm/s: Table I's scenario 4 runs at about 3.2 cm/s and is the one
  taken onto rough ground of sigma 4.06 cm, whose sample heights the 8.12 cm foot clearance
  (2 sigma) clears;
* 5: ``clear4cm`` at 14.5 cm/s: the paper's scenario-5 speed, and a clearance of 4.06 cm
  (1.75 sigma of the paper's sigma 2.32 cm for this scenario) at two thirds of the energy
  of the higher family. For another desired speed the trajectory source takes the family's
  library gait nearest to it (the paper kept the 14.5 cm/s gait and reports that its gains
  need retuning away from it; held at one gait, speeds 10 cm/s off it need a friction
  ratio above 2, i.e. slip at mu = 1) and the regulator trims the rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .. import terrain as terrain_mod
from ..errors import ParameterError, check_range
from ..terrain_spec import KINDS, TerrainSpec
from .paper import PaperConfig, paper_controller, replay_decisions

SCENARIOS = (1, 2, 3, 4, 5)
TERRAINS = KINDS  # the terrain kinds (monopod.terrain_spec)


@dataclass(frozen=True)
class Scenario:
    """One column of Table I: the blocks, the tracked gait and why."""

    number: int
    feature: str
    config: PaperConfig | None  # None: the open-loop replay
    gait_family: str
    gait_speed_cm_s: float
    why: str
    table: dict[str, str] = field(default_factory=dict)

    @property
    def open_loop(self) -> bool:
        return self.config is None


_BASE = PaperConfig()  # scenario 4: linear, stance fwd+fb, flight fb, modifier, Raibert, arc
_FF_ONLY = PaperConfig(interpolation="spline", ff_stance=True, ff_flight=True, fb_stance=False,
                       fb_flight=False, modifier=False, raibert=False, arc=False)
_STD = "the flat-ground energy optimum at the paper's nominal speed (open-loop unstable)"

PRESETS: dict[int, Scenario] = {
    1: Scenario(1, "open loop", None, "standard", 14.5, _STD, {
        "interpolation": "-", "stance": "-", "flight": "-", "soft transitions": "-",
        "Raibert": "no", "arc": "no", "regulator": "no"}),
    2: Scenario(2, "pure feed-forward", _FF_ONLY, "standard", 14.5, _STD, {
        "interpolation": "spline", "stance": "fwd", "flight": "fwd", "soft transitions": "no",
        "Raibert": "no", "arc": "no", "regulator": "no"}),
    3: Scenario(3, "+ feedback", _FF_ONLY.replace(fb_stance=True, fb_flight=True), "standard",
                14.5, _STD, {
        "interpolation": "spline", "stance": "fwd + fb", "flight": "fwd + fb",
        "soft transitions": "no", "Raibert": "no", "arc": "no", "regulator": "no"}),
    4: Scenario(4, "+ trajectory modifier", _BASE, "clear8cm", 3.2,
                "Table I runs it at about 3.2 cm/s and onto rough ground of sigma 4.06 cm: "
                "the 8.12 cm foot clearance is 2 sigma", {
        "interpolation": "linear", "stance": "fwd + fb", "flight": "fb",
        "soft transitions": "yes", "Raibert": "yes", "arc": "yes", "regulator": "no"}),
    5: Scenario(5, "+ regulator", _BASE.replace(regulator=True), "clear4cm", 14.5,
                "the paper's scenario-5 speed; 4.06 cm clearance is 1.75 sigma of its rough "
                "ground (sigma 2.32 cm)", {
        "interpolation": "linear", "stance": "fwd + fb", "flight": "fb",
        "soft transitions": "yes", "Raibert": "yes", "arc": "yes", "regulator": "yes"}),
}


def scenario(n: int) -> Scenario:
    """The preset of Table I's scenario n (1..5)."""
    if n not in PRESETS:
        raise ParameterError("scenario", n, f"must be one of {list(SCENARIOS)}")
    return PRESETS[n]


def make_terrain(kind: str = "flat", *, params=None, **options) -> terrain_mod.Terrain:
    """A terrain in SI terms: `terrain_spec.TerrainSpec(kind, **options).build(params)`
    (slope_deg, sigma_cm, spacing_cm, seed, join, riser_mm; an option the kind does not
    take is refused)."""
    return TerrainSpec(kind, **options).build(params)


def describe_si(ter: terrain_mod.Terrain, params=None) -> str:
    """The terrain in short SI words (a table cell): "flat", "slope -10 deg", "rough sigma
    4.06 cm, seed 0" (`TerrainSpec.describe(short=True)`)."""
    from ..describe import terrain_text
    from ..params import RobotParams

    return terrain_text(ter, (params or RobotParams.reference()).units, short=True)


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
            from .tuned import replay_tuned

            return replay_tuned(self.controller, self.result)
        if self.scenario.open_loop:
            q, qd = self.gait.state(float(self.gait.info["t_apex"]) + self.result.t)
            return {"q_des": q, "qd_des": qd}
        return replay_decisions(self.controller, self.result)


def nearest_library_speed(speed_cm_s: float) -> float:
    from ..gaits.library import LIBRARY_SPEEDS_CM_S

    return min(LIBRARY_SPEEDS_CM_S, key=lambda v: abs(v - speed_cm_s))


def tracked_gait_speed(n: int, speed_cm_s: float | None,
                       gait_speed_cm_s: float | None = None) -> float | None:
    """The library speed [cm/s] of scenario n's tracked gait (None: the preset's): the one
    named by gait_speed_cm_s; else, from speed_cm_s, 1-4 the gait of that speed and 5 the
    library gait nearest the desired speed."""
    if gait_speed_cm_s is not None or speed_cm_s is None:
        return gait_speed_cm_s
    return speed_cm_s if n != 5 else nearest_library_speed(speed_cm_s)


def load_scenario_gait(sc: Scenario, *, family: str | None = None,
                       speed_cm_s: float | None = None):
    from ..gaits.library import load_library_gait

    return load_library_gait(sc.gait_speed_cm_s if speed_cm_s is None else speed_cm_s,
                             family=family or sc.gait_family)


def check_controller(controller: str, n: int, tuned=None):
    """The controller choice of a run, checked before any work: "paper" (Table I's, the
    default) or "tuned" (`tuned.TunedConfig` levers around it; scenarios 4 and 5)."""
    from .tuned import CONTROLLERS, TunedConfig

    if controller not in CONTROLLERS:
        raise ParameterError("controller", controller, f"must be one of {list(CONTROLLERS)}")
    if controller == "tuned" and n not in (4, 5):
        raise ParameterError("controller", controller, "the tuned controller wraps the "
                             "trajectory modifier and Raibert's law: scenarios 4 and 5")
    if tuned is not None and controller != "tuned":
        raise ParameterError("tuned", tuned, "levers apply to --controller tuned")
    if tuned is not None and not isinstance(tuned, TunedConfig):
        raise ParameterError("tuned", tuned, "must be a TunedConfig")
    return controller


def build_controller(sc: Scenario, gait, *, duration: float, desired_speed: float | None = None,
                     control_rate_hz: float = 1000.0, controller: str = "paper", tuned=None,
                     terrain=None, **overrides):
    """The controller of scenario `sc` tracking `gait` (normalized duration and speed);
    controller "tuned": the paper's law inside the levers `tuned` (default: the preset)."""
    check_controller(controller, sc.number, tuned)
    if controller == "tuned":
        from .tuned import tuned_controller, tuned_preset

        cfg = sc.config
        if desired_speed is not None:
            cfg = cfg.replace(v_des=desired_speed)
        if overrides:
            cfg = cfg.replace(**overrides)
        return tuned_controller(gait, cfg, tuned if tuned is not None else tuned_preset(
                                    scenario=sc.number),
                                control_rate_hz=control_rate_hz,
                                name=f"scenario {sc.number} (tuned)", terrain=terrain)
    if sc.open_loop:
        from ..gaits.replay import replay_controller

        return replay_controller(gait, duration, t_start=float(gait.info["t_apex"]),
                                 control_rate_hz=control_rate_hz)
    cfg = sc.config
    if desired_speed is not None:
        cfg = cfg.replace(v_des=desired_speed)
    if overrides:
        cfg = cfg.replace(**overrides)
    return paper_controller(gait, cfg, name=f"scenario {sc.number}")


def initial_state(gait, ter: terrain_mod.Terrain):
    """The gait's flight apex, its hip as high above the terrain under it as on flat ground."""
    from ..gaits.floquet import gait_apex
    from ..simulator import State

    za = gait_apex(gait)
    za[1] += ter.height(float(za[0]))
    return State(q=tuple(za[:5]), qd=tuple(za[5:10]), u=tuple(za[10:12]))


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
        from .tuned import tuned_preset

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
        "terrain": describe_si(ter, p),
        "friction_mu": friction,
        "control_rate_hz": control_rate_hz,
        "controller_kind": controller,
        "wall_s": res.wall_s,  # the run's stepping; the first run's compiling apart:
        "compile_s": res.compile_s,
    })
    add_steady_energy(s, res, gait)
    if not sc.open_loop:
        s["controller"] = {k: ctl.info[k] for k in ("mu", "psi", "gamma0", "v_des", "tau_start")}
        s["controller"]["actuation"] = ctl.info["config"]["actuation"]
        s["controller"]["gain_design"] = ctl.info["gain_design"]
        if "tuned" in ctl.info:
            s["controller"]["tuned_levers"] = ctl.info["tuned"]["levers"]
    return ScenarioRun(sc, gait, ctl, res, s)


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
        return paper_controller(gait, cfg, tau_start=t_apex, name=f"scenario {n} (Floquet)")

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
