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

import contextvars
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

from ..animation import keyframes as kf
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
                  plain=node.style in (None, ""))   # libyaml: "", PyYAML: None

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


# libyaml's composer when PyYAML has it (about 10x faster on big scenes; the same nodes
# and marks), else the pure-Python one
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _parse(text: str, file: str) -> _V | None:
    """YAML text -> _V tree (None for an empty document); YAML errors become SceneError."""
    try:
        try:
            root = yaml.compose(text, Loader=_YAML_LOADER)
        except yaml.YAMLError:
            if _YAML_LOADER is yaml.SafeLoader:
                raise
            root = yaml.compose(text, Loader=yaml.SafeLoader)   # PyYAML's clearer messages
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
        return _shorten(repr(v.value))
    return _shorten(v.text)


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


_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _real(v: _V, key: str, rng: _Range = _ANY) -> float:
    if _is_track(v):
        return _track_value(v, key, lambda e, k: _real(e, k, rng), rng, scalar=True)
    want = f"a number {rng}".rstrip()
    x = _num(v)
    if x is None:
        _fail(v, key, f"expected {want}, got {_got(v)}{_bool_hint(v)}")
    if not math.isfinite(x):
        _fail(v, key, f"expected a finite number {rng}".rstrip() + f", got {_got(v)}")
    if abs(x) > _FLOAT32_MAX:         # the kernels' arrays are float32: it would be inf
        _fail(v, key, f"expected a number of magnitude at most {_FLOAT32_MAX:.4g} "
                      f"(float32), got {_got(v)}")
    if not rng.ok(x):
        _fail(v, key, f"expected {want}, got {_got(v)}")
    return x


def _vec(v: _V, key: str, n: int = 3, rng: _Range = _ANY) -> tuple[float, ...]:
    if _is_track(v):
        return tuple(_track_value(v, key, lambda e, k: _vec(e, k, n, rng), rng))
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


# ---------------------------------------------------------------- keyframe tracks

@dataclass
class _Clock:
    """The time a scene is evaluated at (seconds) and the span of every key seen."""

    time: float = 0.0
    first: float | None = None
    last: float | None = None

    def saw(self, t0: float, t1: float) -> None:
        self.first = t0 if self.first is None else min(self.first, t0)
        self.last = t1 if self.last is None else max(self.last, t1)


# Set by load_scene for the duration of one load (a context variable, so concurrent
# loads in threads do not share it).
_CLOCK: contextvars.ContextVar[_Clock] = contextvars.ContextVar("cgrender_scene_clock")
_TRACK_KEYS = ("keys", "interpolation")


def _clock() -> _Clock:
    c = _CLOCK.get(None)
    return c if c is not None else _Clock()


def _is_track(v: _V | None) -> bool:
    """A keyframe track is a mapping with a 'keys' entry where a value is expected."""
    return v is not None and v.kind == "map" and "keys" in v.value


def _track_keys(v: _V, key: str, parse: Callable[[_V, str], Any]) -> tuple[np.ndarray, list, str]:
    """Validate a track: (times (n,), parsed key values, interpolation); records its span."""
    f = _fields(v, key, _TRACK_KEYS, "a keyframe track")
    interp = (_choice(f["interpolation"], _join(key, "interpolation"), kf.INTERPOLATIONS)
              if "interpolation" in f else "linear")
    kv = f["keys"]
    kkey = _join(key, "keys")
    if kv.kind != "seq" or not kv.value:
        _fail(kv, kkey, f"expected a non-empty list of [time, value] keys, got {_got(kv)}")
    times: list[float] = []
    values = []
    for i, pair in enumerate(kv.value):
        pk = _join(kkey, i)
        if pair.kind != "seq" or len(pair.value) != 2:
            _fail(pair, pk, f"expected a key [time, value], got {_got(pair)}")
        tv, val = pair.value
        if _is_track(tv) or _is_track(val):
            _fail(pair, pk, "a key cannot hold a keyframe track")
        t = _real(tv, _join(pk, 0))
        if times and t <= times[-1]:
            _fail(tv, _join(pk, 0), f"key times must be strictly increasing, got {_fmt(t)} "
                                    f"after {_fmt(times[-1])}")
        times.append(t)
        values.append(parse(val, _join(pk, 1)))
    _clock().saw(times[0], times[-1])
    return np.array(times), values, interp


def _in_range(x: np.ndarray, rng: _Range, v: _V, key: str) -> np.ndarray:
    """Cubic tracks may overshoot their keys: clamp onto a closed bound, fail on an open one."""
    out = x.copy()
    for i, c in enumerate(x):
        if rng.ok(c):
            continue
        if rng.lo is not None and c < rng.lo and not rng.lo_open:
            out[i] = rng.lo
        elif rng.hi is not None and c > rng.hi and not rng.hi_open:
            out[i] = rng.hi
        else:
            _fail(v, key, f"at time {_fmt(_clock().time)} the cubic track overshoots to "
                          f"{c:g}, outside {rng}; use linear interpolation or more keys")
    return out


def _track_value(v: _V, key: str, parse, rng: _Range = _ANY, scalar: bool = False):
    """A scalar or vector track (each key checked by ``parse``) evaluated at the clock's time."""
    times, values, interp = _track_keys(v, key, parse)
    track = kf.Track(times, np.array(values, np.float64).reshape(len(values), -1), interp)
    x = _in_range(track(_clock().time), rng, v, key)
    return float(x[0]) if scalar else x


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
    "texture_filter": lambda v, k, base: _choice(v, k, schema.TEXTURE_FILTERS),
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


def _camera_from_file(v: _V, base: str) -> schema.Camera:
    """``camera: {from: model.gltf, camera: index or name}`` (geometry/gltf.py)."""
    from ..geometry.gltf import read_gltf_cameras

    f = _fields(v, "camera", ("from", "camera"), "a camera from a file")
    path = _existing_file(f["from"], "camera.from", base, "glTF file")
    cams = read_gltf_cameras(path, location=f["from"].loc)
    if not cams:
        _fail(f["from"], "camera.from", f"{path} has no camera (no node with a 'camera')")
    pick = 0
    if "camera" in f:
        c = f["camera"]
        if isinstance(c.value, str):
            names = [x["name"] for x in cams]
            if c.value not in names:
                _fail(c, "camera.camera", f"no camera named {c.value!r}"
                      f"{_suggest(c.value, names)}; cameras: {', '.join(names)}")
            pick = names.index(c.value)
        else:
            pick = _int(c, "camera.camera", 0, len(cams) - 1)
    cam = dict(cams[pick])
    cam.pop("name")
    if cam.get("far") is None:
        cam.pop("far", None)
    return schema.Camera(**cam, location=v.loc)


def _camera(v: _V | None, base: str | None = None) -> schema.Camera:
    key = "camera"
    if not _present(v):
        return schema.Camera()
    raw = _expect_map(v, key, "the camera")
    if "from" in raw:
        return _camera_from_file(v, base or os.getcwd())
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
    "area": ("type", "position", "u", "v", "intensity"),
}
_LIGHT_REQUIRED = {"ambient": (), "point": ("position",), "directional": ("direction",),
                   "area": ("position", "u", "v")}
_LIGHT_OWNERS = {"position": "point and area lights", "direction": "directional lights",
                 "u": "area lights", "v": "area lights"}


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
    if typ == "area":
        eu = _vec(f["u"], _join(key, "u"))
        ev = _vec(f["v"], _join(key, "v"))
        cx = (eu[1] * ev[2] - eu[2] * ev[1], eu[2] * ev[0] - eu[0] * ev[2],
              eu[0] * ev[1] - eu[1] * ev[0])
        if math.hypot(*cx) <= 1e-12 * max(math.hypot(*eu) * math.hypot(*ev), 1e-300):
            _fail(f["v"], _join(key, "v"), "u and v must be nonzero and not parallel "
                  "(they are the rectangle's edges)")
        values["u"] = eu
        values["v"] = ev
    return schema.Light(**values, location=v.loc)


