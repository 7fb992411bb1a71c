"""Hybrid flight/stance simulator of the monopod (docs/simulator.md)."""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from .. import _compiling
from .. import terrain as terrain_mod
from ..errors import ParameterError, check_range
from ..model import _generated as gen
from ..params import RobotParams
from . import core
from .controller import (
    CompiledController,
    PythonController,
    _external,
    controller_callback,
    passive,
)
from .recorder import CHUNK_TICKS_MAX, DEFAULT_MAX_MEMORY_MB, EVENT_GROWTH, TickLog, plan_memory
from .result import FAILURES, SimulationResult, energy_account

__all__ = [
    "CompiledController",
    "PythonController",
    "SimulationResult",
    "State",
    "energy_account",
    "simulate",
    "passive",
]


@dataclass(frozen=True)
class State:
    """Initial state: q = [x, y, phi, alpha, l], q', motor positions u, contact phase."""

    q: tuple
    qd: tuple = (0.0,) * 5
    u: tuple = (0.0, 0.0)
    phase: str = "flight"

    @classmethod
    def apex(
        cls,
        height: float = 1.3,
        speed: float = 0.0,
        x: float = 0.0,
        phi: float = 0.0,
        alpha: float = 0.0,
        terrain: terrain_mod.Terrain | None = None,
    ) -> State:
        """Flight at rest length, hip `height` above the terrain under it, moving at `speed`."""
        check_range("height", height, 0.5, 10.0, unit="l0")
        check_range("speed", speed, -5.0, 5.0, unit="sqrt(g l0)")
        z0 = terrain.height(x) if terrain is not None else 0.0
        return cls(q=(x, z0 + height, phi, alpha, 1.0), qd=(speed, 0.0, 0.0, 0.0, 0.0))

    def vector(self) -> np.ndarray:
        z = np.zeros(core.NZ)
        for name, val, n, off in (
            ("q", self.q, 5, core.IQ),
            ("qd", self.qd, 5, core.IQD),
            ("u", self.u, 2, core.IU),
        ):
            a = np.asarray(val, dtype=float)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ParameterError(f"initial_state.{name}", val, f"must be {n} finite numbers")
            z[off : off + n] = a
        return z


def _place_initial_contact(state: State, z, model, terrain, ist, fst) -> None:
    """Check the initial foot against the terrain; in stance pin it where it stands."""
    f = np.empty(2)
    gen.foot(z[:5], model.p, f)
    gap = f[1] - terrain.height(f[0])
    if state.phase == "flight":
        if gap < 0:
            raise ParameterError("initial_state.q", state.q,
                                 f"puts the foot {-gap:.3g} l0 below the terrain in flight")
        return
    if abs(gap) > 1e-6:
        raise ParameterError("initial_state.q", state.q,
                             f"must put the foot on the terrain in stance (gap {gap:.3g})")
    core.place_stance(z, model, ist, fst)


_MU_STAR: dict[str, float] = {}


def well_posed_friction(params: RobotParams) -> float:
    """mu* of `contact.sliding_well_posed_mu` for these parameters (computed once each)."""
    key = params.physics_hash()
    if key not in _MU_STAR:
        from .contact import sliding_well_posed_mu

        _MU_STAR[key] = sliding_well_posed_mu(params, samples=4000)["mu_max"]
    return _MU_STAR[key]


def check_friction(mu) -> float:
    """The friction coefficient of a run: any value in (0, inf]; inf pins the foot."""
    try:
        mu = float(mu)
    except (TypeError, ValueError):
        raise ParameterError("friction", mu, "must be a number in (0, inf]") from None
    if not (mu > 0.0):
        raise ParameterError("friction", mu, "must be in (0, inf] (inf: the no-slip pin)")
    return mu


def run_options(*, rtol: float, atol: float, mu: float, saturate: bool, act: int,
                tau_limits, dt: float) -> np.ndarray:
    """The compiled loop's options (layout O_*) for `simulate` and the environment's batch:
    tolerances, friction, saturation, actuation, the effort limits, the control interval
    and the smallest step (1e-12 of it)."""
    o = np.zeros(core.N_OPTS)
    o[core.O_RTOL], o[core.O_ATOL], o[core.O_MU] = rtol, atol, mu
    o[core.O_SAT] = 1.0 if saturate else 0.0
    o[core.O_ACT] = act
    o[core.O_LIMA], o[core.O_LIML] = tau_limits[0], tau_limits[1]
    o[core.O_DT] = dt
    o[core.O_HMIN] = 1e-12 * dt
    return o


