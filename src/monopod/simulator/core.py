"""Compiled hybrid flight/stick/slide integrator (numba). Normalized units throughout.

One control interval at a time: the controller's command is held (zero-order hold) while an
adaptive Dormand-Prince 5(4) integrator advances the state in the current contact mode
(layout.FLIGHT, STICK, SLIDE; the mode's flow in `contact.contact_dynamics`). Each mode
watches its own event functions (layout.EV_*): flight the touch-down gap and the apex;
stick the two edges of the friction cone; slide the normal force, the tangential velocity
and the segment's end; every mode the falls. Events are located by Illinois root finding on
the integrator's own step (bracket 1e-13 in time; events are then exact on the numerical
solution, which follows the true one to the tolerance). At each event the new mode is the
one the contact complementarity problem admits (`contact.settle`); impacts are plastic with
Coulomb friction (`contact.plastic_impact`). In contact, every accepted step is projected
back onto the active constraint (the pin, or the segment's line), so drift stays at
round-off.

State vector z (layout.STATE): q[5], q'[5], u[2] (motor positions), then integrated
accounts (positive motor work per joint, net motor work per joint, joint work, damper
dissipation, impact losses, friction dissipation, slip distance, time sliding). Net work,
joint work and dissipations are smooth and balance the energy to the integrator's
tolerance; positive work integrates max(0, P), whose kinks are not stepped to, so it is
accurate to ~1e-6 relative.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from .. import _jitcache
from .. import params as _params
from .. import terrain as tr
from ..model import _generated as _gen
from ..model import dynamics as _dyn
from ..model._generated import com_velocity, foot, kinetic_energy, potential_energy
from ..model.dynamics import (
    project_to_contact_ws,
    project_to_line_ws,
    spring_energies,
)
from ..model.dynamics import workspace as dyn_workspace
from ..params import P_ALPHA0, P_BA, P_BL, P_KA, P_KL, P_L0
from . import contact as _contact
from . import layout as _layout
from .contact import (
    G_NAX,
    G_NBX,
    G_NX,
    G_NY,
    actuator,
    contact_dynamics,
    jammed,
    plastic_impact,
    segment_geometry,
    segment_of,
    segment_range,
    segment_slope,
    settle,
    vertex_geometry,
)
from .layout import *  # noqa: F403 - the layouts are part of this module's interface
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
    D_DAMP,
    D_FRIC,
    E_IMPACT,
    EV_APEX,
    EV_CONE_L,
    EV_CONE_R,
    EV_FAIL,
    EV_FIRST_FALL,
    EV_LO,
    EV_LONG,
    EV_LOW,
    EV_PITCH,
    EV_SHORT,
    EV_STOP,
    EV_TD,
    EV_VERTEX,
    F_DX,
    F_DY,
    F_ELX,
    F_ELY,
    F_ERX,
    F_ERY,
    F_H,
    F_LASTA,
    F_LASTL,
    F_N1X,
    F_N1Y,
    F_N2X,
    F_N2Y,
    F_NX,
    F_NY,
    F_PCX,
    F_PCY,
    F_TFAIL,
    F_XA,
    F_XB,
    FAIL_NONE,
    FAIL_NONFINITE,
    FAIL_SINGULAR,
    FAIL_STEP,
    FAIL_ZENO,
    FLIGHT,
    FORCE_RAMP,
    IQ,
    IQD,
    IU,
    K_APEX,
    K_FAIL,
    K_IMPACT,
    K_LIFTOFF,
    K_SLIDE,
    K_STICK,
    K_TOUCHDOWN,
    MOTOR,
    N_CMD,
    NERR,
    NEV,
    NZ,
    O_ACT,
    O_ATOL,
    O_DT,
    O_HMIN,
    O_LIMA,
    O_LIML,
    O_MU,
    O_RTOL,
    O_SAT,
    S_CONTACT,
    S_FAIL,
    S_NEV,
    S_NFEV,
    S_NREJ,
    S_NROOT,
    S_NSTEP,
    S_SEG,
    S_SIGN,
    S_TICK,
    S_VERTEX,
    SLIDE,
    SLIP,
    STICK,
    T_INTERVAL,
    T_SLIDE,
    W_JOINT,
    W_NET_A,
    W_NET_L,
    W_POS_A,
    W_POS_L,
)

_jitcache.guard(__file__, tr.__file__, _gen.__file__, _dyn.__file__, _params.__file__,
                _contact.__file__, _layout.__file__)

STATUS_OK, STATUS_GROW = 0, 1
TD_TOL = 1e-10  # foot penetration [l0] at which a touch-down is taken
EV_MARGIN = 64
MAX_EVENTS_PER_TICK = 16

# Dormand-Prince 5(4) tableau
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = np.array(
    [
        [0, 0, 0, 0, 0, 0],
        [1 / 5, 0, 0, 0, 0, 0],
        [3 / 40, 9 / 40, 0, 0, 0, 0],
        [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0],
        [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
    ]
)
_E = np.array([71 / 57600, 0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])


@njit(cache=True, error_model="numpy")
def workspace():
    """Scratch arrays reused through a run (the hot loop allocates nothing):
    (dynamics workspace, K, z1, zerr, zroot, ytmp, zapex, g0, g1, g, tau, ud, qdd, lam, v2,
    q, qd, u, mode-selection scratch, candidate geometry, cone). q, qd, u receive copies of
    the state's parts: slicing z would cost a view and its reference counting on every call."""
    return (
        dyn_workspace(), np.empty((7, NZ)), np.empty(NZ), np.empty(NZ), np.empty(NZ),
        np.empty(NZ), np.empty(NZ), np.empty(NEV), np.empty(NEV), np.empty(NEV),
        np.empty(2), np.empty(2), np.empty(5), np.empty(2), np.empty(2),
        np.empty(5), np.empty(5), np.empty(2), np.empty(40), np.empty(_contact.N_G),
        np.zeros(N_CMD),
    )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def _split(z, ws):
    """Copy q, q', u out of the state vector into the workspace; returns them."""
    q, qd, u = ws[15], ws[16], ws[17]
    for i in range(5):
        q[i] = z[IQ + i]
        qd[i] = z[IQD + i]
    u[0] = z[IU]
    u[1] = z[IU + 1]
    return q, qd, u


