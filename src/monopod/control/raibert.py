"""Raibert's three-part hopping controller (thrust, foot placement, attitude), force level.

A baseline: the simplest controller that keeps the monopod hopping at a forward speed, used
by the main job and the benchmarks before (and besides) the paper's controller. In stance
the leg actuator emulates its spring (plus a thrust while the leg extends) and the hip
servoes the body pitch; in flight the hip places the foot by Raibert's law
x_f = x' T_s / 2 + k (x' - v_des) and the leg holds its rest length.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..simulator.controller import CompiledController

# parameter layout
(R_VDES, R_K, R_TS, R_KP_A, R_KD_A, R_KP_PHI, R_KD_PHI, R_THRUST, R_KP_L, R_KD_L, R_KLEG,
 R_GRIP) = range(12)  # fmt: skip


@njit(cache=True)
def raibert_step(t, q, qd, u, phase, prm, state, cmd):
    phi, alpha, l = q[2], q[3], q[4]
    if phase == 1:
        cmd[1] = prm[R_KLEG] * (1.0 - l)
        if qd[4] > 0.0:
            cmd[1] += prm[R_THRUST]
        # the hip torque pushes the foot sideways by about tau / l: servo the pitch only as
        # hard as the leg's load lets the foot grip (a fraction R_GRIP of friction)
        cmd[0] = prm[R_KP_PHI] * phi + prm[R_KD_PHI] * qd[2]
        if prm[R_GRIP] < math.inf:
            lim = prm[R_GRIP] * max(cmd[1], 0.0) * l
            cmd[0] = min(max(cmd[0], -lim), lim)
    else:
        xf = 0.5 * qd[0] * prm[R_TS] + prm[R_K] * (qd[0] - prm[R_VDES])
        s = min(max(xf / l, -0.9), 0.9)
        alpha_des = math.asin(s) - phi
        cmd[0] = prm[R_KP_A] * (alpha_des - alpha) - prm[R_KD_A] * qd[3]
        cmd[1] = prm[R_KP_L] * (1.0 - l) - prm[R_KD_L] * qd[4]
    cmd[2] = 0.0
    cmd[3] = 0.0


def raibert_hopper(
    speed: float = 0.1,
    *,
    k: float = 0.3,
    stance_time: float = 0.8,
    thrust: float = 0.15,
    kp_hip: float = 3.0,
    kd_hip: float = 0.3,
    kp_pitch: float = 8.0,
    kd_pitch: float = 0.8,
    kp_leg: float = 20.0,
    kd_leg: float = 0.8,
    k_leg: float = 15.0,
    grip: float = 0.5,
) -> CompiledController:
    """Raibert hopper at a target forward speed (normalized units).

    grip: the stance hip torque is limited to grip * (leg force) * l, so that the tangential
    force it asks of the foot stays near grip times the normal force (a foot on rubber,
    mu = 1, slips above about 1); grip = inf: no limit (the law before friction mattered)."""
    prm = np.array(
        [speed, k, stance_time, kp_hip, kd_hip, kp_pitch, kd_pitch, thrust, kp_leg, kd_leg, k_leg,
         grip]  # fmt: skip
    )
    info = {"speed": speed, "k": k, "stance_time": stance_time, "thrust": thrust, "grip": grip}
    return CompiledController(raibert_step, prm, np.zeros(1), "force", "raibert", info)
