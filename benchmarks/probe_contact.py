"""Probe of the Coulomb contact (issue: every ending physical): the Raibert baseline at the
default friction mu = 1.0 on Gaussian-rough ground (20 terrain seeds at each sigma) and on
slopes, 30 s each, from an apex 1.2 l0 high moving at 0.05 sqrt(g l0). Prints the count of
runs per ending; any numerical breakdown (Zeno, step size, singular, non-finite) or an
inconsistent contact is listed run by run.

    PYTHONPATH=src python benchmarks/probe_contact.py [--duration 30] [--seeds 20] [--mu 1.0]
"""

from __future__ import annotations

import argparse
import collections
import time

from monopod import RobotParams, terrain
from monopod.control.raibert import raibert_hopper
from monopod.simulator import State, core, simulate
from monopod.simulator.result import NUMERICAL_FAILURES


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--mu", type=float, default=1.0)
    a = ap.parse_args()
    p = RobotParams.reference()
    cm = p.units.factor("length_cm")
    cases = [(f"rough sigma {s:g} cm", terrain.Rough(sigma=s / cm, seed=k))
             for s in (1.0, 2.0, 4.06) for k in range(a.seeds)]
    cases += [(f"slope {d:+g} deg", terrain.Slope(d)) for d in (-30, -10, 5, 12, 20)]
    t0 = time.perf_counter()
    table: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    bad = []
    slide_s = 0.0
    for name, ter in cases:
        r = simulate(p, ter, raibert_hopper(), duration_s=a.duration, friction=a.mu,
                     initial_state=State.apex(1.2, 0.05, terrain=ter))
        s = r.summary()
        slide_s += s["time_sliding_s"]
        end = "full duration" if not r.failed else r.failure_reason.split(":")[0]
        table[name.split(" seed")[0] if "rough" in name else name][end] += 1
        if r.failure_code in NUMERICAL_FAILURES or r.failure_code == core.FAIL_INCONSISTENT:
            bad.append((name, getattr(ter, "seed", None), r.failure_reason,
                        r.failure_time * p.units.time_s))
    wall = time.perf_counter() - t0
    print(f"Raibert baseline, mu = {a.mu:g}, {a.duration:g} s per run, {len(cases)} runs, "
          f"{wall:.1f} s wall, {slide_s:.2f} s spent sliding in all")
    for name, c in table.items():
        print(f"  {name:<22} " + ", ".join(f"{k}: {v}" for k, v in sorted(c.items())))
    print(f"numerical or inconsistent endings: {len(bad)}")
    for b in bad:
        print("   ", b)


if __name__ == "__main__":
    main()
