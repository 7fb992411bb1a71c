"""The terrain in SI, declared once: its kinds, its options and their one validation.

Every place a person names a terrain builds it from a `TerrainSpec`: the Python API
(`TerrainSpec(...).build()`), every subcommand that takes a terrain (`add_terrain_args`
declares `--terrain`, `--slope-deg`, `--sigma-cm`, `--spacing-cm`, `--seed`, `--join`,
`--riser-mm` from `OPTIONS`), the sweep space (`experiments.space` takes its terrain fields
from `OPTIONS`), the Gymnasium environment, and the result metadata (`TerrainSpec.of` reads a
terrain back into SI, `describe.terrain_si`).

| option | unit | range | default | applies to |
|---|---|---|---|---|
| slope_deg | deg | [-60, 60] | required | slope, rough-slope |
| sigma_cm | cm | [0, 14.5] | required | rough, rough-slope |
| spacing_cm | cm | (0.1, 290] | 2.9 | rough, rough-slope |
| seed | - | integers [0, 2^53 - 1] | 0 | rough, rough-slope |
| join | - | linear, steps | linear | rough, rough-slope |
| riser_mm | mm | [0.1, 10], at most half the spacing | 1 | join steps |

An option given where it does not apply (a sigma, seed, spacing or join on flat ground or a
plain slope, a slope angle on level rough ground, a riser width on a linear join) is refused
with one line naming it, never ignored; so is a kind without the value it needs. The kinds
and ranges are those of the paper: slopes of -45 to 20 deg were tested, rough ground of
sigma 4.06 cm (scenario 4) and 2.32 cm (scenario 5) sampled every 2.9 cm.

The steps join's riser width: 1 mm by default, 3.4 % of the 2.9 cm spacing, so that the
treads are 97 % level, and a riser of a few centimetres stands within a degree or two of the
vertical; yet it is a real face of finite slope (about 88.6 deg for a 4 cm step), so the
contact's normal and its event location stay well conditioned. The range 0.1 to 10 mm spans
from a riser steeper than 89.9 deg for any step over 6 cm to one a third of the spacing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from . import terrain as terrain_mod
from .errors import ParameterError

KINDS = ("flat", "slope", "rough", "rough-slope")
SLOPED = ("slope", "rough-slope")
ROUGH = ("rough", "rough-slope")
JOINS = terrain_mod.JOINS
SEED_MAX = 2**53 - 1  # exact in JSON numbers and float64 table columns


class TerrainOptionError(ParameterError):
    """An option that the terrain does not take, or a value the kind needs and lacks."""

    def __init__(self, field_name: str, value: object, message: str) -> None:
        super().__init__(field_name, value, message)
        self.args = (message,)


@dataclass(frozen=True)
class Option:
    """One terrain option: its name (the spec's field and the sweep parameter; the command
    line's flag is `flag`), type, SI unit, range, default (None: required where it applies)
    and the kinds it applies to (`needs`: also only with that other option's value)."""

    name: str
    type: str  # "float", "int", "choice"
    unit: str
    help: str
    kinds: tuple[str, ...]
    default: Any = None
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] = ()
    needs: tuple[str, Any] | None = None

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    def allowed(self) -> str:
        if self.type == "choice":
            return f"must be one of {list(self.choices)}"
        u = f" {self.unit}" if self.unit and self.unit != "-" else ""
        if self.type == "int":
            return f"must be an integer in [{int(self.lo)}, {int(self.hi)}]"
        b = "(" if self.lo_open else "["
        return f"must be a number in {b}{self.lo:g}, {self.hi:g}]{u}"

    def check(self, value: Any, label: str | None = None) -> Any:
        """The value converted to the option's type, or ParameterError naming `label`."""
        label = label or self.name
        if self.type == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise ParameterError(label, value, self.allowed())
            return value
        if isinstance(value, bool):
            raise ParameterError(label, value, self.allowed())
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ParameterError(label, value, self.allowed()) from None
        if self.type == "int":
            if not math.isfinite(v) or v != int(v) or not self.lo <= int(v) <= self.hi:
                raise ParameterError(label, value, self.allowed())
            return int(v)
        if not math.isfinite(v) or not (self.lo < v if self.lo_open else self.lo <= v) or (
                v > self.hi):
            raise ParameterError(label, value, self.allowed())
        return v

    def applies(self, kind: str, values: Mapping[str, Any]) -> bool:
        if kind not in self.kinds:
            return False
        if self.needs is not None:
            other, want = self.needs
            return (values.get(other) or OPTIONS[other].default) == want
        return True


OPTIONS: dict[str, Option] = {o.name: o for o in (
    Option("slope_deg", "float", "deg", "slope angle, positive uphill in +x (the paper: -45 to "
           "20)", SLOPED, lo=-60.0, hi=60.0),
    Option("sigma_cm", "float", "cm", "rough ground: standard deviation of the sample heights "
           "(the paper: 4.06 scenario 4, 2.32 scenario 5)", ROUGH, lo=0.0, hi=14.5),
    Option("spacing_cm", "float", "cm", "rough ground: distance between samples", ROUGH,
           default=2.9, lo=0.1, hi=290.0, lo_open=True),
    Option("seed", "int", "-", "rough ground: random seed of the sample heights", ROUGH,
           default=0, lo=0, hi=SEED_MAX),
    Option("join", "choice", "-", "rough ground: how samples are joined, linear (straight "
           "segments) or steps (level treads, near-vertical risers)", ROUGH, default="linear",
           choices=JOINS),
    Option("riser_mm", "float", "mm", "steps join: width of each riser", ROUGH, default=1.0,
           lo=0.1, hi=10.0, needs=("join", "steps")),
)}


def kind_of(slope_deg: float, sigma_cm: float) -> str:
    """The kind a sweep point or an environment names by its values (0: none)."""
    if sigma_cm:
        return "rough-slope" if slope_deg else "rough"
    return "slope" if slope_deg else "flat"


def _api_label(name: str) -> str:
    return name


def _api_kind(kind: str) -> str:
    return f"kind {kind!r}"


@dataclass(frozen=True)
class TerrainSpec:
    """A terrain in SI: kind and the options that apply to it (see the module's table).

    Validated on construction: a kind it does not know, a value out of range, an option the
    kind does not take or a value the kind needs and lacks is one ParameterError naming the
    field. Defaults are filled in for the options that apply; those that do not stay None.
    `build(params)` makes the simulator's terrain (normalized by the robot's l0)."""

    kind: str = "flat"
    slope_deg: float | None = None
    sigma_cm: float | None = None
    spacing_cm: float | None = None
    seed: int | None = None
    join: str | None = None
    riser_mm: float | None = None
    _label: Callable[[str], str] = field(default=_api_label, repr=False, compare=False)
    _kind_text: Callable[[str], str] = field(default=_api_kind, repr=False, compare=False)

    def __post_init__(self) -> None:
        label, where = self._label, self._kind_text
        if self.kind not in KINDS:
            raise ParameterError(label("kind"), self.kind, f"must be one of {list(KINDS)}")
        given = {n: getattr(self, n) for n in OPTIONS if getattr(self, n) is not None}
        for n, v in given.items():
            given[n] = OPTIONS[n].check(v, label(n))
        moot: dict[str, list[str]] = {}
        for n, o in OPTIONS.items():
            if o.applies(self.kind, given):
                if n not in given:
                    if o.default is None:
                        raise TerrainOptionError(label(n), None, f"{label(n)} is required "
                                                 f"with {where(self.kind)}")
                    given[n] = o.default
            elif n in given:
                moot.setdefault(_why_moot(o, label, self.kind, where), []).append(n)
        for why, names in moot.items():  # one line naming every option given in vain
            flags = [label(n) for n in names]
            one = len(flags) == 1
            raise TerrainOptionError(flags[0], given[names[0]], f"{', '.join(flags)} "
                                     f"{'has' if one else 'have'} no effect {why}; leave "
                                     f"{'it' if one else 'them'} out")
        if "riser_mm" in given and given["riser_mm"] > 5.0 * given["spacing_cm"]:
            raise ParameterError(label("riser_mm"), given["riser_mm"],
                                 f"must be at most half of {label('spacing_cm')} "
                                 f"({5.0 * given['spacing_cm']:g} mm here)")
        for n in OPTIONS:
            object.__setattr__(self, n, given.get(n))

    @classmethod
    def implied(cls, values: Mapping[str, Any]) -> TerrainSpec:
        """The spec a sweep point or an environment names: the kind from slope_deg and
        sigma_cm (0 or absent: none); the rough options only where the ground is rough,
        riser_mm only on steps (a sweep point holds every option, its defaults filled in)."""
        kind = kind_of(values.get("slope_deg") or 0.0, values.get("sigma_cm") or 0.0)
        kw = {n: values[n] for n in OPTIONS if values.get(n) is not None}
        kw = {n: v for n, v in kw.items() if OPTIONS[n].applies(kind, kw)}
        return cls(kind, **kw)

    @classmethod
    def of(cls, ter: terrain_mod.Terrain | dict, units) -> TerrainSpec:
        """The spec of a built terrain (or its `to_dict()`), in the robot's units."""
        d = ter.to_dict() if isinstance(ter, terrain_mod.Terrain) else dict(ter)
        parts = list(d.get("parts", [])) if d.get("type") == "composite" else [d]
        slopes = [p for p in parts if p.get("type") == "slope"]
        rough = [p for p in parts if p.get("type") == "rough"]
        if len(rough) > 1:
            raise ParameterError("terrain", "composite", "holds more than one rough profile: "
                                 "no single TerrainSpec describes it")
        cm = units.factor("length_cm")
        kw: dict[str, Any] = {}
        if slopes:
            kw["slope_deg"] = float(sum(float(p.get("deg", 0.0)) for p in slopes))
        if rough:
            r = rough[0]
            kw.update(sigma_cm=r["sigma"] * cm, spacing_cm=r["spacing"] * cm,
                      seed=int(r["seed"]), join=r.get("join", "linear"))
            if kw["join"] == "steps":
                kw["riser_mm"] = r["riser"] * cm * 10.0
        kind = ("rough-slope" if slopes else "rough") if rough else (
            "slope" if slopes else "flat")
        # what was built is described as it is: the SI ranges are the front door's (a
        # terrain built in l0 for another robot may lie outside them)
        spec = object.__new__(cls)
        for f in ("kind", *OPTIONS):
            object.__setattr__(spec, f, kind if f == "kind" else kw.get(f))
        object.__setattr__(spec, "_label", _api_label)
        object.__setattr__(spec, "_kind_text", _api_kind)
        return spec

    def build(self, params=None) -> terrain_mod.Terrain:
        """The simulator's terrain, normalized by the robot's leg length (default robot: the
        reference)."""
        from .params import RobotParams

        cm = (params or RobotParams.reference()).units.factor("length_cm")
        if self.kind == "flat":
            return terrain_mod.Flat()
        if self.kind == "slope":
            return terrain_mod.Slope(self.slope_deg)
        rough = terrain_mod.Rough(
            sigma=self.sigma_cm / cm, spacing=self.spacing_cm / cm, seed=self.seed,
            join=self.join, riser=None if self.join == "linear" else 0.1 * self.riser_mm / cm)
        return rough if self.kind == "rough" else terrain_mod.Slope(self.slope_deg) + rough

    def to_dict(self) -> dict[str, Any]:
        """kind and the options that apply (SI), for metadata."""
        return {"kind": self.kind, **{n: getattr(self, n) for n in OPTIONS
                                      if getattr(self, n) is not None}}

    def describe(self, short: bool = False) -> str:
        """One line for a person: 'flat ground', 'slope -5 deg', 'rough ground, sigma 1 cm
        every 2.9 cm, seed 4', '..., seed 4, steps of 1 mm risers'. short (a table cell):
        'flat', 'slope -5 deg', 'rough sigma 1 cm, seed 4', '..., steps 1 mm'."""
        bits = []
        if self.slope_deg is not None:
            bits.append(f"slope {_g(self.slope_deg)} deg")
        if self.sigma_cm is not None:
            if short:
                r = f"rough sigma {_g(self.sigma_cm)} cm, seed {self.seed}"
            else:
                r = (f"rough ground, sigma {_g(self.sigma_cm)} cm every "
                     f"{_g(self.spacing_cm)} cm, seed {self.seed}")
            if self.join == "steps":
                r += f", steps {_g(self.riser_mm)} mm" if short else (
                    f", steps with {_g(self.riser_mm)} mm risers")
            bits.append(r)
        return " + ".join(bits) if bits else ("flat" if short else "flat ground")


def _why_moot(o: Option, label: Callable[[str], str], kind: str,
              where: Callable[[str], str]) -> str:
    if kind in o.kinds and o.needs is not None:  # the kind takes it, the other value not
        other, want = o.needs
        return f"without {label(other)} {want}"
    return f"on {where(kind)}"


def _g(v: float) -> str:
    return f"{v:.3g}"


def make_terrain(kind: str = "flat", *, params=None, **options) -> terrain_mod.Terrain:
    """A terrain in SI terms: `TerrainSpec(kind, **options).build(params)` (slope_deg,
    sigma_cm, spacing_cm, seed, join, riser_mm; an option the kind does not take is
    refused)."""
    return TerrainSpec(kind, **options).build(params)
