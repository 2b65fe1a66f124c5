"""Rasterizer benchmark: cgrender vs Mesa llvmpipe on subdivided icospheres.

    python benchmarks/bench_raster.py                      # 82k and 1.3M triangles, 1920x1080
    python benchmarks/bench_raster.py --only 1m --repeats 3
    python benchmarks/bench_raster.py --skip-llvmpipe --sizes 6

Prints, per mesh: triangles, cgrender ms/frame (median after JIT warm-up) and Mtris/s,
llvmpipe ms/frame (clear + draw + glFinish, and with a readback of the colour buffer) and
the ratio cgrender / llvmpipe; then the cold start of a second Python process that renders
a small scene with the Numba compile cache warm.  See benchmarks/README.md.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)
# measure the checkout this script sits in, even where another cgrender is installed
sys.path.insert(0, os.path.dirname(HERE))

from llvmpipe import CameraParams, LightParams, MaterialParams  # noqa: E402

NAMED_SIZES = {"100k": 6, "1m": 8}     # icosphere subdivisions: 20 * 4**k triangles


# --------------------------------------------------------------------------- geometry

def _icosphere_fallback(subdivisions: int):
    """Unit icosphere: (positions (n,3) f4, faces (m,3) i4), m = 20 * 4**k, CCW outside."""
    t = (1.0 + 5.0 ** 0.5) / 2.0
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0],
                  [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=np.float64)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
                  [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
                  [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
                  [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(subdivisions):
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        edges = np.concatenate([np.stack([a, b], 1), np.stack([b, c], 1), np.stack([c, a], 1)])
        edges.sort(axis=1)
        key = edges[:, 0] * len(v) + edges[:, 1]
        uniq, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        ue = edges[first]
        mid = v[ue[:, 0]] + v[ue[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = len(f)
        ab, bc, ca = np.split(inverse.reshape(-1) + len(v), 3)
        v = np.concatenate([v, mid])
        f = np.concatenate([np.stack([a, ab, ca], 1), np.stack([b, bc, ab], 1),
                            np.stack([c, ca, bc], 1), np.stack([ab, bc, ca], 1)])
        assert len(f) == 4 * m
    return v.astype(np.float32), f.astype(np.int32)


def sphere_mesh(subdivisions: int):
    """Unit icosphere at the origin: positions (n,3) f4, normals (n,3) f4, faces (m,3) i4.

    Uses cgrender.geometry.primitives.icosphere when it exists, else the local fallback.
    """
    try:
        from cgrender.geometry.primitives import icosphere
    except ImportError:
        icosphere = None
    positions = faces = None
    if icosphere is not None:
        try:
            out = icosphere(subdivisions)
            if isinstance(out, tuple):
                positions, faces = out[0], out[1]
            else:  # a mesh-like object
                positions, faces = out.positions, out.indices
        except Exception:  # an API still in flux: fall back rather than fail the benchmark
            positions = faces = None
    if positions is None:
        positions, faces = _icosphere_fallback(subdivisions)
    positions = np.ascontiguousarray(positions, dtype=np.float32)
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    normals = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    return positions, normals.astype(np.float32), faces


# --------------------------------------------------------------------------- cgrender side

def _camera_arrays(camera: CameraParams, width: int, height: int):
    """arrays.Camera via cgrender.scene.build.make_camera, or built here the same way."""
    from cgrender.scene import arrays

    try:
        from cgrender.scene.build import make_camera
        from cgrender.scene.schema import Camera as CameraIR
    except ImportError:
        make_camera = None
    if make_camera is not None:
        ir = CameraIR(type="perspective", position=tuple(camera.eye),
                      look_at=tuple(camera.target), up=tuple(camera.up), fov=camera.fov_y,
                      near=camera.near, far=camera.far)
        return make_camera(ir, width, height)
    from llvmpipe import look_at, perspective

    view = look_at(camera.eye, camera.target, camera.up)
    return arrays.Camera(
        projection=arrays.PROJ_PERSPECTIVE,
        position=np.asarray(camera.eye, dtype=np.float64),
        right=view[0, :3].copy(), up=view[1, :3].copy(), forward=-view[2, :3],
        fov_y=math.radians(camera.fov_y), ortho_height=2.0,
        near=float(camera.near), far=float(camera.far), width=int(width), height=int(height),
        view=view, proj=perspective(camera.fov_y, width / height, camera.near, camera.far))


def scene_arrays(positions, normals, faces, width, height, camera: CameraParams = CameraParams(),
                 lights: LightParams = LightParams(),
                 material: MaterialParams = MaterialParams()):
    """cgrender SceneArrays for one mesh, one material, ambient + point + directional lights."""
    from cgrender.scene import arrays as A

    f3 = lambda x: np.asarray(x, dtype=np.float32).reshape(1, 3)  # noqa: E731
    m = len(faces)
    mesh = A.Mesh(positions=np.ascontiguousarray(positions, dtype=np.float32),
                  normals=np.ascontiguousarray(normals, dtype=np.float32),
                  uvs=np.zeros((len(positions), 2), dtype=np.float32),
                  indices=np.ascontiguousarray(faces, dtype=np.int32),
                  material_id=np.zeros(m, dtype=np.int32),
                  object_id=np.zeros(m, dtype=np.int32))
    materials = A.Materials(ka=f3(material.ka), kd=f3(material.kd), ks=f3(material.ks),
                            shininess=np.array([material.shininess], dtype=np.float32),
                            reflectance=np.zeros((1, 3), np.float32),
                            transmission=np.zeros((1, 3), np.float32),
                            ior=np.array([1.5], dtype=np.float32))
    d = np.asarray(lights.dir_direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    light_arrays = A.Lights(
        kind=np.array([A.LIGHT_AMBIENT, A.LIGHT_POINT, A.LIGHT_DIRECTIONAL], dtype=np.int8),
        position=np.array([[0, 0, 0], lights.point_position, [0, 0, 0]], dtype=np.float32),
        direction=np.array([[0, 0, 0], [0, 0, 0], d], dtype=np.float32),
        intensity=np.array([lights.ambient, lights.point_intensity, lights.dir_intensity],
                           dtype=np.float32),
        u=np.zeros((3, 3), np.float32), v=np.zeros((3, 3), np.float32))
    return A.SceneArrays(mesh=mesh, materials=materials, lights=light_arrays,
                         camera=_camera_arrays(camera, width, height),
                         background=np.zeros(3, dtype=np.float32),
                         spheres=A.no_spheres())


def load_render_raster():
    """(render_raster, None) or (None, reason) while the rasterizer is not importable."""
    try:
        from cgrender.backends.raster.pipeline import render_raster
        return render_raster, None
    except Exception as exc:  # ImportError, or a module that is half written right now
        return None, f"{type(exc).__name__}: {exc}"


def cgrender_frame_ms(render_raster, sa, repeats: int, warmup: int = 1) -> dict:
    """Median ms of render_raster(sa, shading='phong', cull='none') after warm-up calls,
    and the median ms of each of its stages (render_raster's ``stats``: vertex, setup,
    bin, raster, fragment; "other" is the frame minus their sum)."""
    kwargs = dict(shading="phong", ssaa=1, visibility="zbuffer", cull="none", aovs=())
    t0 = time.perf_counter()
    film = render_raster(sa, **kwargs)
    first_ms = (time.perf_counter() - t0) * 1e3
    for _ in range(warmup - 1):
        film = render_raster(sa, **kwargs)
    samples, stages = [], []
    for _ in range(repeats):
        stats: dict = {}
        t0 = time.perf_counter()
        film = render_raster(sa, stats=stats, **kwargs)
        samples.append((time.perf_counter() - t0) * 1e3)
        stats["other"] = samples[-1] * 1e-3 - sum(stats.values())
        stages.append(stats)
    names = list(stages[0]) if stages else []
    stage_ms = {k: 1e3 * statistics.median(s.get(k, 0.0) for s in stages) for k in names}
    return {"ms_per_frame": statistics.median(samples), "samples_ms": samples,
            "first_call_ms": first_ms, "film": film, "stage_ms": stage_ms}


# --------------------------------------------------------------------------- cold start

_CHILD = r"""
import time
t_start = time.perf_counter()
import json, sys
sys.path.insert(0, {here!r})
import bench_raster  # numpy, and the repository on sys.path if cgrender is not installed
from cgrender.backends.raster.pipeline import render_raster
t_import = time.perf_counter()
p, n, f = bench_raster.sphere_mesh(2)
sa = bench_raster.scene_arrays(p, n, f, 64, 64)
t_scene = time.perf_counter()
film = render_raster(sa, shading="phong", ssaa=1, visibility="zbuffer", cull="none", aovs=())
t_render = time.perf_counter()
print(json.dumps(dict(import_s=t_import - t_start, scene_s=t_scene - t_import,
                      render_s=t_render - t_scene, mean=float(film.rgb.mean()))))
