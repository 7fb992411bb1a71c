"""`monopod simulate`: run the hybrid simulator; write the result, its summary and a plot.

Order of work: every option is checked (ranges, combinations, the output folder, the memory
the run will need, the gait file), then the kernels are loaded (compiled on a first run, with
a notice), then the run, then the files. Nothing is written before the run has finished.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from contextlib import contextmanager
from pathlib import Path

from ..errors import ParameterError
from ..io import atomic_write, check_output_dir
from ..params import RobotParams
from . import options
from ._args import (
    UsageError,
    add_params_args,
    add_terrain_args,
    given,
    params_from_args,
    range_type,
    reject_unused,
    remove_stale,
    stderr_is_tty,
    terrain_from_args,
)
from ._feedback import COMPILE_MESSAGE, slow_notice

RESULT, SUMMARY, PLOT = "result.npz", "summary.json", "plot.png"
DEFAULTS = {"speed": 8.0, "height": 34.8, "pitch_deg": 0.0, "hip_deg": 0.0, "gait_speed": 14.5}


def add_parser(sub) -> argparse.ArgumentParser:
    sp = sub.add_parser(
        "simulate", help="run the hybrid simulator, write result + summary + plot",
        description=f"Run the hybrid simulator; writes OUT/{RESULT}, OUT/{SUMMARY} and "
        f"OUT/{PLOT} (SI units; file formats in docs/file-formats.md).")
    add_params_args(sp)
    add_terrain_args(sp)
    sp.add_argument(
        "--controller", default="raibert", choices=["raibert", "passive", "gait"],
        help="raibert: Raibert's thrust/foot-placement/attitude baseline (default); passive: "
        "motors held still; gait: open-loop motor-level replay of an optimal gait from its "
        "own apex (--gait-speed or --gait)")
    sp.add_argument("--gait-speed", type=range_type("--gait-speed", 0, 25, "cm/s"),
                    default=None, metavar="CM_S",
                    help=f"--controller gait: the library gait at this speed [cm/s] (default "
                    f"{DEFAULTS['gait_speed']:g}; see `monopod gait list`)")
    sp.add_argument("--gait", metavar="FILE.npz",
                    help="--controller gait: replay this gait file instead (default: the "
                    "library gait of --gait-speed)")
    options.add(sp, "duration", default=10.0, metavar="S")
    sp.add_argument("--speed", type=range_type("--speed", -200, 200, "cm/s"), default=None,
                    metavar="CM_S", help="initial forward speed [cm/s], and raibert's target "
                    f"(default {DEFAULTS['speed']:g})")
    sp.add_argument("--height", type=range_type("--height", 15, 200, "cm"), default=None,
                    metavar="CM", help="initial hip height above the terrain, at apex [cm] "
                    f"(default {DEFAULTS['height']:g})")
    sp.add_argument("--pitch-deg", type=range_type("--pitch-deg", -89, 89, "deg"),
                    default=None, metavar="DEG", help="initial body pitch phi [deg] (default 0)")
    sp.add_argument("--hip-deg", type=range_type("--hip-deg", -89, 89, "deg"), default=None,
                    metavar="DEG", help="initial hip angle alpha [deg] (default 0)")
    for dest in ("control_rate", "log_rate", "max_memory"):
        options.add(sp, dest)
    sp.add_argument("--saturate", action="store_true",
                    help="clip commanded torques at the actuator limits (force level; "
                    "raibert only: passive holds the motors, gait replays motor commands) "
                    "(default off)")
    options.add(sp, "friction", metavar="MU")
    sp.add_argument("--rtol", type=range_type("--rtol", 1e-14, 1e-3), default=1e-9,
                    help="integrator relative tolerance (default 1e-9)")
    sp.add_argument("--out", default="runs/simulate", metavar="DIR",
                    help="output folder (default runs/simulate)")
    sp.add_argument("--no-plot", action="store_true", help=f"skip {PLOT} (default off)")
    sp.add_argument("--plot-start", type=range_type("--plot-start", 0, 1e5, "s"), default=None,
                    metavar="S", help="plot from this time [s] (default 0)")
    sp.add_argument("--plot-end", type=range_type("--plot-end", 0, 1e5, "s"), default=None,
                    metavar="S", help="plot up to this time [s] (default: the end)")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress bar (default: on for runs over 20 s in a terminal)")
    sp.set_defaults(func=run)
    return sp


def check_combinations(a: argparse.Namespace) -> None:
    """Options the chosen controller would ignore, and plot windows outside the run."""
    if a.saturate and a.controller != "raibert":
        raise UsageError(f"--saturate has no effect with --controller {a.controller} ("
                         + ("motor level: it clips force-level commands" if a.controller ==
                            "gait" else "the motors are held still: no torque is commanded")
                         + "); leave it out")
    if a.controller == "gait":
        if a.gait is not None and given(a, "gait_speed"):
            raise UsageError("--gait and --gait-speed both name the gait to replay; give one")
        reject_unused(a, [("speed", "--speed"), ("height", "--height"),
                          ("pitch_deg", "--pitch-deg"), ("hip_deg", "--hip-deg")],
                      "with --controller gait (the replay starts from the gait's own apex)")
    else:
        reject_unused(a, [("gait_speed", "--gait-speed"), ("gait", "--gait")],
                      f"with --controller {a.controller} (they choose the gait that "
                      "--controller gait replays)")
    if a.no_plot:
        reject_unused(a, [("plot_start", "--plot-start"), ("plot_end", "--plot-end")],
                      "with --no-plot")
    start = a.plot_start or 0.0
    if start >= a.duration:
        raise UsageError(f"--plot-start = {start:g} s must be before the end of the run "
                         f"(--duration {a.duration:g} s)")
    if a.plot_end is not None and a.plot_end <= start:
        raise UsageError(f"--plot-end = {a.plot_end:g} s must be after --plot-start "
                         f"({start:g} s)")


def _opt(a: argparse.Namespace, dest: str) -> float:
    v = getattr(a, dest)
    return DEFAULTS[dest] if v is None else v


def run(a: argparse.Namespace) -> int:
    from ..describe import controller_text, terrain_text
    from ..simulator.recorder import plan_memory

    # 1. everything that can be wrong, before any work
    check_combinations(a)
    p = params_from_args(a)
    ter = terrain_from_args(a, p)
    out = check_output_dir("--out", a.out, (RESULT, SUMMARY, PLOT))
    gait = _load_gait(a, p) if a.controller == "gait" else None
    n_ticks = math.ceil(a.duration * a.control_rate - 1e-9)
    table = 32 * (n_ticks + 2) if gait is not None else 0  # the replay's command table
    log_rate = a.control_rate if a.log_rate is None else a.log_rate
    plan_memory(a.duration, a.control_rate, log_rate, max_memory_mb=a.max_memory,
                other_bytes=table, other_label="the gait replay's command table" if table else None,
                names=options.MEMORY_NAMES)

    # 2. kernels (compiled on the first run), controller and initial state
    shown: set[str] = set()
    with slow_notice(COMPILE_MESSAGE), _warnings_as_messages(shown):
        ctl, state = _controller_and_state(a, p, ter, gait)
        _warm_up(p, ter, ctl, state, a)
    from ..simulator import simulate

    u = p.units
    head = (f"monopod simulate: {controller_text({'name': ctl.name, **ctl.info}, u)} on "
            f"{terrain_text(ter, u)} ({p.name} robot), {a.duration:g} s at "
            f"{a.control_rate:g} Hz")
    print(head, flush=True)
    progress = a.progress if a.progress is not None else (a.duration > 20 and stderr_is_tty())
    with _warnings_as_messages(shown):
        r = simulate(p, ter, ctl, duration_s=a.duration, initial_state=state,
                     control_rate_hz=a.control_rate, saturate=a.saturate, friction=a.friction,
                     rtol=a.rtol, progress=progress, log_rate_hz=a.log_rate,
                     max_memory_mb=a.max_memory)

    # 3. files, then the report
    s = r.summary()
    r.save(out / RESULT)
    atomic_write(out / SUMMARY,
                 lambda tmp: Path(tmp).write_text(json.dumps(s, indent=2) + "\n"))
    written = [out / RESULT, out / SUMMARY]
    if not a.no_plot:
        from ..reporting import plot_result

        plot_result(r, out / PLOT, start_s=a.plot_start or 0.0, end_s=a.plot_end)
        written.append(out / PLOT)
    stale = remove_stale(out, (RESULT, SUMMARY, PLOT), written)
    print_summary(s)
    print("wrote " + ", ".join(str(w) for w in written)
          + (f" (removed {', '.join(stale)} of an earlier run)" if stale else ""))
    return 0


def _load_gait(a: argparse.Namespace, p: RobotParams):
    from ..gaits import load_gait
    from ..gaits.library import load_library_gait

    if a.gait is not None:
        try:
            return load_gait(a.gait, p)
        except ParameterError as exc:  # named as the option the user typed
            raise ParameterError("--gait", a.gait, exc.allowed) from None
    if p.physics_hash() != RobotParams.reference().physics_hash():
        raise ParameterError("--gait-speed", _opt(a, "gait_speed"),
                             "library gaits are for the reference robot; give --gait FILE")
    try:
        return load_library_gait(_opt(a, "gait_speed"))
    except ParameterError as exc:
        raise ParameterError("--gait-speed", _opt(a, "gait_speed"), exc.allowed) from None


def _controller_and_state(a, p: RobotParams, ter, gait):
    from ..control import raibert_hopper
    from ..simulator import State, passive

    u = p.units
    if gait is not None:  # open-loop motor-level replay, from the gait's own apex state
        from ..gaits.floquet import gait_apex
        from ..gaits.replay import replay_controller

        za = gait_apex(gait)
        za[1] += ter.height(za[0])
        state = State(q=tuple(za[:5]), qd=tuple(za[5:10]), u=tuple(za[10:12]))
        ctl = replay_controller(gait, a.duration / u.time_s, t_start=float(gait.info["t_apex"]),
                                control_rate_hz=a.control_rate)
        ctl.info.update(gait_speed_cm_s=gait.speed_cm_s,
                        gait_file=str(a.gait) if a.gait else "library")
        return ctl, state
    speed = _opt(a, "speed") / u.factor("speed_cm")
    deg = u.factor("angle_deg")
    state = State.apex(_opt(a, "height") / u.factor("length_cm"), speed,
                       phi=_opt(a, "pitch_deg") / deg, alpha=_opt(a, "hip_deg") / deg,
                       terrain=ter)
    ctl = raibert_hopper(speed) if a.controller == "raibert" else passive(state.u)
    return ctl, state


def _warm_up(p: RobotParams, ter, ctl, state, a: argparse.Namespace) -> None:
    """One control tick with the run's options: loads (or, on a first run, compiles) the
    loop and the controller here, under the notice, instead of silently inside the run, and
    raises the run's warnings before it starts."""
    from ..simulator import simulate

    simulate(p, ter, ctl, duration_s=1.0 / a.control_rate, initial_state=state,
             control_rate_hz=a.control_rate, saturate=a.saturate, friction=a.friction,
             rtol=a.rtol)


