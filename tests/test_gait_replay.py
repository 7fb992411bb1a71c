"""Validation against the simulator: a library gait replayed open loop at motor level
reproduces its stride (SPEC 4). Tolerances are stated here and in the README."""

from __future__ import annotations

import pytest

from monopod.gaits.library import load_library_gait
from monopod.gaits.validate import integrate_stride

simulator = pytest.importorskip("monopod.simulator")
if not hasattr(simulator, "simulate"):
    pytest.skip("simulator not available", allow_module_level=True)

from monopod.gaits.replay import replay_stride  # noqa: E402

# Open-loop replay over one stride, apex to apex, at the default 1 kHz control rate. The
# errors come from the motor command's zero-order hold (u' held over a 1 ms tick, at the
# tick's midpoint), which shifts the lift-off slightly; they shrink with the tick.
TOL_1KHZ = {"position": 1e-3, "velocity": 5e-3, "end": 2e-2, "event_time": 2e-3}


@pytest.mark.parametrize("speed_cm_s", [3.2, 14.5])
def test_replay_one_stride(speed_cm_s):
    g = load_library_gait(speed_cm_s)
    r = replay_stride(g, control_rate_hz=1000.0)
    assert not r.failed, r.failure
    kinds = [k for k, _ in r.events]
    assert kinds.count("touchdown") == 1 and kinds.count("liftoff") == 1, r.events
    assert r.max_position_error < TOL_1KHZ["position"]
    assert r.max_velocity_error < TOL_1KHZ["velocity"]
    assert r.end_error < TOL_1KHZ["end"]
    assert r.touchdown_time_error < TOL_1KHZ["event_time"]
    assert r.liftoff_time_error < TOL_1KHZ["event_time"]


def test_replay_converges_with_the_control_rate():
    g = load_library_gait(14.5)
    r = replay_stride(g, control_rate_hz=8000.0)
    assert not r.failed
    assert r.end_error < 2e-3 and r.max_position_error < 1e-5


def test_library_gait_integrates_independently():
    s = integrate_stride(load_library_gait(14.5))
    assert s.end_error < 1e-4 and s.max_state_error < 1e-4
