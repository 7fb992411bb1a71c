"""Controllers: Raibert's classic hopper (baseline) and, block by block, the paper's
(trajectory, feedforward, feedback, modifier, regulator; wired in `paper`, the five
scenarios of Table I in `scenarios`)."""

from .paper import PaperConfig, paper_controller, replay_decisions
from .raibert import raibert_hopper
from .scenarios import PRESETS, run_scenario, scenario, scenario_floquet

__all__ = ["PRESETS", "PaperConfig", "paper_controller", "raibert_hopper", "replay_decisions",
           "run_scenario", "scenario", "scenario_floquet"]
