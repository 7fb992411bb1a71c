"""The simulator's controller interface (zero-order hold at a fixed control rate).

A controller sees, at each control tick, the time, joint and body state q, q', the motor
positions u and the contact phase (0 flight, 1 stance): the paper's only "sensor" besides
encoders. It answers with a command held until the next tick:

- force level (``actuation="force"``): cmd[0:2] = commanded joint torque/force; the ideal SEA
  force loop drives the motors so that the actuators deliver exactly that (needs b > 0);
- force level, ramped (``actuation="force-ramp"``): the same loop, with its reference running
  linearly from the last command to this one over the interval (one interval of delay;
  the delivered torque is continuous, as from an inner loop faster than the control rate);
- force or motor (``actuation="force-or-motor"``): force level, except for a joint j whose
  cmd[2 + j] > 0 in an interval: its motor then holds the velocity that delivers cmd[j] at
  the interval's start and the spring and damper carry the force from there (what a law asks
  where a held force would make the motor follow a compressing spring and push back at
  every tick);
- motor level (``actuation="motor"``): cmd[0:2] = motor positions u, cmd[2:4] = motor
  velocities u' held over the tick (open-loop replay of a gait).

`CompiledController` runs inside the compiled simulation loop (no Python call per tick or
step). `PythonController` wraps any Python callable (one call per tick, slower).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import carray, cfunc

from .._inner import inner_njit
from ..errors import ParameterError
from .core import CONTROLLER_SIG

ACTUATIONS = ("force", "force-ramp", "force-or-motor", "motor")  # what a command is
FORCE_ACTUATIONS = ("force", "force-ramp", "force-or-motor")  # a torque, whatever the hold
# what a law's configuration picks (force or motor is asked tick by tick by a law's own
# lever: the tuned law's level motor hold)
LAW_ACTUATIONS = tuple(a for a in ACTUATIONS if a != "force-or-motor")


def _check_actuation(actuation: str) -> str:
    if actuation not in ACTUATIONS:
        raise ParameterError("actuation", actuation, f"must be one of {ACTUATIONS}")
    return actuation


@dataclass
class CompiledController:
    """A numba-compiled control law `step(t, q, qd, u, phase, params, state, cmd)`.

    `params` and `state` are float64 arrays the law reads and updates (its memory between
    ticks); `state` is copied at the start of each run so runs are independent.
    """

    step: Callable
    params: np.ndarray
    state: np.ndarray
    actuation: str = "force"
    name: str = "compiled"
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check_actuation(self.actuation)
        self.params = np.ascontiguousarray(self.params, dtype=np.float64)
        self.state = np.ascontiguousarray(self.state, dtype=np.float64)
        if self.params.ndim != 1 or self.state.ndim != 1:
            raise ParameterError("controller.params", self.params.shape, "must be 1-D arrays")
        if self.params.size == 0:
            self.params = np.zeros(1)
        if self.state.size == 0:
            self.state = np.zeros(1)


@dataclass
class PythonController:
    """A Python callable `fn(t, q, qd, u, phase) -> cmd` (2 torques, or 4 motor values)."""

    fn: Callable
    actuation: str = "force"
    name: str = "python"
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check_actuation(self.actuation)


@inner_njit(cache=True)
def _hold_motors(t, q, qd, u, phase, params, state, cmd):
    cmd[0] = params[0]
    cmd[1] = params[1]
    cmd[2] = 0.0
    cmd[3] = 0.0


@inner_njit(cache=True)
def _external(t, q, qd, u, phase, params, state, cmd):
    for i in range(4):
        cmd[i] = params[i]


def passive(u=(0.0, 0.0)) -> CompiledController:
    """Motors held still at u: a passive spring-mass hopper."""
    return CompiledController(
        _hold_motors,
        np.asarray(u, float),
        np.zeros(1),
        "motor",
        "passive",
        {"u": list(map(float, u))},
    )


_CALLBACKS: dict = {}


def controller_callback(step: Callable):
    """The C callback through which the compiled loop calls an @njit control law `step`
    (compiled once per law and process; the loop itself is cached on disk)."""
    cb = _CALLBACKS.get(step)
    if cb is None:

        def call(t, qp, qdp, up, phase, pp, n_params, sp, n_state, cp):
            step(t, carray(qp, 5), carray(qdp, 5), carray(up, 2), phase, carray(pp, n_params),
                 carray(sp, n_state), carray(cp, 4))  # fmt: skip

        cb = _CALLBACKS[step] = cfunc(CONTROLLER_SIG)(call)
    return cb
