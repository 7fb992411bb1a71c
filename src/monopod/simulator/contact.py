"""Coulomb point contact on a piecewise-linear terrain: modes, their selection, impacts.

Three contact modes (layout.FLIGHT, STICK, SLIDE). The flow of each is in `contact_dynamics`;
which mode holds after a touch-down or a transition is decided here, by the single-contact
complementarity problem at acceleration level (the event-driven scheme of Pfeiffer and
Glocker). With W = Jc M^-1 Jc^T and b = Jc M^-1 (S^T tau - h) + Jc' q' (the foot's
acceleration at zero force), a = W lambda + b, and

- stick: lambda = -W^-1 b inside the stick cone (lambda_n >= 0, |lambda_t| <= mu lambda_n;
  at a concave vertex the cone spanned by both segments' cones);
- slide with sign s: lambda = lambda_n (n - mu s t), lambda_n = -n.b / (n.W d) >= 0, and,
  starting from v_t = 0, s a_t > 0;
- flight: lambda = 0 and the free acceleration leaves the terrain (n.b >= 0).

Each candidate gets a margin (the least of its inequalities). A margin above MARGIN_TOL
decides; at a switching point several margins vanish together (the force on the cone's
edge as the stick ends, lambda_n and n.b both zero at a lift-off), and the tie is decided at
the next derivative order: the margins' rates along each candidate's own flow (b' in place
of b). No admissible candidate is the Painleve paradox of rigid contact: the run ends as an
"inconsistent contact" (possible only for mu above the well-posed range, see
`sliding_well_posed_mu`, or for the pinned mu = inf contact).

Impacts are fully plastic in the normal direction; the tangential impulse sticks the foot if
it lies inside the cone, else it lies on the cone's edge and the foot slides on.
"""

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
from ..model._generated import foot, kinetic_energy
from ..model.dynamics import (
    forward_dynamics_flat,
    forward_dynamics_slide_flat,
    free_foot_terms,
    sea_motor_velocity_for_torque,
    sea_torque,
    solve_mass,
)
from . import layout as _layout
from .layout import (
    F_DX,
    F_DY,
    F_ELX,
    F_ELY,
    F_ERX,
    F_ERY,
    F_N1X,
    F_N1Y,
    F_N2X,
    F_N2Y,
    F_NX,
    F_NY,
    F_PCX,
    F_PCY,
    F_XA,
    F_XB,
    FAIL_INCONSISTENT,
    FAIL_NONE,
    FAIL_SINGULAR,
    FLIGHT,
    FORCE,
    FORCE_OR_MOTOR,
    FORCE_RAMP,
    IQ,
    IQD,
    IU,
    O_ACT,
    O_MU,
    S_CONTACT,
    S_SEG,
    S_SIGN,
    S_VERTEX,
    SLIDE,
    STICK,
    T_INTERVAL,
    Contact,
    Flow,
)

# the kernels here inline the dynamics, the generated equations, the terrain and the layouts:
# their cached machine code must go when any of those changes (numba checks this file only)
_jitcache.guard(__file__, tr.__file__, _gen.__file__, _dyn.__file__, _params.__file__,
                _layout.__file__)

MARGIN_TOL = 1e-9  # [m0 g, g]: margins this small are switching points, decided by rates
RATE_STEP = 1e-6  # [sqrt(l0/g)]: the Euler step along a candidate's flow for its margin rate
V_STICK = 1e-9  # [sqrt(g l0)]: a tangential foot speed below this counts as at rest
INF = math.inf

# candidates of the mode selection
C_STICK, C_SLIDE_A, C_SLIDE_B, C_FLIGHT = 0, 1, 2, 3
# candidate geometry array g: slide A (normal, segment, sign), slide B (same), stick cone
# edges (right, left), lift-off normals (n1, n2), the contact's reporting normal
(G_NAX, G_NAY, G_SEGA, G_SA, G_NBX, G_NBY, G_SEGB, G_SB, G_ERX, G_ERY, G_ELX, G_ELY, G_N1X,
 G_N1Y, G_N2X, G_N2Y, G_NX, G_NY) = range(18)  # fmt: skip
