"""Terrain profiles: statistics, continuity, composition, normals, bad input."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from monopod import terrain
from monopod.errors import ParameterError


def test_rough_statistics_match_sigma():
    r = terrain.Rough(sigma=0.14, seed=5, length=5000.0)
    z = r.zs[1:]
    n = z.size
    # sample std of n i.i.d. normals: relative standard error 1/sqrt(2n); allow 4 of them
    assert abs(z.std() / 0.14 - 1) < 4 / math.sqrt(2 * n)
    assert abs(z.mean()) < 4 * 0.14 / math.sqrt(n)
    # independent samples: lag-1 autocorrelation near zero
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 4 / math.sqrt(n)
    np.testing.assert_allclose(np.diff(r.xs), 0.1)


def test_rough_has_flat_start_zone_and_is_reproducible():
    a = terrain.Rough(sigma=0.1, seed=1)
    b = terrain.Rough(sigma=0.1, seed=1)
    c = terrain.Rough(sigma=0.1, seed=2)
    x = np.linspace(-3, 1.0, 50)
    assert np.all(a.height(x) == 0.0)
    assert np.array_equal(a.zs, b.zs) and not np.array_equal(a.zs, c.zs)
    assert a.height(1.05) != 0.0


@settings(max_examples=60, deadline=None)
@given(st.floats(1.0, 40.0))
def test_rough_is_piecewise_linear_and_continuous(x):
    r = terrain.Rough(sigma=0.1, seed=9, length=50.0)
    i = np.searchsorted(r.xs, x, side="right") - 1
    w = (x - r.xs[i]) / (r.xs[i + 1] - r.xs[i])
    assert r.height(x) == pytest.approx((1 - w) * r.zs[i] + w * r.zs[i + 1], abs=1e-14)
    eps = 1e-9
    assert abs(r.height(x + eps) - r.height(x - eps)) < 1e-7
    n = r.normal(x)
    assert np.linalg.norm(n) == pytest.approx(1.0) and n[1] > 0


def test_slope_height_slope_normal():
    s = terrain.Slope(20.0)
    t = math.tan(math.radians(20))
    assert s.height(2.0) == pytest.approx(2 * t)
    assert s.slope(-1.3) == pytest.approx(t)
    np.testing.assert_allclose(
        s.normal(0.4), [-math.sin(math.radians(20)), math.cos(math.radians(20))]
    )


def test_composition_adds_profiles():
    r = terrain.Rough(sigma=0.1, seed=3, length=30.0)
    s = terrain.Slope(-10.0)
    c = s + r
    x = np.linspace(-2, 35, 400)
    np.testing.assert_allclose(c.height(x), s.height(x) + r.height(x), atol=1e-13)
    assert c.describe() == "slope -10 deg + rough sigma=0.1 l0 seed=3"
    back = terrain.from_dict(c.to_dict())
    np.testing.assert_array_equal(back.height(x), c.height(x))


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: terrain.Rough(sigma=-0.01), "sigma"),
        (lambda: terrain.Rough(sigma=0.1, spacing=0.0), "spacing"),
        (lambda: terrain.Rough(sigma=0.1, seed=-3), "seed"),
        (lambda: terrain.Rough(sigma=0.1, seed=1.5), "seed"),
        (lambda: terrain.Slope(80.0), "slope_deg"),
        (lambda: terrain.Slope(float("nan")), "slope_deg"),
        (lambda: terrain.from_dict({"type": "lava"}), "terrain.type"),
    ],
)
def test_bad_terrain_rejected_naming_the_field(make, field):
    with pytest.raises(ParameterError) as e:
        make()
    assert e.value.field == field and field in str(e.value)


@settings(max_examples=300, deadline=None)
@given(gaps=st.lists(st.sampled_from([0.0, 1e-4, 0.01, 0.029, 0.03, 0.031, 1.0, 40.0]),
                     min_size=0, max_size=60),
       probes=st.lists(st.floats(-2.0, 100.0, allow_nan=False), min_size=1, max_size=20))
def test_locate_finds_the_segment_on_even_and_uneven_profiles(gaps, probes):
    """`_locate`, whatever the spacing (even, risers of width 0 or 1e-4, clusters and one
    far point), answers the largest i with xs[i] <= x (numpy's searchsorted), -1 left of
    the first point (and for NaN), n - 1 from the last on; at every breakpoint exactly too."""
    xs = np.cumsum([0.0, *gaps]) - 1.0
    for x in [*probes, *xs.tolist(), -math.inf, math.inf]:
        want = int(np.searchsorted(xs, x, side="right")) - 1
        assert terrain._locate(xs, x) == want, (xs, x)
    assert terrain._locate(xs, math.nan) == -1
