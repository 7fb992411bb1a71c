"""`monopod train`: train a policy on `monopod/Hopper-v0` (PPO or SAC, stable-baselines3) with
a terrain curriculum, plain or residual on the paper's (or the tuned) controller
(docs/learning.md).

Writes OUT/checkpoint.zip, OUT/state.json, OUT/log.csv, OUT/policy.npz and OUT/curve.png
as it goes; `--resume` continues a killed or finished training in OUT. Needs the extra
``pip install 'monopod[train]'``.
"""

from __future__ import annotations

import argparse
import sys

from ..terrain_spec import JOINS
from ._args import int_type, range_type


def cmd_train(a) -> int:
    from ..learning.train import TrainConfig, require_training_extra, train

    command = _command(a)
    cfg = TrainConfig(algorithm=a.algorithm, mode=a.mode, seed=a.seed, steps=a.steps,
                      minutes=a.minutes, num_envs=a.num_envs, residual_scale=a.residual_scale,
                      speed_cm_s=a.speed, friction=a.friction, max_episode_s=a.episode_s,
                      sigma_max_cm=a.sigma_max_cm, slope_max_deg=a.slope_max_deg,
                      n_levels=0 if a.no_curriculum else a.levels, join=a.join,
                      base=a.base, tuned_file=a.tuned_file,
                      checkpoint_every=a.checkpoint_every, log_std_init=a.log_std_init,
                      healthy_reward=a.healthy_reward, energy_cost_weight=a.energy_cost_weight,
                      gamma=a.gamma, gae_lambda=a.gae_lambda, frame_skip=a.frame_skip,
                      lookahead=a.lookahead, learning_rate=a.learning_rate,
                      target_kl=a.target_kl,
                      lookahead_spacing_cm=a.lookahead_spacing_cm,
                      out=a.out, resume=a.resume, init_from=a.init_from,
                      critic_warmup=a.critic_warmup, anchor=a.anchor,
                      validate_sigma_cm=a.validate_sigma_cm, validate_seeds=a.validate_seeds,
                      validate_s=a.validate_s, validate_every=a.validate_every,
                      progress=a.progress if a.progress is not None else sys.stderr.isatty(),
                      command=command)
    require_training_extra()
    from ..learning.train import _check_out, _init_source

    _check_out(cfg)
    _init_source(cfg)
    on = "" if cfg.base == "paper" else " on the tuned law"
    if cfg.base == "tuned":
        from ..control.tuned import tuned_source

        on += f" (file {tuned_source(cfg.tuned_file)})"
    print(f"monopod train: {cfg.algorithm.upper()} {cfg.mode}{on}, seed {cfg.seed}, "
          f"{cfg.num_envs} robots, budget "
          + " or ".join(x for x in (f"{cfg.steps} steps" if cfg.steps else "",
                                    f"{cfg.minutes:g} min" if cfg.minutes else "") if x)
          + f", into {cfg.out}" + (" (resumed)" if cfg.resume else "")
          + (f", starting from {cfg.init_from}" if cfg.init_from else ""), flush=True)
    res = train(cfg)
    print(f"  {res.steps} steps in {res.wall_s:.0f} s (stopped by the {res.stopped_by} "
          f"budget); curriculum level {res.level}: sigma {res.sigma_cm:.2f} cm, slope "
          f"+-{res.slope_deg:.1f} deg")
    print(f"wrote {res.policy}, {res.out / 'log.csv'}, {res.out / 'curve.png'}, "
          f"{res.out / 'checkpoint.zip'}")
    if cfg.validate_sigma_cm is not None:
        import json

        b = json.loads((res.out / "state.json").read_text()).get("validation_best")
        if b:
            print(f"  best validation: {b['survived']} of {b['grounds']} grounds at sigma "
                  f"{cfg.validate_sigma_cm:g} cm ({cfg.join}), {cfg.validate_s:g} s, at "
                  f"{b['steps']} steps: {res.out / 'best_policy.npz'}")
    return 0


