"""Trajectory modifier (paper II.B.1.c and II.B.2.b, Fig. 2): soft phase transitions, restart
and continuation of the desired trajectory, and the flight laws (arc-shaped foot path,
Raibert's attack angle).

    modifier_clock(mod, ms, t, phase) -> t_stride, s, new
        inputs t, the contact phase (0 flight, 1 stance: the only contact "sensor");
        memory ms (the last phase, the detected transition time t0); outputs the stride
        time t_stride at which the gait is read, the time s = t - t0 since the transition and
        whether this tick starts a phase. Restart: after each detected transition the
        desired trajectory restarts at the nominal start of the new phase (t_stride = 0 at a
        lift-off, T_f at a touch-down), whenever it happens. Continuation: a phase that
        lasts longer than nominal runs on into the next phase's samples (t_stride is periodic
        stride time, so t_stride > T_f in flight reads the stance samples). Without restart
        (scenarios 2, 3) t_stride runs with the clock from its start value.

    overrun(mod, phase, t_stride) -> t_read, hold
        a flight that lasts longer than nominal: with `continuation="next-phase"` (the
        paper's) the gait is read on into the stance samples; with "hold" the flight's last
        sample (the touch-down configuration) is held at rest, the leg reaching for lower
        ground instead of compressing in the air.

    anchor_transition(mod, ms, s, q, qd, q_ref, qd_ref)
        at a new phase, remember the measured state against the reference sample there.

    soft_weights(s, tau1, tau2) -> a, b                                       (eq. 14)
        a = exp(-(s/tau1)^2), b = 1 - exp(-(s/tau2)^2): a(0) = 1, b(0) = 0, a'(0) = b'(0) = 0
        and a(T), b(T) -> 0, 1 with a'(T), b'(T) -> 0 when tau1, tau2 << T (eq. 12).

    soft_transition(mod, ms, phase, s, opt, des)
        opt, des: trajectory samples (Sample: q, q', q''), the gait's and the desired (out).
        (eq. 11) q_des = a q~ + b q_opt, the derivatives by the same weighting (the paper's
        choice, `derivatives="weighted"`): q'_des = a q~' + b q'_opt,
        q''_des = a q~'' + b q''_opt; or as the exact derivatives of eq. 11
        (`derivatives="exact"`). At the transition e = q_des - q = 0 and e' = 0 either way,
        so no feedback jumps; params tau1, tau2 per phase and coordinate. Two choices of
        q~ (`extrapolate`):
        * "state" (eq. 13 as printed): q~ = q(t0) + q'(t0) s, the state's linear
          extrapolation. It has zero acceleration, so even a robot exactly on the gait is
          pulled off it by the blend: at a touch-down the inverse dynamics is asked to stop
          the falling leg at once (about the robot's weight on the leg instead of the
          gait's relaxed spring), and after a lift-off the leg is asked to keep extending
          at its lift-off rate while the hip decelerates, which drives the freed foot back
          into the ground (measured: a re-touch-down within 2-20 ms after most lift-offs
          without a deep arc);
        * "deviation" (default): q~ = q_opt + (q(t0) - q_opt(t0)) + (q'(t0) - q'_opt(t0)) s,
          the linear extrapolation of the state's deviation from the reference, added to the
          reference. It meets the same conditions (e = e' = 0 at t0, q_opt at T) and is the
          identity on the gait: a robot on its optimal orbit keeps the optimal trajectory,
          its accelerations and hence (through the inverse dynamics) its torques.

    command_continuity(mod, ms, phase, s, cmd)
        At a lift-off the stance command (the inverse dynamics) stops, and a pure flight
        feedback starts at zero (e = e' = 0). But the contact force vanishes at lift-off
        only while the leg holds the shank up (tau_l about -m3 g): with tau = 0 for even one
        tick the freed foot falls back at g and strikes the ground again (re-touch-down
        within the tick). The same weighting therefore carries the command across the
        transition: in flight cmd += a(s) cmd(t0-), the last stance command faded with the
        weights of eq. 14 (bumpless transfer), while the arc's feedback takes over.

Arc-shaped foot path: on the leg length in flight tau1 < tau2, so a + b dips below one
shortly after lift-off and l_des = a l~ + b l_opt shortens the leg, then extends it again
(the paper's "decrease the leg's length fast and extend it gradually"). The arc is what lets
the foot leave the ground at all: the foot's velocity is zero at lift-off, and with
tau1 = tau2 the blend keeps the leg extending at its lift-off rate (l~ is the linear
extrapolation) while the hip decelerates at g, so the foot falls back. Following the desired
leg length exactly, with y_foot = y - l (leg near vertical) and a = 1 - (s/tau1)^2,
b = (s/tau2)^2 to second order, the foot's height after lift-off is
y_foot(s) = s^2 [(1/tau1^2 - 1/tau2^2) l_lo - g/2] + O(s^3). `arc_tau1` picks tau1 so that
the foot starts up with a stated acceleration kappa g:
1/tau1^2 = 1/tau2^2 + (1 + kappa) g / (2 l_lo).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .. import _jitcache
from ..errors import ParameterError, check_range
from .layout import Layout

_jitcache.guard(__file__)

# one sample of a trajectory: q, q', q'' (5 each)
Sample = namedtuple("Sample", ["q", "qd", "qdd"])

MOD = Layout("modifier", [
    ("t_flight", 1), ("t_stance", 1), ("restart", 1), ("soft", 1),
    ("tau1_flight", 5), ("tau2_flight", 5), ("tau1_stance", 5), ("tau2_stance", 5),
    ("raibert", 1), ("raibert_mu", 1), ("psi", 1), ("pitch_measured", 1), ("t_start", 1),
    ("continuity", 1), ("mem_cmd0", 2), ("gamma0", 1),
    ("exact", 1), ("deviation", 1), ("hold", 1),
])
MS = Layout("modifier_state", [
    ("phase", 1), ("t0", 1), ("t_stride0", 1), ("q0", 5), ("qd0", 5), ("transitions", 1),
    ("cmd0", 2), ("cmd_prev", 2),
])
(M_TF, M_TS, M_RESTART, M_SOFT, M_T1F, M_T2F, M_T1S, M_T2S, M_RAIBERT, M_RAIBERT_MU, M_PSI,
 M_PITCH_MEAS, M_T_START, M_CONT, M_MEMCMD0, M_GAMMA0, M_EXACT, M_DEVIATION,
 M_HOLD) = (MOD.fields[f][0] for f in MOD.fields)
(MS_PHASE, MS_T0, MS_TSTRIDE0, MS_Q0, MS_QD0, MS_NTR, MS_CMD0,
 MS_CMDPREV) = (MS.fields[f][0] for f in MS.fields)
NO_PHASE = -1.0  # memory before the first tick
RAIBERT_PITCH = ("measured", "desired")
DERIVATIVES = ("weighted", "exact")
EXTRAPOLATE = ("deviation", "state")
CONTINUATIONS = ("next-phase", "hold")


@njit(cache=True)
def soft_weights(s, tau1, tau2):
    """(a, b) of eq. 14 at time s since the transition."""
    x1 = s / tau1
    x2 = s / tau2
    return math.exp(-x1 * x1), 1.0 - math.exp(-x2 * x2)


@njit(cache=True)
def modifier_clock(mod, ms, t, phase):
    """Detect a phase transition; return (t_stride, s, new phase this tick)."""
    new = ms[MS_PHASE] != phase
    if new:
        first = ms[MS_PHASE] == NO_PHASE
        ms[MS_PHASE] = phase
        if first:
            # started mid-phase (e.g. at a flight apex): the clock starts at t_start, as
            # if the phase had begun on time, s0 ago (the memory is anchored accordingly)
            t_stride = mod[M_T_START]
            s0 = t_stride if phase == 0 else t_stride - mod[M_TF]
            if s0 < 0.0:
                s0 = 0.0
            ms[MS_T0] = t - s0
            ms[MS_TSTRIDE0] = t_stride - s0
            ms[MS_CMD0] = mod[M_MEMCMD0]
            ms[MS_CMD0 + 1] = mod[M_MEMCMD0 + 1]
        else:
            ms[MS_CMD0] = ms[MS_CMDPREV]
            ms[MS_CMD0 + 1] = ms[MS_CMDPREV + 1]
            ms[MS_NTR] += 1.0
            ms[MS_T0] = t
            if mod[M_RESTART] > 0.0:
                ms[MS_TSTRIDE0] = 0.0 if phase == 0 else mod[M_TF]
    s = t - ms[MS_T0]
    if mod[M_RESTART] > 0.0:
        return ms[MS_TSTRIDE0] + s, s, new
    return mod[M_T_START] + t, s, new


@njit(cache=True)
def overrun(mod, phase, t_stride):
    """(stride time to read, hold at rest) for a flight past its nominal end."""
    if phase == 0 and mod[M_HOLD] > 0.0 and mod[M_RESTART] > 0.0 and t_stride >= mod[M_TF]:
        return mod[M_TF] * (1.0 - 1e-12), True
    return t_stride, False


@njit(cache=True)
def anchor_transition(mod, ms, s, q, qd, q_ref, qd_ref):
    """Remember the state at a new phase (s after its nominal start, 0 for a detected
    transition) so that q~(s) = q and q~'(s) = q' now: the state itself ("state") or its
    deviation from the reference sample ("deviation")."""
    dev = mod[M_DEVIATION] > 0.0
    for i in range(5):
        v0 = qd[i] - qd_ref[i] if dev else qd[i]
        q0 = q[i] - q_ref[i] if dev else q[i]
        ms[MS_QD0 + i] = v0
        ms[MS_Q0 + i] = q0 - v0 * s


@njit(cache=True)
def soft_transition(mod, ms, phase, s, opt, des):
    """Eqs. 11, 13: the desired trajectory (des, a Sample) blended from the transition state
    to the gait's sample opt."""
    q_opt, qd_opt, qdd_opt = opt
    q_des, qd_des, qdd_des = des
    o1 = M_T1F if phase == 0 else M_T1S
    o2 = M_T2F if phase == 0 else M_T2S
    exact = mod[M_EXACT] > 0.0
    dev = mod[M_DEVIATION] > 0.0
    for c in range(5):
        t1 = mod[o1 + c]
        t2 = mod[o2 + c]
        a, b = soft_weights(s, t1, t2)
        v0 = ms[MS_QD0 + c]
        qt = ms[MS_Q0 + c] + v0 * s  # q~ (eq. 13), or the deviation's extrapolation
        vt = v0
        at = 0.0
        if dev:
            qt += q_opt[c]
            vt += qd_opt[c]
            at = qdd_opt[c]
        q_des[c] = a * qt + b * q_opt[c]
        if exact:
            # the derivatives of eq. 11 itself: a' = -2 s a / t1^2, b' = 2 s (1 - b) / t2^2
            da = -2.0 * s * a / (t1 * t1)
            db = 2.0 * s * (1.0 - b) / (t2 * t2)
            dda = -2.0 * a / (t1 * t1) - 2.0 * s * da / (t1 * t1)
            ddb = 2.0 * (1.0 - b) / (t2 * t2) - 2.0 * s * db / (t2 * t2)
            qd_des[c] = da * qt + a * vt + db * q_opt[c] + b * qd_opt[c]
            qdd_des[c] = (dda * qt + 2.0 * da * vt + a * at + ddb * q_opt[c]
                          + 2.0 * db * qd_opt[c] + b * qdd_opt[c])
        else:
            qd_des[c] = a * vt + b * qd_opt[c]
            qdd_des[c] = a * at + b * qdd_opt[c]


