"""Object transforms (``transform:``): translate, rotate (axis-angle, Euler, quaternion;
a whole rotation keyframed is slerped), scale, or a whole affine matrix; M = T · R · S."""
from __future__ import annotations

import math

import numpy as np

from ...animation import keyframes as kf
from ...core import transform as tf
from ..params import (
    POS,
    Context,
    Value,
    bool_hint,
    choice,
    fail,
    fields_of,
    fmt,
    got,
    in_range,
    is_track,
    join,
    num,
    require,
    track_keys,
)

__all__ = ["transform", "rotation", "EULER_ORDERS"]

_TRANSFORM_KEYS = ("translate", "rotate", "scale", "matrix")
_ROTATE_KEYS = ("axis", "degrees", "euler", "order", "quaternion")
EULER_ORDERS = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx")


def _scale(v: Value, key: str, at: Context):
    if is_track(v):
        times, values, interp = track_keys(v, key, lambda e, k: _scale(e, k, at), at)
        shapes = [isinstance(x, tuple) for x in values]
        if len(set(shapes)) > 1:
            i = shapes.index(not shapes[0])
            fail(v.value["keys"][1].value[i], join(key, f"keys[{i}]"),
                 "every key of a scale track must have the same shape (a number or 3 "
                 "numbers)")
        track = kf.Track(times, np.array(values, np.float64).reshape(len(values), -1), interp)
        x = track(at.now())
        x = in_range(x, POS, v, key, at)
        return tuple(float(c) for c in x) if shapes[0] else float(x[0])
    if v.kind == "seq":
        return at.vec(v, key, 3, POS)
    x = num(v)
    if x is None or not math.isfinite(x) or x <= 0.0:
        fail(v, key, f"expected a number > 0 or 3 numbers > 0, got {got(v)}{bool_hint(v)}")
    return x


def rotation(v: Value, key: str, at: Context) -> np.ndarray:
    if is_track(v):
        # a whole rotation keyframed: interpolated as quaternions (slerp), see keyframes.py
        times, values, interp = track_keys(v, key, lambda e, k: rotation(e, k, at), at)
        return kf.RotationTrack.from_matrices(times, values, interp).matrix(at.now())
    f = fields_of(v, key, _ROTATE_KEYS, "a rotation")
    for name in ("axis", "euler"):
        val = f.get(name)
        if is_track(val) or (val is not None and val.kind == "seq"
                             and any(is_track(e) for e in val.value)):
            fail(val, join(key, name), f"{name!r} cannot be keyframed (that would "
                 "interpolate per component); keyframe the whole rotation, which is "
                 "interpolated by slerp, or keyframe 'degrees' about a fixed axis")
    if "quaternion" in f:
        if len(f) > 1:
            fail(v, key, "a 'quaternion' rotation takes no other keys")
        q = np.array(at.vec(f["quaternion"], join(key, "quaternion"), 4))
        n = float(np.linalg.norm(q))
        if n == 0.0 or not math.isfinite(n):
            fail(f["quaternion"], join(key, "quaternion"), "the quaternion must be nonzero")
        w, x, y, z = q / n
        m = np.eye(4)
        m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
        return m
    if "axis" in f or "degrees" in f:
        if "euler" in f or "order" in f:
            fail(v, key, "a rotation is either {axis, degrees} or {euler, order}, not both")
        require(f, ("axis", "degrees"), v, key, "an axis-angle rotation")
        axis = at.vec(f["axis"], join(key, "axis"))
        n = math.hypot(*axis)
        if n == 0.0:
            fail(f["axis"], join(key, "axis"), "the rotation axis must be nonzero")
        degrees = at.real(f["degrees"], join(key, "degrees"))
        return tf.rotation_axis_angle(tuple(c / n for c in axis), degrees)
    if "euler" in f:
        angles = at.vec(f["euler"], join(key, "euler"))
        order = (choice(f["order"], join(key, "order"), EULER_ORDERS) if "order" in f
                 else "xyz")
        return tf.rotation_euler(angles, order)
    if "order" in f:
        fail(v, join(key, "euler"), "missing required key 'euler' for a rotation with 'order'")
    fail(v, key, "a rotation needs 'axis' and 'degrees', or 'euler' (and optionally "
                 "'order'), or 'quaternion' [w, x, y, z]")


def _matrix(v: Value, key: str, at: Context) -> np.ndarray:
    if v.kind != "seq" or len(v.value) != 4:
        fail(v, key, f"expected 4 rows of 4 numbers (row-major), got {got(v)}")
    m = np.array([at.vec(row, join(key, i), 4) for i, row in enumerate(v.value)],
                 dtype=np.float64)
    if np.abs(m[3] - (0.0, 0.0, 0.0, 1.0)).max() > 1e-9:
        fail(v.value[3], join(key, 3), "the last row must be [0, 0, 0, 1] (affine transforms "
             f"only), got [{', '.join(fmt(float(x)) for x in m[3])}]")
    m[3] = (0.0, 0.0, 0.0, 1.0)
    return m


def _invertible(m: np.ndarray) -> bool:
    """Finite, with a finite inverse and a 3x3 part whose condition number is below 1e12."""
    if not np.isfinite(m).all():
        return False
    with np.errstate(all="ignore"):
        try:
            s = np.linalg.svd(m[:3, :3], compute_uv=False)
            inv = np.linalg.inv(m)
        except np.linalg.LinAlgError:
            return False
        return bool(np.isfinite(s).all() and s[-1] > 1e-12 * s[0] and np.isfinite(inv).all())


def transform(v: Value | None, key: str, at: Context) -> np.ndarray:
    """Object -> world (4, 4) float64, read-only: ``matrix`` as written, or M = T @ R @ S."""
    m = np.eye(4) if v is None else _transform_matrix(v, key, at)
    m.flags.writeable = False   # the IR is immutable
    return m


def _transform_matrix(v: Value, key: str, at: Context) -> np.ndarray:
    f = fields_of(v, key, _TRANSFORM_KEYS, "a transform")
    if "matrix" in f:
        others = [k for k in ("translate", "rotate", "scale") if k in f]
        if others:
            fail(v, key, "'matrix' cannot be combined with "
                         f"{', '.join(repr(k) for k in others)}")
        m = _matrix(f["matrix"], join(key, "matrix"), at)
        if not _invertible(m):
            fail(f["matrix"], join(key, "matrix"), "the matrix is not invertible")
        return m
    t = at.vec(f["translate"], join(key, "translate")) if "translate" in f else None
    r = rotation(f["rotate"], join(key, "rotate"), at) if "rotate" in f else None
    s = _scale(f["scale"], join(key, "scale"), at) if "scale" in f else None
    m = tf.compose_trs(t, r, s)
    if not _invertible(m):
        fail(v, key, "the transform is not invertible (scale too extreme)")
    return m