@njit(cache=True, error_model="numpy", inline="always")
def rhs_flat(z, cmd, act, contact, fst, p, dz, tau, ud, qdd, lam, q, qd, u, M, L, J, B, A, h,
             jd, col):  # fmt: skip
    """State derivative under the held command in the given contact mode (explicit scratch
    arrays: the hot path)."""
    for i in range(5):
        q[i] = z[IQ + i]
        qd[i] = z[IQD + i]
    u[0] = z[IU]
    u[1] = z[IU + 1]
    actuator(q, qd, u, cmd, act, p, tau, ud, z[T_INTERVAL])
    ok = contact_dynamics(q, qd, tau, p, contact, fst[F_NX], fst[F_NY], fst[F_DX], fst[F_DY],
                          qdd, lam, M, L, J, B, A, h, jd, col)  # fmt: skip
    for i in range(5):
        dz[IQ + i] = qd[i]
        dz[IQD + i] = qdd[i]
    dz[IU] = ud[0]
    dz[IU + 1] = ud[1]
    pa = tau[0] * ud[0]
    pl = tau[1] * ud[1]
    dz[W_POS_A] = pa if pa > 0.0 else 0.0
    dz[W_POS_L] = pl if pl > 0.0 else 0.0
    dz[W_NET_A] = pa
    dz[W_NET_L] = pl
    dz[W_JOINT] = tau[0] * qd[3] + tau[1] * qd[4]
    dz[D_DAMP] = p[P_BA] * (ud[0] - qd[3]) ** 2 + p[P_BL] * (ud[1] - qd[4]) ** 2
    dz[E_IMPACT] = 0.0
    dz[T_INTERVAL] = 1.0
    if contact == SLIDE:
        vx = 0.0
        vy = 0.0
        for i in range(5):
            vx += J[0, i] * qd[i]
            vy += J[1, i] * qd[i]
        dz[D_FRIC] = -(lam[0] * vx + lam[1] * vy)  # the power the contact force takes out
        dz[SLIP] = abs(fst[F_NY] * vx - fst[F_NX] * vy)
        dz[T_SLIDE] = 1.0
    else:  # a stuck foot does not move: its force does no work
        dz[D_FRIC] = 0.0
        dz[SLIP] = 0.0
        dz[T_SLIDE] = 0.0
    return ok


@njit(cache=True, error_model="numpy", inline="always")
def rhs(z, cmd, act, contact, fst, p, dz, ws):
    """rhs_flat with the workspace tuple (the tick's first stage, tools, benchmarks)."""
    M, L, J, B, A, h, jd, col, _, _ = ws[0]
    return rhs_flat(z, cmd, act, contact, fst, p, dz, ws[10], ws[11], ws[12], ws[13], ws[15],
                    ws[16], ws[17], M, L, J, B, A, h, jd, col)  # fmt: skip


