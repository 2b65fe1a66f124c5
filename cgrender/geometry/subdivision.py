"""Subdivision surfaces for scenes and the command line: control meshes in, triangles out.

The schemes themselves are :mod:`~cgrender.geometry.loop` and
:mod:`~cgrender.geometry.catmull_clark` (arrays in, arrays out).  This module prepares
their input from mesh files and primitives and turns their output into the indexed
triangles the renderers take:

1. **Control mesh.**  OBJ files are read with their polygons and ``v`` indices as written
   (:func:`~cgrender.geometry.polygon_io.read_obj_polygons`): quads stay quads, and the
   file's vertex sharing is the topology.  Other formats (PLY, STL, OFF, glTF) go through
   :func:`~cgrender.geometry.mesh_io.load_mesh`, whose vertices are split at UV seams
   (STL even per triangle), so their positions are *welded*: vertices closer than
   ``WELD_REL_TOL`` times the bounding-box diagonal become one (positions are snapped to
   a grid of that size, so two vertices that close can in principle fall into different
   cells; vertices that are bit-for-bit copies, as seam splits are, always weld).
   Primitives are welded the same way (the box's 24 vertices become 8), and for
   Catmull-Clark their triangle pairs ``(a, b, c), (a, c, d)`` -- the way every primitive
   tessellates its grid cells -- are merged back into the quads ``(a, b, c, d)``.
2. **Subdivide.**  Loop needs triangles: polygon faces are fan-triangulated first.
   Catmull-Clark takes any polygons.  The number of resulting faces is checked before
   any work: at most ``MAX_FACES``.
3. **UVs** are face-varying and refined linearly (see ``subdivide_uvs`` in either
   scheme), so seams stay sharp and the texture is not smoothed.
4. **Triangles for rendering.**  Quads are split along (v0, v2): (v0, v1, v2),
   (v0, v2, v3).  Vertex normals are the area-weighted normals
   (:func:`~cgrender.geometry.normals.vertex_normals`) of the welded surface, so there
   is no shading seam where uvs are split; then vertices are split per distinct
   (position, uv) pair.  File normals are not used (the surface has moved).

Tags (:mod:`~cgrender.geometry.creases`): an OBJ file's OpenSubdiv ``t`` lines
(:mod:`~cgrender.geometry.polygon_io`) and a scene's ``subdivide`` keys
(:func:`combine_tags`) set creases, corners, the boundary mode and holes; hole faces are
left out of the result (their vertices stay, unreferenced, in files; rendering drops them).
Non-manifold control meshes are subdivided with their non-manifold edges and vertices
made infinitely sharp, as OpenSubdiv does.

Errors are :class:`~cgrender.errors.MeshError` (bad tags, too many faces, unreadable
file, every face a hole), carrying the scene location when one is given.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import Location, MeshError
from . import catmull_clark, creases, halfedge, loop
from .halfedge import Polygons
from .mesh_io import MeshData, load_mesh
from .normals import vertex_normals
from .polygon_io import PolygonMesh, read_obj_polygons

SCHEMES = ("loop", "catmull-clark")

#: Largest ``levels`` a scene or the CLI may ask for (each level multiplies faces by 4).
MAX_LEVELS = 6

#: Most faces (triangles for Loop, quads for Catmull-Clark) one subdivision may produce.
MAX_FACES = 2**24

#: Weld distance for control meshes from non-OBJ files and primitives, relative to the
#: bounding-box diagonal.
WELD_REL_TOL = 1e-9


def _tri_polygons(faces) -> Polygons:
    f = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    return Polygons(f.reshape(-1), np.arange(len(f) + 1, dtype=np.int64) * 3)


def weld(positions, faces, uvs=None, rel_tol: float = WELD_REL_TOL) -> PolygonMesh:
    """Merge coincident vertices of an indexed mesh (see the module docstring).

    Returns a PolygonMesh whose positions are the welded vertices in order of first
    appearance, whose polygons index them, and whose uvs (if given) stay per original
    vertex with ``uv_polygons`` = the original faces (so seams are kept face-varying).
    """
    pos = np.asarray(positions, dtype=np.float64)
    polys = faces if isinstance(faces, Polygons) else halfedge.as_polygons(faces, len(pos))
    if len(pos) == 0:
        return PolygonMesh(pos.reshape(0, 3), polys, None, None, [])
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    diag = float(np.linalg.norm(hi - lo))
    step = rel_tol * diag if diag > 0 else 1.0
    cells = np.round((pos - lo) / step).astype(np.int64)
    _, first, inverse = np.unique(cells, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    # renumber by first appearance, so welding an already-shared mesh changes nothing
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    vmap = rank[inverse]
    welded = Polygons(vmap[polys.indices], polys.offsets)
    rep = halfedge.faces_with_repeats(welded)
    if len(rep):
        raise MeshError(f"face {int(rep[0])} collapses when coincident vertices are welded "
                        f"({len(rep)} such faces): it has two corners at the same position")
    uv_polys = polys if uvs is not None else None
    uvs = None if uvs is None else np.asarray(uvs, dtype=np.float64)
    return PolygonMesh(pos[first[order]], welded, uvs, uv_polys, [])


def merge_quad_pairs(faces) -> tuple[np.ndarray, np.ndarray]:
    """Which consecutive triangles (a, b, c), (a, c, d) to merge into (a, b, c, d).

    Returns (merge, keep): ``merge`` (m,) bool marks the first triangle of each merged
    pair, ``keep`` (m,) bool the triangles that start an output face (all but the second
    of each pair).  Only an *isolated* pair is merged: in a fan of three or more
    triangles round one vertex (a cylinder cap, a sphere pole) every neighbouring pair
    matches the pattern, and those are left as triangles rather than paired up
    arbitrarily.
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    m = len(f)
    merge = np.zeros(m, dtype=bool)
    if m >= 2:
        t1, t2 = f[:-1], f[1:]
        cand = (t2[:, 0] == t1[:, 0]) & (t2[:, 1] == t1[:, 2]) & (t2[:, 2] != t1[:, 1])
        alone = ~np.r_[False, cand[:-1]] & ~np.r_[cand[1:], False]
        merge[:-1] = cand & alone
    keep = ~np.r_[False, merge[:-1]]
    return merge, keep


