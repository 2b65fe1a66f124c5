"""Loop subdivision of triangle meshes (Charles Loop, 1987), vectorised over edges.

Each step splits every triangle (a, b, c) into four at new *edge points*, and moves the
old *vertex points*::

              c                      children of (a, b, c), in this order:
             / \\                       (a, ab, ca)   (ab, b, bc)   (ca, bc, c)   (ab, bc, ca)
          ca ---- bc
           / \\  / \\                 ab is the point of edge (a, b), bc of (b, c), ca of (c, a)
          a -- ab -- b

Rules (d_i are the vertices opposite the edge, v_i the n edge neighbours of v)::

    interior edge (a, b) with faces (a, b, d1), (b, a, d2):   e = 3/8 (a + b) + 1/8 (d1 + d2)
    boundary edge (one face):                                e = 1/2 (a + b)
    interior vertex of valence n:                             v' = (1 - n beta) v + beta sum v_i
    boundary vertex (on boundary edges to b1 and b2):         v' = 3/4 v + 1/8 (b1 + b2)

with Loop's original weight (the default, ``weights="loop"``; trimesh's subdivide_loop
uses it too)::

    beta(n) = 1/n (5/8 - (3/8 + 1/4 cos(2 pi / n))^2)

or Warren's simplification (``weights="warren"``): beta = 3/16 for n = 3, 3/(8 n) for
n > 3.  The two agree at n = 3 and n = 6 (the regular valence) and differ by under 3 %
elsewhere.  The boundary rules are those of the uniform cubic B-spline, so a boundary
polygon converges to the cubic B-spline curve it controls, independently of the interior.
They are the crease rules of a boundary edge (always infinitely sharp); semi-sharp
creases, corners, boundary modes, holes and non-manifold input follow
:mod:`~cgrender.geometry.creases` (``tags``).

Numbering: the result has the V old vertices first (same indices), then one vertex per
edge in the order of :attr:`halfedge.Topology.edges` (V' = V + E), and the four children
of face f at rows 4 f .. 4 f + 3 (F' = 4 F), winding kept.  Unreferenced vertices are
kept where they are.  Limit positions: :func:`limit_positions`.

Non-manifold input (an edge on three or more faces, a vertex with several fans) is
subdivided with those edges and vertices infinitely sharp, as OpenSubdiv does.  The
orientation need not be consistent.
"""
from __future__ import annotations

import numpy as np

from ..errors import MeshError
from . import creases, halfedge

WEIGHTS = ("loop", "warren")


def beta(n, weights: str = "loop") -> np.ndarray:
    """Loop's vertex weight beta(n) for valences n (array-like of ints >= 1); 0 where n = 0."""
    n = np.asarray(n, dtype=np.float64)
    safe = np.where(n > 0, n, 1.0)
    if weights == "loop":
        b = (5.0 / 8.0 - (3.0 / 8.0 + 0.25 * np.cos(2.0 * np.pi / safe)) ** 2) / safe
    elif weights == "warren":
        b = np.where(safe == 3, 3.0 / 16.0, 3.0 / (8.0 * safe))
    else:
        raise ValueError(f"unknown Loop weights {weights!r}; choose from {', '.join(WEIGHTS)}")
    return np.where(n > 0, b, 0.0)


def _check_inputs(vertices, faces, levels):
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"Loop subdivision: vertices must be an (n, 3) array, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise MeshError("Loop subdivision: vertices contain NaN or inf")
    polys = halfedge.as_polygons(faces, len(v), what="Loop subdivision")
    sizes = polys.sizes
    if len(sizes) and not np.all(sizes == 3):
        f = int(np.flatnonzero(sizes != 3)[0])
        raise MeshError(f"Loop subdivision needs triangles; face {f} has {int(sizes[f])} "
                        "corners (triangulate first, or use Catmull-Clark)")
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 0:
        raise ValueError(f"levels must be an integer >= 0, got {levels!r}")
    return np.ascontiguousarray(v), polys.indices.reshape(-1, 3), int(levels)


def _edge_sum(index, rows, n):
    """Sum of the rows (k, d) grouped by index -> (n, d)."""
    return halfedge.scatter_add(index, rows, n)


