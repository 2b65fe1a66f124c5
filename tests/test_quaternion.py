"""Quaternion identities, conversions and slerp (cgrender.animation.quaternion)."""
import math

import numpy as np
import pytest

from cgrender.animation import quaternion as Q

TB_ORDERS = ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx"]


def _rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


_R = {"x": _rx, "y": _ry, "z": _rz}


@pytest.fixture
def quats():
    rng = np.random.default_rng(7)
    return Q.normalize(rng.normal(size=(500, 4)))


def test_axis_angle_closed_form():
    q = Q.from_axis_angle([0.0, 0.0, 2.0], math.pi / 2)
    np.testing.assert_allclose(q, [math.sqrt(0.5), 0, 0, math.sqrt(0.5)], atol=1e-15)
    # counter-clockwise about +z: x -> y
    np.testing.assert_allclose(Q.rotate(q, [1.0, 0.0, 0.0]), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(Q.to_matrix(q), _rz(math.pi / 2), atol=1e-15)
    axis, angle = Q.to_axis_angle(q)
    np.testing.assert_allclose(axis, [0, 0, 1], atol=1e-15)
    assert angle == pytest.approx(math.pi / 2, abs=1e-15)
    # the negated quaternion is the same rotation; to_axis_angle gives the short angle
    axis, angle = Q.to_axis_angle(-Q.from_axis_angle([1.0, 0.0, 0.0], 0.3))
    np.testing.assert_allclose(axis, [1, 0, 0], atol=1e-15)
    assert angle == pytest.approx(0.3, abs=1e-15)


def test_product_is_matrix_product_and_conjugate_inverts(quats):
    a, b = quats[:250], quats[250:]
    np.testing.assert_allclose(Q.to_matrix(Q.multiply(a, b)), Q.to_matrix(a) @ Q.to_matrix(b), atol=1e-14)
    ident = Q.multiply(a, Q.conjugate(a))
    np.testing.assert_allclose(ident, np.broadcast_to(Q.identity(), ident.shape), atol=1e-15)
    # i j = k (Hamilton convention)
    i, j = np.array([0.0, 1, 0, 0]), np.array([0.0, 0, 1, 0])
    np.testing.assert_allclose(Q.multiply(i, j), [0, 0, 0, 1])


def test_rotate_matches_matrix_and_preserves_length(quats):
    v = np.random.default_rng(1).normal(size=(500, 3))
    r = Q.rotate(quats, v)
    np.testing.assert_allclose(r, np.einsum("nij,nj->ni", Q.to_matrix(quats), v), atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), np.linalg.norm(v, axis=1), rtol=1e-13)


def test_matrix_round_trip(quats):
    np.testing.assert_allclose(Q.from_matrix(Q.to_matrix(quats)), Q.canonical(quats), atol=1e-14)
    # the 180-degree turns where the trace pivot fails
    for axis in np.eye(3):
        q = Q.from_axis_angle(axis, math.pi)
        assert Q.angle_between(Q.from_matrix(Q.to_matrix(q)), q) < 1e-14


def test_rotation_vector_round_trip(quats):
    r = Q.to_rotation_vector(quats)
    assert np.all(np.linalg.norm(r, axis=1) <= math.pi + 1e-12)
    assert np.max(Q.angle_between(Q.from_rotation_vector(r), quats)) < 1e-12
    tiny = Q.from_rotation_vector([1e-12, 0.0, 0.0])
    np.testing.assert_allclose(tiny, [1, 5e-13, 0, 0], atol=1e-20)


@pytest.mark.parametrize("order", TB_ORDERS + ["zxz", "xyx"])
def test_euler_intrinsic_is_listed_product(order):
    ang = np.array([0.4, -0.9, 1.3])
    m = _R[order[0]](ang[0]) @ _R[order[1]](ang[1]) @ _R[order[2]](ang[2])
    np.testing.assert_allclose(Q.to_matrix(Q.from_euler(ang, order)), m, atol=1e-15)
    # extrinsic: the same axes fixed in the world, so the product is reversed
    me = _R[order[2]](ang[2]) @ _R[order[1]](ang[1]) @ _R[order[0]](ang[0])
    np.testing.assert_allclose(Q.to_matrix(Q.from_euler(ang, order, intrinsic=False)), me, atol=1e-15)
    np.testing.assert_allclose(Q.from_euler(np.degrees(ang), order, degrees=True), Q.from_euler(ang, order))