N_G = 18


# -- terrain segments ---------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", inline="always")
def segment_of(x, xs):
    """Terrain segment under x: i covers [xs[i], xs[i+1]) (-1 left of xs[0], n-1 right of
    xs[-1]); a plane (one breakpoint) is the single segment 0."""
    if xs.shape[0] == 1:
        return 0
    return tr._locate(xs, x)


@njit(cache=True, error_model="numpy", inline="always")
def segment_slope(i, xs, zs, tan_slope):
    if xs.shape[0] == 1:
        return tan_slope
    return tan_slope + tr._segment_slope(i, xs, zs)


@njit(cache=True, error_model="numpy", inline="always")
def segment_normal(i, xs, zs, tan_slope, out):
    s = segment_slope(i, xs, zs, tan_slope)
    r = math.sqrt(1.0 + s * s)
    out[0] = -s / r
    out[1] = 1.0 / r


@inner_njit(cache=True, error_model="numpy")
def concave_vertex_at(x, xs, zs, tan_slope):
    """The breakpoint v (between segments v-1 and v) that a foot at x stands in, if it is a
    concave vertex (within 1e-12 l0 of it), else -1."""
    n = xs.shape[0]
    if n < 2:
        return -1
    seg = segment_of(x, xs)
    for v in (seg, seg + 1):
        if 0 <= v < n and abs(x - xs[v]) <= 1e-12:
            if segment_slope(v, xs, zs, tan_slope) > segment_slope(v - 1, xs, zs, tan_slope):
                return v
    return -1


@njit(cache=True, error_model="numpy", inline="always")
def segment_range(i, xs):
    n = xs.shape[0]
    if n == 1:
        return -INF, INF
    lo = -INF if i < 0 else xs[i]
    hi = INF if i >= n - 1 else xs[i + 1]
    return lo, hi


@njit(cache=True, error_model="numpy", inline="always")
def _unit(x, y, out, k):
    r = math.sqrt(x * x + y * y)
    out[k] = x / r
    out[k + 1] = y / r


@njit(cache=True, error_model="numpy", inline="always")
def jammed(erx, ery):
    """The stick cone of a jammed wedge (see vertex_geometry) is marked by zero edges."""
    return erx == 0.0 and ery == 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


@inner_njit(cache=True, error_model="numpy")
def segment_geometry(i, mu, xs, zs, tan_slope, g):
    """Candidates on the plain segment i: slide forward (A) or backward (B), the segment's
    stick cone (edges n +- mu t; mu = inf: the half plane, edges +-t), lift-off normal n."""
    segment_normal(i, xs, zs, tan_slope, g[G_NAX:])
    nx, ny = g[G_NAX], g[G_NAY]
    tx, ty = ny, -nx
    g[G_SEGA] = i
    g[G_SA] = 1.0
    g[G_NBX], g[G_NBY], g[G_SEGB], g[G_SB] = nx, ny, i, -1.0
    if math.isinf(mu):
        g[G_ERX], g[G_ERY], g[G_ELX], g[G_ELY] = tx, ty, -tx, -ty
    else:
        _unit(nx + mu * tx, ny + mu * ty, g, np.int64(G_ERX))
        _unit(nx - mu * tx, ny - mu * ty, g, np.int64(G_ELX))
    g[G_N1X], g[G_N1Y], g[G_N2X], g[G_N2Y] = nx, ny, nx, ny
    g[G_NX], g[G_NY] = nx, ny


