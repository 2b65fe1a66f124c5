"""Scene loader: a YAML scene file -> the validated scene IR (:mod:`cgrender.scene.schema`).

This is the only module that imports :mod:`yaml`.  The file is parsed with
``yaml.compose(text, Loader=yaml.SafeLoader)``, which builds a node graph without
constructing any Python objects, so no YAML tag can run code.  The loader then turns the
nodes into :class:`_V` values that carry their ``file:line:col`` and validates every
section against its own table of keys.  Anything wrong raises
:class:`~cgrender.errors.SceneError` like::

    scene.yaml:12:5: objects[2].material.kd: expected 3 numbers >= 0, got 'red'

The key format and every default are documented in docs/scene-format.md; keep the two
in step.  Strictness follows pbrt-v4's ``ParameterDictionary``: each kind reads its own
keys and a leftover key is an error naming the keys that kind accepts, with a
did-you-mean from :func:`difflib.get_close_matches`.
"""
from __future__ import annotations

import difflib
import math
import numbers
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, NoReturn

import numpy as np
import yaml

from ..core import transform as tf
from ..errors import Location, SceneError
from . import schema

__all__ = ["load_scene"]


# ---------------------------------------------------------------- located values

@dataclass(eq=False)
class _V:
    """A YAML value with its location.

    kind "scalar": ``value`` is None, bool, int, float or str;
    kind "seq":    ``value`` is a list of _V;
    kind "map":    ``value`` is a dict key -> (location of the key, _V).
    ``text`` is the scalar as written (for messages); ``plain`` is True for unquoted scalars.
    """

    kind: str
    value: Any
    loc: Location | None
    text: str = ""
    plain: bool = False

    @classmethod
    def python(cls, x: Any) -> _V:
        """Wrap a Python value given on the command line (no location)."""
        if isinstance(x, os.PathLike):
            x = os.fspath(x)
        elif isinstance(x, numbers.Integral) and not isinstance(x, bool):
            x = int(x)
        elif isinstance(x, numbers.Real) and not isinstance(x, bool):
            x = float(x)
        return cls("scalar", x, None, text=repr(x))


_YAML = "tag:yaml.org,2002:"
_MERGE = _YAML + "merge"
_SCALAR_TAGS = {_YAML + t for t in ("str", "int", "float", "bool", "null", "timestamp",
                                    "merge", "value")}
_SEQ_TAG = _YAML + "seq"
_MAP_TAG = _YAML + "map"
_ALLOWED_TAGS_TEXT = "!!str, !!int, !!float, !!bool, !!null, !!seq, !!map"
_CONSTRUCTOR = yaml.constructor.SafeConstructor()


def _join(key: str, k: str | int) -> str:
    if isinstance(k, int):
        return f"{key}[{k}]"
    return f"{key}.{k}" if key else k


def _short_tag(tag: str) -> str:
    return "!!" + tag[len(_YAML):] if tag.startswith(_YAML) else tag


