"""Texture filtering cost in the rasterizer: ms per frame with nearest, bilinear,
trilinear and anisotropic kd textures vs the same scene untextured.

    python benchmarks/bench_textures.py                     # 1920x1080, 5 timed frames each
    python benchmarks/bench_textures.py --repeats 3 --width 1280 --height 720
    python benchmarks/bench_textures.py --threads 1 --lookups   # also the lookups alone

The scene fills the whole frame: a 1024 x 1024 random-colour texture (8-bit sRGB, so
every lookup reads fresh texels), once on each of 8 x 8 planes of 16 x 16 (a 128 x 128
floor) seen from 3 above, looking 33 degrees down, so the frame spans magnification at
the bottom and strong minification (up to the top mip levels) at the top.  One point light, per-pixel
Phong, no supersampling.  The variants are rendered round robin (each repeat renders
every variant once, after ``--warmup`` frames each), so a change in the machine's load
during the run falls on all of them alike.  Prints per variant the median frame time
(wall and process CPU), the fragment stage (where the lookups happen) and the difference to the untextured
frame; then the two issue-16 figures from the CPU times, which a loaded machine disturbs
less than wall times: trilinear's share of its frame and anisotropic's extra cost over
the untextured frame as a ratio to trilinear's.

The share counts everything a textured fragment does more than an untextured one: the
fragment stage's uv, uv footprint and lookup call as well as the lookup.  The last
variant, ``checker-pt``, a procedural checkerboard point-sampled (a lookup of two
floors and no texel), shows the first part alone: its extra cost is printed as a share
of the trilinear frame too.

``--lookups`` also times the lookup alone, one thread, on every pixel's uv and uv
footprint of the same frame (computed here by intersecting the pixel rays with the floor:
1 uv unit = one 16 x 16 plane), in scanline order: ns per lookup per filter, the median
of ``--repeats`` CPU times, two ways: ``lookup._sample_compiled`` called per pixel (the
per-sample fragment kernel's lookup) and ``lookup.sample_lanes`` called per 64 pixels
(the batched kernel's, which this frame uses), both with the uvs copied in.  The difference between a frame's extra cost per pixel and
this figure is what the fragment stage spends around the lookup (uv, footprint, the
material's texture slots).
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
# measure the checkout this script sits in, even where another cgrender is installed
sys.path.insert(0, os.path.dirname(HERE))

SCENE = """
render: {{width: {w}, height: {h}, ssaa: 1, shading: phong, background: [0.5, 0.6, 0.8]}}
camera: {{position: [0, 3, 4], look_at: [0, 0, -0.6], fov: 60, far: 500}}
lights:
  - {{type: ambient, intensity: [0.2, 0.2, 0.2]}}
  - {{type: point, position: [2, 6, 2], intensity: [60, 60, 60]}}
materials:
  m: {{ka: [0.2, 0.2, 0.2], kd: {kd}, ks: [0.2, 0.2, 0.2], shininess: 32}}
