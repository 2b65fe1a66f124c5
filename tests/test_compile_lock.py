"""core/compile_lock.py: processes sharing a kernel cache compile each variant once."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# a child: waits for the "go" file, then calls one small cached kernel and reports which
# dispatchers it compiled (numba:compile events) and what it loaded from the cache
CHILD = r"""
import json, sys, time
from pathlib import Path
import numpy as np
from numba.core import event
from cgrender.core import compile_lock
from cgrender.geometry import halfedge

compiled = []

class Compiles(event.Listener):
    def on_start(self, e):
        pass
    def on_end(self, e):
        compiled.append(e.data["dispatcher"].py_func.__name__)

event.register("numba:compile", Compiles())
Path(sys.argv[2]).touch()
while not Path(sys.argv[1]).exists():
    time.sleep(0.001)
out = halfedge.scatter_add(np.array([0, 1, 1, 3]), np.arange(8.0).reshape(4, 2), 4)
print(json.dumps({"compiled": compiled, "stats": compile_lock.stats, "out": out.tolist(),
                  "hits": sum(halfedge._scatter_add.stats.cache_hits.values())}))
"""


def _env(cache: Path) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


@pytest.mark.skipif(sys.platform == "win32", reason="flock is POSIX")
def test_two_processes_compile_a_variant_once(tmp_path):
    """Started together on an empty cache, one child compiles _scatter_add and the other
    loads it from the cache (without the lock both compile: they miss at once)."""
    go = tmp_path / "go"
    kids = [subprocess.Popen([sys.executable, "-c", CHILD, str(go), str(tmp_path / f"r{i}")],
                             env=_env(tmp_path / "cache"), stdout=subprocess.PIPE, text=True)
            for i in range(2)]
    deadline = time.monotonic() + 120
    while not all((tmp_path / f"r{i}").exists() for i in range(2)):
        assert time.monotonic() < deadline and all(k.poll() is None for k in kids)
        time.sleep(0.01)
    go.touch()                  # both call the kernel now, on a cache that has nothing
    reports = []
    for k in kids:
        out, _ = k.communicate(timeout=300)
        assert k.returncode == 0
        reports.append(json.loads(out.strip().splitlines()[-1]))
    expected = [[0.0, 1.0], [6.0, 8.0], [0.0, 0.0], [6.0, 7.0]]
    assert all(r["out"] == expected for r in reports)
    compiles = [r["compiled"].count("_scatter_add") for r in reports]
    assert sorted(compiles) == [0, 1]
    loader = reports[compiles.index(0)]
    assert loader["hits"] == 1
    # the compiler compiled under its lock; the loader either waited for it or (on a
    # loaded machine) started after the save and found the kernel at once
    assert reports[compiles.index(1)]["stats"]["locked"] == 1
    assert loader["stats"]["loaded_after_wait"] == loader["stats"]["waited"]
    locks = list((tmp_path / "cache").rglob("halfedge._scatter_add-*.lock"))
    assert len(locks) == 1


def test_unknown_numba_keeps_plain_behaviour(tmp_path):
    """Where Numba's caching classes are not laid out as the hook expects (here
    FunctionCache defines its own load_overload), nothing is hooked and kernels still
    compile."""
    code = (
        "from numba.core.caching import Cache, FunctionCache\n"
        "FunctionCache.load_overload = Cache.load_overload\n"
        "from numba.core.dispatcher import Dispatcher\n"
        "plain = Dispatcher.compile\n"
        "import numpy as np\n"
        "from cgrender.geometry import halfedge\n"
        "assert Dispatcher.compile is plain\n"
        "print(halfedge.scatter_add(np.array([1, 1]), np.ones((2, 1)), 2).ravel().tolist())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=_env(tmp_path / "cache"),
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[0.0, 2.0]"
