"""Point splats: screen-space disks merged into the rasterizer's visibility buffer.

Pass 1, :func:`splat_points` (after triangle rasterisation, before the fragment stage):
every point c with world radius r is projected (clip = P V [c, 1]); its disk has the
radius, in samples::

    r_s = r * P[1, 1] / w * (H_s / 2)        (perspective: w = camera depth; ortho: w = 1)

which is the world radius at the point's depth (P[1, 1] = 1 / tan(fov / 2) or
2 / view height).  A sample whose centre (sx + 0.5, sy + 0.5) lies within r_s of the
projected centre is covered.  Its depth is that of the front of the point's sphere,
``w - r sqrt(1 - rho^2)`` with rho = distance / r_s (so overlapping splats meet like the
tracer's point spheres rather than stacking as flat cards), and the usual Z-buffer test
applies: the sample is taken only if strictly nearer than what is stored (triangles or
earlier points; points go in index order, one thread, so ties are deterministic).  A
taken sample gets ``ids = -1`` (the fragment stage then counts it as background) and
``pid`` = the point index; points with w - r <= near or w + r >= far are skipped, and
so are oriented points (nonzero normal n) seen from behind, n . (eye - c) < 0: a cloud
with normals is one-sided, as in the tracer (accel/points.py), so the far side of an
object does not show through gaps between the near side's splats.

Pass 2, :func:`resolve_splats` (after the fragment stage): for every pixel with splat
samples, each such sample is shaded (shading/shade.py) and replaces the background the
fragment stage counted for it: ``rgb += (colour - background) / n^2``, albedo likewise;
Z and N follow the front-most rule across triangle and splat samples.

Splat normal: the point's normal when the cloud has normals (flipped to face the
viewer), else the normal of the point's sphere at the sample, built in the camera basis:
``rho_x right + rho_y up + sqrt(1 - rho^2) (-forward)`` (an orthographic approximation
of the sphere seen from the point's direction).  The shaded position is the sphere's
front point ``c + r n_sphere``.  Anti-aliasing: the film's supersampling (ssaa).
"""
from __future__ import annotations

import math

import numpy as np
from numba import prange

from ...core.jit import jit, parallel
from ...shading.shade import shade_point
from .fragment import _view_dir


@jit
def splat_points(center, radius, normal, m, view, p11, eye, forward, ortho, ws, hs, near,
                 far, zbuf, ids, pid, off_x, off_y):
    """Pass 1 (see the module docstring).  m : (4, 4) P @ V; view : (4, 4) V; p11 : P[1, 1];
    zbuf, ids, pid : (hs, ws); off_x, off_y : (hs, ws) float32, the sample's offset from
    the splat centre in units of r_s (camera x right, y up), for the sphere normal.
    Returns the number of samples taken."""
    taken = 0
    for k in range(center.shape[0]):
        x = center[k, 0]
        y = center[k, 1]
        z = center[k, 2]
        cx = m[0, 0] * x + m[0, 1] * y + m[0, 2] * z + m[0, 3]
        cy = m[1, 0] * x + m[1, 1] * y + m[1, 2] * z + m[1, 3]
        cw = m[3, 0] * x + m[3, 1] * y + m[3, 2] * z + m[3, 3]
        depth = -(view[2, 0] * x + view[2, 1] * y + view[2, 2] * z + view[2, 3])
        r = radius[k]
        if depth - r <= near or depth + r >= far or not cw > 0.0:
            continue
        if ortho:
            vx = -forward[0]
            vy = -forward[1]
            vz = -forward[2]
        else:
            vx = eye[0] - x
            vy = eye[1] - y
            vz = eye[2] - z
        if normal[k, 0] * vx + normal[k, 1] * vy + normal[k, 2] * vz < 0.0:
            continue       # an oriented point seen from behind (zero normal: two-sided)
        inv_w = 1.0 / cw
        sx = (cx * inv_w + 1.0) * 0.5 * ws
        sy = (1.0 - cy * inv_w) * 0.5 * hs
        rs = r * p11 * inv_w * 0.5 * hs
        if not rs > 0.0:
            continue
        x0 = max(0, int(math.floor(sx - rs - 0.5)))
        x1 = min(ws - 1, int(math.ceil(sx + rs - 0.5)))
        y0 = max(0, int(math.floor(sy - rs - 0.5)))
        y1 = min(hs - 1, int(math.ceil(sy + rs - 0.5)))
        inv_rs = 1.0 / rs
        for j in range(y0, y1 + 1):
            dy = (j + 0.5 - sy) * inv_rs
            for i in range(x0, x1 + 1):
                dx = (i + 0.5 - sx) * inv_rs
                rho2 = dx * dx + dy * dy
                if rho2 > 1.0:
                    continue
                d = depth - r * math.sqrt(1.0 - rho2)
                if d < zbuf[j, i]:
                    zbuf[j, i] = d
                    ids[j, i] = -1
                    pid[j, i] = k
                    off_x[j, i] = dx
                    off_y[j, i] = -dy          # screen y grows downwards, camera y up
                    taken += 1
    return taken


