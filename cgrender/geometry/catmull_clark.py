"""Catmull-Clark subdivision of polygon meshes (Catmull and Clark, 1978), vectorised.

Faces may be triangles, quads and n-gons mixed.  Each step puts a *face point* in every
face and an *edge point* on every edge, moves the old vertices, and replaces a k-gon by k
quads, one per corner: corner v of face f with incoming edge (u, v) and outgoing edge
(v, w) becomes the quad ``(v', e(v, w), f, e(u, v))`` (winding kept)::

        u ----- e(u,v) ----- v'          face point   f = centroid of the face's vertices
                  |          |           interior edge (v1, v2) between faces f1, f2:
                  f ------ e(v,w)                     e = (v1 + v2 + f1 + f2) / 4
                             |           boundary edge:  e = (v1 + v2) / 2
                             w

    interior vertex P of valence n:   P' = (F + 2 R + (n - 3) P) / n
        F = average of the n adjacent face points, R = average of the n incident edges'
        midpoints (v1 + v2) / 2
    boundary vertex (boundary edges to b1, b2):   P' = 3/4 P + 1/8 (b1 + b2)

The boundary rules are the uniform cubic B-spline's, so the boundary polygon converges to
its cubic B-spline curve (no corner or crease tags: boundary corners are rounded too).
After one step every face is a quad; the limit surface is a bicubic B-spline surface away
from *extraordinary points*, the vertices whose valence is not 4.

Extraordinary points on triangle meshes
---------------------------------------
Every face point of a k-gon becomes a vertex of valence k, and old vertices keep their
valence.  A triangle mesh therefore gets one valence-3 extraordinary point per triangle,
plus its old vertices (valence 6 in a regular triangulation), so after the first step
*every* vertex of the coarse mesh and every face centre is extraordinary.  Near them the
surface is only curvature-continuous in a limited sense and visibly ripples (the "star"
pattern of uneven highlights, see scenes/subdivision.yaml); this is why Loop
subdivision, whose regular valence is 6, is preferred on triangle meshes.

Numbering: old vertices first (same indices), then one vertex per edge in the order of
:attr:`halfedge.Topology.edges`, then one per face (V' = V + E + F); the quads of face f
come in its corner order, face after face (F' = sum of face sizes).

Input must be a manifold (every edge on one or two faces, one fan of faces per vertex);
anything else raises :class:`~cgrender.errors.MeshError`.  Orientation may be mixed.
"""
from __future__ import annotations

import numpy as np

from ..errors import MeshError
from . import halfedge


