"""Physics self-consistency of monopod.Monopod, with no third-party dynamics library.

The model's outputs are checked against each other and against mechanics: M symmetric positive
definite; Jc, Jc' q' and h's Coriolis part against finite differences of foot(q) and M(q); the
gravity part of h against the gradient of the potential energy; the equations of motion and the
stance constraint satisfied by forward_dynamics; the plastic impact map's properties (Carnot's
energy loss); momentum and energy balances along the flow in flight and stance.

Finite differences use a 5-point central stencil (truncation O(h^4), h = 1e-3), accurate to
about 1e-9 here; their tolerance is 1e-8 (scaled by the magnitude where it exceeds 1).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from oracles import close, q_strategy, qd_strategy, tau_strategy

from monopod import Monopod, RobotParams

TOL = 1e-10  # exact identities
FD_TOL = 1e-8  # finite-difference checks
FD_H = 1e-3
SETTINGS = settings(max_examples=50, deadline=None)
S_T = np.vstack([np.zeros((3, 2)), np.eye(2)])  # S^T, S = [0_{2x3} I_2]


@pytest.fixture(scope="module", params=["reference", "remy2011"])
def mp(request) -> Monopod:
    return Monopod(RobotParams.named(request.param))




def ddt(f, h=FD_H):
    """d/dt f(t) at t = 0 by the 5-point central difference."""
    return (f(-2 * h) - 8 * f(-h) + 8 * f(h) - f(2 * h)) / (12 * h)


def cross2(r, f):
    return r[0] * f[1] - r[1] * f[0]


# ---------------------------------------------------------------------------------------------
# kinematics and the structure of M and h
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(q=q_strategy())
def test_mass_matrix_symmetric_positive_definite(mp, q):
    M = mp.mass_matrix(q)
    assert np.array_equal(M, M.T)
    ev = np.linalg.eigvalsh(M)
    assert ev.min() > 1e-4, ev
    # the translational block is the total mass, the (l, l) entry the shank mass
    close(M[:2, :2], mp.params.total_mass * np.eye(2))
    close(M[4, 4], mp.params.m3)


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_contact_jacobian_is_derivative_of_foot(mp, q, qd):
    J = mp.contact_jacobian(q)
    J_fd = np.column_stack([ddt(lambda t, i=i: mp.foot(q + t * np.eye(5)[i])) for i in range(5)])
    close(J, J_fd, FD_TOL)
    # foot velocity along the flow
    close(J @ qd, ddt(lambda t: mp.foot(q + t * qd)), FD_TOL)


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_jdot_qd_is_derivative_of_jacobian_along_qd(mp, q, qd):
    jd = mp.contact_jacobian_dot_qd(q, qd)
    close(jd, ddt(lambda t: mp.contact_jacobian(q + t * qd) @ qd), FD_TOL)
    # and the second derivative of the foot position along a straight line in q
    h = FD_H
    f = mp.foot
    d2 = (-f(q + 2 * h * qd) + 16 * f(q + h * qd) - 30 * f(q) + 16 * f(q - h * qd)
          - f(q - 2 * h * qd)) / (12 * h * h)
    close(jd, d2, 1e-7)  # O(h^4) truncation, O(eps/h^2) = 1e-10 rounding


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_kinetic_energy_is_quadratic_form_of_M(mp, q, qd):
    close(mp.kinetic_energy(q, qd), 0.5 * qd @ mp.mass_matrix(q) @ qd)
    close(mp.energy(q, qd), mp.kinetic_energy(q, qd) + mp.potential_energy(q))
    # potential energy = total mass * g * COM height (g = 1)
    close(mp.potential_energy(q), mp.params.total_mass * mp.com(q)[1])


@SETTINGS
@given(q=q_strategy())
def test_gravity_part_of_h_is_potential_gradient(mp, q):
    g = mp.bias(q, np.zeros(5))
    g_fd = np.array([ddt(lambda t, i=i: mp.potential_energy(q + t * np.eye(5)[i]))
                     for i in range(5)])
    close(g, g_fd, FD_TOL)
    # planar robot: gravity does not push the floating base sideways, and lifts it by m g
    close(g[:2], [0.0, mp.params.total_mass])


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_coriolis_part_of_h_from_lagrange(mp, q, qd):
    """h(q, q') - h(q, 0) = M'(q) q' - dT/dq (Lagrange), with M' and dT/dq by differences."""
    c = mp.bias(q, qd) - mp.bias(q, np.zeros(5))
    Mdot_qd = ddt(lambda t: mp.mass_matrix(q + t * qd)) @ qd
    dT_dq = np.array([ddt(lambda t, i=i: mp.kinetic_energy(q + t * np.eye(5)[i], qd))
                      for i in range(5)])
    close(c, Mdot_qd - dT_dq, FD_TOL)
    # quadratic in the velocities
    close(mp.bias(q, 2.0 * qd) - mp.bias(q, np.zeros(5)), 4.0 * c)
    # power of the Coriolis forces vanishes (M' - 2C skew symmetric => q'^T (C q') = q'^T M' q'/2)
    close(qd @ c, 0.5 * qd @ Mdot_qd, FD_TOL)


# ---------------------------------------------------------------------------------------------
# forward dynamics
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(q=q_strategy(), qd=qd_strategy(), tau=tau_strategy())
def test_flight_dynamics_satisfy_equations_of_motion(mp, q, qd, tau):
    qdd, lam = mp.forward_dynamics(q, qd, tau, stance=False)
    assert np.array_equal(lam, [0.0, 0.0])
    res = mp.mass_matrix(q) @ qdd + mp.bias(q, qd) - S_T @ tau
    close(res, np.zeros(5), TOL * max(1.0, np.abs(qdd).max()))


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy(), tau=tau_strategy())
def test_stance_dynamics_satisfy_constraint_and_equations_of_motion(mp, q, qd, tau):
    qdd, lam = mp.forward_dynamics(q, qd, tau, stance=True)
    J = mp.contact_jacobian(q)
    scale = max(1.0, np.abs(qdd).max(), np.abs(lam).max())
    close(J @ qdd + mp.contact_jacobian_dot_qd(q, qd), np.zeros(2), TOL * scale)
    res = mp.mass_matrix(q) @ qdd + mp.bias(q, qd) - S_T @ tau - J.T @ lam
    close(res, np.zeros(5), TOL * scale)


# ---------------------------------------------------------------------------------------------
# plastic impact
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_impact_map_is_plastic_projection(mp, q, qd):
    qd_plus, imp = mp.impact_map(q, qd)
    M = mp.mass_matrix(q)
    J = mp.contact_jacobian(q)
    scale = max(1.0, np.abs(qd).max())
    # the foot stops; the velocity jump is the impulse through the foot
    close(J @ qd_plus, np.zeros(2), TOL * scale)
    close(M @ (qd_plus - qd), J.T @ imp, TOL * scale)
    # kinetic energy never increases, and the loss is the energy of the velocity jump (Carnot)
    T0, T1 = mp.kinetic_energy(q, qd), mp.kinetic_energy(q, qd_plus)
    assert T1 <= T0 + 1e-12
    dv = qd - qd_plus
    close(T0 - T1, 0.5 * dv @ M @ dv, TOL * max(1.0, T0))
    # a second impact changes nothing (projection)
    qd_2, imp_2 = mp.impact_map(q, qd_plus)
    close(qd_2, qd_plus, TOL * scale)
    close(imp_2, np.zeros(2), TOL * scale)
    # positions untouched: the COM velocity jump is the impulse over the total mass
    close(mp.linear_momentum(q, qd_plus) - mp.linear_momentum(q, qd), imp, TOL * scale)


# ---------------------------------------------------------------------------------------------
# balance laws along the flow (finite differences in time)
# ---------------------------------------------------------------------------------------------
def _along(q, qd, qdd):
    return lambda t: (q + t * qd, qd + t * qdd)


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy())
def test_flight_momentum_rates(mp, q, qd):
    """Ballistic flight with tau = 0: d p/dt = (0, -m g), d L_com/dt = 0."""
    qdd, _ = mp.forward_dynamics(q, qd, np.zeros(2), stance=False)
    s = _along(q, qd, qdd)
    close(ddt(lambda t: mp.linear_momentum(*s(t))), [0.0, -mp.params.total_mass], FD_TOL)
    close(ddt(lambda t: mp.angular_momentum(*s(t))), 0.0, FD_TOL)
    close(ddt(lambda t: mp.com(s(t)[0])), mp.linear_momentum(q, qd)
          / mp.params.total_mass, FD_TOL)


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy(), tau=tau_strategy())
def test_flight_momentum_rates_with_joint_torques(mp, q, qd, tau):
    """Internal (joint) torques change neither momentum."""
    qdd, _ = mp.forward_dynamics(q, qd, tau, stance=False)
    s = _along(q, qd, qdd)
    close(ddt(lambda t: mp.linear_momentum(*s(t))), [0.0, -mp.params.total_mass], FD_TOL)
    close(ddt(lambda t: mp.angular_momentum(*s(t))), 0.0, FD_TOL)


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy(), tau=tau_strategy())
def test_stance_momentum_rates(mp, q, qd, tau):
    """Stance: d p/dt = lambda + m g, d L_com/dt = (foot - com) x lambda."""
    qdd, lam = mp.forward_dynamics(q, qd, tau, stance=True)
    s = _along(q, qd, qdd)
    scale = max(1.0, np.abs(qdd).max())
    dp = ddt(lambda t: mp.linear_momentum(*s(t)))
    close(dp, lam + [0.0, -mp.params.total_mass], FD_TOL * scale)
    dL = ddt(lambda t: mp.angular_momentum(*s(t)))
    close(dL, cross2(mp.foot(q) - mp.com(q), lam), FD_TOL * scale)


@SETTINGS
@given(q=q_strategy(), qd=qd_strategy(), tau=tau_strategy())
def test_energy_rate_is_joint_power(mp, q, qd, tau):
    """dE/dt = tau . (alpha', l') in flight, and in stance once the foot is at rest (the
    pinned foot's force does no work)."""
    qdd, _ = mp.forward_dynamics(q, qd, tau, stance=False)
    s = _along(q, qd, qdd)
    scale = max(1.0, np.abs(qdd).max())
    close(ddt(lambda t: mp.energy(*s(t))), tau @ qd[3:], FD_TOL * scale)

    qd0, _ = mp.impact_map(q, qd)  # a stance state: foot velocity zero
    qdd, _ = mp.forward_dynamics(q, qd0, tau, stance=True)
    s = _along(q, qd0, qdd)
    scale = max(1.0, np.abs(qdd).max())
    close(ddt(lambda t: mp.energy(*s(t))), tau @ qd0[3:], FD_TOL * scale)
    # the foot stays at rest to first order along the stance flow
    close(ddt(lambda t: mp.contact_jacobian(s(t)[0]) @ s(t)[1]),
          np.zeros(2), FD_TOL * scale)
