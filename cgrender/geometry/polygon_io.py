"""Polygon meshes in and out of files, keeping quads and n-gons (no trimesh).

:func:`cgrender.geometry.mesh_io.load_mesh` fan-triangulates every polygon and splits
vertices at UV seams.  Catmull-Clark subdivision needs the
faces as the modeller wrote them and the true vertex sharing, so this module reads the
``v`` / ``vt`` / ``f`` lines of an OBJ file itself and writes subdivided meshes back as
OBJ or PLY.

Reading (:func:`read_obj_polygons`)
-----------------------------------
- The file is parsed by :func:`cgrender.geometry.obj.read_obj`, the same reader the
  render path uses (negative indices, every ``f`` form, ``\\`` continuation).  Here only
  ``v`` / ``vt`` / ``f`` are used: normals, colours, groups and materials are ignored and
  all groups and objects form one mesh.
- Vertex sharing is exactly the file's ``v`` indices: nothing is welded or dropped, so
  unreferenced vertices stay (subdivision leaves them alone).
- Texture coordinates are face-varying: ``uv_polygons`` holds, face for face, the ``vt``
  index of each corner.  If some corners have no ``vt`` the uvs are dropped with a
  warning.
- OpenSubdiv's tag statements ``t name nint/nfloat/nstring ints... floats...
  strings...`` (the syntax of its ``regression/shapes`` files) become
  :class:`~cgrender.geometry.creases.Tags`, with the meaning OpenSubdiv's shape reader
  gives them.  Vertex and face indices in tags are 0-based::

      t crease 2/1/0 0 1 2.5          edge (0, 1) gets sharpness 2.5; more pairs may
                                      follow; with several floats, pair k (integers 2k,
                                      2k + 1) takes float number 2k, as OpenSubdiv reads it
      t corner 1/1/0 4 10             vertex 4 gets corner sharpness 10 (infinite)
      t hole 2/0/0 3 7                faces 3 and 7 are holes
      t interpolateboundary 1/0/0 1   0 none, 1 edge-and-corner, 2 edge-only
      t creasemethod 0/0/1 chaikin    "normal" (uniform) or "chaikin"
      t smoothtriangles 0/0/1 smooth  "catmark" or "smooth" (Catmull-Clark only)

  Negative sharpness counts as 0 and 10 or more is infinitely sharp.  A crease that is
  not an edge, a corner or hole outside the mesh, or a malformed tag is an error; a tag
  OpenSubdiv would ignore (an unknown name, a bad ``interpolateboundary`` value) is
  ignored with a warning.  No tag: ``tags`` is None (the defaults of creases.Tags).
- Errors (:class:`~cgrender.errors.MeshError`, naming the file and line): unreadable
  file, a number that does not parse, an index of 0 or out of range, a face with fewer
  than 3 corners, a non-finite coordinate used by a face, no faces at all, a bad tag.

Writing (:func:`write_mesh`, by suffix)
---------------------------------------
- ``.obj``: ``v`` lines (``%.17g``, so float64 round-trips exactly), ``vt`` lines,
  ``f i/t ...`` (1-based) in face order, and the tags, if any, as ``t`` lines.
- ``.ply``: binary little-endian; vertex ``x y z`` as double, face ``vertex_indices``
  (uchar count, int indices) and, with uvs, the face-corner ``texcoord`` list (uchar
  count, float u v u v ...: MeshLab's wedge texture coordinates, which keep seams).
  Faces of mixed sizes are valid PLY, but trimesh (5.2.4) misreads binary face lists of
  mixed lengths: write OBJ for those (subdivided meshes are all triangles or all quads).
- Written to a temporary file in the target folder and renamed into place, so a failed
  write never leaves a partial file; missing parent folders are created.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..core.atomic import atomic_target
from ..errors import Location, MeshError
from . import creases, halfedge
from .halfedge import Polygons, as_polygons, faces_with_repeats
from .obj import BAD, NONE, ObjData, read_obj

WRITE_SUFFIXES = (".obj", ".ply")


class PolygonMesh(NamedTuple):
    """A polygon mesh with optional face-varying uvs.

    positions   : (n, 3) float64
    polygons    : Polygons, vertex indices of each face (counter-clockwise from the front)
    uvs         : (t, 2) float64 or None (OBJ convention: v up)
    uv_polygons : Polygons or None, uv indices of each face corner (same sizes as polygons)
    warnings    : list[str]
    tags        : creases.Tags or None, OpenSubdiv ``t`` tags read from an OBJ file
    """

    positions: np.ndarray
    polygons: Polygons
    uvs: np.ndarray | None
    uv_polygons: Polygons | None
    warnings: list
    tags: creases.Tags | None = None


def _fail(p: Path, reason: str, line: int | None = None, location: Location | None = None):
    where = f"{p}:{line}" if line is not None else str(p)
    return MeshError(f"mesh file {where}: {reason}", location=location)


def _corner_error(p: Path, d: ObjData, c: int, location) -> MeshError:
    """The message for invalid face corner c (re-reads its line: error path only)."""
    face = int(np.searchsorted(d.offsets, c, side="right") - 1)
    line_no = int(d.face_line[face])
    lines = p.read_text(encoding="utf-8", errors="replace").split("\n")
    parts = lines[line_no - 1].split("#", 1)[0].split()[1:]
    if len(parts) < 3:
        return _fail(p, f"a face needs at least 3 corners, got {len(parts)}", line_no, location)
    tok = parts[c - d.offsets[face]] if c - d.offsets[face] < len(parts) else "?"
    fields = tok.split("/")
    try:
        [int(x) for x in fields if x] and int(fields[0])
    except ValueError:
        return _fail(p, f"cannot parse the face corner {tok!r}", line_no, location)
    heads = [ln.split(None, 1)[0] if ln.split() else "" for ln in lines[: line_no - 1]]
    if d.corner_v[c] == BAD:
        return _fail(p, f"face corner {tok!r} refers to a vertex that does not exist "
                        f"({heads.count('v')} 'v' lines before it)", line_no, location)
    return _fail(p, f"face corner {tok!r} refers to a texture coordinate that does not "
                    f"exist ({heads.count('vt')} 'vt' lines before it)", line_no, location)


def read_obj_polygons(path, *, location: Location | None = None) -> PolygonMesh:
    """Read an OBJ file's polygons as written (see the module docstring)."""
    p = Path(os.path.abspath(os.path.expanduser(os.fspath(path))))
    d = read_obj(p, location=location)
    if len(d.face_line) == 0:
        raise _fail(p, "has no faces", location=location)
    bad = np.flatnonzero(d.corner_v == BAD)
    if len(bad):
        raise _corner_error(p, d, int(bad[0]), location)
    v_idx, t_idx, offsets = d.corner_v, d.corner_t, d.offsets
    pos = d.positions
    warnings: list[str] = []

    used = np.zeros(len(pos), dtype=bool)
    used[v_idx] = True
    nonfinite = np.flatnonzero(used & ~np.all(np.isfinite(pos), axis=1))
    if len(nonfinite):
        raise _fail(p, f"vertex {nonfinite[0] + 1} used by a face has a non-finite coordinate",
                    location=location)

    uvs = uv_polys = None
    has_t = t_idx != NONE
    if has_t.any():
        if not has_t.all():
            warnings.append(f"{int((~has_t).sum())} face corners have no texture coordinate: "
                            "the file's texture coordinates are not used")
        else:
            bad = np.flatnonzero(t_idx == BAD)
            if len(bad):
                raise _corner_error(p, d, int(bad[0]), location)
            uvs = d.texcoords
            if not np.all(np.isfinite(uvs[t_idx])):
                warnings.append("non-finite texture coordinates replaced by 0")
                uvs = np.where(np.isfinite(uvs), uvs, 0.0)
            uv_polys = Polygons(t_idx, offsets)
    polys = Polygons(v_idx, offsets)
    rep = faces_with_repeats(polys)
    if len(rep):
        f = int(rep[0])
        raise _fail(p, f"a face uses a vertex more than once ({len(rep)} such faces)",
                    int(d.face_line[f]), location)
    tags = _read_tags(p, d.tags, polys, len(pos), warnings, location) if d.tags else None
    return PolygonMesh(pos, polys, uvs, uv_polys, warnings, tags)


