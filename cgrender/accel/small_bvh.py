"""The BVH of a small mesh, built in NumPy and plain Python: nothing to compile.

On a cold kernel cache the compiled build (:mod:`.bvh`: binned and small-node SAH, the
8-wide collapse, the leaf blocks) costs 9-11 s of Numba compile, while a scene of a few
dozen triangles builds in microseconds once compiled.  :func:`build_small_bvh` builds
the very same arrays (the binary tree, then :mod:`.bvh`'s 8-wide layout and leaf blocks)
with NumPy instead, in about a millisecond for such a mesh, and compiles nothing; the
traversal kernels are the usual ones.  :func:`~cgrender.accel.build_accel` takes it for
meshes of at most :data:`SMALL_BVH_MAX` triangles (the SAH build, kind ``"bvh"``).

Build (binary): a node of N triangles scores every one of the N - 1 splits of its
triangles sorted by centroid (box centre; ties by row) on each axis with the SAH of
:mod:`.bvh` (``C_trav + (A_L N_L + A_R N_R) / A`` against the leaf cost N, half surface
areas) and takes the cheapest (the first axis, then the lowest split, on a tie); nodes of
at most ``max_leaf`` triangles become leaves when that is no dearer, bigger ones always
split.  That is :mod:`.bvh`'s exact small-node rule applied at every size, so the tree
may differ from the compiled build's above 16 triangles (binned there); both are valid
trees, and every valid tree returns the same hits (the hit rule of :mod:`cgrender.accel`:
conservative boxes, the same float32 vertices in the same leaf test, strict pruning).
Boxes are padded as :func:`.bvh.padded_box` pads them (the same float64 formula), so a
refit (accel/refit.py) over unchanged positions reproduces them bit for bit.

Collapse and leaf blocks: :func:`.bvh.collapse_wide`'s rule (open the interior child of
largest surface area until eight lanes are used, depth-first pre-order) and
:func:`.bvh.leaf_blocks`'s layout, written out here in Python.
"""
from __future__ import annotations

import numpy as np

from ..core.constants import ACCEL_BOX_PAD_REL
from .bvh import _W_CHILD, _W_COUNT, _W_RECORD, LEAF_MAX, WIDE, _aligned_empty
from .simd_triangle import BLOCK_ROW

#: meshes of at most this many triangles build here: about 35 us of Python per triangle
#: (9 ms at 256), which a warm render pays every time, against 9-11 s of compile once
SMALL_BVH_MAX = 256


def _half_areas(lo, hi):
    e = hi - lo
    return e[..., 0] * e[..., 1] + e[..., 1] * e[..., 2] + e[..., 2] * e[..., 0]


def _binary(box, max_leaf: int, c_trav: float):
    """Binary SAH tree over the triangle boxes ``box`` (m, 6) float32 -> (node_box (N, 6)
    float32 exact, node_a, node_b (N,) int32 in :mod:`.bvh`'s binary layout, prims (m,)
    int32)."""
    m = box.shape[0]
    cen = (box[:, :3] + box[:, 3:]) * np.float32(0.5)
    box64 = box.astype(np.float64)      # exact: the SAH's areas in float64
    node_box, node_a, node_b = [], [], []
    prims: list[int] = []
    stack = [(np.arange(m), -1)]        # rows of a pending second child, its parent
    while stack:
        rows, parent = stack.pop()
        while True:                     # down the first children
            k = len(node_a)
            if parent >= 0:
                node_a[parent] = k
            b = box64[rows]
            bounds = np.concatenate([b[:, :3].min(axis=0), b[:, 3:].max(axis=0)])
            node_box.append(bounds)
            node_a.append(0)
            node_b.append(0)
            n = rows.shape[0]
            split = _best_split(b, cen[rows], max_leaf, c_trav, bounds) if n > 1 else None
            if split is None:
                node_a[k] = len(prims)
                node_b[k] = n
                prims.extend(rows.tolist())
                break
            order, cut, axis = split
            node_b[k] = -1 - axis
            stack.append((rows[order[cut:]], k))
            rows = rows[order[:cut]]
            parent = -1
    # float64 copies of float32 values: the cast back is exact
    return (np.array(node_box).astype(np.float32).reshape(-1, 6), np.array(node_a, np.int32),
            np.array(node_b, np.int32), np.array(prims, np.int32))


