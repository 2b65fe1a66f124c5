"""Subdivision in scenes and on the command line: welding, quad recovery, render meshes,
the `subdivide` scene key, the build step and `cgrender subdivide`."""
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cgrender.cli import main
from cgrender.errors import MeshError, SceneError
from cgrender.geometry import catmull_clark as cc
from cgrender.geometry import halfedge as H
from cgrender.geometry import subdivision as S
from cgrender.geometry.mesh_io import load_mesh
from cgrender.geometry.polygon_io import read_obj_polygons
from cgrender.geometry.primitives import box, cylinder, plane, sphere, triangle_mesh_from_params
from cgrender.scene import schema
from cgrender.scene.build import analytic_sphere, object_geometry
from cgrender.scene.loader import load_scene

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT / "assets"


# ------------------------------------------------------------------ control meshes


def test_weld_joins_seam_copies_and_keeps_uvs_face_varying():
    b = box()
    w = S.weld(b.positions, b.faces, b.uvs)
    assert len(w.positions) == 8 and w.uvs.shape == (24, 2)
    top = H.build(w.polygons, 8)
    assert H.is_closed(top) and H.euler_characteristic(top) == 2
    # each corner keeps its own uv: the uv polygons are the primitive's own faces
    np.testing.assert_array_equal(w.uv_polygons.indices, b.faces.ravel())
    np.testing.assert_array_equal(w.positions[w.polygons.indices], b.positions[b.faces.ravel()])
    # an already shared mesh is unchanged (order of first appearance)
    again = S.weld(w.positions, w.polygons)
    np.testing.assert_array_equal(again.positions, w.positions)
    np.testing.assert_array_equal(again.polygons.indices, w.polygons.indices)


def test_weld_of_a_triangle_soup_like_stl(tmp_path):
    m = load_mesh(ASSETS / "cube_triangles.obj")
    soup_v = m.positions[m.faces.ravel()] + 1e-13           # float noise far below the tolerance
    soup_f = np.arange(len(soup_v)).reshape(-1, 3)
    w = S.weld(soup_v, soup_f)
    assert len(w.positions) == 8
    assert H.is_closed(H.build(w.polygons, 8))


@pytest.mark.parametrize("name,mesh,quads,tris", [
    ("box", box(), 6, 0),
    ("plane", plane(segments=3), 9, 0),
    ("sphere", sphere(segments=9), 18, 18),          # odd segment count: poles stay triangles
    ("cylinder", cylinder(segments=7), 7, 14),       # side quads; cap fans stay triangles
    ("cylinder3", cylinder(segments=3), 3, 6),
])
def test_primitive_triangle_pairs_become_quads(name, mesh, quads, tris):
    cm = S.control_mesh_from_triangles(mesh, quads=True)
    sizes = np.bincount(cm.polygons.sizes, minlength=5)
    assert sizes[4] == quads and sizes[3] == tris
    top = H.build(cm.polygons, len(cm.positions))
    H.require_manifold(top)
    assert H.is_closed(top) == (name != "plane")
    if name == "box":
        assert cm.polygons.as_array().tolist()[0] == [0, 1, 2, 3]
    # the merged faces cover the same triangles (same area, same orientation)
    tri = H.triangulate(cm.polygons)
    p = cm.positions
    area = np.linalg.norm(np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]]), axis=1).sum()
    q = mesh.positions
    f = mesh.faces
    ref = np.linalg.norm(np.cross(q[f[:, 1]] - q[f[:, 0]], q[f[:, 2]] - q[f[:, 0]]), axis=1).sum()
    assert area == pytest.approx(ref)


def test_render_mesh_splits_uv_seams_without_shading_seams():
    ctrl = read_obj_polygons(ASSETS / "spot_control_mesh.obj")
    sub = S.subdivide_mesh(ctrl, "catmull-clark", 2)
    r = S.render_mesh(sub)
    assert r.faces.dtype == np.int32 and r.faces.shape == (2 * 2928, 3)
    assert r.positions.shape == r.normals.shape and r.uvs.shape == (len(r.positions), 2)
    np.testing.assert_allclose(np.linalg.norm(r.normals, axis=1), 1.0)
    # 3225 distinct (position, uv) pairs: the count of assets/spot.obj, which is this mesh
    assert len(r.positions) == 3225
    # copies of one position at a seam share one normal
    key = np.round(r.positions, 12)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    for g in np.flatnonzero(np.bincount(inv.ravel()) > 1)[:20]:
        n = r.normals[inv.ravel() == g]
        np.testing.assert_allclose(n, np.broadcast_to(n[0], n.shape))
    # outward normals on a closed surface: the signed volume is positive
    p = r.positions[r.faces]
    assert np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() > 0