def _checked_run(params, terrain, duration, duration_s, control_rate_hz, log_rate_hz,
                 max_memory_mb, rtol, atol, friction):
    """simulate()'s arguments checked before any work: (params, terrain, T, rate, log rate,
    mu); a friction above the well-posed range of sliding is warned about."""
    params = params if params is not None else RobotParams.reference()
    if not isinstance(params, RobotParams):
        raise ParameterError("params", params, "must be a monopod.RobotParams")
    terrain = terrain if terrain is not None else terrain_mod.Flat()
    if not isinstance(terrain, terrain_mod.Terrain):
        raise ParameterError("terrain", terrain, "must be a monopod.terrain terrain")
    units = params.units
    if (duration is None) == (duration_s is None):
        raise ParameterError("duration", duration, "give exactly one of duration, duration_s")
    # the message names the argument the caller gave, in its units
    if duration_s is not None:
        T = check_range("duration_s", duration_s, 0.0, 1e7 * units.time_s, lo_open=True,
                        unit="s") / units.time_s
    else:
        T = check_range("duration", duration, 0.0, 1e7, lo_open=True,
                        unit="normalized time units sqrt(l0/g)")
    rate = check_range("control_rate_hz", control_rate_hz, 1.0, 1e6, unit="Hz")
    log_rate = rate if log_rate_hz is None else check_range("log_rate_hz", log_rate_hz, 0.0,
                                                           rate, lo_open=True, unit="Hz")
    check_range("max_memory_mb", max_memory_mb, 0.0, lo_open=True, unit="MiB")
    check_range("rtol", rtol, 1e-14, 1e-3)
    check_range("atol", atol, 1e-16, 1e-3)
    mu = check_friction(friction)
    if math.isfinite(mu) and mu > 2.0 and mu > (mu_star := well_posed_friction(params)):
        warnings.warn(
            f"friction mu = {mu:g} is above the range in which sliding is always well posed "
            f"for this robot (mu* = {mu_star:.2f}): a sliding foot may meet Painleve's "
            "paradox, which ends the run as an inconsistent contact", stacklevel=3)
    return params, terrain, T, rate, log_rate, mu


def _actuation(controller, params: RobotParams, state: State):
    """(controller, the loop's actuation code): None is the passive hopper."""
    if controller is None:
        controller = passive(state.u)
    if not isinstance(controller, (CompiledController, PythonController)):
        raise ParameterError(
            "controller", controller, "must be a CompiledController, a PythonController or None"
        )
    act = {"force": core.FORCE, "force-ramp": core.FORCE_RAMP,
           "force-or-motor": core.FORCE_OR_MOTOR}.get(controller.actuation, core.MOTOR)
    if act != core.MOTOR and (params.damping_ratio_hip <= 0 or params.damping_ratio_leg <= 0):
        raise ParameterError(
            "damping_ratio_hip/leg",
            (params.damping_ratio_hip, params.damping_ratio_leg),
            "must be > 0 for a force-level controller (ideal SEA force loop)",
        )
    return controller, act


class _Events:
    """The event log the compiled loop fills, grown on demand (STATUS_GROW)."""

    def __init__(self, cap: int = 256) -> None:
        self.t = np.zeros(cap)
        self.kind = np.zeros(cap, dtype=np.int64)
        self.z = np.zeros((cap, core.NZ))
        self.info = np.zeros((cap, core.N_EV_INFO))

    def arrays(self) -> core.EventLog:
        return core.EventLog(self.t, self.kind, self.z, self.info)

    def grow(self) -> None:
        n = int(self.t.size * (EVENT_GROWTH - 1.0)) + 1
        self.t = np.concatenate([self.t, np.zeros(n)])
        self.kind = np.concatenate([self.kind, np.zeros(n, dtype=np.int64)])
        self.z = np.concatenate([self.z, np.zeros((n, core.NZ))])
        self.info = np.concatenate([self.info, np.zeros((n, core.N_EV_INFO))])


