"""The tuned controller (issue 17, item 3): the paper's law stays bit-identical inside it,
each lever does what its name says, and the tuned file is validated field by field."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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
from monopod.scenarios import run_scenario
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


def test_levers_that_add_torques_need_a_force_level_actuation():
    """Every lever that adds a torque or force to the law's command (the blind ones and each
    map-reading one) is refused, naming the actuation, under a motor-level actuation; a
    lever that only changes the law's own gains is not."""
    torque_levers = [{"thrust_n_per_cm": 1.0}, {"retract_deg_s": 10.0},
                     {"retract_late_deg_s": 10.0}, {"liftoff_hold_ms": 10.0},
                     {"foothold_margin_cm": 0.5}, {"liftoff_clear_cm": 0.5},
                     {"swing_clear_cm": 1.0}, {"reach_cm": 2.0}, {"thrust_ahead_n_per_cm": 3.0}]
    for kw in torque_levers:
        with pytest.raises(ParameterError, match="actuation"):
            run_scenario(5, duration_s=0.1, controller="tuned", tuned=TunedConfig(**kw),
                         actuation="motor")
    run = run_scenario(5, duration_s=0.1, controller="tuned",
                       tuned=TunedConfig(stance_settle=0.6), actuation="motor")
    assert not run.result.failed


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


def _first_stance(result) -> np.ndarray:
    """The ticks (a mask) inside the first stance longer than 50 ms (a touch-down can
    bounce off within a tick before the foot settles)."""
    t_s = result.t * result.params.units.time_s
    los = [e["t_s"] for e in result.events("liftoff")]
    for e in result.events("touchdown"):
        lo = next((t for t in los if t > e["t_s"]), math.inf)
        if lo - e["t_s"] > 0.05:
            return (t_s > e["t_s"] + 1e-3) & (t_s < lo - 1e-3)
    raise AssertionError("no stance longer than 50 ms")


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


def test_the_foothold_rate_bounds_how_fast_the_hip_offset_moves():
    """foothold_rate_deg_s: the foothold's hip offset (the lever's only torque here: the
    flight PD's gain times the offset) changes by at most the rate per control tick, where
    unbounded it jumps (the target turns off the riser in one tick); the landing still
    moves off the riser. Refused out of range; one of the foothold lever's fields."""
    from monopod.control.paper import phase_seen
    from monopod.control.tuned import P_DT, P_FHRATE, P_KPF, replay_tuned

    ter = _Profile([3.40, 3.41], [0.0, 1.0])
    free = run_scenario(5, terrain=ter, duration_s=1.0, controller="tuned",
                        tuned=TunedConfig(foothold_margin_cm=0.5))
    slow = run_scenario(5, terrain=ter, duration_s=1.0, controller="tuned",
                        tuned=TunedConfig(foothold_margin_cm=0.5, foothold_rate_deg_s=50.0))
    prm = slow.controller.params
    step = abs(prm[P_KPF]) * prm[P_FHRATE] * prm[P_DT]  # the torque's largest step a tick
    assert np.isclose(prm[P_FHRATE] * prm[P_DT], math.radians(50.0) * 1e-3)
    jumps = {}
    for name, run in (("free", free), ("slow", slow)):
        hip = replay_tuned(run.controller, run.result)["lever_cmd"][:, 0]
        flight = phase_seen(run.result) == 0  # (a stance's offset is none)
        both = flight[1:] & flight[:-1]
        jumps[name] = np.abs(np.diff(hip))[both].max()
        if name == "slow":  # each flight's offset starts from none, not the last flight's
            first = np.flatnonzero(flight[1:] & ~flight[:-1]) + 1
            assert first.size >= 2 and np.abs(hip[first]).max() <= step * (1 + 1e-9)
            assert np.abs(hip[flight]).max() > 5.0 * step  # (the offset did move off zero)
    assert jumps["free"] > 5.0 * step
    assert jumps["slow"] <= step * (1 + 1e-9)
    tds = _touchdowns(slow)
    assert not slow.result.failed
    assert tds[0][1] < 3.40 - 0.5 + 0.02 or tds[0][1] > 3.41 + 0.5 - 0.02
    with pytest.raises(ParameterError, match="foothold_rate_deg_s"):
        TunedConfig(foothold_rate_deg_s=-1.0)
    lev = TunedConfig(foothold_margin_cm=0.5, foothold_rate_deg_s=200.0)
    assert "foothold_rate_deg_s" in lev.levers_on()
    assert lever_alone(lev, "foothold") == lev


