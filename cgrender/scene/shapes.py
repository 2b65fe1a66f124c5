"""Scene IR -> the tracer's non-triangle tables: implicit programs and point clouds
(scene.arrays.Implicits / Points).  Called by build.build_arrays.

Implicit objects: the object's model matrix M becomes the outermost transform node of
the tree (geometry.implicit.Transformed, with its Lipschitz correction for non-uniform
scales), so programs run in world space; the tracer clips marching to the world box of
the object's ``bounds`` (or the tree's conservative bounds) under M.

Point objects: positions by M, normals by inverse(M)^T (renormalised); ``radius`` is in
world units and is not scaled by M.  Per-point colours become materials of their own:
a copy of the object's material whose kd is the colour (linear RGB), one per distinct
colour, so both backends shade them with no special case.
"""
from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..core.transform import transform_normals, transform_points
from ..errors import MeshError
from ..geometry.pointcloud import read_points, sample_mesh_file
from . import arrays as A
from . import schema as S

if TYPE_CHECKING:
    from ..geometry.implicit import Program


def world_program(tree, transform: np.ndarray, box=None) -> Program:
    """The world-space program of an implicit object (box: its object-space bounds)."""
    from ..geometry import implicit as imp  # here: a scene without implicits never needs it

    m = np.asarray(transform, np.float64)
    world = tree if np.array_equal(m, np.eye(4)) else imp.Transformed(tree, m)
    prog = imp.compile_tree(world)
    if box is not None:
        wb = imp.bounds(imp.Transformed(imp.Box(tuple(np.subtract(box[1], box[0]))),
                                        _box_matrix(m, box)))
        lo = np.asarray(wb[0], np.float64)
        hi = np.asarray(wb[1], np.float64)
        if np.all(np.isfinite(prog.lo)):   # both are conservative: use their overlap
            lo, hi = np.maximum(lo, prog.lo), np.minimum(hi, prog.hi)
            hi = np.maximum(hi, lo)
        prog = prog._replace(lo=lo, hi=hi)
    # a hair of padding: marching starts just outside the surface's box
    pad = (1e-6 * max(float(np.max(prog.hi - prog.lo)), 1e-12)
           if np.all(np.isfinite(prog.lo)) else 0.0)
    return prog._replace(lo=prog.lo - pad, hi=prog.hi + pad)


def _box_matrix(m, box):
    """M @ translate(centre of box): maps the origin-centred box onto ``box`` in world."""
    t = np.eye(4)
    t[:3, 3] = 0.5 * (np.asarray(box[0], np.float64) + np.asarray(box[1], np.float64))
    return m @ t


def implicits_table(rows) -> A.Implicits:
    """rows: [(Program, material row, object index)] -> scene.arrays.Implicits."""
    if not rows:
        return A.no_implicits()
    from ..geometry import implicit as imp

    progs = [r[0] for r in rows]
    op, arg, param, start, end = imp.concat_programs(progs)
    return A.Implicits(op=op, arg=arg, param=param, start=start, end=end,
                       lipschitz=np.array([p.lipschitz for p in progs], np.float64),
                       lo=np.array([p.lo for p in progs], np.float64).reshape(-1, 3),
                       hi=np.array([p.hi for p in progs], np.float64).reshape(-1, 3),
                       material_id=np.array([r[1] for r in rows], np.int32),
                       object_id=np.array([r[2] for r in rows], np.int32),
                       depth=max(p.depth for p in progs), xdepth=max(p.xdepth for p in progs))


def object_points(obj: S.PointsObject, oi: int, mat_index: dict, mat_list: list):
    """World-space (centre, radius, normal, material row, object index) of one point
    object; appends per-colour materials to mat_list (see the module docstring)."""
    if obj.path is not None:
        cloud = read_points(obj.path, location=obj.location)
    else:
        cloud = sample_mesh_file(obj.mesh, obj.count, obj.seed, location=obj.location)
    m = np.asarray(obj.transform, np.float64)
    c = transform_points(m, cloud.positions)
    if cloud.normals is not None:
        n = transform_normals(m, cloud.normals)
        n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    else:
        n = np.zeros_like(c)
    base = mat_index[id(obj.material)]
    if cloud.colors is None:
        mats = np.full(c.shape[0], base, np.int32)
    else:
        uniq, inverse = np.unique(np.round(cloud.colors, 6), axis=0, return_inverse=True)
        first = len(mat_list)
        for col in uniq:
            mat_list.append(replace(obj.material, kd=tuple(float(x) for x in col)))
        mats = (first + inverse.reshape(-1)).astype(np.int32)
    if c.shape[0] == 0:
        raise MeshError(f"object {obj.name or oi} has no points", location=obj.location)
    return c, np.full(c.shape[0], float(obj.radius)), n, mats, np.full(c.shape[0], oi, np.int32)


def points_table(parts) -> A.Points:
    """Concatenate object_points results -> scene.arrays.Points."""
    if not parts:
        return A.no_points()
    cat = lambda i: np.concatenate([p[i] for p in parts])
    return A.Points(center=np.ascontiguousarray(cat(0), np.float64),
                    radius=np.ascontiguousarray(cat(1), np.float64),
                    normal=np.ascontiguousarray(cat(2), np.float64),
                    material_id=np.ascontiguousarray(cat(3), np.int32),
                    object_id=np.ascontiguousarray(cat(4), np.int32))
