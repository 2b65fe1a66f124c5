"""`cgrender animate`: frames, resume, errors, video, motion blur, IK warm starts, rig controls."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
from click.testing import CliRunner

import cgrender
from cgrender import animate as A
from cgrender.animation import quaternion as Q
from cgrender.animation import rig
from cgrender.cli import main
from cgrender.film import image_io

MOVING = """\
render: {{width: 32, height: 24, spp: {spp}, background: [0.1, 0.1, 0.1]}}
animation: {{fps: 4}}
camera: {{position: [0, 0, 5], look_at: [0, 0, 0], fov: 40}}
lights:
  - {{type: ambient, intensity: [0.3, 0.3, 0.3]}}
  - {{type: point, position: [2, 3, 5], intensity: [30, 30, 30]}}
objects:
  - primitive: sphere
    radius: 0.5
    segments: 16
    material: {{kd: [0.8, 0.3, 0.2]}}
    transform: {{translate: {translate}}}
"""
TRACK = "{keys: [[0, [-1.2, 0, 0]], [1, [1.2, 0, 0]]]}"


@pytest.fixture()
def scene(tmp_path):
    p = tmp_path / "moving.yaml"
    p.write_text(MOVING.format(spp=4, translate=TRACK))
    return p


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_frames_written_match_single_renders(scene, tmp_path):
    out = tmp_path / "f" / "frame_%03d.png"
    r = _run("animate", scene, "--frames", "0:4:2", "-o", out, "-q")
    assert r.exit_code == 0, r.output
    files = sorted(p.name for p in (tmp_path / "f").iterdir())
    assert files == ["frame_000.png", "frame_002.png", "frame_004.png"]
    imgs = [image_io.read_image(tmp_path / "f" / n).rgb for n in files]
    # frame k shows the scene at t = k / fps (fps 4): frame 2 is t = 0.5, sphere centred
    for k, img in zip((0, 2, 4), imgs):
        film = cgrender.render(cgrender.load_scene(scene, time=k / 4), backend="raster")
        np.testing.assert_array_equal(img, image_io.quantize(film.rgb, 8) / np.float32(255))
    assert np.abs(imgs[0] - imgs[2]).max() > 0.2        # the sphere moved


def test_default_frames_span_the_keys(scene, tmp_path):
    sc = cgrender.load_scene(scene)
    assert A.default_frames(sc) == A.FrameRange(0, 4)     # keys 0..1 s at 4 fps
    out = tmp_path / "d" / "%d.exr"
    r = _run("animate", scene, "-o", out, "-q")
    assert r.exit_code == 0, r.output
    assert sorted(os.listdir(tmp_path / "d")) == [f"{k}.exr" for k in range(5)]
    assert image_io.read_image(tmp_path / "d" / "3.exr").encoding == "linear"


def test_resume_skips_frames_already_written(scene, tmp_path):
    out = tmp_path / "r" / "f_%02d.png"
    assert _run("animate", scene, "--frames", "0:3", "-o", out, "-q").exit_code == 0
    paths = [tmp_path / "r" / f"f_{k:02d}.png" for k in range(4)]
    os.utime(paths[0], (1_000_000, 1_000_000))
    paths[2].unlink()
    r = _run("animate", scene, "--frames", "0:3", "-o", out, "--resume")
    assert r.exit_code == 0
    assert "skipped 3 frames" in r.output and "wrote 1 frames" in r.output
    assert os.stat(paths[0]).st_mtime == 1_000_000        # not rewritten
    assert paths[2].is_file()


@pytest.mark.parametrize("args,msg", [
    (["--frames", "5:2"], "before the first"),
    (["--frames", "0:4:0"], "step must be >= 1"),
    (["--frames", "a:b"], "expected A:B"),
    (["--frames", "-1:3"], "expected A:B"),
    (["-o", "out.png"], "frame-number field"),
    (["-o", "out_%04d.jpg"], "must be .png or .exr"),
    (["--shutter", "1.5"], "--shutter"),
    (["--video", "out.avi"], "--video"),
])
def test_user_errors_exit_2(scene, tmp_path, args, msg):
    argv = ["animate", scene, "-o", tmp_path / "x_%d.png", *args]
    r = _run(*argv)
    assert r.exit_code == 2, r.output
    assert msg in r.output
    assert not list(tmp_path.glob("x_*"))               # nothing rendered


def test_gif_has_one_frame_per_rendered_frame(scene, tmp_path):
    gif = tmp_path / "v.gif"
    r = _run("animate", scene, "--frames", "0:4", "-o", tmp_path / "g_%d.png",
             "--video", gif, "-q")
    assert r.exit_code == 0, r.output
    assert image_io.read_video_frame_count(gif) == 5
    from PIL import Image
    with Image.open(gif) as im:
        assert im.info["duration"] == 250                    # 4 fps
        im.seek(2)
        mid = np.asarray(im.convert("RGB"), np.float32) / 255
    png = image_io.read_image(tmp_path / "g_2.png").rgb
    assert np.abs(mid - png).mean() < 0.02                   # palette quantisation only


def test_mp4_video(scene, tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    pytest.importorskip("imageio_ffmpeg")
    mp4 = tmp_path / "v.mp4"
    r = _run("animate", scene, "--frames", "0:3", "-o", tmp_path / "m_%d.png", "--video", mp4, "-q")
    assert r.exit_code == 0, r.output
    reader = imageio.get_reader(str(mp4))
    frames = [f for f in reader]
    reader.close()
    assert len(frames) == 4 and frames[0].shape == (24, 32, 3)


def test_progress_reports_every_frame(scene, tmp_path):
    calls = []
    cgrender.api.animate(scene, str(tmp_path / "p_%d.png"), "0:2",
                         progress=lambda d, t: calls.append((d, t)))
    assert calls == [(1, 3), (2, 3), (3, 3)]


# ---------------------------------------------------------------- motion blur (tracer)

def test_shutter_times_are_stratified_and_deterministic():
    t = A.shutter_times(3, 24.0, 0.5, 8, seed=1)
    np.testing.assert_array_equal(t, A.shutter_times(3, 24.0, 0.5, 8, seed=1))
    u = (t - 3 / 24) / (0.5 / 24) * 8                       # (i + xi)
    assert np.all((u >= np.arange(8)) & (u < np.arange(8) + 1))
    assert not np.array_equal(t, A.shutter_times(3, 24.0, 0.5, 8, seed=2))


def test_no_shutter_leaves_output_identical(scene, tmp_path):
    out = tmp_path / "t_%d.png"
    assert _run("animate", scene, "--frames", "2:2", "--backend", "trace", "-o", out, "-q").exit_code == 0
    static = tmp_path / "static.yaml"
    static.write_text(MOVING.format(spp=4, translate="[0, 0, 0]"))   # t = 0.5 -> x = 0
    assert _run("trace", static, "-o", tmp_path / "s.png", "-q").exit_code == 0
    assert (tmp_path / "t_2.png").read_bytes() == (tmp_path / "s.png").read_bytes()


def test_shutter_on_a_static_scene_changes_nothing(tmp_path):
    p = tmp_path / "static.yaml"
    p.write_text(MOVING.format(spp=4, translate="[0.3, 0, 0]"))
    plain = A.render_frame(p, 0, A.AnimateOptions(backend="trace"))
    blurred = A.render_frame(p, 0, A.AnimateOptions(backend="trace", shutter=1.0))
    np.testing.assert_allclose(blurred.rgb, plain.rgb, atol=2e-6)


def test_blurred_frame_is_the_average_of_sub_frame_renders(tmp_path):
    p = tmp_path / "moving.yaml"
    p.write_text(MOVING.format(spp=16, translate=TRACK))
    opts = A.AnimateOptions(backend="trace", shutter=1.0)
    blurred = A.render_frame(p, 1, opts)
    again = A.render_frame(p, 1, opts)
    np.testing.assert_array_equal(blurred.rgb, again.rgb)          # deterministic
    times = A.shutter_times(1, 4.0, 1.0, 16, seed=0)
    subs = [cgrender.render(cgrender.load_scene(p, time=float(t)), backend="trace").rgb
            for t in times]
    mean = np.mean(subs, axis=0)
    sharp = cgrender.render(cgrender.load_scene(p, time=0.25), backend="trace").rgb
    # same scene states, different sub-pixel sample positions: agree up to edge noise
    assert np.abs(blurred.rgb - mean).mean() < 0.01
    assert np.abs(blurred.rgb - sharp).mean() > 4 * np.abs(blurred.rgb - mean).mean()
    # the sphere sweeps 0.6 units during the shutter: the blurred streak is wider
    row = blurred.rgb[12, :, 0]
    sharp_row = sharp[12, :, 0]
    assert (row > 0.15).sum() > (sharp_row > 0.15).sum()


# ---------------------------------------------------------------- IK sequences, rig controls

ARM = """\
render: {{width: 32, height: 24}}
animation: {{fps: 10}}
camera: {{position: [0, 1, 6], look_at: [0, 1, 0]}}
lights: [{{type: ambient}}]
objects:
  - name: arm
    skeleton:
      joints:
        - {{name: base}}
        - {{name: shoulder, parent: base, offset: [0, 0.2, 0]}}
        - {{name: elbow, parent: shoulder, offset: [0, 1, 0]}}
        - {{name: hand, parent: elbow, offset: [0, 1, 0]}}
      ik: {{end: hand, chain: 2, solver: {solver}, target: {target}}}
