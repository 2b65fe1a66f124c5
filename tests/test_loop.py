"""Loop subdivision: hand-computed positions, counts, invariants, boundary curve, limit,
and a cross-check against trimesh.remesh.subdivide_loop (same rules: Loop's beta)."""
from pathlib import Path

import numpy as np
import pytest
import trimesh

from cgrender.errors import MeshError
from cgrender.geometry import creases, loop
from cgrender.geometry import halfedge as H
from cgrender.geometry.mesh_io import load_mesh
from cgrender.geometry.polygon_io import read_obj_polygons
from cgrender.geometry.primitives import icosphere, plane
from cgrender.geometry.subdivision import weld

ROOT = Path(__file__).resolve().parents[1]
# corner tetrahedron, every face counter-clockwise from outside
TET_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def torus():
    m = read_obj_polygons(ROOT / "assets" / "torus_triangles.obj")
    return m.positions, m.polygons.as_array()


def spot_welded():
    m = load_mesh(ROOT / "assets" / "spot.obj")
    w = weld(m.positions, m.faces)
    return w.positions, w.polygons.as_array()


def test_beta_values():
    # Loop's beta at the valences where it has closed forms; Warren agrees at 3 and 6
    assert loop.beta(3) == pytest.approx(3 / 16)
    assert loop.beta(6) == pytest.approx(1 / 16)
    assert loop.beta(4) == pytest.approx((5 / 8 - (3 / 8) ** 2) / 4)         # cos(pi/2) = 0
    assert loop.beta([3, 4, 6, 7], "warren").tolist() == pytest.approx(
        [3 / 16, 3 / 32, 1 / 16, 3 / 56])
    assert loop.beta(0) == 0.0
    with pytest.raises(ValueError):
        loop.beta(3, "butterfly")


def test_tetrahedron_hand_computed():
    v, f = loop.subdivide(TET_V, TET_F)
    assert v.shape == (10, 3) and f.shape == (16, 3)
    # old vertices: n = 3, beta = 3/16:  v' = 7/16 v + 3/16 (sum of the other three)
    np.testing.assert_allclose(v[0], [3 / 16, 3 / 16, 3 / 16])
    np.testing.assert_allclose(v[1], [7 / 16, 3 / 16, 3 / 16])
    np.testing.assert_allclose(v[3], [3 / 16, 3 / 16, 7 / 16])
    # edges in (lo, hi) order: (0,1) (0,2) (0,3) (1,2) (1,3) (2,3)
    # edge (0, 1), opposite vertices 2 and 3: 3/8 (v0 + v1) + 1/8 (v2 + v3)
    np.testing.assert_allclose(v[4], [3 / 8, 1 / 8, 1 / 8])
    # edge (1, 2), opposite 0 and 3
    np.testing.assert_allclose(v[7], [3 / 8, 3 / 8, 1 / 8])
    # edge (2, 3), opposite 0 and 1
    np.testing.assert_allclose(v[9], [1 / 8, 3 / 8, 3 / 8])
    # the children of face (0, 2, 1): (0, e02, e01), (e02, 2, e12), (e01, e12, 1), (e02, e12, e01)
    assert f[:4].tolist() == [[0, 5, 4], [5, 2, 7], [4, 7, 1], [5, 7, 4]]


def test_regular_tetrahedron_shrinks_by_a_quarter_and_converges_to_a_fifth():
    v0 = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    f0 = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    v, f = loop.subdivide(v0, f0)
    # sum of the vertices is 0, so v' = 7/16 v - 3/16 v = v/4 and e = (a + b)/4
    np.testing.assert_allclose(v[:4], v0 / 4)
    np.testing.assert_allclose(v[4], (v0[0] + v0[1]) / 4)
    # limit of a valence-3 vertex: chi = 1/(3/(8 beta) + 3) = 1/5: v_inf = 2/5 v - 1/5 v = v/5
    np.testing.assert_allclose(loop.limit_positions(v0, f0)[0], v0[0] / 5)
    errors = [np.linalg.norm(loop.subdivide(v0, f0, k)[0][0] - v0[0] / 5) for k in range(1, 8)]
    ratios = np.array(errors[1:]) / np.array(errors[:-1])
    assert np.all(ratios < 0.5) and errors[-1] < 1e-3


