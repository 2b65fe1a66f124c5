"""The Blinn-Phong reflection model, per light.

::

    L = ka * I_a  +  sum over lights of  [ kd * E * max(0, n.l)  +  ks * E * max(0, n.h)^p ]

    h = (v + l) / |v + l|,   E = I / r^2 (point) or I (directional)

n is the unit shading normal, v the unit direction from the point to the eye, l the unit
direction to the light, all in world space; colours are linear RGB.

One refinement over the textbook formula: the specular term is counted only where the
light is in front of the surface (n.l > 0).  Without it a light just behind a surface
seen from the front leaks a highlight through it.

The power (n.h)^p of an integral exponent p <= MAX_INT_EXPONENT (shininess 32, 64, ...,
the usual case) is taken by binary exponentiation (:func:`specular_power`): about
log2(p) squarings instead of a libm ``pow`` call, which was a third of the rasterizer's
fragment stage (measured).  A squaring doubles the relative error it is given, so the
result is within about 2 p 2^-53 of the exact power (2.3e-13 at p = 1024), far under
the 8-bit output's 2e-3; other exponents use ``pow``.
"""
from __future__ import annotations

import math

from ..core.constants import HALF_VECTOR_EPS
from ..core.jit import jit_inline

MAX_INT_EXPONENT = 1024


@jit_inline
def specular_power(x, p):
    """x^p for x in (0, 1]: squarings for an integral 0 <= p <= MAX_INT_EXPONENT, else
    ``pow`` (module docstring)."""
    if 0.0 <= p <= MAX_INT_EXPONENT and p == math.floor(p):
        e = int(p)
        r = 1.0
        while e != 0:
            if e & 1:
                r *= x
            x *= x
            e >>= 1
        return r
    return x ** p


@jit_inline
def blinn_phong_light(kdr, kdg, kdb, ksr, ksg, ksb, p,
                      nx, ny, nz, vx, vy, vz, lx, ly, lz, er, eg, eb):
    """Diffuse + specular radiance from one light: returns (r, g, b)."""
    ndl = nx * lx + ny * ly + nz * lz
    if ndl <= 0.0:
        return 0.0, 0.0, 0.0
    dr = kdr * er * ndl
    dg = kdg * eg * ndl
    db = kdb * eb * ndl
    if ksr == 0.0 and ksg == 0.0 and ksb == 0.0:
        return dr, dg, db
    hx = vx + lx
    hy = vy + ly
    hz = vz + lz
    hn = math.sqrt(hx * hx + hy * hy + hz * hz)
    if hn < HALF_VECTOR_EPS:
        return dr, dg, db
    ndh = (nx * hx + ny * hy + nz * hz) / hn
    if ndh <= 0.0:
        return dr, dg, db
    s = specular_power(ndh, p)
    return dr + ksr * er * s, dg + ksg * eg * s, db + ksb * eb * s
