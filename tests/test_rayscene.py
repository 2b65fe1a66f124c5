"""cgrender.RayScene: the Python ray API, against analytic answers, a numpy brute force
and trimesh's own ray tracer."""
import numba
import numpy as np
import pytest

import cgrender
from cgrender.accel.ray_queue import CHUNK, take_chunk
from cgrender.errors import CgrenderError
from cgrender.geometry.primitives import icosphere
from cgrender.rayscene import RayError

KINDS = ["bvh", "bvh-median", "kdtree", "none"]


def numpy_moller_trumbore(v, f, o, d):
    """Closest hit by brute force over every (ray, triangle) pair, float64 numpy."""
    p0, p1, p2 = (v[f[:, i]].astype(np.float64) for i in range(3))
    e1, e2 = p1 - p0, p2 - p0
    s1 = np.cross(d[:, None, :], e2[None])                   # (r, m, 3)
    det = np.einsum("rmk,mk->rm", s1, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o[:, None, :] - p0[None]
        b1 = np.einsum("rmk,rmk->rm", s1, s) * inv
        s2 = np.cross(s, e1[None])
        b2 = np.einsum("rmk,rk->rm", s2, d) * inv
        t = np.einsum("rmk,mk->rm", s2, e2) * inv
    ok = (det != 0) & (b1 >= 0) & (b2 >= 0) & (b1 + b2 <= 1) & (t > 0)
    t = np.where(ok, t, np.inf)
    tri = np.where(np.isfinite(t.min(axis=1)), t.argmin(axis=1), -1)
    return t.min(axis=1), tri


def random_rays(n, seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    o = rng.normal(size=(n, 3))
    o *= 3.0 / np.linalg.norm(o, axis=1, keepdims=True)
    target = rng.uniform(-0.8, 0.8, (n, 3))
    d = (target - o) * scale * rng.uniform(0.5, 2.0, (n, 1))   # non-unit directions
    return o, d


def test_single_triangle_analytic():
    v = np.array([[0, 0, 0], [2, 0, 0], [0, 4, 0]], float)
    rs = cgrender.RayScene(v, [[0, 1, 2]])
    o = np.array([[0.5, 1.0, 3.0], [0.5, 1.0, 3.0], [5.0, 5.0, 3.0], [0.5, 1.0, -1.0]])
    d = np.array([[0, 0, -1.0], [0, 0, -3.0], [0, 0, -1.0], [0, 0, 0.5]])
    h = rs.intersect(o, d)
    # t in units of |d|: the plane z = 0 is 3 away, so t = 3 / |d_z|
    np.testing.assert_allclose(h.t, [3.0, 1.0, np.inf, 2.0])
    np.testing.assert_array_equal(h.triangle, [0, 0, -1, 0])
    # P = (1 - b1 - b2) P0 + b1 P1 + b2 P2 = (2 b1, 4 b2) = (0.5, 1) -> b1 = b2 = 0.25
    np.testing.assert_allclose(h.barycentric[[0, 1, 3]], 0.25)
    np.testing.assert_array_equal(h.barycentric[2], [0.0, 0.0])
    np.testing.assert_array_equal(h.hit, [True, True, False, True])
    pts = o[h.hit] + h.t[h.hit, None] * d[h.hit]
    np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-12)
    # t_min / t_max are open bounds
    assert rs.intersect(o[:1], d[:1], t_max=3.0).triangle[0] == -1
    assert rs.intersect(o[:1], d[:1], t_min=3.0).triangle[0] == -1
    assert rs.intersect(o[:1], d[:1], t_max=np.nextafter(3.0, 4.0)).triangle[0] == 0


@pytest.mark.parametrize("kind", KINDS)
def test_matches_numpy_brute_force(kind):
    m = icosphere(2)
    v, f = m.positions.astype(np.float32), m.faces      # RayScene stores float32 vertices
    o, d = random_rays(3000, seed=1)
    h = cgrender.RayScene(v, f, accel=kind).intersect(o, d)
    t_ref, tri_ref = numpy_moller_trumbore(v, f, o, d)
    np.testing.assert_array_equal(h.hit, tri_ref >= 0)
    np.testing.assert_allclose(h.t, t_ref, rtol=1e-12)
    # same face except where two faces tie (rays through an edge)
    assert np.mean(h.triangle == tri_ref) > 0.999
    assert h.hit.mean() > 0.5
    hitp = o[h.hit] + h.t[h.hit, None] * d[h.hit]
    np.testing.assert_allclose(np.linalg.norm(hitp, axis=1), 1.0, atol=0.02)  # on the sphere


def test_agrees_with_trimesh():
    trimesh = pytest.importorskip("trimesh")
    pytest.importorskip("rtree")              # trimesh's numpy tracer needs it (test extra)
    from trimesh.ray.ray_triangle import RayMeshIntersector
    m = icosphere(3)
    mesh = trimesh.Trimesh(m.positions, m.faces, process=False)
    o, d = random_rays(2000, seed=2)
    ours = cgrender.RayScene(m.positions, m.faces).intersect(o, d)
    theirs = RayMeshIntersector(mesh).intersects_first(o, d)
    assert np.mean(ours.triangle == theirs) > 0.998


def test_float32_and_float64_inputs_agree():
    m = icosphere(3)
    rs = cgrender.RayScene(m.positions, m.faces)
    o, d = random_rays(1000, seed=3)
    o32, d32 = o.astype(np.float32), d.astype(np.float32)
    a = rs.intersect(o32, d32)
    b = rs.intersect(o32.astype(np.float64), d32.astype(np.float64))
    np.testing.assert_array_equal(a.triangle, b.triangle)
    np.testing.assert_array_equal(a.t, b.t)
    mixed = rs.intersect(o32, d)                     # mixed dtypes are promoted
    np.testing.assert_array_equal(mixed.triangle, rs.intersect(o32.astype(float), d).triangle)
    ints = rs.intersect(np.array([[0, 0, 5]]), np.array([[0, 0, -1]]))
    assert ints.triangle[0] >= 0


@pytest.mark.parametrize("kind", KINDS)
def test_occluded_agrees_with_intersect(kind):
    m = icosphere(2)
    rs = cgrender.RayScene(m.positions, m.faces, accel=kind)
    o, d = random_rays(2000, seed=4)
    h = rs.intersect(o, d)
    rng = np.random.default_rng(5)
    t_max = np.where(h.hit, h.t * rng.choice([0.5, 2.0], len(o)), rng.uniform(0, 5, len(o)))
    np.testing.assert_array_equal(rs.occluded(o, d, t_max), h.t < t_max)
    np.testing.assert_array_equal(rs.occluded(o, d), h.hit)      # default t_max = inf
    np.testing.assert_array_equal(rs.occluded(o, d, 0.0), False)


@pytest.mark.parametrize("n", [1, CHUNK - 1, CHUNK, 40 * CHUNK + 7])
def test_threads_take_every_chunk_once(n):
    # the threads share one chunk counter (accel.ray_queue): every ray of every size of
    # batch is traced, and exactly as one thread traces it
    m = icosphere(2)
    rs = cgrender.RayScene(m.positions, m.faces)
    o, d = random_rays(n, seed=6)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = rs.intersect(o, d)
        one_occ = rs.occluded(o, d, 2.0)
    finally:
        numba.set_num_threads(threads)
    for _ in range(3):
        many = rs.intersect(o, d)
        for a, b in zip(one, many):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(rs.occluded(o, d, 2.0), one_occ)
    assert one.hit.any()


def test_take_chunk_counts_up():
    counter = np.zeros(1, np.int64)
    assert [_take(counter) for _ in range(3)] == [0, 1, 2]
    assert counter[0] == 3


@numba.njit
def _take(counter):
    return take_chunk(counter)


def test_empty_mesh_and_degenerate_rays_miss():
    rs = cgrender.RayScene(np.zeros((0, 3)), np.zeros((0, 3), int))
    h = rs.intersect([[0, 0, 0]], [[0, 0, 1]])
    assert h.triangle[0] == -1 and h.t[0] == np.inf
    m = icosphere(1)
    rs = cgrender.RayScene(m.positions, m.faces)
    h = rs.intersect([[0, 0, 5], [0, 0, 5]], [[0, 0, 0], [np.nan, 0, -1]])
    np.testing.assert_array_equal(h.triangle, [-1, -1])
    assert rs.intersect(np.zeros((0, 3)), np.zeros((0, 3))).t.shape == (0,)


@pytest.mark.parametrize("kind", KINDS)
def test_non_finite_rays_miss(kind):
    """NaN or infinite origins and directions miss, among finite rays that hit (an
    all-NaN direction once sent the BVH walk round the root until its stack overflowed);
    enough coherent rays that the BVH also traces some in packets."""
    m = icosphere(2)
    rs = cgrender.RayScene(m.positions, m.faces, kind)
    n = 64
    o = np.tile([0.0, 0.0, 5.0], (n, 1))
    d = np.tile([0.01, 0.02, -1.0], (n, 1))
    bad = {3: ("d", [np.nan] * 3), 9: ("o", [np.nan] * 3), 17: ("d", [np.inf, 0, -1]),
           22: ("o", [np.inf, -np.inf, 5.0]), 40: ("d", [np.nan, 0.0, -1.0]),
           41: ("d", [-np.inf] * 3), 63: ("o", [0.0, 0.0, np.nan])}
    for i, (which, v) in bad.items():
        (d if which == "d" else o)[i] = v
    h = rs.intersect(o, d)
    miss = np.zeros(n, bool)
    miss[list(bad)] = True
    np.testing.assert_array_equal(h.triangle < 0, miss)
    assert np.all(np.isinf(h.t[miss]))
    np.testing.assert_array_equal(rs.occluded(o, d), ~miss)


@pytest.mark.parametrize("args, message", [
    (([[0, 0, 0]], [[0, 1, 2]]), "faces index vertices 0..0"),
    ((np.zeros((3, 2)), [[0, 1, 2]]), "vertices must have shape (n, 3)"),
    ((np.zeros((3, 3)), [[0, 1]]), "faces must have shape (m, 3)"),
    ((np.full((3, 3), np.nan), [[0, 1, 2]]), "finite"),
    ((np.zeros((3, 3)), [[0.0, 1.0, 2.0]]), "integer"),
])
def test_bad_meshes_are_user_errors(args, message):
    with pytest.raises(RayError, match=message.replace("(", r"\(").replace(")", r"\)")):
        cgrender.RayScene(*args)


def test_bad_queries_are_user_errors():
    m = icosphere(1)
    with pytest.raises(CgrenderError, match="unknown accel 'octree'"):
        cgrender.RayScene(m.positions, m.faces, accel="octree")
    rs = cgrender.RayScene(m.positions, m.faces)
    with pytest.raises(ValueError, match=r"origins must have shape \(m, 3\)"):
        rs.intersect(np.zeros(3), np.zeros((1, 3)))
    with pytest.raises(RayError, match="2 origins but 1 directions"):
        rs.intersect(np.zeros((2, 3)), np.zeros((1, 3)))
    with pytest.raises(RayError, match=r"t_max must be a scalar or have shape \(2,\)"):
        rs.occluded(np.zeros((2, 3)), np.ones((2, 3)), [1.0, 2.0, 3.0])
    with pytest.raises(RayError, match="t_min is NaN"):
        rs.intersect(np.zeros((2, 3)), np.ones((2, 3)), t_min=np.nan)
