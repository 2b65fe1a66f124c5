"""Textured surface attributes: the one place both backends turn (material, uv, footprint,
tangent frame) into the kd, ks and shading normal handed to shading/shade.py.

Per material (``Textures.mat_*`` slots, -1 = none):

- kd, ks: the texture's linear RGB (lookup.sample) replaces the constant;
- ke (emission): the texture's linear RGB multiplies the constant ke;
- alpha (cut-out): the texture's red channel multiplies the constant alpha; a point
  whose alpha * alpha_tex.r < alpha_cutoff is not part of the surface (:func:`is_cut`,
  looked up at the finest level: the cut is a yes/no per point, not a filtered colour);
- glTF materials with a base colour or metallicRoughness texture (``mat_pbr`` row with
  its last entry 1): kd, ks and the exponent are computed per point
  (:func:`surface_pbr`) by the mapping of geometry/file_material.py, from the base colour
  b = baseColorFactor x baseColorTexture x vertex colour, metallic = metallicFactor x
  B and roughness = roughnessFactor x G of the metallicRoughnessTexture (filtered like
  any texture): kd = b (1 - metallic), ks = lerp(0.04, b, metallic), alpha =
  max(roughness, 0.03)^2, shininess = clamp(2 / alpha^2 - 2, 1, 10000);
- vertex colours (linear, scene/arrays.Mesh.colors) multiply kd (for the glTF materials
  above: the base colour, so they tint a metal's highlight too);
- normal map (its tangent-space x, y scaled by ``mat_normal_scale`` before
  normalising, glTF ``normalTexture.scale``), then bump map, perturb the (outward, not
  yet viewer-facing) shading normal (bump.py); a material with both gets the normal map
  first and the bump on top.

Footprints: the rasterizer passes analytic uv derivatives across one sample; the tracer
builds one from a ray cone (:func:`cone_footprint`).
"""
from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload

from ..core.jit import hot, hot_callee, jit_inline
from ..core.vec import cross3, normalize3
from ..geometry.file_material import MAX_SHININESS, MIN_ROUGHNESS
from .bump import (
    bump_normal,
    dual_basis,
    fallback_tangents,
    height_gradient,
    normal_map_normal,
    uv_tangents,
)
from .lookup import sample

# A footprint is stretched by 1 / cos(angle of incidence); limit the stretch so a ray
# grazing a surface exactly does not ask for an infinite footprint.
MIN_FOOTPRINT_COS = 1e-3


@jit_inline
def needs_uv(tex, m):
    """True when material m reads any texture (so uvs and footprints are needed)."""
    return (tex.mat_kd[m] >= 0 or tex.mat_ks[m] >= 0 or tex.mat_bump[m] >= 0
            or tex.mat_normal[m] >= 0 or tex.mat_ke[m] >= 0 or tex.mat_mr[m] >= 0)


@jit_inline
def only_kd_texture(tex, m):
    """True when material m's only texture lookup is kd (no ks, emission,
    metallic-roughness texture nor per-point glTF mapping): then kd is the texture times
    the vertex colour and everything else the material's constants (the backends' fast
    path; bump and normal maps are handled apart)."""
    return (tex.mat_kd[m] >= 0 and tex.mat_ks[m] < 0 and tex.mat_ke[m] < 0
            and tex.mat_mr[m] < 0 and tex.mat_pbr[m, 5] == 0.0)


@jit_inline
def vertex_color(colors, i0, i1, i2, b0, b1, b2):
    """Linear vertex colour at barycentrics (b0, b1, b2) of the triangle (i0, i1, i2);
    white when the mesh has none (``colors`` with zero rows, arrays.NO_COLORS)."""
    if colors.shape[0] == 0:
        return 1.0, 1.0, 1.0
    return (float(b0 * colors[i0, 0] + b1 * colors[i1, 0] + b2 * colors[i2, 0]),
            float(b0 * colors[i0, 1] + b1 * colors[i1, 1] + b2 * colors[i2, 1]),
            float(b0 * colors[i0, 2] + b1 * colors[i1, 2] + b2 * colors[i2, 2]))


