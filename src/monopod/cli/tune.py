"""`monopod tune` (CMA-ES over the tuned controller's levers) and `monopod tune --ablation`.

Tuning: every candidate scored by Dask sweep runs on training seeds (0-199) only; resumes
after a kill (repeat the command); writes OUT/tuned.json after every generation, the file
`monopod scenario N --controller tuned --tuned-file OUT/tuned.json` loads. `--ablation FILE`
instead measures the paper's law, each lever of FILE alone and all together on evaluation
seeds (5000 and up) and prints the Markdown table (also OUT/ablation.md).
"""

from __future__ import annotations

import argparse
import json
import time
from datetime import UTC, datetime
from pathlib import Path

from ._args import int_type, range_type
from .falls import _list


def _sigmas(text: str) -> list[tuple[int, str, float]]:
    """'4:linear=1.5,5:linear=1' -> [(4, 'linear', 1.5), (5, 'linear', 1.0)]."""
    out = []
    for item in text.split(","):
        item = item.strip()
        try:
            left, val = item.split("=")
            sc, join = left.split(":")
            v = float(val)
            s = int(sc)
        except ValueError:
            raise argparse.ArgumentTypeError(f"--sigma-cm expects SCENARIO:JOIN=CM,..., got "
                                             f"{item!r}") from None
        if s not in (4, 5) or not 0.0 < v <= 14.5:
            raise argparse.ArgumentTypeError(f"--sigma-cm {item}: scenario must be 4 or 5 and "
                                             "sigma in (0, 14.5] cm")
        out.append((s, join, v))
    return out


