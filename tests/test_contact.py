"""Coulomb contact: the stick / slide / flight mode the complementarity problem admits,
sliding against an independent re-integration, impacts with friction, the energy account
with friction, the pinned contact's inconsistent case, and the well-posed friction range."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from monopod import Monopod, RobotParams, terrain
from monopod.control.raibert import raibert_hopper
from monopod.simulator import (
    PythonController,
    State,
    contact,
    core,
    energy_account,
    passive,
    simulate,
)

P = RobotParams.reference()
M = Monopod(P)
DATA = Path(__file__).parent / "data"


def account(z: np.ndarray) -> float:
    return energy_account(M, z)


def standing_on_slope(deg: float, x: float = 0.3) -> tuple[State, terrain.Terrain]:
    """At rest, leg vertical (gamma = 0), foot on the slope: every body's centre of mass is
    straight above the foot and the leg spring carries the weight, so the stick force is
    vertical (lambda_t / lambda_n = tan(theta) in the terrain frame: friction holds uphill)."""
    ter = terrain.Slope(deg)
    u_l = 1.0 / P.k_l  # the spring force that carries m0 g = 1
    return State(q=(x, ter.height(x) + 1.0, 0.0, 0.0, 1.0), u=(0.0, u_l), phase="stance"), ter


@pytest.mark.parametrize("mu", [0.5, 1.0])
def test_mode_at_rest_on_a_slope_is_stick_iff_tan_theta_le_mu(mu):
    crit = math.degrees(math.atan(mu))
    for deg, want in ((crit - 0.5, core.STICK), (crit + 0.5, core.SLIDE)):
        st, ter = standing_on_slope(deg)
        r = simulate(P, ter, passive(st.u), duration=0.02, initial_state=st, friction=mu)
        assert r.contact[0] == want, (deg, r.contact[:3])
        if want == core.STICK:
            # the precondition: the stick force is vertical, its ratio tan(theta)
            lt, ln = r.lam[0]
            assert lt / ln == pytest.approx(math.tan(math.radians(deg)), rel=1e-9)
            assert not r.events("slide")
        else:
            lt, ln = r.lam[0]
            assert lt == pytest.approx(mu * ln, rel=1e-12)  # on the cone's edge, uphill
            assert M.foot(r.q[-1])[0] < M.foot(r.q[0])[0] - 1e-6  # the foot slides downhill


def _stick_force(q, qd, tau):
    """The pinned foot's force and q'' by a dense KKT solve of M q'' - Jc^T lam = S^T tau - h,
    Jc q'' = -Jc' q' (Monopod's public API only, not the simulator's contact code)."""
    J = M.contact_jacobian(q)
    K = np.zeros((7, 7))
    K[:5, :5] = M.mass_matrix(q)
    K[:5, 5:] = -J.T
    K[5:, :5] = J
    rhs = np.concatenate([np.r_[0, 0, 0, tau] - M.bias(q, qd), -M.contact_jacobian_dot_qd(q, qd)])
    sol = np.linalg.solve(K, rhs)
    return sol[5:], sol[:5]


@pytest.mark.parametrize(
    ("edge", "demand"),
    # (the "shrinks" cases once ended as FAIL_ZENO: advance_interval re-selected the kept
    # stick 16 times at a tick whose cone value was <= 0 by round-off)
    [(+1, "grows"), (-1, "grows"), (+1, "shrinks"), (-1, "shrinks")],
)  # fmt: skip
def test_switching_point_on_the_cone_edge_is_decided_by_the_friction_demand_rate(edge, demand):
    """A foot at rest whose stick force lies on an edge of the friction cone: stick and slide
    are both admissible at this instant (both margins vanish) and the next derivative decides.
    Physics, computed here without the simulator: the stick force lam(t) along the pinned
    flow; if the friction demand |lam_t| / lam_n grows, the stick force would leave the cone at
    once, so the foot slides (the way friction resists: against lam_t); if it shrinks, the
    force moves into the cone and the foot sticks. The state: the body pitching and the leg
    extending over a foot at rest, under a constant force-level command. Reversing q' keeps
    lam(0) (it depends on q' quadratically) and reverses lam'(0): the same slope and mu give
    both cases."""
    mu = 0.5
    tau = np.array([0.05, 1.0])  # hip torque, leg force [m0 g l0, m0 g]
    q = np.array([0.0, 1.0, 0.1, -0.1, 1.0])
    J = M.contact_jacobian(q)
    v = np.array([0.0, 0.0, 0.8, -0.5, 0.3])
    v = v - np.linalg.pinv(J) @ (J @ v)  # the foot at rest
    lam, _ = _stick_force(q, v, tau)
    # the terrain whose cone has lam on its right (edge +1: n + mu t) or left (n - mu t) edge
    a = edge * math.atan(mu)
    lh = lam / np.linalg.norm(lam)
    n = np.array([math.cos(a) * lh[0] - math.sin(a) * lh[1],
                  math.sin(a) * lh[0] + math.cos(a) * lh[1]])  # fmt: skip
    ter = terrain.Slope(math.degrees(math.atan2(-n[0], n[1])))
    n = ter.normal(0.0)
    t = np.array([n[1], -n[0]])
    ratio0 = (lam @ t) / (lam @ n)
    assert ratio0 == pytest.approx(edge * mu, rel=1e-12)
    # the rate of the demand along the stick flow, for +q' and -q'
    rates = {}
    for sgn in (1.0, -1.0):
        l0, qdd = _stick_force(q, sgn * v, tau)
        hstep = 1e-6
        l1, _ = _stick_force(q + hstep * sgn * v, sgn * v + hstep * qdd, tau)
        rates[sgn] = (abs(l1 @ t) / (l1 @ n) - abs(l0 @ t) / (l0 @ n)) / hstep
    assert rates[1.0] == pytest.approx(-rates[-1.0], rel=1e-4) and abs(rates[1.0]) > 0.05
    sgn = max(rates, key=rates.get) if demand == "grows" else min(rates, key=rates.get)
    # mu a relative 1e-12 off the edge, far inside MARGIN_TOL (a switching point), on the
    # side where the sign of the margins alone would choose the other mode
    mu_run = abs(ratio0) * (1.0 + 1e-12 if demand == "grows" else 1.0 - 1e-12)
    qq = q.copy()
    f = M.foot(q)
    qq[1] += ter.height(f[0]) - f[1]  # put the foot on the slope
    st = State(q=tuple(qq), qd=tuple(sgn * v), phase="stance")
    ctl = PythonController(lambda *_: np.array([tau[0], tau[1], 0.0, 0.0]), "force")
    r = simulate(P, ter, ctl, duration=0.05, initial_state=st, friction=mu_run)
    assert not r.failed, r.failure_reason
    if demand == "grows":
        slides = r.events("slide")
        assert slides and slides[0]["t"] < 1e-9  # at once
        s = -edge  # friction pushes along +edge t: the foot slides the other way
        assert slides[0]["info"][5] == 2 * s
        assert set(r.contact[1:]) == {core.SLIDE}
        lt, ln = r.lam[-1]
        assert lt == pytest.approx(-s * mu_run * ln, rel=1e-9)  # on the cone's edge
        assert s * (M.foot(r.q[-1]) - M.foot(r.q[0])) @ t > 1e-9
    else:
        assert not r.events("slide") and set(r.contact) == {core.STICK}
        lt, ln = r.lam[-1]
        assert abs(lt) / ln < mu_run - 1e-4  # the force went into the cone


def _free_foot_bias(q, qd, J, Mi):
    """The foot's acceleration at zero torque and zero contact force: Jc M^-1 (-h) + Jc' q'."""
    return J @ Mi @ -M.bias(q, qd) + M.contact_jacobian_dot_qd(q, qd)


def _switching_points(rng, n):
    """Random switching points of a foot at rest (body moving over it, random torques) for mu
    in the well-posed range: the stick force on an edge of the cone (the terrain chosen so),
    or lambda = 0 (the torques chosen so that the free foot does not accelerate, b = 0);
    and lambda = 0 under a sliding foot (n.b = 0 by the leg force)."""
    Sa = np.eye(5)[:, 3:5]
    for _ in range(n):
        q = np.array([0.0, 1.0, rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6),
                      rng.uniform(0.7, 1.2)])  # fmt: skip
        mu = float(rng.choice([0.3, 1.0, 2.0]))
        J = M.contact_jacobian(q)
        Mi = np.linalg.inv(M.mass_matrix(q))
        W, Bt = J @ Mi @ J.T, J @ Mi @ Sa
        v = rng.normal(0, 0.7, 5)
        v -= np.linalg.pinv(J) @ (J @ v)  # the foot at rest
        kind = rng.integers(3)
        if kind == 0:  # the stick force on a cone edge
            tau = rng.normal(0, 0.3, 2)
            lam = -np.linalg.solve(W, _free_foot_bias(q, v, J, Mi) + Bt @ tau)
            a = rng.choice([-1, 1]) * math.atan(mu)  # n: lam turned by -+atan(mu)
            th = -(math.atan2(lam[0], lam[1]) - a)
            if abs(th) < 1.2:
                yield "edge", q, v, tau, mu, 0, th
        elif kind == 1:  # lambda = 0 at rest
            tau = np.linalg.solve(Bt, -_free_foot_bias(q, v, J, Mi))
            yield "lambda=0", q, v, tau, mu, 0, rng.uniform(-0.6, 0.6)
        else:  # lambda = 0 under a sliding foot: n.b = 0
            th = rng.uniform(-0.6, 0.6)
            nrm = np.array([-math.sin(th), math.cos(th)])
            vt = rng.choice([-1, 1]) * rng.uniform(0.05, 0.5)
            qd = v + np.linalg.pinv(J) @ (np.array([nrm[1], -nrm[0]]) * vt)
            t_a = rng.normal(0, 0.3)
            t_l = -(nrm @ (_free_foot_bias(q, qd, J, Mi) + Bt[:, 0] * t_a)) / (nrm @ Bt[:, 1])
            yield "sliding lambda=0", q, qd, np.array([t_a, t_l]), mu, int(np.sign(vt)), th


