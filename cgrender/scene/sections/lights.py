"""The ``lights`` section: ambient, point, directional and area lights, or the
KHR_lights_punctual lights of a glTF file."""
from __future__ import annotations

import math
from typing import Any

from .. import schema
from ..params import (
    NONNEG,
    Context,
    Value,
    article,
    choice,
    expect_map,
    fail,
    fields_of,
    got,
    join,
    present,
    require,
)

__all__ = ["entries", "entry", "INTENSITY"]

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
#: a light's intensity when the file gives none (docs/scene-format.md, `lights`)
INTENSITY = (1.0, 1.0, 1.0)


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
    values: dict[str, Any] = {"type": typ, "intensity": INTENSITY}
    if "intensity" in f:
        values["intensity"] = at.vec(f["intensity"], join(key, "intensity"), 3, NONNEG)
    if "position" in f:
        values["position"] = at.vec(f["position"], join(key, "position"))
    if "direction" in f:
        d = at.vec(f["direction"], join(key, "direction"))
        n = math.hypot(*d)
        if n == 0.0:
            fail(f["direction"], join(key, "direction"), "the direction must be nonzero")
        values["direction"] = tuple(c / n for c in d)
    if typ == "area":
        eu = at.vec(f["u"], join(key, "u"))
        ev = at.vec(f["v"], join(key, "v"))
        cx = (eu[1] * ev[2] - eu[2] * ev[1], eu[2] * ev[0] - eu[0] * ev[2],
              eu[0] * ev[1] - eu[1] * ev[0])
        if math.hypot(*cx) <= 1e-12 * max(math.hypot(*eu) * math.hypot(*ev), 1e-300):
            fail(f["v"], join(key, "v"), "u and v must be nonzero and not parallel "
                 "(they are the rectangle's edges)")
        values["u"] = eu
        values["v"] = ev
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