def _apply_merge(faces, merge, keep) -> Polygons:
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    quad = np.concatenate([f, np.zeros((len(f), 1), np.int64)], axis=1)
    quad[merge, 3] = f[np.flatnonzero(merge) + 1, 2]
    sizes = np.where(merge, 4, 3)[keep]
    mask = np.arange(4)[None, :] < sizes[:, None]
    return Polygons(quad[keep][mask], np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64))


def control_mesh_from_triangles(data: MeshData, quads: bool = False) -> PolygonMesh:
    """Welded control mesh of a triangle mesh; ``quads`` merges (a,b,c),(a,c,d) pairs."""
    faces = np.asarray(data.faces, dtype=np.int64)
    if quads:
        merge, keep = merge_quad_pairs(faces)
        polys = _apply_merge(faces, merge, keep)
    else:
        polys = _tri_polygons(faces)
    mesh = weld(data.positions, polys, data.uvs)
    return mesh._replace(warnings=list(data.warnings))


def read_control_mesh(path, *, location: Location | None = None) -> PolygonMesh:
    """A mesh file as a control mesh: OBJ polygons as written, other formats welded."""
    p = Path(path)
    if p.suffix.lower() == ".obj":
        return read_obj_polygons(p, location=location)
    return control_mesh_from_triangles(load_mesh(p, location=location))


def result_faces(mesh: PolygonMesh, scheme: str, levels: int) -> int:
    """How many faces ``levels`` steps of ``scheme`` make from ``mesh`` (no work done)."""
    sizes = mesh.polygons.sizes
    if levels == 0:
        return int(len(sizes)) if scheme == "catmull-clark" else int((sizes - 2).sum())
    if scheme == "loop":
        return loop.face_count(int((sizes - 2).sum()), levels)
    return catmull_clark.face_count(sizes, levels)


