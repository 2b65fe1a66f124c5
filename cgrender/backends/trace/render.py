"""The ray tracer driver: scene arrays -> acceleration structure -> rows of pixels -> film.

1. drop the triangles of spheres that are intersected analytically (arrays.Spheres);
2. build the acceleration structure over the remaining triangles (accel/);
3. bands of ROW_BATCH pixel rows are traced by a kernel that releases the GIL, on a pool
   of ``numba.get_num_threads()`` Python threads taking the next band as they finish
   (rays.py for camera rays and sampling, whitted.py for the integrators), and resolved
   into the film: colour and albedo box-filtered, Z and N from the front-most sample
   (the rasterizer's rule).  Z is camera-space depth, t (d . forward).

Why threads and not ``prange``: rows are independent, so nothing needs Numba's parallel
lowering, which on this kernel's hundred-odd bundled arrays took 18 s of the first
(uncached) compile; the pool also balances bands dynamically.  Every row is computed the
same way whatever thread runs it, so the image does not depend on the thread count.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ...accel import brute_closest_hit, empty_accel, scratch
from ...accel.kdtree import kd_closest_hit
from ...accel.refit import cached_accel
from ...core import precompile
from ...core.constants import SELF_INTERSECTION_REL
from ...core.jit import band_hot
from ...core.parallel import run_ranges, split
from ...film.film import Film, film_buffers, store_pixel
from ...scene.arrays import (
    LIGHT_AREA,
    PROJ_ORTHOGRAPHIC,
    Lights,
    Mesh,
    SceneArrays,
    complete_materials,
    complete_textures,
    make_view,
)
from ...textures.surface import frame_textures, traced_triangle_surface
from .contract import Optics, TraceScene, TraceSettings, TraceWork
from .cost import trace_cost
from .rays import camera_ray, place_area_lights, sample_position
from .shapes import make_shapes, new_shape_scratch
from .whitted import (
    MODES,
    N_COUNTS,
    RAYS,
    TERMINATION,
    surface,
    trace_sample,
)

ROW_BATCH = 16


@band_hot
def trace_rows(y_first, y_last, view, settings, scene, out, counts, work):
    """Trace rows y_first..y_last-1 on the calling thread, without the GIL (each row
    independent: render_trace runs bands of rows on several threads).

    Only samples settings.s_first..s_last-1 of each pixel are traced (s_last < 0: up to
    spp), still weighted 1/spp, so passes over disjoint sample ranges sum to the full
    render.  Row y is stored at index ``y - settings.row0`` of ``out`` (FilmBuffers) and
    of ``counts`` ((rows, N_COUNTS) int64), so a band of rows (a tile) can be rendered
    into buffers of its own height; pixel y keeps its seed and camera ray.  ``work``
    (:func:`new_work`) is the band's own scratch.

    Before each camera sample, ``work.lights.position`` is set to the light positions
    the sample sees: the point lights' and, for area lights, the sample's point of the
    rectangle (rays.light_sample), used by its whole ray tree.

    One compiled function for the band and its rows, without reference counting
    (``band_hot``): it allocates nothing (the caller passes the scratch), so Numba does
    not incref and decref every array of the scene bundles (over a hundred) around each
    per-sample call, atomic operations on counters both threads share, and LLVM
    optimises the per-sample call tree once, not again in a caller.
    """
    lpos = work.lights.position
    width = view.width
    forward = view.forward
    spp = settings.spp
    seed = settings.seed
    s_first = settings.s_first
    s_last = spp if settings.s_last < 0 else settings.s_last
    inv = 1.0 / spp
    for y in range(y_first, y_last):
        work.counts[:] = 0
        for x in range(width):
            ar = 0.0
            ag = 0.0
            ab = 0.0
            alr = 0.0
            alg = 0.0
            alb = 0.0
            zmin = math.inf
            bnx = 0.0
            bny = 0.0
            bnz = 0.0
            for s in range(s_first, s_last):
                px, py = sample_position(x, y, s, spp, seed, width)
                place_area_lights(scene.area_lights, lpos, x, y, s, spp, seed, width)
                ox, oy, oz, dx, dy, dz, t0, t1 = camera_ray(view, px, py)
                r, g, b, t, nx, ny, nz, m, kr, kg, kb = trace_sample(
                    ox, oy, oz, dx, dy, dz, t0, t1, settings, scene, work)
                ar += r
                ag += g
                ab += b
                alr += kr
                alg += kg
                alb += kb
                if m != -1:     # a surface, or an area light (whitted.AOV_EMITTER): Z and N
                    z = t * (dx * forward[0] + dy * forward[1] + dz * forward[2])
                    if z < zmin:
                        zmin = z
                        bnx = nx
                        bny = ny
                        bnz = nz
            store_pixel(out, y - settings.row0, x, inv, ar, ag, ab, alr, alg, alb, zmin,
                        bnx, bny, bnz)
        for k in range(N_COUNTS):
            counts[y - settings.row0, k] = work.counts[k]


def area_lights_or_none(lights: Lights) -> Lights | None:
    """TraceScene.area_lights: ``lights`` when one of them is an area light, else None."""
    return lights if bool(np.any(lights.kind == LIGHT_AREA)) else None


def optics_or_none(materials, mode: int) -> Optics | None:
    """TraceScene.optics: the materials' Optics when a hit may spawn a Whitted child ray,
    else None.  whitted_children spawns none on a material with no transmission > 0 and
    no reflectance > 0 (NaN counts as neither, as there), nor in ray casting."""
    if mode != MODES["whitted"]:
        return None
    if not (np.any(materials.transmission > 0.0) or not np.all(materials.reflectance <= 0.0)):
        return None
    return Optics(materials.reflectance, materials.transmission, materials.ior)


def new_work(view, settings, scene, out=None, counts=None) -> TraceWork:
    """A new scratch for one band of :func:`trace_rows` (its arguments but the rows and
    the scratch): the light positions start as the scene's (point lights keep them)."""
    lights = scene.lights
    return TraceWork(Lights(lights.kind, lights.position.copy(), lights.direction,
                            lights.intensity, lights.u, lights.v),
                     np.ones((lights.kind.shape[0], 3)),
                     np.empty((2 * settings.max_depth + 4, 11)), np.zeros(N_COUNTS, np.int64),
                     scratch(scene.accel), new_shape_scratch(scene.shapes))


