"""The tuned controller (issue 17, item 3): the paper's law stays bit-identical inside it,
each lever does what its name says, and the tuned file is validated field by field."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from monopod.control.scenarios import run_scenario
from monopod.control.tuned import (
    TunedConfig,
    lever_alone,
    load_tuned,
    packaged_tuned_path,
    save_tuned,
    tuned_preset,
)
from monopod.errors import ParameterError
from monopod.params import RobotParams
from monopod.terrain import Terrain


def test_all_levers_off_is_the_paper_law_bit_for_bit():
    a = run_scenario(5, duration_s=1.5)
    b = run_scenario(5, duration_s=1.5, controller="tuned", tuned=TunedConfig())
    assert np.array_equal(a.result.log, b.result.log)
    assert np.array_equal(a.result.ev_t, b.result.ev_t)


def test_the_paper_default_is_unchanged_by_the_choice():
    a = run_scenario(4, duration_s=1.0)
    b = run_scenario(4, duration_s=1.0, controller="paper")
    assert np.array_equal(a.result.log, b.result.log)


def test_bad_controller_choices_are_one_line_before_any_run():
    with pytest.raises(ParameterError, match="controller"):
        run_scenario(5, duration_s=1.0, controller="learnt")
    with pytest.raises(ParameterError, match="scenarios 4 and 5"):
        run_scenario(3, duration_s=1.0, controller="tuned")
    with pytest.raises(ParameterError, match="tuned"):
        run_scenario(5, duration_s=1.0, tuned=TunedConfig())
    with pytest.raises(ParameterError, match="retract_deg_s"):
        TunedConfig(retract_deg_s=1e4)
    with pytest.raises(ParameterError, match="not a tuned-controller lever"):
        TunedConfig().replace(gain=1.0)


def test_thrust_acts_only_in_the_push_off_and_on_the_apex_error():
    lev = TunedConfig(thrust_n_per_cm=3.0, thrust_max_n=10.0)
    run = run_scenario(5, duration_s=3.0, controller="tuned", tuned=lev)
    assert not run.result.failed
    d = run.decisions()
    extra = d["lever_cmd"][:, 1]
    res = run.result
    on = np.abs(extra) > 0
    assert np.any(on)
    # only in stance while the leg extends, never past the clip
    from monopod.control.paper import phase_seen

    assert np.all(phase_seen(res)[on] == 1)
    assert np.all(res.qd[on, 4] > 0)
    f = res.params.units.factor("force")
    cm = res.params.units.factor("length_cm")
    assert np.max(np.abs(extra)) * f <= 10.0 + 1e-9
    # the force is the gain times the apex-height error it was computed from
    k = np.flatnonzero(on & (np.abs(extra) * f < 9.99))
    assert k.size
    np.testing.assert_allclose(extra[k] * f, 3.0 * d["h_err"][k] * cm, rtol=1e-9)


def test_retraction_steepens_a_late_landing():
    """Ground 2 cm lower than the gait expects: the foot lands late, and with retraction the
    leg is more upright (smaller |gamma|) at that touch-down than without."""

    def first_td(lev):
        run = run_scenario(5, duration_s=0.6, controller="tuned", tuned=lev,
                           terrain=_DropAhead(-2.0))
        z = run.result.events("touchdown")[0]["z"]
        return abs(z[2] + z[3]), run.result.events("touchdown")[0]["t_s"]

    g0, t0 = first_td(TunedConfig())
    g1, t1 = first_td(TunedConfig(retract_deg_s=200.0))
    _, t_flat = (lambda r: (None, r.result.events("touchdown")[0]["t_s"]))(
        run_scenario(5, duration_s=0.6))
    assert t0 > t_flat + 0.01  # the lower ground is met late
    assert g1 < g0 - math.radians(1.0)


class _DropAhead(Terrain):
    """Flat at 0 under the start, `cm` lower from 1 cm ahead of it on (a test profile)."""

    def __init__(self, cm: float) -> None:
        h = cm / RobotParams.reference().units.factor("length_cm")
        self.xs = np.array([0.045, 0.055])
        self.zs = np.array([0.0, h])
        self.tan_slope = 0.0

    def to_dict(self) -> dict:
        return {"kind": "test-drop", "xs": self.xs.tolist(), "zs": self.zs.tolist()}

    def describe(self) -> str:
        return "test drop"


def test_the_tuned_file_round_trips_and_is_validated(tmp_path):
    lev = {4: TunedConfig(retract_deg_s=50.0), 5: TunedConfig(stance_settle=0.8,
                                                              estimator=True)}
    p = save_tuned(tmp_path / "t.json", lev, provenance={"test": True})
    got, doc = load_tuned(p)
    assert got == lev and doc["provenance"] == {"test": True}
    assert tuned_preset(p, scenario=4) == lev[4]
    bad = tmp_path / "bad.json"

    def damaged(edit):
        d = json.loads(p.read_text())
        edit(d)
        bad.write_text(json.dumps(d))
        return bad

    bad.write_text("{not json")
    with pytest.raises(ParameterError, match="not valid JSON"):
        load_tuned(bad)
    with pytest.raises(ParameterError, match="robot_physics_hash.*other robot parameters"):
        load_tuned(damaged(lambda d: d.update(robot_physics_hash="0" * 16)))
    other = RobotParams.reference().replace(k_l=RobotParams.reference().k_l * 1.1)
    with pytest.raises(ParameterError, match="robot_physics_hash"):
        load_tuned(p, robot=other)
    with pytest.raises(ParameterError, match=r"scenarios\.5\.stance_settle"):
        load_tuned(damaged(lambda d: d["scenarios"]["5"].update(stance_settle=7.0)))
    with pytest.raises(ParameterError, match=r"scenarios\.4\.stance_settle.*number"):
        load_tuned(damaged(lambda d: d["scenarios"]["4"].update(stance_settle="fast")))
    with pytest.raises(ParameterError, match=r"scenarios\.4\.gain"):
        load_tuned(damaged(lambda d: d["scenarios"]["4"].update(gain=1)))
    with pytest.raises(ParameterError, match=r"scenarios\.5\.estimator.*true or false"):
        load_tuned(damaged(lambda d: d["scenarios"]["5"].update(estimator=1)))
    with pytest.raises(ParameterError, match="^scenarios"):
        load_tuned(damaged(lambda d: d["scenarios"].pop("4")))
    with pytest.raises(ParameterError, match="^format"):
        load_tuned(damaged(lambda d: d.update(format="monopod-gait")))
    with pytest.raises(ParameterError, match="^version"):
        load_tuned(damaged(lambda d: d.update(version=99)))
    with pytest.raises(ParameterError, match="--tuned-file"):
        tuned_preset(tmp_path / "absent.json")


def test_the_packaged_preset_loads_and_names_its_levers():
    lev = tuned_preset(scenario=5)
    assert packaged_tuned_path().is_file()
    assert isinstance(lev, TunedConfig)
    for name in ("bandwidth", "thrust", "retraction", "estimator"):
        alone = lever_alone(lev, name)
        assert set(alone.levers_on()) <= set(lev.levers_on())


def test_the_environment_offers_the_same_choice():
    gym = pytest.importorskip("gymnasium")
    import monopod.envs  # noqa: F401 - registers the environment
    from monopod.envs.policies import paper_policy, tuned_policy

    acts = []
    for make in (paper_policy, lambda e: tuned_policy(e, tuned=TunedConfig())):
        env = gym.make("monopod/Hopper-v0", frame_skip=1)
        pol = make(env)
        obs, _ = env.reset(seed=0)
        seq = []
        for _ in range(400):
            a = pol(obs)
            seq.append(a)
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        acts.append(np.array(seq))
    assert len(acts[0]) == 400 and np.array_equal(acts[0], acts[1])
    with pytest.raises(ParameterError, match="controller"):
        paper_policy(gym.make("monopod/Hopper-v0"), controller="learnt")


def test_a_sweep_run_of_the_tuned_controller_is_keyed_by_its_levers(tmp_path, monkeypatch):
    """A study resumes rows by run id: a tuned run's id follows the preset's levers (another
    tuned file is another run), while the paper's runs keep theirs."""
    from monopod.control.tuned import TUNED_ENV, TunedConfig
    from monopod.experiments.space import run_id, validate_point

    tuned = validate_point({"scenario": 5, "controller": "tuned", "duration_s": 5.0})
    paper = validate_point({"scenario": 5, "duration_s": 5.0})
    before = run_id(tuned), run_id(paper)
    p = save_tuned(tmp_path / "other.json", {4: TunedConfig(), 5: TunedConfig(
        stance_settle=0.3)})
    monkeypatch.setenv(TUNED_ENV, str(p))
    assert run_id(tuned) != before[0]
    assert run_id(paper) == before[1]


