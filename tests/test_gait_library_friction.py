"""The shipped gait library is admissible on the simulator's default contact: the stance
force of every gait lies inside the friction cone mu = 1 at every sample (and the touch-down
impulse inside the same cone), each family's foot clearance is honoured, and the body is
level on average (the pitch gauge)."""

from __future__ import annotations

import numpy as np
import pytest

from monopod import Monopod, ParameterError
from monopod.gaits import GaitOptions, optimize_gait
from monopod.gaits.library import (
    DEFAULT_FAMILY,
    FAMILIES,
    LIBRARY_SPEEDS_CM_S,
    list_families,
    list_library,
    load_library_gait,
)

MU = 1.0
ENTRIES = list_library(family=None)


def _bump(m: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, m)
    return s**3 * (1 - s) ** 2 / (0.6**3 * 0.4**2)


def test_every_family_covers_every_library_speed():
    fams = list_families()
    assert set(fams) == set(FAMILIES)
    for fam, c in FAMILIES.items():
        assert fams[fam]["clearance"] == c and fams[fam]["friction_mu"] == MU
        speeds = [e["speed_cm_s"] for e in list_library(family=fam)]
        assert speeds == sorted(LIBRARY_SPEEDS_CM_S)
    assert [e["family"] for e in list_library()] == [DEFAULT_FAMILY] * len(LIBRARY_SPEEDS_CM_S)
    with pytest.raises(ParameterError, match="family"):
        list_library(family="bogus")


@pytest.mark.parametrize("entry", ENTRIES, ids=lambda e: f"{e['family']}-{e['speed_cm_s']}")
def test_stance_force_inside_the_cone_and_clearance_honoured(entry):
    g = load_library_gait(entry["speed_cm_s"], family=entry["family"])
    assert g.info["friction_mu"] == MU and g.info["family"] == entry["family"]
    lam = g.phases["stance"].lam  # world frame = terrain frame on the flat ground
    # every sample, including those near lift-off where both components go to zero
    assert np.all(np.abs(lam[:, 0]) <= MU * lam[:, 1] + 1e-9)
    imp = np.asarray(g.info["impulse"])
    assert abs(imp[0]) <= MU * imp[1] + 1e-9
    c = FAMILIES[entry["family"]]
    robot = Monopod(g.robot_params)
    foot_y = np.array([robot.foot(q)[1] for q in g.phases["flight"].q])
    assert np.all(foot_y >= c * _bump(foot_y.size) - 1e-9)
    assert foot_y.max() >= c - 1e-9
    # level body: the time-mean pitch of the stride is zero (Simpson, the collocation's rule)
    mean_phi = sum(g.durations[n] / ph.n_intervals / 6 * np.sum(
        ph.q[0:-1:2, 2] + 4 * ph.q[1::2, 2] + ph.q[2::2, 2]) for n, ph in g.phases.items())
    assert abs(mean_phi) < 1e-12


def test_clearance_and_apex_height_options_are_honoured():
    opt = GaitOptions(n_flight=10, n_stance=10, clearance=0.2, apex_height=1.2,
                      friction_mu=0.3)
    g = optimize_gait(speed=0.0860, options=opt)
    robot = Monopod(g.robot_params)
    fl = g.phases["flight"]
    foot_y = np.array([robot.foot(q)[1] for q in fl.q])
    assert foot_y.max() >= 0.2 - 1e-9
    # com apex: the ballistic flight's highest com sample (apex between samples: >= )
    y_com = np.array([robot.com(q)[1] for q in fl.q])
    vy = robot.linear_momentum(fl.q[0], fl.qd[0])[1] / g.robot_params.total_mass
    assert y_com[0] + vy**2 / 2 >= 1.2 - 1e-9
    assert y_com.max() <= y_com[0] + vy**2 / 2 + 1e-9
    lam = g.phases["stance"].lam
    assert np.all(np.abs(lam[:, 0]) <= 0.3 * lam[:, 1] + 1e-9)
    with pytest.raises(ParameterError, match="apex_height"):
        optimize_gait(speed=0.05, options=GaitOptions(apex_height=0.1))
