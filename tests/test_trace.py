"""The ray tracer: camera rays, sampling, Whitted termination rules and agreement with
the rasterizer."""
from __future__ import annotations

import math

import numba
import numpy as np
import pytest

import cgrender
from cgrender.backends.trace.rays import camera_ray, random01, sample_position
from cgrender.backends.trace.render import render_trace

LOCAL = """
render: {{width: {w}, height: {h}, background: [0.1, 0.2, 0.3], ssaa: 1, spp: 1, mode: cast,
         shadows: false, shading: phong}}
camera: {{type: {cam}, position: [0.3, 0.8, 3], look_at: [0, 0, 0], {camopt}}}
lights:
  - {{type: ambient, intensity: [0.1, 0.1, 0.1]}}
  - {{type: point, position: [2, 3, 3], intensity: [20, 20, 20]}}
  - {{type: directional, direction: [-1, -2, -1], intensity: [0.4, 0.4, 0.4]}}
materials:
  a: {{ka: [0.8, 0.3, 0.2], kd: [0.8, 0.3, 0.2], ks: [0.4, 0.4, 0.4], shininess: 30}}
  b: {{ka: [0.3, 0.5, 0.8], kd: [0.3, 0.5, 0.8], ks: [0.2, 0.2, 0.2], shininess: 10}}
objects:
  - {{primitive: sphere, radius: 0.6, center: [-0.3, 0, 0], segments: 96, material: a}}
  - {{primitive: box, size: [0.6, 0.6, 0.6], center: [0.6, -0.1, 0.3], material: b}}
  - {{primitive: plane, size: [4, 4], center: [0, -0.6, 0], material: b}}
"""


def load(tmp_path, text, **overrides):
    p = tmp_path / "scene.yaml"
    p.write_text(text)
    return cgrender.load_scene(p, **overrides)


# ------------------------------------------------------------------ rays and sampling

def test_camera_ray_through_pixel_centre_matches_projection():
    """The ray through pixel centre (x+0.5, y+0.5) hits points the rasterizer's
    projection maps back to that same pixel centre."""
    from cgrender.scene import schema as S
    from cgrender.scene.arrays import make_view
    from cgrender.scene.build import make_camera
    cam = make_camera(S.Camera(position=(1, 2, 5), look_at=(0, 0, 0), fov=50), 40, 30)
    m = cam.proj @ cam.view
    for x, y in [(0, 0), (39, 29), (20, 15), (7, 22)]:
        ox, oy, oz, dx, dy, dz, t0, t1 = camera_ray(make_view(cam), x + 0.5, y + 0.5)
        p = np.array([ox, oy, oz]) + 3.7 * np.array([dx, dy, dz])
        c = m @ np.append(p, 1.0)
        px = (c[0] / c[3] + 1) / 2 * 40
        py = (1 - c[1] / c[3]) / 2 * 30
        assert px == pytest.approx(x + 0.5, abs=1e-9) and py == pytest.approx(y + 0.5, abs=1e-9)
        # t range is the view volume: depth near .. far along the viewing axis
        cos_f = dx * cam.forward[0] + dy * cam.forward[1] + dz * cam.forward[2]
        assert t0 * cos_f == pytest.approx(cam.near) and t1 * cos_f == pytest.approx(cam.far)


def test_sampling_is_stratified_deterministic_and_inside_the_pixel():
    for spp in (2, 4, 9):
        pts = np.array([sample_position(5, 7, s, spp, 42, 100) for s in range(spp)])
        assert (pts[:, 0] >= 5).all() and (pts[:, 0] < 6).all()
        assert (pts[:, 1] >= 7).all() and (pts[:, 1] < 8).all()
        cols = math.ceil(math.sqrt(spp))
        rows = math.ceil(spp / cols)
        strata = {(int((px - 5) * cols), int((py - 7) * rows)) for px, py in pts}
        assert len(strata) == spp          # one sample per stratum
        again = np.array([sample_position(5, 7, s, spp, 42, 100) for s in range(spp)])
        np.testing.assert_array_equal(pts, again)
        other = np.array([sample_position(5, 7, s, spp, 43, 100) for s in range(spp)])
        assert not np.array_equal(pts, other)   # the seed matters
    assert sample_position(5, 7, 0, 1, 42, 100) == (5.5, 7.5)   # spp 1: the centre
    u = np.array([random01(1, p, 0, 0) for p in range(20000)])
    assert 0.0 <= u.min() and u.max() < 1.0
    assert abs(u.mean() - 0.5) < 0.01 and abs(u.var() - 1 / 12) < 0.005


