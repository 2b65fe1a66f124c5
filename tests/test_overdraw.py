"""The rasterizer's overdraw AOV: triangle fragments per pixel (the mean over a pixel's
samples of how many triangles covered each one, before the cut-out and depth tests)."""
from __future__ import annotations

import numpy as np
import pytest
import raster_helpers as H

import cgrender
from cgrender.backends.raster.pipeline import render_raster
from cgrender.errors import CgrenderError

W = 16


def two_quads():
    """Orthographic 16 x 16 view, one world unit per pixel (x, y in [-8, 8]): quad A
    covers pixel columns 2..9, quad B columns 6..13 (rows 3..12 both), B in front."""
    cam = H.camera(W, W, position=(0, 0, 5), look_at=(0, 0, 0), type="orthographic",
                   ortho_height=float(W), near=0.5, far=20.0)
    pa, ia = H.quad((-6, -5, 0), (2, -5, 0), (2, 5, 0), (-6, 5, 0))
    pb, ib = H.quad((-2, -5, 1), (6, -5, 1), (6, 5, 1), (-2, 5, 1))
    pos = np.concatenate([pa, pb])
    idx = np.concatenate([ia, ib + len(pa)])
    lts = H.lights({"type": "ambient", "intensity": (1.0, 1.0, 1.0)})
    return H.scene(H.mesh(pos, idx), cam, H.materials({}), lts)


def expected_two_quads():
    want = np.zeros((W, W), np.float32)
    want[3:13, 2:10] += 1.0
    want[3:13, 6:14] += 1.0
    return want


@pytest.mark.parametrize("ssaa", [1, 2])
def test_two_overlapping_quads_give_two_in_the_overlap(ssaa):
    film = render_raster(two_quads(), ssaa=ssaa, aovs=("overdraw",))
    od = film.aovs["overdraw"]
    assert od.shape == (W, W) and od.dtype == np.float32
    # each quad is two triangles sharing a diagonal: the fill rule counts its samples once
    np.testing.assert_array_equal(od, expected_two_quads())
    # the nearer quad hides the farther one, but both of its fragments were drawn
    assert od[8, 7] == 2.0


def test_overdraw_is_independent_of_draw_order_and_visibility():
    arrays = two_quads()
    want = expected_two_quads()
    for vis in ("zbuffer", "painter"):
        np.testing.assert_array_equal(
            render_raster(arrays, visibility=vis, aovs=("overdraw",)).aovs["overdraw"], want)


def test_half_covered_pixel_under_supersampling():
    # a quad edge through the middle of pixel column 5: half its samples are covered
    cam = H.camera(W, W, position=(0, 0, 5), look_at=(0, 0, 0), type="orthographic",
                   ortho_height=float(W), near=0.5, far=20.0)
    pos, idx = H.quad((-2.5, -20, 0), (30, -20, 0), (30, 20, 0), (-2.5, 20, 0))
    arrays = H.scene(H.mesh(pos, idx), cam, H.materials({}), H.lights())
    od = render_raster(arrays, ssaa=4, aovs=("overdraw",)).aovs["overdraw"]
    np.testing.assert_array_equal(od[:, 5], 0.5)
    np.testing.assert_array_equal(od[:, :5], 0.0)
    np.testing.assert_array_equal(od[:, 6:], 1.0)


def test_closed_sphere_is_drawn_twice_without_culling_and_once_with_it():
    pos, idx, nrm = H.uv_sphere(1.0, nlon=24, nlat=12, axis="y")
    cam = H.camera(32, 32, position=(0, 0, 4), look_at=(0, 0, 0), fov=40.0)
    arrays = H.scene(H.mesh(pos, idx, nrm), cam)
    both = render_raster(arrays, cull="none", aovs=("overdraw", "depth"))
    front = render_raster(arrays, cull="back", aovs=("overdraw",))
    inside = np.isfinite(both.aovs["Z"])
    assert inside.sum() > 100
    # a ray through a convex closed mesh crosses its surface twice: once in, once out
    np.testing.assert_array_equal(both.aovs["overdraw"][inside], 2.0)
    np.testing.assert_array_equal(front.aovs["overdraw"][inside], 1.0)
    np.testing.assert_array_equal(both.aovs["overdraw"][~inside], 0.0)
    # the colour does not depend on whether overdraw is counted
    np.testing.assert_array_equal(both.rgb, render_raster(arrays, cull="none").rgb)


def test_overdraw_is_a_raster_only_aov(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("render: {width: 8, height: 8}\ncamera: {position: [0, 0, 3]}\n"
                    "objects:\n  - {primitive: sphere}\n")
    scene = cgrender.load_scene(path)
    with pytest.raises(CgrenderError, match="raster backend only"):
        cgrender.render(scene, backend="trace", aovs=("overdraw",))
    film = cgrender.render(scene, backend="raster", aovs=("overdraw",))
    assert film.aovs["overdraw"].max() >= 1.0
    assert "overdraw" in film.channels()


def test_cli_raster_heatmap_maps_overdraw(tmp_path):
    """`cgrender raster --heatmap` writes the overdraw AOV as a heat map: the doubly
    covered columns brighter than the singly covered ones, the background near black."""
    from click.testing import CliRunner

    from cgrender.cli import main
    from cgrender.film import image_io

    scene = tmp_path / "quads.yaml"
    scene.write_text(
        "render: {width: 16, height: 16, background: [0, 0, 0]}\n"
        "camera: {type: orthographic, position: [0, 5, 0], look_at: [0, 0, 0], up: [0, 0, -1],"
        " height: 16, near: 0.5, far: 20}\n"
        "lights: [{type: ambient, intensity: [1, 1, 1]}]\n"
        "objects:\n"      # seen from above: x in [-6, 2] and [-2, 6], z in [-5, 5]
        "  - {primitive: plane, size: [8, 10], center: [-2, 0, 0]}\n"
        "  - {primitive: plane, size: [8, 10], center: [2, 1, 0]}\n")
    heat = tmp_path / "heat.png"
    r = CliRunner().invoke(main, ["raster", str(scene), "-o", str(tmp_path / "img.png"),
                                  "--heatmap", str(heat), "-q"])
    assert r.exit_code == 0, r.output
    lum = image_io.read_image(heat).rgb.sum(axis=2)
    assert lum.shape == (16, 16)
    assert lum[8, 7] > lum[8, 3] > lum[0, 0] + 0.05     # overlap > single > background
    r = CliRunner().invoke(main, ["raster", str(scene), "-o", str(tmp_path / "img.png"),
                                  "--heatmap", str(tmp_path / "h.jpg"), "-q"])
    assert r.exit_code == 2
