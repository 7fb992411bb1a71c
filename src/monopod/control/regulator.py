"""Speed regulator (paper II.B.3, Fig. 2): the fuzzy self-organizing controller (SOC) of
Procyk and Mamdani (Automatica 15, 1979), one tick per stride.

    regulator_tick(reg, rs, v) -> u
        input v, the average forward speed of the stride just finished (centre of mass,
        touch-down to touch-down); memory rs (the rule table, u, the previous error, the
        rule firings of the last strides); output u, integrated, entering eq. 16 through
        psi; params reg: the scalings, the delay in reward, the performance table.

One tick:

1. e = v_des - v (speed error of the stride), ce = e - e_prev (its change), both scaled to
   levels E = e / e_scale, CE = ce / ce_scale and clipped to [-N, N] (13 levels for N = 6).
2. Fuzzy sets: one triangular membership function per integer level (peak 1 at the level,
   zero at the neighbours), so a value between levels i and i + 1 belongs to both with
   weights 1 - w and w. Inference by product and weighted-average defuzzification: an
   output is sum_ij mu_i(E) mu_j(CE) T[i, j] (bilinear interpolation of the table), smooth
   in (e, ce), unlike a plain look-up table.
3. Performance (the learning law): the performance table P[E, CE] gives the correction the
   output should have had, zero where the state heads to the origin of the e-ce plane at
   the desired rate, and growing with the distance from that path (`performance_table`).
4. Delay in reward: the present performance is blamed on the rules that acted d strides ago
   (the stride on which a change of u first shows in the speed): each rule cell (i, j) that
   fired then with strength w_ij = mu_i(E_{k-d}) mu_j(CE_{k-d}) is corrected by w_ij p_k;
   no other cell changes.
5. Output: delta_u = du_scale * sum mu_i(E) mu_j(CE) R[i, j] from the corrected rule table;
   u <- clip(u + delta_u, u_min, u_max).

The table is self-organized from an empty (zero) rule table: the performance table alone
decides what it learns. Sign convention: a larger u makes the robot faster (eq. 16 places
the foot less far ahead), so positive errors (too slow) call for positive delta_u.

Performance table (`performance_table`): with the predicted error E + c CE (where the error
is heading, c strides ahead), P = 0 inside a band |E + c CE| <= band or near the origin
(|E|, |CE| <= 1), else round(gain (E + c CE)) clipped to [-N, N]. The path E + c CE = 0 is the
desired approach (the error shrinks by 1/c of itself per stride); states off it are pushed
back onto it, and an overshoot crossing the band is pushed back from the other side, so the
state winds into the origin along a contracting spiral.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import _jitcache
from ..errors import check_range
from .layout import Layout

_jitcache.guard(__file__)

N_LEVELS = 6  # levels -N..N
NT = 2 * N_LEVELS + 1  # 13 x 13 tables
D_MAX = 4  # the longest delay in reward kept in memory

REG = Layout("regulator", [
    ("v_des", 1), ("e_scale", 1), ("ce_scale", 1), ("du_scale", 1), ("delay", 1),
    ("u_min", 1), ("u_max", 1), ("learn", 1), ("active", 1), ("perf", NT * NT),
])
RS = Layout("regulator_state", [
    ("u", 1), ("e_prev", 1), ("n_ticks", 1), ("rules", NT * NT),
    # firing memory, newest first: (E, CE) levels of the last D_MAX + 1 ticks
    ("hist_e", D_MAX + 1), ("hist_ce", D_MAX + 1),
    # the last tick, for diagnostics
    ("e", 1), ("ce", 1), ("p", 1), ("du", 1),
])
(R_VDES, R_ESC, R_CESC, R_DUSC, R_DELAY, R_UMIN, R_UMAX, R_LEARN, R_ACTIVE,
 R_PERF) = (REG.fields[f][0] for f in REG.fields)
(RS_U, RS_EPREV, RS_N, RS_RULES, RS_HE, RS_HCE, RS_E, RS_CE, RS_P,
 RS_DU) = (RS.fields[f][0] for f in RS.fields)


@njit(cache=True)
def membership(x):
    """Triangular memberships on the integer levels -N..N: (index of the lower level in
    0..NT-2, weight w of the upper one); x is clipped to [-N, N]."""
    if x < -N_LEVELS:
        x = -N_LEVELS
    elif x > N_LEVELS:
        x = N_LEVELS
    i = int(math.floor(x)) + N_LEVELS
    if i > NT - 2:
        i = NT - 2
    return i, x + N_LEVELS - i


@njit(cache=True)
def fuzzy_infer(table, off, E, CE):
    """sum_ij mu_i(E) mu_j(CE) table[i, j] (product inference, weighted-average
    defuzzification; the memberships of each input sum to one)."""
    i, wi = membership(E)
    j, wj = membership(CE)
    t00 = table[off + i * NT + j]
    t01 = table[off + i * NT + j + 1]
    t10 = table[off + (i + 1) * NT + j]
    t11 = table[off + (i + 1) * NT + j + 1]
    return ((1.0 - wi) * ((1.0 - wj) * t00 + wj * t01)
            + wi * ((1.0 - wj) * t10 + wj * t11))


@njit(cache=True)
def reward(rs, E, CE, p):
    """Correct the rules that fired with levels (E, CE) by their firing strength times p."""
    i, wi = membership(E)
    j, wj = membership(CE)
    o = RS_RULES
    rs[o + i * NT + j] += (1.0 - wi) * (1.0 - wj) * p
    rs[o + i * NT + j + 1] += (1.0 - wi) * wj * p
    rs[o + (i + 1) * NT + j] += wi * (1.0 - wj) * p
    rs[o + (i + 1) * NT + j + 1] += wi * wj * p


@njit(cache=True)
def regulator_tick(reg, rs, v):
    """One stride of the SOC (module docstring); returns the new u."""
    e = reg[R_VDES] - v
    first = rs[RS_N] == 0.0
    ce = 0.0 if first else e - rs[RS_EPREV]
    E = e / reg[R_ESC]
    CE = ce / reg[R_CESC]
    # firing memory: shift, newest first
    for k in range(D_MAX, 0, -1):
        rs[RS_HE + k] = rs[RS_HE + k - 1]
        rs[RS_HCE + k] = rs[RS_HCE + k - 1]
    rs[RS_HE] = E
    rs[RS_HCE] = CE
    d = int(reg[R_DELAY])
    p = fuzzy_infer(reg, np.int64(R_PERF), E, CE)  # np.int64: one specialization
    if reg[R_LEARN] > 0.0 and rs[RS_N] >= d and p != 0.0:
        reward(rs, rs[RS_HE + d], rs[RS_HCE + d], p)
    du = reg[R_DUSC] * fuzzy_infer(rs, np.int64(RS_RULES), E, CE)
    u = rs[RS_U] + du
    if u < reg[R_UMIN]:
        u = reg[R_UMIN]
    elif u > reg[R_UMAX]:
        u = reg[R_UMAX]
    rs[RS_U] = u
    rs[RS_EPREV] = e
    rs[RS_N] += 1.0
    rs[RS_E] = e
    rs[RS_CE] = ce
    rs[RS_P] = p
    rs[RS_DU] = du
    return u


def performance_table(*, c: float = 2.0, gain: float = 1.0, band: float = 1.0) -> np.ndarray:
    """The 13x13 performance table P[E, CE] (rows E = -6..6, columns CE = -6..6), integer
    entries (see the module docstring): c the look-ahead in strides of the desired
    approach, gain the correction per level of predicted error, band the dead band."""
    check_range("c", c, 0.0, 20.0, lo_open=True)
    check_range("gain", gain, 0.0, 10.0, lo_open=True)
    check_range("band", band, 0.0, N_LEVELS)
    lv = np.arange(-N_LEVELS, N_LEVELS + 1, dtype=float)
    E, CE = np.meshgrid(lv, lv, indexing="ij")
    pred = E + c * CE
    P = np.clip(np.round(gain * pred), -N_LEVELS, N_LEVELS)
    P[np.abs(pred) <= band] = 0.0
    P[(np.abs(E) <= 1) & (np.abs(CE) <= 1)] = 0.0
    return P


def regulator_params(v_des: float, *, e_scale: float, ce_scale: float, du_scale: float,
                     delay: int = 1, u_range: tuple[float, float] = (-1.0, 1.0),
                     perf: np.ndarray | None = None, learn: bool = True,
                     active: bool = True) -> np.ndarray:
    """Parameters of the SOC, normalized units: v_des the desired speed, e_scale and
    ce_scale the speed (change) of one level, du_scale the u change of one output level,
    delay the delay in reward in strides (0..4), u_range the bounds of u."""
    check_range("e_scale", e_scale, 0.0, lo_open=True)
    check_range("ce_scale", ce_scale, 0.0, lo_open=True)
    check_range("du_scale", du_scale, 0.0)
    if not (isinstance(delay, int) and 0 <= delay <= D_MAX):
        raise ValueError(f"delay must be an integer in [0, {D_MAX}]")
    P = performance_table() if perf is None else np.asarray(perf, float)
    if P.shape != (NT, NT):
        raise ValueError(f"perf must be {NT}x{NT}")
    return REG.pack({"v_des": v_des, "e_scale": e_scale, "ce_scale": ce_scale,
                     "du_scale": du_scale, "delay": delay, "u_min": u_range[0],
                     "u_max": u_range[1], "learn": float(learn), "active": float(active),
                     "perf": P})


def regulator_state(u0: float = 0.0, rules: np.ndarray | None = None) -> np.ndarray:
    R = np.zeros((NT, NT)) if rules is None else np.asarray(rules, float)
    return RS.pack({"u": u0, "rules": R})


# -- the kernels called from Python ---------------------------------------------------------
@njit(cache=True)
def _tick(reg, rs, v):
    return regulator_tick(reg, rs, v)


@njit(cache=True)
def _infer(table, off, E, CE):
    return fuzzy_infer(table, off, E, CE)


def tick(reg: np.ndarray, rs: np.ndarray, v: float) -> float:
    """One regulator tick from Python (rs updated in place); returns u."""
    return float(_tick(reg, rs, float(v)))


def infer(table: np.ndarray, E: float, CE: float) -> float:
    """Fuzzy inference on a 13x13 table at levels (E, CE), from Python."""
    t = np.ascontiguousarray(table, float).ravel()
    return float(_infer(t, 0, float(E), float(CE)))


def rules(rs: np.ndarray) -> np.ndarray:
    return rs[RS.slice("rules")].reshape(NT, NT).copy()
