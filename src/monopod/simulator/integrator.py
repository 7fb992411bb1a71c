"""The integrator of the hybrid simulator: the flow of the current contact mode (`rhs_flat`,
`rhs`) and one adaptive Dormand-Prince 5(4) step with its error norm. Normalized units."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import _jitcache
from .. import params as _params
from .. import terrain as tr
from .._inner import inner_njit
from ..model import _generated as _gen
from ..model import dynamics as _dyn
from ..model.dynamics import (
    project_to_contact_ws,
    project_to_line_ws,
)
from ..model.dynamics import workspace as dyn_workspace
from ..params import P_ALPHA0, P_BA, P_BL, P_KA, P_KL, P_L0
from . import contact as _contact
from . import layout as _layout
from .contact import (
    actuator,
    contact_dynamics,
    held_velocity,
)
from .layout import (
    D_DAMP,
    D_FRIC,
    E_IMPACT,
    F_DX,
    F_DY,
    F_NX,
    F_NY,
    F_PCX,
    F_PCY,
    FLIGHT,
    FORCE_RAMP,
    IQ,
    IQD,
    IU,
    MOTOR,
    NERR,
    NEV,
    NZ,
    O_ACT,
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
    Contact,
    Flow,
    ModeScratch,
    Workspace,
)

_jitcache.guard(__file__, tr.__file__, _gen.__file__, _dyn.__file__, _params.__file__,
                _contact.__file__, _layout.__file__)

# Compile time (issue 19; `tools/compile_profile.py` measures it). numba's IR-level inlining
# (inline="always") types the callee's body again at every call site, nested inlines again
# inside each: it is kept only for small leaves and for kernels with one or two call sites
# that inline nothing big themselves, where it saves a library that would link and optimize
# its whole subtree once more. A constant argument (a layout index, True) is typed as a
# literal and compiles the callee once per value: calls pass np.int64(...) or these.
_TRUE, _FALSE = np.bool_(True), np.bool_(False)
# The kernels take their arrays in named bundles (layout.Model, Run, Workspace, Flow). numba
# counts references to every array of a bundle at each call, which in the kernels run many
# times a step costs more than their arithmetic: those (rhs_flat, dopri_step, event_values,
# the actuator and the dynamics they call) are compiled with _nrt=False. They allocate
# nothing and keep no array past the call; the caller owns every array they touch.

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



@inner_njit(cache=True, error_model="numpy")
def workspace():
    """The integrator's scratch (layout.Workspace), allocated once per run chunk."""
    flow = Flow(np.empty(5), np.empty(5), np.empty(2), np.empty(2), np.empty(2), np.empty(5),
                np.empty(2), dyn_workspace())  # fmt: skip
    return Workspace(flow, np.empty((7, NZ)), np.empty(NZ), np.empty(NZ), np.empty(NZ),
                     np.empty(NZ), np.empty(NZ), np.empty(NEV), np.empty(NEV), np.empty(NEV),
                     np.empty(2))  # fmt: skip


@inner_njit(cache=True, error_model="numpy")
def mode_scratch():
    """The jumps' scratch (layout.ModeScratch), allocated once per run chunk."""
    return ModeScratch(np.empty(5), np.empty(5), np.empty(2), np.empty(5), np.empty(5),
                       np.empty(2), np.empty(2), np.empty(2), np.empty(5), np.empty(2),
                       np.empty(2), np.empty(2), np.empty(5), np.empty(2),
                       np.empty(_contact.N_G), np.zeros(4), np.empty(4))  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def _split(z, f):
    """Copy q, q', u out of the state vector into the flow's f; returns them."""
    q, qd, u = f.q, f.qd, f.u
    for i in range(5):
        q[i] = z[IQ + i]
        qd[i] = z[IQD + i]
    u[0] = z[IU]
    u[1] = z[IU + 1]
    return q, qd, u


