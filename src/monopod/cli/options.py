"""The run options that several subcommands (and the sweep space) share, declared once.

Each option is named here once with its SI unit, range, default, help and what it applies to;
`simulate`, `scenario` and `sweep` add it to their parser with `add`, and the sweep space
(`experiments.space`) takes its `duration_s`, `control_rate_hz` and `friction_mu` fields from
the same declaration, so a range, a default or a help text cannot differ between them. The
terrain's options are declared the same way in `monopod.terrain_spec`.

| option | unit | range | default | applies to |
|---|---|---|---|---|
| duration | s | (0, 1e5] | simulate 10, scenario 150 | every run |
| control_rate | Hz | [100, 1e5] | 1000 | every run |
| log_rate | Hz | (0, 1e5], dividing the control rate | every control tick | every run |
| max_memory | MiB | [1, 1e7] | recorder's default | every run |
| friction | - | (0, 100] or inf | 1 | every run |

`add` records the options the user typed, so that a command can tell one from its default
(`typed`) and refuse one that would have no effect. The help always ends with the default.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Any

from ..simulator.recorder import DEFAULT_MAX_MEMORY_MB


@dataclass(frozen=True)
class RunOption:
    """One shared option: `dest` (argparse's; the flag is `--dest` with dashes), SI unit,
    range [lo, hi] ((lo, hi] if lo_open; "or inf" if allow_inf), default, help."""

    dest: str
    unit: str
    help: str
    default: Any
    lo: float
    hi: float
    lo_open: bool = False
    allow_inf: bool = False
    default_text: str | None = None  # the help's wording of the default, where not a number

    @property
    def flag(self) -> str:
        return "--" + self.dest.replace("_", "-")

    def range_text(self, unit: bool = True) -> str:
        u = f" {self.unit}" if self.unit and unit else ""
        b = "(" if self.lo_open else "["
        return f"{b}{self.lo:g}, {self.hi:g}]{u}" + (" or inf" if self.allow_inf else "")

    def convert(self, text: str) -> float:
        """argparse type: the number, or ArgumentTypeError naming the range."""
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be a number in {self.range_text()}, got {text!r}") from None
        if self.allow_inf and v == math.inf:
            return v
        if not math.isfinite(v) or not (self.lo < v if self.lo_open else self.lo <= v) or (
                v > self.hi):
            raise argparse.ArgumentTypeError(f"{text} is outside {self.range_text()}")
        return v


OPTIONS: dict[str, RunOption] = {o.dest: o for o in (
    RunOption("duration", "s", "simulated time", 150.0, 0.0, 1e5, lo_open=True),
    RunOption("control_rate", "Hz", "controller rate", 1000.0, 100.0, 1e5),
    RunOption("log_rate", "Hz", "rate of the stored channels, dividing the control rate; "
              "events, strides and summary are complete at any rate", None, 0.0, 1e5,
              lo_open=True, default_text="every control tick"),
    RunOption("max_memory", "MiB", "refuse a run whose log and events would need more memory",
              DEFAULT_MAX_MEMORY_MB, 1.0, 1e7),
    RunOption("friction", "", "Coulomb friction coefficient mu of the foot; the foot sticks, "
              "slides or flies as the contact admits; inf pins it", 1.0, 0.0, 100.0,
              lo_open=True, allow_inf=True),
)}

# the CLI's names of the memory plan's quantities (`simulator.recorder.plan_memory`'s names)
MEMORY_NAMES = {"duration": "--duration", "log_rate": "--log-rate", "max_memory": "--max-memory"}


class Typed(argparse.Action):
    """argparse's store, remembering that the user typed the option (`typed`)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        namespace._typed = set(getattr(namespace, "_typed", ())) | {self.dest}


def add(sp: argparse.ArgumentParser, dest: str, *, default: Any = None, help: str | None = None,
        metavar: str | None = None) -> None:
    """Add the declared option `dest` to `sp` (`default`: this subcommand's, where it differs;
    `help`: a subcommand's wording of what it does; unit, range and default appended)."""
    o = OPTIONS[dest]
    d = o.default if default is None else default
    shown = o.default_text or f"{d:g}"
    unit = f" [{o.unit}]" if o.unit else ""
    text = f"{help or o.help}{unit}, in {o.range_text(unit=False)} (default {shown})"
    sp.add_argument(o.flag, type=o.convert, default=d, action=Typed,
                    metavar=metavar or (o.unit.upper() if o.unit else "X"), help=text)
    track(sp, dest)


def track(sp: argparse.ArgumentParser, dest: str) -> None:
    """Mark `dest` (an option of `sp` with action `Typed`) as one `typed` asks the action
    about, whatever its default."""
    sp.set_defaults(_tracked=(sp.get_default("_tracked") or frozenset()) | {dest})


def typed(a: argparse.Namespace, dest: str) -> bool:
    """Did the user type option `dest`? (one added with action `Typed`; any other: its value
    is neither None nor False, the defaults of a valued option and of a flag)"""
    if dest in getattr(a, "_tracked", ()):
        return dest in getattr(a, "_typed", ())
    return getattr(a, dest, None) not in (None, False)
