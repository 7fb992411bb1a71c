"""Compiled kernels of the Gymnasium environment: the held command and a batch step.

The environment drives the simulator's own compiled loop (`simulator.core.run_chunk`): per
environment step, every robot of a batch advances `n_ticks` control ticks of 1 ms with the
action held, in one compiled call for the whole batch. The batch step calls the loop through
its address (`chunk`, a `core.KernelAddress`), so that its compile does not optimize the
whole simulator again, and the loop's code is the one `simulate` compiled and cached. The
controller the loop calls is `held_command`, whose parameters the kernel sets from the
action at the start of the step:

- force level (mode 0): cmd = (hip torque, leg force), constant over the step;
- motor level (mode 1): the motor positions ramp linearly from where they stand at the step's
  start to the commanded ones at its end (cmd = positions on the ramp and its velocity), so
  the motors move continuously: no jump, no impulsive work.

Held-command parameters (a row of `cprm`): mode, cmd0, cmd1, velocity0, velocity1, t0.
"""

from __future__ import annotations

from collections import namedtuple
from pathlib import Path

import numpy as np
from numba import njit

from .. import _jitcache
from .. import terrain as tr
from .._inner import inner_njit
from ..model import _generated as _gen
from ..model._generated import com, foot
from ..simulator import core

# the batch step links the simulator's loop: its cache follows everything the loop inlines
_jitcache.guard(__file__, core.__file__, *_jitcache.GUARDS[str(Path(core.__file__).resolve())],
                tr.__file__, _gen.__file__)

H_MODE, H_C0, H_C1, H_V0, H_V1, H_T0 = range(6)
N_HELD = 6
# the observation's columns (their names: batch.OBS_NAMES): the hip's height above the
# terrain, pitch, hip angle and leg length (q[2:5]), q', the motor positions u, the contact
# phase, then the terrain lookahead's samples
OB_HEIGHT, OB_Q, OB_QD, OB_U, OB_PHASE, OB_LOOK = 0, 1, 4, 9, 11, 12
STATUS_INACTIVE = -1


@inner_njit(cache=True)
def held_command(t, q, qd, u, phase, prm, state, cmd):
    """The action held over an environment step (module docstring)."""
    if prm[H_MODE] == 0.0:
        cmd[0] = prm[H_C0]
        cmd[1] = prm[H_C1]
        cmd[2] = 0.0
        cmd[3] = 0.0
    else:
        s = t - prm[H_T0]
        cmd[0] = prm[H_C0] + prm[H_V0] * s
        cmd[1] = prm[H_C1] + prm[H_V1] * s
        cmd[2] = prm[H_V0]
        cmd[3] = prm[H_V1]


# per-step outputs of each robot (a row of OUT)
(O_REWARD, O_TERM, O_TRUNC, O_R_SPEED, O_R_ENERGY, O_R_ALIVE, O_DUR, O_SPEED_CM, O_WORK_J,
 O_K0) = range(10)  # fmt: skip
N_OUT = 10
# reward weights and unit factors (the array `wts`)
W_SPEED, W_VDES_CM, W_VSCALE_CM, W_ENERGY, W_ALIVE, W_TIME_S, W_SPEED_CM, W_ENERGY_J = range(8)
N_WTS = 8
STATUS_BAD_ACTION = -2


# the batch's constants (one argument): the robot's parameters, the loop's options (layout
# O_*), control ticks per environment step and per episode, the action's scale, the reward's
# weights (W_*), the terrain lookahead of the observation (samples, their spacing)
Env = namedtuple("Env", ["p", "opts", "n_ticks", "n_max", "scale", "wts", "n_look", "dx_look"])
# every robot's ground, concatenated: robot i's breakpoints are XS[OFF[i]:OFF[i + 1]]
Grounds = namedtuple("Grounds", ["XS", "ZS", "OFF", "TAN"])
# the per-robot arrays (row i: robot i): the state z and the episode's start, the run state,
# the command, the held command's parameters and memory, the log and event log of a step, the
# outputs (O_*), the observation, the centre of mass's x, its x and the positive work at the
# step's start, the loop's status, the step's touch-downs and apexes
Robots = namedtuple("Robots", [
    "Z", "Z0", "IST", "FST", "CMD", "CPRM", "CST", "LOG", "EVT", "EVK", "EVZ", "EVI", "OUT",
    "OBS", "XCOM", "XPREV", "WPREV", "status", "n_td",
])  # fmt: skip