@inner_njit(cache=True, error_model="numpy")
def vertex_geometry(v, mu, xs, zs, tan_slope, g):
    """Candidates of a foot wedged in the concave vertex v (between segments L = v-1 and
    R = v): slide out forward along R (A) or backward along L (B); the stick cone spanned by
    both segments' cones (right edge n_L + mu t_L, left edge n_R - mu t_R); lift-off must
    clear both segments. If the two cones span 180 deg or more, their sum is the whole plane:
    the wedge jams (any force holds the foot) until its free motion clears both segments;
    zero edges mark that case."""
    segment_normal(v - 1, xs, zs, tan_slope, g[G_NBX:])
    segment_normal(v, xs, zs, tan_slope, g[G_NAX:])
    lx, ly = g[G_NBX], g[G_NBY]
    rx, ry = g[G_NAX], g[G_NAY]
    g[G_SEGA], g[G_SA], g[G_SEGB], g[G_SB] = v, 1.0, v - 1, -1.0
    _unit(lx + rx, ly + ry, g, np.int64(G_NX))
    wide = math.isinf(mu)
    if not wide:
        _unit(lx + mu * ly, ly - mu * lx, g, np.int64(G_ERX))  # t_L = (l_y, -l_x)
        _unit(rx - mu * ry, ry + mu * rx, g, np.int64(G_ELX))
        wide = _cross(g[G_ERX], g[G_ERY], g[G_ELX], g[G_ELY]) <= 0.0
    if wide:
        g[G_ERX], g[G_ERY], g[G_ELX], g[G_ELY] = 0.0, 0.0, 0.0, 0.0
    g[G_N1X], g[G_N1Y], g[G_N2X], g[G_N2Y] = lx, ly, rx, ry


@inner_njit(cache=True, error_model="numpy")
def friction_need(lx, ly, n1x, n1y, n2x, n2y, lt, ln):
    """The least friction coefficient whose cone, the one that applies, holds the contact
    force (lx, ly) (world frame). On one face (n1 == n2; lt, ln: the force in its frame):
    |lambda_t| / lambda_n. Wedged in a concave vertex (n1 the left face's normal, n2 the
    right one's): the least mu for which the sum of both faces' cones holds the force, i.e.
    the tangent of the angle by which the force leans outside the fan between the two
    normals (0 inside it), capped at the mu for which the two cones together span 180 deg
    (the wedge then jams and holds any force). inf where no friction holds it."""
    if n1x == n2x and n1y == n2y:
        if ln > 0.0:
            return abs(lt) / ln
        return INF if lt != 0.0 else 0.0
    # the force's angle past the left normal, clockwise (t_L = (n1y, -n1x)), and past the
    # right normal, counter-clockwise: the side on which each face's friction must hold it
    a_l = math.atan2(n1y * lx - n1x * ly, n1x * lx + n1y * ly)
    a_r = math.atan2(n2x * ly - n2y * lx, n2x * lx + n2y * ly)
    need = max(0.0, a_l, a_r)
    jam = 0.5 * (math.pi - math.atan2(_cross(n1x, n1y, n2x, n2y), n1x * n2x + n1y * n2y))
    return math.tan(jam) if need >= jam else math.tan(need)


# -- flows --------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", inline="always")
def held_velocity(act, cmd, j):
    """Whether joint j's motor holds a velocity this interval (force or motor: `apply_command`
    marked its torque NaN) instead of following the force loop."""
    return act == FORCE_OR_MOTOR and math.isnan(cmd[j])


