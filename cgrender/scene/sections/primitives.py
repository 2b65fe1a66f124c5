"""``primitive:`` objects: sphere, box, plane and cylinder with their parameters.

Defaults are the keyword defaults of the builders in :mod:`cgrender.geometry.primitives`,
so they are written once, where the mesh is made.
"""
from __future__ import annotations

from ...geometry import primitives as gp
from .. import schema
from ..params import (
    ANY,
    INHERIT,
    POS,
    Context,
    Param,
    Table,
    Value,
    a_bool,
    article,
    choice,
    fields_of,
    int_in,
    join,
    real_in,
    vec_of,
)
from .subdivide import subdivide_kw

__all__ = ["PRIMITIVES", "OBJECT_COMMON", "param_owners", "primitive_object", "markdown"]

MAX_SEGMENTS = 4096
#: keys every object kind takes (read in :mod:`cgrender.scene.sections.objects`)
OBJECT_COMMON = ("name", "material", "transform")


def _center(doc: str) -> Param:
    return Param("center", "vec3", vec_of(3, ANY), INHERIT, doc)


PRIMITIVES: dict[str, Table] = {
    "sphere": Table("sphere", [
        Param("radius", "number", real_in(POS), INHERIT, "> 0"),
        _center("object space"),
        Param("segments", "int", int_in(3, MAX_SEGMENTS), INHERIT,
              f"3 … {MAX_SEGMENTS} around the axis; latitude bands = max(segments // 2, 2)"),
    ], defaults=gp.sphere),
    "box": Table("box", [
        Param("size", "vec3", vec_of(3, POS), INHERIT,
              "full edge lengths along x, y, z, each > 0"),
        _center("the centre of the box"),
    ], defaults=gp.box),
    "plane": Table("plane", [
        Param("size", "2 numbers", vec_of(2, POS), INHERIT, "extent along x and z, each > 0"),
        _center("the plane is y = center.y with normal +y"),
        Param("segments", "int", int_in(1, MAX_SEGMENTS), INHERIT,
              f"1 … {MAX_SEGMENTS} subdivisions per side"),
    ], defaults=gp.plane),
    "cylinder": Table("cylinder", [
        Param("radius", "number", real_in(POS), INHERIT, "> 0"),
        Param("height", "number", real_in(POS), INHERIT,
              "> 0; the axis is +y, from center.y − height/2 to center.y + height/2"),
        _center("the middle of the axis"),
        Param("segments", "int", int_in(3, MAX_SEGMENTS), INHERIT,
              f"3 … {MAX_SEGMENTS} around the axis"),
        Param("caps", "bool", a_bool, INHERIT, "close the ends with discs"),
    ], defaults=gp.cylinder),
}
assert set(PRIMITIVES) == set(schema.PRIMITIVES)


def markdown() -> str:
    """The docs table of every primitive's keys (a primitive column first)."""
    rows = ["| primitive | key | type | default | rule / meaning |", "|---|---|---|---|---|"]
    for prim, table in PRIMITIVES.items():
        for i, line in enumerate(table.markdown().splitlines()[2:]):
            rows.append(("| `" + prim + "` " if i == 0 else "| ") + line)
    return "\n".join(rows) + "\n"


def param_owners(exclude: str | None) -> dict[str, str]:
    """Primitive parameter -> "sphere, cylinder primitives", leaving out ``exclude``'s own."""
    own = PRIMITIVES[exclude].keys if exclude in PRIMITIVES else ()
    owners: dict[str, list[str]] = {}
    for prim, table in PRIMITIVES.items():
        for p in table:
            if p not in own:
                owners.setdefault(p, []).append(prim)
    return {p: ", ".join(prims) + " primitives" for p, prims in owners.items()}


def primitive_object(v: Value, key: str, raw: dict, at: Context) -> tuple[dict, dict]:
    """``primitive: sphere|box|plane|cylinder`` objects with their parameters."""
    prim = choice(raw["primitive"], join(key, "primitive"), schema.PRIMITIVES)
    table = PRIMITIVES[prim]
    f = fields_of(v, key, ("primitive", "subdivide", *OBJECT_COMMON, *table),
                  f"{article(prim)} primitive", param_owners(prim))
    return f, {"kind": schema.PrimitiveObject, "primitive": prim,
               "params": table.values(f, key, at), **subdivide_kw(f, key, at)}