@njit(cache=True, error_model="numpy")
def dopri_step(z0, h, cmd, act, contact, p, fst, pc, z1, zerr, ws, k0_ready=False):
    """One Dormand-Prince step of size h from z0 into z1 (error estimate into zerr).

    In contact the result is projected onto the active constraint (pin at pc, or the
    sliding segment's line). k0_ready: K[0] already holds the derivative at z0 (a retry, or
    first-same-as-last after a step)."""
    K = ws[1]
    ytmp = ws[5]
    tau, ud, qdd, lam, q, qd, u = ws[10], ws[11], ws[12], ws[13], ws[15], ws[16], ws[17]
    M, L, J, B, A, hh, jd, col, _, _ = ws[0]
    ok = True
    if not k0_ready:
        ok = rhs_flat(z0, cmd, act, contact, fst, p, K[0], tau, ud, qdd, lam, q, qd, u, M, L, J,
                      B, A, hh, jd, col)  # fmt: skip
    for s in range(1, 7):
        # the accounts (work, dissipation) feed nothing back: only their final sum is needed
        n_states = NZ if s == 6 else NERR
        for i in range(n_states):
            acc = 0.0
            for j in range(s):
                acc += _A[s, j] * K[j, i]
            ytmp[i] = z0[i] + h * acc
        if s < 6:  # the stage's time, for the force ramp
            ytmp[T_INTERVAL] = z0[T_INTERVAL] + _C[s] * h
        ok = (
            rhs_flat(ytmp, cmd, act, contact, fst, p, K[s], tau, ud, qdd, lam, q, qd, u, M, L,
                     J, B, A, hh, jd, col)  # fmt: skip
            and ok
        )
    for i in range(NZ):
        z1[i] = ytmp[i]  # stage 7 is the 5th-order solution (FSAL)
        e = 0.0
        for s in range(7):
            e += _E[s] * K[s, i]
        zerr[i] = h * e
    if contact != FLIGHT:
        q, qd, _ = _split(z1, ws)
        if contact == STICK:
            project_to_contact_ws(q, qd, p, pc, ws[0])
        else:
            project_to_line_ws(q, qd, p, pc, fst[F_NX], fst[F_NY], ws[0])
        for i in range(5):
            z1[IQ + i] = q[i]
            z1[IQD + i] = qd[i]
    return ok


@njit(cache=True, error_model="numpy", inline="always")
def error_norm(z0, z1, zerr, rtol, atol):
    m = 0.0
    for i in range(NERR):
        sc = atol + rtol * max(abs(z0[i]), abs(z1[i]))
        r = abs(zerr[i]) / sc
        if r > m:
            m = r
    return m


@njit(cache=True, error_model="numpy", inline="always")
def _to_terrain_frame(lam, nx, ny, out):
    """World-frame contact force -> (tangential, normal) of the terrain at the contact."""
    out[0] = lam[0] * ny - lam[1] * nx
    out[1] = lam[0] * nx + lam[1] * ny


