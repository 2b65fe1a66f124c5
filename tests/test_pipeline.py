"""Tests for cgrender.backends.raster.pipeline (render_raster) end to end: the three
shading modes against per-pixel reference values from brute-force ray casting, back-face
culling, supersampling coverage, the AOV conventions and thread-count determinism."""
from __future__ import annotations

import numba
import numpy as np
import pytest
import raster_helpers as H

from cgrender.backends.raster.pipeline import render_raster
from cgrender.shading.shade import shade_point

W = HGT = 49              # odd: the image centre is the centre of pixel (24, 24)
EYE = np.array([0.0, 0.0, 5.0])
LIGHT = (2.5, 2.0, 5.0)
BACKGROUND = (0.2, 0.3, 0.4)
MARGIN = 2e-3             # barycentric margin for pixels judged against one triangle


@pytest.fixture(scope="module")
def sphere():
    pos, idx, nrm = H.uv_sphere(1.0, nlon=12, nlat=6, axis="z")    # a pole faces the eye
    cam = H.camera(W, HGT, position=EYE, look_at=(0, 0, 0), fov=30.0, near=0.1, far=50.0)
    mats = H.materials({"ka": (0.1, 0.1, 0.1), "kd": (0.6, 0.5, 0.4),
                        "ks": (0.5, 0.5, 0.5), "shininess": 40.0})
    lts = H.lights({"type": "ambient", "intensity": (1.0, 1.0, 1.0)},
                   {"type": "point", "position": LIGHT, "intensity": (30.0, 30.0, 30.0)})
    arrays = H.scene(H.mesh(pos, idx, nrm), cam, mats, lts, BACKGROUND)
    o, d = H.pixel_rays(cam)
    t, bary = H.ray_triangles(o, d, arrays.mesh.positions, idx)
    tri = np.argmin(t, axis=-1)
    tmin = t.min(axis=-1)
    b = np.take_along_axis(bary, tri[..., None, None], axis=-2)[..., 0, :]
    hit = np.isfinite(tmin)
    inner = hit & (b.min(axis=-1) > MARGIN)
    # how squarely each pixel's triangle faces the eye: on grazing triangles near the
    # silhouette the 1/512-sample vertex snapping moves the world-space barycentrics of a
    # pixel by up to ~1e-2, so per-pixel value checks use the triangles facing the eye
    fn = H.face_normals(arrays.mesh.positions, idx)[tri]
    to_eye = -np.where(hit, tmin, 1.0)[..., None] * d          # eye - hit point
    facing = np.where(hit, np.einsum("hwc,hwc->hw", fn, to_eye)
                      / np.linalg.norm(to_eye, axis=-1), -1.0)
    square = inner & (facing > 0.3)
    # rays that miss the sphere by a margin: pure background
    miss = ~hit & (np.linalg.norm(np.cross(d / np.linalg.norm(d, axis=-1, keepdims=True),
                                           o - 0.0), axis=-1) > 1.02)
    return dict(arrays=arrays, o=o, d=d, t=tmin, tri=tri, b=b, inner=inner, miss=miss,
                square=square, facing=facing)


def shade(arrays, p, n, v):
    m, l = arrays.materials, arrays.lights
    return np.array(shade_point(m, 0, l, np.ones((l.kind.shape[0], 3)), *p, *n, *v))


def unit(v):
    return v / np.linalg.norm(v)


def tri_data(arrays, f):
    i = arrays.mesh.indices[f]
    return (arrays.mesh.positions[i].astype(np.float64),
            arrays.mesh.normals[i].astype(np.float64))


# ------------------------------------------------------------------ shading modes

def test_flat_is_one_colour_per_triangle_lit_at_its_centroid(sphere):
    arrays = sphere["arrays"]
    flat = render_raster(arrays, shading="flat").rgb
    phong = render_raster(arrays, shading="phong").rgb
    inner, tri = sphere["inner"], sphere["tri"]
    checked = 0
    varies = 0
    for f in np.unique(tri[inner]):
        px = inner & (tri == f)
        if px.sum() < 3:
            continue
        p, _ = tri_data(arrays, f)
        c = p.mean(axis=0)
        n = unit(np.cross(p[1] - p[0], p[2] - p[0]))
        want = shade(arrays, c, n, unit(EYE - c))
        np.testing.assert_array_equal(flat[px], np.broadcast_to(flat[px][0], flat[px].shape))
        np.testing.assert_allclose(flat[px][0], want, rtol=1e-5)
        checked += 1
        varies += np.ptp(phong[px], axis=0).max() > 1e-3
    assert checked >= 10
    assert varies >= 5              # the same pixels are not constant under Phong


