"""Independent oracle models of the planar monopod (docs/model.md), for tests and benchmarks.

Two third-party rigid-body libraries describe the same robot as ``monopod.Monopod`` without
sharing any code or symbolic derivation with it:

* ``pinocchio_model(params)`` / ``PinocchioOracle(params)`` -- a Pinocchio kinematic tree.
* ``mujoco_model(params)`` / ``mujoco_xml(params)`` -- a MuJoCo MJCF model.

Both use the generalized coordinates of the package unchanged: q = [x, y, phi, alpha, l],
q' likewise (``q_pin = q``, ``qpos = q``, ``qvel = q'``; no reordering, no quaternions).

Pinocchio tree (planar plane = Pinocchio x-y plane, out-of-plane axis z, gravity (0, -1, 0)):

    universe -PX(x)-> -PY(y)-> -RZ(phi)-> [main body m1, j1 at the joint origin]
             -RZ(alpha), same origin-> [thigh m2, j2, COM (0, -l2, 0)]
             -PrismaticUnaligned(axis (0, -1, 0), value l)-> [shank m3, j3, COM (0, +l3, 0)]
             + frame "foot" at the prismatic joint origin.

The hip frame's -y axis is e(gamma) = (sin gamma, -cos gamma) with gamma = phi + alpha, so
the thigh COM is at hip + l2 e, the shank's joint origin (= the foot) at hip + l e and the
shank COM at hip + (l - l3) e. Rotational inertias are diag(eps, eps, j): only the z entry can
matter because every angular velocity is along z.

MuJoCo MJCF (axis mapping, planar -> MuJoCo world):

    planar x  -> MuJoCo +x
    planar y  -> MuJoCo +z  (up; gravity "0 0 -1", |g| = 1 in normalized units)
    planar counter-clockwise rotation (x towards y) -> rotation about MuJoCo -y
      (hinge axis "0 -1 0": it turns +x towards +z)
    leg direction e = (sin gamma, -cos gamma) -> MuJoCo (sin gamma, 0, -cos gamma),
      i.e. the body-frame axis "0 0 -1" of the thigh.

Joints, in qpos/qvel order: slide "x" (axis 1 0 0), slide "y" (axis 0 0 1), hinge "phi"
(axis 0 -1 0) -- all three on the main body -- hinge "alpha" (axis 0 -1 0) on the thigh and
slide "l" (axis 0 0 -1) on the shank, whose body origin is therefore the foot. The inertias
are ``diaginertia="j j j"``: the in-plane entry (MuJoCo y) is the planar inertia j, and the
other two are irrelevant to planar motion but must satisfy MuJoCo's triangle inequality.
All geoms are visual only (contype = conaffinity = 0, no mass: explicit <inertial>), and there
is no floor, so ``qfrc_bias`` and ``mj_fullM`` are the rigid-body h(q, q') and M(q) exactly.
"""

from __future__ import annotations

import numpy as np

try:  # the oracles are optional test dependencies
    import pinocchio as pin
except ImportError:  # pragma: no cover
    pin = None
try:
    import mujoco
except ImportError:  # pragma: no cover
    mujoco = None

__all__ = [
    "PinocchioOracle",
    "mujoco_bias",
    "mujoco_foot",
    "mujoco_foot_jacobian",
    "mujoco_forward_dynamics",
    "mujoco_mass_matrix",
    "mujoco_model",
    "mujoco_xml",
    "pinocchio_model",
    "q_strategy",
    "qd_strategy",
    "random_states",
    "tau_strategy",
]

NQ = 5


