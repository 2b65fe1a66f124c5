"""Primitives: closed, outward, non-degenerate, analytic normals and uvs, exact counts."""
import math
from collections import Counter

import numpy as np
import pytest

from cgrender.geometry.mesh_io import MeshData
from cgrender.geometry.normals import face_normals
from cgrender.geometry.primitives import (
    box,
    cylinder,
    icosphere,
    plane,
    sphere,
    triangle_mesh_from_params,
)

CENTER = (0.3, -1.2, 2.5)


def signed_volume(m) -> float:
    """Divergence theorem: V = sum over faces of p0 . (p1 x p2) / 6 (positive if outward)."""
    p = m.positions[m.faces]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def welded_faces(m, decimals=9):
    """Faces re-indexed after merging vertices at the same (rounded) position."""
    key = np.round(m.positions, decimals)
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    return inverse.reshape(-1)[m.faces]


def assert_closed_and_consistent(m):
    """Geometrically watertight: after welding by position every undirected edge is used by
    exactly two faces, and every directed edge exactly once (consistent orientation)."""
    f = welded_faces(m)
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    counts = Counter(map(tuple, directed))
    assert max(counts.values()) == 1, "a directed edge is used twice: inconsistent winding"
    undirected = Counter(map(tuple, np.sort(directed, axis=1)))
    assert set(undirected.values()) == {2}, "an edge is not shared by exactly two faces"


def assert_well_formed(m, n=None, faces=None):
    assert isinstance(m, MeshData)
    assert m.positions.dtype == np.float64 and m.positions.shape[1] == 3
    assert m.faces.dtype == np.int32 and m.faces.shape[1] == 3
    assert m.normals.shape == m.positions.shape and m.normals.dtype == np.float64
    assert m.uvs.shape == (len(m.positions), 2) and m.uvs.dtype == np.float64
    assert m.warnings == []
    for a in (m.positions, m.faces, m.normals, m.uvs):
        assert a.flags.c_contiguous
    assert m.faces.min() >= 0 and m.faces.max() < len(m.positions)
    if n is not None:
        assert len(m.positions) == n
    if faces is not None:
        assert len(m.faces) == faces
    # every vertex is used
    assert len(np.unique(m.faces)) == len(m.positions)
    # no degenerate faces
    assert np.all(m.faces[:, 0] != m.faces[:, 1]) and np.all(m.faces[:, 1] != m.faces[:, 2])
    assert np.all(m.faces[:, 2] != m.faces[:, 0])
    fn, area = face_normals(m.positions, m.faces)
    scale = np.ptp(m.positions, axis=0).max()
    assert area.min() > 1e-8 * scale**2
    # unit vertex normals that agree with the winding of every face they touch
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-12)
    agree = np.einsum("ijk,ik->ij", m.normals[m.faces], fn)
    assert agree.min() > 0.0
    assert np.all(np.isfinite(m.uvs)) and m.uvs.min() >= 0.0 and m.uvs.max() <= 1.0


# --------------------------------------------------------------------------- sphere


@pytest.mark.parametrize("segments", [3, 4, 5, 8, 48])
def test_sphere_counts_closed_outward(segments):
    nlat = max(segments // 2, 2)
    m = sphere(2.0, CENTER, segments)
    assert_well_formed(m, n=2 * segments + (nlat - 1) * (segments + 1),
                       faces=2 * segments * (nlat - 1))
    assert_closed_and_consistent(m)
    assert signed_volume(m) > 0


def test_sphere_positions_normals_analytic():
    r, c = 1.7, np.array(CENTER)
    m = sphere(r, c, 16)
    np.testing.assert_allclose(np.linalg.norm(m.positions - c, axis=1), r, rtol=1e-12)
    np.testing.assert_allclose(m.normals, (m.positions - c) / r, atol=1e-12)


def test_sphere_volume_and_area_converge():
    r = 1.3
    exact = 4.0 / 3.0 * math.pi * r**3
    errors = []
    for seg in (8, 16, 32, 64, 128):
        m = sphere(r, CENTER, seg)
        v = signed_volume(m)
        assert v < exact  # an inscribed polyhedron
        errors.append(exact - v)
    assert errors[-1] / exact < 1.1e-3   # 1.004e-3 at 128 segments
    # second-order convergence: error shrinks ~4x per doubling
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios > 3.5)
    _, area = face_normals(m.positions, m.faces)
    assert area.sum() == pytest.approx(4 * math.pi * r**2, rel=1e-3)


