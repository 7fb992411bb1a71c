"""The learned controllers beside the paper's: survival against rough ground's sigma, energy
per stride and speed on flat ground, wall time per simulated second, and with --slopes and
--speeds the slopes survived and the speeds tracked (docs/learning.md).

    python -m monopod.learning.compare --out runs/compare [--seeds 10 --duration 20]
        [--join linear,steps] [--with runs/earlier/compare.json]
        [--slopes -10 -5 5 10 --speeds 3 9 20 25 --noise 0.05 0.1 --delays 2 5]

Every run is `run_scenario(5, ...)` (the paper's controller) or `run_learned` (a policy
file in the 1 kHz loop), at `simulate`'s rtol 1e-9 and mu = 1, from scenario 5's start;
rough ground with each join of `--join` (linear, steps or both: one survival table per
join). Terrain seeds 0..n-1: below the training grounds' seeds
(`curriculum.TRAIN_SEED_MIN`), never seen in training. `--with FILE` takes the controllers
of an earlier compare.json as they were measured (not rerun; its settings must be this
run's) and adds this run's beside them. Writes OUT/compare.json (every run) and
OUT/compare.md (the tables), and prints the tables.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..terrain_spec import OPTIONS as TERRAIN_OPTIONS
from .policy import LearnedPolicy, load_policy, shipped_policy_path

# what an earlier result given to `compare(stored=...)` must share with this run
_SHARED = ("sigmas_cm", "n_seeds", "duration_s", "flat_s", "friction", "joins", "slopes_deg",
           "speeds_cm_s", "noises", "delays", "noise_seeds")


def _flat(name, ctl, duration_s, friction):
    from ..scenarios import run_scenario
    from .evaluate import run_learned

    def go(d):
        return (run_scenario(5, duration_s=d, friction=friction)
                if not isinstance(ctl, LearnedPolicy)
                else run_learned(ctl, duration_s=d, friction=friction))

    go(0.2)  # the law's C callback is compiled once per process: not in the wall time
    run = go(duration_s)
    s = run.summary
    return {"controller": name, "fell": s["fell"], "duration_s": s["duration_s"],
            "steady_speed_cm_s": s["steady_speed_cm_s"], "speed_std_cm_s": s["speed_std_cm_s"],
            "steady_energy_per_stride_J": s.get("steady_energy_per_stride_J"),
            "gait_energy_per_stride_J": s["gait_energy_per_stride_J"],
            "strides": s["strides"], "wall_s": s["wall_s"],
            "wall_per_sim_s": s["wall_s"] / max(s["duration_s"], 1e-9)}


def _run(ctl, *, duration_s, friction, terrain=None, speed_cm_s=None, knobs=None):
    from ..scenarios import run_scenario
    from .evaluate import run_learned

    if isinstance(ctl, LearnedPolicy):
        return run_learned(ctl, terrain=terrain, duration_s=duration_s, friction=friction,
                           speed_cm_s=speed_cm_s, knobs=knobs)
    return run_scenario(5, terrain=terrain, duration_s=duration_s, friction=friction,
                        speed_cm_s=speed_cm_s, knobs=knobs)


def _knobs(noise: float = 0.0, seed: int = 0, delay: int = 0):
    """Sensor noise of `noise` cm on x, y, l and `noise` deg on phi, alpha (the rates exact),
    seeded, and a command delay in ticks: a sweep point's knobs (`runner.knobs_of`)."""
    from ..experiments.runner import knobs_of
    from ..params import RobotParams

    return knobs_of({"noise_pos_cm": noise, "noise_angle_deg": noise, "noise_vel_cm_s": 0.0,
                     "noise_rate_deg_s": 0.0, "noise_seed": seed, "delay_ticks": delay,
                     "saturation": None, "mismatch_mass": 1.0, "mismatch_inertia": 1.0},
                    RobotParams.reference())


TRACK_TOL = 0.05  # a speed is tracked when the steady speed is within 5 % of the desired