# ------------------------------------------------------------------ raster vs trace

@pytest.mark.parametrize("cam", ["perspective", "orthographic"])
def test_trace_cast_agrees_with_raster(tmp_path, cam):
    scene = load(tmp_path, LOCAL.format(w=96, h=72, cam=cam, camopt="fov: 45" if cam == "perspective" else "height: 3"))
    aovs = ("depth", "normal", "albedo")
    r = cgrender.render(scene, backend="raster", aovs=aovs)
    t = cgrender.render(scene, backend="trace", aovs=aovs)
    zr, zt = r.aovs["Z"], t.aovs["Z"]
    same = np.isfinite(zr) == np.isfinite(zt)
    assert same.mean() > 0.98                            # coverage differs at silhouettes only
    both = np.isfinite(zr) & np.isfinite(zt)
    # away from silhouettes (4-neighbourhood fully covered, same surface) depths agree
    rel = np.abs(zr[both] - zt[both]) / zt[both]
    assert np.median(rel) < 1e-4 and np.mean(rel < 5e-3) > 0.97
    dot = np.sum(r.aovs["N"][both] * t.aovs["N"][both], axis=1)
    assert np.mean(dot > 0.999) > 0.95
    from cgrender.film.compare import compare_arrays
    m = compare_arrays(np.clip(r.rgb, 0, 1), np.clip(t.rgb, 0, 1))
    assert m.psnr > 33.0, m


# ------------------------------------------------------------------ Whitted

MIRROR = """
render: {{width: 24, height: 24, background: [0.2, 0.4, 0.9], spp: 1, mode: whitted,
         max_depth: {depth}, min_weight: {minw}}}
camera: {{type: orthographic, position: [0, 0, 5], look_at: [0, 0, 0], height: 2}}
lights:
  - {{type: ambient, intensity: [1, 1, 1]}}
materials:
  m: {{ka: [0, 0, 0], kd: [0, 0, 0], ks: [0, 0, 0], reflectance: [{r}, {r}, {r}]}}
  d: {{ka: [0.5, 0.5, 0.5], kd: [0, 0, 0]}}
objects:
  - {{primitive: plane, size: [10, 10], center: [0, 0, 0], material: {mat},
     transform: {{rotate: {{axis: [1, 0, 0], degrees: 90}}}}}}
"""


def _trace(tmp_path, text, **kw):
    scene = load(tmp_path, text)
    stats = {}
    film = cgrender.render(scene, backend="trace", stats=stats, **kw)
    return film, stats["termination"]


def test_termination_miss_and_mirror_reflection(tmp_path):
    # a mirror facing the orthographic camera reflects every ray straight back: it leaves
    # the scene and returns reflectance * background
    film, term = _trace(tmp_path, MIRROR.format(depth=8, minw=0.001, r=0.5, mat="m"))
    np.testing.assert_allclose(film.rgb[12, 12], 0.5 * np.array([0.2, 0.4, 0.9]), rtol=1e-6)
    assert term["miss"] == 24 * 24 and term["diffuse"] == 0


def test_termination_diffuse(tmp_path):
    film, term = _trace(tmp_path, MIRROR.format(depth=8, minw=0.001, r=0.5, mat="d"))
    np.testing.assert_allclose(film.rgb[3, 3], [0.5, 0.5, 0.5], rtol=1e-6)
    assert term["diffuse"] == 24 * 24 and term["miss"] == 0


def test_termination_weight_and_depth(tmp_path):
    # weight 0.5 < min_weight 0.6: the mirror ray is never traced
    film, term = _trace(tmp_path, MIRROR.format(depth=8, minw=0.6, r=0.5, mat="m"))
    assert term["weight"] == 24 * 24 and term["miss"] == 0
    np.testing.assert_allclose(film.rgb[0, 0], 0.0, atol=1e-7)
    # max_depth 0: the primary ray may not spawn children
    film, term = _trace(tmp_path, MIRROR.format(depth=0, minw=0.001, r=0.5, mat="m"))
    assert term["depth"] == 24 * 24 and term["miss"] == 0


