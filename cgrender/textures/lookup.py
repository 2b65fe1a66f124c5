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

from ..core.jit import fused, hot, hot_inline, jit, jit_inline, outline
from ..scene.arrays import (
    FILTER_ANISOTROPIC,
    FILTER_BILINEAR,
    FILTER_NEAREST,
    FILTER_TRILINEAR,
    TEX_CHECKER,
    WRAP_CLAMP,
    WRAP_MIRROR,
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
# or tiled texel layout.  _sample_compiled itself is never inlined (core/jit.py's @outline):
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