def test_loop_on_polygons_triangulates_first_and_levels_limits():
    ctrl = read_obj_polygons(ASSETS / "spot_control_mesh.obj")
    ntri = int((ctrl.polygons.sizes - 2).sum())
    assert S.result_faces(ctrl, "loop", 2) == 16 * ntri
    out = S.subdivide_mesh(ctrl, "loop", 1)
    assert out.polygons.n_faces == 4 * ntri and np.all(out.polygons.sizes == 3)
    assert S.result_faces(ctrl, "catmull-clark", 3) == 16 * int(ctrl.polygons.sizes.sum())
    assert S.subdivide_mesh(ctrl, "catmull-clark", 0) is ctrl
    with pytest.raises(MeshError, match="levels must be an integer in"):
        S.subdivide_mesh(ctrl, "loop", 7)
    with pytest.raises(ValueError):
        S.subdivide_mesh(ctrl, "butterfly", 1)
    big = S.PolygonMesh(ctrl.positions, ctrl.polygons, None, None, [])
    n = S.result_faces(big, "loop", 6)
    assert n > S.MAX_FACES // 100
    old = S.MAX_FACES
    try:
        S.MAX_FACES = 1000
        with pytest.raises(MeshError, match=r"would make 5,952 faces from 180; the limit is 1,000"):
            S.subdivide_mesh(ctrl, "loop", 2)
    finally:
        S.MAX_FACES = old


def test_levels_limit_matches_the_loader():
    assert S.MAX_LEVELS == schema.SUBDIVISION_MAX_LEVELS
    assert S.SCHEMES == schema.SUBDIVISION_SCHEMES


# ------------------------------------------------------------------ scene key


SCENE = """\
render: {{width: 32, height: 24}}
objects:
  - {{mesh: {mesh}, subdivide: {sub}}}
"""


def write_scene(tmp_path, sub, mesh=None):
    p = tmp_path / "s.yaml"
    p.write_text(SCENE.format(mesh=mesh or (ASSETS / "spot_control_mesh.obj"), sub=sub))
    return p


def test_scene_key_parses_into_the_ir(tmp_path):
    sc = load_scene(write_scene(tmp_path, "{scheme: catmull-clark, levels: 2}"))
    sub = sc.objects[0].subdivide
    assert sub.scheme == "catmull-clark" and sub.levels == 2
    # the location of the subdivide mapping: after "  - {mesh: <path>, subdivide: "
    assert (sub.location.line, sub.location.col) == (3, 25 + len(str(ASSETS / "spot_control_mesh.obj")))
    sc = load_scene(write_scene(tmp_path, "{scheme: loop}"))
    assert sc.objects[0].subdivide.levels == 1
    p = tmp_path / "prim.yaml"
    p.write_text("objects:\n  - {primitive: box, subdivide: {scheme: loop, levels: 0}}\n"
                 "  - {primitive: sphere}\n")
    objs = load_scene(p).objects
    assert objs[0].subdivide.levels == 0 and objs[1].subdivide is None


@pytest.mark.parametrize("sub,key,match", [
    ("{scheme: butterfly}", "objects[0].subdivide.scheme",
     "expected one of loop, catmull-clark, got 'butterfly'"),
    ("{scheme: catmul-clark}", "objects[0].subdivide.scheme", "did you mean 'catmull-clark'"),
    ("{scheme: loop, levels: 7}", "objects[0].subdivide.levels", r"expected an integer in \[0, 6\], got 7"),
    ("{scheme: loop, levels: -1}", "objects[0].subdivide.levels", r"in \[0, 6\]"),
    ("{scheme: loop, levels: 1.5}", "objects[0].subdivide.levels", "integer"),
    ("{levels: 2}", "objects[0].subdivide.scheme", "missing required key 'scheme'"),
    ("{scheme: loop, level: 2}", "objects[0].subdivide.level", "did you mean 'levels'"),
    ("loop", "objects[0].subdivide", "expected a mapping"),
])
def test_scene_key_errors_have_key_path_and_location(tmp_path, sub, key, match):
    with pytest.raises(SceneError, match=match) as info:
        load_scene(write_scene(tmp_path, sub))
    err = info.value
    assert err.key == key
    assert err.location is not None and err.location.line == 3


