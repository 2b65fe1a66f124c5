"""Tests for cgrender.backends.raster.clip: homogeneous Sutherland-Hodgman clipping, the
barycentric weights it carries, how setup_triangles fans clipped polygons, and an
end-to-end ground plane reaching behind the camera."""
from __future__ import annotations

import math

import numpy as np
import pytest
import raster_helpers as H

from cgrender.backends.raster.clip import MAX_CLIP_VERTS, clip_polygon, outcodes, plane_distance
from cgrender.backends.raster.pipeline import render_raster
from cgrender.backends.raster.rasterize import CSLOT_EMPTY
from cgrender.core.constants import SUBPIXEL_SCALE

NEAR = 1


def run_clip(tri, mask, guard=1.0):
    """clip_polygon on a triangle given as a (3, 4) array: (vertices, weights) trimmed."""
    verts = np.zeros((MAX_CLIP_VERTS, 4))
    bary = np.zeros((MAX_CLIP_VERTS, 3))
    verts[:3] = tri
    bary[:3] = np.eye(3)
    n = clip_polygon(verts, bary, 3, mask, guard, np.empty_like(verts), np.empty_like(bary))
    return verts[:n].copy(), bary[:n].copy()


def near_d(v):
    return v[..., 2] + v[..., 3]


IN_A = (0.0, 0.0, 1.0, 2.0)      # z + w = 3
IN_B = (0.0, 1.0, 0.0, 1.0)      # z + w = 1
IN_C = (0.5, -0.5, 0.5, 1.5)     # z + w = 2
OUT_A = (1.0, 0.0, -3.0, 1.0)    # z + w = -2
OUT_B = (-1.0, 2.0, -2.5, 0.5)   # z + w = -2
OUT_C = (0.0, 0.0, -1.0, -1.0)   # z + w = -2 (w < 0: behind the eye)


def check_weights(tri, verts, bary):
    """Output vertices are the weighted sums of the original ones; weights sum to 1."""
    np.testing.assert_allclose(bary @ np.asarray(tri), verts, atol=1e-12)
    np.testing.assert_allclose(bary.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(bary >= -1e-12)


def test_one_vertex_behind_gives_a_quad():
    tri = np.array([IN_A, OUT_A, IN_B])
    verts, bary = run_clip(tri, NEAR)
    assert len(verts) == 4
    check_weights(tri, verts, bary)
    d = near_d(verts)
    assert np.all(d >= -1e-12)
    new = [k for k in range(4) if not any(np.array_equal(verts[k], v) for v in tri)]
    assert len(new) == 2
    np.testing.assert_allclose(d[new], 0.0, atol=1e-12)             # exactly on z = -w
    # kept vertices are passed through bit for bit
    assert any(np.array_equal(verts[k], tri[0]) for k in range(4))
    assert any(np.array_equal(verts[k], tri[2]) for k in range(4))
    # the crossing on edge A-B is at t = 3 / (3 + 2) from A
    np.testing.assert_allclose(sorted(bary[new][:, 1]), sorted([3 / 5, 1 / 3]), atol=1e-12)


def test_two_vertices_behind_gives_a_triangle():
    tri = np.array([OUT_A, IN_C, OUT_C])
    verts, bary = run_clip(tri, NEAR)
    assert len(verts) == 3
    check_weights(tri, verts, bary)
    d = near_d(verts)
    kept = [k for k in range(3) if np.array_equal(verts[k], tri[1])]
    assert len(kept) == 1
    others = [k for k in range(3) if k != kept[0]]
    np.testing.assert_allclose(d[others], 0.0, atol=1e-12)
    # crossing C -> A at t = 2 / 4 and C -> OUT_C at t = 2 / 4 (both d = -2, C has d = 2)
    np.testing.assert_allclose(np.sort(bary[others], axis=0),
                               np.sort([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5]], axis=0), atol=1e-12)


