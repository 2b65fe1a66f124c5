"""Tests for cgrender.geometry.bezier: evaluation, derivatives, splitting, chains, tubes."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cgrender.geometry import bezier as bz

DEGREES = [0, 1, 2, 3, 5, 8]


def _random(rng, n, d):
    return rng.normal(size=(n + 1, d)) * 3.0


def _brute(p, t):
    """sum_i C(n, i) t^i (1 - t)^(n - i) P_i, one term at a time."""
    n = p.shape[0] - 1
    return np.array([sum(math.comb(n, i) * s ** i * (1 - s) ** (n - i) * p[i] for i in range(n + 1))
                     for s in np.atleast_1d(t)])


@pytest.mark.parametrize("n", DEGREES)
@pytest.mark.parametrize("d", [2, 3])
def test_de_casteljau_equals_bernstein(n, d):
    rng = np.random.default_rng(100 * n + d)
    p = _random(rng, n, d)
    t = np.concatenate([np.linspace(0, 1, 11), rng.uniform(-0.5, 1.5, 7)])
    a = bz.evaluate(p, t)
    b = bz.bernstein(p, t)
    assert a.shape == (t.size, d)
    np.testing.assert_allclose(a, b, atol=1e-10 * max(1, 2 ** n))
    np.testing.assert_allclose(a, _brute(p, t), atol=1e-10 * max(1, 2 ** n))


def test_scalar_t_gives_one_row_and_bad_shapes_raise():
    p = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 0.0]])
    assert bz.evaluate(p, 0.5).shape == (1, 2)
    np.testing.assert_allclose(bz.evaluate(p, 0.5)[0], [1.25, 1.0])   # (P0 + 2 P1 + P2) / 4
    with pytest.raises(ValueError):
        bz.evaluate(np.zeros(3), 0.5)
    with pytest.raises(ValueError):
        bz.evaluate(p, np.zeros((2, 2)))


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_end_points_and_end_tangents(n):
    rng = np.random.default_rng(n)
    p = _random(rng, n, 3)
    np.testing.assert_allclose(bz.evaluate(p, [0.0, 1.0]), p[[0, -1]], atol=1e-12)
    d = bz.derivative(p, [0.0, 1.0])
    np.testing.assert_allclose(d[0], n * (p[1] - p[0]), atol=1e-11)
    np.testing.assert_allclose(d[1], n * (p[-1] - p[-2]), atol=1e-11)


@pytest.mark.parametrize("n", [1, 3, 7])
def test_derivative_matches_finite_differences(n):
    rng = np.random.default_rng(7 + n)
    p = _random(rng, n, 3)
    t = np.linspace(0.05, 0.95, 9)
    h = 1e-5
    fd = (bz.evaluate(p, t + h) - bz.evaluate(p, t - h)) / (2 * h)
    np.testing.assert_allclose(bz.derivative(p, t), fd, atol=1e-6 * 2 ** n)
    fd2 = (bz.evaluate(p, t + 1e-3) - 2 * bz.evaluate(p, t) + bz.evaluate(p, t - 1e-3)) / 1e-6
    np.testing.assert_allclose(bz.derivative(p, t, order=2), fd2, atol=1e-3 * 4 ** n)
    assert np.all(bz.derivative(p, t, order=n + 1) == 0.0)


def test_degree_zero_is_a_point_with_zero_derivative():
    p = np.array([[2.0, -1.0, 4.0]])
    np.testing.assert_array_equal(bz.evaluate(p, [0, 0.3, 1]), np.repeat(p, 3, axis=0))
    np.testing.assert_array_equal(bz.derivative(p, [0.2, 0.9]), np.zeros((2, 3)))


@pytest.mark.parametrize("n", [1, 2, 4, 10])
def test_bernstein_weights_are_a_partition_of_unity(n):
    t = np.linspace(0, 1, 101)
    w = bz.bernstein_basis(n, t)
    assert w.shape == (101, n + 1)
    assert (w >= 0).all()
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-13)


def _hull(points):
    """Counter-clockwise convex hull (Andrew's monotone chain) of 2D points."""
    pts = sorted(map(tuple, points))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


@pytest.mark.parametrize("seed", range(5))
def test_curve_stays_in_the_convex_hull(seed):
    rng = np.random.default_rng(seed)
    p = _random(rng, 3 + seed, 2)
    hull = _hull(p)
    c = bz.evaluate(p, np.linspace(0, 1, 400))
    edges = np.roll(hull, -1, axis=0) - hull
    rel = c[:, None, :] - hull[None, :, :]
    side = edges[None, :, 0] * rel[:, :, 1] - edges[None, :, 1] * rel[:, :, 0]
    assert (side >= -1e-9).all()          # left of (or on) every CCW hull edge
    # and the hull test itself rejects points outside it
    outside = hull.mean(axis=0) + 2.0 * (hull[0] - hull.mean(axis=0))
    r = outside - hull
    assert (edges[:, 0] * r[:, 1] - edges[:, 1] * r[:, 0] < 0).any()


def test_affine_invariance():
    rng = np.random.default_rng(3)
    p = _random(rng, 4, 3)
    a = rng.normal(size=(3, 3))
    b = rng.normal(size=3)
    t = np.linspace(0, 1, 13)
    np.testing.assert_allclose(bz.evaluate(p @ a.T + b, t), bz.evaluate(p, t) @ a.T + b, atol=1e-10)
    # derivatives transform by the linear part only
    np.testing.assert_allclose(bz.derivative(p @ a.T + b, t), bz.derivative(p, t) @ a.T, atol=1e-9)


@pytest.mark.parametrize("t0", [0.0, 0.25, 0.5, 0.9, 1.0])
def test_split_reproduces_the_curve(t0):
    rng = np.random.default_rng(11)
    p = _random(rng, 5, 3)
    left, right = bz.split(p, t0)
    assert left.shape == right.shape == p.shape
    s = np.linspace(0, 1, 17)
    np.testing.assert_allclose(bz.evaluate(left, s), bz.evaluate(p, t0 * s), atol=1e-10)
    np.testing.assert_allclose(bz.evaluate(right, s), bz.evaluate(p, t0 + (1 - t0) * s), atol=1e-10)
    np.testing.assert_allclose(left[-1], right[0], atol=1e-12)
    # the halves join C1 in the parameter of the whole curve: left'(1) / t0 = right'(0) / (1 - t0)
    if 0 < t0 < 1:
        np.testing.assert_allclose(bz.derivative(left, 1.0)[0] / t0,
                                   bz.derivative(right, 0.0)[0] / (1 - t0), atol=1e-9)


def test_split_of_a_cubic_by_hand():
    p = np.array([[0.0, 0.0], [0.0, 2.0], [2.0, 2.0], [2.0, 0.0]])
    left, right = bz.split(p, 0.5)
    np.testing.assert_allclose(left, [[0, 0], [0, 1], [0.5, 1.5], [1, 1.5]])
    np.testing.assert_allclose(right, [[1, 1.5], [1.5, 1.5], [2, 1], [2, 0]])


# ---------------------------------------------------------------- continuity

A = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 1.0], [3.0, 0.0]])


