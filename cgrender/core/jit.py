"""The Numba flavours every kernel is compiled with, and the kernel cache they share.

Flavours (each a decorator; all cached on disk)::

    @jit        ordinary compiled function: helpers, builders, per-call kernels
    @hot        no reference counting (``_nrt=False``): loops over the scene bundles that
                never allocate; without it Numba increfs and decrefs every array of a
                bundle around each inner call, atomically, on counters the threads share
    @band       releases the GIL (``nogil=True``): kernels over a band of rows or a range
                of items, run on a pool of Python threads by core/parallel.py instead of
                ``prange``, whose parallel lowering costs seconds of first-run compile;
                their Python wrapper is not optimised (:func:`_pipeline`)
    @parallel   ``prange`` kernels (``parallel=True``): kept only for short, simple
                loops where a thread pool would not pay
    @jit_numpy_errors   ``error_model="numpy"``: division by zero gives inf / nan
                instead of raising (evaluators of user expressions)
    @outline    no reference counting, and never inlined into a caller, not even by
                LLVM (``noinline``): a big callee on a rare path of a hot loop
    @fused      no reference counting, and always inlined by LLVM (``alwaysinline``):
                what @hot_inline does, without Numba copying and retyping the IR

    @jit_inline, @hot_inline   Numba-IR inlining (``inline='always'``), kept for the
                small helpers of the per-ray and per-sample inner loops only (below)
    @callee, @hot_callee   :data:`jit` and :data:`hot` for functions that only kernels
                call: compiled without the Python wrapper (as @outline and @fused)

No flavour builds Numba's C-callable wrapper (``no_cfunc_wrapper``): nothing calls a
kernel through a C function pointer.  Functions that only other kernels call (@callee,
@hot_callee, @outline, @fused) are also compiled without the Python wrapper, which
unboxes every argument (each array of each bundle) from Python objects: both wrappers
are lowered, optimised and turned into machine code in every first-run compile, for
about a tenth of a cold raster render's CPU (measured).  Called from Python anyway (a
test, a session), such a function runs an uncached twin compiled with the wrapper.
Their code is compiled into link-only libraries (``_LinkOnlyLibrary``): optimised LLVM
modules that callers link in, never turned into machine code of their own.

Elsewhere nothing inlines at the Numba-IR level: Numba deep-copies the callee's IR into
every caller, which cost most of the first-run compile time; LLVM inlines small callees
across functions on its own once the modules are linked.

The cache
---------
Kernels are cached under ``<root>/<key>/``, where

- ``root`` is ``$NUMBA_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/cgrender`` (default
  ``~/.cache/cgrender``).  Nothing is ever written into the installed package;
- ``key`` = ``cgrender-<version>-<sources>-numba-<version>-<cpu>``: ``sources`` is a
  hash of every ``.py`` file of the package a kernel can depend on (all but the
  orchestration modules listed in ORCHESTRATION), so changing any of them (a constant,
  an inlined callee in another module) gives a new, empty cache, and a stale kernel
  can never be loaded; ``cpu`` hashes the LLVM host CPU name and features.

A root that cannot be used (a regular file, no permission) is reported once on stderr
and the default root is used instead.  A read-only root whose ``key`` folder exists (a
pre-warmed CI cache) is copied once into the default root and used from there.  When
no root is usable the kernels are compiled in every run (said once).

The locator is installed in front of Numba's own, for every ``cache=True`` function
defined in a file of this package (whatever decorator made it); functions elsewhere
keep Numba's usual locators.

Processes sharing CACHE_DIR compile each kernel variant once: a cache miss takes a
per-(function, signature) file lock, so the second process waits and loads what the
first compiled (core/compile_lock.py); saves are locked too (:func:`_locked_save`).
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import tempfile
from pathlib import Path

import numba
from numba.core.caching import (
    CacheImpl,
    IndexDataCacheFile,
    _CacheLocator,
    _SourceFileBackedLocatorMixin,
)
from numba.core.registry import CPUDispatcher

PACKAGE_DIR = Path(__file__).resolve().parent.parent


#: modules that define no kernel and that no kernel module imports, even indirectly
#: (orchestration: command line, scene files, reports); editing them keeps the cache.
#: tests/test_jit.py checks the rule on the import graph.
ORCHESTRATION = frozenset({
    "__init__.py", "cli.py", "api.py", "rendering.py", "animate.py", "regress.py", "report.py",
    "warmup.py", "core/numba_lean.py",
    "distributed.py", "rayscene.py", "scene/loader.py", "scene/schema.py", "scene/suite.py",
    "scene/build.py", "film/compare.py", "scene/located.py", "scene/params.py",
    *(f"scene/sections/{m}.py" for m in (
        "__init__", "__main__", "animation", "camera", "curves", "implicits", "lights",
        "materials", "meshes", "objects", "points", "primitives", "render", "skeletons",
        "subdivide", "transform")),
})


def kernel_sources() -> list[Path]:
    """The package's .py files a cached kernel can depend on (all but ORCHESTRATION)."""
    return [p for p in sorted(PACKAGE_DIR.rglob("*.py"))
            if p.relative_to(PACKAGE_DIR).as_posix() not in ORCHESTRATION]


