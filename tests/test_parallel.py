"""core/parallel.run_ranges: every range once, progress, failures, nesting, fork."""
import os
import select
import threading

import numba
import numpy as np
import pytest

from cgrender.core.parallel import run_ranges, split


def test_every_range_runs_once_and_progress_counts_them():
    out = np.zeros(100, np.int64)
    seen = []

    def kernel(a, b, dst):
        dst[a:b] += 1

    run_ranges(kernel, split(100, 7), (out,), progress=lambda d, t: seen.append((d, t)),
               done0=3, total=20)
    assert (out == 1).all()
    assert seen == [(3 + i, 20) for i in range(1, 16)]     # 15 ranges, in order of count


def test_at_most_get_num_threads_threads_and_the_pool_is_kept():
    names = set()
    lock = threading.Lock()

    def kernel(a, b):
        with lock:
            names.add(threading.current_thread().name)

    for _ in range(3):
        run_ranges(kernel, split(64, 1), ())
    # three calls of 64 ranges ran on the same few kept threads
    assert 1 <= len(names) <= numba.get_num_threads()


def test_a_failing_range_raises_and_stops_new_ranges():
    started = []

    def kernel(a, b):
        started.append(a)
        if a == 2:
            raise ValueError("range 2")

    with pytest.raises(ValueError, match="range 2"):
        run_ranges(kernel, split(1000, 1), ())
    assert len(started) < 1000
    # the pool still works afterwards
    out = np.zeros(10)
    run_ranges(lambda a, b, o: o.__setitem__(slice(a, b), 1.0), split(10, 3), (out,))
    assert (out == 1).all()


def test_a_failing_progress_callback_raises():
    def progress(d, t):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_ranges(lambda a, b: None, split(50, 1), (), progress=progress)


def test_a_call_from_inside_a_range_runs_in_that_thread():
    # the inner calls must not wait for pool threads that are all busy running outer ranges
    out = np.zeros((8, 16), np.int64)

    def inner(a, b, row):
        row[a:b] = threading.get_ident()

    def outer(a, b):
        for r in range(a, b):
            run_ranges(inner, split(16, 2), (out[r],))

    run_ranges(outer, split(8, 1), ())
    assert all(len(set(row)) == 1 for row in out.tolist())      # each row in one thread


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_starts_its_own_threads():
    run_ranges(lambda a, b: None, split(8, 1), ())      # the parent's pool exists
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:                                        # child: must not hang
        try:
            out = np.zeros(32)
            run_ranges(lambda a, b, o: o.__setitem__(slice(a, b), 2.0), split(32, 4), (out,))
            os.write(w, b"ok" if (out == 2).all() else b"bad")
        finally:
            os._exit(0)
    os.close(w)
    ready, _, _ = select.select([r], [], [], 60.0)
    if not ready:                                       # hung on the parent's threads
        os.kill(pid, 9)
    got = os.read(r, 2) if ready else b"hung"
    os.waitpid(pid, 0)
    assert got == b"ok"
