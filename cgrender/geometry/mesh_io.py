"""Triangle-mesh files in, plain numpy arrays out: the one importer of trimesh.

:func:`load_mesh` reads OBJ, PLY, STL, OFF and glTF/GLB through ``trimesh.load`` with
``process=False`` and returns a :class:`MeshData` of contiguous arrays.  Nothing
downstream sees a trimesh object.  ``trimesh`` is imported inside :func:`load_mesh`, so
importing this module (for :class:`MeshData`) stays cheap.

What is kept from the file
--------------------------
- Vertex order and face order as trimesh reads them with ``process=False``: vertices are
  not merged.  OBJ files with ``vt``/``vn`` are *split* per distinct (v, vt, vn) triple
  (so UV seams survive) and vertices no face references are dropped; faces stay in file
  order.  Polygons (quads, n-gons) are fan-triangulated by trimesh: ``(0,1,2), (0,2,3) ...``.
- Winding: faces keep the file's vertex order; nothing "fixes" inconsistent winding.
  Front faces are counter-clockwise, as in every one of these formats.
- ``normals`` only when the file stores per-vertex normals (OBJ ``vn``, PLY ``nx ny nz``,
  glTF ``NORMAL``); otherwise ``None`` and the caller computes them
  (:func:`cgrender.geometry.normals.vertex_normals`).  File normals are renormalised.
- ``uvs`` only when the file stores texture coordinates (OBJ ``vt``, PLY ``s t`` /
  ``u v`` / ``texture_u texture_v``, glTF ``TEXCOORD_0``); otherwise ``None``.  The
  convention is OBJ's: (0, 0) is the bottom-left of the image, v grows upwards (trimesh
  flips glTF's top-left origin on load).

Scenes (glTF, multi-object OBJ) are flattened: every geometry node is placed with its
scene-graph transform ``M`` (positions ``M p``, normals ``inverse(M)^T n`` renormalised)
and concatenated in graph order.  A node whose ``det(M[:3, :3]) < 0`` (a mirror) has its
triangles reversed so that front faces stay counter-clockwise, as the glTF specification
requires.

Cleaning (each step that removes something adds one line to ``warnings``)
------------------------------------------------------------------------
1. faces with an index outside ``[0, n)`` are dropped;
2. faces that use a vertex with a NaN/inf coordinate are dropped, and those vertices
   removed (remaining vertices keep their relative order);
3. degenerate faces are dropped: a repeated vertex index, or an area below
   ``1e-12 * d**2`` where ``d`` is the diagonal of the bounding box of the finite vertices
   the faces use;
4. a non-finite or zero-length file normal at a vertex some face uses: the file normals
   are discarded (``None``; unused vertices just get (0, 0, 1)); non-finite uvs are
   replaced by 0.
Duplicate faces, non-manifold edges and unreferenced vertices are left alone.

Errors: every failure is a :class:`~cgrender.errors.MeshError` whose message names the
absolute path and one line of reason (missing file, unsupported format, parse error, no
faces, nothing left after cleaning).  ``load_mesh`` never lets a trimesh exception
escape.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..core.transform import transform_normals, transform_points
from ..errors import Location, MeshError

#: File extensions :func:`load_mesh` accepts (lower case, with the dot).
SUPPORTED_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")

#: A face is degenerate when its area < DEGENERATE_AREA_REL * bbox_diagonal**2.
DEGENERATE_AREA_REL = 1e-12


class MeshData(NamedTuple):
    """An indexed triangle mesh in object space (float64 on the Python side).

    positions : (n, 3) float64
    faces     : (m, 3) int32, indices into positions, counter-clockwise seen from the front
    normals   : (n, 3) float64 unit vertex normals, or None when the source has none
    uvs       : (n, 2) float64 texture coordinates (OBJ convention, v up), or None
    warnings  : list[str], one line per thing the loader dropped or repaired
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    uvs: np.ndarray | None
    warnings: list[str]


