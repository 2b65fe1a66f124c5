"""Scene-file parameters: typed validators of located values, and parameter tables.

The public toolkit every section of a scene file (:mod:`cgrender.scene.sections`) and
the regression-suite reader (:mod:`cgrender.scene.suite`) validate with.  A validator
takes a located :class:`~cgrender.scene.located.Value` and the key path it sits at and
returns a plain Python value, or raises :class:`~cgrender.errors.SceneError` like::

    scene.yaml:12:5: objects[2].material.kd: expected 3 numbers >= 0, got 'red'

Strictness follows pbrt-v4's ``ParameterDictionary``: each kind reads its own keys and a
leftover key is an error naming the keys that kind accepts, with a did-you-mean from
:func:`difflib.get_close_matches` (:func:`fields_of`).

Keyframe time is explicit: :func:`real` and :func:`vec` evaluate a track only when given
a :class:`Context` (``at``), whose time they read; without one a track is an error.

A :class:`Table` is one kind's parameters (key, type, default, check, doc) in one place:
the parser reads with it, and it writes that kind's table of docs/scene-format.md
(:func:`cgrender.scene.sections.update_doc`; a test keeps the two equal).
"""
from __future__ import annotations

import dataclasses
import difflib
import inspect
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, NoReturn

import numpy as np

from ..animation import keyframes as kf
from ..core.atomic import shorten
from ..errors import SceneError
from .located import Value, join

__all__ = [
    "Value", "join", "fail", "got", "bool_hint", "suggest", "fmt", "Range", "ANY", "NONNEG",
    "POS", "UNIT", "FOV", "num", "real", "vec", "integer", "boolean", "string", "choice",
    "path_of", "article", "expect_map", "fields_of", "require", "present", "Context",
    "is_track", "track_keys", "in_range", "track_value", "existing_file", "shorten",
    "REQUIRED", "INHERIT", "Param", "Table", "real_in", "vec_of", "int_in", "one_of",
    "a_bool", "a_path", "show_default",
]


# ---------------------------------------------------------------- value checks

def fail(v: Value | None, key: str | None, msg: str) -> NoReturn:
    """Raise the located error ``file:line:col: key: msg`` (exit status 2)."""
    raise SceneError(msg, location=v.loc if v is not None else None, key=key or None)


def got(v: Value) -> str:
    """How a value reads in an error message."""
    if v.kind == "map":
        return "a mapping"
    if v.kind == "seq":
        n = len(v.value)
        return f"a list of {n} item{'' if n == 1 else 's'}"
    if isinstance(v.value, str):
        return shorten(repr(v.value))
    return shorten(v.text)


def bool_hint(v: Value) -> str:
    if v.kind == "scalar" and isinstance(v.value, bool):
        return " (booleans are not numbers)"
    return ""


def suggest(word: Any, options) -> str:
    """`` (did you mean 'x'?)`` for up to three close matches of ``word``, else ""."""
    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, list(options), n=3, cutoff=0.6)
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"


