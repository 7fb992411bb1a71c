"""Energy accounts and logged channels against quantities computed independently: a vertical
flight with a closed-form solution, the log's own samples, and the model's M, h, Jc.

Closed form (vertical flight, phi = alpha = 0, x' = 0, at motor level): body + thigh (mass
m_a = m1 + m2) and shank (m3) fall together while the leg actuator acts between them, so the
leg length obeys mu l'' = tau_l with the reduced mass mu = m_a m3 / m0 and
tau_l = k_l (1 + u_l - l) + b_l (u_l' - l'). With the motor ramp u_l = U + v t (v held),
s = l - 1 - u_l is a free damped oscillator mu s'' + b_l s' + k_l s = 0, tau_l = mu s'', and
the motor power P_l = v mu s'' changes sign every half period: W+ = v mu * (sum of the
increases of s') plus the spring energy of every upward motor jump.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from monopod import Monopod, RobotParams, State, simulate, terrain
from monopod.control import raibert_hopper
from monopod.simulator import PythonController, core

# unequal damping ratios: a leg damper computed from the hip's ratio shows in the decay rate
P = RobotParams.reference().replace(damping_ratio_hip=0.05, damping_ratio_leg=0.3)


class Oscillator:
    """s(t) = exp(-sig (t - t0)) (A cos w(t - t0) + B sin w(t - t0)) with s(t0), s'(t0) given."""

    def __init__(self, mu, k, b, t0, s0, sd0):
        self.sig = b / (2 * mu)
        self.w = math.sqrt(k / mu - self.sig**2)
        self.t0 = t0
        self.A = s0
        self.B = (sd0 + self.sig * s0) / self.w

    def _c(self, a, b, n):
        """Coefficients (cos, sin) of the n-th derivative."""
        for _ in range(n):
            a, b = -self.sig * a + self.w * b, -self.sig * b - self.w * a
        return a, b

    def __call__(self, t, n=0):
        a, b = self._c(self.A, self.B, n)
        x = np.asarray(t, float) - self.t0
        return np.exp(-self.sig * x) * (a * np.cos(self.w * x) + b * np.sin(self.w * x))

    def positive_rise(self, ta, tb, n=1):
        """Sum of the increases of the n-th derivative over [ta, tb] (its rate changes sign
        where the (n+1)-th derivative vanishes: equally spaced zeros, in closed form)."""
        a, b = self._c(self.A, self.B, n + 1)
        theta = math.atan2(-a, b) % math.pi  # a cos + b sin = 0 at w x = theta + j pi
        pts = [ta]
        j = math.ceil(((ta - self.t0) * self.w - theta) / math.pi)
        while (tz := self.t0 + (theta + j * math.pi) / self.w) < tb:
            if tz > ta:
                pts.append(tz)
            j += 1
        pts.append(tb)
        rise = 0.0
        for lo, hi in zip(pts, pts[1:], strict=False):
            d = float(self(hi, n) - self(lo, n))
            rise += max(d, 0.0)
        return rise


def _vertical_flight(U=0.05, v=0.2, k_drop=3, duration=1.2, y0=5.0):
    """Motor level: u_l jumps to U at t = 0, back by U at tick k_drop (spring still loaded:
    a negative jump), ramps at v throughout. Returns the run and the closed form."""
    dt = 1.0 / 1000.0 / P.units.time_s

    def law(t, q, qd, u, phase):
        k = round(t / dt)
        return np.array([0.0, (U if k < k_drop else 0.0) + v * t, 0.0, v])

    r = simulate(P, terrain.Flat(), PythonController(law, "motor"), duration=duration,
                 initial_state=State(q=(0.0, y0, 0.0, 0.0, 1.0)), rtol=1e-11, atol=1e-12)
    assert not r.failed and r.event_times("touchdown").size == 0
    m_a, m3 = P.m1 + P.m2, P.m3
    mu = m_a * m3 / (m_a + m3)
    k, b = P.k_l, 2 * P.damping_ratio_leg * math.sqrt(P.k_l * P.m3)  # docs/model.md's formula
    t1 = k_drop * dt
    s1 = Oscillator(mu, k, b, 0.0, -U, -v)  # l(0) = 1, l'(0) = 0: s = -U, s' = -v
    s2 = Oscillator(mu, k, b, t1, float(s1(t1)) + U, float(s1(t1, 1)))
    jump_up = 0.5 * k * U**2
    d_old = -float(s1(t1))  # spring deflection 1 + u_l - l just before the drop
    jump_down = 0.5 * k * ((d_old - U) ** 2 - d_old**2)
    cf = dict(mu=mu, k=k, b=b, t1=t1, s1=s1, s2=s2, U=U, v=v, dt=dt, T=r.end_time,
              jump_up=jump_up, jump_down=jump_down, m_a=m_a)
    return r, cf


