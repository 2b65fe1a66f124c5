"""The kernel cache (cgrender/core/jit.py): never stale, never in the package tree, and
an unusable cache folder is said once and worked around.

Each test runs a copy of the package in a subprocess with two probe modules of its own:
a cached kernel in one file returning a constant defined in another file, the case
Numba's own cache gets wrong (it only checks the kernel's own file).
"""
from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import cgrender
from cgrender.core import jit

PACKAGE = Path(cgrender.__file__).resolve().parent

PROBE = """
from .jit import jit
from .probe_const import VALUE


@jit
def probe():
    return VALUE * 2
"""

RUN = """
from cgrender.core.probe_kernel import probe
print(probe(), probe.stats.cache_hits.get(probe.signatures[0], 0) if probe.signatures else -1)
"""


@pytest.fixture
def package_copy(tmp_path):
    root = tmp_path / "pkg"
    shutil.copytree(PACKAGE, root / "cgrender",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
    (root / "cgrender" / "core" / "probe_kernel.py").write_text(PROBE)
    (root / "cgrender" / "core" / "probe_const.py").write_text("VALUE = 1\n")
    return root


def run(root, cache, home=None):
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_CACHE_DIR=str(cache),
               HOME=str(home or root.parent / "home"))
    env.pop("XDG_CACHE_HOME", None)
    proc = subprocess.run([sys.executable, "-c", RUN], env=env, capture_output=True,
                          text=True, timeout=120, cwd=root.parent)
    assert proc.returncode == 0, proc.stderr
    value, hits = proc.stdout.split()
    return int(value), int(hits), proc.stderr


def test_editing_a_callee_module_invalidates_the_cached_kernel(package_copy, tmp_path):
    cache = tmp_path / "cache"
    assert run(package_copy, cache)[:2] == (2, 0)          # compiled
    assert run(package_copy, cache)[:2] == (2, 1)          # loaded from the cache
    # change the constant in the *other* file: the kernel's own file is untouched
    (package_copy / "cgrender" / "core" / "probe_const.py").write_text("VALUE = 21\n")
    assert run(package_copy, cache)[:2] == (42, 0)
    assert run(package_copy, cache)[:2] == (42, 1)
    # nothing of Numba's was written into the package tree
    written = [p for p in (package_copy / "cgrender").rglob("*") if p.suffix in (".nbi", ".nbc")]
    assert written == []
    assert any(cache.rglob("probe_kernel.probe-*.nbi"))


def test_editing_an_orchestration_module_keeps_the_cache(package_copy, tmp_path):
    cache = tmp_path / "cache"
    run(package_copy, cache)
    with open(package_copy / "cgrender" / "cli.py", "a") as f:
        f.write("\n# an edit to the command line only\n")
    assert run(package_copy, cache)[:2] == (2, 1)


def test_a_fresh_clone_elsewhere_loads_the_cache_another_clone_wrote(package_copy,
                                                                    tmp_path):
    """The README's CI recipe restores NUMBA_CACHE_DIR into a fresh clone: other
    paths, new mtimes.  The kernels must load, not compile again (Numba stamps a
    source by its contents; the cache folder is keyed on relative paths)."""
    cache = tmp_path / "cache"
    assert run(package_copy, cache)[:2] == (2, 0)
    clone = tmp_path / "clone"
    shutil.copytree(package_copy, clone)
    later = os.stat(clone / "cgrender" / "core" / "probe_kernel.py").st_mtime + 3600
    for path in (clone / "cgrender").rglob("*.py"):
        os.utime(path, (later, later))
    assert run(clone, cache)[:2] == (2, 1)
    # and a touched file with the same contents in the first tree changes nothing either
    os.utime(package_copy / "cgrender" / "core" / "probe_kernel.py", (later, later))
    assert run(package_copy, cache)[:2] == (2, 1)


