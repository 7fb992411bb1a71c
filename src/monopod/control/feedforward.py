"""Feed-forward: projected inverse dynamics (paper eqs. 5-8 and 10; Aghili 2005, Mistry 2010).

Notation: q = [x, y, phi, alpha, l], S = [0_{2x3} I_2] selects the actuated joints, Jc the 2x5
Jacobian of the foot, lambda the contact force on the foot (world frame). Stance obeys

    M q'' + h = S^T tau + Jc^T lambda,       Jc q'' = -Jc' q'      (foot pinned).

Stance (`feedforward_stance`). A Householder QR of Jc^T = Q [R; 0] (eq. 5), Q orthogonal
5x5, R upper triangular 2x2, splits the equations of motion (eq. 6) into the constrained
part S_c Q^T (M q'' + h - S^T tau) = R lambda (rows 1-2) and the free part
S_u Q^T (M q'' + h) = S_u Q^T S^T tau (rows 3-5), in which the contact force does not
appear. For a desired acceleration the torque is the least-squares solution of the free part
(eq. 8; eq. 10 with the feedback acceleration added):

    tau = A^+ b,   A = S_u Q^T S^T (3x2),   b = S_u Q^T (M q''_des + h),

and the contact force follows from the constrained part, lambda = R^-1 S_c Q^T (M q''_des + h
- S^T tau): no force measurement is needed, only the contact phase.

Which directions are tracked. The columns of Q_u = Q S_u^T span the motions that keep the
foot still (3-D). The actual acceleration under tau differs from q''_des by
e = Q_u (Q_u^T M Q_u)^-1 (A tau - b) (for a q''_des that satisfies the pin). Two actuators
reach two of the three free directions: A tau - b lies in the null space of A^T, one line
r0 with S Q_u r0 = 0 (a generalized force of the joints-locked body rotating about the
foot), so the error is confined to the single direction e0 = Q_u (Q_u^T M Q_u)^-1 r0 and
every acceleration functional orthogonal to e0 is tracked exactly. Physically the untracked
quantity is the rate of the angular momentum about the pinned foot: the actuators and the
contact force exert no moment about the foot, so that rate is gravity's moment, fixed by
the state. A model-consistent q''_des (one the state admits, i.e. with that rate) is
reproduced exactly, tau and lambda included; an inconsistent one is fitted in the least-
squares sense of the free-space generalized forces (normalized units, so all three rows
weigh alike, as the paper remarks).

The desired acceleration must respect the pin; `stance_acceleration` builds it from desired
accelerations of the stance coordinates theta = (phi, alpha, l) by the pinned kinematics
(hip = foot - l e(gamma), gamma = phi + alpha), so Jc q'' = -Jc' q' holds at the measured
state by construction.

Flight (`feedforward_flight`): the same with no constraint, Q = I, A = S^T (5x2), so
tau = S (M q''_des + h): the joint rows of the equations of motion are met exactly; the
base rows (the centre of mass falling freely, the angular momentum conserved) are the
untracked part.

All kernels are allocation-free: the scratch arrays are an explicit `FFWorkspace`.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .. import _jitcache
from ..model import _generated as _gen
from ..model._generated import flight_terms, stance_terms

_jitcache.guard(__file__, _gen.__file__)

FFWorkspace = namedtuple("FFWorkspace", ["M", "h", "J", "jd", "f", "v1", "v2", "qt"])
WS_SIZE = 25 + 5 + 10 + 2 + 5 + 5 + 5 + 5  # entries when carved from a flat array


def workspace() -> FFWorkspace:
    """A fresh workspace (Python side; the controller carves one from its state array)."""
    return FFWorkspace(np.empty((5, 5)), np.empty(5), np.empty((2, 5)), np.empty(2),
                       np.empty(5), np.empty(5), np.empty(5), np.empty(5))


@njit(cache=True)
def workspace_in(a, off):
    """An FFWorkspace of views into the flat array a from offset off (WS_SIZE entries)."""
    M = a[off:off + 25].reshape((5, 5))
    o = off + 25
    h = a[o:o + 5]
    J = a[o + 5:o + 15].reshape((2, 5))
    jd = a[o + 15:o + 17]
    f = a[o + 17:o + 22]
    v1 = a[o + 22:o + 27]
    v2 = a[o + 27:o + 32]
    qt = a[o + 32:o + 37]
    return FFWorkspace(M, h, J, jd, f, v1, v2, qt)


@njit(cache=True)
def _householder(x, v, start):
    """Householder vector v (unit, zero before `start`) with (I - 2 v v^T) x = -s |x| e_start
    on the entries from `start`; returns the new entry at `start`."""
    nrm = 0.0
    for i in range(start, 5):
        nrm += x[i] * x[i]
    nrm = math.sqrt(nrm)
    s = 1.0 if x[start] >= 0.0 else -1.0
    for i in range(5):
        v[i] = x[i] if i >= start else 0.0
    v[start] += s * nrm
    vn = 0.0
    for i in range(start, 5):
        vn += v[i] * v[i]
    vn = math.sqrt(vn)
    for i in range(start, 5):
        v[i] /= vn
    return -s * nrm


@njit(cache=True)
def _reflect(v, x):
    """x <- (I - 2 v v^T) x in place."""
    d = 0.0
    for i in range(5):
        d += v[i] * x[i]
    for i in range(5):
        x[i] -= 2.0 * d * v[i]


@njit(cache=True)
def _qt_apply(v1, v2, x):
    """x <- Q^T x with Q = H1 H2 (Q^T = H2 H1)."""
    _reflect(v1, x)
    _reflect(v2, x)


@njit(cache=True)
def qr_contact(J, v1, v2, col, R):
    """Householder QR of Jc^T (5x2) = Q [R; 0] (eq. 5): the reflectors v1, v2 (Q = H1 H2)
    and R (2x2, upper triangular) into R = (r00, r01, r11)."""
    for i in range(5):
        col[i] = J[0, i]
    r00 = _householder(col, v1, np.int64(0))  # np.int64: one specialization, not one per constant
    for i in range(5):
        col[i] = J[1, i]
    _reflect(v1, col)
    r01 = col[0]
    r11 = _householder(col, v2, np.int64(1))
    R[0] = r00
    R[1] = r01
    R[2] = r11


@njit(cache=True)
def projected_torque(v1, v2, f, col, tau, lam):
    """tau = (S_u Q^T S^T)^+ S_u Q^T f (eq. 8) and the constrained residual
    S_c Q^T (f - S^T tau) into lam[0:2] (R lambda: not yet divided by R)."""
    # A = S_u Q^T S^T: rows 2..4 of Q^T e3, Q^T e4
    a00 = a01 = a10 = a11 = a20 = a21 = 0.0
    for c in range(2):
        for i in range(5):
            col[i] = 0.0
        col[3 + c] = 1.0
        _qt_apply(v1, v2, col)
        if c == 0:
            a00, a10, a20 = col[2], col[3], col[4]
        else:
            a01, a11, a21 = col[2], col[3], col[4]
    for i in range(5):
        col[i] = f[i]
    _qt_apply(v1, v2, col)
    b0, b1, b2 = col[2], col[3], col[4]
    # normal equations of the 3x2 least-squares fit (A has full column rank in stance)
    g00 = a00 * a00 + a10 * a10 + a20 * a20
    g01 = a00 * a01 + a10 * a11 + a20 * a21
    g11 = a01 * a01 + a11 * a11 + a21 * a21
    r0 = a00 * b0 + a10 * b1 + a20 * b2
    r1 = a01 * b0 + a11 * b1 + a21 * b2
    det = g00 * g11 - g01 * g01
    tau[0] = (g11 * r0 - g01 * r1) / det
    tau[1] = (-g01 * r0 + g00 * r1) / det
    for i in range(5):
        col[i] = f[i]
    col[3] -= tau[0]
    col[4] -= tau[1]
    _qt_apply(v1, v2, col)
    lam[0] = col[0]
    lam[1] = col[1]


@njit(cache=True)
def _dynamics_force(ws, qdd, out):
    """out = M q'' + h (the generalized force the motion q'' asks for)."""
    for i in range(5):
        acc = ws.h[i]
        for j in range(5):
            acc += ws.M[i, j] * qdd[j]
        out[i] = acc


@njit(cache=True)
def feedforward_stance(p, q, qd, qdd_des, ws, tau, lam):
    """Stance projected inverse dynamics (eqs. 5-8, 10).

    inputs  p robot parameters, q, q' measured, q''_des (5, respecting the pin: see
            `stance_acceleration`); scratch ws (FFWorkspace);
    outputs tau (2) joint torque/force, lam (2) the contact force (world frame) implied.
    """
    stance_terms(q, qd, p, ws.M, ws.h, ws.J, ws.jd)
    R = ws.qt  # (r00, r01, r11) in its first three entries
    qr_contact(ws.J, ws.v1, ws.v2, ws.f, R)
    r00, r01, r11 = R[0], R[1], R[2]
    f = ws.f
    _dynamics_force(ws, qdd_des, f)
    projected_torque(ws.v1, ws.v2, f, ws.qt, tau, lam)
    # R lambda = residual (upper triangular back substitution)
    lam[1] = lam[1] / r11
    lam[0] = (lam[0] - r01 * lam[1]) / r00


@njit(cache=True)
def feedforward_flight(p, q, qd, qdd_des, ws, tau):
    """Flight inverse dynamics, no constraint: tau = S (M q''_des + h).

    inputs p, q, q', q''_des (5); scratch ws; output tau (2)."""
    flight_terms(q, qd, p, ws.M, ws.h)
    for c in range(2):
        i = 3 + c
        acc = ws.h[i]
        for j in range(5):
            acc += ws.M[i, j] * qdd_des[j]
        tau[c] = acc


