"""Traversal cost per pixel: the ``cost`` AOV (``--aov cost``) and its heat map.

For every camera sample of a pixel (the very rays of the render: rays.sample_position,
rays.camera_ray), the closest-hit search over the scene's triangles is run once more
with counters (accel.closest_hit_cost), and the pixel's cost is the mean over its
samples of::

    cost = nodes visited + triangles tested + analytic spheres tested

- nodes: 8-wide BVH nodes slab-tested, or KD-tree nodes entered (0 for brute force);
- triangles: ray-triangle tests (brute force tests every triangle; a KD-tree triangle
  referenced by several leaves the ray crosses counts once per leaf);
- spheres: the analytic spheres, each tested by every ray (there is no structure over
  them).

Only the camera ray's first search counts: rays past alpha-cut texels, secondary and
shadow rays, and sphere-traced implicits and points are not counted.  A pixel whose ray
hits a triangle has cost >= 1 (at least that triangle was tested); a miss can cost 0
(the ray missed the root box).  The picture shows where a structure works hard: silhouettes
and grazing angles, where many boxes overlap the ray (the textbook's BVH-vs-KD-tree story).

:func:`heat_map` turns the buffer into colours for a PNG (``cgrender trace --heatmap``).
"""
from __future__ import annotations

import numpy as np

from ...accel import closest_hit_cost, new_scratch
from ...core.jit import band, hot
from ...core.parallel import run_ranges, split
from ...film.image_io import srgb_decode
from .rays import camera_ray, sample_position


@hot
def _cost_row(y, view, settings, scene, out, scratch):
    """Cost of the samples s_first..s_last-1 of every pixel of row y, summed and
    weighted 1 / spp (the colour's rule: passes over disjoint sample ranges add up to the
    mean over all spp), into ``out[y - settings.row0]`` (see the module docstring)."""
    mesh = scene.mesh
    accel = scene.accel
    n_spheres = scene.spheres.radius.shape[0]
    spp = settings.spp
    s_first = settings.s_first
    s_last = spp if settings.s_last < 0 else settings.s_last
    inv = 1.0 / spp      # like colour: passes over disjoint sample ranges add up
    for x in range(view.width):
        total = 0
        for s in range(s_first, s_last):
            px, py = sample_position(x, y, s, spp, settings.seed, view.width)
            ox, oy, oz, dx, dy, dz, t0, t1 = camera_ray(view, px, py)
            _tri, _t, _b1, _b2, nodes, tests = closest_hit_cost(
                accel, mesh.positions, mesh.indices, ox, oy, oz, dx, dy, dz, t0, t1, scratch)
            total += nodes + tests + n_spheres
        out[y - settings.row0, x] = np.float32(total * inv)


@band
def cost_rows(y_first, y_last, view, settings, scene, out):
    """Rows y_first..y_last-1 of the cost AOV into ``out`` ((rows, width) float32, row y
    at ``y - settings.row0``), without the GIL (bands run on several threads)."""
    scratch = new_scratch(scene.accel)
    for y in range(y_first, y_last):
        _cost_row(y, view, settings, scene, out, scratch)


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


def trace_cost(view, settings, scene, row0: int, n_rows: int) -> np.ndarray:
    """The cost AOV of image rows row0..row0+n_rows-1 -> (n_rows, width) float32
    (``settings.row0`` must be row0)."""
    out = np.zeros((n_rows, view.width), np.float32)
    run_ranges(cost_rows, split(n_rows, 16, row0), (view, settings, scene, out))
    return out
