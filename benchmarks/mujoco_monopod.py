"""An equivalent MuJoCo model of the planar monopod, for the simulator benchmark.

Normalized units throughout (m0 = 1, l0 = 1, g = 1), the same as ``monopod``; the step size is
given in physical seconds and converted with ``params.units.time_s``.

Axis mapping (planar picture of docs/model.md -> MuJoCo world):

    planar x (forward)        -> MuJoCo +x
    planar y (up)             -> MuJoCo +z            gravity "0 0 -1" (|g| = 1)
    planar CCW angle (x -> y) -> hinge axis "0 -1 0"  (a positive angle turns +x towards +z,
                                                       so phi and alpha keep their sign)
    leg direction e(gamma) = (sin gamma, -cos gamma)  -> (sin gamma, 0, -cos gamma), the
                                                       thigh frame's "0 0 -1" axis

Joints in qpos/qvel order are exactly q = [x, y, phi, alpha, l] (qpos = q, qvel = q'):
slide "x" (1 0 0), slide "y" (0 0 1), hinge "phi" (0 -1 0) on the main body; hinge "alpha"
(0 -1 0) on the thigh; slide "l" (0 0 -1) on the shank, whose body origin is therefore the
foot (at distance l from the hip along e). Bodies: main m1, j1 at the hip; thigh m2, j2 with
its COM at l2 along e; shank m3, j3 with its COM at l3 back towards the hip (= l - l3 from the
hip). diaginertia "j j j": only the entry about MuJoCo y acts in planar motion.

Actuation: two motors (gear 1, unlimited ctrl) on alpha and l, so ctrl = tau = [tau_alpha,
tau_l] exactly as the force-level SEA of the package delivers it (the SEA dynamics are
not simulated; no joint damping, stiffness, armature or limits).

Contact: the only colliding pair is a small sphere at the foot (radius FOOT_R) and a ground
plane lowered by FOOT_R, so the sphere touches the ground when the point foot reaches y = 0
(the package's point foot on flat terrain). MuJoCo's soft contact, made stiff and strongly
overdamped so that a touch-down behaves like the package's plastic impact: solref given
directly as (-stiffness, -damping) = (-SOLREF_K, -SOLREF_B) in normalized units (reference
acceleration -B v - K r; damping ratio about B / (2 sqrt K) = 1.8; B dt = 0.58 at 0.5 ms),
solimp = (0.99, 0.999, 0.001) (impedance near 1 from the first 1e-3 l0 of penetration);
condim 3 with friction MU = 1.0 (monopod's default Coulomb coefficient). Measured on the
Raibert run: penetration 0.1 mm median in stance, 0.8 mm peak at impact (l0 = 290 mm).
With the usual time-constant form
solref = (2 dt, 1) the foot pops out of the ~1.5 mm it penetrates in the step of impact
(re-contact 1-6 ms later, about two bounces per touch-down), and damping B >= 300 bounces too;
both make the hopper's gait differ from the plastic-impact model. Integrator: MuJoCo's default
semi-implicit Euler.
"""

from __future__ import annotations

import mujoco
import numpy as np

FOOT_R = 0.01  # l0 (2.9 mm)
SOLREF_K = 3000.0  # contact stiffness [g / l0 per l0 of penetration, normalized]
SOLREF_B = 200.0  # contact damping [1 / time unit]
MU = 1.0  # Coulomb friction, as monopod's default

_MJCF = """<mujoco model="monopod-bench">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -1" timestep="{dt!r}" integrator="Euler"/>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" pos="0 0 {ground_z!r}" contype="1"
          conaffinity="1" condim="3" friction="{mu!r} 0.005 0.0001" solref="{solref}"
          solimp="0.99 0.999 0.001"/>
    <body name="main" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 0 1"/>
      <joint name="phi" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0" mass="{m1!r}" diaginertia="{j1!r} {j1!r} {j1!r}"/>
      <body name="thigh" pos="0 0 0">
        <joint name="alpha" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 {thigh_z!r}" mass="{m2!r}" diaginertia="{j2!r} {j2!r} {j2!r}"/>
        <body name="shank" pos="0 0 0">
          <joint name="l" type="slide" axis="0 0 -1"/>
          <inertial pos="0 0 {l3!r}" mass="{m3!r}" diaginertia="{j3!r} {j3!r} {j3!r}"/>
          <geom name="foot" type="sphere" size="{r!r}" contype="1" conaffinity="1" condim="3"
                friction="{mu!r} 0.005 0.0001" solref="{solref}" solimp="0.99 0.999 0.001"
                mass="0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="hip" joint="alpha" gear="1" ctrllimited="false"/>
    <motor name="leg" joint="l" gear="1" ctrllimited="false"/>
  </actuator>
</mujoco>
"""