@njit(cache=True, error_model="numpy", inline="always")
def contact_force(z, cmd, act, contact, fst, p, ws):
    """The contact force at z (world frame) into ws[13], Jc(z) into the dynamics workspace."""
    tau, ud, qdd, lam = ws[10], ws[11], ws[12], ws[13]
    q, qd, u = _split(z, ws)
    actuator(q, qd, u, cmd, act, p, tau, ud, z[T_INTERVAL])
    M, L, J, B, A, h, jd, col, _, _ = ws[0]
    contact_dynamics(q, qd, tau, p, contact, fst[F_NX], fst[F_NY], fst[F_DX], fst[F_DY], qdd,
                     lam, M, L, J, B, A, h, jd, col)  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def event_values(z, contact, cmd, act, p, xs, zs, tan, fst, ist, g, ws, after_step=False):
    """Event function values at z. after_step: z was just produced by dopri_step, whose last
    stage left the contact force and Jc at z in the workspace (saves one dynamics solve)."""
    q, qd, _ = _split(z, ws)
    v = ws[14]
    for i in range(NEV):
        g[i] = 1.0
    if contact == FLIGHT:
        foot(q, p, v)
        # the tolerance re-arms touch-down right after a lift-off at zero gap
        g[EV_TD] = v[1] - tr.height(v[0], xs, zs, tan) + TD_TOL
        com_velocity(q, qd, p, v)
        g[EV_APEX] = v[1]
    else:
        if not after_step:
            contact_force(z, cmd, act, contact, fst, p, ws)
        lam = ws[13]
        if contact == STICK:
            if jammed(fst[F_ERX], fst[F_ERY]):
                # a jammed wedge holds any force until the free foot acceleration
                # b = -W lam clears both segments
                A = ws[0][4]
                bx = -(A[0, 0] * lam[0] + A[0, 1] * lam[1])
                by = -(A[1, 0] * lam[0] + A[1, 1] * lam[1])
                g[EV_CONE_R] = -min(bx * fst[F_N1X] + by * fst[F_N1Y],
                                    bx * fst[F_N2X] + by * fst[F_N2Y])
            else:
                g[EV_CONE_R] = fst[F_ERX] * lam[1] - fst[F_ERY] * lam[0]
                g[EV_CONE_L] = lam[0] * fst[F_ELY] - lam[1] * fst[F_ELX]
        else:
            nx, ny = fst[F_NX], fst[F_NY]
            g[EV_LO] = lam[0] * nx + lam[1] * ny
            J = ws[0][2]
            vx = 0.0
            vy = 0.0
            for i in range(5):
                vx += J[0, i] * qd[i]
                vy += J[1, i] * qd[i]
            s = ist[S_SIGN]
            g[EV_STOP] = s * (ny * vx - nx * vy)
            foot(q, p, v)
            g[EV_VERTEX] = fst[F_XB] - v[0] if s > 0 else v[0] - fst[F_XA]
    g[EV_LOW] = q[1] - tr.height(q[0], xs, zs, tan) - 0.5
    g[EV_PITCH] = 0.5 * math.pi - abs(q[2])
    g[EV_SHORT] = q[4] - 0.5
    g[EV_LONG] = 1.5 - q[4]


@njit(cache=True, error_model="numpy")
def _locate(z0, h, ev, g0v, g1v, contact, cmd, act, p, fst, pc, xs, zs, tan, ist, zs_out, ws,
            offset=0.0):  # fmt: skip
    """Illinois root of event `ev` (its value minus `offset`) along the step from z0:
    returns s with g(s) <= offset, zs_out holding the state there.
    K[0] still holds the derivative at z0 from the step being searched."""
    a, fa = 0.0, g0v[ev] - offset
    b, fb = h, g1v[ev] - offset
    zerr = ws[3]
    g = ws[9]
    side = 0
    s_done = -1.0  # the step size whose state zs_out holds
    for _ in range(100):
        if b - a <= 1e-13 or fb == 0.0:
            break
        s = (a * fb - b * fa) / (fb - fa)
        if not (a < s < b):
            s = 0.5 * (a + b)
        dopri_step(z0, s, cmd, act, contact, p, fst, pc, zs_out, zerr, ws, True)
        s_done = s
        ist[S_NROOT] += 1
        ist[S_NFEV] += 6
        event_values(zs_out, contact, cmd, act, p, xs, zs, tan, fst, ist, g, ws, True)
        fs = g[ev] - offset
        if fs <= 0.0:
            b, fb = s, fs
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = s, fs
            if side == 1:
                fb *= 0.5
            side = 1
    if s_done != b:
        dopri_step(z0, b, cmd, act, contact, p, fst, pc, zs_out, zerr, ws, True)
        ist[S_NFEV] += 6
    return b


@njit(cache=True, error_model="numpy")
def _record(kind, t, z, info0, info1, info2, info3, info4, info5, ist, ev_t, ev_kind, ev_z,
            ev_info):  # fmt: skip
    n = ist[S_NEV]
    ev_t[n] = t
    ev_kind[n] = kind
    for i in range(NZ):
        ev_z[n, i] = z[i]
    ev_info[n, 0] = info0
    ev_info[n, 1] = info1
    ev_info[n, 2] = info2
    ev_info[n, 3] = info3
    ev_info[n, 4] = info4
    ev_info[n, 5] = info5
    ist[S_NEV] = n + 1


@njit(cache=True, error_model="numpy", inline="always")
def _mode_code(ist):
    """The contact mode for the event log: 0 flight, 1 stick, +-2 slide forward/backward."""
    c = ist[S_CONTACT]
    return 2.0 * ist[S_SIGN] if c == SLIDE else float(c)


@njit(cache=True, error_model="numpy")
def _record_mode(kind, t, z, loss, ist, fst, ev_t, ev_kind, ev_z, ev_info):
    _record(kind, t, z, fst[F_PCX], fst[F_PCY], fst[F_NX], fst[F_NY], loss, _mode_code(ist),
            ist, ev_t, ev_kind, ev_z, ev_info)  # fmt: skip


