"""Tests for the Blinn-Phong model (cgrender.shading): shade_point, blinn_phong_light and
light_incidence called directly, against closed-form values at chosen angles and
distances."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cgrender.scene.arrays import (
    LIGHT_AMBIENT,
    LIGHT_DIRECTIONAL,
    LIGHT_POINT,
    Lights,
    Materials,
    complete_materials,
)
from cgrender.shading.blinn_phong import blinn_phong_light
from cgrender.shading.lights import light_incidence
from cgrender.shading.shade import shade_point

KA = np.array([0.2, 0.1, 0.05])
KD = np.array([0.5, 0.25, 0.1])
KS = np.array([0.3, 0.6, 0.9])
P = 20.0


def mats(ka=KA, kd=KD, ks=KS, p=P):
    """Materials arrays with material 0 = the given one and a decoy material 1."""
    ka = np.array([ka, [9, 9, 9]], np.float32)
    kd = np.array([kd, [9, 9, 9]], np.float32)
    ks = np.array([ks, [9, 9, 9]], np.float32)
    return ka, kd, ks, np.array([p, 1.0], np.float32)


def lights(*entries):
    """entries: (kind, position, direction, intensity)."""
    kind = np.array([e[0] for e in entries], np.int8)
    pos = np.array([e[1] for e in entries], np.float32).reshape(-1, 3)
    dirs = np.array([e[2] for e in entries], np.float32).reshape(-1, 3)
    inten = np.array([e[3] for e in entries], np.float32).reshape(-1, 3)
    return kind, pos, dirs, inten


def shade(light_arrays, p, n, v, vis=None, m=0, **mat):
    ka, kd, ks, sh = mats(**mat)
    kind, pos, dirs, inten = light_arrays
    # visibility: (l, 3) RGB transmittance per light; a per-light scalar is broadcast
    vis = np.ones(kind.shape[0]) if vis is None else np.asarray(vis, np.float64)
    if vis.ndim == 1:
        vis = np.repeat(vis[:, None], 3, axis=1)
    # the material index as the renderers pass it (int32), so the test loads their
    # compiled variant instead of compiling an int64 one
    return np.array(shade_point(as_materials(ka, kd, ks, sh), np.int32(m),
                                as_lights(kind, pos, dirs, inten), vis, *p, *n, *v))


def as_lights(kind, pos, dirs, inten):
    """A scene.arrays.Lights bundle of these arrays (no area lights: u = v = 0)."""
    z = np.zeros_like(pos)
    return Lights(kind, pos, dirs, inten, z, z)


def as_materials(ka, kd, ks, sh):
    """A scene.arrays.Materials bundle: Blinn-Phong terms, no reflection or transmission
    (and, by complete_materials, no emission or cut-out)."""
    return complete_materials(Materials(ka, kd, ks, sh, np.zeros_like(kd), np.zeros_like(kd),
                                        np.ones(kd.shape[0], np.float32)))


def f32(a):
    return np.asarray(a, np.float32).astype(np.float64)


I = np.array([8.0, 4.0, 2.0])
ORIGIN = (0.0, 0.0, 0.0)
UP = (0.0, 0.0, 1.0)


def test_point_light_straight_above_viewer_along_normal():
    r = 2.0
    light = lights((LIGHT_POINT, (0, 0, r), ORIGIN, I))
    got = shade(light, ORIGIN, UP, UP)
    # n.l = 1 and h = n (v = l = n): kd I / r^2 + ks I / r^2
    np.testing.assert_allclose(got, (f32(KD) + f32(KS)) * I / r**2, rtol=1e-6)


@pytest.mark.parametrize("r", [0.5, 1.0, 3.0])
def test_point_light_falls_off_as_inverse_square(r):
    light = lights((LIGHT_POINT, (1.0, 2.0, 3.0 + r), ORIGIN, I))
    got = shade(light, (1.0, 2.0, 3.0), UP, UP, ks=(0, 0, 0))
    np.testing.assert_allclose(got, f32(KD) * I / r**2, rtol=1e-5)


def test_sixty_degree_incidence_halves_the_diffuse_term():
    r = 3.0
    a = math.radians(60.0)
    light = lights((LIGHT_POINT, (r * math.sin(a), 0.0, r * math.cos(a)), ORIGIN, I))
    got = shade(light, ORIGIN, UP, UP, ks=(0, 0, 0))
    np.testing.assert_allclose(got, 0.5 * f32(KD) * I / r**2, rtol=1e-5)
    # and the same with a directional light (no falloff)
    light = lights((LIGHT_DIRECTIONAL, ORIGIN, (-math.sin(a), 0.0, -math.cos(a)), I))
    got = shade(light, ORIGIN, UP, UP, ks=(0, 0, 0))
    np.testing.assert_allclose(got, 0.5 * f32(KD) * I, rtol=1e-5)


@pytest.mark.parametrize("alpha_deg", [10.0, 30.0, 40.0])
def test_specular_is_cos_half_angle_to_the_power_p(alpha_deg):
    # light along n, viewer at 2 alpha from n: the half vector is alpha from n
    r = 2.0
    alpha = math.radians(alpha_deg)
    light = lights((LIGHT_POINT, (0, 0, r), ORIGIN, I))
    v = (math.sin(2 * alpha), 0.0, math.cos(2 * alpha))
    got = shade(light, ORIGIN, UP, v)
    e = I / r**2
    want = f32(KD) * e + f32(KS) * e * math.cos(alpha) ** P
    np.testing.assert_allclose(got, want, rtol=1e-5)
    # the model is Blinn-Phong, not Phong: Phong's (r.v)^p = cos(2 alpha)^p differs
    phong = f32(KD) * e + f32(KS) * e * math.cos(2 * alpha) ** P
    assert not np.allclose(got, phong, rtol=1e-3)


def test_blinn_phong_light_direct_half_vector():
    # l at 60 deg, v at -20 deg from n in the xz plane: h at 20 deg from n
    l = (math.sin(math.radians(60)), 0.0, math.cos(math.radians(60)))
    v = (-math.sin(math.radians(20)), 0.0, math.cos(math.radians(20)))
    out = blinn_phong_light(0.5, 0.5, 0.5, 1.0, 1.0, 1.0, 8.0, 0.0, 0.0, 1.0, *v, *l,
                            2.0, 2.0, 2.0)
    want = 0.5 * 2.0 * 0.5 + 1.0 * 2.0 * math.cos(math.radians(20)) ** 8
    np.testing.assert_allclose(out, [want] * 3, rtol=1e-12)


def test_ambient_is_ka_times_ia_whatever_the_geometry():
    ia = np.array([0.5, 0.25, 1.0])
    light = lights((LIGHT_AMBIENT, ORIGIN, ORIGIN, ia))
    for n in (UP, (0.0, 0.0, -1.0), (1.0, 0.0, 0.0)):
        got = shade(light, (3.0, -1.0, 2.0), n, UP)
        np.testing.assert_allclose(got, f32(KA) * ia, rtol=1e-6)
    # ambient adds to the other lights
    both = lights((LIGHT_AMBIENT, ORIGIN, ORIGIN, ia), (LIGHT_POINT, (0, 0, 2), ORIGIN, I))
    got = shade(both, ORIGIN, UP, UP)
    np.testing.assert_allclose(got, f32(KA) * ia + (f32(KD) + f32(KS)) * I / 4, rtol=1e-6)


def test_directional_light_has_no_falloff():
    light = lights((LIGHT_DIRECTIONAL, ORIGIN, (0.0, 0.0, -1.0), I))
    near = shade(light, (0.0, 0.0, 0.0), UP, UP)
    far = shade(light, (50.0, -20.0, -1000.0), UP, UP)
    np.testing.assert_allclose(near, (f32(KD) + f32(KS)) * I, rtol=1e-6)
    np.testing.assert_allclose(far, near, rtol=1e-12)


def test_light_behind_the_surface_gives_nothing_not_even_a_highlight():
    # light slightly below the tangent plane; the viewer along n, so n.h > 0 would give a
    # highlight if the specular term were not gated by n.l > 0
    r = 2.0
    a = math.radians(95.0)
    l = (math.sin(a), 0.0, math.cos(a))
    light = lights((LIGHT_POINT, (r * l[0], 0.0, r * l[2]), ORIGIN, I))
    v = UP
    h = np.add(l, v)
    assert h[2] / np.linalg.norm(h) > 0.5      # the half vector is well above the surface
    np.testing.assert_array_equal(shade(light, ORIGIN, UP, v), [0.0, 0.0, 0.0])
    light = lights((LIGHT_DIRECTIONAL, ORIGIN, (0.0, 0.0, 1.0), I))   # from below
    np.testing.assert_array_equal(shade(light, ORIGIN, UP, v), [0.0, 0.0, 0.0])
    # grazing: n.l = 0 exactly
    light = lights((LIGHT_DIRECTIONAL, ORIGIN, (-1.0, 0.0, 0.0), I))
    np.testing.assert_array_equal(shade(light, ORIGIN, UP, v), [0.0, 0.0, 0.0])


def test_visibility_scales_each_light():
    a = (LIGHT_POINT, (0, 0, 2), ORIGIN, I)
    b = (LIGHT_DIRECTIONAL, ORIGIN, (0.0, 0.0, -1.0), (1.0, 1.0, 1.0))
    only_a = shade(lights(a), ORIGIN, UP, UP)
    only_b = shade(lights(b), ORIGIN, UP, UP)
    assert np.all(only_b > 0)
    np.testing.assert_allclose(shade(lights(a, b), ORIGIN, UP, UP), only_a + only_b, rtol=1e-6)
    np.testing.assert_allclose(shade(lights(a, b), ORIGIN, UP, UP, vis=[1.0, 0.0]), only_a,
                               rtol=1e-6)
    np.testing.assert_allclose(shade(lights(a, b), ORIGIN, UP, UP, vis=[0.0, 1.0]), only_b,
                               rtol=1e-6)
    np.testing.assert_allclose(shade(lights(a, b), ORIGIN, UP, UP, vis=[0.5, 1.0]),
                               0.5 * only_a + only_b, rtol=1e-6)
    # an RGB transmittance scales each channel separately
    np.testing.assert_allclose(
        shade(lights(a, b), ORIGIN, UP, UP, vis=[[1.0, 0.5, 0.0], [0.0, 0.0, 0.0]]),
        only_a * [1.0, 0.5, 0.0], rtol=1e-6)
    np.testing.assert_array_equal(
        shade(lights(a, b), ORIGIN, UP, UP, vis=[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), 0.0)
    # ambient light ignores visibility
    amb = lights((LIGHT_AMBIENT, ORIGIN, ORIGIN, (1.0, 1.0, 1.0)))
    np.testing.assert_allclose(shade(amb, ORIGIN, UP, UP, vis=[[0.0, 0.0, 0.0]]), f32(KA), rtol=1e-6)


def test_material_index_selects_the_row():
    light = lights((LIGHT_AMBIENT, ORIGIN, ORIGIN, (1.0, 1.0, 1.0)))
    np.testing.assert_allclose(shade(light, ORIGIN, UP, UP, m=1), [9, 9, 9])


def test_light_incidence_point_directional_ambient():
    kind, pos, dirs, inten = lights((LIGHT_POINT, (1.0, 2.0, 5.0), ORIGIN, I),
                                    (LIGHT_DIRECTIONAL, ORIGIN, (0.0, -0.6, -0.8), I),
                                    (LIGHT_AMBIENT, ORIGIN, ORIGIN, I))
    lx, ly, lz, dist, er, eg, eb = light_incidence(as_lights(kind, pos, dirs, inten), 0, 1.0, 2.0, 1.0)
    assert dist == pytest.approx(4.0)
    np.testing.assert_allclose([lx, ly, lz], [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose([er, eg, eb], I / 16.0, rtol=1e-12)
    # an off-axis point: r = 5 (3-4-0 triangle)
    lx, ly, lz, dist, er, eg, eb = light_incidence(as_lights(kind, pos, dirs, inten), 0, -2.0, -2.0, 5.0)
    assert dist == pytest.approx(5.0)
    np.testing.assert_allclose([lx, ly, lz], [0.6, 0.8, 0.0], atol=1e-7)
    np.testing.assert_allclose([er, eg, eb], I / 25.0, rtol=1e-6)
    lx, ly, lz, dist, er, eg, eb = light_incidence(as_lights(kind, pos, dirs, inten), 1, 7.0, 8.0, 9.0)
    assert dist == math.inf
    np.testing.assert_allclose([lx, ly, lz], [0.0, 0.6, 0.8], atol=1e-7)
    np.testing.assert_allclose([er, eg, eb], I, rtol=1e-12)
    out = light_incidence(as_lights(kind, pos, dirs, inten), 2, 0.0, 0.0, 0.0)
    assert out[4:] == (0.0, 0.0, 0.0)
