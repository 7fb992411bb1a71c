"""Benchmark: 150 s (physical) of Raibert hopping, monopod's hybrid simulator vs MuJoCo.

    cd /work/main && PYTHONPATH=src /work/venv/bin/python benchmarks/bench_simulator.py

Rows (after a warm-up that compiles everything; --repeat windows in which every row runs once,
in turn, each row's best window reported beside the 1-min load of each window):
- monopod, rtol 1e-9 / atol 1e-10 (default): adaptive Dormand-Prince, exact event location,
  plastic impacts, hard point-foot contact, controller compiled into the loop at 1 kHz;
- monopod, rtol 1e-6 / atol 1e-7 (looser): the accuracy/speed trade-off;
- MuJoCo closed loop: the same model (benchmarks/mujoco_monopod.py), mj_step at 0.5 ms, the
  identical control law (monopod.control.raibert.raibert_step, numba) called from Python
  every 1 ms (ZOH over two steps), one row (t, qpos, qvel, ctrl, phase) logged per tick;
- MuJoCo stepping only: the recorded 1 kHz torque sequence replayed open loop by
  mujoco.rollout (loop in C, full state stored at every 0.5 ms step); MuJoCo is
  deterministic, so it retraces the closed-loop run. This is MuJoCo's physics cost alone, the
  strict reference for the ratio;
- the paper controller (issue 19's second figure): scenario 5's 150 s main job (rough ground
  sigma 0.5 cm, seed 0, mu 1) at rtol 1e-9, printed against its 0.7 s target
  (`--no-paper` leaves it out; benchmarks/bench_controller.py has its other rows).

RTF (real-time factor) = simulated physical time / wall time. Runs that fall are still timed;
their RTF is per simulated second. Touch-downs in MuJoCo are contact onsets after at least
--debounce-ms of flight (soft contact lets the foot leave the ground for a few ms after an
impact; those re-contacts are counted separately). `--profile` (default on) adds the
integrator's work counts and per-kernel costs of monopod's simulator.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import mujoco  # noqa: E402
import mujoco_monopod as mjm  # noqa: E402
import numba  # noqa: E402

from monopod import RobotParams, terrain  # noqa: E402
from monopod.control import raibert_hopper  # noqa: E402
from monopod.simulator import State, simulate  # noqa: E402

DURATION_S = 150.0
CONTROL_HZ = 1000.0
MJ_DT_S = 0.5e-3


def load() -> str:
    a, b, c = os.getloadavg()
    return f"{a:.2f} {b:.2f} {c:.2f}"


def best_of(fn, n):
    """(best wall time, result of the last call, load averages seen)."""
    best = np.inf
    out = None
    loads = []
    for _ in range(n):
        loads.append(os.getloadavg()[0])
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out, loads


def interleaved(fns, n):
    """Each of fns timed n times, taking turns (window r runs every fn once, in order), so a
    change of the machine's load falls on every row alike: per fn (best wall time, result of
    its last call, load averages seen)."""
    best = [np.inf] * len(fns)
    outs = [None] * len(fns)
    loads = [[] for _ in fns]
    for _ in range(n):
        for i, fn in enumerate(fns):
            loads[i].append(os.getloadavg()[0])
            t0 = time.perf_counter()
            outs[i] = fn()
            best[i] = min(best[i], time.perf_counter() - t0)
    return list(zip(best, outs, loads, strict=True))


def source_id() -> str:
    """The tree of the monopod this run imported (PYTHONPATH decides), its HEAD and core."""
    import monopod

    root = Path(monopod.__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root,
                              capture_output=True, text=True, check=True).stdout.strip()
    except Exception:  # noqa: BLE001
        head = "?"
    core = root / "src" / "monopod" / "simulator" / "core.py"
    h = hashlib.sha256(core.read_bytes()).hexdigest()[:10] if core.exists() else "?"
    return f"{root}: git HEAD {head}, simulator/core.py sha256 {h} (working tree)"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


# -------------------------------------------------------------------------------------------
# monopod
# -------------------------------------------------------------------------------------------
def run_ours(params, controller_kw, state, rtol, atol, duration_s=DURATION_S):
    return simulate(params, terrain.Flat(), raibert_hopper(**controller_kw),
                    duration_s=duration_s, initial_state=state, rtol=rtol, atol=atol)


def ours_stats(r, params):
    s = r.summary()
    return {
        "sim_s": r.end_time * params.units.time_s,
        "touchdowns": s["touchdowns"],
        "speed_cm_s": s["average_speed_cm_s"],
        "mb": r.nbytes / 1e6,
        "fell": r.failed,
        "why": r.failure_reason,
        "ticks": r.log.shape[0],
        "stance_ticks": int(np.sum(r.phase == 1)),
        "integrator": r.meta["integrator"],
    }


# -------------------------------------------------------------------------------------------
# MuJoCo
# -------------------------------------------------------------------------------------------
def mujoco_setup(params):
    m = mjm.model(params, MJ_DT_S)
    d = mujoco.MjData(m)
    return m, d


def run_mujoco(m, d, params, controller_kw, state, n_ticks):
    c = raibert_hopper(**controller_kw)
    sub = int(round(1.0 / CONTROL_HZ / MJ_DT_S))
    dtc = 1.0 / CONTROL_HZ / params.units.time_s
    return mjm.run_closed_loop(m, d, np.array(state.q, float), np.array(state.qd, float),
                               c.step, c.params, c.state.copy(), n_ticks, sub, dtc)


def mujoco_stats(log, fell, params, debounce_ticks, final_x):
    ph = log[:, mjm.NCOL - 1].astype(np.int64)
    onsets = np.flatnonzero((ph[1:] == 1) & (ph[:-1] == 0)) + 1
    if ph[0] == 1:
        onsets = np.r_[0, onsets]
    real = 0
    for k in onsets:
        # length of the flight before this onset
        j = k - 1
        flight = 0
        while j >= 0 and ph[j] == 0 and flight < debounce_ticks:
            flight += 1
            j -= 1
        if flight >= debounce_ticks or j < 0:
            real += 1
    n = log.shape[0]
    sim_s = n / CONTROL_HZ
    u = params.units
    return {
        "sim_s": sim_s,
        "touchdowns": real,
        "recontacts": int(onsets.size - real),
        "speed_cm_s": (final_x - log[0, 1]) * u.factor("length_cm") / sim_s,
        "mb": log.nbytes / 1e6,
        "fell": fell >= 0,
    }


# -------------------------------------------------------------------------------------------
# Profile of monopod's simulator: work counts from an instrumented copy of core.py, and the
# cost of each compiled kernel
# -------------------------------------------------------------------------------------------
def kernel_costs(params):
    """Mean wall time [us] of one call of each compiled kernel (flight and stance states)."""
    import monopod.simulator.core as core
    from monopod.control.raibert import raibert_step
    from monopod.model.dynamics import project_to_contact_ws

    @numba.njit
    def t_rhs(z, cmd, contact, fst, p, n):
        ws = core.workspace()
        dz = np.empty(core.NZ)
        acc = 0.0
        for _ in range(n):
            core.rhs_flat(z, dz, contact, cmd, 0, fst, p, ws.flow)
            acc += dz[7]
        return acc

    @numba.njit
    def t_dopri(z, contact, model, run, h, n):
        ws = core.workspace()
        z1 = np.empty(core.NZ)
        acc = 0.0
        for _ in range(n):
            core.dopri_step(z, h, z1, contact, model, run, ws)
            acc += z1[0]
        return acc

    @numba.njit
    def t_proj(z, p, pc, n):
        ws = core.workspace()
        q = np.empty(5)
        qd = np.empty(5)
        acc = 0.0
        for _ in range(n):
            for i in range(5):
                q[i] = z[i]
                qd[i] = z[5 + i]
            project_to_contact_ws(q, qd, p, pc, ws.flow.dyn)
            acc += q[0]
        return acc

    @numba.njit
    def t_events(z, contact, model, run, n):
        ws = core.workspace()
        g = np.empty(core.NEV)
        acc = 0.0
        for _ in range(n):
            core.event_values(z, g, contact, model, run, ws)
            acc += g[0]
        return acc

    @numba.njit
    def t_log(z, contact, model, run, n):
        ws = core.workspace()
        row = np.empty(core.NCOL)
        acc = 0.0
        for k in range(n):
            core.log_row(z, contact, k * 1e-3, model, run, row, ws)
            acc += row[3]
        return acc

    @numba.njit
    def t_ctrl(z, prm, n):
        cmd = np.zeros(4)
        st = np.zeros(1)
        acc = 0.0
        for k in range(n):
            raibert_step(k * 1e-3, z[0:5], z[5:10], z[10:12], k & 1, prm, st, cmd)
            acc += cmd[0]
        return acc

    p = params.array()
    # a stance state: foot at the origin, leg 0.9 long, slight angles; consistent velocities
    from monopod.model import _generated as gen
    from monopod.model.dynamics import project_to_contact

    z = np.zeros(core.NZ)
    z[:5] = [0.0, 0.9, 0.02, 0.05, 0.9]
    f = np.empty(2)
    gen.foot(z[:5], p, f)
    z[0] -= f[0]
    z[1] -= f[1]
    z[5:10] = [0.1, -0.3, 0.01, -0.1, -0.3]
    pc = np.zeros(2)
    project_to_contact(z[:5], z[5:10], p, pc)
    cmd = np.array([0.05, 1.2, 0.0, 0.0])
    h = 1e-3 / params.units.time_s / 3
    prm = raibert_hopper().params
    opts = np.zeros(core.N_OPTS)
    opts[core.O_MU] = 1.0  # force level (O_ACT 0)
    model = core.Model(p, opts, core.Ground(*terrain.Flat().arrays()))
    ist = np.zeros(core.N_IST, dtype=np.int64)
    fst = np.zeros(core.N_FST)
    run = core.Run(ist, fst, cmd, core.EventLog(np.zeros(1), np.zeros(1, dtype=np.int64),
                                                np.zeros((1, core.NZ)),
                                                np.zeros((1, core.N_EV_INFO))))
    core.place_stance(z, model, ist, fst)
    n = 200_000
    out = {}
    for name, fn in [
        ("rhs flight", lambda k: t_rhs(z, cmd, 0, fst, p, k)),
        ("rhs stick", lambda k: t_rhs(z, cmd, 1, fst, p, k)),
        ("dopri_step flight (7 rhs)", lambda k: t_dopri(z, 0, model, run, h, k)),
        ("dopri_step stick (7 rhs + projection)", lambda k: t_dopri(z, 1, model, run, h, k)),
        ("project_to_contact", lambda k: t_proj(z, p, pc, k)),
        ("event_values flight", lambda k: t_events(z, 0, model, run, k)),
        ("event_values stick (contact-force solve)", lambda k: t_events(z, 1, model, run, k)),
        ("log_row flight", lambda k: t_log(z, 0, model, run, k)),
        ("raibert_step (controller)", lambda k: t_ctrl(z, prm, k)),
    ]:
        fn(10)
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            fn(n)
            best = min(best, time.perf_counter() - t0)
        out[name] = best / n * 1e6
    return out


# -------------------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed repetitions (best of)")
    ap.add_argument("--debounce-ms", type=float, default=10.0,
                    help="min flight before a MuJoCo contact onset counts as a touch-down")
    ap.add_argument("--no-profile", action="store_true", help="skip the simulator profile")
    ap.add_argument("--no-paper", action="store_true",
                    help="skip the paper controller's 150 s episode (scenario 5, rtol 1e-9)")
    ap.add_argument("--speed", type=float, default=0.1, help="Raibert target speed [sqrt(g l0)]")
    a = ap.parse_args(argv)

    params = RobotParams.reference()
    u = params.units
    state = State.apex(1.2, 0.05)
    ckw = {"speed": a.speed}  # raibert_hopper's default gains otherwise
    n_ticks = int(round(DURATION_S * CONTROL_HZ))
    debounce = max(1, int(round(a.debounce_ms * 1e-3 * CONTROL_HZ)))

    print("monopod simulator benchmark: 150 s (physical) of Raibert hopping on flat ground")
    print(f"machine: {os.cpu_count()} CPUs ({cpu_model()}), python {platform.python_version()}, "
          f"numpy {np.__version__}, numba {numba.__version__}, mujoco {mujoco.__version__}")
    print(f"source: {source_id()}")
    print(f"robot: reference (time unit {u.time_s:.4f} s); initial state apex 1.2 l0, "
          f"0.05 sqrt(g l0); controller raibert_hopper(speed={a.speed}) default gains, 1 kHz ZOH")
    e_acc, e_foot = mjm.check_flight_equivalence(params)
    print(f"MuJoCo model check (200 random flight states, contact off): max |qacc - q''| "
          f"{e_acc:.1e}, max foot position difference {e_foot:.1e} l0")
    print(f"MuJoCo contact: foot sphere r = {mjm.FOOT_R} l0 on a plane lowered by r, solref "
          f"(-{mjm.SOLREF_K:g}, -{mjm.SOLREF_B:g}) direct stiffness/damping, solimp "
          f"(0.99, 0.999, 0.001), condim 3, friction {mjm.MU:g}; step {MJ_DT_S * 1e3:g} ms")
    print(f"load average (1, 5, 15 min) at start: {load()}")

    # warm-up (JIT compilation) -----------------------------------------------------------
    t0 = time.perf_counter()
    run_ours(params, ckw, state, 1e-9, 1e-10, duration_s=1.0)
    t_compile = time.perf_counter() - t0
    m, d = mujoco_setup(params)
    run_mujoco(m, d, params, ckw, state, 500)
    print(f"warm-up (first call, includes numba compilation/cache load): {t_compile:.2f} s")

    # every row once per window, the windows taking turns (--repeat of them; best of each)
    sub = int(round(1.0 / CONTROL_HZ / MJ_DT_S))
    log, _, _ = run_mujoco(m, d, params, ckw, state, n_ticks)
    final_q = d.qpos.copy()
    ctrl_seq = log[:, 11:13].copy()  # the closed loop's torques, replayed by the bare stepping
    mjm.replay(m, d, log[0, 1:6], np.array(state.qd, float), ctrl_seq[:10], sub)  # warm-up
    fns = [
        lambda: run_ours(params, ckw, state, 1e-9, 1e-10),
        lambda: run_ours(params, ckw, state, 1e-6, 1e-7),
        lambda: run_mujoco(m, d, params, ckw, state, n_ticks),
        lambda: mjm.replay(m, d, np.array(state.q, float), np.array(state.qd, float),
                           ctrl_seq, sub),
    ]
    if not a.no_paper:
        from monopod.scenarios import run_scenario
        from monopod.terrain_spec import make_terrain

        main_job = make_terrain("rough", sigma_cm=0.5, seed=0)
        run_scenario(5, terrain=main_job, duration_s=1.0, friction=1.0)  # warm-up
        fns.append(lambda: run_scenario(5, terrain=main_job, duration_s=DURATION_S,
                                        friction=1.0, rtol=1e-9))
    timed = interleaved(fns, a.repeat)
    rows = []
    for label, (wall, r, loads) in zip(
            ["monopod rtol 1e-9 atol 1e-10 (default)", "monopod rtol 1e-6 atol 1e-7"],
            timed[:2], strict=True):
        rows.append((label, wall, ours_stats(r, params), loads))
    wall, (log, tds, fell), loads = timed[2]
    st = mujoco_stats(log, fell, params, debounce, final_q[0])
    rows.append(("MuJoCo 0.5 ms, closed loop (Python, 1 kHz)", wall, st, loads))
    wall_r, states, loads_r = timed[3]
    same = bool(np.array_equal(states[-1, 1:6], final_q))
    st_r = dict(st)
    st_r["mb"] = states.nbytes / 1e6
    rows.append(("MuJoCo 0.5 ms, stepping only (rollout, C)", wall_r, st_r, loads_r))

    # table -------------------------------------------------------------------------------------
    print()
    hdr = (f"{'config':46s} {'wall s':>8s} {'RTF':>7s} {'sim s':>7s} {'touch-downs':>11s} "
           f"{'speed cm/s':>10s} {'result MB':>9s}  load(1 min) per repeat")
    print(hdr)
    print("-" * len(hdr))
    for label, wall, s, loads in rows:
        per = s["sim_s"] / DURATION_S
        rtf = s["sim_s"] / wall
        td = f"{s['touchdowns']}" + (f" (+{s['recontacts']})" if "recontacts" in s else "")
        print(f"{label:46s} {wall:8.3f} {rtf:7.1f} {s['sim_s']:7.2f} {td:>11s} "
              f"{s['speed_cm_s']:10.1f} {s['mb']:9.2f}  " + " ".join(f"{x:.2f}" for x in loads))
        if s["fell"]:
            print(f"{'':46s} FELL at {s['sim_s']:.2f} s ({s.get('why', '')}); wall time "
                  f"extrapolated to 150 s: {wall / per:.3f} s")
    print()

    def norm_wall(i):
        _, wall, s, _ = rows[i]
        return wall * DURATION_S / s["sim_s"]  # per 150 s of simulated time

    w_def, w_loose, w_mjc, w_mjs = (norm_wall(i) for i in range(4))
    print("ratio ours/MuJoCo (wall per simulated second; issue 19's target: <= 0.6 at the "
          "default tolerance vs stepping only):")
    print(f"  default tol vs MuJoCo stepping only : {w_def / w_mjs:.2f}")
    print(f"  default tol vs MuJoCo closed loop   : {w_def / w_mjc:.2f}")
    print(f"  rtol 1e-6   vs MuJoCo stepping only : {w_loose / w_mjs:.2f}")
    print(f"  rtol 1e-6   vs MuJoCo closed loop   : {w_loose / w_mjc:.2f}")
    print(f"issue 19's hot loop: default tolerance / MuJoCo's bare stepping {w_def / w_mjs:.2f} "
          f"(target <= 0.6, moonshot 0.5)")
    if not a.no_paper:
        wall_p, run_p, loads_p = timed[4]
        sp = run_p.summary
        per150 = wall_p * DURATION_S / max(sp["duration_s"], 1e-9)
        out = (f"fell {sp['failure']}" if sp["fell"] else
               f"{sp['strides']} strides, {sp['steady_speed_cm_s']:.3f} cm/s, "
               f"{sp['steady_energy_per_stride_J']:.4f} J/stride")
        print(f"issue 19's paper controller: scenario 5, 150 s on rough ground sigma 0.5 cm "
              f"(seed 0, mu 1), rtol 1e-9: {per150:.3f} s per episode = {per150 / 0.7:.2f} x "
              f"the 0.7 s target ({out}; load per window "
              + " ".join(f"{x:.2f}" for x in loads_p) + ")")
    res_mb = rows[0][2]["mb"]
    from monopod.simulator.core import NCOL as core_ncol
    print(f"memory: monopod 150 s result at 1 kHz = {res_mb:.1f} MB "
          f"({'<' if res_mb < 100 else '>='} 100 MB target); log {n_ticks} x {core_ncol} float64")
    print(f"MuJoCo replay retraces the closed loop bit for bit: {same}; touch-downs in "
          f"parentheses are soft-contact re-contacts after < {a.debounce_ms:g} ms of flight")
    fell = [label for label, _, st_, _ in rows if st_["fell"]]
    print("hopping check: " + ("every run hops for the full 150 s without a fall" if not fell
                               else "FELL: " + "; ".join(fell)))
    print(f"load average at end of timings: {load()}")

    if not a.no_profile:
        print()
        print("profile of monopod's simulator")
        costs = kernel_costs(params)
        print("  kernel cost, us per call (tight loop, warm cache):")
        for k, v in costs.items():
            print(f"    {k:44s} {v:6.3f}")
        print("  work per 150 s run (the simulator's own integrator statistics):")
        for label, wall, st_, _ in rows[:2]:
            t = st_["ticks"]
            i = st_["integrator"]
            print(f"    {label}: {t} ticks ({st_['stance_ticks']} in stance), "
                  f"{wall / t * 1e6:.2f} us/tick; per tick: {i['steps'] / t:.2f} steps "
                  f"({i['rejected_steps'] / t:.3f} rejected), "
                  f"{i['derivative_evaluations'] / t:.2f} derivative evaluations, "
                  f"{i['root_finding_iterations'] / t:.3f} root-finding iterations")
        mjt = w_mjs / (n_ticks * sub) * 1e6
        print(f"  MuJoCo: {mjt:.2f} us per mj_step (stepping only), "
              f"{w_mjc / n_ticks * 1e6:.2f} us per 1 ms tick closed loop")
    return 0


if __name__ == "__main__":
    sys.exit(main())
