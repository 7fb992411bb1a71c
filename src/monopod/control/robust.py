"""Robustness knobs beyond the paper, as wrappers around a compiled controller.

The simulator calls a controller with the true state; a real robot's controller reads
sensors, acts late, carries a model that is not quite the robot and drives motors that
saturate. Each of these is put where it belongs, without the simulator learning anything
about the controller's inside:

* sensor noise and control delay: `robust_controller` wraps any `CompiledController` in a
  compiled law of the same interface. Each tick it adds white Gaussian noise of a given
  standard deviation per coordinate to the q and q' the inner law reads (a counter-based
  generator: the noise of tick k, coordinate i is a pure function of (seed, k, i), so a run
  is deterministic for a given seed), calls the inner law, and outputs the inner law's
  command of `delay` ticks earlier (the first command during the first `delay` ticks);
* actuator saturation: the output command is clipped at a fraction of the real robot's
  limits (7 N m hip, 242 N leg; `RobotParams.tau_limits`), at the command as a motor
  driver would;
* model mismatch: `with_model` gives the paper's controller a copy of its own model
  (`RobotParams`, the block the law evaluates M, h, Jc and the centre of mass from) with the
  masses and inertias off by factors (`mismatched_params`); gains and the tracked gait,
  designed offline, are kept.

With zero noise, no delay and no saturation the wrapper passes the state and the command
through unchanged: the run is bit-identical to the bare controller's.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from .._compiling import phase
from ..errors import ParameterError, check_range
from ..params import N_P, RobotParams
from ..simulator.controller import FORCE_ACTUATIONS, CompiledController, controller_callback

MAX_DELAY_TICKS = 1000
MISMATCH_RANGE = (0.5, 1.5)
PER_PROCESS = "compiled once in every process that wraps a law: a second or two"

# wrapper parameter header: [n_inner_params, seed, delay, saturate, lim0, lim1, std(10)]
H_NIP, H_SEED, H_DELAY, H_SAT, H_LIM, H_STD = 0, 1, 2, 3, 4, 6
H_SIZE = 16
# wrapper state header: [tick, q_sensed(5), qd_sensed(5), cmd_inner(4)]; then the ring of
# delay + 1 commands (4 each), then the inner law's state
S_TICK, S_Q, S_QD, S_CMD = 0, 1, 6, 11
S_SIZE = 15


@dataclass(frozen=True)
class Knobs:
    """What a run's controller suffers (normalized units; defaults: nothing).

    noise_std: 10 standard deviations, of (x, y, phi, alpha, l) and their rates, of the
    white noise added to the state the controller reads; noise_seed: its seed;
    delay_ticks: the command is the one computed that many control ticks earlier;
    saturation: None (no clipping) or a fraction of the real actuator limits at which the
    command is clipped; mismatch_mass, mismatch_inertia: factors on the masses and inertias
    of the controller's model of the robot."""

    noise_std: tuple[float, ...] = (0.0,) * 10
    noise_seed: int = 0
    delay_ticks: int = 0
    saturation: float | None = None
    mismatch_mass: float = 1.0
    mismatch_inertia: float = 1.0

    def __post_init__(self) -> None:
        std = tuple(float(v) for v in self.noise_std)
        if len(std) != 10 or not all(math.isfinite(v) and v >= 0.0 for v in std):
            raise ParameterError("noise_std", self.noise_std,
                                 "must be 10 finite standard deviations >= 0")
        object.__setattr__(self, "noise_std", std)
        if int(self.noise_seed) != self.noise_seed or not 0 <= self.noise_seed < 2**53:
            raise ParameterError("noise_seed", self.noise_seed, "must be an integer in "
                                 "[0, 2^53)")
        if int(self.delay_ticks) != self.delay_ticks or not (
                0 <= self.delay_ticks <= MAX_DELAY_TICKS):
            raise ParameterError("delay_ticks", self.delay_ticks,
                                 f"must be an integer in [0, {MAX_DELAY_TICKS}]")
        if self.saturation is not None:
            check_range("saturation", self.saturation, 0.0, 100.0, lo_open=True,
                        unit="(fraction of the real actuator limits)")
        lo, hi = MISMATCH_RANGE
        check_range("mismatch_mass", self.mismatch_mass, lo, hi, unit="(factor)")
        check_range("mismatch_inertia", self.mismatch_inertia, lo, hi, unit="(factor)")

    @property
    def wraps(self) -> bool:
        """Does the controller need the noise/delay/saturation wrapper?"""
        return any(v > 0.0 for v in self.noise_std) or self.delay_ticks > 0 or (
            self.saturation is not None)

    @property
    def mismatched(self) -> bool:
        return self.mismatch_mass != 1.0 or self.mismatch_inertia != 1.0

    def apply(self, controller: CompiledController, model: RobotParams,
              robot: RobotParams | None = None) -> CompiledController:
        """`controller` (whose model of the robot is `model`) with these knobs: model
        mismatch first (its own model), then the wrapper (noise, delay, saturation at the
        actuator limits of `robot`, the simulated robot; default `model`)."""
        ctl = controller
        if self.mismatched:
            ctl = with_model(ctl, mismatched_params(model, self.mismatch_mass,
                                                     self.mismatch_inertia))
        params = robot if robot is not None else model
        if self.wraps:
            ctl = robust_controller(ctl, noise_std=self.noise_std, seed=self.noise_seed,
                                    delay_ticks=self.delay_ticks, saturation=self.saturation,
                                    limits=params.tau_limits)
        return ctl


