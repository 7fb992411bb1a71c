"""The Gymnasium environment `monopod/Hopper-v0` (issue 11): the Gymnasium API for each
variant, determinism, the paper's controller through the environment against the direct
simulation tick for tick, falls with their reason, the vector form against single
environments, the reward terms against the simulator's accounts."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import monopod.envs  # noqa: E402,F401 - registers the environment
from monopod.envs import ENV_ID  # noqa: E402
from monopod.envs.policies import paper_policy, raibert_policy  # noqa: E402
from monopod.errors import ParameterError  # noqa: E402
from monopod.scenarios import run_scenario  # noqa: E402
from monopod.simulator import core  # noqa: E402
from monopod.simulator.result import FAILURES, NUMERICAL_FAILURES, energy_account  # noqa: E402
from monopod.terrain_spec import make_terrain  # noqa: E402

VARIANTS = {
    "flat": {},
    "rough": {"sigma_cm": 1.0},
    "slope": {"slope_deg": 5.0},
    "rough-slope-lookahead": {"sigma_cm": 2.32, "slope_deg": -5.0, "seed": 3,
                              "terrain_lookahead": 8, "friction": 2.0},
    "motor": {"action_mode": "motor", "speed_cm_s": 3.2},
    "pinned-foot-fast": {"friction": float("inf"), "frame_skip": 1, "speed_cm_s": 25.0},
}


def make(**kw):
    return gym.make(ENV_ID, **kw)


@pytest.mark.parametrize("name", list(VARIANTS))
def test_check_env_passes_for_each_variant(name):
    from gymnasium.utils.env_checker import check_env

    env = make(disable_env_checker=True, **VARIANTS[name])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning of the checker is a failure here, but
        # the unbounded velocities (as Gymnasium's own MuJoCo Hopper-v5 has them)
        warnings.filterwarnings("ignore", message=".*Box observation space (min|max)imum "
                                "value is (-)?infinity")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_render_draws_the_animation_frame():
    from gymnasium.utils.env_checker import check_env

    env = make(render_mode="rgb_array", disable_env_checker=True, sigma_cm=1.0)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Box observation space (min|max)imum "
                                "value is (-)?infinity")
        check_env(env.unwrapped)
    env.reset(seed=1)
    for _ in range(5):
        env.step(np.zeros(2))
    frame = env.render()
    assert frame.shape == (450, 800, 3) and frame.dtype == np.uint8
    # the hopper is drawn: dark pixels of the body, coloured ones of the leg, not a blank
    assert (frame.min(axis=2) < 60).sum() > 200 and frame.std() > 10
    env.close()


def test_import_monopod_does_not_import_gymnasium():
    code = "import sys, monopod; print('gymnasium' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_without_gymnasium_the_batch_api_works_and_registering_says_what_to_install():
    code = """
import sys
sys.modules["gymnasium"] = None  # as if it were not installed
import numpy as np
import monopod.envs as E
cfg = E.HopperConfig(reset_noise_scale=0.0)
b = E.HopperBatch(2, cfg)
ter = cfg.terrain(None)
for i in range(2):
    b.reset(i, ter, cfg.start_state(ter))
print(b.step(np.zeros((2, 2)))[1].tolist())
try:
    E.register()
except E.MonopodError as e:
    print(e)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    rewards, message = out.stdout.strip().splitlines()
    assert json.loads(rewards)[0] > 0.0 and "pip install 'monopod[envs]'" in message


def _episode(env, seed, n_steps, action_seed):
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for _ in range(n_steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-0.3, 0.3, 2))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), info


def test_identical_seeds_give_identical_episodes_and_other_seeds_other_ground():
    env_a, env_b = make(sigma_cm=2.0), make(sigma_cm=2.0)
    o1, r1, i1 = _episode(env_a, 7, 300, 0)
    o2, r2, i2 = _episode(env_b, 7, 300, 0)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    assert i1["failure"] == i2["failure"]
    ground_7 = env_a.unwrapped.terrain.zs.copy()
    env_a.reset(seed=8)
    assert not np.array_equal(env_a.unwrapped.terrain.zs, ground_7)  # a new ground per seed
    env_b.reset(seed=7)
    assert np.array_equal(env_b.unwrapped.terrain.zs, ground_7)