@inner_njit(cache=True, error_model="numpy", _nrt=False)
def actuator(f, cmd, act, p, s):
    """Joint torques and motor velocities of the SEAs (into f.tau, f.ud) under the command at
    f's (q, q', u) (f: a layout.Flow), at the time s into the control interval (the state's
    `T_INTERVAL`; only the force ramp depends on it)."""
    q, qd, u, tau, ud = f.q, f.qd, f.u, f.tau, f.ud
    if act == FORCE_OR_MOTOR:  # per joint: the force loop, or the motor velocity asked
        sea_motor_velocity_for_torque(q, qd, u, cmd, p, ud)
        for j in range(2):
            if held_velocity(act, cmd, j):
                ud[j] = cmd[2 + j]
        sea_torque(q, qd, u, ud, p, tau)
        for j in range(2):
            if not held_velocity(act, cmd, j):
                tau[j] = cmd[j]  # (exactly the command, as at force level)
    elif act == FORCE:
        tau[0] = cmd[0]
        tau[1] = cmd[1]
        sea_motor_velocity_for_torque(q, qd, u, tau, p, ud)
    elif act == FORCE_RAMP:
        tau[0] = cmd[0] + cmd[2] * s
        tau[1] = cmd[1] + cmd[3] * s
        sea_motor_velocity_for_torque(q, qd, u, tau, p, ud)
    else:
        ud[0] = cmd[2]
        ud[1] = cmd[3]
        sea_torque(q, qd, u, ud, p, tau)


@njit(cache=True, error_model="numpy", inline="always")
def contact_dynamics(f, p, c):
    """q'' and the contact force (world frame) of the flow f (layout.Flow: into f.qdd, f.lam)
    in the contact c (layout.Contact)."""
    if c.mode == SLIDE:
        return forward_dynamics_slide_flat(f.q, f.qd, f.tau, p, (c.nx, c.ny, c.dx, c.dy),
                                           f.qdd, f.lam, f.dyn)  # fmt: skip
    return forward_dynamics_flat(f.q, f.qd, f.tau, p, c.mode == STICK, f.qdd, f.lam, f.dyn)


# -- mode selection -----------------------------------------------------------------------------
@inner_njit(cache=True, error_model="numpy")
def _margin(c, f, moving, s_int, cmd, model, sc):
    """Margin of candidate c (of the contact sc.geom) at the flow f's (q, q', u) and the time
    s_int into the interval: the least of its admissibility inequalities."""
    g, b = sc.geom, sc.b
    p = model.p
    mu = model.opts[O_MU]
    actuator(f, cmd, int(model.opts[O_ACT]), p, s_int)
    if not free_foot_terms(f.q, f.qd, f.tau, p, b, f.dyn):
        return -INF
    A = f.dyn.A
    if c == C_FLIGHT:
        return min(g[G_N1X] * b[0] + g[G_N1Y] * b[1], g[G_N2X] * b[0] + g[G_N2Y] * b[1])
    if c == C_STICK:
        if jammed(g[G_ERX], g[G_ERY]):
            return 1.0
        det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
        lx = -(A[1, 1] * b[0] - A[0, 1] * b[1]) / det
        ly = -(-A[1, 0] * b[0] + A[0, 0] * b[1]) / det
        return min(_cross(g[G_ERX], g[G_ERY], lx, ly), _cross(lx, ly, g[G_ELX], g[G_ELY]))
    k = G_NAX if c == C_SLIDE_A else G_NBX
    nx, ny, s = g[k], g[k + 1], g[k + 3]
    tx, ty = ny, -nx
    dx = nx - mu * s * tx
    dy = ny - mu * s * ty
    den = nx * (A[0, 0] * dx + A[0, 1] * dy) + ny * (A[1, 0] * dx + A[1, 1] * dy)
    if not den > 0.0:
        return -INF
    ln = -(nx * b[0] + ny * b[1]) / den
    if moving:
        return ln
    ax = A[0, 0] * dx * ln + A[0, 1] * dy * ln + b[0]
    ay = A[1, 0] * dx * ln + A[1, 1] * dy * ln + b[1]
    return min(ln, s * (tx * ax + ty * ay))


