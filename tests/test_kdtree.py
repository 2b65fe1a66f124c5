"""KD-tree: the straddling-triangle pitfall, build invariants, brute-force cross-checks."""
import math

import numpy as np
import pytest
from test_bvh import check_against_brute, ico, random_rays, soup

from cgrender.accel import build_accel, intersect_rays
from cgrender.accel.kdtree import build_kdtree, kd_any_hit, kd_closest_hit, kd_max_depth
from cgrender.geometry.primitives import box, plane

INF = math.inf


def straddle_case():
    """Two triangles and a ray along +x from (-2, 0, 0).

    A lies in the plane x - z = 1 and spans x in [-1, 2]: it straddles x = 0, and the ray
    hits it at (1, 0, 0), t = 3, i.e. beyond x = 0.  B is a small triangle in x = 0.5,
    hit at t = 2.5.  The correct closest hit is B.
    """
    pos = np.array([[-1, -1, -2], [-1, 1, -2], [2, 0, 1],              # A
                    [0.5, -0.5, -0.5], [0.5, 0.5, -0.5], [0.5, 0, 0.5]],  # B
                   np.float32)
    idx = np.array([[0, 1, 2], [3, 4, 5]], np.int32)
    return pos, idx


def test_straddling_hit_beyond_the_cell_does_not_end_the_traversal():
    """The classic bug: the near cell (x < 0) references A because A straddles the plane;
    testing it there finds t = 3, beyond the cell (the ray leaves it at t = 2).  Accepting
    that hit and stopping would return A, but B in the far cell is nearer (t = 2.5)."""
    pos, idx = straddle_case()
    bounds = np.array([[-1.1, -1.1, -2.1], [2.1, 1.1, 1.1]])
    split = np.array([0.0, 0.0, 0.0], np.float32)
    node = np.array([[2, -1],          # root: split x = 0 (axis 0), right child = node 2
                     [0, 1],           # left leaf (x < 0): prims[0:1] = [A]
                     [1, 2]], np.int32)  # right leaf (x > 0): prims[1:3] = [A, B]
    prims = np.array([0, 0, 1], np.int32)
    sn = np.empty(8, np.int32)
    st = np.empty(16)
    tri, t, b1, b2 = kd_closest_hit(bounds, split, node, prims, pos, idx,
                                    -2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, INF, sn, st)
    assert (tri, t) == (1, 2.5)
    # with B removed from the far leaf, A's hit (found in the near leaf) is the answer
    node2 = np.array([[2, -1], [0, 1], [1, 1]], np.int32)
    tri, t, _, _ = kd_closest_hit(bounds, split, node2, prims, pos, idx,
                                  -2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, INF, sn, st)
    assert (tri, t) == (0, 3.0)
    # and the reverse ray (from +x) meets B first in its near cell
    tri, t, _, _ = kd_closest_hit(bounds, split, node, prims, pos, idx,
                                  3.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, INF, sn, st)
    assert (tri, t) == (0, 2.0)      # A at x = 1 comes before B at x = 0.5
    assert kd_any_hit(bounds, split, node, prims, pos, idx,
                      -2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.4, sn, st) is False
    assert kd_any_hit(bounds, split, node, prims, pos, idx,
                      -2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.6, sn, st) is True


def test_built_tree_on_the_straddle_case():
    pos, idx = straddle_case()
    acc = build_accel(pos, idx, "kdtree")
    o = np.array([[-2.0, 0, 0], [3.0, 0, 0]])
    d = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    tri, t, _, _ = intersect_rays(acc, pos, idx, o, d, 0.0, INF)
    np.testing.assert_array_equal(tri, [1, 0])
    np.testing.assert_array_equal(t, [2.5, 2.0])


