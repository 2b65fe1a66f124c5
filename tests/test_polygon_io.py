"""OBJ polygons in (quads kept), OBJ / PLY out, atomically."""
import os
from pathlib import Path

import numpy as np
import pytest

from cgrender.errors import MeshError
from cgrender.geometry import polygon_io as P
from cgrender.geometry.mesh_io import load_mesh

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(__file__).resolve().parent / "data"


def write(tmp_path, text, name="m.obj"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_quads_and_ngons_are_kept_with_face_varying_uvs():
    m = P.read_obj_polygons(ROOT / "assets" / "spot_control_mesh.obj")
    assert len(m.positions) == 188 and m.polygons.n_faces == 180
    assert sorted(np.bincount(m.polygons.sizes).tolist()) == [0, 0, 0, 4, 16, 160]
    assert m.uvs.shape == (267, 2) and m.uv_polygons.sizes.tolist() == m.polygons.sizes.tolist()
    # the first face line, 1-based in the file
    first = next(l for l in (ROOT / "assets" / "spot_control_mesh.obj").read_text().splitlines()
                 if l.startswith("f "))
    toks = [t.split("/") for t in first.split()[1:]]
    assert m.polygons.face(0).tolist() == [int(t[0]) - 1 for t in toks]
    assert m.uv_polygons.face(0).tolist() == [int(t[1]) - 1 for t in toks]


def test_quadrangulated_spot_reads_as_quads():
    m = P.read_obj_polygons(SHARED / "spot_quadrangulated.obj")
    assert m.polygons.n_faces == 2928 and np.all(m.polygons.sizes == 4)
    assert len(m.positions) == 2930 and m.uvs.shape == (3225, 2)


def test_statement_forms_negative_indices_and_continuations(tmp_path):
    p = write(tmp_path, """# comment
v 0 0 0
v 1 0 0 0.5 0.5 0.5
v 1 1 0
vt 0 0
vt 1
vt 1 1
vn 0 0 1
o thing
g group
f 1/1/1 2/2/1 3/3/1   # trailing comment
v 0 1 0
vt 0 1
f -4//1 -2//1 \\
  -1//1
f -4/-4 -3/-3 -2/-2 -1/-1
""")
    m = P.read_obj_polygons(p)
    assert m.polygons.sizes.tolist() == [3, 3, 4]
    assert m.polygons.face(1).tolist() == [0, 2, 3]
    assert m.polygons.face(2).tolist() == [0, 1, 2, 3]
    # the middle face has no vt: uvs dropped with a warning
    assert m.uvs is None and "no texture coordinate" in m.warnings[0]
    np.testing.assert_array_equal(m.positions[1], [1, 0, 0])


@pytest.mark.parametrize("text,match", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", r"m.obj:4: face corner '4' refers to a vertex"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", r"m.obj:4: face corner '0'"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", r"m.obj:4: a face needs at least 3 corners"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 x 3\n", r"m.obj:4: cannot parse the face corner 'x'"),
    ("v 0 0 0\nv 1 0 zz\nv 0 1 0\nf 1 2 3\n", r"cannot parse a coordinate"),
    ("v 0 0 0\nv 1 0\n", r"m.obj:2: a 'v' statement needs 3 coordinates"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", r"has no faces"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/2\n", r"m.obj:5: .*texture coordinate that does not exist"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2\nf 1 2 3\n", r"m.obj:4: a face uses a vertex more than once"),
    ("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", r"vertex 2 used by a face has a non-finite"),
])
def test_errors_name_file_and_line(tmp_path, text, match):
    with pytest.raises(MeshError, match=match):
        P.read_obj_polygons(write(tmp_path, text))


def test_missing_file(tmp_path):
    with pytest.raises(MeshError, match="file not found"):
        P.read_obj_polygons(tmp_path / "nope.obj")
    with pytest.raises(MeshError, match="is a directory"):
        P.read_obj_polygons(tmp_path)


