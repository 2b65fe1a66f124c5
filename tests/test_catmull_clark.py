"""Catmull-Clark subdivision: the cube by hand and its known limit, counts, invariants,
boundaries, extraordinary points, and Keenan Crane's own subdivision of Spot."""
from pathlib import Path

import numpy as np
import pytest

from cgrender.errors import MeshError
from cgrender.geometry import catmull_clark as cc
from cgrender.geometry import creases
from cgrender.geometry import halfedge as H
from cgrender.geometry.polygon_io import read_obj_polygons
from cgrender.geometry.primitives import plane

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(__file__).resolve().parent / "data"
CUBE_V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
CUBE_Q = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]


def obj(name):
    return read_obj_polygons(ROOT / "assets" / name)


def test_cube_hand_computed():
    v, q = cc.subdivide(CUBE_V, CUBE_Q)
    assert v.shape == (8 + 12 + 6, 3) and q.shape == (24, 4)
    # vertex (1,1,1): F = mean of face points (1,0,0), (0,1,0), (0,0,1) = 1/3 each;
    # R = mean of edge midpoints (1,1,0), (1,0,1), (0,1,1) = 2/3 each; n = 3:
    # (F + 2R + 0 P) / 3 = 5/9
    np.testing.assert_allclose(v[7], [5 / 9, 5 / 9, 5 / 9])
    np.testing.assert_allclose(v[:8], CUBE_V * 5 / 9)
    # edge (6, 7) from (1,1,-1) to (1,1,1) between faces +x and +y: (a + b + f1 + f2)/4
    top = H.build(CUBE_Q)
    e = [tuple(x) for x in top.edges.tolist()].index((6, 7))
    np.testing.assert_allclose(v[8 + e], [0.75, 0.75, 0.0])
    # face points are centroids: face 1 is +x
    np.testing.assert_allclose(v[20 + 1], [1, 0, 0])
    # the quads of face 0 (0, 1, 3, 2): corner 0 gives (0, e(0,1), f0, e(2,0))
    edges = [tuple(x) for x in top.edges.tolist()]
    assert q[0].tolist() == [0, 8 + edges.index((0, 1)), 20, 8 + edges.index((0, 2))]


def test_cube_converges_to_its_known_limit():
    # limit of a cube corner: after one step the corner is (5/9) c with valence 3, edge
    # neighbours (3/4)(c_i + c_j) and diagonal neighbours the face points, so
    # v_inf = (9 (5/9) + 4 (3/2) + 1) / 24 = 1/2 per coordinate; the face centre (valence
    # 4) goes to (16 + 4 * 3 + 20/9) / 36 = 68/81.
    v1, q1 = cc.subdivide(CUBE_V, CUBE_Q)
    lim = cc.limit_positions(v1, q1)
    np.testing.assert_allclose(lim[:8], CUBE_V / 2)
    np.testing.assert_allclose(lim[20 + 1], [68 / 81, 0, 0])
    corner_err, face_err = [], []
    for k in range(1, 8):
        v, _ = cc.subdivide(CUBE_V, CUBE_Q, k)
        corner_err.append(np.abs(v[7] - 0.5).max())
        face_err.append(np.abs(v[21] - [68 / 81, 0, 0]).max())
    # the error shrinks geometrically: by the subdominant eigenvalues 1/6 (valence 3,
    # corner) and 1/4 (regular, face centre)
    np.testing.assert_allclose(np.array(corner_err[1:]) / corner_err[:-1], 1 / 6, rtol=1e-6)
    np.testing.assert_allclose(np.array(face_err[1:]) / face_err[:-1], 0.25, rtol=0.05)
    assert corner_err[-1] < 2e-6 and face_err[-1] < 1e-4


def test_counts_on_mixed_polygons_and_all_quads_after_one_step():
    m = obj("spot_control_mesh.obj")
    top = H.build(m.polygons, len(m.positions))
    v, q = cc.subdivide(m.positions, m.polygons)
    assert len(v) == len(m.positions) + top.n_edges + top.n_faces         # V' = V + E + F
    assert q.shape == (int(m.polygons.sizes.sum()), 4)                      # F' = sum of sizes
    v2, q2 = cc.subdivide(m.positions, m.polygons, 2)
    assert q2.shape == (4 * len(q), 4)
    for vv, qq in ((v, q), (v2, q2)):
        t = H.build(qq, len(vv))
        H.require_manifold(t)
        assert H.is_closed(t) and H.euler_characteristic(t) == 2 and H.is_oriented(t)