def _paper_through_env(n_steps, **kw):
    env = make(frame_skip=1, record=True, reset_noise_scale=0.0, **kw)
    policy = paper_policy(env)
    obs, _ = env.reset(seed=0)
    for _ in range(n_steps):
        obs, _, term, trunc, _ = env.step(policy(obs))
        if term or trunc:
            break
    return env.unwrapped


@pytest.mark.parametrize("kw, terrain", [
    ({}, ("flat", {})),
    ({"sigma_cm": 1.0, "seed": 0}, ("rough", {"sigma_cm": 1.0, "seed": 0})),
    ({"slope_deg": -5.0}, ("slope", {"slope_deg": -5.0})),
])
def test_scenario_5_through_the_env_reproduces_the_direct_run_tick_for_tick(kw, terrain):
    # at the simulator's tolerance (rtol 1e-9, atol 1e-10) against `run_scenario` itself
    seconds = 3.0
    env = _paper_through_env(int(seconds * 1000), rtol=1e-9, **kw)
    ter = make_terrain(terrain[0], **terrain[1])
    run = run_scenario(5, terrain=ter, duration_s=seconds, speed_cm_s=14.5, friction=1.0)
    _same_ticks(env.result(), run.result)


def test_scenario_5_through_the_env_at_its_default_tolerance_is_simulate_at_the_same():
    from monopod.envs import HopperConfig
    from monopod.scenarios import build_controller, initial_state, scenario
    from monopod.simulator import simulate

    env = _paper_through_env(3000)
    cfg = env.config
    ter = make_terrain("flat")
    p = cfg.params
    ctl = build_controller(scenario(5), cfg.gait, duration=4.0 / p.units.time_s,
                           desired_speed=14.5 / p.units.factor("speed_cm"))
    res = simulate(p, ter, ctl, duration_s=3.0, initial_state=initial_state(cfg.gait, ter),
                   friction=1.0, rtol=HopperConfig.rtol, atol=HopperConfig.rtol / 10)
    _same_ticks(env.result(), res)


def _same_ticks(mine, ref):
    assert not ref.failed and not mine.failed
    assert mine.q.shape == ref.q.shape == (3000, 5)
    # the same law on the same state every tick: equal to round-off (the action is the
    # command over the limits, scaled back: one rounding per tick)
    assert np.abs(mine.q - ref.q).max() < 1e-9
    assert np.abs(mine.qd - ref.qd).max() < 1e-8
    assert np.abs(mine.tau - ref.tau).max() < 1e-9
    np.testing.assert_allclose(mine.event_times("touchdown"), ref.event_times("touchdown"),
                               atol=1e-9)
    assert mine.summary()["strides"] == ref.summary()["strides"] >= 8


def test_info_carries_the_strides_as_the_result_counts_them():
    env = make(frame_skip=1, record=True, reset_noise_scale=0.0)
    policy = paper_policy(env)
    obs, _ = env.reset(seed=0)
    strides = []
    for _ in range(2000):
        obs, _, term, trunc, info = env.step(policy(obs))
        strides += info["strides"]
    ref = env.unwrapped.result().strides()
    u = env.unwrapped.config.params.units
    assert len(strides) == ref["duration"].size >= 5
    np.testing.assert_allclose([s["duration_s"] for s in strides], ref["duration"] * u.time_s,
                               rtol=1e-12)
    np.testing.assert_allclose([s["positive_work_J"] for s in strides],
                               ref["positive_work"] * u.energy_J, rtol=1e-12)
    np.testing.assert_allclose([s["speed_cm_s"] for s in strides], ref["speed"]
                               * u.factor("speed_cm"), rtol=1e-12)


def test_a_random_policy_ends_by_a_fall_with_the_reason_in_info():
    env = make(sigma_cm=1.0)
    env.action_space.seed(0)
    env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, info = env.step(env.action_space.sample())
        n += 1
        if term or trunc:
            break
    assert term and not trunc, "the random policy survived the time limit"
    assert n < 200  # it falls within 2 s
    code = info["failure_code"]
    assert code != 0 and code not in NUMERICAL_FAILURES
    assert info["failure"] == FAILURES[code] and not info["numerical_failure"]
    assert info["episode"]["fell"] and info["episode"]["failure"] == FAILURES[code]


