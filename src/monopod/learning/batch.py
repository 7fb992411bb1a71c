"""`TrainingBatch`: the robots a policy trains on, in one `envs.HopperBatch` (one compiled
call per step), with the terrain curriculum, the residual law and same-step autoreset.

- mode "plain": the action is the environment's (force level: hip torque and leg force
  over the robot's limits), held over `frame_skip` ticks;
- `join` ("linear" or "steps", monopod.terrain_spec's): how the curriculum's rough grounds
  join their samples (steps: level treads with 1 mm risers);
- mode "residual": each robot runs the paper's scenario-5 law at every 1 ms tick inside
  the compiled loop (`_laws.residual_command`), and the action, over `residual_scale`
  times the limits, is added to its command, held over the step. A zero action is the
  paper's controller. With `base="tuned"` the law under the action is the tuned
  controller's (`tuned`: its scenario-5 levers; `_laws.residual_tuned_command`), each robot
  carrying its own ground's map for the levers that read it; a zero action is the tuned
  controller.

Observations are the environment's (12 numbers, normalized units), standardized by a
fixed mean and std (`obs_stats`: measured once from the paper's controller hopping, then
stored in the policy, so that the shipped network computes the same). Reward, termination
and truncation are the environment's (docs/envs.md). A robot whose episode ended is reset
in the same step (stable-baselines3's convention): its terminal observation is in its info.
"""

from __future__ import annotations

import time

import numpy as np

from .. import terrain as terrain_mod
from ..envs import _kernels as _k
from ..envs.batch import HopperBatch, HopperConfig, _Sum
from ..errors import ParameterError, check_range
from ..simulator import core
from ..terrain_spec import OPTIONS as TERRAIN_OPTIONS
from ..terrain_spec import TerrainSpec
from .curriculum import Curriculum
from .policy import BASES, MODES, OBS_SIZE, base_law


def _base_law(cfg: HopperConfig, base: str = "paper", tuned=None):
    """The law under the residual at the environment's speed and episode length (built on
    flat ground: `control.tuned.on_terrain` gives each robot its own ground's map)."""
    d = cfg.derived
    return base_law(cfg.gait, base, tuned, terrain_mod.Flat(),
                    duration=d["n_max"] * d["dt"] + 1.0,
                    desired_speed=cfg.speed_cm_s / d["speed_cm"])