def _foot_x_after_liftoff(run, after_s: float) -> tuple[float, float]:
    """(foot x at the first lift-off, foot x `after_s` later) [l0], from the logged ticks."""
    from monopod.model import Monopod

    res = run.result
    m = Monopod(res.params)
    dt = after_s / res.params.units.time_s
    lo, td = res.event_times("liftoff"), res.event_times("touchdown")
    # the first lift-off into a real flight (a touch-down's rebound lands within a tick)
    t_lo = next(t for t in lo if not np.any((td > t) & (td < t + dt)))
    k0 = np.searchsorted(res.t, t_lo)
    k1 = np.searchsorted(res.t, t_lo + dt)
    return float(m.foot(res.q[k0])[0]), float(m.foot(res.q[k1])[0])


def test_liftoff_hold_keeps_the_foot_over_its_foothold_early_in_the_flight():
    """The paper's swing moves the foot forward 0.6 cm in the first 40 ms of a flight (a
    riser that close ahead is struck); held, the foot stays above the point it left within
    1.5 mm, and the flight after the release still lands where Raibert's law puts it
    (the run goes on hopping)."""
    cm = RobotParams.reference().units.factor("length_cm")
    paper = run_scenario(5, duration_s=2.0)
    held = run_scenario(5, duration_s=2.0, controller="tuned",
                        tuned=TunedConfig(liftoff_hold_ms=40.0))
    x0, x1 = _foot_x_after_liftoff(paper, 0.04)
    h0, h1 = _foot_x_after_liftoff(held, 0.04)
    assert (x1 - x0) * cm > 0.4
    assert abs(h1 - h0) * cm < 0.125
    assert abs(h1 - h0) < 0.25 * (x1 - x0)
    assert not held.result.failed
    assert held.result.summary()["strides"] >= 4
    # off at 0 ms: the paper's behaviour bit for bit
    off = run_scenario(5, duration_s=1.0, controller="tuned",
                       tuned=TunedConfig(liftoff_lift_cm=1.0))
    assert np.array_equal(off.result.log, run_scenario(5, duration_s=1.0).result.log)


