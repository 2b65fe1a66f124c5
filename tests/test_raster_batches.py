"""The fragment stage's batches of lanes (backends/raster/fragment.py) give the image of
its per-sample path to the last bit: Phong at one sample per pixel is shaded both ways
(render_raster's ``batches``: fragment.shade_rows_batched against shade_rows) and every
output compared exactly, on scenes that reach each branch of the batch code: every light
kind, clipped, swapped and back-facing triangles, vertices without a normal, materials
alternating from triangle to triangle (a batch holds one material), no specular or a
non-integral exponent, emission, orthographic views, kd textures under every filter and
checkers, long runs of one triangle (vectorised gathering) and runs of one or two pixels
(gathered pixel by pixel).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import raster_helpers as H

import cgrender
from cgrender.backends.raster.pipeline import render_raster
from cgrender.scene.build import build_arrays

ROOT = Path(__file__).resolve().parents[1]
AOVS = ("depth", "normal", "albedo")


def _same_both_ways(arrays, **kw):
    a = render_raster(arrays, shading="phong", aovs=AOVS, batches=True, **kw)
    b = render_raster(arrays, shading="phong", aovs=AOVS, batches=False, **kw)
    covered = np.isfinite(b.aovs["Z"]).mean()
    assert 0.05 < covered, "the scene should cover part of the frame"
    np.testing.assert_array_equal(a.rgb, b.rgb)
    for key in ("Z", "N", "albedo"):
        np.testing.assert_array_equal(a.aovs[key], b.aovs[key])
    return a


def _hand_scene(cam):
    """A floor that runs behind the camera (clipped at the near plane), a coarse and a
    fine sphere (long and short runs; the fine one alternates two materials from
    triangle to triangle, the coarse one has vertices without a normal), and a wall
    seen from behind."""
    fp, ff = H.quad((-20, -1, 20), (20, -1, 20), (20, -1, -20), (-20, -1, -20))
    fn = np.tile([0.0, 1.0, 0.0], (4, 1))
    sp, sf, sn = H.uv_sphere(0.8, (-0.9, 0.0, 0.0), 10, 6, axis="y")
    sn = sn.copy()
    sn[::3] = 0.0                               # no normal: the face normal stands in
    tp, tf, tn = H.uv_sphere(0.7, (0.9, 0.1, 0.2), 60, 30, axis="y")
    wp, wf = H.quad((-3, -1, -3), (-3, 3, -3), (3, 3, -3), (3, -1, -3))   # faces away
    wn = np.tile([0.0, 0.0, -1.0], (4, 1))
    parts = [(fp, ff, fn), (sp, sf, sn), (tp, tf, tn), (wp, wf, wn)]
    pos, idx, nrm, mid = [], [], [], []
    base = 0
    for k, (p, f, n) in enumerate(parts):
        pos.append(p)
        nrm.append(n)
        idx.append(f + base)
        base += len(p)
        m = np.full(len(f), k, np.int32)
        if k == 2:
            m[::2] = 4
        mid.append(m)
    mesh = H.mesh(np.concatenate(pos), np.concatenate(idx), np.concatenate(nrm),
                  np.concatenate(mid))
    mats = H.materials({"kd": (0.7, 0.6, 0.5), "ks": (0.3, 0.3, 0.3), "shininess": 32},
                       {"kd": (0.2, 0.5, 0.8), "ks": (0.0, 0.0, 0.0)},
                       {"kd": (0.9, 0.2, 0.2), "ks": (0.5, 0.4, 0.3), "shininess": 7.5},
                       {"kd": (0.4, 0.4, 0.4), "ke": (0.1, 0.2, 0.05), "shininess": 100},
                       {"kd": (0.1, 0.8, 0.3), "ks": (0.6, 0.6, 0.6), "shininess": 3})
    lts = H.lights({"type": "ambient", "intensity": (0.1, 0.1, 0.12)},
                   {"type": "point", "position": (1.5, 2.5, 2.0), "intensity": (8, 7, 6)},
                   {"type": "directional", "direction": (-0.3, -1.0, -0.4),
                    "intensity": (0.6, 0.6, 0.5)},
                   {"type": "area", "position": (-1.0, 2.0, 1.0), "u": (1.0, 0.0, 0.0),
                    "v": (0.0, 0.0, 1.0), "intensity": (3, 3, 3)})
    return H.scene(mesh, cam, mats, lts, background=(0.1, 0.2, 0.3))


def test_batches_match_the_per_sample_path_perspective():
    cam = H.camera(96, 64, position=(0.3, 0.4, 3.0), look_at=(0.0, -0.2, 0.0), near=0.5)
    _same_both_ways(_hand_scene(cam))


def test_batches_match_the_per_sample_path_orthographic():
    cam = H.camera(64, 48, position=(0.5, 1.0, 4.0), look_at=(0.0, 0.0, 0.0),
                   type="orthographic", ortho_height=4.0)
    _same_both_ways(_hand_scene(cam))


@pytest.mark.parametrize("filt", ["nearest", "bilinear", "trilinear", "anisotropic"])
def test_batches_match_the_per_sample_path_textured(filt):
    scene = cgrender.load_scene(ROOT / "scenes" / "texture_filtering.yaml", width=96,
                                height=48, texture_filter=filt)
    _same_both_ways(build_arrays(scene))


@pytest.mark.parametrize("name", ["textured_mesh.yaml", "soft_shadows.yaml",
                                  "cornell_box.yaml"])
def test_batches_match_the_per_sample_path_scenes(name):
    scene = cgrender.load_scene(ROOT / "scenes" / name, width=64, height=48)
    _same_both_ways(build_arrays(scene))


def test_only_big_phong_images_take_the_batched_kernel():
    """The first picture (160 x 120) must not compile the batches (issue 12's cold-start
    target); a 1080p Phong frame takes them; forced either way by ``batches``."""
    from cgrender.backends.raster.fragment import shade_rows, shade_rows_batched
    from cgrender.backends.raster.pipeline import BATCH_MIN_PIXELS, fragment_kernel
    assert 160 * 120 < BATCH_MIN_PIXELS <= 640 * 480
    assert fragment_kernel(160, 120, 1, "phong") is shade_rows
    assert fragment_kernel(1920, 1080, 1, "phong") is shade_rows_batched
    assert fragment_kernel(1920, 1080, 2, "phong") is shade_rows
    assert fragment_kernel(1920, 1080, 1, "gouraud") is shade_rows
    assert fragment_kernel(1920, 1080, 1, "phong", batches=False) is shade_rows
    assert fragment_kernel(64, 48, 1, "phong", batches=True) is shade_rows_batched