def test_many_straddlers_against_brute_force():
    """Long slanted triangles across many cells plus small ones behind them: the
    straddling references must not cut the traversal short anywhere."""
    rng = np.random.default_rng(8)
    long_pos, long_idx = soup(150, seed=21, scale=1.2)
    small_pos, small_idx = soup(600, seed=22, scale=0.05)
    pos = np.concatenate([long_pos, small_pos])
    idx = np.concatenate([long_idx, small_idx + len(long_pos)]).astype(np.int32)
    bounds, split, node, prims, depth = build_kdtree(pos, idx)
    assert len(prims) > len(idx)                        # some triangles are in several leaves
    assert depth <= kd_max_depth(len(idx))
    o, d = random_rays(4000, seed=int(rng.integers(100)))
    check_against_brute(pos, idx, o, d, ["kdtree"])


def test_kdtree_layout_invariants():
    pos, idx = ico(3)
    bounds, split, node, prims, depth = build_kdtree(pos, idx)
    interior = node[:, 1] < 0
    assert np.all(node[interior, 1] >= -3)
    assert np.all(node[interior, 0] > np.nonzero(interior)[0] + 1)   # right after the left
    # every triangle is referenced, and each leaf's triangles overlap the leaf's cell
    assert set(prims.tolist()) == set(range(len(idx)))
    lo = np.empty((len(node), 3))
    hi = np.empty((len(node), 3))
    lo[0], hi[0] = bounds
    tb = pos[idx]
    for k in range(len(node)):
        if node[k, 1] < 0:
            a = -1 - node[k, 1]
            s = split[k]
            assert lo[k, a] < s < hi[k, a]
            for c in (k + 1, node[k, 0]):
                lo[c], hi[c] = lo[k], hi[k]
            hi[k + 1, a] = s
            lo[node[k, 0], a] = s
        else:
            off, cnt = node[k]
            t = tb[prims[off:off + cnt]]
            assert np.all(t.min(axis=1) <= hi[k]) and np.all(t.max(axis=1) >= lo[k])


def test_icosphere_and_soup_against_brute_force():
    pos, idx = ico(3)
    o, d = random_rays(3000, seed=31)
    check_against_brute(pos, idx, o, d, ["kdtree"])
    pos, idx = soup(500, seed=32)
    o, d = random_rays(3000, seed=33, inside=0.8)
    check_against_brute(pos, idx, o, d, ["kdtree"], t_min=0.05, t_max=2.0)


@pytest.mark.parametrize("mesh", ["box", "plane"])
def test_axis_aligned_rays_on_split_planes(mesh):
    """Axis-aligned meshes put candidate planes at vertex coordinates; rays with zero
    direction components and origins exactly on those planes (0 * inf = NaN in the slab
    test, t_split = 0 or undefined in the KD traversal) must still agree with brute force."""
    md = box((2.0, 1.0, 1.5)) if mesh == "box" else plane((2.0, 2.0), segments=6)
    pos = md.positions.astype(np.float32)
    idx = md.faces.astype(np.int32)
    rng = np.random.default_rng(40)
    coords = [np.unique(pos[:, a]) for a in range(3)]
    n = 3000
    o = np.stack([rng.choice(np.concatenate([c, [c.min() - 1, c.max() + 1]]), n)
                  for c in coords], axis=1).astype(np.float64)
    o += rng.uniform(-0.3, 0.3, (n, 3)) * (rng.random((n, 3)) < 0.3)
    d = rng.choice([-1.0, 0.0, 1.0], (n, 3)) * rng.uniform(0.5, 2.0, (n, 3))
    d[np.all(d == 0, axis=1), 1] = -1.0
    ref = check_against_brute(pos, idx, o, d, ["bvh", "kdtree"])
    assert np.mean(ref[0] >= 0) > 0.05