def test_c1_when_the_joint_is_the_midpoint():
    b = np.array([[3.0, 0.0], [4.0, -1.0], [5.0, 0.0], [6.0, 1.0]])   # a3 = (a2 + b1) / 2
    cls, gap, angle = bz.joint_continuity(A, b)
    assert cls == "C1" and gap == 0.0 and angle == pytest.approx(0.0, abs=1e-12)


def test_g1_when_tangents_are_parallel_but_lengths_differ():
    b = np.array([[3.0, 0.0], [3.5, -0.5], [5.0, 0.0], [6.0, 1.0]])
    assert bz.joint_continuity(A, b)[0] == "G1"


def test_c0_for_a_kink_and_for_opposite_tangents():
    b = np.array([[3.0, 0.0], [4.0, 1.0], [5.0, 0.0]])
    cls, _, angle = bz.joint_continuity(A, b)
    assert cls == "C0" and angle == pytest.approx(math.pi / 2)
    back = np.array([[3.0, 0.0], [2.0, 1.0], [1.0, 1.0]])             # a cusp: turns back
    cls, _, angle = bz.joint_continuity(A, back)
    assert cls == "C0" and angle == pytest.approx(math.pi)


def test_none_when_the_chain_is_broken():
    b = np.array([[3.1, 0.0], [4.0, -1.0]])
    cls, gap, _ = bz.joint_continuity(A, b)
    assert cls == "none" and gap == pytest.approx(0.1)


def test_unequal_degrees_compare_derivatives():
    line = np.array([[0.0, 0.0], [3.0, 0.0]])                 # derivative (3, 0)
    cubic_c1 = np.array([[3.0, 0.0], [4.0, 0.0], [5.0, 1.0], [6.0, 1.0]])    # 3 (b1 - b0) = (3, 0)
    cubic_g1 = np.array([[3.0, 0.0], [3.5, 0.0], [5.0, 1.0], [6.0, 1.0]])
    assert bz.joint_continuity(line, cubic_c1)[0] == "C1"
    assert bz.joint_continuity(line, cubic_g1)[0] == "G1"
    # the midpoint rule alone would call this C1: it is not (degrees 1 and 3)
    mid = np.array([[3.0, 0.0], [6.0, 0.0], [7.0, 1.0], [8.0, 1.0]])
    assert bz.joint_continuity(line, mid)[0] == "G1"


