"""The paper's controller (Fig. 2), wired from its blocks, compiled into the simulator loop.

    paper_step(t, q, qd, u, phase, prm, st, cmd)       (the simulator's controller interface)
        inputs t, q, q', motor positions u (unused: the SEA force loop), the contact phase
        (0 flight, 1 stance); memory st; output cmd[0:2] = joint torque/force (force level).

Per control tick, in the order of Fig. 2:

1. speed regulator, once per stride: at the first detected touch-down after a flight apex
   (the apex: the centre of mass stops rising), the average speed of the centre of mass
   since the previous such touch-down ticks the SOC (`regulator`), which integrates u;
2. trajectory modifier clock: restart at the nominal phase start after a transition,
   continuation into the next phase's samples (`modifier.modifier_clock`);
3. trajectory source: the gait's q, q', q'' at that stride time (`trajectory`);
4. flight laws: Raibert's attack angle (eq. 16, with the regulator's u through psi) on the
   hip angle; then the soft transition (eqs. 11-14, arc on the leg length) to q_des;
5. stance: the feedback acceleration on (phi, alpha, l) (eq. 9) added to the desired one,
   mapped to the pinned robot's q'' and passed through the projected inverse dynamics
   (eq. 10); flight: the feed-forward of the unconstrained model (scenarios 2, 3) plus the
   torque PD (eq. 15).

The controller owns its dynamics workspace (carved from its state array: no allocation
per tick) and writes what it decided (q_des, q'_des, q''_des, tau_ff, tau_fb, the contact
force it expects, the stride time, u) into its state; `replay_decisions` re-runs the law on
a result's logged ticks to recover them, since the law sees exactly the logged state.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from .. import _jitcache
from .. import params as _params
from ..errors import ParameterError, check_range
from ..model import _generated as _gen
from ..model import dynamics as _dyn
from ..model._generated import com, com_velocity
from ..model.dynamics import sea_motor_velocity_for_torque
from ..params import N_P, RobotParams
from ..simulator.controller import LAW_ACTUATIONS, CompiledController
from . import feedback as _fb
from . import feedforward as _ff
from . import modifier as _mod
from . import regulator as _reg
from . import trajectory as _trj
from .feedback import FB, feedback_gains, feedback_params, flight_pd, stance_pd
from .feedforward import (
    WS_SIZE,
    feedforward_flight,
    feedforward_stance,
    stance_acceleration,
    stance_weighted,
    workspace_in,
)
from .layout import Layout
from .modifier import (
    CONTINUATIONS,
    DERIVATIVES,
    EXTRAPOLATE,
    M_RAIBERT,
    M_SOFT,
    MOD,
    MS,
    MS_CMDPREV,
    RAIBERT_PITCH,
    Sample,
    anchor_transition,
    command_continuity,
    modifier_clock,
    modifier_params,
    modifier_state,
    overrun,
    raibert_attack,
    soft_transition,
)
from .regulator import R_ACTIVE, REG, RS, RS_U, regulator_params, regulator_state, regulator_tick
from .trajectory import INTERPOLATIONS, trajectory_params, trajectory_sample

_jitcache.guard(__file__, _fb.__file__, _ff.__file__, _mod.__file__, _reg.__file__,
                _trj.__file__, _gen.__file__, _dyn.__file__, _params.__file__)

CTL = Layout("paper_controller", [
    ("robot", N_P), ("ff_stance", 1), ("ff_flight", 1), ("fb_stance", 1), ("fb_flight", 1),
    ("fb", FB.size), ("mod", MOD.size), ("reg", REG.size), ("motor_out", 1),
    ("stance_w", 3),
])
(C_ROBOT, C_FFS, C_FFF, C_FBS, C_FBF, C_FB, C_MOD, C_REG,
 C_MOTOR_OUT, C_STANCE_W) = (CTL.fields[f][0] for f in CTL.fields)
C_TRJ = CTL.size  # the trajectory table follows
N_FB, N_MOD, N_REG, N_MS, N_RS = FB.size, MOD.size, REG.size, MS.size, RS.size
ST = Layout("paper_controller_state", [
    ("ms", MS.size), ("rs", RS.size), ("ws", WS_SIZE),
    ("stride_t", 1), ("stride_x", 1), ("touchdowns", 1),
    ("q_opt", 5), ("qd_opt", 5), ("qdd_opt", 5),
    ("q_des", 5), ("qd_des", 5), ("qdd_des", 5), ("thdd", 3), ("qacc", 5),
    ("tau_ff", 2), ("tau_fb", 2), ("lam", 2), ("v2", 2), ("t_stride", 1), ("u_reg", 1),
    ("v_stride", 1), ("ud", 2), ("apex", 2),
])
(S_MS, S_RS, S_WS, S_STRT, S_STRX, S_NTD, S_QOPT, S_QDOPT, S_QDDOPT, S_QDES, S_QDDES,
 S_QDDDES, S_THDD, S_QACC, S_TFF, S_TFB, S_LAM, S_V2, S_TSTRIDE, S_UREG,
 S_VSTR, S_UD, S_APEX) = (ST.fields[f][0] for f in ST.fields)


@njit(cache=True)
def paper_step(t, q, qd, u, phase, prm, st, cmd):
    """One control tick of the paper's controller (module docstring)."""
    p = prm[C_ROBOT:C_ROBOT + N_P]
    fb = prm[C_FB:C_FB + N_FB]
    mod = prm[C_MOD:C_MOD + N_MOD]
    reg = prm[C_REG:C_REG + N_REG]
    trj = prm[C_TRJ:]
    ms = st[S_MS:S_MS + N_MS]
    rs = st[S_RS:S_RS + N_RS]
    ws = workspace_in(st, S_WS)
    q_opt = st[S_QOPT:S_QOPT + 5]
    qd_opt = st[S_QDOPT:S_QDOPT + 5]
    qdd_opt = st[S_QDDOPT:S_QDDOPT + 5]
    q_des = st[S_QDES:S_QDES + 5]
    qd_des = st[S_QDDES:S_QDDES + 5]
    qdd_des = st[S_QDDDES:S_QDDDES + 5]
    thdd = st[S_THDD:S_THDD + 3]
    qacc = st[S_QACC:S_QACC + 5]
    tau_ff = st[S_TFF:S_TFF + 2]
    tau_fb = st[S_TFB:S_TFB + 2]
    lam = st[S_LAM:S_LAM + 2]
    v2 = st[S_V2:S_V2 + 2]
    ud = st[S_UD:S_UD + 2]
    # 1. speed regulator: one tick per stride, at the first touch-down after a flight apex
    #    (a foot that lands again within a hop starts no stride: the rule of
    #    `SimulationResult.strides`); the apex is where the centre of mass stops rising
    if phase == 0:
        com_velocity(q, qd, p, v2)  # also Raibert's forward speed below
        if v2[1] > 0.0:
            st[S_APEX] = 1.0
        elif st[S_APEX] > 0.0:
            st[S_APEX + 1] = 1.0
    if phase == 1 and ms[0] == 0.0 and (st[S_NTD] == 0.0 or st[S_APEX + 1] > 0.0):
        com(q, p, v2)
        if st[S_NTD] > 0.0 and t > st[S_STRT]:
            v = (v2[0] - st[S_STRX]) / (t - st[S_STRT])
            st[S_VSTR] = v
            if reg[R_ACTIVE] > 0.0:
                regulator_tick(reg, rs, v)
        st[S_STRT] = t
        st[S_STRX] = v2[0]
        st[S_NTD] += 1.0
        st[S_APEX] = st[S_APEX + 1] = 0.0
    u_reg = rs[RS_U]
    # 2.-3. modifier clock and trajectory source
    t_stride, s, new = modifier_clock(mod, ms, t, phase)
    t_read, hold = overrun(mod, phase, t_stride)
    trajectory_sample(trj, t_read, q_opt, qd_opt, qdd_opt)
    if hold:
        for i in range(5):
            qd_opt[i] = 0.0
            qdd_opt[i] = 0.0
    # 4. flight laws, soft transitions
    if phase == 0 and mod[M_RAIBERT] > 0.0:
        raibert_attack(mod, v2[0], u_reg, q[2], qd[2], q_opt, qd_opt, qdd_opt)
    if new:
        anchor_transition(mod, ms, s, q, qd, q_opt, qd_opt)
    if mod[M_SOFT] > 0.0:
        soft_transition(mod, ms, phase, s, Sample(q_opt, qd_opt, qdd_opt),
                        Sample(q_des, qd_des, qdd_des))
    else:
        for i in range(5):
            q_des[i] = q_opt[i]
            qd_des[i] = qd_opt[i]
            qdd_des[i] = qdd_opt[i]
    # 5. feedback and feed-forward
    tau_ff[0] = tau_ff[1] = tau_fb[0] = tau_fb[1] = 0.0
    lam[0] = lam[1] = 0.0
    if phase == 1:
        for i in range(3):
            thdd[i] = qdd_des[2 + i]
        if prm[C_FFS] > 0.0:
            if prm[C_FBS] > 0.0:
                stance_pd(fb, q, qd, q_des, qd_des, qacc)
                for i in range(3):
                    thdd[i] += qacc[i]
            if prm[C_STANCE_W] > 0.0:
                stance_weighted(p, q, qd, thdd, prm[C_STANCE_W:C_STANCE_W + 3], ws, tau_ff,
                                lam)
            else:
                stance_acceleration(q, qd, thdd, qacc)
                feedforward_stance(p, q, qd, qacc, ws, tau_ff, lam)
    else:
        if prm[C_FFF] > 0.0:
            feedforward_flight(p, q, qd, qdd_des, ws, tau_ff)
        if prm[C_FBF] > 0.0:
            flight_pd(fb, q, qd, q_des, qd_des, tau_fb)
    cmd[0] = tau_ff[0] + tau_fb[0]
    cmd[1] = tau_ff[1] + tau_fb[1]
    command_continuity(mod, ms, phase, s, cmd)
    if prm[C_MOTOR_OUT] > 0.0:
        # the SEA's motor velocity that delivers the command now, held over the tick
        sea_motor_velocity_for_torque(q, qd, u, cmd, p, ud)
        cmd[2] = ud[0]
        cmd[3] = ud[1]
        cmd[0] = u[0]
        cmd[1] = u[1]
    else:
        cmd[2] = 0.0
        cmd[3] = 0.0
    st[S_TSTRIDE] = t_stride
    st[S_UREG] = u_reg


