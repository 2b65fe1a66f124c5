"""SceneTemplate: a scene file parsed once, evaluated at any time; what does not move
keeps its identity.  Time is explicit: a track needs a Context."""
from __future__ import annotations

import numpy as np
import pytest

from cgrender.errors import SceneError
from cgrender.scene.loader import load_scene, load_template
from cgrender.scene.located import parse
from cgrender.scene.params import Context, real, vec

SCENE = """
camera: {position: {keys: [[0, [0, 0, 5]], [2, [0, 2, 5]]]}, look_at: [0, 0, 0]}
lights:
  - {type: point, position: [0, 4, 4]}
  - {type: point, position: [1, 1, 1], intensity: {keys: [[0, [0, 0, 0]], [1, [2, 2, 2]]]}}
materials:
  still: {kd: [0.2, 0.3, 0.4]}
  glow: {ke: {keys: [[0, [0, 0, 0]], [1, [1, 0.5, 0]]]}}
objects:
  - {primitive: sphere, material: still}
  - primitive: box
    transform: {translate: {keys: [[0, [0, 0, 0]], [1, [3, 0, 0]]], interpolation: cubic}}
  - {primitive: plane, material: glow}
  - {primitive: cylinder, material: {kd: [1, 0, 0]}}
"""


@pytest.fixture
def scene_file(tmp_path):
    p = tmp_path / "anim.yaml"
    p.write_text(SCENE)
    return p


def _same(a, b):
    """The two scenes agree value for value (IR dataclasses compare numpy fields badly)."""
    assert a.camera == b.camera
    assert a.lights == b.lights
    assert a.materials == b.materials
    assert a.animation == b.animation
    for x, y in zip(a.objects, b.objects, strict=True):
        assert type(x) is type(y) and x.material == y.material
        np.testing.assert_array_equal(x.transform, y.transform)


@pytest.mark.parametrize("t", [0.0, 0.25, 0.5, 1.0, 1.7, 3.0])
def test_at_equals_a_fresh_load(scene_file, t):
    tpl = load_template(scene_file)
    tpl.at(0.9)                              # evaluated at another time in between
    _same(tpl.at(t), load_scene(scene_file, time=t))


def test_static_entries_keep_their_identity(scene_file):
    tpl = load_template(scene_file)
    a, b = tpl.at(0.0), tpl.at(0.5)
    assert tpl.animated
    assert b.objects[0] is a.objects[0]              # static sphere, static material
    assert b.objects[3] is a.objects[3]              # inline static material
    assert b.materials["still"] is a.materials["still"]
    assert b.lights[0] is a.lights[0]
    assert b.objects[1] is not a.objects[1]          # moves
    assert b.objects[1].transform[0, 3] > a.objects[1].transform[0, 3]
    assert b.objects[2] is not a.objects[2]          # uses an animated named material
    assert b.objects[2].material.ke == (0.5, 0.25, 0.0)
    assert b.lights[1].intensity == (1.0, 1.0, 1.0) and b.camera.position == (0.0, 0.5, 5.0)
    assert b.animation.time == 0.5 and b.animation.time_range == (0.0, 2.0)


def test_a_static_scene_is_reused_whole(tmp_path):
    p = tmp_path / "still.yaml"
    p.write_text("objects: [{primitive: sphere}, {primitive: box}]\n")
    tpl = load_template(p)
    a, b = tpl.at(0.0), tpl.at(2.0)
    assert not tpl.animated
    assert all(x is y for x, y in zip(a.objects, b.objects))
    assert b.animation.time == 2.0 and b.animation.time_range is None


def test_overrides_hold_at_every_time(scene_file):
    tpl = load_template(scene_file, width=64, spp=3)
    renders = [tpl.at(t).render for t in (0.0, 0.5, 1.0)]
    assert all((r.width, r.spp) == (64, 3) for r in renders)
    assert renders[1] is renders[0] and renders[2] is renders[0]      # static render section


def test_errors_at_a_later_time_are_located(tmp_path):
    # a cubic track overshooting an open bound is an error only at the times it does
    p = tmp_path / "over.yaml"
    p.write_text("objects:\n  - primitive: sphere\n    transform: {scale: {keys: "
                 "[[0, 1], [1, 0.05], [2, 0.05], [3, 1]], interpolation: cubic}}\n")
    tpl = load_template(p)
    with pytest.raises(SceneError, match=r"over\.yaml:3:.*at time 1\.5 the cubic track "
                                         r"overshoots"):
        tpl.at(1.5)
    with pytest.raises(SceneError, match="--time"):
        tpl.at(float("nan"))


def test_a_track_needs_an_explicit_time():
    v = parse("{keys: [[0, 1.0], [2, 3.0]]}", "x.yaml")
    with pytest.raises(SceneError, match="cannot be keyframed"):
        real(v, "k")
    c = Context(time=1.0)
    assert real(v, "k", at=c) == 2.0 and c.timed and (c.first, c.last) == (0.0, 2.0)
    static = Context(time=1.0)
    assert vec(parse("[1, 2, 3]", "x.yaml"), "k", at=static) == (1.0, 2.0, 3.0)
    assert not static.timed


def test_no_hidden_clock():
    from pathlib import Path

    import cgrender.scene as pkg
    for p in Path(pkg.__file__).parent.rglob("*.py"):
        assert "contextvars" not in p.read_text(encoding="utf-8"), p


def test_animate_parses_the_file_once_and_reuses_static_objects(scene_file, tmp_path,
                                                                monkeypatch):
    import cgrender.rendering
    from cgrender import animate as A
    from cgrender.film.film import Film
    from cgrender.scene import loader

    parses, seen = [], []
    real_parse = loader.parse
    monkeypatch.setattr(loader, "parse", lambda *a: parses.append(a) or real_parse(*a))

    def fake_render(sc, backend="raster", aovs=(), **kw):
        seen.append(sc)
        return Film(8, 6, ())

    monkeypatch.setattr(cgrender.rendering, "render", fake_render)
    opts = A.AnimateOptions(backend="trace", shutter=0.5, overrides={"spp": 2, "width": 8,
                                                                     "height": 6})
    res = A.animate(scene_file, str(tmp_path / "f_%02d.png"), A.FrameRange(0, 2), opts)
    assert len(res.written) == 3 and len(parses) == 1
    assert len(seen) == 6                       # 3 frames x 2 shutter samples
    times = [sc.animation.time for sc in seen]
    assert times == sorted(times) and len(set(times)) == 6
    assert all(sc.objects[0] is seen[0].objects[0] for sc in seen)      # static sphere
    assert len({id(sc.objects[1]) for sc in seen}) == 6                 # the moving box
