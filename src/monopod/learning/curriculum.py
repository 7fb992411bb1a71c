"""The terrain curriculum: rough ground's sigma and the slope rise as the policy succeeds.

Levels 0..n_levels; level k trains on sigma_k = sigma_max_cm * k / n_levels and slopes up
to +-slope_max_deg * k / n_levels. Each episode draws its ground at its level: sigma
uniform in [sigma_k / 2, sigma_k] and the slope uniform in [-slope_k, slope_k] (a new rough
ground each episode, from a training seed, >= `TRAIN_SEED_MIN`, so that evaluation seeds
below it are never seen). The level rises once `window` episodes at it have survived
their time limit in at least a fraction `up` of them, and falls when fewer than `down` did
(Rudin et al. 2021's game-inspired curriculum, with survival as the game's score). With
n_levels = 0 there is no curriculum: flat ground throughout.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import check_int, check_range

TRAIN_SEED_MIN = 1_000_000  # training grounds' seeds; evaluation uses seeds below


@dataclass
class Curriculum:
    sigma_max_cm: float = 5.0
    slope_max_deg: float = 10.0
    n_levels: int = 20
    window: int = 32
    up: float = 0.8
    down: float = 0.4
    level: int = 0
    history: list = field(default_factory=list)  # survived flags at the current level

    def __post_init__(self) -> None:
        check_range("sigma_max_cm", self.sigma_max_cm, 0.0, 14.5, unit="cm")
        check_range("slope_max_deg", self.slope_max_deg, 0.0, 45.0, unit="deg")
        for name, lo, hi in (("n_levels", 0, 1000), ("window", 1, 100000),
                             ("level", 0, self.n_levels)):
            check_int(name, getattr(self, name), lo, hi)
        check_range("up", self.up, 0.0, 1.0)
        check_range("down", self.down, 0.0, self.up)

    @property
    def sigma_cm(self) -> float:
        return self.sigma_max_cm * self.level / self.n_levels if self.n_levels else 0.0

    @property
    def slope_deg(self) -> float:
        return self.slope_max_deg * self.level / self.n_levels if self.n_levels else 0.0

    def draw(self, rng: np.random.Generator) -> tuple[float, float, int]:
        """(sigma [cm], slope [deg], terrain seed) of a new episode at the current level."""
        s = self.sigma_cm * rng.uniform(0.5, 1.0) if self.sigma_cm > 0 else 0.0
        sl = self.slope_deg * rng.uniform(-1.0, 1.0) if self.slope_deg > 0 else 0.0
        return float(s), float(sl), int(rng.integers(TRAIN_SEED_MIN, 2**31 - 1))

    def level_for(self, sigma_cm: float) -> int:
        """The highest level whose sigma is at most sigma_cm (a warm start continues at the
        ground its source had reached, not on flat ground again)."""
        if not self.n_levels or self.sigma_max_cm <= 0.0:
            return 0
        return int(min(max(math.floor(sigma_cm / self.sigma_max_cm * self.n_levels + 1e-9),
                           0), self.n_levels))

    def record(self, survived: bool, level: int) -> int:
        """Count an episode that started at `level`; returns the change of level (-1, 0, 1)."""
        if level != self.level or not self.n_levels:
            return 0
        self.history.append(bool(survived))
        if len(self.history) < self.window:
            return 0
        rate = float(np.mean(self.history[-self.window:]))
        move = 1 if rate >= self.up and self.level < self.n_levels else (
            -1 if rate < self.down and self.level > 0 else 0)
        if move:
            self.level += move
            self.history = []
        else:
            self.history = self.history[-self.window:]
        return move

    @property
    def survival(self) -> float:
        h = self.history[-self.window:]
        return float(np.mean(h)) if h else float("nan")

    def to_dict(self) -> dict:
        return asdict(self)