ACTUATIONS = LAW_ACTUATIONS  # the simulator's actuations a law runs under: one list
CONFIG_CHOICES = {"actuation": ACTUATIONS, "interpolation": INTERPOLATIONS,
                  "derivatives": DERIVATIVES, "extrapolate": EXTRAPOLATE,
                  "continuation": CONTINUATIONS, "raibert_pitch": RAIBERT_PITCH}


# -- builder --------------------------------------------------------------------------------
@dataclass(frozen=True)
class PaperConfig:
    """Which blocks of Fig. 2 run, and their design parameters (normalized units).

    interpolation: "spline" or "linear" (trajectory source); ff_stance, ff_flight: the
    projected inverse dynamics in each phase; fb_stance, fb_flight: the PD laws; modifier:
    soft transitions with restart and continuation; raibert: eq. 16 in flight; arc: the
    arc-shaped foot path; regulator: the SOC (its psi, desired speed and scalings below).
    Gains: `feedback.feedback_gains` with stance_settle, flight_settle, zeta. mu: the
    attack-angle coefficient of eq. 16 [time / l0] (None: `default_raibert_mu`).

    stance_weights: None (eq. 8: the least-squares fit of the free rows' generalized
    forces, the paper's) or (w_phi, w_alpha, w_l) > 0: the fit of the stance accelerations
    weighted so (`feedforward.stance_weighted`).

    actuation: how a tick's torque/force reaches the joints (the law is the same).
    "force" (the paper's torque source): the ideal SEA force loop holds the command
    exactly through the tick, whatever the joints do, even through an impact. "motor": the
    motor velocity that delivers the command at the tick's start is held over the tick
    (`simulator` motor level), and the series spring and damper carry the force from
    there, as on the hardware. "force-ramp": the ideal loop with its reference running
    linearly from the last command to this one over the tick (one tick of delay), so the
    torque is continuous, as from an inner force loop faster than the control rate.
    Measured three ways (docs/results.md, "Actuation"): the ideal loop's motor zig-zags against the
    spring every tick and pays for it in motor work; the held velocity lets the damper
    pass a touch-down's impact straight into the leg force; the ramp pays less and, with
    no torque step at lift-off, lets the foot slide as it unloads.
    """

    interpolation: str = "linear"
    ff_stance: bool = True
    ff_flight: bool = False
    fb_stance: bool = True
    fb_flight: bool = True
    modifier: bool = True
    raibert: bool = True
    arc: bool = True
    regulator: bool = False
    stance_settle: float = 0.5
    flight_settle: float = 0.5
    zeta: float = 1.0
    tau_fraction: float = 1.0 / 3.0
    derivatives: str = "weighted"
    extrapolate: str = "deviation"
    continuation: str = "hold"
    arc_kappa: float = 1.0
    raibert_mu: float | None = None
    raibert_offset: bool = True
    psi: float = 1.0
    raibert_pitch: str = "measured"
    v_des: float | None = None
    e_scale: float | None = None  # None: `regulator_scales`
    ce_scale: float | None = None
    du_scale: float | None = None
    delay: int = 2
    u_range: tuple[float, float] = (-0.1, 0.1)
    u0: float | None = None
    learn: bool = True
    actuation: str = "force"
    stance_weights: tuple[float, float, float] | None = None

    def replace(self, **kw) -> PaperConfig:
        d = asdict(self)
        d.update(kw)
        return PaperConfig(**d)


