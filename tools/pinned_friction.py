"""What a pinned-foot result asks of the ground: runs of a Table I scenario with the foot
pinned (mu = inf) on rough ground, and from each the share of touch-downs on faces steeper
than the mu = 1 cone (45 deg; the flat start zone left out), the share of stance samples
whose contact force lies outside it, and the largest friction ratio |lambda_t| / lambda_n.

    python tools/pinned_friction.py --scenario 4 --sigma-cm 4.06 --join linear \
        --tuned-file reach --seeds 5000..5019 --duration 150
"""

from __future__ import annotations

import argparse
import math

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(prog="python tools/pinned_friction.py")
    ap.add_argument("--scenario", type=int, default=4)
    ap.add_argument("--sigma-cm", type=float, default=4.06)
    ap.add_argument("--join", default="linear")
    ap.add_argument("--tuned-file", default=None, help="the tuned controller's file or "
                    "packaged name (default: the paper's law)")
    ap.add_argument("--seeds", default="5000..5019")
    ap.add_argument("--duration", type=float, default=150.0)
    a = ap.parse_args()
    from monopod.control.tuned import tuned_preset
    from monopod.scenarios import run_scenario
    from monopod.terrain_spec import TerrainSpec

    lo, hi = (int(v) for v in a.seeds.split(".."))
    kw = {} if a.tuned_file is None else dict(
        controller="tuned", tuned=tuned_preset(a.tuned_file, scenario=a.scenario))
    steep = total = outside = stance = survived = 0
    ratios = []
    cone = math.sin(math.radians(45.0))
    for seed in range(lo, hi + 1):
        ter = TerrainSpec("rough", sigma_cm=a.sigma_cm, seed=seed, join=a.join).build()
        run = run_scenario(a.scenario, terrain=ter, duration_s=a.duration, friction=math.inf,
                           **kw)
        r = run.result
        survived += not r.failed
        cm = r.params.units.factor("length_cm")
        for e in r.events("touchdown"):
            if e["info"][0] * cm >= 5.0:  # past the flat start zone
                total += 1
                steep += abs(e["info"][2]) > cone
        fr = r.friction_ratio
        st = np.isfinite(fr) & (r.phase > 0)
        outside += int(np.sum(fr[st] > 1.0))
        stance += int(np.sum(st))
        ratios.append(float(np.max(fr[st])) if np.any(st) else 0.0)
    n = hi - lo + 1
    print(f"scenario {a.scenario}, {a.join} sigma {a.sigma_cm:g} cm, pinned foot, "
          f"{a.tuned_file or 'paper'}: {survived} of {n} survive {a.duration:g} s")
    print(f"  touch-downs on faces steeper than 45 deg: {steep} of {total} "
          f"({100 * steep / max(total, 1):.1f} %)")
    print(f"  stance samples outside the mu = 1 cone: {100 * outside / max(stance, 1):.1f} %")
    print(f"  largest friction ratio per run: median {np.median(ratios):.2f}, "
          f"max {max(ratios):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
