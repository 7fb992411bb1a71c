"""Many monopods stepped together inside the compiled simulator (no Gymnasium needed).

`HopperBatch(num_envs, HopperConfig(...))` holds the simulator state of `num_envs` robots,
each on its own terrain, and `step(action)` advances all of them by `frame_skip` control
ticks of the simulator's compiled loop with each robot's action held, in one compiled call
(`_kernels.batch_step`). The Gymnasium environments (`MonopodHopperEnv`, one robot;
`MonopodHopperVectorEnv`, many) are thin layers over it; the observation, action, reward and
termination are defined here and documented in `monopod.envs.hopper` and docs/envs.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import _compiling
from .. import terrain as terrain_mod
from ..errors import ParameterError, check_int, check_range
from ..simulator import core, run_options
from ..simulator.controller import controller_callback
from ..simulator.result import stride_starts
from ..terrain_spec import OPTIONS as TERRAIN_OPTIONS
from ..terrain_spec import TerrainSpec, kind_of
from . import _kernels as _k

ACTION_MODES = ("force", "motor")
OBS_NAMES = ("hip height above the terrain [l0]", "pitch phi [rad]", "hip angle alpha [rad]",
             "leg length l [l0]", "x' [sqrt(g l0)]", "y' [sqrt(g l0)]", "phi' [rad/sqrt(l0/g)]",
             "alpha' [rad/sqrt(l0/g)]", "l' [sqrt(g l0)]", "hip motor position u_alpha [rad]",
             "leg motor position u_l [l0]", "contact phase (0 flight, 1 stance)")
N_OBS_STATE = len(OBS_NAMES)
assert N_OBS_STATE == _k.OB_LOOK  # the kernels' observation layout
# motor-level action range: the joint's working range plus the spring deflection at which
# the actuator's limit effort is reached (hip +-45 deg, leg +-0.5 l0, the fall limits)
MOTOR_JOINT_RANGE = (math.pi / 4.0, 0.5)
# event buffer per robot and step: never full in practice (grown if it is)
EVENT_CAP_PER_TICK = 48
EVENT_CAP_MAX = 4096


class _Sum(terrain_mod.Composite):
    """`terrain.Composite` with the parts' profiles summed by a compiled loop: the same
    breakpoints and heights (the same `terrain.height` on each), without a Python call per
    breakpoint (a rough slope has thousands: 6 ms per new ground in Python)."""

    def __post_init__(self) -> None:
        parts: list[terrain_mod.Terrain] = []
        for t in self.parts:
            parts.extend(t.parts if isinstance(t, terrain_mod.Composite) else [t])
        object.__setattr__(self, "parts", tuple(parts))
        xs = np.unique(np.concatenate([t.xs for t in parts]))
        zs = np.zeros_like(xs)
        for t in parts:
            _k.add_heights(xs, t.xs, t.zs, zs)
        object.__setattr__(self, "tan_slope", float(sum(t.tan_slope for t in parts)))
        object.__setattr__(self, "xs", xs)
        object.__setattr__(self, "zs", zs)


@dataclass(frozen=True)
class HopperConfig:
    """The environment's settings (SI where a person sets them); checked on construction.

    sigma_cm: rough ground's standard deviation [cm] (0: no roughness); spacing_cm: its
    sample spacing [cm]; slope_deg: the ground's slope [deg] (> 0 uphill); seed: the rough
    ground's seed (None: a new ground drawn from the environment's generator at each reset);
    join: how rough ground's samples are joined, "linear" or "steps"; riser_mm: the steps'
    riser width [mm] (None: 1 mm); the terrain's ranges and rules are monopod.terrain_spec's;
    friction: the foot's Coulomb coefficient (inf: the pinned foot); speed_cm_s: the desired
    forward speed [cm/s], also choosing the start (the apex of the `clear4cm` library gait
    nearest to it, scenario 5's gait); frame_skip: 1 kHz control ticks per step;
    action_mode: "force" or "motor"; terrain_lookahead: terrain heights in the observation
    (0: none), every lookahead_spacing_cm from the foot forward; max_episode_s: the time
    limit [s]; reset_noise_scale: uniform noise on the start's y, phi, alpha, l and velocities
    (normalized units); rewards: speed_reward_weight [1/s], speed_scale_cm_s [cm/s],
    energy_cost_weight [1/J], healthy_reward [1/s]; rtol: the integrator's relative
    tolerance (atol = rtol / 10; default 1e-6, where `simulate`'s is 1e-9: events are
    located exactly at any tolerance, and at the 1 kHz tick 1e-6 follows the 1e-12
    trajectory to 2e-10 over 3 s, docs/results.md "What the tolerance buys"; 1.2-1.9 times
    the steps per second).
    """

    sigma_cm: float = 0.0
    spacing_cm: float = TERRAIN_OPTIONS["spacing_cm"].default
    slope_deg: float = 0.0
    seed: int | None = None
    join: str = TERRAIN_OPTIONS["join"].default
    riser_mm: float | None = None
    friction: float = 1.0
    speed_cm_s: float = 14.5
    frame_skip: int = 10
    action_mode: str = "force"
    terrain_lookahead: int = 0
    lookahead_spacing_cm: float = 2.9
    max_episode_s: float = 20.0
    reset_noise_scale: float = 0.005
    speed_reward_weight: float = 1.0
    speed_scale_cm_s: float = 10.0
    energy_cost_weight: float = 0.2
    healthy_reward: float = 1.0
    rtol: float = 1e-6
    derived: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        from ..gaits.library import load_library_gait
        from ..scenarios import nearest_library_speed
        from ..simulator import check_friction, well_posed_friction

        self.terrain_spec(0)  # the terrain's one validation (monopod.terrain_spec)
        mu = check_friction(self.friction)
        check_range("speed_cm_s", self.speed_cm_s, 0.0, 25.0, unit="cm/s")
        check_int("frame_skip", self.frame_skip, 1, 1000)
        if self.action_mode not in ACTION_MODES:
            raise ParameterError("action_mode", self.action_mode, f"must be one of {ACTION_MODES}")
        check_int("terrain_lookahead", self.terrain_lookahead, 0, 1000)
        check_range("lookahead_spacing_cm", self.lookahead_spacing_cm, 0.1, 290.0, unit="cm")
        check_range("max_episode_s", self.max_episode_s, 0.0, 1e5, lo_open=True, unit="s")
        check_range("reset_noise_scale", self.reset_noise_scale, 0.0, 0.1)
        for name in ("speed_reward_weight", "energy_cost_weight", "healthy_reward"):
            check_range(name, getattr(self, name), 0.0)
        check_range("speed_scale_cm_s", self.speed_scale_cm_s, 0.0, lo_open=True, unit="cm/s")
        check_range("rtol", self.rtol, 1e-12, 1e-3)

        gait = load_library_gait(nearest_library_speed(self.speed_cm_s), family="clear4cm")
        p = gait.robot_params
        if math.isfinite(mu) and mu > 2.0 and mu > (mu_star := well_posed_friction(p)):
            import warnings

            warnings.warn(  # as `simulate` warns
                f"friction mu = {mu:g} is above the range in which sliding is always well "
                f"posed for this robot (mu* = {mu_star:.2f}): a sliding foot may meet "
                "Painleve's paradox, which ends the episode as an inconsistent contact",
                stacklevel=3)
        u = p.units
        lim = p.tau_limits
        if self.action_mode == "force":
            scale = lim.copy()
        else:
            scale = np.array(MOTOR_JOINT_RANGE) + lim / np.array([p.k_alpha, p.k_l])
        dt = 1e-3 / u.time_s
        self.derived.update(
            gait=gait, params=p, units=u, mu=mu, dt=dt, scale=scale,
            n_max=int(math.ceil(self.max_episode_s / u.time_s / dt - 1e-9)),
            cm=u.factor("length_cm"), speed_cm=u.factor("speed_cm"),
        )

    @property
    def params(self):
        return self.derived["params"]

    @property
    def gait(self):
        return self.derived["gait"]

    @property
    def obs_size(self) -> int:
        return N_OBS_STATE + self.terrain_lookahead

    @property
    def action_scale(self) -> np.ndarray:
        """What action +1 means per joint: force level (hip N m, leg N) or motor level (hip
        rad, leg l0), normalized units (the SI values in `action_scale_si`)."""
        return self.derived["scale"]

    def action_scale_si(self) -> tuple[float, float]:
        u, s = self.derived["units"], self.derived["scale"]
        if self.action_mode == "force":
            return float(s[0] * u.torque_Nm), float(s[1] * u.force_N)
        return float(s[0]), float(s[1] * u.factor("length_cm"))

    def terrain_spec(self, seed: int | None) -> TerrainSpec:
        """The ground of an episode in SI (seed: the rough ground's when it is drawn per
        reset): the kind from sigma_cm and slope_deg (0: none); the rough options, which are
        refused on smooth ground (a seed, a spacing or a join other than the defaults), and
        riser_mm, refused unless join is "steps"."""
        rough = self.sigma_cm != 0.0
        default = {n: o.default for n, o in TERRAIN_OPTIONS.items()}
        kw = {"slope_deg": self.slope_deg or None, "sigma_cm": self.sigma_cm or None,
              "spacing_cm": self.spacing_cm if rough or self.spacing_cm != default[
                  "spacing_cm"] else None,
              "join": self.join if rough or self.join != default["join"] else None,
              "riser_mm": self.riser_mm,
              "seed": (self.seed if self.seed is not None else seed) if rough else self.seed}
        return TerrainSpec(kind_of(self.slope_deg, self.sigma_cm), **kw,
                           _kind_text=lambda k: f"{k} ground (sigma_cm {self.sigma_cm}, "
                           f"slope_deg {self.slope_deg})")

    def terrain(self, seed: int | None) -> terrain_mod.Terrain:
        """The ground of an episode (seed: the rough ground's, when it is drawn per reset)."""
        rough = self.sigma_cm > 0.0
        fixed = self.seed is not None or not rough  # one ground for every episode: kept
        if fixed and "terrain" in self.derived:
            return self.derived["terrain"]
        spec = self.terrain_spec(int(seed or 0))
        if spec.kind == "rough-slope":  # as TerrainSpec.build's, summed faster
            ter = TerrainSpec("rough", **{n: v for n, v in spec.to_dict().items()
                                          if n not in ("kind", "slope_deg")}
                              ).build(self.params)
            ter = _Sum((terrain_mod.Slope(self.slope_deg), ter))
        else:
            ter = spec.build(self.params)
        if fixed:
            self.derived["terrain"] = ter
        return ter

    def start_state(self, ter: terrain_mod.Terrain, noise: np.ndarray | None = None
                    ) -> np.ndarray:
        """The state vector z (layout `simulator.core.STATE`) of the gait's apex over `ter`
        (scenario 5's start, `scenarios.initial_state`), plus noise on q[1:] and q'
        (9 numbers, normalized); the accounts at zero."""
        from ..gaits.floquet import gait_apex

        if "apex" not in self.derived:
            za = np.zeros(core.NZ)
            za[:12] = gait_apex(self.gait)
            self.derived["apex"] = za
        last = self.derived.get("start")
        if last is not None and last[0] is ter:
            z = last[1].copy()
        else:
            z = self.derived["apex"].copy()
            z[1] += ter.height(float(z[0]))  # as `scenarios.initial_state`
            self.derived["start"] = (ter, z.copy())
        if noise is not None:
            z[1:5] += noise[:4]
            z[5:10] += noise[4:9]
        return z


class HopperBatch:
    """`num_envs` robots stepped together inside the compiled simulator.

    reset(i, terrain, state) starts robot i; step(action) advances every running robot by
    one environment step (action: (num_envs, 2) in [-1, 1]) and returns (obs, reward,
    terminated, truncated); what else the step measured is in the `last_*` arrays,
    `last_strides[i]` and `episode_summary(i)`. A robot that ended stays put (its rows are
    not stepped) until reset."""

    def __init__(self, num_envs: int, config: HopperConfig) -> None:
        self.n = n = check_int("num_envs", num_envs, 1, 100000)
        self.cfg = cfg = config
        d = cfg.derived
        self.p = cfg.params.array()
        self.dt = d["dt"]
        self.units = d["units"]
        self.skip = cfg.frame_skip
        act = core.FORCE if cfg.action_mode == "force" else core.MOTOR
        lim = cfg.params.tau_limits
        mu = d["mu"]
        self.opts = run_options(rtol=cfg.rtol, atol=cfg.rtol * 0.1, mu=mu, saturate=False,
                                act=act, tau_limits=lim, dt=self.dt)
        self.scale = np.ascontiguousarray(cfg.action_scale, dtype=float)
        with _compiling.phase("the environment's numba kernels"):  # said, if it compiles
            self.ctrl = controller_callback(_k.held_command)
        self.Z = np.zeros((n, core.NZ))
        self.IST = np.zeros((n, core.N_IST), dtype=np.int64)
        self.FST = np.zeros((n, core.N_FST))
        self.CMD = np.zeros((n, core.N_CMD))
        self.CPRM = np.zeros((n, _k.N_HELD))
        self.CST = np.zeros((n, 1))
        self.LOG = np.zeros((n, self.skip, core.NCOL))
        cap = core.EV_MARGIN + min(EVENT_CAP_PER_TICK * self.skip, EVENT_CAP_MAX)
        self._check_memory(cap)
        self._alloc_events(cap)
        self.terrains: list[terrain_mod.Terrain | None] = [None] * n
        self.XS = np.zeros(n)
        self.ZS = np.zeros(n)
        self.OFF = np.arange(n + 1, dtype=np.int64)
        self.TAN = np.zeros(n)
        self.OBS = np.zeros((n, cfg.obs_size))
        self.XCOM = np.zeros(n)
        self.running = np.zeros(n, dtype=bool)
        self.status = np.zeros(n, dtype=np.int64)
        self.n_td = np.zeros(n, dtype=np.int64)
        self.action = np.zeros((n, 2))
        self.z0 = np.zeros((n, core.NZ))
        # last touch-down that starts a stride: t, contact x, W+ hip, W+ leg, slip, impact loss
        self.last_td = np.full((n, 6), np.nan)
        self.apex_seen = np.zeros(n, dtype=bool)  # an apex since the last stride's start
        self.episode = np.zeros((n, 3))  # strides, their W+, their |distance|
        self.n_look = cfg.terrain_lookahead
        self.dx_look = cfg.lookahead_spacing_cm / d["cm"]
        self.OUT = np.zeros((n, _k.N_OUT))  # per step and robot: reward, ending, terms
        self._x_prev = np.zeros(n)
        self._w_prev = np.zeros(n)
        self.last_strides: list[list[dict]] = [[] for _ in range(n)]
        self._had_strides: list[int] = []
        self.n_max = d["n_max"]
        u = self.units
        self.wts = np.array([cfg.speed_reward_weight, cfg.speed_cm_s, cfg.speed_scale_cm_s,
                             cfg.energy_cost_weight, cfg.healthy_reward, u.time_s,
                             d["speed_cm"], u.energy_J])
        self._entry = None
        self._chunk = None

    def _check_memory(self, cap: int) -> None:
        """Refuse a batch whose arrays would not fit in 80 % of the available memory."""
        from ..simulator.recorder import EVENT_BYTES, ROW_BYTES, _gib, available_memory_bytes

        per = self.skip * ROW_BYTES + cap * EVENT_BYTES + 8 * (core.NZ * 2 + 64)
        need = self.n * per
        avail = available_memory_bytes()
        if avail is not None and need > 0.8 * avail:
            raise ParameterError("num_envs", self.n, f"needs {_gib(need)} ({_gib(per)} per "
                                 f"robot at frame_skip {self.skip}), over 80 % of the "
                                 f"available memory ({_gib(avail)}); use at most "
                                 f"{int(0.8 * avail // per)} robots")

    def _alloc_events(self, cap: int) -> None:
        n = self.n
        self.EVT = np.zeros((n, cap))
        self.EVK = np.zeros((n, cap), dtype=np.int64)
        self.EVZ = np.zeros((n, cap, core.NZ))
        self.EVI = np.zeros((n, cap, core.N_EV_INFO))

    def _grow_events(self) -> None:
        old = (self.EVT, self.EVK, self.EVZ, self.EVI)
        cap = old[0].shape[1]
        self._alloc_events(2 * cap)
        for new, o in zip((self.EVT, self.EVK, self.EVZ, self.EVI), old, strict=True):
            new[:, :cap] = o

    # -- terrain ------------------------------------------------------------------------------
    def _set_terrain(self, i: int, ter: terrain_mod.Terrain) -> None:
        xs, zs, tan = ter.arrays()
        a, b = self.OFF[i], self.OFF[i + 1]
        if b - a == xs.size:  # same number of breakpoints (any seed of one kind): in place
            self.XS[a:b] = xs
            self.ZS[a:b] = zs
        else:
            sizes = np.diff(self.OFF)
            sizes[i] = xs.size
            parts_x = [self.XS[self.OFF[j]:self.OFF[j + 1]] if j != i else xs
                       for j in range(self.n)]
            parts_z = [self.ZS[self.OFF[j]:self.OFF[j + 1]] if j != i else zs
                       for j in range(self.n)]
            self.XS = np.ascontiguousarray(np.concatenate(parts_x), dtype=float)
            self.ZS = np.ascontiguousarray(np.concatenate(parts_z), dtype=float)
            self.OFF = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.TAN[i] = tan
        self.terrains[i] = ter

    # -- episodes -----------------------------------------------------------------------------
    def reset(self, i: int, ter: terrain_mod.Terrain, state) -> np.ndarray:
        """Start robot i on `ter` from `state` (a state vector z, as `HopperConfig.
        start_state` gives, or a `monopod.State`), in flight; returns its observation."""
        if hasattr(state, "vector"):
            if state.phase != "flight":
                raise ParameterError("state.phase", state.phase, "must be 'flight'")
            z = state.vector()
        else:
            z = np.asarray(state, dtype=np.float64)
            if z.shape != (core.NZ,) or not np.isfinite(z).all():
                raise ParameterError("state", z.shape, f"must be {core.NZ} finite numbers")
        if self.terrains[i] is not ter:
            self._set_terrain(i, ter)
        with _compiling.phase("the environment's numba kernels"):  # said, if it compiles
            gap = _k.reset_one(i, z, *self._bundles())
        if not gap >= 0.0:
            raise ParameterError("state", z[:5].tolist(),
                                 f"puts the foot {-gap:.3g} l0 below the terrain")
        self.running[i] = True
        self.last_td[i] = np.nan
        self.apex_seen[i] = False
        self.episode[i] = 0.0
        self.last_strides[i] = []
        return self.OBS[i]

    def observe(self) -> np.ndarray:
        """Every robot's observation, recomputed from its state (OBS)."""
        _k.batch_observe(*self._bundles())
        return self.OBS

    def _bundles(self) -> tuple:
        """The kernels' bundles (Env, Grounds, Robots) over the batch's current arrays (the
        terrain and event arrays are replaced when they grow)."""
        env = _k.Env(self.p, self.opts, self.skip, self.n_max, self.scale, self.wts, self.n_look,
                     self.dx_look)
        gr = _k.Grounds(self.XS, self.ZS, self.OFF, self.TAN)
        r = _k.Robots(self.Z, self.z0, self.IST, self.FST, self.CMD, self.CPRM, self.CST,
                      self.LOG, self.EVT, self.EVK, self.EVZ, self.EVI, self.OUT, self.OBS,
                      self.XCOM, self._x_prev, self._w_prev, self.status, self.n_td)
        return env, gr, r

    def _kernel(self, fresh: bool, active: np.ndarray) -> None:
        bundles = self._bundles()
        if self._entry is None:
            with _compiling.phase("the environment's numba kernels"):  # said, if it compiles
                if self._chunk is None:  # the loop for robot 0's argument types (all alike)
                    c, model, run = _k.chunk_bundles.py_func(0, *bundles)
                    self._chunk = core.KernelAddress(core.run_chunk, self.ctrl, c, self.Z[0],
                                                     0, model, run, self.LOG[0], 0)
                _k.batch_step(self.ctrl, self._chunk, self.action, fresh, active, *bundles)
            # later calls skip the dispatcher's type resolution (~10 us per call; the
            # argument types never change)
            sigs = list(_k.batch_step.overloads.values())
            self._entry = sigs[0].entry_point if len(sigs) == 1 else None
        else:
            self._entry(self.ctrl, self._chunk, self.action, fresh, active, *bundles)

    def step(self, action: np.ndarray, active: np.ndarray | None = None):
        """One environment step of every running robot (or of those in `active`):
        returns (obs, reward, terminated, truncated) over all robots (views of the batch's
        arrays, valid until the next call; 0 and False for robots not stepped)."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.n, 2):
            raise ParameterError("action", a.shape, f"must have shape ({self.n}, 2)")
        if not np.isfinite(a).all():
            raise ParameterError("action", a.tolist(), "must be finite numbers in [-1, 1]")
        self.action[:] = a
        act = self.running if active is None else (self.running & active)
        self._kernel(True, act)
        st = self.status
        while st.max() == core.STATUS_GROW:
            grow = st == core.STATUS_GROW
            self._grow_events()
            self._kernel(False, grow)
        out = self.OUT
        reward = out[:, _k.O_REWARD]
        terminated = out[:, _k.O_TERM] > 0.0
        truncated = out[:, _k.O_TRUNC] > 0.0
        ls = self.last_strides
        for i in self._had_strides:  # the strides of the previous step
            ls[i] = []
        self._had_strides = []
        td = self.n_td
        if td.max() > 0:
            for i in np.flatnonzero(act & (td > 0)):
                self._collect_strides(int(i))
                if ls[i]:
                    self._had_strides.append(int(i))
        ended = terminated | truncated
        if ended.any():
            self.running &= ~ended
        return self.OBS, reward, terminated, truncated

    @property
    def last_terms(self) -> np.ndarray:
        """The last step's reward terms per robot: speed, energy, healthy (as they add)."""
        return self.OUT[:, _k.O_R_SPEED:_k.O_R_ALIVE + 1]

    @property
    def last_speed_cm_s(self) -> np.ndarray:
        """The centre of mass's mean forward speed over the last step [cm/s]."""
        return self.OUT[:, _k.O_SPEED_CM]

    @property
    def last_work_J(self) -> np.ndarray:
        """Positive motor work of the last step [J]."""
        return self.OUT[:, _k.O_WORK_J]

    @property
    def last_dt_alive(self) -> np.ndarray:
        """How long each robot was up during the last step [normalized time]."""
        return self.OUT[:, _k.O_DUR]

    # -- strides ------------------------------------------------------------------------------
    def _collect_strides(self, i: int) -> None:
        """Strides completed in robot i's last step (touch-down to touch-down; a touch-and-go
        starts none, nor a touch-down before an apex since the last stride began), as
        `SimulationResult.strides` counts them; SI."""
        n = int(self.IST[i, core.S_NEV])
        kind, t, z, info = self.EVK[i, :n], self.EVT[i, :n], self.EVZ[i, :n], self.EVI[i, :n]
        u = self.units
        cm = self.cfg.derived["cm"]
        out = []
        starts, seen = stride_starts(kind, t, first=not np.isfinite(self.last_td[i, 0]),
                                     apex_seen=bool(self.apex_seen[i]))
        self.apex_seen[i] = seen
        for k in starts:
            prev = self.last_td[i]
            rec = np.array([t[k], info[k, core.I_PCX], z[k, core.W_POS_A], z[k, core.W_POS_L],
                            z[k, core.SLIP], info[k, core.I_LOSS]])
            if np.isfinite(prev[0]):
                dur = rec[0] - prev[0]
                dist = rec[1] - prev[1]
                wj = rec[2:4] - prev[2:4]
                wt = float(wj.sum())
                self.episode[i, 0] += 1
                self.episode[i, 1] += wt
                self.episode[i, 2] += abs(dist)
                out.append({
                    "t_start_s": float(prev[0] * u.time_s),
                    "duration_s": float(dur * u.time_s),
                    "distance_cm": float(dist * cm),
                    "speed_cm_s": float(dist / dur * self.cfg.derived["speed_cm"])
                    if dur > 0 else math.nan,
                    "positive_work_J": wt * u.energy_J,
                    "positive_work_hip_J": float(wj[0] * u.energy_J),
                    "positive_work_leg_J": float(wj[1] * u.energy_J),
                    "impact_loss_J": float(prev[5] * u.energy_J),
                    "slip_cm": float((rec[4] - prev[4]) * cm),
                    "cot": wt / abs(dist) if abs(dist) > 1e-12 else math.nan,
                })
            self.last_td[i] = rec
        self.last_strides[i] = out

    def episode_summary(self, i: int) -> dict:
        """The episode of robot i so far, SI: duration, distance and average speed of the
        hip, strides, mean positive motor work per stride, cost of transport, outcome."""
        u = self.units
        cm = self.cfg.derived["cm"]
        fail = int(self.IST[i, core.S_FAIL])
        t_end = self.FST[i, core.F_TFAIL] if fail else self.IST[i, core.S_TICK] * self.dt
        dx = self.Z[i, core.IQ] - self.z0[i, core.IQ]
        n_st, w_st, d_st = self.episode[i, :3]
        from ..simulator.result import FAILURES

        return {
            "duration_s": float(t_end * u.time_s),
            "distance_cm": float(dx * cm),
            "average_speed_cm_s": float(dx / t_end * self.cfg.derived["speed_cm"])
            if t_end > 0 else 0.0,
            "strides": int(n_st),
            "energy_per_stride_J": float(w_st / n_st * u.energy_J) if n_st else None,
            "cot": float(w_st / d_st) if d_st > 1e-12 else None,
            "positive_motor_work_J": float((self.Z[i, core.W_POS_A] + self.Z[i, core.W_POS_L])
                                           * u.energy_J),
            "fell": bool(fail),
            "failure": FAILURES[fail],
        }
