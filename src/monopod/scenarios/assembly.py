"""A scenario run assembled: the tracked gait (the library speed rule), the controller
(the paper's law, its open-loop replay, or the tuned levers around the law) and the
initial state at the gait's flight apex."""

from __future__ import annotations

from .. import terrain as terrain_mod
from ..control.paper import paper_controller
from ..errors import ParameterError
from .presets import Scenario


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
    from ..control.tuned import CONTROLLERS, TunedConfig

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
        from ..control.tuned import tuned_controller, tuned_preset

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
