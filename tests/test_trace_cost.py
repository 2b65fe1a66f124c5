"""The traversal-cost AOV (--aov cost): counts, hits unchanged, BVH cheaper than brute force."""
from __future__ import annotations

import numba
import numpy as np
import pytest

import cgrender
from cgrender.accel import build_accel, closest_hit, closest_hit_cost, new_scratch
from cgrender.errors import CgrenderError
from cgrender.film.heatmap import _RAMP_SRGB, heat_map
from cgrender.film.image_io import srgb_encode

SCENE = """
render: {{width: 40, height: 30, background: [0.1, 0.2, 0.3], spp: {spp}, mode: cast,
         shadows: false}}
camera: {{type: perspective, position: [0.3, 0.8, 3], look_at: [0, 0, 0], fov: 45}}
lights:
  - {{type: point, position: [2, 3, 3], intensity: [20, 20, 20]}}
materials:
  a: {{kd: [0.8, 0.3, 0.2]}}
objects:
  - {{primitive: cylinder, radius: 0.5, height: 1.0, center: [-0.3, 0, 0], segments: 64, material: a}}
  - {{primitive: box, size: [0.6, 0.6, 0.6], center: [0.6, -0.1, 0.3], material: a}}
  - {{primitive: sphere, radius: 0.3, center: [0.2, 0.5, -0.5], material: a}}
"""


def _scene(tmp_path, spp=1, **kw):
    p = tmp_path / "cost.yaml"
    p.write_text(SCENE.format(spp=spp))
    return cgrender.load_scene(p, **kw)


@numba.njit(cache=False)
def _both(accel, pos, idx, o, d):
    sc = new_scratch(accel)
    out = np.empty((o.shape[0], 6))
    same = True
    for i in range(o.shape[0]):
        r = closest_hit_cost(accel, pos, idx, o[i, 0], o[i, 1], o[i, 2], d[i, 0], d[i, 1],
                             d[i, 2], 0.0, np.inf, sc)
        q = closest_hit(accel, pos, idx, o[i, 0], o[i, 1], o[i, 2], d[i, 0], d[i, 1],
                        d[i, 2], 0.0, np.inf)
        same = same and r[0] == q[0] and r[1] == q[1] and r[2] == q[2] and r[3] == q[3]
        out[i, 0] = r[0]
        out[i, 1] = r[1]
        out[i, 2] = r[2]
        out[i, 3] = r[3]
        out[i, 4] = r[4]
        out[i, 5] = r[5]
    return out, same


@pytest.mark.parametrize("kind", ["none", "bvh", "bvh-median", "kdtree"])
def test_counted_search_returns_the_same_hits(kind):
    from cgrender.geometry.primitives import icosphere
    md = icosphere(3)
    pos = md.positions.astype(np.float32)
    idx = md.faces.astype(np.int32)
    rng = np.random.default_rng(3)
    o = rng.normal(size=(400, 3)) * 0.2 + np.array([0.0, 0.0, 3.0])
    d = rng.normal(size=(400, 3)) * 0.3 + np.array([0.0, 0.0, -1.0])
    out, same = _both(build_accel(pos, idx, kind), pos, idx, o, d)
    assert same
    hit = out[:, 0] >= 0
    assert 0.3 < hit.mean() < 1.0
    nodes, tests = out[:, 4], out[:, 5]
    assert (tests[hit] >= 1).all()
    if kind == "none":
        assert (nodes == 0).all() and (tests == idx.shape[0]).all()
    else:
        assert (nodes[hit] >= 1).all()
        assert tests.max() < idx.shape[0] / 4     # the structure prunes


