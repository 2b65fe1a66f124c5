"""Skeletons (cgrender.animation.skeleton): FK, limits, chains, stick figures."""
import math
from pathlib import Path

import numpy as np
import pytest

from cgrender.animation import mocap
from cgrender.animation import quaternion as Q
from cgrender.animation.skeleton import Skeleton, bones, stick_figure

ASSETS = Path(__file__).resolve().parent.parent / "assets"


def _arm():
    # shoulder at (0, 1, 0); upper arm 2 along +x; forearm 1.5 along +x; a branch "aux"
    return Skeleton(["root", "shoulder", "elbow", "wrist", "aux"], [-1, 0, 1, 2, 0],
                    [[0, 1, 0], [0, 0, 0], [2, 0, 0], [1.5, 0, 0], [0, 0, 1]])


def test_rest_pose_is_sum_of_offsets():
    sk = _arm()
    p = sk.joint_positions(sk.rest_pose())
    np.testing.assert_allclose(p, [[0, 1, 0], [0, 1, 0], [2, 1, 0], [3.5, 1, 0], [0, 1, 1]])
    p = sk.joint_positions(sk.rest_pose(), root_translation=[1, 0, 0])
    np.testing.assert_allclose(p[3], [4.5, 1, 0])


def test_fk_two_link_closed_form():
    sk = _arm()
    a, b = 0.7, -1.1
    pose = sk.rest_pose()
    pose[1] = Q.from_axis_angle([0, 0, 1.0], a)
    pose[2] = Q.from_axis_angle([0, 0, 1.0], b)
    w = sk.fk(pose)
    elbow = np.array([2 * math.cos(a), 1 + 2 * math.sin(a), 0])
    wrist = elbow + 1.5 * np.array([math.cos(a + b), math.sin(a + b), 0])
    np.testing.assert_allclose(w[2, :3, 3], elbow, atol=1e-14)
    np.testing.assert_allclose(sk.end_effector(w, "wrist"), wrist, atol=1e-14)
    # a point in the wrist frame (like an End Site) moves with the wrist's world rotation
    np.testing.assert_allclose(sk.end_effector(w, 3, [1, 0, 0]),
                               wrist + [math.cos(a + b), math.sin(a + b), 0], atol=1e-14)
    np.testing.assert_allclose(w[3, :3, :3], Q.to_matrix(Q.from_axis_angle([0, 0, 1.0], a + b)), atol=1e-14)
    np.testing.assert_allclose(w[:, 3], np.broadcast_to([0, 0, 0, 1.0], (5, 4)))


def test_fk_batched_matches_single():
    sk = _arm()
    rng = np.random.default_rng(2)
    poses = Q.normalize(rng.normal(size=(6, 5, 4)))
    rt = rng.normal(size=(6, 3))
    w = sk.fk(poses, rt)
    for k in range(6):
        np.testing.assert_allclose(w[k], sk.fk(poses[k], rt[k]), atol=1e-14)


def test_from_motion_fk_equals_motion_world():
    m = mocap.load(ASSETS / "walk.bvh")
    sk = Skeleton.from_motion(m)
    assert sk.names == m.joint_names and len(sk.end_sites) == len(m.end_site_parents)
    assert sk.rotation_orders[sk.index("LeftShoulder")] == "zxy"
    rot = m.local_rotations()
    w = sk.fk(rot, m.root_translation())
    np.testing.assert_allclose(w, m.world_transforms(), atol=1e-10)
    np.testing.assert_allclose(sk.end_site_positions(w), m.end_site_positions(), atol=1e-10)


def test_topology_validation():
    with pytest.raises(ValueError, match="topological"):
        Skeleton(["a", "b"], [1, -1], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="unique"):
        Skeleton(["a", "a"], [-1, 0], np.zeros((2, 3)))
    with pytest.raises(ValueError, match="rotation order"):
        Skeleton(["a"], [-1], np.zeros((1, 3)), rotation_orders=["xxy"])
    with pytest.raises(ValueError, match="lo <= hi"):
        Skeleton(["a"], [-1], np.zeros((1, 3)), limits=[[[10, -10], [0, 0], [0, 0]]])
    sk = _arm()
    assert sk.chain("wrist", 2) == [1, 2]
    assert sk.chain("wrist", 3) == [0, 1, 2]
    with pytest.raises(ValueError, match="ancestors"):
        sk.chain("wrist", 4)
    with pytest.raises(KeyError):
        sk.index("tail")


