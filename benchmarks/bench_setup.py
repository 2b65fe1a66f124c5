"""Set-up benchmark: the time ``cgrender.render(scene)`` spends before its first kernel.

    python benchmarks/bench_setup.py                  # 1.31M-triangle displaced icosphere, 1920x1080
    python benchmarks/bench_setup.py --k 6 --repeats 3
    python benchmarks/bench_setup.py --profile        # cProfile of one cold build_arrays

The scene: an icosphere of ``20 * 4**k`` triangles (k = 8: 1,310,720) whose radius is
displaced by a few sine waves, written as a binary PLY without normals (so the build
computes vertex normals), one material, an ambient, a point and a directional light, and
a camera 3.2 units away, rendered by the rasterizer at 1920x1080.

Set-up is the wall time from the call of ``cgrender.render(scene)`` to the moment the
backend is entered (``rendering._render_arrays``, whose first act is the vertex kernel): the
scene build and the memory checks.  Frame is the rest of the call (the backend).  Three
set-ups are timed, medians of ``--repeats``:

* cold: a newly loaded scene (the mesh file is read and every per-mesh array built);
* camera moved: the same scene object with another camera position (a turntable);
* time changed: the scene loaded again from its file with another ``time`` (an animated
  scene whose mesh does not move), so every IR object is new.

The target is set-up <= 0.25 x frame.  The machine is shared: the load
average is printed with the numbers, and the set-up's CPU time beside its wall time
(the frame runs on every core, the set-up on one, so load inflates them differently),
followed by the CPU time of the cold set-up's two largest stages and of the stages of a
cold build_arrays (see build_stages), and an estimate of the cold set-up's wall time on
idle cores (critical_path).
"""
from __future__ import annotations

import argparse
import cProfile
import dataclasses
import os
import pstats
import statistics
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
# measure the checkout this script sits in, even where another cgrender is installed
sys.path.insert(0, os.path.dirname(HERE))

SCENE = """\
render: {{width: {width}, height: {height}, background: [0.05, 0.05, 0.08]}}
camera: {{position: [0, 0, 3.2], look_at: [0, 0, 0], fov: 45, near: 0.1, far: 100}}
lights:
  - {{type: ambient, intensity: [0.1, 0.1, 0.1]}}
  - {{type: point, position: [2, 3, 4], intensity: [25, 25, 25]}}
  - {{type: directional, direction: [-1, -1, -1], intensity: [0.3, 0.3, 0.35]}}
materials:
  clay: {{ka: [0.8, 0.3, 0.2], kd: [0.8, 0.3, 0.2], ks: [0.5, 0.5, 0.5], shininess: 32}}
objects:
  - {{mesh: {mesh}, material: clay}}
"""


def write_mesh(path: str, k: int) -> int:
    """A displaced icosphere of 20 * 4**k triangles as a binary PLY (no normals)."""
    from cgrender.geometry.primitives import icosphere

    md = icosphere(k)
    p = md.positions
    r = 1.0 + 0.03 * np.sin(9 * p[:, 0]) * np.sin(7 * p[:, 1]) * np.sin(8 * p[:, 2])
    pos = (p * r[:, None]).astype("<f4")
    faces = np.empty(len(md.faces), dtype=[("n", "u1"), ("v", "<i4", 3)])
    faces["n"] = 3
    faces["v"] = md.faces
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(pos)}\n"
            "property float x\nproperty float y\nproperty float z\n"
            f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    with open(path, "wb") as fh:
        fh.write(head.encode("ascii"))
        fh.write(pos.tobytes())
        fh.write(faces.tobytes())
    return len(md.faces)


def cold_scene(load):
    """A freshly loaded scene with scene.build's caches emptied: its next build is cold
    (every cached mesh forgotten)."""
    from cgrender.scene import build
    clear = getattr(build, "clear_caches", None)
    if clear is not None:
        clear()
    return load()


