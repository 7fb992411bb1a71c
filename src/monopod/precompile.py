"""Compile the numba kernels ahead of time, into numba's on-disk cache (`monopod compile`).

A fresh install has an empty cache: the first run of the main job compiles for about 45 s
of CPU, the first Gymnasium step for about 30 s (docs/results.md "Cold start"). Numba
cannot make that compile much shorter (most of it is numba's own Python-side stages, not
LLVM), so it is done once, at installation: each `PART` runs the very code path a user's
command runs, for a few control ticks, so every kernel and specialization that command
needs is compiled and written to the cache (and a part already cached only loads). The
cache is where numba puts it for every later process: the package's ``__pycache__`` or
``NUMBA_CACHE_DIR``; an edit to the source recompiles as before (`monopod._jitcache`).

The parts share the simulator's loop (compiled by whichever runs first); what each adds:

- ``scenario``: the paper's law (Table I's scenarios 1-5, the README's main job);
- ``env``: the Gymnasium environment's batch kernels (needs the ``envs`` extra);
- ``tuned``: the tuned law (``--controller tuned``, ``monopod tune``);
- ``simulate``: `monopod simulate`'s laws (Raibert's, the passive one, the gait replay);
- ``learned``: the shipped policy's forward pass (``--controller learned``).

On two cores (`compile_parallel`, `monopod compile --jobs 2`, the default) a second process
compiles the big control laws (the paper's, the tuned one: 10-20 s) on their own while this
one compiles the loop with Raibert's small law; the parts then find both in the cache. The
laws do not depend on the loop (it calls them through a C callback), so nothing is compiled
differently, only at the same time.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

TICKS_S = 0.005  # simulated time a part runs: a few control ticks compile the whole loop


@dataclass(frozen=True)
class Part:
    name: str
    what: str  # for a person: what compiling this part makes fast
    run: Callable[[], str | None]  # compiles (or loads); a string: why it was skipped


def _rough():
    from .params import RobotParams
    from .terrain_spec import TerrainSpec

    return TerrainSpec("rough", sigma_cm=0.5).build(RobotParams.reference())


def _scenario() -> None:
    from .scenarios import run_scenario

    ter = _rough()
    for n in (5, 4, 3, 2, 1):  # the main job's first; the others add their laws' callbacks
        run = run_scenario(n, terrain=ter, duration_s=TICKS_S)
        if n == 5:
            run.decisions()  # the law replayed for the plot's references (`scenario_plot`)


def _tuned() -> None:
    from .scenarios import run_scenario

    run_scenario(5, terrain=_rough(), duration_s=TICKS_S, controller="tuned").decisions()


def _simulate() -> None:
    from .cli import build_parser
    from .cli._args import params_from_args, terrain_from_args
    from .cli.simulate import _controller_and_state, _load_gait, _warm_up

    for controller in ("raibert", "passive", "gait"):
        a = build_parser().parse_args(["simulate", "--controller", controller,
                                       "--duration", f"{TICKS_S:g}"])
        p = params_from_args(a)
        ter = terrain_from_args(a, p)
        gait = _load_gait(a, p) if controller == "gait" else None
        ctl, state = _controller_and_state(a, p, ter, gait)
        _warm_up(p, ter, ctl, state, a)


def _learned() -> None:
    from .learning.evaluate import run_learned
    from .learning.policy import load_policy

    run_learned(load_policy(None), terrain=_rough(), duration_s=TICKS_S)


def _loop() -> None:
    """The simulator's loop alone, with Raibert's small law (`monopod simulate`'s)."""
    from .cli import build_parser
    from .cli._args import params_from_args, terrain_from_args
    from .cli.simulate import _controller_and_state, _warm_up

    a = build_parser().parse_args(["simulate", "--duration", f"{TICKS_S:g}"])
    p = params_from_args(a)
    ter = terrain_from_args(a, p)
    ctl, state = _controller_and_state(a, p, ter, None)
    _warm_up(p, ter, ctl, state, a)


class _LawCompiled(Exception):
    pass


def laws_alone(names: list[str]) -> None:
    """The control laws of parts `names` (scenario, tuned) compiled into the cache without
    the loop: each part's own scenario runs up to the simulation, which here only compiles
    the law's C callback (and with it the law) and stops. Run in a helper process."""
    from . import simulator
    from .scenarios import run_scenario
    from .simulator.controller import CompiledController, controller_callback

    def compile_law(p, ter, ctl, **kw):
        if isinstance(ctl, CompiledController):
            controller_callback(ctl.step)
        raise _LawCompiled

    simulator.simulate = compile_law  # this process simulates nothing
    runs = {"scenario": [dict(n=n) for n in (5, 4, 3, 2, 1)],
            "tuned": [dict(n=5, controller="tuned")]}
    ter = _rough()
    for name in names:
        for kw in runs.get(name, ()):
            try:
                run_scenario(kw.pop("n"), terrain=ter, duration_s=TICKS_S, **kw)
            except _LawCompiled:
                pass


LAW_PARTS = ("scenario", "tuned")  # the parts whose laws a second process can compile


def start_laws(names: list[str]) -> subprocess.Popen | None:
    """A helper process compiling the laws of `names` (None: no part has a big law)."""
    laws = [n for n in names if n in LAW_PARTS]
    if not laws:
        return None
    env = {**os.environ, "MONOPOD_COMPILE_NOTICE": "0"}
    code = f"from monopod.precompile import laws_alone; laws_alone({laws!r})"
    return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def _env() -> str | None:
    try:
        import gymnasium as gym
    except ImportError:
        return "Gymnasium is not installed (pip install -e '.[envs]')"
    import numpy as np

    from . import envs

    envs.register()
    for mode in ("force", "motor"):
        env = gym.make(envs.ENV_ID, sigma_cm=0.5, action_mode=mode)
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape, dtype=env.action_space.dtype))
        env.close()
    return None


