"""Scene loader: a YAML scene file -> the validated scene IR (:mod:`cgrender.scene.schema`).

Three layers, each its own module:

- :mod:`cgrender.scene.located` reads the YAML (the safe composer; the one importer of
  :mod:`yaml`) into values that carry their ``file:line:col``;
- :mod:`cgrender.scene.params` holds the typed validators, did-you-mean suggestions,
  keyframe tracks and the parameter tables;
- :mod:`cgrender.scene.sections` has one module per section and object kind, each with
  its parameter table (key, type, default, check, doc), from which the tables of
  docs/scene-format.md are generated.

Anything wrong raises :class:`~cgrender.errors.SceneError` like::

    scene.yaml:12:5: objects[2].material.kd: expected 3 numbers >= 0, got 'red'

Time
----
Keyframe time is passed explicitly (a :class:`~cgrender.scene.params.Context` per
section entry).  :func:`load_template` parses and validates the file once and returns a
:class:`SceneTemplate`; ``template.at(t)`` is the static scene at time t.  It evaluates
again only the entries that read the time (a track, a glTF clip, a skeleton's motion or
an animated named material) and reuses every other IR object as it is, so **an object
that does not change keeps its identity across times**: a cache may key on identity (the
build stage's caches in scene/build.py key on content, and hit either way).
:func:`load_scene` is ``load_template(...).scene``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..errors import Location, SceneError
from . import schema
from .located import Value, parse, read_text
from .params import Context, fail, fields_of, got, real
from .sections import animation as anim_section
from .sections import camera as camera_section
from .sections import lights as lights_section
from .sections import materials as materials_section
from .sections import objects as objects_section
from .sections import render as render_section

__all__ = ["load_scene", "load_template", "SceneTemplate"]

_TOP_KEYS = ("render", "camera", "lights", "materials", "objects", "animation")


@dataclass
class _Entry:
    """One independently evaluated piece of the scene: its YAML, its IR value at the
    template's latest time, and whether it read the time."""

    source: Value | None
    value: Any
    timed: bool


