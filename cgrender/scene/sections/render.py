"""The ``render`` section: image size, sampling, visibility and the tracer's settings.

Defaults are the :class:`~cgrender.scene.schema.RenderSettings` field defaults.
"""
from __future__ import annotations

from .. import schema
from ..params import (
    INHERIT,
    NONNEG,
    UNIT,
    Context,
    Param,
    Table,
    Value,
    a_bool,
    a_path,
    fields_of,
    int_in,
    one_of,
    present,
    real_in,
    vec_of,
)


def _choices(options) -> str:
    return ", ".join(f"`{o}`" for o in options)


RENDER = Table("render", [
    Param("width", "int", int_in(1, 32768), INHERIT, "image width in pixels, 1 … 32768"),
    Param("height", "int", int_in(1, 32768), INHERIT, "image height in pixels, 1 … 32768"),
    Param("background", "colour", vec_of(3, NONNEG), INHERIT,
          "linear RGB shown where no surface is hit"),
    Param("ssaa", "int", int_in(1, 16), INHERIT,
          "supersampling: N × N samples per pixel, 1 … 16"),
    Param("shading", "string", one_of(schema.SHADING_MODES), INHERIT,
          f"one of {_choices(schema.SHADING_MODES)}"),
    Param("visibility", "string", one_of(schema.VISIBILITY_MODES), INHERIT,
          f"one of {_choices(schema.VISIBILITY_MODES)}"),
    Param("cull", "string", one_of(schema.CULL_MODES), INHERIT,
          f"one of {_choices(schema.CULL_MODES)} (discard triangles facing away from the "
          "camera)"),
    Param("output", "path", a_path, None,
          "image to write (`.png` sRGB 8-bit, `.exr` linear); relative to the scene folder"),
    Param("seed", "int", int_in(0, 2**63 - 1, "2**63 - 1"), INHERIT,
          "the one seed all randomness derives from, 0 … 2**63 − 1"),
    Param("texture_filter", "string", one_of(schema.TEXTURE_FILTERS), None,
          "`nearest`, `bilinear`, `trilinear` or `anisotropic`: replaces the `filter` of "
          "every texture (see [Textures](#textures)); none = each texture's own"),
    Param("spp", "int", int_in(1, 65536), INHERIT,
          "samples per pixel, 1 … 65536; 1 = the pixel centre, more = stratified jittered "
          "samples, box-filtered", group="trace"),
    Param("mode", "string", one_of(schema.TRACE_MODES), INHERIT,
          "`cast` (primary rays only, local shading with shadows) or `whitted` (recursive "
          "reflection and refraction)", group="trace"),
    Param("max_depth", "int", int_in(0, 64), INHERIT,
          "longest ray path, 0 … 64 (the camera ray has depth 0)", group="trace"),
    Param("min_weight", "number", real_in(UNIT), INHERIT,
          "a secondary ray whose accumulated weight (max over RGB) is below this is not "
          "traced, in [0, 1]", group="trace"),
    Param("accel", "string", one_of(schema.ACCEL_KINDS), INHERIT,
          "`bvh` (binned SAH), `bvh-median` (median split), `kdtree`, `none` (brute force)",
          group="trace"),
    Param("shadows", "bool", a_bool, INHERIT,
          "shadow rays towards point, directional and area lights", group="trace"),
], defaults=schema.RenderSettings)


def render_settings(v: Value | None, at: Context) -> schema.RenderSettings:
    """The ``render`` section (absent or empty: every default)."""
    if not present(v):
        return schema.RenderSettings()
    fields = fields_of(v, "render", RENDER, "render settings")
    return schema.RenderSettings(**RENDER.read(fields, "render", at), location=v.loc)


def overrides(given: dict, at: Context) -> dict:
    """Command-line render options (None: not given) checked like the file's keys; an
    error names ``--<option>``.  ``at.base`` is the folder ``output`` resolves against."""
    return {name: RENDER.check(name, Value.python(x), "--" + name.replace("_", "-"), at)
            for name, x in given.items() if x is not None}


__all__ = ["RENDER", "render_settings", "overrides"]
