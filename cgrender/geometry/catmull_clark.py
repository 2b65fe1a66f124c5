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
its cubic B-spline curve.  They are the crease rules of a boundary edge, which is always
infinitely sharp: semi-sharp creases, corners, boundary modes (edge-only rounds boundary
corners, edge-and-corner pins them), holes and non-manifold input follow
:mod:`~cgrender.geometry.creases` (``tags``).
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

Non-manifold input (an edge on three or more faces, a vertex with several fans of faces)
is subdivided with those edges and vertices infinitely sharp, as OpenSubdiv does.
Orientation may be mixed.
"""
from __future__ import annotations

import numpy as np

from ..errors import MeshError
from . import creases, halfedge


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


def _smooth_edge_points(v, top, fp, smooth_triangles: bool):
    """The smooth edge rule: e = (v1 + v2) / 4 + (1 / 2k) sum of the k face points (k = 2
    on a manifold; other counts only matter before sharpening).  With ``smooth_triangles``
    (OpenSubdiv's TRI_SUB_SMOOTH) an interior edge next to a triangle uses face weight
    w_f = (w0 + w1) / 2 with w_i = 0.47 for a triangle and 1/4 otherwise, and vertex
    weight (1 - 2 w_f) / 2."""
    E = top.n_edges
    a, b = top.edges[:, 0], top.edges[:, 1]
    k = top.edge_face_count.astype(np.float64)
    fsum = _group_sum(top.corner_edge, fp[top.corner_face], E)
    ep = 0.25 * (v[a] + v[b]) + (0.5 / np.maximum(k, 1.0))[:, None] * fsum
    if smooth_triangles:
        size = top.polygons.sizes[top.corner_face]
        wi = np.where(size == 3, 0.47, 0.25)
        wsum = np.bincount(top.corner_edge, weights=wi, minlength=E)
        tri = np.bincount(top.corner_edge, weights=(size == 3).astype(np.float64), minlength=E) > 0
        use = tri & (top.edge_face_count == 2)
        wf = 0.5 * wsum
        wv = 0.5 * (1.0 - 2.0 * wf)
        alt = wv[:, None] * (v[a] + v[b]) + wf[:, None] * fsum
        ep = np.where(use[:, None], alt, ep)
    return ep


def _smooth_vertex_points(v, top, fp):
    """P' = (F + 2 R + (n - 3) P) / n (module docstring); unreferenced vertices stay."""
    V = len(v)
    a, b = top.edges[:, 0], top.edges[:, 1]
    mid = 0.5 * (v[a] + v[b])
    n = np.bincount(top.edges.ravel(), minlength=V).astype(np.float64)
    nf = np.bincount(top.polygons.indices, minlength=V).astype(np.float64)
    Fsum = _group_sum(top.polygons.indices, fp[top.corner_face], V)
    Rsum = _group_sum(np.concatenate([a, b]), np.concatenate([mid, mid]), V)
    used = n > 0
    safe_n = np.where(used, n, 1.0)
    Favg = Fsum / np.where(nf > 0, nf, 1.0)[:, None]
    Ravg = Rsum / safe_n[:, None]
    return np.where(used[:, None],
                    (Favg + 2.0 * Ravg + (n - 3.0)[:, None] * v) / safe_n[:, None], v)


def _step(v: np.ndarray, top: halfedge.Topology, state: creases.State,
          smooth_triangles: bool = False):
    """One step: (vertices', quads', child_a, child_b) with the crease rules of
    :mod:`~cgrender.geometry.creases` on top of the smooth rules."""
    a, b = top.edges[:, 0], top.edges[:, 1]
    fp = _face_points(v, top)
    ca, cb = creases.child_edge_sharpness(top, state.edge, state.chaikin)
    w = creases.edge_weights(state.edge, ca, cb, state.chaikin)
    smooth_ep = _smooth_edge_points(v, top, fp, smooth_triangles)
    ep = w[:, None] * (0.5 * (v[a] + v[b])) + (1.0 - w)[:, None] * smooth_ep
    vp = creases.vertex_points(v, top, state, ca, cb, _smooth_vertex_points(v, top, fp))
    return np.concatenate([vp, ep, fp]), _quads(top, len(v)), ca, cb


def _quad_polygons(q: np.ndarray) -> halfedge.Polygons:
    return halfedge.Polygons(q.reshape(-1), np.arange(len(q) + 1, dtype=np.int64) * 4)


def subdivide(vertices, faces, levels: int = 1, tags: creases.Tags | None = None, *,
              with_holes: bool = False,
              with_state: bool = False):
    """Apply ``levels`` steps of Catmull-Clark subdivision.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : a sequence of polygons (index sequences of any lengths >= 3), an (m, k) int
        array, or a :class:`~cgrender.geometry.halfedge.Polygons`; non-manifold edges and
        vertices are allowed (they are made infinitely sharp, see
        :mod:`~cgrender.geometry.creases`)
    levels : int >= 0
    tags : :class:`~cgrender.geometry.creases.Tags` or None (no creases, edge-only
        boundaries)
    with_holes : also return the (k,) bool mask of quads that are holes

    Returns
    -------
    vertices : (n', 3) float64, n' = n + E + F at one level (old vertices first)
    quads : (k, 4) int64, k = sum of face sizes at one level (x 4 per further level).
        With ``levels = 0`` the input faces are returned as an (m, 4) array when they are
        all quads; otherwise MeshError (nothing to return as quads).
    holes : (k,) bool, only with ``with_holes``
    with ``with_state`` (levels >= 1): (vertices, quads, holes, topology, state), the
    last two the result's :class:`~cgrender.geometry.halfedge.Topology` and the
    :class:`~cgrender.geometry.creases.State` (sharpness) left on it

    Raises MeshError for bad indices or bad tags.
    """
    v, polys, levels = _check_inputs(vertices, faces, levels)
    if v.shape[1] != 3:
        raise MeshError(f"Catmull-Clark subdivision: vertices must be (n, 3), got shape {v.shape}")
    top = halfedge.build(polys, len(v), checked=True)
    state = creases.initial_state(top, tags, "Catmull-Clark subdivision")
    if levels == 0:
        if polys.n_faces and not np.all(polys.sizes == 4):
            raise MeshError("Catmull-Clark subdivision with levels=0 returns the faces as "
                            "quads, but not every face is a quad")
        q = polys.indices.reshape(-1, 4).copy()
        return (v.copy(), q, state.holes.copy()) if with_holes else (v.copy(), q)
    smooth_tri = bool(tags is not None and tags.smooth_triangles)
    ca = cb = holes = None          # the previous step's child maps (set from level 1 on)
    for level in range(levels):
        if level:
            old = top
            top = halfedge.build(_quad_polygons(q), len(v), checked=True)
            state = creases.child_state(old, top, state, ca, cb, holes)
            old = None                      # free the old topology before the next one
        v, q, ca, cb = _step(v, top, state, smooth_tri)
        holes = np.repeat(state.holes, top.polygons.sizes)
    if with_state:                  # the sharpness left on the result (creases.leftover_tags)
        out_top = halfedge.build(_quad_polygons(q), len(v), checked=True)
        return v, q, holes, out_top, creases.child_state(top, out_top, state, ca, cb, holes)
    return (v, q, holes) if with_holes else (v, q)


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
        raise MeshError("Catmull-Clark limit positions need an all-quad mesh "
                        "(subdivide once first)")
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
