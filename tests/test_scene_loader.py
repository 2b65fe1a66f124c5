"""Tests for cgrender.scene.loader: the YAML scene file -> scene IR contract.

The broken-scene table pins the exact key path, line:col and message of each error: those
are what a user sees, so they are part of the interface.
"""
from __future__ import annotations

import copy
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cgrender.errors import Location, SceneError
from cgrender.scene import schema
from cgrender.scene.loader import load_scene

REPO = Path(__file__).resolve().parents[1]

FULL = """\
render: {width: 320, height: 200, background: [0.05, 0.05, 0.08], ssaa: 2, shading: gouraud, visibility: painter, cull: back, output: out/example.png, seed: 7}
camera: {type: perspective, position: [0, 1, 4], look_at: [0, 0.5, 0], up: [0, 1, 0], fov: 40, near: 0.1, far: 100}
lights:
  - {type: ambient, intensity: [0.1, 0.1, 0.1]}
  - {type: point, position: [3, 5, 3], intensity: [30, 30, 30]}
  - {type: directional, direction: [-1, -1, -1], intensity: [0.5, 0.5, 0.5]}
materials:
  red: {type: blinn_phong, ka: [1, 0, 0], kd: [0.7, 0.1, 0.1], ks: [0.5, 0.5, 0.5], shininess: 64}
  glass: {reflectance: [0.1, 0.1, 0.1], transmission: [0.9, 0.8, 0.7], ior: 1.33}
objects:
  - {mesh: assets/bunny.ply, material: red, name: bunny, transform: {translate: [1, 2, 3], rotate: {axis: [0, 1, 0], degrees: 90}, scale: 2.0}}
  - {primitive: sphere, radius: 0.5, center: [1, 0.5, 0], segments: 32, material: glass}
  - {primitive: plane, size: [10, 10], material: {kd: [0.5, 0.5, 0.5]}}
  - {primitive: box, size: [1, 2, 3], transform: {rotate: {euler: [90, 90, 0], order: yxz}}}
  - {primitive: cylinder, caps: false, transform: {matrix: [[1, 0, 0, 5], [0, 1, 0, 6], [0, 0, 1, 7], [0, 0, 0, 1]]}}
"""


def write_scene(folder: Path, text: str, name: str = "scene.yaml") -> Path:
    """Write a scene next to an (empty) assets/bunny.ply so mesh references resolve."""
    (folder / "assets").mkdir(parents=True, exist_ok=True)
    (folder / "assets" / "bunny.ply").write_bytes(b"")
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


def apply(m: np.ndarray, p) -> np.ndarray:
    return (m @ np.append(np.asarray(p, dtype=float), 1.0))[:3]


# ---------------------------------------------------------------- valid scenes