objects:
{objects}
"""


def _objects():
    rows = []
    for i in range(8):
        for j in range(8):
            rows.append(f"  - {{primitive: plane, size: [16, 16], center: [{-56 + 16 * i}, 0, "
                        f"{-112 + 16 * j}], material: m}}")
    return "\n".join(rows)


def _floor_footprints(width, height):
    """(k, 6) uv, du/dx, dv/dx, du/dy, dv/dy per pixel that sees the floor (the SCENE
    camera: eye (0, 3, 4), look at (0, 0, -0.6), 60 degrees vertical fov)."""
    eye = np.array([0.0, 3.0, 4.0])
    fwd = np.array([0.0, 0.0, -0.6]) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    th = np.tan(np.radians(30.0))

    def uv_at(px, py):
        sx = (2.0 * (px + 0.5) / width - 1.0) * th * width / height
        sy = (1.0 - 2.0 * (py + 0.5) / height) * th
        d = fwd[None] + sx[:, None] * right[None] + sy[:, None] * up[None]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -eye[1] / d[:, 1]
        p = eye[None] + t[:, None] * d
        ok = ((d[:, 1] < 0) & (np.abs(p[:, 0]) < 64) & (p[:, 2] > -120) & (p[:, 2] < 8)
              & (t < 500))
        return p[:, 0] / 16.0, -p[:, 2] / 16.0, ok

    yy, xx = np.mgrid[0:height, 0:width]
    xx = xx.ravel().astype(np.float64)
    yy = yy.ravel().astype(np.float64)
    u, v, ok = uv_at(xx, yy)
    ux, vx, _ = uv_at(xx + 1.0, yy)
    uy, vy, _ = uv_at(xx, yy + 1.0)
    return np.ascontiguousarray(np.stack([u, v, ux - u, vx - v, uy - u, vy - v], 1)[ok])


def _time_lookups(tex, width, height, repeats):
    from numba import njit

    from cgrender.textures.lookup import FILTER_CODES, _sample_compiled, sample_lanes

    @njit
    def lookups(levels, first, n_levels, filt, uv, lanes, batched):
        # per 64 pixels: copy their uvs and footprints into rows 0..5 of the lanes, look
        # them up into rows 6..8 (per pixel, or in one sample_lanes call)
        acc = 0.0
        table = levels.ctypes.data
        for k0 in range(0, uv.shape[0], 64):
            m = min(64, uv.shape[0] - k0)
            for c in range(6):
                for k in range(m):
                    lanes[c * 64 + k] = uv[k0 + k, c]
            if batched:
                sample_lanes(table, np.int64(0), first, n_levels, False, np.int8(0),
                             np.int64(filt), np.int64(m), lanes, np.int64(64), np.int64(0),
                             np.int64(6))
            else:
                for k in range(m):
                    r, g, b = _sample_compiled(table, np.int64(0), first, n_levels, False,
                                               np.int8(0), np.int64(filt), lanes[k],
                                               lanes[64 + k], lanes[128 + k], lanes[192 + k],
                                               lanes[256 + k], lanes[320 + k])
                    lanes[384 + k] = r
                    lanes[448 + k] = g
                    lanes[512 + k] = b
            for k in range(m):
                acc += lanes[384 + k] + lanes[448 + k] + lanes[512 + k]
        return acc

    uv = _floor_footprints(width, height)
    fp = np.maximum(np.hypot(uv[:, 2], uv[:, 3]), np.hypot(uv[:, 4], uv[:, 5])) * 1024
    print(f"# lookups alone, 1 thread, {len(uv)} pixels; footprint in level-0 texels, "
          "percentiles 10/50/90/99: " + " ".join(f"{x:.2f}" for x in
                                                  np.percentile(fp, [10, 50, 90, 99])))
    args = (tex.levels, tex.first_level[0], tex.n_levels[0])
    lanes = np.zeros(9 * 64)
    print(f"{'':<12} {'per pixel':>10} {'per 64':>10}  ns per lookup")
    for name in ("nearest", "bilinear", "trilinear", "anisotropic"):
        filt = FILTER_CODES[name]
        ns = []
        for batched in (False, True):
            lookups(*args, filt, uv, lanes, batched)
            ts = []
            for _ in range(max(1, repeats)):
                c0 = time.process_time()
                lookups(*args, filt, uv, lanes, batched)
                ts.append(time.process_time() - c0)
            ns.append(statistics.median(ts) / len(uv) * 1e9)
        print(f"{name:<12} {ns[0]:10.1f} {ns[1]:10.1f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--threads", type=int, default=0,
                    help="threads of the frame (default: numba's, all cores); 1 makes the "
                         "CPU times less sensitive to other processes on a shared machine")
    ap.add_argument("--lookups", action="store_true",
                    help="also time the lookup alone on the frame's footprints")
    args = ap.parse_args(argv)

    import numba

    if args.threads:
        numba.set_num_threads(args.threads)
    import cgrender
    from cgrender.backends.raster.pipeline import render_raster
    from cgrender.film import image_io
    from cgrender.scene.build import build_arrays

    tmp = tempfile.mkdtemp(prefix="bench_textures_")
    rng = np.random.default_rng(0)
    image_io.write_png(os.path.join(tmp, "noise.png"),
                       image_io.srgb_decode(rng.integers(0, 256, (1024, 1024, 3)) / 255.0))
    variants = [("untextured", "[0.6, 0.6, 0.6]", None)] + [
        (f, "{texture: noise.png}", f) for f in ("nearest", "bilinear", "trilinear",
                                                 "anisotropic")] + [
        ("checker-pt", "{type: checker, scale: [64, 64], colors: [[0.9, 0.9, 0.9], "
         "[0.1, 0.1, 0.1]]}", "nearest")]
    print(f"# {args.width}x{args.height}, {numba.get_num_threads()} threads, "
          f"{platform.processor() or platform.machine()}, numba {numba.__version__}, "
          "load average %.2f %.2f %.2f" % os.getloadavg())
    print(f"{'variant':<12} {'frame ms':>9} {'cpu ms':>8} {'fragment ms':>12} {'vs untextured':>14}")
    built = []
    for name, kd, filt in variants:
        path = os.path.join(tmp, f"{name}.yaml")
        with open(path, "w") as f:
            f.write(SCENE.format(w=args.width, h=args.height, kd=kd, objects=_objects()))
        arrays = build_arrays(cgrender.load_scene(path, texture_filter=filt))
        for _ in range(args.warmup):
            render_raster(arrays, shading="phong", stats={})
        built.append((name, arrays))
    # round robin: each repeat renders every variant once, so a change of the machine's
    # load during the run falls on all variants alike (not on whichever ran last)
    frames = {name: [] for name, _ in built}
    frags = {name: [] for name, _ in built}
    cpus = {name: [] for name, _ in built}
    for _ in range(args.repeats):
        for name, arrays in built:
            stats: dict = {}
            t0 = time.perf_counter()
            c0 = time.process_time()
            render_raster(arrays, shading="phong", stats=stats)
            frames[name].append(time.perf_counter() - t0)
            cpus[name].append(time.process_time() - c0)
            frags[name].append(stats["fragment"])
    base = None
    cpu_of = {}
    for name, _ in built:
        ms = statistics.median(frames[name]) * 1e3
        cpu_of[name] = statistics.median(cpus[name]) * 1e3
        fr = statistics.median(frags[name]) * 1e3
        if base is None:
            base = ms
        extra = "" if name == "untextured" else f"{ms - base:+9.1f} ms ({100 * (ms - base) / ms:4.1f} %)"
        print(f"{name:<12} {ms:9.1f} {cpu_of[name]:8.1f} {fr:12.1f} {extra:>14}")
    if args.lookups:
        _time_lookups(dict(built)["trilinear"].textures, args.width, args.height,
                      args.repeats)
    u, tri, an = cpu_of["untextured"], cpu_of["trilinear"], cpu_of["anisotropic"]
    print(f"# cpu: trilinear share of its frame {100 * (tri - u) / tri:.1f} % (target <= 15 %), "
          f"anisotropic / trilinear extra cost {(an - u) / (tri - u):.2f} (target <= 2)")
    pt = cpu_of["checker-pt"]
    print(f"# cpu: the textured path around the lookup (checker-pt's extra cost) is "
          f"{100 * (pt - u) / tri:.1f} % of the trilinear frame")
    print("# load average at the end: %.2f %.2f %.2f" % os.getloadavg())
    return 0


if __name__ == "__main__":
    sys.exit(main())
