"""Validation against the simulator: a library gait replayed open loop at motor level
reproduces its stride (docs/gaits.md). Tolerances are stated here and in docs/gaits.md."""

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
# Measured (3.2 / 14.5 cm/s): position 4e-6 / 2.7e-5, velocity 6.6e-5 / 1.3e-4, end 3.0e-3 /
# 4.6e-3, touch-down 3e-6 / 7e-6, lift-off 5.4e-4 / 2.9e-4.
TOL_1KHZ = {"position": 1e-4, "velocity": 5e-4, "end": 1e-2, "event_time": 1e-3}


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
    assert r.end_error < 5e-4 and r.max_position_error < 5e-6  # measured 1.7e-4, 1.5e-6


def test_library_gait_integrates_independently():
    s = integrate_stride(load_library_gait(14.5))
    assert s.end_error < 2e-5 and s.max_state_error < 5e-5  # measured 3.8e-6, 2.2e-5