@jit_inline
def surface_pbr(tex, m, kdr, kdg, kdb, ksr, ksg, ksb, p, cr, cg, cb, u, v,
                dudx, dvdx, dudy, dvdy):
    """(kd rgb, ks rgb, shininess) at (u, v) of material m, given its (textured) kd, ks
    and exponent p from :func:`surface_colors` and the vertex colour c: kd c, ks, p for
    most materials; for a per-point glTF material (``mat_pbr[m, 5]`` = 1) the
    metallic-roughness mapping of the module docstring, with kd read as the base colour
    texture (constant 1 without one)."""
    pbr = tex.mat_pbr
    if pbr[m, 5] == 0.0:
        return kdr * cr, kdg * cg, kdb * cb, ksr, ksg, ksb, p
    br = float(pbr[m, 0]) * cr
    bg = float(pbr[m, 1]) * cg
    bb = float(pbr[m, 2]) * cb
    if tex.mat_kd[m] >= 0:
        br *= kdr
        bg *= kdg
        bb *= kdb
    metal = float(pbr[m, 3])
    rough = float(pbr[m, 4])
    t = tex.mat_mr[m]
    if t >= 0:
        _r, tg, tb = sample(tex, t, u, v, dudx, dvdx, dudy, dvdy)
        rough *= tg
        metal *= tb
    metal = min(max(metal, 0.0), 1.0)
    a = max(min(rough, 1.0), MIN_ROUGHNESS)
    a = a * a
    p = min(max(2.0 / (a * a) - 2.0, 1.0), MAX_SHININESS)
    d = 1.0 - metal
    f = 0.04 * d
    return (br * d, bg * d, bb * d, f + br * metal, f + bg * metal, f + bb * metal, p)


@hot
def may_cut(alpha_cutoff, m):
    """True when material m has a cut-out (alpha_cutoff > 0): only then is a hit tested.
    alpha_cutoff: Materials.alpha_cutoff."""
    return alpha_cutoff[m] > 0.0


@hot
def is_cut(tex, alpha, alpha_cutoff, m, u, v):
    """True when the point (u, v) of material m is cut away: alpha * alpha_tex(u, v).r
    < alpha_cutoff (alpha_tex at its finest level, no footprint).  alpha, alpha_cutoff:
    Materials.alpha, Materials.alpha_cutoff (passed as arrays so parallel loops, which
    cannot take nested bundles, can call it)."""
    a = float(alpha[m])
    t = tex.mat_alpha[m]
    if t >= 0:
        r, _g, _b = sample(tex, t, u, v, 0.0, 0.0, 0.0, 0.0)
        a *= r
    return a < alpha_cutoff[m]


@hot
def triangle_uv(uvs, indices, tri, b0, b1, b2):
    """uv of triangle ``tri`` at barycentrics (b0, b1, b2)."""
    i0 = indices[tri, 0]
    i1 = indices[tri, 1]
    i2 = indices[tri, 2]
    return (float(b0 * uvs[i0, 0] + b1 * uvs[i1, 0] + b2 * uvs[i2, 0]),
            float(b0 * uvs[i0, 1] + b1 * uvs[i1, 1] + b2 * uvs[i2, 1]))


@jit_inline
def surface_emission(tex, ke, m, u, v, dudx, dvdx, dudy, dvdy):
    """Emitted radiance of material m at (u, v): ke, times its texture where it has one."""
    r = float(ke[m, 0])
    g = float(ke[m, 1])
    b = float(ke[m, 2])
    t = tex.mat_ke[m]
    if t >= 0 and (r != 0.0 or g != 0.0 or b != 0.0):
        tr, tg, tb = sample(tex, t, u, v, dudx, dvdx, dudy, dvdy)
        r *= tr
        g *= tg
        b *= tb
    return r, g, b


@jit_inline
def needs_frame(tex, m):
    """True when material m perturbs the normal (so dp/du, dp/dv are needed)."""
    return tex.mat_bump[m] >= 0 or tex.mat_normal[m] >= 0


@jit_inline
def surface_colors(tex, m, kd, ks, u, v, dudx, dvdx, dudy, dvdy):
    """(kd rgb, ks rgb) of material m at (u, v): textured where it has a texture."""
    kdr = float(kd[m, 0])
    kdg = float(kd[m, 1])
    kdb = float(kd[m, 2])
    ksr = float(ks[m, 0])
    ksg = float(ks[m, 1])
    ksb = float(ks[m, 2])
    t = tex.mat_kd[m]
    if t >= 0:
        kdr, kdg, kdb = sample(tex, t, u, v, dudx, dvdx, dudy, dvdy)
    t = tex.mat_ks[m]
    if t >= 0:
        ksr, ksg, ksb = sample(tex, t, u, v, dudx, dvdx, dudy, dvdy)
    return kdr, kdg, kdb, ksr, ksg, ksb


