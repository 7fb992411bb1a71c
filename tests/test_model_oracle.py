"""Oracle tests: monopod.Monopod against independent Pinocchio and MuJoCo models of the robot.

Every quantity of the model (M, h, foot kinematics, stance/flight dynamics, impact map,
energies, momenta and their rates) is recomputed with third-party rigid-body algorithms on a
model built from docs/model.md alone (tests/oracles.py), over random physical states
of both parameter sets. Tolerances are 1e-10 (scaled by the magnitude where it exceeds 1).
"""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

from hypothesis import given, settings  # noqa: E402
from oracles import (  # noqa: E402
    PinocchioOracle,
    close,
    mujoco_bias,
    mujoco_foot,
    mujoco_foot_jacobian,
    mujoco_forward_dynamics,
    mujoco_mass_matrix,
    mujoco_model,
    q_strategy,
    qd_strategy,
    tau_strategy,
)

from monopod import Monopod, RobotParams  # noqa: E402

SETTINGS = settings(max_examples=50, deadline=None)


class Rig:
    def __init__(self, params: RobotParams) -> None:
        self.params = params
        self.mp = Monopod(params)
        self.pin = PinocchioOracle(params)
        self.mj = mujoco_model(params)
        self.mjd = mujoco.MjData(self.mj)


@pytest.fixture(scope="module", params=["reference", "remy2011"])
def rig(request) -> Rig:
    return Rig(RobotParams.named(request.param))




