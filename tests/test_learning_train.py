"""Smoke training (issue 20): a few thousand steps of PPO and SAC through `monopod train` and
its API, the checkpoint, the resume, the log, the exported policy against the trained
network. Needs the training extra (torch, stable-baselines3: pip install
'monopod[train]'); without it these tests skip with that line, and fail where
MONOPOD_REQUIRE_TRAIN=1 (the CI installs the extra and sets it, .ci/run)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from monopod.errors import ParameterError

if os.environ.get("MONOPOD_REQUIRE_TRAIN") == "1":
    import stable_baselines3  # noqa: F401 - fails loudly where the extra must be present
    import torch  # noqa: F401
else:
    pytest.importorskip("torch", reason="needs the training extra: pip install "
                        "'monopod[train]'")
    pytest.importorskip("stable_baselines3", reason="needs the training extra: pip install "
                        "'monopod[train]'")

from monopod.cli import main  # noqa: E402
from monopod.learning.policy import load_policy  # noqa: E402
from monopod.learning.train import TrainConfig, read_log, train  # noqa: E402

SMOKE = dict(num_envs=4, n_steps=128, batch_size=256, n_epochs=2, max_episode_s=2.0,
             n_levels=4, curriculum_window=2, checkpoint_every=512, join="steps")


def test_ppo_smoke_training_checkpoints_resumes_and_exports(tmp_path):
    out = tmp_path / "ppo"
    res = train(TrainConfig(steps=1024, seed=3, out=str(out), gae_lambda=0.9, **SMOKE))
    assert res.steps >= 1024 and res.stopped_by == "steps"
    for f in ("checkpoint.zip", "state.json", "log.csv", "policy.npz", "curve.png"):
        assert (out / f).is_file(), f
    rows = read_log(out / "log.csv")
    assert [r["steps"] for r in rows] == [512.0, 1024.0]
    pol = load_policy(out / "policy.npz")
    assert pol.mode == "residual" and pol.meta["steps"] == res.steps and pol.meta["seed"] == 3
    assert pol.meta["join"] == "steps"  # the curriculum's grounds' join, in the policy

    # the exported network is the trained policy's deterministic action
    from stable_baselines3 import PPO

    model = PPO.load(str(out / "checkpoint.zip"), device="cpu")
    assert (model.gamma, model.gae_lambda) == (0.99, 0.9)  # the config's, per step
    st = json.loads((out / "state.json").read_text())
    assert st["config"]["join"] == "steps"
    mean, std = np.array(st["obs_mean"]), np.array(st["obs_std"])
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs = mean + std * rng.normal(size=12)
        a_sb3, _ = model.predict(((obs - mean) / std).astype(np.float32), deterministic=True)
        np.testing.assert_allclose(pol.act(obs), np.clip(a_sb3, -1, 1), atol=1e-5)

    # refusals: a second training into the same folder, a resume that changes the mode
    with pytest.raises(ParameterError) as e:
        train(TrainConfig(steps=2048, seed=3, out=str(out), **SMOKE))
    assert e.value.field == "out"
    with pytest.raises(ParameterError) as e:
        train(TrainConfig(steps=2048, seed=3, out=str(out), resume=True, mode="plain", **SMOKE))
    assert e.value.field == "mode"
    with pytest.raises(ParameterError) as e:  # another join: other grounds, refused
        train(TrainConfig(steps=2048, seed=3, out=str(out), resume=True,
                          **{**SMOKE, "join": "linear"}))
    assert e.value.field == "join" and "must match the training being resumed" in str(e.value)
    with pytest.raises(ParameterError) as e:  # (PPO's load would keep the stored lambda)
        train(TrainConfig(steps=2048, seed=3, out=str(out), resume=True, **SMOKE))
    assert e.value.field == "gae_lambda"

    # resume (as after a kill): continues from the checkpoint to the larger budget
    res2 = train(TrainConfig(steps=2048, seed=3, out=str(out), resume=True, gae_lambda=0.9,
                             **SMOKE))
    assert res2.steps >= 2048
    st2 = json.loads((out / "state.json").read_text())
    assert st2["sessions"] == 2 and st2["steps"] == res2.steps
    rows = read_log(out / "log.csv")
    assert [r["steps"] for r in rows] == [512.0, 1024.0, 1536.0, 2048.0]
    assert load_policy(out / "policy.npz").meta["steps"] == res2.steps


def test_a_warm_start_begins_as_its_source_and_trains_under_its_own_settings(tmp_path):
    """init_from: the new training's network and standardization are the source's last
    checkpoint (with a vanishing learning rate its exported policy acts as the source's; a
    fresh training's does not), its episodes its own; steps count from zero; the policy
    records where it started."""
    src = tmp_path / "a"
    train(TrainConfig(steps=1024, seed=3, out=str(src), mode="plain", **SMOKE))
    a = load_policy(src / "policy.npz")
    kw = dict(steps=1024, seed=5, mode="plain", learning_rate=1e-12,
              **{**SMOKE, "max_episode_s": 3.0})
    res = train(TrainConfig(out=str(tmp_path / "b"), init_from=str(src), **kw))
    b = load_policy(res.policy)
    fresh = load_policy(train(TrainConfig(out=str(tmp_path / "c"), **kw)).policy)
    st = json.loads((src / "state.json").read_text())
    mean, std = np.array(st["obs_mean"]), np.array(st["obs_std"])
    obs = mean + std * np.random.default_rng(1).normal(size=(20, 12))
    gap_b = max(np.abs(b.act(o) - a.act(o)).max() for o in obs)
    gap_fresh = max(np.abs(fresh.act(o) - a.act(o)).max() for o in obs)
    assert gap_b < 1e-6 < 0.01 < gap_fresh, (gap_b, gap_fresh)
    assert res.steps >= 1024 and b.meta["steps"] == res.steps  # counted from zero
    assert b.meta["init_from"]["folder"] == str(src) and b.meta["init_from"]["steps"] >= 1024
    assert b.meta["max_episode_s"] == 3.0
    state = json.loads((tmp_path / "b" / "state.json").read_text())
    np.testing.assert_array_equal(state["obs_mean"], st["obs_mean"])
    # a fine-tuning resumes (the source is not named again) and still says where it began
    res2 = train(TrainConfig(out=str(tmp_path / "b"), resume=True,
                             **{**kw, "steps": 2048}))
    assert res2.steps >= 2048
    assert load_policy(res2.policy).meta["init_from"]["folder"] == str(src)


def test_validation_keeps_the_best_policy_and_logs_every_check(tmp_path, capsys):
    """--validate-sigma-cm: every --validate-every steps (and at the end) the deterministic
    policy runs the fixed validation grounds; validate.csv has a row per check, and
    best_policy.npz is the best-scoring check's network, its meta saying the score; the
    score is the policy's own (validate() on best_policy.npz gives it back)."""
    from monopod.learning.train import validate

    out = tmp_path / "v"
    rc = main(["train", "--mode", "plain", "--steps", "2048", "--num-envs", "4",
               "--episode-s", "1", "--no-curriculum", "--validate-sigma-cm", "0",
               "--validate-seeds", "2", "--validate-s", "0.5", "--validate-every", "1000",
               "--out", str(out), "--no-progress"])
    assert rc == 0
    rows = read_log(out / "validate.csv")
    # 4 robots: the steps count by 4; the checks at the first step past each 1000, and the end
    assert [r["steps"] for r in rows] == [1000.0, 2000.0, 2048.0]
    assert all(r["grounds"] == 2 and 0 <= r["survived"] <= 2 for r in rows)
    best = max(rows, key=lambda r: (r["survived"], -r["steps"]))
    pol = load_policy(out / "best_policy.npz")
    assert pol.meta["steps"] == best["steps"] and pol.meta["validation"]["survived"] == \
        best["survived"]
    st = json.loads((out / "state.json").read_text())
    assert st["validation_best"]["steps"] == best["steps"]
    cfg = TrainConfig(steps=1000, mode="plain", validate_sigma_cm=0.0, validate_seeds=2,
                      validate_s=0.5)
    assert validate(pol, cfg) == best["survived"]
    assert "best validation" in capsys.readouterr().out
    # every check's policy is kept with its score: a soup's ingredients, whose scores the
    # greedy soup takes from their files when it validates on the same grounds
    kept = sorted((out / "validated").glob("steps-*.npz"))
    assert [load_policy(f).meta["steps"] for f in kept] == [r["steps"] for r in rows]
    assert [load_policy(f).meta["validation"]["survived"] for f in kept] == \
        [r["survived"] for r in rows]
    rc = main(["soup", str(out), "--out", str(tmp_path / "soup.npz"), "--greedy",
               "--validate-sigma-cm", "0", "--validate-seeds", "2", "--validate-s", "0.5",
               "--join", "linear"])
    text = capsys.readouterr().out
    assert "greedy soup of 3 policies" in text
    if rc == 0:  # an average scored at least as well as the best check
        soup = load_policy(tmp_path / "soup.npz")
        assert {i["steps"] for i in soup.meta["soup"]["ingredients"]} <= {
            r["steps"] for r in rows}
        assert validate(soup, cfg) == soup.meta["validation"]["survived"]
    else:
        assert rc == 1 and "wrote nothing" in text and not (tmp_path / "soup.npz").exists()


def test_the_best_validation_is_kept_not_the_last(tmp_path, monkeypatch):
    """With scores 1, 2, 0 at the three checks, best_policy.npz is the second check's
    network (not the last, not the first) and validate.csv flags the improvements."""
    import monopod.learning.train as tr

    scores = iter([1, 2, 0])
    monkeypatch.setattr(tr, "validate", lambda pol, cfg: next(scores))
    out = tmp_path / "w"
    train(TrainConfig(steps=2048, mode="plain", num_envs=4, max_episode_s=1.0, n_levels=0,
                      n_steps=128, batch_size=256, n_epochs=2, validate_sigma_cm=0.0,
                      validate_every=1000, out=str(out)))
    rows = read_log(out / "validate.csv")
    assert [(r["steps"], r["survived"], r["best"]) for r in rows] == [
        (1000.0, 1.0, 1.0), (2000.0, 2.0, 1.0), (2048.0, 0.0, 0.0)]
    pol = load_policy(out / "best_policy.npz")
    assert pol.meta["steps"] == 2000 and pol.meta["validation"]["survived"] == 2
    assert json.loads((out / "state.json").read_text())["validation_best"]["steps"] == 2000
    # a fine-tuning from the best check's model starts as best_policy.npz, not the last
    res = train(TrainConfig(steps=1024, mode="plain", num_envs=4, max_episode_s=1.0,
                            n_levels=0, n_steps=128, batch_size=256, n_epochs=2,
                            learning_rate=1e-12, init_from=str(out / "best_checkpoint.zip"),
                            out=str(tmp_path / "ft")))
    ft, last = load_policy(res.policy), load_policy(out / "policy.npz")
    st = json.loads((out / "state.json").read_text())
    obs = np.array(st["obs_mean"]) + np.array(st["obs_std"]) * np.random.default_rng(2).normal(
        size=(20, 12))
    assert max(np.abs(ft.act(o) - pol.act(o)).max() for o in obs) < 1e-6
    assert max(np.abs(last.act(o) - pol.act(o)).max() for o in obs) > 1e-4
    assert ft.meta["init_from"]["checkpoint"] == "best_checkpoint.zip"
    assert ft.meta["init_from"]["steps"] == 2000


def test_sac_plain_smoke_through_the_cli(tmp_path, capsys):
    out = tmp_path / "sac"
    rc = main(["train", "--algorithm", "sac", "--mode", "plain", "--steps", "1200",
               "--num-envs", "4", "--episode-s", "1", "--no-curriculum", "--out", str(out),
               "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "SAC plain, seed 0" in text and "wrote" in text
    pol = load_policy(out / "policy.npz")
    assert pol.mode == "plain" and pol.meta["algorithm"] == "sac"
    assert pol.net[1] == 1.0  # the squashed (tanh) mean of SAC's actor
    assert "monopod train --algorithm sac" in pol.meta["command"]
    assert pol.meta["join"] == "linear" and "--join linear" in pol.meta["command"]
    assert main(["train", "--join", "steps", "--no-curriculum", "--steps", "1000", "--out",
                 str(tmp_path / "moot")]) == 2  # a join without rough ground: refused
    assert "join" in capsys.readouterr().err and not (tmp_path / "moot").exists()


def test_a_residual_on_the_tuned_law_trains_records_its_levers_and_resumes(tmp_path, capsys):
    """--base tuned: the policy corrects the tuned law (the default file's scenario-5
    levers, recorded whole in the policy and the state); a resume under another tuned file
    is refused; a plain policy on the tuned law is refused before any work."""
    from dataclasses import asdict

    from monopod.control.tuned import DEFAULT_TUNED, tuned_preset

    out = tmp_path / "rt"
    argv = ["train", "--base", "tuned", "--steps", "1000", "--num-envs", "4", "--episode-s",
            "1", "--levels", "4", "--join", "steps", "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    assert f"PPO residual on the tuned law (file {DEFAULT_TUNED})" in capsys.readouterr().out
    pol = load_policy(out / "policy.npz")
    assert pol.base == "tuned" and pol.tuned == tuned_preset(scenario=5)
    assert pol.meta["tuned_file"] == DEFAULT_TUNED and "--base tuned" in pol.meta["command"]
    assert json.loads((out / "state.json").read_text())["config"]["tuned_levers"] == \
        json.loads(json.dumps(asdict(tuned_preset(scenario=5))))
    assert main([*argv[:3], "--steps", "2000", *argv[5:], "--resume",
                 "--tuned-file", "reach"]) == 2
    assert "tuned_levers" in capsys.readouterr().err
    assert main(["train", "--mode", "plain", "--base", "tuned", "--steps", "1000", "--out",
                 str(tmp_path / "no")]) == 2
    assert "base" in capsys.readouterr().err and not (tmp_path / "no").exists()


def test_a_policy_file_starts_a_fine_tuning_as_its_actor_the_critic_learning_first(tmp_path):
    """init_from a policy file (the shipped steps policy): the actor is the file's network
    and the standardization its own; while the critic learns alone (`critic_warmup` past
    the budget) the exported policy is the file's to float32 rounding, at a learning rate
    that moves a released actor; a mismatched shape or a file that is no policy is one
    ParameterError before any work."""
    from pathlib import Path

    from monopod.learning.policy import LearnedPolicy, shipped_policy_path
    from monopod.learning.train import _init_source

    shipped = load_policy(Path(str(shipped_policy_path("plain"))).with_name(
        "hopper_plain_steps.npz"))
    src = tmp_path / "older.npz"  # a file from before exports recorded their noise
    LearnedPolicy(shipped.net, {k: v for k, v in shipped.meta.items()
                                if k != "action_log_std"}).save(src)
    a = load_policy(src)
    kw = dict(steps=1024, seed=5, mode="plain", lookahead=8, learning_rate=3e-3,
              init_from=str(src), **SMOKE)
    # (held at another action rate: a plain actor's map does not depend on it, PPO's
    # discount and lambda are per step)
    held = load_policy(train(TrainConfig(out=str(tmp_path / "held"), critic_warmup=10**6,
                                         frame_skip=3, gamma=0.997, gae_lambda=0.985,
                                         **kw)).policy)
    moved = load_policy(train(TrainConfig(out=str(tmp_path / "moved"), critic_warmup=0,
                                          **kw)).policy)
    rng = np.random.default_rng(2)
    from monopod.learning.policy import net_parts

    _, mean, std, _ = net_parts(a.net)
    obs = mean + std * rng.normal(size=(30, mean.size))
    gap_held = max(np.abs(held.act(o) - a.act(o)).max() for o in obs)
    gap_moved = max(np.abs(moved.act(o) - a.act(o)).max() for o in obs)
    assert gap_held < 1e-5 < 1e-3 < gap_moved, (gap_held, gap_moved)
    np.testing.assert_array_equal(net_parts(held.net)[1], mean)  # the file's standardization
    assert held.meta["init_from"]["policy"] == str(src)
    assert held.meta["init_from"]["net_sha256"] == a.meta["net_sha256"]
    assert held.meta["init_from"]["critic_warmup"] == 10**6
    assert held.meta["frame_skip"] == 3 and a.meta["frame_skip"] == 10
    assert TrainConfig(steps=1000, init_from=str(src), mode="plain").critic_warmup == 500_000
    # the action noise: the file's training's where it says (every export now does), else 5 %
    assert a.meta.get("action_log_std") is None and held.meta["action_log_std"] == [-3.0, -3.0]
    assert moved.meta["action_log_std"] != [-3.0, -3.0]  # (released, PPO moves it)
    noisy = tmp_path / "noisy.npz"
    LearnedPolicy(a.net, {**a.meta, "action_log_std": [-2.0, -2.4]}).save(noisy)
    assert TrainConfig(steps=1000, init_from=str(noisy), mode="plain").log_std_init == -2.2
    assert TrainConfig(steps=1000, init_from=str(noisy), mode="plain",
                       log_std_init=-1.0).log_std_init == -1.0
    # refusals, before any work
    for bad, field in (({"lookahead": 4}, "lookahead"), ({"hidden": (32, 32)}, "hidden"),
                       ({"mode": "residual"}, "mode"), ({"algorithm": "sac"}, "algorithm"),
                       ({"gae_lambda": 1.5}, "gae_lambda")):
        with pytest.raises(ParameterError) as e:
            _init_source(TrainConfig(**{**kw, "out": str(tmp_path / "x"), **bad}))
        assert e.value.field == field, (bad, e.value.field)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a policy")
    with pytest.raises(ParameterError) as e:
        _init_source(TrainConfig(**{**kw, "out": str(tmp_path / "x"), "init_from": str(junk)}))
    assert e.value.field == "init_from" and "not a readable policy file" in str(e.value)
    import json as _json  # a file whose network does not match its recorded hash: corrupt
    with np.load(src, allow_pickle=False) as z:
        meta = {**_json.loads(str(z["meta"])), "net_sha256": "0" * 64}
        np.savez(tmp_path / "corrupt.npz", net=z["net"], meta=np.array(_json.dumps(meta)))
    with pytest.raises(ParameterError) as e:
        _init_source(TrainConfig(**{**kw, "out": str(tmp_path / "x"),
                                    "init_from": str(tmp_path / "corrupt.npz")}))
    assert e.value.field == "init_from" and "net_sha256" in str(e.value)


def test_an_anchored_fine_tuning_stays_near_the_actor_it_started_from(tmp_path, capsys):
    """`anchor`: a fine-tuning from the shipped steps policy, its actor released at once at a
    learning rate that moves it, ends far nearer the file with the pull than without it; the
    starting actor is kept as OUT/anchor.npz (the file's network) and a resume pulls toward
    it again; an anchor without a warm start to pull toward, or on SAC, is refused naming
    the field before any work."""
    from pathlib import Path

    from monopod.learning.policy import net_parts, shipped_policy_path

    src = Path(str(shipped_policy_path("plain"))).with_name("hopper_plain_steps.npz")
    a = load_policy(src)
    kw = dict(steps=2048, seed=5, mode="plain", lookahead=8, learning_rate=1e-3,
              critic_warmup=0, init_from=str(src), **SMOKE)
    _, mean, std, _ = net_parts(a.net)
    obs = mean + std * np.random.default_rng(2).normal(size=(30, mean.size))

    def gap(p):
        return max(np.abs(p.act(o) - a.act(o)).max() for o in obs)

    free = gap(load_policy(train(TrainConfig(out=str(tmp_path / "free"), **kw)).policy))
    res = train(TrainConfig(out=str(tmp_path / "anchored"), anchor=10.0, **kw))
    anchored = gap(load_policy(res.policy))
    assert anchored < 0.5 * free, (anchored, free)
    start = load_policy(res.out / "anchor.npz")
    assert gap(start) < 1e-5  # the file's actor (float32 rounding)
    more = {**kw, "init_from": None, "resume": True, "steps": 3072}
    train(TrainConfig(out=str(res.out), anchor=10.0, **more))
    assert gap(load_policy(res.out / "policy.npz")) < 0.5 * free
    with pytest.raises(ParameterError) as e:  # the anchor is the training's: a resume keeps it
        train(TrainConfig(out=str(res.out), **{**more, "steps": 4096}))
    assert e.value.field == "anchor"
    for bad in ({"init_from": None}, {"algorithm": "sac", "mode": "plain"}):
        with pytest.raises(ParameterError) as e:
            TrainConfig(**{**kw, "out": str(tmp_path / "x"), "anchor": 1.0, **bad})
        assert e.value.field == "anchor"
    with pytest.raises(SystemExit):
        main(["train", "--mode", "plain", "--steps", "1000", "--anchor", "-1", "--out",
              str(tmp_path / "neg")])
    assert "--anchor" in capsys.readouterr().err and not (tmp_path / "neg").exists()
