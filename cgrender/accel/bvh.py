"""Bounding volume hierarchy: binned-SAH or median build, 8-wide traversal layout.

Build
-----
Every triangle is reduced to its bounding box (an ``@njit`` pass); its centroid is the
box centre.  The builder (``@njit``, explicit work stack, no recursion) splits a node's
triangles into two parts:

- ``"sah"`` (default): binned surface-area heuristic (Wald 2007, pbrt-v3 4.3.2).  The
  centroid bounds of the node are cut into ``n_bins`` (16) equal bins on each axis; every
  boundary between bins is a candidate, scored as::

      cost = C_trav + C_isect * (A_L N_L + A_R N_R) / A          (A: half surface areas)

  against the leaf cost ``C_isect N`` (``C_isect = 1``, ``C_trav = traversal_cost``).
  A node with ``N <= max_leaf`` triangles becomes a leaf when that is no dearer than the
  best split; bigger nodes always split.  Nodes of up to 16 triangles score all N - 1
  splits of the centroid order on each axis exactly instead of binning; nodes of 32,768
  or more bin an evenly strided sample of ~16k triangles (the partition still classifies
  every triangle).  Triangles whose centroids coincide (no candidate) are halved.
- ``"median"``: the textbook split (Shirley, *Fundamentals of Computer Graphics*): along
  the longest axis of the node's box, at the median triangle by centroid (quickselect), so
  both children get half; leaves at ``N <= max_leaf``.

Meshes of 200k triangles or more split the first three levels serially; the resulting
subtrees (up to 8) are built in parallel (``prange``), each into its own reserved slice of
the node array, and the slices are compacted afterwards, so the tree does not depend on
the thread count.

Binary layout (depth-first, 32-byte nodes: what :func:`build_bvh` returns)
-------------------------------------------------------------------------
``nodes`` (N, 8) float32 and ``nodes_i``, an int32 view of the same memory::

    nodes[k, 0:3] = lo xyz, nodes[k, 3:6] = hi xyz     (float32, padded outwards)
    interior: nodes_i[k, 6] = index of the second child  (first child = k + 1)
              nodes_i[k, 7] = -1 - split axis            (< 0 marks an interior node)
    leaf:     nodes_i[k, 6] = offset into prims,         nodes_i[k, 7] = count (> 0)

``prims`` (m,) int32 lists the triangle indices in leaf order; the traversal's copy of
their vertices is made after the collapse (:func:`leaf_blocks`).  Boxes are padded by
``ACCEL_BOX_PAD_REL`` of their largest extent plus one float32 ulp, which keeps the slab
test conservative.

Traversal (on the 8-wide collapse, see below)
---------------------------------------------
The binary tree is collapsed into 8-wide nodes of 256 bytes (:func:`collapse_wide`); a
visit slab-tests the eight child boxes at once in float32 with explicit 8-lane vector
instructions (:mod:`.simd_slab`, which returns the hit lanes as a bit mask), with
directed rounding that keeps the test conservative (see :func:`_ray32`).  On the
1.3M-triangle icosphere a primary ray visits 8.9 wide nodes and 9.1 triangles with the
default leaves (at most 8 triangles, C_trav = 3: a leaf's triangles are tested four per
SIMD pass, so bigger leaves than the scalar test's 4 pay); with leaves of at most 4 and
C_trav = 1 it was 10.3 nodes and 3.9 triangles, against 14.9 nodes with 4-wide nodes and
about 2.3x as many binary ones.  Closest hit: one hit
child is visited next directly; of several, the nearest by entry distance is visited
next and the others are pushed in order; a popped entry beyond the best hit is skipped,
so a hit ends the search only when nothing pending can be nearer.  Any hit returns at
the first accepted triangle.  Leaves test four triangles at a time in float64 SIMD
(:func:`leaf_blocks`, :mod:`.simd_triangle`), bit-identical to the scalar test.
"""
from __future__ import annotations

import math

import numpy as np
from numba import prange
from numba.cpython.unsafe.numbers import trailing_zeros

from ..core.constants import ACCEL_BOX_PAD_REL, BOX_T_REL
from ..core.jit import fused, hot, jit, parallel
from .intersect import inv_dir
from .simd_slab import make_wide_slab
from .simd_triangle import BLOCK_ROW
from .simd_triangle import tri4 as _tri4

#: default maximum triangles per leaf (two blocks of the 4-lane leaf test)
BVH_MAX_LEAF = 8
#: default number of SAH bins per axis
BVH_SAH_BINS = 16
#: SAH cost of one traversal step relative to one triangle test (C_trav / C_isect); 3 since
#: the leaves test four triangles per SIMD pass (per thread against Embree, 1.3M triangles:
#: 0.70x at max_leaf 4, C_trav 1; 0.76x at 8, 3; k=6 0.71 -> 0.75, bunny 0.69 -> 0.71)
BVH_TRAVERSAL_COST = 3.0

# The build kernels take the method as ``median``: None for "sah", True for "median".
# Numba prunes ``if median is not None`` when the argument's type is None, so an SAH
# build (the default) compiles a variant of the builder without the median split (Numba
# prunes on None only: a median build's variant keeps the SAH code, never run).

# how many levels the serial top of the build splits before the subtrees go parallel
_PARALLEL_LEVELS = 3
_PARALLEL_MIN = 200_000


# =============================================================================== build
#
# A node's ``bounds`` are 12 float32: [0:3] box lo, [3:6] box hi, [6:9] centroid lo,
# [9:12] centroid hi.  The work arrays are ``box`` (m, 6) float32 (triangle box lo, hi)
# and ``prim`` (m,) int32, permuted in place so that every node owns a contiguous range
# of rows (sequential memory access at every level).  The centroid is the box centre.

_SMALL = 16         # nodes up to this size evaluate SAH exactly (sorted sweep), not by bins
_SAMPLE_N = 16384   # nodes of 2 _SAMPLE_N triangles or more bin a sample of about this size


@jit
def _half_area(lx, ly, lz, hx, hy, hz):
    ex = hx - lx
    ey = hy - ly
    ez = hz - lz
    return ex * ey + ey * ez + ez * ex


@jit
def _swap(box, prim, i, j):
    for a in range(6):
        tmp = box[i, a]
        box[i, a] = box[j, a]
        box[j, a] = tmp
    tp = prim[i]
    prim[i] = prim[j]
    prim[j] = tp


@jit
def triangle_boxes_kernel(positions, indices, box):
    """box[k] = (lo xyz, hi xyz) of triangle k.  positions (n, 3) f4, indices (m, 3) i4."""
    for k in range(indices.shape[0]):
        i0 = indices[k, 0]
        i1 = indices[k, 1]
        i2 = indices[k, 2]
        for a in range(3):
            x0 = positions[i0, a]
            x1 = positions[i1, a]
            x2 = positions[i2, a]
            box[k, a] = min(x0, min(x1, x2))
            box[k, 3 + a] = max(x0, max(x1, x2))


@jit
def _range_bounds(box, start, end, out):
    """out[0:12] = node bounds (box lo, hi, centroid lo, hi) of rows start..end."""
    for a in range(3):
        out[a] = np.inf
        out[3 + a] = -np.inf
        out[6 + a] = np.inf
        out[9 + a] = -np.inf
    for i in range(start, end):
        for a in range(3):
            lo = box[i, a]
            hi = box[i, 3 + a]
            c = (lo + hi) * np.float32(0.5)
            out[a] = min(out[a], lo)
            out[3 + a] = max(out[3 + a], hi)
            out[6 + a] = min(out[6 + a], c)
            out[9 + a] = max(out[9 + a], c)


