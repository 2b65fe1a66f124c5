"""A BVH over spheres (point-cloud points), built with the triangle BVH's builder.

Build: :func:`cgrender.accel.bvh.build_bvh` sees each sphere (c, r) as a degenerate
"triangle" with vertices ``c - r', c + r', c`` (``r' = r (1 + 1e-6)``, a margin for the
float32 vertices), whose bounding box is the sphere's box, so the binned-SAH builder and
its padded float32 node boxes are reused as they are.  Only its binary layout is used
(``nodes`` (N, 8) float32 / ``nodes_i`` int32 view; ``prims`` maps leaf slots to
sphere indices); see :mod:`cgrender.accel.bvh` for the layout.

Traversal (:func:`point_closest_hit`): binary, front to back: the two children are
slab-tested, the nearer is visited next and the other pushed with its entry distance;
a popped entry beyond the best hit is skipped.  Leaves test their spheres with
:func:`~cgrender.accel.intersect.ray_sphere` (the analytic-sphere test of the tracer),
and the closest hit is the smallest t, ties to the lowest sphere index, the same as a
brute-force loop over all spheres (:func:`brute_point_hit`).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..core.jit import jit
from .bvh import build_bvh
from .intersect import inv_dir, ray_sphere, slab_inv


class PointBVH(NamedTuple):
    nodes: np.ndarray      # (N, 8) float32 binary nodes (boxes)
    nodes_i: np.ndarray    # (N, 8) int32 view (children / leaf ranges)
    prims: np.ndarray      # (q,) int32 sphere index per leaf slot
    stack_size: int        # traversal stack entries needed


def build_point_bvh(center: np.ndarray, radius: np.ndarray, max_leaf: int = 4) -> PointBVH:
    """BVH over spheres center (q, 3), radius (q,) (see the module docstring)."""
    c = np.asarray(center, np.float64).reshape(-1, 3)
    r = (np.asarray(radius, np.float64).reshape(-1) * (1.0 + 1e-6))[:, None]
    q = c.shape[0]
    if q == 0:
        nodes = np.zeros((0, 8), np.float32)
        return PointBVH(nodes, nodes.view(np.int32), np.zeros(0, np.int32), 2)
    pos = np.empty((q, 3, 3), np.float32)
    pos[:, 0] = c - r
    pos[:, 1] = c + r
    pos[:, 2] = c
    idx = np.arange(3 * q, dtype=np.int32).reshape(q, 3)
    nodes, nodes_i, prims, depth = build_bvh(pos.reshape(-1, 3), idx, "sah",
                                                    max_leaf=max_leaf)
    return PointBVH(nodes, nodes_i, prims, int(depth) + 2)


@jit
def point_closest_hit(nodes, nodes_i, prims, center, radius, normal, ox, oy, oz, dx, dy, dz,
                      t_min, t_max, stack_n, stack_t):
    """Closest sphere hit with t_min < t < t_max -> (index or -1, t).
    normal (q, 3): oriented points (nonzero normal n) are one-sided: skipped when
    n . d > 0 (the ray sees their back); pass a (0, 3) array for two-sided spheres.
    stack_n (S,) int32 and stack_t (S,) float64 scratch, S = PointBVH.stack_size."""
    oriented = normal.shape[0] > 0
    best = -1
    best_t = t_max
    if nodes.shape[0] == 0:
        return -1, math.inf
    ix = inv_dir(dx)
    iy = inv_dir(dy)
    iz = inv_dir(dz)
    hit, te, _tx = slab_inv(ox, oy, oz, ix, iy, iz, nodes[0, 0], nodes[0, 1], nodes[0, 2],
                            nodes[0, 3], nodes[0, 4], nodes[0, 5], t_min, best_t)
    if not hit:
        return -1, math.inf
    sp = 0
    stack_n[0] = 0
    stack_t[0] = te
    sp = 1
    while sp > 0:
        sp -= 1
        k = stack_n[sp]
        if stack_t[sp] > best_t:
            continue
        while True:
            if nodes_i[k, 7] > 0:      # leaf
                off = nodes_i[k, 6]
                for j in range(off, off + nodes_i[k, 7]):
                    s = prims[j]
                    if oriented and (normal[s, 0] * dx + normal[s, 1] * dy
                                     + normal[s, 2] * dz) > 0.0:
                        continue
                    h, t = ray_sphere(ox, oy, oz, dx, dy, dz, center[s, 0], center[s, 1],
                                      center[s, 2], radius[s], t_min, best_t)
                    if h and (t < best_t or (t == best_t and s < best)):
                        best = s
                        best_t = t
                break
            a = k + 1
            b = nodes_i[k, 6]
            ha, ta, _ = slab_inv(ox, oy, oz, ix, iy, iz, nodes[a, 0], nodes[a, 1], nodes[a, 2],
                                 nodes[a, 3], nodes[a, 4], nodes[a, 5], t_min, best_t)
            hb, tb, _ = slab_inv(ox, oy, oz, ix, iy, iz, nodes[b, 0], nodes[b, 1], nodes[b, 2],
                                 nodes[b, 3], nodes[b, 4], nodes[b, 5], t_min, best_t)
            if ha and hb:
                if tb < ta:
                    a, b = b, a
                    ta, tb = tb, ta
                stack_n[sp] = b
                stack_t[sp] = tb
                sp += 1
                k = a
            elif ha:
                k = a
            elif hb:
                k = b
            else:
                break
    if best < 0:
        return -1, math.inf
    return best, best_t


@jit
def brute_point_hit(center, radius, normal, ox, oy, oz, dx, dy, dz, t_min, t_max):
    """Every sphere in index order -> (index or -1, t): the reference for the BVH."""
    best = -1
    best_t = t_max
    oriented = normal.shape[0] > 0
    for s in range(radius.shape[0]):
        if oriented and normal[s, 0] * dx + normal[s, 1] * dy + normal[s, 2] * dz > 0.0:
            continue
        h, t = ray_sphere(ox, oy, oz, dx, dy, dz, center[s, 0], center[s, 1], center[s, 2],
                          radius[s], t_min, best_t)
        if h and t < best_t:
            best = s
            best_t = t
    if best < 0:
        return -1, math.inf
    return best, best_t


@jit
def point_hits(bvh_nodes, bvh_nodes_i, prims, stack_size, center, radius, normal, origins,
               directions, t_min, t_max):
    """Closest sphere hits of a batch of rays -> (index (r,) int32, t (r,) float64)."""
    r = origins.shape[0]
    idx = np.empty(r, np.int32)
    tt = np.empty(r)
    sn = np.empty(stack_size, np.int32)
    st = np.empty(stack_size)
    for i in range(r):
        k, t = point_closest_hit(bvh_nodes, bvh_nodes_i, prims, center, radius, normal,
                                 origins[i, 0], origins[i, 1], origins[i, 2],
                                 directions[i, 0], directions[i, 1], directions[i, 2],
                                 t_min, t_max, sn, st)
        idx[i] = k
        tt[i] = t
    return idx, tt
