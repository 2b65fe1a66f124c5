"""The Blinn-Phong reflection model, per light.

::

    L = ka * I_a  +  sum over lights of  [ kd * E * max(0, n.l)  +  ks * E * max(0, n.h)^p ]

    h = (v + l) / |v + l|,   E = I / r^2 (point) or I (directional)

n is the unit shading normal, v the unit direction from the point to the eye, l the unit
direction to the light, all in world space; colours are linear RGB.

One refinement over the textbook formula: the specular term is counted only where the
light is in front of the surface (n.l > 0).  Without it a light just behind a surface
seen from the front leaks a highlight through it.
"""
from __future__ import annotations

import math

from ..core.constants import HALF_VECTOR_EPS
from ..core.jit import jit_inline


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
    s = ndh ** p
    return dr + ksr * er * s, dg + ksg * eg * s, db + ksb * eb * s
