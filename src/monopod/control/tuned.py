"""The tuned controller: the paper's law (`paper.paper_step`, untouched) inside named levers.

The paper-faithful controller stays exactly what it is (`--controller paper`, the default).
`--controller tuned` wraps the same compiled law in a compiled wrapper of the simulator's
controller interface, and every departure from the paper is one named, switchable lever of
`TunedConfig` (each off = the paper's behaviour, bit-identical when all are off):

* ``stance_settle``, ``flight_settle``: the feedback bandwidth (the fraction of the nominal
  phase within which an error settles to 2 %; the paper's design 0.5); the paper reports that
  gains ten times smaller still work;
* ``estimator``: an observer on the measured coordinates; the rates the law reads are the
  observer's, derived from the positions alone (the sensed rates are not read): each tick
  the robot's own model predicts the state (the forward dynamics under the last command in
  the contact phase seen, the plastic impact map at a touch-down, also at one the foot
  switch misses, where the falling foot reaches the last foothold's height) and the measured
  positions correct it (``est_alpha``, ``est_beta``: the position and rate gains per tick);
  ``est_kalman``: the gains instead from a Kalman filter per coordinate (the position and
  rate of a double integrator under white acceleration noise ``est_accel_g``, measured with
  the sensor noise ``est_sensor_cm`` / ``est_sensor_deg``), whose rate uncertainty grows by
  ``est_impact_cm_s`` at each impact the observer applies: the gains are small while the
  model predicts well and large for the ticks after a touch-down, where it does not;
* ``thrust_n_per_cm``: Raibert's thrust control, per stride: the apex height of the centre
  of mass above the last foothold (both from the robot's own kinematics) against the tracked
  gait's, and in the next stance's push-off (the leg extending) the leg force raised by the
  gain times that error (clipped at ``thrust_max_n``), so a landing lower or higher than
  nominal does not accumulate;
* ``retract_late_deg_s``: retraction only past the nominal touch-down time (a late
  landing comes steeper; an early or on-time one is left as the paper's);
* ``retract_deg_s``: swing-leg retraction (Seyfarth et al. 2003) / a touch-down angle from
  the flight time (Ernst, Geyer and Blickhan 2009): after the apex the hip reference moves
  the foot backwards at this rate, through zero at the gait's nominal touch-down time, so
  a late landing (lower ground) comes steeper and an early one flatter; applied as the
  flight PD's answer to that reference offset, faded in over the first half of the fall;
* ``stance_weights``: the stance's inverse dynamics as the weighted fit of the accelerations
  of (phi, alpha, l) (`PaperConfig.stance_weights`) instead of eq. 8's fit of the
  generalized forces, which meets a pitch demand through the leg's absolute angle: with the
  pitch and the leg length first, e.g. (1, 1, 100) or (1, 0.01, 100), the hip torque
  servos the body's attitude (Raibert's stance) and the leg's sweep is left to the foot
  placement (which then asks for a smaller ``raibert_scale``);
* ``raibert_scale``: the attack-angle coefficient of eq. 16 times this;
* ``tau_fraction``: the soft transitions' width (eqs. 11-14; paper 1/3);
* ``gait_family``: the tracked gait (more clearance or a higher apex where the ground asks
  for it; None: the scenario's);
* ``torque_limit``: the command (the law's and every lever's) clipped at this fraction of
  the real actuators' limits (7 N m hip, 242 N leg; `RobotParams.tau_limits`), as the
  motors would; None: unclipped, as the paper's Table I runs (on rough ground its law asks
  for up to 4.8 times the hip's limit for a few ticks after a bad landing).

The perceptive levers read the run's terrain map (`terrain.arrays()`; an environment policy
reads each episode's ground, `envs.policies.tuned_policy`): ``liftoff_*`` (the foot held
over its foothold after a lift-off, until it clears the ground just ahead), ``foothold_*``
(the touch-down moved off risers and steep faces; ``foothold_rate_deg_s`` > 0 bounds how
fast that hip offset may change, so a target found late in the flight is not a step of the
hip torque, whose reaction pitches the body), and ``swing_clear_cm``, the swing
height: through the flight the highest ground between the foot and the gait's touch-down
point (the hip's ballistic fall to the touch-down length above the last foothold's level,
the leg at eq. 16's angle: a higher tread is met within that span) is read from the map
(`highest_in`) and, where it rises above the ground under the foot and the foot the law
plans (the hip's fall `SWING_LOOK_MS` ahead, the law's leg length reference) would pass
below it plus the clearance, the flight's leg length reference is shortened (down to
`SWING_LEG_MIN` l0, inside the failure rule's 0.5) so the foot clears it. Once the foot is
over the highest ground the shortening ends and the leg extends onto the tread at the
gait's touch-down length; it also fades out over the last `SWING_RESTORE_MS` before the
gait's touch-down time (0: off, the paper's swing bit for bit). ``reach_cm``, the reach:
after the apex, where the tread under the predicted touch-down (the hip's ballistic fall,
the leg at eq. 16's angle) lies below the last foothold's level, the flight's leg length
reference is extended by that drop (at most ``reach_cm``), so the foot meets a lower tread
with the hip as high as on the level it left instead of falling on into the pit.
``thrust_ahead_*``, Raibert's thrust on the map: at a touch-down, where the highest ground
within the gait's stride ahead of the foothold rises above it by more than
``thrust_ahead_from_cm``, the leg force of that whole stance is raised by
``thrust_ahead_n_per_cm`` times the excess (at most ``thrust_ahead_max_n``), so the flight
after it goes higher toward the higher tread and over the riser before it (on flat ground
it does nothing). ``perception_ms``: the period at which the foothold, swing and reach
levers read the map (a flight's first tick, then every period; their answers held between
reads, as a robot's footstep planner runs slower than its joint servos; 1: every tick).
``flat_flight_settle``: the flight bandwidth of a stride that starts over level ground (the
map from a stride behind the foot to two ahead: no face steeper than `LEVEL_SLOPE_DEG`,
nothing `LEVEL_RISE_CM` above the foothold; decided at each lift-off and at the start): the
same law with softer flight gains where nothing asks for a quick swing (None: off).
``level_motor_hold``: on such a stride the SEAs leave the force loop where it costs work
(the run's actuation becomes "force-or-motor"): "stance", while the leg shortens its motor
stands still and its spring takes the landing, as the gait's optimum's does, and while it
lengthens the leg force is at least a still motor's (the motor never pulls back under
load); "flight", the motors hold each tick the velocity that delivers the law's torque at
the tick's start and the springs carry the force from there; "stride", both (None: off,
the force loop everywhere); "flight-ends", the flight's hold on its first
`FLIGHT_END_TICKS` ticks after the lift-off and, past the apex, from that many ticks
before the foot reaches the ground at its vertical velocity; "stride-ends", the stance's
and that. A force held over a tick makes the motor follow a compressing spring and push
back at the next tick, and an ideal force loop answers a lift-off's or a touch-down's
velocity jump at once: work the optimum never does. (A held motor couples the shank to its
spring, a mode the integrator must follow: the flight's ends cost few steps, the whole
flight many.)

The parameters a tuning (`experiments.tune`) found are a JSON file (`save_tuned`,
`load_tuned`: validated; a file that is corrupt or made for other robot parameters is one
line naming the field); the tuned preset loads the file named by ``MONOPOD_TUNED_FILE``,
else the packaged `DEFAULT_TUNED` (``monopod/data/tuned/``; `tuned_source` says which).
"""

from __future__ import annotations

import json
import math
import os
from collections import namedtuple
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from .. import _jitcache
from .. import params as _params
from .. import terrain as _ter
from ..errors import ParameterError, check_range
from ..model import _generated as _gen
from ..model import dynamics as _dyn
from ..model._generated import com, com_velocity, foot
from ..model.dynamics import contact_projection, forward_dynamics
from ..params import N_P, RobotParams
from ..simulator import layout as _sim_layout
from ..simulator.controller import FORCE_ACTUATIONS, CompiledController
from ..simulator.layout import Ground
from . import feedback as _fb
from . import feedforward as _ff
from . import modifier as _mod
from . import paper as _paper
from . import regulator as _reg
from . import trajectory as _trj
from .layout import Layout
from .paper import PaperConfig, check_stance_weights, paper_controller, paper_step

_jitcache.guard(__file__, _paper.__file__, _gen.__file__, _params.__file__, _dyn.__file__,
                _ter.__file__, _sim_layout.__file__,
                *(m.__file__ for m in (_fb, _ff, _mod, _reg, _trj)))

