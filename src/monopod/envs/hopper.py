"""`monopod/Hopper-v0`: the exact-contact SEA monopod as a Gymnasium environment.

The robot of the paper (a planar body, a hip and a prismatic leg, each driven through a
series spring and damper) hops on flat, sloped or Gaussian-rough ground with a hard point
foot and Coulomb friction, simulated by monopod's compiled hybrid integrator (exact
touch-downs and lift-offs, plastic impacts). Each `step` advances the simulator's own
compiled loop by `frame_skip` control ticks of 1 ms with the action held.

Keyword arguments (`gymnasium.make("monopod/Hopper-v0", **kw)`; see `HopperConfig`):
sigma_cm (rough ground's sigma [cm], 0 = smooth), spacing_cm (2.9), slope_deg, seed (the
rough ground's seed; None: a new ground per reset, drawn from the reset's seed), join
("linear" or "steps"), riser_mm (the steps' riser width, default 1 mm), friction
(mu, default 1; inf pins the foot), speed_cm_s (desired speed, 0..25 cm/s, default 14.5),
frame_skip (default 10: 100 steps per simulated second), action_mode ("force" or "motor"),
terrain_lookahead (number of terrain heights in the observation, default 0),
lookahead_spacing_cm (2.9), max_episode_s (time limit, 20 s), reset_noise_scale (0.005),
speed_reward_weight (1 per s), speed_scale_cm_s (10), energy_cost_weight (0.2 per J),
healthy_reward (1 per s), rtol (1e-6; `simulate`'s default is 1e-9), render_mode (None or
"rgb_array"), record (keep every tick: `result()`).

Observation (float64, the package's normalized units: lengths in l0 = 29 cm, times in
sqrt(l0/g) = 0.172 s, speeds in sqrt(g l0) = 1.687 m/s, angles in rad; not rescaled):

    0  hip height above the terrain under the hip, y - z(x)       [l0]
    1  body pitch phi                                             [rad]
    2  hip angle alpha (leg relative to the body)                 [rad]
    3  leg length l                                               [l0]
    4  x'  forward speed of the hip                               [sqrt(g l0)]
    5  y'  vertical speed of the hip                              [sqrt(g l0)]
    6  phi'                                                       [rad / sqrt(l0/g)]
    7  alpha'                                                     [rad / sqrt(l0/g)]
    8  l'                                                         [sqrt(g l0)]
    9  hip motor position u_alpha                                 [rad]
    10 leg motor position u_l                                     [l0]
    11 contact phase: 0 flight, 1 stance (stick or slide)         [-]
    12+j (j < terrain_lookahead) terrain height at the foot's x + j * lookahead_spacing,
       relative to the terrain under the hip                      [l0]

This is the state the paper's controller reads (q without x, q', u, the contact phase; y
relative to the ground, so that slopes do not grow it without bound).

Action (float64, 2 numbers in [-1, 1], clipped), held over the step:
- action_mode="force": hip torque and leg force as fractions of the robot's limits (from
  `RobotParams`: 7 N m and 242 N for the reference robot), delivered by the ideal SEA force
  loop;
- action_mode="motor": target motor positions as fractions of +-(45 deg + 7 N m / k_alpha)
  for the hip and +-(0.5 l0 + 242 N / k_l) for the leg (the joint's working range plus the
  spring deflection at the effort limit); the motors ramp linearly to the target over the
  step (no jump).

Reward per step of duration T [s] (the robot alive for T_a <= T of it):
    speed_reward_weight * T_a * (1 - |v - v_des| / speed_scale_cm_s)   forward progress
  - energy_cost_weight * W+                                            positive motor work
  + healthy_reward * T_a                                               staying up
v the centre of mass's mean forward speed over the step [cm/s], v_des = speed_cm_s, W+ the
positive mechanical motor work of both joints in the step [J] (the package's energy
measure: the integral of max(0, tau u') per joint, as `SimulationResult.summary`). Every
term scales with the step's duration, so an episode's return does not depend on frame_skip.

Termination: a fall, the simulator's failure (body lower than 0.5 l0 above the terrain,
|phi| > 90 deg, leg outside [0.5, 1.5] l0, or a numerical breakdown), with
`info["failure"]` its reason in words and `info["failure_code"]`. Truncation: the time
limit max_episode_s. `info` also carries t_s, x_cm, speed_cm_s, positive_work_J, the reward
terms, the contact mode, `strides` (the strides completed in the step: duration, distance,
speed, positive work, impact loss, slip, COT, in SI) and, when the episode ends, `episode`
(its summary).
"""

from __future__ import annotations

import collections
import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..simulator import core
from ..simulator.result import FAILURES, NUMERICAL_FAILURES
from . import _kernels as _k
from .batch import OBS_NAMES, HopperBatch, HopperConfig

__all__ = ["MonopodHopperEnv", "OBS_NAMES"]