def mjcf(params, dt_s: float = 0.5e-3) -> str:
    """MJCF text of the monopod; dt_s is the physical step (converted to normalized time)."""
    dt = dt_s / params.units.time_s
    return _MJCF.format(
        dt=dt, solref=f"{-SOLREF_K!r} {-SOLREF_B!r}", ground_z=-FOOT_R, r=FOOT_R, mu=MU,
        m1=float(params.m1), j1=float(params.j1),
        m2=float(params.m2), j2=float(params.j2), thigh_z=-float(params.l2),
        m3=float(params.m3), j3=float(params.j3), l3=float(params.l3),
    )


def model(params, dt_s: float = 0.5e-3) -> mujoco.MjModel:
    m = mujoco.MjModel.from_xml_string(mjcf(params, dt_s))
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    assert names == ["x", "y", "phi", "alpha", "l"] and m.nq == m.nv == 5 and m.nu == 2
    return m


# log columns (one row per control tick, at the tick's start, like monopod's log)
NCOL = 14  # t, qpos[5], qvel[5], ctrl[2], phase


def run_closed_loop(m, d, q0, qd0, step, cparams, cstate, n_ticks: int, substeps: int,
                    dt_ctrl: float):
    """Closed loop at the control rate: the compiled control law `step` (the package's
    CompiledController signature) is called from Python each tick with phase = 1 when the
    foot touches the ground, its torques are held (ZOH) over `substeps` mj_step calls, and
    one row is logged per tick into a preallocated array.

    Returns (log, touchdown tick indices, fell tick or -1)."""
    mujoco.mj_resetData(m, d)
    d.qpos[:] = q0
    d.qvel[:] = qd0
    mujoco.mj_forward(m, d)
    log = np.zeros((n_ticks, NCOL))
    qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
    cmd = np.zeros(4)
    u = np.zeros(2)
    mj_step = mujoco.mj_step
    prev = 0
    tds = []
    fell = -1
    for k in range(n_ticks):
        phase = 1 if d.ncon > 0 else 0
        if phase and not prev:
            tds.append(k)
        prev = phase
        step(k * dt_ctrl, qpos, qvel, u, phase, cparams, cstate, cmd)
        ctrl[0] = cmd[0]
        ctrl[1] = cmd[1]
        row = log[k]
        row[0] = k * dt_ctrl
        row[1:6] = qpos
        row[6:11] = qvel
        row[11] = cmd[0]
        row[12] = cmd[1]
        row[13] = phase
        mj_step(m, d, substeps)
        # the package's fall criteria (flat ground): body < 0.5 l0, |phi| > 90 deg, leg range
        if qpos[1] < 0.5 or abs(qpos[2]) > 0.5 * np.pi or not 0.5 <= qpos[4] <= 1.5:
            fell = k
            log = log[:k + 1]
            break
    return log, np.array(tds, dtype=np.int64), fell


def replay(m, d, q0, qd0, ctrl_ticks: np.ndarray, substeps: int):
    """MuJoCo's stepping alone: the recorded control sequence (held over `substeps` steps)
    replayed open loop by mujoco.rollout (the loop runs in C), states of every step returned.
    MuJoCo is deterministic, so this retraces the closed-loop run."""
    from mujoco import rollout

    mujoco.mj_resetData(m, d)
    d.qpos[:] = q0
    d.qvel[:] = qd0
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, x0, spec)
    control = np.repeat(ctrl_ticks, substeps, axis=0)[None]
    state, _ = rollout.rollout(m, d, x0[None], control)
    return state[0]


def check_flight_equivalence(params, n: int = 200, seed: int = 0):
    """Max |q''_MuJoCo - q''_monopod| and foot position difference over n random flight
    states (contact disabled), q = qpos, q' = qvel, tau = ctrl."""
    from monopod.model import _generated as gen
    from monopod.model.dynamics import forward_dynamics

    m = model(params)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    d = mujoco.MjData(m)
    p = params.array()
    rng = np.random.default_rng(seed)
    e_acc = e_foot = 0.0
    qdd = np.empty(5)
    lam = np.empty(2)
    f = np.empty(2)
    gid = m.geom("foot").id
    for _ in range(n):
        q = np.array([rng.uniform(-1, 1), rng.uniform(1, 2), rng.uniform(-1, 1),
                      rng.uniform(-1, 1), rng.uniform(0.6, 1.4)])
        qd = rng.uniform(-2, 2, 5)
        tau = rng.uniform(-2, 2, 2)
        d.qpos[:] = q
        d.qvel[:] = qd
        d.ctrl[:] = tau
        mujoco.mj_forward(m, d)
        forward_dynamics(q, qd, tau, p, False, qdd, lam)
        gen.foot(q, p, f)
        e_acc = max(e_acc, float(np.abs(qdd - d.qacc).max()))
        x = d.geom_xpos[gid]
        e_foot = max(e_foot, abs(f[0] - x[0]), abs(f[1] - x[2]))
    return e_acc, e_foot