"""


def test_ik_sequence_is_continuous_and_farmable(tmp_path):
    p = tmp_path / "arm.yaml"
    p.write_text(ARM.format(solver="ccd",
                            target="{keys: [[0, [1.2, 1.0, 0.2]], [1, [-1.0, 1.5, 0.4]]]}"))
    frames = list(range(11))
    warm, unreachable = A.ik_warm_starts(p, frames)
    assert unreachable == {}
    poses = []
    for k in frames:
        sc = rig.with_warm_start(cgrender.load_scene(p, time=k / 10), warm[k])
        posed = rig.pose(sc.objects[0])
        assert posed.ik[0][1]                                           # reached
        np.testing.assert_allclose(posed.world[3, :3, 3], sc.objects[0].ik[0].target, atol=1e-4)
        if k + 1 in warm:                                               # = the pre-pass state
            np.testing.assert_array_equal(posed.pose, warm[k + 1][0])
        poses.append(posed.pose)
    steps = [math.degrees(float(np.max(Q.angle_between(a, b)))) for a, b in zip(poses, poses[1:])]
    assert max(steps) < 25.0                                            # no flips between frames


def test_unreachable_frames_reported_on_stderr(tmp_path):
    p = tmp_path / "arm.yaml"
    p.write_text(ARM.format(solver="dls",
                            target="{keys: [[0, [1, 1, 0]], [0.4, [4, 1, 0]], [0.8, [1, 1, 0]]]}"))
    proc = _run("animate", p, "--frames", "0:8", "-o", tmp_path / "a_%d.png", "-q")
    assert proc.exit_code == 0, proc.stderr
    # the shoulder is at (0, 0.2, 0), reach 2: target distance > 2 for t in (~0.17, ~0.63)
    dist = [np.linalg.norm(np.array(cgrender.load_scene(p, time=k / 10).objects[0].ik[0].target)
                           - [0, 0.2, 0]) for k in range(9)]
    far = [k for k in range(9) if dist[k] > 2.0]
    assert far == [2, 3, 4, 5, 6]
    assert "IK target of arm/hand out of reach at frames 2-6" in proc.stderr
    # stretched: the chain points at the target, straight, never NaN
    sc = cgrender.load_scene(p, time=0.4)
    posed = rig.pose(sc.objects[0])
    hand, shoulder = posed.world[3, :3, 3], posed.world[1, :3, 3]
    d = np.array(sc.objects[0].ik[0].target) - shoulder
    np.testing.assert_allclose((hand - shoulder) / 2.0, d / np.linalg.norm(d), atol=1e-6)


AIM = """\
camera: {position: [0, 0, 5]}
objects:
  - name: rig
    transform: {translate: [1, 0, 0]}
    skeleton:
      joints:
        - {name: root}
        - {name: neck, parent: root, offset: [0, 1, 0]}
        - {name: head, parent: neck, offset: [0, 0.5, 0], rotation: {axis: [1, 0, 0], degrees: 30}}
        - {name: nose, parent: head, offset: [0, 0, 0.2]}
      poses:
        nod: {neck: {axis: [0, 0, 1], degrees: 90}, head: {axis: [1, 0, 0], degrees: -10}}
      pose: nod
      aim: {joint: head, target: [4, 5, 6], axis: [0, 0, 1]}
