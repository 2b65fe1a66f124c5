"""docs/scene-format.md against the parameter tables of cgrender.scene.sections: the
marked tables are generated from them, and every default passes its own check."""
from __future__ import annotations

import inspect
from pathlib import Path

import pytest

from cgrender.geometry import primitives as gp
from cgrender.scene import schema
from cgrender.scene.located import Value
from cgrender.scene.params import REQUIRED, Context, Table
from cgrender.scene.sections import _doc_tables, doc_table_names, update_doc
from cgrender.scene.sections.camera import CAMERA
from cgrender.scene.sections.materials import MATERIAL
from cgrender.scene.sections.primitives import PRIMITIVES
from cgrender.scene.sections.render import RENDER

DOC = Path(__file__).resolve().parent.parent / "docs" / "scene-format.md"


def test_docs_tables_are_the_generated_ones():
    text = DOC.read_text(encoding="utf-8")
    assert update_doc(text) == text, \
        "docs/scene-format.md is out of date: run python -m cgrender.scene.sections"


def test_every_table_is_in_the_docs_once():
    names = doc_table_names(DOC.read_text(encoding="utf-8"))
    assert sorted(names) == sorted(_doc_tables())


def test_a_changed_row_is_regenerated():
    text = DOC.read_text(encoding="utf-8")
    wrong = text.replace("| `width` | int | `640` |", "| `width` | int | `800` |")
    assert wrong != text and update_doc(wrong) == text


def test_unknown_table_name_is_an_error():
    with pytest.raises(ValueError, match="no parameter table named 'nope'"):
        update_doc("<!-- table: nope -->\n| x |\n<!-- end table -->")


def _value(x) -> Value:
    if isinstance(x, (tuple, list)):
        return Value("seq", [_value(c) for c in x], None)
    return Value.python(x)


def _tables() -> list[Table]:
    from cgrender.scene.sections import animation, curves, implicits, materials, points, subdivide
    return [RENDER, CAMERA, MATERIAL, materials.IMAGE_TEXTURE, *PRIMITIVES.values(),
            subdivide.SUBDIVIDE, curves.CURVE, curves.PATCHES, points.POINTS,
            animation.ANIMATION, *implicits.SDF_PARAMS.values()]


@pytest.mark.parametrize("table", _tables(), ids=lambda t: t.name)
def test_every_default_passes_its_own_check(table):
    checked = 0
    for key in table:
        p = table[key]
        if (p.default is None or p.default is REQUIRED or p.default == () or p.group
                or p.check.__name__ == "_given"):      # keys their parser reads itself
            continue
        got = p.check(_value(p.default), key, Context())
        assert got == pytest.approx(p.default) if not isinstance(got, str) else got == p.default
        checked += 1
    assert checked > 0 or table.name in ("patches", "points")


def test_defaults_come_from_where_they_are_used():
    # IR dataclasses and the primitive builders hold the one copy of each default
    assert RENDER.default("width") == schema.RenderSettings.width == 640
    assert CAMERA.default("fov") == schema.Camera.fov
    assert MATERIAL.default("kd") == schema.Material.kd
    for prim, table in PRIMITIVES.items():
        sig = inspect.signature(getattr(gp, prim)).parameters
        assert {k: table.default(k) for k in table} == {k: sig[k].default for k in table}