def _one_line(text: str, limit: int = 300) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def load_mesh(path, *, location: Location | None = None) -> MeshData:
    """Read a triangle mesh file; see the module docstring for what is kept and dropped.

    Parameters
    ----------
    path : str | os.PathLike
        OBJ, PLY, STL, OFF, glTF or GLB file (chosen by extension, case-insensitive).
    location : Location, optional
        Where the scene refers to the file; attached to any :class:`MeshError` raised.

    Returns
    -------
    MeshData with positions (n, 3) float64, faces (m, 3) int32, normals (n, 3) float64 or
    None, uvs (n, 2) float64 or None, warnings list[str].

    Raises
    ------
    MeshError
        ``"mesh file <absolute path>: <one-line reason>"`` for a missing or unreadable file, an unsupported
        format, a file with no faces, or one with no valid faces left after cleaning.
    """
    p = Path(os.path.abspath(os.path.expanduser(os.fspath(path))))

    def fail(reason: str) -> MeshError:
        return MeshError(f"mesh file {p}: {_one_line(reason)}", location=location)

    if not p.exists():
        raise fail("file not found")
    if p.is_dir():
        raise fail("is a directory, not a mesh file")
    ext = p.suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        raise fail(
            f"unsupported mesh format {p.suffix or '(no extension)'!r}; "
            f"supported: {', '.join(SUPPORTED_EXTENSIONS)}"
        )
    if not os.access(p, os.R_OK):
        raise fail("permission denied")

    warnings: list[str] = []
    try:
        parts = _read_parts(p, ext, warnings)
    except MeshError:
        raise
    except MemoryError:
        raise fail("out of memory while reading the file") from None
    except Exception as exc:  # trimesh raises anything from IndexError to KeyError
        raise fail(f"cannot parse {ext[1:].upper()} file ({type(exc).__name__}: {exc})") from exc

    meshes = [q for q in parts if q[0] == "mesh"]
    skipped = [q for q in parts if q[0] != "mesh"]
    if not meshes:
        if skipped and skipped[0][0] == "points":
            raise fail(f"has no faces (it is a point cloud of {skipped[0][1]} vertices)")
        raise fail("has no faces")
    if skipped:
        warnings.append(f"ignored {len(skipped)} non-triangle geometries (point clouds or curves)")

    positions, faces, normals, uvs, w = _concatenate([q[1] for q in meshes])
    warnings += w
    return _clean(positions, faces, normals, uvs, warnings, fail)


# --------------------------------------------------------------------------- reading


def _file_vertex_normals(geom):
    """Per-vertex normals the *file* supplied, or None.

    trimesh keeps normals given to its constructor (which its loaders do only when the
    file has them) in the geometry cache; asking ``geom.vertex_normals`` would instead
    compute them.  Reading the cache tells the two apart.  Pinned by the tests
    (OBJ ``vn``, PLY ``nx ny nz``, glTF ``NORMAL``, and their absence).
    """
    cache = getattr(getattr(geom, "_cache", None), "cache", None)
    if not isinstance(cache, dict):
        return None
    vn = cache.get("vertex_normals")
    if vn is None:
        return None
    vn = np.asarray(vn, dtype=np.float64)
    return vn if vn.shape == (len(geom.vertices), 3) else None


def _file_uvs(geom):
    uv = getattr(getattr(geom, "visual", None), "uv", None)
    if uv is None:
        return None
    uv = np.asarray(uv, dtype=np.float64)
    return uv if uv.shape == (len(geom.vertices), 2) else None


def _load(p: Path, ext: str, **kwargs):
    import trimesh

    return trimesh.load(str(p), file_type=ext[1:], process=False, **kwargs)


def _drop_bad_obj_faces(text: str) -> tuple[str, int]:
    """Remove ``f`` lines whose v/vt/vn references fall outside the file's lists.

    OBJ indices are 1-based; negative ones count back from the end (trimesh resolves them
    against the whole list, and so does this check).  Index 0 is invalid.  Only used
    after trimesh failed, so a slow line-by-line pass is fine.
    """
    lines = text.replace("\r\n", "\n").replace("\\\n", "").split("\n")
    heads = [line.split(None, 1)[0] if line.strip() else "" for line in lines]
    counts = [heads.count("v"), heads.count("vt"), heads.count("vn")]

    def valid(line: str) -> bool:
        for token in line.split()[1:]:
            for slot, ref in enumerate(token.split("/")[:3]):
                if ref == "":
                    continue
                try:
                    i = int(ref)
                except ValueError:
                    return False
                if i == 0 or abs(i) > counts[slot]:
                    return False
        return True

    kept = [line for line, head in zip(lines, heads) if head != "f" or valid(line)]
    return "\n".join(kept), len(lines) - len(kept)


