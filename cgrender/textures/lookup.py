"""Texture lookups: nearest, bilinear, trilinear (mipmapped) and anisotropic filtering.

One module for both backends: every kernel takes the scene's
:class:`~cgrender.scene.arrays.Textures` atlas, a texture index, a uv and the uv
footprint of one sample (the derivatives of u and v across one pixel, or one sample, in
x and y); the backends differ only in how they compute the footprint.

Coordinates (the OBJ / OpenGL convention)
-----------------------------------------
u runs left to right and v *bottom to top* of the image: (0, 0) is the bottom-left
corner, (1, 1) the top-right.  Image rows are stored top first, so in a level of
w x h texels texel (i, j) (column i, row j from the top) has its centre at::

    u = (i + 0.5) / w,      v = 1 - (j + 0.5) / h

and a uv lies at the continuous texel position x = u w - 1/2, y = (1 - v) h - 1/2.

Wrap modes (applied to integer texel indices, so they also hold for the bilinear
neighbours of an edge texel)::

    repeat   i mod w                    (the texture tiles the plane)
    clamp    min(max(i, 0), w - 1)      (edge texels extend outwards)
    mirror   k = i mod 2w;  k if k < w else 2w - 1 - k   (tiles alternate mirrored)

Filters
-------
- nearest: the texel whose cell contains uv, ``(floor(u w), floor((1 - v) h))``, level 0.
- bilinear: two linear interpolations over the 4 texel centres around uv, level 0::

      Lerp(x, a, b) = a + x (b - a)
      x0 = floor(x), fx = x - x0   (and y0, fy)
      c = Lerp(fy, Lerp(fx, t[x0, y0], t[x0+1, y0]), Lerp(fx, t[x0, y0+1], t[x0+1, y0+1]))

- trilinear: the level of detail from the footprint, measured in level-0 texels::

      Lx = |(du/dx w0, dv/dx h0)|,  Ly = |(du/dy w0, dv/dy h0)|,  lod = log2(max(Lx, Ly))

  (computed as log2(max(Lx^2, Ly^2)) / 2) clamped to [0, L - 1]; D = floor(lod);
  bilinear in levels D and D + 1, blended by Lerp(lod - D, ...).  At an integer lod this
  is exactly bilinear in that level.  (The compiled lookup takes D from the exponent
  bits of max(Lx^2, Ly^2), which is floor(lod) exactly: see _sample_compiled.)
- anisotropic: the footprint is an ellipse with axes (du/dx, dv/dx) and (du/dy, dv/dy);
  N = min(ceil(major / minor), MAX_ANISOTROPY) probes are spaced evenly along the major
  axis (at offsets ((k + 1/2) / N - 1/2) * major axis, k = 0 .. N - 1), each at
  lod = log2(max(major / N, minor)), and averaged.  This follows the probe scheme of
  hardware anisotropic filtering (EXT_texture_filter_anisotropic): at grazing angles the
  minor axis, not the major one, sets the blur, so the image stays sharp and the N
  probes still cover the whole footprint (no moire).  With N = 1 the probe is trilinear
  (the same as the trilinear filter); with N >= 2 each probe is bilinear in the level
  nearest to lod, floor(lod + 1/2) clamped to [0, L - 1] (GL's LINEAR_MIPMAP_NEAREST
  per probe): one level instead of two halves the cost of the probes, which made
  anisotropic filtering 2.6x trilinear's cost in a 1080p frame; the probes' level then
  steps where lod crosses a half-integer, by a blur of at most sqrt(2) either way, which
  the averaging along the major axis keeps from showing as a band.

Procedural checkerboard (kind TEX_CHECKER, params su, sv, colour 0, colour 1)
------------------------------------------------------------------------------
``s(x) = +1 if floor(x) is even else -1``; the board is ``s(u su) s(v sv)``: colour 0 where
it is +1 (so the cell at the uv origin has colour 0), colour 1 where it is -1.  The board is
infinite, so wrap modes do not apply.  nearest and bilinear point-sample it; trilinear
and anisotropic integrate it analytically over a box (no pyramid needed): the box
average of a product of separable square waves is the product of their box averages::

    T(x) = 1 - |(x mod 2) - 1|                 (integral of s from 0 to x, a triangle wave)
    F(x, w) = (T(x + w/2) - T(x - w/2)) / w    (mean of s over [x - w/2, x + w/2])
    value   = F(u su, W) F(v sv, W),  colour = c0 (1 + value) / 2 + c1 (1 - value) / 2

with the box width W (in checker cells) the footprint length the trilinear level would
use (trilinear) or that of each probe (anisotropic).
"""
from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

from ..core.jit import fused, hot, hot_inline, jit, jit_inline, outline, outline_lanes
from ..scene.arrays import (
    FILTER_ANISOTROPIC,
    FILTER_BILINEAR,
    FILTER_NEAREST,
    FILTER_TRILINEAR,
    TEX_CHECKER,
    WRAP_CLAMP,
    WRAP_MIRROR,
    WRAP_REPEAT,
)

MAX_ANISOTROPY = 16
FILTER_CODES = {"nearest": FILTER_NEAREST, "bilinear": FILTER_BILINEAR,
                "trilinear": FILTER_TRILINEAR, "anisotropic": FILTER_ANISOTROPIC}
_TINY = 1e-12


@fused
def wrap_index(i, n, mode):
    """Texel index i of an axis of n texels under wrap ``mode`` (module docstring)."""
    if mode == WRAP_CLAMP:
        return min(max(i, 0), n - 1)
    if mode == WRAP_MIRROR:
        k = i % (2 * n)
        return k if k < n else 2 * n - 1 - k
    if n & (n - 1) == 0:        # a power of two: i mod n is a mask (also for i < 0)
        return i & (n - 1)
    return i % n


@fused
def wrap_pair(i, n, mode):
    """(wrap_index(i), wrap_index(i + 1)): the two texels of a bilinear axis, with one
    index reduction instead of two under repeat."""
    a = wrap_index(i, n, mode)
    if mode == WRAP_CLAMP or mode == WRAP_MIRROR:
        return a, wrap_index(i + 1, n, mode)
    return a, (a + 1 if a + 1 < n else 0)


