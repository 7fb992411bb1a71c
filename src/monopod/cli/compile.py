"""`monopod compile`: compile the numba kernels ahead of time (once, after installing).

Registered by the main CLI through `add_parser(subparsers)`. Runs each part of
`monopod.precompile` (the main job's kernels, the environment's, ...) for a few control
ticks, so numba compiles them into its on-disk cache now instead of at a user's first run;
says each part's compile time as it goes. A part that is cached already only loads (about a
second), so running it again is harmless.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time

from ._args import int_type, stderr_is_tty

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
    sp.add_argument("--jobs", type=int_type("--jobs", 1, 2), default=2, metavar="N",
                    help="processes: 2 (the default) compiles the big control laws (the "
                    "paper's, the tuned one: about 20 s of CPU) in a second process beside "
                    "the loop, which on two free cores saves about that much wall time (on "
                    "one core it is 1); 1 compiles everything in this one")
    sp.set_defaults(func=run)
    return sp


def _say(text: str, end: str = "\n") -> None:
    print(text, end=end, file=sys.stderr, flush=True)


def _ticking(fn, tty: bool):
    """fn() with the elapsed time said while it runs (in place on a terminal, a line every
    PROGRESS_EVERY_S elsewhere)."""
    done = threading.Event()
    t0 = time.perf_counter()

    def tick() -> None:
        while not done.wait(1.0 if tty else PROGRESS_EVERY_S):
            el = time.perf_counter() - t0
            _say(f"\r  {el:4.0f} s", end="") if tty else _say(
                f"monopod compile: ... {el:.0f} s so far")

    th = threading.Thread(target=tick, name="monopod-compile-progress", daemon=True)
    th.start()
    try:
        return fn()
    finally:
        done.set()
        th.join()


def _cores() -> int:
    """The cores this process may run on (a second process on one core only competes)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _verdict(r) -> str:
    if r.skipped:
        return f"skipped: {r.skipped}"
    if r.compiles and r.compile_s >= CACHED_BELOW_S:
        return f"compiled in {r.compile_s:.1f} s ({r.wall_s:.1f} s wall, {r.cpu_s:.1f} s CPU)"
    return f"cached already (loaded in {r.wall_s:.1f} s)"


def run(a: argparse.Namespace) -> int:
    import resource

    from numba.core import config

    from ..precompile import LAW_PARTS, LOOP, PARTS, cache_location, compile_part, start_laws

    if config.DISABLE_JIT:
        _say("monopod compile: numba's JIT is off (NUMBA_DISABLE_JIT=1): nothing to compile")
        return 0
    names = list(dict.fromkeys(a.part)) if a.part else list(PARTS)
    tty = stderr_is_tty()
    t0, c0 = time.perf_counter(), time.process_time()
    ch0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    helper = start_laws(names) if min(a.jobs, _cores()) > 1 else None
    # with a helper: the loop first (with a small law), the laws' parts last, after it
    plan = (["loop"] if helper else []) + [n for n in names if not helper or n not in LAW_PARTS]
    plan += [n for n in names if helper and n in LAW_PARTS]
    laws = ", ".join(n for n in names if n in LAW_PARTS)
    _say(f"monopod compile: {len(names)} part(s) into numba's cache, {cache_location()}"
         + (f"; a second process compiles the laws of {laws}" if helper else ""))
    total_compile = 0.0
    for k, name in enumerate(plan, 1):
        tag = f"monopod compile: [{k}/{len(plan)}] {name}"
        if helper is not None and name in LAW_PARTS:
            _say("monopod compile: waiting for the second process (the laws) ...")
            tw = time.perf_counter()
            _, err = _ticking(helper.communicate, tty)
            lead = "\r" if tty else ""
            if helper.returncode != 0:
                last = (err.strip().splitlines() or ["no message"])[-1]
                _say(f"{lead}monopod compile: the second process failed ({last}); this one "
                     "compiles the laws")
            else:
                _say(f"{lead}monopod compile: the second process done "
                     f"({time.perf_counter() - tw:.1f} s waited)")
            helper = None
        what = (LOOP if name == "loop" else PARTS[name]).what
        _say(f"{tag}: {what} ...")
        r = _ticking(lambda name=name: compile_part(name), tty)
        total_compile += r.compile_s
        _say(("\r" if tty else "") + f"{tag}: {_verdict(r)}")
    ch1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    child_cpu = (ch1.ru_utime - ch0.ru_utime) + (ch1.ru_stime - ch0.ru_stime)
    _say(f"monopod compile: done in {time.perf_counter() - t0:.1f} s wall, "
         f"{time.process_time() - c0 + child_cpu:.1f} s CPU"
         + (f" ({child_cpu:.1f} s of it the second process's)" if child_cpu > 0 else "")
         + f", {total_compile:.1f} s of it compiling here; later runs load these kernels from "
         "the cache")
    return 0
