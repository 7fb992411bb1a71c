"""Off-line energy-optimal periodic gaits (docs/gaits.md): optimizer, gait files, library."""

from __future__ import annotations

from .floquet import (
    ApexSection,
    FloquetResult,
    PoincareMapError,
    gait_floquet,
    monodromy,
    poincare_map,
)
from .gait import (
    FORMAT,
    FORMAT_VERSION,
    Gait,
    GaitFileError,
    PhaseSamples,
    gait_motor_command,
    load_gait,
    save_gait,
)
from .optimize import GaitOptimizationError, GaitOptions, optimize_gait

__all__ = [
    "ApexSection",
    "FloquetResult",
    "PoincareMapError",
    "gait_floquet",
    "monodromy",
    "poincare_map",
    "FORMAT",
    "FORMAT_VERSION",
    "Gait",
    "GaitFileError",
    "GaitOptimizationError",
    "GaitOptions",
    "PhaseSamples",
    "gait_motor_command",
    "load_gait",
    "optimize_gait",
    "save_gait",
]
