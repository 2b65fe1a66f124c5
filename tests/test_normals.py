"""Face and vertex normals: closed forms, area weighting, fallbacks (speed: benchmarks/bench_setup.py)."""

import numpy as np
import pytest

from cgrender.geometry.normals import FALLBACK_NORMAL, face_cross, face_normals, vertex_normals
from cgrender.geometry.primitives import icosphere


def test_face_normal_ccw_is_front():
    p = np.array([[0, 0, 0], [2, 0, 0], [0, 3, 0]], dtype=float)
    n, a = face_normals(p, np.array([[0, 1, 2]]))
    np.testing.assert_allclose(n, [[0, 0, 1]])
    np.testing.assert_allclose(a, [3.0])
    n, a = face_normals(p, np.array([[0, 2, 1]]))       # clockwise: points the other way
    np.testing.assert_allclose(n, [[0, 0, -1]])
    np.testing.assert_allclose(face_cross(p, np.array([[0, 1, 2]])), [[0, 0, 6]])


def test_face_normals_random_against_brute_force():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(50, 3))
    f = rng.integers(0, 50, size=(200, 3))
    n, a = face_normals(p, f)
    for (i, j, k), ni, ai in zip(f, n, a):
        c = np.cross(p[j] - p[i], p[k] - p[i])
        assert ai == pytest.approx(np.linalg.norm(c) / 2, abs=1e-12)
        if np.linalg.norm(c) > 0:
            np.testing.assert_allclose(ni, c / np.linalg.norm(c), atol=1e-12)


def test_zero_area_face_gets_zero_normal_and_area():
    p = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], dtype=float)
    n, a = face_normals(p, np.array([[0, 1, 2]]))
    np.testing.assert_array_equal(n, [[0, 0, 0]])
    np.testing.assert_array_equal(a, [0.0])


def test_vertex_normals_area_weighted():
    # vertex 0 is shared by a big triangle in the z = 0 plane (normal +z, area 8) and a
    # small one in the x = 0 plane (normal +x, area 0.5)
    p = np.array([
        [0, 0, 0],
        [4, 0, 0], [0, 4, 0],           # big: (0,1,2) -> +z
        [0, 1, 0], [0, 0, 1],           # small: (0,3,4) -> +x
    ], dtype=float)
    f = np.array([[0, 1, 2], [0, 3, 4]])
    vn = vertex_normals(p, f)
    expected = np.array([0.5 * 2, 0, 8 * 2], dtype=float)   # sum of cross products = 2 * area * n
    np.testing.assert_allclose(vn[0], expected / np.linalg.norm(expected))
    # not the unweighted average
    assert not np.allclose(vn[0], np.array([1, 0, 1]) / np.sqrt(2))
    np.testing.assert_allclose(vn[1], [0, 0, 1])
    np.testing.assert_allclose(vn[3], [1, 0, 0])


@pytest.mark.parametrize("k, tol", [(1, 1e-12), (3, 1.2e-2), (4, 6e-3), (5, 3e-3)])
def test_vertex_normals_unit_icosphere_matches_positions(k, tol):
    # The exact normal of the unit sphere is the position.  Area weighting is exact at
    # k <= 1 (symmetry) and first order after: the worst component error measured
    # 0.0202, 0.0107, 0.0054, 0.0027 for k = 2..5 (halving per level).
    m = icosphere(k)
    vn = vertex_normals(m.positions, m.faces)
    np.testing.assert_allclose(np.linalg.norm(vn, axis=1), 1.0, atol=1e-12)
    assert np.abs(vn - m.positions).max() < tol


