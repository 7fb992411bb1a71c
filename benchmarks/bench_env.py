"""Benchmark: environment steps per second of `monopod/Hopper-v0` beside Gymnasium's MuJoCo
Hopper-v5, single and vectorized, on this machine, in one run.

    PYTHONPATH=src python benchmarks/bench_env.py [--seconds 2] [--repeat 3] [--num-envs 16]

Rows (each the best of --repeat timed windows of about --seconds, after a warm-up that
compiles everything; steps/s counts environment steps, summed over the sub-environments of a
vector env):
- monopod random: `gymnasium.make("monopod/Hopper-v0")` (its defaults: frame skip 10 = 10 ms
  of simulated time per step, force-level action, rtol 1e-6), uniform random actions, reset
  at every end (a random policy falls within ~0.1 s, so resets are part of the cost, as for
  Hopper-v5);
- monopod hopping: the same environment replaying the actions the paper's controller
  (scenario 5, `monopod.envs.policies.paper_policy`) chose at frame skip 10 on flat ground:
  the environment is deterministic, so the replay hops the same 20 s episode (stance and
  flight, every touch-down located); the policy's own time is not counted;
- Hopper-v5 random: `gymnasium.make("Hopper-v5")` (its defaults: frame skip 4, 8 ms per
  step), uniform random actions, reset at every end;
- vectorized: `gymnasium.make_vec("monopod/Hopper-v0", num_envs=N)` (one compiled call
  steps all N robots) with random actions (next-step autoreset) and with N copies of the
  hopping replay; Hopper-v5 through `make_vec(..., vectorization_mode="sync")`
  (Gymnasium's SyncVectorEnv; MuJoCo's environments have no batched entry point);
- the random rows again at rtol 1e-9, the simulator's default (the environment's is 1e-6:
  events are located exactly at any tolerance; see docs/results.md, "What the tolerance buys"; an
  open-loop replay of the hopping actions at another tolerance parts from the recorded
  episode, as the gait is open-loop unstable).
The rows take turns window after window (the machine is shared; its load is printed). The
ratios printed are monopod / Hopper-v5 in steps per second (target >= 1 per environment,
more when vectorized); "sim s/s" is simulated seconds per wall second.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import monopod.envs  # noqa: F401 - registers monopod/Hopper-v0
from monopod.envs import ENV_ID
from monopod.envs.policies import paper_policy, raibert_policy


def single_random(env_id: str, **kw):
    env = gym.make(env_id, **kw)
    env.action_space.seed(0)
    env.reset(seed=0)
    acts = [env.action_space.sample() for _ in range(4096)]

    def run(seconds):
        env.reset(seed=0)
        n = 0
        t0 = time.perf_counter()
        while True:
            for a in acts:
                _, _, te, tr, _ = env.step(a)
                n += 1
                if te or tr:
                    env.reset()
            wall = time.perf_counter() - t0
            if wall >= seconds:
                return n, wall

    return run


def policy_episode(make_policy, frame_skip: int):
    """One 20 s flat-ground episode (reset seed 0) of a ready policy: (actions, last info)."""
    env = gym.make(ENV_ID, frame_skip=frame_skip)
    pol = make_policy(env)
    obs, _ = env.reset(seed=0)
    acts = []
    while True:
        a = pol(obs)
        acts.append(a)
        obs, _, te, tr, info = env.step(a)
        if te or tr:
            return acts, info


def describe(name: str, info: dict) -> str:
    e = info["episode"]
    j = e["energy_per_stride_J"]
    out = (f"{name}: {e['duration_s']:.2f} s, {e['strides']} strides, "
           f"{e['average_speed_cm_s']:.1f} cm/s, "
           f"{'-' if j is None else f'{j:.3f}'} J/stride")
    return out + (f", fell: {e['failure']}" if e["fell"] else "")


def single_replay(acts, **kw):
    env = gym.make(ENV_ID, **kw)

    def run(seconds):
        n = 0
        t0 = time.perf_counter()
        while True:
            env.reset(seed=0)
            for a in acts:
                _, _, te, tr, _ = env.step(a)
                n += 1
            assert tr and not te  # the replay hops the whole episode
            wall = time.perf_counter() - t0
            if wall >= seconds:
                return n, wall

    return run


def vector_random(env_id: str, num_envs: int, **kw):
    envs = gym.make_vec(env_id, num_envs=num_envs, **kw)
    envs.action_space.seed(0)
    envs.reset(seed=0)
    acts = [envs.action_space.sample() for _ in range(512)]

    def run(seconds):
        envs.reset(seed=0)
        n = 0
        t0 = time.perf_counter()
        while True:
            for a in acts:
                envs.step(a)
                n += num_envs
            wall = time.perf_counter() - t0
            if wall >= seconds:
                return n, wall

    return run


def vector_replay(acts, num_envs: int, **kw):
    envs = gym.make_vec(ENV_ID, num_envs=num_envs, **kw)
    batch = [np.tile(a, (num_envs, 1)) for a in acts]

    def run(seconds):
        n = 0
        t0 = time.perf_counter()
        while True:
            envs.reset(seed=[0] * num_envs)
            for a in batch:
                _, _, te, tr, _ = envs.step(a)
                n += num_envs
            assert tr.all() and not te.any()
            wall = time.perf_counter() - t0
            if wall >= seconds:
                return n, wall

    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="length of a timed window")
    ap.add_argument("--repeat", type=int, default=3, help="timed windows per row (best of)")
    ap.add_argument("--num-envs", type=int, default=16, help="sub-environments of a vector env")
    a = ap.parse_args()
    import mujoco
    import numba

    n = a.num_envs
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}, gymnasium {gym.__version__}, mujoco "
          f"{mujoco.__version__}, numba {numba.__version__}")
    print(f"load averages at start: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print("ready policies through the environment (flat ground, 14.5 cm/s, reset seed 0):")
    for skip in (1, 10):
        for pname, mk in (("paper_policy", paper_policy), ("raibert_policy", raibert_policy)):
            acts_, info = policy_episode(mk, skip)
            print("  " + describe(f"{pname}, frame skip {skip}", info))
            if skip == 10 and pname == "paper_policy":
                acts = acts_
                if info["episode"]["fell"]:
                    raise SystemExit("the paper's policy fell at frame skip 10: no replay")
    rows = {
        "M1": ("monopod/Hopper-v0 random", single_random(ENV_ID)),
        "M2": ("monopod/Hopper-v0 hopping (paper's actions)", single_replay(acts)),
        "M3": ("monopod/Hopper-v0 random, rtol 1e-9", single_random(ENV_ID, rtol=1e-9)),
        "H1": ("Hopper-v5 random", single_random("Hopper-v5")),
        "V1": (f"monopod/Hopper-v0 vector x{n} random", vector_random(ENV_ID, n)),
        "V2": (f"monopod/Hopper-v0 vector x{n} hopping", vector_replay(acts, n)),
        "V3": (f"monopod/Hopper-v0 vector x{n} random, rtol 1e-9",
               vector_random(ENV_ID, n, rtol=1e-9)),
        "H2": (f"Hopper-v5 SyncVectorEnv x{n} random",
               vector_random("Hopper-v5", n, vectorization_mode="sync")),
    }
    for _, fn in rows.values():  # warm-up: every compile and first call out of the timing
        fn(0.05)
    # the rows take turns, window after window, so that each sees the machine's load alike
    rates: dict[str, list[float]] = {k: [] for k in rows}
    loads: dict[str, list[float]] = {k: [] for k in rows}
    for _ in range(a.repeat):
        for k, (_, fn) in rows.items():
            loads[k].append(os.getloadavg()[0])
            steps, wall = fn(a.seconds)
            rates[k].append(steps / wall)
    res = {k: max(v) for k, v in rates.items()}
    print(f"\nsteps per second, best of {a.repeat} windows of {a.seconds:g} s (monopod: frame "
          "skip 10 = 10 ms per step; Hopper-v5: frame skip 4 = 8 ms per step)")
    print(f"{'environment':<52} {'steps/s':>9} {'sim s/s':>8}   load")
    for k, (name, _) in rows.items():
        dt = 0.008 if k.startswith("H") else 0.010
        print(f"{name:<52} {res[k]:>9.0f} {res[k] * dt:>8.1f}   {max(loads[k]):.2f}")
    print("\nratios (steps per second):")
    for num, den, what in (
        ("M1", "H1", "single, random / Hopper-v5 single random"),
        ("M2", "H1", "single, hopping / Hopper-v5 single random"),
        ("M3", "H1", "single, random at rtol 1e-9 / Hopper-v5 single random"),
        ("V1", "H2", f"vector x{n} random / Hopper-v5 SyncVectorEnv x{n}"),
        ("V2", "H2", f"vector x{n} hopping / Hopper-v5 SyncVectorEnv x{n}"),
        ("V3", "H2", f"vector x{n} random at rtol 1e-9 / Hopper-v5 SyncVectorEnv x{n}"),
        ("V1", "M1", f"vector x{n} random / monopod single random"),
        ("V2", "M2", f"vector x{n} hopping / monopod single hopping"),
        ("V1", "H1", f"vector x{n} random / Hopper-v5 single random"),
        ("V2", "H1", f"vector x{n} hopping / Hopper-v5 single random"),
    ):
        if num in res:
            print(f"  {what:<58} {res[num] / res[den]:5.2f}")
    print(f"load averages at end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
