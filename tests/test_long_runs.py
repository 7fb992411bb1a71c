"""Long runs fit in memory: a log rate for the stored channels, complete summaries, a stated
bound per simulated second, and up-front refusal of what would not fit (issue 8, item 2)."""

from __future__ import annotations

import json
import time
import tracemalloc

import numpy as np
import pytest

from monopod import ParameterError, RobotParams, State, simulate, terrain
from monopod.cli import main
from monopod.control import raibert_hopper
from monopod.simulator import PythonController, SimulationResult
from monopod.simulator.recorder import (
    EVENT_BYTES,
    ROW_BYTES,
    decimation,
    plan_memory,
)

P = RobotParams.reference()


def _run(**kw):
    return simulate(P, terrain.Rough(sigma=0.02, seed=3), raibert_hopper(0.08),
                    initial_state=State.apex(1.2, 0.05), **kw)


def test_a_decimated_log_keeps_every_nth_row_exactly_and_the_summary_whole():
    full = _run(duration_s=4.0)
    dec = _run(duration_s=4.0, log_rate_hz=40.0)  # every 25th of the 1 kHz ticks
    assert dec.log.shape[0] == -(-full.log.shape[0] // 25)
    np.testing.assert_array_equal(dec.log, full.log[::25])
    for a, b in ((dec.ev_t, full.ev_t), (dec.ev_z, full.ev_z), (dec.final_state,
                                                               full.final_state)):
        np.testing.assert_array_equal(a, b)
    sf, sd = full.summary(), dec.summary()
    assert sd["run"].pop("log_rate_hz") == 40.0 and sf["run"].pop("log_rate_hz") == 1000.0
    assert sd == sf  # peaks, violations, friction: over every tick, not the stored ones
    # the full-rate extremes are not in the stored rows, yet the summary has them
    assert np.abs(dec.tau[:, 1]).max() < np.abs(full.tau[:, 1]).max()
    assert sd["peak_force_leg_N"] == pytest.approx(np.abs(full.tau[:, 1]).max()
                                                   * P.units.force_N, rel=1e-12)
    assert dec.max_friction_ratio == full.friction_ratio.max()


def test_decimation_with_a_python_controller_and_a_run_that_ends_early(tmp_path):
    def law(t, q, qd, u, phase):
        return np.array([0.0, 0.0])

    kw = dict(duration_s=30.0, initial_state=State.apex(1.2, 0.3))  # falls within seconds
    full = simulate(P, terrain.Slope(-20), PythonController(law, "force"), **kw)
    dec = simulate(P, terrain.Slope(-20), PythonController(law, "force"), log_rate_hz=100,
                   **kw)
    assert full.failed and dec.failed and full.end_time * P.units.time_s < 30.0
    np.testing.assert_array_equal(dec.log, full.log[::10])
    back = SimulationResult.load(dec.save(tmp_path / "d.npz"))
    assert back.meta["log_rate_hz"] == 100 and back.summary() == dec.summary()


def test_log_rate_must_divide_the_control_rate():
    assert decimation(1000.0, 40.0) == 25
    with pytest.raises(ParameterError, match="whole number of ticks.*5 Hz or 8 Hz"):
        decimation(1000.0, 7.0)
    with pytest.raises(ParameterError) as e:
        _run(duration_s=1.0, log_rate_hz=2000.0)
    assert e.value.field == "log_rate_hz"


def test_a_very_long_run_stays_under_its_stated_bound(monkeypatch):
    """With a 2 MiB budget the longest accepted runs are a few hundred seconds at 1 Hz; one
    of them is run and its allocations traced; ten times as long is refused up front."""
    import monopod.simulator.core as core

    budget_mb, rate = 2.0, 1.0
    plan = plan_memory(240.0, 1000.0, rate, max_memory_mb=budget_mb)
    assert plan.bytes <= budget_mb * 2**20
    assert plan.bytes_per_simulated_s == ROW_BYTES * rate + EVENT_BYTES * 20 * 1.5
    with monkeypatch.context() as m:
        m.setattr(core, "run_chunk", lambda *a: pytest.fail("refused only after starting"))
        with pytest.raises(ParameterError) as e:
            _run(duration_s=2500.0, log_rate_hz=rate, max_memory_mb=budget_mb)
    assert e.value.field == "duration_s"
    assert "MiB" in str(e.value) and "per simulated second" in str(e.value)

    _run(duration_s=0.01)  # kernels loaded outside the trace
    tracemalloc.start()
    try:
        r = simulate(P, terrain.Flat(), raibert_hopper(0.05), duration_s=240.0,
                     initial_state=State.apex(1.2, 0.05), log_rate_hz=rate,
                     max_memory_mb=budget_mb)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert not r.failed and r.summary()["strides"] > 480  # it really ran 240 s
    assert r.log.shape[0] == 240
    assert peak <= r.meta["memory_bound_bytes"] <= budget_mb * 2**20


def test_cli_refuses_a_run_that_would_not_fit_with_the_figure(tmp_path, capsys):
    out = tmp_path / "long"
    t0 = time.perf_counter()
    rc = main(["simulate", "--duration", "100000", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and time.perf_counter() - t0 < 5.0
    assert err.startswith("monopod simulate: error: --duration")
    assert "GiB" in err and "per simulated second" in err and "--log-rate <=" in err
    assert not out.exists()
    rc = main(["simulate", "--duration", "1", "--log-rate", "7", "--out", str(out)])
    assert rc == 2 and "--log-rate" in capsys.readouterr().err and not out.exists()


def test_cli_log_rate_writes_a_small_file_with_a_complete_summary(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["simulate", "--duration", "3", "--log-rate", "50", "--no-plot", "--out",
                 str(out)]) == 0
    r = SimulationResult.load(out / "result.npz")
    s = json.loads((out / "summary.json").read_text())
    assert r.log.shape[0] == 150 and s["run"]["log_rate_hz"] == 50.0
    assert s["strides"] >= 6 and s["peak_force_leg_N"] > 0