def test_all_in_front_is_unchanged_and_all_behind_is_rejected():
    tri = np.array([IN_A, IN_B, IN_C])
    for mask in (0, NEAR, 0b111111):
        verts, bary = run_clip(tri, mask, guard=4.0)
        np.testing.assert_array_equal(verts, tri)
        np.testing.assert_array_equal(bary, np.eye(3))
    verts, _ = run_clip(np.array([OUT_A, OUT_B, OUT_C]), NEAR)
    assert len(verts) == 0


def test_guard_band_plane():
    g = 2.0
    tri = np.array([(0.0, 0.0, 0.0, 1.0), (5.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 1.0)])
    verts, bary = run_clip(tri, 1 << 2, guard=g)               # G w - x >= 0
    assert len(verts) == 4
    check_weights(tri, verts, bary)
    d = np.array([plane_distance(2, *v, g) for v in verts])
    assert d.min() >= -1e-12
    assert np.sum(np.abs(d) < 1e-12) == 2
    np.testing.assert_allclose(verts[:, 0].max(), g, atol=1e-12)


def test_outcodes():
    view, clip = outcodes(0.0, 0.0, 0.0, 1.0, 2.0)
    assert (view, clip) == (0, 0)
    view, clip = outcodes(1.5, 0.0, 0.0, 1.0, 2.0)   # right of the frustum, inside the guard
    assert view == 4 and clip == 0
    view, clip = outcodes(3.0, -3.0, -2.0, 1.0, 2.0)
    assert view == 1 | 4 | 32 and clip == 1 | 4 | 32
    view, clip = outcodes(0.0, 0.0, 2.0, 1.0, 2.0)   # beyond far
    assert view == 2 and clip == 2


def test_random_clips_match_the_half_space_intersection():
    """In barycentric space the clipped region is {b in simplex: D b >= 0}, D the plane
    distances of the three vertices; the output polygon must be exactly that region."""
    rng = np.random.default_rng(0)
    g = 1.5
    for _ in range(200):
        tri = rng.normal(size=(3, 4)) * [2, 2, 2, 1] + [0, 0, 0, 0.5]
        verts, bary = run_clip(tri, 0b111111, guard=g)
        dist = np.array([[plane_distance(k, *v, g) for k in range(6)] for v in tri])  # (3, 6)
        b = rng.dirichlet([1, 1, 1], size=400)
        inside_region = np.all(b @ dist >= 0.0, axis=1)
        if len(verts) == 0:
            # allow for points within rounding of a zero-area region
            assert np.all(np.min(b @ dist, axis=1)[inside_region] > -1e-9)
            assert inside_region.sum() <= 2
            continue
        assert 3 <= len(verts) <= MAX_CLIP_VERTS
        check_weights(tri, verts, bary)
        assert np.all(np.array([[plane_distance(k, *v, g) for k in range(6)]
                                for v in verts]) >= -1e-9)
        # point-in-convex-polygon in the (b1, b2) plane
        poly = bary[:, 1:]
        e = np.roll(poly, -1, axis=0) - poly
        rel = b[:, None, 1:] - poly[None]
        cross = e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0]
        area = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
        sgn = np.sign(area) if area != 0 else 1.0
        in_poly = np.all(sgn * cross >= -1e-9, axis=1)
        margin = np.min(np.abs(b @ dist), axis=1) > 1e-6
        np.testing.assert_array_equal(in_poly[margin], inside_region[margin])


# ------------------------------------------------------------------ setup_triangles

def one_triangle(p):
    cam = H.camera(32, 32, position=(0, 0, 0), look_at=(0, 0, -1), fov=90.0, near=0.1,
                   far=100.0)
    return H.scene(H.mesh(np.array(p, float), [[0, 1, 2]]), cam)


A_FRONT = (-1.0, -1.0, -2.0)
B_FRONT = (1.0, -1.0, -2.0)
C_FRONT = (0.0, 1.0, -3.0)
B_BACK = (1.0, -1.0, 1.0)
C_BACK = (0.0, 0.5, 1.0)
A_BACK = (-1.0, -1.0, 2.0)


