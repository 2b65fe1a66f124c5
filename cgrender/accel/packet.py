"""Ray packets: four rays walk the wide BVH together, for batches of coherent rays.

:func:`bvh_closest_packets` traces rays ``start .. end`` of a batch in packets of four
consecutive rays (``PACKET``), the way Embree's hybrid traversal handles coherent primary
rays: one walk of the tree serves the whole packet.  At a node the four slab tests
(:mod:`.simd_slab`) are independent, so the core overlaps them where one ray's walk is a
single chain of dependent loads, tests and branches; the decisions (which child next,
what to push, what to pop) are taken once per packet instead of once per ray.

Per packet the walk keeps an *active mask* of the rays that entered the current node.
At an interior node each active ray ``r`` slab-tests the eight child boxes against its
own interval ``[t_min, best_r]`` (``best_r``: its closest hit so far, rounded up to
float32); a child is visited when some active ray enters it, with the mask of those rays.
The child with the smallest entry distance over its rays is visited next, the others are
pushed farthest first, each stack entry keeping its code, its ray mask and every ray's
entry distance.  A popped entry keeps only the rays whose entry is not beyond their own
best hit (ties are still visited); with none left it is skipped.  A leaf is tested
against each active ray (:func:`.bvh._leaf_closest`).

Same hits as the one-ray walk: a ray tests a leaf only if it entered every box on the
way there with the same conservative float32 test, and it skips a subtree only when its
own best hit is strictly nearer than the subtree's box, so every triangle that could be
its closest hit (ties included) is tested.  The closest hit of a ray is then the smallest
``t``, lowest triangle index on ties, whatever the order the leaves came in: exactly the
hit of :func:`.bvh._closest_walk` and of brute force.

Incoherent rays (a packet whose rays part at the top of the tree) would pay four slab
tests at nodes that one ray needs.  The kernel measures, per packet, the mean number of
active rays per node visit; below ``_MIN_ACTIVE`` the rays of the next few packets are
traced one at a time (:func:`.bvh.bvh_closest_range`) before packets are tried again, a
run that doubles each time packets are tried in vain (``_SINGLE_RUN_FIRST`` packets up
to ``_SINGLE_RUN_MOST``).  Which way a ray is traced never changes its hit.

The stack bound is the one-ray walk's: a packet pushes at most WIDE - 1 entries at each
node of its current path, so ``Accel.stack_size`` entries suffice.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba.cpython.unsafe.numbers import trailing_zeros

from ..core.jit import fused, hot, jit
from .bvh import (
    _DOWN,
    _UP,
    WIDE,
    _child_code,
    _leaf_closest,
    _node_hits,
    _ray_setup,
    _round_toward,
    bvh_closest_range,
    finite_ray,
)

#: rays per packet (the active masks are 4-bit)
PACKET = 4
#: a packet's mean active rays per node visit below which packets do not pay
_MIN_ACTIVE = 2.0
#: packets traced one ray at a time after one that fell below _MIN_ACTIVE: the first
#: time, then twice as many after each packet tried in vain, up to the most; a packet
#: that pays resets the run (a stray silhouette packet costs little, and a stretch of
#: incoherent rays retries packets for one packet in 65)
_SINGLE_RUN_FIRST = 4
_SINGLE_RUN_MOST = 64


class PacketScratch(NamedTuple):
    """Per-thread scratch of :func:`bvh_closest_packets`.

    ray_d (P, 6) f8 origin, direction;  ray_f (P, 9) f4 near / far origins, inverse
    direction (:func:`.bvh._ray_setup`);  ray_n (P, 3) i8 near-plane offsets;
    best (P,) i8, best_t (P,) f8, bb (P, 2) f8 the hits so far, best32 (P,) f4 best_t
    rounded up;  te (P, WIDE) f4 entry distances of the current node's children;
    st_code (S,) i4, st_mask (S,) i4, st_key (S,) f4, st_t (S, P) f4: the stack;
    tb (16,) f8: the leaf test's lanes;  mode (2,) i8: the packets still to trace one ray
    at a time and the next such run's length, carried from one range to the next.
    """

    ray_d: np.ndarray
    ray_f: np.ndarray
    ray_n: np.ndarray
    best: np.ndarray
    best_t: np.ndarray
    bb: np.ndarray
    best32: np.ndarray
    te: np.ndarray
    st_code: np.ndarray
    st_mask: np.ndarray
    st_key: np.ndarray
    st_t: np.ndarray
    tb: np.ndarray
    mode: np.ndarray


@jit
def new_packet_scratch(stack_size):
    """Scratch for one thread (``stack_size``: the Accel's ``stack_size``, the same bound:
    a packet pushes at most WIDE - 1 entries a level, as one ray does)."""
    p = PACKET
    return PacketScratch(np.empty((p, 6)), np.empty((p, 9), np.float32),
                         np.empty((p, 3), np.int64), np.empty(p, np.int64), np.empty(p),
                         np.empty((p, 2)), np.empty(p, np.float32),
                         np.empty((p, WIDE), np.float32), np.empty(stack_size, np.int32),
                         np.empty(stack_size, np.int32), np.empty(stack_size, np.float32),
                         np.empty((stack_size, p), np.float32), np.empty(16),
                         np.array([0, _SINGLE_RUN_FIRST], np.int64))


@fused
def _load_ray(pk, r, origins, directions, i, t_max, top32):
    """Ray i of the batch into packet slot r, with no hit yet -> its bit of the packet's
    first active mask (0 for a non-finite ray: a miss, see :func:`.bvh.finite_ray`)."""
    ox = np.float64(origins[i, 0])
    oy = np.float64(origins[i, 1])
    oz = np.float64(origins[i, 2])
    dx = np.float64(directions[i, 0])
    dy = np.float64(directions[i, 1])
    dz = np.float64(directions[i, 2])
    nx, ny, nz, onx, ony, onz, ofx, ofy, ofz, ix32, iy32, iz32 = _ray_setup(
        ox, oy, oz, dx, dy, dz)
    d = pk.ray_d
    d[r, 0] = ox
    d[r, 1] = oy
    d[r, 2] = oz
    d[r, 3] = dx
    d[r, 4] = dy
    d[r, 5] = dz
    f = pk.ray_f
    f[r, 0] = onx
    f[r, 1] = ony
    f[r, 2] = onz
    f[r, 3] = ofx
    f[r, 4] = ofy
    f[r, 5] = ofz
    f[r, 6] = ix32
    f[r, 7] = iy32
    f[r, 8] = iz32
    n = pk.ray_n
    n[r, 0] = nx
    n[r, 1] = ny
    n[r, 2] = nz
    pk.best[r] = -1
    pk.best_t[r] = t_max
    pk.bb[r, 0] = 0.0
    pk.bb[r, 1] = 0.0
    pk.best32[r] = top32
    return (1 << r) if finite_ray(ox, oy, oz, dx, dy, dz) else 0


@fused
def _slab(wide, ref, nonneg, pk, r, tmin32):
    """Lane mask of the children of node ref that packet ray r enters (entries to te[r])."""
    n = pk.ray_n
    f = pk.ray_f
    return _node_hits(wide, ref, nonneg, n[r, 0], n[r, 1], n[r, 2], f[r, 0], f[r, 1], f[r, 2],
                      f[r, 3], f[r, 4], f[r, 5], f[r, 6], f[r, 7], f[r, 8], tmin32,
                      pk.best32[r], pk.te[r])


@fused
def _child(te, c, m0, m1, m2, m3):
    """Ray mask of child lane c, its order key (the least entry distance of its rays) and
    each ray's entry distance (inf for rays not entering it)."""
    inf = np.float32(np.inf)
    t0 = te[0, c] if (m0 >> c) & 1 else inf
    t1 = te[1, c] if (m1 >> c) & 1 else inf
    t2 = te[2, c] if (m2 >> c) & 1 else inf
    t3 = te[3, c] if (m3 >> c) & 1 else inf
    cm = ((m0 >> c) & 1) | (((m1 >> c) & 1) << 1) | (((m2 >> c) & 1) << 2) \
        | (((m3 >> c) & 1) << 3)
    return cm, min(min(t0, t1), min(t2, t3)), t0, t1, t2, t3