_BOUNDARY_CODES = {0: "none", 1: "edge-and-corner", 2: "edge-only"}
_CREASE_METHODS = {"normal": "uniform", "chaikin": "chaikin"}
_TRIANGLE_RULES = {"catmark": False, "smooth": True}


def _read_tags(p: Path, lines, polys: Polygons, n_vertices: int, warnings: list,
               location) -> creases.Tags:
    """OpenSubdiv's ``t`` statements (module docstring) -> creases.Tags."""
    cr, crs, co, cos, holes = [], [], [], [], []
    boundary, method, smooth_tri = creases.DEFAULT_BOUNDARY, "uniform", False
    top = None
    for number, parts in lines:
        def bad(reason):
            return _fail(p, f"tag {' '.join(parts[:1]) or '(no name)'!r}: {reason}", number,  # noqa: B023
                         location)
        if len(parts) < 2:
            raise bad("expected 't name nint/nfloat/nstring arguments...'")
        name, counts = parts[0], parts[1].split("/")
        try:
            nint, nfloat, nstring = (int(c) for c in counts)
        except ValueError:
            raise bad(f"expected the argument counts as nint/nfloat/nstring, "
                      f"got {parts[1]!r}") from None
        args = parts[2:]
        if min(nint, nfloat, nstring) < 0 or len(args) < nint + nfloat + nstring:
            raise bad(f"declares {nint}/{nfloat}/{nstring} arguments but has {len(args)}")
        try:
            ints = [int(a) for a in args[:nint]]
            floats = [float(a) for a in args[nint:nint + nfloat]]
        except ValueError:
            raise bad("an integer or float argument does not parse") from None
        strings = args[nint + nfloat:nint + nfloat + nstring]
        if name in ("crease", "corner"):
            if not floats:
                raise bad("needs a sharpness (one float, or one per element)")
            step = 2 if name == "crease" else 1
            for j in range(0, nint - step + 1, step):
                # OpenSubdiv's shape reader: floatargs[j] when several are given, where j is
                # the index of the element's first integer, else the one value
                if len(floats) > 1 and j >= len(floats):
                    raise bad(f"has {len(floats)} sharpness values; element {j // step} has none")
                sharp = max(0.0, floats[j] if len(floats) > 1 else floats[0])
                if name == "corner":
                    if not 0 <= ints[j] < n_vertices:
                        raise bad(f"vertex {ints[j]} does not exist ({n_vertices} vertices)")
                    co.append(ints[j])
                    cos.append(sharp)
                else:
                    if top is None:
                        top = halfedge.build(polys, n_vertices, checked=True)
                    if creases.find_edges(top, [ints[j:j + 2]])[0] < 0:
                        raise bad(f"({ints[j]}, {ints[j + 1]}) is not an edge of the mesh")
                    cr.append(ints[j:j + 2])
                    crs.append(sharp)
        elif name == "hole":
            for f in ints:
                if not 0 <= f < polys.n_faces:
                    raise bad(f"face {f} does not exist ({polys.n_faces} faces)")
            holes += ints
        elif name == "interpolateboundary":
            if nint != 1 or ints[0] not in _BOUNDARY_CODES:
                warnings.append(f"{p}:{number}: 'interpolateboundary' needs one integer "
                                "0, 1 or 2; tag ignored")
            else:
                boundary = _BOUNDARY_CODES[ints[0]]
        elif name == "creasemethod":
            if not strings or strings[0] not in _CREASE_METHODS:
                warnings.append(f"{p}:{number}: 'creasemethod' takes \"normal\" or "
                                "\"chaikin\"; tag ignored")
            else:
                method = _CREASE_METHODS[strings[0]]
        elif name == "smoothtriangles":
            if not strings or strings[0] not in _TRIANGLE_RULES:
                warnings.append(f"{p}:{number}: 'smoothtriangles' takes \"catmark\" or "
                                "\"smooth\"; tag ignored")
            else:
                smooth_tri = _TRIANGLE_RULES[strings[0]]
        else:
            warnings.append(f"{p}:{number}: tag {name!r} is not supported; ignored")
    return creases.Tags(np.asarray(cr, np.int64).reshape(-1, 2), np.asarray(crs, np.float64),
                        np.asarray(co, np.int64), np.asarray(cos, np.float64),
                        np.asarray(holes, np.int64), boundary, method, smooth_tri)


