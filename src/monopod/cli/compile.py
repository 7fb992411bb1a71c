"""`monopod compile`: compile the numba kernels ahead of time (once, after installing).

Registered by the main CLI through `add_parser(subparsers)`. Runs each part of
`monopod.precompile` (the main job's kernels, the environment's, ...) for a few control
ticks, so numba compiles them into its on-disk cache now instead of at a user's first run;
says each part's compile time as it goes. A part that is cached already only loads (about a
second), so running it again is harmless.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

from ._args import stderr_is_tty

PROGRESS_EVERY_S = 15.0  # off a terminal: one elapsed-time line this often
# a part that compiled less than this was cached: the laws' C callbacks (never cached by
# numba) compile in every process, ~0.1 s each
CACHED_BELOW_S = 0.5


def add_parser(sub) -> argparse.ArgumentParser:
    from ..precompile import PARTS

    parts = "; ".join(f"{p.name}: {p.what}" for p in PARTS.values())
    sp = sub.add_parser(
        "compile", help="compile the numba kernels ahead of time (run once after installing)",
        description="Compile the numba kernels into numba's on-disk cache now, so that no "
        "later command or environment compiles at its first run (about a minute of CPU "
        "from an empty cache; a part already cached only loads). The cache is the package's "
        "__pycache__, or NUMBA_CACHE_DIR when set (set it the same way for the later runs). "
        f"Parts: {parts}.")
    sp.add_argument("--part", choices=tuple(PARTS), action="append", default=None,
                    help="compile only this part (repeatable; default: all of them)")
    sp.set_defaults(func=run)
    return sp


def _say(text: str, end: str = "\n") -> None:
    print(text, end=end, file=sys.stderr, flush=True)


def run(a: argparse.Namespace) -> int:
    from ..precompile import PARTS, cache_location, compile_part

    names = list(dict.fromkeys(a.part)) if a.part else list(PARTS)
    _say(f"monopod compile: {len(names)} part(s) into numba's cache, {cache_location()}")
    tty = stderr_is_tty()
    t0, c0 = time.perf_counter(), time.process_time()
    total_compile = 0.0
    for k, name in enumerate(names, 1):
        head = f"monopod compile: [{k}/{len(names)}] {name}: {PARTS[name].what}"
        _say(f"{head} ...")
        done = threading.Event()
        t_part = time.perf_counter()

        def tick(t_part=t_part, done=done) -> None:
            while not done.wait(1.0 if tty else PROGRESS_EVERY_S):
                el = time.perf_counter() - t_part
                _say(f"\r  {el:4.0f} s", end="") if tty else _say(
                    f"monopod compile: ... {el:.0f} s so far")

        th = threading.Thread(target=tick, name="monopod-compile-progress", daemon=True)
        th.start()
        try:
            r = compile_part(name)
        finally:
            done.set()
            th.join()
        total_compile += r.compile_s
        lead = "\r" if tty else ""
        if r.skipped:
            verdict = f"skipped: {r.skipped}"
        elif r.compiles and r.compile_s >= CACHED_BELOW_S:
            verdict = (f"compiled in {r.compile_s:.1f} s ({r.wall_s:.1f} s wall, "
                       f"{r.cpu_s:.1f} s CPU)")
        else:
            verdict = f"cached already (loaded in {r.wall_s:.1f} s)"
        _say(f"{lead}monopod compile: [{k}/{len(names)}] {name}: {verdict}")
    _say(f"monopod compile: done in {time.perf_counter() - t0:.1f} s wall, "
         f"{time.process_time() - c0:.1f} s CPU, {total_compile:.1f} s of it compiling; "
         "later runs load these kernels from the cache")
    return 0