def vertex_colour(arrays, vi):
    p = arrays.mesh.positions[vi].astype(np.float64)
    n = arrays.mesh.normals[vi].astype(np.float64)
    return shade(arrays, p, n, unit(EYE - p))


def test_gouraud_at_a_vertex_is_the_vertex_colour(sphere):
    arrays = sphere["arrays"]
    g = render_raster(arrays, shading="gouraud").rgb
    pole = int(np.argmax(arrays.mesh.positions[:, 2]))
    np.testing.assert_array_equal(arrays.mesh.positions[pole], [0, 0, 1])
    want = vertex_colour(arrays, pole)
    # v = n = +z at the pole: ambient + diffuse + specular, checked in closed form
    l = np.array(LIGHT) - [0, 0, 1]
    r = np.linalg.norm(l)
    h = unit(l / r + [0, 0, 1])
    closed = 0.1 + 30.0 / r**2 * (np.array([0.6, 0.5, 0.4]) * l[2] / r + 0.5 * h[2] ** 40)
    np.testing.assert_allclose(want, closed, rtol=1e-5)
    np.testing.assert_allclose(g[24, 24], want, rtol=1e-5)


def test_gouraud_interpolates_vertex_colours_perspective_correctly(sphere):
    arrays = sphere["arrays"]
    g = render_raster(arrays, shading="gouraud").rgb
    square, tri, b = sphere["square"], sphere["tri"], sphere["b"]
    assert square.sum() > 500
    colours = {}
    ys, xs = np.nonzero(square)
    for y, x in zip(ys, xs):
        idx = arrays.mesh.indices[tri[y, x]]
        c = np.array([colours.setdefault(v, vertex_colour(arrays, v)) for v in idx])
        np.testing.assert_allclose(g[y, x], b[y, x] @ c, rtol=1.5e-3, atol=1e-6)


def test_phong_matches_per_pixel_shading_of_the_ray_hit(sphere):
    arrays = sphere["arrays"]
    ph = render_raster(arrays, shading="phong").rgb
    square, tri, b = sphere["square"], sphere["tri"], sphere["b"]
    ys, xs = np.nonzero(square)
    for y, x in zip(ys, xs):
        p, n = tri_data(arrays, tri[y, x])
        bw = b[y, x]
        hp = bw @ p
        want = shade(arrays, hp, unit(bw @ n), unit(EYE - hp))
        np.testing.assert_allclose(ph[y, x], want, rtol=1.5e-3, atol=1e-6)


def sphere_highlight_maximum():
    """Largest green radiance on the *true* unit sphere (dense search over the
    hemisphere facing the eye): ka Ia + E (kd n.l + ks (n.h)^p) at its best point."""
    th, ph = np.meshgrid(np.linspace(0, np.pi / 2, 400), np.linspace(0, 2 * np.pi, 800))
    n = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)],
                 -1).reshape(-1, 3)
    l = np.array(LIGHT) - n
    r2 = np.sum(l * l, axis=1)
    l /= np.sqrt(r2)[:, None]
    v = EYE - n
    v /= np.linalg.norm(v, axis=1)[:, None]
    h = l + v
    h /= np.linalg.norm(h, axis=1)[:, None]
    ndl = np.sum(n * l, axis=1)
    ndh = np.sum(n * h, axis=1)
    return np.max(0.1 + 30.0 / r2 * (0.5 * np.maximum(ndl, 0)
                                     + 0.5 * np.maximum(ndh, 0) ** 40 * (ndl > 0)))