def test_clamp_to_limits():
    # elbow: a hinge about z (first axis of 'zyx'), 0..150 degrees
    lim = [None, None, [[0, 150], [0, 0], [0, 0]], None, None]
    sk = Skeleton(_arm().names, _arm().parents, _arm().offsets, ["xyz", "xyz", "zyx", "xyz", "xyz"], lim)
    pose = sk.rest_pose()
    pose[2] = Q.from_axis_angle([0, 0, 1.0], math.radians(100))
    assert sk.within_limits(pose)
    np.testing.assert_array_equal(sk.clamp_to_limits(pose), pose)       # inside: unchanged
    pose[2] = Q.from_axis_angle([0, 0, 1.0], math.radians(170))
    c = sk.clamp_to_limits(pose)
    assert Q.angle_between(c[2], Q.from_axis_angle([0, 0, 1.0], math.radians(150))) < 1e-12
    pose[2] = Q.from_euler([30, 20, -10], "zyx", degrees=True)           # off-axis parts removed
    c = sk.clamp_to_limits(pose)
    np.testing.assert_allclose(sk.euler_angles(c)[2], [30, 0, 0], atol=1e-10)
    # random poses end up inside a general box
    box = [[-45, 60], [-30, 20], [-90, 10]]
    sk2 = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]], ["zxy", "zxy"], [box, box])
    rng = np.random.default_rng(5)
    poses = Q.normalize(rng.normal(size=(200, 2, 4)))
    c = sk2.clamp_to_limits(poses)
    ang = sk2.euler_angles(c)
    assert np.all(ang >= np.array(box)[:, 0] - 1e-9) and np.all(ang <= np.array(box)[:, 1] + 1e-9)


def test_stick_figure_geometry():
    m = mocap.load(ASSETS / "walk.bvh")
    sk = Skeleton.from_motion(m)
    w = m.world_transforms(10)
    r_bone, r_joint, segs = 0.3, 0.5, 8
    fig = stick_figure(sk, w, r_bone, r_joint, segments=segs)
    seg, _ = bones(sk, w)
    # zero-length bones (LHipJoint etc. sit on the hips) are dropped
    nonzero = sum(np.linalg.norm(o) > 0 for o in sk.offsets[1:]) + sum(np.linalg.norm(o) > 0 for _, o in sk.end_sites)
    assert len(seg) == nonzero
    assert fig.faces.dtype == np.int32 and fig.faces.max() < len(fig.vertices) and fig.faces.min() >= 0
    np.testing.assert_allclose(np.linalg.norm(fig.normals, axis=1), 1.0, atol=1e-12)
    cyl_verts = 2 * (segs + 1)
    n_cyl = len(seg) * cyl_verts
    n_centres = len(sk) + len(sk.end_sites)
    sph_verts = (len(fig.vertices) - n_cyl) // n_centres
    assert n_cyl + n_centres * sph_verts == len(fig.vertices)
    # every cylinder vertex lies bone_radius from its bone's axis, within the segment
    v = fig.vertices[:n_cyl].reshape(len(seg), cyl_verts, 3)
    a, b = seg[:, None, 0], seg[:, None, 1]
    d = (b - a) / np.linalg.norm(b - a, axis=-1, keepdims=True)
    t = np.sum((v - a) * d, axis=-1)
    radial = (v - a) - t[..., None] * d
    np.testing.assert_allclose(np.linalg.norm(radial, axis=-1), r_bone, atol=1e-9)
    assert np.all(t > -1e-9) and np.all(t < np.linalg.norm(b - a, axis=-1) + 1e-9)
    # cylinder normals point away from the axis: outward-facing
    nrm = fig.normals[:n_cyl].reshape(v.shape)
    assert np.all(np.sum(nrm * radial, axis=-1) > 0)
    # sphere vertices lie joint_radius from a joint or end site, normals outward
    centres = np.concatenate([w[:, :3, 3], sk.end_site_positions(w)])
    sv = fig.vertices[n_cyl:].reshape(n_centres, sph_verts, 3) - centres[:, None]
    np.testing.assert_allclose(np.linalg.norm(sv, axis=-1), r_joint, atol=1e-9)
    # triangles wind counter-clockwise seen from outside: geometric normal agrees with the
    # vertex normals
    tri = fig.vertices[fig.faces]
    gn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    vn = fig.normals[fig.faces].sum(axis=1)
    assert np.mean(np.sum(gn * vn, axis=1) > 0) == 1.0
    with pytest.raises(ValueError):
        stick_figure(sk, w, 0.0, 1.0)
