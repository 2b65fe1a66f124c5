"""The fragment stage: resolve each pixel's samples from the visibility buffer.

The rasterizer stores, per sample, only the depth and the id of the visible screen
triangle (a visibility buffer).  This pass then shades each visible sample exactly once:
it recomputes the perspective-correct barycentrics at the sample centre, maps them to the
source triangle (clipping may have split it) and interpolates attributes there:

- flat:    one colour per triangle, lit at its centroid with the face normal
           (p1 - p0) x (p2 - p0) normalised;
- gouraud: colours computed at the vertices (vertex normals) and interpolated;
- phong:   position and vertex normal interpolated, the normal renormalised, lit per
           sample.

Textures (textures/surface.py) in flat and phong modes: uvs are interpolated with the
perspective-correct weights, and the footprint is the analytic derivative of the
perspective-correct uv across one sample: the same screen triangle's weights evaluated
at the next sample to the right and below, (du/dx, dv/dx) = uv(x + 1, y) - uv(x, y) and
(du/dy, dv/dy) = uv(x, y + 1) - uv(x, y) (the plane equations extend past the triangle's
edges, so this holds at edge samples too).  Phong mode also applies bump and normal maps
with the source triangle's dp/du, dp/dv.  Gouraud lights the vertices, where no texture
is read: it shows the materials' constant colours.

Vertex colours (scene/arrays.Mesh.colors, linear) multiply kd: interpolated with the
perspective-correct weights in phong mode, taken at the centroid in flat mode, lit at
the vertices in Gouraud mode.  The albedo output is kd times the colour (and texture).

Emission: every fragment adds its material's ke (times its ke texture in flat and phong
modes) to Blinn-Phong (shading/shade.py), so emissive surfaces show as emitters.
Cut-outs are dropped earlier, in the raster stage (rasterize.raster_tiles).

Two-sided lighting as OpenGL's gl_FrontFacing: on a back-facing triangle the normal is
negated (and Gouraud uses the back-side vertex colours), so a surface seen from behind
is lit on the side the viewer sees, and the N AOV faces the viewer.

Batches: at one sample per pixel, Phong pixels (without vertex colours, untextured or
with a kd texture alone) are shaded in batches of up to 64 pixels of a row, stage by
stage over lanes that LLVM vectorises, to the same values as the per-sample path (see
the comment at SPAN).  That is a kernel of its own, :func:`shade_rows_batched`, which
pipeline.render_raster chooses for images of BATCH_MIN_PIXELS pixels or more, so that a
small render compiles only :func:`shade_rows`.

Film rule: colour and albedo are the box-filtered mean of the N x N samples; Z and N are
taken from the front-most sample of the pixel (averaged depths or normals would lie on
no surface).  Background samples contribute the background colour, Z = +inf, N = 0,
albedo = 0.
"""
from __future__ import annotations

import math
import threading

import numpy as np
from numba import prange

from ...core.constants import HALF_VECTOR_EPS, NORMAL_EPS, SUBPIXEL_SCALE
from ...core.jit import (
    band_hot,
    fused,
    hot_callee,
    hot_inline,
    outline,
    outline_lanes,
    parallel,
)
from ...core.vec import normalize3
from ...film.film import store_pixel
from ...scene.arrays import (
    LIGHT_AMBIENT,
    LIGHT_AREA,
    LIGHT_DIRECTIONAL,
    LIGHT_POINT,
    PROJ_ORTHOGRAPHIC,
    TEX_CHECKER,
)
from ...shading.blinn_phong import MAX_INT_EXPONENT
from ...shading.shade import shade_lit, shade_point_colors
from ...textures.lookup import sample, sample_lanes
from ...textures.surface import (
    frame_normal,
    has_frame_map,
    needs_uv,
    only_kd_texture,
    surface_colors,
    surface_emission,
    surface_pbr,
    triangle_uv_frame,
    vertex_color,
)
from .contract import FragmentScratch
from .rasterize import CSLOT_SWAPPED, HALF_SAMPLE, edge_function

FLAT = 0
GOURAUD = 1
PHONG = 2
SHADING_CODES = {"flat": FLAT, "gouraud": GOURAUD, "phong": PHONG}


@hot_inline
def _view_dir(view, px, py, pz):
    """Unit direction from p towards the eye (orthographic: against the view axis)."""
    forward = view.forward
    if view.projection == PROJ_ORTHOGRAPHIC:
        return -forward[0], -forward[1], -forward[2]
    eye = view.eye
    return normalize3(eye[0] - px, eye[1] - py, eye[2] - pz)


@parallel
def vertex_colors(mesh, vertex_material, materials, lights, view):
    """Gouraud: Blinn-Phong at every vertex for both sides, (2, n, 3) float32
    (index 0 with the vertex normal, 1 with its negation)."""
    positions = mesh.positions
    normals = mesh.normals
    colors = mesh.colors
    kd = materials.kd
    ks = materials.ks
    ke = materials.ke
    n = positions.shape[0]
    out = np.zeros((2, n, 3), np.float32)
    for i in prange(n):
        m = vertex_material[i]
        if m < 0:
            continue
        vis = np.ones((lights.kind.shape[0], 3))
        px = positions[i, 0]
        py = positions[i, 1]
        pz = positions[i, 2]
        vx, vy, vz = _view_dir(view, px, py, pz)
        cr, cg, cb = vertex_color(colors, i, i, i, 1.0, 0.0, 0.0)
        for side in range(2):
            s = 1.0 if side == 0 else -1.0
            r, g, b = shade_point_colors(
                materials, m, kd[m, 0] * cr, kd[m, 1] * cg, kd[m, 2] * cb, float(ks[m, 0]),
                float(ks[m, 1]), float(ks[m, 2]), float(ke[m, 0]), float(ke[m, 1]),
                float(ke[m, 2]), lights, vis, px, py, pz, s * normals[i, 0],
                s * normals[i, 1], s * normals[i, 2], vx, vy, vz)
            out[side, i, 0] = r
            out[side, i, 1] = g
            out[side, i, 2] = b
    return out


# --------------------------------------------------------------------------- per-triangle cache
# The fragment stage shades a run of samples of one screen triangle after another (at
# 82k triangles a triangle covers about 14 pixels of a 1080p row span).  What depends on
# the triangle only is loaded once per run into two small scratch arrays (kept in L1):
# the edge-function coefficients, 1/w, the clip slot, the source vertices' attributes,
# the material and the facing sign.  The per-sample arithmetic is unchanged, so the
# image is bit-identical to shading every sample from scratch.
_TI_X = 0          # ti[0:3] fixed-point X of the screen vertices, ti[3:6] Y
_TI_V = 6          # ti[6:9] source vertex indices i0, i1, i2
_TI_MAT = 9
_TI_CSLOT = 10
_TI_SGN = 11       # +1 front-facing, -1 back-facing
_TI_TEX = 12       # 1 when the material reads a texture (and the mode is not Gouraud),
                   # 2 when that is kd alone (surface.only_kd_texture)
_TI_FLAT = 13      # 1 when tf[_TF_FLAT:] holds this triangle's flat colour
_TI_T = 14         # the screen triangle cached (-1: none)
_TI_CMAT = 15      # the material whose constants tf[_TF_M:] hold (-1: none)
_TI_SPAN = 16      # 1 when the triangle's pixels are shaded in batches (_shade_batch)
_TI_K = 17         # batches with a kd texture: ti[17:23] its index, first level, levels,
                   # checker (0 / 1), wrap and filter (the lookup's per-texture arguments)
_TI_B = 23         # shade_rows_batched: the batch whose lanes use this slot
N_TI = 24
_TF_Q = 0          # tf[0:3] 1 / w of the screen vertices
_TF_P = 3          # tf[3:12] source vertex positions, vertex-major
_TF_N = 12         # tf[12:21] source vertex normals
_TF_UV = 21        # tf[21:27] source vertex uvs
_TF_FLAT = 27      # tf[27:36] flat mode: r, g, b, nx, ny, nz, albedo (3)
_TF_M = 36         # tf[36:49] material constants: kd (3), ks (3), shininess, ke (3), ka (3)
_TF_SUV = 49       # textured triangles: tf[49:55] the uv each screen vertex stands for
                   # (u'0, v'0, u'1, ...: the clip slot's map applied to the source uvs)
