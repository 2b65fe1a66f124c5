"""Mipmap pyramids: a texture and its box-filtered reductions down to 1 x 1.

Built once per texture at scene build time (plain numpy, no kernels); the levels are
stored one after another in a flat texel array so kernels take plain arrays::

    level 0   : (h0, w0) = the image
    level l+1 : w_{l+1} = max(1, floor(w_l / 2)),  h_{l+1} = max(1, floor(h_l / 2))
    texel (j, i) of level l is texels[offset[l] + j * w_l + i]     (row 0 = top of the image)

Reduction rule (non-power-of-two sizes included): each texel of level l+1 is the
*area average* of the part of level l it covers.  Along one axis of n texels reduced to
m = max(1, floor(n / 2)), output texel k covers the source interval
[k n / m, (k + 1) n / m) (in texel units), and source texel i enters with the length of
[i, i + 1) inside it::

    weight(k, i) = | [i, i + 1)  intersect  [k n / m, (k + 1) n / m) |  /  (n / m)

For even n this is exactly the 2 x 2 box (weights 1/2, 1/2 per axis, so each texel of the
next level is the mean of its 2 x 2 children); for odd n every output texel spans
2 + 1/m source texels: a 3-tap box with fractional edge weights, so no source texel is
dropped and every level keeps the image mean exactly.  The two axes are filtered
separably (the 2-D weight is the product), which is the same as the 2-D area average.

Memory: a power-of-two square pyramid holds 1 + 1/4 + 1/16 + ... < 4/3 of the base
texels, i.e. about 1/3 extra (:func:`pyramid_overhead`).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Pyramid(NamedTuple):
    texels: np.ndarray        # (T, 3) float32, all levels, level 0 first
    offset: np.ndarray        # (L,) int64 first texel of each level
    width: np.ndarray         # (L,) int32
    height: np.ndarray        # (L,) int32


def reduction_weights(n: int) -> np.ndarray:
    """(m, n) float64 area weights reducing n texels to m = max(1, n // 2) (module docstring);
    each row sums to 1."""
    m = max(1, n // 2)
    scale = n / m
    lo = np.arange(m)[:, None] * scale
    hi = lo + scale
    i = np.arange(n)[None, :]
    overlap = np.clip(np.minimum(hi, i + 1.0) - np.maximum(lo, i), 0.0, None)
    return overlap / scale


def next_level(image: np.ndarray) -> np.ndarray:
    """One reduction step: (h, w, c) -> (max(1, h // 2), max(1, w // 2), c), float64."""
    a = np.asarray(image, dtype=np.float64)
    wy = reduction_weights(a.shape[0])
    wx = reduction_weights(a.shape[1])
    return np.einsum("jy,yxc,ix->jic", wy, a, wx, optimize=True)


def level_sizes(width: int, height: int) -> list[tuple[int, int]]:
    """[(w_0, h_0), (w_1, h_1), ..., (1, 1)]: every level's size."""
    sizes = [(int(width), int(height))]
    while sizes[-1] != (1, 1):
        w, h = sizes[-1]
        sizes.append((max(1, w // 2), max(1, h // 2)))
    return sizes


def build_pyramid(image) -> Pyramid:
    """The full pyramid of an (h, w, 3) (or (h, w)) image of linear values.

    Filtering runs in float64 (each level from the previous one, unrounded) and the
    levels are stored as float32.
    """
    a = np.asarray(image, dtype=np.float64)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"a texture must be (h, w) or (h, w, c), got shape {a.shape}")
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    a = a[:, :, :3]
    levels = [a]
    while levels[-1].shape[:2] != (1, 1):
        levels.append(next_level(levels[-1]))
    sizes = np.array([lv.shape[0] * lv.shape[1] for lv in levels], np.int64)
    offset = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    texels = np.concatenate([lv.reshape(-1, 3) for lv in levels]).astype(np.float32)
    return Pyramid(texels=np.ascontiguousarray(texels), offset=offset,
                   width=np.array([lv.shape[1] for lv in levels], np.int32),
                   height=np.array([lv.shape[0] for lv in levels], np.int32))


def level_image(pyr: Pyramid, level: int) -> np.ndarray:
    """Level ``level`` as an (h, w, 3) float32 view."""
    o = int(pyr.offset[level])
    w, h = int(pyr.width[level]), int(pyr.height[level])
    return pyr.texels[o:o + w * h].reshape(h, w, 3)


def pyramid_overhead(pyr: Pyramid) -> float:
    """Extra memory of the levels above 0, as a fraction of level 0 (-> 1/3 for 2^k)."""
    base = int(pyr.width[0]) * int(pyr.height[0])
    return (pyr.texels.shape[0] - base) / base
