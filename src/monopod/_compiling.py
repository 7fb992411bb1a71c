"""Say when numba compiles, and for how long; keep compilation out of timed runs.

numba compiles a kernel the first time it is called with a new signature and nothing usable
is in its on-disk cache (a fresh install, an edited kernel, a new NUMBA_CACHE_DIR). That is
seconds to minutes during which a program would otherwise sit silent. This module listens
to numba's own compile events (``numba:compile`` fires on a cache miss only: loading a
cached kernel is not a compile), so every compile in the process is seen, whoever triggers
it:

- a line on stderr when a compile has run for `NOTICE_AFTER_S`, then the elapsed time while
  it runs (updated in place on a terminal, a line every `PROGRESS_EVERY_S` elsewhere), then
  ``compiled in N s``; the first such line of a process names `monopod compile`, which fills
  the cache ahead of time (`monopod.precompile`);
- `phase(what)` groups the compiles of a block (a simulation's warm-up, an environment's
  first reset) into one notice naming `what`, and returns their total;
- `compile_seconds()` is the process's total, so a run's wall time can be reported without
  its compilation.

Set ``MONOPOD_COMPILE_NOTICE=0`` to silence the lines (the times are still kept).
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

NOTICE_AFTER_S = 1.0  # a cache load never gets here; the smallest compile barely does
PROGRESS_EVERY_S = 15.0  # off a terminal: one elapsed-time line this often
DEFAULT_WHAT = "the numba kernels"
HINT = "first run after installing or updating monopod; cached on disk afterwards"
# said with the first notice of a process: the command that compiles everything at once
AHEAD = "`monopod compile` compiles every kernel ahead of time"


@dataclass
class PhaseTimes:
    """The compilation inside one `phase` block (seconds; 0.0 when everything was cached)."""

    compile_s: float = 0.0
    compiles: int = 0


class _Tracker:
    """The process-wide state behind the notices (numba compiles under one global lock, so
    compile events never overlap; a lock still guards the printing thread)."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.total_s = 0.0
        self.n = 0
        self.depth = 0  # nesting of numba:compile events (a kernel compiles its callees)
        self.t_top = 0.0  # start of the running top-level compile
        # per thread: its open phases and whether a caller announces them itself (`muted`,
        # `cli._feedback.slow_notice`); a compile runs in the thread that called the kernel
        self.local = threading.local()
        self.notice: _Notice | None = None
        self.hinted = False  # AHEAD said in this process

    @property
    def phases(self) -> list[tuple[str, PhaseTimes, str | None]]:
        """The calling thread's open phases, innermost last."""
        try:
            return self.local.phases
        except AttributeError:
            self.local.phases = []
            return self.local.phases

    # numba:compile listener -------------------------------------------------------------
    def on_start(self) -> None:
        with self.lock:
            self.depth += 1
            if self.depth > 1:
                return
            self.t_top = time.perf_counter()
            if self.notice is None and not getattr(self.local, "muted", 0):
                what, _, hint = self.phases[-1] if self.phases else (DEFAULT_WHAT, None, None)
                self.notice = _Notice(what, self.t_top, hint)

    def on_end(self) -> None:
        closing = None
        with self.lock:
            self.depth -= 1
            if self.depth > 0:
                return
            dt = time.perf_counter() - self.t_top
            self.total_s += dt
            self.n += 1
            for _, times, _ in self.phases:
                times.compile_s += dt
                times.compiles += 1
            if self.notice is not None:
                self.notice.compile_s += dt
                if not self.phases:  # outside a phase a notice lasts one top-level compile
                    closing, self.notice = self.notice, None
        if closing is not None:
            closing.close()


