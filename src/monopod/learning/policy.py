"""A trained policy: its file, its checks, and the ways to run it (no training extra needed).

A policy file is an ``.npz`` (``allow_pickle=False``) holding

- ``net``: the network as one float64 array (`_laws` layout: layer sizes, the observation's
  mean and std, each layer's weights and biases), evaluated by the numba `mlp_forward`;
- ``meta``: a JSON string: ``format`` (`FORMAT`), ``mode`` ("plain": the action is the
  hip torque and leg force over the robot's limits; "residual": a correction, over
  ``residual_scale`` times the limits, added to the paper's scenario-5 law running at
  1 kHz; with ``base`` "tuned", to the tuned controller's law of the levers
  ``tuned_levers``, recorded whole in the file), ``frame_skip`` (1 ms ticks per action),
  ``obs_size``, ``speed_cm_s``,
  ``physics_hash`` (the robot the policy was trained on), ``algorithm``, ``seed``,
  ``command``, ``steps``, ``wall_s`` and the curriculum reached, ``net_sha256`` (the
  network's bytes, checked on load).

`load_policy(path)` checks all of it and raises one `ParameterError` naming the field;
`LearnedPolicy.controller(terrain, ...)` is the compiled law for `simulate` (the policy
inside the 1 kHz loop), `learned_policy(env)` a policy of `monopod/Hopper-v0`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import ParameterError, check_int

FORMAT = "monopod-policy-1"
MODES = ("plain", "residual")
BASES = ("paper", "tuned")  # the law a residual corrects (a file without `base`: the paper's)
OBS_SIZE = 12  # the observation without terrain lookahead
MAX_LOOKAHEAD = 64
# `at_level_frame_skip`: the ground read for the level test, each side of the foot (about
# two of the gait's strides)
LEVEL_SPAN_CM = 10.0
SHIPPED = "plain"  # the policy `monopod scenario 5 --controller learned` runs (docs/learning.md)
# another policy file in its place wherever no file is named (a sweep's, reproduce's learned
# column), as $MONOPOD_TUNED_FILE names the tuned controller's file
POLICY_ENV = "MONOPOD_POLICY_FILE"


def net_array(layers: list[tuple[np.ndarray, np.ndarray]], mean, std, *,
              squash: bool = False) -> np.ndarray:
    """The flat network array of `_laws.mlp_forward` from [(W (out, in), b (out)), ...]
    (tanh between layers; squash: tanh on the output too)."""
    from ._laws import MAX_WIDTH

    sizes = [int(layers[0][0].shape[1])] + [int(w.shape[0]) for w, _ in layers]
    if max(sizes) > MAX_WIDTH:
        raise ParameterError("net", sizes, f"layers must be at most {MAX_WIDTH} wide")
    parts = [np.array([len(layers), float(squash), *sizes], dtype=float), np.asarray(mean, float),
             np.asarray(std, float)]
    for w, b in layers:
        parts += [np.asarray(w, float).ravel(), np.asarray(b, float)]
    return np.ascontiguousarray(np.concatenate(parts))


def net_parts(net: np.ndarray) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray,
                                          np.ndarray, bool]:
    """`net_array`'s inverse: ([(W (out, in), b (out)), ...], mean, std, squash)."""
    n_layers = int(net[0])
    sizes = [int(s) for s in net[2:n_layers + 3]]
    k = n_layers + 3
    mean, std = net[k:k + sizes[0]], net[k + sizes[0]:k + 2 * sizes[0]]
    k += 2 * sizes[0]
    layers = []
    for a, b in zip(sizes, sizes[1:], strict=False):
        w = net[k:k + a * b].reshape(b, a)
        layers.append((w, net[k + a * b:k + a * b + b]))
        k += a * b + b
    return layers, mean, std, bool(net[1])