def test_the_time_limit_truncates_and_the_paper_policy_stays_up_to_it():
    env = make(frame_skip=1, max_episode_s=2.0)
    policy = paper_policy(env)
    obs, _ = env.reset(seed=4)
    n = 0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        n += 1
        if term or trunc:
            break
    assert trunc and not term and n == 2000
    assert info["failure_code"] == 0 and info["episode"]["strides"] >= 5


def test_reward_terms_are_the_simulators_accounts_and_do_not_depend_on_frame_skip():
    # a constant action gives the same trajectory at every frame skip: the healthy and
    # energy terms sum to the same figures, the energy one to -w * the run's positive work
    totals = {}
    for skip in (1, 10):
        env = make(frame_skip=skip, record=True, reset_noise_scale=0.0, max_episode_s=1.0)
        env.reset(seed=0)
        e = h = 0.0
        while True:
            _, _, term, trunc, info = env.step(np.array([0.02, 0.3]))
            e += info["reward_energy"]
            h += info["reward_healthy"]
            if term or trunc:
                break
        res = env.unwrapped.result()
        totals[skip] = (e, h, res.q.copy(), res.summary())
    (e1, h1, q1, s1), (e10, h10, q10, _) = totals[1], totals[10]
    assert np.array_equal(q1, q10)
    cfg = env.unwrapped.config
    assert e1 == pytest.approx(e10, rel=1e-12, abs=1e-15)
    assert e1 == pytest.approx(-cfg.energy_cost_weight * s1["positive_motor_work_J"], rel=1e-12)
    assert s1["positive_motor_work_J"] > 0.0
    assert h1 == pytest.approx(h10, rel=1e-12)
    assert h1 == pytest.approx(cfg.healthy_reward * s1["duration_s"], rel=1e-12)


def test_motor_level_actions_ramp_the_motors_and_the_energy_account_closes():
    env = make(action_mode="motor", record=True, reset_noise_scale=0.0, rtol=1e-9)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    z0 = env.unwrapped.state
    a = np.array([0.1, 0.2])
    for _ in range(60):
        u_before = env.unwrapped.state[10:12]
        _, _, term, trunc, _ = env.step(a)
        u_after = env.unwrapped.state[10:12]
        if term or trunc:
            break
        # the motors reach the commanded positions at the step's end
        np.testing.assert_allclose(u_after, a * env.unwrapped.config.action_scale, atol=1e-9)
        assert np.abs(u_after - u_before).max() > 0.0
        a = np.clip(a + rng.normal(0, 0.05, 2), -1, 1)
    from monopod.model import Monopod

    m = Monopod(env.unwrapped.config.params)
    e0, e1 = energy_account(m, z0), energy_account(m, env.unwrapped.state)
    assert abs(e1 - e0) < 1e-7 * abs(e0)
    res = env.unwrapped.result()
    # no motor jump: the logged motor positions move by at most u' dt per tick
    du = np.abs(np.diff(res.u, axis=0))
    assert du.max() < 0.5 * np.abs(env.unwrapped.config.action_scale).max()


def test_the_vector_env_steps_like_single_envs_and_autoresets():
    n = 3
    kw = {"sigma_cm": 1.5}
    venv = gym.make_vec(ENV_ID, num_envs=n, **kw)
    singles = [make(**kw) for _ in range(n)]
    obs_v, _ = venv.reset(seed=10)
    obs_s = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(obs_v, np.array(obs_s))
    rng = np.random.default_rng(2)
    done = np.zeros(n, dtype=bool)
    ended_once = False
    autoreset_checked = 0
    ended = np.zeros(n, dtype=bool)
    for _ in range(400):
        a = rng.uniform(-0.5, 0.5, (n, 2))
        obs_v, r_v, te_v, tr_v, info = venv.step(a)
        # the robots that ended at the previous step are reset at this one: their first
        # observation (in flight), reward 0
        if ended.any():
            assert np.all(r_v[ended] == 0.0) and not te_v[ended].any()
            assert np.all(obs_v[ended, 11] == 0.0)
            autoreset_checked += 1
        ended = te_v | tr_v
        for i, e in enumerate(singles):
            if done[i]:
                continue
            o, r, te, tr, inf = e.step(a[i])
            assert np.array_equal(obs_v[i], o) and r_v[i] == r and te_v[i] == te
            if te:
                assert info["failure"][i] == inf["failure"] and info["_failure"][i]
            done[i] = te or tr
        if done.all():
            ended_once = True
            break
    assert ended_once and autoreset_checked >= 1


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasiums_own_vector_wrappers_work_too(mode):
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, slope_deg=3.0)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, 12)
    ours = gym.make_vec(ENV_ID, num_envs=2, slope_deg=3.0)
    ref, _ = ours.reset(seed=0)
    assert np.array_equal(obs, ref)  # the same seeding convention: robot i gets seed + i
    for _ in range(5):
        obs, r, te, tr, _ = venv.step(np.full((2, 2), 0.1))
        ref, r_ref, *_ = ours.step(np.full((2, 2), 0.1))
    assert np.array_equal(obs, ref) and np.array_equal(r, r_ref)
    venv.close()