def grazing_edge_rays(pos, idx, seed=0, per_edge=3):
    """Rays aimed at the midpoints of the edges lying in a coordinate plane (the planes
    the KD-tree's SAH likes to split on), nearly in that plane: they cross it only beyond
    the hit, and hit the edge within Möller–Trumbore's TRI_BARY_EPS margin of both faces
    (the counterexample an edge-aimed ray probe found: origin
    (-0.1037, 2.9964, -8.8e-11), direction (0.0346, -0.9988, 2.9e-11) on the k=4
    icosphere)."""
    rng = np.random.default_rng(seed)
    e = np.unique(np.sort(np.concatenate([idx[:, [0, 1]], idx[:, [1, 2]], idx[:, [2, 0]]]), 1),
                  axis=0)
    p = pos.astype(np.float64)
    rays = []
    for a in range(3):
        on = (np.abs(p[e[:, 0], a]) < 1e-7) & (np.abs(p[e[:, 1], a]) < 1e-7)
        for i0, i1 in e[on]:
            m = 0.5 * (p[i0] + p[i1])
            for _ in range(per_edge):
                u = m + 0.3 * rng.normal(size=3)
                u[a] = 0.0
                o = m + 2.0 * u / np.linalg.norm(u)
                d = m - o
                o[a] = -rng.uniform(1e-11, 1e-10)
                d[a] = rng.uniform(1e-12, 0.5e-10)
                s = rng.choice([-1.0, 1.0])
                rays.append((*o, *d, s, a))
    out = np.array(rays)
    # mirror half of them to the other side of the plane
    for r in out:
        if r[6] < 0:
            a = int(r[7])
            r[a] = -r[a]
            r[3 + a] = -r[3 + a]
    return out[:, :6]


def test_grazing_rays_at_edges_in_split_planes_match_brute_force():
    """The closest hit is brute force's for rays along shared edges in split planes (a
    hit up to TRI_BARY_EPS outside a face lies across the plane from the face's cell: the
    split test must be inclusive in space)."""
    from cgrender.accel import brute_closest_hit

    pos, idx = ico(4)
    b, sp, nd, pr, depth = build_kdtree(pos, idx)
    sn = np.empty(depth + 2, np.int32)
    st = np.empty(2 * (depth + 2))
    rays = grazing_edge_rays(pos, idx)
    assert len(rays) >= 250
    bad = 0
    for r in rays:
        want = brute_closest_hit(pos, idx, *r, 0.0, INF)
        got = kd_closest_hit(b, sp, nd, pr, pos, idx, *r, 0.0, INF, sn, st)
        assert want[0] >= 0
        bad += (got[0], got[1]) != (want[0], want[1])
    assert bad == 0
    o = (-0.10371238, 2.99641031, -8.8e-11)
    d = (0.0345708, -0.9988034, 2.9e-11)
    assert (kd_closest_hit(b, sp, nd, pr, pos, idx, *o, *d, 0.0, INF, sn, st)[:2]
            == brute_closest_hit(pos, idx, *o, *d, 0.0, INF)[:2])


def test_rays_at_every_edge_midpoint_match_brute_force():
    """One ray from a random point outside at the midpoint of every edge of the k=4
    icosphere, and the grazing set above, through intersect_rays: same triangle, t and
    barycentrics as brute force, for every accel."""
    pos, idx = ico(4)
    e = np.unique(np.sort(np.concatenate([idx[:, [0, 1]], idx[:, [1, 2]], idx[:, [2, 0]]]), 1),
                  axis=0)
    mid = 0.5 * (pos[e[:, 0]].astype(np.float64) + pos[e[:, 1]])
    rng = np.random.default_rng(4)
    o = rng.normal(size=mid.shape)
    o *= 3.0 / np.linalg.norm(o, axis=1, keepdims=True)
    g = grazing_edge_rays(pos, idx, seed=1)
    o = np.concatenate([o, g[:, :3]])
    d = np.concatenate([mid - o[:len(mid)], g[:, 3:]])
    ref = check_against_brute(pos, idx, o, d, ["kdtree", "bvh", "bvh-median"])
    assert np.all(ref[0] >= 0)
