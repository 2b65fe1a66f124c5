"""Texture lookups: exact nearest / bilinear values, wrap modes, trilinear levels,
anisotropic probes, the box-filtered checkerboard and sRGB decoding."""

import numpy as np
import pytest
from texture_helpers import atlas_of

from cgrender.film import image_io
from cgrender.scene import arrays as A
from cgrender.textures import lookup as L

# 2 x 2 texture, rows top first: A B / C D (u right, v up: C is at the bottom left)
TA, TB, TC, TD = (np.array(c, float) for c in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]))
TWO = np.array([[TA, TB], [TC, TD]])


def _s(tex, filt, u, v, d=(0.0, 0.0, 0.0, 0.0), t=0):
    return np.array(L.sample_filtered(tex, t, filt, u, v, *d))


def _bilinear(tex, level, u, v, wrap=A.WRAP_REPEAT):
    # level and wrap typed as the atlas holds them (int32, int8), however the caller gives
    # them: one compiled variant for every call
    return np.array(L.bilinear_level(tex.texels, tex.level_offset, tex.level_width,
                                     tex.level_height, np.int32(level), np.int8(wrap), u, v))


def _trilinear(tex, t, u, v, lod):
    return np.array(L.trilinear(tex.texels, tex.level_offset, tex.level_width,
                                tex.level_height, tex.first_level[t], tex.n_levels[t],
                                tex.wrap[t], u, v, lod))


@pytest.mark.parametrize("wrap", ["repeat", "clamp", "mirror"])
def test_nearest_and_bilinear_at_texel_centres(wrap):
    tex = atlas_of(TWO, wrap=wrap)
    for (u, v), c in {(0.25, 0.75): TA, (0.75, 0.75): TB, (0.25, 0.25): TC,
                      (0.75, 0.25): TD}.items():
        np.testing.assert_allclose(_s(tex, A.FILTER_NEAREST, u, v), c)
        np.testing.assert_allclose(_s(tex, A.FILTER_BILINEAR, u, v), c, atol=1e-12)
    # nearest anywhere inside a texel's cell
    np.testing.assert_allclose(_s(tex, A.FILTER_NEAREST, 0.01, 0.99), TA)
    np.testing.assert_allclose(_s(tex, A.FILTER_NEAREST, 0.51, 0.49), TD)


def test_bilinear_at_midpoints():
    tex = atlas_of(TWO, wrap="clamp")
    b = lambda u, v: _s(tex, A.FILTER_BILINEAR, u, v)
    np.testing.assert_allclose(b(0.5, 0.75), (TA + TB) / 2, atol=1e-12)
    np.testing.assert_allclose(b(0.5, 0.25), (TC + TD) / 2, atol=1e-12)
    np.testing.assert_allclose(b(0.25, 0.5), (TA + TC) / 2, atol=1e-12)
    np.testing.assert_allclose(b(0.5, 0.5), (TA + TB + TC + TD) / 4, atol=1e-12)
    # Lerp(x, a, b) = a + x (b - a) a quarter of the way from A to B
    np.testing.assert_allclose(b(0.375, 0.75), TA + 0.25 * (TB - TA), atol=1e-12)