CONTROLLERS = ("paper", "tuned")
# the perceptive lift-off: the ground scanned ahead of the foot, the longest hold, and the
# shortest release of a hold
LIFTOFF_AHEAD_CM, LIFTOFF_HOLD_MAX_MS, LIFTOFF_RELEASE_MS = 2.0, 100.0, 20.0
# the perceptive swing height: how far ahead the planned foot is read (about the flight PD's
# lag), the fade-out before the gait's touch-down time, the shortest leg it asks for [l0]
SWING_LOOK_MS, SWING_RESTORE_MS, SWING_LEG_MIN = 20.0, 40.0, 0.6
# level ground for the soft flight (`flat_flight_settle`): no face steeper, nothing higher
# above the foothold, from a stride behind it to two ahead
LEVEL_SLOPE_DEG, LEVEL_RISE_CM = 1.0, 0.2
# the motor hold over level ground (`level_motor_hold`): the phases it holds, as bits (4:
# the flight's ends only, the ticks after its lift-off and before its touch-down)
MOTOR_HOLDS = {None: 0, "flight": 1, "stance": 2, "stride": 3, "flight-ends": 4,
               "stride-ends": 6}
FLIGHT_END_TICKS = 5.0
TUNED_FORMAT = "monopod-tuned"
TUNED_VERSION = 1
TUNED_ENV = "MONOPOD_TUNED_FILE"

TP = Layout("tuned_params", [
    ("n_inner", 1), ("robot", N_P), ("est", 1), ("est_a", 1), ("est_b", 1), ("dt", 1),
    ("thrust_k", 1), ("thrust_max", 1), ("h_nom", 1), ("retract", 1), ("t_fall", 1),
    ("kp_f", 4), ("kd_f", 4), ("retract_late", 1), ("y_apex0", 1), ("hold", 1), ("lift", 1),
    ("fh_margin", 1), ("fh_tan", 1), ("fh_reach", 1), ("n_ter", 1), ("ter_tan", 1),
    ("l_td", 1), ("clear", 1), ("clear_ahead", 1), ("hold_max", 1), ("release", 1),
    ("fh_rise", 1), ("sw_clear", 1), ("sw_look", 1), ("sw_rest", 1), ("sw_lmin", 1),
    ("kal", 1), ("kal_q", 1), ("kal_r", 5), ("kal_imp", 1),
    ("reach", 1), ("fh_step", 1), ("ahead_k", 1), ("ahead_from", 1), ("ahead_max", 1),
    ("stride", 1), ("lim", 2), ("fh_rate", 1), ("plan", 1), ("n_soft", 1), ("kp_fs", 4),
    ("kd_fs", 4), ("level_tan", 1), ("level_rise", 1), ("motor_hold", 1),
])
(P_NIN, P_ROBOT, P_EST, P_ESTA, P_ESTB, P_DT, P_THRK, P_THRMAX, P_HNOM, P_RETR, P_TFALL,
 P_KPF, P_KDF, P_RETRL, P_YAPEX0, P_HOLD, P_LIFT, P_FHM, P_FHTAN, P_FHREACH, P_NTER,
 P_TERTAN, P_LTD, P_CLR, P_CLRAHEAD, P_HOLDMAX, P_RELEASE, P_FHRISE, P_SWCLR, P_SWLOOK,
 P_SWREST, P_SWLMIN, P_KAL, P_KALQ, P_KALR, P_KALIMP, P_REACH, P_FHSTEP, P_AHK,
 P_AHFROM, P_AHMAX, P_STRIDE, P_LIM, P_FHRATE, P_PLAN, P_NSOFT, P_KPFS, P_KDFS, P_LVTAN,
 P_LVRISE, P_MHOLD) = (
    TP.fields[f][0] for f in TP.fields)
TP_SIZE = TP.size
TS = Layout("tuned_state", [
    ("init", 1), ("qf", 5), ("qdf", 5), ("v2", 2), ("xy", 2), ("rising", 1),
    ("after_apex", 1), ("t_apex", 1), ("y_apex", 1), ("apex_seen", 1), ("y_foot", 1),
    ("h_err", 1), ("prev_phase", 1), ("extra", 2), ("tau_prev", 2), ("acc", 5),
    ("lam", 2), ("imp", 2), ("hit", 1), ("y_ground", 1), ("t_lo", 1), ("x_lo", 1),
    ("fh_side", 1), ("hold_end", 1), ("t_first", 1), ("sw_dl", 1), ("cov", 15),
    ("reach", 1), ("thrust_ahead", 1), ("fh_da", 1), ("plan_k", 1), ("fh_shift", 1),
    ("reach_want", 1), ("soft", 1), ("level", 1),
])
(S_INIT, S_QF, S_QDF, S_V2, S_XY, S_RISING, S_AFTER, S_TAPEX, S_YAPEX, S_APEXSEEN,
 S_YFOOT, S_HERR, S_PREV, S_EXTRA, S_TAUP, S_ACC, S_LAM, S_IMP, S_HIT, S_YGND, S_TLO,
 S_XLO, S_FHT, S_HEND, S_T0, S_SWDL, S_COV, S_REACH, S_AHEAD, S_FHDA, S_PLANK, S_FHSHIFT,
 S_REACHW, S_SOFT, S_LEVEL) = (
    TS.fields[f][0] for f in TS.fields)
TS_SIZE = TS.size


@njit(cache=True)
def steepest_in(a, b, xs, zs, tan_slope, min_rise=0.0):
    """The largest |dz/dx| of the terrain profile over [a, b], of the faces that rise or
    fall at least min_rise (a riser lower than that does not count)."""
    if xs.shape[0] == 1:
        return abs(tan_slope)
    worst = 0.0
    n = xs.shape[0]
    for i in range(_ter._locate(xs, a), _ter._locate(xs, b) + 1):
        if 0 <= i < n - 1 and abs(zs[i + 1] - zs[i]) < min_rise:
            continue
        s = abs(tan_slope + _ter._segment_slope(i, xs, zs))
        if s > worst:
            worst = s
    return worst


@njit(cache=True)
def highest_in(a, b, xs, zs, tan_slope):
    """The highest ground of the terrain profile over [a, b]."""
    h = max(_ter.height(a, xs, zs, tan_slope), _ter.height(b, xs, zs, tan_slope))
    if xs.shape[0] > 1:
        for i in range(max(_ter._locate(xs, a), 0), xs.shape[0]):
            if xs[i] > b:
                break
            if xs[i] > a:
                h = max(h, tan_slope * xs[i] + zs[i])
    return h


@njit(cache=True)
def predicted_touchdown(x, y, vx, vy, gamma, leg, ground):
    """Where the foot meets the ground (a simulator layout.Ground) if the hip falls
    ballistically (g = 1) with the leg held at the absolute angle gamma and length leg: a
    fixed point of the fall time."""
    xs, zs, tan_slope = ground
    sg = math.sin(gamma)
    cg = math.cos(gamma)
    xf = x + leg * sg
    for _ in range(4):
        c = _ter.height(xf, xs, zs, tan_slope) + leg * cg - y
        disc = vy * vy - 2.0 * c
        if disc < 0.0:  # the hip never comes that low: the foot is met at once
            break
        xf = x + vx * (vy + math.sqrt(disc)) + leg * sg
    return xf


# what makes a foothold safe (`foothold_badness`), in l0: the half-width of the ground that
# must be nowhere steeper than tan_max, the distance ahead that must rise at most rise_max
Foothold = namedtuple("Foothold", ["margin", "tan_max", "ahead", "rise_max", "min_step"])


@njit(cache=True)
def fall_time(y, vy, y_low):
    """The time the hip falling ballistically (g = 1) from height y at rate vy takes to come
    down to y_low (0 where it is already lower, or never that low)."""
    disc = vy * vy - 2.0 * (y_low - y)
    if disc < 0.0:
        return 0.0
    return max(vy + math.sqrt(disc), 0.0)


# the perceptive swing's situation (`swing_shortening`), in l0 and normalized time: the
# foot's x, the hip's height and vertical rate, the leg's absolute angle and the length the
# law asks, the touch-down's x and the time left to it; and its rule: the clearance, the
# look-ahead time, the fade-out time and the shortest leg
SwingPlan = namedtuple("SwingPlan", ["xf", "yhip", "vy", "th", "l_des", "xp", "t_rem"])
SwingRule = namedtuple("SwingRule", ["clear", "look", "restore", "l_min"])


@njit(cache=True)
def swing_shortening(plan, rule, ground):
    """The leg length offset (<= 0) of the perceptive swing (a SwingPlan under a SwingRule
    on the Ground): the foot at x xf under the hip
    at height yhip (rate vy), the leg at absolute angle th with the law's length l_des; where
    the ground between the foot and the touch-down xp rises above the ground under the foot
    and the foot planned `look` ahead (the hip's ballistic fall, the leg as it is asked)
    passes below its highest point plus `clear`, the shortening that lifts it there (the leg
    no shorter than l_min), faded out linearly over the last `restore` of the remaining
    fall t_rem. Once the foot is over the highest ground (past the riser) it is 0: the leg
    extends onto the tread."""
    xf, yhip, vy, th, l_des, xp, t_rem = plan
    clear, look, restore, l_min = rule
    xs, zs, tan_slope = ground
    a, b = (xf, xp) if xp >= xf else (xp, xf)
    h_obs = highest_in(a, b, xs, zs, tan_slope)
    if h_obs <= _ter.height(xf, xs, zs, tan_slope):  # nothing rises ahead of the foot
        return 0.0
    s = min(look, t_rem)
    c = math.cos(th)
    y_plan = yhip + vy * s - 0.5 * s * s - l_des * c
    need = h_obs + clear - y_plan
    if need <= 0.0 or c <= 0.0:
        return 0.0
    dl = -min(need / c, max(l_des - l_min, 0.0))
    w = min(t_rem / restore, 1.0) if restore > 0.0 else 1.0
    return w * dl


