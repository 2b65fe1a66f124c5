"""glTF animation (cgrender.animation.gltf_animation): the spec's three interpolation modes
on three keys against values worked out by hand from the spec's formulas, slerp's shortest
arc, skins with inverse bind matrices, morph weights 0 / 1 / 0.5, clip wrapping, errors."""
import math

import numpy as np
import pytest

from cgrender.animation import gltf_animation as G
from cgrender.errors import MeshError

TIMES = [0.0, 1.0, 3.0]


def _triangle(w: G.Writer):
    pos = w.accessor(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32), "VEC3", minmax=True)
    return {"primitives": [{"attributes": {"POSITION": pos}}]}


def _node_file(tmp_path, path, values, interp, name="f.gltf", node_extra=None):
    """A node with a triangle whose ``path`` is animated by one sampler on TIMES."""
    w = G.Writer()
    w.doc["meshes"] = [_triangle(w)]
    w.doc["nodes"] = [{"mesh": 0, **(node_extra or {})}]
    w.doc["scenes"] = [{"nodes": [0]}]
    width = {"translation": "VEC3", "scale": "VEC3", "rotation": "VEC4"}[path]
    inp = w.accessor(np.array(TIMES, np.float32), "SCALAR", minmax=True)
    out = w.accessor(np.asarray(values, np.float32), width)
    w.doc["animations"] = [{"name": "Move", "samplers": [{"input": inp, "output": out, "interpolation": interp}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": path}}]}]
    return G.load(w.save(tmp_path / name))


def _translation(asset, t):
    return G.evaluate(asset, asset.clips[0], t).world[0, :3, 3]


V = np.array([[0, 0, 0], [2, 4, 0], [2, 0, 6]], float)


def test_linear_translation(tmp_path):
    a = _node_file(tmp_path, "translation", V, "LINEAR")
    assert [c.name for c in a.clips] == ["Move"] and a.clips[0].duration == 3.0
    # s = (t - t_k) / (t_{k+1} - t_k): t = 0.5 -> s = 0.5 of v0..v1; t = 2 -> s = 0.5 of v1..v2
    np.testing.assert_allclose(_translation(a, 0.5), [1, 2, 0], atol=1e-6)
    np.testing.assert_allclose(_translation(a, 2.0), [2, 2, 3], atol=1e-6)
    np.testing.assert_allclose(_translation(a, 2.5), [2, 1, 4.5], atol=1e-6)
    # outside the keys: the first / last value
    np.testing.assert_allclose(_translation(a, -1.0), V[0], atol=1e-6)
    np.testing.assert_allclose(_translation(a, 5.0), V[2], atol=1e-6)


def test_step_translation(tmp_path):
    a = _node_file(tmp_path, "translation", V, "STEP")
    for t, k in ((0.0, 0), (0.99, 0), (1.0, 1), (2.9, 1), (3.0, 2), (7.0, 2)):
        np.testing.assert_allclose(_translation(a, t), V[k], atol=1e-6, err_msg=str(t))


def test_cubicspline_translation_tangents_scaled_by_the_key_interval(tmp_path):
    # per key: in-tangent a_k, value v_k, out-tangent b_k; a_0 and b_2 (9s) must be ignored
    out = np.array([[9, 9, 9], V[0], [1, 0, 0],
                    [0, 2, 0], V[1], [0, 0, 1],
                    [1, 1, 1], V[2], [9, 9, 9]], float)
    a = _node_file(tmp_path, "translation", out, "CUBICSPLINE")
    # t = 0.5: k = 0, td = 1, s = 0.5: h00 = 0.5, h10 = 0.125, h01 = 0.5, h11 = -0.125
    #   0.5 v0 + 1 * 0.125 b0 + 0.5 v1 - 1 * 0.125 a1 = (0.125, 0, 0) + (1, 2, 0) - (0, 0.25, 0)
    np.testing.assert_allclose(_translation(a, 0.5), [1.125, 1.75, 0], atol=1e-6)
    # t = 2: k = 1, td = 2, s = 0.5:
    #   0.5 v1 + 2 * 0.125 b1 + 0.5 v2 - 2 * 0.125 a2 = (1, 2, 0) + (0, 0, .25) + (1, 0, 3) - (.25, .25, .25)
    np.testing.assert_allclose(_translation(a, 2.0), [1.75, 1.75, 3.0], atol=1e-6)
    # at the keys the values themselves; outside them the first / last value
    for t, k in ((0.0, 0), (1.0, 1), (3.0, 2), (-2.0, 0), (4.0, 2)):
        np.testing.assert_allclose(_translation(a, t), V[k], atol=1e-6)


def _zquat(deg):
    h = math.radians(deg) / 2
    return [0.0, 0.0, math.sin(h), math.cos(h)]          # (x, y, z, w)


def _x_axis_angle(asset, t):
    m = G.evaluate(asset, asset.clips[0], t).world[0]
    x = m[:3, :3] @ [1.0, 0.0, 0.0]
    return math.degrees(math.atan2(x[1], x[0]))


def test_linear_rotation_slerp_takes_the_short_arc(tmp_path):
    # 0, 90, 180 degrees about z; the last key written as -q (the same rotation): the slerp
    # from 90 must negate it and reach 135 at t = 2, not swing back through 0 (to 45)
    q = [_zquat(0), _zquat(90), [-c for c in _zquat(180)]]
    a = _node_file(tmp_path, "rotation", q, "LINEAR")
    assert _x_axis_angle(a, 0.5) == pytest.approx(45.0, abs=1e-4)
    assert _x_axis_angle(a, 0.25) == pytest.approx(22.5, abs=1e-4)     # slerp: constant speed
    assert _x_axis_angle(a, 2.0) == pytest.approx(135.0, abs=1e-4)
    assert _x_axis_angle(a, 2.5) == pytest.approx(157.5, abs=1e-4)


def test_step_and_cubic_rotation(tmp_path):
    q = np.array([_zquat(0), _zquat(90), _zquat(180)])
    a = _node_file(tmp_path, "rotation", q, "STEP", "s.gltf")
    assert _x_axis_angle(a, 2.9) == pytest.approx(90.0, abs=1e-4)
    # zero tangents: v = h00 q1 + h01 q2 = (q1 + q2) / 2 at s = 0.5, normalised -> the bisector
    z = np.zeros(4)
    cub = np.array([z, q[0], z, z, q[1], z, z, q[2], z])
    a = _node_file(tmp_path, "rotation", cub, "CUBICSPLINE", "c.gltf")
    assert _x_axis_angle(a, 2.0) == pytest.approx(135.0, abs=1e-4)
    r = G.sample(a.clips[0].channels[0].sampler, 1.7)
    assert np.linalg.norm(r) == pytest.approx(1.0, abs=1e-12)
    # s = 0.25 in the first interval: h00 = 0.84375, h01 = 0.15625, (c + h01 s45, w) normalised
    h00, h01 = 0.84375, 0.15625
    v = h00 * q[0] + h01 * q[1]
    ang = 2 * math.degrees(math.atan2(v[2], v[3]))
    assert _x_axis_angle(a, 0.25) == pytest.approx(ang, abs=1e-4)


def test_clip_time_clamp_and_loop():
    c = G.Clip("c", (), 2.0)
    assert c.clip_time(-1.0) == 0.0 and c.clip_time(3.5) == 2.0 and c.clip_time(1.25) == 1.25
    assert c.clip_time(3.5, "loop") == 1.5 and c.clip_time(2.0, "loop") == 0.0
    assert c.clip_time(-0.5, "loop") == 1.5


# ----------------------------------------------------------------- skins


def _skin_file(tmp_path, name="skin.gltf"):
    """Two joints (root at the origin, child 1 up); the child turns 90 deg about z over
    one second; a mesh node with a translation of 100 that the spec says to ignore."""
    w = G.Writer()
    pos = np.array([[0, 0.5, 0], [0, 2, 0], [0.5, 1, 0]], np.float32)
    joints = np.array([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0]], np.uint8)
    weights = np.array([[1, 0, 0, 0], [1, 0, 0, 0], [0.5, 0.5, 0, 0]], np.float32)
    w.doc["meshes"] = [{"primitives": [{"attributes": {
        "POSITION": w.accessor(pos, "VEC3", minmax=True),
        "JOINTS_0": w.accessor(joints, "VEC4", component=5121),
        "WEIGHTS_0": w.accessor(weights, "VEC4")}}]}]
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[1, 1, 3] = -1.0                       # inverse of the child's rest world T(0, 1, 0)
    w.doc["skins"] = [{"joints": [1, 2], "inverseBindMatrices": w.accessor(ibm.transpose(0, 2, 1), "MAT4")}]
    w.doc["nodes"] = [{"mesh": 0, "skin": 0, "translation": [100, 0, 0]},
                      {"name": "root", "children": [2]},
                      {"name": "child", "translation": [0, 1, 0]}]
    w.doc["scenes"] = [{"nodes": [0, 1]}]
    inp = w.accessor(np.array([0, 1], np.float32), "SCALAR", minmax=True)
    out = w.accessor(np.array([_zquat(0), _zquat(90)], np.float32), "VEC4")
    w.doc["animations"] = [{"name": "Bend", "samplers": [{"input": inp, "output": out}],
                            "channels": [{"sampler": 0, "target": {"node": 2, "path": "rotation"}}]}]
    return w.save(tmp_path / name)


@pytest.mark.parametrize("name", ["skin.gltf", "skin.glb"])
def test_skin_with_inverse_bind_matrices_by_hand(tmp_path, name):
    a = G.load(_skin_file(tmp_path, name))
    rest = G.geometry(a)
    # rest pose: S_j = world_j @ IBM_j = identity, and the mesh node's translation is ignored
    np.testing.assert_allclose(rest.positions, [[0, 0.5, 0], [0, 2, 0], [0.5, 1, 0]], atol=1e-6)
    bent = G.geometry(a, a.clip("Bend"), 1.0)
    # v1 on the child: IBM (0, 2, 0) = (0, 1, 0); Rz(90) -> (-1, 0, 0); T(0, 1, 0) -> (-1, 1, 0)
    # v2 half/half: root keeps (0.5, 1, 0); child: (0.5, 0, 0) -> (0, 0.5, 0) -> (0, 1.5, 0)
    np.testing.assert_allclose(bent.positions, [[0, 0.5, 0], [-1, 1, 0], [0.25, 1.25, 0]], atol=1e-6)
    # halfway: 45 degrees
    half = G.geometry(a, a.clip("Bend"), 0.5)
    s = math.sqrt(0.5)
    np.testing.assert_allclose(half.positions[1], [-s, 1 + s, 0], atol=1e-6)
    # clamp (default) vs loop past the end of the 1-second clip
    np.testing.assert_allclose(G.geometry(a, a.clip("Bend"), 1.5).positions, bent.positions, atol=1e-6)
    np.testing.assert_allclose(G.geometry(a, a.clip("Bend"), 1.5, "loop").positions, half.positions, atol=1e-6)


# ----------------------------------------------------------------- morph targets


def _morph_file(tmp_path, with_normals=True):
    """A unit quad in z = 0 (normal +z) with one target lifting vertex 2 by (0, 0, 1) and
    (optionally) turning every normal towards +x; a weights channel 0 -> 1 -> 0.5."""
    w = G.Writer()
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    nrm = np.tile(np.array([0, 0, 1], np.float32), (4, 1))
    dpos = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 1], [0, 0, 0]], np.float32)
    dnrm = np.tile(np.array([1, 0, -1], np.float32), (4, 1))
    target = {"POSITION": w.accessor(dpos, "VEC3", minmax=True)}
    if with_normals:
        target["NORMAL"] = w.accessor(dnrm, "VEC3")
    w.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": w.accessor(pos, "VEC3", minmax=True),
                                                       "NORMAL": w.accessor(nrm, "VEC3")},
                                        "indices": w.accessor(np.array([0, 1, 2, 0, 2, 3], np.uint16),
                                                              "SCALAR", component=5123),
                                        "targets": [target]}],
                        "weights": [0.0], "extras": {"targetNames": ["lift"]}}]
    w.doc["nodes"] = [{"mesh": 0}]
    w.doc["scenes"] = [{"nodes": [0]}]
    inp = w.accessor(np.array(TIMES, np.float32), "SCALAR", minmax=True)
    out = w.accessor(np.array([0.0, 1.0, 0.5], np.float32), "SCALAR")
    w.doc["animations"] = [{"name": "Lift", "samplers": [{"input": inp, "output": out}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}]
    return G.load(w.save(tmp_path / "morph.gltf"))


def test_morph_weights_0_1_half_against_hand_mesh(tmp_path):
    a = _morph_file(tmp_path)
    assert a.target_names() == ["lift"]
    clip = a.clip("Lift")
    base = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    for t, wt in ((0.0, 0.0), (1.0, 1.0), (3.0, 0.5)):
        g = G.geometry(a, clip, t)
        want = base.copy()
        want[2, 2] = wt
        np.testing.assert_allclose(g.positions, want, atol=1e-6)
        # normals blended: normalize((0, 0, 1) + w (1, 0, -1))
        n = np.array([wt, 0.0, 1.0 - wt])
        np.testing.assert_allclose(g.normals, np.tile(n / np.linalg.norm(n), (4, 1)), atol=1e-6)
    # a weight override by target name replaces the animated weight
    g = G.geometry(a, clip, 1.0, weights={"lift": 0.25})
    assert g.positions[2, 2] == pytest.approx(0.25)


def test_morph_without_target_normals_recomputes_them(tmp_path):
    a = _morph_file(tmp_path, with_normals=False)
    g = G.geometry(a, a.clip("Lift"), 1.0)
    # triangle (0, 1, 2) with v2 = (1, 1, 1): normal of (1, 0, 0) x (1, 1, 1) = (0, -1, 1);
    # vertex 1 belongs to that triangle only
    np.testing.assert_allclose(g.normals[1], np.array([0, -1, 1]) / math.sqrt(2), atol=1e-6)


def test_errors_name_the_file(tmp_path):
    a = _morph_file(tmp_path)
    with pytest.raises(MeshError, match="no animation named 'Walk'; clips: Lift"):
        a.clip("Walk")
    with pytest.raises(MeshError, match="unknown interpolation"):
        _node_file(tmp_path, "translation", V, "HERMITE", "bad.gltf")
    with pytest.raises(MeshError, match="file not found"):
        G.load(tmp_path / "missing.glb")
    (tmp_path / "junk.gltf").write_text("{not json")
    with pytest.raises(MeshError, match="junk.gltf: cannot parse"):
        G.load(tmp_path / "junk.gltf")


def test_interleaved_and_sparse_accessors(tmp_path):
    """POSITION and NORMAL interleaved in one strided buffer view, and a sparse morph
    target (two of four vertices moved) read back as written."""
    w = G.Writer()
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    nrm = np.tile(np.array([0, 0, 1], np.float32), (4, 1))
    inter = np.concatenate([pos, nrm], axis=1)             # 24-byte stride
    w.blob += inter.tobytes()
    w.doc["bufferViews"].append({"buffer": 0, "byteOffset": 0, "byteLength": inter.nbytes, "byteStride": 24})
    w.doc["accessors"] += [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
                           {"bufferView": 0, "byteOffset": 12, "componentType": 5126, "count": 4, "type": "VEC3"}]
    idx = w.accessor(np.array([1, 3], np.uint16), "SCALAR", component=5123)
    val = w.accessor(np.array([[0, 0, 2], [0, 0, -1]], np.float32), "VEC3")
    w.doc["accessors"].append({"componentType": 5126, "count": 4, "type": "VEC3",
                               "sparse": {"count": 2,
                                          "indices": {"bufferView": w.doc["accessors"][idx]["bufferView"],
                                                      "componentType": 5123},
                                          "values": {"bufferView": w.doc["accessors"][val]["bufferView"]}}})
    sparse = len(w.doc["accessors"]) - 1
    w.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1},
                                        "indices": w.accessor(np.array([0, 1, 2, 0, 2, 3], np.uint16),
                                                              "SCALAR", component=5123),
                                        "targets": [{"POSITION": sparse}]}], "weights": [0.5]}]
    w.doc["nodes"] = [{"mesh": 0, "translation": [0, 0, 10]}]
    a = G.load(w.save(tmp_path / "inter.gltf"))
    pr = a.meshes[0][0][0]
    np.testing.assert_array_equal(pr.positions, pos)
    np.testing.assert_array_equal(pr.normals, nrm)
    np.testing.assert_array_equal(pr.targets.positions[0], [[0, 0, 0], [0, 0, 2], [0, 0, 0], [0, 0, -1]])
    # no clip: the mesh's default weight 0.5, the node's translation (not skinned)
    g = G.geometry(a)
    np.testing.assert_allclose(g.positions, pos + [[0, 0, 10], [0, 0, 11], [0, 0, 10], [0, 0, 9.5]])


