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


def _prefetch(write: int, whole: bool = False):
    @intrinsic
    def prefetch(typingctx, arr, index):
        if not (isinstance(arr, types.Array) and isinstance(index, types.Integer)):
            return None
        sig = types.void(arr, index)

        def codegen(context, builder, signature, args):
            aty, ity = signature.args
            ary = context.make_array(aty)(context, builder, args[0])
            i = context.cast(builder, args[1], ity, types.intp)
            strides = cgutils.unpack_tuple(builder, ary.strides, aty.ndim)
            i8p = ir.IntType(8).as_pointer()
            base = builder.bitcast(ary.data, i8p)
            start = builder.mul(i, strides[0])
            fnty = ir.FunctionType(ir.VoidType(), [i8p, ir.IntType(32), ir.IntType(32),
                                                   ir.IntType(32)])
            fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0i8")
            i32 = ir.IntType(32)
            offsets = [start]
            if whole and aty.ndim == 2:
                # the row's last byte: (columns - 1) * column stride + itemsize - 1 on
                shape = cgutils.unpack_tuple(builder, ary.shape, aty.ndim)
                item = context.get_constant(types.intp, context.get_abi_sizeof(
                    context.get_data_type(aty.dtype)) - 1)
                last = builder.add(builder.mul(builder.sub(shape[1], ir.Constant(
                    shape[1].type, 1)), strides[1]), item)
                offsets.append(builder.add(start, last))
            for off in offsets:
                # (address, rw, locality 3 = keep in all cache levels, cache type 1 = data)
                builder.call(fn, [builder.gep(base, [off]), ir.Constant(i32, write),
                                  ir.Constant(i32, 3), ir.Constant(i32, 1)])
            return context.get_dummy_value()

        return sig, codegen

    return prefetch


#: prefetch_row(a, i): a[i] will be read soon (the cache line of its first byte)
prefetch_row = _prefetch(0)
#: prefetch_row_write(a, i): a[i] will be written (added to) soon
prefetch_row_write = _prefetch(1)
#: prefetch_whole_row(a, i): both cache lines of a row of a 2-d array that may straddle
#: two (its first and its last byte: the same line twice costs one more hint, no
#: traffic).  A float64 (n, 3) row of 24 bytes straddles a line in 1 case of 4; a
#: (n, 4) row of 32 bytes in 1 of 2 where numpy's allocation starts 16 bytes into a
#: line, as large ones do
prefetch_whole_row = _prefetch(0, whole=True)
prefetch_whole_row_write = _prefetch(1, whole=True)