@pytest.mark.parametrize("mesh", ["tet", "icosphere", "torus", "spot", "plane"])
def test_counts_and_topology_are_preserved(mesh):
    if mesh == "tet":
        v, f = TET_V, TET_F
    elif mesh == "icosphere":
        m = icosphere(1)
        v, f = m.positions, m.faces
    elif mesh == "torus":
        v, f = torus()
    elif mesh == "spot":
        v, f = spot_welded()
    else:
        m = plane(segments=3)
        v, f = m.positions, m.faces
    top0 = H.build(f, len(v))
    chi = H.euler_characteristic(top0)
    closed = H.is_closed(top0)
    nb = int(H.boundary_edges(top0).sum())
    for level in (1, 2):
        v2, f2 = loop.subdivide(v, f, level)
        assert f2.shape == (4 ** level * len(f), 3)
        top = H.build(f2, len(v2))
        if level == 1:
            assert len(v2) == len(v) + top0.n_edges                      # V' = V + E
        H.require_manifold(top)
        assert H.is_closed(top) == closed
        assert H.euler_characteristic(top) == chi
        assert H.boundary_edges(top).sum() == nb * 2 ** level
        assert H.is_oriented(top) == H.is_oriented(top0)
        assert np.all(np.isfinite(v2))


@pytest.mark.parametrize("mesh", ["icosphere", "torus", "spot"])
def test_matches_trimesh_subdivide_loop_on_closed_meshes(mesh):
    # trimesh uses the same rules on closed meshes (Loop's beta, 3/8-1/8 edge points) and
    # the same four children per face, so the triangles agree corner by corner
    if mesh == "icosphere":
        m = icosphere(2)
        rng = np.random.default_rng(5)
        v, f = m.positions + rng.normal(0, 0.03, m.positions.shape), m.faces
    elif mesh == "torus":
        v, f = torus()
    else:
        v, f = spot_welded()
    ours_v, ours_f = loop.subdivide(v, f, 2)
    tv, tf = trimesh.remesh.subdivide_loop(v, f, iterations=2)
    np.testing.assert_allclose(ours_v[ours_f], tv[tf], rtol=0, atol=1e-12)


def test_warren_weights_differ_only_at_irregular_vertices():
    v, f = torus()                                   # every vertex has valence 6
    np.testing.assert_allclose(loop.subdivide(v, f, weights="warren")[0], loop.subdivide(v, f)[0])
    m = icosphere(1)                                 # 12 vertices of valence 5
    a = loop.subdivide(m.positions, m.faces)[0]
    b = loop.subdivide(m.positions, m.faces, weights="warren")[0]
    val = H.valence(H.build(m.faces))
    moved = np.linalg.norm(a - b, axis=1) > 1e-12
    assert set(np.flatnonzero(moved)) == set(np.flatnonzero(val == 5))


def test_affine_invariance():
    v, f = torus()
    a = np.array([[1.0, 0.3, -0.2], [0.1, 2.0, 0.4], [0.0, -0.5, 0.7]])
    t = np.array([3.0, -1.0, 2.0])
    s1, _ = loop.subdivide(v @ a.T + t, f, 2)
    s2, _ = loop.subdivide(v, f, 2)
    np.testing.assert_allclose(s1, s2 @ a.T + t, atol=1e-12)


def bspline_refine_closed(points, levels):
    """Uniform cubic B-spline subdivision of a closed polygon (Chaikin-like 1-3-1 / 1-1 masks)."""
    p = np.asarray(points, float)
    for _ in range(levels):
        prev, nxt = np.roll(p, 1, axis=0), np.roll(p, -1, axis=0)
        even = 0.75 * p + 0.125 * (prev + nxt)
        odd = 0.5 * (p + nxt)
        p = np.stack([even, odd], axis=1).reshape(-1, p.shape[1])
    return p


def sorted_rows(a):
    a = np.round(a, 12)
    return a[np.lexsort(a.T[::-1])]


def boundary_loop(n):
    """Vertex indices of the boundary of plane(segments=n), in order round the square."""
    s = n + 1
    bottom = [i for i in range(s)]
    right = [j * s + n for j in range(1, s)]
    top = [n * s + i for i in range(n - 1, -1, -1)]
    left = [j * s for j in range(n - 1, 0, -1)]
    return bottom + right + top + left


def test_boundary_follows_the_cubic_bspline_of_the_boundary_polygon():
    n = 4
    m = plane(segments=n)
    rng = np.random.default_rng(1)
    v = m.positions + rng.normal(0, 0.05, m.positions.shape)      # a bumpy open sheet
    loop_idx = boundary_loop(n)
    for level in (1, 2, 3):
        v2, f2 = loop.subdivide(v, m.faces, level)
        bmask = H.boundary_vertices(H.build(f2, len(v2)))
        expect = bspline_refine_closed(v[loop_idx], level)
        np.testing.assert_allclose(sorted_rows(v2[bmask]), sorted_rows(expect), atol=1e-12)
        # old boundary vertices keep their indices and follow the curve rule
        np.testing.assert_allclose(v2[loop_idx], expect[:: 2 ** level], atol=1e-12)
    # the interior does not reach the boundary: moving an interior vertex changes nothing there
    w = v.copy()
    w[(n + 1) + 1] += (0.0, 1.0, 0.0)
    a, f2 = loop.subdivide(v, m.faces, 2)
    b, _ = loop.subdivide(w, m.faces, 2)
    bmask = H.boundary_vertices(H.build(f2, len(a)))
    np.testing.assert_array_equal(a[bmask], b[bmask])
    # limit of an old boundary vertex: (b1 + 4 v + b2) / 6
    lim = loop.limit_positions(v, m.faces)
    p = v[loop_idx]
    np.testing.assert_allclose(lim[loop_idx], (np.roll(p, 1, 0) + 4 * p + np.roll(p, -1, 0)) / 6)


