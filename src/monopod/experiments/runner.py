"""One run of a sweep: a validated point (`space`) in, one row of summaries out.

`run_point` runs `scenarios.run_scenario` with the point's terrain, friction, speed,
controller overrides, robot overrides and robustness knobs, the log kept at a low rate
(`LOG_RATE_HZ`: the summary, strides and peaks are computed from every tick anyway), and
returns the row: the point, status "ok" (no fall), "fell" or "error" (the run raised; the
reason and a short traceback), the run's summaries in SI and what it cost (wall time, the
worker, the worker's peak resident memory). It never raises: an exception is a row.

Full logs (result.npz + summary.json, the `monopod scenario` format) are written only when
asked, under `log_dir/<run_id>/`.
"""

from __future__ import annotations

import json
import math
import os
import socket
import time
import traceback
from pathlib import Path
from typing import Any

from .space import CFG_PREFIX, CONTROLLER, ROBOT_PREFIX, TUNED_PREFIX, run_id

LOG_RATE_HZ = 10.0  # stored log rate of a sweep run (a 150 s run: 1500 rows, 350 kB)
CRASH_HOOK_ENV = "MONOPOD_SWEEP_TEST_CRASH"  # tests only: "name=value" -> os._exit(3)
# (name: a parameter or run_id): the worker process dies in the middle of that run

# the summary columns of a row (contract: docs/file-formats.md, runs.parquet)
SUMMARY_COLUMNS = (
    "status", "failure_reason", "error", "end_time_s", "duration_s", "strides",
    "steady_speed_cm_s", "speed_std_cm_s", "desired_speed_cm_s", "average_speed_cm_s",
    "distance_cm", "energy_per_stride_J", "steady_energy_per_stride_J",
    "gait_energy_per_stride_J", "cot", "max_friction_ratio", "landings_outside_cone_pct",
    "peak_tau_hip_Nm", "peak_force_leg_N", "slip_distance_cm", "terrain", "wall_s", "worker",
    "peak_rss_mb",
)


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far [MiB] (Linux: ru_maxrss in kiB)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def knobs_of(point: dict[str, Any], params) -> Any:
    """The robustness knobs (`control.robust.Knobs`) of a point, normalized, or None."""
    from ..control.robust import Knobs

    u = params.units
    cm, deg, v = u.factor("length_cm"), u.factor("angle_deg"), u.factor("speed_cm")
    rate = deg / u.time_s
    sp, sa = point["noise_pos_cm"] / cm, point["noise_angle_deg"] / deg
    sv, sr = point["noise_vel_cm_s"] / v, point["noise_rate_deg_s"] / rate
    k = Knobs(noise_std=(sp, sp, sa, sa, sp, sv, sv, sr, sr, sv),
              noise_seed=point["noise_seed"], delay_ticks=point["delay_ticks"],
              saturation=point["saturation"], mismatch_mass=point["mismatch_mass"],
              mismatch_inertia=point["mismatch_inertia"])
    return k if (k.wraps or k.mismatched) else None


def terrain_of(point: dict[str, Any]):
    """The point's terrain: `TerrainSpec.implied` (the kind from slope_deg and sigma_cm, the
    rough options where the ground is rough)."""
    from ..terrain_spec import TerrainSpec

    return TerrainSpec.implied(point).build()


def scenario_kwargs(point: dict[str, Any]) -> dict[str, Any]:
    """The arguments of `run_scenario` for a validated point (without the knobs)."""
    from ..errors import ParameterError
    from ..scenarios import load_scenario_gait, scenario

    overrides = {k[len(CFG_PREFIX):]: v for k, v in point.items() if k.startswith(CFG_PREFIX)}
    robot = {k[len(ROBOT_PREFIX):]: v for k, v in point.items() if k.startswith(ROBOT_PREFIX)}
    kw: dict[str, Any] = dict(
        terrain=terrain_of(point), duration_s=point["duration_s"],
        speed_cm_s=point["speed_cm_s"], gait_family=point["gait_family"],
        gait_speed_cm_s=point["gait_speed_cm_s"],
        friction=point["friction_mu"], control_rate_hz=point["control_rate_hz"], **overrides)
    if point.get(CONTROLLER, "paper") == "tuned":
        kw["controller"] = point[CONTROLLER]
        kw["tuned"] = tuned_of(point)
    if robot:
        sc = scenario(point["scenario"])
        gait = load_scenario_gait(sc, family=point["gait_family"],
                                  speed_cm_s=point["gait_speed_cm_s"])
        try:
            kw["robot"] = gait.robot_params.replace(**robot)
        except ParameterError as exc:
            raise ParameterError(ROBOT_PREFIX + exc.field if exc.field in robot else exc.field,
                                 exc.value, exc.allowed) from None
    return kw


