"""A batch of rays handed out to threads in chunks from one shared counter (dynamic
scheduling).

:func:`take_chunk` is an atomic fetch-and-add on a one-element int64 array: every
worker thread calls it for the index of its next chunk of ``chunk`` rays, until the index
passes the end of the batch.  A thread that is slower (another process took its core, or
its rays cost more: the top half of the bunny's image is 0.7x the bottom half's) simply
takes fewer chunks, where a static split into one range per thread waits for the slowest
one.  Which thread traces a ray changes from run to run, never the ray's result.
"""
from __future__ import annotations

import numba
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: rays per chunk: 1M primary rays make 4096 chunks, one counter update each (tens of
#: nanoseconds, against ~50 microseconds of tracing), and the last chunk is short
CHUNK = 256


@intrinsic
def take_chunk(typingctx, counter):
    """counter (>= 1,) int64 C-contiguous -> its old value, incremented by one atomically
    (sequentially consistent ``atomicrmw add``)."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None
    sig = types.int64(counter)

    def codegen(context, builder, signature, args):
        arr = context.make_array(signature.args[0])(context, builder, args[0])
        ptr = cgutils.gep_inbounds(builder, arr.data, 0)
        return builder.atomic_rmw("add", ptr, ir.Constant(ir.IntType(64), 1), "seq_cst")

    return sig, codegen


#: a batch gets one more worker thread per this many rays: starting a thread costs about
#: what tracing 4096 rays does (0.1-1 ms), so smaller batches run on the calling thread
RAYS_PER_WORKER = 16 * CHUNK


def worker_ranges(r: int) -> list[tuple[int, int]]:
    """One (w, w + 1) range per worker thread for a batch of ``r`` rays (for
    core.parallel.run_ranges): numba.get_num_threads(), fewer for a small batch (at
    least one)."""
    n = max(1, min(numba.get_num_threads(), r // RAYS_PER_WORKER))
    return [(w, w + 1) for w in range(n)]