def test_the_perception_period_holds_the_foothold_between_its_reads():
    """perception_ms: the map-reading levers read the map at a flight's first tick and every
    period after it, their answers held between reads. A 1 cm step up 1 mm past the paper's
    third landing (13.39 cm on flat ground): at 4 ms the foothold's hip offset (the only
    lever here; faded in over the first 0.3 of the fall, so whole in each flight's second
    half) changes only at the reads counted from that flight's first tick, where read every
    tick it drifts tick to tick; the landing still moves off the riser. 1 ms is every tick
    (the default); refused out of range."""
    from monopod.control.paper import phase_seen
    from monopod.control.tuned import P_PLAN, replay_tuned

    ter = _Profile([13.49, 13.50], [0.0, 1.0])
    moved_between_reads = {}
    for ms in (1.0, 4.0):
        run = run_scenario(5, terrain=ter, duration_s=1.5, controller="tuned",
                           tuned=TunedConfig(foothold_margin_cm=0.5, perception_ms=ms))
        assert run.controller.params[P_PLAN] == ms
        hip = replay_tuned(run.controller, run.result)["lever_cmd"][:, 0]
        flight = np.concatenate([[False], phase_seen(run.result) == 0, [False]])
        starts = np.flatnonzero(flight[1:] & ~flight[:-1])
        ends = np.flatnonzero(~flight[1:] & flight[:-1])
        assert starts.size >= 4
        moved = 0
        for f0, f1 in zip(starts, ends, strict=True):
            for j in range((f0 + f1) // 2 + 1, f1):
                moved += (j - f0) % 4 != 0 and hip[j] != hip[j - 1]
        moved_between_reads[ms] = moved
        assert np.abs(hip[starts[2]:ends[2]]).max() > 0.0  # (the third flight's shifted)
        assert not run.result.failed
        assert not any(13.49 - 0.3 < x < 13.50 + 0.3 or nx > 1e-6
                       for _, x, nx in _touchdowns(run))
    assert moved_between_reads[4.0] == 0 and moved_between_reads[1.0] >= 3, moved_between_reads
    for bad in (0.5, 60.0):
        with pytest.raises(ParameterError, match="perception_ms"):
            TunedConfig(perception_ms=bad)
    lev = TunedConfig(foothold_margin_cm=0.5, perception_ms=5.0)
    assert "perception_ms" in lev.levers_on()
    assert "perception_ms" not in TunedConfig(perception_ms=5.0).levers_on()  # (no map read)
    assert lever_alone(lev, "perception") == TunedConfig(perception_ms=5.0)


def test_the_flat_flight_bandwidth_softens_the_flight_only_over_level_ground(tmp_path):
    """flat_flight_settle: a stride that starts (a lift-off, or the start) with level ground
    from a stride behind the foot to two ahead (no face steeper than 1 deg, nothing 2 mm
    above the foothold) runs the law with this flight bandwidth, whose flight gains also
    answer the levers' offsets. On flat ground the run is bit for bit the levers' with
    flight_settle at that value; on a 2 deg slope bit for bit the levers' without it; on a
    ramp after level ground the strides on it are the levers' own. Validated; a tuned file
    keeps it (null: off)."""
    from monopod.control.tuned import S_SOFT, replay_tuned
    from monopod.terrain_spec import make_terrain

    lev = TunedConfig(retract_late_deg_s=60.0, liftoff_hold_ms=8.0)
    soft = lev.replace(flat_flight_settle=1.0)

    def run(cfg, ter, duration_s=3.0):
        return run_scenario(5, terrain=ter, duration_s=duration_s, controller="tuned",
                            tuned=cfg)

    # (2 deg down: the ground a stride behind is 1.8 mm up, within the rise; the slope
    # alone is what makes it not level)
    flat, slope = make_terrain("flat"), make_terrain("slope", slope_deg=-2.0)
    on_flat = run(soft, flat)
    assert np.array_equal(on_flat.result.q, run(lev.replace(flight_settle=1.0), flat).result.q)
    assert not np.array_equal(on_flat.result.q, run(lev, flat).result.q)
    assert np.array_equal(run(soft, slope).result.q, run(lev, slope).result.q)
    ramp = _Profile([40.0, 200.0], [0.0, 160.0 * math.tan(math.radians(3.0))])
    up = run(soft, ramp, duration_s=5.0)  # level for 40 cm, then 3 deg up
    assert not up.result.failed
    assert up.result.q[-1, 0] * up.result.params.units.factor("length_cm") > 60.0
    states = {name: replay_tuned(r.controller, r.result)["state"][S_SOFT]
              for name, r in (("flat", on_flat), ("ramp", up))}
    assert states == {"flat": 1.0, "ramp": 0.0}
    for bad in (0.0, 1.5, True):
        with pytest.raises(ParameterError, match="flat_flight_settle"):
            TunedConfig(flat_flight_settle=bad)
    assert "flat_flight_settle" in soft.levers_on() and soft.reads_terrain_map
    assert lever_alone(soft, "flat_bandwidth") == TunedConfig(flat_flight_settle=1.0)
    path = save_tuned(tmp_path / "t.json", {4: lev, 5: soft})
    assert load_tuned(path)[0] == {4: lev, 5: soft}


def test_the_level_motor_hold_stills_the_compressing_leg_only_over_level_ground(tmp_path):
    """level_motor_hold: over level ground the leg's motor stands still while the leg
    compresses in stance (its spring takes the landing) and in flight the motors hold the
    velocity that delivers the law's torque at each tick's start; the force loop's work
    there (the motor following the compressing spring within a tick and pushing back at the
    next) goes, and the stride costs less positive motor work. On a 2 deg slope the run is
    bit for bit the levers' without it. Validated; a tuned file keeps it (null: off)."""
    from monopod.simulator import core
    from monopod.terrain_spec import make_terrain

    # (the default file's scenario-5 levers: on the paper's law alone the stance's still
    # motor overrides the leg force its stance fit chose with the hip torque, and it
    # pitches over: rough-ground.md section 21)
    lev = tuned_preset(scenario=5).replace(level_motor_hold=None)
    hold = lev.replace(level_motor_hold="stride")

    def run(cfg, ter, duration_s=4.0):
        return run_scenario(5, terrain=ter, duration_s=duration_s, controller="tuned",
                            tuned=cfg)

    flat, slope = make_terrain("flat"), make_terrain("slope", slope_deg=-2.0)
    held, free = run(hold, flat), run(lev, flat)
    res = held.result
    assert not res.failed and res.meta["controller"]["actuation"] == "force-or-motor"
    assert held.summary["controller"]["actuation"] == "force-or-motor"  # (what the CLI prints)
    ph, qd, ud = np.asarray(res.phase), np.asarray(res.qd), np.asarray(res.ud)
    t_td = res.event_times("touchdown")[0]
    shortening = (ph == 1) & (qd[:, 4] < -1e-3) & (res.t > t_td + 0.01)
    assert shortening.sum() > 100
    assert np.abs(ud[shortening, 1]).max() < 1e-9  # the leg's motor stands still
    assert np.abs(np.asarray(free.result.ud)[shortening, 1]).max() > 1e-2  # (the loop's doesn't)

    def work_per_metre(r):
        z = r.result.final_state
        return (z[core.W_POS_A] + z[core.W_POS_L]) / (z[core.IQ] - r.result.q[0, 0])

    assert work_per_metre(held) < 0.95 * work_per_metre(free)
    # one tick of the law in a compressing stance over level ground: the command is the
    # still motor's force, asked held, and the observer is told that force, not the law's
    from monopod.control import tuned as T

    ctl = held.controller
    k = int(np.flatnonzero(shortening)[5])
    st = ctl.state.copy()
    st[T.S_INIT], st[T.S_LEVEL], st[T.S_PREV] = 1.0, 1.0, 1.0
    cmd = np.zeros(4)
    q, qdk, uk = res.q[k].copy(), res.qd[k].copy(), res.u[k].copy()
    T.tuned_step(res.t[k], q, qdk, uk, 1, ctl.params, st, cmd)
    a = res.params.array()
    still = a[core.P_KL] * (a[core.P_L0] + uk[1] - q[4]) - a[core.P_BL] * qdk[4]
    assert cmd[3] == 1.0 and cmd[1] == pytest.approx(still, rel=1e-12)
    assert st[T.S_TAUP + 1] == cmd[1]
    assert np.array_equal(run(hold, slope).result.q, run(lev, slope).result.q)
    for bad in ("swing", True, 1, ["stance"]):
        with pytest.raises(ParameterError, match="level_motor_hold"):
            TunedConfig(level_motor_hold=bad)
    with pytest.raises(ParameterError, match="actuation"):
        run_scenario(5, duration_s=0.1, controller="tuned", tuned=hold, actuation="force-ramp")
    assert "level_motor_hold" in hold.levers_on() and hold.reads_terrain_map
    assert lever_alone(hold, "motor_hold") == TunedConfig(level_motor_hold="stride")
    path = save_tuned(tmp_path / "t.json", {4: lev, 5: hold})
    assert load_tuned(path)[0] == {4: lev, 5: hold}


def test_the_flight_ends_hold_holds_the_motors_near_lift_off_and_touch_down_only():
    """level_motor_hold "stride-ends": the stance's hold, and in flight the motors held only
    on the FLIGHT_END_TICKS ticks after a lift-off and, past the apex, from that many ticks
    before the foot reaches the ground at its vertical velocity: about the whole flight's
    hold's work per metre at fewer integrator steps (rough-ground.md section 22)."""
    from monopod.control import tuned as T
    from monopod.simulator import core

    lev = tuned_preset(scenario=5).replace(level_motor_hold=None)
    runs = {h: run_scenario(5, duration_s=6.0, controller="tuned",
                            tuned=lev.replace(level_motor_hold=h))
            for h in ("stride", "stride-ends", None)}

    def work_per_metre(r):
        z = r.result.final_state
        return (z[core.W_POS_A] + z[core.W_POS_L]) / (z[core.IQ] - r.result.q[0, 0])

    w = {h: work_per_metre(r) for h, r in runs.items()}
    assert not any(r.result.failed for r in runs.values())
    assert w["stride-ends"] < 0.95 * w[None] and w["stride-ends"] < 1.02 * w["stride"], w
    steps = {h: r.result.meta["integrator"]["steps"] for h, r in runs.items()}
    assert steps["stride-ends"] < 0.9 * steps["stride"], steps
    # the law's asks, tick by tick, over one steady flight of the run
    run = runs["stride-ends"]
    res, ctl = run.result, run.controller
    ph = np.asarray(res.phase)
    lo = np.flatnonzero((ph[1:] == 0) & (ph[:-1] == 1)) + 1
    td = np.flatnonzero((ph[1:] == 1) & (ph[:-1] == 0)) + 1
    k0 = lo[3]
    k1 = td[td > k0][0]
    t_apex = res.event_times("apex")
    apex = t_apex[(t_apex > res.t[k0]) & (t_apex < res.t[k1])][0]
    asks = []
    for k in range(k0, k1):
        st = ctl.state.copy()
        st[T.S_INIT], st[T.S_LEVEL], st[T.S_PREV] = 1.0, 1.0, 0.0
        st[T.S_TLO] = res.t[k0]
        st[T.S_AFTER] = 1.0 if res.t[k] > apex else 0.0
        st[T.S_RISING] = 0.0 if res.t[k] > apex else 1.0
        cmd = np.zeros(4)
        T.tuned_step(res.t[k], res.q[k].copy(), res.qd[k].copy(), res.u[k].copy(), 0,
                     ctl.params, st, cmd)
        assert cmd[2] == cmd[3]
        asks.append(cmd[3])
    asks = np.array(asks)
    n = int(T.FLIGHT_END_TICKS)
    # (the n-th tick after the lift-off lies on the boundary: either)
    assert k1 - k0 > 100 and np.all(asks[:n] == 1.0)
    assert np.all(asks[n + 1:-2 * n] == 0.0)  # (the middle of the flight: the force loop)
    assert asks[-1] == 1.0 and 0 < asks[-2 * n:].sum() <= 2 * n  # (the touch-down's ticks)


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
    assert steepest_in(0.9, 1.1, xs, zs, 0.0, 0.2) == 0.0  # a riser lower than 0.2
    rule, ground = Foothold(0.05, 0.5, 0.0, 1.0, 0.0), Ground(xs, zs, 0.0)
    assert safe_foothold(0.5, rule, 0.3, 0.0, ground) == 0.5
    x = safe_foothold(0.99, rule, 0.3, 0.0, ground)
    assert abs(x - 0.95) < 1.0 / 290 or abs(x - 1.051) < 1.0 / 290
    assert safe_foothold(0.99, rule, 0.3, 1.0, ground) > 1.0
    # a riser lower than the rule's step is no reason to move
    assert safe_foothold(0.99, rule._replace(min_step=0.2), 0.3, 0.0, ground) == 0.99
    # flat ground: the ballistic fall of the hip to leg * cos(gamma) above the ground
    x0, y0, vx, vy, g, leg = 0.0, 1.2, 0.1, 0.05, 0.1, 1.05
    xf = predicted_touchdown(x0, y0, vx, vy, g, leg, Ground(np.zeros(1), np.zeros(1), 0.0))
    t = vy + math.sqrt(vy * vy + 2.0 * (y0 - leg * math.cos(g)))
    assert xf == pytest.approx(x0 + vx * t + leg * math.sin(g), rel=1e-12)


def test_the_kalman_observer_averages_a_still_coordinate_exactly():
    """No acceleration noise, a coordinate at rest: the filter's variance is the one of the
    weighted mean of the prior and n measurements, 1 / (1 / P0 + n / R), and its estimate
    that mean."""
    from monopod.control.tuned import P_KALIMP, P_KALQ, P_KALR, TP, _kalman_correct

    prm = TP.zeros()
    prm[P_KALQ], prm[P_KALIMP] = 0.0, 0.0
    r = 0.01**2
    prm[P_KALR:P_KALR + 5] = r
    cov = np.zeros(15)
    p0 = 0.04
    cov[0::3] = p0
    rng = np.random.default_rng(0)
    truth = np.array([0.1, 1.2, 0.05, -0.2, 0.9])
    qf, qdf = truth + 0.2, np.zeros(5)  # a prior 0.2 off
    meas = truth + 0.01 * rng.standard_normal((400, 5))
    for m in meas:
        _kalman_correct(m, qf, qdf, cov, prm, 1e-3, False)
    n = len(meas)
    np.testing.assert_allclose(cov[0::3], 1.0 / (1.0 / p0 + n / r), rtol=1e-9)
    mean = ((truth + 0.2) / p0 + meas.sum(0) / r) / (1.0 / p0 + n / r)
    np.testing.assert_allclose(qf, mean, rtol=1e-9)
    assert np.all(qdf == 0.0)  # no rate uncertainty, no rate correction


def test_an_impact_opens_the_kalman_rate_gain():
    from monopod.control.tuned import P_KALIMP, P_KALQ, P_KALR, TP, _kalman_correct

    prm = TP.zeros()
    prm[P_KALQ], prm[P_KALIMP] = 1e-4, 0.5
    prm[P_KALR:P_KALR + 5] = 1e-4
    gains = []
    for impact in (False, True):  # the rate's uncertainty shows in the next tick's gain
        cov = np.tile([1e-6, 0.0, 1e-6], 5)
        qf, qdf = np.zeros(5), np.zeros(5)
        _kalman_correct(np.zeros(5), qf, qdf, cov, prm, 1e-2, impact)
        _kalman_correct(np.full(5, 1e-3), qf, qdf, cov, prm, 1e-2, False)
        gains.append(qdf[0] / 1e-3)
    assert gains[1] > 100 * gains[0] > 0.0


def test_the_kalman_observer_hops_through_sensor_noise_where_fixed_gains_fall():
    """Issue 17's sensor noise (0.1 cm on x, y, l; 0.5 deg on phi, alpha; the law reads the
    observer's rates), flat ground, training noise seed 0."""
    from monopod.control.robust import Knobs

    u = RobotParams.reference().units
    sp, sa = 0.1 / u.factor("length_cm"), 0.5 / u.factor("angle_deg")
    knobs = Knobs(noise_std=(sp, sp, sa, sa, sp, 0, 0, 0, 0, 0), noise_seed=0)
    ends = {}
    for kalman in (False, True):
        lev = TunedConfig(estimator=True, est_kalman=kalman)  # the picked defaults
        run = run_scenario(5, duration_s=20.0, controller="tuned", tuned=lev, knobs=knobs)
        ends[kalman] = run.result.end_time * u.time_s if run.result.failed else 20.0
    assert ends[False] < 2.0 and ends[True] == 20.0, ends


def test_the_kalman_levers_are_validated():
    with pytest.raises(ParameterError, match="est_accel_g"):
        TunedConfig(est_accel_g=-1.0)
    with pytest.raises(ParameterError, match="est_sensor_cm"):
        TunedConfig(est_sensor_cm=0.0)
    with pytest.raises(ParameterError, match="est_kalman.*true or false"):
        TunedConfig(est_kalman=1)
    assert "est_kalman" in TunedConfig(estimator=True, est_kalman=True).levers_on()
    assert TunedConfig(est_kalman=True).levers_on() == []  # the observer off: inert


def test_the_perceptive_swing_clears_a_step_taller_than_the_blind_swing():
    """A 5 cm step up at 7 cm, in the second flight's path: the paper's swing (its foot
    peaks at 4.7 cm) strikes the riser and the run falls; with the swing height read from
    the map (1 cm clearance) the leg shortens over the riser, no riser is struck, the foot
    lands on the step's top and the run goes on. Off (0 cm) it is the paper's law bit for
    bit on the same ground; the environment's policies, which carry no map, refuse it."""
    ter = _Profile([7.0, 7.01], [0.0, 5.0])
    paper = run_scenario(5, terrain=ter, duration_s=1.5)
    assert paper.result.failed
    assert any(nx > 0.9 for _, _, nx in _touchdowns(paper))
    lev = TunedConfig(swing_clear_cm=1.0)
    run = run_scenario(5, terrain=ter, duration_s=1.5, controller="tuned", tuned=lev)
    tds = _touchdowns(run)
    assert not run.result.failed
    assert all(nx < 1e-6 for _, _, nx in tds)
    assert any(x > 7.01 for t, x, _ in tds if t > 0.2)
    # the lever acted by shortening the flight leg: its added command is not zero
    assert np.any(np.abs(run.decisions()["lever_cmd"]) > 0)
    off = run_scenario(5, terrain=ter, duration_s=1.5, controller="tuned",
                       tuned=TunedConfig(swing_clear_cm=0.0))
    assert np.array_equal(off.result.log, paper.result.log)
    with pytest.raises(ParameterError, match="swing_clear_cm"):
        TunedConfig(swing_clear_cm=11.0)
    from monopod.scenarios import build_controller, load_scenario_gait, scenario

    sc = scenario(5)
    with pytest.raises(ParameterError, match="terrain map"):
        build_controller(sc, load_scenario_gait(sc), duration=10.0, controller="tuned",
                         tuned=lev, terrain=None)


def test_the_swing_helper_shortens_only_below_a_rise_ahead():
    from monopod.control.tuned import SwingPlan, SwingRule, fall_time, swing_shortening
    from monopod.simulator.layout import Ground

    ground = Ground(np.array([1.0, 1.001]), np.array([0.0, 0.1]), 0.0)

    def dl(xf, yhip, xp, t_rem=1.0, restore=0.0):
        # the leg vertical at length 1, at rest; clearance 0.02, no look-ahead, l_min 0.6
        return swing_shortening(SwingPlan(xf, yhip, 0.0, 0.0, 1.0, xp, t_rem),
                                SwingRule(0.02, 0.0, restore, 0.6), ground)

    # the foot 0.05 above the ground, a 0.1 rise ahead within the stride: shorten by 0.07
    assert dl(0.9, 1.05, 1.2) == pytest.approx(-0.07)
    # the rise beyond the touch-down, or the foot over it already: nothing
    assert dl(0.5, 1.05, 0.95) == 0.0
    assert dl(1.05, 1.15, 1.2) == 0.0
    # never shorter than l_min, and faded out over the last `restore` of the fall
    assert dl(0.9, 0.7, 1.2) == pytest.approx(-0.4)
    assert dl(0.9, 1.05, 1.2, t_rem=0.4, restore=0.8) == pytest.approx(-0.035)
    assert fall_time(1.0, 0.0, 0.5) == pytest.approx(1.0)
    assert fall_time(1.0, 0.0, 1.5) == 0.0


def test_the_perceptive_reach_meets_a_lower_tread_with_the_hip_high():
    """A 6 cm step down at 7 cm, before the second touch-down: the paper's foot falls on
    into the pit and lands late with the hip low; with the reach read from the map (6 cm)
    the leg extends over the pit after the apex, the foot lands sooner and the hip is
    higher at that touch-down by most of the drop. Off (0 cm) it is the paper's law bit for
    bit; a reach beyond its range is refused, naming the field."""
    ter = _Profile([7.0, 7.01], [0.0, -6.0])
    cm = RobotParams.reference().units.factor("length_cm")

    def first_in_pit(run):
        r = run.result
        for e in r.events("touchdown"):
            if e["info"][0] * cm > 7.01:
                k = int(np.searchsorted(r.t * r.params.units.time_s, e["t_s"]))
                return e["t_s"], r.q[k, 1] * cm
        raise AssertionError("no touch-down in the pit")

    paper = run_scenario(5, terrain=ter, duration_s=1.0)
    reach = run_scenario(5, terrain=ter, duration_s=1.0, controller="tuned",
                         tuned=TunedConfig(reach_cm=6.0))
    (t_p, y_p), (t_r, y_r) = first_in_pit(paper), first_in_pit(reach)
    assert t_r < t_p - 0.01, (t_p, t_r)
    assert y_r > y_p + 3.0, (y_p, y_r)
    off = run_scenario(5, terrain=ter, duration_s=1.0, controller="tuned",
                       tuned=TunedConfig(reach_cm=0.0))
    assert np.array_equal(off.result.log, paper.result.log)
    with pytest.raises(ParameterError, match="reach_cm"):
        TunedConfig(reach_cm=-1.0)
    assert TunedConfig(reach_cm=6.0).levers_on() == ["reach_cm"]


def test_the_packaged_tuned_files_load_by_name_and_a_wrong_name_lists_them():
    from monopod.control.tuned import PACKAGED_TUNED, tuned_preset

    assert tuned_preset("reach", scenario=4).levers_on() == ["reach_cm"]
    perceptive = tuned_preset("perceptive", scenario=5)
    assert perceptive.reach_cm > 0 and perceptive.foothold_margin_cm > 0
    assert perceptive.foothold_slope_deg == 45.0  # the mu = 1 cone
    attitude = tuned_preset("attitude", scenario=5)
    assert attitude.stance_weights == (1.0, 1.0, 100.0) and attitude.raibert_scale < 1.0
    assert tuned_preset("attitude", scenario=4) == tuned_preset("perceptive", scenario=4)
    for name in PACKAGED_TUNED:
        tuned_preset(name, scenario=4)
    with pytest.raises(ParameterError, match="perceptive"):
        tuned_preset("no-such-file", scenario=4)


def test_the_help_names_every_packaged_tuned_file_once_the_default_first(capsys,
                                                                        monkeypatch):
    """`--tuned-file`'s help (scenario and falls) lists each packaged file with what it is,
    the default first and marked; a file added to the package appears without editing it."""
    from monopod.cli import main
    from monopod.control import tuned as _tuned_module
    from monopod.control.tuned import DEFAULT_TUNED, PACKAGED_TUNED, PACKAGED_TUNED_ABOUT

    monkeypatch.setenv("COLUMNS", "10000")  # (argparse wraps a long name at its hyphens)
    for cmd in ("scenario", "falls"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        names = re.findall(r"([a-z0-9-]+) \(", text[text.index("by name:"):])
        assert [n for n in names if n in PACKAGED_TUNED] == names[:len(PACKAGED_TUNED)]
        assert sorted(names[:len(PACKAGED_TUNED)]) == sorted(PACKAGED_TUNED)
        assert names[0] == DEFAULT_TUNED
        assert f"{DEFAULT_TUNED} ({PACKAGED_TUNED_ABOUT[DEFAULT_TUNED]}; the default" in text
    # a default that is not the newest file still comes first
    monkeypatch.setattr(_tuned_module, "DEFAULT_TUNED", "reach")
    listed = _tuned_module.packaged_tuned_help()
    assert listed.startswith(f"reach ({PACKAGED_TUNED_ABOUT['reach']}; the default")
    assert listed.count("reach (") == 1


def test_the_pitch_first_stance_fit_servos_the_attitude_within_one_stance(monkeypatch):
    """The body kicked 8 deg nose-down at the start (the gait's apex): with eq. 8's fit the
    first stance leaves most of the error at its lift-off (a pitch demand is met through the
    leg's absolute angle); with the stance fit weighted pitch and leg length first (the
    `stance_weights` lever) the hip torque servos the body to the law's reference within
    that stance. Weights that are not three positive numbers are refused, naming the field;
    the lever survives the tuned file's round trip."""
    from dataclasses import replace as dreplace

    import monopod.scenarios.run as run_mod

    start = run_mod.initial_state

    def kicked(gait, ter):
        s = start(gait, ter)
        q = list(s.q)
        q[2] += math.radians(8.0)
        return dreplace(s, q=tuple(q))

    monkeypatch.setattr(run_mod, "initial_state", kicked)

    def pitch_error_at_first_liftoff(lev):
        run = run_scenario(5, duration_s=0.6, controller="tuned", tuned=lev)
        k = int(np.flatnonzero(np.diff(run.result.phase) == -1)[0]) + 1
        return math.degrees(run.result.q[k, 2] - run.decisions()["q_des"][k, 2])

    eq8 = pitch_error_at_first_liftoff(TunedConfig())
    first = pitch_error_at_first_liftoff(TunedConfig(stance_weights=(1.0, 0.01, 100.0),
                                                     raibert_scale=0.6))
    assert eq8 > 4.0, eq8
    assert abs(first) < 0.5, first
    for bad in ((1.0, 2.0), (1.0, 0.0, 1.0), (1.0, math.nan, 1.0), "abc"):
        with pytest.raises(ParameterError, match="stance_weights"):
            TunedConfig(stance_weights=bad)
    lev = TunedConfig(stance_weights=[1, 0.01, 100])
    assert lev.stance_weights == (1.0, 0.01, 100.0) and lev.levers_on() == ["stance_weights"]


def test_the_stance_weights_lever_round_trips_in_a_tuned_file(tmp_path):
    from monopod.control.tuned import load_tuned, save_tuned

    lev = TunedConfig(stance_weights=(1.0, 0.01, 100.0), raibert_scale=0.6)
    path = save_tuned(tmp_path / "t.json", {4: lev, 5: lev})
    assert load_tuned(path)[0][5] == lev
    doc = json.loads(path.read_text())
    doc["scenarios"]["4"]["stance_weights"] = "heavy"
    path.write_text(json.dumps(doc))
    with pytest.raises(ParameterError, match=r"scenarios\.4\.stance_weights"):
        load_tuned(path)


def test_a_sweep_takes_the_stance_weights_as_text_or_none():
    from monopod.experiments.space import check_value

    assert check_value("tuned.stance_weights", "1,0.1,100") == (1.0, 0.1, 100.0)
    assert check_value("tuned.stance_weights", None) is None
    assert check_value("tuned.stance_weights", "none") is None
    assert check_value("tuned.torque_limit", "none") is None
    assert check_value("tuned.torque_limit", "1") == 1.0
    with pytest.raises(ParameterError, match="tuned.torque_limit"):
        check_value("tuned.torque_limit", "0")
    assert check_value("tuned.flat_flight_settle", None) is None
    assert check_value("tuned.flat_flight_settle", "off") is None
    assert check_value("tuned.flat_flight_settle", "0.9") == 0.9
    with pytest.raises(ParameterError, match="tuned.flat_flight_settle"):
        check_value("tuned.flat_flight_settle", "2")
    for bad in ("1,x,3", "1,2", "1,0,1"):
        with pytest.raises(ParameterError, match="tuned.stance_weights"):
            check_value("tuned.stance_weights", bad)


def test_an_environment_policy_with_map_levers_reads_each_episodes_ground():
    """The packaged attitude file (perceptive levers) as an environment policy on the steps
    join: each episode's ground reaches the levers, so 3 s through the environment are the
    direct run on that ground tick for tick; a second episode on other ground rebuilds the
    levers' map (and the direct run on the new ground is met again)."""
    gym = pytest.importorskip("gymnasium")
    import monopod.envs  # noqa: F401 - registers the environment
    from monopod.control.tuned import tuned_preset
    from monopod.envs.policies import tuned_policy

    lev = tuned_preset("attitude", scenario=5)
    env = gym.make("monopod/Hopper-v0", frame_skip=1, record=True, reset_noise_scale=0.0,
                   rtol=1e-9, sigma_cm=1.0, join="steps")
    pol = tuned_policy(env, tuned=lev)
    for seed in (3, 4):
        obs, _ = env.reset(seed=seed)
        for _ in range(3000):
            obs, _, term, trunc, _ = env.step(pol(obs))
            if term or trunc:
                break
        u = env.unwrapped
        mine = u.result()
        ref = run_scenario(5, terrain=u.terrain, duration_s=3.0, speed_cm_s=14.5,
                           friction=1.0, controller="tuned", tuned=lev).result
        assert not mine.failed and mine.q.shape == ref.q.shape
        assert np.abs(mine.q - ref.q).max() < 1e-9, seed
    assert lev.reads_terrain_map and not TunedConfig().reads_terrain_map
    # the level motor hold leaves the force loop the environment's torque action goes
    # through: the environment's tuned policy runs the levers without it
    held = tuned_policy(env, tuned=lev.replace(level_motor_hold="stride"))
    assert held.controller.actuation == "force"
    assert held.controller.info["tuned"]["levers"]["level_motor_hold"] is None


def test_the_file_format_document_names_every_lever():
    from dataclasses import fields
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "file-formats.md").read_text()
    section = doc.split("## Tuned controller file", 1)[1].split("\n## ", 1)[0]
    missing = [f.name for f in fields(TunedConfig) if f.name not in section]
    assert not missing, f"docs/file-formats.md does not name the levers {missing}"


def test_without_a_file_the_tuned_controller_runs_the_default_file_and_says_so(
        capsys, tmp_path, monkeypatch):
    from monopod.cli import main
    from monopod.control.tuned import DEFAULT_TUNED, PACKAGED_TUNED, TUNED_ENV, tuned_source

    monkeypatch.delenv(TUNED_ENV, raising=False)
    assert DEFAULT_TUNED in PACKAGED_TUNED and tuned_source() == DEFAULT_TUNED
    assert tuned_preset(scenario=5) == tuned_preset(DEFAULT_TUNED, 5)
    assert tuned_preset(scenario=4) == tuned_preset(DEFAULT_TUNED, 4)
    assert main(["scenario", "5", "--controller", "tuned", "--duration", "0.2", "--out",
                 str(tmp_path / "o"), "--no-plot"]) == 0
    assert f"controller tuned (file {DEFAULT_TUNED}; levers: " in capsys.readouterr().out
    monkeypatch.setenv(TUNED_ENV, "reach")
    assert tuned_source() == "reach" and tuned_source("attitude") == "attitude"


def test_the_thrust_ahead_pushes_harder_before_a_higher_tread():
    """The paper's first landing is at 3.30 cm: a 6 cm step up at 3.80 cm lies within the
    stride ahead of it. With the thrust ahead (3 N per cm above 3 cm) the leg force of that
    stance is raised by 3 N/cm x (6 - 3) cm = 9 N from its first tick to its last, and the
    flight after it goes higher. Where the rise is below the threshold, and on flat ground,
    the lever does nothing: the paper's law bit for bit."""
    from monopod.control.tuned import replay_tuned

    ter = _Profile([3.80, 3.81], [0.0, 6.0])
    lev = TunedConfig(thrust_ahead_n_per_cm=3.0, thrust_ahead_from_cm=3.0)
    paper = run_scenario(5, terrain=ter, duration_s=0.6)
    ahead = run_scenario(5, terrain=ter, duration_s=0.6, controller="tuned", tuned=lev)
    r, p = ahead.result, paper.result
    cm = r.params.units.factor("length_cm")
    assert abs(r.events("touchdown")[0]["info"][0] * cm - 3.30) < 0.05
    s_ahead, s_paper = _first_stance(r), _first_stance(p)
    added = replay_tuned(ahead.controller, r)["lever_cmd"][s_ahead, 1]
    assert np.allclose(added * r.params.units.factor("force"), 9.0, atol=1e-9)

    def apex_after(res, stance):  # the hip's highest point in the 0.3 s after the stance
        t_s = res.t * res.params.units.time_s
        t_end = t_s[np.nonzero(stance)[0][-1]]
        return res.q[(t_s > t_end) & (t_s < t_end + 0.3), 1].max() * cm

    assert apex_after(r, s_ahead) > apex_after(p, s_paper) + 0.05
    for ground, levers in ((ter, lev.replace(thrust_ahead_from_cm=6.5)), (None, lev)):
        kw = {} if ground is None else {"terrain": ground}
        off = run_scenario(5, duration_s=0.6, controller="tuned", tuned=levers, **kw)
        ref = run_scenario(5, duration_s=0.6, **kw)
        assert np.array_equal(off.result.log, ref.result.log)
    with pytest.raises(ParameterError, match="thrust_ahead_n_per_cm"):
        TunedConfig(thrust_ahead_n_per_cm=-1.0)
    assert lev.levers_on() == ["thrust_ahead_n_per_cm", "thrust_ahead_from_cm"]
    assert TunedConfig(thrust_ahead_from_cm=5.0).levers_on() == []  # (its gain off)
    assert lever_alone(lev, "thrust_ahead") == lev


def test_the_torque_limit_clips_the_command_where_the_motors_saturate(tmp_path):
    """torque_limit: every tick's command within the fraction of the real limits (7 N m,
    242 N), reaching it where the law asks for more; where the law stays below the limits
    (flat ground, the real limits) nothing changes, bit for bit. A motor-level actuation
    (no torque to clip) and a limit out of range are refused; a file stores it or null."""
    lim = RobotParams.reference().tau_limits
    free = run_scenario(5, duration_s=1.5)
    peak = free.result._tick_reductions()["tau_abs_max"]
    assert peak[0] > 0.1 * lim[0] and peak[1] > 0.1 * lim[1] and (peak < lim).all()
    cut = run_scenario(5, duration_s=1.5, controller="tuned",
                       tuned=TunedConfig(torque_limit=0.1))
    tau = np.abs(cut.result.tau)
    for j in range(2):  # within the limit at every tick, and at it where the law asks more
        assert tau[:, j].max() <= 0.1 * lim[j] * (1 + 1e-12)
        assert np.isclose(tau[:, j], 0.1 * lim[j], rtol=1e-12).sum() > 10
    same = run_scenario(5, duration_s=1.5, controller="tuned",
                        tuned=TunedConfig(torque_limit=1.0))
    assert np.array_equal(same.result.log, free.result.log)
    with pytest.raises(ParameterError, match="actuation"):
        run_scenario(5, duration_s=0.1, controller="tuned",
                     tuned=TunedConfig(torque_limit=1.0), actuation="motor")
    for bad in (0.0, -1.0, 11.0):
        with pytest.raises(ParameterError, match="torque_limit"):
            TunedConfig(torque_limit=bad)
    assert TunedConfig(torque_limit=1.0).levers_on() == ["torque_limit"]
    path = save_tuned(tmp_path / "t.json", {4: TunedConfig(), 5: TunedConfig(torque_limit=0.5)})
    got = load_tuned(path)[0]
    assert got[5].torque_limit == 0.5 and got[4].torque_limit is None
    doc = json.loads(path.read_text())
    doc["scenarios"]["5"]["torque_limit"] = "max"
    path.write_text(json.dumps(doc))
    with pytest.raises(ParameterError, match=r"scenarios\.5\.torque_limit"):
        load_tuned(path)


@settings(max_examples=200, deadline=None)
@given(gaps=st.lists(st.sampled_from([1e-6, 1e-4, 0.05, 0.1, 0.1, 0.1, 0.7]), min_size=0,
                     max_size=40),  # (a map's samples strictly increase: risers >= 0.1 mm)
       rises=st.lists(st.floats(-0.2, 0.2), min_size=41, max_size=41),
       lo=st.floats(-0.5, 3.0), width=st.floats(0.0, 1.5),
       probes=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=8))
