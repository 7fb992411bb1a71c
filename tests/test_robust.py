"""The robustness knobs (`control.robust`) do what they say, in the loop and alone: zero noise
is bit-identical to no wrapper; a delay of d ticks commands what the undelayed law commanded
d ticks earlier (the law replayed on the logged states); saturation clips the law's command
at the fraction of the real limits; a model-mismatch factor 1 is identical and another
factor changes the model the law evaluates; the noise is a reproducible N(0, std^2) per
coordinate and tick, a pure function of the seed."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from monopod import terrain
from monopod.control.paper import C_ROBOT, replay_decisions
from monopod.control.robust import (
    Knobs,
    _wrapper_step,
    gaussian,
    mismatched_params,
    robust_controller,
    with_model,
)
from monopod.errors import ParameterError
from monopod.params import N_P, RobotParams
from monopod.scenarios import initial_state, run_scenario
from monopod.simulator import CompiledController, simulate

DURATION_S = 2.0  # about 7 strides: flight, stance and both transitions many times


@pytest.fixture(scope="module")
def bare():
    return run_scenario(5, duration_s=DURATION_S)


def _run(bare, ctl):
    g = bare.gait
    return simulate(g.robot_params, terrain.Flat(), ctl, duration_s=DURATION_S,
                    initial_state=initial_state(g, terrain.Flat()))


def _same(a, b) -> bool:
    return (np.array_equal(a.log, b.log) and np.array_equal(a.ev_t, b.ev_t)
            and np.array_equal(a.final_state, b.final_state))


def test_zero_noise_no_delay_is_bit_identical_to_no_wrapper(bare):
    w = robust_controller(bare.controller)
    assert w.step is not bare.controller.step  # the wrapper law runs
    assert _same(_run(bare, w), bare.result)
    # run_scenario with neutral knobs does not wrap at all
    assert not Knobs().wraps and not Knobs().mismatched


def test_delay_commands_what_the_law_commanded_d_ticks_earlier(bare):
    d = 3
    r = _run(bare, robust_controller(bare.controller, delay_ticks=d))
    assert not _same(r, bare.result)  # the delay matters
    cmd = replay_decisions(bare.controller, r)["cmd"]  # the bare law on the logged states
    tau = r.tau
    np.testing.assert_array_equal(tau[d:], cmd[:-d])  # bit for bit
    np.testing.assert_array_equal(tau[:d], np.repeat(cmd[:1], d, axis=0))  # first command held


def test_saturation_clips_the_command_at_the_fraction_of_the_real_limits(bare):
    frac = 0.15
    lim = bare.gait.robot_params.tau_limits * frac
    assert np.max(np.abs(bare.result.tau[:, 0])) > lim[0]  # the bare law exceeds it
    r = _run(bare, robust_controller(bare.controller, saturation=frac,
                                     limits=bare.gait.robot_params.tau_limits))
    cmd = replay_decisions(bare.controller, r)["cmd"]
    np.testing.assert_array_equal(r.tau, np.clip(cmd, -lim, lim))
    assert np.max(np.abs(r.tau), axis=0) == pytest.approx(np.minimum(
        np.max(np.abs(cmd), axis=0), lim))
    assert np.sum(np.abs(cmd) > lim) > 10  # it did clip, tick after tick
    s = r.summary()
    assert s["peak_tau_hip_Nm"] <= 7.0 * frac * (1 + 1e-12)
    assert s["peak_force_leg_N"] <= 242.0 * frac * (1 + 1e-12)
    # a motor-level law (the open-loop replay) has no torque to clip
    with pytest.raises(ParameterError, match="saturation"):
        robust_controller(run_scenario(1, duration_s=0.01).controller, saturation=0.5)


def test_model_mismatch_factor_one_is_identical_and_others_change_the_model(bare):
    p = bare.gait.robot_params
    assert mismatched_params(p, 1.0, 1.0) is p
    same = with_model(bare.controller, mismatched_params(p, 1.0, 1.0))
    assert _same(_run(bare, same), bare.result)
    heavy = with_model(bare.controller, mismatched_params(p, 1.2, 0.9))
    blk = heavy.params[C_ROBOT:C_ROBOT + N_P]
    q = RobotParams.reference()
    assert blk[0] == pytest.approx(1.2 * q.m1) and blk[3] == pytest.approx(0.9 * q.j1)
    # everything but the model is the bare law's
    mask = np.ones(heavy.params.size, bool)
    mask[C_ROBOT:C_ROBOT + N_P] = False
    np.testing.assert_array_equal(heavy.params[mask], bare.controller.params[mask])
    # on the same states the heavier model asks for other torques
    c0 = replay_decisions(bare.controller, bare.result)["cmd"]
    c1 = replay_decisions(heavy, bare.result)["cmd"]
    assert np.max(np.abs(c1 - c0)) > 1e-3
    with pytest.raises(ParameterError, match="mismatch_mass"):
        mismatched_params(p, 1.6)
    with pytest.raises(ParameterError, match="paper's controller"):
        with_model(run_scenario(1, duration_s=0.01).controller, p)


def test_noise_is_reproducible_per_seed_and_acts_on_the_run(bare):
    std = (0.002,) * 5 + (0.02,) * 5
    a = _run(bare, robust_controller(bare.controller, noise_std=std, seed=1))
    b = _run(bare, robust_controller(bare.controller, noise_std=std, seed=1))
    c = _run(bare, robust_controller(bare.controller, noise_std=std, seed=2))
    assert _same(a, b) and not _same(a, c) and not _same(a, bare.result)


@njit
def _echo(t, q, qd, u, phase, prm, st, cmd):
    """A test law that commands what it read: q[i], qd[i] with i = prm[0]."""
    i = int(prm[0])
    cmd[0] = q[i]
    cmd[1] = qd[i]
    cmd[2] = st[0]
    st[0] += 1.0


def test_the_noise_the_law_reads_is_std_times_a_standard_normal():
    std = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0])
    seed, n = 7, 400
    q = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    qd = -q
    u = np.zeros(2)
    for i in range(5):
        inner = CompiledController(_echo, np.array([float(i)]), np.zeros(1))
        w = robust_controller(inner, noise_std=std, seed=seed, delay_ticks=2)
        step = _wrapper_step(_echo)
        st = w.state.copy()
        cmd = np.zeros(4)
        out = np.zeros((n, 3))
        for k in range(n):
            step(k * 1e-3, q, qd, u, 0, w.params, st, cmd)
            out[k] = cmd[:3]
        # delay 2: tick k outputs what the law read at tick k - 2 (the first, before)
        ks = np.arange(n)
        src = np.maximum(ks - 2, 0)
        src[:2] = 0
        e_q = np.array([std[i] * gaussian(seed, k, i) for k in src])
        e_qd = np.array([std[5 + i] * gaussian(seed, k, 5 + i) for k in src])
        np.testing.assert_allclose(out[:, 0], q[i] + e_q, rtol=0, atol=1e-15)
        np.testing.assert_allclose(out[:, 1], qd[i] + e_qd, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(out[:, 2], src.astype(float))  # the inner tick count
    z = np.array([gaussian(3, k, i) for k in range(20000) for i in range(2)]).reshape(-1, 2)
    assert abs(z.mean()) < 0.03 and abs(z.std() - 1.0) < 0.03
    assert abs(np.corrcoef(z[:, 0], z[:, 1])[0, 1]) < 0.03  # coordinates independent
    assert abs(np.corrcoef(z[1:, 0], z[:-1, 0])[0, 1]) < 0.03  # white in time
    assert gaussian(3, 5, 1) != gaussian(4, 5, 1)


def test_knob_values_are_checked():
    with pytest.raises(ParameterError, match="delay_ticks"):
        Knobs(delay_ticks=-1)
    with pytest.raises(ParameterError, match="noise_std"):
        Knobs(noise_std=(-0.1,) * 10)
    with pytest.raises(ParameterError, match="saturation"):
        Knobs(saturation=0.0)
    with pytest.raises(ParameterError, match="mismatch_inertia"):
        Knobs(mismatch_inertia=0.4)