def _children(faces: np.ndarray, corner_edge: np.ndarray, n_old: int) -> np.ndarray:
    """The four children of every triangle (see the module docstring): (4 F, 3) int64."""
    e = corner_edge.reshape(-1, 3) + n_old        # e[:, 0] = ab, e[:, 1] = bc, e[:, 2] = ca
    out = np.empty((len(faces), 4, 3), dtype=np.int64)
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = faces[:, 0], e[:, 0], e[:, 2]
    out[:, 1, 0], out[:, 1, 1], out[:, 1, 2] = e[:, 0], faces[:, 1], e[:, 1]
    out[:, 2, 0], out[:, 2, 1], out[:, 2, 2] = e[:, 2], e[:, 1], faces[:, 2]
    out[:, 3] = e
    return out.reshape(-1, 3)


def _step(v: np.ndarray, faces: np.ndarray, top: halfedge.Topology, weights: str,
          state: creases.State):
    """One step: (vertices', triangles', child_a, child_b), the smooth rules above with
    the crease rules of :mod:`~cgrender.geometry.creases` on top."""
    V, E = len(v), top.n_edges
    a, b = top.edges[:, 0], top.edges[:, 1]
    two = top.edge_face_count == 2

    # smooth edge points: sum the vertex opposite each half-edge onto its edge (edges
    # with other face counts are always sharp; give them the midpoint)
    opposite = top.polygons.indices[top.prev]
    opp_sum = _edge_sum(top.corner_edge, v[opposite], E)
    va, vb = v[a], v[b]
    mid = 0.5 * (va + vb)
    smooth_ep = np.where(two[:, None], 0.375 * (va + vb) + 0.125 * opp_sum, mid)
    ca, cb = creases.child_edge_sharpness(top, state.edge, state.chaikin)
    w = creases.edge_weights(state.edge, ca, cb, state.chaikin)
    ep = w[:, None] * mid + (1.0 - w)[:, None] * smooth_ep

    # smooth vertex points
    n = np.bincount(top.edges.ravel(), minlength=V)
    nbr = _edge_sum(np.concatenate([a, b]), np.concatenate([vb, va]), V)
    bw = beta(n, weights)
    smooth_vp = (1.0 - n * bw)[:, None] * v + bw[:, None] * nbr
    vp = creases.vertex_points(v, top, state, ca, cb, smooth_vp)
    return np.concatenate([vp, ep]), _children(faces, top.corner_edge, V), ca, cb


def subdivide(vertices, faces, levels: int = 1, tags: creases.Tags | None = None, *,
              weights: str = "loop", with_holes: bool = False,
              with_state: bool = False):
    """Apply ``levels`` steps of Loop subdivision.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int, a triangle mesh (any orientation per face is kept); non-manifold
        edges and vertices are made infinitely sharp (:mod:`~cgrender.geometry.creases`)
    levels : int >= 0
    tags : :class:`~cgrender.geometry.creases.Tags` or None (no creases, edge-only
        boundaries); ``smooth_triangles`` does not apply to Loop and is ignored
    weights : "loop" (Loop's original beta, default) or "warren"
    with_holes : also return the (4^levels m,) bool mask of triangles that are holes

    Returns
    -------
    vertices : (n', 3) float64, n' = n + E at one level (old vertices first)
    faces : (4^levels m, 3) int64
    holes : only with ``with_holes``
    with ``with_state`` (levels >= 1): (vertices, faces, holes, topology, state), the
    result's topology and the sharpness left on it (creases.State)

    Raises MeshError for non-triangles, bad indices or bad tags.
    """
    v, f, levels = _check_inputs(vertices, faces, levels)
    if weights not in WEIGHTS:
        raise ValueError(f"unknown Loop weights {weights!r}; choose from {', '.join(WEIGHTS)}")
    top = halfedge.build(halfedge.Polygons(f.reshape(-1), np.arange(len(f) + 1) * 3), len(v),
                         checked=True)
    state = creases.initial_state(top, tags, "Loop subdivision")
    holes = state.holes.copy()
    if levels == 0:
        return (v.copy(), f.copy(), holes) if with_holes else (v.copy(), f.copy())
    ca = cb = holes = None          # the previous step's child maps (set from level 1 on)
    for level in range(levels):
        if level:
            old = top
            top = halfedge.build(halfedge.Polygons(f.reshape(-1), np.arange(len(f) + 1) * 3),
                                 len(v), checked=True)
            state = creases.child_state(old, top, state, ca, cb, holes)
            old = None
        v, f, ca, cb = _step(v, f, top, weights, state)
        holes = np.repeat(state.holes, 4)
    if with_state:                  # the sharpness left on the result (creases.leftover_tags)
        out_top = halfedge.build(halfedge.Polygons(f.reshape(-1), np.arange(len(f) + 1) * 3),
                                 len(v), checked=True)
        return v, f, holes, out_top, creases.child_state(top, out_top, state, ca, cb, holes)
    return (v, f, holes) if with_holes else (v, f)


