"""``subdivide:`` of mesh and primitive objects: scheme, levels and crease tags."""
from __future__ import annotations

import math

from .. import schema
from ..params import (
    INHERIT,
    REQUIRED,
    Context,
    Param,
    Table,
    Value,
    a_bool,
    bool_hint,
    fail,
    fields_of,
    got,
    int_in,
    join,
    num,
    one_of,
    require,
)

__all__ = ["SUBDIVIDE", "subdivide_kw"]


def _sharpness(v: Value, key: str) -> float:
    """A sharpness: a number >= 0; 10 or more (or .inf) is infinitely sharp."""
    x = num(v)
    if x is None or math.isnan(x) or x < 0:
        fail(v, key, f"expected a sharpness, a number >= 0 (10 or more is infinitely "
                     f"sharp), got {got(v)}{bool_hint(v)}")
    return min(x, 10.0)


def _index(v: Value, key: str) -> int:
    x = v.value if v.kind == "scalar" else None
    if not isinstance(x, int) or isinstance(x, bool) or x < 0:
        fail(v, key, f"expected an index >= 0, got {got(v)}{bool_hint(v)}")
    return x


def _index_rows(v: Value, key: str, n_idx: int, what: str) -> tuple:
    """A list of [index, ..., sharpness] rows (n_idx indices then one sharpness)."""
    if v.kind != "seq":
        fail(v, key, f"expected a list of {what}, got {got(v)}")
    rows = []
    for i, row in enumerate(v.value):
        k = join(key, i)
        if row.kind != "seq" or len(row.value) != n_idx + 1:
            fail(row, k, f"expected {n_idx + 1} numbers {what.split(' ', 1)[1]}, "
                         f"got {got(row)}")
        idx = [_index(e, join(k, j)) for j, e in enumerate(row.value[:n_idx])]
        if n_idx == 2 and idx[0] == idx[1]:
            fail(row, k, f"a crease joins two different vertices, got {idx[0]} twice")
        rows.append((*idx, _sharpness(row.value[n_idx], join(k, n_idx))))
    return tuple(rows)


def _holes(v: Value, key: str, at: Context) -> tuple:
    if v.kind != "seq":
        fail(v, key, f"expected a list of face indices, got {got(v)}")
    return tuple(_index(e, f"{key}[{i}]") for i, e in enumerate(v.value))


SUBDIVIDE = Table("subdivide", [
    Param("scheme", "string", one_of(schema.SUBDIVISION_SCHEMES), REQUIRED,
          "`loop` (triangles; polygon faces are fan-triangulated first) or `catmull-clark` "
          "(any polygons; every face becomes quads)"),
    Param("levels", "int", int_in(0, schema.SUBDIVISION_MAX_LEVELS), INHERIT,
          f"subdivision steps, 0 … {schema.SUBDIVISION_MAX_LEVELS}. Each step multiplies the "
          "face count by 4; a subdivision that would make more than 16,777,216 faces is an "
          "error when the scene is built. `0` renders the control mesh itself (welded, with "
          "recomputed normals)"),
    Param("creases", "list of `[a, b, sharpness]`",
          lambda v, k, at: _index_rows(v, k, 2, "creases [a, b, sharpness]"), INHERIT,
          "semi-sharp creases on control-mesh edges (vertex indices, 0-based, must be an "
          "edge); sharpness ≥ 0, 10 or more (or `.inf`) is infinitely sharp"),
    Param("corners", "list of `[vertex, sharpness]`",
          lambda v, k, at: _index_rows(v, k, 1, "corners [vertex, sharpness]"), INHERIT,
          "corner sharpness on control-mesh vertices"),
    Param("holes", "list of ints", _holes, INHERIT,
          "control-mesh faces left out of the surface (they still shape their neighbours)"),
    Param("boundary", "string", one_of(schema.SUBDIVISION_BOUNDARIES), None,
          "`edge-only`, `edge-and-corner` or `none` (below)", shown="`edge-only`"),
    Param("crease_method", "string", one_of(schema.SUBDIVISION_CREASE_METHODS), None,
          "how semi-sharp creases decay: `uniform` or `chaikin`", shown="`uniform`"),
    Param("smooth_triangles", "bool", a_bool, None,
          "`catmull-clark` only: OpenSubdiv's smooth-triangle edge weights",
          shown="`false`"),
], defaults=schema.Subdivision)


def _subdivision(v: Value, key: str, at: Context) -> schema.Subdivision:
    """``subdivide: {scheme, levels, creases, corners, holes, boundary, crease_method,
    smooth_triangles}``; absent tags are None / empty: the mesh file's own or the default."""
    f = fields_of(v, key, SUBDIVIDE, "a subdivision")
    require(f, ("scheme",), v, key, "a subdivision")
    values = SUBDIVIDE.read(f, key, at)
    if "smooth_triangles" in f and values["scheme"] != "catmull-clark":
        fail(f["smooth_triangles"], join(key, "smooth_triangles"),
             "smooth_triangles applies to catmull-clark subdivision only")
    return schema.Subdivision(location=v.loc, **values)


def subdivide_kw(f: dict, key: str, at: Context) -> dict:
    """``{"subdivide": Subdivision}`` when the object's fields ``f`` have one, else {}."""
    if "subdivide" not in f:
        return {}
    return {"subdivide": _subdivision(f["subdivide"], join(key, "subdivide"), at)}
