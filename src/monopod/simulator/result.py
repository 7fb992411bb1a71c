"""Simulation results: logged channels, events, per-stride summaries, save/load.

File format (``.npz``, read with ``allow_pickle=False``; format "monopod-result", version 1):
- ``log``: float64 (N, 29), one row per control tick at the tick's start; columns are named
  in ``meta.columns``: t, q0..q4, qd0..qd4, u0..u1, ud0..ud1, tau0..tau1, lam_t, lam_n (contact
  force in the terrain frame), phase (0 flight / 1 stance), ke, pe, se0..se1 (spring
  energies), P0..P1 (motor power), Wpos0..Wpos1 (cumulative positive motor work), contact
  (0 flight, 1 stick, 2 slide);
- ``ev_t``, ``ev_kind`` (1 touch-down, 2 lift-off, 3 apex, 4 failure, 5 stick, 6 slide,
  7 impact of a sliding foot at a concave vertex), ``ev_z`` (state at the event, layout of
  ``meta.state_layout``), ``ev_info`` (contact x, y, normal x, y, impact loss or failure
  code, contact mode after the event: 0 flight, 1 stick, +-2 slide forward/backward);
- ``final_state``: the state at the end of the run;
- ``meta``: a JSON string: format, version, params, terrain, controller, control rate,
  duration, integrator options, failure reason and time.
All quantities are normalized (SPEC section 2); `summary()` and the CLI report SI.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import terrain as terrain_mod
from ..errors import MonopodError, ParameterError
from ..params import RobotParams
from . import core

FORMAT = "monopod-result"
VERSION = 2
COLUMNS = core.COLUMNS
STATE_LAYOUT = core.STATE
FAILURES = {
    core.FAIL_NONE: "",
    core.FAIL_LOW: "main body less than 0.5 l0 above the terrain",
    core.FAIL_PITCH: "|phi| > 90 deg",
    core.FAIL_SHORT: "leg shorter than 0.5 l0",
    core.FAIL_LONG: "leg longer than 1.5 l0",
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


def atomic_write(path: Path, write) -> None:
    """Write through a temporary file in the target folder, then rename: never half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.tmp-", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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
        """|lambda_t| / lambda_n per tick (NaN in flight): the friction a no-slip foot needs."""
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.abs(self.lam[:, 0]) / self.lam[:, 1]
        return np.where(self.phase == core.STANCE, r, np.nan)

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
        """Events as dicts (time, kind, state, info); optionally of one kind."""
        out = []
        for k in range(self.ev_t.size):
            name = EVENT_NAMES[int(self.ev_kind[k])]
            if kind is None or name == kind:
                out.append(
                    {
                        "t": float(self.ev_t[k]),
                        "kind": name,
                        "z": self.ev_z[k],
                        "info": self.ev_info[k],
                    }
                )
        return out

    def event_times(self, kind: str) -> np.ndarray:
        code = {v: k for k, v in EVENT_NAMES.items()}[kind]
        return self.ev_t[self.ev_kind == code]

    # -- strides ------------------------------------------------------------------------------
    def strides(self) -> dict[str, np.ndarray]:
        """Per-stride summaries, a stride running from one touch-down to the next.

        A touch-down whose impact leaves no compressive force (an immediate lift-off, a
        "touch-and-go") does not start a stride. Normalized: duration, distance (between the
        contact points), average speed, positive motor work (per joint and total), impact loss
        at the stride's touch-down, slip distance of the foot, COT.
        """
        td = np.flatnonzero(self.ev_kind == core.K_TOUCHDOWN)
        # a touch-and-go (lift-off at the impact instant) does not start a stride
        nxt = np.minimum(td + 1, self.ev_kind.size - 1)
        tag = (
            (self.ev_kind[nxt] == core.K_LIFTOFF) & (self.ev_t[nxt] == self.ev_t[td]) & (nxt != td)
        )
        td = td[~tag]
        n = max(td.size - 1, 0)
        a, b = td[:-1], td[1:]
        dur = self.ev_t[b] - self.ev_t[a]
        dist = self.ev_info[b, 0] - self.ev_info[a, 0]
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
            "impact_loss": self.ev_info[a, 4],
            "slip": self.ev_z[b][:, core.SLIP] - self.ev_z[a][:, core.SLIP],
            "cot": cot,
        }

    def summary(self) -> dict:
        """A short SI report of the run."""
        u = self.params.units
        s = self.strides()
        tau_peak = np.abs(self.tau).max(axis=0) if self.log.shape[0] else np.zeros(2)
        lim = self.params.tau_limits
        fr = self.friction_ratio
        fr = fr[np.isfinite(fr)]
        x = self.final_state[0] - (self.log[0, core.C_Q] if self.log.shape[0] else 0.0)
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
            "peak_tau_hip_Nm": float(tau_peak[0] * u.energy_J),
            "peak_force_leg_N": float(tau_peak[1] * u.force_N),
            "limit_violations": {
                "hip": int(np.sum(np.abs(self.tau[:, 0]) > lim[0] * (1 + 1e-12))),
                "leg": int(np.sum(np.abs(self.tau[:, 1]) > lim[1] * (1 + 1e-12))),
            },
            "max_friction_ratio": float(fr.max()) if fr.size else 0.0,
        }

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
        if not path.is_file():
            raise ParameterError("result", str(path), "must be an existing .npz result file")
        try:
            with np.load(path, allow_pickle=False) as d:
                arrays = {k: d[k] for k in d.files}
            meta = json.loads(str(arrays.pop("meta")))
        except Exception as e:  # noqa: BLE001 - any decoding failure means a bad file
            raise MonopodError(f"{path}: not a readable monopod result ({e})") from None
        if not isinstance(meta, dict):
            raise ParameterError("meta", type(meta).__name__, "must be a JSON object")
        if meta.get("format") != FORMAT:
            raise ParameterError("format", meta.get("format"), f"must be {FORMAT!r}")
        if meta.get("version") != VERSION:
            raise ParameterError("version", meta.get("version"), f"must be {VERSION}")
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
