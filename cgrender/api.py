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

from .core import jit
from .film.film import Film
from .scene.build import build_arrays
from .scene.loader import load_scene
from .scene.schema import Scene

BACKENDS = ("raster", "trace")

__all__ = ["BACKENDS", "load_scene", "render", "render_to_file", "animate", "output_path",
           "scene_info", "accel_info"]


# Render memory model (bytes), measured against the buffers the backends allocate:
# raster: per sample the z-buffer (f4) and triangle ids (i4), +12 with point splats;
# per pixel the resolved colour and AOVs (f4 x 10), the film (f4 x 10) and the PNG
# encoder's float64 temporaries (about 100); per triangle the setup arrays and bins (90).
# trace: per pixel the same plus termination counts (i8 x 5); per triangle the
# acceleration structure and its build (about 120).
_PER_SAMPLE = 8
_PER_SAMPLE_POINTS = 12
_PER_PIXEL = 180
_PER_PIXEL_TRACE = 220
_PER_TRIANGLE = {"raster": 90, "trace": 120}


def render_memory(scene: Scene, backend: str = "raster", triangles: int = 0,
                  points: bool = False) -> int:
    """Estimated bytes a render of ``scene`` allocates beyond the scene arrays (the model
    above): ``pixels * per_pixel + samples * per_sample + triangles * per_triangle``."""
    r = scene.render
    pixels = int(r.width) * int(r.height)
    if backend == "trace":
        return pixels * _PER_PIXEL_TRACE + int(triangles) * _PER_TRIANGLE["trace"]
    per_sample = _PER_SAMPLE + (_PER_SAMPLE_POINTS if points else 0)
    return (pixels * (_PER_PIXEL + per_sample * int(r.ssaa) ** 2)
            + int(triangles) * _PER_TRIANGLE["raster"])


def check_render_memory(scene: Scene, backend: str = "raster", triangles: int = 0,
                        points: bool = False) -> None:
    """Refuse (CgrenderError, exit 2) a render whose estimate (:func:`render_memory`)
    exceeds the memory available (:func:`cgrender.core.memory.available_bytes`), saying
    what would fit: a smaller size at the same aspect, or a lower ssaa."""
    import math

    from .core.memory import available_bytes, fmt_bytes
    from .errors import CgrenderError

    need = render_memory(scene, backend, triangles, points)
    avail = available_bytes()
    if avail is None or need <= avail:
        return
    r = scene.render
    budget = 0.9 * avail - int(triangles) * _PER_TRIANGLE.get(backend, 0)
    per_px = need / max(r.width * r.height, 1) - (
        int(triangles) * _PER_TRIANGLE.get(backend, 0) / max(r.width * r.height, 1))
    hints = []
    if budget > 0:
        f = math.sqrt(budget / (per_px * r.width * r.height))
        w, h = int(r.width * f), int(r.height * f)
        if w >= 1 and h >= 1:
            hints.append(f"at most {w}x{h} fits" + (f" at ssaa {r.ssaa}" if backend == "raster"
                                                   and r.ssaa > 1 else ""))
        if backend == "raster" and r.ssaa > 1:
            per_sample = _PER_SAMPLE + (_PER_SAMPLE_POINTS if points else 0)
            s = int(math.sqrt(max(budget / (r.width * r.height) - _PER_PIXEL, 0) / per_sample))
            if s >= 1:
                hints.append(f"at {r.width}x{r.height} at most ssaa {min(s, r.ssaa - 1)} fits")
    else:
        hints.append("the scene's triangles alone exceed it")
    size = f"{r.width}x{r.height}" + (f", ssaa {r.ssaa}" if backend == "raster" else "")
    raise CgrenderError(f"this {backend} render ({size}) needs about {fmt_bytes(need)} of "
                        f"memory; {fmt_bytes(avail)} is available: " + "; ".join(hints))


