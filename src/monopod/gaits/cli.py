"""`monopod gait ...`: optimize, regenerate the library, Floquet analysis, plot, list.

Registered by the main CLI (`monopod.cli.build_parser` calls `add_parser`). Everything a
person types or reads is SI (cm/s, s, J, N, N m, deg, cm); the gait files stay normalized.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from ..errors import ParameterError


# -- helpers --------------------------------------------------------------------------------
def _gait_from_args(a):
    """The gait named by the positional GAIT file or by --speed (a library gait)."""
    from .gait import load_gait
    from .library import load_library_gait

    if a.gait is not None:
        return load_gait(a.gait), str(a.gait)
    try:
        return load_library_gait(a.speed), "library gait"
    except ParameterError as exc:
        raise ParameterError("--speed", a.speed, exc.allowed) from None


def _add_gait_source(sp) -> None:
    from ..cli import _range_type

    g = sp.add_mutually_exclusive_group(required=True)
    g.add_argument("gait", nargs="?", default=None, metavar="GAIT.npz", help="a gait file")
    g.add_argument("--speed", type=_range_type("--speed", 0, 300, "cm/s"), metavar="CM_S",
                   help="the shipped library gait at this speed [cm/s] (see `monopod gait list`)")


def _write_json(path: Path, obj) -> None:
    from ..simulator.result import atomic_write

    text = json.dumps(obj, indent=1, allow_nan=False) + "\n"
    atomic_write(Path(path), lambda tmp: Path(tmp).write_text(text))


def _check_suffix(flag: str, path: str | None, suffix: str) -> None:
    if path is not None and Path(path).suffix.lower() != suffix:
        raise ParameterError(flag, path, f"must end in {suffix}")


def _fmt_cot(v) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.4f}"


# -- commands -------------------------------------------------------------------------------
def cmd_optimize(a) -> int:
    from ..cli import params_from_args
    from .gait import load_gait, save_gait
    from .optimize import GaitOptimizationError, GaitOptions, optimize_gait
    from .validate import collocation_residuals

    _check_suffix("--out", a.out, ".npz")
    p = params_from_args(a)
    units = p.units
    initial = load_gait(a.warm_start) if a.warm_start else None
    opt = GaitOptions(n_flight=a.intervals, n_stance=a.intervals)
    v = a.speed / units.factor("speed_cm")
    t0 = time.perf_counter()
    try:
        g = optimize_gait(p, v, objective=a.objective, options=opt, initial=initial)
    except GaitOptimizationError as exc:
        print(f"monopod gait optimize: no gait found: {exc}")
        return 1
    wall = time.perf_counter() - t0
    res = collocation_residuals(g)
    ts = units.factor("time")
    print(f"monopod gait optimize: {a.objective}-optimal gait of the {p.name} robot at "
          f"{g.speed * units.factor('speed_cm'):.2f} cm/s"
          + (" (warm start)" if initial is not None else " (cold start)"))
    rows = [
        ("period", f"{g.period * ts:.4f} s"),
        ("flight / stance", f"{g.durations['flight'] * ts:.4f} s / "
                            f"{g.durations['stance'] * ts:.4f} s"),
        ("stride length", f"{g.distance * units.factor('length_cm'):.2f} cm"),
        ("energy per stride", f"{g.work_positive_J:.4f} J (positive motor work)"),
        ("cost of transport", _fmt_cot(g.cot if g.distance > 0 else None)),
        ("peak hip torque", f"{g.cost['tau_peak_hip'] * units.torque_Nm:.2f} N m"),
        ("peak leg force", f"{g.cost['tau_peak_leg'] * units.force_N:.1f} N"),
        ("collocation residual", f"{max(res['dynamics'], res['collocation']):.1e}"),
        ("periodicity residual", f"{res['periodicity']:.1e}"),
        ("IPOPT", f"{g.info['status']}, {g.info['iterations']} iterations"),
        ("solve time", f"{g.info['solve_time_s']:.2f} s (NLP build "
                       f"{g.info['build_time_s']:.2f} s, total {wall:.2f} s)"),
    ]
    w = max(len(k) for k, _ in rows)
    for k, val in rows:
        print(f"  {k:<{w}}  {val}")
    if a.out:
        save_gait(g, a.out)
        print(f"wrote {a.out}")
    return 0


def _library_table(entries) -> list[str]:
    lines = [f"  {'family':>9}  {'clear.':>6}  {'speed':>7}  {'period':>7}  {'flight':>7}  "
             f"{'stance':>7}  {'J/stride':>8}  {'COT':>7}  {'lt/ln':>5}  {'iter':>4}  "
             f"{'first try':>9}  {'residual':>8}",
             f"  {'':>9}  {'cm':>6}  {'cm/s':>7}  {'s':>7}  {'s':>7}  {'s':>7}  {'J':>8}  "
             f"{'':>7}  {'max':>5}"]
    for e in entries:
        lines.append(
            f"  {e['family']:>9}  {e['clearance_cm']:6.2f}  {e['speed_cm_s']:7.1f}  "
            f"{e['period_s']:7.4f}  {e['flight_s']:7.4f}  "
            f"{e['stance_s']:7.4f}  {e['work_positive_J']:8.4f}  {_fmt_cot(e['cot']):>7}  "
            f"{e['friction_ratio_max']:5.3f}  "
            f"{e['iterations']:4d}  {'yes' if e['first_attempt'] else 'no':>9}  "
            f"{e['max_collocation_residual']:8.1e}")
    return lines


def cmd_library(a) -> int:
    from .library import build_library, library_dir

    out = Path(a.out) if a.out else library_dir()
    print(f"monopod gait library: solving the reference robot's gaits into {out}")
    idx = build_library(out, verbose=True)
    print("\n".join(_library_table(idx["gaits"])))
    c = idx["convergence"]
    print(f"converged at the first attempt: {c['first_attempt']}/{c['solves']} solves; "
          f"total {idx['build_time_s']:.1f} s; wrote {out}")
    return 0


def cmd_list(a) -> int:
    from .library import library_dir, list_library

    entries = list_library(a.dir, family=None)
    where = a.dir or library_dir()
    print(f"monopod gait list: {len(entries)} energy-optimal gaits of the reference robot, "
          f"stance force inside the friction cone mu = 1 ({where})")
    print("\n".join(_library_table(entries)))
    return 0


def cmd_floquet(a) -> int:
    from .floquet import gait_floquet

    _check_suffix("--json", a.json, ".json")
    g, name = _gait_from_args(a)
    units = g.robot_params.units
    t0 = time.perf_counter()
    fr = gait_floquet(g, step=a.step, control_rate_hz=a.control_rate, refine=not a.no_refine)
    wall = time.perf_counter() - t0
    info = fr.info
    print(f"monopod gait floquet: {name}, {g.speed * units.factor('speed_cm'):.2f} cm/s, "
          f"open loop (motor-level replay at {a.control_rate:g} Hz, re-synchronized at apex)")
    print(f"  section: apex (v_y,com = 0); coordinates {' '.join(fr.names)} (normalized)")
    orbit = (f"periodic orbit of the replay found by Newton: residual {fr.residual:.1e}, "
             f"{info['orbit_shift']:.1e} from the gait's apex"
             if info["refined"] else f"linearized at the gait's apex (residual {fr.residual:.1e})")
    print(f"  {orbit}; gait apex residual {info['residual_at_gait_apex']:.1e}")
    print(f"  return time {fr.return_time * units.time_s:.4f} s; finite-difference step "
          f"{fr.step:g}, rtol {fr.rtol:g}; {wall:.2f} s")
    print(f"  {'k':>2}  {'lambda':>22}  {'|lambda|':>9}  direction")
    for k, ev in enumerate(fr.eigenvalues):
        lam = f"{ev.real:+.6f}" + (f" {ev.imag:+.6f}i" if abs(ev.imag) > 0 else "")
        print(f"  {k + 1:>2}  {lam:>22}  {abs(ev):9.6f}  {fr.direction(k)}")
    wts = sorted(fr.direction_weights(0).items(), key=lambda kv: -kv[1])
    share = ", ".join(f"{n} {100 * w:.0f}%" for n, w in wts if w >= 0.05)
    verdict = "STABLE" if fr.stable else "UNSTABLE"
    rel = "<" if fr.stable else ">="
    print(f"  verdict: {verdict} open loop (spectral radius {fr.spectral_radius:.4f} {rel} 1); "
          f"dominant direction {fr.dominant_direction} ({share})")
    if a.json:
        d = fr.to_dict()
        d.update(gait=name, speed_cm_s=g.speed * units.factor("speed_cm"),
                 return_time_s=fr.return_time * units.time_s, verdict=verdict.lower())
        _write_json(Path(a.json), d)
        print(f"wrote {a.json}")
    return 0


def plot_gait(gait, path, *, title: str | None = None) -> Path:
    """PNG of one stride of `gait` in SI: joint coordinates q, actuator torques tau, motor
    positions u, and the energies (mechanical, springs, cumulative positive motor work)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..model import Monopod
    from ..simulator.result import atomic_write

    prm = gait.robot_params
    u_ = prm.units
    robot = Monopod(prm)
    fl, st = gait.phases["flight"], gait.phases["stance"]
    cat = lambda ch: np.concatenate([getattr(fl, ch), getattr(st, ch)])  # noqa: E731
    t = cat("t")
    q, qd, u, ud, tau = cat("q"), cat("qd"), cat("u"), cat("ud"), cat("tau")
    ts, cm, deg = u_.time_s, u_.factor("length_cm"), u_.factor("angle_deg")
    tt = t * ts
    P = np.maximum(tau * ud, 0.0)
    wpos = np.concatenate([[0.0], np.cumsum(0.5 * (P[1:] + P[:-1]).sum(axis=1)
                                            * np.diff(t))])
    ke = np.array([robot.kinetic_energy(a, b) for a, b in zip(q, qd, strict=True)])
    pe = np.array([robot.potential_energy(a) for a in q])
    se = np.array([robot.spring_energy(a, b).sum() for a, b in zip(q, u, strict=True)])
    fig, axs = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True)
    ax = axs[0, 0]
    ax.plot(tt, (q[:, 0] - q[0, 0]) * cm, label="x - x(0)")
    ax.plot(tt, q[:, 1] * cm, label="hip height y")
    ax.plot(tt, q[:, 4] * cm, label="leg length l")
    ax.set_ylabel("cm")
    ax2 = ax.twinx()
    ax2.plot(tt, q[:, 2] * deg, "C3", lw=0.9, label="pitch phi")
    ax2.plot(tt, q[:, 3] * deg, "C4", lw=0.9, label="hip angle alpha")
    ax2.set_ylabel("deg")
    ax2.legend(loc="lower right", fontsize=8)
    ax.set_title("joint coordinates q", fontsize=10)
    ax = axs[0, 1]
    ax.plot(tt, tau[:, 0] * u_.torque_Nm, label="hip torque [N m]")
    for s in (1, -1):
        ax.axhline(s * prm.tau_alpha_max_Nm, color="C0", ls=":", lw=0.8)
    ax.set_ylabel("N m")
    ax2 = ax.twinx()
    ax2.plot(tt, tau[:, 1] * u_.force_N, "C1", lw=0.9, label="leg force [N]")
    ax2.set_ylabel("leg force [N]", color="C1")
    ax.set_title("actuator torque / force tau", fontsize=10)
    ax = axs[1, 0]
    ax.plot(tt, u[:, 0] * deg, label="hip motor u_alpha [deg]")
    ax.set_ylabel("deg")
    ax2 = ax.twinx()
    ax2.plot(tt, u[:, 1] * cm, "C1", lw=0.9, label="leg motor u_l [cm]")
    ax2.set_ylabel("leg motor u_l [cm]", color="C1")
    ax.set_title("motor positions u", fontsize=10)
    ax.set_xlabel("stride time from lift-off [s]")
    ax = axs[1, 1]
    eJ = u_.energy_J
    ax.plot(tt, (ke + pe + se) * eJ, label="mechanical (kinetic + gravity + springs)")
    ax.plot(tt, se * eJ, label="springs")
    ax.plot(tt, wpos * eJ, label="cumulative positive motor work")
    ax.set_ylabel("J")
    ax.set_title("energy", fontsize=10)
    ax.set_xlabel("stride time from lift-off [s]")
    tf = gait.durations["flight"] * ts
    for ax in axs.flat:
        ax.axvspan(tf, tt[-1], color="0.9", lw=0)
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(alpha=0.3)
    head = title or f"{gait.objective}-optimal gait ({prm.name} robot)"
    fig.suptitle(f"{head}: {gait.speed_cm_s:.2f} cm/s, period {gait.period * ts:.3f} s, "
                 f"{gait.work_positive_J:.3f} J/stride  (grey: stance)", fontsize=11)
    fig.tight_layout()
    path = Path(path)
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    finally:
        plt.close(fig)
    return path