def _lights_from_file(v: _V, key: str, base: str) -> list[schema.Light]:
    """``{from: model.gltf, intensity_scale: s}``: the file's KHR_lights_punctual lights."""
    import warnings as _warnings

    from ..geometry.gltf import read_gltf_lights

    f = _fields(v, key, ("from", "intensity_scale"), "lights from a file")
    path = _existing_file(f["from"], _join(key, "from"), base, "glTF file")
    scale = (_real(f["intensity_scale"], _join(key, "intensity_scale"), _NONNEG)
             if "intensity_scale" in f else 1.0)
    msgs: list[str] = []
    found = read_gltf_lights(path, msgs, location=f["from"].loc)
    for m in msgs:
        _warnings.warn(f"{v.loc}: {m}", stacklevel=2)
    if not found:
        _fail(f["from"], _join(key, "from"), f"{path} has no KHR_lights_punctual lights")
    out = []
    for d in found:
        d = dict(d)
        d.pop("name")
        d["intensity"] = tuple(scale * c for c in d["intensity"])
        out.append(schema.Light(**d, location=v.loc))
    return out


def _lights(v: _V | None, base: str | None = None) -> tuple[schema.Light, ...]:
    if not _present(v):
        return ()
    if v.kind != "seq":
        _fail(v, "lights", f"expected a list of lights, got {_got(v)}")
    out: list[schema.Light] = []
    for i, item in enumerate(v.value):
        if item.kind == "map" and "from" in item.value:
            out += _lights_from_file(item, f"lights[{i}]", base or os.getcwd())
        else:
            out.append(_light(item, f"lights[{i}]"))
    return tuple(out)


# ---------------------------------------------------------------- materials

_MATERIAL_KEYS = {
    "blinn_phong": ("type", "ka", "kd", "ks", "shininess", "reflectance", "transmission", "ior",
                    "bump", "normal_map", "displacement", "ke"),
}
_MATERIAL_FIELDS: dict[str, Callable[[_V, str], Any]] = {
    "ka": lambda v, k: _vec(v, k, 3, _NONNEG),
    "kd": lambda v, k: _vec(v, k, 3, _NONNEG),
    "ks": lambda v, k: _vec(v, k, 3, _NONNEG),
    "ke": lambda v, k: _vec(v, k, 3, _NONNEG),
    "shininess": lambda v, k: _real(v, k, _NONNEG),
    "reflectance": lambda v, k: _vec(v, k, 3, _UNIT),
    "transmission": lambda v, k: _vec(v, k, 3, _UNIT),
    "ior": lambda v, k: _real(v, k, _POS),
}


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
_IMAGE_KEYS = ("type", "texture", "filter", "wrap", "colorspace")
_MAX_TESSELLATE = 6
_MAX_ADAPTIVE_LEVELS = 12


def _texture_source(v: _V, key: str, base: str | None, colorspace: str,
                    extra=()) -> tuple[schema.Texture, dict[str, _V]]:
    """An image ``{texture: path, filter, wrap, colorspace}`` or a checker
    ``{type: checker, scale, colors, filter}`` (``texture`` may also hold the checker
    mapping); returns the texture and the fields of the slot's ``extra`` keys."""
    raw = _expect_map(v, key, "a texture")
    typ = _choice(raw["type"], _join(key, "type"), _TEXTURE_KINDS) if "type" in raw else "image"
    if typ == "checker":
        if "scale" in extra:
            _fail(v, key, "in a displacement the key 'scale' is the displacement scale: "
                          "write the checkerboard as texture: {type: checker, ...}")
        f = _fields(v, key, (*_CHECKER_KEYS, *extra), "a checker texture",
                    {"texture": "image textures", "wrap": "image textures",
                     "colorspace": "image textures"})
        values: dict[str, Any] = {"kind": "checker"}
        if "scale" in f:
            values["scale"] = _vec(f["scale"], _join(key, "scale"), 2, _POS)
        if "colors" in f:
            cv = f["colors"]
            if cv.kind != "seq" or len(cv.value) != 2:
                _fail(cv, _join(key, "colors"), f"expected 2 colours, got {_got(cv)}")
            values["colors"] = tuple(_vec(c, _join(_join(key, "colors"), i), 3, _NONNEG)
                                     for i, c in enumerate(cv.value))
    else:
        f = _fields(v, key, (*_IMAGE_KEYS, *extra), "an image texture",
                    {"scale": "checker textures", "colors": "checker textures"})
        _require(f, ("texture",), v, key, "an image texture")
        tv = f["texture"]
        if tv.kind == "map":
            inner, _ = _texture_source(tv, _join(key, "texture"), base, colorspace)
            for k in ("filter", "wrap", "colorspace"):
                if k in f:
                    _fail(f[k], _join(key, k), f"{k!r} goes inside the texture mapping")
            return inner, {k: f[k] for k in extra if k in f}
        path = _existing_file(tv, _join(key, "texture"), base or os.getcwd(), "texture file")
        values = {"kind": "image", "path": path, "colorspace": colorspace}
        if "wrap" in f:
            values["wrap"] = _choice(f["wrap"], _join(key, "wrap"), schema.TEXTURE_WRAPS)
        if "colorspace" in f:
            values["colorspace"] = _choice(f["colorspace"], _join(key, "colorspace"),
                                           schema.TEXTURE_COLORSPACES)
    if "filter" in f:
        values["filter"] = _choice(f["filter"], _join(key, "filter"), schema.TEXTURE_FILTERS)
    return schema.Texture(**values, location=v.loc), {k: f[k] for k in extra if k in f}


def _texture_slot(slot: str, v: _V, key: str, base: str | None) -> dict[str, Any]:
    """Material fields of one texture slot (kd, ks, bump, normal_map, displacement)."""
    extra, colorspace = _TEXTURE_SLOTS[slot]
    tex, f = _texture_source(v, key, base, colorspace, extra)
    if slot in ("kd", "ks"):
        return {slot + "_texture": tex}
    out: dict[str, Any] = {slot: tex}
    if "strength" in f:
        out["bump_strength"] = _real(f["strength"], _join(key, "strength"))
    if "scale" in f:
        out["displacement_scale"] = _real(f["scale"], _join(key, "scale"))
    if "tessellate" in f:
        tv, tk = f["tessellate"], _join(key, "tessellate")
        if tv.kind == "map":        # adaptive: {edge_pixels: k, max_levels: n}
            tf = _fields(tv, tk, ("edge_pixels", "max_levels"), "an adaptive tessellation")
            _require(tf, ("edge_pixels",), tv, tk, "an adaptive tessellation")
            px = _num(tf["edge_pixels"])
            if px is None or not math.isfinite(px) or px < 0.25:
                _fail(tf["edge_pixels"], _join(tk, "edge_pixels"),
                      f"expected a number >= 0.25 (pixels), got {_got(tf['edge_pixels'])}")
            out["displacement_edge_pixels"] = px
            if "max_levels" in tf:
                out["displacement_max_levels"] = _int(tf["max_levels"], _join(tk, "max_levels"),
                                                      1, _MAX_ADAPTIVE_LEVELS)
        else:
            out["displacement_tessellate"] = _int(tv, tk, 0, _MAX_TESSELLATE)
    return out


def _material(v: _V, key: str, name: str, base: str | None = None) -> schema.Material:
    raw = _expect_map(v, key, "a material")
    typ = _choice(raw["type"], _join(key, "type"), schema.MATERIAL_TYPES) if "type" in raw else "blinn_phong"
    f = _fields(v, key, _MATERIAL_KEYS[typ], "a material")
    values = {}
    for k, val in f.items():
        if k == "type":
            continue
        if k in _TEXTURE_SLOTS and (k not in _MATERIAL_FIELDS
                                    or (val.kind == "map" and not _is_track(val))):
            values.update(_texture_slot(k, val, _join(key, k), base))
        else:
            values[k] = _MATERIAL_FIELDS[k](val, _join(key, k))
    return schema.Material(name=name, type=typ, **values, location=v.loc)


def _materials(v: _V | None, base: str | None = None) -> dict[str, schema.Material]:
    if not _present(v):
        return {}
    if v.kind != "map":
        _fail(v, "materials", f"expected a mapping of material names to materials, got {_got(v)}")
    out = {}
    for name, (kloc, val) in v.value.items():
        key = _join("materials", name)
        if not name:
            raise SceneError("a material name cannot be empty", location=kloc, key="materials")
        out[name] = _material(val, key, name, base)
    return out


# ---------------------------------------------------------------- transforms