@fused
def _put(tri, tt, b1, b2, i, best, best_t, bb1, bb2):
    if best < 0:
        tri[i] = -1
        tt[i] = math.inf
        b1[i] = 0.0
        b2[i] = 0.0
    else:
        tri[i] = best
        tt[i] = best_t
        b1[i] = bb1
        b2[i] = bb2


@fused
def _packet_walk(wide, wide_i, blocks, t_min, t_max, nonneg, tmin32, pk, am):
    """Walk the tree with the rays ``am`` (a mask) of the packet in ``pk`` (hits into
    pk.best ...) -> (node visits, sum over visits of the active rays)."""
    st_code = pk.st_code
    st_mask = pk.st_mask
    st_key = pk.st_key
    st_t = pk.st_t
    te = pk.te
    d = pk.ray_d
    best = pk.best
    best_t = pk.best_t
    bb = pk.bb
    best32 = pk.best32
    visits = 0
    lanes = 0
    ref = np.int64(0)
    sp = 0
    if am == 0:
        return 0, 0
    while True:
        if ref >= 0:
            # ---- interior node: each active ray's slab test, the union of their masks
            visits += 1
            lanes += (am & 1) + ((am >> 1) & 1) + ((am >> 2) & 1) + ((am >> 3) & 1)
            m0 = _slab(wide, ref, nonneg, pk, 0, tmin32) if am & 1 else 0
            m1 = _slab(wide, ref, nonneg, pk, 1, tmin32) if am & 2 else 0
            m2 = _slab(wide, ref, nonneg, pk, 2, tmin32) if am & 4 else 0
            m3 = _slab(wide, ref, nonneg, pk, 3, tmin32) if am & 8 else 0
            u = m0 | m1 | m2 | m3
            if u != 0:
                c = trailing_zeros(u)
                u &= u - 1
                n_code = _child_code(wide_i, ref, c)
                n_mask, n_key, n0, n1, n2, n3 = _child(te, c, m0, m1, m2, m3)
                if u != 0:
                    base = sp
                    while u != 0:
                        c = trailing_zeros(u)
                        u &= u - 1
                        code = _child_code(wide_i, ref, c)
                        cm, key, t0, t1, t2, t3 = _child(te, c, m0, m1, m2, m3)
                        if key < n_key:
                            code, n_code = n_code, code
                            cm, n_mask = n_mask, cm
                            key, n_key = n_key, key
                            t0, n0 = n0, t0
                            t1, n1 = n1, t1
                            t2, n2 = n2, t2
                            t3, n3 = n3, t3
                        # insertion into this node's run of the stack, farthest at the bottom
                        q = sp
                        while q > base and st_key[q - 1] < key:
                            st_key[q] = st_key[q - 1]
                            st_code[q] = st_code[q - 1]
                            st_mask[q] = st_mask[q - 1]
                            for r in range(PACKET):
                                st_t[q, r] = st_t[q - 1, r]
                            q -= 1
                        st_key[q] = key
                        st_code[q] = code
                        st_mask[q] = cm
                        st_t[q, 0] = t0
                        st_t[q, 1] = t1
                        st_t[q, 2] = t2
                        st_t[q, 3] = t3
                        sp += 1
                ref = n_code
                am = n_mask
                continue
        else:
            # ---- leaf: each active ray's closest hit among its triangles
            for r in range(PACKET):
                if (am >> r) & 1:
                    k, t, u1, u2, changed = _leaf_closest(
                        blocks, ref, d[r, 0], d[r, 1], d[r, 2], d[r, 3], d[r, 4], d[r, 5],
                        t_min, t_max, pk.tb, best[r], best_t[r], bb[r, 0], bb[r, 1])
                    if changed:
                        best[r] = k
                        best_t[r] = t
                        bb[r, 0] = u1
                        bb[r, 1] = u2
                        best32[r] = _round_toward(t, _UP)
        # ---- pop the nearest pending entry some ray of which is not beyond its best hit
        found = False
        while sp > 0:
            sp -= 1
            a = st_mask[sp]
            if st_t[sp, 0] > best32[0]:
                a &= ~1
            if st_t[sp, 1] > best32[1]:
                a &= ~2
            if st_t[sp, 2] > best32[2]:
                a &= ~4
            if st_t[sp, 3] > best32[3]:
                a &= ~8
            if a != 0:
                ref = st_code[sp]
                am = a
                found = True
                break
        if not found:
            return visits, lanes