def timed_render(scene):
    """(set-up s, frame s, set-up CPU s) of one cgrender.render(scene) (see the module
    docstring); the CPU time is this process's, which other processes on a shared
    machine inflate much less than the wall time."""
    import cgrender
    from cgrender import api as home
    if not hasattr(home, "_render_arrays"):         # render() lives in rendering.py now
        from cgrender import rendering as home

    marks = {}
    inner = home._render_arrays

    def entered(*a, **kw):
        marks["enter"] = time.perf_counter()
        marks["cpu"] = time.process_time()
        return inner(*a, **kw)

    home._render_arrays = entered
    try:
        t0 = time.perf_counter()
        c0 = time.process_time()
        cgrender.render(scene)
        t1 = time.perf_counter()
    finally:
        home._render_arrays = inner
    return marks["enter"] - t0, t1 - marks["enter"], marks["cpu"] - c0


def stage_times(mesh_path, repeats):
    """Median CPU ms of the cold set-up's stages: reading and cleaning the mesh file
    (load_mesh, which also makes the vertex normals where it can) and vertex_normals."""
    from cgrender.geometry.mesh_io import load_mesh
    from cgrender.geometry.normals import vertex_normals

    def cpu(fn):
        out = []
        for _ in range(repeats):
            c0 = time.process_time()
            r = fn()
            out.append(time.process_time() - c0)
        return 1e3 * statistics.median(out), r

    t_load, md = cpu(lambda: load_mesh(mesh_path))
    t_norm, _ = cpu(lambda: vertex_normals(md.positions, md.faces))
    # a file without normals gets them from its cleaning pass (MeshData.area_normals):
    # then vertex_normals is not on the cold path, only timed for comparison
    off = " (not on the path)" if getattr(md, "area_normals", None) is not None else ""
    return {"load_mesh": t_load, "vertex_normals" + off: t_norm}


#: (module, function) pairs whose CPU time inside one cold build_arrays is reported by
#: build_stages, where the checkout has them: the PLY parse, the compiled cleaning pass
#: (with the vertex-normal sums), normalising those sums, the world-space part
_STAGES = (("cgrender.geometry.ply", "read_ply", "read_ply"),
           ("cgrender.geometry.mesh_io", "_ply_vertices", "read + float64 positions"),
           ("cgrender.geometry.mesh_io", "face_status", "cleaning pass"),
           ("cgrender.geometry.mesh_io", "normals_from_sums", "normals_from_sums"),
           ("cgrender.scene.build", "load_mesh", "load_mesh"),
           ("cgrender.scene.build", "_world_part", "world part"),
           ("cgrender.scene.build", "build_arrays", "build_arrays"))


def build_stages(load, repeats):
    """Median CPU ms of the stages of a cold build_arrays (_STAGES, nested: load_mesh
    holds the read and the cleaning pass; build_arrays holds everything), found by
    wrapping those functions for the duration; "rest" is build_arrays minus load_mesh
    and the world part (the copies into the scene's arrays)."""
    import importlib

    from cgrender.scene import build

    wrapped, spent = [], {}
    for mod_name, fn_name, label in _STAGES:
        mod = importlib.import_module(mod_name)
        fn = getattr(mod, fn_name, None)
        if fn is None:
            continue

        def timed(*a, _fn=fn, _label=label, **kw):
            c0 = time.process_time()
            try:
                return _fn(*a, **kw)
            finally:
                spent[_label] = spent.get(_label, 0.0) + time.process_time() - c0
        wrapped.append((mod, fn_name, fn))
        setattr(mod, fn_name, timed)
    rows = []
    try:
        for _ in range(repeats):
            scene = cold_scene(load)
            spent.clear()
            build.build_arrays(scene)
            rows.append(dict(spent))
    finally:
        for mod, fn_name, fn in wrapped:
            setattr(mod, fn_name, fn)
    out = {k: 1e3 * statistics.median(r.get(k, 0.0) for r in rows) for k in rows[0]}
    if "build_arrays" in out:
        out["rest"] = out["build_arrays"] - out.get("load_mesh", 0.0) - out.get("world part", 0.0)
    return out


