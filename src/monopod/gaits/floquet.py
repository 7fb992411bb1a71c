"""Floquet stability of periodic hopping through the one-stride Poincaré map (docs/gaits.md).

Poincaré section: the flight apex, where the vertical velocity of the *total* centre of mass
vanishes (v_y,com = 0, going from up to down). The simulator records an "apex" event
exactly there, so one map evaluation is: start a simulation at an apex state, run through
touch-down, stance and lift-off, and read the state at the next apex event.

Reduced coordinates on the section (`ApexSection`), normalized units:

    r = [y, phi, alpha, l, x', phi', alpha', l']          (+ [u_alpha, u_l], see below)

* x is dropped: on flat ground the dynamics do not depend on it (translation symmetry; it
  would only add a multiplier exactly 1). A section keeps a fixed x for the start states.
* y' is dropped because the section fixes it: v_y,com = y' + c(phi, alpha, l) . (phi',
  alpha', l') (every body translates with the hip, so y' enters with coefficient exactly
  1), hence y' = -c . (phi', alpha', l') is determined by the other coordinates. A start
  state built from r always lies on the section, and the return state is reduced by
  dropping y' (its section residual is the event location error, ~1e-12).
* motor positions u: with a motor-level controller (the open-loop replay) the controller
  *sets* u at every control tick, so u is not a state of the closed system and is left out
  (it would only add multipliers exactly 0). With a force-level controller (ideal SEA force
  loop) u integrates u' and is a true state: `include_motors=True` adds it. The default
  follows the controller's mode.

The map is autonomous only if the controller restarts in the same way at every apex:
`controller_factory()` is called once per map evaluation and must return a controller in
its initial internal state, synchronized to the apex (a CompiledController's `state` is
copied by the simulator for every run; a PythonController with memory must be built fresh).
For the open-loop gait (`gait_floquet`) that controller is the motor-level replay started at
the gait's apex phase t_apex: the motor program is re-synchronized at every apex (the
classical framework of the paper's ref. [1], where the stride clock restarts at the
section), not a free-running clock. The control ticks restart at the apex as well, so the
sampled-data map is smooth in the start state.

Monodromy: central finite differences, column i = (P(r + h e_i) - P(r - h e_i)) / (2 h)
with one absolute step h for all coordinates (they are all O(0.01..1) in normalized units).
The default h = 1e-5 with the simulator at rtol = 1e-11, atol = 1e-12: the truncation error
is O(h^2) and the integrator noise O(tol / h). `step_study` compares the multipliers between
steps; measured on the library gaits at 3.2 and 14.5 cm/s, the largest change of a
multiplier is 2.9e-7 and 7.5e-7 from h = 1e-4 to 1e-5, and 2.4e-8 and 7.6e-9 from 1e-5 to
1e-6 (so h = 1e-5 is good to ~1e-7); rtol 1e-9 instead of 1e-11 changes them by < 1e-9.
The eigenvalues of the monodromy are the Floquet multipliers; the orbit is (linearly,
asymptotically) stable iff all |lambda| < 1. The eigenvector of the largest |lambda| is
reported with the coordinate of its largest component (in normalized units, so the name
depends on that scaling; `direction_weights` gives every share), e.g. "phi" or "x'".

Structural multipliers (exact, checked by the tests): the plastic impact annihilates the two
foot velocities and the lift-off guard removes one more dimension of the post-impact set,
so the monodromy has rank <= 5 for a time-invariant controller (3 multipliers 0) and <= 6
for the apex-synchronized open-loop replay, whose clock adds the touch-down time (2 zeros).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import MonopodError, ParameterError, check_range
from ..model import Monopod
from ..params import RobotParams

POSITION_NAMES = ("y", "phi", "alpha", "l")
VELOCITY_NAMES = ("x'", "phi'", "alpha'", "l'")
MOTOR_NAMES = ("u_alpha", "u_l")
_IDX_Q = (1, 2, 3, 4)  # in q = [x, y, phi, alpha, l]
_IDX_QD = (0, 2, 3, 4)  # in q' (y' fixed by the section)
DEFAULT_STEP = 1e-5
DEFAULT_RTOL = 1e-11
DEFAULT_ATOL = 1e-12


class PoincareMapError(MonopodError):
    """A map evaluation did not reach the next apex (a fall, or no stride in the window)."""


# -- the section ----------------------------------------------------------------------------
@dataclass(frozen=True)
class ApexSection:
    """Reduced coordinates on the apex section (see the module docstring).

    `x` is the hip's horizontal position of every start state; `u` the motor positions of
    the start states when they are not coordinates (`include_motors=False`)."""

    params: RobotParams
    include_motors: bool = False
    x: float = 0.0
    u: tuple[float, float] = (0.0, 0.0)

    @property
    def names(self) -> tuple[str, ...]:
        return POSITION_NAMES + VELOCITY_NAMES + (MOTOR_NAMES if self.include_motors else ())

    @property
    def dim(self) -> int:
        return len(self.names)

    def full(self, r: Sequence[float]) -> np.ndarray:
        """The 12-vector [q, q', u] on the section for reduced coordinates r."""
        r = np.asarray(r, dtype=float)
        if r.shape != (self.dim,) or not np.all(np.isfinite(r)):
            raise ParameterError("z_apex", getattr(r, "shape", r),
                                 f"must be {self.dim} finite numbers {list(self.names)}")
        q = np.zeros(5)
        qd = np.zeros(5)
        q[0] = self.x
        q[list(_IDX_Q)] = r[0:4]
        qd[list(_IDX_QD)] = r[4:8]
        robot = Monopod(self.params)
        m = self.params.total_mass
        # v_y,com is affine in y' with coefficient 1: one step puts the state on the section
        for _ in range(2):
            qd[1] -= robot.linear_momentum(q, qd)[1] / m
        u = r[8:10] if self.include_motors else np.asarray(self.u, float)
        return np.concatenate([q, qd, u])

    def reduce(self, z: Sequence[float]) -> np.ndarray:
        """Reduced coordinates of a state z = [q, q', u, ...] (the simulator's layout)."""
        z = np.asarray(z, dtype=float)
        r = [z[i] for i in _IDX_Q] + [z[5 + i] for i in _IDX_QD]
        if self.include_motors:
            r += [z[10], z[11]]
        return np.array(r)

    def vy_com(self, z: Sequence[float]) -> float:
        z = np.asarray(z, dtype=float)
        return float(Monopod(self.params).linear_momentum(z[:5], z[5:10])[1]
                     / self.params.total_mass)


# -- one map evaluation ---------------------------------------------------------------------
@dataclass
class ApexReturn:
    """One evaluation of the Poincaré map."""

    r: np.ndarray  # reduced coordinates of the next apex
    z: np.ndarray  # full state there: q[5], q'[5], u[2]
    t: float  # return time (normalized)
    events: list  # (kind, t) of the run up to the return


def _controller_actuation(ctrl) -> str:
    from ..simulator.controller import ACTUATIONS

    actuation = getattr(ctrl, "actuation", None)
    if actuation not in ACTUATIONS:
        raise ParameterError("controller_factory", ctrl,
                             "must return a CompiledController or PythonController")
    return actuation


def apex_return(
    params: RobotParams,
    controller_factory: Callable[[], Any] | None,
    z_apex: Sequence[float],
    *,
    section: ApexSection,
    duration: float,
    terrain=None,
    control_rate_hz: float = 1000.0,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    saturate: bool = False,
    friction: float = 1.0,
) -> ApexReturn:
    """Simulate from the apex state `z_apex` (reduced coordinates of `section`) until the
    next apex event, which must come after a touch-down and a lift-off within `duration`.

    `controller_factory` is called once (None: motors held at the start state's u).
    Raises PoincareMapError if the robot falls or no apex follows a stance in time."""
    from ..simulator import State, simulate

    z0 = section.full(z_apex)
    ctrl = controller_factory() if controller_factory is not None else None
    if ctrl is not None:
        _controller_actuation(ctrl)
    res = simulate(
        params, terrain, ctrl, duration=duration,
        initial_state=State(q=tuple(z0[:5]), qd=tuple(z0[5:10]), u=tuple(z0[10:12])),
        control_rate_hz=control_rate_hz, rtol=rtol, atol=atol, saturate=saturate,
        friction=friction,
    )
    evs = res.events()
    t_td = None
    armed = False
    seen = []
    for e in evs:
        seen.append((e["kind"], e["t"]))
        if e["kind"] == "touchdown":
            t_td = e["t"]
        elif e["kind"] == "liftoff" and t_td is not None and e["t"] > t_td:
            armed = True  # a real stance (not a touch-and-go) is over
        elif e["kind"] == "apex" and armed:
            z = np.array(e["z"][:12], dtype=float)
            return ApexReturn(r=section.reduce(z), z=z, t=float(e["t"]), events=seen)
    if res.failed:
        start = ", ".join(f"{n}={float(v):.6g}" for n, v in zip(section.names, z_apex,
                                                                   strict=True))
        raise PoincareMapError(
            f"the robot fell at t = {res.failure_time:.4g} before the next apex: "
            f"{res.failure_reason} (start {start})")
    raise PoincareMapError(f"no apex after a stance within duration = {duration:g} "
                           f"(events {[(k, round(t, 4)) for k, t in seen]})")


def poincare_map(
    params: RobotParams,
    controller_factory: Callable[[], Any] | None,
    z_apex: Sequence[float],
    **kw,
) -> np.ndarray:
    """The one-stride Poincaré map at the apex: reduced next-apex state of `z_apex`.

    Keywords as in `apex_return` (`section` and `duration` are required)."""
    return apex_return(params, controller_factory, z_apex, **kw).r


# -- Floquet analysis -----------------------------------------------------------------------
@dataclass
class FloquetResult:
    """Monodromy (Jacobian of the apex map) at `r0`, its eigenvalues and eigenvectors."""

    names: tuple[str, ...]
    r0: np.ndarray
    r1: np.ndarray  # P(r0)
    return_time: float
    monodromy: np.ndarray
    eigenvalues: np.ndarray  # sorted by decreasing modulus
    eigenvectors: np.ndarray  # columns, unit 2-norm
    step: float
    rtol: float
    info: dict = field(default_factory=dict)

    @property
    def multipliers(self) -> np.ndarray:
        """|lambda|, decreasing."""
        return np.abs(self.eigenvalues)

    @property
    def spectral_radius(self) -> float:
        return float(self.multipliers[0])

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    @property
    def residual(self) -> float:
        """Fixed-point residual max |P(r0) - r0| (0 on an exact periodic orbit)."""
        return float(np.abs(self.r1 - self.r0).max())

    def direction(self, k: int = 0) -> str:
        """Coordinate of the largest component of the k-th eigenvector (by |lambda|)."""
        return self.names[int(np.argmax(np.abs(self.eigenvectors[:, k])))]

    @property
    def dominant_direction(self) -> str:
        return self.direction(0)

    def direction_weights(self, k: int = 0) -> dict[str, float]:
        """Share |v_i|^2 of every coordinate in the k-th (unit) eigenvector."""
        w = np.abs(self.eigenvectors[:, k]) ** 2
        return {n: float(x) for n, x in zip(self.names, w / w.sum(), strict=True)}

    def to_dict(self) -> dict[str, Any]:
        ev = self.eigenvalues
        return {
            "section": "apex (v_y,com = 0 in flight)",
            "coordinates": list(self.names),
            "eigenvalues": [{"re": float(e.real), "im": float(e.imag), "abs": float(abs(e)),
                             "direction": self.direction(k)} for k, e in enumerate(ev)],
            "spectral_radius": self.spectral_radius,
            "stable": self.stable,
            "dominant_direction": self.dominant_direction,
            "dominant_weights": self.direction_weights(0),
            "fixed_point_residual": self.residual,
            "return_time": self.return_time,
            "r0": [float(v) for v in self.r0],
            "monodromy": [[float(v) for v in row] for row in self.monodromy],
            "fd_step": self.step,
            "rtol": self.rtol,
            **self.info,
        }


def monodromy(
    params: RobotParams,
    controller_factory: Callable[[], Any] | None,
    z_apex: Sequence[float],
    *,
    section: ApexSection,
    duration: float,
    step: float = DEFAULT_STEP,
    terrain=None,
    control_rate_hz: float = 1000.0,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    saturate: bool = False,
    friction: float = 1.0,
) -> FloquetResult:
    """Monodromy of the apex map at `z_apex` by central differences with step `step` (2n + 1
    map evaluations), its eigenvalues and eigenvectors. Deterministic: the same inputs give
    bit-identical results. `z_apex` need not be a fixed point; `residual` says how far."""
    step = check_range("step", step, 1e-9, 1e-2)
    kw = dict(section=section, duration=duration, terrain=terrain,
              control_rate_hz=control_rate_hz, rtol=rtol, atol=atol, saturate=saturate,
              friction=friction)
    r0 = np.asarray(z_apex, dtype=float)
    nominal = apex_return(params, controller_factory, r0, **kw)
    n = section.dim
    J = np.empty((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = step
        rp = poincare_map(params, controller_factory, r0 + e, **kw)
        rm = poincare_map(params, controller_factory, r0 - e, **kw)
        J[:, i] = (rp - rm) / (2.0 * step)
    lam, vec = np.linalg.eig(J)
    # decreasing modulus; ties broken by the real then the imaginary part (deterministic)
    order = sorted(range(n), key=lambda k: (-round(abs(lam[k]), 12), -lam[k].real,
                                            -lam[k].imag))
    lam, vec = lam[order], vec[:, order]
    return FloquetResult(
        names=section.names, r0=r0.copy(), r1=nominal.r, return_time=nominal.t,
        monodromy=J, eigenvalues=lam, eigenvectors=vec, step=step, rtol=rtol,
        info={"control_rate_hz": control_rate_hz, "include_motors": section.include_motors,
              "friction": friction},
    )


def fixed_point(
    params: RobotParams,
    controller_factory: Callable[[], Any] | None,
    z_apex: Sequence[float],
    *,
    section: ApexSection,
    duration: float,
    tol: float = 1e-9,
    max_iter: int = 6,
    step: float = DEFAULT_STEP,
    **kw,
) -> tuple[np.ndarray, list[float]]:
    """Newton's method on P(r) - r = 0 with the finite-difference monodromy (works for
    unstable orbits too, unless a multiplier is 1). Returns the fixed point and the
    residual history; raises PoincareMapError if it does not converge to `tol`."""
    r = np.asarray(z_apex, dtype=float).copy()
    hist: list[float] = []
    for _ in range(max_iter + 1):
        fr = monodromy(params, controller_factory, r, section=section, duration=duration,
                       step=step, **kw)
        d = fr.r1 - r
        hist.append(float(np.abs(d).max()))
        if hist[-1] <= tol:
            return r, hist
        r = r - np.linalg.solve(fr.monodromy - np.eye(section.dim), d)
    raise PoincareMapError(f"Newton did not find a fixed point of the apex map to {tol:g} "
                           f"(residuals {[f'{h:.2e}' for h in hist]})")


# -- gaits ----------------------------------------------------------------------------------
def gait_apex(gait) -> np.ndarray:
    """The gait's state [q, q', u] at its flight apex t_apex (stride time)."""
    from .gait import gait_motor_command

    ta = float(gait.info["t_apex"])
    q, qd = gait.state(ta)
    u, _ = gait_motor_command(gait, ta)
    return np.concatenate([q, qd, u])


def gait_section(gait, *, include_motors: bool = False) -> ApexSection:
    z = gait_apex(gait)
    return ApexSection(gait.robot_params, include_motors=include_motors, x=float(z[0]),
                       u=(float(z[10]), float(z[11])))


def replay_factory(gait, *, duration: float, control_rate_hz: float = 1000.0):
    """Factory of the open-loop motor-level replay started at the gait's apex phase. The
    replay controller has no internal state, so one prebuilt instance serves every run."""
    from .replay import replay_controller

    ctrl = replay_controller(gait, duration, t_start=float(gait.info["t_apex"]),
                             control_rate_hz=control_rate_hz)
    return lambda: ctrl


def gait_floquet(
    gait,
    *,
    step: float = DEFAULT_STEP,
    control_rate_hz: float = 1000.0,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    refine: bool = True,
    controller_factory: Callable[[], Any] | None = None,
    include_motors: bool | None = None,
    friction: float = 1.0,
) -> FloquetResult:
    """Floquet multipliers of `gait` at its apex: open loop (motor-level replay
    re-synchronized at every apex) unless a closed-loop `controller_factory` is given.

    refine: first find the periodic orbit of the simulated system by Newton's method
    (the replay's zero-order hold moves it ~1e-4 from the gait's own apex state) and
    linearize there; `info` holds both residuals. If Newton fails, the gait's apex state is
    used and info["refined"] is False."""
    duration = 1.3 * gait.period + 0.2
    factory = controller_factory or replay_factory(gait, duration=duration,
                                                   control_rate_hz=control_rate_hz)
    if include_motors is None:
        include_motors = _controller_actuation(factory()) != "motor"
    section = gait_section(gait, include_motors=include_motors)
    params = gait.robot_params
    kw = dict(section=section, duration=duration, control_rate_hz=control_rate_hz,
              rtol=rtol, atol=atol, friction=friction)
    r_gait = section.reduce(gait_apex(gait))
    residual_gait = float(np.abs(poincare_map(params, factory, r_gait, **kw) - r_gait).max())
    r0, refined, hist, err = r_gait, False, [], ""
    if refine:
        try:
            r0, hist = fixed_point(params, factory, r_gait, step=step, **kw)
            refined = True
        except PoincareMapError as exc:
            err = str(exc)
    res = monodromy(params, factory, r0, step=step, **kw)
    res.info.update(
        loop="open (motor-level replay)" if controller_factory is None else "closed",
        gait_speed=gait.speed, gait_period=gait.period,
        residual_at_gait_apex=residual_gait, refined=refined, newton_residuals=hist,
        orbit_shift=float(np.abs(r0 - r_gait).max()), refine_error=err,
    )
    return res


def step_study(gait, steps: Sequence[float] = (1e-4, 1e-5), **kw) -> dict[str, Any]:
    """Multipliers of `gait_floquet` for several finite-difference steps and the largest
    change of a multiplier between consecutive steps (the step-size check)."""
    out: dict[str, Any] = {"steps": list(steps), "eigenvalues": [], "max_change": []}
    prev = None
    for h in steps:
        ev = gait_floquet(gait, step=h, **kw).eigenvalues
        out["eigenvalues"].append(ev)
        if prev is not None:
            out["max_change"].append(_spectrum_distance(prev, ev))
        prev = ev
    return out


def _spectrum_distance(a: np.ndarray, b: np.ndarray) -> float:
    """max_i |a_i - b_match(i)| with a greedy nearest matching of the two spectra."""
    left = list(b)
    d = 0.0
    for x in a:
        j = int(np.argmin([abs(x - y) for y in left]))
        d = max(d, abs(x - left.pop(j)))
    return float(d) if math.isfinite(d) else math.inf
