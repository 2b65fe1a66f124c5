"""The ``lights`` section: ambient, point, directional and area lights, or the
KHR_lights_punctual lights of a glTF file."""
from __future__ import annotations

import math
from typing import Any

from .. import schema
from ..params import (
    ANY,
    NONNEG,
    REQUIRED,
    Context,
    Param,
    Table,
    Value,
    article,
    choice,
    expect_map,
    fail,
    fields_of,
    got,
    join,
    one_of,
    present,
    require,
    vec_of,
)

__all__ = ["entries", "entry", "INTENSITY", "LIGHT"]

#: every key a light entry can have; which type takes which is ``_KEYS`` (the docs' second
#: table).  Required keys are required by the types that take them.
LIGHT = Table("light", [
    Param("type", "string", one_of(schema.LIGHT_TYPES), REQUIRED,
          "`ambient`, `point`, `directional` or `area`"),
    Param("intensity", "colour", vec_of(3, NONNEG), (1.0, 1.0, 1.0),
          "each component ≥ 0: the ambient I<sub>a</sub>, the point or area light's I, the "
          "directional light's irradiance E (see the types below)"),
    Param("position", "vec3", vec_of(3, ANY), REQUIRED,
          "*point and area lights*: the light's position, the rectangle's centre"),
    Param("direction", "vec3", vec_of(3, ANY), REQUIRED,
          "*directional lights*: the direction the light travels, nonzero (normalised by "
          "the loader)"),
    Param("u", "vec3", vec_of(3, ANY), REQUIRED,
          "*area lights*: one edge of the rectangle (full length)"),
    Param("v", "vec3", vec_of(3, ANY), REQUIRED,
          "*area lights*: the other edge; `u` and `v` nonzero and not parallel"),
])

_KEYS = {
    "ambient": ("type", "intensity"),
    "point": ("type", "position", "intensity"),
    "directional": ("type", "direction", "intensity"),
    "area": ("type", "position", "u", "v", "intensity"),
}
_REQUIRED = {"ambient": (), "point": ("position",), "directional": ("direction",),
             "area": ("position", "u", "v")}
_OWNERS = {"position": "point and area lights", "direction": "directional lights",
           "u": "area lights", "v": "area lights"}
#: a light's intensity when the file gives none (the LIGHT table's default)
INTENSITY = LIGHT.default("intensity")


def _light(v: Value, key: str, at: Context) -> schema.Light:
    raw = expect_map(v, key, "a light")
    if "type" not in raw:
        fail(v, join(key, "type"),
             f"missing required key 'type' (one of {', '.join(schema.LIGHT_TYPES)})")
    typ = choice(raw["type"], join(key, "type"), schema.LIGHT_TYPES)
    what = f"{article(typ)} light"
    owners = {k: o for k, o in _OWNERS.items() if k not in _KEYS[typ]}
    f = fields_of(v, key, _KEYS[typ], what, owners)
    require(f, _REQUIRED[typ], v, key, what)
    values: dict[str, Any] = {"intensity": INTENSITY, **LIGHT.read(f, key, at),
                              "type": typ}
    if "direction" in f:
        d = values["direction"]
        n = math.hypot(*d)
        if n == 0.0:
            fail(f["direction"], join(key, "direction"), "the direction must be nonzero")
        values["direction"] = tuple(c / n for c in d)
    if typ == "area":
        eu = values["u"]
        ev = values["v"]
        cx = (eu[1] * ev[2] - eu[2] * ev[1], eu[2] * ev[0] - eu[0] * ev[2],
              eu[0] * ev[1] - eu[1] * ev[0])
        if math.hypot(*cx) <= 1e-12 * max(math.hypot(*eu) * math.hypot(*ev), 1e-300):
            fail(f["v"], join(key, "v"), "u and v must be nonzero and not parallel "
                 "(they are the rectangle's edges)")
    return schema.Light(**values, location=v.loc)


def _lights_from_file(v: Value, key: str, at: Context) -> list[schema.Light]:
    """``{from: model.gltf, intensity_scale: s}``: the file's KHR_lights_punctual lights."""
    import warnings as _warnings

    from ...geometry.gltf import read_gltf_lights

    f = fields_of(v, key, ("from", "intensity_scale"), "lights from a file")
    path = at.existing_file(f["from"], join(key, "from"), "glTF file")
    scale = (at.real(f["intensity_scale"], join(key, "intensity_scale"), NONNEG)
             if "intensity_scale" in f else 1.0)
    msgs: list[str] = []
    found = read_gltf_lights(path, msgs, location=f["from"].loc)
    for m in msgs:
        _warnings.warn(f"{v.loc}: {m}", stacklevel=2)
    if not found:
        fail(f["from"], join(key, "from"), f"{path} has no KHR_lights_punctual lights")
    out = []
    for d in found:
        d = dict(d)
        d.pop("name")
        d["intensity"] = tuple(scale * c for c in d["intensity"])
        out.append(schema.Light(**d, location=v.loc))
    return out


def entries(v: Value | None) -> list[Value]:
    """The entries of the ``lights`` list (absent or empty: none)."""
    if not present(v):
        return []
    if v.kind != "seq":
        fail(v, "lights", f"expected a list of lights, got {got(v)}")
    return list(v.value)


def entry(item: Value, i: int, at: Context) -> tuple[schema.Light, ...]:
    """The lights of entry ``i`` of the ``lights`` list."""
    if item.kind == "map" and "from" in item.value:
        return tuple(_lights_from_file(item, f"lights[{i}]", at))
    return (_light(item, f"lights[{i}]", at),)