class _Converter:
    """YAML node graph -> _V tree, checking tags, duplicate keys and alias cycles.

    Converted nodes are memoised by identity, so an alias costs nothing and a
    "billion laughs" document cannot blow up; a node met again while it is still being
    converted is a recursive alias and an error.
    """

    def __init__(self, file: str):
        self.file = file
        self.done: dict[int, _V] = {}
        self.active: set[int] = set()

    def loc(self, node: yaml.Node) -> Location:
        m = node.start_mark
        return Location(self.file, m.line + 1, m.column + 1)

    def fail(self, node: yaml.Node, key: str, msg: str) -> NoReturn:
        raise SceneError(msg, location=self.loc(node), key=key or None)

    def convert(self, node: yaml.Node, key: str) -> _V:
        nid = id(node)
        if nid in self.done:
            return self.done[nid]
        if nid in self.active:
            self.fail(node, key, "recursive YAML alias (a value that contains itself)")
        self.active.add(nid)
        try:
            v = self._convert(node, key)
        finally:
            self.active.discard(nid)
        self.done[nid] = v
        return v

    def _bad_tag(self, node: yaml.Node, key: str) -> NoReturn:
        self.fail(node, key, f"unsupported YAML tag {_short_tag(node.tag)!r} "
                             f"(allowed: {_ALLOWED_TAGS_TEXT})")

    def _convert(self, node: yaml.Node, key: str) -> _V:
        if isinstance(node, yaml.ScalarNode):
            return self._scalar(node, key)
        if isinstance(node, yaml.SequenceNode):
            if node.tag != _SEQ_TAG:
                self._bad_tag(node, key)
            items = [self.convert(n, _join(key, i)) for i, n in enumerate(node.value)]
            return _V("seq", items, self.loc(node))
        if isinstance(node, yaml.MappingNode):
            if node.tag != _MAP_TAG:
                self._bad_tag(node, key)
            return _V("map", self._mapping(node, key), self.loc(node))
        self.fail(node, key, "unsupported YAML node")  # pragma: no cover

    def _scalar(self, node: yaml.ScalarNode, key: str) -> _V:
        tag = node.tag
        if tag not in _SCALAR_TAGS:
            self._bad_tag(node, key)
        short = tag[len(_YAML):]
        try:
            if short == "int":
                value = _CONSTRUCTOR.construct_yaml_int(node)
            elif short == "float":
                value = _CONSTRUCTOR.construct_yaml_float(node)
            elif short == "bool":
                value = _CONSTRUCTOR.construct_yaml_bool(node)
            elif short == "null":
                value = None
            else:   # str; timestamps, '<<' and '=' as values are kept as their text
                value = node.value
        except Exception:  # an explicit !!int / !!float / !!bool on text that is none
            self.fail(node, key, f"{node.value!r} is not a valid {_short_tag(tag)} value")
        return _V("scalar", value, self.loc(node), text=node.value or "null",
                  plain=node.style is None)

    def _mapping(self, node: yaml.MappingNode, key: str) -> dict:
        own: dict[str, tuple[Location, _V]] = {}
        merged: dict[str, tuple[Location, _V]] = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                self.fail(knode, key, "mapping keys must be plain strings")
            if knode.tag == _MERGE:
                # YAML merge key '<<': explicit keys win; earlier merged mappings win.
                sources = vnode.value if isinstance(vnode, yaml.SequenceNode) else [vnode]
                for src in sources:
                    if not isinstance(src, yaml.MappingNode):
                        self.fail(src, key, "a merge key '<<' needs a mapping or a list of mappings")
                    for k, entry in self.convert(src, key).value.items():
                        merged.setdefault(k, entry)
                continue
            if knode.tag not in _SCALAR_TAGS:
                self._bad_tag(knode, key)
            k = knode.value
            kloc = self.loc(knode)
            if k in own:
                first = own[k][0]
                self.fail(knode, _join(key, k), f"duplicate key {k!r} "
                                               f"(first given at line {first.line}, column {first.col})")
            own[k] = (kloc, self.convert(vnode, _join(key, k)))
        for k, entry in merged.items():
            own.setdefault(k, entry)
        return own


def _parse(text: str, file: str) -> _V | None:
    """YAML text -> _V tree (None for an empty document); YAML errors become SceneError."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        msg = "invalid YAML: " + (e.problem or e.context or "syntax error")
        if e.problem and e.context and e.problem.startswith("but "):
            msg = f"invalid YAML: {e.context}, {e.problem}"     # "expected X, but found Y"
        elif e.problem and e.context:
            cm = e.context_mark
            where = f" at line {cm.line + 1}, column {cm.column + 1}" if cm is not None else ""
            msg += f" ({e.context}{where})"
        loc = Location(file, mark.line + 1, mark.column + 1) if mark is not None else None
        raise SceneError(msg, location=loc) from None
    except yaml.reader.ReaderError as e:
        pos = min(e.position, len(text))
        line = text.count("\n", 0, pos) + 1
        col = pos - (text.rfind("\n", 0, pos) + 1) + 1
        raise SceneError(f"invalid YAML: {e.reason} (character {e.character!r})",
                         location=Location(file, line, col)) from None
    except yaml.YAMLError as e:
        raise SceneError(f"invalid YAML: {e}") from None
    except RecursionError:
        raise SceneError("invalid YAML: the document is nested too deeply",
                         location=Location(file, 1, 1)) from None
    if root is None:
        return None
    try:
        return _Converter(file).convert(root, "")
    except RecursionError:
        raise SceneError("the scene file is nested too deeply",
                         location=Location(file, 1, 1)) from None


# ---------------------------------------------------------------- value checks

def _fail(v: _V | None, key: str | None, msg: str) -> NoReturn:
    raise SceneError(msg, location=v.loc if v is not None else None, key=key or None)


def _got(v: _V) -> str:
    """How a value reads in an error message."""
    if v.kind == "map":
        return "a mapping"
    if v.kind == "seq":
        n = len(v.value)
        return f"a list of {n} item{'' if n == 1 else 's'}"
    if isinstance(v.value, str):
        return repr(v.value)
    return v.text


def _bool_hint(v: _V) -> str:
    return " (booleans are not numbers)" if v.kind == "scalar" and isinstance(v.value, bool) else ""


def _suggest(word: Any, options) -> str:
    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, list(options), n=3, cutoff=0.6)
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"


def _fmt(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


@dataclass(frozen=True)
class _Range:
    """An interval of allowed numbers; ``str`` gives the message text (">= 0", "in (0, 180)")."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def ok(self, x: float) -> bool:
        if self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo):
            return False
        if self.hi is not None and (x >= self.hi if self.hi_open else x > self.hi):
            return False
        return True

    def __str__(self) -> str:
        if self.lo is not None and self.hi is not None:
            return (f"in {'(' if self.lo_open else '['}{_fmt(self.lo)}, "
                    f"{_fmt(self.hi)}{')' if self.hi_open else ']'}")
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {_fmt(self.lo)}"
        if self.hi is not None:
            return f"{'<' if self.hi_open else '<='} {_fmt(self.hi)}"
        return ""


