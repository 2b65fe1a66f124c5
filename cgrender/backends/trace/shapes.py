"""The tracer's non-triangle shapes beside the analytic spheres: implicit surfaces
(sphere_tracing.py) and point-cloud points (spheres through accel/points.py).

:class:`Shapes` bundles the scene's Implicits and Points arrays, the point BVH and the
tolerances; :func:`new_shape_scratch` allocates one thread's stacks.  whitted.py passes
``xg = (shapes, scratch)`` down to :func:`shapes_closest_hit` and :func:`shape_surface`;
with no implicits and no points both do nothing, so such scenes trace exactly as before.

Point hit: the sphere of the point (centre, radius).  Geometric normal: the sphere's;
shading normal: the point's normal when the cloud has normals (such oriented points are
one-sided: a ray with n . d > 0 passes through them, see accel/points.py), else the
sphere's.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ...accel.points import build_point_bvh, point_closest_hit
from ...core.vec import normalize3
from ...scene.arrays import Implicits, Points, no_implicits, no_points
from .sphere_tracing import (
    IMPLICIT_HIT_REL,
    IMPLICIT_MAX_STEPS,
    IMPLICIT_NORMAL_REL,
    field_normal,
    sphere_trace,
)

SHAPE_NONE = 0
SHAPE_IMPLICIT = 1
SHAPE_POINT = 2


class Shapes(NamedTuple):
    """Flat (no nested tuples: Numba's parallel loops cannot take those as arguments):
    im_* the fields of scene.arrays.Implicits, pt_* of Points, pb_* of the PointBVH."""

    im_op: np.ndarray
    im_arg: np.ndarray
    im_param: np.ndarray
    im_start: np.ndarray
    im_end: np.ndarray
    im_lipschitz: np.ndarray
    im_lo: np.ndarray
    im_hi: np.ndarray
    im_material: np.ndarray
    im_depth: int
    im_xdepth: int
    pt_center: np.ndarray
    pt_radius: np.ndarray
    pt_normal: np.ndarray
    pt_material: np.ndarray
    pb_nodes: np.ndarray
    pb_nodes_i: np.ndarray
    pb_prims: np.ndarray
    pb_stack: int
    tol: float          # sphere-tracing hit tolerance (world units)
    h: float            # central-difference step of implicit normals
    max_steps: int


class ShapeScratch(NamedTuple):
    vs: np.ndarray      # (depth,) float64
    xs: np.ndarray      # (xdepth, 3) float64
    ds: np.ndarray      # (depth, 4) float64
    stack_n: np.ndarray  # (S,) int32 point-BVH stack
    stack_t: np.ndarray  # (S,) float64


def make_shapes(implicits: Implicits | None, points: Points | None, scale: float) -> Shapes:
    """Shapes for a scene of size ``scale`` (the tracer's scene_scale)."""
    implicits = no_implicits() if implicits is None else implicits
    points = no_points() if points is None else points
    im, pt = implicits, points
    b = build_point_bvh(pt.center, pt.radius)
    return Shapes(im.op, im.arg, im.param, im.start, im.end, im.lipschitz, im.lo, im.hi,
                  im.material_id, int(im.depth), int(im.xdepth),
                  np.ascontiguousarray(pt.center, np.float64),
                  np.ascontiguousarray(pt.radius, np.float64),
                  np.ascontiguousarray(pt.normal, np.float64), pt.material_id,
                  b.nodes, b.nodes_i, b.prims, int(b.stack_size),
                  float(IMPLICIT_HIT_REL * scale), float(IMPLICIT_NORMAL_REL * scale),
                  int(IMPLICIT_MAX_STEPS))


@njit(cache=True)
def new_shape_scratch(shapes):
    d = shapes.im_depth
    s = shapes.pb_stack
    return ShapeScratch(np.empty(d), np.empty((shapes.im_xdepth, 3)), np.empty((d, 4)),
                        np.empty(s, np.int32), np.empty(s))


@njit(cache=True, _nrt=False, inline="always")
def shapes_closest_hit(xg, ox, oy, oz, dx, dy, dz, t_min, t_max):
    """Nearest implicit or point hit in (t_min, t_max) -> (SHAPE_*, index, t)."""
    shapes, sc = xg
    kind = SHAPE_NONE
    index = -1
    best = t_max
    x = shapes
    for k in range(x.im_start.shape[0]):
        hit, t = sphere_trace(x.im_op, x.im_arg, x.im_param, x.im_start[k], x.im_end[k],
                              x.im_lipschitz[k], x.im_lo[k], x.im_hi[k], ox, oy, oz, dx, dy, dz,
                              t_min, best, shapes.tol, shapes.max_steps, sc.vs, sc.xs, sc.ds)
        if hit and t < best:
            kind = SHAPE_IMPLICIT
            index = k
            best = t
    if x.pt_radius.shape[0] > 0:
        s, t = point_closest_hit(x.pb_nodes, x.pb_nodes_i, x.pb_prims, x.pt_center,
                                 x.pt_radius, x.pt_normal,
                                 ox, oy, oz, dx, dy, dz, t_min, best, sc.stack_n, sc.stack_t)
        if s >= 0 and t < best:
            kind = SHAPE_POINT
            index = s
            best = t
    return kind, index, best


@njit(cache=True, _nrt=False, inline="always")
def shape_material(xg, kind, index):
    shapes = xg[0]
    if kind == SHAPE_IMPLICIT:
        return shapes.im_material[index]
    return shapes.pt_material[index]


@njit(cache=True, _nrt=False, inline="always")
def shape_surface(xg, kind, index, px, py, pz):
    """Geometric and shading normals (unit, not flipped) and material at hit point p."""
    shapes, sc = xg
    if kind == SHAPE_IMPLICIT:
        x = shapes
        gx, gy, gz = field_normal(x.im_op, x.im_arg, x.im_param, x.im_start[index],
                                  x.im_end[index], px, py, pz, x.h, sc.vs, sc.xs, sc.ds)
        if gx == 0.0 and gy == 0.0 and gz == 0.0:
            gz = 1.0
        return gx, gy, gz, gx, gy, gz, x.im_material[index]
    c = shapes.pt_center
    gx, gy, gz = normalize3(px - c[index, 0], py - c[index, 1], pz - c[index, 2])
    nx = shapes.pt_normal[index, 0]
    ny = shapes.pt_normal[index, 1]
    nz = shapes.pt_normal[index, 2]
    if nx == 0.0 and ny == 0.0 and nz == 0.0:
        return gx, gy, gz, gx, gy, gz, shapes.pt_material[index]
    # an oriented point is only hit from its front (n . d <= 0, accel/points.py), so n
    # already faces the ray; near the rim of the sphere g may not, and n must not follow g
    return gx, gy, gz, nx, ny, nz, shapes.pt_material[index]


__all__ = ["Shapes", "make_shapes", "new_shape_scratch", "shapes_closest_hit",
           "shape_surface", "shape_material", "SHAPE_NONE", "SHAPE_IMPLICIT", "SHAPE_POINT"]
