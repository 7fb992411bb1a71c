"""Keep numba's on-disk cache honest across modules.

numba keys a cached function on its own source file only (a hash of that file's bytes).
Kernels that inline or call code from other modules (the simulator inlines the dynamics, the
generated equations, the terrain and the parameter layout) would otherwise load stale machine
code after those modules change. `guard(module_file, *dependency_files)`, called at the top
of a module before its first `@njit(cache=True)`, drops that module's cache entries whenever
the source of the module or of any declared dependency changed.

The entries are looked for where numba itself puts them: the directory comes from numba's
own cache locator for a function of `module_file` (`NUMBA_CACHE_DIR/<dir>_<hash>/` when that
variable is set, else the module's `__pycache__`, else numba's user-wide cache directory,
honouring `NUMBA_CACHE_LOCATOR_CLASSES`). The dependency stamp lives beside the entries, so
every cache location is checked on its own.

`GUARDS` records the declared dependencies of every guarded module (a test checks them
against what each module's compiled functions really reference).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

GUARDS: dict[str, tuple[str, ...]] = {}


def cache_dir(module_file: str) -> Path | None:
    """The directory numba caches the functions of `module_file` in (None: no cache).

    Asks numba's cache machinery for a stand-in function compiled "from" that file, so the
    answer follows numba's locator rules, environment variables included."""
    try:
        from numba.core.caching import FunctionCache

        ns: dict = {}
        exec(compile("def _cache_probe():\n    pass\n", module_file, "exec"), ns)
        return Path(FunctionCache(ns["_cache_probe"]).cache_path)
    except Exception:  # noqa: BLE001 - no usable cache location: numba will not cache either
        return None


def deps_digest(module_file: str, *dependency_files: str) -> str:
    digest = hashlib.sha256()
    for f in (module_file, *dependency_files):
        digest.update(os.fsencode(Path(f).name))
        digest.update(Path(f).read_bytes())
    return digest.hexdigest()


def guard(module_file: str, *dependency_files: str) -> None:
    """Drop the cached machine code of `module_file`'s functions if any source changed."""
    src = Path(module_file)
    GUARDS[str(src.resolve())] = tuple(str(Path(f).resolve()) for f in dependency_files)
    cache = cache_dir(module_file)
    if cache is None:
        return
    stamp = cache / f"{src.stem}.deps.sha256"
    want = deps_digest(module_file, *dependency_files)
    try:
        if stamp.read_text() == want:
            return
    except OSError:
        pass
    try:
        cache.mkdir(parents=True, exist_ok=True)
        for f in cache.glob(f"{src.stem}.*.nb[ic]"):
            f.unlink(missing_ok=True)
        tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}.tmp")
        tmp.write_text(want)
        os.replace(tmp, stamp)
    except OSError:
        pass  # read-only cache location: numba then cannot write there either
