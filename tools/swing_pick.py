"""Hand-picking the perceptive swing height on TRAINING seeds (docs/rough-ground.md
section 8): each named lever set of `CONFIGS` on each scenario:sigma cell, rough ground
(join from $JOIN, default steps) at mu = 1, one run per seed; a run survives by `monopod
reproduce`'s rule (no fall, on average at least half the desired speed). Rows are appended
to OUT (JSON lines; a killed study resumes) and the summary is printed from all its rows.
A set named NAME@CONST=value;... runs NAME with module constants of `control.tuned`
overridden (e.g. hand+swing1@SWING_LEG_MIN=0.75); NAME|lever=value;... with levers of
`TunedConfig` changed (e.g. hand+swing1|touchdown_clock=map).

    JOIN=steps python tools/swing_pick.py paper,hand+swing1 4:3,5:1.5 10..29 60 OUT.jsonl
"""

from __future__ import annotations

import json
import os
import sys
import time
from multiprocessing import Pool

import numpy as np

HAND = dict(foothold_margin_cm=0.3, foothold_reach_cm=1.5, foothold_slope_deg=30.0,
            liftoff_clear_cm=0.5)
CONFIGS = {
    "paper": None,
    "swing0.5": dict(swing_clear_cm=0.5),
    "swing1": dict(swing_clear_cm=1.0),
    "swing2": dict(swing_clear_cm=2.0),
    "hand": HAND,  # section 7's hand-picked perceptive set
    "hand+swing0.5": dict(HAND, swing_clear_cm=0.5),
    "hand+swing1": dict(HAND, swing_clear_cm=1.0),
    "hand+swing1.5": dict(HAND, swing_clear_cm=1.5),
    "hand+swing2": dict(HAND, swing_clear_cm=2.0),
    "fh+swing1": dict(foothold_margin_cm=0.3, foothold_reach_cm=1.5, foothold_slope_deg=30.0,
                      swing_clear_cm=1.0),
    "lo+swing1": dict(liftoff_clear_cm=0.5, swing_clear_cm=1.0),
    "hand_lc1+swing1": dict(HAND, liftoff_clear_cm=1.0, swing_clear_cm=1.0),
}
SPEED = {4: 3.2, 5: 14.5}


def one(task):
    name, n, sig, seed, dur = task
    import monopod.control.tuned as tuned_mod
    from monopod.control.tuned import TunedConfig
    from monopod.scenarios import run_scenario
    from monopod.terrain_spec import TerrainSpec

    base, extra = name, {}
    if "|" in base:  # NAME|lever=value;lever=value: the named set with levers changed
        base, levers = base.split("|")
        for kv in levers.split(";"):
            k, v = kv.split("=")
            try:
                extra[k] = (tuple(float(x) for x in v.split(",")) if "," in v
                            else float(v))  # (a list: stance_weights=1,0.01,100)
            except ValueError:  # a lever that takes a name (gait_family)
                extra[k] = v
    if "@" in base:
        base, over = base.split("@")
        for kv in over.split(";"):
            k, v = kv.split("=")
            setattr(tuned_mod, k, float(v))
    ter = TerrainSpec("rough", sigma_cm=sig, seed=seed,
                      join=os.environ.get("JOIN", "steps")).build()
    kw = CONFIGS[base]
    if extra:
        kw = dict(kw or {}, **extra)
    t0 = time.time()
    if kw is None:
        run = run_scenario(n, terrain=ter, duration_s=dur)
    else:
        run = run_scenario(n, terrain=ter, duration_s=dur, controller="tuned",
                           tuned=TunedConfig(**kw))
    s, r = run.summary, run.result
    v = s.get("average_speed_cm_s") or 0.0
    ok = (not r.failed) and v >= 0.5 * SPEED[n]
    return dict(name=name, n=n, sigma=sig, seed=seed, dur=dur, ok=bool(ok),
                t_end=float(r.t[-1] * r.params.units.time_s),
                fail=str(s.get("failure") or ""), v=v, wall=time.time() - t0)


def main() -> int:
    names = sys.argv[1].split(",")
    cells = [tuple(map(float, c.split(":"))) for c in sys.argv[2].split(",")]
    lo, hi = sys.argv[3].split("..")
    seeds = range(int(lo), int(hi) + 1)
    if int(hi) >= 200:
        raise SystemExit("training seeds only (0-199)")
    dur, out = float(sys.argv[4]), sys.argv[5]
    done = set()
    if os.path.exists(out):
        with open(out) as f:
            for line in f:
                d = json.loads(line)
                done.add((d["name"], d["n"], d["sigma"], d["seed"], d["dur"]))
    tasks = [(nm, int(n), s, sd, dur) for nm in names for (n, s) in cells for sd in seeds
             if (nm, int(n), s, sd, dur) not in done]
    with Pool(int(os.environ.get("WORKERS", "2"))) as pool, open(out, "a") as f:
        for d in pool.imap_unordered(one, tasks):
            f.write(json.dumps(d) + "\n")
            f.flush()
    with open(out) as f:
        rows = [json.loads(line) for line in f]
    for (n, s) in cells:
        for nm in names:
            rr = [r for r in rows if r["name"] == nm and r["n"] == int(n) and r["sigma"] == s
                  and r["dur"] == dur and r["seed"] in seeds]
            fails: dict[str, int] = {}
            for r in rr:
                if not r["ok"]:
                    fails[r["fail"][:20]] = fails.get(r["fail"][:20], 0) + 1
            print(f"scen {int(n)} sigma {s:g} {nm:12s} {sum(r['ok'] for r in rr):2d}/{len(rr)}"
                  f"  mean t_end {np.mean([r['t_end'] for r in rr]):6.1f} s  {fails}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