# ------------------------------------------------------------------ build


def test_build_subdivides_in_object_space_with_fresh_normals(tmp_path):
    sc = load_scene(write_scene(tmp_path, "{scheme: catmull-clark, levels: 2}"))
    p, f, n, uv = object_geometry(sc.objects[0])
    assert f.shape == (2 * 2928, 3) and uv.shape == (len(p), 2)
    ref = read_obj_polygons(ASSETS / "spot.obj").positions       # the author's CC level 2
    d = ((np.unique(np.round(p, 9), axis=0)[:, None] - ref[None]) ** 2).sum(-1)
    assert np.sqrt(d.min(1)).max() < 1e-5
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)


def test_subdivided_sphere_is_not_traced_as_an_analytic_sphere(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("objects:\n  - {primitive: sphere, segments: 12, subdivide: {scheme: catmull-clark}}\n"
                 "  - {primitive: sphere, segments: 12}\n")
    a, b = load_scene(p).objects
    assert analytic_sphere(a) is None and analytic_sphere(b) is not None
    pos, faces, _, _ = object_geometry(a)
    r = np.linalg.norm(pos, axis=1)
    assert 0.9 < r.min() and r.max() <= 1.0 + 1e-12                 # smoothed inwards a little
    m = triangle_mesh_from_params("sphere", a.params)
    assert len(faces) > 2 * len(m.faces)


def test_build_errors_carry_the_subdivide_location(tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1 1 1\n"
                   "f 1 2 3\nf 2 1 4\nf 1 2 5\n")
    sc = load_scene(write_scene(tmp_path, "{scheme: loop, levels: 1, creases: [[2, 3, 1]]}",
                                mesh=bad))
    with pytest.raises(MeshError, match=r"crease \(2, 3\) is not an edge") as info:
        object_geometry(sc.objects[0])
    assert info.value.location.line == 3
    assert str(info.value).startswith(f"{tmp_path / 's.yaml'}:3:")


# ------------------------------------------------------------------ command line


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_cli_round_trip_obj_and_ply(tmp_path):
    out = tmp_path / "deep" / "spot_cc.obj"
    r = run("subdivide", ASSETS / "spot_control_mesh.obj", out, "--scheme", "catmull-clark",
            "--levels", 2)
    assert r.exit_code == 0, r.output
    assert "2930 vertices, 2928 faces (2928 quads) from 188 vertices, 180 faces" in r.output
    m = read_obj_polygons(out)
    ctrl = read_obj_polygons(ASSETS / "spot_control_mesh.obj")
    v, q = cc.subdivide(ctrl.positions, ctrl.polygons, 2)
    np.testing.assert_array_equal(m.positions, v)
    np.testing.assert_array_equal(m.polygons.as_array(), q)
    assert m.uvs is not None and m.uv_polygons.n_faces == 2928
    # subdividing the written file once more equals three levels at once
    out3 = tmp_path / "spot_cc3.obj"
    assert run("subdivide", out, out3, "--scheme", "catmull-clark", "-q").exit_code == 0
    v3, _ = cc.subdivide(ctrl.positions, ctrl.polygons, 3)
    np.testing.assert_allclose(read_obj_polygons(out3).positions, v3, atol=1e-13)
    # Loop to PLY, read back through trimesh
    ply = tmp_path / "spot_loop.ply"
    r = run("subdivide", ASSETS / "spot_control_mesh.obj", ply, "--levels", 1, "-q")
    assert r.exit_code == 0 and r.output == ""
    back = load_mesh(ply)
    assert back.faces.shape == (4 * 372, 3) and back.uvs is not None


@pytest.mark.parametrize("args,match", [
    (["--levels", 9], r"--levels: expected an integer in \[0, 6\], got 9"),
    (["--levels", -1], r"--levels: expected an integer in \[0, 6\]"),
    (["--scheme", "butterfly"], "Invalid value for '--scheme'"),
])
def test_cli_bad_options_exit_2_and_write_nothing(tmp_path, args, match):
    out = tmp_path / "o.obj"
    r = run("subdivide", ASSETS / "cube_triangles.obj", out, *args)
    assert r.exit_code == 2 and out.exists() is False
    assert __import__("re").search(match, r.output)


def test_cli_bad_inputs_exit_2_and_leave_old_output(tmp_path):
    out = tmp_path / "o.obj"
    out.write_text("previous")
    bad = tmp_path / "nm.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1 1 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n"
                   "t crease 2/1/0 2 3 1.0\n")
    for src, match in ((tmp_path / "missing.obj", "file not found"),
                       (bad, f"mesh file {bad}:9: tag 'crease': (2, 3) is not an edge")):
        r = run("subdivide", src, out)
        assert r.exit_code == 2 and match in r.output, r.output
    r = run("subdivide", ASSETS / "cube_triangles.obj", tmp_path / "o.stl")
    assert r.exit_code == 2 and "must be .obj or .ply" in r.output
    assert out.read_text() == "previous"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["nm.obj", "o.obj"]


