"""Polygon meshes in and out of files, keeping quads and n-gons (no trimesh).

:func:`cgrender.geometry.mesh_io.load_mesh` goes through trimesh, which fan-triangulates
every polygon, and splits vertices at UV seams.  Catmull-Clark subdivision needs the
faces as the modeller wrote them and the true vertex sharing, so this module reads the
``v`` / ``vt`` / ``f`` lines of an OBJ file itself and writes subdivided meshes back as
OBJ or PLY.

Reading (:func:`read_obj_polygons`)
-----------------------------------
- ``v x y z [w]`` (anything after z, e.g. vertex colours, is ignored), ``vt u [v [w]]``
  (v defaults to 0), ``f`` with corners ``i``, ``i/t``, ``i//n`` or ``i/t/n``.  Indices
  are 1-based; negative ones count back from the last ``v`` / ``vt`` read *so far* (the
  OBJ specification).  Every other statement (``vn``, ``o``, ``g``, ``s``, ``usemtl``,
  ``l``, ...) is ignored; all groups and objects form one mesh.  A backslash at the end of
  a line continues it.
- Vertex sharing is exactly the file's ``v`` indices: nothing is welded or dropped, so
  unreferenced vertices stay (subdivision leaves them alone).
- Texture coordinates are face-varying: ``uv_polygons`` holds, face for face, the ``vt``
  index of each corner.  If some corners have no ``vt`` the uvs are dropped with a
  warning.
- Errors (:class:`~cgrender.errors.MeshError`, naming the file and line): unreadable
  file, a number that does not parse, an index of 0 or out of range, a face with fewer
  than 3 corners, a non-finite coordinate used by a face, no faces at all.

Writing (:func:`write_mesh`, by suffix)
---------------------------------------
- ``.obj``: ``v`` lines (``%.17g``, so float64 round-trips exactly), ``vt`` lines, and
  ``f i/t ...`` (1-based) in face order.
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
from .halfedge import Polygons, as_polygons, faces_with_repeats

WRITE_SUFFIXES = (".obj", ".ply")


class PolygonMesh(NamedTuple):
    """A polygon mesh with optional face-varying uvs.

    positions   : (n, 3) float64
    polygons    : Polygons, vertex indices of each face (counter-clockwise from the front)
    uvs         : (t, 2) float64 or None (OBJ convention: v up)
    uv_polygons : Polygons or None, uv indices of each face corner (same sizes as polygons)
    warnings    : list[str]
    """

    positions: np.ndarray
    polygons: Polygons
    uvs: np.ndarray | None
    uv_polygons: Polygons | None
    warnings: list


def _fail(p: Path, reason: str, line: int | None = None, location: Location | None = None):
    where = f"{p}:{line}" if line is not None else str(p)
    return MeshError(f"mesh file {where}: {reason}", location=location)


def read_obj_polygons(path, *, location: Location | None = None) -> PolygonMesh:
    """Read an OBJ file's polygons as written (see the module docstring)."""
    p = Path(os.path.abspath(os.path.expanduser(os.fspath(path))))
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise _fail(p, "file not found", location=location) from None
    except IsADirectoryError:
        raise _fail(p, "is a directory, not a mesh file", location=location) from None
    except OSError as e:
        raise _fail(p, f"cannot read ({e.strerror or e})", location=location) from None
    text = data.decode("utf-8", errors="replace")

    positions: list[list[str]] = []
    texcoords: list[list[str]] = []
    corner_tokens: list[str] = []
    sizes: list[int] = []
    face_lines: list[int] = []
    face_counts: list[tuple[int, int]] = []      # (#v, #vt) read before each face
    pending = ""
    pending_line = 0
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0]
        if line.rstrip().endswith("\\"):
            if not pending:
                pending_line = number
            pending += line.rstrip()[:-1] + " "
            continue
        if pending:
            line, number = pending + line, pending_line
            pending = ""
        parts = line.split()
        if not parts:
            continue
        head = parts[0]
        if head == "v":
            if len(parts) < 4:
                raise _fail(p, f"a 'v' statement needs 3 coordinates, got {len(parts) - 1}",
                            number, location)
            positions.append(parts[1:4])
        elif head == "vt":
            if len(parts) < 2:
                raise _fail(p, "a 'vt' statement needs a coordinate", number, location)
            texcoords.append((parts[1:3] + ["0"])[:2])
        elif head == "f":
            if len(parts) < 4:
                raise _fail(p, f"a face needs at least 3 corners, got {len(parts) - 1}",
                            number, location)
            corner_tokens += parts[1:]
            sizes.append(len(parts) - 1)
            face_lines.append(number)
            face_counts.append((len(positions), len(texcoords)))

    if not sizes:
        raise _fail(p, "has no faces", location=location)
    try:
        pos = np.array(positions, dtype=np.float64).reshape(-1, 3)
        uv_all = np.array(texcoords, dtype=np.float64).reshape(-1, 2)
    except ValueError as e:
        raise _fail(p, f"cannot parse a coordinate ({e})", location=location) from None

    sizes_a = np.asarray(sizes, dtype=np.int64)
    v_idx = np.empty(len(corner_tokens), dtype=np.int64)
    t_idx = np.zeros(len(corner_tokens), dtype=np.int64)   # 0 = no vt given
    corner_face = np.repeat(np.arange(len(sizes)), sizes_a)
    for c, tok in enumerate(corner_tokens):
        fields = tok.split("/")
        try:
            v_idx[c] = int(fields[0])
            if len(fields) > 1 and fields[1]:
                t_idx[c] = int(fields[1])
        except ValueError:
            raise _fail(p, f"cannot parse the face corner {tok!r}",
                        face_lines[corner_face[c]], location) from None

    counts = np.asarray(face_counts, dtype=np.int64)[corner_face]
    v_idx = np.where(v_idx < 0, counts[:, 0] + v_idx, v_idx - 1)
    bad = np.flatnonzero((v_idx < 0) | (v_idx >= counts[:, 0]))
    if len(bad):
        c = bad[0]
        raise _fail(p, f"face corner {corner_tokens[c]!r} refers to a vertex that does not "
                       f"exist ({counts[c, 0]} 'v' lines before it)",
                    face_lines[corner_face[c]], location)
    offsets = np.concatenate([[0], np.cumsum(sizes_a)])
    warnings: list[str] = []

    used = np.zeros(len(pos), dtype=bool)
    used[v_idx] = True
    nonfinite = np.flatnonzero(used & ~np.all(np.isfinite(pos), axis=1))
    if len(nonfinite):
        raise _fail(p, f"vertex {nonfinite[0] + 1} used by a face has a non-finite coordinate",
                    location=location)

    uvs = uv_polys = None
    has_t = t_idx != 0
    if has_t.any():
        if not has_t.all():
            warnings.append(f"{int((~has_t).sum())} face corners have no texture coordinate: "
                            "the file's texture coordinates are not used")
        else:
            t_idx = np.where(t_idx < 0, counts[:, 1] + t_idx, t_idx - 1)
            bad = np.flatnonzero((t_idx < 0) | (t_idx >= counts[:, 1]))
            if len(bad):
                c = bad[0]
                raise _fail(p, f"face corner {corner_tokens[c]!r} refers to a texture "
                               f"coordinate that does not exist ({counts[c, 1]} 'vt' lines "
                               "before it)", face_lines[corner_face[c]], location)
            uvs = uv_all
            if not np.all(np.isfinite(uvs[t_idx])):
                warnings.append("non-finite texture coordinates replaced by 0")
                uvs = np.where(np.isfinite(uvs), uvs, 0.0)
            uv_polys = Polygons(t_idx, offsets)
    polys = Polygons(v_idx, offsets)
    rep = faces_with_repeats(polys)
    if len(rep):
        f = int(rep[0])
        raise _fail(p, f"a face uses a vertex more than once ({len(rep)} such faces)",
                    face_lines[f], location)
    return PolygonMesh(pos, polys, uvs, uv_polys, warnings)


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


def write_obj(path, positions, faces, uvs=None, uv_faces=None, header: str = "") -> None:
    """Write an OBJ file atomically (see the module docstring)."""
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


def write_mesh(path, positions, faces, uvs=None, uv_faces=None, comment: str = "") -> None:
    """Write ``.obj`` or ``.ply`` by the suffix of ``path`` (case-insensitive)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".obj":
        write_obj(path, positions, faces, uvs, uv_faces, header=comment)
    elif suffix == ".ply":
        write_ply(path, positions, faces, uvs, uv_faces, comment=comment)
    else:
        raise MeshError(f"cannot write mesh file {path}: unsupported format "
                        f"{Path(path).suffix or '(no extension)'!r}; supported: "
                        f"{', '.join(WRITE_SUFFIXES)}")