def subdivide_uvs(uvs, uv_faces, levels: int = 1):
    """Carry texture coordinates through ``levels`` Loop steps by *linear* interpolation.

    ``uv_faces`` (m, 3) indexes ``uvs`` (t, 2) face by face like the mesh's ``faces``
    (face-varying: a vertex on a UV seam has a different uv index on each side).  A new
    uv is the midpoint of its uv edge and old uvs stay, so the texture is not smoothed and
    seams stay where they are.  Returns (uvs', uv_faces') matching the faces returned by
    :func:`subdivide` row for row.  When ``uv_faces`` is the mesh's ``faces`` (per-vertex
    uvs), ``uv_faces'`` equals the subdivided faces and ``uvs'`` is per-vertex again.
    """
    t = np.asarray(uvs, dtype=np.float64)
    if t.ndim != 2:
        raise MeshError(f"uvs must be a (t, d) array, got shape {t.shape}")
    _, f, levels = _check_inputs(np.zeros((len(t), 3)), uv_faces, levels)
    t = t.copy()
    for _ in range(levels):
        top = halfedge.build(halfedge.Polygons(f.reshape(-1), np.arange(len(f) + 1) * 3), len(t),
                             checked=True)
        mid = 0.5 * (t[top.edges[:, 0]] + t[top.edges[:, 1]])
        f = _children(f, top.corner_edge, len(t))
        t = np.concatenate([t, mid])
    return t, f


def limit_positions(vertices, faces, weights: str = "loop") -> np.ndarray:
    """Where each vertex ends up after infinitely many steps: (n, 3) float64.

    Interior vertex of valence n (the eigenvector of the subdivision matrix)::

        v_inf = (1 - n chi) v + chi sum v_i,    chi = 1 / (3 / (8 beta) + n)

    boundary vertex (the cubic B-spline limit): v_inf = (b1 + 4 v + b2) / 6.
    Unreferenced vertices stay.
    """
    v, f, _ = _check_inputs(vertices, faces, 0)
    top = halfedge.build(f, len(v))
    halfedge.require_manifold(top, "Loop limit positions")
    a, b = top.edges[:, 0], top.edges[:, 1]
    n = np.bincount(top.edges.ravel(), minlength=len(v))
    nbr = _edge_sum(np.concatenate([a, b]), np.concatenate([v[b], v[a]]), len(v))
    w = beta(n, weights)
    chi = np.where(n > 0, 1.0 / (3.0 / (8.0 * np.where(w > 0, w, 1.0)) + n), 0.0)
    out = (1.0 - n * chi)[:, None] * v + chi[:, None] * nbr
    bnd = top.edge_face_count == 1
    if bnd.any():
        ba, bb = a[bnd], b[bnd]
        on_b = np.bincount(np.concatenate([ba, bb]), minlength=len(v)) > 0
        bsum = _edge_sum(np.concatenate([ba, bb]), np.concatenate([v[bb], v[ba]]), len(v))
        out[on_b] = (4.0 * v[on_b] + bsum[on_b]) / 6.0
    return out


def face_count(n_faces: int, levels: int) -> int:
    """Triangles after ``levels`` steps: 4^levels * n_faces."""
    return int(n_faces) * 4 ** int(levels)


__all__ = ["WEIGHTS", "beta", "subdivide", "subdivide_uvs", "limit_positions", "face_count"]
