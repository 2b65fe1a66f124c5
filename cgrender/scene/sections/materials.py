"""The ``materials`` section and inline materials: Blinn–Phong coefficients and the
texture slots (image textures and checkerboards).

Defaults are the :class:`~cgrender.scene.schema.Material` and
:class:`~cgrender.scene.schema.Texture` field defaults.
"""
from __future__ import annotations

import math
from typing import Any

from .. import schema
from ..params import (
    INHERIT,
    NONNEG,
    POS,
    REQUIRED,
    UNIT,
    Context,
    Param,
    Table,
    Value,
    choice,
    expect_map,
    fail,
    fields_of,
    got,
    integer,
    is_track,
    join,
    num,
    one_of,
    present,
    real_in,
    require,
    vec_of,
)

__all__ = ["MATERIAL", "IMAGE_TEXTURE", "material", "materials"]


def _given(v, k, at):       # placeholder: slots are read by _texture_slot
    raise AssertionError("texture slots are read by _texture_slot")  # pragma: no cover


MATERIAL = Table("material", [
    Param("type", "string", one_of(schema.MATERIAL_TYPES), INHERIT,
          "the only type: `blinn_phong`"),
    Param("ka", "colour", vec_of(3, NONNEG), INHERIT, "ambient reflectance"),
    Param("kd", "colour", vec_of(3, NONNEG), INHERIT, "diffuse reflectance"),
    Param("ks", "colour", vec_of(3, NONNEG), INHERIT, "specular reflectance"),
    Param("shininess", "number", real_in(NONNEG), INHERIT, "Blinn–Phong exponent p, ≥ 0"),
    Param("reflectance", "vec3", vec_of(3, UNIT), INHERIT,
          "mirror reflectance, each component in [0, 1] (ray tracer only)"),
    Param("transmission", "vec3", vec_of(3, UNIT), INHERIT,
          "transmittance, each component in [0, 1] (ray tracer only)"),
    Param("ior", "number", real_in(POS), INHERIT, "index of refraction, > 0 (ray tracer only)"),
    Param("ke", "colour", vec_of(3, NONNEG), INHERIT,
          "emitted radiance, added to the shaded colour in both backends: L = ke (× its "
          "texture) + Blinn–Phong. An emissive surface is ordinary geometry (it is lit, "
          "shadows and reflects as usual) and lights nothing else"),
    Param("bump", "texture", _given, None, "see [Textures](#textures)",
          group="slots"),
    Param("normal_map", "texture", _given, None, "see [Textures](#textures)",
          group="slots"),
    Param("displacement", "texture", _given, None, "see [Textures](#textures)",
          group="slots"),
], defaults=schema.Material)

IMAGE_TEXTURE = Table("texture", [
    Param("texture", "path", _given, REQUIRED,
          "PNG (8/16-bit), JPEG or EXR, relative to the scene folder; must exist; at most "
          "16384 × 16384 pixels, and refused (naming it) when reading and filtering it "
          "(about 100 bytes per pixel) would not fit in the memory available"),
    Param("filter", "string", one_of(schema.TEXTURE_FILTERS), INHERIT,
          "`nearest`, `bilinear`, `trilinear` (mipmapped) or `anisotropic` (up to 16 "
          "trilinear probes along the footprint's major axis)"),
    Param("wrap", "string", one_of(schema.TEXTURE_WRAPS), INHERIT,
          "`repeat`, `clamp` or `mirror`: how uvs outside [0, 1] read the image"),
    Param("colorspace", "string", one_of(schema.TEXTURE_COLORSPACES), INHERIT,
          "`srgb` (8/16-bit values decoded from sRGB to linear; default for `kd`, `ks`) or "
          "`linear` (values kept: default for `bump`, `normal_map`, `displacement`); EXR "
          "files are linear whatever this says", shown="per slot"),
], defaults=schema.Texture)

# Texture slots: slot -> (its own extra keys, default colorspace).  kd and ks
# take a texture mapping in place of the constant; see docs/scene-format.md.
_TEXTURE_SLOTS = {
    "kd": ((), "srgb"),
    "ks": ((), "srgb"),
    "bump": (("strength",), "linear"),
    "normal_map": ((), "linear"),
    "displacement": (("scale", "tessellate"), "linear"),
}
_TEXTURE_KINDS = ("image", "checker")
_CHECKER_KEYS = ("type", "scale", "colors", "filter")
_IMAGE_KEYS = ("type", *IMAGE_TEXTURE.keys)
_MAX_TESSELLATE = 6
_MAX_ADAPTIVE_LEVELS = 12


