"""The gait optimizer: a solved stride satisfies the model's own dynamics (checked with the
compiled numba model, not IPOPT's report), its events and its constraints."""

from __future__ import annotations

import numpy as np
import pytest

from monopod import Monopod, ParameterError, RobotParams
from monopod.gaits import GaitOptions, optimize_gait
from monopod.gaits.validate import collocation_residuals, integrate_stride

SPEED = 0.0860  # 14.5 cm/s for the reference robot
OPT = GaitOptions(n_flight=10, n_stance=10)  # coarse mesh: about a second to solve


@pytest.fixture(scope="module")
def gait():
    return optimize_gait(RobotParams.reference(), SPEED, options=OPT)


def test_converges_with_the_prescribed_speed(gait):
    assert gait.info["success"]
    x0 = gait.phases["flight"].q[0, 0]
    x1 = gait.phases["stance"].q[-1, 0]
    assert (x1 - x0) / gait.period == pytest.approx(SPEED, abs=1e-9)
    assert gait.period == pytest.approx(sum(gait.durations.values()))


def test_defects_and_periodicity_below_1e6(gait):
    r = collocation_residuals(gait)
    for key in ("dynamics", "collocation", "torque", "impact", "impact_positions",
                "touchdown_height", "periodicity", "motor_velocity_continuity",
                "liftoff_normal_force"):
        assert r[key] < 1e-6, (key, r[key])
    # the pin is imposed on accelerations; the foot's position drift is discretization error
    assert r["stance_foot_drift"] < 1e-4


def test_contact_forces_and_liftoff(gait):
    lam = gait.phases["stance"].lam
    assert lam[:, 1].min() >= -1e-9  # normal force >= 0 throughout stance
    assert np.abs(lam[-1]).max() < 1e-8  # lift-off: the whole contact force vanishes
    assert lam[1:-1, 1].min() > 0.0
    assert np.all(gait.phases["flight"].lam == 0.0)


def test_constraints_hold(gait):
    prm = gait.robot_params
    robot = Monopod(prm)
    lim = prm.tau_limits
    for ph in gait.phases.values():
        assert np.all(np.abs(ph.tau) <= lim + 1e-9)
    fl = gait.phases["flight"]
    foot_y = np.array([robot.foot(q)[1] for q in fl.q])
    assert foot_y[1:-1].min() > 0.0  # positive clearance inside the flight
    assert foot_y.max() >= OPT.clearance - 1e-9
    # touch-down transversal: the foot comes down at least td_speed
    vy = (robot.contact_jacobian(fl.q[-1]) @ fl.qd[-1])[1]
    assert vy <= -OPT.td_speed + 1e-9


def test_energy_bookkeeping(gait):
    c = gait.cost
    # periodic stride: net motor work = damper dissipation + impact loss (quadrature error)
    # (10 + 10 intervals: -2e-5 measured)
    assert c["work_net"] == pytest.approx(c["damper_dissipation"] + c["impact_loss"], abs=5e-5)
    assert c["work_positive"] >= c["work_net"] - 1e-9
    assert c["cot"] == pytest.approx(c["work_positive"] / (SPEED * gait.period))
    assert gait.work_positive_J == pytest.approx(c["work_positive"] * 6.893, rel=1e-4)
    assert gait.work_positive_J == pytest.approx(
        c["work_positive"] * gait.robot_params.units.energy_J, rel=1e-14)


def test_independent_integration_reproduces_the_stride(gait):
    # scipy DOP853 on the numba model, driven by the gait's motor trajectory, apex to apex
    # on the coarse 10 + 10 mesh (measured: 3.0e-4, 5.3e-4, 4e-5, 5e-6)
    s = integrate_stride(gait)
    assert s.end_error < 1e-3
    assert s.max_state_error < 1.5e-3
    assert s.t_touchdown == pytest.approx(gait.durations["flight"], abs=2e-4)
    assert s.t_liftoff == pytest.approx(gait.period, abs=2e-4)


def test_warm_start_continuation(gait):
    g2 = optimize_gait(RobotParams.reference(), SPEED + 0.01, options=OPT, initial=gait)
    assert g2.info["success"] and g2.info["warm_start"]
    assert g2.info["iterations"] < 200
    assert collocation_residuals(g2)["collocation"] < 1e-6


def test_bad_inputs():
    with pytest.raises(ParameterError, match="objective"):
        optimize_gait(RobotParams.reference(), 0.1, objective="fast")
    with pytest.raises(ParameterError, match="speed"):
        optimize_gait(RobotParams.reference(), -0.1)
    with pytest.raises(ParameterError, match="n_flight"):
        optimize_gait(RobotParams.reference(), 0.1, options=GaitOptions(n_flight=2))