def _command(a) -> str:
    """The training's options as one `monopod train` command (stored in the policy)."""
    parts = ["monopod train", f"--algorithm {a.algorithm}", f"--mode {a.mode}",
             f"--seed {a.seed}"]
    for opt, v in (("--steps", a.steps), ("--minutes", a.minutes),
                   ("--num-envs", a.num_envs), ("--residual-scale", a.residual_scale),
                   ("--speed", a.speed), ("--friction", a.friction),
                   ("--episode-s", a.episode_s), ("--sigma-max-cm", a.sigma_max_cm),
                   ("--slope-max-deg", a.slope_max_deg), ("--levels", a.levels),
                   ("--healthy-reward", a.healthy_reward),
                   ("--energy-cost", a.energy_cost_weight), ("--gamma", a.gamma),
                   ("--gae-lambda", a.gae_lambda), ("--frame-skip", a.frame_skip),
                   ("--lookahead", a.lookahead),
                   ("--lookahead-spacing-cm", a.lookahead_spacing_cm),
                   ("--log-std-init", a.log_std_init),
                   ("--validate-sigma-cm", a.validate_sigma_cm),
                   ("--learning-rate", a.learning_rate), ("--target-kl", a.target_kl)):
        if v is not None:
            parts.append(f"{opt} {v:g}")
    parts.append(f"--join {a.join}")
    if a.base != "paper":
        parts.append(f"--base {a.base}")
    if a.tuned_file is not None:
        parts.append(f"--tuned-file {a.tuned_file}")
    if a.no_curriculum:
        parts.append("--no-curriculum")
    if a.validate_sigma_cm is not None:
        parts.append(f"--validate-seeds {a.validate_seeds} --validate-s {a.validate_s:g} "
                     f"--validate-every {a.validate_every}")
    if a.init_from is not None:
        parts.append(f"--init-from {a.init_from}")
    if a.critic_warmup is not None:
        parts.append(f"--critic-warmup {a.critic_warmup}")
    if a.anchor:
        parts.append(f"--anchor {a.anchor:g}")
    parts.append(f"--out {a.out}")
    return " ".join(parts)


