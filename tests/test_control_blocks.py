"""The blocks of the paper's controller (Fig. 2), each kernel called from Python against an
independent reference: the gait's own interpolation, the forward dynamics, the angular
momentum about the foot, eq. 12, hand-computed fuzzy inference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from monopod import Monopod, RobotParams
from monopod.control import feedback as fb
from monopod.control import modifier as md
from monopod.control import regulator as rg
from monopod.control.feedforward import inverse_dynamics, pinned_acceleration
from monopod.control.trajectory import sample, trajectory_params
from monopod.gaits.library import load_library_gait

P = RobotParams.reference()
M = Monopod(P)
GAIT = load_library_gait(14.5)


# -- trajectory source -----------------------------------------------------------------------
def test_spline_is_the_gaits_collocation_polynomial_and_periodic():
    trj = trajectory_params(GAIT, "spline")
    taus = np.linspace(0.0, 3.0 * GAIT.period, 601)
    for tau in taus:
        q, qd, _ = sample(trj, tau)
        qg, qdg = GAIT.state(tau)  # numpy reference (x advances by the stride per period)
        np.testing.assert_allclose(q, qg, atol=1e-13)
        np.testing.assert_allclose(qd, qdg, atol=1e-12)
    # q'' is the derivative of q' inside a phase (central differences)
    h = 1e-6
    for tau in (0.3 * GAIT.durations["flight"], GAIT.durations["flight"] + 0.4):
        _, qdp, _ = sample(trj, tau + h)
        _, qdm, _ = sample(trj, tau - h)
        _, _, qdd = sample(trj, tau)
        np.testing.assert_allclose(qdd, (qdp - qdm) / (2 * h), atol=1e-5)


def test_linear_interpolation_passes_through_every_sample():
    trj = trajectory_params(GAIT, "linear")
    for name in ("flight", "stance"):
        ph = GAIT.phases[name]
        for j in range(0, ph.t.size - 1, 7):  # the last flight sample is the pre-impact one
            q, qd, qdd = sample(trj, ph.t[j])
            np.testing.assert_allclose(q, ph.q[j], atol=1e-12)
            np.testing.assert_allclose(qd, ph.qd[j], atol=1e-12)
            np.testing.assert_allclose(qdd, ph.qdd[j], atol=1e-12)
    # halfway between two samples: the mean
    ph = GAIT.phases["stance"]
    q, _, _ = sample(trj, 0.5 * (ph.t[4] + ph.t[5]))
    np.testing.assert_allclose(q, 0.5 * (ph.q[4] + ph.q[5]), atol=1e-12)


# -- feed-forward -----------------------------------------------------------------------------
def _stance_state(rng):
    q = np.array([0.1, 0.95, 0.05, -0.1, 0.93]) + 0.05 * rng.standard_normal(5)
    qd = 0.3 * rng.standard_normal(5)
    J = M.contact_jacobian(q)
    return q, qd - np.linalg.pinv(J) @ (J @ qd)  # a velocity that keeps the foot still


def _foot_angular_momentum_row(q):
    """c(q) with L_foot = c . q' (angular momentum about the foot point; linear in q')."""
    rf, rc = M.foot(q), M.com(q)
    out = np.empty(5)
    for i in range(5):
        e = np.zeros(5)
        e[i] = 1.0
        pm = M.linear_momentum(q, e)
        out[i] = M.angular_momentum(q, e) + (rc[0] - rf[0]) * pm[1] - (rc[1] - rf[1]) * pm[0]
    return out


def test_stance_feedforward_reproduces_a_model_consistent_acceleration_exactly():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd = _stance_state(rng)
        tau0 = rng.standard_normal(2)
        qdd0, lam0 = M.forward_dynamics(q, qd, tau0, stance=True)
        tau, lam = inverse_dynamics(P, q, qd, qdd0, stance=True)  # no force measured
        np.testing.assert_allclose(tau, tau0, atol=1e-11)
        np.testing.assert_allclose(lam, lam0, atol=1e-11)  # recovered from eq. 6, row 1
        # and any pinned acceleration with the state's angular-momentum rate about the foot
        c = _foot_angular_momentum_row(q)
        J = M.contact_jacobian(q)
        N = np.linalg.svd(J)[2][2:].T  # motions that keep the foot still (5x3)
        w = np.linalg.svd((c @ N)[None, :])[2][1:].T  # keep c . delta = 0: 2 directions
        delta = N @ w @ rng.standard_normal(2)
        tau1, _ = inverse_dynamics(P, q, qd, qdd0 + delta, stance=True)
        qdd1, _ = M.forward_dynamics(q, qd, tau1, stance=True)
        np.testing.assert_allclose(qdd1, qdd0 + delta, atol=1e-10)


def test_stance_feedforward_error_is_one_direction_the_angular_momentum_about_the_foot():
    rng = np.random.default_rng(4)
    q, qd = _stance_state(rng)
    qdd0, _ = M.forward_dynamics(q, qd, np.array([0.1, 1.0]), stance=True)
    J = M.contact_jacobian(q)
    N = np.linalg.svd(J)[2][2:].T
    c = _foot_angular_momentum_row(q)
    errs = []
    for _ in range(6):
        want = qdd0 + N @ rng.standard_normal(3)  # pinned, but not what the state admits
        tau, _ = inverse_dynamics(P, q, qd, want, stance=True)
        got, _ = M.forward_dynamics(q, qd, tau, stance=True)
        errs.append(got - want)
        # the untracked quantity: the rate of angular momentum about the foot is the
        # state's, whatever is asked (the actuators exert no moment about the foot)
        assert c @ got == pytest.approx(c @ qdd0, abs=1e-10)
    sv = np.linalg.svd(np.array(errs), compute_uv=False)
    assert sv[0] > 1e-3 and sv[1] < 1e-10 * sv[0]  # every error along one direction


def test_flight_feedforward_reproduces_the_joint_rows():
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = np.array([0.0, 1.2, 0.1, 0.2, 1.0]) + 0.1 * rng.standard_normal(5)
        qd = 0.5 * rng.standard_normal(5)
        tau0 = rng.standard_normal(2)
        qdd0, _ = M.forward_dynamics(q, qd, tau0, stance=False)
        tau, lam = inverse_dynamics(P, q, qd, qdd0, stance=False)
        np.testing.assert_allclose(tau, tau0, atol=1e-12)
        assert np.all(lam == 0.0)


def test_pinned_kinematics_keep_the_foot_still():
    rng = np.random.default_rng(6)
    for _ in range(10):
        q, qd = _stance_state(rng)
        thdd = rng.standard_normal(3)
        qdd = pinned_acceleration(q, qd, thdd)
        np.testing.assert_allclose(M.contact_jacobian(q) @ qdd,
                                   -M.contact_jacobian_dot_qd(q, qd), atol=1e-12)
        np.testing.assert_array_equal(qdd[2:], thdd)


# -- feedback ---------------------------------------------------------------------------------
def test_gains_place_critically_damped_poles():
    g = fb.feedback_gains(GAIT)
    d = g["design"]
    for kp, kd in zip(g["kp_stance"], g["kd_stance"], strict=True):
        assert fb.critical_damping_check(kp, kd) == pytest.approx(1.0)
        assert math.sqrt(kp) == pytest.approx(d["omega_stance"])
    # flight: M_j e'' + Kd e' + Kp e = 0 has a double pole at -omega_f for both joints
    Mj = np.array(d["joint_inertia_flight"])
    Kp, Kd = g["kp_flight"].reshape(2, 2), g["kd_flight"].reshape(2, 2)
    A = np.block([[np.zeros((2, 2)), np.eye(2)],
                  [-np.linalg.solve(Mj, Kp), -np.linalg.solve(Mj, Kd)]])
    np.testing.assert_allclose(np.linalg.eigvals(A).real, -d["omega_flight"], rtol=1e-6)
    # the settling time is the stated fraction of the phase
    assert d["settle_2pct_stance"] == pytest.approx(0.5 * GAIT.durations["stance"])
    # the kernels from Python: PD laws on (phi, alpha, l) and on the joints
    prm = fb.feedback_params(g)
    q, qd = np.zeros(5), np.zeros(5)
    qdes, qddes = np.array([0, 0, 0.1, 0.2, 0.3]), np.array([0, 0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(fb.stance_feedback(prm, q, qd, qdes, qddes),
                               g["kp_stance"] * qdes[2:] + g["kd_stance"] * qddes[2:])
    np.testing.assert_allclose(fb.flight_feedback(prm, q, qd, qdes, qddes),
                               Kp @ qdes[3:] + Kd @ qddes[3:])


# -- trajectory modifier ----------------------------------------------------------------------
def test_soft_weights_meet_eq12():
    T = GAIT.durations["flight"]
    tau = T / 3.0
    a0, b0 = md.weights(0.0, tau, tau)
    assert (a0, b0) == (1.0, 0.0)
    h = 1e-6
    aT, bT = md.weights(T, tau, tau)
    assert aT == pytest.approx(0.0, abs=2e-4) and bT == pytest.approx(1.0, abs=2e-4)
    for s, tol in ((0.0, 1e-5), (T, 5e-3)):  # a'(0) = b'(0) = 0; a'(T), b'(T) -> 0
        ap, bp = md.weights(s + h, tau, tau)
        am, bm = md.weights(max(s - h, 0.0), tau, tau)
        assert abs(ap - am) / (2 * h) < tol / T and abs(bp - bm) / (2 * h) < tol / T


@pytest.mark.parametrize("extrapolate", ["deviation", "state"])
@pytest.mark.parametrize("derivatives", ["weighted", "exact"])
def test_soft_transition_starts_with_zero_error_and_ends_on_the_gait(extrapolate, derivatives):
    mod, _ = md.modifier_params(GAIT, restart=True, soft=True, raibert=False, arc=True,
                                extrapolate=extrapolate, derivatives=derivatives)
    ms = md.modifier_state()
    trj = trajectory_params(GAIT, "spline")
    md.clock(mod, ms, 0.0, 0)  # first tick: flight
    t_td = 0.7  # a touch-down detected at t = 0.7 (any time): restart at tau = T_f
    tau, s, new = md.clock(mod, ms, t_td, 1)
    assert new and s == 0.0 and tau == pytest.approx(GAIT.durations["flight"])
    q = np.array([0.3, 1.05, 0.02, 0.05, 1.02])
    qd = np.array([0.1, -0.3, 0.2, -0.1, -0.4])
    q_opt, qd_opt, qdd_opt = sample(trj, tau)
    md.anchor(mod, ms, s, q, qd, q_opt, qd_opt)
    q_des, qd_des, _ = md.blend(mod, ms, 1, s, q_opt, qd_opt, qdd_opt)
    np.testing.assert_allclose(q_des, q, atol=1e-14)  # e = 0
    np.testing.assert_allclose(qd_des, qd, atol=1e-14)  # e' = 0
    # a nominal phase later the desired trajectory is the gait's (eq. 12 to exp(-9))
    T = GAIT.durations["stance"]
    q_opt, qd_opt, qdd_opt = sample(trj, tau + T * 0.999)
    q_des, _, _ = md.blend(mod, ms, 1, T * 0.999, q_opt, qd_opt, qdd_opt)
    np.testing.assert_allclose(q_des, q_opt, atol=1e-3)


def test_deviation_extrapolation_is_the_identity_on_the_gait():
    mod, _ = md.modifier_params(GAIT, restart=True, soft=True, raibert=False, arc=False)
    ms = md.modifier_state()
    trj = trajectory_params(GAIT, "spline")
    md.clock(mod, ms, 0.0, 1)
    tau, s, _ = md.clock(mod, ms, 0.2, 0)  # lift-off: tau = 0
    q, qd, _ = sample(trj, 0.0)
    md.anchor(mod, ms, s, q, qd, q, qd)
    for ds in (0.0, 0.05, 0.2, 0.4):
        qo, qdo, qddo = sample(trj, ds)
        q_des, qd_des, qdd_des = md.blend(mod, ms, 0, ds, qo, qdo, qddo)
        np.testing.assert_allclose(q_des, qo, atol=1e-14)
        np.testing.assert_allclose(qd_des, qdo, atol=1e-14)
        np.testing.assert_allclose(qdd_des, qddo, atol=1e-14)


def test_modifier_restarts_at_each_transition_and_continues_into_the_next_phase():
    tf, ts = GAIT.durations["flight"], GAIT.durations["stance"]
    mod, _ = md.modifier_params(GAIT, restart=True, soft=True, raibert=False, arc=False,
                                t_start=0.1)
    ms = md.modifier_state()
    assert md.clock(mod, ms, 0.0, 0)[0] == pytest.approx(0.1)  # starts at t_start
    assert md.clock(mod, ms, 0.3, 0)[0] == pytest.approx(0.4)
    # a flight longer than nominal runs on into the stance samples (tau > T_f)
    tau, s, new = md.clock(mod, ms, tf + 0.2, 0)
    assert tau == pytest.approx(tf + 0.3) and not new
    # the touch-down restarts the stance at its nominal start, early or late
    tau, s, new = md.clock(mod, ms, 1.0, 1)
    assert new and tau == pytest.approx(tf) and s == 0.0
    assert md.clock(mod, ms, 1.25, 1)[0] == pytest.approx(tf + 0.25)
    # a stance longer than nominal continues into the next flight's samples
    assert md.clock(mod, ms, 1.0 + ts + 0.1, 1)[0] == pytest.approx(tf + ts + 0.1)
    tau, s, new = md.clock(mod, ms, 2.0, 0)  # lift-off: restart at 0
    assert new and tau == 0.0
    # without the modifier (scenarios 2, 3) the clock runs on regardless of the phase
    mod2, _ = md.modifier_params(GAIT, restart=False, soft=False, raibert=False, arc=False,
                                 t_start=0.1)
    ms2 = md.modifier_state()
    for t, ph in ((0.0, 0), (0.5, 1), (1.7, 0)):
        assert md.clock(mod2, ms2, t, ph)[0] == pytest.approx(0.1 + t)


def test_arc_makes_the_freed_foot_rise():
    tau2 = GAIT.durations["flight"] / 3
    l_lo = float(GAIT.phases["stance"].q[-1, 4])
    for kappa in (0.5, 1.0, 3.0):
        tau1 = md.arc_tau1(tau2, l_lo, kappa)
        assert tau1 < tau2
        # foot height y - l_des of an exactly tracked leg: s^2 ((1/t1^2 - 1/t2^2) l - 1/2)
        s = 1e-3
        a, b = md.weights(s, tau1, tau2)
        y_foot = -0.5 * s**2 - (a + b - 1.0) * l_lo
        assert y_foot / s**2 == pytest.approx(0.5 * kappa, rel=1e-3)
        assert 0.0 < md.arc_dip(tau1, tau2) < 0.5


# -- speed regulator --------------------------------------------------------------------------
def test_fuzzy_inference_against_hand_computed_cases():
    T = np.arange(169, dtype=float).reshape(13, 13)  # T[i, j] = 13 i + j, levels i - 6
    assert rg.infer(T, 0.0, 0.0) == T[6, 6]
    assert rg.infer(T, 2.0, -3.0) == T[8, 3]
    # E = 1.25: levels 1 and 2 with 0.75, 0.25; CE = -0.5: levels -1 and 0 with 0.5, 0.5
    want = (0.75 * (0.5 * T[7, 5] + 0.5 * T[7, 6]) + 0.25 * (0.5 * T[8, 5] + 0.5 * T[8, 6]))
    assert rg.infer(T, 1.25, -0.5) == pytest.approx(want, abs=1e-12)
    assert rg.infer(T, 9.0, -7.5) == T[12, 0]  # clipped to the outermost levels
    P = rg.performance_table()
    assert P[6, 6] == 0 and np.all(P == -P[::-1, ::-1])  # odd: no bias
    assert P[12, 6] > 0 and P[0, 6] < 0  # too slow and not improving: more u


def test_rule_table_changes_only_by_the_performance_tables_rule():
    v_des = 0.1
    reg = rg.regulator_params(v_des, e_scale=0.01, ce_scale=0.01, du_scale=0.001, delay=1)
    rs = rg.regulator_state()
    rg.tick(reg, rs, v_des - 0.0225)  # E = 2.25, CE = 0: the rule cells (8, 6), (9, 6)
    R0 = rg.rules(rs)
    assert np.all(R0 == 0.0)  # a delay of one stride: nothing to reward yet
    rg.tick(reg, rs, v_des - 0.0305)  # now E = 3.05, CE = 0.8
    P = rg.performance_table()
    p = rg.infer(P, 3.05, 0.8)
    assert p != 0.0
    dR = rg.rules(rs) - R0
    want = np.zeros((13, 13))  # the cells that fired one stride ago, by their strength
    want[8, 6], want[9, 6] = 0.75 * p, 0.25 * p
    np.testing.assert_allclose(dR, want, atol=1e-14)
    # inside the performance table's dead zone nothing is learned
    rs2 = rg.regulator_state()
    for v in (v_des - 0.005, v_des - 0.004, v_des - 0.004):
        rg.tick(reg, rs2, v)
    assert np.all(rg.rules(rs2) == 0.0) and rs2[rg.RS_U] == 0.0
    # u integrates the output: from the corrected table it moves by du_scale * R(E, CE)
    u_before = rs[rg.RS_U]
    u = rg.tick(reg, rs, v_des - 0.0305)
    assert u - u_before == pytest.approx(
        reg[rg.R_DUSC] * rg.infer(rg.rules(rs), 3.05, 0.0), abs=1e-15)


def _pinned_accel_map(q, qd):
    """theta''(tau) = A tau + b of the pinned robot, by the independent forward dynamics
    (`Monopod.forward_dynamics`, linear in tau): columns from unit torques."""
    base, _ = M.forward_dynamics(q, qd, np.zeros(2), stance=True)
    A = np.stack([M.forward_dynamics(q, qd, e, stance=True)[0][2:] - base[2:]
                  for e in np.eye(2)], axis=1)
    return A, base[2:]


def test_weighted_stance_fit_meets_a_consistent_demand_and_minimizes_the_weighted_error():
    from monopod.control.feedforward import weighted_stance_fit

    rng = np.random.default_rng(11)
    for _ in range(10):
        q, qd = _stance_state(rng)
        A, b = _pinned_accel_map(q, qd)
        w = rng.uniform(0.05, 20.0, 3)
        # a demand the state admits is met exactly, contact force included
        tau0 = rng.standard_normal(2)
        qdd0, lam0 = M.forward_dynamics(q, qd, tau0, stance=True)
        tau, lam = weighted_stance_fit(P, q, qd, qdd0[2:], w)
        np.testing.assert_allclose(tau, tau0, atol=1e-10)
        np.testing.assert_allclose(lam, lam0, atol=1e-10)
        # an inconsistent one: the weighted least-squares solution of A tau = want - b
        want = qdd0[2:] + rng.standard_normal(3)
        tau, lam = weighted_stance_fit(P, q, qd, want, w)
        sw = np.sqrt(w)
        ref = np.linalg.lstsq(sw[:, None] * A, sw * (want - b), rcond=None)[0]
        np.testing.assert_allclose(tau, ref, atol=1e-9)
        _, lam_fd = M.forward_dynamics(q, qd, tau, stance=True)
        np.testing.assert_allclose(lam, lam_fd, atol=1e-9)


def test_eq8_meets_a_pitch_demand_with_the_leg_angle_and_pitches_the_body_the_other_way():
    # which directions eq. 8 tracks, measured at the tracked gait's mid-stance: a pure pitch
    # demand (phi'' = +1) comes out as an absolute leg-angle acceleration, the body pitching
    # down (measured -3.26 at 14.5 cm/s); the acceleration-space fit pitches it up
    from monopod.control.feedforward import weighted_stance_fit

    g = load_library_gait(14.5, family="clear4cm")
    p = g.robot_params
    m = Monopod(p)
    q, qd = g.state(g.durations["flight"] + 0.5 * g.durations["stance"])
    base = pinned_acceleration(q, qd, np.zeros(3))
    tau_b, _ = inverse_dynamics(p, q, qd, base, stance=True)
    want = pinned_acceleration(q, qd, np.array([1.0, 0.0, 0.0]))
    tau_p, _ = inverse_dynamics(p, q, qd, want, stance=True)
    got = m.forward_dynamics(q, qd, tau_p, stance=True)[0] - m.forward_dynamics(
        q, qd, tau_b, stance=True)[0]
    assert got[2] < -1.0 and got[2] + got[3] > 0.2  # body down, leg angle up
    th0 = m.forward_dynamics(q, qd, weighted_stance_fit(p, q, qd, np.zeros(3),
                                                          np.ones(3))[0], stance=True)[0][2:]
    th1 = m.forward_dynamics(q, qd, weighted_stance_fit(p, q, qd, np.array([1.0, 0.0, 0.0]),
                                                          np.ones(3))[0], stance=True)[0][2:]
    assert th1[0] - th0[0] > 0.2
