"""Tests for cgrender.film.image_io: sRGB curve, PNG 8/16 bit, EXR channels, atomic writes.

The tests use Pillow and OpenEXR directly, but only to make odd input files and to check
the writers independently of our own readers.
"""
from __future__ import annotations

import os
import struct
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cgrender.errors import ImageError
from cgrender.film import image_io as io

# ---------------------------------------------------------------------------- sRGB curve

def test_srgb_known_points():
    # 1.055 * 0.5 ** (1/2.4) - 0.055 = 0.735356983...
    assert io.srgb_encode(0.5) == pytest.approx(0.7353569830, abs=1e-6)
    assert io.srgb_decode(0.7353569830) == pytest.approx(0.5, abs=1e-6)
    assert io.srgb_encode(0.0) == 0.0
    assert io.srgb_encode(1.0) == pytest.approx(1.0, abs=1e-7)
    assert io.srgb_decode(1.0) == pytest.approx(1.0, abs=1e-7)
    # linear segment: 12.92 * x
    assert io.srgb_encode(0.001) == pytest.approx(0.01292, rel=1e-6)
    assert io.srgb_decode(0.01292) == pytest.approx(0.001, rel=1e-6)
    # 0.5 encoded -> ((0.5 + 0.055) / 1.055) ** 2.4 = 0.21404114...
    assert io.srgb_decode(0.5) == pytest.approx(0.2140411404, abs=1e-7)


def test_srgb_boundary_is_continuous():
    t = 0.0031308
    below = 12.92 * t                                  # 0.040449936
    above = 1.055 * t ** (1 / 2.4) - 0.055
    assert abs(below - above) < 1e-7
    assert io.srgb_encode(t) == pytest.approx(0.040449936, abs=1e-8)
    assert io.srgb_encode(np.nextafter(t, 1.0)) == pytest.approx(0.040449936, abs=1e-7)
    assert io.srgb_decode(0.04045) == pytest.approx(0.0031308, abs=1e-8)
    # the branch is picked on the right side of each threshold
    assert io.srgb_encode(0.003) == pytest.approx(12.92 * 0.003, rel=1e-6)
    assert io.srgb_decode(0.05) == pytest.approx(((0.05 + 0.055) / 1.055) ** 2.4, rel=1e-6)


def test_srgb_dtype_and_shape():
    x = np.linspace(0, 1, 12, dtype=np.float32).reshape(2, 2, 3)
    assert io.srgb_encode(x).dtype == np.float32
    assert io.srgb_encode(x).shape == (2, 2, 3)
    assert io.srgb_decode(x).dtype == np.float32


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 1.0))
def test_srgb_round_trip(x):
    assert io.srgb_decode(io.srgb_encode(x)) == pytest.approx(x, abs=2e-7, rel=2e-6)


def test_srgb_monotonic():
    x = np.linspace(0, 1, 100001, dtype=np.float64)
    assert np.all(np.diff(io.srgb_encode(x).astype(np.float64)) >= 0)


# ---------------------------------------------------------------------------- PNG

def _codes(image, bits):
    return np.round(image.rgb.astype(np.float64) * ((1 << bits) - 1)).astype(np.int64)


@pytest.mark.parametrize("bits", [8, 16])
def test_png_round_trip_exact_on_encoded_values(tmp_path, bits):
    rng = np.random.default_rng(7)
    rgb = rng.random((9, 13, 3), dtype=np.float32)
    path = tmp_path / f"x{bits}.png"
    io.write_png(path, rgb, bit_depth=bits)
    image = io.read_image(path)
    assert image.encoding == "srgb" and image.channels == {} and image.path == str(path)
    assert image.rgb.dtype == np.float32 and image.rgb.shape == (9, 13, 3)
    expected = np.floor(io.srgb_encode(rgb).astype(np.float64) * ((1 << bits) - 1) + 0.5)
    # float32 encoding vs the float64 one used by the writer may differ right at a .5
    assert np.abs(_codes(image, bits) - expected).max() <= 1
    assert np.array_equal(_codes(image, bits), io.quantize(rgb, bits))
    # the stored values are exactly code / (2**bits - 1)
    assert np.array_equal(image.rgb, (io.quantize(rgb, bits) / np.float32((1 << bits) - 1)).astype(np.float32))