def test_array_list_and_polygons_inputs_agree():
    a = cc.subdivide(CUBE_V, np.array(CUBE_Q), 2)
    b = cc.subdivide(CUBE_V, [tuple(f) for f in CUBE_Q], 2)
    c = cc.subdivide(CUBE_V, H.as_polygons(CUBE_Q), 2)
    for x in (b, c):
        np.testing.assert_array_equal(x[0], a[0])
        np.testing.assert_array_equal(x[1], a[1])


def test_matches_keenan_cranes_subdivision_of_spot():
    # assets/spot.obj is the author's own tessellation of his Catmull-Clark control mesh:
    # its 2930 positions are two Catmull-Clark steps of assets/spot_control_mesh.obj
    # (written with 6 significant digits)
    ctrl = obj("spot_control_mesh.obj")
    v, q = cc.subdivide(ctrl.positions, ctrl.polygons, 2)
    ref = obj("spot.obj").positions
    assert v.shape == ref.shape
    d2 = ((v[:, None, :] - ref[None, :, :]) ** 2).sum(-1)
    match = d2.argmin(axis=1)
    assert np.sqrt(d2.min(axis=1)).max() < 1e-5
    assert len(np.unique(match)) == len(ref)                   # a one-to-one correspondence
    quads = read_obj_polygons(SHARED / "spot_quadrangulated.obj").polygons.as_array()
    ours = {tuple(sorted(r)) for r in match[q].tolist()}
    assert ours == {tuple(sorted(r)) for r in quads.tolist()}


def test_extraordinary_points_on_a_triangle_mesh():
    # a regular triangulated torus: every vertex has valence 6 (regular for Loop).  One
    # Catmull-Clark step makes every triangle's face point a valence-3 vertex and leaves
    # the old vertices at valence 6: only the edge points are regular (valence 4).
    m = obj("torus_triangles.obj")
    top = H.build(m.polygons, len(m.positions))
    v, q = cc.subdivide(m.positions, m.polygons)
    val = H.valence(H.build(q, len(v)))
    V, E, F = len(m.positions), top.n_edges, top.n_faces
    assert np.all(val[:V] == 6) and np.all(val[V:V + E] == 4) and np.all(val[V + E:] == 3)
    extraordinary = int((val != 4).sum())
    assert extraordinary == V + F == 96 + 192
    # the quad torus stays regular: no extraordinary point at all
    mq = obj("torus_quads.obj")
    vq, qq = cc.subdivide(mq.positions, mq.polygons, 2)
    assert np.all(H.valence(H.build(qq, len(vq))) == 4)


def bspline_refine_closed(points, levels):
    p = np.asarray(points, float)
    for _ in range(levels):
        prev, nxt = np.roll(p, 1, axis=0), np.roll(p, -1, axis=0)
        p = np.stack([0.75 * p + 0.125 * (prev + nxt), 0.5 * (p + nxt)], 1).reshape(-1, p.shape[1])
    return p


def sorted_rows(a):
    a = np.round(a, 12)
    return a[np.lexsort(a.T[::-1])]


def test_open_grid_boundary_is_the_bspline_of_its_boundary_polygon():
    n = 3
    s = n + 1
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * s + j).ravel()
    quads = np.stack([a, a + 1, a + s + 1, a + s], axis=1)
    rng = np.random.default_rng(7)
    yy, xx = np.meshgrid(np.arange(s), np.arange(s), indexing="ij")
    v = np.stack([xx.ravel(), yy.ravel(), rng.normal(0, 0.2, s * s)], 1).astype(float)
    ring = ([k for k in range(s)] + [r * s + n for r in range(1, s)]
            + [n * s + k for k in range(n - 1, -1, -1)] + [r * s for r in range(n - 1, 0, -1)])
    for level in (1, 2, 3):
        v2, q2 = cc.subdivide(v, quads, level)
        bmask = H.boundary_vertices(H.build(q2, len(v2)))
        expect = bspline_refine_closed(v[ring], level)
        np.testing.assert_allclose(sorted_rows(v2[bmask]), sorted_rows(expect), atol=1e-12)
        np.testing.assert_allclose(v2[ring], expect[:: 2 ** level], atol=1e-12)
    # the B-spline limit of a control point is the same from any level: (p- + 4 p + p+) / 6
    lim = cc.limit_positions(*cc.subdivide(v, quads))
    p = v[ring]
    np.testing.assert_allclose(lim[ring], (np.roll(p, 1, 0) + 4 * p + np.roll(p, -1, 0)) / 6,
                               atol=1e-12)


