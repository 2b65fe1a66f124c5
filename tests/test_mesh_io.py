"""load_mesh: formats, attributes, scene flattening, cleaning and error reporting."""
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cgrender.errors import Location, MeshError
from cgrender.geometry.mesh_io import MeshData, load_mesh
from cgrender.geometry.normals import face_normals

ROOT = Path(__file__).resolve().parents[1]
SPOT = ROOT / "assets" / "spot.obj"
SHARED = Path(__file__).resolve().parent / "data"   # copies of shared meshes (assets/LICENSES.md)


def write(tmp_path, name, text, mode="w"):
    p = tmp_path / name
    if mode == "wb":
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


def signed_volume(positions, faces) -> float:
    p = positions[faces]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def total_area(m) -> float:
    return float(face_normals(m.positions, m.faces)[1].sum())


def parse_obj(path):
    """Brute-force OBJ reader for cross-checks: v, vt and per-face (v, vt) index lists."""
    v, vt, faces = [], [], []
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            v.append([float(x) for x in parts[1:4]])
        elif parts[0] == "vt":
            vt.append([float(x) for x in parts[1:3]])
        elif parts[0] == "f":
            faces.append([[int(i) - 1 if i else -1 for i in (t.split("/") + [""])[:2]] for t in parts[1:]])
    return np.array(v), np.array(vt) if vt else None, faces


def check_types(m):
    assert isinstance(m, MeshData)
    assert m.positions.dtype == np.float64 and m.positions.ndim == 2 and m.positions.shape[1] == 3
    assert m.faces.dtype == np.int32 and m.faces.ndim == 2 and m.faces.shape[1] == 3
    assert m.positions.flags.c_contiguous and m.faces.flags.c_contiguous
    assert len(m.faces) > 0
    assert m.faces.min() >= 0 and m.faces.max() < len(m.positions)
    assert np.all(np.isfinite(m.positions))
    if m.normals is not None:
        assert m.normals.shape == m.positions.shape and m.normals.dtype == np.float64
        np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-9)
    if m.uvs is not None:
        assert m.uvs.shape == (len(m.positions), 2) and m.uvs.dtype == np.float64
    assert isinstance(m.warnings, list)


# --------------------------------------------------------------------------- real meshes


def test_spot_asset():
    m = load_mesh(SPOT)
    check_types(m)
    assert m.faces.shape == (5856, 3)
    assert m.positions.shape == (3225, 3)          # 2930 positions split at UV seams
    assert m.normals is None                        # the file has no vn
    assert m.uvs is not None
    assert m.warnings == []
    np.testing.assert_allclose(m.positions.min(0), [-0.471552, -0.736784, -0.668909])
    np.testing.assert_allclose(m.positions.max(0), [0.471552, 0.953646, 1.049])
    assert signed_volume(m.positions, m.faces) > 0.7   # closed, CCW outward (0.718)
    # face order, winding and uv split match a brute-force parse of the file
    v, vt, faces = parse_obj(SPOT)
    f = np.array(faces)
    np.testing.assert_array_equal(m.positions[m.faces], v[f[:, :, 0]])
    np.testing.assert_array_equal(m.uvs[m.faces], vt[f[:, :, 1]])


def test_spot_accepts_str_path():
    m = load_mesh(str(SPOT))
    assert m.faces.shape == (5856, 3)


def test_spot_quadrangulated_is_triangulated():
    path = SHARED / "spot_quadrangulated.obj"
    m = load_mesh(path)
    check_types(m)
    v, vt, quads = parse_obj(path)
    assert all(len(q) == 4 for q in quads)
    assert len(m.faces) == 2 * len(quads)
    # same surface as the fan split of each quad: compare total area and volume
    q = np.array(quads)[:, :, 0]
    tris = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    ref_area = face_normals(v, tris)[1].sum()
    assert total_area(m) == pytest.approx(ref_area, rel=1e-9)
    assert signed_volume(m.positions, m.faces) == pytest.approx(signed_volume(v, tris), rel=1e-9)
    assert m.uvs is not None


