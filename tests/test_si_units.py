"""What a person reads is SI, and the summary identifies its run (issue 8, items 3, 9, 10).

CLI header and summary, plot titles, the GIF's axes, event times, error messages of SI
arguments; `summary.json` carries terrain, controller, friction, rates, tolerances, limits,
duration and version; the friction ratio works with plain reductions.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from monopod import ParameterError, RobotParams, State, simulate, terrain
from monopod.cli import main
from monopod.control import raibert_hopper
from monopod.describe import terrain_si, terrain_text
from monopod.simulator import SimulationResult

P = RobotParams.reference()
U = P.units
NORMALIZED = re.compile(r"\bl0\b|sqrt\(g|time units")


def test_terrains_are_described_in_si():
    cm = U.factor("length_cm")
    rough = terrain.Rough(sigma=1.0 / cm, spacing=2.9 / cm, seed=4)
    assert terrain_text(rough, U) == "rough ground, sigma 1 cm every 2.9 cm, seed 4"
    assert terrain_text(terrain.Slope(-5) + rough, U).startswith("slope -5 deg + rough ground")
    assert terrain_text(terrain.Flat(), U) == "flat ground"
    s = terrain_si(terrain.Slope(3) + rough, U)
    assert s["kind"] == "rough-slope" and s["slope_deg"] == 3.0 and s["seed"] == 4
    assert s["sigma_cm"] == pytest.approx(1.0) and s["spacing_cm"] == pytest.approx(2.9)


def test_cli_output_is_si(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["simulate", "--terrain", "rough", "--sigma-cm", "1", "--seed", "4",
                 "--duration", "0.5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "sigma 1 cm every 2.9 cm, seed 4" in text and "target 8 cm/s" in text
    assert not NORMALIZED.search(text), text


def test_plot_and_gif_text_is_si():
    from monopod.reporting.animation import Scene
    from monopod.reporting.plots import result_figure

    ter = terrain.Rough(sigma=0.04, seed=1)
    r = simulate(P, ter, raibert_hopper(0.05), duration_s=1.0)
    fig = result_figure(r)
    texts = [fig._suptitle.get_text()] + [a.get_ylabel() for a in fig.axes]
    texts += [t.get_text() for a in fig.axes if a.get_legend() for t in a.get_legend().texts]
    assert "sigma 1.16 cm" in texts[0]
    assert not any(NORMALIZED.search(t) for t in texts), texts
    scene = Scene(r, end_s=0.5)
    assert scene.ax.get_xlabel() == "x [cm]" and scene.ax.get_ylabel() == "y [cm]"
    scene.draw(scene.n_frames - 1)
    x_cm = r.q[np.searchsorted(r.t * U.time_s, scene.frame_t[-1]), 0] * 29.0
    assert np.mean(scene.ax.get_xlim()) == pytest.approx(x_cm, abs=0.01)
    assert np.diff(scene.ax.get_ylim())[0] == pytest.approx(2.1 * 29.0)
    assert not NORMALIZED.search(scene.ax.get_title())


def test_failure_reasons_read_without_normalized_units():
    from monopod.simulator.result import FAILURES

    assert all(not NORMALIZED.search(text) for text in FAILURES.values())


def test_events_carry_seconds():
    r = simulate(P, terrain.Flat(), raibert_hopper(0.05), duration_s=1.0)
    ev = r.events("touchdown")
    assert ev and all(e["t_s"] == pytest.approx(e["t"] * U.time_s, rel=1e-15) for e in ev)
    np.testing.assert_allclose(r.event_times("touchdown", si=True),
                               [e["t_s"] for e in ev], rtol=1e-15)
    with pytest.raises(ParameterError, match="touchdown"):
        r.events("landing")


@pytest.mark.parametrize("kw, field, unit", [
    (dict(duration_s=-1.0), "duration_s", " s"),
    (dict(duration_s=1e9), "duration_s", " s"),
    (dict(duration=-1.0), "duration", "sqrt(l0/g)"),
])
def test_duration_errors_name_what_the_caller_typed(kw, field, unit):
    with pytest.raises(ParameterError) as e:
        simulate(P, terrain.Flat(), **kw)
    msg = str(e.value)
    assert e.value.field == field and unit in msg
    assert f"{field} = {kw[field]!r}" in msg  # the value the user gave, not a converted one


def test_summary_json_identifies_its_run(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["simulate", "--terrain", "rough-slope", "--slope-deg", "2", "--sigma-cm",
                 "0.8", "--seed", "9", "--speed", "6", "--friction", "2.5", "--rtol", "1e-8",
                 "--control-rate", "500", "--log-rate", "100", "--duration", "0.6",
                 "--no-plot", "--out", str(out)]) == 0
    run = json.loads((out / "summary.json").read_text())["run"]
    assert run["terrain"] == {"kind": "rough-slope", "slope_deg": 2.0,
                              "sigma_cm": pytest.approx(0.8), "spacing_cm": pytest.approx(2.9),
                              "seed": 9, "join": "linear", "flat_start_cm": pytest.approx(29.0),
                              "length_cm": pytest.approx(14500.0)}
    assert run["controller"]["name"] == "raibert"
    assert run["controller"]["target_speed_cm_s"] == pytest.approx(6.0)
    assert run["friction"] == 2.5 and run["rtol"] == 1e-8 and run["atol"] == 1e-10
    assert run["control_rate_hz"] == 500 and run["log_rate_hz"] == 100
    assert run["duration_requested_s"] == pytest.approx(0.6)
    assert run["robot"]["hip_torque_limit_Nm"] == 7.0
    assert run["robot"]["leg_force_limit_N"] == 242.0
    assert run["robot"]["physics_hash"] == P.physics_hash()
    from monopod import __version__

    assert run["monopod_version"] == __version__
    # the apex starts above the flat start zone of the rough slope: z(0) = 0
    assert run["initial_state"]["y_cm"] == pytest.approx(34.8)
    assert run["initial_state"]["speed_cm_s"] == pytest.approx(6.0)


def test_summary_of_a_gait_replay_names_the_gait(tmp_path, capsys):
    out = tmp_path / "g"
    assert main(["simulate", "--controller", "gait", "--gait-speed", "3.2", "--duration",
                 "0.3", "--no-plot", "--out", str(out)]) == 0
    ctl = json.loads((out / "summary.json").read_text())["run"]["controller"]
    assert ctl["name"] == "gait replay" and ctl["gait_speed_cm_s"] == pytest.approx(3.2)
    assert ctl["actuation"] == "motor" and "t_start_s" in ctl


def test_friction_ratio_reductions_work_without_nan_handling():
    r = simulate(P, terrain.Slope(5), raibert_hopper(0.05), duration_s=1.5,
                 initial_state=State.apex(1.2, 0.05, terrain=terrain.Slope(5)))
    fr = r.friction_ratio
    assert np.isfinite(fr.max()) and np.isfinite(fr.mean()) and fr.max() > 0
    assert fr.max() == r.max_friction_ratio == r.summary()["max_friction_ratio"]
    assert r.stance_friction_ratio.size == int(np.sum(r.phase == 1))
    back = SimulationResult(**{k: getattr(r, k) for k in (
        "log", "ev_t", "ev_kind", "ev_z", "ev_info", "final_state", "params", "terrain")},
        meta={k: v for k, v in r.meta.items() if k != "tick_reductions"})
    assert back.max_friction_ratio == fr.max()  # a file without the reductions: from the log