def test_wrap_modes_at_the_border():
    idx = lambda i, n, m: L.wrap_index(i, n, m)
    assert [idx(i, 4, A.WRAP_REPEAT) for i in (-5, -1, 0, 3, 4, 9)] == [3, 3, 0, 3, 0, 1]
    assert [idx(i, 4, A.WRAP_CLAMP) for i in (-5, -1, 0, 3, 4, 9)] == [0, 0, 0, 3, 3, 3]
    assert [idx(i, 4, A.WRAP_MIRROR) for i in (-5, -1, 0, 3, 4, 5, 8, 9)] == [3, 0, 0, 3, 3, 2, 0, 1]
    # bilinear at u = 0 on the top row: halfway between texel -1 and texel 0
    at_edge = {w: _s(atlas_of(TWO, wrap=w), A.FILTER_BILINEAR, 0.0, 0.75)
               for w in ("repeat", "clamp", "mirror")}
    np.testing.assert_allclose(at_edge["repeat"], (TA + TB) / 2, atol=1e-12)
    np.testing.assert_allclose(at_edge["clamp"], TA, atol=1e-12)
    np.testing.assert_allclose(at_edge["mirror"], TA, atol=1e-12)
    # repeat tiles: u + 1 is the same sample; mirror: u -> -u
    rep = atlas_of(TWO, wrap="repeat")
    mir = atlas_of(TWO, wrap="mirror")
    for u, v in ((0.3, 0.6), (0.9, 0.1)):
        np.testing.assert_allclose(_s(rep, A.FILTER_BILINEAR, u + 1, v - 2),
                                   _s(rep, A.FILTER_BILINEAR, u, v), atol=1e-9)
        np.testing.assert_allclose(_s(mir, A.FILTER_BILINEAR, -u, v),
                                   _s(mir, A.FILTER_BILINEAR, u, v), atol=1e-9)


def test_trilinear_at_an_integer_level_is_bilinear_in_that_level():
    rng = np.random.default_rng(3)
    img = rng.random((16, 16, 3))
    tex = atlas_of(img, filt="trilinear")
    for lv in range(5):
        d = 2.0 ** lv / 16          # a footprint of 2^lv level-0 texels along x
        for u, v in ((0.3, 0.7), (0.52, 0.11)):
            got = _s(tex, A.FILTER_TRILINEAR, u, v, (d, 0.0, 0.0, d / 2))
            want = _bilinear(tex, lv, u, v)
            np.testing.assert_allclose(got, want, atol=1e-12)
    # lod 1.5: the blend halfway between levels 1 and 2
    d = 2.0 ** 1.5 / 16
    got = _s(tex, A.FILTER_TRILINEAR, 0.4, 0.6, (0.0, 0.0, 0.0, d))
    l1 = _bilinear(tex, 1, 0.4, 0.6)
    l2 = _bilinear(tex, 2, 0.4, 0.6)
    np.testing.assert_allclose(got, (l1 + l2) / 2, atol=1e-12)
    # beyond the top level: the 1 x 1 level, the image mean (in float32)
    got = _s(tex, A.FILTER_TRILINEAR, 0.4, 0.6, (50.0, 0.0, 0.0, 50.0))
    np.testing.assert_allclose(got, img.mean(axis=(0, 1)), atol=1e-6)
    # magnification (footprint below a texel): level 0
    got = _s(tex, A.FILTER_TRILINEAR, 0.4, 0.6, (0.01, 0.0, 0.0, 0.01))
    np.testing.assert_allclose(got, _bilinear(tex, 0, 0.4, 0.6), atol=1e-12)


def test_anisotropic_probes_the_major_axis_at_the_minor_axis_level():
    rng = np.random.default_rng(4)
    img = rng.random((32, 32, 3))
    tex = atlas_of(img, filt="anisotropic")
    # isotropic footprint: the same as trilinear
    d = (3.0 / 32, 0.0, 0.0, 3.0 / 32)
    np.testing.assert_allclose(_s(tex, A.FILTER_ANISOTROPIC, 0.3, 0.4, d),
                               _s(tex, A.FILTER_TRILINEAR, 0.3, 0.4, d), atol=1e-12)
    # 8 texels along u by 2 along v: 4 probes at level 1 spread along u
    u0, v0 = 0.31, 0.47
    got = _s(tex, A.FILTER_ANISOTROPIC, u0, v0, (8.0 / 32, 0.0, 0.0, 2.0 / 32))
    probes = [_trilinear(tex, 0, u0 + ((k + 0.5) / 4 - 0.5) * 8 / 32, v0, 1.0) for k in range(4)]
    np.testing.assert_allclose(got, np.mean(probes, axis=0), atol=1e-12)
    # 8 by 3.2 texels: 3 probes at lod log2(3.2) = 1.68, bilinear in the nearest level, 2
    got = _s(tex, A.FILTER_ANISOTROPIC, u0, v0, (8.0 / 32, 0.0, 0.0, 3.2 / 32))
    probes = [_trilinear(tex, 0, u0 + ((k + 0.5) / 3 - 0.5) * 8 / 32, v0, 2.0) for k in range(3)]
    np.testing.assert_allclose(got, np.mean(probes, axis=0), atol=1e-12)
    # 8 by 2.6 texels: 4 probes at lod log2(2.6) = 1.38: level 1
    got = _s(tex, A.FILTER_ANISOTROPIC, u0, v0, (8.0 / 32, 0.0, 0.0, 2.6 / 32))
    probes = [_trilinear(tex, 0, u0 + ((k + 0.5) / 4 - 0.5) * 8 / 32, v0, 1.0) for k in range(4)]
    np.testing.assert_allclose(got, np.mean(probes, axis=0), atol=1e-12)