def test_phong_differs_from_gouraud_in_the_highlight(sphere):
    arrays = sphere["arrays"]
    ph = render_raster(arrays, shading="phong").rgb[..., 1]
    g = render_raster(arrays, shading="gouraud").rgb[..., 1]
    hit = np.isfinite(sphere["t"])
    best = sphere_highlight_maximum()
    # the highlight falls inside triangles of this coarse mesh: per-pixel lighting finds
    # it, interpolating vertex colours cannot
    assert ph[hit].max() == pytest.approx(best, rel=0.03)
    assert g[hit].max() < 0.7 * best
    peak = np.unravel_index(np.argmax(np.where(hit, ph, 0.0)), hit.shape)
    assert ph[peak] - g[peak] > 0.4
    # away from the highlight they are close (diffuse terms vary slowly)
    assert np.median(np.abs(ph - g)[hit]) < 0.02


# ------------------------------------------------------------------ culling

def test_back_face_culling_from_inside_a_sphere():
    pos, idx, nrm = H.uv_sphere(5.0, nlon=16, nlat=8, axis="y")
    cam = H.camera(32, 24, position=(0, 0, 0), look_at=(0.3, 0.2, -1), fov=70.0,
                   near=0.05, far=50.0)
    lts = H.lights({"type": "point", "position": (0, 0, 0), "intensity": (5, 5, 5)})
    arrays = H.scene(H.mesh(pos, idx, nrm), cam, H.materials({}), lts, BACKGROUND)
    culled = render_raster(arrays, cull="back", aovs=("depth", "normal"))
    np.testing.assert_allclose(culled.rgb, np.broadcast_to(BACKGROUND, culled.rgb.shape),
                               rtol=1e-7)
    assert np.all(np.isinf(culled.aovs["Z"]))
    assert np.all(culled.aovs["N"] == 0)
    assert H.live_slots(H.screen_triangles(arrays, cull=True)) == 0
    # without culling the inside is seen everywhere, lit on the side facing the viewer
    seen = render_raster(arrays, cull="none", aovs=("depth", "normal"))
    assert np.all(np.isfinite(seen.aovs["Z"]))
    o, d = H.pixel_rays(cam)
    p = o + seen.aovs["Z"][..., None].astype(np.float64) * d
    r = np.linalg.norm(p, axis=-1)
    # between the inscribed distance of the facets and the radius
    assert np.all((r > 5.0 * np.cos(np.pi / 16) ** 2 - 1e-3) & (r < 5.0 + 1e-3))
    n = seen.aovs["N"]
    assert np.all(np.einsum("hwc,hwc->hw", n, -p) > 0)      # two-sided: faces inwards
    assert np.all(seen.rgb > 0.0) and not np.allclose(seen.rgb, BACKGROUND)


def test_culling_a_closed_mesh_from_outside_changes_nothing(sphere):
    arrays = sphere["arrays"]
    a = render_raster(arrays, cull="none", aovs=("depth", "normal"))
    b = render_raster(arrays, cull="back", aovs=("depth", "normal"))
    np.testing.assert_array_equal(a.rgb, b.rgb)
    np.testing.assert_array_equal(a.aovs["Z"], b.aovs["Z"])
    n_all = H.live_slots(H.screen_triangles(arrays))
    n_front = H.live_slots(H.screen_triangles(arrays, cull=True))
    assert n_front < 0.7 * n_all


# ------------------------------------------------------------------ supersampling

def edge_scene(x_edge, ssaa_px=16):
    """Orthographic 16 x 16 view, one world unit per pixel: a quad covering
    x >= x_edge (in pixel units from the left edge), lit by ambient light only."""
    cam = H.camera(ssaa_px, ssaa_px, position=(0, 0, 5), look_at=(0, 0, 0),
                   type="orthographic", ortho_height=float(ssaa_px), near=0.5, far=20.0)
    xw = x_edge - ssaa_px / 2
    pos, idx = H.quad((xw, -20, 0), (30, -20, 0), (30, 20, 0), (xw, 20, 0))
    mats = H.materials({"ka": (1.0, 0.5, 0.25), "kd": (0.8, 0.4, 0.2)})
    lts = H.lights({"type": "ambient", "intensity": (1.0, 1.0, 1.0)})
    return H.scene(H.mesh(pos, idx), cam, mats, lts, BACKGROUND)