# Two forms of the filters.  The reference forms (nearest_level, bilinear_level,
# trilinear) read the Textures arrays one by one (texels, level_offset, level_width,
# level_height) and follow the module docstring line by line; the tests check the
# compiled lookup against them.  The compiled lookup (_sample_compiled, below) is the
# one call per lookup the backends make: it takes the address of one array,
# Textures.levels, which holds the level table, the checkers' parameters and the texels
# as int32 words (scene/arrays.level_table), because a call between compiled functions
# copies every array argument as a 7-9 word struct (bench_textures --lookups, 1 thread:
# a call with no work cost 14 ns with the former 3 arrays, 5 ns with none), and the
# one array left still cost about 2.5 ns per lookup (nearest 11.6 -> 9.1 ns, trilinear
# 30.7 -> 27.9) and more in the fragment stage, where the call's arguments compete
# with the shading values kept live across it (trilinear bench frame, 1 thread CPU:
# about 10 ms of 250).  The address is ``levels.ctypes.data`` (an integer), read word
# by word by :func:`_word`; the caller holds the array, so it outlives the call.  The
# entry points (sample, sample_filtered, sample_arrays) are inlined into their callers,
# so they pass that address and texture t's table entries as scalars, never the
# Textures bundle (each array costs Numba reference counting, ~15 ns, and the struct
# copy).
#
# Everything below _sample_compiled is @fused (LLVM alwaysinline): one copy of the code
# per call site with no Numba-IR copying (Numba's inliner deep-copies a callee's IR per
# call site, which cost seconds of cold compile), and no call: as ordinary compiled
# functions LLVM kept wrap_pair and _bilinear out of line (a call per texel axis).
# Words are read by an unsigned index, so the texel addresses carry no negative-index
# wraparound select, and the level is taken from the exponent bits of
# the footprint, so the texel addresses do not wait for the log2, which
# only the blend fraction needs.  The three measured on the bench_textures frame's
# footprints (1 thread, the same results to the last bit): trilinear 57 -> 34 ns,
# bilinear 44 -> 23, nearest 29 -> 12, anisotropic 127 -> 96.  The texel format is not
# where the time goes: confined to 1024 texels (all in L1), the lookups took the same
# time, and 8-bit texels with a decode table measured the same as float32 in an
# earlier session; again in session 12, in a loop over the lookups, a 32 x 32 texture
# with the same footprints in texels took what the 1024 x 1024 one did (trilinear
# 21.4 / 21.9 ns, anisotropic 49.6 / 50.4): the lookup is bound by its chain of
# dependent operations (uv -> floor -> wrapped index -> load -> lerps), not by memory,
# so what would pay is several lookups in flight at once (SIMD lanes), not a smaller
# or tiled texel layout: :func:`sample_lanes` (below) is that form, for the batched
# fragment kernel.  _sample_compiled itself is never inlined (core/jit.py's @outline):
# inlined by LLVM into the fragment stage's band kernel, it made an untextured frame
# 45 % slower (bench_raster k=6: 68 -> 100 ms).

@hot_inline
def _texel(texels, o):
    return (float(texels[o, 0]), float(texels[o, 1]), float(texels[o, 2]))


@hot_inline
def _nearest(texels, base, w, h, wrap, u, v):
    """:func:`nearest_level` in the level whose texels start at row ``base``, w x h."""
    i = wrap_index(int(math.floor(u * w)), w, wrap)
    j = wrap_index(int(math.floor((1.0 - v) * h)), h, wrap)
    return _texel(texels, base + j * w + i)


@hot_inline
def nearest_level(texels, loff, lw, lh, level, wrap, u, v):
    """The texel of ``level`` whose cell contains (u, v)."""
    return _nearest(texels, loff[level], lw[level], lh[level], wrap, u, v)


@fused
def lerp(x, a, b):
    return a + x * (b - a)


@hot_inline
def _bilinear(texels, base, w, h, wrap, u, v):
    """:func:`bilinear_level` in the level whose texels start at row ``base``, w x h."""
    x = u * w - 0.5
    y = (1.0 - v) * h - 0.5
    xf = math.floor(x)
    yf = math.floor(y)
    fx = x - xf
    fy = y - yf
    i0, i1 = wrap_pair(int(xf), w, wrap)
    j0, j1 = wrap_pair(int(yf), h, wrap)
    r0 = base + j0 * w
    r1 = base + j1 * w
    a0, a1, a2 = _texel(texels, r0 + i0)
    b0, b1, b2 = _texel(texels, r0 + i1)
    c0, c1, c2 = _texel(texels, r1 + i0)
    d0, d1, d2 = _texel(texels, r1 + i1)
    return (lerp(fy, lerp(fx, a0, b0), lerp(fx, c0, d0)),
            lerp(fy, lerp(fx, a1, b1), lerp(fx, c1, d1)),
            lerp(fy, lerp(fx, a2, b2), lerp(fx, c2, d2)))


@hot_inline
def bilinear_level(texels, loff, lw, lh, level, wrap, u, v):
    """Bilinear interpolation of the 4 texel centres of ``level`` around (u, v)."""
    return _bilinear(texels, loff[level], lw[level], lh[level], wrap, u, v)


@fused
def level_of_detail(n_levels, lod):
    """(D, f): the level floor(lod) and the blend fraction lod - D, for lod clamped to
    [0, n_levels - 1] (NaN counts as 0); f = 0 at the top level."""
    top = n_levels - 1
    if not lod > 0.0:       # also NaN
        return 0, 0.0
    if lod >= top:
        return top, 0.0
    d = int(math.floor(lod))
    return d, lod - d


@hot_inline
def trilinear(texels, loff, lw, lh, first, n_levels, wrap, u, v, lod):
    """Bilinear in levels floor(lod) and floor(lod) + 1 of a texture whose levels are
    first .. first + n_levels - 1, blended by the fraction (lod clamped to
    [0, n_levels - 1])."""
    d, f = level_of_detail(n_levels, lod)
    a0, a1, a2 = bilinear_level(texels, loff, lw, lh, first + d, wrap, u, v)
    if f == 0.0:
        return a0, a1, a2
    b0, b1, b2 = bilinear_level(texels, loff, lw, lh, first + d + 1, wrap, u, v)
    return lerp(f, a0, b0), lerp(f, a1, b1), lerp(f, a2, b2)


@hot
def _tri_integral(x):
    m = x - 2.0 * math.floor(x * 0.5)
    return 1.0 - abs(m - 1.0)


@hot
def _square(x):
    return 1.0 if int(math.floor(x)) % 2 == 0 else -1.0


@hot
def box_square(x, w):
    """F(x, w): the mean of the +-1 square wave s over [x - w/2, x + w/2]."""
    if w < 1e-6:
        return _square(x)
    return (_tri_integral(x + 0.5 * w) - _tri_integral(x - 0.5 * w)) / w


