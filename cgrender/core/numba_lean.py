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

* **The linking bitcode.**  A cached kernel holds its machine code and its LLVM bitcode;
  Numba parses the bitcode at every load (about a third of a big kernel's load time),
  but uses it only to list the symbols the library defines and to link the library into
  a later compile.  Loads here take that list from the machine code's ELF symbol table
  (the same names: every defined symbol, local or global) and parse the bitcode only
  when a compile links the library.  Objects other than little-endian ELF64 load the
  usual way.

* **Extension entry points.**  The first call of each process scans every installed
  distribution for Numba extensions (``numba.core.entrypoints.init_all``, about 10-30 ms
  with the metadata parsing it imports), so that their types are known before anything
  compiles.  Loading machine code needs none, so the scan waits for the first compile:
  Numba's own registry refresh runs it there.
* **Cache objects of kernels that never run.**  Each ``cache=True`` dispatcher makes its
  cache object (locator, source stamp, index file names) when it is decorated, for the
  hundreds of kernels a module defines, though a render calls a few.  Here the cache
  object is made at the dispatcher's first compile or load instead.
* **NumPy's masked arrays.**  Numba's ``typeof`` of an array first asks whether it is a
  ``numpy.ma.MaskedArray``, and NumPy imports ``numpy.ma`` on that first look (about
  20 ms).  An argument whose type is exactly ``np.ndarray`` cannot be one, so its type
  is worked out the same way without the look; any other array goes to Numba's own.

The Python API does none of this, so a library user's own Numba code keeps BLAS; nor does
a process that imported Numba before (``main`` called from Python).  Each patch checks
for the private Numba functions it relies on (read in numba 0.68.1); where a release has
moved them, Numba's own code stays: a slower warm start, never a wrong one.
"""
from __future__ import annotations

import hashlib
import os
import pickle
import struct
import sys
import tempfile
from pathlib import Path

import numpy as np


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
    _install_lazy_linking()
    _install_plain_ndarray_typeof()
    _defer_entry_points()
    _install_lazy_cache_objects()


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


def _install_nrt_cache() -> None:
    """Route Numba's NRT compile through the kernel cache (module docstring); Numba stays
    untouched where this Numba release lacks the functions it relies on."""
    try:
        from numba.core.runtime import nrtdynmod
    except ImportError:
        return
    if not (hasattr(nrtdynmod, "create_nrt_module")
            and hasattr(nrtdynmod, "compile_nrt_functions")):
        return

    def compile_nrt_functions(ctx):
        path = nrt_file()
        codegen = ctx.codegen()
        if path is not None:
            state = _read(path)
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

    nrtdynmod.compile_nrt_functions = compile_nrt_functions


# ------------------------------------------------------------------- linking bitcode

_SYMBOL = np.dtype([("name", "<u4"), ("info", "u1"), ("other", "u1"), ("shndx", "<u2"),
                    ("value", "<u8"), ("size", "<u8")])
_SHT_SYMTAB = 2
_STT_SECTION, _STT_FILE = 3, 4


def elf_defined_symbols(obj: bytes) -> set[str] | None:
    """The names of the symbols a little-endian ELF64 object defines: symbol-table entries
    with a section (``st_shndx`` != SHN_UNDEF) and a name, section and file symbols left
    out.  None when ``obj`` is not such an object, or does not parse."""
    try:
        if obj[:4] != b"\x7fELF" or obj[4] != 2 or obj[5] != 1:
            return None
        shoff, = struct.unpack_from("<Q", obj, 40)
        shentsize, shnum = struct.unpack_from("<HH", obj, 58)
        # (name, type, flags, addr, offset, size, link, info, addralign, entsize)
        sections = [struct.unpack_from("<IIQQQQIIQQ", obj, shoff + i * shentsize)
                    for i in range(shnum)]
        names: set[str] = set()
        for sec in sections:
            if sec[1] != _SHT_SYMTAB:
                continue
            strtab = sections[sec[6]]
            strings = obj[strtab[4]:strtab[4] + strtab[5]]
            syms = np.frombuffer(obj, _SYMBOL, count=sec[5] // _SYMBOL.itemsize,
                                 offset=sec[4])
            kind = syms["info"] & 0xF
            keep = ((syms["shndx"] != 0) & (syms["name"] != 0)
                    & (kind != _STT_SECTION) & (kind != _STT_FILE))
            for start in syms["name"][keep].tolist():
                names.add(strings[start:strings.index(b"\0", start)].decode())
        return names
    except (struct.error, IndexError, ValueError, UnicodeDecodeError):
        return None


def _install_lazy_linking() -> None:
    """Load cached kernels without parsing their bitcode (module docstring); Numba stays
    untouched where this Numba release lacks the functions it relies on."""
    try:
        from llvmlite import binding as ll
        from numba.core.codegen import CPUCodeLibrary
    except ImportError:
        return
    unserialize = CPUCodeLibrary.__dict__.get("_unserialize")
    linking = CPUCodeLibrary.__dict__.get("_get_module_for_linking")
    if not isinstance(unserialize, classmethod) or linking is None:
        return
    for attr in ("enable_object_caching", "_set_compiled_object", "_finalize_final_module"):
        if not hasattr(CPUCodeLibrary, attr):
            return

    def _unserialize(cls, codegen, state):
        name, kind, data = state
        symbols = elf_defined_symbols(data[0]) if kind == "object" else None
        engine = getattr(codegen, "_engine", None)
        if symbols is None or not isinstance(getattr(engine, "_defined_symbols", None), set):
            return unserialize.__func__(cls, codegen, state)
        self = codegen.create_library(name)
        assert isinstance(self, cls)
        self.enable_object_caching()
        self._set_compiled_object(data[0])
        self._cgrender_bitcode = data[1]
        self._finalize_final_module()
        engine._defined_symbols |= symbols
        return self

    def _get_module_for_linking(self):
        bitcode = self.__dict__.pop("_cgrender_bitcode", None)
        if bitcode is not None:
            self._shared_module = ll.parse_bitcode(bitcode)
        return linking(self)

    CPUCodeLibrary._unserialize = classmethod(_unserialize)
    CPUCodeLibrary._get_module_for_linking = _get_module_for_linking


# ------------------------------------------------------------------- masked arrays

def _install_plain_ndarray_typeof() -> None:
    """Type exact ``np.ndarray`` values without looking up ``np.ma`` (module docstring);
    Numba stays untouched where this Numba release lacks what it relies on."""
    try:
        from numba.core import errors, types
        from numba.core.typing.typeof import typeof_impl
        from numba.np import numpy_support
    except ImportError:
        return
    numba_own = typeof_impl.registry.get(np.ndarray)
    if numba_own is None or not (hasattr(numpy_support, "from_dtype")
                                 and hasattr(numpy_support, "map_layout")):
        return

    def typeof_ndarray(val, c):
        if type(val) is not np.ndarray:
            return numba_own(val, c)
        try:
            dtype = numpy_support.from_dtype(val.dtype)
        except errors.NumbaNotImplementedError:
            return numba_own(val, c)        # Numba's own error message
        return types.Array(dtype, val.ndim, numpy_support.map_layout(val),
                           readonly=not val.flags.writeable)

    typeof_impl.register(np.ndarray)(typeof_ndarray)


# ------------------------------------------------------------------- entry points

def _defer_entry_points() -> None:
    """Leave the extension scan to the first compile (module docstring); Numba stays
    untouched where this Numba release runs it elsewhere."""
    try:
        from numba.core.cpu import CPUContext
        from numba.core.dispatcher import _DispatcherBase
    except ImportError:
        return
    if "_compilation_chain_init_hook" not in _DispatcherBase.__dict__:
        return
    # the compile path must run the scan itself (numba 0.68.1 does, in cpu.py)
    refresh = getattr(CPUContext.load_additional_registries, "__code__", None)
    if refresh is None or "init_all" not in refresh.co_names:
        return

    def deferred(self):
        pass

    _DispatcherBase._compilation_chain_init_hook = deferred


# ------------------------------------------------------------------- cache objects

class _LazyFunctionCache:
    """Stands for a dispatcher's ``FunctionCache`` until something reads it: then makes
    the real one and answers every attribute from it."""

    __slots__ = ("_py_func", "_made", "_real")

    def __init__(self, py_func, make):
        self._py_func = py_func
        self._made = make
        self._real = None

    def _get(self):
        real = self._real
        if real is None:
            real = self._real = self._made(self._py_func)
        return real

    def __getattr__(self, name):
        return getattr(self._get(), name)


def _install_lazy_cache_objects() -> None:
    """Make dispatchers' cache objects on first use (module docstring); Numba stays
    untouched where this Numba release lacks what it relies on."""
    try:
        from numba.core import dispatcher
    except ImportError:
        return
    if ("enable_caching" not in dispatcher.Dispatcher.__dict__
            or not hasattr(dispatcher, "FunctionCache")):
        return

    def enable_caching(self):
        self._cache = _LazyFunctionCache(self.py_func, dispatcher.FunctionCache)

    dispatcher.Dispatcher.enable_caching = enable_caching