@njit(cache=True)
def batch_step(ctrl, chunk, action, fresh, active, env, gr, r):
    """One environment step of every active robot i: `n_ticks` control ticks (fewer at the
    time limit n_max) of the simulator's loop with its action held, then its observation,
    reward and ending into OBS and OUT (the O_* columns).

    fresh: a new step (clear the step's event buffer, set the held command from action[i],
    clipped to [-1, 1] and scaled by `scale`); otherwise resume the robots whose step
    stopped to grow the event buffers. status[i]: run_chunk's status (STATUS_INACTIVE if not
    stepped, STATUS_BAD_ACTION for a non-finite action); n_td[i]: touch-downs and apexes
    among the step's events (what the strides' bookkeeping reads)."""
    for i in range(r.Z.shape[0]):
        step_one(i, ctrl, chunk, action, fresh, active, env, gr, r)


@njit(cache=True)
def _ground(i, gr):
    """Robot i's ground (simulator layout.Ground)."""
    a, b = gr.OFF[i], gr.OFF[i + 1]
    return core.Ground(gr.XS[a:b], gr.ZS[a:b], gr.TAN[i])


@njit(cache=True, inline="always")
def chunk_bundles(i, env, gr, r):
    """Robot i's bundles for the simulator's loop (run_chunk's c, model, run); from Python
    too, where `core.KernelAddress` takes the loop's argument types from them."""
    model = core.Model(env.p, env.opts, _ground(i, gr))
    run = core.Run(r.IST[i], r.FST[i], r.CMD[i], core.EventLog(r.EVT[i], r.EVK[i], r.EVZ[i],
                                                               r.EVI[i]))  # fmt: skip
    return core.Ctrl(r.CPRM[i], r.CST[i]), model, run


@inner_njit(cache=True)
def step_one(i, ctrl, chunk, action, fresh, active, env, gr, r):
    """Robot i's part of `batch_step`."""
    opts, wts, scale, n_ticks, n_max = env.opts, env.wts, env.scale, env.n_ticks, env.n_max
    Z, IST, FST, OUT, cprm, status = r.Z, r.IST, r.FST, r.OUT, r.CPRM, r.status
    dt = opts[core.O_DT]
    motor = opts[core.O_ACT] == core.MOTOR
    if not active[i]:
        status[i] = STATUS_INACTIVE
        if fresh:
            for j in range(O_K0):
                OUT[i, j] = 0.0
        return
    if fresh:
        a0 = action[i, 0]
        a1 = action[i, 1]
        if not (np.isfinite(a0) and np.isfinite(a1)):
            status[i] = STATUS_BAD_ACTION
            return
        k0 = IST[i, core.S_TICK]
        OUT[i, O_K0] = k0
        IST[i, core.S_NEV] = 0
        a0 = min(max(a0, -1.0), 1.0)
        a1 = min(max(a1, -1.0), 1.0)
        if motor:
            T = (min(k0 + n_ticks, n_max) - k0) * dt
            cprm[i, H_MODE] = 1.0
            cprm[i, H_C0] = Z[i, core.IU]
            cprm[i, H_C1] = Z[i, core.IU + 1]
            cprm[i, H_V0] = (a0 * scale[0] - Z[i, core.IU]) / T
            cprm[i, H_V1] = (a1 * scale[1] - Z[i, core.IU + 1]) / T
            cprm[i, H_T0] = k0 * dt
        else:
            cprm[i, H_MODE] = 0.0
            cprm[i, H_C0] = a0 * scale[0]
            cprm[i, H_C1] = a1 * scale[1]
    k0 = int(OUT[i, O_K0])
    kend = min(k0 + n_ticks, n_max)
    c, model, run = chunk_bundles(i, env, gr, r)
    status[i] = chunk(ctrl, c, Z[i], kend, model, run, r.LOG[i], k0)
    n = 0
    for k in range(IST[i, core.S_NEV]):
        if r.EVK[i, k] == core.K_TOUCHDOWN or r.EVK[i, k] == core.K_APEX:
            n += 1
    r.n_td[i] = n
    if status[i] != core.STATUS_OK:
        return  # resumed after the buffers grow
    observe_one(i, env, gr, r)
    XCOM, XPREV, WPREV = r.XCOM, r.XPREV, r.WPREV
    failed = IST[i, core.S_FAIL] != 0
    t1 = FST[i, core.F_TFAIL] if failed else IST[i, core.S_TICK] * dt
    dur = t1 - k0 * dt
    dur_s = dur * wts[W_TIME_S]
    w = Z[i, core.W_POS_A] + Z[i, core.W_POS_L]
    dw = (w - WPREV[i]) * wts[W_ENERGY_J]
    v_cm = (XCOM[i] - XPREV[i]) / dur * wts[W_SPEED_CM] if dur > 0.0 else 0.0
    r_speed = wts[W_SPEED] * dur_s * (1.0 - abs(v_cm - wts[W_VDES_CM]) / wts[W_VSCALE_CM])
    r_energy = -wts[W_ENERGY] * dw
    r_alive = wts[W_ALIVE] * dur_s
    OUT[i, O_REWARD] = r_speed + r_energy + r_alive
    OUT[i, O_TERM] = 1.0 if failed else 0.0
    OUT[i, O_TRUNC] = 1.0 if (not failed and IST[i, core.S_TICK] >= n_max) else 0.0
    OUT[i, O_R_SPEED] = r_speed
    OUT[i, O_R_ENERGY] = r_energy
    OUT[i, O_R_ALIVE] = r_alive
    OUT[i, O_DUR] = dur
    OUT[i, O_SPEED_CM] = v_cm
    OUT[i, O_WORK_J] = dw
    XPREV[i] = XCOM[i]
    WPREV[i] = w


