"""The Floquet multipliers of a library gait against an independent computation: the apex
return map integrated with scipy (DOP853, its own events, the gait's continuous motor
trajectory instead of the simulator's 1 kHz hold) and differenced here."""

import numpy as np
from scipy.integrate import solve_ivp

from monopod import Monopod
from monopod.gaits import gait_floquet, gait_motor_command
from monopod.gaits.library import load_library_gait


def _apex_map(gait, robot, r, t_a):
    """r = [y, phi, alpha, l, x', phi', alpha', l'] at the apex -> the same at the next one."""
    q = np.array([0.0, *r[:4]])
    qd = np.array([r[4], 0.0, *r[5:]])
    qd[1] = -robot.linear_momentum(q, qd)[1] / robot.params.total_mass  # on the section

    def rhs(t, x, stance):
        u, ud = gait_motor_command(gait, t)
        tau = robot.sea_torque(x[:5], x[5:], u, ud)
        return np.concatenate([x[5:], robot.forward_dynamics(x[:5], x[5:], tau, stance)[0]])

    def touchdown(t, x, stance):
        return robot.foot(x[:5])[1]

    def liftoff(t, x, stance):
        u, ud = gait_motor_command(gait, t)
        tau = robot.sea_torque(x[:5], x[5:], u, ud)
        return robot.forward_dynamics(x[:5], x[5:], tau, True)[1][1]

    def apex(t, x, stance):
        return robot.linear_momentum(x[:5], x[5:])[1]

    for f in (touchdown, liftoff, apex):
        f.terminal, f.direction = True, -1
    kw = dict(method="DOP853", rtol=1e-10, atol=1e-11)
    T = gait.period
    s = solve_ivp(rhs, (t_a, t_a + T), np.r_[q, qd], events=touchdown, args=(False,), **kw)
    t1, x = s.t_events[0][0], s.y_events[0][0].copy()
    x[5:] = robot.impact_map(x[:5], x[5:])[0]
    s = solve_ivp(rhs, (t1, t1 + T), x, events=liftoff, args=(True,), **kw)
    t2, x = s.t_events[0][0], s.y_events[0][0]
    s = solve_ivp(rhs, (t2, t2 + T), x, events=apex, args=(False,), **kw)
    x = s.y_events[0][0]
    return np.r_[x[1:5], x[5], x[7:10]]


def test_library_gait_multipliers_match_an_independent_scipy_monodromy():
    gait = load_library_gait(14.5)
    robot = Monopod(gait.robot_params)
    t_a = float(gait.info["t_apex"])
    q, qd = gait.state(t_a)
    r0 = np.r_[q[1:5], qd[0], qd[2:5]]
    # forward differences: O(h) ~ 1e-5 relative, far inside the tolerance below and above
    # the integrator's noise (1e-10 / h); 9 return maps instead of central differences' 16
    h = 1e-5
    f0 = _apex_map(gait, robot, r0, t_a)
    cols = []
    for k in range(8):
        e = np.zeros(8)
        e[k] = h
        cols.append((_apex_map(gait, robot, r0 + e, t_a) - f0) / h)
    lam_ref = np.sort(np.abs(np.linalg.eigvals(np.array(cols).T)))[::-1]
    ours = gait_floquet(gait)  # 1 kHz motor-level replay in the simulator
    lam = np.sort(np.abs(ours.eigenvalues))[::-1]
    # the 1 kHz hold and the orbit shift move the multipliers by ~1e-3 relative at most
    # (measured: 5.33866 vs 5.33866, 0.8055 vs 0.8059)
    np.testing.assert_allclose(lam[:5], lam_ref[:5], rtol=3e-3, atol=1e-3)
    assert lam_ref[0] > 1.0  # unstable in both