def test_the_local_ground_answers_every_lookup_in_its_span_as_the_whole(gaps, rises, lo,
                                                                        width, probes):
    """The foothold search reads a slice of the map (`local_ground`): inside its span every
    height, steepest face and highest point is the whole profile's bit for bit, at the
    profile's ends and past them too."""
    from monopod import terrain as ter
    from monopod.control.tuned import highest_in, local_ground, steepest_in
    from monopod.simulator.layout import Ground

    xs = np.cumsum([0.0, *gaps])
    zs = np.cumsum(rises[:xs.size])
    whole = Ground(xs, zs, 0.1)
    hi = lo + width
    part = local_ground(lo, hi, whole)
    for f in probes:
        a = lo + f * width
        b = min(a + 0.3 * width, hi)
        assert ter.height(a, part.xs, part.zs, 0.1) == ter.height(a, xs, zs, 0.1)
        assert highest_in(a, b, part.xs, part.zs, 0.1) == highest_in(a, b, xs, zs, 0.1)
        for step in (0.0, 0.05):
            assert (steepest_in(a, b, part.xs, part.zs, 0.1, step)
                    == steepest_in(a, b, xs, zs, 0.1, step))


def _safe_foothold_reference(x0, rule, reach, prefer, ground):
    """`safe_foothold` as its docstring says, every candidate judged by the whole
    `foothold_badness` on the whole map (the law's search cuts both short)."""
    from monopod.control.tuned import foothold_badness

    best, best_s = x0, foothold_badness(x0, rule, ground)
    if best_s <= 0.0:
        return x0
    d = 1.0 / 290.0
    first = 1.0 if prefer >= 0.0 else -1.0
    order = ([(k, s) for k in range(1, int(reach / d) + 1) for s in (first, -first)]
             if prefer == 0.0 else
             [(k, first) for k in range(1, int(reach / d) + 1)]
             + [(k, -first) for k in range(1, int(reach / d) + 1)])
    for k, sgn in order:
        xc = x0 + sgn * k * d
        b = foothold_badness(xc, rule, ground)
        if b <= 0.0:
            return xc
        if b < best_s:
            best, best_s = xc, b
    return best