"""


def cold_start(runs: int = 2) -> list[dict]:
    """Run a fresh interpreter that imports cgrender and renders 64x64; one dict per run.

    ``wall_s`` is measured here around the whole subprocess (interpreter start to exit);
    ``import_s`` / ``scene_s`` / ``render_s`` are measured inside the child.  The first
    run may fill the Numba cache; the second is the cache-hit figure.
    """
    code = _CHILD.format(here=HERE)
    results = []
    for _ in range(runs):
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            results.append({"wall_s": wall, "error": proc.stderr.strip().splitlines()[-1:]})
            continue
        out = json.loads(proc.stdout.strip().splitlines()[-1])
        out["wall_s"] = wall
        results.append(out)
    return results


# --------------------------------------------------------------------------- report

def machine_info() -> dict:
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import numba
        numba_version = numba.__version__
        numba_threads = numba.config.NUMBA_NUM_THREADS
    except ImportError:
        numba_version, numba_threads = "not installed", "-"
    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "numpy": np.__version__, "numba": numba_version, "numba_threads": numba_threads,
            "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR", "(default: __pycache__)")}


def _fmt(x, spec=".1f"):
    return "-" if x is None else format(x, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="6,8",
                    help="comma-separated icosphere subdivisions (6 = 81,920 tris, "
                         "8 = 1,310,720 tris) or names 100k,1m [6,8]")
    ap.add_argument("--only", choices=sorted(NAMED_SIZES), help="just one mesh (overrides --sizes)")
    ap.add_argument("--repeats", type=int, default=5, help="timed frames per measurement [5]")
    ap.add_argument("--warmup", type=int, default=2, help="untimed frames first [2]")
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--distance", type=float, default=3.2,
                    help="eye distance from the unit sphere; 3.2 at fov 45 fills ~79%% of "
                         "the frame height, ~28%% of the pixels [3.2]")
    ap.add_argument("--skip-llvmpipe", action="store_true")
    ap.add_argument("--skip-cgrender", action="store_true")
    ap.add_argument("--skip-cold-start", action="store_true")
    ap.add_argument("--lp-threads", type=int, default=2,
                    help="LP_NUM_THREADS for llvmpipe unless already set in the env [2]")
    ap.add_argument("--save", metavar="DIR", help="write cgrender_k.png / llvmpipe_k.png here")
    args = ap.parse_args(argv)

    if args.only:
        sizes = [NAMED_SIZES[args.only]]
    else:
        sizes = [NAMED_SIZES[s] if s in NAMED_SIZES else int(s)
                 for s in args.sizes.split(",") if s.strip()]
    W, H = args.width, args.height
    camera = CameraParams(eye=(0.0, 0.0, args.distance))
    lights, material = LightParams(), MaterialParams()

    info = machine_info()
    print("machine: nproc=%s  cpu=%s  load average %.2f %.2f %.2f" % (
        info["nproc"], info["cpu"], *os.getloadavg()))
    print("python %s  numpy %s  numba %s (NUMBA_NUM_THREADS=%s, cache: %s)" % (
        info["python"], info["numpy"], info["numba"], info["numba_threads"],
        info["numba_cache_dir"]))

    gl = None
    if not args.skip_llvmpipe:
        try:
            import llvmpipe
            gl = llvmpipe.gl_info(args.lp_threads)
            print("llvmpipe: GL_RENDERER=%r  GL_VERSION=%r  LP_NUM_THREADS=%s" % (
                gl["gl_renderer"], gl["gl_version"], gl["lp_num_threads"]))
            if not gl["is_llvmpipe"]:
                print("  warning: the EGL renderer is not llvmpipe; the comparison is not CPU vs CPU")
        except Exception as exc:
            print(f"llvmpipe not available ({type(exc).__name__}: {exc})")
            gl = None

    render_raster = None
    if not args.skip_cgrender:
        render_raster, why = load_render_raster()
        if render_raster is None:
            print(f"cgrender rasterizer not available ({why})")
    print(f"resolution {W}x{H}, per-pixel Blinn-Phong, z-buffer, no culling, "
          f"{args.warmup} warm-up + median of {args.repeats} frames\n")

    rows = []
    for k in sizes:
        p, n, f = sphere_mesh(k)
        row = {"k": k, "tris": len(f)}
        if render_raster is not None:
            try:
                sa = scene_arrays(p, n, f, W, H, camera, lights, material)
                r = cgrender_frame_ms(render_raster, sa, args.repeats, args.warmup)
                row["cg_ms"] = r["ms_per_frame"]
                row["cg_first_ms"] = r["first_call_ms"]
                row["cg_stages"] = r["stage_ms"]
                if args.save:
                    import llvmpipe
                    os.makedirs(args.save, exist_ok=True)
                    llvmpipe.save_png(np.asarray(r["film"].rgb), os.path.join(args.save, f"cgrender_{k}.png"))
                del r, sa
            except Exception as exc:
                print(f"  cgrender failed on k={k}: {type(exc).__name__}: {exc}")
        if gl is not None:
            import llvmpipe
            r = llvmpipe.llvmpipe_frame_ms(p, n, f, W, H, camera, lights, material,
                                           args.repeats, warmup=args.warmup,
                                           threads=args.lp_threads)
            row["gl_ms"] = r["ms_per_frame"]
            row["gl_rb_ms"] = r["ms_per_frame_readback"]
            if args.save:
                os.makedirs(args.save, exist_ok=True)
                llvmpipe.save_png(llvmpipe.llvmpipe_image(p, n, f, W, H, camera, lights, material),
                                  os.path.join(args.save, f"llvmpipe_{k}.png"))
        rows.append(row)
        del p, n, f

    hdr = ("mesh", "triangles", "cgrender ms", "Mtris/s", "llvmpipe ms", "+readback ms",
           "cg/llvmpipe", "cg/llvmpipe+rb")
    table = []
    for r in rows:
        cg, gl_ms, rb = r.get("cg_ms"), r.get("gl_ms"), r.get("gl_rb_ms")
        table.append((
            f"icosphere k={r['k']}", f"{r['tris']:,}", _fmt(cg),
            _fmt(None if cg is None else r["tris"] / (cg * 1e-3) / 1e6, ".2f"),
            _fmt(gl_ms), _fmt(rb),
            _fmt(None if cg is None or gl_ms is None else cg / gl_ms, ".2f"),
            _fmt(None if cg is None or rb is None else cg / rb, ".2f")))
    widths = [max(len(h), *(len(t[i]) for t in table)) for i, h in enumerate(hdr)]
    print("  ".join(h.rjust(w) for h, w in zip(hdr, widths)))
    for t in table:
        print("  ".join(c.rjust(w) for c, w in zip(t, widths)))
    for r in rows:
        if r.get("cg_stages"):
            print(f"  (k={r['k']}: cgrender stages, median ms: " + ", ".join(
                f"{k} {v:.1f}" for k, v in r["cg_stages"].items()) + ")")
    for r in rows:
        if "cg_first_ms" in r:
            print(f"  (k={r['k']}: first cgrender call incl. JIT/cache load {r['cg_first_ms']:.0f} ms)")

    print("load average at the end: %.2f %.2f %.2f" % os.getloadavg())
    if not args.skip_cold_start:
        print("\ncold start of a second process (64x64, icosphere k=2, render_raster):")
        if render_raster is None:
            print("  skipped: cgrender rasterizer not available")
        else:
            for i, c in enumerate(cold_start(2), 1):
                tag = "cache fill" if i == 1 else "cache hit "
                if "error" in c:
                    print(f"  run {i} ({tag}): failed after {c['wall_s']:.2f} s: {c['error']}")
                else:
                    print(f"  run {i} ({tag}): wall {c['wall_s']:.2f} s  = import {c['import_s']:.2f} s"
                          f" + scene {c['scene_s']:.3f} s + render {c['render_s']:.2f} s"
                          f" + interpreter start/exit")
    return 0


if __name__ == "__main__":
    sys.exit(main())