def _check_inputs(vertices, faces, levels, what="Catmull-Clark subdivision"):
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2:
        raise MeshError(f"{what}: vertices must be an (n, d) array, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise MeshError(f"{what}: vertices contain NaN or inf")
    polys = halfedge.as_polygons(faces, len(v), what=what)
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 0:
        raise ValueError(f"levels must be an integer >= 0, got {levels!r}")
    return np.ascontiguousarray(v), polys, int(levels)


def _group_sum(index, rows, n):
    return halfedge.scatter_add(index, rows, n)


def _quads(top: halfedge.Topology, n_old: int) -> np.ndarray:
    """One quad per corner: (v, e(out), face point, e(in)): (C, 4) int64."""
    out = np.empty((len(top.polygons.indices), 4), dtype=np.int64)
    out[:, 0] = top.polygons.indices
    out[:, 1] = n_old + top.corner_edge
    out[:, 2] = n_old + top.n_edges + top.corner_face
    out[:, 3] = n_old + top.corner_edge[top.prev]
    return out


def _face_points(v, top):
    sizes = top.polygons.sizes.astype(np.float64)
    return _group_sum(top.corner_face, v[top.polygons.indices], top.n_faces) / sizes[:, None]


def _step(v: np.ndarray, top: halfedge.Topology):
    V, E = len(v), top.n_edges
    a, b = top.edges[:, 0], top.edges[:, 1]
    interior = top.edge_face_count == 2
    bnd = ~interior
    fp = _face_points(v, top)

    mid = 0.5 * (v[a] + v[b])
    fsum = _group_sum(top.corner_edge, fp[top.corner_face], E)
    ep = np.where(interior[:, None], 0.5 * mid + 0.25 * fsum, mid)

    n = np.bincount(top.edges.ravel(), minlength=V).astype(np.float64)
    nf = np.bincount(top.polygons.indices, minlength=V).astype(np.float64)
    Fsum = _group_sum(top.polygons.indices, fp[top.corner_face], V)
    Rsum = _group_sum(np.concatenate([a, b]), np.concatenate([mid, mid]), V)
    used = n > 0
    safe_n = np.where(used, n, 1.0)
    Favg = Fsum / np.where(nf > 0, nf, 1.0)[:, None]
    Ravg = Rsum / safe_n[:, None]
    vp = np.where(used[:, None], (Favg + 2.0 * Ravg + (n - 3.0)[:, None] * v) / safe_n[:, None], v)
    if bnd.any():
        ba, bb = a[bnd], b[bnd]
        on_b = np.bincount(np.concatenate([ba, bb]), minlength=V) > 0
        bsum = _group_sum(np.concatenate([ba, bb]), np.concatenate([v[bb], v[ba]]), V)
        vp[on_b] = 0.75 * v[on_b] + 0.125 * bsum[on_b]

    return np.concatenate([vp, ep, fp]), _quads(top, V)


def _quad_polygons(q: np.ndarray) -> halfedge.Polygons:
    return halfedge.Polygons(q.reshape(-1), np.arange(len(q) + 1, dtype=np.int64) * 4)


def subdivide(vertices, faces, levels: int = 1):
    """Apply ``levels`` steps of Catmull-Clark subdivision.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : a sequence of polygons (index sequences of any lengths >= 3), an (m, k) int
        array, or a :class:`~cgrender.geometry.halfedge.Polygons`; a manifold mesh
    levels : int >= 0

    Returns
    -------
    vertices : (n', 3) float64, n' = n + E + F at one level (old vertices first)
    quads : (k, 4) int64, k = sum of face sizes at one level (x 4 per further level).
        With ``levels = 0`` the input faces are returned as an (m, 4) array when they are
        all quads; otherwise MeshError (nothing to return as quads).

    Raises MeshError for bad indices or non-manifold input.
    """
    v, polys, levels = _check_inputs(vertices, faces, levels)
    if v.shape[1] != 3:
        raise MeshError(f"Catmull-Clark subdivision: vertices must be (n, 3), got shape {v.shape}")
    if levels == 0:
        if polys.n_faces and not np.all(polys.sizes == 4):
            raise MeshError("Catmull-Clark subdivision with levels=0 returns the faces as "
                            "quads, but not every face is a quad")
        return v.copy(), polys.indices.reshape(-1, 4).copy()
    top = halfedge.build(polys, len(v), checked=True)
    halfedge.require_manifold(top, "Catmull-Clark subdivision")
    q = None
    for level in range(levels):
        if level:
            top = None                      # free the old topology before the next one
            top = halfedge.build(_quad_polygons(q), len(v), checked=True)
        v, q = _step(v, top)
    return v, q


def subdivide_uvs(uvs, uv_faces, levels: int = 1):
    """Carry texture coordinates through ``levels`` steps by *linear* interpolation.

    ``uv_faces`` are the mesh's polygons with uv indices instead of vertex indices (same
    face sizes, face for face; a vertex on a UV seam has a different uv index on each
    side).  Each step adds the centroid of each uv face and the midpoint of each uv edge
    and keeps old uvs, so the texture is refined bilinearly, not smoothed, and seams stay
    put.  Returns (uvs', uv_quads') matching the quads of :func:`subdivide` row for row;
    with ``uv_faces`` equal to the mesh's faces (per-vertex uvs) the uv quads equal the
    quads.
    """
    t, polys, levels = _check_inputs(uvs, uv_faces, levels, what="Catmull-Clark uvs")
    if levels == 0:
        return t.copy(), polys.indices.reshape(-1, polys.sizes[0] if polys.n_faces else 4).copy()
    q = None
    for _level in range(levels):
        top = halfedge.build(polys if q is None else _quad_polygons(q), len(t), checked=True)
        mid = 0.5 * (t[top.edges[:, 0]] + t[top.edges[:, 1]])
        q = _quads(top, len(t))
        t = np.concatenate([t, mid, _face_points(t, top)])
    return t, q


def limit_positions(vertices, quads) -> np.ndarray:
    """Limit positions of the vertices of an all-quad mesh (any mesh after one step).

    Interior vertex v of valence n with edge neighbours e_j and the vertices f_j across
    its quads (Halstead, Kass and DeRose 1993)::

        v_inf = (n^2 v + 4 sum e_j + sum f_j) / (n (n + 5))

    boundary vertex: (b1 + 4 v + b2) / 6 (cubic B-spline).  (n, 3) float64.
    """
    v, polys, _ = _check_inputs(vertices, quads, 0, what="Catmull-Clark limit positions")
    if polys.n_faces and not np.all(polys.sizes == 4):
        raise MeshError("Catmull-Clark limit positions need an all-quad mesh (subdivide once first)")
    top = halfedge.build(polys, len(v), checked=True)
    halfedge.require_manifold(top, "Catmull-Clark limit positions")
    V = len(v)
    a, b = top.edges[:, 0], top.edges[:, 1]
    n = np.bincount(top.edges.ravel(), minlength=V).astype(np.float64)
    esum = _group_sum(np.concatenate([a, b]), np.concatenate([v[b], v[a]]), V)
    idx = polys.indices
    across = idx[top.next[top.next]]              # the corner opposite c in its quad
    fsum = _group_sum(idx, v[across], V)
    used = n > 0
    denom = np.where(used, n * (n + 5.0), 1.0)
    out = np.where(used[:, None], ((n * n)[:, None] * v + 4.0 * esum + fsum) / denom[:, None], v)
    bnd = top.edge_face_count == 1
    if bnd.any():
        ba, bb = a[bnd], b[bnd]
        on_b = np.bincount(np.concatenate([ba, bb]), minlength=V) > 0
        bsum = _group_sum(np.concatenate([ba, bb]), np.concatenate([v[bb], v[ba]]), V)
        out[on_b] = (4.0 * v[on_b] + bsum[on_b]) / 6.0
    return out


def face_count(face_sizes, levels: int) -> int:
    """Quads after ``levels`` >= 1 steps: sum(face_sizes) * 4^(levels - 1)."""
    return int(np.sum(face_sizes)) * 4 ** (int(levels) - 1) if levels > 0 else len(face_sizes)


__all__ = ["subdivide", "subdivide_uvs", "limit_positions", "face_count"]
