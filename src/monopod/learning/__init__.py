"""Learned controllers of the monopod: training (stable-baselines3), the shipped policy and
its evaluation beside the paper's controller (docs/learning.md).

    from monopod.learning import TrainConfig, train, load_policy
    res = train(TrainConfig(mode="residual", steps=200_000, seed=0, out="runs/train"))
    pol = load_policy(res.policy)          # or load_policy(): the shipped policy
    ctl = pol.controller(terrain, duration=...)   # the compiled law, for `simulate`

Running a policy needs numpy and numba only; training needs ``pip install
'monopod[train]'`` (stable-baselines3, the CPU wheel of torch).
"""

from __future__ import annotations

import importlib

_LAZY = {
    "TrainConfig": "train", "TrainResult": "train", "train": "train", "ALGORITHMS": "train",
    "plot_curve": "train", "read_log": "train",
    "LearnedPolicy": "policy", "load_policy": "policy", "learned_policy": "policy",
    "shipped_policy_path": "policy", "MODES": "policy",
    "Curriculum": "curriculum", "TrainingBatch": "batch",
    "run_learned": "evaluate", "survival_sweep": "evaluate",
}
__all__ = list(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(name)