@inner_njit(cache=True, error_model="numpy", _nrt=False)
def rhs_flat(z, dz, contact, cmd, act, fst, p, f):
    """State derivative under the held command in the given contact mode into dz; f: the
    flow's scratch (layout.Flow; the hot path: its few arrays are all it passes)."""
    q, qd, u = f.q, f.qd, f.u
    tau, ud, qdd, lam = f.tau, f.ud, f.qdd, f.lam
    for i in range(5):
        q[i] = z[IQ + i]
        qd[i] = z[IQD + i]
    u[0] = z[IU]
    u[1] = z[IU + 1]
    actuator(f, cmd, act, p, z[T_INTERVAL])
    ok = contact_dynamics(f, p, Contact(contact, fst[F_NX], fst[F_NY], fst[F_DX], fst[F_DY]))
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
        J = f.dyn.J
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
def _decays(h, p):
    """exp(-(k / b) c h) of each spring at the distinct stage times c h of a step (c = 1/5,
    3/10, 4/5, 8/9, 1; _STAGE_DECAY maps a stage to its entry): five exponentials per
    spring and step."""
    la = p[P_KA] / p[P_BA] * h
    ll = p[P_KL] / p[P_BL] * h
    ea = (math.exp(-la * 0.2), math.exp(-la * 0.3), math.exp(-la * 0.8),
          math.exp(-la * (8.0 / 9.0)), math.exp(-la))  # fmt: skip
    el = (math.exp(-ll * 0.2), math.exp(-ll * 0.3), math.exp(-ll * 0.8),
          math.exp(-ll * (8.0 / 9.0)), math.exp(-ll))  # fmt: skip
    return ea, el


_STAGE_DECAY = (4, 0, 1, 2, 3, 4, 4)  # stage s -> its entry of _decays (stage 0 unused)


@njit(cache=True, error_model="numpy", inline="always")
def _deflection(d0, tau0, slope, k, b, t0, s, decay):
    """The SEA spring's deflection d = rest + u - q_j at the interval time t0 + s under the
    ideal force loop, exactly: d' = (tau(t) - k d) / b with tau = tau0 + slope t (a held
    force: slope 0), d(t0) = d0; decay = exp(-(k / b) s). Its particular solution is
    tau(t) / k - slope b / k^2."""
    c = slope * b / (k * k)
    return (tau0 + slope * (t0 + s)) / k - c + (d0 - (tau0 + slope * t0) / k + c) * decay


@njit(cache=True, error_model="numpy", inline="always")
def _deflection_work(d0, tau0, slope, k, b, t0, h, decay):
    """Over the step of length h from the interval time t0, exactly (the flow of
    `_deflection`; decay = exp(-(k / b) h)): the motor's work on the spring-damper,
    int tau d' dt, and the damper's dissipation, int b d'^2 dt, with
    d' = slope / k - (k / b) B exp(-(k / b) s)."""
    lam = k / b
    x = lam * h
    if x < 1e-3:  # a short step (root finding): without the cancellations
        om = -math.expm1(-x)  # 1 - exp(-x)
        om2 = -math.expm1(-2.0 * x)  # 1 - exp(-2 x)
        om1 = x * x * (0.5 - x / 3.0 + x * x / 8.0)  # 1 - exp(-x) (1 + x)
    else:
        om = 1.0 - decay
        om2 = om * (1.0 + decay)
        om1 = om - x * decay
    big_b = d0 - (tau0 + slope * t0) / k + slope * b / (k * k)
    alpha = tau0 + slope * t0
    r = slope / k
    work = r * (alpha * h + 0.5 * slope * h * h) - big_b * (alpha * om + slope * om1 / lam)
    damp = b * (r * r * h - 2.0 * r * big_b * om) + 0.5 * k * big_b * big_b * om2
    return work, damp


@njit(cache=True, error_model="numpy", inline="always")
def _exact_motors(z0, y, s, i_decay, ea, el, cmd, act, p):
    """Force level: the motor positions of the stage state y (at s into the step from z0;
    ea[i_decay], el[i_decay] its decays) from its joint coordinates and the spring
    deflections' exact flow (the force loop's relaxation, rate k/b: what capped the step
    under the 1 kHz tick at rtol 1e-9)."""
    t0 = z0[T_INTERVAL]
    ramp = act == FORCE_RAMP
    for j in range(2):
        if held_velocity(act, cmd, j):
            continue  # (its motor integrates with the rest)
        if j == 0:
            k, b, rest, e = p[P_KA], p[P_BA], p[P_ALPHA0], ea[i_decay]
        else:
            k, b, rest, e = p[P_KL], p[P_BL], p[P_L0], el[i_decay]
        slope = cmd[2 + j] if ramp else 0.0
        d0 = rest + z0[IU + j] - z0[IQ + 3 + j]
        y[IU + j] = y[IQ + 3 + j] + _deflection(d0, cmd[j], slope, k, b, t0, s, e) - rest


