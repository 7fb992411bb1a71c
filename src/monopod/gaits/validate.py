"""Checks of a gait that do not trust the optimizer: costs from the samples, collocation
defects re-evaluated with the compiled (numba) dynamics the simulator uses, and an
independent integration of one stride (scipy solve_ivp) under the gait's motor trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..model import Monopod
from .gait import PHASES, Gait, gait_motor_command


def _simpson(y: np.ndarray, dur: float) -> np.ndarray:
    """Composite Simpson over samples on nodes+midpoints (the collocation's quadrature)."""
    n = (len(y) - 1) // 2
    h = dur / n
    return h / 6 * (y[0:-1:2] + 4 * y[1::2] + y[2::2]).sum(axis=0)


def stride_costs(gait: Gait) -> dict[str, float]:
    """Energy bookkeeping of one stride (normalized unless the key ends in _J).

    work_positive = sum_i int max(0, tau_i u'_i) dt (docs/model.md); cot divides
    it by the distance (m0 = g = 1); also net motor work, joint work, damper dissipation,
    impact loss and peak torques.
    """
    prm = gait.robot_params
    robot = Monopod(prm)
    b = np.array([prm.b_alpha, prm.b_l])
    wp = np.zeros(2)
    wnet = np.zeros(2)
    wjoint = np.zeros(2)
    damp = 0.0
    for name in PHASES:
        ph = gait.phases[name]
        dur = gait.durations[name]
        P = ph.tau * ph.ud
        wp += _simpson(np.maximum(P, 0.0), dur)
        wnet += _simpson(P, dur)
        wjoint += _simpson(ph.tau * ph.qd[:, 3:5], dur)
        damp += float(_simpson((b * (ph.ud - ph.qd[:, 3:5]) ** 2).sum(axis=1), dur))
    f, s = gait.phases["flight"], gait.phases["stance"]
    impact = robot.kinetic_energy(f.q[-1], f.qd[-1]) - robot.kinetic_energy(s.q[0], s.qd[0])
    lam_n = s.lam[:, 1]
    friction = np.abs(s.lam[:, 0]) / np.maximum(lam_n, 1e-9)
    e_J = prm.units.factor("energy")
    W = float(wp.sum())
    dist = gait.speed * gait.period
    tau_all = np.vstack([f.tau, s.tau])
    return {
        "work_positive": W,
        "work_positive_J": W * e_J,
        "work_positive_hip": float(wp[0]),
        "work_positive_leg": float(wp[1]),
        "cot": W / dist if dist > 0 else math.inf,
        "work_net": float(wnet.sum()),
        "joint_work": float(wjoint.sum()),
        "damper_dissipation": damp,
        "impact_loss": float(impact),
        "tau_peak_hip": float(np.abs(tau_all[:, 0]).max()),
        "tau_peak_leg": float(np.abs(tau_all[:, 1]).max()),
        # friction ratio over the stance samples where the normal force is not ~0
        "friction_ratio_max": float(friction[lam_n > 1e-3 * lam_n.max()].max()),
        "lam_n_min": float(lam_n.min()),
    }


def collocation_residuals(gait: Gait) -> dict[str, float]:
    """Max-abs residuals of the gait recomputed with the compiled model (not IPOPT's):

    dynamics (stored q'' and lambda vs Monopod.forward_dynamics at the stored state and the
    SEA torque of the stored motor state), Hermite-Simpson defects with those derivatives,
    torque consistency, impact map, touch-down height, periodicity (all but x; x advances
    by speed * period), continuity of u' at the switches, lift-off normal force, and the
    stance foot's drift from its touch-down point (the pin is imposed on accelerations).
    """
    robot = Monopod(gait.robot_params)
    out: dict[str, float] = {}
    dyn = hs = tq = 0.0
    for name in PHASES:
        ph = gait.phases[name]
        stance = name == "stance"
        m = len(ph.t)
        F = np.empty((m, 12))
        for j in range(m):
            tau = robot.sea_torque(ph.q[j], ph.qd[j], ph.u[j], ph.ud[j])
            tq = max(tq, float(np.abs(tau - ph.tau[j]).max()))
            qdd, lam = robot.forward_dynamics(ph.q[j], ph.qd[j], tau, stance=stance)
            dyn = max(dyn, float(np.abs(qdd - ph.qdd[j]).max()),
                      float(np.abs(lam - ph.lam[j]).max()))
            F[j] = np.concatenate([ph.qd[j], qdd, ph.ud[j]])
        Z = np.hstack([ph.q, ph.qd, ph.u])
        h = (ph.t[-1] - ph.t[0]) / ph.n_intervals
        i0, im, i1 = Z[0:-1:2], Z[1::2], Z[2::2]
        f0, fm, f1 = F[0:-1:2], F[1::2], F[2::2]
        d_mid = im - 0.5 * (i0 + i1) - h / 8 * (f0 - f1)
        d_simp = i1 - i0 - h / 6 * (f0 + 4 * fm + f1)
        hs = max(hs, float(np.abs(d_mid).max()), float(np.abs(d_simp).max()))
    f, s = gait.phases["flight"], gait.phases["stance"]
    qd_plus, _ = robot.impact_map(f.q[-1], f.qd[-1])
    z0 = np.concatenate([f.q[0], f.qd[0], f.u[0]])
    zT = np.concatenate([s.q[-1], s.qd[-1], s.u[-1]])
    per = np.abs(zT - z0)
    per[0] = abs(zT[0] - z0[0] - gait.speed * gait.period)
    foot_td = robot.foot(s.q[0])
    drift = max(float(np.abs(robot.foot(q) - foot_td).max()) for q in s.q)
    out.update(
        dynamics=dyn,
        collocation=hs,
        torque=tq,
        impact=float(np.abs(qd_plus - s.qd[0]).max()),
        impact_positions=float(np.abs(s.q[0] - f.q[-1]).max()
                               + np.abs(s.u[0] - f.u[-1]).max()),
        touchdown_height=abs(float(robot.foot(f.q[-1])[1])),
        periodicity=float(per.max()),
        motor_velocity_continuity=float(max(np.abs(f.ud[-1] - s.ud[0]).max(),
                                            np.abs(s.ud[-1] - f.ud[0]).max())),
        liftoff_normal_force=abs(float(s.lam[-1, 1])),
        stance_foot_drift=drift,
    )
    return out


@dataclass
class StrideIntegration:
    """Result of `integrate_stride`: times of the events and the state errors."""

    t_touchdown: float
    t_liftoff: float
    t_end: float
    z_end: np.ndarray  # [q, q'] at the end (apex of the next stride)
    z_gait_end: np.ndarray  # the gait's own state there
    max_state_error: float  # max over the stride of |[q, q'] - gait| on a time grid
    end_error: float


def integrate_stride(gait: Gait, *, rtol: float = 1e-10, atol: float = 1e-10) -> StrideIntegration:
    """Integrate one stride from the flight apex to the next apex with scipy (DOP853), the
    compiled dynamics and the gait's motor trajectory u(t), u'(t) (open loop); touch-down
    when the foot reaches y = 0 going down (plastic impact), lift-off when the normal force
    falls through zero. Compares with the gait on the way."""
    robot = Monopod(gait.robot_params)
    t_a = float(gait.info["t_apex"])
    T = gait.period

    def rhs(t, x, stance):
        u, ud = gait_motor_command(gait, t)
        tau = robot.sea_torque(x[:5], x[5:], u, ud)
        qdd, _ = robot.forward_dynamics(x[:5], x[5:], tau, stance=stance)
        return np.concatenate([x[5:], qdd])

    def ev_td(t, x, stance):
        return robot.foot(x[:5])[1]

    ev_td.terminal, ev_td.direction = True, -1

    def ev_lo(t, x, stance):
        u, ud = gait_motor_command(gait, t)
        tau = robot.sea_torque(x[:5], x[5:], u, ud)
        return robot.forward_dynamics(x[:5], x[5:], tau, stance=True)[1][1]

    ev_lo.terminal, ev_lo.direction = True, -1

    def ev_apex(t, x, stance):
        return robot.linear_momentum(x[:5], x[5:])[1]

    ev_apex.terminal, ev_apex.direction = True, -1

    q0, qd0 = gait.state(t_a)
    x0 = np.concatenate([q0, qd0])
    kw = dict(method="DOP853", rtol=rtol, atol=atol, dense_output=True)
    tf_ = gait.durations["flight"]
    s1 = solve_ivp(rhs, (t_a, tf_ + 0.5 * T), x0, events=ev_td, args=(False,), **kw)
    t_td = float(s1.t_events[0][0])
    x_td = s1.y_events[0][0].copy()
    x_td[5:], _ = robot.impact_map(x_td[:5], x_td[5:])
    s2 = solve_ivp(rhs, (t_td, t_td + 2 * gait.durations["stance"]), x_td,
                   events=ev_lo, args=(True,), **kw)
    t_lo = float(s2.t_events[0][0])
    x_lo = s2.y_events[0][0]
    s3 = solve_ivp(rhs, (t_lo, t_lo + T), x_lo, events=ev_apex, args=(False,), **kw)
    t_end = float(s3.t_events[0][0])
    x_end = s3.y_events[0][0]
    # state error on a grid, each segment against the gait at the same stride time
    err = 0.0
    for sol, (ta, tb) in ((s1, (t_a, t_td)), (s2, (t_td, t_lo)), (s3, (t_lo, t_end))):
        tt = np.linspace(ta, tb, 200)[1:-1]
        xs = sol.sol(tt).T
        qg, qdg = gait.state(tt)
        err = max(err, float(np.abs(xs - np.hstack([qg, qdg])).max()))
    qg, qdg = gait.state(t_a + T)
    zg = np.concatenate([qg, qdg])
    return StrideIntegration(
        t_touchdown=t_td, t_liftoff=t_lo, t_end=t_end, z_end=x_end, z_gait_end=zg,
        max_state_error=err, end_error=float(np.abs(x_end - zg).max()),
    )
