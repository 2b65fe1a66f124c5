"""Tests for cgrender.core.transform: closed-form images of chosen points under the
modelling, viewing, projection and viewport matrices."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cgrender.core.transform import (
    compose_trs,
    look_at,
    orthographic,
    perspective,
    rotation_axis_angle,
    rotation_euler,
    scaling,
    transform_normals,
    transform_points,
    translation,
    viewport,
)


def apply(m, p):
    """4x4 matrix on a point, returning the full homogeneous 4-vector."""
    return m @ np.append(np.asarray(p, np.float64), 1.0)


def ndc(m, p):
    c = apply(m, p)
    return c[:3] / c[3], c[3]


# ------------------------------------------------------------------ look_at

def test_look_at_point_straight_ahead_maps_to_negative_z():
    eye = np.array([1.0, 2.0, 3.0])
    target = np.array([4.0, -2.0, 3.0])            # distance 5
    v, r, u, f = look_at(eye, target, (0.0, 1.0, 0.0))
    np.testing.assert_allclose(apply(v, target), [0.0, 0.0, -5.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(apply(v, eye), [0.0, 0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(f, [0.6, -0.8, 0.0], atol=1e-12)
    # further along the viewing direction -> further down -z
    np.testing.assert_allclose(apply(v, eye + 7.0 * f)[:3], [0.0, 0.0, -7.0], atol=1e-12)


def test_look_at_basis_is_right_handed_orthonormal_and_maps_axes():
    eye = np.array([0.5, 1.0, 4.0])
    v, r, u, f = look_at(eye, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    basis = np.stack([r, u, f])
    np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.cross(r, u), -f, atol=1e-12)   # camera +z is backwards
    assert np.linalg.det(v[:3, :3]) == pytest.approx(1.0)
    # camera x = right, y = up
    np.testing.assert_allclose(apply(v, eye + 2.0 * r)[:3], [2.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(apply(v, eye + 3.0 * u)[:3], [0.0, 3.0, 0.0], atol=1e-12)
    # up' is the component of up perpendicular to forward: a tilted camera keeps +y up
    assert u[1] > 0 and abs(u @ f) < 1e-12
    # looking down -z from +z with +y up: right is +x
    _, r0, u0, f0 = look_at((0, 0, 5), (0, 0, 0), (0, 1, 0))
    np.testing.assert_allclose([r0, u0, f0], [[1, 0, 0], [0, 1, 0], [0, 0, -1]], atol=1e-12)


def test_look_at_rejects_degenerate_inputs():
    with pytest.raises(ValueError):
        look_at((1, 1, 1), (1, 1, 1), (0, 1, 0))
    with pytest.raises(ValueError):
        look_at((0, 0, 0), (0, 5, 0), (0, 1, 0))


# ------------------------------------------------------------------ projections

@pytest.mark.parametrize("near,far", [(0.1, 100.0), (1.0, 3.0), (0.01, 1000.0)])
def test_perspective_near_far_map_to_ndc_z_minus_one_plus_one(near, far):
    p = perspective(60.0, 1.5, near, far)
    (x, y, z), w = ndc(p, (0.0, 0.0, -near))
    assert z == pytest.approx(-1.0, abs=1e-9) and w == pytest.approx(near)
    (x, y, z), w = ndc(p, (0.0, 0.0, -far))
    assert z == pytest.approx(1.0, abs=1e-9) and w == pytest.approx(far)
    # off-axis points on the near/far planes too: z_ndc depends on depth only
    (_, _, z), _ = ndc(p, (0.3 * near, -0.2 * near, -near))
    assert z == pytest.approx(-1.0, abs=1e-9)


def test_perspective_w_is_camera_depth_and_depth_order_is_kept():
    p = perspective(45.0, 4 / 3, 0.5, 50.0)
    rng = np.random.default_rng(1)
    pts = rng.uniform([-3, -3, -40], [3, 3, -0.6], size=(50, 3))
    c = (p @ np.c_[pts, np.ones(50)].T).T
    np.testing.assert_allclose(c[:, 3], -pts[:, 2], rtol=1e-12)
    order = np.argsort(-pts[:, 2])                   # increasing depth
    assert np.all(np.diff(c[order, 2] / c[order, 3]) > 0)


@pytest.mark.parametrize("fov,aspect", [(45.0, 1.0), (60.0, 16 / 9), (90.0, 0.5)])
def test_perspective_edges_of_the_field_of_view(fov, aspect):
    p = perspective(fov, aspect, 0.1, 100.0)
    d = 7.0
    half = d * math.tan(math.radians(fov) / 2.0)
    (x, y, _), _ = ndc(p, (0.0, half, -d))
    assert (x, y) == pytest.approx((0.0, 1.0), abs=1e-12)
    (x, y, _), _ = ndc(p, (0.0, -half, -d))
    assert y == pytest.approx(-1.0, abs=1e-12)
    (x, y, _), _ = ndc(p, (half * aspect, 0.0, -d))
    assert (x, y) == pytest.approx((1.0, 0.0), abs=1e-12)
    (x, y, _), _ = ndc(p, (0.5 * half * aspect, 0.25 * half, -d))
    assert (x, y) == pytest.approx((0.5, 0.25), abs=1e-12)


def test_orthographic_height_width_and_depth_range():
    h, aspect, near, far = 3.0, 2.0, 0.5, 10.5
    o = orthographic(h, aspect, near, far)
    (x, y, z), w = ndc(o, (0.0, h / 2.0, -4.0))
    assert (x, y, w) == pytest.approx((0.0, 1.0, 1.0))
    (x, y, z), _ = ndc(o, (-h / 2.0 * aspect, -h / 2.0, -4.0))
    assert (x, y) == pytest.approx((-1.0, -1.0))
    # no perspective: x does not depend on depth
    assert ndc(o, (1.0, 0.0, -1.0))[0][0] == pytest.approx(ndc(o, (1.0, 0.0, -9.0))[0][0])
    assert ndc(o, (0.0, 0.0, -near))[0][2] == pytest.approx(-1.0)
    assert ndc(o, (0.0, 0.0, -far))[0][2] == pytest.approx(1.0)
    # depth is affine in z_ndc: the inverse used by the rasterizer (pipeline.py)
    for depth in (0.5, 3.0, 10.5):
        zc = ndc(o, (0.0, 0.0, -depth))[0][2]
        assert (far - near) / 2.0 * zc + (far + near) / 2.0 == pytest.approx(depth)


# ------------------------------------------------------------------ viewport

def test_viewport_corners_and_pixel_centres():
    w, h = 8, 6
    vp = viewport(w, h)
    np.testing.assert_allclose(apply(vp, (-1.0, 1.0, 0.25))[:3], [0.0, 0.0, 0.25])  # top-left
    np.testing.assert_allclose(apply(vp, (1.0, -1.0, 0.0))[:3], [w, h, 0.0])        # bottom-right
    np.testing.assert_allclose(apply(vp, (0.0, 0.0, 0.0))[:2], [w / 2, h / 2])
    for x, y in [(0, 0), (3, 2), (7, 5)]:
        # NDC of the centre of pixel (x, y)
        nx = (x + 0.5) / w * 2.0 - 1.0
        ny = 1.0 - (y + 0.5) / h * 2.0
        np.testing.assert_allclose(apply(vp, (nx, ny, 0.0))[:2], [x + 0.5, y + 0.5])
    # +y NDC is up, i.e. towards row 0
    assert apply(vp, (0.0, 0.5, 0.0))[1] < apply(vp, (0.0, -0.5, 0.0))[1]


# ------------------------------------------------------------------ modelling

def test_rotation_axis_angle_90_about_y():
    r = rotation_axis_angle((0.0, 2.0, 0.0), 90.0)   # axis is normalised
    np.testing.assert_allclose(apply(r, (1, 0, 0))[:3], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(apply(r, (0, 0, 1))[:3], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(apply(r, (0, 1, 0))[:3], [0, 1, 0], atol=1e-12)
    # right-hand rule about z: +x -> +y
    rz = rotation_axis_angle((0, 0, 1), 90.0)
    np.testing.assert_allclose(apply(rz, (1, 0, 0))[:3], [0, 1, 0], atol=1e-12)
    with pytest.raises(ValueError):
        rotation_axis_angle((0, 0, 0), 10.0)


def test_rotation_axis_angle_is_a_rotation_fixing_its_axis():
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    r = rotation_axis_angle(axis, 37.0)[:3, :3]
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r @ axis, axis, atol=1e-12)
    assert np.trace(r) == pytest.approx(1.0 + 2.0 * math.cos(math.radians(37.0)))


def test_rotation_euler_is_extrinsic_in_the_given_order():
    # 'xyz': x first. Rx(90) takes +y to +z, then Ry(90) takes +z to +x.
    r = rotation_euler((90.0, 90.0, 0.0), "xyz")
    np.testing.assert_allclose(apply(r, (0, 1, 0))[:3], [1, 0, 0], atol=1e-12)
    # 'yxz': y first leaves +y alone, then Rx(90) takes it to +z.
    r = rotation_euler((90.0, 90.0, 0.0), "yxz")
    np.testing.assert_allclose(apply(r, (0, 1, 0))[:3], [0, 0, 1], atol=1e-12)
    ax, ay, az = 20.0, -35.0, 50.0
    rx = rotation_axis_angle((1, 0, 0), ax)
    ry = rotation_axis_angle((0, 1, 0), ay)
    rz = rotation_axis_angle((0, 0, 1), az)
    np.testing.assert_allclose(rotation_euler((ax, ay, az)), rz @ ry @ rx, atol=1e-12)
    np.testing.assert_allclose(rotation_euler((ax, ay, az), "zyx"), rx @ ry @ rz, atol=1e-12)
    np.testing.assert_allclose(rotation_euler((ax, ay, az), "yzx"), rx @ rz @ ry, atol=1e-12)
    assert not np.allclose(rotation_euler((ax, ay, az), "xyz"),
                           rotation_euler((ax, ay, az), "zyx"))


def test_compose_trs_scales_then_rotates_then_translates():
    r = rotation_axis_angle((0, 0, 1), 90.0)
    m = compose_trs(translate=(10, 0, 0), rotate=r, scale=(2, 3, 4))
    # (1, 0, 0) -> scale (2, 0, 0) -> rotate (0, 2, 0) -> translate (10, 2, 0)
    np.testing.assert_allclose(apply(m, (1, 0, 0))[:3], [10, 2, 0], atol=1e-12)
    np.testing.assert_allclose(m, translation((10, 0, 0)) @ r @ scaling((2, 3, 4)))


def test_transform_normals_stay_perpendicular_under_non_uniform_scale():
    m = (translation((1, -2, 3)) @ rotation_axis_angle((1, 1, 0), 30.0)
         @ scaling((1.0, 4.0, 0.25)))
    rng = np.random.default_rng(7)
    t1 = rng.normal(size=(20, 3))
    t2 = rng.normal(size=(20, 3))
    n = np.cross(t1, t2)
    n_out = transform_normals(m, n)
    lin = m[:3, :3]
    t1_out = t1 @ lin.T
    t2_out = t2 @ lin.T
    np.testing.assert_allclose(np.linalg.norm(n_out, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n_out, t1_out), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n_out, t2_out), 0.0, atol=1e-9)
    # same side as the transformed tangent cross product (det > 0 here)
    assert np.all(np.einsum("ij,ij->i", n_out, np.cross(t1_out, t2_out)) > 0)
    # the naive M n would not be perpendicular: the test can tell the two apart
    naive = n @ lin.T
    naive /= np.linalg.norm(naive, axis=1, keepdims=True)
    assert np.max(np.abs(np.einsum("ij,ij->i", naive, t1_out))) > 0.1


def test_transform_points_uses_the_affine_part():
    m = translation((1, 2, 3)) @ scaling(2.0)
    np.testing.assert_allclose(transform_points(m, np.array([[1.0, 1.0, 1.0]])), [[3, 4, 5]])
