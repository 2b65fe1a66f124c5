"""Skinning (cgrender.animation.skinning): identity and rigid cases, weights, normals and
the LBS candy-wrapper collapse that DQS avoids."""
import math

import numpy as np
import pytest

from cgrender.animation import quaternion as Q
from cgrender.animation import skinning as S
from cgrender.animation.skeleton import Skeleton
from cgrender.geometry.primitives import cylinder

METHODS = list(S.METHODS)


def _limb():
    """A cylinder of radius 0.5 along +y from 0 to 2, finely cut along y, and a 2-bone
    skeleton: joint 0 at y=0 (bone to y=1), joint 1 at y=1 (bone to its end site at y=2)."""
    rings, seg = 40, 32
    ys = np.linspace(0.0, 2.0, rings + 1)
    phi = np.linspace(0.0, 2 * math.pi, seg, endpoint=False)
    yy, pp = np.meshgrid(ys, phi, indexing="ij")
    pos = np.stack([0.5 * np.cos(pp), yy, 0.5 * np.sin(pp)], axis=-1).reshape(-1, 3)
    nrm = np.stack([np.cos(pp), 0 * yy, np.sin(pp)], axis=-1).reshape(-1, 3)
    sk = Skeleton(["upper", "lower"], [-1, 0], [[0, 0, 0], [0, 1, 0]], end_sites=[(1, [0, 1, 0])])
    return sk, pos, nrm


def test_identity_pose_leaves_mesh_unchanged():
    sk, pos, nrm = _limb()
    bind = sk.fk(sk.rest_pose())
    idx, w = S.automatic_weights_for_skeleton(pos, sk, bind, k=2)
    mats = S.skinning_matrices(bind, bind)
    for method in METHODS:
        p, n = S.skin(pos, nrm, idx, w, mats, method)
        np.testing.assert_allclose(p, pos, atol=1e-14)
        np.testing.assert_allclose(n, nrm, atol=1e-14)


def test_one_bone_weight_one_is_the_rigid_transform():
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(300, 3))
    nrm = pos / np.linalg.norm(pos, axis=1, keepdims=True)
    mats = np.tile(np.eye(4), (5, 1, 1))
    mats[:, :3, :3] = Q.to_matrix(Q.normalize(rng.normal(size=(5, 4))))
    mats[:, :3, 3] = rng.normal(size=(5, 3))
    idx = np.full((300, 3), 2)
    idx[:, 1:] = [0, 4]                       # other slots with weight 0 are ignored
    w = np.zeros((300, 3))
    w[:, 0] = 1.0
    for method in METHODS:
        p, n = S.skin(pos, nrm, idx, w, mats, method)
        np.testing.assert_allclose(p, pos @ mats[2, :3, :3].T + mats[2, :3, 3], atol=1e-13)
        np.testing.assert_allclose(n, nrm @ mats[2, :3, :3].T, atol=1e-13)
        p, n = S.skin(pos, None, idx, w, mats, method)
        assert n is None


def test_skinning_matrices_map_bind_to_pose():
    sk, pos, _ = _limb()
    bind = sk.fk(sk.rest_pose())
    pose = sk.rest_pose()
    pose[0] = Q.from_axis_angle([0, 0, 1.0], 0.4)
    pose[1] = Q.from_axis_angle([1, 0, 0.0], -0.7)
    world = sk.fk(pose, [1.0, 2.0, 3.0])
    mats = S.skinning_matrices(world, bind)
    # a point attached to joint 1 in the bind pose follows joint 1's world transform
    local = np.array([0.3, 0.5, -0.2])
    bind_pt = bind[1, :3, :3] @ local + bind[1, :3, 3]
    np.testing.assert_allclose(mats[1, :3, :3] @ bind_pt + mats[1, :3, 3],
                               world[1, :3, :3] @ local + world[1, :3, 3], atol=1e-14)