# ------------------------------------------------------------------ crease / corner / hole tags

GRID_OBJ = "".join(f"v {i} {j} 0\n" for j in range(4) for i in range(4)) + "".join(
    f"f {i + 4 * j + 1} {i + 4 * j + 2} {i + 4 * j + 6} {i + 4 * j + 5}\n"
    for j in range(3) for i in range(3))


def test_obj_tags_are_honoured_by_subdivide_mesh(tmp_path):
    p = tmp_path / "g.obj"
    p.write_text(GRID_OBJ + "t interpolateboundary 1/0/0 1\nt hole 1/0/0 4\n")
    m = S.read_control_mesh(p)
    out = S.subdivide_mesh(m, "catmull-clark", 2)
    # edge-and-corner: the four grid corners stay; the hole's 16 quads are gone
    for c in ([0, 0, 0], [3, 0, 0], [0, 3, 0], [3, 3, 0]):
        assert np.min(np.linalg.norm(out.positions - c, axis=1)) == 0.0
    assert out.polygons.n_faces == 16 * 8
    plain = S.subdivide_mesh(m._replace(tags=None), "catmull-clark", 2)
    assert plain.polygons.n_faces == 16 * 9
    assert np.min(np.linalg.norm(plain.positions, axis=1)) > 0.05
    # Loop: a hole face's two fan triangles are holes
    lo = S.subdivide_mesh(m, "loop", 1)
    assert lo.polygons.n_faces == 4 * 2 * 8
    # explicit tags replace the file's
    out2 = S.subdivide_mesh(m, "catmull-clark", 1, S.combine_tags(None, {"boundary": "none"}))
    assert out2.polygons.n_faces == 4          # only the centre face has no boundary vertex


def test_scene_tag_keys_parse_and_combine_with_the_file(tmp_path):
    sc = load_scene(write_scene(tmp_path, "{scheme: catmull-clark, levels: 2, creases: [[0, 1, 2.5], "
                                "[1, 2, .inf]], corners: [[3, 0.5]], holes: [2], boundary: "
                                "edge-and-corner, crease_method: chaikin, smooth_triangles: true}"))
    sub = sc.objects[0].subdivide
    assert sub.creases == ((0, 1, 2.5), (1, 2, 10.0)) and sub.corners == ((3, 0.5),)
    assert sub.holes == (2,) and sub.boundary == "edge-and-corner"
    assert sub.crease_method == "chaikin" and sub.smooth_triangles is True
    base = S.creases.make_tags(creases=[(0, 1, 1.0), (4, 5, 3.0)], boundary="none")
    t = S.combine_tags(base, sub.tag_keys())
    np.testing.assert_array_equal(t.creases, [[0, 1], [4, 5], [0, 1], [1, 2]])
    assert t.boundary == "edge-and-corner" and t.crease_method == "chaikin"
    keep = S.combine_tags(base, schema.Subdivision("loop").tag_keys())
    assert keep.boundary == "none" and len(keep.creases) == 2
    assert tuple(schema.SUBDIVISION_BOUNDARIES) == S.creases.BOUNDARY_MODES
    assert tuple(schema.SUBDIVISION_CREASE_METHODS) == S.creases.CREASE_METHODS


