"""Statistics of a built acceleration structure: size, shape, SAH cost, memory.

::

    accel = build_accel(positions, indices, "bvh")
    s = accel_stats(accel, build_seconds, "bvh", triangles=indices.shape[0])

Everything is read from the :class:`~cgrender.accel.Accel` arrays the traversal uses (the
8-wide BVH records of :mod:`.bvh`, the flattened nodes of :mod:`.kdtree`), so the numbers
describe what a ray actually walks, not an intermediate of the build.

Keys of the returned dict
-------------------------
Every kind:

``kind``              the kind string passed in ("bvh", "bvh-median", "kdtree", "none")
``build_seconds``     the build time passed in (wall clock, s)
``triangles``         triangles the structure was built over
``memory_bytes``      ``sum(a.nbytes)`` over the arrays of the structure (below); 0 for "none"
``memory_arrays``     ``{Accel field name: nbytes}``, the breakdown of ``memory_bytes``

BVH ("bvh", "bvh-median"; the structure is the 8-wide collapse ``bvh_wide`` / ``bvh_wide_i``):

``width``             lanes per wide node (``WIDE`` = 8)
``nodes``             wide nodes N = ``bvh_wide.shape[0]``
``interior``          N as well (every wide node is interior; leaves are lanes)
``leaves``            lanes holding a leaf (child code < 0)
``empty_leaves``      0 (a BVH leaf holds 1..16 triangles)
``lanes_per_node``    mean used lanes per wide node = (interior lanes + leaf lanes) / N
``depth``             max wide-node depth, the root at 0 (a child node is its parent + 1)
``leaf_depth_min``, ``leaf_depth_mean``, ``leaf_depth_max``
                      depth of a leaf = depth of the wide node holding its lane + 1, i.e.
                      the number of wide nodes a ray visits to reach it
``leaf_histogram``    list h with h[n] = number of leaves holding n triangles (h[0] = 0)
``references``        sum of leaf sizes (= ``triangles``: each triangle sits in one leaf)
``references_per_triangle``  references / triangles (1.0)
``sah_cost``, ``c_trav``, ``c_isect``: the surface-area-heuristic cost of the tree::

        SAH = C_trav  * sum_{wide nodes k}  A(k) / A(root)
            + C_isect * sum_{leaves l}  n_l A(l) / A(root)

    A = surface area 2 (ex ey + ey ez + ez ex) of an axis-aligned box; the box of a wide
    node is the union of its lanes' boxes, a leaf's box is its lane's box (the padded
    float32 boxes the traversal tests).  C_trav = ``BVH_TRAVERSAL_COST`` (1: one 8-lane
    box test costs one triangle test), C_isect = 1.  This is the expected number of
    (node visits x C_trav + triangle tests x C_isect) of a ray that crosses the root box
    under the SAH's assumptions (uniformly distributed lines, no early exit).

KD-tree ("kdtree"):

``nodes``, ``interior``, ``leaves``, ``empty_leaves`` (leaves with no reference)
``depth``             max node depth, root 0;  ``leaf_depth_min/mean/max`` over the leaves
``leaf_histogram``    h[n] = number of leaves holding n references (h[0] = empty leaves)
``references``        R = sum of leaf sizes = ``kd_prims.shape[0]``
``references_per_triangle``  R / triangles (>= 1: a triangle straddling planes is
                      referenced from every leaf cell it overlaps)
``sah_cost``, ``c_trav``, ``c_isect``::

        SAH = C_trav  * sum_{interior k}  A(cell k) / A(root cell)
            + C_isect * sum_{leaves l}  n_l A(cell l) / A(root cell)

    The root cell is ``kd_bounds``; each interior node cuts its cell at its plane
    ``kd_split[k]`` on its axis into the two child cells.  C_trav = ``KD_TRAVERSAL_COST``
    (1), C_isect = ``KD_ISECT_COST`` (4), the builder's constants; the builder's empty-
    side bonus is a build-time incentive, not a cost, and is not applied here.

If the root box has zero area (a single degenerate triangle) ``sah_cost`` is NaN.
The tree walks are single passes in ``@njit`` kernels: on the 1.3M-triangle icosphere
(k = 8) about 15 ms for the BVH's 284k wide nodes, 70 ms for the KD-tree's 833k nodes.
"""
from __future__ import annotations

import math

import numpy as np

from ..core.jit import jit
from . import ACCEL_BVH, ACCEL_KDTREE, ACCEL_NONE, Accel
from .bvh import BVH_TRAVERSAL_COST, LEAF_MAX, WIDE, leaf_range
from .kdtree import KD_ISECT_COST, KD_TRAVERSAL_COST

#: SAH cost of one triangle test in the BVH (the unit; the BVH builder uses 1 as well)
BVH_ISECT_COST = 1.0

#: the Accel fields each structure uses; bvh_wide_i is a view of bvh_wide, counted once
_BVH_ARRAYS = ("bvh_wide", "bvh_tris", "bvh_prims")
_KD_ARRAYS = ("kd_node", "kd_split", "kd_prims", "kd_bounds")