def test_a_cache_path_that_is_a_file_is_said_once_and_the_default_is_used(package_copy,
                                                                           tmp_path):
    bad = tmp_path / "not_a_folder"
    bad.write_text("x")
    value, _, err = run(package_copy, bad, home=tmp_path / "home")
    assert value == 2
    lines = [ln for ln in err.splitlines() if ln.startswith("cgrender: warning")]
    assert len(lines) == 1 and "is not a folder" in lines[0] and ".cache/cgrender" in lines[0]
    assert any((tmp_path / "home" / ".cache" / "cgrender").rglob("*.nbi"))


def test_a_read_only_warm_cache_is_copied_and_used(monkeypatch, tmp_path, capsys):
    """A pre-warmed cache the process cannot write (checked in-process: as root every
    folder is writable) is copied into the default root, with one warning."""
    ro = tmp_path / "ro"
    (ro / jit.CACHE_KEY / "core").mkdir(parents=True)
    (ro / jit.CACHE_KEY / "core" / "x.nbi").write_text("index")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(ro))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    real = jit._writable_dir
    monkeypatch.setattr(jit, "_writable_dir",
                        lambda p: False if p == ro or ro in p.parents else real(p))
    monkeypatch.setattr(jit, "_said", set())
    folder = jit._choose_cache()
    assert folder == tmp_path / "xdg" / "cgrender" / jit.CACHE_KEY
    assert (folder / "core" / "x.nbi").read_text() == "index"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "read-only" in err[0]


PROBE_OUTLINE = """
from .jit import hot, outline


@outline
def outlined(x):
    return 2.0 * x + 1.0


@hot
def plain(x):
    return 2.0 * x + 1.0
"""

RUN_OUTLINE = """
import numba
from cgrender.core import probe_outline as P
P.outlined(1.0)
P.plain(1.0)


@numba.njit
def caller(a, b):
    return P.outlined(a) + P.plain(b)


ir = caller.inspect_llvm(caller.signatures[0]) if caller(1.0, 2.0) == 8.0 else ""
calls = [ln for ln in ir.splitlines() if " call " in ln]
print(*(sum(("@" + f.overloads[f.signatures[0]].fndesc.mangled_name + "(") in ln
            for ln in calls) for f in (P.outlined, P.plain)),
      P.outlined.stats.cache_hits.get(P.outlined.signatures[0], 0))
"""