def test_png8_every_code_survives_decode_encode(tmp_path):
    codes = np.arange(256, dtype=np.uint8)
    rgb = np.stack([codes, codes[::-1], codes], axis=1).reshape(16, 16, 3)
    linear = io.srgb_decode(rgb / 255.0)
    io.write_png(tmp_path / "a.png", linear, 8)
    assert np.array_equal(_codes(io.read_image(tmp_path / "a.png"), 8), rgb)


def test_png16_every_code_survives_decode_encode(tmp_path):
    codes = np.arange(65536, dtype=np.int64).reshape(256, 256)
    rgb = np.stack([codes, 65535 - codes, codes.T], axis=2)
    linear = io.srgb_decode(rgb / 65535.0)
    io.write_png(tmp_path / "a.png", linear, 16)
    assert np.array_equal(_codes(io.read_image(tmp_path / "a.png"), 16), rgb)


def test_png16_written_file_is_valid_for_pillow(tmp_path):
    from PIL import Image as PILImage

    rng = np.random.default_rng(3)
    rgb = rng.random((5, 6, 3), dtype=np.float32)
    io.write_png(tmp_path / "a.png", rgb, 16)
    with PILImage.open(tmp_path / "a.png") as im:
        assert im.size == (6, 5)
        # Pillow reads 16-bit RGB as 8-bit, keeping the high byte: an independent check
        # of our byte layout (big-endian samples, RGB interleaved, row 0 first).
        assert np.array_equal(np.asarray(im), (io.quantize(rgb, 16) >> 8).astype(np.uint8))


def test_png_clips_and_handles_non_finite(tmp_path):
    rgb = np.array([[[-1.0, 0.0, 2.0], [np.nan, np.inf, -np.inf]]], np.float32)
    io.write_png(tmp_path / "a.png", rgb)
    assert _codes(io.read_image(tmp_path / "a.png"), 8).tolist() == [[[0, 0, 255], [0, 255, 0]]]


def test_png_row_zero_is_top(tmp_path):
    rgb = np.zeros((2, 1, 3), np.float32)
    rgb[0, 0] = 1.0
    for bits in (8, 16):
        io.write_png(tmp_path / "a.png", rgb, bits)
        got = io.read_image(tmp_path / "a.png").rgb
        assert got[0, 0].tolist() == [1.0, 1.0, 1.0] and got[1, 0].tolist() == [0.0, 0.0, 0.0]


def _filter_rows(rows: np.ndarray, bpp: int, ftypes) -> bytes:
    """Reference PNG row filtering (spec section 9), pure Python."""
    out = bytearray()
    h, stride = rows.shape
    r = rows.astype(np.int64)
    for y in range(h):
        ft = ftypes[y % len(ftypes)]
        out.append(ft)
        for i in range(stride):
            a = r[y, i - bpp] if i >= bpp else 0
            b = r[y - 1, i] if y > 0 else 0
            c = r[y - 1, i - bpp] if (y > 0 and i >= bpp) else 0
            if ft == 0:
                pred = 0
            elif ft == 1:
                pred = a
            elif ft == 2:
                pred = b
            elif ft == 3:
                pred = (a + b) // 2
            else:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
            out.append((int(r[y, i]) - int(pred)) & 255)
    return bytes(out)


def _png(width, height, depth, ctype, idat: bytes, split=1) -> bytes:
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    blob = zlib.compress(idat)
    parts = [blob[i * len(blob) // split:(i + 1) * len(blob) // split] for i in range(split)]
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, depth, ctype, 0, 0, 0))
            + chunk(b"tEXt", b"Comment\x00hello") + b"".join(chunk(b"IDAT", p) for p in parts)
            + chunk(b"IEND", b""))


