"""Area lights: the loader, the emitter model, the light sampler, and soft shadows that
match a quadrature of the visibility integral."""
from __future__ import annotations

import numpy as np
import pytest

import cgrender
from cgrender.backends.trace.rays import light_sample, permute
from cgrender.errors import SceneError
from cgrender.scene.arrays import LIGHT_AREA, Lights
from cgrender.scene.build import build_arrays
from cgrender.shading.lights import light_incidence

H = 2.0          # light height
HB = 1.0         # blocker height (a thin slab over x < 0)
HALF = 0.5       # light half width (a 1 x 1 square)
I = 10.0
KD = 0.5

# the camera sits under the slab, looking straight down at one floor point
SCENE = """
render: {{width: 1, height: 1, background: [0, 0, 0], spp: {spp}, mode: cast, shading: phong}}
camera: {{type: orthographic, position: [{x}, 0.5, {z}], look_at: [{x}, 0, {z}], up: [0, 0, -1],
         height: 1.0e-4}}
lights:
  - {{type: area, position: [0, {H}, 0], u: [1, 0, 0], v: [0, 0, 1], intensity: [{I}, {I}, {I}]}}
materials:
  floor: {{ka: [0, 0, 0], kd: [{KD}, {KD}, {KD}], ks: [0, 0, 0]}}
objects:
  - {{primitive: plane, size: [20, 20], material: floor}}
{blocker}
"""
BLOCKER = ("  - {primitive: box, size: [4, 0.02, 4], center: [-2, 1.0, 0], "
           "material: floor}")


def render_point(tmp_path, x, z=0.0, spp=1024, blocker=True, backend="trace"):
    p = tmp_path / "area.yaml"
    p.write_text(SCENE.format(x=x, z=z, spp=spp, H=H, I=I, KD=KD,
                              blocker=BLOCKER if blocker else ""))
    film = cgrender.render(cgrender.load_scene(p), backend=backend)
    return float(film.rgb[0, 0, 0])


def quadrature(x, z=0.0, blocker=True, n=400):
    """KD x the mean over the light square of I cos_e cos_s / r^2 x visibility, for the
    floor point (x, 0, z) (midpoint rule, n x n)."""
    c = (np.arange(n) + 0.5) / n * 2 * HALF - HALF
    lx, lz = np.meshgrid(c, c, indexing="ij")
    dx, dy, dz = lx - x, H, lz - z
    r2 = dx * dx + dy * dy + dz * dz
    cos = dy / np.sqrt(r2)                   # at the light (normal -y) and at the floor (+y)
    f = I * cos * cos / r2
    if blocker:
        # the slab occupies x < 0 for heights HB -+ 0.01: blocked if the segment is at
        # x < 0 at either height (the segment is straight, x is monotone along it)
        xb = np.minimum(x + dx * (HB - 0.01) / H, x + dx * (HB + 0.01) / H)
        f = np.where(xb < 0.0, 0.0, f)
    return KD * f.mean()


# ------------------------------------------------------------------ the model

