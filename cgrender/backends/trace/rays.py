"""Camera rays and pixel sampling for the ray tracer.

The camera model is the rasterizer's (see core/transform.py): pixel (x, y) has its centre
at (x + 0.5, y + 0.5), row 0 is the top; a film point (px, py) maps to
NDC ``sx = 2 px / W - 1``, ``sy = 1 - 2 py / H`` and

    perspective:   o = eye,  d = normalize(forward + sx tan(fov/2) aspect right + sy tan(fov/2) up)
    orthographic:  o = eye + sx (h/2) aspect right + sy (h/2) up,  d = forward

Primary rays are limited to the view volume between the near and far planes
(``t`` from near / (d . forward) to far / (d . forward)), like the rasterizer's clipping.

Sampling (``spp`` = N samples per pixel): N = 1 takes the pixel centre, the rasterizer's
sample position.  N > 1 is stratified and jittered: the pixel is divided into
``k = ceil(sqrt(N))`` columns by ``ceil(N / k)`` rows of strata, sample s takes stratum
``(s mod k, s div k)`` and a uniform random point inside it.  Random numbers are a hash of
(seed, pixel, sample, dimension) (splitmix64), so images do not depend on the number of
threads or the order pixels are rendered in.

Area lights (shading/lights.py) are sampled the same way: for camera sample s of a pixel,
light i takes stratum ``permute(s)`` of the same grid laid over its rectangle (a
pseudo-random permutation per pixel and light, so each pixel sees every light stratum
once and the pixel and light strata are not correlated: a cyclic shift keeps them
correlated and darkens pixels on edges between faces lit from different parts of the
light) and a uniform point inside it; spp = 1 takes the light's centre.
"""
from __future__ import annotations

import math

import numpy as np

from ...core.jit import fused, jit
from ...scene.arrays import LIGHT_AREA, PROJ_ORTHOGRAPHIC

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@jit
def _mix64(z):
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@jit
def random01(seed, pixel, sample, dim):
    """Uniform float64 in [0, 1) from (seed, pixel, sample, dim): splitmix64 finaliser
    applied to a chained hash of the four counters (53 random mantissa bits)."""
    h = _mix64(np.uint64(seed) + _GOLDEN)
    h = _mix64(h ^ (np.uint64(pixel) + _GOLDEN))
    h = _mix64(h ^ (np.uint64(sample) + _GOLDEN))
    h = _mix64(h ^ (np.uint64(dim) + _GOLDEN))
    return float(h >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@jit
def sample_position(x, y, s, spp, seed, width):
    """Film position (px, py) of sample s of pixel (x, y) (see the module docstring)."""
    if spp == 1:
        return x + 0.5, y + 0.5
    cols = int(math.ceil(math.sqrt(spp)))
    rows = (spp + cols - 1) // cols
    pixel = y * width + x
    u = random01(seed, pixel, s, np.int64(0))
    v = random01(seed, pixel, s, np.int64(1))
    return x + (s % cols + u) / cols, y + (s // cols + v) / rows


@jit
def permute(i, n, key):
    """Element i of a pseudo-random permutation of 0..n-1 chosen by ``key`` (uint64).

    Cycle-walking over a bijection of [0, 2^w), 2^w >= n: XOR with key bits, multiply by
    an odd number, xorshift right, each invertible modulo 2^w; values >= n are mapped
    again until one lands in [0, n) (the walk stays on i's cycle, so it ends)."""
    if n <= 1:
        return np.int64(0)
    w = 1
    while (1 << w) < n:
        w += 1
    mask = np.uint64((1 << w) - 1)
    half = np.uint64(max(1, w // 2))
    k1 = key & mask
    k2 = (_mix64(key) | np.uint64(1)) & mask
    x = np.uint64(i)
    while True:
        x = (x ^ k1) & mask
        x = (x * k2) & mask
        x ^= x >> half
        x = (x * np.uint64(0x2C1B3C6D) + np.uint64(0x297A2D39)) & mask
        x ^= x >> half
        if x < np.uint64(n):
            return np.int64(x)


@jit
def light_sample(x, y, s, spp, seed, width, light):
    """Point (a, b) in [0, 1)^2 of area light ``light`` for sample s of pixel (x, y); the
    light's point is centre + (a - 1/2) u + (b - 1/2) v (module docstring)."""
    if spp == 1:
        return 0.5, 0.5
    cols = int(math.ceil(math.sqrt(spp)))
    rows = (spp + cols - 1) // cols
    pixel = y * width + x
    dim = 2 + 3 * light           # dims 0, 1 are the pixel jitter
    key = _mix64(np.uint64(seed) * _GOLDEN + np.uint64(pixel) * _M1 + np.uint64(dim))
    j = permute(s, spp, key)
    return ((j % cols + random01(seed, pixel, s, dim + 1)) / cols,
            (j // cols + random01(seed, pixel, s, dim + 2)) / rows)


@fused
def place_area_lights(area_lights, lpos, x, y, s, spp, seed, width):
    """Set ``lpos[i]`` (a sample's light positions) to the point of each area light i that
    sample s of pixel (x, y) sees: centre + (a - 1/2) u + (b - 1/2) v, (a, b) from
    :func:`light_sample`.  ``area_lights``: the scene's Lights, or None when none is an
    area light (the positions stay the point lights', and this compiles to nothing)."""
    if area_lights is None:
        return
    kind = area_lights.kind
    centre = area_lights.position
    u = area_lights.u
    v = area_lights.v
    for i in range(kind.shape[0]):
        if kind[i] == LIGHT_AREA:
            a, b = light_sample(x, y, s, spp, seed, width, i)
            for c in range(3):
                lpos[i, c] = (centre[i, c] + (a - 0.5) * np.float64(u[i, c])
                              + (b - 0.5) * np.float64(v[i, c]))


@jit
def camera_ray(view, px, py):
    """Primary ray through film point (px, py) of ``view`` (scene.arrays.View):
    (ox, oy, oz, dx, dy, dz, t_min, t_max)."""
    eye = view.eye
    right = view.right
    up = view.up
    forward = view.forward
    tan_half = view.tan_half
    aspect = view.aspect
    half_height = view.half_height
    near = view.near
    far = view.far
    width = view.width
    height = view.height
    projection = view.projection
    sx = 2.0 * px / width - 1.0
    sy = 1.0 - 2.0 * py / height
    if projection == PROJ_ORTHOGRAPHIC:
        a = sx * half_height * aspect
        b = sy * half_height
        return (eye[0] + a * right[0] + b * up[0], eye[1] + a * right[1] + b * up[1],
                eye[2] + a * right[2] + b * up[2], forward[0], forward[1], forward[2],
                near, far)
    a = sx * tan_half * aspect
    b = sy * tan_half
    dx = forward[0] + a * right[0] + b * up[0]
    dy = forward[1] + a * right[1] + b * up[1]
    dz = forward[2] + a * right[2] + b * up[2]
    inv = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
    dx *= inv
    dy *= inv
    dz *= inv
    cos_f = dx * forward[0] + dy * forward[1] + dz * forward[2]
    return eye[0], eye[1], eye[2], dx, dy, dz, near / cos_f, far / cos_f
