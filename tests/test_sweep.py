"""Sweeps (`experiments.sweep`, `monopod sweep`): every bad parameter is rejected before any
work with a message naming it; a sweep killed by SIGKILL in the middle resumes with no lost
and no repeated rows; a run that raises and a worker that dies are recorded as errors and
the sweep finishes; rows hold the summaries and the workers' peak memory."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from monopod.cli import main
from monopod.errors import ParameterError
from monopod.experiments import space
from monopod.experiments.runner import CRASH_HOOK_ENV
from monopod.experiments.space import expand, load_grid_file, run_id, validate_point
from monopod.experiments.sweep import run_sweep

SRC = str(Path(__file__).resolve().parents[1] / "src")


@pytest.mark.parametrize("args, field", [
    (["--param", "sigma_cm=-1"], "sigma_cm = '-1' is invalid: must be a number in [0, 14.5] cm"),
    (["--param", "bogus=1"], "bogus = '1' is invalid: is not a sweep parameter"),
    (["--param", "seed=1.5"], "seed = '1.5' is invalid: must be an integer"),
    (["--param", "friction_mu=0"], "friction_mu = '0' is invalid"),
    (["--param", "scenario=4", "--param", "speed_cm_s=13"], "speed_cm_s = 13.0"),
    (["--param", "scenario=1", "--param", "delay_ticks=0,2"], "scenario = 1"),
    (["--param", "cfg.interpolation=cubic"], "cfg.interpolation = 'cubic'"),
    (["--param", "cfg.stance_settle=-1"], "cfg.stance_settle = -1.0"),
    (["--param", "cfg.nonsense=1"], "cfg.nonsense = '1' is invalid: is not a PaperConfig"),
    (["--param", "robot.k_l=-3"], "robot.k_l = -3.0"),
    (["--param", "mismatch_mass=1.1,2"], "mismatch_mass = '2' is invalid"),
    (["--param", "seed=0..3", "--param", "seed=4"], "seed is given twice"),
    (["--param", "sigma_cm"], "expects NAME=V1,V2"),
    ([], "give at least one --param"),
    (["--param", "duration_s=2", "--duration", "3"], "duration_s is also in the grid"),
])
def test_bad_grid_is_rejected_before_any_work(tmp_path, capsys, args, field):
    out = tmp_path / "sweep"
    assert main(["sweep", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("monopod sweep: error: ") and field in err
    assert not out.exists()  # nothing started, nothing written


def test_grid_files_points_and_run_ids(tmp_path):
    toml = tmp_path / "g.toml"
    toml.write_text('[grid]\nsigma_cm = [0.0, 1.5]\nseed = [0, 1, 2]\nfriction_mu = "inf"\n')
    js = tmp_path / "g.json"
    js.write_text(json.dumps({"sigma_cm": [0, 1.5], "seed": [0, 1, 2], "friction_mu": "inf"}))
    g1, g2 = load_grid_file(str(toml)), load_grid_file(str(js))
    assert g1 == g2 == {"sigma_cm": [0.0, 1.5], "seed": [0, 1, 2],
                        "friction_mu": [float("inf")]}
    pts = expand(g1, {"duration_s": 3.0})
    assert len(pts) == 6 and all(p["duration_s"] == 3.0 and p["scenario"] == 5 for p in pts)
    ids = [run_id(p) for p in pts]
    assert len(set(ids)) == 6
    # stable: the order of the keys does not matter, the value's spelling does not either,
    # and another process computes the same id
    p = validate_point({"seed": "2", "sigma_cm": 1.5, "friction_mu": "inf",
                        "duration_s": "3"})
    assert run_id(p) == ids[-1] == run_id(dict(reversed(list(p.items()))))
    code = ("from monopod.experiments.space import validate_point, run_id; print(run_id("
            "validate_point({'sigma_cm': 1.5, 'seed': 2, 'friction_mu': float('inf'), "
            "'duration_s': 3.0})))")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env={**os.environ, "PYTHONPATH": SRC}, check=True)
    assert other.stdout.strip() == ids[-1]
    assert expand({"seed": [0, 0, 1]}) == expand({"seed": [0, 1]})  # duplicates dropped
    with pytest.raises(ParameterError,
                       match="must be a TOML or JSON grid file; this path is missing"):
        load_grid_file(str(tmp_path / "missing.toml"))
    bad = tmp_path / "b.toml"
    bad.write_text("sigma_cm = [0, 99]\n")
    with pytest.raises(ParameterError, match="sigma_cm = 99"):
        load_grid_file(str(bad))
    assert set(space.FIELDS) <= set(space.known_names())


def _sweep_cmd(out: Path, n: int) -> list[str]:
    return [sys.executable, "-m", "monopod.cli", "sweep", "--param", f"seed=0..{n - 1}",
            "--param", "sigma_cm=0.5", "--duration", "3", "--workers", "1", "--out", str(out),
            "--no-progress"]


def _table(out: Path) -> list[dict]:
    return pq.read_table(out / "runs.parquet").to_pylist()


def test_a_killed_sweep_resumes_with_no_lost_and_no_repeated_rows(tmp_path):
    n = 30
    out = tmp_path / "sweep"
    env = {**os.environ, "PYTHONPATH": SRC}
    # the sweep and its cluster in a process group of their own: one SIGKILL takes all
    proc = subprocess.Popen(_sweep_cmd(out, n), env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    parts = out / "parts"
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < 240:
            if parts.is_dir() and len(list(parts.glob("[!.]*.parquet"))) >= 4:
                break
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(30)
    assert proc.returncode == -signal.SIGKILL
    before = {p.stem: pq.read_table(p).to_pylist()[0] for p in parts.glob("*.parquet")
              if not p.name.startswith(".")}  # a temporary file the kill interrupted
    assert 4 <= len(before) < n, "the kill came too late to test a resume"
    assert not (out / "runs.parquet").exists()
    # the same command again resumes: only the missing runs, then the table
    r = subprocess.run(_sweep_cmd(out, n), env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{n - len(before)} runs to do ({len(before)} already recorded" in r.stderr
    rows = _table(out)
    ids = [row["run_id"] for row in rows]
    expected = [run_id(p) for p in expand({"seed": list(range(n)), "sigma_cm": [0.5]},
                                          {"duration_s": 3.0})]
    assert ids == expected  # every run once, in grid order
    assert [row["seed"] for row in rows] == list(range(n))
    for row in rows:  # the rows recorded before the kill were not run again
        if row["run_id"] in before:
            assert row == before[row["run_id"]]
    assert {row["status"] for row in rows} <= {"ok", "fell"}
    assert not list(out.rglob(".*tmp*"))  # no half-written file left
    assert len({row["worker"] for row in rows}) == 2  # one worker per session
    study = json.loads((out / "study.json").read_text())
    assert study["n_runs"] == n and study["kind"] == "sweep" and len(study["sessions"]) == 2
    killed, resumed = study["sessions"]
    assert killed["interrupted"] and killed["wall_s"] is None and killed["wall_s_at_most"] > 0
    assert study["wall_s"] == pytest.approx(killed["wall_s_at_most"] + resumed["wall_s"])
    # a third run: nothing to do; another grid into the same folder is refused
    assert main(["sweep", "--param", f"seed=0..{n - 1}", "--param", "sigma_cm=0.5",
                 "--duration", "3", "--out", str(out), "--no-progress"]) == 0
    assert _table(out) == rows
    assert main(["sweep", "--param", "seed=0..3", "--duration", "3", "--out", str(out)]) == 2


def test_a_run_that_raises_and_a_worker_that_dies_are_recorded(tmp_path, monkeypatch):
    grid = {"seed": [0, 1, 2, 3], "robot.damping_ratio_hip": [0.2]}
    pts = expand(grid, {"duration_s": 2.0, "sigma_cm": 0.5})
    crash = run_id(pts[1])
    monkeypatch.setenv(CRASH_HOOK_ENV, f"run_id={crash}")  # inherited by the workers
    out = tmp_path / "sweep"
    # a hip damper of zero passes the parameter checks but the force-level SEA loop needs
    # one: those runs raise inside the simulator
    grid2 = {"seed": [0, 1, 2, 3, 5], "robot.damping_ratio_hip": [0.2, 0.0]}
    study = run_sweep(grid2, out, fixed={"duration_s": 2.0, "sigma_cm": 0.5}, workers=2,
                      retries=0, progress=False, echo=lambda s: None)
    rows = {r["run_id"]: r for r in _table(out)}
    assert len(rows) == 10 and study["n_runs"] == 10
    dead = rows[crash]
    assert dead["status"] == "error" and "KilledWorker" in dead["error"]
    assert "worker died" in dead["error"]
    raised = [r for r in rows.values() if r["robot.damping_ratio_hip"] == 0.0]
    assert len(raised) == 5 and all(r["status"] == "error" for r in raised)
    assert all("damping_ratio_hip" in r["error"] and "ParameterError" in r["error"]
               for r in raised)
    fine = [r for r in rows.values() if r["robot.damping_ratio_hip"] == 0.2
            and r["run_id"] != crash]
    assert len(fine) == 4 and all(r["status"] in ("ok", "fell") for r in fine)
    assert study["n_errors"] == 6
    assert study["n_failed_runs"] == 6 + sum(r["status"] == "fell" for r in fine)
    for r in fine:  # summaries, not logs; measured memory of the worker
        # (the 500 MB target is the benchmark's figure; a worker that compiles kernels
        # from a stale cache peaks higher)
        assert r["end_time_s"] > 0 and r["strides"] >= 1 and r["peak_rss_mb"] > 50
        assert r["wall_s"] > 0 and r["worker"]
    assert not (out / "logs").exists()


def test_a_sweep_on_an_existing_scheduler(tmp_path, capsys):
    import logging

    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.CRITICAL) as cluster:
        out = tmp_path / "sweep"
        assert main(["sweep", "--param", "speed_cm_s=9,20", "--duration", "1", "--out",
                     str(out), "--scheduler", cluster.scheduler_address, "--no-progress"]) == 0
        assert "on 1 workers" in capsys.readouterr().err
        assert main(["sweep", "--param", "speed_cm_s=9", "--workers", "2", "--scheduler",
                     cluster.scheduler_address, "--out", str(tmp_path / "x")]) == 2
    rows = _table(out)
    assert [r["speed_cm_s"] for r in rows] == [9.0, 20.0]
    assert all(r["status"] == "ok" and r["desired_speed_cm_s"] == r["speed_cm_s"]
               for r in rows)
    assert main(["sweep", "--list-params"]) == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in space.FIELDS)


def test_run_point_applies_every_kind_of_parameter():
    from monopod.experiments.runner import run_point, scenario_kwargs

    base = {"duration_s": 1.0}
    variants = [{}, {"robot.k_l": 18.0}, {"cfg.stance_settle": 0.4}, {"delay_ticks": 2},
                {"friction_mu": "inf", "sigma_cm": 1.0, "seed": 3}, {"speed_cm_s": 9.0},
                {"noise_angle_deg": 0.5, "noise_seed": 1}, {"mismatch_mass": 1.1},
                {"saturation": 0.2}]
    rows = [run_point(validate_point({**base, **v})) for v in variants]
    assert all(r["status"] == "ok" and r["error"] == "" for r in rows), [r["error"] for r in rows]
    # every knob changes the run (the first second of rough ground is its flat start)
    key = [(r["distance_cm"], r["energy_per_stride_J"], r["peak_tau_hip_Nm"],
            r["peak_force_leg_N"]) for i, r in enumerate(rows) if i != 4]
    assert len(set(key)) == len(key)
    assert rows[0]["terrain"] == "flat" and "rough" in rows[4]["terrain"]
    assert rows[5]["desired_speed_cm_s"] == 9.0
    kw = scenario_kwargs(validate_point({**base, "robot.k_l": 18.0}))
    assert kw["robot"].k_l == 18.0 and kw["robot"].m1 == 0.7222
    assert rows[8]["peak_tau_hip_Nm"] <= 1.4 * (1 + 1e-12)