@njit(cache=True, error_model="numpy")
def _fail(code, t, z, ist, fst, ev_t, ev_kind, ev_z, ev_info):
    ist[S_FAIL] = code
    fst[F_TFAIL] = t
    _record(K_FAIL, t, z, 0.0, 0.0, 0.0, 0.0, float(code), 0.0, ist, ev_t, ev_kind, ev_z,
            ev_info)  # fmt: skip


@njit(cache=True, error_model="numpy")
def _touchdown(z, t, cmd, act, p, mu, xs, zs, tan, ist, fst, ev_t, ev_kind, ev_z, ev_info, ws):
    """Plastic impact with friction where the foot meets the terrain, then the mode the
    contact admits (a touch-and-go if it is flight). Returns the new mode or -1 (failed)."""
    q = z[IQ : IQ + 5]
    f = ws[14]
    foot(q, p, f)
    seg = segment_of(f[0], xs)
    pcx = f[0]
    pcy = tr.height(f[0], xs, zs, tan)
    # remove the located root's residual gap (positions only)
    qd_tmp = ws[12]
    for i in range(5):
        qd_tmp[i] = z[IQD + i]
    pc = ws[13]
    pc[0] = pcx
    pc[1] = pcy
    project_to_contact_ws(q, qd_tmp, p, pc, ws[0])
    gg = ws[19]
    segment_geometry(seg, mu, xs, zs, tan, gg)
    cone = ws[20]
    cone[:] = 0.0
    loss, _ = plastic_impact(z, p, mu, gg[G_NX], gg[G_NY], cone, ws[0], ws[18])
    z[E_IMPACT] += loss
    ist[S_SEG] = seg
    ist[S_VERTEX] = -1
    ist[S_SIGN] = 0
    mode = settle(z, cmd, act, p, mu, xs, zs, tan, ist, fst, ws[0], ws[18], gg)
    fst[F_PCX] = pcx
    fst[F_PCY] = pcy
    fst[F_NX] = gg[G_NX]
    fst[F_NY] = gg[G_NY]
    if mode < 0:
        _record(K_TOUCHDOWN, t, z, pcx, pcy, gg[G_NX], gg[G_NY], loss, 0.0, ist, ev_t, ev_kind,
                ev_z, ev_info)  # fmt: skip
        _fail(-mode, t, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        return -1
    if mode == STICK:
        foot(z[IQ : IQ + 5], p, f)
        fst[F_PCX] = f[0]
        fst[F_PCY] = f[1]
    _record_mode(K_TOUCHDOWN, t, z, loss, ist, fst, ev_t, ev_kind, ev_z, ev_info)
    if mode == FLIGHT:  # touch-and-go: the impact leaves no compressive force
        _record_mode(K_LIFTOFF, t, z, 0.0, ist, fst, ev_t, ev_kind, ev_z, ev_info)
    return mode


@njit(cache=True, error_model="numpy")
def _vertex(z, t, cmd, act, p, mu, xs, zs, tan, ist, fst, ev_t, ev_kind, ev_z, ev_info, ws):
    """A sliding foot reaches its segment's end: it flies off a convex vertex, strikes the
    next segment at a concave one (plastic impact with friction; a foot the impulse stops
    is wedged in the vertex), or slides on where the slope does not change."""
    s = ist[S_SIGN]
    seg = ist[S_SEG]
    v = seg + 1 if s > 0 else seg
    nxt = seg + s
    turn = segment_slope(v, xs, zs, tan) - segment_slope(v - 1, xs, zs, tan)
    if turn == 0.0:
        ist[S_SEG] = nxt
        fst[F_XA], fst[F_XB] = segment_range(nxt, xs)
        return SLIDE
    if turn < 0.0:  # convex: the ground falls away under the foot
        ist[S_CONTACT] = FLIGHT
        _record_mode(K_LIFTOFF, t, z, 0.0, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        return FLIGHT
    gg = ws[19]
    vertex_geometry(v, mu, xs, zs, tan, gg)
    k = G_NAX if s > 0 else G_NBX
    cone = ws[20]
    cone[0], cone[1], cone[2], cone[3] = gg[_contact.G_ERX], gg[_contact.G_ERY], \
        gg[_contact.G_ELX], gg[_contact.G_ELY]
    qd_save = ws[16]
    for i in range(5):
        qd_save[i] = z[IQD + i]
    loss, sign = plastic_impact(z, p, mu, gg[k], gg[k + 1], cone, ws[0], ws[18],
                                _contact.jammed(cone[0], cone[1]))
    if sign != 0 and sign != s:  # the impulse would send it back: it is caught in the vertex
        for i in range(5):
            z[IQD + i] = qd_save[i]
        loss, sign = plastic_impact(z, p, mu, gg[k], gg[k + 1], cone, ws[0], ws[18], True)
    z[E_IMPACT] += loss
    if sign == 0:
        ist[S_VERTEX] = v
    else:
        ist[S_SEG] = nxt
        ist[S_VERTEX] = -1
        segment_geometry(nxt, mu, xs, zs, tan, gg)
    mode = settle(z, cmd, act, p, mu, xs, zs, tan, ist, fst, ws[0], ws[18], gg)
    if mode < 0:
        _fail(-mode, t, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        return -1
    _record_mode(K_IMPACT, t, z, loss, ist, fst, ev_t, ev_kind, ev_z, ev_info)
    if mode == FLIGHT:
        _record_mode(K_LIFTOFF, t, z, 0.0, ist, fst, ev_t, ev_kind, ev_z, ev_info)
    return mode


@njit(cache=True, error_model="numpy")
def _switch(ev, z, t, cmd, act, p, mu, xs, zs, tan, ist, fst, ev_t, ev_kind, ev_z, ev_info,
            ws):  # fmt: skip
    """The transition event `ev` fired at z: the new contact mode, or -1 if the run failed."""
    if ev == EV_TD:
        return _touchdown(z, t, cmd, act, p, mu, xs, zs, tan, ist, fst, ev_t, ev_kind, ev_z,
                          ev_info, ws)  # fmt: skip
    if ev == EV_VERTEX:
        return _vertex(z, t, cmd, act, p, mu, xs, zs, tan, ist, fst, ev_t, ev_kind, ev_z,
                       ev_info, ws)  # fmt: skip
    mode = settle(z, cmd, act, p, mu, xs, zs, tan, ist, fst, ws[0], ws[18], ws[19])
    if mode < 0:
        _fail(-mode, t, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        return -1
    kind = K_LIFTOFF if mode == FLIGHT else (K_STICK if mode == STICK else K_SLIDE)
    _record_mode(kind, t, z, 0.0, ist, fst, ev_t, ev_kind, ev_z, ev_info)
    return mode


@njit(cache=True, error_model="numpy", inline="always")
def _finite(z):
    for i in range(NZ):
        if not math.isfinite(z[i]):
            return False
    return True


@njit(cache=True, error_model="numpy", inline="always")
def _failing(g):
    """The first fall condition already met (0 if none)."""
    for i in range(EV_FIRST_FALL, NEV):
        if g[i] <= 0.0:
            return EV_FAIL[i]
    return FAIL_NONE


@njit(cache=True, error_model="numpy", inline="always")
def _mode_broken(contact, g):
    """The held command leaves the current contact mode's force inadmissible at once."""
    if contact == STICK:
        return g[EV_CONE_R] <= 0.0 or g[EV_CONE_L] <= 0.0
    if contact == SLIDE:
        return g[EV_LO] <= 0.0
    return False


@njit(cache=True, error_model="numpy")
def advance_interval(
    z, ist, fst, cmd, t_tick, p, xs, zs, tan, opts, ev_t, ev_kind, ev_z, ev_info, ws, row
):
    """Log the tick's row, then integrate the hybrid system over one control interval with
    the command held."""
    act = int(opts[O_ACT])
    dt = opts[O_DT]
    rtol = opts[O_RTOL]
    atol = opts[O_ATOL]
    mu = opts[O_MU]
    z1, zerr, zroot, zapex = ws[2], ws[3], ws[4], ws[6]
    g0, g1 = ws[7], ws[8]
    pc = fst[F_PCX : F_PCY + 1]
    contact = ist[S_CONTACT]
    K = ws[1]
    # the derivative at the tick's start under the new command: the first stage of the first
    # step, and (its contact force and Jc left in the workspace) the events' values
    ok0 = rhs(z, cmd, act, contact, fst, p, K[0], ws)
    ist[S_NFEV] += 1
    event_values(z, contact, cmd, act, p, xs, zs, tan, fst, ist, g0, ws, True)
    n_switch = 0
    while _mode_broken(contact, g0):
        # the new command changes the contact force at once: the mode it admits from here
        prev = contact
        contact = _switch(EV_CONE_R, z, t_tick, cmd, act, p, mu, xs, zs, tan, ist, fst, ev_t,
                          ev_kind, ev_z, ev_info, ws)  # fmt: skip
        if contact < 0:
            return
        ok0 = rhs(z, cmd, act, contact, fst, p, K[0], ws)
        ist[S_NFEV] += 1
        event_values(z, contact, cmd, act, p, xs, zs, tan, fst, ist, g0, ws, True)
        if contact == prev:
            # a force on the mode's boundary that the rates keep in it (the friction demand
            # falls): the boundary's value is <= 0 by round-off only and rises from here
            break
        n_switch += 1
        if n_switch > MAX_EVENTS_PER_TICK:
            _fail(FAIL_ZENO, t_tick, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
            return
    log_row(z, contact, cmd, act, t_tick, p, fst, row, ws, True)
    code = _failing(g0)
    if code != FAIL_NONE:
        _fail(code, t_tick, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        return
    if not ok0:
        _fail(FAIL_SINGULAR, t_tick, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        return
    t = 0.0
    fsal = True  # K[0] holds the derivative at z (valid while the command and z stand)
    while dt - t > 1e-14:
        h = min(fst[F_H], dt - t)
        while True:
            ok = dopri_step(z, h, cmd, act, contact, p, fst, pc, z1, zerr, ws, fsal)
            ist[S_NFEV] += 6 if fsal else 7
            fsal = True
            if not ok:
                _fail(FAIL_SINGULAR, t_tick + t, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
                return
            err = error_norm(z, z1, zerr, rtol, atol)
            if err <= 1.0 and _finite(z1):
                ist[S_NSTEP] += 1
                break
            ist[S_NREJ] += 1
            if not math.isfinite(err):
                err = 1e10
            h *= max(0.1, 0.9 * err**-0.2)
            if h < opts[O_HMIN]:
                code = FAIL_NONFINITE if not _finite(z1) else FAIL_STEP
                _fail(code, t_tick + t, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
                return
        fac = 5.0 if err < 1e-10 else min(5.0, 0.9 * err**-0.2)
        h_next = h * fac
        if h >= dt - t - 1e-14:
            h_next = max(h_next, fst[F_H])  # a step cut by the interval end says little
        fst[F_H] = min(h_next, dt)
        event_values(z1, contact, cmd, act, p, xs, zs, tan, fst, ist, g1, ws, True)
        # earliest state-changing event in this step; the apex is only marked
        ev = -1
        s_ev = h
        s_apex = -1.0
        for i in range(NEV):
            if g0[i] > 0.0 and g1[i] <= 0.0:
                fsal = False  # root finding reuses K
                out = zapex if i == EV_APEX else zroot
                # touch-down fires at TD_TOL penetration (so it re-arms after a lift-off at
                # zero gap) but is located where the gap itself vanishes whenever the step
                # started clear of the ground
                off = TD_TOL if i == EV_TD and g0[i] > 2.0 * TD_TOL else 0.0
                s = _locate(z, h, i, g0, g1, contact, cmd, act, p, fst, pc, xs, zs, tan, ist,
                            out, ws, off)  # fmt: skip
                if i == EV_APEX:
                    s_apex = s
                elif ev < 0 or s < s_ev:
                    ev = i
                    s_ev = s
        if s_apex >= 0.0 and (ev < 0 or s_apex <= s_ev):
            _record(K_APEX, t_tick + t + s_apex, zapex, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ist, ev_t,
                    ev_kind, ev_z, ev_info)  # fmt: skip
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
            dopri_step(z, s_ev, cmd, act, contact, p, fst, pc, z1, zerr, ws, True)
            ist[S_NFEV] += 6
            for i in range(NZ):
                z[i] = z1[i]
        t += s_ev
        te = t_tick + t
        if ev >= EV_FIRST_FALL:
            _fail(EV_FAIL[ev], te, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
            return
        contact = _switch(ev, z, te, cmd, act, p, mu, xs, zs, tan, ist, fst, ev_t, ev_kind,
                          ev_z, ev_info, ws)  # fmt: skip
        if contact < 0:
            return
        n_switch += 1
        if n_switch > MAX_EVENTS_PER_TICK:
            _fail(FAIL_ZENO, te, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
            return
        event_values(z, contact, cmd, act, p, xs, zs, tan, fst, ist, g0, ws)
        code = _failing(g0)
        if code != FAIL_NONE:
            _fail(code, te, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
            return


@njit(cache=True, error_model="numpy", inline="always")
def log_row(z, contact, cmd, act, t, p, fst, row, ws, lam_ready=False):
    """One log row at the tick start. lam_ready: event_values just computed the contact
    force (world frame) into ws[13]."""
    tau, ud, v = ws[10], ws[11], ws[14]
    if contact != FLIGHT:
        if not lam_ready:
            contact_force(z, cmd, act, contact, fst, p, ws)
        lam = ws[13]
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
    q, qd, u = _split(z, ws)
    actuator(q, qd, u, cmd, act, p, tau, ud, z[T_INTERVAL])
    row[C_T] = t
    for i in range(5):
        row[C_Q + i] = q[i]
        row[C_QD + i] = qd[i]
    for i in range(2):
        row[C_U + i] = u[i]
        row[C_UD + i] = ud[i]
        row[C_TAU + i] = tau[i]
        row[C_P + i] = tau[i] * ud[i]
    row[C_WPOS] = z[W_POS_A]
    row[C_WPOS + 1] = z[W_POS_L]
    row[C_PHASE] = 0.0 if contact == FLIGHT else 1.0
    row[C_CONTACT] = contact
    row[C_KE] = kinetic_energy(q, qd, p)
    row[C_PE] = potential_energy(q, p)
    spring_energies(q, u, p, v)
    row[C_SE] = v[0]
    row[C_SE + 1] = v[1]


@njit(cache=True, error_model="numpy", inline="always")
def apply_command(z, cmd, opts, p, fst):
    """Motor level: the motors are put at the commanded positions (velocity held over the
    tick); the spring energy that jump stores or releases is booked as impulsive motor work,
    so the energy accounts stay closed. Force level: optional saturation at the limits;
    the force ramp runs from the last command delivered to this one over the interval.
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
    if act == FORCE_RAMP:
        for j, last in enumerate((F_LASTA, F_LASTL)):
            start = cmd[j] if math.isnan(fst[last]) else fst[last]
            fst[last] = cmd[j]
            cmd[2 + j] = (cmd[j] - start) / opts[O_DT]
            cmd[j] = start


@njit(cache=True, error_model="numpy")
def place_stance(z, p, mu, xs, zs, tan, ist, fst):
    """Pin a foot that starts on the terrain where it stands (stick on its segment, or
    wedged in the concave vertex it stands in); the first tick re-chooses the mode if the
    command makes sticking inadmissible."""
    f = np.empty(2)
    foot(z[IQ : IQ + 5], p, f)
    seg = segment_of(f[0], xs)
    pc = np.array([f[0], tr.height(f[0], xs, zs, tan)])
    g = np.empty(_contact.N_G)
    segment_geometry(seg, mu, xs, zs, tan, g)
    v = _contact.concave_vertex_at(f[0], xs, zs, tan)
    if v >= 0:  # standing in a concave vertex: wedged, with the cone both segments span
        _contact.vertex_geometry(v, mu, xs, zs, tan, g)
    ist[S_SEG] = seg
    ist[S_VERTEX] = v
    ist[S_SIGN] = 0
    ws = dyn_workspace()
    q = z[IQ : IQ + 5]
    qd = z[IQD : IQD + 5]
    project_to_contact_ws(q, qd, p, pc, ws)
    _contact.enter_mode(_contact.C_STICK, z, p, mu, xs, zs, tan, g, ist, fst)


_PTR = types.CPointer(types.float64)
# the controller callback the loop calls (see controller.controller_callback):
# (t, q*, qd*, u*, phase, params*, n_params, state*, n_state, cmd*)
CONTROLLER_SIG = types.void(
    types.float64, _PTR, _PTR, _PTR, types.int64, _PTR, types.int64, _PTR, types.int64, _PTR
)


@njit(cache=True, error_model="numpy")
def run_chunk(
    ctrl, cparams, cstate, z, ist, fst, cmd, k_end, p, xs, zs, tan, opts, log, log_k0, ev_t,
    ev_kind, ev_z, ev_info,
):  # fmt: skip
    """Control ticks up to k_end: the controller callback, then one interval of integration.
    Tick k's row goes to log[k - log_k0] (a chunk buffer of a long run, or the whole log).

    `ctrl` is a first-class C function (CONTROLLER_SIG), so this loop is compiled once and
    cached for every controller; it receives copies of q, q', u, never the state itself."""
    dt = opts[O_DT]
    cap = ev_t.shape[0]
    ws = workspace()
    qc = np.empty(5)
    qdc = np.empty(5)
    uc = np.empty(2)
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
        apply_command(z, cmd, opts, p, fst)
        advance_interval(
            z, ist, fst, cmd, t, p, xs, zs, tan, opts, ev_t, ev_kind, ev_z, ev_info, ws,
            log[k - log_k0],
        )
        ist[S_TICK] = k + 1
    return STATUS_OK
