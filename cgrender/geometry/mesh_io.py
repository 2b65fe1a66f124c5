"""Triangle-mesh files in, plain numpy arrays out (trimesh only for STL and OFF).

:func:`load_mesh` reads OBJ (geometry/obj.py, with its MTL materials: geometry/mtl.py),
PLY (geometry/ply.py), glTF/GLB (geometry/gltf.py) with numpy and json, and STL / OFF
through ``trimesh.load(process=False)``; trimesh is imported only when such a file is
read.  It returns a :class:`MeshData` of contiguous arrays; nothing downstream sees a
trimesh object.  assets/spot.obj loads in about 0.035 s without importing trimesh.

What is kept from the file
--------------------------
- Vertex order and face order.  OBJ files with ``vt``/``vn`` are *split* per distinct
  (v, vt, vn) triple (so UV seams survive; vertices sorted by v index) and vertices no
  face references are dropped; faces stay in file order.  Polygons (quads, n-gons) are
  fan-triangulated: ``(0,1,2), (0,2,3) ...``.  OBJ indices may be negative (relative to
  the statements read so far).
- Winding: faces keep the file's vertex order; nothing "fixes" inconsistent winding.
  Front faces are counter-clockwise, as in every one of these formats.
- ``normals`` only when the file stores per-vertex normals (OBJ ``vn``, PLY ``nx ny nz``,
  glTF ``NORMAL``); otherwise ``None`` and the caller computes them
  (:func:`cgrender.geometry.normals.vertex_normals`).  File normals are renormalised.
- ``uvs`` only when the file stores texture coordinates (OBJ ``vt``, PLY ``s t`` /
  ``u v`` / ``texture_u texture_v`` or a face ``texcoord`` list, glTF ``TEXCOORD_n``);
  otherwise ``None``.  The convention is OBJ's: (0, 0) is the bottom-left of the image,
  v grows upwards (glTF's top-left origin is flipped on load).  A file material's
  texture transform (MTL ``-s``/``-o``, glTF KHR_texture_transform) is applied to them.
- ``colors``: linear RGB.  OBJ ``v x y z r g b`` and PLY ``red green blue`` hold display
  colours, as MeshLab, Blender and scanners write them: sRGB-encoded, 0..1 floats or
  8-bit integers (/ 255), decoded to linear here (negative values read as 0); glTF
  ``COLOR_0`` is linear by the specification (normalised integers / their maximum) and
  is kept as it is.  They multiply kd in both backends (scene/arrays.Mesh.colors).
- ``face_material`` and ``materials``: the file's materials
  (:class:`~cgrender.geometry.file_material.FileMaterial`) and which face uses which.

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
absolute path (and ``file:line`` for OBJ/MTL statements) and one line of reason (missing
file, unsupported format, parse error, no faces, nothing left after cleaning, a bad MTL
line, a malformed glTF).  ``load_mesh`` never lets a reader's exception escape.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..core.parallel import run_ranges, split
from ..core.transform import transform_normals, transform_points
from ..errors import Location, MeshError
from .cleaning import KEEP, NON_FINITE, OUT_OF_RANGE, REPEATED, ZERO_AREA, face_status
from .normals import face_chunk, normals_from_sums, sums_shape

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
    colors    : (n, 3) float64 linear vertex colours (OBJ ``v x y z r g b``, PLY
                ``red green blue``, glTF ``COLOR_0``), or None
    face_material : (m,) int32 index into ``materials`` per face, -1 = no file material
                (the scene object's own material), or None when the file has none
    materials : tuple of :class:`~cgrender.geometry.file_material.FileMaterial`, the
                file's materials (OBJ ``usemtl`` + MTL, glTF ``materials``) in first-use order
    area_normals : (n, 3) float64, the area-weighted vertex normals of positions and
                faces (normals.vertex_normals, up to the order of its additions) when the
                file has no normals and the cleaning pass could make them on the way, or
                None.  Not the file's normals: ``normals`` stays None.  For an affine
                model matrix with linear part L the world cross product of a face is
                det(L) L^-T c, so these sums move to world space as normals do
                (scene/build.py uses them so)
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    uvs: np.ndarray | None
    warnings: list[str]
    colors: np.ndarray | None = None
    face_material: np.ndarray | None = None
    materials: tuple = ()
    area_normals: np.ndarray | None = None


def _one_line(text: str, limit: int = 300) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def load_mesh(path, *, location: Location | None = None,
              spare: dict | None = None) -> MeshData:
    """Read a triangle mesh file; see the module docstring for what is kept and dropped.

    Parameters
    ----------
    path : str | os.PathLike
        OBJ, PLY, STL, OFF, glTF or GLB file (chosen by extension, case-insensitive).
    location : Location, optional
        Where the scene refers to the file; attached to any :class:`MeshError` raised.
    spare : dict, optional
        For a caller that keeps the MeshData (scene/build.py's file cache) and also
        needs float32 copies of it for the kernels: the loader adds the ones it can make
        on the way, new arrays that share no memory with the MeshData, each equal to
        what the caller would make from it: ``"positions32"`` (n, 3) float32,
        ``positions + 0`` rounded (+0 for -0: scene/build._world_points32);
        ``"normals32"`` (n, 3) float32, area_normals rounded; ``"faces"`` (m, 3) int32
        C-contiguous, equal to faces.  With ``"faces"`` given, MeshData.faces is a
        read-only view into the file's records (a binary PLY of triangles that the
        cleaning left whole), not a contiguous array.

    Returns
    -------
    MeshData with positions (n, 3) float64, faces (m, 3) int32, normals (n, 3) float64 or
    None, uvs (n, 2) float64 or None, warnings list[str].

    Raises
    ------
    MeshError
        ``"mesh file <absolute path>: <one-line reason>"`` for a missing or unreadable
        file, an unsupported format, a file with no faces, or one with no valid faces left
        after cleaning.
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
    materials: tuple = ()
    try:
        if ext == ".obj":
            parts, materials = _read_obj_parts(p, warnings, location)
        elif ext in (".gltf", ".glb"):
            from .gltf import read_gltf_parts
            parts, materials = read_gltf_parts(p, warnings, location)
        elif ext == ".ply":
            parts = _read_ply_parts(p, warnings, spare)
        else:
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

    positions, faces, normals, uvs, colors, face_mat, w = _concatenate([q[1] for q in meshes])
    warnings += w
    if spare is not None and (len(meshes) != 1 or not np.array_equal(meshes[0][1][4],
                                                                      np.eye(4))):
        spare.clear()                       # positions concatenated or moved
    return _clean(positions, faces, normals, uvs, warnings, fail, colors, face_mat, materials,
                  spare)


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


