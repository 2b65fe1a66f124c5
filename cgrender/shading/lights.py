"""Light sources as seen from a surface point: direction to the light and irradiance.

Lights are arrays (see :class:`cgrender.scene.arrays.Lights`), dispatched on ``kind``:

- ambient:      contributes ``ka * I_a`` only (no direction);
- point:        l = (x_light - p) / r,  E = I / r^2  (inverse-square falloff, r = |x_light - p|);
- directional:  l = -direction,         E = I       (no falloff; ``direction`` is where light travels).
"""
from __future__ import annotations

import math

from numba import njit

from ..scene.arrays import LIGHT_DIRECTIONAL, LIGHT_POINT


@njit(cache=True)
def light_incidence(kind, position, direction, intensity, i, px, py, pz):
    """Unit direction from p towards light i, the distance to it and its irradiance E.

    Returns ``(lx, ly, lz, dist, er, eg, eb)``; dist is +inf for directional lights and
    E is zero for ambient lights (they carry no direction).
    """
    k = kind[i]
    if k == LIGHT_POINT:
        dx = position[i, 0] - px
        dy = position[i, 1] - py
        dz = position[i, 2] - pz
        r2 = dx * dx + dy * dy + dz * dz
        if r2 <= 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        r = math.sqrt(r2)
        inv_r2 = 1.0 / r2
        return (dx / r, dy / r, dz / r, r,
                intensity[i, 0] * inv_r2, intensity[i, 1] * inv_r2, intensity[i, 2] * inv_r2)
    if k == LIGHT_DIRECTIONAL:
        return (-direction[i, 0], -direction[i, 1], -direction[i, 2], math.inf,
                intensity[i, 0], intensity[i, 1], intensity[i, 2])
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
