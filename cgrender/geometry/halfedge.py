"""Edge and half-edge topology of polygon meshes, built by sorting (vectorised numpy).

The subdivision schemes (:mod:`~cgrender.geometry.loop`,
:mod:`~cgrender.geometry.catmull_clark`) need, for every edge, its two end vertices and
the faces on either side, and, for every vertex, its valence and whether it lies on the
boundary.  All of it comes out of one ``argsort`` of the edge keys, so building the
topology of a million-face mesh costs a few tenths of a second and no Python loop runs
per face.

Representation
--------------
Polygons of mixed sizes are stored flat (:class:`Polygons`)::

    indices : (C,) int64   the corners of all faces, face after face, in their winding order
    offsets : (F + 1,) int64   face f owns corners offsets[f] .. offsets[f + 1] - 1

A corner ``c`` is also the *half-edge* that leaves it: it runs from vertex
``indices[c]`` to ``indices[next[c]]``, where ``next`` is the following corner of the same
face (cyclically).  Edges are the distinct unordered vertex pairs ``(lo, hi)``, lo < hi,
numbered in increasing order of the key ``lo * V + hi``::

        indices[prev[c]]                    corner c, face f
              \\                                 |
               \\   face f                       v
        indices[c] ---- half-edge c ----> indices[next[c]]
                     (edge corner_edge[c])

The half-edges of edge e are ``edge_halfedges[edge_offsets[e] : edge_offsets[e + 1]]``
(1 on a boundary edge, 2 on an interior edge of a manifold, more on a non-manifold one).
``twin[c]`` is the other half-edge of an interior edge, or -1.

Manifold meshes
---------------
A mesh is a (possibly bounded) 2-manifold when every edge has one or two faces and the
faces around every vertex form a single *fan*: a closed cycle (an interior vertex) or one
open strip whose two end edges are boundary edges (a boundary vertex).  Fans are counted
by a union-find over corners, linking the two corners at each end of every interior edge,
so the check does not depend on consistent orientation (a Möbius strip is a manifold
too).  :func:`require_manifold` raises :class:`~cgrender.errors.MeshError` naming the first
offending edge or vertex.  Unreferenced vertices are allowed (they have no fan).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..core.jit import jit
from ..errors import MeshError


class Polygons(NamedTuple):
    """Faces of any sizes, stored flat.

    indices : (C,) int64, corners of face f are indices[offsets[f]:offsets[f + 1]]
    offsets : (F + 1,) int64, offsets[0] = 0, strictly increasing by at least 3
    """

    indices: np.ndarray
    offsets: np.ndarray

    @property
    def n_faces(self) -> int:
        return len(self.offsets) - 1

    @property
    def sizes(self) -> np.ndarray:
        return np.diff(self.offsets)

    def face(self, f: int) -> np.ndarray:
        return self.indices[self.offsets[f]:self.offsets[f + 1]]

    def as_array(self) -> np.ndarray:
        """(F, k) int64 when every face has k corners; ValueError otherwise."""
        sizes = self.sizes
        if len(sizes) == 0:
            return np.zeros((0, 3), np.int64)
        if not np.all(sizes == sizes[0]):
            raise ValueError("the faces have different sizes; no (F, k) array form")
        return self.indices.reshape(-1, int(sizes[0]))


def as_polygons(faces, n_vertices: int | None = None, what: str = "faces") -> Polygons:
    """Faces in any accepted form -> :class:`Polygons`, checked.

    ``faces`` is a :class:`Polygons`, an (F, k) integer array (k >= 3) or a sequence of
    index sequences of any lengths >= 3.  With ``n_vertices`` every index must lie in
    [0, n_vertices).  A face that repeats a vertex is rejected (its "edge" from a vertex
    to itself has no meaning for subdivision).  All failures are MeshError.
    """
    if isinstance(faces, Polygons):
        idx = np.ascontiguousarray(faces.indices, dtype=np.int64)
        off = np.ascontiguousarray(faces.offsets, dtype=np.int64)
    else:
        arr = faces
        if not isinstance(arr, np.ndarray):
            try:
                arr = np.asarray(faces)
            except (ValueError, TypeError):    # ragged: numpy will not make an array of it
                arr = None
        if arr is not None and arr.ndim == 2 and arr.dtype != object:
            rows, k = arr.shape
            idx = _integers(arr.reshape(-1), what)
            off = np.arange(rows + 1, dtype=np.int64) * k
        else:
            try:
                seqs = list(faces)
                sizes = np.fromiter((len(s) for s in seqs), dtype=np.int64, count=len(seqs))
                idx = _integers(np.asarray([i for s in seqs for i in s]), what)
            except (TypeError, ValueError):
                raise MeshError(f"{what}: expected an (F, k) integer array or a sequence of "
                                "index sequences") from None
            off = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    sizes = np.diff(off)
    if len(off) == 0 or off[0] != 0 or (len(sizes) and sizes.min() < 3) or off[-1] != len(idx):
        bad = np.flatnonzero(sizes < 3)
        detail = f" (face {bad[0]} has {sizes[bad[0]]})" if len(bad) else ""
        raise MeshError(f"{what}: every face needs at least 3 corners{detail}")
    if len(idx):
        lo, hi = int(idx.min()), int(idx.max())
        if lo < 0 or (n_vertices is not None and hi >= n_vertices):
            limit = n_vertices if n_vertices is not None else hi + 1
            c = int(np.flatnonzero((idx < 0) | (idx >= limit))[0])
            f = int(np.searchsorted(off, c, side="right") - 1)
            span = "[0, n)" if n_vertices is None else f"[0, {n_vertices})"
            raise MeshError(f"{what}: face {f} has a vertex index outside {span}: "
                            f"{idx[off[f]:off[f + 1]].tolist()}")
        rep = faces_with_repeats(Polygons(idx, off))
        if len(rep):
            f = int(rep[0])
            raise MeshError(f"{what}: face {f} uses a vertex more than once: "
                            f"{idx[off[f]:off[f + 1]].tolist()}")
    return Polygons(idx, off)


def faces_with_repeats(polys: Polygons) -> np.ndarray:
    """Indices of the faces that list some vertex twice (sorted, int64)."""
    idx, off = polys.indices, polys.offsets
    if len(idx) == 0:
        return np.zeros(0, np.int64)
    corner_face = np.repeat(np.arange(len(off) - 1, dtype=np.int64), np.diff(off))
    key = corner_face * (int(idx.max()) + 1) + idx
    key.sort()
    dup = np.flatnonzero(key[1:] == key[:-1])
    return np.unique(key[dup] // (int(idx.max()) + 1))


def _integers(a: np.ndarray, what: str) -> np.ndarray:
    """Integer-valued indices as int64 (floats like 3.0 pass; 3.5 and text do not)."""
    if a.size == 0:
        return np.zeros(0, np.int64)
    if np.issubdtype(a.dtype, np.integer):
        return np.ascontiguousarray(a, dtype=np.int64)
    if a.dtype == bool or not np.issubdtype(a.dtype, np.number):
        raise MeshError(f"{what}: vertex indices must be integers, got {a.dtype}")
    if not np.all(np.isfinite(a)) or not np.all(a == np.round(a)):
        raise MeshError(f"{what}: vertex indices must be integers")
    return a.astype(np.int64)


class Topology(NamedTuple):
    """Edges and half-edges of a polygon mesh (see the module docstring).

    n_vertices     : int, V (vertices need not all be referenced)
    polygons       : Polygons, the faces (F faces, C corners)
    corner_face    : (C,) int64, the face of each corner
    next, prev     : (C,) int64, the following / preceding corner in the same face
    edges          : (E, 2) int64, unique undirected edges (lo, hi), lo < hi, sorted
    corner_edge    : (C,) int64, the edge of half-edge c (indices[c] -> indices[next[c]])
    edge_offsets   : (E + 1,) int64, CSR offsets into edge_halfedges
    edge_halfedges : (C,) int64, the half-edges of each edge, grouped by edge
    edge_face_count: (E,) int64, number of half-edges (faces) on each edge
    twin           : (C,) int64, the other half-edge of an edge with exactly two, else -1
    """

    n_vertices: int
    polygons: Polygons
    corner_face: np.ndarray
    next: np.ndarray
    prev: np.ndarray
    edges: np.ndarray
    corner_edge: np.ndarray
    edge_offsets: np.ndarray
    edge_halfedges: np.ndarray
    edge_face_count: np.ndarray
    twin: np.ndarray

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    @property
    def n_faces(self) -> int:
        return self.polygons.n_faces


def build(faces, n_vertices: int | None = None, *, checked: bool = False) -> Topology:
    """The :class:`Topology` of ``faces`` (any form :func:`as_polygons` accepts).

    ``n_vertices`` defaults to max index + 1.  ``checked=True`` skips the validation of
    ``faces`` (for meshes this package has just built).  Cost: one argsort of the C
    half-edge keys, O(C log C).
    """
    if checked and isinstance(faces, Polygons):
        polys = faces
    else:
        polys = as_polygons(faces, n_vertices)
    idx, off = polys.indices, polys.offsets
    if n_vertices is None:
        n_vertices = int(idx.max()) + 1 if len(idx) else 0
    n_vertices = int(n_vertices)
    C = len(idx)
    sizes = np.diff(off)
    corner_face = np.repeat(np.arange(len(sizes), dtype=np.int64), sizes)
    ar = np.arange(C, dtype=np.int64)
    nxt = ar + 1
    prv = ar - 1
    if C:
        nxt[off[1:] - 1] = off[:-1]
        prv[off[:-1]] = off[1:] - 1
    a, b = idx, idx[nxt]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * max(n_vertices, 1) + hi
    order = np.argsort(key)     # keys are unique per edge: stability is not needed
    sk = key[order]
    start = np.ones(C, dtype=bool)
    if C:
        start[1:] = sk[1:] != sk[:-1]
    first = np.flatnonzero(start)
    corner_edge = np.empty(C, dtype=np.int64)
    corner_edge[order] = np.cumsum(start) - 1
    edges = np.stack([lo[order[first]], hi[order[first]]], axis=1)
    edge_offsets = np.append(first, C).astype(np.int64)
    count = np.diff(edge_offsets)
    twin = np.full(C, -1, dtype=np.int64)
    two = first[count == 2]
    twin[order[two]] = order[two + 1]
    twin[order[two + 1]] = order[two]
    return Topology(n_vertices, polys, corner_face, nxt, prv, edges, corner_edge,
                    edge_offsets, order.astype(np.int64), count, twin)


# ------------------------------------------------------------------ queries


def boundary_edges(top: Topology) -> np.ndarray:
    """(E,) bool: edges with exactly one face."""
    return top.edge_face_count == 1


def boundary_vertices(top: Topology) -> np.ndarray:
    """(V,) bool: vertices on at least one boundary edge."""
    out = np.zeros(top.n_vertices, dtype=bool)
    out[top.edges[boundary_edges(top)].ravel()] = True
    return out


def valence(top: Topology) -> np.ndarray:
    """(V,) int64: number of distinct edges at each vertex (0 for unreferenced ones)."""
    return np.bincount(top.edges.ravel(), minlength=top.n_vertices).astype(np.int64)


def vertex_face_count(top: Topology) -> np.ndarray:
    """(V,) int64: number of face corners at each vertex."""
    return np.bincount(top.polygons.indices, minlength=top.n_vertices).astype(np.int64)


def vertex_rings(top: Topology) -> tuple[np.ndarray, np.ndarray]:
    """One-rings as CSR: ``ring[offsets[v]:offsets[v + 1]]`` are v's edge neighbours,
    in increasing index order (unordered around v).  offsets (V + 1,), ring (2E,)."""
    src = top.edges.ravel()
    dst = top.edges[:, ::-1].ravel()
    order = np.lexsort((dst, src))
    offsets = np.zeros(top.n_vertices + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=top.n_vertices), out=offsets[1:])
    return offsets, dst[order]


def referenced_vertices(top: Topology) -> np.ndarray:
    """(V,) bool: vertices some face uses."""
    out = np.zeros(top.n_vertices, dtype=bool)
    out[top.polygons.indices] = True
    return out


def euler_characteristic(top: Topology) -> int:
    """chi = V - E + F over referenced vertices (2 for a sphere, 0 for a torus, 1 for a disk)."""
    return int(referenced_vertices(top).sum()) - top.n_edges + top.n_faces


def is_closed(top: Topology) -> bool:
    """Every edge has exactly two faces."""
    return bool(np.all(top.edge_face_count == 2))


def is_oriented(top: Topology) -> bool:
    """Every interior edge is traversed in opposite directions by its two faces."""
    h = np.flatnonzero(top.twin >= 0)
    idx = top.polygons.indices
    return bool(np.all(idx[h] != idx[top.twin[h]]))


@jit
def _scatter_add(index, rows, n):
    out = np.zeros((n, rows.shape[1]))
    for i in range(index.shape[0]):
        j = index[i]
        for c in range(rows.shape[1]):
            out[j, c] += rows[i, c]
    return out


def scatter_add(index, rows, n: int) -> np.ndarray:
    """out[j] = sum of rows[i] over i with index[i] == j: (n, d) float64.

    One serial pass (a compiled kernel: about 3x faster than one ``np.bincount`` per
    column); the sums run in index order, so results do not depend on threads.
    """
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    if rows.ndim == 1:
        rows = rows[:, None]
    return _scatter_add(np.ascontiguousarray(index, dtype=np.int64), rows, int(n))


@jit
def _union_find_labels(n, link_a, link_b):
    """Connected components of n nodes under the given links: a root label per node."""
    parent = np.arange(n)
    for i in range(len(link_a)):
        x = link_a[i]
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        y = link_b[i]
        while parent[y] != y:
            parent[y] = parent[parent[y]]
            y = parent[y]
        if x < y:
            parent[y] = x
        elif y < x:
            parent[x] = y
    for i in range(n):
        x = i
        while parent[x] != x:
            x = parent[x]
        parent[i] = x
    return parent


def vertex_fans(top: Topology) -> np.ndarray:
    """(V,) int64: the number of face fans around each vertex (1 on a manifold, 0 when
    unreferenced).  Corners at a vertex are joined when their faces share an edge at it
    (for interior edges with exactly two faces), whichever way the faces are oriented."""
    idx, nxt, twin = top.polygons.indices, top.next, top.twin
    h1 = np.flatnonzero(twin >= 0)
    h1 = h1[h1 < twin[h1]]
    h2 = twin[h1]
    same = idx[h1] == idx[h2]        # both faces run a -> b: an orientation flip
    # corner at the start vertex of h1 pairs with h2's corner at the same vertex
    a1, b1 = h1, nxt[h1]
    a2 = np.where(same, h2, nxt[h2])
    b2 = np.where(same, nxt[h2], h2)
    link_a = np.concatenate([a1, b1])
    link_b = np.concatenate([a2, b2])
    labels = _union_find_labels(len(idx), link_a, link_b)
    pairs = np.unique(idx * len(idx) + labels) if len(idx) else np.zeros(0, np.int64)
    return np.bincount(pairs // max(len(idx), 1), minlength=top.n_vertices).astype(np.int64)


def require_manifold(top: Topology, what: str = "the mesh") -> None:
    """Raise MeshError unless every edge has 1 or 2 faces and every vertex one fan."""
    bad = np.flatnonzero(top.edge_face_count > 2)
    if len(bad):
        e = int(bad[0])
        a, b = (int(x) for x in top.edges[e])
        raise MeshError(f"{what}: non-manifold edge ({a}, {b}) is shared by "
                        f"{int(top.edge_face_count[e])} faces ({len(bad)} such edges); "
                        "subdivision needs every edge on one or two faces")
    fans = vertex_fans(top)
    bad = np.flatnonzero(fans > 1)
    if len(bad):
        v = int(bad[0])
        raise MeshError(f"{what}: non-manifold vertex {v}: its faces form {int(fans[v])} "
                        f"separate fans ({len(bad)} such vertices); subdivision needs the "
                        "faces around each vertex to form one disk or half-disk")


def triangulate(polys: Polygons) -> np.ndarray:
    """Fan triangulation (c0, c_i, c_i+1) of every face: (sum(sizes - 2), 3) int64.

    Triangles keep the faces' winding and come face after face (a quad (a, b, c, d)
    becomes (a, b, c), (a, c, d)).
    """
    idx, off = polys.indices, polys.offsets
    sizes = np.diff(off)
    ntri = sizes - 2
    face = np.repeat(np.arange(len(sizes), dtype=np.int64), ntri)
    first_tri = np.concatenate([[0], np.cumsum(ntri)[:-1]]) if len(sizes) else np.zeros(0, np.int64)
    i = np.arange(int(ntri.sum()), dtype=np.int64) - np.repeat(first_tri, ntri) + 1
    base = off[:-1][face]
    return np.stack([idx[base], idx[base + i], idx[base + i + 1]], axis=1)