def test_switching_points_below_the_well_posed_mu_have_one_rising_candidate():
    """At a switching point the tied candidates share one contact force (the stick force on
    the cone's edge is that edge's sliding force; a lift-off has lambda = 0), so their flows
    agree to first order and the margins' rates are the margins of one next-order problem,
    which below mu* has one solution: exactly one tied candidate's margin rises, and the
    selection takes it (the rate rule, not the order of the candidates or the vanishing
    margins: every candidate rises somewhere)."""
    xs = zs = np.zeros(1)
    opts = np.zeros(core.N_OPTS)  # force level (O_ACT 0)
    model = core.Model(P.array(), opts, core.Ground(xs, zs, 0.0))
    sc, d = core.mode_scratch(), core.workspace().flow.dyn
    g = sc.geom
    chosen = {}
    rng = np.random.default_rng(7)
    for kind, q, qd, tau, mu, mv, th in _switching_points(rng, 600):
        opts[core.O_MU] = mu
        contact.segment_geometry(0, mu, xs, zs, math.tan(th), g)
        cmd = np.array([tau[0], tau[1], 0.0, 0.0])
        f = core.Flow(q, qd, np.zeros(2), sc.tau, sc.ud, sc.qdd, sc.lam, d)
        rates = {}
        for c in range(4):
            sgn = (0, g[contact.G_SA], g[contact.G_SB], 0)[c]
            if (c == contact.C_STICK and mv) or (mv and sgn and sgn != mv):
                continue
            m = contact._margin(c, f, mv != 0, 0.0, cmd, model, sc)
            if abs(m) <= 1e-12:  # tied (the others are clearly inadmissible)
                rates[c] = contact._margin_rate(c, f, mv != 0, 0.0, m, cmd, model, sc)
            else:
                assert m < -1e-6, (kind, c, m)
        assert len(rates) >= 2, (kind, rates)
        rising = [c for c, r in rates.items() if r > 1e-6]
        assert len(rising) == 1 and all(r < -1e-6 for c, r in rates.items() if c != rising[0])
        got = contact.choose_mode(f, mv, 0.0, cmd, model, sc)
        assert got == rising[0], (kind, rates, got)
        chosen.setdefault(kind, set()).add(got)
    assert chosen["edge"] == {contact.C_STICK, contact.C_SLIDE_A, contact.C_SLIDE_B}
    assert chosen["lambda=0"] == {contact.C_STICK, contact.C_SLIDE_A, contact.C_SLIDE_B,
                                  contact.C_FLIGHT}  # fmt: skip
    assert chosen["sliding lambda=0"] == {contact.C_SLIDE_A, contact.C_SLIDE_B, contact.C_FLIGHT}


