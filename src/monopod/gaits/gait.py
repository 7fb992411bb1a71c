"""The `Gait`: one periodic stride of the hybrid monopod, and its versioned file format.

A stride starts at lift-off and runs flight -> touch-down (plastic impact) -> stance ->
lift-off, so `phases` is ordered ("flight", "stance"); stride time t runs from 0 (lift-off) to
`period`. Each phase holds the samples of a Hermite-Simpson collocation: the nodes and the
interval midpoints, 2N+1 equally spaced points per phase with N intervals. The flight
samples end with the pre-impact velocity, the stance samples start with the post-impact one.

File format (``FORMAT``, version ``FORMAT_VERSION``): a NumPy ``.npz`` archive readable with
``allow_pickle=False`` holding

* ``meta``: a 0-d unicode array with a JSON object: ``format``, ``format_version``, ``params``
  (``RobotParams.to_dict()``), ``physics_hash``, ``speed``, ``period``, ``durations``
  (phase -> duration), ``phases`` (phase names in stride order), ``start_event``,
  ``objective``, ``cost`` (see `Gait.cost`), ``info`` (solver report, free-form);
* for every phase P and every channel C in ``CHANNELS``: ``P.C``, float64 of shape
  (n,) for ``t`` and (n, k) otherwise: q, qd, qdd (k = 5), u, ud, tau (k = 2, [hip, leg]),
  lam (k = 2, contact force on the foot in world coordinates; zero in flight).

All values are normalized (m0 = l0 = g = 1); the SI conversion is in ``params["units"]``.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..io import atomic_write, describe_file
from ..params import RobotParams

FORMAT = "monopod-gait"
FORMAT_VERSION = 1
PHASES = ("flight", "stance")
CHANNELS: dict[str, int] = {
    "t": 0, "q": 5, "qd": 5, "qdd": 5, "u": 2, "ud": 2, "tau": 2, "lam": 2,
}
_META_REQUIRED: dict[str, type | tuple[type, ...]] = {
    "format": str,
    "format_version": int,
    "params": dict,
    "physics_hash": str,
    "speed": (int, float),
    "period": (int, float),
    "durations": dict,
    "phases": list,
    "start_event": str,
    "objective": str,
    "cost": dict,
    "info": dict,
}


class GaitFileError(ParameterError):
    """A gait file is malformed, of another format version, or made for other parameters."""


@dataclass(frozen=True)
class PhaseSamples:
    """Samples of one phase (Hermite-Simpson nodes and midpoints, stride time t)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    u: np.ndarray
    ud: np.ndarray
    tau: np.ndarray
    lam: np.ndarray

    @property
    def n_intervals(self) -> int:
        return (len(self.t) - 1) // 2

    def channel(self, name: str) -> np.ndarray:
        return getattr(self, name)


