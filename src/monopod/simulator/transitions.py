"""Mode transitions: one jump per event (touch-down with its plastic impact, a sliding foot
reaching a vertex, lift-off and the stick/slide switches chosen by `contact.settle`),
the event log, falls, and a foot placed on the ground at the start."""

from __future__ import annotations

import numpy as np
from numba import njit, types

from .. import _jitcache
from .. import params as _params
from .. import terrain as tr
from ..model import _generated as _gen
from ..model import dynamics as _dyn
from ..model._generated import foot
from ..model.dynamics import (
    project_to_contact_ws,
)
from ..model.dynamics import workspace as dyn_workspace
from . import contact as _contact
from . import events as _events
from . import integrator as _integrator
from . import layout as _layout
from .contact import (
    G_NAX,
    G_NBX,
    G_NX,
    G_NY,
    plastic_impact,
    segment_geometry,
    segment_of,
    segment_range,
    segment_slope,
    settle,
    vertex_geometry,
)
from .integrator import _FALSE, _TRUE
from .layout import (
    E_IMPACT,
    EV_TD,
    EV_VERTEX,
    F_NX,
    F_NY,
    F_PCX,
    F_PCY,
    F_TFAIL,
    F_XA,
    F_XB,
    FLIGHT,
    IQ,
    IQD,
    K_FAIL,
    K_IMPACT,
    K_LIFTOFF,
    K_SLIDE,
    K_STICK,
    K_TOUCHDOWN,
    NZ,
    S_CONTACT,
    S_FAIL,
    S_NEV,
    S_SEG,
    S_SIGN,
    S_VERTEX,
    SLIDE,
    STICK,
)

_jitcache.guard(__file__, tr.__file__, _gen.__file__, _dyn.__file__, _params.__file__,
                _contact.__file__, _layout.__file__, _integrator.__file__, _events.__file__)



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
    _record(np.int64(K_FAIL), t, z, 0.0, 0.0, 0.0, 0.0, float(code), 0.0, ist, ev_t, ev_kind, ev_z,
            ev_info)  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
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
    loss, _ = plastic_impact(z, p, mu, gg[G_NX], gg[G_NY], cone, ws[0], ws[18], _FALSE)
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
        _record(np.int64(K_TOUCHDOWN), t, z, pcx, pcy, gg[G_NX], gg[G_NY], loss, 0.0, ist,
                ev_t, ev_kind, ev_z, ev_info)  # fmt: skip
        _fail(-mode, t, z, ist, fst, ev_t, ev_kind, ev_z, ev_info)
        return -1
    if mode == STICK:
        foot(z[IQ : IQ + 5], p, f)
        fst[F_PCX] = f[0]
        fst[F_PCY] = f[1]
    _record_mode(np.int64(K_TOUCHDOWN), t, z, loss, ist, fst, ev_t, ev_kind, ev_z, ev_info)
    if mode == FLIGHT:  # touch-and-go: the impact leaves no compressive force
        _record_mode(np.int64(K_LIFTOFF), t, z, 0.0, ist, fst, ev_t, ev_kind, ev_z, ev_info)
    return mode


@njit(cache=True, error_model="numpy", inline="always")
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
        _record_mode(np.int64(K_LIFTOFF), t, z, 0.0, ist, fst, ev_t, ev_kind, ev_z, ev_info)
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
        loss, sign = plastic_impact(z, p, mu, gg[k], gg[k + 1], cone, ws[0], ws[18], _TRUE)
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
    _record_mode(np.int64(K_IMPACT), t, z, loss, ist, fst, ev_t, ev_kind, ev_z, ev_info)
    if mode == FLIGHT:
        _record_mode(np.int64(K_LIFTOFF), t, z, 0.0, ist, fst, ev_t, ev_kind, ev_z, ev_info)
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