def render(scene: Scene, backend: str = "raster", aovs=(), progress=None,
           stats: dict | None = None, arrays=None, rows=None, samples=None) -> Film:
    """Render ``scene`` with ``backend`` and return the film (nothing is written).

    aovs: subset of ("depth", "normal", "albedo", "overdraw"; overdraw: raster only);
    progress: optional callable(done, total).
    arrays: the scene's arrays when already built (``build_arrays(scene)``; a distributed
    worker builds them once per scene); rows: ``(y0, y1)``, trace only: render just that
    band of rows into a film of its height (see ``render_trace``); samples: ``(s0, s1)``,
    trace only: just those samples of each pixel's spp (a motion-blur pass).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    if rows is not None and backend != "trace":
        raise ValueError("only the trace backend renders bands of rows")
    if backend != "raster" and "overdraw" in aovs:
        from .errors import CgrenderError
        raise CgrenderError("the overdraw AOV (fragments per pixel) is rendered by the "
                            "raster backend only")
    if rows is None:            # a band of rows (a distributed tile) is checked whole
        check_render_memory(scene, backend)               # before building the arrays
    if arrays is None:
        arrays = build_arrays(scene)
    if rows is None:
        check_render_memory(scene, backend, arrays.mesh.indices.shape[0],
                            bool(arrays.points.radius.size))
    settings = scene.render
    # the kernels load on first use, so `cgrender info` never pays for them
    film = _render_arrays(arrays, settings, backend, aovs, progress, stats, rows, samples)
    jit.mark_warm(backend)
    return film


def kernels_cached(backend: str) -> bool:
    """Whether a render with ``backend`` has run (or ``cgrender warmup`` has) with this
    build of the package on this CPU, so its kernels load from the cache."""
    return jit.is_warm(backend)


def _render_arrays(arrays, settings, backend, aovs, progress, stats, rows, samples):
    if backend == "trace":
        from .backends.trace.render import render_trace
        if settings.shading == "gouraud":
            warnings.warn("the ray tracer has no Gouraud shading (colours at vertices); "
                          "tracing with Phong shading (interpolated normals)", stacklevel=3)
        return render_trace(arrays, spp=settings.spp, mode=settings.mode,
                            max_depth=settings.max_depth, min_weight=settings.min_weight,
                            accel=settings.accel, shadows=settings.shadows,
                            shading=settings.shading, seed=settings.seed, aovs=aovs,
                            progress=progress, stats=stats, rows=rows, samples=samples)
    from .backends.raster.pipeline import render_raster
    return render_raster(arrays, shading=settings.shading, ssaa=settings.ssaa,
                         visibility=settings.visibility, cull=settings.cull, aovs=aovs,
                         progress=progress, stats=stats)


def animate(scene_path, output, frames: str | None = None, *, backend: str = "raster",
            shutter: float = 0.0, aovs=(), bit_depth: int = 8, resume: bool = False,
            video=None, progress=None, render_one=None, **overrides):
    """Render frames of an animated scene to the %d pattern ``output`` (and a video).

    frames: ``"A:B[:step]"`` (None: the scene's range); overrides: load_scene keywords
    (width, height, spp, seed, ...).  See :mod:`cgrender.animate` for time, motion blur,
    IK warm starts and resume.  Returns an :class:`cgrender.animate.AnimateResult`.
    render_one: replaces ``animate.render_frame`` (``cgrender.distributed`` renders the
    frames on a Dask cluster through it).
    """
    from . import animate as anim

    fr = anim.parse_frames(frames) if frames is not None else None
    opts = anim.AnimateOptions(backend=backend, shutter=float(shutter), aovs=tuple(aovs),
                               bit_depth=int(bit_depth), overrides=overrides)
    return anim.animate(scene_path, output, fr, opts, resume=resume, video=video,
                        progress=progress, render_one=render_one)


def output_path(scene: Scene) -> Path:
    """Where a render of ``scene`` goes: render.output (or the -o override), else
    ``<scene name>.png`` in the current directory.

    The path is validated before any work (suffix, name length, a writable folder, not a
    folder itself: :func:`cgrender.core.atomic.check_output`); a bad one raises
    CgrenderError."""
    from .core.atomic import check_output
    from .film.image_io import SUPPORTED_SUFFIXES

    if scene.render.output is not None:
        path = Path(scene.render.output)
    else:
        path = Path.cwd() / (Path(scene.path).stem + ".png")
    return check_output(path, SUPPORTED_SUFFIXES, "output")


def render_to_file(scene: Scene, backend: str = "raster", aovs=(), bit_depth: int = 8,
                   progress=None) -> Path:
    """Render and save atomically (format from the suffix); returns the path written."""
    path = output_path(scene)
    film = render(scene, backend=backend, aovs=aovs, progress=progress)
    film.save(path, bit_depth=bit_depth)
    return path


def _gltf_info(obj) -> dict:
    """``clips`` [(name, duration s)], the clip ``playing`` and ``blend_shapes`` {name:
    weight} of a glTF mesh object (issue 14); {} for other objects."""
    path = getattr(obj, "path", None)
    if path is None or hasattr(obj, "skeleton") or Path(path).suffix.lower() not in (".gltf", ".glb"):
        return {}
    from .animation import gltf_animation
    from .errors import CgrenderError

    try:
        clips = [(name, dur) for name, dur, _ in gltf_animation.describe(path)]
    except CgrenderError:           # a static file this reader does not handle (trimesh does)
        return {}
    out = {"clips": clips}
    pb = getattr(obj, "animation", None)
    if pb is not None and pb.clip is not None:
        out["playing"] = (pb.clip, pb.wrap)
    if getattr(obj, "blend_shapes", ()):
        out["blend_shapes"] = {b.name: b.weight for b in obj.blend_shapes}
    return out


def scene_info(scene: Scene, arrays=None) -> dict:
    """Objects, triangle counts, lights, bounding box and a memory estimate of a render.

    arrays: the scene's arrays when already built (``build_arrays(scene)``)."""
    import numpy as np

    if arrays is None:
        arrays = build_arrays(scene)
    mesh = arrays.mesh
    objects = []
    counts = np.bincount(mesh.object_id, minlength=len(scene.objects))
    for i, obj in enumerate(scene.objects):
        kind = getattr(obj, "primitive", None) or str(getattr(obj, "path", None) or "")
        if hasattr(obj, "segments") and hasattr(obj, "tolerance"):      # a Bezier curve
            kind = f"curve, {len(obj.segments)} segment(s)"
        elif hasattr(obj, "grids"):                                     # Bezier patches
            kind = str(obj.path) if obj.path is not None else f"{len(obj.grids)} inline patch(es)"
        elif hasattr(obj, "joints"):                                    # a skeleton
            kind = (f"skeleton, {obj.motion}" if obj.motion
                    else f"skeleton, {len(obj.joints)} joints")
        elif hasattr(obj, "skeleton"):                                  # a skinned mesh
            kind = f"{obj.method} skin of {obj.path or obj.primitive}"
        elif hasattr(obj, "tree"):                                      # an implicit surface
            kind = f"implicit {type(obj.tree).__name__.lower()}, marching cubes {obj.resolution}"
        elif hasattr(obj, "count") and hasattr(obj, "radius"):          # point cloud
            kind = (f"points {obj.path}" if obj.path is not None
                    else f"points: {obj.count} sampled from {obj.mesh}")
        if getattr(obj, "subdivide", None) is not None:
            kind += f", {obj.subdivide.scheme} x {obj.subdivide.levels}"
        objects.append({"name": obj.name or f"objects[{i}]", "source": kind,
                        "material": obj.material.name, "triangles": int(counts[i])})
        objects[-1].update(_gltf_info(obj))
        if hasattr(obj, "materials_override") and getattr(obj, "subdivide", None) is None:
            from .scene.file_materials import describe  # issue 13: file materials
            rows = describe(obj)
            if rows:
                objects[-1]["file_materials"] = rows
                if not obj.material_given:
                    objects[-1]["material"] = "from the file"
        if hasattr(obj, "segments") and hasattr(obj, "tolerance"):
            from .geometry.bezier import chain_continuity
            objects[-1]["joints"] = [
                {"joint": j.index, "between": (j.index, j.index + 1), "continuity": j.continuity,
                 "position": j.position.tolist(), "gap": j.gap,
                 "angle_degrees": float(np.degrees(j.angle))}
                for j in chain_continuity(obj.segments, obj.tolerance)]
    lo = mesh.positions.min(axis=0)
    hi = mesh.positions.max(axis=0)
    scene_bytes = sum(a.nbytes for a in mesh)
    tris = int(mesh.indices.shape[0])
    render_bytes = render_memory(scene, "raster", tris, bool(arrays.points.radius.size))
    import resource
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024     # Linux: KiB
    return {"objects": objects, "triangles": int(mesh.indices.shape[0]),
            "vertices": int(mesh.positions.shape[0]), "lights": [l.type for l in scene.lights],
            "bbox": (lo.tolist(), hi.tolist()), "scene_bytes": int(scene_bytes),
            "render_bytes": int(render_bytes),
            "render_bytes_trace": int(render_memory(scene, "trace", tris)),
            "peak_bytes": int(peak)}


def accel_info(scene: Scene, kind: str | None = None, arrays=None) -> dict:
    """Build the ray tracer's acceleration structure ``kind`` (None: the scene's
    ``render.accel``) and describe it: build time, nodes, depth, leaf sizes, SAH cost,
    memory (keys and formulas: :mod:`cgrender.accel.stats`).

    The structure is built over the triangles ``cgrender trace`` intersects (the mesh
    minus analytic spheres and sphere-traced implicits).  ``build_seconds`` is the wall
    clock of ``build_accel`` alone: a build over one triangle first loads (or compiles)
    its kernels.  arrays: the scene's arrays when already built.
    """
    import time

    import numpy as np

    from .accel import build_accel
    from .accel.stats import accel_stats
    from .backends.trace.render import traceable_triangles
    from .errors import CgrenderError
    from .scene.schema import ACCEL_KINDS

    kind = scene.render.accel if kind is None else kind
    if kind not in ACCEL_KINDS:
        raise CgrenderError(f"accel: expected one of {', '.join(ACCEL_KINDS)}, got {kind!r}")
    if arrays is None:
        arrays = build_arrays(scene)
    indices, _ = traceable_triangles(arrays)
    positions = arrays.mesh.positions
    build_accel(np.eye(3, dtype=np.float32), np.array([[0, 1, 2]], np.int32), kind)
    t0 = time.perf_counter()
    accel = build_accel(positions, indices, kind)
    seconds = time.perf_counter() - t0
    return accel_stats(accel, seconds, kind, triangles=int(indices.shape[0]))


def subdivide_file(source, target, scheme: str = "loop", levels: int = 1) -> dict:
    """Subdivide the mesh file ``source`` and write ``target`` (.obj or .ply, atomically).

    OBJ input keeps its polygons and vertex sharing; other formats are welded (see
    :mod:`cgrender.geometry.subdivision`).  Loop writes triangles, Catmull-Clark quads
    (levels 0: the control mesh as read, Loop's fan-triangulated); texture coordinates
    are carried through (face-varying, linearly refined).  Returns counts:
    ``{"vertices_in", "faces_in", "vertices", "faces", "face_sizes", "warnings"}``.
    Raises CgrenderError (MeshError) for a bad scheme, level, format or mesh.
    """
    import numpy as np

    from .errors import MeshError
    from .geometry import polygon_io
    from .geometry import subdivision as sd

    if scheme not in sd.SCHEMES:
        raise MeshError(f"unknown subdivision scheme {scheme!r}; "
                        f"choose from {', '.join(sd.SCHEMES)}")
    if isinstance(levels, bool) or not isinstance(levels, int) or not 0 <= levels <= sd.MAX_LEVELS:
        raise MeshError(f"--levels: expected an integer in [0, {sd.MAX_LEVELS}], got {levels!r}")
    if Path(target).suffix.lower() not in polygon_io.WRITE_SUFFIXES:
        raise MeshError(f"cannot write {target}: the output must be "
                        f"{' or '.join(polygon_io.WRITE_SUFFIXES)}")
    from .core.atomic import check_output
    check_output(target, polygon_io.WRITE_SUFFIXES, "target")
    try:
        mesh = sd.read_control_mesh(source)
        out = sd.subdivide_mesh(mesh, scheme, levels)
    except MeshError as e:
        if e.message.startswith("mesh file "):
            raise
        raise MeshError(f"mesh file {Path(source).resolve()}: {e.message}") from None
    if out.tags is not None and Path(target).suffix.lower() == ".ply":
        out = out._replace(warnings=out.warnings + [
            "the input's subdivision tags are not written to PLY (write OBJ to keep them)"])
    polygon_io.write_mesh(target, out.positions, out.polygons, out.uvs, out.uv_polygons,
                          comment=f"cgrender subdivide --scheme {scheme} --levels {levels} "
                                  f"{Path(source).name}", tags=out.tags)
    sizes = out.polygons.sizes
    return {"vertices_in": len(mesh.positions), "faces_in": mesh.polygons.n_faces,
            "vertices": len(out.positions), "faces": out.polygons.n_faces,
            "face_sizes": {int(k): int(c) for k, c in zip(*np.unique(sizes, return_counts=True))},
            "warnings": list(out.warnings)}