def test_full_scene_round_trips(tmp_path):
    scene = load_scene(write_scene(tmp_path, FULL))
    assert scene.path == tmp_path / "scene.yaml" and scene.path.is_absolute()
    assert scene.extras == {}

    r = scene.render
    assert (r.width, r.height, r.ssaa, r.seed) == (320, 200, 2, 7)
    assert r.background == (0.05, 0.05, 0.08)
    assert (r.shading, r.visibility, r.cull) == ("gouraud", "painter", "back")
    assert r.output == tmp_path / "out" / "example.png"
    assert r.location == Location(str(tmp_path / "scene.yaml"), 1, 9)

    c = scene.camera
    assert c.type == "perspective"
    assert (c.position, c.look_at, c.up) == ((0, 1, 4), (0, 0.5, 0), (0, 1, 0))
    assert (c.fov, c.near, c.far) == (40.0, 0.1, 100.0)
    assert c.location.line == 2

    amb, pt, dr = scene.lights
    assert (amb.type, amb.intensity, amb.position, amb.direction) == ("ambient", (0.1, 0.1, 0.1), None, None)
    assert (pt.type, pt.position, pt.intensity) == ("point", (3, 5, 3), (30, 30, 30))
    assert dr.type == "directional" and dr.position is None
    np.testing.assert_allclose(dr.direction, -np.ones(3) / math.sqrt(3), rtol=1e-15)
    assert [l.location.line for l in scene.lights] == [4, 5, 6]
    assert all(isinstance(x, float) for x in pt.position)

    red, glass = scene.materials["red"], scene.materials["glass"]
    assert list(scene.materials) == ["red", "glass"]
    assert (red.name, red.type, red.ka, red.kd, red.ks, red.shininess) == (
        "red", "blinn_phong", (1, 0, 0), (0.7, 0.1, 0.1), (0.5, 0.5, 0.5), 64.0)
    assert (glass.reflectance, glass.transmission, glass.ior) == ((0.1,) * 3, (0.9, 0.8, 0.7), 1.33)
    assert glass.kd == schema.Material("x").kd          # defaults from the schema
    assert red.location == Location(str(tmp_path / "scene.yaml"), 8, 8)

    bunny, sphere, plane, box, cyl = scene.objects
    assert isinstance(bunny, schema.MeshObject)
    assert bunny.path == tmp_path / "assets" / "bunny.ply"
    assert bunny.name == "bunny" and bunny.material is red
    assert bunny.location.line == 11
    # M = T R S: scale 2, rotate 90 about y (x -> -z), then translate.
    np.testing.assert_allclose(apply(bunny.transform, [1, 0, 0]), [1, 2, 3 - 2], atol=1e-12)
    np.testing.assert_allclose(apply(bunny.transform, [0, 0, 1]), [1 + 2, 2, 3], atol=1e-12)
    assert bunny.transform.dtype == np.float64 and bunny.transform.shape == (4, 4)
    assert not bunny.transform.flags.writeable

    assert isinstance(sphere, schema.PrimitiveObject) and sphere.primitive == "sphere"
    assert sphere.params == {"radius": 0.5, "center": (1, 0.5, 0), "segments": 32}
    assert sphere.material is glass and sphere.name == ""
    np.testing.assert_array_equal(sphere.transform, np.eye(4))

    assert plane.params == {"size": (10, 10), "center": (0, 0, 0), "segments": 1}
    assert plane.material.name == "objects[2].material"
    assert plane.material.kd == (0.5, 0.5, 0.5) and plane.material.ks == (0, 0, 0)
    assert plane.material.location.line == 13

    # Extrinsic yxz: about world y first, then world x.  y stays, then x turns y -> z.
    assert box.params == {"size": (1, 2, 3), "center": (0, 0, 0)}
    np.testing.assert_allclose(apply(box.transform, [0, 1, 0]), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(apply(box.transform, [1, 0, 0]), [0, 1, 0], atol=1e-12)
    assert box.material.name == "default"

    assert cyl.params == {"radius": 0.5, "height": 1.0, "center": (0, 0, 0), "segments": 48, "caps": False}
    np.testing.assert_array_equal(cyl.transform[:3, 3], [5, 6, 7])   # row-major: last column
    np.testing.assert_allclose(apply(cyl.transform, [1, 1, 1]), [6, 7, 8])


@pytest.mark.parametrize("rotate, point, expected", [
    ("{axis: [0, 1, 0], degrees: 90}", [1, 0, 0], [0, 0, -1]),
    ("{axis: [0, 1, 0], degrees: 90}", [0, 0, 1], [1, 0, 0]),
    ("{axis: [0, 0, 5], degrees: 90}", [1, 0, 0], [0, 1, 0]),          # axis normalised
    ("{axis: [1, 0, 0], degrees: 90}", [0, 1, 0], [0, 0, 1]),
    ("{euler: [90, 90, 0]}", [0, 1, 0], [1, 0, 0]),                   # xyz: x first, then y
    ("{euler: [90, 90, 0], order: xyz}", [0, 1, 0], [1, 0, 0]),
    ("{euler: [0, 0, 90], order: zyx}", [1, 0, 0], [0, 1, 0]),
    ("{axis: [1, 1, 1], degrees: 120}", [1, 0, 0], [0, 1, 0]),        # cycles the axes
])
def test_rotations(tmp_path, rotate, point, expected):
    text = f"objects: [{{primitive: box, transform: {{rotate: {rotate}}}}}]\n"
    m = load_scene(write_scene(tmp_path, text)).objects[0].transform
    np.testing.assert_allclose(apply(m, point), expected, atol=1e-12)
    np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-12)


