"""The Python API: load -> build -> backend -> film, written out in one place.

>>> import cgrender
>>> scene = cgrender.load_scene("scenes/showcase.yaml", width=320, height=240)
>>> film = cgrender.render(scene, backend="raster", aovs=("depth", "normal"))
>>> film.rgb.shape, film.aovs["Z"].shape
((240, 320, 3), (240, 320))
>>> film.save("out/showcase.exr")
"""
from __future__ import annotations

import warnings
from pathlib import Path

from .film.film import Film
from .scene.build import build_arrays
from .scene.loader import load_scene
from .scene.schema import Scene

BACKENDS = ("raster", "trace")

__all__ = ["BACKENDS", "load_scene", "render", "render_to_file", "output_path", "scene_info"]


def render(scene: Scene, backend: str = "raster", aovs=(), progress=None,
           stats: dict | None = None) -> Film:
    """Render ``scene`` with ``backend`` and return the film (nothing is written).

    aovs: subset of ("depth", "normal", "albedo"); progress: optional callable(done, total).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    arrays = build_arrays(scene)
    settings = scene.render
    # the kernels load on first use, so `cgrender info` never pays for them
    if backend == "trace":
        from .backends.trace.render import render_trace
        if settings.shading == "gouraud":
            warnings.warn("the ray tracer has no Gouraud shading (colours at vertices); "
                          "tracing with Phong shading (interpolated normals)", stacklevel=2)
        return render_trace(arrays, spp=settings.spp, mode=settings.mode,
                            max_depth=settings.max_depth, min_weight=settings.min_weight,
                            accel=settings.accel, shadows=settings.shadows,
                            shading=settings.shading, seed=settings.seed, aovs=aovs,
                            progress=progress, stats=stats)
    from .backends.raster.pipeline import render_raster
    return render_raster(arrays, shading=settings.shading, ssaa=settings.ssaa,
                         visibility=settings.visibility, cull=settings.cull, aovs=aovs,
                         progress=progress, stats=stats)


def output_path(scene: Scene) -> Path:
    """Where a render of ``scene`` goes: render.output (or the -o override), else
    ``<scene name>.png`` in the current directory."""
    if scene.render.output is not None:
        return Path(scene.render.output)
    return Path.cwd() / (Path(scene.path).stem + ".png")


def render_to_file(scene: Scene, backend: str = "raster", aovs=(), bit_depth: int = 8,
                   progress=None) -> Path:
    """Render and save atomically (format from the suffix); returns the path written."""
    path = output_path(scene)
    film = render(scene, backend=backend, aovs=aovs, progress=progress)
    film.save(path, bit_depth=bit_depth)
    return path


def scene_info(scene: Scene) -> dict:
    """Objects, triangle counts, lights, bounding box and a memory estimate of a render."""
    import numpy as np

    arrays = build_arrays(scene)
    mesh = arrays.mesh
    r = scene.render
    objects = []
    counts = np.bincount(mesh.object_id, minlength=len(scene.objects))
    for i, obj in enumerate(scene.objects):
        kind = getattr(obj, "primitive", None) or str(obj.path)
        objects.append({"name": obj.name or f"objects[{i}]", "source": kind,
                        "material": obj.material.name, "triangles": int(counts[i])})
    lo = mesh.positions.min(axis=0)
    hi = mesh.positions.max(axis=0)
    samples = r.width * r.height * r.ssaa * r.ssaa
    scene_bytes = sum(a.nbytes for a in mesh)
    # per sample: depth (f4) + triangle id (i4); per triangle about 90 bytes of setup
    # data; per pixel: rgb and AOV buffers (f4 x 10)
    render_bytes = samples * 8 + mesh.indices.shape[0] * 90 + r.width * r.height * 40
    return {"objects": objects, "triangles": int(mesh.indices.shape[0]),
            "vertices": int(mesh.positions.shape[0]), "lights": [l.type for l in scene.lights],
            "bbox": (lo.tolist(), hi.tolist()), "scene_bytes": int(scene_bytes),
            "render_bytes": int(render_bytes)}
