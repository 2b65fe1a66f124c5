"""Compile every kernel a render can need into the kernel cache (``cgrender warmup``).

A fresh machine compiles the Numba kernels on its first render (core/jit.py caches them
per package build, Numba version and CPU).  :func:`warmup` does that up front: it
renders tiny built-in scenes that reach every kernel of a backend, once per kind of
input that changes the kernels' types or code paths:

- raster: flat, Gouraud and Phong shading, Z-buffer and painter's algorithm,
  supersampling, image and checker textures, bump and normal maps, displacement maps,
  implicit surfaces (marching cubes) and point splats;
- trace: cast and Whitted modes, every acceleration structure (bvh, bvh-median, kdtree,
  none), analytic spheres, area lights, textures, sphere-traced implicits and points.

With ``backend="all"`` the two backends compile in two processes at once (compiling is
single-threaded), so on two cores the wall time is that of the slower one.  A single
backend splits its first render with a helper process instead (core/precompile.py: the
helper compiles the last stage while this process compiles the earlier ones); the
kernels the helper compiled are then loaded here, not listed as compiled.

The scenes are written to a temporary folder (a YAML file, a 16 x 16 PNG texture, a
small point file, a tetrahedron as OBJ and as binary PLY) and read through the normal
loader, so the kernels compiled are the very ones a user's render loads.

A kernel is compiled once per argument *type*, and two scene features change types: a
traced scene without implicit surfaces or points passes ``shapes=None`` (so a plain
scene compiles none of that code: with it the tracer's first-run compile of
benchmarks/scenes/first_picture.yaml takes about 40 % longer), and one with no area
light and no reflected or refracted ray passes None for the tracer's extras
(backends/trace/render.scene_extras).  Each case is its own set of trace kernels, so
the warm-up renders a variant of the scene for each (:data:`_VARIANTS`);
``tests/test_warmup.py`` checks that a warmed cache then compiles nothing for scenes of
every kind.  (Textures are always one type:
textures/surface.frame_textures.)
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BACKENDS = ("raster", "trace")

_SCENE = """
render: {width: 24, height: 16, background: [0.1, 0.1, 0.1], spp: 1, ssaa: 1}
camera: {position: [0, 1.5, 5], look_at: [0, 0.4, 0], fov: 45}
lights:
  - {type: ambient, intensity: [0.1, 0.1, 0.1]}
  - {type: point, position: [2, 4, 3], intensity: [20, 20, 20]}
  - {type: directional, direction: [0.3, -1, -0.4], intensity: [0.3, 0.3, 0.3]}
{area}materials:
  board: {kd: {type: checker, scale: [4, 4]}}
  image: {kd: {texture: tex.png, filter: trilinear}, ks: {texture: tex.png, filter: anisotropic}}
  bumped: {kd: [0.6, 0.3, 0.2], bump: {texture: tex.png, strength: 0.05}}
  mapped: {kd: [0.3, 0.6, 0.2], normal_map: {texture: tex.png, filter: bilinear}}
  mirror: {kd: [0.1, 0.1, 0.1], reflectance: [0.6, 0.6, 0.6]}
  glass: {kd: [0, 0, 0], ks: [0.5, 0.5, 0.5], transmission: [0.9, 0.9, 0.9], ior: 1.5}
  dots: {kd: [0.8, 0.8, 0.2]}
  displaced: {kd: [0.5, 0.5, 0.6], displacement: {texture: tex.png, scale: 0.05, tessellate: 1}}