def tuned_of(point: dict[str, Any]):
    """The tuned controller's levers of a point: the preset (`control.tuned.tuned_preset`)
    with the point's tuned.* levers; None for the paper's controller."""
    if point.get(CONTROLLER, "paper") != "tuned":
        return None
    from ..control.tuned import tuned_preset

    lev = {k[len(TUNED_PREFIX):]: v for k, v in point.items() if k.startswith(TUNED_PREFIX)}
    return tuned_preset(scenario=point["scenario"]).replace(**lev)


def preflight(points: list[dict[str, Any]]) -> None:
    """Check, before any run, what only building a run can check: the robot overrides, the
    controller configuration (cfg.*) and the knobs of every distinct combination in
    `points` (a ParameterError naming the field)."""
    from .. import terrain as terrain_mod
    from ..errors import ParameterError
    from ..params import RobotParams
    from ..scenarios import build_controller, load_scenario_gait, scenario

    seen: set[str] = set()
    for p in points:
        key = json.dumps({k: v for k, v in p.items() if k.startswith((CFG_PREFIX,
                          ROBOT_PREFIX, TUNED_PREFIX)) or k in (
                          "scenario", "gait_family", "gait_speed_cm_s", "speed_cm_s",
                          CONTROLLER)}, sort_keys=True, default=str)
        if key in seen:
            continue
        seen.add(key)
        kw = scenario_kwargs(p)
        sc = scenario(p["scenario"])
        knobs_of(p, RobotParams.reference())
        overrides = {k[len(CFG_PREFIX):]: v for k, v in p.items() if k.startswith(CFG_PREFIX)}
        if sc.open_loop:
            continue
        if p.get(CONTROLLER) == "learned":  # the shipped policy file, checked once
            from ..learning.policy import load_policy

            load_policy()
            continue
        from ..scenarios import tracked_gait_speed

        g = tracked_gait_speed(p["scenario"], kw["speed_cm_s"], kw["gait_speed_cm_s"])
        gait = load_scenario_gait(sc, family=kw["gait_family"], speed_cm_s=g)
        try:
            build_controller(sc, gait, duration=1.0, controller=p.get(CONTROLLER, "paper"),
                             tuned=tuned_of(p), terrain=terrain_mod.Flat(), **overrides)
        except ParameterError as exc:
            raise ParameterError(CFG_PREFIX + exc.field if f"{CFG_PREFIX}{exc.field}" in p
                                 else exc.field, exc.value, exc.allowed) from None
        except (TypeError, ValueError, KeyError) as exc:
            names = ", ".join(CFG_PREFIX + k for k in overrides) or "the configuration"
            raise ParameterError(names, [p[CFG_PREFIX + k] for k in overrides],
                                 f"is not a valid controller configuration ({exc})") from None


