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
        "(see docs/model.md for the fields)")


def params_from_args(a: argparse.Namespace) -> RobotParams:
    p = RobotParams.named(a.params)
    if a.set:
        p = p.replace(**dict(a.set))
    return p


# -- terrain --------------------------------------------------------------------------------
TERRAINS = ("flat", "slope", "rough", "rough-slope")
SPACING_CM_DEFAULT = 2.9
SEED_DEFAULT = 0


def add_terrain_args(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--terrain", default="flat", choices=TERRAINS,
                    help="flat (default); slope (needs --slope-deg); rough (needs --sigma-cm); "
                    "rough-slope (needs both)")
    sp.add_argument("--slope-deg", type=range_type("--slope-deg", -60, 60, "deg"), default=None,
                    metavar="DEG", help="slope angle, positive uphill in +x [deg] "
                    "(the paper: -45 to 20)")
    sp.add_argument("--sigma-cm", type=range_type("--sigma-cm", 0, 14.5, "cm"), default=None,
                    metavar="CM", help="rough ground: height standard deviation [cm] "
                    "(the paper's Fig. 1: 4.06)")
    sp.add_argument("--spacing-cm", type=range_type("--spacing-cm", 0.1, 290, "cm", True),
                    default=None, metavar="CM",
                    help=f"rough ground: sample spacing [cm] (default {SPACING_CM_DEFAULT:g} "
                    "= 0.1 l0)")
    sp.add_argument("--seed", type=int_type("--seed", 0, 2**63 - 1), default=None,
                    help=f"rough ground: random seed (default {SEED_DEFAULT})")


def check_terrain_args(a: argparse.Namespace) -> None:
    """What each terrain needs, and nothing it would ignore."""
    sloped = a.terrain in ("slope", "rough-slope")
    rough = a.terrain in ("rough", "rough-slope")
    if sloped:
        require(a, "slope_deg", "--slope-deg", f"with --terrain {a.terrain}")
    else:
        reject_unused(a, [("slope_deg", "--slope-deg")], f"on --terrain {a.terrain}")
    if rough:
        require(a, "sigma_cm", "--sigma-cm", f"with --terrain {a.terrain} (the paper: 4.06)")
    else:
        reject_unused(a, [("sigma_cm", "--sigma-cm"), ("spacing_cm", "--spacing-cm"),
                          ("seed", "--seed")], f"on --terrain {a.terrain}")


def terrain_from_args(a: argparse.Namespace, p: RobotParams) -> terrain_mod.Terrain:
    check_terrain_args(a)
    cm = p.units.factor("length_cm")
    if a.terrain == "flat":
        return terrain_mod.Flat()
    if a.terrain == "slope":
        return terrain_mod.Slope(a.slope_deg)
    spacing = SPACING_CM_DEFAULT if a.spacing_cm is None else a.spacing_cm
    seed = SEED_DEFAULT if a.seed is None else a.seed
    rough = terrain_mod.Rough(sigma=a.sigma_cm / cm, spacing=spacing / cm, seed=seed)
    if a.terrain == "rough":
        return rough
    return terrain_mod.Slope(a.slope_deg) + rough


def stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


# names kept from the single-module cli (other modules import them)
_range_type = range_type
_int_type = int_type
_assignment = assignment