def _margins(q, qd, tau, mu, th, mv=0):
    """Every admissible candidate's margin at (q, q') under the torques tau, on a plane of
    slope angle th through the foot, and the selection's choice."""
    xs = zs = np.zeros(1)
    opts = np.zeros(core.N_OPTS)  # force level
    opts[core.O_MU] = mu
    model = core.Model(P.array(), opts, core.Ground(xs, zs, 0.0))
    sc, d = core.mode_scratch(), core.workspace().flow.dyn
    g = sc.geom
    contact.segment_geometry(0, mu, xs, zs, math.tan(th), g)
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    cmd = np.array([tau[0], tau[1], 0.0, 0.0])
    f = core.Flow(q, qd, np.zeros(2), sc.tau, sc.ud, sc.qdd, sc.lam, d)
    m = np.full(4, -np.inf)
    for c in range(4):
        sgn = (0, g[contact.G_SA], g[contact.G_SB], 0)[c]
        if (c == contact.C_STICK and mv) or (mv and sgn and sgn != mv):
            continue
        m[c] = contact._margin(c, f, mv != 0, 0.0, cmd, model, sc)
    return m, contact.choose_mode(f, mv, 0.0, cmd, model, sc)


def test_a_free_motion_that_clears_the_ground_is_flight_even_where_a_contact_is_consistent():
    """Below the well-posed mu* a separating free motion leaves every contact candidate a
    smaller margin (the plain argmax would pick flight too: 2000 random states at mu 0.3, 1
    and 2); above it (mu = 10, a state found by such a search) sticking is consistent
    beside flight, with the larger margin, and the selection still takes flight: no force
    where none is needed."""
    rng = np.random.default_rng(0)
    n_flight = 0
    for _ in range(2000):
        q = np.array([0.0, 1.0, rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6),
                      rng.uniform(0.6, 1.3)])  # fmt: skip
        J = M.contact_jacobian(q)
        th = rng.uniform(-0.8, 0.8)
        v = rng.normal(0, 0.7, 5)
        v -= np.linalg.pinv(J) @ (J @ v)  # the foot at rest on the plane
        tau = rng.normal(0, 1.0, 2)
        for mu in (0.3, 1.0, 2.0):
            m, got = _margins(q, v, tau, mu, th)
            if m[contact.C_FLIGHT] > contact.MARGIN_TOL:
                n_flight += 1
                assert np.argmax(m) == contact.C_FLIGHT == got, (mu, m)
    assert n_flight > 1000
    q = [0.0, 1.0, -0.28463880270369507, 0.23664580457299056, 0.8962894754154911]
    qd = [-0.7507261951091735, -0.4569776424766056, 0.49857606295007373, 0.31359287124677293,
          -0.4924672299569085]  # fmt: skip
    m, got = _margins(q, qd, [0.5147377005677587, 0.475912523588532], 10.0,
                      -0.6107279321122084)
    assert m[contact.C_STICK] > m[contact.C_FLIGHT] > contact.MARGIN_TOL
    assert got == contact.C_FLIGHT


