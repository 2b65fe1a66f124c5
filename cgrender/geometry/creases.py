"""Semi-sharp creases, corners, boundary modes and holes for subdivision surfaces.

The rules of DeRose, Kass and Truong (1998, "Subdivision Surfaces in Character
Animation") as OpenSubdiv documents and implements them (``Sdc::Crease``); the two
schemes (:mod:`~cgrender.geometry.catmull_clark`, :mod:`~cgrender.geometry.loop`) call
the functions here once per step and supply only their own *smooth* masks.

Sharpness
---------
Every edge has a sharpness ``s >= 0`` and every vertex a corner sharpness.  0 is smooth;
``s >= INFINITE`` (10, OpenSubdiv's ``SHARPNESS_INFINITE``) is infinitely sharp and never
decays; anything between is *semi-sharp*.  Each step hands the two child edges of a
parent edge a new sharpness:

    uniform (default):  s_child = max(s - 1, 0)
    chaikin:            s_child = max(3/4 s + 1/4 avg(other semi-sharp edges at the
                                      child's end vertex) - 1, 0)
                        (plain decrement when there is no other semi-sharp edge there)

Vertex sharpness always decays uniformly; edges created inside a face start smooth.

Edge points (``s`` the parent edge's sharpness)::

    s <= 0                          the scheme's smooth edge rule  E_smooth
    s >= 1 (or, Chaikin, both child sharpnesses > 0)   the crease rule  (a + b) / 2
    0 < s < 1                       s (a + b) / 2 + (1 - s) E_smooth

Vertex points: the *rule* of a vertex follows from its sharpness and the number of its
incident edges with s > 0::

    vertex sharpness > 0 or 3+ sharp edges   corner   v' = v
    2 sharp edges (to b1, b2)                crease   v' = 3/4 v + 1/8 (b1 + b2)
    0 or 1 (a dart)                          smooth   the scheme's smooth vertex rule

The rule is found for the parent sharpnesses (P) and for the child sharpnesses (C).  If P
is smooth the smooth rule applies; if C equals P, rule P; otherwise the result blends
``w * P + (1 - w) * C`` with w the mean sharpness of the features that become smooth in
this step (the vertex itself when its sharpness decays to 0, every edge with
0 < s <= 1; Chaikin: every edge whose child sharpness at this vertex is 0), clamped to 1.

Boundaries, non-manifold features and holes (applied once, to the control mesh)
------------------------------------------------------------------------------
- Boundary edges (one face) are made infinitely sharp, in every mode.
- ``edge-only``: nothing more, so boundary curves are cubic B-splines and boundary
  corners are rounded.  ``edge-and-corner``: a vertex with one face and two edges (a
  topological corner) also gets infinite sharpness, so it stays put.  ``none``: any face
  at a vertex that lies on a boundary edge the user did not make infinitely sharp becomes
  a hole (computed before the boundary edges are sharpened), so the surface stops one
  face ring inside the boundary, as RenderMan does without ``interpolateboundary``.
- Non-manifold edges (three or more faces) are made infinitely sharp; so are
  non-manifold vertices (faces forming several fans, or on a non-manifold edge), except
  a vertex where exactly two non-manifold edges meet, with no boundary edge and more faces
  than edges (an interior non-manifold crease: the two sharp edges give it the crease
  rule).
- Holes: faces stay in the topology (so their neighbours' rules do not change) and their
  children are holes too; only the rendered or written result leaves them out.

Boundary default: ``edge-only`` (see :data:`DEFAULT_BOUNDARY`).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import MeshError
from . import halfedge

#: Sharpness at and above which a feature is infinitely sharp (OpenSubdiv's value).
INFINITE = 10.0

BOUNDARY_MODES = ("none", "edge-only", "edge-and-corner")
CREASE_METHODS = ("uniform", "chaikin")

#: The default boundary mode.  ``edge-only`` is what OpenSubdiv's own regression shapes
#: assume for an OBJ file without an ``interpolateboundary`` tag (its shape loader sets
#: VTX_BOUNDARY_EDGE_ONLY before reading the tags), it is what cgrender did before
#: boundary modes existed (so untagged meshes render as they always have), and it keeps
#: every face (``none`` drops the boundary ring; the Sdc::Options default of ``none`` suits
#: a library, not a renderer that shows the user's whole mesh).
DEFAULT_BOUNDARY = "edge-only"

RULE_SMOOTH, RULE_CREASE, RULE_CORNER = 0, 2, 3


class Tags(NamedTuple):
    """Sharpness tags of a control mesh (all optional).

    creases        : (k, 2) int64 vertex pairs, each an edge of the mesh
    crease_sharpness : (k,) float64 >= 0
    corners        : (j,) int64 vertex indices
    corner_sharpness : (j,) float64 >= 0
    holes          : (h,) int64 face indices
    boundary       : one of BOUNDARY_MODES
    crease_method  : "uniform" or "chaikin"
    smooth_triangles : bool, Catmull-Clark only (OpenSubdiv's TRI_SUB_SMOOTH)
    """

    creases: np.ndarray = np.zeros((0, 2), np.int64)
    crease_sharpness: np.ndarray = np.zeros(0)
    corners: np.ndarray = np.zeros(0, np.int64)
    corner_sharpness: np.ndarray = np.zeros(0)
    holes: np.ndarray = np.zeros(0, np.int64)
    boundary: str = DEFAULT_BOUNDARY
    crease_method: str = "uniform"
    smooth_triangles: bool = False

    @property
    def is_default(self) -> bool:
        return (len(self.creases) == 0 and len(self.corners) == 0 and len(self.holes) == 0
                and self.boundary == DEFAULT_BOUNDARY and self.crease_method == "uniform"
                and not self.smooth_triangles)


def make_tags(creases=(), corners=(), holes=(), boundary: str = DEFAULT_BOUNDARY,
              crease_method: str = "uniform", smooth_triangles: bool = False) -> Tags:
    """Tags from plain sequences: ``creases`` [(a, b, s), ...], ``corners`` [(v, s), ...]."""
    if boundary not in BOUNDARY_MODES:
        raise ValueError(f"unknown boundary mode {boundary!r}; "
                         f"choose from {', '.join(BOUNDARY_MODES)}")
    if crease_method not in CREASE_METHODS:
        raise ValueError(f"unknown crease method {crease_method!r}; "
                         f"choose from {', '.join(CREASE_METHODS)}")
    cr = np.asarray(list(creases), dtype=np.float64).reshape(-1, 3)
    co = np.asarray(list(corners), dtype=np.float64).reshape(-1, 2)
    return Tags(cr[:, :2].astype(np.int64), cr[:, 2].copy(), co[:, 0].astype(np.int64),
                co[:, 1].copy(), np.asarray(list(holes), dtype=np.int64).reshape(-1),
                boundary, crease_method, bool(smooth_triangles))


class State(NamedTuple):
    """Sharpness carried from one step to the next.

    edge  : (E,) float64, sharpness of each edge of the current topology
    vertex: (V,) float64, corner sharpness of each vertex
    holes : (F,) bool, faces left out of the result
    chaikin : bool
    """

    edge: np.ndarray
    vertex: np.ndarray
    holes: np.ndarray
    chaikin: bool


def find_edges(top: halfedge.Topology, pairs: np.ndarray) -> np.ndarray:
    """Edge index of each vertex pair (k, 2), -1 where the pair is not an edge."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if len(pairs) == 0:
        return np.zeros(0, np.int64)
    V = max(top.n_vertices, 1)
    lo, hi = pairs.min(axis=1), pairs.max(axis=1)
    ok = (lo >= 0) & (hi < top.n_vertices)
    key = np.where(ok, lo * V + hi, -1)
    ekey = top.edges[:, 0] * V + top.edges[:, 1]
    pos = np.searchsorted(ekey, key)
    pos = np.minimum(pos, max(len(ekey) - 1, 0))
    found = ok & (len(ekey) > 0) & (ekey[pos] == key) if len(ekey) else np.zeros(len(key), bool)
    return np.where(found, pos, -1)


def initial_state(top: halfedge.Topology, tags: Tags | None, what: str = "subdivision") -> State:
    """Sharpness of the control mesh: the tags, then boundary / non-manifold sharpening
    and boundary holes (module docstring).  Bad tags are MeshError."""
    tags = tags or Tags()
    E, V, F = top.n_edges, top.n_vertices, top.n_faces
    es = np.zeros(E)
    vs = np.zeros(V)
    holes = np.zeros(F, dtype=bool)
    if len(tags.creases):
        e = find_edges(top, tags.creases)
        if np.any(e < 0):
            k = int(np.flatnonzero(e < 0)[0])
            a, b = (int(x) for x in tags.creases[k])
            raise MeshError(f"{what}: crease ({a}, {b}) is not an edge of the mesh")
        # a later tag on the same edge wins, as when OpenSubdiv sets the sharpness twice
        es[e] = np.maximum(np.asarray(tags.crease_sharpness, np.float64), 0.0)
    if len(tags.corners):
        c = np.asarray(tags.corners, np.int64)
        if np.any((c < 0) | (c >= V)):
            bad = int(c[(c < 0) | (c >= V)][0])
            raise MeshError(f"{what}: corner vertex {bad} does not exist ({V} vertices)")
        vs[c] = np.maximum(np.asarray(tags.corner_sharpness, np.float64), 0.0)
    if len(tags.holes):
        h = np.asarray(tags.holes, np.int64)
        if np.any((h < 0) | (h >= F)):
            bad = int(h[(h < 0) | (h >= F)][0])
            raise MeshError(f"{what}: hole face {bad} does not exist ({F} faces)")
        holes[h] = True

    count = top.edge_face_count
    boundary = count == 1
    non_manifold_edge = count > 2
    a, b = top.edges[:, 0], top.edges[:, 1]
    ends = np.concatenate([a, b])
    n_edges_at = np.bincount(ends, minlength=V)
    n_faces_at = np.bincount(top.polygons.indices, minlength=V)
    fans = halfedge.vertex_fans(top)
    nm_edges_at = np.bincount(ends, weights=np.tile(non_manifold_edge, 2), minlength=V)
    bnd_edges_at = np.bincount(ends, weights=np.tile(boundary, 2), minlength=V)
    non_manifold_vertex = (fans > 1) | (nm_edges_at > 0)

    if tags.boundary == "none":
        # faces at a vertex on a boundary edge that was not tagged infinitely sharp
        soft = boundary & (es < INFINITE)
        soft_at = np.bincount(ends, weights=np.tile(soft, 2), minlength=V) > 0
        interior_manifold = (n_edges_at == n_faces_at) & ~non_manifold_vertex
        drop = soft_at & ~interior_manifold
        corner_face = top.corner_face
        holes |= np.bincount(corner_face, weights=drop[top.polygons.indices],
                             minlength=F) > 0
    es[boundary | non_manifold_edge] = INFINITE
    if tags.boundary == "edge-and-corner":
        vs[(n_faces_at == 1) & (n_edges_at == 2)] = INFINITE
    nm_crease = (nm_edges_at == 2) & (bnd_edges_at == 0) & (n_faces_at > n_edges_at)
    vs[non_manifold_vertex & ~nm_crease] = INFINITE
    return State(es, vs, holes, tags.crease_method == "chaikin")


def decrement(s: np.ndarray) -> np.ndarray:
    """Uniform decay: 0 stays 0, INFINITE stays INFINITE, else max(s - 1, 0)."""
    s = np.asarray(s, np.float64)
    return np.where(s >= INFINITE, INFINITE, np.maximum(s - 1.0, 0.0))


def child_edge_sharpness(top: halfedge.Topology, es: np.ndarray, chaikin: bool):
    """Sharpness of the two halves of every edge: (at_a, at_b), each (E,) float64, the half
    at the edge's first vertex ``edges[:, 0]`` and at its second."""
    if not chaikin:
        d = decrement(es)
        return d, d.copy()
    V = top.n_vertices
    a, b = top.edges[:, 0], top.edges[:, 1]
    ends = np.concatenate([a, b])
    semi = (es > 0) & (es < INFINITE)
    ssum = np.bincount(ends, weights=np.tile(np.where(semi, es, 0.0), 2), minlength=V)
    scnt = np.bincount(ends, weights=np.tile(semi, 2).astype(np.float64), minlength=V)
    valence = np.bincount(ends, minlength=V)

    def at(v):
        others = scnt[v] - 1.0
        avg = (ssum[v] - es) / np.where(others > 0, others, 1.0)
        mixed = np.where(others > 0, 0.75 * es + 0.25 * avg, es)
        out = np.where(valence[v] < 2, es, mixed) - 1.0
        out = np.maximum(out, 0.0)
        out = np.where(es >= INFINITE, INFINITE, out)
        return np.where(es <= 0, 0.0, out)

    return at(a), at(b)


def edge_weights(es: np.ndarray, child_a: np.ndarray, child_b: np.ndarray, chaikin: bool):
    """(E,) weight w of the crease rule in ``w (a + b) / 2 + (1 - w) E_smooth``."""
    full = es >= 1.0
    if chaikin:
        full |= (child_a > 0) & (child_b > 0)
    return np.where(es <= 0, 0.0, np.where(full, 1.0, np.clip(es, 0.0, 1.0)))


def _rules(vsharp, sharp_count):
    return np.where((vsharp > 0) | (sharp_count > 2), RULE_CORNER,
                    np.where(sharp_count == 2, RULE_CREASE, RULE_SMOOTH))


def vertex_points(v: np.ndarray, top: halfedge.Topology, state: State, child_a, child_b,
                  smooth: np.ndarray) -> np.ndarray:
    """New positions of the old vertices: the rules of the module docstring.

    v (V, d), smooth (V, d) the scheme's smooth rule for every vertex, child_a/child_b
    from :func:`child_edge_sharpness`.  Returns (V, d) float64.
    """
    V = len(v)
    es, vs = state.edge, state.vertex
    a, b = top.edges[:, 0], top.edges[:, 1]
    ends = np.concatenate([a, b])
    other = np.concatenate([b, a])
    cvs = decrement(vs)
    p_sharp = np.tile(es > 0, 2)
    c_sharp = np.concatenate([child_a, child_b]) > 0
    p_rule = _rules(vs, np.bincount(ends, weights=p_sharp.astype(np.float64), minlength=V))
    c_rule = _rules(cvs, np.bincount(ends, weights=c_sharp.astype(np.float64), minlength=V))
    if np.all(p_rule == RULE_SMOOTH):
        return smooth
    p_crease = 0.75 * v + 0.125 * halfedge.scatter_add(ends[p_sharp], v[other[p_sharp]], V)
    c_crease = 0.75 * v + 0.125 * halfedge.scatter_add(ends[c_sharp], v[other[c_sharp]], V)

    def mask(rule, crease):
        return np.where((rule == RULE_SMOOTH)[:, None], smooth,
                        np.where((rule == RULE_CREASE)[:, None], crease, v))

    P = mask(p_rule, p_crease)
    C = mask(c_rule, c_crease)
    # fractional weight: mean sharpness of the features that turn smooth in this step
    es2 = np.tile(es, 2)
    if state.chaikin:
        trans = (es2 > 0) & ~c_sharp
    else:
        trans = (es2 > 0) & (es2 <= 1.0)
    tsum = np.bincount(ends, weights=np.where(trans, es2, 0.0), minlength=V)
    tcnt = np.bincount(ends, weights=trans.astype(np.float64), minlength=V)
    vtrans = (vs > 0) & (cvs <= 0)
    tsum += np.where(vtrans, vs, 0.0)
    tcnt += vtrans
    w = np.minimum(np.where(tcnt > 0, tsum / np.where(tcnt > 0, tcnt, 1.0), 0.0), 1.0)
    blend = w[:, None] * P + (1.0 - w)[:, None] * C
    out = np.where((c_rule == p_rule)[:, None], P, blend)
    return np.where((p_rule == RULE_SMOOTH)[:, None], smooth, out)


def child_state(top: halfedge.Topology, child_top: halfedge.Topology, state: State,
                child_a, child_b, child_holes: np.ndarray) -> State:
    """Sharpness on the child topology.  Children number old vertices first (same
    indices), then one vertex per parent edge: a child edge joining old vertex u to the
    point of parent edge e is a half of e; every other child edge is new and smooth."""
    V, E = top.n_vertices, top.n_edges
    lo, hi = child_top.edges[:, 0], child_top.edges[:, 1]
    half = (lo < V) & (hi >= V) & (hi < V + E)
    e = np.where(half, hi - V, 0)
    s = np.where(lo == top.edges[e, 0], child_a[e], child_b[e]) if E else np.zeros(len(lo))
    es = np.where(half, s, 0.0)
    vs = np.zeros(child_top.n_vertices)
    vs[:V] = decrement(state.vertex)
    return State(es, vs, child_holes, state.chaikin)


def leftover_tags(top: halfedge.Topology, state: State, tags: Tags | None) -> Tags:
    """Tags that carry ``state`` (the sharpness left after some steps) on ``top``: the
    semi-sharp and sharp interior edges, the sharp vertices, and ``tags``' boundary mode,
    crease method and triangle rule.  Boundary and non-manifold edges are left out (they
    are sharpened again whenever the mesh is read), and so are holes (a written result
    leaves hole faces out).  Subdividing a mesh written with these tags continues the
    same surface, so k more steps equal k more levels at once (without holes)."""
    tags = tags or Tags()
    # interior edges of the faces that are kept (an edge of hole faces only is not written)
    kept_faces = np.bincount(top.corner_edge, weights=(~state.holes[top.corner_face]).astype(float),
                             minlength=top.n_edges)
    keep = (state.edge > 0) & (top.edge_face_count == 2) & (kept_faces == 2)
    corners = np.flatnonzero(state.vertex > 0)
    return Tags(top.edges[keep].copy(), state.edge[keep].copy(), corners,
                state.vertex[corners].copy(), np.zeros(0, np.int64), tags.boundary,
                tags.crease_method, tags.smooth_triangles)


_BOUNDARY_TAG = {"none": 0, "edge-and-corner": 1, "edge-only": 2}


def obj_tag_lines(tags: Tags) -> str:
    """``tags`` as OpenSubdiv ``t`` lines (polygon_io reads them back): one crease line per
    distinct sharpness, one corner line per distinct sharpness, then the options that
    differ from the defaults."""
    out = []
    for s in np.unique(tags.crease_sharpness):
        pairs = tags.creases[tags.crease_sharpness == s]
        out.append(f"t crease {2 * len(pairs)}/1/0 " + " ".join(map(str, pairs.ravel().tolist()))
                   + f" {float(s):.17g}")
    for s in np.unique(tags.corner_sharpness):
        vs = tags.corners[tags.corner_sharpness == s]
        out.append(f"t corner {len(vs)}/1/0 " + " ".join(map(str, vs.tolist()))
                   + f" {float(s):.17g}")
    if len(tags.holes):
        out.append(f"t hole {len(tags.holes)}/0/0 " + " ".join(map(str, tags.holes.tolist())))
    if tags.boundary != DEFAULT_BOUNDARY:
        out.append(f"t interpolateboundary 1/0/0 {_BOUNDARY_TAG[tags.boundary]}")
    if tags.crease_method == "chaikin":
        out.append("t creasemethod 0/0/1 chaikin")
    if tags.smooth_triangles:
        out.append("t smoothtriangles 0/0/1 smooth")
    return "".join(line + "\n" for line in out)


__all__ = ["leftover_tags", "obj_tag_lines", "INFINITE", "BOUNDARY_MODES", "CREASE_METHODS",
           "DEFAULT_BOUNDARY", "Tags",
           "make_tags", "State", "find_edges", "initial_state", "decrement",
           "child_edge_sharpness", "edge_weights", "vertex_points", "child_state"]
