"""Trajectory modifier (paper II.B.1.c and II.B.2.b, Fig. 2): soft phase transitions, restart
and continuation of the desired trajectory, and the flight laws (arc-shaped foot path,
Raibert's attack angle).

    modifier_clock(mod, ms, t, q, qd, phase) -> tau, s
        inputs t, measured q, q', the contact phase (0 flight, 1 stance: the only contact
        "sensor"); memory ms (the last phase, the detected transition time t0 and the
        state q(t0), q'(t0)); outputs the stride time tau at which the gait is read and the
        time s = t - t0 since the transition. Restart: after each detected transition the
        desired trajectory restarts at the nominal start of the new phase (tau = 0 at a
        lift-off, T_f at a touch-down), whenever it happens. Continuation: a phase that
        lasts longer than nominal runs on into the next phase's samples (tau is periodic
        stride time, so tau > T_f in flight reads the stance samples). Without restart
        (scenarios 2, 3) tau runs with the clock from its start value.

    soft_weights(s, tau1, tau2) -> a, b                                       (eq. 14)
        a = exp(-(s/tau1)^2), b = 1 - exp(-(s/tau2)^2): a(0) = 1, b(0) = 0, a'(0) = b'(0) = 0
        and a(T), b(T) -> 0, 1 with a'(T), b'(T) -> 0 when tau1, tau2 << T (eq. 12).

    soft_transition(mod, ms, phase, s, q_opt, qd_opt, qdd_opt, q_des, qd_des, qdd_des)
        (eqs. 11, 13) q_des = a q~ + b q_opt with q~ = q(t0) + q'(t0) s, the derivatives by
        the same weighting (the paper's choice): q'_des = a q'(t0) + b q'_opt,
        q''_des = b q''_opt. At the transition e = q_des - q = 0 and e' = 0, so no feedback
        jumps; params tau1, tau2 per phase and coordinate.

    raibert_attack(mod, vx, u, phi, phid, q_opt, qd_opt, qdd_opt)              (eq. 16)
        In flight the hip angle of the gait is replaced by alpha_opt = mu (x' - psi u) - phi:
        the absolute leg angle gamma = phi + alpha is set in proportion to the forward speed
        (Raibert 1984); u is the speed regulator's output (psi = 0 disables it). x' is the
        centre of mass's horizontal velocity, constant over a flight, so the law does not
        chase the reaction of its own swing; phi is the measured pitch (default) or the
        gait's phi_opt (the paper's literal form, `raibert_pitch="desired"`).

Arc-shaped foot path: on the leg length in flight tau1 < tau2, so a + b dips below one
shortly after lift-off and l_des = a l~ + b l_opt shortens the leg, then extends it again
(the paper's "decrease the leg's length fast and extend it gradually"). `arc_tau1` picks tau1
for a stated dip depth of the weights, min_s (a + b) = 1 - depth.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.optimize import brentq

from .. import _jitcache
from ..errors import ParameterError, check_range
from .layout import Layout

_jitcache.guard(__file__)

MOD = Layout("modifier", [
    ("t_flight", 1), ("t_stance", 1), ("restart", 1), ("soft", 1),
    ("tau1_flight", 5), ("tau2_flight", 5), ("tau1_stance", 5), ("tau2_stance", 5),
    ("raibert", 1), ("mu", 1), ("psi", 1), ("pitch_measured", 1), ("tau_start", 1),
])
MS = Layout("modifier_state", [
    ("phase", 1), ("t0", 1), ("tau0", 1), ("q0", 5), ("qd0", 5), ("transitions", 1),
])
(M_TF, M_TS, M_RESTART, M_SOFT, M_T1F, M_T2F, M_T1S, M_T2S, M_RAIBERT, M_MU, M_PSI,
 M_PITCH_MEAS, M_TAU_START) = (MOD.fields[f][0] for f in MOD.fields)
MS_PHASE, MS_T0, MS_TAU0, MS_Q0, MS_QD0, MS_NTR = (MS.fields[f][0] for f in MS.fields)
NO_PHASE = -1.0  # memory before the first tick
RAIBERT_PITCH = ("measured", "desired")


@njit(cache=True, inline="always")
def soft_weights(s, tau1, tau2):
    """(a, b) of eq. 14 at time s since the transition."""
    x1 = s / tau1
    x2 = s / tau2
    return math.exp(-x1 * x1), 1.0 - math.exp(-x2 * x2)


@njit(cache=True, inline="always")
def modifier_clock(mod, ms, t, q, qd, phase):
    """Detect a phase transition, remember the state there; return (tau, s)."""
    if ms[MS_PHASE] != phase:
        first = ms[MS_PHASE] == NO_PHASE
        ms[MS_PHASE] = phase
        for i in range(5):
            ms[MS_Q0 + i] = q[i]
            ms[MS_QD0 + i] = qd[i]
        if first:
            # started mid-phase (e.g. at a flight apex): the clock starts at tau_start and
            # the transition memory is the current state extrapolated back to the
            # nominal phase start, so q~ passes through the present state
            tau = mod[M_TAU_START]
            s0 = tau if phase == 0 else tau - mod[M_TF]
            if s0 < 0.0:
                s0 = 0.0
            ms[MS_T0] = t - s0
            ms[MS_TAU0] = tau - s0
            for i in range(5):
                ms[MS_Q0 + i] = q[i] - qd[i] * s0
        else:
            ms[MS_NTR] += 1.0
            if mod[M_RESTART] > 0.0:
                ms[MS_T0] = t
                ms[MS_TAU0] = 0.0 if phase == 0 else mod[M_TF]
    s = t - ms[MS_T0]
    if mod[M_RESTART] > 0.0:
        return ms[MS_TAU0] + s, s
    return mod[M_TAU_START] + t, s


@njit(cache=True, inline="always")
def soft_transition(mod, ms, phase, s, q_opt, qd_opt, qdd_opt, q_des, qd_des, qdd_des):
    """Eqs. 11, 13: the desired trajectory blended from the transition state to the gait."""
    o1 = M_T1F if phase == 0 else M_T1S
    o2 = M_T2F if phase == 0 else M_T2S
    for c in range(5):
        a, b = soft_weights(s, mod[o1 + c], mod[o2 + c])
        q0 = ms[MS_Q0 + c]
        v0 = ms[MS_QD0 + c]
        q_des[c] = a * (q0 + v0 * s) + b * q_opt[c]
        qd_des[c] = a * v0 + b * qd_opt[c]
        qdd_des[c] = b * qdd_opt[c]


@njit(cache=True, inline="always")
def raibert_attack(mod, vx, u, phi, phid, q_opt, qd_opt, qdd_opt):
    """Eq. 16 in place on the hip entries of the gait sample (flight)."""
    if mod[M_PITCH_MEAS] > 0.0:
        p, pd, pdd = phi, phid, 0.0
    else:
        p, pd, pdd = q_opt[2], qd_opt[2], qdd_opt[2]
    q_opt[3] = mod[M_MU] * (vx - mod[M_PSI] * u) - p
    qd_opt[3] = -pd
    qdd_opt[3] = -pdd


def arc_tau1(tau2: float, depth: float) -> float:
    """tau1 < tau2 with min_s (a(s) + b(s)) = 1 - depth (the arc's dip of the weights)."""
    check_range("arc depth", depth, 0.0, 0.9, lo_open=True)

    def dip(t1: float) -> float:
        s = np.linspace(0.0, 3.0 * tau2, 3001)
        return float(np.min(np.exp(-(s / t1) ** 2) + 1.0 - np.exp(-(s / tau2) ** 2)))

    return float(brentq(lambda t1: dip(t1) - (1.0 - depth), 1e-4 * tau2, tau2 * (1 - 1e-9),
                        xtol=1e-12 * tau2))


def modifier_params(gait, *, restart: bool, soft: bool, raibert: bool, arc: bool,
                    tau_fraction: float = 1.0 / 3.0, arc_depth: float = 0.1,
                    mu: float = 0.0, psi: float = 0.0, raibert_pitch: str = "measured",
                    tau_start: float = 0.0) -> tuple[np.ndarray, dict]:
    """Parameters of the modifier for `gait` (normalized), with the design data.

    tau_fraction: tau1 = tau2 = tau_fraction * T_phase on every coordinate (1/3 leaves
    a(T) = exp(-9) = 1.2e-4: eq. 12 to that tolerance); arc: the flight leg length gets
    tau1 = arc_tau1(tau2, arc_depth) < tau2. mu [time / l0]: the attack-angle coefficient
    of eq. 16; psi: the regulator's weight (0 disables it). tau_start: the stride time of
    the first tick (e.g. the gait's apex time when a run starts at the apex)."""
    if raibert_pitch not in RAIBERT_PITCH:
        raise ParameterError("raibert_pitch", raibert_pitch, f"must be one of {RAIBERT_PITCH}")
    check_range("tau_fraction", tau_fraction, 0.0, 1.0, lo_open=True)
    tf, ts = gait.durations["flight"], gait.durations["stance"]
    t2f = np.full(5, tau_fraction * tf)
    t1f = t2f.copy()
    if arc:
        t1f[4] = arc_tau1(t2f[4], arc_depth)
    t2s = np.full(5, tau_fraction * ts)
    prm = MOD.pack({
        "t_flight": tf, "t_stance": ts, "restart": float(restart), "soft": float(soft),
        "tau1_flight": t1f, "tau2_flight": t2f, "tau1_stance": t2s, "tau2_stance": t2s,
        "raibert": float(raibert), "mu": mu, "psi": psi,
        "pitch_measured": float(raibert_pitch == "measured"), "tau_start": tau_start,
    })
    design = {"tau_flight": float(t2f[0]), "tau_stance": float(t2s[0]),
              "tau1_leg_flight": float(t1f[4]), "arc_depth": arc_depth if arc else 0.0,
              "a_at_T_flight": math.exp(-(1 / tau_fraction) ** 2)}
    return prm, design


def modifier_state() -> np.ndarray:
    return MS.pack({"phase": NO_PHASE})


# -- the kernels called from Python ---------------------------------------------------------
@njit(cache=True)
def _clock(mod, ms, t, q, qd, phase, out):
    tau, s = modifier_clock(mod, ms, t, q, qd, phase)
    out[0] = tau
    out[1] = s


@njit(cache=True)
def _soft(mod, ms, phase, s, q_opt, qd_opt, qdd_opt, q_des, qd_des, qdd_des):
    soft_transition(mod, ms, phase, s, q_opt, qd_opt, qdd_opt, q_des, qd_des, qdd_des)


@njit(cache=True)
def _weights(s, tau1, tau2, out):
    a, b = soft_weights(s, tau1, tau2)
    out[0] = a
    out[1] = b


def weights(s: float, tau1: float, tau2: float) -> tuple[float, float]:
    out = np.empty(2)
    _weights(float(s), float(tau1), float(tau2), out)
    return float(out[0]), float(out[1])


def clock(mod, ms, t, q, qd, phase) -> tuple[float, float]:
    """One tick of `modifier_clock` from Python (ms is updated in place)."""
    out = np.empty(2)
    _clock(mod, ms, float(t), np.asarray(q, float), np.asarray(qd, float), int(phase), out)
    return float(out[0]), float(out[1])


def blend(mod, ms, phase, s, q_opt, qd_opt, qdd_opt):
    """`soft_transition` from Python: (q_des, q'_des, q''_des)."""
    out = [np.empty(5) for _ in range(3)]
    _soft(mod, ms, int(phase), float(s), *(np.asarray(a, float) for a in (q_opt, qd_opt,
                                                                          qdd_opt)), *out)
    return tuple(out)
