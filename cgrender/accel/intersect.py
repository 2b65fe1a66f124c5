"""Ray-primitive intersection kernels: Möller–Trumbore triangles, slab boxes, spheres, planes.

All functions are ``@njit`` scalar kernels (no arrays), so the traversal loops of
:mod:`.bvh` and :mod:`.kdtree` inline them.  A ray is ``o + t d`` with ``d`` not
necessarily unit; every test accepts only ``t_min < t < t_max`` (open at both ends, so
``t_max`` can be the current closest hit or the distance to a light).

Arithmetic is float64 throughout.  Vertex positions are float32 in the scene arrays; they
are converted exactly, so every acceleration structure that feeds the same three vertices
to :func:`ray_triangle` gets bit-identical ``t, b1, b2`` — that is what makes the BVH, the
KD-tree and brute force return the very same triangle (see the tie rule in
:mod:`cgrender.accel`).

No ``fastmath``: the slab test relies on NaN and inf semantics (see :func:`slab_inv`).
"""
from __future__ import annotations

import math

import numpy as np

from ..core.constants import TRI_BARY_EPS
from ..core.jit import fused, jit

# --------------------------------------------------------------------------- triangle

@fused
def ray_triangle(ox, oy, oz, dx, dy, dz,
                 p0x, p0y, p0z, p1x, p1y, p1z, p2x, p2y, p2z, t_min, t_max):
    """Möller–Trumbore ray-triangle test -> (hit: bool, t, b1, b2), all float64.

    The hit point is ``(1 - b1 - b2) P0 + b1 P1 + b2 P2 = O + t D`` with::

        E1 = P1 - P0,  E2 = P2 - P0,  S = O - P0,  S1 = D x E2,  S2 = S x E1

        [t, b1, b2] = 1 / (S1 . E1) * [S2 . E2,  S1 . S,  S2 . D]

    (Möller & Trumbore 1997; the notation of pbrt-v2 / Shirley).  A hit needs
    ``t_min < t < t_max`` and ``b1, b2 >= 0, b1 + b2 <= 1``, the barycentric bounds
    widened by ``TRI_BARY_EPS`` (1e-9) so that a ray through a shared edge or vertex
    hits at least one of the triangles there despite rounding (no cracks in closed
    meshes; both triangles may report the hit, the caller's tie rule picks one).  Both
    faces count (no culling).  ``S1 . E1 = 0`` (ray parallel to the plane, degenerate
    triangle or zero direction) is a miss.  On a miss ``t, b1, b2`` are 0.
    """
    # np.float64, not float(): Numba's float() keeps float32 as float32
    ax = np.float64(p0x)
    ay = np.float64(p0y)
    az = np.float64(p0z)
    return ray_triangle_edges(ox, oy, oz, dx, dy, dz, ax, ay, az,
                              np.float64(p1x) - ax, np.float64(p1y) - ay, np.float64(p1z) - az,
                              np.float64(p2x) - ax, np.float64(p2y) - ay, np.float64(p2z) - az,
                              t_min, t_max)


@fused
def ray_triangle_edges(ox, oy, oz, dx, dy, dz, ax, ay, az, e1x, e1y, e1z, e2x, e2y, e2z,
                       t_min, t_max):
    """:func:`ray_triangle` given P0 and the edges E1 = P1 - P0, E2 = P2 - P0 (float64).

    :func:`ray_triangle` computes the edges in float64 from the float32 vertices and calls
    this; the BVH's 4-lane leaf test (:mod:`.simd_triangle`) runs the same operations in
    the same order in each lane, so it gets bit-identical ``t, b1, b2``.
    """
    # S1 = D x E2
    s1x = dy * e2z - dz * e2y
    s1y = dz * e2x - dx * e2z
    s1z = dx * e2y - dy * e2x
    det = s1x * e1x + s1y * e1y + s1z * e1z
    if det == 0.0 or det != det:
        return False, 0.0, 0.0, 0.0
    inv = 1.0 / det
    sx = ox - ax
    sy = oy - ay
    sz = oz - az
    b1 = (s1x * sx + s1y * sy + s1z * sz) * inv
    if b1 < -TRI_BARY_EPS or b1 > 1.0 + TRI_BARY_EPS:
        return False, 0.0, 0.0, 0.0
    # S2 = S x E1
    s2x = sy * e1z - sz * e1y
    s2y = sz * e1x - sx * e1z
    s2z = sx * e1y - sy * e1x
    b2 = (s2x * dx + s2y * dy + s2z * dz) * inv
    if b2 < -TRI_BARY_EPS or b1 + b2 > 1.0 + TRI_BARY_EPS:
        return False, 0.0, 0.0, 0.0
    t = (s2x * e2x + s2y * e2y + s2z * e2z) * inv
    if t > t_min and t < t_max:
        return True, t, b1, b2
    return False, 0.0, 0.0, 0.0


