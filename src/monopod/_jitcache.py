"""Keep numba's on-disk cache honest across modules.

numba keys a cached function on its own source file only. Kernels that inline code from
other modules (the simulator inlines the dynamics, the generated equations, the terrain)
would otherwise load stale machine code after those modules change. `guard` drops a
module's cache entries whenever the source of any dependency changed.
"""

from __future__ import annotations

import hashlib
from pathlib import Path


def guard(module_file: str, *dependency_files: str) -> None:
    src = Path(module_file)
    cache = src.parent / "__pycache__"
    digest = hashlib.sha256()
    for f in (module_file, *dependency_files):
        digest.update(Path(f).read_bytes())
    stamp = cache / f"{src.stem}.deps.sha256"
    want = digest.hexdigest()
    try:
        if stamp.read_text() == want:
            return
    except OSError:
        pass
    try:
        cache.mkdir(exist_ok=True)
        for f in cache.glob(f"{src.stem}.*.nb[ic]"):
            f.unlink(missing_ok=True)
        stamp.write_text(want)
    except OSError:
        pass  # read-only install: numba then keeps its cache elsewhere or compiles