# ---------------------------------------------------------------------- writing


_atomic = atomic_target      # the one implementation: cgrender.core.atomic


def _faces_text(prefix: str, polys: Polygons, uv_polys: Polygons | None) -> str:
    """'f a/t b/t ...' lines, 1-based, grouped by nothing: face order is kept."""
    idx = polys.indices + 1
    if uv_polys is not None:
        tokens = np.char.add(np.char.add(idx.astype(str), "/"), (uv_polys.indices + 1).astype(str))
    else:
        tokens = idx.astype(str)
    sizes = polys.sizes
    if len(sizes) and np.all(sizes == sizes[0]):
        k = int(sizes[0])
        rows = tokens.reshape(-1, k)
        lines = rows[:, 0]
        for j in range(1, k):
            lines = np.char.add(np.char.add(lines, " "), rows[:, j])
        return "".join(prefix + s + "\n" for s in lines.tolist())
    off = polys.offsets
    tl = tokens.tolist()
    return "".join(prefix + " ".join(tl[off[f]:off[f + 1]]) + "\n" for f in range(len(sizes)))


def write_obj(path, positions, faces, uvs=None, uv_faces=None, header: str = "",
              tags: creases.Tags | None = None) -> None:
    """Write an OBJ file atomically (see the module docstring); ``tags`` become
    OpenSubdiv ``t`` lines after the faces."""
    path = Path(path)
    polys = as_polygons(faces, len(positions))
    uv_polys = None if uvs is None else as_polygons(uv_faces if uv_faces is not None else faces,
                                                    len(uvs))
    with _atomic(path) as tmp, open(tmp, "w", encoding="utf-8") as out:
        for line in header.splitlines():
            out.write(f"# {line}\n")
        np.savetxt(out, np.asarray(positions, np.float64).reshape(-1, 3), fmt="v %.17g %.17g %.17g")
        if uvs is not None:
            np.savetxt(out, np.asarray(uvs, np.float64).reshape(-1, 2), fmt="vt %.17g %.17g")
        out.write(_faces_text("f ", polys, uv_polys))
        if tags is not None:
            out.write(creases.obj_tag_lines(tags))