@hot
def surface_normal(tex, m, nx, ny, nz, dux, duy, duz, dvx, dvy, dvz, u, v,
                   dudx, dvdx, dudy, dvdy):
    """The perturbed unit shading normal of material m (normal map, then bump)."""
    t = tex.mat_normal[m]
    if t >= 0:
        r, g, b = sample(tex, t, u, v, dudx, dvdx, dudy, dvdy)
        nx, ny, nz = normal_map_normal(nx, ny, nz, dux, duy, duz, dvx, dvy, dvz, r, g, b,
                                       float(tex.mat_normal_scale[m]))
    t = tex.mat_bump[m]
    if t >= 0:
        dhdu, dhdv = height_gradient(tex, t, u, v, dudx, dvdx, dudy, dvdy)
        gux, guy, guz, gvx, gvy, gvz = dual_basis(dux, duy, duz, dvx, dvy, dvz)
        nx, ny, nz = bump_normal(nx, ny, nz, gux, guy, guz, gvx, gvy, gvz, dhdu, dhdv,
                                 float(tex.mat_bump_strength[m]))
    return nx, ny, nz


@hot
def cone_footprint(dx, dy, dz, gx, gy, gz, width, dux, duy, duz, dvx, dvy, dvz):
    """uv footprint (du/dx, dv/dx, du/dy, dv/dy) of a ray cone of diameter ``width``
    (world units at the hit) arriving along unit d on a surface with unit normal g.

    The cone's circular cross-section projects onto the tangent plane as an ellipse:
    one axis of length ``width`` perpendicular to d, the other of length
    ``width / |cos theta|`` along d's projection (cos theta = d . g).  Each axis vector e
    maps to uv by the surface gradients of u and v: (du, dv) = (g_u . e, g_v . e).
    """
    c = abs(dx * gx + dy * gy + dz * gz)
    cx, cy, cz = cross3(dx, dy, dz, gx, gy, gz)
    ax, ay, az = normalize3(cx, cy, cz)
    if ax == 0.0 and ay == 0.0 and az == 0.0:
        ax, ay, az, _bx, _by, _bz = fallback_tangents(gx, gy, gz)
    bx, by, bz = cross3(gx, gy, gz, ax, ay, az)
    la = width
    lb = width / max(c, MIN_FOOTPRINT_COS)
    gux, guy, guz, gvx, gvy, gvz = dual_basis(dux, duy, duz, dvx, dvy, dvz)
    dudx = la * (gux * ax + guy * ay + guz * az)
    dvdx = la * (gvx * ax + gvy * ay + gvz * az)
    dudy = lb * (gux * bx + guy * by + guz * bz)
    dvdy = lb * (gvx * bx + gvy * by + gvz * bz)
    return dudx, dvdx, dudy, dvdy


@hot
def tangents_or_fallback(dux, duy, duz, dvx, dvy, dvz, ok, nx, ny, nz):
    """The triangle's (dp/du, dp/dv), or an orthonormal frame around n without uvs."""
    if ok:
        return dux, duy, duz, dvx, dvy, dvz
    return fallback_tangents(nx, ny, nz)


@hot
def triangle_uv_frame(positions, uvs, i0, i1, i2, b0, b1, b2, nx, ny, nz):
    """(u, v, dp/du (3), dp/dv (3)) at barycentrics (b0, b1, b2) of triangle (i0, i1, i2);
    a frame around n when the triangle's uvs are degenerate."""
    u = b0 * uvs[i0, 0] + b1 * uvs[i1, 0] + b2 * uvs[i2, 0]
    v = b0 * uvs[i0, 1] + b1 * uvs[i1, 1] + b2 * uvs[i2, 1]
    dux, duy, duz, dvx, dvy, dvz, ok = uv_tangents(
        float(positions[i0, 0]), float(positions[i0, 1]), float(positions[i0, 2]),
        float(positions[i1, 0]), float(positions[i1, 1]), float(positions[i1, 2]),
        float(positions[i2, 0]), float(positions[i2, 1]), float(positions[i2, 2]),
        float(uvs[i0, 0]), float(uvs[i0, 1]), float(uvs[i1, 0]), float(uvs[i1, 1]),
        float(uvs[i2, 0]), float(uvs[i2, 1]))
    dux, duy, duz, dvx, dvy, dvz = tangents_or_fallback(dux, duy, duz, dvx, dvy, dvz, ok,
                                                        nx, ny, nz)
    return float(u), float(v), dux, duy, duz, dvx, dvy, dvz


