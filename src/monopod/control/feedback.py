"""Feedback (paper II.B.1.b and II.B.2.a, Fig. 2): PD laws for stance and flight.

    stance_pd(fb, q, qd, q_des, qd_des, thdd_fb)                       (eq. 9)
        inputs q, q' measured, q_des, q'_des; output theta''_fb (3), the feedback
        acceleration of the stance coordinates theta = (phi, alpha, l) (the paper's set Y_S,
        n + 3 - k = 3 variables); params kp_stance, kd_stance (3 each, 1/time^2, 1/time).
        The acceleration goes through the projected inverse dynamics (eq. 10), via the
        pinned kinematics (`feedforward.stance_acceleration`), so the x, y entries of
        q''_fb are those the pinned foot implies.

    flight_pd(fb, q, qd, q_des, qd_des, tau_fb)                        (eq. 15)
        inputs as above; output tau_fb (2) joint torque/force directly (no inverse
        dynamics in flight); params kp_flight, kd_flight (2x2 each, row-major) acting on the
        joint errors (alpha, l) (the set Y_F, n = 2 variables).

Gains (`feedback_gains`) by pole placement on the linearized error dynamics, critically
damped (zeta = 1 by default), each phase's bandwidth set by its nominal duration so that an
error settles (to 2 %) within a stated fraction of the phase: omega = 5.83 / (fraction T),
5.83 being the 2 % settling time of a critically damped second-order system in units of
1/omega.

* stance: the inverse dynamics makes the tracked error dynamics e'' + Kd e' + Kp e = 0, so
  Kp = omega_s^2, Kd = 2 zeta omega_s on each stance coordinate;
* flight: the joints of a free-floating robot obey M_j e'' = tau about the nominal motion,
  with M_j the joint-space inertia with the base free (the Schur complement of the mass
  matrix onto the joints, M_jj - M_jb M_bb^-1 M_bj, evaluated at the gait's flight apex;
  gravity drops out in free fall); Kp = omega_f^2 M_j, Kd = 2 zeta omega_f M_j place a
  double pole at -omega_f for both joints, decoupled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import _jitcache
from ..errors import check_range
from ..model import Monopod
from .layout import Layout

_jitcache.guard(__file__)

FB = Layout("feedback", [("kp_stance", 3), ("kd_stance", 3), ("kp_flight", 4),
                         ("kd_flight", 4)])
FB_KPS, FB_KDS, FB_KPF, FB_KDF = FB.kp_stance, FB.kd_stance, FB.kp_flight, FB.kd_flight
SETTLE_2PCT = 5.83  # 2 % settling time of a critically damped 2nd-order system, x 1/omega


@njit(cache=True)
def stance_pd(fb, q, qd, q_des, qd_des, thdd_fb):
    """theta''_fb = Kp (theta_des - theta) + Kd (theta'_des - theta') on (phi, alpha, l)."""
    for i in range(3):
        c = 2 + i
        thdd_fb[i] = fb[FB_KPS + i] * (q_des[c] - q[c]) + fb[FB_KDS + i] * (qd_des[c] - qd[c])


@njit(cache=True)
def flight_pd(fb, q, qd, q_des, qd_des, tau_fb):
    """tau_fb = Kp (q_des - q)_joints + Kd (q'_des - q')_joints, 2x2 gains."""
    e0 = q_des[3] - q[3]
    e1 = q_des[4] - q[4]
    d0 = qd_des[3] - qd[3]
    d1 = qd_des[4] - qd[4]
    tau_fb[0] = fb[FB_KPF] * e0 + fb[FB_KPF + 1] * e1 + fb[FB_KDF] * d0 + fb[FB_KDF + 1] * d1
    tau_fb[1] = (fb[FB_KPF + 2] * e0 + fb[FB_KPF + 3] * e1 + fb[FB_KDF + 2] * d0
                 + fb[FB_KDF + 3] * d1)


def joint_inertia_free_base(params, q) -> np.ndarray:
    """M_jj - M_jb M_bb^-1 M_bj (2x2): the joints' inertia with the floating base free."""
    M = Monopod(params).mass_matrix(np.asarray(q, float))
    Mbb, Mbj, Mjj = M[:3, :3], M[:3, 3:], M[3:, 3:]
    return Mjj - Mbj.T @ np.linalg.solve(Mbb, Mbj)


def feedback_gains(gait, *, stance_settle: float = 0.5, flight_settle: float = 0.5,
                   zeta: float = 1.0) -> dict:
    """Pole-placement gains for `gait` (see the module docstring), normalized units.

    stance_settle, flight_settle: the fraction of the nominal phase duration within which an
    error settles to 2 %; zeta: damping ratio. Returns the FB fields and the design data."""
    check_range("stance_settle", stance_settle, 0.0, 1.0, lo_open=True)
    check_range("flight_settle", flight_settle, 0.0, 1.0, lo_open=True)
    check_range("zeta", zeta, 0.0, 5.0, lo_open=True)
    ts, tf = gait.durations["stance"], gait.durations["flight"]
    w_s = SETTLE_2PCT / (stance_settle * ts)
    w_f = SETTLE_2PCT / (flight_settle * tf)
    q_apex, _ = gait.state(float(gait.info["t_apex"]))
    Mj = joint_inertia_free_base(gait.robot_params, q_apex)
    return {
        "kp_stance": np.full(3, w_s**2), "kd_stance": np.full(3, 2 * zeta * w_s),
        "kp_flight": (w_f**2 * Mj).ravel(), "kd_flight": (2 * zeta * w_f * Mj).ravel(),
        "design": {"method": "pole placement, critically damped" if zeta == 1.0
                   else f"pole placement, damping ratio {zeta:g}",
                   "omega_stance": w_s, "omega_flight": w_f, "zeta": zeta,
                   "stance_settle": stance_settle, "flight_settle": flight_settle,
                   "joint_inertia_flight": Mj.tolist(),
                   "settle_2pct_stance": SETTLE_2PCT / w_s,
                   "settle_2pct_flight": SETTLE_2PCT / w_f},
    }


def feedback_params(gains: dict) -> np.ndarray:
    return FB.pack({k: gains[k] for k in FB.fields})


@njit(cache=True)
def _stance_pd(fb, q, qd, q_des, qd_des, out):
    stance_pd(fb, q, qd, q_des, qd_des, out)


@njit(cache=True)
def _flight_pd(fb, q, qd, q_des, qd_des, out):
    flight_pd(fb, q, qd, q_des, qd_des, out)


def stance_feedback(fb, q, qd, q_des, qd_des) -> np.ndarray:
    """The stance kernel called from Python: theta''_fb (3)."""
    out = np.empty(3)
    _stance_pd(fb, *(np.ascontiguousarray(a, float) for a in (q, qd, q_des, qd_des)), out)
    return out


def flight_feedback(fb, q, qd, q_des, qd_des) -> np.ndarray:
    """The flight kernel called from Python: tau_fb (2)."""
    out = np.empty(2)
    _flight_pd(fb, *(np.ascontiguousarray(a, float) for a in (q, qd, q_des, qd_des)), out)
    return out


def critical_damping_check(kp: float, kd: float) -> float:
    """Damping ratio of e'' + kd e' + kp e = 0 (1 = critical)."""
    return kd / (2.0 * math.sqrt(kp))