@jit
def _scratch(n_bins):
    nb = max(n_bins, 2)
    ns = max(nb, _SMALL)
    return (np.empty((2, 3 * nb, 6), np.float32),     # 2 interleaved bin sets: lo, hi
            np.empty((2, 3 * nb), np.int64),          # their counts
            np.empty(ns), np.empty(ns, np.int64),     # right-sweep areas and counts
            np.empty((3, _SMALL), np.int64),          # small nodes: sorted order per axis
            np.empty(_SMALL), np.empty((_SMALL, 6), np.float32), np.empty(_SMALL, np.int32))


@jit
def _small_split(box, prim, s, e, bounds, max_leaf, c_trav, scr, child):
    """Exact SAH over all n - 1 splits of the centroid-sorted order (n <= _SMALL).

    Returns (mid, axis); mid = 0 means "make a leaf".  child[0], child[1] get the bounds.
    """
    bins, cnt, rarea, rcount, order, key, tbox, tprim = scr
    n = e - s
    area = _half_area(bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5])
    if n == 2:
        # the only split is one triangle per child
        a0 = _half_area(box[s, 0], box[s, 1], box[s, 2], box[s, 3], box[s, 4], box[s, 5])
        a1 = _half_area(box[e - 1, 0], box[e - 1, 1], box[e - 1, 2],
                        box[e - 1, 3], box[e - 1, 4], box[e - 1, 5])
        if n <= max_leaf:
            split_cost = c_trav + ((a0 + a1) / area if area > 0.0 else 2.0)
            if 2.0 <= split_cost:
                return 0, 0
        axis = 0
        gap = -1.0
        for side in range(2):
            r = s + side
            for c in range(3):
                child[side, c] = box[r, c]
                child[side, 3 + c] = box[r, 3 + c]
                cc = (box[r, c] + box[r, 3 + c]) * np.float32(0.5)
                child[side, 6 + c] = cc
                child[side, 9 + c] = cc
        for c in range(3):
            g = abs(child[1, 6 + c] - child[0, 6 + c])
            if g > gap:
                gap = g
                axis = c
        return s + 1, axis
    best_cost = np.inf
    best_axis = 0
    best_k = 0
    for a in range(3):
        # sort by (centroid, row), deterministic, by counting ranks: branch-free, which
        # beats an insertion sort on these tiny random inputs (its compares mispredict)
        for k in range(n):
            key[k] = box[s + k, a] + box[s + k, 3 + a]
        for i in range(n):
            ki = key[i]
            rank = 0
            for j in range(n):
                kj = key[j]
                rank += (kj < ki) | ((kj == ki) & (j < i))
            order[a, rank] = i
        # right sweep
        x0 = np.inf
        y0 = np.inf
        z0 = np.inf
        x1 = -np.inf
        y1 = -np.inf
        z1 = -np.inf
        for k in range(n - 1, 0, -1):
            r = s + order[a, k]
            x0 = min(x0, box[r, 0])
            y0 = min(y0, box[r, 1])
            z0 = min(z0, box[r, 2])
            x1 = max(x1, box[r, 3])
            y1 = max(y1, box[r, 4])
            z1 = max(z1, box[r, 5])
            rarea[k] = _half_area(x0, y0, z0, x1, y1, z1)
        x0 = np.inf
        y0 = np.inf
        z0 = np.inf
        x1 = -np.inf
        y1 = -np.inf
        z1 = -np.inf
        for k in range(n - 1):      # left = sorted 0..k
            r = s + order[a, k]
            x0 = min(x0, box[r, 0])
            y0 = min(y0, box[r, 1])
            z0 = min(z0, box[r, 2])
            x1 = max(x1, box[r, 3])
            y1 = max(y1, box[r, 4])
            z1 = max(z1, box[r, 5])
            cost = _half_area(x0, y0, z0, x1, y1, z1) * (k + 1) + rarea[k + 1] * (n - 1 - k)
            if cost < best_cost:
                best_cost = cost
                best_axis = a
                best_k = k
    if n <= max_leaf:
        split_cost = c_trav + (best_cost / area if area > 0.0 else float(n))
        if float(n) <= split_cost:
            return 0, 0
    for k in range(n):
        r = s + order[best_axis, k]
        for c in range(6):
            tbox[k, c] = box[r, c]
        tprim[k] = prim[r]
    for k in range(n):
        for c in range(6):
            box[s + k, c] = tbox[k, c]
        prim[s + k] = tprim[k]
    mid = s + best_k + 1
    _range_bounds(box, s, mid, child[0])
    _range_bounds(box, mid, e, child[1])
    return mid, best_axis


