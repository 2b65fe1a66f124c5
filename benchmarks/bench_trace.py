"""Ray-casting benchmark: cgrender's BVH / KD-tree vs Embree (embreex) and trimesh's numpy tracer.

    python benchmarks/bench_trace.py                       # icosphere k=6 (81,920), k=8 (1.31M), bunny
    python benchmarks/bench_trace.py --sizes bunny 8       # the full Stanford bunny (69k) and k=8
    python benchmarks/bench_trace.py --only 1m --kinds bvh --skip-trimesh
    python benchmarks/bench_trace.py --order tiled         # rays in 16x16 pixel tiles

For every mesh: build time of each structure, then closest-hit throughput of primary rays
(a pinhole camera at 1024x1024 looking at the mesh, about 85 % of the rays hit) with
``cgrender.RayScene.intersect`` (the public ray API) on ``--threads`` Numba threads,
Embree 4 through ``embreex`` (direct ``EmbreeScene.run``, 1 thread and ``--threads`` Python threads over
slices of the rays: embreex releases the GIL) and through trimesh's
``trimesh.ray.ray_pyembree.RayMeshIntersector.intersects_first``, and trimesh's pure numpy
``trimesh.ray.ray_triangle.RayMeshIntersector`` on a subsample (``--trimesh-rays``),
scaled.  All tracers get the same rays.  Prints the hit agreement with Embree and the
ratios ours / theirs, and per thread: the process CPU time of one cgrender thread and of
one Embree thread on all the rays (steady on a loaded machine).  See benchmarks/README.md.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
# measure the checkout this script sits in, even where another cgrender is installed
sys.path.insert(0, os.path.dirname(HERE))

BUNNY = os.path.join(os.path.dirname(HERE), "..", "shared", "data", "meshes",
                     "stanford_bunny_full.obj")
# CGRENDER_BUNNY names the mesh where the reference data is not beside the checkout
BUNNY_CANDIDATES = [p for p in (os.environ.get("CGRENDER_BUNNY"), BUNNY) if p]
NAMED_SIZES = {"100k": "6", "1m": "8"}


# --------------------------------------------------------------------------- scene

def load_mesh(name: str):
    """'k' (icosphere subdivisions) or 'bunny' -> (label, positions (n,3) f4, faces (m,3) i4);
    None when the bunny is not found (beside the checkout or at $CGRENDER_BUNNY)."""
    name = NAMED_SIZES.get(name, name)
    if name == "bunny":
        from cgrender.geometry.mesh_io import load_mesh as _load
        for p in BUNNY_CANDIDATES:
            if os.path.exists(p):
                md = _load(p)
                return "bunny", md.positions.astype(np.float32), md.faces.astype(np.int32)
        return None
    from cgrender.geometry.primitives import icosphere
    md = icosphere(int(name))
    return f"icosphere k={name}", md.positions.astype(np.float32), md.faces.astype(np.int32)


def camera_rays(positions, width, height, fov_deg=45.0, order="scanline"):
    """Primary rays of a pinhole camera on +z of the mesh's bounding sphere, looking at its
    centre, the sphere's radius at 1/2.5 of the eye distance (it just fills the frame
    height).  -> origins (r,3) f8, directions (r,3) f8 unit, in scanline or 16x16-tile order."""
    lo = positions.min(axis=0).astype(np.float64)
    hi = positions.max(axis=0).astype(np.float64)
    center = 0.5 * (lo + hi)
    radius = float(np.max(np.linalg.norm(positions - center, axis=1)))
    eye = center + np.array([0.0, 0.0, 2.5 * radius])
    f = np.tan(np.radians(fov_deg) / 2)
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float64)
    px = ((xs + 0.5) / width * 2 - 1) * f * width / height
    py = (1 - (ys + 0.5) / height * 2) * f
    d = np.stack([px, py, -np.ones_like(px)], -1)
    if order == "tiled":
        t = 16
        d = d.reshape(height // t, t, width // t, t, 3).transpose(0, 2, 1, 3, 4)
    d = d.reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(eye, d.shape).copy()
    return o, d


def best_of(fn, repeats):
    """Median wall time of ``repeats`` calls (the machine is shared: a median is steadier
    than the minimum against other workers' bursts) and the last result."""
    wall, _cpu, out = timed(fn, repeats)
    return wall, out


def timed(fn, repeats):
    """(median wall time, median process CPU time, last result) of ``repeats`` calls.
    On one thread the CPU time is what the call costs whatever else the machine runs."""
    walls = []
    cpus = []
    out = None
    for _ in range(repeats):
        c0 = time.process_time()
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return float(np.median(walls)), float(np.median(cpus)), out


def one_thread(fn):
    """fn() on one Numba thread."""
    import numba
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return fn()
    finally:
        numba.set_num_threads(n)


# --------------------------------------------------------------------------- tracers

def bench_ours(kind, positions, faces, o, d, repeats, build_repeats):
    """Through the public API, cgrender.RayScene (build, then intersect)."""
    from cgrender import RayScene
    from cgrender.accel import SMALL_BVH_MAX
    RayScene(positions[:3], faces[:1] * 0, kind).intersect(o[:64], d[:64])  # compile / cache
    if len(faces) > SMALL_BVH_MAX:
        # the tiny mesh above builds in NumPy (accel/small_bvh.py) and meshes of 200k
        # triangles or more take the parallel builder: the kernels of this mesh's build
        # are not loaded yet, so an untimed build first, or the first timed one includes
        # loading (or compiling) them
        RayScene(positions, faces, kind)
    tb, scene = best_of(lambda: RayScene(positions, faces, kind), build_repeats)
    scene.intersect(o[:64], d[:64])
    tt, hits = best_of(lambda: scene.intersect(o, d), repeats)
    w1, c1, _ = one_thread(lambda: timed(lambda: scene.intersect(o, d), repeats))
    return tb, tt, (w1, c1), (hits.triangle, hits.t)


def bench_embree(positions, faces, o, d, repeats, build_repeats, threads):
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh
    o32 = o.astype(np.float32)
    d32 = d.astype(np.float32)

    def build():
        scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene=scene, vertices=positions, indices=faces)
        scene.run(o32[:1], d32[:1])                 # the BVH is built at the first query
        return scene

    tb, scene = best_of(build, build_repeats)
    t1, c1, tri = timed(lambda: scene.run(o32, d32), repeats)
    n = len(o32)
    cuts = np.linspace(0, n, threads + 1).astype(int)
    with ThreadPoolExecutor(threads) as ex:
        def run_mt():
            parts = ex.map(lambda ab: scene.run(o32[ab[0]:ab[1]], d32[ab[0]:ab[1]]),
                           zip(cuts[:-1], cuts[1:]))
            return np.concatenate(list(parts))
        tn, tri_mt = best_of(run_mt, repeats)
    res = scene.run(o32, d32, output=1)
    return tb, t1, c1, tn, np.asarray(tri), np.asarray(res["tfar"])


