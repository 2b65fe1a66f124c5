"""Numba's runtime functions loaded from the kernel cache instead of compiled in every process.

Before it runs or loads any kernel, a process initialises Numba's runtime (NRT), and that
compiles a small LLVM module of reference-count and atomic helpers (``NRT_incref``,
``NRT_decref``, ``nrt_unresolved_abort`` ...) with the full optimiser: about 40-60 ms,
paid again by every warm ``cgrender`` run, while the cached kernels themselves load in
a few ms each.  :func:`install` makes that step save the module's machine code in the
kernel cache the first time and load it (about 7 ms) every time after, the way Numba
loads a cached kernel.

Conventions:

* The file is ``CACHE_DIR / nrt-<key>.bin`` (``core/jit.py``'s folder, already named by
  the cgrender, Numba and CPU versions); ``<key>`` adds llvmlite's version and the host
  CPU's name and features, so machine code never meets another CPU.
* The file holds the key, a SHA-256 of the payload and the payload (Numba's
  ``serialize_using_object_code`` state).  A file that does not read back, or whose key
  or digest does not match, is ignored and the module compiled as before, so a damaged
  cache costs time, never a crash.  Writes go to a temporary file renamed into place.
* Only the command line installs it (``cli._import_numba_lean``); the Python API leaves
  Numba alone.
"""
from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from pathlib import Path

_MAGIC = "cgrender-nrt-1"


def _key() -> str:
    import llvmlite
    import numba
    from llvmlite import binding as ll

    features = ll.get_host_cpu_features().flatten()
    text = f"{numba.__version__}|{llvmlite.__version__}|{ll.get_host_cpu_name()}|{features}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def cache_file() -> Path | None:
    """Where the runtime's machine code is kept (None: no kernel cache folder)."""
    from . import jit

    if jit.CACHE_DIR is None:
        return None
    return Path(jit.CACHE_DIR) / f"nrt-{_key()}.bin"


def _read(path: Path):
    try:
        blob = path.read_bytes()
        magic, digest, payload = pickle.loads(blob)
    except (OSError, pickle.UnpicklingError, ValueError, TypeError, EOFError):
        return None
    if magic != _MAGIC or hashlib.sha256(payload).hexdigest() != digest:
        return None
    try:
        return pickle.loads(payload)
    except (pickle.UnpicklingError, ValueError, TypeError, EOFError):
        return None


def _write(path: Path, state) -> None:
    payload = pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
    blob = pickle.dumps((_MAGIC, hashlib.sha256(payload).hexdigest(), payload))
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".nrt-")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(blob)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
    except OSError:
        pass                    # a read-only cache: compile again next time


def install() -> bool:
    """Route Numba's NRT compile through the cache (module docstring); False (Numba
    untouched) where this Numba release lacks the functions it relies on."""
    try:
        from numba.core.runtime import nrtdynmod
    except ImportError:
        return False
    if not (hasattr(nrtdynmod, "create_nrt_module")
            and hasattr(nrtdynmod, "compile_nrt_functions")):
        return False
    if getattr(nrtdynmod.compile_nrt_functions, "_cgrender_cached", False):
        return True

    def compile_nrt_functions(ctx):
        path = cache_file()
        codegen = ctx.codegen()
        if path is not None:
            state = _read(path) if path.exists() else None
            if state is not None and hasattr(codegen, "unserialize_library"):
                return codegen.unserialize_library(state)
        ir_mod, library = nrtdynmod.create_nrt_module(ctx)
        if path is not None:
            library.enable_object_caching()
        library.add_ir_module(ir_mod)
        library.finalize()
        if path is not None:
            _write(path, library.serialize_using_object_code())
        return library

    compile_nrt_functions._cgrender_cached = True
    nrtdynmod.compile_nrt_functions = compile_nrt_functions
    return True
