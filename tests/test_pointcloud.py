"""Point clouds: PLY / XYZ reading, mesh sampling, splat coverage and depth, the point BVH
against brute force, and the scene keys."""
from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from cgrender.accel.points import brute_point_hit, build_point_bvh, point_hits
from cgrender.backends.raster.splat import splat_points
from cgrender.errors import MeshError, SceneError
from cgrender.geometry import pointcloud as pc
from cgrender.scene import schema as S
from cgrender.scene.build import build_arrays, make_camera
from cgrender.scene.loader import load_scene

RNG = np.random.default_rng(11)


# ------------------------------------------------------------------ files

def test_xyz_with_3_6_and_9_columns(tmp_path):
    f = tmp_path / "a.xyz"
    f.write_text("# comment\n0 0 0\n\n1 2 3\n")
    c = pc.read_points(f)
    np.testing.assert_array_equal(c.positions, [[0, 0, 0], [1, 2, 3]])
    assert c.normals is None and c.colors is None
    f.write_text("0 0 0 0 0 2\n1 1 1 3 0 0\n")
    c = pc.read_points(f)
    np.testing.assert_allclose(c.normals, [[0, 0, 1], [1, 0, 0]])
    f.write_text("0 0 0 0 1 0 255 0 128\n")
    c = pc.read_points(f)
    # 8-bit sRGB decoded to linear: 128 -> ((128/255 + 0.055) / 1.055) ** 2.4
    np.testing.assert_allclose(c.colors, [[1.0, 0.0, ((128 / 255 + 0.055) / 1.055) ** 2.4]])


@pytest.mark.parametrize("text, words", [
    ("0 0 0\n1 2\n", ":2: expected 3, 6 or 9 numbers"),
    ("0 0 0\n1 2 3 0 0 1\n", ":2: expected 3 numbers like the first"),
    ("0 0 zero\n", ":1: not a number: 'zero'"),
    ("# only a comment\n", "holds no points"),
    ("0 0 0 0 0 1 300 0 0\n", "0..255"),
])
def test_xyz_errors_name_the_line(tmp_path, text, words):
    f = tmp_path / "bad.xyz"
    f.write_text(text)
    with pytest.raises(MeshError) as e:
        pc.read_points(f)
    assert words in str(e.value)


def test_ply_round_trip_with_normals_and_colours(tmp_path):
    pos = RNG.normal(size=(50, 3))
    n = RNG.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    col = pc.srgb_to_linear(RNG.integers(0, 256, (50, 3)) / 255.0)
    pc.write_ply_points(tmp_path / "p.ply", pc.PointCloud(pos, n, col))
    c = pc.read_points(tmp_path / "p.ply")
    np.testing.assert_allclose(c.positions, pos, atol=1e-6)
    np.testing.assert_allclose(c.normals, n, atol=1e-6)
    np.testing.assert_allclose(c.colors, col, atol=1e-6)
    pc.write_ply_points(tmp_path / "q.ply", pc.PointCloud(pos, None, None))
    c = pc.read_points(tmp_path / "q.ply")
    assert c.normals is None and c.colors is None


def test_ply_from_trimesh_export(tmp_path):
    import trimesh
    pos = RNG.uniform(size=(20, 3))
    cols = RNG.integers(0, 256, (20, 4)).astype(np.uint8)
    (tmp_path / "t.ply").write_bytes(trimesh.PointCloud(pos, colors=cols).export(file_type="ply"))
    c = pc.read_points(tmp_path / "t.ply")
    np.testing.assert_allclose(c.positions, pos, atol=1e-6)
    np.testing.assert_allclose(c.colors, pc.srgb_to_linear(cols[:, :3] / 255.0), atol=1e-12)


def test_unsupported_and_missing_point_files(tmp_path):
    with pytest.raises(MeshError, match="unsupported format"):
        pc.read_points(tmp_path / "a.obj")
    with pytest.raises(MeshError, match="not found"):
        pc.read_points(tmp_path / "missing.ply")


# ------------------------------------------------------------------ mesh sampling