_TRANSFORM_KEYS = ("translate", "rotate", "scale", "matrix")
_ROTATE_KEYS = ("axis", "degrees", "euler", "order", "quaternion")
_EULER_ORDERS = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx")


def _scale(v: _V, key: str):
    if _is_track(v):
        times, values, interp = _track_keys(v, key, _scale)
        shapes = [isinstance(x, tuple) for x in values]
        if len(set(shapes)) > 1:
            i = shapes.index(not shapes[0])
            _fail(v.value["keys"][1].value[i], _join(key, f"keys[{i}]"),
                  "every key of a scale track must have the same shape (a number or 3 numbers)")
        x = kf.Track(times, np.array(values, np.float64).reshape(len(values), -1), interp)(_clock().time)
        x = _in_range(x, _POS, v, key)
        return tuple(float(c) for c in x) if shapes[0] else float(x[0])
    if v.kind == "seq":
        return _vec(v, key, 3, _POS)
    x = _num(v)
    if x is None or not math.isfinite(x) or x <= 0.0:
        _fail(v, key, f"expected a number > 0 or 3 numbers > 0, got {_got(v)}{_bool_hint(v)}")
    return x


def _rotation(v: _V, key: str) -> np.ndarray:
    if _is_track(v):
        # a whole rotation keyframed: interpolated as quaternions (slerp), see keyframes.py
        times, values, interp = _track_keys(v, key, _rotation)
        return kf.RotationTrack.from_matrices(times, values, interp).matrix(_clock().time)
    f = _fields(v, key, _ROTATE_KEYS, "a rotation")
    for name in ("axis", "euler"):
        val = f.get(name)
        if _is_track(val) or (val is not None and val.kind == "seq"
                              and any(_is_track(e) for e in val.value)):
            _fail(val, _join(key, name), f"{name!r} cannot be keyframed (that would interpolate "
                  "per component); keyframe the whole rotation, which is interpolated by slerp, "
                  "or keyframe 'degrees' about a fixed axis")
    if "quaternion" in f:
        if len(f) > 1:
            _fail(v, key, "a 'quaternion' rotation takes no other keys")
        q = np.array(_vec(f["quaternion"], _join(key, "quaternion"), 4))
        n = float(np.linalg.norm(q))
        if n == 0.0 or not math.isfinite(n):
            _fail(f["quaternion"], _join(key, "quaternion"), "the quaternion must be nonzero")
        w, x, y, z = q / n
        m = np.eye(4)
        m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
        return m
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
    _fail(v, key, "a rotation needs 'axis' and 'degrees', or 'euler' (and optionally 'order'), "
                  "or 'quaternion' [w, x, y, z]")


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


def _object_material(v: _V | None, key: str, i: int, named: dict[str, schema.Material],
                     base: str | None = None) -> schema.Material:
    if v is None:
        return named["default"]
    if v.kind == "map":
        return _material(v, key, f"objects[{i}].material", base)
    if v.kind == "scalar" and isinstance(v.value, str):
        if v.value in named:
            return named[v.value]
        _fail(v, key, f"unknown material {v.value!r}{_suggest(v.value, named)}; "
                      f"defined materials: {', '.join(named)}")
    _fail(v, key, f"expected a material name or a material mapping, got {_got(v)}")


_SUBDIVIDE_KEYS = ("scheme", "levels", "creases", "corners", "holes", "boundary",
                   "crease_method", "smooth_triangles")


def _sharpness(v: _V, key: str) -> float:
    """A sharpness: a number >= 0; 10 or more (or .inf) is infinitely sharp."""
    x = _num(v)
    if x is None or math.isnan(x) or x < 0:
        _fail(v, key, f"expected a sharpness, a number >= 0 (10 or more is infinitely "
                      f"sharp), got {_got(v)}{_bool_hint(v)}")
    return min(x, 10.0)


def _index(v: _V, key: str) -> int:
    x = v.value if v.kind == "scalar" else None
    if not isinstance(x, int) or isinstance(x, bool) or x < 0:
        _fail(v, key, f"expected an index >= 0, got {_got(v)}{_bool_hint(v)}")
    return x


def _index_rows(v: _V, key: str, n_idx: int, what: str) -> tuple:
    """A list of [index, ..., sharpness] rows (n_idx indices then one sharpness)."""
    if v.kind != "seq":
        _fail(v, key, f"expected a list of {what}, got {_got(v)}")
    rows = []
    for i, row in enumerate(v.value):
        k = _join(key, i)
        if row.kind != "seq" or len(row.value) != n_idx + 1:
            _fail(row, k, f"expected {n_idx + 1} numbers {what.split(' ', 1)[1]}, got {_got(row)}")
        idx = [_index(e, _join(k, j)) for j, e in enumerate(row.value[:n_idx])]
        if n_idx == 2 and idx[0] == idx[1]:
            _fail(row, k, f"a crease joins two different vertices, got {idx[0]} twice")
        rows.append((*idx, _sharpness(row.value[n_idx], _join(k, n_idx))))
    return tuple(rows)


def _subdivision(v: _V, key: str) -> schema.Subdivision:
    """``subdivide: {scheme, levels, creases, corners, holes, boundary, crease_method,
    smooth_triangles}`` (levels default 1; tags: docs/scene-format.md)."""
    f = _fields(v, key, _SUBDIVIDE_KEYS, "a subdivision")
    _require(f, ("scheme",), v, key, "a subdivision")
    scheme = _choice(f["scheme"], _join(key, "scheme"), schema.SUBDIVISION_SCHEMES)
    levels = (_int(f["levels"], _join(key, "levels"), 0, schema.SUBDIVISION_MAX_LEVELS)
              if "levels" in f else 1)
    tags = {}
    if "creases" in f:
        tags["creases"] = _index_rows(f["creases"], _join(key, "creases"), 2,
                                      "creases [a, b, sharpness]")
    if "corners" in f:
        tags["corners"] = _index_rows(f["corners"], _join(key, "corners"), 1,
                                      "corners [vertex, sharpness]")
    if "holes" in f:
        hv = f["holes"]
        if hv.kind != "seq":
            _fail(hv, _join(key, "holes"), f"expected a list of face indices, got {_got(hv)}")
        tags["holes"] = tuple(_index(e, _join(key, f"holes[{i}]")) for i, e in enumerate(hv.value))
    if "boundary" in f:
        tags["boundary"] = _choice(f["boundary"], _join(key, "boundary"),
                                   schema.SUBDIVISION_BOUNDARIES)
    if "crease_method" in f:
        tags["crease_method"] = _choice(f["crease_method"], _join(key, "crease_method"),
                                        schema.SUBDIVISION_CREASE_METHODS)
    if "smooth_triangles" in f:
        if scheme != "catmull-clark":
            _fail(f["smooth_triangles"], _join(key, "smooth_triangles"),
                  "smooth_triangles applies to catmull-clark subdivision only")
        tags["smooth_triangles"] = _bool(f["smooth_triangles"], _join(key, "smooth_triangles"))
    return schema.Subdivision(scheme=scheme, levels=levels, location=v.loc, **tags)


def _subdivide_kw(f: dict, key: str) -> dict:
    return {"subdivide": _subdivision(f["subdivide"], _join(key, "subdivide"))} if "subdivide" in f else {}


_GLTF_SUFFIXES = (".gltf", ".glb")
_PLAYBACK_KEYS = ("clip", "wrap", "start")
_BLEND_SHAPE_KEYS = ("target", "weight")


def _gltf_asset(path: Path, v: _V, key: str):
    from ..animation import gltf_animation
    from ..errors import CgrenderError

    try:
        return gltf_animation.load(path)
    except CgrenderError as e:
        _fail(v, key, str(e))