@parallel
def resolve_splats(n, pid, zbuf, off_x, off_y, points, materials, lights, view, background,
                   out):
    """Pass 2 (see the module docstring): fold the splat samples into the resolved film
    ``out`` (FilmBuffers); ``points`` scene.arrays.Points, ``view`` scene.arrays.View."""
    center = points.center
    radius = points.radius
    normal = points.normal
    material_id = points.material_id
    kd = materials.kd
    right = view.right
    up = view.up
    forward = view.forward
    rgb = out.rgb
    z_out = out.z
    n_out = out.n
    albedo_out = out.albedo
    height = rgb.shape[0]
    width = rgb.shape[1]
    inv = 1.0 / (n * n)
    for y in prange(height):
        vis = np.ones((lights.kind.shape[0], 3))
        for x in range(width):
            for j in range(n):
                sy = y * n + j
                for i in range(n):
                    sx = x * n + i
                    k = pid[sy, sx]
                    if k < 0:
                        continue
                    ox = off_x[sy, sx]
                    oy = off_y[sy, sx]
                    oz = math.sqrt(max(0.0, 1.0 - ox * ox - oy * oy))
                    gx = ox * right[0] + oy * up[0] - oz * forward[0]
                    gy = ox * right[1] + oy * up[1] - oz * forward[1]
                    gz = ox * right[2] + oy * up[2] - oz * forward[2]
                    r = radius[k]
                    px = center[k, 0] + r * gx
                    py = center[k, 1] + r * gy
                    pz = center[k, 2] + r * gz
                    vx, vy, vz = _view_dir(view, px, py, pz)
                    nx = normal[k, 0]
                    ny = normal[k, 1]
                    nz = normal[k, 2]
                    if nx == 0.0 and ny == 0.0 and nz == 0.0:
                        nx, ny, nz = gx, gy, gz
                    elif nx * vx + ny * vy + nz * vz < 0.0:
                        nx, ny, nz = -nx, -ny, -nz
                    mat = material_id[k]
                    cr, cg, cb = shade_point(materials, mat, lights, vis, px, py, pz,
                                             nx, ny, nz, vx, vy, vz)
                    rgb[y, x, 0] += np.float32((cr - background[0]) * inv)
                    rgb[y, x, 1] += np.float32((cg - background[1]) * inv)
                    rgb[y, x, 2] += np.float32((cb - background[2]) * inv)
                    if albedo_out.shape[0] != 0:    # empty: not requested
                        albedo_out[y, x, 0] += np.float32(kd[mat, 0] * inv)
                        albedo_out[y, x, 1] += np.float32(kd[mat, 1] * inv)
                        albedo_out[y, x, 2] += np.float32(kd[mat, 2] * inv)
                    d = zbuf[sy, sx]
                    # pipeline.py gives N a Z buffer to compare against
                    if z_out.shape[0] != 0 and d < z_out[y, x]:
                        z_out[y, x] = d
                        if n_out.shape[0] != 0:
                            n_out[y, x, 0] = nx
                            n_out[y, x, 1] = ny
                            n_out[y, x, 2] = nz
