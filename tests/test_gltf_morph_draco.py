"""glTF morph targets at rest and played, and Draco-compressed primitives in played files.

- TEXCOORD deltas (glTF 2.0 "Morph Targets"): uv = TEXCOORD + sum w_i dTEXCOORD_i, in
  glTF's uv space, then the texture transform and the v flip, worked out by hand;
- the static reader shows a mesh at its default weights (node.weights over mesh.weights),
  as Blender shows shape keys, and agrees with the played file at the same weights;
- a played file whose primitive is Draco-compressed (positions, uvs, joints and weights as
  Draco attributes) poses as its uncompressed twin, within Draco's quantisation.
"""
import numpy as np
import pytest

from cgrender.animation import gltf_animation as G
from cgrender.errors import MeshError
from cgrender.geometry.mesh_io import load_mesh

QUAD = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
TC = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)          # glTF: v down
IDX = np.array([0, 1, 2, 0, 2, 3], np.uint16)
D_TC = np.array([[0.5, 0], [0, 0], [0, 0.25], [0, 0]], np.float32)
D_POS = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 1], [0, 0, 0]], np.float32)


def _morph_uv_file(tmp_path, name, mesh_weights, node_weights=None, transform=None):
    """The unit quad, one target moving vertex 2 up by 1 and shifting two texcoords; a
    textured material (so TEXCOORD_0 is the uv set), optionally with a KHR texture
    transform; a weights clip 0 -> 1 over one second."""
    w = G.Writer()
    info = {"index": 0}
    if transform is not None:
        info["extensions"] = {"KHR_texture_transform": transform}
    from PIL import Image
    Image.new("RGB", (2, 2), (200, 100, 50)).save(tmp_path / "t.png")
    w.doc["images"] = [{"uri": "t.png"}]
    w.doc["textures"] = [{"source": 0}]
    w.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": info,
                                                    "metallicFactor": 0.0}}]
    target = {"POSITION": w.accessor(D_POS, "VEC3", minmax=True),
              "TEXCOORD_0": w.accessor(D_TC, "VEC2")}
    w.doc["meshes"] = [{"primitives": [{
        "attributes": {"POSITION": w.accessor(QUAD, "VEC3", minmax=True),
                       "TEXCOORD_0": w.accessor(TC, "VEC2")},
        "indices": w.accessor(IDX, "SCALAR", component=5123),
        "material": 0, "targets": [target]}], "weights": mesh_weights}]
    node = {"mesh": 0}
    if node_weights is not None:
        node["weights"] = node_weights
    w.doc["nodes"] = [node]
    w.doc["scenes"] = [{"nodes": [0]}]
    inp = w.accessor(np.array([0.0, 1.0], np.float32), "SCALAR", minmax=True)
    out = w.accessor(np.array([0.0, 1.0], np.float32), "SCALAR")
    w.doc["animations"] = [{"name": "Shift", "samplers": [{"input": inp, "output": out}],
                            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}]
    return w.save(tmp_path / name)


def _uv_at(wt, scale=(1.0, 1.0), offset=(0.0, 0.0)):
    tc = TC.astype(float) + wt * D_TC
    tc = tc * np.array(scale) + np.array(offset)
    return np.stack([tc[:, 0], 1.0 - tc[:, 1]], axis=1)


def test_played_texcoord_deltas_follow_the_weights(tmp_path):
    a = G.load(_morph_uv_file(tmp_path, "m.gltf", [0.0]))
    clip = a.clip("Shift")
    for t in (0.0, 0.5, 1.0):
        g = G.geometry(a, clip, t)
        np.testing.assert_allclose(g.uvs, _uv_at(t), atol=1e-6)
        assert g.positions[2, 2] == pytest.approx(t)


def test_texcoord_deltas_go_through_the_texture_transform(tmp_path):
    tr = {"scale": [2.0, 0.5], "offset": [0.25, 0.125]}
    a = G.load(_morph_uv_file(tmp_path, "m.gltf", [0.0], transform=tr))
    g = G.geometry(a, a.clip("Shift"), 0.5)
    np.testing.assert_allclose(g.uvs, _uv_at(0.5, (2.0, 0.5), (0.25, 0.125)), atol=1e-6)


def test_static_reader_shows_the_default_weights(tmp_path):
    # mesh.weights alone
    m = load_mesh(_morph_uv_file(tmp_path, "a.gltf", [0.5]))
    by_pos = {tuple(np.round(p, 6)): uv for p, uv in zip(m.positions, m.uvs)}
    assert (1.0, 1.0, 0.5) in by_pos                         # vertex 2 lifted by w = 0.5
    np.testing.assert_allclose(by_pos[(1.0, 1.0, 0.5)], _uv_at(0.5)[2], atol=1e-6)
    np.testing.assert_allclose(by_pos[(0.0, 0.0, 0.0)], _uv_at(0.5)[0], atol=1e-6)
    # node.weights override the mesh's
    m = load_mesh(_morph_uv_file(tmp_path, "b.gltf", [0.5], node_weights=[1.0]))
    assert np.isclose(m.positions[:, 2].max(), 1.0)
    # zero weights: the base mesh, unchanged
    m = load_mesh(_morph_uv_file(tmp_path, "c.gltf", [0.0]))
    assert np.all(m.positions[:, 2] == 0.0)


