"""The tracer's non-triangle shapes beside the analytic spheres: implicit surfaces
(sphere_tracing.py) and point-cloud points (spheres through accel/points.py).

:class:`Shapes` bundles the scene's Implicits and Points arrays, the point BVH and the
tolerances; :func:`new_shape_scratch` allocates one thread's stacks.  whitted.py passes
the Shapes and the thread's ShapeScratch to :func:`shapes_closest_hit` and :func:`shape_surface`;
with no implicits and no points both do nothing, so such scenes trace exactly as before.

Point hit: the sphere of the point (centre, radius).  Geometric normal: the sphere's;
shading normal: the point's normal when the cloud has normals (such oriented points are
one-sided: a ray with n . d > 0 passes through them, see accel/points.py), else the
sphere's.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

from ...accel.points import build_point_bvh, point_closest_hit
from ...core.jit import hot, jit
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


def make_shapes(implicits: Implicits | None, points: Points | None,
                scale: float) -> Shapes | None:
    """Shapes for a scene of size ``scale`` (the tracer's scene_scale); None when the
    scene has neither implicit surfaces nor points (see the dispatch below)."""
    implicits = no_implicits() if implicits is None else implicits
    points = no_points() if points is None else points
    if implicits.start.shape[0] == 0 and points.radius.shape[0] == 0:
        return None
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


@jit
def _new_shape_scratch(shapes):
    d = shapes.im_depth
    s = shapes.pb_stack
    return ShapeScratch(np.empty(d), np.empty((shapes.im_xdepth, 3)), np.empty((d, 4)),
                        np.empty(s, np.int32), np.empty(s))


@hot
def _shapes_closest_hit(shapes, sc, ox, oy, oz, dx, dy, dz, t_min, t_max):
    """Nearest implicit or point hit in (t_min, t_max) -> (SHAPE_*, index, t);
    ``sc`` is this thread's ShapeScratch."""
    kind = SHAPE_NONE
    index = -1
    best = t_max
    x = shapes
    for k in range(x.im_start.shape[0]):
        # int64 ranges and a typed bool, not the table's int32 and the literal True: each
        # type of an argument compiles the march and the interpreters again (Python
        # callers pass int64 and bool, the march's own ``start += 1`` is int64)
        hit, t = sphere_trace(x.im_op, x.im_arg, x.im_param, np.int64(x.im_start[k]),
                              np.int64(x.im_end[k]), x.im_lipschitz[k], x.im_lo[k],
                              x.im_hi[k], ox, oy, oz, dx, dy, dz, t_min, best, shapes.tol,
                              shapes.max_steps, sc.vs, sc.xs, sc.ds, np.bool_(True))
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


@hot
def _shape_material(shapes, kind, index):
    if kind == SHAPE_IMPLICIT:
        return shapes.im_material[index]
    return shapes.pt_material[index]


@hot
def _shape_surface(shapes, sc, kind, index, px, py, pz):
    """Geometric and shading normals (unit, not flipped) and material at hit point p."""
    if kind == SHAPE_IMPLICIT:
        x = shapes
        gx, gy, gz = field_normal(x.im_op, x.im_arg, x.im_param, np.int64(x.im_start[index]),
                                  np.int64(x.im_end[index]), px, py, pz, x.h, sc.vs, sc.xs,
                                  sc.ds)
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


# ---------------------------------------------------------------- type dispatch
# The tracer's kernels call the names below.  They are resolved when a kernel is
# compiled: with ``shapes`` None (a scene without implicits or points, the common case)
# they are constants, and the sphere tracer, the implicit-program evaluator and the
# point BVH are not compiled at all (about a fifth of the tracer's first-run compile).

def new_shape_scratch(shapes):
    return None if shapes is None else _new_shape_scratch(shapes)


def shapes_closest_hit(shapes, sc, ox, oy, oz, dx, dy, dz, t_min, t_max):
    if shapes is None:
        return SHAPE_NONE, -1, t_max
    return _shapes_closest_hit(shapes, sc, ox, oy, oz, dx, dy, dz, t_min, t_max)


def shape_material(shapes, kind, index):
    return -1 if shapes is None else _shape_material(shapes, kind, index)


def shape_surface(shapes, sc, kind, index, px, py, pz):
    if shapes is None:
        return 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, -1
    return _shape_surface(shapes, sc, kind, index, px, py, pz)


def _none(t):
    return isinstance(t, types.NoneType)


@overload(new_shape_scratch)
def _ov_scratch(shapes):
    if _none(shapes):
        return lambda shapes: None
    return lambda shapes: _new_shape_scratch(shapes)


@overload(shapes_closest_hit, jit_options={"_nrt": False})
def _ov_hit(shapes, sc, ox, oy, oz, dx, dy, dz, t_min, t_max):
    if _none(shapes):
        def none(shapes, sc, ox, oy, oz, dx, dy, dz, t_min, t_max):
            return SHAPE_NONE, -1, t_max
        return none

    def hit(shapes, sc, ox, oy, oz, dx, dy, dz, t_min, t_max):
        return _shapes_closest_hit(shapes, sc, ox, oy, oz, dx, dy, dz, t_min, t_max)
    return hit


@overload(shape_material, jit_options={"_nrt": False})
def _ov_material(shapes, kind, index):
    if _none(shapes):
        return lambda shapes, kind, index: np.int32(-1)
    return lambda shapes, kind, index: _shape_material(shapes, kind, index)


@overload(shape_surface, jit_options={"_nrt": False})
def _ov_surface(shapes, sc, kind, index, px, py, pz):
    if _none(shapes):
        def none(shapes, sc, kind, index, px, py, pz):
            return 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, np.int32(-1)
        return none

    def surf(shapes, sc, kind, index, px, py, pz):
        return _shape_surface(shapes, sc, kind, index, px, py, pz)
    return surf


__all__ = ["Shapes", "make_shapes", "new_shape_scratch", "shapes_closest_hit",
           "shape_surface", "shape_material", "SHAPE_NONE", "SHAPE_IMPLICIT", "SHAPE_POINT"]