_TF_DUV = 55       # tf[55:61] one sample's step of D = sum e_i q_i and of
                   # sum e_i q_i u'_i, sum e_i q_i v'_i: x step (3), then y step (3)
_TF_CB = 61        # tf[61:70] clipped triangles: the clip slot's cbary rows (3 x 3)
_TF_EYE = 70       # tf[70:73] the eye, tf[73:76] the view's forward axis, tf[76] 1 for
_TF_FWD = 73       # an orthographic view (set per band)
_TF_ORTHO = 76
_TF_FN = 77        # tf[77:80] batches: the unit face normal (p1 - p0) x (p2 - p0)
N_TF = 80


@hot_inline
def _load_triangle(t, mode, screen, scene, ti, tf):
    """Fill the per-triangle cache (ti int64, tf float64) for screen triangle t."""
    mesh = scene.mesh
    positions = mesh.positions
    normals = mesh.normals
    uvs = mesh.uvs
    indices = mesh.indices
    fx = screen.fx
    fy = screen.fy
    q = screen.q
    for k in range(3):
        ti[_TI_X + k] = fx[t, k]
        ti[_TI_X + 3 + k] = fy[t, k]
        tf[_TF_Q + k] = q[t, k]
    o = screen.source[t]
    mat = mesh.material_id[o]
    ti[_TI_MAT] = mat
    ti[_TI_CSLOT] = screen.cslot[t]
    ti[_TI_SGN] = screen.face[t]
    tex = scene.textures
    ti[_TI_TEX] = 0
    if mode != GOURAUD and needs_uv(tex, mat):
        ti[_TI_TEX] = 2 if only_kd_texture(tex, mat) else 1
    ti[_TI_FLAT] = 0
    ti[_TI_T] = t
    if mat != ti[_TI_CMAT]:   # neighbouring triangles mostly share their material
        ti[_TI_CMAT] = mat
        mats = scene.materials
        for c in range(3):
            tf[_TF_M + c] = mats.kd[mat, c]
            tf[_TF_M + 3 + c] = mats.ks[mat, c]
            tf[_TF_M + 7 + c] = mats.ke[mat, c]
            tf[_TF_M + 10 + c] = mats.ka[mat, c]
        tf[_TF_M + 6] = mats.shininess[mat]
    for k in range(3):
        v = indices[o, k]
        ti[_TI_V + k] = v
        for c in range(3):
            tf[_TF_P + 3 * k + c] = positions[v, c]
            tf[_TF_N + 3 * k + c] = normals[v, c]
        tf[_TF_UV + 2 * k] = uvs[v, 0]
        tf[_TF_UV + 2 * k + 1] = uvs[v, 1]
    if ti[_TI_TEX] != 0:
        _load_footprint(ti, tf, screen.cbary)


@hot_callee
def _load_footprint(ti, tf, cbary):
    """The cached triangle's per-vertex uvs u'_i and the sample steps of the
    footprint's numerators and denominator (:func:`_uv_footprint`).  Compiled and
    called (once per textured triangle run), so it adds nothing to shade_rows' compile."""
    c = ti[_TI_CSLOT]
    for i in range(3):
        for a in range(2):
            if c >= 0:
                val = (cbary[c, i, 0] * tf[_TF_UV + a] + cbary[c, i, 1] * tf[_TF_UV + 2 + a]
                       + cbary[c, i, 2] * tf[_TF_UV + 4 + a])
            elif c == CSLOT_SWAPPED and i > 0:
                val = tf[_TF_UV + 2 * (3 - i) + a]
            else:
                val = tf[_TF_UV + 2 * i + a]
            tf[_TF_SUV + 2 * i + a] = val
    for k in range(6):
        tf[_TF_DUV + k] = 0.0
    for i in range(3):
        # E_ab(P) = (x_b - x_a)(p_y - y_a) - (y_b - y_a)(p_x - x_a) for the edge (a, b)
        # opposite vertex i: its step per sample in x is -(y_b - y_a), in y x_b - x_a
        ia = (i + 1) % 3
        ib = (i + 2) % 3
        q = tf[_TF_Q + i] * SUBPIXEL_SCALE
        sx = -float(ti[_TI_X + 3 + ib] - ti[_TI_X + 3 + ia]) * q
        sy = float(ti[_TI_X + ib] - ti[_TI_X + ia]) * q
        su = tf[_TF_SUV + 2 * i]
        sv = tf[_TF_SUV + 2 * i + 1]
        tf[_TF_DUV] += sx
        tf[_TF_DUV + 1] += sx * su
        tf[_TF_DUV + 2] += sx * sv
        tf[_TF_DUV + 3] += sy
        tf[_TF_DUV + 4] += sy * su
        tf[_TF_DUV + 5] += sy * sv


@hot_inline
def _cached_weights(ti, tf, cbary, px, py):
    """Source-triangle perspective-correct weights at fixed-point sample P of the
    cached triangle (rasterize.perspective_weights, then the clip slot's map)."""
    X0 = ti[_TI_X]
    X1 = ti[_TI_X + 1]
    X2 = ti[_TI_X + 2]
    Y0 = ti[_TI_X + 3]
    Y1 = ti[_TI_X + 4]
    Y2 = ti[_TI_X + 5]
    e12 = float(edge_function(X1, Y1, X2, Y2, px, py)) * tf[_TF_Q]
    e20 = float(edge_function(X2, Y2, X0, Y0, px, py)) * tf[_TF_Q + 1]
    e01 = float(edge_function(X0, Y0, X1, Y1, px, py)) * tf[_TF_Q + 2]
    s = e12 + e20 + e01
    b0 = e12 / s
    b1 = e20 / s
    b2 = e01 / s
    c = ti[_TI_CSLOT]
    if c == CSLOT_SWAPPED:
        b1, b2 = b2, b1
    elif c >= 0:  # a piece of a clipped triangle: map to the source triangle's weights
        m0, m1, m2 = b0, b1, b2
        b0 = m0 * cbary[c, 0, 0] + m1 * cbary[c, 1, 0] + m2 * cbary[c, 2, 0]
        b1 = m0 * cbary[c, 0, 1] + m1 * cbary[c, 1, 1] + m2 * cbary[c, 2, 1]
        b2 = m0 * cbary[c, 0, 2] + m1 * cbary[c, 1, 2] + m2 * cbary[c, 2, 2]
    return b0, b1, b2


@hot_inline
def _lerp3(tf, base, b0, b1, b2, c):
    return b0 * tf[base + c] + b1 * tf[base + 3 + c] + b2 * tf[base + 6 + c]


@hot_inline
def _face_normal(tf):
    """The unit normal of the triangle's source-space corners p0, p1, p2 in tf:
    normalize((p1 - p0) x (p2 - p0)), the flat and fallback normal of both fragment kernels
    (one formula, so the batched kernel matches the per-sample one bit for bit)."""
    e1x = tf[_TF_P + 3] - tf[_TF_P]
    e1y = tf[_TF_P + 4] - tf[_TF_P + 1]
    e1z = tf[_TF_P + 5] - tf[_TF_P + 2]
    e2x = tf[_TF_P + 6] - tf[_TF_P]
    e2y = tf[_TF_P + 7] - tf[_TF_P + 1]
    e2z = tf[_TF_P + 8] - tf[_TF_P + 2]
    return normalize3(e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x)


@hot_inline
def _uv_cached(tf, b0, b1, b2):
    return (b0 * tf[_TF_UV] + b1 * tf[_TF_UV + 2] + b2 * tf[_TF_UV + 4],
            b0 * tf[_TF_UV + 1] + b1 * tf[_TF_UV + 3] + b2 * tf[_TF_UV + 5])


