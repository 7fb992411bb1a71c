"""Where an unfinished rough grid (`monopod reproduce --part rough-grid`) stands, from the
rows its study folders have recorded so far (parts and runs.parquet), without running.

    python tools/grid_progress.py STUDY [STUDY ...] [--seeds 20] [--need 18]

Per scenario, controller, join and friction: every sigma evaluated so far on the
evaluation seeds (5000 and up) with its survivors (the reproduction's rule: no fall and at
least half the desired speed) and the mean share of landings outside the friction cone,
and the largest sigma with all `--seeds` runs recorded of which at least `--need` survive.
A cell whose bisection has not finished is marked so: its figure is a lower bound of what
the finished bisection reports, as long as the cell's smaller sigmas survive too."""

from __future__ import annotations

import argparse
import math
from collections import defaultdict

import numpy as np

from monopod.experiments.searches import survived
from monopod.experiments.store import Store


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("studies", nargs="+")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--need", type=int, default=18)
    ap.add_argument("--seed0", type=int, default=5000)
    a = ap.parse_args(argv)
    cells: dict[tuple, dict[float, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for d in a.studies:
        for r in Store(d).rows().to_pylist():
            if r["seed"] < a.seed0 or not r["sigma_cm"]:
                continue
            key = (r["scenario"], r.get("controller") or "paper", r.get("join") or "linear",
                   r["friction_mu"])
            cells[key][r["sigma_cm"]].append(r)
    print("| scenario | controller | join | mu | sigma tried [cm]: survived of runs, "
          "landings outside the cone | largest sigma with >= "
          f"{a.need} of {a.seeds} |")
    print("|---|---|---|---|---|---|")
    for key in sorted(cells, key=lambda k: (k[0], k[1], k[2], k[3])):
        sc, ctl, join, mu = key
        parts, best = [], None
        for x in sorted(cells[key]):
            rows = cells[key][x]
            ok = sum(survived(r, 0.5) for r in rows)
            pct = [r["landings_outside_cone_pct"] for r in rows
                   if r["landings_outside_cone_pct"] is not None]
            parts.append(f"{x:g}: {ok}/{len(rows)}" + (f", {np.mean(pct):.0f} %" if pct
                                                         else ""))
            if len(rows) >= a.seeds and ok >= a.need:
                best = x if best is None else max(best, x)
        mu_t = "pinned" if not math.isfinite(mu) else f"{mu:g}"
        best_t = "-" if best is None else f"{best:g} cm"
        print(f"| {sc} | {ctl} | {join} | {mu_t} | {'; '.join(parts)} | {best_t} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