@njit(cache=True)
def stance_acceleration(q, qd, thdd, qdd):
    """Full q'' of the pinned robot from theta'' = (phi'', alpha'', l'') (3) at the measured
    (q, q'): hip = foot - l e(gamma), gamma = phi + alpha, e = (sin gamma, -cos gamma), so
    x'' = -l'' s - 2 l' c g' - l c g'' + l s g'^2, y'' = l'' c - 2 l' s g' - l s g'' - l c g'^2
    (s, c of gamma; g = gamma). Exact for a q' that keeps the foot still."""
    g = q[2] + q[3]
    s = math.sin(g)
    c = math.cos(g)
    l = q[4]
    gd = qd[2] + qd[3]
    ld = qd[4]
    gdd = thdd[0] + thdd[1]
    ldd = thdd[2]
    qdd[0] = -ldd * s - 2.0 * ld * c * gd - l * c * gdd + l * s * gd * gd
    qdd[1] = ldd * c - 2.0 * ld * s * gd - l * s * gdd - l * c * gd * gd
    qdd[2] = thdd[0]
    qdd[3] = thdd[1]
    qdd[4] = thdd[2]


# -- Python entry points (the kernels called from Python: tests, tools) ---------------------
@njit(cache=True)
def _stance_acc(q, qd, thdd, qdd):
    stance_acceleration(q, qd, thdd, qdd)