# ------------------------------------------------------------- materials of animated files

def _with_clip(src, dst):
    """``src`` (a GLB) with a clip 'Hop' translating its first mesh node by 0 at t = 0
    and 0.3 in y at t = 1: at t = 0 the pose is the file's rest pose."""
    import json

    from cgrender.geometry.gltf import GltfFile
    g = GltfFile(src)
    w = G.Writer()
    w.doc = json.loads(json.dumps(g.doc))
    w.doc.pop("buffers", None)
    w.blob = bytearray(g._bin)
    node = next(i for i, n in enumerate(w.doc["nodes"]) if "mesh" in n)
    t0 = list(w.doc["nodes"][node].get("translation", [0.0, 0.0, 0.0]))
    inp = w.accessor(np.array([0.0, 1.0], np.float32), "SCALAR", minmax=True)
    out = w.accessor(np.array([t0, [t0[0], t0[1] + 0.3, t0[2]]], np.float32), "VEC3")
    w.doc["animations"] = [{"name": "Hop", "samplers": [{"input": inp, "output": out}],
                            "channels": [{"sampler": 0,
                                          "target": {"node": node, "path": "translation"}}]}]
    return w.save(dst)


def test_a_played_file_renders_with_its_own_materials_and_texture(tmp_path):
    """Spot (a textured GLB) played at t = 0 of a clip is the file at rest: the render
    must equal the static file's (the animated reader once dropped the file's materials,
    texture and uvs set, rendering Spot white)."""
    from cgrender.rendering import render
    from cgrender.scene.loader import load_scene

    root = __import__("pathlib").Path(__file__).resolve().parent.parent
    _with_clip(root / "assets" / "spot.glb", tmp_path / "spot_anim.glb")
    (tmp_path / "spot.glb").write_bytes((root / "assets" / "spot.glb").read_bytes())
    text = """render: {width: 64, height: 64, background: [0.9, 0.92, 0.95], shading: phong}
camera: {position: [2.2, 1.0, 2.4], look_at: [0, 0.1, 0], fov: 38}
lights:
  - {type: ambient, intensity: [0.12, 0.12, 0.14]}
  - {type: point, position: [3, 4, 2], intensity: [26, 25, 23]}
objects:
  - {mesh: MESH, transform: {rotate: {axis: [0, 1, 0], degrees: 200}}}
"""
    films = []
    for mesh in ("spot.glb", "spot_anim.glb, animation: {clip: Hop}"):
        p = tmp_path / "scene.yaml"
        p.write_text(text.replace("MESH", mesh))
        films.append(render(load_scene(p), "raster").rgb)
    static, played = films
    np.testing.assert_array_equal(played, static)
    # and the texture is there: Spot's black patches and brown snout next to white
    fg = static[(static.sum(axis=2) < 2.5)]
    assert fg.min() < 0.08 and np.ptp(fg[:, 0] - fg[:, 2]) > 0.1


