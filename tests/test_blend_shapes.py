"""Blend shapes (cgrender.animation.blend_shapes) and their scene keys: base + sum w_i
(target_i - base) on hand-made OBJ files, keyframed weights 0 / 1 / 0.5, normals blended
or recomputed, topology errors, glTF clip / morph-target keys in the loader, --time and
--frame on the command line."""
import math
from pathlib import Path

import numpy as np
import pytest

from cgrender.animation import blend_shapes as B
from cgrender.animation import gltf_animation as G
from cgrender.errors import CgrenderError, MeshError
from cgrender.scene.build import object_geometry
from cgrender.scene.loader import load_scene

ROOT = Path(__file__).resolve().parent.parent
QUAD = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)


def _obj(path, verts, faces=((1, 2, 3), (1, 3, 4)), normals=None):
    lines = [f"v {x} {y} {z}" for x, y, z in verts]
    if normals is not None:
        lines += [f"vn {x} {y} {z}" for x, y, z in normals]
        lines += ["f " + " ".join(f"{i}//{i}" for i in f) for f in faces]
    else:
        lines += ["f " + " ".join(str(i) for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_blend_formula():
    t1 = QUAD + [[0, 0, 0], [0, 0, 0], [0, 0, 2], [0, 0, 0]]
    t2 = QUAD + [[0, 0, 0], [0, 4, 0], [0, 0, 0], [0, 0, 0]]
    np.testing.assert_array_equal(B.blend(QUAD, [t1, t2], [0, 0]), QUAD)
    np.testing.assert_array_equal(B.blend(QUAD, [t1, t2], [1, 0]), t1)
    got = B.blend(QUAD, [t1, t2], [0.5, 0.25])
    np.testing.assert_allclose(got, QUAD + [[0, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0]])
    n = B.blend_normals(np.tile([0, 0, 1.0], (4, 1)), [np.tile([1, 0, 0.0], (4, 1))], [0.5])
    np.testing.assert_allclose(n, np.tile([math.sqrt(0.5), 0, math.sqrt(0.5)], (4, 1)))


def _scene(tmp_path, objects: str, extra: str = "") -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(f"""\
render: {{width: 16, height: 12}}
animation: {{fps: 4}}
camera: {{position: [0.5, 0.5, 4], look_at: [0.5, 0.5, 0], fov: 40}}
lights: [{{type: point, position: [0, 2, 5], intensity: [20, 20, 20]}}]
{extra}objects:
{objects}
""")
    return p


OBJ_OBJECT = """\
  - mesh: base.obj
    blend_shapes:
      lift: {target: lift.obj, weight: {keys: [[0, 0], [1, 1], [2, 0.5]]}}
"""


def test_obj_targets_with_keyframed_weights_0_1_half(tmp_path):
    _obj(tmp_path / "base.obj", QUAD)
    lifted = QUAD.copy()
    lifted[2] = [1, 1, 1]
    _obj(tmp_path / "lift.obj", lifted)
    path = _scene(tmp_path, OBJ_OBJECT)
    for t, w in ((0.0, 0.0), (1.0, 1.0), (2.0, 0.5)):
        sc = load_scene(path, time=t)
        assert sc.objects[0].blend_shapes[0].weight == pytest.approx(w)
        p, f, n, _ = object_geometry(sc.objects[0])
        want = QUAD.copy()
        want[2, 2] = w
        np.testing.assert_allclose(p, want, atol=1e-12)
        # no vertex normals in the files: recomputed from the blended positions; vertex 1
        # lies on triangle (0, 1, 2) only: normal of (1, 0, 0) x (1, 1, w)
        c = np.cross([1, 0, 0], [1, 1, w])
        np.testing.assert_allclose(n[1], c / np.linalg.norm(c), atol=1e-9)
    # the keys set the scene's time range
    assert load_scene(path).animation.time_range == (0.0, 2.0)


def test_target_normals_are_blended(tmp_path):
    up = np.tile([0, 0, 1.0], (4, 1))
    side = np.tile([1, 0, 0.0], (4, 1))
    _obj(tmp_path / "base.obj", QUAD, normals=up)
    _obj(tmp_path / "lift.obj", QUAD + [0, 0, 1], normals=side)
    sc = load_scene(_scene(tmp_path, OBJ_OBJECT), time=2.0)
    p, f, n, _ = object_geometry(sc.objects[0])
    np.testing.assert_allclose(p[:, 2], 0.5, atol=1e-6)
    np.testing.assert_allclose(n, np.tile([math.sqrt(0.5), 0, math.sqrt(0.5)], (4, 1)), atol=1e-6)


def test_different_topology_is_a_clear_error(tmp_path):
    _obj(tmp_path / "base.obj", QUAD)
    _obj(tmp_path / "lift.obj", QUAD, faces=((1, 2, 3),))
    sc = load_scene(_scene(tmp_path, OBJ_OBJECT), time=1.0)
    with pytest.raises(MeshError, match=r"blend shape 'lift': .*lift.obj has a different topology"):
        object_geometry(sc.objects[0])
    _obj(tmp_path / "lift.obj", QUAD, faces=((1, 2, 4), (2, 3, 4)))
    with pytest.raises(MeshError, match="faces differ"):
        object_geometry(load_scene(_scene(tmp_path, OBJ_OBJECT), time=1.0).objects[0])


def _gltf(tmp_path):
    """A quad with morph target 'lift' and a clip 'Lift' over 2 s (weights 0 -> 1)."""
    w = G.Writer()
    prim = {"attributes": {"POSITION": w.accessor(QUAD.astype(np.float32), "VEC3", minmax=True)},
            "indices": w.accessor(np.array([0, 1, 2, 0, 2, 3], np.uint16), "SCALAR", component=5123),
            "targets": [{"POSITION": w.accessor(np.array([[0, 0, 0], [0, 0, 0], [0, 0, 1], [0, 0, 0]],
                                                         np.float32), "VEC3", minmax=True)}]}
    w.doc["meshes"] = [{"primitives": [prim], "extras": {"targetNames": ["lift"]}}]
    w.doc["nodes"] = [{"mesh": 0}]
    w.doc["scenes"] = [{"nodes": [0]}]
    inp = w.accessor(np.array([0, 2], np.float32), "SCALAR", minmax=True)
    out = w.accessor(np.array([0, 1], np.float32), "SCALAR")
    w.doc["animations"] = [{"name": "Lift", "samplers": [{"input": inp, "output": out}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}]
    return w.save(tmp_path / "quad.glb")


@pytest.mark.parametrize("wrap,time,weight", [("clamp", 1.0, 0.5), ("clamp", 3.0, 1.0),
                                              ("loop", 3.0, 0.5), ("loop", 0.5, 0.25)])
def test_gltf_clip_in_a_scene(tmp_path, wrap, time, weight):
    _gltf(tmp_path)
    path = _scene(tmp_path, f"  - {{mesh: quad.glb, animation: {{clip: Lift, wrap: {wrap}}}}}")
    sc = load_scene(path, time=time)
    assert sc.animation.time_range == (0.0, 2.0)
    p = object_geometry(sc.objects[0])[0]
    assert p[2, 2] == pytest.approx(weight, abs=1e-6)


def test_gltf_start_and_weight_override(tmp_path):
    _gltf(tmp_path)
    path = _scene(tmp_path, "  - {mesh: quad.glb, animation: {clip: Lift, start: 1}}")
    assert object_geometry(load_scene(path, time=2.0).objects[0])[0][2, 2] == pytest.approx(0.5)
    path = _scene(tmp_path, "  - {mesh: quad.glb, animation: {clip: Lift},\n"
                            "     blend_shapes: {lift: {keys: [[0, 0.1], [4, 0.3]]}}}")
    assert object_geometry(load_scene(path, time=2.0).objects[0])[0][2, 2] == pytest.approx(0.2)


@pytest.mark.parametrize("obj,fragment", [
    ("{mesh: quad.glb, animation: {clip: Lfit}}", "has no animation 'Lfit' (did you mean 'Lift'?)"),
    ("{mesh: quad.glb, blend_shapes: {lfit: 1}}", "has no morph target 'lfit'"),
    ("{mesh: quad.glb, blend_shapes: {lift: {target: base.obj, weight: 1}}}", "own morph targets"),
    ("{mesh: base.obj, animation: {clip: Lift}}", "is not .gltf / .glb"),
    ("{mesh: base.obj, blend_shapes: {lift: 1}}", "needs a 'target' mesh file"),
    ("{mesh: base.obj, blend_shapes: {lift: {target: nope.obj, weight: 1}}}", "target not found"),
    ("{mesh: quad.glb, animation: {clip: Lift, wrap: bounce}}", "bounce"),
    ("{mesh: quad.glb, animation: {clip: Lift}, subdivide: {levels: 1}}", "cannot be combined"),
])
def test_scene_key_errors(tmp_path, obj, fragment):
    _gltf(tmp_path)
    _obj(tmp_path / "base.obj", QUAD)
    with pytest.raises(CgrenderError, match=r"s\.yaml:\d+") as e:
        load_scene(_scene(tmp_path, f"  - {obj}"))
    assert fragment in str(e.value)


def _cli(*args):
    """The command line's ``main`` in this process -> click's Result (exit_code, stdout,
    stderr)."""
    from click.testing import CliRunner

    from cgrender.cli import main
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def test_cli_time_and_frame(tmp_path):
    _gltf(tmp_path)
    path = _scene(tmp_path, "  - {mesh: quad.glb, animation: {clip: Lift}}")
    from cgrender.film.image_io import read_image

    a, b, c = tmp_path / "a.png", tmp_path / "b.png", tmp_path / "c.png"
    assert _cli("raster", str(path), "--frame", "6", "-o", str(a), "-q").exit_code == 0
    assert _cli("raster", str(path), "--time", "1.5", "-o", str(b), "-q").exit_code == 0
    assert _cli("raster", str(path), "-o", str(c), "-q").exit_code == 0
    ia, ib, ic = (read_image(p).rgb for p in (a, b, c))
    np.testing.assert_array_equal(ia, ib)           # frame 6 at 4 fps = 1.5 s
    assert np.abs(ia - ic).max() > 0.01             # the quad's corner moved
    r = _cli("trace", str(path), "--time", "1", "--frame", "2", "-o", str(a))
    assert r.exit_code == 2 and "--time or --frame, not both" in r.stderr
    info = _cli("info", str(path))
    assert "clip Lift  2 s  (playing, clamp)" in info.stdout, info.stdout
