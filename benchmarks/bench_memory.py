"""Memory of long runs against the bound the simulator plans before it starts.

    PYTHONPATH=src python benchmarks/bench_memory.py [--long-s 3000] [--full-s 600]

Runs the Raibert hopper on flat ground for --long-s simulated seconds at a 10 Hz log rate and
for --full-s seconds at the full 1 kHz, traces the allocations with tracemalloc and prints
the peak beside the run's planned bound (`meta["memory_bound_bytes"]`), per simulated second
too. The figures docs/results.md quotes come from this script.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

from monopod import RobotParams, terrain
from monopod.control import raibert_hopper
from monopod.simulator import State, simulate


def traced(duration_s: float, log_rate_hz: float | None) -> tuple[float, float, float, int]:
    p = RobotParams.reference()
    kw = dict(initial_state=State.apex(1.2, 0.05), log_rate_hz=log_rate_hz)
    simulate(p, terrain.Flat(), raibert_hopper(0.05), duration_s=0.01, **kw)  # kernels loaded
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        r = simulate(p, terrain.Flat(), raibert_hopper(0.05), duration_s=duration_s, **kw)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    wall = time.perf_counter() - t0
    if r.failed:
        raise SystemExit(f"the benchmark run fell: {r.failure_reason}")
    return peak, r.meta["memory_bound_bytes"], wall, int(r.summary()["strides"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--long-s", type=float, default=3000.0)
    ap.add_argument("--full-s", type=float, default=600.0)
    a = ap.parse_args()
    for dur, rate in ((a.long_s, 10.0), (a.full_s, None)):
        peak, bound, wall, strides = traced(dur, rate)
        label = f"{dur:g} s at {'10 Hz' if rate else '1 kHz'} log rate"
        print(f"{label}: peak {peak / 1e6:.1f} MB ({peak / dur / 1e3:.1f} kB per simulated "
              f"second), bound {bound / 1e6:.1f} MB, ratio {peak / bound:.2f}; {strides} "
              f"strides, wall {wall:.1f} s")


if __name__ == "__main__":
    main()
