"""The shape of a glTF 2.0 JSON document, checked before anything reads it.

glTF's JSON schema fixes each property's type: indices are integers >= 0, factors and
transforms are numbers or fixed-length arrays of numbers, ``attributes`` map names to
accessor indices, and so on.  A file that breaks it (a broken exporter, a hand edit)
would otherwise fail deep inside a reader with a Python traceback.  :func:`check` walks
the properties cgrender reads (core glTF 2.0 and the extensions it reads:
KHR_texture_transform, KHR_materials_emissive_strength, KHR_lights_punctual,
KHR_draco_mesh_compression) and returns the first violation as a message naming its
JSON path, e.g. ``nodes[3].translation must be 3 numbers``.  Properties it does not read
(``extras``, other extensions, unknown keys) are left alone, as the spec asks.

Numbers must be finite (Python's JSON reader accepts ``NaN`` and ``Infinity``, which
JSON does not have).  Index ranges are checked where an index is used
(:meth:`cgrender.geometry.gltf.GltfFile.item`), not here.
"""
from __future__ import annotations

import math

# A spec is one of:
#   "int"   an integer >= 0 (not a boolean); "num" a finite number; "str"; "bool"; "obj"
#   ("nums", n)  n finite numbers (n = None: any count)
#   ("list", spec)  a list of spec;  ("map", spec)  an object of name -> spec
#   {key: spec}  an object whose listed keys, where present, follow their specs

INDEX = "int"
TEXTURE_INFO = {"index": INDEX, "texCoord": INDEX, "scale": "num", "strength": "num",
                "extensions": {"KHR_texture_transform": {
                    "offset": ("nums", 2), "rotation": "num", "scale": ("nums", 2),
                    "texCoord": INDEX}}}
ATTRIBUTES = ("map", INDEX)
SPARSE = {"count": INDEX,
          "indices": {"bufferView": INDEX, "byteOffset": INDEX, "componentType": INDEX},
          "values": {"bufferView": INDEX, "byteOffset": INDEX}}

DOCUMENT = {
    "asset": {"version": "str"},
    "scene": INDEX,
    "scenes": ("list", {"nodes": ("list", INDEX)}),
    "nodes": ("list", {
        "children": ("list", INDEX), "mesh": INDEX, "skin": INDEX, "camera": INDEX,
        "matrix": ("nums", 16), "translation": ("nums", 3), "rotation": ("nums", 4),
        "scale": ("nums", 3), "weights": ("nums", None), "name": "str",
        "extensions": {"KHR_lights_punctual": {"light": INDEX}}}),
    "meshes": ("list", {
        "primitives": ("list", {
            "attributes": ATTRIBUTES, "indices": INDEX, "material": INDEX, "mode": INDEX,
            "targets": ("list", ATTRIBUTES),
            "extensions": {"KHR_draco_mesh_compression": {
                "bufferView": INDEX, "attributes": ATTRIBUTES}}}),
        "weights": ("nums", None), "name": "str"}),
    "accessors": ("list", {
        "bufferView": INDEX, "byteOffset": INDEX, "componentType": INDEX,
        "normalized": "bool", "count": INDEX, "type": "str", "sparse": SPARSE}),
    "bufferViews": ("list", {"buffer": INDEX, "byteOffset": INDEX, "byteLength": INDEX,
                             "byteStride": INDEX}),
    "buffers": ("list", {"uri": "str", "byteLength": INDEX}),
    "materials": ("list", {
        "name": "str",
        "pbrMetallicRoughness": {
            "baseColorFactor": ("nums", 4), "baseColorTexture": TEXTURE_INFO,
            "metallicFactor": "num", "roughnessFactor": "num",
            "metallicRoughnessTexture": TEXTURE_INFO},
        "normalTexture": TEXTURE_INFO, "occlusionTexture": TEXTURE_INFO,
        "emissiveTexture": TEXTURE_INFO, "emissiveFactor": ("nums", 3),
        "alphaMode": "str", "alphaCutoff": "num", "doubleSided": "bool",
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": "num"}}}),
    "textures": ("list", {"source": INDEX, "sampler": INDEX}),
    "images": ("list", {"uri": "str", "bufferView": INDEX, "mimeType": "str"}),
    "samplers": ("list", {"magFilter": INDEX, "minFilter": INDEX, "wrapS": INDEX,
                          "wrapT": INDEX}),
    "skins": ("list", {"joints": ("list", INDEX), "inverseBindMatrices": INDEX,
                       "skeleton": INDEX}),
    "animations": ("list", {
        "name": "str",
        "channels": ("list", {"sampler": INDEX,
                              "target": {"node": INDEX, "path": "str"}}),
        "samplers": ("list", {"input": INDEX, "output": INDEX, "interpolation": "str"})}),
    "cameras": ("list", {
        "type": "str", "name": "str",
        "perspective": {"yfov": "num", "znear": "num", "zfar": "num", "aspectRatio": "num"},
        "orthographic": {"xmag": "num", "ymag": "num", "znear": "num", "zfar": "num"}}),
    "extensionsUsed": ("list", "str"),
    "extensionsRequired": ("list", "str"),
    "extensions": {"KHR_lights_punctual": {"lights": ("list", {
        "type": "str", "name": "str", "color": ("nums", 3), "intensity": "num",
        "range": "num", "spot": {"innerConeAngle": "num", "outerConeAngle": "num"}})}},
}

_WHAT = {"int": "an integer >= 0", "num": "a number", "str": "a string", "bool": "true or false",
         "obj": "an object"}


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _show(v) -> str:
    s = repr(v)
    return s if len(s) <= 40 else s[:37] + "..."


def _check(v, spec, path: str) -> str | None:
    if isinstance(spec, str):
        ok = {"int": lambda: isinstance(v, int) and not isinstance(v, bool) and v >= 0,
              "num": lambda: _is_num(v),
              "str": lambda: isinstance(v, str),
              "bool": lambda: isinstance(v, bool),
              "obj": lambda: isinstance(v, dict)}[spec]()
        return None if ok else f"{path} must be {_WHAT[spec]}, not {_show(v)}"
    if isinstance(spec, dict):
        if not isinstance(v, dict):
            return f"{path} must be an object, not {_show(v)}"
        for key, sub in spec.items():
            if key in v:
                err = _check(v[key], sub, f"{path}.{key}" if path else key)
                if err:
                    return err
        return None
    kind, sub = spec
    if kind == "nums":
        if (not isinstance(v, list) or (sub is not None and len(v) != sub)
                or not all(_is_num(x) for x in v)):
            count = sub if sub is not None else "a list of"
            return f"{path} must be {count} numbers, not {_show(v)}"
        return None
    if kind == "list":
        if not isinstance(v, list):
            return f"{path} must be a list, not {_show(v)}"
        for i, x in enumerate(v):
            err = _check(x, sub, f"{path}[{i}]")
            if err:
                return err
        return None
    if not isinstance(v, dict):                 # "map"
        return f"{path} must be an object, not {_show(v)}"
    for key, x in v.items():
        err = _check(x, sub, f"{path}.{key}")
        if err:
            return err
    return None


def check(doc) -> str | None:
    """The first way ``doc`` (a parsed glTF JSON document) breaks the shape cgrender reads
    (module docstring), as a message naming its JSON path; None when it has none."""
    return _check(doc, DOCUMENT, "")
