"""Scene-build caches (scene/build.py) and BVH reuse and refit (accel/refit.py).

The caches are keyed by content: a render at another time or from another camera builds
no geometry, while an edited mesh file, a moved object or a changed primitive rebuilds;
the arrays a build returns are the caller's.  A refit BVH encloses every triangle and
returns the same hits as a new build and as brute force.
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from texture_helpers import TEXTURED_SPHERE

import cgrender
from cgrender.accel import build_accel, intersect_rays
from cgrender.accel import refit as R
from cgrender.accel.bvh import _W_CHILD, _W_HI, WIDE, leaf_range
from cgrender.geometry.primitives import icosphere
from cgrender.scene import build as B

SCENE = """
render: {{width: 40, height: 30, background: [0.1, 0.1, 0.1]}}
camera: {{position: [0, 1, 4], look_at: [0, 0.3, 0], fov: 45}}
lights:
  - {{type: point, position: [2, 4, 3], intensity: [20, 20, 20]}}
materials:
  red: {{kd: [0.7, 0.1, 0.1]}}
  blue: {{kd: [0.1, 0.2, 0.7]}}
objects:
  - {{primitive: sphere, radius: 0.5, center: [-0.6, 0.5, 0], material: red}}
  - {{mesh: {mesh}, material: {mat}, transform: {{translate: [0.6, 0.2, 0]}}}}
