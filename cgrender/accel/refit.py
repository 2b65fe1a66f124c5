"""BVH refit and reuse: keep a built structure while the mesh it was built for persists.

Refit
-----
A mesh that deforms but keeps its triangles (a skinned character: same ``indices``, new
``positions``) does not need a new tree: :func:`refit_bvh` keeps the topology of the 8-wide
BVH (which triangles each leaf holds, which node is whose child) and recomputes every box
bottom-up.  Wide nodes are in depth-first pre-order, so a child always has a larger index
than its parent and one pass from the last node to the root sees every child first:

    leaf lane:      box = union of the boxes of its triangles (new positions)
    interior lane:  box = union of the lanes of its child node

Each lane's exact float32 box is then padded exactly as the build pads its binary nodes
(``ACCEL_BOX_PAD_REL`` of the largest extent, then one float32 ulp outwards), so a refit
over unchanged positions reproduces the built arrays bit for bit, and a refit tree, like
every structure, returns the same hits as brute force (the traversal prunes only on
conservative boxes).  The leaf-ordered vertex blocks (:func:`.bvh.leaf_blocks`) are recomputed
from the new positions.  The
price of a refit is tree quality: boxes of a topology chosen for another pose overlap more
as the pose drifts away, so rays visit more nodes; the hits do not change.  So
:func:`cached_accel` measures each refit with :func:`wide_area_ratio` (summed lane box
areas over the root's area, the SAH's estimate of nodes a ray tests) and builds anew
once it exceeds ``REBUILD_RATIO`` (1.5) times the value of the tree as built.

Reuse (:func:`cached_accel`)
----------------------------
:func:`cached_accel` is :func:`~cgrender.accel.build_accel` with memory: it keys a
structure by the kind and a digest of the float32 positions and int32 indices (a 256-bit
hash of the bytes, :func:`content_hash`, and the shapes: about 3 ms for 1.3M triangles
against about a second to build), so

* the same mesh again (another camera, another tile of a distributed frame, another
  render of an unchanged scene) returns the structure built before;
* the same ``indices`` with new ``positions`` (an animation frame) refits the BVH of
  that topology (the kinds ``bvh`` and ``bvh-median``; a KD-tree is rebuilt);
* anything else builds.

The key is the content, not the arrays' identity, so changing the arrays in place can
never return a stale tree.  :data:`CACHE_ENTRIES` structures are kept (least recently
used dropped first); ``ACCEL_COUNTS`` counts builds, refits and hits (tests, benchmarks),
and :func:`clear_accel_cache` forgets everything.
"""
from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np

from ..core.constants import ACCEL_BOX_PAD_REL
from ..core.jit import jit
from .bvh import (
    _W_CHILD,
    _W_COUNT,
    _W_HI,
    WIDE,
    _aligned_empty,
    fill_leaf_blocks,
    leaf_range,
    padded_box,
)

#: structures kept by :func:`cached_accel`
CACHE_ENTRIES = 2
#: a refit whose :func:`wide_area_ratio` exceeds this multiple of the tree as built is
#: replaced by a new build (which then becomes the topology later frames refit)
REBUILD_RATIO = 1.5
#: calls of :func:`cached_accel` since import, by outcome: "build", "refit", "hit"
ACCEL_COUNTS = {"build": 0, "refit": 0, "hit": 0}
_CACHE: OrderedDict = OrderedDict()       # (kind, mesh digest) -> (topology digest, Accel)
_LOCK = threading.Lock()


@jit
def wide_area_ratio(wide, wide_i):
    """SAH quality proxy of a wide BVH: the summed surface areas of every used lane box
    over the area of the root's box (the expected nodes tested by a random ray, up to a
    constant).  Refits compare it with the value of the tree as built."""
    total = 0.0
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for k in range(wide.shape[0]):
        for q in range(WIDE):
            if wide_i[k, _W_COUNT + q] == 0 and wide_i[k, _W_CHILD + q] <= 0:
                continue
            e0 = np.float64(wide[k, _W_HI + q]) - np.float64(wide[k, q])
            e1 = np.float64(wide[k, _W_HI + WIDE + q]) - np.float64(wide[k, WIDE + q])
            e2 = np.float64(wide[k, _W_HI + 2 * WIDE + q]) - np.float64(wide[k, 2 * WIDE + q])
            total += e0 * e1 + e1 * e2 + e2 * e0
            if k == 0:
                for a in range(3):
                    lo[a] = min(lo[a], np.float64(wide[k, a * WIDE + q]))
                    hi[a] = max(hi[a], np.float64(wide[k, _W_HI + a * WIDE + q]))
    if wide.shape[0] == 0:
        return 1.0
    r0 = hi[0] - lo[0]
    r1 = hi[1] - lo[1]
    r2 = hi[2] - lo[2]
    root = r0 * r1 + r1 * r2 + r2 * r0
    return total / root if root > 0.0 else 1.0


