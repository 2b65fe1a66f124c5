"""Tests for cgrender.geometry.bezier_surface, the Utah teapot, and the curve / patches
scene keys (loader errors pin key path and line:col, as in test_scene_loader)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cgrender.errors import Location, MeshError, SceneError
from cgrender.geometry import bezier_surface as bs
from cgrender.scene import schema
from cgrender.scene.build import build_arrays
from cgrender.scene.loader import load_scene

REPO = Path(__file__).resolve().parents[1]
TEAPOT = REPO / "assets" / "teapot_newell.txt"


def _brute(grid, u, v):
    """sum_i sum_j B_i^n(u) B_j^m(v) P_ij, term by term."""
    n, m = grid.shape[0] - 1, grid.shape[1] - 1
    out = []
    for a, b in zip(u, v):
        s = np.zeros(3)
        for i in range(n + 1):
            for j in range(m + 1):
                s += (math.comb(n, i) * a ** i * (1 - a) ** (n - i)
                      * math.comb(m, j) * b ** j * (1 - b) ** (m - j)) * grid[i, j]
        out.append(s)
    return np.array(out)


DEGREES = [(1, 1), (2, 3), (3, 3), (4, 2), (5, 1)]


@pytest.mark.parametrize("n,m", DEGREES)
def test_evaluate_equals_double_bernstein_sum(n, m):
    rng = np.random.default_rng(10 * n + m)
    g = rng.normal(size=(n + 1, m + 1, 3))
    u = rng.uniform(0, 1, 25)
    v = rng.uniform(0, 1, 25)
    s = bs.evaluate(g, u, v)
    assert s.shape == (25, 3)
    np.testing.assert_allclose(s, _brute(g, u, v), atol=1e-12)
    # the lattice evaluator agrees with the pointwise one
    us, vs = np.linspace(0, 1, 4), np.linspace(0, 1, 5)
    uu, vv = np.meshgrid(us, vs, indexing="ij")
    np.testing.assert_allclose(bs.evaluate_grid(g, us, vs).reshape(-1, 3),
                               bs.evaluate(g, uu.ravel(), vv.ravel()), atol=1e-12)
    # corners interpolate the corner control points; u runs along the first axis
    np.testing.assert_allclose(bs.evaluate(g, [0, 1, 0, 1], [0, 0, 1, 1]),
                               g[[0, -1, 0, -1], [0, 0, -1, -1]], atol=1e-13)


@pytest.mark.parametrize("n,m", DEGREES)
def test_partials_and_normals_match_finite_differences(n, m):
    rng = np.random.default_rng(n + 7 * m)
    g = rng.normal(size=(n + 1, m + 1, 3))
    u = rng.uniform(0.1, 0.9, 20)
    v = rng.uniform(0.1, 0.9, 20)
    h = 1e-6
    fu = (bs.evaluate(g, u + h, v) - bs.evaluate(g, u - h, v)) / (2 * h)
    fv = (bs.evaluate(g, u, v + h) - bs.evaluate(g, u, v - h)) / (2 * h)
    su, sv = bs.partials(g, u, v)
    np.testing.assert_allclose(su, fu, atol=1e-6)
    np.testing.assert_allclose(sv, fv, atol=1e-6)
    c = np.cross(fu, fv)
    np.testing.assert_allclose(bs.normals(g, u, v), c / np.linalg.norm(c, axis=1, keepdims=True),
                               atol=1e-5)
    # mixed second derivative
    k = 1e-4
    fuv = (bs.evaluate(g, u + k, v + k) - bs.evaluate(g, u + k, v - k)
           - bs.evaluate(g, u - k, v + k) + bs.evaluate(g, u - k, v - k)) / (4 * k * k)
    np.testing.assert_allclose(bs.derivatives(g, u, v, 1, 1), fuv, atol=1e-5)


def test_bilinear_patch_is_analytic():
    # S(u, v) = (u, v, h u v):  S_u = (1, 0, h v),  S_v = (0, 1, h u),  N ~ (-h v, -h u, 1)
    h = 0.7
    g = np.array([[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, h]]], float)
    u = np.array([0.0, 0.3, 1.0, 0.5])
    v = np.array([0.0, 0.8, 1.0, 0.25])
    np.testing.assert_allclose(bs.evaluate(g, u, v), np.stack([u, v, h * u * v], -1), atol=1e-14)
    su, sv = bs.partials(g, u, v)
    np.testing.assert_allclose(su, np.stack([np.ones_like(u), 0 * u, h * v], -1), atol=1e-14)
    np.testing.assert_allclose(sv, np.stack([0 * u, np.ones_like(u), h * u], -1), atol=1e-14)
    n = np.stack([-h * v, -h * u, np.ones_like(u)], -1)
    np.testing.assert_allclose(bs.normals(g, u, v), n / np.linalg.norm(n, axis=1, keepdims=True),
                               atol=1e-14)
    # scalar u and v broadcast to one row
    assert bs.evaluate(g, 0.5, 0.5).shape == (1, 3)


def test_tessellate_layout_and_winding():
    rng = np.random.default_rng(5)
    g = rng.normal(size=(4, 4, 3)) * 0.2 + np.stack(np.meshgrid(np.arange(4), np.arange(4),
                                                                np.zeros(1), indexing="ij"), -1)[:, :, 0]
    v, f, uv = bs.tessellate(g, (3, 5))
    assert v.shape == (4 * 6, 3) and f.shape == (2 * 3 * 5, 3) and uv.shape == (24, 2)
    assert f.dtype == np.int32
    np.testing.assert_allclose(uv[6 * 2 + 3], [2 / 3, 3 / 5])
    np.testing.assert_allclose(v[6 * 2 + 3], bs.evaluate(g, 2 / 3, 3 / 5)[0], atol=1e-12)
    c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    centroid_uv = uv[f].mean(axis=1)
    n = bs.normals(g, centroid_uv[:, 0], centroid_uv[:, 1])
    assert (np.einsum("ij,ij->i", c, n) > 0).all()      # CCW about S_u x S_v
    with pytest.raises(ValueError):
        bs.tessellate(g, 0)
    with pytest.raises(ValueError):
        bs.evaluate(np.zeros((1, 3, 3)), 0.5, 0.5)


def _cone(apex_row: int = 0):
    """A bicubic patch whose row ``apex_row`` collapses to the apex of a cone (0, 0, 1)."""
    ang = np.linspace(0.0, np.pi / 2, 4)
    ring = np.stack([np.cos(ang), np.sin(ang), np.zeros(4)], -1)
    apex = np.array([0.0, 0.0, 1.0])
    rows = [apex + (ring - apex) * s for s in (0.0, 1 / 3, 2 / 3, 1.0)]
    g = np.stack(rows)
    return g[::-1] if apex_row else g


@pytest.mark.parametrize("apex_row", [0, 1])
def test_degenerate_edge_has_the_limit_normal(apex_row):
    g = _cone(apex_row)
    edge_u = 0.0 if apex_row == 0 else 1.0
    v = np.linspace(0, 1, 9)
    n = bs.normals(g, np.full(9, edge_u), v)
    assert np.isfinite(n).all()
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    inner = bs.normals(g, np.full(9, abs(edge_u - 1e-5)), v)       # approach from inside
    np.testing.assert_allclose(n, inner, atol=1e-4)
    # the surface is the cone over the base curve C(v) (the last row): along each ruling
    # d = C(v) - apex the normal is constant, parallel to d x C'(v) (sign from u's direction)
    from cgrender.geometry import bezier
    base = g[-1] if apex_row == 0 else g[0]
    d = bezier.evaluate(base, v) - [0.0, 0.0, 1.0]
    expect = np.cross(d, bezier.derivative(base, v)) * (1.0 if apex_row == 0 else -1.0)
    np.testing.assert_allclose(n, expect / np.linalg.norm(expect, axis=1, keepdims=True), atol=1e-9)


def test_fully_degenerate_patch_falls_back_without_nan():
    g = np.zeros((4, 4, 3))
    g[..., 0] = np.linspace(0, 1, 4)[:, None]          # every point on the x axis: no surface
    n = bs.normals(g, np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    np.testing.assert_array_equal(n, np.tile([0.0, 0.0, 1.0], (5, 1)))


# ---------------------------------------------------------------- multi-patch / teapot

def _edges(f):
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def test_teapot_file_is_the_public_domain_copy():
    patches = bs.read_patches(TEAPOT)
    assert len(patches) == 32 and all(p.shape == (4, 4, 3) for p in patches)
    pts = np.concatenate([p.reshape(-1, 3) for p in patches])
    np.testing.assert_allclose(pts.min(axis=0), [-3.0, -2.0, 0.0])
    np.testing.assert_allclose(pts.max(axis=0), [3.525, 2.0, 3.15])   # control points; the surface reaches x = 3.434
    import hashlib  # the byte copy recorded in assets/LICENSES.md
    assert hashlib.sha256(TEAPOT.read_bytes()).hexdigest() == (
        "82fbc9d7fe0f83e3c915584fa6baaf183e4fdfed1d1c3eda27004f46b9875f01")


@pytest.mark.parametrize("r", [2, 5, 12])
def test_teapot_tessellation_is_clean(r):
    patches = bs.read_patches(TEAPOT)
    v, f, n, uv, pf = bs.tessellate_patches(patches, r)
    assert np.isfinite(v).all() and np.isfinite(n).all()
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    assert np.unique(pf).size == 32
    _, counts = _edges(f)
    # manifold: no edge with more than two faces; consistent winding: no directed edge twice
    assert counts.max() == 2
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    assert np.unique(directed, axis=0).shape[0] == directed.shape[0]
    # This copy has a bottom (patches 28-31), so the pot is closed except for 16 open
    # patch edges: the body's top rim (under the lid), the lid's outer rim, both ends of
    # the handle and both ends of the spout (the handle and spout pierce the body
    # without sharing its vertices).  Each open patch edge has r boundary edges.
    assert (counts == 1).sum() == 16 * r
    # no zero-area triangles
    c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert np.linalg.norm(c, axis=1).min() > 0


def test_teapot_euler_characteristic_is_independent_of_resolution():
    chis = []
    for r in (2, 4, 7):
        v, f, *_ = bs.tessellate_patches(bs.read_patches(TEAPOT), r)
        uniq, _ = _edges(f)
        chis.append(v.shape[0] - uniq.shape[0] + f.shape[0])
    assert len(set(chis)) == 1, chis


def test_teapot_faces_outwards_and_poles_are_vertical():
    patches = bs.read_patches(TEAPOT)
    v, f, n, uv, pf = bs.tessellate_patches(patches, 8)
    c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    # faces and vertex normals agree everywhere
    assert (np.einsum("ij,ij->i", c, n[f].sum(axis=1)) > 0).all()
    # body patches (4-11) face away from the z axis
    body = (pf >= 4) & (pf <= 11)
    centre = v[f[body]].mean(axis=1)
    radial = centre * [1, 1, 0]
    assert (np.einsum("ij,ij->i", c[body], radial) > 0).all()
    # lid knob top (patch 20's collapsed row) and the bottom centre (patch 28's)
    top = np.flatnonzero(np.all(np.abs(v - [0, 0, 3.15]) < 1e-9, axis=1))
    bottom = np.flatnonzero(np.all(np.abs(v - [0, 0, 0]) < 1e-9, axis=1))
    assert top.size == 1 and bottom.size == 1
    np.testing.assert_allclose(n[top[0]], [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(n[bottom[0]], [0, 0, -1], atol=1e-9)
    # the file's own winding faces inwards
    _, f_raw, n_raw, _, _ = bs.tessellate_patches(patches, 8, orient=False)
    c_raw = np.cross(v[f_raw[:, 1]] - v[f_raw[:, 0]], v[f_raw[:, 2]] - v[f_raw[:, 0]])
    assert (np.einsum("ij,ij->i", c_raw[body], radial) < 0).all()


def test_smooth_across_seams():
    """At every seam vertex the welded normal agrees with each patch's analytic normal.

    The teapot's patches meet tangent-continuously at the samples, except where the
    handle's ends touch the body: there the two surfaces keep separate vertices.
    """
    patches = bs.read_patches(TEAPOT)
    r = 6
    v, f, n, uv, pf = bs.tessellate_patches(patches, r)
    for k in range(32):
        faces = f[pf == k]
        ids = np.unique(faces)
        # recover (u, v) of each vertex of this patch by nearest lattice sample
        lat, _, lat_uv = bs.tessellate(patches[k], r)
        d = np.linalg.norm(v[ids][:, None] - lat[None], axis=2)
        j = d.argmin(axis=1)
        assert d.min(axis=1).max() < 1e-9
        analytic = -bs.normals(patches[k], lat_uv[j, 0], lat_uv[j, 1])    # flipped outwards
        dots = np.einsum("ij,ij->i", analytic, n[ids])
        assert dots.min() > math.cos(math.radians(0.5)), (k, dots.min())


def test_orientation_repair_and_mixed_degrees():
    patches = bs.read_patches(TEAPOT)
    ref_v, ref_f, ref_n, _, _ = bs.tessellate_patches(patches, 4)
    swapped = [p.transpose(1, 0, 2) if k in (3, 9, 17, 22) else p for k, p in enumerate(patches)]
    v, f, n, _, _ = bs.tessellate_patches(swapped, 4)
    # same triangles with the same orientation, patch by patch: matching face centroids
    # (sorted) and the same face normal at each (a reversed face would negate it)
    _, ref_pf = bs.tessellate_patches(patches, 4)[1], bs.tessellate_patches(patches, 4)[4]
    _, pf = f, bs.tessellate_patches(swapped, 4)[4]

    def faces_of(v, f, sel):
        tri = v[f[sel]]
        cen = tri.mean(axis=1)
        nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        order = np.lexsort(np.round(cen, 6).T[::-1])
        return cen[order], nrm[order]

    for k in range(32):
        ca, na = faces_of(ref_v, ref_f, ref_pf == k)
        cb, nb = faces_of(v, f, pf == k)
        np.testing.assert_allclose(ca, cb, atol=1e-9)
        np.testing.assert_allclose(na, nb, atol=1e-9)
    # the same normal at each vertex position
    ia = np.lexsort(np.round(ref_v, 6).T[::-1])
    ib = np.lexsort(np.round(v, 6).T[::-1])
    np.testing.assert_allclose(ref_v[ia], v[ib], atol=1e-9)
    np.testing.assert_allclose(ref_n[ia], n[ib], atol=1e-9)
    # degree elevation of a patch changes nothing geometrically
    g = patches[5]
    n_ = 3
    up = np.empty((5, 4, 3))           # elevate in u: Q_i = i/(n+1) P_{i-1} + (1 - i/(n+1)) P_i
    for i in range(5):
        a = i / (n_ + 1)
        up[i] = (a * g[i - 1] if i > 0 else 0) + ((1 - a) * g[i] if i < 4 else 0)
    u = np.linspace(0, 1, 7)
    np.testing.assert_allclose(bs.evaluate(up, u, u[::-1]), bs.evaluate(g, u, u[::-1]), atol=1e-12)
    mixed = list(patches)
    mixed[5] = up
    v2, f2, n2, _, _ = bs.tessellate_patches(mixed, 3)
    _, counts = _edges(f2)
    assert counts.max() == 2 and (counts == 1).sum() == 16 * 3


# ---------------------------------------------------------------- patch files

def _write(tmp_path, text, name="p.txt"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_bpt_format_round_trip(tmp_path):
    patches = bs.read_patches(TEAPOT)[:3] + [np.arange(2 * 3 * 3, dtype=float).reshape(2, 3, 3)]
    lines = [str(len(patches))]
    for g in patches:
        lines.append(f"{g.shape[0] - 1} {g.shape[1] - 1}")
        lines += [" ".join(repr(float(c)) for c in p) for p in g.reshape(-1, 3)]
    back = bs.read_patches(_write(tmp_path, "\n".join(lines) + "\n", "t.bpt"))
    assert len(back) == 4
    for a, b in zip(patches, back):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("text,where,fragment", [
    ("", (1, 1), "the patch file is empty"),
    ("2\n1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16\n", (3, 1), "unexpected end of file"),
    ("1\n1,2,3\n3\n0,0,0\n1,0,0\n0,1,0\n", (2, 1), "a patch needs 16 control-point indices, got 3"),
    ("1\n1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,x\n1\n0,0,0\n", (2, 37), "expected an integer, got 'x'"),
    ("1\n1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,2\n1\n0,0,0\n", (2, 31), "control-point index 2 out of range 1..1"),
    ("1\n1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1\n1\n0,nan,0\n", (4, 3), "expected a finite number"),
    ("1\n1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1\n2\n0,0,0\n", (5, 1), "expected 2 vertex lines, got 1"),
    ("1\n1 1\n0 0 0\n1 0 0\n0 1 0\n", (6, 1), "needs 4 control points"),
    ("1\n1 1\n0 0 0\n1 0 0\n0 1 0\n1 1 1\n5 5 5\n", (7, 1), "unexpected data after 1 patches"),
    ("1\n0 3\n", (2, 1), "patch degrees must be in 1..64"),
])
def test_patch_file_errors(tmp_path, text, where, fragment):
    path = _write(tmp_path, text)
    with pytest.raises(MeshError) as info:
        bs.read_patches(path)
    assert info.value.location == Location(str(path), *where), str(info.value)
    assert fragment in info.value.message


# ---------------------------------------------------------------- scene keys

HEAD = "lights: [{type: ambient}]\n"


def _scene(tmp_path, text):
    p = tmp_path / "scene.yaml"
    p.write_text(HEAD + text, encoding="utf-8")
    return p


def test_patches_object_from_file_and_inline(tmp_path):
    (tmp_path / "pot.txt").write_text(TEAPOT.read_text())
    path = _scene(tmp_path, "objects:\n"
                  "  - {patches: pot.txt, resolution: 4, transform: {rotate: {axis: [1, 0, 0], degrees: -90}}}\n"
                  "  - patches:\n"
                  "      - [[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 1]]]\n"
                  "    resolution: 3\n")
    scene = load_scene(path)
    pot, flat = scene.objects
    assert isinstance(pot, schema.PatchObject) and pot.path == tmp_path / "pot.txt"
    assert pot.resolution == 4 and flat.path is None and flat.grids[0].shape == (2, 2, 3)
    arrays = build_arrays(scene)
    mesh = arrays.mesh
    pot_faces = mesh.object_id == 0
    assert pot_faces.sum() == bs.tessellate_patches(bs.read_patches(TEAPOT), 4)[1].shape[0]
    # the teapot is y-up after the transform: height 3.15 along +y
    used = np.unique(mesh.indices[pot_faces])
    assert mesh.positions[used, 1].max() == pytest.approx(3.15, abs=1e-5)
    assert mesh.positions[used, 1].min() == pytest.approx(0.0, abs=1e-5)
    assert np.isfinite(mesh.normals).all()
    assert (mesh.object_id == 1).sum() == 2 * 3 * 3


def test_curve_object_ir_and_joint_materials(tmp_path):
    path = _scene(tmp_path, "objects:\n"
                  "  - curve:\n"
                  "      - [[0, 0], [1, 1], [2, 1], [3, 0]]\n"
                  "      - [[3, 0], [4.5, -1.5], [5, 0]]\n"
                  "      - [[5, 0], [5, 1]]\n"
                  "    radius: 0.1\n"
                  "    segments: 6\n"
                  "    samples: 4\n"
                  "    show_joints: true\n"
                  "  - {curve: [[0, 0, 0], [0, 1, 0], [1, 1, 1]], show_control_polygon: true,\n"
                  "     control_color: [1, 0, 0]}\n")
    scene = load_scene(path)
    chain, single = scene.objects
    assert isinstance(chain, schema.CurveObject)
    assert len(chain.segments) == 3 and chain.segments[0].shape == (4, 3)
    assert chain.segments[0][:, 2].tolist() == [0, 0, 0, 0]      # 2D -> z = 0
    assert chain.radius == 0.1 and chain.sides == 6 and chain.samples == 4
    assert chain.control_radius is None and chain.joint_radius == pytest.approx(0.25)
    assert single.control_radius == pytest.approx(0.05 / 3) and single.joint_radius is None
    assert single.part_materials[0].kd == (1.0, 0.0, 0.0)
    arrays = build_arrays(scene)
    kd = arrays.materials.kd[arrays.mesh.material_id[arrays.mesh.object_id == 0]]
    colours = {tuple(np.round(c, 3)) for c in kd}
    # tube, a C1 marker (quadratic after cubic: 3 (a3 - a2) = (3, -3) = 2 (b1 - b0)) and a
    # C0 one (the line turns off the quadratic's end tangent)
    expect = {tuple(np.round(np.float32(schema.CURVE_JOINT_COLORS[c]), 3)) for c in ("C1", "C0")}
    assert expect <= colours and len(colours) == 3


def test_scene_info_reports_joint_continuity():
    import cgrender

    scene = cgrender.load_scene(REPO / "scenes" / "bezier_curves.yaml")
    info = cgrender.scene_info(scene) if hasattr(cgrender, "scene_info") else None
    if info is None:
        from cgrender.api import scene_info
        info = scene_info(scene)
    joints = {o["name"]: [j["continuity"] for j in o["joints"]] for o in info["objects"]}
    assert joints == {"C1 chain": ["C1", "C1"], "G1 chain": ["G1", "G1"],
                      "C0 chain": ["C0", "C0"], "mixed degrees": ["C1", "G1", "none"]}


def test_cli_info_prints_joint_labels():
    from click.testing import CliRunner

    from cgrender.cli import main

    res = CliRunner().invoke(main, ["info", str(REPO / "scenes" / "bezier_curves.yaml")])
    assert res.exit_code == 0, res.output
    assert "joint 0 (segments 0-1)  C1" in res.output
    assert "joint 2 (segments 2-3)  none" in res.output and "gap 0.4" in res.output


BROKEN = [
    ("objects: [{curve: [[0, 0], [1, 1]], radus: 1}]\n", "objects[0].radus", (2, 37),
     "unknown key 'radus' for a curve object (did you mean 'radius'?)"),
    ("objects: [{curve: [[0, 0]]}]\n", "objects[0].curve", (2, 19),
     "expected a curve: a list of 2 to 64 control points, got a list of 1 item"),
    ("objects: [{curve: [[0, 0], [1, 1, 1]]}]\n", "objects[0].curve[1]", (2, 28),
     "expected a control point of 2 numbers, got a list of 3 items"),
    ("objects: [{curve: [[[0, 0], [1, 1]], [[1, 1], [2, 2, 0]]]}]\n", "objects[0].curve[1][1]", (2, 47),
     "expected a control point of 2 numbers"),
    ("objects: [{curve: [[0, 0, 0, 0], [1, 1, 1, 1]]}]\n", "objects[0].curve[0]", (2, 20),
     "expected a control point of 2 or 3 numbers, got a list of 4 items"),
    ("objects: [{curve: [[0, a], [1, 1]]}]\n", "objects[0].curve[0][1]", (2, 24),
     "expected a number, got 'a'"),
    ("objects: [{curve: 3}]\n", "objects[0].curve", (2, 19),
     "expected a list of control points or a list of segments, got 3"),
    ("objects: [{curve: [[0, 0], [1, 1]], radius: 0}]\n", "objects[0].radius", (2, 45),
     "expected a number > 0, got 0"),
    ("objects: [{curve: [[0, 0], [1, 1]], segments: 2}]\n", "objects[0].segments", (2, 47),
     "expected an integer in [3, 1024], got 2"),
    ("objects: [{curve: [[0, 0], [1, 1]], show_joints: yes please}]\n", "objects[0].show_joints", (2, 50),
     "expected true or false"),
    ("objects: [{curve: [[0, 0], [1, 1]], continuity_tolerance: 0}]\n",
     "objects[0].continuity_tolerance", (2, 59), "expected a number in (0, 1]"),
    ("objects: [{curve: [[0, 0], [1, 1]], primitive: sphere}]\n", "objects[0]", (2, 11),
     "an object needs exactly one kind key, got several: primitive, curve"),
    ("objects: [{patches: missing.txt}]\n", "objects[0].patches", (2, 21), "patch file not found"),
    ("objects: [{patches: 5}]\n", "objects[0].patches", (2, 21), "expected a path (a non-empty string), got 5"),
    ("objects: [{patches: []}]\n", "objects[0].patches", (2, 21),
     "expected a patch file path or a list of control grids, got a list of 0 items"),
    ("objects: [{patches: [[[[0, 0, 0], [1, 0, 0]], [[0, 1, 0]]]]}]\n", "objects[0].patches[0][1]", (2, 47),
     "expected a row of a control grid: a list of 2 to 64 control points, got a list of 1 item"),
    ("objects: [{patches: [[[[0, 0, 0], [1, 0, 0]], [[0, 1, 0], [1, 1, 0], [2, 1, 0]]]]}]\n",
     "objects[0].patches[0][1]", (2, 47), "every row of a control grid needs the same number of points"),
    ("objects: [{patches: [[[[0, 0], [1, 0]], [[0, 1], [1, 1]]]]}]\n", "objects[0].patches[0][0][0]", (2, 24),
     "expected a control point of 3 numbers, got a list of 2 items"),
    ("objects: [{patches: [[[[0, 0, 0], [1, 0, 0]]]]}]\n", "objects[0].patches[0]", (2, 22),
     "expected a control grid: a list of 2 to 64 rows"),
    ("objects:\n  - patches: [[[[0, 0, 0], [1, 0, 0]], [[0, 1, 0], [1, 1, 0]]]]\n    resolution: 0\n",
     "objects[0].resolution", (4, 17), "expected an integer in [1, 256], got 0"),
    ("objects: [{patches: [[[[0, 0, 0], [1, 0, 0]], [[0, 1, 0], [1, 1, 0]]]], radius: 1}]\n",
     "objects[0].radius", (2, 73), "unknown key 'radius' for a patches object"),
]


@pytest.mark.parametrize("text,key,where,fragment", BROKEN, ids=[b[1] + str(i) for i, b in enumerate(BROKEN)])
def test_broken_curve_and_patch_keys(tmp_path, text, key, where, fragment):
    path = _scene(tmp_path, text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    err = info.value
    assert err.key == key, str(err)
    assert err.location == Location(str(path), *where), str(err)
    assert fragment in err.message, err.message


def test_bad_patch_file_fails_at_build_with_its_location(tmp_path):
    (tmp_path / "bad.txt").write_text("1\n1,2\n1\n0,0,0\n")
    scene = load_scene(_scene(tmp_path, "objects: [{patches: bad.txt}]\n"))
    with pytest.raises(MeshError) as info:
        build_arrays(scene)
    assert info.value.location == Location(str(tmp_path / "bad.txt"), 2, 1)


def test_teapot_raster_and_trace_agree_on_depth_and_normals():
    """Both backends see the same welded teapot: same Z and N where both hit it, no NaN."""
    import cgrender

    scene = load_scene(REPO / "scenes" / "teapot.yaml", width=64, height=48, ssaa=1, spp=1)
    r = cgrender.render(scene, backend="raster", aovs=("depth", "normal"))
    t = cgrender.render(scene, backend="trace", aovs=("depth", "normal"))
    for film in (r, t):
        assert np.isfinite(film.rgb).all()
        assert np.isfinite(film.aovs["N"]).all()
    both = np.isfinite(r.aovs["Z"]) & np.isfinite(t.aovs["Z"])
    # the teapot's pixels: not the floor (normal +y), which would agree trivially
    both &= np.linalg.norm(t.aovs["N"] - [0.0, 1.0, 0.0], axis=-1) > 1e-3
    assert both.mean() > 0.15
    dz = np.abs(r.aovs["Z"][both] - t.aovs["Z"][both]) / t.aovs["Z"][both]
    dn = np.linalg.norm(r.aovs["N"][both] - t.aovs["N"][both], axis=-1)
    # silhouette pixels may see different surfaces; the interior must match
    assert np.mean(dz < 1e-3) > 0.95 and np.mean(dn < 0.02) > 0.95
