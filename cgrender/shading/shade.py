"""The single shading entry both backends call.

``shade_point`` evaluates Blinn-Phong (see :mod:`cgrender.shading.blinn_phong`) at a
world-space point for one material over every light, plus the material's emitted
radiance ke (L = ke + Blinn-Phong; ke = 0 for non-emitters).  ``visibility[i]`` (an RGB
transmittance) scales light i's contribution (1 = unoccluded, 0 = in shadow, a colour
when the light shines through a transmissive occluder): the rasterizer passes ones, the
ray tracer its shadow-ray results, so the two backends share one lighting model and
cannot drift apart.

The light loop itself is :func:`shade_lit`, which takes every material value (ka, kd,
ks, exponent, ke) as a number: ``shade_point_lit`` calls it with ka from the material
arrays, and the rasterizer's fragment stage inlines it (LLVM does), with the values it
caches per material, so its per-sample loop makes no call at all.
"""
from __future__ import annotations

import numpy as np

from ..core.jit import fused, hot, hot_callee
from ..scene.arrays import LIGHT_AMBIENT
from .blinn_phong import blinn_phong_light
from .lights import light_incidence


@hot
def shade_point(materials, m, lights, visibility, px, py, pz, nx, ny, nz, vx, vy, vz):
    """Radiance (r, g, b) leaving p towards the eye.

    materials : scene.arrays.Materials; m : material index; lights : scene.arrays.Lights;
    visibility : (l, 3) float, per light.
    p : world position; n : unit shading normal (already facing the viewer);
    v : unit direction from p to the eye.
    """
    kd = materials.kd
    ks = materials.ks
    ke = materials.ke
    f8 = np.float64
    return shade_point_colors(materials, m, f8(kd[m, 0]), f8(kd[m, 1]), f8(kd[m, 2]),
                              f8(ks[m, 0]), f8(ks[m, 1]), f8(ks[m, 2]),
                              f8(ke[m, 0]), f8(ke[m, 1]), f8(ke[m, 2]),
                              lights, visibility, px, py, pz, nx, ny, nz, vx, vy, vz)


@hot_callee
def shade_point_colors(materials, m, kdr, kdg, kdb, ksr, ksg, ksb, ker, keg, keb, lights,
                       visibility, px, py, pz, nx, ny, nz, vx, vy, vz):
    """:func:`shade_point` with material m's kd, ks and emission ke given as values
    (textured by textures/surface.py); ka and shininess still come from the material
    arrays.  L = ke + sum over lights of Blinn-Phong (emission is not shadowed)."""
    # float64 colours whatever the caller passes (float() keeps a float32 a float32):
    # shade_point_lit, the big one, then compiles once instead of once per mix of types
    f8 = np.float64
    return shade_point_lit(materials, m, f8(kdr), f8(kdg), f8(kdb), f8(ksr), f8(ksg), f8(ksb),
                           f8(materials.shininess[m]), f8(ker), f8(keg), f8(keb), lights,
                           visibility, px, py, pz, nx, ny, nz, vx, vy, vz)


@hot_callee
def shade_point_lit(materials, m, kdr, kdg, kdb, ksr, ksg, ksb, p, ker, keg, keb, lights,
                    visibility, px, py, pz, nx, ny, nz, vx, vy, vz):
    """:func:`shade_point_colors` with the Blinn-Phong exponent p given too (glTF
    materials whose roughness is textured, textures/surface.surface_pbr); only ka comes
    from the material arrays."""
    ka = materials.ka
    f8 = np.float64     # as the fragment stage passes it: shade_lit compiles once
    return shade_lit(f8(ka[m, 0]), f8(ka[m, 1]), f8(ka[m, 2]), kdr, kdg, kdb,
                     ksr, ksg, ksb, p, ker, keg, keb, lights, visibility,
                     px, py, pz, nx, ny, nz, vx, vy, vz)


@fused
def shade_lit(kar, kag, kab, kdr, kdg, kdb, ksr, ksg, ksb, p, ker, keg, keb, lights,
              visibility, px, py, pz, nx, ny, nz, vx, vy, vz):
    """L = ke + sum over lights of Blinn-Phong, every material value given (ka, kd, ks,
    exponent p, ke): the loop :func:`shade_point_lit` runs.  Inlined by LLVM (@fused),
    so the rasterizer's per-sample loop calls it without passing the Materials bundle;
    compiled once per signature instead of Numba copying its IR into each caller (1.5 s
    of the tracer's compile, first_picture).  One signature: both backends pass every
    value as float64 (the fragment stage from its per-material cache, the tracer through
    :func:`shade_point_lit`), so a trace after a raster compiles it no more."""
    r = ker
    g = keg
    b = keb
    lkind = lights.kind
    lint = lights.intensity
    for i in range(lkind.shape[0]):
        if lkind[i] == LIGHT_AMBIENT:
            r += kar * lint[i, 0]
            g += kag * lint[i, 1]
            b += kab * lint[i, 2]
            continue
        wr = visibility[i, 0]
        wg = visibility[i, 1]
        wb = visibility[i, 2]
        if wr <= 0.0 and wg <= 0.0 and wb <= 0.0:
            continue
        lx, ly, lz, _dist, er, eg, eb = light_incidence(lights, i, px, py, pz)
        cr, cg, cb = blinn_phong_light(kdr, kdg, kdb, ksr, ksg, ksb, p,
                                       nx, ny, nz, vx, vy, vz, lx, ly, lz, er, eg, eb)
        r += wr * cr
        g += wg * cg
        b += wb * cb
    return r, g, b