def _source_hash() -> str:
    """sha256 over (relative path, contents) of every kernel source file."""
    h = hashlib.sha256()
    for path in kernel_sources():
        h.update(str(path.relative_to(PACKAGE_DIR)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _cpu_tag() -> str:
    import llvmlite.binding as llvm
    name = llvm.get_host_cpu_name()
    feats = llvm.get_host_cpu_features().flatten()
    return f"{name}-{hashlib.sha256(feats.encode()).hexdigest()[:8]}"


def _version() -> str:
    # the package's own string, not importlib.metadata's (a scan of every installed
    # distribution, ~10 ms of each warm run); the sources are hashed apart anyway
    from .. import __version__
    return __version__


SOURCE_HASH = _source_hash()
CACHE_KEY = (f"cgrender-{_version()}-{SOURCE_HASH}-numba-{numba.__version__}"
             f"-{_cpu_tag()}")

_said: set[str] = set()


def _say_once(message: str) -> None:
    if message not in _said:
        _said.add(message)
        print(f"cgrender: warning: {message}", file=sys.stderr)


def _writable_dir(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def _default_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cgrender"


def _copy_tree(src: Path, dst: Path) -> bool:
    import shutil
    tmp = Path(tempfile.mkdtemp(prefix=".copy-", dir=dst.parent))
    try:
        shutil.copytree(src, tmp, dirs_exist_ok=True)
        os.replace(tmp, dst)
        return True
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)
        return dst.is_dir()


def _choose_cache() -> Path | None:
    """The cache folder for this build of the package (module docstring), or None."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    default = _default_root()
    if user:
        root = Path(user)
        folder = root / CACHE_KEY
        if _writable_dir(folder):
            return folder
        fallback = default / CACHE_KEY
        if folder.is_dir() and os.access(folder, os.R_OK | os.X_OK):
            if (fallback.is_dir() or (_writable_dir(default) and _copy_tree(folder, fallback))) \
                    and _writable_dir(fallback):
                _say_once(f"kernel cache {root} is read-only: its kernels were copied to "
                          f"{default}, which is used instead")
                return fallback
        what = "is not a folder" if root.exists() and not root.is_dir() else "is not writable"
        if _writable_dir(fallback):
            _say_once(f"kernel cache NUMBA_CACHE_DIR={root} {what}: using {default} instead")
            return fallback
        _say_once(f"kernel cache NUMBA_CACHE_DIR={root} {what}, nor is {default}: kernels "
                  "are compiled on every run")
        return None
    folder = default / CACHE_KEY
    if _writable_dir(folder):
        return folder
    _say_once(f"kernel cache {default} is not writable: kernels are compiled on every run "
              "(set NUMBA_CACHE_DIR to a writable folder)")
    return None


def _prune(folder: Path, keep: int = 4) -> None:
    """Remove all but the ``keep`` newest cache folders of other builds beside ``folder``
    (each source edit makes a new one)."""
    import shutil
    try:
        siblings = sorted((p for p in folder.parent.glob("cgrender-*") if p.is_dir()
                           and p != folder), key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    for old in siblings[keep - 1:]:
        shutil.rmtree(old, ignore_errors=True)


def _private_cache() -> Path:
    """A folder of this process only, removed at exit: with no usable cache, kernels still
    must not fall through to Numba's in-tree locator (the package's __pycache__)."""
    import atexit
    import shutil
    path = Path(tempfile.mkdtemp(prefix="cgrender-kernels-"))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


CACHE_DIR = _choose_cache()
#: no usable cache: CACHE_DIR is this process's own, removed at exit
CACHE_PRIVATE = CACHE_DIR is None
if CACHE_DIR is None:
    CACHE_DIR = _private_cache()
elif not (CACHE_DIR / "warm-raster").exists() and not (CACHE_DIR / "warm-trace").exists():
    _prune(CACHE_DIR)


class _PackageLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
    """Cache files of a cgrender source file, under CACHE_DIR (module docstring)."""

    def __init__(self, py_func, py_file, rel):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(CACHE_DIR / rel.parent)

    def get_cache_path(self):
        return self._cache_path

    @classmethod
    def from_function(cls, py_func, py_file):
        try:
            rel = Path(py_file).resolve().relative_to(PACKAGE_DIR)
        except ValueError:
            return None         # not ours: Numba's own locators decide
        return cls(py_func, py_file, rel)


if _PackageLocator not in CacheImpl._locator_classes:
    CacheImpl._locator_classes.insert(0, _PackageLocator)


@contextlib.contextmanager
def _cache_lock():
    """An exclusive lock on CACHE_DIR across processes (POSIX ``flock``; none elsewhere)."""
    try:
        import fcntl
        fd = os.open(CACHE_DIR / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    except (ImportError, OSError):
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)      # closing releases the lock


def _locked_save(self, key, data, _save=IndexDataCacheFile.save):
    """Numba's cache save, under :func:`_cache_lock` for files in CACHE_DIR.

    Numba reads a function's index, picks the first free data-file name and writes both,
    unlocked: two processes saving two signatures of one function at once (``cgrender
    warmup`` compiles both backends in two processes; core/precompile.py compiles half a
    backend in a helper process) could both pick ``.1.nbc`` and leave the index naming
    the other's machine code.  Saves take milliseconds, so one lock for all costs nothing."""
    if not str(self._cache_path).startswith(str(CACHE_DIR)):
        return _save(self, key, data)
    with _cache_lock():
        return _save(self, key, data)


if not getattr(IndexDataCacheFile.save, "_cgrender_locked", False):
    _locked_save._cgrender_locked = True
    IndexDataCacheFile.save = _locked_save


def _shared_cache(cache) -> bool:
    """A cache of this package's kernels that other processes can read too."""
    return isinstance(getattr(getattr(cache, "_impl", None), "locator", None), _PackageLocator)


# one compile per kernel variant across the processes sharing CACHE_DIR (the CLI and its
# precompile helper, warmup's two backends, Dask or pytest-xdist workers); a private
# cache has no other reader
if not CACHE_PRIVATE:
    from cgrender.core import compile_lock
    compile_lock.install(_shared_cache)


def _flavour(**options):
    options = {"no_cfunc_wrapper": True, **options}

    def decorate(fn):
        return numba.njit(cache=True, **options)(fn)
    return decorate


class _CalleeDispatcher(CPUDispatcher):
    """A dispatcher compiled without the Python wrapper (``no_cpython_wrapper``), for
    calls from other kernels only (module docstring).  Its machine code has no entry
    point Python could call, so a call from Python goes to a twin: the same function
    compiled with the wrapper, not cached (two variants of one function in one cache
    index could not be told apart), made at the first such call."""

    _twin = None

    def __call__(self, *args, **kwargs):
        if self._twin is None:
            self._twin = numba.njit(**self._twin_options)(self.py_func)
        return self._twin(*args, **kwargs)


def _callee_flavour(**options):
    attribute = options.pop("attribute", None)
    noalias = options.pop("noalias", False)
    pipeline = _pipeline(attribute, noalias, link_only=True)

    def decorate(fn):
        disp = _CalleeDispatcher(
            py_func=fn, locals={}, targetoptions={"nopython": True, "no_cfunc_wrapper": True,
                                                  "no_cpython_wrapper": True, **options},
            pipeline_class=pipeline)
        disp.enable_caching()
        # the twin keeps the LLVM attribute (same machine code), not the link-only library
        extra = {} if attribute is None else {
            "pipeline_class": _pipeline(attribute, noalias)}
        disp._twin_options = {**options, **extra}
        return disp
    return decorate


# ------------------------------------------------------------------ link-only libraries
# A callee's own machine code is never run: it has no Python wrapper, and every caller
# links the callee's optimised LLVM module into its own and compiles the whole again
# (Numba's ``add_linking_library``).  Numba still turns each callee's module, with all of
# its own callees linked in, into machine code, and caches that: a deep call tree pays
# codegen for every subtree once per level.  A callee's library is therefore link-only:
# it is optimised as usual (callers link exactly the module they linked before), but
# never handed to the JIT engine, and the cache stores its linkable bitcode only.

_LINK_ONLY = "cgrender-link-only"


def _link_only_library_class():
    import llvmlite.binding as ll
    from llvmlite import ir as llvmir
    from numba.core.codegen import JITCodeLibrary

    class LinkOnlyLibrary(JITCodeLibrary):
        """A JITCodeLibrary that is linked into callers only (comment above)."""

        def _finalize_final_module(self):
            self._finalize_dynamic_globals()
            self._verify_declare_only_symbols()
            self._add_environments(self._final_module)
            self._finalized = True

        def _add_environments(self, module):
            # Numba stores the address of each function's Environment in a global of its
            # module after compiling or loading it (``codegen.set_env``); only those
            # globals (no code) go to the engine, so that store has its target
            names = [gv.name for gv in module.global_variables
                     if gv.name.startswith("_ZN08NumbaEnv") and not gv.is_declaration]
            if not names:
                return
            env = self._codegen._create_empty_module(self.name + ".env")
            for name in names:
                gv = llvmir.GlobalVariable(env, llvmir.IntType(8).as_pointer(), name=name)
                gv.linkage = "common"
                gv.initializer = llvmir.Constant(gv.type.pointee, None)
            mod = ll.parse_assembly(str(env))
            self._codegen._add_module(mod)
            self._codegen._engine.finalize_object()
            self._env_module = mod      # keeps it alive with the library

        def get_pointer_to_function(self, name):
            self._ensure_finalized()
            return 0        # no entry point: called from other kernels only

        def serialize_using_object_code(self):
            self._ensure_finalized()
            return (self.name, _LINK_ONLY, self._get_module_for_linking().as_bitcode())

    unserialize = JITCodeLibrary._unserialize.__func__

    def _unserialize(cls, codegen, state):
        name, kind, data = state
        if kind != _LINK_ONLY:
            return unserialize(cls, codegen, state)
        self = LinkOnlyLibrary(codegen, name)
        self._shared_module = self._final_module = ll.parse_bitcode(data)
        self._finalize_final_module()
        return self

    JITCodeLibrary._unserialize = classmethod(_unserialize)
    return LinkOnlyLibrary


_LinkOnlyLibrary = _link_only_library_class()


def _pipeline(attribute: str | None = None, noalias: bool = False, link_only: bool = False,
              cold_wrapper: bool = False):
    """A Numba compiler that differs from the default one in its lowering only.

    ``link_only``: the function's library is a :data:`_LinkOnlyLibrary` (callees).
    ``attribute``: the LLVM function attribute (``noinline`` for :data:`outline`,
    ``alwaysinline`` for :data:`fused`) set on the function's definition while it is
    lowered, so it travels with the LLVM module every caller links in (also from the
    cache: the linked module is stored as bitcode, attributes and all).  ``noalias``:
    every pointer argument is marked ``noalias`` too (Numba's ``noalias`` flag), a
    promise that no two array arguments share memory.  ``cold_wrapper``: the Python
    wrapper is left unoptimised (LLVM ``optnone``), for kernels Python calls a few times
    per render (:data:`band`): it unboxes every array of every bundle argument, and
    optimising that code cost more than a second of a cold trace render (the tracer's
    row kernel takes about a hundred arrays), to save microseconds per call."""
    from llvmlite import ir as llvmir
    from numba.core import lowering
    from numba.core.callwrapper import PyCallWrapper
    from numba.core.compiler import CompilerBase, DefaultPassBuilder
    from numba.core.compiler_machinery import register_pass
    from numba.core.typed_passes import NativeLowering

    class FlavourLower(lowering.Lower):
        def pre_lower(self):
            super().pre_lower()
            if attribute is not None:
                self.function.attributes.add(attribute)

        def create_cpython_wrapper(self, release_gil=False):
            if not cold_wrapper or self.genlower:
                return super().create_cpython_wrapper(release_gil)
            # numba's CPUContext.create_cpython_wrapper, the wrapper marked optnone
            ctx, fndesc = self.context, self.fndesc
            module = ctx.create_module("wrapper")
            fnty = ctx.call_conv.get_function_type(fndesc.restype, fndesc.argtypes)
            callee = llvmir.Function(module, fnty, fndesc.llvm_func_name)
            PyCallWrapper(ctx, module, callee, fndesc, self.env, call_helper=self.call_helper,
                          release_gil=release_gil).build()
            wrapper = module.get_global(fndesc.llvm_cpython_wrapper_name)
            wrapper.attributes.add("noinline")      # optnone requires it
            wrapper.attributes.add("optnone")
            self.library.add_ir_module(module)

    @register_pass(mutates_CFG=True, analysis_only=False)
    class FlavourLowering(NativeLowering):
        _name = (f"cgrender_{attribute}_{'link' if link_only else 'jit'}"
                 f"{'_cold' if cold_wrapper else ''}_lowering")

        @property
        def lowering_class(self):
            return FlavourLower

        def run_pass(self, state):
            if state.library is None and link_only:
                state.library = _LinkOnlyLibrary(state.targetctx.codegen(),
                                                 state.func_id.func_qualname)
                state.library.enable_object_caching()
            return super().run_pass(state)

    class FlavourCompiler(CompilerBase):
        def define_pipelines(self):
            if noalias:
                self.state.flags.noalias = True
            pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
            pm.passes = [(FlavourLowering if p is NativeLowering else p, what)
                         for p, what in pm.passes]
            pm.finalize()
            return [pm]

    return FlavourCompiler


jit = _flavour()
hot = _flavour(_nrt=False)
# the Python wrapper unoptimised (``cold_wrapper``): called a few times per render
band = _flavour(nogil=True, pipeline_class=_pipeline(cold_wrapper=True))
band_hot = _flavour(nogil=True, _nrt=False, pipeline_class=_pipeline(cold_wrapper=True))
parallel = _flavour(parallel=True)
# Numba-IR inlining, only for the small helpers of the per-sample inner loops (the
# raster stage's edge functions and the fragment stage's per-sample shading): LLVM does
# not inline across Numba functions there on its own, and without it RayScene throughput
# fell to 0.41 of Embree's from 0.72 and a raster frame took 2-2.5x as long (measured).
# accel/'s traversal helpers are @fused instead (LLVM inlines them: the same throughput,
# without Numba copying the walk's IR into each caller).  Everything else compiles
# faster without it.
jit_inline = _flavour(inline="always")
hot_inline = _flavour(_nrt=False, inline="always")
jit_numpy_errors = _flavour(error_model="numpy")
# for functions only other kernels call (module docstring)
callee = _callee_flavour()
hot_callee = _callee_flavour(_nrt=False)
# Never inlined, also not by LLVM (``noinline``): a big callee that a hot loop calls on
# some of its paths only (the texture lookup of the fragment stage).  Inlined, LLVM
# optimised the loop with the callee's body in it and an untextured raster frame took
# 1.45x as long (measured); kept out of line, its helpers can be ordinary compiled
# functions that LLVM inlines into it, which compiles several times faster than
# Numba-IR inlining.
outline = _callee_flavour(_nrt=False, attribute="noinline")
# :data:`outline` for loops over lanes of independent pixels (the fragment stage's
# spans), made so that LLVM vectorises them: IEEE division (error_model="numpy": x / 0
# gives inf or nan, without a ZeroDivisionError test and branch after each division)
# and ``noalias`` array arguments (the caller must never pass one array twice), so
# loads of one array are not redone after each store to another.
outline_lanes = _callee_flavour(_nrt=False, error_model="numpy", attribute="noinline",
                                noalias=True)
# Always inlined, by LLVM (``alwaysinline``) instead of Numba: compiled once per
# signature like any function, then LLVM pastes its optimised body into each caller.
fused = _callee_flavour(_nrt=False, attribute="alwaysinline")


def warm_marker(name: str) -> Path | None:
    """The file that says the kernels of ``name`` (raster, trace, ...) are in the cache."""
    return None if CACHE_DIR is None else CACHE_DIR / f"warm-{name}"


def is_warm(name: str) -> bool:
    marker = warm_marker(name)
    return marker is not None and marker.exists()


def mark_warm(name: str) -> None:
    marker = warm_marker(name)
    if marker is None or marker.exists():    # every render calls this: write it once
        return
    try:
        marker.write_text("kernels compiled and cached\n")
    except OSError:
        pass