@inner_njit(cache=True, error_model="numpy")
def _margin_rate(c, f, moving, s_int, m0, cmd, model, sc):
    """d(margin)/dt along candidate c's own flow (one Euler step of RATE_STEP) from f's
    state."""
    g = sc.geom
    q, qd, u, ud, qdd = f.q, f.qd, f.u, f.ud, f.qdd
    q1, qd1, u1 = sc.q1, sc.qd1, sc.u1
    p = model.p
    mu = model.opts[O_MU]
    actuator(f, cmd, int(model.opts[O_ACT]), p, s_int)
    if c == C_FLIGHT:
        contact = FLIGHT
        nx = ny = dx = dy = 0.0
    elif c == C_STICK:
        contact = STICK
        nx = ny = dx = dy = 0.0
    else:
        k = G_NAX if c == C_SLIDE_A else G_NBX
        nx, ny, s = g[k], g[k + 1], g[k + 3]
        contact = SLIDE
        dx = nx - mu * s * ny
        dy = ny + mu * s * nx
    if not contact_dynamics(f, p, Contact(contact, nx, ny, dx, dy)):
        return -INF
    for i in range(5):
        q1[i] = q[i] + RATE_STEP * qd[i]
        qd1[i] = qd[i] + RATE_STEP * qdd[i]
    u1[0] = u[0] + RATE_STEP * ud[0]
    u1[1] = u[1] + RATE_STEP * ud[1]
    # the ramp moves on with the flow
    f1 = Flow(q1, qd1, u1, f.tau, f.ud, f.qdd, f.lam, f.dyn)
    m1 = _margin(c, f1, moving, s_int + RATE_STEP, cmd, model, sc)
    return (m1 - m0) / RATE_STEP


@inner_njit(cache=True, error_model="numpy")
def choose_mode(f, moving_sign, s_int, cmd, model, sc):
    """The admissible candidate (C_STICK, C_SLIDE_A, C_SLIDE_B, C_FLIGHT) of the contact
    described by sc.geom at the flow f's (q, q', u), or -1 if none is (an inconsistent
    contact). moving_sign: the sign of the foot's tangential velocity (0 at rest): a moving
    foot can only slide on or fly."""
    g = sc.geom
    mu = model.opts[O_MU]
    m = sc.margin  # scratch: the loop that calls this runs without reference counting
    for c in range(4):
        m[c] = -INF
    for c in range(4):
        if c == C_STICK and moving_sign != 0:
            continue
        if c == C_SLIDE_A or c == C_SLIDE_B:
            if math.isinf(mu):
                continue
            sgn = g[G_SA] if c == C_SLIDE_A else g[G_SB]
            if moving_sign != 0 and sgn != moving_sign:
                continue
        m[c] = _margin(c, f, moving_sign != 0, s_int, cmd, model, sc)
    if m[C_FLIGHT] > MARGIN_TOL:  # a free motion that clears the terrain: no force needed
        return C_FLIGHT
    best = int(np.argmax(m))
    if m[best] > MARGIN_TOL:
        return best
    # a switching point: decide by the margins' rates along each candidate's own flow
    best = -1
    rate_best = -INF
    for c in range(4):
        if m[c] >= -MARGIN_TOL:
            r = _margin_rate(c, f, moving_sign != 0, s_int, m[c], cmd, model, sc)
            if r > rate_best:
                best = c
                rate_best = r
    return best


@inner_njit(cache=True, error_model="numpy")
def foot_velocity(q, qd, J, out):
    out[0] = 0.0
    out[1] = 0.0
    for i in range(5):
        out[0] += J[0, i] * qd[i]
        out[1] += J[1, i] * qd[i]