def _best_split(b, c, max_leaf: int, c_trav: float, bounds):
    """The cheapest SAH split of a node's boxes ``b`` (n, 6) float64 with centroids ``c``
    (n, 3) -> (order, cut, axis): the first ``cut`` rows of ``order`` go left; None: a
    leaf.  All three axes at once: ``order[:, a]`` sorts the rows by centroid a."""
    n = b.shape[0]
    order = np.argsort(c, axis=0, kind="stable")                # (n, 3)
    s = b[order]                                                # (n, 3 axes, 6)
    left = _half_areas(np.minimum.accumulate(s[..., :3], axis=0),
                       np.maximum.accumulate(s[..., 3:], axis=0))
    r = s[::-1]
    right = _half_areas(np.minimum.accumulate(r[..., :3], axis=0),
                        np.maximum.accumulate(r[..., 3:], axis=0))[::-1]
    k = np.arange(1, n)[:, None]                                # left sizes
    cost = left[:-1] * k + right[1:] * (n - k)                  # (n - 1, 3)
    axis, j = divmod(int(np.argmin(cost.T)), n - 1)             # first axis, lowest split
    if n <= max_leaf:
        area = float(_half_areas(bounds[:3], bounds[3:]))
        split_cost = c_trav + (float(cost[j, axis]) / area if area > 0.0 else float(n))
        if float(n) <= split_cost:
            return None
    return order[:, axis], j + 1, axis


def _padded(node_box):
    """:func:`.bvh.padded_box` of every row of node_box (N, 6) float32 -> (N, 6) float32."""
    f = node_box.astype(np.float64)
    pad = ACCEL_BOX_PAD_REL * np.maximum(0.0, (f[:, 3:] - f[:, :3]).max(axis=1))
    lo = np.nextafter((f[:, :3] - pad[:, None]).astype(np.float32), np.float32(-np.inf))
    hi = np.nextafter((f[:, 3:] + pad[:, None]).astype(np.float32), np.float32(np.inf))
    return np.concatenate([lo, hi], axis=1)