# --------------------------------------------------------------------------- boxes

@fused
def inv_dir(d):
    """1 / d for the slab test, with both signed zeros mapped to +inf.

    Canonicalising -0.0 to +inf (instead of -inf) makes the near plane of an axis with
    d = 0 always the ``lo`` plane, which :func:`slab_inv` relies on.
    """
    if d == 0.0:
        return math.inf
    return 1.0 / d


@fused
def slab_inv(ox, oy, oz, ix, iy, iz, lox, loy, loz, hix, hiy, hiz, t_min, t_max):
    """Slab test with a precomputed inverse direction -> (hit: bool, t_enter, t_exit).

    ``ix, iy, iz`` come from :func:`inv_dir`.  Per axis the ray is inside the slab for
    ``t`` between ``(near - o) * inv`` and ``(far - o) * inv``, where near is ``lo`` when
    ``inv >= 0`` and ``hi`` otherwise; then::

        t_enter = max(t_min, t_near_x, t_near_y, t_near_z)
        t_exit  = min(t_max, t_far_x,  t_far_y,  t_far_z)
        hit  <=>  t_enter <= t_exit

    ``<=`` (not ``<``) so that a flat box (lo = hi on an axis: a leaf holding one
    axis-aligned triangle) is hit: there ``t_near = t_far`` bit for bit.  ``t_exit >= 0``
    follows from ``t_min >= 0``.  ``t_enter = +inf`` (an axis never entered) is a miss
    even when ``t_max = inf``.

    Zero direction components, handled explicitly: ``inv = +inf``, so an origin outside
    the slab gives ``t_near = +inf`` (o < lo) or ``t_far = -inf`` (o > hi), a miss, and an
    origin strictly inside gives (-inf, +inf), no constraint.  An origin exactly on a slab
    plane gives ``0 * inf = NaN``: the ray runs inside the (closed) slab's boundary, so
    that plane must impose no constraint.  The updates ``if tn > t_enter: t_enter = tn``
    are false for NaN, which ignores exactly those planes (no fastmath: 'nnan' would
    break this).
    """
    te = t_min
    tx = t_max
    # x
    if ix >= 0.0:
        tn = (lox - ox) * ix
        tf = (hix - ox) * ix
    else:
        tn = (hix - ox) * ix
        tf = (lox - ox) * ix
    if tn > te:
        te = tn
    if tf < tx:
        tx = tf
    # y
    if iy >= 0.0:
        tn = (loy - oy) * iy
        tf = (hiy - oy) * iy
    else:
        tn = (hiy - oy) * iy
        tf = (loy - oy) * iy
    if tn > te:
        te = tn
    if tf < tx:
        tx = tf
    # z
    if iz >= 0.0:
        tn = (loz - oz) * iz
        tf = (hiz - oz) * iz
    else:
        tn = (hiz - oz) * iz
        tf = (loz - oz) * iz
    if tn > te:
        te = tn
    if tf < tx:
        tx = tf
    # te = +inf only when some axis is never entered (d = 0, origin outside its slab):
    # a miss even if t_max = inf
    return te <= tx and te < math.inf, te, tx


