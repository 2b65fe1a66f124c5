"""Render a loaded scene: the memory check, building the arrays and the backend call.

The entry point below :mod:`cgrender.api` (which re-exports it): modules that render
scenes themselves, such as :mod:`cgrender.animate`, call it here, so that the API module
is only imported by its users and never by what it wraps.
"""
from __future__ import annotations

import warnings

from .core import jit
from .film.film import Film
from .scene.build import build_arrays
from .scene.schema import Scene

__all__ = ["BACKENDS", "render", "render_memory", "check_render_memory", "kernel_set",
           "kernels_cached"]

BACKENDS = ("raster", "trace")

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

    aovs: subset of ("depth", "normal", "albedo", "cost", "overdraw"; cost: trace only,
    overdraw: raster only); progress: optional callable(done, total).
    arrays: the scene's arrays when already built (``build_arrays(scene)``; a distributed
    worker builds them once per scene); rows: ``(y0, y1)``, trace only: render just that
    band of rows into a film of its height (see ``render_trace``); samples: ``(s0, s1)``,
    trace only: just those samples of each pixel's spp (a motion-blur pass).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    if rows is not None and backend != "trace":
        raise ValueError("only the trace backend renders bands of rows")
    from .film.film import RASTER_ONLY_AOVS, TRACE_ONLY_AOVS
    for other, only_here in (("raster", TRACE_ONLY_AOVS), ("trace", RASTER_ONLY_AOVS)):
        if backend != other:
            continue
        only = [a for a in aovs if a in only_here]
        if only:
            from .errors import CgrenderError
            raise CgrenderError(f"the {only[0]} AOV is rendered by the "
                                f"{'trace' if other == 'raster' else 'raster'} backend only")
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
    jit.mark_warm(kernel_set(scene, backend))
    return film


def kernel_set(scene: Scene | None, backend: str) -> str:
    """The name of the kernels a render of ``scene`` compiles: the backend's, or for a
    raster render shaded in batches (backends/raster/pipeline.fragment_kernel: Phong at
    one sample per pixel, at least BATCH_MIN_PIXELS pixels) "raster-batched", whose
    fragment kernel is another one.  ``scene`` None: the backend's."""
    if scene is None or backend != "raster":
        return backend
    from .backends.raster.pipeline import fragment_kernel, shade_rows_batched

    r = scene.render
    kernel = fragment_kernel(r.width, r.height, r.ssaa, r.shading)
    return "raster-batched" if kernel is shade_rows_batched else backend


def kernels_cached(backend: str, scene: Scene | None = None) -> bool:
    """Whether a render with ``backend`` (of ``scene``: :func:`kernel_set`) has run, or
    ``cgrender warmup`` has, with this build of the package on this CPU, so its kernels
    load from the cache."""
    return jit.is_warm(kernel_set(scene, backend))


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
