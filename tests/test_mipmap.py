"""Mipmap pyramids: box-filtered levels, non-power-of-two rule, memory overhead."""
import numpy as np
import pytest

from cgrender.textures.mipmap import (
    build_pyramid,
    level_image,
    level_sizes,
    pyramid_overhead,
    reduction_weights,
)


def test_power_of_two_levels_are_means_of_their_2x2_children():
    rng = np.random.default_rng(1)
    img = rng.random((16, 8, 3))
    pyr = build_pyramid(img)
    assert [(int(w), int(h)) for w, h in zip(pyr.width, pyr.height)] == \
        [(8, 16), (4, 8), (2, 4), (1, 2), (1, 1)]
    prev = img
    for lv in range(1, 4):
        cur = level_image(pyr, lv).astype(np.float64)
        h, w = prev.shape[:2]
        expect = prev.reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3))
        np.testing.assert_allclose(cur, expect, rtol=0, atol=1e-6)
        prev = expect
    # the 8 x 16 -> 1 x 2 -> 1 x 1 tail: a 1-wide axis stays 1 wide, the other halves
    np.testing.assert_allclose(level_image(pyr, 4)[0, 0], img.mean(axis=(0, 1)), atol=1e-6)


def test_odd_sizes_use_area_weights_and_keep_the_mean():
    w = reduction_weights(5)
    np.testing.assert_allclose(w, np.array([[1, 1, 0.5, 0, 0], [0, 0, 0.5, 1, 1]]) / 2.5)
    np.testing.assert_allclose(reduction_weights(4), [[0.5, 0.5, 0, 0], [0, 0, 0.5, 0.5]])
    np.testing.assert_allclose(reduction_weights(1), [[1.0]])
    rng = np.random.default_rng(2)
    img = rng.random((7, 5, 3))
    pyr = build_pyramid(img)
    assert level_sizes(5, 7) == [(5, 7), (2, 3), (1, 1)]
    for lv in range(len(pyr.width)):
        np.testing.assert_allclose(level_image(pyr, lv).mean(axis=(0, 1)),
                                   img.mean(axis=(0, 1)), atol=1e-6)
    # brute force: area average over the covered region on a 10x finer grid
    fine = np.repeat(np.repeat(img, 10, axis=0), 10, axis=1)      # (70, 50)
    lv1 = level_image(pyr, 1)                                      # (3, 2)
    for j in range(3):
        for i in range(2):
            # rows: 70 / 3 is not an integer, so edge rows enter with their covered fraction
            rows = np.arange(70)
            wy = np.clip(np.minimum(rows + 1, (j + 1) * 70 / 3) - np.maximum(rows, j * 70 / 3), 0, 1)
            expect = (wy[:, None, None] * fine[:, i * 25:(i + 1) * 25]).sum(axis=0).mean(axis=0) / wy.sum()
            np.testing.assert_allclose(lv1[j, i], expect, atol=1e-5)


def test_pyramid_costs_about_a_third_extra_memory():
    pyr = build_pyramid(np.zeros((256, 256, 3)))
    assert len(pyr.width) == 9
    assert pyramid_overhead(pyr) == pytest.approx((1 - 4.0 ** -8) / 3, abs=1e-12)
    npot = build_pyramid(np.zeros((200, 300, 3)))
    assert 0.30 < pyramid_overhead(npot) < 1 / 3
    assert npot.texels.dtype == np.float32 and npot.texels.shape[1] == 3
    assert npot.offset[0] == 0 and npot.offset[1] == 300 * 200


def test_grey_images_are_broadcast():
    pyr = build_pyramid(np.full((4, 4), 0.25))
    np.testing.assert_allclose(level_image(pyr, 2)[0, 0], [0.25, 0.25, 0.25])
