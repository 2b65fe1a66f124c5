"""Triangle setup, tile binning and traversal with exact integer edge functions.

Sample space
------------
The rasterizer works on the supersampled grid: with ``ssaa = N`` the image of W x H
pixels has ``Ws = N W`` by ``Hs = N H`` samples; sample (sx, sy) has its centre at
(sx + 0.5, sy + 0.5) in sample units, i.e. pixel (x, y) holds the samples
``x N + i, y N + j`` at pixel coordinates ``x + (i + 0.5) / N``.  Row 0 is the top.

Edge functions and the fill rule
--------------------------------
Vertices are snapped to 1/256 of a sample (``SUBPIXEL_BITS``), so with integer
coordinates X, Y the edge function of the directed edge a -> b at sample P::

    E_ab(P) = (X_b - X_a)(P_y - Y_a) - (Y_b - Y_a)(P_x - X_a)

is exact (int64).  Triangles are oriented so that the area term A = E_01(V2) > 0; then P
is inside when all three E are > 0, and a sample exactly on an edge (E = 0) belongs to the
triangle only when that edge is a *top* edge (horizontal, dy = 0, dx > 0: the triangle
lies below it, y grows downwards) or a *left* edge (dy < 0).  A shared edge appears with
opposite directions in its two triangles, so exactly one of them owns samples on it:
meshes cover every sample once, with no gaps and no double hits.

The screen barycentrics are lambda_0 : lambda_1 : lambda_2 = E_12 : E_20 : E_01.
"""
from __future__ import annotations

import math

import numpy as np

from ...core.constants import SUBPIXEL_SCALE
from ...core.jit import band, band_hot, callee, fused, jit, jit_inline
from ...core.parallel import run_ranges, split
from ...core.prefetch import prefetch_row
from ...textures.surface import is_cut, may_cut, triangle_uv
from .clip import MAX_CLIP_VERTS, clip_polygon, outcodes
from .zbuffer import clear_tile, depth_select, depth_test, depth_write

HALF_SAMPLE = SUBPIXEL_SCALE // 2
CSLOT_IDENTITY = -1
CSLOT_SWAPPED = -2
CSLOT_EMPTY = -3          # a dead slot (ScreenTriangles)
#: the setup pass prefetches the vertex records of the triangle this many ahead
TRIANGLES_AHEAD = 32


@jit_inline
def edge_function(xa, ya, xb, yb, px, py):
    """E_ab(P) = (x_b - x_a)(p_y - y_a) - (y_b - y_a)(p_x - x_a) (exact on integers)."""
    return (xb - xa) * (py - ya) - (yb - ya) * (px - xa)


@jit_inline
def is_top_left(xa, ya, xb, yb):
    """Top-left rule for the edge a -> b of a triangle with positive area (y down)."""
    dy = yb - ya
    return dy < 0 or (dy == 0 and xb - xa > 0)


@jit_inline
def snap(v):
    """Sample-space coordinate -> fixed point (round to nearest 1/256 sample)."""
    return np.int64(math.floor(v * SUBPIXEL_SCALE + 0.5))