def test_played_geometry_carries_colours_material_rows_and_mirrored_winding(tmp_path):
    """Geometry of a played file: COLOR_0 (normalised bytes -> linear floats), each
    primitive's material row (-1 without one), ones for a primitive without colours, and
    a node mirrored by its scale keeps its fronts counter-clockwise (winding reversed)."""
    w = G.Writer()
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    pos = w.accessor(tri, "VEC3", minmax=True)
    col = w.accessor(np.array([[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 51, 255]], np.uint8),
                     "VEC4", component=5121)
    w.doc["accessors"][col]["normalized"] = True
    pos2 = w.accessor(tri + 2, "VEC3", minmax=True)
    w.doc["materials"] = [{"name": "red", "pbrMetallicRoughness": {
        "baseColorFactor": [0.8, 0.1, 0.1, 1], "metallicFactor": 0.0}}]
    w.doc["meshes"] = [{"primitives": [
        {"attributes": {"POSITION": pos, "COLOR_0": col}, "material": 0},
        {"attributes": {"POSITION": pos2}}]}]
    w.doc["nodes"] = [{"mesh": 0, "scale": [-1, 1, 1]}]
    w.doc["scenes"] = [{"nodes": [0]}]
    inp = w.accessor(np.array([0.0, 1.0], np.float32), "SCALAR", minmax=True)
    out = w.accessor(np.array([[0, 0, 0], [0, 1, 0]], np.float32), "VEC3")
    w.doc["animations"] = [{"samplers": [{"input": inp, "output": out}],
                            "channels": [{"sampler": 0, "target": {"node": 0,
                                                                   "path": "translation"}}]}]
    a = G.load(w.save(tmp_path / "c.gltf"))
    assert [m.name for m in a.materials] == ["red"]
    g = G.geometry(a, a.clips[0], 0.5)
    np.testing.assert_allclose(g.colors, [[1, 0, 0], [0, 1, 0], [0, 0, 0.2], [1, 1, 1],
                                          [1, 1, 1], [1, 1, 1]], atol=1e-7)
    np.testing.assert_array_equal(g.face_material, [0, -1])
    np.testing.assert_allclose(g.positions[:3], [[0, 0.5, 0], [-1, 0.5, 0], [0, 1.5, 0]])
    # mirrored: the stored winding is reversed, so the geometric normal still points +z
    # (the side the file's front faced before the mirror, seen through it)
    p = g.positions
    f = g.faces[0]
    nz = np.cross(p[f[1]] - p[f[0]], p[f[2]] - p[f[0]])[2]
    assert nz > 0


