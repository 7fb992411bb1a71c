"""Floquet analysis through the apex Poincaré map (docs/gaits.md): a hand-checkable passive case
against its closed-form solution, structural multipliers, the library gaits, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from monopod import ParameterError, RobotParams
from monopod.gaits.floquet import (
    ApexSection,
    PoincareMapError,
    apex_return,
    gait_floquet,
    monodromy,
    poincare_map,
)
from monopod.gaits.library import load_library_gait
from monopod.simulator import PythonController

UNDAMPED = RobotParams.reference().replace(damping_ratio_hip=0.0, damping_ratio_leg=0.0)
# a purely vertical hop from rest length, hip 1.2 l0 high at the apex, motors held at u = 0
R0 = np.array([1.2, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
NAMES = ("y", "phi", "alpha", "l", "x'", "phi'", "alpha'", "l'")
VERT = [NAMES.index(n) for n in ("y", "l", "l'")]
SIDE = [NAMES.index(n) for n in ("phi", "alpha", "x'", "phi'", "alpha'")]


def vertical_apex_map(p: RobotParams, y: float, l: float, ld: float) -> np.ndarray:
    """Closed-form apex-to-apex map of the undamped, motors-held monopod hopping straight up
    and down (phi = alpha = 0, no horizontal motion), normalized units (g = l0 = 1, u = 0).

    With the leg vertical the thigh moves with the hip (mass Mu = m1 + m2), the shank (m3)
    slides with the foot. Flight: the total centre of mass is ballistic and the leg length
    a harmonic oscillator, mu xi'' = -k xi (xi = l - l0, mu = Mu m3 / M). Touch-down when
    the foot y - l reaches 0 (scalar root, brentq to 1e-15). The plastic impact stops the
    foot, i.e. the shank only (the undamped spring carries no impulse); the hip velocity is
    unchanged. Stance: the shank rests, Mu y'' = -Mu + k (l0 - y), a harmonic oscillator;
    the normal force m3 + k (l0 - y) vanishes at y = l0 + m3 / k: lift-off, in closed form.
    The next flight starts with the shank at rest and ends at the centre-of-mass apex.
    Returns the next apex's (y, l, l'); the section fixes y' = m3 l' / M.
    """
    m1, m2, m3, l2, l3, k = p.m1, p.m2, p.m3, p.l2, p.l3, p.k_l
    M, Mu = m1 + m2 + m3, m1 + m2
    wf, ws = math.sqrt(k * M / (Mu * m3)), math.sqrt(k / Mu)

    def com_y(y_, l_):
        return y_ - (m2 * l2 + m3 * (l_ - l3)) / M

    # flight from the apex (COM velocity 0)
    yc0, xi0 = com_y(y, l), l - 1.0

    def leg(t):
        return 1.0 + xi0 * math.cos(wf * t) + ld / wf * math.sin(wf * t)

    def foot(t):  # foot height y - l with y = y_c + (m2 l2 + m3 (l - l3)) / M
        return yc0 - 0.5 * t * t + (m2 * l2 - m3 * l3) / M - Mu / M * leg(t)

    ts = np.linspace(0.0, 5.0, 50001)
    fs = np.array([foot(t) for t in ts])
    i = int(np.flatnonzero((fs[:-1] > 0) & (fs[1:] <= 0))[0])
    t_td = brentq(foot, ts[i], ts[i + 1], xtol=1e-15, rtol=1e-15)
    l_td = leg(t_td)
    ld_td = -xi0 * wf * math.sin(wf * t_td) + ld * math.cos(wf * t_td)
    v = -t_td + m3 / M * ld_td  # hip velocity, kept through the impact
    # stance: y - y_eq = R cos(ws s - phase); lift-off at y = l0 + m3/k going up
    y_eq = 1.0 - Mu / k
    a, b = l_td - y_eq, v / ws
    D = 1.0 + m3 / k - y_eq
    R = math.hypot(a, b)
    v_lo = ws * math.sqrt(R * R - D * D)
    # next flight: hip at l = l0 + m3/k with v_lo, shank at rest; COM apex after M'/M v_lo
    l_lo = 1.0 + m3 / k
    tau = Mu * v_lo / M
    yc = com_y(l_lo, l_lo) + Mu * v_lo / M * tau - 0.5 * tau * tau
    xi = (l_lo - 1.0) * math.cos(wf * tau) + v_lo / wf * math.sin(wf * tau)
    xid = -(l_lo - 1.0) * wf * math.sin(wf * tau) + v_lo * math.cos(wf * tau)
    l1 = 1.0 + xi
    return np.array([yc + (m2 * l2 + m3 * (l1 - l3)) / M, l1, xid])


def closed_form_jacobian(p, z, h=1e-6):
    J = np.empty((3, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        J[:, i] = (vertical_apex_map(p, *(z + e)) - vertical_apex_map(p, *(z - e))) / (2 * h)
    return J


@pytest.fixture(scope="module")
def passive():
    sec = ApexSection(UNDAMPED)
    # the closed form assumes the pinned foot (mu = inf): with finite friction the
    # perturbed hops slide as the normal force vanishes at lift-off
    return sec, monodromy(UNDAMPED, None, R0, section=sec, duration=3.0, friction=math.inf)


def test_passive_vertical_hop_map_matches_closed_form(passive):
    sec, _ = passive
    r1 = poincare_map(UNDAMPED, None, R0, section=sec, duration=3.0)
    np.testing.assert_allclose(r1[VERT], vertical_apex_map(UNDAMPED, 1.2, 1.0, 0.0),
                               atol=1e-9)
    np.testing.assert_array_equal(r1[SIDE], 0.0)  # it stays a vertical hop


def test_passive_vertical_hop_multipliers(passive):
    """Undamped passive hop, linearized at the apex state R0 (not a fixed point: every
    plastic impact loses the shank's kinetic energy, so a passive hop has no periodic orbit;
    the monodromy is the Jacobian of the one-stride map there). Known exactly:

    * mirror symmetry (x, phi, alpha -> -x, -phi, -alpha) decouples the vertical block
      (y, l, l') from the sideways one: the cross blocks vanish;
    * the vertical block has rank one: after the impact the shank rests on the ground and
      the hip moves on the undamped spring, and the stance ends at the fixed leg length
      l0 + m3 g / k_l with the speed its energy gives. One number (the stance energy)
      carries the stride's memory, so the vertical multipliers are {lambda_v, 0, 0}, with
      lambda_v = trace of the closed-form map's Jacobian (`vertical_apex_map`);
    * the whole 8x8 monodromy has rank <= 5: the plastic impact removes the two foot
      velocities, the post-impact states fill the 6-dimensional stance state space, and
      the lift-off guard removes one more: three multipliers are 0.
    """
    _, fr = passive
    J = fr.monodromy
    assert np.abs(J[np.ix_(VERT, SIDE)]).max() < 1e-9
    assert np.abs(J[np.ix_(SIDE, VERT)]).max() < 1e-9
    Jv = J[np.ix_(VERT, VERT)]
    Jc = closed_form_jacobian(UNDAMPED, np.array([1.2, 1.0, 0.0]))
    np.testing.assert_allclose(Jv, Jc, rtol=1e-5, atol=1e-6)
    ev_c = np.sort(np.abs(np.linalg.eigvals(Jc)))
    assert ev_c[1] < 1e-7  # rank one, analytically
    lam_v = np.trace(Jc)
    ev = np.linalg.eigvals(Jv)
    assert np.sort(np.abs(ev))[1] < 1e-6
    assert ev[np.argmax(np.abs(ev))].real == pytest.approx(lam_v, rel=1e-5)
    assert any(abs(e - lam_v) < 1e-5 for e in fr.eigenvalues)
    assert np.sum(fr.multipliers < 1e-6) == 3


QUOTED = {3.2: 5.09, 14.5: 5.34}  # docs/gaits.md: |lambda|max of the library gaits


@pytest.fixture(scope="module", params=[3.2, 14.5])
def library_floquet(request):
    return request.param, gait_floquet(load_library_gait(request.param))


def test_library_gait_floquet(library_floquet):
    speed, fr = library_floquet
    assert fr.names == NAMES  # motor-level replay: u is set by the controller, not a state
    assert np.all(np.isfinite(fr.eigenvalues)) and np.all(np.isfinite(fr.monodromy))
    assert fr.info["refined"] and fr.residual < 1e-9  # periodic orbit of the replay
    assert fr.info["residual_at_gait_apex"] < 5e-4  # the gait itself, replayed at 1 kHz
    assert fr.info["orbit_shift"] < 1e-3
    # open loop (replay clock: touch-down time is a state): rank <= 6, two zero multipliers
    assert np.sum(fr.multipliers < 1e-6) == 2
    # measured: open-loop unstable, the body tips over (pitch with forward speed)
    assert fr.spectral_radius > 1.0 and not fr.stable
    # docs/gaits.md quotes |lambda|max = 5.09 (3.2 cm/s) and 5.34 (14.5 cm/s)
    assert fr.spectral_radius == pytest.approx(QUOTED[speed], abs=0.005)
    assert fr.dominant_direction in ("phi", "x'", "phi'")
    d = fr.to_dict()
    assert d["stable"] is False and len(d["eigenvalues"]) == 8


def test_step_size_convergence_and_determinism():
    g = load_library_gait(14.5)
    a = gait_floquet(g, step=1e-4, refine=False)
    b = gait_floquet(g, step=1e-5, refine=False)
    c = gait_floquet(g, step=1e-5, refine=False)
    assert np.abs(a.eigenvalues - b.eigenvalues).max() < 1e-5
    np.testing.assert_array_equal(b.monodromy, c.monodromy)  # bit-identical
    np.testing.assert_array_equal(b.eigenvalues, c.eigenvalues)


def test_closed_loop_controller_restarts_fresh():
    """A stateful Python controller (force level: u is a state, 10 coordinates) built by the
    factory for every map evaluation gives a deterministic monodromy."""
    p = RobotParams.reference()
    calls = []

    def factory():
        memory = {"ticks": 0}
        calls.append(memory)

        def law(t, q, qd, u, phase):
            memory["ticks"] += 1  # internal state, restarted with every controller
            hip = -2.0 * (q[2] + q[3]) - 0.3 * (qd[2] + qd[3]) if phase == 0 else 0.0
            leg = 15.0 * (1.0 - q[4]) + (0.3 if phase == 1 and memory["ticks"] > 0 else 0.0)
            return (hip, leg)

        return PythonController(law, actuation="force", name="test pd")

    sec = ApexSection(p, include_motors=True)
    r0 = np.array([1.2, 0, 0, 1.0, 0.02, 0, 0, 0, 0, 0])
    fr = monodromy(p, factory, r0, section=sec, duration=2.6, step=1e-5)
    assert fr.monodromy.shape == (10, 10) and fr.names[-2:] == ("u_alpha", "u_l")
    assert len(calls) == 21 and all(m["ticks"] > 0 for m in calls)
    assert np.all(np.isfinite(fr.eigenvalues))
    again = monodromy(p, factory, r0, section=sec, duration=2.6, step=1e-5)
    np.testing.assert_array_equal(fr.monodromy, again.monodromy)


def test_bad_inputs():
    sec = ApexSection(UNDAMPED)
    with pytest.raises(ParameterError, match="z_apex"):
        poincare_map(UNDAMPED, None, R0[:5], section=sec, duration=3.0)
    with pytest.raises(ParameterError, match="step"):
        monodromy(UNDAMPED, None, R0, section=sec, duration=3.0, step=0.5)
    with pytest.raises(PoincareMapError, match="no apex"):
        apex_return(UNDAMPED, None, R0, section=sec, duration=1.0)
    with pytest.raises(PoincareMapError, match="fell"):  # tipped over before the apex
        apex_return(UNDAMPED, None, np.r_[R0[:4], 0.0, 2.0, 0.0, 0.0], section=sec,
                    duration=3.0)