_KIND_TAGS = {"none": ACCEL_NONE, "bvh": ACCEL_BVH, "bvh-median": ACCEL_BVH,
              "kdtree": ACCEL_KDTREE}


@jit
def _area(lx, ly, lz, hx, hy, hz):
    ex = hx - lx
    ey = hy - ly
    ez = hz - lz
    return 2.0 * (ex * ey + ey * ez + ez * ex)


@jit
def _bvh_walk(wide, wide_i):
    """One pass over the wide records (pre-order: a child's index exceeds its parent's).

    -> (sum of node areas, sum of n_l A(leaf), root area, node depth (N,) int64,
        leaf count, used lanes, leaf depth min, sum, max, histogram (LEAF_MAX + 1,) int64)
    """
    n = wide.shape[0]
    w = WIDE
    depth = np.zeros(n, np.int64)
    hist = np.zeros(LEAF_MAX + 1, np.int64)
    node_sum = 0.0
    leaf_sum = 0.0
    root_area = 0.0
    leaves = 0
    lanes = 0
    ld_min = np.int64(1) << 62
    ld_max = np.int64(0)
    ld_sum = np.int64(0)
    for k in range(n):
        ulx = math.inf
        uly = math.inf
        ulz = math.inf
        uhx = -math.inf
        uhy = -math.inf
        uhz = -math.inf
        for c in range(w):
            code = wide_i[k, 6 * w + c]
            if code == 0:            # empty lane (node 0, the root, is nobody's child)
                continue
            lanes += 1
            lx = np.float64(wide[k, c])
            ly = np.float64(wide[k, w + c])
            lz = np.float64(wide[k, 2 * w + c])
            hx = np.float64(wide[k, 3 * w + c])
            hy = np.float64(wide[k, 4 * w + c])
            hz = np.float64(wide[k, 5 * w + c])
            ulx = min(ulx, lx)
            uly = min(uly, ly)
            ulz = min(ulz, lz)
            uhx = max(uhx, hx)
            uhy = max(uhy, hy)
            uhz = max(uhz, hz)
            if code > 0:
                if code <= k:
                    raise ValueError("BVH wide nodes are not in pre-order")
                depth[code] = depth[k] + 1
            else:
                _, cnt = leaf_range(code)
                leaves += 1
                hist[cnt] += 1
                leaf_sum += cnt * _area(lx, ly, lz, hx, hy, hz)
                d = depth[k] + 1
                ld_min = min(ld_min, d)
                ld_max = max(ld_max, d)
                ld_sum += d
        a = _area(ulx, uly, ulz, uhx, uhy, uhz)
        if k == 0:
            root_area = a
        node_sum += a
    if leaves == 0:
        ld_min = 0
    return node_sum, leaf_sum, root_area, depth, leaves, lanes, ld_min, ld_sum, ld_max, hist


@jit
def _kd_walk(bounds, split, node):
    """Depth-first walk carrying each node's cell (left child = k + 1, right = node[k, 0]).

    -> (sum of interior cell areas, sum of n_l A(leaf cell), root area, max depth,
        leaf depth min, sum, max)
    """
    k_nodes = node.shape[0]
    st_n = np.empty(64, np.int64)
    st_c = np.empty((64, 7), np.float64)     # cell lo xyz, hi xyz, depth
    root = _area(bounds[0, 0], bounds[0, 1], bounds[0, 2],
                 bounds[1, 0], bounds[1, 1], bounds[1, 2])
    interior_sum = 0.0
    leaf_sum = 0.0
    depth_max = np.int64(0)
    ld_min = np.int64(1) << 62
    ld_max = np.int64(0)
    ld_sum = np.int64(0)
    if k_nodes == 0:
        return 0.0, 0.0, root, depth_max, np.int64(0), ld_sum, ld_max
    st_n[0] = 0
    for a in range(3):
        st_c[0, a] = bounds[0, a]
        st_c[0, 3 + a] = bounds[1, a]
    st_c[0, 6] = 0.0
    sp = 1
    cell = np.empty(7, np.float64)
    while sp > 0:
        sp -= 1
        k = st_n[sp]
        for a in range(7):
            cell[a] = st_c[sp, a]
        d = np.int64(cell[6])
        depth_max = max(depth_max, d)
        a_cell = _area(cell[0], cell[1], cell[2], cell[3], cell[4], cell[5])
        if node[k, 1] >= 0:
            cnt = node[k, 1]
            leaf_sum += cnt * a_cell
            ld_min = min(ld_min, d)
            ld_max = max(ld_max, d)
            ld_sum += d
            continue
        interior_sum += a_cell
        axis = -1 - node[k, 1]
        s = np.float64(split[k])
        if sp + 2 > st_n.shape[0]:
            grown_n = np.empty(2 * st_n.shape[0], np.int64)
            grown_c = np.empty((2 * st_n.shape[0], 7), np.float64)
            grown_n[:sp] = st_n[:sp]
            grown_c[:sp] = st_c[:sp]
            st_n = grown_n
            st_c = grown_c
        # right child below the left one on the stack, so the walk is pre-order
        st_n[sp] = node[k, 0]
        st_c[sp] = cell
        st_c[sp, axis] = s
        st_c[sp, 6] = d + 1
        sp += 1
        st_n[sp] = k + 1
        st_c[sp] = cell
        st_c[sp, 3 + axis] = s
        st_c[sp, 6] = d + 1
        sp += 1
    return interior_sum, leaf_sum, root, depth_max, ld_min, ld_sum, ld_max