def test_static_and_played_agree_at_the_default_weights(tmp_path):
    p = _morph_uv_file(tmp_path, "a.gltf", [0.75])
    m = load_mesh(p)
    a = G.load(p)
    g = G.geometry(a, None, 0.0)                 # no clip: the default weights
    key = lambda pos, uv: sorted(map(tuple, np.round(np.hstack([pos, uv]), 6)))  # noqa: E731
    assert key(m.positions, m.uvs) == key(g.positions, g.uvs)


def test_wrong_number_of_default_weights_is_an_error(tmp_path):
    p = _morph_uv_file(tmp_path, "a.gltf", [0.5, 0.5])
    with pytest.raises(MeshError, match="2 morph weights for 1 targets"):
        load_mesh(p)


# ---------------------------------------------------------------- Draco, played


def _skinned_files(tmp_path):
    """A skinned quad (vertices 2 and 3 on joint 1, which turns 90 degrees about z over
    one second), written plain and with its primitive Draco-compressed; returns the
    two paths."""
    DracoPy = pytest.importorskip("DracoPy")
    joints = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]], np.uint8)
    weights = np.array([[1, 0, 0, 0]] * 4, np.float32)
    faces = IDX.reshape(-1, 3).astype(np.uint32)
    blob = DracoPy.encode(QUAD, faces, tex_coord=TC.astype(np.float64), preserve_order=True,
                          generic_attributes={0: joints.astype(np.float32), 1: weights})
    dec = DracoPy.decode(blob)
    paths = []
    for draco in (False, True):
        w = G.Writer()
        prim_attr = {"POSITION": w.accessor(QUAD, "VEC3", minmax=True),
                     "TEXCOORD_0": w.accessor(TC, "VEC2"),
                     "JOINTS_0": w.accessor(joints, "VEC4", component=5121),
                     "WEIGHTS_0": w.accessor(weights, "VEC4")}
        prim = {"attributes": prim_attr, "indices": w.accessor(IDX, "SCALAR", component=5123)}
        if draco:
            # the primitive's accessors keep only count and type; the data is Draco's
            for i in prim_attr.values():
                w.doc["accessors"][i].pop("bufferView")
            w.doc["accessors"][prim["indices"]].pop("bufferView")
            view = len(w.doc.setdefault("bufferViews", []))
            w.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(w.blob),
                                         "byteLength": len(blob)})
            w.blob += blob
            while len(w.blob) % 4:
                w.blob += b"\0"
            ids = {}
            for a in dec.attributes:        # 0 position, 3 uv, 4 generic (told by value)
                data = np.asarray(a["data"])
                name = {0: "POSITION", 3: "TEXCOORD_0"}.get(a["attribute_type"])
                if name is None:
                    name = "JOINTS_0" if np.array_equal(data, joints) else "WEIGHTS_0"
                ids[name] = a["unique_id"]
            assert len(ids) == 4
            prim["extensions"] = {"KHR_draco_mesh_compression": {
                "bufferView": view, "attributes": ids}}
            w.doc["extensionsUsed"] = w.doc["extensionsRequired"] = [
                "KHR_draco_mesh_compression"]
        w.doc["meshes"] = [{"primitives": [prim]}]
        w.doc["skins"] = [{"joints": [1, 2]}]
        w.doc["nodes"] = [{"mesh": 0, "skin": 0}, {"children": [2]}, {}]
        w.doc["scenes"] = [{"nodes": [0, 1]}]
        inp = w.accessor(np.array([0, 1], np.float32), "SCALAR", minmax=True)
        out = w.accessor(np.array([[0, 0, 0, 1], [0, 0, np.sqrt(0.5), np.sqrt(0.5)]],
                                  np.float32), "VEC4")
        w.doc["animations"] = [{"name": "Turn", "samplers": [{"input": inp, "output": out}],
                                "channels": [{"sampler": 0,
                                              "target": {"node": 2, "path": "rotation"}}]}]
        paths.append(w.save(tmp_path / f"skin{int(draco)}.glb"))
    return paths


def test_a_played_draco_primitive_poses_as_its_plain_twin(tmp_path):
    plain, draco = (G.load(p) for p in _skinned_files(tmp_path))
    for t in (0.0, 0.5, 1.0):
        gp = G.geometry(plain, plain.clip("Turn"), t)
        gd = G.geometry(draco, draco.clip("Turn"), t)
        # Draco quantises positions to 14 bits over the unit box, uvs to 12 bits
        np.testing.assert_allclose(gd.positions, gp.positions, atol=2e-4)
        np.testing.assert_allclose(gd.uvs, gp.uvs, atol=1e-3)
        np.testing.assert_array_equal(gd.faces, gp.faces)
    # at t = 1 joint 1 has turned (1, 1, 0) to (-1, 1, 0): the skin really moved
    end = G.geometry(draco, draco.clip("Turn"), 1.0)
    np.testing.assert_allclose(end.positions[2], [-1, 1, 0], atol=2e-4)