def _read_parts(p: Path, ext: str, warnings: list[str]):
    """Load with trimesh; return [("mesh", (pos, faces, normals, uvs, M)) | ("points", n) | ("other", 0)]."""
    kwargs = {}
    if ext == ".obj":
        # Materials are not used (only uvs); skipping them avoids decoding texture images.
        # maintain_order=True would keep v order but merge vertices across UV seams.
        kwargs = {"skip_materials": True}
    elif ext == ".ply":
        # fix_texture=True splits vertices per face-texcoord and then silently drops the
        # file's normals whenever it removes an unreferenced vertex; per-vertex s,t need
        # no splitting.  Wedge (per-face) texcoords are handled by the reload below.
        kwargs = {"fix_texture": False}

    if ext == ".obj":
        return _read_obj(p, kwargs, warnings)

    loaded = _load(p, ext, **kwargs)
    if ext == ".ply":
        raw = getattr(loaded, "metadata", {}).get("_ply_raw", {})
        face_props = raw.get("face", {}).get("properties", {}) if isinstance(raw, dict) else {}
        if "texcoord" in face_props:
            loaded = _load(p, ext, fix_texture=True)
    return _extract(loaded)


def _read_obj(p: Path, kwargs: dict, warnings: list[str]):
    """OBJ with a second chance.

    trimesh's OBJ reader raises IndexError on a face whose v index is past the end of the
    list, and silently discards *all* uvs (or normals) when one vt (vn) index is.  So if
    the load fails, or the file has ``vt``/``vn`` lines but the result lacks uvs/normals,
    drop the face lines with out-of-range references and read the rest again.
    """
    import io
    import re

    import trimesh

    data = p.read_bytes()
    has_vt = re.search(rb"(?m)^[ \t]*vt[ \t]", data) is not None
    has_vn = re.search(rb"(?m)^[ \t]*vn[ \t]", data) is not None

    def lost(parts) -> bool:
        meshes = [q[1] for q in parts if q[0] == "mesh"]
        return bool(meshes) and ((has_vt and any(m[3] is None for m in meshes))
                                 or (has_vn and any(m[2] is None for m in meshes)))

    parts, error = None, None
    try:
        parts = _extract(_load(p, ".obj", **kwargs))
    except Exception as exc:
        error = exc
    if parts is None or lost(parts):
        text, dropped = _drop_bad_obj_faces(data.decode("utf-8", errors="replace"))
        if dropped:
            parts = _extract(trimesh.load(io.BytesIO(text.encode("utf-8")), file_type="obj",
                                          process=False, **kwargs))
            warnings.append(f"dropped {dropped} OBJ faces with vertex, uv or normal indices out of range")
        elif error is not None:
            raise error
    if lost(parts):
        what = [n for n, flag, i in (("texture coordinates", has_vt, 3), ("normals", has_vn, 2))
                if flag and any(q[1][i] is None for q in parts if q[0] == "mesh")]
        warnings.append(f"the file's {' and '.join(what)} could not be used "
                        "(not given for every face corner?)")
    return parts


def _extract(loaded):
    import trimesh

    items = []  # (geometry, 4x4 transform)
    if isinstance(loaded, trimesh.Scene):
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry.get(geom_name)
            if geom is not None:
                items.append((geom, np.asarray(transform, dtype=np.float64)))
    else:
        items.append((loaded, np.eye(4)))

    parts = []
    for geom, m in items:
        if isinstance(geom, trimesh.Trimesh):
            pos = np.asarray(geom.vertices, dtype=np.float64)
            faces = np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3)
            if len(faces) == 0:
                parts.append(("points", len(pos)))
                continue
            parts.append(("mesh", (pos, faces, _file_vertex_normals(geom), _file_uvs(geom), m)))
        elif isinstance(geom, trimesh.PointCloud):
            parts.append(("points", len(geom.vertices)))
        else:
            parts.append(("other", 0))
    return parts