def _slide_rhs_independent(mu, nrm, u):
    """Sliding on a plane of normal n by a dense 6x6 solve of M q'' - Jc^T d lam_n = S^T tau - h,
    n^T (Jc q'' + Jc' q') = 0, from docs/contact.md's equations with Monopod's public API."""
    n = np.asarray(nrm)
    t = np.array([n[1], -n[0]])

    def f(_, y):
        q, qd = y[:5], y[5:]
        J = M.contact_jacobian(q)
        s = np.sign(t @ (J @ qd))
        d = n - mu * s * t
        tau = M.sea_torque(q, qd, u, np.zeros(2))
        K = np.zeros((6, 6))
        K[:5, :5] = M.mass_matrix(q)
        K[:5, 5] = -J.T @ d
        K[5, :5] = n @ J
        rhs = np.concatenate([np.r_[0, 0, 0, tau] - M.bias(q, qd),
                              [-n @ M.contact_jacobian_dot_qd(q, qd)]])
        sol = np.linalg.solve(K, rhs)
        return np.concatenate([qd, sol[:5]]), sol[5], t @ (J @ qd)

    return f


def test_sliding_matches_an_independent_reintegration():
    mu, deg = 0.5, 35.0
    st, ter = standing_on_slope(deg)
    r = simulate(P, ter, passive(st.u), duration=0.6, initial_state=st, friction=mu,
                 rtol=1e-11, atol=1e-12)
    assert r.contact[0] == core.SLIDE
    n = ter.normal(0.3)
    f = _slide_rhs_independent(mu, n, np.array(st.u))
    y0 = np.concatenate([r.q[0], r.qd[0]])

    def lift(t, y):
        return f(t, y)[1]

    lift.terminal = True
    lift.direction = -1
    sol = solve_ivp(lambda t, y: f(t, y)[0], (0.0, 0.6), y0, method="DOP853", rtol=1e-12,
                    atol=1e-13, events=lift, dense_output=True)
    # compare over the slide, up to the first mode change of either integration
    ends = [e["t"] for e in r.events() if e["kind"] in ("liftoff", "stick", "slide")
            and e["t"] > 0]
    t_end = min([0.6, *ends, *(sol.t_events[0] if sol.t_events[0].size else [])])
    k = (r.t > 0) & (r.t < t_end - 1e-6)  # at t = 0 the foot is still at rest
    assert k.sum() > 50
    ref = sol.sol(r.t[k]).T
    assert np.abs(ref[:, :5] - r.q[k]).max() < 1e-8
    assert np.abs(ref[:, 5:] - r.qd[k]).max() < 1e-8
    # the logged force is the sliding force of the reference
    ln = np.array([f(0.0, y)[1] for y in ref[::10]])
    np.testing.assert_allclose(r.lam[k][::10, 1], ln, rtol=1e-7, atol=1e-9)
    # energy: what sliding took out is friction dissipation
    assert r.final_state[core.D_FRIC] > 0 and r.final_state[core.SLIP] > 0
    assert abs(account(r.final_state) - account(_z0(r))) < 1e-9


