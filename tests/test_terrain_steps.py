"""The steps join of rough ground: its profile, its validation, and a foot that meets its
risers (dropped onto a riser, onto a tread's edge, sliding into a riser): the foot never
enters the ground, takes the contact of the face it meets, and its force stays in the
friction cone that applies there (at the riser's foot: the sum of the tread's and the
riser's cones)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from monopod import Monopod, RobotParams, terrain
from monopod.errors import ParameterError
from monopod.simulator import State, core, passive, simulate

P = RobotParams.reference()
M = Monopod(P)
MU = 1.0
SIGMA = 0.14  # l0: the paper's 4.06 cm
W = terrain.RISER_DEFAULT


def steps(seed: int = 0, **kw) -> terrain.Rough:
    return terrain.Rough(sigma=SIGMA, seed=seed, length=12.0, join="steps", **kw)


def riser(ter: terrain.Rough, rise: float) -> int:
    """Breakpoint index k of the first riser (segment k, from xs[k] to xs[k+1]) that rises
    by more than `rise` (< 0: falls by more than -rise)."""
    xs, zs = ter.xs, ter.zs
    for k in range(1, xs.size - 1, 2):
        d = zs[k + 1] - zs[k]
        if (d > rise) if rise > 0 else (d < rise):
            return k
    raise AssertionError("no such riser")


def gaps(r, ter) -> np.ndarray:
    """Vertical gap foot - ground at every logged tick and every event."""
    qs = np.concatenate([r.q, np.array([e["z"][:5] for e in r.events()]).reshape(-1, 5)])
    feet = np.array([M.foot(q) for q in qs])
    return feet[:, 1] - ter.height(feet[:, 0])


def face_normal(ter, k) -> np.ndarray:
    s = (ter.zs[k + 1] - ter.zs[k]) / (ter.xs[k + 1] - ter.xs[k])
    return np.array([-s, 1.0]) / math.hypot(1.0, s)


def drop(ter, x_foot: float, above: float = 0.05, duration_s: float = 0.25, mu: float = MU):
    """The passive hopper, leg vertical at rest length, its foot `above` l0 over the highest
    ground within 2 mm of x_foot, released at rest."""
    top = max(ter.height(x_foot + d) for d in np.linspace(-0.007, 0.007, 29))
    st = State(q=(x_foot, top + above + 1.0, 0.0, 0.0, 1.0))
    return simulate(P, ter, passive(), duration_s=duration_s, initial_state=st, friction=mu)


# -- the profile ---------------------------------------------------------------------------
def test_steps_hold_each_sample_until_the_next_and_rise_over_the_riser_width():
    lin = terrain.Rough(sigma=SIGMA, seed=3, length=12.0)
    st = terrain.Rough(sigma=SIGMA, seed=3, length=12.0, join="steps")
    xs, zs = st.samples()
    np.testing.assert_array_equal(xs, lin.xs)  # the same samples, joined another way
    np.testing.assert_array_equal(zs, lin.zs)
    assert st.xs.size == 2 * lin.xs.size - 1 and np.all(np.diff(st.xs) > 0)
    for i in range(xs.size - 1):
        x = np.linspace(xs[i], xs[i + 1] - W, 7)  # the tread: level at the sample's height
        np.testing.assert_array_equal(st.height(x), zs[i])
        assert st.height(xs[i + 1]) == zs[i + 1]
        assert st.height(xs[i + 1] - 0.5 * W) == pytest.approx(0.5 * (zs[i] + zs[i + 1]),
                                                               abs=1e-11)
    # treads are level: their normal is straight up; a riser's leans by its steepness
    k = riser(st, 0.1)
    np.testing.assert_allclose(st.normal(0.5 * (st.xs[k - 1] + st.xs[k])), [0.0, 1.0])
    n = st.normal(0.5 * (st.xs[k] + st.xs[k + 1]))
    rise = st.zs[k + 1] - st.zs[k]
    assert math.degrees(math.atan2(-n[0], n[1])) == pytest.approx(
        math.degrees(math.atan(rise / W)), rel=1e-12)
    assert math.degrees(math.atan(rise / W)) > 88.0  # near vertical
    # the start zone and the far end as the linear join's
    assert st.height(0.5) == 0.0 and st.height(1e3) == lin.height(1e3)


def test_the_join_and_the_riser_are_validated_and_recorded():
    with pytest.raises(ParameterError, match="^join"):
        terrain.Rough(sigma=0.1, join="stairs")
    with pytest.raises(ParameterError, match="^riser.*steps"):
        terrain.Rough(sigma=0.1, riser=0.01)  # a linear join has no risers
    with pytest.raises(ParameterError, match="^riser"):
        terrain.Rough(sigma=0.1, join="steps", riser=0.06)  # over half the spacing
    with pytest.raises(ParameterError, match="^riser"):
        terrain.Rough(sigma=0.1, join="steps", riser=0.0)
    st = terrain.Rough(sigma=0.1, seed=2, join="steps", riser=0.01, length=5.0)
    d = st.to_dict()
    assert d["join"] == "steps" and d["riser"] == 0.01
    back = terrain.from_dict(d)
    np.testing.assert_array_equal(back.xs, st.xs)
    np.testing.assert_array_equal(back.zs, st.zs)
    # files written before the join existed read as linear
    old = {k: v for k, v in terrain.Rough(sigma=0.1, seed=2).to_dict().items() if k != "join"}
    assert terrain.from_dict(old).join == "linear"
    assert terrain.Rough(sigma=0.1).to_dict()["join"] == "linear"
    assert "riser" not in terrain.Rough(sigma=0.1).to_dict()


# -- a foot meets a riser ------------------------------------------------------------------
def test_a_foot_dropped_onto_a_riser_slides_down_its_face_into_the_corner():
    ter = steps()
    k = riser(ter, 0.08)
    x0, x1 = ter.xs[k], ter.xs[k + 1]
    r = drop(ter, 0.5 * (x0 + x1))
    assert not r.failed or r.failure_code not in (core.FAIL_INCONSISTENT, core.FAIL_ZENO)
    td = r.events("touchdown")[0]
    # it lands on the riser's face and takes that face's normal (near horizontal, facing
    # back down the step), not the tread's
    assert x0 < td["info"][0] < x1
    np.testing.assert_allclose(td["info"][2:4], face_normal(ter, k), rtol=0, atol=1e-12)
    assert abs(td["info"][2]) > 0.999
    # the foot falls nearly along the face: the impact stops only its tiny normal motion,
    # friction cannot stop the rest, so it slides down (backward along the face's tangent)
    kinds = [(e["kind"], int(e["info"][5])) for e in r.events()]
    assert kinds[0] == ("touchdown", -2), kinds
    # ... into the concave corner at the riser's foot, where the tread stops it: an impact
    # at the corner, after which the foot is wedged there
    imp = r.events("impact")
    assert imp, kinds
    f = M.foot(imp[0]["z"][:5])
    assert f[0] == pytest.approx(x0, abs=1e-9) and f[1] == pytest.approx(ter.zs[k], abs=1e-9)
    assert gaps(r, ter).min() > -1e-9  # never inside the ground
    stance = r.phase == 1
    assert stance.any() and r.friction_ratio[stance].max() <= MU * (1 + 1e-9)


@pytest.mark.parametrize("side", ["up", "down"])
def test_a_foot_dropped_onto_a_treads_edge_lands_on_the_tread(side):
    """The convex edge at the top of a riser: exactly on it (a step up: the tread starts
    there) or just on the tread before a step down, the foot lands on the level tread (normal
    straight up) and sticks: its force vertical, no friction needed."""
    ter = steps()
    if side == "up":
        k = riser(ter, 0.08)
        x, z_top = ter.xs[k + 1], ter.zs[k + 1]
    else:
        k = riser(ter, -0.08)
        x, z_top = ter.xs[k] - 1e-7, ter.zs[k]
    r = drop(ter, x, duration_s=0.15)
    td = r.events("touchdown")[0]
    assert td["info"][0] == pytest.approx(x, abs=1e-9)
    assert td["info"][1] == pytest.approx(z_top, abs=1e-12)
    np.testing.assert_allclose(td["info"][2:4], [0.0, 1.0], atol=1e-15)
    assert int(td["info"][5]) == 1  # stick
    assert gaps(r, ter).min() > -1e-9
    stance = r.phase == 1
    assert stance.any() and r.friction_ratio[stance].max() < 1e-6  # a vertical push


def _sliding_start(ter, k, lean_deg, dist):
    """In stance on the tread `dist` short of riser k's foot, the leg leaning back from the
    foot (the foot ahead of the hip), compressed to 0.85 l0, the hip spring at rest: the
    leg's push drives the foot forward harder than friction holds it, so it slides forward
    into the riser."""
    x_corner, z = ter.xs[k], ter.zs[k]
    x_foot = x_corner - dist
    lean = math.radians(lean_deg)
    l = 0.85
    q = (x_foot - l * math.sin(lean), z + l * math.cos(lean), 0.0, lean, l)
    u = (lean - P.alpha0, 0.0)
    assert M.foot(q) == pytest.approx([x_foot, z], abs=1e-12)
    return State(q=q, u=u, phase="stance"), u


@pytest.mark.parametrize("lean_deg, dist, mu", [(35.0, 0.07, 0.3), (30.0, 0.03, 0.2)])
def test_a_foot_sliding_into_a_riser_is_stopped_by_its_face_and_wedged_in_the_corner(
        lean_deg, dist, mu):
    ter = steps()
    k = riser(ter, 0.08)
    x_corner, z = ter.xs[k], ter.zs[k]
    st, u = _sliding_start(ter, k, lean_deg, dist)
    r = simulate(P, ter, passive(u), duration_s=0.1, initial_state=st, friction=mu)
    ev = r.events()
    kinds = [(e["kind"], int(e["info"][5])) for e in ev]
    assert kinds[:2] == [("slide", 2), ("impact", 1)], kinds  # forward, then wedged
    e = ev[1]
    f = M.foot(e["z"][:5])
    assert f[0] == pytest.approx(x_corner, abs=1e-9) and f[1] == pytest.approx(z, abs=1e-12)
    # the riser's face stopped it: no velocity into the riser after the impact
    v = M.contact_jacobian(e["z"][:5]) @ e["z"][5:10]
    n_r = face_normal(ter, k)
    assert abs(v @ n_r) < 1e-9
    # the reported normal of the wedge is the bisector of the two faces' normals
    n_t = face_normal(ter, k - 1)
    bis = (n_t + n_r) / np.linalg.norm(n_t + n_r)
    np.testing.assert_allclose(e["info"][2:4], bis, atol=1e-12)
    # held there while it sticks: the foot moves neither through the riser nor up it
    t_next = ev[2]["t"] if len(ev) > 2 else np.inf
    wedged = (r.contact == core.STICK) & (r.t > e["t"]) & (r.t < t_next)
    assert wedged.sum() > 10
    feet = np.array([M.foot(q) for q in r.q[wedged]])
    np.testing.assert_allclose(feet, np.tile([x_corner, z], (feet.shape[0], 1)), atol=1e-9)
    assert gaps(r, ter).min() > -1e-9
    # the force lies in the cone that applies, both faces' cones summed (checked by an
    # independent decomposition); measured against one face alone (the bisector's frame, as
    # logged), the ratio exceeds mu although the force is admissible
    fr = r.friction_ratio[wedged]
    assert fr.max() <= mu * (1 + 1e-9)
    lt, ln = r.lam[wedged].T
    assert np.all(ln > 0) and (np.abs(lt) / ln).max() > mu
    _check_need_against_the_cone_sum(r.lam[wedged], bis, n_t, n_r, fr, mu)
    assert r.summary()["max_friction_ratio"] <= mu * (1 + 1e-9)


def _check_need_against_the_cone_sum(lam_logged, bis, n_l, n_r, fr, mu):
    """Independent check of the logged friction need at a wedge: the force (rebuilt in the
    world frame from the logged bisector frame) is a sum of a force in the left face's cone
    and one in the right face's cone for mu' = the logged need, not for a slightly smaller
    mu' (2-by-2 solves on the cones' edges)."""
    t_b = np.array([bis[1], -bis[0]])
    for (lt, ln), need in zip(lam_logged, fr, strict=True):
        f = lt * t_b + ln * bis
        for m, want in ((need * (1 + 1e-9) + 1e-12, True), (need * (1 - 1e-6), False)):
            if m <= 0 and not want:
                continue
            e_r = n_l + m * np.array([n_l[1], -n_l[0]])  # the sum cone's edges
            e_l = n_r - m * np.array([n_r[1], -n_r[0]])
            a, b = np.linalg.solve(np.column_stack([e_r, e_l]), f)
            assert (a >= -1e-12 and b >= -1e-12) == want, (lt, ln, need, m, a, b)


def test_the_wedged_ticks_of_scenario_4_on_rough_ground_stay_within_mu():
    """`monopod scenario 4 --terrain rough --sigma-cm 1` printed max friction ratio 2.078 at
    mu = 1 before the ratio was measured against the cone that applies: one stick tick
    wedged at a concave vertex 63.8 s in, whose |lambda_t| / lambda_n in the bisector's
    frame is 2.078. Against both faces' cones it is within mu, as every tick is."""
    from monopod.scenarios import run_scenario
    from monopod.terrain_spec import make_terrain

    run = run_scenario(4, terrain=make_terrain("rough", sigma_cm=1.0, seed=0),
                       duration_s=64.0, friction=1.0)
    r = run.result
    assert run.summary["max_friction_ratio"] <= 1.0 + 1e-12
    lt, ln = r.lam.T
    stance = (r.phase == 1) & (ln > 0)
    single = np.abs(lt[stance]) / ln[stance]
    k = int(np.argmax(single))
    assert single[k] == pytest.approx(2.078, abs=1e-3)  # the tick the issue saw
    assert r.contact[stance][k] == core.STICK and r.friction_ratio[stance][k] <= 1.0