def _check_net(net: np.ndarray, obs_size: int) -> list[int]:
    """The layer sizes of a network array, after checking its layout (ParameterError)."""
    if net.ndim != 1 or net.size < 3 or not np.isfinite(net).all():
        raise ParameterError("net", net.shape, "must be a 1-D array of finite numbers")
    n_layers = net[0]
    if n_layers != int(n_layers) or not 1 <= n_layers <= 16 or net.size < n_layers + 3:
        raise ParameterError("net", n_layers, "layer count must be an integer in [1, 16]")
    n_layers = int(n_layers)
    if net[1] not in (0.0, 1.0):
        raise ParameterError("net", net[1], "output squash flag must be 0 or 1")
    sizes = net[2:n_layers + 3]
    if np.any(sizes != np.round(sizes)) or np.any(sizes < 1) or np.any(sizes > 1024):
        raise ParameterError("net", sizes.tolist(), "layer sizes must be integers in [1, 1024]")
    sizes = [int(s) for s in sizes]
    if sizes[0] != obs_size:
        raise ParameterError("net", sizes[0], f"input size must be the observation's, "
                             f"{obs_size}")
    if sizes[-1] != 2:
        raise ParameterError("net", sizes[-1], "output size must be 2 (hip, leg)")
    h = n_layers + 3
    n = h + 2 * sizes[0] + sum(a * b + b for a, b in zip(sizes, sizes[1:], strict=False))
    if net.size != n:
        raise ParameterError("net", net.size, f"must hold {n} numbers for layers {sizes}")
    std = net[h + sizes[0]:h + 2 * sizes[0]]
    if np.any(std <= 0.0):
        raise ParameterError("net", "std", "observation scales must be positive")
    return sizes


