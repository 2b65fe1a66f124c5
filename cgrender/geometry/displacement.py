"""Displacement mapping: tessellate a mesh, then move its vertices along their normals.

Unlike bump mapping, the geometry really changes, so silhouettes, the Z buffer and
shadows see the displaced surface.  Steps (run at scene build time, in world space):

1. ``levels`` rounds of uniform midpoint subdivision (:func:`midpoint_subdivide`): every
   triangle splits into four at its edge midpoints; positions, uvs and normals of a new
   vertex are the means of the edge's end points (normals renormalised)::

            c                       c
           / \\                     / \\
          /   \\       ->        m20---m12
         /     \\                / \\   / \\
        a-------b               a---m01---b

   Midpoints are shared by the two triangles of an edge (edges are keyed by their vertex
   indices), so no cracks open.  Midpoint subdivision interpolates the base mesh, so a
   displacement by a constant h moves every vertex exactly h * scale off the base
   surface; Loop subdivision (geometry/loop.py) would also smooth (shrink) it.
2. ``p' = p + scale * h(u, v) * n`` with h the height texture's red channel (linear) at
   the vertex uv and n the interpolated unit vertex normal of step 1.
3. Normals are recomputed from the displaced triangles (area-weighted, normals.py) on
   the mesh welded by position, so vertices split at a uv seam or a pole share one
   normal and the seam does not show in the shading.
"""
from __future__ import annotations

import numpy as np

from .normals import vertex_normals


def midpoint_subdivide(positions, faces, normals, uvs, levels: int):
    """``levels`` rounds of 1-to-4 midpoint subdivision (module docstring).

    positions (n, 3), faces (m, 3) int, normals (n, 3) unit, uvs (n, 2) ->
    (positions, faces (4^levels m, 3) int32, normals, uvs), float64; old vertices first,
    winding kept.
    """
    p = np.asarray(positions, np.float64)
    f = np.asarray(faces, np.int64)
    n = np.asarray(normals, np.float64)
    uv = np.asarray(uvs, np.float64)
    for _ in range(int(levels)):
        m = f.shape[0]
        edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        edges.sort(axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        mid = p.shape[0] + inv.reshape(3, m).T          # columns: m01, m12, m20
        a, b = uniq[:, 0], uniq[:, 1]
        p = np.concatenate([p, 0.5 * (p[a] + p[b])])
        uv = np.concatenate([uv, 0.5 * (uv[a] + uv[b])])
        nm = n[a] + n[b]
        ln = np.linalg.norm(nm, axis=1, keepdims=True)
        nm = np.where(ln > 0.0, nm / np.where(ln > 0.0, ln, 1.0), n[a])
        n = np.concatenate([n, nm])
        v0, v1, v2 = f[:, 0], f[:, 1], f[:, 2]
        m01, m12, m20 = mid[:, 0], mid[:, 1], mid[:, 2]
        f = np.stack([np.stack([v0, m01, m20], 1), np.stack([m01, v1, m12], 1),
                      np.stack([m20, m12, v2], 1), np.stack([m01, m12, m20], 1)],
                     axis=1).reshape(-1, 3)
    return p, np.ascontiguousarray(f, np.int32), n, uv


def welded_normals(positions, faces) -> np.ndarray:
    """Area-weighted vertex normals computed on the mesh welded by exact position."""
    p = np.asarray(positions, np.float64)
    uniq, inv = np.unique(p, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    n = vertex_normals(uniq, inv[np.asarray(faces, np.int64)].astype(np.int32))
    return n[inv]


def displace(positions, faces, normals, uvs, height, scale: float, levels: int):
    """Tessellate ``levels`` times and displace by ``scale * height(uvs)`` along the normals.

    height : callable (k, 2) float64 uvs -> (k,) float64 heights.
    Returns (positions, faces int32, normals (recomputed), uvs), float64.
    """
    p, f, n, uv = midpoint_subdivide(positions, faces, normals, uvs, levels)
    h = np.asarray(height(uv), np.float64).reshape(-1)
    p = p + (float(scale) * h)[:, None] * n
    return p, f, welded_normals(p, f), uv