def _z0(r):
    z = np.zeros(core.NZ)
    z[:5], z[5:10], z[10:12] = r.q[0], r.qd[0], r.u[0]
    return z


@pytest.mark.parametrize("seed", range(6))
def test_impact_with_friction_respects_cone_complementarity_and_loses_energy(seed):
    rng = np.random.default_rng(seed)
    opts = np.zeros(core.N_OPTS)
    model = core.Model(P.array(), opts, core.Ground(np.zeros(1), np.zeros(1), 0.0))
    sc, d = core.mode_scratch(), core.workspace().flow.dyn
    for _ in range(200):
        mu = float(rng.choice([0.3, 1.0, 3.0]))
        opts[core.O_MU] = mu
        th = rng.uniform(-1.2, 1.2)
        n = np.array([-math.sin(th), math.cos(th)])
        t = np.array([n[1], -n[0]])
        q = np.array([0.0, 1.0, rng.uniform(-0.5, 0.5), rng.uniform(-0.6, 0.6),
                      rng.uniform(0.8, 1.2)])  # fmt: skip
        qd = rng.normal(0, 1.0, 5)
        J = M.contact_jacobian(q)
        v = J @ qd
        if v @ n >= -1e-3:  # only approaching feet strike
            qd -= np.linalg.pinv(J) @ (n * (v @ n + rng.uniform(0.1, 1.0)))
        z = np.zeros(core.NZ)
        z[:5], z[5:10] = q, qd
        ke0 = M.kinetic_energy(q, qd)
        loss, sign = contact.plastic_impact(z, n[0], n[1], np.zeros(4), model, sc, d)
        qd1 = z[5:10]
        W = J @ np.linalg.solve(M.mass_matrix(q), J.T)
        imp = np.linalg.solve(W, J @ (qd1 - qd))  # the impulse on the foot
        pn, pt = imp @ n, imp @ t
        v1 = J @ qd1
        assert abs(v1 @ n) < 1e-12  # plastic
        assert pn > 0
        assert loss == pytest.approx(ke0 - M.kinetic_energy(q, qd1), abs=1e-12)
        assert loss >= -1e-14
        if sign == 0:
            assert np.abs(v1).max() < 1e-12 and abs(pt) <= mu * pn * (1 + 1e-12)
        else:
            assert pt == pytest.approx(-mu * sign * pn, rel=1e-10)  # on the cone's edge
            assert np.sign(v1 @ t) == sign  # friction opposes the slip, which goes on
            # and the stopping impulse would have been outside the cone
            p_stick = np.linalg.solve(W, -v)
            assert abs(p_stick @ t) > mu * (p_stick @ n)