def frame_textures(tex):
    """The Textures a kernel passes to :func:`has_frame_map` and :func:`frame_normal`:
    ``tex`` itself, whether or not a material has a bump or normal map.

    It used to be None without such maps, which made the two calls constants and left the
    bump and normal-map code out of the compile; but each kernel then compiled twice, once
    per type (every warm-up, CI run and test suite paid both), while that code costs at
    most about 1.5 s of a cold first render, within the noise of its 45 s raster or 60 s
    trace compile (benchmarks/scenes/first_picture.yaml, CPU time, loaded machine).
    The None case is still handled (a kernel called with None compiles without the
    maps)."""
    return tex


def has_frame_map(ftex, m):
    return ftex is not None and needs_frame(ftex, m)


def frame_normal(ftex, m, nx, ny, nz, dux, duy, duz, dvx, dvy, dvz, u, v,
                 dudx, dvdx, dudy, dvdy):
    if ftex is None:
        return nx, ny, nz
    return surface_normal(ftex, m, nx, ny, nz, dux, duy, duz, dvx, dvy, dvz, u, v,
                          dudx, dvdx, dudy, dvdy)


@overload(has_frame_map, jit_options={"_nrt": False})
def _ov_has_frame_map(ftex, m):
    if isinstance(ftex, types.NoneType):
        return lambda ftex, m: False
    return lambda ftex, m: needs_frame(ftex, m)


@overload(frame_normal, jit_options={"_nrt": False})
def _ov_frame_normal(ftex, m, nx, ny, nz, dux, duy, duz, dvx, dvy, dvz, u, v,
                     dudx, dvdx, dudy, dvdy):
    if isinstance(ftex, types.NoneType):
        def unchanged(ftex, m, nx, ny, nz, dux, duy, duz, dvx, dvy, dvz, u, v,
                      dudx, dvdx, dudy, dvdy):
            return nx, ny, nz
        return unchanged

    def mapped(ftex, m, nx, ny, nz, dux, duy, duz, dvx, dvy, dvz, u, v,
               dudx, dvdx, dudy, dvdy):
        return surface_normal(ftex, m, nx, ny, nz, dux, duy, duz, dvx, dvy, dvz, u, v,
                              dudx, dvdx, dudy, dvdy)
    return mapped


@hot_callee
def traced_triangle_surface(tex, ftex, uvs, positions, indices, index, b1, b2, m, kd, ks, ke,
                            p, cr, cg, cb, dx, dy, dz, gx, gy, gz, nx, ny, nz, width):
    """The tracer's textured attributes at a hit on triangle ``index`` (barycentrics
    b1, b2) of material m (exponent p, vertex colour c there) by a ray along d whose cone
    is ``width`` wide there: (kd rgb, ks rgb, ke rgb, perturbed shading normal,
    shininess).  g, n: geometric and shading normals (unit, not yet flipped to the
    viewer); ``ftex``: frame_textures(tex)."""
    # int64 corners, as the fragment stage passes them: one variant of triangle_uv_frame
    i0 = np.int64(indices[index, 0])
    i1 = np.int64(indices[index, 1])
    i2 = np.int64(indices[index, 2])
    u, v, dux, duy, duz, dvx, dvy, dvz = triangle_uv_frame(
        positions, uvs, i0, i1, i2, 1.0 - b1 - b2, b1, b2, nx, ny, nz)
    dudx, dvdx, dudy, dvdy = cone_footprint(dx, dy, dz, gx, gy, gz, width,
                                            dux, duy, duz, dvx, dvy, dvz)
    kdr, kdg, kdb, ksr, ksg, ksb = surface_colors(tex, m, kd, ks, u, v, dudx, dvdx,
                                                  dudy, dvdy)
    kdr, kdg, kdb, ksr, ksg, ksb, p = surface_pbr(tex, m, kdr, kdg, kdb, ksr, ksg, ksb, p,
                                                  cr, cg, cb, u, v, dudx, dvdx, dudy, dvdy)
    ker, keg, keb = surface_emission(tex, ke, m, u, v, dudx, dvdx, dudy, dvdy)
    if has_frame_map(ftex, m):
        nx, ny, nz = frame_normal(ftex, m, nx, ny, nz, dux, duy, duz, dvx, dvy, dvz, u, v,
                                  dudx, dvdx, dudy, dvdy)
    return kdr, kdg, kdb, ksr, ksg, ksb, ker, keg, keb, nx, ny, nz, p
