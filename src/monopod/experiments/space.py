"""The parameters of one run, in SI, their ranges, and grids of them.

A run is a point: a dict of named parameters (the names are the columns of runs.parquet).
Every name a person may sweep is declared once here with its type, range, default and
meaning; `validate_point` checks a point (each field, then the combinations) and fills in
the defaults, so a sweep can check its whole grid before the first run starts. `run_id` is a
stable hash of a validated point: the same parameters give the same id in any process, on
any day, whatever the order they were given in.

Besides the fixed names, two families are open:

* ``cfg.FIELD``: a field of the paper's controller configuration (`control.paper.
  PaperConfig`, normalized units; e.g. ``cfg.stance_settle`` for the stance gains'
  settling, ``cfg.raibert_mu`` for the attack-angle coefficient); scenarios 2-5;
* ``robot.FIELD``: a field of the *simulated* robot's `RobotParams` (normalized, as
  ``monopod simulate --set``; the controller keeps the gait's robot as its model).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from ..cli.options import OPTIONS as RUN_OPTIONS
from ..errors import ParameterError
from ..terrain_spec import OPTIONS as TERRAIN_OPTIONS
from ..terrain_spec import Option, TerrainSpec

CFG_PREFIX = "cfg."
ROBOT_PREFIX = "robot."
TUNED_PREFIX = "tuned."  # a lever of the tuned controller (`control.tuned.TunedConfig`, SI)
CONTROLLER = "controller"  # "paper" (default, left out of the point), "tuned" or "learned"
CONTROLLERS = ("paper", "tuned", "learned")  # learned: the shipped policy (monopod.learning)


@dataclass(frozen=True)
class Field:
    name: str
    kind: str  # "int", "float", "choice", "float_or_none"
    default: Any
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    help: str = ""
    choices: tuple = ()
    lo_open: bool = False
    allow_inf: bool = False

    def allowed(self) -> str:
        if self.kind == "choice":
            names = [c for c in self.choices if c is not None]
            return f"must be one of {names}" + (" or off" if None in self.choices else "")
        b0 = "(" if self.lo_open else "["
        u = f" {self.unit}" if self.unit else ""
        lo, hi = (int(self.lo), int(self.hi)) if self.kind == "int" else (self.lo, self.hi)
        rng = f"{b0}{lo:g}, {hi:g}]{u}" if self.kind != "int" else f"{b0}{lo}, {hi}]{u}"
        what = {"int": "an integer", "float": "a number"}.get(self.kind, "a number")
        extra = " or inf" if self.allow_inf else ""
        extra += " or off" if self.kind == "float_or_none" else ""
        return f"must be {what} in {rng}{extra}"

    def check(self, value: Any) -> Any:
        """The value converted to this field's type, or ParameterError naming the field."""
        if self.kind == "choice":
            if None in self.choices and (value is None or (
                    isinstance(value, str) and value.strip().lower() in ("off", "none"))):
                return None
            v = str(value) if value is not None else None
            if v not in self.choices:
                raise ParameterError(self.name, value, self.allowed())
            return v
        if self.kind == "float_or_none" and (value is None or (
                isinstance(value, str) and value.strip().lower() in ("off", "none"))):
            return None
        if isinstance(value, bool):
            raise ParameterError(self.name, value, self.allowed())
        if self.kind == "int":
            try:
                f = float(value)
            except (TypeError, ValueError):
                raise ParameterError(self.name, value, self.allowed()) from None
            if not math.isfinite(f) or f != int(f):
                raise ParameterError(self.name, value, self.allowed())
            v = int(f)
            if not self.lo <= v <= self.hi:
                raise ParameterError(self.name, value, self.allowed())
            return v
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ParameterError(self.name, value, self.allowed()) from None
        if self.allow_inf and v == math.inf:
            return v
        if not math.isfinite(v) or not (self.lo < v if self.lo_open else self.lo <= v) or (
                v > self.hi):
            raise ParameterError(self.name, value, self.allowed())
        return v


def _terrain_field(o: Option) -> Field:
    """A sweep field from the terrain's declaration (monopod.terrain_spec): the same name,
    unit, range and meaning; slope_deg and sigma_cm default to 0, which here means none (the
    terrain kind follows from them: `TerrainSpec.implied`)."""
    default = 0.0 if o.default is None else o.default
    meaning = {"slope_deg": "; 0: level", "sigma_cm": "; 0: smooth"}.get(o.name, "")
    kind = {"choice": "choice", "int": "int"}.get(o.type, "float")
    return Field(o.name, kind, default, o.lo, o.hi, "" if o.unit == "-" else o.unit,
                 o.help + meaning, choices=o.choices, lo_open=o.lo_open)