def test_a_planar_grid_stays_planar_and_affine_invariance():
    m = plane(segments=3)
    v, q = cc.subdivide(m.positions, m.faces, 2)     # triangles work too
    assert np.abs(v[:, 1]).max() == 0.0
    ctrl = obj("spot_control_mesh.obj")
    a = np.array([[1.0, 0.2, 0.0], [-0.3, 1.5, 0.1], [0.2, 0.0, 0.8]])
    t = np.array([0.5, -2.0, 1.0])
    s1, _ = cc.subdivide(ctrl.positions @ a.T + t, ctrl.polygons, 2)
    s2, _ = cc.subdivide(ctrl.positions, ctrl.polygons, 2)
    np.testing.assert_allclose(s1, s2 @ a.T + t, atol=1e-12)


def test_uvs_linear_and_face_varying():
    ctrl = obj("spot_control_mesh.obj")
    v, q = cc.subdivide(ctrl.positions, ctrl.polygons, 2)
    t, tq = cc.subdivide_uvs(ctrl.uvs, ctrl.uv_polygons, 2)
    assert tq.shape == q.shape
    # a uv index is used with one position only in the interior of a uv chart, and a
    # position carries several uvs only on seams: the pairs (position, uv) are consistent
    pairs = np.unique(np.stack([q.ravel(), tq.ravel()], 1), axis=0)
    assert len(np.unique(pairs[:, 1])) == len(pairs)          # each uv has one position
    # first step by hand: face point uv = centroid of the face's corner uvs
    t1, tq1 = cc.subdivide_uvs(ctrl.uvs, ctrl.uv_polygons, 1)
    f0 = ctrl.uv_polygons.face(0)
    np.testing.assert_allclose(t1[tq1[0, 2]], ctrl.uvs[f0].mean(axis=0))
    np.testing.assert_allclose(t1[tq1[0, 1]], ctrl.uvs[f0[:2]].mean(axis=0))
    # per-vertex uvs: same numbering as the positions
    vv, qq = cc.subdivide(CUBE_V, CUBE_Q, 2)
    tt, tqq = cc.subdivide_uvs(CUBE_V[:, :2], CUBE_Q, 2)
    np.testing.assert_array_equal(tqq, qq)
    assert len(tt) == len(vv)


def test_levels_zero_and_errors():
    v, q = cc.subdivide(CUBE_V, CUBE_Q, 0)
    np.testing.assert_array_equal(q, CUBE_Q)
    with pytest.raises(MeshError, match="not every face is a quad"):
        cc.subdivide(np.eye(3), [[0, 1, 2]], 0)
    # non-manifold input is subdivided (made sharp: tests/test_creases.py); bad tags fail
    with pytest.raises(MeshError, match=r"crease \(2, 3\) is not an edge"):
        cc.subdivide(np.zeros((5, 3)), [[0, 1, 2], [1, 0, 3], [0, 1, 4]], 1,
                        creases.make_tags(creases=[(2, 3, 1.0)]))
    with pytest.raises(MeshError, match="uses a vertex more than once"):
        cc.subdivide(np.eye(4, 3), [[0, 1, 2, 1]])
    with pytest.raises(MeshError, match=r"\(n, 3\)"):
        cc.subdivide(np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError):
        cc.subdivide(CUBE_V, CUBE_Q, 1.5)
    with pytest.raises(MeshError, match="all-quad"):
        cc.limit_positions(np.eye(3), [[0, 1, 2]])
