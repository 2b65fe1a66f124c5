"""Ray-triangle acceleration: one interface over brute force, a BVH and a KD-tree.

::

    # kind: "none" | "bvh" | "bvh-median" | "kdtree"
    accel = build_accel(positions, indices, kind="bvh")
    tri, t, b1, b2 = closest_hit(accel, positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max)
    blocked = any_hit(accel, positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max)
    tri, t, b1, b2 = intersect_rays(accel, positions, indices, origins, directions, t_min, t_max)

:class:`Accel` is a NamedTuple holding an integer ``kind`` tag and the arrays of every
structure (empty arrays for the unused ones), so its Numba type is the same whatever the
kind and one compiled kernel serves all three; :func:`closest_hit` and :func:`any_hit`
dispatch on the tag.  ``positions`` (n, 3) float32 and ``indices`` (m, 3) int32 are the
mesh the structure was built for (brute force and the KD-tree read triangles from them;
the BVH keeps its own leaf-ordered copy of the vertices).

Hit rule (every structure)
--------------------------
A ray ``o + t d`` (d need not be unit) hits triangle k when Möller–Trumbore
(:func:`~cgrender.accel.intersect.ray_triangle`, float64) accepts it with
``t_min < t < t_max``.  The closest hit is the smallest ``t``; among equal ``t`` the lowest
triangle index wins.  The BVH, the KD-tree and brute force feed the same float32
vertices to the same float64 test, and prune only on strict inequalities, so they return
the very same ``(tri, t, b1, b2)`` for every ray, ties included, whatever the thread
count.  On a miss ``tri = -1``, ``t = inf``, ``b1 = b2 = 0``.

Small meshes
------------
A BVH over at most ``SMALL_BVH_MAX`` (256) triangles is built in NumPy
(:mod:`.small_bvh`, about 35 us per triangle) instead of by the compiled build, which
costs 9-11 s of Numba compile on a cold cache; the layout and the traversal are the
same, and so are the hits (the rule above).  ``build_accel(..., compiled=True)`` forces
the compiled build (``cgrender warmup`` compiles it that way).

Hot loops
---------
:func:`closest_hit` and :func:`any_hit` allocate their traversal stack on every call.
Kernels that trace many rays should allocate a :class:`Scratch` once per chunk of rays
(:func:`new_scratch`) and call :func:`closest_hit_scratch` / :func:`any_hit_scratch`,
which LLVM inlines into the caller (@fused) (no per-ray allocation and no per-call reference
counting of the arrays, which on 2 threads contends on shared cache lines).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..core.jit import band, fused, hot, jit
from ..core.parallel import run_ranges
from .bvh import (
    BVH_MAX_LEAF,
    BVH_SAH_BINS,
    BVH_TRAVERSAL_COST,
    WIDE,
    build_bvh,
    bvh_any_hit,
    bvh_closest_hit_cost,
    collapse_wide,
    leaf_blocks,
)
from .intersect import ray_triangle
from .kdtree import build_kdtree, kd_any_hit, kd_closest_hit, kd_closest_hit_cost
from .packet import bvh_closest_packets, new_packet_scratch
from .ray_queue import CHUNK, take_chunk, worker_ranges
from .small_bvh import SMALL_BVH_MAX, build_small_bvh

ACCEL_NONE = 0
ACCEL_BVH = 1
ACCEL_KDTREE = 2

#: accepted ``kind`` strings of :func:`build_accel` -> (tag, BVH build method)
ACCEL_KINDS = {
    "none": (ACCEL_NONE, None),
    "bvh": (ACCEL_BVH, "sah"),
    "bvh-median": (ACCEL_BVH, "median"),
    "kdtree": (ACCEL_KDTREE, None),
}

class Accel(NamedTuple):
    """The arrays of every structure; the unused ones are empty (same type for every kind).

    kind        : ACCEL_NONE | ACCEL_BVH | ACCEL_KDTREE
    stack_size  : traversal stack entries needed (see :func:`new_scratch`)
    bvh_wide    : (N, 8 WIDE) float32, WIDE-wide BVH nodes (layout in :mod:`.bvh`)
    bvh_wide_i  : (N, 8 WIDE) int32, the same memory viewed as int32 (child / count lanes)
    bvh_tris    : (rows, 40) float32, the leaves' triangles (vertices and indices), four
                  slots a row as structure of arrays, each leaf from a new row (see
                  :func:`.bvh.leaf_blocks`)
    bvh_prims   : (m,) int32, triangle index of each leaf slot
    kd_bounds   : (2, 3) float64, padded scene box (lo, hi)
    kd_split    : (K,) float32, split position of interior nodes
    kd_node     : (K, 2) int32, (second child | leaf offset, -1 - axis | leaf count)
    kd_prims    : (R,) int32, triangle references of the leaves
    """

    kind: int
    stack_size: int
    bvh_wide: np.ndarray
    bvh_wide_i: np.ndarray
    bvh_tris: np.ndarray
    bvh_prims: np.ndarray
    kd_bounds: np.ndarray
    kd_split: np.ndarray
    kd_node: np.ndarray
    kd_prims: np.ndarray


class Scratch(NamedTuple):
    """Per-thread traversal scratch: stack_n (S,) int32, stack_t (2 S,) float64, te (WIDE,) f4,
    tb (16,) f8 (a leaf block's t, b1, b2 and triangle-index lanes)."""

    stack_n: np.ndarray
    stack_t: np.ndarray
    te: np.ndarray
    tb: np.ndarray


def _empty_bvh():
    w = np.zeros((0, 32), np.float32)
    return w, w.view(np.int32), np.zeros((0, 40), np.float32), np.zeros(0, np.int32)


def _empty_kd():
    return (np.zeros((2, 3), np.float64), np.zeros(0, np.float32), np.zeros((0, 2), np.int32),
            np.zeros(0, np.int32))


def empty_accel() -> Accel:
    """An Accel over no triangles (brute force over an empty mesh): the same Numba type as
    every built one, so it can stand in for one when compiling kernels ahead of the build."""
    return Accel(ACCEL_NONE, 4, *_empty_bvh(), *_empty_kd())


def build_accel(positions: np.ndarray, indices: np.ndarray, kind: str = "bvh", *,
                max_leaf: int = BVH_MAX_LEAF, n_bins: int = BVH_SAH_BINS,
                traversal_cost: float = BVH_TRAVERSAL_COST,
                compiled: bool | None = None) -> Accel:
    """Build the acceleration structure ``kind`` over a triangle mesh.

    positions : (n, 3) float32 (converted if not);  indices : (m, 3) int32
    kind      : "none" (brute force), "bvh" (binned SAH), "bvh-median" (median split),
                "kdtree" (binned-SAH KD-tree)
    max_leaf, n_bins, traversal_cost : BVH build parameters (see :mod:`.bvh`)
    compiled  : kind "bvh" only: True builds with the compiled kernels (:mod:`.bvh`),
                False in NumPy (:mod:`.small_bvh`, which compiles nothing: a cold
                cache's first small scene skips 9-11 s of compile), None (default) in
                NumPy for meshes of at most SMALL_BVH_MAX triangles.  Every build returns
                the same hits (the hit rule above); the trees may differ.
    """
    if kind not in ACCEL_KINDS:
        raise ValueError(f"unknown accel kind {kind!r}; expected one of {sorted(ACCEL_KINDS)}")
    tag, method = ACCEL_KINDS[kind]
    positions = np.ascontiguousarray(positions, dtype=np.float32)
    indices = np.ascontiguousarray(indices, dtype=np.int32)
    bvh = _empty_bvh()
    kd = _empty_kd()
    stack = 4
    m = indices.shape[0]
    small = m > 0 and method == "sah" and (not compiled if compiled is not None
                                           else m <= SMALL_BVH_MAX)
    if tag == ACCEL_BVH and small:
        wide, wide_i, blocks, prims, depth = build_small_bvh(positions, indices, max_leaf,
                                                             traversal_cost)
        bvh = (wide, wide_i, blocks, prims)
        stack = (WIDE - 1) * depth + 4
    elif tag == ACCEL_BVH:
        nodes, nodes_i, prims, _ = build_bvh(positions, indices, method, max_leaf=max_leaf,
                                                   n_bins=n_bins, traversal_cost=traversal_cost)
        wide, wide_i, depth = collapse_wide(nodes, nodes_i)
        bvh = (wide, wide_i, leaf_blocks(wide_i, prims, positions, indices), prims)
        stack = (WIDE - 1) * depth + 4  # each level pushes at most WIDE - 1 siblings
    elif tag == ACCEL_KDTREE:
        bounds, split, node, kprims, depth = build_kdtree(positions, indices)
        kd = (bounds, split, node, kprims)
        stack = depth + 2
    return Accel(tag, int(stack), *bvh, *kd)


# =============================================================================== kernels

def _scratch(accel) -> Scratch:
    s = accel.stack_size
    return Scratch(np.empty(s, np.int32), np.empty(2 * s, np.float64), np.empty(WIDE, np.float32),
                   np.empty(16, np.float64))


#: Traversal scratch for one thread (allocate once per chunk of rays), in a kernel
new_scratch = jit(_scratch)


def scratch(accel) -> Scratch:
    """:func:`new_scratch` for Python callers: the same arrays made by NumPy, so a warm
    render does not load a kernel (whose boxed return imports about ten Numba modules,
    ~60 ms) to make four arrays."""
    return _scratch(accel)


@hot
def brute_closest_hit(positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max):
    """Every triangle in index order -> (tri, t, b1, b2); the reference for the others."""
    best = -1
    best_t = t_max
    bb1 = 0.0
    bb2 = 0.0
    for k in range(indices.shape[0]):
        i0 = indices[k, 0]
        i1 = indices[k, 1]
        i2 = indices[k, 2]
        h, t, u, v = ray_triangle(ox, oy, oz, dx, dy, dz,
                                  positions[i0, 0], positions[i0, 1], positions[i0, 2],
                                  positions[i1, 0], positions[i1, 1], positions[i1, 2],
                                  positions[i2, 0], positions[i2, 1], positions[i2, 2],
                                  t_min, t_max)
        if h and t < best_t:      # index order: an equal t never replaces a lower index
            best = k
            best_t = t
            bb1 = u
            bb2 = v
    if best < 0:
        return -1, math.inf, 0.0, 0.0
    return best, best_t, bb1, bb2


@hot
def brute_any_hit(positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max):
    for k in range(indices.shape[0]):
        i0 = indices[k, 0]
        i1 = indices[k, 1]
        i2 = indices[k, 2]
        h, t, u, v = ray_triangle(ox, oy, oz, dx, dy, dz,
                                  positions[i0, 0], positions[i0, 1], positions[i0, 2],
                                  positions[i1, 0], positions[i1, 1], positions[i1, 2],
                                  positions[i2, 0], positions[i2, 1], positions[i2, 2],
                                  t_min, t_max)
        if h:
            return True
    return False


@fused
def closest_hit_scratch(accel, positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max,
                        scratch):
    """:func:`closest_hit` with caller-provided :class:`Scratch` (inlined into the caller)."""
    if accel.kind == ACCEL_BVH:
        # the counting traversal itself, counts dropped: one call per ray, as before
        tri, t, b1, b2, _nodes, _tests = bvh_closest_hit_cost(
            accel.bvh_wide, accel.bvh_wide_i, accel.bvh_tris,
            ox, oy, oz, dx, dy, dz, t_min, t_max, scratch.stack_n, scratch.stack_t, scratch.te,
            scratch.tb)
        return tri, t, b1, b2
    if accel.kind == ACCEL_KDTREE:
        return kd_closest_hit(accel.kd_bounds, accel.kd_split, accel.kd_node, accel.kd_prims,
                              positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max,
                              scratch.stack_n, scratch.stack_t)
    return brute_closest_hit(positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max)


@fused
def any_hit_scratch(accel, positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max,
                    scratch):
    """:func:`any_hit` with caller-provided :class:`Scratch` (inlined into the caller)."""
    if accel.kind == ACCEL_BVH:
        return bvh_any_hit(accel.bvh_wide, accel.bvh_wide_i, accel.bvh_tris,
                           ox, oy, oz, dx, dy, dz, t_min, t_max, scratch.stack_n, scratch.te,
                           scratch.tb)
    if accel.kind == ACCEL_KDTREE:
        return kd_any_hit(accel.kd_bounds, accel.kd_split, accel.kd_node, accel.kd_prims,
                          positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max,
                          scratch.stack_n, scratch.stack_t)
    return brute_any_hit(positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max)


@hot
def closest_hit_cost(accel, positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max,
                     scratch):
    """:func:`closest_hit_scratch` and what the search cost -> (tri, t, b1, b2, nodes,
    tests): ``nodes`` structure nodes visited (8-wide BVH nodes slab-tested, KD-tree
    nodes entered; 0 for brute force), ``tests`` ray-triangle tests run (every triangle
    for brute force).  The hit is the very one :func:`closest_hit` returns (the same
    traversal code, with counters).  For the ``--aov cost`` heat map (backends/trace)."""
    if accel.kind == ACCEL_BVH:
        return bvh_closest_hit_cost(accel.bvh_wide, accel.bvh_wide_i, accel.bvh_tris,
                                    ox, oy, oz, dx, dy, dz, t_min, t_max,
                                    scratch.stack_n, scratch.stack_t, scratch.te, scratch.tb)
    if accel.kind == ACCEL_KDTREE:
        return kd_closest_hit_cost(accel.kd_bounds, accel.kd_split, accel.kd_node,
                                   accel.kd_prims, positions, indices, ox, oy, oz, dx, dy, dz,
                                   t_min, t_max, scratch.stack_n, scratch.stack_t)
    tri, t, b1, b2 = brute_closest_hit(positions, indices, ox, oy, oz, dx, dy, dz,
                                       t_min, t_max)
    return tri, t, b1, b2, 0, indices.shape[0]


@jit
def closest_hit(accel, positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max):
    """Closest triangle hit with t_min < t < t_max -> (tri, t, b1, b2).

    tri : int, -1 on a miss;  t : float64 ray parameter (inf on a miss);  b1, b2 : float64
    barycentrics of P1 and P2 (hit point = (1 - b1 - b2) P0 + b1 P1 + b2 P2).  Equal t:
    the lowest triangle index.  Allocates its stack: see :func:`closest_hit_scratch`.
    """
    return closest_hit_scratch(accel, positions, indices, ox, oy, oz, dx, dy, dz,
                               t_min, t_max, new_scratch(accel))


@jit
def any_hit(accel, positions, indices, ox, oy, oz, dx, dy, dz, t_min, t_max):
    """True iff any triangle is hit with t_min < t < t_max (shadow rays: exits early)."""
    return any_hit_scratch(accel, positions, indices, ox, oy, oz, dx, dy, dz,
                           t_min, t_max, new_scratch(accel))


@hot
def _closest_loop(accel, positions, indices, origins, directions, t_min, t_max, start, end,
                  tri, tt, b1, b2, sc):
    """Closest hits of rays start..end into the output arrays, with the caller's scratch,
    for the KD-tree and brute force (the BVH has :func:`.packet.bvh_closest_packets`:
    this loop does not compile another copy of its walk).

    Compiled without reference counting: in a function that may allocate, Numba would
    incref and decref every array taken out of the Accel tuple on each ray, atomic
    updates on counters the threads share (140 ns per ray measured)."""
    for i in range(start, end):
        ox = np.float64(origins[i, 0])
        oy = np.float64(origins[i, 1])
        oz = np.float64(origins[i, 2])
        dx = np.float64(directions[i, 0])
        dy = np.float64(directions[i, 1])
        dz = np.float64(directions[i, 2])
        if accel.kind == ACCEL_KDTREE:
            k, t, u, v = kd_closest_hit(accel.kd_bounds, accel.kd_split, accel.kd_node,
                                        accel.kd_prims, positions, indices, ox, oy, oz,
                                        dx, dy, dz, t_min, t_max, sc.stack_n, sc.stack_t)
        else:
            k, t, u, v = brute_closest_hit(positions, indices, ox, oy, oz, dx, dy, dz,
                                           t_min, t_max)
        tri[i] = k
        tt[i] = t
        b1[i] = u
        b2[i] = v


@band
def _closest_worker(_w0, _w1, accel, positions, indices, origins, directions, t_min, t_max,
                    tri, tt, b1, b2, counter):
    """One thread of :func:`intersect_rays_into`: chunks of CHUNK rays taken from the
    shared ``counter`` (:mod:`.ray_queue`) until none is left, one scratch for all; the
    BVH traces them in packets of four consecutive rays (:mod:`.packet`)."""
    sc = new_scratch(accel)
    pk = new_packet_scratch(accel.stack_size)
    r = origins.shape[0]
    while True:
        start = take_chunk(counter) * CHUNK
        if start >= r:
            break
        end = min(r, start + CHUNK)
        if accel.kind == ACCEL_BVH:
            bvh_closest_packets(accel.bvh_wide, accel.bvh_wide_i, accel.bvh_tris, origins,
                                directions, t_min, t_max, start, end, tri, tt, b1, b2,
                                sc.stack_n, sc.stack_t, sc.te, sc.tb, pk)
        else:
            _closest_loop(accel, positions, indices, origins, directions, t_min, t_max,
                          start, end, tri, tt, b1, b2, sc)


def intersect_rays_into(accel, positions, indices, origins, directions, t_min, t_max,
                        tri, tt, b1, b2):
    """Closest hits of a batch of rays into caller-owned (r,) arrays ``tri`` (any integer
    type), ``tt``, ``b1``, ``b2`` (may be strided views, e.g. the columns of an (r, 2)
    array), on ``numba.get_num_threads()`` threads that take chunks of CHUNK rays as they
    finish (:mod:`.ray_queue`).  Each ray is independent, so the result does not depend
    on the thread count."""
    r = origins.shape[0]
    args = (accel, positions, indices, origins, directions, float(t_min), float(t_max),
            tri, tt, b1, b2, np.zeros(1, np.int64))
    run_ranges(_closest_worker, worker_ranges(r), args)


def intersect_rays(accel, positions, indices, origins, directions, t_min, t_max):
    """Closest hits of a batch of rays (see :func:`intersect_rays_into`).

    origins, directions : (r, 3) float32 or float64 (used as float64)
    returns tri (r,) int64 (-1: miss), t (r,) float64 (inf: miss), b1 (r,) f8, b2 (r,) f8
    (the types RayScene.intersect passes: one compiled variant of the ray kernel serves both).
    """
    r = origins.shape[0]
    tri = np.empty(r, np.int64)
    tt = np.empty(r, np.float64)
    b1 = np.empty(r, np.float64)
    b2 = np.empty(r, np.float64)
    intersect_rays_into(accel, positions, indices, origins, directions, t_min, t_max,
                        tri, tt, b1, b2)
    return tri, tt, b1, b2


@jit
def any_hit_rays(accel, positions, indices, origins, directions, t_min, t_max):
    """any_hit for a batch of rays -> (r,) bool (one thread: for tests and checks; a
    renderer calls any_hit_scratch from its own prange loop)."""
    r = origins.shape[0]
    out = np.empty(r, np.bool_)
    _occluded_loop(accel, positions, indices, origins, directions, t_min,
                   np.full(r, np.float64(t_max)), 0, r, out, new_scratch(accel))
    return out


@hot
def _occluded_loop(accel, positions, indices, origins, directions, t_min, t_max, start, end,
                   out, sc):
    """any_hit of rays start..end into ``out``, t_max per ray (no reference counting:
    see _closest_loop)."""
    for i in range(start, end):
        out[i] = any_hit_scratch(
            accel, positions, indices,
            np.float64(origins[i, 0]), np.float64(origins[i, 1]), np.float64(origins[i, 2]),
            np.float64(directions[i, 0]), np.float64(directions[i, 1]),
            np.float64(directions[i, 2]), t_min, np.float64(t_max[i]), sc)


@band
def _occluded_worker(_w0, _w1, accel, positions, indices, origins, directions, t_min, t_max,
                     out, counter):
    """One thread of :func:`occluded_rays` (see :func:`_closest_worker`)."""
    sc = new_scratch(accel)
    r = origins.shape[0]
    while True:
        start = take_chunk(counter) * CHUNK
        if start >= r:
            break
        _occluded_loop(accel, positions, indices, origins, directions, t_min, t_max, start,
                       min(r, start + CHUNK), out, sc)


def occluded_rays(accel, positions, indices, origins, directions, t_min, t_max):
    """Any hit of a batch of rays with ``t_min < t < t_max[i]`` -> (r,) bool, on the
    threads of :func:`intersect_rays_into` (the result does not depend on their number)."""
    r = origins.shape[0]
    out = np.empty(r, np.bool_)
    run_ranges(_occluded_worker, worker_ranges(r), (accel, positions, indices, origins, directions,
                                               float(t_min), t_max, out,
                                               np.zeros(1, np.int64)))
    return out


__all__ = [
    "ACCEL_NONE", "ACCEL_BVH", "ACCEL_KDTREE", "ACCEL_KINDS", "Accel", "Scratch",
    "build_accel", "SMALL_BVH_MAX", "empty_accel", "new_scratch", "scratch", "closest_hit",
    "any_hit", "closest_hit_scratch",
    "any_hit_scratch", "intersect_rays", "intersect_rays_into", "any_hit_rays", "occluded_rays",
    "brute_closest_hit", "closest_hit_cost",
]
