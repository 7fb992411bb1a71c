"""The `monopod` command. Everything a person types or reads here is in SI units."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import terrain as terrain_mod
from .errors import MonopodError, ParameterError
from .params import RobotParams


def _range_type(name: str, lo: float, hi: float, unit: str = "", lo_open: bool = False):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (lo < v if lo_open else lo <= v) or not v <= hi or v != v:
            b = "(" if lo_open else "["
            raise argparse.ArgumentTypeError(
                f"{name} = {text} is outside {b}{lo:g}, {hi:g}] {unit}"
            )
        return v

    return conv


def _int_type(name: str, lo: int, hi: int):
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{name} = {v} is outside [{lo}, {hi}]")
        return v

    return conv


def _assignment(text: str) -> tuple[str, float]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--set expects FIELD=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    try:
        return k.strip(), float(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--set {k}: value must be a number, got {v!r}") from None


def params_from_args(a) -> RobotParams:
    p = RobotParams.named(a.params)
    if a.set:
        p = p.replace(**dict(a.set))
    return p


def add_params_args(sp) -> None:
    sp.add_argument(
        "--params",
        default="reference",
        choices=["reference", "remy2011"],
        help="named parameter set (default: reference, the paper's robot)",
    )
    sp.add_argument(
        "--set",
        action="append",
        type=_assignment,
        metavar="FIELD=VALUE",
        help="override a RobotParams field in normalized units, e.g. --set k_l=18",
    )


def add_terrain_args(sp) -> None:
    sp.add_argument("--terrain", default="flat", choices=["flat", "slope", "rough", "rough-slope"])
    sp.add_argument(
        "--slope-deg",
        type=_range_type("--slope-deg", -60, 60, "deg"),
        default=0.0,
        help="slope angle, positive uphill in +x [deg]",
    )
    sp.add_argument(
        "--sigma-cm",
        type=_range_type("--sigma-cm", 0, 14.5, "cm"),
        default=4.06,
        help="rough terrain height standard deviation [cm] (paper: 4.06)",
    )
    sp.add_argument(
        "--spacing-cm",
        type=_range_type("--spacing-cm", 0.1, 290, "cm", True),
        default=2.9,
        help="rough terrain sample spacing [cm] (default 2.9 = 0.1 l0)",
    )
    sp.add_argument(
        "--seed", type=_int_type("--seed", 0, 2**63 - 1), default=0, help="rough terrain seed"
    )


def terrain_from_args(a, p: RobotParams) -> terrain_mod.Terrain:
    cm = p.units.factor("length_cm")
    if a.terrain == "flat":
        return terrain_mod.Flat()
    if a.terrain == "slope":
        return terrain_mod.Slope(a.slope_deg)
    rough = terrain_mod.Rough(sigma=a.sigma_cm / cm, spacing=a.spacing_cm / cm, seed=a.seed)
    if a.terrain == "rough":
        return rough
    return terrain_mod.Slope(a.slope_deg) + rough


def _print_summary(s: dict, file=None) -> None:
    file = file or sys.stdout
    rows = [
        ("simulated", f"{s['duration_s']:.2f} s"),
        (
            "outcome",
            f"FELL at {s['failure_time_s']:.3f} s: {s['failure']}" if s["fell"] else "no fall",
        ),
        ("strides", f"{s['strides']}"),
        ("distance", f"{s['distance_cm']:.1f} cm"),
        ("average speed", f"{s['average_speed_cm_s']:.2f} cm/s"),
        (
            "energy per stride",
            "-"
            if s["energy_per_stride_J"] is None
            else f"{s['energy_per_stride_J']:.3f} J (positive motor work)",
        ),
        ("cost of transport", "-" if s["cot"] is None else f"{s['cot']:.3f}"),
        ("impact losses", f"{s['impact_loss_J']:.3f} J"),
        ("damper dissipation", f"{s['damper_dissipation_J']:.3f} J"),
        ("peak hip torque", f"{s['peak_tau_hip_Nm']:.2f} N m"),
        ("peak leg force", f"{s['peak_force_leg_N']:.1f} N"),
        (
            "limit violations",
            f"hip {s['limit_violations']['hip']}, leg {s['limit_violations']['leg']} control ticks",
        ),
        ("friction", f"mu = {s['friction']}"),
        ("max friction ratio", f"{s['max_friction_ratio']:.3f}"),
        ("foot slip", f"{s['slip_distance_cm']:.2f} cm in {s['time_sliding_s']:.3f} s sliding, "
                      f"{s['friction_dissipation_J']:.3f} J dissipated"),
    ]
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}", file=file)


def cmd_simulate(a) -> int:
    from .control import raibert_hopper
    from .reporting import plot_result
    from .simulator import State, simulate
    from .simulator.result import atomic_write

    p = params_from_args(a)
    ter = terrain_from_args(a, p)
    u = p.units
    speed = a.speed / u.factor("speed_cm")
    deg = u.factor("angle_deg")
    state = State.apex(a.height / u.factor("length_cm"), speed, phi=a.pitch_deg / deg,
                       alpha=a.hip_deg / deg, terrain=ter)
    if a.controller == "passive":
        ctl = None
    elif a.controller == "raibert":
        ctl = raibert_hopper(speed)
    else:  # open-loop motor-level replay of a gait, from the gait's own apex state
        from .gaits import load_gait
        from .gaits.floquet import gait_apex
        from .gaits.library import load_library_gait
        from .gaits.replay import replay_controller

        if a.gait is None and p.physics_hash() != RobotParams.reference().physics_hash():
            raise ParameterError("--gait-speed", a.gait_speed,
                                 "library gaits are for the reference robot; give --gait FILE")
        gait = load_gait(a.gait, p) if a.gait else load_library_gait(a.gait_speed)
        za = gait_apex(gait)
        za[1] += ter.height(za[0])
        state = State(q=tuple(za[:5]), qd=tuple(za[5:10]), u=tuple(za[10:12]))
        ctl = replay_controller(gait, a.duration / u.time_s, t_start=float(gait.info["t_apex"]),
                                control_rate_hz=a.control_rate)
    progress = a.progress if a.progress is not None else (a.duration > 20 and sys.stderr.isatty())
    r = simulate(
        p,
        ter,
        ctl,
        duration_s=a.duration,
        initial_state=state,
        control_rate_hz=a.control_rate,
        saturate=a.saturate,
        friction=a.friction,
        rtol=a.rtol,
        progress=progress,
    )
    out = Path(a.out)
    r.save(out / "result.npz")
    s = r.summary()
    atomic_write(
        out / "summary.json", lambda tmp: Path(tmp).write_text(json.dumps(s, indent=2) + "\n")
    )
    if not a.no_plot:
        plot_result(r, out / "plot.png")
    print(f"monopod simulate: {a.controller} hopper on {ter.describe()} ({p.name} robot)")
    _print_summary(s)
    print(
        f"wrote {out / 'result.npz'}, {out / 'summary.json'}"
        + ("" if a.no_plot else f", {out / 'plot.png'}")
    )
    return 0


def cmd_animate(a) -> int:
    from .reporting import animate
    from .simulator import SimulationResult

    r = SimulationResult.load(a.result)
    out = Path(a.out) if a.out else Path(a.result).with_suffix(".gif")
    animate(r, out, fps=a.fps, speedup=a.speedup, start_s=a.start, end_s=a.end)
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="monopod",
        description="Simulate, optimize and control a planar series-elastic monopod hopper.",
    )
    from . import __version__

    ap.add_argument("--version", action="version", version=f"monopod {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sp = sub.add_parser(
        "simulate",
        help="run the hybrid simulator, write result + plot",
        description="Run the hybrid simulator; writes OUT/result.npz, "
        "OUT/summary.json and OUT/plot.png.",
    )
    add_params_args(sp)
    add_terrain_args(sp)
    sp.add_argument(
        "--controller",
        default="raibert",
        choices=["raibert", "passive", "gait"],
        help="raibert: Raibert's thrust/foot-placement/attitude baseline; passive: motors held "
        "still; gait: open-loop motor-level replay of a gait from its apex (--gait-speed, --gait)",
    )
    sp.add_argument("--gait-speed", type=_range_type("--gait-speed", 0, 25, "cm/s"),
                    default=14.5, help="library gait replayed by --controller gait")
    sp.add_argument("--gait", metavar="FILE.npz", help="gait file replayed by --controller gait")
    sp.add_argument(
        "--duration",
        type=_range_type("--duration", 0, 1e5, "s", True),
        default=10.0,
        help="simulated time [s] (default 10)",
    )
    sp.add_argument(
        "--speed",
        type=_range_type("--speed", -200, 200, "cm/s"),
        default=8.0,
        help="initial and target forward speed [cm/s] (default 8)",
    )
    sp.add_argument(
        "--height",
        type=_range_type("--height", 15, 200, "cm"),
        default=34.8,
        help="initial hip height above the terrain, at apex [cm] (default 34.8)",
    )
    sp.add_argument("--pitch-deg", type=_range_type("--pitch-deg", -89, 89, "deg"), default=0.0,
                    help="initial body pitch phi [deg]")
    sp.add_argument("--hip-deg", type=_range_type("--hip-deg", -89, 89, "deg"), default=0.0,
                    help="initial hip angle alpha [deg]")
    sp.add_argument(
        "--control-rate",
        type=_range_type("--control-rate", 1, 1e6, "Hz"),
        default=1000.0,
        help="controller rate [Hz] (default 1000)",
    )
    sp.add_argument("--saturate", action="store_true", help="clip torques at the actuator limits")
    sp.add_argument(
        "--friction",
        type=_range_type("--friction", 0, float("inf"), "", True),
        default=1.0,
        help="Coulomb friction coefficient mu of the foot, in (0, inf]; the foot sticks, "
        "slides or flies as the contact admits; inf pins it (default 1.0, rubber)",
    )
    sp.add_argument(
        "--rtol",
        type=_range_type("--rtol", 1e-14, 1e-3),
        default=1e-9,
        help="integrator relative tolerance (default 1e-9)",
    )
    sp.add_argument("--out", default="runs/simulate", help="output folder")
    sp.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    sp.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar (default: on for runs over 20 s in a terminal)",
    )
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser(
        "animate",
        help="write an animated GIF of a result",
        description="Animate a result.npz written by `monopod simulate`.",
    )
    sp.add_argument("result", help="result .npz file")
    sp.add_argument("--out", help="GIF path (default: RESULT with .gif)")
    sp.add_argument("--fps", type=_range_type("--fps", 1, 60, "frames/s"), default=25.0)
    sp.add_argument(
        "--speedup",
        type=_range_type("--speedup", 0.01, 100),
        default=1.0,
        help="playback speed relative to physical time",
    )
    sp.add_argument("--start", type=_range_type("--start", 0, 1e5, "s"), default=0.0)
    sp.add_argument("--end", type=_range_type("--end", 0, 1e5, "s"), default=None)
    sp.set_defaults(func=cmd_animate)

    try:
        from .gaits import cli as gait_cli
    except ImportError:
        gait_cli = None
    if gait_cli is not None and hasattr(gait_cli, "add_parser"):
        gait_cli.add_parser(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        return a.func(a)
    except MonopodError as e:
        print(f"monopod {a.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"monopod {a.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
