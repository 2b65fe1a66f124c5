"""Software prefetch: ask the memory system for a row of an array a few iterations early.

A pass over the faces of a mesh reads (and adds to) rows of per-vertex arrays at the
faces' indices, which in a large mesh are scattered over tens of megabytes: each such
access is a cache miss of ~100 ns, and the out-of-order core keeps only about two faces'
misses in flight.  Calling :func:`prefetch_row` for the rows the face ``D`` iterations
ahead uses lets those misses overlap the work of the faces in between (on the 1.3M-face
icosphere of benchmarks/bench_setup.py, D = 32: the vertex-normal sums pass takes about
0.6x the time).

``prefetch_row(a, i)`` compiles to one ``llvm.prefetch`` (read or write, high temporal
locality) of the first byte of ``a[i]``; it is only a hint: it changes no value, and an
index outside the array is harmless (a prefetch never faults), so callers need not check
the look-ahead index against anything but the length of the array they read it from.
"""
from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


def _prefetch(write: int):
    @intrinsic
    def prefetch(typingctx, arr, index):
        if not (isinstance(arr, types.Array) and isinstance(index, types.Integer)):
            return None
        sig = types.void(arr, index)

        def codegen(context, builder, signature, args):
            aty, ity = signature.args
            ary = context.make_array(aty)(context, builder, args[0])
            i = context.cast(builder, args[1], ity, types.intp)
            stride = cgutils.unpack_tuple(builder, ary.strides, aty.ndim)[0]
            i8p = ir.IntType(8).as_pointer()
            base = builder.bitcast(ary.data, i8p)
            ptr = builder.gep(base, [builder.mul(i, stride)])
            fnty = ir.FunctionType(ir.VoidType(), [i8p, ir.IntType(32), ir.IntType(32),
                                                   ir.IntType(32)])
            fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0i8")
            i32 = ir.IntType(32)
            # (address, rw, locality 3 = keep in all cache levels, cache type 1 = data)
            builder.call(fn, [ptr, ir.Constant(i32, write), ir.Constant(i32, 3),
                              ir.Constant(i32, 1)])
            return context.get_dummy_value()

        return sig, codegen

    return prefetch


#: prefetch_row(a, i): a[i] will be read soon
prefetch_row = _prefetch(0)
#: prefetch_row_write(a, i): a[i] will be written (added to) soon
prefetch_row_write = _prefetch(1)