def _brute_checker_box(u, v, su, sv, w, c0, c1, n=400):
    """Mean of the checkerboard over a box of w cells, by a fine grid of point samples."""
    off = ((np.arange(n) + 0.5) / n - 0.5) * w
    x = u * su + off[:, None]
    y = v * sv + off[None, :]
    even = (np.floor(x) + np.floor(y)) % 2 == 0
    f = even.mean()
    return f * np.asarray(c0) + (1 - f) * np.asarray(c1)


def test_checker_point_samples_and_box_filter():
    c0, c1 = [0.9, 0.8, 0.7], [0.1, 0.2, 0.05]
    tex = atlas_of(checkers=[((4.0, 2.0), (c0, c1))], filt="trilinear")
    assert tex.kind[0] == A.TEX_CHECKER
    np.testing.assert_allclose(_s(tex, A.FILTER_NEAREST, 0.1, 0.1), c0)         # cell (0, 0)
    np.testing.assert_allclose(_s(tex, A.FILTER_NEAREST, 0.3, 0.1), c1)         # cell (1, 0)
    np.testing.assert_allclose(_s(tex, A.FILTER_BILINEAR, 0.3, 0.6), c0)        # cell (1, 1)
    for (u, v, w) in ((0.1, 0.1, 0.5), (0.26, 0.49, 1.3), (0.77, 0.33, 3.7)):
        got = np.array(L.checker(tex.params, 0, u, v, w))
        np.testing.assert_allclose(got, _brute_checker_box(u, v, 4.0, 2.0, w, c0, c1), atol=3e-3)
    # a footprint of many cells converges to the mean colour
    far = _s(tex, A.FILTER_TRILINEAR, 0.3, 0.3, (2.0, 0.0, 0.0, 2.0))
    np.testing.assert_allclose(far, (np.add(c0, c1)) / 2, atol=0.02)


def test_srgb_decode_round_trip(tmp_path):
    codes = np.arange(256, dtype=np.uint8)
    img = np.stack([codes, codes[::-1], np.full(256, 128, np.uint8)], axis=1)[None].repeat(2, 0)
    lin = image_io.srgb_decode(img / 255.0)
    path = tmp_path / "ramp.png"
    image_io.write_png(path, lin)
    got = image_io.read_texture(path, "srgb")
    np.testing.assert_allclose(got, lin, atol=1e-6)
    np.testing.assert_array_equal(image_io.quantize(got), img)     # encode(decode(c)) == c
    # the same file as a data map: code / 255, no curve
    np.testing.assert_allclose(image_io.read_texture(path, "linear"), img / 255.0, atol=1e-7)
    assert image_io.read_texture(path, "srgb")[0, 128, 0] == pytest.approx(
        ((128 / 255 + 0.055) / 1.055) ** 2.4, rel=1e-6)


def _random_footprints(rng, k, scale):
    """k random (u, v, du/dx, dv/dx, du/dy, dv/dy): uvs beyond [0, 1] (wrap modes) and
    footprints of 1/100 to 100 texels of a texture ``scale`` texels wide."""
    uv = rng.uniform(-1.5, 2.5, (k, 2))
    d = rng.normal(size=(k, 4)) * (10.0 ** rng.uniform(-2, 2, (k, 1))) / scale
    return np.concatenate([uv, d], axis=1)