def test_cost_aov_bvh_cheaper_than_brute_force(tmp_path):
    films = {}
    for accel in ("bvh", "none"):
        sc = _scene(tmp_path, accel=accel)
        films[accel] = cgrender.render(sc, backend="trace", aovs=("cost", "depth"))
    plain = cgrender.render(_scene(tmp_path, accel="bvh"), backend="trace")
    np.testing.assert_array_equal(plain.rgb, films["bvh"].rgb)   # the cost pass is extra
    arrays = cgrender.scene.build.build_arrays(_scene(tmp_path))
    n_spheres = arrays.spheres.radius.size
    assert n_spheres == 1
    from cgrender.backends.trace.render import traced_mesh
    n_tris = traced_mesh(arrays).indices.shape[0]
    brute = films["none"].aovs["cost"]
    bvh = films["bvh"].aovs["cost"]
    hit = np.isfinite(films["bvh"].aovs["Z"])
    assert 0.2 < hit.mean() < 0.9
    # brute force: every triangle and the sphere, for every ray
    np.testing.assert_array_equal(brute, np.float32(n_tris + n_spheres))
    assert (bvh[hit] >= 1).all()
    assert (bvh < brute).all()
    assert bvh.mean() < brute.mean() / 10


def test_cost_is_mean_over_samples(tmp_path):
    f1 = cgrender.render(_scene(tmp_path, accel="bvh"), backend="trace", aovs=("cost",))
    f4 = cgrender.render(_scene(tmp_path, accel="bvh", spp=4), backend="trace", aovs=("cost",))
    c1, c4 = f1.aovs["cost"], f4.aovs["cost"]
    # four samples of a pixel: their mean lies in the range of the costs around it, and
    # away from edges it is close to the centre sample's
    assert abs(c4.mean() - c1.mean()) < 0.1 * c1.mean()
    frac = np.modf(c4 * 4)[0]
    np.testing.assert_allclose(frac, 0.0, atol=1e-4)   # a sum of 4 integers over 4
    # passes over disjoint sample ranges add up to the whole (motion blur renders so)
    sc = _scene(tmp_path, accel="bvh", spp=4)
    a = cgrender.render(sc, backend="trace", aovs=("cost",), samples=(0, 1)).aovs["cost"]
    b = cgrender.render(sc, backend="trace", aovs=("cost",), samples=(1, 4)).aovs["cost"]
    np.testing.assert_allclose(a + b, c4, rtol=1e-6)


def test_cost_aov_is_trace_only(tmp_path):
    with pytest.raises(CgrenderError, match="cost AOV.*trace"):
        cgrender.render(_scene(tmp_path), backend="raster", aovs=("cost",))


def test_heat_map_ramp():
    c = np.array([[0.0, 5.0, 10.0, 20.0]])
    rgb = heat_map(c, vmax=10.0)
    enc = srgb_encode(rgb)
    np.testing.assert_allclose(enc[0, 0], _RAMP_SRGB[0], atol=1e-5)
    np.testing.assert_allclose(enc[0, 1], _RAMP_SRGB[2], atol=1e-5)
    np.testing.assert_allclose(enc[0, 2], _RAMP_SRGB[-1], atol=1e-5)
    np.testing.assert_allclose(enc[0, 3], _RAMP_SRGB[-1], atol=1e-5)   # clipped
    lum = enc[0] @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(lum[:3]) > 0)


def test_cli_heatmap(tmp_path):
    from click.testing import CliRunner

    from cgrender.cli import main
    p = tmp_path / "cost.yaml"
    p.write_text(SCENE.format(spp=1))
    out = tmp_path / "img.exr"
    hm = tmp_path / "heat.png"
    r = CliRunner().invoke(main, ["trace", str(p), "-o", str(out), "--aov", "cost",
                                  "--heatmap", str(hm), "-q"])
    assert r.exit_code == 0, r.output
    from cgrender.film import image_io
    img = image_io.read_image(out)
    assert "cost" in img.channels and img.channels["cost"].max() >= 1
    heat = image_io.read_image(hm)
    assert heat.rgb.shape == (30, 40, 3)
    assert heat.rgb.std() > 0.01
    r = CliRunner().invoke(main, ["trace", str(p), "-o", str(out), "--heatmap",
                                  str(tmp_path / "h.jpg"), "-q"])
    assert r.exit_code == 2
