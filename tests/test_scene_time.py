"""Time in scene files: keyframe tracks evaluated by load_scene(time=t), and their errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cgrender.animation import quaternion as Q
from cgrender.errors import SceneError
from cgrender.scene.loader import load_scene

BASE = """\
camera:
  position: {cam}
  look_at: [0, 0, 0]
  fov: {fov}
lights:
  - {{type: point, position: {lpos}, intensity: {lint}}}
objects:
  - primitive: sphere
    material: {{kd: {kd}}}
    transform: {transform}
{extra}"""


def _scene(tmp_path, cam="[0, 0, 5]", fov="45", lpos="[1, 2, 3]", lint="[1, 1, 1]",
           kd="[0.5, 0.5, 0.5]", transform="{}", extra=""):
    p = tmp_path / "s.yaml"
    p.write_text(BASE.format(cam=cam, fov=fov, lpos=lpos, lint=lint, kd=kd,
                             transform=transform, extra=extra))
    return p


def test_static_scene_is_unchanged_and_has_no_time_range(tmp_path):
    p = _scene(tmp_path, transform="{translate: [1, 2, 3]}")
    a = load_scene(p)
    b = load_scene(p, time=12.5)
    np.testing.assert_array_equal(a.objects[0].transform, b.objects[0].transform)
    assert a.animation.time_range is None and a.animation.fps == 24.0
    assert a.camera == b.camera and a.lights == b.lights


def test_translate_track_linear(tmp_path):
    p = _scene(tmp_path, transform="{translate: {keys: [[0, [0, 0, 0]], [2, [4, -2, 0]]]}}")
    for t, x in ((0.0, 0.0), (0.5, 1.0), (2.0, 4.0), (3.0, 4.0), (-1.0, 0.0)):
        m = load_scene(p, time=t).objects[0].transform
        assert m[0, 3] == pytest.approx(x) and m[1, 3] == pytest.approx(-x / 2)
    sc = load_scene(p)
    assert sc.animation.time_range == (0.0, 2.0) and sc.animation.time == 0.0


def test_per_component_tracks_camera_fov_light_material(tmp_path):
    p = _scene(tmp_path, cam="[{keys: [[0, -2], [1, 2]]}, 0, 5]",
               fov="{keys: [[0, 30], [1, 60]], interpolation: step}",
               lpos="{keys: [[1, [0, 0, 0]], [3, [2, 4, 6]]]}",
               lint="{keys: [[0, [0, 0, 0]], [4, [8, 4, 0]]]}",
               kd="{keys: [[0, [0, 0, 0]], [1, [1, 0.5, 0.25]]]}")
    sc = load_scene(p, time=0.5)
    assert sc.camera.position == (0.0, 0.0, 5.0)
    assert sc.camera.fov == 30.0
    assert sc.lights[0].position == (0.0, 0.0, 0.0)
    assert sc.lights[0].intensity == (1.0, 0.5, 0.0)
    assert sc.objects[0].material.kd == (0.5, 0.25, 0.125)
    sc2 = load_scene(p, time=2.0)
    assert sc2.camera.fov == 60.0 and sc2.lights[0].position == (1.0, 2.0, 3.0)
    assert sc.animation.time_range == (0.0, 4.0)


def test_whole_rotation_track_is_slerped(tmp_path):
    p = _scene(tmp_path, transform=(
        "{rotate: {keys: [[0, {axis: [0, 0, 1], degrees: 0}], "
        "[1, {euler: [90, 0, 90], order: xyz}]]}}"))
    m0 = load_scene(p, time=0.0).objects[0].transform[:3, :3]
    mh = load_scene(p, time=0.5).objects[0].transform[:3, :3]
    np.testing.assert_allclose(m0, np.eye(3), atol=1e-12)
    q1 = Q.from_matrix(load_scene(p, time=1.0).objects[0].transform[:3, :3])
    axis, angle = Q.to_axis_angle(q1)
    np.testing.assert_allclose(Q.from_matrix(mh), Q.from_axis_angle(axis, angle / 2), atol=1e-9)


def test_degrees_track_spins_past_180(tmp_path):
    p = _scene(tmp_path, transform="{rotate: {axis: [0, 1, 0], degrees: {keys: [[0, 0], [1, 720]]}}}")
    m = load_scene(p, time=0.375).objects[0].transform       # 270 degrees
    np.testing.assert_allclose(m[:3, :3], [[0, 0, -1], [0, 1, 0], [1, 0, 0]], atol=1e-12)


def test_scale_track_scalar_and_quaternion_rotation(tmp_path):
    p = _scene(tmp_path, transform=("{scale: {keys: [[0, 1], [1, 3]]}, "
                                    "rotate: {quaternion: [0, 0, 0, 2]}}"))
    m = load_scene(p, time=0.5).objects[0].transform
    np.testing.assert_allclose(m[:3, :3], np.diag([-2.0, -2.0, 2.0]), atol=1e-12)


def test_cubic_overshoot_clamped_on_closed_bound(tmp_path):
    # kd keys 0, 1, 0, 0 ... a cubic dips below 0 after the peak; kd >= 0 is clamped
    p = _scene(tmp_path, kd="{keys: [[0, [0,0,0]], [1, [1,1,1]], [2, [0,0,0]], [3, [0,0,0]]], "
                            "interpolation: cubic}")
    kd = [load_scene(p, time=t).objects[0].material.kd[0] for t in np.linspace(0, 3, 31)]
    assert min(kd) == 0.0 and max(kd) == pytest.approx(1.0)


def test_animation_section_and_time_range_from_all_tracks(tmp_path):
    p = _scene(tmp_path, transform="{translate: {keys: [[0.5, [0, 0, 0]], [1, [1, 0, 0]]]}}",
               lint="{keys: [[-1, [1, 1, 1]], [0, [1, 1, 1]]]}",
               extra="animation: {fps: 30, frames: [3, 40]}\n")
    a = load_scene(p, time=0.25).animation
    assert (a.fps, a.frames, a.time, a.time_range) == (30.0, (3, 40), 0.25, (-1.0, 1.0))


@pytest.mark.parametrize("transform,where,msg", [
    ("{translate: {keys: [[0, [0, 0, 0]], [0, [1, 0, 0]]]}}", "keys[1][0]",
     "strictly increasing, got 0 after 0"),
    ("{translate: {keys: [[1, [0, 0, 0]], [0.5, [1, 0, 0]]]}}", "keys[1][0]",
     "strictly increasing"),
    ("{translate: {keys: [[0, [0, 0]], [1, [1, 0, 0]]]}}", "keys[0][1]", "expected 3 numbers"),
    ("{translate: {keys: [[0, [0, 0, 0]]], interpolation: bezier}}", "interpolation",
     "expected one of step, linear, cubic"),
    ("{translate: {keys: []}}", "keys", "non-empty list"),
    ("{translate: {keys: [[0, [0, 0, 0], 3]]}}", "keys[0]", "expected a key [time, value]"),
    ("{translate: {keys: [[0, [0, 0, 0]]], interp: linear}}", "interp",
     "unknown key 'interp' for a keyframe track"),
    ("{scale: {keys: [[0, 1], [1, [1, 2, 3]]]}}", "keys[1]", "same shape"),
    ("{scale: {keys: [[0, 1], [1, -2]]}}", "keys[1][1]", "expected a number > 0"),
    ("{rotate: {euler: {keys: [[0, [0, 0, 0]], [1, [90, 0, 0]]]}}}", "rotate.euler",
     "cannot be keyframed"),
    ("{rotate: {euler: [0, {keys: [[0, 0], [1, 90]]}, 0]}}", "rotate.euler",
     "cannot be keyframed"),
    ("{rotate: {keys: [[0, {axis: [0, 0, 1], degrees: 0}], [1, {axis: [0, 0, 0], degrees: 9}]]}}",
     "keys[1][1].axis", "nonzero"),
])
def test_bad_tracks_report_key_path_and_location(tmp_path, transform, where, msg):
    p = _scene(tmp_path, transform=transform)
    with pytest.raises(SceneError) as e:
        load_scene(p)
    text = str(e.value)
    assert "objects[0].transform." in text and where in text and msg in text, text
    assert e.value.location is not None and e.value.location.line == 10   # the transform line


def test_cubic_overshoot_on_open_bound_is_an_error_naming_the_time(tmp_path):
    p = _scene(tmp_path, fov="{keys: [[0, 170], [1, 179], [2, 100]], interpolation: cubic}")
    load_scene(p, time=0.0)
    with pytest.raises(SceneError, match=r"camera.fov: at time 0.8 the cubic track overshoots"):
        load_scene(p, time=0.8)


def test_bad_time_and_animation_settings(tmp_path):
    p = _scene(tmp_path)
    with pytest.raises(SceneError, match="--time"):
        load_scene(p, time=math.nan)
    p = _scene(tmp_path, extra="animation: {fps: 0}\n")
    with pytest.raises(SceneError, match="animation.fps"):
        load_scene(p)
    p = _scene(tmp_path, extra="animation: {frames: [5, 2]}\n")
    with pytest.raises(SceneError, match="before the first"):
        load_scene(p)


# ---------------------------------------------------------------- skeleton / skin validation

RIG = """\
objects:
  - name: arm
    skeleton:
      joints:
        - {{name: base}}
        - {{name: upper, parent: base, offset: [0, 1, 0]}}
        - {{name: lower, parent: upper, offset: [0, 1, 0]}}
{more}
"""


@pytest.mark.parametrize("more,where,msg", [
    ("      ik: {end: lowr, target: [1, 1, 0]}", "skeleton.ik[0].end",
     "unknown joint 'lowr' (did you mean 'lower'?)"),
    ("      ik: {end: lower, chain: 3, target: [1, 1, 0]}", "skeleton.ik[0].chain",
     "only 2 ancestors"),
    ("      ik: {end: lower, target: [1, 1, 0], solver: newton}", "skeleton.ik[0].solver",
     "expected one of ccd, dls, fabrik"),
    ("      ik: {end: lower}", "skeleton.ik[0].target", "missing required key 'target'"),
    ("        - {name: hand, parent: finger}", "skeleton.joints[3].parent",
     "unknown parent 'finger'"),
    ("        - {name: upper, parent: base}", "skeleton.joints[3].name",
     "duplicate joint name 'upper'"),
    ("        - {name: loose}", "skeleton.joints[3].parent", "missing required key 'parent'"),
    ("        - {name: h, parent: lower, limits: [[0, 10], [5, 1], [0, 0]]}",
     "skeleton.joints[3].limits[1]", "below the lower"),
    ("      pose: rest", "skeleton.pose", "unknown pose 'rest'"),
    ("      poses: {up: {elbow: {axis: [1, 0, 0], degrees: 9}}}", "skeleton.poses.up.elbow",
     "unknown joint 'elbow'"),
    ("      aim: {joint: lower, target: [0, 0, 1], axis: [0, 0, 0]}", "skeleton.aim[0].axis",
     "nonzero"),
    ("      scale: 2", "skeleton.scale", "only for skeletons with a 'motion' file"),
    ("      motion: nowhere.bvh", "skeleton", "exactly one of 'motion'"),
])
def test_bad_skeletons(tmp_path, more, where, msg):
    p = tmp_path / "rig.yaml"
    p.write_text(RIG.format(more=more))
    with pytest.raises(SceneError) as e:
        load_scene(p)
    assert f"objects[0].{where}" in str(e.value) and msg in str(e.value), str(e.value)
    assert e.value.location is not None


def test_bad_skins(tmp_path):
    p = tmp_path / "skin.yaml"
    p.write_text("objects:\n  - skin: {skeleton: {joints: [{name: a}]}, method: lbs}\n")
    with pytest.raises(SceneError, match="exactly one of 'mesh'"):
        load_scene(p)
    p.write_text("objects:\n  - skin: {skeleton: {joints: [{name: a}]}, primitive: box, "
                 "method: qds}\n")
    with pytest.raises(SceneError, match=r"skin.method: expected one of lbs, dqs"):
        load_scene(p)
    p.write_text("objects:\n  - skin: {skeleton: {joints: [{name: a}]}, primitive: box, "
                 "weights: {b: [1]}}\n")
    with pytest.raises(SceneError, match=r"skin.weights.b: unknown joint 'b'"):
        load_scene(p)


def test_motion_file_sets_the_time_range(tmp_path):
    from pathlib import Path
    walk = Path(__file__).resolve().parent.parent / "assets" / "walk.bvh"
    p = tmp_path / "walk.yaml"
    p.write_text(f"objects:\n  - skeleton: {{motion: {walk}, scale: 0.05}}\n")
    sc = load_scene(p, time=0.5)
    assert sc.objects[0].time == 0.5 and sc.objects[0].motion_scale == 0.05
    lo, hi = sc.animation.time_range
    assert lo == 0.0 and hi == pytest.approx(60 * 0.0333332)
    p.write_text("objects:\n  - skeleton: {motion: missing.bvh}\n")
    with pytest.raises(SceneError, match="motion file not found"):
        load_scene(p)


def test_malformed_motion_file_is_a_scene_error_at_the_motion_key(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 2 Xposition Wobble\n}\n")
    p = tmp_path / "s.yaml"
    p.write_text("objects:\n  - skeleton: {motion: bad.bvh}\n")
    with pytest.raises(SceneError) as e:
        load_scene(p)
    text = str(e.value)
    assert "objects[0].skeleton.motion: cannot read motion file" in text
    assert "bad.bvh:5" in text, text