def _playback(v: _V, key: str, path: Path) -> schema.ClipPlayback:
    """``animation: {clip, wrap, start}`` of a glTF mesh object; records the clip's span."""
    if path.suffix.lower() not in _GLTF_SUFFIXES:
        _fail(v, key, f"'animation' plays a glTF file's clips; {path.name} is not .gltf / .glb")
    f = _fields(v, key, _PLAYBACK_KEYS, "a glTF clip playback")
    asset = _gltf_asset(path, v, key)
    names = [c.name for c in asset.clips]
    clip = None
    if "clip" in f:
        clip = _string(f["clip"], _join(key, "clip"))
        if clip not in names:
            _fail(f["clip"], _join(key, "clip"), f"{path.name} has no animation {clip!r}"
                  f"{_suggest(clip, names)}; clips: {', '.join(names) or '(none)'}")
    elif names:
        clip = names[0]
    wrap = _choice(f["wrap"], _join(key, "wrap"), ("clamp", "loop")) if "wrap" in f else "clamp"
    start = _real(f["start"], _join(key, "start")) if "start" in f else 0.0
    if clip is not None:
        _clock().saw(start, start + asset.clip(clip).duration)
    return schema.ClipPlayback(clip=clip, wrap=wrap, start=start, time=_clock().time, location=v.loc)


def _blend_shapes(v: _V, key: str, path: Path, base: str) -> tuple:
    """``blend_shapes: {name: weight | {target: file, weight: w}}``; weights may be tracks."""
    entries = _expect_map(v, key, "a mapping of blend shape names to weights")
    gltf = path.suffix.lower() in _GLTF_SUFFIXES
    names = _gltf_asset(path, v, key).target_names() if gltf else []
    out = []
    for name, ev in entries.items():
        k = _join(key, name)
        target = None
        if ev.kind == "map" and not _is_track(ev):
            f = _fields(ev, k, _BLEND_SHAPE_KEYS, "a blend shape")
            _require(f, ("weight",), ev, k, "a blend shape")
            wv = f["weight"]
            if "target" in f:
                if gltf:
                    _fail(f["target"], _join(k, "target"), "a glTF mesh's blend shapes are its own "
                          "morph targets (by name); 'target' files are for OBJ / PLY / STL bases")
                target = _path(f["target"], _join(k, "target"), base)
                if not target.is_file():
                    _fail(f["target"], _join(k, "target"), f"blend shape target not found: {target}")
            wk = _join(k, "weight")
        else:
            wv, wk = ev, k
        if target is None and name not in names:
            if gltf:
                _fail(ev, k, f"{path.name} has no morph target {name!r}{_suggest(name, names)}; "
                             f"targets: {', '.join(names) or '(none)'} (or give a 'target' file)")
            _fail(ev, k, f"blend shape {name!r} needs a 'target' mesh file with the base's topology")
        out.append(schema.BlendShape(name=name, weight=_real(wv, wk), target=target, location=ev.loc))
    return tuple(out)


def _mesh_object(v: _V, key: str, raw: dict, base: str) -> tuple[dict, dict]:
    """``mesh: path`` objects: (fields, IR keyword arguments)."""
    f = _fields(v, key, ("mesh", "subdivide", "animation", "blend_shapes", "materials_override",
                         *_OBJECT_COMMON),
                "a mesh object", _param_owners(None))
    path = _existing_file(f["mesh"], _join(key, "mesh"), base, "mesh file")
    kw: dict[str, Any] = {}
    for k in ("animation", "blend_shapes"):
        if k in f and "subdivide" in f:
            _fail(f[k], _join(key, k), f"'{k}' cannot be combined with 'subdivide'")
    if "animation" in f:
        kw["animation"] = _playback(f["animation"], _join(key, "animation"), path)
    if "blend_shapes" in f:
        kw["blend_shapes"] = _blend_shapes(f["blend_shapes"], _join(key, "blend_shapes"), path, base)
    return f, {"kind": schema.MeshObject, "path": path, **_subdivide_kw(f, key), **kw}


def _primitive_object(v: _V, key: str, raw: dict, base: str) -> tuple[dict, dict]:
    """``primitive: sphere|box|plane|cylinder`` objects with their parameters."""
    prim = _choice(raw["primitive"], _join(key, "primitive"), schema.PRIMITIVES)
    params = _PRIMITIVE_PARAMS[prim]
    f = _fields(v, key, ("primitive", "subdivide", *_OBJECT_COMMON, *params),
                f"{_a(prim)} primitive", _param_owners(prim))
    values = {p: check(f[p], _join(key, p)) if p in f else default
              for p, (check, default) in params.items()}
    return f, {"kind": schema.PrimitiveObject, "primitive": prim, "params": values,
               **_subdivide_kw(f, key)}


_MAX_CONTROL_POINTS = 64      # per segment / per grid side (degree 63)
_CURVE_KEYS = ("curve", "radius", "segments", "samples", "caps", "show_control_polygon",
               "control_radius", "control_color", "show_joints", "joint_radius",
               "continuity_tolerance")


def _control_points(v: _V, key: str, dims: tuple[int, ...], what: str) -> np.ndarray:
    """A list of 2..64 points of len(dims[0]) numbers each; dims = (d,) once known."""
    if v.kind != "seq" or not 2 <= len(v.value) <= _MAX_CONTROL_POINTS:
        _fail(v, key, f"expected {what}: a list of 2 to {_MAX_CONTROL_POINTS} control points, "
                      f"got {_got(v)}")
    pts = []
    for i, p in enumerate(v.value):
        pk = _join(key, i)
        if p.kind != "seq" or len(p.value) not in dims:
            want = " or ".join(str(d) for d in dims)
            _fail(p, pk, f"expected a control point of {want} numbers, got {_got(p)}")
        pts.append(_vec(p, pk, len(p.value)))
        dims = (len(p.value),)
    return np.array(pts, dtype=np.float64)


def _curve_object(v: _V, key: str, raw: dict, base: str) -> tuple[dict, dict]:
    """``curve:`` objects: one Bezier segment (a list of points) or a chain (a list of them)."""
    f = _fields(v, key, (*_CURVE_KEYS, *_OBJECT_COMMON), "a curve object")
    cv, ck = f["curve"], _join(key, "curve")
    if cv.kind != "seq" or not cv.value:
        _fail(cv, ck, f"expected a list of control points or a list of segments, got {_got(cv)}")
    chain = all(e.kind == "seq" and e.value and e.value[0].kind == "seq" for e in cv.value)
    dims: tuple[int, ...] = (2, 3)
    segs = []
    for i, sv in enumerate(cv.value if chain else [cv]):
        pts = _control_points(sv, _join(ck, i) if chain else ck, dims,
                              "a segment" if chain else "a curve")
        dims = (pts.shape[1],)
        if pts.shape[1] == 2:
            pts = np.concatenate([pts, np.zeros((pts.shape[0], 1))], axis=1)
        pts.flags.writeable = False
        segs.append(pts)
    if len(segs) > 4096:
        _fail(cv, ck, f"at most 4096 segments, got {len(segs)}")
    g = lambda name, check, default: check(f[name], _join(key, name)) if name in f else default
    radius = g("radius", lambda x, k: _real(x, k, _POS), 0.05)
    show_cp = g("show_control_polygon", _bool, False)
    show_j = g("show_joints", _bool, False)
    control_radius = g("control_radius", lambda x, k: _real(x, k, _POS), radius / 3.0)
    joint_radius = g("joint_radius", lambda x, k: _real(x, k, _POS), 2.5 * radius)
    color = g("control_color", lambda x, k: _vec(x, k, 3, _NONNEG), schema.CURVE_CONTROL_COLOR)

    def mat(name, c):
        return schema.Material(name=name, ka=tuple(c), kd=tuple(c), ks=(0.25, 0.25, 0.25),
                               shininess=48.0)

    parts = (mat(f"{key}.control_polygon", color),
             *(mat(f"{key}.joint:{c}", schema.CURVE_JOINT_COLORS[c]) for c in ("C1", "G1", "C0", "none")))
    return f, {"kind": schema.CurveObject, "segments": tuple(segs), "radius": radius,
               "sides": g("segments", lambda x, k: _int(x, k, 3, 1024), 16),
               "samples": g("samples", lambda x, k: _int(x, k, 1, 4096), 32),
               "caps": g("caps", _bool, True),
               "control_radius": control_radius if show_cp else None,
               "joint_radius": joint_radius if show_j else None,
               "tolerance": g("continuity_tolerance", lambda x, k: _real(x, k, _Range(0.0, 1.0, True)), 1e-6),
               "part_materials": parts}