@fused
def _uv_footprint(ti, tf, px_fixed, py_fixed):
    """(du/dx, dv/dx, du/dy, dv/dy): the cached triangle's perspective-correct uv at the
    next sample to the right and below, minus the uv at fixed-point sample P.

    With w_i = E_i(P) q_i (the edge function opposite vertex i times its 1 / w) and u'_i
    the uv vertex i stands for (the clip slot's map applied), u(P) = N_u / D with
    N_u = sum w_i u'_i and D = sum w_i; both are affine in P, so one sample to the
    right they grow by the per-triangle steps dN_u, dD (:func:`_load_footprint`) and

        u(P + x) - u(P) = (dN_u D - N_u dD) / (D (D + dD))

    (the same difference as evaluating the weights at the next sample, with 2 divisions
    instead of 6 and no cancellation).  Inlined by LLVM (@fused: compiled once on its
    own, so no Numba-IR copy in shade_rows' compile): as a call, passing the two cache
    arrays, it cost about 15 ns per textured sample (bench_textures, 1 thread)."""
    X0 = ti[_TI_X]
    X1 = ti[_TI_X + 1]
    X2 = ti[_TI_X + 2]
    Y0 = ti[_TI_X + 3]
    Y1 = ti[_TI_X + 4]
    Y2 = ti[_TI_X + 5]
    w0 = float(edge_function(X1, Y1, X2, Y2, px_fixed, py_fixed)) * tf[_TF_Q]
    w1 = float(edge_function(X2, Y2, X0, Y0, px_fixed, py_fixed)) * tf[_TF_Q + 1]
    w2 = float(edge_function(X0, Y0, X1, Y1, px_fixed, py_fixed)) * tf[_TF_Q + 2]
    d = w0 + w1 + w2
    nu = w0 * tf[_TF_SUV] + w1 * tf[_TF_SUV + 2] + w2 * tf[_TF_SUV + 4]
    nv = w0 * tf[_TF_SUV + 1] + w1 * tf[_TF_SUV + 3] + w2 * tf[_TF_SUV + 5]
    ddx = tf[_TF_DUV]
    ddy = tf[_TF_DUV + 3]
    ix = 1.0 / (d * (d + ddx))
    iy = 1.0 / (d * (d + ddy))
    return ((tf[_TF_DUV + 1] * d - nu * ddx) * ix, (tf[_TF_DUV + 2] * d - nv * ddx) * ix,
            (tf[_TF_DUV + 4] * d - nu * ddy) * iy, (tf[_TF_DUV + 5] * d - nv * ddy) * iy)


@outline
def _textured_material(tex, mats, mat, cr, cg, cb, u, v, dudx, dvdx, dudy, dvdy):
    """(kd rgb times the vertex colour c, ks rgb, shininess, ke rgb) of material mat at
    (u, v) with the given footprint (textures/surface.py: surface_colors, surface_pbr,
    surface_emission).

    Compiled once and called, never inlined (@outline): only textured samples reach it,
    and it makes up to four texture lookups whose cost the call hardly changes, while
    inlined (by Numba) it added about 500 statements to the shade_rows compile (4 s of
    its 15.9 s of CPU, first_picture; 1.8 s compiled on its own).  Kept out of line,
    LLVM also optimises the untextured path of shade_rows without it (the
    _sample_compiled lesson, textures/lookup.py)."""
    kdr, kdg, kdb, ksr, ksg, ksb = surface_colors(tex, mat, mats.kd, mats.ks, u, v,
                                                  dudx, dvdx, dudy, dvdy)
    kdr, kdg, kdb, ksr, ksg, ksb, shin = surface_pbr(
        tex, mat, kdr, kdg, kdb, ksr, ksg, ksb, float(mats.shininess[mat]),
        cr, cg, cb, u, v, dudx, dvdx, dudy, dvdy)
    ker, keg, keb = surface_emission(tex, mats.ke, mat, u, v, dudx, dvdx, dudy, dvdy)
    return kdr, kdg, kdb, ksr, ksg, ksb, shin, ker, keg, keb


@fused
def _shade_sample(sx, sy, view, settings, screen, scene, vis, ti, tf):
    """Colour, shading normal, material and albedo (kd) at sample (sx, sy) of the
    screen triangle cached in (ti, tf) (:func:`_load_triangle`); ``vis`` (l, 3) ones
    (the rasterizer has no shadows).

    Inlined by LLVM (@fused), not by Numba: compiled once on its own, it spares
    shade_rows' compile Numba's deep copy of its IR (about 2 s of CPU; the untextured
    frame is as fast)."""
    mode = settings.mode
    mesh = scene.mesh
    tex = scene.textures
    mats = scene.materials
    vcolors = scene.vcolors
    cbary = screen.cbary
    px_fixed = np.int64(sx) * SUBPIXEL_SCALE + HALF_SAMPLE
    py_fixed = np.int64(sy) * SUBPIXEL_SCALE + HALF_SAMPLE
    b0, b1, b2 = _cached_weights(ti, tf, cbary, px_fixed, py_fixed)
    i0 = ti[_TI_V]
    i1 = ti[_TI_V + 1]
    i2 = ti[_TI_V + 2]
    mat = ti[_TI_MAT]
    sgn = float(ti[_TI_SGN])
    textured = ti[_TI_TEX] != 0
    u = 0.0
    v = 0.0
    dudx = 0.0
    dvdx = 0.0
    dudy = 0.0
    dvdy = 0.0
    tkr = 0.0
    tkg = 0.0
    tkb = 0.0
    if textured:
        u, v = _uv_cached(tf, b0, b1, b2)
        dudx, dvdx, dudy, dvdy = _uv_footprint(ti, tf, px_fixed, py_fixed)
        if ti[_TI_TEX] == 2 and mode != GOURAUD:
            # the kd-alone lookup (used below) made here, where few values are live
            # across its call: after the normal and the view direction it cost about
            # 8 ns more per sample (spills; bench_textures trilinear, 1 thread)
            tkr, tkg, tkb = sample(tex, tex.mat_kd[mat], u, v, dudx, dvdx, dudy, dvdy)

    px = 0.0
    py = 0.0
    pz = 0.0
    if mode == FLAT or mode == PHONG:
        if mode == FLAT:
            b0 = 1.0 / 3.0
            b1 = 1.0 / 3.0
            b2 = 1.0 / 3.0
        px = _lerp3(tf, _TF_P, b0, b1, b2, 0)
        py = _lerp3(tf, _TF_P, b0, b1, b2, 1)
        pz = _lerp3(tf, _TF_P, b0, b1, b2, 2)
    nx = 0.0
    ny = 0.0
    nz = 0.0
    if mode != FLAT:
        nx, ny, nz = normalize3(_lerp3(tf, _TF_N, b0, b1, b2, 0),
                                _lerp3(tf, _TF_N, b0, b1, b2, 1),
                                _lerp3(tf, _TF_N, b0, b1, b2, 2))
    if mode == FLAT or nx * nx + ny * ny + nz * nz < NORMAL_EPS:
        nx, ny, nz = _face_normal(tf)
    if textured and mode == PHONG and has_frame_map(scene.frame_textures, mat):
        u, v, dux, duy, duz, dvx, dvy, dvz = triangle_uv_frame(
            mesh.positions, mesh.uvs, i0, i1, i2, b0, b1, b2, nx, ny, nz)
        nx, ny, nz = frame_normal(scene.frame_textures, mat, nx, ny, nz, dux, duy, duz,
                                  dvx, dvy, dvz, u, v, dudx, dvdx, dudy, dvdy)
    nx *= sgn
    ny *= sgn
    nz *= sgn

    # vertex colours (perspective-correct like uvs; flat: at the centroid) multiply kd
    cr, cg, cb = vertex_color(mesh.colors, i0, i1, i2, b0, b1, b2)
    alr = tf[_TF_M] * cr
    alg = tf[_TF_M + 1] * cg
    alb = tf[_TF_M + 2] * cb
    if mode == GOURAUD:
        side = 0 if sgn > 0.0 else 1
        r = b0 * vcolors[side, i0, 0] + b1 * vcolors[side, i1, 0] + b2 * vcolors[side, i2, 0]
        g = b0 * vcolors[side, i0, 1] + b1 * vcolors[side, i1, 1] + b2 * vcolors[side, i2, 1]
        b = b0 * vcolors[side, i0, 2] + b1 * vcolors[side, i1, 2] + b2 * vcolors[side, i2, 2]
    else:
        vx, vy, vz = _view_dir(view, px, py, pz)
        if textured and ti[_TI_TEX] == 2:
            # kd alone: what surface_colors + surface_pbr + surface_emission give, with
            # the constants from the cache
            alr = tkr * cr
            alg = tkg * cg
            alb = tkb * cb
            ksr = tf[_TF_M + 3]
            ksg = tf[_TF_M + 4]
            ksb = tf[_TF_M + 5]
            shin = tf[_TF_M + 6]
            ker = tf[_TF_M + 7]
            keg = tf[_TF_M + 8]
            keb = tf[_TF_M + 9]
        elif textured:
            alr, alg, alb, ksr, ksg, ksb, shin, ker, keg, keb = _textured_material(
                tex, mats, mat, cr, cg, cb, u, v, dudx, dvdx, dudy, dvdy)
        else:
            ksr = tf[_TF_M + 3]
            ksg = tf[_TF_M + 4]
            ksb = tf[_TF_M + 5]
            shin = tf[_TF_M + 6]
            ker = tf[_TF_M + 7]
            keg = tf[_TF_M + 8]
            keb = tf[_TF_M + 9]
        # one call site: the untextured cases are shade_point(_colors) with these values
        r, g, b = shade_lit(tf[_TF_M + 10], tf[_TF_M + 11], tf[_TF_M + 12],
                            alr, alg, alb, ksr, ksg, ksb, shin, ker, keg, keb, scene.lights,
                            vis, px, py, pz, nx, ny, nz, vx, vy, vz)
    return r, g, b, nx, ny, nz, alr, alg, alb