_ANY = _Range()
_NONNEG = _Range(lo=0.0)
_POS = _Range(lo=0.0, lo_open=True)
_UNIT = _Range(lo=0.0, hi=1.0)
_FOV = _Range(lo=0.0, hi=180.0, lo_open=True, hi_open=True)

# YAML 1.1 (PyYAML) reads "1e3" as a string: its floats need a dot.  Accept such plain
# scalars as numbers, since that is what anyone writing them means.
_EXP_FLOAT = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _num(v: _V) -> float | None:
    """The value as a float, or None when it is not a number (booleans are not)."""
    if v.kind != "scalar":
        return None
    x = v.value
    if isinstance(x, bool):
        return None
    if isinstance(x, int):
        try:
            return float(x)
        except OverflowError:
            return math.copysign(math.inf, x)
    if isinstance(x, float):
        return x
    if isinstance(x, str) and v.plain and _EXP_FLOAT.fullmatch(x):
        return float(x)
    return None


def _real(v: _V, key: str, rng: _Range = _ANY) -> float:
    want = f"a number {rng}".rstrip()
    x = _num(v)
    if x is None:
        _fail(v, key, f"expected {want}, got {_got(v)}{_bool_hint(v)}")
    if not math.isfinite(x):
        _fail(v, key, f"expected a finite number {rng}".rstrip() + f", got {_got(v)}")
    if not rng.ok(x):
        _fail(v, key, f"expected {want}, got {_got(v)}")
    return x


def _vec(v: _V, key: str, n: int = 3, rng: _Range = _ANY) -> tuple[float, ...]:
    if v.kind != "seq" or len(v.value) != n:
        _fail(v, key, f"expected {n} numbers {rng}".rstrip() + f", got {_got(v)}{_bool_hint(v)}")
    return tuple(_real(e, _join(key, i), rng) for i, e in enumerate(v.value))


def _int(v: _V, key: str, lo: int, hi: int, hi_text: str | None = None) -> int:
    x = v.value if v.kind == "scalar" else None
    if not isinstance(x, int) or isinstance(x, bool) or not lo <= x <= hi:
        _fail(v, key, f"expected an integer in [{lo}, {hi_text or hi}], got {_got(v)}{_bool_hint(v)}")
    return x


def _bool(v: _V, key: str) -> bool:
    if v.kind != "scalar" or not isinstance(v.value, bool):
        _fail(v, key, f"expected true or false, got {_got(v)}")
    return v.value


def _string(v: _V, key: str, what: str = "a non-empty string") -> str:
    if v.kind != "scalar" or not isinstance(v.value, str) or not v.value:
        _fail(v, key, f"expected {what}, got {_got(v)}")
    return v.value


def _choice(v: _V, key: str, choices) -> str:
    x = v.value if v.kind == "scalar" else None
    if isinstance(x, str) and x in choices:
        return x
    _fail(v, key, f"expected one of {', '.join(choices)}, got {_got(v)}{_suggest(x, choices)}")


def _path(v: _V, key: str, base: str) -> Path:
    """A path string resolved against ``base`` (absolute, normalised; ~ is not expanded)."""
    s = _string(v, key, "a path (a non-empty string)")
    if "\0" in s:
        _fail(v, key, "a path cannot contain a NUL character")
    return Path(os.path.abspath(os.path.join(base, s)))


def _a(word: str) -> str:
    return ("an " if word[0] in "aeiou" else "a ") + word


