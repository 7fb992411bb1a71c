"""The run loop: the controller callback at each control tick (zero-order hold of its
command), one control interval of integration with event location and mode switches, and
the log row of the tick."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, typeof, types

from .. import _jitcache
from .. import params as _params
from .. import terrain as tr
from .._inner import inner_njit
from ..model import _generated as _gen
from ..model import dynamics as _dyn
from ..model._generated import kinetic_energy, potential_energy
from ..model.dynamics import (
    sea_motor_velocity_for_torque,
    spring_energies,
)
from ..params import P_ALPHA0, P_KA, P_KL, P_L0
from . import contact as _contact
from . import events as _events
from . import integrator as _integrator
from . import layout as _layout
from . import transitions as _transitions
from .contact import (
    actuator,
)
from .events import (
    _failing,
    _finite,
    _locate,
    _mode_broken,
    _to_terrain_frame,
    contact_force,
    event_values,
)
from .integrator import (
    _FALSE,
    _TRUE,
    _split,
    dopri_step,
    error_norm,
    mode_scratch,
    rhs_flat,
    workspace,
)
from .layout import (
    C_CONTACT,
    C_FRIC,
    C_KE,
    C_LAM,
    C_P,
    C_PE,
    C_PHASE,
    C_Q,
    C_QD,
    C_SE,
    C_T,
    C_TAU,
    C_U,
    C_UD,
    C_WPOS,
    EV_APEX,
    EV_CONE_R,
    EV_FAIL,
    EV_FIRST_FALL,
    F_H,
    F_LASTA,
    F_LASTL,
    F_N1X,
    F_N1Y,
    F_N2X,
    F_N2Y,
    F_NX,
    F_NY,
    FAIL_NONE,
    FAIL_NONFINITE,
    FAIL_SINGULAR,
    FAIL_STEP,
    FAIL_ZENO,
    FLIGHT,
    FORCE_OR_MOTOR,
    FORCE_RAMP,
    IQ,
    IQD,
    IU,
    K_APEX,
    MOTOR,
    NEV,
    NZ,
    O_ACT,
    O_ATOL,
    O_DT,
    O_HMIN,
    O_LIMA,
    O_LIML,
    O_RTOL,
    O_SAT,
    S_CONTACT,
    S_FAIL,
    S_NEV,
    S_NFEV,
    S_NREJ,
    S_NSTEP,
    S_TICK,
    S_VERTEX,
    T_INTERVAL,
    W_NET_A,
    W_POS_A,
    W_POS_L,
)
from .transitions import _fail, _record, _switch

_jitcache.guard(__file__, tr.__file__, _gen.__file__, _dyn.__file__, _params.__file__,
                _contact.__file__, _layout.__file__, _integrator.__file__, _events.__file__,
                _transitions.__file__)

STATUS_OK, STATUS_GROW = 0, 1
EV_MARGIN = 64
MAX_EVENTS_PER_TICK = 16

@njit(cache=True, error_model="numpy", inline="always")
def _admit_command(z, contact, t_tick, model, run, ws, sc):
    """The derivative at the tick's start under the new command (into K[0]: the first
    stage of the first step) and the events' values there (ws.g0); a command that changes
    the contact force at once switches to the mode it admits. Returns (contact, ok,
    switches); contact < 0: the run ended (recorded)."""
    K, g0, ist = ws.K, ws.g0, run.ist
    act = int(model.opts[O_ACT])
    ok0 = rhs_flat(z, K[0], contact, run.cmd, act, run.fst, model.p, ws.flow)
    ist[S_NFEV] += 1
    event_values(z, g0, contact, model, run, ws, _TRUE)
    n_switch = 0
    while _mode_broken(contact, g0):
        prev = contact
        contact = _switch(np.int64(EV_CONE_R), z, t_tick, model, run, ws, sc)
        if contact < 0:
            return contact, ok0, n_switch
        ok0 = rhs_flat(z, K[0], contact, run.cmd, act, run.fst, model.p, ws.flow)
        ist[S_NFEV] += 1
        event_values(z, g0, contact, model, run, ws, _TRUE)
        if contact == prev:
            # a force on the mode's boundary that the rates keep in it (the friction demand
            # falls): the boundary's value is <= 0 by round-off only and rises from here
            break
        n_switch += 1
        if n_switch > MAX_EVENTS_PER_TICK:
            _fail(np.int64(FAIL_ZENO), t_tick, z, run)
            return -1, ok0, n_switch
    return contact, ok0, n_switch


@njit(cache=True, error_model="numpy", inline="always")
def _accepted_step(z, h, t_now, contact, model, run, ws, fsal):
    """One Dormand-Prince step from z into ws.z1, shrunk until its error is accepted.
    Returns (h, err); h < 0: the step failed (recorded)."""
    z1, zerr, ist, opts = ws.z1, ws.zerr, run.ist, model.opts
    while True:
        ok = dopri_step(z, h, z1, contact, model, run, ws, fsal)
        ist[S_NFEV] += 6 if fsal else 7
        fsal = True
        if not ok:
            _fail(np.int64(FAIL_SINGULAR), t_now, z, run)
            return -1.0, 0.0
        err = error_norm(z, z1, zerr, opts[O_RTOL], opts[O_ATOL])
        if err <= 1.0 and _finite(z1):
            ist[S_NSTEP] += 1
            return h, err
        ist[S_NREJ] += 1
        if not math.isfinite(err) or err <= 1.0:  # (a non-finite account: shrink to the end)
            err = 1e10
        h *= max(0.1, 0.9 * err**-0.2)
        if h < opts[O_HMIN]:
            code = FAIL_NONFINITE if not _finite(z1) else FAIL_STEP
            _fail(code, t_now, z, run)
            return -1.0, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _earliest_event(z, h, contact, model, run, ws):
    """The earliest state-changing event within the step of length h from z (its index, -1
    for none, and its time in the step) and the apex's time (-1: none; the apex is only
    marked, into ws.zapex); whether any event function crossed zero (root finding reuses
    the step's stages). The event values at the step's ends are in ws.g0, ws.g1."""
    g0, g1 = ws.g0, ws.g1
    ev = -1
    s_ev = h
    s_apex = -1.0
    crossed = False
    for i in range(NEV):
        if g0[i] > 0.0 and g1[i] <= 0.0:
            crossed = True
            out = ws.zapex if i == EV_APEX else ws.zroot
            s = _locate(z, h, i, contact, model, run, out, ws)
            if i == EV_APEX:
                s_apex = s
            elif ev < 0 or s < s_ev:
                ev = i
                s_ev = s
    return ev, s_ev, s_apex, crossed


@njit(cache=True, error_model="numpy", inline="always")
def advance_interval(z, t_tick, model, run, ws, sc, row):
    """Log the tick's row, then integrate the hybrid system over one control interval with
    the command held: accepted steps, each watched for its mode's events, which are located
    and switched at (ws: the integrator's scratch, sc: the jumps'). Inlined into run_chunk,
    its one caller: a library of its own would be optimized and emitted twice."""
    opts, ist, fst = model.opts, run.ist, run.fst
    dt = opts[O_DT]
    z1, zapex = ws.z1, ws.zapex
    g0, g1 = ws.g0, ws.g1
    K = ws.K
    contact, ok0, n_switch = _admit_command(z, ist[S_CONTACT], t_tick, model, run, ws, sc)
    if contact < 0:
        return
    log_row(z, contact, t_tick, model, run, row, ws, _TRUE)
    code = _failing(g0)
    if code != FAIL_NONE:
        _fail(code, t_tick, z, run)
        return
    if not ok0:
        _fail(np.int64(FAIL_SINGULAR), t_tick, z, run)
        return
    t = 0.0
    fsal = True  # K[0] holds the derivative at z (valid while the command and z stand)
    while dt - t > 1e-14:
        h, err = _accepted_step(z, min(fst[F_H], dt - t), t_tick + t, contact, model, run, ws,
                                fsal)  # fmt: skip
        if h < 0.0:
            return
        fsal = True
        fac = 5.0 if err < 1e-10 else min(5.0, 0.9 * err**-0.2)
        h_next = h * fac
        if h >= dt - t - 1e-14:
            h_next = max(h_next, fst[F_H])  # a step cut by the interval end says little
        fst[F_H] = min(h_next, dt)
        event_values(z1, g1, contact, model, run, ws, _TRUE)
        ev, s_ev, s_apex, crossed = _earliest_event(z, h, contact, model, run, ws)
        if crossed:
            fsal = False
        if s_apex >= 0.0 and (ev < 0 or s_apex <= s_ev):
            _record(np.int64(K_APEX), t_tick + t + s_apex, zapex, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                    run)  # fmt: skip
        if ev < 0:
            for i in range(NZ):
                z[i] = z1[i]
                if fsal:
                    K[0, i] = K[6, i]  # the last stage is the derivative at z1 (FSAL)
            for i in range(NEV):
                g0[i] = g1[i]
            t += h
            continue
        fsal = False
        if s_ev > 0.0:
            dopri_step(z, s_ev, z1, contact, model, run, ws, _TRUE)
            ist[S_NFEV] += 6
            for i in range(NZ):
                z[i] = z1[i]
        t += s_ev
        te = t_tick + t
        if ev >= EV_FIRST_FALL:
            _fail(EV_FAIL[ev], te, z, run)
            return
        contact = _switch(np.int64(ev), z, te, model, run, ws, sc)
        if contact < 0:
            return
        n_switch += 1
        if n_switch > MAX_EVENTS_PER_TICK:
            _fail(np.int64(FAIL_ZENO), te, z, run)
            return
        event_values(z, g0, contact, model, run, ws, _FALSE)
        code = _failing(g0)
        if code != FAIL_NONE:
            _fail(code, te, z, run)
            return


@njit(cache=True, error_model="numpy", inline="always")
def log_row(z, contact, t, model, run, row, ws, flow_ready=False):
    """One log row at the tick start, without its energy columns (C_KE, C_PE, C_SE: filled
    for the stored rows only, after the chunk, by `log_energies`). flow_ready: the flow's
    last evaluation was the derivative at z in this contact (the tick's first stage), which
    left the joint torques, motor velocities and, in contact, the contact force (world
    frame) in ws.flow."""
    p, fst, f = model.p, run.fst, ws.flow
    tau, ud, v = f.tau, f.ud, ws.v2
    if not flow_ready:
        if contact != FLIGHT:
            contact_force(z, contact, model, run, ws)
        else:
            _split(z, f)
            actuator(f, run.cmd, int(model.opts[O_ACT]), p, z[T_INTERVAL])
    if contact != FLIGHT:
        lam = f.lam
        _to_terrain_frame(lam, fst[F_NX], fst[F_NY], v)
        row[C_LAM] = v[0]
        row[C_LAM + 1] = v[1]
        # against the cone that applies: the face's, or both faces' at a wedged vertex
        row[C_FRIC] = _contact.friction_need(lam[0], lam[1], fst[F_N1X], fst[F_N1Y],
                                             fst[F_N2X], fst[F_N2Y], v[0], v[1])
    else:
        row[C_LAM] = 0.0
        row[C_LAM + 1] = 0.0
        row[C_FRIC] = 0.0
    row[C_T] = t
    for i in range(5):
        row[C_Q + i] = z[IQ + i]
        row[C_QD + i] = z[IQD + i]
    for i in range(2):
        row[C_U + i] = z[IU + i]
        row[C_UD + i] = ud[i]
        row[C_TAU + i] = tau[i]
        row[C_P + i] = tau[i] * ud[i]
    row[C_WPOS] = z[W_POS_A]
    row[C_WPOS + 1] = z[W_POS_L]
    row[C_PHASE] = 0.0 if contact == FLIGHT else 1.0
    row[C_CONTACT] = contact


@njit(cache=True, error_model="numpy")
def log_energies(rows, p):
    """The energy columns (kinetic, potential, the two springs') of log rows written by
    log_row, from their q, q', u: computed once per stored row after the run's chunk rather
    than at every tick (the same functions of the same values: the same bits)."""
    q = np.empty(5)
    qd = np.empty(5)
    u = np.empty(2)
    v = np.empty(2)
    for k in range(rows.shape[0]):
        for i in range(5):
            q[i] = rows[k, C_Q + i]
            qd[i] = rows[k, C_QD + i]
        u[0] = rows[k, C_U]
        u[1] = rows[k, C_U + 1]
        rows[k, C_KE] = kinetic_energy(q, qd, p)
        rows[k, C_PE] = potential_energy(q, p)
        spring_energies(q, u, p, v)
        rows[k, C_SE] = v[0]
        rows[k, C_SE + 1] = v[1]


@njit(cache=True, error_model="numpy", inline="always")
def apply_command(z, cmd, opts, p, fst):
    """Motor level: the motors are put at the commanded positions (velocity held over the
    tick); the spring energy that jump stores or releases is booked as impulsive motor work,
    so the energy accounts stay closed. Force level: optional saturation at the limits;
    the force ramp runs from the last command delivered to this one over the interval;
    force or motor holds, for each joint j whose [2 + j] > 0 asks, the motor velocity that
    delivers its torque at the interval's start, the spring carrying the force from there.
    The state's interval clock restarts."""
    z[T_INTERVAL] = 0.0
    act = int(opts[O_ACT])
    if act == MOTOR:
        for j, (kk, rest) in enumerate(((P_KA, P_ALPHA0), (P_KL, P_L0))):
            d_old = p[rest] + z[IU + j] - z[IQ + 3 + j]
            d_new = p[rest] + cmd[j] - z[IQ + 3 + j]
            dw = 0.5 * p[kk] * (d_new * d_new - d_old * d_old)
            z[W_NET_A + j] += dw
            if dw > 0.0:
                z[W_POS_A + j] += dw
            z[IU + j] = cmd[j]
        return
    if opts[O_SAT] > 0.0:
        cmd[0] = min(max(cmd[0], -opts[O_LIMA]), opts[O_LIMA])
        cmd[1] = min(max(cmd[1], -opts[O_LIML]), opts[O_LIML])
    if act == FORCE_OR_MOTOR:  # per joint: asked, the motor velocity that delivers the
        # torque now, held (its own [2 + j] asks); else the force loop
        asked0, asked1 = cmd[2] > 0.0, cmd[3] > 0.0
        sea_motor_velocity_for_torque(z[IQ:IQ + 5], z[IQD:IQD + 5], z[IU:IU + 2], cmd[0:2],
                                      p, cmd[2:4])
        for j, asked in enumerate((asked0, asked1)):
            if asked:
                cmd[j] = math.nan
            else:
                cmd[2 + j] = 0.0
    if act == FORCE_RAMP:
        for j, last in enumerate((F_LASTA, F_LASTL)):
            start = cmd[j] if math.isnan(fst[last]) else fst[last]
            fst[last] = cmd[j]
            cmd[2 + j] = (cmd[j] - start) / opts[O_DT]
            cmd[j] = start




@njit(cache=True, error_model="numpy")
def reset_run_state(ist, fst, dt):
    """The run state at a run's start, for `simulate` and the environment's batch alike: no
    tick done, in flight, no vertex, the first step one control interval, no command
    delivered yet (the ramped force loop starts from the first command)."""
    for i in range(ist.shape[0]):
        ist[i] = 0
    ist[S_VERTEX] = -1
    for i in range(fst.shape[0]):
        fst[i] = 0.0
    fst[F_H] = dt
    fst[F_LASTA] = np.nan
    fst[F_LASTL] = np.nan


_PTR = types.CPointer(types.float64)
# the controller callback the loop calls (see controller.controller_callback):
# (t, q*, qd*, u*, phase, params*, n_params, state*, n_state, cmd*)
CONTROLLER_SIG = types.void(
    types.float64, _PTR, _PTR, _PTR, types.int64, _PTR, types.int64, _PTR, types.int64, _PTR
)


@njit(cache=True, error_model="numpy")
def run_chunk(ctrl, c, z, k_end, model, run, log, log_k0):
    """Control ticks up to k_end: the controller callback, then one interval of integration.
    Tick k's row goes to log[k - log_k0] (a chunk buffer of a long run, or the whole log).

    `ctrl` is a first-class C function (CONTROLLER_SIG), so this loop is compiled once and
    cached for every controller; c (layout.Ctrl) holds its parameters and memory. It
    receives copies of q, q', u, never the state itself. The scratch is allocated here,
    once per chunk; the ticks run in `_ticks`."""
    return _ticks(ctrl, c, z, k_end, model, run, log, log_k0, workspace(), mode_scratch(),
                  np.empty(5), np.empty(5), np.empty(2))  # fmt: skip


@inner_njit(cache=True, error_model="numpy", _nrt=False)
def _ticks(ctrl, c, z, k_end, model, run, log, log_k0, ws, sc, qc, qdc, uc):
    """run_chunk's ticks. Compiled without reference counting: every array here belongs to
    the caller, and the bundles' arrays read at each tick (the loop and the kernels inlined
    into it read dozens a tick) cost an atomic increment and decrement each, measured at
    about a third of a Raibert tick (`perf`: NRT_incref / NRT_decref, 35 % of the loop)."""
    opts, ist, cmd, cparams, cstate = model.opts, run.ist, run.cmd, c.params, c.state
    dt = opts[O_DT]
    cap = run.ev.t.shape[0]
    while ist[S_TICK] < k_end:
        if ist[S_FAIL] != FAIL_NONE:
            return STATUS_OK
        if ist[S_NEV] > cap - EV_MARGIN:
            return STATUS_GROW
        k = ist[S_TICK]
        t = k * dt
        for i in range(5):
            qc[i] = z[IQ + i]
            qdc[i] = z[IQD + i]
        uc[0] = z[IU]
        uc[1] = z[IU + 1]
        phase = 0 if ist[S_CONTACT] == FLIGHT else 1  # a foot switch: stance or flight
        ctrl(t, qc.ctypes, qdc.ctypes, uc.ctypes, phase, cparams.ctypes, cparams.size,
             cstate.ctypes, cstate.size, cmd.ctypes)  # fmt: skip
        apply_command(z, cmd, opts, model.p, run.fst)
        advance_interval(z, t, model, run, ws, sc, log[k - log_k0])
        ist[S_TICK] = k + 1
    return STATUS_OK


class KernelAddress(types.WrapperAddressProtocol):
    """A compiled kernel passed to another as an argument, by its address (a first-class
    function, like the controller callback): `KernelAddress(kernel, *args)` compiles `kernel`
    for the types of `args` (or loads it from numba's cache) and holds its C entry point.

    A kernel that calls another directly links the callee's code into its own and optimizes
    and emits it again (compile time, issue 19); called through its address, the callee is
    compiled once, and the same code serves `simulate` and the environment's batch step."""

    def __init__(self, kernel, *args):
        argtypes = tuple(typeof(a) for a in args)
        kernel.compile(argtypes)
        cres = kernel.overloads[argtypes]
        self._sig = cres.signature
        self._address = cres.library.get_pointer_to_function(cres.fndesc.llvm_cfunc_wrapper_name)

    def __wrapper_address__(self):
        return self._address

    def signature(self):
        return self._sig
