"""Parameter sets, units and validation."""

import math

import pytest

from monopod import RobotParams
from monopod.errors import ParameterError


def test_reference_units_match_the_spec():
    u = RobotParams.reference().units
    assert u.time_s == pytest.approx(0.1719, abs=1e-4)
    assert u.speed_mps == pytest.approx(1.687, abs=1e-3)
    assert u.force_N == pytest.approx(23.77, abs=1e-2)
    assert u.energy_J == pytest.approx(6.893, abs=1e-3)
    assert u.from_si(u.to_si(0.0860, "speed_cm"), "speed_cm") == pytest.approx(0.0860)
    assert u.to_si(0.0860, "speed_cm") == pytest.approx(14.5, abs=0.05)


def test_named_sets_and_damping_from_ratios():
    r = RobotParams.reference()
    assert (r.m1, r.m2, r.m3, r.j1) == (0.7222, 0.1714, 0.0857, 0.10)
    j_leg = 0.002 + 0.002 + 0.1714 * 0.25**2 + 0.0857 * 0.75**2
    assert r.leg_inertia == pytest.approx(j_leg)
    assert r.b_alpha == pytest.approx(2 * 0.2 * math.sqrt(5 * j_leg))
    assert r.b_l == pytest.approx(2 * 0.2 * math.sqrt(15 * 0.0857))
    m = RobotParams.remy2011()
    assert m.total_mass == pytest.approx(1.0) and m.j1 == 0.40
    assert RobotParams.named("remy2011") == m
    assert r.tau_limits[0] == pytest.approx(7 / 6.893, rel=1e-3)


def test_replace_validates_and_hash_tracks_physics():
    r = RobotParams.reference()
    r2 = r.replace(k_l=20.0)
    assert r2.k_l == 20.0 and r2.physics_hash() != r.physics_hash()
    assert r.replace(name="x").physics_hash() == r.physics_hash()
    assert RobotParams.from_dict(r2.to_dict()) == r2


@pytest.mark.parametrize(
    "fields, name",
    [
        (dict(m1=0.0), "m1"),
        (dict(m3=-1.0), "m3"),
        (dict(j2=0.0), "j2"),
        (dict(k_alpha=0.0), "k_alpha"),
        (dict(k_l=-3.0), "k_l"),
        (dict(damping_ratio_hip=-0.1), "damping_ratio_hip"),
        (dict(l2=1.2), "l2"),
        (dict(l3=-0.1), "l3"),
        (dict(m2=float("nan")), "m2"),
        (dict(m2="heavy"), "m2"),
        (dict(bogus=1.0), "bogus"),
    ],
)
def test_bad_parameters_rejected_naming_the_field(fields, name):
    with pytest.raises(ParameterError) as e:
        RobotParams.reference().replace(**fields)
    assert e.value.field == name and name in str(e.value)


def test_unknown_set_name():
    with pytest.raises(ParameterError, match="params"):
        RobotParams.named("cheetah")


def test_public_api_names_of_the_spec():
    import monopod

    for name in ("RobotParams", "Monopod", "terrain", "simulate"):
        assert hasattr(monopod, name)
    for name in ("Flat", "Slope", "Rough"):
        assert hasattr(monopod.terrain, name)
    m = monopod.Monopod(monopod.RobotParams.reference())
    for name in ("mass_matrix", "bias", "foot", "contact_jacobian", "contact_jacobian_dot_qd",
                 "energy"):
        assert callable(getattr(m, name))
    r = monopod.simulate(duration=0.05)
    assert isinstance(r, monopod.SimulationResult) and len(r.t) > 0