def test_sphere_uvs():
    seg = 12
    m = sphere(1.0, (0, 0, 0), seg)
    d = m.normals
    u, v = m.uvs[:, 0], m.uvs[:, 1]
    # v from the latitude: 0 at the south pole, 1 at the north
    np.testing.assert_allclose(v, np.arcsin(np.clip(d[:, 1], -1, 1)) / math.pi + 0.5, atol=1e-12)
    assert v[np.argmin(d[:, 1])] == 0.0 and v[np.argmax(d[:, 1])] == 1.0
    # u from the longitude about +y from -z (poles excluded)
    ring = np.abs(d[:, 1]) < 1 - 1e-9
    phi = np.arctan2(-d[ring, 0], -d[ring, 2])
    uu = u[ring]
    np.testing.assert_allclose(np.exp(1j * phi), np.exp(2j * math.pi * uu), atol=1e-12)
    # the seam is duplicated: u = 0 and u = 1 both present at the same points
    s0 = m.positions[ring][uu == 0.0]
    s1 = m.positions[ring][uu == 1.0]
    assert len(s0) == len(s1) == seg // 2 - 1
    np.testing.assert_allclose(s0, s1, atol=1e-12)
    # u = 0.5 faces +z (the default camera), u grows towards +x seen from there
    front = ring & (np.abs(u - 0.5) < 1e-12) & (np.abs(d[:, 1]) < 0.3)
    assert np.all(d[front, 2] > 0.9)
    # within a triangle uvs do not wrap (continuous parametrisation)
    fu = m.uvs[m.faces]
    assert np.ptp(fu[..., 0], axis=1).max() <= 1.0 / seg + 1e-12


def test_sphere_uv_orientation_matches_winding():
    # (du, dv) of each triangle is counter-clockwise too: texture not mirrored
    m = sphere(1.0, (0, 0, 0), 16)
    t = m.uvs[m.faces]
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0)


def test_sphere_rejects_bad_parameters():
    with pytest.raises(ValueError):
        sphere(segments=2)
    with pytest.raises(ValueError):
        sphere(radius=0.0)


# --------------------------------------------------------------------------- box


def test_box():
    size = (2.0, 3.0, 0.5)
    m = box(size, CENTER)
    assert_well_formed(m, n=24, faces=12)
    assert_closed_and_consistent(m)
    assert signed_volume(m) == pytest.approx(2.0 * 3.0 * 0.5, rel=1e-14)
    np.testing.assert_allclose(m.positions.min(0), np.array(CENTER) - np.array(size) / 2)
    np.testing.assert_allclose(m.positions.max(0), np.array(CENTER) + np.array(size) / 2)
    # flat per-face normals: each face's 4 vertices share the face normal
    fn, area = face_normals(m.positions, m.faces)
    np.testing.assert_allclose(m.normals[m.faces], np.repeat(fn[:, None], 3, axis=1), atol=1e-15)
    np.testing.assert_allclose(sorted(area), sorted([0.75] * 4 + [0.5] * 4 + [3.0] * 4))
    # each face's uvs span the unit square
    for k in range(6):
        uv = m.uvs[4 * k:4 * k + 4]
        np.testing.assert_array_equal(uv, [[0, 0], [1, 0], [1, 1], [0, 1]])
    t = m.uvs[m.faces]
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0)