def test_trs_order_and_per_axis_scale(tmp_path):
    text = ("objects: [{primitive: box, transform: {scale: [2, 3, 4], "
            "rotate: {axis: [0, 0, 1], degrees: 90}, translate: [1, 0, 0]}}]\n")
    m = load_scene(write_scene(tmp_path, text)).objects[0].transform
    # (1,0,0) -S-> (2,0,0) -R-> (0,2,0) -T-> (1,2,0); (0,1,0) -S-> (0,3,0) -R-> (-3,0,0) -T-> (-2,0,0)
    np.testing.assert_allclose(apply(m, [1, 0, 0]), [1, 2, 0], atol=1e-12)
    np.testing.assert_allclose(apply(m, [0, 1, 0]), [-2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(apply(m, [0, 0, 1]), [1, 0, 4], atol=1e-12)


def test_defaults(tmp_path):
    path = write_scene(tmp_path, "objects: [{primitive: sphere}, {primitive: box}, "
                                 "{primitive: plane}, {primitive: cylinder}]\n")
    scene = load_scene(path)
    assert scene.render == schema.RenderSettings()
    assert scene.render.output is None
    assert scene.camera == schema.Camera()
    assert scene.lights == () and scene.materials == {}
    sphere, box, plane, cyl = scene.objects
    assert sphere.params == {"radius": 1.0, "center": (0, 0, 0), "segments": 48}
    assert box.params == {"size": (1, 1, 1), "center": (0, 0, 0)}
    assert plane.params == {"size": (1, 1), "center": (0, 0, 0), "segments": 1}
    assert cyl.params == {"radius": 0.5, "height": 1.0, "center": (0, 0, 0), "segments": 48, "caps": True}
    for obj in scene.objects:
        assert obj.material == schema.Material(name="default")
        np.testing.assert_array_equal(obj.transform, np.eye(4))


def test_empty_sections_mean_defaults(tmp_path):
    scene = load_scene(write_scene(tmp_path, "render:\ncamera:\nlights:\nmaterials:\n"
                                             "objects: [{primitive: sphere}]\n"))
    assert scene.render == schema.RenderSettings() and scene.camera == schema.Camera()
    assert scene.lights == () and scene.materials == {}


def test_orthographic_camera(tmp_path):
    scene = load_scene(write_scene(tmp_path, "camera: {type: orthographic, height: 3.5, near: 1, far: 9}\n"
                                             "objects: [{primitive: sphere}]\n"))
    assert (scene.camera.type, scene.camera.height, scene.camera.near, scene.camera.far) == (
        "orthographic", 3.5, 1.0, 9.0)


def test_user_default_material_and_named_default(tmp_path):
    text = ("materials: {default: {kd: [0.1, 0.2, 0.3]}}\n"
            "objects: [{primitive: sphere}, {primitive: box, material: default}]\n")
    scene = load_scene(write_scene(tmp_path, text))
    assert all(o.material is scene.materials["default"] for o in scene.objects)
    scene = load_scene(write_scene(tmp_path, "objects: [{primitive: box, material: default}]\n"))
    assert scene.objects[0].material == schema.Material(name="default")


def test_shared_named_material_is_one_instance(tmp_path):
    text = "materials: {m: {}}\nobjects: [{primitive: sphere, material: m}, {primitive: box, material: m}]\n"
    a, b = load_scene(write_scene(tmp_path, text)).objects
    assert a.material is b.material


def test_relative_paths_resolve_against_scene_folder(tmp_path, monkeypatch):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "m.obj").write_text("")
    scenes = tmp_path / "scenes" / "deep"
    scenes.mkdir(parents=True)
    path = write_scene(scenes, "render: {output: ../renders/a.png}\n"
                               "objects: [{mesh: ../../meshes/m.obj}, {mesh: assets/bunny.ply}]\n")
    monkeypatch.chdir(tmp_path / "meshes")     # the working directory must not matter
    scene = load_scene(os.path.relpath(path))
    assert scene.path == path
    assert scene.render.output == tmp_path / "scenes" / "renders" / "a.png"
    assert scene.objects[0].path == tmp_path / "meshes" / "m.obj"
    assert scene.objects[1].path == scenes / "assets" / "bunny.ply"


def test_absolute_mesh_path(tmp_path):
    mesh = tmp_path / "abs.stl"
    mesh.write_text("")
    scene = load_scene(write_scene(tmp_path / "s", f"objects: [{{mesh: '{mesh}'}}]\n"))
    assert scene.objects[0].path == mesh


def test_overrides(tmp_path, monkeypatch):
    path = write_scene(tmp_path / "scene", FULL)
    monkeypatch.chdir(tmp_path)
    scene = load_scene(path, width=64, height=32, ssaa=4, shading="flat", visibility="zbuffer",
                       cull="none", output="cli/out.png", seed=3)
    r = scene.render
    assert (r.width, r.height, r.ssaa, r.shading, r.visibility, r.cull, r.seed) == (
        64, 32, 4, "flat", "zbuffer", "none", 3)
    assert r.output == tmp_path / "cli" / "out.png"        # relative to the cwd
    assert r.background == (0.05, 0.05, 0.08)               # untouched
    assert r.location.line == 1
    # None means "not given".
    assert load_scene(path, width=None, output=None).render == load_scene(path).render
    assert load_scene(path, output=Path("x.exr")).render.output == tmp_path / "x.exr"


@pytest.mark.parametrize("kwargs, key, fragment", [
    ({"ssaa": 32}, "--ssaa", "expected an integer in [1, 16], got 32"),
    ({"ssaa": 2.0}, "--ssaa", "expected an integer"),
    ({"width": 0}, "--width", "expected an integer in [1, 32768]"),
    ({"height": True}, "--height", "booleans are not numbers"),
    ({"shading": "phogn"}, "--shading", "did you mean 'phong'?"),
    ({"visibility": "ray"}, "--visibility", "expected one of zbuffer, painter"),
    ({"cull": "front"}, "--cull", "expected one of none, back"),
    ({"output": ""}, "--output", "expected a path"),
    ({"seed": -1}, "--seed", "expected an integer in [0, 2**63 - 1]"),
])
def test_bad_overrides(tmp_path, kwargs, key, fragment):
    path = write_scene(tmp_path, FULL)
    with pytest.raises(SceneError) as info:
        load_scene(path, **kwargs)
    err = info.value
    assert err.key == key and err.location is None
    assert fragment in err.message
    assert str(err).startswith(f"{key}: ")


def test_unknown_override_is_a_programmer_error(tmp_path):
    with pytest.raises(TypeError):
        load_scene(write_scene(tmp_path, FULL), background=[1, 1, 1])


def test_yaml_conveniences(tmp_path):
    text = """\
materials:
  base: &base {kd: [0.2, 0.3, 0.4], shininess: 8}
  shiny: {<<: *base, shininess: 1e3}
camera: {far: 2e+3, position: [0, 0, 1.5e1]}
objects:
  - {primitive: sphere, name: 2024-01-01, material: shiny, center: &c [1, 2, 3]}
  - {primitive: box, center: *c}
"""
    scene = load_scene(write_scene(tmp_path, text))
    shiny = scene.materials["shiny"]
    assert shiny.kd == (0.2, 0.3, 0.4) and shiny.shininess == 1000.0   # own key wins over <<
    assert scene.camera.far == 2000.0 and scene.camera.position == (0, 0, 15)
    assert scene.objects[0].name == "2024-01-01"
    assert scene.objects[1].params["center"] == (1, 2, 3)


def test_error_names_the_path_as_given(tmp_path, monkeypatch):
    write_scene(tmp_path, "render: {width: -1}\n", name="rel.yaml")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SceneError) as info:
        load_scene("rel.yaml")
    assert str(info.value) == "rel.yaml:1:17: render.width: expected an integer in [1, 32768], got -1"