@pytest.mark.parametrize("tri,count", [
    ((A_FRONT, B_FRONT, C_FRONT), 1),
    ((A_FRONT, B_FRONT, C_BACK), 2),
    ((C_BACK, A_FRONT, B_FRONT), 2),
    ((A_FRONT, B_BACK, C_BACK), 1),
    ((A_BACK, B_BACK, C_BACK), 0),
])
def test_setup_counts_after_near_clipping(tri, count):
    arrays = one_triangle(tri)
    fx, fy, q, dep, bbox, face, source, cslot, cbary = H.screen_triangles(arrays)
    # slot 0 holds the triangle or its first piece (dead when nothing is left), the
    # other pieces follow
    assert fx.shape[0] == max(count, 1)
    live = cslot != CSLOT_EMPTY
    assert live.sum() == count
    assert np.all(bbox[~live, 0] > bbox[~live, 2])
    assert np.all(source == 0)
    q, dep, cslot = q[live], dep[live], cslot[live]
    n_behind = sum(p[2] > -0.1 for p in tri)
    if n_behind == 0:
        assert np.all(cslot < 0) and cbary.shape[0] == 0
    elif count:
        assert np.all(cslot >= 0) and cbary.shape[0] == count
        # no piece reaches behind the near plane: every vertex depth >= near
        assert dep.min() >= 0.1 * (1 - 1e-5)
        np.testing.assert_allclose(1.0 / q, dep, rtol=1e-5)          # perspective: w = depth


def test_clipped_pieces_carry_consistent_weights():
    arrays = one_triangle((A_FRONT, B_FRONT, C_BACK))
    cam = arrays.camera
    fx, fy, q, dep, bbox, face, source, cslot, cbary = H.screen_triangles(arrays)
    pos = arrays.mesh.positions.astype(np.float64)
    m = cam.proj @ cam.view
    clip = (m @ np.c_[pos, np.ones(3)].T).T
    for s in range(fx.shape[0]):
        w = cbary[cslot[s]].astype(np.float64)                      # (3 vertices, 3 weights)
        np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-6)
        c = w @ clip
        # the piece's screen vertices are the projections of the weighted clip vertices
        sx = (c[:, 0] / c[:, 3] + 1) * 0.5 * cam.width * SUBPIXEL_SCALE
        sy = (1 - c[:, 1] / c[:, 3]) * 0.5 * cam.height * SUBPIXEL_SCALE
        np.testing.assert_allclose(fx[s], sx, atol=2.0, rtol=1e-5)
        np.testing.assert_allclose(fy[s], sy, atol=2.0, rtol=1e-5)
        np.testing.assert_allclose(dep[s], c[:, 3], rtol=1e-5)
        # and in world space the weighted vertices lie on or in front of the near plane
        world = w @ pos
        assert np.all(-world[:, 2] >= 0.1 * (1 - 1e-5))


# ------------------------------------------------------------------ end to end

W, HGT = 64, 48
EYE_H = 0.1
LIGHT = (0.5, 1.0, -3.0)


@pytest.fixture(scope="module")
def ground():
    """A 200 x 200 ground plane y = 0 centred under a camera 0.1 above it, looking
    horizontally along -z: half of it lies behind the camera."""
    pos, idx = H.quad((-100, 0, 100), (100, 0, 100), (100, 0, -100), (-100, 0, -100))
    cam = H.camera(W, HGT, position=(0, EYE_H, 0), look_at=(0, EYE_H, -1), fov=60.0,
                   near=0.01, far=1000.0)
    light = H.lights({"type": "point", "position": LIGHT,
                      "intensity": (2.0, 2.0, 2.0)})
    return H.scene(H.mesh(pos, idx), cam, H.materials({"kd": (0.5, 0.5, 0.5)}), light)


def expected_ground(cam, n=1):
    o, d = H.pixel_rays(cam, n)
    dy = d[..., 1]
    with np.errstate(divide="ignore"):
        depth = np.where(dy < 0, EYE_H / -dy, np.inf)
    return o, d, depth