@pytest.mark.parametrize("ctype,samples", [(2, 3), (6, 4), (0, 1), (4, 2)])
def test_png16_reader_all_filter_types(tmp_path, ctype, samples):
    rng = np.random.default_rng(ctype)
    h, w = 7, 5
    values = rng.integers(0, 65536, (h, w, samples)).astype(np.uint16)
    values[2] = values[1] + 3                      # smooth rows make filters matter
    rows = values.astype(">u2").reshape(h, w * samples).view(np.uint8).reshape(h, -1)
    data = _png(w, h, 16, ctype, _filter_rows(rows, 2 * samples, [0, 1, 2, 3, 4]), split=3)
    (tmp_path / "f.png").write_bytes(data)
    got = _codes(io.read_image(tmp_path / "f.png"), 16)
    if samples >= 3:
        expected = values[:, :, :3]
    else:
        expected = np.repeat(values[:, :, :1], 3, axis=2)   # grey broadcast, alpha dropped
    assert np.array_equal(got, expected)


def test_png16_reader_matches_pillow_grey(tmp_path):
    # Pillow writes 16-bit grey with adaptive (Sub / Paeth) filters and reads it exactly.
    from PIL import Image as PILImage

    yy, xx = np.mgrid[0:20, 0:30]
    grey = ((yy * 1000 + xx * 300) % 65536).astype(np.uint16)
    PILImage.fromarray(grey).save(tmp_path / "g.png")
    image = io.read_image(tmp_path / "g.png")
    assert np.array_equal(_codes(image, 16), np.repeat(grey[:, :, None], 3, axis=2))


def test_png8_grey_rgba_and_palette_inputs(tmp_path):
    from PIL import Image as PILImage

    grey = np.array([[0, 51], [102, 255]], np.uint8)
    PILImage.fromarray(grey, mode="L").save(tmp_path / "l.png")
    assert _codes(io.read_image(tmp_path / "l.png"), 8).tolist() == np.repeat(grey[:, :, None], 3, 2).tolist()

    rgba = np.array([[[10, 20, 30, 0], [40, 50, 60, 128]]], np.uint8)
    PILImage.fromarray(rgba, mode="RGBA").save(tmp_path / "a.png")
    assert _codes(io.read_image(tmp_path / "a.png"), 8).tolist() == [[[10, 20, 30], [40, 50, 60]]]

    rgb = np.array([[[255, 0, 0], [0, 0, 255]]], np.uint8)
    PILImage.fromarray(rgb, mode="RGB").convert("P").save(tmp_path / "p.png")
    assert _codes(io.read_image(tmp_path / "p.png"), 8).tolist() == rgb.tolist()


def test_read_linear_png_is_decoded(tmp_path):
    rgb = np.full((2, 2, 3), 0.5, np.float32)
    io.write_png(tmp_path / "a.png", rgb, 16)
    assert np.allclose(io.read_linear(tmp_path / "a.png"), 0.5, atol=2e-5)
    io.write_png(tmp_path / "a.png", rgb, 8)
    # 0.5 -> code 188 -> 0.50289...
    assert np.allclose(io.read_linear(tmp_path / "a.png"), io.srgb_decode(188 / 255), atol=1e-7)


def test_bad_bit_depth(tmp_path):
    with pytest.raises(ImageError, match="bit depth 12"):
        io.write_png(tmp_path / "a.png", np.zeros((1, 1, 3), np.float32), 12)


# ---------------------------------------------------------------------------- EXR

def test_exr_round_trip_all_channels(tmp_path):
    rng = np.random.default_rng(11)
    h, w = 6, 9
    rgb = rng.random((h, w, 3), dtype=np.float32) * 4.0    # linear values above 1 survive
    z = rng.random((h, w), dtype=np.float32) * 100
    z[0, :] = np.inf
    normal = rng.normal(size=(h, w, 3)).astype(np.float32)
    channels = {"R": rgb[..., 0], "G": rgb[..., 1], "B": rgb[..., 2], "Z": z,
                "N.X": normal[..., 0], "N.Y": normal[..., 1], "N.Z": normal[..., 2],
                "albedo.R": rgb[..., 2]}
    io.write_exr(tmp_path / "a.exr", channels)
    image = io.read_image(tmp_path / "a.exr")
    assert image.encoding == "linear"
    assert set(image.channels) == set(channels)
    for name, array in channels.items():          # exact: float32 stored, views fixed up
        assert image.channels[name].dtype == np.float32
        assert np.array_equal(image.channels[name], array), name
    assert np.array_equal(image.rgb, rgb)
    assert np.isinf(image.channels["Z"][0]).all()
    assert np.array_equal(io.read_linear(tmp_path / "a.exr"), rgb)