@settings(max_examples=200, deadline=None)
@given(steps=st.booleans(), rises=st.lists(st.floats(-0.3, 0.3), min_size=20, max_size=20),
       x0s=st.lists(st.floats(0.3, 1.4), min_size=20, max_size=20),
       margin=st.floats(0.005, 0.05), tan_max=st.floats(0.05, 1.0),
       ahead=st.sampled_from([0.0, 0.03, 0.07]), rise_max=st.floats(0.0, 0.1),
       min_step=st.sampled_from([0.0, 0.02]), reach=st.floats(0.0, 0.05),
       prefer=st.sampled_from([-1.0, 0.0, 1.0]))
def test_the_foothold_search_picks_what_judging_every_candidate_whole_picks(
        steps, rises, x0s, margin, tan_max, ahead, rise_max, min_step, reach, prefer):
    """The search skips the rise ahead of a candidate whose slope alone is no better than
    the best so far, and reads a slice of the map: its pick is the plain search's, bit for
    bit, on stepped (treads and 7 mm risers) and linearly joined ground alike."""
    from monopod.control.tuned import Foothold, safe_foothold
    from monopod.simulator.layout import Ground

    x = 0.1 * np.arange(20)  # samples every 0.1 l0 (2.9 cm)
    z = np.cumsum(rises) * 0.3
    if steps:
        xs = np.sort(np.concatenate([x - 0.0035, x + 0.0035]))
        zs = np.repeat(z, 2)
        zs[1::2] = np.roll(z, -1)
        zs[-1] = z[-1]
    else:
        xs, zs = x, z
    ground = Ground(xs, zs, 0.0)
    rule = Foothold(margin, tan_max, ahead, rise_max, min_step)
    for x0 in x0s:
        assert (safe_foothold(x0, rule, reach, prefer, ground)
                == _safe_foothold_reference(x0, rule, reach, prefer, ground))