def _concatenate(meshes):
    """Apply each part's transform and stack the parts, offsetting face indices."""
    warnings: list[str] = []
    pos_list, face_list, nrm_list, uv_list = [], [], [], []
    offset = 0
    for pos, faces, nrm, uv, m in meshes:
        if not np.allclose(m, np.eye(4)):
            with np.errstate(all="ignore"):
                pos = transform_points(m, pos)
                if nrm is not None:
                    nrm = transform_normals(m, nrm)
            if np.linalg.det(m[:3, :3]) < 0.0:
                faces = faces[:, ::-1]  # a mirror flips the winding; keep fronts CCW
        pos_list.append(pos)
        face_list.append(faces + offset)
        nrm_list.append(nrm)
        uv_list.append(uv)
        offset += len(pos)

    positions = np.concatenate(pos_list)
    faces = np.concatenate(face_list)
    normals = uvs = None
    if all(n is not None for n in nrm_list):
        normals = np.concatenate(nrm_list)
    elif any(n is not None for n in nrm_list):
        warnings.append("only some parts have vertex normals: file normals ignored")
    if all(u is not None for u in uv_list):
        uvs = np.concatenate(uv_list)
    elif any(u is not None for u in uv_list):
        uvs = np.concatenate([u if u is not None else np.zeros((len(p), 2))
                              for u, p in zip(uv_list, pos_list)])
        warnings.append("only some parts have texture coordinates: the others get uv = (0, 0)")
    return positions, faces, normals, uvs, warnings


# --------------------------------------------------------------------------- cleaning


def _clean(positions, faces, normals, uvs, warnings, fail) -> MeshData:
    n = len(positions)
    m_total = len(faces)
    if n >= 2**31:
        raise fail(f"too many vertices ({n}) for int32 indices")

    # 1. out-of-range indices (negative ones too: no Python-style wrap-around here)
    bad = np.any((faces < 0) | (faces >= n), axis=1)
    if bad.any():
        warnings.append(f"dropped {int(bad.sum())} faces with vertex indices outside [0, {n})")
        faces = faces[~bad]

    # 2. non-finite vertex coordinates
    finite_v = np.all(np.isfinite(positions), axis=1)
    if not finite_v.all():
        bad = ~np.all(finite_v[faces], axis=1)
        k = int(bad.sum())
        faces = faces[~bad]
        nonfinite = int((~finite_v).sum())
        warnings.append(
            f"removed {nonfinite} vertices with NaN/inf coordinates and dropped the {k} faces using them"
        )
        # remove the bad vertices, keeping the others in order
        remap = np.cumsum(finite_v) - 1
        positions = positions[finite_v]
        faces = remap[faces]
        if normals is not None:
            normals = normals[finite_v]
        if uvs is not None:
            uvs = uvs[finite_v]

    # 3. degenerate faces: repeated index or (near) zero area relative to the bbox
    if len(faces):
        repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
        mask = np.zeros(len(positions), dtype=bool)
        mask[faces.ravel()] = True
        used = positions[mask]
        with np.errstate(over="ignore", invalid="ignore"):
            diag2 = float(np.sum((used.max(axis=0) - used.min(axis=0)) ** 2))
            threshold = DEGENERATE_AREA_REL * diag2 if np.isfinite(diag2) else 0.0
            p0, p1, p2 = positions[faces[:, 0]], positions[faces[:, 1]], positions[faces[:, 2]]
            area = 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)
            tiny = (area < threshold) | (area == 0.0)
        bad = repeated | tiny
        if bad.any():
            warnings.append(
                f"dropped {int(bad.sum())} degenerate faces "
                f"({int(repeated.sum())} with a repeated vertex, {int((tiny & ~repeated).sum())} "
                f"with zero area)"
            )
            faces = faces[~bad]

    if len(faces) == 0:
        raise fail(f"no valid faces left after cleaning (of {m_total}): " + "; ".join(warnings))

    # 4. attributes
    if normals is not None:
        with np.errstate(over="ignore", invalid="ignore"):
            length = np.linalg.norm(normals, axis=1)
        ok = np.isfinite(length) & (length > 1e-20)
        used = np.zeros(len(positions), dtype=bool)
        used[faces.ravel()] = True
        if not ok[used].all():
            warnings.append(
                f"file normals ignored: {int((~ok & used).sum())} are NaN/inf or zero-length"
            )
            normals = None
        else:
            # unreferenced vertices may carry junk: give them a harmless unit normal
            normals = np.where(ok[:, None], normals / np.where(ok, length, 1.0)[:, None],
                               np.array([0.0, 0.0, 1.0]))
    if uvs is not None:
        fin = np.isfinite(uvs)
        if not fin.all():
            warnings.append(f"replaced {int((~fin).any(axis=1).sum())} NaN/inf texture coordinates by 0")
            uvs = np.where(fin, uvs, 0.0)

    return MeshData(
        positions=np.ascontiguousarray(positions, dtype=np.float64),
        faces=np.ascontiguousarray(faces, dtype=np.int32),
        normals=None if normals is None else np.ascontiguousarray(normals, dtype=np.float64),
        uvs=None if uvs is None else np.ascontiguousarray(uvs, dtype=np.float64),
        warnings=warnings,
    )


