"""`monopod scenario N`: run one of Table I's scenarios and report it (SI units).

Registered by the main CLI through `add_parser(subparsers)`. Writes OUT/result.npz (the
simulation result), OUT/summary.json (the `monopod simulate` keys plus scenario, gait,
gait_energy_per_stride_J, desired_speed_cm_s, steady_speed_cm_s, speed_std_cm_s (both over
the second half of the run) and wall_s) and OUT/plot.png (actual against desired q over
time, as the paper's Figs. 3 and 4). `--floquet` prints the closed-loop multipliers instead.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from ..control.tuned import packaged_tuned_help
from ..errors import ParameterError
from ..io import check_output_dir
from ..learning.policy import packaged_policies
from ..simulator.controller import LAW_ACTUATIONS as ACTUATIONS
from . import options
from ._args import UsageError, int_type, range_type, remove_stale, terrain_spec_from_args

OUT_DEFAULT = "runs/scenario"
# options of a run that --floquet (an apex-map analysis, nothing written) has no use for
RUN_ONLY = (("duration", "--duration"), ("friction", "--friction"), ("log_rate", "--log-rate"),
            ("max_memory", "--max-memory"), ("gait_speed", "--gait-speed"),
            ("out", "--out"), ("no_plot", "--no-plot"), ("progress", "--progress"))


def _print_summary(s: dict, file=None) -> None:
    file = file or sys.stdout

    def f(v, fmt):
        return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt % v

    rows = [
        ("outcome", f"FELL at {s['failure_time_s']:.3f} s: {s['failure']}" if s["fell"]
         else f"no fall in {s['duration_s']:.1f} s"),
        ("tracked gait", f"{s['gait']['family']} {s['gait']['speed_cm_s']:.1f} cm/s, "
                         f"{s['gait_energy_per_stride_J']:.3f} J/stride (optimum)"),
        ("actuation", {"force": "force (ideal SEA force loop)",
                       "force-ramp": "force-ramp (ideal SEA force loop, its reference "
                                     "ramped over each tick)",
                       "force-or-motor": "force-or-motor (ideal SEA force loop; the "
                                         "motors held where the law asks)",
                       "motor": "motor (the velocity that delivers the torque, held per "
                                "tick)"}.get(s.get("controller", {}).get("actuation"),
                                             "motor (open-loop replay)")),
        ("strides", f"{s['strides']}"),
        ("desired speed", f(s["desired_speed_cm_s"], "%.2f cm/s")),
        ("steady speed (2nd half)", f(s["steady_speed_cm_s"], "%.2f cm/s") + " +- "
         + f(s["speed_std_cm_s"], "%.2f cm/s (stride std)")),
        ("energy per stride", f(s.get("steady_energy_per_stride_J"), "%.3f J (2nd half)")
         + ("" if s.get("steady_energy_vs_gait") is None
            else f", {100 * s['steady_energy_vs_gait']:+.0f}% vs the gait")),
        ("cost of transport", f(s["cot"], "%.3f")),
        ("peak hip torque", f"{s['peak_tau_hip_Nm']:.2f} N m"),
        ("peak leg force", f"{s['peak_force_leg_N']:.1f} N"),
        ("limit violations", f"hip {s['limit_violations']['hip']}, leg "
                             f"{s['limit_violations']['leg']} control ticks"),
        ("max friction ratio", f"{s['max_friction_ratio']:.3f}"),
        ("wall time", f"{s['wall_s']:.2f} s"
         # compiling apart (summary.json's compile_s; the C callback of the law takes ~0.1 s
         # in every process, the first run's loop about a minute)
         + (f" (after {s['compile_s']:.1f} s compiling the kernels)"
            if s.get("compile_s", 0.0) >= 0.5 else "")),
    ]
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}", file=file)


def cmd_scenario(a) -> int:
    if getattr(a, "controller", None) == "learned":
        return _cmd_learned(a)
    for opt, v in (("--policy", getattr(a, "policy", None)),
                   ("--frame-skip", getattr(a, "frame_skip", None)),
                   ("--level-frame-skip", getattr(a, "level_frame_skip", None))):
        if v is not None:
            raise ParameterError(opt, v, "applies to --controller learned only")
    from ..reporting.scenario_plot import plot_scenario
    from ..scenarios import run_scenario, scenario, scenario_floquet
    from ..simulator.result import atomic_write

    sc = scenario(a.n)
    _check_combinations(a)
    terrain_spec = terrain_spec_from_args(a)  # checked before any work
    out = None if a.floquet else check_output_dir(
        "--out", a.out, ("result.npz", "summary.json") + (() if a.no_plot else ("plot.png",)))
    if a.floquet:
        if a.controller != "paper":
            raise ParameterError("--controller", a.controller, "--floquet analyses the "
                                 "paper's controller")
        if a.terrain != "flat":
            raise ParameterError("--terrain", a.terrain, "must be flat for --floquet")
        fr, info = scenario_floquet(a.n, speed_cm_s=a.speed, gait_family=a.gait_family,
                                    control_rate_hz=a.control_rate, **_actuation(a))
        print(f"monopod scenario {a.n} --floquet: closed-loop apex map, gait "
              f"{info['gait_family']} {info['gait_speed_cm_s']:.1f} cm/s"
              + (f", regulator frozen at u = {info['u_frozen']:.5f}" if "u_frozen" in info
                 else ""))
        print(f"  coordinates {' '.join(fr.names)}; fixed-point residual {fr.residual:.1e}"
              f" ({'Newton-refined' if info.get('refined') else 'not refined'})")
        print(f"  {'k':>2}  {'lambda':>22}  {'|lambda|':>9}  direction")
        for k, ev in enumerate(fr.eigenvalues):
            lam = f"{ev.real:+.6f}" + (f" {ev.imag:+.6f}i" if abs(ev.imag) > 0 else "")
            print(f"  {k + 1:>2}  {lam:>22}  {abs(ev):9.6f}  {fr.direction(k)}")
        print(f"  verdict: {'STABLE' if fr.stable else 'UNSTABLE'} closed loop "
              f"(spectral radius {fr.spectral_radius:.4f})")
        return 0
    from ..params import RobotParams

    tuned = _tuned(a)
    ter = terrain_spec.build(RobotParams.reference())
    progress = a.progress if a.progress is not None else (a.duration > 20 and sys.stderr.isatty())
    run = run_scenario(a.n, terrain=ter, duration_s=a.duration, speed_cm_s=a.speed,
                       gait_family=a.gait_family, gait_speed_cm_s=a.gait_speed,
                       friction=a.friction, control_rate_hz=a.control_rate, progress=progress,
                       controller=a.controller, tuned=tuned, log_rate_hz=a.log_rate,
                       max_memory_mb=a.max_memory, **_actuation(a))
    run.result.save(out / "result.npz")
    text = json.dumps(run.summary, indent=2, default=float) + "\n"
    atomic_write(out / "summary.json", lambda tmp: Path(tmp).write_text(text))
    if not a.no_plot:
        plot_scenario(run, out / "plot.png")
    stale = remove_stale(out, ("result.npz", "summary.json", "plot.png"),
                         ["result.npz", "summary.json"] + ([] if a.no_plot else ["plot.png"]))
    from ..control.tuned import tuned_source

    print(f"monopod scenario {a.n} ({sc.feature}) on {run.summary['terrain']}, "
          f"friction mu = {a.friction:g}, controller {a.controller}"
          + (f" (file {tuned_source(a.tuned_file)}; levers: "
             f"{', '.join(tuned.levers_on()) or 'none'})" if tuned else ""))
    _print_summary(run.summary)
    print(f"wrote {out / 'result.npz'}, {out / 'summary.json'}"
          + ("" if a.no_plot else f", {out / 'plot.png'}")
          + (f" (removed {', '.join(stale)} of an earlier run)" if stale else ""))
    return 0


def _check_combinations(a) -> None:
    """Options that the run would ignore, refused with one line naming them; then the
    defaults filled in and the run's memory planned (before any work)."""
    from ..simulator.recorder import plan_memory

    if a.floquet:
        used = [flag for dest, flag in RUN_ONLY if options.typed(a, dest)
                or (dest == "progress" and a.progress is not None)]  # --no-progress too
        if used:
            raise UsageError(f"{', '.join(used)} {'has' if len(used) == 1 else 'have'} no "
                             "effect with --floquet (it analyses the closed-loop apex map and "
                             "writes nothing); leave " + ("it" if len(used) == 1 else "them")
                             + " out")
    if a.n != 5 and a.speed is not None and a.gait_speed is not None:
        raise UsageError(f"--speed and --gait-speed both name the tracked gait of scenario "
                         f"{a.n} (--speed is a desired speed in scenario 5 only); give one")
    if not a.floquet:
        plan_memory(a.duration, a.control_rate,
                    a.control_rate if a.log_rate is None else a.log_rate,
                    max_memory_mb=a.max_memory, names=options.MEMORY_NAMES)