@jit
def _refit_kernel(wide, wide_i, prims, positions, indices, pad_rel):
    """Recompute every lane box of ``wide`` in place from ``positions`` (see the module
    docstring); exact (unpadded) node boxes are kept in a scratch array."""
    nn = wide.shape[0]
    exact = np.empty((nn, 6), np.float32)
    for k in range(nn - 1, -1, -1):
        for a in range(3):
            exact[k, a] = np.inf
            exact[k, 3 + a] = -np.inf
        for q in range(WIDE):
            count = wide_i[k, _W_COUNT + q]
            code = wide_i[k, _W_CHILD + q]
            if count == 0 and code <= 0:
                continue                        # an empty lane
            lo0 = np.float32(np.inf)
            lo1 = np.float32(np.inf)
            lo2 = np.float32(np.inf)
            hi0 = np.float32(-np.inf)
            hi1 = np.float32(-np.inf)
            hi2 = np.float32(-np.inf)
            if code < 0:                        # a leaf: its triangles
                off, c = leaf_range(code)
                for j in range(off, off + c):
                    t = prims[j]
                    for v in range(3):
                        i = indices[t, v]
                        x = positions[i, 0]
                        y = positions[i, 1]
                        z = positions[i, 2]
                        lo0 = min(lo0, x)
                        lo1 = min(lo1, y)
                        lo2 = min(lo2, z)
                        hi0 = max(hi0, x)
                        hi1 = max(hi1, y)
                        hi2 = max(hi2, z)
            else:                               # an interior child, already refit
                lo0 = exact[code, 0]
                lo1 = exact[code, 1]
                lo2 = exact[code, 2]
                hi0 = exact[code, 3]
                hi1 = exact[code, 4]
                hi2 = exact[code, 5]
            exact[k, 0] = min(exact[k, 0], lo0)
            exact[k, 1] = min(exact[k, 1], lo1)
            exact[k, 2] = min(exact[k, 2], lo2)
            exact[k, 3] = max(exact[k, 3], hi0)
            exact[k, 4] = max(exact[k, 4], hi1)
            exact[k, 5] = max(exact[k, 5], hi2)
            # the build's padding, so unchanged positions give the same boxes
            (wide[k, q], wide[k, WIDE + q], wide[k, 2 * WIDE + q], wide[k, _W_HI + q],
             wide[k, _W_HI + WIDE + q], wide[k, _W_HI + 2 * WIDE + q]) = padded_box(
                lo0, lo1, lo2, hi0, hi1, hi2, pad_rel)


def refit_bvh(accel, positions: np.ndarray, indices: np.ndarray):
    """The BVH ``accel`` (built over ``indices``) with its boxes and leaf triangle blocks recomputed
    for new ``positions`` (n, 3) float32 over the same ``indices`` (m, 3) int32 -> a new
    Accel (``accel`` itself is not changed).  Raises ValueError for a structure that is
    not a BVH or a mesh of another triangle count."""
    from . import ACCEL_BVH

    if accel.kind != ACCEL_BVH:
        raise ValueError("only a BVH can be refit")
    positions = np.ascontiguousarray(positions, dtype=np.float32)
    indices = np.ascontiguousarray(indices, dtype=np.int32)
    if indices.shape[0] != accel.bvh_prims.shape[0]:
        raise ValueError(f"the BVH holds {accel.bvh_prims.shape[0]} triangles, the mesh "
                         f"{indices.shape[0]}")
    wide = _aligned_empty(accel.bvh_wide.shape, np.float32)   # the traversal's 64-byte rows
    wide[...] = accel.bvh_wide
    wide_i = wide.view(np.int32)
    _refit_kernel(wide, wide_i, accel.bvh_prims, positions, indices, ACCEL_BOX_PAD_REL)
    blocks = _aligned_empty(accel.bvh_tris.shape, np.float32)
    fill_leaf_blocks(wide_i, accel.bvh_prims, positions, indices, blocks, blocks.view(np.int32))
    return accel._replace(bvh_wide=wide, bvh_wide_i=wide_i, bvh_tris=blocks)


_P1 = np.uint64(0x9E3779B185EBCA87)
_P2 = np.uint64(0xC2B2AE3D27D4EB4F)
_P3 = np.uint64(0x165667B19E3779F9)
_R31 = np.uint64(31)
_R33 = np.uint64(33)
_R29 = np.uint64(29)
_R32 = np.uint64(32)


