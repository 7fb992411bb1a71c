"""The force loop or a held motor velocity, chosen per joint and control interval
("force-or-motor"): where a command asks (its [2 + j] > 0), joint j's motor holds the
velocity that delivers the commanded torque at the interval's start and the spring and
damper carry the force from there; elsewhere the ideal force loop holds the torque. Checked
against an independent integration, the energy account through impacts, and bit for bit
against the plain force loop where nothing is asked."""

from __future__ import annotations

import numpy as np
import pytest
from oracles import assert_energy_account_closes
from scipy.integrate import solve_ivp

from monopod import RobotParams, terrain
from monopod.model import Monopod
from monopod.simulator import PythonController, State, core, simulate

RATE_HZ = 1000.0


def _commands(n, seed=3):
    rng = np.random.default_rng(seed)
    tau = np.column_stack([rng.normal(0.0, 0.05, n), rng.normal(0.3, 0.3, n)])
    ask = rng.random((n, 2)) < 0.5  # per joint and interval: the held velocity asked
    return tau, ask


def _replayer(tau, ask, mode="force-or-motor"):
    k = [0]

    def law(t, q, qd, u, phase):
        i = min(k[0], len(tau) - 1)
        k[0] += 1
        return np.array([tau[i, 0], tau[i, 1], float(ask[i, 0]), float(ask[i, 1])])

    return PythonController(law, mode)


def test_held_velocities_match_an_independent_integration_in_flight():
    # high in the air: q, q', u after 40 intervals of random torques, each joint's motor
    # velocity held in a random half of them, against scipy's integration of the joints
    # and both motors (force joint: the torque itself, its motor following the loop's
    # u' = q' + (tau - k d) / b; held joint: u' fixed at that value at the interval's start)
    p = RobotParams.reference()
    m = Monopod(p)
    a = p.array()
    k_s = (a[core.P_KA], a[core.P_KL])
    b_s = (a[core.P_BA], a[core.P_BL])
    rest = (a[core.P_ALPHA0], a[core.P_L0])
    n = 40
    tau, ask = _commands(n + 1)
    s0 = State(q=(0.0, 5.0, 0.1, -0.1, 1.0), qd=(0.2, 0.3, 0.4, -0.5, 0.6))
    dt = 1.0 / RATE_HZ / p.units.time_s
    r = simulate(p, terrain.Flat(), _replayer(tau, ask), duration=n * dt, initial_state=s0,
                 rtol=1e-11, atol=1e-12)
    assert r.event_times("touchdown").size == 0
    y = np.concatenate([s0.q, s0.qd, s0.u])
    for i in range(n):
        held = [None, None]
        for j in range(2):
            if ask[i, j]:
                d = rest[j] + y[10 + j] - y[3 + j]
                held[j] = y[8 + j] + (tau[i, j] - k_s[j] * d) / b_s[j]

        def f(t, z, i=i, held=held):
            ud = np.empty(2)
            tq = np.empty(2)
            for j in range(2):
                d = rest[j] + z[10 + j] - z[3 + j]
                if held[j] is None:
                    tq[j] = tau[i, j]
                    ud[j] = z[8 + j] + (tq[j] - k_s[j] * d) / b_s[j]
                else:
                    ud[j] = held[j]
                    tq[j] = k_s[j] * d + b_s[j] * (ud[j] - z[8 + j])
            qdd, _ = m.forward_dynamics(z[:5], z[5:10], tq)
            return np.concatenate([z[5:10], qdd, ud])

        y = solve_ivp(f, (i * dt, (i + 1) * dt), y, method="Radau", rtol=1e-11,
                      atol=1e-13).y[:, -1]
    zf = r.final_state
    np.testing.assert_allclose(zf[core.IQ:core.IQ + 5], y[:5], atol=1e-8)
    np.testing.assert_allclose(zf[core.IQD:core.IQD + 5], y[5:10], atol=1e-7)
    np.testing.assert_allclose(zf[core.IU:core.IU + 2], y[10:12], atol=1e-8)
    # the plain force loop gives another motion: the test tells the two apart
    h = simulate(p, terrain.Flat(), _replayer(tau, ask, "force"), duration=n * dt,
                 initial_state=s0, rtol=1e-11, atol=1e-12)
    assert np.abs(h.final_state[core.IQD:core.IQD + 5] - y[5:10]).max() > 1e-4


def test_nothing_asked_is_the_force_loop_bit_for_bit():
    p = RobotParams.reference()
    n = 300
    tau, _ = _commands(n + 1, seed=7)
    never = np.zeros((n + 1, 2), dtype=bool)
    s0 = State.apex(1.2, 0.05)
    a = simulate(p, terrain.Flat(), _replayer(tau, never), duration_s=0.3, initial_state=s0)
    b = simulate(p, terrain.Flat(), _replayer(tau, never, "force"), duration_s=0.3,
                 initial_state=s0)
    assert a.event_times("touchdown").size >= 1  # through an impact and a stance
    np.testing.assert_array_equal(a.final_state, b.final_state)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert a.meta["controller"]["actuation"] == "force-or-motor"


def test_the_energy_account_closes_with_held_velocities_through_impacts():
    p = RobotParams.reference()
    m = Monopod(p)
    n = 1500
    tau, ask = _commands(n + 1, seed=11)
    s0 = State.apex(1.2, 0.05)
    r = simulate(p, terrain.Flat(), _replayer(tau, ask), duration_s=1.5, initial_state=s0,
                 rtol=1e-11, atol=1e-12)
    assert r.event_times("touchdown").size >= 1
    assert_energy_account_closes(m, s0, r)


def test_a_held_velocity_needs_damping_like_the_force_loop():
    from monopod.errors import ParameterError

    p = RobotParams.reference().replace(damping_ratio_hip=0.0)
    tau, ask = _commands(10)
    with pytest.raises(ParameterError, match="damping_ratio"):
        simulate(p, terrain.Flat(), _replayer(tau, ask), duration_s=0.01)