@njit(cache=True)
def foothold_badness(x, rule, ground):
    """How unsafe a foothold at x is under the rule (a Foothold): 0 where the ground within
    +-margin is nowhere steeper than tan_max and the ground within `ahead` in front rises at
    most rise_max above it, else the larger excess (of the steepest slope over tan_max, of
    the rise over rise_max in l0)."""
    return _badness_below(x, rule, ground, math.inf)


@njit(cache=True)
def _badness_below(x, rule, ground, bound):
    """`foothold_badness`, or, once its slope part alone reaches bound, that part (a
    candidate no better than bound needs no look at the rise ahead)."""
    margin, tan_max, ahead, rise_max, min_step = rule
    xs, zs, tan_slope = ground
    bad = max(steepest_in(x - margin, x + margin, xs, zs, tan_slope, min_step) - tan_max, 0.0)
    if ahead > 0.0 and bad < bound:
        rise = highest_in(x, x + ahead, xs, zs, tan_slope) - _ter.height(x, xs, zs, tan_slope)
        bad = max(bad, rise - rise_max)
    return bad


@njit(cache=True)
def local_ground(lo, hi, ground):
    """The part of the Ground that answers every lookup within [lo, hi] (a height, the
    steepest face, the highest point) exactly as the whole does: its breakpoints from the
    last at or before lo to the first after hi, the profile's own ends where the span
    reaches them. A search of many points in one span then bisects a handful."""
    xs, zs, tan_slope = ground
    n = xs.shape[0]
    i0 = max(_ter._locate(xs, lo), 0)
    i1 = min(_ter._locate(xs, hi) + 2, n)
    return Ground(xs[i0:i1], zs[i0:i1], tan_slope)


@njit(cache=True)
def safe_foothold(x0, rule, reach, prefer, ground):
    """The foothold nearest x0 within reach (1 mm steps of the reference robot's 0.29 m
    leg: 1/290 l0) that `foothold_badness` finds safe under the rule, searched first on the
    side `prefer` (+1 ahead, -1 behind, 0 both alike); where none is, the least unsafe
    candidate."""
    best = x0
    best_s = foothold_badness(x0, rule, ground)
    if best_s <= 0.0:
        return x0
    d = 1.0 / 290.0
    n = int(reach / d)
    # every candidate reads the same few breakpoints (a step of slack for the rounding)
    ground = local_ground(x0 - (n + 1) * d - rule.margin,
                          x0 + (n + 1) * d + max(rule.margin, rule.ahead), ground)
    first = 1.0 if prefer >= 0.0 else -1.0
    for rnd in range(2 if prefer != 0.0 else 1):
        for k in range(1, n + 1):
            for j in range(2):
                sgn = first if j == 0 else -first
                if prefer != 0.0 and (sgn == first) != (rnd == 0):
                    continue
                xc = x0 + sgn * k * d
                b = _badness_below(xc, rule, ground, best_s)
                if b <= 0.0:
                    return xc
                if b < best_s:
                    best_s = b
                    best = xc
    return best


@njit(cache=True)
def _kalman_correct(q, qf, qdf, cov, prm, dt, impact):
    """The measured positions q correct the model's prediction (qf, qdf) with Kalman gains:
    per coordinate a position-rate pair whose covariance (cov: pp, pv, vv) grows by white
    acceleration noise over the tick (and, at an impact, by the rate uncertainty of its
    timing within the tick) and shrinks with each measurement."""
    qa = prm[P_KALQ]
    for i in range(5):
        pp, pv, vv = cov[3 * i], cov[3 * i + 1], cov[3 * i + 2]
        pp += dt * (2.0 * pv + dt * vv) + 0.25 * qa * dt**4
        pv += dt * vv + 0.5 * qa * dt**3
        vv += qa * dt * dt + (prm[P_KALIMP] if impact else 0.0)
        s = pp + prm[P_KALR + i]
        k0, k1 = pp / s, pv / s
        r = q[i] - qf[i]
        qf[i] += k0 * r
        qdf[i] += k1 * r
        cov[3 * i] = (1.0 - k0) * pp
        cov[3 * i + 1] = (1.0 - k0) * pv
        cov[3 * i + 2] = vv - k1 * pv


@njit(cache=True)
def flight_end(t, q, qd, p, prm, st, ground):
    """Whether a flight tick is at one of the flight's ends: within FLIGHT_END_TICKS of its
    lift-off, or, past its apex, with the foot that close to the ground below it at its
    vertical velocity (the ideal force loop answers a contact event's velocity jump at once,
    a held motor does not)."""
    horizon = FLIGHT_END_TICKS * prm[P_DT]
    if t - st[S_TLO] < horizon:  # (NaN before the first lift-off: False)
        return True
    if st[S_AFTER] == 0.0:
        return False
    xy = np.empty(2)
    jac = np.empty((2, 5))
    foot(q, p, xy)
    _gen.contact_jacobian(q, p, jac)
    vy = 0.0
    for i in range(5):
        vy += jac[1, i] * qd[i]
    h = xy[1] - _ter.height(xy[0], ground[0], ground[1], ground[2])
    return vy < 0.0 and h <= -vy * horizon


@njit(cache=True)
def level_between(a, b, x, xs, zs, tan_slope, tan_max, rise_max):
    """Whether the ground over [a, b] is level: no face steeper than tan_max, nothing
    higher than rise_max above the ground at x (also the learned law's level rate's test)."""
    return (steepest_in(a, b, xs, zs, tan_slope) <= tan_max
            and highest_in(a, b, xs, zs, tan_slope) - _ter.height(x, xs, zs, tan_slope)
            <= rise_max)


@njit(cache=True)
def level_ahead(x, prm, ground):
    """Whether the ground from a stride behind x to two strides ahead of it is level: no
    face steeper than P_LVTAN, nothing higher than P_LVRISE above the ground at x."""
    stride = abs(prm[P_STRIDE])
    xs, zs, tan_slope = ground
    return level_between(x - stride, x + 2.0 * stride, x, xs, zs, tan_slope, prm[P_LVTAN],
                         prm[P_LVRISE])


@njit(cache=True)
def choose_flight_bandwidth(prm, st, x, ground):
    """The flight bandwidth of the stride starting (a lift-off, or the start) with the foot
    at x (st[S_SOFT]): the soft one (`flat_flight_settle`) where the ground ahead is level,
    else the levers'; st[S_LEVEL]: whether the ground ahead is level (read where a lever
    asks: the soft flight or the motor hold)."""
    level = (prm[P_NSOFT] > 0.0 or prm[P_MHOLD] > 0.0) and level_ahead(x, prm, ground)
    st[S_LEVEL] = 1.0 if level else 0.0
    st[S_SOFT] = 1.0 if level and prm[P_NSOFT] > 0.0 else 0.0


@njit(cache=True)
def flight_gains(prm, st):
    """Where in prm the flight PD's gains of this stride's bandwidth lie: (kp, kd) indices of
    the 2 x 2 gains, row-major."""
    if st[S_SOFT] > 0.0:
        return P_KPFS, P_KDFS
    return P_KPF, P_KDF


@njit(cache=True)
def flight_pd_offset(prm, st, cmd, w, da, dad, dl):
    """A lever's offset of the flight references (the hip angle da, its rate dad, the leg
    length dl) answered by the stride's flight PD gains (`flight_gains`), weighted by w:
    added to the command and to the levers' record."""
    kp, kd = flight_gains(prm, st)
    e0 = w * (prm[kp] * da + prm[kd] * dad + prm[kp + 1] * dl)
    e1 = w * (prm[kp + 2] * da + prm[kd + 2] * dad + prm[kp + 3] * dl)
    cmd[0] += e0
    cmd[1] += e1
    st[S_EXTRA] += e0
    st[S_EXTRA + 1] += e1