def load_ply_points(path, *, location: Location | None = None):
    """The vertices of a PLY file as a point cloud (faces, if any, are ignored).

    Returns (positions (n, 3) float64, normals (n, 3) float64 unit or None, colors
    (n, 3) float64 or None, colors_are_8bit: bool).  Normals come from the vertex
    properties ``nx ny nz``, colours from ``red green blue`` (``uchar``: 8-bit sRGB
    values 0..255, reported as such; float: taken as linear 0..1).  Errors are
    :class:`MeshError` naming the file.
    """
    p = Path(os.path.abspath(os.path.expanduser(os.fspath(path))))

    def fail(reason: str) -> MeshError:
        return MeshError(f"point file {p}: {_one_line(reason)}", location=location)

    if not p.is_file():
        raise fail("file not found" if not p.exists() else "is not a file")
    try:
        import trimesh
        loaded = trimesh.load(str(p), file_type="ply", process=False)
    except MemoryError:
        raise fail("out of memory while reading the file") from None
    except Exception as exc:
        raise fail(f"cannot parse PLY file ({type(exc).__name__}: {exc})") from exc
    raw = getattr(loaded, "metadata", {}).get("_ply_raw", {}).get("vertex", {}).get("data")
    if raw is None or getattr(raw, "dtype", None) is None or raw.dtype.names is None:
        raise fail("has no vertex element")
    names = raw.dtype.names
    if not all(c in names for c in "xyz"):
        raise fail("vertices need x, y and z properties")
    pos = np.stack([np.asarray(raw[c], np.float64).reshape(-1) for c in "xyz"], axis=1)
    normals = None
    if all(c in names for c in ("nx", "ny", "nz")):
        normals = np.stack([np.asarray(raw[c], np.float64).reshape(-1)
                            for c in ("nx", "ny", "nz")], axis=1)
    colors = None
    eight_bit = False
    if all(c in names for c in ("red", "green", "blue")):
        cols = [np.asarray(raw[c]).reshape(-1) for c in ("red", "green", "blue")]
        eight_bit = all(np.issubdtype(c.dtype, np.integer) for c in cols)
        colors = np.stack([c.astype(np.float64) for c in cols], axis=1)
    return pos, normals, colors, eight_bit


# --------------------------------------------------------------------------- glTF skins


