"""The five scenarios of the paper's Table I: the presets (`presets`), how a run of one is
assembled from a tracked gait and a controller (`assembly`), the run and its summary
(`run`), and the closed loop's Floquet analysis (`floquet`).

| scenario | 1 | 2 | 3 | 4 | 5 |
|---|---|---|---|---|---|
| feature | open loop | pure feed-forward | + feedback | + trajectory modifier | + regulator |
| trajectory interpolation | - | spline | spline | linear | linear |
| stance controller | - | fwd | fwd + fb | fwd + fb | fwd + fb |
| flight controller | - | fwd | fwd + fb | fb | fb |
| soft transitions | - | no | no | yes | yes |
| Raibert's law | no | no | no | yes | yes |
| arc-shaped foot path | no | no | no | yes | yes |
| speed regulator | no | no | no | no | yes |

Scenario 1 is the open-loop motor-level replay of the gait (`gaits.replay`); 2-5 are the
paper's controller (`paper.paper_controller`) with the blocks of the table switched on.
Without the trajectory modifier (2, 3) the desired trajectory runs on the clock from the
gait's apex, phase after phase ("recorded trajectories replicated for multiple periods");
the inverse dynamics still uses the sensed contact phase.

Every run starts at the tracked gait's flight apex (its state, hip height above the terrain
under it) and lasts `duration_s` (the paper: 150 s). The tracked gaits (library families,
`gaits.library`):

* 1-3: ``standard`` at 14.5 cm/s, the flat-ground energy optimum at the paper's nominal
  speed (open-loop unstable: the gait Fig. 3 replays);
* 4: ``clear8cm`` at 3.2 cm/s: Table I's scenario 4 runs at about 3.2 cm/s and is the one
  taken onto rough ground of sigma 4.06 cm, whose sample heights the 8.12 cm foot clearance
  (2 sigma) clears;
* 5: ``clear4cm`` at 14.5 cm/s: the paper's scenario-5 speed, and a clearance of 4.06 cm
  (1.75 sigma of the paper's sigma 2.32 cm for this scenario) at two thirds of the energy
  of the higher family. For another desired speed the trajectory source takes the family's
  library gait nearest to it (the paper kept the 14.5 cm/s gait and reports that its gains
  need retuning away from it; held at one gait, speeds 10 cm/s off it need a friction
  ratio above 2, i.e. slip at mu = 1) and the regulator trims the rest.
"""

from __future__ import annotations

from .assembly import (
    build_controller,
    check_controller,
    initial_state,
    load_scenario_gait,
    nearest_library_speed,
    tracked_gait_speed,
)
from .floquet import scenario_floquet
from .presets import PRESETS, SCENARIOS, Scenario, scenario
from .run import ScenarioRun, add_steady_energy, run_scenario, steady_speed

__all__ = ["PRESETS", "SCENARIOS", "Scenario", "ScenarioRun", "add_steady_energy",
           "build_controller", "check_controller", "initial_state", "load_scenario_gait",
           "nearest_library_speed", "run_scenario", "scenario", "scenario_floquet",
           "steady_speed", "tracked_gait_speed"]
