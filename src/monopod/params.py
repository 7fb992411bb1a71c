"""Robot parameters (docs/model.md) and the normalized <-> SI unit system (docs/units.md).

Everything inside the package is normalized: unit mass m0, unit length l0 (the leg's rest
length in the reference robot), g = 1. `Units` converts to and from SI for people.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, fields

import numpy as np

from .errors import ParameterError, check_range

# Index layout of the flat parameter vector the compiled code reads (see `RobotParams.array`).
P_M1, P_M2, P_M3, P_J1, P_J2, P_J3, P_L2, P_L3, P_G = range(9)
P_KA, P_KL, P_BA, P_BL, P_ALPHA0, P_L0 = range(9, 15)
N_P = 15


@dataclass(frozen=True)
class Units:
    """The normalized unit system: m0 [kg], l0 [m], g [m/s^2]."""

    m0_kg: float = 2.423
    l0_m: float = 0.29
    g_mps2: float = 9.81

    @property
    def time_s(self) -> float:
        return math.sqrt(self.l0_m / self.g_mps2)

    @property
    def speed_mps(self) -> float:
        return math.sqrt(self.g_mps2 * self.l0_m)

    @property
    def force_N(self) -> float:
        return self.m0_kg * self.g_mps2

    @property
    def energy_J(self) -> float:
        return self.m0_kg * self.g_mps2 * self.l0_m

    torque_Nm = energy_J

    def factor(self, kind: str) -> float:
        """SI value = normalized value * factor(kind)."""
        f = {
            "length": self.l0_m,
            "length_cm": 100.0 * self.l0_m,
            "time": self.time_s,
            "speed": self.speed_mps,
            "speed_cm": 100.0 * self.speed_mps,
            "force": self.force_N,
            "torque": self.energy_J,
            "energy": self.energy_J,
            "power": self.energy_J / self.time_s,
            "mass": self.m0_kg,
            "inertia": self.m0_kg * self.l0_m**2,
            "angle": 1.0,
            "angle_deg": 180.0 / math.pi,
            "stiffness_rot": self.energy_J,  # N m / rad
            "stiffness_lin": self.force_N / self.l0_m,  # N / m
        }
        try:
            return f[kind]
        except KeyError:
            raise ParameterError("kind", kind, f"must be one of {sorted(f)}") from None

    def to_si(self, value, kind: str):
        return (
            np.asarray(value) * self.factor(kind) if np.ndim(value) else value * self.factor(kind)
        )

    def from_si(self, value, kind: str):
        return (
            np.asarray(value) / self.factor(kind) if np.ndim(value) else value / self.factor(kind)
        )


@dataclass(frozen=True)
class RobotParams:
    """Normalized parameters of the planar SEA monopod (docs/model.md, "Parameter sets").

    Masses in m0, inertias in m0 l0^2, lengths in l0, k_alpha in m0 g l0/rad, k_l in m0 g/l0.
    Damping is given as ratios; `b_alpha` and `b_l` derive the coefficients.
    """

    m1: float = 0.7222
    m2: float = 0.1714
    m3: float = 0.0857
    j1: float = 0.10
    j2: float = 0.002
    j3: float = 0.002
    l2: float = 0.25
    l3: float = 0.25
    k_alpha: float = 5.0
    k_l: float = 15.0
    damping_ratio_hip: float = 0.2
    damping_ratio_leg: float = 0.2
    alpha0: float = 0.0
    l0: float = 1.0
    # actuator limits of the real robot, SI (docs/model.md)
    tau_alpha_max_Nm: float = 7.0
    tau_l_max_N: float = 242.0
    units: Units = Units()
    name: str = "reference"

    def __post_init__(self) -> None:
        for f in ("m1", "m2", "m3"):
            check_range(f, getattr(self, f), 0.0, lo_open=True, unit="m0 (mass must be positive)")
        for f in ("j1", "j2", "j3"):
            check_range(f, getattr(self, f), 0.0, lo_open=True, unit="m0 l0^2 (inertia)")
        check_range("l0", self.l0, 0.0, lo_open=True, unit="l0 (rest leg length)")
        check_range("l2", self.l2, 0.0, self.l0, unit="l0 (thigh centre of mass within the leg)")
        check_range("l3", self.l3, 0.0, self.l0, unit="l0 (shank centre of mass within the leg)")
        check_range("k_alpha", self.k_alpha, 0.0, lo_open=True, unit="m0 g l0/rad")
        check_range("k_l", self.k_l, 0.0, lo_open=True, unit="m0 g/l0")
        check_range("damping_ratio_hip", self.damping_ratio_hip, 0.0)
        check_range("damping_ratio_leg", self.damping_ratio_leg, 0.0)
        check_range("alpha0", self.alpha0, -math.pi / 2, math.pi / 2, unit="rad")
        check_range("tau_alpha_max_Nm", self.tau_alpha_max_Nm, 0.0, lo_open=True, unit="N m")
        check_range("tau_l_max_N", self.tau_l_max_N, 0.0, lo_open=True, unit="N")
        if not isinstance(self.units, Units):
            raise ParameterError("units", self.units, "must be a monopod.params.Units")
        check_range("units.m0_kg", self.units.m0_kg, 0.0, lo_open=True, unit="kg")
        check_range("units.l0_m", self.units.l0_m, 0.0, lo_open=True, unit="m")
        check_range("units.g_mps2", self.units.g_mps2, 0.0, lo_open=True, unit="m/s^2")

    # -- named sets -------------------------------------------------------------------------
    @classmethod
    def reference(cls) -> RobotParams:
        """The paper's robot (m0 = 2.423 kg, l0 = 0.29 m)."""
        return cls()

    @classmethod
    def remy2011(cls) -> RobotParams:
        """Default of the gait-creation framework (paper ref. [1])."""
        return cls(m1=0.85, m2=0.10, m3=0.05, j1=0.40, name="remy2011")

    @classmethod
    def named(cls, name: str) -> RobotParams:
        sets = {"reference": cls.reference, "remy2011": cls.remy2011}
        if name not in sets:
            raise ParameterError("params", name, f"must be one of {sorted(sets)}")
        return sets[name]()

    def replace(self, **changes) -> RobotParams:
        """A copy with some fields changed (validated again)."""
        names = {f.name for f in fields(self)}
        for k in changes:
            if k not in names:
                raise ParameterError(
                    k, changes[k], f"is not a RobotParams field; fields: {sorted(names)}"
                )
        if changes and "name" not in changes:
            changes["name"] = f"{self.name}*" if not self.name.endswith("*") else self.name
        return dataclasses.replace(self, **changes)

    # -- derived quantities -----------------------------------------------------------------
    @property
    def total_mass(self) -> float:
        return self.m1 + self.m2 + self.m3

    @property
    def leg_inertia(self) -> float:
        """Leg inertia about the hip at rest length (docs/model.md: J_leg)."""
        return self.j2 + self.j3 + self.m2 * self.l2**2 + self.m3 * (self.l0 - self.l3) ** 2

    @property
    def b_alpha(self) -> float:
        return 2.0 * self.damping_ratio_hip * math.sqrt(self.k_alpha * self.leg_inertia)

    @property
    def b_l(self) -> float:
        return 2.0 * self.damping_ratio_leg * math.sqrt(self.k_l * self.m3)

    @property
    def tau_limits(self) -> np.ndarray:
        """Actuator limits [hip, leg] in normalized units."""
        return np.array(
            [self.tau_alpha_max_Nm / self.units.energy_J, self.tau_l_max_N / self.units.force_N]
        )

    def array(self) -> np.ndarray:
        """Flat float64 vector read by the compiled dynamics (layout: the P_* indices)."""
        p = np.zeros(N_P)
        p[[P_M1, P_M2, P_M3, P_J1, P_J2, P_J3, P_L2, P_L3]] = [
            self.m1,
            self.m2,
            self.m3,
            self.j1,
            self.j2,
            self.j3,
            self.l2,
            self.l3,
        ]
        p[P_G] = 1.0
        p[[P_KA, P_KL, P_BA, P_BL, P_ALPHA0, P_L0]] = [
            self.k_alpha,
            self.k_l,
            self.b_alpha,
            self.b_l,
            self.alpha0,
            self.l0,
        ]
        return p

    # -- serialization ----------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> RobotParams:
        d = dict(d)
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ParameterError(unknown[0], d[unknown[0]], "is not a RobotParams field")
        if "units" in d and isinstance(d["units"], dict):
            d["units"] = Units(**d["units"])
        return cls(**d)

    def physics_hash(self) -> str:
        """Hash of every field that changes the dynamics (not the name), for gait files."""
        d = self.to_dict()
        d.pop("name")
        canon = json.dumps(d, sort_keys=True, default=float)
        return hashlib.sha256(canon.encode()).hexdigest()[:16]