def gait_touchdown(gait) -> tuple[float, float]:
    """(gamma_td, v): the gait's absolute leg angle at touch-down and its centre of mass's
    horizontal speed in flight."""
    from ..model import Monopod

    fl = gait.phases["flight"]
    prm = gait.robot_params
    v = float(Monopod(prm).linear_momentum(fl.q[0], fl.qd[0])[0] / prm.total_mass)
    return float(fl.q[-1, 2] + fl.q[-1, 3]), v


def default_raibert_mu(gait, rho: float = 0.0) -> float:
    """Attack-angle coefficient of eq. 16 by Raibert's stride-to-stride speed model: the
    leg's neutral angle grows with speed as gamma_n = x' T_s / (2 l_td) (the foot half a
    stance sweep ahead), and a touch-down angle off neutral by d gamma changes the speed over
    a stance by about -g T_s d gamma (the mean horizontal pull of a leg tilted by d gamma,
    m0 = g = 1). With gamma = mu x' the stride map of the speed has the multiplier
    1 - T_s (mu - T_s / (2 l_td)); mu places it at rho (0: deadbeat, 1: marginal):
    mu = T_s / (2 l_td) + (1 - rho) / T_s. The estimate ignores the stance controller, so
    the closed loop's real multipliers are measured (`monopod scenario 4 --floquet`)."""
    check_range("rho", rho, 0.0, 1.0, hi_open=True)
    ts = gait.durations["stance"]
    l_td = float(gait.phases["flight"].q[-1, 4])
    return ts / (2.0 * l_td) + (1.0 - rho) / ts


