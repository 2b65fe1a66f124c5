"""Run a GIL-releasing kernel over independent ranges on a pool of Python threads.

The kernels compiled with ``core.jit.band`` take ``(start, stop, *bundles)`` and release
the GIL, so ``numba.get_num_threads()`` Python threads can each take the next range as
they finish (dynamic load balancing, no Numba parallel lowering to compile).  Each range
is computed the same way whatever thread runs it, so results do not depend on the
number of threads.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor, as_completed

import numba


def split(n: int, size: int, start: int = 0) -> list[tuple[int, int]]:
    """[(a, b), ...]: start .. start + n in consecutive ranges of ``size`` (the last shorter)."""
    stop = start + n
    return [(a, min(stop, a + size)) for a in range(start, stop, size)]


def run_ranges(kernel, ranges, args, progress=None, done0: int = 0, total: int | None = None,
               scratch=None):
    """``kernel(a, b, *args)`` for every (a, b) in ``ranges``, on up to
    ``numba.get_num_threads()`` threads; ``progress(done, total)`` after each range (in
    completion order).  A failing range or Ctrl-C cancels the ranges not yet started and
    re-raises.

    ``scratch``: optional ``callable(*args)`` making one range's scratch, passed as the
    kernel's last argument (``kernel(a, b, *args, scratch(*args))``), a new one per range:
    a kernel compiled without reference counting (core/jit.py ``band_hot``) cannot
    allocate its own, and taking it as an argument lets the range loop and the per-row
    work be one compiled function instead of a caller and a callee, each optimised by
    LLVM over the whole call tree (one such level is seconds of first-run compile)."""
    total = len(ranges) + done0 if total is None else total
    if scratch is not None:
        kernel = _with_scratch(kernel, scratch)
    threads = min(numba.get_num_threads(), len(ranges))
    if threads <= 1:
        for i, (a, b) in enumerate(ranges):
            kernel(a, b, *args)
            if progress is not None:
                progress(done0 + i + 1, total)
        return
    with ThreadPoolExecutor(threads, thread_name_prefix="cgrender") as pool:
        futures = [pool.submit(kernel, a, b, *args) for a, b in ranges]
        try:
            for i, f in enumerate(as_completed(futures)):
                f.result()
                if progress is not None:
                    progress(done0 + i + 1, total)
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def _with_scratch(kernel, scratch):
    def run(a, b, *args):
        return kernel(a, b, *args, scratch(*args))
    return run
