"""Reflection, refraction and Fresnel against closed forms."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cgrender.shading.fresnel import fresnel_dielectric, fresnel_schlick, reflect, refract


@pytest.mark.parametrize("n", [1.33, 1.5, 2.4])
def test_fresnel_at_normal_incidence(n):
    expected = ((n - 1) / (n + 1)) ** 2
    assert fresnel_dielectric(1.0, 1.0, n) == pytest.approx(expected, rel=1e-12)
    assert fresnel_dielectric(1.0, n, 1.0) == pytest.approx(expected, rel=1e-12)
    assert fresnel_schlick(1.0, 1.0, n) == pytest.approx(expected, rel=1e-12)


def test_fresnel_grazing_and_brewster():
    assert fresnel_dielectric(0.0, 1.0, 1.5) == pytest.approx(1.0)
    # at Brewster's angle r_p = 0, so F = r_s^2 / 2
    tb = math.atan(1.5)
    ci = math.cos(tb)
    ct = math.cos(math.asin(math.sin(tb) / 1.5))
    rs = (ci - 1.5 * ct) / (ci + 1.5 * ct)
    assert fresnel_dielectric(ci, 1.0, 1.5) == pytest.approx(rs * rs / 2, rel=1e-12)


def test_total_internal_reflection_past_the_critical_angle():
    n = 1.5
    crit = math.asin(1 / n)
    for angle in (crit + 1e-6, crit + 0.1, math.radians(80)):
        c = math.cos(angle)
        assert fresnel_dielectric(c, n, 1.0) == 1.0
        d = (math.sin(angle), -c, 0.0)
        ok, *_ = refract(*d, 0.0, 1.0, 0.0, n / 1.0)
        assert not ok
    below = crit - 1e-3
    ok, *_ = refract(math.sin(below), -math.cos(below), 0.0, 0.0, 1.0, 0.0, n)
    assert ok
    assert fresnel_dielectric(math.cos(below), n, 1.0) < 1.0


@pytest.mark.parametrize("angle", [0.0, 10.0, 35.0, 60.0, 85.0])
@pytest.mark.parametrize("n1,n2", [(1.0, 1.5), (1.5, 1.0), (1.0, 1.33)])
def test_refraction_obeys_snell(angle, n1, n2):
    a = math.radians(angle)
    d = np.array([math.sin(a), -math.cos(a), 0.0])
    ok, tx, ty, tz = refract(*d, 0.0, 1.0, 0.0, n1 / n2)
    if n1 * math.sin(a) / n2 > 1.0:
        assert not ok
        return
    assert ok
    t = np.array([tx, ty, tz])
    assert np.linalg.norm(t) == pytest.approx(1.0, abs=1e-12)
    assert ty < 0.0                                    # continues through the surface
    sin_t = math.hypot(tx, tz)
    assert n1 * math.sin(a) == pytest.approx(n2 * sin_t, abs=1e-12)
    assert np.cross(d, [0, 1, 0]) @ t == pytest.approx(0.0, abs=1e-12)  # in the plane


def test_mirror_reflection():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        r = np.array(reflect(*d, *n))
        np.testing.assert_allclose(r, d - 2 * (d @ n) * n, atol=1e-12)
        assert np.linalg.norm(r) == pytest.approx(1.0)
        assert r @ n == pytest.approx(-(d @ n))
