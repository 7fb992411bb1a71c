"""The friction limit from both sides of the threshold and for both signs of lambda_t.

Today a foot whose |lambda_t| reaches mu lambda_n ends the run ("slip"); when the contact
model gains its stick/slide modes, the same thresholds decide the switch to sliding. A
passive hop (motors held: no command steps, so the friction demand evolves continuously)
lands with the leg inclined; its mirror image (x -> -x) puts the same demand on the other
side, so each sign of lambda_t meets the threshold once.
"""

from __future__ import annotations

import numpy as np
import pytest

from monopod import Monopod, RobotParams, State, simulate, terrain

P = RobotParams.reference()
M = Monopod(P)
S = np.zeros((5, 2))
S[3, 0] = S[4, 1] = 1.0
T_END = 3.0  # normalized: one stance (touch-down 0.548, lift-off 1.526)
T_HOLD = 1.45  # before the lift-off, where the passive foot's demand grows without bound


def _run(direction, friction=None, duration=T_END):
    s0 = State(q=(0.0, 1.15, 0.0, 0.05 * direction, 1.0), qd=(0.2 * direction, 0, 0, 0, 0))
    return simulate(P, terrain.Flat(), None, duration=duration, initial_state=s0,
                    friction=friction)


@pytest.fixture(scope="module")
def free():
    return {d: _run(d) for d in (1, -1)}


def _ratio_at(z):
    """Signed lambda_t / lambda_n at state z from M, h, Jc, Jc'q' (flat ground: world frame
    = terrain frame; motors held, u' = 0)."""
    q, qd, u = z[:5], z[5:10], z[10:12]
    tau = M.sea_torque(q, qd, u, np.zeros(2))
    Mi = np.linalg.inv(M.mass_matrix(q))
    J = M.contact_jacobian(q)
    rhs = J @ Mi @ (S @ tau - M.bias(q, qd)) + M.contact_jacobian_dot_qd(q, qd)
    lam = -np.linalg.solve(J @ Mi @ J.T, rhs)
    return lam[0] / lam[1]


def test_friction_ratio_is_the_magnitude_of_the_demand(free):
    for r in free.values():
        st = r.phase == 1
        assert st.sum() > 100 and not r.failed
        np.testing.assert_array_equal(r.friction_ratio[st], np.abs(r.lam[st, 0]) / r.lam[st, 1])
        assert np.all(np.isnan(r.friction_ratio[~st]))
    # mirror images: the same demand with lambda_t of opposite sign, tick by tick
    np.testing.assert_allclose(free[-1].lam[:, 0], -free[1].lam[:, 0], atol=1e-10)
    np.testing.assert_allclose(free[-1].lam[:, 1], free[1].lam[:, 1], atol=1e-10)
    assert (free[1].lam[:, 0] > 1e-3).any() and (free[1].lam[:, 0] < -1e-3).any()


@pytest.mark.parametrize("mu", [0.5, 1.2])
def test_below_the_demand_the_foot_slips_where_the_ratio_reaches_mu(free, mu):
    signs = []
    for d, r in free.items():
        s = _run(d, friction=mu)
        assert s.failed and "slip" in s.failure_reason
        # the first tick of the frictionless run that needs more than mu
        need = np.nan_to_num(r.friction_ratio) >= mu
        k = int(np.argmax(need))
        assert need[k] and k > 0
        assert r.t[k - 1] < s.failure_time <= r.t[k]
        # located where the ratio is exactly mu (recomputed from the state at the event)
        ratio = _ratio_at(s.events("failure")[0]["z"])
        assert abs(ratio) == pytest.approx(mu, rel=1e-9)
        signs.append(np.sign(ratio))
        # until then it is the frictionless run
        assert np.array_equal(s.log, r.log[: len(s.t)])
    assert sorted(signs) == [-1.0, 1.0]  # each sign of lambda_t meets the threshold once


def test_above_the_demand_the_foot_holds(free):
    for d, r in free.items():
        early = r.t < T_HOLD
        mu = 1.5 * np.nanmax(r.friction_ratio[early])
        held = _run(d, friction=mu, duration=T_HOLD)
        assert not held.failed and np.array_equal(held.log, r.log[early])
        assert (held.phase == 1).sum() > 100
        # the demand comes within 2/3 of mu: half of mu would not hold
        assert np.nanmax(held.friction_ratio) > 0.5 * mu
