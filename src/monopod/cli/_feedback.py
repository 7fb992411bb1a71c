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

from .. import _compiling
from ._args import stderr_is_tty

NOTICE_AFTER_S = 2.0  # a warm start loads the cached kernels well within this
PROGRESS_EVERY_S = _compiling.PROGRESS_EVERY_S  # off a terminal, an elapsed-time line as often
COMPILE_MESSAGE = (f"compiling the simulator's numba kernels ({_compiling.HINT}; "
                   f"{_compiling.AHEAD})")


@contextmanager
def slow_notice(message: str, *, after_s: float | None = None, stream: TextIO | None = None,
                prog: str = "monopod") -> Iterator[None]:
    """Print `message` if the block takes longer than `after_s` (default NOTICE_AFTER_S),
    the elapsed time while it runs, then how long it took and how much of it numba spent
    compiling (`monopod._compiling`, whose own notice this one replaces inside the block)."""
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
        while not done.wait(1.0 if tty else PROGRESS_EVERY_S):
            el = time.perf_counter() - t0
            if tty:
                print(f"\r  {el:4.0f} s", end="", file=out, flush=True)
            else:
                print(f"{prog}: ... {el:.0f} s so far", file=out, flush=True)

    th = threading.Thread(target=watch, name="slow-notice", daemon=True)
    th.start()
    try:
        with _compiling.phase(message, announce=False) as compiled:
            yield
    finally:
        done.set()
        th.join()
        if shown.is_set():
            lead = "\r" if tty else ""
            spent = (f" ({compiled.compile_s:.0f} s of it compiling)" if compiled.compile_s
                     >= 0.5 else "")
            print(f"{lead}{prog}: done in {time.perf_counter() - t0:.0f} s{spent}", file=out,
                  flush=True)


def progress_bar(total: int, desc: str, unit: str, enabled: bool | None = None):
    """A tqdm bar on stderr (default: only on a terminal); None when disabled."""
    if enabled is None:
        enabled = stderr_is_tty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False, file=sys.stderr)