@pytest.fixture(scope="module")
def flight():
    return _vertical_flight()


def _s(cf, t, n=0):
    t = np.asarray(t, float)
    return np.where(t < cf["t1"] - 1e-12, cf["s1"](t, n), cf["s2"](t, n))


def test_damping_coefficients_follow_each_joints_own_ratio():
    j_leg = P.j2 + P.j3 + P.m2 * P.l2**2 + P.m3 * (P.l0 - P.l3) ** 2
    arr = P.array()
    assert arr[core.P_BA] == pytest.approx(2 * 0.05 * math.sqrt(P.k_alpha * j_leg), rel=1e-15)
    assert arr[core.P_BL] == pytest.approx(2 * 0.3 * math.sqrt(P.k_l * P.m3), rel=1e-15)
    # and the SEA torque uses each: tau = k (q0 + u - q) + b (u' - q') per joint
    m = Monopod(P)
    q, qd = np.array([0, 1.2, 0.1, 0.2, 0.9]), np.array([0, 0, 0.3, -0.4, 0.5])
    u, ud = np.array([0.05, -0.02]), np.array([0.7, -0.6])
    want = [P.k_alpha * (0.05 - 0.2) + arr[core.P_BA] * (0.7 + 0.4),
            P.k_l * (1 - 0.02 - 0.9) + arr[core.P_BL] * (-0.6 - 0.5)]
    np.testing.assert_allclose(m.sea_torque(q, qd, u, ud), want, rtol=1e-14)