@dataclass
class LearnedPolicy:
    """A trained policy (module docstring): `net` and `meta`."""

    net: np.ndarray
    meta: dict
    path: str | None = None
    sizes: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        m = self.meta
        if m.get("format") != FORMAT:
            raise ParameterError("meta.format", m.get("format"), f"must be {FORMAT!r}")
        if m.get("mode") not in MODES:
            raise ParameterError("meta.mode", m.get("mode"), f"must be one of {MODES}")
        for key in ("frame_skip", "level_frame_skip"):
            fs = m.get(key)
            if (fs is None and key == "level_frame_skip") or (
                    not isinstance(fs, bool) and isinstance(fs, int) and 1 <= fs <= 1000):
                continue
            raise ParameterError(f"meta.{key}", fs, "must be an integer in [1, 1000]"
                                 + (" or absent" if key == "level_frame_skip" else ""))
        if m.get("level_frame_skip") is not None and m.get("mode") == "residual":
            raise ParameterError("meta.level_frame_skip", m["level_frame_skip"],
                                 "applies to a plain policy only")
        look = m.setdefault("lookahead", 0)
        if isinstance(look, bool) or not isinstance(look, int) or not 0 <= look <= MAX_LOOKAHEAD:
            raise ParameterError("meta.lookahead", look,
                                 f"must be an integer in [0, {MAX_LOOKAHEAD}]")
        sp_look = m.setdefault("lookahead_spacing_cm", 2.9)
        if not isinstance(sp_look, (int, float)) or not 0.1 <= sp_look <= 290.0:
            raise ParameterError("meta.lookahead_spacing_cm", sp_look, "must be in [0.1, 290] cm")
        if m.get("obs_size") != OBS_SIZE + look:
            raise ParameterError("meta.obs_size", m.get("obs_size"),
                                 f"must be {OBS_SIZE + look} (12 + the lookahead's {look})")
        rs = m.get("residual_scale", 1.0)
        if not isinstance(rs, (int, float)) or not 0.0 < rs <= 1.0:
            raise ParameterError("meta.residual_scale", rs, "must be in (0, 1]")
        base = m.setdefault("base", "paper")
        if base not in BASES:
            raise ParameterError("meta.base", base, f"must be one of {BASES}")
        if base == "tuned":
            if m["mode"] != "residual":
                raise ParameterError("meta.base", base, "a plain policy corrects no law: "
                                     "'tuned' applies to a residual one")
            self._tuned = _tuned_levers(m.get("tuned_levers"))
        sp = m.get("speed_cm_s")
        if not isinstance(sp, (int, float)) or not 0.0 <= sp <= 25.0:
            raise ParameterError("meta.speed_cm_s", sp, "must be in [0, 25] cm/s")
        self.net = np.ascontiguousarray(self.net, dtype=np.float64)
        self.sizes = _check_net(self.net, self.obs_size)
        digest = hashlib.sha256(self.net.tobytes()).hexdigest()
        if m.setdefault("net_sha256", digest) != digest:
            raise ParameterError("meta.net_sha256", m["net_sha256"][:12] + "...",
                                 f"does not match the network's bytes ({digest[:12]}...): "
                                 "the file is corrupt")

    @property
    def mode(self) -> str:
        return self.meta["mode"]

    @property
    def obs_size(self) -> int:
        return int(self.meta["obs_size"])

    @property
    def lookahead(self) -> int:
        return int(self.meta["lookahead"])

    @property
    def frame_skip(self) -> int:
        return int(self.meta["frame_skip"])

    @property
    def residual(self) -> bool:
        return self.mode == "residual"

    @property
    def base(self) -> str:
        """The law a residual corrects: "paper" or "tuned" (`tuned`, its levers)."""
        return self.meta["base"]

    @property
    def tuned(self):
        """The scenario-5 levers of the tuned law under a residual on it (else None)."""
        return getattr(self, "_tuned", None)

    def act(self, obs) -> np.ndarray:
        """The network's action in [-1, 1] for one observation (`obs_size` numbers, the
        environment's units)."""
        from ._laws import mlp_forward

        o = np.ascontiguousarray(obs, dtype=np.float64)
        if o.shape != (self.obs_size,):
            raise ParameterError("obs", o.shape, f"must be {self.obs_size} numbers")
        out = np.empty(2)
        mlp_forward(self.net, o, out)
        return out

    def at_frame_skip(self, frame_skip: int) -> LearnedPolicy:
        """The same plain policy acting every `frame_skip` 1 ms ticks instead of its own
        (its network unchanged: a plain actor maps an observation to an action at any
        rate; the rate it was trained at stays in meta `trained_frame_skip`). A residual
        is refused: its correction was trained against the law at its own rate."""
        frame_skip = check_int("frame_skip", frame_skip, 1, 1000)
        if self.residual and frame_skip != self.frame_skip:
            raise ParameterError("frame_skip", frame_skip, f"must be {self.frame_skip} for "
                                 "a residual policy (the rate its correction was trained at)")
        meta = {**self.meta, "frame_skip": frame_skip}
        meta.setdefault("trained_frame_skip", self.frame_skip)
        return LearnedPolicy(self.net.copy(), meta, self.path)

    @property
    def level_frame_skip(self) -> int | None:
        """The rate over level ground (`at_level_frame_skip`), or None: one rate."""
        return self.meta.get("level_frame_skip")

    def at_level_frame_skip(self, level_frame_skip: int | None) -> LearnedPolicy:
        """The same plain policy acting every `level_frame_skip` 1 ms ticks where the ground
        around its foot is level, at its own rate elsewhere: at each decision the ground
        within LEVEL_SPAN_CM of the foot (the run's terrain map, which the law carries for
        its observation) has no face steeper than `control.tuned.LEVEL_SLOPE_DEG` and
        nothing higher than `LEVEL_RISE_CM` above the ground under the foot (the tuned
        law's test for its level-ground levers). None: one rate. A residual is refused, as
        by `at_frame_skip`."""
        if level_frame_skip is not None:
            level_frame_skip = check_int("level_frame_skip", level_frame_skip, 1, 1000)
            if self.residual:
                raise ParameterError("level_frame_skip", level_frame_skip,
                                     "applies to a plain policy only (a residual's correction "
                                     "was trained against the law at its own rate)")
        meta = {k: v for k, v in self.meta.items() if k != "level_frame_skip"}
        if level_frame_skip is not None:
            meta["level_frame_skip"] = level_frame_skip
        return LearnedPolicy(self.net.copy(), meta, self.path)

    def command_scale(self, params) -> np.ndarray:
        """Normalized hip torque and leg force that action +1 means."""
        return params.tau_limits * float(self.meta.get("residual_scale", 1.0)
                                         if self.residual else 1.0)

    def save(self, path) -> Path:
        """Write the policy file atomically."""
        from ..io import atomic_write

        path = Path(path)
        meta = json.dumps(self.meta, sort_keys=True)

        def write(tmp):
            with open(tmp, "wb") as f:
                np.savez(f, net=self.net, meta=np.array(meta))

        atomic_write(path, write)
        return path

    def check_robot(self, params) -> None:
        """Refuse a robot other than the one the policy was trained on."""
        h = self.meta.get("physics_hash")
        if h is not None and h != params.physics_hash():
            raise ParameterError("policy", self.path or "policy",
                                 f"was trained on robot {h[:12]}..., not this one "
                                 f"({params.physics_hash()[:12]}...)")

    def controller(self, terrain, *, duration: float, gait=None, desired_speed=None):
        """The compiled law (`CompiledController`, force level) running this policy at the
        simulator's 1 kHz tick on `terrain` (the ground the observation's hip height is
        measured over); residual: the paper's scenario-5 law tracking `gait` (default the
        environment's gait at the policy's speed) at `desired_speed` (normalized) under it.
        `duration`: normalized, as `build_controller`'s."""
        from ..simulator.controller import CompiledController
        from . import _laws as L

        gait = gait if gait is not None else policy_gait(self)
        p = gait.robot_params
        self.check_robot(p)
        xs, zs, tan = terrain.arrays()
        head = np.zeros(L.N_LHEAD)
        scale = self.command_scale(p)
        head[L.L_SKIP] = self.frame_skip
        head[L.L_RESIDUAL] = float(self.residual)
        head[L.L_SCALE0:L.L_SCALE1 + 1] = scale
        parts = [head, self.net, np.array([float(tan)]), np.asarray(xs, float),
                 np.asarray(zs, float)]
        head[L.L_NET] = L.N_LHEAD
        head[L.L_NNET] = self.net.size
        head[L.L_TER] = L.N_LHEAD + self.net.size
        head[L.L_NTER] = len(xs)
        head[L.L_ROBOT] = sum(a.size for a in parts)
        parts.append(p.array())
        head[L.L_NLOOK] = self.lookahead
        head[L.L_DXLOOK] = self.meta["lookahead_spacing_cm"] / p.units.factor("length_cm")
        if self.level_frame_skip is not None:
            from ..control.tuned import LEVEL_RISE_CM, LEVEL_SLOPE_DEG

            cm = p.units.factor("length_cm")
            head[L.L_LEVELSKIP] = self.level_frame_skip
            head[L.L_LEVELSPAN] = LEVEL_SPAN_CM / cm
            head[L.L_LEVELTAN] = math.tan(math.radians(LEVEL_SLOPE_DEG))
            head[L.L_LEVELRISE] = LEVEL_RISE_CM / cm
        state = np.zeros(L.N_LSTATE)
        info = {"policy": self.meta, "mode": self.mode}
        if self.residual:
            v = desired_speed if desired_speed is not None else (
                self.meta["speed_cm_s"] / p.units.factor("speed_cm"))
            base = base_law(gait, self.base, self.tuned, terrain, duration=duration,
                            desired_speed=v)
            head[L.L_PAPER] = sum(a.size for a in parts)
            head[L.L_NPAPER] = base.params.size
            parts.append(base.params)
            state = np.concatenate([state, base.state])
        prm = np.concatenate(parts)
        step = L.learned_tuned_step if self.base == "tuned" else L.learned_step
        name = f"learned ({self.mode}{' on the tuned law' if self.base == 'tuned' else ''})"
        # (the tuned law's level motor hold asks for held velocities: its actuation)
        act = base.actuation if self.residual else "force"
        ctl = CompiledController(step, prm, state, act, name, info)
        ctl.base = base if self.residual else None  # the law under the residual
        return ctl


