"""monopod: simulate, optimize and control a planar series-elastic monopod hopper."""

from __future__ import annotations

from . import terrain
from .errors import MonopodError, ParameterError
from .model import Monopod
from .params import RobotParams, Units
from .simulator import SimulationResult, State, simulate

__all__ = [
    "Monopod",
    "MonopodError",
    "ParameterError",
    "RobotParams",
    "SimulationResult",
    "State",
    "Units",
    "simulate",
    "terrain",
]
__version__ = "0.1.0"