PARTS: dict[str, Part] = {p.name: p for p in (
    Part("scenario", "the simulator's loop and the paper's law (monopod scenario, the main "
         "job)", _scenario),
    Part("env", "the Gymnasium environment (monopod/Hopper-v0, its vector form)", _env),
    Part("tuned", "the tuned law (--controller tuned, monopod tune)", _tuned),
    Part("simulate", "monopod simulate's laws (raibert, passive, gait)", _simulate),
    Part("learned", "the shipped policy (--controller learned)", _learned),
)}
# compiled first when a second process compiles the laws meanwhile
LOOP = Part("loop", "the simulator's loop (a second process compiles the laws meanwhile)",
            _loop)


@dataclass
class PartResult:
    name: str
    wall_s: float
    cpu_s: float
    compile_s: float  # 0.0: everything was in the cache already
    compiles: int
    skipped: str | None = None


def compile_part(name: str) -> PartResult:
    """Run part `name` (compiling what the cache lacks) and say what it took."""
    from . import _compiling

    part = LOOP if name == "loop" else PARTS[name]
    t0, c0 = time.perf_counter(), time.process_time()
    with _compiling.phase(part.what, announce=False) as ph:
        skipped = part.run()
    return PartResult(name, time.perf_counter() - t0, time.process_time() - c0, ph.compile_s,
                      ph.compiles, skipped)


def cache_location() -> str:
    """Where numba caches the kernels, for a person: NUMBA_CACHE_DIR when set, else the
    package's ``__pycache__`` folders (or numba's user-wide cache directory where those
    cannot be written), as numba's own locator answers for the simulator's loop."""
    from pathlib import Path

    from ._jitcache import cache_dir

    pkg = Path(__file__).resolve().parent
    d = cache_dir(str(pkg / "simulator" / "loop.py"))
    if d is None:
        return "nowhere (numba cannot cache here: every run compiles)"
    if os.environ.get("NUMBA_CACHE_DIR"):
        return f"NUMBA_CACHE_DIR={os.environ['NUMBA_CACHE_DIR']}"
    if pkg in d.resolve().parents:
        return f"the __pycache__ folders under {pkg}"
    return str(d.parent)
