"""The ``objects`` section: one parser per object kind, and the keys every kind takes
(``name``, ``material``, ``transform``)."""
from __future__ import annotations

from typing import Callable

from .. import schema
from ..params import (
    Context,
    Value,
    expect_map,
    fail,
    got,
    join,
    present,
    string,
    suggest,
)
from .curves import curve_object, patches_object
from .implicits import implicit_object
from .materials import material
from .meshes import mesh_object
from .points import points_object
from .primitives import primitive_object
from .skeletons import skeleton_object, skin_object
from .transform import transform

__all__ = ["OBJECT_KINDS", "entries", "scene_object", "Named"]

# Object kinds: the key that names the kind -> parser(v, key, raw fields, context)
# returning (validated fields, IR keyword arguments incl. "kind": the IR class).  The
# common keys (primitives.OBJECT_COMMON) are parsed once in scene_object for every kind.
OBJECT_KINDS: dict[str, Callable[[Value, str, dict, Context], tuple[dict, dict]]] = {
    "mesh": mesh_object,
    "primitive": primitive_object,
    "curve": curve_object,
    "patches": patches_object,
    "skeleton": skeleton_object,
    "skin": skin_object,
    "implicit": implicit_object,
    "points": points_object,
}


class Named:
    """The scene's named materials (with ``default``) and which of them read the time:
    an object that uses an animated material depends on the time too."""

    def __init__(self, materials: dict[str, schema.Material], animated=()):
        # An object without a material uses "default": the user's, if they defined one.
        self.materials = {"default": schema.Material(name="default"), **materials}
        self.animated = frozenset(animated)

    def get(self, name: str, at: Context) -> schema.Material:
        if name in self.animated:
            at.now()
        return self.materials[name]


def _object_material(v: Value | None, key: str, i: int, named: Named,
                     at: Context) -> schema.Material:
    if v is None:
        return named.get("default", at)
    if v.kind == "map":
        return material(v, key, f"objects[{i}].material", at)
    if v.kind == "scalar" and isinstance(v.value, str):
        if v.value in named.materials:
            return named.get(v.value, at)
        fail(v, key, f"unknown material {v.value!r}{suggest(v.value, named.materials)}; "
                     f"defined materials: {', '.join(named.materials)}")
    fail(v, key, f"expected a material name or a material mapping, got {got(v)}")


def _materials_override(v: Value | None, key: str, i: int, named: Named,
                        at: Context) -> tuple:
    """``materials_override: {file material name: material name or mapping}``."""
    if v is None:
        return ()
    if v.kind != "map":
        fail(v, key, "expected a mapping of file material names to materials, got "
                     f"{got(v)}")
    return tuple((name, _object_material(val, join(key, name), i, named, at))
                 for name, (_, val) in v.value.items())


def entries(v: Value | None) -> list[Value]:
    """The entries of the ``objects`` list; an absent or empty list is an error."""
    if not present(v) or (v.kind == "seq" and not v.value):
        fail(v, "objects", "scene has no objects")
    if v.kind != "seq":
        fail(v, "objects", f"expected a list of objects, got {got(v)}")
    return list(v.value)


def scene_object(v: Value, i: int, named: Named, at: Context):
    """Entry ``i`` of the ``objects`` list -> its IR object."""
    key = f"objects[{i}]"
    raw = expect_map(v, key, "an object")
    kinds = [k for k in OBJECT_KINDS if k in raw]
    if len(kinds) != 1:
        names = ", ".join(repr(k) for k in OBJECT_KINDS)
        found = "none of them" if not kinds else "several: " + ", ".join(kinds)
        fail(v, key, f"an object needs exactly one kind key, got {found} (kinds: {names})")
    f, kw = OBJECT_KINDS[kinds[0]](v, key, raw, at)
    cls = kw.pop("kind")
    name = string(f["name"], join(key, "name")) if "name" in f else ""
    mat = _object_material(f.get("material"), join(key, "material"), i, named, at)
    m = transform(f.get("transform"), join(key, "transform"), at)
    if cls is schema.MeshObject:        # the mesh file's own materials (file_materials.py)
        kw["material_given"] = "material" in f
        kw["materials_override"] = _materials_override(f.get("materials_override"),
                                                       join(key, "materials_override"), i,
                                                       named, at)
    return cls(**kw, material=mat, transform=m, name=name, location=v.loc)