def _run_field(name: str, dest: str, help_text: str | None = None) -> Field:
    """A sweep field from the run options' declaration (`monopod.cli.options`): the same
    unit, range, default and meaning as the subcommands' option `dest`."""
    o = RUN_OPTIONS[dest]
    return Field(name, "float", o.default, o.lo, o.hi, o.unit, help_text or o.help,
                 lo_open=o.lo_open, allow_inf=o.allow_inf)


_F = Field
FIELDS: dict[str, Field] = {f.name: f for f in (
    _F("scenario", "int", 5, 1, 5, "", "Table I scenario (1 open loop ... 5 + regulator)"),
    _F("speed_cm_s", "float_or_none", None, 0.0, 100.0, "cm/s",
       "scenario 5: desired speed; 1-4: speed of the tracked library gait (off: the preset)"),
    *(_terrain_field(o) for o in TERRAIN_OPTIONS.values()),
    _run_field("friction_mu", "friction", "Coulomb friction of the foot (inf: pinned)"),
    _run_field("duration_s", "duration"),
    _run_field("control_rate_hz", "control_rate"),
    _F("gait_family", "choice", None, help="library family of the tracked gait (preset's)",
       choices=(None, "standard", "clear4cm", "clear8cm")),
    _F("gait_speed_cm_s", "float_or_none", None, 0.0, 25.0, "cm/s",
       "scenario 5: speed of the tracked library gait (off: nearest the desired)"),
    _F("noise_pos_cm", "float", 0.0, 0.0, 10.0, "cm", "sensor noise std on x, y, l"),
    _F("noise_angle_deg", "float", 0.0, 0.0, 30.0, "deg", "sensor noise std on phi, alpha"),
    _F("noise_vel_cm_s", "float", 0.0, 0.0, 500.0, "cm/s", "sensor noise std on x', y', l'"),
    _F("noise_rate_deg_s", "float", 0.0, 0.0, 3000.0, "deg/s",
       "sensor noise std on phi', alpha'"),
    _F("noise_seed", "int", 0, 0, 2**53 - 1, "", "seed of the sensor noise"),
    _F("delay_ticks", "int", 0, 0, 1000, "ticks", "control delay (control ticks)"),
    _F("saturation", "float_or_none", None, 0.0, 100.0, "x real limits",
       "clip the command at this fraction of 7 N m / 242 N (off: no clipping)", lo_open=True),
    _F("mismatch_mass", "float", 1.0, 0.5, 1.5, "factor",
       "masses in the controller's model times this"),
    _F("mismatch_inertia", "float", 1.0, 0.5, 1.5, "factor",
       "inertias in the controller's model times this"),
)}
LIBRARY_NOTE = "for scenarios 1-4 the speed names a library gait"
NEW_TERRAIN_FIELDS = ("join", "riser_mm")  # added with the steps join (see run_id)


def _cfg_fields() -> dict[str, Any]:
    from ..control.paper import PaperConfig

    return {f.name: f.default for f in fields(PaperConfig)}


def _robot_fields() -> dict[str, Any]:
    from ..params import RobotParams

    return {f.name: f.default for f in fields(RobotParams) if f.name not in ("units", "name")}


def known_names() -> list[str]:
    return list(FIELDS) + [CFG_PREFIX + k for k in _cfg_fields()] + [
        ROBOT_PREFIX + k for k in _robot_fields()]


def _check_open(name: str, value: Any) -> Any:
    """A cfg.* or robot.* value, by the type of the field's default."""
    if name.startswith(CFG_PREFIX):
        table, what = _cfg_fields(), "a PaperConfig field"
    else:
        table, what = _robot_fields(), "a RobotParams field"
    key = name.split(".", 1)[1]
    if key not in table:
        raise ParameterError(name, value, f"is not {what}; fields: {sorted(table)}")
    d = table[key]
    if isinstance(d, bool):
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0"):
            return value.lower() in ("true", "1")
        if isinstance(value, bool):
            return value
        raise ParameterError(name, value, "must be true or false")
    if isinstance(d, str):
        from ..control.paper import CONFIG_CHOICES

        allowed = CONFIG_CHOICES.get(key)
        if allowed is not None and str(value) not in allowed:
            raise ParameterError(name, value, f"must be one of {list(allowed)}")
        return str(value)
    if isinstance(d, tuple):
        raise ParameterError(name, value, "cannot be swept (a pair)")
    if value is None or (isinstance(value, str) and value.lower() in ("none", "off")):
        if d is None:
            return None
        raise ParameterError(name, value, "must be a finite number")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a finite number") from None
    if not math.isfinite(v) or isinstance(value, bool):
        raise ParameterError(name, value, "must be a finite number")
    if isinstance(d, int) and not isinstance(d, bool):
        if v != int(v):
            raise ParameterError(name, value, "must be an integer")
        return int(v)
    return v