def test_depth_limit_between_parallel_mirrors():
    """Two facing mirrors with reflectance 1: the path bounces until max_depth, each
    bounce one more level; the image is the ambient term summed over max_depth+1 hits."""
    from cgrender.core.transform import rotation_axis_angle, translation
    from cgrender.scene import schema as S
    from cgrender.scene.build import build_arrays as ba
    mat = S.Material(name="m", ka=(0.1, 0.1, 0.1), kd=(0, 0, 0), reflectance=(1, 1, 1))
    objs = (S.PrimitiveObject("plane", {"size": (100, 100), "center": (0, 0, 0), "segments": 1},
                              mat, translation((0, -1, 0))),
            S.PrimitiveObject("plane", {"size": (100, 100), "center": (0, 0, 0), "segments": 1},
                              mat, translation((0, 1, 0)) @ rotation_axis_angle((1, 0, 0), 180)))
    for depth in (0, 3, 7):
        sc = S.Scene(path=None, render=S.RenderSettings(width=8, height=8, max_depth=depth),
                     camera=S.Camera(position=(0, 0, 0.5), look_at=(0.02, -1, 0.2), fov=30),
                     lights=(S.Light("ambient", (1, 1, 1)),), materials={"m": mat},
                     objects=objs)
        stats = {}
        film = render_trace(ba(sc), max_depth=depth, stats=stats)
        np.testing.assert_allclose(film.rgb[4, 4], 0.1 * (depth + 1), rtol=1e-5)
        assert stats["termination"]["depth"] == 64


GLASS = """
render: {{width: 16, height: 16, background: [1, 1, 1], spp: 1, mode: whitted, max_depth: 8,
         min_weight: 0}}
camera: {{type: orthographic, position: [0, 0, 5], look_at: [0, 0, 0], height: 0.5}}
lights:
  - {{type: ambient, intensity: [0, 0, 0]}}
materials:
  g: {{ka: [0, 0, 0], kd: [0, 0, 0], transmission: [1, 1, 1], ior: {ior}}}
objects:
  - {{primitive: box, size: [4, 4, 1], center: [0, 0, 0], material: g}}
"""


@pytest.mark.parametrize("ior", [1.5, 2.0])
def test_glass_slab_at_normal_incidence_conserves_energy(tmp_path, ior):
    """A lossless slab seen head on: reflected + transmitted paths sum to the white
    background (energy conserved, up to the depth cut-off), and the first reflection
    alone is the Fresnel normal-incidence value ((n-1)/(n+1))^2."""
    film, _ = _trace(tmp_path, GLASS.format(ior=ior))
    # the mirror paths leave towards +z (background 1), transmitted ones towards -z
    # (background 1): the total is 1 minus what is cut off at max_depth
    r0 = ((ior - 1) / (ior + 1)) ** 2
    assert film.rgb[8, 8, 0] == pytest.approx(1.0, abs=r0 ** 4 * 10)
    film1, _ = _trace(tmp_path, GLASS.format(ior=ior).replace("max_depth: 8", "max_depth: 1"))
    # depth 1: front reflection R0 plus the ray entering the slab (which is cut off)
    assert film1.rgb[8, 8, 0] == pytest.approx(r0, rel=1e-6)


# ------------------------------------------------------------------ shadows, accel, threads

SHADOW = """
render: {{width: 33, height: 33, background: [0, 0, 0], spp: 1, mode: cast, shadows: {sh}}}
camera: {{type: orthographic, position: [0, 5, 0], look_at: [0, 0, 0], up: [0, 0, -1], height: 4}}
lights:
  - {{type: point, position: [0, 3, 0], intensity: [9, 9, 9]}}
materials:
  floor: {{kd: [1, 1, 1]}}
  occ: {{kd: [0, 0, 0], transmission: [{t}, {t}, {t}]}}
objects:
  - {{primitive: plane, size: [4, 4], center: [0, 0, 0], material: floor}}
  - {{primitive: box, size: [0.4, 0.02, 0.4], center: [0.5, 1.5, 0], material: occ}}
"""


