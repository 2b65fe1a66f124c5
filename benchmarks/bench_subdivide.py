"""Loop and Catmull-Clark subdivision: time and peak memory, against trimesh's Loop.

    python benchmarks/bench_subdivide.py                  # ~10k faces, 3 levels
    python benchmarks/bench_subdivide.py --faces 100000   # the 100k-face case
    python benchmarks/bench_subdivide.py --mesh assets/spot.obj --levels 2

The default meshes are generated tori (no data files): a regular grid of nu x nv quads,
and the same grid with every quad split into two triangles, sized to about ``--faces``
faces each.  With ``--mesh`` a file is read as a control mesh instead
(geometry/subdivision.read_control_mesh: OBJ polygons as written, other formats welded);
Loop and trimesh then get its fan triangulation.

Timed: ``loop.subdivide``, ``catmull_clark.subdivide`` (on the triangles and on the
quads) and ``trimesh.remesh.subdivide_loop``, best wall time of ``--repeats`` runs after
one untimed warm-up run (which also loads the compiled scatter kernel); the CPU time
(process time, all threads) is printed beside the wall time because it is less
sensitive to other jobs on a shared machine.  Peak memory is
the tracemalloc peak of one further run (numpy reports its buffers to tracemalloc), so
it counts the inputs' copies, temporaries and the result.  The Loop results of cgrender
and trimesh are compared triangle by triangle (same rules on closed meshes).
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cgrender.geometry import catmull_clark, halfedge, loop  # noqa: E402


def torus_grid(nu: int, nv: int, R: float = 1.0, r: float = 0.4):
    """(positions (nu nv, 3), quads (nu nv, 4)): a closed regular torus grid."""
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    u = 2 * np.pi * i.ravel() / nu
    v = 2 * np.pi * j.ravel() / nv
    pos = np.stack([(R + r * np.cos(v)) * np.cos(u), r * np.sin(v),
                    -(R + r * np.cos(v)) * np.sin(u)], axis=1)
    a = (i * nv + j).ravel()
    b = (((i + 1) % nu) * nv + j).ravel()
    c = (((i + 1) % nu) * nv + (j + 1) % nv).ravel()
    d = (i * nv + (j + 1) % nv).ravel()
    return pos, np.stack([a, b, c, d], axis=1)


def split_quads(quads):
    return np.stack([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=1).reshape(-1, 3)


def timed(fn, repeats: int):
    fn()                                    # warm-up: caches, page faults, compiled kernels
    best = best_cpu = math.inf
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return best, best_cpu, peak, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--faces", type=int, default=10_000, help="about this many faces per mesh")
    ap.add_argument("--levels", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--mesh", help="use this mesh file instead of the generated tori")
    ap.add_argument("--skip-trimesh", action="store_true")
    args = ap.parse_args(argv)

    if args.mesh:
        from cgrender.geometry.subdivision import read_control_mesh

        cm = read_control_mesh(args.mesh)
        pos = cm.positions
        cases = [("file polygons", cm.polygons)]
        tris = halfedge.triangulate(cm.polygons)
        label = f"{args.mesh}: {len(pos)} vertices, {cm.polygons.n_faces} faces"
    else:
        nv = max(3, int(round(math.sqrt(args.faces / 2))))
        nu = max(3, int(round(args.faces / nv)))
        pos, quads = torus_grid(nu, nv)
        tris_nu = max(3, int(round(args.faces / (2 * nv))))
        tpos, tq = torus_grid(tris_nu, nv)
        tris = split_quads(tq)
        cases = [("quad torus", quads)]
        label = (f"quad torus {nu}x{nv} = {len(quads)} quads ({len(pos)} vertices); triangle "
                 f"torus {tris_nu}x{nv}x2 = {len(tris)} triangles ({len(tpos)} vertices)")
    tri_pos = pos if args.mesh else tpos

    print(f"cgrender bench_subdivide: {label}, {args.levels} levels, best of {args.repeats}")
    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?",) * 3
    import trimesh
    print(f"machine: {os.cpu_count()} CPUs, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; "
          f"Python {platform.python_version()}, numpy {np.__version__}, trimesh {trimesh.__version__}")
    print()
    print(f"{'what':<44} {'faces out':>11} {'wall s':>8} {'cpu s':>8} {'Mfaces/s':>9} {'peak MiB':>9}")
    rows = {}

    def report(name, fn, n_out_of):
        t, cpu, peak, out = timed(fn, args.repeats)
        n = n_out_of(out)
        rows[name] = (t, peak, out)
        print(f"{name:<44} {n:>11,} {t:>8.3f} {cpu:>8.3f} {n / t / 1e6:>9.2f} {peak / 2**20:>9.1f}",
              flush=True)

    L = args.levels
    report("cgrender loop.subdivide (triangles)", lambda: loop.subdivide(tri_pos, tris, L),
           lambda o: len(o[1]))
    if not args.skip_trimesh:
        report("trimesh.remesh.subdivide_loop (triangles)",
               lambda: trimesh.remesh.subdivide_loop(tri_pos, tris, iterations=L),
               lambda o: len(o[1]))
    report("cgrender catmull_clark.subdivide (triangles)",
           lambda: catmull_clark.subdivide(tri_pos, tris, L), lambda o: len(o[1]))
    for name, faces in cases:
        report(f"cgrender catmull_clark.subdivide ({name})",
               lambda f=faces: catmull_clark.subdivide(pos, f, L), lambda o: len(o[1]))

    if not args.skip_trimesh:
        (ov, of) = rows["cgrender loop.subdivide (triangles)"][2]
        (tv, tf) = rows["trimesh.remesh.subdivide_loop (triangles)"][2]
        same = of.shape == tf.shape and np.abs(ov[of] - tv[tf]).max()
        t_ours = rows["cgrender loop.subdivide (triangles)"][0]
        t_tm = rows["trimesh.remesh.subdivide_loop (triangles)"][0]
        p_ours = rows["cgrender loop.subdivide (triangles)"][1]
        p_tm = rows["trimesh.remesh.subdivide_loop (triangles)"][1]
        print()
        print(f"Loop vs trimesh: max |difference| of the triangles' corners {same:.3g}; "
              f"cgrender is {t_tm / t_ours:.1f}x faster, peak memory {p_ours / p_tm:.2f}x trimesh's")


if __name__ == "__main__":
    main()
