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
x = getattr(kernel_mod, sys.argv[1])(np.arange(4.0))
print('numba.np.arraymath' in sys.modules, 'scipy' in sys.modules, x)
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
    SciPy hidden; every run gives the same result."""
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
    assert out["loop", "miss"] == ["True", "False", "14.0"]
    assert out["loop", "hit"] == ["False", "False", "14.0"]
    assert out["argmax", "miss"] == ["True", "False", "17.0"]
    assert out["argmax", "hit"] == ["True", "False", "17.0"]