def _check_tuned(name: str, value: Any) -> Any:
    """A tuned.* lever value, by the type of the lever's default, checked by the lever."""
    from dataclasses import fields as _fields

    from ..control.tuned import TunedConfig

    key = name[len(TUNED_PREFIX):]
    table = {f.name: f.default for f in _fields(TunedConfig)}
    if key not in table:
        raise ParameterError(name, value, f"is not a tuned-controller lever; levers: "
                             f"{sorted(table)}")
    d = table[key]
    if isinstance(d, bool):
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0"):
            v: Any = value.lower() in ("true", "1")
        elif isinstance(value, bool):
            v = value
        else:
            raise ParameterError(name, value, "must be true or false")
    elif key in ("gait_family", "level_motor_hold"):
        v = None if value is None or str(value).lower() in ("none", "off") else str(value)
    elif key in ("torque_limit", "flat_flight_settle") and (
            value is None or str(value).lower() in ("none", "off")):
        v = None  # off (the paper's: unclipped; one flight bandwidth everywhere)
    elif key == "stance_weights":  # None (eq. 8), "w_phi,w_alpha,w_l" or three numbers
        if value is None or (isinstance(value, str) and value.lower() in ("none", "off")):
            v = None
        else:
            parts = value.split(",") if isinstance(value, str) else value
            try:
                v = tuple(float(x) for x in parts)
            except (TypeError, ValueError):
                raise ParameterError(name, value, "must be three weights w_phi,w_alpha,w_l "
                                     "or none") from None
    else:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ParameterError(name, value, "must be a finite number") from None
    try:
        TunedConfig(**{key: v})
    except ParameterError as exc:
        raise ParameterError(name, value, exc.allowed) from None
    return v


def check_value(name: str, value: Any) -> Any:
    """One parameter value, converted, or ParameterError naming it."""
    if name in FIELDS:
        return FIELDS[name].check(value)
    if name == CONTROLLER:
        if str(value) not in CONTROLLERS:
            raise ParameterError(name, value, f"must be one of {list(CONTROLLERS)}")
        return str(value)
    if name.startswith(TUNED_PREFIX):
        return _check_tuned(name, value)
    if name.startswith((CFG_PREFIX, ROBOT_PREFIX)):
        return _check_open(name, value)
    raise ParameterError(name, value, f"is not a sweep parameter; parameters: "
                         f"{', '.join(FIELDS)}, controller, cfg.<PaperConfig field>, "
                         "robot.<RobotParams field>, tuned.<TunedConfig lever>")


def validate_point(point: Mapping[str, Any]) -> dict[str, Any]:
    """A complete, checked point: every fixed field (defaults filled in), then the cfg.* and
    robot.* overrides given, in sorted order. Combinations are checked too."""
    from ..gaits.library import LIBRARY_SPEEDS_CM_S

    out: dict[str, Any] = {}
    for name, f in FIELDS.items():
        out[name] = f.check(point[name]) if name in point else f.default
    extra = sorted(k for k in point if k not in FIELDS)
    for k in extra:
        out[k] = check_value(k, point[k])
    sc = out["scenario"]
    if sc != 5 and out["speed_cm_s"] is not None and out["speed_cm_s"] not in (
            LIBRARY_SPEEDS_CM_S):
        raise ParameterError("speed_cm_s", out["speed_cm_s"], f"scenario {sc}: must be a "
                             f"library gait speed {list(LIBRARY_SPEEDS_CM_S)} ({LIBRARY_NOTE})")
    if out["gait_speed_cm_s"] is not None and out["gait_speed_cm_s"] not in LIBRARY_SPEEDS_CM_S:
        raise ParameterError("gait_speed_cm_s", out["gait_speed_cm_s"],
                             f"must be a library gait speed {list(LIBRARY_SPEEDS_CM_S)}")
    knobs = [k for k in ("noise_pos_cm", "noise_angle_deg", "noise_vel_cm_s",
                         "noise_rate_deg_s", "delay_ticks") if out[k]]
    if sc == 1 and (knobs or out["saturation"] is not None or out["mismatch_mass"] != 1.0
                    or out["mismatch_inertia"] != 1.0):
        raise ParameterError("scenario", 1, "the open-loop replay reads no sensors and has no "
                             "model: the robustness knobs apply to scenarios 2-5")
    cfg = [k for k in extra if k.startswith(CFG_PREFIX)]
    if sc == 1 and cfg:
        raise ParameterError(cfg[0], out[cfg[0]], "scenario 1 (open loop) has no controller "
                             "configuration")
    if out.get(CONTROLLER) == "paper":
        del out[CONTROLLER]  # the default: the point (and its run id) as before the choice
    tuned = [k for k in extra if k.startswith(TUNED_PREFIX)]
    if tuned and out.get(CONTROLLER) != "tuned":
        raise ParameterError(tuned[0], out[tuned[0]], "is a lever of the tuned controller: "
                             "needs controller=tuned")
    if out.get(CONTROLLER) == "tuned" and sc not in (4, 5):
        raise ParameterError(CONTROLLER, "tuned", f"scenario {sc}: the tuned controller "
                             "applies to scenarios 4 and 5")
    if out.get(CONTROLLER) == "learned":
        _check_learned(out, extra, knobs)
    return _terrain_canonical(out)


