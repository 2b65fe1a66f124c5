"""Tests for cgrender.film.film: buffers, channel layout, saving, resolve kernels."""
from __future__ import annotations

import numpy as np
import pytest

from cgrender.errors import CgrenderError
from cgrender.film import image_io
from cgrender.film.film import (
    AOV_NAMES,
    Film,
    box_resolve,
    box_resolve_parallel,
    resolve_front,
    resolve_front_parallel,
)


def test_defaults_without_aovs():
    film = Film(4, 3)
    assert (film.width, film.height) == (4, 3)
    assert film.rgb.shape == (3, 4, 3) and film.rgb.dtype == np.float32
    assert not film.rgb.any()
    assert film.aovs == {}
    assert list(film.channels()) == ["R", "G", "B"]


def test_defaults_with_all_aovs():
    film = Film(5, 2, aovs=AOV_NAMES)
    assert list(film.aovs) == ["Z", "N", "albedo", "cost", "overdraw"]
    assert film.aovs["cost"].shape == (2, 5) and not film.aovs["cost"].any()
    assert film.aovs["Z"].shape == (2, 5) and film.aovs["Z"].dtype == np.float32
    assert np.isposinf(film.aovs["Z"]).all()
    assert film.aovs["N"].shape == (2, 5, 3) and film.aovs["N"].dtype == np.float32
    assert not film.aovs["N"].any()
    assert film.aovs["albedo"].shape == (2, 5, 3) and not film.aovs["albedo"].any()
    assert film.aovs["overdraw"].shape == (2, 5) and not film.aovs["overdraw"].any()


def test_only_requested_aovs_and_fixed_order():
    assert list(Film(2, 2, aovs=["normal"]).aovs) == ["N"]
    assert list(Film(2, 2, aovs=("albedo", "depth")).aovs) == ["Z", "albedo"]
    assert list(Film(2, 2, aovs="depth").aovs) == ["Z"]


@pytest.mark.parametrize("aovs", [("Z",), ("depth", "motion"), ("normals",)])
def test_unknown_aov_is_a_user_error(aovs):
    with pytest.raises(CgrenderError, match="unknown AOV.*depth, normal, albedo"):
        Film(2, 2, aovs=aovs)


@pytest.mark.parametrize("w,h", [(0, 2), (2, -1), (2.5, 2), (True, 2)])
def test_bad_size(w, h):
    with pytest.raises(CgrenderError, match="positive integer"):
        Film(w, h)


def test_channels_layout_and_views():
    film = Film(3, 2, aovs=("depth", "normal", "albedo"))
    ch = film.channels()
    assert list(ch) == ["R", "G", "B", "Z", "N.X", "N.Y", "N.Z",
                        "albedo.R", "albedo.G", "albedo.B"]
    assert all(a.shape == (2, 3) and a.dtype == np.float32 for a in ch.values())
    film.rgb[1, 2] = (0.1, 0.2, 0.3)
    film.aovs["N"][0, 1] = (0.0, 1.0, 0.0)
    film.aovs["albedo"][0, 0] = (0.7, 0.8, 0.9)
    ch = film.channels()
    assert (ch["R"][1, 2], ch["G"][1, 2], ch["B"][1, 2]) == pytest.approx((0.1, 0.2, 0.3))
    assert (ch["N.X"][0, 1], ch["N.Y"][0, 1], ch["N.Z"][0, 1]) == (0.0, 1.0, 0.0)
    assert ch["albedo.B"][0, 0] == pytest.approx(0.9)
    assert np.shares_memory(ch["Z"], film.aovs["Z"])


def _filled_film():
    film = Film(4, 3, aovs=AOV_NAMES)
    rng = np.random.default_rng(5)
    film.rgb[:] = rng.random(film.rgb.shape, dtype=np.float32) * 1.5
    film.aovs["Z"][1:, :] = rng.random((2, 4), dtype=np.float32) * 10   # row 0 background
    film.aovs["N"][1:, :, 2] = 1.0
    film.aovs["albedo"][:] = 0.5
    return film


