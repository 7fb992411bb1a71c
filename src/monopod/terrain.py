"""Terrain height profiles z(x): flat, slope, Gaussian rough, and sums of these.

Every terrain compiles to one piecewise-linear representation the simulator reads:
z(x) = tan(theta) * x + interp(xs, zs)(x), held constant beyond the breakpoints. Contact is
exact on the segments of that profile; at a vertex the normal is the bisector of the two
segments' normals.

Rough ground has a *join*, how its Gaussian samples are connected: ``linear`` (straight
segments from sample to sample) or ``steps`` (each sample's height held as a level tread
until the next sample, then a near-vertical riser of width `riser` up or down to it: two
breakpoints per sample). These classes are in normalized units (l0); the SI specification
that every command line, sweep and environment uses is `monopod.terrain_spec.TerrainSpec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .errors import ParameterError, check_range


@njit(cache=True, error_model="numpy", inline="always")
def _locate(xs, x):
    """Index i with xs[i] <= x < xs[i+1] (-1 left of xs[0], n-1 right of xs[-1])."""
    lo = 0
    hi = xs.shape[0]
    while lo < hi:  # bisection: first index with xs[index] > x
        mid = (lo + hi) >> 1
        if xs[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    return lo - 1


@njit(cache=True, error_model="numpy", inline="always")
def height(x, xs, zs, tan_slope):
    n = xs.shape[0]
    if n == 1:  # flat or a plane: no search
        return tan_slope * x + zs[0]
    i = _locate(xs, x)
    if i < 0:
        z = zs[0]
    elif i >= n - 1:
        z = zs[n - 1]
    else:
        w = (x - xs[i]) / (xs[i + 1] - xs[i])
        z = zs[i] + w * (zs[i + 1] - zs[i])
    return tan_slope * x + z


@njit(cache=True)
def _segment_slope(i, xs, zs):
    n = xs.shape[0]
    if i < 0 or i >= n - 1:
        return 0.0
    return (zs[i + 1] - zs[i]) / (xs[i + 1] - xs[i])


@njit(cache=True)
def slope_at(x, xs, zs, tan_slope):
    """dz/dx at x (right derivative at a vertex)."""
    return tan_slope + _segment_slope(_locate(xs, x), xs, zs)


@njit(cache=True)
def normal_at(x, xs, zs, tan_slope, out):
    """Unit upward normal at x; at a breakpoint the bisector of the adjacent normals."""
    i = _locate(xs, x)
    s_right = tan_slope + _segment_slope(i, xs, zs)
    nx = -s_right / math.sqrt(1.0 + s_right * s_right)
    ny = 1.0 / math.sqrt(1.0 + s_right * s_right)
    if 0 <= i < xs.shape[0] and x == xs[i]:
        s_left = tan_slope + _segment_slope(i - 1, xs, zs)
        nx += -s_left / math.sqrt(1.0 + s_left * s_left)
        ny += 1.0 / math.sqrt(1.0 + s_left * s_left)
        r = math.sqrt(nx * nx + ny * ny)
        nx /= r
        ny /= r
    out[0] = nx
    out[1] = ny


class Terrain:
    """A height profile. Subclasses fill `tan_slope`, `xs`, `zs`; `+` composes terrains."""

    tan_slope: float
    xs: np.ndarray
    zs: np.ndarray

    def height(self, x):
        """Terrain height z(x) [l0]; x scalar or array."""
        return self._vectorize(height, x)

    def slope(self, x):
        """dz/dx at x (right derivative at a breakpoint)."""
        return self._vectorize(slope_at, x)

    def normal(self, x) -> np.ndarray:
        """Unit upward normal(s) at x, shape (..., 2)."""
        xa = np.asarray(x, dtype=float)
        out = np.empty(xa.shape + (2,))
        flat_x = xa.reshape(-1)
        flat_o = out.reshape(-1, 2)
        for k in range(flat_x.size):
            normal_at(float(flat_x[k]), self.xs, self.zs, self.tan_slope, flat_o[k])
        return out

    def _vectorize(self, fn, x):
        xa = np.asarray(x, dtype=float)
        if xa.ndim == 0:
            return float(fn(float(xa), self.xs, self.zs, self.tan_slope))
        return np.array(
            [fn(float(v), self.xs, self.zs, self.tan_slope) for v in xa.ravel()]
        ).reshape(xa.shape)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(xs, zs, tan_slope) for the compiled simulator."""
        return self.xs, self.zs, float(self.tan_slope)

    def __add__(self, other: Terrain) -> Terrain:
        if not isinstance(other, Terrain):
            return NotImplemented
        return Composite((self, other))

    def to_dict(self) -> dict:
        raise NotImplementedError

    def describe(self) -> str:
        return type(self).__name__


