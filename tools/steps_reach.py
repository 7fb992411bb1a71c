"""What the steps join asks of the swing: the rise between consecutive footholds against
the clearance the robot's gait can give (issue 17, docs/rough-ground.md section 8).

For scenarios 4 and 5 a flat-ground run of the paper's law (the tracked gait, steady
second half) gives the stride length, the foot's peak height above the ground it left
(the blind swing's clearance) and the hip's apex height above that ground; the robot's
kinematic maximum is that apex height minus the shortest leg the failure rule allows
(0.5 l0): no swing of this gait lifts the foot higher. Then on the real terrain generator
(steps join, evaluation seeds) the footholds of a 150 s run at the scenario's speed are laid
one stride apart from the start (averaged over `--phases` offsets of the first foothold
within one stride), and each stride's required clearance is the highest ground over
(x_k, x_k+1] minus the ground at x_k (the tread left). Printed: a markdown table in SI.

    python tools/steps_reach.py --seeds 5000..5019
"""

from __future__ import annotations

import argparse

import numpy as np

SCENARIO_SPEEDS_CM_S = {4: 3.2, 5: 14.5}  # the scenarios' desired speeds (Table I)
SHORTEST_LEG_L0 = 0.5  # the failure rule: leg outside [0.5, 1.5] l0


def _seeds(text: str) -> list[int]:
    if ".." in text:
        a, b = text.split("..", 1)
        return list(range(int(a), int(b) + 1))
    return [int(t) for t in text.split(",")]


def flat_gait(n: int, duration_s: float) -> dict[str, float]:
    """Stride length, blind foot peak and hip apex (cm, above the ground left) of scenario
    n's paper law on flat ground, medians over the flights of the run's second half."""
    from monopod.model import Monopod
    from monopod.scenarios import run_scenario

    run = run_scenario(n, duration_s=duration_s)
    r = run.result
    if r.failed:
        raise SystemExit(f"scenario {n} fell on flat ground")
    cm = r.params.units.factor("length_cm")
    m = Monopod(r.params)
    tick = 1e-3 / r.params.units.time_s
    lo, td = r.event_times("liftoff"), r.event_times("touchdown")
    x_td, peak, apex = [], [], []
    for t in lo:
        nxt = td[td > t]
        # a real flight: a rebound within a few ticks of a touch-down is not a stride
        if not nxt.size or nxt[0] - t < 10 * tick:
            continue
        k0, k1 = np.searchsorted(r.t, t), np.searchsorted(r.t, nxt[0])
        f = np.array([m.foot(r.q[k]) for k in range(k0, k1 + 1)])
        if t > 0.5 * r.t[-1]:
            peak.append((f[:, 1].max() - f[0, 1]) * cm)
            apex.append((r.q[k0:k1 + 1, 1].max() - f[0, 1]) * cm)
        x_td.append(f[-1, 0] * cm)
    x_td = np.asarray(x_td)
    stride = np.diff(x_td)[x_td.size // 2:]
    return {"stride_cm": float(np.median(stride)), "peak_cm": float(np.median(peak)),
            "apex_cm": float(np.median(apex)), "l0_cm": cm,
            "speed_cm_s": float(r.summary()["average_speed_cm_s"])}


def required_rises(ter, cm: float, stride_cm: float, distance_cm: float,
                   offset_cm: float) -> np.ndarray:
    """Per stride of the ground covered: highest ground over (x_k, x_k+1] minus the ground
    at x_k [cm], the footholds one stride apart from offset_cm on."""
    from monopod.control.tuned import highest_in

    xs, zs, tan = ter.arrays()
    xs, zs = np.asarray(xs, float), np.asarray(zs, float)
    x = np.arange(offset_cm, distance_cm, stride_cm) / cm
    out = np.empty(max(x.size - 1, 0))
    for k in range(out.size):
        out[k] = (highest_in(x[k], x[k + 1], xs, zs, tan) - ter.height(x[k])) * cm
    return out


def main(argv: list[str] | None = None) -> int:
    from monopod.terrain_spec import TerrainSpec

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=_seeds, default=_seeds("5000..5019"))
    ap.add_argument("--sigma-cm", type=lambda s: [float(v) for v in s.split(",")],
                    default=[1.0, 2.0, 2.32, 3.0, 4.06])
    ap.add_argument("--duration", type=float, default=150.0, help="run length [s]")
    ap.add_argument("--flat-duration", type=float, default=20.0,
                    help="the flat-ground run the gait's figures come from [s]")
    ap.add_argument("--phases", type=int, default=16,
                    help="offsets of the first foothold within one stride, averaged")
    a = ap.parse_args(argv)
    gaits = {n: flat_gait(n, a.flat_duration) for n in SCENARIO_SPEEDS_CM_S}
    print("Gait (paper's law, flat ground, medians of the steady flights):\n")
    print("| scenario | speed of the flat run | stride | blind swing: foot peak above the "
          "ground left | hip apex above it | kinematic maximum (apex - 0.5 l0) |")
    print("|---|---|---|---|---|---|")
    for n, g in gaits.items():
        kin = g["apex_cm"] - SHORTEST_LEG_L0 * g["l0_cm"]
        g["kin_cm"] = kin
        print(f"| {n} | {g['speed_cm_s']:.2f} cm/s | {g['stride_cm']:.2f} cm | "
              f"{g['peak_cm']:.2f} cm | {g['apex_cm']:.2f} cm | {kin:.2f} cm |")
    print(f"\nRequired clearance per stride, steps join, seeds {a.seeds[0]}..{a.seeds[-1]} "
          f"({len(a.seeds)}), {a.duration:g} s at the scenario's desired speed (4: 3.2, 5: 14.5 "
          f"cm/s), {a.phases} foothold "
          "phases averaged:\n")
    print("| scenario | sigma | strides per run | strides crossing a riser up | rise median / "
          "99 % / max (risers up) | strides over the blind peak, per run | seeds with one | "
          "strides over the kinematic maximum, per run | seeds with one |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n, v in SCENARIO_SPEEDS_CM_S.items():
        g = gaits[n]
        dist = v * a.duration
        for sig in a.sigma_cm:
            per_run, up_n, over_b, over_k, any_b, any_k = [], [], [], [], [], []
            ups = []
            for seed in a.seeds:
                ter = TerrainSpec("rough", sigma_cm=sig, seed=seed, join="steps").build()
                for j in range(a.phases):
                    r = required_rises(ter, g["l0_cm"], g["stride_cm"], dist,
                                       g["stride_cm"] * j / a.phases)
                    per_run.append(r.size)
                    up = r[r > 1e-9]
                    ups.append(up)
                    up_n.append(up.size)
                    nb, nk = int(np.sum(r > g["peak_cm"])), int(np.sum(r > g["kin_cm"]))
                    over_b.append(nb)
                    over_k.append(nk)
                    any_b.append(nb > 0)
                    any_k.append(nk > 0)
            u = np.concatenate(ups)
            q = (f"{np.median(u):.2f} / {np.quantile(u, 0.99):.2f} / {u.max():.2f} cm"
                 if u.size else "-")
            print(f"| {n} | {sig:g} cm | {np.mean(per_run):.0f} | {np.mean(up_n):.0f} | {q} | "
                  f"{np.mean(over_b):.2f} | {100 * np.mean(any_b):.0f} % | "
                  f"{np.mean(over_k):.3f} | {100 * np.mean(any_k):.0f} % |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