def _arr(v, n: int) -> np.ndarray:
    a = np.ascontiguousarray(v, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"expected {n} numbers, got shape {a.shape}")
    return a


def inverse_dynamics(params, q, qd, qdd_des, stance: bool) -> tuple[np.ndarray, np.ndarray]:
    """(tau, lambda) of the projected inverse dynamics for `params` (a RobotParams), all
    normalized; lambda is zero in flight."""
    p = params.array()
    ws = workspace()
    tau, lam = np.empty(2), np.zeros(2)
    args = (p, _arr(q, 5), _arr(qd, 5), _arr(qdd_des, 5), ws)
    if stance:
        feedforward_stance(*args, tau, lam)
    else:
        feedforward_flight(*args, tau)
    return tau, lam


def weighted_stance_fit(params, q, qd, thdd_des, weights) -> tuple[np.ndarray, np.ndarray]:
    """(tau, lambda) of `stance_weighted` for `params` (a RobotParams), normalized."""
    tau, lam = np.empty(2), np.empty(2)
    stance_weighted(params.array(), _arr(q, 5), _arr(qd, 5), _arr(thdd_des, 3),
                    _arr(weights, 3), workspace(), tau, lam)
    return tau, lam


def pinned_acceleration(q, qd, thdd) -> np.ndarray:
    """q'' of the pinned robot for theta'' = (phi'', alpha'', l'') (`stance_acceleration`)."""
    out = np.empty(5)
    _stance_acc(_arr(q, 5), _arr(qd, 5), _arr(thdd, 3), out)
    return out


@njit(cache=True)
def _pinned_column(q, j, i):
    """T[i, j] of q'' = T theta'' + c (`stance_acceleration` is affine in theta'')."""
    g = q[2] + q[3]
    if i == 0:
        return -q[4] * math.cos(g) if j < 2 else -math.sin(g)
    if i == 1:
        return -q[4] * math.sin(g) if j < 2 else math.cos(g)
    return 1.0 if i - 2 == j else 0.0