def _patches_object(v: _V, key: str, raw: dict, base: str) -> tuple[dict, dict]:
    """``patches:`` objects: a patch file path, or a list of inline control grids."""
    f = _fields(v, key, ("patches", "resolution", *_OBJECT_COMMON), "a patches object")
    pv, pk = f["patches"], _join(key, "patches")
    path, grids = None, []
    if pv.kind == "scalar":
        path = _existing_file(pv, pk, base, "patch file")
    elif pv.kind == "seq" and pv.value:
        for i, gv in enumerate(pv.value):
            gk = _join(pk, i)
            if gv.kind != "seq" or not 2 <= len(gv.value) <= _MAX_CONTROL_POINTS:
                _fail(gv, gk, f"expected a control grid: a list of 2 to {_MAX_CONTROL_POINTS} rows "
                              f"of control points, got {_got(gv)}")
            rows = [_control_points(r, _join(gk, j), (3,), "a row of a control grid")
                    for j, r in enumerate(gv.value)]
            for j, r in enumerate(rows):
                if r.shape[0] != rows[0].shape[0]:
                    _fail(gv.value[j], _join(gk, j), f"every row of a control grid needs the same "
                                                     f"number of points: row 0 has {rows[0].shape[0]}, "
                                                     f"this row {r.shape[0]}")
            grid = np.stack(rows)
            grid.flags.writeable = False
            grids.append(grid)
    else:
        _fail(pv, pk, f"expected a patch file path or a list of control grids, got {_got(pv)}")
    res = _int(f["resolution"], _join(key, "resolution"), 1, 256) if "resolution" in f else 16
    return f, {"kind": schema.PatchObject, "path": path, "grids": tuple(grids), "resolution": res}


# ---------------------------------------------------------------- skeletons

_SKELETON_KEYS = ("motion", "scale", "root_motion", "loop", "joints", "poses", "pose", "ik",
                  "aim", "bone_radius", "joint_radius")
_JOINT_KEYS = ("name", "parent", "offset", "rotation", "order", "limits", "swing", "twist", "twist_axis")
_IK_KEYS = ("name", "end", "chain", "target", "solver")
_AIM_KEYS = ("joint", "target", "axis")
_SKIN_KEYS = ("skeleton", "mesh", "primitive", "method", "weights", "influences", "bind")
_SKIN_METHODS = ("lbs", "dqs")


def _list_of_maps(v: _V, key: str, what: str) -> list[_V]:
    if v.kind == "map":           # a single entry may be written without the list
        return [v]
    if v.kind != "seq":
        _fail(v, key, f"expected a list of {what}, got {_got(v)}")
    return list(v.value)


def _limits(v: _V, key: str) -> tuple:
    if v.kind != "seq" or len(v.value) != 3:
        _fail(v, key, f"expected 3 [lo, hi] ranges in degrees (one per Euler angle), got {_got(v)}")
    out = []
    for i, r in enumerate(v.value):
        lo, hi = _vec(r, _join(key, i), 2)
        if hi < lo:
            _fail(r, _join(key, i), f"the upper limit ({_fmt(hi)}) is below the lower ({_fmt(lo)})")
        out.append((lo, hi))
    return tuple(out)


def _swing_twist(jf: dict, key: str) -> tuple | None:
    """A joint's ``swing`` (cone half-angle, degrees in [0, 180]), ``twist`` ([lo, hi]
    degrees within [-180, 180]) and ``twist_axis`` (nonzero vector) -> Joint.swing_twist."""
    if not any(k in jf for k in ("swing", "twist", "twist_axis")):
        return None
    if "swing" not in jf and "twist" not in jf:
        _fail(jf["twist_axis"], _join(key, "twist_axis"), "'twist_axis' needs 'swing' or 'twist'")
    cone = _real(jf["swing"], _join(key, "swing"), _Range(lo=0.0, hi=180.0)) if "swing" in jf else None
    tw = None
    if "twist" in jf:
        lo, hi = _vec(jf["twist"], _join(key, "twist"), 2, _Range(lo=-180.0, hi=180.0))
        if hi < lo:
            _fail(jf["twist"], _join(key, "twist"), f"the upper twist limit ({_fmt(hi)}) is below the lower ({_fmt(lo)})")
        tw = (lo, hi)
    axis = None
    if "twist_axis" in jf:
        axis = _vec(jf["twist_axis"], _join(key, "twist_axis"))
        if not any(axis):
            _fail(jf["twist_axis"], _join(key, "twist_axis"), "the twist axis must be nonzero")
    return (cone, tw, axis)


def _motion_joints(path: Path, v: _V, key: str) -> list[str]:
    """Joint names of a BVH file (read now so joint names in the scene can be checked);
    also records the motion's span in the scene's time range."""
    from ..animation import rig
    from ..errors import CgrenderError

    try:
        m = rig.motion(path)
    except CgrenderError as e:       # MocapError: the BVH file's own line and message
        _fail(v, key, f"cannot read motion file: {e}")
    _clock().saw(0.0, float(m.duration))
    return list(m.joint_names)