def _read_parts(p: Path, ext: str, warnings: list[str]):
    """Load with trimesh; return a list of ("mesh", (pos, faces, normals, uvs, M)),
    ("points", n) or ("other", 0)."""
    kwargs = {}
    if ext == ".ply":
        # fix_texture=True splits vertices per face-texcoord and then silently drops the
        # file's normals whenever it removes an unreferenced vertex; per-vertex s,t need
        # no splitting.  Wedge (per-face) texcoords are handled by the reload below.
        kwargs = {"fix_texture": False}

    loaded = _load(p, ext, **kwargs)
    if ext == ".ply":
        raw = getattr(loaded, "metadata", {}).get("_ply_raw", {})
        face_props = raw.get("face", {}).get("properties", {}) if isinstance(raw, dict) else {}
        if "texcoord" in face_props:
            loaded = _load(p, ext, fix_texture=True)
    return _extract(loaded)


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
            parts.append(("mesh", (pos, faces, _file_vertex_normals(geom), _file_uvs(geom), m,
                                   None, None)))
        elif isinstance(geom, trimesh.PointCloud):
            parts.append(("points", len(geom.vertices)))
        else:
            parts.append(("other", 0))
    return parts


def stack_parts(values, sizes, width: int, fill: float):
    """The parts' per-vertex (sizes[i], width) arrays stacked, a part without one (None)
    filled with ``fill`` (uvs 0, colours 1); None when no part has one."""
    if all(v is None for v in values):
        return None
    return np.concatenate([v if v is not None else np.full((n, width), fill)
                           for v, n in zip(values, sizes)])


