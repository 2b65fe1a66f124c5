"""Sphere tracing cost per ray versus the same shape as triangles through the BVH.

    python benchmarks/bench_implicit.py                    # 512 x 512 rays, three shapes
    python benchmarks/bench_implicit.py --size 256 --resolution 96 --repeats 3

For each shape (an SDF sphere, a torus, the CSG object of scenes/csg.yaml) a pinhole at
distance 4 shoots one ray per pixel of a size x size image over the shape's box (about
half the rays hit).  Timed, after a warm-up run (Numba compilation excluded):

- sphere tracing of the compiled program (backends/trace/sphere_tracing.py,
  intersect_program_rays, chunks of 256 rays taken by the threads as they finish;
  tolerance 1e-7 x the shape size);
- the marching-cubes tessellation of the same field at ``--resolution`` through the
  binned-SAH BVH (accel.intersect_rays, the same chunks of 256 rays); the BVH build is
  timed separately and not included in the per-ray figure.

Sphere tracing runs twice: with the enhanced steps (the default) and with Hart's
conservative steps only (``relax=False``), in the same run.

Prints ns/ray and Mrays/s for each (median of ``--repeats``), the ratio of sphere tracing
to mesh + BVH also as the median over ``--repeats`` interleaved pairs of runs (steadier
on a loaded machine) and as the ratio of their process CPU times (steady with
``--threads 1``), the triangle count and how
many rays agree on hit / miss, and the median |t_sdf - t_mesh| (the tessellation error).
Report the machine state with the numbers (2 shared cores here).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
# measure the checkout this script sits in, even where another cgrender is installed
sys.path.insert(0, os.path.dirname(HERE))


def shapes():
    from cgrender.geometry import implicit as I
    return {
        "sphere": I.Sphere(1.0),
        "torus": I.Transformed(I.Torus(1.0, 0.35), np.array(
            [[1, 0, 0, 0], [0, 0.6, -0.8, 0], [0, 0.8, 0.6, 0], [0, 0, 0, 1.0]])),
        "csg": I.Intersection((I.Difference((I.Box((1.6, 1.6, 1.6)), I.Sphere(1.0))),
                               I.Sphere(1.12))),
    }


def rays(size, lo, hi):
    eye = np.array([0.3, 0.5, 4.0])
    ctr = 0.5 * (lo + hi)
    ext = float(np.max(hi - lo))
    xs = (np.arange(size) + 0.5) / size - 0.5
    gx, gy = np.meshgrid(xs * ext * 1.05, -xs * ext * 1.05)
    target = np.stack([ctr[0] + gx.ravel(), ctr[1] + gy.ravel(), np.full(size * size, ctr[2])], 1)
    d = target - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.ascontiguousarray(np.broadcast_to(eye, d.shape)), np.ascontiguousarray(d)


CPU = {}     # fn -> process CPU times of its calls (steady on a loaded machine with --threads 1)


def best_time(fn, repeats):
    """Median wall time of ``repeats`` calls (steadier than the minimum on a shared
    machine) and the last result; the calls' process CPU times are kept in CPU[fn]."""
    times = []
    out = None
    for _ in range(repeats):
        c0 = time.process_time()
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        CPU.setdefault(fn, []).append(time.process_time() - c0)
    return float(np.median(times)), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None,
                    help="Numba threads (default all); with 1, the CPU-time ratio printed "
                         "beside the wall-time ones barely moves with other processes' load")
    args = ap.parse_args()

    import numba
    if args.threads:
        numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))

    from cgrender.accel import build_accel, intersect_rays
    from cgrender.backends.trace.sphere_tracing import (
        IMPLICIT_HIT_REL,
        IMPLICIT_MAX_STEPS,
        intersect_program_rays,
    )
    from cgrender.geometry import implicit as I

    print("# load average at start: %.2f %.2f %.2f" % os.getloadavg())
    print(f"threads: {numba.get_num_threads()}, rays per shape: {args.size ** 2}, "
          f"marching-cubes resolution {args.resolution}")
    print(f"{'shape':8s} {'method':14s} {'ns/ray':>9s} {'Mrays/s':>8s}  notes")
    for name, tree in shapes().items():
        prog = I.compile_tree(tree)
        lo, hi = prog.lo, prog.hi
        o, d = rays(args.size, lo, hi)
        tol = IMPLICIT_HIT_REL * float(np.linalg.norm(hi - lo))
        def run_sdf(relax=True):
            return intersect_program_rays(prog.op, prog.arg, prog.param, prog.lipschitz,
                                          lo, hi, prog.depth, prog.xdepth, o, d, 0.0,
                                          math.inf, tol, IMPLICIT_MAX_STEPS, relax)
        run_sdf()
        run_sdf(False)
        t_sdf, ts = best_time(run_sdf, args.repeats)
        t_hart, th = best_time(lambda: run_sdf(False), args.repeats)
        v, f, _n = I.polygonize(tree, lo, hi, args.resolution)
        t0 = time.perf_counter()
        accel = build_accel(v.astype(np.float32), f, "bvh")
        t_build = time.perf_counter() - t0
        pos = v.astype(np.float32)
        run_mesh = lambda: intersect_rays(accel, pos, f, o, d, 0.0, math.inf)
        run_mesh()
        t_mesh, (tri, tm, _b1, _b2) = best_time(run_mesh, args.repeats)
        # the ratio from interleaved pairs (sphere tracing, then the mesh, repeated): load
        # that drifts during the run moves both halves of a pair alike
        CPU.clear()
        pairs = [best_time(run_sdf, 1)[0] / best_time(run_mesh, 1)[0]
                 for _ in range(args.repeats)]
        ratio = float(np.median(pairs))
        cpu_ratio = float(np.median(CPU[run_sdf]) / np.median(CPU[run_mesh]))
        n = o.shape[0]
        hit_s = np.isfinite(ts)
        hit_m = tri >= 0
        both = hit_s & hit_m
        err = float(np.median(np.abs(ts[both] - tm[both]))) if both.any() else float("nan")
        both_s = hit_s & np.isfinite(th)
        print(f"{name:8s} {'sphere tracing':14s} {1e9 * t_sdf / n:9.1f} {n / t_sdf / 1e6:8.2f}  "
              f"{len(prog.op)} ops, {hit_s.mean():.0%} hit, x{t_sdf / t_mesh:.2f} of mesh + BVH "
              f"(x{ratio:.2f}: median of {args.repeats} interleaved pairs; x{cpu_ratio:.2f} of "
              f"their CPU time)")
        print(f"{'':8s} {'  Hart steps':14s} {1e9 * t_hart / n:9.1f} {n / t_hart / 1e6:8.2f}  "
              f"conservative steps only (relax=False): x{t_hart / t_mesh:.2f} of mesh + BVH, "
              f"hit/miss agree {np.mean(hit_s == np.isfinite(th)):.2%}, max |dt| "
              f"{np.max(np.abs(ts[both_s] - th[both_s])) if both_s.any() else 0.0:.1e}")
        print(f"{'':8s} {'mesh + BVH':14s} {1e9 * t_mesh / n:9.1f} {n / t_mesh / 1e6:8.2f}  "
              f"{f.shape[0]} triangles (BVH build {t_build * 1e3:.0f} ms), "
              f"hit/miss agree {np.mean(hit_s == hit_m):.2%}, median |dt| {err:.1e}")

    print("# load average at end: %.2f %.2f %.2f" % os.getloadavg())


if __name__ == "__main__":
    main()
