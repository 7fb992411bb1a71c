"""The weight average of fine-tuned policies (`monopod.learning.soup`, `monopod soup`): the
average is the mean of the weights, its file records its ingredients and loads back;
policies that are not fine-tunings of one network are refused by name before any run; the
greedy soup keeps an ingredient only when the average with it does not score worse."""

from __future__ import annotations

import numpy as np
import pytest

from monopod.cli import main
from monopod.errors import ParameterError
from monopod.learning.policy import FORMAT, LearnedPolicy, load_policy, net_array
from monopod.learning.soup import average_policies, greedy_soup

SIZES = [12, 8, 2]


def _meta(**kw):
    m = {"format": FORMAT, "mode": "plain", "frame_skip": 10, "obs_size": 12,
         "speed_cm_s": 14.5, "algorithm": "ppo", "seed": 0, "steps": 1000,
         "command": "test", "hidden": [8]}
    m.update(kw)
    return m


def _layers(rng):
    return [(rng.normal(size=(o, i)), rng.normal(size=o))
            for i, o in zip(SIZES, SIZES[1:], strict=False)]


def _policy(seed, mean=None, std=None, path=None, **meta):
    rng = np.random.default_rng(seed)
    mean = np.full(12, 0.5) if mean is None else mean
    std = np.full(12, 2.0) if std is None else std
    return LearnedPolicy(net_array(_layers(rng), mean, std), _meta(steps=1000 * (seed + 1),
                                                                     **meta), path=path)


def test_the_soup_is_the_mean_of_the_weights_and_records_its_ingredients(tmp_path):
    a, b, c = _policy(0, path="a.npz"), _policy(1, path="b.npz"), _policy(2, path="c.npz")
    s = average_policies([a, b, c], command="monopod soup a b c")
    np.testing.assert_allclose(s.net, (a.net + b.net + c.net) / 3, rtol=0, atol=1e-15)
    h = 3 + 2 + 24  # layers, squash flag, 3 sizes; the observation's mean and std
    assert np.array_equal(s.net[:h], a.net[:h])
    ing = s.meta["soup"]["ingredients"]
    assert [i["file"] for i in ing] == ["a.npz", "b.npz", "c.npz"]
    assert [i["steps"] for i in ing] == [1000, 2000, 3000]
    assert [i["net_sha256"] for i in ing] == [p.meta["net_sha256"] for p in (a, b, c)]
    assert "steps" not in s.meta and s.meta["command"] == "monopod soup a b c"
    back = load_policy(s.save(tmp_path / "s.npz"))
    assert np.array_equal(back.net, s.net) and back.meta["soup"] == s.meta["soup"]
    # the average of one network with itself is that network, action for action
    same = average_policies([a, _policy(0)])
    x = np.random.default_rng(5).normal(size=(10, 12))
    assert all(np.array_equal(same.act(o), a.act(o)) for o in x)
    # and of two different ones, a different network
    assert max(np.abs(average_policies([a, b]).act(o) - a.act(o)).max() for o in x) > 1e-3


@pytest.mark.parametrize("other, field", [
    (dict(mean=np.zeros(12)), "net"),            # another observation standardization
    (dict(std=np.ones(12)), "net"),
    (dict(frame_skip=5), "meta.frame_skip"),     # another action period
    (dict(speed_cm_s=9.0), "meta.speed_cm_s"),
    (dict(physics_hash="another robot"), "meta.physics_hash"),
])
def test_policies_of_different_networks_are_refused_by_name(other, field):
    with pytest.raises(ParameterError, match=field):
        average_policies([_policy(0), _policy(1, path="b.npz", **other)])
    with pytest.raises(ParameterError, match="at least 2"):
        average_policies([_policy(0)])


def test_the_greedy_soup_keeps_an_ingredient_only_if_the_average_does_not_score_worse():
    """Score: closeness of the first output weight to 0.3. The best ingredient starts the
    soup; one that pulls the average away from 0.3 is left out; one that keeps it as good or
    better is kept (the paper's >=)."""
    pols = [_policy(k) for k in range(4)]
    w0 = 3 + 2 + 24  # the first weight of the first layer
    for k, w in enumerate((0.3, 0.9, 0.3, -0.3)):
        pols[k].net[w0] = w

    def score(p):
        return -round(abs(p.net[w0] - 0.3), 9)

    chosen, best, own = greedy_soup(pols, score)
    assert own == [0.0, -0.6, 0.0, -0.6]
    # order by own score: 0, 2 (tie kept in the given order), then 1, 3; 2 keeps the
    # average at 0.3 (kept), 1 moves it to 0.5 (left out), 3 to 0.1 (left out)
    assert chosen == [0, 2] and best == 0.0


def test_monopod_soup_refuses_bad_input_before_any_run(tmp_path, capsys):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    _policy(0).save(a)
    _policy(1, mean=np.zeros(12)).save(b)
    assert main(["soup", str(a), "--out", str(tmp_path / "s.npz")]) == 2
    assert "at least 2" in capsys.readouterr().err
    assert main(["soup", str(a), str(b), "--out", str(tmp_path / "s.npz")]) == 2
    assert "only fine-tunings of one network" in capsys.readouterr().err
    assert main(["soup", str(a), str(a), "--greedy", "--out", str(tmp_path / "s.npz")]) == 2
    assert "--validate-sigma-cm" in capsys.readouterr().err
    (tmp_path / "run").mkdir()
    assert main(["soup", str(tmp_path / "run"), str(a), "--out", str(tmp_path / "s.npz")]) == 2
    assert "without validated policies" in capsys.readouterr().err
    assert main(["soup", str(a), str(a), "--out", str(tmp_path / "s.txt")]) == 2
    assert "--out" in capsys.readouterr().err
    assert not (tmp_path / "s.npz").exists() and not (tmp_path / "s.txt").exists()
    # a good pair: written, recorded
    c = tmp_path / "c.npz"
    _policy(2).save(c)
    assert main(["soup", str(a), str(c), "--out", str(tmp_path / "s.npz")]) == 0
    assert "average of 2" in capsys.readouterr().out
    assert [i["file"] for i in load_policy(tmp_path / "s.npz").meta["soup"]["ingredients"]] \
        == [str(a), str(c)]


def test_monopod_soup_top_keeps_the_best_validated_and_records_the_soups_score(tmp_path,
                                                                              capsys):
    """--top K scores every ingredient on the validation grounds and averages the K best
    (ties in the given order); the soup's own score on the same grounds lands in its meta."""
    files = []
    for k in range(3):
        files.append(tmp_path / f"p{k}.npz")
        _policy(k).save(files[-1])
    out = tmp_path / "top.npz"
    assert main(["soup", *map(str, files), "--top", "2", "--validate-sigma-cm", "0",
                 "--validate-seeds", "1", "--validate-s", "0.2", "--join", "linear",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "the 2 best of 3" in text and "the average of 2 survives" in text
    soup = load_policy(out)
    assert len(soup.meta["soup"]["ingredients"]) == 2
    v = soup.meta["validation"]
    assert v["seeds"] == [100, 100] and v["duration_s"] == 0.2 and v["survived"] in (0, 1)
