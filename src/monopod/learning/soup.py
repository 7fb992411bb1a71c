"""A weight average of fine-tuned policies ("model soup": Wortsman et al., "Model soups:
averaging weights of multiple fine-tuned models improves accuracy without increasing
inference time", ICML 2022; along one run it is Izmailov et al.'s stochastic weight
averaging, 2018).

Why. PPO's policy at the edge of what it can hold (steps of sigma 4.06 cm) swings from one
validation to the next: one checkpoint survives 30 of 40 validation grounds, the next 2,
although their weights differ by a few tenths of a per cent. Fine-tunings of one network
(`TrainConfig.init_from`) stay in one basin, and the average of their weights sits nearer
its middle than any one of them (docs/learning.md, "A soup of the fine-tunings").

- `average_policies(policies)`: the mean of the networks' weights. Only policies that share
  everything the network's inputs and outputs mean can be averaged: the layer sizes, the
  observation's standardization (a fine-tuning keeps its source's), and the `SAME` meta
  keys; anything else is one ParameterError naming the ingredient and the field.
- `greedy_soup(policies, score)`: the ingredients in order of their own score, each kept if
  the average with it scores at least as well as without (the paper's greedy soup); the
  score is a validation on the training split (`evaluate.survived_grounds`), never on the
  evaluation seeds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..errors import ParameterError
from .policy import LearnedPolicy

# what the network's inputs and outputs mean: ingredients must agree on all of it
SAME = ("mode", "frame_skip", "obs_size", "lookahead", "lookahead_spacing_cm",
        "residual_scale", "speed_cm_s", "physics_hash", "algorithm", "base", "tuned_levers",
        "hidden")
# per-training facts that a soup does not have as one value (kept per ingredient instead)
_OWN = ("net_sha256", "validation", "steps", "wall_s", "seed", "curriculum", "init_from",
        "action_log_std", "command", "soup")


def _header(pol: LearnedPolicy) -> int:
    """How many leading numbers of the policy's network array are its layout (the layer
    count, the squash flag, the sizes) and the observation's standardization
    (`policy.net_array`)."""
    return 2 + len(pol.sizes) + 2 * pol.sizes[0]


def ingredient(pol: LearnedPolicy) -> dict:
    """What a soup records of one ingredient."""
    m = pol.meta
    return {"file": pol.path, "net_sha256": m.get("net_sha256"), "steps": m.get("steps"),
            "seed": m.get("seed"), "command": m.get("command"),
            "validation": m.get("validation")}


def average_policies(policies: Sequence[LearnedPolicy], *, command: str | None = None,
                     validation: dict | None = None) -> LearnedPolicy:
    """The weight average of `policies` (module docstring), its meta recording every
    ingredient (file, network hash, steps, seed, command, validation) under ``soup``."""
    pols = list(policies)
    if len(pols) < 2:
        raise ParameterError("policies", len(pols), "a soup needs at least 2 policies")
    first = pols[0]
    h = _header(first)
    for i, p in enumerate(pols[1:], start=1):
        name = f"policy {p.path or i + 1}"
        for k in SAME:
            if p.meta.get(k) != first.meta.get(k):
                raise ParameterError(f"{name}: meta.{k}", p.meta.get(k),
                                     f"must equal the first policy's ({first.meta.get(k)!r}): "
                                     "only fine-tunings of one network can be averaged")
        if p.net.shape != first.net.shape or not np.array_equal(p.net[:h], first.net[:h]):
            raise ParameterError(f"{name}: net", "layout and observation standardization",
                                 "must equal the first policy's: only fine-tunings of one "
                                 "network (`init_from`) can be averaged")
    net = np.mean([p.net for p in pols], axis=0)
    net[:h] = first.net[:h]  # exactly the shared layout (the mean of equal numbers may round)
    meta = {k: v for k, v in first.meta.items() if k not in _OWN}
    meta["soup"] = {"ingredients": [ingredient(p) for p in pols],
                    "method": "uniform weight average (model soup)"}
    if command is not None:
        meta["command"] = command
    if validation is not None:
        meta["validation"] = validation
    return LearnedPolicy(net, meta)


def greedy_soup(policies: Sequence[LearnedPolicy], score: Callable[[LearnedPolicy], float],
                *, echo: Callable[[str], None] | None = None
                ) -> tuple[list[int], float, list[float]]:
    """The greedy soup's ingredients (indices into `policies`), its score and every
    ingredient's own score. Ties in the ingredients' order keep the given order."""
    say = echo or (lambda s: None)
    pols = list(policies)
    if not pols:
        raise ParameterError("policies", 0, "a soup needs at least 1 policy")
    own = []
    for i, p in enumerate(pols):
        own.append(score(p))
        say(f"  ingredient {i + 1} ({p.path or 'policy'}): {own[-1]:g}")
    order = sorted(range(len(pols)), key=lambda i: -own[i])
    chosen, best = [order[0]], own[order[0]]
    for i in order[1:]:
        s = score(average_policies([pols[j] for j in chosen + [i]]))
        keep = s >= best
        say(f"  + ingredient {i + 1}: {s:g} against {best:g}: "
            + ("kept" if keep else "left out"))
        if keep:
            chosen.append(i)
            best = s
    return chosen, best, own


__all__ = ["SAME", "average_policies", "greedy_soup", "ingredient"]