@pytest.mark.parametrize("frac,covered", [(0.25, 0.75), (0.75, 0.25), (0.5, 0.5)])
def test_ssaa_edge_pixel_is_the_coverage_weighted_mix(frac, covered):
    colour = np.array([1.0, 0.5, 0.25])
    bg = np.array(BACKGROUND)
    film = render_raster(edge_scene(5 + frac), ssaa=4, aovs=("depth", "albedo", "normal"))
    rgb = film.rgb
    np.testing.assert_allclose(rgb[:, 5], np.broadcast_to(covered * colour + (1 - covered) * bg,
                                                          (16, 3)), rtol=1e-6)
    np.testing.assert_allclose(rgb[:, :5], np.broadcast_to(bg, (16, 5, 3)), rtol=1e-6)
    np.testing.assert_allclose(rgb[:, 6:], np.broadcast_to(colour, (16, 10, 3)), rtol=1e-6)
    # albedo is box-filtered like colour; Z and N come from the front-most sample
    np.testing.assert_allclose(film.aovs["albedo"][:, 5], covered * np.array([0.8, 0.4, 0.2])
                               * np.ones((16, 1)), rtol=1e-6)
    np.testing.assert_allclose(film.aovs["Z"][:, 5:], 5.0, rtol=1e-6)
    assert np.all(np.isinf(film.aovs["Z"][:, :5]))
    np.testing.assert_allclose(film.aovs["N"][:, 5], np.tile([0.0, 0.0, 1.0], (16, 1)),
                               atol=1e-6)
    # without supersampling the pixel centre (5.5) decides
    one = render_raster(edge_scene(5 + frac), ssaa=1).rgb
    want = colour if frac <= 0.5 else bg      # an edge through the centre: left edges own it
    np.testing.assert_allclose(one[:, 5], np.broadcast_to(want, (16, 3)), rtol=1e-6)


def test_ssaa_geometric_aovs_come_from_the_front_most_sample():
    # in pixel column 5: a near quad (depth 5) covers the left quarter of the samples, a
    # far one (depth 8, tilted normals) the rest; the last sample in the pixel is far
    cam = H.camera(16, 16, position=(0, 0, 5), look_at=(0, 0, 0), type="orthographic",
                   ortho_height=16.0, near=0.5, far=20.0)
    xw = 5.25 - 8.0
    near_p, near_i = H.quad((-30, -20, 0), (xw, -20, 0), (xw, 20, 0), (-30, 20, 0))
    far_p, far_i = H.quad((-30, -20, -3), (30, -20, -3), (30, 20, -3), (-30, 20, -3))
    pos = np.concatenate([near_p, far_p])
    idx = np.concatenate([near_i, far_i + 4])
    tilted = np.array([0.0, 0.6, 0.8])
    nrm = np.concatenate([np.tile([0.0, 0.0, 1.0], (4, 1)), np.tile(tilted, (4, 1))])
    mats = H.materials({"kd": (1.0, 0.0, 0.0)}, {"kd": (0.0, 1.0, 0.0)})
    arrays = H.scene(H.mesh(pos, idx, nrm, material_id=[0, 0, 1, 1]), cam, mats)
    film = render_raster(arrays, ssaa=4, aovs=("depth", "normal", "albedo"))
    z, n, al = film.aovs["Z"], film.aovs["N"], film.aovs["albedo"]
    np.testing.assert_allclose(z[:, :6], 5.0, rtol=1e-6)
    np.testing.assert_allclose(z[:, 6:], 8.0, rtol=1e-6)
    np.testing.assert_allclose(n[:, 5], np.tile([0.0, 0.0, 1.0], (16, 1)), atol=1e-6)
    np.testing.assert_allclose(n[:, 6], np.tile(tilted, (16, 1)), atol=1e-6)
    # albedo, unlike Z and N, is the box-filtered mix
    np.testing.assert_allclose(al[:, 5], np.tile([0.25, 0.75, 0.0], (16, 1)), atol=1e-6)


def test_ssaa_on_the_sphere_silhouette_mixes_with_the_background(sphere):
    arrays = sphere["arrays"]
    one = render_raster(arrays, ssaa=1, aovs=("depth",))
    four = render_raster(arrays, ssaa=4, aovs=("depth",))
    bg = np.array(BACKGROUND)
    miss = sphere["miss"]
    np.testing.assert_allclose(four.rgb[miss], np.broadcast_to(bg, four.rgb[miss].shape),
                               rtol=1e-6)
    # silhouette pixels: partly covered at 4x4, so some mix of surface and background
    partial = np.isinf(one.aovs["Z"]) & np.isfinite(four.aovs["Z"])
    partial |= np.isfinite(one.aovs["Z"]) & np.any(np.abs(four.rgb - one.rgb) > 1e-3, axis=-1)
    assert partial.sum() > 10
    # interior pixels far from the silhouette: 16 samples of a smooth field average to
    # nearly the 1-sample value
    interior = sphere["inner"] & (np.linalg.norm(
        np.stack(np.meshgrid(np.arange(W) - 24.0, np.arange(HGT) - 24.0), -1), axis=-1) < 12)
    np.testing.assert_allclose(four.rgb[interior], one.rgb[interior], rtol=0.1, atol=0.01)