def add_validation_args(sp, what: str, *, seeds: int, seconds: float) -> None:
    """The validation grounds' options (`monopod train`, `monopod soup`)."""
    sp.add_argument("--validate-sigma-cm", type=range_type("--validate-sigma-cm", 0, 14.5,
                                                           "cm"), default=None,
                    help=f"{what} (default: no validation)")
    sp.add_argument("--validate-seeds", type=int_type("--validate-seeds", 1, 1000),
                    default=seeds, help=f"validation grounds, seeds 100 and up (default "
                    f"{seeds})")
    sp.add_argument("--validate-s", type=range_type("--validate-s", 0.1, 1e4, "s"),
                    default=seconds, help=f"each validation run's length [s] (default "
                    f"{seconds:g})")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `monopod train`."""
    sp = subparsers.add_parser(
        "train", help="train a learned controller (PPO/SAC) with a terrain curriculum",
        description="Train a policy on monopod/Hopper-v0 (force level, 10 ms steps) with "
        "stable-baselines3, the robots in one compiled batch, rough ground's sigma and the "
        "slope rising as the policy survives (curriculum). residual: the action corrects "
        "the paper's scenario-5 law running at 1 kHz; plain: the action is the torque. "
        "Checkpoints, a CSV log, the exported policy (runs without torch) and a "
        "learning-curve plot go into OUT; --resume continues there. Needs "
        "pip install 'monopod[train]'.")
    sp.add_argument("--algorithm", default="ppo", choices=["ppo", "sac"],
                    help="stable-baselines3 algorithm (default ppo)")
    sp.add_argument("--mode", default="residual", choices=["residual", "plain"],
                    help="residual: correct the paper's law; plain: the torque itself "
                    "(default residual)")
    sp.add_argument("--base", default="paper", choices=["paper", "tuned"],
                    help="residual: the law the action corrects, the paper's or the tuned "
                    "controller's scenario-5 law (default paper)")
    sp.add_argument("--tuned-file", default=None, metavar="PATH",
                    help="--base tuned: the tuned file whose scenario-5 levers run under "
                    "the residual (a path or a packaged name; default the default tuned "
                    "file)")
    sp.add_argument("--seed", type=int_type("--seed", 0, 2**31 - 1), default=0)
    sp.add_argument("--steps", type=int_type("--steps", 1000, 10**9), default=None,
                    help="budget in environment steps over all robots (1000 to 1e9)")
    sp.add_argument("--minutes", type=range_type("--minutes", 0, 1e4, "min", lo_open=True),
                    default=None, help="budget in minutes of wall time (with --steps: "
                    "whichever ends first)")
    sp.add_argument("--num-envs", type=int_type("--num-envs", 1, 4096), default=16,
                    help="robots stepped together (default 16)")
    sp.add_argument("--residual-scale", type=range_type("--residual-scale", 0, 1, "",
                                                        lo_open=True), default=0.25,
                    help="residual: action 1 = this fraction of the robot's limits "
                    "(default 0.25)")
    sp.add_argument("--speed", type=range_type("--speed", 0, 25, "cm/s"), default=14.5,
                    metavar="CM_S", help="desired speed [cm/s] (default 14.5)")
    sp.add_argument("--friction", type=range_type("--friction", 0, float("inf"), "",
                                                  lo_open=True), default=1.0, metavar="MU")
    sp.add_argument("--episode-s", type=range_type("--episode-s", 0.1, 1e4, "s"), default=10.0,
                    help="training episodes' time limit [s] (default 10)")
    sp.add_argument("--sigma-max-cm", type=range_type("--sigma-max-cm", 0, 14.5, "cm"),
                    default=5.0, help="curriculum's top rough sigma [cm] (default 5)")
    sp.add_argument("--slope-max-deg", type=range_type("--slope-max-deg", 0, 45, "deg"),
                    default=10.0, help="curriculum's top slope [deg] (default 10)")
    sp.add_argument("--levels", type=int_type("--levels", 1, 1000), default=20,
                    help="curriculum levels (default 20)")
    sp.add_argument("--join", choices=list(JOINS), default="linear",
                    help="how the curriculum's rough grounds join their samples: linear "
                    "(straight segments) or steps (level treads, 1 mm risers) (default linear)")
    sp.add_argument("--healthy-reward", type=range_type("--healthy-reward", 0, 1e3, "1/s"),
                    default=1.0, help="reward per second up (default 1, the environment's)")
    sp.add_argument("--energy-cost", dest="energy_cost_weight",
                    type=range_type("--energy-cost", 0, 1e3, "1/J"), default=0.2,
                    help="cost per joule of positive motor work (default 0.2, the "
                    "environment's)")
    sp.add_argument("--lookahead", type=int_type("--lookahead", 0, 64), default=0,
                    help="terrain heights ahead of the foot in the observation (default 0)")
    sp.add_argument("--lookahead-spacing-cm", type=range_type("--lookahead-spacing-cm", 0.1,
                                                              290, "cm"), default=2.9,
                    help="their spacing [cm] (default 2.9)")
    sp.add_argument("--gamma", type=range_type("--gamma", 0, 1), default=0.99,
                    help="discount per step (default 0.99: at 10 ms a horizon of about 1 s)")
    sp.add_argument("--gae-lambda", type=range_type("--gae-lambda", 0, 1), default=0.95,
                    help="PPO's advantage estimate's lambda per step (default 0.95)")
    sp.add_argument("--frame-skip", type=int_type("--frame-skip", 1, 1000), default=10,
                    help="1 ms control ticks per action (default 10: 100 actions per "
                    "second; a policy file may be fine-tuned at another)")
    sp.add_argument("--learning-rate", type=range_type("--learning-rate", 0, 1, "",
                                                       lo_open=True), default=3e-4,
                    help="Adam's step size (default 3e-4; a fine-tuning may want less)")
    sp.add_argument("--target-kl", type=range_type("--target-kl", 0, 10, "", lo_open=True),
                    default=None, help="PPO: end an update's epochs once the policy moved "
                    "this far (KL divergence; default: no limit)")
    sp.add_argument("--log-std-init", type=range_type("--log-std-init", -10, 2), default=None,
                    help="initial log standard deviation of the action noise (default -3 "
                    "residual, -1.6 plain)")
    sp.add_argument("--no-curriculum", action="store_true", help="flat ground throughout")
    sp.add_argument("--checkpoint-every", type=int_type("--checkpoint-every", 1, 10**9),
                    default=100_000, help="steps between checkpoints (default 100000)")
    sp.add_argument("--out", default="runs/train", help="training folder")
    sp.add_argument("--resume", action="store_true", help="continue the training in OUT")
    add_validation_args(sp, "validate the policy on fixed grounds of this sigma (the "
                        "training's join) and keep the best as OUT/best_policy.npz",
                        seeds=10, seconds=60.0)
    sp.add_argument("--validate-every", type=int_type("--validate-every", 1, 10**9),
                    default=500_000, help="steps between validations (default 500000)")
    sp.add_argument("--init-from", default=None, metavar="FOLDER|FILE",
                    help="start a new training from another training folder's last "
                    "checkpoint, a checkpoint file in one (e.g. its best_checkpoint.zip), or "
                    "a policy file (.npz, e.g. a shipped one; PPO): fine-tuning under this "
                    "command's episode length, curriculum and reward; the network's shape "
                    "must match")
    sp.add_argument("--critic-warmup", type=int_type("--critic-warmup", 0, 10**9),
                    default=None, metavar="STEPS",
                    help="steps the critic learns alone, the actor held (default 500000 "
                    "from a policy file, which holds no critic; 0 from a checkpoint)")
    sp.add_argument("--anchor", type=range_type("--anchor", 0, 1e6), default=0.0,
                    metavar="WEIGHT",
                    help="with --init-from: pull the actor toward the one it started from, "
                    "this weight times their actions' KL divergence added to PPO's loss "
                    "at every update (default 0: none)")
    sp.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress bar (default: on in a terminal)")
    sp.set_defaults(func=cmd_train)
    return sp