@njit(cache=True)
def tuned_step(t, q, qd, u, phase, prm, st, cmd):
    """One tick of the tuned controller: observer, stride memory, the paper's law, levers."""
    nip = int(prm[P_NIN])
    ip = prm[TP_SIZE:TP_SIZE + nip]
    ist = st[TS_SIZE:]
    p = prm[P_ROBOT:P_ROBOT + N_P]
    qf = st[S_QF:S_QF + 5]
    qdf = st[S_QDF:S_QDF + 5]
    v2 = st[S_V2:S_V2 + 2]
    xy = st[S_XY:S_XY + 2]
    nt = int(prm[P_NTER])  # the terrain map the perceptive levers read (empty: none)
    nsoft = int(prm[P_NSOFT])
    xs = prm[TP_SIZE + nip + nsoft:TP_SIZE + nip + nsoft + nt]
    zs = prm[TP_SIZE + nip + nsoft + nt:TP_SIZE + nip + nsoft + 2 * nt]
    tan = prm[P_TERTAN]
    ground = Ground(xs, zs, tan)  # (every lever below reads the same map)
    # 1. the state the law reads: sensed, or the observer's (rates derived): the model
    #    predicts the tick (the forward dynamics under the last command, in the contact
    #    phase seen last tick; a plastic impact at a touch-down), the measured positions
    #    correct it with the gains alpha (positions) and beta / dt (rates)
    if prm[P_EST] > 0.0 and st[S_INIT] > 0.0:
        dt = prm[P_DT]
        a = prm[P_ESTA]
        b = prm[P_ESTB]
        acc = st[S_ACC:S_ACC + 5]
        stance_prev = int(st[S_PREV])
        forward_dynamics(qf, qdf, st[S_TAUP:S_TAUP + 2], p, stance_prev, acc,
                         st[S_LAM:S_LAM + 2])
        for i in range(5):
            qf[i] = qf[i] + dt * qdf[i] + 0.5 * dt * dt * acc[i]
            qdf[i] = qdf[i] + dt * acc[i]
        impact = False
        if phase == 1 and stance_prev == 0:
            contact_projection(qf, qdf, p, qdf, st[S_IMP:S_IMP + 2])
            impact = True
        elif phase == 0 and st[S_HIT] == 0.0 and st[S_AFTER] > 0.0:
            # a touch-down the foot switch cannot see (the foot lands and bounces off within
            # one tick): predicted where the falling foot reaches the last foothold's height
            xy = st[S_XY:S_XY + 2]
            foot(qf, p, xy)
            if xy[1] <= st[S_YGND]:
                contact_projection(qf, qdf, p, qdf, st[S_IMP:S_IMP + 2])
                st[S_HIT] = 1.0
                impact = True
        if prm[P_KAL] > 0.0:
            _kalman_correct(q, qf, qdf, st[S_COV:S_COV + 15], prm, dt, impact)
        else:
            for i in range(5):
                r = q[i] - qf[i]
                qf[i] = qf[i] + a * r
                qdf[i] = qdf[i] + (b / dt) * r
    else:  # the observer starts at the first tick's state (the known start: the gait apex)
        for i in range(5):
            qf[i] = q[i]
            qdf[i] = qd[i]
        if st[S_INIT] == 0.0:  # the ground under the start taken as the gait's (level)
            st[S_YGND] = q[1] - prm[P_YAPEX0]
            st[S_T0] = t
            foot(qf, p, xy)
            choose_flight_bandwidth(prm, st, xy[0], ground)
    st[S_INIT] = 1.0
    # 2. stride memory: the flight's apex (the centre of mass stops rising) and footholds
    if phase == 0:
        if st[S_PREV] == 1.0:  # a lift-off: where the foot leaves the ground
            foot(qf, p, xy)
            st[S_TLO] = t
            st[S_XLO] = xy[0]
            st[S_HEND] = math.nan
            choose_flight_bandwidth(prm, st, xy[0], ground)
        com_velocity(qf, qdf, p, v2)
        if v2[1] > 0.0:
            st[S_RISING] = 1.0
        elif st[S_RISING] > 0.0:
            st[S_RISING] = 0.0
            com(qf, p, xy)
            st[S_TAPEX] = t
            st[S_YAPEX] = xy[1]
            st[S_APEXSEEN] = 1.0
            st[S_AFTER] = 1.0
    elif st[S_PREV] == 0.0:  # a touch-down
        if st[S_APEXSEEN] > 0.0 and st[S_YFOOT] == st[S_YFOOT]:  # (NaN: no foothold yet)
            st[S_HERR] = prm[P_HNOM] - (st[S_YAPEX] - st[S_YFOOT])
        st[S_APEXSEEN] = 0.0
        st[S_AFTER] = 0.0
        st[S_HIT] = 0.0
        foot(qf, p, xy)
        st[S_YFOOT] = xy[1]
        st[S_YGND] = xy[1]
        st[S_FHT] = math.nan
        st[S_AHEAD] = math.nan  # (the thrust ahead is judged at the stance's first tick)
    st[S_PREV] = float(phase)
    # 3. the paper's law, unchanged (with its soft flight gains where the ground is level)
    if st[S_SOFT] > 0.0:
        ip = prm[TP_SIZE + nip:TP_SIZE + 2 * nip]
    paper_step(t, qf, qdf, u, phase, ip, ist, cmd)
    st[S_EXTRA] = 0.0
    st[S_EXTRA + 1] = 0.0
    # 4. thrust: the push-off's leg force raised by the last flight's apex-height error
    if phase == 1 and prm[P_THRK] != 0.0 and qdf[4] > 0.0:
        d = prm[P_THRK] * st[S_HERR]
        lim = prm[P_THRMAX]
        d = min(max(d, -lim), lim)
        cmd[1] += d
        st[S_EXTRA + 1] = d
    # 5. retraction: the hip reference after the apex, through zero at the nominal touch-down
    if phase == 0 and (prm[P_RETR] != 0.0 or prm[P_RETRL] != 0.0) and st[S_AFTER] > 0.0:
        w = prm[P_RETR]
        tf = prm[P_TFALL]
        s = t - st[S_TAPEX]
        tr = 0.5 * tf
        r = s / tr if s < tr else 1.0
        dr = 1.0 / tr if s < tr else 0.0
        da = w * (s - tf) * r
        dad = w * r + w * (s - tf) * dr
        if s > tf:  # the late-landing retraction: only past the nominal touch-down
            da += prm[P_RETRL] * (s - tf)
            dad += prm[P_RETRL]
        kp, kd = flight_gains(prm, st)
        e0 = prm[kp] * da + prm[kd] * dad
        e1 = prm[kp + 2] * da + prm[kd + 2] * dad
        cmd[0] += e0
        cmd[1] += e1
        st[S_EXTRA] = e0
        st[S_EXTRA + 1] += e1
    # 6. lift-off clearance: early in the flight the hip holds the foot above the point it
    #    left (its ground speed cancelled) while the leg shortens, so a riser just ahead of
    #    the foothold is not struck: for the hold time, and with the terrain map until the
    #    foot is the clearance above the highest ground just ahead (at most hold_max);
    #    then released linearly
    # the perception's period: the foothold, swing and reach levers read the map at the
    # first tick of a flight and every P_PLAN ticks after it, their answers held between
    plan = True
    if phase == 0:
        plan = prm[P_PLAN] <= 1.0 or st[S_PLANK] % prm[P_PLAN] == 0.0
        st[S_PLANK] += 1.0
    if phase == 0 and (prm[P_HOLD] > 0.0 or prm[P_CLR] > 0.0) and st[S_TLO] == st[S_TLO]:
        s = t - st[S_TLO]
        foot(qf, p, xy)
        if st[S_HEND] != st[S_HEND]:  # (NaN: still holding)
            done = s >= prm[P_HOLD]
            if done and prm[P_CLR] > 0.0 and s < prm[P_HOLDMAX]:
                hmax = highest_in(st[S_XLO], st[S_XLO] + prm[P_CLRAHEAD], xs, zs, tan)
                done = xy[1] >= hmax + prm[P_CLR]
            if done:
                st[S_HEND] = t
        w = 1.0 if st[S_HEND] != st[S_HEND] else 1.0 - (t - st[S_HEND]) / prm[P_RELEASE]
        if w > 0.0:
            th = qf[2] + qf[3]
            lc = qf[4] * math.cos(th)
            vfx = qdf[0] + qdf[4] * math.sin(th) + lc * (qdf[2] + qdf[3])
            da = -(xy[0] - st[S_XLO]) / lc + qf[3] - ist[_paper.S_QDES + 3]
            dad = -vfx / lc + qdf[3] - ist[_paper.S_QDDES + 3]
            flight_pd_offset(prm, st, cmd, w, da, dad, -prm[P_LIFT])
    # 7. foothold by perception: through the flight the touch-down the law is heading for is
    #    predicted on the terrain map and, where the ground within the margin there is
    #    steeper than allowed (a riser, a face outside the friction cone), the hip reference
    #    turns to the nearest safe foothold (faded in; the side, ahead or behind, is kept
    #    for the rest of the flight so that the target does not jump across a riser)
    if phase == 0 and prm[P_FHM] > 0.0:
        if plan:
            g_star = qf[2] + ist[_paper.S_QOPT + 3]  # Raibert's touch-down angle (eq. 16)
            leg = prm[P_LTD]
            xp = predicted_touchdown(qf[0], qf[1], qdf[0], qdf[1], g_star, leg, ground)
            side = st[S_FHT] if st[S_FHT] == st[S_FHT] else 0.0  # (NaN: no side chosen)
            rule = Foothold(prm[P_FHM], prm[P_FHTAN], prm[P_CLRAHEAD], prm[P_FHRISE],
                            prm[P_FHSTEP])
            xt = safe_foothold(xp, rule, prm[P_FHREACH], side, ground)
            if side == 0.0 and xt != xp:  # the first shift fixes the side for this flight
                st[S_FHT] = 1.0 if xt > xp else -1.0
            da = (xt - xp) / (leg * math.cos(g_star))
            st[S_FHSHIFT] = min(max(da, -0.3), 0.3)
        da = st[S_FHSHIFT]
        s = t - (st[S_TLO] if st[S_TLO] == st[S_TLO] else st[S_T0])  # (the first flight:
        w = min(1.0, s / (0.3 * prm[P_TFALL]))                      # from the start)
        da = w * da
        if prm[P_FHRATE] > 0.0:  # a target found late moves the hip at a bounded rate: a
            # step of the offset is a step of the PD's torque, whose reaction pitches the body
            dmax = prm[P_FHRATE] * prm[P_DT]
            da = min(max(da, st[S_FHDA] - dmax), st[S_FHDA] + dmax)
        st[S_FHDA] = da
        kp, _ = flight_gains(prm, st)
        e0 = prm[kp] * da
        e1 = prm[kp + 2] * da
        cmd[0] += e0
        cmd[1] += e1
        st[S_EXTRA] += e0
        st[S_EXTRA + 1] += e1
    # 8. the perceptive swing height: where the ground between the foot and the touch-down
    #    rises above the ground under it and the foot the law plans would pass below it plus
    #    the clearance, the flight's leg length reference is shortened (through the flight
    #    PD, as the lift-off lever's). The touch-down is the gait's (the hip's ballistic
    #    fall to the touch-down length above the last foothold's level): a higher tread is
    #    met sooner, within that span, and a tread the nominal leg cannot reach still has
    #    one; the shortening fades out before it, and ends once the foot is over the rise
    if phase == 0 and prm[P_SWCLR] > 0.0:
        if plan:
            g_star = qf[2] + ist[_paper.S_QOPT + 3]  # Raibert's touch-down angle (eq. 16)
            leg = prm[P_LTD]
            t_rem = fall_time(qf[1], qdf[1], st[S_YGND] + leg * math.cos(g_star))
            xp = qf[0] + qdf[0] * t_rem + leg * math.sin(g_star)
            foot(qf, p, xy)
            swing = SwingPlan(xy[0], qf[1], qdf[1], qf[2] + qf[3], ist[_paper.S_QDES + 4],
                              xp, t_rem)
            rule = SwingRule(prm[P_SWCLR], prm[P_SWLOOK], prm[P_SWREST], prm[P_SWLMIN])
            st[S_SWDL] = swing_shortening(swing, rule, ground)
        flight_pd_offset(prm, st, cmd, 1.0, 0.0, 0.0, st[S_SWDL])
    # 9. the perceptive reach: after the apex, where the tread under the predicted
    #    touch-down lies below the last foothold's level, the leg extends by that drop (at
    #    most the reach), so the foot meets the lower tread with the hip as high as a
    #    landing on the level it left; the stance's blend then takes the leg back to the
    #    gait's length
    if phase == 0 and prm[P_REACH] > 0.0 and st[S_AFTER] > 0.0:
        if plan:
            g_star = qf[2] + ist[_paper.S_QOPT + 3]  # Raibert's touch-down angle (eq. 16)
            c = math.cos(g_star)
            leg = prm[P_LTD] + st[S_REACH]
            xp = predicted_touchdown(qf[0], qf[1], qdf[0], qdf[1], g_star, leg, ground)
            drop = st[S_YGND] - _ter.height(xp, xs, zs, tan)
            st[S_REACHW] = min(max(drop, 0.0) / c, prm[P_REACH]) if c > 0.0 else 0.0
        s = t - st[S_TAPEX]
        w = min(1.0, s / (0.5 * prm[P_TFALL]))  # faded in over the first half of the fall
        dl = w * st[S_REACHW]
        st[S_REACH] = dl
        flight_pd_offset(prm, st, cmd, 1.0, 0.0, 0.0, dl)
    elif phase == 1:  # (each flight's reach, foothold offset and planner start afresh)
        st[S_REACH] = 0.0
        st[S_FHDA] = 0.0
        st[S_PLANK] = 0.0
        st[S_REACHW] = 0.0
    # 10. thrust toward the ground ahead (Raibert's thrust control on the map): at a
    #     touch-down, the highest ground within a stride ahead of the foothold, above it;
    #     past `ahead_from`, the leg force is raised through the stance by the gain times
    #     the excess (at most ahead_max), so the next flight goes higher where the tread it
    #     heads for (or a riser the swing must clear) is higher than the one it leaves
    if phase == 1 and prm[P_AHK] != 0.0:
        if st[S_AHEAD] != st[S_AHEAD]:  # (NaN: the stance's first tick)
            foot(qf, p, xy)
            x1 = xy[0] + prm[P_STRIDE]  # (the stride is signed: a backward gait's is < 0)
            rise = highest_in(min(xy[0], x1), max(xy[0], x1), xs, zs, tan) - st[S_YFOOT]
            st[S_AHEAD] = min(prm[P_AHK] * max(rise - prm[P_AHFROM], 0.0), prm[P_AHMAX])
        cmd[1] += st[S_AHEAD]
        st[S_EXTRA + 1] += st[S_AHEAD]
    # 11. the actuators' limits: the command, the law's and the levers' together, clipped
    #     where the real motors saturate (the observer is told the torque applied)
    if prm[P_LIM] > 0.0:
        cmd[0] = min(max(cmd[0], -prm[P_LIM]), prm[P_LIM])
        cmd[1] = min(max(cmd[1], -prm[P_LIM + 1]), prm[P_LIM + 1])
    # 12. the motor hold over level ground. Stance: while the leg shortens its motor stands
    #     still and the spring takes the landing, as the gait's optimum's does; while it
    #     lengthens the leg force is at least a still motor's, so the motor never pulls back
    #     under load (a retraction is work lost, paid again by the push-off). Flight (the
    #     whole flight, or its ends only: `flight_end`): the motors hold the velocity that
    #     delivers this tick's torque at its start, the springs carrying the force from
    #     there. (A force held over a tick makes the motor follow a compressing spring and
    #     push back at the next: work the optimum never does)
    if prm[P_MHOLD] > 0.0:
        m = int(prm[P_MHOLD])
        lv = st[S_LEVEL] > 0.0
        fl = lv and phase == 0 and (m & 1 or (m & 4 and flight_end(t, qf, qdf, p, prm, st,
                                                                      ground)))
        cmd[2] = 1.0 if fl else 0.0
        cmd[3] = 1.0 if fl else 0.0
        if lv and m & 2 and phase == 1:
            sea = np.empty(2)
            _dyn.sea_torque(qf, qdf, u, np.zeros(2), p, sea)  # the still motors' torques
            still = sea[1]
            if qdf[4] < 0.0 or cmd[1] < still:
                cmd[1] = still
                cmd[3] = 1.0
    st[S_TAUP] = cmd[0]  # the torque this tick applies (at its start): the observer's input
    st[S_TAUP + 1] = cmd[1]