objects:
"""

#: (tag, object): "shape" marks the objects that change kernel argument types, implicits
#: and points traced as shapes (shapes is not None)
_OBJECTS = [
    ("", "{primitive: plane, size: [6, 6], material: board}"),
    ("", "{primitive: sphere, radius: 0.4, center: [-1.2, 0.4, 0], material: mirror}"),
    ("", "{primitive: sphere, radius: 0.4, center: [0, 0.4, 0], material: glass}"),
    ("", "{primitive: sphere, radius: 0.3, center: [0, 1.2, 0], material: image, "
         "segments: 12}"),
    ("", "{primitive: box, size: [0.5, 0.5, 0.5], center: [1.2, 0.3, 0], material: bumped}"),
    ("", "{primitive: cylinder, radius: 0.2, height: 0.6, center: [1.2, 1.0, 0], "
         "material: mapped}"),
    ("", "{primitive: plane, size: [1, 1], center: [-2, 0.01, 1], material: displaced}"),
    # reaches behind the camera: the rasterizer's near-plane clipping (compiled only
    # for scenes that need it)
    ("", "{primitive: plane, size: [30, 30], center: [0, -0.2, 0], material: dots}"),
    # mesh files: the loader's cleaning pass compiles once per face-array type, and the
    # OBJ reader (int64 rows) and a binary PLY (int32 rows read in place) differ
    ("", "{mesh: tetra.obj, material: dots, transform: {scale: 0.3, translate: [1.9, 0, 0.5]}}"),
    ("", "{mesh: tetra.ply, material: dots, transform: {scale: 0.3, translate: [-1.9, 0, 0.5]}}"),
    ("shape", "{implicit: {sphere: {radius: 0.3}}, resolution: 12, material: dots, "
              "transform: {translate: [-1.2, 1.2, 0]}}"),
    ("shape", "{points: pts.xyz, radius: 0.05, material: dots}"),
]

#: the area light, which variants tagged "area" leave out
_AREA = ("  - {type: area, position: [-1, 3, 1], u: [0.5, 0, 0], v: [0, 0, 0.5], "
         "intensity: [5, 5, 5]}\n")

#: scene variant -> the tags of the objects (and "area": the area light) it leaves out:
#: one variant per combination of argument types
_VARIANTS = {"full": (), "no-shapes": ("shape",), "no-area": ("area",),
             "plain": ("shape", "area")}

#: backend -> [(scene variant, overrides)]: renders that reach every kernel of the
#: backend with every combination of argument types it can be called with (the raster
#: backend has no shapes: it meshes implicits and splats points)
_RENDERS = {
    # (the 320 x 240 Phong render: the fragment stage's batched kernel, which renders
    # from raster.pipeline.BATCH_MIN_PIXELS pixels on)
    "raster": [("full", dict(shading="phong")), ("full", dict(shading="gouraud", ssaa=2)),
               ("full", dict(shading="phong", width=320, height=240)),
               ("full", dict(shading="flat", visibility="painter", cull="back"))],
    "trace": [("full", dict(accel="bvh", mode="whitted", spp=2)),
              ("full", dict(accel="bvh-median", mode="cast")),
              ("full", dict(accel="kdtree")), ("full", dict(accel="none")),
              ("no-shapes", dict(accel="bvh", mode="whitted")),
              # no area light and no child ray (ray casting): the tracer's extras are
              # None (backends/trace/render.scene_extras), with and without shapes
              ("no-area", dict(accel="bvh", mode="cast")),
              ("plain", dict(accel="bvh", mode="cast"))],
}


def _write_inputs(folder: Path) -> Path:
    from .film import image_io
    yy, xx = np.mgrid[0:16, 0:16]
    tex = np.stack([(xx ^ yy) & 1, xx / 15.0, yy / 15.0], axis=-1).astype(np.float32)
    image_io.write_png(folder / "tex.png", tex)
    rng = np.random.default_rng(0)
    p = rng.normal(size=(32, 3))
    p = p / np.linalg.norm(p, axis=1, keepdims=True) * 0.3 + [0.0, 1.8, 0.0]
    np.savetxt(folder / "pts.xyz", p, fmt="%.5f")
    corners = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    (folder / "tetra.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in corners)
                                      + "".join(f"f {a + 1} {b + 1} {c + 1}\n"
                                                for a, b, c in faces))
    rows = np.empty(len(faces), dtype=[("n", "u1"), ("v", "<i4", 3)])
    rows["n"] = 3
    rows["v"] = faces
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
            "property float y\nproperty float z\nelement face 4\n"
            "property list uchar int vertex_indices\nend_header\n")
    (folder / "tetra.ply").write_bytes(head.encode() + corners.astype("<f4").tobytes()
                                       + rows.tobytes())
    for variant, dropped in _VARIANTS.items():
        objects = "".join(f"  - {obj}\n" for tag, obj in _OBJECTS if tag not in dropped)
        area = "" if "area" in dropped else _AREA
        (folder / f"warmup-{variant}.yaml").write_text(_SCENE.replace("{area}", area)
                                                       + objects)
    return folder


def _jobs(backend: str) -> list:
    return [(backend, variant, overrides) for variant, overrides in _RENDERS[backend]]


#: ``backend="all"``: the renders of each of the two processes.  The trace variants with
#: shapes, with every structure, take about as long as the raster renders and the trace
#: variants without shapes together, which keeps the two processes about even on two
#: cores.
_SPLIT = (_jobs("raster") + [j for j in _jobs("trace") if j[1] in ("no-shapes", "plain")],
          [j for j in _jobs("trace") if j[1] in ("full", "no-area")])


#: the module of the kernels a backend's helper process compiles (core/precompile.py)
HELPER_MODULES = {"raster": "cgrender.backends.raster.fragment",
                  "trace": "cgrender.backends.trace.render"}


def run_renders(jobs, helper: bool = False) -> dict:
    """Render the warm-up ``jobs`` [(backend, variant, overrides)] here; returns
    {"seconds", "kernels"} (kernels: the compiled functions, ``module.name`` -> seconds of
    compile).  ``helper``: split the first render's compile with a helper process
    (core/precompile.py)."""
    from numba.core import event

    from . import api
    from .core import precompile

    compiled: dict[str, float] = {}
    starts = []

    class _Listener(event.Listener):
        def on_start(self, ev):
            starts.append(time.perf_counter())

        def on_end(self, ev):
            t0 = starts.pop()
            f = ev.data["dispatcher"].py_func
            name = f"{f.__module__}.{f.__qualname__}"
            if not starts:   # only the outermost compile of a nest, to avoid double counts
                compiled[name] = compiled.get(name, 0.0) + time.perf_counter() - t0

    t0 = time.perf_counter()
    listener = _Listener()
    with tempfile.TemporaryDirectory(prefix="cgrender-warmup-") as tmp:
        folder = _write_inputs(Path(tmp))
        with event.install_listener("numba:compile", listener):
            for i, (backend, variant, overrides) in enumerate(jobs):
                scene = api.load_scene(folder / f"warmup-{variant}.yaml", **overrides)
                if i == 0 and helper:
                    precompile.arm((HELPER_MODULES[backend],))
                try:
                    api.render(scene, backend=backend, aovs=("depth", "normal", "albedo"))
                finally:
                    precompile.disarm()
            if any(backend == "trace" for backend, _, _ in jobs):
                _warm_accel_cache_kernels()
    return {"seconds": time.perf_counter() - t0, "kernels": compiled}


def _warm_accel_cache_kernels() -> None:
    """The kernels of the tracer's structure cache (accel/refit.py) that the tiny warm-up
    scenes do not reach: the hash kernel of big meshes (small ones are hashed by
    hashlib), the compiled BVH build (the scenes' meshes are small enough for the NumPy
    one, accel/small_bvh.py) and the tree-quality measure of a refit (animation frames)."""
    from .accel import build_accel
    from .accel.refit import HASH_KERNEL_MIN, content_hash, wide_area_ratio
    content_hash(np.zeros(HASH_KERNEL_MIN, np.uint8))
    a = build_accel(np.eye(3, dtype=np.float32), np.arange(3, dtype=np.int32).reshape(1, 3),
                    compiled=True)
    wide_area_ratio(a.bvh_wide, a.bvh_wide_i)


def warmup_in_process(backend: str, helper: bool = False) -> dict:
    """Render every warm-up scene of ``backend`` here and mark the backend warm; returns
    :func:`run_renders`' {"seconds", "kernels"}."""
    from .core import jit
    result = run_renders(_jobs(backend), helper)
    jit.mark_warm(backend)      # each render marked its kernel set (rendering.kernel_set)
    return result