def test_fallbacks_unreferenced_and_cancelled():
    # vertices 0..2 carry two coincident triangles of opposite winding (sum cancels);
    # vertex 3 is used by nothing; vertex 4..6 by a zero-area face only
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5],
                  [0, 0, 2], [1, 0, 2], [2, 0, 2]], dtype=float)
    f = np.array([[0, 1, 2], [0, 2, 1], [4, 5, 6]])
    vn = vertex_normals(p, f)
    np.testing.assert_allclose(np.linalg.norm(vn, axis=1), 1.0)
    # cancelled: one of the adjacent faces' normals (both have equal area)
    for v in (0, 1, 2):
        assert abs(abs(vn[v, 2]) - 1.0) < 1e-12
    np.testing.assert_array_equal(vn[3], FALLBACK_NORMAL)
    for v in (4, 5, 6):
        np.testing.assert_array_equal(vn[v], FALLBACK_NORMAL)


def test_cancelled_vertex_takes_largest_adjacent_face():
    # vertex 0: one +z face with c = 8 z (area 4) and four -z faces with c = -2 z
    # (area 1): the cross products sum to exactly 0, so the largest face decides
    p = np.array([[0, 0, 0], [2, 0, 0], [0, 4, 0], [0, 1, 0], [2, 0, 0]], dtype=float)
    f = np.array([[0, 1, 2]] + [[0, 3, 4]] * 4)
    np.testing.assert_allclose(face_cross(p, f)[:2], [[0, 0, 8], [0, 0, -2]])
    vn = vertex_normals(p, f)
    np.testing.assert_allclose(vn[0], [0, 0, 1])
    # with one -z face fewer the sum is +2 z: the ordinary rule applies
    np.testing.assert_allclose(vertex_normals(p, f[:4])[0], [0, 0, 1])
    # and with the big face reversed the sum is -16 z
    f3 = f.copy()
    f3[0] = [0, 2, 1]
    np.testing.assert_allclose(vertex_normals(p, f3)[0], [0, 0, -1])


def test_empty_faces():
    vn = vertex_normals(np.zeros((4, 3)), np.zeros((0, 3), dtype=np.int32))
    assert vn.shape == (4, 3)
    np.testing.assert_array_equal(vn, np.tile(FALLBACK_NORMAL, (4, 1)))


def test_dtypes_and_input_types():
    m = icosphere(1)
    vn = vertex_normals(m.positions.astype(np.float32), m.faces.astype(np.int64))
    assert vn.dtype == np.float64 and vn.shape == m.positions.shape
    n, a = face_normals(m.positions.tolist(), m.faces.tolist())
    assert n.shape == (len(m.faces), 3) and a.shape == (len(m.faces),)


def test_vertex_normals_match_brute_force_sums():
    # random mesh with shared, cancelled and unreferenced vertices: the compiled sum
    # equals a per-vertex Python sum of the cross products (to float64 rounding)
    rng = np.random.default_rng(7)
    p = rng.normal(size=(40, 3))
    f = rng.integers(0, 35, size=(300, 3))
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    vn = vertex_normals(p, f)
    for v in range(len(p)):
        s = np.zeros(3)
        for a, b, c in f:
            if v in (a, b, c):
                s += np.cross(p[b] - p[a], p[c] - p[a])
        expected = s / np.linalg.norm(s) if np.linalg.norm(s) > 0 else np.array(FALLBACK_NORMAL)
        np.testing.assert_allclose(vn[v], expected, atol=1e-12)
    assert (vn[35:] == FALLBACK_NORMAL).all()       # unreferenced


def test_vertex_normal_sums_in_ranges_agree_with_one_range():
    # large meshes are summed in ranges on the thread pool: only the order of the
    # additions changes, so the normals agree to rounding, and the split never depends
    # on the number of threads
    from cgrender.geometry.normals import _vertex_normal_sums, face_chunk
    m = icosphere(4)
    p = m.positions * (1.0 + 0.1 * np.sin(5 * m.positions[:, :1]))
    one, good1 = _vertex_normal_sums(p, m.faces, 1 << 30)
    many, good2 = _vertex_normal_sums(p, m.faces, 333)
    assert good1.all() and good2.all()
    np.testing.assert_allclose(many, one, rtol=0, atol=1e-14)
    assert face_chunk(1000) == 1000 and face_chunk(1 << 20) == 1 << 19
    assert face_chunk(1 << 22) == 1 << 20
    assert face_chunk(600_000) == 300_000
