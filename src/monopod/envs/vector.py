"""`MonopodHopperVectorEnv`: many monopods stepped in one compiled call (`gymnasium.vector`).

`gymnasium.make_vec("monopod/Hopper-v0", num_envs=N, **kw)` makes it (the registered
vector entry point); the keyword arguments are those of `MonopodHopperEnv`. Every robot has
its own generator, terrain (a new rough ground per reset when `seed` is None) and episode;
one `step` advances all of them by `frame_skip` ticks in the simulator's compiled loop
(`HopperBatch.step`). Sub-environments that ended are reset at the next step (Gymnasium's
default next-step autoreset: that step ignores their action and returns the first
observation of the new episode with reward 0). `info` holds arrays over the robots:
failure_code, t_s, x_cm, speed_cm_s, positive_work_J, the reward terms, and for the robots
that completed a stride in the step the last such stride's figures under "stride"
(with the mask "_stride"); for those whose episode ended, "episode" (its summary).
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space
from gymnasium.vector.vector_env import AutoresetMode

from ..errors import ParameterError, check_range
from ..simulator import core
from .batch import HopperBatch, HopperConfig
from .hopper import _action_space, _observation_space

STRIDE_KEYS = ("duration_s", "distance_cm", "speed_cm_s", "positive_work_J", "impact_loss_J",
               "slip_cm", "cot")


class MonopodHopperVectorEnv(VectorEnv):
    """`num_envs` monopods in one batch (module docstring); threads > 1 shares the robots
    of a step among that many threads (numba's prange)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 8, render_mode: str | None = None, threads: int = 1,
                 **kwargs) -> None:
        if render_mode is not None:
            raise ParameterError("render_mode", render_mode, "must be None for the vector "
                                 "environment (render a single MonopodHopperEnv)")
        kwargs.pop("max_episode_steps", None)  # the time limit is max_episode_s
        self.config = cfg = HopperConfig(**kwargs)
        self.batch = HopperBatch(num_envs, cfg, threads=threads)
        self.num_envs = self.batch.n
        self.single_observation_space = _observation_space(cfg)
        self.single_action_space = _action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._noise = cfg.reset_noise_scale

    def _reset_one(self, i: int) -> None:
        cfg = self.config
        rng = self._rngs[i]
        ter_seed = None
        if cfg.sigma_cm > 0 and cfg.seed is None:
            ter_seed = int(rng.integers(0, 2**31 - 1))
        noise = rng.uniform(-self._noise, self._noise, size=9) if self._noise else None
        ter = cfg.terrain(ter_seed)
        self.batch.reset(i, ter, cfg.start_state(ter, noise))

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every robot; seed: an int (robot i gets seed + i), a list of seeds, or
        None; options may hold "reset_noise_scale"."""
        if seed is not None:
            seeds = ([int(seed) + i for i in range(self.num_envs)]
                     if isinstance(seed, (int, np.integer)) else list(seed))
            if len(seeds) != self.num_envs:
                raise ParameterError("seed", seed, f"must be an int or {self.num_envs} seeds")
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
        self._noise = self.config.reset_noise_scale
        if options and "reset_noise_scale" in options:
            self._noise = check_range("options.reset_noise_scale",
                                      options["reset_noise_scale"], 0.0, 0.1)
        for i in range(self.num_envs):
            self._reset_one(i)
        self._autoreset[:] = False
        return self.batch.OBS.copy(), {}

    def step(self, actions):
        b = self.batch
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 2)
        stepping = ~self._autoreset
        obs, rew, term, trunc = b.step(a, active=stepping)
        for i in np.flatnonzero(self._autoreset):
            self._reset_one(int(i))
        if self._autoreset.any():
            obs = b.observe()
        infos = self._infos(stepping, term | trunc)
        self._autoreset = term | trunc
        return obs.copy(), rew.copy(), term.copy(), trunc.copy(), infos

    def _infos(self, stepped: np.ndarray, ended: np.ndarray) -> dict:
        b = self.batch
        u = b.units
        fail = b.IST[:, core.S_FAIL].copy()
        t = np.where(fail != 0, b.FST[:, core.F_TFAIL], b.IST[:, core.S_TICK] * b.dt)
        infos = {
            "failure_code": np.where(stepped, fail, 0),
            "t_s": t * u.time_s,
            "x_cm": b.Z[:, core.IQ] * self.config.derived["cm"],
            "speed_cm_s": b.last_speed_cm_s.copy(),
            "positive_work_J": b.last_work_J.copy(),
            "reward_speed": b.last_terms[:, 0].copy(),
            "reward_energy": b.last_terms[:, 1].copy(),
            "reward_healthy": b.last_terms[:, 2].copy(),
        }
        has = stepped & (b.n_td > 0)
        for i in np.flatnonzero(has):
            has[i] = bool(b.last_strides[i])
        if has.any():
            st = {k: np.full(self.num_envs, np.nan) for k in STRIDE_KEYS}
            for i in np.flatnonzero(has):
                last = b.last_strides[i][-1]
                for k in STRIDE_KEYS:
                    st[k][i] = last[k]
            infos["stride"] = st
            infos["_stride"] = has
        if ended.any():
            from ..simulator.result import FAILURES

            infos["failure"] = np.array([FAILURES[int(c)] if e else "" for c, e in
                                         zip(fail, ended, strict=True)], dtype=object)
            infos["_failure"] = ended.copy()
            ep = [b.episode_summary(int(i)) if ended[i] else None for i in range(self.num_envs)]
            infos["episode"] = {
                k: np.array([e[k] if e else np.nan for e in ep], dtype=float)
                for k in ("duration_s", "distance_cm", "average_speed_cm_s", "strides")}
            infos["_episode"] = ended.copy()
        return infos

    def close_extras(self, **kwargs) -> None:
        pass


__all__ = ["MonopodHopperVectorEnv"]