@hot
def checker(params, t, u, v, width):
    """The checkerboard of texture t (``params`` = Textures.params) at (u, v),
    box-filtered over ``width`` cells (0 = point sample)."""
    p = params
    val = box_square(u * p[t, 0], width) * box_square(v * p[t, 1], width)
    a = 0.5 * (1.0 + val)
    b = 0.5 * (1.0 - val)
    return (a * p[t, 2] + b * p[t, 5], a * p[t, 3] + b * p[t, 6], a * p[t, 4] + b * p[t, 7])


@jit_inline
def sample_filtered(tex, t, filt, u, v, dudx, dvdx, dudy, dvdy):
    """Texture t at (u, v) with filter ``filt`` (FILTER_*) and the given footprint:
    linear (r, g, b) as float64 (convenience form of :func:`sample_arrays`)."""
    return sample_arrays(tex.levels, tex.first_level, tex.n_levels, tex.kind, tex.wrap,
                         t, filt, u, v, dudx, dvdx, dudy, dvdy)


@jit_inline
def sample_arrays(levels, first_level, n_levels_, kind, wraps, t, filt,
                  u, v, dudx, dvdx, dudy, dvdy):
    """:func:`sample_filtered` on the Textures arrays it reads, passed one by one
    (``levels``: Textures.levels, which holds the texels and checker parameters too)."""
    # t and filt as int64 at both call sites, whatever the caller's types (the rasterizer's
    # int32 / int8, the tracer's int64): one compiled variant for both backends
    return _sample_compiled(levels.ctypes.data, np.int64(t), first_level[t], n_levels_[t],
                            kind[t] == TEX_CHECKER, wraps[t], np.int64(filt),
                            u, v, dudx, dvdx, dudy, dvdy)


# ------------------------------------------------------------------ the compiled lookup
# Words of Textures.levels (arrays.level_table), read as _word(table, o) from its
# address ``table``, by an unsigned index, so no negative-index wraparound select
# goes into the texel addresses (written out, not a helper: each compiled helper
# costs ~0.1-0.2 s of cold compile).  Word 0 = P, the first word of the checkers'
# parameters; level l's row at 4 + 4 l = (first texel word, width, height, 0);
# texture t's 8 checker parameters at P + 8 t (float32 bits); texels 3 words each
# (float32 bits: Textures.texels is a view of them).

@intrinsic
def _f32(typingctx, word):
    """The float32 whose bits are the int32 ``word`` (a load of a float32 texel)."""
    if word != types.int32:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.FloatType())
    return types.float32(types.int32), codegen


@intrinsic
def _bits(typingctx, x):
    """The int64 bit pattern of the float64 x: for a normal x > 0, bits 52..62 hold
    floor(log2(x)) + 1023."""
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx, b):
    """The float64 whose bit pattern is the int64 b (the inverse of :func:`_bits`)."""
    if b != types.int64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