def test_weights_normalised_and_k_nearest():
    sk, pos, _ = _limb()
    bind = sk.fk(sk.rest_pose())
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 3, size=(500, 3))
    idx, w = S.automatic_weights_for_skeleton(pts, sk, bind, k=2, exponent=2.0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-14)
    assert np.all(w >= 0) and np.all(np.diff(w, axis=1) <= 0)
    # brute force: distance to the segments (0..1 on y for joint 0, 1..2 for joint 1)
    yc = np.clip(pts[:, 1], 0, 1)
    d0 = np.linalg.norm(pts - np.stack([0 * yc, yc, 0 * yc], 1), axis=1)
    yc = np.clip(pts[:, 1], 1, 2)
    d1 = np.linalg.norm(pts - np.stack([0 * yc, yc, 0 * yc], 1), axis=1)
    w0 = d0 ** -2 / (d0 ** -2 + d1 ** -2)
    got0 = np.where(idx[:, 0] == 0, w[:, 0], w[:, 1])
    np.testing.assert_allclose(got0, w0, rtol=1e-12)
    # k=1: all weight to the nearest bone
    idx1, w1 = S.automatic_weights_for_skeleton(pts, sk, bind, k=1)
    np.testing.assert_array_equal(idx1[:, 0], np.where(d0 <= d1, 0, 1))
    np.testing.assert_array_equal(w1, 1.0)
    # more slots than joints: padded with weight 0
    idx4, w4 = S.automatic_weights_for_skeleton(pts, sk, bind, k=4)
    assert idx4.shape == (500, 4) and np.all(w4[:, 2:] == 0)
    # a point on a bone takes (almost) all its weight from that bone
    idx_on, w_on = S.automatic_weights_for_skeleton(np.array([[0.0, 0.5, 0.0]]), sk, bind, k=2)
    assert idx_on[0, 0] == 0 and w_on[0, 0] > 1 - 1e-12


def test_normalize_weights():
    idx, w = S.normalize_weights([[0, 1], [2, 0]], [[2.0, 2.0], [1.0, 3.0]], joint_count=3)
    np.testing.assert_allclose(w, [[0.5, 0.5], [0.25, 0.75]])
    assert idx.dtype == np.int32
    with pytest.raises(ValueError, match="no skin weight"):
        S.normalize_weights([[0, 1]], [[0.0, 0.0]])
    with pytest.raises(ValueError, match=">= 0"):
        S.normalize_weights([[0, 1]], [[1.0, -0.5]])
    with pytest.raises(ValueError, match="out of range"):
        S.normalize_weights([[0, 5]], [[1.0, 1.0]], joint_count=3)