@jit
def _binned_split(box, prim, s, e, bounds, n_bins, max_leaf, c_trav, scr, child):
    """Binned SAH (n_bins per axis over the centroid bounds) and in-place partition.

    Big nodes bin into two interleaved bin sets (even and odd rows) that are merged
    afterwards: consecutive triangles of a mesh often fall into the same bin, and one set
    would serialise on the load-min-store chain of that bin.

    Returns (mid, axis); mid = 0 means "make a leaf".  child[0], child[1] get the bounds:
    the boxes from the bins, the centroid bounds tracked during the partition.
    """
    bins, cnt, rarea, rcount, order, key, tbox, tprim = scr
    n = e - s
    nb = n_bins
    nq = 2 if n >= 1024 else 1
    for q in range(nq):
        for r in range(3 * nb):
            cnt[q, r] = 0
            for c in range(3):
                bins[q, r, c] = np.inf
                bins[q, r, 3 + c] = -np.inf
    m0 = bounds[6]
    m1 = bounds[7]
    m2 = bounds[8]
    e0 = bounds[9] - m0
    e1 = bounds[10] - m1
    e2 = bounds[11] - m2
    f = np.float32(nb * (1.0 - 1e-6))
    s0 = f / e0 if e0 > 0 else np.float32(0.0)
    s1 = f / e1 if e1 > 0 else np.float32(0.0)
    s2 = f / e2 if e2 > 0 else np.float32(0.0)
    top = nb - 1
    # ---- binning (two bin sets, alternating rows, to break store-load chains)
    qmask = nq - 1
    # big nodes: bin an evenly strided sample of about _SAMPLE_N triangles (the SAH
    # estimate barely changes; the partition below still classifies every row)
    step = n // _SAMPLE_N if n >= 2 * _SAMPLE_N else 1
    for i in range(s, e, step):
        q = i & qmask if step == 1 else (i // step) & qmask
        l0 = box[i, 0]
        l1 = box[i, 1]
        l2 = box[i, 2]
        h0 = box[i, 3]
        h1 = box[i, 4]
        h2 = box[i, 5]
        for a in range(3):
            if a == 0:
                b = int(((l0 + h0) * np.float32(0.5) - m0) * s0)
            elif a == 1:
                b = int(((l1 + h1) * np.float32(0.5) - m1) * s1)
            else:
                b = int(((l2 + h2) * np.float32(0.5) - m2) * s2)
            b = min(max(b, 0), top)
            r = a * nb + b
            cnt[q, r] += 1
            bins[q, r, 0] = min(bins[q, r, 0], l0)
            bins[q, r, 1] = min(bins[q, r, 1], l1)
            bins[q, r, 2] = min(bins[q, r, 2], l2)
            bins[q, r, 3] = max(bins[q, r, 3], h0)
            bins[q, r, 4] = max(bins[q, r, 4], h1)
            bins[q, r, 5] = max(bins[q, r, 5], h2)
    if nq == 2:
        for r in range(3 * nb):
            cnt[0, r] += cnt[1, r]
            for c in range(3):
                bins[0, r, c] = min(bins[0, r, c], bins[1, r, c])
                bins[0, r, 3 + c] = max(bins[0, r, 3 + c], bins[1, r, 3 + c])
    # ---- SAH sweep
    area = _half_area(bounds[0], bounds[1], bounds[2], bounds[3], bounds[4], bounds[5])
    best_cost = np.inf
    best_axis = -1
    best_bin = -1
    for a in range(3):
        if (a == 0 and s0 == 0) or (a == 1 and s1 == 0) or (a == 2 and s2 == 0):
            continue
        x0 = np.inf
        y0 = np.inf
        z0 = np.inf
        x1 = -np.inf
        y1 = -np.inf
        z1 = -np.inf
        c = 0
        for k in range(nb - 1, 0, -1):
            r = a * nb + k
            if cnt[0, r] > 0:
                c += cnt[0, r]
                x0 = min(x0, bins[0, r, 0])
                y0 = min(y0, bins[0, r, 1])
                z0 = min(z0, bins[0, r, 2])
                x1 = max(x1, bins[0, r, 3])
                y1 = max(y1, bins[0, r, 4])
                z1 = max(z1, bins[0, r, 5])
            rcount[k] = c
            rarea[k] = _half_area(x0, y0, z0, x1, y1, z1) if c > 0 else 0.0
        x0 = np.inf
        y0 = np.inf
        z0 = np.inf
        x1 = -np.inf
        y1 = -np.inf
        z1 = -np.inf
        c = 0
        for k in range(nb - 1):      # split between bin k and k + 1
            r = a * nb + k
            if cnt[0, r] > 0:
                c += cnt[0, r]
                x0 = min(x0, bins[0, r, 0])
                y0 = min(y0, bins[0, r, 1])
                z0 = min(z0, bins[0, r, 2])
                x1 = max(x1, bins[0, r, 3])
                y1 = max(y1, bins[0, r, 4])
                z1 = max(z1, bins[0, r, 5])
            if c == 0 or rcount[k + 1] == 0:
                continue
            cost = _half_area(x0, y0, z0, x1, y1, z1) * c + rarea[k + 1] * rcount[k + 1]
            if cost < best_cost:
                best_cost = cost
                best_axis = a
                best_bin = k
    if best_axis < 0:
        # all centroids coincide: no candidate; halve by position
        if n <= max_leaf:
            return 0, 0
        mid = s + n // 2
        _range_bounds(box, s, mid, child[0])
        _range_bounds(box, mid, e, child[1])
        return mid, 0
    if n <= max_leaf:
        split_cost = c_trav + (best_cost / area if area > 0.0 else float(n))
        if float(n) <= split_cost:
            return 0, 0
    # ---- children boxes from the bins
    a = best_axis
    for side in range(2):
        for c in range(3):
            child[side, c] = np.inf
            child[side, 3 + c] = -np.inf
            child[side, 6 + c] = np.inf
            child[side, 9 + c] = -np.inf
    for k in range(nb):
        r = a * nb + k
        if cnt[0, r] == 0:
            continue
        side = 0 if k <= best_bin else 1
        for c in range(3):
            child[side, c] = min(child[side, c], bins[0, r, c])
            child[side, 3 + c] = max(child[side, 3 + c], bins[0, r, 3 + c])
    # ---- partition: rows whose centroid bin <= best_bin first; track centroid bounds
    if a == 0:
        ma = m0
        sa = s0
    elif a == 1:
        ma = m1
        sa = s1
    else:
        ma = m2
        sa = s2
    i = s
    j = e - 1
    while True:
        while i <= j:
            b = min(max(int(((box[i, a] + box[i, 3 + a]) * np.float32(0.5) - ma) * sa), 0), top)
            if b > best_bin:
                break
            for c in range(3):
                cc = (box[i, c] + box[i, 3 + c]) * np.float32(0.5)
                child[0, 6 + c] = min(child[0, 6 + c], cc)
                child[0, 9 + c] = max(child[0, 9 + c], cc)
            i += 1
        while i <= j:
            b = min(max(int(((box[j, a] + box[j, 3 + a]) * np.float32(0.5) - ma) * sa), 0), top)
            if b <= best_bin:
                break
            for c in range(3):
                cc = (box[j, c] + box[j, 3 + c]) * np.float32(0.5)
                child[1, 6 + c] = min(child[1, 6 + c], cc)
                child[1, 9 + c] = max(child[1, 9 + c], cc)
            j -= 1
        if i >= j:
            break
        _swap(box, prim, i, j)
    if i == s or i == e:     # cannot happen (bins and partition agree); stay safe
        mid = s + n // 2
        _range_bounds(box, s, mid, child[0])
        _range_bounds(box, mid, e, child[1])
        return mid, a
    if step > 1:             # the bins saw a sample: exact child bounds by a pass
        _range_bounds(box, s, i, child[0])
        _range_bounds(box, i, e, child[1])
    return i, a


@jit
def _median_split(box, prim, s, e, bounds, max_leaf, child):
    """Quickselect rows s..e so that the median by centroid on the longest axis of the
    node box splits them in halves -> (mid, axis); mid = 0 means "make a leaf"."""
    n = e - s
    if n <= max_leaf:
        return 0, 0
    a = 0
    ext = bounds[3] - bounds[0]
    for k in range(1, 3):
        ek = bounds[3 + k] - bounds[k]
        if ek > ext:
            ext = ek
            a = k
    mid = s + n // 2
    lo = s
    hi = e - 1
    while hi > lo:
        # median-of-three pivot value (deterministic); Hoare partition (Wirth's select)
        m = (lo + hi) // 2
        ca = box[lo, a] + box[lo, 3 + a]
        cb = box[m, a] + box[m, 3 + a]
        cc = box[hi, a] + box[hi, 3 + a]
        if ca < cb:
            if cb < cc:
                piv = cb
            elif ca < cc:
                piv = cc
            else:
                piv = ca
        else:
            if ca < cc:
                piv = ca
            elif cb < cc:
                piv = cc
            else:
                piv = cb
        i = lo
        j = hi
        while i <= j:
            while box[i, a] + box[i, 3 + a] < piv:
                i += 1
            while box[j, a] + box[j, 3 + a] > piv:
                j -= 1
            if i <= j:
                _swap(box, prim, i, j)
                i += 1
                j -= 1
        if mid <= j:
            hi = j
        elif mid >= i:
            lo = i
        else:
            break
    _range_bounds(box, s, mid, child[0])
    _range_bounds(box, mid, e, child[1])
    return mid, a


@jit
def _split(box, prim, s, e, bounds, median, n_bins, max_leaf, c_trav, scr, child):
    n = e - s
    if n <= 1:
        return 0, 0
    if median is not None:      # pruned at compile time (the type of median)
        return _median_split(box, prim, s, e, bounds, max_leaf, child)
    if n <= _SMALL:
        return _small_split(box, prim, s, e, bounds, max_leaf, c_trav, scr, child)
    return _binned_split(box, prim, s, e, bounds, n_bins, max_leaf, c_trav, scr, child)


@jit
def _build_range(box, prim, start, end, bounds0, first_node, node_box, node_a, node_b,
                 median, n_bins, max_leaf, c_trav, depth0):
    """Build the subtree over rows start..end into nodes first_node, first_node + 1, ...

    Returns (number of nodes written, maximum depth).  Depth-first pre-order: a node's
    first child is the next node written; the second child's index is filled in when its
    work item is popped.
    """
    cap = 64
    st_i = np.empty((cap, 4), np.int64)       # start, end, parent, depth
    st_f = np.empty((cap, 12), np.float32)    # bounds
    st_i[0, 0] = start
    st_i[0, 1] = end
    st_i[0, 2] = -1
    st_i[0, 3] = depth0
    for c in range(12):
        st_f[0, c] = bounds0[c]
    sp = 1
    nn = first_node
    max_depth = depth0
    bounds = np.empty(12, np.float32)
    child = np.empty((2, 12), np.float32)
    scr = _scratch(n_bins)
    while sp > 0:
        sp -= 1
        s = st_i[sp, 0]
        e = st_i[sp, 1]
        parent = st_i[sp, 2]
        d = st_i[sp, 3]
        for c in range(12):
            bounds[c] = st_f[sp, c]
        while True:
            k = nn
            nn += 1
            if parent >= 0:
                node_a[parent] = k
            for c in range(6):
                node_box[k, c] = bounds[c]
            mid, axis = _split(box, prim, s, e, bounds, median, n_bins, max_leaf, c_trav,
                               scr, child)
            if mid == 0:
                node_a[k] = s
                node_b[k] = e - s
                max_depth = max(max_depth, d)
                break
            node_b[k] = -1 - axis
            if sp == cap:
                cap *= 2
                st_i = _grow2(st_i, cap)
                st_f = _grow2(st_f, cap)
            st_i[sp, 0] = mid
            st_i[sp, 1] = e
            st_i[sp, 2] = k
            st_i[sp, 3] = d + 1
            for c in range(12):
                st_f[sp, c] = child[1, c]
                bounds[c] = child[0, c]
            sp += 1
            e = mid
            parent = -1
            d += 1
    return nn - first_node, max_depth


@jit
def _grow2(a, cap):
    """A copy of the 2-d array a with cap rows (explicit loops: slice assignment is slow
    to compile in Numba)."""
    b = np.empty((cap, a.shape[1]), a.dtype)
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            b[i, j] = a[i, j]
    return b


@jit
def _split_top(box, prim, median, n_bins, max_leaf, c_trav, levels):
    """Split all rows for ``levels`` levels -> the top nodes in depth-first order.

    Returns (bounds (t, 12), a, b, kind, depth) where kind 0 is an interior node (a = top
    index of the second child, b = -1 - axis), 1 a leaf (a = offset, b = count) and 2 a
    pending subtree over rows a..b.
    """
    m = box.shape[0]
    cap = 2 ** (levels + 2)
    tb = np.empty((cap, 12), np.float32)
    ta = np.zeros(cap, np.int64)
    tc = np.zeros(cap, np.int64)
    tk = np.zeros(cap, np.int64)
    td = np.zeros(cap, np.int64)
    st_i = np.empty((cap, 4), np.int64)
    st_f = np.empty((cap, 12), np.float32)
    bounds = np.empty(12, np.float32)
    child = np.empty((2, 12), np.float32)
    scr = _scratch(n_bins)
    _range_bounds(box, 0, m, bounds)
    st_i[0, 0] = 0
    st_i[0, 1] = m
    st_i[0, 2] = -1
    st_i[0, 3] = 0
    for c in range(12):
        st_f[0, c] = bounds[c]
    sp = 1
    nn = 0
    while sp > 0:
        sp -= 1
        s = st_i[sp, 0]
        e = st_i[sp, 1]
        parent = st_i[sp, 2]
        d = st_i[sp, 3]
        for c in range(12):
            bounds[c] = st_f[sp, c]
        while True:
            k = nn
            nn += 1
            if parent >= 0:
                ta[parent] = k
            td[k] = d
            for c in range(12):
                tb[k, c] = bounds[c]
            if d >= levels:
                tk[k] = 2
                ta[k] = s
                tc[k] = e
                break
            mid, axis = _split(box, prim, s, e, bounds, median, n_bins, max_leaf, c_trav,
                               scr, child)
            if mid == 0:
                tk[k] = 1
                ta[k] = s
                tc[k] = e - s
                break
            tk[k] = 0
            tc[k] = -1 - axis
            st_i[sp, 0] = mid
            st_i[sp, 1] = e
            st_i[sp, 2] = k
            st_i[sp, 3] = d + 1
            for c in range(12):
                st_f[sp, c] = child[1, c]
                bounds[c] = child[0, c]
            sp += 1
            e = mid
            parent = -1
            d += 1
    return tb[:nn], ta[:nn], tc[:nn], tk[:nn], td[:nn]


@parallel
def _build_parallel(box, prim, median, n_bins, max_leaf, c_trav, levels):
    """The whole build, the subtrees below the top ``levels`` built in parallel.

    Each pending subtree of n rows gets a reserved slice of 2 n - 1 nodes in depth-first
    order; the unused tails are squeezed out afterwards and child links remapped, so the
    result is exactly the serial layout whatever the thread count.
    """
    tbnd, ta, tc, tk, td = _split_top(box, prim, median, n_bins, max_leaf, c_trav, levels)
    t = tk.shape[0]
    first = np.zeros(t, np.int64)
    pos = 0
    for k in range(t):
        first[k] = pos
        pos += 2 * (tc[k] - ta[k]) - 1 if tk[k] == 2 else 1
    total = pos
    node_box = np.empty((total, 6), np.float32)
    node_a = np.zeros(total, np.int32)
    node_b = np.zeros(total, np.int32)
    used = np.ones(t, np.int64)
    depth = td.copy()
    pend = np.nonzero(tk == 2)[0]
    for q in prange(pend.shape[0]):
        k = pend[q]
        u, dmax = _build_range(box, prim, ta[k], tc[k], tbnd[k], first[k], node_box,
                               node_a, node_b, median, n_bins, max_leaf, c_trav, td[k])
        used[k] = u
        depth[k] = dmax
    for k in range(t):
        if tk[k] != 2:
            p = first[k]
            for c in range(6):
                node_box[p, c] = tbnd[k, c]
            node_a[p] = first[ta[k]] if tk[k] == 0 else ta[k]
            node_b[p] = tc[k]
    remap = np.full(total, -1, np.int64)
    nn = 0
    for k in range(t):
        for j in range(used[k]):
            remap[first[k] + j] = nn
            nn += 1
    out_box = np.empty((nn, 6), np.float32)
    out_a = np.empty(nn, np.int32)
    out_b = np.empty(nn, np.int32)
    for k in range(t):
        for j in range(used[k]):
            src = first[k] + j
            dst = remap[src]
            for c in range(6):
                out_box[dst, c] = node_box[src, c]
            out_b[dst] = node_b[src]
            out_a[dst] = remap[node_a[src]] if node_b[src] < 0 else node_a[src]
    return out_box, out_a, out_b, depth.max()


@fused
def padded_box(lo0, lo1, lo2, hi0, hi1, hi2, pad_rel):
    """A node's exact float32 box padded outwards, as every BVH box is stored: each side
    moves out by pad_rel * (largest extent, 0 for an empty box), computed in float64, then
    rounded to float32 and stepped one more float32 outwards -> (lo xyz, hi xyz) float32.
    The build (:func:`_finish`) and the refit (accel/refit.py) both pad through here, so a
    refit over unchanged positions gives the built boxes bit for bit."""
    f0 = np.float64(lo0)
    f1 = np.float64(lo1)
    f2 = np.float64(lo2)
    g0 = np.float64(hi0)
    g1 = np.float64(hi1)
    g2 = np.float64(hi2)
    pad = pad_rel * max(0.0, max(g0 - f0, max(g1 - f1, g2 - f2)))
    down = np.float32(-np.inf)
    up = np.float32(np.inf)
    return (np.nextafter(np.float32(f0 - pad), down), np.nextafter(np.float32(f1 - pad), down),
            np.nextafter(np.float32(f2 - pad), down), np.nextafter(np.float32(g0 + pad), up),
            np.nextafter(np.float32(g1 + pad), up), np.nextafter(np.float32(g2 + pad), up))


@jit
def _finish(node_box, node_a, node_b, pad_rel, nodes, nodes_i):
    """Fill the 32-byte nodes (boxes padded outwards by :func:`padded_box`)."""
    for k in range(node_box.shape[0]):
        (nodes[k, 0], nodes[k, 1], nodes[k, 2],
         nodes[k, 3], nodes[k, 4], nodes[k, 5]) = padded_box(
            node_box[k, 0], node_box[k, 1], node_box[k, 2], node_box[k, 3], node_box[k, 4],
            node_box[k, 5], pad_rel)
        nodes_i[k, 6] = node_a[k]
        nodes_i[k, 7] = node_b[k]


def triangle_boxes(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Per-triangle bounding boxes -> (m, 6) float32 (lo xyz, hi xyz)."""
    box = np.empty((indices.shape[0], 6), np.float32)
    triangle_boxes_kernel(positions, indices, box)
    return box


def build_bvh(positions: np.ndarray, indices: np.ndarray, method: str = "sah",
              max_leaf: int = BVH_MAX_LEAF, n_bins: int = BVH_SAH_BINS,
              traversal_cost: float = BVH_TRAVERSAL_COST):
    """Build a BVH -> (nodes (N, 8) f4, nodes_i (N, 8) i4 view, prims (m,) i4, depth).

    positions : (n, 3) float32;  indices : (m, 3) int32;  method : "sah" | "median".
    See the module docstring for the layout.  ``depth`` is the maximum node depth (the
    root has depth 0), which bounds the traversal stack.
    """
    positions = np.ascontiguousarray(positions, dtype=np.float32)
    indices = np.ascontiguousarray(indices, dtype=np.int32)
    m = indices.shape[0]
    if m == 0:
        nodes = np.zeros((0, 8), np.float32)
        return nodes, nodes.view(np.int32), np.zeros(0, np.int32), 0
    if method not in ("sah", "median"):
        raise ValueError(f"unknown BVH method {method!r} (expected 'sah' or 'median')")
    if not 1 <= max_leaf <= LEAF_MAX or n_bins < 2:
        raise ValueError(f"max_leaf must be in 1..{LEAF_MAX} and n_bins >= 2")
    if m >= 2 ** 27:
        raise ValueError("the BVH holds at most 2**27 triangles")
    median = None if method == "sah" else True     # (the note above _half_area)
    box = triangle_boxes(positions, indices)
    prim = np.arange(m, dtype=np.int32)
    args = (median, int(n_bins), int(max_leaf), float(traversal_cost))
    if m >= _PARALLEL_MIN:
        node_box, node_a, node_b, depth = _build_parallel(box, prim, *args, _PARALLEL_LEVELS)
    else:
        # one thread: build straight into arrays sized for the worst case (2 m - 1 nodes)
        node_box = np.empty((2 * m - 1, 6), np.float32)
        node_a = np.empty(2 * m - 1, np.int32)
        node_b = np.empty(2 * m - 1, np.int32)
        bounds = np.empty(12, np.float32)
        _range_bounds(box, 0, m, bounds)
        nn, depth = _build_range(box, prim, 0, m, bounds, 0, node_box, node_a, node_b,
                                 *args, 0)
        node_box, node_a, node_b = node_box[:nn], node_a[:nn], node_b[:nn]
    nn = node_box.shape[0]
    nodes = np.empty((nn, 8), np.float32)
    nodes_i = nodes.view(np.int32)
    _finish(node_box, node_a, node_b, ACCEL_BOX_PAD_REL, nodes, nodes_i)
    return nodes, nodes_i, prim, int(depth)


# =============================================================================== 8-wide layout
#
# The traversal runs on a W-wide BVH (W = WIDE = 8) collapsed from the binary one: each
# wide node holds up to W children, found by repeatedly opening the interior child with
# the largest surface area (Wald et al. 2008, "Getting rid of packets"; Embree's BVH8).
# One wide node is one 8 W x 4-byte record (256 bytes, four cache lines), float32 and an
# int32 view of the same memory, lane c of each group of W being child c:
#
#     w[k, 0:W]     lo x of the W children     w[k, 3W:4W]  hi x
#     w[k, W:2W]    lo y                       w[k, 4W:5W]  hi y
#     w[k, 2W:3W]   lo z                       w[k, 5W:6W]  hi z
#     wi[k, 6W:7W]  code: interior child -> its wide node index (> 0);
#                   leaf -> -1 - (16 offset + count - 1), offset into prims (slot order)
#     wi[k, 7W:8W]  traversal code: interior child -> its wide node index (as above);
#                   leaf -> -1 - (16 block + count - 1), block: its first row of the leaf
#                   blocks (:func:`leaf_blocks`); empty lane -> 0
#
# The traversal reads and pushes the traversal code, so a lane needs no test to tell a
# leaf from a node, and a popped leaf needs no second look at its parent; the code of
# 6W:7W (slot offsets into prims) is what the refit and the statistics read.  Hence
# leaves hold at most LEAF_MAX = 16 triangles and at most 2**27 triangles in all (the
# int32 code).  Each leaf starts a new block of four slots (:func:`_assign_blocks`), so a
# leaf of up to four triangles is one pass of the 4-lane test.
#
# Empty lanes have lo = +inf, hi = -inf, which every slab test misses (no NaN: inf - o
# is never 0).  Nodes are in depth-first pre-order; the root is node 0.  The boxes are
# the padded float32 boxes of the binary tree.

WIDE = 8
LEAF_MAX = 16
_W_HI = 3 * WIDE
_W_CHILD = 6 * WIDE
_W_COUNT = 7 * WIDE
_W_RECORD = 8 * WIDE


@fused
def leaf_code(offset, count):
    """Traversal code of a leaf: -1 - (16 offset + count - 1) (count 1..16)."""
    return -1 - (offset * LEAF_MAX + count - 1)


@fused
def leaf_range(code):
    """Inverse of leaf_code -> (offset, count)."""
    v = -1 - code
    return v >> 4, (v & (LEAF_MAX - 1)) + 1


@jit
def _collapse_kernel(nodes, nodes_i, wide, wide_i):
    """Binary (N, 8) nodes -> wide records; returns (number of wide nodes, wide depth)."""
    stack = np.empty((64, 3), np.int64)        # binary node, wide parent, lane
    stack[0, 0] = 0
    stack[0, 1] = -1
    stack[0, 2] = 0
    sp = 1
    nn = 0
    lst = np.empty(WIDE, np.int64)
    depth = np.zeros(wide.shape[0], np.int64)
    max_depth = 0
    while sp > 0:
        sp -= 1
        b = stack[sp, 0]
        par = stack[sp, 1]
        lane = stack[sp, 2]
        k = nn
        nn += 1
        if par >= 0:
            wide_i[par, _W_CHILD + lane] = k
            depth[k] = depth[par] + 1
            max_depth = max(max_depth, depth[k])
        if nodes_i[b, 7] > 0:       # the whole tree is one leaf
            nl = 1
            lst[0] = b
        else:
            nl = 2
            lst[0] = b + 1
            lst[1] = nodes_i[b, 6]
            while nl < WIDE:
                best = -1
                best_area = -1.0
                for q in range(nl):
                    c = lst[q]
                    if nodes_i[c, 7] <= 0:
                        area = _half_area(nodes[c, 0], nodes[c, 1], nodes[c, 2],
                                          nodes[c, 3], nodes[c, 4], nodes[c, 5])
                        if area > best_area:
                            best_area = area
                            best = q
                if best < 0:
                    break
                c = lst[best]
                lst[best] = c + 1           # first child replaces it, in place
                lst[nl] = nodes_i[c, 6]
                nl += 1
        for q in range(WIDE):
            if q < nl:
                c = lst[q]
                for a in range(3):
                    wide[k, WIDE * a + q] = nodes[c, a]
                    wide[k, _W_HI + WIDE * a + q] = nodes[c, 3 + a]
                if nodes_i[c, 7] > 0:
                    wide_i[k, _W_CHILD + q] = leaf_code(nodes_i[c, 6], nodes_i[c, 7])
                    wide_i[k, _W_COUNT + q] = nodes_i[c, 7]       # see _assign_blocks
                else:
                    wide_i[k, _W_CHILD + q] = -1      # filled in when popped
                    wide_i[k, _W_COUNT + q] = 0
            else:
                for a in range(3):
                    wide[k, WIDE * a + q] = np.inf
                    wide[k, _W_HI + WIDE * a + q] = -np.inf
                wide_i[k, _W_CHILD + q] = 0
                wide_i[k, _W_COUNT + q] = 0
        # push interior children, the last first: the first one becomes node k + 1
        for q in range(nl - 1, -1, -1):
            c = lst[q]
            if nodes_i[c, 7] <= 0:
                if sp == stack.shape[0]:
                    stack = _grow2(stack, 2 * sp)
                stack[sp, 0] = c
                stack[sp, 1] = k
                stack[sp, 2] = q
                sp += 1
    return nn, max_depth


def _aligned_empty(shape, dtype, align=64):
    """An uninitialised C-contiguous array whose data starts on an ``align``-byte boundary."""
    dtype = np.dtype(dtype)
    nbytes = int(np.prod(shape)) * dtype.itemsize
    raw = np.empty(nbytes + align, np.uint8)
    off = (-raw.ctypes.data) % align
    return raw[off:off + nbytes].view(dtype).reshape(shape)


def collapse_wide(nodes: np.ndarray, nodes_i: np.ndarray):
    """Binary BVH -> wide records (see the layout above) -> (wide (N, 8 W) f4, wide_i view,
    depth)."""
    n = nodes.shape[0]
    if n == 0:
        wide = np.zeros((0, _W_RECORD), np.float32)
        return wide, wide.view(np.int32), 0
    wide = _aligned_empty((n, _W_RECORD), np.float32)
    wide_i = wide.view(np.int32)
    nn, depth = _collapse_kernel(nodes, nodes_i, wide, wide_i)
    out = _aligned_empty((nn, _W_RECORD), np.float32)
    out[...] = wide[:nn]
    out_i = out.view(np.int32)
    _assign_blocks(out_i, int(nodes_i[nodes_i[:, 7] > 0, 7].sum()))
    return out, out_i, int(depth)


@jit
def _assign_blocks(wide_i, m):
    """Give every leaf its first row of the leaf blocks, in slot order, each leaf starting
    a new row (rows = sum of ceil(count / 4)), and fill the traversal-code lanes (the
    collapse left the counts there): a leaf's block code, an interior child's index
    -> number of rows."""
    first = np.full(m, -1, np.int64)         # slot offset -> count of the leaf starting there
    for k in range(wide_i.shape[0]):
        for q in range(WIDE):
            code = wide_i[k, _W_CHILD + q]
            if code < 0:
                off, cnt = leaf_range(code)
                first[off] = cnt
    row = np.full(m, -1, np.int64)
    nb = 0
    for s in range(m):
        if first[s] > 0:
            row[s] = nb
            nb += (first[s] + 3) >> 2
    for k in range(wide_i.shape[0]):
        for q in range(WIDE):
            code = wide_i[k, _W_CHILD + q]
            if code < 0:
                off, cnt = leaf_range(code)
                wide_i[k, _W_COUNT + q] = leaf_code(row[off], cnt)
            else:
                wide_i[k, _W_COUNT + q] = code
    return nb


def leaf_rows(wide_i: np.ndarray) -> int:
    """Rows of the leaf blocks the block codes of ``wide_i`` address."""
    codes = wide_i[:, _W_COUNT:_W_COUNT + WIDE]
    codes = codes[codes < 0]
    if codes.size == 0:
        return 0
    v = -1 - codes.astype(np.int64)
    return int(((v >> 4) + (((v & (LEAF_MAX - 1)) + 1 + 3) >> 2)).max())


# =============================================================================== traversal

# The W-lane slab test of one node (explicit SIMD, see :mod:`.simd_slab`).
_wide_slab = make_wide_slab(WIDE, _W_HI)
_wide_slab_nonneg = make_wide_slab(WIDE, _W_HI, nonneg=True)     # t_min >= 0: no selects

_F32_STEP = np.float32(2.0 ** -23)      # >= 1 ulp of a normal float32, relative
_F32_TINY = np.float32(2.0 ** -149)     # 1 ulp of a subnormal float32
_F32_MAX = np.float32(np.finfo(np.float32).max)
# the ``up`` arguments of _round_toward: numpy bools, which Numba types as bool, not as
# literals (Python's True and False are Literal[bool] types, and a call with a literal
# compiles a specialisation of its own: three compiles of _round_toward instead of one;
# likewise the walks start from np.int64(-1) and np.int64(0), not -1 and 0).  LLVM still
# folds the constant once it inlines the call.
_UP = np.bool_(True)
_DOWN = np.bool_(False)


@fused
def _round_toward(x, up):
    """float64 x -> a float32 on the side of x given by ``up`` (>= x if up, else <= x),
    one or two float32 ulps from x (x itself when representable).

    ``f +- max(|f| 2**-23, 2**-149)`` with f = float32(x): the step is one to two ulps of
    f (normal f: an ulp is between |f| 2**-24 and |f| 2**-23; subnormal: 2**-149), so the
    rounded sum is at least the next float32 on that side.  This replaces ``nextafter``,
    a libm call that cost about 10 ns each time (eight per ray).  Finite values beyond
    the float32 range become +-FLT_MAX when that is on the safe side.

    Written as selects, not branches: which way float32(x) rounded is a coin toss per
    ray, and eight mispredicted branches per ray cost more than the arithmetic.
    """
    f = np.float32(x)
    if up:
        if np.float64(f) < x:
            if f == -np.inf:
                return -_F32_MAX
            f = f + max(abs(f) * _F32_STEP, _F32_TINY)
    elif np.float64(f) > x:
        if f == np.inf:
            return _F32_MAX
        f = f - max(abs(f) * _F32_STEP, _F32_TINY)
    return f


@fused
def _ray32(o, i):
    """float64 origin and inverse direction of one axis -> (near origin, far origin,
    inverse direction) in float32 for the slab test of :mod:`.simd_slab`.

    Why it is conservative: the near planes use the origin rounded toward the side of
    +sign(i) infinity, so every near distance ``(p - o) i`` only shrinks, the far planes
    the origin rounded the other way, so far distances only grow; what remains (1/d
    rounded to float32, the subtraction and the product, each within 2**-24 relative)
    is covered by widening the interval's ends by BOX_T_REL = 2**-20 of their value.
    """
    return _round_toward(o, i >= 0.0), _round_toward(o, i < 0.0), np.float32(i)


@fused
def _near_offsets(ix, iy, iz):
    """Record offsets of the near planes: lo when inv >= 0 (d = 0 gives +inf, see
    inv_dir), else hi."""
    return ((0 if ix >= 0.0 else _W_HI), (WIDE if iy >= 0.0 else _W_HI + WIDE),
            (2 * WIDE if iz >= 0.0 else _W_HI + 2 * WIDE))


_LO_K = np.float32(1.0 - BOX_T_REL)    # the slab interval's widening factors
_HI_K = np.float32(1.0 + BOX_T_REL)


@fused
def finite_ray(ox, oy, oz, dx, dy, dz):
    """True iff origin and direction are finite.  A ray with a NaN or infinite component
    is a miss (as in brute force, where its t is never finite); the walks must not test
    it: with NaN in all three slab axes every lane "hits", the empty ones included, and
    the walk would loop back to the root until its stack overflowed."""
    return (math.isfinite(ox) and math.isfinite(oy) and math.isfinite(oz)
            and math.isfinite(dx) and math.isfinite(dy) and math.isfinite(dz))


@fused
def _ray_setup(ox, oy, oz, dx, dy, dz):
    """Per-ray inputs of the node test: near-plane offsets, then the near and far
    float32 origins and the float32 inverse direction of each axis (see _ray32)."""
    ix = inv_dir(dx)
    iy = inv_dir(dy)
    iz = inv_dir(dz)
    nx, ny, nz = _near_offsets(ix, iy, iz)
    onx, ofx, ix32 = _ray32(ox, ix)
    ony, ofy, iy32 = _ray32(oy, iy)
    onz, ofz, iz32 = _ray32(oz, iz)
    return nx, ny, nz, onx, ony, onz, ofx, ofy, ofz, ix32, iy32, iz32


def leaf_blocks(wide_i: np.ndarray, prims: np.ndarray, positions: np.ndarray,
                indices: np.ndarray) -> np.ndarray:
    """The leaves' triangles as rows of four slots -> (rows, 40) float32, the layout of
    :mod:`.simd_triangle`: per row, structure of arrays, coordinate j (P0 xyz, P1 xyz,
    P2 xyz) of lane c at ``row[4 j + c]``, then the four triangle indices as int32 bits
    in ``row[36:40]``.  A leaf of ``count`` triangles fills ``ceil(count / 4)`` rows from
    its block code's row (its slots in order); unused lanes are all zero bits: a
    degenerate triangle (E1 = E2 = 0, so det = 0), which never hits, with index 0 (not
    -1, whose bits are a float32 NaN: the array compares equal to itself).

    The vertices are the float32 values of ``positions``, widened to float64 in the test
    exactly as brute force widens them, so every lane is bit-identical to
    :func:`~cgrender.accel.intersect.ray_triangle`.  The refit refills the same rows.
    """
    out = _aligned_empty((leaf_rows(wide_i), BLOCK_ROW), np.float32)
    fill_leaf_blocks(wide_i, prims, positions, indices, out, out.view(np.int32))
    return out


@jit
def fill_leaf_blocks(wide_i, prims, positions, indices, blocks, blocks_i):
    """Write :func:`leaf_blocks`'s rows (``blocks_i``: the int32 view of ``blocks``)."""
    for b in range(blocks.shape[0]):
        for j in range(BLOCK_ROW):
            blocks_i[b, j] = 0
    for k in range(wide_i.shape[0]):
        for q in range(WIDE):
            code = wide_i[k, _W_CHILD + q]
            if code >= 0:
                continue
            off, cnt = leaf_range(code)
            row, _ = leaf_range(wide_i[k, _W_COUNT + q])
            for j in range(cnt):
                t = prims[off + j]
                b = row + (j >> 2)
                c = j & 3
                blocks_i[b, 36 + c] = t
                for v in range(3):
                    i = indices[t, v]
                    for a in range(3):
                        blocks[b, 4 * (3 * v + a) + c] = positions[i, a]


@fused
def _node_hits(wide, ref, nonneg, nx, ny, nz, onx, ony, onz, ofx, ofy, ofz, ix32, iy32, iz32,
               tmin32, tmax32, te):
    """Lane mask of the children of node ``ref`` the ray enters within [tmin32, tmax32]
    (their entry distances go to ``te``); ``nonneg`` (t_min >= 0) takes the node test
    without the widening selects (see :mod:`.simd_slab`)."""
    if nonneg:
        return _wide_slab_nonneg(wide, ref, nx, ny, nz, onx, ony, onz, ofx, ofy, ofz,
                                 ix32, iy32, iz32, tmin32, tmax32, _LO_K, _HI_K, te)
    return _wide_slab(wide, ref, nx, ny, nz, onx, ony, onz, ofx, ofy, ofz,
                      ix32, iy32, iz32, tmin32, tmax32, _LO_K, _HI_K, te)


@fused
def _child_code(wide_i, ref, c):
    """What the traversal visits for lane c of node ref: the node index, or a leaf's block
    code (the traversal-code lane)."""
    return wide_i[ref, _W_COUNT + c]


@fused
def _leaf_closest(blocks, code, ox, oy, oz, dx, dy, dz, t_min, t_max, tb,
                  best, best_t, bb1, bb2):
    """Closest of the triangles of the leaf with block code ``code`` and the best hit so
    far -> (best, best_t, bb1, bb2, changed); equal t: the lower triangle index."""
    changed = False
    row, cnt = leaf_range(code)
    for b in range(row, row + ((cnt + 3) >> 2)):
        mask = _tri4(blocks, b, ox, oy, oz, dx, dy, dz, t_min, t_max, tb)
        while mask != 0:
            c = trailing_zeros(mask)
            mask &= mask - 1
            t = tb[c]
            p = np.int64(tb[12 + c])
            if t < best_t or (t == best_t and p < best):
                best_t = t
                best = p
                bb1 = tb[4 + c]
                bb2 = tb[8 + c]
                changed = True
    return best, best_t, bb1, bb2, changed


@fused
def _leaf_any(blocks, code, ox, oy, oz, dx, dy, dz, t_min, t_max, tb):
    """True iff a triangle of the leaf with block code ``code`` is hit."""
    row, cnt = leaf_range(code)
    for b in range(row, row + ((cnt + 3) >> 2)):
        if _tri4(blocks, b, ox, oy, oz, dx, dy, dz, t_min, t_max, tb) != 0:
            return True
    return False


@hot
def bvh_closest_hit(wide, wide_i, blocks, ox, oy, oz, dx, dy, dz, t_min, t_max,
                    stack_n, stack_t, te, tb):
    """Closest hit on the wide BVH -> (tri, t, b1, b2); tri = -1, t = inf on a miss
    (:func:`bvh_closest_hit_cost` without the counts)."""
    tri, t, b1, b2, _nodes, _tests = bvh_closest_hit_cost(
        wide, wide_i, blocks, ox, oy, oz, dx, dy, dz, t_min, t_max, stack_n, stack_t, te, tb)
    return tri, t, b1, b2


@hot
def bvh_closest_hit_cost(wide, wide_i, blocks, ox, oy, oz, dx, dy, dz, t_min, t_max,
                         stack_n, stack_t, te, tb):
    """Closest hit on the wide BVH -> (tri, t, b1, b2, nodes, tests); tri = -1, t = inf on
    a miss; ``nodes`` wide nodes visited (slab-tested), ``tests`` triangles tested (see
    :func:`_closest_walk`)."""
    return _closest_walk(wide, wide_i, blocks, ox, oy, oz, dx, dy, dz, t_min, t_max,
                         stack_n, stack_t, te, tb)


@hot
def bvh_closest_range(wide, wide_i, blocks, origins, directions, t_min, t_max, start, end,
                      tri, tt, b1, b2, stack_n, stack_t, te, tb):
    """Closest hits of rays ``start .. end`` (rows of ``origins``, ``directions``) into
    ``tri``, ``tt``, ``b1``, ``b2``: :func:`bvh_closest_hit_cost` for each ray, with the
    walk inlined into this loop.  A call per ray passes the eight arrays by value (about
    60 machine words pushed, for 7-9 node visits), a tenth of a ray's time.  The packet
    kernel (:mod:`.packet`) calls it for its runs of single rays: inlined there, the same
    loop ran 9-13 % slower (the bigger function's register allocation)."""
    for i in range(start, end):
        k, t, u, v, _nodes, _tests = _closest_walk(
            wide, wide_i, blocks,
            np.float64(origins[i, 0]), np.float64(origins[i, 1]), np.float64(origins[i, 2]),
            np.float64(directions[i, 0]), np.float64(directions[i, 1]),
            np.float64(directions[i, 2]), t_min, t_max, stack_n, stack_t, te, tb)
        tri[i] = k
        tt[i] = t
        b1[i] = u
        b2[i] = v


@fused
def _closest_walk(wide, wide_i, blocks, ox, oy, oz, dx, dy, dz, t_min, t_max,
                  stack_n, stack_t, te, tb):
    """Closest hit on the wide BVH -> (tri, t, b1, b2, nodes, tests); tri = -1, t = inf on
    a miss; ``nodes`` wide nodes visited (slab-tested), ``tests`` triangles tested.

    ``blocks`` is the :func:`leaf_blocks` layout.  Scratch: ``stack_n`` int32 and
    ``stack_t`` float64 of at least (WIDE - 1) depth + 4 entries, ``te`` float32 of WIDE,
    ``tb`` float64 of 12 (the lanes of :func:`.simd_triangle.tri4`).
    At each node the children the ray hits (interior nodes and leaves alike) come as a
    lane mask: one hit child is visited next without touching the stack; of several, the
    nearest by entry distance is visited next and the others are pushed, farthest first.
    A popped entry beyond the best hit so far (rounded up to float32) is skipped; an
    entry equal to it is still visited, so ties are found.  Ties (equal t) go to the
    lower triangle index.
    """
    best = np.int64(-1)     # typed, not a literal (see _UP)
    best_t = t_max
    bb1 = 0.0
    bb2 = 0.0
    nodes = 0
    tests = 0
    if wide.shape[0] == 0 or not finite_ray(ox, oy, oz, dx, dy, dz):
        return -1, math.inf, 0.0, 0.0, 0, 0
    nx, ny, nz, onx, ony, onz, ofx, ofy, ofz, ix32, iy32, iz32 = _ray_setup(
        ox, oy, oz, dx, dy, dz)
    tmin32 = _round_toward(t_min, _DOWN)
    nonneg = tmin32 >= 0.0                     # the cheaper node test (see .simd_slab)
    best32 = _round_toward(best_t, _UP)       # best_t rounded up, for the box test
    ref = np.int64(0)
    sp = 0
    while True:
        if ref >= 0:
            # ---- interior node
            nodes += 1
            mask = _node_hits(wide, ref, nonneg, nx, ny, nz, onx, ony, onz, ofx, ofy, ofz,
                              ix32, iy32, iz32, tmin32, best32, te)
            if mask != 0:
                c = trailing_zeros(mask)
                mask &= mask - 1
                c_near = _child_code(wide_i, ref, c)
                if mask == 0:              # one child hit: the common case deep down
                    ref = c_near
                    continue
                t_near = te[c]
                base = sp
                while mask != 0:
                    c = trailing_zeros(mask)
                    mask &= mask - 1
                    tc = te[c]
                    code = _child_code(wide_i, ref, c)
                    if tc < t_near:
                        code, c_near = c_near, code
                        tc, t_near = t_near, tc
                    # insertion into this node's run of the stack, farthest at the bottom
                    q = sp
                    while q > base and stack_t[q - 1] < tc:
                        stack_t[q] = stack_t[q - 1]
                        stack_n[q] = stack_n[q - 1]
                        q -= 1
                    stack_t[q] = tc
                    stack_n[q] = code
                    sp += 1
                ref = c_near
                continue
        else:
            # ---- leaf
            tests += leaf_range(ref)[1]
            best, best_t, bb1, bb2, changed = _leaf_closest(
                blocks, ref, ox, oy, oz, dx, dy, dz, t_min, t_max, tb, best, best_t, bb1, bb2)
            if changed:
                best32 = _round_toward(best_t, _UP)
        # ---- pop the nearest pending entry that is not beyond the best hit
        found = False
        while sp > 0:
            sp -= 1
            if stack_t[sp] <= best32:
                ref = stack_n[sp]
                found = True
                break
        if not found:
            break
    if best < 0:
        return -1, math.inf, 0.0, 0.0, nodes, tests
    return best, best_t, bb1, bb2, nodes, tests


@hot
def bvh_any_hit(wide, wide_i, blocks, ox, oy, oz, dx, dy, dz, t_min, t_max, stack_n, te, tb):
    """True iff some triangle is hit with t_min < t < t_max; returns at the first one.
    Children are taken in lane order (no sorting: any hit ends the search)."""
    if wide.shape[0] == 0 or not finite_ray(ox, oy, oz, dx, dy, dz):
        return False
    nx, ny, nz, onx, ony, onz, ofx, ofy, ofz, ix32, iy32, iz32 = _ray_setup(
        ox, oy, oz, dx, dy, dz)
    tmin32 = _round_toward(t_min, _DOWN)
    nonneg = tmin32 >= 0.0
    tmax32 = _round_toward(t_max, _UP)
    node = np.int64(0)
    sp = 0
    while True:
        mask = _node_hits(wide, node, nonneg, nx, ny, nz, onx, ony, onz, ofx, ofy, ofz,
                          ix32, iy32, iz32, tmin32, tmax32, te)
        while mask != 0:
            c = trailing_zeros(mask)
            mask &= mask - 1
            ch = _child_code(wide_i, node, c)
            if ch < 0:
                if _leaf_any(blocks, ch, ox, oy, oz, dx, dy, dz, t_min, t_max, tb):
                    return True
            else:
                stack_n[sp] = ch
                sp += 1
        if sp == 0:
            return False
        sp -= 1
        node = stack_n[sp]