def _python_command(controller: PythonController, t, z, ist, cparams) -> None:
    """A Python controller's command for this tick, into the held command's parameters."""
    c = np.asarray(controller.fn(t, z[:5].copy(), z[5:10].copy(), z[10:12].copy(),
                                 int(ist[core.S_CONTACT] != core.FLIGHT)), float)
    if c.shape not in ((2,), (4,)) or not np.all(np.isfinite(c)):
        raise ParameterError("controller output", c, "must be 2 or 4 finite numbers")
    cparams[:] = 0.0
    cparams[: c.size] = c


def _progress_bar(total_s: float):
    from tqdm import tqdm

    return tqdm(total=round(total_s, 3), unit="s", desc="simulating",
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s sim [{elapsed}<{remaining}]")


def simulate(
    params: RobotParams | None = None,
    terrain: terrain_mod.Terrain | None = None,
    controller: CompiledController | PythonController | None = None,
    *,
    duration: float | None = None,
    duration_s: float | None = None,
    initial_state: State | None = None,
    control_rate_hz: float = 1000.0,
    saturate: bool = False,
    friction: float = 1.0,
    rtol: float = 1e-9,
    atol: float = 1e-10,
    progress: bool = False,
    chunk_s: float = 1.0,
    log_rate_hz: float | None = None,
    max_memory_mb: float = DEFAULT_MAX_MEMORY_MB,
) -> SimulationResult:
    """Simulate the monopod; a fall ends the run and is reported in the result.

    Parameters
    ----------
    duration : float, normalized time (units of sqrt(l0/g)); or
    duration_s : float, seconds (give exactly one of the two)
    control_rate_hz : float, Hz; the controller's fixed rate (zero-order hold)
    controller : a CompiledController (runs in the compiled loop), a PythonController, or
        None for a passive hopper with the motors held at initial_state.u
    friction : float, the Coulomb coefficient mu of the foot, in (0, inf] (default 1.0, a
        rubber foot); inf pins the foot (the paper's no-slip contact; a lift-off it cannot
        resolve ends the run as "inconsistent contact"). Above the well-posed range of the
        robot (`contact.sliding_well_posed_mu`, about 5.6 for the reference robot) a sliding
        foot can meet the Painleve paradox, reported the same way; a warning says so.
    rtol, atol : integrator tolerances (normalized state)
    log_rate_hz : float, Hz; store every (control rate / log rate)-th tick of the log
        (default: every tick). Events, per-stride table and summary are complete at any rate.
    max_memory_mb : float, MiB; a run whose log and events would need more (or more than
        80 % of the machine's available memory) is refused up front with the figure (see
        `monopod.simulator.recorder`).
    """
    params, terrain, T, rate, log_rate, mu = _checked_run(
        params, terrain, duration, duration_s, control_rate_hz, log_rate_hz, max_memory_mb,
        rtol, atol, friction)
    units = params.units
    dt = 1.0 / rate / units.time_s
    n_ticks = int(math.ceil(T / dt - 1e-9))
    state = initial_state if initial_state is not None else State.apex(terrain=terrain)
    if not isinstance(state, State):
        raise ParameterError("initial_state", state, "must be a monopod.simulator.State")
    if state.phase not in ("flight", "stance"):
        raise ParameterError("initial_state.phase", state.phase, "must be 'flight' or 'stance'")
    z = state.vector()
    p = params.array()
    ist = np.zeros(core.N_IST, dtype=np.int64)
    fst = np.zeros(core.N_FST)
    core.reset_run_state(ist, fst, dt)
    controller, act = _actuation(controller, params, state)
    opts = run_options(rtol=rtol, atol=atol, mu=mu, saturate=saturate, act=act,
                       tau_limits=params.tau_limits, dt=dt)
    model = core.Model(p, opts, core.Ground(*terrain.arrays()))
    _place_initial_contact(state, z, model, terrain, ist, fst)
    z0 = z.copy()
    mem = plan_memory(T * units.time_s, rate, log_rate, max_memory_mb=max_memory_mb,
                      other_bytes=controller.params.nbytes + controller.state.nbytes
                      if isinstance(controller, CompiledController) else 0)
    log = TickLog(n_ticks, round(rate / mem.log_rate_hz), params.tau_limits, p)
    ev = _Events()
    cmd = np.zeros(core.N_CMD)

    with _compiling.phase("the simulator's numba kernels") as compiled:
        # the controller's C callback and the loop, loaded from numba's cache or compiled
        # here (announced), so that the run's wall time below holds no compilation
        if isinstance(controller, CompiledController):
            ctrl = controller_callback(controller.step)
            c = core.Ctrl(controller.params, controller.state.copy())
            chunk = min(CHUNK_TICKS_MAX, max(1, int(round(chunk_s / units.time_s / dt))))
        else:
            ctrl = controller_callback(_external)
            c = core.Ctrl(np.zeros(4), np.zeros(1))
            chunk = 1
        log_rows, log_k0 = log.target(0, 0)
        run = core.Run(ist, fst, cmd, ev.arrays())
        core.run_chunk(ctrl, c, z, int(ist[core.S_TICK]), model, run, log_rows,
                       log_k0)  # no tick
    t_run = time.perf_counter()
    bar = _progress_bar(T * units.time_s) if progress else None
    try:
        while ist[core.S_TICK] < n_ticks and ist[core.S_FAIL] == 0:
            k0 = int(ist[core.S_TICK])
            if isinstance(controller, PythonController):
                _python_command(controller, k0 * dt, z, ist, c.params)
            k1 = min(n_ticks, k0 + chunk)
            log_rows, log_k0 = log.target(k0, k1)
            status = core.run_chunk(ctrl, c, z, k1, model, run, log_rows, log_k0)
            log.collect(k0, int(ist[core.S_TICK]))
            if status == core.STATUS_GROW:
                ev.grow()
                run = core.Run(ist, fst, cmd, ev.arrays())
            if bar is not None:
                bar.update(round(ist[core.S_TICK] * dt * units.time_s, 3) - bar.n)
    finally:
        if bar is not None:
            bar.close()
    wall_s = time.perf_counter() - t_run
    n_ev = int(ist[core.S_NEV])
    meta = _run_meta(controller, rate, mem, log, dt, T, n_ticks, ist, fst, saturate, mu, rtol,
                     atol, z0)
    return SimulationResult(
        log=log.finish(), ev_t=ev.t[:n_ev].copy(), ev_kind=ev.kind[:n_ev].copy(),
        ev_z=ev.z[:n_ev].copy(), ev_info=ev.info[:n_ev].copy(), final_state=z.copy(),
        params=params, terrain=terrain, meta=meta, wall_s=wall_s,
        compile_s=compiled.compile_s,
    )


def _run_meta(controller, rate, mem, log, dt, T, n_ticks, ist, fst, saturate, mu, rtol, atol,
              z0) -> dict:
    """The result's metadata: what ran, how, how it ended, the integrator's counts."""
    from .. import __version__  # here, not at import: the package imports this module

    failed = int(ist[core.S_FAIL])
    return {
        "monopod_version": __version__,
        "controller": {"name": controller.name, "actuation": controller.actuation,
                       **controller.info},
        "control_rate_hz": rate,
        "log_rate_hz": mem.log_rate_hz,
        "log_decimation": log.decim,
        "dt": dt,
        "duration": T,
        "end_time": float(fst[core.F_TFAIL]) if failed else n_ticks * dt,
        "failure_code": failed,
        "failure": FAILURES[failed],
        "failure_time": float(fst[core.F_TFAIL]) if failed else None,
        "saturate": bool(saturate),
        "friction": mu if math.isfinite(mu) else "inf",
        "rtol": rtol,
        "atol": atol,
        "final_phase": int(ist[core.S_CONTACT] != core.FLIGHT),
        "final_contact": core.CONTACT_MODES[int(ist[core.S_CONTACT])],
        "initial_state": [float(v) for v in z0],
        # every-tick reductions: the summary does not depend on the log rate
        "tick_reductions": log.reductions(),
        "memory_bound_bytes": mem.bytes,
        "integrator": {
            "method": "Dormand-Prince 5(4), adaptive within each control tick",
            "steps": int(ist[core.S_NSTEP]),
            "rejected_steps": int(ist[core.S_NREJ]),
            "derivative_evaluations": int(ist[core.S_NFEV]),
            "root_finding_iterations": int(ist[core.S_NROOT]),
        },
    }
