"""The learned controller run as Table I's scenarios are, and measured beside the paper's.

- `run_learned(policy, terrain=..., duration_s=...)`: the policy inside the simulator's
  1 kHz loop (`LearnedPolicy.controller`), from scenario 5's start (the apex of the
  ``clear4cm`` gait at the policy's speed), at `simulate`'s rtol 1e-9, summarized with the
  keys of `run_scenario` (so `monopod scenario 5 --controller learned` prints and plots it
  like the others);
- `survival_sweep(...)`: over terrain seeds and sigmas, how many runs of each controller
  ("paper": scenario 5, or a policy file) hop `duration_s` without a fall.

Evaluation seeds are below `curriculum.TRAIN_SEED_MIN` (training draws its grounds at or
above it), so no evaluation ground was seen in training.
"""

from __future__ import annotations

from .. import terrain as terrain_mod
from ..errors import ParameterError, check_range
from .curriculum import TRAIN_SEED_MIN
from .policy import LearnedPolicy, load_policy, policy_gait


def run_learned(policy: LearnedPolicy | str | None = None, *, terrain=None,
                duration_s: float = 150.0, friction: float = 1.0, rtol: float = 1e-9,
                speed_cm_s: float | None = None, progress: bool = False,
                log_rate_hz: float | None = None, knobs=None):
    """Run the learned controller (module docstring); returns a `ScenarioRun` whose
    `controller` is the paper's law under it (its decisions: the desired trajectory).
    knobs: `control.robust.Knobs` of sensor noise and delay around the policy's law (a
    model mismatch or a saturation does not apply to a policy and is refused)."""
    from ..describe import terrain_text
    from ..scenarios import (
        ScenarioRun,
        add_steady_energy,
        build_controller,
        initial_state,
        scenario,
        steady_speed,
    )
    from ..simulator import simulate

    pol = policy if isinstance(policy, LearnedPolicy) else load_policy(policy)
    check_range("duration_s", duration_s, 0.0, 1e5, lo_open=True, unit="s")
    ter = terrain if terrain is not None else terrain_mod.Flat()
    gait = policy_gait(pol)
    p = gait.robot_params
    sf = p.units.factor("speed_cm")
    v_cm = pol.meta["speed_cm_s"] if speed_cm_s is None else check_range(
        "speed_cm_s", speed_cm_s, 0.0, 25.0, unit="cm/s")
    v_des = v_cm / sf
    duration = duration_s / p.units.time_s
    ctl = pol.controller(ter, duration=duration + 1.0, gait=gait, desired_speed=v_des)
    law_base = ctl.base
    if knobs is not None:
        if knobs.mismatched or knobs.saturation is not None:
            raise ParameterError("knobs", knobs, "a learned policy takes sensor noise and "
                                 "delay only (no model mismatch, no saturation)")
        ctl = knobs.apply(ctl, p)
    base = law_base or build_controller(scenario(5), gait, duration=duration + 1.0,
                                                     desired_speed=v_des)
    res = simulate(p, ter, ctl, duration=duration, initial_state=initial_state(gait, ter),
                   control_rate_hz=1000.0, friction=friction, rtol=rtol, progress=progress,
                   log_rate_hz=log_rate_hz)
    s = res.summary()
    v_st, v_sd, n_st = steady_speed(res)
    s.update({
        "scenario": 5, "scenario_feature": f"learned policy ({pol.mode})",
        "gait": {"family": gait.info.get("family"), "speed_cm_s": gait.speed_cm_s,
                 "period_s": gait.period * p.units.time_s,
                 "why": "the gait the policy's environment starts from"},
        "gait_energy_per_stride_J": gait.work_positive_J,
        "desired_speed_cm_s": v_cm, "steady_speed_cm_s": v_st * sf,
        "speed_std_cm_s": v_sd * sf, "steady_strides": n_st,
        "terrain": terrain_text(ter, p.units, short=True), "friction_mu": friction,
        "control_rate_hz": 1000.0,
        "wall_s": res.wall_s, "compile_s": res.compile_s,  # the stepping; compiling apart
        "controller": {"actuation": "force", "policy": {k: pol.meta.get(k) for k in (
            "mode", "algorithm", "seed", "steps", "wall_s", "command", "net_sha256")},
            "policy_file": pol.path, "action_rate_hz": 1000.0 / pol.frame_skip,
            "trained_action_rate_hz": 1000.0 / pol.meta.get("trained_frame_skip",
                                                            pol.frame_skip),
            # (`at_level_frame_skip`: the rate over level ground; None: one rate)
            "level_action_rate_hz": (None if pol.level_frame_skip is None
                                     else 1000.0 / pol.level_frame_skip)},
    })
    add_steady_energy(s, res, gait)
    return ScenarioRun(scenario(5), gait, base, res, s)


