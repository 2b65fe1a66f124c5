"""Keyframe tracks: exact values of step / linear / cubic (Catmull-Rom), clamping, slerp."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cgrender.animation import quaternion as Q
from cgrender.animation.keyframes import RotationTrack, Track, slerp


def _zq(deg):
    """Quaternion of a rotation by ``deg`` degrees about z."""
    a = math.radians(deg) / 2
    return np.array([math.cos(a), 0.0, 0.0, math.sin(a)])


def _zangle(q):
    return math.degrees(2 * math.atan2(q[3], q[0]))


# ---------------------------------------------------------------- scalars and vectors

def test_step_holds_the_last_key_at_or_before_t():
    tr = Track([0.0, 1.0, 3.0], [10.0, 20.0, 40.0], "step", scalar=True)
    assert [tr(t) for t in (0.0, 0.5, 0.999, 1.0, 2.9, 3.0)] == [10, 10, 10, 20, 20, 40]


def test_linear_exact_values():
    tr = Track([0.0, 2.0, 3.0], [0.0, 4.0, -2.0], "linear", scalar=True)
    assert tr(0.5) == 1.0
    assert tr(2.0) == 4.0
    assert tr(2.25) == 2.5


def test_vectors_interpolate_per_component():
    tr = Track([0.0, 1.0], [[0.0, 10.0, -4.0], [2.0, 20.0, 4.0]], "linear")
    np.testing.assert_array_equal(tr(0.25), [0.5, 12.5, -2.0])


@pytest.mark.parametrize("interp", ["step", "linear", "cubic"])
def test_out_of_range_times_clamp_to_the_end_keys(interp):
    tr = Track([1.0, 2.0, 4.0], [[1.0, 2.0], [5.0, 0.0], [3.0, 3.0]], interp)
    np.testing.assert_array_equal(tr(-10.0), [1.0, 2.0])
    np.testing.assert_array_equal(tr(1.0), [1.0, 2.0])
    np.testing.assert_array_equal(tr(4.0), [3.0, 3.0])
    np.testing.assert_array_equal(tr(99.0), [3.0, 3.0])


def test_single_key_is_constant():
    tr = Track([2.0], [7.0], "cubic", scalar=True)
    assert tr(0.0) == tr(2.0) == tr(5.0) == 7.0


def test_cubic_hand_computed_uniform_catmull_rom():
    # keys 0, 1, 0, 1 at t = 0, 1, 2, 3: tangents m0 = 1 (end chord), m1 = (0-0)/2 = 0,
    # m2 = (1-1)/2 = 0, m3 = 1.  At t = 0.5 (segment 0, u = 1/2, h = 1):
    # h00 = 0.5, h10 = 0.125, h01 = 0.5, h11 = -0.125 -> 0 + 0.125*1 + 0.5*1 + 0 = 0.625
    tr = Track([0, 1, 2, 3], [0.0, 1.0, 0.0, 1.0], "cubic", scalar=True)
    assert tr(0.5) == pytest.approx(0.625, abs=1e-15)
    # middle segment, both tangents 0: Hermite ease 1 -> 0, at u = 1/4: h00 = 27/32
    assert tr(1.25) == pytest.approx(27 / 32, abs=1e-15)
    assert tr(1.5) == pytest.approx(0.5, abs=1e-15)


def test_cubic_nonuniform_tangent_formula():
    t = np.array([0.0, 1.0, 3.0])
    v = np.array([0.0, 2.0, 3.0])
    tr = Track(t, v, "cubic", scalar=True)
    s0, s1 = 2.0, 0.5
    m1 = (2.0 * s0 + 1.0 * s1) / 3.0             # ((t2-t1) s0 + (t1-t0) s1) / (t2-t0)
    m0, m2 = s0, s1
    # segment 1 at u = 0.5, h = 2
    u, h = 0.5, 2.0
    expect = ((2 * u**3 - 3 * u**2 + 1) * 2.0 + (u**3 - 2 * u**2 + u) * h * m1
              + (-2 * u**3 + 3 * u**2) * 3.0 + (u**3 - u**2) * h * m2)
    assert tr(2.0) == pytest.approx(expect, abs=1e-14)
    # segment 0 at u = 0.5, h = 1
    u, h = 0.5, 1.0
    expect0 = ((u**3 - 2 * u**2 + u) * h * m0 + (-2 * u**3 + 3 * u**2) * 2.0
               + (u**3 - u**2) * h * m1)
    assert tr(0.5) == pytest.approx(expect0, abs=1e-14)


def test_cubic_passes_through_keys_and_is_c1():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.2, 1.5, 7))
    v = rng.normal(size=(7, 2))
    tr = Track(t, v, "cubic")
    for ti, vi in zip(t, v):
        np.testing.assert_allclose(tr(ti), vi, atol=1e-12)
    eps = 1e-6
    for ti in t[1:-1]:
        left = (tr(ti) - tr(ti - eps)) / eps
        right = (tr(ti + eps) - tr(ti)) / eps
        np.testing.assert_allclose(left, right, atol=1e-4)


def test_two_key_cubic_is_linear():
    tr = Track([1.0, 3.0], [[2.0, 0.0], [6.0, -4.0]], "cubic")
    lin = Track([1.0, 3.0], [[2.0, 0.0], [6.0, -4.0]], "linear")
    for t in np.linspace(1, 3, 9):
        np.testing.assert_allclose(tr(t), lin(t), atol=1e-14)


def test_cubic_reproduces_a_quadratic_on_uniform_keys_interior():
    # uniform Catmull-Rom reproduces quadratics exactly away from the ends
    t = np.arange(6.0)
    tr = Track(t, t**2, "cubic", scalar=True)
    for x in np.linspace(1.0, 4.0, 13):
        assert tr(x) == pytest.approx(x * x, abs=1e-12)


def test_bad_tracks_raise():
    with pytest.raises(ValueError, match="strictly increasing"):
        Track([0.0, 0.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        Track([1.0, 0.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="interpolation"):
        Track([0.0, 1.0], [1.0, 2.0], "bezier")
    with pytest.raises(ValueError, match="values"):
        Track([0.0, 1.0], [1.0, 2.0, 3.0])


# ---------------------------------------------------------------- rotations

def test_slerp_endpoints_and_midpoint():
    q0, q1 = _zq(0), _zq(90)
    np.testing.assert_allclose(slerp(q0, q1, 0.0), q0, atol=1e-15)
    np.testing.assert_allclose(slerp(q0, q1, 1.0), q1, atol=1e-15)
    assert _zangle(slerp(q0, q1, 0.5)) == pytest.approx(45.0, abs=1e-12)
    assert _zangle(slerp(q0, q1, -1.0)) == pytest.approx(-90.0, abs=1e-12)   # extrapolates


def test_rotation_linear_is_constant_angular_velocity():
    tr = RotationTrack([0.0, 2.0], [_zq(10), _zq(130)], "linear")
    for t in np.linspace(0, 2, 9):
        assert _zangle(tr(t)) == pytest.approx(10 + 60 * t, abs=1e-10)


def test_rotation_step_and_clamp():
    tr = RotationTrack([0.0, 1.0], [_zq(10), _zq(50)], "step")
    assert _zangle(tr(0.99)) == pytest.approx(10)
    assert _zangle(tr(1.0)) == pytest.approx(50)
    assert _zangle(tr(-5.0)) == pytest.approx(10)
    assert _zangle(tr(5.0)) == pytest.approx(50)


def test_rotation_takes_the_shorter_arc_across_the_sign_flip():
    # q(170 deg) and q(-170 deg) as given have a negative dot product; the track aligns
    # them, so the midpoint is 180 deg (through the short way), not 0.
    tr = RotationTrack([0.0, 1.0], [_zq(170), _zq(-170)], "linear")
    m = Q.to_matrix(tr(0.5))
    np.testing.assert_allclose(m, np.diag([-1.0, -1.0, 1.0]), atol=1e-12)


def test_rotation_interpolation_is_not_per_euler_component():
    # x by 90 then z by 90 versus the identity: slerp's midpoint is the 60-degree rotation
    # about the common axis, not Euler (45, 0, 45)
    a = Q.from_axis_angle([1, 0, 0], math.pi / 2)
    b = Q.from_axis_angle([0, 0, 1], math.pi / 2)
    q1 = Q.multiply(b, a)
    tr = RotationTrack([0.0, 1.0], [Q.identity(), q1], "linear")
    axis, angle = Q.to_axis_angle(q1)
    mid = tr(0.5)
    np.testing.assert_allclose(mid, Q.from_axis_angle(axis, angle / 2), atol=1e-12)
    euler_mid = Q.from_euler(np.radians([45, 0, 45]), "xyz", intrinsic=False)
    assert Q.angle_between(mid, euler_mid) > 1e-3


def test_rotation_cubic_about_a_fixed_axis_equals_the_scalar_cubic_of_the_angle():
    t = [0.0, 1.0, 3.0, 3.5, 6.0]
    ang = [0.0, 40.0, -30.0, 10.0, 70.0]
    rt = RotationTrack(t, [_zq(a) for a in ang], "cubic")
    st = Track(t, ang, "cubic", scalar=True)
    for x in np.linspace(-1, 7, 41):
        assert _zangle(rt(x)) == pytest.approx(st(x), abs=1e-9)


def test_rotation_cubic_interpolates_keys_and_stays_unit():
    rng = np.random.default_rng(7)
    q = Q.normalize(rng.normal(size=(5, 4)))
    t = [0.0, 0.5, 1.5, 2.0, 3.0]
    tr = RotationTrack(t, q, "cubic")
    for ti, qi in zip(t, q):
        assert Q.angle_between(tr(ti), qi) < 1e-7
    for x in np.linspace(0, 3, 31):
        assert np.linalg.norm(tr(x)) == pytest.approx(1.0, abs=1e-12)


def test_rotation_track_from_matrices_round_trip():
    m = np.stack([np.eye(4), np.eye(4)])
    m[1, :3, :3] = Q.to_matrix(_zq(60))
    tr = RotationTrack.from_matrices([0.0, 1.0], m, "linear")
    np.testing.assert_allclose(tr.matrix(0.5)[:3, :3], Q.to_matrix(_zq(30)), atol=1e-12)
    assert tr.time_range == (0.0, 1.0)
