"""The simulator's tick loop runs without numba's reference counting (`loop._ticks`: the
atomic increments on every array a tick reads cost a third of a tick): nothing it calls may
hand it an array it would have to release, or take one it does not own."""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
from pathlib import Path

from numba.core.runtime import _nrt_python, rtsys

from monopod import RobotParams
from monopod.control import raibert_hopper
from monopod.simulator import State, simulate
from monopod.terrain_spec import make_terrain

# the kernels that allocate (and so keep reference counting): the loop's scratch, made by
# run_chunk once per chunk before the ticks
ROOT = Path(__file__).resolve().parent.parent
ALLOCATORS = {"workspace", "mode_scratch"}


def _run():
    # steps: touch-downs, stick/slide switches, risers and vertices, and a fall
    return simulate(RobotParams.reference(), make_terrain("rough", sigma_cm=2.0, seed=1,
                                                          join="steps"),
                    raibert_hopper(speed=0.1), duration_s=8.0,
                    initial_state=State.apex(1.2, 0.05))


_PROBE = """
import gc, json
from numba.core.registry import CPUDispatcher
import tests.test_loop_refcounts as t
t._run()
out = []
for o in gc.get_objects():
    if isinstance(o, CPUDispatcher) and (o.__module__ or "").startswith(
            ("monopod.simulator", "monopod.model")):
        for cres in o.overloads.values():
            out.append([o.__module__, o.__name__, str(cres.signature.return_type)])
print(json.dumps(out))
"""


def test_no_kernel_of_the_loop_returns_an_array_but_the_allocators(tmp_path):
    # compiled from an empty cache in a process of its own: every kernel the loop reaches
    # is then a dispatcher with its signature (a cache load shows the loop's only)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), PYTHONPATH=os.pathsep.join(
        [str(ROOT), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, cwd=ROOT,
                         capture_output=True, text=True, timeout=600, check=True)
    kernels = json.loads(out.stdout.strip().splitlines()[-1])
    names = {name for _, name, _ in kernels}
    assert {"_ticks", "_switch", "settle", "choose_mode", "dopri_step"} <= names
    returning = {(mod, name) for mod, name, rt in kernels if "array(" in rt}
    assert {name for _, name in returning} <= ALLOCATORS, returning


def test_a_run_leaves_no_numba_allocation_behind():
    _run()  # compiled or loaded
    gc.collect()
    _nrt_python.memsys_enable_stats()
    try:
        s0 = rtsys.get_allocation_stats()
        for _ in range(3):
            r = _run()
            del r
        gc.collect()
        s1 = rtsys.get_allocation_stats()
    finally:
        _nrt_python.memsys_disable_stats()
    allocs = s1.alloc - s0.alloc
    assert allocs > 0  # the scratch of every chunk
    assert s1.free - s0.free == allocs
    assert s1.mi_free - s0.mi_free == s1.mi_alloc - s0.mi_alloc