"""

TETRA = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


@pytest.fixture
def scene_file(tmp_path):
    (tmp_path / "tetra.obj").write_text(TETRA)
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE.format(mesh=tmp_path / "tetra.obj", mat="blue"))
    B.clear_caches()
    return path


def counts():
    return dict(B.BUILD_COUNTS)


def same_mesh(a, b):
    return all(np.array_equal(x, y) for x, y in zip(a.mesh, b.mesh))


def test_camera_or_time_changes_build_no_geometry(scene_file):
    scene = cgrender.load_scene(scene_file)
    first = B.build_arrays(scene)
    c0 = counts()
    moved = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera,
                                                                  position=(1.0, 2.0, 3.0)))
    again = B.build_arrays(moved)
    later = B.build_arrays(cgrender.load_scene(scene_file, time=2.5))   # new IR objects
    assert counts() == c0                   # every object's world mesh came from the cache
    assert same_mesh(first, again) and same_mesh(first, later)
    assert not np.array_equal(first.camera.view, again.camera.view)


def test_cached_build_equals_a_cold_build(scene_file):
    scene = cgrender.load_scene(scene_file)
    warm = B.build_arrays(scene)
    warm = B.build_arrays(scene)
    B.clear_caches()
    c0 = counts()
    cold = B.build_arrays(scene)
    assert counts()["part"] == c0["part"] + 2 and counts()["file"] == c0["file"] + 1
    assert same_mesh(warm, cold)
    for x, y in zip(warm.mesh, cold.mesh):
        assert x.dtype == y.dtype and x.flags.c_contiguous


def test_editing_the_mesh_file_rebuilds(scene_file):
    scene = cgrender.load_scene(scene_file)
    before = B.build_arrays(scene)
    mesh = scene_file.parent / "tetra.obj"
    mesh.write_text(TETRA.replace("v 0 0 1", "v 0 0 2"))
    st = os.stat(mesh)
    os.utime(mesh, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))   # a coarse clock
    c0 = counts()
    after = B.build_arrays(scene)
    assert counts()["file"] == c0["file"] + 1 and counts()["part"] == c0["part"] + 1
    assert not same_mesh(before, after)
    assert after.mesh.positions[:, 2].max() == pytest.approx(2.0)


def test_moving_an_object_or_changing_a_primitive_rebuilds_it(scene_file):
    scene = cgrender.load_scene(scene_file)
    base = B.build_arrays(scene)
    sphere, tetra = scene.objects
    t = tetra.transform.copy()
    t[1, 3] += 1.0
    moved = dataclasses.replace(scene, objects=[sphere, dataclasses.replace(tetra, transform=t)])
    c0 = counts()
    m = B.build_arrays(moved)
    assert counts()["part"] == c0["part"] + 1 and counts()["file"] == c0["file"]   # no re-read
    n_sphere = int(np.sum(base.mesh.object_id == 0))
    v0 = base.mesh.indices[n_sphere:].min()
    assert np.allclose(m.mesh.positions[v0:, 1], base.mesh.positions[v0:, 1] + 1.0)
    bigger = dataclasses.replace(sphere, params={**sphere.params, "radius": 0.7})
    c1 = counts()
    b = B.build_arrays(dataclasses.replace(scene, objects=[bigger, tetra]))
    assert counts()["part"] == c1["part"] + 1
    r = np.linalg.norm(b.mesh.positions[:v0] - np.array([-0.6, 0.5, 0.0]), axis=1)
    assert np.allclose(r, 0.7, atol=1e-5)


def test_changing_a_material_changes_the_materials_not_the_geometry(scene_file):
    scene = cgrender.load_scene(scene_file)
    B.build_arrays(scene)
    scene_file.write_text(SCENE.format(mesh=scene_file.parent / "tetra.obj", mat="red"))
    c0 = counts()
    a = B.build_arrays(cgrender.load_scene(scene_file))
    assert {k: counts()[k] for k in ("part", "file")} == {k: c0[k] for k in ("part", "file")}
    assert a.materials.kd.shape[0] == 1 and np.all(a.mesh.material_id == 0)
    # a material that reads textures is part of the key (the object must have uvs)
    text = scene_file.read_text().replace(
        "red: {kd: [0.7, 0.1, 0.1]}",
        "red: {kd: {type: checker, scale: [4, 4], colors: [[1, 1, 1], [0, 0, 0]]}}")
    scene_file.write_text(text.replace("material: red}", "material: blue}", 1)
                          .replace("material: red}}", "material: red}}"))
    scene = cgrender.load_scene(scene_file)
    scene = dataclasses.replace(scene, objects=[
        dataclasses.replace(scene.objects[0], material=scene.objects[1].material),
        scene.objects[1]])
    c1 = counts()
    with pytest.raises(cgrender.errors.MeshError, match="texture coordinates"):
        B.build_arrays(scene)               # the tetrahedron has no uvs: never served cached
    assert counts()["part"] >= c1["part"] + 1


def test_the_arrays_a_build_returns_are_the_callers(scene_file):
    scene = cgrender.load_scene(scene_file)
    a = B.build_arrays(scene)
    keep = a.mesh.positions.copy()
    a.mesh.positions[:] = 0.0               # writable, and not the cache's memory
    a.mesh.indices[:] = 0
    b = B.build_arrays(scene)
    assert np.array_equal(b.mesh.positions, keep)
    assert b.mesh.indices.max() > 0


def test_the_file_cache_holds_read_only_arrays(scene_file):
    scene = cgrender.load_scene(scene_file)
    B.build_arrays(scene)
    data = B._load_mesh_file(scene.objects[1].path, None)
    with pytest.raises(ValueError):
        data.positions[0, 0] = 5.0


# ---------------------------------------------------------------- BVH refit and reuse

def sphere_mesh(k=3):
    md = icosphere(k)
    return md.positions.astype(np.float32), md.faces.astype(np.int32)


def bent(p, s):
    """A smooth non-rigid deformation (a skinned pose) plus a twist, float32."""
    a = s * p[:, 1:2]
    c, si = np.cos(a), np.sin(a)
    q = np.concatenate([c * p[:, :1] - si * p[:, 2:], p[:, 1:2] * (1 + 0.4 * s),
                        si * p[:, :1] + c * p[:, 2:]], axis=1)
    return (q + 0.2 * s * np.sin(3 * p)).astype(np.float32)


def rays(n=3000, seed=3):
    rng = np.random.default_rng(seed)
    o = rng.uniform(-3, 3, (n, 3))
    d = -o + rng.normal(0, 0.6, o.shape)
    return o, d


def test_refit_over_the_same_positions_reproduces_the_build():
    p, f = sphere_mesh()
    for kind in ("bvh", "bvh-median"):
        a = build_accel(p, f, kind)
        r = R.refit_bvh(a, p, f)
        assert np.array_equal(r.bvh_wide_i, a.bvh_wide_i)
        assert np.array_equal(r.bvh_tris, a.bvh_tris)


def test_refit_boxes_enclose_every_triangle():
    p, f = sphere_mesh()
    a = R.refit_bvh(build_accel(p, f), bent(p, 1.2), f)
    q = bent(p, 1.2)
    w, wi = a.bvh_wide, a.bvh_wide_i
    checked = 0
    for k in range(w.shape[0]):
        for lane in range(WIDE):
            code = wi[k, _W_CHILD + lane]
            lo = np.array([w[k, WIDE * ax + lane] for ax in range(3)])
            hi = np.array([w[k, _W_HI + WIDE * ax + lane] for ax in range(3)])
            if code < 0:
                off, c = leaf_range(code)
                v = q[f[a.bvh_prims[off:off + c]]].reshape(-1, 3)
                assert np.all(lo < v.min(axis=0)) and np.all(v.max(axis=0) < hi)
                checked += c
            elif code > 0:                   # the child's lanes lie inside this lane
                used = wi[code, _W_CHILD:_W_CHILD + WIDE] != 0
                clo = np.array([w[code, WIDE * ax:WIDE * ax + WIDE][used].min()
                                for ax in range(3)])
                chi = np.array([w[code, _W_HI + WIDE * ax:_W_HI + WIDE * ax + WIDE][used].max()
                                for ax in range(3)])
                assert np.all(lo <= clo) and np.all(chi <= hi)
    assert checked == f.shape[0]             # every triangle sits in exactly one leaf slot


def test_refit_bvh_returns_the_hits_of_a_rebuilt_bvh_and_of_brute_force():
    p, f = sphere_mesh()
    base = build_accel(p, f)
    o, d = rays()
    for s in (0.3, 1.5):
        q = bent(p, s)
        refit = intersect_rays(R.refit_bvh(base, q, f), q, f, o, d, 1e-6, np.inf)
        rebuilt = intersect_rays(build_accel(q, f), q, f, o, d, 1e-6, np.inf)
        brute = intersect_rays(build_accel(q, f, "none"), q, f, o, d, 1e-6, np.inf)
        assert 0.3 < np.mean(refit[0] >= 0) < 1.0
        for x, y, z in zip(refit, rebuilt, brute):
            assert np.array_equal(x, y) and np.array_equal(x, z)


def test_refit_refuses_another_structure_or_mesh():
    p, f = sphere_mesh(1)
    with pytest.raises(ValueError):
        R.refit_bvh(build_accel(p, f, "kdtree"), p, f)
    with pytest.raises(ValueError):
        R.refit_bvh(build_accel(p, f), p, f[:-1])


def test_cached_accel_reuses_refits_and_builds(monkeypatch):
    monkeypatch.setattr(R, "CACHE_ENTRIES", 8)
    R.clear_accel_cache()
    p, f = sphere_mesh(2)
    c = dict(R.ACCEL_COUNTS)
    a = R.cached_accel(p, f)
    assert R.cached_accel(p.copy(), f.copy()) is a            # same content: reused
    q = bent(p, 0.8)
    r = R.cached_accel(q, f)                                  # same topology: refit
    g = R.cached_accel(q, f[::-1].copy())                     # other indices: built
    k = R.cached_accel(q, f, "kdtree")                        # KD-trees never refit
    p2 = p.copy()
    R.cached_accel(p2, f)
    p2[0, 0] += 0.5                                            # changed in place: not a hit
    moved = R.cached_accel(p2, f)
    assert {n: R.ACCEL_COUNTS[n] - c[n] for n in c} == {"build": 3, "refit": 2, "hit": 2}
    assert r.kind == a.kind and g.kind == a.kind and k.kind != a.kind
    assert not np.array_equal(moved.bvh_tris, a.bvh_tris)


def test_content_hash_sees_every_bit_and_only_the_bytes():
    # every single-bit flip of every length 0..40 (whole words, lanes and tail) changes it
    for n in range(41):
        x = (np.arange(n, dtype=np.uint8) * 37 + 11).astype(np.uint8)
        h = R.content_hash(x)
        assert R.content_hash(x.copy()) == h
        for i in range(n):
            for bit in range(8):
                y = x.copy()
                y[i] ^= np.uint8(1 << bit)
                assert R.content_hash(y) != h, (n, i, bit)
    # the bytes, not the layout: a strided view hashes like its contiguous copy
    a = np.arange(60, dtype=np.float32).reshape(10, 6)
    assert R.content_hash(a[:, ::2]) == R.content_hash(np.ascontiguousarray(a[:, ::2]))
    # words swapped between lanes change it (lane order is part of the hash)
    w = np.arange(8, dtype=np.uint64)
    assert R.content_hash(w) != R.content_hash(w[[1, 0, 2, 3, 4, 5, 6, 7]])


def test_content_hash_of_big_arrays_takes_the_kernel_and_sees_every_word():
    # from HASH_KERNEL_MIN bytes on, the lane kernel: a flip in each lane and in the tail
    n = R.HASH_KERNEL_MIN + 8 * 3 + 5
    x = (np.arange(n, dtype=np.int64) * 131 % 251).astype(np.uint8)
    h = R.content_hash(x)
    assert len(h[4]) == 5 and R.content_hash(x.copy()) == h      # 5 tail bytes kept
    small = R.content_hash(x[:R.HASH_KERNEL_MIN - 1])
    assert small[4] == b"" and small != R.content_hash(x[:R.HASH_KERNEL_MIN - 2])
    for i in (0, 9, 18, 27, n // 2, n - 6, n - 1):
        y = x.copy()
        y[i] ^= np.uint8(4)
        assert R.content_hash(y) != h, i


def test_traced_frames_of_a_moving_mesh_equal_fresh_builds(scene_file):
    """Two renders through the cache (reuse, then refit) equal renders with it cleared."""
    scene = cgrender.load_scene(scene_file)
    sphere, tetra = scene.objects
    t = tetra.transform.copy()
    t[0, 3] -= 0.3
    other = dataclasses.replace(scene, objects=[sphere, dataclasses.replace(tetra, transform=t)])
    R.clear_accel_cache()
    c = dict(R.ACCEL_COUNTS)
    films = [cgrender.render(s, backend="trace") for s in (scene, scene, other)]
    assert R.ACCEL_COUNTS["refit"] == c["refit"] + 1 and R.ACCEL_COUNTS["hit"] == c["hit"] + 1
    for s, film in zip((scene, other), (films[0], films[2])):
        R.clear_accel_cache()
        assert np.array_equal(cgrender.render(s, backend="trace").rgb, film.rgb)
    assert np.array_equal(films[0].rgb, films[1].rgb)




def test_texture_files_and_atlases_are_reused_until_the_file_changes(tmp_path):
    from cgrender.film.image_io import write_png

    png = tmp_path / "t.png"
    write_png(png, np.full((8, 8, 3), 0.25))
    path = tmp_path / "scene.yaml"
    path.write_text(TEXTURED_SPHERE.format(png=png))
    B.clear_caches()
    a = B.build_arrays(cgrender.load_scene(path))
    c0 = counts()
    b = B.build_arrays(cgrender.load_scene(path, time=1.0))
    assert counts() == c0                   # no decode, no packing, no geometry
    assert all(np.array_equal(x, y) for x, y in zip(a.textures, b.textures)
               if isinstance(x, np.ndarray))
    b.textures.texels[:] = 9.0              # the caller's copy
    assert not np.any(B.build_arrays(cgrender.load_scene(path)).textures.texels == 9.0)
    write_png(png, np.full((8, 8, 3), 0.75))
    st = os.stat(png)
    os.utime(png, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    c1 = counts()
    d = B.build_arrays(cgrender.load_scene(path))
    assert counts()["image"] == c1["image"] + 1 and counts()["textures"] == c1["textures"] + 1
    assert counts()["part"] == c1["part"]   # the sphere did not change
    assert d.textures.texels.max() > a.textures.texels.max()


def test_a_refit_that_fits_badly_is_replaced_by_a_build(monkeypatch):
    monkeypatch.setattr(R, "CACHE_ENTRIES", 8)
    R.clear_accel_cache()
    p, f = sphere_mesh(3)
    a = R.cached_accel(p, f)
    built = R.wide_area_ratio(a.bvh_wide, a.bvh_wide_i)
    assert built > 1.0
    scrambled = p[np.random.default_rng(0).permutation(len(p))]   # same indices, new places
    bad = R.refit_bvh(a, scrambled, f)
    assert R.wide_area_ratio(bad.bvh_wide, bad.bvh_wide_i) > R.REBUILD_RATIO * built
    c = dict(R.ACCEL_COUNTS)
    fresh = R.cached_accel(scrambled, f)
    assert R.ACCEL_COUNTS["build"] == c["build"] + 1 and R.ACCEL_COUNTS["refit"] == c["refit"]
    assert np.array_equal(fresh.bvh_wide_i, build_accel(scrambled, f).bvh_wide_i)


def test_cached_accel_takes_an_empty_mesh():
    p = np.zeros((0, 3), np.float32)
    f = np.zeros((0, 3), np.int32)
    a = R.cached_accel(p, f)
    assert R.cached_accel(p, f) is a and a.bvh_prims.shape == (0,)


@pytest.mark.parametrize("transform", [
    None, "{rotate: {axis: [1, 2, 3], degrees: 40}, scale: [1, 2.5, 0.5], translate: [0.3, 0, 0]}",
    "{matrix: [[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}"])
def test_file_normals_from_the_cleaning_pass_equal_world_space_normals(tmp_path, transform):
    # the cleaning pass's object-space sums, moved by inv(L)^T, are the world-space
    # area-weighted normals (the cross product of a face maps by det(L) L^-T)
    from cgrender.geometry.normals import vertex_normals
    ico = icosphere(2)
    p = ico.positions * (1.0 + 0.2 * np.sin(4 * ico.positions[:, :1]))
    path = tmp_path / "bumpy.obj"
    path.write_text("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in p)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in ico.faces))
    tf = "" if transform is None else f", transform: {transform}"
    text = ("render: {width: 8, height: 8}\ncamera: {position: [0, 0, 4], look_at: [0, 0, 0]}\n"
            "materials: {m: {kd: [0.5, 0.5, 0.5]}}\n"
            f"objects:\n  - {{mesh: {path}, material: m{tf}}}\n")
    (tmp_path / "s.yaml").write_text(text)
    B.clear_caches()
    arrays = B.build_arrays(cgrender.load_scene(str(tmp_path / "s.yaml")))
    world = arrays.mesh.positions.astype(np.float64)
    want = vertex_normals(world, arrays.mesh.indices)
    np.testing.assert_allclose(arrays.mesh.normals, want, rtol=0, atol=2e-6)


def test_float32_world_points_round_as_the_float64_sum_does():
    # p + 0 in float64, then rounded: -0 becomes +0 before the rounding, a tiny negative
    # stays negative until it rounds to -0 (adding 0 after rounding would make it +0)
    p = np.array([[-0.0, 0.0, -1e-50], [1.0 + 2**-30, -3.5, 1e39], [np.nan, -np.inf, 2e-45]])
    with np.errstate(over="ignore"):                    # 1e39 is inf in float32
        got = B._world_points32(p)
        want = (p + 0.0).astype(np.float32)
    assert got.dtype == np.float32 and got.flags.c_contiguous
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))


def test_an_identity_placed_file_mesh_is_made_for_each_build_and_is_the_callers(tmp_path):
    # a file mesh without normals placed by the identity is converted from the file cache
    # for every build (no world mesh is cached), its fresh arrays handed to the caller:
    # they equal a cold build's and changing them changes no later build
    (tmp_path / "tetra.obj").write_text(TETRA)
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE.format(mesh=tmp_path / "tetra.obj", mat="blue")
                    .replace(", transform: {translate: [0.6, 0.2, 0]}", ""))
    B.clear_caches()
    scene = cgrender.load_scene(path)
    assert np.array_equal(scene.objects[1].transform, np.eye(4))
    a = B.build_arrays(scene)
    c0 = counts()
    b = B.build_arrays(cgrender.load_scene(path, time=1.0))
    assert counts() == c0                   # the file came from its cache, nothing was built
    assert same_mesh(a, b)
    keep = [x.copy() for x in a.mesh]
    for x in a.mesh:
        assert x.flags.writeable and x.flags.c_contiguous
        x[...] = 0
    c = B.build_arrays(scene)
    assert all(np.array_equal(x, y) for x, y in zip(c.mesh, keep))
    assert not any(np.shares_memory(x, y) for x, y in zip(b.mesh, c.mesh))
    n_sphere = int(np.sum(c.mesh.object_id == 0))
    v0 = c.mesh.indices[n_sphere:].min()
    data = B._load_mesh_file(scene.objects[1].path, None)
    np.testing.assert_array_equal(c.mesh.positions[v0:], data.positions.astype(np.float32))
    np.testing.assert_array_equal(c.mesh.normals[v0:], data.area_normals.astype(np.float32))


def test_a_cold_binary_ply_build_hands_the_caller_the_loaders_spares(tmp_path, monkeypatch):
    # an identity-placed binary PLY of triangles: the cold build takes the float32 copies
    # load_mesh made on the way (its faces the cleaning pass's copy, the file cache
    # keeping the file's records); a cold and a warm build agree bit for bit, and the
    # arrays of neither share memory with the cache or with each other
    ico = icosphere(3)
    pos = (ico.positions * (1.0 + 0.1 * ico.positions[:, :1])).astype("<f4")
    pos[0, 0] = -0.0
    rec = np.zeros(len(ico.faces), [("n", "u1"), ("v", "<i4", (3,))])
    rec["n"], rec["v"] = 3, ico.faces
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(pos)}\n"
            "property float x\nproperty float y\nproperty float z\n"
            f"element face {len(rec)}\nproperty list uchar int vertex_indices\nend_header\n")
    (tmp_path / "ico.ply").write_bytes(head.encode() + pos.tobytes() + rec.tobytes())
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE.format(mesh=tmp_path / "ico.ply", mat="blue")
                    .replace(", transform: {translate: [0.6, 0.2, 0]}", ""))
    B.clear_caches()
    scene = cgrender.load_scene(path)
    made = []
    convert = B._world_points32
    monkeypatch.setattr(B, "_world_points32", lambda p: made.append(1) or convert(p))
    a = B.build_arrays(scene)
    assert made == []                       # the cold build took the spare positions
    c0 = counts()
    b = B.build_arrays(cgrender.load_scene(path, time=1.0))
    assert counts() == c0 and made == [1]
    for x, y in zip(a.mesh, b.mesh):
        assert x.dtype == y.dtype and x.flags.writeable and x.flags.c_contiguous
        np.testing.assert_array_equal(x.view(np.uint8), y.view(np.uint8))
        assert not np.shares_memory(x, y)
    data = B._load_mesh_file(scene.objects[1].path, None)
    assert not data.faces.flags.writeable
    cached = [x for x in data if isinstance(x, np.ndarray)]
    assert not any(np.shares_memory(x, y) for x in a.mesh for y in cached)
    v0 = int(a.mesh.indices[a.mesh.object_id == 1].min())
    np.testing.assert_array_equal(a.mesh.indices[a.mesh.object_id == 1] - v0, data.faces)
    np.testing.assert_array_equal(a.mesh.positions[v0:], pos + np.float32(0))