def test_repeated_subdivision_converges_to_the_limit_positions():
    v, f = torus()
    lim = loop.limit_positions(v, f)
    errs = []
    for k in range(1, 6):
        vk, _ = loop.subdivide(v, f, k)
        errs.append(np.abs(vk[:len(v)] - lim).max())
    ratios = np.array(errs[1:]) / np.array(errs[:-1])
    # the subdominant eigenvalue of the regular Loop scheme is 1/4 for the vertex error
    assert np.all(ratios < 0.3) and errs[-1] < 1e-3
    # successive levels move less and less (the sequence is Cauchy)
    d = [np.abs(loop.subdivide(v, f, k + 1)[0][:len(v)] - loop.subdivide(v, f, k)[0][:len(v)]).max()
         for k in range(1, 4)]
    assert d[1] < 0.3 * d[0] and d[2] < 0.3 * d[1]


def test_uvs_are_refined_linearly_and_per_vertex_uvs_stay_per_vertex():
    v, f = TET_V, TET_F
    uv = v[:, :2].copy()
    sv, sf = loop.subdivide(v, f, 2)
    t, tf = loop.subdivide_uvs(uv, f, 2)
    np.testing.assert_array_equal(tf, sf)           # same topology -> same numbering
    assert len(t) == len(sv)
    _, f1 = loop.subdivide(v, f, 1)
    t1, _ = loop.subdivide_uvs(uv, f, 1)
    np.testing.assert_allclose(t1[4], (uv[0] + uv[1]) / 2)         # midpoint of edge (0, 1)
    np.testing.assert_allclose(t1[:4], uv)


def test_face_varying_uvs_keep_a_seam():
    # two triangles sharing edge (0, 2) geometrically, but with separate uvs on each side
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0, 0], [1, 0], [1, 1], [5, 5], [6, 6], [5, 6]], float)
    uvf = np.array([[0, 1, 2], [3, 4, 5]])          # no shared uv index: a seam on (0, 2)
    sv, sf = loop.subdivide(v, f)
    t, tf = loop.subdivide_uvs(uv, uvf)
    assert tf.shape == sf.shape and len(t) == 6 + 6   # 6 uv edges, none shared
    # the child at corner 0 of face 1 starts at uv 3 on its own side of the seam
    assert tf[4, 0] == 3
    np.testing.assert_allclose(t[tf[4]], [[5, 5], [5.5, 5.5], [5, 5.5]])
    np.testing.assert_allclose(t[tf[0]], [[0, 0], [0.5, 0], [0.5, 0.5]])


def test_levels_zero_and_errors():
    v, f = loop.subdivide(TET_V, TET_F, 0)
    np.testing.assert_array_equal(v, TET_V)
    np.testing.assert_array_equal(f, TET_F)
    with pytest.raises(MeshError, match="needs triangles; face 0 has 4"):
        loop.subdivide(np.zeros((4, 3)), [[0, 1, 2, 3]])
    # non-manifold input is subdivided (made sharp: tests/test_creases.py); bad tags fail
    with pytest.raises(MeshError, match=r"crease \(2, 3\) is not an edge"):
        loop.subdivide(np.zeros((5, 3)), [[0, 1, 2], [1, 0, 3], [0, 1, 4]], 1,
                        creases.make_tags(creases=[(2, 3, 1.0)]))
    with pytest.raises(MeshError, match="NaN"):
        loop.subdivide(np.full((3, 3), np.nan), [[0, 1, 2]])
    with pytest.raises(MeshError, match="outside"):
        loop.subdivide(TET_V, [[0, 1, 7]])
    with pytest.raises(ValueError):
        loop.subdivide(TET_V, TET_F, -1)
    with pytest.raises(ValueError):
        loop.subdivide(TET_V, TET_F, weights="nope")


def test_unreferenced_vertices_stay_put():
    v = np.concatenate([TET_V, [[9.0, 9.0, 9.0]]])
    v2, f2 = loop.subdivide(v, TET_F)
    np.testing.assert_array_equal(v2[4], [9, 9, 9])
    assert len(v2) == 5 + 6 and f2.max() == 10