def test_a_played_draco_file_without_dracopy_is_a_clear_error(tmp_path, monkeypatch):
    _, draco = _skinned_files(tmp_path)
    import sys
    monkeypatch.setitem(sys.modules, "DracoPy", None)
    G._load.cache_clear()
    with pytest.raises(MeshError, match="not supported without DracoPy"):
        G.load(draco)


# ---------------------------------------------------------------- malformed documents


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["nodes"][0].update(translation=[0, "x", 0]),
     "nodes[0].translation must be 3 numbers"),
    (lambda d: d["nodes"][0].update(mesh=-1), "nodes[0].mesh must be an integer >= 0"),
    (lambda d: d["meshes"][0]["primitives"][0]["attributes"].update(NORMAL=1.5),
     "meshes[0].primitives[0].attributes.NORMAL must be an integer >= 0"),
    (lambda d: d["accessors"][0].update(normalized="yes"),
     "accessors[0].normalized must be true or false"),
    (lambda d: d["meshes"][0].update(weights=[float("nan")]),
     "meshes[0].weights must be a list of numbers"),
    (lambda d: d.update(scenes={"nodes": [0]}), "scenes must be a list"),
])
def test_a_malformed_document_names_its_json_path(tmp_path, edit, message):
    import json
    p = _morph_uv_file(tmp_path, "a.gltf", [0.0])
    doc = json.loads(p.read_text())
    edit(doc)
    p.write_text(json.dumps(doc))
    for read in (load_mesh, G.load):
        with pytest.raises(MeshError, match="malformed document: " + message.replace("[", r"\[")
                           .replace("]", r"\]").replace(".", r"\.")):
            read(p)
        G._load.cache_clear()


def test_an_attribute_of_the_wrong_width_or_count_is_an_error(tmp_path):
    import json
    p = _morph_uv_file(tmp_path, "a.gltf", [0.0])
    doc = json.loads(p.read_text())
    uv_acc = doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]
    doc["accessors"][uv_acc]["count"] = 3
    p.write_text(json.dumps(doc))
    for read in (load_mesh, G.load):
        with pytest.raises(MeshError, match="TEXCOORD_0 has 3 values for 4 vertices"):
            read(p)
        G._load.cache_clear()
    doc["accessors"][uv_acc].update(count=4, type="SCALAR")
    p.write_text(json.dumps(doc))
    with pytest.raises(MeshError, match="TEXCOORD_0 has 1 components, glTF gives it 2"):
        load_mesh(p)


# ------------------------------------------------- faces, read the same by both readers


def _quad_file(tmp_path, idx):
    w = G.Writer()
    w.doc["meshes"] = [{"primitives": [{
        "attributes": {"POSITION": w.accessor(QUAD, "VEC3", minmax=True)},
        "indices": w.accessor(np.asarray(idx, np.uint16), "SCALAR", component=5123)}]}]
    w.doc["nodes"] = [{"mesh": 0}]
    w.doc["scenes"] = [{"nodes": [0]}]
    return w.save(tmp_path / "q.gltf")


def test_a_partial_trailing_triangle_is_dropped_by_both_readers(tmp_path):
    # 8 indices: two triangles and two left over, which the specification forbids
    p = _quad_file(tmp_path, [0, 1, 2, 0, 2, 3, 1, 2])
    m = load_mesh(p)
    a = G.load(p)
    g = G.geometry(a, None, 0.0)
    assert g.faces.tolist() == [[0, 1, 2], [0, 2, 3]]
    assert len(m.faces) == 2
    for said in (m.warnings, a.warnings):
        assert any("8 indices, not a multiple of 3: the last 2 are dropped" in w for w in said)


def test_a_triangle_past_the_vertices_is_dropped_by_both_readers(tmp_path):
    p = _quad_file(tmp_path, [0, 1, 2, 0, 2, 4])
    m = load_mesh(p)
    a = G.load(p)
    assert G.geometry(a, None, 0.0).faces.tolist() == [[0, 1, 2]]
    assert len(m.faces) == 1
    for said in (m.warnings, a.warnings):
        assert any("1 triangles with indices outside 0..3 are dropped" in w for w in said)


@pytest.mark.parametrize("extras", [{"targetNames": 5}, {"targetNames": [1]}, "notes",
                                    {"targetNames": ["a", "b"]}])
def test_free_form_extras_never_break_the_target_names(tmp_path, extras):
    # extras are application data: a target-name list that is not t strings is ignored
    import json
    p = _morph_uv_file(tmp_path, "a.gltf", [0.0])
    doc = json.loads(p.read_text())
    doc["meshes"][0]["extras"] = extras
    p.write_text(json.dumps(doc))
    assert G.load(p).target_names() == ["0"]
    doc["meshes"][0]["extras"] = {"targetNames": ["Smile"]}
    p.write_text(json.dumps(doc))
    G._load.cache_clear()
    assert G.load(p).target_names() == ["Smile"]
