"""Bit-level fingerprints of four reference runs: one SHA-256 each over the logs, events and
observations they produce. A refactor of the compiled kernels that must not change results
(layouts, signatures, bundles) keeps all four hashes; any change to the arithmetic shows.

    python tools/fingerprint.py            # prints "name sha256" per run
    python tools/fingerprint.py --only a   # one run (a: Raibert flat, b: scenario 5 steps,
                                           # c: scenario 4 linear, d: the Gymnasium batch)
"""

from __future__ import annotations

import argparse
import hashlib

import numpy as np


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _result(res) -> str:
    return _digest(res.log, res.ev_t, res.ev_kind, res.ev_z, res.ev_info, res.final_state)


def raibert_flat() -> str:
    """30 s of Raibert's hopper on flat ground."""
    from monopod import RobotParams, State, simulate, terrain
    from monopod.control import raibert_hopper

    return _result(simulate(RobotParams.reference(), terrain.Flat(), raibert_hopper(0.08),
                            duration_s=30.0, initial_state=State.apex(1.2, 0.05)))


def scenario(n: int, join: str) -> str:
    """60 s of Table I's scenario n on rough ground, sigma 1 cm, seed 3."""
    from monopod.scenarios import run_scenario
    from monopod.terrain_spec import make_terrain

    ter = make_terrain("rough", sigma_cm=1.0, seed=3, join=join)
    return _result(run_scenario(n, terrain=ter, duration_s=60.0).result)


def batch_env() -> str:
    """200 steps of the Gymnasium batch (4 robots, fixed seed, fixed action sequence)."""
    from monopod.envs import HopperBatch, HopperConfig

    cfg = HopperConfig(sigma_cm=1.0)
    b = HopperBatch(4, cfg)
    rng = np.random.default_rng(7)
    obs = [b.reset(i, cfg.terrain(100 + i), cfg.start_state(cfg.terrain(100 + i)))
           for i in range(4)]
    parts = [np.array(obs)]
    for _ in range(200):
        out = b.step(rng.uniform(-1.0, 1.0, size=(4, 2)))
        parts += [np.asarray(x, dtype=float) for x in out[:3]]
    return _digest(*parts)


RUNS = {
    "a": ("raibert_flat_30s", raibert_flat),
    "b": ("scenario5_rough_steps_60s", lambda: scenario(5, "steps")),
    "c": ("scenario4_rough_linear_60s", lambda: scenario(4, "linear")),
    "d": ("hopper_batch_200_steps", batch_env),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="abcd", help="which runs (letters a-d)")
    args = ap.parse_args()
    for k in args.only:
        name, fn = RUNS[k]
        print(name, fn(), flush=True)


if __name__ == "__main__":
    main()