@jit
def ray_aabb(ox, oy, oz, dx, dy, dz, lox, loy, loz, hix, hiy, hiz, t_min, t_max):
    """Reference slab test by division, every special case spelled out -> (hit, t_enter, t_exit).

    Per axis with ``d != 0``: ``t0, t1 = (lo - o) / d, (hi - o) / d`` sorted; with
    ``d = 0`` the axis is a miss if ``o < lo`` or ``o > hi`` and no constraint otherwise
    (including ``o`` on either plane).  Hit iff ``t_enter <= t_exit`` (see
    :func:`slab_inv`, which the traversals use and the tests compare against this).
    """
    te = t_min
    tx = t_max
    for axis in range(3):
        if axis == 0:
            o, d, lo, hi = ox, dx, lox, hix
        elif axis == 1:
            o, d, lo, hi = oy, dy, loy, hiy
        else:
            o, d, lo, hi = oz, dz, loz, hiz
        if d == 0.0:
            if o < lo or o > hi:
                return False, te, tx
            continue
        t0 = (lo - o) / d
        t1 = (hi - o) / d
        if t0 > t1:
            t0, t1 = t1, t0
        if t0 > te:
            te = t0
        if t1 < tx:
            tx = t1
    return te <= tx, te, tx


# --------------------------------------------------------------------------- analytic

@jit
def ray_sphere(ox, oy, oz, dx, dy, dz, cx, cy, cz, radius, t_min, t_max):
    """Ray-sphere -> (hit: bool, t), the nearest root in (t_min, t_max).

    Roots of ``a t^2 - 2 b t + c = 0`` with ``f = o - center``, ``a = d.d``,
    ``b = -f.d``, ``c = f.f - r^2``, in the stable form (Ray Tracing Gems ch. 7,
    Haines et al. 2019)::

        l    = f + (b / a) d                 # centre -> closest point of the line
        disc = a (r^2 - l.l)                 # = b^2 - a c, without the cancellation
        q    = b + sign(b) sqrt(disc)
        t0, t1 = c / q, q / a                # no subtraction of close numbers

    A ray starting inside the sphere gets the exit root.  ``disc < 0`` or ``a = 0`` is a
    miss; a tangent ray (``disc = 0``) hits once.
    """
    fx = ox - cx
    fy = oy - cy
    fz = oz - cz
    a = dx * dx + dy * dy + dz * dz
    if a == 0.0:
        return False, 0.0
    b = -(fx * dx + fy * dy + fz * dz)
    k = b / a
    lx = fx + k * dx
    ly = fy + k * dy
    lz = fz + k * dz
    r2 = radius * radius
    disc = a * (r2 - (lx * lx + ly * ly + lz * lz))
    if disc < 0.0:
        return False, 0.0
    c = fx * fx + fy * fy + fz * fz - r2
    q = b + math.copysign(math.sqrt(disc), b)
    if q == 0.0:
        # b = 0 and disc = 0: origin on the sphere, ray tangent there
        t0 = 0.0
        t1 = 0.0
    else:
        t0 = c / q
        t1 = q / a
    if t0 > t1:
        t0, t1 = t1, t0
    if t0 > t_min and t0 < t_max:
        return True, t0
    if t1 > t_min and t1 < t_max:
        return True, t1
    return False, 0.0


@jit
def ray_plane(ox, oy, oz, dx, dy, dz, px, py, pz, nx, ny, nz, t_min, t_max):
    """Ray-plane through point p with normal n (any length) -> (hit: bool, t)::

        t = n.(p - o) / n.d,   a miss when n.d = 0 (parallel, including in the plane)

    Both sides count.
    """
    den = nx * dx + ny * dy + nz * dz
    if den == 0.0:
        return False, 0.0
    t = (nx * (px - ox) + ny * (py - oy) + nz * (pz - oz)) / den
    if t > t_min and t < t_max:
        return True, t
    return False, 0.0