def snap_tolerance(cam, n=1):
    """Per-row relative tolerance from vertex snapping.

    The far edge of the plane (depth 100) projects 0.04 pixels below the image centre,
    where 1/w changes by a factor 10^4 within 416 pixels (down to a clipped vertex on the
    near plane).  Snapping that edge by up to 1/512 sample shifts 1/w, hence depth, by a
    relative delta / distance-to-the-edge: about 3e-3 in the first row below the horizon,
    falling off as 1/distance.  (Measured: exactly this, with delta = 0.0014.)
    """
    f = 1.0 / math.tan(cam.fov_y / 2.0)
    hs = cam.height * n
    y_edge = (1.0 + EYE_H / 100.0 * f) * hs / 2.0       # sample row of the far edge
    dist = np.arange(hs) + 0.5 - y_edge
    with np.errstate(divide="ignore"):
        return np.where(dist > 0, (1.0 / 512.0) / dist, np.inf)[:, None]


def test_ground_plane_is_clipped_not_wrapped(ground):
    st = H.screen_triangles(ground)
    assert st[8].shape[0] >= 2                       # both triangles were clipped
    film = render_raster(ground, aovs=("depth",))
    z = film.aovs["Z"]
    _, _, want = expected_ground(ground.camera)
    assert np.all(np.isinf(z[: HGT // 2]))           # nothing above the horizon
    assert np.all(np.isfinite(z[HGT // 2:]))         # no holes below it
    rel = np.abs(z[HGT // 2:] / want[HGT // 2:] - 1.0)
    tol = snap_tolerance(ground.camera)[HGT // 2:] + 2e-5
    assert np.all(rel <= tol), np.max(rel / tol)
    assert np.all(rel[8:] < 3e-4)                    # 8+ rows below the horizon: tight
    # depth grows towards the horizon: decreasing down every column, constant along rows
    assert np.all(np.diff(z[HGT // 2:], axis=0) < 0)
    np.testing.assert_allclose(np.ptp(z[HGT // 2:], axis=1), 0.0, atol=1e-6)


def radiance(p):
    """kd I (n.l) / r^2 of the ground's point light at points p (n = +y, no specular)."""
    to_l = np.array(LIGHT) - p
    r2 = np.einsum("...c,...c->...", to_l, to_l)
    return 0.5 * 2.0 * (to_l[..., 1] / np.sqrt(r2)) / r2


def test_ground_plane_shading_at_the_rasterized_depth(ground):
    # attributes of clipped pieces are mapped back to the source triangle (cbary): the
    # shaded position must be the surface point the rasterizer found at each pixel
    film = render_raster(ground, shading="phong", aovs=("depth",))
    o, d, _ = expected_ground(ground.camera)
    z = film.aovs["Z"].astype(np.float64)
    lower = slice(HGT // 2, None)
    p = o[lower] + z[lower][..., None] * d[lower]
    np.testing.assert_allclose(film.rgb[lower][..., 0], radiance(p), rtol=1e-3)
    np.testing.assert_array_equal(film.rgb[: HGT // 2], 0.0)


def test_ground_plane_supersampled_and_culled(ground):
    ssaa = 2
    film = render_raster(ground, shading="phong", ssaa=ssaa, cull="back", aovs=("depth",))
    o, d, depth = expected_ground(ground.camera, ssaa)
    p = o + np.where(np.isfinite(depth), depth, 0.0)[..., None] * d
    rad = np.where(np.isfinite(depth), radiance(p), 0.0)
    want = rad.reshape(HGT, ssaa, W, ssaa).mean(axis=(1, 3))
    # radiance is about 5x as sensitive to the depth error as depth itself here
    tol = 1e-4 + 6.0 * snap_tolerance(ground.camera, ssaa)[0::ssaa]
    lower = slice(HGT // 2, None)
    rel = np.abs(film.rgb[lower][..., 0] / want[lower] - 1.0)
    assert np.all(rel <= tol[lower]), np.max(rel / tol[lower])
    assert np.all(rel[8:] < 1e-3)
    np.testing.assert_array_equal(film.rgb[: HGT // 2], 0.0)