def _expect_map(v: _V, key: str, what: str) -> dict[str, _V]:
    if v.kind != "map":
        _fail(v, key, f"expected a mapping ({what}), got {_got(v)}")
    return {k: val for k, (_, val) in v.value.items()}


def _fields(v: _V, key: str, allowed, what: str, owners: dict[str, str] | None = None) -> dict[str, _V]:
    """The mapping's values by key; a key outside ``allowed`` is an error at that key.

    ``owners`` maps keys that belong to a sibling kind to a description of it, for a
    better message ("'fov' is only for perspective cameras").
    """
    fields = _expect_map(v, key, what)
    for k, (kloc, _) in v.value.items():
        if k in allowed:
            continue
        if owners and k in owners:
            hint = f" ({k!r} is only for {owners[k]})"
        else:
            hint = _suggest(k, allowed)
        raise SceneError(f"unknown key {k!r} for {what}{hint}; "
                         f"allowed keys: {', '.join(sorted(allowed))}",
                         location=kloc, key=_join(key, k))
    return fields


def _require(fields: dict, names, v: _V, key: str, what: str) -> None:
    for name in names:
        if name not in fields:
            _fail(v, _join(key, name), f"missing required key {name!r} for {what}")


def _present(v: _V | None) -> bool:
    """An absent section and an empty one (``lights:`` with nothing after it) are the same."""
    return v is not None and not (v.kind == "scalar" and v.value is None)


# ---------------------------------------------------------------- render settings

_RENDER_FIELDS: dict[str, Callable[[_V, str, str], Any]] = {
    "width": lambda v, k, base: _int(v, k, 1, 32768),
    "height": lambda v, k, base: _int(v, k, 1, 32768),
    "background": lambda v, k, base: _vec(v, k, 3, _NONNEG),
    "ssaa": lambda v, k, base: _int(v, k, 1, 16),
    "shading": lambda v, k, base: _choice(v, k, schema.SHADING_MODES),
    "visibility": lambda v, k, base: _choice(v, k, schema.VISIBILITY_MODES),
    "cull": lambda v, k, base: _choice(v, k, schema.CULL_MODES),
    "output": lambda v, k, base: _path(v, k, base),
    "seed": lambda v, k, base: _int(v, k, 0, 2**63 - 1, "2**63 - 1"),
    "spp": lambda v, k, base: _int(v, k, 1, 65536),
    "mode": lambda v, k, base: _choice(v, k, schema.TRACE_MODES),
    "max_depth": lambda v, k, base: _int(v, k, 0, 64),
    "min_weight": lambda v, k, base: _real(v, k, _UNIT),
    "accel": lambda v, k, base: _choice(v, k, schema.ACCEL_KINDS),
    "shadows": lambda v, k, base: _bool(v, k),
}


def _render(v: _V | None, base: str) -> schema.RenderSettings:
    if not _present(v):
        return schema.RenderSettings()
    fields = _fields(v, "render", _RENDER_FIELDS, "render settings")
    values = {k: _RENDER_FIELDS[k](val, _join("render", k), base) for k, val in fields.items()}
    return schema.RenderSettings(**values, location=v.loc)


# ---------------------------------------------------------------- camera

_CAMERA_COMMON = ("type", "position", "look_at", "up", "near", "far")
_CAMERA_KEYS = {
    "perspective": (*_CAMERA_COMMON, "fov"),
    "orthographic": (*_CAMERA_COMMON, "height"),
}
_CAMERA_OWNERS = {"fov": "perspective cameras", "height": "orthographic cameras"}