def test_area_light_loads_with_its_normal(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(SCENE.format(x=0, z=0, spp=1, H=H, I=I, KD=KD, blocker=""))
    a = build_arrays(cgrender.load_scene(p))
    assert a.lights.kind[0] == LIGHT_AREA
    np.testing.assert_allclose(a.lights.direction[0], [0, -1, 0])      # u x v, unit
    np.testing.assert_allclose(a.lights.u[0], [1, 0, 0])
    np.testing.assert_allclose(a.lights.v[0], [0, 0, 1])


@pytest.mark.parametrize("light, message", [
    ("{type: area, position: [0, 1, 0], u: [1, 0, 0]}", "missing required key 'v'"),
    ("{type: area, position: [0, 1, 0], u: [1, 0, 0], v: [2, 0, 0]}", "not parallel"),
    ("{type: area, position: [0, 1, 0], u: [0, 0, 0], v: [0, 0, 1]}", "not parallel"),
    ("{type: point, position: [0, 1, 0], u: [1, 0, 0]}", "'u' is only for area lights"),
])
def test_bad_area_lights_are_scene_errors(tmp_path, light, message):
    p = tmp_path / "s.yaml"
    p.write_text("camera: {position: [0, 0, 5], look_at: [0, 0, 0]}\n"
                 f"lights:\n  - {light}\nobjects: []\n")
    with pytest.raises(SceneError, match=message):
        cgrender.load_scene(p)


def test_emitter_is_one_sided_lambertian():
    kind = np.array([LIGHT_AREA], np.int8)
    # float32, as the scene's Lights bundle (scene/arrays.py) holds them: the variant the
    # renderers compile
    pos = np.array([[0.0, 2.0, 0.0]], np.float32)
    normal = np.array([[0.0, -1.0, 0.0]], np.float32)
    inten = np.array([[4.0, 4.0, 4.0]], np.float32)
    # straight below: E = I / r^2
    lx, ly, lz, dist, er, _, _ = light_incidence(Lights(kind, pos, normal, inten, pos * 0, pos * 0), 0, 0.0, 0.0, 0.0)
    assert (lx, ly, lz, dist) == (0.0, 1.0, 0.0, 2.0) and er == pytest.approx(1.0)
    # 60 degrees off the emitter's normal: E = I cos(60) / r^2
    p = np.array([0.0, 2.0, 0.0]) - 3.0 * np.array([np.sin(np.pi / 3), np.cos(np.pi / 3), 0])
    er = light_incidence(Lights(kind, pos, normal, inten, pos * 0, pos * 0), 0, *p)[4]
    assert er == pytest.approx(4.0 * 0.5 / 9.0)
    # behind the emitter: dark
    assert light_incidence(Lights(kind, pos, normal, inten, pos * 0, pos * 0), 0, 0.0, 3.0, 0.0)[4] == 0.0


def test_light_strata_are_a_permutation_per_pixel():
    for n in (1, 2, 5, 16, 63, 64, 100):
        for key in (np.uint64(0), np.uint64(1), np.uint64(0xDEADBEEF12345)):
            assert sorted(permute(i, n, key) for i in range(n)) == list(range(n))
    spp, cols = 64, 8
    for x, y in [(0, 0), (5, 3)]:
        cells = set()
        for s in range(spp):
            a, b = light_sample(x, y, s, spp, 7, 16, 1)
            assert 0.0 <= a < 1.0 and 0.0 <= b < 1.0
            cells.add((int(a * cols), int(b * cols)))
        assert len(cells) == spp                   # every light stratum once
    # and not the pixel's own stratum order (the pairing is shuffled)
    order = [int(light_sample(3, 4, s, spp, 0, 16, 1)[0] * cols) for s in range(spp)]
    assert order != [s % cols for s in range(spp)]
    assert light_sample(3, 4, 0, 1, 0, 16, 1) == (0.5, 0.5)       # spp 1: the centre


# ------------------------------------------------------------------ soft shadows

def test_unoccluded_irradiance_matches_quadrature(tmp_path):
    for x, z in [(0.0, 0.0), (1.5, 0.5)]:
        got = render_point(tmp_path, x, z, blocker=False)
        assert got == pytest.approx(quadrature(x, z, blocker=False), rel=2e-3)


def test_penumbra_matches_the_visibility_integral(tmp_path):
    """Across the shadow edge of a slab halfway up, the traced value follows the
    quadrature of the visible part of the light: umbra, a graded penumbra, full light."""
    xs = [-0.8, -0.4, -0.1, 0.1, 0.4, 0.8]
    got = np.array([render_point(tmp_path, x) for x in xs])
    want = np.array([quadrature(x) for x in xs])
    np.testing.assert_allclose(got, want, rtol=0.03, atol=2e-3 * want.max())
    assert got[0] == 0.0                                            # umbra
    assert np.all(np.diff(got[:5]) > 0)      # graded (past x = 0.5 the light is fully seen)
    assert 0.2 * want[-1] < got[2] < 0.8 * want[-1]                  # a real penumbra
    # a point light at the centre (spp 1 samples the centre) casts a hard shadow instead
    hard = np.array([render_point(tmp_path, x, spp=1) for x in xs])
    assert hard[2] == 0.0 and hard[3] > 0.9 * got[3]


def test_rasterizer_lights_with_the_centre(tmp_path):
    """The rasterizer (no shadows) treats the area light as a point light at its centre
    with the emitter's cosine: the floor value at (x, 0, 0) is KD I cos^2 / r^2."""
    for x in (0.0, 1.0):
        r2 = x * x + H * H
        cos = H / np.sqrt(r2)
        got = render_point(tmp_path, x, blocker=False, backend="raster")
        assert got == pytest.approx(KD * I * cos * cos / r2, rel=1e-4)
