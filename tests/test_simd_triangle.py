"""The 4-lane leaf test against the scalar Möller–Trumbore it must equal bit for bit."""
import numpy as np
from numba import njit

from cgrender.accel import build_accel
from cgrender.accel.bvh import _W_CHILD, _W_COUNT, WIDE, leaf_range
from cgrender.accel.intersect import ray_triangle
from cgrender.accel.simd_triangle import BLOCK_ROW, tri4
from cgrender.geometry.primitives import icosphere


def _rows(tris):
    """(m, 9) float32 triangles -> rows of four lanes (the tri4 layout), indices 0..m-1."""
    m = len(tris)
    nb = (m + 3) // 4
    pad = np.zeros((4 * nb, 9), np.float32)
    pad[:m] = tris
    rows = np.zeros((nb, BLOCK_ROW), np.float32)
    rows[:, :36] = pad.reshape(nb, 4, 9).transpose(0, 2, 1).reshape(nb, 36)
    ids = np.full(4 * nb, -1, np.int32)
    ids[:m] = np.arange(m)
    rows.view(np.int32)[:, 36:] = ids.reshape(nb, 4)
    return rows


@njit(cache=False)
def _both(blocks, tris, rays, lane_out, scalar_out):
    buf = np.empty(16)
    for r in range(rays.shape[0]):
        ox, oy, oz, dx, dy, dz, t0, t1 = rays[r]
        for b in range(blocks.shape[0]):
            mask = tri4(blocks, b, ox, oy, oz, dx, dy, dz, t0, t1, buf)
            for c in range(4):
                k = 4 * b + c
                if k >= tris.shape[0]:
                    lane_out[r, k, 0] = (mask >> c) & 1    # padding lanes: must miss
                    continue
                p = tris[k]
                h, t, u, v = ray_triangle(ox, oy, oz, dx, dy, dz, p[0], p[1], p[2], p[3], p[4],
                                          p[5], p[6], p[7], p[8], t0, t1)
                scalar_out[r, k, 0] = 1.0 if h else 0.0
                scalar_out[r, k, 1] = t
                scalar_out[r, k, 2] = u
                scalar_out[r, k, 3] = v
                if (mask >> c) & 1:
                    lane_out[r, k, 0] = 1.0 if buf[12 + c] == k else -1.0
                    lane_out[r, k, 1] = buf[c]
                    lane_out[r, k, 2] = buf[4 + c]
                    lane_out[r, k, 3] = buf[8 + c]


def _case(seed=3, m=202, n_rays=1500):
    rng = np.random.default_rng(seed)
    tris = rng.normal(size=(m, 9)).astype(np.float32)
    tris[::7, 3:6] = tris[::7, 0:3]          # degenerate: P1 = P0
    tris[::11, 6:9] = tris[::11, 0:3]
    tris[::13, 2::3] = 0.0                   # in the plane z = 0
    rays = np.zeros((n_rays, 8))
    rays[:, :3] = rng.normal(size=(n_rays, 3)) * 3
    target = tris[rng.integers(0, m, n_rays)].reshape(n_rays, 3, 3).astype(np.float64)
    w = rng.dirichlet([1, 1, 1], n_rays)
    w[::5] = (0.5, 0.5, 0.0)                 # through an edge
    w[::9] = (1.0, 0.0, 0.0)                 # through a vertex
    rays[:, 3:6] = np.einsum("ri,rij->rj", w, target) - rays[:, :3]
    rays[::3, 3] = 0.0                       # zero direction components
    rays[::4, 4:6] = 0.0
    rays[::17, 3:6] = 0.0                    # zero direction
    rays[:, 7] = np.inf
    rays[::2, 7] = 1.0                       # hits at t = 1 are excluded (open interval)
    rays[::5, 6] = 1.0
    return tris, rays


def test_every_lane_equals_the_scalar_test():
    tris, rays = _case()
    blocks = _rows(tris)
    lane = np.zeros((len(rays), len(tris) + 3, 4))
    scalar = np.zeros((len(rays), len(tris) + 3, 4))
    _both(blocks, tris, rays, lane, scalar)
    hit = scalar[..., 0] > 0
    assert 1000 < hit.sum() < hit.size       # many hits and many misses
    assert np.array_equal(lane[..., 0] > 0, hit)
    assert np.array_equal(lane[hit], scalar[hit])   # t, b1, b2 bit for bit


def test_leaf_blocks_hold_each_leaf_from_a_new_row():
    md = icosphere(3)
    pos = md.positions.astype(np.float32)
    idx = md.faces.astype(np.int32)
    a = build_accel(pos, idx, "bvh")
    blocks, ids = a.bvh_tris, a.bvh_tris.view(np.int32)[:, 36:]
    wi = a.bvh_wide_i
    seen = []
    for k in range(wi.shape[0]):
        for q in range(WIDE):
            code = wi[k, _W_CHILD + q]
            if code >= 0:
                assert wi[k, _W_COUNT + q] == code          # node index (or 0: empty)
                continue
            off, cnt = leaf_range.py_func(code)
            row, cnt2 = leaf_range.py_func(wi[k, _W_COUNT + q])
            assert cnt2 == cnt
            for j in range(4 * ((cnt + 3) // 4)):
                b, c = row + j // 4, j % 4
                coords = blocks[b, [4 * i + c for i in range(9)]]
                if j < cnt:
                    t = a.bvh_prims[off + j]
                    assert ids[b, c] == t
                    assert np.array_equal(coords, pos[idx[t]].reshape(9))
                    seen.append(t)
                else:
                    assert ids[b, c] == 0 and not coords.any()      # padding never hits
    assert sorted(seen) == list(range(len(idx)))
