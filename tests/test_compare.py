"""Tests for cgrender.film.compare: metrics with closed-form values, files, heat map."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cgrender.errors import ImageError
from cgrender.film import image_io
from cgrender.film.compare import (
    DEFAULT_THRESHOLD,
    Metrics,
    compare_arrays,
    compare_files,
    diff_image,
    within_tolerance,
)


def test_identical_images():
    a = np.random.default_rng(0).random((3, 4, 3))
    m = compare_arrays(a, a.copy())
    assert m == Metrics(psnr=math.inf, rmse=0.0, max_abs=0.0, frac_over=0.0, width=4, height=3)
    assert within_tolerance(m)
    assert "PSNR inf dB" in m.summary()


@pytest.mark.parametrize("offset,psnr", [(0.1, 20.0), (0.01, 40.0), (0.5, 10 * math.log10(4))])
def test_constant_offset_psnr(offset, psnr):
    a = np.full((5, 6, 3), 0.25)
    m = compare_arrays(a, a + offset)
    assert m.psnr == pytest.approx(psnr, abs=1e-9)
    assert m.rmse == pytest.approx(offset, abs=1e-12)
    assert m.max_abs == pytest.approx(offset, abs=1e-12)
    assert m.frac_over == 1.0


def test_float32_offset():
    a = np.full((2, 2, 3), 0.5, np.float32)
    assert compare_arrays(a, a + np.float32(0.1)).psnr == pytest.approx(20.0, abs=1e-5)


def test_single_element_known_mse():
    a = np.zeros((2, 2, 3))
    b = a.copy()
    b[1, 0, 2] = 1.0                           # MSE = 1/12
    m = compare_arrays(a, b)
    assert m.psnr == pytest.approx(10 * math.log10(12), abs=1e-12)
    assert m.rmse == pytest.approx(math.sqrt(1 / 12), abs=1e-15)
    assert m.max_abs == 1.0
    assert m.frac_over == 0.25


def test_frac_over_counts_pixels_strictly_above_threshold():
    a = np.zeros((2, 5, 3))
    b = a.copy()
    b[0, 0, 0] = 0.05                          # over
    b[0, 1, :] = 0.05                          # over (one pixel, three channels)
    b[1, 4, 1] = 0.02 + 1e-9                   # over
    b[1, 0, 2] = 0.02                          # exactly the threshold: not over
    b[1, 1, 0] = 0.001                         # under
    assert compare_arrays(a, b, threshold=0.02).frac_over == pytest.approx(3 / 10)
    assert compare_arrays(a, b, threshold=0.1).frac_over == 0.0
    assert DEFAULT_THRESHOLD == pytest.approx(2 / 255)


def test_size_mismatch():
    with pytest.raises(ImageError, match="^size mismatch: A is 4x3, B is 5x3$"):
        compare_arrays(np.zeros((3, 4, 3)), np.zeros((3, 5, 3)))


def test_non_finite_rule():
    inf, nan = np.inf, np.nan
    a = np.array([[[inf, -inf, nan], [inf, nan, 0.0]]])
    b = np.array([[[inf, -inf, nan], [-inf, 0.5, 0.0]]])
    m = compare_arrays(a, b)
    # first pixel: equal non-finite values -> 0; second: two full-scale errors
    assert m.max_abs == 1.0
    assert m.rmse == pytest.approx(math.sqrt(2 / 6))
    assert m.frac_over == 0.5
    assert np.isfinite(m.psnr)
    assert compare_arrays(a, a).psnr == math.inf


def test_diff_image_ramp():
    a = np.zeros((1, 6, 3))
    b = a.copy()
    b[0, 1, 0] = 0.1 / 3                       # t = 1/3: pure red
    b[0, 2, 1] = 0.05                          # t = 1/2: orange (1, 0.5, 0)
    b[0, 3, 2] = 0.2 / 3                       # t = 2/3: yellow
    b[0, 4, 0] = 0.1                           # t = 1: white
    b[0, 5, 1] = -0.7                          # saturates
    d = diff_image(a, b)
    assert d.dtype == np.float32 and d.shape == (1, 6, 3)
    expected = [[0, 0, 0], [1, 0, 0], [1, 0.5, 0], [1, 1, 0], [1, 1, 1], [1, 1, 1]]
    assert np.allclose(d[0], expected, atol=1e-6)
    assert diff_image(a, b, saturation=1.0)[0, 5].tolist() == pytest.approx([1.0, 1.0, 0.1], abs=1e-6)


def test_within_tolerance():
    m = Metrics(psnr=40.0, rmse=0.01, max_abs=0.05, frac_over=0.02, width=2, height=2)
    assert not within_tolerance(m)             # no bound: must be identical
    assert within_tolerance(m, min_psnr=40.0)
    assert not within_tolerance(m, min_psnr=40.1)
    assert within_tolerance(m, max_abs=0.05, max_frac=0.02)
    assert not within_tolerance(m, max_abs=0.049)
    assert not within_tolerance(m, min_psnr=30, max_frac=0.01)


# ---------------------------------------------------------------------------- files

def _image(seed=1, h=6, w=8):
    return np.random.default_rng(seed).random((h, w, 3), dtype=np.float32)


def test_compare_png_files_on_encoded_values(tmp_path):
    rgb = _image()
    image_io.write_png(tmp_path / "a.png", rgb, 8)
    image_io.write_png(tmp_path / "b.png", rgb, 16)
    assert compare_files(tmp_path / "a.png", tmp_path / "a.png").psnr == math.inf
    m = compare_files(tmp_path / "a.png", tmp_path / "b.png")
    # two roundings of the same encoded value: at most half a code step of each
    assert 0 < m.max_abs <= 0.5 / 255 + 0.5 / 65535 + 1e-7
    assert m.frac_over == 0.0

    darker = rgb.copy()
    darker[0, 0] = 0.0
    image_io.write_png(tmp_path / "c.png", darker, 8)
    a8 = image_io.read_image(tmp_path / "a.png").rgb
    m = compare_files(tmp_path / "a.png", tmp_path / "c.png")
    assert m.max_abs == pytest.approx(float(a8[0, 0].max()), abs=1e-7)   # encoded, not linear
    assert m.frac_over == pytest.approx(1 / 48)


def test_compare_exr_files_on_linear_values(tmp_path):
    rgb = _image() * 3.0
    image_io.save_image(tmp_path / "a.exr", rgb)
    image_io.save_image(tmp_path / "b.exr", rgb + np.float32(0.1))
    m = compare_files(tmp_path / "a.exr", tmp_path / "b.exr")
    assert m.psnr == pytest.approx(20.0, abs=1e-4)
    assert (m.width, m.height) == (8, 6)


def test_compare_mixed_encodes_exr(tmp_path):
    rgb = _image() * 1.2 - 0.1                 # some values outside [0, 1]
    image_io.save_image(tmp_path / "a.exr", rgb)
    image_io.write_png(tmp_path / "a.png", rgb, 8)
    for m in (compare_files(tmp_path / "a.exr", tmp_path / "a.png"),
              compare_files(tmp_path / "a.png", tmp_path / "a.exr")):
        assert m.max_abs <= 0.5 / 255 + 1e-6   # only the PNG's rounding differs
        assert m.frac_over == 0.0


def test_compare_files_size_mismatch(tmp_path):
    image_io.write_png(tmp_path / "a.png", _image(h=6, w=8))
    image_io.save_image(tmp_path / "b.exr", _image(h=6, w=7))
    with pytest.raises(ImageError, match="size mismatch: A is 8x6, B is 7x6"):
        compare_files(tmp_path / "a.png", tmp_path / "b.exr")


def test_compare_files_missing(tmp_path):
    image_io.write_png(tmp_path / "a.png", _image())
    with pytest.raises(ImageError, match="nope.png"):
        compare_files(tmp_path / "a.png", tmp_path / "nope.png")


def test_diff_image_writes_as_png(tmp_path):
    a = _image()
    d = diff_image(a, a + 0.2)
    image_io.write_png(tmp_path / "diff.png", d)
    assert image_io.read_image(tmp_path / "diff.png").rgb.min() == 1.0