class SkinData(NamedTuple):
    """The first skinned mesh of a glTF 2.0 file (:func:`load_gltf_skin`).

    positions (V, 3) float64 and normals (V, 3) float64 or None: bind-pose vertices in the
    mesh's own space, all triangle primitives of the mesh concatenated in file order;
    faces (M, 3) int32 (counter-clockwise); joints (V, k) int32 indices into
    ``joint_names`` and weights (V, k) float64 (JOINTS_n / WEIGHTS_n, k = 4 per set,
    normalised integer weights decoded); joint_names (J) node names (``node<i>`` when
    unnamed); joint_parents (J,) int64, the parent's position in this list or -1;
    rest_local (J, 4, 4) float64 each joint node's local matrix (TRS or ``matrix``);
    inverse_bind (J, 4, 4) float64 (``inverseBindMatrices``, identity when absent).
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    joints: np.ndarray
    weights: np.ndarray
    joint_names: list
    joint_parents: np.ndarray
    rest_local: np.ndarray
    inverse_bind: np.ndarray


_GLTF_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
                    5125: np.uint32, 5126: np.float32}
_GLTF_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def load_gltf_skin(path, *, location: Location | None = None) -> SkinData:
    """Read the skin data glTF keeps and trimesh drops: JOINTS_n / WEIGHTS_n, the skin's
    joints, their hierarchy, rest transforms and inverse bind matrices.

    Reads ``.glb`` (binary chunk) and ``.gltf`` (external or base64 ``data:`` buffers)
    itself with the json module (trimesh's loader keeps only ``_``-prefixed custom
    attributes).  Matrices are column-major in the file and returned as ordinary (row,
    column) arrays acting on column vectors.  Raises MeshError for a missing or malformed
    file, a file without a skinned mesh, sparse accessors or non-triangle primitives.
    """
    import base64
    import json
    import struct

    p = Path(path).absolute()

    def fail(reason: str) -> MeshError:
        return MeshError(f"glTF skin {p}: {_one_line(reason)}", location=location)

    if not p.is_file():
        raise fail("file not found" if not p.exists() else "is not a file")
    raw = p.read_bytes()
    bin_chunk = None
    try:
        if raw[:4] == b"glTF":
            _, version, length = struct.unpack_from("<III", raw, 0)
            if version != 2:
                raise fail(f"glTF version {version}, only 2 is supported")
            off, doc = 12, None
            while off + 8 <= min(length, len(raw)):
                clen, ctype = struct.unpack_from("<II", raw, off)
                chunk = raw[off + 8: off + 8 + clen]
                if ctype == 0x4E4F534A:
                    doc = json.loads(chunk.decode("utf-8"))
                elif ctype == 0x004E4942 and bin_chunk is None:
                    bin_chunk = chunk
                off += 8 + clen
            if doc is None:
                raise fail("GLB has no JSON chunk")
        else:
            doc = json.loads(raw.decode("utf-8"))
    except MeshError:
        raise
    except (ValueError, struct.error, UnicodeDecodeError) as exc:
        raise fail(f"cannot parse ({type(exc).__name__}: {exc})") from None

    buffers = []
    for i, b in enumerate(doc.get("buffers", [])):
        uri = b.get("uri")
        if uri is None:
            if bin_chunk is None:
                raise fail(f"buffer {i} has no uri and there is no GLB binary chunk")
            buffers.append(bin_chunk)
        elif uri.startswith("data:"):
            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            try:
                buffers.append((p.parent / uri).read_bytes())
            except OSError as exc:
                raise fail(f"cannot read buffer {uri!r}: {exc.strerror}") from None

    def accessor(i):
        try:
            acc = doc["accessors"][i]
            if "sparse" in acc:
                raise fail(f"accessor {i} is sparse (not supported)")
            dtype = np.dtype(_GLTF_COMPONENTS[acc["componentType"]]).newbyteorder("<")
            width, count = _GLTF_WIDTH[acc["type"]], int(acc["count"])
            if "bufferView" not in acc:
                out = np.zeros((count, width))
            else:
                view = doc["bufferViews"][acc["bufferView"]]
                data = buffers[view["buffer"]]
                start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
                item = dtype.itemsize * width
                stride = view.get("byteStride", item)
                rows = [np.frombuffer(data, dtype, width, start + r * stride) for r in range(count)] \
                    if stride != item else [np.frombuffer(data, dtype, width * count, start)]
                out = np.concatenate(rows).reshape(count, width)
        except MeshError:
            raise
        except (KeyError, IndexError, ValueError, TypeError) as exc:
            raise fail(f"bad accessor {i} ({type(exc).__name__}: {exc})") from None
        if acc.get("normalized") and np.issubdtype(dtype, np.integer):
            return out.astype(np.float64) / np.iinfo(dtype).max
        return out

    nodes = doc.get("nodes", [])
    skinned = [n for n in nodes if "mesh" in n and "skin" in n]
    if not skinned:
        raise fail("has no skinned mesh (a node with both 'mesh' and 'skin')")
    node = skinned[0]
    try:
        skin = doc["skins"][node["skin"]]
        prims = doc["meshes"][node["mesh"]]["primitives"]
    except (KeyError, IndexError) as exc:
        raise fail(f"bad skin or mesh reference ({exc})") from None

    pos, nrm, fcs, jnt, wgt = [], [], [], [], []
    base = 0
    for k, prim in enumerate(prims):
        if prim.get("mode", 4) != 4:
            raise fail(f"primitive {k} is not a triangle list (mode {prim.get('mode')})")
        attr = prim.get("attributes", {})
        if "POSITION" not in attr or "JOINTS_0" not in attr or "WEIGHTS_0" not in attr:
            raise fail(f"primitive {k} lacks POSITION, JOINTS_0 or WEIGHTS_0")
        v = accessor(attr["POSITION"]).astype(np.float64)
        pos.append(v)
        nrm.append(accessor(attr["NORMAL"]).astype(np.float64) if "NORMAL" in attr else None)
        sets = sorted(int(a.split("_")[1]) for a in attr if a.startswith("JOINTS_"))
        jnt.append(np.concatenate([accessor(attr[f"JOINTS_{s}"]) for s in sets], axis=1))
        wgt.append(np.concatenate([accessor(attr[f"WEIGHTS_{s}"]) for s in sets], axis=1))
        f = accessor(prim["indices"]).reshape(-1) if "indices" in prim else np.arange(len(v))
        if len(f) % 3:
            raise fail(f"primitive {k} has {len(f)} indices, not a multiple of 3")
        fcs.append(f.reshape(-1, 3).astype(np.int64) + base)
        base += len(v)
    k_max = max(j.shape[1] for j in jnt)
    pad = lambda a: np.pad(a, ((0, 0), (0, k_max - a.shape[1])))    # noqa: E731
    joints = np.concatenate([pad(j) for j in jnt]).astype(np.int64)
    weights = np.concatenate([pad(w) for w in wgt]).astype(np.float64)
    names_idx = [int(j) for j in skin.get("joints", [])]
    if not names_idx:
        raise fail("skin has no joints")
    if joints.size and (joints.min() < 0 or joints.max() >= len(names_idx)):
        raise fail(f"JOINTS values outside 0..{len(names_idx) - 1}")

    parent_of = {}
    for i, n in enumerate(nodes):
        for c in n.get("children", []):
            parent_of[int(c)] = i
    pos_in_skin = {n: i for i, n in enumerate(names_idx)}
    parents = []
    for n in names_idx:
        a = parent_of.get(n)
        while a is not None and a not in pos_in_skin:
            a = parent_of.get(a)
        parents.append(-1 if a is None else pos_in_skin[a])

    def local_matrix(n):
        if "matrix" in n:
            return np.asarray(n["matrix"], dtype=np.float64).reshape(4, 4).T
        t = np.asarray(n.get("translation", [0, 0, 0]), dtype=np.float64)
        x, y, z, w = np.asarray(n.get("rotation", [0, 0, 0, 1]), dtype=np.float64)
        s = np.asarray(n.get("scale", [1, 1, 1]), dtype=np.float64)
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        m = np.eye(4)
        m[:3, :3] = r * s
        m[:3, 3] = t
        return m

    rest = np.stack([local_matrix(nodes[n]) for n in names_idx])
    if "inverseBindMatrices" in skin:
        ibm = accessor(skin["inverseBindMatrices"]).astype(np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)
        if len(ibm) != len(names_idx):
            raise fail(f"{len(ibm)} inverse bind matrices for {len(names_idx)} joints")
    else:
        ibm = np.tile(np.eye(4), (len(names_idx), 1, 1))
    normals = None
    if all(n is not None for n in nrm):
        normals = np.concatenate(nrm)
        ln = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(ln > 0, normals / np.where(ln > 0, ln, 1.0), normals)
    names = [str(nodes[n].get("name", f"node{n}")) for n in names_idx]
    return SkinData(np.ascontiguousarray(np.concatenate(pos)), np.ascontiguousarray(np.concatenate(fcs), dtype=np.int32),
                    normals, np.ascontiguousarray(joints, dtype=np.int32), np.ascontiguousarray(weights),
                    names, np.asarray(parents, dtype=np.int64), rest, np.ascontiguousarray(ibm))
