"""Train a policy on the monopod with stable-baselines3 (PPO or SAC): `train(TrainConfig)`.

The robots live in one `TrainingBatch` (one compiled call steps them all; the terrain
curriculum, the residual law), seen by stable-baselines3 as a `VecEnv`. A training writes
into its folder, as it goes:

- ``checkpoint.zip`` (the algorithm's model) and ``state.json`` (the configuration, the
  curriculum, the steps and the wall time so far, the observation's standardization), every
  `checkpoint_every` steps and at the end, each written atomically: a killed training
  resumes from the last checkpoint with `resume=True` (the steps since it are redone, on
  new grounds: a resumed training is not bit-identical to an uninterrupted one);
- ``log.csv``: one row per rollout (PPO) or per `log_every` steps (SAC): steps, wall time,
  steps per second, episodes, mean return, mean episode length, survival rate (episodes
  that reached the time limit), curriculum level and its sigma and slope, mean speed and
  energy per stride of the episodes ended since the last row;
- ``policy.npz``: the deterministic policy exported for `monopod.learning.policy` (runs
  without torch), and ``curve.png``, the learning curve, at every checkpoint.

Validation (`validate_sigma_cm`): PPO's policy moves a lot from one checkpoint to the next
(one 100 000-step checkpoint survives 9 of 10 grounds, the one after 0), so the last one is a
lottery ticket. Every `validate_every` steps the deterministic policy runs `validate_seeds`
fixed grounds (seeds from `VALIDATE_SEED0`: the training split, below the evaluation seeds
5000 and up, and apart from the curriculum's grounds) of the training's join at that sigma
for `validate_s`, scored as `monopod reproduce` counts survival (no fall, at least half the
desired speed); ``validate.csv`` gets a row, and ``best_policy.npz`` is the best so far
(ties: the earlier), its meta saying its score, with ``best_checkpoint.zip`` its model (a
fine-tuning can start there: `init_from` names the file). Every validated policy is kept, its
score in its meta, as ``validated/steps-N.npz`` (53 kB each): the ingredients of a weight
average (`learning.soup`, `monopod soup`).

`init_from` (a warm start, fine-tuning): a new training whose network, action noise and
observation standardization start as another training folder's last checkpoint, under this
training's own settings (episode length, curriculum, reward: the point of fine-tuning), its
curriculum starting at the level of the ground its source had reached (`_sigma_reached`);
what shapes the network must match (`_SAME_ON_INIT`: one ParameterError naming the field). Its
steps count from zero; the policy file records the source and its steps. A policy file
(``.npz``, a shipped one or any training's export) starts a PPO training too: its network is
the actor and its standardization the observation's; the file holds no critic and no action
noise, so the critic starts untrained and learns alone, the actor held fixed, for the first
`critic_warmup` steps (default 500 000 from a policy file, 0 from a checkpoint: an untrained
critic's advantages would pull a good actor anywhere); the action noise starts at
`log_std_init`, by default the one the file's training ended with (meta `action_log_std`,
written by every export since 2026-12-25), else 5 % of the limits (`FILE_LOG_STD`: the
plain default's 20 % fells the shipped steps policy within 0.2 s). A plain policy file may be
fine-tuned at another `frame_skip` (the actor maps an observation to an action whatever the
rate; `gamma` and `gae_lambda` are per step, so a training at frame_skip N keeps the
horizons in seconds of one at 10 with gamma^(N/10) and lambda^(N/10)).

The budget is in steps (environment steps summed over the robots), in minutes of wall
time, or both (whichever ends first), counted over all sessions of a resumed training.
Training needs the extra ``pip install 'monopod[train]'`` (stable-baselines3 and the CPU
wheel of torch); a missing extra is one line naming it.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from ..errors import MonopodError, ParameterError, check_int, check_range
from ..terrain_spec import OPTIONS as TERRAIN_OPTIONS
from .curriculum import Curriculum
from .policy import BASES, FORMAT, MODES, OBS_SIZE, LearnedPolicy, load_policy, net_array

ALGORITHMS = ("ppo", "sac")
VALIDATE_SEED0 = 100  # validation grounds: seeds 100, 101, ... (training split)
VALIDATED = "validated"  # OUT/validated/steps-N.npz: every validated policy, with its score
ANCHOR = "anchor.npz"  # OUT/anchor.npz: the starting actor an anchored fine-tuning keeps near
VALIDATE_COLUMNS = ("steps", "wall_s", "survived", "grounds", "sigma_cm", "best")
INSTALL = "pip install 'monopod[train]'"
LOG_COLUMNS = ("steps", "wall_s", "steps_per_s", "episodes", "return_mean", "episode_s_mean",
               "survival", "level", "sigma_cm", "slope_deg", "speed_cm_s", "energy_per_stride_J")
# fields a resumed training must share with the stored one
_SAME_ON_RESUME = ("algorithm", "mode", "seed", "num_envs", "residual_scale", "speed_cm_s",
                   "friction", "max_episode_s", "frame_skip", "healthy_reward",
                   "energy_cost_weight", "lookahead", "lookahead_spacing_cm", "hidden",
                   "sigma_max_cm", "slope_max_deg", "n_levels", "join", "base",
                   "tuned_levers", "anchor", "gamma", "gae_lambda")
# fields a warm start must share with the training it starts from (the network's shape, its
# inputs and what its action means)
CRITIC_WARMUP = 500_000  # a warm start from a policy file: steps of the critic alone
# its action noise where the file does not record the training's (`action_log_std`): 5 %,
# as a residual's; the plain default's 20 % fells a trained policy within 0.2 s
FILE_LOG_STD = -3.0


def _file_log_std(path) -> float:
    """The action noise a warm start from a policy file begins with: the mean log standard
    deviation its training ended with (meta `action_log_std`), else FILE_LOG_STD (an
    unreadable file is refused later, by `_init_source`, naming init_from)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            v = json.loads(str(z["meta"])).get("action_log_std")
        v = float(np.mean(v))
        return v if math.isfinite(v) and -10.0 <= v <= 2.0 else FILE_LOG_STD
    except Exception:  # noqa: BLE001 - any unreadable file: checked with its field later
        return FILE_LOG_STD