def _camera(v: _V | None) -> schema.Camera:
    key = "camera"
    if not _present(v):
        return schema.Camera()
    raw = _expect_map(v, key, "the camera")
    typ = _choice(raw["type"], "camera.type", schema.CAMERA_TYPES) if "type" in raw else "perspective"
    owners = {k: o for k, o in _CAMERA_OWNERS.items() if k not in _CAMERA_KEYS[typ]}
    f = _fields(v, key, _CAMERA_KEYS[typ], f"{_a(typ)} camera", owners)
    d = schema.Camera()
    values: dict[str, Any] = {"type": typ}
    for name in ("position", "look_at", "up"):
        if name in f:
            values[name] = _vec(f[name], _join(key, name))
    if "up" in f and not any(values["up"]):
        _fail(f["up"], "camera.up", "the up vector must be nonzero")
    if "fov" in f:
        values["fov"] = _real(f["fov"], "camera.fov", _FOV)
    if "height" in f:
        values["height"] = _real(f["height"], "camera.height", _POS)
    near = values["near"] = _real(f["near"], "camera.near", _POS) if "near" in f else d.near
    if "far" in f:
        far = values["far"] = _real(f["far"], "camera.far")
        if far <= near:
            _fail(f["far"], "camera.far", f"expected a number > near ({_fmt(near)}), got {_got(f['far'])}")
    elif near >= d.far:
        _fail(f["near"], "camera.near", f"expected a number less than far ({_fmt(d.far)}), got {_got(f['near'])}")
    cam = schema.Camera(**values, location=v.loc)
    # The builder calls look_at with these very values; check here that it will succeed
    # and give a rigid view (coordinates near the float64 limit would overflow in it).
    too_large = "camera position, look_at and up are too large to form a view"
    with np.errstate(all="ignore"):
        if not math.isfinite(float(np.linalg.norm(np.subtract(cam.look_at, cam.position)))):
            _fail(v, key, too_large)
        try:
            view = tf.look_at(cam.position, cam.look_at, cam.up)[0]
        except ValueError as e:
            _fail(v, key, str(e))
        rot = view[:3, :3]
        if not (np.isfinite(view).all() and np.allclose(rot @ rot.T, np.eye(3), atol=1e-9)):
            _fail(v, key, too_large)
    return cam


# ---------------------------------------------------------------- lights

_LIGHT_KEYS = {
    "ambient": ("type", "intensity"),
    "point": ("type", "position", "intensity"),
    "directional": ("type", "direction", "intensity"),
}
_LIGHT_REQUIRED = {"ambient": (), "point": ("position",), "directional": ("direction",)}
_LIGHT_OWNERS = {"position": "point lights", "direction": "directional lights"}


def _light(v: _V, key: str) -> schema.Light:
    raw = _expect_map(v, key, "a light")
    if "type" not in raw:
        _fail(v, _join(key, "type"),
              f"missing required key 'type' (one of {', '.join(schema.LIGHT_TYPES)})")
    typ = _choice(raw["type"], _join(key, "type"), schema.LIGHT_TYPES)
    what = f"{_a(typ)} light"
    owners = {k: o for k, o in _LIGHT_OWNERS.items() if k not in _LIGHT_KEYS[typ]}
    f = _fields(v, key, _LIGHT_KEYS[typ], what, owners)
    _require(f, _LIGHT_REQUIRED[typ], v, key, what)
    values: dict[str, Any] = {"type": typ, "intensity": (1.0, 1.0, 1.0)}
    if "intensity" in f:
        values["intensity"] = _vec(f["intensity"], _join(key, "intensity"), 3, _NONNEG)
    if "position" in f:
        values["position"] = _vec(f["position"], _join(key, "position"))
    if "direction" in f:
        d = _vec(f["direction"], _join(key, "direction"))
        n = math.hypot(*d)
        if n == 0.0:
            _fail(f["direction"], _join(key, "direction"), "the direction must be nonzero")
        values["direction"] = tuple(c / n for c in d)
    return schema.Light(**values, location=v.loc)


def _lights(v: _V | None) -> tuple[schema.Light, ...]:
    if not _present(v):
        return ()
    if v.kind != "seq":
        _fail(v, "lights", f"expected a list of lights, got {_got(v)}")
    return tuple(_light(item, f"lights[{i}]") for i, item in enumerate(v.value))


# ---------------------------------------------------------------- materials

_MATERIAL_KEYS = {
    "blinn_phong": ("type", "ka", "kd", "ks", "shininess", "reflectance", "transmission", "ior"),
}
_MATERIAL_FIELDS: dict[str, Callable[[_V, str], Any]] = {
    "ka": lambda v, k: _vec(v, k, 3, _NONNEG),
    "kd": lambda v, k: _vec(v, k, 3, _NONNEG),
    "ks": lambda v, k: _vec(v, k, 3, _NONNEG),
    "shininess": lambda v, k: _real(v, k, _NONNEG),
    "reflectance": lambda v, k: _vec(v, k, 3, _UNIT),
    "transmission": lambda v, k: _vec(v, k, 3, _UNIT),
    "ior": lambda v, k: _real(v, k, _POS),
}


def _material(v: _V, key: str, name: str) -> schema.Material:
    raw = _expect_map(v, key, "a material")
    typ = _choice(raw["type"], _join(key, "type"), schema.MATERIAL_TYPES) if "type" in raw else "blinn_phong"
    f = _fields(v, key, _MATERIAL_KEYS[typ], "a material")
    values = {k: _MATERIAL_FIELDS[k](val, _join(key, k)) for k, val in f.items() if k != "type"}
    return schema.Material(name=name, type=typ, **values, location=v.loc)


