"""Benchmark: the tuned controller's 150 s episode beside the paper's (issue 17 target: at
most 10 % more wall time).

    PYTHONPATH=src python benchmarks/bench_tuned.py [--repeat 3] [--tuned-file PATH]

Scenario 5 at 14.5 cm/s, 150 s, mu = 1, on rough ground of sigma 0.5 cm (seed 0, the
README's main job) and on flat ground; after a warm-up that compiles both, the two
controllers are run in --repeat pairs (the order alternating from pair to pair) and the best
of each is printed side by side with the ratio of the bests, beside the median of the
pair-by-pair ratios and its quartiles (the figure a noisy machine moves least). Both are
the compiled law inside the compiled simulation loop; the tuned one is the same law inside
its levers' wrapper.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from monopod.control.tuned import tuned_preset
from monopod.scenarios import run_scenario
from monopod.terrain_spec import make_terrain


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=150.0)
    ap.add_argument("--tuned-file", default=None)
    a = ap.parse_args()
    lev = tuned_preset(a.tuned_file, scenario=5)
    jobs = {"rough sigma 0.5 cm, seed 0": make_terrain("rough", sigma_cm=0.5, seed=0),
            "flat": make_terrain("flat")}
    for ter in jobs.values():  # warm-up: compile both
        run_scenario(5, terrain=ter, duration_s=0.5)
        run_scenario(5, terrain=ter, duration_s=0.5, controller="tuned", tuned=lev)
    print(f"levers: {', '.join(lev.levers_on()) or 'none'}; best of {a.repeat}, interleaved")
    print(f"wall time per {a.duration:g} s episode (a run that falls: scaled from its "
          "simulated time)")
    print(f"{'job':<28} {'paper [s]':>10} {'tuned [s]':>10} {'ratio':>7} {'pairs':>17}"
          "  outcome (paper / tuned)")
    for name, ter in jobs.items():
        best = {"paper": float("inf"), "tuned": float("inf")}
        out = {}
        ratios = []
        for k in range(a.repeat):
            # each pair back to back, its order alternating: a slow spell of the machine
            # (another tenant, a clock change) then weighs on both sides of a pair alike
            w = {}
            for ctl in (("paper", "tuned") if k % 2 == 0 else ("tuned", "paper")):
                t0 = time.perf_counter()
                run = run_scenario(5, terrain=ter, duration_s=a.duration, controller=ctl,
                                   tuned=lev if ctl == "tuned" else None)
                s = run.summary
                # per simulated second: a run that falls early is not a whole episode
                w[ctl] = (time.perf_counter() - t0) / s["duration_s"] * a.duration
                best[ctl] = min(best[ctl], w[ctl])
                out[ctl] = (f"fell {s['failure_time_s']:.1f} s" if s["fell"] else
                            f"{s['steady_speed_cm_s']:.2f} cm/s")
            ratios.append(w["tuned"] / w["paper"])
        q1, med, q3 = np.percentile(ratios, [25, 50, 75])
        print(f"{name:<28} {best['paper']:>10.3f} {best['tuned']:>10.3f} "
              f"{best['tuned'] / best['paper']:>7.3f} {med:>7.3f} [{q1:.3f}-{q3:.3f}]"
              f"  {out['paper']} / {out['tuned']}")
    print("ratio: of the bests; pairs: the median of the pair-by-pair ratios [quartiles]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