def _skeleton_spec(v: _V, key: str, base: str) -> dict:
    """The skeleton mapping -> SkeletonObject keyword arguments (without the common keys)."""
    f = _fields(v, key, _SKELETON_KEYS, "a skeleton")
    kw: dict[str, Any] = {"time": _clock().time}
    if ("motion" in f) == ("joints" in f):
        _fail(v, key, "a skeleton needs exactly one of 'motion' (a BVH file) or 'joints'")
    if "motion" in f:
        path = _existing_file(f["motion"], _join(key, "motion"), base, "motion file")
        names = _motion_joints(path, f["motion"], _join(key, "motion"))
        kw["motion"] = path
        if "scale" in f:
            kw["motion_scale"] = _real(f["scale"], _join(key, "scale"), _POS)
        if "root_motion" in f:
            kw["root_motion"] = _choice(f["root_motion"], _join(key, "root_motion"),
                                        ("keep", "remove_horizontal", "remove"))
        if "loop" in f:
            kw["loop"] = _bool(f["loop"], _join(key, "loop"))
    else:
        for k in ("scale", "root_motion", "loop"):
            if k in f:
                _fail(f[k], _join(key, k), f"{k!r} is only for skeletons with a 'motion' file")
        joints = []
        names = []
        jkey = _join(key, "joints")
        items = _list_of_maps(f["joints"], jkey, "joints")
        if not items:
            _fail(f["joints"], jkey, "a skeleton needs at least one joint")
        for i, jv in enumerate(items):
            k = _join(jkey, i)
            jf = _fields(jv, k, _JOINT_KEYS, "a joint")
            _require(jf, ("name",), jv, k, "a joint")
            name = _string(jf["name"], _join(k, "name"))
            if name in names:
                _fail(jf["name"], _join(k, "name"), f"duplicate joint name {name!r}")
            parent = None
            if "parent" in jf:
                parent = _string(jf["parent"], _join(k, "parent"))
                if parent not in names:
                    _fail(jf["parent"], _join(k, "parent"), f"unknown parent {parent!r}"
                          f"{_suggest(parent, names)}; a parent must be listed before its children")
            elif i > 0:
                _fail(jv, _join(k, "parent"), "missing required key 'parent' (only the first "
                                              "joint is a root)")
            joints.append(schema.Joint(
                name=name, parent=parent,
                offset=_vec(jf["offset"], _join(k, "offset")) if "offset" in jf else (0.0, 0.0, 0.0),
                rotation=_rotation(jf["rotation"], _join(k, "rotation")) if "rotation" in jf else np.eye(4),
                order=_choice(jf["order"], _join(k, "order"), _EULER_ORDERS) if "order" in jf else "xyz",
                limits=_limits(jf["limits"], _join(k, "limits")) if "limits" in jf else None,
                swing_twist=_swing_twist(jf, k),
                location=jv.loc))
            names.append(name)
        kw["joints"] = tuple(joints)

    def joint_name(jv: _V, k: str) -> str:
        n = _string(jv, k)
        if n not in names:
            _fail(jv, k, f"unknown joint {n!r}{_suggest(n, names)}")
        return n

    library: dict[str, dict] = {}
    if "poses" in f:
        pkey = _join(key, "poses")
        if f["poses"].kind != "map":
            _fail(f["poses"], pkey, f"expected a mapping of pose names to poses, got {_got(f['poses'])}")
        for pname, (_, pv) in f["poses"].value.items():
            k = _join(pkey, pname)
            entries = _expect_map(pv, k, "a pose (joint name -> rotation)")
            for jn, (jloc, _) in pv.value.items():
                if jn not in names:
                    raise SceneError(f"unknown joint {jn!r}{_suggest(jn, names)}", location=jloc,
                                     key=_join(k, jn))
            library[pname] = {jn: _rotation(rv, _join(k, jn)) for jn, rv in entries.items()}
    if "pose" in f:
        pk = _join(key, "pose")
        # a library entry's name (weight 1), or {name: weight} with keyframeable weights
        if f["pose"].kind == "map" and not _is_track(f["pose"]):
            chosen = [(pname, pv, _join(pk, pname)) for pname, pv in _expect_map(f["pose"], pk, "pose weights").items()]
        else:
            chosen = [(_string(f["pose"], pk), None, pk)]
        blend = []
        for pname, pv, k in chosen:
            if pname not in library:
                _fail(pv or f["pose"], k, f"unknown pose {pname!r}{_suggest(pname, library)}; "
                                          f"poses: {', '.join(library) or '(none defined)'}")
            blend.append((1.0 if pv is None else _real(pv, k, _NONNEG), library[pname]))
        kw["pose_weights"] = tuple(blend)
    depth = {}
    if "joints" in kw:
        for jt in kw["joints"]:
            depth[jt.name] = 0 if jt.parent is None else depth[jt.parent] + 1
    if "ik" in f:
        handles = []
        ikey = _join(key, "ik")
        for i, hv in enumerate(_list_of_maps(f["ik"], ikey, "IK handles")):
            k = _join(ikey, i)
            hf = _fields(hv, k, _IK_KEYS, "an IK handle")
            _require(hf, ("end", "target"), hv, k, "an IK handle")
            end = joint_name(hf["end"], _join(k, "end"))
            chain = _int(hf["chain"], _join(k, "chain"), 1, 1000) if "chain" in hf else 2
            if depth and chain > depth[end]:
                _fail(hf.get("chain", hv), _join(k, "chain"), f"joint {end!r} has only "
                      f"{depth[end]} ancestors, so the chain cannot be {chain} joints long")
            solver = _choice(hf["solver"], _join(k, "solver"), ("ccd", "dls", "fabrik")) \
                if "solver" in hf else "dls"
            name = _string(hf["name"], _join(k, "name")) if "name" in hf else end
            handles.append(schema.IKHandle(name=name, end=end, chain=chain,
                                           target=_vec(hf["target"], _join(k, "target")),
                                           solver=solver, location=hv.loc))
        kw["ik"] = tuple(handles)
    if "aim" in f:
        aims = []
        akey = _join(key, "aim")
        for i, av in enumerate(_list_of_maps(f["aim"], akey, "aim constraints")):
            k = _join(akey, i)
            af = _fields(av, k, _AIM_KEYS, "an aim constraint")
            _require(af, ("joint", "target"), av, k, "an aim constraint")
            axis = _vec(af["axis"], _join(k, "axis")) if "axis" in af else (0.0, 0.0, 1.0)
            if not any(axis):
                _fail(af["axis"], _join(k, "axis"), "the aim axis must be nonzero")
            aims.append(schema.AimConstraint(joint=joint_name(af["joint"], _join(k, "joint")),
                                             target=_vec(af["target"], _join(k, "target")),
                                             axis=axis, location=av.loc))
        kw["aim"] = tuple(aims)
    if "bone_radius" in f:
        kw["bone_radius"] = _real(f["bone_radius"], _join(key, "bone_radius"), _POS)
    if "joint_radius" in f:
        kw["joint_radius"] = _real(f["joint_radius"], _join(key, "joint_radius"), _POS)
    else:
        kw["joint_radius"] = 1.6 * kw.get("bone_radius", 0.05)
    return kw


def _skeleton_object(v: _V, key: str, raw: dict, base: str) -> tuple[dict, dict]:
    """``skeleton: {...}`` objects: a stick figure of a posed skeleton."""
    f = _fields(v, key, ("skeleton", *_OBJECT_COMMON), "a skeleton object")
    return f, {"kind": schema.SkeletonObject,
               **_skeleton_spec(f["skeleton"], _join(key, "skeleton"), base)}


def _skin_object(v: _V, key: str, raw: dict, base: str) -> tuple[dict, dict]:
    """``skin: {skeleton: {...}, mesh|primitive: ..., method, weights}`` objects."""
    f = _fields(v, key, ("skin", *_OBJECT_COMMON), "a skinned object")
    skey = _join(key, "skin")
    sraw = _expect_map(f["skin"], skey, "a skin")
    prim = _choice(sraw["primitive"], _join(skey, "primitive"), schema.PRIMITIVES) \
        if "primitive" in sraw else None
    params = _PRIMITIVE_PARAMS.get(prim, {})
    sf = _fields(f["skin"], skey, (*_SKIN_KEYS, *params), "a skin", _param_owners(prim))
    _require(sf, ("skeleton",), f["skin"], skey, "a skin")
    if ("mesh" in sf) == (prim is not None):
        _fail(f["skin"], skey, "a skin needs exactly one of 'mesh' (a file) or 'primitive'")
    kw: dict[str, Any] = {"kind": schema.SkinnedObject}
    spec = _skeleton_spec(sf["skeleton"], _join(skey, "skeleton"), base)
    kw["skeleton"] = schema.SkeletonObject(material=schema.Material(name="skeleton"),
                                           transform=np.eye(4), **spec,
                                           location=sf["skeleton"].loc)
    if "mesh" in sf:
        path = _existing_file(sf["mesh"], _join(skey, "mesh"), base, "mesh file")
        kw["path"] = path
    else:
        kw["primitive"] = prim
        kw["params"] = {p: check(sf[p], _join(skey, p)) if p in sf else default
                        for p, (check, default) in params.items()}
    if "method" in sf:
        kw["method"] = _choice(sf["method"], _join(skey, "method"), _SKIN_METHODS)
    if "influences" in sf:
        kw["influences"] = _int(sf["influences"], _join(skey, "influences"), 1, 8)
    if "bind" in sf:
        kw["bind"] = _transform(sf["bind"], _join(skey, "bind"))
    if "weights" in sf:
        wv = sf["weights"]
        wk = _join(skey, "weights")
        if wv.kind == "scalar" and wv.value == "auto":
            pass
        elif wv.kind == "map":
            names = ([j.name for j in spec["joints"]] if "joints" in spec
                     else _motion_joints(spec["motion"], sf["skeleton"], skey))
            weights = {}
            for jn, (jloc, wl) in wv.value.items():
                if jn not in names:
                    raise SceneError(f"unknown joint {jn!r}{_suggest(jn, names)}",
                                     location=jloc, key=_join(wk, jn))
                if wl.kind != "seq" or not wl.value:
                    _fail(wl, _join(wk, jn), f"expected a list of per-vertex weights, got {_got(wl)}")
                weights[jn] = tuple(_real(e, _join(_join(wk, jn), i), _NONNEG)
                                    for i, e in enumerate(wl.value))
            kw["weights"] = weights
        else:
            _fail(wv, wk, f"expected 'auto' or a mapping of joint names to per-vertex "
                          f"weights, got {_got(wv)}")
    return f, kw


# ---------------------------------------------------------------- implicit surfaces, point clouds

# SDF parameters: name -> (check(value, key), default); defaults in docs/scene-format.md.
_SDF_PARAMS: dict[str, dict[str, _Param]] = {
    "sphere": {"radius": (lambda v, k: _real(v, k, _POS), 1.0)},
    "box": {"size": (lambda v, k: _vec(v, k, 3, _POS), (1.0, 1.0, 1.0))},
    "rounded_box": {"size": (lambda v, k: _vec(v, k, 3, _POS), (1.0, 1.0, 1.0)),
                    "radius": (lambda v, k: _real(v, k, _POS), 0.1)},
    "torus": {"major": (lambda v, k: _real(v, k, _POS), 1.0),
              "minor": (lambda v, k: _real(v, k, _POS), 0.25)},
    "plane": {"normal": (lambda v, k: _vec(v, k), (0.0, 1.0, 0.0)),
              "offset": (lambda v, k: _real(v, k), 0.0)},
    "capsule": {"a": (lambda v, k: _vec(v, k), (0.0, -0.5, 0.0)),
                "b": (lambda v, k: _vec(v, k), (0.0, 0.5, 0.0)),
                "radius": (lambda v, k: _real(v, k, _POS), 0.25)},
    "cylinder": {"radius": (lambda v, k: _real(v, k, _POS), 0.5),
                 "height": (lambda v, k: _real(v, k, _POS), 1.0)},
}
_CSG_KINDS = ("union", "intersection", "difference", "smooth_union")
_IMPLICIT_NODE_KINDS = (*_SDF_PARAMS, *_CSG_KINDS, "expression", "grid")
_IMPLICIT_NODE_EXTRA = {"smooth_union": ("k",), "expression": ("lipschitz",), "grid": ("bounds",)}
_MAX_IMPLICIT_DEPTH = 64


