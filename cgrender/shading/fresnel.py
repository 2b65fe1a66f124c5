"""Mirror reflection, Snell refraction and the exact dielectric Fresnel equations.

Directions are unit 3-tuples; ``d`` travels towards the surface, ``n`` is the unit normal
on the side the ray comes from (d . n < 0).

::

    reflect:   r = d - 2 (d . n) n
    refract:   eta = n1 / n2,  cos_i = -d . n,  sin2_t = eta^2 (1 - cos_i^2)
               t = eta d + (eta cos_i - sqrt(1 - sin2_t)) n        (Snell: n1 sin_i = n2 sin_t)
               total internal reflection when sin2_t > 1
    Fresnel (unpolarised light, exact for a dielectric interface):
               r_s = (n1 cos_i - n2 cos_t) / (n1 cos_i + n2 cos_t)
               r_p = (n2 cos_i - n1 cos_t) / (n2 cos_i + n1 cos_t)
               F   = (r_s^2 + r_p^2) / 2        (F = 1 under total internal reflection)
    at normal incidence F = ((n1 - n2) / (n1 + n2))^2, e.g. 0.04 for glass (n = 1.5) in air.

Schlick's approximation F = F0 + (1 - F0)(1 - cos)^5 is provided for comparison; the
ray tracer uses the exact form.
"""
from __future__ import annotations

import math

from ..core.jit import jit, jit_inline


@jit_inline
def reflect(dx, dy, dz, nx, ny, nz):
    """r = d - 2 (d . n) n."""
    k = 2.0 * (dx * nx + dy * ny + dz * nz)
    return dx - k * nx, dy - k * ny, dz - k * nz


@jit
def refract(dx, dy, dz, nx, ny, nz, eta):
    """Refracted direction for eta = n1 / n2: (ok, tx, ty, tz); ok False under total
    internal reflection (the direction is then meaningless)."""
    cos_i = -(dx * nx + dy * ny + dz * nz)
    sin2_t = eta * eta * (1.0 - cos_i * cos_i)
    if sin2_t > 1.0:
        return False, 0.0, 0.0, 0.0
    k = eta * cos_i - math.sqrt(1.0 - sin2_t)
    return True, eta * dx + k * nx, eta * dy + k * ny, eta * dz + k * nz


@jit
def fresnel_dielectric(cos_i, n1, n2):
    """Unpolarised Fresnel reflectance of a smooth dielectric interface (exact).

    cos_i: cosine of the incidence angle (>= 0) on the n1 side.  Returns 1 under total
    internal reflection.
    """
    cos_i = min(max(cos_i, 0.0), 1.0)
    sin_t = n1 / n2 * math.sqrt(max(0.0, 1.0 - cos_i * cos_i))
    if sin_t >= 1.0:
        return 1.0
    cos_t = math.sqrt(max(0.0, 1.0 - sin_t * sin_t))
    rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t)
    rp = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t)
    return 0.5 * (rs * rs + rp * rp)


@jit
def fresnel_schlick(cos_i, n1, n2):
    """Schlick's approximation F0 + (1 - F0)(1 - cos)^5, F0 = ((n1 - n2)/(n1 + n2))^2,
    with the cosine taken on the denser side and 1 under total internal reflection."""
    f0 = ((n1 - n2) / (n1 + n2)) ** 2
    c = min(max(cos_i, 0.0), 1.0)
    if n1 > n2:
        sin2_t = (n1 / n2) ** 2 * (1.0 - c * c)
        if sin2_t >= 1.0:
            return 1.0
        c = math.sqrt(1.0 - sin2_t)
    return f0 + (1.0 - f0) * (1.0 - c) ** 5
