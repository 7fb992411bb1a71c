"""The threshold search (`experiments.bisection`) on synthetic survival functions whose
thresholds are known exactly: the value found, its bracket and tolerance, the rule over
seeds, both directions, integers, bad brackets and non-monotone survival."""

from __future__ import annotations

import math

import pytest

from monopod.errors import ParameterError
from monopod.experiments.bisection import (
    Bisection,
    BracketError,
    MonotonicityError,
    Rule,
    bisect,
)

# seed i survives up to T_i: with 10 seeds and "at least 90 %" (9 of 10), a value passes
# while x <= the second smallest T_i
T_SEEDS = [2.47, 2.37, 3.1, 2.9, 4.0, 2.6, 3.3, 5.0, 2.8, 3.7]
KNOWN = sorted(T_SEEDS)[1]  # 2.47


def survival(x: float) -> list[bool]:
    return [x <= t for t in T_SEEDS]


def test_finds_the_known_threshold_of_a_seed_rule():
    calls = []

    def f(x):
        calls.append(x)
        return survival(x)

    r = bisect(f, 0.0, 8.0, 0.01, Rule(0.9, 10))
    assert r.censored is None and not r.violations
    assert r.passing == r.value
    assert KNOWN - 0.01 <= r.value <= KNOWN < r.failing <= r.value + 0.01
    assert Rule(0.9, 10).passes(survival(r.value))
    assert not Rule(0.9, 10).passes(survival(r.failing))
    # bisection: the two ends, then ceil(log2(8 / 0.01)) midpoints, each value once
    assert len(calls) == 2 + math.ceil(math.log2(8.0 / 0.01))
    assert len(set(calls)) == len(calls)
    assert "9 of 10" in r.rule


def test_rule_counts_seeds():
    rule = Rule(0.9, 10)
    assert rule.required(10) == 9 and rule.required(20) == 18 and rule.required(1) == 1
    assert rule.passes([True] * 9 + [False]) and not rule.passes([True] * 8 + [False] * 2)
    with pytest.raises(ParameterError, match="at least 10 seeds"):
        rule.passes([True] * 5)
    with pytest.raises(ParameterError, match="min_fraction"):
        Rule(0.0)


def test_other_direction_and_a_lower_fraction():
    # downhill: survives for x >= -35.4 deg; safe 0, unsafe -60
    r = bisect(lambda x: x >= -35.4, 0.0, -60.0, 0.5)
    assert -35.4 <= r.value <= -35.4 + 0.5 and r.failing < -35.4
    assert abs(r.failing - r.value) <= 0.5
    # half of the seeds: the median threshold (5th of 10 sorted: the larger middle one)
    r = bisect(survival, 0.0, 8.0, 0.001, Rule(0.5, 10))
    assert sorted(T_SEEDS)[5] - 0.001 <= r.value <= sorted(T_SEEDS)[5]


def test_integer_search_is_exact():
    r = bisect(lambda d: d <= 7, 0, 60, 1, integer=True)
    assert (r.value, r.failing) == (7.0, 8.0)
    r = bisect(lambda d: d >= 3, 40, 0, 1, integer=True)  # survival grows with d
    assert (r.value, r.failing) == (3.0, 2.0)
    with pytest.raises(ParameterError, match="integers"):
        Bisection(0, 10.5, 1, integer=True)


def test_bad_brackets():
    with pytest.raises(BracketError, match="safe end 0 fails"):
        bisect(lambda x: False, 0.0, 8.0, 0.1)
    with pytest.raises(BracketError, match="unsafe end 8 passes"):
        bisect(lambda x: True, 0.0, 8.0, 0.1)
    with pytest.raises(BracketError, match="both 1"):
        Bisection(1.0, 1.0, 0.1)
    with pytest.raises(ParameterError, match="tolerance"):
        Bisection(0.0, 1.0, 0.0)
    # open ends: the result says so instead
    r = bisect(lambda x: False, 0.0, 8.0, 0.1, open_ends=True)
    assert r.censored == "safe end fails" and r.value is None and r.failing == 0.0
    r = bisect(lambda x: True, 0.0, 8.0, 0.1, open_ends=True)
    assert r.censored == "unsafe end survives" and r.value == 8.0 and r.failing is None
    # safe end first: a failing safe end costs one evaluation
    calls = []
    r = bisect(lambda x: calls.append(x) or False, 0.0, 8.0, 0.1, open_ends=True,
               safe_first=True)
    assert calls == [0.0] and r.censored == "safe end fails"


def test_non_monotone_survival():
    # seed 1 falls at 2.0 (the first midpoint) but survives at 3.0, farther from the safe end
    def f(x):
        return [x < 3.0, not (1.9 < x < 2.1) and x < 3.5]

    with pytest.raises(MonotonicityError, match=r"\[1\] survive at 3 but fall at 2"):
        bisect(f, 0.0, 4.0, 0.1, Rule(0.5, 2))
    r = bisect(f, 0.0, 4.0, 0.1, Rule(0.5, 2), strict=False)
    assert len(r.violations) >= 1 and 3.4 <= r.value < 3.5
    # the rule itself contradicts monotonicity: the safe end fails while the unsafe passes
    with pytest.raises(MonotonicityError, match="survive at 4 but fall at 0"):
        bisect(lambda x: x > 2.0, 0.0, 4.0, 0.1)
    r = bisect(lambda x: x > 2.0, 0.0, 4.0, 0.1, strict=False, open_ends=True)
    assert r.censored == "safe end fails" and any("unsafe end 4 passes" in v
                                                  for v in r.violations)


def test_state_machine_serves_a_driver():
    b = Bisection(0.0, 8.0, 0.5, Rule(0.9, 10), name="sigma")
    first = b.pending()
    assert first == [0.0, 8.0] and b.pending() == []  # asked once only
    b.tell(8.0, survival(8.0))
    assert b.pending() == [] and not b.done  # waiting for the safe end
    b.tell(0.0, survival(0.0))
    n = 0
    while not b.done:
        (x,) = b.pending()
        b.tell(x, survival(x))
        n += 1
    assert n == math.ceil(math.log2(8.0 / 0.5))
    r = b.result()
    assert KNOWN - 0.5 <= r.value <= KNOWN < r.failing
    d = r.to_dict()
    assert d["value"] == r.value and len(d["evaluations"]) == n + 2
    with pytest.raises(ParameterError, match="not asked"):
        Bisection(0.0, 1.0, 0.1).tell(0.3, True)
