"""Displacement: midpoint subdivision counts and positions, and a sphere displaced by a
constant height rendered with both backends (radius from the Z AOV silhouette)."""
import math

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
