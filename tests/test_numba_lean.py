"""core/numba_lean.py: the runtime's machine code saved in the kernel cache and loaded back."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

RUN = """
import sys
from cgrender.core.numba_lean import import_numba
import_numba()
from numba.core.runtime import nrtdynmod
calls = []
create = nrtdynmod.create_nrt_module
def counted(ctx):
    calls.append(1)
    return create(ctx)
nrtdynmod.create_nrt_module = counted
import numba
import numpy as np
from cgrender.core import numba_lean

@numba.njit
def cumulative(n):
    out = np.empty(n)          # an allocation: the kernel needs the runtime
    s = 0.0
    for i in range(n):
        s += i * 0.5
        out[i] = s
    return out

total = float(cumulative(5).sum())      # compiles: the runtime is initialised first
print(len(calls), total, numba_lean.nrt_file().name)
"""


def _run(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(ROOT)]))
    r = subprocess.run([sys.executable, "-c", RUN], capture_output=True, text=True, env=env,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    compiled, total, name = r.stdout.split()
    return int(compiled), float(total), name


def test_runtime_is_compiled_once_then_loaded_and_a_damaged_file_is_ignored(tmp_path):
    # create_nrt_module is patched after the lean import, so a compile is counted there
    first = _run(tmp_path)
    assert first[0] == 1 and first[1] == 0.5 * (0 + 1 + 3 + 6 + 10)
    files = list((tmp_path / "cache").rglob("nrt-*.bin"))
    assert [f.name for f in files] == [first[2]]
    assert _run(tmp_path) == (0,) + first[1:]              # loaded, not compiled
    blob = bytearray(files[0].read_bytes())
    blob[len(blob) // 2] ^= 0xFF                           # a damaged file ...
    files[0].write_bytes(bytes(blob))
    assert _run(tmp_path) == first                         # ... compiles again, same result
    files[0].write_bytes(b"")                              # a truncated one too
    assert _run(tmp_path) == first
    assert _run(tmp_path) == (0,) + first[1:]              # and was rewritten whole


LEAN = """
import sys
from cgrender.core.numba_lean import import_numba
import_numba()
import numpy as np
import kernel_mod
from numba.core import entrypoints
kernel = getattr(kernel_mod, sys.argv[1])
unmade = kernel._cache._real is None        # the cache object waits for the first call
x = kernel(np.arange(4.0))
print('numba.np.arraymath' in sys.modules, 'scipy' in sys.modules, x,
      entrypoints._already_initialized, unmade, sum(kernel.stats.cache_hits.values()))
"""

KERNELS = """
import numba
import numpy as np

@numba.njit(cache=True)
def loop(a):
    s = 0.0
    for v in a:
        s += v * v
    return s

@numba.njit(cache=True)
def argmax(a):
    return np.sum(a * a) + np.argmax(a)
"""


def test_lean_numba_import_loads_cached_kernels_without_numpy_implementations(tmp_path):
    """The command line's Numba import (core/numba_lean.py): a cache hit of a plain
    kernel imports neither Numba's NumPy implementations (arraymath) nor SciPy; a compile,
    or a hit whose environment names arraymath (np.argmax raises), imports arraymath with
    SciPy hidden; only a compile scans the extension entry points; a dispatcher's cache
    object is made at its first call and still hits; every run gives the same result."""
    (tmp_path / "kernel_mod.py").write_text(KERNELS)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]))
    out = {}
    for kernel in ("loop", "argmax"):
        for run_ in ("miss", "hit"):
            r = subprocess.run([sys.executable, "-c", LEAN, kernel], capture_output=True,
                               text=True, env=env, cwd=tmp_path)
            assert r.returncode == 0, r.stderr
            out[kernel, run_] = r.stdout.split()
    # the extension entry points are scanned by a compile only
    assert out["loop", "miss"] == ["True", "False", "14.0", "True", "True", "0"]
    assert out["loop", "hit"] == ["False", "False", "14.0", "False", "True", "1"]
    assert out["argmax", "miss"] == ["True", "False", "17.0", "True", "True", "0"]
    assert out["argmax", "hit"] == ["True", "False", "17.0", "False", "True", "1"]


LINK = """
import sys
from cgrender.core import numba_lean
numba_lean.import_numba()
import numba
from llvmlite import binding as ll
seen = []
elf = numba_lean.elf_defined_symbols
numba_lean.elf_defined_symbols = lambda obj: seen.append(elf(obj)) or seen[-1]
import kernel_mod
print(kernel_mod.callee(2.0))
lib = next(iter(kernel_mod.callee.overloads.values())).library
lazy = '_cgrender_bitcode' in lib.__dict__
bitcode = lib.__dict__.get('_cgrender_bitcode')