def _concatenate(meshes):
    """Apply each part's transform and stack the parts, offsetting face indices.

    A part is (positions, faces, normals|None, uvs|None, M, colors|None, face_material|None)."""
    warnings: list[str] = []
    pos_list, face_list, nrm_list, uv_list, col_list, fm_list = [], [], [], [], [], []
    if len(meshes) == 1 and np.array_equal(meshes[0][4], np.eye(4)):
        pos, faces, nrm, uv, _, col, fm = meshes[0]     # one part in place: nothing to copy
        return pos, faces, nrm, uv, col, fm, warnings    # fm None: no file materials
    offset = 0
    for pos, faces, nrm, uv, m, col, fm in meshes:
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
        col_list.append(col)
        fm_list.append(np.full(len(faces), -1, np.int32) if fm is None else fm)
        offset += len(pos)

    positions = np.concatenate(pos_list)
    faces = np.concatenate(face_list)
    normals = uvs = colors = None
    if all(n is not None for n in nrm_list):
        normals = np.concatenate(nrm_list)
    elif any(n is not None for n in nrm_list):
        warnings.append("only some parts have vertex normals: file normals ignored")
    sizes = [len(p) for p in pos_list]
    uvs = stack_parts(uv_list, sizes, 2, 0.0)
    if uvs is not None and any(u is None for u in uv_list):
        warnings.append("only some parts have texture coordinates: the others get uv = (0, 0)")
    colors = stack_parts(col_list, sizes, 3, 1.0)
    face_mat = np.concatenate(fm_list)
    return positions, faces, normals, uvs, colors, face_mat, warnings


def _read_obj_parts(p: Path, warnings: list[str], location):
    """OBJ through geometry/obj.py: fan-triangulated, vertices split per distinct
    (v, vt, vn[, material]) combination, in v order, MTL materials read (geometry/mtl.py).

    Faces with an index of 0 or out of range (v, vt or vn), or fewer than 3 corners,
    are dropped with a warning.  uvs (normals) are kept when every kept corner has a vt
    (vn); otherwise they are dropped with a warning.  A material's colour-texture
    transform (MTL ``-s`` / ``-o``) is applied to the uvs of its faces."""
    from .mtl import find_file, read_mtl
    from .obj import BAD, read_obj

    d = read_obj(p, location=location)
    sizes = d.sizes
    nf = len(sizes)
    if nf == 0:
        return ([("points", len(d.positions))] if len(d.positions) else []), ()
    corner_face = np.repeat(np.arange(nf), sizes)
    bad_c = (d.corner_v == BAD) | (d.corner_t == BAD) | (d.corner_n == BAD)
    bad_f = sizes < 3
    bad_f[corner_face[bad_c]] = True
    if bad_f.any():
        warnings.append(f"dropped {int(bad_f.sum())} OBJ faces with vertex, uv or normal "
                        "indices out of range (or fewer than 3 corners)")
    keep = np.flatnonzero(~bad_f)
    if len(keep) == 0:
        raise MeshError(f"mesh file {p}: no valid faces left after cleaning (of {nf}): "
                        + "; ".join(warnings), location=location)

    # file materials: every usemtl name looked up in the mtllib files
    libs: dict = {}
    for name in d.mtllibs:
        found = find_file(p.parent, name, warnings, "material library")
        if found is None:
            warnings.append(f"material library not found: {name!r} (looked in {p.parent})")
            continue
        libs.update({k: v for k, v in read_mtl(found, warnings).items() if k not in libs})
    materials, remap = [], np.full(len(d.material_names) + 1, -1, np.int32)
    missing = []
    for i, name in enumerate(d.material_names):
        if name in libs:
            remap[i] = len(materials)
            materials.append(libs[name])
        else:
            missing.append(name)
    if missing:
        warnings.append(f"materials not defined in any mtllib ({', '.join(map(repr, missing))}): "
                        "those faces use the object's material")
    face_mat = remap[d.face_material[keep]]      # -1 -> remap[-1] = -1

    # fan triangulation of the kept faces: (c0, c_i, c_i+1), i = 1 .. k-2
    k = sizes[keep]
    start = d.offsets[:-1][keep]
    ntri = k - 2
    tri_face = np.repeat(np.arange(len(keep)), ntri)
    local = np.arange(int(ntri.sum())) - np.repeat(np.cumsum(ntri) - ntri, ntri)
    first = start[tri_face]
    corners = np.stack([first, first + 1 + local, first + 2 + local], axis=1)
    tri_mat = face_mat[tri_face]

    used = np.zeros(len(d.corner_v), bool)
    used[corners.ravel()] = True
    t_all, n_all = d.corner_t, d.corner_n
    has_t = t_all[used] >= 0
    has_n = n_all[used] >= 0
    use_t = bool(has_t.all()) and len(d.texcoords) > 0
    use_n = bool(has_n.all()) and len(d.normals) > 0
    lost = [w for w, h, u in (("texture coordinates", has_t, use_t), ("normals", has_n, use_n))
            if h.any() and not u]
    if lost:
        warnings.append(f"the file's {' and '.join(lost)} could not be used "
                        "(not given for every face corner?)")

    # one vertex per distinct (v, vt, vn, material-with-uv-transform) combination
    transformed = [i for i, m in enumerate(materials) if _uv_map(m) is not None]
    cm = np.full(len(d.corner_v), -1, np.int64)
    if transformed and use_t:
        cm[corners.ravel()] = np.repeat(tri_mat, 3)
        cm[~np.isin(cm, transformed)] = -1
    cols = [d.corner_v]
    if use_t:
        cols.append(t_all)
    if use_n:
        cols.append(n_all)
    if transformed and use_t:
        cols.append(cm)
    flat = corners.ravel()
    # one int64 key per corner, v most significant (so vertices come out in v order)
    spans = [len(d.positions)] + [int(c.max()) + 2 if len(c) else 1 for c in cols[1:]]
    if float(np.prod(np.asarray(spans, np.float64))) < 2.0 ** 62:
        key = cols[0][flat].astype(np.int64)
        for c, span in zip(cols[1:], spans[1:]):
            key = key * span + (c[flat].astype(np.int64) + 1)
        _, first_at, inverse = np.unique(key, return_index=True, return_inverse=True)
    else:
        key = np.stack([c[flat] for c in cols], axis=1)
        _, first_at, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    # vertices sorted by (v, vt, vn): the file's v order, seam copies next to each other
    faces = inverse.reshape(-1, 3).astype(np.int64)
    rep = flat[first_at]                                 # a corner for each vertex
    positions = d.positions[d.corner_v[rep]]
    colors = None if d.colors is None else _srgb_to_linear(d.colors[d.corner_v[rep]])
    uvs = d.texcoords[t_all[rep]] if use_t else None
    normals = d.normals[n_all[rep]] if use_n else None
    if transformed and use_t:
        uvs = uvs.copy()
        vm = cm[rep]
        for i in transformed:
            sel = vm == i
            tex = _uv_map(materials[i])
            uvs[sel] = uvs[sel] * np.asarray(tex.uv_scale) + np.asarray(tex.uv_offset)
    part = (positions, faces, normals, uvs, np.eye(4), colors, tri_mat.astype(np.int32))
    return [("mesh", part)], tuple(materials)


