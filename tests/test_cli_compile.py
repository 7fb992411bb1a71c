"""`monopod compile`: the kernels compiled ahead of time into numba's cache (issue 19)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from monopod import _compiling, precompile
from monopod.cli import main

SRC = Path(__file__).resolve().parents[1] / "src"


def test_a_bad_part_is_one_line_naming_the_option(capsys):
    with pytest.raises(SystemExit) as e:
        main(["compile", "--part", "everything"])
    assert e.value.code == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("monopod compile: error: argument --part: invalid choice: "
                               "'everything'")
    assert "scenario" in lines[0] and "env" in lines[0]
    assert len(lines) == 2 and "--help" in lines[1]


def test_a_bad_job_count_is_one_line_naming_the_option(capsys):
    with pytest.raises(SystemExit) as e:
        main(["compile", "--jobs", "3"])
    assert e.value.code == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "monopod compile: error: argument --jobs: 3 is outside [1, 2]"
    assert len(lines) == 2


def test_the_second_process_compiles_the_laws_without_the_loop(monkeypatch):
    """`laws_alone` (the helper process of --jobs 2) compiles each part's control law, through
    its scenario's own code path, and simulates nothing."""
    from monopod import simulator
    from monopod.control.paper import paper_step
    from monopod.control.tuned import tuned_step
    from monopod.simulator import controller, core

    def simulated(*a, **k):  # every real simulation starts here
        raise AssertionError("laws_alone ran a simulation")

    monkeypatch.setattr(simulator, "simulate", simulator.simulate)  # put back afterwards
    monkeypatch.setattr(controller, "_CALLBACKS", {})
    monkeypatch.setattr(core, "reset_run_state", simulated)
    precompile.laws_alone(["scenario", "tuned"])
    steps = {getattr(s, "__name__", "") for s in controller._CALLBACKS}
    assert paper_step in controller._CALLBACKS and tuned_step in controller._CALLBACKS, steps
    assert len(controller._CALLBACKS) >= 3, steps  # and scenario 1's open-loop replay


def _fake_part(monkeypatch):
    """A part whose kernel no cache holds, so that the first run compiles it."""

    @njit
    def k(x):
        s = 0.0
        for i in range(x.size):
            s += np.sin(x[i]) ** 2
        return s

    part = precompile.Part("fake", "a kernel of the test", lambda: (k(np.ones(4)), None)[1])
    monkeypatch.setattr(precompile, "PARTS", {"fake": part, **precompile.PARTS})
    monkeypatch.setattr("monopod.cli.compile.CACHED_BELOW_S", 0.0)
    monkeypatch.setattr(_compiling, "NOTICE_AFTER_S", 0.0)


def test_each_part_says_what_it_compiled_and_how_long(monkeypatch, capsys):
    _fake_part(monkeypatch)
    assert main(["compile", "--part", "fake"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("monopod compile: 1 part(s) into numba's cache, ")
    assert err[1] == "monopod compile: [1/1] fake: a kernel of the test ..."
    assert err[2].startswith("monopod compile: [1/1] fake: compiled in ")
    assert err[-1].startswith("monopod compile: done in ") and "of it compiling" in err[-1]
    assert not any(line.startswith("monopod: compiling") for line in err)  # no second notice
    # compiled now: the same part only loads
    assert main(["compile", "--part", "fake"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[2].startswith("monopod compile: [1/1] fake: cached already (loaded in ")


def test_a_part_that_cannot_run_says_why(monkeypatch, capsys):
    part = precompile.Part("absent", "an extra that is missing", lambda: "not installed")
    monkeypatch.setattr(precompile, "PARTS", {"absent": part})
    assert main(["compile", "--part", "absent"]) == 0
    assert "[1/1] absent: skipped: not installed" in capsys.readouterr().err


def test_the_first_compile_notice_of_a_process_names_the_command(monkeypatch, capsys):
    monkeypatch.setattr(_compiling, "NOTICE_AFTER_S", 0.0)
    monkeypatch.setattr(_compiling._TRACKER, "hinted", False)
    for _ in range(2):
        @njit
        def k(x):
            return np.cos(x).sum()

        with _compiling.phase("the test's kernels"):
            k(np.ones(3))
    err = capsys.readouterr().err
    assert err.count("`monopod compile` compiles every kernel ahead of time") == 1
    assert err.count("monopod: compiling the test's kernels (first run") == 2


def test_the_environment_after_compile_compiles_nothing(tmp_path):
    """From an empty cache, `monopod compile --part env` leaves the Gymnasium environment's
    first reset and step nothing to compile (a process of its own, as a user's)."""
    pytest.importorskip("gymnasium")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(PYTHONPATH=str(SRC), NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "-m", "monopod.cli", "compile", "--part", "env"],
                       env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    assert "[1/1] env: compiled in " in r.stderr  # the cache was empty
    probe = ("import gymnasium as gym, numpy as np, monopod.envs\n"
             "from monopod import _compiling\n"
             "e = gym.make('monopod/Hopper-v0', sigma_cm=1.0)\n"
             "e.reset(seed=3)\n"
             "e.step(np.zeros(2, dtype=np.float32))\n"
             "print(_compiling.compile_seconds())\n")
    r = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert float(r.stdout.split()[-1]) < 0.5, r.stderr  # the held command's C callback only
    assert "monopod: compiling" not in r.stderr


def test_with_the_jit_off_there_is_nothing_to_compile(monkeypatch, capsys):
    from numba.core import config

    monkeypatch.setattr(config, "DISABLE_JIT", True)
    monkeypatch.setattr(precompile, "compile_part", None)  # would fail if called
    assert main(["compile"]) == 0
    assert capsys.readouterr().err == ("monopod compile: numba's JIT is off "
                                       "(NUMBA_DISABLE_JIT=1): nothing to compile\n")