def _materials(v: _V | None) -> dict[str, schema.Material]:
    if not _present(v):
        return {}
    if v.kind != "map":
        _fail(v, "materials", f"expected a mapping of material names to materials, got {_got(v)}")
    out = {}
    for name, (kloc, val) in v.value.items():
        key = _join("materials", name)
        if not name:
            raise SceneError("a material name cannot be empty", location=kloc, key="materials")
        out[name] = _material(val, key, name)
    return out


# ---------------------------------------------------------------- transforms

_TRANSFORM_KEYS = ("translate", "rotate", "scale", "matrix")
_ROTATE_KEYS = ("axis", "degrees", "euler", "order")
_EULER_ORDERS = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx")


def _scale(v: _V, key: str):
    if v.kind == "seq":
        return _vec(v, key, 3, _POS)
    x = _num(v)
    if x is None or not math.isfinite(x) or x <= 0.0:
        _fail(v, key, f"expected a number > 0 or 3 numbers > 0, got {_got(v)}{_bool_hint(v)}")
    return x


def _rotation(v: _V, key: str) -> np.ndarray:
    f = _fields(v, key, _ROTATE_KEYS, "a rotation")
    if "axis" in f or "degrees" in f:
        if "euler" in f or "order" in f:
            _fail(v, key, "a rotation is either {axis, degrees} or {euler, order}, not both")
        _require(f, ("axis", "degrees"), v, key, "an axis-angle rotation")
        axis = _vec(f["axis"], _join(key, "axis"))
        n = math.hypot(*axis)
        if n == 0.0:
            _fail(f["axis"], _join(key, "axis"), "the rotation axis must be nonzero")
        degrees = _real(f["degrees"], _join(key, "degrees"))
        return tf.rotation_axis_angle(tuple(c / n for c in axis), degrees)
    if "euler" in f:
        angles = _vec(f["euler"], _join(key, "euler"))
        order = _choice(f["order"], _join(key, "order"), _EULER_ORDERS) if "order" in f else "xyz"
        return tf.rotation_euler(angles, order)
    if "order" in f:
        _fail(v, _join(key, "euler"), "missing required key 'euler' for a rotation with 'order'")
    _fail(v, key, "a rotation needs 'axis' and 'degrees', or 'euler' (and optionally 'order')")


def _matrix(v: _V, key: str) -> np.ndarray:
    if v.kind != "seq" or len(v.value) != 4:
        _fail(v, key, f"expected 4 rows of 4 numbers (row-major), got {_got(v)}")
    m = np.array([_vec(row, _join(key, i), 4) for i, row in enumerate(v.value)], dtype=np.float64)
    if np.abs(m[3] - (0.0, 0.0, 0.0, 1.0)).max() > 1e-9:
        _fail(v.value[3], _join(key, 3), "the last row must be [0, 0, 0, 1] (affine transforms only), "
                                         f"got [{', '.join(_fmt(float(x)) for x in m[3])}]")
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


def _transform(v: _V | None, key: str) -> np.ndarray:
    """Object -> world (4, 4) float64, read-only: ``matrix`` as written, or M = T @ R @ S."""
    m = np.eye(4) if v is None else _transform_matrix(v, key)
    m.flags.writeable = False   # the IR is immutable
    return m


def _transform_matrix(v: _V, key: str) -> np.ndarray:
    f = _fields(v, key, _TRANSFORM_KEYS, "a transform")
    if "matrix" in f:
        others = [k for k in ("translate", "rotate", "scale") if k in f]
        if others:
            _fail(v, key, f"'matrix' cannot be combined with {', '.join(repr(k) for k in others)}")
        m = _matrix(f["matrix"], _join(key, "matrix"))
        if not _invertible(m):
            _fail(f["matrix"], _join(key, "matrix"), "the matrix is not invertible")
        return m
    t = _vec(f["translate"], _join(key, "translate")) if "translate" in f else None
    r = _rotation(f["rotate"], _join(key, "rotate")) if "rotate" in f else None
    s = _scale(f["scale"], _join(key, "scale")) if "scale" in f else None
    m = tf.compose_trs(t, r, s)
    if not _invertible(m):
        _fail(v, key, "the transform is not invertible (scale too extreme)")
    return m


# ---------------------------------------------------------------- objects

