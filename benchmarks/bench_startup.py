"""Start-up: the first picture on a fresh machine, and every picture after it.

Runs ``cgrender raster`` then ``cgrender trace`` of benchmarks/scenes/first_picture.yaml
(a checker-textured plane, a sphere, a small OBJ, one point light, 160x120) as whole
processes with an empty kernel cache (the cold column: what a fresh machine or CI
runner pays), then again with the cache warm (median of --repeats runs).  ``--checkout
DIR`` measures another checkout of cgrender (e.g. a git worktree of an older commit)
the same way, so two versions can be compared side by side in one run; ``--no-helper``
measures this checkout once more without the cold-cache helper process
(CGRENDER_PRECOMPILE=0, core/precompile.py).  Each cell is wall seconds, then the CPU
seconds of the whole process tree (user + system, the helper included), which a loaded
machine inflates less than wall time.

    python benchmarks/bench_startup.py
    python benchmarks/bench_startup.py --checkout /tmp/old-cgrender --repeats 5

Timing only (wall seconds, the machine's load is printed); nothing here is a test.
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENE = HERE / "scenes" / "first_picture.yaml"


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(checkout: Path, cache: Path, backend: str, out: Path,
        extra_env=None) -> tuple[float, float]:
    """(wall s, CPU s of the process tree) of one CLI render."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(checkout),
               **(extra_env or {}))
    c0 = _cpu()
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "cgrender.cli", backend, str(SCENE), "-o", str(out),
                    "-q"], env=env, check=True, cwd=out.parent)
    return time.perf_counter() - t0, _cpu() - c0


def measure(checkout: Path, repeats: int, extra_env=None) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="cgrender-startup-"))
    try:
        cache = tmp / "cache"
        res = {}
        for backend in ("raster", "trace"):
            res[f"cold {backend}"] = run(checkout, cache, backend, tmp / f"{backend}.png",
                                         extra_env)
        for backend in ("raster", "trace"):
            runs = [run(checkout, cache, backend, tmp / f"{backend}.png", extra_env)
                    for _ in range(repeats)]
            res[f"warm {backend}"] = (statistics.median(w for w, _ in runs),
                                      statistics.median(c for _, c in runs))
        return res
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkout", type=Path, action="append", default=[],
                    help="another cgrender checkout to measure too (repeatable)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-helper", action="store_true",
                    help="also measure this checkout without the cold-cache helper process")
    args = ap.parse_args()
    columns = [(str(HERE.parent), HERE.parent, None)]
    if args.no_helper:
        columns.append((f"{HERE.parent} (no helper)", HERE.parent,
                        {"CGRENDER_PRECOMPILE": "0"}))
    columns += [(str(c), c, None) for c in args.checkout]
    print(f"load average before: {os.getloadavg()[0]:.2f}; scene {SCENE.name}; "
          "cells: wall s / CPU s")
    rows = {name: measure(c, args.repeats, env) for name, c, env in columns}
    keys = list(next(iter(rows.values())))
    print("| step | " + " | ".join(name for name, _, _ in columns) + " |")
    print("|---|" + "---|" * len(columns))
    for k in keys:
        print(f"| {k} | " + " | ".join(f"{rows[n][k][0]:.2f} / {rows[n][k][1]:.1f}"
                                       for n, _, _ in columns) + " |")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