def _box_bounds(v: _V, key: str) -> tuple:
    """``[[lo x, y, z], [hi x, y, z]]`` with lo < hi on every axis."""
    if v.kind != "seq" or len(v.value) != 2:
        _fail(v, key, f"expected [[lo x, y, z], [hi x, y, z]], got {_got(v)}")
    lo = _vec(v.value[0], _join(key, 0))
    hi = _vec(v.value[1], _join(key, 1))
    if not all(h > l for l, h in zip(lo, hi)):
        _fail(v, key, "bounds need lo < hi on every axis")
    return lo, hi


def _expression_node(v: _V, key: str, lipschitz: float):
    from ..geometry import implicit as imp
    text = _string(v, key, "an expression string")
    try:
        return imp.Expression(text, lipschitz)
    except imp.ImplicitError as e:
        loc = v.loc
        if loc is not None and e.column is not None and "\n" not in v.text:
            loc = Location(loc.file, loc.line, loc.col + (0 if v.plain else 1) + e.column - 1)
        raise SceneError(f"invalid expression: {e.message}", location=loc, key=key) from None


_MAX_IMPLICIT_NODES = 10_000     # nodes of the tree with every YAML alias expanded


def _implicit_node(v: _V, key: str, base: str, depth: int = 0, memo: dict | None = None):
    """One node of an implicit tree (kinds: _IMPLICIT_NODE_KINDS) -> geometry.implicit node.

    A YAML alias (``*c0``) is one _V object used several times: ``memo`` (id -> (node,
    expanded node count)) builds it once.  The field program still holds every use, so
    the expanded count is bounded (an "alias bomb" of nested 8-way unions grows as 8^d).
    """
    memo = {} if memo is None else memo
    hit = memo.get(id(v))
    if hit is not None:
        return hit[0]
    node = _implicit_node_build(v, key, base, depth, memo)
    count = 1
    if v.kind == "map":
        for kind in _CSG_KINDS:
            c = v.value.get(kind, (None, None))[1]
            if c is not None and c.kind == "seq":
                count += sum(memo[id(x)][1] for x in c.value if id(x) in memo)
    if count > _MAX_IMPLICIT_NODES:
        _fail(v, key, f"implicit tree has {count} nodes with its YAML aliases expanded; "
                      f"at most {_MAX_IMPLICIT_NODES}")
    memo[id(v)] = (node, count)
    return node


def _implicit_node_build(v: _V, key: str, base: str, depth: int, memo: dict):
    from ..geometry import implicit as imp
    if depth > _MAX_IMPLICIT_DEPTH:
        _fail(v, key, f"implicit tree nested deeper than {_MAX_IMPLICIT_DEPTH} levels")
    if v.kind == "scalar" and isinstance(v.value, str):
        return _expression_node(v, key, 2.0)          # shorthand for {expression: ...}
    raw = _expect_map(v, key, "an implicit node")
    kinds = [k for k in _IMPLICIT_NODE_KINDS if k in raw]
    if len(kinds) != 1:
        got = "none of them" if not kinds else "several: " + ", ".join(kinds)
        _fail(v, key, f"an implicit node needs exactly one kind key, got {got} "
                      f"(kinds: {', '.join(_IMPLICIT_NODE_KINDS)})")
    kind = kinds[0]
    f = _fields(v, key, (kind, "transform", *_IMPLICIT_NODE_EXTRA.get(kind, ())),
                f"{_a(kind)} node")
    kkey = _join(key, kind)
    val = f[kind]
    if kind in _SDF_PARAMS:
        spec = _SDF_PARAMS[kind]
        pf = {} if (val.kind == "scalar" and val.value is None) else _fields(
            val, kkey, spec, f"{_a(kind)} node's parameters")
        p = {n: check(pf[n], _join(kkey, n)) if n in pf else default
             for n, (check, default) in spec.items()}
        if kind == "sphere":
            node = imp.Sphere(p["radius"])
        elif kind == "box":
            node = imp.Box(p["size"])
        elif kind == "rounded_box":
            if p["radius"] > 0.5 * min(p["size"]):
                _fail(pf.get("radius", val), _join(kkey, "radius"),
                      f"the edge radius must be <= half the smallest size "
                      f"({_fmt(0.5 * min(p['size']))})")
            node = imp.RoundBox(p["size"], p["radius"])
        elif kind == "torus":
            node = imp.Torus(p["major"], p["minor"])
        elif kind == "plane":
            if math.hypot(*p["normal"]) == 0.0:
                _fail(pf.get("normal", val), _join(kkey, "normal"), "the plane normal must be nonzero")
            node = imp.Plane(p["normal"], p["offset"])
        elif kind == "capsule":
            node = imp.Capsule(p["a"], p["b"], p["radius"])
        else:
            node = imp.Cylinder(p["radius"], p["height"])
    elif kind in _CSG_KINDS:
        need = 2 if kind == "difference" else 1
        if val.kind != "seq" or len(val.value) < need:
            _fail(val, kkey, f"expected a list of {need} or more implicit nodes, got {_got(val)}")
        children = tuple(_implicit_node(c, _join(kkey, i), base, depth + 1, memo)
                         for i, c in enumerate(val.value))
        if kind == "union":
            node = imp.Union(children)
        elif kind == "intersection":
            node = imp.Intersection(children)
        elif kind == "difference":
            node = imp.Difference(children)
        else:
            k = _real(f["k"], _join(key, "k"), _POS) if "k" in f else 0.1
            node = imp.SmoothUnion(children, k)
    elif kind == "expression":
        lip = _real(f["lipschitz"], _join(key, "lipschitz"), _Range(lo=1.0)) if "lipschitz" in f else 2.0
        node = _expression_node(val, kkey, lip)
    else:
        path = _path(val, kkey, base)
        if path.suffix.lower() != ".npy":
            _fail(val, kkey, f"expected a .npy voxel grid file, got {path.name!r}")
        if "bounds" not in f:
            _fail(v, _join(key, "bounds"), "missing required key 'bounds' for a grid node")
        lo, hi = _box_bounds(f["bounds"], _join(key, "bounds"))
        try:
            node = imp.Grid(imp.load_grid(path), lo, hi)
        except imp.ImplicitError as e:
            _fail(val, kkey, e.message)
    if "transform" in f:
        node = imp.Transformed(node, np.array(_transform(f["transform"], _join(key, "transform"))))
    return node


def _implicit_object(v: _V, key: str, raw: dict, base: str) -> tuple[dict, dict]:
    """``implicit: <node>`` objects with optional ``bounds`` and ``resolution``."""
    from ..geometry import implicit as imp
    f = _fields(v, key, ("implicit", "bounds", "resolution", *_OBJECT_COMMON),
                "an implicit object")
    tree = _implicit_node(f["implicit"], _join(key, "implicit"), base)
    box = _box_bounds(f["bounds"], _join(key, "bounds")) if "bounds" in f else None
    if box is None and imp.bounds(tree) is None:
        _fail(f["implicit"], _join(key, "bounds"), "the surface is unbounded (it has a plane "
              "or an expression outside an intersection with a bounded shape): give 'bounds'")
    res = _int(f["resolution"], _join(key, "resolution"), 4, 1024) if "resolution" in f else 64
    return f, {"kind": schema.ImplicitObject, "tree": tree, "bounds": box, "resolution": res}