def test_mesh_sampling_is_area_weighted_on_the_surface_and_deterministic():
    # two triangles in z = 0 with areas 3 : 1
    v = np.array([[0, 0, 0], [3, 0, 0], [0, 2, 0], [5, 0, 0], [6, 0, 0], [5, 2, 0.0]])
    f = np.array([[0, 1, 2], [3, 4, 5]])
    a = pc.sample_mesh(v, f, 20000, seed=4)
    b = pc.sample_mesh(v, f, 20000, seed=4)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not np.array_equal(a.positions, pc.sample_mesh(v, f, 20000, seed=5).positions)
    np.testing.assert_array_equal(a.positions[:, 2], 0.0)
    np.testing.assert_allclose(a.normals, np.tile([0, 0, 1.0], (20000, 1)))
    first = a.positions[:, 0] < 4
    # inside the first triangle: x/3 + y/2 <= 1
    p = a.positions[first]
    assert np.all(p[:, 0] / 3 + p[:, 1] / 2 <= 1 + 1e-12) and np.all(p >= -1e-12)
    frac = first.mean()
    assert abs(frac - 0.75) < 4 * math.sqrt(0.75 * 0.25 / 20000)
    # uniform within the triangle: the mean is the centroid
    np.testing.assert_allclose(p[:, :2].mean(axis=0), [1.0, 2 / 3], atol=0.02)


# ------------------------------------------------------------------ splats

def _camera(kind="perspective", w=200, h=160):
    cam = S.Camera(type=kind, position=(0.0, 0.0, 5.0), look_at=(0.0, 0.0, 0.0), fov=40.0,
                   height=2.0)
    return make_camera(cam, w, h)


def _splat(cam, centers, radii, normals=None, zbuf=None):
    ws, hs = cam.width, cam.height
    zb = np.full((hs, ws), np.inf, np.float32) if zbuf is None else zbuf
    ids = np.zeros((hs, ws), np.int32)
    pid = np.full((hs, ws), -1, np.int32)
    ox = np.zeros((hs, ws), np.float32)
    oy = np.zeros((hs, ws), np.float32)
    normals = np.zeros_like(centers) if normals is None else normals
    splat_points(np.asarray(centers, float), np.asarray(radii, float), np.asarray(normals, float),
                 np.ascontiguousarray(cam.proj @ cam.view), np.ascontiguousarray(cam.view),
                 float(cam.proj[1, 1]), np.asarray(cam.position, float),
                 np.asarray(cam.forward, float), cam.projection == 1, ws, hs, cam.near,
                 cam.far, zb, ids, pid, ox, oy)
    return zb, ids, pid


@pytest.mark.parametrize("kind", ["perspective", "orthographic"])
def test_splat_coverage_is_the_projected_disk_area(kind):
    cam = _camera(kind)
    r = 0.4
    zb, ids, pid = _splat(cam, np.array([[0.1, -0.05, 0.5]]), np.array([r]))
    depth = 5.0 - 0.5
    if kind == "perspective":
        rs = r / (depth * math.tan(math.radians(20))) * cam.height / 2
    else:
        rs = r / 1.0 * cam.height / 2
    covered = (pid == 0).sum()
    assert abs(covered - math.pi * rs * rs) < 2 * math.pi * rs * 0.5 * 0.3
    assert np.all(ids[pid == 0] == -1)
    # the front of the sphere: depth - r at the centre, depth at the rim
    assert zb[pid == 0].min() == pytest.approx(depth - r, abs=1e-3 * r + r * 0.01)
    assert zb[pid == 0].max() <= depth


def test_splats_respect_the_z_buffer_and_orientation():
    cam = _camera()
    zb = np.full((cam.height, cam.width), 3.0, np.float32)     # a wall at depth 3
    _, _, pid = _splat(cam, np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 3.0]]),
                       np.array([0.3, 0.1]), zbuf=zb)
    assert not np.any(pid == 0)          # behind the wall (depth 5)
    assert np.any(pid == 1)              # in front of it (depth 2)
    # an oriented point facing away from the camera is culled, facing it is drawn
    _, _, pid = _splat(cam, np.array([[0.0, 0.0, 0.0]]), np.array([0.3]),
                       normals=np.array([[0.0, 0.0, -1.0]]))
    assert not np.any(pid >= 0)
    _, _, pid = _splat(cam, np.array([[0.0, 0.0, 0.0]]), np.array([0.3]),
                       normals=np.array([[0.0, 0.0, 1.0]]))
    assert np.any(pid == 0)
    # a nearer point wins the overlap
    _, _, pid = _splat(cam, np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 1.0]]), np.array([0.3, 0.3]))
    assert (pid == 1).sum() > (pid == 0).sum() > 0


