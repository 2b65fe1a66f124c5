"""One compile per kernel variant across the processes that share a kernel cache.

Rule: when two processes using one cache folder need the same (function, signature) and
the cache does not have it, one compiles it and the other waits, then loads it from the
cache.  The processes are the command line's parent and its precompile helper
(core/precompile.py), ``cgrender warmup``'s two backends, Dask workers on one machine,
pytest-xdist workers: without the lock each compiles what the other is compiling.

Mechanism (POSIX ``fcntl.flock``, hooked into Numba's dispatcher by :func:`install`):

1. A dispatcher's ``compile(sig)`` first tries the disk cache (Numba's own order).
2. On a miss, the lock file of that variant is locked: ``<index>-<digest>.lock`` beside
   the function's cache index, ``digest`` hashing Numba's index key (signature, target
   CPU and flags, bytecode), so two processes name the same file exactly when they would
   write the same cache entry.
3. Holding the lock, the cache is read again (the other process may have saved the
   variant while this one waited); still a miss, this process compiles and saves.
4. The lock is released when that ``compile`` call returns or raises; the kernel
   compiles its callees inside it, each under its own lock.

A lock dies with its process (the kernel drops ``flock`` locks on close), so a killed
compile never blocks the others.  A holder that hangs (a stopped process) is waited for
at most MAX_WAIT seconds; then this process compiles on its own, as without the lock
(saves stay safe: core/jit.py locks them).

Why it cannot deadlock: locks are taken only inside Numba's in-process compiler lock,
so in one process one thread at a time holds or waits for compile locks, and its held
locks form a chain f -> g -> h of nested compiles, each a callee of the one before.  A
cycle of waits across processes (P1 holds f and waits for g, P2 holds g and waits for
f) would need g to call f while f calls g at those signatures: a cycle in the typed
call graph, which cgrender's kernels do not have (a self-recursive variant already
holds its own lock: a process never waits for itself).  MAX_WAIT bounds even that case.

No lock (plain Numba behaviour) when ``fcntl`` is missing (not POSIX), when the lock
file cannot be created (read-only cache), for functions outside the package, and when a
Numba release no longer has the private attributes this relies on (read in Numba
0.68.1): :func:`install` then leaves Numba untouched.
"""
from __future__ import annotations

import hashlib
import os
import threading
import time

#: seconds a process waits for another's compile before compiling on its own
MAX_WAIT = 600.0

#: what this process did, for tests and reports: variants it compiled under a lock it
#: took, locks it had to wait for, and variants loaded from the cache after such a wait
stats = {"locked": 0, "waited": 0, "loaded_after_wait": 0}

_local = threading.local()


def _held() -> list:
    """This thread's held locks, innermost last: [(path, fd)]."""
    held = getattr(_local, "held", None)
    if held is None:
        held = _local.held = []
    return held


def lock_name(cache, sig, target_context) -> str | None:
    """The lock file of (function, signature) for a Numba ``Cache``, or None."""
    try:
        key = cache._index_key(sig, target_context.codegen())
        index = cache._cache_file._index_name
        folder = cache._cache_path
    except (AttributeError, TypeError):
        return None
    digest = hashlib.sha256(repr(key).encode()).hexdigest()[:16]
    stem = index[:-4] if index.endswith(".nbi") else index
    return os.path.join(folder, f"{stem}-{digest}.lock")


def _acquire(path: str) -> int | None:
    """Lock ``path`` (created if missing); its fd, or None when locking is impossible
    or took longer than MAX_WAIT."""
    import fcntl
    try:
        # the function's cache folder appears at its first save
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return fd
    except BlockingIOError:
        pass
    except OSError:             # a file system without flock
        os.close(fd)
        return None
    stats["waited"] += 1
    # polled rather than a blocking flock, which could not give up after MAX_WAIT;
    # compiles take seconds, so 5-50 ms of latency is nothing
    deadline = time.monotonic() + MAX_WAIT
    pause = 0.005
    while time.monotonic() < deadline:
        time.sleep(pause)
        pause = min(pause * 2, 0.05)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return fd
        except BlockingIOError:
            continue
        except OSError:
            break
    os.close(fd)
    return None


def _release_to(depth: int) -> None:
    held = _held()
    while len(held) > depth:
        _, fd = held.pop()
        os.close(fd)            # closing the fd drops the flock


def install(is_ours) -> bool:
    """Hook the lock into Numba for the caches ``is_ours(cache)`` accepts; False (and
    Numba untouched) where that is impossible (module docstring)."""
    try:
        import fcntl  # noqa: F401

        from numba.core.caching import Cache, FunctionCache
        from numba.core.compiler_lock import global_compiler_lock
        from numba.core.dispatcher import Dispatcher
    except ImportError:
        return False
    if getattr(Dispatcher.compile, "_cgrender_compile_lock", False):
        return True
    if not (hasattr(Cache, "_index_key") and hasattr(Cache, "load_overload")) \
            or "load_overload" in FunctionCache.__dict__:
        return False

    compile_ = Dispatcher.compile

    def compile(self, sig):
        # the in-process compiler lock first (re-entrant), so that compile locks are only
        # ever taken by the one thread that compiles (module docstring: no deadlock)
        with global_compiler_lock:
            depth = len(_held())
            _local.depth = getattr(_local, "depth", 0) + 1
            try:
                return compile_(self, sig)
            finally:
                _local.depth -= 1
                _release_to(depth)

    def load_overload(self, sig, target_context):
        # Cache.load_overload looked up at each call: cli.py may replace it after this
        cres = Cache.load_overload(self, sig, target_context)
        if cres is not None or not getattr(_local, "depth", 0) or not is_ours(self):
            return cres
        path = lock_name(self, sig, target_context)
        if path is None or any(p == path for p, _ in _held()):
            return cres
        waited = stats["waited"]
        fd = _acquire(path)
        if fd is None:
            return cres
        _held().append((path, fd))
        # another process may have compiled and saved it meanwhile
        cres = Cache.load_overload(self, sig, target_context)
        if cres is None:
            stats["locked"] += 1
        elif stats["waited"] > waited:
            stats["loaded_after_wait"] += 1
        return cres

    compile._cgrender_compile_lock = True
    Dispatcher.compile = compile
    FunctionCache.load_overload = load_overload
    return True