def test_box_side_textures_upright():
    m = box()
    for k in (0, 1, 4, 5):               # +x, -x, +z, -z: v grows with y
        p, uv = m.positions[4 * k:4 * k + 4], m.uvs[4 * k:4 * k + 4]
        np.testing.assert_allclose(p[:, 1], uv[:, 1] - 0.5)


# --------------------------------------------------------------------------- plane


@pytest.mark.parametrize("segments", [1, 2, 5])
def test_plane(segments):
    m = plane((4.0, 2.0), CENTER, segments)
    assert_well_formed(m, n=(segments + 1) ** 2, faces=2 * segments**2)
    np.testing.assert_allclose(m.positions[:, 1], CENTER[1])
    np.testing.assert_array_equal(m.normals, np.tile([0.0, 1.0, 0.0], (len(m.positions), 1)))
    fn, area = face_normals(m.positions, m.faces)
    np.testing.assert_allclose(fn, np.tile([0, 1, 0], (len(fn), 1)), atol=1e-15)  # CCW from +y
    assert area.sum() == pytest.approx(8.0)
    # u along +x, v along -z, both spanning [0, 1]
    c = np.array(CENTER)
    np.testing.assert_allclose(m.uvs[:, 0], (m.positions[:, 0] - c[0]) / 4.0 + 0.5, atol=1e-15)
    np.testing.assert_allclose(m.uvs[:, 1], 0.5 - (m.positions[:, 2] - c[2]) / 2.0, atol=1e-15)
    assert m.uvs.min() == 0.0 and m.uvs.max() == 1.0
    # open surface: the boundary has 4 * segments edges used once
    f = m.faces
    e = Counter(map(tuple, np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), 1)))
    assert sum(1 for v in e.values() if v == 1) == 4 * segments
    assert set(e.values()) <= {1, 2}


def test_plane_rejects_bad_size():
    with pytest.raises(ValueError):
        plane((1.0, 1.0, 1.0))
    with pytest.raises(ValueError):
        plane(segments=0)


# --------------------------------------------------------------------------- cylinder


@pytest.mark.parametrize("segments", [3, 7, 48])
def test_cylinder_closed(segments):
    r, h = 0.8, 2.5
    m = cylinder(r, h, CENTER, segments, caps=True)
    assert_well_formed(m, n=2 * (segments + 1) + 2 * (segments + 1), faces=4 * segments)
    assert_closed_and_consistent(m)
    exact_poly = 0.5 * segments * r * r * math.sin(2 * math.pi / segments) * h
    assert signed_volume(m) == pytest.approx(exact_poly, rel=1e-12)
    c = np.array(CENTER)
    np.testing.assert_allclose(m.positions[:, 1].min(), c[1] - h / 2)
    np.testing.assert_allclose(m.positions[:, 1].max(), c[1] + h / 2)


def test_cylinder_normals_side_smooth_caps_flat():
    r, h, seg = 0.5, 1.0, 16
    c = np.array(CENTER)
    m = cylinder(r, h, c, seg, caps=True)
    side = slice(0, 2 * (seg + 1))
    radial = (m.positions[side] - c) * [1, 0, 1] / r
    np.testing.assert_allclose(m.normals[side], radial, atol=1e-12)
    top = slice(2 * (seg + 1), 3 * (seg + 1))
    bottom = slice(3 * (seg + 1), 4 * (seg + 1))
    np.testing.assert_array_equal(m.normals[top], np.tile([0, 1.0, 0], (seg + 1, 1)))
    np.testing.assert_array_equal(m.normals[bottom], np.tile([0, -1.0, 0], (seg + 1, 1)))
    np.testing.assert_allclose(m.positions[top, 1], c[1] + h / 2)
    np.testing.assert_allclose(m.positions[bottom, 1], c[1] - h / 2)