def _check_learned(out: dict[str, Any], extra: list[str], knobs: list[str]) -> None:
    """The shipped learned policy runs scenario 5 at 1 kHz with its own gait and exact
    sensors: a point asking for anything else is refused, not run as something else."""
    if out["scenario"] != 5:
        raise ParameterError(CONTROLLER, "learned", f"scenario {out['scenario']}: the learned "
                             "policy acts on scenario 5")
    if out["control_rate_hz"] != 1000.0:
        raise ParameterError("control_rate_hz", out["control_rate_hz"], "must be 1000 with "
                             "controller=learned (the rate it was trained at)")
    for k in ("gait_family", "gait_speed_cm_s", "saturation"):
        if out[k] is not None:
            raise ParameterError(k, out[k], "does not apply to controller=learned")
    bad = knobs + [k for k in extra if k.startswith((CFG_PREFIX, ROBOT_PREFIX))] + [
        k for k in ("mismatch_mass", "mismatch_inertia") if out[k] != 1.0]
    if bad:
        raise ParameterError(bad[0], out[bad[0]], "does not apply to controller=learned")


def _terrain_canonical(out: dict[str, Any]) -> dict[str, Any]:
    """The point with `join` and `riser_mm` at their defaults where they do not apply to its
    ground (a join on smooth ground, a riser width on a linear join): one run, one id, for
    one ground. (A seed or spacing on smooth ground stays as given, as it always has: such
    points are distinct runs of the same ground.) The combination is checked by the terrain
    specification; a sweep refuses an option that applies to no point of its grid
    (`check_terrain_options_apply`)."""
    spec = TerrainSpec.implied(out)
    for n in NEW_TERRAIN_FIELDS:
        out[n] = FIELDS[n].default if getattr(spec, n) is None else getattr(spec, n)
    return out


def check_terrain_options_apply(grid: Mapping[str, list[Any]], fixed: Mapping[str, Any],
                                 points: list[dict[str, Any]]) -> None:
    """A terrain option that the grid names (swept, or fixed at a value other than its
    default) must apply to at least one of its points: a seed, spacing or join where every
    point is smooth (sigma_cm 0), a riser width where no point has join steps."""
    named = {**{k: list(v) for k, v in grid.items()}, **{k: [v] for k, v in fixed.items()
                                                          if v != FIELDS[k].default}}
    for name, values in named.items():
        if name not in TERRAIN_OPTIONS or name in ("slope_deg", "sigma_cm"):
            continue
        o = TERRAIN_OPTIONS[name]
        if not any(o.applies(TerrainSpec.implied(p).kind, p) for p in points):
            where = ("no point has join steps" if o.needs is not None and any(
                p["sigma_cm"] > 0 for p in points) else "every point is smooth ground "
                "(sigma_cm 0)")
            raise ParameterError(name, values[0] if len(values) == 1 else values,
                                 f"has no effect: {where}; leave it out")


