"""How the controller's torque reaches the joints: the ideal SEA force loop ("force", the
paper's torque source) or the motor velocity held over each tick ("motor", the spring and
damper carrying the force within the tick). The law is the same; a model assumption that
decides the energy and the robustness, so it is measured both ways (docs/results.md,
"Actuation")."""

from __future__ import annotations

import numpy as np
import pytest

from monopod.cli import main
from monopod.control.paper import PaperConfig, paper_controller
from monopod.errors import ParameterError
from monopod.experiments.space import check_value
from monopod.params import P_ALPHA0, P_BA, P_BL, P_KA, P_KL, P_L0
from monopod.scenarios import load_scenario_gait, run_scenario, scenario


def test_an_unknown_actuation_is_refused_naming_the_field_and_the_choices():
    gait = load_scenario_gait(scenario(5))
    with pytest.raises(ParameterError, match=r"actuation.*force.*force-ramp.*motor"):
        paper_controller(gait, PaperConfig(actuation="torque"))
    with pytest.raises(ParameterError, match=r"cfg\.actuation.*force.*motor"):
        check_value("cfg.actuation", "torque")
    assert check_value("cfg.actuation", "motor") == "motor"


def test_the_cli_offers_every_actuation_of_the_controller():
    import argparse

    from monopod.cli import build_parser
    from monopod.control.paper import ACTUATIONS

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    act = next(a for a in sub.choices["scenario"]._actions if a.dest == "actuation")
    assert tuple(act.choices) == ACTUATIONS


def test_the_cli_refuses_actuation_for_the_open_loop_replay(capsys):
    assert main(["scenario", "1", "--actuation", "motor", "--duration", "1", "--no-plot",
                 "--out", "/nonexistent/never-written"]) != 0
    err = capsys.readouterr().err
    assert "--actuation" in err and "scenario 1" in err


@pytest.mark.parametrize("actuation", ["force", "force-ramp", "motor"])
def test_each_tick_delivers_the_decided_force(actuation):
    # the logged torque at a tick is the one the law decided there, to round-off, whether the
    # force loop holds it (force) or the motor velocity that produces it is held (motor);
    # the ramp starts each tick from the last tick's decision and reaches this one's at its end
    run = run_scenario(5, duration_s=3.0, friction=1.0, actuation=actuation)
    assert run.controller.actuation == actuation
    assert run.summary["controller"]["actuation"] == actuation
    d = run.decisions()
    if actuation == "force-ramp":
        assert np.max(np.abs(d["cmd"][:-1] - run.result.tau[1:, :2])) < 1e-12
        assert np.max(np.abs(d["cmd"][1:] - run.result.tau[1:, :2])) > 1e-3
        return
    assert np.max(np.abs(d["cmd"] - run.result.tau[:, :2])) < 1e-12
    # what is held over the tick: with "motor" the motor velocity that delivers the force at
    # the tick's start (u advances by it exactly; the spring and damper carry the force
    # from there); with "force" the force, the motor moving as the loop needs
    res = run.result
    pa = res.params.array()
    u, q, qd, tau = res.u, res.q, res.qd, res.tau[:, :2]
    ud = np.empty_like(u)
    for j, (k, b, rest) in enumerate(((P_KA, P_BA, P_ALPHA0), (P_KL, P_BL, P_L0))):
        ud[:, j] = qd[:, 3 + j] + (tau[:, j] - pa[k] * (pa[rest] + u[:, j] - q[:, 3 + j])) / pa[b]
    dt = np.diff(res.t)
    gap = np.abs(u[1:] - u[:-1] - ud[:-1] * dt[:, None]).max()
    if actuation == "motor":
        assert gap < 1e-12
    else:
        assert gap > 1e-4

def test_motor_actuation_hops_150s_without_sliding_and_pays_less_than_the_force_loop():
    # measured (30 s and 150 s): the ideal loop 0.792 J per stride (+43 % over the gait's
    # 0.555 J), the held motor velocity 0.697 J (+26 %): the ideal loop's motor zig-zags
    # against the spring every tick to hold the force constant, and answers the
    # touch-down's micro-bounce with a one-tick spike (62 mJ of the stride)
    s_f = run_scenario(5, duration_s=150.0, friction=1.0).summary
    s_m = run_scenario(5, duration_s=150.0, friction=1.0, actuation="motor").summary
    assert not s_m["fell"], s_m["failure"]
    assert abs(s_m["steady_speed_cm_s"] - 14.5) <= 0.05 * 14.5
    assert s_m["max_friction_ratio"] < 1.0
    assert s_m["steady_energy_per_stride_J"] < 0.92 * s_f["steady_energy_per_stride_J"]


def test_the_ramped_force_loop_hops_150s_at_the_speed_and_pays_less_than_the_held_force():
    # measured (150 s, flat): 0.733 J per stride against the held force's 0.792 J. The
    # ramp's torque has no step at lift-off, so the foot slides as it unloads (the friction
    # ratio reaches mu there; the slip is under 0.001 cm)
    s_f = run_scenario(5, duration_s=150.0, friction=1.0).summary
    s_r = run_scenario(5, duration_s=150.0, friction=1.0, actuation="force-ramp").summary
    assert not s_r["fell"], s_r["failure"]
    assert abs(s_r["steady_speed_cm_s"] - 14.5) <= 0.05 * 14.5
    assert s_r["steady_energy_per_stride_J"] < 0.95 * s_f["steady_energy_per_stride_J"]
    assert s_r["slip_distance_cm"] < 1e-3


def test_scenario_4_with_motor_actuation_is_stable_with_the_motors_as_coordinates():
    # held motor velocity: the motor positions set the spring's force within a tick, so the
    # apex map has them as coordinates (measured spectral radius 0.5816; force: 0.581)
    from monopod.scenarios import scenario_floquet

    fr, info = scenario_floquet(4, actuation="motor")
    assert "u_l" in fr.names and info["refined"] and fr.residual < 1e-9
    assert fr.stable and fr.spectral_radius < 0.7


def test_scenario_4_with_the_ramped_force_loop_is_stable():
    # the ramp carries one command into the next tick; the map restarts it at each return
    # (measured spectral radius 0.5826; force: 0.581)
    from monopod.scenarios import scenario_floquet

    fr, info = scenario_floquet(4, actuation="force-ramp")
    assert "u_l" not in fr.names and info["refined"] and fr.residual < 1e-9
    assert fr.stable and fr.spectral_radius < 0.7


def test_the_scenario_summary_names_the_actuation(tmp_path, capsys):
    assert main(["scenario", "5", "--duration", "0.5", "--no-plot", "--actuation", "motor",
                 "--out", str(tmp_path / "m")]) == 0
    assert "actuation                motor" in capsys.readouterr().out
    assert main(["scenario", "5", "--duration", "0.5", "--no-plot",
                 "--out", str(tmp_path / "f")]) == 0
    assert "actuation                force" in capsys.readouterr().out