@contextmanager
def _warnings_as_messages(shown: set[str]):
    """Library warnings as one line each for a person ("monopod simulate: warning: ..."),
    each said once, instead of Python's file:line report."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    for w in caught:
        text = str(w.message)
        if text not in shown:
            shown.add(text)
            print(f"monopod simulate: warning: {text}", file=sys.stderr, flush=True)


def print_summary(s: dict, file=None) -> None:
    file = file or sys.stdout
    rows = [
        ("simulated", f"{s['duration_s']:.2f} s"),
        ("outcome",
         f"FELL at {s['failure_time_s']:.3f} s: {s['failure']}" if s["fell"] else "no fall"),
        ("strides", f"{s['strides']}"),
        ("distance", f"{s['distance_cm']:.1f} cm"),
        ("average speed", f"{s['average_speed_cm_s']:.2f} cm/s"),
        ("energy per stride", "-" if s["energy_per_stride_J"] is None
         else f"{s['energy_per_stride_J']:.3f} J (positive motor work)"),
        ("cost of transport", "-" if s["cot"] is None else f"{s['cot']:.3f}"),
        ("impact losses", f"{s['impact_loss_J']:.3f} J"),
        ("damper dissipation", f"{s['damper_dissipation_J']:.3f} J"),
        ("peak hip torque", f"{s['peak_tau_hip_Nm']:.2f} N m "
         f"(limit {s['run']['robot']['hip_torque_limit_Nm']:g})"),
        ("peak leg force", f"{s['peak_force_leg_N']:.1f} N "
         f"(limit {s['run']['robot']['leg_force_limit_N']:g})"),
        ("limit violations",
         f"hip {s['limit_violations']['hip']}, leg {s['limit_violations']['leg']} control ticks"),
        ("friction", f"mu = {s['friction']}"),
        ("max friction ratio", f"{s['max_friction_ratio']:.3f} (against the cone that "
                               "applies; at most mu)"),
        ("foot slip", f"{s['slip_distance_cm']:.2f} cm in {s['time_sliding_s']:.3f} s sliding, "
                      f"{s['friction_dissipation_J']:.3f} J dissipated"),
    ]
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}", file=file)
