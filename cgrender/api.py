"""The Python API: load -> build -> backend -> film, written out in one place.

>>> import cgrender
>>> scene = cgrender.load_scene("scenes/showcase.yaml", width=320, height=240)
>>> film = cgrender.render(scene, backend="raster", aovs=("depth", "normal"))
>>> film.rgb.shape, film.aovs["Z"].shape
((240, 320, 3), (240, 320))
>>> film.save("out/showcase.exr")
"""
from __future__ import annotations

from pathlib import Path

from .rendering import (  # noqa: F401  (the API's names; render_memory for tests)
    BACKENDS,
    check_render_memory,
    kernel_set,
    kernels_cached,
    render,
    render_memory,
)
from .scene.build import build_arrays
from .scene.loader import load_scene
from .scene.schema import Scene

__all__ = ["BACKENDS", "load_scene", "render", "render_to_file", "animate", "output_path",
           "scene_info", "accel_info"]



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
    weight} of a glTF mesh object; {} for other objects."""
    path = getattr(obj, "path", None)
    if (path is None or hasattr(obj, "skeleton")
            or Path(path).suffix.lower() not in (".gltf", ".glb")):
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
            from .scene.file_materials import describe  # materials read from mesh files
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

    from .accel import SMALL_BVH_MAX, build_accel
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
    build_accel(np.eye(3, dtype=np.float32), np.array([[0, 1, 2]], np.int32), kind,
                compiled=indices.shape[0] > SMALL_BVH_MAX)     # the build that follows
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
