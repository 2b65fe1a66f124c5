"""Displacement: midpoint subdivision counts and positions, and a sphere displaced by a
constant height rendered with both backends (radius from the Z AOV silhouette)."""
import math
from pathlib import Path

import numpy as np
import pytest

import cgrender
from cgrender.geometry.displacement import displace, midpoint_subdivide, welded_normals
from cgrender.geometry.primitives import sphere


def test_midpoint_subdivision_of_one_triangle():
    p = np.array([[0.0, 0, 0], [2, 0, 0], [0, 2, 0]])
    n = np.tile([0.0, 0, 1], (3, 1))
    uv = np.array([[0.0, 0], [1, 0], [0, 1]])
    p1, f1, n1, uv1 = midpoint_subdivide(p, [[0, 1, 2]], n, uv, 1)
    assert p1.shape == (6, 3) and f1.shape == (4, 3)
    np.testing.assert_allclose(p1[:3], p)
    assert sorted(map(tuple, p1[3:])) == [(0, 1, 0), (1, 0, 0), (1, 1, 0)]
    # uvs are interpolated like the positions, normals stay unit
    np.testing.assert_allclose(uv1 * 2, p1[:, :2])
    np.testing.assert_allclose(np.linalg.norm(n1, axis=1), 1.0)
    # every child keeps the winding (normal +z) and the areas add up
    e = np.cross(p1[f1[:, 1]] - p1[f1[:, 0]], p1[f1[:, 2]] - p1[f1[:, 0]])
    assert np.all(e[:, 2] > 0)
    assert e[:, 2].sum() / 2 == pytest.approx(2.0)


def test_shared_edges_share_their_midpoint():
    p = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    n = np.tile([0.0, 0, 1], (4, 1))
    for levels, verts in ((1, 4 + 5), (2, 25)):
        p2, f2, _, _ = midpoint_subdivide(p, f, n, np.zeros((4, 2)), levels)
        assert f2.shape[0] == 2 * 4 ** levels
        assert p2.shape[0] == verts
        assert len(np.unique(p2, axis=0)) == verts       # no duplicated midpoints


def test_constant_height_moves_a_sphere_out_by_h_scale():
    s = sphere(1.0, (0, 0, 0), 32)
    h, scale = 0.5, 0.4
    p, f, n, uv = displace(s.positions, s.faces, s.normals, s.uvs,
                           lambda uvs: np.full(len(uvs), h), scale, 2)
    r = np.linalg.norm(p, axis=1)
    assert f.shape[0] == s.faces.shape[0] * 16
    np.testing.assert_allclose(r[:len(s.positions)], 1.0 + h * scale, atol=1e-12)
    # midpoints sit on the chords of the base mesh, moved out by h * scale
    sag = 1.0 - math.cos(math.pi / 32)
    assert r.min() > 1.0 + h * scale - 2 * sag and r.max() <= 1.0 + h * scale + 1e-12
    # recomputed normals point outwards, welded across the uv seam
    assert np.all(np.einsum("ij,ij->i", n, p / r[:, None]) > 0.99)
    np.testing.assert_allclose(welded_normals(p, f), n)


SCENE = """
render: {{width: 96, height: 96, ssaa: 1, spp: 1, mode: cast, shadows: false}}
camera: {{type: orthographic, position: [0, 0, 5], look_at: [0, 0, 0], height: 3}}
lights: [{{type: directional, direction: [0, 0, -1], intensity: [1, 1, 1]}}]
materials:
  m:
    kd: [0.5, 0.5, 0.5]
    {extra}
objects:
  - {{primitive: sphere, radius: 1, segments: 64, material: m}}
"""


def _silhouette_radius(tmp_path, extra, backend):
    path = tmp_path / "disp.yaml"
    path.write_text(SCENE.format(extra=extra))
    film = cgrender.render(cgrender.load_scene(path), backend=backend, aovs=("depth",))
    z = film.aovs["Z"]
    pixel = 3.0 / 96
    covered = np.isfinite(z).sum()
    return math.sqrt(covered / math.pi) * pixel, z


