"""The stick -> slide switch from both sides of the friction threshold and for both signs of
lambda_t, and the sliding force on the cone's edge against the motion.

A passive hop (motors held: no command steps, so the friction demand |lambda_t| / lambda_n of
the stuck foot evolves continuously) lands with the leg inclined; its mirror image (x -> -x)
puts the same demand on the other side. The pinned contact (mu = inf) gives the demand; a
finite mu must leave the run untouched until the demand reaches it, and switch to sliding
exactly there (complementing tests/test_contact.py: a foot at rest on a slope).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from monopod import Monopod, RobotParams, State, simulate, terrain
from monopod.simulator import core

P = RobotParams.reference()
M = Monopod(P)
S = np.zeros((5, 2))
S[3, 0] = S[4, 1] = 1.0
T_END = 3.0  # normalized: touch-down 0.548, the demand grows without bound towards lift-off
T_HOLD = 1.45  # before that growth


def _run(direction, friction, duration=T_END):
    s0 = State(q=(0.0, 1.15, 0.0, 0.05 * direction, 1.0), qd=(0.2 * direction, 0, 0, 0, 0))
    return simulate(P, terrain.Flat(), None, duration=duration, initial_state=s0,
                    friction=friction)


@pytest.fixture(scope="module")
def pinned():
    return {d: _run(d, math.inf) for d in (1, -1)}


def _stick_ratio(z):
    """Signed lambda_t / lambda_n of the stuck foot at state z, from M, h, Jc, Jc'q' (flat
    ground: world frame = terrain frame; motors held, u' = 0)."""
    q, qd, u = z[:5], z[5:10], z[10:12]
    tau = M.sea_torque(q, qd, u, np.zeros(2))
    Mi = np.linalg.inv(M.mass_matrix(q))
    J = M.contact_jacobian(q)
    rhs = J @ Mi @ (S @ tau - M.bias(q, qd)) + M.contact_jacobian_dot_qd(q, qd)
    lam = -np.linalg.solve(J @ Mi @ J.T, rhs)
    return lam[0] / lam[1]


def test_friction_ratio_is_the_magnitude_of_the_demand(pinned):
    for r in pinned.values():
        st = r.phase == 1
        assert st.sum() > 100 and not r.failed
        np.testing.assert_array_equal(r.friction_ratio[st], np.abs(r.lam[st, 0]) / r.lam[st, 1])
        assert np.all(r.friction_ratio[~st] == 0.0)  # flight: no demand (reductions work)
    # mirror images: the same demand with lambda_t of opposite sign, tick by tick
    np.testing.assert_allclose(pinned[-1].lam[:, 0], -pinned[1].lam[:, 0], atol=1e-10)
    np.testing.assert_allclose(pinned[-1].lam[:, 1], pinned[1].lam[:, 1], atol=1e-10)
    assert (pinned[1].lam[:, 0] > 1e-3).any() and (pinned[1].lam[:, 0] < -1e-3).any()


@pytest.mark.parametrize("mu", [0.5, 1.2])
def test_below_the_demand_the_foot_slides_where_the_ratio_reaches_mu(pinned, mu):
    signs = []
    for d, pin in pinned.items():
        r = _run(d, mu)
        slide = r.events("slide")
        assert slide, "the demand exceeds mu: the foot must slide"
        t_s = slide[0]["t"]
        # the first tick of the pinned run that needs more than mu
        need = np.nan_to_num(pin.friction_ratio) >= mu
        k = int(np.argmax(need))
        assert need[k] and k > 0
        assert pin.t[k - 1] < t_s <= pin.t[k]
        # the switch is located where the stuck foot's ratio is exactly mu
        ratio = _stick_ratio(slide[0]["z"])
        assert abs(ratio) == pytest.approx(mu, rel=1e-9)
        # it slides against its friction force: lambda_t = -mu s lambda_n
        assert slide[0]["info"][5] == -2.0 * np.sign(ratio)
        signs.append(np.sign(ratio))
        # until then it is the pinned run, bit for bit
        assert np.array_equal(r.log[:k], pin.log[:k])
        assert r.contact[k] == core.SLIDE or t_s == r.t[k]
    assert sorted(signs) == [-1.0, 1.0]  # each sign of lambda_t meets the threshold once


def test_a_sliding_foot_feels_mu_lambda_n_against_its_motion():
    for d in (1, -1):
        r = _run(d, 0.5)
        rows = np.flatnonzero(r.contact == core.SLIDE)
        assert rows.size >= 3
        for k in rows:
            v_t = (M.contact_jacobian(r.q[k]) @ r.qd[k])[0]  # flat ground: t = x
            assert abs(v_t) > 1e-9
            assert r.lam[k, 0] == pytest.approx(-0.5 * np.sign(v_t) * r.lam[k, 1], rel=1e-9,
                                                abs=1e-12)
        assert r.final_state[core.D_FRIC] > 0.0
        # the slip accounts: the distance slid (either way) and the time spent sliding
        evs = r.events()
        dist = dur = 0.0
        for e0, e1 in zip(evs, evs[1:], strict=False):
            if e0["kind"] == "slide":
                dist += abs(M.foot(e1["z"][:5])[0] - M.foot(e0["z"][:5])[0])
                dur += e1["t"] - e0["t"]
        assert dist > 1e-3
        assert r.final_state[core.SLIP] == pytest.approx(dist, rel=1e-8)
        assert r.final_state[core.T_SLIDE] == pytest.approx(dur, rel=1e-9)


def test_above_the_demand_the_foot_holds(pinned):
    for d, pin in pinned.items():
        early = pin.t < T_HOLD
        mu = 1.5 * np.nanmax(pin.friction_ratio[early])
        held = _run(d, mu, duration=T_HOLD)
        assert not held.failed and not held.events("slide")
        assert np.all(held.contact != core.SLIDE) and (held.contact == core.STICK).sum() > 100
        assert np.array_equal(held.log, pin.log[early])
        # the demand comes within 2/3 of mu: half of mu would not hold
        assert np.nanmax(held.friction_ratio) > 0.5 * mu


@pytest.mark.parametrize("deg", [30.0, 50.0])
def test_landings_outside_the_cone_are_the_faces_steeper_than_atan_mu(deg):
    """The summary's share of touch-downs outside the friction cone: a foot dropped onto a
    plane of `deg` lands outside the cone of mu = 1 (45 deg) exactly when the plane is
    steeper, never for mu = 1.5 (56 deg), and never for the pinned foot."""
    s0 = State(q=(0.0, 1.15, 0.0, 0.0, 1.0), qd=(0.0, 0, 0, 0, 0))
    shares = {}
    for mu in (1.0, 1.5, math.inf):
        r = simulate(P, terrain.Slope(deg), None, duration=0.8, initial_state=s0,
                     friction=mu)
        slopes = r.landing_slopes_deg()
        assert slopes.size >= 1
        np.testing.assert_allclose(slopes, deg, atol=1e-9)  # the plane's own face
        shares[mu] = r.summary()["landings_outside_cone_pct"]
    assert shares[1.0] == (100.0 if deg > 45.0 else 0.0)
    assert shares[1.5] == 0.0 and shares[math.inf] == 0.0