def bench_trimesh_embree(positions, faces, o, d, repeats):
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector
    mesh = trimesh.Trimesh(positions, faces, process=False)

    def build():
        r = RayMeshIntersector(mesh)
        r.intersects_first(o[:1], d[:1])
        return r

    tb, r = best_of(build, 1)
    tt, _ = best_of(lambda: r.intersects_first(o, d), repeats)
    return tb, tt


def bench_trimesh_numpy(positions, faces, o, d, n_rays):
    import trimesh
    from trimesh.ray.ray_triangle import RayMeshIntersector
    mesh = trimesh.Trimesh(positions, faces, process=False)
    r = RayMeshIntersector(mesh)
    sel = np.linspace(0, len(o) - 1, n_rays).astype(int)
    t0 = time.perf_counter()
    r.intersects_first(o[sel[:16]], d[sel[:16]])          # builds its rtree
    tb = time.perf_counter() - t0
    tt, tri = best_of(lambda: r.intersects_first(o[sel], d[sel]), 1)
    return tb, tt, sel, tri


# --------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", nargs="+", default=["6", "8", "bunny"],
                    help="icosphere subdivisions, 100k, 1m or bunny (default: 6 8 bunny; the "
                         "bunny is skipped with a note when its file is not found)")
    ap.add_argument("--only", choices=["100k", "1m", "bunny"])
    ap.add_argument("--kinds", default="bvh,bvh-median,kdtree")
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3, help="timed trace runs (the median is kept)")
    ap.add_argument("--build-repeats", type=int, default=2, help="timed builds (the median is kept)")
    ap.add_argument("--order", choices=["scanline", "tiled"], default="scanline")
    ap.add_argument("--trimesh-rays", type=int, default=20000)
    ap.add_argument("--skip-embree", action="store_true")
    ap.add_argument("--skip-trimesh", action="store_true")
    ap.add_argument("--skip-whitted", action="store_true",
                    help="skip the whole-render figure (scenes/whitted.yaml)")
    args = ap.parse_args(argv)
    sizes = [args.only] if args.only else args.sizes

    import numba
    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    print(f"# nproc={os.cpu_count()} numba threads={numba.get_num_threads()} "
          f"python={platform.python_version()} numpy={np.__version__} numba={numba.__version__}")
    print("# load average at start: %.2f %.2f %.2f" % os.getloadavg())
    print(f"# {args.width}x{args.height} primary rays, {args.order} order, median of "
          f"{args.repeats} traces / {args.build_repeats} builds")
    kinds = [k for k in args.kinds.split(",") if k]
    for size in sizes:
        mesh = load_mesh(size)
        if mesh is None:
            print("\n== bunny skipped: stanford_bunny_full.obj is neither in ../shared/data/meshes "
                  "beside the checkout nor at $CGRENDER_BUNNY")
            continue
        label, positions, faces = mesh
        o, d = camera_rays(positions, args.width, args.height, order=args.order)
        r = len(o)
        print(f"\n== {label}: {len(faces):,} triangles, {r:,} rays")
        ours = {}
        for kind in kinds:
            tb, tt, c1, res = bench_ours(kind, positions, faces, o, d, args.repeats,
                                         args.build_repeats)
            ours[kind] = (tb, tt, c1, res)
            print(f"cgrender {kind:11s} build {tb:7.3f} s   trace {tt:7.3f} s  "
                  f"{r / tt / 1e6:6.2f} Mrays/s   hit {np.mean(res[0] >= 0):.3f}   "
                  f"1 thread {r / c1[0] / 1e6:6.2f} Mrays/s ({r / c1[1] / 1e6:6.2f} of CPU "
                  f"time)")
        emb = None
        if not args.skip_embree:
            try:
                emb = bench_embree(positions, faces, o, d, args.repeats, args.build_repeats,
                                   args.threads)
            except ImportError as e:
                print(f"embree skipped: {e} (pip install embreex)")
        if emb is not None:
            tb, t1, ec1, tn, etri, etfar = emb
            print(f"embree      direct  build {tb:7.3f} s   trace {t1:7.3f} s  "
                  f"{r / t1 / 1e6:6.2f} Mrays/s (1 thread)   {r / tn / 1e6:6.2f} Mrays/s "
                  f"({args.threads} threads)   1 thread {r / ec1 / 1e6:6.2f} Mrays/s of CPU "
                  f"time")
            try:
                tbt, ttt = bench_trimesh_embree(positions, faces, o, d, args.repeats)
                print(f"embree   via trimesh build {tbt:7.3f} s   trace {ttt:7.3f} s  "
                      f"{r / ttt / 1e6:6.2f} Mrays/s (RayMeshIntersector.intersects_first)")
            except ImportError as e:
                print(f"trimesh embree skipped: {e}")
            for kind, (ob, ot, oc1, res) in ours.items():
                same = np.mean(res[0] == etri)
                both = (res[0] >= 0) & (etri >= 0)
                dt = np.max(np.abs(res[1][both] - etfar[both]) / np.maximum(res[1][both], 1e-30)) \
                    if both.any() else 0.0
                print(f"  {kind:11s} vs embree: same triangle {same:.4f}, max rel dt {dt:.1e}; "
                      f"build x{ob / tb:.2f}, throughput x{tn / ot:.2f} of {args.threads}-thread"
                      f" embree (x{t1 / ot:.2f} of 1-thread); per thread (1 thread each, CPU "
                      f"time) x{ec1 / oc1[1]:.2f}; 1 -> {args.threads} threads: ours "
                      f"x{oc1[0] / ot:.2f}, embree x{t1 / tn:.2f}")
        if not args.skip_trimesh:
            try:
                tb, tt, sel, ttri = bench_trimesh_numpy(positions, faces, o, d,
                                                        min(args.trimesh_rays, r))
            except ImportError as e:
                print(f"trimesh skipped: {e}")
            else:
                rate = len(sel) / tt
                print(f"trimesh numpy        build {tb:7.3f} s   trace {tt:7.3f} s for "
                      f"{len(sel):,} rays  {rate / 1e6:6.3f} Mrays/s "
                      f"(~{r / rate:.0f} s for all {r:,})")
                for kind, (_ob, ot, _oc1, res) in ours.items():
                    same = np.mean(res[0][sel] == ttri)
                    print(f"  {kind:11s} vs trimesh numpy: same triangle {same:.4f}, "
                          f"throughput x{(r / ot) / rate:.0f}")
    if not args.skip_whitted:
        bench_whitted(args.repeats)
    print("\n# load average at end: %.2f %.2f %.2f" % os.getloadavg())