# dv/du of eq. 16's u on the steady speed: measured on flat ground with the clear4cm gaits at
# 3.2, 14.5 and 25 cm/s, u held at -3..+3 cm/s (slopes 3.9, 3.9, 3.7; docs/controller.md)
PLANT_GAIN = 3.9


def regulator_scales(v_des: float) -> dict[str, float]:
    """The SOC's scalings for a desired speed (normalized): one error level is 1 % of the
    desired speed (at least 0.1 cm/s of the reference robot, 0.0006), so the table's dead
    zone around the origin lies inside a 5 % tolerance; the change of error is scaled alike;
    one output level moves u by e_scale / (4 G), G = dv/du the plant gain, so a rule learned
    from one error level removes a quarter of that error per stride."""
    e = max(0.01 * abs(v_des), 0.0006)
    return {"e_scale": e, "ce_scale": e, "du_scale": e / (4.0 * PLANT_GAIN)}


def check_stance_weights(w) -> tuple[float, float, float] | None:
    """The stance fit's weights (phi, alpha, l) as a tuple of three positive finite numbers,
    or None (eq. 8's fit); anything else is a ParameterError naming `stance_weights`."""
    if w is None:
        return None
    if (isinstance(w, (str, bytes)) or not hasattr(w, "__len__") or len(w) != 3
            or any(isinstance(x, bool) or not isinstance(x, (int, float, np.floating))
                   or not math.isfinite(x) or x <= 0.0 for x in w)):
        raise ParameterError("stance_weights", w, "must be three positive finite weights "
                             "(phi, alpha, l), or None for eq. 8's fit")
    return tuple(float(x) for x in w)


