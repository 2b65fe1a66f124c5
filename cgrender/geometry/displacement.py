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
   *Adaptive* tessellation (:func:`adaptive_subdivide`, ``tessellate: {edge_pixels: k}``)
   splits only the edges whose projection on the image is longer than k pixels, round
   after round, and stitches every triangle to its neighbours' splits, so distant or
   off-screen parts get few triangles and no cracks open.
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


# ---------------------------------------------------------------- adaptive tessellation


def _unique_edges(f: np.ndarray):
    """Unique edges (E, 2) sorted pairs, and the edge of each triangle side (m, 3):
    column 0 is side (v0, v1), 1 is (v1, v2), 2 is (v2, v0)."""
    m = f.shape[0]
    sides = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    sides.sort(axis=1)
    # one integer key per edge: a 1-d unique is several times faster than axis=0
    n = int(f.max()) + 1 if m else 1
    keys, inv = np.unique(sides[:, 0] * n + sides[:, 1], return_inverse=True)
    uniq = np.stack([keys // n, keys % n], axis=1)
    return uniq, inv.reshape(3, m).T


def edge_pixel_lengths(positions, edges, view_proj, width: int, height: int,
                       w_min: float = 1e-3) -> np.ndarray:
    """Projected length in pixels of each edge (E,) float64 (the dicing test of Reyes).

    ``view_proj`` (4, 4) maps world points to clip space (x, y, z, w); pixel coordinates
    are ((x/w + 1) W / 2, (1 - y/w) H / 2).  An edge is first clipped to w >= ``w_min``
    (just in front of the eye; an edge wholly behind it has length 0); an edge whose two
    (clipped) ends lie outside the same side plane of the view (x < -w, x > w, y < -w or
    y > w) is off screen and has length 0 too, so it is never split.
    """
    p = np.asarray(positions, np.float64)
    clip = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ np.asarray(view_proj, np.float64).T

    def outcodes(c):
        x, y, w = c[:, 0], c[:, 1], c[:, 3]
        return ((x < -w) * 1 | (x > w) * 2 | (y < -w) * 4 | (y > w) * 8).astype(np.int8)

    def pixels(c):
        w = np.maximum(c[:, 3], w_min)
        return np.stack([(c[:, 0] / w + 1.0) * 0.5 * width, (1.0 - c[:, 1] / w) * 0.5 * height], 1)

    a, b = edges[:, 0], edges[:, 1]
    front = clip[:, 3] >= w_min
    code, px = outcodes(clip), pixels(clip)
    length = np.linalg.norm(px[a] - px[b], axis=1)
    both = front[a] & front[b]
    length[both & ((code[a] & code[b]) != 0)] = 0.0          # off screen on one side
    length[~front[a] & ~front[b]] = 0.0                      # wholly behind the eye
    cross = np.flatnonzero(front[a] != front[b])
    if len(cross):
        # move the end behind the eye along the edge to w = w_min, then measure
        ca, cb = clip[a[cross]], clip[b[cross]]
        back_a = ~front[a[cross]]
        near, far = np.where(back_a[:, None], ca, cb), np.where(back_a[:, None], cb, ca)
        t = (w_min - near[:, 3]) / (far[:, 3] - near[:, 3])
        near = near + t[:, None] * (far - near)
        lc = np.linalg.norm(pixels(near) - pixels(far), axis=1)
        lc[(outcodes(near) & outcodes(far)) != 0] = 0.0
        length[cross] = lc
    return length


def adaptive_subdivide(positions, faces, normals, uvs, view_proj, width: int, height: int,
                       edge_pixels: float, max_levels: int = 8):
    """Split triangles until every on-screen edge projects to at most ``edge_pixels``.

    Each round measures every unique edge (:func:`edge_pixel_lengths`), puts a midpoint
    on the edges that are too long (position, uv and normal as in
    :func:`midpoint_subdivide`) and re-triangulates each triangle by the set of its split
    sides, so a split edge's midpoint is shared by both of its triangles and no crack or
    T-junction can open::

        1 side split        2 sides split                3 sides split
            c                    c                            c
           /|\\                  / \\                          / \\
          / | \\              m20  \\    (the quad a-m01-m12-c  m20--m12
         /  |  \\             / \\   \\    is cut along its      / \\  / \\
        a---m---b           a---m01-b   shorter diagonal)   a---m01---b

    An edge that is short enough stays so (it does not change), so a triangle none of whose
    sides was split is final and later rounds measure only the triangles still being
    refined.  Rounds stop when no edge is too long or after ``max_levels`` rounds.  Returns
    (positions, faces int32, normals, uvs) like :func:`midpoint_subdivide`.
    """
    p = np.asarray(positions, np.float64)
    f = np.asarray(faces, np.int64)
    n = np.asarray(normals, np.float64)
    uv = np.asarray(uvs, np.float64)
    done = []       # triangles none of whose sides was split: their lengths never change
    for _ in range(int(max_levels)):
        if not len(f):
            break
        edges, side = _unique_edges(f)
        split = edge_pixel_lengths(p, edges, view_proj, width, height) > float(edge_pixels)
        if not split.any():
            break
        still = split[side].any(axis=1)
        done.append(f[~still])
        f, side = f[still], side[still]
        se = np.flatnonzero(split)
        mid_index = np.full(len(edges), -1, np.int64)
        mid_index[se] = p.shape[0] + np.arange(len(se))
        a, b = edges[se, 0], edges[se, 1]
        p = np.concatenate([p, 0.5 * (p[a] + p[b])])
        uv = np.concatenate([uv, 0.5 * (uv[a] + uv[b])])
        nm = n[a] + n[b]
        ln = np.linalg.norm(nm, axis=1, keepdims=True)
        n = np.concatenate([n, np.where(ln > 0.0, nm / np.where(ln > 0.0, ln, 1.0), n[a])])
        f = _split_triangles(f, mid_index[side], p)
    f = np.concatenate(done + [f])
    return p, np.ascontiguousarray(f, np.int32), n, uv


def _split_triangles(f: np.ndarray, mids: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Re-triangulate each triangle (m, 3) by its split sides; mids (m, 3) holds the
    midpoint of side (v0v1, v1v2, v2v0) or -1.  Winding is kept."""
    flags = mids >= 0
    count = flags.sum(axis=1)
    out = [f[count == 0]]
    # rotate each triangle so its split pattern is canonical: one split on side 0, two
    # splits on sides 0 and 1, three on all
    for k in (1, 2, 3):
        sel = np.flatnonzero(count == k)
        if not len(sel):
            continue
        fl = flags[sel]
        if k == 1:
            r = np.argmax(fl, axis=1)                      # the split side
        elif k == 2:
            r = (np.argmin(fl, axis=1) + 1) % 3            # side after the unsplit one
        else:
            r = np.zeros(len(sel), np.int64)
        idx = (r[:, None] + np.arange(3)[None, :]) % 3
        v = np.take_along_axis(f[sel], idx, axis=1)
        m = np.take_along_axis(mids[sel], idx, axis=1)
        v0, v1, v2 = v[:, 0], v[:, 1], v[:, 2]
        m01, m12, m20 = m[:, 0], m[:, 1], m[:, 2]
        if k == 1:
            out += [np.stack([v0, m01, v2], 1), np.stack([m01, v1, v2], 1)]
        elif k == 2:
            out.append(np.stack([m01, v1, m12], 1))
            # quad v0, m01, m12, v2: cut along the shorter diagonal
            d1 = np.linalg.norm(p[v0] - p[m12], axis=1)
            d2 = np.linalg.norm(p[m01] - p[v2], axis=1)
            short1 = (d1 <= d2)[:, None]
            out.append(np.where(short1, np.stack([v0, m01, m12], 1), np.stack([v0, m01, v2], 1)))
            out.append(np.where(short1, np.stack([v0, m12, v2], 1), np.stack([m01, m12, v2], 1)))
        else:
            out += [np.stack([v0, m01, m20], 1), np.stack([m01, v1, m12], 1),
                    np.stack([m20, m12, v2], 1), np.stack([m01, m12, m20], 1)]
    return np.concatenate(out)


def displace_adaptive(positions, faces, normals, uvs, height, scale: float, view_proj,
                      width: int, height_px: int, edge_pixels: float, max_levels: int = 8):
    """:func:`displace` with :func:`adaptive_subdivide` in place of uniform levels."""
    p, f, n, uv = adaptive_subdivide(positions, faces, normals, uvs, view_proj, width,
                                     height_px, edge_pixels, max_levels)
    h = np.asarray(height(uv), np.float64).reshape(-1)
    p = p + (float(scale) * h)[:, None] * n
    return p, f, welded_normals(p, f), uv
