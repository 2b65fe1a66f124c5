"""BVH build invariants and the accel interface: every structure against brute force.

The cross-checks are parametrised over all kinds ("none", "bvh", "bvh-median", "kdtree"):
the same triangle index and t as brute force for every ray (the hit rule of
cgrender.accel makes them bit-identical), any_hit agreeing with closest_hit, and rays
through the edges and vertices of a closed mesh never slipping through.  test_kdtree.py
imports the helpers from here.
"""
from pathlib import Path

import numba
import numpy as np
import pytest

from cgrender.accel import (
    ACCEL_BVH,
    ACCEL_KDTREE,
    ACCEL_NONE,
    Accel,
    any_hit,
    any_hit_rays,
    build_accel,
    closest_hit,
    intersect_rays,
)
from cgrender.accel.bvh import LEAF_MAX, WIDE, build_bvh, collapse_wide
from cgrender.geometry.primitives import icosphere

KINDS = ["none", "bvh", "bvh-median", "kdtree"]
SPOT = str(Path(__file__).resolve().parent.parent / "assets" / "spot.obj")
INF = np.inf


# --------------------------------------------------------------------------- helpers

def ico(k=3):
    m = icosphere(k)
    return m.positions.astype(np.float32), m.faces.astype(np.int32)


def soup(n=400, seed=0, scale=0.3):
    """n random triangles in [-1, 1]^3 (sizes ~scale), some long and thin."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(-1, 1, (n, 1, 3))
    e = rng.normal(size=(n, 3, 3)) * scale * rng.choice([0.2, 1.0, 3.0], (n, 1, 1))
    pos = (c + e).reshape(-1, 3).astype(np.float32)
    return pos, np.arange(3 * n, dtype=np.int32).reshape(n, 3)


def tied_soup():
    """soup(60, seed=11) with one more triangle, (5, 5, 3) (6, 5, 3) (5, 6, 3) at z = 3,
    listed three times, as triangles 1, 2 and 4: rays through it tie three ways."""
    base = np.array([[5, 5, 3], [6, 5, 3], [5, 6, 3]], np.float32)
    pos, idx = soup(60, seed=11)
    pos = np.concatenate([pos, base])
    n0 = len(pos) - 3
    dup = np.array([n0, n0 + 1, n0 + 2], np.int32)
    idx = np.concatenate([idx[:1], [dup, dup], idx[1:2], [dup], idx[2:]]).astype(np.int32)
    return pos, idx


def random_rays(n, seed=1, inside=0.5, spread=1.0):
    """Origins inside the [-1, 1] box (fraction ``inside``) or on a sphere of radius 4
    around it, random directions (not unit)."""
    rng = np.random.default_rng(seed)
    o = rng.uniform(-1, 1, (n, 3)) * spread
    out = rng.random(n) >= inside
    v = rng.normal(size=(n, 3))
    o[out] = 4 * v[out] / np.linalg.norm(v[out], axis=1, keepdims=True)
    d = rng.normal(size=(n, 3))
    aim = out & (rng.random(n) < 0.7)                 # most outside rays aim at the mesh
    d[aim] = rng.uniform(-0.8, 0.8, (aim.sum(), 3)) - o[aim]
    d *= rng.uniform(0.5, 2.0, (n, 1))
    return o, d


def assert_same_hits(a, b, what=""):
    """Same triangle for every ray and the same t to 1e-6 relative (in fact bit-identical)."""
    tri_a, t_a = a[0], a[1]
    tri_b, t_b = b[0], b[1]
    bad = np.nonzero(tri_a != tri_b)[0]
    assert bad.size == 0, f"{what}: {bad.size} rays differ, first {bad[:5]}: {tri_a[bad[:5]]} vs {tri_b[bad[:5]]}"
    hit = tri_a >= 0
    np.testing.assert_allclose(t_a[hit], t_b[hit], rtol=1e-6)
    assert np.all(np.isinf(t_a[~hit])) and np.all(np.isinf(t_b[~hit]))


def check_against_brute(pos, idx, o, d, kinds, t_min=0.0, t_max=INF):
    ref = intersect_rays(build_accel(pos, idx, "none"), pos, idx, o, d, t_min, t_max)
    for kind in kinds:
        acc = build_accel(pos, idx, kind)
        got = intersect_rays(acc, pos, idx, o, d, t_min, t_max)
        assert_same_hits(got, ref, kind)
        np.testing.assert_array_equal(got[2], ref[2])
        np.testing.assert_array_equal(got[3], ref[3])
    return ref


def edge_vertex_rays(pos, idx, n, seed=2):
    """Rays aimed exactly (in float64) at edge midpoints, other points on edges and
    vertices of a convex closed mesh around the origin, from outside: the origin is
    the aim point plus 3 u, u within ~15 degrees of the outward direction, so the aim
    point is the first hit.  The direction ends at the aim point (hit at t = 1)."""
    rng = np.random.default_rng(seed)
    p = pos.astype(np.float64)
    f = idx[rng.integers(0, len(idx), n)]
    k = rng.integers(0, 3, n)
    a = p[f[np.arange(n), k]]
    b = p[f[np.arange(n), (k + 1) % 3]]
    w = rng.choice([0.0, 0.5, 0.25, 1 / 3, 0.9], n)[:, None]     # 0: the vertex a
    target = (1 - w) * a + w * b
    u = target / np.linalg.norm(target, axis=1, keepdims=True) + rng.normal(size=(n, 3)) * 0.15
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    o = target + 3 * u
    return o, target - o


# --------------------------------------------------------------------------- BVH build

@pytest.mark.parametrize("method", ["sah", "median"])
@pytest.mark.parametrize("mesh", ["ico", "soup"])
def test_binary_bvh_invariants(method, mesh):
    pos, idx = ico(3) if mesh == "ico" else soup(300)
    nodes, nodes_i, prims, depth = build_bvh(pos, idx, method, max_leaf=4)
    m = len(idx)
    np.testing.assert_array_equal(np.sort(prims), np.arange(m))      # each triangle once
    tris = pos[idx[prims]].reshape(m, 9)                             # leaf-ordered vertices
    lo, hi = nodes[:, :3], nodes[:, 3:6]
    leaf = nodes_i[:, 7] > 0
    assert nodes_i[leaf, 7].max() <= 4
    assert np.all(nodes_i[~leaf, 7] >= -3)                           # -1 - axis
    covered = np.zeros(m, int)
    depth_of = np.zeros(len(nodes), int)
    for k in range(len(nodes)):
        if leaf[k]:
            off, cnt = nodes_i[k, 6], nodes_i[k, 7]
            covered[off:off + cnt] += 1
            v = tris[off:off + cnt].reshape(-1, 3)
            assert np.all(v >= lo[k]) and np.all(v <= hi[k])          # boxes contain tris
        else:
            for c in (k + 1, nodes_i[k, 6]):                          # first child = k + 1
                assert c > k
                assert np.all(lo[c] >= lo[k]) and np.all(hi[c] <= hi[k])
                depth_of[c] = depth_of[k] + 1
    np.testing.assert_array_equal(covered, 1)                        # leaves tile prims
    assert depth_of.max() == depth
    if method == "median":
        # the textbook median split: the two halves differ by at most one triangle
        count = np.zeros(len(nodes), int)
        for k in range(len(nodes) - 1, -1, -1):
            count[k] = nodes_i[k, 7] if leaf[k] else count[k + 1] + count[nodes_i[k, 6]]
        for k in np.nonzero(~leaf)[0]:
            assert abs(count[k + 1] - count[nodes_i[k, 6]]) <= 1


def test_sah_is_not_worse_than_median():
    """The SAH cost of the SAH tree (sum of leaf areas * counts + node areas) is lower."""
    pos, idx = soup(2000, seed=4)

    def cost(nodes, nodes_i):
        e = nodes[:, 3:6] - nodes[:, :3]
        area = e[:, 0] * e[:, 1] + e[:, 1] * e[:, 2] + e[:, 2] * e[:, 0]
        leaf = nodes_i[:, 7] > 0
        return (area[~leaf].sum() + (area[leaf] * nodes_i[leaf, 7]).sum()) / area[0]

    assert cost(*build_bvh(pos, idx, "sah")[:2]) < cost(*build_bvh(pos, idx, "median")[:2])


def wide_lanes(wide, wide_i):
    """Every lane of an 8-wide node array, decoded: (k, code, blk, lo, hi, off, n), where
    a leaf lane (code < 0) holds triangles off .. off + n - 1 of the build's order (off and
    n are 0 for other lanes)."""
    W = WIDE
    for k in range(len(wide)):
        for c in range(W):
            code, blk = wide_i[k, 6 * W + c], wide_i[k, 7 * W + c]
            lo = wide[k, [c, W + c, 2 * W + c]]
            hi = wide[k, [3 * W + c, 4 * W + c, 5 * W + c]]
            off = n = 0
            if code < 0:
                v = -1 - code
                off, n = v >> 4, (v & 15) + 1
            yield k, code, blk, lo, hi, off, n


def test_wide_layout_covers_every_leaf():
    pos, idx = ico(3)
    nodes, nodes_i, prims, _ = build_bvh(pos, idx)
    tris = pos[idx[prims]].reshape(len(idx), 9)
    wide, wide_i, depth = collapse_wide(nodes, nodes_i)
    assert wide.ctypes.data % 64 == 0 and wide.shape[1] == 8 * WIDE
    seen = np.zeros(len(idx), int)
    for k, code, blk, lo, hi, off, n in wide_lanes(wide, wide_i):
        if code < 0:
            assert blk < 0 and (-1 - blk) & 15 == n - 1 and n <= LEAF_MAX   # block code
            seen[off:off + n] += 1
            pts = tris[off:off + n].reshape(-1, 3)
            assert np.all(pts >= lo) and np.all(pts <= hi)
        elif code > 0:
            assert code > k and blk == code                      # depth-first
        else:
            assert np.all(lo == np.inf) and np.all(hi == -np.inf)   # empty lane
    np.testing.assert_array_equal(seen, 1)


def test_build_accel_rejects_unknown_kind():
    pos, idx = ico(1)
    with pytest.raises(ValueError, match="unknown accel kind"):
        build_accel(pos, idx, "octree")


def test_accel_type_is_the_same_for_every_kind():
    pos, idx = ico(1)
    accs = [build_accel(pos, idx, k) for k in KINDS]
    assert [a.kind for a in accs] == [ACCEL_NONE, ACCEL_BVH, ACCEL_BVH, ACCEL_KDTREE]
    types = {numba.typeof(a) for a in accs}
    assert len(types) == 1, types
    assert all(isinstance(a, Accel) for a in accs)


# --------------------------------------------------------------------------- vs brute force

@pytest.mark.parametrize("seed", [0, 1])
def test_random_soup_against_brute_force(seed):
    pos, idx = soup(500, seed=seed)
    o, d = random_rays(3000, seed=seed + 10)
    ref = check_against_brute(pos, idx, o, d, KINDS[1:])
    assert 0.2 < np.mean(ref[0] >= 0) < 0.95


def test_icosphere_against_brute_force():
    pos, idx = ico(3)
    o, d = random_rays(3000, seed=7)
    check_against_brute(pos, idx, o, d, KINDS[1:])
    # the same with a finite t range (shadow-ray style) and t_min > 0
    check_against_brute(pos, idx, o, d, KINDS[1:], t_min=0.3, t_max=1.1)


def test_scanned_mesh_against_brute_force():
    """A real modelled mesh (Spot, 5856 triangles) rather than a synthetic one."""
    from cgrender.geometry.mesh_io import load_mesh
    md = load_mesh(SPOT)
    pos = md.positions.astype(np.float32)
    idx = md.faces.astype(np.int32)
    c = 0.5 * (pos.min(0) + pos.max(0))
    r = float(np.max(np.linalg.norm(pos - c, axis=1)))
    o, d = random_rays(600, seed=3)
    o = c + o * r
    check_against_brute(pos, idx, o, d, ["bvh", "kdtree"])


@pytest.mark.parametrize("kind", KINDS)
def test_edge_and_vertex_rays_never_slip_through(kind):
    pos, idx = ico(3)
    o, d = edge_vertex_rays(pos, idx, 3000)
    acc = build_accel(pos, idx, kind)
    tri, t, b1, b2 = intersect_rays(acc, pos, idx, o, d, 0.0, INF)
    assert np.all(tri >= 0), f"{np.sum(tri < 0)} edge/vertex rays missed"
    np.testing.assert_allclose(t, 1.0, rtol=1e-6)      # d ends at the aimed point
    if kind != "none":
        ref = intersect_rays(build_accel(pos, idx, "none"), pos, idx, o, d, 0.0, INF)
        np.testing.assert_array_equal(tri, ref[0])     # the same of the tied triangles


@pytest.mark.parametrize("kind", KINDS)
def test_any_hit_agrees_with_closest_hit(kind):
    pos, idx = soup(400, seed=5)
    o, d = random_rays(2000, seed=6)
    t_max = np.random.default_rng(0).uniform(0.2, 3.0)
    acc = build_accel(pos, idx, kind)
    tri = intersect_rays(acc, pos, idx, o, d, 0.0, t_max)[0]
    blocked = any_hit_rays(acc, pos, idx, o, d, 0.0, t_max)
    np.testing.assert_array_equal(blocked, tri >= 0)
    assert 0.05 < blocked.mean() < 0.95


@pytest.mark.parametrize("kind", KINDS)
def test_scalar_api_matches_batch(kind):
    pos, idx = ico(2)
    o, d = random_rays(50, seed=9)
    acc = build_accel(pos, idx, kind)
    tri, t, b1, b2 = intersect_rays(acc, pos, idx, o, d, 0.0, INF)
    for i in range(len(o)):
        r = closest_hit(acc, pos, idx, *o[i], *d[i], 0.0, INF)
        assert r == (tri[i], t[i], b1[i], b2[i])
        assert any_hit(acc, pos, idx, *o[i], *d[i], 0.0, INF) == (tri[i] >= 0)


@pytest.mark.parametrize("kind", KINDS)
def test_ties_go_to_the_lowest_index(kind):
    # the same triangle three times (indices 1, 2, 4) among others: equal t everywhere
    base = np.array([[5, 5, 3], [6, 5, 3], [5, 6, 3]], np.float32)     # away from the soup
    pos, idx = soup(60, seed=11)
    pos = np.concatenate([pos, base])
    n0 = len(pos) - 3
    dup = np.array([n0, n0 + 1, n0 + 2], np.int32)
    idx = np.concatenate([idx[:1], [dup, dup], idx[1:2], [dup], idx[2:]]).astype(np.int32)
    acc = build_accel(pos, idx, kind)
    o = np.array([[5.2, 5.3, 10.0], [5.25, 5.25, -10.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    tri = intersect_rays(acc, pos, idx, o, d, 0.0, INF)[0]
    np.testing.assert_array_equal(tri, [1, 1])


def test_results_do_not_depend_on_thread_count():
    pos, idx = soup(500, seed=12)
    o, d = random_rays(12000, seed=13)          # enough for two worker threads
    acc = build_accel(pos, idx, "bvh")
    n = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = intersect_rays(acc, pos, idx, o, d, 0.0, INF)
    finally:
        numba.set_num_threads(n)
    many = intersect_rays(acc, pos, idx, o, d, 0.0, INF)
    for a, b in zip(one, many):
        np.testing.assert_array_equal(a, b)


def test_axis_aligned_flat_leaf_is_hit():
    # one triangle in the plane z = 0.5: its leaf box has zero thickness in z
    pos = np.array([[0, 0, 0.5], [1, 0, 0.5], [0, 1, 0.5]], np.float32)
    idx = np.array([[0, 1, 2]], np.int32)
    o = np.array([[0.2, 0.2, 2.0], [0.2, 0.2, -1.0], [0.1, 0.1, 0.5]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    for kind in KINDS:
        tri, t, _, _ = intersect_rays(build_accel(pos, idx, kind), pos, idx, o, d, 0.0, INF)
        np.testing.assert_array_equal(tri, [0, 0, -1])     # the in-plane ray is parallel
        np.testing.assert_allclose(t[:2], [1.5, 1.5])


def test_empty_mesh_misses():
    pos = np.zeros((0, 3), np.float32)
    idx = np.zeros((0, 3), np.int32)
    o, d = random_rays(10)
    for kind in KINDS:
        acc = build_accel(pos, idx, kind)
        tri, t, _, _ = intersect_rays(acc, pos, idx, o, d, 0.0, INF)
        assert np.all(tri == -1) and np.all(np.isinf(t))
        assert not any_hit_rays(acc, pos, idx, o, d, 0.0, INF).any()


# --------------------------------------------------------------------------- float32 node test

def test_round_toward_brackets_and_stays_within_two_ulps():
    from cgrender.accel.bvh import _round_toward
    rng = np.random.default_rng(7)
    xs = np.concatenate([rng.normal(size=2000) * 10.0 ** rng.integers(-40, 39, 2000),
                         [0.0, -0.0, 1.0, -1.0, 1e-45, -1e-45, 1e-40, 3.5e38, -3.5e38,
                          np.inf, -np.inf, 1.0 + 2.0 ** -30, 2.0 ** -126]])
    f32max = np.finfo(np.float32).max
    for x in xs:
        up, down = _round_toward(x, True), _round_toward(x, False)
        assert np.float64(up) >= x and np.float64(down) <= x, x
        if np.isfinite(x) and abs(x) <= f32max:              # within two ulps
            lo = np.nextafter(np.nextafter(np.float32(x), np.float32(-np.inf)), np.float32(-np.inf))
            hi = np.nextafter(np.nextafter(np.float32(x), np.float32(np.inf)), np.float32(np.inf))
            assert lo <= down and up <= hi, x
        with np.errstate(over="ignore"):
            exact = np.float64(np.float32(x)) == x
        if exact:                                            # representable: unchanged
            assert up == down == np.float32(x)


def test_simd_node_test_is_conservative_against_float64_slabs():
    """Every child box the exact float64 slab test enters is in the float32 lane mask,
    and boxes clearly missed are not (random boxes, origins, zero direction components,
    origins on planes and inside boxes).  With t_min = 0 the variant without selects
    (``nonneg``) gives the very same mask and entry distances."""
    from numba import njit

    from cgrender.accel.bvh import (
        _W_HI,
        _near_offsets,
        _ray32,
        _round_toward,
        _wide_slab,
        _wide_slab_nonneg,
    )
    from cgrender.accel.intersect import inv_dir, slab_inv
    from cgrender.core.constants import BOX_T_REL

    @njit
    def masks(wide, o, d, t_max):
        n = o.shape[0]
        got = np.empty(n, np.int64)
        want = np.empty(n, np.int64)
        far = np.empty(n, np.int64)
        te = np.empty(WIDE, np.float32)
        te2 = np.empty(WIDE, np.float32)
        for r in range(n):
            ix, iy, iz = inv_dir(d[r, 0]), inv_dir(d[r, 1]), inv_dir(d[r, 2])
            nx, ny, nz = _near_offsets(ix, iy, iz)
            onx, ofx, ix3 = _ray32(o[r, 0], ix)
            ony, ofy, iy3 = _ray32(o[r, 1], iy)
            onz, ofz, iz3 = _ray32(o[r, 2], iz)
            got[r] = _wide_slab(wide, r, nx, ny, nz, onx, ony, onz, ofx, ofy, ofz, ix3, iy3,
                                iz3, np.float32(0.0), _round_toward(t_max, True),
                                np.float32(1.0 - BOX_T_REL), np.float32(1.0 + BOX_T_REL), te)
            m2 = _wide_slab_nonneg(wide, r, nx, ny, nz, onx, ony, onz, ofx, ofy, ofz, ix3, iy3,
                                   iz3, np.float32(0.0), _round_toward(t_max, True),
                                   np.float32(1.0 - BOX_T_REL), np.float32(1.0 + BOX_T_REL), te2)
            w = 0
            f = 0
            if m2 != got[r] or not np.array_equal(te.view(np.int32), te2.view(np.int32)):
                f |= 1 << 20                 # the nonneg variant differs
            for c in range(WIDE):
                h, a, b = slab_inv(o[r, 0], o[r, 1], o[r, 2], ix, iy, iz,
                                   np.float64(wide[r, c]), np.float64(wide[r, WIDE + c]),
                                   np.float64(wide[r, 2 * WIDE + c]),
                                   np.float64(wide[r, _W_HI + c]),
                                   np.float64(wide[r, _W_HI + WIDE + c]),
                                   np.float64(wide[r, _W_HI + 2 * WIDE + c]), 0.0, t_max)
                if h:
                    w |= 1 << c
                    # the lane's entry distance is at most the exact one
                    if not te[c] <= a * (1 + 1e-6) + 1e-30:
                        f |= 1 << c
                else:
                    # clearly outside (grown by 1e-3 still missed): the lane must miss too
                    ext = 1e-3 * (1.0 + abs(o[r, 0]) + abs(o[r, 1]) + abs(o[r, 2]))
                    h2, _, _ = slab_inv(o[r, 0], o[r, 1], o[r, 2], ix, iy, iz,
                                        wide[r, c] - ext, wide[r, WIDE + c] - ext,
                                        wide[r, 2 * WIDE + c] - ext, wide[r, _W_HI + c] + ext,
                                        wide[r, _W_HI + WIDE + c] + ext,
                                        wide[r, _W_HI + 2 * WIDE + c] + ext, 0.0, t_max)
                    if not h2 and (got[r] >> c) & 1:
                        f |= 1 << c
            want[r] = w
            far[r] = f
        return got, want, far

    rng = np.random.default_rng(3)
    n = 20000
    c = rng.uniform(-5, 5, (n, WIDE, 3))
    half = rng.exponential(0.5, (n, WIDE, 3)) * rng.choice([0.0, 1e-6, 1.0], (n, WIDE, 3))
    wide = np.zeros((n, 8 * WIDE), np.float32)
    for a in range(3):
        wide[:, a * WIDE:(a + 1) * WIDE] = c[:, :, a] - half[:, :, a]
        wide[:, _hi(a):_hi(a) + WIDE] = c[:, :, a] + half[:, :, a]
    o = rng.uniform(-8, 8, (n, 3))
    # a third of the origins sit exactly on a box plane, a third of the rays are axis-aligned
    on = rng.random(n) < 0.33
    o[on, 0] = wide[on, 0]
    # half the rays aim at a point inside the box of a random lane, the others are random
    lane = rng.integers(0, WIDE, n)
    target = c[np.arange(n), lane] + half[np.arange(n), lane] * rng.uniform(-1, 1, (n, 3))
    d = np.where(rng.random((n, 1)) < 0.5, target - o, rng.normal(size=(n, 3)))
    d[rng.random((n, 3)) < 0.15] = 0.0
    d[np.all(d == 0, axis=1), 2] = -1.0
    got, want, bad = masks(wide, o, d, np.inf)
    assert np.all(got & want == want), "a box the float64 test enters was culled"
    assert not bad.any()
    assert (want != 0).mean() > 0.15                        # the test has teeth


def _hi(a):
    from cgrender.accel.bvh import _W_HI
    return _W_HI + a * WIDE
