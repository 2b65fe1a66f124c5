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
from concurrent.futures import ThreadPoolExecutor, as_completed

import numba
import numpy as np
from numba import njit

from ...accel import build_accel, new_scratch
from ...core.constants import SELF_INTERSECTION_REL
from ...film.film import Film, store_pixel
from ...scene.arrays import LIGHT_AREA, PROJ_ORTHOGRAPHIC, SceneArrays, no_textures
from .rays import camera_ray, light_sample, sample_position
from .shapes import make_shapes, new_shape_scratch
from .whitted import MODES, N_COUNTS, RAYS, TERMINATION, trace_sample

ROW_BATCH = 16


@njit(cache=True, _nrt=False)
def _trace_row(y, row0, width, spp, s_first, s_last, seed, inv, cone0, spread, projection,
               eye, right, up, forward, tan_half, aspect, half_height, near, far, height,
               mode, max_depth, min_weight, shadows, flat, eps, accel, positions, normals,
               indices, tri_material, sph_center, sph_radius, sph_material, mats, lights,
               tex, uvs, background, rgb, z_out, n_out, albedo_out, counts, vis, stack,
               row_counts, scratch, xg, lpos):
    """Row y of trace_rows, with the row's scratch arrays allocated by the caller.

    ``lpos`` (l, 3) float64 holds the light positions a camera sample sees: a copy of
    the point lights' and, for area lights, the sample's point of the rectangle
    (rays.light_sample), set before each camera sample and used by its whole ray tree.

    Compiled without reference counting (``_nrt=False``): in a loop body that may
    allocate, Numba increfs and decrefs every array of the scene bundles (Accel,
    Textures, Shapes: over a hundred) around each per-sample call, atomic operations
    on counters both threads share, which took an eighth of a Whitted render's time.
    """
    kd = mats[1]
    lkind = lights.kind
    lcen = lights.position
    lu = lights.u
    lv = lights.v
    has_area = False
    for i in range(lkind.shape[0]):
        has_area = has_area or lkind[i] == LIGHT_AREA
    sample_lights = (lkind, lpos, lights.direction, lights.intensity)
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
        for s in range(s_first, spp if s_last < 0 else s_last):
            px, py = sample_position(x, y, s, spp, seed, width)
            if has_area:
                for i in range(lkind.shape[0]):
                    if lkind[i] == LIGHT_AREA:
                        a, b = light_sample(x, y, s, spp, seed, width, i)
                        for c in range(3):
                            lpos[i, c] = (lcen[i, c] + (a - 0.5) * np.float64(lu[i, c])
                                          + (b - 0.5) * np.float64(lv[i, c]))
            ox, oy, oz, dx, dy, dz, t0, t1 = camera_ray(
                projection, eye, right, up, forward, tan_half, aspect, half_height,
                near, far, width, height, px, py)
            r, g, b, t, nx, ny, nz, m = trace_sample(
                ox, oy, oz, dx, dy, dz, t0, t1, mode, max_depth, min_weight, shadows,
                flat, eps, accel, positions, normals, indices, tri_material,
                sph_center, sph_radius, sph_material, mats, sample_lights, tex, uvs, cone0,
                spread, background, vis, stack, row_counts, scratch, xg)
            ar += r
            ag += g
            ab += b
            if m >= 0:
                alr += kd[m, 0]
                alg += kd[m, 1]
                alb += kd[m, 2]
                z = t * (dx * forward[0] + dy * forward[1] + dz * forward[2])
                if z < zmin:
                    zmin = z
                    bnx = nx
                    bny = ny
                    bnz = nz
        store_pixel(y - row0, x, inv, ar, ag, ab, alr, alg, alb, zmin, bnx, bny, bnz,
                    rgb, z_out, n_out, albedo_out)
    for k in range(N_COUNTS):
        counts[y - row0, k] = row_counts[k]


@njit(cache=True, nogil=True)
def trace_rows(y_first, y_last, width, height, spp, seed, projection, eye, right, up,
               forward, tan_half, aspect, half_height, near, far, mode, max_depth,
               min_weight, shadows, flat, eps, accel, positions, normals, indices,
               tri_material, sph_center, sph_radius, sph_material, mats, lights, tex, uvs,
               background, rgb, z_out, n_out, albedo_out, counts, shapes, row0=0,
               s_first=0, s_last=-1):
    """Trace rows y_first..y_last-1 on the calling thread, without the GIL (each row
    independent: render_trace runs bands of rows on several threads).

    Only samples s_first..s_last-1 of each pixel are traced (s_last < 0: up to spp), still
    weighted 1/spp, so passes over disjoint sample ranges sum to the full render.

    Row y is stored at index ``y - row0`` of the outputs, so a band of rows (a tile) can
    be rendered into buffers of its own height; pixel y keeps its seed and camera ray.
    """
    inv = 1.0 / spp
    # texture footprint: a ray cone one sample wide (pixel / sqrt(spp)) at distance 1
    # (perspective) or at the eye (orthographic); see whitted.trace_sample
    if projection == PROJ_ORTHOGRAPHIC:
        cone0 = 2.0 * half_height / height / math.sqrt(spp)
        spread = 0.0
    else:
        cone0 = 0.0
        spread = 2.0 * tan_half / height / math.sqrt(spp)
    vis = np.ones((lights[0].shape[0], 3))
    stack = np.empty((2 * max_depth + 4, 11))
    row_counts = np.zeros(N_COUNTS, np.int64)
    scratch = new_scratch(accel)
    xg = (shapes, new_shape_scratch(shapes))
    lpos = lights.position.astype(np.float64)
    for y in range(y_first, y_last):
        row_counts[:] = 0
        _trace_row(y, row0, width, spp, s_first, s_last, seed, inv, cone0, spread,
                   projection, eye, right, up, forward, tan_half, aspect, half_height, near,
                   far, height, mode, max_depth, min_weight, shadows, flat, eps, accel,
                   positions, normals, indices, tri_material, sph_center, sph_radius,
                   sph_material, mats, lights, tex, uvs, background, rgb, z_out, n_out,
                   albedo_out, counts, vis, stack, row_counts, scratch, xg, lpos)


