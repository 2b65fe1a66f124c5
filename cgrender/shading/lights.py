"""Light sources as seen from a surface point: direction to the light and irradiance.

Lights are arrays (see :class:`cgrender.scene.arrays.Lights`), dispatched on ``kind``:

- ambient:      contributes ``ka * I_a`` only (no direction);
- point:        l = (x_light - p) / r,  E = I / r^2  (inverse-square falloff, r = |x_light - p|);
- directional:  l = -direction,         E = I       (no falloff; ``direction`` is where light
  travels).
- area:         a one-sided rectangle (centre ``position``, edges u, v, emitting towards
                n = ``direction`` = u x v / |u x v|), the uniform average over its surface of
                points x that shine like point lights with a Lambertian (cosine) emitter:
                l = (x - p) / r,  E = I max(0, n . (p - x) / r) / r^2.
                Here x = ``position[i]``: the rasterizer passes the centre (a point light
                with that cosine), the ray tracer a stratified point of the rectangle for
                each camera sample (backends/trace/rays.py), so spp samples average the
                rectangle into soft shadows.
"""
from __future__ import annotations

import math

from ..core.jit import hot_inline
from ..scene.arrays import LIGHT_AREA, LIGHT_DIRECTIONAL, LIGHT_POINT


@hot_inline
def light_incidence(lights, i, px, py, pz):
    """Unit direction from p towards light i of ``lights`` (scene.arrays.Lights), the
    distance to it and its irradiance E.

    Returns ``(lx, ly, lz, dist, er, eg, eb)``; dist is +inf for directional lights and
    E is zero for ambient lights (they carry no direction).  Inlined into its two
    callers (shade.shade_point_lit and the tracer's shadow rays): a call per light
    per shading point cost more than the arithmetic.
    """
    kind = lights.kind
    position = lights.position
    direction = lights.direction
    intensity = lights.intensity
    k = kind[i]
    if k == LIGHT_POINT or k == LIGHT_AREA:
        dx = position[i, 0] - px
        dy = position[i, 1] - py
        dz = position[i, 2] - pz
        r2 = dx * dx + dy * dy + dz * dz
        if r2 <= 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        # one division per light: the direction and the falloff from 1 / r
        r = math.sqrt(r2)
        inv_r = 1.0 / r
        lx = dx * inv_r
        ly = dy * inv_r
        lz = dz * inv_r
        f = inv_r * inv_r
        if k == LIGHT_AREA:
            # Lambertian emitter: cos of the angle at the light, 0 behind its back
            f *= max(0.0, -(lx * direction[i, 0] + ly * direction[i, 1] + lz * direction[i, 2]))
        return lx, ly, lz, r, intensity[i, 0] * f, intensity[i, 1] * f, intensity[i, 2] * f
    if k == LIGHT_DIRECTIONAL:
        return (-direction[i, 0], -direction[i, 1], -direction[i, 2], math.inf,
                intensity[i, 0], intensity[i, 1], intensity[i, 2])
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