def test_obj_round_trip_is_exact(tmp_path):
    m = P.read_obj_polygons(ROOT / "assets" / "spot_control_mesh.obj")
    rng = np.random.default_rng(0)
    pos = m.positions + rng.normal(0, 1e-3, m.positions.shape)        # full float64 digits
    out = tmp_path / "sub" / "o.obj"
    P.write_obj(out, pos, m.polygons, m.uvs, m.uv_polygons, header="hello\nworld")
    back = P.read_obj_polygons(out)
    np.testing.assert_array_equal(back.positions, pos)
    np.testing.assert_array_equal(back.polygons.indices, m.polygons.indices)
    np.testing.assert_array_equal(back.polygons.offsets, m.polygons.offsets)
    np.testing.assert_array_equal(back.uvs, m.uvs)
    np.testing.assert_array_equal(back.uv_polygons.indices, m.uv_polygons.indices)
    assert out.read_text().startswith("# hello\n# world\nv ")


def test_ply_writes_polygons_and_corner_texcoords_that_trimesh_reads(tmp_path):
    m = P.read_obj_polygons(ROOT / "assets" / "torus_quads.obj")
    uv = np.stack([np.arange(len(m.positions)) / 100.0, np.zeros(len(m.positions))], 1)
    out = tmp_path / "t.ply"
    P.write_ply(out, m.positions, m.polygons, uv, m.polygons, comment="torus")
    head = out.read_bytes()[:400].decode("latin-1")
    assert head.startswith("ply\nformat binary_little_endian 1.0\ncomment torus\n")
    assert "property list uchar float texcoord" in head
    back = load_mesh(out)                  # trimesh triangulates: 2 triangles per quad
    assert back.faces.shape == (2 * m.polygons.n_faces, 3)
    # every loaded vertex is one of ours with its own uv (float32 in the file)
    d = ((back.positions[:, None] - m.positions[None]) ** 2).sum(-1)
    j = d.argmin(1)
    assert d.min(1).max() < 1e-20
    np.testing.assert_allclose(back.uvs, uv[j], atol=1e-6)
    # mixed sizes, no uvs (trimesh 5.2.4 cannot read binary PLY lists of mixed lengths,
    # so the bytes are checked by hand)
    P.write_ply(tmp_path / "mixed.ply", np.eye(4, 3), [[0, 1, 2, 3], [0, 3, 2]])
    data = (tmp_path / "mixed.ply").read_bytes()
    body = data[data.index(b"end_header\n") + 11:]
    np.testing.assert_array_equal(np.frombuffer(body[:96], "<f8").reshape(4, 3), np.eye(4, 3))
    faces = body[96:]
    assert faces[0] == 4 and np.frombuffer(faces[1:17], "<i4").tolist() == [0, 1, 2, 3]
    assert faces[17] == 3 and np.frombuffer(faces[18:30], "<i4").tolist() == [0, 3, 2]
    assert len(faces) == 30


def test_writes_are_atomic(tmp_path, monkeypatch):
    target = tmp_path / "keep.obj"
    target.write_text("old")

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(P.np, "savetxt", boom)
    with pytest.raises(RuntimeError):
        P.write_obj(target, np.eye(3), [[0, 1, 2]])
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["keep.obj"]
    with pytest.raises(MeshError, match="unsupported format '.stl'"):
        P.write_mesh(tmp_path / "x.stl", np.eye(3), [[0, 1, 2]])


# ------------------------------------------------------------------ OpenSubdiv t tags

GRID_OBJ = "".join(f"v {i} {j} 0\n" for j in range(4) for i in range(4)) + "".join(
    f"f {i + 4 * j + 1} {i + 4 * j + 2} {i + 4 * j + 6} {i + 4 * j + 5}\n"
    for j in range(3) for i in range(3))


