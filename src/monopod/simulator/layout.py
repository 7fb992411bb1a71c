"""Flat layouts shared by the compiled simulator and its Python front (normalized units).

Frames and signs: the contact force lambda acts on the foot; the kernels keep it in the world
frame (x forward, y up). Logs and events report it in the terrain frame of the active
segment: n its upward unit normal, t = (n_y, -n_x) its tangent (pointing forward, +x, on
any segment that is not vertical), lambda = (lambda_t, lambda_n). A sliding foot moves with
sign s = sign(v_t) along t and feels lambda_t = -mu s lambda_n.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

# contact modes; the controller sees only its phase: 0 flight, 1 stance (stick or slide)
FLIGHT, STICK, SLIDE = 0, 1, 2
STANCE = 1
CONTACT_MODES = ("flight", "stick", "slide")
# actuation of the SEAs by the command: force held over the interval, motor velocity held,
# force ramped from the previous command to this one over the interval, or force held unless
# the command asks for this interval's motor velocity held instead (force or motor, per
# joint j: [2 + j] > 0 asks; the simulator then turns the torque [j] into the motor
# velocity that delivers it at the interval's start, into [2 + j], and marks [j] NaN)
FORCE, MOTOR, FORCE_RAMP, FORCE_OR_MOTOR = 0, 1, 2, 3
# the command vector: [0:2] torques (force), motor positions (motor) or the ramp's start
# torques (force ramp, written by the simulator); [2:4] motor velocities (motor) or the
# ramp's rates (force ramp: the torque at time s into the interval is [0:2] + s [2:4])
N_CMD = 4

# state vector z
STATE = (
    [f"q{i}" for i in range(5)]
    + [f"qd{i}" for i in range(5)]
    + ["u0", "u1"]
    + ["Wpos0", "Wpos1", "Wnet0", "Wnet1", "Wjoint", "Ddamp", "Eimpact", "Dfric", "slip",
       "tslide", "tinterval"]
)  # fmt: skip
NZ = len(STATE)
IQ, IQD, IU = 0, 5, 10
(W_POS_A, W_POS_L, W_NET_A, W_NET_L, W_JOINT, D_DAMP, E_IMPACT, D_FRIC, SLIP,
 T_SLIDE, T_INTERVAL) = range(12, 23)  # fmt: skip
NERR = 12  # error control on q, q', u only; the accounts follow their accuracy

# integer run state: contact mode, tick, events logged, failure code; integrator statistics
# (accepted and rejected steps, derivative evaluations, root-finding iterations); the contact
# geometry: slide sign, terrain segment, concave vertex holding a wedged foot (-1: none)
(S_CONTACT, S_TICK, S_NEV, S_FAIL, S_NSTEP, S_NREJ, S_NFEV, S_NROOT, S_SIGN, S_SEG,
 S_VERTEX) = range(11)  # fmt: skip
N_IST = 11
# float run state: contact point (stick: the pin; slide: a point of the segment's line), the
# segment's normal, failure time, step size, the slide force direction d = n - mu s t, the
# stick cone's edges (right, left), the normals a lift-off must clear (two at a vertex), the
# sliding segment's x-range, the last command delivered (the force ramp's next start; NaN
# before the first tick)
(F_PCX, F_PCY, F_NX, F_NY, F_TFAIL, F_H, F_DX, F_DY, F_ERX, F_ERY, F_ELX, F_ELY, F_N1X,
 F_N1Y, F_N2X, F_N2Y, F_XA, F_XB, F_LASTA, F_LASTL) = range(20)  # fmt: skip
N_FST = 20
# options
O_RTOL, O_ATOL, O_MU, O_SAT, O_ACT, O_LIMA, O_LIML, O_DT, O_HMIN = range(9)
N_OPTS = 9

# event functions; one fires when its value goes from > 0 to <= 0. Touch-down and apex in
# flight; the stick cone's two edges in stick; lift-off (lambda_n), stop (s v_t) and the
# segment's end in slide; the falls in every mode.
(EV_TD, EV_APEX, EV_CONE_R, EV_CONE_L, EV_LO, EV_STOP, EV_VERTEX, EV_LOW, EV_PITCH, EV_SHORT,
 EV_LONG) = range(11)  # fmt: skip
NEV = 11
EV_FIRST_FALL = EV_LOW

# event kinds recorded in the event log
K_TOUCHDOWN, K_LIFTOFF, K_APEX, K_FAIL, K_STICK, K_SLIDE, K_IMPACT = range(1, 8)
# failure codes
(FAIL_NONE, FAIL_LOW, FAIL_PITCH, FAIL_SHORT, FAIL_LONG, FAIL_NONFINITE, FAIL_INCONSISTENT,
 FAIL_ZENO, FAIL_STEP, FAIL_SINGULAR) = range(10)  # fmt: skip
EV_FAIL = np.array([0, 0, 0, 0, 0, 0, 0, FAIL_LOW, FAIL_PITCH, FAIL_SHORT, FAIL_LONG])

# event info columns: contact point x, y, normal x, y, impact loss (or failure code), and the
# contact mode after the event (0 flight, 1 stick, +-2 slide forward / backward)
I_PCX, I_PCY, I_NX, I_NY, I_LOSS, I_MODE = range(6)
N_EV_INFO = 6

# log columns (one row per control tick, at the tick's start)
COLUMNS = (
    ["t"]
    + [f"q{i}" for i in range(5)]
    + [f"qd{i}" for i in range(5)]
    + ["u0", "u1", "ud0", "ud1"]
    + ["tau0", "tau1", "lam_t", "lam_n", "phase", "ke", "pe", "se0", "se1", "P0", "P1"]
    + ["Wpos0", "Wpos1", "contact", "friction_ratio"]
)
C_T = 0
C_Q = 1
C_QD = 6
C_U = 11
C_UD = 13
C_TAU = 15
C_LAM = 17  # terrain frame: tangential, normal
C_PHASE = 19  # 0 flight, 1 stance
C_KE, C_PE = 20, 21
C_SE = 22  # spring energies hip, leg
C_P = 24  # motor power hip, leg
C_WPOS = 26  # cumulative positive motor work hip, leg
C_CONTACT = 28  # contact mode 0 flight, 1 stick, 2 slide
C_FRIC = 29  # the friction coefficient the contact needs (contact.friction_need)
NCOL = len(COLUMNS)
assert COLUMNS[C_CONTACT] == "contact" and COLUMNS[C_WPOS] == "Wpos0"
assert COLUMNS[C_FRIC] == "friction_ratio"

# -- bundles: the named groups of arrays the compiled kernels take (numba types a namedtuple
# by its fields, so each bundle is one argument, read by name). The model is constant over a
# run (mjModel's part), the run state changes (mjData's part), the workspace is scratch.
# the terrain profile the kernels read: breakpoints xs, heights zs, the added slope's tangent
Ground = namedtuple("Ground", ["xs", "zs", "tan"])
# what a run holds constant: the robot's parameters p, the options (O_*), the ground
Model = namedtuple("Model", ["p", "opts", "ground"])
# the event log: time, kind (K_*), state z and info columns (N_EV_INFO) of each event
EventLog = namedtuple("EventLog", ["t", "kind", "z", "info"])
# a run's changing state besides z: integer and float run state (S_*, F_*), the held
# command (N_CMD), the event log
Run = namedtuple("Run", ["ist", "fst", "cmd", "ev"])
# a compiled controller's arrays: its parameters and its memory (flat float64 each)
Ctrl = namedtuple("Ctrl", ["params", "state"])
# the contact a flow is in: its mode (FLIGHT, STICK, SLIDE), the sliding segment's normal n
# and the force direction d = n - mu s t (read in SLIDE only)
Contact = namedtuple("Contact", ["mode", "nx", "ny", "dx", "dy"])
# one evaluation of the flow: q, q', u (copies: slicing z would cost a view and its reference
# counting on every call), the SEA torques and motor velocities, q'', the contact force (world
# frame), the dynamics' scratch (model.dynamics.DynScratch)
Flow = namedtuple("Flow", ["q", "qd", "u", "tau", "ud", "qdd", "lam", "dyn"])
# the integrator's scratch, passed on every step (the hot loop allocates nothing): the flow;
# the Dormand-Prince stages K, the step's result z1, error zerr and stage state ytmp; the
# located event's state zroot and the apex's zapex; the event values at the step's start g0,
# end g1 and at a root-finding trial g; a plane vector v2 (a foot point, a velocity, a force
# in the terrain frame: each written and read at once)
Workspace = namedtuple("Workspace", [
    "flow", "K", "z1", "zerr", "ytmp", "zroot", "zapex", "g0", "g1", "g", "v2",
])  # fmt: skip
# the jumps' scratch, passed to the mode switches only (simulator.contact, .transitions):
# the foot's state (q, q', u) and its state one Euler step along a candidate's flow (q1, qd1,
# u1), the flow there (tau, ud, qdd, lam), the free foot acceleration b, a foot velocity vf,
# a copy of q' (worked on, or restored), a contact point pc, the candidate geometry
# (contact.G_*), a stick cone (e_r, e_l), the four candidates' margins (contact.choose_mode)
ModeScratch = namedtuple("ModeScratch", [
    "q", "qd", "u", "q1", "qd1", "u1", "tau", "ud", "qdd", "lam", "b", "vf", "qd_copy", "pc",
    "geom", "cone", "margin",
])  # fmt: skip