@hot_inline
def _load_batch_extras(screen, scene, ti, tf):
    """What the batches need of the screen triangle that :func:`_load_triangle` just
    cached (Phong): ti[_TI_SPAN] = 1 when its pixels are shaded in batches, the clip
    slot's cbary rows, the unit face normal and the kd texture's table entries.  Only
    :func:`_batch_row` calls it, so the per-sample kernel compiles none of it."""
    mesh = scene.mesh
    tex = scene.textures
    mat = ti[_TI_MAT]
    c = ti[_TI_CSLOT]
    if c >= 0:
        for i in range(3):
            for j in range(3):
                tf[_TF_CB + 3 * i + j] = screen.cbary[c, i, j]
    # Phong without vertex colours, untextured or with a kd texture alone (no
    # bump or normal map)
    ti[_TI_SPAN] = 0
    if mesh.colors.shape[0] == 0:
        if ti[_TI_TEX] == 0:
            ti[_TI_SPAN] = 1
        elif ti[_TI_TEX] == 2 and not has_frame_map(scene.frame_textures, mat):
            ti[_TI_SPAN] = 1
        if ti[_TI_SPAN] != 0:
            # _shade_sample's fallback normal
            tf[_TF_FN], tf[_TF_FN + 1], tf[_TF_FN + 2] = _face_normal(tf)
        if ti[_TI_TEX] == 2 and ti[_TI_SPAN] != 0:
            k = tex.mat_kd[mat]
            ti[_TI_K] = k
            ti[_TI_K + 1] = tex.first_level[k]
            ti[_TI_K + 2] = tex.n_levels[k]
            ti[_TI_K + 3] = 1 if tex.kind[k] == TEX_CHECKER else 0
            ti[_TI_K + 4] = tex.wrap[k]
            ti[_TI_K + 5] = tex.filter[k]


# --------------------------------------------------------------------------- batches
# At one sample per pixel, the Phong pixels of a row are shaded in batches of up to
# SPAN pixels, one pixel a lane, stage by stage, instead of pixel after pixel
# (:func:`_batch_row`).  The pixels of a batch can belong to any triangles of one
# material: a lane records its column and the slot of its triangle's cache (N_SLOTS);
# batch by batch, the caches give each lane its position, interpolated normal and kd
# (with the texture lookup, :func:`_gather_batch`), then over all lanes at once the
# normals are normalised, the view directions found and each light added
# (:func:`_shade_batch`).  A pixel's shading is a chain of about a dozen dependent
# divisions and square roots: pixel after pixel the CPU waits for each, while the
# batch's loops over lanes have no branches and no calls, so LLVM vectorises them (4
# lanes per AVX2 instruction).  Each lane computes exactly what _shade_sample computes
# for its sample, in the same order (branches become selects of the same values), so
# the image is bit-identical (tests/test_raster_batches.py checks it against the
# per-sample path on every light kind, clipped, swapped and textured triangles).
# Other pixels (Gouraud, flat, supersampling, vertex colours, textures other than kd
# alone, bump and normal maps) take the per-sample path.
SPAN = 64
# rows of the lanes (scratch.lanes[row * SPAN + k] is lane k's value)
_L_P = 0           # position (3)
_L_N = 3           # interpolated normal (3), then the shading normal facing the viewer
_L_V = 6           # unit direction to the eye (3)
_L_KD = 9          # kd (3): the albedo
_L_RGB = 12        # radiance (3)
_L_FN = 15         # the triangle's face normal (3) and facing sign
_L_SGN = 18
_L_XPOS = 19       # the pixel's column
_L_X = 21          # one light: n.h (the base of the specular power), then its power
_L_S = 22
_L_E = 23          # its irradiance (3) and diffuse term (3); 0 where n.l <= 0
_L_D = 26
_L_OK = 29         # 1 where the light adds a specular term, else 0
_L_SLOT = 30       # the slot of the lane's triangle (shade_rows_batched's caches)
_L_TB = _L_V       # textured batches, while gathered: the lane's weights b (3), the
_L_TW = _L_RGB     # unnormalised ones w (3) and their sum (rows the lights use later)
_L_TD = 20
N_LANE = 31
N_LP = 10          # a packed light: kind, position (3), direction (3), intensity (3)


@hot_inline
def _pack_lights(lights, lp):
    """lp[i] = (kind, position, direction, intensity) of light i, as float64."""
    for i in range(lights.kind.shape[0]):
        lp[i, 0] = lights.kind[i]
        for c in range(3):
            lp[i, 1 + c] = lights.position[i, c]
            lp[i, 4 + c] = lights.direction[i, c]
            lp[i, 7 + c] = lights.intensity[i, c]


