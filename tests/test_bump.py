"""Bump and normal mapping: tangent frames, the analytic tilt of a height ramp, normal maps."""
import math

import numpy as np
import pytest
from texture_helpers import atlas_of

from cgrender.textures import bump as B
from cgrender.textures.surface import surface_normal


def test_uv_tangents_reproduce_the_triangle():
    rng = np.random.default_rng(5)
    p = rng.normal(size=(3, 3))
    uv = rng.random((3, 2))
    dux, duy, duz, dvx, dvy, dvz, ok = B.uv_tangents(*p.ravel(), *uv.ravel())
    assert ok
    dpdu, dpdv = np.array([dux, duy, duz]), np.array([dvx, dvy, dvz])
    for k in (1, 2):
        d = uv[k] - uv[0]
        np.testing.assert_allclose(p[k] - p[0], d[0] * dpdu + d[1] * dpdv, atol=1e-12)
    *_, ok = B.uv_tangents(*p.ravel(), 0.2, 0.2, 0.2, 0.2, 0.2, 0.2)
    assert not ok


def test_dual_basis_is_the_gradient_of_u_and_v():
    rng = np.random.default_rng(6)
    a, b = rng.normal(size=3), rng.normal(size=3)
    gu_gv = np.array(B.dual_basis(*a, *b)).reshape(2, 3)
    np.testing.assert_allclose(gu_gv @ np.stack([a, b], axis=1), np.eye(2), atol=1e-12)
    n = np.cross(a, b)
    np.testing.assert_allclose(gu_gv @ n, 0.0, atol=1e-12)      # in the tangent plane


def _ramp(n=32, along="u", slope=1.0):
    """A height image h = slope * u (or v) at the texel centres."""
    c = (np.arange(n) + 0.5) / n
    h = np.tile(c, (n, 1)) if along == "u" else np.tile((1 - c)[:, None], (1, n))
    return np.repeat((slope * h)[..., None], 3, axis=2)


@pytest.mark.parametrize("along", ["u", "v"])
@pytest.mark.parametrize("filt", ["bilinear", "trilinear"])
def test_bump_of_a_linear_ramp_is_the_analytic_tilt(along, filt):
    # a plane like primitives.plane of size (sx, sz): dp/du = (sx, 0, 0), dp/dv = (0, 0, -sz)
    sx, sz, c, slope = 4.0, 2.0, 0.3, 0.8
    tex = atlas_of(_ramp(along=along, slope=slope), wrap="clamp", filt=filt,
                   slots={"mat_bump": [0], "bump_strength": [c]})
    n = surface_normal(tex, 0, 0.0, 1.0, 0.0, sx, 0.0, 0.0, 0.0, 0.0, -sz, 0.4, 0.6,
                       0.01, 0.0, 0.0, 0.01)
    # displacing by c h tilts the plane: y = c slope x / sx (or c slope (-z) / sz)
    if along == "u":
        want = np.array([-c * slope / sx, 1.0, 0.0])
    else:
        want = np.array([0.0, 1.0, c * slope / sz])
    want /= np.linalg.norm(want)
    np.testing.assert_allclose(n, want, atol=1e-6)
    tilt = math.degrees(math.acos(n[1]))
    assert tilt == pytest.approx(math.degrees(math.atan(c * slope / (sx if along == "u" else sz))),
                                 abs=1e-4)


def test_zero_strength_and_flat_height_leave_the_normal():
    tex = atlas_of(_ramp(), wrap="clamp", slots={"mat_bump": [0], "bump_strength": [0.0]})
    n = surface_normal(tex, 0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.5, 0.5,
                       0.0, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(n, [0.0, 0.0, 1.0])


def test_normal_map_follows_the_opengl_convention():
    n = (0.0, 0.0, 1.0)
    dpdu, dpdv = (2.0, 0.0, 0.0), (0.0, 3.0, 0.0)     # T = +x, B = +y
    one = np.float32(1.0)           # the scale, float32 as the material arrays hold it
    flat = B.normal_map_normal(*n, *dpdu, *dpdv, 0.5, 0.5, 1.0, one)
    np.testing.assert_allclose(flat, n, atol=1e-12)
    np.testing.assert_allclose(B.normal_map_normal(*n, *dpdu, *dpdv, 1.0, 0.5, 0.5, one), [1, 0, 0],
                               atol=1e-12)
    # green is +v ("up" in the image)
    np.testing.assert_allclose(B.normal_map_normal(*n, *dpdu, *dpdv, 0.5, 1.0, 0.5, one), [0, 1, 0],
                               atol=1e-12)
    # mirrored uvs (dp/dv = -y): green still follows +v
    np.testing.assert_allclose(B.normal_map_normal(*n, *dpdu, 0.0, -3.0, 0.0, 0.5, 1.0, 0.5, one),
                               [0, -1, 0], atol=1e-12)
    # through the atlas: a constant map tilting 45 degrees towards +u
    s = 0.5 + 0.5 / math.sqrt(2.0)
    img = np.tile([s, 0.5, s], (2, 2, 1))
    tex = atlas_of(img, slots={"mat_normal": [0]})
    got = surface_normal(tex, 0, *n, *dpdu, *dpdv, 0.3, 0.3, 0.0, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(got, np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0), atol=3e-3)