# ---------------------------------------------------------------------------------------------
# Pinocchio
# ---------------------------------------------------------------------------------------------
def pinocchio_model(params, eps: float = 1e-6):
    """(model, foot_frame_id, foot_joint_id) of the monopod as a Pinocchio kinematic tree."""
    if pin is None:  # pragma: no cover
        raise ImportError("pinocchio is required for the Pinocchio oracle")

    def inertia(m, com, j):
        return pin.Inertia(float(m), np.array(com, dtype=float), np.diag([eps, eps, float(j)]))

    eye = pin.SE3.Identity()
    model = pin.Model()
    model.name = "monopod"
    jx = model.addJoint(0, pin.JointModelPX(), eye, "x")
    jy = model.addJoint(jx, pin.JointModelPY(), eye, "y")
    jphi = model.addJoint(jy, pin.JointModelRZ(), eye, "phi")
    model.appendBodyToJoint(jphi, inertia(params.m1, [0.0, 0.0, 0.0], params.j1), eye)
    jalpha = model.addJoint(jphi, pin.JointModelRZ(), eye, "alpha")
    model.appendBodyToJoint(jalpha, inertia(params.m2, [0.0, -params.l2, 0.0], params.j2), eye)
    jl = model.addJoint(jalpha, pin.JointModelPrismaticUnaligned(0.0, -1.0, 0.0), eye, "l")
    model.appendBodyToJoint(jl, inertia(params.m3, [0.0, params.l3, 0.0], params.j3), eye)
    foot = model.addFrame(pin.Frame("foot", jl, eye, pin.FrameType.OP_FRAME), False)
    model.gravity.linear = np.array([0.0, -1.0, 0.0])
    # our q ordering = Pinocchio's (each joint has one configuration and one velocity entry)
    assert model.nq == NQ and model.nv == NQ
    assert [model.idx_qs[i] for i in range(1, 6)] == [0, 1, 2, 3, 4]
    assert [model.idx_vs[i] for i in range(1, 6)] == [0, 1, 2, 3, 4]
    return model, foot, jl