# -- noise: a counter-based generator -------------------------------------------------------
@njit
def _mix64(z):
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit
def _uniform(seed, counter):
    """A uniform number in (0, 1), a pure function of (seed, counter) (splitmix64)."""
    z = _mix64(_mix64(seed) + counter * np.uint64(0x9E3779B97F4A7C15))
    return (float(z >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def gaussian(seed, tick, i):
    """Standard normal sample number i of control tick `tick` (Box-Muller on two uniforms)."""
    s = np.uint64(seed)
    c = (np.uint64(tick) * np.uint64(32) + np.uint64(2 * i))
    u1 = _uniform(s, c)
    u2 = _uniform(s, c + np.uint64(1))
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


_WRAPPERS: dict = {}


def _wrapper_step(inner):
    """The compiled wrapper law around the @njit law `inner` (one per inner law and process)."""
    step = _WRAPPERS.get(inner)
    if step is not None:
        return step

    @njit
    def robust_step(t, q, qd, u, phase, prm, st, cmd):
        nip = int(prm[H_NIP])
        delay = int(prm[H_DELAY])
        ip = prm[H_SIZE:H_SIZE + nip]
        ring = st[S_SIZE:S_SIZE + 4 * (delay + 1)]
        ist = st[S_SIZE + 4 * (delay + 1):]
        qs = st[S_Q:S_Q + 5]
        qds = st[S_QD:S_QD + 5]
        ci = st[S_CMD:S_CMD + 4]
        k = int(st[S_TICK])
        st[S_TICK] = k + 1.0
        for i in range(5):
            sq = prm[H_STD + i]
            sv = prm[H_STD + 5 + i]
            qs[i] = q[i] + sq * gaussian(prm[H_SEED], k, i) if sq > 0.0 else q[i]
            qds[i] = qd[i] + sv * gaussian(prm[H_SEED], k, 5 + i) if sv > 0.0 else qd[i]
        for i in range(4):
            ci[i] = 0.0
        inner(t, qs, qds, u, phase, ip, ist, ci)
        slot = k % (delay + 1)
        for i in range(4):
            ring[4 * slot + i] = ci[i]
        out = 0 if k < delay else (k - delay) % (delay + 1)
        for i in range(4):
            cmd[i] = ring[4 * out + i]
        if prm[H_SAT] > 0.0:
            for j in range(2):
                lim = prm[H_LIM + j]
                cmd[j] = min(max(cmd[j], -lim), lim)

    _WRAPPERS[inner] = robust_step
    return robust_step


def robust_controller(controller: CompiledController, *, noise_std=(0.0,) * 10, seed: int = 0,
                      delay_ticks: int = 0, saturation: float | None = None,
                      limits=None) -> CompiledController:
    """`controller` reading a noisy state, acting `delay_ticks` late and clipped at
    `saturation` x `limits` (normalized [hip, leg]; default the reference robot's).

    noise_std: standard deviations of the white noise on (x, y, phi, alpha, l, x', y',
    phi', alpha', l') in normalized units; `seed` makes it reproducible."""
    if not isinstance(controller, CompiledController):
        raise ParameterError("controller", controller, "must be a CompiledController")
    k = Knobs(noise_std=tuple(noise_std), noise_seed=seed, delay_ticks=delay_ticks,
              saturation=saturation)
    if saturation is not None and controller.actuation not in FORCE_ACTUATIONS:
        raise ParameterError("saturation", saturation, "applies to force-level controllers "
                             f"(this one commands at {controller.actuation} level)")
    lim = np.asarray(RobotParams.reference().tau_limits if limits is None else limits, float)
    head = np.zeros(H_SIZE)
    head[H_NIP] = controller.params.size
    head[H_SEED] = float(k.noise_seed)
    head[H_DELAY] = float(k.delay_ticks)
    head[H_SAT] = 0.0 if saturation is None else 1.0
    head[H_LIM:H_LIM + 2] = lim * (1.0 if saturation is None else float(saturation))
    head[H_STD:H_STD + 10] = k.noise_std
    params = np.concatenate([head, controller.params])
    state = np.concatenate([np.zeros(S_SIZE + 4 * (k.delay_ticks + 1)), controller.state])
    info = dict(controller.info)
    info["robustness"] = {"noise_std": list(k.noise_std), "noise_seed": k.noise_seed,
                          "delay_ticks": k.delay_ticks, "saturation": saturation,
                          "limits": lim.tolist(), "inner": controller.name}
    step = _wrapper_step(controller.step)
    # numba keys a closure's disk cache on its cells pickled, and a dispatcher pickles with
    # a per-process id: the wrapper never loads from disk, so say so while it compiles
    with phase(f"the robustness wrapper around {controller.name}", hint=PER_PROCESS):
        controller_callback(step)
    return CompiledController(step, params, state, controller.actuation,
                              f"{controller.name} (robustness wrapper)", info)


# -- model mismatch -------------------------------------------------------------------------
def mismatched_params(params: RobotParams, mass: float = 1.0,
                      inertia: float = 1.0) -> RobotParams:
    """`params` with the three masses times `mass` and the three inertias times `inertia`."""
    lo, hi = MISMATCH_RANGE
    mass = check_range("mismatch_mass", mass, lo, hi, unit="(factor)")
    inertia = check_range("mismatch_inertia", inertia, lo, hi, unit="(factor)")
    if mass == 1.0 and inertia == 1.0:
        return params
    return params.replace(m1=params.m1 * mass, m2=params.m2 * mass, m3=params.m3 * mass,
                          j1=params.j1 * inertia, j2=params.j2 * inertia,
                          j3=params.j3 * inertia)


def _robot_block(controller: CompiledController) -> slice:
    from .paper import C_ROBOT, paper_step

    if controller.step is not paper_step:
        raise ParameterError("controller", controller.name, "model mismatch applies to the "
                             "paper's controller (scenarios 2-5), whose model is its own "
                             "RobotParams copy")
    return slice(C_ROBOT, C_ROBOT + N_P)


def with_model(controller: CompiledController, model: RobotParams) -> CompiledController:
    """The paper's controller with `model` as its own model of the robot (the M, h, Jc and
    centre of mass it evaluates); everything else, gains and gait included, unchanged."""
    sl = _robot_block(controller)
    params = controller.params.copy()
    params[sl] = model.array()
    info = dict(controller.info)
    d = asdict(model)
    d.pop("units")
    info["model"] = d
    info["model_physics_hash"] = model.physics_hash()
    return CompiledController(controller.step, params, controller.state.copy(),
                              controller.actuation, controller.name, info)