@njit(cache=True)
def command_continuity(mod, ms, phase, s, cmd):
    """In flight, add the last stance command faded by a(s) (bumpless transfer); remember
    the command for the next transition."""
    if phase == 0 and mod[M_CONT] > 0.0:
        for j in range(2):
            a, _ = soft_weights(s, mod[M_T1F + 3 + j], mod[M_T2F + 3 + j])
            cmd[j] += a * ms[MS_CMD0 + j]
    ms[MS_CMDPREV] = cmd[0]
    ms[MS_CMDPREV + 1] = cmd[1]


@njit(cache=True)
def raibert_attack(mod, vx, u, phi, phid, q_opt, qd_opt, qdd_opt):
    """Eq. 16 in place on the hip entries of the gait sample (flight)."""
    if mod[M_PITCH_MEAS] > 0.0:
        p, pd, pdd = phi, phid, 0.0
    else:
        p, pd, pdd = q_opt[2], qd_opt[2], qdd_opt[2]
    q_opt[3] = mod[M_RAIBERT_MU] * (vx - mod[M_PSI] * u) - p + mod[M_GAMMA0]
    qd_opt[3] = -pd
    qdd_opt[3] = -pdd


def arc_tau1(tau2: float, l_lo: float, kappa: float = 2.0, g: float = 1.0) -> float:
    """tau1 of the leg length in flight such that, tracked exactly, the foot leaves the
    ground with the upward acceleration kappa g (module docstring); normalized units."""
    check_range("arc kappa", kappa, 0.0, 100.0, lo_open=True)
    check_range("l_lo", l_lo, 0.0, lo_open=True)
    return 1.0 / math.sqrt(1.0 / tau2**2 + (1.0 + kappa) * g / (2.0 * l_lo))


