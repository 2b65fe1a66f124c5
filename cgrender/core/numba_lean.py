"""Numba for the command line: a warm run that loads cached kernels without compiler costs.

A warm ``cgrender`` process spends most of its second or so importing NumPy and Numba and
loading cached kernels.  :func:`import_numba` (called once by ``cli.main``) imports Numba
without these costs, none of which loading machine code needs:

* **SciPy.**  Numba imports SciPy when it loads (a version check) and probes
  ``scipy.linalg.cython_blas`` when its array module (``numba.np.arraymath``) loads, to
  decide how ``np.dot`` compiles; importing SciPy's linalg costs about 0.3-0.6 s.  No
  cgrender kernel calls BLAS, so SciPy is hidden for the length of those imports (Numba
  then uses its own inner-product loop) and unhidden at once: a loader that needs SciPy
  later imports it normally.
* **The registry refresh.**  Before it loads each cached kernel Numba refreshes its
  typing and lowering registries, which installs a template for every NumPy function and
  method it supports: about 20 % of a warm render's CPU time.  Only compiling reads those
  registries, and Numba's compiler refreshes them itself
  (``numba.core.compiler.CompilerBase``), so cached kernels load after initialising only
  what loaded machine code uses (Numba's runtime, NRT); a cache miss compiles as before.
* **The implementation modules.**  That refresh is also what imports Numba's NumPy
  implementations (``arraymath``, ``linalg``, ``random`` ...: about 0.05-0.1 s).  A warm
  run imports them only where a cached kernel's environment names one (an ``np.argmax``
  that can raise, say); an import hook hides SciPy whenever ``arraymath`` is imported.
* **The runtime's own compile.**  Initialising NRT compiles a small LLVM module of
  reference-count and atomic helpers (``NRT_incref``, ``nrt_unresolved_abort`` ...) with
  the full optimiser, about 40-60 ms in every process.  Its machine code is kept in the
  kernel cache instead and loaded (about 7 ms) every time after the first.
  - The file is ``CACHE_DIR / nrt-<key>.bin`` (``core/jit.py``'s folder, already named
    by the cgrender, Numba and CPU versions); ``<key>`` adds llvmlite's version and the
    host CPU's name and features, so machine code never meets another CPU.
  - It holds the key, a SHA-256 of the payload and the payload (Numba's
    ``serialize_using_object_code`` state).  A file that does not read back, or whose
    digest does not match, is ignored and the module compiled as before: a damaged cache
    costs time, never a crash.  Writes go to a temporary file renamed into place.

The Python API does none of this, so a library user's own Numba code keeps BLAS; nor does
a process that imported Numba before (``main`` called from Python).  Each patch checks
for the private Numba functions it relies on (read in numba 0.68.1); where a release has
moved them, Numba's own code stays: a slower warm start, never a wrong one.
"""
from __future__ import annotations

import hashlib
import os
import pickle
import sys
import tempfile
from pathlib import Path


def import_numba() -> None:
    """Import Numba the lean way (module docstring), once per process."""
    if "numba" in sys.modules:
        return
    with _scipy_hidden():
        import numba  # noqa: F401
    if "numba.np.arraymath" not in sys.modules:
        sys.meta_path.insert(0, _ArraymathWithoutScipy())
    from numba.core.caching import Cache
    from numba.core.runtime import nrt

    if not (hasattr(Cache, "_load_overload")
            and hasattr(Cache, "_guard_against_spurious_io_errors")
            and hasattr(getattr(nrt, "rtsys", None), "initialize")):
        return

    def load_overload(self, sig, target_context):
        nrt.rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    Cache.load_overload = load_overload
    _install_nrt_cache()


class _scipy_hidden:
    """``with _scipy_hidden():`` makes ``import scipy...`` raise ImportError inside the
    block, unless SciPy is imported already."""

    def __enter__(self):
        self.hide = "scipy" not in sys.modules
        if self.hide:
            sys.modules["scipy"] = None

    def __exit__(self, *exc):
        if self.hide and sys.modules.get("scipy", 0) is None:
            del sys.modules["scipy"]


class _ArraymathWithoutScipy:
    """An import hook that runs ``numba.np.arraymath``'s import, whoever asks for it (the
    first compile's registry refresh, or a cached kernel whose environment names that
    module), with SciPy hidden; it removes itself once it has."""

    def find_spec(self, name, path, target=None):
        if name != "numba.np.arraymath":
            return None
        sys.meta_path.remove(self)
        from importlib.machinery import PathFinder

        spec = PathFinder.find_spec(name, path, target)
        if spec is not None and spec.loader is not None:
            exec_module = spec.loader.exec_module

            def exec_hidden(module):
                with _scipy_hidden():
                    exec_module(module)

            spec.loader.exec_module = exec_hidden
        return spec


_NRT_MAGIC = "cgrender-nrt-1"


def _nrt_key() -> str:
    import llvmlite
    import numba
    from llvmlite import binding as ll

    features = ll.get_host_cpu_features().flatten()
    text = f"{numba.__version__}|{llvmlite.__version__}|{ll.get_host_cpu_name()}|{features}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def nrt_file() -> Path | None:
    """Where the runtime's machine code is kept (None: no kernel cache folder)."""
    from . import jit

    if jit.CACHE_DIR is None:
        return None
    return Path(jit.CACHE_DIR) / f"nrt-{_nrt_key()}.bin"


def _read(path: Path):
    try:
        blob = path.read_bytes()
        magic, digest, payload = pickle.loads(blob)
    except (OSError, pickle.UnpicklingError, ValueError, TypeError, EOFError):
        return None
    if magic != _NRT_MAGIC or hashlib.sha256(payload).hexdigest() != digest:
        return None
    try:
        return pickle.loads(payload)
    except (pickle.UnpicklingError, ValueError, TypeError, EOFError):
        return None


def _write(path: Path, state) -> None:
    payload = pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
    blob = pickle.dumps((_NRT_MAGIC, hashlib.sha256(payload).hexdigest(), payload))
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


def _install_nrt_cache() -> bool:
    """Route Numba's NRT compile through the kernel cache (module docstring); False
    (Numba untouched) where this Numba release lacks the functions it relies on."""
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
        path = nrt_file()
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
