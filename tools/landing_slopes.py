"""The slope of the faces a hopper lands on, rough ground joined linearly and as steps.

For each join: the ground's own statistics (the median slope of its segments, weighted by
their horizontal length: what a foot dropped at a uniformly random x meets) and, from runs
of a Table I scenario on that ground, the slope of the face at every touch-down (from the
contact normal the simulator records; touch-downs on the flat start zone left out) and the
share of touch-downs on faces steeper than the mu = 1 cone (45 deg).

    python tools/landing_slopes.py --scenario 4 --sigma-cm 4.06 --seeds 0..4 --duration 20
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np


def _seeds(text: str) -> list[int]:
    if ".." in text:
        a, b = text.split("..", 1)
        return list(range(int(a), int(b) + 1))
    return [int(t) for t in text.split(",")]


def ground_median_slope_deg(ter) -> float:
    """Median of |slope| over x (segments weighted by their horizontal extent)."""
    xs, zs = ter.xs, ter.zs
    dx = np.diff(xs)
    ang = np.degrees(np.arctan(np.abs(np.diff(zs)) / dx))
    order = np.argsort(ang)
    w = np.cumsum(dx[order])
    return float(ang[order][np.searchsorted(w, 0.5 * w[-1])])


def main(argv: list[str] | None = None) -> int:
    from monopod.scenarios import run_scenario
    from monopod.terrain_spec import TerrainSpec

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=int, default=4)
    ap.add_argument("--sigma-cm", type=float, default=4.06)
    ap.add_argument("--seeds", type=_seeds, default=_seeds("0..4"))
    ap.add_argument("--duration", type=float, default=20.0, help="per run [s]")
    ap.add_argument("--friction", type=float, default=1.0)
    a = ap.parse_args(argv)
    out = {}
    for join in ("linear", "steps"):
        slopes, ground, falls = [], [], []
        for seed in a.seeds:
            spec = TerrainSpec("rough", sigma_cm=a.sigma_cm, seed=seed, join=join)
            ter = spec.build()
            ground.append(ground_median_slope_deg(ter))
            run = run_scenario(a.scenario, terrain=ter, duration_s=a.duration,
                               friction=a.friction)
            r = run.result
            for e in r.events("touchdown"):
                if e["info"][0] <= ter.flat_until:  # the flat start zone is not rough ground
                    continue
                nx, ny = e["info"][2], e["info"][3]
                slopes.append(math.degrees(math.atan2(abs(nx), ny)))
            falls.append(round(r.failure_time * r.params.units.time_s, 1) if r.failed
                         else None)
        s = np.array(slopes)
        out[join] = {
            "ground_median_slope_deg": float(np.median(ground)),
            "touchdowns": int(s.size),
            "landing_median_slope_deg": float(np.median(s)) if s.size else None,
            "landing_share_steeper_than_45_deg": float(np.mean(s > 45.0)) if s.size else None,
            "falls": falls,
        }
        print(f"{join}: ground median slope {out[join]['ground_median_slope_deg']:.1f} deg; "
              f"{s.size} touch-downs, median landing face "
              f"{out[join]['landing_median_slope_deg']:.1f} deg, "
              f"{100 * out[join]['landing_share_steeper_than_45_deg']:.0f} % steeper than "
              f"45 deg; fall times [s] {falls}")
    print(json.dumps({"scenario": a.scenario, "sigma_cm": a.sigma_cm, "seeds": a.seeds,
                      "duration_s": a.duration, **out}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
