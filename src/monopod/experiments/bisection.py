"""Threshold search of a survival rule over seeds, by bisection.

A *survival function* maps a parameter value x (terrain roughness, a slope, a delay, ...)
to the outcomes of one run per seed (True: the run survived, e.g. 150 s without a fall).
A `Rule` says when a value passes: at least `min_fraction` of at least `min_seeds` seeds
survive. `Bisection` looks for how far from a *safe* value (one that passes: flat ground,
no delay) towards an *unsafe* one (one that fails) the rule keeps passing, assuming survival
is monotone along the way, and stops when the last passing and the first failing value are
at most `tol` apart. The threshold is the last passing value (conservative: a value that was
seen to pass), with the bracket [passing, failing] beside it.

Safe and unsafe may be given in either order on the number line, so one class finds the
largest sigma survived (safe 0, unsafe 8 cm) as well as the steepest downhill slope (safe 0,
unsafe -60 deg) or the smallest actuator limit (safe 1, unsafe 0).

Bad brackets: the safe end failing or the unsafe end passing is a `BracketError`, unless
`open_ends=True`, where the result says so instead (`censored`: "safe end fails": no value
survives; "unsafe end survives": the whole range survives). Monotonicity is checked on
every pair of evaluated values seed by seed: a seed that survives farther from the safe end
than where it fell is a violation, raised as `MonotonicityError` when `strict`, otherwise
recorded in the result.

`Bisection` is a state machine (`pending` values to evaluate, `tell` their outcomes), so a
driver can run many searches at once on a cluster; `bisect` runs one search with a plain
function.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..errors import MonopodError, ParameterError, check_range


class BracketError(MonopodError):
    """The safe end of a search fails its rule, or the unsafe end passes."""


class MonotonicityError(MonopodError):
    """A seed survives at a value beyond one where it fell."""


@dataclass(frozen=True)
class Rule:
    """A value passes when at least `min_fraction` of its seeds survive; a search must use
    at least `min_seeds` seeds per value."""

    min_fraction: float = 0.9
    min_seeds: int = 1
    survive: str = "the run survives"

    def __post_init__(self) -> None:
        check_range("min_fraction", self.min_fraction, 0.0, 1.0, lo_open=True)
        if int(self.min_seeds) != self.min_seeds or self.min_seeds < 1:
            raise ParameterError("min_seeds", self.min_seeds, "must be an integer >= 1")

    def passes(self, outcomes: Sequence[bool]) -> bool:
        n = len(outcomes)
        if n < self.min_seeds:
            raise ParameterError("outcomes", n, f"the rule needs at least {self.min_seeds} "
                                 "seeds per value")
        return sum(bool(o) for o in outcomes) >= self.required(n)

    def required(self, n: int) -> int:
        """How many of n seeds must survive (ceil of the fraction, robust to round-off)."""
        return max(1, math.ceil(self.min_fraction * n - 1e-9))

    def text(self, n_seeds: int | None = None) -> str:
        n = n_seeds if n_seeds is not None else self.min_seeds
        if n == 1:
            return f"passes when its one run survives (deterministic): {self.survive}"
        return (f"passes when at least {100 * self.min_fraction:g} % of {n} seeds "
                f"({self.required(n)} of {n}) survive: {self.survive}")


@dataclass(frozen=True)
class Evaluation:
    x: float
    outcomes: tuple[bool, ...]
    passed: bool

    @property
    def fraction(self) -> float:
        return sum(self.outcomes) / len(self.outcomes)


@dataclass
class Threshold:
    """The result of a search. `value`: the last passing value (None if none passes);
    `passing`, `failing`: the final bracket; `censored`: None, "safe end fails" or
    "unsafe end survives"; `violations`: monotonicity violations seen (non-strict)."""

    value: float | None
    passing: float | None
    failing: float | None
    safe: float
    unsafe: float
    tol: float
    rule: str
    censored: str | None
    evaluations: list[Evaluation] = field(default_factory=list)
    violations: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "value": self.value, "passing": self.passing, "failing": self.failing,
            "safe": self.safe, "unsafe": self.unsafe, "tol": self.tol, "rule": self.rule,
            "censored": self.censored, "violations": list(self.violations),
            "evaluations": [{"x": e.x, "passed": e.passed, "fraction": e.fraction,
                             "outcomes": list(e.outcomes)} for e in self.evaluations],
        }


class Bisection:
    """Search of the value farthest from `safe` towards `unsafe` at which `rule` passes.

    tol: the search stops when the bracket is at most this wide (> 0; with `integer`, the
    values are integers and tol >= 1). Ask `pending()` for the values to evaluate next
    (the two ends first, together, or the safe end alone first with `safe_first`; then
    one midpoint at a time), `tell(x, outcomes)` each
    one's per-seed survival, until `done`; then `result()`.
    """

    def __init__(self, safe: float, unsafe: float, tol: float, rule: Rule | None = None, *,
                 integer: bool = False, strict: bool = True, open_ends: bool = False,
                 safe_first: bool = False, name: str = "x") -> None:
        self.name = name
        self.rule = rule or Rule()
        self.safe = float(check_range(f"{name} (safe end)", safe))
        self.unsafe = float(check_range(f"{name} (unsafe end)", unsafe))
        if self.safe == self.unsafe:
            raise BracketError(f"{name}: the safe and the unsafe end are both {safe:g}")
        self.integer = integer
        if integer:
            if self.safe != round(self.safe) or self.unsafe != round(self.unsafe):
                raise ParameterError(name, (safe, unsafe), "integer search: the ends must be "
                                     "integers")
            tol = max(1.0, float(tol))
        self.tol = check_range(f"{name} tolerance", tol, 0.0, lo_open=True)
        self.strict = strict
        self.open_ends = open_ends
        self.sign = 1.0 if self.unsafe > self.safe else -1.0
        self.evaluations: list[Evaluation] = []
        self.violations: list[str] = []
        self._pass: float | None = None  # last passing value (towards unsafe)
        self._fail: float | None = None  # first failing value
        self.safe_first = safe_first
        self._queue: list[float] = [self.safe] if safe_first else [self.safe, self.unsafe]
        self._asked: set[float] = set()
        self._censored: str | None = None
        self._done = False

    # -- the search -------------------------------------------------------------------------
    def _distance(self, x: float) -> float:
        return (x - self.safe) * self.sign

    def pending(self) -> list[float]:
        """Values to evaluate now (not yet asked for); empty while waiting or when done."""
        out = [x for x in self._queue if x not in self._asked]
        self._asked.update(out)
        return out

    @property
    def done(self) -> bool:
        return self._done

    def _check_monotone(self, ev: Evaluation) -> None:
        for other in self.evaluations:
            if other.x == ev.x:
                continue
            near, far = (other, ev) if self._distance(other.x) < self._distance(ev.x) else (
                ev, other)
            if len(near.outcomes) != len(far.outcomes):
                continue
            bad = [i for i, (a, b) in enumerate(zip(near.outcomes, far.outcomes, strict=True))
                   if b and not a]
            if bad:
                msg = (f"{self.name}: seed(s) {bad} survive at {far.x:g} but fall at "
                       f"{near.x:g}, nearer the safe end {self.safe:g}")
                if self.strict:
                    raise MonotonicityError(msg + " (survival is not monotone)")
                self.violations.append(msg)

    def tell(self, x: float, outcomes: Sequence[bool] | bool) -> None:
        """The per-seed survival at x (one of the values `pending` gave)."""
        x = float(x)
        if self._done:
            return  # a late answer after a censored end: nothing left to decide
        if x not in self._queue:
            raise ParameterError(self.name, x, "was not asked for by this search")
        outs = (bool(outcomes),) if isinstance(outcomes, bool) else tuple(
            bool(o) for o in outcomes)
        ev = Evaluation(x, outs, self.rule.passes(outs))
        self._check_monotone(ev)
        self.evaluations.append(ev)
        self._queue.remove(x)
        self._asked.discard(x)
        if x != self.safe and x != self.unsafe:
            if ev.passed:
                self._pass = x
            else:
                self._fail = x
        if not self._queue:
            self._advance()

    def _ends(self) -> None:
        """Both ends are in: a bracket, or a censored result (or an error)."""
        ev = {e.x: e for e in self.evaluations}
        safe, unsafe = ev[self.safe], ev[self.unsafe]
        what = None
        if not safe.passed:
            what = "safe end fails"
            msg = (f"{self.name}: the safe end {self.safe:g} fails the rule "
                   f"({sum(safe.outcomes)} of {len(safe.outcomes)} survive)")
            if unsafe.passed:
                msg += f", while the unsafe end {self.unsafe:g} passes"
                if self.strict:
                    raise MonotonicityError(msg + " (survival is not monotone)")
                self.violations.append(msg)
        elif unsafe.passed:
            what = "unsafe end survives"
            msg = (f"{self.name}: the unsafe end {self.unsafe:g} passes the rule "
                   f"({sum(unsafe.outcomes)} of {len(unsafe.outcomes)} survive)")
        if what is None:
            self._pass, self._fail = self.safe, self.unsafe
            return
        if not self.open_ends:
            raise BracketError(msg + " (give another bracket, or open_ends=True)")
        self._censored = what
        self._done = True

    def _advance(self) -> None:
        told = {e.x for e in self.evaluations}
        if self.safe_first and self.unsafe not in told:
            safe_ok = next(e.passed for e in self.evaluations if e.x == self.safe)
            if safe_ok:
                self._queue.append(self.unsafe)
                return
            if not self.open_ends:
                raise BracketError(f"{self.name}: the safe end {self.safe:g} fails the rule "
                                   "(give another bracket, or open_ends=True)")
            self._censored = "safe end fails"
            self._done = True
            return
        if self._pass is None and self._fail is None:
            self._ends()
            if self._done:
                return
        width = abs(self._fail - self._pass)
        if width <= self.tol + 1e-12 * max(1.0, abs(self._pass)):
            self._done = True
            return
        mid = 0.5 * (self._pass + self._fail)
        if self.integer:
            mid = float(math.floor(mid) if self.sign > 0 else math.ceil(mid))
            if mid in (self._pass, self._fail):
                self._done = True
                return
        self._queue.append(mid)

    def result(self) -> Threshold:
        if not self._done:
            raise MonopodError(f"{self.name}: the search is not finished")
        if self._censored == "safe end fails":
            value = passing = None
            failing = self.safe
        elif self._censored == "unsafe end survives":
            value = passing = self.unsafe
            failing = None
        else:
            value = passing = self._pass
            failing = self._fail
        n = max((len(e.outcomes) for e in self.evaluations), default=self.rule.min_seeds)
        return Threshold(value, passing, failing, self.safe, self.unsafe, self.tol,
                         self.rule.text(n), self._censored, list(self.evaluations),
                         list(self.violations))


def bisect(survives: Callable[[float], Sequence[bool] | bool], safe: float, unsafe: float,
           tol: float, rule: Rule | None = None, *, integer: bool = False, strict: bool = True,
           open_ends: bool = False, safe_first: bool = False, name: str = "x",
           max_evaluations: int = 200) -> Threshold:
    """Run one `Bisection` with `survives(x)` -> per-seed survival (or one bool)."""
    b = Bisection(safe, unsafe, tol, rule, integer=integer, strict=strict,
                  open_ends=open_ends, safe_first=safe_first, name=name)
    n = 0
    while not b.done:
        xs = b.pending()
        if not xs:  # pragma: no cover - a synchronous search always has work or is done
            raise MonopodError(f"{name}: the search stalled")
        for x in xs:
            n += 1
            if n > max_evaluations:
                raise MonopodError(f"{name}: more than {max_evaluations} evaluations")
            b.tell(x, survives(x))
    return b.result()