@inner_njit(cache=True, error_model="numpy")
def enter_mode(c, z, model, ist, fst, g):
    """Set the run state for candidate c of the contact g; returns the contact mode."""
    p, mu, xs = model.p, model.opts[O_MU], model.ground.xs
    if c == C_FLIGHT:
        ist[S_CONTACT] = FLIGHT
        return FLIGHT
    foot(z[IQ : IQ + 5], p, fst[F_PCX : F_PCY + 1])  # the contact point
    if c == C_STICK:
        ist[S_CONTACT] = STICK
        fst[F_NX], fst[F_NY] = g[G_NX], g[G_NY]
        fst[F_ERX], fst[F_ERY], fst[F_ELX], fst[F_ELY] = g[G_ERX], g[G_ERY], g[G_ELX], g[G_ELY]
        fst[F_N1X], fst[F_N1Y], fst[F_N2X], fst[F_N2Y] = g[G_N1X], g[G_N1Y], g[G_N2X], g[G_N2Y]
        return STICK
    k = G_NAX if c == C_SLIDE_A else G_NBX
    nx, ny, seg, s = g[k], g[k + 1], int(g[k + 2]), g[k + 3]
    ist[S_CONTACT] = SLIDE
    ist[S_SEG] = seg
    ist[S_SIGN] = int(s)
    ist[S_VERTEX] = -1
    fst[F_NX], fst[F_NY] = nx, ny
    fst[F_DX] = nx - mu * s * ny
    fst[F_DY] = ny + mu * s * nx
    fst[F_N1X], fst[F_N1Y], fst[F_N2X], fst[F_N2Y] = nx, ny, nx, ny
    fst[F_XA], fst[F_XB] = segment_range(seg, xs)
    return SLIDE


@inner_njit(cache=True, error_model="numpy")
def settle(z, model, run, sc, d):
    """Choose and enter the mode a foot on the terrain takes now (after a touch-down impact,
    a transition, or a new command): the contact is the current segment, or the concave
    vertex the foot is wedged in (its candidates into sc.geom; sc: the jumps' scratch
    layout.ModeScratch, d: the dynamics'). Returns the new contact mode, or -FAIL_* on
    failure."""
    p, mu = model.p, model.opts[O_MU]
    xs, zs, tan_slope = model.ground
    cmd, ist, fst = run.cmd, run.ist, run.fst
    g = sc.geom
    q, qd, u = sc.q, sc.qd, sc.u
    f = Flow(q, qd, u, sc.tau, sc.ud, sc.qdd, sc.lam, d)
    for i in range(5):
        q[i] = z[IQ + i]
        qd[i] = z[IQD + i]
    u[0] = z[IU]
    u[1] = z[IU + 1]
    s_int = z[T_INTERVAL]
    v = ist[S_VERTEX]
    if v >= 0:
        vertex_geometry(v, mu, xs, zs, tan_slope, g)
        moving = 0
    else:
        segment_geometry(ist[S_SEG], mu, xs, zs, tan_slope, g)
        actuator(f, cmd, int(model.opts[O_ACT]), p, s_int)
        if not free_foot_terms(q, qd, f.tau, p, sc.b, d):
            return -FAIL_SINGULAR
        vf = sc.vf
        foot_velocity(q, qd, d.J, vf)
        vt = g[G_NY] * vf[0] - g[G_NX] * vf[1]
        moving = 0 if abs(vt) <= V_STICK else (1 if vt > 0.0 else -1)
    c = choose_mode(f, moving, s_int, cmd, model, sc)
    if c < 0:
        return -FAIL_INCONSISTENT
    return enter_mode(c, z, model, ist, fst, g)


