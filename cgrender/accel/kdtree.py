"""KD-tree: spatial splits by a surface-area heuristic, flattened nodes, stack traversal.

Build
-----
A KD-tree cuts space, not the triangle list: every interior node splits its cell by an
axis-aligned plane into two non-overlapping cells, and a triangle whose box straddles the
plane is referenced from both children (pbrt-v3 4.4, after Havran 2000 and Wald & Havran
2006).  The plane is chosen by the SAH::

    cost = C_trav + C_isect (1 - b) (p_L N_L + p_R N_R),   p = SA(child cell) / SA(cell)

with ``b = KD_EMPTY_BONUS`` when one side is empty, against the leaf cost ``C_isect N``.
Candidate planes: for nodes of up to ``KD_EXACT_MAX`` references, every triangle-box edge
strictly inside the cell (the exact SAH of pbrt); for bigger nodes, ``KD_BINS`` equally
spaced planes per axis with counts from a histogram of box edges (binned SAH, linear per
node; the counts are then approximate, the partition is exact).  A node becomes a leaf
when it holds one reference, at depth ``round(8 + 1.3 log2 m)`` (pbrt's limit), when no
plane lies inside the cell, or after the split cost has exceeded the leaf cost three times
on the way down (pbrt's "bad refines"; a single bad split may still pay off below).

Classification (triangle box ``[lo, hi]`` on the split axis, plane ``s``): left iff
``lo < s``, right iff ``hi > s``; a triangle lying in the plane (``lo = hi = s``) goes to
both.  So a triangle touching the plane from one side is referenced only there, which is
why planes at box edges pay off.

Layout (depth-first, the left child follows its parent)::

    split[k]   float32 plane position (interior nodes)
    node[k, 0] interior: index of the right child (left child = k + 1);  leaf: offset into prims
    node[k, 1] interior: -1 - axis (< 0);                                 leaf: count (>= 0)
    prims      int32 triangle references of the leaves
    bounds     (2, 3) float64 scene box, padded like the BVH boxes

Traversal
---------
Front-to-back with an explicit stack of ``(node, t_enter, t_exit)`` (pbrt-v3 4.4.3).  The
classic pitfall: a straddling triangle tested in the near cell may be hit *beyond* that
cell, while a nearer hit sits in the next cell.  Here a hit found anywhere is only a
candidate that shrinks ``t_best``; the traversal goes on until no pending cell starts
before ``t_best`` (entries equal to it are still visited, so ties resolve like brute
force).  A ray that meets a plane within ``KD_T_EPS_REL`` of a cell's t range visits both
children, so rounding in ``t_split`` never skips a cell; a ray starting on a plane (or
running in it, ``d = 0`` on that axis) visits both children over its whole range.

The split test is also inclusive in space: a ray that passes within ``eps`` =
``ACCEL_BOX_PAD_REL`` x the scene's extent of a plane, inside the cell's t range, visits
both children (in t: ``tol >= eps / |d_axis|``).  Why: Möller–Trumbore accepts hits up to
``TRI_BARY_EPS`` outside a triangle (no cracks at shared edges), so a hit may lie just
outside the triangle's box, across a plane from the only cell that references it.  A ray
grazing a split plane along a shared edge then met only the neighbour, farther by 1e-12,
where brute force and the BVH return the nearer face (a counterexample found by an
edge-aimed ray probe, now in tests/test_kdtree.py).  Padding the triangles' boxes
instead fixes it too, but makes every neighbour of a box-edge plane straddle it: 1.5-1.7x
the references.

The KD-tree reads its triangles through ``positions`` / ``indices`` (no leaf-ordered
copy: references are duplicated), which with its deeper traversal makes it several times
slower than the BVH; it is here as the spatial-subdivision alternative and cross-check.
"""
from __future__ import annotations

import math

import numpy as np

from ..core.constants import ACCEL_BOX_PAD_REL, KD_T_EPS_REL
from ..core.jit import fused, hot, jit
from .bvh import triangle_boxes
from .intersect import inv_dir, ray_triangle, slab_inv

#: SAH costs (relative) and the empty-side bonus.  The traversal cost and bonus are
#: pbrt-v3's KdTreeAccel defaults; pbrt's intersection cost is 80, but on the icosphere
#: k=6 the depth limit decides the tree: 4, 20 and 80 give the same 175k nodes and the
#: same throughput within noise (measured when the KD-tree was added)
KD_TRAVERSAL_COST = 1.0
KD_ISECT_COST = 4.0
KD_EMPTY_BONUS = 0.5
#: nodes with at most this many references try every box edge; bigger ones use bins
KD_EXACT_MAX = 32
KD_BINS = 32