class _Profile(Terrain):
    """A test profile: piecewise linear through (xs, zs) [cm], flat outside."""

    def __init__(self, xs_cm, zs_cm) -> None:
        cm = RobotParams.reference().units.factor("length_cm")
        self.xs = np.asarray(xs_cm, float) / cm
        self.zs = np.asarray(zs_cm, float) / cm
        self.tan_slope = 0.0

    def to_dict(self) -> dict:
        return {"kind": "test-profile", "xs": self.xs.tolist(), "zs": self.zs.tolist()}

    def describe(self) -> str:
        return "test profile"


def _touchdowns(run) -> list[tuple[float, float, float]]:
    """(t [s], foot x [cm], |n_x|) of every touch-down: |n_x| near 1 is a riser struck."""
    cm = run.result.params.units.factor("length_cm")
    return [(e["t_s"], e["info"][0] * cm, abs(e["info"][2]))
            for e in run.result.events("touchdown")]


def test_the_perceptive_foothold_steps_away_from_a_riser():
    """The paper's first landing is at 3.30 cm: a 1 cm step up at 3.40 cm puts it 1 mm
    before the riser, which the foot strikes at the next lift-off. With the foothold lever
    (margin 0.5 cm) the landing moves off the riser by at least the margin, on a level
    face, and no riser is struck in the first second."""
    ter = _Profile([3.40, 3.41], [0.0, 1.0])
    paper = _touchdowns(run_scenario(5, terrain=ter, duration_s=1.0))
    assert abs(paper[0][1] - 3.30) < 0.02
    assert any(nx > 0.9 for _, _, nx in paper)  # the riser struck
    held = run_scenario(5, terrain=ter, duration_s=1.0, controller="tuned",
                        tuned=TunedConfig(foothold_margin_cm=0.5))
    tds = _touchdowns(held)
    assert not held.result.failed
    assert tds[0][1] < 3.40 - 0.5 + 0.02 or tds[0][1] > 3.41 + 0.5 - 0.02
    assert all(nx < 1e-6 for _, _, nx in tds)


