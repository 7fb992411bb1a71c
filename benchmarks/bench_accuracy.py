"""Accuracy against speed of the hybrid simulator's tolerance (rtol, atol = rtol / 10).

    PYTHONPATH=src python benchmarks/bench_accuracy.py

For 150 s (physical) of Raibert hopping on flat ground: wall time, integrator work per control
tick, and the largest error of the energy account (mechanical + spring energy + impact losses
+ damper dissipation - net motor work, constant in exact arithmetic) at every event; for the
first 3 s: the largest deviation of q and of the touch-down times from a run at rtol 1e-12.
"""

from __future__ import annotations

import time

import numpy as np

from monopod import Monopod, RobotParams, terrain
from monopod.control import raibert_hopper
from monopod.simulator import State, energy_account, simulate


def main() -> None:
    p = RobotParams.reference()
    m = Monopod(p)

    def account(z):
        return energy_account(m, z)

    s0 = State.apex(1.2, 0.05)
    e0 = account(s0.vector())
    kw = dict(initial_state=s0)
    simulate(p, terrain.Flat(), raibert_hopper(), duration_s=0.5, **kw)  # compile
    ref = simulate(p, terrain.Flat(), raibert_hopper(), duration_s=3.0, rtol=1e-12, atol=1e-13,
                   **kw)
    print(f"{'rtol':>6} {'wall s':>7} {'steps/tick':>10} {'f-evals/tick':>12} "
          f"{'energy account err':>18} {'max|dq| 3 s':>12} {'touch-down dt 3 s':>17}")
    for rt in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        t0 = time.perf_counter()
        r = simulate(p, terrain.Flat(), raibert_hopper(), duration_s=150.0, rtol=rt,
                     atol=rt / 10, **kw)
        wall = time.perf_counter() - t0
        r3 = simulate(p, terrain.Flat(), raibert_hopper(), duration_s=3.0, rtol=rt, atol=rt / 10,
                      **kw)
        err = max([abs(account(e["z"]) - e0) for e in r.events()]
                  + [abs(account(r.final_state) - e0)]) / e0
        n = min(r3.event_times("touchdown").size, ref.event_times("touchdown").size)
        dtd = np.abs(r3.event_times("touchdown")[:n] - ref.event_times("touchdown")[:n]).max()
        dq = np.abs(r3.q - ref.q).max()
        i = r.meta["integrator"]
        ticks = r.log.shape[0]
        fell = f"  FELL: {r.failure_reason}" if r.failed else ""
        print(f"{rt:6.0e} {wall:7.3f} {i['steps'] / ticks:10.2f} "
              f"{i['derivative_evaluations'] / ticks:12.2f} {err:18.1e} {dq:12.1e} "
              f"{dtd * p.units.time_s:15.1e} s{fell}")
    print("energy account error relative to the initial energy; q in l0 and rad")


if __name__ == "__main__":
    main()
