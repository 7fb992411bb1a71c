"""Gait optimizer benchmark (issue 3): cold and warm solve times, convergence over the
library speeds, and the energy per stride / COT of every shipped library gait.

    PYTHONPATH=src python benchmarks/bench_gait.py [--repeat 3]

Cold start: the NLP is built (CasADi graph, derivatives, IPOPT setup) and solved from the
kinematic template, at 14.5 cm/s. Warm start: the cached NLP solved from the 12 cm/s
library gait. Targets: < 10 s cold, < 2 s warm.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

from monopod import RobotParams
from monopod.gaits import GaitOptimizationError, GaitOptions, optimize_gait
from monopod.gaits import optimize as gopt
from monopod.gaits.library import LIBRARY_SPEEDS_CM_S, list_library, load_library_gait

PAPER_ENERGY_J = 3.16  # paper, optimal gait at about 14.5 cm/s


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    p = RobotParams.reference()
    sf = p.units.factor("speed_cm")
    opt = GaitOptions()  # the library's mesh (30 + 30 Hermite-Simpson intervals)
    v = 14.5 / sf
    optimize_gait(p, v, options=GaitOptions(n_flight=4, n_stance=4))  # imports, numba JIT

    cold, build, its = [], [], []
    for _ in range(args.repeat):
        gopt._CACHE.clear()
        t0 = time.perf_counter()
        g = optimize_gait(p, v, options=opt)
        cold.append(time.perf_counter() - t0)
        build.append(g.info["build_time_s"])
        its.append(g.info["iterations"])
    warm, wits = [], []
    seed = load_library_gait(12.0)
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        g = optimize_gait(p, v, options=opt, initial=seed)
        warm.append(time.perf_counter() - t0)
        wits.append(g.info["iterations"])
    print(f"mesh: {opt.n_flight} flight + {opt.n_stance} stance intervals, "
          f"{gopt._CACHE[next(iter(gopt._CACHE))].nx} NLP variables")
    print(f"cold start (build + solve) at 14.5 cm/s: median {statistics.median(cold):.2f} s "
          f"(build {statistics.median(build):.2f} s, {its[0]} iterations)  target < 10 s")
    print(f"warm start from 12 cm/s gait:           median {statistics.median(warm):.2f} s "
          f"({wits[0]} iterations)  target < 2 s")

    # convergence: every library speed from a cold start, and by continuation
    ok_cold = ok_cont = 0
    prev = None
    for s in LIBRARY_SPEEDS_CM_S:
        try:
            optimize_gait(p, s / sf, options=opt)
            ok_cold += 1
        except GaitOptimizationError:
            pass
        try:
            prev = optimize_gait(p, s / sf, options=opt, initial=prev)
            ok_cont += 1
        except GaitOptimizationError:
            prev = None
    n = len(LIBRARY_SPEEDS_CM_S)
    print(f"convergence over the {n} library speeds: cold start {ok_cold}/{n}, "
          f"continuation from hopping in place {ok_cont}/{n}")

    print("\nlibrary gaits (reference robot):")
    print(f"{'speed cm/s':>10} {'period s':>9} {'flight s':>9} {'stance s':>9} "
          f"{'W+ J/stride':>12} {'COT':>7} {'impact J':>9} {'damper J':>9}")
    e_J = p.units.factor("energy")
    for e in list_library():
        g = load_library_gait(e["speed_cm_s"])
        cot = f"{g.cot:7.3f}" if g.speed > 0 else "      -"
        print(f"{e['speed_cm_s']:10.1f} {e['period_s']:9.4f} {e['flight_s']:9.4f} "
              f"{e['stance_s']:9.4f} {g.work_positive_J:12.4f} {cot} "
              f"{g.cost['impact_loss'] * e_J:9.4f} {g.cost['damper_dissipation'] * e_J:9.4f}")
    g = load_library_gait(14.5)
    print(f"\n14.5 cm/s: optimal W+ {g.work_positive_J:.3f} J per stride vs the paper's "
          f"{PAPER_ENERGY_J} J (ratio {PAPER_ENERGY_J / g.work_positive_J:.1f})")

    # why ours differs: the optimum is the smallest hop the clearance allows, and the SEA
    # dampers take most of the work; show both dependencies at 14.5 cm/s
    print("sensitivity at 14.5 cm/s (energy-optimal W+ per stride):")
    seed = load_library_gait(14.5)
    for c in (0.04, 0.1, 0.2, 0.35, 0.5):
        try:
            gc = optimize_gait(p, v, options=replace(opt, clearance=c), initial=seed)
            print(f"  foot clearance {c:4.2f} l0 ({c * 29:4.1f} cm): {gc.work_positive_J:.3f} J, "
                  f"flight {gc.durations['flight'] * p.units.time_s:.3f} s")
        except GaitOptimizationError as e:
            print(f"  foot clearance {c:4.2f} l0: did not converge ({e})")
    for lo in (0.6, 0.8, 0.9):
        gl = optimize_gait(p, v, options=replace(opt, leg_range=(lo, opt.leg_range[1])),
                           initial=seed)
        print(f"  leg length >= {lo:.1f} l0: {gl.work_positive_J:.4f} J")
    for zeta in (0.0, 0.1, 0.2, 0.4):
        pz = p.replace(damping_ratio_hip=zeta, damping_ratio_leg=zeta)
        try:
            gz = optimize_gait(pz, v, options=opt)
            print(f"  damping ratio {zeta:.1f}: {gz.work_positive_J:.3f} J")
        except GaitOptimizationError as e:
            print(f"  damping ratio {zeta:.1f}: did not converge ({e})")


if __name__ == "__main__":
    main()