def compare(controllers: dict, *, sigmas=(1.0, 2.0, 3.0, 4.06), n_seeds: int = 10,
            duration_s: float = 20.0, flat_s: float = 60.0, friction: float = 1.0,
            slopes=(), speeds=(), noises=(), delays=(), noise_seeds: int = 3,
            joins=("linear",), stored: dict | None = None, log=print) -> dict:
    """Run the comparison (module docstring); returns {"flat": [...], "rough": [...],
    "slopes": [...], "speeds": [...]} (rough: every join of `joins`, each row naming its
    join; slopes: one run per angle, deterministic, of duration_s; speeds: flat ground,
    flat_s, the steady speed against the desired one). `stored`: an earlier result whose
    controllers are kept as measured and not rerun (a name of `controllers` it holds is
    skipped); its settings must be these (one ParameterError naming the first that is not)."""
    from .. import terrain as terrain_mod
    from .evaluate import survival_sweep

    joins = [TERRAIN_OPTIONS["join"].check(j, "join") for j in joins]
    if not joins or len(set(joins)) != len(joins):
        raise ParameterError("join", joins, "must name each join once, at least one")
    settings = {"sigmas_cm": [float(x) for x in sigmas], "n_seeds": n_seeds,
                "duration_s": duration_s, "flat_s": flat_s, "friction": friction,
                "joins": joins, "slopes_deg": [float(x) for x in slopes],
                "speeds_cm_s": [float(x) for x in speeds],
                "noises": [float(x) for x in noises], "delays": [int(x) for x in delays],
                "noise_seeds": noise_seeds}
    if stored is not None:
        for k in _SHARED:
            have = stored.get(k, ["linear"] if k == "joins" else None)
            if have != settings[k]:
                raise ParameterError(k, settings[k], f"must be the stored result's ({have!r}) "
                                     "to stand beside it")
        controllers = {k: v for k, v in controllers.items()
                       if k not in stored["policies"]}
    pols = {k: (v if isinstance(v, LearnedPolicy) or v == "paper" else load_policy(v))
            for k, v in controllers.items()}
    flat = []
    for name, ctl in pols.items():
        r = _flat(name, ctl, flat_s, friction)
        flat.append(r)
        log(f"flat {name}: {r}")
    rough = [row for j in joins
             for row in survival_sweep(pols, sigmas, range(n_seeds), duration_s=duration_s,
                                       friction=friction, join=j,
                                       on_run=lambda row: log(f"rough {row}"))]
    slope_rows, speed_rows = [], []
    for name, ctl in pols.items():
        for deg in slopes:
            s = _run(ctl, duration_s=duration_s, friction=friction,
                     terrain=terrain_mod.Slope(float(deg))).summary
            slope_rows.append({"controller": name, "slope_deg": float(deg), "fell": s["fell"],
                               "failure_time_s": s["failure_time_s"],
                               "steady_speed_cm_s": s["steady_speed_cm_s"]})
            log(f"slope {slope_rows[-1]}")
        for v in speeds:
            s = _run(ctl, duration_s=flat_s, friction=friction, speed_cm_s=float(v)).summary
            speed_rows.append({"controller": name, "desired_cm_s": float(v), "fell": s["fell"],
                               "steady_speed_cm_s": s["steady_speed_cm_s"]})
            log(f"speed {speed_rows[-1]}")
    robust_rows = []
    for name, ctl in pols.items():
        for lvl in noises:
            for sd in range(noise_seeds):
                s = _run(ctl, duration_s=flat_s, friction=friction,
                         knobs=_knobs(noise=float(lvl), seed=sd)).summary
                robust_rows.append({"controller": name, "knob": "noise", "value": float(lvl),
                                    "seed": sd, "fell": s["fell"],
                                    "failure_time_s": s["failure_time_s"]})
                log(f"noise {robust_rows[-1]}")
        for d in delays:
            s = _run(ctl, duration_s=flat_s, friction=friction, knobs=_knobs(delay=int(d))).summary
            robust_rows.append({"controller": name, "knob": "delay", "value": float(d),
                                "seed": 0, "fell": s["fell"],
                                "failure_time_s": s["failure_time_s"]})
            log(f"delay {robust_rows[-1]}")
    res = {"flat": flat, "rough": rough, "slopes": slope_rows, "speeds": speed_rows,
           "robust": robust_rows, **settings,
           "policies": {k: (v.meta if isinstance(v, LearnedPolicy) else "scenario 5")
                        for k, v in pols.items()}}
    if stored is not None:  # the stored controllers first, as they were measured
        for k in ("flat", "rough", "slopes", "speeds", "robust"):
            res[k] = [dict(r, join=r.get("join", "linear")) if k == "rough" else r
                      for r in stored.get(k, [])] + res[k]
        res["policies"] = {**stored["policies"], **res["policies"]}
    return res


