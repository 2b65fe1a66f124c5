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

:func:`cgrender.film.heatmap.heat_map` turns the buffer into colours for a PNG
(``cgrender trace --heatmap``).
"""
from __future__ import annotations

import numpy as np

from ...accel import closest_hit_cost, new_scratch
from ...core.jit import band, hot
from ...core.parallel import run_ranges, split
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


def trace_cost(view, settings, scene, row0: int, n_rows: int) -> np.ndarray:
    """The cost AOV of image rows row0..row0+n_rows-1 -> (n_rows, width) float32
    (``settings.row0`` must be row0)."""
    out = np.zeros((n_rows, view.width), np.float32)
    run_ranges(cost_rows, split(n_rows, 16, row0), (view, settings, scene, out))
    return out