@outline_lanes
def _gather_batch(nb, y, slots_i, slots_f, lanes, levels):
    """Lanes 0..nb-1 of a batch of row y, each a pixel (column lanes[_L_XPOS]) of the
    screen triangle cached in slot lanes[_L_SLOT] (ti[_TI_SPAN] = 1), all of one
    material: per lane what _shade_sample computes per sample before the normal is
    normalised, with the same operations: position, interpolated normal, face normal
    and facing sign, kd (with the texture lookup).  One call per batch: a row crosses
    a triangle in runs of a few pixels (3.4 on the k=6 benchmark sphere), too short
    for a call and a loop of their own (a call per run took a fifth of the fragment
    stage)."""
    L = SPAN
    py_fixed = np.int64(y) * SUBPIXEL_SCALE + HALF_SAMPLE
    s0 = int(lanes[_L_SLOT * L])
    textured = slots_i[s0, _TI_TEX] != 0
    for k in range(nb):
        s = int(lanes[_L_SLOT * L + k])
        x = int(lanes[_L_XPOS * L + k])
        X0 = slots_i[s, _TI_X]
        X1 = slots_i[s, _TI_X + 1]
        X2 = slots_i[s, _TI_X + 2]
        Y0 = slots_i[s, _TI_X + 3]
        Y1 = slots_i[s, _TI_X + 4]
        Y2 = slots_i[s, _TI_X + 5]
        px_fixed = np.int64(x) * SUBPIXEL_SCALE + HALF_SAMPLE
        w0 = float(edge_function(X1, Y1, X2, Y2, px_fixed, py_fixed)) * slots_f[s, _TF_Q]
        w1 = float(edge_function(X2, Y2, X0, Y0, px_fixed, py_fixed)) * slots_f[s, _TF_Q + 1]
        w2 = float(edge_function(X0, Y0, X1, Y1, px_fixed, py_fixed)) * slots_f[s, _TF_Q + 2]
        d = w0 + w1 + w2
        b0 = w0 / d
        b1 = w1 / d
        b2 = w2 / d
        c = slots_i[s, _TI_CSLOT]
        if c == CSLOT_SWAPPED:
            b1, b2 = b2, b1
        elif c >= 0:
            m0, m1, m2 = b0, b1, b2
            b0 = (m0 * slots_f[s, _TF_CB] + m1 * slots_f[s, _TF_CB + 3]
                  + m2 * slots_f[s, _TF_CB + 6])
            b1 = (m0 * slots_f[s, _TF_CB + 1] + m1 * slots_f[s, _TF_CB + 4]
                  + m2 * slots_f[s, _TF_CB + 7])
            b2 = (m0 * slots_f[s, _TF_CB + 2] + m1 * slots_f[s, _TF_CB + 5]
                  + m2 * slots_f[s, _TF_CB + 8])
        for a in range(3):
            lanes[(_L_P + a) * L + k] = (b0 * slots_f[s, _TF_P + a]
                                         + b1 * slots_f[s, _TF_P + 3 + a]
                                         + b2 * slots_f[s, _TF_P + 6 + a])
            lanes[(_L_N + a) * L + k] = (b0 * slots_f[s, _TF_N + a]
                                         + b1 * slots_f[s, _TF_N + 3 + a]
                                         + b2 * slots_f[s, _TF_N + 6 + a])
            lanes[(_L_FN + a) * L + k] = slots_f[s, _TF_FN + a]
        lanes[_L_SGN * L + k] = float(slots_i[s, _TI_SGN])
        if textured:
            # the weights, for the uvs and footprints below
            lanes[_L_TB * L + k] = b0
            lanes[(_L_TB + 1) * L + k] = b1
            lanes[(_L_TB + 2) * L + k] = b2
            lanes[_L_TW * L + k] = w0
            lanes[(_L_TW + 1) * L + k] = w1
            lanes[(_L_TW + 2) * L + k] = w2
            lanes[_L_TD * L + k] = d
    if textured:
        # _uv_cached and _uv_footprint, into rows the lights use later: run by run of
        # lanes of one triangle, with its constants loaded once, so the loop over a
        # run's lanes vectorises (lane by lane, its loads of the triangle's constants
        # made it about a third of a textured sample's extra cost)
        # (unsigned lane indices: no negative-index wraparound select, which kept
        # the loop from vectorising)
        U = np.uint64(L)
        nbu = np.uint64(nb)
        k = np.uint64(0)
        while k < nbu:
            fs = lanes[np.uint64(_L_SLOT) * U + k]
            e = k + np.uint64(1)
            while e < nbu and lanes[np.uint64(_L_SLOT) * U + e] == fs:
                e += np.uint64(1)
            s = int(fs)
            su0 = slots_f[s, _TF_SUV]
            sv0 = slots_f[s, _TF_SUV + 1]
            su1 = slots_f[s, _TF_SUV + 2]
            sv1 = slots_f[s, _TF_SUV + 3]
            su2 = slots_f[s, _TF_SUV + 4]
            sv2 = slots_f[s, _TF_SUV + 5]
            u0 = slots_f[s, _TF_UV]
            v0 = slots_f[s, _TF_UV + 1]
            u1 = slots_f[s, _TF_UV + 2]
            v1 = slots_f[s, _TF_UV + 3]
            u2 = slots_f[s, _TF_UV + 4]
            v2 = slots_f[s, _TF_UV + 5]
            ddx = slots_f[s, _TF_DUV]
            dux = slots_f[s, _TF_DUV + 1]
            dvx = slots_f[s, _TF_DUV + 2]
            ddy = slots_f[s, _TF_DUV + 3]
            duy = slots_f[s, _TF_DUV + 4]
            dvy = slots_f[s, _TF_DUV + 5]
            for j in range(k, e):
                b0 = lanes[np.uint64(_L_TB) * U + j]
                b1 = lanes[np.uint64(_L_TB + 1) * U + j]
                b2 = lanes[np.uint64(_L_TB + 2) * U + j]
                w0 = lanes[np.uint64(_L_TW) * U + j]
                w1 = lanes[np.uint64(_L_TW + 1) * U + j]
                w2 = lanes[np.uint64(_L_TW + 2) * U + j]
                d = lanes[np.uint64(_L_TD) * U + j]
                nu = w0 * su0 + w1 * su1 + w2 * su2
                nv = w0 * sv0 + w1 * sv1 + w2 * sv2
                ix = 1.0 / (d * (d + ddx))
                iy = 1.0 / (d * (d + ddy))
                lanes[np.uint64(_L_X) * U + j] = b0 * u0 + b1 * u1 + b2 * u2
                lanes[np.uint64(_L_S) * U + j] = b0 * v0 + b1 * v1 + b2 * v2
                lanes[np.uint64(_L_E) * U + j] = (dux * d - nu * ddx) * ix
                lanes[np.uint64(_L_E + 1) * U + j] = (dvx * d - nv * ddx) * ix
                lanes[np.uint64(_L_E + 2) * U + j] = (duy * d - nu * ddy) * iy
                lanes[np.uint64(_L_D) * U + j] = (dvy * d - nv * ddy) * iy
            k = e
        # one material, so one kd texture for all lanes
        # the types textures.lookup.sample passes: one compiled lookup for every caller
        t = np.int64(slots_i[s0, _TI_K])
        first = np.int32(slots_i[s0, _TI_K + 1])
        nlev = np.int32(slots_i[s0, _TI_K + 2])
        checker = slots_i[s0, _TI_K + 3] != 0
        wrap = np.int8(slots_i[s0, _TI_K + 4])
        filt = np.int64(slots_i[s0, _TI_K + 5])
        # all lanes in one call (textures/lookup.sample_lanes): uv and footprint in rows
        # _L_X .. _L_D, kd into rows _L_KD
        sample_lanes(levels.ctypes.data, t, first, nlev, checker, wrap, filt, np.int64(nb),
                     lanes, np.int64(L), np.int64(_L_X), np.int64(_L_KD))
    else:
        kdr = slots_f[s0, _TF_M]
        kdg = slots_f[s0, _TF_M + 1]
        kdb = slots_f[s0, _TF_M + 2]
        for k in range(nb):
            lanes[_L_KD * L + k] = kdr
            lanes[(_L_KD + 1) * L + k] = kdg
            lanes[(_L_KD + 2) * L + k] = kdb