@pytest.mark.parametrize("backend", ["raster", "trace"])
def test_displaced_sphere_silhouette_in_the_z_aov(tmp_path, backend):
    h, scale = 0.5, 0.4
    constant = (f"displacement: {{texture: {{type: checker, colors: [[{h}, {h}, {h}], "
                f"[{h}, {h}, {h}]]}}, scale: {scale}, tessellate: 1}}")
    r_plain, _ = _silhouette_radius(tmp_path, "", backend)
    r_disp, z = _silhouette_radius(tmp_path, constant, backend)
    assert r_plain == pytest.approx(1.0, rel=0.01)
    assert r_disp == pytest.approx(1.0 + h * scale, rel=0.01)
    # the nearest point is at the displaced pole facing the camera: depth 5 - 1.2
    assert np.nanmin(np.where(np.isfinite(z), z, np.nan)) == pytest.approx(5 - 1.2, abs=2e-3)


# ------------------------------------------------------------------ adaptive tessellation

from cgrender.core.transform import look_at, perspective  # noqa: E402
from cgrender.geometry import halfedge as H  # noqa: E402
from cgrender.geometry.displacement import (  # noqa: E402
    _split_triangles,
    _unique_edges,
    adaptive_subdivide,
    edge_pixel_lengths,
)
from cgrender.geometry.primitives import plane  # noqa: E402


def _ground_view(w=96, h=72):
    view, *_ = look_at([0, 1.0, 4.0], [0, 0, -2.0], [0, 1, 0])
    return perspective(50.0, w / h, 0.05, 100.0) @ view, w, h


def test_split_patterns_keep_winding_area_and_share_midpoints():
    p = np.array([[0.0, 0, 0], [2, 0, 0], [0, 2, 0], [0.5, 0, 0]])
    for flags in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1], [1, 1, 1]):
        q = np.concatenate([p[:3], 0.5 * (p[[0, 1, 2]] + p[[1, 2, 0]])])
        mids = np.where(np.array(flags) > 0, [3, 4, 5], -1)[None, :]
        f = _split_triangles(np.array([[0, 1, 2]]), mids, q)
        assert len(f) == 1 + sum(flags)
        e = np.cross(q[f[:, 1]] - q[f[:, 0]], q[f[:, 2]] - q[f[:, 0]])[:, 2]
        assert np.all(e > 0) and e.sum() / 2 == pytest.approx(2.0)
        # every split midpoint is used, no unsplit one is
        used = set(f.ravel().tolist())
        assert used == {0, 1, 2} | {3 + i for i in range(3) if flags[i]}


def test_adaptive_tessellation_is_crack_free_and_meets_the_edge_target():
    s = sphere(1.0, segments=12)
    from cgrender.geometry.subdivision import weld
    w = weld(s.positions, s.faces)
    tris = w.polygons.as_array()
    n = w.positions / np.linalg.norm(w.positions, axis=1, keepdims=True)
    vp, W, Hh = _ground_view()
    vp = vp @ np.array([[1, 0, 0, 0], [0, 1, 0, 0.5], [0, 0, 1, -1.0], [0, 0, 0, 1]])
    p, f, n2, uv = adaptive_subdivide(w.positions, tris, n, np.zeros((len(n), 2)), vp, W, Hh, 3.0)
    top = H.build(f.astype(np.int64), len(p))
    assert H.is_closed(top) and H.is_oriented(top)      # no crack, no T-junction
    H.require_manifold(top)
    edges, _ = _unique_edges(f.astype(np.int64))
    assert edge_pixel_lengths(p, edges, vp, W, Hh).max() <= 3.0
    assert len(f) > 4 * len(tris)