# -- configuration ---------------------------------------------------------------------------
@dataclass(frozen=True)
class TunedConfig:
    """The levers of the tuned controller (SI where physical). Every default is the paper's
    behaviour: `TunedConfig()` runs the paper's law bit-identically (module docstring)."""

    stance_settle: float = 0.5
    flight_settle: float = 0.5
    estimator: bool = False
    est_alpha: float = 0.5
    est_beta: float = 0.1
    est_kalman: bool = False
    est_accel_g: float = 0.01
    est_sensor_cm: float = 0.1
    est_sensor_deg: float = 0.5
    est_impact_cm_s: float = 0.0
    thrust_n_per_cm: float = 0.0
    thrust_max_n: float = 20.0
    retract_deg_s: float = 0.0
    retract_late_deg_s: float = 0.0
    raibert_scale: float = 1.0
    tau_fraction: float = 1.0 / 3.0
    gait_family: str | None = None
    liftoff_hold_ms: float = 0.0
    liftoff_lift_cm: float = 0.0
    liftoff_clear_cm: float = 0.0
    foothold_margin_cm: float = 0.0
    foothold_slope_deg: float = 45.0  # the mu = 1 friction cone's half-angle
    foothold_reach_cm: float = 2.0
    foothold_rise_cm: float = 5.0
    foothold_step_cm: float = 0.0
    foothold_rate_deg_s: float = 0.0
    swing_clear_cm: float = 0.0
    reach_cm: float = 0.0
    thrust_ahead_n_per_cm: float = 0.0
    thrust_ahead_from_cm: float = 1.5
    thrust_ahead_max_n: float = 40.0
    perception_ms: float = 1.0
    flat_flight_settle: float | None = None
    level_motor_hold: str | None = None
    stance_weights: tuple[float, float, float] | None = None
    torque_limit: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "stance_weights", check_stance_weights(self.stance_weights))
        check_range("stance_settle", self.stance_settle, 0.0, 1.0, lo_open=True)
        check_range("flight_settle", self.flight_settle, 0.0, 1.0, lo_open=True)
        if not isinstance(self.estimator, bool):
            raise ParameterError("estimator", self.estimator, "must be true or false")
        check_range("est_alpha", self.est_alpha, 0.0, 1.0, lo_open=True)
        check_range("est_beta", self.est_beta, 0.0, 2.0, lo_open=True)
        if not isinstance(self.est_kalman, bool):
            raise ParameterError("est_kalman", self.est_kalman, "must be true or false")
        check_range("est_accel_g", self.est_accel_g, 0.0, 10.0, unit="g")
        check_range("est_sensor_cm", self.est_sensor_cm, 0.0, 5.0, lo_open=True, unit="cm")
        check_range("est_sensor_deg", self.est_sensor_deg, 0.0, 10.0, lo_open=True,
                    unit="deg")
        check_range("est_impact_cm_s", self.est_impact_cm_s, 0.0, 200.0, unit="cm/s")
        check_range("thrust_n_per_cm", self.thrust_n_per_cm, -100.0, 100.0, unit="N/cm")
        check_range("thrust_max_n", self.thrust_max_n, 0.0, 242.0, unit="N")
        check_range("retract_deg_s", self.retract_deg_s, -500.0, 500.0, unit="deg/s")
        check_range("retract_late_deg_s", self.retract_late_deg_s, -500.0, 500.0,
                    unit="deg/s")
        check_range("raibert_scale", self.raibert_scale, 0.1, 5.0)
        check_range("liftoff_hold_ms", self.liftoff_hold_ms, 0.0, 100.0, unit="ms")
        check_range("liftoff_lift_cm", self.liftoff_lift_cm, 0.0, 5.0, unit="cm")
        check_range("liftoff_clear_cm", self.liftoff_clear_cm, 0.0, 5.0, unit="cm")
        check_range("foothold_margin_cm", self.foothold_margin_cm, 0.0, 3.0, unit="cm")
        check_range("foothold_slope_deg", self.foothold_slope_deg, 0.0, 80.0, unit="deg")
        check_range("foothold_rise_cm", self.foothold_rise_cm, 0.0, 20.0, unit="cm")
        check_range("foothold_reach_cm", self.foothold_reach_cm, 0.0, 5.0, unit="cm")
        check_range("foothold_step_cm", self.foothold_step_cm, 0.0, 5.0, unit="cm")
        check_range("foothold_rate_deg_s", self.foothold_rate_deg_s, 0.0, 5000.0,
                    unit="deg/s (0: unlimited)")
        check_range("swing_clear_cm", self.swing_clear_cm, 0.0, 10.0, unit="cm")
        check_range("reach_cm", self.reach_cm, 0.0, 10.0, unit="cm")
        check_range("thrust_ahead_n_per_cm", self.thrust_ahead_n_per_cm, 0.0, 100.0,
                    unit="N/cm")
        check_range("thrust_ahead_from_cm", self.thrust_ahead_from_cm, 0.0, 20.0, unit="cm")
        check_range("thrust_ahead_max_n", self.thrust_ahead_max_n, 0.0, 242.0, unit="N")
        check_range("perception_ms", self.perception_ms, 1.0, 50.0, unit="ms")
        if isinstance(self.flat_flight_settle, bool):
            raise ParameterError("flat_flight_settle", self.flat_flight_settle,
                                 "must be a number in (0, 1] or None")
        if self.flat_flight_settle is not None:
            check_range("flat_flight_settle", self.flat_flight_settle, 0.0, 1.0, lo_open=True)
        if not isinstance(self.level_motor_hold, (str, type(None))) or (
                self.level_motor_hold not in MOTOR_HOLDS):
            raise ParameterError("level_motor_hold", self.level_motor_hold,
                                 f"must be one of {list(MOTOR_HOLDS)[1:]} or None")
        check_range("tau_fraction", self.tau_fraction, 0.05, 0.95)
        if self.torque_limit is not None:
            check_range("torque_limit", self.torque_limit, 0.0, 10.0, lo_open=True,
                        unit="(fraction of the real actuator limits, 7 N m and 242 N)")
        if self.gait_family not in (None, "standard", "clear4cm", "clear8cm"):
            raise ParameterError("gait_family", self.gait_family,
                                 "must be one of ['standard', 'clear4cm', 'clear8cm'] or None")

    def replace(self, **kw) -> TunedConfig:
        d = asdict(self)
        unknown = sorted(set(kw) - set(d))
        if unknown:
            raise ParameterError(unknown[0], kw[unknown[0]],
                                 f"is not a tuned-controller lever; levers: {sorted(d)}")
        d.update(kw)
        return TunedConfig(**d)

    @property
    def reads_terrain_map(self) -> bool:
        """Whether a perceptive lever is on (the controller then needs the run's terrain)."""
        return bool(self.foothold_margin_cm or self.liftoff_clear_cm or self.swing_clear_cm
                    or self.reach_cm or self.thrust_ahead_n_per_cm
                    or self.flat_flight_settle is not None
                    or self.level_motor_hold is not None)

    def levers_on(self) -> list[str]:
        """The levers that depart from the paper (names of the fields off their default)."""
        base = TunedConfig()
        on = [f.name for f in fields(self) if getattr(self, f.name) != getattr(base, f.name)
              and f.name not in ("est_alpha", "est_beta", "est_accel_g", "est_sensor_cm",
                                 "est_sensor_deg", "est_impact_cm_s", "thrust_max_n")
              and not (f.name == "est_kalman" and not self.estimator)
              and not (f.name in ("thrust_ahead_from_cm", "thrust_ahead_max_n")
                       and not self.thrust_ahead_n_per_cm)
              and not (f.name.startswith("foothold_") and not self.foothold_margin_cm)
              and not (f.name == "perception_ms" and not self.reads_terrain_map)]
        return on