@dataclass(frozen=True, eq=False)
class Flat(Terrain):
    """Level ground at z = 0."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "tan_slope", 0.0)
        object.__setattr__(self, "xs", np.array([0.0]))
        object.__setattr__(self, "zs", np.array([0.0]))

    def to_dict(self) -> dict:
        return {"type": "flat"}

    def describe(self) -> str:
        return "flat"


@dataclass(frozen=True, eq=False)
class Slope(Terrain):
    """A plane through the origin; deg > 0 rises in +x (the paper tests -45..+20 deg)."""

    deg: float = 0.0

    def __post_init__(self) -> None:
        check_range("slope_deg", self.deg, -60.0, 60.0, unit="deg")
        object.__setattr__(self, "tan_slope", math.tan(math.radians(self.deg)))
        object.__setattr__(self, "xs", np.array([0.0]))
        object.__setattr__(self, "zs", np.array([0.0]))

    def to_dict(self) -> dict:
        return {"type": "slope", "deg": self.deg}

    def describe(self) -> str:
        return f"slope {self.deg:g} deg"


JOINS = ("linear", "steps")  # how rough ground's samples are joined (Rough.join)
RISER_DEFAULT = 1.0 / 290.0  # [l0] a steps riser's width: 1 mm on the reference robot
RISER_MIN = 1e-6  # [l0] a riser narrower than this is a vertical wall to round-off


@dataclass(frozen=True, eq=False)
class Rough(Terrain):
    """Gaussian rough ground: heights i.i.d. N(0, sigma^2) every `spacing`, joined by `join`.

    join "linear" (the default): straight segments from sample to sample. join "steps": each
    sample's height held as a level tread until the next sample, reached by a riser of width
    `riser` [l0] (default `RISER_DEFAULT`, at most half the spacing) that ends at the next
    sample: breakpoints (x_i, z_i), (x_{i+1} - riser, z_i), (x_{i+1}, z_{i+1}). The samples
    (and so the ground of a seed) are the same for both joins.

    Flat (z = 0) for x <= flat_until (the start zone, at least 1 l0 by default); beyond
    `length` the last sample's height is held. Reproducible from `seed` (numpy PCG64).
    """

    sigma: float = 0.14
    spacing: float = 0.1
    seed: int = 0
    flat_until: float = 1.0
    length: float = 500.0
    join: str = "linear"
    riser: float | None = None  # steps only; None: RISER_DEFAULT

    def __post_init__(self) -> None:
        check_range("sigma", self.sigma, 0.0, 0.5, unit="l0")
        check_range("spacing", self.spacing, 1e-3, 10.0, unit="l0")
        check_range("flat_until", self.flat_until, 0.0, unit="l0")
        check_range("length", self.length, self.flat_until + self.spacing, 1e5, unit="l0")
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError("seed", self.seed, "must be an integer >= 0")
        if self.join not in JOINS:
            raise ParameterError("join", self.join, f"must be one of {list(JOINS)}")
        if self.join == "linear" and self.riser is not None:
            raise ParameterError("riser", self.riser, "applies to join='steps' only (a "
                                 "linear join has no risers); leave it None")
        if self.join == "steps":
            w = RISER_DEFAULT if self.riser is None else self.riser
            check_range("riser", w, RISER_MIN, 0.5 * self.spacing, unit="l0 (at most half "
                        "the spacing)")
            object.__setattr__(self, "riser", float(w))
        n = int(math.floor((self.length - self.flat_until) / self.spacing)) + 1
        xs = self.flat_until + self.spacing * np.arange(n)
        rng = np.random.default_rng(int(self.seed))
        zs = self.sigma * rng.standard_normal(n)
        zs[0] = 0.0  # continuous with the flat start zone
        if self.join == "steps":
            xs, zs = _steps(xs, zs, self.riser)
        object.__setattr__(self, "tan_slope", 0.0)
        object.__setattr__(self, "xs", xs)
        object.__setattr__(self, "zs", zs)

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The Gaussian samples (x_i, z_i) whatever the join."""
        if self.join == "linear":
            return self.xs, self.zs
        return self.xs[0::2], self.zs[0::2]

    def to_dict(self) -> dict:
        d = {
            "type": "rough",
            "sigma": self.sigma,
            "spacing": self.spacing,
            "seed": int(self.seed),
            "flat_until": self.flat_until,
            "length": self.length,
            "join": self.join,
        }
        if self.join == "steps":
            d["riser"] = self.riser
        return d

    def describe(self) -> str:
        j = "" if self.join == "linear" else f" steps riser={self.riser:g} l0"
        return f"rough sigma={self.sigma:g} l0 seed={self.seed}{j}"


