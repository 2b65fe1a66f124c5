"""Located YAML: a scene or suite file -> a tree of :class:`Value` that know their
``file:line:col``.

This is the only module of cgrender that imports :mod:`yaml`.  The text is parsed with
``yaml.compose`` (the safe loader), which builds a node graph without constructing any
Python objects, so no YAML tag can run code; :class:`_Converter` then turns the nodes
into :class:`Value` trees, refusing every tag but the core ones, duplicate keys and
recursive aliases.  Validation lives in :mod:`cgrender.scene.params`.
"""
from __future__ import annotations

import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import yaml

from ..core.atomic import shorten
from ..errors import Location, SceneError

__all__ = ["Value", "join", "parse", "read_text", "MAX_SCENE_BYTES"]


# ---------------------------------------------------------------- located values

@dataclass(eq=False)
class Value:
    """A YAML value with its location.

    kind "scalar": ``value`` is None, bool, int, float or str;
    kind "seq":    ``value`` is a list of Value;
    kind "map":    ``value`` is a dict key -> (location of the key, Value).
    ``text`` is the scalar as written (for messages); ``plain`` is True for unquoted scalars.
    """

    kind: str
    value: Any
    loc: Location | None
    text: str = ""
    plain: bool = False

    @classmethod
    def python(cls, x: Any) -> Value:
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


def join(key: str, k: str | int) -> str:
    if isinstance(k, int):
        return f"{key}[{k}]"
    return f"{key}.{k}" if key else k


def _short_tag(tag: str) -> str:
    return "!!" + tag[len(_YAML):] if tag.startswith(_YAML) else tag


class _Converter:
    """YAML node graph -> Value tree, checking tags, duplicate keys and alias cycles.

    Converted nodes are memoised by identity, so an alias costs nothing and a
    "billion laughs" document cannot blow up; a node met again while it is still being
    converted is a recursive alias and an error.
    """

    def __init__(self, file: str):
        self.file = file
        self.done: dict[int, Value] = {}
        self.active: set[int] = set()

    def loc(self, node: yaml.Node) -> Location:
        m = node.start_mark
        return Location(self.file, m.line + 1, m.column + 1)

    def fail(self, node: yaml.Node, key: str, msg: str) -> NoReturn:
        raise SceneError(msg, location=self.loc(node), key=key or None)

    def convert(self, node: yaml.Node, key: str) -> Value:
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

    def _convert(self, node: yaml.Node, key: str) -> Value:
        if isinstance(node, yaml.ScalarNode):
            return self._scalar(node, key)
        if isinstance(node, yaml.SequenceNode):
            if node.tag != _SEQ_TAG:
                self._bad_tag(node, key)
            items = [self.convert(n, join(key, i)) for i, n in enumerate(node.value)]
            return Value("seq", items, self.loc(node))
        if isinstance(node, yaml.MappingNode):
            if node.tag != _MAP_TAG:
                self._bad_tag(node, key)
            return Value("map", self._mapping(node, key), self.loc(node))
        self.fail(node, key, "unsupported YAML node")  # pragma: no cover

    def _scalar(self, node: yaml.ScalarNode, key: str) -> Value:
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
        return Value("scalar", value, self.loc(node), text=node.value or "null",
                  plain=node.style in (None, ""))   # libyaml: "", PyYAML: None

    def _mapping(self, node: yaml.MappingNode, key: str) -> dict:
        own: dict[str, tuple[Location, Value]] = {}
        merged: dict[str, tuple[Location, Value]] = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                self.fail(knode, key, "mapping keys must be plain strings")
            if knode.tag == _MERGE:
                # YAML merge key '<<': explicit keys win; earlier merged mappings win.
                sources = vnode.value if isinstance(vnode, yaml.SequenceNode) else [vnode]
                for src in sources:
                    if not isinstance(src, yaml.MappingNode):
                        self.fail(src, key, "a merge key '<<' needs a mapping or a list "
                                            "of mappings")
                    for k, entry in self.convert(src, key).value.items():
                        merged.setdefault(k, entry)
                continue
            if knode.tag not in _SCALAR_TAGS:
                self._bad_tag(knode, key)
            k = knode.value
            kloc = self.loc(knode)
            if k in own:
                first = own[k][0]
                self.fail(knode, join(key, k),
                          f"duplicate key {k!r} (first given at line {first.line}, "
                          f"column {first.col})")
            own[k] = (kloc, self.convert(vnode, join(key, k)))
        for k, entry in merged.items():
            own.setdefault(k, entry)
        return own


# libyaml's composer when PyYAML has it (about 10x faster on big scenes; the same nodes
# and marks), else the pure-Python one
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def parse(text: str, file: str) -> Value | None:
    """YAML text -> Value tree (None for an empty document); YAML errors become SceneError."""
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


MAX_SCENE_BYTES = 64 * 2**20    # a scene is text; /dev/zero or a disk image is not


def read_text(path: Path, shown: str) -> str:
    try:
        if path.exists() and not path.is_file():
            raise SceneError(f"cannot read scene file {shorten(shown)!r}: not a regular "
                             "file (a folder or a device)")
        with open(path, "rb") as f:
            data = f.read(MAX_SCENE_BYTES + 1)
        if len(data) > MAX_SCENE_BYTES:
            raise SceneError(f"scene file {shorten(shown)!r} is over "
                             f"{MAX_SCENE_BYTES // 2**20} MiB; a scene file is YAML text")
    except FileNotFoundError:
        raise SceneError(f"scene file not found: {shorten(shown)!r}") from None
    except OSError as e:
        raise SceneError(f"cannot read scene file {shorten(shown)!r}: "
                         f"{e.strerror or e}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise SceneError("the scene file is not UTF-8 text",
                         location=Location(shown, line, col)) from None