@njit(cache=True, error_model="numpy", inline="always")
def _exact_accounts(z0, h, z1, K, ea, el, cmd, act, p):
    """Force level: the parts of the motor work and the damper dissipation that the spring
    deflections' relaxation carries, integrated exactly over the step in place of the
    stages' quadrature (its error, systematic at a 1 ms step, would drift the energy
    account); the positive work too where the motor power keeps its sign over the step."""
    t0 = z0[T_INTERVAL]
    ramp = act == FORCE_RAMP
    dq = 0.0
    dex = 0.0
    for j in range(2):
        if held_velocity(act, cmd, j):
            continue  # (the stages' quadrature books its work)
        if j == 0:
            k, b, rest, e = p[P_KA], p[P_BA], p[P_ALPHA0], ea[4]
        else:
            k, b, rest, e = p[P_KL], p[P_BL], p[P_L0], el[4]
        slope = cmd[2 + j] if ramp else 0.0
        d0 = rest + z0[IU + j] - z0[IQ + 3 + j]
        work, damp = _deflection_work(d0, cmd[j], slope, k, b, t0, h, e)
        wq = 0.0
        same_sign = True
        for s in range(6):
            dd = K[s, IU + j] - K[s, IQ + 3 + j]  # d' at the stage: u' - q_j'
            tau = cmd[j] + slope * (t0 + _C[s] * h)
            wq += _A[6, s] * tau * dd
            dq += _A[6, s] * b * dd * dd
            if not K[s, W_NET_A + j] > 0.0:
                same_sign = False
        corr = work - h * wq
        z1[W_NET_A + j] += corr
        if same_sign:
            z1[W_POS_A + j] += corr
        dex += damp
    z1[D_DAMP] += dex - h * dq


@inner_njit(cache=True, error_model="numpy", _nrt=False)
def dopri_step(z0, h, z1, contact, model, run, ws, k0_ready=False):
    """One Dormand-Prince step of size h from z0 into z1 (error estimate into ws.zerr).

    At force level the motor positions follow the spring deflections' exact flow (a linear
    relaxation that the joint coordinates do not feel: the joints see the commanded force),
    at every stage and at the step's end, and leave the error control; the accounts
    integrate the motor power and damping at those exact stage values. In contact the
    result is projected onto the active constraint (pin at the contact point, or the
    sliding segment's line). k0_ready: K[0] already holds the derivative at z0 (a retry,
    or first-same-as-last after a step)."""
    K, ytmp, zerr, f = ws.K, ws.ytmp, ws.zerr, ws.flow
    p, cmd, fst = model.p, run.cmd, run.fst
    act = int(model.opts[O_ACT])
    exact_u = act != MOTOR
    ea, el = _decays(h, p) if exact_u else ((1.0,) * 5, (1.0,) * 5)
    ok = True
    if not k0_ready:
        ok = rhs_flat(z0, K[0], contact, cmd, act, fst, p, f)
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
        if exact_u:
            _exact_motors(z0, ytmp, _C[s] * h, _STAGE_DECAY[s], ea, el, cmd, act, p)
        ok = rhs_flat(ytmp, K[s], contact, cmd, act, fst, p, f) and ok
    for i in range(NZ):
        z1[i] = ytmp[i]  # stage 7 is the 5th-order solution (FSAL)
        e = 0.0
        for s in range(7):
            e += _E[s] * K[s, i]
        zerr[i] = h * e
    if exact_u:
        for j in range(2):
            if not held_velocity(act, cmd, j):
                zerr[IU + j] = 0.0
        _exact_accounts(z0, h, z1, K, ea, el, cmd, act, p)
    if contact != FLIGHT:
        q, qd, _ = _split(z1, f)
        pc = fst[F_PCX : F_PCY + 1]
        if contact == STICK:
            project_to_contact_ws(q, qd, p, pc, f.dyn)
        else:
            project_to_line_ws(q, qd, p, pc, fst[F_NX], fst[F_NY], f.dyn)
        for i in range(5):
            z1[IQ + i] = q[i]
            z1[IQD + i] = qd[i]
        if exact_u:  # the deflection stays the exact one
            _exact_motors(z0, z1, h, np.int64(4), ea, el, cmd, act, p)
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
