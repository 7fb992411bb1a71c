"""Invariants of the simulator over random inputs: a fall is a result, never an exception;
the energy account holds through every flight, stance, impact and fall."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from monopod import Monopod, RobotParams, terrain
from monopod.control import raibert_hopper
from monopod.simulator import State, energy_account, simulate

P = RobotParams.reference()
M = Monopod(P)


def account(z):
    return energy_account(M, z)


grounds = st.one_of(
    st.just(terrain.Flat()),
    st.floats(-20, 20).map(terrain.Slope),
    st.tuples(st.floats(0.0, 0.1), st.integers(0, 50)).map(
        lambda a: terrain.Rough(sigma=a[0], seed=a[1], length=30.0)),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    ground=grounds,
    height=st.floats(1.05, 1.8),
    vx=st.floats(-0.3, 0.3),
    vy=st.floats(-0.5, 0.5),
    phi=st.floats(-0.5, 0.5),
    alpha=st.floats(-0.5, 0.5),
    leg=st.floats(0.8, 1.2),
    wphi=st.floats(-1, 1),
    controlled=st.booleans(),
)
def test_random_runs_end_cleanly_and_keep_the_energy_account(ground, height, vx, vy, phi, alpha,
                                                             leg, wphi, controlled):
    z0 = ground.height(0.0)
    s0 = State(q=(0.0, z0 + height + leg, phi, alpha, leg), qd=(vx, vy, wphi, 0.0, 0.0))
    f = M.foot(np.array(s0.q))
    if f[1] < ground.height(f[0]) + 1e-3:
        return  # the foot would start inside the ground: rejected input, tested elsewhere
    ctl = raibert_hopper(0.08) if controlled else None
    r = simulate(P, ground, ctl, duration=8.0, initial_state=s0, rtol=1e-10, atol=1e-11)
    assert np.all(np.isfinite(r.log))
    if r.failed:
        assert r.events()[-1]["kind"] == "failure" and r.failure_time <= 8.0 + 1e-9
    e0 = account(s0.vector())
    for z in [e["z"] for e in r.events()] + [r.final_state]:
        if np.all(np.isfinite(z)):
            assert abs(account(z) - e0) < 1e-6 * max(1.0, abs(e0))
    # events alternate sensibly: every lift-off follows a touch-down
    kinds = [e["kind"] for e in r.events() if e["kind"] in ("touchdown", "liftoff")]
    for a, b in zip(kinds, kinds[1:], strict=False):
        assert a != b