_PLY_UV_NAMES = (("s", "t"), ("u", "v"), ("texture_u", "texture_v"),
                 ("texture_s", "texture_t"))


def _srgb_to_linear(c):
    """The sRGB decoding curve (IEC 61966-2-1), negative values read as 0."""
    c = np.maximum(np.asarray(c, np.float64), 0.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _packed_columns(cols, also32: bool = False):
    """The (n, k) float64 array of k same-typed column views that sit side by side in one
    record (PLY ``x y z`` read with one structured frombuffer), converted in one pass;
    None when they do not (then each column is converted on its own: 5x slower).

    also32: return (float64 array, float32 array) instead, the second ``float64 + 0``
    rounded to float32 (what scene/build._world_points32 makes of the first), made in
    the same pass over the file's records (None, None when they are not packed)."""
    a = [np.asarray(c) for c in cols]
    c0 = a[0]
    if c0.ndim != 1 or any(c.ndim != 1 or c.dtype != c0.dtype or c.shape != c0.shape
                           or c.strides != c0.strides for c in a):
        return (None, None) if also32 else None
    ptr = [c.__array_interface__["data"][0] for c in a]
    if any(ptr[i] != ptr[0] + i * c0.itemsize for i in range(len(a))) or not len(c0):
        return (None, None) if also32 else None
    block = np.lib.stride_tricks.as_strided(c0, shape=(len(c0), len(a)),
                                            strides=(c0.strides[0], c0.itemsize),
                                            writeable=False)
    out = np.empty(block.shape, np.float64)
    if not also32:
        in_row_ranges(len(out), lambda a, b: np.copyto(out[a:b], block[a:b]))
        return out
    out32 = np.empty(block.shape, np.float32)
    native32 = block.dtype == np.float32
    zero = np.float32(0.0) if native32 else 0.0

    def convert(a, b):
        # in blocks that stay in the cache between the two writes
        for i in range(a, b, _ROWS_IN_CACHE):
            j = min(b, i + _ROWS_IN_CACHE)
            np.copyto(out[i:j], block[i:j])
            # float32(x) + 0 in float32 is float32(float64(x) + 0) for float32 x (both
            # exact but for -0 -> +0); other types go through the float64 copy
            np.add(block[i:j] if native32 else out[i:j], zero, out=out32[i:j],
                   casting="same_kind")
    in_row_ranges(len(out), convert)
    return out, out32


#: rows of a vertex block converted at a time when two arrays are written from it
_ROWS_IN_CACHE = 8192


def in_row_ranges(n: int, fn) -> None:
    """``fn(a, b)`` for consecutive row ranges covering 0 .. n, on the thread pool of
    core/parallel.py (normals.face_chunk ranges: one, run here, below SPLIT_FACES rows).
    For numpy copies, casts and ufuncs of large arrays, which release the GIL: each is
    per-row work, so its result does not depend on the split, and two threads share
    both the arithmetic and the page faults of the new array's memory."""
    run_ranges(lambda a, b: fn(a, b), split(n, face_chunk(n)), ())


def _ply_vertices(p: Path, spare: dict | None = None):
    """(elements, positions, normals|None, uvs|None, colors|None) of a PLY file; with
    ``spare``, also spare["positions32"] when the coordinates are packed (load_mesh)."""
    from .ply import read_ply_file

    els = read_ply_file(p)
    v = els.get("vertex")
    if v is None or not all(c in v for c in "xyz"):
        raise ValueError("has no vertex element with x, y and z properties")
    col = lambda names: np.stack([np.asarray(v[c], np.float64) for c in names], axis=1)  # noqa: E731
    if spare is None:
        pos = _packed_columns([v[c] for c in "xyz"])
    else:
        pos, pos32 = _packed_columns([v[c] for c in "xyz"], also32=True)
        if pos32 is not None:
            spare["positions32"] = pos32
    pos = col("xyz") if pos is None else pos
    normals = col(("nx", "ny", "nz")) if all(c in v for c in ("nx", "ny", "nz")) else None
    uvs = next((col(n) for n in _PLY_UV_NAMES if all(c in v for c in n)), None)
    colors = None
    if all(c in v for c in ("red", "green", "blue")):
        raw = [np.asarray(v[c]) for c in ("red", "green", "blue")]
        colors = col(("red", "green", "blue"))
        if all(np.issubdtype(c.dtype, np.integer) for c in raw):
            colors = colors / 255.0
        colors = _srgb_to_linear(colors)      # display colours are sRGB-encoded
    return els, pos, normals, uvs, colors


def _read_ply_parts(p: Path, warnings: list[str], spare: dict | None = None):
    """PLY through geometry/ply.py: polygons fan-triangulated, vertex normals, uvs
    (``s t`` / ``u v`` / ``texture_u texture_v``) and colours (``red green blue``; 8-bit
    values are sRGB, decoded to linear); a face list ``texcoord`` (per-corner uvs, as
    MeshLab writes them) splits vertices per distinct (vertex, uv)."""
    els, pos, normals, uvs, colors = _ply_vertices(p, spare)
    f = els.get("face", {})
    lst = f.get("vertex_indices", f.get("vertex_index"))
    if not isinstance(lst, tuple) or len(lst[1]) <= 1:
        return [("points", len(pos))]
    vals, offsets = lst
    tc = f.get("texcoord")
    if (vals.ndim == 2 and vals.shape[1] == 3 and not isinstance(tc, tuple)
            and np.issubdtype(vals.dtype, np.integer)):
        # all triangles, a (m, 3) view into the file: no fan to build, and the cleaning
        # pass makes the one contiguous int32 copy
        faces = vals if vals.dtype in (np.int32, np.int64) else vals.astype(np.int64)
        return [("mesh", (pos, faces, normals, uvs, np.eye(4), colors, None))]
    vals = vals.reshape(-1).astype(np.int64)
    offsets = np.asarray(offsets, np.int64)        # a range for a constant-length list
    sizes = np.diff(offsets)
    keep = np.flatnonzero(sizes >= 3)
    if len(keep) < len(sizes):
        warnings.append(f"dropped {len(sizes) - len(keep)} PLY faces with fewer than 3 corners")
    k, start = sizes[keep], offsets[:-1][keep]
    ntri = k - 2
    tri_face = np.repeat(np.arange(len(keep)), ntri)
    local = np.arange(int(ntri.sum())) - np.repeat(np.cumsum(ntri) - ntri, ntri)
    first = start[tri_face]
    corners = np.stack([first, first + 1 + local, first + 2 + local], axis=1)
    faces = vals[corners]
    if isinstance(tc, tuple) and np.array_equal(tc[1], 2 * offsets):
        # wedge uvs: one vertex per distinct (vertex, uv) pair of the corners used
        if spare is not None:
            spare.clear()                   # the vertices are made again
        wedge = tc[0].astype(np.float64).reshape(-1, 2)
        flat = corners.ravel()
        vi = vals[flat]
        bad = (vi < 0) | (vi >= len(pos))
        vi = np.where(bad, 0, vi)
        key = np.column_stack([vi, wedge[flat]])
        _, first_at, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        rep = flat[first_at]
        faces = inverse.reshape(-1, 3).astype(np.int64)
        faces[bad.reshape(-1, 3).any(axis=1)] = -1      # dropped by the cleaning
        src = vals[rep].clip(0, len(pos) - 1)
        pos = pos[src]
        normals = None if normals is None else normals[src]
        colors = None if colors is None else colors[src]
        uvs = wedge[rep]
    return [("mesh", (pos, faces, normals, uvs, np.eye(4), colors, None))]


def _uv_map(m):
    """The texture of material m whose uv transform the uvs take (its colour map first)."""
    for t in (m.kd_map, *m.maps):
        if t is not None and t.has_transform:
            return t
    return None


# --------------------------------------------------------------------------- cleaning


def _clean(positions, faces, normals, uvs, warnings, fail, colors=None, face_mat=None,
           materials=(), spare: dict | None = None) -> MeshData:
    n = len(positions)
    m_total = len(faces)
    if face_mat is None and len(materials):
        face_mat = np.full(m_total, -1, np.int32)
    if n >= 2**31:
        raise fail(f"too many vertices ({n}) for int32 indices")

    # steps 1-3 classified in one compiled pass (geometry/cleaning.py): status is the
    # first rule that drops each face
    if faces.dtype not in (np.int32, np.int64):
        faces = faces.astype(np.int64)
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    faces = faces.reshape(-1, 3)
    if faces.dtype.byteorder not in ("=", "|", "<" if np.little_endian else ">"):
        faces = faces.astype(faces.dtype.newbyteorder("="))   # big-endian PLY lists
    # a binary PLY's triangles, read-only int32 rows of the file's records: when the
    # cleaning keeps them all they can stay the MeshData's faces, and the pass's
    # contiguous copy goes to the caller's spare (load_mesh)
    records = (faces if spare is not None and faces.dtype == np.int32
               and not faces.flags.writeable and not faces.flags.c_contiguous else None)
    # without file normals the same pass adds up the vertex-normal sums (kept below when
    # the faces it drops added nothing to them)
    sums = None if normals is not None else np.zeros(sums_shape(len(faces), n))
    counts = np.zeros(5, np.int64)
    status, finite_v, faces = face_status(positions, faces, DEGENERATE_AREA_REL, sums=sums,
                                          counts=counts)

    # 1. out-of-range indices (negative ones too: no Python-style wrap-around here)
    if counts[OUT_OF_RANGE]:
        warnings.append(f"dropped {int(counts[OUT_OF_RANGE])} faces with vertex indices "
                        f"outside [0, {n})")

    # 2. non-finite vertex coordinates
    remap = None
    if not finite_v.all():
        nonfinite = int((~finite_v).sum())
        warnings.append(
            f"removed {nonfinite} vertices with NaN/inf coordinates and dropped the "
            f"{int(counts[NON_FINITE])} faces using them"
        )
        # remove the bad vertices, keeping the others in order
        remap = np.cumsum(finite_v) - 1
        positions = positions[finite_v]
        if normals is not None:
            normals = normals[finite_v]
        if uvs is not None:
            uvs = uvs[finite_v]
        if colors is not None:
            colors = colors[finite_v]

    # 3. degenerate faces: repeated index or (near) zero area relative to the bbox
    if counts[REPEATED] or counts[ZERO_AREA]:
        warnings.append(
            f"dropped {int(counts[REPEATED] + counts[ZERO_AREA])} degenerate faces "
            f"({int(counts[REPEATED])} with a repeated vertex, {int(counts[ZERO_AREA])} "
            f"with zero area)"
        )
    if counts[KEEP] < len(faces):
        keep = status == KEEP
        faces = faces[keep]
        if face_mat is not None:
            face_mat = face_mat[keep]
    if remap is not None:
        faces = remap[faces]
    if spare is not None:
        if remap is not None:
            spare.pop("positions32", None)
        if records is not None and counts[KEEP] == m_total and remap is None:
            spare["faces"] = faces          # the pass's copy: the caller's
            faces = records

    if len(faces) == 0:
        raise fail(f"no valid faces left after cleaning (of {m_total}): " + "; ".join(warnings))

    # the sums are those of the kept faces when no vertex went (no index moved) and no
    # face was dropped for its area (a repeated corner's cross product is exactly 0);
    # else the normals are computed from the cleaned mesh where they are needed
    area_normals = None
    if sums is not None and remap is None and not counts[ZERO_AREA]:
        out32 = None if spare is None else np.empty((n, 3), np.float32)
        area_normals = normals_from_sums(sums, positions, faces, out32)
        if out32 is not None:
            spare["normals32"] = out32
    del sums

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
            warnings.append(f"replaced {int((~fin).any(axis=1).sum())} NaN/inf texture "
                            "coordinates by 0")
            uvs = np.where(fin, uvs, 0.0)

    return MeshData(
        positions=np.ascontiguousarray(positions, dtype=np.float64),
        faces=faces if faces is records else np.ascontiguousarray(faces, dtype=np.int32),
        normals=None if normals is None else np.ascontiguousarray(normals, dtype=np.float64),
        uvs=None if uvs is None else np.ascontiguousarray(uvs, dtype=np.float64),
        warnings=warnings,
        colors=None if colors is None else np.ascontiguousarray(colors, dtype=np.float64),
        face_material=np.ascontiguousarray(face_mat, np.int32) if len(materials) else None,
        materials=tuple(materials),
        area_normals=area_normals,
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
        from .ply import read_ply
        els = read_ply(p.read_bytes())
    except MemoryError:
        raise fail("out of memory while reading the file") from None
    except Exception as exc:
        raise fail(f"cannot parse PLY file ({type(exc).__name__}: {exc})") from exc
    raw = els.get("vertex")
    if raw is None:
        raise fail("has no vertex element")
    if not all(c in raw for c in "xyz"):
        raise fail("vertices need x, y and z properties")
    pos = np.stack([np.asarray(raw[c], np.float64).reshape(-1) for c in "xyz"], axis=1)
    normals = None
    if all(c in raw for c in ("nx", "ny", "nz")):
        normals = np.stack([np.asarray(raw[c], np.float64).reshape(-1)
                            for c in ("nx", "ny", "nz")], axis=1)
    colors = None
    eight_bit = False
    if all(c in raw for c in ("red", "green", "blue")):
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


def load_gltf_skin(path, *, location: Location | None = None) -> SkinData:
    """Read the skin data glTF keeps and trimesh drops: JOINTS_n / WEIGHTS_n, the skin's
    joints, their hierarchy, rest transforms and inverse bind matrices.

    Reads ``.glb`` (binary chunk) and ``.gltf`` (external or base64 ``data:`` buffers)
    through geometry/gltf.py's GltfFile (container, buffers, bounds-checked and sparse
    accessors).  Matrices are column-major in the file and returned as ordinary (row,
    column) arrays acting on column vectors.  Raises MeshError for a missing or malformed
    file, a file without a skinned mesh or non-triangle primitives.
    """
    from .gltf import GltfFile, node_matrix

    p = Path(path).absolute()
    if not p.is_file():
        raise MeshError(f"glTF skin {p}: {'file not found' if not p.exists() else 'is not a file'}",
                        location=location)
    # the container, buffers and bounds-checked accessors of the file-material reader
    g = GltfFile(p, location)
    doc, fail, accessor = g.doc, g.fail, g.accessor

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

    rest = np.stack([node_matrix(nodes[n]) for n in names_idx])
    if "inverseBindMatrices" in skin:
        ibm = (accessor(skin["inverseBindMatrices"]).astype(np.float64)
               .reshape(-1, 4, 4).transpose(0, 2, 1))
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
    return SkinData(np.ascontiguousarray(np.concatenate(pos)),
                    np.ascontiguousarray(np.concatenate(fcs), dtype=np.int32),
                    normals, np.ascontiguousarray(joints, dtype=np.int32),
                    np.ascontiguousarray(weights),
                    names, np.asarray(parents, dtype=np.int64), rest, np.ascontiguousarray(ibm))