def test_obj_t_tags_read_with_opensubdivs_meaning(tmp_path):
    m = P.read_obj_polygons(write(tmp_path, GRID_OBJ + (
        "t crease 4/1/0 5 6 6 10 2.5\n"           # two pairs, one sharpness for both
        "t crease 4/3/0 0 1 1 2 3 -1 4\n"         # several floats: pair k takes float 2k
        "t corner 2/1/0 0 15 10\n"
        "t hole 1/0/0 4\n"
        "t interpolateboundary 1/0/0 1\n"         # 1 is edge-AND-corner in OpenSubdiv
        "t creasemethod 0/0/1 chaikin\n"
        "t smoothtriangles 0/0/1 smooth\n")))
    t = m.tags
    np.testing.assert_array_equal(t.creases, [[5, 6], [6, 10], [0, 1], [1, 2]])
    np.testing.assert_allclose(t.crease_sharpness, [2.5, 2.5, 3.0, 4.0])
    np.testing.assert_array_equal(t.corners, [0, 15])
    np.testing.assert_allclose(t.corner_sharpness, [10, 10])
    np.testing.assert_array_equal(t.holes, [4])
    assert (t.boundary, t.crease_method, t.smooth_triangles) == ("edge-and-corner", "chaikin", True)
    assert m.warnings == []
    m0 = P.read_obj_polygons(write(tmp_path, GRID_OBJ + "t interpolateboundary 1/0/0 0\n"
                                   "t creasemethod 0/0/1 normal\n", "b.obj"))
    assert (m0.tags.boundary, m0.tags.crease_method) == ("none", "uniform")
    m2 = P.read_obj_polygons(write(tmp_path, GRID_OBJ + "t interpolateboundary 1/0/0 2\n"
                                   "t crease 2/1/0 0 1 -3\n", "c.obj"))
    assert m2.tags.boundary == "edge-only" and m2.tags.crease_sharpness[0] == 0.0
    assert P.read_obj_polygons(write(tmp_path, GRID_OBJ, "d.obj")).tags is None


@pytest.mark.parametrize("tag,match", [
    ("t crease 2/1/0 0 5 1", r":26: tag 'crease': \(0, 5\) is not an edge"),
    ("t crease 2/0/0 0 1", r":26: tag 'crease': needs a sharpness"),
    ("t corner 1/1/0 16 1", r":26: tag 'corner': vertex 16 does not exist \(16 vertices\)"),
    ("t hole 1/0/0 9", r":26: tag 'hole': face 9 does not exist \(9 faces\)"),
    ("t crease 2/1/0 0 1", r":26: tag 'crease': declares 2/1/0 arguments but has 2"),
    ("t crease 2-1-0 0 1 1", r":26: tag 'crease': expected the argument counts"),
    ("t crease 2/1/0 0 x 1", r":26: tag 'crease': an integer or float argument does not parse"),
    ("t crease 4/3/0 0 1 1 2 1 1 1", None),             # 3 floats, pair 1 reads float 2: fine
    ("t crease 6/2/0 0 1 1 2 2 3 1 1", r"3 sharpness values|2 sharpness values"),
])
def test_obj_t_tag_errors_name_file_and_line(tmp_path, tag, match):
    p = write(tmp_path, GRID_OBJ + tag + "\n")
    if match is None:
        P.read_obj_polygons(p)
        return
    with pytest.raises(MeshError, match=match) as info:
        P.read_obj_polygons(p)
    assert str(p) in str(info.value)


def test_obj_t_tags_opensubdiv_ignores_are_warnings(tmp_path):
    m = P.read_obj_polygons(write(tmp_path, GRID_OBJ + "t interpolateboundary 1/0/0 7\n"
                                  "t facevaryinginterpolateboundary 1/0/0 1\n"
                                  "t creasemethod 0/0/1 sharp\n"))
    assert m.tags.boundary == "edge-only" and m.tags.crease_method == "uniform"
    assert len(m.warnings) == 3 and ":26:" in m.warnings[0] and "not supported" in m.warnings[1]