def test_energy_account_closes_over_stick_slide_and_flight():
    for mu, ter in ((0.6, terrain.Rough(sigma=0.03, seed=5)), (1.0, terrain.Slope(12.0))):
        r = simulate(P, ter, raibert_hopper(speed=0.15), duration_s=4.0,
                     initial_state=State.apex(1.2, 0.05, terrain=ter), friction=mu,
                     rtol=1e-10, atol=1e-11)
        modes = set(np.unique(r.contact))
        assert modes == {0, 1, 2}, modes  # the run flies, sticks and slides
        e0 = account(_z0(r))
        err = max(abs(account(z) - e0) for z in r.ev_z)
        assert err < 1e-8 * max(1.0, abs(e0)), err
        assert r.final_state[core.D_FRIC] > 0


def test_pinned_contact_follows_the_previous_simulator_then_reports_inconsistency():
    """mu = inf is the former no-slip pin: the same trajectory (recorded from the simulator
    before friction was added, tests/data) until the lift-off it cannot resolve, which ends
    the run as an inconsistent contact instead of chattering."""
    ref = np.load(DATA / "pinned_flat_raibert_v0.npz")
    ctl = raibert_hopper(grip=math.inf)  # the law of that recording: no grip limit
    r = simulate(P, terrain.Flat(), ctl, duration_s=2.0, initial_state=State.apex(1.2, 0.05),
                 friction=math.inf)
    assert r.failure_code == core.FAIL_INCONSISTENT
    t_fail = r.failure_time
    # the old run chattered there: a lift-off and a touch-down 4e-4 later
    k_old = np.flatnonzero(np.diff(ref["ev_t"]) < 1e-3)[0]
    assert t_fail == pytest.approx(ref["ev_t"][k_old], abs=1e-9)
    n = min(r.t.size, ref["t"].size * 10)
    rows = np.arange(0, n, 10)
    rows = rows[r.t[rows] < t_fail]
    assert np.abs(r.q[rows] - ref["q"][: rows.size]).max() < 1e-9
    assert np.abs(r.qd[rows] - ref["qd"][: rows.size]).max() < 1e-8
    old_ev = ref["ev_t"][ref["ev_t"] < t_fail - 1e-6]
    new_ev = r.ev_t[r.ev_t < t_fail - 1e-6]
    np.testing.assert_allclose(new_ev, old_ev, atol=1e-9)
    # from the pinned run's stance state 0.1 before that lift-off, a foot with friction
    # slides as its normal force vanishes, and leaves cleanly
    k = int(np.searchsorted(r.t, t_fail - 0.1))
    assert r.phase[k] == 1
    st = State(q=tuple(r.q[k]), qd=tuple(r.qd[k]), u=tuple(r.u[k]), phase="stance")
    f = simulate(P, terrain.Flat(), ctl, duration=0.4, initial_state=st, friction=3.0)
    assert not f.failed
    kinds = [e["kind"] for e in f.events()]
    assert kinds[:2] == ["slide", "liftoff"], kinds
    t_lo = f.events("liftoff")[0]["t"] + r.t[k]
    assert abs(t_lo - t_fail) < 0.01  # the same stance, ended by a short slide
    assert f.events("liftoff")[0]["info"][5] == 0


def test_sliding_off_a_convex_vertex_flies_and_into_a_concave_one_strikes():
    # a foot dragged across a rough patch on a low-friction surface meets both vertex kinds
    seen = {"impact": 0, "vertex_liftoff": 0}
    for seed in range(3):
        r = simulate(P, terrain.Rough(sigma=0.02, seed=seed), raibert_hopper(speed=0.2),
                     duration_s=6.0, friction=0.25, initial_state=State.apex(1.2, 0.1))
        assert r.failure_code not in (core.FAIL_INCONSISTENT, core.FAIL_ZENO, core.FAIL_STEP)
        for e in r.events():
            if e["kind"] == "impact":
                seen["impact"] += 1
                # the foot is at a breakpoint, and its normal velocity vanished
                f = M.foot(e["z"][:5])
                assert np.min(np.abs(r.terrain.xs - f[0])) < 1e-9
                nrm = e["info"][2:4]
                assert abs(nrm @ (M.contact_jacobian(e["z"][:5]) @ e["z"][5:10])) < 1e-9
        ev = r.events()
        for a, b in zip(ev, ev[1:], strict=False):
            if a["kind"] == "slide" and b["kind"] == "liftoff":
                xs = r.terrain.xs
                f = M.foot(b["z"][:5])
                if np.min(np.abs(xs - f[0])) < 1e-9:
                    seen["vertex_liftoff"] += 1
    assert seen["impact"] > 0 and seen["vertex_liftoff"] > 0, seen