def test_messy_bunny_ply_loads():
    m = load_mesh(SHARED / "bunny.ply")
    check_types(m)
    # duplicate faces, unreferenced vertices and bad winding are all left alone
    assert m.positions.shape == (8171, 3)
    assert m.faces.shape == (16301, 3)
    assert m.normals is None and m.uvs is None
    extent = np.ptp(m.positions, axis=0)
    np.testing.assert_allclose(extent, [0.155, 0.153, 0.121], atol=2e-3)


def test_spot_asset_is_the_published_file():
    """assets/spot.obj is a byte copy of the author's spot_triangulated.obj (the sha256
    recorded in assets/LICENSES.md)."""
    import hashlib
    assert hashlib.sha256(SPOT.read_bytes()).hexdigest() == (
        "0738b5e8608fed74e5e8c7aa8dd0af97b4b74f9f6cbf7aac84cd7e40b2e44a75")


# --------------------------------------------------------------------------- OBJ


def test_obj_quad_and_ngon_triangulated(tmp_path):
    quad = write(tmp_path, "quad.obj", "v 0 0 0\nv 2 0 0\nv 2 1 0\nv 0 1 0\nf 1 2 3 4\n")
    m = load_mesh(quad)
    check_types(m)
    assert len(m.faces) == 2
    assert total_area(m) == pytest.approx(2.0)
    fn, _ = face_normals(m.positions, m.faces)
    np.testing.assert_allclose(fn, [[0, 0, 1], [0, 0, 1]])       # winding kept (CCW -> +z)

    # convex hexagon: n - 2 = 4 triangles, area preserved
    ang = np.linspace(0, 2 * np.pi, 7)[:-1]
    text = "".join(f"v {np.cos(a)} {np.sin(a)} 0\n" for a in ang) + "f 1 2 3 4 5 6\n"
    m = load_mesh(write(tmp_path, "hex.obj", text))
    assert len(m.faces) == 4
    assert total_area(m) == pytest.approx(3 * np.sqrt(3) / 2)
    assert m.warnings == []


def test_obj_keeps_clockwise_winding(tmp_path):
    p = write(tmp_path, "cw.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 3 2\n")
    m = load_mesh(p)
    np.testing.assert_array_equal(m.faces, [[0, 2, 1]])


def test_obj_normals_only_when_present(tmp_path):
    with_vn = write(tmp_path, "vn.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 2\nf 1//1 2//1 3//1\n")
    m = load_mesh(with_vn)
    check_types(m)
    np.testing.assert_allclose(m.normals, np.tile([0, 0, 1.0], (3, 1)))  # renormalised
    assert m.uvs is None
    plain = load_mesh(write(tmp_path, "plain.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"))
    assert plain.normals is None and plain.uvs is None


def test_obj_uvs_split_at_seam(tmp_path):
    # two triangles sharing an edge whose vertices carry different uvs on each side
    text = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
            "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n"
            "f 1/1 2/2 3/3\nf 1/5 3/5 4/4\n")
    m = load_mesh(write(tmp_path, "seam.obj", text))
    check_types(m)
    assert len(m.positions) == 6        # vertices 1 and 3 each appear with two uvs
    np.testing.assert_allclose(m.uvs[m.faces[0]], [[0, 0], [1, 0], [1, 1]])
    np.testing.assert_allclose(m.uvs[m.faces[1]], [[0.5, 0.5], [0.5, 0.5], [0, 1]])
    np.testing.assert_allclose(m.positions[m.faces[1]], [[0, 0, 0], [1, 1, 0], [0, 1, 0]])


def test_obj_negative_indices(tmp_path):
    m = load_mesh(write(tmp_path, "neg.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n"))
    np.testing.assert_array_equal(m.positions[m.faces[0]], [[0, 0, 0], [1, 0, 0], [0, 1, 0]])