# ---------------------------------------------------------------------------------------------
# construction
# ---------------------------------------------------------------------------------------------
def test_oracle_coordinates_match(rig):
    m = rig.pin.model
    assert (m.nq, m.nv) == (5, 5)
    assert [m.names[i] for i in range(1, 6)] == ["x", "y", "phi", "alpha", "l"]
    assert [m.joints[i].shortname() for i in range(1, 6)] == [
        "JointModelPX", "JointModelPY", "JointModelRZ", "JointModelRZ",
        "JointModelPrismaticUnaligned"]
    assert rig.pin.total_mass == pytest.approx(rig.params.total_mass, abs=1e-15)
    assert (rig.mj.nq, rig.mj.nv) == (5, 5)
    assert float(np.sum(rig.mj.body_mass)) == pytest.approx(rig.params.total_mass, abs=1e-15)
    # a known configuration: everything straight down, unit leg
    q = np.array([0.0, 2.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(rig.pin.foot(q), [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(mujoco_foot(rig.mj, rig.mjd, q), [0.0, 1.0], atol=1e-15)
    # gamma = +90 deg puts the foot ahead (+x) at hip height
    q = np.array([0.0, 2.0, 0.5, np.pi / 2 - 0.5, 1.0])
    np.testing.assert_allclose(rig.pin.foot(q), [1.0, 2.0], atol=1e-15)
    np.testing.assert_allclose(mujoco_foot(rig.mj, rig.mjd, q), [1.0, 2.0], atol=1e-15)


def test_oracles_are_sensitive_to_every_parameter():
    """The comparisons below are not vacuous: a 1% change of any inertial parameter in the
    oracle is seen in M or h far above the tolerance."""
    base = RobotParams.reference()
    mp = Monopod(base)
    q = np.array([0.3, 1.2, 0.4, -0.7, 0.9])
    qd = np.array([0.5, -1.0, 1.5, -2.0, 0.7])
    for f in ("m1", "m2", "m3", "j1", "j2", "j3", "l2", "l3"):
        o = PinocchioOracle(base.replace(**{f: getattr(base, f) * 1.01}))
        d = max(np.abs(o.mass_matrix(q) - mp.mass_matrix(q)).max(),
                np.abs(o.bias(q, qd) - mp.bias(q, qd)).max())
        assert d > 1e-6, f
        mj = mujoco_model(base.replace(**{f: getattr(base, f) * 1.01}))
        mjd = mujoco.MjData(mj)
        d = max(np.abs(mujoco_mass_matrix(mj, mjd, q) - mp.mass_matrix(q)).max(),
                np.abs(mujoco_bias(mj, mjd, q, qd) - mp.bias(q, qd)).max())
        assert d > 1e-6, f


# ---------------------------------------------------------------------------------------------
# rigid-body terms
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(q=q_strategy())
def test_mass_matrix_matches_pinocchio_and_mujoco(rig, q):
    M = rig.mp.mass_matrix(q)
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0.0
    close(M, rig.pin.mass_matrix(q))
    close(M, mujoco_mass_matrix(rig.mj, rig.mjd, q))


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_bias_matches_pinocchio_rnea_and_mujoco(rig, q, qd):
    h = rig.mp.bias(q, qd)
    close(h, rig.pin.bias(q, qd))
    close(h, mujoco_bias(rig.mj, rig.mjd, q, qd))
    close(rig.mp.bias(q, np.zeros(5)), rig.pin.gravity(q))


# ---------------------------------------------------------------------------------------------
# foot kinematics
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_foot_kinematics_match_pinocchio_and_mujoco(rig, q, qd):
    close(rig.mp.foot(q), rig.pin.foot(q))
    close(rig.mp.foot(q), mujoco_foot(rig.mj, rig.mjd, q))
    J = rig.mp.contact_jacobian(q)
    close(J, rig.pin.contact_jacobian(q))
    close(J, mujoco_foot_jacobian(rig.mj, rig.mjd, q))
    # the model is planar: no out-of-plane foot motion in the 3D oracle
    assert np.abs(rig.pin.foot_jacobian_3d(q)[2]).max() == 0.0
    close(rig.mp.contact_jacobian_dot_qd(q, qd), rig.pin.contact_jacobian_dot_qd(q, qd))


# ---------------------------------------------------------------------------------------------
# forward dynamics and impacts
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(q=q_strategy(), qd=qd_strategy(), tau=tau_strategy())
def test_flight_dynamics_match_pinocchio_aba_and_mujoco(rig, q, qd, tau):
    qdd, lam = rig.mp.forward_dynamics(q, qd, tau, stance=False)
    assert np.array_equal(lam, [0.0, 0.0])
    close(qdd, rig.pin.forward_dynamics(q, qd, tau))
    close(qdd, mujoco_forward_dynamics(rig.mj, rig.mjd, q, qd, tau))


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy(), tau=tau_strategy())
def test_stance_dynamics_match_pinocchio(rig, q, qd, tau):
    qdd, lam = rig.mp.forward_dynamics(q, qd, tau, stance=True)
    # KKT solve with the contact Jacobian and drift (pin.forwardDynamics)
    qdd_k, lam_k = rig.pin.stance_dynamics_kkt(q, qd, tau)
    close(qdd, qdd_k)
    close(lam, lam_k)
    # pinocchio's constraint-dynamics algorithm with a 3D point contact on the foot
    qdd_c, lam_c = rig.pin.stance_dynamics_constraint(q, qd, tau)
    close(qdd, qdd_c)
    close(lam, lam_c)
    # the foot's world acceleration (pinocchio kinematics) vanishes
    close(rig.pin.foot_acceleration(q, qd, qdd), np.zeros(2))


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_impact_map_matches_pinocchio_impulse_dynamics(rig, q, qd):
    qd_plus, impulse = rig.mp.impact_map(q, qd)
    v_pin, imp_pin = rig.pin.impulse_dynamics(q, qd)
    close(qd_plus, v_pin)
    close(impulse, imp_pin)
    close(rig.pin.contact_jacobian(q) @ qd_plus, np.zeros(2))
    assert rig.pin.kinetic_energy(q, qd_plus) <= rig.pin.kinetic_energy(q, qd) + 1e-12


# ---------------------------------------------------------------------------------------------
# energies and momenta
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_energies_and_com_match_pinocchio(rig, q, qd):
    close(rig.mp.kinetic_energy(q, qd), rig.pin.kinetic_energy(q, qd))
    close(rig.mp.potential_energy(q), rig.pin.potential_energy(q))
    close(rig.mp.energy(q, qd), rig.pin.kinetic_energy(q, qd) + rig.pin.potential_energy(q))
    close(rig.mp.com(q), rig.pin.com(q))


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_momenta_match_pinocchio(rig, q, qd):
    p = rig.mp.linear_momentum(q, qd)
    close(p, rig.pin.total_mass * rig.pin.com_velocity(q, qd))
    p_pin, L_pin = rig.pin.centroidal_momentum(q, qd)
    close(p, p_pin)
    close(rig.mp.angular_momentum(q, qd), L_pin)


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy(), tau=tau_strategy())
def test_momentum_rates_match_pinocchio(rig, q, qd, tau):
    """Pinocchio's centroidal momentum rate along our accelerations equals the external
    wrench: gravity in flight (for any joint torques), gravity + foot force in stance."""
    mg = np.array([0.0, -rig.params.total_mass])
    qdd, _ = rig.mp.forward_dynamics(q, qd, tau, stance=False)
    dp, dL = rig.pin.centroidal_momentum_rate(q, qd, qdd)
    close(dp, mg)
    close(dL, 0.0)
    close(rig.pin.com_acceleration(q, qd, qdd), [0.0, -1.0])

    qdd, lam = rig.mp.forward_dynamics(q, qd, tau, stance=True)
    dp, dL = rig.pin.centroidal_momentum_rate(q, qd, qdd)
    close(dp, mg + lam)
    r = rig.pin.foot(q) - rig.pin.com(q)
    close(dL, r[0] * lam[1] - r[1] * lam[0])
