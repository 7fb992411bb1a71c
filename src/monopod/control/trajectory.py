"""Trajectory source (paper II.B.1.a, Fig. 2): the desired q, q', q'' of an optimal gait.

    trajectory_sample(trj, tau, q_des, qd_des, qdd_des)
        input  tau: stride time (normalized; 0 = lift-off, T_f = touch-down), periodic with
               the gait's period, x advancing by the stride length each period;
        output q_des, q'_des, q''_des (5 each) of the gait at tau;
        params the gait's samples (`trajectory_params`), the interpolation.

Interpolation (the paper's two choices):

* ``spline``: the gait's own collocation polynomials, cubic Hermite on each collocation
  interval (node to node): q from (q, q') at the nodes, q' from (q', q'') at the nodes and
  q'' as the derivative of that q' polynomial. All three are continuous inside a phase and
  q, q' equal `Gait.state` (the reference the tests use).
* ``linear``: each of q, q', q'' linearly between consecutive samples (nodes and midpoints,
  2N + 1 per phase): cheaper, the paper's choice for scenarios 4 and 5.

Both phases are sampled on their own grid: flight on [0, T_f), stance on [T_f, T). At
tau = T_f exactly the stance samples are used (the post-impact velocity).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import _jitcache
from ..errors import ParameterError
from .layout import Layout

_jitcache.guard(__file__)

INTERPOLATIONS = ("linear", "spline")

# the header of the trajectory table; the samples follow (flight q, q', q'', then stance)
TRJ = Layout("trajectory", [
    ("period", 1), ("t_flight", 1), ("distance", 1), ("m_flight", 1), ("m_stance", 1),
    ("spline", 1),
])
TR_PERIOD, TR_TF, TR_DIST, TR_MF, TR_MS, TR_SPLINE = (TRJ.period, TRJ.t_flight, TRJ.distance,
                                                       TRJ.m_flight, TRJ.m_stance, TRJ.spline)
TR_TABLE = TRJ.size


@njit(cache=True)
def _phase_table(trj, tl):
    """(start time, duration, samples m, offset of the q block) of the phase holding tl."""
    tf = trj[TR_TF]
    mf = int(trj[TR_MF])
    if tl < tf:
        return 0.0, tf, mf, TR_TABLE
    return tf, trj[TR_PERIOD] - tf, int(trj[TR_MS]), TR_TABLE + 15 * mf


@njit(cache=True)
def trajectory_sample(trj, tau, q_des, qd_des, qdd_des):
    """q, q', q'' of the gait at stride time tau (see the module docstring)."""
    period = trj[TR_PERIOD]
    k = math.floor(tau / period)
    tl = tau - k * period
    t0, dur, m, oq = _phase_table(trj, tl)
    oqd = oq + 5 * m
    oqdd = oqd + 5 * m
    if trj[TR_SPLINE] > 0.0:
        n = (m - 1) // 2
        H = dur / n
        i = int(math.floor((tl - t0) / H))
        i = min(max(i, 0), n - 1)
        s = (tl - t0 - i * H) / H
        j0 = 2 * i
        j1 = j0 + 2
        s2 = s * s
        s3 = s2 * s
        h00 = 2.0 * s3 - 3.0 * s2 + 1.0
        h10 = s3 - 2.0 * s2 + s
        h01 = -2.0 * s3 + 3.0 * s2
        h11 = s3 - s2
        d00 = (6.0 * s2 - 6.0 * s) / H
        d10 = (3.0 * s2 - 4.0 * s + 1.0) / H
        d01 = (-6.0 * s2 + 6.0 * s) / H
        d11 = (3.0 * s2 - 2.0 * s) / H
        for c in range(5):
            q0 = trj[oq + 5 * j0 + c]
            q1 = trj[oq + 5 * j1 + c]
            v0 = trj[oqd + 5 * j0 + c]
            v1 = trj[oqd + 5 * j1 + c]
            a0 = trj[oqdd + 5 * j0 + c]
            a1 = trj[oqdd + 5 * j1 + c]
            q_des[c] = h00 * q0 + h10 * H * v0 + h01 * q1 + h11 * H * v1
            qd_des[c] = h00 * v0 + h10 * H * a0 + h01 * v1 + h11 * H * a1
            qdd_des[c] = d00 * v0 + d10 * H * a0 + d01 * v1 + d11 * H * a1
    else:
        h = dur / (m - 1)
        j = int(math.floor((tl - t0) / h))
        j = min(max(j, 0), m - 2)
        w = (tl - t0 - j * h) / h
        for c in range(5):
            i0 = 5 * j + c
            i1 = i0 + 5
            q_des[c] = (1.0 - w) * trj[oq + i0] + w * trj[oq + i1]
            qd_des[c] = (1.0 - w) * trj[oqd + i0] + w * trj[oqd + i1]
            qdd_des[c] = (1.0 - w) * trj[oqdd + i0] + w * trj[oqdd + i1]
    q_des[0] += k * trj[TR_DIST]


def trajectory_params(gait, interpolation: str = "spline") -> np.ndarray:
    """The trajectory table of `gait` (a `monopod.gaits.Gait`), normalized units.

    interpolation: "spline" (the gait's cubic Hermite collocation polynomials) or "linear"
    (between consecutive samples)."""
    if interpolation not in INTERPOLATIONS:
        raise ParameterError("interpolation", interpolation, f"must be one of {INTERPOLATIONS}")
    fl, st = gait.phases["flight"], gait.phases["stance"]
    head = TRJ.pack({
        "period": gait.period, "t_flight": gait.durations["flight"],
        "distance": gait.speed * gait.period, "m_flight": fl.t.size, "m_stance": st.t.size,
        "spline": 1.0 if interpolation == "spline" else 0.0,
    })
    blocks = [head]
    for ph in (fl, st):
        blocks += [ph.q.ravel(), ph.qd.ravel(), ph.qdd.ravel()]
    return np.ascontiguousarray(np.concatenate(blocks))


def sample(trj: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, q', q'') of the table at stride time tau: the kernel called from Python."""
    q, qd, qdd = np.empty(5), np.empty(5), np.empty(5)
    _sample(trj, float(tau), q, qd, qdd)
    return q, qd, qdd


@njit(cache=True)
def _sample(trj, tau, q, qd, qdd):
    trajectory_sample(trj, tau, q, qd, qdd)