_SAME_ON_INIT = ("algorithm", "mode", "frame_skip", "lookahead", "lookahead_spacing_cm",
                 "hidden", "residual_scale", "base", "tuned_levers", "speed_cm_s")


def require_training_extra() -> None:
    """Refuse, in one line, when stable-baselines3 or torch is missing."""
    for mod in ("torch", "stable_baselines3"):
        if importlib.util.find_spec(mod) is None:
            raise MonopodError(f"training needs {mod}: {INSTALL}")


@dataclass(frozen=True)
class TrainConfig:
    """What to train and how long (checked on construction: one ParameterError naming the
    field). Budget: `steps` (1000 to 1e9 environment steps) and/or `minutes` (0 to 10000
    of wall time); at least one."""

    algorithm: str = "ppo"
    mode: str = "residual"
    seed: int = 0
    steps: int | None = None
    minutes: float | None = None
    num_envs: int = 16
    residual_scale: float = 0.25
    speed_cm_s: float = 14.5
    friction: float = 1.0
    max_episode_s: float = 10.0
    frame_skip: int = 10
    healthy_reward: float = 1.0
    energy_cost_weight: float = 0.2
    lookahead: int = 0
    lookahead_spacing_cm: float = 2.9
    hidden: tuple[int, ...] = (64, 64)
    sigma_max_cm: float = 5.0
    slope_max_deg: float = 10.0
    n_levels: int = 20
    join: str = "linear"  # the curriculum's rough grounds: "linear" or "steps" (terrain_spec)
    base: str = "paper"  # the law a residual corrects: "paper" or "tuned"
    tuned_file: str | None = None  # base "tuned": its file (default: control.tuned's default)
    tuned_levers: dict | None = None  # (filled from tuned_file: the scenario-5 levers, JSON)
    init_from: str | None = None  # a training folder (its last checkpoint starts this one),
    # a checkpoint file in one (e.g. its best_checkpoint.zip), or a policy file (.npz)
    critic_warmup: int | None = None  # steps the actor is held while the critic learns
    # (None: 500 000 from a policy file, else 0)
    anchor: float = 0.0  # a warm start's pull toward its starting actor (`_anchor_actor`)
    validate_sigma_cm: float | None = None  # validation grounds' sigma (None: no validation)
    validate_seeds: int = 10
    validate_s: float = 60.0
    validate_every: int = 500_000
    curriculum_window: int = 32
    learning_rate: float = 3e-4
    target_kl: float | None = None  # PPO: stop an update's epochs past this KL (None: never)
    n_steps: int = 256
    batch_size: int = 1024
    n_epochs: int = 5
    gamma: float = 0.99
    gae_lambda: float = 0.95  # PPO's advantage estimate (with gamma: per step, so a training
    # at another frame_skip keeps its horizons in seconds with gamma and lambda to that power)
    log_std_init: float | None = None  # None: -3 residual (action noise 5 %), -1.6 plain (20 %);
    # from a policy file: its training's (`_file_log_std`)
    checkpoint_every: int = 100_000
    log_every: int = 10_000
    out: str = "runs/train"
    resume: bool = False
    progress: bool = False
    command: str = "monopod.learning.train"
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ParameterError("algorithm", self.algorithm, f"must be one of {ALGORITHMS}")
        if self.mode not in MODES:
            raise ParameterError("mode", self.mode, f"must be one of {MODES}")
        check_int("seed", self.seed, 0, 2**31 - 1)
        if self.steps is None and self.minutes is None:
            raise ParameterError("steps", None, "give a budget: steps and/or minutes")
        if self.steps is not None:
            check_int("steps", self.steps, 1000, 10**9)
        if self.minutes is not None:
            check_range("minutes", self.minutes, 0.0, 1e4, lo_open=True, unit="min")
        check_int("num_envs", self.num_envs, 1, 4096)
        check_range("residual_scale", self.residual_scale, 0.0, 1.0, lo_open=True)
        check_range("speed_cm_s", self.speed_cm_s, 0.0, 25.0, unit="cm/s")
        check_range("friction", self.friction, 0.0, math.inf, lo_open=True)
        check_range("max_episode_s", self.max_episode_s, 0.1, 1e4, unit="s")
        check_int("frame_skip", self.frame_skip, 1, 1000)
        check_range("healthy_reward", self.healthy_reward, 0.0, 1e3, unit="1/s")
        check_int("lookahead", self.lookahead, 0, 64)
        check_range("lookahead_spacing_cm", self.lookahead_spacing_cm, 0.1, 290.0, unit="cm")
        check_range("energy_cost_weight", self.energy_cost_weight, 0.0, 1e3, unit="1/J")
        h = tuple(self.hidden)
        if not 1 <= len(h) <= 8:
            raise ParameterError("hidden", self.hidden, "must be 1 to 8 layer widths")
        for w in h:
            check_int("hidden", w, 1, 1024)
        object.__setattr__(self, "hidden", tuple(int(w) for w in h))
        Curriculum(sigma_max_cm=self.sigma_max_cm, slope_max_deg=self.slope_max_deg,
                   n_levels=self.n_levels, window=self.curriculum_window)  # checks them
        TERRAIN_OPTIONS["join"].check(self.join, "join")
        if self.join != "linear" and not (self.n_levels and self.sigma_max_cm):
            raise ParameterError("join", self.join, "has no effect without rough ground (no "
                                 "curriculum, or sigma_max_cm 0); leave it out")
        if self.base not in BASES:
            raise ParameterError("base", self.base, f"must be one of {BASES}")
        if self.base == "tuned":
            if self.mode != "residual":
                raise ParameterError("base", self.base, "applies to the residual mode only "
                                     "(a plain policy corrects no law)")
            from ..control.tuned import tuned_preset

            lev = tuned_preset(self.tuned_file, 5)
            object.__setattr__(self, "tuned_levers", json.loads(json.dumps(asdict(lev))))
        elif self.tuned_file is not None:
            raise ParameterError("tuned_file", self.tuned_file, "applies to a residual on "
                                 "the tuned law only (base 'tuned')")
        if self.init_from is not None and self.resume:
            raise ParameterError("init_from", self.init_from, "starts a new training; a "
                                 "resumed one already holds its network (leave one out)")
        from_file = self.init_from is not None and Path(self.init_from).suffix == ".npz"
        if self.critic_warmup is None:
            object.__setattr__(self, "critic_warmup", CRITIC_WARMUP if from_file else 0)
        check_int("critic_warmup", self.critic_warmup, 0, 10**9)
        check_range("anchor", self.anchor, 0.0, 1e6)
        if self.anchor and (self.algorithm != "ppo" or (self.init_from is None
                                                        and not self.resume)):
            raise ParameterError("anchor", self.anchor, "applies to a PPO warm start only "
                                 "(init_from: it pulls toward the starting actor)")
        if self.validate_sigma_cm is not None:
            check_range("validate_sigma_cm", self.validate_sigma_cm, 0.0, 14.5, unit="cm")
        check_int("validate_seeds", self.validate_seeds, 1, 1000)
        check_range("validate_s", self.validate_s, 0.1, 1e4, unit="s")
        check_int("validate_every", self.validate_every, 1, 10**9)
        check_range("learning_rate", self.learning_rate, 0.0, 1.0, lo_open=True)
        if self.target_kl is not None:
            check_range("target_kl", self.target_kl, 0.0, 10.0, lo_open=True)
            if self.algorithm != "ppo":
                raise ParameterError("target_kl", self.target_kl, "applies to PPO only")
        check_int("n_steps", self.n_steps, 2, 100000)
        check_int("batch_size", self.batch_size, 2, 10**7)
        check_int("n_epochs", self.n_epochs, 1, 1000)
        check_range("gamma", self.gamma, 0.0, 1.0)
        check_range("gae_lambda", self.gae_lambda, 0.0, 1.0)
        if self.log_std_init is None:
            object.__setattr__(self, "log_std_init", _file_log_std(self.init_from) if from_file
                               else -3.0 if self.mode == "residual" else -1.6)
        check_range("log_std_init", self.log_std_init, -10.0, 2.0)
        check_int("checkpoint_every", self.checkpoint_every, 1, 10**9)
        check_int("log_every", self.log_every, 1, 10**9)

    def curriculum(self) -> Curriculum:
        return Curriculum(sigma_max_cm=self.sigma_max_cm, slope_max_deg=self.slope_max_deg,
                          n_levels=self.n_levels, window=self.curriculum_window)

    def stored(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d


@dataclass
class TrainResult:
    out: Path
    policy: Path
    steps: int
    wall_s: float
    level: int
    sigma_cm: float
    slope_deg: float
    stopped_by: str


def _vec_env(tb):
    """`tb` (a TrainingBatch) as a stable-baselines3 VecEnv."""
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnv

    class _Vec(VecEnv):
        def __init__(self):
            super().__init__(tb.n, spaces.Box(-10.0, 10.0, (tb.n_obs,), np.float64),
                             spaces.Box(-1.0, 1.0, (2,), np.float64))
            self._a = None

        def reset(self):
            return tb.reset().astype(np.float32)

        def step_async(self, actions):
            self._a = actions

        def step_wait(self):
            obs, rew, done, infos = tb.step(self._a)
            for inf in infos:
                if "terminal_observation" in inf:
                    inf["terminal_observation"] = inf["terminal_observation"].astype(np.float32)
            return obs.astype(np.float32), rew.astype(np.float32), done, infos

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [getattr(tb, attr_name)] * len(list(self._get_indices(indices)))

        def set_attr(self, attr_name, value, indices=None):
            setattr(tb, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [getattr(tb, method_name)(*args, **kwargs)
                    for _ in self._get_indices(indices)]

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(list(self._get_indices(indices)))

    return _Vec()


def export_policy(model, cfg: TrainConfig, meta_extra: dict, obs_mean, obs_std) -> LearnedPolicy:
    """The model's deterministic policy as a `LearnedPolicy` (no torch needed to run it)."""
    import torch.nn as nn

    pol = model.policy
    if cfg.algorithm == "ppo":
        mods = _actor_modules(pol)
        squash = False
    else:
        mods = [m for m in pol.actor.latent_pi if isinstance(m, nn.Linear)]
        mods.append(pol.actor.mu)
        squash = True
    layers = [(m.weight.detach().cpu().double().numpy(), m.bias.detach().cpu().double().numpy())
              for m in mods]
    net = net_array(layers, obs_mean, obs_std, squash=squash)
    from ..envs.batch import HopperConfig

    hc = HopperConfig(speed_cm_s=cfg.speed_cm_s, frame_skip=cfg.frame_skip)
    meta = {"format": FORMAT, "mode": cfg.mode, "frame_skip": cfg.frame_skip,
            "obs_size": OBS_SIZE + cfg.lookahead, "lookahead": cfg.lookahead,
            "lookahead_spacing_cm": cfg.lookahead_spacing_cm, "speed_cm_s": cfg.speed_cm_s,
            "residual_scale": cfg.residual_scale if cfg.mode == "residual" else 1.0,
            "physics_hash": hc.params.physics_hash(), "algorithm": cfg.algorithm,
            "seed": cfg.seed, "command": cfg.command, "hidden": list(cfg.hidden),
            "friction": cfg.friction, "max_episode_s": cfg.max_episode_s, "join": cfg.join,
            "base": cfg.base, **meta_extra}
    if cfg.algorithm == "ppo":  # (a fine-tuning from this file starts with this noise)
        meta["action_log_std"] = [float(v) for v in pol.log_std.detach().cpu().numpy()]
    if cfg.base == "tuned":
        from ..control.tuned import tuned_source

        meta.update(tuned_levers=cfg.tuned_levers, tuned_file=tuned_source(cfg.tuned_file))
    return LearnedPolicy(net, meta)


def validate(pol: LearnedPolicy, cfg: TrainConfig) -> int:
    """How many of the validation grounds the policy survives (module docstring)."""
    from .evaluate import survived_grounds

    return survived_grounds(pol, sigma_cm=cfg.validate_sigma_cm, join=cfg.join,
                            seeds=validation_seeds(cfg.validate_seeds),
                            duration_s=cfg.validate_s, friction=cfg.friction)


def validated_path(out: Path, steps: int) -> Path:
    """Where a training keeps the policy it validated at `steps` (OUT/validated/)."""
    return out / VALIDATED / f"steps-{steps:010d}.npz"


def validation_record(sigma_cm: float, join: str, n: int, duration_s: float,
                      survived) -> dict:
    """What a policy's meta says of its validation (`validation`): the grounds and the score."""
    return {"sigma_cm": sigma_cm, "join": join,
            "seeds": [VALIDATE_SEED0, VALIDATE_SEED0 + n - 1], "duration_s": duration_s,
            "survived": survived}


def validation_seeds(n: int) -> range:
    """The first `n` validation grounds' seeds (the training split: below the evaluation
    seeds 5000 and up, and apart from the curriculum's grounds)."""
    return range(VALIDATE_SEED0, VALIDATE_SEED0 + n)


def _check_out(cfg: TrainConfig) -> Path:
    from ..io import check_output_dir

    out = check_output_dir("out", cfg.out, ("checkpoint.zip", "state.json", "log.csv",
                                            "policy.npz", "curve.png", "validate.csv",
                                            "best_policy.npz", "best_checkpoint.zip",
                                            ANCHOR))
    st = out / "state.json"
    if st.exists() and not cfg.resume:
        raise ParameterError("out", str(out), "holds a training already: resume it "
                             "(--resume) or choose another folder")
    if cfg.resume:
        if not st.exists() or not (out / "checkpoint.zip").exists():
            raise ParameterError("resume", True, f"{out} holds no checkpoint to resume")
        try:
            old = json.loads(st.read_text())["config"]
        except (OSError, ValueError, KeyError) as e:
            raise ParameterError("out", str(st), f"is not a readable training state ({e})"
                                 ) from None
        _check_same(cfg, old, _SAME_ON_RESUME, "the training being resumed")
    return out


def _check_same(cfg: TrainConfig, old: dict, keys, what: str) -> None:
    """Each of `keys` of cfg equal to the stored config `old`'s (a key stored before it
    existed reads as its default), else one ParameterError naming it."""
    mine = cfg.stored()
    defaults = {f.name: f.default for f in fields(TrainConfig)}
    defaults["hidden"] = list(defaults["hidden"])
    for k in keys:
        if old.get(k, defaults[k]) != mine[k]:
            raise ParameterError(k, mine[k], f"must match {what} ({old.get(k, defaults[k])!r})")


def _init_source(cfg: TrainConfig) -> dict | None:
    """The warm start's state (config, steps, standardization), checked against `cfg`."""
    if cfg.init_from is None:
        return None
    src, ck = _init_checkpoint(cfg.init_from)
    if ck.suffix == ".npz":
        return _init_policy_file(cfg, ck)
    st = src / "state.json"
    if not st.is_file() or not ck.is_file():
        raise ParameterError("init_from", str(cfg.init_from), "must be a training folder "
                             "holding state.json and checkpoint.zip, or a checkpoint file "
                             "in one")
    try:
        prev = json.loads(st.read_text())
        old = prev["config"]
        prev["obs_mean"], prev["obs_std"], prev["steps"]  # noqa: B018 (present)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ParameterError("init_from", str(st), f"is not a readable training state ({e})"
                             ) from None
    if src.resolve() == Path(cfg.out).resolve():
        raise ParameterError("init_from", str(src), "is the training folder itself; name "
                             "another --out")
    _check_same(cfg, old, _SAME_ON_INIT, f"the training it starts from, in {src}")
    best = prev.get("validation_best") or {}
    if ck.name == "best_checkpoint.zip" and "steps" in best:
        prev["steps"] = best["steps"]  # the steps of the checkpoint it starts from
    return prev


def _init_policy_file(cfg: TrainConfig, path: Path) -> dict:
    """A warm start's state from a policy file (module docstring), checked against `cfg`:
    the file itself, the robot, the algorithm, and what shapes the network."""
    from ..envs.batch import HopperConfig
    from .policy import net_parts

    if not path.is_file():
        raise ParameterError("init_from", str(path), "is not a file")
    try:
        pol = load_policy(path)
    except ParameterError as e:
        why = (e.allowed if e.field == "policy"
               else f"is not a usable policy file: its {e.field} {e.allowed}")
        raise ParameterError("init_from", str(path), why) from None
    pol.check_robot(HopperConfig(speed_cm_s=cfg.speed_cm_s).params)
    if cfg.algorithm != "ppo":
        raise ParameterError("algorithm", cfg.algorithm, "a policy file starts a PPO "
                             "training only (its network is the actor of PPO's policy)")
    old = dict(pol.meta)
    # a plain actor maps an observation to an action whatever the rate it is asked at, so a
    # file may be fine-tuned at another action rate (a residual's rate is the law's, 1 kHz)
    keys = [k for k in _SAME_ON_INIT
            if not (k in ("residual_scale", "frame_skip") and cfg.mode == "plain")]
    _check_same(cfg, old, keys, f"the policy it starts from, {path}")
    _, mean, std, _ = net_parts(pol.net)
    return {"config": old, "obs_mean": mean.tolist(), "obs_std": std.tolist(),
            "steps": int(old.get("steps", 0)), "policy": pol}


def _sigma_reached(src: Path, init: dict) -> float:
    """The curriculum's sigma [cm] of the warm start's source at the steps it starts from
    (its training log's last row by then; without a log, its final level; a policy file's:
    the level its meta records)."""
    if "policy" in init:
        return float((init["config"].get("curriculum") or {}).get("sigma_cm", 0.0))
    rows = [r for r in read_log(src / "log.csv") if r["steps"] <= init["steps"]]
    if rows:
        return float(rows[-1]["sigma_cm"])
    old = init["config"]
    n = old.get("n_levels", 0)
    return old.get("sigma_max_cm", 0.0) * init["curriculum"]["level"] / n if n else 0.0


def _init_checkpoint(init_from) -> tuple[Path, Path]:
    """(the training folder, the checkpoint file) a warm start names."""
    p = Path(init_from)
    return (p.parent, p) if p.suffix in (".zip", ".npz") else (p, p / "checkpoint.zip")


def _write_json(path: Path, data: dict) -> None:
    from ..io import atomic_write

    text = json.dumps(data, indent=1, default=float) + "\n"
    atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def plot_curve(log_csv, path, frame_skip: int = 10) -> Path:
    """The learning curve (return, survival and the curriculum's sigma against steps of
    frame_skip ms)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_log(log_csv)
    fig, ax = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    if rows:
        s = np.array([r["steps"] for r in rows]) / 1e6
        ax[0].plot(s, [r["return_mean"] for r in rows])
        ax[1].plot(s, [r["survival"] for r in rows])
        ax[2].plot(s, [r["sigma_cm"] for r in rows], label="sigma [cm]")
        ax[2].plot(s, [r["slope_deg"] for r in rows], label="slope [deg]")
        ax[2].legend(loc="upper left")
    ax[0].set_ylabel("episode return")
    ax[1].set_ylabel("survival (time limit reached)")
    ax[1].set_ylim(-0.05, 1.05)
    ax[2].set_ylabel("curriculum's ground")
    ax[2].set_xlabel(f"environment steps [millions] ({frame_skip} ms each)")
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    from ..io import atomic_write

    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=90))
    plt.close(fig)
    return Path(path)


def read_log(log_csv) -> list[dict]:
    p = Path(log_csv)
    if not p.exists():
        return []
    with open(p, newline="") as f:
        return [{k: float(v) if v not in ("", "nan") else math.nan for k, v in r.items()}
                for r in csv.DictReader(f)]


def train(cfg: TrainConfig) -> TrainResult:
    """Train (module docstring); returns where the policy and the log are."""
    out = _check_out(cfg)
    require_training_extra()
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from .batch import TrainingBatch, obs_stats

    torch.set_num_threads(1)
    state_path = out / "state.json"
    ckpt = out / "checkpoint.zip"
    log_path = out / "log.csv"
    cur = cfg.curriculum()
    prev = json.loads(state_path.read_text()) if cfg.resume else None
    init = _init_source(cfg)
    best = None  # the best validation so far: {"steps", "survived", "grounds"}
    # where the network started (kept through resumes of a fine-tuning)
    src_dir, src_ckpt = _init_checkpoint(cfg.init_from) if init else (None, None)
    init_meta = ({"folder": str(src_dir), "checkpoint": src_ckpt.name,
                  "steps": int(init["steps"]),
                  "command": init["config"].get("command")} if init
                 else (prev or {}).get("init_from"))
    if init and "policy" in init:
        init_meta = {"policy": str(src_ckpt), "net_sha256": init["config"].get("net_sha256"),
                     "steps": int(init["steps"]), "command": init["config"].get("command"),
                     "critic_warmup": cfg.critic_warmup}
    if prev:
        for k in ("level", "history"):
            setattr(cur, k, prev["curriculum"][k])
        mean, std = np.array(prev["obs_mean"]), np.array(prev["obs_std"])
        steps0, wall0, sessions = int(prev["steps"]), float(prev["wall_s"]), prev["sessions"]
        best = prev.get("validation_best")
    elif init:
        mean, std = np.array(init["obs_mean"]), np.array(init["obs_std"])
        steps0, wall0, sessions = 0, 0.0, 0
        cur.level = cur.level_for(_sigma_reached(src_dir, init))
    else:
        mean, std = obs_stats({"speed_cm_s": cfg.speed_cm_s, "friction": cfg.friction,
                               "frame_skip": cfg.frame_skip}, seed=cfg.seed,
                              lookahead=cfg.lookahead)
        steps0, wall0, sessions = 0, 0.0, 0
    from .policy import _tuned_levers

    tuned = _tuned_levers(cfg.tuned_levers) if cfg.base == "tuned" else None
    # each session draws new grounds (a resumed session does not replay the first's)
    tb = TrainingBatch(cfg.num_envs, mode=cfg.mode, residual_scale=cfg.residual_scale,
                       curriculum=cur, seed=cfg.seed + 7919 * sessions, obs_mean=mean,
                       obs_std=std, speed_cm_s=cfg.speed_cm_s, friction=cfg.friction,
                       max_episode_s=cfg.max_episode_s, frame_skip=cfg.frame_skip,
                       healthy_reward=cfg.healthy_reward,
                       energy_cost_weight=cfg.energy_cost_weight, lookahead=cfg.lookahead,
                       lookahead_spacing_cm=cfg.lookahead_spacing_cm, join=cfg.join,
                       base=cfg.base, tuned=tuned)
    venv = _vec_env(tb)
    if prev:
        model = (PPO if cfg.algorithm == "ppo" else SAC).load(str(ckpt), env=venv,
                                                              device="cpu")
        model.num_timesteps = steps0
        rows = [r for r in read_log(log_path) if r["steps"] <= steps0]
        _rewrite_log(log_path, rows)
        val_path = out / "validate.csv"
        for f in (out / VALIDATED).glob("steps-*.npz"):  # validated after the checkpoint
            if int(f.stem.split("-")[1]) > steps0:
                f.unlink()
        if val_path.exists():
            _rewrite_csv(val_path, [r for r in read_log(val_path) if r["steps"] <= steps0],
                         VALIDATE_COLUMNS, ("steps", "survived", "grounds", "best"))
    else:
        pk = {"net_arch": list(cfg.hidden), "activation_fn": torch.nn.Tanh,
              "log_std_init": cfg.log_std_init}
        if cfg.algorithm == "ppo":
            pk["net_arch"] = {"pi": list(cfg.hidden), "vf": list(cfg.hidden)}
            model = PPO("MlpPolicy", venv, learning_rate=cfg.learning_rate, n_steps=cfg.n_steps,
                        batch_size=cfg.batch_size, n_epochs=cfg.n_epochs, gamma=cfg.gamma,
                        gae_lambda=cfg.gae_lambda, clip_range=0.2, ent_coef=0.0, seed=cfg.seed,
                        target_kl=cfg.target_kl,
                        policy_kwargs=pk, device="cpu", verbose=0)
        else:
            model = SAC("MlpPolicy", venv, learning_rate=cfg.learning_rate, gamma=cfg.gamma,
                        batch_size=256, learning_starts=min(5000, cfg.steps or 5000),
                        buffer_size=300_000, seed=cfg.seed, policy_kwargs=pk, device="cpu",
                        verbose=0)
        if init and "policy" in init:  # the actor only (module docstring)
            _load_actor(model.policy, init["policy"])
        elif init:  # the network and its action noise (and the optimizer's moments)
            model.set_parameters(str(src_ckpt),
                                 exact_match=True, device="cpu")
        if cfg.anchor:  # the starting actor, kept for the pull (and a resume's)
            export_policy(model, cfg, {"steps": 0}, mean, std).save(out / ANCHOR)
        _rewrite_log(log_path, [])
        if cfg.validate_sigma_cm is not None:
            _rewrite_csv(out / "validate.csv", [], VALIDATE_COLUMNS, ())
    if cfg.anchor:
        _anchor_actor(model, load_policy(out / ANCHOR), cfg.anchor, cfg.batch_size, cfg.seed)
    t_start = time.perf_counter()
    deadline = None if cfg.minutes is None else cfg.minutes * 60.0 - wall0
    target = cfg.steps
    bar = None
    if cfg.progress:
        from tqdm import tqdm

        total = target if target is not None else int(cfg.minutes * 60)
        bar = tqdm(total=total, initial=min(steps0, total) if target else int(wall0),
                   unit="step" if target else "s", desc="training", leave=False)

    def current_policy(steps: int) -> tuple[LearnedPolicy, float]:
        """The model's deterministic policy now, its meta saying when (and the wall time)."""
        wall = wall0 + time.perf_counter() - t_start
        extra = {"steps": steps, "wall_s": round(wall, 1),
                 "curriculum": {"level": cur.level, "n_levels": cur.n_levels,
                                "sigma_cm": cur.sigma_cm, "slope_deg": cur.slope_deg}}
        if init_meta:
            extra["init_from"] = init_meta
        return export_policy(model, cfg, extra, mean, std), wall

    def save_model(path: Path) -> None:  # atomically: a kill leaves the older file whole
        tmp = path.with_name(f".{path.stem}.tmp.zip")
        model.save(str(tmp))
        os.replace(tmp, path)

    def save_all(steps: int, stopped: str | None = None) -> LearnedPolicy:
        save_model(ckpt)
        pol, wall = current_policy(steps)
        pol.save(out / "policy.npz")
        _write_json(state_path, {"config": cfg.stored(), "steps": steps, "wall_s": wall,
                                 "sessions": sessions + 1, "curriculum": cur.to_dict(),
                                 "obs_mean": mean.tolist(), "obs_std": std.tolist(),
                                 "stopped_by": stopped, "init_from": init_meta,
                                 "validation_best": info.get("best")})
        plot_curve(log_path, out / "curve.png", cfg.frame_skip)
        return pol

    recent: list[dict] = []
    info = {"stopped_by": "steps", "last_ckpt": steps0, "last_log": steps0,
            "log_t": time.perf_counter(), "log_steps": steps0, "last_val": steps0,
            "best": best}

    def validate_now(steps: int) -> None:
        pol, wall = current_policy(steps)
        ok = validate(pol, cfg)
        b = info["best"]
        better = b is None or ok > b["survived"]
        val = validation_record(cfg.validate_sigma_cm, cfg.join, cfg.validate_seeds,
                                cfg.validate_s, ok)
        scored = LearnedPolicy(pol.net, {**pol.meta, "validation": val})
        scored.save(validated_path(out, steps))  # a soup's ingredients (learning.soup)
        if better:
            info["best"] = {"steps": steps, "survived": ok, "grounds": cfg.validate_seeds}
            scored.save(out / "best_policy.npz")
            save_model(out / "best_checkpoint.zip")
        with open(out / "validate.csv", "a", newline="") as f:
            csv.DictWriter(f, VALIDATE_COLUMNS).writerow(
                {"steps": steps, "wall_s": round(wall, 2), "survived": ok,
                 "grounds": cfg.validate_seeds, "sigma_cm": cfg.validate_sigma_cm,
                 "best": int(better)})

    def log_row(steps: int) -> None:
        recent.extend(tb.pop_completed())
        del recent[:-64]
        now = time.perf_counter()
        fps = (steps - info["log_steps"]) / max(now - info["log_t"], 1e-9)
        info["log_t"], info["log_steps"] = now, steps

        def m(k):
            v = [r[k] for r in recent if r[k] is not None]
            return float(np.mean(v)) if v else math.nan

        row = {"steps": steps, "wall_s": round(wall0 + now - t_start, 2),
               "steps_per_s": round(fps, 1), "episodes": tb.episodes, "return_mean": m("r"),
               "episode_s_mean": m("duration_s"),
               "survival": float(np.mean([r["survived"] for r in recent])) if recent
               else math.nan,
               "level": cur.level, "sigma_cm": cur.sigma_cm, "slope_deg": cur.slope_deg,
               "speed_cm_s": m("speed_cm_s"), "energy_per_stride_J": m("energy_per_stride_J")}
        with open(log_path, "a", newline="") as f:
            csv.DictWriter(f, LOG_COLUMNS).writerow(row)

    class _CB(BaseCallback):
        def _on_training_start(self) -> None:
            _hold_actor(self.model, self.model.num_timesteps < cfg.critic_warmup)

        def _on_rollout_start(self) -> None:  # (the updates follow each rollout)
            _hold_actor(self.model, self.model.num_timesteps < cfg.critic_warmup)

        def _on_step(self) -> bool:
            steps = self.model.num_timesteps
            el = time.perf_counter() - t_start
            if bar is not None:
                bar.n = min(steps, bar.total) if target else min(int(wall0 + el), bar.total)
                bar.set_postfix(sigma=f"{cur.sigma_cm:.2f}cm", lvl=cur.level, refresh=False)
                bar.refresh()
            if cfg.algorithm == "sac" and steps - info["last_log"] >= cfg.log_every:
                info["last_log"] = steps
                log_row(steps)
            if (cfg.validate_sigma_cm is not None
                    and steps - info["last_val"] >= cfg.validate_every):
                info["last_val"] = steps
                validate_now(steps)
            if steps - info["last_ckpt"] >= cfg.checkpoint_every:
                info["last_ckpt"] = steps
                save_all(steps)
            if deadline is not None and el >= deadline:
                info["stopped_by"] = "minutes"
                return False
            return True

        def _on_rollout_end(self) -> None:
            if cfg.algorithm == "ppo":
                log_row(self.model.num_timesteps)

    remaining = (target - steps0) if target is not None else 10**12
    if remaining > 0 and (deadline is None or deadline > 0):
        model.learn(total_timesteps=remaining, callback=_CB(), reset_num_timesteps=False,
                    progress_bar=False)
    elif deadline is not None and deadline <= 0:
        info["stopped_by"] = "minutes"
    steps = int(model.num_timesteps)
    if bar is not None:
        bar.close()
    if cfg.validate_sigma_cm is not None and steps > info["last_val"]:
        validate_now(steps)  # the last policy is a candidate too
    save_all(steps, info["stopped_by"])
    return TrainResult(out, out / "policy.npz", steps, wall0 + time.perf_counter() - t_start,
                       cur.level, cur.sigma_cm, cur.slope_deg, info["stopped_by"])


def _actor_modules(pol) -> list:
    """The actor of PPO's policy `pol`: its policy layers and action head (the policy file's
    network)."""
    import torch.nn as nn

    return [m for m in pol.mlp_extractor.policy_net if isinstance(m, nn.Linear)] + [
        pol.action_net]


def _load_actor(policy, pol: LearnedPolicy) -> None:
    """The policy file's network into the actor of PPO's `policy` (shapes checked by
    `_init_policy_file`)."""
    import torch

    from .policy import net_parts

    layers, _, _, _ = net_parts(pol.net)
    mods = _actor_modules(policy)
    with torch.no_grad():
        for m, (w, b) in zip(mods, layers, strict=True):
            m.weight.copy_(torch.as_tensor(w, dtype=m.weight.dtype))
            m.bias.copy_(torch.as_tensor(b, dtype=m.bias.dtype))


def _anchor_actor(model, ref: LearnedPolicy, weight: float, batch: int, seed: int) -> None:
    """Pull PPO's actor toward the actor `ref` it started from: every optimizer step adds
    the gradient of `weight` times the KL divergence of the starting actor's action
    distribution from the actor's, at the actor's noise (the mean over `batch` observations
    drawn from the rollout being learned from), to PPO's (a behaviour-cloning term on the
    states the policy visits now; KL-regularized fine-tuning). A held actor gets none."""
    import copy

    import torch

    pol, opt = model.policy, model.policy.optimizer
    start = copy.deepcopy(pol)  # PPO's own network, frozen, holding the starting actor
    _load_actor(start, ref)
    start.requires_grad_(False)
    step, rng = opt.step, np.random.default_rng(seed)

    def anchored_step(*a, **k):
        if pol.log_std.requires_grad:
            buf = model.rollout_buffer.observations
            obs = buf.reshape(-1, buf.shape[-1])
            obs = torch.as_tensor(obs[rng.integers(0, len(obs), batch)], dtype=torch.float32)
            with torch.no_grad():
                target = start.get_distribution(obs).distribution.mean
                var = torch.exp(2.0 * pol.log_std)
            mu = pol.get_distribution(obs).distribution.mean
            kl = (((mu - target) ** 2) / (2.0 * var)).sum(-1).mean()
            (weight * kl).backward()
        return step(*a, **k)

    opt.step = anchored_step


def _hold_actor(model, hold: bool) -> None:
    """Hold PPO's actor and its action noise fixed (no gradient: the optimizer skips them)
    while the critic learns alone, or release them."""
    if not hasattr(model.policy, "mlp_extractor"):
        return  # (SAC: no warm-up)
    params = [p for m in _actor_modules(model.policy) for p in m.parameters()]
    params.append(model.policy.log_std)
    for p in params:
        p.requires_grad_(not hold)


def _rewrite_log(path: Path, rows: list[dict]) -> None:
    _rewrite_csv(path, rows, LOG_COLUMNS, ("steps", "episodes", "level"))


def _rewrite_csv(path: Path, rows: list[dict], columns, ints) -> None:
    from ..io import atomic_write

    def write(tmp):
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, columns)
            w.writeheader()
            for r in rows:
                w.writerow({k: (int(r[k]) if k in ints else r[k]) for k in columns})

    atomic_write(path, write)


__all__ = ["ALGORITHMS", "TrainConfig", "TrainResult", "train", "export_policy", "plot_curve",
           "read_log", "require_training_extra", "validate", "validated_path",
           "validation_record", "validation_seeds", "VALIDATE_SEED0"]