LEVERS = {
    "bandwidth": ("stance_settle", "flight_settle"),
    "estimator": ("estimator", "est_alpha", "est_beta", "est_kalman", "est_accel_g",
                  "est_sensor_cm", "est_sensor_deg", "est_impact_cm_s"),
    "thrust": ("thrust_n_per_cm", "thrust_max_n"),
    "retraction": ("retract_deg_s", "retract_late_deg_s"),
    "raibert": ("raibert_scale",),
    "transitions": ("tau_fraction",),
    "gait": ("gait_family",),
    "liftoff": ("liftoff_hold_ms", "liftoff_lift_cm", "liftoff_clear_cm"),
    "foothold": ("foothold_margin_cm", "foothold_slope_deg", "foothold_reach_cm",
                 "foothold_rise_cm", "foothold_step_cm", "foothold_rate_deg_s"),
    "swing": ("swing_clear_cm",),
    "reach": ("reach_cm",),
    "thrust_ahead": ("thrust_ahead_n_per_cm", "thrust_ahead_from_cm", "thrust_ahead_max_n"),
    "perception": ("perception_ms",),
    "flat_bandwidth": ("flat_flight_settle",),
    "motor_hold": ("level_motor_hold",),
    "stance_fit": ("stance_weights",),
    "limits": ("torque_limit",),
}


def lever_alone(tuned: TunedConfig, lever: str) -> TunedConfig:
    """The paper's behaviour with one named lever (`LEVERS`) at `tuned`'s setting."""
    if lever not in LEVERS:
        raise ParameterError("lever", lever, f"must be one of {sorted(LEVERS)}")
    return TunedConfig().replace(**{k: getattr(tuned, k) for k in LEVERS[lever]})


