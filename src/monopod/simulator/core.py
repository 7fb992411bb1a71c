"""Compiled hybrid flight/stance integrator (numba). Normalized units throughout.

One control interval at a time: the controller's command is held (zero-order hold) while an
adaptive Dormand-Prince 5(4) integrator advances the state; touch-down, lift-off, apex and
falls are event functions located by Illinois root finding on the integrator's own step
(bracket 1e-13 in time; events are then exact on the numerical solution, which follows the
true one to the tolerance). In stance, every accepted step is projected back onto the
contact constraint, so constraint drift stays at round-off.

State vector z (NZ entries): q[5], q'[5], u[2] (motor positions), then integrated accounts
(positive motor work per joint, net motor work per joint, joint work, damper dissipation,
impact losses). Net work, joint work and dissipation are smooth and balance the energy to
the integrator's tolerance; positive work integrates max(0, P), whose kinks are not
stepped to, so it is accurate to ~1e-6 relative.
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
    contact_projection_ws,
    forward_dynamics_flat,
    forward_dynamics_ws,
    project_to_contact_ws,
    sea_motor_velocity_for_torque,
    sea_torque,
    spring_energies,
)
from ..model.dynamics import workspace as dyn_workspace
from ..params import P_ALPHA0, P_BA, P_BL, P_KA, P_KL, P_L0

_jitcache.guard(__file__, tr.__file__, _gen.__file__, _dyn.__file__, _params.__file__)

# state layout
NZ = 19
IQ, IQD, IU = 0, 5, 10
W_POS_A, W_POS_L, W_NET_A, W_NET_L, W_JOINT, D_DAMP, E_IMPACT = range(12, 19)
NERR = 12  # error control on q, q', u only; the accounts follow their accuracy

FLIGHT, STANCE = 0, 1
FORCE, MOTOR = 0, 1

# integer run state
S_PHASE, S_TICK, S_NEV, S_FAIL = range(4)
# integrator statistics: accepted steps, rejected steps, derivative evaluations, root-finding
# iterations
S_NSTEP, S_NREJ, S_NFEV, S_NROOT = range(4, 8)
N_IST = 8
# float run state
F_PCX, F_PCY, F_NX, F_NY, F_TFAIL, F_H = range(6)
# options
O_RTOL, O_ATOL, O_MU, O_SAT, O_MODE, O_LIMA, O_LIML, O_DT, O_HMIN = range(9)

# event indices; an event fires when its value goes from > 0 to <= 0
EV_TD, EV_APEX, EV_LO, EV_SLIP, EV_LOW, EV_PITCH, EV_SHORT, EV_LONG = range(8)
NEV = 8
# event kinds recorded in the event log
K_TOUCHDOWN, K_LIFTOFF, K_APEX, K_FAIL = 1, 2, 3, 4
# failure codes
FAIL_NONE, FAIL_LOW, FAIL_PITCH, FAIL_SHORT, FAIL_LONG, FAIL_NONFINITE, FAIL_SLIP = range(7)
FAIL_ZENO, FAIL_STEP, FAIL_SINGULAR = 7, 8, 9
_EV_FAIL = np.array([0, 0, 0, FAIL_SLIP, FAIL_LOW, FAIL_PITCH, FAIL_SHORT, FAIL_LONG])

# log columns (one row per control tick, at the tick's start)
C_T = 0
C_Q = 1
C_QD = 6
C_U = 11
C_UD = 13
C_TAU = 15
C_LAM = 17  # terrain frame: tangential, normal
C_PHASE = 19
C_KE, C_PE = 20, 21
C_SE = 22  # spring energies hip, leg
C_P = 24  # motor power hip, leg
C_WPOS = 26  # cumulative positive motor work hip, leg
NCOL = 28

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
    q, qd, u). q, qd, u receive copies of the state's parts: slicing z would cost a view and
    its reference counting on every call."""
    return (
        dyn_workspace(), np.empty((7, NZ)), np.empty(NZ), np.empty(NZ), np.empty(NZ),
        np.empty(NZ), np.empty(NZ), np.empty(NEV), np.empty(NEV), np.empty(NEV),
        np.empty(2), np.empty(2), np.empty(5), np.empty(2), np.empty(2),
        np.empty(5), np.empty(5), np.empty(2),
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
def actuator(q, qd, u, cmd, mode, p, tau, ud):
    """Joint torques and motor velocities of the SEAs under the held command."""
    if mode == FORCE:
        tau[0] = cmd[0]
        tau[1] = cmd[1]
        sea_motor_velocity_for_torque(q, qd, u, tau, p, ud)
    else:
        ud[0] = cmd[2]
        ud[1] = cmd[3]
        sea_torque(q, qd, u, ud, p, tau)


@njit(cache=True, error_model="numpy", inline="always")
def rhs_flat(z, cmd, mode, stance, p, dz, tau, ud, qdd, lam, q, qd, u, M, L, J, B, A, h, jd, col):
    """State derivative under the held command (explicit scratch arrays: the hot path)."""
    for i in range(5):
        q[i] = z[IQ + i]
        qd[i] = z[IQD + i]
    u[0] = z[IU]
    u[1] = z[IU + 1]
    actuator(q, qd, u, cmd, mode, p, tau, ud)
    ok = forward_dynamics_flat(q, qd, tau, p, stance, qdd, lam, M, L, J, B, A, h, jd, col)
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
    return ok


@njit(cache=True, error_model="numpy", inline="always")
def rhs(z, cmd, mode, stance, p, dz, ws):
    """rhs_flat with the workspace tuple (for tools and benchmarks; not the hot path)."""
    M, L, J, B, A, h, jd, col, _, _ = ws[0]
    return rhs_flat(
        z,
        cmd,
        mode,
        stance,
        p,
        dz,
        ws[10],
        ws[11],
        ws[12],
        ws[13],
        ws[15],
        ws[16],
        ws[17],
        M,
        L,
        J,
        B,
        A,
        h,
        jd,
        col,
    )


@njit(cache=True, error_model="numpy")
def dopri_step(z0, h, cmd, mode, stance, p, pc, z1, zerr, ws, k0_ready=False):
    """One Dormand-Prince step of size h from z0 into z1 (error estimate into zerr).

    In stance the result is projected onto the contact constraint at pc. k0_ready: K[0]
    already holds the derivative at z0 (a retry, or first-same-as-last after a step)."""
    K = ws[1]
    ytmp = ws[5]
    tau, ud, qdd, lam, q, qd, u = ws[10], ws[11], ws[12], ws[13], ws[15], ws[16], ws[17]
    M, L, J, B, A, hh, jd, col, _, _ = ws[0]
    ok = True
    if not k0_ready:
        ok = rhs_flat(
            z0, cmd, mode, stance, p, K[0], tau, ud, qdd, lam, q, qd, u, M, L, J, B, A, hh, jd, col
        )
    for s in range(1, 7):
        # the accounts (work, dissipation) feed nothing back: only their final sum is needed
        n_states = NZ if s == 6 else NERR
        for i in range(n_states):
            acc = 0.0
            for j in range(s):
                acc += _A[s, j] * K[j, i]
            ytmp[i] = z0[i] + h * acc
        ok = (
            rhs_flat(
                ytmp,
                cmd,
                mode,
                stance,
                p,
                K[s],
                tau,
                ud,
                qdd,
                lam,
                q,
                qd,
                u,
                M,
                L,
                J,
                B,
                A,
                hh,
                jd,
                col,
            )
            and ok
        )
    for i in range(NZ):
        z1[i] = ytmp[i]  # stage 7 is the 5th-order solution (FSAL)
        e = 0.0
        for s in range(7):
            e += _E[s] * K[s, i]
        zerr[i] = h * e
    if stance:
        q, qd, _ = _split(z1, ws)
        project_to_contact_ws(q, qd, p, pc, ws[0])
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
def _to_terrain_frame(lam, nrm, out):
    """World-frame contact force -> (tangential, normal) of the terrain at the contact."""
    out[0] = lam[0] * nrm[1] - lam[1] * nrm[0]
    out[1] = lam[0] * nrm[0] + lam[1] * nrm[1]


@njit(cache=True, error_model="numpy", inline="always")
def contact_force_terrain(z, cmd, mode, p, nrm, out, ws):
    """Stance contact force in the terrain frame: (tangential, normal)."""
    tau, ud, qdd, lam = ws[10], ws[11], ws[12], ws[13]
    q, qd, u = _split(z, ws)
    actuator(q, qd, u, cmd, mode, p, tau, ud)
    forward_dynamics_ws(q, qd, tau, p, True, qdd, lam, ws[0])
    _to_terrain_frame(lam, nrm, out)


@njit(cache=True, error_model="numpy", inline="always")
def event_values(z, phase, cmd, mode, p, xs, zs, tan, nrm, mu, g, ws, after_step=False):
    """Event function values at z. after_step: z was just produced by dopri_step, whose last
    stage left the contact force at z in the workspace (saves one dynamics solve)."""
    q, qd, _ = _split(z, ws)
    v = ws[14]
    for i in range(NEV):
        g[i] = 1.0
    if phase == FLIGHT:
        foot(q, p, v)
        # the tolerance re-arms touch-down right after a lift-off at zero gap
        g[EV_TD] = v[1] - tr.height(v[0], xs, zs, tan) + TD_TOL
        com_velocity(q, qd, p, v)
        g[EV_APEX] = v[1]
    else:
        if after_step:
            _to_terrain_frame(ws[13], nrm, v)
        else:
            contact_force_terrain(z, cmd, mode, p, nrm, v, ws)
        g[EV_LO] = v[1]
        if mu > 0.0:
            g[EV_SLIP] = mu * v[1] - abs(v[0])
    g[EV_LOW] = q[1] - tr.height(q[0], xs, zs, tan) - 0.5
    g[EV_PITCH] = 0.5 * math.pi - abs(q[2])
    g[EV_SHORT] = q[4] - 0.5
    g[EV_LONG] = 1.5 - q[4]


@njit(cache=True, error_model="numpy")
def _locate(z0, h, ev, g0v, g1v, phase, cmd, mode, p, pc, xs, zs, tan, nrm, mu, zs_out, ws, ist,
            offset=0.0):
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
        dopri_step(z0, s, cmd, mode, phase == STANCE, p, pc, zs_out, zerr, ws, True)
        s_done = s
        ist[S_NROOT] += 1
        ist[S_NFEV] += 6
        event_values(zs_out, phase, cmd, mode, p, xs, zs, tan, nrm, mu, g, ws, True)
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
        dopri_step(z0, b, cmd, mode, phase == STANCE, p, pc, zs_out, zerr, ws, True)
        ist[S_NFEV] += 6
    return b


@njit(cache=True, error_model="numpy")
def _record(kind, t, z, info0, info1, info2, info3, info4, ist, ev_t, ev_kind, ev_z, ev_info):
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
    ist[S_NEV] = n + 1


@njit(cache=True, error_model="numpy")
def _touchdown(z, t, p, xs, zs, tan, ist, fst, ev_t, ev_kind, ev_z, ev_info, ws):
    """Plastic impact: pin the foot where it meets the terrain, project the velocities."""
    q = z[IQ : IQ + 5]
    qd = z[IQD : IQD + 5]
    f = ws[14]
    foot(q, p, f)
    fst[F_PCX] = f[0]
    fst[F_PCY] = tr.height(f[0], xs, zs, tan)
    tr.normal_at(f[0], xs, zs, tan, f)
    fst[F_NX] = f[0]
    fst[F_NY] = f[1]
    ke_before = kinetic_energy(q, qd, p)
    # remove the located root's residual gap, then the plastic impact
    qd_tmp = ws[12]
    for i in range(5):
        qd_tmp[i] = qd[i]
    project_to_contact_ws(q, qd_tmp, p, fst[F_PCX : F_PCY + 1], ws[0])
    contact_projection_ws(q, qd, p, qd, ws[13], ws[0])
    loss = ke_before - kinetic_energy(q, qd, p)
    z[E_IMPACT] += loss
    ist[S_PHASE] = STANCE
    _record(
        K_TOUCHDOWN,
        t,
        z,
        fst[F_PCX],
        fst[F_PCY],
        fst[F_NX],
        fst[F_NY],
        loss,
        ist,
        ev_t,
        ev_kind,
        ev_z,
        ev_info,
    )


@njit(cache=True, error_model="numpy")
def _liftoff(t, z, ist, fst, ev_t, ev_kind, ev_z, ev_info):
    """The foot leaves the contact point: flight from here."""
    ist[S_PHASE] = FLIGHT
    _record(K_LIFTOFF, t, z, fst[F_PCX], fst[F_PCY], fst[F_NX], fst[F_NY], 0.0, ist, ev_t,
            ev_kind, ev_z, ev_info)  # fmt: skip


@njit(cache=True, error_model="numpy")
def _fail(code, t, z, ist, fst, ev_t, ev_kind, ev_z, ev_info):
    ist[S_FAIL] = code
    fst[F_TFAIL] = t
    _record(K_FAIL, t, z, 0.0, 0.0, 0.0, 0.0, float(code), ist, ev_t, ev_kind, ev_z, ev_info)


@njit(cache=True, error_model="numpy", inline="always")
def _finite(z):
    for i in range(NZ):
        if not math.isfinite(z[i]):
            return False
    return True


@njit(cache=True, error_model="numpy", inline="always")
def _failing(g):
    """The first failure condition already met (0 if none)."""
    for i in range(EV_SLIP, NEV):
        if g[i] <= 0.0:
            return _EV_FAIL[i]
    return FAIL_NONE


@njit(cache=True, error_model="numpy")
def advance_interval(
    z, ist, fst, cmd, t_tick, p, xs, zs, tan, opts, ev_t, ev_kind, ev_z, ev_info, ws, row
):
    """Log the tick's row, then integrate the hybrid system over one control interval with
    the command held."""
    mode = int(opts[O_MODE])
    dt = opts[O_DT]
    rtol = opts[O_RTOL]
    atol = opts[O_ATOL]
    mu = opts[O_MU]
    z1, zerr, zroot, zapex = ws[2], ws[3], ws[4], ws[6]
    g0, g1 = ws[7], ws[8]
    pc = fst[F_PCX : F_PCY + 1]
    nrm = fst[F_NX : F_NY + 1]
    phase = ist[S_PHASE]
    event_values(z, phase, cmd, mode, p, xs, zs, tan, nrm, mu, g0, ws)
    if phase == STANCE and g0[EV_LO] <= 0.0:
        # the new command pulls the foot off the ground at once
        phase = FLIGHT
        _liftoff(t_tick, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        event_values(z, phase, cmd, mode, p, xs, zs, tan, nrm, mu, g0, ws)
    log_row(z, phase, cmd, mode, t_tick, p, nrm, row, ws, True)
    code = _failing(g0)
    if code != FAIL_NONE:  # e.g. a new command that breaks the friction limit at once
        _fail(code, t_tick, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        return
    t = 0.0
    n_switch = 0
    fsal = False  # K[0] holds the derivative at z (valid while the command and z stand)
    K = ws[1]
    while dt - t > 1e-14:
        h = min(fst[F_H], dt - t)
        stance = phase == STANCE
        while True:
            ok = dopri_step(z, h, cmd, mode, stance, p, pc, z1, zerr, ws, fsal)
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
        event_values(z1, phase, cmd, mode, p, xs, zs, tan, nrm, mu, g1, ws, True)
        # earliest state-changing event in this step; the apex is only marked
        ev = -1
        s_ev = h
        s_apex = -1.0
        for i in range(NEV):
            if g0[i] > 0.0 and g1[i] <= 0.0 and (i != EV_APEX or phase == FLIGHT):
                fsal = False  # root finding reuses K
                out = zapex if i == EV_APEX else zroot
                # touch-down fires at TD_TOL penetration (so it re-arms after a lift-off at
                # zero gap) but is located where the gap itself vanishes whenever the step
                # started clear of the ground
                off = TD_TOL if i == EV_TD and g0[i] > 2.0 * TD_TOL else 0.0
                s = _locate(z, h, i, g0, g1, phase, cmd, mode, p, pc, xs, zs, tan, nrm, mu, out,
                            ws, ist, off)  # fmt: skip
                if i == EV_APEX:
                    s_apex = s
                elif ev < 0 or s < s_ev:
                    ev = i
                    s_ev = s
        if s_apex >= 0.0 and (ev < 0 or s_apex <= s_ev):
            _record(K_APEX, t_tick + t + s_apex, zapex, 0.0, 0.0, 0.0, 0.0, 0.0, ist, ev_t,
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
            dopri_step(z, s_ev, cmd, mode, stance, p, pc, z1, zerr, ws, True)
            ist[S_NFEV] += 6
            for i in range(NZ):
                z[i] = z1[i]
        t += s_ev
        te = t_tick + t
        if ev == EV_TD:
            _touchdown(z, te, p, xs, zs, tan, ist, fst, ev_t, ev_kind, ev_z, ev_info, ws)
            phase = STANCE
            ft = ws[14]
            contact_force_terrain(z, cmd, mode, p, nrm, ft, ws)
            if ft[1] <= 0.0:  # touch-and-go: the impact leaves no compressive force
                phase = FLIGHT
                _liftoff(te, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        elif ev == EV_LO:
            phase = FLIGHT
            _liftoff(te, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        else:
            _fail(_EV_FAIL[ev], te, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
            return
        n_switch += 1
        if n_switch > MAX_EVENTS_PER_TICK:
            _fail(FAIL_ZENO, te, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
            return
        event_values(z, phase, cmd, mode, p, xs, zs, tan, nrm, mu, g0, ws)
        code = _failing(g0)
        if code != FAIL_NONE:  # e.g. the impact leaves the contact force outside the cone
            _fail(code, te, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
            return


@njit(cache=True, error_model="numpy", inline="always")
def log_row(z, phase, cmd, mode, t, p, nrm, row, ws, lam_ready=False):
    """One log row at the tick start. lam_ready: event_values just computed the stance
    contact force (terrain frame) into ws[14]."""
    tau, ud, v = ws[10], ws[11], ws[14]
    if phase == STANCE:
        if not lam_ready:
            contact_force_terrain(z, cmd, mode, p, nrm, v, ws)
        row[C_LAM] = v[0]
        row[C_LAM + 1] = v[1]
    else:
        row[C_LAM] = 0.0
        row[C_LAM + 1] = 0.0
    q, qd, u = _split(z, ws)
    actuator(q, qd, u, cmd, mode, p, tau, ud)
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
    row[C_PHASE] = phase
    row[C_KE] = kinetic_energy(q, qd, p)
    row[C_PE] = potential_energy(q, p)
    spring_energies(q, u, p, v)
    row[C_SE] = v[0]
    row[C_SE + 1] = v[1]


@njit(cache=True, error_model="numpy", inline="always")
def apply_command(z, cmd, opts, p):
    """Motor level: the motors are put at the commanded positions (velocity held over the
    tick); the spring energy that jump stores or releases is booked as impulsive motor work,
    so the energy accounts stay closed. Force level: optional saturation at the limits."""
    if int(opts[O_MODE]) == MOTOR:
        for j, (kk, rest) in enumerate(((P_KA, P_ALPHA0), (P_KL, P_L0))):
            d_old = p[rest] + z[IU + j] - z[IQ + 3 + j]
            d_new = p[rest] + cmd[j] - z[IQ + 3 + j]
            dw = 0.5 * p[kk] * (d_new * d_new - d_old * d_old)
            z[W_NET_A + j] += dw
            if dw > 0.0:
                z[W_POS_A + j] += dw
            z[IU + j] = cmd[j]
    elif opts[O_SAT] > 0.0:
        cmd[0] = min(max(cmd[0], -opts[O_LIMA]), opts[O_LIMA])
        cmd[1] = min(max(cmd[1], -opts[O_LIML]), opts[O_LIML])


_PTR = types.CPointer(types.float64)
# the controller callback the loop calls (see controller.controller_callback):
# (t, q*, qd*, u*, phase, params*, n_params, state*, n_state, cmd*)
CONTROLLER_SIG = types.void(
    types.float64, _PTR, _PTR, _PTR, types.int64, _PTR, types.int64, _PTR, types.int64, _PTR
)


@njit(cache=True, error_model="numpy")
def run_chunk(
    ctrl, cparams, cstate, z, ist, fst, cmd, k_end, p, xs, zs, tan, opts, log, ev_t, ev_kind,
    ev_z, ev_info,
):  # fmt: skip
    """Control ticks up to k_end: the controller callback, then one interval of integration.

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
        ctrl(t, qc.ctypes, qdc.ctypes, uc.ctypes, ist[S_PHASE], cparams.ctypes, cparams.size,
             cstate.ctypes, cstate.size, cmd.ctypes)  # fmt: skip
        apply_command(z, cmd, opts, p)
        advance_interval(
            z, ist, fst, cmd, t, p, xs, zs, tan, opts, ev_t, ev_kind, ev_z, ev_info, ws, log[k]
        )
        ist[S_TICK] = k + 1
    return STATUS_OK