@numba.njit
def caller(x):               # compiled here: links the loaded callee's library
    return kernel_mod.callee(x) + 1.0

print(caller(2.0), lazy, '_cgrender_bitcode' in lib.__dict__)
if bitcode is not None:
    mod = ll.parse_bitcode(bitcode)
    names = {g.name for gs in (mod.functions, mod.global_variables) for g in gs
             if not g.is_declaration}
    print(names == seen[-1], len(names) > 0)
"""

CALLEE = """
import numba

@numba.njit(cache=True)
def callee(x):
    return x * x + 0.5
"""


def test_cached_kernels_load_without_bitcode_and_still_link(tmp_path):
    """A cache hit keeps its bitcode unparsed; a later compile that calls it parses it
    and links; the ELF symbol table names exactly the bitcode's defined symbols."""
    (tmp_path / "kernel_mod.py").write_text(CALLEE)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(tmp_path), str(ROOT)]))
    out = []
    for _ in range(2):          # a miss (compiled here), then a hit (loaded)
        r = subprocess.run([sys.executable, "-c", LINK], capture_output=True, text=True,
                           env=env, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        out.append(r.stdout.split())
    assert out[0] == ["4.5", "5.5", "False", "False"]
    assert out[1] == ["4.5", "5.5", "True", "False", "True", "True"]


def test_elf_symbols_of_other_bytes_are_none():
    from cgrender.core.numba_lean import elf_defined_symbols

    assert elf_defined_symbols(b"") is None
    assert elf_defined_symbols(b"\x7fELF\x02\x01" + b"\0" * 10) is None     # truncated
    assert elf_defined_symbols(b"\xcf\xfa\xed\xfe" + b"\0" * 60) is None    # Mach-O


ARRAYS = """
import numpy as np
arrays = [np.zeros(3), np.zeros((2, 3), np.float32), np.zeros((2, 3), order="F"),
          np.zeros((4, 4), np.int32)[:, ::2], np.zeros(()), np.zeros(5, np.uint8)[::-1],
          np.zeros(3, np.dtype([("a", "<f8"), ("b", "<i4")])), np.zeros(2, "M8[s]")]
ro = np.zeros(3)
ro.flags.writeable = False
arrays.append(ro)
"""

TYPEOF = """
import sys
from cgrender.core.numba_lean import import_numba
import_numba()
import numpy as np
import numba
""" + ARRAYS + """
ours = [str(numba.typeof(a)) for a in arrays]
plain = 'numpy.ma' not in sys.modules
try:
    numba.typeof(np.ma.masked_array([1.0, 2.0]))
    masked = "typed"
except numba.core.errors.NumbaTypeError:
    masked = "refused"
print(plain, masked)
print(repr(ours))
"""


def test_plain_arrays_are_typed_as_numba_types_them_without_numpy_ma(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-c", TYPEOF], capture_output=True, text=True,
                       env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    first, second = r.stdout.splitlines()
    assert first == "True refused"
    import numba

    here = {}
    exec(ARRAYS, here)
    # this process's typeof is Numba's own
    assert eval(second) == [str(numba.typeof(a)) for a in here["arrays"]]
