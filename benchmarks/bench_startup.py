"""Start-up: the first picture on a fresh machine, and every picture after it.

Runs ``cgrender raster`` then ``cgrender trace`` of benchmarks/scenes/first_picture.yaml
(a checker-textured plane, a sphere, a small OBJ, one point light, 160x120) as whole
processes with an empty kernel cache (the cold column: what a fresh machine or CI
runner pays), then again with the cache warm (median of --repeats runs).  ``--checkout
DIR`` measures another checkout of cgrender (e.g. a git worktree of an older commit)
the same way, so two versions can be compared side by side in one run.

    python benchmarks/bench_startup.py
    python benchmarks/bench_startup.py --checkout /tmp/old-cgrender --repeats 5

Timing only (wall seconds, the machine's load is printed); nothing here is a test.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENE = HERE / "scenes" / "first_picture.yaml"


def run(checkout: Path, cache: Path, backend: str, out: Path) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(checkout))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "cgrender.cli", backend, str(SCENE), "-o", str(out),
                    "-q"], env=env, check=True, cwd=out.parent)
    return time.perf_counter() - t0


def measure(checkout: Path, repeats: int) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="cgrender-startup-"))
    try:
        cache = tmp / "cache"
        res = {}
        for backend in ("raster", "trace"):
            res[f"cold {backend}"] = run(checkout, cache, backend, tmp / f"{backend}.png")
        for backend in ("raster", "trace"):
            res[f"warm {backend}"] = statistics.median(
                run(checkout, cache, backend, tmp / f"{backend}.png") for _ in range(repeats))
        return res
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkout", type=Path, action="append", default=[],
                    help="another cgrender checkout to measure too (repeatable)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    checkouts = [HERE.parent, *args.checkout]
    print(f"load average before: {os.getloadavg()[0]:.2f}; scene {SCENE.name}")
    rows = {c: measure(c, args.repeats) for c in checkouts}
    keys = list(next(iter(rows.values())))
    print("| step | " + " | ".join(str(c) for c in checkouts) + " |")
    print("|---|" + "---|" * len(checkouts))
    for k in keys:
        print(f"| {k} | " + " | ".join(f"{rows[c][k]:.2f} s" for c in checkouts) + " |")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