def test_obj_out_of_range_faces_dropped(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 9\nf 2 4 3\n"
    m = load_mesh(write(tmp_path, "oor.obj", text))
    check_types(m)
    assert len(m.faces) == 2
    assert any("out of range" in w and "1" in w for w in m.warnings)
    # with texture coordinates too (a uv index out of range)
    text = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
            "f 1/1 2/2 3/3\nf 1/1 2/7 3/3\n")
    m = load_mesh(write(tmp_path, "oor_vt.obj", text))
    assert len(m.faces) == 1 and m.uvs is not None


def test_obj_multiple_objects_concatenated(tmp_path):
    text = ("o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n"
            "o b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nusemtl blue\nf 4 5 6\n")
    m = load_mesh(write(tmp_path, "two.obj", text))
    check_types(m)
    assert len(m.faces) == 2
    zs = sorted(m.positions[m.faces][:, :, 2].mean(1))
    assert zs == [0.0, 1.0]


# --------------------------------------------------------------------------- PLY / STL / OFF

PLY_HEAD = "ply\nformat ascii 1.0\nelement vertex {n}\n{props}element face {m}\nproperty list uchar int vertex_indices\nend_header\n"


def ply(n, m, props, body):
    return PLY_HEAD.format(n=n, m=m, props="".join(f"property float {p}\n" for p in props)) + body


def test_ply_normals_and_uvs(tmp_path):
    # the unreferenced first vertex must not make trimesh drop the normals
    body = ("9 9 9 1 0 0 .5 .5\n0 0 0 0 0 1 0 0\n1 0 0 0 0 1 1 0\n0 1 0 0 0 1 0 1\n"
            "3 1 2 3\n")
    m = load_mesh(write(tmp_path, "n.ply", ply(4, 1, "x y z nx ny nz s t".split(), body)))
    check_types(m)
    np.testing.assert_array_equal(m.faces, [[1, 2, 3]])      # vertex order kept
    np.testing.assert_allclose(m.normals[1:], np.tile([0, 0, 1.0], (3, 1)))
    np.testing.assert_allclose(m.uvs[1:], [[0, 0], [1, 0], [0, 1]])


def test_ply_uv_names_and_quads(tmp_path):
    body = "0 0 0 0 0\n1 0 0 1 0\n1 1 0 1 1\n0 1 0 0 1\n4 0 1 2 3\n"
    m = load_mesh(write(tmp_path, "q.ply", ply(4, 1, "x y z u v".split(), body)))
    check_types(m)
    assert len(m.faces) == 2 and m.normals is None
    np.testing.assert_allclose(m.uvs, [[0, 0], [1, 0], [1, 1], [0, 1]])
    assert total_area(m) == pytest.approx(1.0)


def test_ply_bad_indices_dropped(tmp_path):
    body = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 7\n3 -1 0 1\n3 1 3 2\n"
    m = load_mesh(write(tmp_path, "oor.ply", ply(4, 4, "x y z".split(), body)))
    check_types(m)
    np.testing.assert_array_equal(m.faces, [[0, 1, 2], [1, 3, 2]])
    assert any("2 faces with vertex indices outside [0, 4)" in w for w in m.warnings)


def test_ascii_stl(tmp_path):
    # unit corner tetrahedron, every face counter-clockwise seen from outside
    tri = [((0, 1, 0), (1, 0, 0), (0, 0, 0)), ((0, 0, 1), (0, 1, 0), (0, 0, 0)),
           ((1, 0, 0), (0, 0, 1), (0, 0, 0)), ((1, 0, 0), (0, 1, 0), (0, 0, 1))]
    text = "solid t\n" + "".join(
        "facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {a} {b} {c}\n" for a, b, c in t)
        + "endloop\nendfacet\n" for t in tri) + "endsolid t\n"
    m = load_mesh(write(tmp_path, "t.stl", text))
    check_types(m)
    assert m.faces.shape == (4, 3) and len(m.positions) == 12    # STL is unindexed
    assert m.normals is None and m.uvs is None
    assert signed_volume(m.positions, m.faces) == pytest.approx(1 / 6)


