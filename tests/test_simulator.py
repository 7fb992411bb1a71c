"""Hybrid simulator: conservation laws, constraint residuals, event location, determinism."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from monopod import RobotParams, terrain
from monopod.control import raibert_hopper
from monopod.errors import ParameterError
from monopod.model import Monopod
from monopod.simulator import (
    PythonController,
    SimulationResult,
    State,
    core,
    energy_account,
    simulate,
)

UNDAMPED = RobotParams.reference().replace(damping_ratio_hip=0.0, damping_ratio_leg=0.0)




def test_passive_undamped_hopping_conserves_energy_over_ten_strides():
    m = Monopod(UNDAMPED)
    s0 = State(q=(0.0, 1.35, 0.0, 0.0, 1.0))
    r = simulate(
        UNDAMPED, terrain.Flat(), None, duration=40.0, initial_state=s0, rtol=1e-11, atol=1e-12
    )
    assert not r.failed, r.failure_reason
    assert r.strides()["duration"].size >= 10
    e0 = energy_account(m, s0.vector())
    states = [e["z"] for e in r.events()] + [r.final_state]
    err = max(abs(energy_account(m, z) - e0) for z in states) / e0
    assert err < 1e-8
    # the impacts really dissipate: the account is not trivially satisfied
    assert r.final_state[core.E_IMPACT] > 0.05 * e0
    # logged channels agree with the model
    k = len(r.t) // 2
    assert r.energy[k] == pytest.approx(
        m.energy(r.q[k], r.qd[k]) + m.spring_energy(r.q[k], r.u[k]).sum(), rel=1e-12
    )


def test_energy_balance_with_actuation_damping_and_impacts():
    p = RobotParams.reference()
    m = Monopod(p)
    s0 = State.apex(1.2, 0.05)
    r = simulate(
        p,
        terrain.Flat(),
        raibert_hopper(),
        duration_s=4.0,
        initial_state=s0,
        rtol=1e-11,
        atol=1e-12,
    )
    assert not r.failed
    e0 = energy_account(m, s0.vector())
    for z in [e["z"] for e in r.events()] + [r.final_state]:
        assert energy_account(m, z) == pytest.approx(e0, abs=1e-8)
    z = r.final_state
    assert z[core.D_DAMP] > 0 and z[core.W_POS_A] + z[core.W_POS_L] > 0
    # positive work bounds net work from above, per joint
    assert z[core.W_POS_A] >= z[core.W_NET_A] and z[core.W_POS_L] >= z[core.W_NET_L]


def test_flight_momentum_ballistic_and_angular_momentum_constant():
    p = RobotParams.reference()
    m = Monopod(p)
    rng = np.random.default_rng(7)
    s0 = State(q=(0.0, 6.0, 0.3, -0.2, 0.9), qd=tuple(rng.normal(0, 0.5, 5)))
    r = simulate(p, terrain.Flat(), raibert_hopper(), duration=1.5, initial_state=s0)
    assert r.event_times("touchdown").size == 0
    P = np.array([m.linear_momentum(q, qd) for q, qd in zip(r.q, r.qd, strict=True)])
    L = np.array([m.angular_momentum(q, qd) for q, qd in zip(r.q, r.qd, strict=True)])
    t = r.t - r.t[0]
    np.testing.assert_allclose(P[:, 0], P[0, 0], atol=1e-9)
    np.testing.assert_allclose(P[:, 1], P[0, 1] - p.total_mass * t, atol=1e-9)
    np.testing.assert_allclose(L, L[0], atol=1e-9)
    # the hip torques really moved the joints (the test is not of a rigid body)
    assert np.ptp(r.q[:, 3]) > 0.05


def test_stance_constraint_drift_below_1e_9():
    p = RobotParams.reference()
    m = Monopod(p)
    r = simulate(
        p, terrain.Flat(), raibert_hopper(), duration_s=5.0, initial_state=State.apex(1.2, 0.05)
    )
    assert not r.failed
    td = r.events("touchdown")
    assert len(td) >= 5
    ph = r.phase
    worst_p = worst_v = 0.0
    for e in td:
        pc = e["info"][:2]
        k0 = int(np.searchsorted(r.t, e["t"], side="right"))
        for k in range(k0, len(r.t)):
            if ph[k] != 1:
                break
            worst_p = max(worst_p, np.abs(m.foot(r.q[k]) - pc).max())
            worst_v = max(worst_v, np.abs(m.contact_jacobian(r.q[k]) @ r.qd[k]).max())
    assert worst_p < 1e-9 and worst_v < 1e-9


def _drop(ter, x, height=0.4, **kw):
    """Vertical drop: the foot falls straight down at x (everything ballistic until contact)."""
    z_ground = ter.height(x)
    s0 = State(q=(x, z_ground + 1.0 + height, 0.0, 0.0, 1.0))
    return simulate(UNDAMPED, ter, None, duration=1.0, initial_state=s0, **kw), z_ground


ROUGH = terrain.Rough(sigma=0.1, seed=11, length=20.0)


def _segment_kinds():
    xs, zs = ROUGH.xs, ROUGH.zs
    d = np.diff(zs)
    i_up = int(np.flatnonzero(d > 0.05)[3])
    i_down = int(np.flatnonzero(d < -0.05)[3])
    i_vertex = int(np.flatnonzero((d[:-1] > 0.05) & (d[1:] < -0.05))[2]) + 1  # a peak
    return {
        "rising": 0.5 * (xs[i_up] + xs[i_up + 1]),
        "falling": 0.37 * xs[i_down] + 0.63 * xs[i_down + 1],
        "vertex": float(xs[i_vertex]),
        "start zone": 0.3,
    }


@pytest.mark.parametrize("kind", ["rising", "falling", "vertex", "start zone"])
@pytest.mark.parametrize("mu", [math.inf, 1.0])
def test_touchdown_on_every_segment_type_is_exact(kind, mu):
    x = _segment_kinds()[kind]
    r, zg = _drop(ROUGH, x, friction=mu)
    td = r.events("touchdown")[0]
    # analytic ballistic touch-down time of the foot falling 0.4 l0 from rest
    assert td["t"] == pytest.approx(math.sqrt(2 * 0.4), abs=1e-9)
    pc, nrm = td["info"][:2], td["info"][2:4]
    assert pc[0] == pytest.approx(x, abs=1e-12)
    assert pc[1] == pytest.approx(zg, abs=1e-12)
    # the normal of the segment the foot lands on (at a vertex: the one starting there)
    i = int(np.searchsorted(ROUGH.xs, x, side="right")) - 1
    s_seg = (ROUGH.zs[i + 1] - ROUGH.zs[i]) / (ROUGH.xs[i + 1] - ROUGH.xs[i]) if i >= 0 else 0
    np.testing.assert_allclose(nrm, np.array([-s_seg, 1]) / math.hypot(s_seg, 1), atol=1e-12)
    m = Monopod(UNDAMPED)
    z = td["z"]
    v = m.contact_jacobian(z[:5]) @ z[5:10]
    assert abs(v @ nrm) < 1e-12  # plastic in the normal direction
    t_dir = np.array([nrm[1], -nrm[0]])
    if math.isinf(mu) or abs(s_seg) < 1e-12:
        assert np.abs(v).max() < 1e-12  # stopped: the pin, or a level segment
        assert td["info"][5] == 1  # stick
    else:
        # a vertical drop onto a slope steeper than the cone slides downhill
        assert abs(s_seg) > mu or np.abs(v).max() < 1e-12
        if abs(s_seg) > mu:
            assert td["info"][5] == 2 * np.sign(v @ t_dir) and np.sign(v @ t_dir) == -np.sign(
                s_seg)
    assert td["info"][4] > 0  # kinetic energy lost


def test_grazing_touchdown_is_located_to_1e_9():
    # a foot 1e-4 l0 above the ground arrives at 0.014 sqrt(g l0): a penetration tolerance
    # of 1e-10 would cost 7e-9 in time; the root is taken on the gap itself
    r, _ = _drop(terrain.Flat(), 0.0, height=1e-4)
    assert r.events("touchdown")[0]["t"] == pytest.approx(math.sqrt(2e-4), abs=1e-9)


def test_motor_level_energy_account_closes_with_moving_motors():
    from numba import njit

    from monopod.simulator import CompiledController

    @njit
    def wave(t, q, qd, u, phase, prm, st, cmd):
        cmd[0] = 0.1 * math.sin(3.0 * t)
        cmd[1] = 0.05 * math.sin(5.0 * t)
        cmd[2] = 0.3 * math.cos(3.0 * t)  # held over the tick: u drifts from the next command
        cmd[3] = 0.25 * math.cos(5.0 * t)

    p = RobotParams.reference()
    m = Monopod(p)
    s0 = State(q=(0.0, 1.25, 0.0, 0.0, 1.0))
    ctl = CompiledController(wave, np.zeros(1), np.zeros(1), "motor", "wave")
    r = simulate(p, terrain.Flat(), ctl, duration=10.0, initial_state=s0, rtol=1e-11, atol=1e-12)
    e0 = energy_account(m, s0.vector())
    assert r.event_times("touchdown").size >= 2
    for z in [e["z"] for e in r.events()] + [r.final_state]:
        assert energy_account(m, z) == pytest.approx(e0, abs=1e-8)


def test_touchdown_on_slope_uses_the_slope_normal():
    ter = terrain.Slope(15.0)
    r, zg = _drop(ter, 0.7)
    td = r.events("touchdown")[0]
    np.testing.assert_allclose(
        td["info"][2:4], [-math.sin(math.radians(15)), math.cos(math.radians(15))], atol=1e-12
    )


def test_liftoff_happens_at_zero_normal_force():
    m = Monopod(UNDAMPED)
    r = simulate(
        UNDAMPED,
        terrain.Flat(),
        None,
        duration=6.0,
        initial_state=State(q=(0.0, 1.35, 0.0, 0.0, 1.0)),
    )
    td_times = set(r.event_times("touchdown"))
    lo = [e for e in r.events("liftoff") if e["t"] not in td_times]  # not touch-and-go
    assert len(lo) >= 2
    for e in lo:
        z = e["z"]
        tau = m.sea_torque(z[:5], z[5:10], z[10:12], np.zeros(2))
        _, lam = m.forward_dynamics(z[:5], z[5:10], tau, stance=True)
        assert abs(lam[1]) < 1e-9  # flat ground: normal = y
        assert z[core.IQD + 1] > 0  # the body is moving up


def test_fall_is_a_result_with_reason_and_time():
    p = RobotParams.reference()
    r = simulate(
        p,
        terrain.Flat(),
        None,
        duration_s=3.0,
        initial_state=State(q=(0.0, 1.3, 0.0, 0.6, 1.0), qd=(0.5, 0, 0, 0, 0)),
    )
    assert r.failed
    assert r.failure_reason in (
        "main body closer to the terrain than half the rest leg length",
        "|phi| > 90 deg",
        "leg shorter than half its rest length",
        "leg longer than 1.5 times its rest length",
    )
    assert 0 < r.failure_time < 3.0 / p.units.time_s
    assert r.events()[-1]["kind"] == "failure"
    assert r.t[-1] <= r.failure_time


def test_identical_inputs_give_bit_identical_results():
    p = RobotParams.reference()
    a = simulate(
        p,
        terrain.Rough(sigma=0.05, seed=3),
        raibert_hopper(),
        duration_s=3.0,
        initial_state=State.apex(1.2, 0.05),
    )
    b = simulate(
        p,
        terrain.Rough(sigma=0.05, seed=3),
        raibert_hopper(),
        duration_s=3.0,
        initial_state=State.apex(1.2, 0.05),
    )
    c = simulate(
        p,
        terrain.Rough(sigma=0.05, seed=4),
        raibert_hopper(),
        duration_s=3.0,
        initial_state=State.apex(1.2, 0.05),
    )
    assert np.array_equal(a.log, b.log) and np.array_equal(a.ev_z, b.ev_z)
    assert not np.array_equal(a.log, c.log)


def test_python_controller_gives_the_same_run_as_the_compiled_one():
    p = RobotParams.reference()
    from monopod.control.raibert import raibert_step

    ctl = raibert_hopper()

    def law(t, q, qd, u, phase):
        cmd = np.zeros(4)
        raibert_step(t, q, qd, u, phase, ctl.params, ctl.state, cmd)
        return cmd[:2]

    kw = dict(duration_s=1.0, initial_state=State.apex(1.2, 0.05))
    a = simulate(p, terrain.Flat(), ctl, **kw)
    b = simulate(p, terrain.Flat(), PythonController(law, "force"), **kw)
    assert np.array_equal(a.log, b.log)


def test_saturation_clips_commanded_torques():
    p = RobotParams.reference()
    ctl = raibert_hopper(kp_pitch=80.0, kd_pitch=8.0, grip=math.inf)
    r = simulate(
        p, terrain.Flat(), ctl, duration_s=1.5, initial_state=State.apex(1.2, 0.05), saturate=True
    )
    assert np.all(np.abs(r.tau) <= p.tau_limits * (1 + 1e-12))
    free = simulate(p, terrain.Flat(), ctl, duration_s=1.5, initial_state=State.apex(1.2, 0.05))
    assert free.summary()["limit_violations"]["hip"] > 0


def test_result_save_load_roundtrip(tmp_path):
    r = simulate(
        RobotParams.reference(), terrain.Rough(sigma=0.05, seed=2), raibert_hopper(), duration_s=1.0
    )
    path = r.save(tmp_path / "run.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]  # no temp file left
    back = SimulationResult.load(path)
    assert np.array_equal(back.log, r.log) and np.array_equal(back.ev_z, r.ev_z)
    assert back.params == r.params
    np.testing.assert_array_equal(back.terrain.zs, r.terrain.zs)
    assert back.summary() == r.summary()


def test_result_memory_scales_to_under_100MB_for_150s():
    r = simulate(RobotParams.reference(), terrain.Flat(), raibert_hopper(), duration_s=3.0)
    per_tick = r.nbytes / len(r.t)  # log rows plus this run's events
    assert per_tick * 150_000 < 100e6


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(duration=-1.0), "duration"),
        (dict(duration=1.0, control_rate_hz=0.0), "control_rate_hz"),
        (dict(duration=1.0, friction=-0.2), "friction"),
        (dict(duration=1.0, rtol=0.5), "rtol"),
        (dict(duration=1.0, initial_state=State(q=(0, 0.9, 0, 0, 1.0))), "initial_state.q"),
        (dict(duration=1.0, initial_state=State(q=(0, 1.2, 0, 0))), "initial_state.q"),
        (
            dict(duration=1.0, initial_state=State(q=(0, 1.2, 0, 0, 1), phase="air")),
            "initial_state.phase",
        ),
        (dict(duration=1.0, controller="pd"), "controller"),
        (dict(), "duration"),
    ],
)
def test_bad_simulate_inputs_are_rejected_naming_the_field(kwargs, field):
    with pytest.raises(ParameterError) as e:
        simulate(RobotParams.reference(), terrain.Flat(), **kwargs)
    assert e.value.field == field
    assert field in str(e.value)


def test_force_level_needs_damping():
    p = RobotParams.reference().replace(damping_ratio_leg=0.0)
    with pytest.raises(ParameterError, match="damping_ratio"):
        simulate(p, terrain.Flat(), raibert_hopper(), duration=1.0)


def test_a_run_can_start_in_stance_with_the_foot_on_the_ground():
    p = RobotParams.reference()
    ter = terrain.Slope(5.0)
    x = 0.4
    q = (x, ter.height(x) + 0.95 + 1e-8, 0.0, 0.0, 0.95)  # a hair above: pinned on start
    r = simulate(p, ter, raibert_hopper(), duration=0.5, initial_state=State(q=q, phase="stance"))
    assert r.phase[0] == 1
    m = Monopod(p)
    assert np.abs(m.foot(r.q[1]) - [x, ter.height(x)]).max() < 1e-12
    with pytest.raises(ParameterError, match="on the terrain in stance"):
        simulate(p, ter, None, duration=0.5,
                 initial_state=State(q=(x, ter.height(x) + 1.0, 0, 0, 0.95), phase="stance"))


def test_si_channels_and_friction_ratio():
    p = RobotParams.reference()
    r = simulate(p, terrain.Flat(), raibert_hopper(), duration_s=1.0)
    c = r.si()
    assert c["t [s]"][-1] == pytest.approx(0.999, abs=1e-9)
    np.testing.assert_allclose(c["l [cm]"], r.q[:, 4] * 29.0)
    np.testing.assert_allclose(c["lambda_n [N]"], r.lam[:, 1] * 2.423 * 9.81)
    fr = r.friction_ratio  # 0 in flight: plain reductions work (issue 8, item 10)
    assert np.all(fr[r.phase == 0] == 0.0) and np.all(np.isfinite(fr[r.phase == 1]))
    stance = r.phase == 1
    want = np.abs(r.lam[stance, 0]) / r.lam[stance, 1]
    np.testing.assert_array_equal(r.stance_friction_ratio, want)
    assert fr.max() == want.max() and np.isfinite(fr.mean())
    assert r.summary()["max_friction_ratio"] == pytest.approx(want.max())


def _forge(src, dst, **changes):
    with np.load(src, allow_pickle=False) as d:
        arrays = {k: d[k] for k in d.files}
    meta = json.loads(str(arrays["meta"]))
    for k, v in changes.items():
        if k == "meta":
            meta = v(meta)
        else:
            arrays[k] = v
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(dst, **arrays)
    return dst


@pytest.mark.parametrize(
    "change, field",
    [
        (dict(meta=lambda m: [m]), "meta"),
        (dict(meta=lambda m: {k: v for k, v in m.items() if k != "params"}), "meta.params"),
        (dict(meta=lambda m: {**m, "version": 99}), "version"),
        (dict(meta=lambda m: {**m, "failure_code": 42}), "meta.failure_code"),
        (dict(meta=lambda m: {**m, "params": {"m1": "heavy"}}), "m1"),
        (dict(log=np.zeros(5)), "log"),
        (dict(log=np.zeros((4, 27))), "log"),
        (dict(ev_kind=np.array([9, 9, 9])), "ev_kind"),
        (dict(ev_t=np.zeros(1)), "ev_kind"),
        (dict(final_state=np.zeros(3)), "final_state"),
    ],
)
def test_malformed_result_files_are_rejected_naming_the_field(tmp_path, change, field):
    r = simulate(RobotParams.reference(), terrain.Flat(), raibert_hopper(), duration_s=0.5)
    src = r.save(tmp_path / "ok.npz")
    if "ev_kind" in change and change["ev_kind"].size != r.ev_t.size:
        change = dict(ev_kind=np.full(r.ev_t.size, 9))
    bad = _forge(src, tmp_path / "bad.npz", **change)
    with pytest.raises(ParameterError) as e:
        SimulationResult.load(bad)
    assert e.value.field == field