def _steps(xs: np.ndarray, zs: np.ndarray, riser: float) -> tuple[np.ndarray, np.ndarray]:
    """Breakpoints of the steps join of samples (xs, zs): a tread holding z_i from x_i to
    x_{i+1} - riser, then the riser to (x_{i+1}, z_{i+1})."""
    n = xs.shape[0]
    bx = np.empty(2 * n - 1)
    bz = np.empty(2 * n - 1)
    bx[0::2] = xs
    bz[0::2] = zs
    bx[1::2] = xs[1:] - riser
    bz[1::2] = zs[:-1]
    return bx, bz


@dataclass(frozen=True, eq=False)
class Composite(Terrain):
    """Sum of terrains (e.g. a rough slope): slopes add, profiles add on merged breakpoints."""

    parts: tuple[Terrain, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        parts: list[Terrain] = []
        for t in self.parts:
            if not isinstance(t, Terrain):
                raise ParameterError("terrain", t, "parts must be monopod.terrain terrains")
            parts.extend(t.parts if isinstance(t, Composite) else [t])
        object.__setattr__(self, "parts", tuple(parts))
        xs = np.unique(np.concatenate([t.xs for t in parts])) if parts else np.array([0.0])
        zs = np.zeros_like(xs)
        for t in parts:
            zs += np.array([height(x, t.xs, t.zs, 0.0) for x in xs])
        object.__setattr__(self, "tan_slope", float(sum(t.tan_slope for t in parts)))
        object.__setattr__(self, "xs", xs)
        object.__setattr__(self, "zs", zs)

    def to_dict(self) -> dict:
        return {"type": "composite", "parts": [t.to_dict() for t in self.parts]}

    def describe(self) -> str:
        return " + ".join(t.describe() for t in self.parts)


def from_dict(d: dict) -> Terrain:
    """Rebuild a terrain from `Terrain.to_dict()` output."""
    if not isinstance(d, dict) or "type" not in d:
        raise ParameterError("terrain", d, "must be a dict with a 'type' field")
    kind = d["type"]
    args = {k: v for k, v in d.items() if k != "type"}
    if kind == "flat":
        return Flat()
    if kind == "slope":
        return Slope(**args)
    if kind == "rough":
        return Rough(**args)
    if kind == "composite":
        return Composite(tuple(from_dict(p) for p in args.get("parts", [])))
    raise ParameterError("terrain.type", kind, "must be one of flat, slope, rough, composite")