@pytest.mark.parametrize("sub,key,match", [
    ("{scheme: loop, creases: [[0, 1]]}", "objects[0].subdivide.creases[0]", "3 numbers"),
    ("{scheme: loop, creases: [[0, 0, 1]]}", "objects[0].subdivide.creases[0]", "two different"),
    ("{scheme: loop, creases: [[0, 1, -1]]}", "objects[0].subdivide.creases[0][2]", "number >= 0"),
    ("{scheme: loop, creases: [[0, 1.5, 1]]}", "objects[0].subdivide.creases[0][1]", "index"),
    ("{scheme: loop, corners: [3]}", "objects[0].subdivide.corners[0]", "2 numbers"),
    ("{scheme: loop, holes: 3}", "objects[0].subdivide.holes", "list of face indices"),
    ("{scheme: loop, boundary: edge}", "objects[0].subdivide.boundary", "edge-only"),
    ("{scheme: loop, crease_method: normal}", "objects[0].subdivide.crease_method", "uniform"),
    ("{scheme: loop, smooth_triangles: true}", "objects[0].subdivide.smooth_triangles",
     "catmull-clark subdivision only"),
    ("{scheme: loop, crease: []}", "objects[0].subdivide.crease", "did you mean 'creases'"),
])
def test_scene_tag_key_errors(tmp_path, sub, key, match):
    with pytest.raises(SceneError, match=match) as info:
        load_scene(write_scene(tmp_path, sub))
    assert info.value.key == key and info.value.location.line == 3


def test_build_applies_scene_creases_to_a_primitive(tmp_path):
    p = tmp_path / "b.yaml"
    # the welded box has 8 corners; corners tagged infinitely sharp stay put
    p.write_text("objects:\n  - {primitive: box, subdivide: {scheme: catmull-clark, levels: 2, "
                 "corners: [[0, 10], [1, 10], [2, 10], [3, 10], [4, 10], [5, 10], [6, 10], [7, 10]]}}\n"
                 "  - {primitive: box, subdivide: {scheme: catmull-clark, levels: 2}}\n")
    objs = load_scene(p).objects
    sharp = object_geometry(objs[0])[0]
    smooth = object_geometry(objs[1])[0]
    assert np.isclose(np.abs(sharp).max(), 0.5) and np.abs(smooth).max() < 0.45


def test_cli_honours_the_tags_of_its_input(tmp_path):
    src = tmp_path / "g.obj"
    src.write_text(GRID_OBJ + "t interpolateboundary 1/0/0 1\nt hole 1/0/0 4\n")
    out = tmp_path / "o.obj"
    r = run("subdivide", src, out, "--scheme", "catmull-clark", "--levels", 1, "-q")
    assert r.exit_code == 0, r.output
    m = read_obj_polygons(out)
    assert m.polygons.n_faces == 4 * 8
    used = np.unique(m.polygons.indices)
    assert any(np.array_equal(m.positions[i], [0, 0, 0]) for i in used)


@pytest.mark.parametrize("scheme", ["catmull-clark", "loop"])
def test_written_leftover_tags_continue_the_surface(tmp_path, scheme):
    src = tmp_path / "g.obj"
    z = "".join(f"v {i} {j} {(i * j) % 3 * 0.3}\n" for j in range(4) for i in range(4))
    faces = "".join(line + "\n" for line in GRID_OBJ.splitlines() if line.startswith("f"))
    src.write_text(z + faces
                   + "t crease 4/1/0 5 6 6 10 2.5\nt crease 2/1/0 9 10 1.5\nt corner 1/1/0 5 1.5\n"
                   "t interpolateboundary 1/0/0 1\nt creasemethod 0/0/1 chaikin\n")
    one, two = tmp_path / "one.obj", tmp_path / "two.obj"
    assert run("subdivide", src, one, "--scheme", scheme, "-q").exit_code == 0
    assert "t crease" in one.read_text() and "t creasemethod 0/0/1 chaikin" in one.read_text()
    assert run("subdivide", one, two, "--scheme", scheme, "-q").exit_code == 0
    direct = S.subdivide_mesh(S.read_control_mesh(src), scheme, 2)
    again = read_obj_polygons(two)
    np.testing.assert_array_equal(again.polygons.indices, direct.polygons.indices)
    np.testing.assert_allclose(again.positions, direct.positions, atol=1e-13)
    # the leftover sharpness: corners decay by 1; the quad grid's corner has one face and
    # stays pinned (infinite), while Loop's fan triangulation gives it two: not a corner
    left = read_obj_polygons(one).tags
    assert left.boundary == "edge-and-corner" and left.crease_method == "chaikin"
    assert left.corner_sharpness[left.corners == 5] == pytest.approx(0.5)
    assert (0 in left.corners.tolist()) == (scheme == "catmull-clark")