@jit
def _lane_hashes(words):
    """Four 64-bit hashes of a uint64 array: word i goes to lane i % 4, each lane
    ``acc = rotl(acc + w P2, 31) P1`` from its own seed (the accumulate step of
    xxHash64, Collet), then a final avalanche (xor-shifts and multiplies) per lane.
    Memory-bound: about 5x zlib's crc32 + adler32 over the same bytes."""
    a0 = _P1 + _P2
    a1 = _P2
    a2 = np.uint64(0)
    a3 = np.uint64(0) - _P1
    n = words.shape[0]
    m = n - (n & 3)
    for i in range(0, m, 4):
        a0 = a0 + words[i] * _P2
        a0 = ((a0 << _R31) | (a0 >> _R33)) * _P1
        a1 = a1 + words[i + 1] * _P2
        a1 = ((a1 << _R31) | (a1 >> _R33)) * _P1
        a2 = a2 + words[i + 2] * _P2
        a2 = ((a2 << _R31) | (a2 >> _R33)) * _P1
        a3 = a3 + words[i + 3] * _P2
        a3 = ((a3 << _R31) | (a3 >> _R33)) * _P1
    for i in range(m, n):           # the last 0-3 words, each into its own lane
        w = words[i] * _P2
        if i - m == 0:
            a0 = (((a0 + w) << _R31) | ((a0 + w) >> _R33)) * _P1
        elif i - m == 1:
            a1 = (((a1 + w) << _R31) | ((a1 + w) >> _R33)) * _P1
        else:
            a2 = (((a2 + w) << _R31) | ((a2 + w) >> _R33)) * _P1
    out = np.empty(4, np.uint64)
    out[0] = a0
    out[1] = a1
    out[2] = a2
    out[3] = a3
    for k in range(4):
        h = out[k]
        h ^= h >> _R33
        h *= _P2
        h ^= h >> _R29
        h *= _P3
        h ^= h >> _R32
        out[k] = h
    return out


#: arrays of fewer bytes are hashed by hashlib's BLAKE2b (about 1 ms per MiB), not by
#: :func:`_lane_hashes`, whose first-run compile (about 0.7 s) pays only for big meshes
HASH_KERNEL_MIN = 1 << 20


def content_hash(a: np.ndarray) -> tuple:
    """A 256-bit hash of the bytes of ``a`` (any dtype, shape, size) -> 4 ints plus the
    bytes left after the last whole 8-byte word; one pass at memory speed (the key of
    :func:`cached_accel`: about 3 ms for the positions and indices of 1.3M triangles,
    where zlib's crc32 + adler32 took 16 ms, paid on every render and every tile).

    Below HASH_KERNEL_MIN bytes the 4 ints are BLAKE2b's 256-bit digest of all the bytes
    (no bytes left over); an array's size alone picks the way, so equal arrays always
    hash alike."""
    m = np.ascontiguousarray(a).reshape(-1).view(np.uint8)    # any size, empty too
    if m.shape[0] < HASH_KERNEL_MIN:
        import hashlib
        d = hashlib.blake2b(m, digest_size=32).digest()
        return (*(int.from_bytes(d[i:i + 8], "little") for i in range(0, 32, 8)), b"")
    n8 = m.shape[0] // 8
    words = m[:8 * n8].view(np.uint64) if n8 else np.zeros(0, np.uint64)
    return (*(int(h) for h in _lane_hashes(words)), bytes(m[8 * n8:]))


def _digest(a: np.ndarray) -> tuple:
    return (a.dtype.str, a.shape, content_hash(a))


def clear_accel_cache() -> None:
    """Forget every structure kept by :func:`cached_accel`."""
    with _LOCK:
        _CACHE.clear()


def cached_accel(positions: np.ndarray, indices: np.ndarray, kind: str = "bvh"):
    """:func:`~cgrender.accel.build_accel` (default parameters) through the reuse cache:
    the structure built before for the same mesh, a refit BVH for new positions over the
    same indices, or a new build (see the module docstring)."""
    from . import ACCEL_BVH, ACCEL_KINDS, build_accel

    positions = np.ascontiguousarray(positions, dtype=np.float32)
    indices = np.ascontiguousarray(indices, dtype=np.int32)
    topo = _digest(indices)
    key = (kind, _digest(positions), topo)
    with _LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            ACCEL_COUNTS["hit"] += 1
            return hit[0]
        base = None
        if kind in ACCEL_KINDS and kind.startswith("bvh") and indices.shape[0] > 0:
            for (k2, p2, t2), entry in reversed(_CACHE.items()):
                if k2 == kind and t2 == topo and p2[1] == positions.shape:
                    base = entry
                    break
    accel = None
    if base is not None:
        accel = refit_bvh(base[0], positions, indices)
        built_ratio = base[1]
        if built_ratio is None:     # measured at the first refit, not at every build
            built_ratio = wide_area_ratio(base[0].bvh_wide, base[0].bvh_wide_i)
        outcome = "refit"
        if wide_area_ratio(accel.bvh_wide, accel.bvh_wide_i) > REBUILD_RATIO * built_ratio:
            accel = None                    # the old topology fits this pose badly
    if accel is None:
        accel = build_accel(positions, indices, kind)
        # the tree's quality as built, against which its refits are judged: measured
        # when the first refit needs it (a render that never refits does not compile
        # wide_area_ratio, about 0.7 s on a fresh cache)
        built_ratio = None if accel.kind == ACCEL_BVH else 1.0
        outcome = "build"
    with _LOCK:
        ACCEL_COUNTS[outcome] += 1
        _CACHE[key] = (accel, built_ratio)
        while len(_CACHE) > CACHE_ENTRIES:
            _CACHE.popitem(last=False)
    return accel


__all__ = ["refit_bvh", "cached_accel", "clear_accel_cache", "wide_area_ratio", "ACCEL_COUNTS",
           "CACHE_ENTRIES", "REBUILD_RATIO"]
