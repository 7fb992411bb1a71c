"""The log of a run in bounded memory: every N-th control tick stored, every tick reduced.

The compiled loop (`core.run_chunk`) writes one row per control tick into ``log[k]``, k the
absolute tick. A run stores only the ticks k with ``k % decimation == 0`` (the log rate is the
control rate / decimation); the rows in between are written into a small chunk buffer, folded
into the run's reductions (peak actuator efforts, limit violations, largest friction ratio:
every tick, so the summary never depends on the log rate), and dropped.

Memory of a run (what `simulate` allocates, besides the process itself): a chunk buffer of at
most `CHUNK_TICKS_MAX` rows, `ROW_BYTES` per stored row and `EVENT_BYTES` per event (touch-down,
lift-off, apex: about 3 per stride, ~10 per simulated second when hopping). `plan_memory`
states that bound up front and refuses a run that would not fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from . import core

ROW_BYTES = core.NCOL * 8
EVENT_BYTES = 8 + 8 + core.NZ * 8 + core.N_EV_INFO * 8  # ev_t, ev_kind, ev_z, ev_info
# planning figure for the event store: 3 events per stride at strides of >= 0.15 s; the
# event arrays grow on demand (x1.5), so a run with more events still completes
EVENTS_PER_S_PLANNED = 20.0
EVENT_GROWTH = 1.5
CHUNK_TICKS_MAX = 4096
DEFAULT_MAX_MEMORY_MB = 2048.0


def _gib(n: float) -> str:
    for unit, f in (("GiB", 2**30), ("MiB", 2**20), ("kiB", 2**10)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n:.0f} B"


def available_memory_bytes() -> float | None:
    """MemAvailable of the machine (Linux), or None where it cannot be read."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return None


@dataclass(frozen=True)
class MemoryPlan:
    """What a run will hold in memory; `bytes` is the stated bound."""

    duration_s: float
    control_rate_hz: float
    log_rate_hz: float
    stored_rows: int
    log_bytes: int
    event_bytes: int
    other_bytes: int
    budget_bytes: float
    budget_source: str
    other_label: str = "controller data and chunk buffer"

    @property
    def bytes(self) -> int:
        return self.log_bytes + self.event_bytes + self.other_bytes

    @property
    def bytes_per_simulated_s(self) -> float:
        return ROW_BYTES * self.log_rate_hz + EVENT_BYTES * EVENTS_PER_S_PLANNED * EVENT_GROWTH

    @property
    def fits(self) -> bool:
        return self.bytes <= self.budget_bytes

    def max_log_rate_hz(self) -> float:
        """The largest log rate dividing the control rate whose run fits the budget (0: none)."""
        spare = self.budget_bytes - self.event_bytes - self.other_bytes
        if spare <= 0:
            return 0.0
        rows = spare / ROW_BYTES
        n = max(1, math.ceil(self.control_rate_hz * self.duration_s / rows))
        return self.control_rate_hz / n

    def describe(self) -> str:
        return (f"{_gib(self.bytes)} for {self.duration_s:g} s: log {_gib(self.log_bytes)} "
                f"({self.stored_rows} rows at {self.log_rate_hz:g} Hz, {ROW_BYTES} B each), "
                f"events {_gib(self.event_bytes)}, {self.other_label} {_gib(self.other_bytes)} "
                f"({_gib(self.bytes_per_simulated_s)} per simulated second for log and events)")