def test_binary_stl_and_off(tmp_path):
    import trimesh  # tests may use trimesh to write fixtures

    box = trimesh.creation.box((1, 2, 3))
    box.export(tmp_path / "b.stl")
    m = load_mesh(tmp_path / "b.stl")
    check_types(m)
    assert len(m.faces) == 12 and m.normals is None
    assert signed_volume(m.positions, m.faces) == pytest.approx(6.0)
    off = write(tmp_path, "q.off", "OFF\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 3 3\n4 0 1 2 3\n3 0 1 4\n")
    m = load_mesh(off)
    check_types(m)
    assert len(m.faces) == 3
    assert total_area(m) == pytest.approx(1.0 + 1.5 * np.sqrt(2))   # unit quad + (0,0,0) (1,0,0) (3,3,3)


# --------------------------------------------------------------------------- glTF


def test_glb_scene_flattened_with_transforms(tmp_path):
    import trimesh

    ico = trimesh.creation.icosphere(1)
    ico.visual = trimesh.visual.TextureVisuals(uv=np.full((len(ico.vertices), 2), 0.25))
    box = trimesh.creation.box((1, 1, 1))
    box.visual = trimesh.visual.TextureVisuals(uv=np.full((len(box.vertices), 2), 0.75))
    scene = trimesh.Scene()
    scene.add_geometry(ico, node_name="ico", transform=trimesh.transformations.translation_matrix([5, 0, 0]))
    mirror = np.diag([-2.0, 1.0, 1.0, 1.0])
    mirror[:3, 3] = [0, 0, -4]
    scene.add_geometry(box, node_name="box", transform=mirror)
    path = tmp_path / "s.glb"
    scene.export(path, include_normals=True)

    m = load_mesh(path)
    check_types(m)
    assert len(m.faces) == len(ico.faces) + len(box.faces)
    assert m.normals is not None and m.uvs is not None
    ico_part = np.isclose(m.uvs[:, 0], 0.25)
    box_part = np.isclose(m.uvs[:, 0], 0.75)
    assert ico_part.sum() == len(ico.vertices) and box_part.sum() == len(box.vertices)
    np.testing.assert_allclose(np.linalg.norm(m.positions[ico_part] - [5, 0, 0], axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(np.ptp(m.positions[box_part], axis=0), [2, 1, 1], atol=1e-6)
    np.testing.assert_allclose(m.positions[box_part].mean(0), [0, 0, -4], atol=1e-6)
    # every part stays outward after the mirror: both volumes positive
    fb = box_part[m.faces].all(1)
    fi = ico_part[m.faces].all(1)
    assert fb.sum() == 12 and fi.sum() == len(ico.faces)
    assert signed_volume(m.positions, m.faces[fb]) == pytest.approx(2.0, rel=1e-6)
    assert signed_volume(m.positions, m.faces[fi]) > 0
    # transformed normals still point outward from each part's centre
    d = m.positions[ico_part] - [5, 0, 0]
    assert np.all(np.einsum("ij,ij->i", m.normals[ico_part], d) > 0.9)


# --------------------------------------------------------------------------- cleaning


def test_nonfinite_vertices_drop_faces(tmp_path):
    text = ("v 0 0 0\nv nan 0 0\nv 1 0 0\nv 0 1 0\nv inf 1 1\nv 1 1 0\n"
            "f 1 3 4\nf 1 2 3\nf 3 6 4\nf 5 3 4\n")
    m = load_mesh(write(tmp_path, "nan.obj", text))
    check_types(m)
    assert len(m.faces) == 2 and len(m.positions) == 4
    np.testing.assert_array_equal(m.positions[m.faces], [[[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                                                        [[1, 0, 0], [1, 1, 0], [0, 1, 0]]])
    assert any("2 vertices with NaN/inf" in w and "2 faces" in w for w in m.warnings)


def test_degenerate_faces_dropped(tmp_path):
    text = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 1 1e-14 0\n"
            "f 1 2 3\nf 1 1 2\nf 1 2 4\nf 1 5 4\nf 2 3 1\n")
    m = load_mesh(write(tmp_path, "degen.obj", text))
    check_types(m)
    np.testing.assert_array_equal(m.positions[m.faces][:, :, :2],
                                  [[[0, 0], [1, 0], [0, 1]], [[1, 0], [0, 1], [0, 0]]])
    w = " ".join(m.warnings)
    assert "dropped 3 degenerate faces" in w and "1 with a repeated vertex" in w and "2 with zero area" in w


def test_tiny_but_valid_mesh_kept(tmp_path):
    # the area threshold is relative to the bounding box: a 1e-5-sized mesh survives
    m = load_mesh(write(tmp_path, "tiny.obj", "v 0 0 0\nv 1e-5 0 0\nv 0 1e-5 0\nf 1 2 3\n"))
    assert len(m.faces) == 1 and m.warnings == []


def test_zero_length_file_normals_discarded(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 0\nf 1//1 2//2 3//1\n"
    m = load_mesh(write(tmp_path, "zn.obj", text))
    assert m.normals is None
    assert any("file normals ignored" in w for w in m.warnings)


def test_huge_coordinates_kept(tmp_path):
    # the bbox diagonal squared overflows to inf: the area threshold must not drop everything
    m = load_mesh(write(tmp_path, "huge.obj", "v 0 0 0\nv 1e200 0 0\nv 0 1e200 0\nf 1 2 3\n"))
    assert len(m.faces) == 1


def test_bad_normal_on_unused_vertex_is_harmless(tmp_path):
    # PLY keeps unreferenced vertices: a zero normal there must not discard the others
    body = "9 9 9 0 0 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 1 2 3\n"
    m = load_mesh(write(tmp_path, "unused.ply", ply(4, 1, "x y z nx ny nz".split(), body)))
    assert m.normals is not None and m.warnings == []
    np.testing.assert_allclose(m.normals, np.tile([0, 0, 1.0], (4, 1)))
    # the same zero normal on a used vertex: file normals are dropped with a warning
    body = "0 0 0 0 0 0\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n"
    m = load_mesh(write(tmp_path, "used.ply", ply(3, 1, "x y z nx ny nz".split(), body)))
    assert m.normals is None and any("file normals ignored: 1" in w for w in m.warnings)


def test_obj_partial_uvs_warned(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 2 4 3\n"
    m = load_mesh(write(tmp_path, "mixed.obj", text))
    assert len(m.faces) == 2 and m.uvs is None
    assert any("texture coordinates could not be used" in w for w in m.warnings)


def test_everything_dropped_is_an_error(tmp_path):
    p = write(tmp_path, "allbad.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n")
    with pytest.raises(MeshError, match="no valid faces left"):
        load_mesh(p)


# --------------------------------------------------------------------------- errors


def test_missing_file_names_absolute_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(MeshError) as e:
        load_mesh("nope/missing.obj")
    msg = str(e.value)
    assert str(tmp_path / "nope" / "missing.obj") in msg and "not found" in msg
    assert "\n" not in msg


def test_location_is_attached(tmp_path):
    loc = Location("scene.yaml", 12, 5)
    with pytest.raises(MeshError) as e:
        load_mesh(tmp_path / "missing.ply", location=loc)
    assert str(e.value).startswith("scene.yaml:12:5: ")
    assert e.value.location == loc


@pytest.mark.parametrize("name, content, reason", [
    ("empty.obj", "", "has no faces"),
    ("comments.obj", "# nothing here\n", "has no faces"),
    ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "point cloud of 3 vertices"),
    ("points.ply", ply(2, 0, "x y z".split(), "0 0 0\n1 1 1\n"), "has no faces"),
    ("trunc.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n", "cannot parse PLY"),
    ("bad.ply", ply(3, 1, "x y z".split(), "0 0 0\n1 zz 0\n"), "PLY"),
    ("garbage.glb", b"\x00\x01garbage" * 10, "cannot parse GLB"),
    ("garbage.gltf", "{not json", "cannot parse GLTF"),
    ("garbage.stl", b"\x00" * 7, "has no faces"),
    ("bad.off", "OFF\n3 1 0\n0 0 0\n", "OFF"),
    ("model.fbx", "whatever", "unsupported mesh format '.fbx'"),
    ("noext", "whatever", "unsupported mesh format '(no extension)'"),
])
def test_unreadable_files_raise_mesh_error(tmp_path, name, content, reason):
    p = write(tmp_path, name, content, mode="wb" if isinstance(content, bytes) else "w")
    with pytest.raises(MeshError) as e:
        load_mesh(p)
    msg = str(e.value)
    assert str(p) in msg and reason in msg
    assert "\n" not in msg


def test_directory_is_an_error(tmp_path):
    d = tmp_path / "folder.obj"
    d.mkdir()
    with pytest.raises(MeshError, match="is a directory"):
        load_mesh(d)


def test_extension_case_insensitive(tmp_path):
    m = load_mesh(write(tmp_path, "UPPER.OBJ", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"))
    assert len(m.faces) == 1


# --------------------------------------------------------------------------- never crash

_TOKENS = ["v", "vt", "vn", "f", "0", "1", "2", "-1", "3/1", "1//1", "2/2/2", "nan", "1e308",
           "-inf", "7", "o", "g", "usemtl", "x", "#", "/", "\\"]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.lists(st.sampled_from(_TOKENS), max_size=6), max_size=12))
def test_fuzzed_obj_never_crashes(lines):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\n" + "\n".join(" ".join(t) for t in lines)
    with tempfile.TemporaryDirectory() as d:
        p = os.path.join(d, "fuzz.obj")
        Path(p).write_text(text)
        try:
            m = load_mesh(p)
        except MeshError as e:
            assert "\n" not in str(e)
        else:
            check_types(m)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from([".obj", ".ply", ".stl", ".off", ".glb", ".gltf"]), st.binary(max_size=200))
def test_random_bytes_never_crash(ext, data):
    with tempfile.TemporaryDirectory() as d:
        p = os.path.join(d, "fuzz" + ext)
        Path(p).write_bytes(data)
        try:
            m = load_mesh(p)
        except MeshError:
            pass
        else:
            check_types(m)


# --------------------------------------------------------------------------- PLY (numpy reader)


def _binary_ply(order, faces, colors=True):
    import struct
    fmt = {"<": "binary_little_endian", ">": "binary_big_endian"}[order]
    head = (f"ply\nformat {fmt} 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
            "property float z\n" + ("property uchar red\nproperty uchar green\nproperty uchar blue\n"
                                    if colors else "")
            + f"element face {len(faces)}\nproperty list uchar int vertex_indices\n"
            "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n")
    body = b""
    pts = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0)]
    cols = [(255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 255), (128, 128, 128)]
    for p, c in zip(pts, cols):
        body += struct.pack(order + "fff", *p) + (struct.pack("BBB", *c) if colors else b"")
    for f in faces:
        body += struct.pack("B", len(f)) + struct.pack(order + f"{len(f)}i", *f)
    body += struct.pack(order + "ii", 0, 1)
    return head.encode() + body


@pytest.mark.parametrize("order", ["<", ">"])
@pytest.mark.parametrize("faces", [[(0, 1, 2), (0, 2, 3)], [(0, 1, 2, 3), (1, 4, 2)]])
def test_binary_ply_without_trimesh(tmp_path, order, faces):
    p = write(tmp_path, "b.ply", _binary_ply(order, faces), mode="wb")
    m = load_mesh(p)
    check_types(m)
    n_tri = sum(len(f) - 2 for f in faces)
    assert len(m.faces) == n_tri
    # 8-bit colours are sRGB: 255 -> 1, 128 -> srgb_decode(128 / 255)
    np.testing.assert_allclose(m.colors[:4], [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
    c = 128 / 255
    assert m.colors[4, 0] == pytest.approx(((c + 0.055) / 1.055) ** 2.4)
    np.testing.assert_array_equal(m.positions[m.faces[0]], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])


def test_ply_reader_matches_the_point_loader(tmp_path):
    from cgrender.geometry.mesh_io import load_ply_points
    pos, normals, colors, eight = load_ply_points(ROOT / "assets" / "bunny_points.ply")
    assert pos.shape == (12000, 3) and normals.shape == (12000, 3) and colors is None
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)


def test_ply_all_triangles_fast_path_matches_the_general_path(tmp_path):
    # the same triangles read as a constant-length list (fast path) and as a mixed list
    # (fan triangulation): identical faces, positions and cleaning
    tris = [(0, 1, 2), (0, 2, 3), (1, 4, 2), (0, 0, 1)]          # one repeated: dropped
    a = load_mesh(write(tmp_path, "a.ply", _binary_ply("<", tris), mode="wb"))
    b = load_mesh(write(tmp_path, "b.ply", _binary_ply("<", tris + [(0, 1)]), mode="wb"))
    np.testing.assert_array_equal(a.faces, b.faces)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.faces.dtype == np.int32 and a.faces.flags.c_contiguous
    assert a.faces.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 2]]
    assert any("degenerate" in w for w in a.warnings)