def fmt(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


@dataclass(frozen=True)
class Range:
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
            return (f"in {'(' if self.lo_open else '['}{fmt(self.lo)}, "
                    f"{fmt(self.hi)}{')' if self.hi_open else ']'}")
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {fmt(self.lo)}"
        if self.hi is not None:
            return f"{'<' if self.hi_open else '<='} {fmt(self.hi)}"
        return ""


ANY = Range()
NONNEG = Range(lo=0.0)
POS = Range(lo=0.0, lo_open=True)
UNIT = Range(lo=0.0, hi=1.0)
FOV = Range(lo=0.0, hi=180.0, lo_open=True, hi_open=True)

# YAML 1.1 (PyYAML) reads "1e3" as a string: its floats need a dot.  Accept such plain
# scalars as numbers, since that is what anyone writing them means.
_EXP_FLOAT = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def num(v: Value) -> float | None:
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


def real(v: Value, key: str, rng: Range = ANY, at: Context | None = None) -> float:
    """A finite float32-representable number in ``rng``; a keyframe track evaluated at
    ``at.time`` when a context is given (without one a track is an error)."""
    if is_track(v):
        if at is None:
            fail(v, key, "this value cannot be keyframed")
        return track_value(v, key, lambda e, k: real(e, k, rng), rng, at, scalar=True)
    want = f"a number {rng}".rstrip()
    x = num(v)
    if x is None:
        fail(v, key, f"expected {want}, got {got(v)}{bool_hint(v)}")
    if not math.isfinite(x):
        fail(v, key, f"expected a finite number {rng}".rstrip() + f", got {got(v)}")
    if abs(x) > _FLOAT32_MAX:         # the kernels' arrays are float32: it would be inf
        fail(v, key, f"expected a number of magnitude at most {_FLOAT32_MAX:.4g} "
                     f"(float32), got {got(v)}")
    if not rng.ok(x):
        fail(v, key, f"expected {want}, got {got(v)}")
    return x


def vec(v: Value, key: str, n: int = 3, rng: Range = ANY,
        at: Context | None = None) -> tuple[float, ...]:
    """``n`` numbers, each as :func:`real`; a whole-vector track needs ``at``."""
    if is_track(v):
        if at is None:
            fail(v, key, "this value cannot be keyframed")
        return tuple(track_value(v, key, lambda e, k: vec(e, k, n, rng), rng, at))
    if v.kind != "seq" or len(v.value) != n:
        fail(v, key, f"expected {n} numbers {rng}".rstrip()
             + f", got {got(v)}{bool_hint(v)}")
    return tuple(real(e, join(key, i), rng, at) for i, e in enumerate(v.value))


def integer(v: Value, key: str, lo: int, hi: int, hi_text: str | None = None) -> int:
    x = v.value if v.kind == "scalar" else None
    if not isinstance(x, int) or isinstance(x, bool) or not lo <= x <= hi:
        fail(v, key, f"expected an integer in [{lo}, {hi_text or hi}], "
                     f"got {got(v)}{bool_hint(v)}")
    return x


def boolean(v: Value, key: str) -> bool:
    if v.kind != "scalar" or not isinstance(v.value, bool):
        fail(v, key, f"expected true or false, got {got(v)}")
    return v.value


def string(v: Value, key: str, what: str = "a non-empty string") -> str:
    if v.kind != "scalar" or not isinstance(v.value, str) or not v.value:
        fail(v, key, f"expected {what}, got {got(v)}")
    return v.value


def choice(v: Value, key: str, choices) -> str:
    x = v.value if v.kind == "scalar" else None
    if isinstance(x, str) and x in choices:
        return x
    fail(v, key, f"expected one of {', '.join(choices)}, got {got(v)}{suggest(x, choices)}")


def path_of(v: Value, key: str, base: str) -> Path:
    """A path string resolved against ``base`` (absolute, normalised; ~ is not expanded)."""
    s = string(v, key, "a path (a non-empty string)")
    if "\0" in s:
        fail(v, key, "a path cannot contain a NUL character")
    return Path(os.path.abspath(os.path.join(base, s)))


def article(word: str) -> str:
    return ("an " if word[0] in "aeiou" else "a ") + word


def expect_map(v: Value, key: str, what: str) -> dict[str, Value]:
    if v.kind != "map":
        fail(v, key, f"expected a mapping ({what}), got {got(v)}")
    return {k: val for k, (_, val) in v.value.items()}


def fields_of(v: Value, key: str, allowed, what: str,
              owners: dict[str, str] | None = None) -> dict[str, Value]:
    """The mapping's values by key; a key outside ``allowed`` is an error at that key.

    ``owners`` maps keys that belong to a sibling kind to a description of it, for a
    better message ("'fov' is only for perspective cameras").
    """
    fields = expect_map(v, key, what)
    for k, (kloc, _) in v.value.items():
        if k in allowed:
            continue
        if owners and k in owners:
            hint = f" ({k!r} is only for {owners[k]})"
        else:
            hint = suggest(k, allowed)
        raise SceneError(f"unknown key {k!r} for {what}{hint}; "
                         f"allowed keys: {', '.join(sorted(allowed))}",
                         location=kloc, key=join(key, k))
    return fields


def require(fields: dict, names, v: Value, key: str, what: str) -> None:
    for name in names:
        if name not in fields:
            fail(v, join(key, name), f"missing required key {name!r} for {what}")


def present(v: Value | None) -> bool:
    """An absent section and an empty one (``lights:`` with nothing after it) are the same."""
    return v is not None and not (v.kind == "scalar" and v.value is None)


# ---------------------------------------------------------------- context and tracks

@dataclass
class Context:
    """What a scene is read with: the folder relative paths resolve against (``base``)
    and the time keyframe tracks are evaluated at (``time``, seconds).

    It is passed explicitly to every parser that may meet a track, and it records what
    the reading saw: the span of every key (``first`` .. ``last``) and whether anything
    read the time (``timed``).  The loader reads each object with its own context, so
    an object that never read the time is static and is reused as it is at every other
    time (:class:`cgrender.scene.loader.SceneTemplate`).
    """

    time: float = 0.0
    base: str = ""
    first: float | None = None
    last: float | None = None
    timed: bool = False

    def now(self) -> float:
        """The time, noting that what is being read depends on it."""
        self.timed = True
        return self.time

    def saw(self, t0: float, t1: float) -> None:
        self.first = t0 if self.first is None else min(self.first, t0)
        self.last = t1 if self.last is None else max(self.last, t1)

    def real(self, v: Value, key: str, rng: Range = ANY) -> float:
        return real(v, key, rng, self)

    def vec(self, v: Value, key: str, n: int = 3, rng: Range = ANY) -> tuple[float, ...]:
        return vec(v, key, n, rng, self)

    def path(self, v: Value, key: str) -> Path:
        return path_of(v, key, self.base)

    def existing_file(self, v: Value, key: str, what: str) -> Path:
        return existing_file(v, key, self.base, what)


_TRACK_KEYS = ("keys", "interpolation")


def is_track(v: Value | None) -> bool:
    """A keyframe track is a mapping with a 'keys' entry where a value is expected."""
    return v is not None and v.kind == "map" and "keys" in v.value


def track_keys(v: Value, key: str, parse: Callable[[Value, str], Any],
               at: Context) -> tuple[np.ndarray, list, str]:
    """Validate a track: (times (n,), parsed key values, interpolation); records its
    span in ``at``."""
    f = fields_of(v, key, _TRACK_KEYS, "a keyframe track")
    interp = (choice(f["interpolation"], join(key, "interpolation"), kf.INTERPOLATIONS)
              if "interpolation" in f else "linear")
    kv = f["keys"]
    kkey = join(key, "keys")
    if kv.kind != "seq" or not kv.value:
        fail(kv, kkey, f"expected a non-empty list of [time, value] keys, got {got(kv)}")
    times: list[float] = []
    values = []
    for i, pair in enumerate(kv.value):
        pk = join(kkey, i)
        if pair.kind != "seq" or len(pair.value) != 2:
            fail(pair, pk, f"expected a key [time, value], got {got(pair)}")
        tv, val = pair.value
        if is_track(tv) or is_track(val):
            fail(pair, pk, "a key cannot hold a keyframe track")
        t = real(tv, join(pk, 0))
        if times and t <= times[-1]:
            fail(tv, join(pk, 0), f"key times must be strictly increasing, got {fmt(t)} "
                                  f"after {fmt(times[-1])}")
        times.append(t)
        values.append(parse(val, join(pk, 1)))
    at.saw(times[0], times[-1])
    return np.array(times), values, interp


def in_range(x: np.ndarray, rng: Range, v: Value, key: str, at: Context) -> np.ndarray:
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
            fail(v, key, f"at time {fmt(at.time)} the cubic track overshoots to "
                         f"{c:g}, outside {rng}; use linear interpolation or more keys")
    return out


def track_value(v: Value, key: str, parse, rng: Range, at: Context, scalar: bool = False):
    """A scalar or vector track (each key checked by ``parse``) evaluated at ``at.now()``."""
    times, values, interp = track_keys(v, key, parse, at)
    track = kf.Track(times, np.array(values, np.float64).reshape(len(values), -1), interp)
    x = in_range(track(at.now()), rng, v, key, at)
    return float(x[0]) if scalar else x


# ---------------------------------------------------------------- files

def existing_file(v: Value, key: str, base: str, what: str) -> Path:
    """The path ``v`` names (relative to ``base``), which must be an existing file: the
    one existence check of scene and suite files (an over-long name is an error, not a
    crash)."""
    path = path_of(v, key, base)
    try:
        found = path.is_file()
        why = "not found" if found or not path.exists() else "is not a file"
    except OSError as err:          # e.g. ENAMETOOLONG: a name over 255 bytes
        found, why = False, f"cannot be opened ({err.strerror or err})"
    if not found:
        fail(v, key, f"{what} {why}: {shorten(str(path))}")
    return path


# ---------------------------------------------------------------- parameter tables

class _Marker:
    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text


#: a Param default: the key must be given
REQUIRED = _Marker("REQUIRED")
#: a Param default: taken from the table's ``defaults`` (an IR dataclass or a function's
#: signature), so it is written once, where the value is used
INHERIT = _Marker("INHERIT")

Check = Callable[[Value, str, Context], Any]


@dataclass(frozen=True)
class Param:
    """One key of a kind: its check ``check(value, key path, context) -> value``, its
    default (a value, None = "none", :data:`REQUIRED` or :data:`INHERIT`), how the docs
    name its type and what the docs say about it (rule and meaning).  ``shown`` replaces
    the default in the docs when it is derived from other keys (``radius / 3``);
    ``group`` splits a kind's keys over several docs tables (``render/trace``)."""

    key: str
    type: str
    check: Check
    default: Any = None
    doc: str = ""
    shown: str | None = None
    group: str = ""


def show_default(x: Any) -> str:
    """A default as the docs write it: ``[0, 1, 0]``, ``true``, ``0.01``, ``phong``."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (int, float)):
        return re.sub(r"e([+-])0+(?=\d)", r"e\1", fmt(x)).replace("e+", "e")   # 1e-6
    if isinstance(x, (tuple, list)):
        return "[" + ", ".join(show_default(c) for c in x) + "]"
    return str(x)


def _defaults_of(source) -> dict[str, Any]:
    if source is None:
        return {}
    if isinstance(source, dict):
        return dict(source)
    if dataclasses.is_dataclass(source):
        return {f.name: f.default for f in dataclasses.fields(source)
                if f.default is not dataclasses.MISSING}
    return {name: p.default for name, p in inspect.signature(source).parameters.items()
            if p.default is not inspect.Parameter.empty}


class Table:
    """The parameters of one kind, in the order the docs list them.

    ``defaults``: an IR dataclass or a function whose field / keyword defaults the
    :data:`INHERIT` params take (or a dict of them).  ``title`` heads the docs table's first column.
    """

    def __init__(self, name: str, params, defaults=None, title: str = "key"):
        self.name = name
        self.title = title
        inherited = _defaults_of(defaults)
        resolved = []
        for p in params:
            if p.default is INHERIT:
                if p.key not in inherited:
                    raise ValueError(f"{name}: no default for {p.key!r} in {defaults!r}")
                p = dataclasses.replace(p, default=inherited[p.key])
            resolved.append(p)
        self.params: dict[str, Param] = {p.key: p for p in resolved}

    def __contains__(self, key: str) -> bool:
        return key in self.params

    def __iter__(self) -> Iterator[str]:
        return iter(self.params)

    def __getitem__(self, key: str) -> Param:
        return self.params[key]

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(self.params)

    def default(self, key: str) -> Any:
        return self.params[key].default

    def check(self, key: str, v: Value, where: str, at: Context) -> Any:
        """The value of ``key`` given as ``v`` at key path ``where``."""
        return self.params[key].check(v, where, at)

    def read(self, fields: dict[str, Value], key: str, at: Context) -> dict[str, Any]:
        """The checked values of the keys of this table given in ``fields``."""
        return {k: self.params[k].check(v, join(key, k), at) for k, v in fields.items()
                if k in self.params}

    def values(self, fields: dict[str, Value], key: str, at: Context) -> dict[str, Any]:
        """Every key of the table: the given ones checked, the others their default."""
        given = self.read(fields, key, at)
        return {k: given[k] if k in given else p.default for k, p in self.params.items()}

    def markdown(self, group: str = "") -> str:
        """The docs table of the keys in ``group``: key | type | default | rule / meaning."""
        rows = [f"| {self.title} | type | default | rule / meaning |", "|---|---|---|---|"]
        for p in self.params.values():
            if p.group != group:
                continue
            if p.shown is not None:
                shown = p.shown
            elif p.default is REQUIRED:
                shown = "**required**"
            elif p.default is None:
                shown = "none"
            else:
                shown = f"`{show_default(p.default)}`"
            rows.append(f"| `{p.key}` | {p.type} | {shown} | {p.doc} |")
        return "\n".join(rows) + "\n"


# ---------------------------------------------------------------- checks for tables

def real_in(rng: Range = ANY) -> Check:
    return lambda v, k, at: real(v, k, rng, at)


def vec_of(n: int = 3, rng: Range = ANY) -> Check:
    return lambda v, k, at: vec(v, k, n, rng, at)


def int_in(lo: int, hi: int, hi_text: str | None = None) -> Check:
    return lambda v, k, at: integer(v, k, lo, hi, hi_text)


def one_of(choices) -> Check:
    return lambda v, k, at: choice(v, k, choices)


def a_bool(v: Value, k: str, at: Context) -> bool:
    return boolean(v, k)


def a_path(v: Value, k: str, at: Context) -> Path:
    return path_of(v, k, at.base)
