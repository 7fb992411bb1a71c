"""monopod: simulate, optimize and control a planar series-elastic monopod hopper."""

from __future__ import annotations

from . import terrain
from .errors import MonopodError, ParameterError
from .model import Monopod
from .params import RobotParams, Units

__all__ = ["Monopod", "MonopodError", "ParameterError", "RobotParams", "Units", "terrain"]
__version__ = "0.1.0"
