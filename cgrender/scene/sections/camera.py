"""The ``camera`` section: a perspective or orthographic camera, or one from a glTF file.

Defaults are the :class:`~cgrender.scene.schema.Camera` field defaults.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...core import transform as tf
from .. import schema
from ..params import (
    ANY,
    FOV,
    INHERIT,
    POS,
    Context,
    Param,
    Table,
    Value,
    article,
    choice,
    expect_map,
    fail,
    fields_of,
    fmt,
    got,
    integer,
    one_of,
    present,
    real_in,
    suggest,
    vec_of,
)

__all__ = ["CAMERA", "camera"]

CAMERA = Table("camera", [
    Param("type", "string", one_of(schema.CAMERA_TYPES), INHERIT,
          "`perspective` or `orthographic`"),
    Param("position", "vec3", vec_of(3, ANY), INHERIT, "the eye, world space"),
    Param("look_at", "vec3", vec_of(3, ANY), INHERIT,
          "the point the camera looks at; must differ from `position`"),
    Param("up", "vec3", vec_of(3, ANY), INHERIT,
          "nonzero and not parallel to `look_at − position`; only its component "
          "perpendicular to the view direction matters"),
    Param("fov", "number", real_in(FOV), INHERIT,
          "*perspective only*: vertical field of view in degrees, 0 < fov < 180"),
    Param("height", "number", real_in(POS), INHERIT,
          "*orthographic only*: height of the view in world units, > 0 (the width follows "
          "from the image aspect ratio)"),
    Param("near", "number", real_in(POS), INHERIT,
          "near clipping distance along the viewing axis, > 0"),
    Param("far", "number", real_in(ANY), INHERIT, "far clipping distance, > `near`"),
], defaults=schema.Camera)

_ONLY = {"fov": "perspective", "height": "orthographic"}     # keys of one type only
_OWNERS = {"fov": "perspective cameras", "height": "orthographic cameras"}


def _camera_from_file(v: Value, at: Context) -> schema.Camera:
    """``camera: {from: model.gltf, camera: index or name}`` (geometry/gltf.py)."""
    from ...geometry.gltf import read_gltf_cameras

    f = fields_of(v, "camera", ("from", "camera"), "a camera from a file")
    path = at.existing_file(f["from"], "camera.from", "glTF file")
    cams = read_gltf_cameras(path, location=f["from"].loc)
    if not cams:
        fail(f["from"], "camera.from", f"{path} has no camera (no node with a 'camera')")
    pick = 0
    if "camera" in f:
        c = f["camera"]
        if isinstance(c.value, str):
            names = [x["name"] for x in cams]
            if c.value not in names:
                fail(c, "camera.camera", f"no camera named {c.value!r}"
                     f"{suggest(c.value, names)}; cameras: {', '.join(names)}")
            pick = names.index(c.value)
        else:
            pick = integer(c, "camera.camera", 0, len(cams) - 1)
    cam = dict(cams[pick])
    cam.pop("name")
    if cam.get("far") is None:
        cam.pop("far", None)
    return schema.Camera(**cam, location=v.loc)


def camera(v: Value | None, at: Context) -> schema.Camera:
    """The ``camera`` section (absent or empty: the default camera)."""
    key = "camera"
    if not present(v):
        return schema.Camera()
    raw = expect_map(v, key, "the camera")
    if "from" in raw:
        return _camera_from_file(v, at)
    typ = (choice(raw["type"], "camera.type", schema.CAMERA_TYPES) if "type" in raw
           else CAMERA.default("type"))
    allowed = [k for k in CAMERA if _ONLY.get(k, typ) == typ]
    owners = {k: o for k, o in _OWNERS.items() if k not in allowed}
    f = fields_of(v, key, allowed, f"{article(typ)} camera", owners)
    values: dict[str, Any] = CAMERA.read(f, key, at)
    values["type"] = typ
    if "up" in f and not any(values["up"]):
        fail(f["up"], "camera.up", "the up vector must be nonzero")
    near = values.get("near", CAMERA.default("near"))
    far_default = CAMERA.default("far")
    if "far" in f:
        if values["far"] <= near:
            fail(f["far"], "camera.far",
                 f"expected a number > near ({fmt(near)}), got {got(f['far'])}")
    elif near >= far_default:
        fail(f["near"], "camera.near",
             f"expected a number less than far ({fmt(far_default)}), got {got(f['near'])}")
    cam = schema.Camera(**values, location=v.loc)
    # The builder calls look_at with these very values; check here that it will succeed
    # and give a rigid view (coordinates near the float64 limit would overflow in it).
    too_large = "camera position, look_at and up are too large to form a view"
    with np.errstate(all="ignore"):
        if not math.isfinite(float(np.linalg.norm(np.subtract(cam.look_at, cam.position)))):
            fail(v, key, too_large)
        try:
            view = tf.look_at(cam.position, cam.look_at, cam.up)[0]
        except ValueError as e:
            fail(v, key, str(e))
        rot = view[:3, :3]
        if not (np.isfinite(view).all() and np.allclose(rot @ rot.T, np.eye(3), atol=1e-9)):
            fail(v, key, too_large)
    return cam
