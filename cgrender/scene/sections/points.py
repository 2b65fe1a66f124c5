"""``points:`` objects: a point cloud from a PLY / XYZ file or sampled from a mesh."""
from __future__ import annotations

from .. import schema
from ..params import (
    INHERIT,
    POS,
    REQUIRED,
    Context,
    Param,
    Table,
    Value,
    fail,
    fields_of,
    integer,
    join,
    real_in,
    require,
)
from .primitives import OBJECT_COMMON

__all__ = ["POINTS", "points_object"]

_SAMPLE_COUNT = 10000      # points sampled from a mesh when `count` is not given


def _given(v, k, at):        # read by points_object itself
    raise AssertionError("read by points_object")  # pragma: no cover


POINTS = Table("points", [
    Param("points", "path, or mapping `{mesh: path, count: 10000, seed: 0}`", _given, REQUIRED,
          "a point file, or `count` (1 … 10⁷) points sampled from the surface of a mesh file"),
    Param("radius", "number > 0", real_in(POS), INHERIT,
          "point radius in **world units** (not scaled by `transform`)"),
], defaults=schema.PointsObject)


def points_object(v: Value, key: str, raw: dict, at: Context) -> tuple[dict, dict]:
    """``points: file.ply|file.xyz`` or ``points: {mesh: file, count, seed}`` objects."""
    from ...geometry.pointcloud import POINT_EXTENSIONS
    f = fields_of(v, key, (*POINTS, *OBJECT_COMMON), "a point-cloud object")
    pv = f["points"]
    pkey = join(key, "points")
    kw: dict = {"kind": schema.PointsObject}
    if pv.kind == "map":
        pf = fields_of(pv, pkey, ("mesh", "count", "seed"), "a mesh surface sampling")
        require(pf, ("mesh",), pv, pkey, "a mesh surface sampling")
        kw["mesh"] = at.existing_file(pf["mesh"], join(pkey, "mesh"), "mesh file")
        kw["count"] = (integer(pf["count"], join(pkey, "count"), 1, 10_000_000)
                       if "count" in pf else _SAMPLE_COUNT)
        if "seed" in pf:
            kw["seed"] = integer(pf["seed"], join(pkey, "seed"), 0, 2 ** 63 - 1)
    else:
        path = at.existing_file(pv, pkey, "point file")
        if path.suffix.lower() not in POINT_EXTENSIONS:
            fail(pv, pkey, f"unsupported point file format {path.suffix or '(none)'!r}; "
                           f"supported: {', '.join(POINT_EXTENSIONS)}")
        kw["path"] = path
    if "radius" in f:
        kw["radius"] = POINTS.check("radius", f["radius"], join(key, "radius"), at)
    return f, kw