@hot
def bvh_closest_packets(wide, wide_i, blocks, origins, directions, t_min, t_max, start, end,
                        tri, tt, b1, b2, stack_n, stack_t, te, tb, pk):
    """Closest hits of rays ``start .. end`` into ``tri``, ``tt``, ``b1``, ``b2``, in
    packets of PACKET consecutive rays (see the module docstring), the remainder and the
    rays of incoherent stretches one at a time with the one-ray scratch ``stack_n``,
    ``stack_t``, ``te``, ``tb``.  The hits are those of :func:`.bvh._closest_walk` for
    each ray.  Returns how many of the rays went in packets."""
    if wide.shape[0] == 0:
        for i in range(start, end):
            _put(tri, tt, b1, b2, i, -1, math.inf, 0.0, 0.0)
        return 0
    tmin32 = _round_toward(t_min, _DOWN)
    nonneg = tmin32 >= 0.0
    top32 = _round_toward(t_max, _UP)
    single = pk.mode[0]
    run = pk.mode[1]
    packed = 0
    i = start
    while i < end:
        if end - i < PACKET or single > 0:
            # a run of single rays (or the remainder) in one call (see bvh_closest_range)
            j = min(end, i + PACKET * single) if single > 0 else end
            single = max(0, single - (j - i) // PACKET)
            bvh_closest_range(wide, wide_i, blocks, origins, directions, t_min, t_max, i, j,
                              tri, tt, b1, b2, stack_n, stack_t, te, tb)
            i = j
            continue
        am = np.int64(0)        # typed, not a literal: see bvh._UP
        for r in range(PACKET):
            am |= _load_ray(pk, r, origins, directions, i + r, t_max, top32)
        visits, lanes = _packet_walk(wide, wide_i, blocks, t_min, t_max, nonneg, tmin32, pk,
                                     am)
        for r in range(PACKET):
            _put(tri, tt, b1, b2, i + r, pk.best[r], pk.best_t[r], pk.bb[r, 0], pk.bb[r, 1])
        if lanes < _MIN_ACTIVE * visits:
            single = run
            run = min(2 * run, _SINGLE_RUN_MOST)
        else:
            run = _SINGLE_RUN_FIRST
        packed += PACKET
        i += PACKET
    pk.mode[0] = single
    pk.mode[1] = run
    return packed