def critical_path(load, repeats):
    """(median set-up CPU ms, median estimated set-up ms on idle cores) of cold renders:
    the estimate is the set-up's CPU time minus, for each call of the thread pool
    (core/parallel.run_ranges, wrapped in the modules that use it), the CPU time of all
    its ranges but the longest, i.e. the wall time if each pool thread had a core of its
    own and the main thread waited for them.  On a loaded machine the wall time says
    more about the other processes than about the set-up; this says what it would be
    without them (it leaves out what two threads cost each other in memory traffic)."""
    import importlib
    import threading

    from cgrender.core import parallel

    inner, spans = parallel.run_ranges, []

    def run_ranges(kernel, ranges, args, *a, **kw):
        times, lock = [], threading.Lock()

        def timed(x, y, *rest):
            c0 = time.thread_time()
            try:
                return kernel(x, y, *rest)
            finally:
                with lock:
                    times.append(time.thread_time() - c0)
        try:
            return inner(timed, ranges, args, *a, **kw)
        finally:
            spans.append(times)

    mods = [importlib.import_module(m) for m in (
        "cgrender.geometry.cleaning", "cgrender.geometry.normals", "cgrender.geometry.mesh_io",
        "cgrender.scene.build")]
    mods = [m for m in mods if getattr(m, "run_ranges", None) is inner]
    for m in mods:
        m.run_ranges = run_ranges
    rows = []
    try:
        for _ in range(repeats):
            scene = cold_scene(load)
            spans.clear()
            _, _, cpu = timed_render(scene)
            rows.append((cpu, cpu - sum(sum(t) - max(t) for t in spans if t)))
    finally:
        for m in mods:
            m.run_ranges = inner
    return tuple(1e3 * statistics.median(r[i] for r in rows) for i in (0, 1))


def moved(scene, i: int):
    """``scene`` with the camera turned about +y by a few degrees (i-th step)."""
    a = np.radians(5.0 * (i + 1))
    x, y, z = scene.camera.position
    pos = (x * np.cos(a) + z * np.sin(a), y, -x * np.sin(a) + z * np.cos(a))
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, position=pos))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=int, default=8, help="icosphere subdivisions (default 8)")
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--profile", action="store_true", help="cProfile one cold build_arrays")
    args = ap.parse_args(argv)

    import cgrender
    from cgrender.scene.build import build_arrays

    with tempfile.TemporaryDirectory() as tmp:
        mesh = os.path.join(tmp, "bumpy.ply")
        tris = write_mesh(mesh, args.k)
        path = os.path.join(tmp, "setup.yaml")
        with open(path, "w") as fh:
            fh.write(SCENE.format(width=args.width, height=args.height, mesh=mesh))
        load = lambda t=0.0: cgrender.load_scene(path, time=t)      # noqa: E731
        timed_render(load())                              # warm-up: kernels, first read
        if args.profile:
            scene = cold_scene(load)
            pr = cProfile.Profile()
            pr.enable()
            build_arrays(scene)
            pr.disable()
            pstats.Stats(pr).sort_stats("cumulative").print_stats(30)
        rows = {"cold": [], "camera moved": [], "time changed": []}
        for i in range(args.repeats):
            scene = cold_scene(load)
            rows["cold"].append(timed_render(scene))
            rows["camera moved"].append(timed_render(moved(scene, i)))
            rows["time changed"].append(timed_render(load(0.5 + i)))
        stages = stage_times(mesh, args.repeats)
        crit = critical_path(load, args.repeats)
        breakdown = build_stages(load, args.repeats)
        load_avg = os.getloadavg()
    print(f"set-up benchmark: displaced icosphere k={args.k}, {tris:,} triangles, "
          f"{args.width}x{args.height} raster, median of {args.repeats}; "
          f"load average {load_avg[0]:.2f} {load_avg[1]:.2f} {load_avg[2]:.2f} on "
          f"{os.cpu_count()} CPUs")
    print(f"{'case':14s} {'set-up ms':>10s} {'frame ms':>9s} {'set-up / frame':>15s} "
          f"{'set-up CPU ms':>14s}")
    for name, vals in rows.items():
        s = statistics.median(v[0] for v in vals)
        f = statistics.median(v[1] for v in vals)
        c = statistics.median(v[2] for v in vals)
        print(f"{name:14s} {1e3 * s:10.1f} {1e3 * f:9.1f} {s / f:14.2f}x {1e3 * c:14.1f}")
    print("cold stages, CPU ms: " + ", ".join(f"{k} {v:.1f}" for k, v in stages.items()))
    print("cold build_arrays, CPU ms (nested): " + ", ".join(
        f"{k} {v:.1f}" for k, v in breakdown.items()))
    print(f"cold set-up on idle cores (estimate, see critical_path): {crit[1]:.1f} ms of "
          f"{crit[0]:.1f} ms CPU")
    print("target: set-up <= 0.25x frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