def _tuned(a):
    """The tuned controller's levers (--tuned-file or the preset), checked before any run."""
    from ..scenarios import check_controller

    try:
        check_controller(a.controller, a.n)
    except ParameterError as exc:  # named as the option the user typed
        raise ParameterError("--controller", a.controller, exc.allowed) from None
    if a.controller != "tuned":
        if a.tuned_file is not None:
            raise ParameterError("--tuned-file", a.tuned_file, "applies to --controller tuned")
        return None
    from ..control.tuned import tuned_preset

    return tuned_preset(a.tuned_file, scenario=a.n)


def _actuation(a) -> dict:
    """The --actuation override (scenarios 2-5; scenario 1 replays the motors already)."""
    if a.actuation is None:
        return {}
    if a.n == 1:
        raise ParameterError("--actuation", a.actuation,
                             "applies to scenarios 2-5 (scenario 1 is the motor-level replay)")
    return {"actuation": a.actuation}


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `monopod scenario`."""
    from ._args import add_terrain_args

    sp = subparsers.add_parser(
        "scenario", help="run one of the paper's Table I scenarios (1-5)",
        description="Run scenario N of the paper's Table I (1 open loop, 2 pure feed-forward, "
        "3 + feedback, 4 + trajectory modifier, 5 + speed regulator) from the tracked gait's "
        "apex; writes OUT/result.npz, OUT/summary.json and OUT/plot.png. All in SI units.")
    sp.add_argument("n", type=int_type("N", 1, 5), metavar="N", help="scenario number 1..5")
    add_terrain_args(sp)
    sp.add_argument("--speed", type=range_type("--speed", 0, 100, "cm/s"), default=None,
                    metavar="CM_S", help="scenario 5: desired speed [cm/s], in [0, 100] "
                    "(default the tracked gait's); 1-4: the speed of the tracked library gait "
                    "(default the preset's)")
    sp.add_argument("--gait-family", default=None,
                    choices=["standard", "clear4cm", "clear8cm"],
                    help="library family of the tracked gait (default: the preset's, or the "
                    "tuned levers')")
    sp.add_argument("--gait-speed", type=range_type("--gait-speed", 0, 25, "cm/s"), default=None,
                    metavar="CM_S", help="speed of the tracked library gait [cm/s], in "
                    "[0, 25] (default: 1-4 the preset's or --speed; 5 the library gait "
                    "nearest --speed, else the preset's); with --speed, scenario 5 only")
    options.add(sp, "duration", help="simulated time (the paper's: 150)", metavar="S")
    options.add(sp, "friction", metavar="MU")
    for dest in ("control_rate", "log_rate", "max_memory"):
        options.add(sp, dest)
    sp.add_argument("--actuation", choices=list(ACTUATIONS), default=None,
                    help="how the torque reaches the joints: force (ideal SEA force loop, "
                    "the torque held over each tick; the default), force-ramp (the same "
                    "loop, its torque ramped linearly from the last command to this one "
                    "over each tick) or motor (the motor velocity held over each tick; the "
                    "spring and damper carry the force)")
    sp.add_argument("--controller", choices=["paper", "tuned"], default="paper",
                    help="paper: Table I's law as published (the default); tuned: the same "
                    "law inside the tuned levers (scenarios 4, 5; docs/rough-ground.md)")
    sp.add_argument("--tuned-file", default=None, metavar="PATH",
                    help="--controller tuned: the levers from this `monopod tune` file, or "
                    f"a packaged one by name: {packaged_tuned_help()}")
    sp.add_argument("--floquet", action="store_true",
                    help="print the closed-loop Floquet multipliers instead of a run "
                    "(scenarios 4, 5; flat; no run options, nothing written) (default off)")
    sp.add_argument("--out", default=OUT_DEFAULT, metavar="DIR", action=options.Typed,
                    help=f"output folder (default {OUT_DEFAULT})")
    options.track(sp, "out")
    sp.add_argument("--no-plot", action="store_true", help="skip the PNG plot (default off)")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress bar (default: on for runs over 20 s in a terminal)")
    _add_learned(sp)
    sp.set_defaults(func=cmd_scenario)
    return sp


# -- --controller learned (monopod.learning; docs/learning.md) -------------------------------
def _add_learned(sp) -> None:
    """Add `learned` to --controller (creating the option if no other choice made it)."""
    for act in sp._actions:
        if "--controller" in act.option_strings:
            act.choices = [*act.choices, "learned"]
            break
    else:
        sp.add_argument("--controller", choices=["paper", "learned"], default="paper",
                        help="paper: the paper's controller (default); learned: the shipped "
                        "learned policy (scenario 5 only; docs/learning.md)")
    sp.add_argument("--policy", default=None, metavar="FILE",
                    help="--controller learned: a policy file or a packaged policy by name ("
                    + ", ".join(packaged_policies()) + "; default hopper_plain or "
                    "$MONOPOD_POLICY_FILE)")
    sp.add_argument("--frame-skip", type=int_type("--frame-skip", 1, 1000), default=None,
                    help="--controller learned: a plain policy's action every N 1 ms ticks "
                    "(default: the rate it was trained at, its file's frame_skip)")
    sp.add_argument("--level-frame-skip", type=int_type("--level-frame-skip", 1, 1000),
                    default=None, metavar="N",
                    help="--controller learned: a plain policy's action every N ticks where "
                    "the ground within 10 cm of the foot is level, at its own rate elsewhere "
                    "(default: its file's level_frame_skip, or one rate)")


def _cmd_learned(a) -> int:
    """`monopod scenario 5 --controller learned`: the policy in the 1 kHz loop."""
    from ..learning.evaluate import run_learned
    from ..learning.policy import load_policy
    from ..params import RobotParams
    from ..reporting.scenario_plot import plot_scenario
    from ..simulator.result import atomic_write

    if a.n != 5:
        raise ParameterError("N", a.n, "must be 5 with --controller learned (the policy "
                             "acts from scenario 5's start, on its law)")
    for opt, v, ok in (("--floquet", a.floquet, False), ("--actuation", a.actuation, None),
                       ("--gait-family", a.gait_family, None),
                       ("--gait-speed", a.gait_speed, None),
                       ("--tuned-file", getattr(a, "tuned_file", None), None)):
        if v != ok:
            raise ParameterError(opt, v, "does not apply to --controller learned")
    if a.control_rate != 1000.0:
        raise ParameterError("--control-rate", a.control_rate, "must be 1000 Hz with "
                             "--controller learned (the rate it was trained at)")
    terrain_spec = terrain_spec_from_args(a)  # checked before any work
    try:
        pol = load_policy(a.policy)
    except ParameterError as e:
        if e.field != "policy":  # (a field inside the file: named as it is)
            raise
        raise ParameterError("--policy", a.policy, e.allowed) from None
    if a.frame_skip is not None:
        try:
            pol = pol.at_frame_skip(a.frame_skip)
        except ParameterError as e:
            raise ParameterError("--frame-skip", a.frame_skip, e.allowed) from None
    if a.level_frame_skip is not None:
        try:
            pol = pol.at_level_frame_skip(a.level_frame_skip)
        except ParameterError as e:
            raise ParameterError("--level-frame-skip", a.level_frame_skip, e.allowed) from None
    out = check_output_dir("--out", a.out, ("result.npz", "summary.json")
                           + (() if a.no_plot else ("plot.png",)))
    ter = terrain_spec.build(RobotParams.reference())
    progress = a.progress if a.progress is not None else (a.duration > 20 and sys.stderr.isatty())
    run = run_learned(pol, terrain=ter, duration_s=a.duration, friction=a.friction,
                      speed_cm_s=a.speed, progress=progress)
    run.result.save(out / "result.npz")
    text = json.dumps(run.summary, indent=2, default=float) + "\n"
    atomic_write(out / "summary.json", lambda tmp: Path(tmp).write_text(text))
    if not a.no_plot:
        plot_scenario(run, out / "plot.png")
    m = pol.meta
    print(f"monopod scenario 5 --controller learned ({pol.mode} {m['algorithm'].upper()}, "
          f"seed {m['seed']}, {m['steps']} steps, an action every {pol.frame_skip} ms"
          + (f", {pol.level_frame_skip} ms over level ground" if pol.level_frame_skip else "")
          + ") on "
          f"{run.summary['terrain']}, friction mu = {a.friction:g}")
    _print_summary(run.summary)
    print(f"wrote {out / 'result.npz'}, {out / 'summary.json'}"
          + ("" if a.no_plot else f", {out / 'plot.png'}"))
    return 0