def traceable_triangles(arrays: SceneArrays):
    """Mesh triangles minus those of analytically traced spheres and of sphere-traced
    implicit surfaces (their marching-cubes meshes): (indices, material)."""
    mesh = traced_mesh(arrays)
    return mesh.indices, mesh.material_id


def traced_mesh(arrays: SceneArrays) -> Mesh:
    """The scene's Mesh with only the triangles the tracer intersects: those of
    analytically traced spheres and of sphere-traced implicit surfaces (their
    marching-cubes meshes) dropped."""
    mesh = arrays.mesh
    drop = np.concatenate([arrays.spheres.object_id, arrays.implicits.object_id])
    if drop.size == 0:
        return mesh
    keep = ~np.isin(mesh.object_id, drop)
    return mesh._replace(indices=np.ascontiguousarray(mesh.indices[keep]),
                         material_id=np.ascontiguousarray(mesh.material_id[keep]),
                         object_id=np.ascontiguousarray(mesh.object_id[keep]))


def scene_scale(arrays: SceneArrays) -> float:
    """Size of the scene: the diagonal of the bounds of all geometry (at least 1e-3)."""
    p = arrays.mesh.positions
    lo = p.min(axis=0).astype(np.float64) if p.size else np.full(3, np.inf)
    hi = p.max(axis=0).astype(np.float64) if p.size else np.full(3, -np.inf)
    im, pt = arrays.implicits, arrays.points
    if im.lo.size:
        lo = np.minimum(lo, np.where(np.isfinite(im.lo), im.lo, np.inf).min(axis=0))
        hi = np.maximum(hi, np.where(np.isfinite(im.hi), im.hi, -np.inf).max(axis=0))
    if pt.radius.size:
        lo = np.minimum(lo, (pt.center - pt.radius[:, None]).min(axis=0))
        hi = np.maximum(hi, (pt.center + pt.radius[:, None]).max(axis=0))
    if not np.all(np.isfinite(lo) & np.isfinite(hi)):
        lo = hi = np.zeros(3)
    sp = arrays.spheres
    if sp.radius.size:
        lo = np.minimum(lo, (sp.center - sp.radius[:, None]).min(axis=0))
        hi = np.maximum(hi, (sp.center + sp.radius[:, None]).max(axis=0))
    return max(float(np.linalg.norm(hi - lo)), 1e-3)


