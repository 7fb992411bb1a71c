"""Ready policies acting through the environment: the paper's controller and Raibert's.

    env = gymnasium.make("monopod/Hopper-v0", frame_skip=1)
    policy = paper_policy(env)              # or raibert_policy(env)
    obs, info = env.reset(seed=0)
    while True:
        obs, r, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break

Both return force-level actions (hip torque and leg force over the robot's limits, clipped
to [-1, 1]) and need action_mode="force". They are the package's compiled control laws
called once per environment step, so at frame_skip=1 they run at the simulator's 1 kHz
control rate exactly as in `simulate`; at frame_skip N they are the same law at 1/N kHz.

- `paper_policy(env)`: Table I's scenario 5 (the paper's full controller: trajectory
  source, projected inverse dynamics, feedback, trajectory modifier, Raibert's attack
  angle, fuzzy speed regulator) tracking the environment's gait (the `clear4cm` library gait
  nearest its speed_cm_s) at its desired speed. Besides the observation, it reads what the
  observation leaves out on purpose: the body's x (the regulator measures each stride's
  distance) and the episode's time (the modifier's clock), from `env.unwrapped`.
  `paper_policy(env, controller="tuned")` (or `tuned_policy(env)`) wraps the same law
  in the tuned controller's levers (`monopod.control.tuned`); levers that read the terrain
  map (the perceptive ones, e.g. `tuned_preset("attitude", 5)`) are given each episode's
  ground when the episode starts;
- `raibert_policy(env)`: Raibert's thrust, foot placement and attitude servo
  (`monopod.control.raibert`) from the observation alone.

Each policy keeps the controller's memory between calls and starts it afresh when the
environment starts a new episode.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError


def _base(env):
    u = env.unwrapped
    from .hopper import MonopodHopperEnv

    if not isinstance(u, MonopodHopperEnv):
        raise ParameterError("env", type(u).__name__, "must be a monopod/Hopper-v0 environment")
    if u.config.action_mode != "force":
        raise ParameterError("action_mode", u.config.action_mode,
                             "must be 'force' for the ready policies (force-level laws)")
    return u


class _CompiledPolicy:
    """A compiled control law `step(t, q, qd, u, phase, params, state, cmd)` as a policy."""

    def __init__(self, env, controller) -> None:
        self.env = _base(env)
        self.controller = controller
        self._step = controller.step
        self._params = controller.params
        self._state = controller.state.copy()
        self._cmd = np.zeros(4)
        self._lim = self.env.config.params.tau_limits
        self._episode = -1

    def reset(self) -> None:
        """Start the controller's memory afresh (done by itself at a new episode)."""
        self._state = self.controller.state.copy()
        self._episode = self.env.episodes

    def _inputs(self, obs):
        raise NotImplementedError

    def __call__(self, obs) -> np.ndarray:
        if self._episode != self.env.episodes:
            self.reset()
        t, q, qd, u, phase = self._inputs(obs)
        self._step(t, q, qd, u, phase, self._params, self._state, self._cmd)
        return np.clip(self._cmd[:2] / self._lim, -1.0, 1.0)

    @property
    def command(self) -> np.ndarray:
        """The law's last command (hip torque, leg force; normalized), before scaling."""
        return self._cmd[:2].copy()


class PaperPolicy(_CompiledPolicy):
    """Scenario 5 through the environment (module docstring)."""

    def __init__(self, env, controller: str = "paper", tuned=None, **overrides) -> None:
        from .. import terrain as terrain_mod
        from ..scenarios import build_controller, check_controller, scenario

        u = _base(env)
        check_controller(controller, 5, tuned)
        cfg = u.config
        gait = cfg.gait
        v_des = cfg.speed_cm_s / cfg.derived["speed_cm"]
        duration = cfg.derived["n_max"] * cfg.derived["dt"] + 1.0
        if controller == "tuned" and tuned is None:
            from ..control.tuned import tuned_preset

            tuned = tuned_preset(scenario=5)
        if tuned is not None and tuned.level_motor_hold is not None:
            # the environment's action is a torque its force loop holds: the level motor
            # hold leaves that loop (the simulator's force-or-motor), so it runs without it
            tuned = tuned.replace(level_motor_hold=None)
        rate = 1.0 / (cfg.derived["dt"] * cfg.params.units.time_s) / cfg.frame_skip

        def build(ground):
            return build_controller(scenario(5), gait, duration=duration, desired_speed=v_des,
                                    controller=controller, tuned=tuned, control_rate_hz=rate,
                                    terrain=ground, **overrides)

        # levers that read the terrain map get each episode's ground at its first step
        # (before the first reset, a flat one: the policy is checked and compiled at once)
        self._build = build if (tuned is not None and tuned.reads_terrain_map) else None
        super().__init__(env, build(terrain_mod.Flat() if u.terrain is None else u.terrain))

    def reset(self) -> None:
        if self._build is not None and self.env.terrain is not None:
            self.controller = self._build(self.env.terrain)
            self._step = self.controller.step
            self._params = self.controller.params
        super().reset()

    def _inputs(self, obs):
        z = self.env.batch.Z[0]
        return self.env.t, z[0:5].copy(), z[5:10].copy(), z[10:12].copy(), self.env.phase


class RaibertPolicy(_CompiledPolicy):
    """Raibert's hopper from the observation (module docstring)."""

    def __init__(self, env, speed_cm_s: float | None = None, **gains) -> None:
        from ..control.raibert import raibert_hopper
        from ..errors import check_range

        u = _base(env)
        cfg = u.config
        v = cfg.speed_cm_s if speed_cm_s is None else check_range(
            "speed_cm_s", speed_cm_s, -100.0, 100.0, unit="cm/s")
        super().__init__(env, raibert_hopper(v / cfg.derived["speed_cm"], **gains))

    def _inputs(self, obs):
        o = np.asarray(obs, dtype=np.float64)
        q = np.array([0.0, o[0], o[1], o[2], o[3]])  # x and y are not read by the law
        return self.env.t, q, o[4:9].copy(), o[9:11].copy(), int(o[11] > 0.5)


def paper_policy(env, controller: str = "paper", tuned=None, **overrides) -> PaperPolicy:
    """Table I's scenario 5 as a policy of `env` (overrides: `PaperConfig` fields);
    controller="tuned": the same law inside the tuned levers (`tuned`: a
    `control.tuned.TunedConfig`, default the tuned preset, `tuned.DEFAULT_TUNED`; its gait
    family, if it names one, is not applied: the environment's gait is tracked)."""
    return PaperPolicy(env, controller=controller, tuned=tuned, **overrides)


def tuned_policy(env, tuned=None, **overrides) -> PaperPolicy:
    """`paper_policy(env, controller="tuned")`: scenario 5 with the tuned levers."""
    return PaperPolicy(env, controller="tuned", tuned=tuned, **overrides)


def raibert_policy(env, speed_cm_s: float | None = None, **gains) -> RaibertPolicy:
    """Raibert's hopper as a policy of `env`, targeting speed_cm_s (default the
    environment's desired speed; gains: `raibert_hopper` keywords, normalized)."""
    return RaibertPolicy(env, speed_cm_s, **gains)
