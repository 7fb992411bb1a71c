"""Learned controllers (issue 20), everything that runs without the training extra: the
numba network against numpy, the residual law against the paper's controller tick for
tick, the policy file and its refusals, the shipped policy in `monopod scenario` and as an
environment policy, the curriculum, the training options' refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from monopod.cli import main
from monopod.errors import MonopodError, ParameterError
from monopod.learning.curriculum import TRAIN_SEED_MIN, Curriculum
from monopod.learning.policy import (
    FORMAT,
    LearnedPolicy,
    load_policy,
    net_array,
    shipped_policy_path,
)


def _layers(rng, sizes):
    return [(rng.normal(size=(o, i)), rng.normal(size=o))
            for i, o in zip(sizes, sizes[1:], strict=False)]


def _numpy_forward(layers, mean, std, x, squash):
    a = np.clip((x - mean) / std, -10, 10)
    for k, (w, b) in enumerate(layers):
        a = w @ a + b
        if k < len(layers) - 1 or squash:
            a = np.tanh(a)
    return np.clip(a, -1, 1)


def _meta(**kw):
    m = {"format": FORMAT, "mode": "residual", "frame_skip": 10, "obs_size": 12,
         "speed_cm_s": 14.5, "residual_scale": 0.25, "algorithm": "ppo", "seed": 0,
         "steps": 0, "command": "test"}
    m.update(kw)
    return m


@pytest.mark.parametrize("squash", [False, True])
def test_numba_network_equals_numpy(squash):
    rng = np.random.default_rng(1)
    layers = _layers(rng, [12, 16, 9, 2])
    mean, std = rng.normal(size=12), rng.uniform(0.1, 2.0, 12)
    pol = LearnedPolicy(net_array(layers, mean, std, squash=squash), _meta())
    for _ in range(20):
        x = rng.normal(size=12) * 3
        ref = _numpy_forward(layers, mean, std, x, squash)
        np.testing.assert_allclose(pol.act(x), ref, rtol=0, atol=1e-12)


def _zero_residual():
    rng = np.random.default_rng(0)
    layers = [(rng.normal(size=(8, 12)), rng.normal(size=8)), (np.zeros((2, 8)), np.zeros(2))]
    return LearnedPolicy(net_array(layers, np.zeros(12), np.ones(12)), _meta())


def test_zero_residual_is_the_paper_controller_tick_for_tick():
    from monopod.learning.evaluate import run_learned
    from monopod.scenarios import run_scenario
    from monopod.terrain_spec import make_terrain

    ter = make_terrain("rough", sigma_cm=1.0, seed=3)
    a = run_learned(_zero_residual(), terrain=ter, duration_s=1.5)
    b = run_scenario(5, terrain=ter, duration_s=1.5)
    assert a.result.q.shape == b.result.q.shape
    assert np.array_equal(a.result.q, b.result.q)
    assert np.array_equal(a.result.tau, b.result.tau)


def test_zero_residual_on_the_tuned_law_is_the_tuned_controller_tick_for_tick(tmp_path):
    """A residual policy on the tuned law (meta base "tuned", its levers recorded) with a
    zero action runs `--controller tuned` exactly, the map-reading levers on the run's own
    ground; the file keeps the levers through a save and a load."""
    from dataclasses import asdict

    from monopod.control.tuned import tuned_preset
    from monopod.learning.evaluate import run_learned
    from monopod.scenarios import run_scenario
    from monopod.terrain_spec import make_terrain

    lev = tuned_preset(scenario=5)
    zero = _zero_residual()
    pol = LearnedPolicy(zero.net, dict(_meta(), base="tuned", tuned_levers=asdict(lev)))
    back = load_policy(pol.save(tmp_path / "t.npz"))
    assert back.base == "tuned" and back.tuned == lev
    ter = make_terrain("rough", sigma_cm=1.5, seed=3, join="steps")
    a = run_learned(back, terrain=ter, duration_s=1.5)
    b = run_scenario(5, terrain=ter, duration_s=1.5, controller="tuned", tuned=lev)
    assert a.result.q.shape == b.result.q.shape
    assert np.array_equal(a.result.q, b.result.q)
    assert np.array_equal(a.result.tau, b.result.tau)
    c = run_learned(zero, terrain=ter, duration_s=1.5)  # (the paper's law: another run)
    assert not np.array_equal(c.result.q[-1], a.result.q[-1])
    for kw, field in ((dict(base="learned"), "meta.base"),
                      (dict(base="tuned"), "meta.tuned_levers"),
                      (dict(base="tuned", tuned_levers={"stance_settle": 9.0}),
                       "meta.tuned_levers.stance_settle"),
                      (dict(base="tuned", mode="plain", tuned_levers={}), "meta.base")):
        with pytest.raises(ParameterError) as ei:
            LearnedPolicy(zero.net, dict(_meta(), **kw))
        assert ei.value.field == field


def test_monopod_policy_file_names_the_policy_where_none_is_named(tmp_path, monkeypatch):
    """$MONOPOD_POLICY_FILE stands for the shipped policy wherever no file is named (a
    sweep's learned runs, reproduce's learned column): loaded, named, and its network's
    digest in the run ids; a missing file is refused naming the variable."""
    from monopod.experiments.space import run_id, validate_point
    from monopod.learning.policy import POLICY_ENV, policy_source

    pt = validate_point({"scenario": 5, "controller": "learned", "sigma_cm": 1.0, "seed": 5000,
                         "duration_s": 1.0})
    shipped_id = run_id(pt)
    other = _zero_residual().save(tmp_path / "other.npz")
    monkeypatch.setenv(POLICY_ENV, str(other))
    assert load_policy().path == str(other) and policy_source() == str(other)
    assert run_id(pt) != shipped_id
    monkeypatch.setenv(POLICY_ENV, str(tmp_path / "absent.npz"))
    with pytest.raises(ParameterError) as ei:
        load_policy()
    assert ei.value.field == POLICY_ENV
    monkeypatch.delenv(POLICY_ENV)
    assert run_id(pt) == shipped_id and "shipped" in policy_source()


def test_policy_file_roundtrip_and_refusals(tmp_path):
    pol = _zero_residual()
    p = pol.save(tmp_path / "p.npz")
    back = load_policy(p)
    assert np.array_equal(back.net, pol.net) and back.meta["net_sha256"] == pol.meta["net_sha256"]
    cases = []
    bad = tmp_path / "garbage.npz"
    bad.write_bytes(b"not a zip at all")
    cases.append((bad, "policy"))
    cases.append((tmp_path / "missing.npz", "policy"))
    # tampered network: the digest no longer matches
    net = pol.net.copy()
    net[-1] += 1e-3
    t = tmp_path / "tampered.npz"
    np.savez(t, net=net, meta=np.array(json.dumps(pol.meta)))
    cases.append((t, "meta.net_sha256"))
    for field, meta in (("meta.mode", _meta(mode="hybrid")),
                        ("meta.frame_skip", _meta(frame_skip=0)),
                        ("meta.format", _meta(format="other-1")),
                        ("meta.residual_scale", _meta(residual_scale=3.0))):
        f = tmp_path / f"{field}.npz"
        np.savez(f, net=pol.net, meta=np.array(json.dumps(meta)))
        cases.append((f, field))
    rng = np.random.default_rng(0)
    wrong_in = net_array(_layers(rng, [11, 4, 2]), np.zeros(11), np.ones(11))
    f = tmp_path / "wrong_in.npz"
    np.savez(f, net=wrong_in, meta=np.array(json.dumps(_meta())))
    cases.append((f, "net"))
    for path, field in cases:
        with pytest.raises(ParameterError) as e:
            load_policy(path)
        assert e.value.field == field, (path, str(e.value))


def test_policy_for_another_robot_is_refused():
    from monopod.params import RobotParams

    pol = LearnedPolicy(_zero_residual().net, _meta(physics_hash="0" * 64))
    with pytest.raises(ParameterError, match="trained on robot"):
        pol.check_robot(RobotParams.reference())


def test_shipped_policies_load_and_are_small():
    for mode in ("residual", "plain"):
        path = shipped_policy_path(mode)
        assert path.is_file(), path
        assert path.stat().st_size < 2_000_000
        pol = load_policy(path)
        assert pol.mode == mode
        for k in ("command", "seed", "steps", "wall_s", "algorithm", "physics_hash"):
            assert k in pol.meta, k
        assert pol.meta["steps"] > 0


def test_the_steps_policy_is_packaged_and_climbs_stepped_ground():
    """hopper_plain_steps.npz (trained with --join steps, docs/learning.md): its meta says so,
    and it hops 10 s of stepped ground of sigma 1.5 cm (evaluation seed 0), where the shipped
    plain policy, trained on the linear join, fell on every seed over 150 s."""
    from monopod.learning.evaluate import run_learned
    from monopod.terrain_spec import make_terrain

    path = shipped_policy_path("plain").with_name("hopper_plain_steps.npz")
    assert path.stat().st_size < 2_000_000
    pol = load_policy(path)
    assert (pol.mode, pol.meta["join"], pol.lookahead) == ("plain", "steps", 8)
    assert "--join steps" in pol.meta["command"]
    ter = make_terrain("rough", sigma_cm=1.5, seed=0, join="steps")
    assert not run_learned(pol, terrain=ter, duration_s=10.0).summary["fell"]


def test_a_plain_policy_asked_at_a_higher_rate_spends_less_on_the_hold(tmp_path, capsys,
                                                                       monkeypatch):
    """`at_frame_skip` (`--frame-skip`): the same network acting every 3 ms instead of the
    10 ms it was trained at; on flat ground the energy per stride falls (a force held 10 ms
    through the series spring is what the trained rate pays for: 1.00 against 0.66 J at
    14.5 cm/s over 60 s, docs/learning.md), the summary says both rates, and a residual, a
    rate outside [1, 1000] or the option without the learned controller is refused; the
    run's plot names the rate in its title."""
    from matplotlib.figure import Figure

    from monopod.learning.evaluate import run_learned
    from monopod.reporting.scenario_plot import plot_scenario

    pol = load_policy(shipped_policy_path("plain").with_name("hopper_plain_steps.npz"))
    fast = pol.at_frame_skip(3)
    assert (fast.frame_skip, fast.meta["trained_frame_skip"], pol.frame_skip) == (3, 10, 10)
    assert fast.meta["net_sha256"] == pol.meta["net_sha256"]
    e = {}
    titles: list[str] = []
    title = Figure.suptitle
    monkeypatch.setattr(Figure, "suptitle", lambda f, t, **kw: (titles.append(t),
                                                                title(f, t, **kw))[1])
    for p in (pol, fast):
        run = run_learned(p, duration_s=20.0)
        plot_scenario(run, tmp_path / f"plot{p.frame_skip}.png")
        assert f"(an action every {p.frame_skip} ms)" in titles[-1], titles
        s = run.summary
        assert not s["fell"]
        e[p.frame_skip] = s["steady_energy_per_stride_J"]
        assert s["controller"]["action_rate_hz"] == pytest.approx(1000.0 / p.frame_skip)
        assert s["controller"]["trained_action_rate_hz"] == pytest.approx(100.0)
    assert e[3] < 0.8 * e[10], e
    res = load_policy(shipped_policy_path("residual"))
    assert res.at_frame_skip(res.frame_skip).frame_skip == res.frame_skip
    for bad, p in ((3, res), (0, pol), (True, pol), (2.5, pol)):
        with pytest.raises(ParameterError) as err:
            p.at_frame_skip(bad)
        assert err.value.field == "frame_skip"
    for argv, name in ((["scenario", "5", "--frame-skip", "3"], "--frame-skip"),
                       (["scenario", "5", "--controller", "learned", "--policy",
                         str(shipped_policy_path("residual")), "--frame-skip", "3"],
                        "--frame-skip")):
        assert main(argv + ["--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert f"error: {name} = " in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def _decision_gaps(run):
    """Ticks between the changes of a plain policy's held command (one log row per tick),
    each with the hip's x at the change."""
    tau = run.result.tau
    k = np.flatnonzero(np.any(np.diff(tau, axis=0) != 0.0, axis=1)) + 1
    return np.diff(k), run.result.q[k[1:], 0]


def test_the_packaged_level_policy_is_the_steps_network_asked_at_3_ms_over_level_ground():
    """hopper_plain_steps_level.npz (issue 20's targets, docs/learning.md) is the packaged
    steps policy's network, unchanged, with level_frame_skip 3: regenerating it from the
    steps file gives the same network and meta."""
    steps = load_policy(shipped_policy_path("plain").with_name("hopper_plain_steps.npz"))
    level = load_policy(shipped_policy_path("plain").with_name("hopper_plain_steps_level.npz"))
    np.testing.assert_array_equal(level.net, steps.net)
    assert (level.level_frame_skip, level.frame_skip) == (3, steps.frame_skip)
    again = steps.at_level_frame_skip(3).meta
    assert {k: v for k, v in level.meta.items() if k != "derived_from"} == again
    assert "at_level_frame_skip(3)" in level.meta["derived_from"]


def test_a_plain_policy_asked_faster_over_level_ground_only(tmp_path, capsys):
    """`at_level_frame_skip` (`--level-frame-skip`): the network acts every 3 ms where the
    ground within 10 cm of its foot is level and at its trained 10 ms elsewhere: on flat
    ground every decision is 3 ticks apart and a stride costs less than at one rate; on
    stepped ground the flat start is asked at 3 ms and the steps at 10 ms; None is the
    policy's one rate bit for bit; bad values, a residual and a corrupt file field are
    refused naming the field; the file keeps the rate; the summary and the CLI say it."""
    from monopod.learning.evaluate import run_learned
    from monopod.terrain_spec import make_terrain

    pol = load_policy(shipped_policy_path("plain").with_name("hopper_plain_steps.npz"))
    sched = pol.at_level_frame_skip(3)
    assert (sched.level_frame_skip, sched.frame_skip, pol.level_frame_skip) == (3, 10, None)
    flat = {p.level_frame_skip: run_learned(p, duration_s=20.0) for p in (pol, sched)}
    gaps, _ = _decision_gaps(flat[3])
    assert gaps.size > 5000 and set(np.unique(gaps)) == {3}, np.unique(gaps)
    assert set(np.unique(_decision_gaps(flat[None])[0])) == {10}
    e = {k: r.summary["steady_energy_per_stride_J"] for k, r in flat.items()}
    assert not flat[3].summary["fell"] and e[3] < 0.8 * e[None], e
    assert flat[3].summary["controller"]["level_action_rate_hz"] == pytest.approx(1000.0 / 3)
    assert flat[None].summary["controller"]["level_action_rate_hz"] is None
    # stepped ground: level only on the flat start (flat until 1 l0; each tread is another
    # height), read from the map within 10 cm of the foot
    ter = make_terrain("rough", sigma_cm=2.0, seed=5001, join="steps")
    gaps, x = _decision_gaps(run_learned(sched, terrain=ter, duration_s=5.0))
    assert set(np.unique(gaps[x < 0.3])) == {3} and set(np.unique(gaps[x > 1.5])) == {10}
    # one rate again: the policy's own run, bit for bit
    again = run_learned(sched.at_level_frame_skip(None), duration_s=2.0).result.log
    np.testing.assert_array_equal(again, run_learned(pol, duration_s=2.0).result.log)
    for bad in (0, True, 2.5, 1001):
        with pytest.raises(ParameterError) as err:
            pol.at_level_frame_skip(bad)
        assert err.value.field == "level_frame_skip"
    with pytest.raises(ParameterError, match="plain policy only") as err:
        load_policy(shipped_policy_path("residual")).at_level_frame_skip(3)
    from monopod.envs.hopper import MonopodHopperEnv
    from monopod.learning.policy import learned_policy

    with pytest.raises(ParameterError, match="one rate") as err:
        learned_policy(MonopodHopperEnv(frame_skip=1, terrain_lookahead=8), sched)
    assert err.value.field == "level_frame_skip"
    f = sched.save(tmp_path / "sched.npz")
    assert load_policy(f).level_frame_skip == 3
    with pytest.raises(ParameterError) as err:
        LearnedPolicy(pol.net, {**pol.meta, "level_frame_skip": 0})
    assert err.value.field == "meta.level_frame_skip"
    assert main(["scenario", "5", "--level-frame-skip", "3", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "error: --level-frame-skip = 3" in err and err.count("\n") == 1, err
    assert main(["scenario", "5", "--controller", "learned", "--policy", str(f), "--duration",
                 "0.5", "--no-plot", "--out", str(tmp_path / "o")]) == 0
    assert "an action every 10 ms, 3 ms over level ground" in capsys.readouterr().out
    # a packaged policy by its name, with or without .npz; an unknown name lists them
    from monopod.learning.policy import packaged_policies

    assert "hopper_plain_steps_level" in packaged_policies()
    for name in ("hopper_plain_steps_level", "hopper_plain_steps_level.npz"):
        named = load_policy(name)
        assert (named.meta["net_sha256"], named.level_frame_skip) == (
            sched.meta["net_sha256"], 3)
    with pytest.raises(ParameterError, match="nor a packaged policy: hopper_plain,"):
        load_policy("hopper_nothing")


def test_shipped_policy_runs_in_monopod_scenario(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["scenario", "5", "--controller", "learned", "--duration", "1.0", "--no-plot",
               "--out", str(out)])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["scenario_feature"] == f"learned policy ({load_policy().mode})"
    assert not s["fell"] and s["duration_s"] == pytest.approx(1.0)
    assert s["controller"]["policy"]["net_sha256"] == load_policy().meta["net_sha256"]
    assert "controller learned" in capsys.readouterr().out


def test_learned_controller_refusals(tmp_path, capsys):
    for argv, name in ((["scenario", "4", "--controller", "learned"], "N"),
                       (["scenario", "5", "--controller", "learned", "--floquet"], "--floquet"),
                       (["scenario", "5", "--policy", "x.npz"], "--policy"),
                       (["scenario", "5", "--controller", "learned", "--policy",
                         str(tmp_path / "none.npz")], "--policy")):
        assert main(argv + ["--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert f"error: {name} = " in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def test_learned_policy_through_the_environment():
    gym = pytest.importorskip("gymnasium")
    import monopod.envs  # noqa: F401
    from monopod.learning.policy import learned_policy

    for mode in ("residual", "plain"):
        pol = load_policy(shipped_policy_path(mode))
        env = gym.make("monopod/Hopper-v0", frame_skip=1, seed=7, sigma_cm=1.0,
                       terrain_lookahead=pol.lookahead)
        policy = learned_policy(env, pol)
        obs, _ = env.reset(seed=0)
        for _ in range(400):
            obs, r, term, trunc, info = env.step(policy(obs))
            assert not term
        assert info["t_s"] == pytest.approx(0.4)
    # the residual needs the paper's law at every tick: frame_skip 1
    res = load_policy(shipped_policy_path("residual"))
    with pytest.raises(ParameterError, match="frame_skip"):
        learned_policy(gym.make("monopod/Hopper-v0", frame_skip=10,
                                terrain_lookahead=res.lookahead), res)
    with pytest.raises(ParameterError, match="terrain_lookahead"):
        learned_policy(gym.make("monopod/Hopper-v0", frame_skip=1,
                                terrain_lookahead=res.lookahead + 1), res)


def test_training_batch_zero_residual_follows_the_paper_policy():
    gym = pytest.importorskip("gymnasium")
    import monopod.envs  # noqa: F401
    from monopod.envs.policies import paper_policy
    from monopod.learning.batch import TrainingBatch

    tb = TrainingBatch(1, mode="residual", reset_noise_scale=0.0)
    tb.reset()
    env = gym.make("monopod/Hopper-v0", frame_skip=1, reset_noise_scale=0.0)
    pol = paper_policy(env)
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        tb.step(np.zeros((1, 2)))
        for _ in range(10):
            obs, *_ = env.step(pol(obs))
    np.testing.assert_allclose(tb.b.OBS[0], obs, rtol=0, atol=1e-7)


def test_the_residual_on_the_tuned_law_runs_its_motor_hold_in_the_batch(monkeypatch):
    """A tuned law with the level motor hold under a zero residual: the batch switches to the
    simulator's force-or-motor actuation, so on flat ground its robot is the direct tuned
    run (which holds the compressing leg's motor still) step for step; without the switch
    the held force would move the motor and part from it."""
    from monopod.control.tuned import tuned_preset
    from monopod.learning.batch import TrainingBatch
    from monopod.scenarios import run_scenario
    from monopod.simulator import core

    hold = tuned_preset(scenario=5).replace(level_motor_hold="stride")
    cur = Curriculum(slope_max_deg=0.0, level=0)
    monkeypatch.setattr(cur, "draw", lambda rng: (0.0, 0.0, TRAIN_SEED_MIN))
    tb = TrainingBatch(1, mode="residual", base="tuned", tuned=hold, reset_noise_scale=0.0,
                       curriculum=cur, rtol=1e-9)
    assert tb.b.opts[core.O_ACT] == core.FORCE_OR_MOTOR
    tb.reset()
    for _ in range(100):  # 1 s (10 ticks a step)
        tb.step(np.zeros((1, 2)))
    ref = run_scenario(5, duration_s=1.0, controller="tuned", tuned=hold).result
    assert ref.event_times("touchdown").size >= 2
    np.testing.assert_allclose(tb.b.Z[0, :12], ref.final_state[:12], rtol=0, atol=1e-8)


def test_training_batch_zero_residual_on_the_tuned_law_follows_the_tuned_policy(monkeypatch):
    """base="tuned": each robot runs the tuned law (here the default file's, whose levers read
    the terrain map) with its own ground's map; a zero action is the tuned controller of the
    environment on that ground, step for step."""
    gym = pytest.importorskip("gymnasium")
    import monopod.envs  # noqa: F401
    from monopod.control.tuned import tuned_preset
    from monopod.envs.policies import tuned_policy
    from monopod.learning.batch import TrainingBatch

    # (the environment's tuned policy runs without the level motor hold: its action is a
    # torque the force loop holds; the batch's residual keeps it, tested below)
    lev = tuned_preset(scenario=5).replace(level_motor_hold=None)
    assert lev.reads_terrain_map
    cur = Curriculum(slope_max_deg=0.0, level=6)
    monkeypatch.setattr(cur, "draw", lambda rng: (1.5, 0.0, TRAIN_SEED_MIN + 7))
    tb = TrainingBatch(1, mode="residual", base="tuned", tuned=lev, reset_noise_scale=0.0,
                       join="steps", curriculum=cur)
    tb.reset()
    env = gym.make("monopod/Hopper-v0", frame_skip=1, reset_noise_scale=0.0, sigma_cm=1.5,
                   seed=TRAIN_SEED_MIN + 7, join="steps")
    pol = tuned_policy(env, tuned=lev)
    obs, _ = env.reset(seed=0)
    pol.reset()
    from monopod.control import tuned as T
    from monopod.envs._kernels import N_HELD

    row = tb.b.CPRM[0, N_HELD:]  # the robot's law carries its own ground's map
    n, n_in = int(row[T.P_NTER]), T.TP_SIZE + int(row[T.P_NIN]) + int(row[T.P_NSOFT])
    xs, zs, _tan = tb.b.terrains[0].arrays()
    assert n == len(xs) > 100
    np.testing.assert_array_equal(row[n_in:n_in + n], xs)
    np.testing.assert_array_equal(row[n_in + n:n_in + 2 * n], zs)
    for _ in range(200):
        _o, _r, done, _i = tb.step(np.zeros((1, 2)))
        assert not done[0]
        for _ in range(10):
            obs, *_ = env.step(pol(obs))
    np.testing.assert_allclose(tb.b.OBS[0], obs, rtol=0, atol=1e-7)
    # the paper's law under the residual is another controller: it parts from the tuned one
    tp = TrainingBatch(1, mode="residual", reset_noise_scale=0.0, join="steps", curriculum=cur)
    tp.reset()
    for _ in range(200):
        tp.step(np.zeros((1, 2)))
    assert np.abs(tp.b.OBS[0] - obs).max() > 1e-3
    with pytest.raises(ParameterError, match="base"):
        TrainingBatch(1, mode="plain", base="tuned", tuned=lev)
    with pytest.raises(ParameterError, match="tuned"):
        TrainingBatch(1, mode="residual", base="tuned")


def test_training_batch_draws_its_rough_grounds_with_the_join():
    """join="steps": the curriculum's ground is the steps join of the very samples the linear
    join draws (same batch seed): level treads from each sample to 1 mm before the next,
    where the linear join slopes from sample to sample."""
    from monopod.learning.batch import TrainingBatch

    grounds = {}
    for join in ("linear", "steps"):
        tb = TrainingBatch(1, mode="plain", seed=4, join=join,
                           curriculum=Curriculum(slope_max_deg=0.0, level=10))
        tb.reset()
        grounds[join] = tb.b.terrains[0]
        assert grounds[join].join == join and 1.25 <= tb.ground[0, 0] <= 2.5
    lin, st = grounds["linear"], grounds["steps"]
    xs, zs = lin.samples()
    np.testing.assert_array_equal(st.samples()[0], xs)
    np.testing.assert_array_equal(st.samples()[1], zs)
    mid = 0.5 * (xs[:-1] + xs[1:])  # halfway along each tread
    np.testing.assert_allclose([st.height(x) for x in mid], zs[:-1], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.diff(st.zs)[0::2], 0.0)  # every tread level
    assert np.abs(np.diff(lin.zs)).min() > 0.0
    np.testing.assert_allclose(np.diff(st.xs)[1::2], 0.1 / 29.0, rtol=1e-9)  # 1 mm in l0
    with pytest.raises(ParameterError) as e:
        TrainingBatch(1, mode="plain", join="bumpy")
    assert e.value.field == "join"


def test_train_config_join_needs_rough_ground():
    from monopod.learning.train import TrainConfig

    assert TrainConfig(steps=1000).join == "linear"
    assert TrainConfig(steps=1000, join="steps").stored()["join"] == "steps"
    for kw in ({"join": "bumpy"}, {"join": "steps", "n_levels": 0},
               {"join": "steps", "sigma_max_cm": 0.0}):
        with pytest.raises(ParameterError) as e:
            TrainConfig(steps=1000, **kw)
        assert e.value.field == "join"


def test_train_config_on_the_tuned_law_records_its_levers_and_refuses_a_resume_on_others(
        tmp_path):
    """base "tuned": the config holds the file's scenario-5 levers (as JSON); a resume whose
    tuned file has other levers is refused naming tuned_levers, before any work (no
    training extra needed); a tuned file without the base, or the base on a plain policy, is
    refused."""
    from dataclasses import asdict

    from monopod.control.tuned import tuned_preset
    from monopod.learning.train import TrainConfig, _check_out

    out = tmp_path / "t"
    cfg = TrainConfig(steps=1000, base="tuned", out=str(out))
    assert cfg.tuned_levers == json.loads(json.dumps(asdict(tuned_preset(scenario=5))))
    out.mkdir()
    (out / "state.json").write_text(json.dumps({"config": cfg.stored()}))
    (out / "checkpoint.zip").write_bytes(b"")
    assert _check_out(TrainConfig(steps=2000, base="tuned", out=str(out), resume=True)) == out
    with pytest.raises(ParameterError) as e:
        _check_out(TrainConfig(steps=2000, base="tuned", tuned_file="reach", out=str(out),
                               resume=True))
    assert e.value.field == "tuned_levers"
    with pytest.raises(ParameterError) as e:
        _check_out(TrainConfig(steps=2000, out=str(out), resume=True))  # the paper's law
    assert e.value.field == "base"
    for kw, field in (({"tuned_file": "reach"}, "tuned_file"),
                      ({"base": "tuned", "mode": "plain"}, "base"),
                      ({"base": "learned"}, "base")):
        with pytest.raises(ParameterError) as e:
            TrainConfig(steps=1000, **kw)
        assert e.value.field == field


def test_a_warm_start_checks_its_source_before_any_work(tmp_path):
    """init_from: the source must be a training folder whose network has this training's
    shape, inputs and action (each mismatch one ParameterError naming the field); episode
    length, curriculum and reward may differ (the point of fine-tuning); a warm start that
    resumes, or that starts from its own folder, is refused (no training extra needed)."""
    from monopod.learning.train import TrainConfig, _init_source

    src = tmp_path / "src"
    src.mkdir()
    old = TrainConfig(steps=1000, mode="plain", lookahead=8, join="steps", out=str(src))
    state = {"config": old.stored(), "steps": 1234, "obs_mean": [0.0], "obs_std": [1.0]}
    (src / "state.json").write_text(json.dumps(state))
    (src / "checkpoint.zip").write_bytes(b"")
    ok = dict(steps=1000, mode="plain", lookahead=8, out=str(tmp_path / "new"),
              init_from=str(src))
    got = _init_source(TrainConfig(**ok, max_episode_s=30.0, sigma_max_cm=4.0, join="linear",
                                   energy_cost_weight=0.5))
    assert got["steps"] == 1234
    # a checkpoint file in the folder: its best check's steps are the ones it starts from
    (src / "state.json").write_text(json.dumps({**state, "validation_best": {
        "steps": 1000, "survived": 7, "grounds": 10}}))
    (src / "best_checkpoint.zip").write_bytes(b"")
    assert _init_source(TrainConfig(**{**ok, "init_from": str(src / "best_checkpoint.zip")})
                        )["steps"] == 1000
    assert _init_source(TrainConfig(**ok))["steps"] == 1234  # the last checkpoint's
    for kw, field in (({"lookahead": 4}, "lookahead"), ({"mode": "residual"}, "mode"),
                      ({"hidden": (32, 32)}, "hidden"), ({"algorithm": "sac"}, "algorithm"),
                      ({"frame_skip": 5}, "frame_skip"), ({"speed_cm_s": 10.0}, "speed_cm_s")):
        with pytest.raises(ParameterError) as e:
            _init_source(TrainConfig(**{**ok, **kw}))
        assert e.value.field == field and "must match the training it starts from" in str(
            e.value)
    for kw in ({"init_from": str(tmp_path / "none")}, {"out": str(src)}):
        with pytest.raises(ParameterError) as e:
            _init_source(TrainConfig(**{**ok, **kw}))
        assert e.value.field == "init_from"
    (src / "state.json").write_text("{not json")
    with pytest.raises(ParameterError) as e:
        _init_source(TrainConfig(**ok))
    assert e.value.field == "init_from" and "readable" in str(e.value)
    with pytest.raises(ParameterError) as e:
        TrainConfig(**ok, resume=True)
    assert e.value.field == "init_from"
    assert _init_source(TrainConfig(steps=1000, out=str(tmp_path / "x"))) is None


def test_curriculum_rises_with_survival_and_falls_without():
    c = Curriculum(sigma_max_cm=4.0, n_levels=4, window=4)
    rng = np.random.default_rng(0)
    assert c.draw(rng)[:2] == (0.0, 0.0)
    for _ in range(4):
        c.record(True, c.level)
    assert c.level == 1 and c.sigma_cm == 1.0
    s, sl, seed = c.draw(rng)
    assert 0.5 <= s <= 1.0 and abs(sl) <= c.slope_deg and seed >= TRAIN_SEED_MIN
    assert c.record(True, 0) == 0  # an episode started at another level does not count
    for _ in range(4):
        c.record(False, c.level)
    assert c.level == 0


def test_a_warm_start_continues_at_the_ground_its_source_had_reached(tmp_path):
    """A fine-tuning's curriculum starts at the level of its source's sigma at the steps it
    starts from (its log's row by then), mapped onto its own levels; not on flat ground (a
    fine-tuning that began at level 0 lost its source's skill: 0 of 20 at 4.06 cm after
    0.5 M steps, from a source that held 18)."""
    from monopod.learning.train import _sigma_reached

    src = tmp_path / "src"
    src.mkdir()
    rows = [(100, 2.1), (200, 4.2), (300, 6.0)]
    (src / "log.csv").write_text("steps,sigma_cm\n" + "".join(f"{a},{b}\n" for a, b in rows))
    init = {"steps": 250, "config": {"sigma_max_cm": 6.0, "n_levels": 20},
            "curriculum": {"level": 20}}
    assert _sigma_reached(src, init) == 4.2
    (src / "log.csv").unlink()  # without a log: the source's final level
    assert _sigma_reached(src, init) == 6.0
    c = Curriculum(sigma_max_cm=6.0, n_levels=20)
    assert (c.level_for(4.2), c.level_for(6.0), c.level_for(50.0), c.level_for(0.0)) == (
        14, 20, 20, 0)
    assert Curriculum(sigma_max_cm=3.0, n_levels=10).level_for(4.2) == 10
    assert Curriculum(sigma_max_cm=0.0, n_levels=10).level_for(4.2) == 0


def test_train_refusals_name_the_field_before_any_work(tmp_path, capsys):
    from monopod.learning.train import TrainConfig

    for kw, field in (({"algorithm": "a2c", "steps": 5000}, "algorithm"),
                      ({"steps": 10}, "steps"), ({"minutes": 0.0}, "minutes"),
                      ({"steps": 2e9}, "steps"), ({}, "steps"),
                      ({"mode": "hybrid", "steps": 5000}, "mode"),
                      ({"steps": 5000, "residual_scale": 2.0}, "residual_scale")):
        with pytest.raises(ParameterError) as e:
            TrainConfig(**kw)
        assert e.value.field == field
    out = tmp_path / "t"
    for argv, name in ((["--steps", "10"], "--steps"), (["--algorithm", "dqn"], "--algorithm"),
                       (["--minutes", "-1"], "--minutes")):
        with pytest.raises(SystemExit) as e:
            main(["train", *argv, "--out", str(out)])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert name in err.splitlines()[0]
    assert main(["train", "--out", str(out)]) == 2  # no budget
    assert "steps" in capsys.readouterr().err
    assert not out.exists()


def test_missing_training_extra_is_one_line(monkeypatch):
    import importlib.util

    from monopod.learning import train as T

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "torch" else real(name, *a))
    with pytest.raises(MonopodError, match=r"pip install 'monopod\[train\]'"):
        T.require_training_extra()


def test_compare_tables_count_runs_on_unseen_seeds():
    from monopod.learning.compare import compare, tables
    from monopod.learning.evaluate import survival_sweep

    res = compare({"paper": "paper", "zero": _zero_residual()}, sigmas=(1.0,), n_seeds=2,
                  duration_s=0.5, flat_s=0.5, log=lambda s: None)
    # a zero residual is the paper's controller: the same outcome on every cell
    assert [r["fell"] for r in res["rough"][:2]] == [r["fell"] for r in res["rough"][2:]]
    assert {r["seed"] for r in res["rough"]} == {0, 1}
    md = tables(res)
    assert "| 1 | 2/2 | 2/2 |" in md and "| paper | no |" in md
    with pytest.raises(ParameterError) as e:
        survival_sweep({"paper": "paper"}, [1.0], [TRAIN_SEED_MIN])
    assert e.value.field == "seeds"


def test_compare_on_both_joins_and_beside_a_stored_result(tmp_path, capsys):
    """--join linear,steps: a survival table per join, each run on the ground of its join
    (the same seeds); --with: an earlier result's controllers kept as measured, not rerun,
    and refused when its settings differ."""
    from monopod.learning.compare import compare, tables
    from monopod.learning.compare import main as compare_main

    res = compare({"paper": "paper"}, sigmas=(4.06,), n_seeds=2, duration_s=3.0,
                  flat_s=0.5, joins=("linear", "steps"), log=lambda s: None)
    by = {(r["join"], r["seed"]): r for r in res["rough"]}
    assert set(by) == {(j, s) for j in ("linear", "steps") for s in (0, 1)}
    assert res["joins"] == ["linear", "steps"]
    # the joins are different grounds: the paper's law meets them differently
    assert [by["linear", s]["failure_time_s"] for s in (0, 1)] != [
        by["steps", s]["failure_time_s"] for s in (0, 1)]
    md = tables(res)
    assert "(linear join)" in md and "(steps join, 1 mm risers)" in md
    for j in ("linear", "steps"):
        head = md.index("(steps join" if j == "steps" else "(linear join)")
        row = next(line for line in md[head:].splitlines() if line.startswith("| 4.06 |"))
        ok = sum(not by[j, s]["fell"] for s in (0, 1))
        assert row.startswith(f"| 4.06 | {ok}/2")
    path = tmp_path / "a.json"
    path.write_text(json.dumps(res))
    both = compare({"paper": "paper", "zero": _zero_residual()}, sigmas=(4.06,), n_seeds=2,
                   duration_s=3.0, flat_s=0.5, joins=("linear", "steps"), stored=res,
                   log=lambda s: None)
    paper = [r for r in both["rough"] if r["controller"] == "paper"]
    assert paper == res["rough"]  # kept, not rerun
    zero = {(r["join"], r["seed"]): r for r in both["rough"] if r["controller"] == "zero"}
    assert {k: r["fell"] for k, r in zero.items()} == {k: r["fell"] for k, r in by.items()}
    assert [r["controller"] for r in both["flat"]] == ["paper", "zero"]
    with pytest.raises(ParameterError) as e:
        compare({"paper": "paper"}, sigmas=(4.06,), n_seeds=2, duration_s=3.0, flat_s=0.5,
                joins=("steps",), stored=res, log=lambda s: None)
    assert e.value.field == "joins"
    assert compare_main(["--out", str(tmp_path / "o"), "--join", "linear,bumpy"]) == 2
    assert "join" in capsys.readouterr().err


def test_compare_measures_slopes_and_speed_tracking():
    """--slopes and --speeds: one run per angle and per desired speed for each controller (a
    zero residual is the paper's law on the same gait: the same slope outcome), and the
    table says whether the steady speed is within 5 % of the desired one."""
    from monopod.learning.compare import compare, tables

    res = compare({"paper": "paper", "zero": _zero_residual()}, sigmas=(), n_seeds=1,
                  duration_s=2.0, flat_s=6.0, slopes=(5.0,), speeds=(9.0,), noises=(0.3,),
                  delays=(4,), noise_seeds=1, log=lambda s: None)
    # noise and delay wrap the policy's law as they wrap the paper's: a zero residual under
    # them is the paper's law under them, run for run
    rob = {(r["controller"], r["knob"]): r for r in res["robust"]}
    for knob in ("noise", "delay"):
        a, b = rob[("paper", knob)], rob[("zero", knob)]
        assert a["fell"] == b["fell"] and a["failure_time_s"] == b["failure_time_s"]
    sl = {r["controller"]: r for r in res["slopes"]}
    sp = {r["controller"]: r for r in res["speeds"]}
    assert sl["paper"]["fell"] == sl["zero"]["fell"] and sl["paper"]["slope_deg"] == 5.0
    assert set(sp) == {"paper", "zero"} and sp["paper"]["desired_cm_s"] == 9.0
    md = tables(res)
    assert "| +5 |" in md
    row = next(line for line in md.splitlines() if line.startswith("| 9 |"))
    for name in ("paper", "zero"):
        e = sp[name]["steady_speed_cm_s"] / 9.0 - 1.0
        assert f"{sp[name]['steady_speed_cm_s']:.2f} ({100 * e:+.1f} %" in row
    assert row.count("not tracked") == sum(
        abs(r["steady_speed_cm_s"] / 9.0 - 1.0) > 0.05 for r in sp.values())
    assert "sensor noise on the positions" in md and "delayed by n 1 ms ticks" in md


def test_learned_law_sees_what_training_saw_with_lookahead():
    """The compiled law's observation (terrain lookahead included) is the training batch's:
    the same actions, the same trajectory, at the same tolerance."""
    from monopod.envs import _kernels as _k
    from monopod.learning.batch import TrainingBatch, obs_stats
    from monopod.learning.evaluate import run_learned
    from monopod.terrain_spec import make_terrain

    rng = np.random.default_rng(0)
    n_look = 8
    layers = [(rng.normal(size=(16, 12 + n_look)) * 0.3, rng.normal(size=16) * 0.1),
              (rng.normal(size=(2, 16)) * 0.05, np.zeros(2))]
    mean, std = obs_stats(lookahead=n_look, seconds=0.2, num_envs=2)
    assert std[12:].tolist() == [0.1] * n_look
    pol = LearnedPolicy(net_array(layers, mean, std),
                        _meta(obs_size=12 + n_look, lookahead=n_look))
    ter = make_terrain("rough", sigma_cm=1.0, seed=3)
    tb = TrainingBatch(1, mode="residual", reset_noise_scale=0.0, rtol=1e-9,
                       max_episode_s=3.0, lookahead=n_look)
    tb.reset()
    b = tb.b
    b.reset(0, ter, tb.cfg.start_state(ter))
    b.CPRM[0, _k.N_HELD:] = tb._law.params
    b.CST[0] = tb._law.state
    seen = []
    for _ in range(100):
        o = b.OBS[0].copy()
        seen.append(o)
        b.step(pol.act(o)[None, :])
    assert np.ptp(np.array(seen)[:, 12:]) > 0.01  # the lookahead saw the rough ground
    r = run_learned(pol, terrain=ter, duration_s=1.0).result
    for k in range(100):
        np.testing.assert_allclose(r.qd[10 * k], seen[k][4:9], rtol=0, atol=1e-9)
    with pytest.raises(ParameterError) as e:
        LearnedPolicy(pol.net, _meta(obs_size=12, lookahead=n_look))
    assert e.value.field == "meta.obs_size"


def test_a_sweep_runs_the_shipped_policy_and_refuses_what_it_cannot_do():
    """controller=learned in a sweep point runs the shipped policy on scenario 5 (the row of
    the same run as `run_learned`'s summary), keyed by the policy's network; a point asking
    for another scenario, sensor noise or a controller configuration is refused by name."""
    from monopod.errors import ParameterError
    from monopod.experiments.runner import run_point
    from monopod.experiments.space import run_id, validate_point
    from monopod.learning.evaluate import run_learned
    from monopod.terrain_spec import TerrainSpec

    p = validate_point({"scenario": 5, "controller": "learned", "sigma_cm": 1.0,
                        "join": "steps", "seed": 5000, "duration_s": 2.0})
    assert run_id(p) != run_id({k: v for k, v in p.items() if k != "controller"})
    row = run_point(p)
    ter = TerrainSpec.implied(p).build()
    ref = run_learned(None, terrain=ter, duration_s=2.0).summary
    assert row["status"] == ("fell" if ref["fell"] else "ok")
    assert row["distance_cm"] == pytest.approx(ref["distance_cm"], rel=1e-12)
    assert row["strides"] == ref["strides"]
    for bad, field in (({"scenario": 4}, "controller"), ({"noise_pos_cm": 0.1}, "noise_pos_cm"),
                       ({"cfg.stance_settle": 0.3}, "cfg.stance_settle")):
        with pytest.raises(ParameterError) as e:
            validate_point({"scenario": 5, "controller": "learned", **bad})
        assert e.value.field == field


def test_training_step_size_options_are_checked():
    """target_kl is PPO's (SAC has no such stop) and positive; the learning rate is in
    (0, 1]; validation options in range; each refusal names its field."""
    from monopod.learning.train import TrainConfig

    assert TrainConfig(steps=1000, target_kl=0.01, learning_rate=1e-4).target_kl == 0.01
    for kw, field in (({"algorithm": "sac", "target_kl": 0.01}, "target_kl"),
                      ({"target_kl": 0.0}, "target_kl"), ({"learning_rate": 0.0}, "learning_rate"),
                      ({"validate_sigma_cm": 20.0}, "validate_sigma_cm"),
                      ({"validate_seeds": 0}, "validate_seeds")):
        with pytest.raises(ParameterError) as e:
            TrainConfig(steps=1000, **kw)
        assert e.value.field == field
