"""Exceptions raised on bad input. A fall is never an exception: it is a result."""

from __future__ import annotations

import numbers


class MonopodError(Exception):
    """Base class of every error this package raises on purpose."""


class ParameterError(MonopodError, ValueError):
    """An input value is outside its allowed range; the message names the field."""

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {value!r} is invalid: {allowed}")


def check_finite(field: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(field, value, "must be a finite number") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise ParameterError(field, value, "must be a finite number")
    return v


def check_int(field: str, value: object, lo: int, hi: int) -> int:
    """Return int(value) for an integer (not a bool) in [lo, hi], or raise ParameterError
    naming the field and its range."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
            or not lo <= value <= hi:
        raise ParameterError(field, value, f"must be an integer in [{lo}, {hi}]")
    return int(value)


def check_range(
    field: str,
    value: float,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
) -> float:
    """Return float(value) or raise ParameterError naming the field and its range."""
    v = check_finite(field, value)
    bad = (lo is not None and (v <= lo if lo_open else v < lo)) or (
        hi is not None and (v >= hi if hi_open else v > hi)
    )
    if bad:
        u = f" {unit}" if unit else ""
        if lo is not None and hi is not None:
            rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}{u}"
            allowed = f"must be in {rng}"
        elif lo is not None:
            allowed = f"must be {'>' if lo_open else '>='} {lo:g}{u}"
        else:
            allowed = f"must be {'<' if hi_open else '<='} {hi:g}{u}"
        raise ParameterError(field, value, allowed)
    return v
