"""Möller–Trumbore against four triangles at once, as explicit SIMD (LLVM IR).

:func:`tri4` tests one block of four leaf-ordered triangles (the BVH's leaf layout,
:func:`.bvh.leaf_blocks`) against one ray in 4-lane float64 vector instructions and
returns the lanes that hit as a bit mask, the way Embree's leaves test four triangles
per SIMD pass.  A block is one row of 40 float32 (160 bytes), structure of arrays::

    row[0:4]   P0.x of lanes 0..3    row[12:16]  P1.x      row[24:28]  P2.x
    row[4:8]   P0.y                  row[16:20]  P1.y      row[28:32]  P2.y
    row[8:12]  P0.z                  row[20:24]  P1.z      row[32:36]  P2.z
    row[36:40] the lanes' triangle indices, int32 bits

Every lane runs the very operations of the scalar
:func:`~cgrender.accel.intersect.ray_triangle` in the same order (float32 vertices
widened to float64, ``E1 = P1 - P0``, ``E2 = P2 - P0``, then
:func:`~cgrender.accel.intersect.ray_triangle_edges`), with no fused multiply-add (the IR
has no ``contract`` flag), so each lane's ``t, b1, b2`` are bit-identical to the scalar
test and a lane hits exactly when the scalar test accepts: the early exits of the scalar
code become lane masks with the same comparisons, NaN included::

    hit = det != 0 (ordered)  and  not (b1 < -eps or b1 > 1 + eps)
          and  not (b2 < -eps or b1 + b2 > 1 + eps)  and  t_min < t < t_max

A lane that misses may hold any values.  The scalar code is the reference for the
tests; this one is what the BVH's leaves run, branch-free: most triangles of a leaf
miss, and the scalar test's early exits were mispredicted branches.
"""
from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from ..core.constants import TRI_BARY_EPS

#: float32 per block row: 9 coordinates x 4 lanes, then 4 int32 triangle indices
BLOCK_ROW = 40
LANES = 4

_F64 = ir.DoubleType()
_V4F = ir.VectorType(ir.FloatType(), LANES)
_V4D = ir.VectorType(_F64, LANES)
_I64 = ir.IntType(64)


@intrinsic
def tri4(typingctx, blocks, b, ox, oy, oz, dx, dy, dz, t_min, t_max, out):
    """blocks (N, 40) float32 C-contiguous, b: row; ray float64; out (>= 16,) float64
    receives t[0:4], b1[4:8], b2[8:12] and the triangle indices [12:16] of the lanes
    -> int64 mask of the lanes hit."""
    if not (isinstance(blocks, types.Array) and blocks.dtype == types.float32
            and blocks.ndim == 2 and isinstance(out, types.Array)
            and out.dtype == types.float64):
        return None
    f = types.float64
    sig = types.int64(blocks, types.int64, f, f, f, f, f, f, f, f, out)

    def codegen(context, builder, signature, args):
        arr = context.make_array(signature.args[0])(context, builder, args[0])
        res = context.make_array(signature.args[-1])(context, builder, args[-1])
        b_ = args[1]
        stride0 = cgutils.unpack_tuple(builder, arr.strides)[0]
        row = builder.gep(builder.bitcast(arr.data, ir.IntType(8).as_pointer()),
                          [builder.mul(b_, stride0)])

        def load(j):
            p = builder.gep(row, [ir.Constant(_I64, 16 * j)])
            v = builder.load(builder.bitcast(p, _V4F.as_pointer()))
            v.align = 4
            return builder.fpext(v, _V4D)

        def splat(x):
            v = builder.insert_element(ir.Constant(_V4D, ir.Undefined), x,
                                       ir.Constant(ir.IntType(32), 0))
            return builder.shuffle_vector(v, ir.Constant(_V4D, ir.Undefined),
                                          ir.Constant(ir.VectorType(ir.IntType(32), LANES),
                                                      [0] * LANES))

        def const(x):
            return ir.Constant(_V4D, [x] * LANES)

        mul, sub, add = builder.fmul, builder.fsub, builder.fadd
        ox_, oy_, oz_, dx_, dy_, dz_, tmin_, tmax_ = (splat(a) for a in args[2:10])
        ax, ay, az = load(0), load(1), load(2)
        e1x, e1y, e1z = sub(load(3), ax), sub(load(4), ay), sub(load(5), az)
        e2x, e2y, e2z = sub(load(6), ax), sub(load(7), ay), sub(load(8), az)
        # S1 = D x E2
        s1x = sub(mul(dy_, e2z), mul(dz_, e2y))
        s1y = sub(mul(dz_, e2x), mul(dx_, e2z))
        s1z = sub(mul(dx_, e2y), mul(dy_, e2x))
        det = add(add(mul(s1x, e1x), mul(s1y, e1y)), mul(s1z, e1z))
        inv = builder.fdiv(const(1.0), det)
        sx, sy, sz = sub(ox_, ax), sub(oy_, ay), sub(oz_, az)
        b1 = mul(add(add(mul(s1x, sx), mul(s1y, sy)), mul(s1z, sz)), inv)
        # S2 = S x E1
        s2x = sub(mul(sy, e1z), mul(sz, e1y))
        s2y = sub(mul(sz, e1x), mul(sx, e1z))
        s2z = sub(mul(sx, e1y), mul(sy, e1x))
        b2 = mul(add(add(mul(s2x, dx_), mul(s2y, dy_)), mul(s2z, dz_)), inv)
        t = mul(add(add(mul(s2x, e2x), mul(s2y, e2y)), mul(s2z, e2z)), inv)
        lo = const(-TRI_BARY_EPS)
        hi = const(1.0 + TRI_BARY_EPS)
        fo, fu = builder.fcmp_ordered, builder.fcmp_unordered
        hit = fo("!=", det, const(0.0))
        for c in (fu(">=", b1, lo), fu("<=", b1, hi), fu(">=", b2, lo),
                  fu("<=", add(b1, b2), hi), fo(">", t, tmin_), fo("<", t, tmax_)):
            hit = builder.and_(hit, c)
        base = builder.bitcast(res.data, _V4D.as_pointer())
        ids = builder.load(builder.bitcast(builder.gep(row, [ir.Constant(_I64, 144)]),
                                           ir.VectorType(ir.IntType(32), LANES).as_pointer()))
        ids.align = 4
        for j, v in enumerate((t, b1, b2, builder.sitofp(ids, _V4D))):
            st = builder.store(v, builder.gep(base, [ir.Constant(_I64, j)]))
            st.align = 8
        bits = builder.bitcast(hit, ir.IntType(LANES))
        return builder.zext(bits, _I64)

    return sig, codegen