def cmd_show(a) -> int:
    _check_suffix("--out", a.out, ".png")
    g, name = _gait_from_args(a)
    out = Path(a.out) if a.out else Path(f"gait_{g.speed_cm_s:05.1f}cm_s.png")
    plot_gait(g, out)
    u_ = g.robot_params.units
    print(f"monopod gait show: {name}: {g.speed_cm_s:.2f} cm/s, period "
          f"{g.period * u_.time_s:.4f} s, {g.work_positive_J:.4f} J/stride, "
          f"COT {_fmt_cot(g.cot if g.distance > 0 else None)}")
    print(f"wrote {out}")
    return 0


# -- parser ---------------------------------------------------------------------------------
def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `monopod gait` and its subcommands."""
    from ..cli import _int_type, _range_type, add_params_args

    gp = subparsers.add_parser(
        "gait", help="energy-optimal gaits: optimize, library, floquet, show, list",
        description="Off-line energy-optimal periodic gaits (SPEC 4): optimize one, "
        "regenerate the shipped library, Floquet stability, plots.")
    gsub = gp.add_subparsers(dest="gait_command", required=True, metavar="SUBCOMMAND")

    sp = gsub.add_parser("optimize", help="solve one periodic gait (CasADi + IPOPT)",
                         description="Solve one energy-optimal (or fastest) periodic stride "
                         "by Hermite-Simpson collocation and print its numbers in SI.")
    sp.add_argument("--speed", required=True, metavar="CM_S",
                    type=_range_type("--speed", 0, 300, "cm/s"),
                    help="average forward speed [cm/s] (objective speed: initial guess)")
    add_params_args(sp)
    sp.add_argument("--objective", default="energy", choices=["energy", "speed"],
                    help="energy: minimal positive motor work per distance (default); "
                    "speed: fastest gait within a transport-cost budget")
    sp.add_argument("--out", metavar="FILE.npz", help="write the gait file here")
    sp.add_argument("--warm-start", metavar="GAIT.npz",
                    help="initial guess from this gait (continuation)")
    sp.add_argument("--intervals", type=_int_type("--intervals", 4, 200), default=30,
                    help="collocation intervals per phase (default 30, the library's)")
    sp.set_defaults(func=cmd_optimize)

    sp = gsub.add_parser("library", help="regenerate the shipped gait library",
                         description="Solve the library speeds (0..25 cm/s) of every family "
                         "(foot clearance 1.16, 4.06 and 8.12 cm) by continuation, "
                         "validate every gait and write the files and index.json atomically.")
    sp.add_argument("--out", metavar="DIR",
                    help="output folder (default: the package's data/gaits, in place)")
    sp.set_defaults(func=cmd_library)

    sp = gsub.add_parser("floquet", help="Floquet multipliers of a gait (open loop)",
                         description="Monodromy of the apex Poincare map of a gait replayed "
                         "open loop at motor level, by central finite differences; prints the "
                         "multipliers, the dominant direction and the verdict.")
    _add_gait_source(sp)
    sp.add_argument("--json", metavar="FILE.json", help="also write the analysis as JSON")
    sp.add_argument("--step", type=_range_type("--step", 1e-9, 1e-2), default=1e-5,
                    help="finite-difference step (normalized state units, default 1e-5)")
    sp.add_argument("--control-rate", type=_range_type("--control-rate", 100, 1e5, "Hz"),
                    default=1000.0, help="replay controller rate [Hz] (default 1000)")
    sp.add_argument("--no-refine", action="store_true",
                    help="linearize at the gait's apex state instead of the replay's orbit")
    sp.set_defaults(func=cmd_floquet)

    sp = gsub.add_parser("show", help="plot q, tau, u and the energy of a gait",
                         description="Plot one stride of a gait in SI units (PNG).")
    _add_gait_source(sp)
    sp.add_argument("--out", metavar="PNG", help="PNG path (default gait_<speed>cm_s.png)")
    sp.set_defaults(func=cmd_show)

    sp = gsub.add_parser("list", help="print the shipped gait library",
                         description="The shipped library of energy-optimal gaits.")
    sp.add_argument("--dir", default=None, metavar="DIR",
                    help="a library folder written by `monopod gait library --out DIR` "
                    "(default: the shipped one)")
    sp.set_defaults(func=cmd_list)
    return gp
