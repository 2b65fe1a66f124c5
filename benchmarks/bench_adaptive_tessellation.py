"""Adaptive (screen-space) against uniform tessellation for displacement, at equal error.

    python benchmarks/bench_adaptive_tessellation.py                 # 320x240, raster
    python benchmarks/bench_adaptive_tessellation.py --size 640x480 --backend trace

The scene (written here, no data files besides assets/bumps_height.png): a ground plane
8 x 24 units (8 x 8 grid, 128 triangles) receding from a low perspective camera, displaced
by the bump height map (``scale`` 0.15, stretched over the plane), lit by a
point light.  The reference image uses uniform tessellation at ``--ref-level`` (6:
128 x 4^6 = 524,288 triangles).  Each candidate (uniform levels 1 .. ref - 1, adaptive
``edge_pixels`` 16 .. 0.5) is built and rendered; its image error is the RMSE and PSNR
of the linear film against the reference.  Frame time = scene build (tessellation,
displacement, normals) + render, best of ``--repeats`` runs after a warm-up render that
compiles the kernels.

The summary pairs every adaptive run with the cheapest uniform run whose error is no
larger ("equal image error"), and reports the ratios of triangles and of frame time.
Timings depend on whatever else the machine runs: report the machine state with them.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))          # measure this checkout
ROOT = os.path.dirname(HERE)

SCENE = """
render: {{width: {w}, height: {h}, ssaa: 1, shading: phong, spp: 1, shadows: false}}
camera: {{position: [0, 1.2, 11], look_at: [0, 0, 0], fov: 40}}
lights:
  - {{type: ambient, intensity: [0.12, 0.12, 0.12]}}
  - {{type: point, position: [-3, 4, 6], intensity: [40, 40, 40]}}
materials:
  ground:
    kd: [0.7, 0.7, 0.7]
    ks: [0.3, 0.3, 0.3]
    shininess: 40
    displacement: {{texture: {tex}, scale: 0.15, tessellate: {tess}}}
objects:
  - {{primitive: plane, size: [8, 24], segments: 8, material: ground,
     transform: {{translate: [0, 0, -1]}}}}
"""


def run(backend, w, h, tess, repeats):
    import numpy as np

    import cgrender
    from cgrender.scene.build import build_arrays

    tex = os.path.join(ROOT, "assets", "bumps_height.png")
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "s.yaml")
        with open(path, "w") as out:
            out.write(SCENE.format(w=w, h=h, tex=tex, tess=tess))
        scene = cgrender.load_scene(path)
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        arrays = build_arrays(scene)
        t1 = time.perf_counter()
        film = cgrender.render(scene, backend=backend, arrays=arrays)
        t2 = time.perf_counter()
        if best is None or t2 - t0 < best[0]:
            best = (t2 - t0, t1 - t0, t2 - t1)
    return np.asarray(film.rgb, np.float64), int(arrays.mesh.indices.shape[0]), best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--backend", default="raster", choices=("raster", "trace"))
    ap.add_argument("--ref-level", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))
    from cgrender.film.compare import compare_arrays

    run(args.backend, w, h, 1, 1)                      # warm-up: compile the kernels
    ref, ref_tris, ref_t = run(args.backend, w, h, args.ref_level, 1)
    print(f"# {args.backend} {w}x{h}; reference: uniform level {args.ref_level}, "
          f"{ref_tris:,} triangles, {ref_t[0]:.2f} s")
    print(f"{'run':<22}{'triangles':>11}{'RMSE':>10}{'PSNR dB':>9}{'build s':>9}"
          f"{'render s':>10}{'frame s':>9}")
    rows = []
    cands = [("uniform", lv) for lv in range(1, args.ref_level)]
    cands += [("adaptive", px) for px in (16, 8, 4, 2, 1, 0.5)]
    for kind, x in cands:
        tess = x if kind == "uniform" else f"{{edge_pixels: {x}, max_levels: 12}}"
        img, tris, (frame, build, render) = run(args.backend, w, h, tess, args.repeats)
        m = compare_arrays(img, ref)
        label = f"uniform level {x}" if kind == "uniform" else f"adaptive {x} px"
        rows.append((kind, label, tris, m.rmse, frame))
        print(f"{label:<22}{tris:>11,}{m.rmse:>10.5f}{m.psnr:>9.2f}{build:>9.3f}"
              f"{render:>10.3f}{frame:>9.3f}")
    print("\n# at equal image error: each adaptive run against the cheapest uniform run "
          "with an RMSE no larger")
    uniform = [r for r in rows if r[0] == "uniform"]
    for _, label, tris, rmse, frame in (r for r in rows if r[0] == "adaptive"):
        ok = [u for u in uniform if u[3] <= rmse]
        if not ok:
            print(f"{label:<22} no uniform level below the reference is as accurate "
                  f"(RMSE {rmse:.5f})")
            continue
        u = min(ok, key=lambda r: r[2])
        print(f"{label:<22} RMSE {rmse:.5f} vs {u[1]} RMSE {u[3]:.5f}: "
              f"{u[2] / tris:.1f}x fewer triangles, {u[4] / frame:.2f}x the speed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
