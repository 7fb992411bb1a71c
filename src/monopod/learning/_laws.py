"""Compiled laws of the learned controllers: the residual held command, the MLP forward pass
and the learned control law that runs inside the simulator's 1 kHz loop.

- `residual_command`: the environment's held command (`envs._kernels.held_command`, force
  level) added to the paper's law (`control.paper.paper_step`), which runs at every 1 ms
  tick inside the loop; its parameters are the held command's (the first `N_HELD`) followed
  by the paper law's, its state the paper law's. With a zero action it is the paper's
  controller exactly (tested against `run_scenario(5, ...)`).
- `mlp_forward`: a small tanh multilayer perceptron on a flat float64 array (layout in
  `net_layout`), the policy's deterministic action. A numba loop: it runs inside the
  compiled control loop with no call back into Python (an ONNX or torch session cannot),
  at about a microsecond per evaluation for the shipped 12-64-64-2 network.
- `residual_tuned_command`: the same on the tuned controller's law
  (`control.tuned.tuned_step`, its parameters carrying each robot's terrain map).
- `learned_step`: the law `simulate` runs (`monopod scenario 5 --controller learned`):
  every `skip` ticks it builds the environment's observation (hip height over the terrain
  it carries in its parameters, q without x, q', u, the contact phase, and the terrain
  lookahead's heights ahead of the foot when the policy has one), normalizes it, runs
  the network and holds the action; in residual mode it adds the held correction to the
  paper's law at every tick, as in training; `learned_tuned_step` adds it to the tuned
  law's (a residual trained on it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import _jitcache
from .. import params as _params
from .. import terrain as tr
from ..control import feedback as _fb
from ..control import feedforward as _ff
from ..control import modifier as _mod
from ..control import paper as _paper
from ..control import regulator as _reg
from ..control import trajectory as _trj
from ..control import tuned as _tuned
from ..control.paper import paper_step
from ..control.tuned import tuned_step
from ..envs import _kernels as _ek
from ..envs._kernels import H_C0, H_C1, N_HELD
from ..model import _generated as _gen
from ..model import dynamics as _dyn
from ..model._generated import foot
from ..simulator import layout as _sim_layout

# the laws inline the paper's blocks, the held command and the model: their cache goes
# with any of those sources
_jitcache.guard(__file__, *(m.__file__ for m in (_fb, _ff, _mod, _paper, _reg, _trj, _ek,
                                                 _gen, _dyn, _params, tr, _tuned,
                                                 _sim_layout)))

# learned_step's parameter header (the array `prm`)
(L_SKIP, L_RESIDUAL, L_SCALE0, L_SCALE1, L_NET, L_NNET, L_TER, L_NTER, L_PAPER, L_NPAPER,
 L_ROBOT, L_NLOOK, L_DXLOOK, L_LEVELSKIP, L_LEVELSPAN, L_LEVELTAN, L_LEVELRISE,
 ) = range(17)  # fmt: skip
N_LHEAD = 17
# learned_step's state: tick counter, held command (2), the tick of the next decision, then
# the base law's state
LS_TICK, LS_CMD, LS_NEXT = 0, 1, 3
N_LSTATE = 4
# network array header: n_layers, output squash (0: linear, 1: tanh), then n_layers + 1
# sizes; then mean, std (n_in each), then per layer W (n_out x n_in, row-major) and b (n_out)
MAX_WIDTH = 1024


@njit(cache=True)
def residual_command(t, q, qd, u, phase, prm, state, cmd):
    """The paper's law plus the action held over the environment step (module docstring)."""
    paper_step(t, q, qd, u, phase, prm[N_HELD:], state, cmd)
    cmd[0] += prm[H_C0]
    cmd[1] += prm[H_C1]


@njit(cache=True)
def residual_tuned_command(t, q, qd, u, phase, prm, state, cmd):
    """The tuned law plus the action held over the environment step."""
    tuned_step(t, q, qd, u, phase, prm[N_HELD:], state, cmd)
    _add_held(prm[H_C0], prm[H_C1], state, cmd)


@njit(cache=True)
def _add_held(c0, c1, tuned_state, cmd):
    """cmd += the held correction, and the tuned law's observer told the torque it applies
    (its input: the command with the correction)."""
    cmd[0] += c0
    cmd[1] += c1
    tuned_state[_tuned.S_TAUP] = cmd[0]
    tuned_state[_tuned.S_TAUP + 1] = cmd[1]


