"""A controller compiled into the simulator loop can use the model terms that projected
inverse dynamics needs (M, h, Jc, Jc'q'), and sees exactly the logged state."""

import numpy as np
from numba import njit

from monopod import Monopod, RobotParams, terrain
from monopod.model._generated import (
    bias,
    contact_jacobian,
    contact_jacobian_dot_qd,
    mass_matrix,
)
from monopod.simulator import CompiledController, State, simulate


@njit
def _probe(t, q, qd, u, phase, prm, st, cmd):
    """Leg PD holding rest length; records M, h, Jc q', Jc' q' of every tick in st."""
    k = int(st[0])
    M = np.empty((5, 5))
    h = np.empty(5)
    J = np.empty((2, 5))
    jd = np.empty(2)
    mass_matrix(q, prm[2:], M)
    bias(q, qd, prm[2:], h)
    contact_jacobian(q, prm[2:], J)
    contact_jacobian_dot_qd(q, qd, prm[2:], jd)
    base = 1 + 7 * k
    st[base] = M[2, 3]
    st[base + 1] = h[1]
    st[base + 2] = h[4]
    st[base + 3] = J[0] @ qd
    st[base + 4] = J[1] @ qd
    st[base + 5] = jd[0]
    st[base + 6] = jd[1]
    st[0] = k + 1
    # gravity-compensated leg PD, hip PD (force level)
    cmd[0] = -prm[0] * q[3] - 0.1 * qd[3]
    cmd[1] = prm[1] * (1.0 - q[4]) - 0.5 * qd[4] + h[4]
    cmd[2] = 0.0
    cmd[3] = 0.0


P = RobotParams.reference()
PRM = np.concatenate([[3.0, 20.0], P.array()])


def _probe_run(n, height):
    """n ticks of the probe controller from an apex at `height` (its state sized for n)."""
    ctl = CompiledController(_probe, PRM, np.zeros(1 + 7 * n), "force", "probe")
    r = simulate(P, terrain.Flat(), ctl, duration=n * 1e-3 / P.units.time_s,
                 initial_state=State.apex(height, 0.05))
    return ctl, r


def test_compiled_controller_state_is_per_run():
    ctl, r = _probe_run(400, 1.15)
    assert len(r.t) == 400
    # the controller's state lives in the run, not in the object: runs stay independent
    assert ctl.state[0] == 0.0
    _, again = _probe_run(400, 1.15)
    assert np.array_equal(again.log, r.log)
    assert r.event_times("touchdown").size >= 1 and (r.phase == 1).any()


def test_in_loop_model_terms_agree_with_the_python_model():
    n = 300
    p, prm = P, PRM
    # rerun the compiled law from Python on the logged states: it must command what the
    # loop logged, and its model terms must equal the Python model's
    _, r = _probe_run(n, 1.02)
    m = Monopod(p)
    st = np.zeros(1 + 7 * n)
    cmd = np.zeros(4)
    for k in range(n):
        _probe(r.t[k], r.q[k].copy(), r.qd[k].copy(), r.u[k].copy(), int(r.phase[k]), prm, st, cmd)
        np.testing.assert_allclose(cmd[:2], r.tau[k], rtol=0, atol=1e-13)
        M = m.mass_matrix(r.q[k])
        h = m.bias(r.q[k], r.qd[k])
        J = m.contact_jacobian(r.q[k])
        jd = m.contact_jacobian_dot_qd(r.q[k], r.qd[k])
        np.testing.assert_allclose(
            st[1 + 7 * k : 1 + 7 * k + 7], [M[2, 3], h[1], h[4], *(J @ r.qd[k]), *jd], atol=1e-13
        )
    # in stance the foot velocity the controller computed is the pinned foot's: zero
    stance = np.flatnonzero(r.phase == 1)
    assert stance.size > 10
    foot_v = np.array([st[1 + 7 * k + 3 : 1 + 7 * k + 5] for k in stance[1:]])
    assert np.abs(foot_v).max() < 1e-9