def test_the_perceptive_liftoff_clears_a_wall_just_ahead():
    """A 2 cm wall 3 mm ahead of the first foothold: the paper's swing strikes it after
    the lift-off; holding the foot until it is 0.5 cm above the ground ahead, it does not,
    and the next landing is on the wall's top."""
    ter = _Profile([3.60, 3.61], [0.0, 2.0])
    paper = _touchdowns(run_scenario(5, terrain=ter, duration_s=1.0))
    assert any(nx > 0.9 for _, _, nx in paper)
    run = run_scenario(5, terrain=ter, duration_s=1.0, controller="tuned",
                       tuned=TunedConfig(liftoff_clear_cm=0.5))
    tds = _touchdowns(run)
    assert all(nx < 1e-6 for _, _, nx in tds)
    later = [x for t, x, _ in tds if t > 0.2]
    assert later and later[0] > 3.61
    # held until the foot is the clearance above the wall: 2.5 cm up, still over its foothold
    # (a hold that ends at 0.5 cm above the ground behind has it 6 mm forward by then)
    from monopod.model import Monopod

    res = run.result
    m = Monopod(res.params)
    cm = res.params.units.factor("length_cm")
    lo, td = res.event_times("liftoff"), res.event_times("touchdown")
    tick = 1e-3 / res.params.units.time_s
    t_lo = next(t for t in lo if not np.any((td > t) & (td < t + 10 * tick)))  # (no rebound)
    k0 = np.searchsorted(res.t, t_lo)
    f0 = m.foot(res.q[k0])
    k = next(k for k in range(k0, res.t.size) if (m.foot(res.q[k])[1] - f0[1]) * cm >= 2.5)
    assert abs(m.foot(res.q[k])[0] - f0[0]) * cm < 0.2


def test_the_terrain_helpers_of_the_perceptive_levers():
    from monopod.control.tuned import (
        Foothold,
        highest_in,
        predicted_touchdown,
        safe_foothold,
        steepest_in,
    )
    from monopod.simulator.layout import Ground

    xs, zs = np.array([1.0, 1.001, 2.0]), np.array([0.0, 0.1, 0.1])
    assert steepest_in(0.0, 0.9, xs, zs, 0.0) == 0.0
    assert steepest_in(0.9, 1.1, xs, zs, 0.0) == pytest.approx(100.0)
    assert highest_in(0.0, 0.99, xs, zs, 0.0) == 0.0
    assert highest_in(0.0, 1.5, xs, zs, 0.0) == pytest.approx(0.1)
    # safe: unchanged; next to the riser: the nearest point at least the margin away
    rule, ground = Foothold(0.05, 0.5, 0.0, 1.0), Ground(xs, zs, 0.0)
    assert safe_foothold(0.5, rule, 0.3, 0.0, ground) == 0.5
    x = safe_foothold(0.99, rule, 0.3, 0.0, ground)
    assert abs(x - 0.95) < 1.0 / 290 or abs(x - 1.051) < 1.0 / 290
    assert safe_foothold(0.99, rule, 0.3, 1.0, ground) > 1.0
    # flat ground: the ballistic fall of the hip to leg * cos(gamma) above the ground
    x0, y0, vx, vy, g, leg = 0.0, 1.2, 0.1, 0.05, 0.1, 1.05
    xf = predicted_touchdown(x0, y0, vx, vy, g, leg, Ground(np.zeros(1), np.zeros(1), 0.0))
    t = vy + math.sqrt(vy * vy + 2.0 * (y0 - leg * math.cos(g)))
    assert xf == pytest.approx(x0 + vx * t + leg * math.sin(g), rel=1e-12)