@inner_njit(cache=True, error_model="numpy")
def plastic_impact(z, nx, ny, cone, model, sc, d, always_stick=False):
    """Fully plastic impact of the foot on a segment of normal n (world frame), with Coulomb
    friction: the impulse that stops the foot if it lies inside the cone (cone: the edges
    e_r, e_l; None-like zeros mean the segment's own cone), else the one on the cone's edge
    that stops the normal motion only (always_stick: the stopping impulse whatever its
    direction, for a foot caught in a concave vertex). Velocities in z are updated in place; returns
    (kinetic energy lost, +-1 the sliding sign or 0 if the foot sticks)."""
    p, mu = model.p, model.opts[O_MU]
    q, qd = sc.q, sc.qd
    for i in range(5):
        q[i] = z[IQ + i]
        qd[i] = z[IQD + i]
    ke0 = kinetic_energy(q, qd, p)
    tau, b = sc.tau, sc.b
    tau[0] = tau[1] = 0.0  # W and the Jacobian only; b is not used
    free_foot_terms(q, qd, tau, p, b, d)
    J, B, A = d.J, d.B, d.A
    v = sc.vf
    foot_velocity(q, qd, J, v)
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    px = -(A[1, 1] * v[0] - A[0, 1] * v[1]) / det
    py = -(-A[1, 0] * v[0] + A[0, 0] * v[1]) / det
    tx, ty = ny, -nx
    if cone[0] == 0.0 and cone[1] == 0.0:
        inside = math.isinf(mu) or abs(tx * px + ty * py) <= mu * (nx * px + ny * py)
    else:
        inside = _cross(cone[0], cone[1], px, py) >= 0.0 and _cross(px, py, cone[2],
                                                                   cone[3]) >= 0.0
    sign = 0
    if not (inside or always_stick):
        vt = tx * v[0] + ty * v[1]
        sign = 1 if vt > 0.0 else -1
        dx = nx - mu * sign * tx
        dy = ny - mu * sign * ty
        den = nx * (A[0, 0] * dx + A[0, 1] * dy) + ny * (A[1, 0] * dx + A[1, 1] * dy)
        pn = -(nx * v[0] + ny * v[1]) / den
        px = pn * dx
        py = pn * dy
    for i in range(5):
        qd[i] += B[i, 0] * px + B[i, 1] * py
        z[IQD + i] = qd[i]
    return ke0 - kinetic_energy(q, qd, p), sign


def sliding_well_posed_mu(params, max_angle_deg: float = 75.0, samples: int = 20000,
                          seed: int = 0) -> dict:
    """The largest mu for which the sliding mode is consistent everywhere sampled: the
    minimum over robot configurations and terrain angles of W_nn / |W_nt| (W in the terrain
    frame). Above it, n.W d can vanish and a sliding foot can meet the Painleve paradox.

    Configurations: pitch and hip angle within +-60 deg, leg 0.5..1.5 l0 (the non-falling
    workspace); terrain angle within +-max_angle_deg. Returns the minimum and its argument;
    the minimum over the angle is taken exactly for each sampled configuration."""
    from ..model._generated import contact_jacobian, mass_matrix

    p = params.array()
    rng = np.random.default_rng(seed)
    best = (INF, None, None)
    M = np.empty((5, 5))
    J = np.empty((2, 5))
    th_max = math.radians(max_angle_deg)
    ths = np.linspace(-th_max, th_max, 301)
    for _ in range(samples):
        q = np.array([0.0, 1.0, rng.uniform(-1.05, 1.05), rng.uniform(-1.05, 1.05),
                      rng.uniform(0.5, 1.5)])  # fmt: skip
        mass_matrix(q, p, M)
        contact_jacobian(q, p, J)
        W = J @ np.linalg.solve(M, J.T)
        n = np.stack([-np.sin(ths), np.cos(ths)], axis=1)
        t = np.stack([n[:, 1], -n[:, 0]], axis=1)
        wnn = np.einsum("ki,ij,kj->k", n, W, n)
        wnt = np.abs(np.einsum("ki,ij,kj->k", n, W, t))
        with np.errstate(divide="ignore"):
            r = np.where(wnt > 0, wnn / wnt, INF)
        k = int(np.argmin(r))
        if r[k] < best[0]:
            best = (float(r[k]), q.copy(), float(np.degrees(ths[k])))
    return {"mu_max": best[0], "q": best[1], "terrain_angle_deg": best[2],
            "samples": samples, "max_angle_deg": max_angle_deg}


__all__ = [
    "FAIL_NONE",
    "choose_mode",
    "friction_need",
    "plastic_impact",
    "segment_geometry",
    "settle",
    "sliding_well_posed_mu",
    "solve_mass",
    "vertex_geometry",
]