def test_vertical_flight_follows_the_closed_form(flight):
    r, cf = flight
    t = r.t
    s = _s(cf, t)
    ul = np.where(np.arange(t.size) < round(cf["t1"] / cf["dt"]), cf["U"], 0.0) + cf["v"] * t
    # q: leg length, no rotation, no drift in x (integrator at rtol 1e-11: 1e-9 is 100x margin)
    np.testing.assert_allclose(r.q[:, 4], 1.0 + ul + s, atol=1e-9)
    np.testing.assert_allclose(r.q[:, [0, 2, 3]], 0.0, atol=1e-12)
    # u and u' are the motor command at motor level, exactly
    np.testing.assert_allclose(r.u[:, 1], ul, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(r.ud[:, 1], cf["v"])
    np.testing.assert_array_equal(r.u[:, 0], 0.0)
    # tau_l = mu s'' = -k s - b s'; the hip stays unloaded; no contact force in flight
    np.testing.assert_allclose(r.tau[:, 1], cf["mu"] * _s(cf, t, 2), atol=1e-10)
    np.testing.assert_allclose(r.tau[:, 0], 0.0, atol=1e-12)
    assert np.all(r.lam == 0.0) and np.all(r.phase == 0)
    np.testing.assert_allclose(r.motor_power[:, 1], r.tau[:, 1] * cf["v"], rtol=1e-15)


def test_logged_energies_follow_the_closed_form_each_on_its_own(flight):
    r, cf = flight
    t = r.t
    M, mu = P.total_mass, cf["mu"]
    l = r.q[:, 4]
    # centre of mass falls from rest: v_com = -t; kinetic = com part + relative part
    ke = 0.5 * M * t**2 + 0.5 * mu * (cf["v"] + _s(cf, t, 1)) ** 2
    np.testing.assert_allclose(r.kinetic, ke, atol=1e-9)
    y_com0 = 5.0 - (P.m2 * P.l2 + P.m3 * (1.0 - P.l3)) / M
    np.testing.assert_allclose(r.potential, M * (y_com0 - 0.5 * t**2), atol=1e-9)
    # the hip height follows from the com and the leg length
    np.testing.assert_allclose(r.q[:, 1], y_com0 - 0.5 * t**2 + (P.m2 * P.l2 + P.m3 * (l - P.l3))
                               / M, atol=1e-9)
    np.testing.assert_allclose(r.spring[:, 1], 0.5 * cf["k"] * _s(cf, t) ** 2, atol=1e-10)
    np.testing.assert_allclose(r.spring[:, 0], 0.0, atol=1e-15)


def test_positive_work_follows_the_closed_form_with_sign_changing_power(flight):
    r, cf = flight
    mu, v, t1, T = cf["mu"], cf["v"], cf["t1"], cf["T"]
    assert cf["jump_down"] < -0.1 * cf["jump_up"]  # the second jump releases spring energy
    rise = cf["s1"].positive_rise(0.0, t1) + cf["s2"].positive_rise(t1, T)
    wpos = cf["jump_up"] + v * mu * rise
    wnet = (cf["jump_up"] + cf["jump_down"]
            + v * mu * (float(cf["s1"](t1, 1) - cf["s1"](0.0, 1))
                        + float(cf["s2"](T, 1) - cf["s2"](t1, 1))))
    fall = v * mu * rise - (wnet - cf["jump_up"] - cf["jump_down"])  # int max(0, -P) dt
    # the power is negative for part of the time: |P| would add `fall`, 5000x the tolerance
    assert fall > 0.01 * wpos
    z = r.final_state
    # max(0, P) has kinks the integrator does not step to: ~1e-6 relative (core docstring)
    assert z[core.W_POS_L] == pytest.approx(wpos, rel=2e-6)
    assert z[core.W_NET_L] == pytest.approx(wnet, rel=1e-9)
    assert z[core.W_POS_A] == pytest.approx(0.0, abs=1e-14)
    damp, _ = quad(lambda x: cf["b"] * float(_s(cf, x, 1)) ** 2, 0.0, t1, limit=200)
    damp2, _ = quad(lambda x: cf["b"] * float(_s(cf, x, 1)) ** 2, t1, T, limit=200)
    assert z[core.D_DAMP] == pytest.approx(damp + damp2, rel=1e-9)
    # the logged cumulative W+ is the account at each tick start (after the tick's jump)
    k1 = round(t1 / cf["dt"])
    for k in (0, k1 - 1, k1, len(r.t) // 2, len(r.t) - 1):
        tk = r.t[k]
        ta = min(tk, t1)
        want = cf["jump_up"] + v * mu * (cf["s1"].positive_rise(0.0, ta)
                                         + (cf["s2"].positive_rise(t1, tk) if tk > t1 else 0))
        assert r.positive_work[k, 1] == pytest.approx(want, rel=2e-6, abs=1e-12)


def test_positive_work_per_tick_matches_the_log_at_force_level():
    """Force level: tau is the held command over a tick, so int P dt = tau (u(t_k+1) - u(t_k))
    exactly; where u' keeps its sign over the tick, W+ grows by max(0, that)."""
    p = RobotParams.reference()
    r = simulate(p, terrain.Flat(), raibert_hopper(0.08), duration_s=2.0,
                 initial_state=State.apex(1.2, 0.05), rtol=1e-11, atol=1e-12)
    assert not r.failed
    arr = p.array()
    k_, b_, rest = arr[[core.P_KA, core.P_KL]], arr[[core.P_BA, core.P_BL]], [p.alpha0, p.l0]
    tau, u, q, qd = r.tau[:-1], r.u, r.q, r.qd
    du = u[1:] - u[:-1]
    dW = r.positive_work[1:] - r.positive_work[:-1]
    # motor velocity at the end of each tick under that tick's command (before the next one)
    ud_end = qd[1:, 3:5] + (tau - k_ * (rest + u[1:] - q[1:, 3:5])) / b_
    ud_start = r.ud[:-1]
    ev_ticks = np.unique(np.floor(r.ev_t / r.meta["dt"]).astype(int))
    clean = np.ones(len(du), bool)
    clean[ev_ticks[ev_ticks < len(du)]] = False  # an impact makes u' jump inside the tick
    n_checked = n_negative = 0
    for j in range(2):
        same = clean & (np.sign(ud_start[:, j]) == np.sign(ud_end[:, j]))
        want = np.maximum(tau[:, j] * du[:, j], 0.0)
        np.testing.assert_allclose(dW[same, j], want[same], rtol=1e-7, atol=1e-11)
        n_checked += same.sum()
        n_negative += np.sum(same & (tau[:, j] * du[:, j] < -1e-6))
    assert n_checked > 0.8 * 2 * len(du) and n_negative > 50  # negative power is common


def test_stance_contact_force_on_a_slope_matches_the_model():
    """lambda from M, h, Jc, Jc'q' at each logged stance state (stuck foot), in the slope's
    frame."""
    deg = 10.0
    ter = terrain.Slope(deg)
    p = RobotParams.reference()
    m = Monopod(p)
    r = simulate(p, ter, raibert_hopper(0.05), duration_s=1.5,
                 initial_state=State.apex(1.2, 0.05, terrain=ter))
    assert not r.failed
    th = math.radians(deg)
    t_hat, n_hat = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
    S = np.zeros((5, 2))
    S[3, 0] = S[4, 1] = 1.0
    stance = np.flatnonzero(r.contact == core.STICK)
    assert stance.size > 100
    worst = 0.0
    signs = set()
    for k in stance:
        q, qd, tau = r.q[k], r.qd[k], r.tau[k]
        M, h = m.mass_matrix(q), m.bias(q, qd)
        J, jd = m.contact_jacobian(q), m.contact_jacobian_dot_qd(q, qd)
        Mi = np.linalg.inv(M)
        lam = -np.linalg.solve(J @ Mi @ J.T, J @ Mi @ (S @ tau - h) + jd)
        want = np.array([lam @ t_hat, lam @ n_hat])
        worst = max(worst, float(np.abs(r.lam[k] - want).max()))
        signs.add(np.sign(r.lam[k, 0]))
    assert worst < 1e-9
    assert signs >= {-1.0, 1.0}  # braking and pushing: both signs of lambda_t are checked


def test_logged_channels_match_the_model_at_force_level():
    p = RobotParams.reference()
    m = Monopod(p)
    r = simulate(p, terrain.Rough(sigma=0.02, seed=5), raibert_hopper(0.08), duration_s=1.5,
                 initial_state=State.apex(1.2, 0.05))
    assert (r.phase == 1).sum() > 50 and (r.phase == 0).sum() > 50
    for k in range(0, len(r.t), 7):
        q, qd, u, ud = r.q[k], r.qd[k], r.u[k], r.ud[k]
        assert r.kinetic[k] == pytest.approx(m.kinetic_energy(q, qd), rel=1e-13)
        assert r.potential[k] == pytest.approx(m.potential_energy(q), rel=1e-13)
        np.testing.assert_allclose(r.spring[k], m.spring_energy(q, u), rtol=1e-13, atol=1e-16)
        # u' is what the ideal force loop needs to deliver the commanded torque
        np.testing.assert_allclose(m.sea_torque(q, qd, u, ud), r.tau[k], rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(r.motor_power[k], r.tau[k] * ud, rtol=1e-15)


def test_joint_work_is_motor_work_less_springs_and_dampers(flight):
    """tau (u' - q') = d/dt (spring energy) + damper power, per joint: the joint-work account
    equals net motor work minus the springs' gain minus damping (jumps included), at every
    event of a force-level run, and in closed form for the vertical flight."""
    p = RobotParams.reference()
    m = Monopod(p)
    s0 = State.apex(1.2, 0.05)
    r = simulate(p, terrain.Flat(), raibert_hopper(0.08), duration_s=1.5, initial_state=s0,
                 rtol=1e-11, atol=1e-12)
    se0 = m.spring_energy(s0.q, s0.u).sum()
    for z in [e["z"] for e in r.events()] + [r.final_state]:
        want = (z[core.W_NET_A] + z[core.W_NET_L] - z[core.D_DAMP]
                - (m.spring_energy(z[:5], z[10:12]).sum() - se0))
        assert z[core.W_JOINT] == pytest.approx(want, abs=1e-9)
    assert abs(r.final_state[core.W_JOINT]) > 1e-3
    # closed form: int tau_l l' dt = int mu s'' (v + s') dt, piece by piece
    rf, cf = flight
    mu, v, t1, T = cf["mu"], cf["v"], cf["t1"], cf["T"]
    wj = sum(mu * (v * (o(b, 1) - o(a, 1)) + 0.5 * (o(b, 1) ** 2 - o(a, 1) ** 2))
             for o, a, b in ((cf["s1"], 0.0, t1), (cf["s2"], t1, T)))
    assert rf.final_state[core.W_JOINT] == pytest.approx(float(wj), rel=1e-9)


def test_result_file_columns_and_strides_recomputed_from_the_raw_file(tmp_path):
    """Read the saved file with numpy alone and the layouts its metadata names: every column
    holds what its name says, and the per-stride work and the summary follow from ev_z."""
    import json

    p = RobotParams.reference()
    m = Monopod(p)
    r = simulate(p, terrain.Flat(), raibert_hopper(0.08), duration_s=2.0,
                 initial_state=State.apex(1.2, 0.05))
    path = r.save(tmp_path / "run.npz")
    with np.load(path, allow_pickle=False) as d:
        log, ev_z, ev_t, ev_kind, ev_info = (d[k] for k in ("log", "ev_z", "ev_t", "ev_kind",
                                                            "ev_info"))
        meta = json.loads(str(d["meta"]))
    col = {n: log[:, i] for i, n in enumerate(meta["columns"])}
    q = np.stack([col[f"q{i}"] for i in range(5)], 1)
    qd = np.stack([col[f"qd{i}"] for i in range(5)], 1)
    u = np.stack([col["u0"], col["u1"]], 1)
    ud = np.stack([col["ud0"], col["ud1"]], 1)
    for k in range(0, len(log), 11):
        assert col["ke"][k] == pytest.approx(m.kinetic_energy(q[k], qd[k]), rel=1e-13)
        assert col["pe"][k] == pytest.approx(m.potential_energy(q[k]), rel=1e-13)
        np.testing.assert_allclose([col["se0"][k], col["se1"][k]], m.spring_energy(q[k], u[k]),
                                   rtol=1e-13, atol=1e-16)
        tau = m.sea_torque(q[k], qd[k], u[k], ud[k])
        np.testing.assert_allclose([col["tau0"][k], col["tau1"][k]], tau, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose([col["P0"][k], col["P1"][k]], tau * ud[k], rtol=1e-10,
                                   atol=1e-12)
    lay = {n: i for i, n in enumerate(meta["state_layout"])}
    td = np.flatnonzero(ev_kind == 1)
    td = td[[not (k + 1 < len(ev_t) and ev_kind[k + 1] == 2 and ev_t[k + 1] == ev_t[k])
             for k in td]]  # a touch-and-go starts no stride
    wpos = ev_z[td][:, lay["Wpos0"]] + ev_z[td][:, lay["Wpos1"]]
    per_stride = np.diff(wpos)
    dist = np.diff(ev_info[td, 0])
    st = r.strides()
    assert per_stride.size >= 3
    np.testing.assert_allclose(st["positive_work"], per_stride, rtol=1e-14)
    np.testing.assert_allclose(st["duration"], np.diff(ev_t[td]), rtol=1e-14)
    # the logged cumulative W+ agrees with the event states between ticks (one tick's work)
    for k in td[1:]:
        i = int(np.searchsorted(col["t"], ev_t[k]))
        lo, hi = col["Wpos0"][i - 1] + col["Wpos1"][i - 1], col["Wpos0"][i] + col["Wpos1"][i]
        assert lo - 1e-12 <= ev_z[k, lay["Wpos0"]] + ev_z[k, lay["Wpos1"]] <= hi + 1e-12
    s = r.summary()
    e_J = p.units.energy_J
    assert s["energy_per_stride_J"] == pytest.approx(per_stride.mean() * e_J, rel=1e-12)
    assert s["cot"] == pytest.approx(per_stride.sum() / np.abs(dist).sum(), rel=1e-12)
    z = r.final_state
    assert s["positive_motor_work_J"] == pytest.approx(
        (z[lay["Wpos0"]] + z[lay["Wpos1"]]) * e_J, rel=1e-12)


def test_saturation_delivers_each_joints_own_clipped_command():
    """saturate=True: the delivered torque is the law's command clipped at that joint's limit
    (7 N m hip, 242 N leg), recomputed by calling the law on the logged states."""
    from monopod.control.raibert import raibert_step

    p = RobotParams.reference()
    ctl = raibert_hopper(kp_pitch=80.0, kd_pitch=8.0, grip=math.inf)
    r = simulate(p, terrain.Flat(), ctl, duration_s=1.5, initial_state=State.apex(1.2, 0.05),
                 saturate=True)
    lim = p.tau_limits
    cmd = np.zeros(4)
    clipped = 0
    # the law ran in stance where its command lifted the foot off at the tick's start (the
    # row is logged after that lift-off, in flight)
    lift_at_tick = set(r.event_times("liftoff"))
    for k in range(len(r.t)):
        seen = 1 if r.t[k] in lift_at_tick else int(r.phase[k])
        raibert_step(r.t[k], r.q[k].copy(), r.qd[k].copy(), r.u[k].copy(), seen, ctl.params,
                     ctl.state.copy(), cmd)
        want = np.clip(cmd[:2], -lim, lim)
        np.testing.assert_allclose(r.tau[k], want, rtol=0, atol=1e-12)
        clipped += bool(np.any(want != cmd[:2]))
    assert clipped > 10  # the hip saturates often at these gains
    assert np.abs(r.tau[:, 1]).max() > 2 * lim[0]  # the leg is held to its own, higher limit


def test_a_stride_needs_an_apex_since_the_last_one_began():
    # touch-downs that start strides: not a touch-and-go (lift-off at the impact instant),
    # not a foot landing again before the body has passed an apex
    from monopod.simulator import core as c
    from monopod.simulator.result import stride_touchdowns

    TD, LO, AP, ST = c.K_TOUCHDOWN, c.K_LIFTOFF, c.K_APEX, c.K_STICK
    kind = np.array([AP, TD, LO, TD, LO, AP, TD, LO, TD, ST, LO, AP, TD])
    t = np.array([0.0, 1.0, 1.05, 1.1, 2.0, 2.5, 3.0, 3.05, 3.1, 3.2, 4.0, 4.5, 5.0])
    # 1 starts the first stride; 3 lands again before an apex; 6 follows the apex at 2.5;
    # 8 lands again before an apex; 12 follows the apex at 4.5
    assert stride_touchdowns(kind, t).tolist() == [1, 6, 12]
    kind2 = np.array([AP, TD, LO, AP, TD, LO, TD, LO, AP, TD])
    t2 = np.array([0.0, 1.0, 1.5, 1.7, 2.0, 2.0, 2.001, 2.5, 2.7, 3.0])
    # 4 is a touch-and-go (the apex before it stays), so 6 starts the stride
    assert stride_touchdowns(kind2, t2).tolist() == [1, 6, 9]