def test_played_strips_and_fans_become_triangles_with_the_static_winding(tmp_path):
    w = G.Writer()
    quad = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
    pos = w.accessor(quad, "VEC3", minmax=True)
    fan = w.accessor(np.array([0, 1, 3, 2], np.uint16), "SCALAR", component=5123)
    w.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": pos}, "mode": 5},
                                       {"attributes": {"POSITION": pos}, "indices": fan,
                                        "mode": 6}]}]
    w.doc["nodes"] = [{"mesh": 0}]
    w.doc["scenes"] = [{"nodes": [0]}]
    inp = w.accessor(np.array([0.0, 1.0], np.float32), "SCALAR", minmax=True)
    out = w.accessor(np.zeros((2, 3), np.float32), "VEC3")
    w.doc["animations"] = [{"samplers": [{"input": inp, "output": out}],
                            "channels": [{"sampler": 0, "target": {"node": 0,
                                                                   "path": "translation"}}]}]
    g = G.geometry(G.load(w.save(tmp_path / "s.gltf")), None, 0.0)
    # strip: (0 1 2), then the odd triangle (1 2 3) as (1 3 2); fan: (0 1 3), (0 3 2);
    # every triangle faces +z like the quad
    np.testing.assert_array_equal(g.faces, [[0, 1, 2], [1, 3, 2], [4, 5, 7], [4, 7, 6]])
    p = g.positions
    for f in g.faces:
        assert np.cross(p[f[1]] - p[f[0]], p[f[2]] - p[f[0]])[2] > 0