def survived_grounds(pol: LearnedPolicy, *, sigma_cm: float, join: str, seeds,
                     duration_s: float, friction: float = 1.0) -> int:
    """How many of the rough grounds (`seeds`, `sigma_cm`, `join`; flat ground at sigma 0)
    the policy survives for `duration_s`, counted as `monopod reproduce` counts (no fall, at
    least half the desired speed): the validation of a training and of a soup."""
    from ..experiments.tune import survives
    from ..terrain_spec import make_terrain

    ok = 0
    for seed in seeds:
        ter = (make_terrain("rough", sigma_cm=sigma_cm, seed=int(seed), join=join)
               if sigma_cm > 0 else None)
        s = run_learned(pol, terrain=ter, duration_s=duration_s, friction=friction,
                        log_rate_hz=10.0).summary
        ok += survives({**s, "status": "fell" if s["fell"] else "ok"})
    return ok


def _check_seeds(seeds) -> list[int]:
    out = [int(s) for s in seeds]
    if not out:
        raise ParameterError("seeds", seeds, "must name at least one terrain seed")
    bad = [s for s in out if not 0 <= s < TRAIN_SEED_MIN]
    if bad:
        raise ParameterError("seeds", bad[:3], f"evaluation seeds must lie in [0, "
                             f"{TRAIN_SEED_MIN}) (training draws its grounds above)")
    return out


def survival_sweep(controllers: dict, sigmas_cm, seeds, *, duration_s: float = 30.0,
                   friction: float = 1.0, rtol: float = 1e-9, join: str = "linear",
                   on_run=None) -> list[dict]:
    """For each controller (name -> "paper" or a policy / policy file), sigma [cm] and seed:
    one run on rough ground joined by `join` ("linear" or "steps", 1 mm risers); returns
    rows (controller, join, sigma_cm, seed, fell, failure_time_s, failure, wall_s,
    energy_per_stride_J)."""
    from ..scenarios import run_scenario
    from ..terrain_spec import make_terrain

    seeds = _check_seeds(seeds)
    pols = {k: (v if isinstance(v, LearnedPolicy) or v == "paper" else load_policy(v))
            for k, v in controllers.items()}
    rows = []
    for name, pol in pols.items():
        for sig in sigmas_cm:
            for seed in seeds:
                ter = (make_terrain("rough", sigma_cm=float(sig), seed=seed, join=join)
                       if sig > 0 else terrain_mod.Flat())
                if not isinstance(pol, LearnedPolicy):
                    run = run_scenario(5, terrain=ter, duration_s=duration_s,
                                       friction=friction, rtol=rtol, log_rate_hz=10.0)
                else:
                    run = run_learned(pol, terrain=ter, duration_s=duration_s,
                                      friction=friction, rtol=rtol, log_rate_hz=10.0)
                s = run.summary
                row = {"controller": name, "join": join, "sigma_cm": float(sig), "seed": seed,
                       "fell": bool(s["fell"]), "failure_time_s": s.get("failure_time_s"),
                       "failure": s["failure"], "wall_s": s["wall_s"],
                       "energy_per_stride_J": s["energy_per_stride_J"]}
                rows.append(row)
                if on_run is not None:
                    on_run(row)
    return rows
