"""Compilation is said and timed, and kept out of a run's wall time (issue 19)."""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from monopod import _compiling, simulate
from monopod.simulator import CompiledController


def _fresh_kernel():
    """A kernel no cache holds (defined here, not cached): calling it compiles."""

    @njit
    def k(x):
        s = 0.0
        for i in range(x.size):
            s += np.sin(x[i]) * np.cos(x[i])
        return s

    return k


def test_a_compile_is_announced_with_its_duration_and_counted(capsys, monkeypatch):
    monkeypatch.setattr(_compiling, "NOTICE_AFTER_S", 0.0)
    k = _fresh_kernel()
    total0, n0 = _compiling.compile_seconds(), _compiling.compile_count()
    with _compiling.phase("the test's kernels") as ph:
        k(np.ones(3))
    err = capsys.readouterr().err
    assert "monopod: compiling the test's kernels (first run" in err
    assert "monopod: compiled the test's kernels in" in err
    assert ph.compiles == 1 and ph.compile_s > 0.0
    assert _compiling.compile_count() == n0 + 1
    assert _compiling.compile_seconds() >= total0 + ph.compile_s - 1e-9
    # compiled now: the same call says nothing and counts nothing
    with _compiling.phase("the test's kernels") as ph:
        k(np.ones(3))
    assert ph.compiles == 0 and ph.compile_s == 0.0 and capsys.readouterr().err == ""


def test_a_phase_that_waits_after_a_short_compile_says_nothing(capsys, monkeypatch):
    """The notice counts compiling time, not the phase's wall time: a short compile and then
    a second and more of other work (loading cached kernels, the run itself) is no notice
    (it printed "compiled ... in 0.0 s" after `monopod compile`)."""
    k = _fresh_kernel()
    t0 = time.perf_counter()
    with _compiling.phase("the test's kernels") as ph:
        k(np.ones(3))
        assert ph.compiles == 1
        short = time.perf_counter() - t0
        time.sleep(_compiling.NOTICE_AFTER_S + 0.3)
    assert short < _compiling.NOTICE_AFTER_S  # (else the test says nothing)
    assert capsys.readouterr().err == ""


def test_a_compile_outside_any_phase_is_announced_too(capsys, monkeypatch):
    monkeypatch.setattr(_compiling, "NOTICE_AFTER_S", 0.0)
    _fresh_kernel()(np.ones(2))
    err = capsys.readouterr().err
    assert "monopod: compiling the numba kernels" in err and "compiled the numba kernels in" in err


def test_a_phase_counts_the_compiles_of_its_own_thread_only(monkeypatch):
    import threading

    monkeypatch.setattr(_compiling, "NOTICE_AFTER_S", 1e9)
    k = _fresh_kernel()
    with _compiling.phase("this thread's kernels") as ph:
        th = threading.Thread(target=k, args=(np.ones(2),))
        th.start()
        th.join()
        assert ph.compiles == 0  # another thread's compile
        _fresh_kernel()(np.ones(2))
    assert ph.compiles == 1 and ph.compile_s > 0.0


def test_the_notice_can_be_silenced_and_still_counts(capsys, monkeypatch):
    monkeypatch.setattr(_compiling, "NOTICE_AFTER_S", 0.0)
    monkeypatch.setenv("MONOPOD_COMPILE_NOTICE", "0")
    with _compiling.phase("quiet kernels") as ph:
        _fresh_kernel()(np.ones(2))
    assert ph.compiles == 1 and capsys.readouterr().err == ""


def test_a_runs_wall_time_holds_no_compilation(monkeypatch):
    """A new control law compiles inside simulate: the result reports that compilation
    apart, and its wall time is the stepping alone."""
    monkeypatch.setattr(_compiling, "NOTICE_AFTER_S", 1e9)

    @njit
    def law(t, q, qd, u, phase, prm, st, cmd):
        cmd[0] = prm[0] * np.tanh(q[3])
        cmd[1] = prm[1] * (1.0 - q[4])

    ctl = CompiledController(law, np.array([-0.5, 20.0]), np.zeros(1), "force", "test-law")
    t0 = time.perf_counter()
    r = simulate(controller=ctl, duration_s=0.05)
    total = time.perf_counter() - t0
    assert r.compile_s > 0.0 and r.wall_s > 0.0
    assert r.wall_s + r.compile_s <= total
    again = simulate(controller=ctl, duration_s=0.05)  # compiled in this process now
    assert again.compile_s == 0.0 and again.wall_s > 0.0
    np.testing.assert_array_equal(again.log, r.log)


def test_the_robustness_wrapper_says_it_compiles_in_every_process(capsys, monkeypatch):
    """The wrapper is a closure, which numba's disk cache never serves back (a cell holding
    a dispatcher pickles with a per-process id): its notice must not promise a cache."""
    from monopod.control.robust import PER_PROCESS, robust_controller

    monkeypatch.setattr(_compiling, "NOTICE_AFTER_S", 0.0)

    @njit
    def law(t, q, qd, u, phase, prm, st, cmd):  # a law no process has wrapped yet
        cmd[0] = prm[0] * q[3]

    ctl = CompiledController(law, np.array([-0.5]), np.zeros(1), "force", "test-law")
    robust_controller(ctl, delay_ticks=1)
    err = capsys.readouterr().err
    assert f"compiling the robustness wrapper around test-law ({PER_PROCESS})" in err
    assert "cached on disk" not in err and "monopod compile" not in err
    assert "compiled the robustness wrapper around test-law in" in err