def test_lbs_normals_use_inverse_transpose():
    # a non-uniform scale: normals must stay perpendicular to the transformed surface
    mats = np.tile(np.eye(4), (1, 1, 1))
    mats[0, :3, :3] = np.diag([3.0, 1.0, 0.5]) @ Q.to_matrix(Q.from_axis_angle([1, 1, 0.0], 0.6))
    rng = np.random.default_rng(2)
    n = Q.normalize(rng.normal(size=(50, 3)))
    t1 = np.cross(n, rng.normal(size=(50, 3)))                 # tangents of the surface
    idx, w = np.zeros((50, 1), np.int32), np.ones((50, 1))
    _, n2 = S.linear_blend(np.zeros((50, 3)), n, idx, w, mats)
    t2 = t1 @ mats[0, :3, :3].T
    np.testing.assert_allclose(np.sum(n2 * t2, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(n2, axis=1), 1.0, atol=1e-14)
    assert np.all(np.sum(n2 * (n @ mats[0, :3, :3].T), axis=1) > 0)      # same side


def _brute_lbs(pos, idx, w, mats):
    a = np.einsum("vk,vkij->vij", w, mats[idx])
    return np.einsum("vij,vj->vi", a[:, :3, :3], pos) + a[:, :3, 3]


def _mid_radius(p, y0=1.0, half=0.03):
    band = np.abs(p[:, 1] - y0) < half
    return np.linalg.norm(p[band][:, [0, 2]], axis=1).mean()


def test_dqs_keeps_volume_under_a_180_degree_twist():
    sk, pos, nrm = _limb()
    bind = sk.fk(sk.rest_pose())
    idx, w = S.automatic_weights_for_skeleton(pos, sk, bind, k=2)
    pose = sk.rest_pose()
    pose[1] = Q.from_axis_angle([0, 1.0, 0], math.pi)        # twist the lower bone
    mats = S.skinning_matrices(sk.fk(pose), bind)
    p_lbs, _ = S.linear_blend(pos, nrm, idx, w, mats)
    p_dqs, _ = S.dual_quaternion(pos, nrm, idx, w, mats)
    r_lbs, r_dqs = _mid_radius(p_lbs), _mid_radius(p_dqs)
    # at the joint the weights are 1/2 : 1/2, and (I + R_y(180)) / 2 projects onto the
    # axis: LBS collapses the cross-section ("candy wrapper"); DQS rotates it by 90 degrees
    assert r_lbs < 0.05
    assert r_dqs == pytest.approx(0.5, abs=1e-9)
    # DQS preserves every vertex's distance from the axis (a pure twist about it)
    np.testing.assert_allclose(np.linalg.norm(p_dqs[:, [0, 2]], axis=1), 0.5, atol=1e-12)
    np.testing.assert_allclose(p_dqs[:, 1], pos[:, 1], atol=1e-12)
    np.testing.assert_allclose(p_lbs, _brute_lbs(pos, idx, w, mats), atol=1e-13)


def test_bend_keeps_both_methods_close_and_finite():
    sk, pos, nrm = _limb()
    bind = sk.fk(sk.rest_pose())
    idx, w = S.automatic_weights_for_skeleton(pos, sk, bind, k=2)
    pose = sk.rest_pose()
    pose[1] = Q.from_axis_angle([0, 0, 1.0], math.radians(60))
    mats = S.skinning_matrices(sk.fk(pose), bind)
    pl, nl = S.linear_blend(pos, nrm, idx, w, mats)
    pd, nd = S.dual_quaternion(pos, nrm, idx, w, mats)
    assert np.all(np.isfinite(pl)) and np.all(np.isfinite(pd))
    np.testing.assert_allclose(np.linalg.norm(nl, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(nd, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(pl, _brute_lbs(pos, idx, w, mats), atol=1e-13)
    # both skinning matrices are rotations about the joint c = (0, 1, 0) (joint 0's is the
    # identity): their dual-quaternion blend is the rotation about c by the normalised
    # weighted sum of the two quaternions
    c = np.array([0.0, 1.0, 0.0])
    quats = np.stack([Q.identity(), pose[1]])[idx]                 # (V, 2, 4)
    q = Q.normalize(np.sum(w[..., None] * quats, axis=1))
    np.testing.assert_allclose(pd, c + Q.rotate(q, pos - c), atol=1e-13)
    np.testing.assert_allclose(nd, Q.rotate(q, nrm), atol=1e-13)


def test_primitive_cylinder_skins():
    """The shared cylinder primitive works as a skin input as is (float64 arrays)."""
    mesh = cylinder(0.3, 2.0, center=(0, 1.0, 0), segments=12)
    sk, _, _ = _limb()
    bind = sk.fk(sk.rest_pose())
    idx, w = S.automatic_weights_for_skeleton(mesh.positions, sk, bind)
    p, n = S.dual_quaternion(mesh.positions, mesh.normals, idx, w, S.skinning_matrices(bind, bind))
    np.testing.assert_allclose(p, mesh.positions, atol=1e-14)


def test_bad_inputs():
    with pytest.raises(ValueError, match="method"):
        S.skin(np.zeros((1, 3)), None, [[0]], [[1.0]], np.eye(4)[None], "cor")
    with pytest.raises(ValueError, match="out of range"):
        S.linear_blend(np.zeros((1, 3)), None, [[3]], [[1.0]], np.eye(4)[None])


# --------------------------------------------------------------------------- glTF skins


def _gltf_doc(weights_normalized_ubyte=False):
    """A two-joint skin: root at the origin, tip 1 up and turned 90 degrees about z; a quad
    (4 vertices, 2 triangles) bound to both.  Returns (json dict, binary buffer, expected)."""
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 2, 0], [0, 2, 0]], np.float32)
    nrm = np.tile(np.array([0, 0, 1], np.float32), (4, 1))
    idx = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    joints = np.array([[0, 1, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]], np.uint8)
    w = np.array([[1, 0, 0, 0], [0.75, 0.25, 0, 0], [0.5, 0.5, 0, 0], [1, 0, 0, 0]], np.float32)
    half = math.sqrt(0.5)
    rest1 = np.eye(4)
    rest1[:3, :3] = Q.to_matrix(Q.from_axis_angle([0, 0, 1.0], math.pi / 2))
    rest1[:3, 3] = [0, 1, 0]
    world = np.stack([np.eye(4), rest1])
    ibm = np.linalg.inv(world).transpose(0, 2, 1).astype(np.float32)      # column-major
    wbytes = (np.round(w * 255).astype(np.uint8) if weights_normalized_ubyte else w)
    blobs = [pos.tobytes(), nrm.tobytes(), idx.tobytes() + b"\0\0", joints.tobytes(), wbytes.tobytes(), ibm.tobytes()]
    views, off = [], 0
    for b in blobs:
        views.append({"buffer": 0, "byteOffset": off, "byteLength": len(b)})
        off += len(b)
    binary = b"".join(blobs)
    acc = [
        {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
        {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
        {"bufferView": 3, "componentType": 5121, "count": 4, "type": "VEC4"},
        ({"bufferView": 4, "componentType": 5121, "count": 4, "type": "VEC4", "normalized": True}
         if weights_normalized_ubyte else {"bufferView": 4, "componentType": 5126, "count": 4, "type": "VEC4"}),
        {"bufferView": 5, "componentType": 5126, "count": 2, "type": "MAT4"},
    ]
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0, 2]}],
        "nodes": [{"name": "root", "children": [1]},
                  {"name": "tip", "translation": [0, 1, 0], "rotation": [0, 0, half, half]},
                  {"name": "quad", "mesh": 0, "skin": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "JOINTS_0": 3, "WEIGHTS_0": 4},
                                    "indices": 2}]}],
        "skins": [{"joints": [0, 1], "inverseBindMatrices": 5}],
        "accessors": acc, "bufferViews": views, "buffers": [{"byteLength": len(binary)}],
    }
    return doc, binary, dict(pos=pos, idx=idx.reshape(-1, 3), joints=joints, w=w, world=world)


