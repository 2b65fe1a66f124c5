"""Adaptive (screen-space) against uniform tessellation for displacement, at equal error.

    python benchmarks/bench_adaptive_tessellation.py                 # 320x240, raster
    python benchmarks/bench_adaptive_tessellation.py --size 640x480 --backend trace

The scene (written here, no data files besides assets/bumps_height.png): a ground plane
8 x 24 units (8 x 8 grid, 128 triangles) receding from a low perspective camera, displaced
by the bump height map (``scale`` 0.15, stretched over the plane), lit by a
point light.  The reference image is tessellated adaptively to ``--ref-pixels`` (0.5:
every on-screen edge at most half a pixel long, about 1.5 million triangles), finer than
every candidate everywhere on screen: both methods refine the same base mesh by midpoints
and displace the same texture, so they converge to the same image, and a uniform
reference would be coarser than the finer adaptive candidates near the camera (uniform
level 6, 524,288 triangles, is itself a candidate).  Each candidate (uniform levels
1 .. 6, adaptive ``edge_pixels`` 16 .. 1) is built and rendered; its image error is the
RMSE and PSNR of the linear film against the reference.  Frame time = scene build (tessellation,
displacement, normals) + render, best of ``--repeats`` runs after a warm-up render that
compiles the kernels.

The summary takes each uniform level's error and finds the adaptive triangle count and
frame time at that same error (log-log interpolation between the adaptive runs), then
reports the ratios ("equal image error").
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


def save(folder, name, rgb):
    if folder:
        from cgrender.film.film import Film
        os.makedirs(folder, exist_ok=True)
        film = Film(rgb.shape[1], rgb.shape[0])
        film.rgb[:] = rgb
        film.save(os.path.join(folder, f"{name}.png"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--backend", default="raster", choices=("raster", "trace"))
    ap.add_argument("--ref-pixels", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--save", metavar="DIR", help="also write every image as PNG there")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))
    from cgrender.film.compare import compare_arrays

    run(args.backend, w, h, 1, 1)                      # warm-up: compile the kernels
    ref, ref_tris, ref_t = run(args.backend, w, h,
                               f"{{edge_pixels: {args.ref_pixels}, max_levels: 12}}", 1)
    save(args.save, "reference", ref)
    print(f"# {args.backend} {w}x{h}; reference: adaptive {args.ref_pixels} px, "
          f"{ref_tris:,} triangles, {ref_t[0]:.2f} s")
    print(f"{'run':<22}{'triangles':>11}{'RMSE':>10}{'PSNR dB':>9}{'build s':>9}"
          f"{'render s':>10}{'frame s':>9}")
    rows = []
    cands = [("uniform", lv) for lv in range(1, 7)]
    cands += [("adaptive", px) for px in (16, 8, 4, 2, 1) if px > args.ref_pixels]
    for kind, x in cands:
        tess = x if kind == "uniform" else f"{{edge_pixels: {x}, max_levels: 12}}"
        img, tris, (frame, build, render) = run(args.backend, w, h, tess, args.repeats)
        m = compare_arrays(img, ref)
        label = f"uniform level {x}" if kind == "uniform" else f"adaptive {x} px"
        save(args.save, label.replace(" ", "_"), img)
        rows.append((kind, label, tris, m.rmse, frame))
        print(f"{label:<22}{tris:>11,}{m.rmse:>10.5f}{m.psnr:>9.2f}{build:>9.3f}"
              f"{render:>10.3f}{frame:>9.3f}")
    print("\n# at equal image error: each uniform level against adaptive tessellation at the "
          "same RMSE\n# (triangles and frame time interpolated log-log between the two "
          "adaptive runs whose errors bracket it)")
    import numpy as np
    ad = sorted((r for r in rows if r[0] == "adaptive"), key=lambda r: r[3])
    ae = np.log([r[3] for r in ad])
    for _, label, tris, rmse, frame in (r for r in rows if r[0] == "uniform"):
        if not ae[0] <= np.log(rmse) <= ae[-1]:
            print(f"{label:<22} RMSE {rmse:.5f}: outside the adaptive runs' range")
            continue
        at = float(np.exp(np.interp(np.log(rmse), ae, np.log([r[2] for r in ad]))))
        af = float(np.exp(np.interp(np.log(rmse), ae, np.log([r[4] for r in ad]))))
        print(f"{label:<22} RMSE {rmse:.5f}: {tris:>9,} triangles {frame:7.3f} s; adaptive "
              f"{at:>9,.0f} triangles {af:7.3f} s -> {tris / at:5.1f}x fewer triangles, "
              f"{frame / af:4.2f}x faster")
    return 0


if __name__ == "__main__":
    sys.exit(main())
