"""numba's disk cache is never stale: an edit to a kernel, or to anything it inlines or calls
from another module, recompiles wherever the cache lives (the package's __pycache__ or
NUMBA_CACHE_DIR); and every guarded module declares all the modules its kernels reach."""

from __future__ import annotations

import ast
import importlib
import importlib.util
import inspect
import json
import os
import pkgutil
import shutil
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

import monopod
from monopod import _jitcache

SRC = Path(monopod.__file__).resolve().parent

# One process of the edited package: two cached kernels of the simulator: `actuator`
# (simulator/contact.py) inlines dynamics.sea_motor_velocity_for_torque (one module away) and
# `contact_force` (simulator/events.py) reaches _generated.stance_terms through contact and
# dynamics (two and three modules away).
PROBE = r"""
import json
import numpy as np
from monopod import RobotParams
from monopod.simulator import core
p = RobotParams.reference().array()
q = np.array([0.0, 1.0, 0.1, 0.2, 0.95])
qd = np.array([0.1, -0.2, 0.3, 0.4, 0.5])
u = np.array([0.05, -0.02])
cmd = np.array([0.3, 1.2, 0.0, 0.0])
ws = core.workspace()
f = ws.flow._replace(q=q, qd=qd, u=u)
core.actuator(f, cmd, core.FORCE, p, 0.0)
ud = f.ud.copy()
z = np.zeros(core.NZ)
z[:5], z[5:10], z[10:12] = q, qd, u
fst = np.zeros(core.N_FST)
fst[core.F_NY] = 1.0  # stick on flat ground
opts = np.zeros(core.N_OPTS)
opts[core.O_ACT] = core.FORCE
model = core.Model(p, opts, core.Ground(np.zeros(1), np.zeros(1), 0.0))
run = core.Run(np.zeros(core.N_IST, dtype=np.int64), fst, cmd, None)
core.contact_force(z, core.STICK, model, run, ws)
lam = ws.flow.lam
hits = 0
if hasattr(core.actuator, "stats"):  # not under NUMBA_DISABLE_JIT
    hits = sum(sum(f.stats.cache_hits.values()) for f in (core.actuator, core.contact_force))
print(json.dumps({"ud": ud.tolist(), "lam": lam.tolist(), "cache_hits": hits}))
"""


def _run(root: Path, env_extra: dict) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(PYTHONPATH=str(root), **env_extra)
    r = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True,
                       cwd=root, timeout=600)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def _edit(path: Path, old: str, new: str, after: str = "") -> None:
    text = path.read_text()
    start = text.index(after) if after else 0
    i = text.index(old, start)
    path.write_text(text[:i] + new + text[i + len(old):])


@pytest.mark.parametrize("location", ["__pycache__", "NUMBA_CACHE_DIR"])
def test_edits_to_inlined_and_called_kernels_recompile(tmp_path, location):
    root = tmp_path / "src"
    shutil.copytree(SRC, root / "monopod", ignore=shutil.ignore_patterns("__pycache__"))
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "nbcache")} if location == "NUMBA_CACHE_DIR" else {}
    interp = {**env, "NUMBA_DISABLE_JIT": "1"}  # the edited source, interpreted: the truth

    first = _run(root, env)
    again = _run(root, env)
    assert again["cache_hits"] == 2, "the second process must load both kernels from disk"
    assert again["ud"] == first["ud"] and again["lam"] == first["lam"]
    where = (tmp_path / "nbcache") if env else (root / "monopod" / "simulator" / "__pycache__")
    cached = [f for pat in ("contact.actuator-*.nbi", "events.contact_force-*.nbi")
              for f in where.rglob(pat)]
    assert len(cached) >= 2, "the cache is where numba's locator says it is"

    # 1. the SEA force loop halves its correction: u'_alpha = q'_alpha + (u'_alpha - q'_alpha)/2
    _edit(root / "monopod" / "model" / "dynamics.py",
          "(p[P_ALPHA0] + u[0] - q[3])) / p[P_BA]",
          "(p[P_ALPHA0] + u[0] - q[3])) / (2.0 * p[P_BA])")
    edited = _run(root, env)
    qd_alpha = 0.4
    assert edited["ud"][0] == pytest.approx(qd_alpha + 0.5 * (first["ud"][0] - qd_alpha),
                                            rel=1e-14)
    assert edited["ud"][1] == first["ud"][1]
    assert edited["cache_hits"] == 0
    if location == "__pycache__":
        return  # the edits below reach the cache the same way wherever it lives: once is enough

    # 2. twice the main body's weight in the stance dynamics (generated equations, reached
    # through contact.contact_dynamics and dynamics.forward_dynamics_flat)
    _edit(root / "monopod" / "model" / "_generated.py", "out1[1] = p[0]*p[8]",
          "out1[1] = 2.0*p[0]*p[8]", after="def stance_terms")
    edited2 = _run(root, env)
    truth = _run(root, interp)
    np.testing.assert_allclose(edited2["lam"], truth["lam"], rtol=1e-12, atol=1e-14)
    # the leg force is commanded, so the extra weight mostly accelerates the body: a small
    # change of the normal force, but 1e9 times the round-off the comparison above allows
    assert abs(edited2["lam"][1] - first["lam"][1]) > 1e-3
    np.testing.assert_allclose(edited2["ud"], truth["ud"], rtol=1e-12)

    # 3. an edit no kernel depends on keeps the cache
    with open(root / "monopod" / "cli.py", "a") as f:
        f.write("\n# an edit that changes no compiled code\n")
    assert _run(root, env)["cache_hits"] == 2