def test_missing_mesh_names_absolute_path(tmp_path, monkeypatch):
    write_scene(tmp_path, "objects:\n  - {primitive: box}\n  - {mesh: ../gone/bunny.obj}\n")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SceneError) as info:
        load_scene("scene.yaml")
    err = info.value
    assert err.key == "objects[1].mesh"
    assert err.location == Location("scene.yaml", 3, 12)
    assert f"mesh file not found: {tmp_path.parent / 'gone' / 'bunny.obj'}" in err.message


def test_mesh_path_that_is_a_folder(tmp_path):
    path = write_scene(tmp_path, "objects: [{mesh: assets}]\n")
    with pytest.raises(SceneError, match="mesh file is not a file: "):
        load_scene(path)


def test_missing_and_unreadable_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SceneError, match="scene file not found: 'nope.yaml'"):
        load_scene("nope.yaml")
    with pytest.raises(SceneError, match="cannot read scene file"):
        load_scene(tmp_path)
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"render: {}\n# caf\xe9\n")
    with pytest.raises(SceneError) as info:
        load_scene(bad)
    assert info.value.location == Location(str(bad), 2, 6)
    assert "not UTF-8" in info.value.message


def test_bom_is_accepted(tmp_path):
    path = tmp_path / "bom.yaml"
    path.write_bytes("\ufeffobjects: [{primitive: sphere}]\n".encode("utf-8"))
    assert load_scene(path).objects[0].primitive == "sphere"


def test_documented_example_loads(tmp_path):
    doc = (REPO / "docs" / "scene-format.md").read_text(encoding="utf-8")
    example = re.search(r"## Complete example\s+```yaml\n(.*?)```", doc, re.S).group(1)
    scene = load_scene(write_scene(tmp_path, example))
    assert len(scene.objects) == 5 and len(scene.lights) == 3
    assert scene.objects[3].transform[0, 3] == 1.5


def test_only_the_loader_imports_yaml():
    pattern = re.compile(r"^\s*(import yaml|from yaml\b)", re.M)
    importers = [p.relative_to(REPO).as_posix() for p in (REPO / "cgrender").rglob("*.py")
                 if pattern.search(p.read_text(encoding="utf-8"))]
    assert importers == ["cgrender/scene/located.py"]


# ---------------------------------------------------------------- broken scenes

NUL = None   # location None: the error has no file position

