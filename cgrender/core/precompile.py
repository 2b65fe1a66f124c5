"""Compile half of a backend's kernels in a helper process, on the second core.

Numba compiles on one thread, and on a cold kernel cache (the first render on a machine,
core/jit.py) compiling is nearly all of a render's time.  So on a cold cache the command
line starts one helper process (:func:`arm`); the backend's driver hands it the kernels
of its last stage with their argument types (:func:`start`: the raster fragment stage,
the tracer's row kernel) and goes on compiling and running its earlier stages (triangle
setup and the raster stage; the BVH build) while the helper compiles those kernels into
the same cache.  Just before calling them the driver waits for the helper (:func:`wait`),
and its first call loads them from the cache::

    parent  |-- imports --|-- load, build --|-- stages 1..k (compile, run) --|wait|-- k+1 --|
    helper      |-- imports --|                 |-- compile stage k+1 --|

To make the two finish together, the driver also compiles, first, a few callees the
helper's kernels reach late (``own`` in :func:`start`): Numba compiles callees depth
first and looks each up in the cache, so the helper loads them when it gets there.

The types are what the kernel would be called with: the driver builds its real bundles
where it has them and type proxies for what its earlier stages make (zero-size arrays
of the same dtype, dimensions and layout); tests/test_precompile.py checks that they
equal the signatures a real render compiles.

The helper never changes a render: it only fills the cache, whose saves are locked
across processes (core/jit.py), and a render loads exactly what it would have compiled.
If the helper fails, is killed or is slow beyond reason, the render compiles the rest
itself.  Its output goes nowhere.  It runs only when asked for (the CLI on a cold cache,
``cgrender warmup``), with two or more CPUs, and not under pytest unless
``CGRENDER_PRECOMPILE=1``; ``CGRENDER_PRECOMPILE=0`` turns it off.
"""
from __future__ import annotations

import os
import sys
import time

#: the longest the driver waits for the helper (s) before compiling the rest itself
WAIT_LIMIT = 300.0

_helper = None     # the helper (subprocess.Popen), None when none runs
_started = False
_t_start = 0.0


def enabled() -> bool:
    """Whether a helper process may be used here (module docstring)."""
    flag = os.environ.get("CGRENDER_PRECOMPILE", "")
    if flag == "0":
        return False
    if flag != "1" and ("PYTEST_CURRENT_TEST" in os.environ
                        or "PYTEST_XDIST_WORKER" in os.environ):
        return False
    from . import jit
    return (os.cpu_count() or 1) >= 2 and not jit.CACHE_PRIVATE


def arm(modules=()) -> bool:
    """Start the helper process, which imports ``modules`` (the kernels' modules, so its
    imports overlap the caller's) and then waits for :func:`start`.  Returns whether a
    helper runs; a no-op when one is armed already or :func:`enabled` says no."""
    global _helper, _started
    if _helper is not None:
        return True
    if not enabled():
        return False
    import atexit
    import subprocess

    from . import jit
    code = "from cgrender.core.precompile import _helper_main; _helper_main()"
    env = dict(os.environ, CGRENDER_PRECOMPILE="0")     # the helper never starts another
    try:
        _helper = subprocess.Popen([sys.executable, "-c", code, str(jit.CACHE_DIR), *modules],
                                   stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL, env=env)
    except OSError:
        return False
    _started = False
    atexit.register(disarm)
    return True


def armed() -> bool:
    """Whether a helper waits for :func:`start`."""
    return _helper is not None and not _started


def start(jobs, own=()) -> bool:
    """Hand the armed helper its kernels: ``jobs`` is a list of ``(dispatcher, args)``,
    ``args`` the values (or type proxies) the dispatcher will be called with; the helper
    compiles ``dispatcher`` for ``numba.typeof`` of each.  Returns whether it took them
    (False: no helper armed, or it is gone; the caller then compiles as usual).

    ``own``: jobs of the same form that this process compiles at once, before going on:
    callees that the helper's kernels call late in their compile (Numba compiles callees
    depth first, each looked up in the cache first), so the helper loads them instead of
    compiling them and the two processes finish closer together.  A wrong guess costs
    only the time of its compile."""
    global _started, _t_start
    if not armed():
        return False
    import pickle

    import numba
    try:
        payload = [(d.py_func.__module__, d.py_func.__qualname__,
                    tuple(numba.typeof(a) for a in args)) for d, args in jobs]
        _helper.stdin.write(pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL))
        _helper.stdin.close()
    except (OSError, ValueError, pickle.PicklingError):
        disarm()
        return False
    _started = True
    _t_start = time.perf_counter()
    for d, args in own:
        try:
            d.compile(tuple(numba.typeof(a) for a in args))
        except Exception:   # noqa: BLE001 - a guess that does not compile: the render will
            pass            # compile what it really calls
    return True


def wait() -> bool:
    """Wait for a started helper to finish (at most WAIT_LIMIT s, then it is stopped);
    a no-op without one.  Returns whether it finished its work."""
    global _helper
    if _helper is None:
        return False
    if not _started:        # armed but never given work: not needed any more
        disarm()
        return False
    import subprocess
    proc, _helper = _helper, None
    ok = False
    try:
        ok = proc.wait(max(1.0, WAIT_LIMIT - (time.perf_counter() - _t_start))) == 0
    except subprocess.TimeoutExpired:
        pass
    finally:                # also on Ctrl-C while waiting
        _stop(proc)
    return ok


def disarm() -> None:
    """Stop the helper, if any (its partial work stays valid in the cache)."""
    global _helper
    proc, _helper = _helper, None
    if proc is not None:
        _stop(proc)


def _stop(proc) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    if proc.stdin is not None and not proc.stdin.closed:
        try:
            proc.stdin.close()
        except OSError:
            pass


def _helper_main() -> None:
    """The helper process: argv = cache folder, modules to import; stdin = the jobs."""
    import importlib
    import pickle
    folder, modules = sys.argv[1], sys.argv[2:]
    from . import jit
    if str(jit.CACHE_DIR) != folder:    # a cache the parent does not read: no use
        sys.exit(3)
    for m in modules:
        importlib.import_module(m)
    jobs = pickle.loads(sys.stdin.buffer.read())
    log = os.environ.get("CGRENDER_PRECOMPILE_LOG")
    if log:     # what the helper compiled itself (not loaded from the cache), for timing
        _log_compiles(log)
    for module, qualname, sig in jobs:
        fn = importlib.import_module(module)
        for part in qualname.split("."):
            fn = getattr(fn, part)
        fn.compile(sig)


def _log_compiles(path: str) -> None:
    """Append ``seconds name`` of every function this process compiles to ``path``:
    compile CPU seconds of the function itself (its callees' compiles excluded, the way
    a per-function compile table counts them), then a last line ``seconds (process)``
    with the CPU time of the whole helper, imports included."""
    import atexit

    from numba.core import event
    stack = []      # [start CPU s, callees' CPU s] of the compiles in progress
    lines = []

    class _Listener(event.Listener):
        def on_start(self, ev):
            stack.append([time.thread_time(), 0.0])

        def on_end(self, ev):
            t0, callees = stack.pop()
            dt = time.thread_time() - t0
            if stack:
                stack[-1][1] += dt
            f = ev.data["dispatcher"].py_func
            lines.append(f"{dt - callees:.2f} {f.__qualname__}\n")

    def _write():
        lines.append(f"{time.process_time():.2f} (process)\n")
        with open(path, "a") as out:
            out.writelines(lines)

    event.register("numba:compile", _Listener())
    atexit.register(_write)