def write_ply(path, positions, faces, uvs=None, uv_faces=None, comment: str = "") -> None:
    """Write a binary little-endian PLY file atomically (see the module docstring)."""
    path = Path(path)
    pos = np.asarray(positions, np.float64).reshape(-1, 3)
    polys = as_polygons(faces, len(pos))
    uv_polys = None if uvs is None else as_polygons(uv_faces if uv_faces is not None else faces,
                                                    len(uvs))
    sizes = polys.sizes
    if len(sizes) and sizes.max() > 255:
        raise MeshError(f"PLY output: a face has {int(sizes.max())} corners (at most 255)")
    head = ["ply", "format binary_little_endian 1.0"]
    head += [f"comment {line}" for line in comment.splitlines()]
    head += [f"element vertex {len(pos)}", "property double x", "property double y",
             "property double z", f"element face {polys.n_faces}",
             "property list uchar int vertex_indices"]
    if uv_polys is not None:
        head.append("property list uchar float texcoord")
    head.append("end_header")
    # face records of mixed sizes, packed byte by byte in face order
    corner_bytes = 4 + (8 if uv_polys is not None else 0)
    fixed = 1 + (1 if uv_polys is not None else 0)
    rec_len = fixed + corner_bytes * sizes
    start = np.concatenate([[0], np.cumsum(rec_len)])[:-1]
    buf = np.zeros(int(rec_len.sum()), dtype=np.uint8)
    buf[start] = sizes.astype(np.uint8)
    corner_face = np.repeat(np.arange(len(sizes)), sizes)
    local = np.arange(len(polys.indices)) - polys.offsets[:-1][corner_face]
    idx_at = start[corner_face] + 1 + 4 * local
    idx_bytes = polys.indices.astype("<i4").view(np.uint8).reshape(-1, 4)
    buf[idx_at[:, None] + np.arange(4)] = idx_bytes
    if uv_polys is not None:
        tc_start = start + 1 + 4 * sizes
        buf[tc_start] = (2 * sizes).astype(np.uint8)
        uv = (np.asarray(uvs, np.float64)[uv_polys.indices].astype("<f4")
              .view(np.uint8).reshape(-1, 8))
        uv_at = tc_start[corner_face] + 1 + 8 * local
        buf[uv_at[:, None] + np.arange(8)] = uv
    with _atomic(path) as tmp, open(tmp, "wb") as out:
        out.write(("\n".join(head) + "\n").encode("ascii"))
        out.write(pos.astype("<f8").tobytes())
        out.write(buf.tobytes())


def write_mesh(path, positions, faces, uvs=None, uv_faces=None, comment: str = "",
               tags: creases.Tags | None = None) -> None:
    """Write ``.obj`` or ``.ply`` by the suffix of ``path`` (case-insensitive); ``tags``
    are written to OBJ files only (PLY has no place for them)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".obj":
        write_obj(path, positions, faces, uvs, uv_faces, header=comment, tags=tags)
    elif suffix == ".ply":
        write_ply(path, positions, faces, uvs, uv_faces, comment=comment)
    else:
        raise MeshError(f"cannot write mesh file {path}: unsupported format "
                        f"{Path(path).suffix or '(no extension)'!r}; supported: "
                        f"{', '.join(WRITE_SUFFIXES)}")
