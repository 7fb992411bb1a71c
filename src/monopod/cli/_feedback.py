"""Say what is happening when the program would otherwise sit silent.

`slow_notice` prints a line if a block is still running after a couple of seconds (the first
numba compilation takes minutes; a warm start takes well under a second, and then
nothing is printed), with an elapsed-time counter on a terminal. `progress_bar` is a tqdm bar
on a terminal and a start line elsewhere.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO

from ._args import stderr_is_tty

NOTICE_AFTER_S = 2.0  # a warm start loads the cached kernels well within this
COMPILE_MESSAGE = ("compiling the simulator's numba kernels (first run after installing or "
                   "updating monopod; a few minutes on 2 cores, cached on disk afterwards)")


@contextmanager
def slow_notice(message: str, *, after_s: float | None = None, stream: TextIO | None = None,
                prog: str = "monopod") -> Iterator[None]:
    """Print `message` if the block takes longer than `after_s` (default NOTICE_AFTER_S),
    then how long it took."""
    after_s = NOTICE_AFTER_S if after_s is None else after_s
    out = stream if stream is not None else sys.stderr
    tty = stream is None and stderr_is_tty()
    done = threading.Event()
    shown = threading.Event()
    t0 = time.perf_counter()

    def watch() -> None:
        if done.wait(after_s):
            return
        shown.set()
        print(f"{prog}: {message} ...", file=out, flush=True)
        while tty and not done.wait(1.0):
            print(f"\r  {time.perf_counter() - t0:4.0f} s", end="", file=out, flush=True)

    th = threading.Thread(target=watch, name="slow-notice", daemon=True)
    th.start()
    try:
        yield
    finally:
        done.set()
        th.join()
        if shown.is_set():
            lead = "\r" if tty else ""
            print(f"{lead}{prog}: done in {time.perf_counter() - t0:.0f} s", file=out,
                  flush=True)


def progress_bar(total: int, desc: str, unit: str, enabled: bool | None = None):
    """A tqdm bar on stderr (default: only on a terminal); None when disabled."""
    if enabled is None:
        enabled = stderr_is_tty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False, file=sys.stderr)