# ------------------------------------------------------------------ traced points

@pytest.mark.parametrize("oriented", [False, True])
def test_point_bvh_equals_brute_force(oriented):
    n = 20000
    c = RNG.uniform(-1, 1, (n, 3))
    r = RNG.uniform(0.005, 0.03, n)
    normal = RNG.normal(size=(n, 3)) if oriented else np.zeros((0, 3))
    if oriented:
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    bvh = build_point_bvh(c, r)
    m = 400
    o = RNG.uniform(-2, 2, (m, 3))
    o[:, 2] = 3.0
    d = RNG.uniform(-1, 1, (m, 3)) - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    idx, tt = point_hits(bvh.nodes, bvh.nodes_i, bvh.prims, bvh.stack_size, c, r, normal,
                         o, d, 0.0, math.inf)
    hits = 0
    for i in range(m):
        k, t = brute_point_hit(c, r, normal, *o[i], *d[i], 0.0, math.inf)
        assert idx[i] == k and (k < 0 or tt[i] == t), i
        hits += k >= 0
    assert hits > 100


def test_point_scene_builds_world_space_points(tmp_path):
    (tmp_path / "p.xyz").write_text("0 0 0 0 0 1 255 0 0\n1 0 0 0 0 1 0 255 0\n2 0 0 0 0 1 255 0 0\n")
    (tmp_path / "s.yaml").write_text(textwrap.dedent("""\
        camera: {position: [0, 0, 5]}
        materials: {m: {kd: [0.5, 0.5, 0.5], ks: [0.1, 0.1, 0.1]}}
        objects:
          - {primitive: plane, size: [4, 4]}
          - {points: p.xyz, radius: 0.05, material: m,
             transform: {translate: [0, 1, 0], scale: 2, rotate: {axis: [1, 0, 0], degrees: -90}}}
        """))
    a = build_arrays(load_scene(tmp_path / "s.yaml"))
    pt = a.points
    np.testing.assert_allclose(pt.center, [[0, 1, 0], [2, 1, 0], [4, 1, 0]], atol=1e-12)
    np.testing.assert_allclose(pt.radius, 0.05)          # world units: not scaled
    np.testing.assert_allclose(pt.normal, [[0, 1, 0]] * 3, atol=1e-12)
    # two distinct colours -> two derived materials, kd replaced, ks kept
    kd = a.materials.kd[pt.material_id]
    np.testing.assert_allclose(kd, [[1, 0, 0], [0, 1, 0], [1, 0, 0]], atol=1e-6)
    assert pt.material_id[0] == pt.material_id[2] != pt.material_id[1]
    np.testing.assert_allclose(a.materials.ks[pt.material_id], 0.1, atol=1e-7)


@pytest.mark.parametrize("body, where, words", [
    ("- {points: missing.xyz}\n", "objects[0].points", "not found"),
    ("- {points: s.yaml}\n", "objects[0].points", "unsupported point file format"),
    ("- {points: {mesh: m.obj, count: 0}}\n", "objects[0].points.count", "[1, 10000000]"),
    ("- {points: {cont: 3}}\n", "objects[0].points.cont", "unknown key"),
    ("- {points: p.xyz, radius: 0}\n", "objects[0].radius", "> 0"),
    ("- {points: p.xyz, size: 1}\n", "objects[0].size", "unknown key"),
])
def test_point_scene_errors_are_located(tmp_path, body, where, words):
    (tmp_path / "p.xyz").write_text("0 0 0\n")
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "s.yaml").write_text("camera: {position: [0, 0, 5]}\nobjects:\n"
                                     + textwrap.indent(body, "  "))
    with pytest.raises(SceneError) as e:
        load_scene(tmp_path / "s.yaml")
    assert where in str(e.value) and words in str(e.value), str(e.value)