# Primitive parameters: name -> (check(value, key), default).  Defaults are documented
# in docs/scene-format.md and PrimitiveObject's docstring.
_Param = tuple[Callable[[_V, str], Any], Any]
_MAX_SEGMENTS = 4096
_PRIMITIVE_PARAMS: dict[str, dict[str, _Param]] = {
    "sphere": {
        "radius": (lambda v, k: _real(v, k, _POS), 1.0),
        "center": (lambda v, k: _vec(v, k), (0.0, 0.0, 0.0)),
        "segments": (lambda v, k: _int(v, k, 3, _MAX_SEGMENTS), 48),
    },
    "box": {
        "size": (lambda v, k: _vec(v, k, 3, _POS), (1.0, 1.0, 1.0)),
        "center": (lambda v, k: _vec(v, k), (0.0, 0.0, 0.0)),
    },
    "plane": {
        "size": (lambda v, k: _vec(v, k, 2, _POS), (1.0, 1.0)),
        "center": (lambda v, k: _vec(v, k), (0.0, 0.0, 0.0)),
        "segments": (lambda v, k: _int(v, k, 1, _MAX_SEGMENTS), 1),
    },
    "cylinder": {
        "radius": (lambda v, k: _real(v, k, _POS), 0.5),
        "height": (lambda v, k: _real(v, k, _POS), 1.0),
        "center": (lambda v, k: _vec(v, k), (0.0, 0.0, 0.0)),
        "segments": (lambda v, k: _int(v, k, 3, _MAX_SEGMENTS), 48),
        "caps": (lambda v, k: _bool(v, k), True),
    },
}
assert set(_PRIMITIVE_PARAMS) == set(schema.PRIMITIVES)
_OBJECT_COMMON = ("name", "material", "transform")


def _param_owners(exclude: str | None) -> dict[str, str]:
    """Primitive parameter -> "sphere, cylinder primitives", leaving out ``exclude``'s own."""
    own = _PRIMITIVE_PARAMS.get(exclude, {})
    owners: dict[str, list[str]] = {}
    for prim, params in _PRIMITIVE_PARAMS.items():
        for p in params:
            if p not in own:
                owners.setdefault(p, []).append(prim)
    return {p: ", ".join(prims) + " primitives" for p, prims in owners.items()}


def _object_material(v: _V | None, key: str, i: int, named: dict[str, schema.Material]) -> schema.Material:
    if v is None:
        return named["default"]
    if v.kind == "map":
        return _material(v, key, f"objects[{i}].material")
    if v.kind == "scalar" and isinstance(v.value, str):
        if v.value in named:
            return named[v.value]
        _fail(v, key, f"unknown material {v.value!r}{_suggest(v.value, named)}; "
                      f"defined materials: {', '.join(named)}")
    _fail(v, key, f"expected a material name or a material mapping, got {_got(v)}")


def _mesh_object(v: _V, key: str, raw: dict, base: str) -> tuple[dict, dict]:
    """``mesh: path`` objects: (fields, IR keyword arguments)."""
    f = _fields(v, key, ("mesh", *_OBJECT_COMMON), "a mesh object", _param_owners(None))
    path = _path(f["mesh"], _join(key, "mesh"), base)
    try:
        found = path.is_file()
    except OSError:
        found = False
    if not found:
        what = "is not a file" if path.exists() else "not found"
        _fail(f["mesh"], _join(key, "mesh"), f"mesh file {what}: {path}")
    return f, {"kind": schema.MeshObject, "path": path}


def _primitive_object(v: _V, key: str, raw: dict, base: str) -> tuple[dict, dict]:
    """``primitive: sphere|box|plane|cylinder`` objects with their parameters."""
    prim = _choice(raw["primitive"], _join(key, "primitive"), schema.PRIMITIVES)
    params = _PRIMITIVE_PARAMS[prim]
    f = _fields(v, key, ("primitive", *_OBJECT_COMMON, *params), f"{_a(prim)} primitive",
                _param_owners(prim))
    values = {p: check(f[p], _join(key, p)) if p in f else default
              for p, (check, default) in params.items()}
    return f, {"kind": schema.PrimitiveObject, "primitive": prim, "params": values}


# Object kinds: the key that names the kind -> parser(v, key, raw fields, scene folder)
# returning (validated fields, IR keyword arguments incl. "kind": the IR class).  The
# common keys (_OBJECT_COMMON) are parsed once in _object for every kind.
_OBJECT_KINDS: dict[str, Callable[[_V, str, dict, str], tuple[dict, dict]]] = {
    "mesh": _mesh_object,
    "primitive": _primitive_object,
}