BROKEN = [
    # --- render
    ("render: {width: 0}\n", "render.width", (1, 17), "expected an integer in [1, 32768], got 0"),
    ("render: {width: 64.5}\n", "render.width", (1, 17), "expected an integer in [1, 32768], got 64.5"),
    ("render: {width: true}\n", "render.width", (1, 17), "got true (booleans are not numbers)"),
    ("render: {height: 40000}\n", "render.height", (1, 18), "got 40000"),
    ("render: {ssaa: 17}\n", "render.ssaa", (1, 16), "expected an integer in [1, 16], got 17"),
    ("render: {ssaa: '2'}\n", "render.ssaa", (1, 16), "got '2'"),
    ("render: {seed: -1}\n", "render.seed", (1, 16), "expected an integer in [0, 2**63 - 1]"),
    ("render: {shading: phogn}\n", "render.shading", (1, 19),
     "expected one of flat, gouraud, phong, got 'phogn' (did you mean 'phong'?)"),
    ("render: {visibility: raytrace}\n", "render.visibility", (1, 22), "expected one of zbuffer, painter"),
    ("render: {cull: front}\n", "render.cull", (1, 16), "expected one of none, back, got 'front'"),
    ("render: {background: [0, 0]}\n", "render.background", (1, 22),
     "expected 3 numbers >= 0, got a list of 2 items"),
    ("render: {background: [0, -1, 0]}\n", "render.background[1]", (1, 26), "expected a number >= 0, got -1"),
    ("render: {background: red}\n", "render.background", (1, 22), "expected 3 numbers >= 0, got 'red'"),
    ("render: {output: 5}\n", "render.output", (1, 18), "expected a path (a non-empty string), got 5"),
    ("render: {wdth: 3}\n", "render.wdth", (1, 10),
     "unknown key 'wdth' for render settings (did you mean 'width'?); allowed keys: accel, background, cull,"),
    ("render: [1, 2]\n", "render", (1, 9), "expected a mapping (render settings), got a list of 2 items"),
    ("rendr: {}\n", "rendr", (1, 1), "unknown key 'rendr' for a scene (did you mean 'render'?)"),
    # --- camera
    ("camera: {type: orthographic, fov: 30}\n", "camera.fov", (1, 30),
     "unknown key 'fov' for an orthographic camera ('fov' is only for perspective cameras)"),
    ("camera: {height: 3}\n", "camera.height", (1, 10),
     "unknown key 'height' for a perspective camera ('height' is only for orthographic cameras)"),
    ("camera: {fvo: 30}\n", "camera.fvo", (1, 10), "(did you mean 'fov'?); allowed keys: far, fov, look_at,"),
    ("camera: {type: fisheye}\n", "camera.type", (1, 16), "expected one of perspective, orthographic"),
    ("camera: {fov: 180}\n", "camera.fov", (1, 15), "expected a number in (0, 180), got 180"),
    ("camera: {fov: .nan}\n", "camera.fov", (1, 15), "expected a finite number in (0, 180), got .nan"),
    ("camera: {fov: 45deg}\n", "camera.fov", (1, 15), "expected a number in (0, 180), got '45deg'"),
    ("camera: {type: orthographic, height: 0}\n", "camera.height", (1, 38), "expected a number > 0, got 0"),
    ("camera: {near: 0}\n", "camera.near", (1, 16), "expected a number > 0, got 0"),
    ("camera: {near: 1, far: 0.5}\n", "camera.far", (1, 24), "expected a number > near (1), got 0.5"),
    ("camera: {near: 2000}\n", "camera.near", (1, 16), "less than far (1000)"),
    ("camera: {position: [0, 1, .inf]}\n", "camera.position[2]", (1, 27), "expected a finite number, got .inf"),
    ("camera: {position: [0, 0, 0], look_at: [0, 0, 0]}\n", "camera", (1, 9), "position and look_at coincide"),
    ("camera: {position: [0, 5, 0]}\n", "camera", (1, 9), "up vector is parallel to the viewing direction"),
    ("camera: {up: [0, 0, 0]}\n", "camera.up", (1, 14), "the up vector must be nonzero"),
    ("camera:\n  up: [0, 1]\n", "camera.up", (2, 7), "expected 3 numbers, got a list of 2 items"),
    ("camera: {position: [0, 0, 1e300]}\n", "camera.position[2]", (1, 27), "at most 3.403e+38 (float32)"),
    ("camera: {up: [0, 1e300, 0]}\n", "camera.up[1]", (1, 18), "at most 3.403e+38 (float32)"),
    # --- lights
    ("lights: [{type: point, position: [0, 1, 0], direction: [1, 1, 1]}]\n", "lights[0].direction", (1, 45),
     "unknown key 'direction' for a point light ('direction' is only for directional lights)"),
    ("lights: [{type: spot}]\n", "lights[0].type", (1, 17),
     "expected one of ambient, point, directional, area, got 'spot' (did you mean 'point'?)"),
    ("lights: [{intensity: [1, 1, 1]}]\n", "lights[0].type", (1, 10), "missing required key 'type'"),
    ("lights: [{type: point}]\n", "lights[0].position", (1, 10),
     "missing required key 'position' for a point light"),
    ("lights:\n  - {type: ambient}\n  - {type: directional, direction: [0, 0, 0]}\n", "lights[1].direction",
     (3, 36), "the direction must be nonzero"),
    ("lights: [{type: ambient, intensity: [1, -1, 1]}]\n", "lights[0].intensity[1]", (1, 41),
     "expected a number >= 0, got -1"),
    ("lights: [{type: ambient, intensty: [1, 1, 1]}]\n", "lights[0].intensty", (1, 26),
     "(did you mean 'intensity'?)"),
    ("lights: {type: ambient}\n", "lights", (1, 9), "expected a list of lights, got a mapping"),
    ("lights: [ambient]\n", "lights[0]", (1, 10), "expected a mapping (a light), got 'ambient'"),
    # --- materials
    ("materials: {red: {kd: red}}\n", "materials.red.kd", (1, 23), "expected 3 numbers >= 0, got 'red'"),
    ("materials:\n  red:\n    shininess: -1\n", "materials.red.shininess", (3, 16), "expected a number >= 0, got -1"),
    ("materials: {m: {ior: 0}}\n", "materials.m.ior", (1, 22), "expected a number > 0, got 0"),
    ("materials: {m: {reflectance: [0, 2, 0]}}\n", "materials.m.reflectance[1]", (1, 34),
     "expected a number in [0, 1], got 2"),
    ("materials: {m: {type: lambert}}\n", "materials.m.type", (1, 23), "expected one of blinn_phong, got 'lambert'"),
    ("materials: {m: {diffuse: [1, 1, 1]}}\n", "materials.m.diffuse", (1, 17),
     "unknown key 'diffuse' for a material; allowed keys: bump, displacement, ior, ka, kd, ke, ks, "
     "normal_map, reflectance, shininess, transmission, type"),
    ("materials: [red]\n", "materials", (1, 12), "expected a mapping of material names to materials"),
    ("materials: {m: [1]}\n", "materials.m", (1, 16), "expected a mapping (a material), got a list of 1 item"),
    # --- objects
    ("objects: []\n", "objects", (1, 10), "scene has no objects"),
    ("render: {width: 4}\n", "objects", NUL, "scene has no objects"),
    ("objects: {primitive: sphere}\n", "objects", (1, 10), "expected a list of objects, got a mapping"),
    ("objects: [sphere]\n", "objects[0]", (1, 11), "expected a mapping (an object), got 'sphere'"),
    ("objects: [{primitive: sphere, mesh: assets/bunny.ply}]\n", "objects[0]", (1, 11),
     "exactly one kind key, got several: mesh, primitive"),
    ("objects: [{name: x}]\n", "objects[0]", (1, 11), "exactly one kind key, got none of them"),
    ("objects: [{primitive: cone}]\n", "objects[0].primitive", (1, 23),
     "expected one of sphere, box, plane, cylinder, got 'cone'"),
    ("objects: [{primitive: spere}]\n", "objects[0].primitive", (1, 23), "(did you mean 'sphere'?)"),
    ("objects: [{primitive: sphere, size: [1, 1, 1]}]\n", "objects[0].size", (1, 31),
     "unknown key 'size' for a sphere primitive ('size' is only for box, plane primitives)"),
    ("objects: [{mesh: assets/bunny.ply, radius: 2}]\n", "objects[0].radius", (1, 36),
     "unknown key 'radius' for a mesh object ('radius' is only for sphere, cylinder primitives)"),
    ("objects: [{primitive: box, radus: 2}]\n", "objects[0].radus", (1, 28), "unknown key 'radus' for a box primitive"),
    ("objects: [{primitive: sphere, radius: 0}]\n", "objects[0].radius", (1, 39), "expected a number > 0, got 0"),
    ("objects: [{primitive: sphere, segments: 2}]\n", "objects[0].segments", (1, 41),
     "expected an integer in [3, 4096], got 2"),
    ("objects: [{primitive: plane, size: [1, 1, 1]}]\n", "objects[0].size", (1, 36),
     "expected 2 numbers > 0, got a list of 3 items"),
    ("objects: [{primitive: cylinder, caps: 1}]\n", "objects[0].caps", (1, 39), "expected true or false, got 1"),
    ("objects: [{primitive: box, name: [1]}]\n", "objects[0].name", (1, 34), "expected a non-empty string"),
    ("materials: {red: {}}\nobjects: [{primitive: sphere, material: rde}]\n", "objects[0].material", (2, 41),
     "unknown material 'rde' (did you mean 'red'?); defined materials: default, red"),
    ("objects: [{primitive: sphere, material: [1]}]\n", "objects[0].material", (1, 41),
     "expected a material name or a material mapping, got a list of 1 item"),
    ("objects:\n  - {primitive: box}\n  - {primitive: box, material: {kd: [1, 1, true]}}\n",
     "objects[1].material.kd[2]", (3, 44), "expected a number >= 0, got true (booleans are not numbers)"),
    ("objects: [{primitive: box, material: {kd: [1, 1, 1], kd: [0, 0, 0]}}]\n", "objects[0].material.kd", (1, 54),
     "duplicate key 'kd' (first given at line 1, column 39)"),
    # --- transforms
    ("objects: [{primitive: box, transform: {translat: [1, 2, 3]}}]\n", "objects[0].transform.translat", (1, 40),
     "unknown key 'translat' for a transform (did you mean 'translate'?)"),
    ("objects: [{primitive: box, transform: [1, 2, 3]}]\n", "objects[0].transform", (1, 39),
     "expected a mapping (a transform), got a list of 3 items"),
    ("objects: [{primitive: box, transform: {translate: [1, 2, .nan]}}]\n", "objects[0].transform.translate[2]",
     (1, 58), "expected a finite number, got .nan"),
    ("objects: [{primitive: box, transform: {rotate: {axis: [0, 0, 0], degrees: 3}}}]\n",
     "objects[0].transform.rotate.axis", (1, 55), "the rotation axis must be nonzero"),
    ("objects: [{primitive: box, transform: {rotate: {axis: [0, 1, 0]}}}]\n",
     "objects[0].transform.rotate.degrees", (1, 48), "missing required key 'degrees'"),
    ("objects: [{primitive: box, transform: {rotate: {axis: [0, 1, 0], degree: 3}}}]\n",
     "objects[0].transform.rotate.degree", (1, 66), "(did you mean 'degrees'?)"),
    ("objects: [{primitive: box, transform: {rotate: {axis: [0, 1, 0], degrees: 3, euler: [1, 2, 3]}}}]\n",
     "objects[0].transform.rotate", (1, 48), "either {axis, degrees} or {euler, order}, not both"),
    ("objects: [{primitive: box, transform: {rotate: {euler: [1, 2, 3], order: xxy}}}]\n",
     "objects[0].transform.rotate.order", (1, 74), "expected one of xyz, xzy, yxz, yzx, zxy, zyx, got 'xxy'"),
    ("objects: [{primitive: box, transform: {rotate: {order: xyz}}}]\n",
     "objects[0].transform.rotate.euler", (1, 48), "missing required key 'euler'"),
    ("objects: [{primitive: box, transform: {rotate: {}}}]\n", "objects[0].transform.rotate", (1, 48),
     "a rotation needs 'axis' and 'degrees', or 'euler'"),
    ("objects: [{primitive: box, transform: {scale: -1}}]\n", "objects[0].transform.scale", (1, 47),
     "expected a number > 0 or 3 numbers > 0, got -1"),
    ("objects: [{primitive: box, transform: {scale: [1, 0, 1]}}]\n", "objects[0].transform.scale[1]", (1, 51),
     "expected a number > 0, got 0"),
    ("objects: [{primitive: box, transform: {scale: false}}]\n", "objects[0].transform.scale", (1, 47),
     "got false (booleans are not numbers)"),
    ("objects: [{primitive: box, transform: {scale: 1e-320}}]\n", "objects[0].transform", (1, 39),
     "the transform is not invertible"),
    ("objects: [{primitive: box, transform: {translate: [1, 0, 0], matrix: []}}]\n", "objects[0].transform",
     (1, 39), "'matrix' cannot be combined with 'translate'"),
    ("objects: [{primitive: box, transform: {matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]}}]\n",
     "objects[0].transform.matrix", (1, 48), "expected 4 rows of 4 numbers (row-major), got a list of 3 items"),
    ("objects: [{primitive: box, transform: {matrix: [[1, 0, 0, 0], [0, 1, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}}]\n",
     "objects[0].transform.matrix[1]", (1, 63), "expected 4 numbers, got a list of 3 items"),
    ("objects: [{primitive: box, transform: {matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]}}]\n",
     "objects[0].transform.matrix[3]", (1, 91), "the last row must be [0, 0, 0, 1] (affine transforms only), got [0, 0, 1, 1]"),
    ("objects: [{primitive: box, transform: {matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]]}}]\n",
     "objects[0].transform.matrix", (1, 48), "the matrix is not invertible"),
    ("objects: [{primitive: box, transform: {matrix: [[.nan, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}}]\n",
     "objects[0].transform.matrix[0][0]", (1, 50), "expected a finite number, got .nan"),
    # --- YAML level
    ("render: {width: 4, width: 5}\n", "render.width", (1, 20), "duplicate key 'width' (first given at line 1, column 10)"),
    ("render: [1, 2\n", None, (2, 1), "invalid YAML: expected ',' or ']'"),
    ("render:\n\twidth: 4\n", None, (2, 1), "invalid YAML: found character '\\t' that cannot start any token"),
    ("render: {}\n---\nobjects: []\n", None, (2, 1), "invalid YAML: expected a single document in the stream, but found another document"),
    ("render: {width: 4}\x07\n", None, (1, 19), "invalid YAML: special characters are not allowed"),
    ("", None, (1, 1), "the scene file is empty"),
    ("# only a comment\n", None, (1, 1), "the scene file is empty"),
    ("- 1\n- 2\n", None, (1, 1), "the top level of a scene must be a mapping with the sections render, camera"),
    ("hello\n", None, (1, 1), "got 'hello'"),
    ("render: !!python/object:os.system {}\n", "render", (1, 9), "unsupported YAML tag '!!python/object:os.system'"),
    ("camera: {fov: !deg 30}\n", "camera.fov", (1, 15), "unsupported YAML tag '!deg'"),
    ("render: {width: !!binary aGk=}\n", "render.width", (1, 17), "unsupported YAML tag '!!binary'"),
    ("render: {width: !!int abc}\n", "render.width", (1, 17), "'abc' is not a valid !!int value"),
    ("render: &r {a: *r}\n", "render.a", (1, 9), "recursive YAML alias"),
    ("[1]: 3\n", None, (1, 1), "mapping keys must be plain strings"),
    ("render: {<<: [1]}\n", "render", (1, 15), "a merge key '<<' needs a mapping or a list of mappings"),
    ("render: &r {<<: *r}\n", "render", (1, 9), "recursive YAML alias"),
]