def cmd_tune(a) -> int:
    from ..experiments.falls import JOINS
    from ..experiments.tune import TuneSettings, ablation, ablation_table, tune

    for j in a.join:
        if j not in JOINS:
            from ..errors import ParameterError

            raise ParameterError("--join", j, f"must be one of {list(JOINS)}")
    sigma = a.sigma_cm or [(sc, j, {(4, "linear"): 1.5, (5, "linear"): 1.0}.get(
        (sc, j), {4: 4.06, 5: 2.32}[sc])) for sc in a.scenarios for j in a.join]
    cmd = a.command_line
    if a.ablation:
        from ..control.tuned import load_tuned
        from ..experiments.tune import check_seeds

        seeds = check_seeds(a.seeds or list(range(5000, 5020)), train=False)
        levers, _ = load_tuned(a.ablation, option="--ablation")
        sm = {(sc, j): v for sc, j, v in sigma}
        t0 = time.perf_counter()
        mu = None if a.friction == float("inf") else a.friction
        res = ablation(a.out, levers, seeds=seeds, joins=a.join, sigma=sm,
                       duration_s=a.duration, flat_duration_s=a.flat_duration,
                       workers=a.workers, progress=a.progress, mu=mu,
                       noise_seeds=a.noise_seeds or (), ends_only=a.ends_only)
        wall = time.perf_counter() - t0
        text = (f"Measured {datetime.now(UTC).strftime('%Y-%m-%d')} by `{cmd}` (evaluation "
                f"seeds {seeds[0]}..{seeds[-1]}, {a.duration:g} s rough, "
                f"{a.flat_duration:g} s flat, rough at mu = "
                f"{'inf (pinned foot)' if mu is None else f'{mu:g}'}"
                + (f", sensor-noise seeds {a.noise_seeds[0]}..{a.noise_seeds[-1]}"
                   if a.noise_seeds else "") + f"; wall {wall:.0f} s on {a.workers} "
                "worker(s)). Cells: seeds of "
                f"{len(seeds)} that survive (no fall for the whole run and on average at "
                "least half the desired speed, `monopod reproduce`'s rule); flat: energy "
                "per stride over the second half against the tracked gait's optimum, and "
                "the speed.\n\n"
                + ablation_table(res, a.join, sm))
        Path(a.out).mkdir(parents=True, exist_ok=True)
        Path(a.out, "ablation.md").write_text(text)
        Path(a.out, "ablation.json").write_text(json.dumps(res, indent=1, default=float))
        print(text)
        return 0
    s = TuneSettings(generations=a.generations, popsize=a.popsize,
                     seeds=tuple(a.seeds or range(0, 20)), duration_s=a.duration,
                     flat_duration_s=a.flat_duration, joins=tuple(a.join),
                     sigma=tuple(sigma), energy_weight=a.energy_weight, workers=a.workers,
                     perception=a.perception, sigma0=a.step, scenarios=tuple(a.scenarios))
    start = None
    if a.start is not None:
        from ..control.tuned import load_tuned

        start, _ = load_tuned(a.start, option="--start")
    t0 = time.perf_counter()
    state = tune(a.out, s, start=start, progress=a.progress, command=cmd)
    print(f"monopod tune: {len(state['generations'])} generations, training seeds "
          f"{s.seeds[0]}..{s.seeds[-1]}; wall {time.perf_counter() - t0:.0f} s this session, "
          f"{state['wall_s']:.0f} s in all")
    for sc, b in state["best"].items():
        print(f"  scenario {sc}: best cost {b['cost']:+.3f} at generation {b['generation']} "
              f"(survived fraction {b['survived_fraction']:.3f}, {b['survived_runs']} of "
              f"{b['rough_runs']} rough runs whole, flat energy "
              f"{100 * b['flat_energy_vs_gait']:+.1f} % vs the gait)")
        print("    levers: " + ", ".join(
            f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}"
            for k, v in b["levers"].items()))
    print(f"wrote {Path(a.out) / 'tuned.json'}")
    return 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    sp = subparsers.add_parser(
        "tune", help="tune the tuned controller's levers by CMA-ES (or --ablation FILE)",
        description="CMA-ES over the tuned controller's levers, each candidate scored by "
        "sweep runs of scenarios 4 and 5 on rough ground (training seeds 0-199, mu = 1) and "
        "the flat-ground energy of scenario 5 at 14.5 cm/s. Resumable (repeat the command); "
        "writes OUT/tuned.json. With --ablation FILE: the ablation table of FILE's levers on "
        "evaluation seeds (>= 5000).")
    sp.add_argument("--out", default="runs/tune", help="output folder")
    sp.add_argument("--generations", type=int_type("--generations", 1, 1000), default=10)
    sp.add_argument("--popsize", type=int_type("--popsize", 2, 200), default=8)
    sp.add_argument("--seeds", type=_list(int_type("--seeds", 0, 2**53 - 1), "--seeds"),
                    default=None, help="terrain seeds: training 0..199 (default 0..19); "
                    "--ablation: evaluation >= 5000 (default 5000..5019)")
    sp.add_argument("--join", type=lambda s: [t.strip() for t in s.split(",") if t.strip()],
                    default=["linear"], help="rough ground's joins, e.g. linear,steps")
    sp.add_argument("--scenarios", type=_list(int_type("--scenarios", 4, 5), "--scenarios"),
                    default=[4, 5], help="the scenarios searched, e.g. 5 (default 4,5; "
                    "another keeps --start's levers in the file)")
    sp.add_argument("--sigma-cm", type=_sigmas, default=None,
                    help="sigma per scenario and join, e.g. 4:linear=1.5,5:linear=1,"
                    "4:steps=4.06,5:steps=2.32 (default those)")
    sp.add_argument("--duration", type=range_type("--duration", 0.0, 1e4, "s", lo_open=True),
                    default=30.0, help="simulated time of a rough run [s] (default 30)")
    sp.add_argument("--flat-duration", type=range_type("--flat-duration", 0.0, 1e4, "s",
                                                       lo_open=True), default=30.0,
                    help="simulated time of the flat-ground energy run [s] (default 30)")
    sp.add_argument("--energy-weight", type=range_type("--energy-weight", 0.0, 100.0),
                    default=1.0, help="weight of the flat-ground energy excess in the cost")
    sp.add_argument("--workers", type=int_type("--workers", 1, 256), default=1,
                    help="dask worker processes (default 1)")
    sp.add_argument("--step", type=range_type("--step", 0.0, 1.0, lo_open=True), default=0.25,
                    help="CMA-ES's initial step size, as a fraction of each lever's range "
                    "(default 0.25; smaller refines around --start)")
    sp.add_argument("--perception", action="store_true",
                    help="also search the perceptive levers (the foothold, the lift-off "
                    "clearance, the swing height, the reach and the thrust ahead: the "
                    "controller reads the terrain map)")
    sp.add_argument("--start", default=None, metavar="TUNED_FILE",
                    help="start each search at this tuned file's levers (default: the "
                    "paper's behaviour)")
    sp.add_argument("--ablation", default=None, metavar="TUNED_FILE",
                    help="measure the ablation of this tuned file instead of tuning")
    sp.add_argument("--friction", type=range_type("--friction", 0.0, float("inf"),
                                                  lo_open=True), default=1.0, metavar="MU",
                    help="--ablation: the rough runs' Coulomb friction (default 1; inf: the "
                    "pinned foot)")
    sp.add_argument("--noise-seeds", type=_list(int_type("--noise-seeds", 0, 2**53 - 1),
                                                "--noise-seeds"), default=None,
                    help="--ablation: also scenario 5 on flat ground under sensor noise "
                    "(0.1 cm on x, y, l; 0.5 deg on phi, alpha) with these noise seeds "
                    "(evaluation: >= 5000)")
    sp.add_argument("--ends-only", action="store_true",
                    help="--ablation: only the paper's law, the tuned one and the tuned one "
                    "with its estimator")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None)
    sp.set_defaults(func=cmd_tune)
    return sp
