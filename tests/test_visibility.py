"""Tests for cgrender.backends.raster.visibility: the Z-buffer against brute-force ray
casting on three cyclically overlapping triangles (assets/cyclic_*.obj), the painter's
algorithm failing there exactly as its draw order predicts, and processing_order."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
import raster_helpers as H

from cgrender.backends.raster.pipeline import render_raster
from cgrender.backends.raster.visibility import processing_order

W = HGT = 64
KD = np.array([[0.9, 0.1, 0.1], [0.1, 0.9, 0.1], [0.1, 0.1, 0.9]], np.float32)
EDGE_EPS = 5e-3       # barycentric margin: pixels this close to an edge are not judged


@pytest.fixture(scope="module")
def cyclic():
    parts = [H.read_obj(H.ASSETS / f"cyclic_{c}.obj") for c in "abc"]
    pos = np.concatenate([p for p, _ in parts])
    idx = np.concatenate([f + 3 * k for k, (_, f) in enumerate(parts)])
    cam = H.camera(W, HGT, position=(0, 0, 5), look_at=(0, 0, 0), fov=30.0, near=0.1,
                   far=100.0)
    mats = H.materials(*({"kd": tuple(map(float, c))} for c in KD))
    arrays = H.scene(H.mesh(pos, idx, material_id=[0, 1, 2]), cam, mats)
    # brute force: depth of every triangle along every pixel-centre ray
    o, d = H.pixel_rays(cam)
    t, bary = H.ray_triangles(o, d, pos, idx)
    robust = np.all(np.abs(bary) > EDGE_EPS, axis=-1)     # (H, W, 3): clear of every edge
    robust = np.all(robust | np.isinf(t) & (bary.min(axis=-1) < -EDGE_EPS), axis=-1)
    return arrays, t, robust


def renders(arrays):
    z = render_raster(arrays, visibility="zbuffer", aovs=("depth", "albedo"))
    p = render_raster(arrays, visibility="painter", aovs=("depth", "albedo"))
    return z, p


def which(albedo):
    """Triangle index shown at each pixel from the albedo AOV (-1 = background)."""
    out = np.full(albedo.shape[:2], -1)
    for k, c in enumerate(KD):
        out[np.all(np.abs(albedo - c) < 1e-6, axis=-1)] = k
    assert np.all((out >= 0) | np.all(albedo == 0, axis=-1))
    return out


def test_the_three_triangles_overlap_cyclically(cyclic):
    arrays, t, robust = cyclic
    hit = np.isfinite(t) & robust[..., None]
    in_front = {}
    for i, j in itertools.combinations(range(3), 2):
        both = hit[..., i] & hit[..., j]
        assert both.sum() >= 10, (i, j)                  # a real overlap region
        nearer = np.where(t[..., i][both] < t[..., j][both], i, j)
        assert np.all(nearer == nearer[0])               # one triangle in front throughout
        in_front[(i, j)] = nearer[0]
    # a over b over c over a: no depth order of whole triangles exists
    wins = [in_front[(0, 1)], in_front[(1, 2)], in_front[(0, 2)]]
    assert sorted(np.bincount(wins, minlength=3)) == [1, 1, 1]


def test_zbuffer_matches_brute_force_ray_casting(cyclic):
    arrays, t, robust = cyclic
    zb, _ = renders(arrays)
    shown = which(zb.aovs["albedo"])
    nearest = np.where(np.isfinite(t.min(axis=-1)), np.argmin(t, axis=-1), -1)
    assert robust.mean() > 0.9
    np.testing.assert_array_equal(shown[robust], nearest[robust])
    covered = robust & (nearest >= 0)
    assert covered.sum() > 200
    np.testing.assert_allclose(zb.aovs["Z"][covered], t.min(axis=-1)[covered], rtol=1e-4)
    assert np.all(np.isinf(zb.aovs["Z"][robust & (nearest < 0)]))


def test_painter_paints_the_last_drawn_triangle_and_gets_an_overlap_wrong(cyclic):
    arrays, t, robust = cyclic
    zb, pa = renders(arrays)
    st = H.screen_triangles(arrays)
    order = processing_order(st[3], "painter")
    rank = np.empty(3, int)
    rank[st[6][order]] = np.arange(3)                   # draw position of each triangle
    shown_p = which(pa.aovs["albedo"])
    shown_z = which(zb.aovs["albedo"])
    hits = np.isfinite(t) & robust[..., None]
    n_hits = hits.sum(axis=-1)
    # where the triangles do not overlap, both algorithms agree (and background too)
    single = robust & (n_hits <= 1)
    np.testing.assert_array_equal(shown_p[single], shown_z[single])
    np.testing.assert_array_equal(pa.rgb[single], zb.rgb[single])
    # where they overlap the painter shows the last drawn of the triangles hit
    wrong_regions = 0
    for i, j in itertools.combinations(range(3), 2):
        region = robust & hits[..., i] & hits[..., j] & (n_hits == 2)
        last = i if rank[i] > rank[j] else j
        np.testing.assert_array_equal(shown_p[region], last)
        nearer = np.where(t[..., i] < t[..., j], i, j)[region]
        if np.all(nearer != last):
            wrong_regions += 1
            assert np.any(shown_z[region] != shown_p[region])
    assert wrong_regions >= 1


def test_coincident_triangles_tie_rules():
    # two identical triangles, materials 0 then 1: equal depth everywhere
    p = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]] * 2, float)
    idx = np.array([[0, 1, 2], [3, 4, 5]])
    cam = H.camera(16, 16, position=(0, 0, 3), fov=60.0)
    mats = H.materials({"kd": (1.0, 0.0, 0.0)}, {"kd": (0.0, 1.0, 0.0)})
    arrays = H.scene(H.mesh(p, idx, material_id=[0, 1]), cam, mats)
    zb = render_raster(arrays, visibility="zbuffer", aovs=("albedo",))
    pa = render_raster(arrays, visibility="painter", aovs=("albedo",))
    cov = zb.aovs["albedo"].sum(axis=-1) > 0
    assert cov.sum() > 30
    # Z-buffer: strictly-less test, so the first triangle in mesh order stays
    np.testing.assert_array_equal(zb.aovs["albedo"][cov], np.tile([1.0, 0.0, 0.0], (cov.sum(), 1)))
    # painter: stable sort keeps mesh order, the later triangle overwrites
    np.testing.assert_array_equal(pa.aovs["albedo"][cov], np.tile([0.0, 1.0, 0.0], (cov.sum(), 1)))


def test_processing_order_far_to_near_and_stable():
    depth = np.array([[1, 1, 1], [5, 5, 5], [3, 3, 3], [5, 5, 5], [2, 4, 6], [9, 0, 0]],
                     np.float32)
    # mean depths 1, 5, 3, 5, 4, 3 -> descending, ties in mesh order
    np.testing.assert_array_equal(processing_order(depth, "painter"), [1, 3, 4, 2, 5, 0])
    np.testing.assert_array_equal(processing_order(depth, "zbuffer"), np.arange(6))
    assert processing_order(depth, "painter").dtype == np.int32
    rng = np.random.default_rng(2)
    d = rng.integers(0, 4, size=(500, 3)).astype(np.float32)
    order = processing_order(d, "painter")
    key = d.astype(np.float64).sum(axis=1)[order]
    assert np.all(np.diff(key) <= 0)                           # far to near
    same = np.diff(key) == 0
    assert np.all(np.diff(order)[same] > 0)                    # ties keep mesh order
    assert sorted(order) == list(range(500))
    with pytest.raises(ValueError):
        processing_order(depth, "zorder")


def test_cyclic_scene_through_the_scene_loader(tmp_path, cyclic):
    import cgrender

    arrays, t, robust = cyclic
    objs = "\n".join(
        f"  - {{mesh: {H.ASSETS / f'cyclic_{c}.obj'}, material: {{kd: {list(map(float, KD[k]))}}}}}"
        for k, c in enumerate("abc"))
    scene_file = tmp_path / "cyclic.yaml"
    scene_file.write_text(
        f"render: {{width: {W}, height: {HGT}}}\n"
        "camera: {position: [0, 0, 5], look_at: [0, 0, 0], fov: 30, near: 0.1, far: 100}\n"
        f"objects:\n{objs}\n")
    for vis in ("zbuffer", "painter"):
        scene = cgrender.load_scene(scene_file, visibility=vis)
        film = cgrender.render(scene, aovs=("albedo", "depth"))
        direct = render_raster(arrays, visibility=vis, aovs=("albedo", "depth"))
        np.testing.assert_array_equal(which(film.aovs["albedo"])[robust],
                                      which(direct.aovs["albedo"])[robust])
        np.testing.assert_allclose(film.aovs["Z"], direct.aovs["Z"], rtol=1e-5)