def _memory(accel: Accel, fields) -> tuple[int, dict]:
    arrays = {f: int(getattr(accel, f).nbytes) for f in fields}
    return sum(arrays.values()), arrays


def _sah(c_trav, interior_sum, c_isect, leaf_sum, root_area) -> float:
    if not root_area > 0.0:
        return math.nan
    return float((c_trav * interior_sum + c_isect * leaf_sum) / root_area)


def accel_stats(accel: Accel, build_seconds: float, kind: str | None = None,
                triangles: int | None = None) -> dict:
    """Statistics of ``accel`` (keys and formulas in the module docstring).

    kind      : the kind string it was built with; None: from the tag ("bvh" for any BVH)
    triangles : the mesh's triangle count; None: inferred (BVH: ``bvh_prims`` size,
                KD-tree: distinct referenced triangles, brute force: 0)
    """
    if kind is None:
        kind = {ACCEL_NONE: "none", ACCEL_BVH: "bvh", ACCEL_KDTREE: "kdtree"}[accel.kind]
    if _KIND_TAGS.get(kind) != accel.kind:
        raise ValueError(f"accel kind {kind!r} does not match the structure's tag {accel.kind}")
    out = {"kind": kind, "build_seconds": float(build_seconds)}
    if accel.kind == ACCEL_NONE:
        out.update(triangles=int(triangles or 0), memory_bytes=0, memory_arrays={})
        return out
    if accel.kind == ACCEL_BVH:
        m = int(accel.bvh_prims.shape[0]) if triangles is None else int(triangles)
        node_sum, leaf_sum, root_area, depth, leaves, lanes, ld_min, ld_sum, ld_max, hist = \
            _bvh_walk(accel.bvh_wide, accel.bvh_wide_i)
        n = int(accel.bvh_wide.shape[0])
        hist = hist[:int(np.max(np.nonzero(hist)[0], initial=0)) + 1]
        refs = int(np.dot(np.arange(hist.size), hist))
        mem, arrays = _memory(accel, _BVH_ARRAYS)
        out.update(triangles=m, width=WIDE, nodes=n, interior=n, leaves=int(leaves),
                   empty_leaves=0, lanes_per_node=lanes / n if n else 0.0,
                   depth=int(depth.max(initial=0)), leaf_depth_min=int(ld_min),
                   leaf_depth_mean=ld_sum / leaves if leaves else 0.0,
                   leaf_depth_max=int(ld_max), leaf_histogram=[int(v) for v in hist],
                   references=refs, references_per_triangle=refs / m if m else 0.0,
                   sah_cost=_sah(BVH_TRAVERSAL_COST, node_sum, BVH_ISECT_COST, leaf_sum,
                                 root_area) if n else 0.0,
                   c_trav=float(BVH_TRAVERSAL_COST), c_isect=BVH_ISECT_COST,
                   memory_bytes=mem, memory_arrays=arrays)
        return out
    node = accel.kd_node
    m = int(np.unique(accel.kd_prims).size) if triangles is None else int(triangles)
    interior_sum, leaf_sum, root_area, depth, ld_min, ld_sum, ld_max = \
        _kd_walk(accel.kd_bounds, accel.kd_split, node)
    is_leaf = node[:, 1] >= 0
    sizes = node[is_leaf, 1]
    hist = np.bincount(sizes, minlength=1)
    leaves = int(sizes.size)
    refs = int(accel.kd_prims.shape[0])
    mem, arrays = _memory(accel, _KD_ARRAYS)
    out.update(triangles=m, nodes=int(node.shape[0]), interior=int(node.shape[0]) - leaves,
               leaves=leaves, empty_leaves=int(hist[0]), depth=int(depth),
               leaf_depth_min=int(ld_min), leaf_depth_mean=ld_sum / leaves if leaves else 0.0,
               leaf_depth_max=int(ld_max), leaf_histogram=[int(v) for v in hist],
               references=refs, references_per_triangle=refs / m if m else 0.0,
               sah_cost=_sah(KD_TRAVERSAL_COST, interior_sum, KD_ISECT_COST, leaf_sum,
                             root_area) if node.shape[0] else 0.0,
               c_trav=float(KD_TRAVERSAL_COST), c_isect=float(KD_ISECT_COST),
               memory_bytes=mem, memory_arrays=arrays)
    return out


__all__ = ["accel_stats", "BVH_ISECT_COST"]