def combine_tags(base: creases.Tags | None, extra: dict | None) -> creases.Tags | None:
    """The file's tags (``base``) with a scene's ``subdivide`` keys on top.

    ``extra`` may hold ``creases`` [(a, b, s), ...] and ``corners`` [(v, s), ...] (added
    after the file's, so they win on the same edge or vertex), ``holes`` [f, ...] (added)
    and ``boundary``, ``crease_method``, ``smooth_triangles`` (replace the file's).
    """
    if not extra:
        return base
    b = base or creases.Tags()
    add = creases.make_tags(extra.get("creases", ()), extra.get("corners", ()),
                            extra.get("holes", ()))
    return creases.Tags(np.concatenate([b.creases, add.creases]),
                        np.concatenate([b.crease_sharpness, add.crease_sharpness]),
                        np.concatenate([b.corners, add.corners]),
                        np.concatenate([b.corner_sharpness, add.corner_sharpness]),
                        np.concatenate([b.holes, add.holes]),
                        extra.get("boundary") or b.boundary,
                        extra.get("crease_method") or b.crease_method,
                        b.smooth_triangles if extra.get("smooth_triangles") is None
                        else bool(extra["smooth_triangles"]))


def _drop(polys: Polygons, keep: np.ndarray) -> Polygons:
    sizes = polys.sizes[keep]
    corner_keep = np.repeat(keep, polys.sizes)
    return Polygons(polys.indices[corner_keep],
                    np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64))


def _without_holes(mesh: PolygonMesh, holes: np.ndarray) -> PolygonMesh:
    """The mesh with the faces marked in ``holes`` left out (vertices kept)."""
    if not holes.any():
        return mesh
    keep = ~holes
    if not keep.any():
        raise MeshError("every face is a hole: nothing is left to render")
    uv = None if mesh.uv_polygons is None else _drop(mesh.uv_polygons, keep)
    return mesh._replace(polygons=_drop(mesh.polygons, keep), uv_polygons=uv)