def arc_dip(tau1: float, tau2: float) -> float:
    """1 - min_s (a(s) + b(s)): how far the weights dip below one (the arc's depth as a
    fraction of the leg length)."""
    s = np.linspace(0.0, 3.0 * tau2, 3001)
    return float(1.0 - np.min(np.exp(-(s / tau1) ** 2) + 1.0 - np.exp(-(s / tau2) ** 2)))


def modifier_params(gait, *, restart: bool, soft: bool, raibert: bool, arc: bool,
                    tau_fraction: float = 1.0 / 3.0, arc_kappa: float = 2.0,
                    raibert_mu: float = 0.0, psi: float = 0.0, raibert_pitch: str = "measured",
                    t_start: float = 0.0, continuity: bool | None = None,
                    gamma0: float = 0.0, derivatives: str = "weighted",
                    extrapolate: str = "deviation", continuation: str = "next-phase",
                    ) -> tuple[np.ndarray, dict]:
    """Parameters of the modifier for `gait` (normalized), with the design data.

    tau_fraction: tau1 = tau2 = tau_fraction * T_phase on every coordinate (1/3 leaves
    a(T) = exp(-9) = 1.2e-4: eq. 12 to that tolerance); arc: the flight leg length gets
    tau1 = arc_tau1(tau2, l_lo, arc_kappa) < tau2, the foot leaving the ground with
    arc_kappa g (l_lo the gait's lift-off leg length). raibert_mu [time / l0]: the coefficient
    of eq. 16; psi: the regulator's weight (0 disables it). t_start: the stride time of
    the first tick (e.g. the gait's apex time when a run starts at the apex); the memory of
    that first phase is the gait's state and command at the phase start. continuity: the
    command continuity at lift-off (default: with the soft transitions)."""
    from ..gaits.gait import gait_motor_command
    from ..model import Monopod
    if continuation not in CONTINUATIONS:
        raise ParameterError("continuation", continuation, f"must be one of {CONTINUATIONS}")
    if extrapolate not in EXTRAPOLATE:
        raise ParameterError("extrapolate", extrapolate, f"must be one of {EXTRAPOLATE}")
    if derivatives not in DERIVATIVES:
        raise ParameterError("derivatives", derivatives, f"must be one of {DERIVATIVES}")
    if raibert_pitch not in RAIBERT_PITCH:
        raise ParameterError("raibert_pitch", raibert_pitch, f"must be one of {RAIBERT_PITCH}")
    check_range("tau_fraction", tau_fraction, 0.0, 1.0, lo_open=True)
    tf, ts = gait.durations["flight"], gait.durations["stance"]
    t2f = np.full(5, tau_fraction * tf)
    t1f = t2f.copy()
    l_lo = float(gait.phases["stance"].q[-1, 4])
    if arc:
        t1f[4] = arc_tau1(t2f[4], l_lo, arc_kappa)
    t2s = np.full(5, tau_fraction * ts)
    # the command memory of a run started mid-phase: the gait's at that phase's start
    t_mem = 0.0 if (t_start % gait.period) < tf else tf
    q_mem, qd_mem = gait.state(t_mem)
    u_mem, ud_mem = gait_motor_command(gait, t_mem)
    cmd_mem = Monopod(gait.robot_params).sea_torque(q_mem, qd_mem, u_mem, ud_mem)
    prm = MOD.pack({
        "t_flight": tf, "t_stance": ts, "restart": float(restart), "soft": float(soft),
        "tau1_flight": t1f, "tau2_flight": t2f, "tau1_stance": t2s, "tau2_stance": t2s,
        "raibert": float(raibert), "raibert_mu": raibert_mu, "psi": psi,
        "pitch_measured": float(raibert_pitch == "measured"), "t_start": t_start,
        "continuity": float(soft if continuity is None else continuity),
        "mem_cmd0": cmd_mem, "gamma0": gamma0,
        "exact": float(derivatives == "exact"), "deviation": float(extrapolate == "deviation"),
        "hold": float(continuation == "hold"),
    })
    design = {"tau_flight": float(t2f[0]), "tau_stance": float(t2s[0]),
              "tau1_leg_flight": float(t1f[4]), "arc_kappa": arc_kappa if arc else None,
              "arc_dip": arc_dip(t1f[4], t2f[4]),
              "a_at_T_flight": math.exp(-(1 / tau_fraction) ** 2)}
    return prm, design


