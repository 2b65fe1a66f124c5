"""``curve:`` objects (Bezier curves and chains drawn as tubes) and ``patches:`` objects
(Bezier surfaces, from a patch file or inline control grids)."""
from __future__ import annotations

import numpy as np

from .. import schema
from ..params import (
    NONNEG,
    POS,
    REQUIRED,
    Context,
    Param,
    Range,
    Table,
    Value,
    a_bool,
    fail,
    fields_of,
    got,
    int_in,
    join,
    real_in,
    vec_of,
)
from .primitives import OBJECT_COMMON

__all__ = ["CURVE", "PATCHES", "curve_object", "patches_object"]

_MAX_CONTROL_POINTS = 64      # per segment / per grid side (degree 63)
_MAX_SEGMENTS = 4096


def _given(v, k, at):        # read by curve_object / patches_object themselves
    raise AssertionError("read by the object parser")  # pragma: no cover


CURVE = Table("curve", [
    Param("curve", "points or list of segments", _given, REQUIRED, "see above"),
    Param("radius", "number", real_in(POS), 0.05, "> 0, tube radius (object units)"),
    Param("segments", "int", int_in(3, 1024), 16, "3 … 1024 vertices around the tube"),
    Param("samples", "int", int_in(1, 4096), 32,
          "1 … 4096 intervals along each Bezier segment (uniform in t)"),
    Param("caps", "bool", a_bool, True, "close the tube ends with discs"),
    Param("show_control_polygon", "bool", a_bool, False,
          "also draw each segment's control polygon: tubes of `control_radius` and spheres "
          "of 2 × `control_radius` at the control points"),
    Param("control_radius", "number", real_in(POS), None, "> 0", shown="`radius / 3`"),
    Param("control_color", "vec3", vec_of(3, NONNEG), schema.CURVE_CONTROL_COLOR,
          "≥ 0, linear RGB of the control polygon (ka = kd = colour, ks = 0.25, shininess "
          "48)"),
    Param("show_joints", "bool", a_bool, False,
          "a sphere of `joint_radius` at every joint, coloured by its continuity class "
          "(legend below)"),
    Param("joint_radius", "number", real_in(POS), None, "> 0", shown="`2.5 × radius`"),
    Param("continuity_tolerance", "number", real_in(Range(0.0, 1.0, True)), 1e-6,
          "in (0, 1]: the tolerance of the continuity classes below"),
])

PATCHES = Table("patches", [
    Param("patches", "path or list of grids", _given, REQUIRED, "see above"),
    Param("resolution", "int", int_in(1, 256), 16,
          "1 … 256 cells along u and along v of every patch (2 × resolution² triangles per "
          "patch, fewer where an edge collapses)"),
])


def _control_points(v: Value, key: str, dims: tuple[int, ...], what: str,
                    at: Context) -> np.ndarray:
    """A list of 2..64 points of len(dims[0]) numbers each; dims = (d,) once known."""
    if v.kind != "seq" or not 2 <= len(v.value) <= _MAX_CONTROL_POINTS:
        fail(v, key, f"expected {what}: a list of 2 to {_MAX_CONTROL_POINTS} control points, "
                     f"got {got(v)}")
    pts = []
    for i, p in enumerate(v.value):
        pk = join(key, i)
        if p.kind != "seq" or len(p.value) not in dims:
            want = " or ".join(str(d) for d in dims)
            fail(p, pk, f"expected a control point of {want} numbers, got {got(p)}")
        pts.append(at.vec(p, pk, len(p.value)))
        dims = (len(p.value),)
    return np.array(pts, dtype=np.float64)


def curve_object(v: Value, key: str, raw: dict, at: Context) -> tuple[dict, dict]:
    """``curve:`` objects: one Bezier segment (a list of points) or a chain (a list of them)."""
    f = fields_of(v, key, (*CURVE, *OBJECT_COMMON), "a curve object")
    cv, ck = f["curve"], join(key, "curve")
    if cv.kind != "seq" or not cv.value:
        fail(cv, ck, f"expected a list of control points or a list of segments, got {got(cv)}")
    chain = all(e.kind == "seq" and e.value and e.value[0].kind == "seq" for e in cv.value)
    dims: tuple[int, ...] = (2, 3)
    segs = []
    for i, sv in enumerate(cv.value if chain else [cv]):
        pts = _control_points(sv, join(ck, i) if chain else ck, dims,
                              "a segment" if chain else "a curve", at)
        dims = (pts.shape[1],)
        if pts.shape[1] == 2:
            pts = np.concatenate([pts, np.zeros((pts.shape[0], 1))], axis=1)
        pts.flags.writeable = False
        segs.append(pts)
    if len(segs) > _MAX_SEGMENTS:
        fail(cv, ck, f"at most {_MAX_SEGMENTS} segments, got {len(segs)}")
    p = CURVE.values({k: x for k, x in f.items() if k != "curve"}, key, at)
    radius = p["radius"]
    if p["control_radius"] is None:
        p["control_radius"] = radius / 3.0
    if p["joint_radius"] is None:
        p["joint_radius"] = 2.5 * radius

    def mat(name, c):
        return schema.Material(name=name, ka=tuple(c), kd=tuple(c), ks=(0.25, 0.25, 0.25),
                               shininess=48.0)

    parts = (mat(f"{key}.control_polygon", p["control_color"]),
             *(mat(f"{key}.joint:{c}", schema.CURVE_JOINT_COLORS[c])
               for c in ("C1", "G1", "C0", "none")))
    return f, {"kind": schema.CurveObject, "segments": tuple(segs), "radius": radius,
               "sides": p["segments"], "samples": p["samples"], "caps": p["caps"],
               "control_radius": p["control_radius"] if p["show_control_polygon"] else None,
               "joint_radius": p["joint_radius"] if p["show_joints"] else None,
               "tolerance": p["continuity_tolerance"], "part_materials": parts}


def patches_object(v: Value, key: str, raw: dict, at: Context) -> tuple[dict, dict]:
    """``patches:`` objects: a patch file path, or a list of inline control grids."""
    f = fields_of(v, key, (*PATCHES, *OBJECT_COMMON), "a patches object")
    pv, pk = f["patches"], join(key, "patches")
    path, grids = None, []
    if pv.kind == "scalar":
        path = at.existing_file(pv, pk, "patch file")
    elif pv.kind == "seq" and pv.value:
        for i, gv in enumerate(pv.value):
            gk = join(pk, i)
            if gv.kind != "seq" or not 2 <= len(gv.value) <= _MAX_CONTROL_POINTS:
                fail(gv, gk, f"expected a control grid: a list of 2 to {_MAX_CONTROL_POINTS} "
                             f"rows of control points, got {got(gv)}")
            rows = [_control_points(r, join(gk, j), (3,), "a row of a control grid", at)
                    for j, r in enumerate(gv.value)]
            for j, r in enumerate(rows):
                if r.shape[0] != rows[0].shape[0]:
                    fail(gv.value[j], join(gk, j),
                         f"every row of a control grid needs the same number of points: "
                         f"row 0 has {rows[0].shape[0]}, this row {r.shape[0]}")
            grid = np.stack(rows)
            grid.flags.writeable = False
            grids.append(grid)
    else:
        fail(pv, pk, f"expected a patch file path or a list of control grids, got {got(pv)}")
    res = PATCHES.values({k: x for k, x in f.items() if k != "patches"}, key, at)["resolution"]
    return f, {"kind": schema.PatchObject, "path": path, "grids": tuple(grids),
               "resolution": res}