def test_an_outline_function_stays_a_call_also_when_loaded_from_the_cache(package_copy,
                                                                        tmp_path):
    """@outline (LLVM ``noinline``): a caller keeps calling it, while an ordinary
    compiled function of the same body is inlined by LLVM; the attribute survives
    the cache (the second run loads the callee and links its cached module)."""
    (package_copy / "cgrender" / "core" / "probe_outline.py").write_text(PROBE_OUTLINE)
    env = dict(os.environ, PYTHONPATH=str(package_copy),
               NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    for hits in (0, 1):
        proc = subprocess.run([sys.executable, "-c", RUN_OUTLINE], env=env,
                              capture_output=True, text=True, timeout=120,
                              cwd=package_copy.parent)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.split() == ["1", "0", str(hits)]


PROBE_FLAVOURS = """
from .jit import band_hot, hot_callee


@hot_callee
def twice(x):
    return 2.0 * x


@band_hot
def kernel(a, out):
    for i in range(a.shape[0]):
        out[i] = twice(a[i]) + 1.0
"""

RUN_FLAVOURS = """
import numpy as np
from cgrender.core import probe_flavours as P
out = np.zeros(3)
P.kernel(np.arange(3.0), out)
hits = sum(P.kernel.stats.cache_hits.values())
if not hits:    # compiled here (not loaded): what its library and its callee's hold
    cres = P.kernel.overloads[P.kernel.signatures[0]]
    wrapper = cres.library._final_module.get_function(cres.fndesc.llvm_cpython_wrapper_name)
    callee = P.twice.overloads[P.twice.signatures[0]]
    print(type(callee.library).__name__,
          callee.library.get_pointer_to_function(callee.fndesc.llvm_func_name),
          b"optnone" in b" ".join(wrapper.attributes).split())
print(out.tolist(), hits)
"""


def test_callees_are_linked_only_and_band_wrappers_are_unoptimised(package_copy, tmp_path):
    """A callee's library has no machine code of its own (core/jit.py: its callers link
    its module), and a band kernel's Python wrapper is marked ``optnone``; the kernel
    computes the same, compiled and then loaded from the cache, the callee linked in."""
    (package_copy / "cgrender" / "core" / "probe_flavours.py").write_text(PROBE_FLAVOURS)
    env = dict(os.environ, PYTHONPATH=str(package_copy),
               NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    outs = []
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", RUN_FLAVOURS], env=env,
                              capture_output=True, text=True, timeout=120,
                              cwd=package_copy.parent)
        assert proc.returncode == 0, proc.stderr
        outs.append(proc.stdout.splitlines())
    assert outs[0] == ["LinkOnlyLibrary 0 True", "[1.0, 3.0, 5.0] 0"]
    assert outs[1] == ["[1.0, 3.0, 5.0] 1"]


def _relative_imports(path: Path) -> set[str]:
    """Package-relative paths of the modules ``path`` imports (relative imports only)."""
    rel = path.relative_to(PACKAGE)
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = rel.parent
            for _ in range(node.level - 1):
                base = base.parent
            parts = (node.module or "").split(".") if node.module else []
            target = base.joinpath(*parts)
            names = [target / a.name for a in node.names] + [target]
            for t in names:
                # a name-less target is the package itself (``from .. import x``)
                for cand in ([t.with_suffix(".py")] if t.name else []) + [t / "__init__.py"]:
                    if (PACKAGE / cand).exists():
                        out.add(cand.as_posix())
    return out


def test_orchestration_modules_hold_no_kernels_and_no_kernel_module_imports_them():
    for name in jit.ORCHESTRATION:
        text = (PACKAGE / name).read_text()
        assert not re.search(r"njit|^\s*@(jit|hot|band|band_hot|parallel|jit_numpy_errors)\b", text,
                             re.M), name
    decorated = re.compile(r"^\s*@(jit|hot|band|band_hot|parallel|jit_numpy_errors)\b|njit", re.M)
    kernels = [p.relative_to(PACKAGE).as_posix() for p in jit.kernel_sources()
               if decorated.search(p.read_text())]
    assert len(kernels) > 20
    # everything a kernel module imports, transitively, must be in the cache key
    seen, todo = set(), list(kernels)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo.extend(_relative_imports(PACKAGE / name) - {"__init__.py"})
    assert not seen & jit.ORCHESTRATION, seen & jit.ORCHESTRATION


def test_a_callee_called_from_python_runs_an_uncached_twin():
    """@callee kernels have no Python wrapper (core/jit.py): a Python call goes to a
    twin compiled with one, which computes the same thing (mask 0 clips nothing: the
    triangle comes back as given, with the identity weights)."""
    import numpy as np

    from cgrender.backends.raster import rasterize as R
    va, vb, vc = (0.0, 0.0, 0.5, 1.0), (1.0, 0.0, 0.5, 2.0), (0.0, 1.0, -0.5, 1.5)
    cv, cb, n = R._clip_triangle(va, vb, vc, 0, 1.0)
    assert n == 3
    assert np.array_equal(cv[:3], np.array([va, vb, vc]))
    assert np.array_equal(cb[:3], np.eye(3))
    twin = R._clip_triangle._twin
    assert twin is not None and twin is not R._clip_triangle
    # not cached: a cache index cannot tell the twin's variant from the callee's
    from numba.core.caching import NullCache
    assert isinstance(twin._cache, NullCache)
    assert not isinstance(R._clip_triangle._cache, NullCache)