class PinocchioOracle:
    """Our Monopod's quantities computed with Pinocchio's algorithms (numpy in and out)."""

    def __init__(self, params, eps: float = 1e-6) -> None:
        self.params = params
        self.model, self.foot_id, self.foot_joint = pinocchio_model(params, eps)
        self.data = self.model.createData()
        self.total_mass = float(pin.computeTotalMass(self.model))
        self.LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    # -- rigid-body terms ---------------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        M = pin.crba(self.model, self.data, np.asarray(q, float)).copy()
        return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle only

    def bias(self, q, qd) -> np.ndarray:
        return pin.rnea(self.model, self.data, np.asarray(q, float), np.asarray(qd, float),
                        np.zeros(NQ)).copy()

    def gravity(self, q) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, float)).copy()

    def tau_full(self, tau) -> np.ndarray:
        """S^T tau: the two actuator efforts on (alpha, l)."""
        t = np.zeros(NQ)
        t[3:] = tau
        return t

    # -- foot kinematics ----------------------------------------------------------------------
    def foot(self, q) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        return self.data.oMf[self.foot_id].translation[:2].copy()

    def contact_jacobian(self, q) -> np.ndarray:
        J = pin.computeFrameJacobian(self.model, self.data, np.asarray(q, float), self.foot_id,
                                     self.LWA)
        return J[:2].copy()

    def foot_jacobian_3d(self, q) -> np.ndarray:
        J = pin.computeFrameJacobian(self.model, self.data, np.asarray(q, float), self.foot_id,
                                     self.LWA)
        return J[:3].copy()

    def contact_jacobian_dot_qd(self, q, qd) -> np.ndarray:
        """Jc' q' = the foot's classical (world) acceleration at q'' = 0."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, float), np.asarray(qd, float),
                              np.zeros(NQ))
        pin.updateFramePlacements(self.model, self.data)
        a = pin.getFrameClassicalAcceleration(self.model, self.data, self.foot_id, self.LWA)
        return a.linear[:2].copy()

    def foot_acceleration(self, q, qd, qdd) -> np.ndarray:
        pin.forwardKinematics(self.model, self.data, np.asarray(q, float), np.asarray(qd, float),
                              np.asarray(qdd, float))
        pin.updateFramePlacements(self.model, self.data)
        a = pin.getFrameClassicalAcceleration(self.model, self.data, self.foot_id, self.LWA)
        return a.linear[:2].copy()

    # -- energies and momenta -----------------------------------------------------------------
    def kinetic_energy(self, q, qd) -> float:
        return float(pin.computeKineticEnergy(self.model, self.data, np.asarray(q, float),
                                              np.asarray(qd, float)))

    def potential_energy(self, q) -> float:
        return float(pin.computePotentialEnergy(self.model, self.data, np.asarray(q, float)))

    def com(self, q) -> np.ndarray:
        return pin.centerOfMass(self.model, self.data, np.asarray(q, float))[:2].copy()

    def com_velocity(self, q, qd) -> np.ndarray:
        pin.centerOfMass(self.model, self.data, np.asarray(q, float), np.asarray(qd, float))
        return self.data.vcom[0][:2].copy()

    def com_acceleration(self, q, qd, qdd) -> np.ndarray:
        pin.centerOfMass(self.model, self.data, np.asarray(q, float), np.asarray(qd, float),
                         np.asarray(qdd, float))
        return self.data.acom[0][:2].copy()

    def centroidal_momentum(self, q, qd) -> tuple[np.ndarray, float]:
        """(linear momentum (x, y), angular momentum about the COM (z))."""
        hg = pin.computeCentroidalMomentum(self.model, self.data, np.asarray(q, float),
                                           np.asarray(qd, float))
        return hg.linear[:2].copy(), float(hg.angular[2])

    def centroidal_momentum_rate(self, q, qd, qdd) -> tuple[np.ndarray, float]:
        """Time derivative of the centroidal momentum along (q', q'')."""
        dhg = pin.computeCentroidalMomentumTimeVariation(
            self.model, self.data, np.asarray(q, float), np.asarray(qd, float),
            np.asarray(qdd, float))
        return dhg.linear[:2].copy(), float(dhg.angular[2])

    # -- constrained dynamics -----------------------------------------------------------------
    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """Unconstrained (flight) accelerations by ABA."""
        return pin.aba(self.model, self.data, np.asarray(q, float), np.asarray(qd, float),
                       self.tau_full(tau)).copy()

    def stance_dynamics_kkt(self, q, qd, tau) -> tuple[np.ndarray, np.ndarray]:
        """(q'', lambda) from Pinocchio's KKT solve with the 2x5 foot Jacobian and drift."""
        J = self.contact_jacobian(q)
        drift = self.contact_jacobian_dot_qd(q, qd)
        qdd = pin.forwardDynamics(self.model, self.data, np.asarray(q, float),
                                  np.asarray(qd, float), self.tau_full(tau), J, drift, 0.0)
        return np.array(qdd), np.array(self.data.lambda_c)

    def stance_dynamics_constraint(self, q, qd, tau, mu: float = 1e-10,
                                   iters: int = 200) -> tuple[np.ndarray, np.ndarray]:
        """(q'', lambda) from pin.constraintDynamics with a 3D point contact on the foot.

        The planar robot cannot move out of plane, so the contact's z row is void; the
        proximal iterations (mu > 0) resolve that rank deficiency.
        """
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, self.model, self.foot_joint,
                                      pin.SE3.Identity(), self.LWA)
        models = pin.StdVec_RigidConstraintModel()
        models.append(cm)
        datas = pin.StdVec_RigidConstraintData()
        datas.append(cm.createData())
        pin.initConstraintDynamics(self.model, self.data, models, datas)
        prox = pin.ProximalSettings(1e-14, mu, iters)
        qdd = pin.constraintDynamics(self.model, self.data, np.asarray(q, float),
                                     np.asarray(qd, float), self.tau_full(tau), models, datas,
                                     prox)
        lam = np.array(self.data.lambda_c)[:2]
        return np.array(qdd), lam

    def impulse_dynamics(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """(q'+, impulse) of a plastic impact (r_coeff = 0) with the 2x5 foot Jacobian."""
        J = self.contact_jacobian(q)
        v = pin.impulseDynamics(self.model, self.data, np.asarray(q, float),
                                np.asarray(qd, float), J, 0.0, 0.0)
        return np.array(v), np.array(self.data.impulse_c)


# ---------------------------------------------------------------------------------------------
# MuJoCo
# ---------------------------------------------------------------------------------------------
_MJCF = """<mujoco model="monopod">
  <!-- planar (x, y) -> MuJoCo (x, z); planar CCW rotation -> about MuJoCo -y; see oracles.py -->
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -1" timestep="{timestep}">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="main" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0" pos="0 0 0"/>
      <joint name="y" type="slide" axis="0 0 1" pos="0 0 0"/>
      <joint name="phi" type="hinge" axis="0 -1 0" pos="0 0 0"/>
      <inertial pos="0 0 0" mass="{m1!r}" diaginertia="{j1!r} {j1!r} {j1!r}"/>
      <geom name="main" type="box" size="0.15 0.05 0.08" contype="0" conaffinity="0"
            mass="0" rgba="0.3 0.4 0.8 1"/>
      <body name="thigh" pos="0 0 0">
        <joint name="alpha" type="hinge" axis="0 -1 0" pos="0 0 0"/>
        <inertial pos="0 0 {thigh_z!r}" mass="{m2!r}" diaginertia="{j2!r} {j2!r} {j2!r}"/>
        <geom name="thigh" type="capsule" fromto="0 0 0 0 0 {thigh_end!r}" size="0.03"
              contype="0" conaffinity="0" mass="0" rgba="0.8 0.4 0.3 1"/>
        <body name="shank" pos="0 0 0">
          <joint name="l" type="slide" axis="0 0 -1" pos="0 0 0"/>
          <inertial pos="0 0 {shank_z!r}" mass="{m3!r}" diaginertia="{j3!r} {j3!r} {j3!r}"/>
          <geom name="shank" type="capsule" fromto="0 0 0 0 0 {shank_top!r}" size="0.015"
                contype="0" conaffinity="0" mass="0" rgba="0.3 0.8 0.4 1"/>
          <site name="foot" pos="0 0 0" size="0.02"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def mujoco_xml(params, timestep: float = 1e-3) -> str:
    """The MJCF text of the monopod (axis mapping in this module's docstring)."""
    return _MJCF.format(
        timestep=float(timestep),
        m1=float(params.m1), j1=float(params.j1),
        m2=float(params.m2), j2=float(params.j2), thigh_z=-float(params.l2),
        thigh_end=-0.5 * float(params.l0),
        m3=float(params.m3), j3=float(params.j3), shank_z=float(params.l3),
        shank_top=0.5 * float(params.l0),
    )


def mujoco_model(params, timestep: float = 1e-3):
    """mujoco.MjModel of the monopod; qpos = q = [x, y, phi, alpha, l], qvel = q'."""
    if mujoco is None:  # pragma: no cover
        raise ImportError("mujoco is required for the MuJoCo oracle")
    m = mujoco.MjModel.from_xml_string(mujoco_xml(params, timestep))
    assert m.nq == NQ and m.nv == NQ
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(NQ)] == [
        "x", "y", "phi", "alpha", "l"]
    return m


def _set_state(m, d, q, qd) -> None:
    d.qpos[:] = q
    d.qvel[:] = qd
    d.qacc[:] = 0.0
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)


