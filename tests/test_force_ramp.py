"""The ramped force loop ("force-ramp"): the SEA force loop's reference runs linearly from the
last command to the new one over each control interval, so the delivered torque is
continuous (one interval of delay). Checked against an independent integration, the energy
account and the one-interval delay of the logged torque."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from oracles import assert_energy_account_closes
from scipy.integrate import solve_ivp

from monopod import RobotParams, terrain
from monopod.control import raibert_hopper
from monopod.model import Monopod
from monopod.simulator import PythonController, State, core, simulate

RATE_HZ = 1000.0


def _random_commands(n, seed=3):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.normal(0.0, 0.05, n), rng.normal(0.0, 0.3, n)])


def _replayer(cmds, mode):
    k = [0]

    def law(t, q, qd, u, phase):
        c = cmds[min(k[0], len(cmds) - 1)]
        k[0] += 1
        return np.array([c[0], c[1], 0.0, 0.0])

    return PythonController(law, mode)


def test_flight_under_the_ramp_matches_an_independent_integration():
    # high in the air (no contact): q, q' after 40 ticks of random commands against scipy's
    # integration of M q'' + h = S^T tau(t) with tau linear between the commands
    p = RobotParams.reference()
    m = Monopod(p)
    n = 40
    cmds = _random_commands(n + 1)
    s0 = State(q=(0.0, 5.0, 0.1, -0.1, 1.0), qd=(0.2, 0.3, 0.4, -0.5, 0.6))
    dt = 1.0 / RATE_HZ / p.units.time_s
    r = simulate(p, terrain.Flat(), _replayer(cmds, "force-ramp"), duration=n * dt,
                 initial_state=s0, rtol=1e-11, atol=1e-12)
    assert r.event_times("touchdown").size == 0

    def tau_at(t):
        k = min(int(t / dt), n - 1)
        start = cmds[k - 1] if k > 0 else cmds[0]  # the first interval has no ramp
        return start + (cmds[k] - start) * (t - k * dt) / dt

    def f(t, y):
        qdd, _ = m.forward_dynamics(y[:5], y[5:], tau_at(t))
        return np.concatenate([y[5:], qdd])

    y = np.concatenate([s0.q, s0.qd])
    for k in range(n):  # interval by interval: tau has a kink at every tick
        y = solve_ivp(f, (k * dt, (k + 1) * dt), y, method="DOP853", rtol=1e-12,
                      atol=1e-13).y[:, -1]
    zf = r.final_state
    np.testing.assert_allclose(zf[core.IQ:core.IQ + 5], y[:5], atol=1e-9)
    np.testing.assert_allclose(zf[core.IQD:core.IQD + 5], y[5:], atol=1e-8)
    # the held force gives another motion: the test tells the two apart
    h = simulate(p, terrain.Flat(), _replayer(cmds, "force"), duration=n * dt,
                 initial_state=s0, rtol=1e-11, atol=1e-12)
    assert np.abs(h.final_state[core.IQD:core.IQD + 5] - y[5:]).max() > 1e-4


def test_the_logged_torque_is_the_last_command_one_interval_late():
    p = RobotParams.reference()
    n = 30
    cmds = _random_commands(n + 1, seed=5)
    s0 = State(q=(0.0, 5.0, 0.0, 0.0, 1.0))
    r = simulate(p, terrain.Flat(), _replayer(cmds, "force-ramp"),
                 duration=n / RATE_HZ / p.units.time_s, initial_state=s0)
    np.testing.assert_allclose(r.tau[0], cmds[0], atol=1e-15)  # no ramp into the first tick
    np.testing.assert_allclose(r.tau[1:n], cmds[:n - 1], atol=1e-15)
    assert r.meta["controller"]["actuation"] == "force-ramp"


def test_the_energy_account_closes_under_the_ramp_through_impacts():
    p = RobotParams.reference()
    m = Monopod(p)
    s0 = State.apex(1.2, 0.05)
    ctl = dataclasses.replace(raibert_hopper(), actuation="force-ramp")
    r = simulate(p, terrain.Flat(), ctl, duration_s=4.0, initial_state=s0, rtol=1e-11,
                 atol=1e-12)
    assert not r.failed and r.event_times("touchdown").size >= 3
    assert_energy_account_closes(m, s0, r)


def test_the_ramp_needs_damping_like_the_held_force():
    from monopod.errors import ParameterError

    p = RobotParams.reference().replace(damping_ratio_leg=0.0)
    ctl = dataclasses.replace(raibert_hopper(), actuation="force-ramp")
    with pytest.raises(ParameterError, match="damping_ratio"):
        simulate(p, terrain.Flat(), ctl, duration_s=0.1)


def test_a_version_2_result_without_the_interval_clock_still_loads(tmp_path):
    from monopod.simulator import SimulationResult
    from monopod.simulator.result import VERSION

    p = RobotParams.reference()
    r = simulate(p, terrain.Flat(), raibert_hopper(), duration_s=1.0,
                 initial_state=State.apex(1.2, 0.05))
    path = r.save(tmp_path / "new.npz")
    with np.load(path, allow_pickle=False) as d:
        arrays = {k: d[k] for k in d.files}
    import json

    meta = json.loads(str(arrays["meta"]))
    meta["version"] = 2
    meta["state_layout"] = meta["state_layout"][:-1]
    arrays["meta"] = np.array(json.dumps(meta))
    arrays["ev_z"] = arrays["ev_z"][:, :-1]
    arrays["final_state"] = arrays["final_state"][:-1]
    np.savez(tmp_path / "old.npz", **arrays)
    old = SimulationResult.load(tmp_path / "old.npz")
    assert old.meta["version"] == VERSION and old.ev_z.shape == r.ev_z.shape
    np.testing.assert_array_equal(old.ev_z[:, :-1], r.ev_z[:, :-1])
    np.testing.assert_array_equal(old.log, r.log)
