"""The paper's controller in the simulator loop: the compiled law decides exactly what it
decides from Python, the modifier restarts at every detected transition with zero error,
the regulator ticks once per stride, the presets are Table I, and `monopod scenario` writes
its outputs."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from monopod.cli import main
from monopod.control import regulator as rg
from monopod.control.paper import phase_seen
from monopod.scenarios import PRESETS, run_scenario, scenario


@pytest.fixture(scope="module")
def run4():
    return run_scenario(4, duration_s=5.0)


@pytest.fixture(scope="module")
def run5():
    return run_scenario(5, duration_s=10.0, speed_cm_s=13.0)


def test_the_law_in_the_loop_decides_what_it_decides_from_python(run4):
    d = run4.decisions()
    np.testing.assert_array_equal(d["cmd"], run4.result.tau)  # bit for bit


def test_modifier_restarts_each_detected_phase_with_zero_error(run4):
    r, d = run4.result, run4.decisions()
    ph = phase_seen(r)
    new = np.flatnonzero(np.diff(ph) != 0) + 1
    assert new.size >= 20
    tf = run4.gait.durations["flight"]
    for k in new:
        assert d["stride_time"][k] == pytest.approx(tf if ph[k] == 1 else 0.0, abs=1e-15)
        np.testing.assert_allclose(d["q_des"][k], r.q[k], atol=1e-14)  # e = 0
        np.testing.assert_allclose(d["qd_des"][k], r.qd[k], atol=1e-14)  # e' = 0
    # between transitions the stride time advances with the clock
    k = new[3] + 10
    assert d["stride_time"][k] - d["stride_time"][new[3]] == pytest.approx(r.t[k] - r.t[new[3]])


def test_regulator_ticks_once_per_stride_and_costs_nothing_beside_a_stride(run5):
    r, d = run5.result, run5.decisions()
    ph = phase_seen(r)
    touchdown = np.zeros(ph.size, bool)
    touchdown[1:] = (ph[1:] == 1) & (ph[:-1] == 0)
    changed = np.flatnonzero(np.diff(d["u"]) != 0) + 1
    assert changed.size >= 5
    assert np.all(touchdown[changed])  # u moves only when a stride ends
    # one tick's cost against the simulation of one stride
    reg = rg.regulator_params(0.08, e_scale=0.001, ce_scale=0.001, du_scale=1e-4)
    rs = rg.regulator_state()
    rg.tick(reg, rs, 0.07)
    n = 2000
    t0 = time.perf_counter()
    for k in range(n):
        rg.tick(reg, rs, 0.07 + 1e-4 * (k % 7))
    per_tick = (time.perf_counter() - t0) / n  # includes the Python call overhead
    per_stride = run5.summary["wall_s"] / max(run5.summary["strides"], 1)
    assert per_tick < 0.02 * per_stride


def test_a_foot_that_lands_again_within_a_hop_ticks_the_regulator_once():
    # the held motor velocity on rough ground: the foot lands, lifts and lands again within
    # a hop; the regulator ticks at the first touch-down after an apex only, once per
    # stride as `SimulationResult.strides` counts them (before: at every touch-down, which
    # read 16.2 cm/s for the desired 14.5 on sigma 0.25 cm over 150 s)
    from monopod.terrain_spec import make_terrain

    run = run_scenario(5, terrain=make_terrain("rough", sigma_cm=0.25, seed=0), duration_s=30.0,
                       friction=1.0, actuation="motor")
    d = run.decisions()
    ticks = np.count_nonzero(np.diff(d["v_stride"]))
    strides = run.summary["strides"]
    assert run.result.event_times("touchdown").size > 1.5 * strides  # the case arises
    assert abs(ticks - strides) <= 1


def test_presets_are_table_one():
    t = {n: PRESETS[n].config for n in (2, 3, 4, 5)}
    assert scenario(1).open_loop
    assert [t[n].interpolation for n in (2, 3, 4, 5)] == ["spline", "spline", "linear", "linear"]
    assert [(c.ff_stance, c.fb_stance) for c in t.values()] == [(True, False)] + [(True, True)] * 3
    assert [(t[n].ff_flight, t[n].fb_flight) for n in (2, 3, 4, 5)] == [
        (True, False), (True, True), (False, True), (False, True)]
    for n, on in ((2, False), (3, False), (4, True), (5, True)):
        assert t[n].modifier is on and t[n].raibert is on and t[n].arc is on
    assert [t[n].regulator for n in (2, 3, 4, 5)] == [False, False, False, True]
    with pytest.raises(Exception, match="scenario"):
        scenario(6)


def test_cli_writes_result_summary_and_plot(tmp_path, capsys):
    out = tmp_path / "s4"
    assert main(["scenario", "4", "--duration", "3", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["plot.png", "result.npz", "summary.json"]
    s = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "gait", "gait_energy_per_stride_J", "desired_speed_cm_s",
                "steady_speed_cm_s", "speed_std_cm_s", "wall_s", "max_friction_ratio",
                "energy_per_stride_J", "fell"):
        assert key in s
    assert s["scenario"] == 4 and not s["fell"]
    assert "steady speed" in capsys.readouterr().out


def test_cli_pinned_foot_and_output_place_checked_first(tmp_path, capsys):
    out = tmp_path / "pin"
    assert main(["scenario", "3", "--duration", "1", "--friction", "inf", "--no-plot",
                 "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["fell"] in (True, False)
    assert "mu = inf" in capsys.readouterr().out
    f = tmp_path / "a_file"
    f.write_text("x")
    # refused before the run (150 s would take seconds), the file untouched
    assert main(["scenario", "4", "--duration", "150", "--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err
    assert f.read_text() == "x"


@pytest.mark.parametrize("argv, needle", [
    (["scenario", "6"], "N"),
    (["scenario", "4", "--terrain", "moon"], "--terrain"),
    (["scenario", "5", "--speed", "-3"], "--speed"),
    (["scenario", "4", "--friction", "0"], "--friction"),
])
def test_cli_rejects_bad_values_by_name(argv, needle, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv + ["--out", str(tmp_path / "x")])
    assert e.value.code == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