def test_repeated_control_point_at_the_joint_uses_the_limit_tangent():
    a = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 0.0]])   # a'(1) = 0, direction +x
    b = np.array([[2.0, 0.0], [3.0, 0.0], [4.0, 1.0], [5.0, 1.0]])
    cls, _, angle = bz.joint_continuity(a, b)
    assert cls == "G1" and angle == pytest.approx(0.0, abs=1e-12)


def test_tolerance_is_relative_to_the_size():
    scale = 1e4
    b = np.array([[3.0, 0.0], [4.0, -1.0], [5.0, 0.0], [6.0, 1.0]])
    off = np.array([0.0, 1e-8])
    assert bz.joint_continuity(A * scale, b * scale + off)[0] == "C1"
    assert bz.joint_continuity(A * scale, b * scale + 1e-1)[0] == "none"
    assert bz.joint_continuity(A, b + np.array([[0, 0], [0, 1e-3], [0, 0], [0, 0]]), tol=1e-6)[0] == "C0"
    assert bz.joint_continuity(A, b + np.array([[0, 0], [0, 1e-3], [0, 0], [0, 0]]), tol=1e-2)[0] == "C1"


def test_chain_continuity_lists_every_joint():
    b = np.array([[3.0, 0.0], [4.0, -1.0], [5.0, 0.0], [6.0, 1.0]])
    c = np.array([[6.0, 1.0], [6.0, 2.0]])
    d = np.array([[7.0, 2.0], [8.0, 2.0]])
    joints = bz.chain_continuity([A, b, c, d])
    assert [j.continuity for j in joints] == ["C1", "C0", "none"]
    assert [j.index for j in joints] == [0, 1, 2]
    np.testing.assert_array_equal(joints[1].position, [6.0, 1.0])


# ---------------------------------------------------------------- tubes

def _edge_counts(v, f, tol=1e-9):
    key = np.round(v / tol).astype(np.int64)
    _, ids = np.unique(key, axis=0, return_inverse=True)
    ids = ids.reshape(-1)
    e = np.sort(np.concatenate([ids[f[:, [0, 1]]], ids[f[:, [1, 2]]], ids[f[:, [2, 0]]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)[1]


def test_tube_radius_winding_and_closure():
    p = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.5], [2.0, -1.0, 1.0], [3.0, 0.0, 0.0]])
    r = 0.1
    v, f, n, uv = bz.tube(p, r, segments=12, samples=20)
    assert f.dtype == np.int32 and np.isfinite(v).all()
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    # ring i: every vertex at distance r from C(i / samples), its normal the radial direction
    centres = bz.evaluate(p, np.linspace(0, 1, 21))
    ring = v[:21 * 13].reshape(21, 13, 3)
    np.testing.assert_allclose(np.linalg.norm(ring - centres[:, None], axis=2), r, atol=1e-12)
    np.testing.assert_allclose(ring - centres[:, None], r * n[:21 * 13].reshape(21, 13, 3), atol=1e-12)
    # rings are perpendicular to the tangent
    tan = bz.derivative(p, np.linspace(0, 1, 21))
    assert np.abs(np.einsum("ijk,ik->ij", ring - centres[:, None], tan)).max() < 1e-10
    # CCW seen from outside: geometric face normal agrees with the vertex normals
    c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert (np.einsum("ij,ij->i", c, n[f].sum(axis=1)) > 0).all()
    # with caps the surface is closed: every (position-welded) edge has two faces
    assert (_edge_counts(v, f) == 2).all()
    v2, f2, _, _ = bz.tube(p, r, segments=12, samples=20, caps=False)
    counts = _edge_counts(v2, f2)
    assert (counts == 1).sum() == 2 * 12 and set(counts.tolist()) == {1, 2}
    assert uv.min() >= 0.0 and uv.max() <= 1.0


def test_rotation_minimizing_frames_do_not_twist():
    # a planar curve: the normal that starts perpendicular to the plane stays so
    p = np.array([[0.0, 0.0, 0.0], [1.0, 3.0, 0.0], [3.0, -2.0, 0.0], [4.0, 1.0, 0.0]])
    t = np.linspace(0, 1, 50)
    pts = bz.evaluate(p, t)
    tan = bz.derivative(p, t)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    frames = bz.rotation_minimizing_frames(pts, tan, first_normal=(0.0, 0.0, 1.0))
    np.testing.assert_allclose(frames, np.tile([0.0, 0.0, 1.0], (50, 1)), atol=1e-12)
    # a helix of pitch angle a: an RMF turns about the tangent by -2 pi sin(a) per turn
    # relative to the Frenet frame; check the rotation-minimising property directly:
    # N' has no component along B (dN/ds . B = 0 up to discretisation)
    s = np.linspace(0, 4 * np.pi, 2000)
    pts = np.stack([np.cos(s), np.sin(s), 0.3 * s], -1)
    tan = np.stack([-np.sin(s), np.cos(s), np.full_like(s, 0.3)], -1)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    nrm = bz.rotation_minimizing_frames(pts, tan)
    binormal = np.cross(tan, nrm)
    dn = np.diff(nrm, axis=0)
    twist = np.einsum("ij,ij->i", dn, binormal[:-1])
    assert np.abs(twist).max() < 1e-5
    assert np.abs(np.einsum("ij,ij->i", nrm, tan)).max() < 1e-12


