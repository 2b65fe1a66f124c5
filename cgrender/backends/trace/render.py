"""The ray tracer driver: scene arrays -> acceleration structure -> rows of pixels -> film.

1. drop the triangles of spheres that are intersected analytically (arrays.Spheres);
2. build the acceleration structure over the remaining triangles (accel/);
3. for each batch of pixel rows, a parallel kernel traces every sample of every pixel
   (rays.py for camera rays and sampling, whitted.py for the integrators) and resolves
   them into the film: colour and albedo box-filtered, Z and N from the front-most sample
   (the rasterizer's rule).  Z is camera-space depth, t (d . forward).
"""
from __future__ import annotations

import math
import time

import numba
import numpy as np
from numba import njit, prange

from ...accel import build_accel, new_scratch
from ...core.constants import SELF_INTERSECTION_REL
from ...film.film import Film, store_pixel
from ...scene.arrays import SceneArrays
from .rays import camera_ray, sample_position
from .whitted import MODES, N_COUNTS, RAYS, TERMINATION, trace_sample

ROW_BATCH = 16


@njit(cache=True, parallel=True)
def trace_rows(y_first, y_last, width, height, spp, seed, projection, eye, right, up,
               forward, tan_half, aspect, half_height, near, far, mode, max_depth,
               min_weight, shadows, flat, eps, accel, positions, normals, indices,
               tri_material, sph_center, sph_radius, sph_material, mats, lights,
               background, rgb, z_out, n_out, albedo_out, counts):
    """Trace rows y_first..y_last-1 (each row independent: any thread count, same image)."""
    inv = 1.0 / spp
    kd = mats[1]
    for y in prange(y_first, y_last):
        vis = np.ones((lights[0].shape[0], 3))
        stack = np.empty((2 * max_depth + 4, 10))
        row_counts = np.zeros(N_COUNTS, np.int64)
        scratch = new_scratch(accel)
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
            for s in range(spp):
                px, py = sample_position(x, y, s, spp, seed, width)
                ox, oy, oz, dx, dy, dz, t0, t1 = camera_ray(
                    projection, eye, right, up, forward, tan_half, aspect, half_height,
                    near, far, width, height, px, py)
                r, g, b, t, nx, ny, nz, m = trace_sample(
                    ox, oy, oz, dx, dy, dz, t0, t1, mode, max_depth, min_weight, shadows,
                    flat, eps, accel, positions, normals, indices, tri_material,
                    sph_center, sph_radius, sph_material, mats, lights, background, vis,
                    stack, row_counts, scratch)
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
            store_pixel(y, x, inv, ar, ag, ab, alr, alg, alb, zmin, bnx, bny, bnz,
                        rgb, z_out, n_out, albedo_out)
        for k in range(N_COUNTS):
            counts[y, k] = row_counts[k]


def traceable_triangles(arrays: SceneArrays):
    """Mesh triangles minus those of analytically traced spheres: (indices, material)."""
    mesh = arrays.mesh
    if arrays.spheres.object_id.size == 0:
        return mesh.indices, mesh.material_id
    keep = ~np.isin(mesh.object_id, arrays.spheres.object_id)
    return (np.ascontiguousarray(mesh.indices[keep]),
            np.ascontiguousarray(mesh.material_id[keep]))


def scene_scale(arrays: SceneArrays) -> float:
    """Size of the scene: the diagonal of the bounds of all geometry (at least 1e-3)."""
    p = arrays.mesh.positions
    lo = p.min(axis=0).astype(np.float64)
    hi = p.max(axis=0).astype(np.float64)
    sp = arrays.spheres
    if sp.radius.size:
        lo = np.minimum(lo, (sp.center - sp.radius[:, None]).min(axis=0))
        hi = np.maximum(hi, (sp.center + sp.radius[:, None]).max(axis=0))
    return max(float(np.linalg.norm(hi - lo)), 1e-3)


def render_trace(arrays: SceneArrays, *, spp: int = 1, mode: str = "whitted",
                 max_depth: int = 8, min_weight: float = 1e-3, accel: str = "bvh",
                 shadows: bool = True, shading: str = "phong", seed: int = 0, aovs=(),
                 progress=None, stats: dict | None = None) -> Film:
    """Ray trace ``arrays`` into a new :class:`Film`.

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
    film = Film(width, height, aovs)
    z_out = np.empty((height, width), np.float32)
    n_out = np.empty((height, width, 3), np.float32)
    albedo_out = np.empty((height, width, 3), np.float32)
    counts = np.zeros((height, N_COUNTS), np.int64)
    eps = SELF_INTERSECTION_REL * scene_scale(arrays)
    sp = arrays.spheres
    n_batches = (height + ROW_BATCH - 1) // ROW_BATCH
    with numba.parallel_chunksize(1):
        for bi in range(n_batches):
            y0 = bi * ROW_BATCH
            y1 = min(height, y0 + ROW_BATCH)
            trace_rows(y0, y1, width, height, int(spp), int(seed), int(cam.projection),
                       cam.position, cam.right, cam.up, cam.forward,
                       math.tan(cam.fov_y / 2.0), width / height, cam.ortho_height / 2.0,
                       cam.near, cam.far, MODES[mode], int(max_depth), float(min_weight),
                       bool(shadows), shading == "flat", eps, structure, mesh.positions,
                       mesh.normals, indices, tri_material, sp.center, sp.radius,
                       sp.material_id, arrays.materials, arrays.lights,
                       arrays.background.astype(np.float64), film.rgb, z_out, n_out,
                       albedo_out, counts)
            if progress is not None:
                progress(bi + 1, n_batches)
    film.set_aovs(z_out, n_out, albedo_out)
    if stats is not None:
        t_end = time.perf_counter()
        stats.update(build=t_built - t_start, trace=t_end - t_built,
                     triangles=int(indices.shape[0]), spheres=int(sp.radius.size),
                     rays_primary=width * height * int(spp),
                     rays=int(counts[:, RAYS].sum()),
                     termination=dict(zip(TERMINATION, counts.sum(axis=0).tolist())))
    return film
