"""Terrains and controllers described in SI units, for people (CLI, plots, summaries).

The model objects keep normalized units (`Terrain.describe()` says "sigma=0.0345 l0"); what
a person reads comes from here: `terrain_text(t, units)` -> "rough ground, sigma 1 cm every
2.9 cm, seed 4"; `terrain_si(t, units)` -> {"kind": "rough", "sigma_cm": 1.0, ...}.
"""

from __future__ import annotations

from typing import Any

from . import terrain as terrain_mod
from .params import Units
from .terrain_spec import TerrainSpec


def _parts(d: dict) -> list[dict]:
    return list(d.get("parts", [])) if d.get("type") == "composite" else [d]


def terrain_si(ter: terrain_mod.Terrain | dict, units: Units) -> dict[str, Any]:
    """The terrain's identity in SI: kind ("flat", "slope", "rough", "rough-slope") and the
    options of `terrain_spec.TerrainSpec` that apply to it (slope_deg; for rough ground
    sigma_cm, spacing_cm, seed, join and, for steps, riser_mm), and for rough ground also
    flat_start_cm, length_cm."""
    d = ter.to_dict() if isinstance(ter, terrain_mod.Terrain) else dict(ter)
    cm = units.factor("length_cm")
    parts = _parts(d)
    rough = [p for p in parts if p.get("type") == "rough"]
    if len(rough) > 1:  # a sum of several rough profiles (Python API only): list each
        slope = float(sum(float(p.get("deg", 0.0)) for p in parts if p.get("type") == "slope"))
        kind = "rough-slope" if any(p.get("type") == "slope" for p in parts) else "rough"
        return {"kind": kind, "slope_deg": slope, "rough_parts": [
            TerrainSpec.of(r, units).to_dict() for r in rough]}
    spec = TerrainSpec.of(d, units).to_dict()
    out: dict[str, Any] = {"kind": spec.pop("kind"), "slope_deg": spec.pop("slope_deg", 0.0)}
    out.update(spec)
    if rough:
        out.update(flat_start_cm=rough[0].get("flat_until", 0.0) * cm,
                   length_cm=rough[0]["length"] * cm)
    return out


def _g(v: float) -> str:
    return f"{v:.3g}"


def terrain_text(ter: terrain_mod.Terrain | dict, units: Units, short: bool = False) -> str:
    """One line for a person (`TerrainSpec.describe`): 'flat ground', 'slope -5 deg',
    'rough ground, sigma 1 cm every 2.9 cm, seed 4', 'slope 5 deg + rough ground, ...'."""
    d = ter.to_dict() if isinstance(ter, terrain_mod.Terrain) else dict(ter)
    rough = [p for p in _parts(d) if p.get("type") == "rough"]
    if len(rough) > 1:
        return " + ".join(TerrainSpec.of(p, units).describe(short) for p in _parts(d))
    return TerrainSpec.of(d, units).describe(short)


# controller settings stored normalized by the controllers, and their SI name and unit kind
_CONTROLLER_SI = {
    "speed": ("target_speed_cm_s", "speed_cm"),
    "stance_time": ("stance_time_s", "time"),
    "thrust": ("thrust_N", "force"),
    "k": ("foot_placement_gain_s", "time"),
    "t_start": ("t_start_s", "time"),
}


def controller_si(info: dict, units: Units) -> dict[str, Any]:
    """A controller's name, actuation and settings with the known normalized ones in SI."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        if k in _CONTROLLER_SI and isinstance(v, (int, float)) and not isinstance(v, bool):
            name, kind = _CONTROLLER_SI[k]
            out[name] = float(v) * units.factor(kind)
        else:
            out[k] = v
    return out


def controller_text(info: dict, units: Units) -> str:
    """'raibert (target 8 cm/s)', 'gait replay (14.5 cm/s gait)', 'passive'."""
    c = controller_si(info, units)
    name = str(c.get("name", "controller"))
    if "target_speed_cm_s" in c:
        return f"{name} (target {_g(c['target_speed_cm_s'])} cm/s)"
    if "gait_speed_cm_s" in c:
        return f"{name} ({_g(c['gait_speed_cm_s'])} cm/s gait)"
    return name