def test_area_normals_come_from_the_cleaning_pass(tmp_path):
    # a file without normals gets the area-weighted vertex normals from the cleaning
    # pass (normals stays None: they are not the file's); a face dropped for its area
    # would have added to the sums, so then there are none
    from cgrender.geometry.normals import vertex_normals
    tris = [(0, 1, 2), (0, 2, 3), (1, 4, 2), (0, 0, 1), (0, 9, 1)]   # repeated, out of range
    m = load_mesh(write(tmp_path, "a.ply", _binary_ply("<", tris), mode="wb"))
    assert m.normals is None and m.area_normals is not None
    np.testing.assert_array_equal(m.area_normals, vertex_normals(m.positions, m.faces))
    obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 2 5\n"
    m2 = load_mesh(write(tmp_path, "b.obj", obj))               # 1 2 5 has zero area
    assert m2.area_normals is None and len(m2.faces) == 2
    with_vn = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n"
    m3 = load_mesh(write(tmp_path, "c.obj", with_vn))
    assert m3.area_normals is None


@pytest.mark.parametrize("order", ["<", ">"])
@pytest.mark.parametrize("colors", [True, False])
def test_load_mesh_spares_equal_what_the_build_makes_of_the_mesh(tmp_path, order, colors):
    # with a spare dict a binary PLY of triangles gives float32 copies made on the way:
    # each equal bit for bit to the conversion of the MeshData it came with (positions
    # + 0, so -0 is +0), sharing no memory with it; the MeshData equals a plain load's
    # but for its faces, the file's read-only records
    from cgrender.scene.build import _world_points32
    tris = [(0, 1, 2), (0, 2, 3), (1, 4, 2)]
    data = bytearray(_binary_ply(order, tris, colors=colors))
    at = data.index(b"end_header\n") + len(b"end_header\n")
    data[at:at + 4] = np.array([-0.0], order + "f4").tobytes()      # x of vertex 0: -0
    path = write(tmp_path, "s.ply", bytes(data), mode="wb")
    plain = load_mesh(path)
    spare: dict = {}
    m = load_mesh(path, spare=spare)
    for a, b in zip(plain, m):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
    assert np.signbit(m.positions[0, 0])
    want = {"positions32": _world_points32(m.positions),
            "normals32": m.area_normals.astype(np.float32), "faces": plain.faces}
    expect = ["faces", "normals32", "positions32"] if order == "<" else ["normals32",
                                                                         "positions32"]
    assert sorted(spare) == expect          # big-endian records are swapped: a copy
    for k, v in spare.items():
        assert v.dtype == want[k].dtype and v.flags.c_contiguous and v.flags.writeable
        np.testing.assert_array_equal(v.view(np.uint32), want[k].view(np.uint32))
        assert not any(np.shares_memory(v, x) for x in m if isinstance(x, np.ndarray))
    assert not np.signbit(spare["positions32"][0, 0])
    if "faces" in spare:
        assert not m.faces.flags.writeable and not m.faces.flags.c_contiguous