def _finite(v: Any) -> float | None:
    if v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def summary_row(s: dict[str, Any]) -> dict[str, Any]:
    """The summary columns of a row from a `run_scenario` summary."""
    return {
        "status": "fell" if s["fell"] else "ok",
        "failure_reason": s["failure"] or "",
        "error": "",
        "end_time_s": float(s["duration_s"]),
        "strides": int(s["strides"]),
        "steady_speed_cm_s": _finite(s.get("steady_speed_cm_s")),
        "speed_std_cm_s": _finite(s.get("speed_std_cm_s")),
        "desired_speed_cm_s": _finite(s.get("desired_speed_cm_s")),
        "average_speed_cm_s": _finite(s.get("average_speed_cm_s")),
        "distance_cm": _finite(s.get("distance_cm")),
        "energy_per_stride_J": _finite(s.get("energy_per_stride_J")),
        "steady_energy_per_stride_J": _finite(s.get("steady_energy_per_stride_J")),
        "gait_energy_per_stride_J": _finite(s.get("gait_energy_per_stride_J")),
        "cot": _finite(s.get("cot")),
        "max_friction_ratio": _finite(s.get("max_friction_ratio")),
        "landings_outside_cone_pct": _finite(s.get("landings_outside_cone_pct")),
        "peak_tau_hip_Nm": _finite(s.get("peak_tau_hip_Nm")),
        "peak_force_leg_N": _finite(s.get("peak_force_leg_N")),
        "slip_distance_cm": _finite(s.get("slip_distance_cm")),
        "terrain": str(s.get("terrain", "")),
    }


def error_row(point: dict[str, Any], reason: str, detail: str = "", *,
              worker: str = "", wall_s: float | None = None) -> dict[str, Any]:
    """The row of a run that raised or whose worker died."""
    row: dict[str, Any] = {"run_id": run_id(point), **point}
    row.update({c: None for c in SUMMARY_COLUMNS})
    row.update(status="error", failure_reason="", error=(reason + ("\n" + detail if detail
                                                                   else ""))[:4000],
               duration_s=point["duration_s"], worker=worker, wall_s=wall_s, terrain="")
    return row


def run_point(point: dict[str, Any], log_dir: str | None = None,
              log_rate_hz: float | None = LOG_RATE_HZ) -> dict[str, Any]:
    """Run one validated point; the row (never raises)."""
    from .._compiling import compile_seconds

    c0, t0 = compile_seconds(), time.perf_counter()
    rid = run_id(point)
    hook = os.environ.get(CRASH_HOOK_ENV)
    if hook:  # tests: a worker that dies in the middle of a run
        k, _, v = hook.partition("=")
        if (k == "run_id" and rid == v) or (k in point and str(point[k]) == v):
            os._exit(3)
    try:
        from ..params import RobotParams
        from ..scenarios import run_scenario

        kw = scenario_kwargs(point)
        knobs = knobs_of(point, RobotParams.reference())
        rate = point["control_rate_hz"]
        lr = None if log_rate_hz is None or log_dir is not None else _log_rate(rate,
                                                                               log_rate_hz)
        if point.get(CONTROLLER) == "learned":  # checked by space._check_learned
            from ..learning.evaluate import run_learned

            run = run_learned(None, terrain=kw["terrain"], duration_s=point["duration_s"],
                              friction=point["friction_mu"], speed_cm_s=point["speed_cm_s"],
                              log_rate_hz=lr)
        else:
            run = run_scenario(point["scenario"], log_rate_hz=lr, knobs=knobs, **kw)
        row = {"run_id": rid, **point, **summary_row(run.summary)}
        if log_dir is not None:
            d = Path(log_dir) / rid
            run.result.save(d / "result.npz")
            from ..io import atomic_write

            text = json.dumps(run.summary, indent=2, default=float) + "\n"
            atomic_write(d / "summary.json", lambda tmp: Path(tmp).write_text(text))
    except Exception as exc:  # noqa: BLE001 - a run that raises is a row, not the end
        tb = traceback.format_exc(limit=6)
        row = error_row(point, f"{type(exc).__name__}: {exc}", tb)
    row["duration_s"] = point["duration_s"]
    row["wall_s"] = time.perf_counter() - t0 - (compile_seconds() - c0)  # compiling apart
    row["worker"] = worker_name()
    row["peak_rss_mb"] = peak_rss_mb()
    return row


def _log_rate(control_rate: float, wanted: float) -> float:
    """The largest rate <= wanted that divides the control rate into whole ticks."""
    return control_rate / max(1, math.ceil(control_rate / wanted - 1e-9))