def paper_controller(gait, config: PaperConfig | None = None, *, t_start: float | None = None,
                     name: str = "paper") -> CompiledController:
    """The paper's controller tracking `gait`, configured by `config` (see `PaperConfig`).

    t_start: the stride time of the first tick (default: the gait's apex time, for a run
    started at the gait's apex state). The gait's robot parameters are the controller's
    model (`model` in info: the same physics hash as the gait)."""
    cfg = config or PaperConfig()
    if cfg.actuation not in ACTUATIONS:
        raise ParameterError("actuation", cfg.actuation, f"must be one of {list(ACTUATIONS)}")
    check_stance_weights(cfg.stance_weights)
    if not (cfg.ff_stance or cfg.fb_stance):
        raise ParameterError("config", cfg, "needs the stance feed-forward or feedback")
    if cfg.fb_stance and not cfg.ff_stance:
        raise ParameterError("fb_stance", True, "passes through the inverse dynamics: "
                             "needs ff_stance")
    prm_robot: RobotParams = gait.robot_params
    t0 = float(gait.info["t_apex"]) if t_start is None else float(t_start)
    gains = feedback_gains(gait, stance_settle=cfg.stance_settle,
                           flight_settle=cfg.flight_settle, zeta=cfg.zeta)
    mu = (default_raibert_mu(gait) if cfg.raibert_mu is None
          else check_range("raibert_mu", cfg.raibert_mu, 0.0, 20.0))
    psi = cfg.psi if cfg.regulator else 0.0
    gamma_td, v_gait = gait_touchdown(gait)
    gamma0 = gamma_td - mu * v_gait if cfg.raibert_offset else 0.0
    mod, mod_design = modifier_params(
        gait, restart=cfg.modifier, soft=cfg.modifier, raibert=cfg.raibert,
        arc=cfg.arc and cfg.modifier, tau_fraction=cfg.tau_fraction, arc_kappa=cfg.arc_kappa,
        raibert_mu=mu, psi=psi, raibert_pitch=cfg.raibert_pitch, t_start=t0, gamma0=gamma0,
        derivatives=cfg.derivatives, extrapolate=cfg.extrapolate,
        continuation=cfg.continuation)
    v_des = gait.speed if cfg.v_des is None else float(cfg.v_des)
    sc = regulator_scales(v_des)
    e_sc = sc["e_scale"] if cfg.e_scale is None else cfg.e_scale
    ce_sc = sc["ce_scale"] if cfg.ce_scale is None else cfg.ce_scale
    du_sc = sc["du_scale"] if cfg.du_scale is None else cfg.du_scale
    reg = regulator_params(v_des, e_scale=e_sc, ce_scale=ce_sc,
                           du_scale=du_sc, delay=cfg.delay, u_range=cfg.u_range,
                           learn=cfg.learn, active=cfg.regulator)
    u0 = 0.0 if cfg.u0 is None else float(cfg.u0)
    head = CTL.pack({
        "robot": prm_robot.array(), "ff_stance": float(cfg.ff_stance),
        "ff_flight": float(cfg.ff_flight), "fb_stance": float(cfg.fb_stance),
        "fb_flight": float(cfg.fb_flight), "fb": feedback_params(gains), "mod": mod,
        "reg": reg,
    })
    head[C_MOTOR_OUT] = float(cfg.actuation == "motor")
    if cfg.stance_weights is not None:
        head[C_STANCE_W:C_STANCE_W + 3] = cfg.stance_weights
    params = np.concatenate([head, trajectory_params(gait, cfg.interpolation)])
    state = ST.pack({"ms": modifier_state(), "rs": regulator_state(u0)})
    info = {
        "config": asdict(cfg), "gait_speed": gait.speed, "gait_period": gait.period,
        "gait_physics_hash": gait.physics_hash, "t_start": t0, "raibert_mu": mu, "psi": psi,
        "gamma0": gamma0, "v_des": v_des, "u0": u0,
        "regulator_scales": {"e_scale": e_sc, "ce_scale": ce_sc, "du_scale": du_sc,
                             "delay": cfg.delay},
        "gains": {k: np.asarray(v).tolist() for k, v in gains.items()
                                             if k != "design"},
        "gain_design": gains["design"], "modifier_design": mod_design,
    }
    return CompiledController(paper_step, params, state,
                              cfg.actuation, name, info)


