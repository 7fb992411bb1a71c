"""Benchmark: cold start, as a user meets it right after `pip install`.

    python benchmarks/bench_coldstart.py [--repeat 1] [--duration 150] [--skip-env]
        [--skip-scenario] [--skip-compile]

Each repetition gives every job an empty numba cache of its own (a fresh temporary
NUMBA_CACHE_DIR, so nothing from this tree's __pycache__ or an earlier run is used) and
runs, each in a new process:

1. the README's main job, `monopod scenario 5 --terrain rough --sigma-cm 0.5` (the paper's
   150 s episode, plot included) -- from an empty cache, then once more on the cache it
   left (the warm start);
2. the first Gymnasium step: `gymnasium.make("monopod/Hopper-v0")`, `reset`, one `step`,
   from an empty cache of its own (a user who only wants the environment);
3. the installation's compile ahead of time, `monopod compile`, on an empty cache of its
   own, then on the cache it filled the first Gymnasium step and the main job (the README's
   set-up runs `monopod compile` after `pip install`).

Printed per job: wall seconds to the end of the process, CPU seconds (user + system), the
compile seconds the program itself reported (`monopod: compiled ... in N s`), the run's own
wall time from its summary (compilation excluded), and the load average before and after.
The machine is shared: the best of --repeat repetitions is printed last, with the load.
Targets (issue 19, 2-core machine): scenario 5 cold <= 90 s, first environment step <= 20 s.
The rows after `monopod compile` hold no compiling when that command covers them (their
compile column is 0.0).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ENV_PROBE = """
import time
t0 = time.perf_counter()
import gymnasium as gym
import monopod.envs  # noqa: F401
t1 = time.perf_counter()
env = gym.make("monopod/Hopper-v0", sigma_cm=0.5)
env.reset(seed=0)
t2 = time.perf_counter()
env.step(env.action_space.sample())
t3 = time.perf_counter()
env.step(env.action_space.sample())
t4 = time.perf_counter()
print(f"IMPORT {t1 - t0:.3f} RESET {t2 - t1:.3f} FIRST_STEP {t3 - t2:.3f} STEP {t4 - t3:.6f}")
"""

_COMPILED = re.compile(r"monopod: compiled .* in ([0-9.]+) s")
_COMPILE_CMD = re.compile(r"monopod compile: done in .* ([0-9.]+) s of it compiling")


def _monopod() -> list[str]:
    return [sys.executable, "-c", "import sys; from monopod.cli import main; sys.exit(main())"]


def _run(cmd: list[str], cache: Path, cwd: Path) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "MPLBACKEND": "Agg"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        sys.stderr.write(p.stdout + p.stderr)
        raise SystemExit(f"failed ({p.returncode}): {' '.join(cmd)}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    compiled = sum(float(m) for m in _COMPILED.findall(p.stderr) + _COMPILE_CMD.findall(
        p.stderr))
    return {"wall_s": wall, "cpu_s": cpu, "compile_s": compiled, "load": (load0,
            os.getloadavg()[0]), "stdout": p.stdout, "stderr": p.stderr}


def scenario(tmp: Path, duration: float) -> tuple[dict, dict]:
    cache = tmp / "cache-scenario"
    out = tmp / "demo"
    cmd = _monopod() + ["scenario", "5", "--terrain", "rough", "--sigma-cm", "0.5",
                        "--duration", f"{duration:g}", "--out", str(out)]
    cold = _run(cmd, cache, tmp)
    cold["run_s"] = json.loads((out / "summary.json").read_text())["wall_s"]
    warm = _run(cmd, cache, tmp)
    warm["run_s"] = json.loads((out / "summary.json").read_text())["wall_s"]
    return cold, warm


def first_env_step(tmp: Path, cache: str = "cache-env") -> dict:
    r = _run([sys.executable, "-c", ENV_PROBE], tmp / cache, tmp)
    f = r["stdout"].split()
    r.update({k.lower() + "_s": float(v) for k, v in zip(f[::2], f[1::2], strict=True)})
    return r


def ahead(tmp: Path, duration: float, with_scenario: bool) -> dict[str, dict]:
    """`monopod compile` on an empty cache, then the first step and the main job on it."""
    cache = "cache-ahead"
    rows = {"monopod compile, empty cache": _run(_monopod() + ["compile"], tmp / cache, tmp)}
    rows["first Gymnasium step, after compile"] = first_env_step(tmp, cache)
    if with_scenario:
        out = tmp / "demo-ahead"
        r = _run(_monopod() + ["scenario", "5", "--terrain", "rough", "--sigma-cm", "0.5",
                               "--duration", f"{duration:g}", "--out", str(out)],
                 tmp / cache, tmp)
        r["run_s"] = json.loads((out / "summary.json").read_text())["wall_s"]
        rows["scenario 5 rough 0.5 cm, after compile"] = r
    return rows


def _row(name: str, r: dict, extra: str = "") -> str:
    return (f"  {name:<38} wall {r['wall_s']:7.1f} s  cpu {r['cpu_s']:7.1f} s  compile "
            f"{r['compile_s']:6.1f} s{extra}  load {r['load'][0]:.2f}->{r['load'][1]:.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="repetitions (best of)")
    ap.add_argument("--duration", type=float, default=150.0,
                    help="scenario 5's simulated time [s] (default 150, the README's job)")
    ap.add_argument("--skip-env", action="store_true", help="skip the Gymnasium step")
    ap.add_argument("--skip-scenario", action="store_true", help="skip the main job")
    ap.add_argument("--skip-compile", action="store_true",
                    help="skip `monopod compile` and the runs after it")
    a = ap.parse_args(argv)
    print(f"cold start, {os.cpu_count()} cores, python {sys.version.split()[0]}, "
          f"load {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    best: dict[str, dict] = {}
    for k in range(a.repeat):
        with tempfile.TemporaryDirectory(prefix="monopod-coldstart-") as tmp:
            tmp = Path(tmp)
            rows = {}
            if not a.skip_scenario:
                cold, warm = scenario(tmp, a.duration)
                rows = {"scenario 5 rough 0.5 cm, cold": cold,
                        "scenario 5 rough 0.5 cm, warm": warm}
            if not a.skip_env:
                rows["first Gymnasium step, cold"] = first_env_step(tmp)
            if not a.skip_compile:
                rows.update(ahead(tmp, a.duration, not a.skip_scenario))
        print(f"repetition {k + 1}:")
        for name, r in rows.items():
            extra = f"  run {r['run_s']:6.2f} s" if "run_s" in r else ""
            if "first_step_s" in r:
                extra = (f"  import {r['import_s']:.1f} s, reset {r['reset_s']:.1f} s, "
                         f"first step {r['first_step_s']:.1f} s")
            print(_row(name, r, extra))
            if name not in best or r["wall_s"] < best[name]["wall_s"]:
                best[name] = r
    print(f"best of {a.repeat} (targets on 2 cores: scenario cold <= 90 s, first environment "
          "step <= 20 s; `monopod compile` is the installation's, once):")
    for name, r in best.items():
        extra = f"  run {r['run_s']:6.2f} s" if "run_s" in r else ""
        print(_row(name, r, extra))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