@pytest.mark.parametrize("text, key, where, fragment", BROKEN, ids=[f"{i}:{c[1]}" for i, c in enumerate(BROKEN)])
def test_broken_scene(tmp_path, text, key, where, fragment):
    path = write_scene(tmp_path, text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    err = info.value
    assert err.key == key
    if where is None:
        assert err.location is None
    else:
        assert err.location == Location(str(path), *where)
    assert fragment in err.message, err.message
    # The printed form is file:line:col: key: message.
    parts = ([str(err.location)] if err.location else []) + ([key] if key else []) + [err.message]
    assert str(err) == ": ".join(parts)


def test_enough_broken_cases():
    assert len(BROKEN) >= 40


# ---------------------------------------------------------------- fuzz

BASE = yaml.safe_load(FULL)
WORDS = ["width", "height", "ssaa", "fov", "type", "point", "directional", "ambient", "perspective",
         "orthographic", "sphere", "box", "plane", "cylinder", "matrix", "rotate", "axis", "degrees",
         "euler", "order", "scale", "translate", "kd", "material", "red", "mesh", "primitive", "caps",
         "position", "direction", "intensity", "<<", "xyz", "phong", "back", "objects", "lights"]
scalars = (st.none() | st.booleans() | st.integers(-10, 10) | st.integers(-(10**30), 10**30)
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=6) | st.sampled_from(WORDS))
values = st.recursive(scalars, lambda kids: st.lists(kids, max_size=5)
                      | st.dictionaries(st.sampled_from(WORDS) | st.text(max_size=4), kids, max_size=3),
                      max_leaves=10)


