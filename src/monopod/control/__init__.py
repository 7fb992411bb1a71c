"""Controllers: Raibert's classic hopper (baseline) and, block by block, the paper's
(trajectory, feedforward, feedback, modifier, regulator; wired in `paper`). Table I's five
scenarios, which assemble these blocks into runs, are `monopod.scenarios`."""

from .paper import PaperConfig, paper_controller, replay_decisions
from .raibert import raibert_hopper

__all__ = ["PaperConfig", "paper_controller", "raibert_hopper", "replay_decisions"]