"""


def test_pose_library_and_aim_constraint(tmp_path):
    p = tmp_path / "aim.yaml"
    p.write_text(AIM)
    obj = cgrender.load_scene(p).objects[0]
    posed = rig.pose(obj)
    # pose 'nod' turns the neck 90 degrees about z: the head's origin moves to (-0.5, 1, 0)
    np.testing.assert_allclose(posed.world[2, :3, 3], [-0.5, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(posed.pose[1], Q.from_axis_angle([0, 0, 1], math.pi / 2), atol=1e-12)
    # aim: the head's local +z points at the target, given in world space (the rig is at x=1)
    target_local = np.array([3.0, 5.0, 6.0])
    head = posed.world[2]
    aim = head[:3, :3] @ [0, 0, 1]
    want = (target_local - head[:3, 3]) / np.linalg.norm(target_local - head[:3, 3])
    np.testing.assert_allclose(aim, want, atol=1e-12)
    np.testing.assert_allclose(posed.world[3, :3, 3], head[:3, 3] + 0.2 * want, atol=1e-12)


def test_stick_figure_bounds_are_the_posed_joints(tmp_path):
    p = tmp_path / "aim.yaml"
    p.write_text(AIM)
    sc = cgrender.load_scene(p)
    info = cgrender.api.scene_info(sc)
    posed = rig.pose(sc.objects[0])
    joints = posed.world[:, :3, 3] + [1.0, 0.0, 0.0]            # the object's transform
    r = sc.objects[0].joint_radius                             # spheres enclose the bones
    np.testing.assert_allclose(info["bbox"][0], joints.min(axis=0) - r, atol=0.01)
    np.testing.assert_allclose(info["bbox"][1], joints.max(axis=0) + r, atol=0.01)