def mujoco_mass_matrix(m, d, q) -> np.ndarray:
    """Dense M(q) from MuJoCo (mj_forward, then mj_fullM)."""
    _set_state(m, d, q, np.zeros(NQ))
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M


def mujoco_bias(m, d, q, qd) -> np.ndarray:
    """h(q, q') = Coriolis + centrifugal + gravity from MuJoCo (qfrc_bias after mj_forward)."""
    _set_state(m, d, q, qd)
    return d.qfrc_bias.copy()


def mujoco_foot(m, d, q) -> np.ndarray:
    """Foot position in planar coordinates (MuJoCo x, z)."""
    _set_state(m, d, q, np.zeros(NQ))
    p = d.site("foot").xpos
    return np.array([p[0], p[2]])


def mujoco_foot_jacobian(m, d, q) -> np.ndarray:
    """2x5 world Jacobian of the foot site in planar coordinates (rows MuJoCo x, z)."""
    _set_state(m, d, q, np.zeros(NQ))
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, jacr, m.site("foot").id)
    return jacp[[0, 2]].copy()


def mujoco_forward_dynamics(m, d, q, qd, tau) -> np.ndarray:
    """Flight accelerations q'' with the actuator efforts tau = [tau_alpha, tau_l]."""
    d.qfrc_applied[:] = 0.0
    d.qfrc_applied[3:] = tau
    _set_state(m, d, q, qd)
    qdd = d.qacc.copy()
    d.qfrc_applied[:] = 0.0
    return qdd


