"""Argument helpers shared by the subcommands: typed ranges, robot parameters, terrain.

Everything a person types here is SI (cm, cm/s, deg, s, Hz); the helpers convert to the
library's normalized units. A bad value is one message naming the option and its allowed
range (argparse exit code 2); options that contradict each other or that the chosen terrain
or controller needs are checked by `reject_unused` / `require` before any work starts.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterable

from .. import terrain as terrain_mod
from .. import terrain_spec as _spec
from ..errors import MonopodError
from ..params import RobotParams


class UsageError(MonopodError):
    """Options that contradict each other, or one a choice needs and that is missing."""


class Parser(argparse.ArgumentParser):
    """argparse with the error first: one line naming the option, then where help is.

    argparse prints the whole usage block above its message, which buries the one line that
    matters; subparsers inherit this class (argparse uses type(parent) for them).
    """

    def error(self, message: str):  # noqa: D102 - argparse's hook
        self.exit(2, f"{self.prog}: error: {message}\n(see `{self.prog} --help`)\n")


# -- typed values ---------------------------------------------------------------------------
def range_type(name: str, lo: float, hi: float, unit: str = "", lo_open: bool = False
               ) -> Callable[[str], float]:
    """argparse type: a float in [lo, hi] (or (lo, hi]); the message names `name`'s range.
    `hi = inf` admits "inf" (e.g. --friction inf, the pinned foot); NaN never passes."""
    u = f" {unit}" if unit else ""
    rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]{u}"

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number in {rng}, got {text!r}"
                                             ) from None
        if math.isnan(v) or not (lo < v if lo_open else lo <= v) or not v <= hi:
            raise argparse.ArgumentTypeError(f"{text} is outside {rng}")
        return v

    conv.__name__ = name  # argparse names the type in some messages
    return conv


def int_type(name: str, lo: int, hi: int) -> Callable[[str], int]:
    """argparse type: an integer in [lo, hi]."""

    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be an integer in [{lo}, {hi}], got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{v} is outside [{lo}, {hi}]")
        return v

    conv.__name__ = name
    return conv


def assignment(text: str) -> tuple[str, float]:
    """argparse type of --set FIELD=VALUE."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expects FIELD=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    try:
        return k.strip(), float(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{k}: value must be a number, got {v!r}") from None


# -- cross-option checks --------------------------------------------------------------------
def given(a: argparse.Namespace, dest: str) -> bool:
    """Did the user type the option? (its default is None)."""
    return getattr(a, dest, None) is not None


def reject_unused(a: argparse.Namespace, options: Iterable[tuple[str, str]], why: str) -> None:
    """UsageError if any (dest, --flag) in `options` was given although `why` makes it moot."""
    used = [flag for dest, flag in options if given(a, dest)]
    if used:
        raise UsageError(f"{', '.join(used)} {'has' if len(used) == 1 else 'have'} no effect "
                         f"{why}; leave {'it' if len(used) == 1 else 'them'} out")


def require(a: argparse.Namespace, dest: str, flag: str, why: str) -> None:
    if not given(a, dest):
        raise UsageError(f"{flag} is required {why}")


# -- robot parameters -----------------------------------------------------------------------
def check_window(start: float, end: float | None, t_end: float) -> None:
    """--start/--end [s] of a window into a run that ends at t_end [s]."""
    if start >= t_end:
        raise UsageError(f"--start = {start:g} s is at or after the end of the run "
                         f"({t_end:.3f} s)")
    if end is not None and end <= start:
        raise UsageError(f"--end = {end:g} s must be after --start ({start:g} s)")


def add_params_args(sp: argparse.ArgumentParser) -> None:
    sp.add_argument(
        "--params", default="reference", choices=["reference", "remy2011"],
        help="named parameter set (default: reference, the paper's robot)")
    sp.add_argument(
        "--set", action="append", type=assignment, metavar="FIELD=VALUE",
        help="override a RobotParams field in normalized units, e.g. --set k_l=18 "
        "(see docs/model.md for the fields; default: none, the named set as it is)")


def params_from_args(a: argparse.Namespace) -> RobotParams:
    p = RobotParams.named(a.params)
    if a.set:
        from ..errors import ParameterError

        try:
            p = p.replace(**dict(a.set))
        except ParameterError as exc:  # named as typed: --set FIELD
            raise ParameterError(f"--set {exc.field}", exc.value, exc.allowed) from None
    return p


# -- terrain --------------------------------------------------------------------------------
# declared once in monopod.terrain_spec (kinds, options, units, ranges, defaults, which kinds
# each applies to); every subcommand that takes a terrain adds these options from there
TERRAINS = _spec.KINDS
SPACING_CM_DEFAULT = _spec.OPTIONS["spacing_cm"].default
SEED_DEFAULT = _spec.OPTIONS["seed"].default


def _option_help(o: _spec.Option) -> str:
    where = {_spec.SLOPED: "sloped ground", _spec.ROUGH: "rough ground"}.get(o.kinds, "")
    need = "required" if o.default is None else f"default {o.default:g}" if not isinstance(
        o.default, str) else f"default {o.default}"
    if o.needs is not None:
        need += f"; only with --{o.needs[0].replace('_', '-')} {o.needs[1]}"
    elif where:
        need += f"; only on {where}"
    unit = f" [{o.unit}]" if o.unit != "-" else ""
    text = o.help.split(": ", 1)[-1] if o.help.startswith(("rough ground: ", "steps join: ")) \
        else o.help
    head, paren, tail = text.partition(" (")
    return f"{head}{unit}{paren}{tail} ({need})"


def add_terrain_args(sp: argparse.ArgumentParser) -> None:
    """--terrain and its options, as `monopod.terrain_spec` declares them."""
    sp.add_argument("--terrain", default="flat", choices=TERRAINS,
                    help="flat (default); slope (needs --slope-deg); rough (needs --sigma-cm); "
                    "rough-slope (needs both)")
    for o in _spec.OPTIONS.values():
        kw: dict = {"default": None, "help": _option_help(o)}
        if o.type == "choice":
            kw["choices"] = list(o.choices)
        elif o.type == "int":
            kw["type"] = int_type(o.flag, int(o.lo), int(o.hi))
        else:
            kw["type"] = range_type(o.flag, o.lo, o.hi, o.unit, o.lo_open)
            kw["metavar"] = o.unit.upper()
        sp.add_argument(o.flag, **kw)


def _flag(name: str) -> str:
    return "--terrain" if name == "kind" else _spec.OPTIONS[name].flag


def terrain_spec_from_args(a: argparse.Namespace) -> _spec.TerrainSpec:
    """The terrain the options name: what each kind needs, and nothing it would ignore (one
    line naming the option, as UsageError)."""
    try:
        return _spec.TerrainSpec(a.terrain, **{n: getattr(a, n, None) for n in _spec.OPTIONS},
                                 _label=_flag, _kind_text=lambda k: f"--terrain {k}")
    except _spec.TerrainOptionError as e:
        raise UsageError(str(e)) from None


def check_terrain_args(a: argparse.Namespace) -> None:
    """What each terrain needs, and nothing it would ignore."""
    terrain_spec_from_args(a)


def terrain_from_args(a: argparse.Namespace, p: RobotParams) -> terrain_mod.Terrain:
    return terrain_spec_from_args(a).build(p)


def remove_stale(out, names: Iterable[str], written: Iterable[str]) -> list[str]:
    """Remove from folder `out` the outputs among `names` that this run did not write (a
    plot of an earlier run beside a --no-plot result, ...), so that every file there is of
    the same run; returns the names removed."""
    from pathlib import Path

    keep = {Path(w).name for w in written}
    gone = []
    for name in names:
        p = Path(out) / name
        if name not in keep and p.is_file():
            p.unlink()
            gone.append(name)
    return gone


def stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


# names kept from the single-module cli (other modules import them)
_range_type = range_type
_int_type = int_type
_assignment = assignment