def test_exr_strided_views_are_not_scrambled(tmp_path):
    # The OpenEXR binding ignores strides; write_exr must copy to contiguous memory.
    rgb = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)
    io.save_image(tmp_path / "a.exr", rgb)
    assert np.array_equal(io.read_image(tmp_path / "a.exr").rgb, rgb)
    transposed = np.arange(6, dtype=np.float32).reshape(3, 2).T
    io.write_exr(tmp_path / "t.exr", {"Y": transposed})
    assert np.array_equal(io.read_image(tmp_path / "t.exr").channels["Y"], transposed)


def test_exr_grey_half_and_uint_inputs(tmp_path):
    import OpenEXR

    y = np.array([[0.25, 2.0], [0.0, 1.0]], np.float32)
    ids = np.array([[1, 2], [3, 4]], np.uint32)
    OpenEXR.File({}, {"Y": y.astype(np.float16), "id": ids}).write(str(tmp_path / "y.exr"))
    image = io.read_image(tmp_path / "y.exr")
    assert image.rgb.dtype == np.float32
    assert np.array_equal(image.rgb, np.repeat(y[:, :, None], 3, axis=2))
    assert set(image.channels) == {"Y"}           # uint channels are not float channels


def test_exr_missing_colour_channel_reads_zero_and_no_colour_is_an_error(tmp_path):
    r = np.ones((2, 2), np.float32)
    io.write_exr(tmp_path / "r.exr", {"R": r})
    assert io.read_image(tmp_path / "r.exr").rgb[..., 1:].max() == 0.0
    io.write_exr(tmp_path / "z.exr", {"Z": r})
    with pytest.raises(ImageError, match="z.exr.*no R, G, B or Y"):
        io.read_image(tmp_path / "z.exr")


def test_exr_rejects_mismatched_channel_shapes(tmp_path):
    with pytest.raises(ValueError, match="shape"):
        io.write_exr(tmp_path / "a.exr", {"R": np.zeros((2, 2)), "G": np.zeros((2, 3))})
    assert not list(tmp_path.iterdir())


def test_save_image_dispatch(tmp_path):
    rgb = np.full((3, 4, 3), 0.5, np.float32)
    z = np.full((3, 4), 7.0, np.float32)
    io.save_image(tmp_path / "a.PNG", rgb, {"Z": z}, bit_depth=16)
    assert io.read_image(tmp_path / "a.PNG").encoding == "srgb"
    io.save_image(tmp_path / "a.exr", rgb, {"Z": z})
    image = io.read_image(tmp_path / "a.exr")
    assert sorted(image.channels) == ["B", "G", "R", "Z"]
    assert np.array_equal(image.channels["Z"], z)
    with pytest.raises(ValueError, match="clashes"):
        io.save_image(tmp_path / "b.exr", rgb, {"R": z})


# ---------------------------------------------------------------------------- errors

@pytest.mark.parametrize("name", ["a.jpg", "a.tiff", "noext"])
def test_unsupported_suffix(tmp_path, name):
    with pytest.raises(ImageError, match=r"\.png, \.exr"):
        io.save_image(tmp_path / name, np.zeros((1, 1, 3), np.float32))
    (tmp_path / name).write_bytes(b"x")
    with pytest.raises(ImageError, match=r"\.png, \.exr"):
        io.read_image(tmp_path / name)


def test_missing_file(tmp_path):
    for name in ("missing.png", "missing.exr"):
        with pytest.raises(ImageError, match=name):
            io.read_image(tmp_path / name)


@pytest.mark.parametrize("name,data", [
    ("bad.png", b"not a png at all"),
    ("bad.exr", b"\x76\x2f\x31\x01 garbage"),
    ("empty.png", b""),
])
def test_corrupt_file(tmp_path, name, data):
    (tmp_path / name).write_bytes(data)
    with pytest.raises(ImageError, match=name):
        io.read_image(tmp_path / name)


