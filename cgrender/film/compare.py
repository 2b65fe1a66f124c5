"""Image comparison: error metrics, a tolerance test and a difference heat map.

Per-element difference
----------------------
For two (H, W, C) float arrays ``a`` and ``b`` (computed in float64)::

    d = |a - b|        where both values are finite
    d = 0              where both are the same non-finite value (both NaN, or +inf / +inf,
                       or -inf / -inf: e.g. background depth in both)
    d = 1              otherwise (a mismatched inf or NaN counts as a full-scale error)

Metrics (peak value 1.0)
------------------------
::

    MSE      = mean(d²)  over all H·W·C elements
    PSNR     = 10 · log10(1 / MSE)   dB   (+inf when MSE = 0)
    RMSE     = sqrt(MSE)
    max_abs  = max(d)
    frac_over = (number of pixels with max_c d[y, x, c] > threshold) / (H·W)

The default threshold is 2/255: two 8-bit code values, which tolerates the rounding of
two independent quantisations but catches a visible change.

Which values are compared (:func:`compare_files`)
-------------------------------------------------
* PNG vs PNG: the encoded (sRGB) values, code / (2**bits - 1); 8 and 16-bit mix freely.
* EXR vs EXR: the linear R, G, B values.
* PNG vs EXR: the EXR is clipped to [0, 1] and sRGB-encoded (not quantised), then
  compared with the PNG's encoded values — the space a viewer sees.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cgrender.errors import ImageError
from cgrender.film import image_io

DEFAULT_THRESHOLD = 2.0 / 255.0
DIFF_SATURATION = 0.1       # diff_image: a max-abs difference of this or more is white


class Metrics(NamedTuple):
    """Differences between two images (see the module docstring for the formulas)."""

    psnr: float        # dB, +inf when identical
    rmse: float
    max_abs: float
    frac_over: float   # share of pixels whose largest channel difference exceeds threshold
    width: int
    height: int

    def summary(self) -> str:
        """One line for a terminal, e.g. ``64x48  PSNR 41.20 dB  RMSE 0.00871 ...``."""
        psnr = "inf" if math.isinf(self.psnr) and self.psnr > 0 else f"{self.psnr:.2f}"
        return (f"{self.width}x{self.height}  PSNR {psnr} dB  RMSE {self.rmse:.6g}  "
                f"max |diff| {self.max_abs:.6g}  over threshold {100.0 * self.frac_over:.3f}%")


def _as_image(x, label: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 2:
        x = x[:, :, None]
    if x.ndim != 3:
        raise ValueError(f"image {label} must be (H, W) or (H, W, C), got shape {x.shape}")
    return x


def _difference(a, b) -> np.ndarray:
    """Per-element difference d, (H, W, C) float64, with the non-finite rule above."""
    a = _as_image(a, "A")
    b = _as_image(b, "B")
    if a.shape[:2] != b.shape[:2]:
        raise ImageError(f"size mismatch: A is {a.shape[1]}x{a.shape[0]}, "
                         f"B is {b.shape[1]}x{b.shape[0]}")
    if a.shape[2] != b.shape[2]:
        raise ImageError(f"channel mismatch: A has {a.shape[2]} channels, B has {b.shape[2]}")
    finite = np.isfinite(a) & np.isfinite(b)
    with np.errstate(invalid="ignore"):
        d = np.where(finite, np.abs(a - b), 1.0)
    same = ~finite & ((a == b) | (np.isnan(a) & np.isnan(b)))
    d[same] = 0.0
    return d


def compare_arrays(a, b, threshold: float = DEFAULT_THRESHOLD) -> Metrics:
    """Metrics between two (H, W, 3) (or (H, W, C), or (H, W)) float arrays.

    Values are compared as given (same encoding assumed); peak value 1.0.
    Raises :class:`ImageError` ``"size mismatch: A is WxH, B is WxH"`` when the sizes
    differ.
    """
    d = _difference(a, b)
    h, w = d.shape[:2]
    mse = float(np.mean(d * d)) if d.size else 0.0
    psnr = math.inf if mse == 0.0 else 10.0 * math.log10(1.0 / mse)
    max_abs = float(d.max()) if d.size else 0.0
    frac = float(np.mean(d.max(axis=2) > threshold)) if d.size else 0.0
    return Metrics(psnr=psnr, rmse=math.sqrt(mse), max_abs=max_abs, frac_over=frac,
                   width=int(w), height=int(h))


def _comparable(image: image_io.Image, other: image_io.Image) -> np.ndarray:
    if image.encoding == "linear" and other.encoding == "srgb":
        return image_io.srgb_encode(np.clip(image.rgb, 0.0, 1.0))
    return image.rgb


def load_comparable(path_a, path_b) -> tuple[np.ndarray, np.ndarray]:
    """Read two image files as (H, W, 3) arrays in the space they are compared in (see
    the module docstring).  Raises :class:`ImageError` for unreadable files."""
    a = image_io.read_image(path_a)
    b = image_io.read_image(path_b)
    return _comparable(a, b), _comparable(b, a)


def compare_files(path_a, path_b, threshold: float = DEFAULT_THRESHOLD) -> Metrics:
    """Metrics between two image files (RGB only), compared in the space described in the
    module docstring: PNG/PNG encoded, EXR/EXR linear, PNG/EXR encoded with the EXR
    clipped to [0, 1] and sRGB-encoded.  Raises :class:`ImageError` for unreadable files
    and size mismatches.
    """
    return compare_arrays(*load_comparable(path_a, path_b), threshold)


def diff_image(a, b, saturation: float = DIFF_SATURATION) -> np.ndarray:
    """Heat map of the per-pixel max-channel difference, (H, W, 3) float32, linear RGB.

    With ``t = clip(max_c d / saturation, 0, 1)`` (d as in the module docstring)::

        R = clip(3t, 0, 1),  G = clip(3t - 1, 0, 1),  B = clip(3t - 2, 0, 1)

    black (equal) -> red -> yellow -> white (a difference of ``saturation``, default
    0.1, or more).  Ready for :func:`cgrender.film.image_io.write_png`.
    """
    t = np.clip(_difference(a, b).max(axis=2) / saturation, 0.0, 1.0)
    ramp = np.stack([3.0 * t, 3.0 * t - 1.0, 3.0 * t - 2.0], axis=2)
    return np.clip(ramp, 0.0, 1.0).astype(np.float32)


def within_tolerance(m: Metrics, min_psnr: float | None = None, max_abs: float | None = None,
                     max_frac: float | None = None) -> bool:
    """True when every bound given holds: ``psnr >= min_psnr``, ``max_abs <= max_abs``,
    ``frac_over <= max_frac``.  With no bound given the images must be identical
    (``max_abs == 0``), so a forgotten tolerance never passes silently.
    """
    if min_psnr is None and max_abs is None and max_frac is None:
        return m.max_abs == 0.0
    ok = True
    if min_psnr is not None:
        ok &= m.psnr >= min_psnr
    if max_abs is not None:
        ok &= m.max_abs <= max_abs
    if max_frac is not None:
        ok &= m.frac_over <= max_frac
    return bool(ok)