def subdivide_mesh(mesh: PolygonMesh, scheme: str, levels: int,
                   tags: creases.Tags | None = None) -> PolygonMesh:
    """``levels`` steps of ``scheme`` on a control mesh: Loop gives triangles,
    Catmull-Clark quads (levels 0: Loop triangulates, Catmull-Clark returns the mesh).

    ``tags`` (default: the mesh's own, e.g. an OBJ file's ``t`` lines) set creases,
    corners, boundary mode and holes (:mod:`~cgrender.geometry.creases`); hole faces are
    left out of the result.  For Loop the polygons are fan-triangulated first and a hole
    face's triangles are holes; ``smooth_triangles`` applies to Catmull-Clark only.
    The result's ``tags`` are the sharpness left on it (creases.leftover_tags; None
    without tags), so writing them with the mesh lets a later step continue."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown subdivision scheme {scheme!r}; "
                         f"choose from {', '.join(SCHEMES)}")
    if (isinstance(levels, bool) or not isinstance(levels, (int, np.integer))
            or not 0 <= levels <= MAX_LEVELS):
        raise MeshError(f"subdivision levels must be an integer in [0, {MAX_LEVELS}], "
                        f"got {levels!r}")
    n = result_faces(mesh, scheme, levels)
    if n > MAX_FACES:
        raise MeshError(f"{scheme} subdivision at {levels} levels would make {n:,} faces from "
                        f"{mesh.polygons.n_faces:,}; the limit is {MAX_FACES:,} (use fewer levels)")
    tags = tags if tags is not None else mesh.tags
    pos, polys, uvs, uv_polys = mesh.positions, mesh.polygons, mesh.uvs, mesh.uv_polygons
    warnings = list(mesh.warnings)
    if scheme == "loop":
        tris = halfedge.triangulate(polys)
        if tags is not None and len(tags.holes):
            # a control face's holes become its fan triangles' holes
            if np.any((tags.holes < 0) | (tags.holes >= polys.n_faces)):
                bad = int(tags.holes[(tags.holes < 0) | (tags.holes >= polys.n_faces)][0])
                raise MeshError(f"Loop subdivision: hole face {bad} does not exist "
                                f"({polys.n_faces} faces)")
            hole = np.zeros(polys.n_faces, bool)
            hole[tags.holes] = True
            tags = tags._replace(holes=np.flatnonzero(np.repeat(hole, polys.sizes - 2)))
        if tags is not None and tags.smooth_triangles:
            warnings.append("the 'smoothtriangles' rule applies to Catmull-Clark only; "
                            "ignored by Loop")
        if levels == 0:
            v, f, holes = loop.subdivide(pos, tris, 0, tags, with_holes=True)
            left = None if tags is None else tags._replace(holes=np.zeros(0, np.int64))
        else:
            v, f, holes, top, state = loop.subdivide(pos, tris, levels, tags, with_state=True)
            left = None if tags is None else creases.leftover_tags(top, state, tags)
        out = PolygonMesh(v, _tri_polygons(f), None, None, warnings, left)
        if uvs is not None:
            t, tf = loop.subdivide_uvs(uvs, halfedge.triangulate(uv_polys), levels)
            out = out._replace(uvs=t, uv_polygons=_tri_polygons(tf))
        return _without_holes(out, holes)
    if levels == 0:
        if tags is None:
            return mesh
        top = halfedge.build(polys, len(pos), checked=True)
        holes = creases.initial_state(top, tags, "Catmull-Clark subdivision").holes
        return _without_holes(mesh._replace(tags=tags._replace(holes=np.zeros(0, np.int64))),
                              holes)
    v, q, holes, top, state = catmull_clark.subdivide(pos, polys, levels, tags, with_state=True)
    left = None if tags is None else creases.leftover_tags(top, state, tags)
    quads = Polygons(q.reshape(-1), np.arange(len(q) + 1, dtype=np.int64) * 4)
    out = PolygonMesh(v, quads, None, None, warnings, left)
    if uvs is not None:
        t, tq = catmull_clark.subdivide_uvs(uvs, uv_polys, levels)
        out = out._replace(uvs=t, uv_polygons=Polygons(tq.reshape(-1), quads.offsets))
    return _without_holes(out, holes)


def render_mesh(mesh: PolygonMesh) -> MeshData:
    """Indexed triangles for the renderers (module docstring, step 4)."""
    tris = halfedge.triangulate(mesh.polygons)
    normals = vertex_normals(mesh.positions, tris)
    if mesh.uvs is None:
        used = np.zeros(len(mesh.positions), bool)
        used[tris.reshape(-1)] = True
        if not used.all():          # vertices of holes only: leave them out
            remap = np.cumsum(used) - 1
            return MeshData(np.ascontiguousarray(mesh.positions[used]),
                            remap[tris].astype(np.int32), normals[used], None,
                            list(mesh.warnings))
        return MeshData(np.ascontiguousarray(mesh.positions), tris.astype(np.int32), normals,
                        None, list(mesh.warnings))
    uv_tris = halfedge.triangulate(mesh.uv_polygons)
    key = tris.reshape(-1) * len(mesh.uvs) + uv_tris.reshape(-1)
    uniq, inverse = np.unique(key, return_inverse=True)
    pi, ti = uniq // len(mesh.uvs), uniq % len(mesh.uvs)
    return MeshData(mesh.positions[pi], inverse.reshape(-1, 3).astype(np.int32), normals[pi],
                    mesh.uvs[ti], list(mesh.warnings))


def _located(fn, location):
    try:
        return fn()
    except MeshError as e:
        if e.location is None and location is not None:
            raise MeshError(e.message, location=location, key=e.key) from None
        raise


def subdivide_mesh_file(path, scheme: str, levels: int, *, tags: dict | None = None,
                        location: Location | None = None) -> MeshData:
    """Read a mesh file as a control mesh, subdivide it, return render-ready triangles.
    The file's own tags apply, with ``tags`` (see :func:`combine_tags`) on top."""
    def run():
        mesh = read_control_mesh(path, location=location)
        return render_mesh(subdivide_mesh(mesh, scheme, levels, combine_tags(mesh.tags, tags)))
    return _located(run, location)


def subdivide_primitive(data: MeshData, scheme: str, levels: int, *, tags: dict | None = None,
                        location: Location | None = None) -> MeshData:
    """Subdivide a tessellated primitive (welded; quads restored for Catmull-Clark);
    ``tags`` index the welded control mesh's vertices and faces."""
    return _located(lambda: render_mesh(subdivide_mesh(
        control_mesh_from_triangles(data, quads=scheme == "catmull-clark"), scheme, levels,
        combine_tags(None, tags))), location)
