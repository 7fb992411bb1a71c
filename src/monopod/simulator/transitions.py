"""Mode transitions: one jump per event (touch-down with its plastic impact, a sliding foot
reaching a vertex, lift-off and the stick/slide switches chosen by `contact.settle`),
the event log, falls, and a foot placed on the ground at the start."""

from __future__ import annotations

import numpy as np
from numba import njit, types

from .. import _jitcache
from .. import params as _params
from .. import terrain as tr
from .._inner import inner_njit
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
    N_EV_INFO,
    NZ,
    O_MU,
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



@inner_njit(cache=True, error_model="numpy")
def _record(kind, t, z, info, run):
    """Append an event to the run's log: its kind, time, state, info (N_EV_INFO numbers)."""
    ist, ev = run.ist, run.ev
    n = ist[S_NEV]
    ev.t[n] = t
    ev.kind[n] = kind
    for i in range(NZ):
        ev.z[n, i] = z[i]
    for i in range(N_EV_INFO):
        ev.info[n, i] = info[i]
    ist[S_NEV] = n + 1


@njit(cache=True, error_model="numpy", inline="always")
def _mode_code(ist):
    """The contact mode for the event log: 0 flight, 1 stick, +-2 slide forward/backward."""
    c = ist[S_CONTACT]
    return 2.0 * ist[S_SIGN] if c == SLIDE else float(c)


@inner_njit(cache=True, error_model="numpy")
def _record_mode(kind, t, z, loss, run):
    fst = run.fst
    _record(kind, t, z, (fst[F_PCX], fst[F_PCY], fst[F_NX], fst[F_NY], loss,
                         _mode_code(run.ist)), run)  # fmt: skip


@inner_njit(cache=True, error_model="numpy")
def _fail(code, t, z, run):
    run.ist[S_FAIL] = code
    run.fst[F_TFAIL] = t
    _record(np.int64(K_FAIL), t, z, (0.0, 0.0, 0.0, 0.0, float(code), 0.0), run)


@njit(cache=True, error_model="numpy", inline="always")
def _touchdown(z, t, model, run, ws, sc):
    """Plastic impact with friction where the foot meets the terrain, then the mode the
    contact admits (a touch-and-go if it is flight). Returns the new mode or -1 (failed)."""
    p, mu = model.p, model.opts[O_MU]
    xs, zs, tan = model.ground
    ist, fst = run.ist, run.fst
    q = z[IQ : IQ + 5]
    f = ws.v2
    foot(q, p, f)
    seg = segment_of(f[0], xs)
    pcx = f[0]
    pcy = tr.height(f[0], xs, zs, tan)
    # remove the located root's residual gap (positions only)
    qd_tmp = sc.qd_copy
    for i in range(5):
        qd_tmp[i] = z[IQD + i]
    pc = sc.pc
    pc[0] = pcx
    pc[1] = pcy
    d = ws.flow.dyn
    project_to_contact_ws(q, qd_tmp, p, pc, d)
    gg = sc.geom
    segment_geometry(seg, mu, xs, zs, tan, gg)
    cone = sc.cone
    cone[:] = 0.0
    loss, _ = plastic_impact(z, gg[G_NX], gg[G_NY], cone, model, sc, d, _FALSE)
    z[E_IMPACT] += loss
    ist[S_SEG] = seg
    ist[S_VERTEX] = -1
    ist[S_SIGN] = 0
    mode = settle(z, model, run, sc, d)
    fst[F_PCX] = pcx
    fst[F_PCY] = pcy
    fst[F_NX] = gg[G_NX]
    fst[F_NY] = gg[G_NY]
    if mode < 0:
        _record(np.int64(K_TOUCHDOWN), t, z, (pcx, pcy, gg[G_NX], gg[G_NY], loss, 0.0), run)
        _fail(-mode, t, z, run)
        return -1
    if mode == STICK:
        foot(z[IQ : IQ + 5], p, f)
        fst[F_PCX] = f[0]
        fst[F_PCY] = f[1]
    _record_mode(np.int64(K_TOUCHDOWN), t, z, loss, run)
    if mode == FLIGHT:  # touch-and-go: the impact leaves no compressive force
        _record_mode(np.int64(K_LIFTOFF), t, z, 0.0, run)
    return mode


@njit(cache=True, error_model="numpy", inline="always")
def _vertex(z, t, model, run, sc, d):
    """A sliding foot reaches its segment's end: it flies off a convex vertex, strikes the
    next segment at a concave one (plastic impact with friction; a foot the impulse stops
    is wedged in the vertex), or slides on where the slope does not change."""
    mu = model.opts[O_MU]
    xs, zs, tan = model.ground
    ist, fst = run.ist, run.fst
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
        _record_mode(np.int64(K_LIFTOFF), t, z, 0.0, run)
        return FLIGHT
    gg = sc.geom
    vertex_geometry(v, mu, xs, zs, tan, gg)
    k = G_NAX if s > 0 else G_NBX
    cone = sc.cone
    cone[0], cone[1], cone[2], cone[3] = gg[_contact.G_ERX], gg[_contact.G_ERY], \
        gg[_contact.G_ELX], gg[_contact.G_ELY]
    qd_save = sc.qd_copy
    for i in range(5):
        qd_save[i] = z[IQD + i]
    loss, sign = plastic_impact(z, gg[k], gg[k + 1], cone, model, sc, d,
                                _contact.jammed(cone[0], cone[1]))
    if sign != 0 and sign != s:  # the impulse would send it back: it is caught in the vertex
        for i in range(5):
            z[IQD + i] = qd_save[i]
        loss, sign = plastic_impact(z, gg[k], gg[k + 1], cone, model, sc, d, _TRUE)
    z[E_IMPACT] += loss
    if sign == 0:
        ist[S_VERTEX] = v
    else:
        ist[S_SEG] = nxt
        ist[S_VERTEX] = -1
        segment_geometry(nxt, mu, xs, zs, tan, gg)
    mode = settle(z, model, run, sc, d)
    if mode < 0:
        _fail(-mode, t, z, run)
        return -1
    _record_mode(np.int64(K_IMPACT), t, z, loss, run)
    if mode == FLIGHT:
        _record_mode(np.int64(K_LIFTOFF), t, z, 0.0, run)
    return mode


@inner_njit(cache=True, error_model="numpy")
def _switch(ev, z, t, model, run, ws, sc):
    """The transition event `ev` fired at z: the new contact mode, or -1 if the run failed.
    sc: the jumps' scratch (layout.ModeScratch)."""
    if ev == EV_TD:
        return _touchdown(z, t, model, run, ws, sc)
    if ev == EV_VERTEX:
        return _vertex(z, t, model, run, sc, ws.flow.dyn)
    mode = settle(z, model, run, sc, ws.flow.dyn)
    if mode < 0:
        _fail(-mode, t, z, run)
        return -1
    kind = K_LIFTOFF if mode == FLIGHT else (K_STICK if mode == STICK else K_SLIDE)
    _record_mode(kind, t, z, 0.0, run)
    return mode


@njit(cache=True, error_model="numpy")
def place_stance(z, model, ist, fst):
    """Pin a foot that starts on the terrain where it stands (stick on its segment, or
    wedged in the concave vertex it stands in); the first tick re-chooses the mode if the
    command makes sticking inadmissible."""
    p, mu = model.p, model.opts[O_MU]
    xs, zs, tan = model.ground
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
    _contact.enter_mode(_contact.C_STICK, z, model, ist, fst, g)


_PTR = types.CPointer(types.float64)