@intrinsic
def _word(typingctx, addr, o):
    """The int32 word o of the table at address ``addr`` (Textures.levels.ctypes.data)."""
    if not isinstance(addr, types.Integer) or not isinstance(o, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        a, k = args
        ptr = builder.inttoptr(a, ir.IntType(32).as_pointer())
        k = context.cast(builder, k, signature.args[1], types.uint64)
        return builder.load(builder.gep(ptr, [k]))
    return types.int32(addr, o), codegen


@intrinsic
def _quad(typingctx, addr, oa, ob, oc, od, fx, fy):
    """Lerp(fy, Lerp(fx, a, b), Lerp(fx, c, d)) per channel of the texels a, b, c, d
    whose words start at oa, ob, oc, od of the table at address ``addr``: (r, g, b)
    float64, each channel the same operations as the scalar form (float32 texels
    widened to float64, then the lerps, neither contracted nor reordered), so the same
    value to the last bit.

    Each texel is one 4-lane load of its words o - 1 .. o + 2 (the word before a texel
    is always in the table: the header comes first), widened to 4 float64 lanes: the
    bilinear is 4 loads and 9 vector operations instead of 12 loads, 12 conversions and
    27 scalar operations; lane 0 (the previous word) is dropped."""
    if not all(isinstance(a, types.Integer) for a in (addr, oa, ob, oc, od)):
        return None
    if fx != types.float64 or fy != types.float64:
        return None

    def codegen(context, builder, signature, args):
        f4 = ir.VectorType(ir.FloatType(), 4)
        d4 = ir.VectorType(ir.DoubleType(), 4)
        base = builder.inttoptr(args[0], ir.FloatType().as_pointer())
        i64 = ir.IntType(64)

        def texel(k):
            o = context.cast(builder, args[k], signature.args[k], types.int64)
            p = builder.gep(base, [builder.sub(o, ir.Constant(i64, 1))])
            return builder.load(builder.bitcast(p, f4.as_pointer()), align=4)

        def splat(x):
            zero = ir.Constant(ir.VectorType(ir.IntType(32), 4), [0, 0, 0, 0])
            one = builder.insert_element(ir.Constant(d4, ir.Undefined), x,
                                         ir.Constant(ir.IntType(32), 0))
            return builder.shuffle_vector(one, ir.Constant(d4, ir.Undefined), zero)

        def lerp4(x, a, b):
            return builder.fadd(a, builder.fmul(x, builder.fsub(b, a)))

        def lerp_texels(x, a, b):
            # b - a in float32, widened: what LLVM makes of the scalar form's
            # float(b) - float(a) (a difference of widened float32s is narrowed)
            return builder.fadd(builder.fpext(a, d4),
                                builder.fmul(x, builder.fpext(builder.fsub(b, a), d4)))

        a, b, c, d = texel(1), texel(2), texel(3), texel(4)
        sx = splat(args[5])
        q = lerp4(splat(args[6]), lerp_texels(sx, a, b), lerp_texels(sx, c, d))
        out = context.make_tuple(
            builder, signature.return_type,
            [builder.extract_element(q, ir.Constant(ir.IntType(32), k)) for k in (1, 2, 3)])
        return out
    return types.UniTuple(types.float64, 3)(addr, oa, ob, oc, od, fx, fy), codegen


@fused
def _word_texel(table, o):
    return (float(_f32(_word(table, o))), float(_f32(_word(table, o + 1))),
            float(_f32(_word(table, o + 2))))


@fused
def _word_nearest(table, row, wrap, u, v):
    """:func:`nearest_level` in the level whose row of the table starts at word ``row``."""
    base = _word(table, row)
    w = _word(table, row + 1)
    h = _word(table, row + 2)
    i = wrap_index(int(math.floor(u * w)), w, wrap)
    j = wrap_index(int(math.floor((1.0 - v) * h)), h, wrap)
    return _word_texel(table, base + 3 * (j * w + i))


@fused
def _word_bilinear(table, base, w, h, fw, fh, wrap, u, v):
    """:func:`bilinear_level` in the level of w x h texels (fw, fh: the same as floats)
    whose texels start at word ``base`` of the table: the same operations, so the same
    value to the last bit."""
    x = u * fw - 0.5
    y = (1.0 - v) * fh - 0.5
    xf = math.floor(x)
    yf = math.floor(y)
    fx = x - xf
    fy = y - yf
    i0, i1 = wrap_pair(int(xf), w, wrap)
    j0, j1 = wrap_pair(int(yf), h, wrap)
    r0 = base + 3 * (j0 * w)
    r1 = base + 3 * (j1 * w)
    return _quad(table, r0 + 3 * i0, r0 + 3 * i1, r1 + 3 * i0, r1 + 3 * i1, fx, fy)


@fused
def _word_checker(table, t, u, v, width):
    """:func:`checker` with texture t's parameters read from the table."""
    p = _word(table, 0) + 8 * t
    val = (box_square(u * float(_f32(_word(table, p))), width)
           * box_square(v * float(_f32(_word(table, p + 1))), width))
    a = 0.5 * (1.0 + val)
    b = 0.5 * (1.0 - val)
    return (a * float(_f32(_word(table, p + 2))) + b * float(_f32(_word(table, p + 5))),
            a * float(_f32(_word(table, p + 3))) + b * float(_f32(_word(table, p + 6))),
            a * float(_f32(_word(table, p + 4))) + b * float(_f32(_word(table, p + 7))))


@outline
def _sample_compiled(table, t, first, n_levels, is_checker, wrap, filt,
                     u, v, dudx, dvdx, dudy, dvdy):
    """:func:`sample_arrays` with texture t's entries of the per-texture tables given:
    the one compiled call per lookup of both backends, never inlined (@outline).  It
    takes no array: ``table`` is the address of Textures.levels (the words above,
    ``levels.ctypes.data``), because each array a compiled call passes is a 7-9 word
    struct, about 3 ns of call per array (bench_textures --lookups: 14 ns for a call
    with the former 3 arrays and no work, 5 with none).

    Every filter but nearest is one loop of n probes (n = 1 but for anisotropic
    minification) at one box width: bilinear is the probe at width 0 (lod 0), trilinear
    the probe at the footprint's larger axis.  The level is chosen once: the N probes
    of an anisotropic lookup share it, and the level rows are read once for them.

    Level selection: lod = log2(L) (L the footprint length in level-0 texels, from
    log2(L^2) / 2 for trilinear), D = floor(lod) clamped to [0, top], f = lod - D.  D
    is taken from the exponent bits of L (or L^2), which is floor(lod) exactly, so the
    texel addresses do not wait for the log2; f still comes from math.log2, as before.
    Where log2 rounds up to an integer that L lies just below, D is one less than
    floor(log2(L)) and f = 1: the blend then gives level D + 1 (to the last bit of
    float64) instead of level D + 1 with f = 0 (the levels agree at integer lods)."""
    if filt == FILTER_NEAREST:
        if is_checker:
            return _word_checker(table, t, u, v, 0.0)
        return _word_nearest(table, 4 + 4 * first, wrap, u, v)
    n = 1
    width = 0.0     # checker: the box width in cells
    d = 0           # image: the level floor(lod) and the blend fraction f
    f = 0.0
    mu = 0.0
    mv = 0.0
    top = n_levels - 1
    if filt != FILTER_BILINEAR:
        if is_checker:
            p = _word(table, 0) + 8 * t
            sw = float(_f32(_word(table, p)))
            sh = float(_f32(_word(table, p + 1)))
        else:
            sw = float(_word(table, 4 + 4 * first + 1))
            sh = float(_word(table, 4 + 4 * first + 2))
        ax = dudx * sw
        ay = dvdx * sh
        bx = dudy * sw
        by = dvdy * sh
        la2 = ax * ax + ay * ay
        lb2 = bx * bx + by * by
        if filt == FILTER_TRILINEAR or max(la2, lb2) <= 1.0:
            # isotropic, and anisotropic magnification (nothing to gain from probes):
            # lod = log2(sqrt(w2)) = log2(w2) / 2, D = floor(floor(log2(w2)) / 2), with
            # floor(log2(x)) the unbiased exponent of x (x > 1: a normal number)
            w2 = max(la2, lb2)
            if is_checker:
                width = math.sqrt(w2)
            elif w2 > 1.0:      # lod > 0 (not NaN)
                d = (((_bits(w2) >> 52) & 0x7FF) - 1023) >> 1
                if d >= top:
                    d = top
                else:
                    f = 0.5 * math.log2(w2) - d
        else:
            la = math.sqrt(la2)
            lb = math.sqrt(lb2)
            if lb > la:   # make a the major axis
                ax, ay = bx, by
                la, lb = lb, la
            ratio = la / max(lb, _TINY)
            n = int(min(math.ceil(ratio - 1e-9), MAX_ANISOTROPY))
            n = max(n, 1)
            width = max(la / n, lb)
            # the major axis in uv units
            mu = ax / sw
            mv = ay / sh
            if not is_checker and width > 1.0:
                d = ((_bits(width) >> 52) & 0x7FF) - 1023
                if d >= top:
                    d = top
                elif n == 1:
                    f = math.log2(width) - d
                elif math.log2(width) - d >= 0.5:
                    d += 1      # N >= 2 probes: bilinear in the nearest level
    if is_checker:
        if n == 1:
            return _word_checker(table, t, u, v, width)
        r = 0.0
        g = 0.0
        b = 0.0
        for k in range(n):
            s = (k + 0.5) / n - 0.5
            pr, pg, pb = _word_checker(table, t, u + s * mu, v + s * mv, width)
            r += pr
            g += pg
            b += pb
        inv = 1.0 / n
        return r * inv, g * inv, b * inv
    # the one or two levels' rows, read once for all probes
    row = 4 + 4 * (first + d)
    base0 = _word(table, row)
    w0 = _word(table, row + 1)
    h0 = _word(table, row + 2)
    fw0 = float(w0)
    fh0 = float(h0)
    two = f != 0.0
    base1 = base0
    w1 = w0
    h1 = h0
    if two:
        base1 = _word(table, row + 4)
        w1 = _word(table, row + 5)
        h1 = _word(table, row + 6)
    fw1 = float(w1)
    fh1 = float(h1)
    r = 0.0
    g = 0.0
    b = 0.0
    for k in range(n):
        pu = u
        pv = v
        if n > 1:
            s = (k + 0.5) / n - 0.5
            pu = u + s * mu
            pv = v + s * mv
        pr, pg, pb = _word_bilinear(table, base0, w0, h0, fw0, fh0, wrap, pu, pv)
        if two:
            qr, qg, qb = _word_bilinear(table, base1, w1, h1, fw1, fh1, wrap, pu, pv)
            pr = lerp(f, pr, qr)
            pg = lerp(f, pg, qg)
            pb = lerp(f, pb, qb)
        if n == 1:
            return pr, pg, pb
        r += pr
        g += pg
        b += pb
    inv = 1.0 / n
    return r * inv, g * inv, b * inv


@hot_inline
def sample(tex, t, u, v, dudx, dvdx, dudy, dvdy):
    """Texture t at (u, v) with its own filter (the scene build has already applied a
    global ``texture_filter`` override to ``tex.filter``).

    Inlined: it hands the compiled lookup the address of Textures.levels and texture
    t's table entries as scalars, not the whole Textures bundle (about 20 arrays, each
    passed as a 7-9 word struct: a call that copied them cost about as much as the
    lookup itself)."""
    # int64 t and filt, as sample_arrays passes them
    return _sample_compiled(tex.levels.ctypes.data, np.int64(t), tex.first_level[t],
                            tex.n_levels[t], tex.kind[t] == TEX_CHECKER, tex.wrap[t],
                            np.int64(tex.filter[t]), u, v, dudx, dvdx, dudy, dvdy)


@jit
def sample_points(tex, t, filt, uvs):
    """Texture t point-sampled with ``filt`` (no footprint) at each row of uvs (k, 2):
    (k, 3) float64.  Used at build time (displacement heights)."""
    out = np.empty((uvs.shape[0], 3))
    for k in range(uvs.shape[0]):
        r, g, b = sample_filtered(tex, t, filt, uvs[k, 0], uvs[k, 1], 0.0, 0.0, 0.0, 0.0)
        out[k, 0] = r
        out[k, 1] = g
        out[k, 2] = b
    return out


# ------------------------------------------------------------------ lookups over lanes
# sample_lanes: the lookup of a batch of lanes (the fragment stage's batches), in
# stages over all lanes instead of lane after lane, with the same operations per lane.
LANES = 64      # the most lanes one sample_lanes call takes (the length of its rows)
_BIG = 9.223372036854775808e18      # 2^63
_UV_RANGE = 2.0 ** 50
# _PROBE_S[n, k] = (k + 1/2) / n - 1/2, probe k's offset along the major axis of n probes
# (_sample_compiled's formula, the same float64 operations): a table instead of a
# division per probe
_PROBE_S = np.array([[(k + 0.5) / n - 0.5 if k < n else 0.0
                      for k in range(MAX_ANISOTROPY)] for n in range(1, MAX_ANISOTROPY + 1)])
_PROBE_S = np.concatenate([np.zeros((1, MAX_ANISOTROPY)), _PROBE_S])


def _stack_row(llvm_type, numba_type):
    @intrinsic
    def row(typingctx):
        array_type = types.Array(numba_type, 1, "C")

        def codegen(context, builder, signature, args):
            with builder.goto_entry_block():
                p = builder.alloca(ir.ArrayType(llvm_type, LANES))
                p.align = 32
            data = builder.bitcast(p, llvm_type.as_pointer())
            ary = context.make_array(array_type)(context, builder)
            itemsize = context.get_constant(types.intp, context.get_abi_sizeof(llvm_type))
            populate_array(ary, data=data, shape=[context.get_constant(types.intp, LANES)],
                           strides=[itemsize], itemsize=itemsize, meminfo=None)
            return ary._getvalue()
        return array_type(), codegen
    return row


# a row of LANES float64s / int32s on the caller's stack, uninitialised: each call site
# is an alloca of its own in the function's entry block (so LLVM sees that no two rows
# overlap, and vectorises the loops over them)
_row_f64 = _stack_row(ir.DoubleType(), types.float64)
_row_i32 = _stack_row(ir.IntType(32), types.int32)


def _rounding(name):
    @intrinsic
    def rounding(typingctx, x):
        if x != types.float64:
            return None

        def codegen(context, builder, signature, args):
            fn = builder.module.declare_intrinsic(name, [ir.DoubleType()])
            return builder.call(fn, args)
        return types.float64(types.float64), codegen
    return rounding


# floor(x) and ceil(x) as float64s (llvm.floor, llvm.ceil; Numba's math.floor and
# math.ceil give int64s)
_floor = _rounding("llvm.floor")
_ceil = _rounding("llvm.ceil")


@fused
def _as_int(f):
    """float(int(f)) for an integral float64 f as x86 converts it: INT64_MIN where it
    does not fit (NaN, infinities, |f| >= 2^63), without the int64 round trip, which
    AVX2 cannot vectorise."""
    return f if (f >= -_BIG and f < _BIG) else -_BIG


@fused
def _wrap_pair_f(xf, fn, inv, wrap):
    """:func:`wrap_pair` of an integral float64 xf (|xf| < 2^53) on an axis of fn
    texels, fn a power of two and inv = 1 / fn: the same indices, as float64, from
    arithmetic that is exact there (the int64 forms would not vectorise: AVX2 has no
    int64 multiply or conversion)."""
    if wrap == WRAP_CLAMP:
        a = min(max(xf, 0.0), fn - 1.0)
        b = min(max(xf + 1.0, 0.0), fn - 1.0)
    elif wrap == WRAP_MIRROR:
        n2 = fn + fn
        k = xf - n2 * _floor(xf * (0.5 * inv))
        k1 = k + 1.0
        k1 = k1 if k1 < n2 else 0.0
        a = k if k < fn else n2 - 1.0 - k
        b = k1 if k1 < fn else n2 - 1.0 - k1
    else:
        a = xf - fn * _floor(xf * inv)
        b = a + 1.0
        b = b if b < fn else 0.0
    return a, b


@fused
def _quad_pass(n, ur, vr, base, fw, fh, iw, ih, wrap, o0, o1, o2, o3, fxr, fyr):
    """Per lane k < n, :func:`_word_bilinear`'s texel words (o0..o3: texels (i0, j0),
    (i1, j0), (i0, j1), (i1, j1)) and fractions (fxr, fyr) at (ur[k], vr[k]) in the
    level of fw[k] x fh[k] texels (powers of two; iw, ih their inverses) whose texels
    start at word base[k]."""
    for k in range(n):
        w = fw[k]
        h = fh[k]
        x = ur[k] * w - 0.5
        y = (1.0 - vr[k]) * h - 0.5
        xf = _floor(x)
        yf = _floor(y)
        fxr[k] = x - xf
        fyr[k] = y - yf
        i0, i1 = _wrap_pair_f(xf, w, iw[k], wrap)
        j0, j1 = _wrap_pair_f(yf, h, ih[k], wrap)
        r0 = base[k] + 3.0 * (j0 * w)
        r1 = base[k] + 3.0 * (j1 * w)
        o0[k] = np.int32(r0 + 3.0 * i0)
        o1[k] = np.int32(r0 + 3.0 * i1)
        o2[k] = np.int32(r1 + 3.0 * i0)
        o3[k] = np.int32(r1 + 3.0 * i1)


@outline_lanes
def _quad_rows(n, ur, vr, base, fw, fh, iw, ih, wrap, o0, o1, o2, o3, fxr, fyr):
    """:func:`_quad_pass` with the wrap mode a constant in each loop (a branch on it in
    the loop would keep LLVM from vectorising it).  Compiled once and called (once per
    pass over a batch's lanes): inlined, its five call sites made sample_lanes' machine
    code several times longer."""
    if wrap == WRAP_CLAMP:
        _quad_pass(n, ur, vr, base, fw, fh, iw, ih, np.int8(WRAP_CLAMP), o0, o1, o2, o3,
                   fxr, fyr)
    elif wrap == WRAP_MIRROR:
        _quad_pass(n, ur, vr, base, fw, fh, iw, ih, np.int8(WRAP_MIRROR), o0, o1, o2, o3,
                   fxr, fyr)
    else:
        _quad_pass(n, ur, vr, base, fw, fh, iw, ih, np.int8(WRAP_REPEAT), o0, o1, o2, o3,
                   fxr, fyr)


@fused
def _quads(n, ur, vr, lv, wrap, o0, o1, o2, o3, fxr, fyr):
    """:func:`_quad_rows` in the levels of rows lv = (first words, widths, heights and
    their inverses)."""
    _quad_rows(np.int64(n), ur, vr, lv[0], lv[1], lv[2], lv[3], lv[4], wrap, o0, o1, o2,
               o3, fxr, fyr)


@fused
def _nearest_pass(n, ur, vr, base, fw, fh, wrap, o0):
    """Per lane, :func:`_word_nearest`'s texel word (level 0 of fw x fh texels, powers
    of two, texels from word base)."""
    for k in range(n):
        i, _ = _wrap_pair_f(_floor(ur[k] * fw), fw, 1.0 / fw, wrap)
        j, _ = _wrap_pair_f(_floor((1.0 - vr[k]) * fh), fh, 1.0 / fh, wrap)
        o0[k] = np.int32(base + 3.0 * (j * fw + i))


@fused
def _power_of_two(n):
    return n & (n - 1) == 0


@outline_lanes
def sample_lanes(table, t, first, n_levels, is_checker, wrap, filt, n, lanes, stride,
                 src, dst):
    """:func:`_sample_compiled` over lanes: for k < n (at most LANES),
    ``lanes[(dst + c) * stride + k]`` = channel c of the lookup at u, v, du/dx, dv/dx,
    du/dy, dv/dy = ``lanes[(src + 0..5) * stride + k]``, the same value to the last
    bit.  Rows src .. src + 5 and dst .. dst + 2 must not overlap.

    One call for the lanes, in stages over all of them, so that several lookups are in
    flight at once and the arithmetic vectorises: the level and blend fraction of every
    lane (math.log2 in a loop of its own: it is a libm call), the texel words and
    fractions of its one or two levels (:func:`_quad_pass`: exact float64 arithmetic
    that LLVM vectorises), then the texels read and blended lane by lane
    (:func:`_quad`); anisotropic probes are gathered into rows of their own first
    (:func:`_anisotropic_lanes`).  Image textures whose level 0 is a power of two on
    both axes (so every level is), at uvs whose texel positions stay below 2^50 in
    magnitude; checkers, other sizes and other uvs (NaN, infinite, huge) call
    _sample_compiled lane by lane.

    The stack rows (:func:`_row_f64`) hold the stages' values: a call with no array
    but ``lanes`` keeps the call cheap, and rows that LLVM sees as separate allocas
    need no alias checks.  Measured on bench_textures' frame footprints (every 8th row,
    1 thread, process CPU on a loaded machine), ns per lookup including about 9 ns of
    copying the uvs in and the colours out, one _sample_compiled call per lane ->
    sample_lanes: nearest 21 -> 11.5, bilinear 29 -> 17.5, trilinear 39 -> 28.5,
    anisotropic 66 -> 50; in the 1080p bench frame (1 thread CPU) trilinear's extra
    cost over the untextured frame went from about 72 to 45 ms, anisotropic's from 130
    to 89 ms."""
    row0 = 4 + 4 * first
    w0 = _word(table, row0 + 1)
    h0 = _word(table, row0 + 2)
    sw = float(w0)
    sh = float(h0)
    one_by_one = is_checker or n > LANES or not (_power_of_two(w0) and _power_of_two(h0))
    if not one_by_one:
        ur = lanes[src * stride:src * stride + n]
        vr = lanes[(src + 1) * stride:(src + 1) * stride + n]
        # uvs that keep every texel position below 2^50 in magnitude (so the floor of
        # x = u w - 1/2 is what int64 floors give) and finite: else lane by lane
        lim = _UV_RANGE / max(sw, sh)
        bad = 0
        for k in range(n):
            bad += 0 if (abs(ur[k]) <= lim) & (abs(vr[k]) <= lim) else 1
        one_by_one = bad > 0
    if one_by_one:
        for k in range(n):
            r, g, b = _sample_compiled(
                table, t, first, n_levels, is_checker, wrap, filt,
                lanes[src * stride + k], lanes[(src + 1) * stride + k],
                lanes[(src + 2) * stride + k], lanes[(src + 3) * stride + k],
                lanes[(src + 4) * stride + k], lanes[(src + 5) * stride + k])
            lanes[dst * stride + k] = r
            lanes[(dst + 1) * stride + k] = g
            lanes[(dst + 2) * stride + k] = b
        return
    out_r = lanes[dst * stride:dst * stride + n]
    out_g = lanes[(dst + 1) * stride:(dst + 1) * stride + n]
    out_b = lanes[(dst + 2) * stride:(dst + 2) * stride + n]
    # the uvs as stack rows, the type of every row the passes take (views of lanes
    # and stack rows are two array types: each pass compiled twice)
    su = _row_f64()
    sv = _row_f64()
    for k in range(n):
        su[k] = ur[k]
        sv[k] = vr[k]
    ur = su
    vr = sv
    base0 = float(_word(table, row0))
    o0 = _row_i32()
    if filt == FILTER_NEAREST:
        if wrap == WRAP_CLAMP:
            _nearest_pass(n, ur, vr, base0, sw, sh, np.int8(WRAP_CLAMP), o0)
        elif wrap == WRAP_MIRROR:
            _nearest_pass(n, ur, vr, base0, sw, sh, np.int8(WRAP_MIRROR), o0)
        else:
            _nearest_pass(n, ur, vr, base0, sw, sh, np.int8(WRAP_REPEAT), o0)
        for k in range(n):
            r, g, b = _word_texel(table, o0[k])
            out_r[k] = r
            out_g[k] = g
            out_b[k] = b
        return
    if filt == FILTER_BILINEAR:
        o1 = _row_i32()
        o2 = _row_i32()
        o3 = _row_i32()
        fxr = _row_f64()
        fyr = _row_f64()
        la = (_row_f64(), _row_f64(), _row_f64(), _row_f64(), _row_f64())
        iw0 = 1.0 / sw
        ih0 = 1.0 / sh
        for k in range(n):
            la[0][k] = base0
            la[1][k] = sw
            la[2][k] = sh
            la[3][k] = iw0
            la[4][k] = ih0
        _quads(n, ur, vr, la, wrap, o0, o1, o2, o3, fxr, fyr)
        for k in range(n):
            r, g, b = _quad(table, o0[k], o1[k], o2[k], o3[k], fxr[k], fyr[k])
            out_r[k] = r
            out_g[k] = g
            out_b[k] = b
        return
    # the footprint rows
    axr = lanes[(src + 2) * stride:(src + 2) * stride + n]
    ayr = lanes[(src + 3) * stride:(src + 3) * stride + n]
    bxr = lanes[(src + 4) * stride:(src + 4) * stride + n]
    byr = lanes[(src + 5) * stride:(src + 5) * stride + n]
    if filt == FILTER_TRILINEAR:
        _trilinear_lanes(table, row0, n_levels, sw, sh, wrap, n, ur, vr, axr, ayr, bxr,
                         byr, out_r, out_g, out_b)
    else:
        _anisotropic_lanes(table, row0, n_levels, sw, sh, wrap, n, ur, vr, axr, ayr, bxr,
                           byr, out_r, out_g, out_b)


@fused
def _two_levels(table, n, o0, o1, o2, o3, fxr, fyr, p0, p1, p2, p3, gxr, gyr, fr,
                out_r, out_g, out_b):
    """Per lane k < n, the bilinear of texels o0..o3 at fractions fxr, fyr, blended by
    fr with the bilinear of texels p0..p3 (fractions gxr, gyr) where fr != 0:
    _sample_compiled's one probe of one or two levels."""
    for k in range(n):
        pr, pg, pb = _quad(table, o0[k], o1[k], o2[k], o3[k], fxr[k], fyr[k])
        f = fr[k]
        if f != 0.0:
            qr, qg, qb = _quad(table, p0[k], p1[k], p2[k], p3[k], gxr[k], gyr[k])
            pr = lerp(f, pr, qr)
            pg = lerp(f, pg, qg)
            pb = lerp(f, pb, qb)
        out_r[k] = pr
        out_g[k] = pg
        out_b[k] = pb


@outline_lanes
def _trilinear_lanes(table, row0, n_levels, sw, sh, wrap, n, ur, vr, ax_r, ay_r, bx_r,
                     by_r, out_r, out_g, out_b):
    """sample_lanes' trilinear filtering of lanes 0..n-1 (uv ur, vr, footprint ax_r ..
    by_r): _sample_compiled's isotropic branch, the level d = floor(lod) from the
    exponent bits of w2 (the footprint length squared), the blend fraction f from
    math.log2.  Compiled once and called (as _anisotropic_lanes), so that sample_lanes'
    compile does not optimise its code a second time."""
    top = n_levels - 1
    o0 = _row_i32()
    o1 = _row_i32()
    o2 = _row_i32()
    o3 = _row_i32()
    fxr = _row_f64()
    fyr = _row_f64()
    la = (_row_f64(), _row_f64(), _row_f64(), _row_f64(), _row_f64())
    w2r = _row_f64()
    dr = _row_f64()
    lb = (_row_f64(), _row_f64(), _row_f64(), _row_f64(), _row_f64())
    for k in range(n):
        ax = ax_r[k] * sw
        ay = ay_r[k] * sh
        bx = bx_r[k] * sw
        by = by_r[k] * sh
        w2 = max(ax * ax + ay * ay, bx * bx + by * by)
        big = w2 > 1.0
        d = min((((_bits(w2) >> 52) & 0x7FF) - 1023) >> 1, top)
        d = d if big else 0
        need = big and d < top
        w2r[k] = w2
        dr[k] = float(d) if need else -1.0     # -1: no blend
        _level_rows(table, row0, sw, sh, d, la, k)
        _level_rows(table, row0, sw, sh, d + 1 if need else d, lb, k)
    # the blend fraction, lane by lane (a libm call)
    fr = _row_f64()
    blends = 0
    for k in range(n):
        d = dr[k]
        f = 0.0
        if d >= 0.0:
            f = 0.5 * math.log2(w2r[k]) - d
            blends += 1
        fr[k] = f
    _quads(n, ur, vr, la, wrap, o0, o1, o2, o3, fxr, fyr)
    p0 = _row_i32()
    p1 = _row_i32()
    p2 = _row_i32()
    p3 = _row_i32()
    gxr = _row_f64()
    gyr = _row_f64()
    if blends > 0:      # else no lane reads rows p*, g* (all magnified: fr = 0)
        _quads(n, ur, vr, lb, wrap, p0, p1, p2, p3, gxr, gyr)
    res_r = _row_f64()
    res_g = _row_f64()
    res_b = _row_f64()
    _two_levels(table, n, o0, o1, o2, o3, fxr, fyr, p0, p1, p2, p3, gxr, gyr, fr,
                res_r, res_g, res_b)
    for k in range(n):
        out_r[k] = res_r[k]
        out_g[k] = res_g[k]
        out_b[k] = res_b[k]


@outline_lanes
def _anisotropic_lanes(table, row0, n_levels, sw, sh, wrap, n, ur, vr, ax_r, ay_r, bx_r,
                       by_r, out_r, out_g, out_b):
    """sample_lanes' anisotropic filtering: _sample_compiled's probes.  Per lane, the
    number of probes N, their level and blend fraction (vectorised, then math.log2
    lane by lane); lanes of one probe (N = 1) are then filtered as trilinear lanes are
    (compacted into rows of their own), and the N >= 2 probes of the other lanes, one
    level each, in chunks of LANES probes, summed per lane in probe order and scaled by
    1 / N."""
    top = n_levels - 1
    o0 = _row_i32()
    o1 = _row_i32()
    o2 = _row_i32()
    o3 = _row_i32()
    fxr = _row_f64()
    fyr = _row_f64()
    isw = 1.0 / sw
    ish = 1.0 / sh
    nr = _row_f64()     # N
    wr = _row_f64()     # the log2 argument: w2 (isotropic) or the probe width
    dr = _row_f64()     # the level from the exponent bits, -1 - d where no log2 is due
    mur = _row_f64()    # the major axis in uv units
    mvr = _row_f64()
    for k in range(n):
        ax = ax_r[k] * sw
        ay = ay_r[k] * sh
        bx = bx_r[k] * sw
        by = by_r[k] * sh
        la2 = ax * ax + ay * ay
        lb2 = bx * bx + by * by
        iso = max(la2, lb2) <= 1.0
        la = math.sqrt(la2)
        lb = math.sqrt(lb2)
        swap = lb > la
        mx = bx if swap else ax
        my = by if swap else ay
        l1 = lb if swap else la
        l2 = la if swap else lb
        ratio = l1 / max(l2, _TINY)
        c = min(_as_int(_ceil(ratio - 1e-9)), float(MAX_ANISOTROPY))
        nf = max(c, 1.0)
        width = max(l1 / nf, l2)
        d = min(((_bits(width) >> 52) & 0x7FF) - 1023, top)
        big = width > 1.0
        # isotropic (magnification): level 0, one probe
        nr[k] = 1.0 if iso else nf
        wr[k] = width
        dr[k] = -1.0 if (iso or not big) else (float(d) if d < top else -1.0 - d)
        mur[k] = mx * isw
        mvr[k] = my * ish
    # per lane: the level (N >= 2: bilinear in the nearest one) and the blend fraction
    # (N = 1); N = 1 lanes are compacted into the rows t*, the others into the rows q*
    fr = _row_f64()
    tu = _row_f64()
    tv = _row_f64()
    ti = _row_i32()
    la = (_row_f64(), _row_f64(), _row_f64(), _row_f64(), _row_f64())
    lb = (_row_f64(), _row_f64(), _row_f64(), _row_f64(), _row_f64())
    qu = _row_f64()
    qv = _row_f64()
    qmu = _row_f64()
    qmv = _row_f64()
    qi = _row_i32()
    qn = _row_i32()
    ql = (_row_f64(), _row_f64(), _row_f64(), _row_f64(), _row_f64())
    acc_r = _row_f64()
    acc_g = _row_f64()
    acc_b = _row_f64()
    nt = 0
    nq = 0
    most = 0
    for k in range(n):
        d = dr[k]
        nk = nr[k]
        f = 0.0
        if d >= 0.0:
            g = math.log2(wr[k]) - d
            if nk == 1.0:
                f = g
            elif g >= 0.5:
                d += 1.0
        elif d < -1.0:
            d = -1.0 - d     # the top level
        else:
            d = 0.0
        di = int(d)
        if nk == 1.0:
            tu[nt] = ur[k]
            tv[nt] = vr[k]
            ti[nt] = k
            fr[nt] = f
            _level_rows(table, row0, sw, sh, di, la, nt)
            _level_rows(table, row0, sw, sh, di + 1 if f != 0.0 else di, lb, nt)
            nt += 1
        else:
            nki = int(nk)
            qu[nq] = ur[k]
            qv[nq] = vr[k]
            qmu[nq] = mur[k]
            qmv[nq] = mvr[k]
            qi[nq] = k
            qn[nq] = nki
            _level_rows(table, row0, sw, sh, di, ql, nq)
            most = max(most, nki)
            nq += 1
    if nq > 0:
        # the N >= 2 lanes' probes, probe j of every lane at once (j < N: lanes next to
        # each other have much the same N), each lane's sum in probe order
        pu = _row_f64()
        pv = _row_f64()
        for q in range(nq):
            acc_r[q] = 0.0
            acc_g[q] = 0.0
            acc_b[q] = 0.0
        for j in range(most):
            for q in range(nq):
                s = _PROBE_S[qn[q], j]      # 0 where j >= N: a probe at uv, not added
                pu[q] = qu[q] + s * qmu[q]
                pv[q] = qv[q] + s * qmv[q]
            _quads(nq, pu, pv, ql, wrap, o0, o1, o2, o3, fxr, fyr)
            for q in range(nq):
                r, g, b = _quad(table, o0[q], o1[q], o2[q], o3[q], fxr[q], fyr[q])
                if j < qn[q]:
                    acc_r[q] += r
                    acc_g[q] += g
                    acc_b[q] += b
        for q in range(nq):
            k = qi[q]
            inv = 1.0 / qn[q]
            out_r[k] = acc_r[q] * inv
            out_g[k] = acc_g[q] * inv
            out_b[k] = acc_b[q] * inv
    if nt > 0:
        _quads(nt, tu, tv, la, wrap, o0, o1, o2, o3, fxr, fyr)
        p0 = _row_i32()
        p1 = _row_i32()
        p2 = _row_i32()
        p3 = _row_i32()
        gxr = _row_f64()
        gyr = _row_f64()
        _quads(nt, tu, tv, lb, wrap, p0, p1, p2, p3, gxr, gyr)
        _two_levels(table, nt, o0, o1, o2, o3, fxr, fyr, p0, p1, p2, p3, gxr, gyr, fr,
                    acc_r, acc_g, acc_b)     # rows free again: a scratch for the results
        for j in range(nt):
            k = ti[j]
            out_r[k] = acc_r[j]
            out_g[k] = acc_g[j]
            out_b[k] = acc_b[j]


@fused
def _level_of(table, row0, sw, sh, d):
    """(first word, width, height, 1 / width, 1 / height) of level d of the texture
    whose level 0 (sw x sh texels, powers of two) has its row at word row0: level d is
    max(1, sw 2^-d) x max(1, sh 2^-d) (mipmap.level_sizes)."""
    scale = _from_bits((1023 - d) << 52)        # 2^-d
    w = max(sw * scale, 1.0)
    h = max(sh * scale, 1.0)
    return (float(_word(table, row0 + 4 * d)), w, h,
            _from_bits(0x7FE0000000000000 - _bits(w)),       # 1 / w, exact
            _from_bits(0x7FE0000000000000 - _bits(h)))


@fused
def _level_rows(table, row0, sw, sh, d, lv, k):
    """Lane k of the level rows lv: :func:`_level_of` level d."""
    lv[0][k], lv[1][k], lv[2][k], lv[3][k], lv[4][k] = _level_of(table, row0, sw, sh, d)