def traceable_triangles(arrays: SceneArrays):
    """Mesh triangles minus those of analytically traced spheres and of sphere-traced
    implicit surfaces (their marching-cubes meshes): (indices, material)."""
    mesh = arrays.mesh
    drop = np.concatenate([arrays.spheres.object_id, arrays.implicits.object_id])
    if drop.size == 0:
        return mesh.indices, mesh.material_id
    keep = ~np.isin(mesh.object_id, drop)
    return (np.ascontiguousarray(mesh.indices[keep]),
            np.ascontiguousarray(mesh.material_id[keep]))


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
    mesh = arrays.mesh
    indices, tri_material = traceable_triangles(arrays)
    structure = build_accel(mesh.positions, indices, accel)
    t_built = time.perf_counter()

    width, height = cam.width, cam.height
    band0, band1 = (0, height) if rows is None else (int(rows[0]), int(rows[1]))
    if not 0 <= band0 < band1 <= height:
        raise ValueError(f"rows {rows!r} outside the image's 0..{height}")
    band = band1 - band0
    s_first, s_last = (0, -1) if samples is None else (int(samples[0]), int(samples[1]))
    if samples is not None and not 0 <= s_first < s_last <= spp:
        raise ValueError(f"samples {samples!r} outside 0..{spp}")
    film = Film(width, band, aovs)
    z_out = np.empty((band, width), np.float32)
    n_out = np.empty((band, width, 3), np.float32)
    albedo_out = np.empty((band, width, 3), np.float32)
    counts = np.zeros((band, N_COUNTS), np.int64)
    scale = scene_scale(arrays)
    eps = SELF_INTERSECTION_REL * scale
    shapes = make_shapes(arrays.implicits, arrays.points, scale)
    sp = arrays.spheres
    textures = arrays.textures or no_textures(arrays.materials.kd.shape[0])
    # fewer rows per band when each row is costly (many samples), so the progress bar and
    # its ETA move on a small image with a huge --spp; pixels are seeded by position, so
    # the band size does not change the image
    batch = max(1, min(ROW_BATCH, (ROW_BATCH * 64) // max(int(spp), 1)))
    bands = [(y0, min(band1, y0 + batch)) for y0 in range(band0, band1, batch)]
    args = (width, height, int(spp), int(seed), int(cam.projection),
            cam.position, cam.right, cam.up, cam.forward,
            math.tan(cam.fov_y / 2.0), width / height, cam.ortho_height / 2.0,
            cam.near, cam.far, MODES[mode], int(max_depth), float(min_weight),
            bool(shadows), shading == "flat", eps, structure, mesh.positions,
            mesh.normals, indices, tri_material, sp.center, sp.radius,
            sp.material_id, arrays.materials, arrays.lights, textures, mesh.uvs,
            arrays.background.astype(np.float64), film.rgb, z_out, n_out,
            albedo_out, counts, shapes, band0, s_first, s_last)
    threads = min(numba.get_num_threads(), len(bands))
    if threads <= 1:
        for i, (y0, y1) in enumerate(bands):
            trace_rows(y0, y1, *args)
            if progress is not None:
                progress(i + 1, len(bands))
    else:
        with ThreadPoolExecutor(threads, thread_name_prefix="cgrender-trace") as pool:
            futures = [pool.submit(trace_rows, y0, y1, *args) for y0, y1 in bands]
            try:
                for i, f in enumerate(as_completed(futures)):
                    f.result()
                    if progress is not None:
                        progress(i + 1, len(bands))
            except BaseException:
                for f in futures:        # a failed band or Ctrl-C: start no more bands
                    f.cancel()
                raise
    film.set_aovs(z_out, n_out, albedo_out)
    if stats is not None:
        t_end = time.perf_counter()
        stats.update(build=t_built - t_start, trace=t_end - t_built,
                     triangles=int(indices.shape[0]), spheres=int(sp.radius.size),
                     rays_primary=width * band * (int(spp) if samples is None
                                                  else s_last - s_first),
                     rays=int(counts[:, RAYS].sum()),
                     termination=dict(zip(TERMINATION, counts.sum(axis=0).tolist())))
    return film