def _label(jobs) -> str:
    backends = dict.fromkeys(b for b, _, _ in jobs)
    parts = []
    for b in backends:
        variants = dict.fromkeys(v for bb, v, _ in jobs if bb == b)
        whole = set(variants) == {v for v, _ in _RENDERS[b]}
        parts.append(b if whole else f"{b} ({', '.join(variants)})")
    return " + ".join(parts)


def warmup(backend: str = "all", report=print) -> dict:
    """Compile and cache the kernels of ``backend`` (raster, trace or all); ``report``
    receives one line per process.  Returns {label: {"seconds", "kernels"}}, the label
    naming the backends (and scene variants, when not all) that process rendered."""
    import json

    from .core import jit
    if backend != "all":
        results = {backend: warmup_in_process(backend, helper=True)}
    else:
        # two processes: compiling holds the GIL, so processes, not threads
        procs = {_label(jobs): subprocess.Popen(
            [sys.executable, "-c", "import json, sys; from cgrender.warmup import run_renders; "
             f"json.dump(run_renders({jobs!r}), sys.stdout)"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for jobs in _SPLIT}
        results = {}
        for label, proc in procs.items():
            out, err = proc.communicate()
            if proc.returncode != 0:
                raise RuntimeError(f"warm-up of the {label} kernels failed:\n{err.strip()}")
            results[label] = json.loads(out)
        for b in BACKENDS:
            jit.mark_warm(b)
    for label, r in results.items():
        top = sorted(r["kernels"].items(), key=lambda kv: -kv[1])
        report(f"{label}: {len(top)} kernels compiled in {r['seconds']:.1f} s"
               + (" (slowest: "
                  + ", ".join(f"{k.rsplit(chr(46), 1)[-1]} {v:.1f} s" for k, v in top[:3]) + ")"
                  if top else " (all were cached already)"))
    return results