def test_cache_dir_follows_numba_cache_dir(tmp_path):
    probe = ("from monopod import _jitcache\n"
             "from monopod.simulator import core\n"
             "print(_jitcache.cache_dir(core.__file__))\n"
             "print(core.rhs_flat.stats.cache_path)\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["PYTHONPATH"] = str(SRC.parent)
    for extra in ({}, {"NUMBA_CACHE_DIR": str(tmp_path / "c")}):
        r = subprocess.run([sys.executable, "-c", probe], env={**env, **extra},
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        ours, numbas = r.stdout.split()
        assert ours == numbas
        if extra:
            assert Path(ours).parent == tmp_path / "c"


# -- every guarded module declares what its kernels reach -----------------------------------
def _package_modules() -> list[types.ModuleType]:
    mods = [monopod]
    for info in pkgutil.walk_packages(monopod.__path__, "monopod."):
        mods.append(importlib.import_module(info.name))
    return mods


def _imported_names(mod: types.ModuleType) -> dict[str, str]:
    """Names bound by the module's imports from the package -> the source module's file."""
    tree = ast.parse(Path(mod.__file__).read_text())
    out: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = importlib.util.resolve_name("." * node.level + (node.module or ""),
                                               mod.__package__) if node.level else node.module
            if not base or not base.startswith("monopod"):
                continue
            for a in node.names:
                full = f"{base}.{a.name}"
                target = sys.modules.get(full) or sys.modules.get(base)
                if target is not None and getattr(target, "__file__", None):
                    out[a.asname or a.name] = str(Path(target.__file__).resolve())
    return out


def _code_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            names |= _code_names(c)
    return names


def _reach(disp: CPUDispatcher) -> set[str]:
    """Files whose source the compiled code of `disp` depends on: modules of the kernels it
    calls (transitively) and of the globals it reads, as imported by name."""
    seen: set[int] = set()
    files: set[str] = set()
    todo = [disp]
    while todo:
        d = todo.pop()
        if id(d) in seen:
            continue
        seen.add(id(d))
        fn = d.py_func
        mod = sys.modules[fn.__module__]
        imported = _imported_names(mod)
        names = _code_names(fn.__code__)
        for n in names:
            v = fn.__globals__.get(n)
            if n in imported:
                files.add(imported[n])
            if isinstance(v, CPUDispatcher):
                todo.append(v)
            elif isinstance(v, types.ModuleType):
                for attr in names:
                    w = getattr(v, attr, None)
                    if isinstance(w, CPUDispatcher):
                        todo.append(w)
        files.add(str(Path(inspect.getfile(fn)).resolve()))
    return files


def test_every_cached_kernel_module_guards_all_it_reaches():
    checked = 0
    for mod in _package_modules():
        own = str(Path(mod.__file__).resolve())
        kernels = [v for v in vars(mod).values() if isinstance(v, CPUDispatcher)
                   and v._cache.cache_path is not None
                   and str(Path(inspect.getfile(v.py_func)).resolve()) == own]
        if not kernels:
            continue
        needed = set().union(*(_reach(k) for k in kernels)) - {own}
        if not needed:
            continue
        checked += 1
        assert own in _jitcache.GUARDS, f"{mod.__name__} reaches {sorted(needed)} unguarded"
        missing = needed - set(_jitcache.GUARDS[own])
        assert not missing, f"{mod.__name__}: guard misses {sorted(missing)}"
    assert checked >= 2  # core and dynamics at least: the check has something to check