class SceneTemplate:
    """A scene file parsed and validated once; :meth:`at` gives the scene at a time.

    ``scene`` is the scene at the time the template was loaded at.  Entries that did not
    read the time are the same Python objects in every scene ``at`` returns.
    """

    def __init__(self, path: Path, top: dict[str, Value], time: float, overrides: dict):
        self.path = path
        self._top = top
        self._base = str(path.parent)
        self._first: float | None = None
        self._last: float | None = None
        self._entries: dict[str, list[_Entry]] = {}
        self._evaluate(time, fresh=True)
        # command-line overrides are checked after the file, against the working folder
        self._changes = render_section.overrides(overrides, Context(base=os.getcwd()))
        self._overridden: tuple = (None, None)      # (render entry, with the overrides)
        self._time = time
        self.scene = self._assemble(time)

    # -- evaluation ------------------------------------------------------------------

    def _read(self, fresh: bool, old: _Entry | None, time: float, source: Value | None,
              fn) -> _Entry:
        """The entry ``fn(context)`` gives: evaluated for a new template (``fresh``, which
        also records the span of its keys) or when it read the time; else ``old`` itself."""
        if not fresh and not old.timed:
            return old
        c = Context(time=time, base=self._base)
        value = fn(c)
        if fresh and c.first is not None:
            self._first = c.first if self._first is None else min(self._first, c.first)
            self._last = c.last if self._last is None else max(self._last, c.last)
        return _Entry(source, value, c.timed)

    def _evaluate(self, time: float, fresh: bool) -> None:
        top = self._top
        old = self._entries

        def each(name: str, items, fn) -> list[_Entry]:
            return [self._read(fresh, None if fresh else old[name][i], time, src,
                               lambda c, i=i, src=src: fn(src, i, c))
                    for i, src in enumerate(items)]

        new: dict[str, list[_Entry]] = {}
        v = top.get("render")
        new["render"] = each("render", [v], lambda s, i, c: render_section.render_settings(s, c))
        v = top.get("camera")
        new["camera"] = each("camera", [v], lambda s, i, c: camera_section.camera(s, c))
        new["lights"] = each("lights", lights_section.entries(top.get("lights")),
                             lights_section.entry)
        pairs = materials_section.materials(top.get("materials"))
        new["materials"] = each(
            "materials", [src for _, src in pairs],
            lambda s, i, c: materials_section.material(s, f"materials.{pairs[i][0]}",
                                                       pairs[i][0], c))
        names = [name for name, _ in pairs]
        # an object that uses an animated named material reads the time (Named.get)
        named = objects_section.Named(
            {n: e.value for n, e in zip(names, new["materials"])},
            animated=[n for n, e in zip(names, new["materials"]) if e.timed])
        new["objects"] = each("objects", objects_section.entries(top.get("objects")),
                              lambda s, i, c: objects_section.scene_object(s, i, named, c))
        self._entries = new
        self._names = names

    def _assemble(self, time: float) -> schema.Scene:
        e = self._entries
        render = e["render"][0].value
        if self._changes:           # once per new render entry, so a static one stays one
            if self._overridden[0] is not render:
                self._overridden = (render, replace(render, **self._changes))
            render = self._overridden[1]
        span = (self._first, self._last) if self._first is not None else None
        animation = anim_section.animation(self._top.get("animation"), time, span)
        return schema.Scene(
            path=self.path, render=render, camera=e["camera"][0].value,
            lights=tuple(light for entry in e["lights"] for light in entry.value),
            materials={n: m.value for n, m in zip(self._names, e["materials"])},
            objects=tuple(o.value for o in e["objects"]), extras={}, animation=animation)

    # -- public ----------------------------------------------------------------------

    @property
    def animated(self) -> bool:
        """Whether anything in the scene depends on the time."""
        return any(x.timed for entries in self._entries.values() for x in entries)

    def at(self, time: float) -> schema.Scene:
        """The scene at ``time`` (seconds).  Entries that never read the time are reused
        (the same objects as in :attr:`scene`); only timed ones are evaluated again."""
        t = real(Value.python(time), "--time")
        if t == self._time:
            return self.scene
        if self.animated:
            self._evaluate(t, fresh=False)
        self._time = t
        self.scene = self._assemble(t)
        return self.scene


def load_template(path: str | os.PathLike, *, time: float | None = None,
                  **overrides) -> SceneTemplate:
    """Read and validate a scene file once; the template gives it at any time.

    Arguments as :func:`load_scene`; ``time`` is the time of ``template.scene``.
    """
    shown = str(path)
    abs_path = Path(os.path.abspath(os.fspath(path)))
    root = parse(read_text(abs_path, shown), shown)
    if root is None:
        raise SceneError("the scene file is empty", location=Location(shown, 1, 1))
    if root.kind != "map":
        fail(root, None, "the top level of a scene must be a mapping with the sections "
                         f"{', '.join(_TOP_KEYS)}; got {got(root)}")
    top = fields_of(root, "", _TOP_KEYS, "a scene")
    t = 0.0 if time is None else real(Value.python(time), "--time")
    unknown = set(overrides) - set(render_section.RENDER)
    if unknown:
        raise TypeError(f"load_scene() got unexpected keyword arguments {sorted(unknown)}")
    return SceneTemplate(abs_path, top, t, overrides)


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
    overrides = {"width": width, "height": height, "ssaa": ssaa, "shading": shading,
                 "visibility": visibility, "cull": cull, "output": output, "seed": seed,
                 "spp": spp, "mode": mode, "max_depth": max_depth, "min_weight": min_weight,
                 "accel": accel, "shadows": shadows, "texture_filter": texture_filter}
    return load_template(path, time=time, **overrides).scene
