"""Hot-loop workload for instruction counts (benchmarks/README.md, "Hot loop after the
cold-start change"): `python benchmarks/hotloop_run.py raibert|s5 T` runs T simulated seconds
of bench_simulator's Raibert run on flat ground or of the paper controller's scenario 5."""

import sys

from monopod import RobotParams, terrain
from monopod.control import raibert_hopper
from monopod.simulator import State, simulate

what, T = sys.argv[1], float(sys.argv[2])
if what == "raibert":
    r = simulate(RobotParams.reference(), terrain.Flat(), raibert_hopper(speed=0.1),
                 duration_s=T, initial_state=State.apex(1.2, 0.05), rtol=1e-9, atol=1e-10)
    print("end", r.end_time)
else:
    from monopod.scenarios import run_scenario

    run_scenario(5, duration_s=T)
    print("done")
