"""Run a GIL-releasing kernel over independent ranges on a pool of Python threads.

The kernels compiled with ``core.jit.band`` take ``(start, stop, *bundles)`` and release
the GIL, so ``numba.get_num_threads()`` Python threads can each take the next range as
they finish (dynamic load balancing, no Numba parallel lowering to compile).  Each range
is computed the same way whatever thread runs it, so results do not depend on the
number of threads.

The threads are started once per process and kept (a render calls :func:`run_ranges`
a dozen times, and starting a pool each time cost up to 2 ms per thread on a loaded
machine); a call uses at most ``numba.get_num_threads()`` of them, read at the call.
A call made from inside a range (a kernel's caller that itself runs in the pool) runs
its ranges in its own thread, in order, so a busy pool can never wait on itself.
After ``fork`` the child starts its own threads.
"""
from __future__ import annotations

import os
import queue
import threading
from concurrent.futures import ThreadPoolExecutor

import numba

_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()
_inside = threading.local()     # .active: this thread is running a range of the pool
_END = object()                 # a runner's last event (run_ranges)


def _reset_after_fork() -> None:
    global _pool, _pool_lock
    _pool = None                # the parent's threads do not exist in the child
    _pool_lock = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_reset_after_fork)


def _the_pool() -> ThreadPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(numba.config.NUMBA_NUM_THREADS,
                                       thread_name_prefix="cgrender")
        return _pool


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
    if threads <= 1 or getattr(_inside, "active", False):
        for i, (a, b) in enumerate(ranges):
            kernel(a, b, *args)
            if progress is not None:
                progress(done0 + i + 1, total)
        return
    # ``threads`` runners take the next range as they finish and report each one done
    # (None), a failure (the exception) and their own end (_END) on one queue, which
    # this thread reads: progress is called here, in completion order
    todo = iter(ranges)
    take = threading.Lock()
    stop = threading.Event()
    events: queue.SimpleQueue = queue.SimpleQueue()

    def runner():
        _inside.active = True
        try:
            while not stop.is_set():
                with take:
                    r = next(todo, None)
                if r is None:
                    break
                kernel(r[0], r[1], *args)
                events.put(None)
        except BaseException as exc:        # noqa: BLE001 - re-raised by the caller
            stop.set()
            events.put(exc)
        finally:
            _inside.active = False
            events.put(_END)

    pool = _the_pool()
    for _ in range(threads):
        pool.submit(runner)
    running, done, failure = threads, 0, None
    while running:
        try:
            ev = events.get()
        except BaseException as exc:        # Ctrl-C: no new ranges; the started ones end
            stop.set()
            failure = failure or exc
            continue
        if ev is _END:
            running -= 1
        elif ev is None:
            done += 1
            if progress is not None and failure is None:
                try:
                    progress(done0 + done, total)
                except BaseException as exc:
                    stop.set()
                    failure = exc
        elif failure is None:
            failure = ev
    if failure is not None:
        raise failure


def _with_scratch(kernel, scratch):
    def run(a, b, *args):
        return kernel(a, b, *args, scratch(*args))
    return run
