"""The slab test of one wide BVH node against one ray, as explicit SIMD (LLVM IR).

:func:`wide_slab` tests the W child boxes of a wide node (layout in :mod:`.bvh`) in one
pass of W-lane float32 vector instructions and returns the hit lanes as a bit mask, the
way Embree's BVH8 traversal does with ``_mm256`` intrinsics.  It is a Numba
``@intrinsic`` because the loop form of the same test, left to LLVM's loop vectoriser,
came out three times slower per node: runtime alias checks between the node and the
output array, a scalar fallback, spilled broadcasts and a second loop to build the mask.

Per lane c (one child box) and axis a, with the near plane chosen once per ray by the
sign of the inverse direction (record offset ``n_a``, lo or hi; the far plane is the
other)::

    t_near_a = (box[n_a + c] - o_near_a) * inv_a
    t_far_a  = (box[f_a + c] - o_far_a) * inv_a
    e = max(t_min, t_near_x, t_near_y, t_near_z)       # NaN operands ignored
    x = min(t_max, t_far_x,  t_far_y,  t_far_z)
    e *= (1 - BOX_T_REL) if e > 0 else (1 + BOX_T_REL) # widen the interval so that
    x *= (1 + BOX_T_REL) if x > 0 else (1 - BOX_T_REL) # float32 rounding never culls a hit
    hit_c = e <= x and e < inf

With ``t_min >= 0`` (every caller but a RayScene query with a negative ``t_min``) the
entry ``e >= t_min >= 0``, so the widening of ``e`` is always the factor ``1 - BOX_T_REL``,
and ``x`` may take ``1 + BOX_T_REL`` whatever its sign: a negative ``x`` misses with
either factor (``x' < 0 <= e'``), and ``x = 0`` gives 0 with both.  The ``nonneg``
variant (:func:`make_wide_slab`) drops the two per-lane selects; its mask and entry
distances are bit-identical to the general one's whenever ``t_min >= 0``.

``max``/``min`` are ``select(t > e, t, e)``, so a NaN from ``0 * inf`` (zero direction
component, origin on a plane) leaves the bound unchanged, exactly as the scalar
:func:`~cgrender.accel.intersect.slab_inv`.  Entry distances of all lanes (hit or not)
are stored to ``te`` (W float32) for ordering the hit children.  Why the two origins and
the widening make the float32 test conservative is explained at :func:`.bvh._ray32`.
"""
from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


def make_wide_slab(width: int, hi_offset: int, nonneg: bool = False):
    """Build the intrinsic for ``width`` lanes whose hi planes are ``hi_offset`` floats
    after the lo planes of the same axis; ``nonneg``: the variant for ``t_min >= 0``
    (see the module docstring)."""
    f32 = ir.FloatType()
    i64 = ir.IntType(64)
    vec = ir.VectorType(f32, width)
    lanes0 = ir.Constant(ir.VectorType(ir.IntType(32), width), [0] * width)

    @intrinsic
    def wide_slab(typingctx, box, k, nx, ny, nz, onx, ony, onz, ofx, ofy, ofz,
                  ix, iy, iz, t_min, t_max, lo_k, hi_k, te):
        """box (N, >= 6 W) float32 C-contiguous, k: node row; n*: int64 record offsets of
        the near planes; o*, i*, t_*, *_k: float32; te (>= W,) float32 -> int64 mask."""
        if not (isinstance(box, types.Array) and box.dtype == types.float32 and box.ndim == 2
                and isinstance(te, types.Array) and te.dtype == types.float32):
            return None
        f = types.float32
        i = types.int64
        sig = types.int64(box, i, i, i, i, f, f, f, f, f, f, f, f, f, f, f, f, f, te)

        def codegen(context, builder, signature, args):
            b = context.make_array(signature.args[0])(context, builder, args[0])
            t_arr = context.make_array(signature.args[-1])(context, builder, args[-1])
            k_, nx_, ny_, nz_ = args[1:5]
            onx_, ony_, onz_, ofx_, ofy_, ofz_, ix_, iy_, iz_, tmin_, tmax_, lo_, hi_ = args[5:18]
            stride0 = cgutils.unpack_tuple(builder, b.strides)[0]
            row = builder.gep(builder.bitcast(b.data, ir.IntType(8).as_pointer()),
                              [builder.mul(k_, stride0)])
            hoff = ir.Constant(i64, hi_offset)

            def load(off):
                p = builder.gep(row, [builder.mul(off, ir.Constant(i64, 4))])
                v = builder.load(builder.bitcast(p, vec.as_pointer()))
                v.align = 4
                return v

            def far(off):
                return builder.select(builder.icmp_signed("<", off, hoff),
                                      builder.add(off, hoff), builder.sub(off, hoff))

            def splat(x):
                v = builder.insert_element(ir.Constant(vec, ir.Undefined), x,
                                           ir.Constant(ir.IntType(32), 0))
                return builder.shuffle_vector(v, ir.Constant(vec, ir.Undefined), lanes0)

            e = splat(tmin_)
            x = splat(tmax_)
            for off, on, of, inv in ((nx_, onx_, ofx_, ix_), (ny_, ony_, ofy_, iy_),
                                     (nz_, onz_, ofz_, iz_)):
                iv = splat(inv)
                tn = builder.fmul(builder.fsub(load(off), splat(on)), iv)
                tf = builder.fmul(builder.fsub(load(far(off)), splat(of)), iv)
                e = builder.select(builder.fcmp_ordered(">", tn, e), tn, e)
                x = builder.select(builder.fcmp_ordered("<", tf, x), tf, x)
            zero = ir.Constant(vec, [0.0] * width)
            lo_v = splat(lo_)
            hi_v = splat(hi_)
            if nonneg:
                e = builder.fmul(e, lo_v)
                x = builder.fmul(x, hi_v)
            else:
                e = builder.select(builder.fcmp_ordered(">", e, zero), builder.fmul(e, lo_v),
                                   builder.fmul(e, hi_v))
                x = builder.select(builder.fcmp_ordered(">", x, zero), builder.fmul(x, hi_v),
                                   builder.fmul(x, lo_v))
            inf = ir.Constant(vec, [float("inf")] * width)
            hit = builder.and_(builder.fcmp_ordered("<=", e, x),
                               builder.fcmp_ordered("<", e, inf))
            st = builder.store(e, builder.bitcast(t_arr.data, vec.as_pointer()))
            st.align = 4
            bits = builder.bitcast(hit, ir.IntType(width))
            return builder.zext(bits, i64)

        return sig, codegen

    return wide_slab