def base_law(gait, base: str, tuned, terrain, *, duration: float, desired_speed: float):
    """The law a residual corrects: scenario 5's, the paper's (`base` "paper") or the tuned
    one of the levers `tuned` reading `terrain`'s map (normalized duration and speed)."""
    from ..scenarios import build_controller, scenario

    kw = {} if base == "paper" else {"controller": "tuned", "tuned": tuned, "terrain": terrain}
    return build_controller(scenario(5), gait, duration=duration, desired_speed=desired_speed,
                            **kw)


def _tuned_levers(lev):
    """The tuned levers a residual on the tuned law records (`meta.tuned_levers`)."""
    from ..control.tuned import _levers_of

    if lev is None:
        raise ParameterError("meta.tuned_levers", None, "a residual on the tuned law must "
                             "record the levers it was trained on")
    try:  # (as a file stores them: JSON, a tuple a list)
        lev = json.loads(json.dumps(lev))
    except (TypeError, ValueError):
        raise ParameterError("meta.tuned_levers", lev, "must be a table of levers") from None
    return _levers_of(lev, "meta.tuned_levers", Path("policy"))


def policy_gait(policy: LearnedPolicy):
    """The gait the policy's environment starts from (and the residual's law tracks)."""
    from ..gaits.library import load_library_gait
    from ..scenarios import nearest_library_speed

    return load_library_gait(nearest_library_speed(policy.meta["speed_cm_s"]),
                             family="clear4cm")


def shipped_policy_path(mode: str = SHIPPED):
    """The path of a policy shipped in the package (`monopod/data/policies`)."""
    if mode not in MODES:
        raise ParameterError("mode", mode, f"must be one of {MODES}")
    return resources.files("monopod") / "data" / "policies" / f"hopper_{mode}.npz"


def packaged_policies() -> list[str]:
    """The names of the policies shipped in the package (`load_policy(NAME)` loads one)."""
    d = Path(str(shipped_policy_path())).parent
    return sorted(f.stem for f in d.glob("*.npz"))


def policy_source(path=None) -> str:
    """Which file `load_policy(path)` reads, as a person would name it: `path`, else
    $MONOPOD_POLICY_FILE, else the shipped policy (`SHIPPED`) by its file name."""
    if path is not None:
        return str(path)
    return os.environ.get(POLICY_ENV) or f"hopper_{SHIPPED}.npz (shipped)"


