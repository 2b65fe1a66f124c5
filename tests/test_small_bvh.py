"""The NumPy BVH build of small meshes (accel/small_bvh.py) against the compiled build.

Both are valid trees over the same float32 vertices and the same leaf test, so every ray
must get bit-identical (tri, t, b1, b2) from either, ties included, and the same any-hit
answer; the layout must be the traversal's (every slot in exactly one leaf, boxes
holding their triangles, block codes addressing rows of four) and a refit over
unchanged positions must give the built arrays back bit for bit.
"""
import numpy as np
import pytest
from test_bvh import edge_vertex_rays, ico, random_rays, soup, tied_soup, wide_lanes

from cgrender.accel import SMALL_BVH_MAX, any_hit_rays, build_accel, intersect_rays
from cgrender.accel.bvh import LEAF_MAX, WIDE
from cgrender.accel.refit import refit_bvh


def _both(pos, idx, o, d, t_min=0.0, t_max=np.inf):
    small = build_accel(pos, idx, compiled=False)
    kern = build_accel(pos, idx, compiled=True)
    return (intersect_rays(small, pos, idx, o, d, t_min, t_max),
            intersect_rays(kern, pos, idx, o, d, t_min, t_max), small, kern)


@pytest.mark.parametrize("m", [1, 2, 5, 8, 9, 16, 17, 40, 150, SMALL_BVH_MAX])
def test_same_hits_as_the_compiled_build(m):
    pos, idx = soup(m, seed=m)
    o, d = random_rays(1500, seed=m + 1)
    for t_min, t_max in ((0.0, np.inf), (0.3, 1.7)):
        got, ref, small, kern = _both(pos, idx, o, d, t_min, t_max)
        for a, b in zip(got, ref):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(any_hit_rays(small, pos, idx, o, d, t_min, t_max),
                                      any_hit_rays(kern, pos, idx, o, d, t_min, t_max))
    if m >= 40:
        assert 0.1 < np.mean(ref[0] >= 0) < 0.99      # the rays do hit and miss


def test_ties_go_to_the_lowest_index():
    pos, idx = tied_soup()
    acc = build_accel(pos, idx, compiled=False)
    o = np.array([[5.2, 5.3, 10.0], [5.25, 5.25, -10.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(intersect_rays(acc, pos, idx, o, d, 0.0, np.inf)[0], [1, 1])


def test_edge_and_vertex_rays_never_slip_through():
    pos, idx = ico(1)
    o, d = edge_vertex_rays(pos, idx, 2000)
    got, ref, _, _ = _both(pos, idx, o, d)
    assert np.all(got[0] >= 0)
    np.testing.assert_array_equal(got[0], ref[0])


def test_layout_covers_every_triangle_once():
    W = WIDE
    pos, idx = soup(200, seed=3)
    acc = build_accel(pos, idx, compiled=False)
    wide, wide_i, tris, prims = acc.bvh_wide, acc.bvh_wide_i, acc.bvh_tris, acc.bvh_prims
    assert wide.ctypes.data % 64 == 0 and tris.ctypes.data % 64 == 0
    assert len(wide) > 1 and acc.stack_size >= (W - 1) + 4
    np.testing.assert_array_equal(np.sort(prims), np.arange(len(idx)))
    seen = np.zeros(len(idx), int)
    rows = 0
    for k, code, blk, lo, hi, off, n in wide_lanes(wide, wide_i):
        if code < 0:
            row = (-1 - blk) >> 4
            assert (-1 - blk) & 15 == n - 1 and n <= LEAF_MAX
            seen[off:off + n] += 1
            pts = pos[idx[prims[off:off + n]]].reshape(-1, 3)
            assert np.all(pts >= lo) and np.all(pts <= hi)
            for j in range(n):      # the block rows hold the leaf's triangles
                b, lane = row + j // 4, j % 4
                assert tris.view(np.int32)[b, 36 + lane] == prims[off + j]
                np.testing.assert_array_equal(tris[b, lane:36:4],
                                              pos[idx[prims[off + j]]].reshape(9))
            rows = max(rows, row + (n + 3) // 4)
        elif code > 0:
            assert code > k and blk == code
        else:
            assert np.all(lo == np.inf) and np.all(hi == -np.inf) and blk == 0
    np.testing.assert_array_equal(seen, 1)
    assert rows == len(tris)


def test_refit_of_the_same_positions_gives_the_same_arrays():
    pos, idx = soup(120, seed=4)
    acc = build_accel(pos, idx, compiled=False)
    again = refit_bvh(acc, pos, idx)
    np.testing.assert_array_equal(again.bvh_wide_i, acc.bvh_wide_i)
    np.testing.assert_array_equal(again.bvh_tris.view(np.int32), acc.bvh_tris.view(np.int32))


def test_default_build_picks_by_size():
    for m in (SMALL_BVH_MAX, SMALL_BVH_MAX + 1):
        pos, idx = soup(m, seed=5)
        small = build_accel(pos, idx, compiled=False)
        kern = build_accel(pos, idx, compiled=True)
        assert not np.array_equal(small.bvh_wide_i, kern.bvh_wide_i)    # the trees differ
        default = build_accel(pos, idx)
        want = kern if m > SMALL_BVH_MAX else small
        for a, b in zip(default[2:], want[2:]):
            np.testing.assert_array_equal(a.view(np.uint8), b.view(np.uint8))
    pos, idx = soup(20, seed=6)     # bvh-median is always the compiled build
    med = build_accel(pos, idx, "bvh-median", compiled=False)
    np.testing.assert_array_equal(med.bvh_wide_i,
                                  build_accel(pos, idx, "bvh-median").bvh_wide_i)