def run_id(point: Mapping[str, Any]) -> str:
    """Stable hash of a validated point (16 hex digits). The fields added after the first
    sweeps (`NEW_TERRAIN_FIELDS`) count only where they differ from their defaults, so that
    a point that does not use them keeps the id it always had (an older study resumes)."""
    keep = {k: point[k] for k in sorted(point)
            if not (k in NEW_TERRAIN_FIELDS and point[k] == FIELDS[k].default)}
    if keep.get(CONTROLLER) == "tuned":  # the preset's levers decide the run, not its name
        from dataclasses import asdict

        from ..control.tuned import tuned_preset

        keep["tuned_preset"] = asdict(tuned_preset(scenario=point["scenario"]))
    if keep.get(CONTROLLER) == "learned":  # likewise the shipped policy's network
        from ..learning.policy import load_policy

        keep["policy_sha256"] = load_policy().meta["net_sha256"]
    canon = json.dumps(keep, sort_keys=True, default=_json_default, allow_nan=True)
    return hashlib.sha256(canon.encode()).hexdigest()[:16]


def _json_default(v: Any) -> Any:
    if isinstance(v, float):
        return repr(v)
    return str(v)


# -- grids ----------------------------------------------------------------------------------
def parse_values(name: str, text: str) -> list[Any]:
    """`--param name=v1,v2,...` values: a comma list; integers also as a range a..b."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise ParameterError(name, text, "needs at least one value")
    out: list[Any] = []
    for t in items:
        if ".." in t and FIELDS.get(name, Field(name, "", None)).kind == "int":
            a, b = t.split("..", 1)
            lo, hi = check_value(name, a), check_value(name, b)
            if hi < lo:
                raise ParameterError(name, t, "a range a..b needs a <= b")
            if hi - lo > 1_000_000:
                raise ParameterError(name, t, "a range holds at most 1000000 values")
            out.extend(range(lo, hi + 1))
        else:
            out.append(check_value(name, t))
    return out


def parse_param_args(args: Iterable[str]) -> dict[str, list[Any]]:
    """Repeated `name=v1,v2,...` into a grid (each value checked)."""
    grid: dict[str, list[Any]] = {}
    for a in args:
        if "=" not in a:
            raise ParameterError("--param", a, "expects NAME=V1,V2,... (e.g. sigma_cm=0,1,2)")
        name, text = (s.strip() for s in a.split("=", 1))
        if name in grid:
            raise ParameterError("--param", a, f"{name} is given twice")
        grid[name] = parse_values(name, text)
    return grid


def load_grid_file(path: str) -> dict[str, list[Any]]:
    """A TOML or JSON grid file: a table {name: value or [values]} (TOML: top level or a
    [grid] table)."""
    from pathlib import Path

    from ..io import describe_file

    p = Path(path)
    kind = "TOML" if p.suffix.lower() == ".toml" else "JSON"
    if not p.is_file():
        raise ParameterError("--grid", path, f"must be a TOML or JSON grid file; this path is "
                             f"{describe_file(p)}")
    try:
        text = p.read_text()
        if kind == "TOML":
            import tomllib

            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except Exception as exc:  # noqa: BLE001 - any read or parse error is about the file
        raise ParameterError("--grid", path, f"must be a TOML (.toml) or JSON grid file; this "
                             f"file is {describe_file(p)} that does not parse as {kind} "
                             f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
                             ) from None
    if isinstance(data, dict) and isinstance(data.get("grid"), dict):
        data = data["grid"]
    if not isinstance(data, dict) or not data:
        raise ParameterError("--grid", path, "must hold a table {parameter: [values]}")
    grid: dict[str, list[Any]] = {}
    for k, v in data.items():
        vals = v if isinstance(v, list) else [v]
        if not vals:
            raise ParameterError(k, v, "needs at least one value")
        grid[str(k)] = [check_value(str(k), x) for x in vals]
    return grid


def expand(grid: Mapping[str, list[Any]], fixed: Mapping[str, Any] | None = None,
           max_points: int = 1_000_000) -> list[dict[str, Any]]:
    """Every point of the grid (the product, in the order given), with `fixed` values,
    validated; duplicates (the same point twice) are dropped."""
    fixed = dict(fixed or {})
    for k in fixed:
        if k in grid:
            raise ParameterError(k, fixed[k], "is both swept and fixed")
    names = list(grid)
    n = math.prod(len(grid[k]) for k in names) if names else 1
    if n > max_points:
        raise ParameterError("grid", n, f"holds more than {max_points} points")
    out: list[dict[str, Any]] = []
    seen: set[str] = set()
    for combo in itertools.product(*(grid[k] for k in names)):
        p = validate_point({**fixed, **dict(zip(names, combo, strict=True))})
        rid = run_id(p)
        if rid not in seen:
            seen.add(rid)
            out.append(p)
    return out