def kd_max_depth(m: int) -> int:
    """pbrt's depth limit round(8 + 1.3 log2 m)."""
    return int(round(8 + 1.3 * math.log2(max(m, 1))))


# =============================================================================== build

@jit
def _cell_area(b, axis, s, side):
    """Half surface area of the cell b (6 floats) cut at s on axis, side 0 = below."""
    ex = b[3] - b[0]
    ey = b[4] - b[1]
    ez = b[5] - b[2]
    if axis == 0:
        ex = (s - b[0]) if side == 0 else (b[3] - s)
    elif axis == 1:
        ey = (s - b[1]) if side == 0 else (b[4] - s)
    else:
        ez = (s - b[2]) if side == 0 else (b[5] - s)
    return ex * ey + ey * ez + ez * ex


@jit
def _sides(lo, hi, s):
    """(goes left, goes right) for a triangle box [lo, hi] and the plane s."""
    planar = lo == s and hi == s
    return (lo < s) or planar, (hi > s) or planar


@jit
def _best_plane(box, buf, s0, n, cell, c_trav, c_isect, bonus, hist_lo, hist_hi):
    """SAH plane for the n references buf[s0:s0+n] in cell -> (cost, axis, position)."""
    area = (cell[3] - cell[0]) * (cell[4] - cell[1]) + (cell[4] - cell[1]) * (cell[5] - cell[2]) \
        + (cell[5] - cell[2]) * (cell[3] - cell[0])
    best_cost = np.inf
    best_axis = -1
    best_s = np.float32(0.0)
    if not area > 0.0:
        return best_cost, best_axis, best_s
    inv_area = 1.0 / area
    for a in range(3):
        clo = cell[a]
        chi = cell[3 + a]
        if not chi > clo:
            continue
        if n <= KD_EXACT_MAX:
            for q in range(2 * n):
                t = buf[s0 + q // 2]
                s = box[t, a] if (q & 1) == 0 else box[t, 3 + a]
                if not (s > clo and s < chi):
                    continue
                nl = 0
                nr = 0
                for j in range(n):
                    u = buf[s0 + j]
                    gl, gr = _sides(box[u, a], box[u, 3 + a], s)
                    nl += gl
                    nr += gr
                pl = _cell_area(cell, a, s, 0) * inv_area
                pr = _cell_area(cell, a, s, 1) * inv_area
                eb = bonus if (nl == 0 or nr == 0) else 0.0
                cost = c_trav + c_isect * (1.0 - eb) * (pl * nl + pr * nr)
                if cost < best_cost:
                    best_cost = cost
                    best_axis = a
                    best_s = s
        else:
            nb = KD_BINS
            for q in range(nb):
                hist_lo[q] = 0
                hist_hi[q] = 0
            scale = nb / (np.float64(chi) - np.float64(clo))
            for j in range(n):
                u = buf[s0 + j]
                bl = int((np.float64(box[u, a]) - clo) * scale)
                bh = int((np.float64(box[u, 3 + a]) - clo) * scale)
                hist_lo[min(max(bl, 0), nb - 1)] += 1
                hist_hi[min(max(bh, 0), nb - 1)] += 1
            # plane k (1..nb-1) at clo + k (chi - clo) / nb: N_L = #lo below it, N_R = #hi above
            nl = 0
            nr = n
            for k in range(1, nb):
                nl += hist_lo[k - 1]
                nr -= hist_hi[k - 1]
                s = np.float32(clo + (np.float64(chi) - np.float64(clo)) * k / nb)
                if not (s > clo and s < chi):
                    continue
                pl = _cell_area(cell, a, s, 0) * inv_area
                pr = _cell_area(cell, a, s, 1) * inv_area
                eb = bonus if (nl == 0 or nr == 0) else 0.0
                cost = c_trav + c_isect * (1.0 - eb) * (pl * nl + pr * nr)
                if cost < best_cost:
                    best_cost = cost
                    best_axis = a
                    best_s = s
    return best_cost, best_axis, best_s


@jit
def _grow_i32(a, need):
    cap = a.shape[0]
    while cap < need:
        cap *= 2
    b = np.empty(cap, np.int32)
    for i in range(a.shape[0]):
        b[i] = a[i]
    return b


@jit
def _kd_build(box, root, max_depth, c_trav, c_isect, bonus):
    """-> (split, node, prims, K nodes used, R references used, depth reached)."""
    m = box.shape[0]
    buf = np.empty(max(4 * m, 64), np.int32)     # reference lists, used as a stack
    for i in range(m):
        buf[i] = i
    ncap = 2 * m + 64
    split = np.zeros(ncap, np.float32)
    node = np.zeros((ncap, 2), np.int32)
    prims = np.empty(max(2 * m, 64), np.int32)
    nref = 0
    nn = 0
    scap = max_depth + 4
    st_i = np.empty((scap, 5), np.int64)          # start, n, parent, depth, bad refines
    st_b = np.empty((scap, 6), np.float32)        # cell
    st_i[0, 0] = 0
    st_i[0, 1] = m
    st_i[0, 2] = -1
    st_i[0, 3] = 0
    st_i[0, 4] = 0
    for c in range(6):
        st_b[0, c] = root[c]
    sp = 1
    cell = np.empty(6, np.float32)
    hist_lo = np.zeros(KD_BINS, np.int64)
    hist_hi = np.zeros(KD_BINS, np.int64)
    depth_reached = 0
    while sp > 0:
        sp -= 1
        s0 = st_i[sp, 0]
        n = st_i[sp, 1]
        parent = st_i[sp, 2]
        d = st_i[sp, 3]
        bad = st_i[sp, 4]
        for c in range(6):
            cell[c] = st_b[sp, c]
        top = s0 + n                 # everything above this segment is finished
        while True:
            if nn == split.shape[0]:
                split = _grow_f32(split, 2 * nn)
                node = _grow_node(node, 2 * nn)
            k = nn
            nn += 1
            if parent >= 0:
                node[parent, 0] = k
            depth_reached = max(depth_reached, d)
            make_leaf = n <= 1 or d >= max_depth
            axis = -1
            s = np.float32(0.0)
            if not make_leaf:
                cost, axis, s = _best_plane(box, buf, s0, n, cell, c_trav, c_isect, bonus,
                                            hist_lo, hist_hi)
                leaf_cost = c_isect * n
                if cost > leaf_cost:
                    bad += 1
                if axis < 0 or (cost > 4.0 * leaf_cost and n < 16) or bad >= 3:
                    make_leaf = True
            if make_leaf:
                if nref + n > prims.shape[0]:
                    prims = _grow_i32(prims, nref + n)
                for j in range(n):
                    prims[nref + j] = buf[s0 + j]
                node[k, 0] = nref
                node[k, 1] = n
                nref += n
                break
            # partition into [top, top + nr) right and [top + nr, top + nr + nl) left
            nl = 0
            nr = 0
            for j in range(n):
                u = buf[s0 + j]
                gl, gr = _sides(box[u, axis], box[u, 3 + axis], s)
                nl += gl
                nr += gr
            if top + nl + nr > buf.shape[0]:
                buf = _grow_i32(buf, top + nl + nr)
            ir = top
            il = top + nr
            for j in range(n):
                u = buf[s0 + j]
                gl, gr = _sides(box[u, axis], box[u, 3 + axis], s)
                if gr:
                    buf[ir] = u
                    ir += 1
                if gl:
                    buf[il] = u
                    il += 1
            split[k] = s
            node[k, 1] = -1 - axis
            # the right child waits on the stack; the left one is built next (node k + 1)
            st_i[sp, 0] = top
            st_i[sp, 1] = nr
            st_i[sp, 2] = k
            st_i[sp, 3] = d + 1
            st_i[sp, 4] = bad
            for c in range(6):
                st_b[sp, c] = cell[c]
            st_b[sp, axis] = s
            sp += 1
            cell[3 + axis] = s
            s0 = top + nr
            n = nl
            top = s0 + n
            parent = -1
            d += 1
    return split, node, prims, nn, nref, depth_reached


@jit
def _grow_f32(a, cap):
    b = np.zeros(cap, np.float32)
    for i in range(a.shape[0]):
        b[i] = a[i]
    return b


@jit
def _grow_node(a, cap):
    b = np.zeros((cap, 2), np.int32)
    for i in range(a.shape[0]):
        b[i, 0] = a[i, 0]
        b[i, 1] = a[i, 1]
    return b


def build_kdtree(positions: np.ndarray, indices: np.ndarray, max_depth: int | None = None,
                 traversal_cost: float = KD_TRAVERSAL_COST, isect_cost: float = KD_ISECT_COST,
                 empty_bonus: float = KD_EMPTY_BONUS):
    """Build a KD-tree -> (bounds (2, 3) f8, split (K,) f4, node (K, 2) i4, prims (R,) i4, depth).

    positions : (n, 3) float32;  indices : (m, 3) int32.  ``max_depth`` defaults to
    :func:`kd_max_depth`.  See the module docstring for the layout.
    """
    positions = np.ascontiguousarray(positions, dtype=np.float32)
    indices = np.ascontiguousarray(indices, dtype=np.int32)
    m = indices.shape[0]
    if m == 0:
        return (np.zeros((2, 3)), np.zeros(0, np.float32), np.zeros((0, 2), np.int32),
                np.zeros(0, np.int32), 0)
    if max_depth is None:
        max_depth = kd_max_depth(m)
    box = triangle_boxes(positions, indices)
    root = np.concatenate([box[:, :3].min(axis=0), box[:, 3:].max(axis=0)]).astype(np.float32)
    split, node, prims, nn, nref, depth = _kd_build(box, root, int(max_depth),
                                                    float(traversal_cost), float(isect_cost),
                                                    float(empty_bonus))
    split, node, prims = split[:nn].copy(), node[:nn].copy(), prims[:nref].copy()
    lo = root[:3].astype(np.float64)
    hi = root[3:].astype(np.float64)
    pad = ACCEL_BOX_PAD_REL * float(np.max(hi - lo)) + 1e-30
    bounds = np.stack([np.nextafter(lo - pad, -np.inf), np.nextafter(hi + pad, np.inf)])
    return bounds, split, node, prims, int(depth)


# =============================================================================== traversal

@fused
def _kd_leaf(kprims, positions, indices, off, cnt, ox, oy, oz, dx, dy, dz, t_min, t_max,
             best, best_t, bb1, bb2, first):
    """Test a leaf's triangles; a hit is a candidate wherever along the ray it lies.
    ``first``: stop at the first hit (any-hit queries).  -> (best, best_t, bb1, bb2,
    triangles tested)."""
    tested = 0
    for j in range(off, off + cnt):
        tested += 1
        p = kprims[j]
        i0 = indices[p, 0]
        i1 = indices[p, 1]
        i2 = indices[p, 2]
        h, t, u, v = ray_triangle(ox, oy, oz, dx, dy, dz,
                                  positions[i0, 0], positions[i0, 1], positions[i0, 2],
                                  positions[i1, 0], positions[i1, 1], positions[i1, 2],
                                  positions[i2, 0], positions[i2, 1], positions[i2, 2],
                                  t_min, t_max)
        if h and (t < best_t or (t == best_t and p < best)):
            best = p
            best_t = t
            bb1 = u
            bb2 = v
            if first:
                break
    return best, best_t, bb1, bb2, tested


@hot
def _kd_walk(bounds, split, node, kprims, positions, indices,
             ox, oy, oz, dx, dy, dz, t_min, t_max, stack_n, stack_t, first):
    """The one front-to-back walk behind :func:`kd_closest_hit` (``first`` False) and
    :func:`kd_any_hit` (``first`` True: return at the first hit) -> (tri, t, b1, b2,
    nodes, tests): ``nodes`` nodes visited (interior and leaf), ``tests`` triangle tests
    (a triangle referenced by several leaves counts once per leaf)."""
    best = np.int64(-1)
    best_t = t_max
    bb1 = 0.0
    bb2 = 0.0
    nodes = 0
    tests = 0
    if node.shape[0] == 0:
        return -1, math.inf, 0.0, 0.0, 0, 0
    ix = inv_dir(dx)
    iy = inv_dir(dy)
    iz = inv_dir(dz)
    hit, ta, tb = slab_inv(ox, oy, oz, ix, iy, iz, bounds[0, 0], bounds[0, 1], bounds[0, 2],
                           bounds[1, 0], bounds[1, 1], bounds[1, 2], t_min, t_max)
    if not hit:
        return -1, math.inf, 0.0, 0.0, 0, 0
    # the spatial margin of a split test (see "Traversal" in the module docstring)
    eps = ACCEL_BOX_PAD_REL * max(bounds[1, 0] - bounds[0, 0], bounds[1, 1] - bounds[0, 1],
                                  bounds[1, 2] - bounds[0, 2])
    k = 0
    sp = 0
    while True:
        nodes += 1
        info = node[k, 1]
        if info < 0:
            axis = -1 - info
            s = np.float64(split[k])
            if axis == 0:
                o = ox
                dd = dx
                inv = ix
            elif axis == 1:
                o = oy
                dd = dy
                inv = iy
            else:
                o = oz
                dd = dz
                inv = iz
            left = k + 1
            right = node[k, 0]
            below_first = o < s or (o == s and dd <= 0.0)
            near = left if below_first else right
            far = right if below_first else left
            if dd == 0.0:
                # parallel to the plane: stays on its side; in (or within eps of) the
                # plane: in both cells
                if abs(o - s) <= eps:
                    stack_n[sp] = far
                    stack_t[2 * sp] = ta
                    stack_t[2 * sp + 1] = tb
                    sp += 1
                k = near
                continue
            ts = (s - o) * inv
            # rounding of ts, and eps in space: a ray grazing the plane visits both sides
            tol = max(KD_T_EPS_REL * max(abs(ts), abs(tb)), eps * abs(inv))
            if ts > tb + tol or ts < -tol:
                k = near          # the plane lies beyond the cell's range or behind
            elif ts <= tol:
                # the ray starts on the plane (within rounding): both cells, whole range
                stack_n[sp] = far
                stack_t[2 * sp] = ta
                stack_t[2 * sp + 1] = tb
                sp += 1
                k = near
            elif ts < ta - tol:
                k = far           # crossed before the range
            else:
                stack_n[sp] = far
                stack_t[2 * sp] = max(ta, ts - tol)
                stack_t[2 * sp + 1] = tb
                sp += 1
                k = near
                tb = min(tb, ts + tol)
            continue
        best, best_t, bb1, bb2, tested = _kd_leaf(kprims, positions, indices, node[k, 0],
                                                  info, ox, oy, oz, dx, dy, dz, t_min, t_max,
                                                  best, best_t, bb1, bb2, first)
        tests += tested
        if first and best >= 0:
            break
        found = False
        while sp > 0:
            sp -= 1
            if stack_t[2 * sp] <= best_t:     # cells starting at the best t still count
                k = stack_n[sp]
                ta = stack_t[2 * sp]
                tb = stack_t[2 * sp + 1]
                found = True
                break
        if not found:
            break
    if best < 0:
        return -1, math.inf, 0.0, 0.0, nodes, tests
    return best, best_t, bb1, bb2, nodes, tests


@hot
def kd_closest_hit(bounds, split, node, kprims, positions, indices,
                   ox, oy, oz, dx, dy, dz, t_min, t_max, stack_n, stack_t):
    """Closest hit -> (tri, t, b1, b2); tri = -1, t = inf on a miss.

    Scratch: ``stack_n`` int32 of at least depth + 2 entries, ``stack_t`` float64 of twice
    that.  Ties (equal t) go to the lower triangle index.
    """
    tri, t, b1, b2, _nodes, _tests = _kd_walk(bounds, split, node, kprims, positions,
                                              indices, ox, oy, oz, dx, dy, dz, t_min, t_max,
                                              stack_n, stack_t, False)
    return tri, t, b1, b2


@hot
def kd_closest_hit_cost(bounds, split, node, kprims, positions, indices,
                        ox, oy, oz, dx, dy, dz, t_min, t_max, stack_n, stack_t):
    """:func:`kd_closest_hit` and its cost -> (tri, t, b1, b2, nodes visited, triangle
    tests)."""
    return _kd_walk(bounds, split, node, kprims, positions, indices,
                    ox, oy, oz, dx, dy, dz, t_min, t_max, stack_n, stack_t, False)


@hot
def kd_any_hit(bounds, split, node, kprims, positions, indices,
               ox, oy, oz, dx, dy, dz, t_min, t_max, stack_n, stack_t):
    """True iff some triangle is hit with t_min < t < t_max (returns at the first)."""
    tri, _t, _b1, _b2, _n, _k = _kd_walk(bounds, split, node, kprims, positions, indices,
                                         ox, oy, oz, dx, dy, dz, t_min, t_max,
                                         stack_n, stack_t, True)
    return tri >= 0