def test_a_recorded_episode_is_a_simulation_result_that_saves_and_loads(tmp_path):
    from monopod.simulator import SimulationResult

    env = make(record=True, sigma_cm=1.0, seed=2, frame_skip=1)
    policy = paper_policy(env)
    obs, _ = env.reset(seed=0)
    for _ in range(700):
        obs, *_ = env.step(policy(obs))
    res = env.unwrapped.result()
    assert res.t.size == 700 and np.allclose(np.diff(res.t), res.meta["dt"])
    assert res.events("touchdown") and not res.failed
    back = SimulationResult.load(res.save(tmp_path / "episode.npz"))
    assert np.array_equal(back.q, res.q) and back.summary()["run"]["terrain"]["seed"] == 2
    assert back.summary()["positive_motor_work_J"] == pytest.approx(
        env.unwrapped.batch.episode_summary(0)["positive_motor_work_J"], rel=1e-12)


def test_raibert_policy_hops_through_the_env():
    env = make(frame_skip=1, reset_noise_scale=0.0, max_episode_s=5.0)
    policy = raibert_policy(env)
    obs, _ = env.reset(seed=0)
    n_strides = 0
    while True:
        obs, _, term, trunc, info = env.step(policy(obs))
        n_strides += len(info["strides"])
        if term or trunc:
            break
    assert n_strides >= 10, info


@pytest.mark.parametrize("kw, field", [
    ({"frame_skip": 0}, "frame_skip"), ({"action_mode": "torque"}, "action_mode"),
    ({"seed": 3}, "seed"), ({"sigma_cm": -1.0}, "sigma_cm"), ({"speed_cm_s": 40.0},
                                                              "speed_cm_s"),
    ({"friction": 0.0}, "friction"), ({"terrain_lookahead": 2.5}, "terrain_lookahead"),
    ({"render_mode": "ansi"}, "render_mode"), ({"max_episode_s": 0.0}, "max_episode_s"),
    ({"frame_skip": 1001}, "frame_skip"),
])
def test_bad_settings_are_one_error_naming_the_field(kw, field):
    from monopod.envs import MonopodHopperEnv

    with pytest.raises(ParameterError) as e:
        MonopodHopperEnv(**kw)
    assert e.value.field == field
    with pytest.raises(ParameterError) as e:
        gym.make_vec(ENV_ID, num_envs=2, **{k: v for k, v in kw.items() if k != "render_mode"}
                     or {"frame_skip": -1})
    assert e.value.field == (field if "render_mode" not in kw else "frame_skip")


def test_the_policies_refuse_motor_level_envs():
    env = make(action_mode="motor")
    with pytest.raises(ParameterError, match="action_mode"):
        paper_policy(env)