def test_cylinder_without_caps_is_an_open_tube():
    seg = 10
    m = cylinder(0.5, 1.0, (0, 0, 0), seg, caps=False)
    assert_well_formed(m, n=2 * (seg + 1), faces=2 * seg)
    f = welded_faces(m)
    e = Counter(map(tuple, np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), 1)))
    assert sum(1 for v in e.values() if v == 1) == 2 * seg   # two rim loops
    # outward: normals point away from the axis at face centroids
    fn, _ = face_normals(m.positions, m.faces)
    cen = m.positions[m.faces].mean(1) * [1, 0, 1]
    assert np.all(np.einsum("ij,ij->i", fn, cen) > 0)


# --------------------------------------------------------------------------- icosphere


@pytest.mark.parametrize("k", [0, 1, 2, 4])
def test_icosphere_counts_manifold_outward(k):
    r = 2.0
    m = icosphere(k, r, CENTER)
    assert_well_formed(m, n=10 * 4**k + 2, faces=20 * 4**k)
    np.testing.assert_allclose(np.linalg.norm(m.positions - CENTER, axis=1), r, rtol=1e-12)
    np.testing.assert_allclose(m.normals, (m.positions - CENTER) / r, atol=1e-12)
    # closed 2-manifold by vertex index (no welding needed), consistently oriented
    f = m.faces
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]).astype(np.int64)
    keys = directed[:, 0] * len(m.positions) + directed[:, 1]
    assert len(np.unique(keys)) == len(keys)
    rev = directed[:, 1] * len(m.positions) + directed[:, 0]
    assert np.array_equal(np.sort(keys), np.sort(rev))     # every edge has its twin
    # Euler characteristic of a sphere
    assert len(m.positions) - len(keys) // 2 + len(f) == 2
    assert 0 < signed_volume(m) < 4 / 3 * math.pi * r**3


def test_icosphere_volume_converges():
    v = [signed_volume(icosphere(k)) for k in range(1, 6)]
    assert 4 / 3 * math.pi - v[-1] < 2.5e-3   # 2.27e-3 at k = 5
    assert all(a < b for a, b in zip(v, v[1:]))


def test_icosphere_k8_counts():
    m = icosphere(8)
    assert m.faces.shape == (20 * 4**8, 3) == (1310720, 3)
    assert len(m.positions) == 10 * 4**8 + 2
    assert np.abs(np.linalg.norm(m.positions, axis=1) - 1.0).max() < 1e-12


def test_icosphere_uvs_in_range():
    m = icosphere(2)
    assert m.uvs.min() >= 0.0 and m.uvs.max() <= 1.0


# --------------------------------------------------------------------------- dispatch


def test_dispatcher_matches_direct_calls():
    cases = [
        ("sphere", {"radius": 2.0, "center": CENTER, "segments": 10}, sphere(2.0, CENTER, 10)),
        ("box", {"size": (1, 2, 3), "center": CENTER}, box((1, 2, 3), CENTER)),
        ("plane", {"size": (2, 3), "center": CENTER, "segments": 3}, plane((2, 3), CENTER, 3)),
        ("cylinder", {"radius": 1.0, "height": 2.0, "center": CENTER, "segments": 9, "caps": False},
         cylinder(1.0, 2.0, CENTER, 9, False)),
        ("icosphere", {"subdivisions": 2, "radius": 1.5, "center": CENTER}, icosphere(2, 1.5, CENTER)),
    ]
    for kind, params, direct in cases:
        m = triangle_mesh_from_params(kind, params)
        for a, b in zip(m[:4], direct[:4]):
            np.testing.assert_array_equal(a, b)


def test_dispatcher_defaults_and_errors():
    m = triangle_mesh_from_params("sphere", {})
    assert len(m.faces) == 2 * 48 * 23
    with pytest.raises(ValueError, match="unknown primitive"):
        triangle_mesh_from_params("torus", {})
    with pytest.raises(ValueError, match="unknown parameters"):
        triangle_mesh_from_params("box", {"radius": 1.0})