def tuned_controller(gait, config: PaperConfig, levers: TunedConfig, *,
                     control_rate_hz: float = 1000.0, name: str = "tuned",
                     terrain=None) -> CompiledController:
    """The paper's controller of `config` tracking `gait`, inside the levers of `levers`;
    `terrain`: the map the foothold lever reads (needed when that lever is on)."""
    from ..gaits.floquet import gait_apex

    # every map-reading lever adds torques too
    adds_torques = (levers.thrust_n_per_cm or levers.retract_deg_s or levers.retract_late_deg_s
                    or levers.liftoff_hold_ms or levers.reads_terrain_map)
    if config.actuation not in FORCE_ACTUATIONS and levers.torque_limit is not None:
        raise ParameterError("actuation", config.actuation, "the torque limit clips a "
                             "torque: needs a force-level actuation "
                             f"{list(FORCE_ACTUATIONS)}")
    if config.actuation not in FORCE_ACTUATIONS and adds_torques:
        raise ParameterError("actuation", config.actuation, "the thrust, retraction, "
                             "lift-off, foothold, swing, reach and thrust-ahead levers "
                             f"add torques: need a force-level actuation {list(FORCE_ACTUATIONS)}")
    if levers.level_motor_hold is not None and config.actuation != "force":
        raise ParameterError("actuation", config.actuation, "the level motor hold switches "
                             "the force loop to a held motor velocity: needs 'force'")
    mu = None
    if levers.raibert_scale != 1.0:
        base = (_paper.default_raibert_mu(gait) if config.raibert_mu is None
                else config.raibert_mu)
        mu = base * levers.raibert_scale
    cfg = config.replace(stance_settle=levers.stance_settle,
                         flight_settle=levers.flight_settle,
                         tau_fraction=levers.tau_fraction,
                         **({} if mu is None else {"raibert_mu": mu}),
                         **({} if levers.stance_weights is None
                            else {"stance_weights": levers.stance_weights}))
    inner = paper_controller(gait, cfg, name=name)
    soft = None
    if levers.flat_flight_settle is not None:  # the same law with softer flight gains
        soft = paper_controller(gait, cfg.replace(flight_settle=levers.flat_flight_settle),
                                name=name)
        if soft.params.size != inner.params.size or not np.array_equal(soft.state,
                                                                       inner.state):
            raise AssertionError("the soft flight law must share the law's layout")
    p: RobotParams = gait.robot_params
    u = p.units
    cm = u.factor("length_cm")
    f_unit = u.factor("force")
    deg = u.factor("angle_deg")
    rate = deg / u.time_s
    za = gait_apex(gait)
    c = np.zeros(2)
    com(np.asarray(za[:5], float), p.array(), c)
    h_nom = float(c[1])  # the gait's apex height of the centre of mass above flat ground
    t_fall = gait.durations["flight"] - float(gait.info["t_apex"])
    head = TP.zeros()
    head[P_NIN] = inner.params.size
    head[P_ROBOT:P_ROBOT + N_P] = p.array()
    head[P_EST] = float(levers.estimator)
    head[P_ESTA] = levers.est_alpha
    head[P_ESTB] = levers.est_beta
    head[P_KAL] = float(levers.est_kalman)
    head[P_KALQ] = levers.est_accel_g**2  # g is the unit of acceleration (of l0 rad for angles)
    r_cm, r_rad = levers.est_sensor_cm / cm, math.radians(levers.est_sensor_deg)
    head[P_KALR:P_KALR + 5] = np.array([r_cm, r_cm, r_rad, r_rad, r_cm]) ** 2  # x y phi alpha l
    head[P_KALIMP] = (levers.est_impact_cm_s / u.factor("speed_cm")) ** 2
    head[P_DT] = 1.0 / (control_rate_hz * u.time_s)
    # the map read every this many control ticks (at least each tick)
    head[P_PLAN] = max(1.0, float(round(levers.perception_ms * 1e-3 * control_rate_hz)))
    # N/cm -> (force unit)/(length unit)
    head[P_THRK] = levers.thrust_n_per_cm / f_unit * cm
    head[P_THRMAX] = levers.thrust_max_n / f_unit
    head[P_HNOM] = h_nom
    # the foot moves backwards for a forward gait: x_foot = x + l sin(phi + alpha)
    direction = -1.0 if gait.speed >= 0.0 else 1.0
    head[P_RETR] = direction * levers.retract_deg_s / rate
    head[P_RETRL] = direction * levers.retract_late_deg_s / rate
    head[P_TFALL] = t_fall
    head[P_HOLD] = levers.liftoff_hold_ms * 1e-3 / u.time_s
    head[P_LIFT] = levers.liftoff_lift_cm / cm
    head[P_CLR] = levers.liftoff_clear_cm / cm
    head[P_CLRAHEAD] = LIFTOFF_AHEAD_CM / cm
    head[P_HOLDMAX] = LIFTOFF_HOLD_MAX_MS * 1e-3 / u.time_s
    head[P_RELEASE] = max(levers.liftoff_hold_ms, LIFTOFF_RELEASE_MS) * 1e-3 / u.time_s
    xs = zs = np.zeros(0)
    if levers.reads_terrain_map:
        if terrain is None:
            raise ParameterError("terrain", None, "the foothold, lift-off clearance, swing, "
                                 "reach and thrust-ahead levers read the terrain map: pass "
                                 "the run's terrain")
        xs, zs, tan = terrain.arrays()
        xs, zs = np.asarray(xs, float), np.asarray(zs, float)
        head[P_FHM] = levers.foothold_margin_cm / cm
        head[P_FHTAN] = math.tan(math.radians(levers.foothold_slope_deg))
        head[P_FHREACH] = levers.foothold_reach_cm / cm
        head[P_FHRISE] = levers.foothold_rise_cm / cm
        head[P_FHSTEP] = levers.foothold_step_cm / cm
        head[P_FHRATE] = math.radians(levers.foothold_rate_deg_s) * u.time_s
        head[P_NTER] = xs.size
        head[P_TERTAN] = tan
        head[P_LTD] = float(gait.phases["flight"].q[-1, 4])
        head[P_SWCLR] = levers.swing_clear_cm / cm
        head[P_REACH] = levers.reach_cm / cm
        head[P_AHK] = levers.thrust_ahead_n_per_cm / f_unit * cm
        head[P_AHFROM] = levers.thrust_ahead_from_cm / cm
        head[P_AHMAX] = levers.thrust_ahead_max_n / f_unit
        head[P_STRIDE] = gait.speed * gait.period
        head[P_SWLOOK] = SWING_LOOK_MS * 1e-3 / u.time_s
        head[P_SWREST] = SWING_RESTORE_MS * 1e-3 / u.time_s
        head[P_SWLMIN] = SWING_LEG_MIN
        head[P_LVTAN] = math.tan(math.radians(LEVEL_SLOPE_DEG))
        head[P_LVRISE] = LEVEL_RISE_CM / cm
    if levers.torque_limit is not None:
        head[P_LIM:P_LIM + 2] = levers.torque_limit * p.tau_limits
    head[P_MHOLD] = MOTOR_HOLDS[levers.level_motor_hold]
    head[P_YAPEX0] = float(za[1])  # the hip's height above flat ground at the gait's apex
    gains = inner.info["gains"]
    head[P_KPF:P_KPF + 4] = np.asarray(gains["kp_flight"], float).ravel()
    head[P_KDF:P_KDF + 4] = np.asarray(gains["kd_flight"], float).ravel()
    laws = [inner.params]
    if soft is not None:
        head[P_NSOFT] = soft.params.size
        head[P_KPFS:P_KPFS + 4] = np.asarray(soft.info["gains"]["kp_flight"], float).ravel()
        head[P_KDFS:P_KDFS + 4] = np.asarray(soft.info["gains"]["kd_flight"], float).ravel()
        laws.append(soft.params)
    params = np.concatenate([head, *laws, xs, zs])
    state = TS.zeros()
    state[S_YFOOT] = math.nan  # no foothold yet
    state[S_TLO] = math.nan  # no lift-off yet
    state[S_FHT] = math.nan  # no foothold side chosen
    state = np.concatenate([state, inner.state])
    info = dict(inner.info)
    info["tuned"] = {"levers": asdict(levers), "levers_on": levers.levers_on(),
                     "h_nom": h_nom, "t_fall": t_fall}
    actuation = inner.actuation if levers.level_motor_hold is None else "force-or-motor"
    return CompiledController(tuned_step, params, state, actuation, name, info)


def on_terrain(params: np.ndarray, terrain) -> np.ndarray:
    """The parameters of a tuned law (`tuned_controller(...).params`) with `terrain`'s map in
    place of the one they carry (the law's layout: its header, the paper law's parameters,
    its soft flight copy where `flat_flight_settle` is set, the map): a law that reads no
    map is returned as it is. What a batch of robots on grounds of their own needs, without
    building the law again for each ground."""
    prm = np.asarray(params, float)
    if prm[P_NTER] == 0.0:  # (a law that reads a map carries one: flat ground's is 1 point)
        return prm
    head = prm[:TP_SIZE + int(prm[P_NIN]) + int(prm[P_NSOFT])].copy()
    xs, zs, tan = terrain.arrays()
    head[P_NTER] = len(xs)
    head[P_TERTAN] = tan
    return np.concatenate([head, np.asarray(xs, float), np.asarray(zs, float)])


# -- the law's decisions, recovered from a result --------------------------------------------
# a replay's rows (`replay_tuned`): the paper law's decisions, then the levers'
DEC_TUNED = Layout("tuned_decisions", [(f, s) for f, (_, s) in _paper.DEC.fields.items()]
                   + [("lever_cmd", 2), ("h_err", 1)])
D_LEVER, D_HERR = DEC_TUNED.lever_cmd, DEC_TUNED.h_err


@njit(cache=True)
def _replay_tuned(prm, st, t, q, qd, u, phase, out):
    cmd = np.empty(4)
    inner = st[TS_SIZE:]
    for k in range(t.shape[0]):
        tuned_step(t[k], q[k], qd[k], u[k], phase[k], prm, st, cmd)
        row = out[k]
        _paper.record_decisions(inner, cmd, row)
        row[D_LEVER] = st[S_EXTRA]
        row[D_LEVER + 1] = st[S_EXTRA + 1]
        row[D_HERR] = st[S_HERR]