def load_policy(path=None) -> LearnedPolicy:
    """A policy file (default: $MONOPOD_POLICY_FILE, else the shipped policy, `SHIPPED`),
    checked (module docstring)."""
    field_name = "policy"
    if path is None and os.environ.get(POLICY_ENV):
        path, field_name = os.environ[POLICY_ENV], POLICY_ENV
    if path is None:
        path = shipped_policy_path()
    p = Path(str(path))
    if not p.is_file() and p.name == str(path):  # a packaged policy by its name
        packaged = Path(str(shipped_policy_path())).with_name(p.stem + ".npz")
        if packaged.is_file():
            p = packaged
    if not p.is_file():
        raise ParameterError(field_name, str(p), "is not a file (nor a packaged policy: "
                             f"{', '.join(packaged_policies())})")
    try:
        with np.load(p, allow_pickle=False) as z:
            if set(z.files) != {"net", "meta"}:
                raise ParameterError("policy", str(p), f"must hold 'net' and 'meta', has "
                                     f"{sorted(z.files)}")
            net = z["net"]
            meta = json.loads(str(z["meta"]))
    except ParameterError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, KeyError, EOFError) as e:
        raise ParameterError("policy", str(p), f"is not a readable policy file ({e})") from None
    if not isinstance(meta, dict):
        raise ParameterError("policy", str(p), "meta must be a JSON object")
    if net.dtype != np.float64:
        raise ParameterError("net", str(net.dtype), "must be float64")
    return LearnedPolicy(net, meta, path=str(p))


class LearnedEnvPolicy:
    """A policy of `monopod/Hopper-v0` (force level): `policy(obs) -> action`.

    plain: the network's action, held over the policy's frame_skip ticks (the environment
    at frame_skip 1, the action recomputed every policy step, or at the policy's own
    frame_skip); residual: the environment at frame_skip 1, the paper's (or the tuned) law
    every tick (`envs.policies.paper_policy`) plus the network's correction held over the policy's
    frame_skip ticks, clipped to the limits (training did not clip the sum)."""

    def __init__(self, env, policy: LearnedPolicy | None = None) -> None:
        from ..envs.policies import _base, paper_policy

        self.env = u = _base(env)
        self.policy = policy or load_policy()
        cfg = u.config
        self.policy.check_robot(cfg.params)
        if self.policy.level_frame_skip is not None:
            raise ParameterError("level_frame_skip", self.policy.level_frame_skip,
                                 "applies in `simulate`'s loop only (the environment policy "
                                 "asks at one rate): use policy.at_level_frame_skip(None)")
        fs = cfg.frame_skip
        if fs != 1 and (self.policy.residual or fs != self.policy.frame_skip):
            need = "1" if self.policy.residual else f"1 or {self.policy.frame_skip}"
            raise ParameterError("frame_skip", fs, f"must be {need} for this "
                                 f"{self.policy.mode} policy")
        if cfg.terrain_lookahead != self.policy.lookahead:
            raise ParameterError("terrain_lookahead", cfg.terrain_lookahead,
                                 f"must be the policy's, {self.policy.lookahead}")
        if self.policy.lookahead and not math.isclose(
                cfg.lookahead_spacing_cm, self.policy.meta["lookahead_spacing_cm"]):
            raise ParameterError("lookahead_spacing_cm", cfg.lookahead_spacing_cm,
                                 f"must be the policy's, "
                                 f"{self.policy.meta['lookahead_spacing_cm']} cm")
        self._every = self.policy.frame_skip // fs
        self._lim = cfg.params.tau_limits
        self._scale = self.policy.command_scale(cfg.params) / self._lim
        self._paper = (None if not self.policy.residual else paper_policy(env) if
                       self.policy.base == "paper" else paper_policy(
                           env, controller="tuned", tuned=self.policy.tuned))
        self._k = 0
        self._held = np.zeros(2)
        self._episode = -1

    def __call__(self, obs) -> np.ndarray:
        if self._episode != self.env.episodes:
            self._episode = self.env.episodes
            self._k = 0
        if self._k % self._every == 0:
            self._held = self.policy.act(np.asarray(obs, float)) * self._scale
        self._k += 1
        if self._paper is None:
            return self._held.copy()
        self._paper(obs)
        return np.clip(self._paper.command / self._lim + self._held, -1.0, 1.0)


def learned_policy(env, policy: LearnedPolicy | str | None = None) -> LearnedEnvPolicy:
    """The shipped (or a given) learned policy acting through `env` (`LearnedEnvPolicy`)."""
    if policy is None or isinstance(policy, (str, Path)):
        policy = load_policy(policy)
    return LearnedEnvPolicy(env, policy)

