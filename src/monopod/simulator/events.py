"""Event functions of each contact mode (touch-down gap, apex, the friction cone's edges,
the normal force, slip velocity and the segment's end, the falls), the contact force
they read, and Illinois root location of an event on the integrator's own step."""

from __future__ import annotations

import math

from numba import njit

from .. import _jitcache
from .. import params as _params
from .. import terrain as tr
from .._inner import inner_njit
from ..model import _generated as _gen
from ..model import dynamics as _dyn
from ..model._generated import com_velocity, foot
from . import contact as _contact
from . import integrator as _integrator
from . import layout as _layout
from .contact import (
    actuator,
    contact_dynamics,
    jammed,
)
from .integrator import _TRUE, _split, dopri_step
from .layout import (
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
    F_N1X,
    F_N1Y,
    F_N2X,
    F_N2Y,
    F_NX,
    F_NY,
    F_XA,
    F_XB,
    FAIL_NONE,
    FLIGHT,
    NEV,
    NZ,
    O_ACT,
    S_NFEV,
    S_NROOT,
    S_SIGN,
    SLIDE,
    STICK,
    T_INTERVAL,
    Contact,
)

_jitcache.guard(__file__, tr.__file__, _gen.__file__, _dyn.__file__, _params.__file__,
                _contact.__file__, _layout.__file__, _integrator.__file__)

TD_TOL = 1e-10  # foot penetration [l0] at which a touch-down is taken

@njit(cache=True, error_model="numpy", inline="always")
def _to_terrain_frame(lam, nx, ny, out):
    """World-frame contact force -> (tangential, normal) of the terrain at the contact."""
    out[0] = lam[0] * ny - lam[1] * nx
    out[1] = lam[0] * nx + lam[1] * ny


@njit(cache=True, error_model="numpy", inline="always")
def contact_force(z, contact, model, run, ws):
    """The contact force at z (world frame) into ws.flow.lam, Jc(z) into the dynamics'
    scratch."""
    f, p, fst = ws.flow, model.p, run.fst
    _split(z, f)
    actuator(f, run.cmd, int(model.opts[O_ACT]), p, z[T_INTERVAL])
    contact_dynamics(f, p, Contact(contact, fst[F_NX], fst[F_NY], fst[F_DX], fst[F_DY]))


@inner_njit(cache=True, error_model="numpy", _nrt=False)
def event_values(z, g, contact, model, run, ws, after_step=False):
    """Event function values at z into g. after_step: z was just produced by dopri_step,
    whose last stage left the contact force and Jc at z in the workspace (saves one
    dynamics solve)."""
    p, fst, f = model.p, run.fst, ws.flow
    xs, zs, tan = model.ground
    q, qd, _ = _split(z, f)
    v = ws.v2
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
            contact_force(z, contact, model, run, ws)
        lam = f.lam
        if contact == STICK:
            if jammed(fst[F_ERX], fst[F_ERY]):
                # a jammed wedge holds any force until the free foot acceleration
                # b = -W lam clears both segments
                A = f.dyn.A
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
            J = f.dyn.J
            vx = 0.0
            vy = 0.0
            for i in range(5):
                vx += J[0, i] * qd[i]
                vy += J[1, i] * qd[i]
            s = run.ist[S_SIGN]
            g[EV_STOP] = s * (ny * vx - nx * vy)
            foot(q, p, v)
            g[EV_VERTEX] = fst[F_XB] - v[0] if s > 0 else v[0] - fst[F_XA]
    g[EV_LOW] = q[1] - tr.height(q[0], xs, zs, tan) - 0.5
    g[EV_PITCH] = 0.5 * math.pi - abs(q[2])
    g[EV_SHORT] = q[4] - 0.5
    g[EV_LONG] = 1.5 - q[4]


@njit(cache=True, error_model="numpy", inline="always")
def _locate(z0, h, ev, contact, model, run, zs_out, ws):
    """Illinois root of event `ev` along the step from z0 (its values at the step's ends in
    ws.g0, ws.g1): returns s with g(s) <= offset, zs_out holding the state there.
    K[0] still holds the derivative at z0 from the step being searched."""
    g0v, g1v, g, ist = ws.g0, ws.g1, ws.g, run.ist
    # touch-down fires at TD_TOL penetration (so it re-arms after a lift-off at zero gap) but
    # is located where the gap itself vanishes whenever the step started clear of the ground
    offset = TD_TOL if ev == EV_TD and g0v[ev] > 2.0 * TD_TOL else 0.0
    a, fa = 0.0, g0v[ev] - offset
    b, fb = h, g1v[ev] - offset
    side = 0
    s_done = -1.0  # the step size whose state zs_out holds
    for _ in range(100):
        if b - a <= 1e-13 or fb == 0.0:
            break
        s = (a * fb - b * fa) / (fb - fa)
        if not (a < s < b):
            s = 0.5 * (a + b)
        dopri_step(z0, s, zs_out, contact, model, run, ws, _TRUE)
        s_done = s
        ist[S_NROOT] += 1
        ist[S_NFEV] += 6
        event_values(zs_out, g, contact, model, run, ws, _TRUE)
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
        dopri_step(z0, b, zs_out, contact, model, run, ws, _TRUE)
        ist[S_NFEV] += 6
    return b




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