class TrainingBatch:
    """num_envs robots under training (module docstring)."""

    def __init__(self, num_envs: int, *, mode: str = "residual", residual_scale: float = 0.25,
                 curriculum: Curriculum | None = None, seed: int = 0,
                 obs_mean=None, obs_std=None, lookahead: int = 0,
                 lookahead_spacing_cm: float = 2.9, join: str = "linear", base: str = "paper",
                 tuned=None, **env_kw) -> None:
        if mode not in MODES:
            raise ParameterError("mode", mode, f"must be one of {MODES}")
        if base not in BASES:
            raise ParameterError("base", base, f"must be one of {BASES}")
        if base == "tuned" and mode != "residual":
            raise ParameterError("base", base, "applies to the residual mode only")
        if base == "tuned" and tuned is None:
            raise ParameterError("tuned", None, "a residual on the tuned law needs its "
                                 "scenario-5 levers (control.tuned.TunedConfig)")
        check_range("residual_scale", residual_scale, 0.0, 1.0, lo_open=True)
        env_kw.setdefault("frame_skip", 10)
        if env_kw.get("action_mode", "force") != "force":
            raise ParameterError("action_mode", env_kw["action_mode"], "must be 'force'")
        self.join = TERRAIN_OPTIONS["join"].check(join, "join")
        for k in ("sigma_cm", "slope_deg", "seed", "terrain_lookahead", "lookahead_spacing_cm"):
            if k in env_kw:
                raise ParameterError(k, env_kw[k], "is set by the curriculum; leave it out")
        self.cfg = cfg = HopperConfig(terrain_lookahead=lookahead,
                                      lookahead_spacing_cm=lookahead_spacing_cm, **env_kw)
        self.n_obs = cfg.obs_size
        self.mode = mode
        self.residual_scale = float(residual_scale)
        self.curriculum = curriculum or Curriculum(n_levels=0)
        self.b = b = HopperBatch(num_envs, cfg)
        self.n = b.n
        self.rng = np.random.default_rng(seed)
        self.base = base
        if mode == "residual":
            from ..simulator.controller import controller_callback
            from ._laws import residual_command, residual_tuned_command

            law = _base_law(cfg, base, tuned)
            self._law = law  # the law under the residual: the paper's or the tuned one
            b.ctrl = controller_callback(residual_command if base == "paper"
                                         else residual_tuned_command)
            b.CPRM = np.zeros((b.n, _k.N_HELD + law.params.size))
            b.CST = np.zeros((b.n, law.state.size))
            b.scale = np.ascontiguousarray(cfg.params.tau_limits * self.residual_scale)
            if law.actuation == "force-or-motor":  # the tuned law's level motor hold
                b.opts[core.O_ACT] = core.FORCE_OR_MOTOR
        n_obs = self.n_obs
        self.obs_mean = np.zeros(n_obs) if obs_mean is None else np.asarray(obs_mean, float)
        self.obs_std = np.ones(n_obs) if obs_std is None else np.asarray(obs_std, float)
        if self.obs_mean.shape != (n_obs,) or self.obs_std.shape != (n_obs,):
            raise ParameterError("obs_mean", self.obs_mean.shape, f"must be {n_obs} numbers")
        self.level = np.zeros(self.n, dtype=np.int64)  # the level each episode started at
        self.ground = np.zeros((self.n, 2))  # its sigma [cm] and slope [deg]
        self.ret = np.zeros(self.n)
        self.length = np.zeros(self.n, dtype=np.int64)
        self.t_start = np.zeros(self.n)
        self.episodes = 0
        self.completed: list[dict] = []  # finished episodes since the last `pop_completed`
        self._terrains: dict = {}
        self.render_mode = None  # what stable-baselines3's VecEnv asks of its environments

    # -- episodes -----------------------------------------------------------------------------
    def _terrain(self, sigma_cm: float, slope_deg: float, seed: int) -> terrain_mod.Terrain:
        parts = []
        if slope_deg:
            parts.append(terrain_mod.Slope(slope_deg))
        if sigma_cm > 0:  # the one terrain specification's rough ground, with `join`
            parts.append(TerrainSpec("rough", sigma_cm=sigma_cm, spacing_cm=self.cfg.spacing_cm,
                                     seed=seed, join=self.join).build(self.cfg.params))
        if not parts:
            return self._terrains.setdefault("flat", terrain_mod.Flat())
        return parts[0] if len(parts) == 1 else _Sum(tuple(parts))

    def reset_one(self, i: int) -> None:
        c = self.curriculum
        sigma, slope, seed = c.draw(self.rng)
        ter = self._terrain(sigma, slope, seed)
        ns = self.cfg.reset_noise_scale
        noise = self.rng.uniform(-ns, ns, size=9) if ns else None
        b = self.b
        b.reset(i, ter, self.cfg.start_state(ter, noise))
        if self.mode == "residual":
            prm = self._law.params
            if self.base == "tuned":
                from ..control.tuned import on_terrain

                prm = on_terrain(prm, ter)
                if _k.N_HELD + prm.size > b.CPRM.shape[1]:  # a longer map: room for it
                    wider = np.zeros((b.n, _k.N_HELD + prm.size))
                    wider[:, :b.CPRM.shape[1]] = b.CPRM
                    b.CPRM = wider
            b.CPRM[i, _k.N_HELD:_k.N_HELD + prm.size] = prm
            b.CPRM[i, _k.N_HELD + prm.size:] = 0.0
            b.CST[i] = self._law.state
        self.level[i] = c.level
        self.ground[i] = sigma, slope
        self.ret[i] = 0.0
        self.length[i] = 0
        self.t_start[i] = time.perf_counter()

    def reset(self) -> np.ndarray:
        for i in range(self.n):
            self.reset_one(i)
        return self.normalize(self.b.OBS)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return np.clip((obs - self.obs_mean) / self.obs_std, -10.0, 10.0)

    def step(self, actions):
        """Step every robot; returns (obs, reward, done, infos), the ended robots reset."""
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.n, 2), -1.0, 1.0)
        obs, rew, term, trunc = self.b.step(a)
        rew = rew.copy()
        self.ret += rew
        self.length += 1
        done = term | trunc
        nobs = self.normalize(obs)
        infos: list[dict] = [{} for _ in range(self.n)]
        for i in np.flatnonzero(done):
            i = int(i)
            s = self.b.episode_summary(i)
            ep = {"r": float(self.ret[i]), "l": int(self.length[i]),
                  "t": round(time.perf_counter() - self.t_start[i], 6)}
            rec = {**ep, "survived": bool(trunc[i] and not term[i]),
                   "level": int(self.level[i]), "sigma_cm": float(self.ground[i, 0]),
                   "slope_deg": float(self.ground[i, 1]),
                   "duration_s": s["duration_s"], "speed_cm_s": s["average_speed_cm_s"],
                   "energy_per_stride_J": s["energy_per_stride_J"],
                   "failure": s["failure"]}
            self.completed.append(rec)
            self.episodes += 1
            self.curriculum.record(rec["survived"], rec["level"])
            infos[i] = {"terminal_observation": nobs[i].copy(), "episode": ep,
                        "TimeLimit.truncated": bool(trunc[i] and not term[i])}
            self.reset_one(i)
            nobs[i] = self.normalize(self.b.OBS[i:i + 1])[0]
        return nobs, rew, done, infos

    def pop_completed(self) -> list[dict]:
        out, self.completed = self.completed, []
        return out


LOOKAHEAD_STD = 0.1  # l0 (2.9 cm): the lookahead heights' fixed scale (0 on flat ground)


def obs_stats(mode_kw: dict | None = None, num_envs: int = 16, seconds: float = 4.0,
              seed: int = 0, lookahead: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of the observation while the paper's controller hops on flat ground
    (the residual batch with zero action; `num_envs` robots with the reset noise, for
    `seconds`): the fixed standardization of the policy's input. Std floored at 1e-2; the
    lookahead's `lookahead` heights: mean 0, std `LOOKAHEAD_STD`."""
    kw = dict(mode_kw or {})
    kw.pop("mode", None)
    kw["max_episode_s"] = max(seconds, kw.get("max_episode_s", seconds))
    tb = TrainingBatch(num_envs, mode="residual", seed=seed, **kw)
    tb.reset()
    n = int(round(seconds * 1000.0 / tb.cfg.frame_skip))
    rows = []
    zero = np.zeros((tb.n, 2))
    for _ in range(n):
        obs, _r, _d, _i = tb.step(zero)
        rows.append(tb.b.OBS[:, :OBS_SIZE].copy())
    x = np.concatenate(rows)
    mean, std = x.mean(axis=0), np.maximum(x.std(axis=0), 1e-2)
    return (np.concatenate([mean, np.zeros(lookahead)]),
            np.concatenate([std, np.full(lookahead, LOOKAHEAD_STD)]))