def _slots(node, out):
    """Every (container, key) pair in a parsed YAML document."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        out.append((node, k))
        _slots(v, out)
    return out


def _mutate(doc, data):
    slots = _slots(doc, [])
    if not slots:
        return
    container, k = data.draw(st.sampled_from(slots))
    op = data.draw(st.sampled_from(["replace", "delete", "insert"]))
    if op == "replace":
        container[k] = data.draw(values)
    elif op == "delete":
        del container[k]
    elif isinstance(container[k], dict):
        container[k][data.draw(st.sampled_from(WORDS) | st.text(max_size=4))] = data.draw(values)
    elif isinstance(container[k], list):
        container[k].insert(data.draw(st.integers(0, len(container[k]))), data.draw(values))


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    write_scene(folder, FULL)
    return folder


@pytest.mark.filterwarnings("error")     # numpy overflow warnings would reach the user
@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_fuzz_mutated_scenes_load_or_raise_scene_error(fuzz_dir, data):
    doc = copy.deepcopy(BASE)
    for _ in range(data.draw(st.integers(1, 4))):
        _mutate(doc, data)
    text = yaml.safe_dump(doc, default_flow_style=data.draw(st.booleans()), allow_unicode=True)
    if data.draw(st.booleans()):   # and sometimes a raw text edit, for syntax errors
        i = data.draw(st.integers(0, len(text)))
        j = data.draw(st.integers(i, min(len(text), i + 4)))
        text = text[:i] + data.draw(st.text(max_size=3) | st.sampled_from(["[", "{", ":", "&a", "*a", "!x", "\t"])) + text[j:]
    path = fuzz_dir / "scene.yaml"
    path.write_text(text, encoding="utf-8")
    try:
        scene = load_scene(path)
    except SceneError as e:
        assert e.message and str(e)
    else:
        assert isinstance(scene, schema.Scene) and scene.objects
        for obj in scene.objects:
            assert obj.transform.shape == (4, 4) and np.isfinite(obj.transform).all()