def _collapse(box, node_a, node_b):
    """Binary tree (padded boxes (N, 6), node_a, node_b) -> (wide (K, 8 W) f4, wide_i view,
    wide depth, leaf block rows): :func:`.bvh.collapse_wide`'s rule, with the block-code
    lanes filled in as :func:`.bvh._assign_blocks` fills them."""
    area = _half_areas(box[:, :3].astype(np.float64), box[:, 3:].astype(np.float64))
    leaf_node = (node_b > 0).tolist()
    second = node_a.tolist()
    records = []                 # per wide node: the binary nodes of its lanes
    depth = []
    stack = [(0, -1, 0)]         # binary node, wide parent, lane
    links = []                   # (wide parent, lane, wide child)
    while stack:
        b, par, lane = stack.pop()
        k = len(records)
        depth.append(depth[par] + 1 if par >= 0 else 0)
        if par >= 0:
            links.append((par, lane, k))
        if leaf_node[b]:         # the whole tree is one leaf
            lst = [b]
        else:
            lst = [b + 1, second[b]]
            while len(lst) < WIDE:
                inner = [q for q, c in enumerate(lst) if not leaf_node[c]]
                if not inner:
                    break
                q = max(inner, key=lambda q: (area[lst[q]], -q))    # first of the largest
                c = lst[q]
                lst[q] = c + 1   # first child replaces it, in place
                lst.append(second[c])
        records.append(lst)
        for q in range(len(lst) - 1, -1, -1):    # the first interior child: node k + 1
            if not leaf_node[lst[q]]:
                stack.append((lst[q], k, q))
    nk = len(records)
    lanes = np.full((nk, WIDE), -1, np.int64)
    for k, lst in enumerate(records):
        lanes[k, :len(lst)] = lst
    used = lanes >= 0
    li = np.where(used, lanes, 0)
    bx = np.where(used[..., None], box[li], np.float32(np.inf))     # (K, W, 6)
    bx[..., 3:] = np.where(used[..., None], bx[..., 3:], np.float32(-np.inf))
    wide = _aligned_empty((nk, _W_RECORD), np.float32)
    wide_i = wide.view(np.int32)
    wide[:, :_W_CHILD] = bx.transpose(0, 2, 1).reshape(nk, 6 * WIDE)   # lo xyz, hi xyz lanes
    leaf = used & (node_b[li] > 0)
    off = node_a[li].astype(np.int64)
    cnt = node_b[li].astype(np.int64)
    # leaf block rows in slot order, each leaf from a new row of four
    slots = np.argsort(np.where(leaf, off, -1).ravel(), kind="stable")[-int(leaf.sum()):]
    nrows = (cnt.ravel()[slots] + 3) >> 2
    first = np.zeros(nk * WIDE, np.int64)
    first[slots] = np.cumsum(nrows) - nrows
    first = first.reshape(nk, WIDE)
    child = np.where(leaf, -1 - (off * LEAF_MAX + cnt - 1), 0)
    block = np.where(leaf, -1 - (first * LEAF_MAX + cnt - 1), 0)
    for par, lane, k in links:
        child[par, lane] = k
        block[par, lane] = k
    wide_i[:, _W_CHILD:_W_COUNT] = child
    wide_i[:, _W_COUNT:] = block
    return wide, wide_i, max(depth), int(nrows.sum())


def _blocks(wide_i, rows, prims, positions, indices):
    """:func:`.bvh.leaf_blocks` of the wide tree -> (rows, 40) float32."""
    out = _aligned_empty((rows, BLOCK_ROW), np.float32)
    out_i = out.view(np.int32)
    out_i[...] = 0
    codes = wide_i[:, _W_CHILD:_W_COUNT]
    leaf = codes < 0
    v = -1 - codes[leaf].astype(np.int64)
    off, cnt = v >> 4, (v & (LEAF_MAX - 1)) + 1
    row = (-1 - wide_i[:, _W_COUNT:][leaf].astype(np.int64)) >> 4
    j = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)     # slot in its leaf
    t = prims[np.repeat(off, cnt) + j]
    b = np.repeat(row, cnt) + (j >> 2)
    c = j & 3
    out_i[b, 36 + c] = t
    # coordinate q = 3 vertex + axis of lane c goes to 4 q + c
    out[b[:, None], c[:, None] + 4 * np.arange(9)] = positions[indices[t]].reshape(-1, 9)
    return out


def build_small_bvh(positions: np.ndarray, indices: np.ndarray, max_leaf: int,
                    traversal_cost: float):
    """The SAH BVH of a mesh (positions (n, 3) float32, indices (m, 3) int32, m >= 1)
    in the traversal's layout -> (wide, wide_i, blocks, prims, wide depth), what
    :func:`~cgrender.accel.build_accel` assembles from :func:`.bvh.build_bvh`,
    :func:`.bvh.collapse_wide` and :func:`.bvh.leaf_blocks`."""
    if not 1 <= max_leaf <= LEAF_MAX:
        raise ValueError(f"max_leaf must be in 1..{LEAF_MAX}")
    tri = positions[indices]                                   # (m, 3 corners, 3)
    box = np.concatenate([tri.min(axis=1), tri.max(axis=1)], axis=1)
    node_box, node_a, node_b, prims = _binary(box, int(max_leaf), float(traversal_cost))
    wide, wide_i, depth, rows = _collapse(_padded(node_box), node_a, node_b)
    return wide, wide_i, _blocks(wide_i, rows, prims, positions, indices), prims, depth