@outline_lanes
def _shade_batch(n, tf, lanes, lp):
    """Radiance (rows _L_RGB) and shading normal (rows _L_N) of lanes 0..n-1 of a batch
    gathered by :func:`_gather_batch`, all of the material whose constants tf[_TF_M:]
    hold; ``lp`` the packed lights (:func:`_pack_lights`).

    Compiled once and called once per batch (@outline_lanes: IEEE divisions and
    no-alias arrays, so its loops vectorise)."""
    L = SPAN
    ortho = tf[_TF_ORTHO] != 0.0
    eyex = tf[_TF_EYE]
    eyey = tf[_TF_EYE + 1]
    eyez = tf[_TF_EYE + 2]
    ovx = -tf[_TF_FWD]
    ovy = -tf[_TF_FWD + 1]
    ovz = -tf[_TF_FWD + 2]
    for k in range(n):
        nx, ny, nz = normalize3(lanes[_L_N * L + k], lanes[(_L_N + 1) * L + k],
                                lanes[(_L_N + 2) * L + k])
        if nx * nx + ny * ny + nz * nz < NORMAL_EPS:
            nx = lanes[_L_FN * L + k]
            ny = lanes[(_L_FN + 1) * L + k]
            nz = lanes[(_L_FN + 2) * L + k]
        sgn = lanes[_L_SGN * L + k]
        lanes[_L_N * L + k] = nx * sgn
        lanes[(_L_N + 1) * L + k] = ny * sgn
        lanes[(_L_N + 2) * L + k] = nz * sgn
        vx = ovx
        vy = ovy
        vz = ovz
        if not ortho:
            vx, vy, vz = normalize3(eyex - lanes[_L_P * L + k],
                                    eyey - lanes[(_L_P + 1) * L + k],
                                    eyez - lanes[(_L_P + 2) * L + k])
        lanes[_L_V * L + k] = vx
        lanes[(_L_V + 1) * L + k] = vy
        lanes[(_L_V + 2) * L + k] = vz
    _batch_lights(n, tf, lanes, lp)


@hot_inline
def _batch_lights(n, tf, lanes, lp):
    """shade_lit over the batch's lanes (visibility one), one light after another:
    per lane the same terms (shading/lights.light_incidence, blinn_phong.blinn_phong_light)
    added in the same order; a term the scalar code skips is added as 0."""
    L = SPAN
    ksr = tf[_TF_M + 3]
    ksg = tf[_TF_M + 4]
    ksb = tf[_TF_M + 5]
    shin = tf[_TF_M + 6]
    has_ks = not (ksr == 0.0 and ksg == 0.0 and ksb == 0.0)
    ker = tf[_TF_M + 7]
    keg = tf[_TF_M + 8]
    keb = tf[_TF_M + 9]
    for k in range(n):
        lanes[_L_RGB * L + k] = ker
        lanes[(_L_RGB + 1) * L + k] = keg
        lanes[(_L_RGB + 2) * L + k] = keb
    squarings = 0.0 <= shin <= MAX_INT_EXPONENT and shin == math.floor(shin)
    for i in range(lp.shape[0]):
        kind = int(lp[i, 0])
        ir = lp[i, 7]
        ig = lp[i, 8]
        ib = lp[i, 9]
        if kind == LIGHT_AMBIENT:
            ar = tf[_TF_M + 10] * ir
            ag = tf[_TF_M + 11] * ig
            ab = tf[_TF_M + 12] * ib
            for k in range(n):
                lanes[_L_RGB * L + k] += ar
                lanes[(_L_RGB + 1) * L + k] += ag
                lanes[(_L_RGB + 2) * L + k] += ab
            continue
        if kind != LIGHT_POINT and kind != LIGHT_AREA and kind != LIGHT_DIRECTIONAL:
            continue        # light_incidence gives no light
        directional = kind == LIGHT_DIRECTIONAL
        area = kind == LIGHT_AREA
        lpx = lp[i, 1]
        lpy = lp[i, 2]
        lpz = lp[i, 3]
        ldx = lp[i, 4]
        ldy = lp[i, 5]
        ldz = lp[i, 6]
        for k in range(n):
            nx = lanes[_L_N * L + k]
            ny = lanes[(_L_N + 1) * L + k]
            nz = lanes[(_L_N + 2) * L + k]
            lx = -ldx
            ly = -ldy
            lz = -ldz
            er = ir
            eg = ig
            eb = ib
            lit = True
            if not directional:
                dx = lpx - lanes[_L_P * L + k]
                dy = lpy - lanes[(_L_P + 1) * L + k]
                dz = lpz - lanes[(_L_P + 2) * L + k]
                r2 = dx * dx + dy * dy + dz * dz
                lit = r2 > 0.0
                inv_r = 1.0 / math.sqrt(r2)
                lx = dx * inv_r
                ly = dy * inv_r
                lz = dz * inv_r
                f = inv_r * inv_r
                if area:
                    f *= max(0.0, -(lx * ldx + ly * ldy + lz * ldz))
                er = ir * f
                eg = ig * f
                eb = ib * f
            ndl = nx * lx + ny * ly + nz * lz
            lit = lit and ndl > 0.0
            hx = lanes[_L_V * L + k] + lx
            hy = lanes[(_L_V + 1) * L + k] + ly
            hz = lanes[(_L_V + 2) * L + k] + lz
            hn = math.sqrt(hx * hx + hy * hy + hz * hz)
            ndh = (nx * hx + ny * hy + nz * hz) / hn
            spec = lit and has_ks and hn >= HALF_VECTOR_EPS and ndh > 0.0
            lanes[_L_X * L + k] = ndh if spec else 0.5
            lanes[_L_S * L + k] = 1.0
            lanes[_L_OK * L + k] = 1.0 if spec else 0.0
            lanes[_L_E * L + k] = er
            lanes[(_L_E + 1) * L + k] = eg
            lanes[(_L_E + 2) * L + k] = eb
            lanes[_L_D * L + k] = lanes[_L_KD * L + k] * er * ndl if lit else 0.0
            lanes[(_L_D + 1) * L + k] = lanes[(_L_KD + 1) * L + k] * eg * ndl if lit else 0.0
            lanes[(_L_D + 2) * L + k] = lanes[(_L_KD + 2) * L + k] * eb * ndl if lit else 0.0
        # blinn_phong.specular_power over the lanes: the same squarings in each
        if has_ks:
            if squarings:
                e = int(shin)
                while e != 0:
                    if e & 1:
                        for k in range(n):
                            lanes[_L_S * L + k] *= lanes[_L_X * L + k]
                    for k in range(n):
                        lanes[_L_X * L + k] *= lanes[_L_X * L + k]
                    e >>= 1
            else:
                for k in range(n):
                    lanes[_L_S * L + k] = lanes[_L_X * L + k] ** shin
        for k in range(n):
            s = lanes[_L_S * L + k]
            dr = lanes[_L_D * L + k]
            dg = lanes[(_L_D + 1) * L + k]
            db = lanes[(_L_D + 2) * L + k]
            if lanes[_L_OK * L + k] != 0.0:
                dr = dr + ksr * lanes[_L_E * L + k] * s
                dg = dg + ksg * lanes[(_L_E + 1) * L + k] * s
                db = db + ksb * lanes[(_L_E + 2) * L + k] * s
            lanes[_L_RGB * L + k] += dr
            lanes[(_L_RGB + 1) * L + k] += dg
            lanes[(_L_RGB + 2) * L + k] += db


@hot_inline
def _store_one_sample(out, y, x, d, r, g, b, sr, sg, sb, nx, ny, nz):
    """Store pixel (x, y) of one sample as shade_rows stores it: the sums of one sample
    (0.0 + value) times 1 / samples = 1.0, and its front-most sample test (depth d, or 0
    when no Z or N AOV is kept) against +inf for Z and N.  Both of shade_rows_batched's
    paths (a batch's lanes, the pixels left to _shade_sample) store through it."""
    zmin = math.inf
    bnx = 0.0
    bny = 0.0
    bnz = 0.0
    if d < zmin:
        zmin = d
        bnx = nx
        bny = ny
        bnz = nz
    store_pixel(out, y, x, 1.0, 0.0 + r, 0.0 + g, 0.0 + b, 0.0 + sr, 0.0 + sg, 0.0 + sb,
                zmin, bnx, bny, bnz)