def _existing_file(v: _V, key: str, base: str, what: str) -> Path:
    """The path ``v`` names (relative to ``base``), which must be an existing file; the
    one existence check of the loader (an over-long name is an error, not a crash)."""
    path = _path(v, key, base)
    try:
        found = path.is_file()
        why = "not found" if found or not path.exists() else "is not a file"
    except OSError as err:          # e.g. ENAMETOOLONG: a name over 255 bytes
        found, why = False, f"cannot be opened ({err.strerror or err})"
    if not found:
        _fail(v, key, f"{what} {why}: {_shorten(str(path))}")
    return path


def _shorten(text: str) -> str:
    from ..core.atomic import shorten
    return shorten(text)


def _points_object(v: _V, key: str, raw: dict, base: str) -> tuple[dict, dict]:
    """``points: file.ply|file.xyz`` or ``points: {mesh: file, count, seed}`` objects."""
    from ..geometry.pointcloud import POINT_EXTENSIONS
    f = _fields(v, key, ("points", "radius", *_OBJECT_COMMON), "a point-cloud object")
    pv = f["points"]
    pkey = _join(key, "points")
    kw: dict = {"kind": schema.PointsObject}
    if pv.kind == "map":
        pf = _fields(pv, pkey, ("mesh", "count", "seed"), "a mesh surface sampling")
        _require(pf, ("mesh",), pv, pkey, "a mesh surface sampling")
        kw["mesh"] = _existing_file(pf["mesh"], _join(pkey, "mesh"), base, "mesh file")
        kw["count"] = _int(pf["count"], _join(pkey, "count"), 1, 10_000_000) if "count" in pf else 10000
        kw["seed"] = _int(pf["seed"], _join(pkey, "seed"), 0, 2 ** 63 - 1) if "seed" in pf else 0
    else:
        path = _existing_file(pv, pkey, base, "point file")
        if path.suffix.lower() not in POINT_EXTENSIONS:
            _fail(pv, pkey, f"unsupported point file format {path.suffix or '(none)'!r}; "
                            f"supported: {', '.join(POINT_EXTENSIONS)}")
        kw["path"] = path
    kw["radius"] = _real(f["radius"], _join(key, "radius"), _POS) if "radius" in f else 0.01
    return f, kw


# Object kinds: the key that names the kind -> parser(v, key, raw fields, scene folder)
# returning (validated fields, IR keyword arguments incl. "kind": the IR class).  The
# common keys (_OBJECT_COMMON) are parsed once in _object for every kind.
_OBJECT_KINDS: dict[str, Callable[[_V, str, dict, str], tuple[dict, dict]]] = {
    "mesh": _mesh_object,
    "primitive": _primitive_object,
    "curve": _curve_object,
    "patches": _patches_object,
    "skeleton": _skeleton_object,
    "skin": _skin_object,
    "implicit": _implicit_object,
    "points": _points_object,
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
    material = _object_material(f.get("material"), _join(key, "material"), i, named, base)
    transform = _transform(f.get("transform"), _join(key, "transform"))
    if cls is schema.MeshObject:        # file materials (issue 13; scene/file_materials.py)
        kw["material_given"] = "material" in f
        kw["materials_override"] = _materials_override(f.get("materials_override"),
                                                       _join(key, "materials_override"), i,
                                                       named, base)
    return cls(**kw, material=material, transform=transform, name=name, location=v.loc)


def _materials_override(v: _V | None, key: str, i: int, named: dict, base: str) -> tuple:
    """``materials_override: {file material name: material name or mapping}``."""
    if v is None:
        return ()
    if v.kind != "map":
        _fail(v, key, "expected a mapping of file material names to materials, got "
                      f"{_got(v)}")
    return tuple((name, _object_material(val, _join(key, name), i, named, base))
                 for name, (_, val) in v.value.items())


def _objects(v: _V | None, materials: dict[str, schema.Material], base: str):
    if not _present(v) or (v.kind == "seq" and not v.value):
        _fail(v, "objects", "scene has no objects")
    if v.kind != "seq":
        _fail(v, "objects", f"expected a list of objects, got {_got(v)}")
    # An object without a material uses "default": the user's, if they defined one.
    named = {"default": schema.Material(name="default"), **materials}
    return tuple(_object(item, i, named, base) for i, item in enumerate(v.value))


# ---------------------------------------------------------------- entry point

_TOP_KEYS = ("render", "camera", "lights", "materials", "objects", "animation")
_ANIMATION_KEYS = ("fps", "frames")


def _animation(v: _V | None, time: float, clock: _Clock) -> schema.AnimationSettings:
    """The ``animation`` section (fps, frames) plus the time evaluated and the key span."""
    values: dict[str, Any] = {"time": time}
    if clock.first is not None:
        values["time_range"] = (clock.first, clock.last)
    if not _present(v):
        return schema.AnimationSettings(**values)
    f = _fields(v, "animation", _ANIMATION_KEYS, "animation settings")
    if "fps" in f:
        values["fps"] = _real(f["fps"], "animation.fps", _Range(lo=0.0, hi=1000.0, lo_open=True))
    if "frames" in f:
        fv = f["frames"]
        if fv.kind != "seq" or len(fv.value) != 2:
            _fail(fv, "animation.frames", f"expected [first, last] frame numbers, got {_got(fv)}")
        a, b = (_int(e, f"animation.frames[{i}]", 0, 10**9) for i, e in enumerate(fv.value))
        if b < a:
            _fail(fv, "animation.frames", f"the last frame ({b}) is before the first ({a})")
        values["frames"] = (a, b)
    return schema.AnimationSettings(**values, location=v.loc)


_MAX_SCENE_BYTES = 64 * 2**20    # a scene is text; /dev/zero or a disk image is not


def _read_text(path: Path, shown: str) -> str:
    try:
        if path.exists() and not path.is_file():
            raise SceneError(f"cannot read scene file {_shorten(shown)!r}: not a regular "
                             "file (a folder or a device)")
        with open(path, "rb") as f:
            data = f.read(_MAX_SCENE_BYTES + 1)
        if len(data) > _MAX_SCENE_BYTES:
            raise SceneError(f"scene file {_shorten(shown)!r} is over "
                             f"{_MAX_SCENE_BYTES // 2**20} MiB; a scene file is YAML text")
    except FileNotFoundError:
        raise SceneError(f"scene file not found: {_shorten(shown)!r}") from None
    except OSError as e:
        raise SceneError(f"cannot read scene file {_shorten(shown)!r}: {e.strerror or e}") from None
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
    texture_filter: str | None = None,
    time: float | None = None,
) -> schema.Scene:
    """Read and validate a scene file; return the scene IR.

    Relative paths in the file (``mesh``, ``render.output``) resolve against the scene
    file's folder; mesh files must exist (they are not loaded here).  The keyword
    arguments come from the command line and replace render settings after the file has
    been validated; they are validated the same way (errors name ``--<option>``), and
    ``output`` resolves against the current working directory.  None means "not given".

    ``time`` (seconds, default 0) is when every keyframe track is evaluated: the IR is
    static, with ``scene.animation`` holding the time, fps and the span of the keys.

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
    t = 0.0 if time is None else _real(_V.python(time), "--time")
    clock = _Clock(time=t)
    token = _CLOCK.set(clock)
    try:
        render = _render(top.get("render"), base)
        camera = _camera(top.get("camera"), base)
        lights = _lights(top.get("lights"), base)
        materials = _materials(top.get("materials"), base)
        objects = _objects(top.get("objects"), materials, base)
        animation = _animation(top.get("animation"), t, clock)
    finally:
        _CLOCK.reset(token)

    overrides = {"width": width, "height": height, "ssaa": ssaa, "shading": shading,
                 "visibility": visibility, "cull": cull, "output": output, "seed": seed,
                 "spp": spp, "mode": mode, "max_depth": max_depth, "min_weight": min_weight,
                 "accel": accel, "shadows": shadows,
                 "texture_filter": texture_filter}
    cwd = os.getcwd()
    changes = {name: _RENDER_FIELDS[name](_V.python(value), "--" + name.replace("_", "-"), cwd)
               for name, value in overrides.items() if value is not None}
    if changes:
        render = replace(render, **changes)
    return schema.Scene(path=abs_path, render=render, camera=camera, lights=lights,
                        materials=materials, objects=objects, extras={}, animation=animation)