def test_mitre_joint_keeps_the_tube_thickness():
    legs = [np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])]
    r = 0.1
    v, f, n, uv = bz.tube(legs, r, segments=16, samples=2, caps=False)
    joint_ring = v[2 * 17:3 * 17]
    # the mitre ring lies on both cylinders: distance r from the x axis and from x = 1, z = 0 axis
    np.testing.assert_allclose(np.hypot(joint_ring[:, 1], joint_ring[:, 2]), r, atol=1e-12)
    np.testing.assert_allclose(np.hypot(joint_ring[:, 0] - 1.0, joint_ring[:, 2]), r, atol=1e-12)


def test_a_broken_chain_gives_separate_tubes():
    legs = [np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[2.0, 0.0], [3.0, 0.0]])]
    v, f, n, uv = bz.tube(legs, 0.1, segments=8, samples=4)
    # two closed capped tubes
    assert (_edge_counts(v, f) == 2).all()
    assert v[:, 2].min() == pytest.approx(-0.1) and v[:, 2].max() == pytest.approx(0.1)
    one = bz.tube(legs[0], 0.1, segments=8, samples=4)
    assert v.shape[0] == 2 * one[0].shape[0] and f.shape[0] == 2 * one[1].shape[0]


def test_curve_mesh_groups():
    b = np.array([[3.0, 0.0], [4.0, -1.0], [5.0, 0.0], [6.0, 1.0]])
    c = np.array([[6.0, 1.0], [6.0, 2.0]])
    v, f, n, uv, g = bz.curve_mesh([A, b, c], 0.05, sides=8, samples=8, control_radius=0.02,
                                   joint_radius=0.1, sphere_segments=8)
    assert g.shape == (f.shape[0],)
    tube_only = bz.tube([A, b, c], 0.05, 8, 8)
    assert (g == bz.GROUP_CURVE).sum() == tube_only[1].shape[0]
    ball = (g == bz.GROUP_JOINT["C1"]).sum()
    assert ball > 0 and (g == bz.GROUP_JOINT["C0"]).sum() == ball
    assert (g == bz.GROUP_JOINT["G1"]).sum() == 0 and (g == bz.GROUP_JOINT["none"]).sum() == 0
    # the C1 marker is centred on the joint
    assert (g == bz.GROUP_CONTROL).sum() > 0
    marker = np.unique(f[g == bz.GROUP_JOINT["C1"]])
    box_mid = (v[marker].min(axis=0) + v[marker].max(axis=0)) / 2
    np.testing.assert_allclose(box_mid, [3.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(v[marker] - [3.0, 0.0, 0.0], axis=1), 0.1, atol=1e-12)


def test_closed_chain_gives_a_closed_untwisted_tube():
    k = 0.5523
    segs = [np.array([[1, 0, 0], [1, k, 0.3], [k, 1, 0.3], [0, 1, 0]]),
            np.array([[0, 1, 0], [-k, 1, -0.3], [-1, k, -0.3], [-1, 0, 0]]),
            np.array([[-1, 0, 0], [-1, -k, 0.3], [-k, -1, 0.3], [0, -1, 0]]),
            np.array([[0, -1, 0], [k, -1, -0.3], [1, -k, -0.3], [1, 0, 0]])]
    v, f, n, uv = bz.tube(segs, 0.1, segments=12, samples=16)
    assert v.shape[0] == (4 * 16 + 1) * 13          # no cap vertices
    np.testing.assert_allclose(v[:13], v[-13:], atol=1e-12)      # the last ring is the first
    counts = _edge_counts(v, f)
    assert (counts == 2).all()                      # a closed surface (a knotted torus)
    # and still CCW from outside everywhere
    c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert (np.einsum("ij,ij->i", c, n[f].sum(axis=1)) > 0).all()


def test_a_point_curve_has_no_tube_and_a_cusp_stays_finite():
    v, f, n, uv = bz.tube(np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]]), 0.1)
    assert v.shape == (0, 3) and f.shape == (0, 3)
    v, f, n, uv = bz.tube(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]), 0.1, 8, 8)
    assert np.isfinite(v).all() and np.isfinite(n).all()
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