def test_save_exr_round_trip(tmp_path):
    film = _filled_film()
    film.save(tmp_path / "out" / "f.exr")
    image = image_io.read_image(tmp_path / "out" / "f.exr")
    assert set(image.channels) == set(film.channels())
    for name, array in film.channels().items():
        assert np.array_equal(image.channels[name], array), name
    assert np.isposinf(image.channels["Z"][0]).all()
    assert np.array_equal(image.rgb, film.rgb)


@pytest.mark.parametrize("bits", [8, 16])
def test_save_png_is_colour_only(tmp_path, bits):
    film = _filled_film()
    film.save(tmp_path / "f.png", bit_depth=bits)
    image = image_io.read_image(tmp_path / "f.png")
    assert image.channels == {} and image.encoding == "srgb"
    codes = np.round(image.rgb.astype(np.float64) * ((1 << bits) - 1))
    assert np.array_equal(codes, image_io.quantize(film.rgb, bits))
    assert codes[film.rgb >= 1.0].min() == (1 << bits) - 1      # clipped


def test_save_unsupported_suffix(tmp_path):
    with pytest.raises(CgrenderError, match=r"\.png, \.exr"):
        Film(2, 2).save(tmp_path / "f.jpg")


# ---------------------------------------------------------------------------- box_resolve

@pytest.mark.parametrize("n", [1, 2, 3])
def test_box_resolve_matches_numpy(n):
    rng = np.random.default_rng(n)
    h, w = 4, 5
    samples = rng.random((h * n, w * n, 3), dtype=np.float32)
    expected = samples.astype(np.float64).reshape(h, n, w, n, 3).mean(axis=(1, 3))
    got = box_resolve(samples, n)
    assert got.shape == (h, w, 3) and got.dtype == np.float32
    assert np.allclose(got, expected, rtol=0, atol=1e-7)
    assert np.array_equal(box_resolve_parallel(samples, n), got)
    assert np.array_equal(box_resolve.py_func(samples, n), got)


def test_box_resolve_hand_computed():
    samples = np.zeros((2, 4, 3), np.float32)
    samples[:, :2, 0] = [[1, 2], [3, 4]]       # pixel 0: mean 2.5
    samples[0, 2, 1] = 4.0                     # pixel 1: one hot sample of four -> 1.0
    got = box_resolve(samples, 2)
    assert got.tolist() == [[[2.5, 0.0, 0.0], [0.0, 1.0, 0.0]]]
    assert box_resolve(samples, 1).tolist() == samples.tolist()


# ---------------------------------------------------------------------------- resolve_front

def test_resolve_front_picks_nearest_sample():
    inf = np.inf
    z = np.array([[inf, 3.0, inf, inf],
                  [2.0, 2.0, inf, inf]], np.float32)
    nrm = np.zeros((2, 4, 3), np.float32)
    nrm[0, 1] = (1, 0, 0)
    nrm[1, 0] = (0, 1, 0)                      # first of the tie at depth 2
    nrm[1, 1] = (0, 0, 1)
    nrm[0, 2] = (5, 5, 5)                      # a background sample: never chosen
    zr, nr = resolve_front(z, nrm, 2)
    assert zr.tolist() == [[2.0, inf]]
    assert nr.tolist() == [[[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]]
    zp, np_ = resolve_front_parallel(z, nrm, 2)
    assert np.array_equal(zp, zr) and np.array_equal(np_, nr)


def test_resolve_front_ignores_nan_and_matches_brute_force():
    rng = np.random.default_rng(9)
    n, h, w = 3, 4, 5
    z = rng.random((h * n, w * n)).astype(np.float32)
    z[rng.random(z.shape) < 0.3] = np.inf
    z[0, 0] = np.nan
    attr = rng.random((h * n, w * n, 3), dtype=np.float32)
    zr, ar = resolve_front(z, attr, n)
    for y in range(h):
        for x in range(w):
            block = z[y * n:(y + 1) * n, x * n:(x + 1) * n]
            finite = np.where(np.isnan(block), np.inf, block)
            j, i = np.unravel_index(np.argmin(finite), block.shape)
            assert zr[y, x] == finite[j, i]
            expect = attr[y * n + j, x * n + i] if np.isfinite(finite[j, i]) else 0.0
            assert np.array_equal(ar[y, x], np.broadcast_to(expect, (3,)))
