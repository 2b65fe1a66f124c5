"""``mesh:`` objects: a mesh file, optionally subdivided, playing a glTF clip or blending
shapes (morph targets of a glTF file, or target files of an OBJ / PLY / STL base)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import schema
from ..params import (
    Context,
    Value,
    choice,
    expect_map,
    fail,
    fields_of,
    is_track,
    join,
    require,
    string,
    suggest,
)
from .primitives import OBJECT_COMMON, param_owners
from .subdivide import subdivide_kw

__all__ = ["mesh_object", "GLTF_SUFFIXES"]


GLTF_SUFFIXES = (".gltf", ".glb")
_PLAYBACK_KEYS = ("clip", "wrap", "start")
_BLEND_SHAPE_KEYS = ("target", "weight")


def _gltf_asset(path: Path, v: Value, key: str):
    from ...animation import gltf_animation
    from ...errors import CgrenderError

    try:
        return gltf_animation.load(path)
    except CgrenderError as e:
        fail(v, key, str(e))


def _playback(v: Value, key: str, path: Path, at: Context) -> schema.ClipPlayback:
    """``animation: {clip, wrap, start}`` of a glTF mesh object; records the clip's span."""
    if path.suffix.lower() not in GLTF_SUFFIXES:
        fail(v, key, f"'animation' plays a glTF file's clips; {path.name} is not .gltf / .glb")
    f = fields_of(v, key, _PLAYBACK_KEYS, "a glTF clip playback")
    asset = _gltf_asset(path, v, key)
    names = [c.name for c in asset.clips]
    clip = None
    if "clip" in f:
        clip = string(f["clip"], join(key, "clip"))
        if clip not in names:
            fail(f["clip"], join(key, "clip"), f"{path.name} has no animation {clip!r}"
                 f"{suggest(clip, names)}; clips: {', '.join(names) or '(none)'}")
    elif names:
        clip = names[0]
    wrap = choice(f["wrap"], join(key, "wrap"), ("clamp", "loop")) if "wrap" in f else "clamp"
    start = at.real(f["start"], join(key, "start")) if "start" in f else 0.0
    if clip is not None:
        at.saw(start, start + asset.clip(clip).duration)
    return schema.ClipPlayback(clip=clip, wrap=wrap, start=start, time=at.now(),
                               location=v.loc)


def _blend_shapes(v: Value, key: str, path: Path, at: Context) -> tuple:
    """``blend_shapes: {name: weight | {target: file, weight: w}}``; weights may be tracks."""
    entries = expect_map(v, key, "a mapping of blend shape names to weights")
    gltf = path.suffix.lower() in GLTF_SUFFIXES
    names = _gltf_asset(path, v, key).target_names() if gltf else []
    out = []
    for name, ev in entries.items():
        k = join(key, name)
        target = None
        if ev.kind == "map" and not is_track(ev):
            f = fields_of(ev, k, _BLEND_SHAPE_KEYS, "a blend shape")
            require(f, ("weight",), ev, k, "a blend shape")
            wv = f["weight"]
            if "target" in f:
                if gltf:
                    fail(f["target"], join(k, "target"), "a glTF mesh's blend shapes are its "
                         "own morph targets (by name); 'target' files are for OBJ / PLY / STL "
                         "bases")
                target = at.existing_file(f["target"], join(k, "target"), "blend shape target")
            wk = join(k, "weight")
        else:
            wv, wk = ev, k
        if target is None and name not in names:
            if gltf:
                fail(ev, k, f"{path.name} has no morph target {name!r}"
                            f"{suggest(name, names)}; targets: {', '.join(names) or '(none)'} "
                            "(or give a 'target' file)")
            fail(ev, k, f"blend shape {name!r} needs a 'target' mesh file with the base's "
                        "topology")
        out.append(schema.BlendShape(name=name, weight=at.real(wv, wk), target=target,
                                     location=ev.loc))
    return tuple(out)


def mesh_object(v: Value, key: str, raw: dict, at: Context) -> tuple[dict, dict]:
    """``mesh: path`` objects: (fields, IR keyword arguments)."""
    f = fields_of(v, key, ("mesh", "subdivide", "animation", "blend_shapes",
                           "materials_override", *OBJECT_COMMON),
                  "a mesh object", param_owners(None))
    path = at.existing_file(f["mesh"], join(key, "mesh"), "mesh file")
    kw: dict[str, Any] = {}
    for k in ("animation", "blend_shapes"):
        if k in f and "subdivide" in f:
            fail(f[k], join(key, k), f"'{k}' cannot be combined with 'subdivide'")
    if "animation" in f:
        kw["animation"] = _playback(f["animation"], join(key, "animation"), path, at)
    if "blend_shapes" in f:
        kw["blend_shapes"] = _blend_shapes(f["blend_shapes"], join(key, "blend_shapes"), path,
                                           at)
    return f, {"kind": schema.MeshObject, "path": path, **subdivide_kw(f, key, at), **kw}