def plan_memory(
    duration_s: float,
    control_rate_hz: float,
    log_rate_hz: float,
    *,
    max_memory_mb: float = DEFAULT_MAX_MEMORY_MB,
    other_bytes: int = 0,
    other_label: str | None = None,
    names: dict[str, str] | None = None,
) -> MemoryPlan:
    """The memory bound of a run; raises ParameterError (naming the duration) if it would not
    fit in `max_memory_mb` or in the machine's available memory, with the figure and the log
    rate that would fit. `names` maps "duration", "log_rate", "max_memory" to the names the
    caller's user typed (API keywords by default, CLI options from the CLI)."""
    nm = {"duration": "duration_s", "log_rate": "log_rate_hz", "max_memory": "max_memory_mb"}
    nm.update(names or {})
    n_ticks = math.ceil(duration_s * control_rate_hz - 1e-9)
    decim = decimation(control_rate_hz, log_rate_hz, nm["log_rate"])
    rows = -(-n_ticks // decim)
    chunk = min(n_ticks, CHUNK_TICKS_MAX, int(control_rate_hz) + 1) * ROW_BYTES
    n_ev = max(256.0, EVENTS_PER_S_PLANNED * duration_s)
    budget = max_memory_mb * 2**20
    source = f"{nm['max_memory']} = {max_memory_mb:g} MiB"
    avail = available_memory_bytes()
    if avail is not None and 0.8 * avail < budget:
        budget, source = 0.8 * avail, f"80 % of the available memory ({_gib(avail)})"
    plan = MemoryPlan(
        duration_s=duration_s, control_rate_hz=control_rate_hz,
        log_rate_hz=control_rate_hz / decim, stored_rows=rows, log_bytes=rows * ROW_BYTES,
        event_bytes=int(n_ev * EVENT_BYTES * EVENT_GROWTH), other_bytes=chunk + other_bytes,
        budget_bytes=budget, budget_source=source,
        **({"other_label": other_label} if other_label else {}),
    )
    if not plan.fits:
        best = plan.max_log_rate_hz()
        hint = (f"store fewer rows: {nm['log_rate']} <= {best:.4g} Hz fits" if best > 0
                else f"shorten {nm['duration']}")
        raise ParameterError(
            nm["duration"], duration_s,
            f"the run would need {plan.describe()}, over the budget of {_gib(budget)} "
            f"({source}); {hint}",
        )
    return plan


def decimation(control_rate_hz: float, log_rate_hz: float, name: str = "log_rate_hz") -> int:
    """control rate / log rate, which must be a whole number >= 1."""
    if not (0.0 < log_rate_hz <= control_rate_hz * (1 + 1e-12)):
        raise ParameterError(name, log_rate_hz,
                             f"must be in (0, {control_rate_hz:g}] Hz (at most the control rate)")
    n = round(control_rate_hz / log_rate_hz)
    if n < 1 or abs(n * log_rate_hz - control_rate_hz) > 1e-9 * control_rate_hz:
        raise ParameterError(name, log_rate_hz, "must divide the control rate "
                             f"{control_rate_hz:g} Hz into a whole number of ticks "
                             f"({control_rate_hz / log_rate_hz:.4g} here); e.g. "
                             + " or ".join(f"{v:g} Hz" for v in
                                           _dividing_rates(control_rate_hz, log_rate_hz)))
    return int(n)


def _dividing_rates(rate: float, near: float) -> list[float]:
    """Log rates close to `near` that divide `rate`: round ones (rate / n an integer number
    of Hz) if there are, else rate / n for the two nearest n."""
    n0 = rate / near
    lo, hi = max(1, math.floor(n0)), math.ceil(n0)
    out = []
    for ns in (range(hi, 2 * hi + 1), range(lo, max(1, lo // 2) - 1, -1)):  # below, above
        for n in ns:
            if abs(rate / n - round(rate / n)) < 1e-9 * rate:
                out.append(rate / n)
                break
        else:  # no round rate within a factor of 2: the nearest ones
            out.append(rate / ns[0])
    return sorted(set(out))


def friction_ratio(lam: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """|lambda_t| / lambda_n per row of (lambda_t, lambda_n) in the logged frame: the friction
    coefficient a no-slip foot needs on one face (the log's `friction_ratio` column, which
    the compiled loop writes, also measures a wedged vertex against its two faces' cones;
    this rebuilds that column for result files written before it existed).

    0 in flight (no contact force, no friction needed), so that max/mean/percentiles work
    without NaN handling; inf in stance where lambda_n <= 0 with a tangential force."""
    lt, ln = np.abs(lam[:, 0]), lam[:, 1]
    stance = phase == core.STANCE
    out = np.zeros(lam.shape[0])
    pos = stance & (ln > 0)
    out[pos] = lt[pos] / ln[pos]
    out[stance & (ln <= 0) & (lt > 0)] = np.inf
    return out


class TickLog:
    """Rows of every `decim`-th tick of an `n_ticks` run, and reductions over every tick."""

    def __init__(self, n_ticks: int, decim: int, tau_limits: np.ndarray,
                 p: np.ndarray) -> None:
        self.n_ticks = n_ticks
        self.p = np.asarray(p, dtype=np.float64)
        self.decim = decim
        self.rows = np.zeros((-(-n_ticks // decim), core.NCOL))
        self.n_rows = 0
        self.lim = np.asarray(tau_limits, float) * (1 + 1e-12)
        self.tau_abs_max = np.zeros(2)
        self.violations = np.zeros(2, dtype=np.int64)
        self.friction_max = 0.0
        self.ticks_seen = 0
        self._buf = None if decim == 1 else np.zeros((1, core.NCOL))

    def target(self, k0: int, k1: int) -> tuple[np.ndarray, int]:
        """(log, log_k0) to pass to `core.run_chunk` for ticks k0 <= k < k1: tick k's row
        goes to log[k - log_k0]."""
        if self.decim == 1:
            return self.rows, 0
        if self._buf.shape[0] < k1 - k0:
            self._buf = np.zeros((k1 - k0, core.NCOL))
        return self._buf, k0

    def collect(self, k0: int, k1: int) -> None:
        """Fold ticks k0 <= k < k1 (just written) into the reductions; keep the stored ones,
        their energy columns filled (`core.log_energies`: only for the rows kept)."""
        if k1 <= k0:
            return
        if self.decim == 1:
            chunk = self.rows[k0:k1]
            core.log_energies(chunk, self.p)
        else:
            chunk = self._buf[: k1 - k0]
            first = -(-k0 // self.decim) * self.decim  # first stored tick >= k0
            keep = chunk[first - k0 :: self.decim]
            stored = self.rows[self.n_rows : self.n_rows + keep.shape[0]]
            stored[:] = keep
            core.log_energies(stored, self.p)
        self.n_rows = -(-k1 // self.decim)
        tau = np.abs(chunk[:, core.C_TAU : core.C_TAU + 2])
        np.maximum(self.tau_abs_max, tau.max(axis=0), out=self.tau_abs_max)
        self.violations += (tau > self.lim).sum(axis=0)
        fr = chunk[:, core.C_FRIC]
        fr = fr[np.isfinite(fr)]
        if fr.size:
            self.friction_max = max(self.friction_max, float(fr.max()))
        self.ticks_seen += k1 - k0

    def finish(self) -> np.ndarray:
        """The stored rows (trimmed in place when the run ended early: no copy)."""
        self._buf = None
        if self.n_rows < self.rows.shape[0]:
            self.rows.resize((self.n_rows, core.NCOL), refcheck=False)
        return self.rows

    def reductions(self) -> dict:
        """Every-tick reductions (normalized), stored in the result's meta."""
        return {
            "ticks": int(self.ticks_seen),
            "tau_abs_max": [float(v) for v in self.tau_abs_max],
            "limit_violations": [int(v) for v in self.violations],
            "friction_ratio_max": float(self.friction_max),
        }