def render_trace(arrays: SceneArrays, *, spp: int = 1, mode: str = "whitted",
                 max_depth: int = 8, min_weight: float = 1e-3, accel: str = "bvh",
                 shadows: bool = True, shading: str = "phong", seed: int = 0, aovs=(),
                 progress=None, stats: dict | None = None, rows=None,
                 samples=None) -> Film:
    """Ray trace ``arrays`` into a new :class:`Film`.

    samples: optional ``(s0, s1)``, trace only samples s0..s1-1 of the spp of every pixel
    (each keeps its stratum and jitter, weighted 1/spp): colour and albedo of passes over
    disjoint ranges add up to the full render, Z and N come from the pass whose front-most
    sample is nearest.  Motion blur renders each shutter time's scene with its own samples.

    rows: optional ``(y0, y1)``, a band of image rows (a tile for distributed rendering):
    the film returned is ``width x (y1 - y0)`` and holds rows y0..y1-1 of the image,
    bit-identical to the same rows of a whole-frame render (every pixel is seeded by
    its own (x, y), and rows are independent); :meth:`Film.paste` puts it back.

    mode: cast | whitted; shading: phong (interpolated vertex normals) or flat (face
    normals; gouraud is traced as phong); stats receives stage times, the number of
    triangles and spheres, the termination counts per rule and the number of rays
    intersected (camera rays, reflected and refracted rays, one per shadow test; a
    shadow ray through transmissive surfaces counts once).
    """
    if mode not in MODES:
        raise ValueError(f"unknown trace mode {mode!r}")
    t_start = time.perf_counter()
    cam = arrays.camera
    traced = traced_mesh(arrays)

    width, height = cam.width, cam.height
    band0, band1 = (0, height) if rows is None else (int(rows[0]), int(rows[1]))
    if not 0 <= band0 < band1 <= height:
        raise ValueError(f"rows {rows!r} outside the image's 0..{height}")
    band = band1 - band0
    s_first, s_last = (0, -1) if samples is None else (int(samples[0]), int(samples[1]))
    if samples is not None and not 0 <= s_first < s_last <= spp:
        raise ValueError(f"samples {samples!r} outside 0..{spp}")
    film = Film(width, band, aovs)
    out = film_buffers(film)
    counts = np.zeros((band, N_COUNTS), np.int64)
    scale = scene_scale(arrays)
    # texture footprint: a ray cone one sample wide (pixel / sqrt(spp)) at distance 1
    # (perspective) or at the eye (orthographic); see whitted.trace_sample
    view = make_view(cam)
    if view.projection == PROJ_ORTHOGRAPHIC:
        cone0, spread = 2.0 * view.half_height / height / math.sqrt(spp), 0.0
    else:
        cone0, spread = 0.0, 2.0 * view.tan_half / height / math.sqrt(spp)
    settings = TraceSettings(mode=MODES[mode], max_depth=int(max_depth),
                             min_weight=float(min_weight), shadows=bool(shadows),
                             flat=shading == "flat", eps=float(SELF_INTERSECTION_REL * scale),
                             spp=int(spp), seed=int(seed), s_first=s_first, s_last=s_last,
                             row0=band0, cone0=float(cone0), spread=float(spread))
    textures = complete_textures(arrays.textures, arrays.materials.kd.shape[0])
    materials = complete_materials(arrays.materials)
    scene = TraceScene(
        accel=empty_accel(), mesh=traced, spheres=arrays.spheres,
        materials=materials, lights=arrays.lights,
        textures=textures, frame_textures=frame_textures(textures),
        shapes=make_shapes(arrays.implicits, arrays.points, scale),
        background=np.ascontiguousarray(arrays.background, np.float64),
        area_lights=area_lights_or_none(arrays.lights),
        optics=optics_or_none(materials, settings.mode))
    # fewer rows per band when each row is costly (many samples), so the progress bar and
    # its ETA move on a small image with a huge --spp; pixels are seeded by position, so
    # the band size does not change the image
    bands = split(band, max(1, min(ROW_BATCH, (ROW_BATCH * 64) // max(int(spp), 1))), band0)
    if precompile.armed():      # cold cache: trace_rows compiles on the other core, with
        # the empty structure standing in for the real one (same type, accel/__init__.py);
        # this process meanwhile compiles callees the helper would reach later, which it
        # then loads: the KD-tree's and brute force's walks (the helper compiles the BVH
        # walk first), then the hit's surface and the textured surface (after the whole
        # scene intersection).  A small mesh's BVH build compiles nothing
        # (accel/small_bvh.py), so without the walks this process would wait half the
        # time.  (The hit's material and the shadow ray reached earlier left the helper
        # idle, waiting for this process.)
        work = new_work(view, settings, scene)
        acc, sc = scene.accel, work.scratch
        precompile.start(
            [(trace_rows, (0, 0, view, settings, scene, out, counts, work))],
            own=[(kd_closest_hit, (acc.kd_bounds, acc.kd_split, acc.kd_node, acc.kd_prims,
                                   traced.positions, traced.indices, *(0.0,) * 8,
                                   sc.stack_n, sc.stack_t)),
                 (brute_closest_hit, (traced.positions, traced.indices, *(0.0,) * 8)),
                 (surface, (scene, work, settings.flat, 0, 0, *(0.0,) * 9)),
                 (traced_triangle_surface, (
                     scene.textures, scene.frame_textures, traced.uvs, traced.positions,
                     traced.indices, 0, 0.0, 0.0, np.int64(0),
                     scene.materials.kd, scene.materials.ks, scene.materials.ke,
                     scene.materials.shininess.dtype.type(0), *(0.0,) * 13))])
    # the same mesh again reuses its structure, a moved skin refits it (accel/refit.py)
    structure = cached_accel(traced.positions, traced.indices, accel)
    t_built = time.perf_counter()
    scene = scene._replace(accel=structure)
    args = (view, settings, scene, out, counts)
    precompile.wait()
    run_ranges(trace_rows, bands, args, progress, scratch=new_work)
    film.set_aovs(out.z, out.n, out.albedo)
    if "cost" in film.aovs:
        film.aovs["cost"][...] = trace_cost(view, settings, scene, band0, band)
    if stats is not None:
        t_end = time.perf_counter()
        stats.update(build=t_built - t_start, trace=t_end - t_built,
                     triangles=int(traced.indices.shape[0]),
                     spheres=int(arrays.spheres.radius.size),
                     rays_primary=width * band * (int(spp) if samples is None
                                                  else s_last - s_first),
                     rays=int(counts[:, RAYS].sum()),
                     termination=dict(zip(TERMINATION, counts.sum(axis=0).tolist())))
    return film