@jit_inline
def first_sample(fixed_min):
    """Smallest sample index whose centre (256 s + 128) is >= fixed_min."""
    return -((HALF_SAMPLE - fixed_min) // SUBPIXEL_SCALE)


@jit_inline
def last_sample(fixed_max):
    """Largest sample index whose centre is <= fixed_max."""
    return (fixed_max - HALF_SAMPLE) // SUBPIXEL_SCALE


# --------------------------------------------------------------------------- setup

@jit_inline
def _project(v, ws, hs):
    """Clip-space (x, y, z, w) -> fixed-point sample coordinates (X, Y)."""
    inv_w = 1.0 / v[3]
    return snap((v[0] * inv_w + 1.0) * 0.5 * ws), snap((1.0 - v[1] * inv_w) * 0.5 * hs)


@fused
def _store(slot, Xa, Ya, Xb, Yb, Xc, Yc, qa, qb, qc, da, db, dc, ws, hs, facing, src,
           fx, fy, q, dep, bbox, face, source):
    """Write screen triangle ``slot`` from fixed-point vertices, 1/w and depths.

    One signature for both callers (int64 coordinates, slot and src; float32 1/w and
    depths, as stored), inlined by LLVM (@fused): compiled once instead of Numba
    copying its IR into the setup and clip passes.

    Returns 0 when the vertices kept their order, 1 when b and c were swapped to make the
    area positive.  A triangle that covers no sample centre (degenerate after snapping,
    or falling between sample centres) is stored with an empty bounding box
    (sx0 > sx1), which binning skips.
    """
    area = edge_function(Xa, Ya, Xb, Yb, Xc, Yc)
    swapped = 0
    if area < 0:  # orient to positive area
        Xb, Yb, Xc, Yc = Xc, Yc, Xb, Yb
        qb, qc = qc, qb
        db, dc = dc, db
        swapped = 1
    sx0 = max(first_sample(min(Xa, min(Xb, Xc))), 0)
    sx1 = min(last_sample(max(Xa, max(Xb, Xc))), ws - 1)
    sy0 = max(first_sample(min(Ya, min(Yb, Yc))), 0)
    sy1 = min(last_sample(max(Ya, max(Yb, Yc))), hs - 1)
    if area == 0 or sx0 > sx1 or sy0 > sy1:
        sx0 = 1
        sx1 = 0
    fx[slot, 0] = Xa
    fx[slot, 1] = Xb
    fx[slot, 2] = Xc
    fy[slot, 0] = Ya
    fy[slot, 1] = Yb
    fy[slot, 2] = Yc
    q[slot, 0] = qa
    q[slot, 1] = qb
    q[slot, 2] = qc
    dep[slot, 0] = da
    dep[slot, 1] = db
    dep[slot, 2] = dc
    bbox[slot, 0] = sx0
    bbox[slot, 1] = sy0
    bbox[slot, 2] = sx1
    bbox[slot, 3] = sy1
    face[slot] = facing
    source[slot] = src
    return swapped


@jit_inline
def _emit(va, vb, vc, ws, hs, depth_a, depth_b, facing, src, slot, fx, fy, q, dep, bbox,
          face, source):
    """Project clip-space vertices va, vb, vc (4-tuples) into screen triangle ``slot``
    (:func:`_store`)."""
    Xa, Ya = _project(va, ws, hs)
    Xb, Yb = _project(vb, ws, hs)
    Xc, Yc = _project(vc, ws, hs)
    f4 = np.float32     # as stored (and as setup_range passes them): one _store
    return _store(np.int64(slot), Xa, Ya, Xb, Yb, Xc, Yc,
                  f4(1.0 / va[3]), f4(1.0 / vb[3]), f4(1.0 / vc[3]),
                  f4(depth_a * va[2] + depth_b * va[3]), f4(depth_a * vb[2] + depth_b * vb[3]),
                  f4(depth_a * vc[2] + depth_b * vc[3]), ws, hs, facing, np.int64(src),
                  fx, fy, q, dep, bbox, face, source)


@jit_inline
def _kill(slot, fx, fy, q, dep, bbox, face, source, cslot, src):
    """Mark ``slot`` dead: no piece of triangle src is drawn there (culled, outside the
    frustum or clipped away).  Its vertices are all (0, 0): a degenerate triangle."""
    for k in range(3):
        fx[slot, k] = 0
        fy[slot, k] = 0
        q[slot, k] = 0.0
        dep[slot, k] = 0.0
    bbox[slot, 0] = 1
    bbox[slot, 1] = 0
    bbox[slot, 2] = 0
    bbox[slot, 3] = 0
    face[slot] = 1
    source[slot] = src
    cslot[slot] = CSLOT_EMPTY


@jit_inline
def _facing_sign(nx, ny, nz, ax, ay, az, eye, forward, ortho):
    """+1 when the normal (nx, ny, nz) of a triangle through a faces the eye, else -1."""
    if ortho:
        s = -(nx * forward[0] + ny * forward[1] + nz * forward[2])
    else:
        s = nx * (eye[0] - ax) + ny * (eye[1] - ay) + nz * (eye[2] - az)
    return 1 if s > 0.0 else -1


@jit_inline
def _facing(i, positions, indices, eye, forward, ortho):
    """+1 when triangle i's CCW side faces the eye (as gl_FrontFacing), else -1."""
    i0 = indices[i, 0]
    i1 = indices[i, 1]
    i2 = indices[i, 2]
    e1x = positions[i1, 0] - positions[i0, 0]
    e1y = positions[i1, 1] - positions[i0, 1]
    e1z = positions[i1, 2] - positions[i0, 2]
    e2x = positions[i2, 0] - positions[i0, 0]
    e2y = positions[i2, 1] - positions[i0, 1]
    e2z = positions[i2, 2] - positions[i0, 2]
    return _facing_sign(e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x,
                        positions[i0, 0], positions[i0, 1], positions[i0, 2],
                        eye, forward, ortho)


@jit_inline
def _clip_vertex(clip, v):
    return clip[v, 0], clip[v, 1], clip[v, 2], clip[v, 3]


@callee
def _clip_triangle(va, vb, vc, mask, guard):
    """Clip one triangle against the planes in ``mask``: (vertices, weights, count)."""
    cv = np.empty((MAX_CLIP_VERTS, 4))
    cb = np.zeros((MAX_CLIP_VERTS, 3))
    for c in range(4):
        cv[0, c] = va[c]
        cv[1, c] = vb[c]
        cv[2, c] = vc[c]
    cb[0, 0] = 1.0
    cb[1, 1] = 1.0
    cb[2, 2] = 1.0
    # a typed 3: a literal compiles clip_polygon for Literal[int](3) besides int64
    n = clip_polygon(cv, cb, np.int64(3), mask, guard,
                     np.empty((MAX_CLIP_VERTS, 4)), np.empty((MAX_CLIP_VERTS, 3)))
    return cv, cb, n


class ScreenTriangles:
    """What :func:`setup_triangles` returns, in this order (plain arrays for kernels).

    fx, fy : (T, 3) int32    fixed-point sample-space vertex coordinates, area > 0
    q      : (T, 3) float32  1 / w_clip per vertex (for perspective-correct weights)
    depth  : (T, 3) float32  camera-space depth per vertex
    bbox   : (T, 4) int32    inclusive sample bounds sx0, sy0, sx1, sy1 (empty: sx0 > sx1)
    face   : (T,) int8       +1 front-facing, -1 back-facing
    source : (T,) int32      index of the source (unclipped) mesh triangle
    cslot  : (T,) int32      unclipped: CSLOT_IDENTITY (weights = identity) or
                             CSLOT_SWAPPED (vertices 1 and 2 swapped to orient the area);
                             clipped: a row of cbary; CSLOT_EMPTY: a dead slot
    cbary  : (C, 3, 3) float32  row k = weights of the source triangle's vertices at the
                             clipped triangle's vertex k

    Slot i < m (the mesh's triangle count) holds mesh triangle i, or its first clipped
    piece; a dead slot (culled, outside the frustum, clipped away: cslot = CSLOT_EMPTY)
    has an empty box and is never drawn.  The further pieces of clipped triangles follow
    from slot m on, in mesh order.  The layout depends on nothing but the input, so the
    image is the same for any number of threads.
    Coordinates stay below 2**29 in magnitude (guard band), so int32 holds them and the
    edge functions, evaluated in int64, are exact.
    """


@band
def vertex_records(v0, v1, clip, positions, ws, hs, guard, depth_a, depth_b, vi, vf):
    """Per-vertex half of triangle setup, for vertices v0..v1-1 (a vertex is shared by
    about six triangles: project it once).

    Row v of the (n, 8) record, seen as int32 ``vi`` and float32 ``vf`` (two views of
    one buffer, so a triangle's three gathers touch three 32-byte rows):
    vi[v, 0:2] fixed-point X, Y; vi[v, 2] outcodes ``view | clip << 8`` (clip.outcodes);
    vf[v, 3] 1 / w; vf[v, 4] depth_a z + depth_b w; vf[v, 5:8] the world position.
    X, Y, 1/w and depth are set only when the clip code is 0 (inside every clip plane).
    """
    for v in range(v0, v1):
        x = clip[v, 0]
        y = clip[v, 1]
        z = clip[v, 2]
        w = clip[v, 3]
        vm, cm = outcodes(x, y, z, w, guard)
        vi[v, 2] = vm | (cm << 8)
        if cm == 0:
            X, Y = _project((x, y, z, w), ws, hs)
            vi[v, 0] = X
            vi[v, 1] = Y
            vf[v, 3] = 1.0 / w
            vf[v, 4] = depth_a * z + depth_b * w
        vf[v, 5] = positions[v, 0]
        vf[v, 6] = positions[v, 1]
        vf[v, 7] = positions[v, 2]


@band
def setup_range(i0, i1, indices, vi, vf, eye, forward, ortho, cull_back, ws, hs,
                fx, fy, q, dep, bbox, face, source, cslot, needs_clip):
    """Screen triangles i0..i1-1 into slots i0..i1-1 from the vertex records; a
    triangle that crosses a clip plane is left dead with ``needs_clip[i] = 1`` for
    :func:`clip_pass`.  The records of the triangle TRIANGLES_AHEAD further on are
    prefetched (core/prefetch.py): a large mesh's triangles gather rows megabytes apart."""
    for i in range(i0, i1):
        j = i + TRIANGLES_AHEAD
        if j < i1:
            prefetch_row(vi, indices[j, 0])
            prefetch_row(vi, indices[j, 1])
            prefetch_row(vi, indices[j, 2])
        a = indices[i, 0]
        b = indices[i, 1]
        c = indices[i, 2]
        ca = vi[a, 2]
        cb = vi[b, 2]
        cc = vi[c, 2]
        needs_clip[i] = 0
        if (ca & cb & cc & 0xFF) != 0:        # wholly outside one frustum plane
            _kill(i, fx, fy, q, dep, bbox, face, source, cslot, i)
            continue
        if ((ca | cb | cc) >> 8) != 0:
            _kill(i, fx, fy, q, dep, bbox, face, source, cslot, i)
            needs_clip[i] = 1
            continue
        ax = vf[a, 5]
        ay = vf[a, 6]
        az = vf[a, 7]
        e1x = vf[b, 5] - ax
        e1y = vf[b, 6] - ay
        e1z = vf[b, 7] - az
        e2x = vf[c, 5] - ax
        e2y = vf[c, 6] - ay
        e2z = vf[c, 7] - az
        facing = _facing_sign(e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z,
                              e1x * e2y - e1y * e2x, ax, ay, az, eye, forward, ortho)
        if cull_back and facing < 0:
            _kill(i, fx, fy, q, dep, bbox, face, source, cslot, i)
            continue
        swapped = _store(i, np.int64(vi[a, 0]), np.int64(vi[a, 1]), np.int64(vi[b, 0]),
                         np.int64(vi[b, 1]), np.int64(vi[c, 0]), np.int64(vi[c, 1]),
                         vf[a, 3], vf[b, 3], vf[c, 3], vf[a, 4], vf[b, 4], vf[c, 4],
                         ws, hs, facing, i, fx, fy, q, dep, bbox, face, source)
        cslot[i] = CSLOT_SWAPPED if swapped else CSLOT_IDENTITY


@jit
def clip_pass(todo, m, clip, positions, indices, eye, forward, ortho, cull_back, ws, hs,
              guard, depth_a, depth_b, fx, fy, q, dep, bbox, face, source, cslot, cbary):
    """Clip the triangles listed in ``todo`` (ascending): the first piece of triangle i
    goes to slot i, the others to slots m, m + 1, ... in order; piece k's weights to
    cbary row k.  Returns (slots used, cbary rows used), or (-1, -1) when the arrays
    are too short (the caller grows them and calls again)."""
    nxt = m
    rows = 0
    for j in range(todo.shape[0]):
        i = todo[j]
        facing = _facing(i, positions, indices, eye, forward, ortho)
        if cull_back and facing < 0:
            continue
        va = _clip_vertex(clip, indices[i, 0])
        vb = _clip_vertex(clip, indices[i, 1])
        vc = _clip_vertex(clip, indices[i, 2])
        vma, cma = outcodes(va[0], va[1], va[2], va[3], guard)
        vmb, cmb = outcodes(vb[0], vb[1], vb[2], vb[3], guard)
        vmc, cmc = outcodes(vc[0], vc[1], vc[2], vc[3], guard)
        cv, cb, n = _clip_triangle(va, vb, vc, cma | cmb | cmc, guard)
        if n < 3:
            continue
        if nxt + n - 3 > fx.shape[0] or rows + n - 2 > cbary.shape[0]:
            return -1, -1
        p0 = (cv[0, 0], cv[0, 1], cv[0, 2], cv[0, 3])
        for k in range(1, n - 1):  # fan triangulation of the convex clipped polygon
            if k == 1:
                slot = i
            else:
                slot = nxt
                nxt += 1
            swapped = _emit(p0, (cv[k, 0], cv[k, 1], cv[k, 2], cv[k, 3]),
                            (cv[k + 1, 0], cv[k + 1, 1], cv[k + 1, 2], cv[k + 1, 3]),
                            ws, hs, depth_a, depth_b, facing, i, slot,
                            fx, fy, q, dep, bbox, face, source)
            rb = k + 1 if swapped else k
            rc = k if swapped else k + 1
            for c in range(3):
                cbary[rows, 0, c] = cb[0, c]
                cbary[rows, 1, c] = cb[rb, c]
                cbary[rows, 2, c] = cb[rc, c]
            cslot[slot] = rows
            rows += 1
    return nxt, rows


VERTEX_RANGE = 1 << 16     # vertices per range of the vertex-record pass
SETUP_RANGE = 1 << 16      # triangles per range of the setup pass


def setup_triangles(clip, positions, indices, eye, forward, ortho, cull_back, ws, hs, guard,
                    depth_a, depth_b):
    """Vertex clip coordinates -> screen triangles (see :class:`ScreenTriangles`).

    Three passes: project every vertex once (:func:`vertex_records`), set up every
    triangle that needs no clipping in its own slot (:func:`setup_range`), both over
    ranges on the thread pool; then clip the few that cross a clip plane
    (:func:`clip_pass`, serial).
    ``depth = depth_a * z_clip + depth_b * w_clip`` (camera-space depth, affine in clip).
    """
    n = clip.shape[0]
    m = indices.shape[0]
    rec = np.empty((n, 8), np.int32)
    vi, vf = rec, rec.view(np.float32)
    run_ranges(vertex_records, split(n, VERTEX_RANGE),
               (clip, positions, ws, hs, guard, depth_a, depth_b, vi, vf))
    spare = 16 + m // 64       # room for the extra pieces of clipped triangles
    while True:
        cap = m + spare
        fx = np.empty((cap, 3), np.int32)
        fy = np.empty((cap, 3), np.int32)
        q = np.empty((cap, 3), np.float32)
        dep = np.empty((cap, 3), np.float32)
        bbox = np.empty((cap, 4), np.int32)
        face = np.empty(cap, np.int8)
        source = np.empty(cap, np.int32)
        cslot = np.empty(cap, np.int32)
        needs_clip = np.empty(m, np.int8)
        run_ranges(setup_range, split(m, SETUP_RANGE),
                   (indices, vi, vf, eye, forward, ortho, cull_back, ws, hs,
                    fx, fy, q, dep, bbox, face, source, cslot, needs_clip))
        todo = np.flatnonzero(needs_clip).astype(np.int32)
        cbary = np.empty(((MAX_CLIP_VERTS - 2) * todo.size, 3, 3), np.float32)
        # nothing to clip (most scenes): what clip_pass would return, without compiling
        # it (with its clipper, about 4 s of a first run's CPU)
        t, rows = m, 0
        if todo.size:
            t, rows = clip_pass(todo, m, clip, positions, indices, eye, forward, ortho,
                                cull_back, ws, hs, guard, depth_a, depth_b,
                                fx, fy, q, dep, bbox, face, source, cslot, cbary)
        if t >= 0:
            return (fx[:t], fy[:t], q[:t], dep[:t], bbox[:t], face[:t], source[:t],
                    cslot[:t], cbary[:rows])
        spare = (MAX_CLIP_VERTS - 3) * todo.size


# --------------------------------------------------------------------------- binning

@band
def bin_count(c0, c1, per, order, bbox, shift, ntx, counts):
    """counts[c, k]: entries of chunk c (order[c per : (c + 1) per]) in tile k (tiles of
    ``1 << shift`` samples: a box's bounds are >= 0, so ``>> shift`` is the division)."""
    n = order.shape[0]
    for c in range(c0, c1):
        for j in range(c * per, min(n, (c + 1) * per)):
            t = order[j]
            if bbox[t, 0] > bbox[t, 2]:
                continue
            tx0 = bbox[t, 0] >> shift
            tx1 = bbox[t, 2] >> shift
            ty0 = bbox[t, 1] >> shift
            ty1 = bbox[t, 3] >> shift
            if tx0 == tx1 and ty0 == ty1:       # most boxes: one tile
                counts[c, ty0 * ntx + tx0] += 1
                continue
            for ty in range(ty0, ty1 + 1):
                for tx in range(tx0, tx1 + 1):
                    counts[c, ty * ntx + tx] += 1


@band
def bin_fill(c0, c1, per, order, bbox, shift, ntx, cursor, tile_list):
    """Write chunk c's entries at cursor[c, k] onwards in tile k's list."""
    n = order.shape[0]
    for c in range(c0, c1):
        for j in range(c * per, min(n, (c + 1) * per)):
            t = order[j]
            if bbox[t, 0] > bbox[t, 2]:
                continue
            tx0 = bbox[t, 0] >> shift
            tx1 = bbox[t, 2] >> shift
            ty0 = bbox[t, 1] >> shift
            ty1 = bbox[t, 3] >> shift
            if tx0 == tx1 and ty0 == ty1:       # most boxes: one tile
                k = ty0 * ntx + tx0
                tile_list[cursor[c, k]] = t
                cursor[c, k] += 1
                continue
            for ty in range(ty0, ty1 + 1):
                for tx in range(tx0, tx1 + 1):
                    k = ty * ntx + tx
                    tile_list[cursor[c, k]] = t
                    cursor[c, k] += 1


def bin_triangles(order, bbox, tile, ntx, nty, nchunks):
    """Bucket screen triangles into square tiles of ``tile`` samples.

    ``order`` is the processing order (identity for the Z-buffer, far-to-near for the
    painter's algorithm); each tile's list keeps that order, and triangles with an empty
    box are left out.  Chunks of ``order`` are counted and filled on the thread pool,
    chunk c's entries placed after those of chunks < c, so the lists are the same for any
    number of threads.
    Returns (tile_start (ntiles + 1,) int64, tile_list (total,) int32).  ``tile`` is a
    power of two (the passes shift instead of dividing: an integer division per box
    bound cost more than the rest of a pass).
    """
    shift = int(tile).bit_length() - 1
    if tile < 1 or (1 << shift) != tile:
        raise ValueError(f"the tile size must be a power of two, not {tile}")
    ntiles = ntx * nty
    n = order.shape[0]
    nchunks = max(1, min(nchunks, n))
    per = (n + nchunks - 1) // nchunks
    counts = np.zeros((nchunks, ntiles), np.int64)
    ranges = split(nchunks, 1)
    run_ranges(bin_count, ranges, (per, order, bbox, shift, ntx, counts))
    # tile-major prefix sum: tile k's list is chunk 0's entries, then chunk 1's, ...
    flat = counts.T.ravel()
    cursor_t = np.empty(flat.size + 1, np.int64)
    cursor_t[0] = 0
    np.cumsum(flat, out=cursor_t[1:])
    tile_start = cursor_t[::nchunks].copy()
    cursor = cursor_t[:-1].reshape(ntiles, nchunks).T.copy()   # advanced by bin_fill
    tile_list = np.empty(int(cursor_t[-1]), np.int32)
    run_ranges(bin_fill, ranges, (per, order, bbox, shift, ntx, cursor, tile_list))
    return tile_start, tile_list


# --------------------------------------------------------------------------- traversal

@callee
def _cut_sample(cutout, textures, t, f12, f20, f01, q0, q1, q2):
    """True when the sample with edge values (f12, f20, f01) of screen triangle t lies on
    a cut-away point of its source triangle (perspective-correct uv, as fragment.py)."""
    b0 = f12 * q0
    b1 = f20 * q1
    b2 = f01 * q2
    s = b0 + b1 + b2
    b0 /= s
    b1 /= s
    b2 /= s
    c = cutout.cslot[t]
    cbary = cutout.cbary
    if c == CSLOT_SWAPPED:
        b1, b2 = b2, b1
    elif c >= 0:
        m0, m1, m2 = b0, b1, b2
        b0 = m0 * cbary[c, 0, 0] + m1 * cbary[c, 1, 0] + m2 * cbary[c, 2, 0]
        b1 = m0 * cbary[c, 0, 1] + m1 * cbary[c, 1, 1] + m2 * cbary[c, 2, 1]
        b2 = m0 * cbary[c, 0, 2] + m1 * cbary[c, 1, 2] + m2 * cbary[c, 2, 2]
    o = cutout.source[t]
    u, v = triangle_uv(cutout.uvs, cutout.indices, o, b0, b1, b2)
    return is_cut(textures, cutout.alpha, cutout.alpha_cutoff, cutout.material_id[o], u, v)


@band_hot
def raster_tiles(first, last, tile, ntx, tile_start, tile_list, fx, fy, q, dep, bbox,
                 zbuf, ids, overdraw, painter, cutout, textures):
    """Clear tiles first..last-1 of ``zbuf`` and ``ids`` (depth +inf, id -1) and traverse
    every triangle binned to them, writing depth and triangle id per sample (pipeline.py
    runs ranges of tiles on the thread pool: tiles are disjoint, so there are no races).

    Z-buffer (zbuffer.py): a sample is written when its depth is strictly less than the
    stored one, so among equal depths the earlier triangle (lower slot) wins.  Painter:
    no test, later triangles in the (far-to-near) list overwrite earlier ones.

    Cut-outs: a sample of a triangle whose material has alpha_cutoff > 0 is dropped
    before the depth test when its point is cut away (textures/surface.py is_cut), so
    the surface behind shows through (``cutout``: contract.Cutout; ``textures``: the
    scene's Textures, for mat_alpha).

    Overdraw: when ``overdraw`` is a sample buffer (not empty), every fragment adds one
    at its sample: each sample a triangle covers, before the cut-out and depth tests.

    Without reference counting (``band_hot``: it allocates nothing): with it, every
    triangle's reads of the Cutout bundle's arrays were atomic increments and decrements.
    """
    count = overdraw.shape[0] != 0
    alpha_cutoff = cutout.alpha_cutoff
    material_id = cutout.material_id
    source = cutout.source
    for k in range(first, last):
        tx0 = (k % ntx) * tile
        ty0 = (k // ntx) * tile
        tx1 = tx0 + tile - 1
        ty1 = ty0 + tile - 1
        clear_tile(zbuf, ids, ty0, ty1, tx0, tx1)
        for e in range(tile_start[k], tile_start[k + 1]):
            t = tile_list[e]
            x0 = max(bbox[t, 0], tx0)
            x1 = min(bbox[t, 2], tx1)
            y0 = max(bbox[t, 1], ty0)
            y1 = min(bbox[t, 3], ty1)
            X0 = np.int64(fx[t, 0])
            X1 = np.int64(fx[t, 1])
            X2 = np.int64(fx[t, 2])
            Y0 = np.int64(fy[t, 0])
            Y1 = np.int64(fy[t, 1])
            Y2 = np.int64(fy[t, 2])
            # bias -1 turns "E > 0" into "E + bias >= 0" for edges that are not top-left
            b12 = 0 if is_top_left(X1, Y1, X2, Y2) else -1
            b20 = 0 if is_top_left(X2, Y2, X0, Y0) else -1
            b01 = 0 if is_top_left(X0, Y0, X1, Y1) else -1
            w0 = q[t, 0] * dep[t, 0]
            w1 = q[t, 1] * dep[t, 1]
            w2 = q[t, 2] * dep[t, 2]
            q0 = q[t, 0]
            q1 = q[t, 1]
            q2 = q[t, 2]
            cuts = may_cut(alpha_cutoff, material_id[source[t]])
            step12 = -(Y2 - Y1) * SUBPIXEL_SCALE
            step20 = -(Y0 - Y2) * SUBPIXEL_SCALE
            step01 = -(Y1 - Y0) * SUBPIXEL_SCALE
            px0 = np.int64(x0) * SUBPIXEL_SCALE + HALF_SAMPLE
            py0 = np.int64(y0) * SUBPIXEL_SCALE + HALF_SAMPLE
            # the edge values at (x0, sy), stepped down a sample per row (exact integers)
            r12 = edge_function(X1, Y1, X2, Y2, px0, py0)
            r20 = edge_function(X2, Y2, X0, Y0, px0, py0)
            r01 = edge_function(X0, Y0, X1, Y1, px0, py0)
            down12 = (X2 - X1) * SUBPIXEL_SCALE
            down20 = (X0 - X2) * SUBPIXEL_SCALE
            down01 = (X1 - X0) * SUBPIXEL_SCALE
            for sy in range(y0, y1 + 1):
                e12 = r12
                e20 = r20
                e01 = r01
                r12 += down12
                r20 += down20
                r01 += down01
                inside = False
                for sx in range(x0, x1 + 1):
                    # all three >= 0: no sign bit in their bitwise or (one branch)
                    if ((e12 + b12) | (e20 + b20) | (e01 + b01)) >= 0:
                        inside = True
                        if count:
                            overdraw[sy, sx] += 1
                        f12 = float(e12)
                        f20 = float(e20)
                        f01 = float(e01)
                        # round to the buffer's float32 before the test: comparing the
                        # float64 depth with a stored, rounded-up copy of an equal depth
                        # would let the later triangle win the tie
                        d = np.float32((f12 * w0 + f20 * w1 + f01 * w2)
                                       / (f12 * q0 + f20 * q1 + f01 * q2))
                        if cuts:
                            if (depth_test(zbuf, sy, sx, d, painter)
                                    and not _cut_sample(cutout, textures, t, f12, f20, f01,
                                                        q0, q1, q2)):
                                depth_write(zbuf, ids, sy, sx, d, t)
                        else:
                            # the test as a select, stored either way: whether a
                            # fragment is in front is a coin toss where back faces
                            # are drawn, a mispredicted branch per fragment
                            depth_select(zbuf, ids, sy, sx, d, t, painter)
                    elif inside:
                        break       # a triangle's samples in a row are one span
                    e12 += step12
                    e20 += step20
                    e01 += step01


@jit_inline
def perspective_weights(t, fx, fy, q, px, py):
    """Perspective-correct weights (mu_0, mu_1, mu_2) of screen triangle t at sample P::

        lambda_k = E_k / A   (screen-space barycentrics)
        mu_k     = (lambda_k / w_k) / sum_j (lambda_j / w_j)

    screen barycentrics are not preserved by the projection; mu are the barycentrics of
    the camera-space (hence world-space) point.  P is in fixed point.
    """
    X0 = np.int64(fx[t, 0])
    X1 = np.int64(fx[t, 1])
    X2 = np.int64(fx[t, 2])
    Y0 = np.int64(fy[t, 0])
    Y1 = np.int64(fy[t, 1])
    Y2 = np.int64(fy[t, 2])
    e12 = float(edge_function(X1, Y1, X2, Y2, px, py)) * q[t, 0]
    e20 = float(edge_function(X2, Y2, X0, Y0, px, py)) * q[t, 1]
    e01 = float(edge_function(X0, Y0, X1, Y1, px, py)) * q[t, 2]
    s = e12 + e20 + e01
    return e12 / s, e20 / s, e01 / s