def test_friction_is_validated_and_recorded():
    from monopod.errors import ParameterError

    for bad in (0.0, -1.0, float("nan"), "x"):
        with pytest.raises(ParameterError, match="friction"):
            simulate(P, duration=0.1, friction=bad)
    r = simulate(P, duration=0.1, friction=math.inf)
    assert r.meta["friction"] == "inf" and r.summary()["friction"] == "inf"
    assert simulate(P, duration=0.1).meta["friction"] == 1.0


def test_sliding_is_well_posed_below_the_computed_mu_star():
    res = contact.sliding_well_posed_mu(P, samples=3000)
    mu_star = res["mu_max"]
    assert 3.0 < mu_star < 10.0  # the reference robot: about 5.6
    q = res["q"]
    th = math.radians(res["terrain_angle_deg"])
    n = np.array([-math.sin(th), math.cos(th)])
    t = np.array([n[1], -n[0]])
    J = M.contact_jacobian(q)
    W = J @ np.linalg.solve(M.mass_matrix(q), J.T)
    # at the minimizer the slide denominator W_nn - mu |W_nt| vanishes at mu = mu*
    assert n @ W @ n - mu_star * abs(n @ W @ t) == pytest.approx(0.0, abs=1e-12)


def test_a_jammed_wedge_lets_go_when_the_free_foot_clears_both_segments():
    # a concave vertex whose two cones together span more than 180 deg (both sides steeper
    # than 45 deg at mu = 1) holds a pushed-in foot whatever the force; but a retracting leg
    # pulls the free foot up out of the V: the free motion clears both segments, so the foot
    # must lift off at once (flight needs no force) rather than stay jammed
    from monopod.simulator.controller import PythonController

    ter = terrain.Rough(sigma=0.3, spacing=0.1, seed=0)
    xs, zs = ter.xs, ter.zs
    i = next(i for i in range(2, xs.size - 1)
             if zs[i - 1] - zs[i] > 1.3 * 0.1 and zs[i + 1] - zs[i] > 1.3 * 0.1)
    x0, z0 = float(xs[i]), float(zs[i])
    for f_leg, lifts in ((-3.0, True), (0.0, False)):
        ctl = PythonController(lambda t, q, qd, u, ph, f=f_leg: np.array([0.0, f]))
        start = State(q=(x0, z0 + 1.0, 0.0, 0.0, 1.0), u=(0.0, 1.0 / P.k_l), phase="stance")
        r = simulate(P, ter, ctl, duration_s=0.02, friction=1.0, initial_state=start)
        kinds = [e["kind"] for e in r.events()]
        if lifts:
            assert "liftoff" in kinds and r.events("liftoff")[0]["t"] < 1e-9, kinds
        else:  # pushed in by its weight: held in the wedge
            assert "liftoff" not in kinds, kinds
            assert np.allclose(M.foot(r.q[-1]), (x0, z0), atol=1e-9)


def test_a_sliding_foot_stays_on_its_segments_line_to_round_off():
    # the slide flow holds the foot on the line only to the integrator's tolerance; each
    # accepted step projects it back (positions and velocities), so at a loose tolerance and
    # long steps (100 Hz ticks) the foot still stays on the line to round-off
    mu, deg = 0.5, 35.0
    st, ter = standing_on_slope(deg)
    r = simulate(P, ter, passive(st.u), duration=0.6, initial_state=st, friction=mu,
                 rtol=1e-4, atol=1e-5, control_rate_hz=100.0)
    k = r.contact == core.SLIDE
    assert k.sum() > 5
    n = ter.normal(0.3)
    feet = np.array([M.foot(q) for q in r.q[k]])
    gap = (feet[:, 0] - 0.3) * n[0] + (feet[:, 1] - ter.height(0.3)) * n[1]
    assert np.abs(gap).max() < 1e-13
    vn = np.array([n @ (M.contact_jacobian(q) @ qd) for q, qd in zip(r.q[k], r.qd[k],
                                                                      strict=True)])
    # the velocity is projected with the Jacobian of the last Newton iterate (off by the
    # drift it corrected), which leaves a normal velocity of the drift's order (2.7e-9 here)
    assert np.abs(vn).max() < 1e-8