# ------------------------------------------------------------------ AOVs

def test_aov_background_values_and_unit_normals_facing_the_camera(sphere):
    arrays = sphere["arrays"]
    film = render_raster(arrays, aovs=("depth", "normal", "albedo"))
    z, n, al = film.aovs["Z"], film.aovs["N"], film.aovs["albedo"]
    miss = sphere["miss"]
    assert miss.sum() > 100
    assert np.all(np.isinf(z[miss])) and np.all(z[miss] > 0)
    assert np.all(n[miss] == 0) and np.all(al[miss] == 0)
    np.testing.assert_allclose(film.rgb[miss], np.broadcast_to(BACKGROUND, film.rgb[miss].shape),
                               rtol=1e-6)
    cov = np.isfinite(z)
    assert cov.sum() > 200
    np.testing.assert_allclose(np.linalg.norm(n[cov], axis=-1), 1.0, atol=1e-5)
    np.testing.assert_allclose(al[cov], np.broadcast_to([0.6, 0.5, 0.4], al[cov].shape),
                               rtol=1e-6)
    p = sphere["o"] + np.where(cov, z, 0.0)[..., None].astype(np.float64) * sphere["d"]
    # N lies on the viewer's side of the surface it was interpolated on (the geometric
    # normal facing the eye) ...
    inner = sphere["inner"]
    fn = H.face_normals(arrays.mesh.positions, arrays.mesh.indices)[sphere["tri"]]
    assert np.all(np.einsum("ic,ic->i", n[inner], fn[inner]) > 0)
    # ... and faces the eye itself except on grazing facets at the silhouette, where an
    # interpolated vertex normal may legitimately point slightly away (as in OpenGL)
    facing = inner & (sphere["facing"] > 0.3)
    to_eye = EYE - p[facing]
    assert np.all(np.einsum("ic,ic->i", n[facing], to_eye) > 0)
    # Z is the camera-space depth of the surface: the brute-force ray hit
    square = sphere["square"]
    np.testing.assert_allclose(z[square], sphere["t"][square], rtol=1e-4)
    np.testing.assert_allclose(z[inner], sphere["t"][inner], rtol=1e-3)
    # and N is close to the true sphere normal at that point (coarse tessellation)
    true_n = p[cov] / np.linalg.norm(p[cov], axis=-1, keepdims=True)
    assert np.all(np.einsum("ic,ic->i", n[cov], true_n) > 0.97)


# ------------------------------------------------------------------ determinism

@pytest.mark.parametrize("kw", [dict(shading="phong", ssaa=2),
                                dict(shading="gouraud", visibility="painter"),
                                dict(shading="flat", cull="back", ssaa=3)])
def test_identical_results_for_one_and_two_threads(sphere, kw):
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("Numba was started with a single thread")
    arrays = sphere["arrays"]
    aovs = ("depth", "normal", "albedo")
    with H.threads(1):
        a = render_raster(arrays, aovs=aovs, **kw)
    with H.threads(2):
        b = render_raster(arrays, aovs=aovs, **kw)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    for k in a.aovs:
        np.testing.assert_array_equal(a.aovs[k], b.aovs[k])


def test_progress_and_stats_are_reported(sphere):
    calls = []
    stats = {}
    render_raster(sphere["arrays"], progress=lambda d, t: calls.append((d, t)), stats=stats)
    assert calls and calls[-1][0] == calls[-1][1]
    assert [c[0] for c in calls] == list(range(1, len(calls) + 1))
    assert {"vertex", "setup", "bin", "raster", "fragment"} <= set(stats)


def test_unknown_shading_mode_is_rejected(sphere):
    with pytest.raises(ValueError):
        render_raster(sphere["arrays"], shading="toon")