def _texture_source(v: Value, key: str, at: Context, colorspace: str,
                    extra=()) -> tuple[schema.Texture, dict[str, Value]]:
    """An image ``{texture: path, filter, wrap, colorspace}`` or a checker
    ``{type: checker, scale, colors, filter}`` (``texture`` may also hold the checker
    mapping); returns the texture and the fields of the slot's ``extra`` keys."""
    raw = expect_map(v, key, "a texture")
    typ = choice(raw["type"], join(key, "type"), _TEXTURE_KINDS) if "type" in raw else "image"
    if typ == "checker":
        if "scale" in extra:
            fail(v, key, "in a displacement the key 'scale' is the displacement scale: "
                         "write the checkerboard as texture: {type: checker, ...}")
        f = fields_of(v, key, (*_CHECKER_KEYS, *extra), "a checker texture",
                      {"texture": "image textures", "wrap": "image textures",
                       "colorspace": "image textures"})
        values: dict[str, Any] = {"kind": "checker"}
        if "scale" in f:
            values["scale"] = at.vec(f["scale"], join(key, "scale"), 2, POS)
        if "colors" in f:
            cv = f["colors"]
            if cv.kind != "seq" or len(cv.value) != 2:
                fail(cv, join(key, "colors"), f"expected 2 colours, got {got(cv)}")
            values["colors"] = tuple(at.vec(c, join(join(key, "colors"), i), 3, NONNEG)
                                     for i, c in enumerate(cv.value))
    else:
        f = fields_of(v, key, (*_IMAGE_KEYS, *extra), "an image texture",
                      {"scale": "checker textures", "colors": "checker textures"})
        require(f, ("texture",), v, key, "an image texture")
        tv = f["texture"]
        if tv.kind == "map":
            inner, _ = _texture_source(tv, join(key, "texture"), at, colorspace)
            for k in ("filter", "wrap", "colorspace"):
                if k in f:
                    fail(f[k], join(key, k), f"{k!r} goes inside the texture mapping")
            return inner, {k: f[k] for k in extra if k in f}
        path = at.existing_file(tv, join(key, "texture"), "texture file")
        values = {"kind": "image", "path": path, "colorspace": colorspace}
        for k in ("wrap", "colorspace"):
            if k in f:
                values[k] = IMAGE_TEXTURE.check(k, f[k], join(key, k), at)
    if "filter" in f:
        values["filter"] = IMAGE_TEXTURE.check("filter", f["filter"], join(key, "filter"), at)
    return schema.Texture(**values, location=v.loc), {k: f[k] for k in extra if k in f}


def _texture_slot(slot: str, v: Value, key: str, at: Context) -> dict[str, Any]:
    """Material fields of one texture slot (kd, ks, bump, normal_map, displacement)."""
    extra, colorspace = _TEXTURE_SLOTS[slot]
    tex, f = _texture_source(v, key, at, colorspace, extra)
    if slot in ("kd", "ks"):
        return {slot + "_texture": tex}
    out: dict[str, Any] = {slot: tex}
    if "strength" in f:
        out["bump_strength"] = at.real(f["strength"], join(key, "strength"))
    if "scale" in f:
        out["displacement_scale"] = at.real(f["scale"], join(key, "scale"))
    if "tessellate" in f:
        tv, tk = f["tessellate"], join(key, "tessellate")
        if tv.kind == "map":        # adaptive: {edge_pixels: k, max_levels: n}
            tf = fields_of(tv, tk, ("edge_pixels", "max_levels"), "an adaptive tessellation")
            require(tf, ("edge_pixels",), tv, tk, "an adaptive tessellation")
            px = num(tf["edge_pixels"])
            if px is None or not math.isfinite(px) or px < 0.25:
                fail(tf["edge_pixels"], join(tk, "edge_pixels"),
                     f"expected a number >= 0.25 (pixels), got {got(tf['edge_pixels'])}")
            out["displacement_edge_pixels"] = px
            if "max_levels" in tf:
                out["displacement_max_levels"] = integer(
                    tf["max_levels"], join(tk, "max_levels"), 1, _MAX_ADAPTIVE_LEVELS)
        else:
            out["displacement_tessellate"] = integer(tv, tk, 0, _MAX_TESSELLATE)
    return out


def material(v: Value, key: str, name: str, at: Context) -> schema.Material:
    """One material mapping (under ``materials`` or inline in an object)."""
    raw = expect_map(v, key, "a material")
    typ = (choice(raw["type"], join(key, "type"), schema.MATERIAL_TYPES) if "type" in raw
           else MATERIAL.default("type"))
    f = fields_of(v, key, MATERIAL, "a material")
    values = {}
    for k, val in f.items():
        if k == "type":
            continue
        if k in _TEXTURE_SLOTS and (MATERIAL[k].group == "slots"
                                    or (val.kind == "map" and not is_track(val))):
            values.update(_texture_slot(k, val, join(key, k), at))
        else:
            values[k] = MATERIAL.check(k, val, join(key, k), at)
    return schema.Material(name=name, type=typ, **values, location=v.loc)


def materials(v: Value | None) -> list[tuple[str, Value]]:
    """The ``materials`` section's (name, mapping) pairs (absent or empty: none)."""
    from ...errors import SceneError

    if not present(v):
        return []
    if v.kind != "map":
        fail(v, "materials", "expected a mapping of material names to materials, got "
                             f"{got(v)}")
    out = []
    for name, (kloc, val) in v.value.items():
        if not name:
            raise SceneError("a material name cannot be empty", location=kloc,
                             key="materials")
        out.append((name, val))
    return out