def test_the_foothold_search_weighs_the_rise_ahead_where_no_candidate_is_safe():
    """On an incline steeper than the rule everywhere (no safe candidate), with a tall riser
    just ahead: the least unsafe foothold is the nearest one whose look ahead no longer
    meets the riser (x0 - 6 mm), not one judged by its slope alone."""
    from monopod.control.tuned import Foothold, foothold_badness, safe_foothold
    from monopod.simulator.layout import Ground

    xs = np.array([0.0, 1.05, 1.051, 3.0])
    zs = 0.85 * xs + np.array([0.0, 0.0, 0.6, 0.6])  # slope 0.85, a 0.6 riser at 1.05
    ground = Ground(xs, zs, 0.0)
    rule = Foothold(0.005, 0.5, 0.07, 0.05, 0.0)
    x0, d = 1.0, 1.0 / 290.0
    assert foothold_badness(x0, rule, ground) > 0.5  # the riser within the look ahead
    assert foothold_badness(x0 - 6 * d, rule, ground) == pytest.approx(0.35)
    for prefer in (0.0, -1.0, 1.0):
        got = safe_foothold(x0, rule, 0.04, prefer, ground)
        assert got == pytest.approx(x0 - 6 * d)
        assert got == _safe_foothold_reference(x0, rule, 0.04, prefer, ground)
