"""Falls and apexes are located where their conditions say: at the failure event the
quantity sits on its threshold (docs/model.md: body 0.5 l0 above the terrain beneath it,
|phi| = 90 deg, leg 0.5 or 1.5 l0), and at every apex the centre of mass stops rising."""

from __future__ import annotations

import math

import numpy as np
import pytest

from monopod import Monopod, RobotParams, State, simulate, terrain
from monopod.control import raibert_hopper
from monopod.simulator import PythonController, core

P = RobotParams.reference()
SLOPE = terrain.Slope(8.0)


def _motor(u_leg):
    """Motors held at (0, u_leg): the leg's rest length becomes 1 + u_leg."""
    return PythonController(lambda t, q, qd, u, ph: np.array([0.0, u_leg, 0.0, 0.0]), "motor")


CASES = {
    # leg spring loaded by a motor step in flight: the leg overshoots either limit
    "long": (_motor(0.8), State(q=(0, 5, 0, 0, 1.0)), core.FAIL_LONG,
             lambda z: z[4], 1.5),
    "short": (_motor(-0.8), State(q=(0, 5, 0, 0, 1.0)), core.FAIL_SHORT,
              lambda z: z[4], 0.5),
    # a body spinning in flight, either way
    "pitch+": (None, State(q=(0, 8, 0, 0, 1.0), qd=(0, 0, 3, 0, 0)), core.FAIL_PITCH,
               lambda z: abs(z[2]), 0.5 * math.pi),
    "pitch-": (None, State(q=(0, 8, 0, 0, 1.0), qd=(0, 0, -3, 0, 0)), core.FAIL_PITCH,
               lambda z: abs(z[2]), 0.5 * math.pi),
    # a short, inclined leg hops on a slope and topples backwards, downhill: the body sinks to
    # 0.5 l0 above the terrain beneath it (not beneath the foot, not above y = 0)
    "low": (_motor(-0.2), State(q=(0, SLOPE.height(0.0) + 1.1, 0, 0.7, 1.0), u=(0, -0.2)),
            core.FAIL_LOW,
            lambda z: z[1] - SLOPE.height(z[0]), 0.5),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_fall_is_located_on_its_threshold(case):
    ctl, s0, code, quantity, threshold = CASES[case]
    r = simulate(P, SLOPE, ctl, duration=3.0, initial_state=s0)
    assert r.failed and r.failure_code == code
    ev = r.events("failure")[0]
    assert ev["t"] == r.failure_time and r.t[-1] <= r.failure_time
    # located to the root finder's bracket: 1e-13 in time, so 1e-9 in the quantity
    assert quantity(ev["z"]) == pytest.approx(threshold, abs=1e-9)
    # the last logged tick is still on the safe side
    q_last = np.r_[r.q[-1], r.qd[-1]]
    assert abs(quantity(q_last) - threshold) > 1e-9
    if case == "low":
        assert abs(ev["z"][1] - 0.5) > 0.05  # the slope matters: y alone would be off


def test_every_apex_is_where_the_centre_of_mass_stops_rising():
    m = Monopod(P)
    r = simulate(P, terrain.Flat(), raibert_hopper(0.08), duration_s=2.0,
                 initial_state=State.apex(1.2, 0.05))
    apex = r.events("apex")
    lo = r.event_times("liftoff")
    assert len(apex) >= len(lo) >= 5
    for e in apex:
        z = e["z"]
        assert m.linear_momentum(z[:5], z[5:10])[1] == pytest.approx(0.0, abs=1e-9)
    # one apex per flight, after each lift-off and before the next touch-down
    td = r.event_times("touchdown")
    for t_lo in lo:
        nxt = td[td > t_lo]
        t_end = nxt[0] if nxt.size else r.end_time
        assert sum(t_lo < e["t"] < t_end for e in apex) == 1
