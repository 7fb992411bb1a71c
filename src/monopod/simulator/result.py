"""Simulation results: logged channels, events, per-stride summaries, save/load.

File format (``.npz``, read with ``allow_pickle=False``; format "monopod-result", version 3;
version 2 files, whose state lacks the interval clock ``tinterval``, are read too):
- ``log``: float64 (N, 29), one row per stored control tick (every tick, or every
  ``meta.log_decimation``-th at ``meta.log_rate_hz``) at the tick's start; columns are named
  in ``meta.columns``: t, q0..q4, qd0..qd4, u0..u1, ud0..ud1, tau0..tau1, lam_t, lam_n (contact
  force in the terrain frame), phase (0 flight / 1 stance), ke, pe, se0..se1 (spring
  energies), P0..P1 (motor power), Wpos0..Wpos1 (cumulative positive motor work), contact
  (0 flight, 1 stick, 2 slide);
- ``ev_t``, ``ev_kind`` (1 touch-down, 2 lift-off, 3 apex, 4 failure, 5 stick, 6 slide,
  7 impact of a sliding foot at a concave vertex), ``ev_z`` (state at the event, layout of
  ``meta.state_layout``), ``ev_info`` (contact x, y, normal x, y, impact loss or failure
  code, contact mode after the event: 0 flight, 1 stick, +-2 slide forward/backward);
- ``final_state``: the state at the end of the run;
- ``meta``: a JSON string: format, version, params, terrain, controller, control rate, log
  rate, duration, integrator options, failure reason and time, initial state, and
  ``tick_reductions`` (peak |tau|, limit violations, largest friction ratio over every tick,
  whatever the log rate).
All quantities are normalized (docs/units.md); `summary()` and the CLI report SI.
The complete description of the file is in ``docs/file-formats.md``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import terrain as terrain_mod
from ..errors import ParameterError
from ..io import atomic_write, describe_file
from ..params import RobotParams
from . import core
from .recorder import friction_ratio as _friction_ratio

FORMAT = "monopod-result"
VERSION = 4
# 2: the state without its last entry, the interval clock; 2, 3: the log without its last
# column, friction_ratio (rebuilt on reading as |lambda_t| / lambda_n in the logged frame:
# the same on a face, against the bisector at a wedged vertex as those versions reported it)
READABLE_VERSIONS = (2, 3, 4)
COLUMNS = core.COLUMNS
STATE_LAYOUT = core.STATE
FAILURES = {
    core.FAIL_NONE: "",
    # read by people (CLI, plots, summaries): words, not normalized units
    core.FAIL_LOW: "main body closer to the terrain than half the rest leg length",
    core.FAIL_PITCH: "|phi| > 90 deg",
    core.FAIL_SHORT: "leg shorter than half its rest length",
    core.FAIL_LONG: "leg longer than 1.5 times its rest length",
    core.FAIL_NONFINITE: "non-finite state",
    core.FAIL_INCONSISTENT: (
        "inconsistent contact: no contact mode is admissible (the foot is driven into the "
        "ground at zero normal force; Painleve's paradox of rigid contact, possible only "
        "for the pinned foot or a friction coefficient above the well-posed range)"
    ),
    core.FAIL_ZENO: "Zeno: more than 16 contact events in one control tick",
    core.FAIL_STEP: "integrator step size underflow",
    core.FAIL_SINGULAR: "singular mass matrix",
}
# numerical breakdowns, never physical falls
NUMERICAL_FAILURES = (core.FAIL_NONFINITE, core.FAIL_ZENO, core.FAIL_STEP, core.FAIL_SINGULAR)
EVENT_NAMES = {
    core.K_TOUCHDOWN: "touchdown",
    core.K_LIFTOFF: "liftoff",
    core.K_APEX: "apex",
    core.K_FAIL: "failure",
    core.K_STICK: "stick",
    core.K_SLIDE: "slide",
    core.K_IMPACT: "impact",
}
EVENT_CODES = {name: code for code, name in EVENT_NAMES.items()}  # the inverse: name -> code


__all__ = ["SimulationResult", "atomic_write", "COLUMNS", "EVENT_CODES", "EVENT_NAMES",
           "FAILURES"]


def _tidy(obj):
    """Floats to 12 significant digits (29.0 cm, not 28.999999999999996): conversion noise
    is not part of a run's identity."""
    if isinstance(obj, float):
        return float(f"{obj:.12g}")
    if isinstance(obj, dict):
        return {k: _tidy(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_tidy(v) for v in obj]
    return obj



def energy_account(model, z: np.ndarray) -> float:
    """The energy account of a state vector z (layout `core.STATE`, normalized): mechanical
    energy (kinetic + gravitational) + spring energies + what has left (impact losses,
    damper and friction dissipation) - net motor work. Constant along any run, to the
    integrator's tolerance; `model` is a `monopod.Monopod` of the run's parameters."""
    q, qd, u = z[core.IQ : core.IQ + 5], z[core.IQD : core.IQD + 5], z[core.IU : core.IU + 2]
    return float(model.energy(q, qd) + model.spring_energy(q, u).sum() + z[core.E_IMPACT]
                 + z[core.D_DAMP] + z[core.D_FRIC] - z[core.W_NET_A] - z[core.W_NET_L])


def stride_starts(ev_kind: np.ndarray, ev_t: np.ndarray, *, first: bool = True,
                  apex_seen: bool = False) -> tuple[np.ndarray, bool]:
    """The stride rule, for a whole run or a run read in pieces: indices of the events that
    start a stride (touch-downs that are no touch-and-go and follow an apex since the
    previous one counted; `first`: no stride started before these events, so the first
    such touch-down counts) and whether an apex has been seen since the last one counted
    (carried into the next piece)."""
    out = []
    n = ev_kind.size
    for k in range(n):
        kind = ev_kind[k]
        if kind == core.K_APEX:
            apex_seen = True
        elif kind == core.K_TOUCHDOWN:
            if k + 1 < n and ev_kind[k + 1] == core.K_LIFTOFF and ev_t[k + 1] == ev_t[k]:
                continue  # touch-and-go
            if first or apex_seen:
                out.append(k)
                first = False
                apex_seen = False
    return np.asarray(out, dtype=np.int64), apex_seen


def stride_touchdowns(ev_kind: np.ndarray, ev_t: np.ndarray) -> np.ndarray:
    """Indices of the events that start a stride (see `SimulationResult.strides`)."""
    return stride_starts(ev_kind, ev_t)[0]


@dataclass
class SimulationResult:
    """Everything one run logged. Arrays are views into `log` (normalized units)."""

    log: np.ndarray
    ev_t: np.ndarray
    ev_kind: np.ndarray
    ev_z: np.ndarray
    ev_info: np.ndarray
    final_state: np.ndarray
    params: RobotParams
    terrain: terrain_mod.Terrain
    meta: dict = field(default_factory=dict)
    # timing of the run that made it (not saved; None for a loaded result): the stepping's
    # wall seconds, compilation excluded, and the seconds numba spent compiling for it first
    wall_s: float | None = field(default=None, compare=False, repr=False)
    compile_s: float = field(default=0.0, compare=False, repr=False)

    # -- channels -----------------------------------------------------------------------------
    def _c(self, i, n=1):
        return self.log[:, i] if n == 1 else self.log[:, i : i + n]

    t = property(lambda s: s._c(core.C_T))
    q = property(lambda s: s._c(core.C_Q, 5))
    qd = property(lambda s: s._c(core.C_QD, 5))
    u = property(lambda s: s._c(core.C_U, 2))
    ud = property(lambda s: s._c(core.C_UD, 2))
    tau = property(lambda s: s._c(core.C_TAU, 2))
    lam = property(lambda s: s._c(core.C_LAM, 2))
    kinetic = property(lambda s: s._c(core.C_KE))
    potential = property(lambda s: s._c(core.C_PE))
    spring = property(lambda s: s._c(core.C_SE, 2))
    motor_power = property(lambda s: s._c(core.C_P, 2))
    positive_work = property(lambda s: s._c(core.C_WPOS, 2))

    @property
    def phase(self) -> np.ndarray:
        return self.log[:, core.C_PHASE].astype(np.int8)

    @property
    def contact(self) -> np.ndarray:
        """Contact mode per tick: 0 flight, 1 stick, 2 slide."""
        return self.log[:, core.C_CONTACT].astype(np.int8)

    @property
    def energy(self) -> np.ndarray:
        """Mechanical energy: kinetic + gravitational + springs."""
        return self.kinetic + self.potential + self.spring.sum(axis=1)

    @property
    def friction_ratio(self) -> np.ndarray:
        """The friction coefficient a no-slip foot needs, per stored tick, against the cone
        that applies: |lambda_t| / lambda_n on a face; at a concave vertex the foot is
        wedged in, the least mu for which the sum of both faces' cones holds the force
        (`contact.friction_need`). At most mu in stick, mu in slide.

        0 in flight (no contact force needs no friction), so `.max()`, `.mean()` and
        percentiles work directly; `stance_friction_ratio` gives the stance ticks alone, and
        `max_friction_ratio` the largest value over every tick of the run."""
        return self.log[:, core.C_FRIC]

    @property
    def stance_friction_ratio(self) -> np.ndarray:
        """`friction_ratio` on the stored stance ticks only (for means and histograms)."""
        return self.friction_ratio[self.phase == core.STANCE]

    @property
    def max_friction_ratio(self) -> float:
        """Largest finite `friction_ratio` over every control tick (0 without stance)."""
        red = self.meta.get("tick_reductions")
        if red is not None:
            return float(red["friction_ratio_max"])
        fr = self.friction_ratio
        fr = fr[np.isfinite(fr)]
        return float(fr.max()) if fr.size else 0.0

    def si(self) -> dict[str, np.ndarray]:
        """The main channels in SI units, keyed with their unit (for people and plots)."""
        u = self.params.units
        cm, deg = u.factor("length_cm"), u.factor("angle_deg")
        q, qd = self.q, self.qd
        return {
            "t [s]": self.t * u.time_s,
            "x [cm]": q[:, 0] * cm,
            "y [cm]": q[:, 1] * cm,
            "phi [deg]": q[:, 2] * deg,
            "alpha [deg]": q[:, 3] * deg,
            "l [cm]": q[:, 4] * cm,
            "x' [cm/s]": qd[:, 0] * u.factor("speed_cm"),
            "y' [cm/s]": qd[:, 1] * u.factor("speed_cm"),
            "tau_alpha [N m]": self.tau[:, 0] * u.torque_Nm,
            "tau_l [N]": self.tau[:, 1] * u.force_N,
            "lambda_t [N]": self.lam[:, 0] * u.force_N,
            "lambda_n [N]": self.lam[:, 1] * u.force_N,
            "energy [J]": self.energy * u.energy_J,
            "positive motor work [J]": self.positive_work.sum(axis=1) * u.energy_J,
            "motor power hip [W]": self.motor_power[:, 0] * u.factor("power"),
            "motor power leg [W]": self.motor_power[:, 1] * u.factor("power"),
        }

    # -- outcome ------------------------------------------------------------------------------
    @property
    def failure_code(self) -> int:
        return int(self.meta.get("failure_code", 0))

    @property
    def failed(self) -> bool:
        return self.failure_code != 0

    @property
    def failure_reason(self) -> str:
        return FAILURES.get(self.failure_code, "unknown")

    @property
    def failure_time(self) -> float | None:
        return self.meta.get("failure_time")

    @property
    def end_time(self) -> float:
        return float(self.meta["end_time"])

    def events(self, kind: str | None = None) -> list[dict]:
        """Events as dicts, optionally of one kind ("touchdown", "liftoff", "apex", "failure").

        Keys: ``t_s`` time [s]; ``t`` the same time, normalized (sqrt(l0/g)); ``kind``;
        ``z`` the state at the event (normalized, layout ``STATE_LAYOUT``); ``info``
        (normalized: contact point x, y, normal x, y, impact loss or failure code).
        """
        code = self._event_code(kind) if kind is not None else None
        ts = self.params.units.time_s
        out = []
        for k in range(self.ev_t.size):
            if code is None or int(self.ev_kind[k]) == code:
                out.append(
                    {
                        "t_s": float(self.ev_t[k]) * ts,
                        "t": float(self.ev_t[k]),
                        "kind": EVENT_NAMES[int(self.ev_kind[k])],
                        "z": self.ev_z[k],
                        "info": self.ev_info[k],
                    }
                )
        return out

    def event_times(self, kind: str, *, si: bool = False) -> np.ndarray:
        """Times of the events of one kind: normalized, or in seconds with ``si=True``."""
        t = self.ev_t[self.ev_kind == self._event_code(kind)]
        return t * self.params.units.time_s if si else t

    @staticmethod
    def _event_code(kind: str) -> int:
        if kind not in EVENT_CODES:
            raise ParameterError("kind", kind, f"must be one of {sorted(EVENT_CODES)}")
        return EVENT_CODES[kind]

    # -- strides ------------------------------------------------------------------------------
    def strides(self) -> dict[str, np.ndarray]:
        """Per-stride summaries, a stride running from one touch-down to the next.

        A touch-down whose impact leaves no compressive force (an immediate lift-off, a
        "touch-and-go") does not start a stride, nor does one that comes before the body
        has passed an apex since the last stride began (the foot landing again within a
        hop). Normalized: duration, distance (between the contact points), average speed,
        positive motor work (per joint and total), impact loss at the stride's touch-down,
        slip distance of the foot, COT.
        """
        td = stride_touchdowns(self.ev_kind, self.ev_t)
        n = max(td.size - 1, 0)
        a, b = td[:-1], td[1:]
        dur = self.ev_t[b] - self.ev_t[a]
        dist = self.ev_info[b, core.I_PCX] - self.ev_info[a, core.I_PCX]
        wpos = (
            self.ev_z[b][:, [core.W_POS_A, core.W_POS_L]]
            - self.ev_z[a][:, [core.W_POS_A, core.W_POS_L]]
        )
        w = wpos.sum(axis=1) if n else np.zeros(0)
        with np.errstate(divide="ignore", invalid="ignore"):
            speed = np.where(dur > 0, dist / dur, np.nan)
            cot = np.where(np.abs(dist) > 1e-12, w / np.abs(dist), np.nan)
        return {
            "t_start": self.ev_t[a],
            "duration": dur,
            "distance": dist,
            "speed": speed,
            "positive_work": w,
            "positive_work_joint": wpos.reshape(n, 2),
            "impact_loss": self.ev_info[a, core.I_LOSS],
            "slip": self.ev_z[b][:, core.SLIP] - self.ev_z[a][:, core.SLIP],
            "cot": cot,
        }

    def _tick_reductions(self) -> dict:
        """Peak |tau|, limit violations and largest friction ratio over every control tick:
        recorded by `simulate` at full rate; recomputed from the log for older files."""
        red = self.meta.get("tick_reductions")
        if red is not None:
            return red
        lim = self.params.tau_limits * (1 + 1e-12)
        tau = np.abs(self.tau)
        return {
            "tau_abs_max": list(tau.max(axis=0)) if tau.shape[0] else [0.0, 0.0],
            "limit_violations": [int(v) for v in (tau > lim).sum(axis=0)],
            "friction_ratio_max": self.max_friction_ratio,
        }

    def summary(self) -> dict:
        """A short SI report of the run; ``run`` identifies it (see `run_info`).

        Energies, strides and speeds come from the events and the integrated accounts, peak
        efforts and limit violations from every control tick: none depends on the log rate.
        """
        u = self.params.units
        s = self.strides()
        red = self._tick_reductions()
        tau_peak = red["tau_abs_max"]
        z0 = self.meta.get("initial_state")
        x0 = z0[0] if z0 is not None else (self.log[0, core.C_Q] if self.log.shape[0] else 0.0)
        x = self.final_state[0] - x0
        T = self.end_time
        return {
            "duration_s": T * u.time_s,
            "fell": self.failed,
            "failure": self.failure_reason,
            "failure_time_s": None if self.failure_time is None else self.failure_time * u.time_s,
            "strides": int(s["duration"].size),
            "touchdowns": int(np.sum(self.ev_kind == core.K_TOUCHDOWN)),
            "distance_cm": float(x * u.factor("length_cm")),
            "average_speed_cm_s": float(x / T * u.factor("speed_cm")) if T > 0 else 0.0,
            "energy_per_stride_J": float(np.mean(s["positive_work"]) * u.energy_J)
            if s["duration"].size
            else None,
            # over all strides: total positive work over total distance (m0 g = 1)
            "cot": float(s["positive_work"].sum() / np.abs(s["distance"]).sum())
            if np.abs(s["distance"]).sum() > 1e-12
            else None,
            "positive_motor_work_J": float(
                self.final_state[core.W_POS_A] + self.final_state[core.W_POS_L]
            )
            * u.energy_J,
            "joint_work_J": float(self.final_state[core.W_JOINT] * u.energy_J),
            "damper_dissipation_J": float(self.final_state[core.D_DAMP] * u.energy_J),
            "impact_loss_J": float(self.final_state[core.E_IMPACT] * u.energy_J),
            "friction_dissipation_J": float(self.final_state[core.D_FRIC] * u.energy_J),
            "friction": self.meta.get("friction"),
            "slip_distance_cm": float(self.final_state[core.SLIP] * u.factor("length_cm")),
            "time_sliding_s": float(self.final_state[core.T_SLIDE] * u.time_s),
            "peak_tau_hip_Nm": float(tau_peak[0] * u.torque_Nm),
            "peak_force_leg_N": float(tau_peak[1] * u.force_N),
            "limit_violations": {
                "hip": int(red["limit_violations"][0]),
                "leg": int(red["limit_violations"][1]),
            },
            "max_friction_ratio": float(red["friction_ratio_max"]),
            "landings_outside_cone_pct": self.landings_outside_cone_pct(),
            "run": self.run_info(),
        }

    def landing_slopes_deg(self) -> np.ndarray:
        """The slope of the ground face under every touch-down [deg], from the contact normal
        the event recorded (positive rising in +x; at a vertex, the bisector's)."""
        td = self.ev_kind == core.K_TOUCHDOWN
        nx, ny = self.ev_info[td, core.I_NX], self.ev_info[td, core.I_NY]
        return np.degrees(np.arctan2(-nx, ny))

    def landings_outside_cone_pct(self) -> float | None:
        """Share of touch-downs on a face steeper than the friction cone's half-angle atan(mu)
        [%]: there a vertical load cannot be held without sliding. 0 for the pinned foot
        (mu = inf); None without touch-downs."""
        slopes = self.landing_slopes_deg()
        if slopes.size == 0:
            return None
        mu = self.meta.get("friction")  # a number, "inf" or None: the pinned foot
        mu = np.inf if mu is None else float(mu)
        if not np.isfinite(mu):
            return 0.0
        return float(100.0 * np.mean(np.abs(slopes) > np.degrees(np.arctan(mu))))

    def run_info(self) -> dict:
        """What identifies the run, in SI: package version, robot (name, physics hash, mass,
        leg length, actuator limits), terrain, controller and its target, friction, initial
        state, requested duration, control and log rates, integrator tolerances."""
        from .. import __version__
        from ..describe import controller_si, terrain_si

        u = self.params.units
        m = self.meta
        cm, deg, v = u.factor("length_cm"), u.factor("angle_deg"), u.factor("speed_cm")
        z0 = m.get("initial_state")
        init = None
        if z0 is not None:
            init = {"x_cm": z0[0] * cm, "y_cm": z0[1] * cm, "pitch_deg": z0[2] * deg,
                    "hip_deg": z0[3] * deg, "leg_cm": z0[4] * cm, "speed_cm_s": z0[5] * v,
                    "vertical_speed_cm_s": z0[6] * v}
        p = self.params
        return _tidy({
            "monopod_version": m.get("monopod_version", __version__),
            "robot": {
                "params": p.name,
                "physics_hash": p.physics_hash(),
                "mass_kg": u.m0_kg,
                "leg_rest_length_cm": p.l0 * cm,
                "hip_torque_limit_Nm": p.tau_alpha_max_Nm,
                "leg_force_limit_N": p.tau_l_max_N,
            },
            "terrain": terrain_si(self.terrain, u),
            "controller": controller_si(m.get("controller", {}), u),
            "friction": m.get("friction"),  # None: no slip limit
            "saturate": m.get("saturate"),
            "initial_state": init,
            "duration_requested_s": m["duration"] * u.time_s if "duration" in m else None,
            "control_rate_hz": m.get("control_rate_hz"),
            "log_rate_hz": m.get("log_rate_hz", m.get("control_rate_hz")),
            "rtol": m.get("rtol"),
            "atol": m.get("atol"),
        })

    def window(self, start_s: float = 0.0, end_s: float | None = None) -> SimulationResult:
        """The stored rows with start_s <= t <= end_s [s] (views, no copy); events and
        accounts are those of the whole run."""
        ts = self.params.units.time_s
        t = self.log[:, core.C_T] * ts
        a = int(np.searchsorted(t, start_s - 1e-12, side="left"))
        b = t.size if end_s is None else int(np.searchsorted(t, end_s + 1e-12, side="right"))
        return SimulationResult(
            log=self.log[a:b], ev_t=self.ev_t, ev_kind=self.ev_kind, ev_z=self.ev_z,
            ev_info=self.ev_info, final_state=self.final_state, params=self.params,
            terrain=self.terrain, meta=self.meta,
        )

    # -- persistence --------------------------------------------------------------------------
    def save(self, path) -> Path:
        """Write the result atomically as ``.npz`` (see the module docstring)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise ParameterError("path", str(path), "must end in .npz")
        meta = dict(self.meta)
        meta.update(
            format=FORMAT,
            version=VERSION,
            columns=COLUMNS,
            state_layout=STATE_LAYOUT,
            params=self.params.to_dict(),
            terrain=self.terrain.to_dict(),
        )

        def write(tmp):
            with open(tmp, "wb") as f:
                np.savez_compressed(
                    f,
                    log=self.log,
                    ev_t=self.ev_t,
                    ev_kind=self.ev_kind,
                    ev_z=self.ev_z,
                    ev_info=self.ev_info,
                    final_state=self.final_state,
                    meta=np.array(json.dumps(meta, default=float)),
                )

        atomic_write(path, write)
        return path

    @classmethod
    def load(cls, path) -> SimulationResult:
        path = Path(path)
        arrays, meta = _read_result_file(path)
        meta = _upgraded(meta, arrays)
        _check_contents(meta, arrays)
        return cls(
            log=arrays["log"],
            ev_t=arrays["ev_t"],
            ev_kind=arrays["ev_kind"],
            ev_z=arrays["ev_z"],
            ev_info=arrays["ev_info"],
            final_state=arrays["final_state"],
            params=RobotParams.from_dict(meta["params"]),
            terrain=terrain_mod.from_dict(meta["terrain"]),
            meta=meta,
        )

    @property
    def nbytes(self) -> int:
        return sum(
            a.nbytes
            for a in (self.log, self.ev_t, self.ev_kind, self.ev_z, self.ev_info, self.final_state)
        )


def _read_result_file(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and the meta of a result file, or one error saying what the file is."""
    expected = f"a {FORMAT} .npz file written by `monopod simulate`"
    if not path.is_file():
        raise ParameterError("result", str(path),
                             f"must be {expected}; this path is {describe_file(path)}")
    try:
        with np.load(path, allow_pickle=False) as d:
            if not hasattr(d, "files"):
                raise ValueError("a bare array")
            arrays = {k: d[k] for k in d.files}
    except Exception:  # numpy's own message (allow_pickle advice) would mislead here
        raise ParameterError("result", str(path),
                             f"must be {expected}; this file is {describe_file(path)}"
                             ) from None
    if "meta" not in arrays:
        held = ", ".join(sorted(arrays)[:6]) or "nothing"
        raise ParameterError("result", str(path), f"must be {expected}; this .npz archive "
                             f"is not one (no 'meta' entry; it holds {held})")
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except ValueError:
        raise ParameterError("meta", "<unparsable>", "must be a JSON object") from None
    if not isinstance(meta, dict):
        raise ParameterError("meta", type(meta).__name__, "must be a JSON object")
    if meta.get("format") != FORMAT:
        what = ("a monopod gait file (load it with monopod.gaits.load_gait, or "
                "`monopod gait show`)" if meta.get("format") == "monopod-gait"
                else f"of format {meta.get('format')!r}")
        raise ParameterError("format", meta.get("format"),
                             f"must be {FORMAT!r} (a result written by `monopod "
                             f"simulate`): {path} is {what}, not a result")
    return arrays, meta


def _upgraded(meta: dict, arrays: dict[str, np.ndarray]) -> dict:
    """The meta of a file of an older readable version, its arrays brought to this one's
    layout in place (version 2: a state one entry shorter; 3: a log without the
    friction-ratio column)."""
    if meta.get("version") not in READABLE_VERSIONS:
        raise ParameterError("version", meta.get("version"),
                             f"must be one of {list(READABLE_VERSIONS)}")
    if meta["version"] == 2:
        for key in ("ev_z", "final_state"):
            a = arrays.get(key)
            if a is not None and a.ndim in (1, 2) and a.shape[-1] == core.NZ - 1:
                arrays[key] = np.concatenate([a, np.zeros(a.shape[:-1] + (1,))], axis=-1)
        meta = {**meta, "version": 3, "state_layout": list(STATE_LAYOUT)}
    if meta["version"] == 3:
        log = arrays.get("log")
        if log is not None and log.ndim == 2 and log.shape[1] == core.NCOL - 1:
            fr = _friction_ratio(log[:, core.C_LAM : core.C_LAM + 2], log[:, core.C_PHASE])
            arrays["log"] = np.concatenate([log, fr[:, None]], axis=1)
        meta = {**meta, "version": VERSION, "columns": list(COLUMNS)}
    return meta


def _check_contents(meta: dict, arrays: dict[str, np.ndarray]) -> None:
    """Every entry a result needs, of the shape and kind it must have."""
    for key in ("params", "terrain", "end_time", "failure_code"):
        if key not in meta:
            raise ParameterError(f"meta.{key}", None, "must be present")
    missing = {"log", "ev_t", "ev_kind", "ev_z", "ev_info", "final_state"} - set(arrays)
    if missing:
        raise ParameterError("arrays", sorted(missing), "are missing from the result file")
    n_ev = arrays["ev_t"].shape[0] if arrays["ev_t"].ndim == 1 else -1
    shapes = {
        "log": (arrays["log"].shape[0] if arrays["log"].ndim == 2 else -1, core.NCOL),
        "ev_t": (n_ev,), "ev_kind": (n_ev,), "ev_z": (n_ev, core.NZ),
        "ev_info": (n_ev, core.N_EV_INFO),
        "final_state": (core.NZ,),
    }
    for key, want in shapes.items():
        a = arrays[key]
        if a.shape != want or -1 in want or a.dtype.kind not in "fi":
            raise ParameterError(key, a.shape, f"must be a numeric array of shape {want}")
    if not set(np.unique(arrays["ev_kind"])) <= set(EVENT_NAMES):
        raise ParameterError("ev_kind", sorted(set(np.unique(arrays["ev_kind"]))),
                             f"must hold event codes {sorted(EVENT_NAMES)}")
    if meta["failure_code"] not in FAILURES:
        raise ParameterError("meta.failure_code", meta["failure_code"],
                             f"must be one of {sorted(FAILURES)}")
    for key, build in (("params", RobotParams.from_dict), ("terrain", terrain_mod.from_dict)):
        try:
            build(meta[key])
        except ParameterError:
            raise
        except (TypeError, ValueError, AttributeError) as e:
            raise ParameterError(f"meta.{key}", "<invalid>", f"must describe a {key} ({e})"
                                 ) from None