def replay_tuned(controller: CompiledController, result) -> dict[str, np.ndarray]:
    """`paper.replay_decisions` for the tuned controller, plus the levers' added torque and
    force (``lever_cmd``, (N, 2)) and the apex-height error it acts on (``h_err``)."""
    n = result.t.shape[0]
    out = np.zeros((n, DEC_TUNED.size))
    st = controller.state.copy()
    _replay_tuned(controller.params, st, np.ascontiguousarray(result.t),
                  np.ascontiguousarray(result.q), np.ascontiguousarray(result.qd),
                  np.ascontiguousarray(result.u), _paper.phase_seen(result), out)
    return {**DEC_TUNED.columns(out), "state": st}


# -- the tuned file ---------------------------------------------------------------------------
TUNED_SCENARIOS = (4, 5)


def packaged_tuned_path(name: str = "tuned") -> Path:
    """A tuned file shipped with the package (`PACKAGED_TUNED`)."""
    return Path(__file__).resolve().parent.parent / "data" / "tuned" / f"{name}.json"


# the tuned files shipped with the package, by name (`--tuned-file NAME`), each with what it
# is (docs/rough-ground.md sections 3, 10, 11, 12, 15, 16, 17, 18, 19, 20, 21 and 22)
PACKAGED_TUNED_ABOUT = {
    "tuned": "the blind CMA-ES preset",
    "reach": "the perceptive reach alone",
    "perceptive": "every perceptive lever, picked by hand",
    "attitude": "the perceptive levers with the stance's attitude first",
    "attitude-cma": "the attitude file with scenario 5's levers from a CMA-ES search on "
                    "the steps join",
    "attitude-ahead": "attitude-cma with scenario 5's thrust ahead",
    "attitude-ahead-cma": "a CMA-ES search on the steps join from attitude-ahead",
    "attitude-ahead-limits": "attitude-ahead-cma within the real actuator limits",
    "attitude-ahead-limits-cma": "attitude-ahead-limits with scenario 4's levers from a "
                                 "CMA-ES search on the steps join within those limits",
    "attitude-ahead-limits-cma-swing": "attitude-ahead-limits-cma with scenario 4's swing "
                                       "clearance 3 cm",
    "attitude-ahead-limits-cma-swing-5ms": "attitude-ahead-limits-cma-swing with the map "
                                           "read every 5 ms",
    "attitude-ahead-limits-cma-swing-5ms-soft": "attitude-ahead-limits-cma-swing-5ms with "
                                                "scenario 5's flight soft over level ground",
    "attitude-ahead-limits-cma-swing-5ms-soft-hold": "attitude-ahead-limits-cma-swing-5ms-soft "
                                                     "with scenario 5's motors held over "
                                                     "level ground",
    "attitude-ahead-limits-cma-swing-5ms-soft-hold-ends": (
        "the -hold file with scenario 5's flight held at its ends only, stride-ends: "
        "cheaper on flat ground, not the default"),
}
PACKAGED_TUNED = tuple(PACKAGED_TUNED_ABOUT)
# what `--controller tuned` runs without a file named: the packaged file picked on the
# training seeds, within the motors' limits (docs/rough-ground.md sections 12, 15-21)
DEFAULT_TUNED = "attitude-ahead-limits-cma-swing-5ms-soft-hold"


def packaged_tuned_help() -> str:
    """The packaged files for a command's help, the default first."""
    names = [DEFAULT_TUNED] + [n for n in reversed(PACKAGED_TUNED) if n != DEFAULT_TUNED]
    return ", ".join(f"{n} ({PACKAGED_TUNED_ABOUT[n]}"
                     + ("; the default, or $MONOPOD_TUNED_FILE)" if n == DEFAULT_TUNED else ")")
                     for n in names)


def save_tuned(path: str | os.PathLike, levers: dict[int, TunedConfig], *,
               robot: RobotParams | None = None,
               provenance: dict[str, Any] | None = None) -> Path:
    """Write the levers of scenarios 4 and 5 (`levers`: scenario -> TunedConfig) as a tuned
    file (JSON, written atomically) for `robot` (default the reference robot)."""
    from ..io import atomic_write

    if sorted(levers) != list(TUNED_SCENARIOS):
        raise ParameterError("levers", sorted(levers), f"must hold scenarios "
                             f"{list(TUNED_SCENARIOS)}")
    prm = robot or RobotParams.reference()
    doc = {"format": TUNED_FORMAT, "version": TUNED_VERSION,
           "robot_physics_hash": prm.physics_hash(), "robot": prm.name,
           "scenarios": {str(k): asdict(v) for k, v in sorted(levers.items())},
           "provenance": provenance or {}}
    text = json.dumps(doc, indent=1, sort_keys=True, default=float) + "\n"
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, lambda tmp: Path(tmp).write_text(text))
    return out


def _levers_of(lev: Any, where: str, p: Path) -> TunedConfig:
    if not isinstance(lev, dict):
        raise ParameterError(where, lev, f"must be a table of levers ({p})")
    known = {f.name for f in fields(TunedConfig)}
    base = TunedConfig()
    kw = {}
    for k, v in lev.items():
        if k not in known:
            raise ParameterError(f"{where}.{k}", v, f"is not a lever; levers: "
                                 f"{sorted(known)} ({p})")
        default = getattr(base, k)
        if isinstance(default, bool):
            if not isinstance(v, bool):
                raise ParameterError(f"{where}.{k}", v, f"must be true or false ({p})")
        elif k in ("gait_family", "level_motor_hold"):
            if v is not None and not isinstance(v, str):
                what = "a family name" if k == "gait_family" else "a phase name"
                raise ParameterError(f"{where}.{k}", v, f"must be {what} or null ({p})")
        elif k in ("torque_limit", "flat_flight_settle"):
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
                raise ParameterError(f"{where}.{k}", v, f"must be a number or null ({p})")
        elif k == "stance_weights":
            if v is not None and not isinstance(v, list):
                raise ParameterError(f"{where}.{k}", v, f"must be a list of three weights or "
                                     f"null ({p})")
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ParameterError(f"{where}.{k}", v, f"must be a number ({p})")
        kw[k] = v
    try:
        return TunedConfig(**kw)
    except ParameterError as exc:
        raise ParameterError(f"{where}.{exc.field}", exc.value, f"{exc.allowed} ({p})") from None


def load_tuned(path: str | os.PathLike, *, robot: RobotParams | None = None,
               option: str = "tuned file") -> tuple[dict[int, TunedConfig], dict[str, Any]]:
    """({scenario: levers}, the file's document) from a tuned file, validated field by
    field: a file that is not one, is damaged, or was made for other robot parameters is
    one ParameterError naming the field."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError(option, str(p), "must be a tuned-controller file (`monopod "
                             "tune` writes one) or the name of a packaged one "
                             f"{list(PACKAGED_TUNED)}")
    try:
        doc = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError(option, str(p), f"is not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != TUNED_FORMAT:
        raise ParameterError("format", doc.get("format") if isinstance(doc, dict) else doc,
                             f"must be {TUNED_FORMAT!r} ({p})")
    if doc.get("version") != TUNED_VERSION:
        raise ParameterError("version", doc.get("version"), f"must be {TUNED_VERSION} ({p})")
    want = (robot or RobotParams.reference()).physics_hash()
    if doc.get("robot_physics_hash") != want:
        raise ParameterError("robot_physics_hash", doc.get("robot_physics_hash"),
                             f"must be {want}: {p} was tuned for other robot parameters")
    scs = doc.get("scenarios")
    if not isinstance(scs, dict) or sorted(scs) != [str(k) for k in TUNED_SCENARIOS]:
        raise ParameterError("scenarios", sorted(scs) if isinstance(scs, dict) else scs,
                             f"must be a table of the levers of scenarios "
                             f"{list(TUNED_SCENARIOS)} ({p})")
    out = {int(k): _levers_of(v, f"scenarios.{k}", p) for k, v in scs.items()}
    return out, doc


def tuned_source(path: str | os.PathLike | None = None) -> str:
    """Which file `tuned_preset(path)` reads, as a person would name it: `path`, else
    $MONOPOD_TUNED_FILE, else the packaged `DEFAULT_TUNED` (by name)."""
    if path is not None:
        return str(path)
    return os.environ.get(TUNED_ENV) or DEFAULT_TUNED


def tuned_preset(path: str | os.PathLike | None = None, scenario: int = 5) -> TunedConfig:
    """The tuned preset's levers for `scenario` (4 or 5): from `path` (a file, or the name
    of a packaged one, `PACKAGED_TUNED`), else the file named by $MONOPOD_TUNED_FILE, else
    the packaged `DEFAULT_TUNED`."""
    if scenario not in TUNED_SCENARIOS:
        raise ParameterError("scenario", scenario, f"must be one of {list(TUNED_SCENARIOS)} "
                             "for the tuned controller")
    option = "--tuned-file" if path is not None else (
        TUNED_ENV if os.environ.get(TUNED_ENV) else "tuned file")
    path = tuned_source(path)
    if str(path) in PACKAGED_TUNED:  # a packaged file by name
        path = packaged_tuned_path(str(path))
    return load_tuned(path, option=option)[0][scenario]