@outline
def _flush_batch(nb, y, slots_i, slots_f, tf, lanes, lp, levels, zbuf, need_depth, out):
    """Gather the nb lanes recorded (:func:`_gather_batch`), shade them
    (:func:`_shade_batch`, ``tf`` a slot of their material) and store their pixels of
    row y as shade_rows stores a pixel of one sample.  Compiled once and called once
    per batch (@outline)."""
    _gather_batch(np.int64(nb), np.int64(y), slots_i, slots_f, lanes, levels)
    _shade_batch(np.int64(nb), tf, lanes, lp)
    L = SPAN
    for k in range(nb):
        x = int(lanes[_L_XPOS * L + k])
        _store_one_sample(out, y, x, zbuf[y, x] if need_depth else 0.0,
                          lanes[_L_RGB * L + k], lanes[(_L_RGB + 1) * L + k],
                          lanes[(_L_RGB + 2) * L + k], lanes[_L_KD * L + k],
                          lanes[(_L_KD + 1) * L + k], lanes[(_L_KD + 2) * L + k],
                          lanes[_L_N * L + k], lanes[(_L_N + 1) * L + k],
                          lanes[(_L_N + 2) * L + k])


@hot_inline
def _fill_background(out, y, x0, x1, r, g, b):
    """Pixels x0..x1-1 of row y as store_pixel stores a background pixel of one sample
    (colour r, g, b times 1 / samples = 1.0, albedo 0, Z +inf, N 0), the outputs' checks
    made once per run instead of per pixel."""
    rgb = out.rgb
    fr = np.float32(r)
    fg = np.float32(g)
    fb = np.float32(b)
    for x in range(x0, x1):
        rgb[y, x, 0] = fr
        rgb[y, x, 1] = fg
        rgb[y, x, 2] = fb
    if out.albedo.shape[0] != 0:
        for x in range(x0, x1):
            for c in range(3):
                out.albedo[y, x, c] = 0.0
    if out.z.shape[0] != 0:
        for x in range(x0, x1):
            out.z[y, x] = math.inf
    if out.n.shape[0] != 0:
        for x in range(x0, x1):
            for c in range(3):
                out.n[y, x, c] = 0.0


@outline
def _batch_row(y, screen, scene, vbuf, out, scratch):
    """Row y's background pixels and the pixels of triangles shaded in batches
    (ti[_TI_SPAN] = 1), recorded run by run in batches of one material, gathered
    (:func:`_gather_batch`), shaded and stored (:func:`_flush_batch`).  Returns m, the
    number of pixels left to the per-sample path: their columns are scratch.todo[:m].

    Compiled once and called once per row (@outline), apart from shade_rows: in it, the
    batches doubled its compile."""
    slots_i = scratch.slots_i
    slots_f = scratch.slots_f
    lanes = scratch.lanes
    lp = scratch.lights
    todo = scratch.todo
    ids = vbuf.ids
    zbuf = vbuf.zbuf
    background = scene.background
    levels = scene.textures.levels
    material_id = scene.mesh.material_id
    source = screen.source
    width = out.rgb.shape[1]
    need_depth = out.z.shape[0] != 0 or out.n.shape[0] != 0
    # as shade_rows stores a background sample: sums of one sample (0.0 + value)
    bgr = 0.0 + background[0]
    bgg = 0.0 + background[1]
    bgb = 0.0 + background[2]
    # lanes recorded, all of the material of slot cs; a typed zero, as after each flush:
    # a literal 0 reaching a _flush_batch call compiled a Literal[int](0) variant of it
    nb = np.int64(0)
    m = 0           # pixels left to the per-sample path
    # the batch's number, unique in the band: a slot that lanes of the batch use is not
    # loaded with another triangle before the batch is gathered
    bid = np.int64(y) * (width + 2)
    cs = 0          # the slot of triangle ct, the last one recorded or left over
    ct = -1
    x = 0
    while x < width:
        t = ids[y, x]
        if t < 0:
            # the run of background pixels from x, filled in one loop
            x1 = x + 1
            while x1 < width and ids[y, x1] < 0:
                x1 += 1
            _fill_background(out, y, x, x1, bgr, bgg, bgb)
            x = x1
            continue
        if t != ct:
            s = t & (N_SLOTS - 1)
            if nb > 0 and (material_id[source[t]] != slots_i[cs, _TI_MAT]
                           or (slots_i[s, _TI_T] != t and slots_i[s, _TI_B] == bid)):
                # the batch's material constants are those of slot cs; or t is to
                # replace a triangle that lanes of the batch use
                _flush_batch(nb, y, slots_i, slots_f, slots_f[cs], lanes, lp, levels, zbuf,
                             need_depth, out)
                nb = np.int64(0)
                bid += 1
            cs = _slot(t, screen, scene, scratch)
            ct = t
        if slots_i[cs, _TI_SPAN] == 0:
            todo[m] = x
            m += 1
            x += 1
            continue
        # the run of pixels of this triangle: its lanes, gathered when the batch is
        # flushed
        fs = float(cs)
        slots_i[cs, _TI_B] = bid
        while True:
            if nb == SPAN:
                _flush_batch(nb, y, slots_i, slots_f, slots_f[cs], lanes, lp, levels, zbuf,
                             need_depth, out)
                nb = np.int64(0)
                bid += 1
                slots_i[cs, _TI_B] = bid
            lanes[_L_SLOT * SPAN + nb] = fs
            lanes[_L_XPOS * SPAN + nb] = x
            nb += 1
            x += 1
            if x == width or ids[y, x] != t:
                break
    if nb > 0:
        _flush_batch(nb, y, slots_i, slots_f, slots_f[cs], lanes, lp, levels, zbuf,
                     need_depth, out)
    return m


# The batched kernel keeps the per-triangle caches of up to N_SLOTS triangles of its
# band (scratch.slots_i, slots_f; triangle t in slot t mod N_SLOTS): a row crosses a
# triangle in runs of a few pixels (3.4 on the k=6 benchmark sphere), and the rows
# below cross the same triangles again: on that sphere 85k loads a frame instead of
# 172k, one per run (1024 slots: 58k, but twice the memory, beyond a 512 KB L2; 36k
# would be one per triangle and band).  A slot holds what _load_triangle and _load_batch_extras
# give, the triangle's material constants and the band's view constants.
N_SLOTS = 512


@hot_inline
def _slot(t, screen, scene, scratch):
    """The slot of triangle t, loaded into it unless it holds t already."""
    s = t & (N_SLOTS - 1)
    ti = scratch.slots_i[s]
    if ti[_TI_T] != t:
        tf = scratch.slots_f[s]
        ti[_TI_CMAT] = -1       # the slot's own material constants
        _load_triangle(t, PHONG, screen, scene, ti, tf)
        _load_batch_extras(screen, scene, ti, tf)
        band = scratch.tf
        for c in range(_TF_EYE, _TF_ORTHO + 1):
            tf[c] = band[c]
    return s


