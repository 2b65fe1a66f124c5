"""The 4-lane leaf test against the scalar Möller–Trumbore it must equal bit for bit."""
import numpy as np
from numba import njit

from cgrender.accel.bvh import leaf_blocks
from cgrender.accel.intersect import ray_triangle
from cgrender.accel.simd_triangle import tri4


@njit(cache=False)
def _both(blocks, tris, rays, lane_out, scalar_out):
    buf = np.empty(12)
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
                    lane_out[r, k, 0] = 1.0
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
    blocks = leaf_blocks(tris)
    assert blocks.shape == ((len(tris) + 3) // 4, 36)
    lane = np.zeros((len(rays), len(tris) + 3, 4))
    scalar = np.zeros((len(rays), len(tris) + 3, 4))
    _both(blocks, tris, rays, lane, scalar)
    hit = scalar[..., 0] > 0
    assert 1000 < hit.sum() < hit.size       # many hits and many misses
    assert np.array_equal(lane[..., 0] > 0, hit)
    assert np.array_equal(lane[hit], scalar[hit])   # t, b1, b2 bit for bit


def test_block_layout():
    tris = np.arange(5 * 9, dtype=np.float32).reshape(5, 9)
    b = leaf_blocks(tris)
    assert b.shape == (2, 36)
    for k in range(5):
        for j in range(9):
            assert b[k // 4, 4 * j + k % 4] == tris[k, j]
    assert not b[1, [4 * j + c for j in range(9) for c in (1, 2, 3)]].any()
