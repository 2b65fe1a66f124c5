"""Emission (ke), alpha cut-outs and area lights as geometry, checked on analytic pixels
of tiny images in both backends."""
from __future__ import annotations

import math

import numpy as np
import pytest

import cgrender
from cgrender.film import image_io

# An orthographic camera looking straight down (-y): image right = +x, image down = +z.
TOP = ("camera: {{type: orthographic, position: [{cx}, {cy}, 0], look_at: [{cx}, 0, 0], "
       "up: [0, 0, -1], height: {h}}}\n")


def render(tmp_path, text, backend, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return cgrender.render(cgrender.load_scene(p), backend=backend).rgb


@pytest.mark.parametrize("backend", ["raster", "trace"])
def test_emissive_quad_pixel_is_ke(tmp_path, backend):
    text = ("render: {width: 16, height: 16, background: [0, 0, 0], mode: cast, "
            "shading: phong}\n" + TOP.format(cx=0, cy=5, h=2.0) +
            "lights: [{type: ambient, intensity: [1, 1, 1]}]\n"
            "materials:\n  lamp: {ka: [0, 0, 0], kd: [0, 0, 0], ks: [0, 0, 0], "
            "ke: [0.3, 0.6, 0.9]}\n"
            "objects:\n  - {primitive: plane, size: [20, 20], material: lamp}\n")
    rgb = render(tmp_path, text, backend)
    np.testing.assert_allclose(rgb.reshape(-1, 3), np.tile([0.3, 0.6, 0.9], (256, 1)),
                               atol=1e-5)


def write_cutout(tmp_path):
    """A 2 x 2 quad at y = 1 (x, z in [-1, 1], u = (x + 1) / 2) whose map_d is white for
    u < 1/2 and black beyond: the half x > 0 is cut away."""
    img = np.zeros((4, 16, 3))
    img[:, :8] = 1.0
    image_io.write_png(tmp_path / "a.png", img)
    (tmp_path / "q.mtl").write_text("newmtl cut\nKa 0 0 0\nKd 1 0 0\nKs 0 0 0\n"
                                    "map_d a.png\n")
    (tmp_path / "q.obj").write_text(
        "mtllib q.mtl\nv -1 1 -1\nv 1 1 -1\nv 1 1 1\nv -1 1 1\n"
        "vt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nusemtl cut\nf 1/1 4/4 3/3\nf 1/1 3/3 2/2\n")


CUT_SCENE = (
    "render: {width: 16, height: 16, background: [0.2, 0.2, 0.2], mode: cast, "
    "shading: phong}\n" + TOP.format(cx=1, cy=5, h=4.0) +
    "lights: [{type: directional, direction: [1, -1, 0], intensity: [1, 1, 1]}]\n"
    "materials:\n  floor: {ka: [0, 0, 0], kd: [0.5, 0.5, 0.5], ks: [0, 0, 0]}\n"
    "objects:\n  - {mesh: q.obj}\n")
FLOOR = "  - {primitive: plane, size: [20, 20], material: floor}\n"


def column_x(j):
    """World x of pixel column j (16 columns over x in [-1, 3])."""
    return -1.0 + 0.25 * (j + 0.5)


@pytest.mark.parametrize("backend", ["raster", "trace"])
def test_cutout_shows_what_is_behind(tmp_path, backend):
    write_cutout(tmp_path)
    rgb = render(tmp_path, CUT_SCENE, backend)
    lit = math.sqrt(0.5)           # kd (1, 0, 0) x cos 45 degrees
    for j in range(16):
        x = column_x(j)
        want = [lit, 0, 0] if x < 0 else [0.2, 0.2, 0.2]
        # rows 4..11 are z in [-1, 1], on the quad
        np.testing.assert_allclose(rgb[4:12, j], np.tile(want, (8, 1)), atol=1e-4,
                                   err_msg=f"column {j} (x = {x})")


def test_cutout_shadow_only_from_the_kept_half(tmp_path):
    write_cutout(tmp_path)
    rgb = render(tmp_path, CUT_SCENE + FLOOR, "trace")
    floor_lit = 0.5 * math.sqrt(0.5)
    for j in range(16):
        x = column_x(j)
        if x < 0:
            want = [math.sqrt(0.5), 0, 0]     # the kept half of the quad
        elif x < 1:
            want = [0, 0, 0]                  # floor seen through the hole, shadowed by
        else:                                 # the kept half (light along +x, -y)
            want = [floor_lit] * 3            # the cut half casts no shadow
        np.testing.assert_allclose(rgb[4:12, j], np.tile(want, (8, 1)), atol=1e-4,
                                   err_msg=f"column {j} (x = {x})")


def test_raster_cutout_over_floor(tmp_path):
    write_cutout(tmp_path)
    rgb = render(tmp_path, CUT_SCENE + FLOOR, "raster")
    floor_lit = 0.5 * math.sqrt(0.5)          # the rasterizer has no shadows
    for j in range(4, 8):
        np.testing.assert_allclose(rgb[4:12, j], np.tile([floor_lit] * 3, (8, 1)),
                                   atol=1e-4)


AREA = ("  - {type: area, position: [0, 2, 0], u: [2, 0, 0], v: [0, 0, 2], "
        "intensity: [2, 1, 0.5]}\n")


@pytest.mark.parametrize("backend", ["raster", "trace"])
def test_camera_ray_sees_area_light_radiance(tmp_path, backend):
    # looking up at the light's emitting side: radiance I / area = I / 4
    text = ("render: {width: 8, height: 8, background: [0, 0, 0], mode: cast}\n"
            "camera: {type: orthographic, position: [0, 0.5, 0], look_at: [0, 3, 0], "
            "up: [0, 0, 1], height: 1.0}\n"
            "lights:\n" + AREA +
            "materials:\n  m: {kd: [0.5, 0.5, 0.5]}\n"
            "objects:\n  - {primitive: plane, size: [20, 20], material: m}\n")
    rgb = render(tmp_path, text, backend)
    np.testing.assert_allclose(rgb.reshape(-1, 3), np.tile([0.5, 0.25, 0.125], (64, 1)),
                               atol=1e-6)


@pytest.mark.parametrize("backend", ["raster", "trace"])
def test_area_light_seen_from_behind_is_not_geometry(tmp_path, backend):
    text = ("render: {width: 4, height: 4, background: [0.1, 0.2, 0.3], mode: cast}\n"
            "camera: {type: orthographic, position: [0, 5, 0], look_at: [0, 0, 0], "
            "up: [0, 0, -1], height: 1.0}\n"
            "lights:\n" + AREA +
            "materials:\n  m: {kd: [0.5, 0.5, 0.5]}\n"
            "objects:\n  - {primitive: sphere, radius: 0.1, center: [50, 0, 0], material: m}\n")
    rgb = render(tmp_path, text, backend)
    np.testing.assert_allclose(rgb.reshape(-1, 3), np.tile([0.1, 0.2, 0.3], (16, 1)),
                               atol=1e-6)


def test_mirror_reflects_area_light(tmp_path):
    # camera between a black mirror floor and the light, looking down: the mirror ray
    # goes up into the light's emitting side; the shadow rays do not count the light
    text = ("render: {width: 8, height: 8, background: [0, 0, 0], mode: whitted}\n"
            "camera: {type: orthographic, position: [0, 1, 0], look_at: [0, 0, 0], "
            "up: [0, 0, -1], height: 1.0}\n"
            "lights:\n" + AREA +
            "materials:\n  mirror: {ka: [0, 0, 0], kd: [0, 0, 0], ks: [0, 0, 0], "
            "reflectance: [0.5, 0.5, 0.5]}\n"
            "objects:\n  - {primitive: plane, size: [20, 20], material: mirror}\n")
    rgb = render(tmp_path, text, "trace")
    np.testing.assert_allclose(rgb.reshape(-1, 3),
                               np.tile([0.25, 0.125, 0.0625], (64, 1)), atol=1e-6)


def test_normal_map_scale_multiplies_tangent_xy():
    from cgrender.textures import bump as B
    from cgrender.textures.atlas import TextureAtlas
    from cgrender.textures.surface import surface_normal
    n, dpdu, dpdv = (0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    texel = (0.75, 0.5, 1.0)                       # tangent-space (0.5, 0, 1)
    for scale, want in [(1.0, (0.5, 0.0, 1.0)), (2.0, (1.0, 0.0, 1.0)), (0.0, (0, 0, 1.0))]:
        want = np.array(want) / np.linalg.norm(want)
        # the scale float32, as the material arrays hold it (1, 2, 0 are exact)
        np.testing.assert_allclose(B.normal_map_normal(*n, *dpdu, *dpdv, *texel, np.float32(scale)),
                                   want, atol=1e-12)
    a = TextureAtlas()
    a.add_image(("t", 0), np.tile(np.array(texel), (4, 4, 1)), "repeat", "nearest")
    tex = a.finish([-1], [-1], [-1], [0.0], [0], normal_scale=[2.0])
    got = surface_normal(tex, 0, *n, *dpdu, *dpdv, 0.3, 0.3, 0.0, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(got, np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0), atol=1e-6)


def test_hand_built_tables_get_neutral_values():
    from cgrender.scene.arrays import Materials, complete_materials, complete_textures
    z = np.zeros((2, 3), np.float32)
    m = complete_materials(Materials(ka=z, kd=z, ks=z, shininess=np.ones(2, np.float32),
                                     reflectance=z, transmission=z,
                                     ior=np.ones(2, np.float32)))
    assert m.ke.shape == (2, 3) and not m.ke.any()
    assert (m.alpha == 1).all() and (m.alpha_cutoff == 0).all()
    t = complete_textures(None, 2)
    assert (t.mat_ke == -1).all() and (t.mat_alpha == -1).all()
    assert (t.mat_normal_scale == 1).all()