@pytest.mark.parametrize("wrap", ["repeat", "clamp", "mirror"])
def test_compiled_lookup_matches_the_reference_forms(wrap):
    """The compiled lookup (the one the backends call: one table of words, the level
    from the footprint's exponent bits) against the reference forms of the module
    docstring on random uvs and footprints, power-of-two and odd sizes: nearest and
    bilinear the same to the last bit, trilinear and anisotropic at lod = log2 of the
    footprint (to float64 rounding: the level can differ where log2 rounds onto an
    integer, and the levels agree there)."""
    rng = np.random.default_rng(11)
    for shape in ((16, 16, 3), (5, 12, 3)):
        img = rng.random(shape)
        tex = atlas_of(img, wrap=wrap, filt="trilinear")
        first, w_ = tex.first_level[0], tex.wrap[0]
        sw, sh = float(tex.level_width[first]), float(tex.level_height[first])
        for u, v, ax, ay, bx, by in _random_footprints(rng, 300, max(shape[:2])):
            d = (ax, ay, bx, by)
            want = L.nearest_level(tex.texels, tex.level_offset, tex.level_width,
                                   tex.level_height, first, w_, u, v)
            assert tuple(_s(tex, A.FILTER_NEAREST, u, v, d)) == want
            assert tuple(_s(tex, A.FILTER_BILINEAR, u, v, d)) == tuple(_bilinear(tex, first, u, v, w_))
            w2 = max((ax * sw) ** 2 + (ay * sh) ** 2, (bx * sw) ** 2 + (by * sh) ** 2)
            lod = 0.5 * np.log2(w2)
            np.testing.assert_allclose(_s(tex, A.FILTER_TRILINEAR, u, v, d),
                                       _trilinear(tex, 0, u, v, lod), rtol=0, atol=1e-12)
            # anisotropic: N probes along the major axis at lod log2(max(major / N, minor)),
            # rounded to the nearest level for N >= 2
            a, b = np.array([ax * sw, ay * sh]), np.array([bx * sw, by * sh])
            la, lb = np.hypot(*a), np.hypot(*b)
            if lb > la:
                a, la, lb = b, lb, la
            got = _s(tex, A.FILTER_ANISOTROPIC, u, v, d)
            if max(la, lb) <= 1.0:
                want = _trilinear(tex, 0, u, v, lod)
            else:
                n = max(1, int(min(np.ceil(la / max(lb, 1e-12) - 1e-9), L.MAX_ANISOTROPY)))
                lod_p = np.log2(max(la / n, lb))
                if n >= 2:      # bilinear probes in the nearest level
                    lod_p = np.floor(lod_p + 0.5)
                ss = [(k + 0.5) / n - 0.5 for k in range(n)]
                want = np.mean([_trilinear(tex, 0, u + s * a[0] / sw, v + s * a[1] / sh, lod_p)
                                for s in ss], axis=0)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_level_table_words():
    """Textures.levels holds the level rows, the checker parameters and the texels as
    int32 words (arrays.level_table): the float32 values of Textures.texels and
    Textures.params, bit for bit."""
    rng = np.random.default_rng(2)
    c0, c1 = [0.9, 0.8, 0.7], [0.1, 0.2, 0.05]
    tex = atlas_of(rng.random((4, 8, 3)), rng.random((3, 3, 3)),
                   checkers=[((4.0, 2.0), (c0, c1))])
    words = tex.levels
    assert words.dtype == np.int32 and words.ndim == 1
    p = words[0]
    n = len(tex.level_offset)
    assert p == 4 + 4 * n
    rows = words[4:p].reshape(n, 4)
    np.testing.assert_array_equal(rows[:, 1], tex.level_width)
    np.testing.assert_array_equal(rows[:, 2], tex.level_height)
    for lv in range(n):
        o, w, h = rows[lv, :3]
        got = words[o:o + 3 * w * h].view(np.float32).reshape(-1, 3)
        off = tex.level_offset[lv]
        np.testing.assert_array_equal(got, tex.texels[off:off + w * h])
    np.testing.assert_array_equal(words[p:p + 8 * len(tex.params)].view(np.float32),
                                  tex.params.reshape(-1))
    # texels are a view of the table's texel words (held once), also in a copy
    assert np.shares_memory(tex.texels, words)
    copy = A.copy_textures(tex)
    assert np.shares_memory(copy.texels, copy.levels) and not np.shares_memory(copy.levels, words)
    np.testing.assert_array_equal(copy.texels, tex.texels)
    # hand-built Textures (levels None) get the same table
    rebuilt = A.complete_textures(tex._replace(levels=None), 1)
    np.testing.assert_array_equal(rebuilt.levels, words)
    # and the checker reads its parameters from it
    np.testing.assert_allclose(_s(tex, A.FILTER_NEAREST, 0.3, 0.1, t=2), c1)


