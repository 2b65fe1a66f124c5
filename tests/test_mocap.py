"""BVH motion capture (cgrender.animation.mocap): hand-computed poses, real CMU files,
channel orders, malformed files, resampling and the root-motion / scale options."""
import math
from pathlib import Path

import numpy as np
import pytest

from cgrender.animation import mocap
from cgrender.animation import quaternion as Q
from cgrender.errors import CgrenderError, MocapError

DATA = Path(__file__).resolve().parent / "data"        # CMU BVH files (assets/LICENSES.md)
ASSETS = Path(__file__).resolve().parent.parent / "assets"

# Root with 6 channels (rotation order Z X Y) at offset (1, 2, 3); a child 2 units up
# with Z Y X; an End Site 1 unit along the child's +x.
TWO_JOINT = """\
HIERARCHY
ROOT Hips
{
  OFFSET 1 2 3
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 2 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 4
Frame Time: 0.5
10 0 0   90 0 0    0 0 0
0 0 0    0 90 0    90 0 0
0 0 0    90 90 0   0 0 0
0 0 0    0 0 0     0 0 0
"""


def test_two_joint_bvh_against_hand_computation():
    m = mocap.loads(TWO_JOINT)
    assert m.joint_names == ["Hips", "Chest"]
    assert m.frame_count == 4 and m.frame_time == 0.5 and m.fps == 2.0
    np.testing.assert_array_equal(m.parents, [-1, 0])
    np.testing.assert_array_equal(m.offsets, [[1, 2, 3], [0, 2, 0]])
    assert m.rotation_orders == ["zxy", "zyx"]
    assert m.channels[0] == ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
    np.testing.assert_array_equal(m.end_site_parents, [1])
    # The root's position channels ARE its translation (its OFFSET (1, 2, 3) only places
    # the rest pose): frame 0 puts the root at (10, 0, 0) and turns it 90 deg about z, so
    # the child offset (0, 2, 0) turns to (-2, 0, 0) and the end site (1, 0, 0) to (0, 1, 0)
    np.testing.assert_allclose(m.world_positions(0), [[10, 0, 0], [8, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(m.end_site_positions(0), [[8, 1, 0]], atol=1e-12)
    # frame 1: root at the origin, 90 about x: (0, 2, 0) -> (0, 0, 2); child 90 about z,
    # so the end site is Rx(90) Rz(90) (1, 0, 0) = Rx(90) (0, 1, 0) = (0, 0, 1)
    np.testing.assert_allclose(m.world_positions(1), [[0, 0, 0], [0, 0, 2]], atol=1e-12)
    np.testing.assert_allclose(m.end_site_positions(1), [[0, 0, 3]], atol=1e-12)
    # frame 2: Zrotation 90 then Xrotation 90 listed: R = Rz(90) Rx(90) (first listed is
    # outermost). (0, 2, 0) -> Rx -> (0, 0, 2) -> Rz -> (0, 0, 2); end (1, 0, 0) -> (0, 1, 0).
    # The other product Rx Rz would put the child at (-2, 0, 0).
    np.testing.assert_allclose(m.world_positions(2), [[0, 0, 0], [0, 0, 2]], atol=1e-12)
    np.testing.assert_allclose(m.end_site_positions(2), [[0, 1, 2]], atol=1e-12)
    # frame 3: rest rotations, root channels zero
    np.testing.assert_allclose(m.world_positions(3), [[0, 0, 0], [0, 2, 0]], atol=1e-12)
    np.testing.assert_allclose(m.root_translation(0), [9, -2, -3])
    # the older reading (OFFSET + channels) is an explicit option: everything shifts by
    # the root OFFSET (1, 2, 3)
    old = mocap.loads(TWO_JOINT, position_channels="add")
    np.testing.assert_allclose(old.world_positions(0), [[11, 2, 3], [9, 2, 3]], atol=1e-12)
    np.testing.assert_allclose(old.world_positions(3), [[1, 2, 3], [1, 4, 3]], atol=1e-12)
    np.testing.assert_allclose(old.root_translation(0), [10, 0, 0])
    # all frames at once agree with frame by frame
    allw = m.world_positions()
    assert allw.shape == (4, 2, 3)
    np.testing.assert_allclose(allw[2], m.world_positions(2))
    w = m.world_transforms(0)
    np.testing.assert_allclose(w[1, :3, :3], Q.to_matrix(Q.from_axis_angle([0, 0, 1.0], math.pi / 2)), atol=1e-15)


def test_cmu_01_01_loads_and_root_trajectory_is_continuous():
    m = mocap.load(DATA / "cmu_01_01.bvh")
    assert len(m.joint_names) == 31 and m.joint_count == 31
    assert m.frame_count == 2752
    assert m.frame_time == pytest.approx(0.0083333)
    assert m.data.shape == (2752, 96)
    assert m.joint_names[0] == "Hips" and m.parents[0] == -1 and np.all(m.parents[1:] >= 0)
    assert "End Site" not in m.joint_names and len(m.end_site_parents) == 7
    assert all(o == "zyx" for o in m.rotation_orders)
    root = m.world_positions()[:, 0]
    np.testing.assert_allclose(root[0], [9.3722, 17.8693, -17.3198])
    step = np.linalg.norm(np.diff(root, axis=0), axis=1)
    # at 120 fps a person moves under 0.5 units (~3 m/s) per frame; a glitch would jump
    assert step.max() < 0.5
    assert np.linalg.norm(root[-1] - root[0]) > 40.0           # it does travel (jumps forward)
    # every joint moves continuously too (no Euler-order or channel-offset mix-up); frame 0
    # of this file is a calibration T-pose (most rotations 0), so start at frame 1
    allw = m.world_positions()[1:]
    assert np.max(np.linalg.norm(np.diff(allw, axis=0), axis=2)) < 1.0


def test_cmu_131_01_mixed_orders_against_bvhio():
    bvhio = pytest.importorskip("bvhio")
    m = mocap.load(DATA / "cmu_131_01.bvh")
    assert m.frame_count == 994 and m.joint_count == 31
    assert m.rotation_orders[m.joint_index("LeftShoulder")] == "zxy"
    assert m.rotation_orders[m.joint_index("LeftHip")] == "zyx"
    root = bvhio.readAsHierarchy(str(DATA / "cmu_131_01.bvh"))
    layout = root.layout()
    assert [j.Name for j, _, _ in layout] == m.joint_names
    for frame in (0, 500, 993):
        root.loadPose(frame)
        ref = np.array([list(j.PositionWorld) for j, _, _ in layout], dtype=np.float64)
        # bvhio computes in float32
        np.testing.assert_allclose(m.world_positions(frame), ref, atol=2e-4)


def test_cmu_131_01_order_matters():
    """Ignoring the arms' Z X Y order (reading all as Z Y X) moves the hands a lot: the
    per-joint order is really used."""
    m = mocap.load(DATA / "cmu_131_01.bvh")
    wrong = mocap.Motion(m.joint_names, m.parents, m.offsets,
                         [tuple(c for c in ch if c.endswith("position")) +
                          (("Zrotation", "Yrotation", "Xrotation") if any(c.endswith("rotation") for c in ch) else ())
                          for ch in m.channels], m.data, m.frame_time)
    # (column permutation is left as is: the same numbers read in a different order)
    hand = m.joint_index("RightWrist")
    assert np.linalg.norm(m.world_positions(500)[hand] - wrong.world_positions(500)[hand]) > 2.0


def _random_motion(order, quats, root_pos):
    """A 3-joint chain whose rotations `quats (F, 3, 4)` are written in Euler `order`."""
    chans = tuple(c.upper() + "rotation" for c in order)
    ang = np.stack([Q.to_euler(quats[:, j], order, degrees=True) for j in range(3)], axis=1)  # (F, 3, 3)
    data = np.concatenate([root_pos, ang.reshape(len(quats), 9)], axis=1)
    return mocap.Motion(["a", "b", "c"], [-1, 0, 1], [[0, 1, 0], [0, 2, 0.5], [1, 1, 0]],
                        [("Xposition", "Yposition", "Zposition") + chans, chans, chans], data, 1 / 30,
                        [2], [[0, 0, 1.5]])


@pytest.mark.parametrize("order_a,order_b", [("zxy", "xyz"), ("zyx", "yzx"), ("xzy", "yxz")])
def test_same_pose_in_two_channel_orders(order_a, order_b, tmp_path):
    rng = np.random.default_rng(11)
    quats = Q.normalize(rng.normal(size=(5, 3, 4)))
    pos = rng.normal(size=(5, 3))
    a = _random_motion(order_a, quats, pos)
    b = _random_motion(order_b, quats, pos)
    # through the text format, so the parser sees the two channel orders
    mocap.save(a, tmp_path / "a.bvh")
    mocap.save(b, tmp_path / "b.bvh")
    la, lb = mocap.load(tmp_path / "a.bvh"), mocap.load(tmp_path / "b.bvh")
    assert la.rotation_orders[1] == order_a and lb.rotation_orders[1] == order_b
    np.testing.assert_allclose(la.world_positions(), lb.world_positions(), atol=1e-5)
    np.testing.assert_allclose(la.end_site_positions(), lb.end_site_positions(), atol=1e-5)
    # and the raw Euler numbers really differ
    assert np.abs(la.data - lb.data).max() > 1.0


def _replace_line(text, lineno, new):
    lines = text.splitlines()
    lines[lineno - 1] = new
    return "\n".join(lines) + "\n"


MALFORMED = [
    # (line to replace, new text, expected line in the message, message fragment)
    (5, "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation", 5, "declares 6 channels but names 5"),
    (9, "    CHANNELS 3 Zrotation Yrotation Wrotation", 9, "unknown channel name 'Wrotation'"),
    (9, "    CHANNELS 2 Zrotation Zrotation", 9, "listed twice"),
    (8, "    OFFSET 0 2.x 0", 8, "is not a number"),
    (19, "10 0 0   90 0 0    0 0", 19, "has 8 values"),
    (20, "0 0 0    0 90 0    90 0 zero", 20, "'zero'"),
    (21, "0 0 0    nan 90 0   0 0 0", 21, "not a finite number"),
    (17, "Frames: many", 17, "Frames:"),
    (18, "Frame Time: -1", 18, "Frame Time"),
    (18, "Frame Tim: 0.5", 18, "Frame Time:"),
    (7, "  JIONT Chest", 7, "expected '{' after JOINT Chest, got 'JIONT'"),
    (4, "  OFSET 1 2 3", 4, "unexpected 'OFSET'"),
]


@pytest.mark.parametrize("lineno,new,line,fragment", MALFORMED)
def test_malformed_files_name_the_line(lineno, new, line, fragment, tmp_path):
    p = tmp_path / "bad.bvh"
    p.write_text(_replace_line(TWO_JOINT, lineno, new))
    with pytest.raises(MocapError) as ei:
        mocap.load(p)
    assert isinstance(ei.value, CgrenderError)
    msg = str(ei.value)
    assert msg.startswith(f"{p}:{line}:"), msg
    assert fragment in msg, msg


def test_truncated_and_overlong_motion(tmp_path):
    lines = TWO_JOINT.splitlines()
    p = tmp_path / "short.bvh"
    p.write_text("\n".join(lines[:-2]) + "\n")          # Frames: 4, only 2 lines
    with pytest.raises(MocapError, match=r"short\.bvh:20:.*truncated.*'Frames: 4' but only 2"):
        mocap.load(p)
    p.write_text(TWO_JOINT + "0 0 0 0 0 0 0 0 0\n")
    with pytest.raises(MocapError, match=r":23:.*more motion lines"):
        mocap.load(p)
    p.write_text("\n".join(lines[:12]) + "\n")          # ends inside the hierarchy
    with pytest.raises(MocapError, match="file ends inside HIERARCHY"):
        mocap.load(p)
    p.write_text(TWO_JOINT.replace("    OFFSET 0 2 0\n", ""))
    with pytest.raises(MocapError, match=r":9:.*Chest has no OFFSET"):
        mocap.load(p)
    with pytest.raises(MocapError, match="cannot read"):
        mocap.load(tmp_path / "missing.bvh")


def test_dumps_round_trip():
    m = mocap.loads(TWO_JOINT)
    back = mocap.loads(mocap.dumps(m))
    assert back.joint_names == m.joint_names and back.channels == m.channels
    np.testing.assert_allclose(back.data, m.data)
    np.testing.assert_allclose(back.world_positions(), m.world_positions())
    np.testing.assert_allclose(back.end_site_offsets, m.end_site_offsets)


def test_resample_and_pose_at():
    m = mocap.loads(TWO_JOINT)
    # halfway between frame 0 and 1: slerp of the root, lerp of the translation
    rot, trans = m.pose_at(0.25)
    r0, r1 = m.local_rotations(0), m.local_rotations(1)
    np.testing.assert_allclose(rot, Q.slerp(r0, r1, 0.5), atol=1e-15)
    np.testing.assert_allclose(trans[0], [5, 0, 0])     # channels (10, 0, 0) and (0, 0, 0)
    np.testing.assert_allclose(m.pose_at(-1.0)[1], m.local_translations(0))       # clamped
    np.testing.assert_allclose(m.pose_at(99.0)[0], m.local_rotations(3))
    # 2 fps -> 4 fps: even frames are the originals, odd ones the slerped midpoints
    r = m.resample(4.0)
    assert r.frame_count == 7 and r.frame_time == 0.25
    np.testing.assert_allclose(r.world_positions()[::2], m.world_positions(), atol=1e-9)
    for k in range(7):
        np.testing.assert_allclose(r.world_positions(k), m.world_positions_at(k * 0.25), atol=1e-9)
    # the midpoint turns the root 45 degrees about z: child at (1+5, 2, 3) + Rz(45)(0, 2, 0)
    mid = mocap.Motion(["a", "b"], [-1, 0], [[0, 0, 0], [0, 2, 0]],
                       [("Zrotation",), ()], [[0.0], [90.0]], 1.0).resample(frame_time=0.5)
    np.testing.assert_allclose(mid.data[:, 0], [0, 45, 90])
    s = math.sqrt(2.0)
    np.testing.assert_allclose(mid.world_positions(1)[1], [-s, s, 0], atol=1e-12)
    with pytest.raises(ValueError):
        m.resample()


def test_resample_cmu_to_30fps_matches_every_fourth_frame():
    m = mocap.load(DATA / "cmu_131_01.bvh").trimmed(0, 121)
    r = m.resample(frame_time=4 * m.frame_time)
    assert r.frame_count == 31
    np.testing.assert_allclose(r.world_positions(), m.world_positions()[::4], atol=1e-9)
    # a non-integer ratio stays on the interpolated path
    r2 = m.resample(50.0)
    for k in (0, 7, 30):
        np.testing.assert_allclose(r2.world_positions(k), m.world_positions_at(k / 50.0), atol=1e-9)


def test_scale_and_root_motion():
    m = mocap.loads(TWO_JOINT)
    s = m.scaled(2.0)
    np.testing.assert_allclose(s.world_positions(), 2.0 * m.world_positions(), atol=1e-12)
    np.testing.assert_allclose(s.end_site_positions(), 2.0 * m.end_site_positions(), atol=1e-12)
    h = m.with_root_motion("remove_horizontal")
    root = h.world_positions()[:, 0]
    np.testing.assert_allclose(root[:, [0, 2]], np.broadcast_to(root[0, [0, 2]], (4, 2)))
    # rotations untouched, the body relative to the root unchanged
    np.testing.assert_allclose(h.local_rotations(), m.local_rotations())
    rel = m.world_positions() - m.world_positions()[:, :1]
    np.testing.assert_allclose(h.world_positions() - h.world_positions()[:, :1], rel, atol=1e-12)
    fixed = mocap.loads(TWO_JOINT.replace("0 0 0    0 0 0     0 0 0", "0 5 0    0 0 0     0 0 0"))
    f = fixed.with_root_motion("remove")
    # root_translation = channels - OFFSET (1, 2, 3): the channels of frame 0 are (10, 0, 0)
    np.testing.assert_allclose(f.root_translation(), np.broadcast_to([9, -2, -3], (4, 3)))
    kept = fixed.with_root_motion("remove_horizontal").root_translation()
    np.testing.assert_allclose(kept[:, 1], [-2, -2, -2, 3])
    with pytest.raises(ValueError):
        m.with_root_motion("sideways")


def test_load_options(tmp_path):
    p = tmp_path / "two.bvh"
    p.write_text(TWO_JOINT)
    a = mocap.load(p, scale=0.5, root_motion="remove_horizontal")
    b = mocap.loads(TWO_JOINT).scaled(0.5).with_root_motion("remove_horizontal")
    np.testing.assert_allclose(a.world_positions(), b.world_positions())


def test_shipped_walk_asset():
    m = mocap.load(ASSETS / "walk.bvh")
    assert m.joint_count == 31
    assert m.fps == pytest.approx(30.0, rel=1e-4)
    assert m.duration == pytest.approx(2.0, rel=1e-4)
    root = m.world_positions()[:, 0]
    # it walks: the hips travel a couple of metres (CMU units ~0.0564 m) at walking height
    assert np.linalg.norm(root[-1, [0, 2]] - root[0, [0, 2]]) * 0.056444 > 1.5
    assert np.all(root[:, 1] > 12.0)
    src = mocap.load(DATA / "cmu_131_01.bvh")
    np.testing.assert_allclose(m.world_positions(), src.world_positions()[520:761:4], atol=1e-9)


# ----------------------------------------------------------------- position channels
# Every joint has six channels, as in production data sets: a non-root joint's position
# channels hold its bone vector (here equal to its OFFSET up to float noise), so reading
# OFFSET + channels would double every bone.  Names with colons, tab indents and trailing
# spaces as Mixamo writes them.
SIX_CHANNEL = (
    "HIERARCHY\n"
    "ROOT mixamorig:Hips \n"
    "{\n"
    "\tOFFSET 0 0 0 \n"
    "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation \n"
    "\tJOINT mixamorig:Spine\n"
    "\t{\n"
    "\t\tOFFSET 15.7357 0 0\n"
    "\t\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "\t\tJOINT mixamorig:Head\t\n"
    "\t\t{\n"
    "\t\t\tOFFSET 0 10 0\n"
    "\t\t\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "\t\t\tEnd Site\n"
    "\t\t\t{\n"
    "\t\t\t\tOFFSET 0 5 0\n"
    "\t\t\t}\n"
    "\t\t}\n"
    "\t}\n"
    "}\n"
    "MOTION\n"
    "Frames: 2\n"
    "Frame Time: 0.04\n"
    "1 2 3 0 0 0   15.7357 5.1e-06 -5.5e-07 90 0 0   0 10 0 0 0 0 \n"
    "1 2 3 0 0 0   15.7357 0 0 0 0 0   0 8 0 0 0 0\n")


def test_six_channel_joints_use_their_channels_not_offset_plus_channels():
    m = mocap.loads(SIX_CHANNEL)
    assert m.joint_names == ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Head"]
    # by hand, frame 0: Hips at its channels (1, 2, 3); Spine at Hips + its channels
    # (15.7357, 5.1e-6, -5.5e-7), turned 90 deg about z (x -> y, y -> -x); Head's channels
    # (0, 10, 0) turn to (-10, 0, 0); the End Site (0, 5, 0) to (-5, 0, 0)
    spine = np.array([16.7357, 2.0000051, 2.99999945])
    np.testing.assert_allclose(m.world_positions(0), [[1, 2, 3], spine, spine + [-10, 0, 0]], atol=1e-9)
    np.testing.assert_allclose(m.end_site_positions(0), [spine + [-15, 0, 0]], atol=1e-9)
    # frame 1 (no rotations, Head's channels (0, 8, 0) shorten its bone): a straight
    # chain of lengths 15.7357 and 8
    np.testing.assert_allclose(m.world_positions(1), [[1, 2, 3], [16.7357, 2, 3], [16.7357, 10, 3]], atol=1e-12)
    # the old reading doubles every bone: Spine 2 * 15.7357 from Hips, Head 10 + 8 above it
    old = mocap.loads(SIX_CHANNEL, position_channels="add")
    np.testing.assert_allclose(old.world_positions(1)[2], [1 + 2 * 15.7357, 2 + 18, 3], atol=1e-12)
    # the rest pose stays the OFFSETs
    np.testing.assert_array_equal(m.offsets, [[0, 0, 0], [15.7357, 0, 0], [0, 10, 0]])
    # a write/read round trip keeps the rule
    np.testing.assert_allclose(mocap.loads(mocap.dumps(m)).world_positions(), m.world_positions(), atol=1e-6)


# A root whose OFFSET is not zero and whose channels are absolute positions; a joint with
# only a Yposition channel (X and Z come from its OFFSET).
OFFSET_ROOT = """\
HIERARCHY
ROOT Hips
{
  OFFSET 11.27 35.42 -54.33
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftUpLeg
  {
    OFFSET 1 -1 0
    CHANNELS 4 Yposition Zrotation Xrotation Yrotation
    JOINT LeftToe
    {
      OFFSET 0 -1.5 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 0 1
      }
    }
  }
}
MOTION
Frames: 1
Frame Time: 0.0333333
0.5 5.1 -1.0 0 0 90   -2.5 0 0 0   0 0 0
"""


def test_root_with_nonzero_offset_takes_its_channels():
    m = mocap.loads(OFFSET_ROOT)
    # by hand: root at (0.5, 5.1, -1.0) (not OFFSET + channels = (11.77, 40.52, -55.33)),
    # turned 90 deg about y: (x, y, z) -> (z, y, -x).  LeftUpLeg's local translation is
    # (OFFSET x 1, Yposition -2.5, OFFSET z 0) -> world (0, -2.5, -1); LeftToe's offset
    # (0, -1.5, 0) is unchanged by the turn; the End Site (0, 0, 1) -> (1, 0, 0).
    root = np.array([0.5, 5.1, -1.0])
    leg = root + [0, -2.5, -1]
    toe = leg + [0, -1.5, 0]
    np.testing.assert_allclose(m.world_positions(0), [root, leg, toe], atol=1e-12)
    np.testing.assert_allclose(m.end_site_positions(0), [toe + [1, 0, 0]], atol=1e-12)
    assert abs(m.end_site_positions(0)[0, 1] - 1.1) < 1e-12       # toes near the floor
    np.testing.assert_allclose(m.root_translation(0), root - [11.27, 35.42, -54.33], atol=1e-12)
    old = mocap.loads(OFFSET_ROOT, position_channels="add")
    np.testing.assert_allclose(old.world_positions(0)[0], root + [11.27, 35.42, -54.33], atol=1e-12)
    with pytest.raises(ValueError):
        mocap.loads(OFFSET_ROOT, position_channels="sum")


def test_rig_poses_and_ik_use_the_channel_translations(tmp_path):
    """The scene rig (stick figure, IK) sees the same joints as the Motion: an IK chain
    through six-channel joints measures its bones from the channels."""
    import dataclasses

    from cgrender.animation import rig
    from cgrender.scene import schema as S

    p = tmp_path / "six.bvh"
    p.write_text(SIX_CHANNEL)
    m = mocap.load(p)
    obj = S.SkeletonObject(material=S.Material(name="m"), transform=np.eye(4), motion=p, time=0.04)
    posed = rig.pose(obj)
    np.testing.assert_allclose(posed.world[:, :3, 3], m.world_positions(1), atol=1e-12)
    # at frame 1 Head is 8 from Spine (its channels; its OFFSET says 10): it reaches a point
    # 8 from Spine only if the IK measures the bone from the channels
    target = np.array([16.7357 + 4.8, 2.0 + 6.4, 3.0])
    ik_obj = dataclasses.replace(obj, ik=(S.IKHandle(name="h", end="mixamorig:Head", chain=1,
                                                      target=tuple(target), solver="dls"),))
    posed = rig.pose(ik_obj)
    assert posed.ik[0][1], posed.ik
    np.testing.assert_allclose(posed.world[2, :3, 3], target, atol=1e-3)


@pytest.mark.parametrize("path", [DATA / "cmu_01_01.bvh",
                                  DATA / "cmu_131_01.bvh",
                                  ASSETS / "walk.bvh"], ids=lambda p: p.name)
def test_cmu_style_files_are_unchanged_by_the_position_rule(path):
    """CMU files: the root has position channels and a zero OFFSET, every other joint
    rotations only, so 'replace' and the old 'add' give the same poses, bit for bit."""
    a = mocap.load(path)
    b = mocap.load(path, position_channels="add")
    with_pos = [j for j, ch in enumerate(a.channels) if any(c.endswith("position") for c in ch)]
    assert with_pos == [0] and not np.any(a.offsets[0])
    np.testing.assert_array_equal(a.world_positions(), b.world_positions())