@inner_njit(cache=True)
def observe_one(i, env, gr, r):
    """Robot i's observation into OBS[i] (layout in `monopod.envs.hopper`) and its centre of
    mass's x into XCOM[i] (normalized)."""
    p, n_look, dx_look, OBS = env.p, env.n_look, env.dx_look, r.OBS
    v = np.empty(2)
    xs, zs, tan = _ground(i, gr)
    z = r.Z[i]
    q = z[core.IQ : core.IQ + 5]
    h_hip = tr.height(z[core.IQ], xs, zs, tan)
    OBS[i, OB_HEIGHT] = z[core.IQ + 1] - h_hip
    for j in range(3):
        OBS[i, OB_Q + j] = z[core.IQ + 2 + j]
    for j in range(5):
        OBS[i, OB_QD + j] = z[core.IQD + j]
    OBS[i, OB_U] = z[core.IU]
    OBS[i, OB_U + 1] = z[core.IU + 1]
    OBS[i, OB_PHASE] = 0.0 if r.IST[i, core.S_CONTACT] == core.FLIGHT else 1.0
    if n_look > 0:
        foot(q, p, v)
        for j in range(n_look):
            OBS[i, OB_LOOK + j] = tr.height(v[0] + j * dx_look, xs, zs, tan) - h_hip
    com(q, p, v)
    r.XCOM[i] = v[0]


@njit(cache=True)
def batch_observe(env, gr, r):
    """The observation of every robot (`observe_one`)."""
    for i in range(r.Z.shape[0]):
        observe_one(i, env, gr, r)


@njit(cache=True)
def reset_one(i, z, env, gr, r):
    """Start robot i from state z in flight: the simulator's run state as `simulate` sets it
    up, its observation; returns the foot's gap above the terrain (a negative gap leaves
    the robot unchanged: the caller refuses the state)."""
    v = np.empty(2)
    foot(z[core.IQ : core.IQ + 5], env.p, v)
    xs, zs, tan = _ground(i, gr)
    gap = v[1] - tr.height(v[0], xs, zs, tan)
    if not gap >= 0.0:
        return gap
    Z, CMD, cprm, OUT = r.Z, r.CMD, r.CPRM, r.OUT
    for k in range(z.shape[0]):
        Z[i, k] = z[k]
        r.Z0[i, k] = z[k]
    core.reset_run_state(r.IST[i], r.FST[i], env.opts[core.O_DT])
    for k in range(CMD.shape[1]):
        CMD[i, k] = 0.0
    for k in range(cprm.shape[1]):
        cprm[i, k] = 0.0
    for k in range(O_K0):
        OUT[i, k] = 0.0
    observe_one(i, env, gr, r)
    r.XPREV[i] = r.XCOM[i]
    r.WPREV[i] = Z[i, core.W_POS_A] + Z[i, core.W_POS_L]
    return gap


@njit(cache=True)
def add_heights(x, xs, zs, out):
    """out[k] += the profile (xs, zs) at x[k] (`terrain.height`, no slope)."""
    for k in range(x.shape[0]):
        out[k] += tr.height(x[k], xs, zs, 0.0)
