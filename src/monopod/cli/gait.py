"""`monopod gait ...`: optimize, regenerate the library, Floquet analysis, plot, list.

Everything a person types or reads is SI (cm/s, s, J, N, N m, deg, cm); the gait files stay
normalized (format in docs/file-formats.md). Output places are checked before a solve starts.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from ..errors import ParameterError
from ..io import atomic_write, check_output_dir, check_output_file
from ._args import add_params_args, int_type, params_from_args, range_type


# -- helpers --------------------------------------------------------------------------------
def _gait_from_args(a):
    """The gait named by the positional GAIT file or by --speed (a library gait)."""
    from ..gaits.gait import load_gait
    from ..gaits.library import load_library_gait

    if a.gait is not None:
        return load_gait(a.gait), str(a.gait)
    try:
        return load_library_gait(a.speed), "library gait"
    except ParameterError as exc:
        raise ParameterError("--speed", a.speed, exc.allowed) from None


def _add_gait_source(sp) -> None:
    g = sp.add_mutually_exclusive_group(required=True)
    g.add_argument("gait", nargs="?", default=None, metavar="GAIT.npz", help="a gait file")
    g.add_argument("--speed", type=range_type("--speed", 0, 300, "cm/s"), metavar="CM_S",
                   help="the shipped library gait at this speed [cm/s] (see `monopod gait list`)")


def _write_json(path: Path, obj) -> None:
    text = json.dumps(obj, indent=1, allow_nan=False) + "\n"
    atomic_write(Path(path), lambda tmp: Path(tmp).write_text(text))


def _check_out(flag: str, path: str | None, suffix: str) -> None:
    """Suffix and writability of an output file, before the work."""
    if path is not None:
        check_output_file(flag, path, suffix)


def _fmt_cot(v) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.4f}"


# -- commands -------------------------------------------------------------------------------
def cmd_optimize(a) -> int:
    from ..gaits.gait import load_gait, save_gait
    from ..gaits.optimize import GaitOptimizationError, GaitOptions, optimize_gait
    from ..gaits.validate import collocation_residuals

    _check_out("--out", a.out, ".npz")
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
    from ..gaits.library import FAMILIES, INDEX, build_library, gait_filename, library_dir

    names = [INDEX] + [gait_filename(v, fam) for fam in FAMILIES for v in _library_speeds()]
    out = Path(a.out) if a.out else library_dir()
    check_output_dir("--replace-package-data" if a.out is None else "--out", out, names)
    what = "the installed package's library" if a.out is None else str(out)
    print(f"monopod gait library: solving the reference robot's gaits into {what} (the files "
          "are written when every gait has been solved and validated)", flush=True)
    idx = build_library(a.out, verbose=True, replace_package_data=a.out is None)
    print("\n".join(_library_table(idx["gaits"])))
    c = idx["convergence"]
    print(f"converged at the first attempt: {c['first_attempt']}/{c['solves']} solves; "
          f"total {idx['build_time_s']:.1f} s; wrote {out}")
    return 0


def _library_speeds() -> tuple[float, ...]:
    from ..gaits.library import LIBRARY_SPEEDS_CM_S

    return LIBRARY_SPEEDS_CM_S


def cmd_list(a) -> int:
    from ..gaits.library import library_dir, list_library

    entries = list_library(a.dir, family=None)
    where = a.dir or library_dir()
    print(f"monopod gait list: {len(entries)} energy-optimal gaits of the reference robot, "
          f"stance force inside the friction cone mu = 1 ({where})")
    print("\n".join(_library_table(entries)))
    return 0


def cmd_floquet(a) -> int:
    from ..gaits.floquet import gait_floquet

    _check_out("--json", a.json, ".json")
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


def cmd_show(a) -> int:
    from ..reporting.gait_plot import plot_gait

    _check_out("--out", a.out, ".png")
    g, name = _gait_from_args(a)
    out = Path(a.out) if a.out else Path(f"gait_{g.speed_cm_s:05.1f}cm_s.png")
    if not a.out:
        check_output_file("--out", out, ".png")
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

    gp = subparsers.add_parser(
        "gait", help="energy-optimal gaits: optimize, library, floquet, show, list",
        description="Off-line energy-optimal periodic gaits (docs/file-formats.md): optimize one, "
        "regenerate the shipped library, Floquet stability, plots.")
    gsub = gp.add_subparsers(dest="gait_command", required=True, metavar="SUBCOMMAND")

    sp = gsub.add_parser("optimize", help="solve one periodic gait (CasADi + IPOPT)",
                         description="Solve one energy-optimal (or fastest) periodic stride "
                         "by Hermite-Simpson collocation and print its numbers in SI.")
    sp.add_argument("--speed", required=True, metavar="CM_S",
                    type=range_type("--speed", 0, 300, "cm/s"),
                    help="average forward speed [cm/s] (objective speed: initial guess)")
    add_params_args(sp)
    sp.add_argument("--objective", default="energy", choices=["energy", "speed"],
                    help="energy: minimal positive motor work per distance (default); "
                    "speed: fastest gait within a transport-cost budget")
    sp.add_argument("--out", metavar="FILE.npz", help="write the gait file here")
    sp.add_argument("--warm-start", metavar="GAIT.npz",
                    help="initial guess from this gait (continuation)")
    sp.add_argument("--intervals", type=int_type("--intervals", 4, 200), default=30,
                    help="collocation intervals per phase (default 30, the library's)")
    sp.set_defaults(func=cmd_optimize)

    sp = gsub.add_parser("library", help="regenerate the gait library into a folder",
                         description="Solve the library speeds (0..25 cm/s) of every family "
                         "(foot clearance 1.16, 4.06 and 8.12 cm) by continuation, validate "
                         "every gait and write the files and index.json atomically into --out "
                         "DIR; the installed package's copy is replaced only with "
                         "--replace-package-data.")
    g = sp.add_mutually_exclusive_group(required=True)
    g.add_argument("--out", metavar="DIR", help="output folder (read it with `monopod gait "
                   "list --dir DIR`)")
    g.add_argument("--replace-package-data", action="store_true",
                   help="overwrite the installed package's library (monopod/data/gaits)")
    sp.set_defaults(func=cmd_library)

    sp = gsub.add_parser("floquet", help="Floquet multipliers of a gait (open loop)",
                         description="Monodromy of the apex Poincare map of a gait replayed "
                         "open loop at motor level, by central finite differences; prints the "
                         "multipliers, the dominant direction and the verdict.")
    _add_gait_source(sp)
    sp.add_argument("--json", metavar="FILE.json", help="also write the analysis as JSON")
    sp.add_argument("--step", type=range_type("--step", 1e-9, 1e-2), default=1e-5,
                    help="finite-difference step (normalized state units, default 1e-5)")
    sp.add_argument("--control-rate", type=range_type("--control-rate", 100, 1e5, "Hz"),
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