def bench_whitted(repeats, width=640, height=480, spp=4):
    """Mrays/s of a whole Whitted render of scenes/whitted.yaml: every ray intersected
    (camera, mirror, refracted, shadow) over the tracing time (the BVH build excluded)."""
    from pathlib import Path

    import cgrender
    from cgrender.backends.trace.render import render_trace
    from cgrender.scene.build import build_arrays

    path = Path(__file__).resolve().parent.parent / "scenes" / "whitted.yaml"
    scene = cgrender.load_scene(path, width=width, height=height, spp=spp)
    arrays = build_arrays(scene)
    kw = dict(spp=spp, mode="whitted", max_depth=scene.render.max_depth,
              min_weight=scene.render.min_weight, accel="bvh")
    render_trace(arrays, **kw)                        # warm-up (JIT / cache load)
    best = None
    for _ in range(repeats):
        st = {}
        render_trace(arrays, stats=st, **kw)
        if best is None or st["trace"] < best["trace"]:
            best = st
    print(f"\n== whole Whitted render: scenes/whitted.yaml {width}x{height} spp {spp}, "
          f"{best['triangles']:,} triangles + {best['spheres']} spheres")
    print(f"rays {best['rays']:,} (primary {best['rays_primary']:,}) in {best['trace']:.3f} s: "
          f"{best['rays'] / best['trace'] / 1e6:.2f} Mrays/s; terminations {best['termination']}")


if __name__ == "__main__":
    main()