@pytest.mark.parametrize("order", TB_ORDERS)
@pytest.mark.parametrize("intrinsic", [True, False])
def test_to_euler_round_trip(order, intrinsic, quats):
    e = Q.to_euler(quats, order, intrinsic=intrinsic)
    assert np.all(np.abs(e[:, 1]) <= math.pi / 2 + 1e-12)
    assert np.max(Q.angle_between(Q.from_euler(e, order, intrinsic=intrinsic), quats)) < 1e-13
    # gimbal lock: middle angle +-90 degrees
    for mid_angle in (math.pi / 2, -math.pi / 2):
        g = Q.from_euler([0.3, mid_angle, -0.5], order, intrinsic=intrinsic)
        back = Q.from_euler(Q.to_euler(g, order, intrinsic=intrinsic), order, intrinsic=intrinsic)
        assert Q.angle_between(back, g) < 1e-7


def test_to_euler_recovers_angles_inside_the_domain():
    ang = np.array([[0.4, -0.9, 1.3], [-2.5, 1.2, 3.0]])
    for order in TB_ORDERS:
        np.testing.assert_allclose(Q.to_euler(Q.from_euler(ang, order), order), ang, atol=1e-12)
        np.testing.assert_allclose(Q.to_euler(Q.from_euler(ang, order, intrinsic=False), order,
                                              intrinsic=False), ang, atol=1e-12)


def test_euler_order_errors():
    with pytest.raises(ValueError):
        Q.from_euler([1, 2, 3], "xyw")
    with pytest.raises(ValueError):
        Q.from_euler([1, 2], "xyz")
    with pytest.raises(ValueError):
        Q.to_euler(Q.identity(), "zxz")


def test_slerp_endpoints_shortest_path_and_constant_speed():
    q0 = Q.from_axis_angle([0.0, 1.0, 0.0], 0.2)
    q1 = Q.from_axis_angle([1.0, 1.0, 0.0], 2.3)
    np.testing.assert_allclose(Q.slerp(q0, q1, 0.0), q0, atol=1e-15)
    np.testing.assert_allclose(Q.slerp(q0, q1, 1.0), q1, atol=1e-15)
    t = np.linspace(0.0, 1.0, 11)
    path = Q.slerp(q0, q1, t)
    np.testing.assert_allclose(np.linalg.norm(path, axis=1), 1.0, atol=1e-15)
    steps = Q.angle_between(path[:-1], path[1:])
    total = Q.angle_between(q0, q1)
    np.testing.assert_allclose(steps, total / 10, rtol=1e-12)
    # -q1 is the same rotation: slerp takes the same (short) way
    assert np.max(Q.angle_between(Q.slerp(q0, -q1, t), path)) < 1e-7
    # halfway between 0 and 3 rad about z is 1.5 rad about z
    h = Q.slerp(Q.identity(), Q.from_axis_angle([0, 0, 1.0], 3.0), 0.5)
    assert Q.angle_between(h, Q.from_axis_angle([0, 0, 1.0], 1.5)) < 1e-14


def test_slerp_nearly_parallel_is_finite_and_between():
    q0 = Q.from_axis_angle([0.3, 0.2, 0.9], 1.0)
    q1 = Q.multiply(Q.from_axis_angle([1.0, 0.0, 0.0], 1e-10), q0)
    for t in (0.0, 0.25, 0.5, 1.0):
        q = Q.slerp(q0, q1, t)
        assert np.all(np.isfinite(q))
        assert Q.angle_between(q, q0) == pytest.approx(t * 1e-10, abs=1e-15)
    q = Q.slerp(q0, q0, 0.5)
    np.testing.assert_allclose(q, q0, atol=1e-15)


def test_from_two_vectors():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(100, 3)), rng.normal(size=(100, 3))
    q = Q.from_two_vectors(a, b)
    ua, ub = a / np.linalg.norm(a, axis=1, keepdims=True), b / np.linalg.norm(b, axis=1, keepdims=True)
    np.testing.assert_allclose(Q.rotate(q, ua), ub, atol=1e-14)
    # the shortest rotation: its angle is the angle between the vectors
    np.testing.assert_allclose(Q.to_axis_angle(q)[1], np.arccos(np.sum(ua * ub, axis=1)), atol=1e-7)
    opp = Q.from_two_vectors([0.0, 1.0, 0.0], [0.0, -2.0, 0.0])
    np.testing.assert_allclose(Q.rotate(opp, [0.0, 1.0, 0.0]), [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(Q.from_two_vectors([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]), Q.identity())


def test_normalize_rejects_zero():
    with pytest.raises(ValueError):
        Q.normalize([0.0, 0.0, 0.0, 0.0])
