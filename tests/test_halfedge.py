"""Edge / half-edge topology: against brute-force counts, and manifold checks."""
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pytest

from cgrender.errors import MeshError
from cgrender.geometry import halfedge as H
from cgrender.geometry.polygon_io import read_obj_polygons
from cgrender.geometry.primitives import icosphere

ROOT = Path(__file__).resolve().parents[1]
CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
CUBE_Q = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]


def grid(n):
    """An open n x n grid of quads (vertex (i, j) = i (n + 1) + j) and its positions."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    quads = np.stack([a, a + 1, a + n + 2, a + n + 1], axis=1)
    y, x = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    return np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], 1).astype(float), quads


def brute_edges(faces):
    """Edge -> list of faces, from Python sets."""
    out = defaultdict(list)
    for f, face in enumerate(faces):
        for k in range(len(face)):
            a, b = face[k], face[(k + 1) % len(face)]
            out[(min(a, b), max(a, b))].append(f)
    return out


def mixed_faces():
    spot = read_obj_polygons(ROOT / "assets" / "spot_control_mesh.obj")
    p = spot.polygons
    return spot.positions, [p.face(f).tolist() for f in range(p.n_faces)]


# ------------------------------------------------------------------ faces in


def test_as_polygons_accepts_arrays_ragged_lists_and_polygons():
    arr = np.array(CUBE_Q)
    a = H.as_polygons(arr)
    b = H.as_polygons([list(q) for q in CUBE_Q])
    c = H.as_polygons(a)
    for p in (a, b, c):
        assert p.indices.dtype == np.int64 and p.offsets.tolist() == list(range(0, 25, 4))
        np.testing.assert_array_equal(p.indices, arr.ravel())
    r = H.as_polygons([[0, 1, 2], [0, 2, 3, 4], [4, 5, 6, 7, 8]])
    assert r.sizes.tolist() == [3, 4, 5] and r.face(1).tolist() == [0, 2, 3, 4]
    with pytest.raises(ValueError):
        r.as_array()
    assert a.as_array().shape == (6, 4)


@pytest.mark.parametrize("faces,n,match", [
    ([[0, 1]], None, "at least 3 corners"),
    ([[0, 1, 2], [0, 1]], None, "face 1 has 2"),
    ([[0, 1, 5]], 4, r"face 0 has a vertex index outside \[0, 4\)"),
    ([[0, -1, 2]], None, "outside"),
    ([[0, 1, 1]], None, "face 0 uses a vertex more than once"),
    ([[0, 1.5, 2]], None, "integers"),
    ([["a", "b", "c"]], None, "integers"),
    (5, None, "expected an"),
])
def test_as_polygons_rejects_bad_faces(faces, n, match):
    with pytest.raises(MeshError, match=match):
        H.as_polygons(faces, n)


# ------------------------------------------------------------------ topology


@pytest.mark.parametrize("name", ["cube", "spot_control", "icosphere", "grid"])
def test_edges_and_face_counts_match_brute_force(name):
    if name == "cube":
        faces = CUBE_Q
    elif name == "spot_control":
        faces = mixed_faces()[1]
    elif name == "icosphere":
        faces = icosphere(2).faces.tolist()
    else:
        faces = grid(4)[1].tolist()
    top = H.build(faces)
    ref = brute_edges(faces)
    assert top.n_edges == len(ref)
    assert [tuple(e) for e in top.edges.tolist()] == sorted(ref)         # unique, sorted, lo < hi
    np.testing.assert_array_equal(top.edge_face_count, [len(ref[k]) for k in sorted(ref)])
    idx = top.polygons.indices
    # every half-edge's edge has its two end vertices
    ends = np.sort(np.stack([idx, idx[top.next]], 1), axis=1)
    np.testing.assert_array_equal(top.edges[top.corner_edge], ends)
    # the CSR edge -> half-edges lists hold each half-edge once, grouped by edge
    he = top.edge_halfedges
    assert sorted(he.tolist()) == list(range(len(idx)))
    e_of = np.repeat(np.arange(top.n_edges), np.diff(top.edge_offsets))
    np.testing.assert_array_equal(top.corner_edge[he], e_of)
    # next / prev walk each face; twins pair half-edges of the same edge
    np.testing.assert_array_equal(top.prev[top.next], np.arange(len(idx)))
    np.testing.assert_array_equal(top.corner_face[top.next], top.corner_face)
    t = np.flatnonzero(top.twin >= 0)
    np.testing.assert_array_equal(top.twin[top.twin[t]], t)
    np.testing.assert_array_equal(top.corner_edge[top.twin[t]], top.corner_edge[t])
    assert np.all(top.twin[top.edge_face_count[top.corner_edge] != 2] == -1)


def test_valence_rings_and_boundary_of_a_grid():
    pos, quads = grid(3)
    top = H.build(quads)
    ref = brute_edges(quads.tolist())
    nbrs = defaultdict(set)
    for a, b in ref:
        nbrs[a].add(b)
        nbrs[b].add(a)
    offsets, ring = H.vertex_rings(top)
    for v in range(16):
        assert ring[offsets[v]:offsets[v + 1]].tolist() == sorted(nbrs[v])
    np.testing.assert_array_equal(H.valence(top), [len(nbrs[v]) for v in range(16)])
    assert H.boundary_edges(top).sum() == 12
    bv = H.boundary_vertices(top)
    assert bv.sum() == 12 and not bv[5] and not bv[6] and not bv[9] and not bv[10]
    assert H.vertex_face_count(top).tolist()[:4] == [1, 2, 2, 1]
    assert not H.is_closed(top) and H.euler_characteristic(top) == 1


def test_closed_meshes_euler_characteristic():
    assert H.euler_characteristic(H.build(CUBE_Q)) == 2
    assert H.is_closed(H.build(CUBE_Q)) and H.is_oriented(H.build(CUBE_Q))
    torus = read_obj_polygons(ROOT / "assets" / "torus_quads.obj")
    t = H.build(torus.polygons, len(torus.positions))
    assert H.is_closed(t) and H.euler_characteristic(t) == 0
    spot = H.build(mixed_faces()[1])
    assert H.is_closed(spot) and H.euler_characteristic(spot) == 2
    H.require_manifold(spot)


def test_unreferenced_vertices_are_allowed():
    top = H.build([[0, 1, 2]], n_vertices=5)
    assert H.valence(top).tolist() == [2, 2, 2, 0, 0]
    assert H.vertex_fans(top).tolist() == [1, 1, 1, 0, 0]
    assert H.euler_characteristic(top) == 1
    H.require_manifold(top)


# ------------------------------------------------------------------ manifold checks


def test_non_manifold_edge_is_reported():
    faces = [[0, 1, 2], [1, 0, 3], [0, 1, 4]]
    top = H.build(faces)
    assert top.edge_face_count[0] == 3
    with pytest.raises(MeshError, match=r"non-manifold edge \(0, 1\) is shared by 3 faces"):
        H.require_manifold(top)


def test_bowtie_vertex_is_reported():
    # two triangles touching only at vertex 0
    top = H.build([[0, 1, 2], [0, 3, 4]])
    assert H.vertex_fans(top).tolist() == [2, 1, 1, 1, 1]
    with pytest.raises(MeshError, match="non-manifold vertex 0: its faces form 2 separate fans"):
        H.require_manifold(top)


def test_two_closed_fans_at_one_vertex_are_reported():
    # two tetrahedra sharing only vertex 0: every edge has two faces, but vertex 0 has two
    # closed fans, which edge counts alone cannot see
    tet = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    other = np.where(tet == 0, 0, tet + 3)
    top = H.build(np.concatenate([tet, other]))
    assert np.all(top.edge_face_count == 2)
    fans = H.vertex_fans(top)
    assert fans[0] == 2 and np.all(fans[1:] == 1)
    with pytest.raises(MeshError, match="non-manifold vertex 0"):
        H.require_manifold(top)


def test_mobius_strip_is_a_manifold_but_not_oriented():
    n = 6   # a strip of n quads whose ends join with a half twist
    top_row, bottom = list(range(n)), list(range(n, 2 * n))
    quads = [[top_row[i], top_row[i + 1], bottom[i + 1], bottom[i]] for i in range(n - 1)]
    quads.append([top_row[n - 1], bottom[0], top_row[0], bottom[n - 1]])
    top = H.build(quads)
    H.require_manifold(top)
    assert not H.is_oriented(top)
    assert H.boundary_edges(top).sum() == 2 * n        # one boundary loop of length 2n
    assert H.euler_characteristic(top) == 0
    assert np.all(H.vertex_fans(top) == 1)


def test_orientation_flip_does_not_break_fans():
    # a fan of 6 triangles round vertex 0 with one triangle's winding reversed
    ring = [1, 2, 3, 4, 5, 6]
    faces = [[0, ring[i], ring[(i + 1) % 6]] for i in range(6)]
    faces[2] = faces[2][::-1]
    top = H.build(faces)
    assert not H.is_oriented(top)
    assert H.vertex_fans(top)[0] == 1
    H.require_manifold(top)


# ------------------------------------------------------------------ triangulate


def test_fan_triangulation_keeps_winding_and_area():
    pos, faces = mixed_faces()
    polys = H.as_polygons(faces)
    tris = H.triangulate(polys)
    assert len(tris) == int((polys.sizes - 2).sum())
    assert tris[:3].tolist()[:1] == [[faces[0][0], faces[0][1], faces[0][2]]]
    # a planar pentagon: fan triangles cover its area (shoelace formula) with the same sign
    pent = np.array([[0, 0, 0], [2, 0, 0], [3, 1, 0], [1, 3, 0], [-1, 1, 0]], float)
    t = H.triangulate(H.as_polygons([[0, 1, 2, 3, 4]]))
    assert t.tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4]]
    cross = np.cross(pent[t[:, 1]] - pent[t[:, 0]], pent[t[:, 2]] - pent[t[:, 0]])[:, 2] / 2
    x, y = pent[:, 0], pent[:, 1]
    shoelace = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert np.all(cross > 0) and cross.sum() == pytest.approx(shoelace)


def test_face_count_statistics_of_spot_control_mesh():
    _, faces = mixed_faces()
    assert Counter(len(f) for f in faces) == Counter({4: 160, 5: 16, 3: 4})