class _Notice:
    """One notice: shown once the compiling has lasted NOTICE_AFTER_S, closed with its
    total."""

    def __init__(self, what: str, t0: float, hint: str | None = None) -> None:
        self.what = what
        self.hint = hint
        self.t0 = t0
        self.compile_s = 0.0
        self.out = sys.stderr
        self.quiet = os.environ.get("MONOPOD_COMPILE_NOTICE", "1").strip() in ("0", "no", "off")
        try:
            self.tty = self.out.isatty()
        except (AttributeError, ValueError):
            self.tty = False
        self.shown = False
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._watch, name="monopod-compile-notice",
                                       daemon=True)
        self.thread.start()

    def _print(self, text: str, end: str = "\n") -> None:
        try:
            print(text, end=end, file=self.out, flush=True)
        except (OSError, ValueError):  # a closed stream: the notice is not worth a failure
            pass

    def compiling_s(self) -> float:
        """The notice's compile time so far: its finished compiles and the running one (a
        phase's wall time also holds cache loads and the work between compiles, which are
        not worth a notice). Called with the tracker's lock held."""
        running = time.perf_counter() - _TRACKER.t_top if _TRACKER.depth > 0 else 0.0
        return self.compile_s + running

    def _watch(self) -> None:
        if self.quiet:
            return
        while True:  # the notice once the compiling itself has lasted NOTICE_AFTER_S
            with _TRACKER.lock:
                wait = NOTICE_AFTER_S - self.compiling_s()
            if wait <= 0.0:
                break
            if self.done.wait(max(wait, 0.05)):
                return
        with _TRACKER.lock:
            if self.done.is_set():
                return
            self.shown = True
            if self.hint is not None:  # code no cache holds: `monopod compile` cannot help
                hint = self.hint
            else:
                hint = HINT if _TRACKER.hinted else f"{HINT}; {AHEAD}"
                _TRACKER.hinted = True
            self._print(f"monopod: compiling {self.what} ({hint}) ...")
        every = 1.0 if self.tty else PROGRESS_EVERY_S
        while not self.done.wait(every):
            with _TRACKER.lock:
                if self.done.is_set():
                    return
                el = self.compiling_s()
                if self.tty:
                    self._print(f"\r  {el:4.0f} s", end="")
                else:
                    self._print(f"monopod: still compiling {self.what}, {el:.0f} s so far")

    def close(self) -> None:
        """Stop the watcher, then say how long it took (if the notice was shown). Called
        without the tracker's lock held (the watcher takes it)."""
        self.done.set()
        self.thread.join()
        if self.shown:
            lead = "\r" if self.tty else ""
            self._print(f"{lead}monopod: compiled {self.what} in {self.compile_s:.1f} s")


_TRACKER = _Tracker()


def _install() -> None:
    from numba.core import event

    class _Listener(event.Listener):
        def on_start(self, event_):
            _TRACKER.on_start()

        def on_end(self, event_):
            _TRACKER.on_end()

    event.register("numba:compile", _Listener())


_install()


@contextmanager
def phase(what: str = DEFAULT_WHAT, *, announce: bool = True,
          hint: str | None = None) -> Iterator[PhaseTimes]:
    """Group the compiles inside the block into one notice naming `what` (none with
    announce=False: the caller says what the block does); `hint`: the notice's reason in
    place of HINT's (for code compiled in every process, which the disk cache cannot hold).
    The yielded PhaseTimes holds their total when the block ends."""
    times = PhaseTimes()
    with _TRACKER.lock:
        _TRACKER.phases.append((what, times, hint))
        _TRACKER.local.muted = getattr(_TRACKER.local, "muted", 0) + (not announce)
    try:
        yield times
    finally:
        with _TRACKER.lock:
            _TRACKER.phases.pop()
            _TRACKER.local.muted -= not announce
            notice = _TRACKER.notice if not _TRACKER.phases else None
            if notice is not None:
                _TRACKER.notice = None
        if notice is not None:
            notice.close()


def compile_seconds() -> float:
    """Seconds this process has spent compiling numba kernels (cache loads excluded)."""
    return _TRACKER.total_s


def compile_count() -> int:
    """Top-level numba compiles in this process (each with the callees it compiled)."""
    return _TRACKER.n