@njit(cache=True)
def stance_weighted(p, q, qd, thdd_des, w, ws, tau, lam):
    """Stance inverse dynamics as a weighted least-squares fit in the accelerations of
    theta = (phi, alpha, l): tau = argmin sum_i w_i (theta''(tau) - theta''_des)_i^2.

    With q'' = T theta'' + c the pinned kinematics (`stance_acceleration`; T spans the
    motions that keep the foot still, so the contact force does no work on them), the
    pinned robot obeys M_t theta'' + h_t = (0, tau_h, tau_l), M_t = T^T M T,
    h_t = T^T (M c + h); so theta''(tau) = A tau + b with A the alpha and l columns of
    M_t^-1 and b = -M_t^-1 h_t. Eq. 8 instead fits the free rows' generalized forces in the
    QR frame: a pitch demand alone is then met by the leg's absolute angle, and the body
    pitches the other way (docs/results.md, "The stance fit"). Here the weights say, in the task's
    own accelerations, which error to give up; a model-consistent theta''_des is met
    exactly for any positive weights. Outputs tau (2) and the contact force lam (world)."""
    stance_terms(q, qd, p, ws.M, ws.h, ws.J, ws.jd)
    c = ws.v2
    for i in range(3):
        ws.v1[i] = 0.0
    stance_acceleration(q, qd, ws.v1[:3], c)
    Mc = ws.f
    _dynamics_force(ws, c, Mc)
    # M_t (symmetric 3x3) and h_t as scalars: no allocation per tick
    a = b = cc = d = e = f = 0.0  # m00 m01 m02 m11 m12 m22
    ht0 = ht1 = ht2 = 0.0
    for i in range(5):
        t0 = _pinned_column(q, np.int64(0), i)
        t1 = _pinned_column(q, np.int64(1), i)
        t2 = _pinned_column(q, np.int64(2), i)
        ht0 += t0 * Mc[i]
        ht1 += t1 * Mc[i]
        ht2 += t2 * Mc[i]
        for k in range(5):
            mik = ws.M[i, k]
            u0 = _pinned_column(q, np.int64(0), k)
            u1 = _pinned_column(q, np.int64(1), k)
            u2 = _pinned_column(q, np.int64(2), k)
            a += t0 * mik * u0
            b += t0 * mik * u1
            cc += t0 * mik * u2
            d += t1 * mik * u1
            e += t1 * mik * u2
            f += t2 * mik * u2
    det = a * (d * f - e * e) - b * (b * f - e * cc) + cc * (b * e - d * cc)
    i00 = (d * f - e * e) / det
    i01 = (cc * e - b * f) / det
    i02 = (b * e - cc * d) / det
    i11 = (a * f - cc * cc) / det
    i12 = (b * cc - a * e) / det
    i22 = (a * d - b * b) / det
    rows = ((i00, i01, i02), (i01, i11, i12), (i02, i12, i22))
    g00 = g01 = g11 = r0 = r1 = 0.0
    for i in range(3):
        ri = rows[i]
        bi = -(ri[0] * ht0 + ri[1] * ht1 + ri[2] * ht2)
        err = thdd_des[i] - bi
        g00 += w[i] * ri[1] * ri[1]
        g01 += w[i] * ri[1] * ri[2]
        g11 += w[i] * ri[2] * ri[2]
        r0 += w[i] * ri[1] * err
        r1 += w[i] * ri[2] * err
    dg = g00 * g11 - g01 * g01
    tau[0] = (g11 * r0 - g01 * r1) / dg
    tau[1] = (-g01 * r0 + g00 * r1) / dg
    # the achieved theta'' and q'', and the contact force Jc^T lam = M q'' + h - S^T tau
    gen0, gen1, gen2 = -ht0, tau[0] - ht1, tau[1] - ht2
    th = ws.v1
    for i in range(3):
        ri = rows[i]
        th[i] = ri[0] * gen0 + ri[1] * gen1 + ri[2] * gen2
    qdd = ws.qt
    for i in range(5):
        qdd[i] = c[i] + (_pinned_column(q, np.int64(0), i) * th[0]
                         + _pinned_column(q, np.int64(1), i) * th[1]
                         + _pinned_column(q, np.int64(2), i) * th[2])
    _dynamics_force(ws, qdd, Mc)
    Mc[3] -= tau[0]
    Mc[4] -= tau[1]
    J = ws.J
    a00 = a01 = a11 = b0 = b1 = 0.0
    for i in range(5):
        a00 += J[0, i] * J[0, i]
        a01 += J[0, i] * J[1, i]
        a11 += J[1, i] * J[1, i]
        b0 += J[0, i] * Mc[i]
        b1 += J[1, i] * Mc[i]
    dd = a00 * a11 - a01 * a01
    lam[0] = (a11 * b0 - a01 * b1) / dd
    lam[1] = (a00 * b1 - a01 * b0) / dd