def tables(res: dict) -> str:
    """The comparison as markdown tables."""
    names = [r["controller"] for r in res["flat"]]
    n = res["n_seeds"]
    lines = []
    for join in res.get("joins", ["linear"]):
        what = "steps join, 1 mm risers" if join == "steps" else "linear join"
        lines += [f"Survival of {res['duration_s']:g} s on rough ground ({what}), mu = "
                  f"{res['friction']:g}, terrain seeds 0-{n - 1} (runs without a fall / {n}; "
                  "mean time of the falls):", "",
                  "| sigma [cm] | " + " | ".join(names) + " |",
                  "|---|" + "---|" * len(names)]
        for sig in res["sigmas_cm"]:
            cells = []
            for name in names:
                rows = [r for r in res["rough"] if r["controller"] == name
                        and r["sigma_cm"] == sig and r.get("join", "linear") == join]
                ok = sum(not r["fell"] for r in rows)
                tf = [r["failure_time_s"] for r in rows if r["fell"]]
                cells.append(f"{ok}/{len(rows)}" + (f" ({np.mean(tf):.1f} s)" if tf else ""))
            lines.append(f"| {sig:g} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [f"Flat ground, {res['flat_s']:g} s at 14.5 cm/s desired (second half):", "",
              "| controller | fell | steady speed [cm/s] | energy per stride [J] | vs the "
              "tracked gait's optimum | wall time per simulated s [s] |",
              "|---|---|---|---|---|---|"]

    def f(v, fmt):
        return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt % v

    for r in res["flat"]:
        e, g = r["steady_energy_per_stride_J"], r["gait_energy_per_stride_J"]
        lines.append(f"| {r['controller']} | {'yes' if r['fell'] else 'no'} | "
                     f"{f(r['steady_speed_cm_s'], '%.2f')} +- {f(r['speed_std_cm_s'], '%.2f')} | "
                     f"{f(e, '%.3f')} | "
                     f"{f(None if e is None else 100 * (e / g - 1), '%+.0f %%')} "
                     f"(optimum {g:.3f} J) | {r['wall_per_sim_s']:.3f} |")
    if res.get("slopes"):
        degs = sorted({r["slope_deg"] for r in res["slopes"]})
        lines += ["", f"Slopes, one run of {res['duration_s']:g} s each (deterministic), mu = "
                  f"{res['friction']:g}: survived (with its steady speed along x), or the time "
                  "of the fall:", "",
                  "| slope [deg] | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
        for d in degs:
            cells = []
            for name in names:
                r = next((r for r in res["slopes"] if r["controller"] == name
                          and r["slope_deg"] == d), None)
                v = None if r is None else r["steady_speed_cm_s"]
                cells.append("-" if r is None else (
                    f"fell at {r['failure_time_s']:.1f} s" if r["fell"] else
                    "survived" + ("" if v is None or not math.isfinite(v)
                                  else f", {v:.2f} cm/s")))
            lines.append(f"| {d:+g} | " + " | ".join(cells) + " |")
    if res.get("speeds"):
        vs = sorted({r["desired_cm_s"] for r in res["speeds"]})
        lines += ["", f"Speed tracking on flat ground, {res['flat_s']:g} s each: the steady "
                  f"speed [cm/s] and its error (tracked: within {100 * TRACK_TOL:g} %):", "",
                  "| desired [cm/s] | " + " | ".join(names) + " |",
                  "|---|" + "---|" * len(names)]
        for v in vs:
            cells = []
            for name in names:
                r = next((r for r in res["speeds"] if r["controller"] == name
                          and r["desired_cm_s"] == v), None)
                if r is None:
                    cells.append("-")
                elif r["fell"] or r["steady_speed_cm_s"] is None:
                    cells.append("fell")
                else:
                    e = r["steady_speed_cm_s"] / v - 1.0
                    cells.append(f"{r['steady_speed_cm_s']:.2f} ({100 * e:+.1f} %"
                                 f"{'' if abs(e) <= TRACK_TOL else ', not tracked'})")
            lines.append(f"| {v:g} | " + " | ".join(cells) + " |")
    for knob, head in (("noise", "sensor noise on the positions, s cm on x, y, l and s deg on "
                                 "phi, alpha (rates exact)"),
                       ("delay", "the command delayed by n 1 ms ticks")):
        rows = [r for r in res.get("robust", []) if r["knob"] == knob]
        if not rows:
            continue
        lines += ["", f"Flat ground, {res['flat_s']:g} s at 14.5 cm/s desired, {head}: runs "
                  "without a fall (mean time of the falls):", "",
                  f"| {'s' if knob == 'noise' else 'n'} | " + " | ".join(names) + " |",
                  "|---|" + "---|" * len(names)]
        for val in sorted({r["value"] for r in rows}):
            cells = []
            for name in names:
                rr = [r for r in rows if r["controller"] == name and r["value"] == val]
                tf = [r["failure_time_s"] for r in rr if r["fell"]]
                cells.append(f"{sum(not r['fell'] for r in rr)}/{len(rr)}"
                             + (f" ({np.mean(tf):.1f} s)" if tf else ""))
            lines.append(f"| {val:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m monopod.learning.compare",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/compare")
    ap.add_argument("--seeds", type=int, default=10, help="terrain seeds 0..N-1 (default 10)")
    ap.add_argument("--duration", type=float, default=20.0, help="rough runs [s] (default 20)")
    ap.add_argument("--flat", type=float, default=60.0, help="flat run [s] (default 60)")
    ap.add_argument("--sigmas", type=float, nargs="+", default=[1.0, 2.0, 3.0, 4.06])
    ap.add_argument("--join", default="linear", metavar="JOIN[,JOIN]",
                    help="rough ground's joins, comma-separated: linear, steps or both "
                    "(default linear)")
    ap.add_argument("--with", dest="stored", default=None, metavar="COMPARE_JSON",
                    help="an earlier compare.json: its controllers stand beside this run's "
                    "as measured, not rerun (same settings)")
    ap.add_argument("--slopes", type=float, nargs="*", default=[],
                    help="slopes [deg] to run each controller on (one run each)")
    ap.add_argument("--speeds", type=float, nargs="*", default=[],
                    help="desired speeds [cm/s] (0-25) to track on flat ground")
    ap.add_argument("--noise", type=float, nargs="*", default=[],
                    help="sensor-noise levels s: s cm on x, y, l and s deg on phi, alpha")
    ap.add_argument("--noise-seeds", type=int, default=3, help="noise seeds per level")
    ap.add_argument("--delays", type=int, nargs="*", default=[],
                    help="command delays [1 ms ticks]")
    ap.add_argument("--policy", action="append", default=None, metavar="NAME=FILE",
                    help="a policy to compare (default the shipped residual and plain ones)")
    a = ap.parse_args(argv)
    ctl = {"paper": "paper"}
    if a.policy:
        for item in a.policy:
            k, _, v = item.partition("=")
            ctl[k] = v
    else:
        ctl["learned residual"] = str(shipped_policy_path("residual"))
        ctl["learned plain"] = str(shipped_policy_path("plain"))
    out = Path(a.out)
    stored = None
    try:
        if a.stored:
            stored = json.loads(Path(a.stored).read_text())
        out.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        res = compare(ctl, sigmas=a.sigmas, n_seeds=a.seeds, duration_s=a.duration,
                      flat_s=a.flat, slopes=a.slopes, speeds=a.speeds, noises=a.noise,
                      delays=a.delays, noise_seeds=a.noise_seeds,
                      joins=[j.strip() for j in a.join.split(",")], stored=stored,
                      log=lambda s: print(s, file=sys.stderr, flush=True))
    except (OSError, ValueError, KeyError) as e:  # ParameterError is a ValueError
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 2
    res["wall_s"] = time.perf_counter() - t0 + (stored or {}).get("wall_s", 0.0)
    (out / "compare.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    md = tables(res)
    (out / "compare.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