def test_the_batch_api_steps_many_robots_in_one_call():
    from monopod.envs import HopperBatch, HopperConfig

    cfg = HopperConfig(sigma_cm=1.0, seed=2, reset_noise_scale=0.0)
    b = HopperBatch(5, cfg)
    ter = cfg.terrain(None)
    for i in range(5):
        b.reset(i, ter, cfg.start_state(ter))
    a = np.tile([0.01, 0.3], (5, 1))
    a[3] = [0.0, 0.5]
    for _ in range(20):
        obs, r, te, tr = b.step(a)
    # identical robots with identical actions stay identical, the other one parts from them
    same = [0, 1, 2, 4]
    assert np.all(obs[same] == obs[0]) and np.all(r[same] == r[0])
    assert not np.array_equal(obs[3], obs[0])
    assert np.all(b.IST[same, core.S_TICK] == b.IST[0, core.S_TICK])
    assert b.IST[:, core.S_TICK].min() > 50


def test_a_rough_slope_per_reset_is_make_terrains_ground_and_step_needs_a_reset():
    env = make(sigma_cm=2.0, slope_deg=-5.0)
    _, info = env.reset(seed=3)
    mine = env.unwrapped.terrain
    ref = make_terrain("rough-slope", sigma_cm=2.0, slope_deg=-5.0, seed=info["terrain_seed"])
    assert np.array_equal(mine.xs, ref.xs) and np.array_equal(mine.zs, ref.zs)
    assert mine.tan_slope == ref.tan_slope and mine.to_dict() == ref.to_dict()
    env.unwrapped.batch.running[0] = False  # as after an end
    with pytest.raises(gym.error.ResetNeeded):
        env.unwrapped.step(np.zeros(2))


def test_a_recorded_episode_longer_than_memory_is_refused_up_front():
    from monopod.envs import MonopodHopperEnv

    with pytest.raises(ParameterError) as e:
        MonopodHopperEnv(record=True, max_episode_s=1e5)  # 23 GB of ticks
    assert e.value.field == "max_episode_s" and "record=True" in str(e.value)
    MonopodHopperEnv(max_episode_s=1e5)  # without the record, nothing grows with the episode


def test_a_step_whose_events_overflow_the_buffer_resumes_where_it_stopped():
    # the buffers grow mid-step (run_chunk stops, the batch grows them, the step resumes):
    # the episode is the one with ample buffers, event for event
    from monopod.envs import HopperBatch, HopperConfig

    cfg = HopperConfig(reset_noise_scale=0.0, frame_skip=50)
    ter = cfg.terrain(None)
    small, big = HopperBatch(1, cfg), HopperBatch(1, cfg)
    small._alloc_events(core.EV_MARGIN + 1)
    for b in (small, big):
        b.reset(0, ter, cfg.start_state(ter))
    n_events = 0
    for _ in range(40):
        a = np.array([[0.0, 0.35]])
        o1, r1, t1, _ = small.step(a)
        o2, r2, t2, _ = big.step(a)
        assert np.array_equal(o1, o2) and r1[0] == r2[0] and t1[0] == t2[0]
        assert small.last_strides[0] == big.last_strides[0]
        n = int(small.IST[0, core.S_NEV])
        assert n == int(big.IST[0, core.S_NEV])
        assert np.array_equal(small.EVT[0, :n], big.EVT[0, :n])
        n_events += n
        if t1[0]:
            break
    assert small.EVT.shape[1] > core.EV_MARGIN + 1 and n_events >= 3  # it did grow


def test_the_observation_is_the_documented_state():
    from monopod.model import Monopod

    env = make(sigma_cm=2.32, slope_deg=4.0, terrain_lookahead=6, lookahead_spacing_cm=5.8)
    u = env.unwrapped
    policy = paper_policy(env)
    obs, _ = env.reset(seed=11)
    for _ in range(25):
        obs, *_ = env.step(policy(obs))
    z = u.state
    ter = u.terrain
    cm = u.config.params.units.factor("length_cm")
    foot = Monopod(u.config.params).foot(z[:5])
    assert obs[0] == pytest.approx(z[1] - ter.height(z[0]), abs=1e-14)
    np.testing.assert_array_equal(obs[1:4], z[2:5])
    np.testing.assert_array_equal(obs[4:9], z[5:10])
    np.testing.assert_array_equal(obs[9:11], z[10:12])
    assert obs[11] == u.phase
    ahead = [ter.height(foot[0] + j * 5.8 / cm) - ter.height(z[0]) for j in range(6)]
    np.testing.assert_allclose(obs[12:], ahead, atol=1e-12)
    assert obs.shape == env.observation_space.shape == (18,)
