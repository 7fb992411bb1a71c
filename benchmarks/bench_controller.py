"""Benchmark: one 150 s episode of scenario 5 (the paper's full controller) in monopod, beside
MuJoCo stepping the equivalent model under a Python controller doing the same per-tick work.

    PYTHONPATH=src python benchmarks/bench_controller.py [--repeat 3]

Rows (best of --repeat after a warm-up that compiles everything):
- monopod, scenario 5 at 14.5 cm/s on rough ground of sigma 0.5 cm (seed 0: the README's
  main job, which hops the whole 150 s) at the simulator's default tolerance (rtol 1e-9)
  and at rtol 1e-7 (with the two runs' speed and energy side by side), on the paper's
  scenario-5 roughness (sigma 2.32 cm, where it falls: its wall time is scaled to 150 s)
  and on flat ground: the compiled law inside the compiled simulation loop at 1 kHz, on
  the Coulomb contact at mu = 1;
- the law alone: its compiled kernel re-run over the episode's 150 000 logged ticks
  (`paper.replay_decisions`), and one regulator tick called from Python;
- MuJoCo (benchmarks/mujoco_monopod.py, mj_step at 0.5 ms, flat plane: the model has no
  rough ground; a height field would only add collision cost) closed loop at 1 kHz under a
  Python controller: each tick the compiled law gives the desired accelerations, and in
  stance numpy computes the projected inverse dynamics from MuJoCo's own terms (mj_fullM,
  qfrc_bias, mj_jacBody, mj_jacDot; np.linalg.qr of Jc^T in full, np.linalg.lstsq of the
  3x2 fit), whose torque is applied; flight uses the law's feedback torque.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import mujoco  # noqa: E402
import mujoco_monopod as mjm  # noqa: E402

from monopod.control import regulator as rg  # noqa: E402
from monopod.control.paper import S_QACC, ST, paper_step, replay_decisions  # noqa: E402
from monopod.scenarios import (  # noqa: E402
    build_controller,
    initial_state,
    load_scenario_gait,
    run_scenario,
    scenario,
)
from monopod.terrain_spec import make_terrain  # noqa: E402

DURATION_S = 150.0
MJ_DT_S = 0.5e-3


def best_of(fn, n):
    best, out = np.inf, None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def mujoco_episode(m, d, ctl, state, n_ticks, dt_ctrl, substeps):
    """The Python closed loop (module docstring); returns (ticks run, fell tick or -1)."""
    mujoco.mj_resetData(m, d)
    d.qpos[:] = state.q
    d.qvel[:] = state.qd
    mujoco.mj_forward(m, d)
    st = ctl.state.copy()
    prm = ctl.params
    cmd = np.zeros(4)
    u = np.zeros(2)
    M = np.zeros((m.nv, m.nv))
    jacp = np.zeros((3, m.nv))
    jdp = np.zeros((3, m.nv))
    S = np.zeros((2, 5))
    S[0, 3] = S[1, 4] = 1.0
    shank = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "shank")
    qacc = st[S_QACC:S_QACC + 5]
    for k in range(n_ticks):
        phase = 1 if d.ncon > 0 else 0
        paper_step(k * dt_ctrl, d.qpos, d.qvel, u, phase, prm, st, cmd)
        if phase:
            mujoco.mj_fullM(m, d, M)
            mujoco.mj_jacBody(m, d, jacp, None, shank)
            mujoco.mj_jacDot(m, d, jdp, None, d.xpos[shank], shank)
            Jc = jacp[[0, 2]]
            Q, _ = np.linalg.qr(Jc.T, mode="complete")
            Qu = Q[:, 2:].T
            tau = np.linalg.lstsq(Qu @ S.T, Qu @ (M @ qacc + d.qfrc_bias), rcond=None)[0]
            d.ctrl[:] = tau
        else:
            d.ctrl[:] = cmd[:2]
        mujoco.mj_step(m, d, substeps)
        q = d.qpos
        if q[1] < 0.5 or abs(q[2]) > 0.5 * np.pi or not 0.5 <= q[4] <= 1.5:
            return k + 1, k
    return n_ticks, -1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    print("monopod controller benchmark: one 150 s episode of Table I's scenario 5 (14.5 cm/s)")
    print(f"machine: {os.cpu_count()} CPUs; load average at start {os.getloadavg()[0]:.2f}")

    # warm-up: compile / load the caches
    run_scenario(5, duration_s=1.0, friction=1.0)
    main_job = make_terrain("rough", sigma_cm=0.5, seed=0)
    rows = []
    for label, ter, rtol in (
            ("monopod scenario 5, rough sigma 0.5 cm", main_job, 1e-9),
            ("monopod scenario 5, rough sigma 0.5 cm, rtol 1e-7", main_job, 1e-7),
            ("monopod scenario 5, rough sigma 2.32 cm", make_terrain("rough", sigma_cm=2.32,
                                                                     seed=0), 1e-9),
            ("monopod scenario 5, flat", make_terrain("flat"), 1e-9)):
        wall, run = best_of(lambda ter=ter, rtol=rtol: run_scenario(
            5, terrain=ter, duration_s=DURATION_S, friction=1.0, rtol=rtol), a.repeat)
        s = run.summary
        rows.append((label, wall, s["duration_s"], "fell " + s["failure"] if s["fell"] else
                     f"{s['strides']} strides, {s['steady_speed_cm_s']:.3f} cm/s, "
                     f"{s['steady_energy_per_stride_J']:.4f} J/stride"))
        last = run
    n = last.result.t.size
    wall, _ = best_of(lambda: replay_decisions(last.controller, last.result), a.repeat)
    print(f"the compiled law alone over {n} ticks: {wall:.3f} s ({wall / n * 1e6:.2f} us/tick)")
    reg = rg.regulator_params(0.086, e_scale=0.00086, ce_scale=0.00086, du_scale=5e-5)
    rs = rg.regulator_state()
    rg.tick(reg, rs, 0.08)
    k = 20000
    t0 = time.perf_counter()
    for i in range(k):
        rg.tick(reg, rs, 0.08 + 1e-4 * (i % 5))
    per = (time.perf_counter() - t0) / k
    per_stride = rows[3][1] / max(last.summary["strides"], 1)
    print(f"one regulator tick (from Python, call overhead included): {per * 1e6:.2f} us, "
          f"{per / per_stride:.1e} of a stride's simulation ({per_stride * 1e3:.2f} ms)")

    # MuJoCo ----------------------------------------------------------------------------------
    sc = scenario(5)
    gait = load_scenario_gait(sc)
    p = gait.robot_params
    ctl = build_controller(sc, gait, duration=DURATION_S / p.units.time_s)
    m = mjm.model(p, MJ_DT_S)
    d = mujoco.MjData(m)
    state = initial_state(gait, make_terrain("flat"))
    n_ticks = int(round(DURATION_S * 1000))
    dtc = 1e-3 / p.units.time_s
    mujoco_episode(m, d, ctl, state, 200, dtc, 2)
    wall, (ticks, fell) = best_of(lambda: mujoco_episode(m, d, ctl, state, n_ticks, dtc, 2),
                                  a.repeat)
    rows.append(("MuJoCo + Python projected inverse dynamics, flat", wall, ticks * 1e-3,
                 "fell" if fell >= 0 else "no fall"))
    print(f"\n{'run':<52} {'wall s':>7} {'sim s':>7}  {'per 150 s':>9}  outcome")
    for label, w, sim, out in rows:
        print(f"{label:<52} {w:7.2f} {sim:7.1f}  {w * DURATION_S / max(sim, 1e-9):9.2f}  {out}")
    ours = rows[0][1] * DURATION_S / max(rows[0][2], 1e-9)
    loose = rows[1][1] * DURATION_S / max(rows[1][2], 1e-9)
    mj = rows[4][1] * DURATION_S / max(rows[4][2], 1e-9)
    print(f"\nratio monopod (rough sigma 0.5 cm) / MuJoCo (flat) per 150 s: {ours / mj:.2f} "
          f"(rtol 1e-7: {loose / mj:.2f}); target: monopod under 1.0 s per episode on one "
          f"core (measured {ours:.2f} s at rtol 1e-9, {loose:.2f} s at rtol 1e-7)")
    print(f"(controller state size {ST.size} floats)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
