"""The sections of a scene file, one module per section and object kind.

Each module holds its kind's parameter table (:class:`cgrender.scene.params.Table`) and
its parser.  The tables docs/scene-format.md shows are named in ``_doc_tables``;
:func:`update_doc` rewrites the text between each ``<!-- table: NAME -->`` and
``<!-- end table -->`` marker pair of that file from them (``python -m
cgrender.scene.sections`` does it in place; tests/test_scene_doc.py fails when the two
disagree).
"""
from __future__ import annotations

import re
from typing import Callable


def _doc_tables() -> dict[str, Callable[[], str]]:
    from . import (
        animation,
        camera,
        curves,
        implicits,
        lights,
        materials,
        points,
        primitives,
        render,
        skeletons,
        subdivide,
    )

    return {
        "render": lambda: render.RENDER.markdown(),
        "render/trace": lambda: render.RENDER.markdown("trace"),
        "camera": lambda: camera.CAMERA.markdown(),
        "light": lambda: lights.LIGHT.markdown(),
        "material": lambda: materials.MATERIAL.markdown(),
        "texture": lambda: materials.IMAGE_TEXTURE.markdown(),
        "primitives": primitives.markdown,
        "subdivide": lambda: subdivide.SUBDIVIDE.markdown(),
        "curve": lambda: curves.CURVE.markdown(),
        "patches": lambda: curves.PATCHES.markdown(),
        "points": lambda: points.POINTS.markdown(),
        "implicit nodes": implicits.markdown,
        "skeleton": lambda: skeletons.SKELETON.markdown(),
        "skin": lambda: skeletons.SKIN.markdown(),
        "animation": lambda: animation.ANIMATION.markdown(),
    }


_MARKED = re.compile(r"(<!-- table: (?P<name>[\w/ ]+?) -->\n)(?P<body>.*?)"
                     r"(<!-- end table -->)", re.S)


def update_doc(text: str) -> str:
    """``text`` with every marked table regenerated; an unknown name is a ValueError."""
    tables = _doc_tables()

    def sub(m: re.Match) -> str:
        name = m.group("name")
        if name not in tables:
            raise ValueError(f"docs: no parameter table named {name!r}")
        return m.group(1) + tables[name]() + m.group(4)

    return _MARKED.sub(sub, text)


def doc_table_names(text: str) -> list[str]:
    """The table names marked in ``text``, in order."""
    return [m.group("name") for m in _MARKED.finditer(text)]


