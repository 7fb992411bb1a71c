"""Behaviour of Table I's scenarios over the paper's 150 s episodes, on the Coulomb contact
(default mu = 1; where stated mu = 3 or the pinned foot, mu = inf). Where a target is not
reached the test is an expected failure with the measured figure in its reason."""

from __future__ import annotations

import numpy as np
import pytest

from monopod.scenarios import run_scenario, scenario_floquet
from monopod.simulator.result import NUMERICAL_FAILURES
from monopod.terrain_spec import make_terrain

EPISODE_S = 150.0


@pytest.mark.parametrize("n", [1, 2, 3])
def test_scenarios_1_to_3_fall(n):
    # as in the paper: none of them keeps hopping (measured: physical falls at 2.2, 0.25
    # and 1.4 s at mu = 1)
    run = run_scenario(n, duration_s=EPISODE_S, friction=1.0)
    assert run.result.failed and run.summary["failure_time_s"] < 10.0
    assert run.result.failure_code not in NUMERICAL_FAILURES


def test_scenario_4_hops_150s_on_flat_ground_without_sliding():
    s = run_scenario(4, duration_s=EPISODE_S, friction=1.0).summary
    assert not s["fell"] and s["strides"] > 350
    assert s["max_friction_ratio"] < 1.0


@pytest.mark.parametrize("deg, mu", [(-45, 3.0), (-30, 1.0), (-10, 1.0), (12, 1.0), (20, 1.0)])
def test_scenario_4_hops_150s_on_slopes(deg, mu):
    # -45 deg needs a friction ratio of tan 45 = 1 just to stand: measured at mu = 3
    s = run_scenario(4, terrain=make_terrain("slope", slope_deg=deg), duration_s=EPISODE_S,
                     friction=mu).summary
    assert not s["fell"], s["failure"]


@pytest.mark.xfail(reason="measured at mu = 1 on sigma 4.06 cm, seeds 0, 1, 2: physical falls "
                   "at 12.9, 13.5, 11.5 s (pitch, body low); seeds 0-9 hop 150 s on 0 of 10 "
                   "at mu = 3, 2 of 10 at mu = 5, 5 of 10 with the pinned foot (the paper's "
                   "assumption; the other 5 end in an inconsistent contact)",
                   raises=AssertionError, strict=False)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scenario_4_hops_150s_on_rough_ground_of_sigma_4_06cm(seed):
    ter = make_terrain("rough", sigma_cm=4.06, seed=seed)
    s = run_scenario(4, terrain=ter, duration_s=EPISODE_S, friction=1.0).summary
    assert not s["fell"], s["failure"]


def test_scenario_4_with_the_pinned_foot_does_not_fall_on_sigma_4_06cm():
    # the paper's no-slip idealization: over seeds 0-9 every run either hops the 150 s (5 of
    # 10 measured) or ends where the pinned foot's contact problem has no solution; none
    # falls by pitch or height
    from monopod.simulator.layout import FAIL_INCONSISTENT

    hops = 0
    for seed in range(10):
        run = run_scenario(4, terrain=make_terrain("rough", sigma_cm=4.06, seed=seed),
                           duration_s=EPISODE_S, friction=np.inf)
        if run.result.failed:
            assert run.result.failure_code == FAIL_INCONSISTENT, run.summary["failure"]
        else:
            hops += 1
    assert hops >= 4


@pytest.mark.parametrize("v", [14.5, 3.2, 9.0, 20.0, 25.0])
def test_scenario_5_settles_within_5pct_of_the_desired_speed(v):
    s = run_scenario(5, duration_s=EPISODE_S, speed_cm_s=v, friction=1.0).summary
    assert not s["fell"], s["failure"]
    assert abs(s["steady_speed_cm_s"] - v) <= 0.05 * v


@pytest.mark.parametrize("deg, mu", [(-35, 3.0), (-20, 1.0), (-5, 1.0), (10, 1.0), (15, 1.0)])
def test_scenario_5_settles_on_slopes(deg, mu):
    s = run_scenario(5, terrain=make_terrain("slope", slope_deg=deg), duration_s=EPISODE_S,
                     friction=mu).summary
    assert not s["fell"], s["failure"]
    assert abs(s["steady_speed_cm_s"] - 14.5) <= 0.05 * 14.5


def test_scenario_5_at_14_5_cm_s_hops_without_sliding():
    s = run_scenario(5, duration_s=EPISODE_S, friction=1.0).summary
    assert s["max_friction_ratio"] < 1.0
    assert s["steady_energy_vs_gait"] < 0.5  # measured +43 % (the target +20 %: below)


@pytest.mark.xfail(reason="measured +43 % over the tracked gait's optimum (0.792 J vs "
                   "0.555 J); replaying the optimum's own torques at a 1 kHz zero-order "
                   "hold already costs +18 % of positive work; with the held motor "
                   "velocity (actuation='motor') +26 %, with the torque ramped over each "
                   "tick (actuation='force-ramp') +32 %", strict=True)
def test_scenario_5_energy_within_20pct_of_the_tracked_gait():
    s = run_scenario(5, duration_s=EPISODE_S, friction=1.0).summary
    assert s["steady_energy_vs_gait"] < 0.2


def test_the_tuned_scenario_5_spends_within_20pct_of_the_tracked_gait():
    """The paper's law above pays +43 %; the default tuned file (its motors held over level
    ground, rough-ground.md section 21) stays within issue 17's +20 % at 14.5 cm/s, the foot
    on the Coulomb contact, inside the motors' limits."""
    s = run_scenario(5, duration_s=EPISODE_S, friction=1.0, controller="tuned").summary
    assert not s["fell"] and abs(s["steady_speed_cm_s"] - 14.5) < 0.3
    assert s["steady_energy_vs_gait"] < 0.2
    assert s["limit_violations"] == {"hip": 0, "leg": 0}


def test_scenario_4_closed_loop_multipliers_inside_the_unit_circle():
    fr, info = scenario_floquet(4)
    assert info["refined"] and fr.residual < 1e-9
    assert fr.stable and np.all(np.abs(fr.eigenvalues) < 1.0)