def _object(v: _V, i: int, named: dict[str, schema.Material], base: str) -> schema.SceneObject:
    key = f"objects[{i}]"
    raw = _expect_map(v, key, "an object")
    kinds = [k for k in _OBJECT_KINDS if k in raw]
    if len(kinds) != 1:
        names = ", ".join(repr(k) for k in _OBJECT_KINDS)
        got = "none of them" if not kinds else "several: " + ", ".join(kinds)
        _fail(v, key, f"an object needs exactly one kind key, got {got} (kinds: {names})")
    f, kw = _OBJECT_KINDS[kinds[0]](v, key, raw, base)
    cls = kw.pop("kind")
    name = _string(f["name"], _join(key, "name")) if "name" in f else ""
    material = _object_material(f.get("material"), _join(key, "material"), i, named)
    transform = _transform(f.get("transform"), _join(key, "transform"))
    return cls(**kw, material=material, transform=transform, name=name, location=v.loc)


def _objects(v: _V | None, materials: dict[str, schema.Material], base: str):
    if not _present(v) or (v.kind == "seq" and not v.value):
        _fail(v, "objects", "scene has no objects")
    if v.kind != "seq":
        _fail(v, "objects", f"expected a list of objects, got {_got(v)}")
    # An object without a material uses "default": the user's, if they defined one.
    named = {"default": schema.Material(name="default"), **materials}
    return tuple(_object(item, i, named, base) for i, item in enumerate(v.value))


# ---------------------------------------------------------------- entry point

_TOP_KEYS = ("render", "camera", "lights", "materials", "objects")


def _read_text(path: Path, shown: str) -> str:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise SceneError(f"scene file not found: {shown!r}") from None
    except OSError as e:
        raise SceneError(f"cannot read scene file {shown!r}: {e.strerror or e}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise SceneError("the scene file is not UTF-8 text",
                         location=Location(shown, line, col)) from None


def load_scene(
    path: str | os.PathLike,
    *,
    width: int | None = None,
    height: int | None = None,
    ssaa: int | None = None,
    shading: str | None = None,
    visibility: str | None = None,
    cull: str | None = None,
    output: str | os.PathLike | None = None,
    seed: int | None = None,
    spp: int | None = None,
    mode: str | None = None,
    max_depth: int | None = None,
    min_weight: float | None = None,
    accel: str | None = None,
    shadows: bool | None = None,
) -> schema.Scene:
    """Read and validate a scene file; return the scene IR.

    Relative paths in the file (``mesh``, ``render.output``) resolve against the scene
    file's folder; mesh files must exist (they are not loaded here).  The keyword
    arguments come from the command line and replace render settings after the file has
    been validated; they are validated the same way (errors name ``--<option>``), and
    ``output`` resolves against the current working directory.  None means "not given".

    Raises SceneError for anything wrong with the file or an override; messages read
    ``file:line:col: key.path: message`` with ``file`` the path as given.
    """
    shown = str(path)
    abs_path = Path(os.path.abspath(os.fspath(path)))
    root = _parse(_read_text(abs_path, shown), shown)
    if root is None:
        raise SceneError("the scene file is empty", location=Location(shown, 1, 1))
    if root.kind != "map":
        _fail(root, None, "the top level of a scene must be a mapping with the sections "
                          f"{', '.join(_TOP_KEYS)}; got {_got(root)}")
    top = _fields(root, "", _TOP_KEYS, "a scene")
    base = str(abs_path.parent)
    render = _render(top.get("render"), base)
    camera = _camera(top.get("camera"))
    lights = _lights(top.get("lights"))
    materials = _materials(top.get("materials"))
    objects = _objects(top.get("objects"), materials, base)

    overrides = {"width": width, "height": height, "ssaa": ssaa, "shading": shading,
                 "visibility": visibility, "cull": cull, "output": output, "seed": seed,
                 "spp": spp, "mode": mode, "max_depth": max_depth, "min_weight": min_weight,
                 "accel": accel, "shadows": shadows}
    cwd = os.getcwd()
    changes = {name: _RENDER_FIELDS[name](_V.python(value), "--" + name.replace("_", "-"), cwd)
               for name, value in overrides.items() if value is not None}
    if changes:
        render = replace(render, **changes)
    return schema.Scene(path=abs_path, render=render, camera=camera, lights=lights,
                        materials=materials, objects=objects, extras={})
