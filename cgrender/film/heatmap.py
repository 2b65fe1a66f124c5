"""Heat maps of per-pixel counts for a PNG: the tracer's ``cost`` AOV and the
rasterizer's ``overdraw`` AOV (``--heatmap`` of ``cgrender trace`` and ``cgrender raster``)."""
from __future__ import annotations

import numpy as np

from .image_io import srgb_decode

# a perceptually ordered ramp (dark blue -> purple -> orange -> pale yellow), sRGB-encoded
# control points at 0, 1/4, 1/2, 3/4, 1, like the "inferno"/"plasma" family
_RAMP_SRGB = np.array([[0.00, 0.00, 0.02],
                       [0.25, 0.05, 0.50],
                       [0.70, 0.15, 0.40],
                       [0.98, 0.55, 0.05],
                       [0.99, 0.99, 0.75]])


def heat_map(cost: np.ndarray, vmax: float | None = None) -> np.ndarray:
    """(H, W) costs -> (H, W, 3) float32 *linear* RGB of a heat map, for Film-style PNG
    writing (which sRGB-encodes): 0 is near black, ``vmax`` and above pale yellow,
    interpolated along :data:`_RAMP_SRGB` in sRGB.  ``vmax`` defaults to the 99th
    percentile of the non-zero costs (a few extreme pixels do not wash the picture out)."""
    c = np.asarray(cost, np.float64)
    if vmax is None:
        nz = c[c > 0]
        vmax = float(np.percentile(nz, 99)) if nz.size else 1.0
    vmax = max(float(vmax), 1e-12)
    u = np.clip(c / vmax, 0.0, 1.0) * (len(_RAMP_SRGB) - 1)
    i = np.minimum(u.astype(np.int64), len(_RAMP_SRGB) - 2)
    f = (u - i)[..., None]
    srgb = _RAMP_SRGB[i] * (1.0 - f) + _RAMP_SRGB[i + 1] * f
    # decoded, so that writing the PNG (which sRGB-encodes) gives back these very colours
    return np.asarray(srgb_decode(srgb), np.float32)