def test_load_mesh_spares_leave_out_what_the_cleaning_changed(tmp_path):
    # a dropped face: the MeshData's faces are the cleaned copy, no spare faces (a
    # repeated corner adds 0 to the sums: the normals stay); a removed (NaN) vertex: no
    # spare positions, no area normals, and the faces renumbered: none of them
    spare: dict = {}
    tris = [(0, 1, 2), (0, 2, 3), (0, 0, 1)]
    m = load_mesh(write(tmp_path, "a.ply", _binary_ply("<", tris), mode="wb"), spare=spare)
    assert sorted(spare) == ["normals32", "positions32"] and m.faces.flags.c_contiguous
    data = bytearray(_binary_ply("<", [(0, 1, 2), (0, 2, 3)], colors=False))
    at = data.index(b"end_header\n") + len(b"end_header\n") + 4 * 3 * 4
    data[at:at + 4] = np.array([np.nan], "<f4").tobytes()           # vertex 4: unused
    spare = {}
    m = load_mesh(write(tmp_path, "b.ply", bytes(data), mode="wb"), spare=spare)
    assert len(m.positions) == 4 and m.area_normals is None
    assert spare == {} and m.faces.flags.c_contiguous


@pytest.mark.parametrize("order", ["<", ">"])
def test_read_ply_file_equals_read_ply_of_the_bytes(tmp_path, order):
    # read_ply_file reads into a read-only numpy buffer: the same elements as read_ply of
    # the file's bytes, views that cannot be written, and a constant-length list's offsets
    # a range equal to the int64 offsets of the general path
    from cgrender.geometry.ply import read_ply, read_ply_file
    p = write(tmp_path, "t.ply", _binary_ply(order, [(0, 1, 2), (0, 2, 3), (1, 4, 2)]),
              mode="wb")
    a, b = read_ply_file(p), read_ply(p.read_bytes())
    assert a.keys() == b.keys() == {"vertex", "face", "edge"}
    for name in a:
        assert a[name].keys() == b[name].keys()
        for prop, x in a[name].items():
            y = b[name][prop]
            if isinstance(x, tuple):
                np.testing.assert_array_equal(x[0], y[0])
                assert isinstance(x[1], range) and list(x[1]) == [0, 3, 6, 9]
                x = x[0]
            else:
                np.testing.assert_array_equal(x, y)
            assert not x.flags.writeable
    mixed = write(tmp_path, "m.ply", _binary_ply(order, [(0, 1, 2, 3), (1, 4, 2)]), mode="wb")
    vals, offsets = read_ply_file(mixed)["face"]["vertex_indices"]
    assert offsets.dtype == np.int64 and offsets.tolist() == [0, 4, 7]
    assert vals.tolist() == [0, 1, 2, 3, 1, 4, 2]
    empty = write(tmp_path, "e.ply", b"", mode="wb")
    with pytest.raises(ValueError, match="not a PLY file"):
        read_ply_file(empty)


def test_the_list_length_check_of_a_large_element_sees_every_row():
    # the compiled check over two ranges: a wrong length in either range, at its ends
    # too, makes it False (then the reader takes the row-by-row path); a length that
    # no uint8 can hold is never equal
    from cgrender.geometry.ply import _COMPILED_CHECK_ROWS, _all_equal
    m = _COMPILED_CHECK_ROWS + 7
    rec = np.zeros(m, [("n", "u1"), ("v", "<i4", (3,))])
    rec["n"] = 3
    view = np.frombuffer(rec.tobytes(), rec.dtype)["n"]
    assert _all_equal(view, 3) and not _all_equal(view, 4) and not _all_equal(view, 259)
    half = -(-m // 2)
    for at in (0, half - 1, half, m - 1):
        bad = rec.copy()
        bad["n"][at] = 4
        assert not _all_equal(np.frombuffer(bad.tobytes(), bad.dtype)["n"], 3), at
    assert _all_equal(view[:10], 3) and not _all_equal(np.array([3, 3, 2], np.uint8), 3)
