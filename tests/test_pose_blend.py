"""Pose weights (cgrender.animation.rig.blend_poses, quaternion.average) against angles
worked out by hand, through the scene keys ``pose: {relax: w, reach: w}`` with
keyframed weights."""
import math

import numpy as np
import pytest

from cgrender.animation import quaternion as Q
from cgrender.animation import rig
from cgrender.errors import SceneError
from cgrender.scene.loader import load_scene


def _z(deg):
    return Q.from_axis_angle([0, 0, 1.0], math.radians(deg))


def _angle_z(q):
    ax, ang = Q.to_axis_angle(q)
    return math.degrees(ang) * np.sign(ax[2] if abs(ax[2]) > 1e-9 else 1.0)


def test_average_by_hand():
    # equal weights of 0 and 90 degrees about z: 45 degrees (the slerp midpoint)
    assert _angle_z(Q.average([_z(0), _z(90)], [1, 1])) == pytest.approx(45.0, abs=1e-9)
    # sign of an input does not matter
    assert _angle_z(Q.average([_z(0), -_z(90)], [1, 1])) == pytest.approx(45.0, abs=1e-9)
    # three rotations about one axis, weights (1, 2, 1): M's top eigenvector is the
    # normalised sum of the (same-hemisphere) quaternions here, cos/sin of the half angle
    q = np.array([_z(0), _z(30), _z(60)])
    s = q.T @ np.array([1, 2, 1.0])
    want = 2 * math.degrees(math.atan2(s[3], s[0]))
    assert want == pytest.approx(30.0)
    assert _angle_z(Q.average(q, [1, 2, 1])) == pytest.approx(want, abs=1e-9)
    # weights (a, b) = (3, 1) between 0 and 60 degrees (half angles 0 and phi = 30): in the
    # (w, z) plane M = a e e^T + b u u^T with u = (cos phi, sin phi), whose top eigenvector
    # is at alpha with tan(2 alpha) = b sin(2 phi) / (a + b cos(2 phi)); rotation = 2 alpha
    q2 = np.array([_z(0), _z(60)])
    want = math.degrees(math.atan2(math.sin(math.radians(60)), 3 + math.cos(math.radians(60))))
    assert want == pytest.approx(13.8979, abs=1e-4)             # slerp at t = 1/4 would give 15
    assert _angle_z(Q.average(q2, [3, 1])) == pytest.approx(want, abs=1e-9)
    with pytest.raises(ValueError):
        Q.average(q2, [0, 0])


RIG = """\
camera: {{position: [0, 1, 6], look_at: [0, 1, 0]}}
objects:
  - skeleton:
      joints:
        - {{name: base}}
        - {{name: elbow, parent: base, offset: [0, 1, 0]}}
        - {{name: tip, parent: elbow, offset: [0, 1, 0]}}
      poses:
        relax: {{elbow: {{axis: [0, 0, 1], degrees: 90}}}}
        reach: {{elbow: {{axis: [0, 0, 1], degrees: 30}}, base: {{axis: [0, 0, 1], degrees: 20}}}}
      pose: {pose}
"""


def _elbow_and_base(tmp_path, pose, time=0.0):
    p = tmp_path / "rig.yaml"
    p.write_text(RIG.format(pose=pose))
    sc = load_scene(p, time=time)
    posed = rig.pose(sc.objects[0])
    return _angle_z(posed.pose[1]), _angle_z(posed.pose[0]), posed


@pytest.mark.parametrize("pose,time,elbow,base", [
    ("relax", 0.0, 90.0, 0.0),                                  # the plain library entry
    ("{relax: 1}", 0.0, 90.0, 0.0),
    ("{relax: 0}", 0.0, 0.0, 0.0),
    ("{relax: 0.5}", 0.0, 45.0, 0.0),                           # half-way from the base (0)
    ("{relax: 0.5, reach: 0.5}", 0.0, 60.0, 10.0),              # base: reach 20 vs base 0
    ("{relax: 2, reach: 2}", 0.0, 60.0, 10.0),                  # normalised
    ("{relax: {keys: [[0, 0], [2, 1]]}}", 1.0, 45.0, 0.0),      # a keyframed weight
    ("{relax: {keys: [[0, 1], [2, 0]]}, reach: {keys: [[0, 0], [2, 1]]}}", 2.0, 30.0, 20.0),
])
def test_pose_weights_in_a_scene(tmp_path, pose, time, elbow, base):
    e, b, posed = _elbow_and_base(tmp_path, pose, time)
    assert e == pytest.approx(elbow, abs=1e-9)
    assert b == pytest.approx(base, abs=1e-9)
    # FK follows: the tip is 1 above the elbow turned by base + elbow about z
    a = math.radians(base + elbow)
    elbow_p = np.array([-math.sin(math.radians(base)), math.cos(math.radians(base)), 0])
    np.testing.assert_allclose(posed.world[2, :3, 3], elbow_p + [-math.sin(a), math.cos(a), 0], atol=1e-9)


def test_pose_weight_errors(tmp_path):
    with pytest.raises(SceneError, match="unknown pose 'relx'"):
        _elbow_and_base(tmp_path, "{relx: 1}")
    with pytest.raises(SceneError, match=r"pose\.relax"):
        _elbow_and_base(tmp_path, "{relax: -0.5}")