@njit(cache=True)
def mlp_forward(net, x, out):
    """out = the network's action for observation x (normalized by the network's mean and
    std, clipped to +-10; tanh hidden layers; a linear (PPO's mean) or tanh (SAC's squashed
    mean) output, clipped to [-1, 1])."""
    n_layers = int(net[0])
    squash = net[1] > 0.0
    n_in = int(net[2])
    off = 2 + n_layers + 1
    a = np.empty(MAX_WIDTH)
    b = np.empty(MAX_WIDTH)
    for j in range(n_in):
        v = (x[j] - net[off + j]) / net[off + n_in + j]
        a[j] = min(max(v, -10.0), 10.0)
    off += 2 * n_in
    for layer in range(n_layers):
        ni = int(net[2 + layer])
        no = int(net[3 + layer])
        w0 = off
        b0 = off + no * ni
        for r in range(no):
            s = net[b0 + r]
            for c in range(ni):
                s += net[w0 + r * ni + c] * a[c]
            b[r] = math.tanh(s) if (layer < n_layers - 1 or squash) else s
        off = b0 + no
        for r in range(no):
            a[r] = b[r]
    n_out = int(net[2 + n_layers])
    for r in range(n_out):
        out[r] = min(max(a[r], -1.0), 1.0)


@njit(cache=True)
def observe(q, qd, u, phase, xs, zs, tan, obs):
    """The environment's observation (`envs._kernels.observe_one`, no terrain lookahead)
    from what a control law receives, with the terrain it carries."""
    obs[_ek.OB_HEIGHT] = q[1] - tr.height(q[0], xs, zs, tan)
    for j in range(3):
        obs[_ek.OB_Q + j] = q[2 + j]
    for j in range(5):
        obs[_ek.OB_QD + j] = qd[j]
    obs[_ek.OB_U] = u[0]
    obs[_ek.OB_U + 1] = u[1]
    obs[_ek.OB_PHASE] = 0.0 if phase == 0 else 1.0


@njit(cache=True)
def _policy_tick(q, qd, u, phase, prm, state):
    """At each decision tick: the observation, the network, the action held (state[LS_CMD])
    until the next decision, `skip` ticks on, or `level_skip` where the ground around the
    foot is level (`level_frame_skip`)."""
    k = int(state[LS_TICK])
    if k >= state[LS_NEXT]:
        net = prm[int(prm[L_NET]):int(prm[L_NET]) + int(prm[L_NNET])]
        t0 = int(prm[L_TER])
        n = int(prm[L_NTER])
        tan = prm[t0]
        xs = prm[t0 + 1:t0 + 1 + n]
        zs = prm[t0 + 1 + n:t0 + 1 + 2 * n]
        n_look = int(prm[L_NLOOK])
        obs = np.empty(_ek.OB_LOOK + n_look)
        observe(q, qd, u, phase, xs, zs, tan, obs)
        v = np.empty(2)
        if n_look > 0 or prm[L_LEVELSKIP] > 0.0:  # (both read the ground from the foot)
            foot(q, prm[int(prm[L_ROBOT]):], v)
        hold = prm[L_SKIP]
        if prm[L_LEVELSKIP] > 0.0 and _tuned.level_between(
                v[0] - prm[L_LEVELSPAN], v[0] + prm[L_LEVELSPAN], v[0], xs, zs, tan,
                prm[L_LEVELTAN], prm[L_LEVELRISE]):
            hold = prm[L_LEVELSKIP]
        state[LS_NEXT] = k + hold
        if n_look > 0:  # as envs._kernels.observe_one
            h_hip = tr.height(q[0], xs, zs, tan)
            dx = prm[L_DXLOOK]
            for j in range(n_look):
                obs[_ek.OB_LOOK + j] = tr.height(v[0] + j * dx, xs, zs, tan) - h_hip
        act = np.empty(2)
        mlp_forward(net, obs, act)
        state[LS_CMD] = act[0] * prm[L_SCALE0]
        state[LS_CMD + 1] = act[1] * prm[L_SCALE1]
    state[LS_TICK] = k + 1


@njit(cache=True)
def learned_step(t, q, qd, u, phase, prm, state, cmd):
    """The learned controller at the simulator's control tick (module docstring)."""
    _policy_tick(q, qd, u, phase, prm, state)
    if prm[L_RESIDUAL] > 0.0:
        p0 = int(prm[L_PAPER])
        paper_step(t, q, qd, u, phase, prm[p0:p0 + int(prm[L_NPAPER])], state[N_LSTATE:], cmd)
        cmd[0] += state[LS_CMD]
        cmd[1] += state[LS_CMD + 1]
    else:
        cmd[0] = state[LS_CMD]
        cmd[1] = state[LS_CMD + 1]
        cmd[2] = 0.0
        cmd[3] = 0.0


@njit(cache=True)
def learned_tuned_step(t, q, qd, u, phase, prm, state, cmd):
    """A residual policy on the tuned law (its parameters where learned_step's paper law's
    are, carrying the run's terrain map)."""
    _policy_tick(q, qd, u, phase, prm, state)
    p0 = int(prm[L_PAPER])
    st = state[N_LSTATE:]
    tuned_step(t, q, qd, u, phase, prm[p0:p0 + int(prm[L_NPAPER])], st, cmd)
    _add_held(state[LS_CMD], state[LS_CMD + 1], st, cmd)
