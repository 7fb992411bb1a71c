"""Compiled rigid-body and series-elastic-actuator dynamics built on the generated EoM.

Everything here is numba-compiled and allocation-light so that the simulator's integrator
and a controller's inverse dynamics can call it per step. Units are normalized.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from .. import _jitcache
from .. import params as _params
from .._inner import inner_njit
from ..params import P_ALPHA0, P_BA, P_BL, P_KA, P_KL, P_L0
from ._generated import (
    contact_jacobian,
    flight_terms,
    foot,
    mass_matrix,
    stance_terms,
)

_jitcache.guard(__file__, _params.__file__, __file__.replace("dynamics.py", "_generated.py"))

NQ = 5

# the dynamics' scratch (one argument, read by name): M, its factor_mass factor L, the contact
# Jacobian J, B = M^-1 J^T, W = A = J M^-1 J^T, the bias h, J' q' (jd), a column, the foot
# point f and the 2x2 solve's result y (the projections' multipliers)
DynScratch = namedtuple("DynScratch", ["M", "L", "J", "B", "A", "h", "jd", "col", "f", "y"])
# the forward dynamics run 7 times a step: compiled without reference counting (they allocate
# nothing and keep no array; see simulator.integrator)


@inner_njit(cache=True, error_model="numpy")
def factor_mass(M, F):
    """Factor the mass matrix by its structure M = [[m I2, C], [C^T, D]] (the hip carries
    the floating base, so the translational block is m_tot I2): a Schur complement onto the
    joint block and an LDL^T of that 3x3 matrix, with no square roots. Into F (13 entries):
    [1/m, C row-major (6), l21, l31, l32, 1/d1, 1/d2, 1/d3]. False if M is not SPD."""
    im = 1.0 / M[0, 0]
    c00 = M[0, 2]
    c01 = M[0, 3]
    c02 = M[0, 4]
    c10 = M[1, 2]
    c11 = M[1, 3]
    c12 = M[1, 4]
    s11 = M[2, 2] - im * (c00 * c00 + c10 * c10)
    s21 = M[3, 2] - im * (c01 * c00 + c11 * c10)
    s31 = M[4, 2] - im * (c02 * c00 + c12 * c10)
    s22 = M[3, 3] - im * (c01 * c01 + c11 * c11)
    s32 = M[4, 3] - im * (c02 * c01 + c12 * c11)
    s33 = M[4, 4] - im * (c02 * c02 + c12 * c12)
    id1 = 1.0 / s11
    l21 = s21 * id1
    l31 = s31 * id1
    d2 = s22 - l21 * s21
    id2 = 1.0 / d2
    l32 = (s32 - l31 * s21) * id2
    d3 = s33 - l31 * s31 - l32 * l32 * d2
    F[0] = im
    F[1] = c00
    F[2] = c01
    F[3] = c02
    F[4] = c10
    F[5] = c11
    F[6] = c12
    F[7] = l21
    F[8] = l31
    F[9] = l32
    F[10] = id1
    F[11] = id2
    F[12] = 1.0 / d3
    return M[0, 0] > 0.0 and s11 > 0.0 and d2 > 0.0 and d3 > 0.0


@inner_njit(cache=True, error_model="numpy")
def solve_mass(F, b, x):
    """Solve M x = b with F from factor_mass (x may alias b)."""
    im = F[0]
    b0 = b[0]
    b1 = b[1]
    r0 = b[2] - im * (F[1] * b0 + F[4] * b1)
    r1 = b[3] - im * (F[2] * b0 + F[5] * b1)
    r2 = b[4] - im * (F[3] * b0 + F[6] * b1)
    y1 = r1 - F[7] * r0
    y2 = r2 - F[8] * r0 - F[9] * y1
    z2 = y2 * F[12]
    z1 = y1 * F[11] - F[9] * z2
    z0 = r0 * F[10] - F[7] * z1 - F[8] * z2
    x[2] = z0
    x[3] = z1
    x[4] = z2
    x[0] = im * (b0 - F[1] * z0 - F[2] * z1 - F[3] * z2)
    x[1] = im * (b1 - F[4] * z0 - F[5] * z1 - F[6] * z2)


@njit(cache=True, error_model="numpy")
def sea_torque(q, qd, u, ud, p, out):
    """Joint torque/force of the series elastic actuators for motor state (u, u')."""
    out[0] = p[P_KA] * (p[P_ALPHA0] + u[0] - q[3]) + p[P_BA] * (ud[0] - qd[3])
    out[1] = p[P_KL] * (p[P_L0] + u[1] - q[4]) + p[P_BL] * (ud[1] - qd[4])


@inner_njit(cache=True, error_model="numpy")
def sea_motor_velocity_for_torque(q, qd, u, tau, p, out):
    """Ideal SEA force loop: the motor velocity that makes the actuator deliver tau (b > 0)."""
    out[0] = qd[3] + (tau[0] - p[P_KA] * (p[P_ALPHA0] + u[0] - q[3])) / p[P_BA]
    out[1] = qd[4] + (tau[1] - p[P_KL] * (p[P_L0] + u[1] - q[4])) / p[P_BL]


@njit(cache=True, error_model="numpy")
def spring_energies(q, u, p, out):
    out[0] = 0.5 * p[P_KA] * (p[P_ALPHA0] + u[0] - q[3]) ** 2
    out[1] = 0.5 * p[P_KL] * (p[P_L0] + u[1] - q[4]) ** 2


@inner_njit(cache=True, error_model="numpy")
def workspace():
    """The DynScratch of the kernels here, allocated once per run instead of per call."""
    return DynScratch(
        np.empty((NQ, NQ)),
        np.empty(13),
        np.empty((2, NQ)),
        np.empty((NQ, 2)),
        np.empty((2, 2)),
        np.empty(NQ),
        np.empty(2),
        np.empty(NQ),
        np.empty(2),
        np.empty(2),
    )


@inner_njit(cache=True, error_model="numpy")
def _constraint_terms(q, p, L, J, B, A, col):
    """With L the factor_mass factor of M(q): J = Jc(q), B = M^-1 Jc^T, A = Jc M^-1 Jc^T."""
    contact_jacobian(q, p, J)
    _schur(L, J, B, A, col)


@inner_njit(cache=True, error_model="numpy")
def _schur(L, J, B, A, col):
    """B = M^-1 J^T and A = J M^-1 J^T from the factor L of M (factor_mass)."""
    for c in range(2):
        for i in range(NQ):
            col[i] = J[c, i]
        solve_mass(L, col, col)
        for i in range(NQ):
            B[i, c] = col[i]
    for r in range(2):
        for c in range(2):
            s = 0.0
            for i in range(NQ):
                s += J[r, i] * B[i, c]
            A[r, c] = s


@inner_njit(cache=True, error_model="numpy")
def _solve2(A, r0, r1, out):
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    out[0] = (A[1, 1] * r0 - A[0, 1] * r1) / det
    out[1] = (-A[1, 0] * r0 + A[0, 0] * r1) / det


@inner_njit(cache=True, error_model="numpy", _nrt=False)
def _free_foot_acceleration(q, qd, tau, p, qdd, b, d):
    """q'' at zero contact force (into qdd) and the foot's acceleration then,
    b = Jc q'' + Jc' q' (into b); M, its factor L, Jc and Jc' q' are left in the scratch d."""
    M, L, J, h, jd = d.M, d.L, d.J, d.h, d.jd
    stance_terms(q, qd, p, M, h, J, jd)
    if not factor_mass(M, L):
        return False
    for i in range(NQ):
        qdd[i] = -h[i]
    qdd[3] += tau[0]
    qdd[4] += tau[1]
    solve_mass(L, qdd, qdd)
    b[0] = jd[0]
    b[1] = jd[1]
    for i in range(NQ):
        b[0] += J[0, i] * qdd[i]
        b[1] += J[1, i] * qdd[i]
    return True


@inner_njit(cache=True, error_model="numpy", _nrt=False)
def forward_dynamics_flat(q, qd, tau, p, stance, qdd, lam, d):
    """q'' (and contact force lam, world frame) of M q'' + h = S^T tau + Jc^T lam.

    In stance the foot is pinned: Jc q'' = -Jc' q'. Returns False if M is not SPD.
    d: the DynScratch (a namedtuple passes as its arrays: no unpacking cost per call).
    """
    M, L, J, B, A, h, col = d.M, d.L, d.J, d.B, d.A, d.h, d.col
    if not stance:
        flight_terms(q, qd, p, M, h)
        if not factor_mass(M, L):
            return False
        for i in range(NQ):
            qdd[i] = -h[i]
        qdd[3] += tau[0]
        qdd[4] += tau[1]
        solve_mass(L, qdd, qdd)
        lam[0] = 0.0
        lam[1] = 0.0
        return True
    # the foot's acceleration b at zero force (into lam), then the force that cancels it
    if not _free_foot_acceleration(q, qd, tau, p, qdd, lam, d):
        return False
    _schur(L, J, B, A, col)
    _solve2(A, -lam[0], -lam[1], lam)
    for i in range(NQ):
        qdd[i] += B[i, 0] * lam[0] + B[i, 1] * lam[1]
    return True


@inner_njit(cache=True, error_model="numpy", _nrt=False)
def forward_dynamics_slide_flat(q, qd, tau, p, nd, qdd, lam, d):
    """q'' and contact force of a foot sliding on a straight segment of unit normal n
    (nd = (nx, ny, dx, dy): n and the force direction d).

    One constraint, n^T (Jc q'' + Jc' q') = 0, with the force along the fixed direction
    d = n - mu s t (Coulomb: lam = lam_n d, world frame): lam_n = -n^T b / (n^T W d) with
    W = Jc M^-1 Jc^T and b = Jc M^-1 (S^T tau - h) + Jc' q'. Returns False if M is not SPD
    or n^T W d <= 0 (friction beyond the well-posed range: no consistent sliding force).
    J and jd hold Jc(q) and Jc' q' on return (the caller reads the foot velocity from J).
    """
    nx, ny, dx, dy = nd
    L, J, B, A, col = d.L, d.J, d.B, d.A, d.col
    if not _free_foot_acceleration(q, qd, tau, p, qdd, lam, d):
        return False
    _schur(L, J, B, A, col)
    b0 = lam[0]
    b1 = lam[1]
    den = nx * (A[0, 0] * dx + A[0, 1] * dy) + ny * (A[1, 0] * dx + A[1, 1] * dy)
    if not den > 0.0:
        return False
    ln = -(nx * b0 + ny * b1) / den
    lam[0] = ln * dx
    lam[1] = ln * dy
    for i in range(NQ):
        qdd[i] += B[i, 0] * lam[0] + B[i, 1] * lam[1]
    return True


@inner_njit(cache=True, error_model="numpy")
def free_foot_terms(q, qd, tau, p, b, ws):
    """The foot's acceleration at zero contact force, b = Jc M^-1 (S^T tau - h) + Jc' q'
    (world frame, into b), with W = Jc M^-1 Jc^T left in ws's A and M^-1 Jc^T in its B.
    The contact-mode tests of the simulator read both. Returns False if M is not SPD."""
    if not _free_foot_acceleration(q, qd, tau, p, ws.col, b, ws):
        return False
    _schur(ws.L, ws.J, ws.B, ws.A, ws.col)
    return True


@njit(cache=True, error_model="numpy")
def forward_dynamics(q, qd, tau, p, stance, qdd, lam):
    return forward_dynamics_flat(q, qd, tau, p, stance, qdd, lam, workspace())


@inner_njit(cache=True, error_model="numpy")
def contact_projection_ws(q, qd, p, qd_out, impulse, ws):
    """Plastic impact map qd+ = (I - M^-1 Jc^T (Jc M^-1 Jc^T)^-1 Jc) qd and its impulse
    (world frame, on the foot). qd_out may alias qd."""
    M, L, J, B, A, col = ws.M, ws.L, ws.J, ws.B, ws.A, ws.col
    mass_matrix(q, p, M)
    factor_mass(M, L)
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


@inner_njit(cache=True, error_model="numpy")
def project_to_contact_ws(q, qd, p, pc, ws):
    """Put the foot back on the contact point pc with zero velocity (Gauss-Newton in the
    mass metric), removing the integrator's drift off the stance constraint in place.

    The drift per step is ~1e-12, so one Newton step usually suffices; the velocity
    projection reuses that step's factorization (its Jacobian is off by the drift only)."""
    M, L, J, B, A, col, f, y = ws.M, ws.L, ws.J, ws.B, ws.A, ws.col, ws.f, ws.y
    for it in range(4):
        foot(q, p, f)
        e0 = f[0] - pc[0]
        e1 = f[1] - pc[1]
        if it > 0 and abs(e0) < 1e-14 and abs(e1) < 1e-14:
            break
        mass_matrix(q, p, M)
        factor_mass(M, L)
        _constraint_terms(q, p, L, J, B, A, col)
        _solve2(A, e0, e1, y)
        for i in range(NQ):
            q[i] -= B[i, 0] * y[0] + B[i, 1] * y[1]
    v0 = v1 = 0.0
    for i in range(NQ):
        v0 += J[0, i] * qd[i]
        v1 += J[1, i] * qd[i]
    _solve2(A, v0, v1, y)
    for i in range(NQ):
        qd[i] -= B[i, 0] * y[0] + B[i, 1] * y[1]


@inner_njit(cache=True, error_model="numpy")
def project_to_line_ws(q, qd, p, pc, nx, ny, ws):
    """Put the foot back on the line through pc of unit normal n with zero normal velocity
    (the sliding constraint; Gauss-Newton in the mass metric, as project_to_contact_ws)."""
    M, L, J, B, A, col, f = ws.M, ws.L, ws.J, ws.B, ws.A, ws.col, ws.f
    w = 1.0
    for it in range(4):
        foot(q, p, f)
        e = nx * (f[0] - pc[0]) + ny * (f[1] - pc[1])
        if it > 0 and abs(e) < 1e-14:
            break
        mass_matrix(q, p, M)
        factor_mass(M, L)
        _constraint_terms(q, p, L, J, B, A, col)
        w = nx * nx * A[0, 0] + nx * ny * (A[0, 1] + A[1, 0]) + ny * ny * A[1, 1]
        c = e / w
        for i in range(NQ):
            q[i] -= (B[i, 0] * nx + B[i, 1] * ny) * c
    vn = 0.0
    for i in range(NQ):
        vn += (nx * J[0, i] + ny * J[1, i]) * qd[i]
    c = vn / w
    for i in range(NQ):
        qd[i] -= (B[i, 0] * nx + B[i, 1] * ny) * c


@inner_njit(cache=True, error_model="numpy")
def project_to_contact(q, qd, p, pc):
    project_to_contact_ws(q, qd, p, pc, workspace())