# -- the law's decisions, recovered from a result -------------------------------------------
# the decisions a replay records per tick (`replay_decisions`): declared once, read by name
DEC = Layout("paper_decisions", [
    ("q_des", 5), ("qd_des", 5), ("qdd_des", 5), ("tau_ff", 2), ("tau_fb", 2), ("lam", 2),
    ("stride_time", 1), ("u", 1), ("v_stride", 1), ("cmd", 2),
])
(D_QDES, D_QDDES, D_QDDDES, D_TFF, D_TFB, D_LAM, D_TSTRIDE, D_U, D_VSTR, D_CMD) = (
    DEC.fields[f][0] for f in DEC.fields)


@njit(cache=True)
def record_decisions(st, cmd, row):
    """The law's decisions of this tick (its state st, at offset 0, and the command cmd)
    into one row of the DEC layout."""
    for i in range(5):
        row[D_QDES + i] = st[S_QDES + i]
        row[D_QDDES + i] = st[S_QDDES + i]
        row[D_QDDDES + i] = st[S_QDDDES + i]
    for i in range(2):
        row[D_TFF + i] = st[S_TFF + i]
        row[D_TFB + i] = st[S_TFB + i]
        row[D_LAM + i] = st[S_LAM + i]
        row[D_CMD + i] = cmd[i]
    row[D_TSTRIDE] = st[S_TSTRIDE]
    row[D_U] = st[S_UREG]
    row[D_VSTR] = st[S_VSTR]


@njit(cache=True)
def _replay(ctrl_params, st, t, q, qd, u, phase, out):
    cmd = np.empty(4)
    for k in range(t.shape[0]):
        paper_step(t[k], q[k], qd[k], u[k], phase[k], ctrl_params, st, cmd)
        # the torque/force decided (either actuation): the modifier's memory of it
        record_decisions(st, st[S_MS + MS_CMDPREV:S_MS + MS_CMDPREV + 2], out[k])


def phase_seen(result) -> np.ndarray:
    """The contact phase the controller saw at each tick: the phase after every event
    strictly before the tick. (The logged phase is the one after the tick's command took
    effect, which differs where that command lifted the foot off at once.)"""
    from ..simulator.result import EVENT_CODES as code

    t = result.t
    ph = np.empty(t.shape[0], dtype=np.int64)
    lo_at_0 = np.any((result.ev_kind == code["liftoff"]) & (result.ev_t == t[0]))
    cur = 1 if (result.phase[0] == 1 or lo_at_0) else 0
    j = 0
    n_ev = result.ev_t.shape[0]
    for k in range(t.shape[0]):
        while j < n_ev and result.ev_t[j] < t[k]:
            kind = int(result.ev_kind[j])
            if kind == code["touchdown"]:
                cur = 1
            elif kind == code["liftoff"]:
                cur = 0
            j += 1
        ph[k] = cur
    return ph


def replay_decisions(controller: CompiledController, result) -> dict[str, np.ndarray]:
    """Re-run the controller on the ticks a result logged (it sees exactly the logged
    state, from the same initial memory), returning its decisions per tick: q_des (N, 5),
    qd_des, qdd_des, tau_ff (N, 2), tau_fb, lam (expected contact force, world), stride_time,
    u, v_stride and cmd (N, 2; equals the logged tau unless saturated)."""
    n = result.t.shape[0]
    out = np.zeros((n, DEC.size))
    st = controller.state.copy()
    _replay(controller.params, st, np.ascontiguousarray(result.t),
            np.ascontiguousarray(result.q), np.ascontiguousarray(result.qd),
            np.ascontiguousarray(result.u), phase_seen(result), out)
    return {**DEC.columns(out), "state": st}