def test_the_friction_need_at_a_wedge_is_the_least_mu_of_the_summed_cones():
    """contact.friction_need against an independent bisection on mu of the cone-sum test
    (a force is in cone_L(mu) + cone_R(mu) iff it is a non-negative combination of the sum
    cone's edges n_L + mu t_L and n_R - mu t_R), for forces leaning past either face, inside
    the fan of the normals, and where the wedge jams; on one face |lambda_t| / lambda_n."""
    from monopod.simulator.contact import friction_need

    rng = np.random.default_rng(5)
    ter = steps()
    k = riser(ter, 0.08)
    n_l, n_r = face_normal(ter, k - 1), face_normal(ter, k)  # tread, rising riser
    delta = math.atan2(n_l[0] * n_r[1] - n_l[1] * n_r[0], n_l @ n_r)
    mu_jam = math.tan(0.5 * (math.pi - delta))

    def inside(f, m):
        if m >= mu_jam:
            return True
        e_r = n_l + m * np.array([n_l[1], -n_l[0]])
        e_l = n_r - m * np.array([n_r[1], -n_r[0]])
        a, b = np.linalg.solve(np.column_stack([e_r, e_l]), f)
        return a >= 0 and b >= 0

    sides = set()
    for ang in rng.uniform(-math.pi, math.pi, 400):
        f = np.array([math.cos(ang), math.sin(ang)]) * rng.uniform(0.1, 10)
        need = friction_need(f[0], f[1], n_l[0], n_l[1], n_r[0], n_r[1], 0.0, 0.0)
        lo, hi = 0.0, mu_jam
        if inside(f, 0.0):
            hi = 0.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if inside(f, mid) else (mid, hi)
        assert need == pytest.approx(hi, rel=1e-9, abs=1e-12), (f, need, hi)
        t_l = np.array([n_l[1], -n_l[0]])
        t_r = np.array([n_r[1], -n_r[0]])
        sides.add("left" if f @ t_l > 0 and need > 0 and need < mu_jam else
                  "right" if -(f @ t_r) > 0 and 0 < need < mu_jam else
                  "fan" if need == 0 else "jam")
    assert sides == {"left", "right", "fan", "jam"}
    # one face: the plain ratio, inf without a normal force
    assert friction_need(0.3, 1.0, 0.0, 1.0, 0.0, 1.0, -0.3, 1.0) == pytest.approx(0.3)
    assert friction_need(0.3, -1.0, 0.0, 1.0, 0.0, 1.0, 0.3, -1.0) == math.inf