# ---------------------------------------------------------------------------------------------
# Random physical states for property tests (hypothesis strategies)
# ---------------------------------------------------------------------------------------------
# |x| < 5, 0.3 < y < 3, |phi|, |alpha| < 1.5, 0.5 < l < 1.5, |velocities| < 3; actuator
# efforts around the real robot's limits (7 N m ~ 1.0, 242 N ~ 10.2 normalized).
Q_BOUNDS = ((-5.0, 5.0), (0.3, 3.0), (-1.5, 1.5), (-1.5, 1.5), (0.5, 1.5))
QD_BOUND = 3.0
TAU_BOUNDS = ((-1.5, 1.5), (-12.0, 12.0))


def _floats(lo, hi):
    from hypothesis import strategies as st

    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, exclude_min=True,
                     exclude_max=True)


def q_strategy():
    from hypothesis import strategies as st

    return st.tuples(*(_floats(lo, hi) for lo, hi in Q_BOUNDS)).map(np.array)


def qd_strategy():
    from hypothesis import strategies as st

    return st.tuples(*(_floats(-QD_BOUND, QD_BOUND) for _ in range(NQ))).map(np.array)


def tau_strategy():
    from hypothesis import strategies as st

    return st.tuples(*(_floats(lo, hi) for lo, hi in TAU_BOUNDS)).map(np.array)


def random_states(n: int, seed: int = 0):
    """n uniform random (q, q', tau) in the same ranges (for scripts and benchmarks)."""
    rng = np.random.default_rng(seed)
    lo = np.array([b[0] for b in Q_BOUNDS])
    hi = np.array([b[1] for b in Q_BOUNDS])
    q = rng.uniform(lo, hi, (n, NQ))
    qd = rng.uniform(-QD_BOUND, QD_BOUND, (n, NQ))
    tlo = np.array([b[0] for b in TAU_BOUNDS])
    thi = np.array([b[1] for b in TAU_BOUNDS])
    tau = rng.uniform(tlo, thi, (n, 2))
    return q, qd, tau


def close(a, b, tol=1e-10):  # the oracle tests' tolerance
    """Assert |a - b| <= tol * max(1, |b|) elementwise-max, with a helpful message."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    err = float(np.max(np.abs(a - b)))
    scale = max(1.0, float(np.max(np.abs(b))))
    assert err <= tol * scale, f"max error {err:.3e} (scale {scale:.3g})\n{a}\n{b}"
    return err


def assert_energy_account_closes(model, s0, run, abs_tol: float = 1e-8) -> None:
    """The energy account (`simulator.energy_account`) at every event and at the end of `run`
    equals its start's (`s0`, a State), and each joint's positive motor work bounds its net
    work from above: the physics every actuation must keep."""
    import pytest

    from monopod.simulator import core, energy_account

    e0 = energy_account(model, s0.vector())
    for z in [e["z"] for e in run.events()] + [run.final_state]:
        assert energy_account(model, z) == pytest.approx(e0, abs=abs_tol)
    z = run.final_state
    assert z[core.W_POS_A] >= z[core.W_NET_A] and z[core.W_POS_L] >= z[core.W_NET_L]