@band_hot
def shade_rows(y_first, y_last, view, settings, screen, vbuf, scene, out, scratch):
    """Resolve pixel rows y_first..y_last-1 into ``out`` (FilmBuffers), without the GIL
    (pipeline.py runs bands of rows on several threads): per pixel, rgb and albedo (box
    mean), Z and N (front-most sample).  ``scratch`` (:func:`fragment_scratch`) is the
    band's own: the per-triangle cache (ti, tf) and the lights' visibility (ones).

    Flat shading without textures gives one colour per triangle: it is computed at the
    triangle's first sample and reused (tf[_TF_FLAT:]).

    One compiled function for the band and its rows, without reference counting
    (``band_hot``): it allocates nothing (the caller passes the scratch), so no array of
    the bundles is increfed around the per-sample work, and LLVM optimises the inlined
    shading tree once, not again in a caller."""
    vis = scratch.vis
    ti = scratch.ti
    tf = scratch.tf
    ti[_TI_T] = -1
    ti[_TI_CMAT] = -1
    n = settings.ssaa
    flat = settings.mode == FLAT
    ids = vbuf.ids
    zbuf = vbuf.zbuf
    background = scene.background
    width = out.rgb.shape[1]
    inv = 1.0 / (n * n)
    # the front-most sample only matters to the Z and N outputs (8 MB less to read at
    # 1080p when they are not asked for)
    need_depth = out.z.shape[0] != 0 or out.n.shape[0] != 0
    for y in range(y_first, y_last):
        for x in range(width):
            ar = 0.0
            ag = 0.0
            ab = 0.0
            alr = 0.0
            alg = 0.0
            alb = 0.0
            zmin = math.inf
            bnx = 0.0
            bny = 0.0
            bnz = 0.0
            for j in range(n):
                sy = y * n + j
                for i in range(n):
                    sx = x * n + i
                    t = ids[sy, sx]
                    if t < 0:
                        ar += background[0]
                        ag += background[1]
                        ab += background[2]
                        continue
                    if t != ti[_TI_T]:
                        _load_triangle(t, settings.mode, screen, scene, ti, tf)
                    if flat and ti[_TI_FLAT] != 0:
                        r = tf[_TF_FLAT]
                        g = tf[_TF_FLAT + 1]
                        b = tf[_TF_FLAT + 2]
                        nx = tf[_TF_FLAT + 3]
                        ny = tf[_TF_FLAT + 4]
                        nz = tf[_TF_FLAT + 5]
                        sr = tf[_TF_FLAT + 6]
                        sg = tf[_TF_FLAT + 7]
                        sb = tf[_TF_FLAT + 8]
                    else:
                        r, g, b, nx, ny, nz, sr, sg, sb = _shade_sample(
                            sx, sy, view, settings, screen, scene, vis, ti, tf)
                        if flat and ti[_TI_TEX] == 0:
                            ti[_TI_FLAT] = 1
                            tf[_TF_FLAT] = r
                            tf[_TF_FLAT + 1] = g
                            tf[_TF_FLAT + 2] = b
                            tf[_TF_FLAT + 3] = nx
                            tf[_TF_FLAT + 4] = ny
                            tf[_TF_FLAT + 5] = nz
                            tf[_TF_FLAT + 6] = sr
                            tf[_TF_FLAT + 7] = sg
                            tf[_TF_FLAT + 8] = sb
                    ar += r
                    ag += g
                    ab += b
                    alr += sr
                    alg += sg
                    alb += sb
                    d = zbuf[sy, sx] if need_depth else 0.0
                    if d < zmin:
                        zmin = d
                        bnx = nx
                        bny = ny
                        bnz = nz
            store_pixel(out, y, x, inv, ar, ag, ab, alr, alg, alb, zmin, bnx, bny, bnz)


@band_hot
def shade_rows_batched(y_first, y_last, view, settings, screen, vbuf, scene, out, scratch):
    """:func:`shade_rows` for Phong at one sample per pixel, with the batches: per row,
    :func:`_batch_row` shades the background and the pixels of triangles shaded in
    batches, then this loop shades the pixels it left (scratch.todo) one by one as
    shade_rows does.  The same image as shade_rows to the last bit
    (tests/test_raster_batches.py).

    A separate kernel that pipeline.render_raster chooses for big images (a runtime
    switch inside shade_rows would compile the batches into every render's kernel: the
    cold first picture took 9 s longer); ``cgrender warmup`` compiles both."""
    vis = scratch.vis
    tf = scratch.tf
    zbuf = vbuf.zbuf
    ids = vbuf.ids
    need_depth = out.z.shape[0] != 0 or out.n.shape[0] != 0
    _pack_lights(scene.lights, scratch.lights)
    tf[_TF_ORTHO] = 1.0 if view.projection == PROJ_ORTHOGRAPHIC else 0.0
    for c in range(3):
        tf[_TF_EYE + c] = view.eye[c]
        tf[_TF_FWD + c] = view.forward[c]
    slots_i = scratch.slots_i
    slots_f = scratch.slots_f
    for s in range(N_SLOTS):
        slots_i[s, _TI_T] = -1
        slots_i[s, _TI_B] = -1
    todo = scratch.todo
    for y in range(y_first, y_last):
        m = _batch_row(np.int64(y), screen, scene, vbuf, out, scratch)
        for j in range(m):
            x = todo[j]
            t = ids[y, x]      # never the background: _batch_row stored those
            s = _slot(t, screen, scene, scratch)
            r, g, b, nx, ny, nz, sr, sg, sb = _shade_sample(
                x, y, view, settings, screen, scene, vis, slots_i[s], slots_f[s])
            _store_one_sample(out, y, x, zbuf[y, x] if need_depth else 0.0,
                              r, g, b, sr, sg, sb, nx, ny, nz)


def fragment_scratch(view, settings, screen, vbuf, scene, out) -> FragmentScratch:
    """A new scratch for one band of :func:`shade_rows` (its arguments but the rows and
    the scratch); the batches' arrays are empty."""
    return _scratch(scene.lights.kind.shape[0], 0, 0)


_reused = threading.local()


def batch_scratch(view, settings, screen, vbuf, scene, out) -> FragmentScratch:
    """A scratch for one band of :func:`shade_rows_batched`: the calling thread's last
    one when it fits (the kernel sets every slot empty and the band's constants at its
    start), as a new one per band (1 MB of slots) cost a frame tens of thousands of
    page faults."""
    key = (scene.lights.kind.shape[0], out.rgb.shape[1])
    kept = getattr(_reused, "scratch", None)
    if kept is None or kept[0] != key:
        kept = (key, _scratch(key[0], key[1], N_SLOTS))
        _reused.scratch = kept
    return kept[1]


def _scratch(n_lights, width, slots):
    b = 1 if width else 0
    return FragmentScratch(vis=np.ones((n_lights, 3)), ti=np.empty(N_TI, np.int64),
                           tf=np.empty(N_TF), lanes=np.empty(N_LANE * SPAN * b),
                           lights=np.empty((n_lights * b, N_LP)),
                           todo=np.empty(width, np.int64),
                           slots_i=np.empty((slots, N_TI), np.int64),
                           slots_f=np.empty((slots, N_TF)))


def late_callees(screen, scene, vbuf, out, batched=False):
    """The compiled callees of :func:`shade_rows` with the argument types its compile
    asks for, for core/precompile.py's ``own``: the driver compiles them while the
    helper process is still copying and typing :func:`shade_rows` (about 5 s in), so the
    helper loads them from the cache.  ``screen`` (a Screen, or its zero-size proxy),
    ``scene`` (RasterScene), ``vbuf`` (VisBuffer) and ``out`` (FilmBuffers) as
    shade_rows gets them.  In the reverse of the order the helper reaches them
    (it types shade_rows' call of _batch_row first, which calls _flush_batch, then
    _gather_batch, and the per-sample path's callees last), so the two processes meet in
    the middle instead of one waiting for the other's compile.

    The textured material (with the texture lookup it calls, _sample_compiled) and the
    light loop (shade_lit, which _shade_sample reaches last): about 5 s of CPU of the
    helper's 18 s on first_picture, whose raster stages leave the driver about 7 s
    (no clipping there: rasterize.setup_triangles compiles the clipper only when a
    triangle needs it), so the two finish about together."""
    f8 = 0.0
    vis = np.ones((scene.lights.kind.shape[0], 3))
    i8 = np.int64(0)
    tf = np.zeros(N_TF)
    lanes = np.zeros(N_LANE * SPAN)
    lp = np.zeros((scene.lights.kind.shape[0], N_LP))
    si = np.zeros((1, N_TI), np.int64)
    sf = np.zeros((1, N_TF))
    levels = scene.textures.levels
    jobs = [
        (_textured_material, (scene.textures, scene.materials, i8, *(f8,) * 9)),
        (shade_lit, ((f8,) * 13 + (scene.lights, vis) + (f8,) * 9)),
    ]
    if batched:
        jobs += [(_gather_batch, (i8, i8, si, sf, lanes, levels)),
                 (_flush_batch, (i8, i8, si, sf, tf, lanes, lp, levels, vbuf.zbuf,
                                 np.bool_(True), out))]
    return jobs