def _lanes_lookup(tex, filt, fp, stride=64):
    """lookup.sample_lanes on the rows of fp (k <= 64, 6) laid out as the fragment
    stage's lanes: (u, v, footprint) in rows 2..7, the result read from rows 9..11."""
    lanes = np.full(13 * stride, 7.0)
    for c in range(6):
        lanes[(2 + c) * stride:(2 + c) * stride + len(fp)] = fp[:, c]
    L.sample_lanes(tex.levels.ctypes.data, np.int64(0), tex.first_level[0],
                   tex.n_levels[0], tex.kind[0] == A.TEX_CHECKER, tex.wrap[0],
                   np.int64(filt), np.int64(len(fp)), lanes, np.int64(stride), np.int64(2),
                   np.int64(9))
    return lanes[9 * stride:12 * stride].reshape(3, stride)[:, :len(fp)].T


@pytest.mark.parametrize("wrap", ["repeat", "clamp", "mirror"])
def test_lanes_lookup_matches_the_compiled_lookup_bit_for_bit(wrap):
    """sample_lanes, the batched fragment stage's lookup (levels, texel words and
    fractions computed in float64 over all lanes at once), gives _sample_compiled's
    value to the last bit under every filter: on power-of-two textures (the staged
    path), an odd-sized one and a checker (lane by lane), at random uvs and footprints,
    strongly anisotropic ones (up to 16 probes, more than 64 probes a batch), and
    uvs the staged path leaves to the lane-by-lane one (NaN, infinite, huge)."""
    rng = np.random.default_rng(5)
    odd = [
        [np.nan, 0.5, 0.01, 0.0, 0.0, 0.01], [np.inf, 0.5, 0.0, 0.0, 0.0, 0.0],
        [1e30, -1e30, 1.0, 1.0, 1.0, 1.0], [0.5, 0.5, np.nan, 0.0, 0.0, 0.0],
        [1e17, -1e17, 1e-3, 5e-3, 0.0, 1e-3], [-3.2, 7.7, 0.0, 0.0, 0.0, 0.0]]
    for img, check in ((rng.random((16, 32, 3)), False), (rng.random((64, 64, 3)), False),
                       (rng.random((5, 12, 3)), False), (None, True)):
        if check:
            tex = atlas_of(checkers=[((4.0, 2.0), ([0.9, 0.8, 0.7], [0.1, 0.2, 0.05]))],
                           wrap=wrap)
            size = 8
        else:
            tex = atlas_of(img, wrap=wrap)
            size = max(img.shape[:2])
        fp = _random_footprints(rng, 64 * 4, size)
        thin = fp[64:128]
        thin[:, 4:6] = thin[:, 2:4] * rng.uniform(0.02, 0.5, (64, 1))[:, ::-1] * [1, -1]
        batches = [fp[k:k + 64] for k in range(0, len(fp), 64)] + [fp[:5], np.array(odd)]
        for filt in (A.FILTER_NEAREST, A.FILTER_BILINEAR, A.FILTER_TRILINEAR,
                     A.FILTER_ANISOTROPIC):
            for rows in batches:
                got = _lanes_lookup(tex, filt, rows)
                want = np.array([_s(tex, filt, r[0], r[1], tuple(r[2:])) for r in rows])
                np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