@dataclass
class Gait:
    """A periodic stride; see the module docstring for the conventions."""

    params: dict[str, Any]
    physics_hash: str
    speed: float
    period: float
    durations: dict[str, float]
    phases: dict[str, PhaseSamples]
    objective: str = "energy"
    start_event: str = "lift-off"
    cost: dict[str, float] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    # -- derived quantities -----------------------------------------------------------------
    @property
    def robot_params(self) -> RobotParams:
        return RobotParams.from_dict(self.params)

    @property
    def distance(self) -> float:
        """Forward distance per stride (normalized)."""
        return self.speed * self.period

    @property
    def speed_cm_s(self) -> float:
        return self.speed * self.robot_params.units.factor("speed_cm")

    @property
    def work_positive(self) -> float:
        """Positive motor work per stride, normalized (m0 g l0)."""
        return self.cost["work_positive"]

    @property
    def work_positive_J(self) -> float:
        return self.work_positive * self.robot_params.units.factor("energy")

    @property
    def cot(self) -> float:
        """Cost of transport W+ / (m0 g distance); inf when hopping in place."""
        return self.work_positive / self.distance if self.distance > 0 else math.inf

    def phase_of(self, t: float) -> str:
        """Phase at stride time t in [0, period): flight on [0, T_f), stance after."""
        return "flight" if (t % self.period) < self.durations["flight"] else "stance"

    def state(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, q') at stride time t, periodic (x advances by `distance` per stride).

        Cubic Hermite interpolation on each collocation interval (the Hermite-Simpson
        polynomial); at t = T_f exactly the post-impact velocity is returned.
        """
        return _interp(self, t, "state")

    def motor(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, u') at stride time t; alias of `gait_motor_command`."""
        return _interp(self, t, "motor")


def gait_motor_command(gait: Gait, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Motor positions u and velocities u' of `gait` at stride time t (periodic, flight first).

    u' is the collocation's piecewise-quadratic control (quadratic through node, midpoint and
    node of each interval) and u its exact integral, so u and u' are consistent and u' is
    continuous across phases (the optimizer constrains it). Shapes: (2,) for a scalar t,
    (len(t), 2) for an array.
    """
    return _interp(gait, t, "motor")


def _interp(gait: Gait, t, what: str) -> tuple[np.ndarray, np.ndarray]:
    scalar = np.ndim(t) == 0
    ts = np.atleast_1d(np.asarray(t, dtype=float))
    T = gait.period
    k_stride = np.floor(ts / T)
    tl = ts - k_stride * T
    tf = gait.durations["flight"]
    na, nb = (5, 5) if what == "state" else (2, 2)
    a_out = np.empty((len(ts), na))
    b_out = np.empty((len(ts), nb))
    for name in PHASES:
        ph = gait.phases[name]
        sel = tl < tf if name == "flight" else tl >= tf
        if not np.any(sel):
            continue
        n = ph.n_intervals
        t0, t1 = ph.t[0], ph.t[-1]
        h = (t1 - t0) / n
        k = np.clip(np.floor((tl[sel] - t0) / h).astype(int), 0, n - 1)
        s = (tl[sel] - t0 - k * h) / h
        i0, im, i1 = 2 * k, 2 * k + 1, 2 * k + 2
        if what == "state":
            a_out[sel] = _hermite(ph.q[i0], ph.qd[i0], ph.q[i1], ph.qd[i1], s, h)
            b_out[sel] = _hermite(ph.qd[i0], ph.qdd[i0], ph.qd[i1], ph.qdd[i1], s, h)
        else:
            a_out[sel] = _hermite(ph.u[i0], ph.ud[i0], ph.u[i1], ph.ud[i1], s, h)
            b_out[sel] = _quadratic(ph.ud[i0], ph.ud[im], ph.ud[i1], s)
    if what == "state":
        a_out[:, 0] += k_stride * gait.distance
    if scalar:
        return a_out[0], b_out[0]
    return a_out, b_out


def _hermite(y0, d0, y1, d1, s, h):
    s = s[:, None]
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    return h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1


def _quadratic(y0, ym, y1, s):
    s = s[:, None]
    return 2 * (s - 0.5) * (s - 1) * y0 - 4 * s * (s - 1) * ym + 2 * s * (s - 0.5) * y1


# -- files ----------------------------------------------------------------------------------
def save_gait(gait: Gait, path: str | os.PathLike) -> Path:
    """Write `gait` to `path` (.npz) atomically: temp file in the same directory, then
    os.replace, so a reader never sees a half-written file."""
    path = Path(path)
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "params": gait.params,
        "physics_hash": gait.physics_hash,
        "speed": float(gait.speed),
        "period": float(gait.period),
        "durations": {k: float(v) for k, v in gait.durations.items()},
        "phases": list(PHASES),
        "start_event": gait.start_event,
        "objective": gait.objective,
        # strict JSON: a non-finite cost (COT when hopping in place) is stored as null
        "cost": {k: (float(v) if math.isfinite(v) else None) for k, v in gait.cost.items()},
        "info": gait.info,
    }
    arrays: dict[str, np.ndarray] = {
        "meta": np.array(json.dumps(meta, sort_keys=True, allow_nan=False))
    }
    for name in PHASES:
        for ch in CHANNELS:
            arrays[f"{name}.{ch}"] = np.ascontiguousarray(
                getattr(gait.phases[name], ch), dtype=np.float64
            )
    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)

    atomic_write(path, write)  # the usual permissions (umask), never half a file
    return path


def load_gait(path: str | os.PathLike, params: RobotParams | None = None) -> Gait:
    """Read a gait file; with `params`, also require that it was made for those parameters.

    Raises GaitFileError (a ParameterError: `.field`, `.value`, `.allowed`) naming the first
    offending field: an unreadable or malformed file, another format or format version, a
    missing or mis-shaped array, non-finite samples, or a physics hash that does not match.
    """
    path = Path(path)

    def bad(fld: str, value: object, allowed: str) -> GaitFileError:
        return GaitFileError(fld, value, f"{allowed} (gait file {path})")

    try:
        npz = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise bad("path", str(path), "must be an existing gait file") from None
    except Exception:  # zipfile/pickle/ValueError: numpy's message would mislead here
        raise bad("path", str(path), f"must be a {FORMAT} .npz archive; this file is "
                  f"{describe_file(path)}") from None
    if not hasattr(npz, "files"):  # a bare .npy array under an .npz name
        raise bad("path", str(path), f"must be a {FORMAT} .npz archive, not a bare array")
    if "meta" not in npz.files:  # an archive, but not one of ours: say so, not "meta"
        held = ", ".join(sorted(npz.files)[:6]) or "nothing"
        npz.close()
        raise bad("path", str(path), f"must be a {FORMAT} .npz archive; this .npz archive is "
                  f"not one (no 'meta' entry; it holds {held})")
    try:
        with npz:
            return _read_gait(npz, params, bad)
    except GaitFileError:
        raise
    except Exception as exc:  # corrupt member, object arrays, bad CRC: unreadable content
        raise bad("path", str(path), f"must be a readable {FORMAT} archive ({exc})") from None


def _read_gait(npz, params: RobotParams | None, bad) -> Gait:
    """The checks of `load_gait` on an open archive."""
    try:
        meta = json.loads(str(npz["meta"][()]))
    except Exception:
        raise bad("meta", "<unparsable>", "must be a JSON object") from None
    if not isinstance(meta, dict):
        raise bad("meta", type(meta).__name__, "must be a JSON object")
    if meta.get("format") != FORMAT:  # say what the file is before checking its fields
        what = ("a monopod simulation result (written by `monopod simulate`)"
                if meta.get("format") == "monopod-result" else f"of format {meta.get('format')!r}")
        raise bad("format", meta.get("format"), f"must be {FORMAT!r}: this file is {what}, "
                  "not a gait (gaits are written by `monopod gait optimize --out`)")
    for key, typ in _META_REQUIRED.items():
        if key not in meta:
            raise bad(key, None, "must be present in the metadata")
        if not isinstance(meta[key], typ) or isinstance(meta[key], bool):
            raise bad(key, meta[key], f"must be of type {typ}")
    if meta["format"] != FORMAT:
        raise bad("format", meta["format"], f"must be {FORMAT!r}")
    if meta["format_version"] != FORMAT_VERSION:
        raise bad("format_version", meta["format_version"],
                  f"must be {FORMAT_VERSION} (this version of monopod)")
    if tuple(meta["phases"]) != PHASES:
        raise bad("phases", meta["phases"], f"must be {list(PHASES)}")
    try:
        stored_params = RobotParams.from_dict(meta["params"])
    except ParameterError as exc:
        raise bad(f"params.{exc.field}", exc.value, exc.allowed) from None
    except TypeError as exc:
        raise bad("params", "<invalid>", f"must be a RobotParams dict ({exc})") from None
    if stored_params.physics_hash() != meta["physics_hash"]:
        raise bad("physics_hash", meta["physics_hash"],
                  f"must match the stored params ({stored_params.physics_hash()})")
    if params is not None and params.physics_hash() != meta["physics_hash"]:
        raise bad("physics_hash", meta["physics_hash"],
                  f"must be {params.physics_hash()} (gait made for other robot parameters)")
    for key in ("speed", "period"):
        if not math.isfinite(meta[key]) or meta[key] < 0 or (key == "period"
                                                             and meta[key] == 0):
            raise bad(key, meta[key], "must be finite and positive")
    phases: dict[str, PhaseSamples] = {}
    for name in PHASES:
        d = meta["durations"].get(name)
        if not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0:
            raise bad(f"durations.{name}", d, "must be a positive number")
        chans: dict[str, np.ndarray] = {}
        n = None
        for ch, k in CHANNELS.items():
            key = f"{name}.{ch}"
            if key not in npz.files:
                raise bad(key, None, "must be present")
            a = npz[key]
            if a.dtype != np.float64:
                raise bad(key, str(a.dtype), "must be float64")
            n = a.shape[0] if n is None and a.ndim >= 1 else n
            want = (n,) if k == 0 else (n, k)
            if a.shape != want or n is None or n < 3 or n % 2 == 0:
                raise bad(key, a.shape, f"must have shape {want} with an odd n >= 3")
            if not np.all(np.isfinite(a)):
                raise bad(key, "non-finite", "must be finite")
            chans[ch] = a
        tt = chans["t"]
        if np.any(np.diff(tt) <= 0) or abs((tt[-1] - tt[0]) - d) > 1e-9 * max(1.0, d):
            raise bad(f"{name}.t", f"[{tt[0]}, {tt[-1]}]",
                      f"must increase strictly and span durations.{name} = {d}")
        phases[name] = PhaseSamples(**chans)
    if abs(sum(meta["durations"][p] for p in PHASES) - meta["period"]) > 1e-9:
        raise bad("period", meta["period"], "must equal the sum of the phase durations")
    # the samples must sit where the phases are: flight from 0, stance from its end
    t_f = meta["durations"][PHASES[0]]
    for name, t0 in ((PHASES[0], 0.0), (PHASES[1], t_f)):
        tt = phases[name].t
        if abs(tt[0] - t0) > 1e-9 * max(1.0, t_f) or np.ptp(np.diff(tt)) > 1e-9 * max(1.0, t_f):
            raise bad(f"{name}.t", f"[{tt[0]}, {tt[-1]}]",
                      f"must start at {t0:.9g} and be evenly spaced")
    t_apex = meta["info"].get("t_apex") if isinstance(meta["info"], dict) else None
    if not isinstance(t_apex, (int, float)) or not 0.0 <= t_apex < t_f:
        raise bad("info.t_apex", t_apex, f"must be a number in [0, {t_f:.9g})")
    if not isinstance(meta["cost"], dict) or "work_positive" not in meta["cost"]:
        raise bad("cost.work_positive", None, "must be present")
    return Gait(
        params=meta["params"],
        physics_hash=meta["physics_hash"],
        speed=float(meta["speed"]),
        period=float(meta["period"]),
        durations={p: float(meta["durations"][p]) for p in PHASES},
        phases=phases,
        objective=meta["objective"],
        start_event=meta["start_event"],
        cost={k: (math.inf if v is None else v) for k, v in meta["cost"].items()},
        info=meta["info"],
    )
