"""Homogeneous clipping of triangles (Sutherland-Hodgman in clip space).

A clip-space vertex (x, y, z, w) is inside plane k when its signed distance
``d_k = a x + b y + c z + e w`` is >= 0.  The planes clipped against are

    near   z + w >= 0          far    w - z >= 0
    guard  G w - x >= 0,  G w + x >= 0,  G w - y >= 0,  G w + y >= 0

where G >= 1 is the guard band: triangles that only leave the view sideways are not
clipped but rasterized with their bounding box clamped to the screen; the guard planes
only bound the screen coordinates so the fixed-point edge functions cannot overflow.

Clipping is linear in clip space, and clip space is an affine image of camera space, so
a new vertex created at parameter t on an edge carries barycentric weights
``(1 - t) b_a + t b_b`` with respect to the *original* triangle.  Every output vertex is
returned with those weights: attributes are later interpolated from the original
vertices, so clipping never has to know which attributes exist.

A triangle crossing only the near plane becomes one triangle (two vertices behind) or a
quad, i.e. two triangles (one vertex behind); it is never dropped whole nor wrapped
behind the camera.
"""
from __future__ import annotations

from ...core.jit import jit, jit_inline

NUM_PLANES = 6
MAX_CLIP_VERTS = 3 + NUM_PLANES  # each plane adds at most one vertex to a convex polygon


@jit_inline
def plane_distance(k, x, y, z, w, guard):
    if k == 0:
        return z + w
    if k == 1:
        return w - z
    if k == 2:
        return guard * w - x
    if k == 3:
        return guard * w + x
    if k == 4:
        return guard * w - y
    return guard * w + y


@jit
def outcodes(x, y, z, w, guard):
    """(view, clip) bit masks of the planes a vertex is outside of.

    view: bits 0-5 for near, far, x <= w, x >= -w, y <= w, y >= -w (the real frustum,
    used to reject triangles wholly outside it); clip: the same bits for the guard-band
    planes actually clipped against (near and far are shared).
    """
    view = 0
    clip = 0
    if z + w < 0.0:
        view |= 1
        clip |= 1
    if w - z < 0.0:
        view |= 2
        clip |= 2
    if w - x < 0.0:
        view |= 4
    if w + x < 0.0:
        view |= 8
    if w - y < 0.0:
        view |= 16
    if w + y < 0.0:
        view |= 32
    for k in range(2, NUM_PLANES):
        if plane_distance(k, x, y, z, w, guard) < 0.0:
            clip |= 1 << k
    return view, clip


@jit
def clip_polygon(verts, bary, n, mask, guard, tmp_verts, tmp_bary):
    """Clip the convex polygon ``verts[:n]`` against the planes whose bit is set in mask.

    verts : (MAX_CLIP_VERTS, 4) float64 clip-space vertices, updated in place
    bary  : (MAX_CLIP_VERTS, 3) float64 weights w.r.t. the original triangle, in place
    tmp_* : scratch arrays of the same shapes
    Returns the number of vertices left (0 when the polygon is clipped away).
    """
    for k in range(NUM_PLANES):
        if not (mask >> k) & 1:
            continue
        m = 0
        for i in range(n):
            j = (i + 1) % n
            di = plane_distance(k, verts[i, 0], verts[i, 1], verts[i, 2], verts[i, 3], guard)
            dj = plane_distance(k, verts[j, 0], verts[j, 1], verts[j, 2], verts[j, 3], guard)
            if di >= 0.0:
                for c in range(4):
                    tmp_verts[m, c] = verts[i, c]
                for c in range(3):
                    tmp_bary[m, c] = bary[i, c]
                m += 1
            if (di >= 0.0) != (dj >= 0.0):
                t = di / (di - dj)
                for c in range(4):
                    tmp_verts[m, c] = verts[i, c] + t * (verts[j, c] - verts[i, c])
                for c in range(3):
                    tmp_bary[m, c] = bary[i, c] + t * (bary[j, c] - bary[i, c])
                m += 1
        n = m
        for i in range(n):
            for c in range(4):
                verts[i, c] = tmp_verts[i, c]
            for c in range(3):
                bary[i, c] = tmp_bary[i, c]
        if n < 3:
            return 0
    return n
