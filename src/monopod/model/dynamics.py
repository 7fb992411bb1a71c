"""Compiled rigid-body and series-elastic-actuator dynamics built on the generated EoM.

Everything here is numba-compiled and allocation-light so that the simulator's integrator
and a controller's inverse dynamics can call it per step. Units are normalized.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..params import P_ALPHA0, P_BA, P_BL, P_KA, P_KL, P_L0
from ._generated import (
    bias,
    contact_jacobian,
    contact_jacobian_dot_qd,
    foot,
    mass_matrix,
)

NQ = 5


@njit(cache=True, error_model="numpy", inline="always")
def cholesky5(M, L):
    """Lower Cholesky factor of the 5x5 SPD matrix M into L, with the reciprocal of the
    diagonal stored on L's diagonal (solves then multiply instead of divide).
    Returns False if M is not positive definite."""
    for i in range(NQ):
        for j in range(i + 1):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if s <= 0.0:
                    return False
                L[i, i] = 1.0 / np.sqrt(s)
            else:
                L[i, j] = s * L[j, j]
    return True


@njit(cache=True, error_model="numpy", inline="always")
def cho_solve5(L, b, x):
    """Solve M x = b with L from cholesky5 (x may alias b)."""
    for i in range(NQ):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s * L[i, i]
    for i in range(NQ - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, NQ):
            s -= L[k, i] * x[k]
        x[i] = s * L[i, i]


@njit(cache=True, error_model="numpy")
def sea_spring_deflection(q, u, p, out):
    """Spring deflections [alpha0 + u_a - alpha, l0 + u_l - l]."""
    out[0] = p[P_ALPHA0] + u[0] - q[3]
    out[1] = p[P_L0] + u[1] - q[4]


@njit(cache=True, error_model="numpy", inline="always")
def sea_torque(q, qd, u, ud, p, out):
    """Joint torque/force of the series elastic actuators for motor state (u, u')."""
    out[0] = p[P_KA] * (p[P_ALPHA0] + u[0] - q[3]) + p[P_BA] * (ud[0] - qd[3])
    out[1] = p[P_KL] * (p[P_L0] + u[1] - q[4]) + p[P_BL] * (ud[1] - qd[4])


@njit(cache=True, error_model="numpy", inline="always")
def sea_motor_velocity_for_torque(q, qd, u, tau, p, out):
    """Ideal SEA force loop: the motor velocity that makes the actuator deliver tau (b > 0)."""
    out[0] = qd[3] + (tau[0] - p[P_KA] * (p[P_ALPHA0] + u[0] - q[3])) / p[P_BA]
    out[1] = qd[4] + (tau[1] - p[P_KL] * (p[P_L0] + u[1] - q[4])) / p[P_BL]


@njit(cache=True, error_model="numpy", inline="always")
def spring_energies(q, u, p, out):
    out[0] = 0.5 * p[P_KA] * (p[P_ALPHA0] + u[0] - q[3]) ** 2
    out[1] = 0.5 * p[P_KL] * (p[P_L0] + u[1] - q[4]) ** 2


@njit(cache=True, error_model="numpy")
def workspace():
    """Scratch arrays for the *_ws kernels, allocated once per run instead of per call:
    (M, L, J, B, A, h, jd, col, f, y)."""
    return (
        np.empty((NQ, NQ)),
        np.empty((NQ, NQ)),
        np.empty((2, NQ)),
        np.empty((NQ, 2)),
        np.empty((2, 2)),
        np.empty(NQ),
        np.empty(2),
        np.empty(NQ),
        np.empty(2),
        np.empty(2),
    )


@njit(cache=True, error_model="numpy", inline="always")
def _constraint_terms(q, p, L, J, B, A, col):
    """With L the Cholesky factor of M(q): J = Jc(q), B = M^-1 Jc^T, A = Jc M^-1 Jc^T."""
    contact_jacobian(q, p, J)
    for c in range(2):
        for i in range(NQ):
            col[i] = J[c, i]
        cho_solve5(L, col, col)
        for i in range(NQ):
            B[i, c] = col[i]
    for r in range(2):
        for c in range(2):
            s = 0.0
            for i in range(NQ):
                s += J[r, i] * B[i, c]
            A[r, c] = s


@njit(cache=True, error_model="numpy", inline="always")
def _solve2(A, r0, r1, out):
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    out[0] = (A[1, 1] * r0 - A[0, 1] * r1) / det
    out[1] = (-A[1, 0] * r0 + A[0, 0] * r1) / det


@njit(cache=True, error_model="numpy", inline="always")
def forward_dynamics_ws(q, qd, tau, p, stance, qdd, lam, ws):
    """q'' (and contact force lam, world frame) of M q'' + h = S^T tau + Jc^T lam.

    In stance the foot is pinned: Jc q'' = -Jc' q'. Returns False if M is not SPD.
    """
    M, L, J, B, A, h, jd, col, _, _ = ws
    mass_matrix(q, p, M)
    bias(q, qd, p, h)
    if not cholesky5(M, L):
        return False
    for i in range(NQ):
        qdd[i] = -h[i]
    qdd[3] += tau[0]
    qdd[4] += tau[1]
    cho_solve5(L, qdd, qdd)  # unconstrained acceleration
    if not stance:
        lam[0] = 0.0
        lam[1] = 0.0
        return True
    _constraint_terms(q, p, L, J, B, A, col)
    contact_jacobian_dot_qd(q, qd, p, jd)
    r0 = -jd[0]
    r1 = -jd[1]
    for i in range(NQ):
        r0 -= J[0, i] * qdd[i]
        r1 -= J[1, i] * qdd[i]
    _solve2(A, r0, r1, lam)
    for i in range(NQ):
        qdd[i] += B[i, 0] * lam[0] + B[i, 1] * lam[1]
    return True


@njit(cache=True, error_model="numpy")
def forward_dynamics(q, qd, tau, p, stance, qdd, lam):
    return forward_dynamics_ws(q, qd, tau, p, stance, qdd, lam, workspace())


@njit(cache=True, error_model="numpy", inline="always")
def contact_projection_ws(q, qd, p, qd_out, impulse, ws):
    """Plastic impact map qd+ = (I - M^-1 Jc^T (Jc M^-1 Jc^T)^-1 Jc) qd and its impulse
    (world frame, on the foot). qd_out may alias qd."""
    M, L, J, B, A, _, _, col, _, _ = ws
    mass_matrix(q, p, M)
    cholesky5(M, L)
    _constraint_terms(q, p, L, J, B, A, col)
    v0 = v1 = 0.0
    for i in range(NQ):
        v0 += J[0, i] * qd[i]
        v1 += J[1, i] * qd[i]
    _solve2(A, -v0, -v1, impulse)
    for i in range(NQ):
        qd_out[i] = qd[i] + B[i, 0] * impulse[0] + B[i, 1] * impulse[1]


@njit(cache=True, error_model="numpy")
def contact_projection(q, qd, p, qd_out, impulse):
    contact_projection_ws(q, qd, p, qd_out, impulse, workspace())


@njit(cache=True, error_model="numpy", inline="always")
def project_to_contact_ws(q, qd, p, pc, ws):
    """Put the foot back on the contact point pc with zero velocity (Gauss-Newton in the
    mass metric), removing the integrator's drift off the stance constraint in place.

    The drift per step is ~1e-12, so one Newton step usually suffices; the velocity
    projection reuses that step's factorization (its Jacobian is off by the drift only)."""
    M, L, J, B, A, _, imp, col, f, y = ws
    for it in range(4):
        foot(q, p, f)
        e0 = f[0] - pc[0]
        e1 = f[1] - pc[1]
        if it > 0 and abs(e0) < 1e-14 and abs(e1) < 1e-14:
            break
        mass_matrix(q, p, M)
        cholesky5(M, L)
        _constraint_terms(q, p, L, J, B, A, col)
        _solve2(A, e0, e1, y)
        for i in range(NQ):
            q[i] -= B[i, 0] * y[0] + B[i, 1] * y[1]
    v0 = v1 = 0.0
    for i in range(NQ):
        v0 += J[0, i] * qd[i]
        v1 += J[1, i] * qd[i]
    _solve2(A, v0, v1, imp)
    for i in range(NQ):
        qd[i] -= B[i, 0] * imp[0] + B[i, 1] * imp[1]


@njit(cache=True, error_model="numpy")
def project_to_contact(q, qd, p, pc):
    project_to_contact_ws(q, qd, p, pc, workspace())
