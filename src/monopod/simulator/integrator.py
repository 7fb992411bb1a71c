"""The integrator of the hybrid simulator: the flow of the current contact mode (`rhs_flat`,
`rhs`) and one adaptive Dormand-Prince 5(4) step with its error norm. Normalized units."""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import _jitcache
from .. import params as _params
from .. import terrain as tr
from ..model import _generated as _gen
from ..model import dynamics as _dyn
from ..model.dynamics import (
    project_to_contact_ws,
    project_to_line_ws,
)
from ..model.dynamics import workspace as dyn_workspace
from ..params import P_BA, P_BL
from . import contact as _contact
from . import layout as _layout
from .contact import (
    actuator,
    contact_dynamics,
)
from .layout import (
    D_DAMP,
    D_FRIC,
    E_IMPACT,
    F_DX,
    F_DY,
    F_NX,
    F_NY,
    FLIGHT,
    IQ,
    IQD,
    IU,
    N_CMD,
    NERR,
    NEV,
    NZ,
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

# Compile time (issue 19; `tools/compile_profile.py` measures it). numba's IR-level inlining
# (inline="always") types the callee's body again at every call site, nested inlines again
# inside each: it is kept only for small leaves and for kernels with one or two call sites
# that inline nothing big themselves, where it saves a library that would link and optimize
# its whole subtree once more. A constant argument (a layout index, True) is typed as a
# literal and compiles the callee once per value: calls pass np.int64(...) or these.
_TRUE, _FALSE = np.bool_(True), np.bool_(False)

# Dormand-Prince 5(4) tableau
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


@njit(cache=True, error_model="numpy")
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