def test_hard_shadow_and_tinted_shadow(tmp_path):
    """Light 3 above the floor, an occluder at height 1.5 centred at x = 0.5: its shadow
    is centred at x = 1 on the floor; pixel column 24 (centre x = 8 / 8.25) is inside."""
    film, _ = _trace(tmp_path, SHADOW.format(sh="false", t=0))
    assert film.rgb[16, 16, 0] == pytest.approx(1.0, rel=1e-4)     # kd I / r^2 = 9 / 9
    unshadowed = film.rgb[16, 24, 0]
    x = 8 / 8.25
    r2 = x * x + 9
    assert unshadowed == pytest.approx(9 / r2 * 3 / math.sqrt(r2), rel=1e-5)
    film, _ = _trace(tmp_path, SHADOW.format(sh="true", t=0))
    assert film.rgb[16, 16, 0] == pytest.approx(1.0, rel=1e-4)     # centre still lit
    assert film.rgb[16, 24, 0] == 0.0                              # hard shadow
    # a transmissive occluder tints by its transmission once per surface crossed
    # (into and out of the thin box): 0.5 * 0.5
    film, _ = _trace(tmp_path, SHADOW.format(sh="true", t=0.5))
    assert film.rgb[16, 24, 0] == pytest.approx(0.25 * unshadowed, rel=1e-6)


@pytest.mark.parametrize("accel", ["bvh-median", "kdtree", "none"])
def test_every_accel_renders_the_same_image(tmp_path, accel):
    scene = load(tmp_path, LOCAL.format(w=48, h=36, cam="perspective", camopt="fov: 45"),
                 mode="whitted", shadows=True)
    ref = cgrender.render(scene, backend="trace", aovs=("depth",))
    other = cgrender.render(load(tmp_path, LOCAL.format(w=48, h=36, cam="perspective", camopt="fov: 45"),
                                 mode="whitted", shadows=True, accel=accel),
                            backend="trace", aovs=("depth",))
    np.testing.assert_array_equal(ref.rgb, other.rgb)
    np.testing.assert_array_equal(ref.aovs["Z"], other.aovs["Z"])


def test_same_image_for_any_thread_count(tmp_path):
    scene = load(tmp_path, LOCAL.format(w=40, h=30, cam="perspective", camopt="fov: 45"), spp=4,
                 mode="whitted", shadows=True)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = cgrender.render(scene, backend="trace").rgb
        numba.set_num_threads(old)
        b = cgrender.render(scene, backend="trace").rgb
    finally:
        numba.set_num_threads(old)
    np.testing.assert_array_equal(a, b)


def test_features_a_scene_does_not_use_are_not_compiled_and_change_nothing(tmp_path,
                                                                          monkeypatch):
    """A scene with no area light and no reflecting or transmitting material traces with
    TraceScene.area_lights and optics None (their code is left out of the kernel); the
    kernel with both given (what other scenes compile) renders the very same colours,
    AOVs, and termination and ray counts."""
    from cgrender.backends.trace import render as R
    from cgrender.backends.trace.whitted import MODES
    from cgrender.scene.build import build_arrays
    scene = load(tmp_path, LOCAL.format(w=32, h=24, cam="perspective", camopt="fov: 45"),
                 mode="whitted", shadows=True)
    arrays = build_arrays(scene)
    mats = arrays.materials
    assert R.area_lights_or_none(arrays.lights) is None
    assert R.optics_or_none(mats, MODES["whitted"]) is None
    first = (np.arange(mats.kd.shape[0]) == 0)[:, None]     # one material of them
    mirror = mats._replace(reflectance=np.where(first, 0.1, mats.reflectance))
    assert R.optics_or_none(mirror, MODES["whitted"]).reflectance is mirror.reflectance
    assert R.optics_or_none(mirror, MODES["cast"]) is None
    glass = mats._replace(transmission=np.where(first, 0.5, mats.transmission))
    assert R.optics_or_none(glass, MODES["whitted"]).transmission is glass.transmission

    def run():
        stats = {}
        film = render_trace(arrays, mode="whitted", shadows=True, aovs=("depth", "normal"),
                            stats=stats)
        return film, stats
    pruned, s0 = run()
    monkeypatch.setattr(R, "area_lights_or_none", lambda lights: lights)
    monkeypatch.setattr(R, "optics_or_none", lambda m, mode: R.Optics(m.reflectance,
                                                                       m.transmission, m.ior))
    full, s1 = run()
    np.testing.assert_array_equal(pruned.rgb, full.rgb)
    for k in pruned.aovs:
        np.testing.assert_array_equal(pruned.aovs[k], full.aovs[k])
    assert s0["termination"] == s1["termination"] and s0["rays"] == s1["rays"]
    assert s0["termination"]["diffuse"] > 0