def test_truncated_png16(tmp_path):
    io.write_png(tmp_path / "a.png", np.ones((8, 8, 3), np.float32), 16)
    data = (tmp_path / "a.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[:60])
    with pytest.raises(ImageError, match="cut.png"):
        io.read_image(tmp_path / "cut.png")


def test_truncated_png8(tmp_path):
    rng = np.random.default_rng(0)
    io.write_png(tmp_path / "a.png", rng.random((32, 32, 3), dtype=np.float32), 8)
    data = (tmp_path / "a.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(ImageError, match="cut.png"):
        io.read_image(tmp_path / "cut.png")


# ---------------------------------------------------------------------------- atomic writes

def _half_write_then_fail(tmp, *args):
    with open(tmp, "wb") as f:
        f.write(b"partial")
    raise RuntimeError("disk on fire")


@pytest.mark.parametrize("suffix,writer,bits", [
    (".png", "_write_png8_file", 8),
    (".png", "_write_png16_file", 16),
    (".exr", "_write_exr_file", 8),
])
def test_failed_write_leaves_target_and_no_temp(tmp_path, monkeypatch, suffix, writer, bits):
    target = tmp_path / f"out{suffix}"
    io.save_image(target, np.full((2, 2, 3), 0.25, np.float32), bit_depth=bits)
    before = target.read_bytes()
    monkeypatch.setattr(io, writer, _half_write_then_fail)
    with pytest.raises(RuntimeError, match="disk on fire"):
        io.save_image(target, np.full((2, 2, 3), 0.75, np.float32), bit_depth=bits)
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]
    assert target.read_bytes() == before


def test_failed_first_write_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(io, "_write_exr_file", _half_write_then_fail)
    with pytest.raises(RuntimeError):
        io.save_image(tmp_path / "new.exr", np.zeros((1, 1, 3), np.float32))
    assert list(tmp_path.iterdir()) == []


def test_write_creates_parents_replaces_and_leaves_no_temp(tmp_path):
    target = tmp_path / "a" / "b" / "out.png"
    io.write_png(target, np.zeros((2, 2, 3), np.float32))
    io.write_png(target, np.ones((2, 2, 3), np.float32))
    assert os.listdir(target.parent) == ["out.png"]
    assert io.read_image(target).rgb.min() == 1.0
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask


def test_png16_crc_error(tmp_path):
    io.write_png(tmp_path / "a.png", np.ones((4, 4, 3), np.float32), 16)
    data = bytearray((tmp_path / "a.png").read_bytes())
    data[45] ^= 0xFF                                   # a byte inside the IDAT data
    (tmp_path / "crc.png").write_bytes(bytes(data))
    with pytest.raises(ImageError, match="crc.png.*CRC"):
        io.read_image(tmp_path / "crc.png")


def test_quantize_thresholds_equal_the_reference_codes():
    # the float32 fast path (255 code thresholds) against the float64 formula: random
    # values, every threshold's float32 neighbourhood, and the special values.  (Every
    # float32 in [0, 1] was checked once, 1.07e9 values, no mismatch.)
    from cgrender.film.image_io import _code8_thresholds, _quantize_reference

    t = _code8_thresholds()
    assert np.all(np.diff(t) > 0)
    bits = t.view(np.int32)[:, None] + np.arange(-40, 41)[None, :]
    near = bits.ravel().astype(np.int32).view(np.float32)
    rng = np.random.default_rng(3)
    x = np.concatenate([near[np.isfinite(near)], rng.random(50_000, np.float32),
                        rng.normal(0.5, 1.0, 20_000).astype(np.float32),
                        np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 1.0, 2.0, -1e-30,
                                  np.float32(1e-45), 1e30], np.float32)])
    fast = io.quantize(x)
    assert fast.dtype == np.uint8
    np.testing.assert_array_equal(fast, _quantize_reference(x, 8))
    np.testing.assert_array_equal(io.quantize(x.astype(np.float64)), fast)  # reference path


def test_png_bytes_do_not_depend_on_the_quantiser_path(tmp_path, monkeypatch):
    from cgrender.film import image_io as io_

    rng = np.random.default_rng(4)
    img = rng.random((40, 50, 3), np.float32) * 1.2 - 0.1
    io_.write_png(tmp_path / "fast.png", img)
    monkeypatch.setattr(io_, "_LUT_MIN_SIZE", 10**12)             # force the reference
    io_.write_png(tmp_path / "ref.png", img)
    assert (tmp_path / "fast.png").read_bytes() == (tmp_path / "ref.png").read_bytes()
