"""Terrains and controllers described in SI units, for people (CLI, plots, summaries).

The model objects keep normalized units (`Terrain.describe()` says "sigma=0.0345 l0"); what
a person reads comes from here: `terrain_text(t, units)` -> "rough ground, sigma 1 cm every
2.9 cm, seed 4"; `terrain_si(t, units)` -> {"kind": "rough", "sigma_cm": 1.0, ...}.
"""

from __future__ import annotations

from typing import Any

from . import terrain as terrain_mod
from .params import Units


def _parts(d: dict) -> list[dict]:
    return list(d.get("parts", [])) if d.get("type") == "composite" else [d]


def terrain_si(ter: terrain_mod.Terrain | dict, units: Units) -> dict[str, Any]:
    """The terrain's identity in SI: kind ("flat", "slope", "rough", "rough-slope"),
    slope_deg, and for rough ground sigma_cm, spacing_cm, seed, flat_start_cm, length_cm."""
    d = ter.to_dict() if isinstance(ter, terrain_mod.Terrain) else dict(ter)
    cm = units.factor("length_cm")
    parts = _parts(d)
    slope = float(sum(float(p.get("deg", 0.0)) for p in parts if p.get("type") == "slope"))
    rough = [p for p in parts if p.get("type") == "rough"]
    has_slope = any(p.get("type") == "slope" for p in parts)
    kind = ("rough-slope" if has_slope else "rough") if rough else ("slope" if has_slope
                                                                    else "flat")
    out: dict[str, Any] = {"kind": kind, "slope_deg": slope}
    if len(rough) == 1:
        r = rough[0]
        out.update(sigma_cm=r["sigma"] * cm, spacing_cm=r["spacing"] * cm, seed=int(r["seed"]),
                   flat_start_cm=r.get("flat_until", 0.0) * cm, length_cm=r["length"] * cm)
    elif rough:  # a sum of several rough profiles: list each
        out["rough_parts"] = [
            {"sigma_cm": r["sigma"] * cm, "spacing_cm": r["spacing"] * cm,
             "seed": int(r["seed"])} for r in rough
        ]
    return out


def _g(v: float) -> str:
    return f"{v:.3g}"


def terrain_text(ter: terrain_mod.Terrain | dict, units: Units) -> str:
    """One line for a person: 'flat ground', 'slope -5 deg', 'rough ground, sigma 1 cm every
    2.9 cm, seed 4', 'slope 5 deg + rough ground, ...'."""
    s = terrain_si(ter, units)
    bits = []
    if s["kind"] in ("slope", "rough-slope"):
        bits.append(f"slope {_g(s['slope_deg'])} deg")
    if "sigma_cm" in s:
        bits.append(f"rough ground, sigma {_g(s['sigma_cm'])} cm every {_g(s['spacing_cm'])} "
                    f"cm, seed {s['seed']}")
    for r in s.get("rough_parts", []):
        bits.append(f"rough sigma {_g(r['sigma_cm'])} cm every {_g(r['spacing_cm'])} cm, "
                    f"seed {r['seed']}")
    return " + ".join(bits) if bits else "flat ground"


# controller settings stored normalized by the controllers, and their SI name and unit kind
_CONTROLLER_SI = {
    "speed": ("target_speed_cm_s", "speed_cm"),
    "stance_time": ("stance_time_s", "time"),
    "thrust": ("thrust_N", "force"),
    "k": ("foot_placement_gain_s", "time"),
    "t_start": ("t_start_s", "time"),
}


def controller_si(info: dict, units: Units) -> dict[str, Any]:
    """A controller's name, mode and settings with the known normalized ones in SI."""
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