def _write_glb(path, doc, binary):
    import json
    import struct

    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(js), 0x4E4F534A) + js
                     + struct.pack("<II", len(binary), 0x004E4942) + binary)


@pytest.mark.parametrize("container", ["glb", "gltf"])
def test_gltf_skin_reader(container, tmp_path):
    import base64
    import json

    from cgrender.geometry.mesh_io import load_gltf_skin, load_mesh

    doc, binary, exp = _gltf_doc(weights_normalized_ubyte=(container == "gltf"))
    if container == "glb":
        path = tmp_path / "quad.glb"
        _write_glb(path, doc, binary)
    else:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(binary).decode()
        path = tmp_path / "quad.gltf"
        path.write_text(json.dumps(doc))
    s = load_gltf_skin(path)
    assert s.joint_names == ["root", "tip"]
    np.testing.assert_array_equal(s.joint_parents, [-1, 0])
    np.testing.assert_allclose(s.positions, exp["pos"])
    np.testing.assert_array_equal(s.faces, exp["idx"])
    np.testing.assert_array_equal(s.joints, exp["joints"])
    np.testing.assert_allclose(s.weights, exp["w"], atol=1 / 255 if container == "gltf" else 0)
    # the rest hierarchy reproduces the bind pose: world_rest @ inverse_bind = I
    world = np.stack([s.rest_local[0], s.rest_local[0] @ s.rest_local[1]])
    np.testing.assert_allclose(world, exp["world"], atol=1e-7)
    np.testing.assert_allclose(world @ s.inverse_bind, np.tile(np.eye(4), (2, 1, 1)), atol=1e-6)
    # trimesh reads the same triangles (positions and faces) through load_mesh
    m = load_mesh(path)
    np.testing.assert_allclose(m.positions, s.positions, atol=1e-7)
    np.testing.assert_array_equal(m.faces, s.faces)
    # and the skin drives the skinning code: rest pose leaves it in place, turning the tip
    # joint moves only the weighted vertices
    idx, w = S.normalize_weights(s.joints, s.weights)
    mats = np.einsum("jab,jbc->jac", world, s.inverse_bind)
    p, _ = S.linear_blend(s.positions, s.normals, idx, w, mats)
    np.testing.assert_allclose(p, s.positions, atol=1e-6)


def test_gltf_skin_reader_errors(tmp_path):
    from cgrender.errors import MeshError
    from cgrender.geometry.mesh_io import load_gltf_skin

    doc, binary, _ = _gltf_doc()
    del doc["nodes"][2]["skin"]
    p = tmp_path / "noskin.glb"
    _write_glb(p, doc, binary)
    with pytest.raises(MeshError, match="no skinned mesh"):
        load_gltf_skin(p)
    (tmp_path / "bad.gltf").write_text("{not json")
    with pytest.raises(MeshError, match="cannot parse"):
        load_gltf_skin(tmp_path / "bad.gltf")
    with pytest.raises(MeshError, match="not found"):
        load_gltf_skin(tmp_path / "none.glb")


def test_rig_from_gltf_skin_poses_the_quad(tmp_path):
    from cgrender.geometry.mesh_io import SkinData, load_gltf_skin

    doc, binary, exp = _gltf_doc()
    p = tmp_path / "quad.glb"
    _write_glb(p, doc, binary)
    s = load_gltf_skin(p)
    # list the joints child-first to exercise the parents-first reordering
    flip = SkinData(s.positions, s.faces, s.normals, 1 - s.joints, s.weights, s.joint_names[::-1],
                    np.array([1, -1]), s.rest_local[::-1], s.inverse_bind[::-1])
    for skin in (s, flip):
        rig = S.rig_from_gltf_skin(skin)
        assert rig.skeleton.names == ["root", "tip"]
        mats = rig.skeleton.fk(rig.rest_pose) @ rig.inverse_bind
        np.testing.assert_allclose(mats, np.tile(np.eye(4), (2, 1, 1)), atol=1e-6)
        # turn the root 90 degrees about y: vertex 0 (all root) turns rigidly with it
        pose = rig.rest_pose.copy()
        pose[0] = Q.from_axis_angle([0, 1.0, 0], math.pi / 2)
        mats = rig.skeleton.fk(pose) @ rig.inverse_bind
        out, _ = S.linear_blend(skin.positions, None, rig.indices, rig.weights, mats)
        np.testing.assert_allclose(out, Q.rotate(pose[0], skin.positions), atol=1e-6)