def test_adaptive_spends_triangles_where_the_plane_is_near():
    g = plane((8.0, 16.0), segments=8)
    vp, W, Hh = _ground_view()
    p, f, _, _ = adaptive_subdivide(g.positions, g.faces, g.normals, g.uvs, vp, W, Hh, 2.0,
                                    max_levels=10)
    edges, _ = _unique_edges(f.astype(np.int64))
    L = edge_pixel_lengths(p, edges, vp, W, Hh)
    assert L.max() <= 2.0
    # uniform midpoint subdivision needs as many levels as the nearest edge does
    levels = 0
    q, fq = g.positions, np.asarray(g.faces)
    while True:
        e, _ = _unique_edges(np.asarray(fq, np.int64))
        if edge_pixel_lengths(q, e, vp, W, Hh).max() <= 2.0:
            break
        q, fq, _, _ = midpoint_subdivide(q, fq, np.zeros_like(q), np.zeros((len(q), 2)), 1)
        levels += 1
    assert len(f) < 0.5 * len(fq)
    # far triangles are larger in the world than near ones
    c = p[f].mean(axis=1)
    area = 0.5 * np.linalg.norm(np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]), axis=1)
    near = (c[:, 2] > 1) & (c[:, 2] < 2.5)
    assert np.median(area[c[:, 2] < -5]) > 4 * np.median(area[near])
    # the part behind the camera (z > 4) is off screen: not refined at all
    c0 = np.asarray(g.positions)[np.asarray(g.faces)].mean(axis=1)
    assert np.sum(c[:, 2] > 6.0) == np.sum(c0[:, 2] > 6.0)


ADAPTIVE = """
render: {{width: {w}, height: {h}, ssaa: 1}}
camera: {{position: [0, 1, 4], look_at: [0, 0, -2], fov: 50}}
lights: [{{type: ambient, intensity: [1, 1, 1]}}]
materials:
  m: {{kd: [0.5, 0.5, 0.5], displacement: {{texture: {tex}, scale: 0.05, tessellate: {t}}}}}
objects:
  - {{primitive: plane, size: [8, 16], segments: 8, material: m}}
"""


def _adaptive_scene(tmp_path, t, w=64, h=48):
    from cgrender.scene.loader import load_scene
    p = tmp_path / "a.yaml"
    tex = Path(__file__).resolve().parents[1] / "assets" / "bumps_height.png"
    p.write_text(ADAPTIVE.format(w=w, h=h, tex=tex, t=t))
    return load_scene(p)


def test_tessellate_edge_pixels_key_and_build(tmp_path):
    from cgrender.scene.build import build_arrays
    sc = _adaptive_scene(tmp_path, "{edge_pixels: 2, max_levels: 9}")
    m = sc.objects[0].material
    assert m.displacement_edge_pixels == 2.0 and m.displacement_max_levels == 9
    small = build_arrays(sc).mesh.indices.shape[0]
    big = build_arrays(sc, 128, 96).mesh.indices.shape[0]
    assert 2.5 * small < big < 6 * small        # about 4x the pixels, about 4x the triangles
    top = H.build(build_arrays(sc).mesh.indices.astype(np.int64))
    assert np.all(top.edge_face_count <= 2)


@pytest.mark.parametrize("t,key,match", [
    ("{edge_pixels: 0}", "tessellate.edge_pixels", r"number >= 0.25"),
    ("{max_levels: 3}", "tessellate.edge_pixels", "missing required key 'edge_pixels'"),
    ("{edge_pixels: 2, max_levels: 13}", "tessellate.max_levels", r"\[1, 12\]"),
    ("{edge_pixel: 2}", "tessellate.edge_pixel", "did you mean 'edge_pixels'"),
])
def test_tessellate_edge_pixels_errors(tmp_path, t, key, match):
    from cgrender.errors import SceneError
    with pytest.raises(SceneError, match=match) as info:
        _adaptive_scene(tmp_path, t)
    assert info.value.key.endswith(key)