def modifier_state() -> np.ndarray:
    return MS.pack({"phase": NO_PHASE})


# -- the kernels called from Python ---------------------------------------------------------
@njit(cache=True)
def _clock(mod, ms, t, phase, out):
    t_stride, s, new = modifier_clock(mod, ms, t, phase)
    out[0] = t_stride
    out[1] = s
    out[2] = 1.0 if new else 0.0


@njit(cache=True)
def _anchor(mod, ms, s, q, qd, q_ref, qd_ref):
    anchor_transition(mod, ms, s, q, qd, q_ref, qd_ref)


@njit(cache=True)
def _weights(s, tau1, tau2, out):
    a, b = soft_weights(s, tau1, tau2)
    out[0] = a
    out[1] = b


def weights(s: float, tau1: float, tau2: float) -> tuple[float, float]:
    out = np.empty(2)
    _weights(float(s), float(tau1), float(tau2), out)
    return float(out[0]), float(out[1])


def clock(mod, ms, t, phase) -> tuple[float, float, bool]:
    """One tick of `modifier_clock` from Python (ms is updated in place)."""
    out = np.empty(3)
    _clock(mod, ms, float(t), int(phase), out)
    return float(out[0]), float(out[1]), bool(out[2])


def anchor(mod, ms, s, q, qd, q_ref, qd_ref) -> None:
    """`anchor_transition` from Python (ms updated in place)."""
    _anchor(mod, ms, float(s), *(np.asarray(a, float) for a in (q, qd, q_ref, qd_ref)))


def blend(mod, ms, phase, s, q_opt, qd_opt, qdd_opt):
    """`soft_transition` from Python: (q_des, q'_des, q''_des)."""
    out = Sample(np.empty(5), np.empty(5), np.empty(5))
    opt = Sample(*(np.asarray(a, float) for a in (q_opt, qd_opt, qdd_opt)))
    soft_transition(mod, ms, int(phase), float(s), opt, out)
    return tuple(out)