def _observation_space(cfg: HopperConfig) -> spaces.Box:
    lo = np.full(cfg.obs_size, -np.inf)
    hi = np.full(cfg.obs_size, np.inf)
    lo[11], hi[11] = 0.0, 1.0
    return spaces.Box(lo, hi, dtype=np.float64)


def _action_space() -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)


class MonopodHopperEnv(gym.Env):
    """The monopod on rough ground (module docstring: observation, action, reward,
    termination). `unwrapped.batch` is the simulator state (a `HopperBatch` of one robot);
    `unwrapped.result()` the episode so far as a `SimulationResult` when made with
    record=True (for `monopod animate`, plots, summaries)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, render_mode: str | None = None, record: bool = False, **kwargs) -> None:
        from ..errors import ParameterError

        if render_mode not in (None, "rgb_array"):
            raise ParameterError("render_mode", render_mode, "must be None or 'rgb_array'")
        self.config = cfg = HopperConfig(**kwargs)
        if record:  # every tick and event kept: the simulator's memory plan, up front
            from ..simulator.recorder import _gib, plan_memory

            try:
                plan_memory(cfg.max_episode_s, 1000.0, 1000.0)
            except ParameterError as e:
                plan = plan_memory(1.0, 1000.0, 1000.0)
                longest = plan.budget_bytes / plan.bytes_per_simulated_s
                raise ParameterError(
                    "max_episode_s", cfg.max_episode_s,
                    f"with record=True every tick is kept, {_gib(plan.bytes_per_simulated_s)} "
                    f"per simulated second: at most {longest:.0f} s fit in "
                    f"{_gib(plan.budget_bytes)} (the simulator's memory budget: "
                    f"{plan.budget_source.replace('max_memory_mb = ', '')})") from e
        self.render_mode = render_mode
        self.batch = HopperBatch(1, cfg)
        self._time_s = cfg.params.units.time_s
        self._cm = cfg.derived["cm"]
        self.observation_space = _observation_space(cfg)
        self.action_space = _action_space()
        self.record = bool(record)
        self.metadata = {**self.metadata, "render_fps": 1.0 / (cfg.frame_skip * 1e-3)}
        self._stage = None
        self._feet: collections.deque = collections.deque(maxlen=400)
        self._rows: list[np.ndarray] = []
        self._events: list[tuple] = []
        self._terrain_seed: int | None = None
        self.episodes = 0

    # -- the simulator state ------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Time since the reset [normalized]."""
        return float(self.batch.IST[0, core.S_TICK] * self.batch.dt)

    @property
    def tick(self) -> int:
        return int(self.batch.IST[0, core.S_TICK])

    @property
    def state(self) -> np.ndarray:
        """The simulator's state vector z (layout `monopod.simulator.core.STATE`: q, q', u,
        accounts; normalized), a copy."""
        return self.batch.Z[0].copy()

    @property
    def phase(self) -> int:
        return int(self.batch.IST[0, core.S_CONTACT] != core.FLIGHT)

    @property
    def terrain(self):
        return self.batch.terrains[0]

    # -- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode at the gait's apex (noise from the seeded generator); options
        may hold "reset_noise_scale" for this episode."""
        super().reset(seed=seed)
        cfg = self.config
        noise_scale = cfg.reset_noise_scale
        if options and "reset_noise_scale" in options:
            from ..errors import check_range

            noise_scale = check_range("options.reset_noise_scale",
                                      options["reset_noise_scale"], 0.0, 0.1)
        ter_seed = None
        if cfg.sigma_cm > 0 and cfg.seed is None:
            ter_seed = int(self.np_random.integers(0, 2**31 - 1))
        noise = self.np_random.uniform(-noise_scale, noise_scale, size=9) if noise_scale else None
        ter = cfg.terrain(ter_seed)
        self._terrain_seed = cfg.seed if cfg.seed is not None else ter_seed
        obs = self.batch.reset(0, ter, cfg.start_state(ter, noise)).copy()
        self.episodes += 1
        self._feet.clear()
        self._rows, self._events = [], []
        if self._stage is not None and self._stage.terrain is not ter:
            self._stage.close()
            self._stage = None
        self._remember_foot()
        return obs, {"t_s": 0.0, "terrain_seed": self._terrain_seed,
                     "contact": core.CONTACT_MODES[int(self.batch.IST[0, core.S_CONTACT])]}

    def step(self, action):
        b = self.batch
        if not b.running[0]:
            raise gym.error.ResetNeeded("the episode has ended (or not begun): call reset()")
        a = np.asarray(action, dtype=np.float64).reshape(1, 2)
        k0 = self.tick
        obs, rew, term, trunc = b.step(a)
        info = self._info(term[0] or trunc[0])
        if self.record:
            k1 = self.tick
            self._rows.append(b.LOG[0, : k1 - k0].copy())
            n = int(b.IST[0, core.S_NEV])
            if n:
                self._events.append((b.EVT[0, :n].copy(), b.EVK[0, :n].copy(),
                                     b.EVZ[0, :n].copy(), b.EVI[0, :n].copy()))
        self._remember_foot()
        return obs[0].copy(), float(rew[0]), bool(term[0]), bool(trunc[0]), info

    def _info(self, ended: bool) -> dict:
        b = self.batch
        ts = self._time_s
        fail = int(b.IST[0, core.S_FAIL])
        out = b.OUT[0].tolist()
        info = {
            "t_s": (float(b.FST[0, core.F_TFAIL]) if fail else self.t) * ts,
            "x_cm": float(b.Z[0, core.IQ]) * self._cm,
            "speed_cm_s": out[_k.O_SPEED_CM],
            "positive_work_J": out[_k.O_WORK_J],
            "reward_speed": out[_k.O_R_SPEED],
            "reward_energy": out[_k.O_R_ENERGY],
            "reward_healthy": out[_k.O_R_ALIVE],
            "contact": core.CONTACT_MODES[int(b.IST[0, core.S_CONTACT])],
            "strides": b.last_strides[0],
            "failure_code": fail,
            "failure": FAILURES[fail],
            "numerical_failure": fail in NUMERICAL_FAILURES,
        }
        if ended:
            info["episode"] = b.episode_summary(0)
        return info

    # -- rendering ----------------------------------------------------------------------------
    def _remember_foot(self) -> None:
        if self.render_mode is None:
            return
        from ..model._generated import foot

        f = np.empty(2)
        foot(self.batch.Z[0, :5], self.batch.p, f)
        self._feet.append(f * self.config.derived["cm"])

    def render(self):
        """An RGB frame (450 x 800 x 3, uint8) of the drawing of `monopod animate`."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode='rgb_array'")
            return None
        from ..describe import terrain_text
        from ..reporting.animation import Stage

        b = self.batch
        if self._stage is None:
            cfg = self.config
            mode = "force-level" if cfg.action_mode == "force" else "motor-level"
            title = (f"monopod/Hopper-v0 ({mode} action, frame skip {cfg.frame_skip}) on "
                     f"{terrain_text(self.terrain, b.units)}")
            self._stage = Stage(cfg.params, self.terrain, title)
        z = b.Z[0]
        self._stage.pose(z[:5], z[10:12], z[5], int(b.IST[0, core.S_CONTACT]),
                         self.t * b.units.time_s, np.array(self._feet))
        return self._stage.rgb()

    def close(self) -> None:
        if self._stage is not None:
            self._stage.close()
            self._stage = None

    # -- the episode as a simulation result ---------------------------------------------------
    def result(self):
        """The episode so far as a `SimulationResult` (every control tick, every event), for
        `monopod animate`, `monopod plot` and `summary()`. Needs record=True."""
        from .. import __version__
        from ..errors import ParameterError
        from ..simulator.recorder import TickLog
        from ..simulator.result import SimulationResult

        if not self.record:
            raise ParameterError("record", False, "must be True (at make) to keep the episode")
        b = self.batch
        cfg = self.config
        log = np.concatenate(self._rows) if self._rows else np.zeros((0, core.NCOL))
        if self._events:
            ev = [np.concatenate(x) for x in zip(*self._events, strict=True)]
        else:
            ev = [np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, core.NZ)),
                  np.zeros((0, core.N_EV_INFO))]
        red = TickLog(log.shape[0], 1, cfg.params.tau_limits, cfg.params.array())
        red.rows = log
        red.collect(0, log.shape[0])
        fail = int(b.IST[0, core.S_FAIL])
        dt = b.dt
        mu = cfg.derived["mu"]
        meta = {
            "monopod_version": __version__,
            "controller": {"name": "gymnasium", "actuation": cfg.action_mode,
                           "env": "monopod/Hopper-v0", "frame_skip": cfg.frame_skip},
            "control_rate_hz": 1000.0, "log_rate_hz": 1000.0, "log_decimation": 1, "dt": dt,
            "duration": cfg.derived["n_max"] * dt,
            "end_time": float(b.FST[0, core.F_TFAIL]) if fail else self.tick * dt,
            "failure_code": fail, "failure": FAILURES[fail],
            "failure_time": float(b.FST[0, core.F_TFAIL]) if fail else None,
            "saturate": False, "friction": mu if math.isfinite(mu) else "inf",
            "rtol": cfg.rtol, "atol": cfg.rtol * 0.1,
            "final_phase": self.phase,
            "final_contact": core.CONTACT_MODES[int(b.IST[0, core.S_CONTACT])],
            "initial_state": [float(v) for v in b.z0[0]],
            "tick_reductions": red.reductions(),
        }
        return SimulationResult(log=log, ev_t=ev[0], ev_kind=ev[1].astype(np.int64),
                                ev_z=ev[2], ev_info=ev[3], final_state=b.Z[0].copy(),
                                params=cfg.params, terrain=self.terrain, meta=meta)
