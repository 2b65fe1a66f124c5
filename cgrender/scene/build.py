"""Scene IR -> scene arrays (the kernel contract of :mod:`cgrender.scene.arrays`).

The build order, written out in one place:

1. camera: look-at basis, view and projection matrices for the render size;
2. materials: one row per material used, in order of first use;
3. lights: kinds, positions, unit directions, intensities;
4. objects: each mesh file (through geometry.mesh_io) or primitive (geometry.primitives)
   is moved to world space by its model matrix M (positions by M, normals by the inverse
   transpose of its linear part; a mirroring M, det < 0, reverses the winding so CCW
   stays the front), given area-weighted vertex normals where the file had none and
   zero uvs where it had no texture coordinates, and appended to one world-space mesh;
   a mesh file's own materials (OBJ/MTL, glTF) become per-face material ids unless the
   object names a material (scene/file_materials.py); its vertex colours (linear,
   geometry/mesh_io.py) become Mesh.colors, white for the scene's other vertices, and
   arrays.NO_COLORS when no object has any (displacement, which re-tessellates, drops them);
   a material with a displacement map first tessellates and displaces the object
   (geometry/displacement.py, in world space, so ``scale`` is in world units);
   a Bezier curve is a tube (geometry.bezier.curve_mesh) whose control polygon and joint
   markers add materials of their own (per-face groups), Bezier patches one welded
   mesh (geometry.bezier_surface.tessellate_patches);
5. textures: every texture the materials use, read once (film.image_io.read_texture)
   and packed with its mipmap pyramid into one atlas (textures/atlas.py), with each
   material's kd / ks / bump / normal-map / emission / cut-out slot;
   ``render.texture_filter`` replaces every texture's filter.  An object whose material
   reads textures must have uvs.
   Spheres with a textured material are traced as their triangles (which carry the
   uvs), not as analytic spheres.
6. implicit surfaces and point clouds (scene/shapes.py): an implicit object is compiled
   to a world-space program for the tracer (arrays.Implicits) and polygonised by
   marching cubes into the mesh for the rasterizer; a point object becomes rows of
   arrays.Points (no triangles), with a material per distinct point colour.

Mesh files and world-space meshes are cached between builds, keyed by content (see
"caches" below): a render at another time or from another camera rebuilds no geometry
that did not change.
"""
from __future__ import annotations

import dataclasses
import math
import os
import threading
import warnings
from collections import OrderedDict
from pathlib import Path

import numpy as np

from ..core.transform import look_at, orthographic, perspective, transform_normals, transform_points
from ..errors import MeshError
from ..film.image_io import read_texture, read_texture_channels
from ..geometry.bezier import curve_mesh
from ..geometry.bezier_surface import read_patches, tessellate_patches
from ..geometry.cleaning import contiguous_faces
from ..geometry.displacement import displace, displace_adaptive
from ..geometry.mesh_io import in_row_ranges, load_mesh
from ..geometry.normals import vertex_normals
from ..geometry.primitives import triangle_mesh_from_params
from ..geometry.subdivision import subdivide_mesh_file, subdivide_primitive
from ..textures.atlas import TextureAtlas
from ..textures.lookup import sample_points
from . import arrays as A
from . import schema as S
from .file_materials import face_materials, resolve
from .shapes import implicits_table, object_points, points_table, world_program


def make_camera(cam: S.Camera, width: int, height: int) -> A.Camera:
    """Camera arrays for an image of width x height pixels (aspect = width / height)."""
    view, right, up, forward = look_at(cam.position, cam.look_at, cam.up)
    aspect = width / height
    if cam.type == "orthographic":
        proj = orthographic(cam.height, aspect, cam.near, cam.far)
        kind = A.PROJ_ORTHOGRAPHIC
    else:
        proj = perspective(cam.fov, aspect, cam.near, cam.far)
        kind = A.PROJ_PERSPECTIVE
    return A.Camera(projection=kind, position=np.asarray(cam.position, np.float64),
                    right=right, up=up, forward=forward, fov_y=math.radians(cam.fov),
                    ortho_height=float(cam.height), near=float(cam.near),
                    far=float(cam.far), width=int(width), height=int(height),
                    view=view, proj=proj)


def make_lights(lights) -> A.Lights:
    k = len(lights)
    kind = np.zeros(k, np.int8)
    pos = np.zeros((k, 3), np.float32)
    direction = np.zeros((k, 3), np.float32)
    inten = np.zeros((k, 3), np.float32)
    eu = np.zeros((k, 3), np.float32)
    ev = np.zeros((k, 3), np.float32)
    codes = {"ambient": A.LIGHT_AMBIENT, "point": A.LIGHT_POINT,
             "directional": A.LIGHT_DIRECTIONAL, "area": A.LIGHT_AREA}
    for i, light in enumerate(lights):
        kind[i] = codes[light.type]
        inten[i] = light.intensity
        if light.position is not None:
            pos[i] = light.position
        if light.direction is not None:
            d = np.asarray(light.direction, np.float64)
            direction[i] = d / np.linalg.norm(d)
        if light.type == "area":
            u = np.asarray(light.u, np.float64)
            v = np.asarray(light.v, np.float64)
            n = np.cross(u, v)
            direction[i] = n / np.linalg.norm(n)
            eu[i] = u
            ev[i] = v
    return A.Lights(kind=kind, position=pos, direction=direction, intensity=inten, u=eu, v=ev)


def make_materials(materials) -> A.Materials:
    f3 = lambda attr: np.array([getattr(m, attr) for m in materials], np.float32).reshape(-1, 3)
    f1 = lambda attr: np.array([getattr(m, attr) for m in materials], np.float32)
    g = lambda attr, d: [getattr(m, attr, d) for m in materials]    # noqa: E731
    return A.Materials(ka=f3("ka"), kd=f3("kd"), ks=f3("ks"), shininess=f1("shininess"),
                       reflectance=f3("reflectance"), transmission=f3("transmission"),
                       ior=f1("ior"),
                       ke=np.array(g("ke", (0.0, 0.0, 0.0)), np.float32).reshape(-1, 3),
                       alpha=np.array(g("alpha", 1.0), np.float32),
                       alpha_cutoff=np.array(g("alpha_cutoff", 0.0), np.float32))


class _TextureBuilder:
    """Reads each texture file once and packs the scene's textures (build step 5)."""

    def __init__(self, texture_filter: str | None):
        self.atlas = TextureAtlas(texture_filter)
        self.images: dict = {}

    def image(self, tex: S.Texture):
        key = (str(tex.path), tex.colorspace, getattr(tex, "channel", "rgb"))
        if key not in self.images:
            self.images[key] = _read_image(tex)
        return self.images[key]

    def add(self, tex: S.Texture | None, atlas: TextureAtlas | None = None) -> int:
        atlas = atlas or self.atlas
        if tex is None:
            return -1
        if tex.kind == "checker":
            return atlas.add_checker(tex.scale, tex.colors, tex.filter)
        image = self.image(tex)
        if image is None:       # an alpha channel the image does not have: opaque
            return -1
        return atlas.add_image((str(tex.path), tex.colorspace, getattr(tex, "channel", "rgb")),
                               image, tex.wrap, tex.filter)

    def heights(self, tex: S.Texture):
        """uvs (k, 2) -> red channel of ``tex``, bilinear at level 0 (displacement)."""
        one = TextureAtlas()
        t = self.add(tex, one)
        packed = one.finish([-1], [-1], [-1], [0.0], [-1])
        return lambda uvs: sample_points(packed, t, A.FILTER_BILINEAR,
                                         np.ascontiguousarray(uvs, np.float64))[:, 0]

    def finish(self, materials) -> A.Textures:
        slots = [(self.add(m.kd_texture), self.add(m.ks_texture), self.add(m.bump),
                  float(m.bump_strength), self.add(m.normal_map),
                  self.add(getattr(m, "ke_texture", None)),
                  self.add(getattr(m, "alpha_texture", None)),
                  float(getattr(m, "normal_scale", 1.0)),
                  self.add(getattr(m, "mr_texture", None)), _pbr_row(m)) for m in materials]
        cols = list(zip(*slots)) if slots else [[] for _ in range(10)]
        return self.atlas.finish(*cols)


def _read_image(tex: S.Texture):
    """The decoded texels of an image texture, through the image cache when it is a file
    (key: the file's stamp, colour space and channel; read-only arrays)."""
    data, channel = getattr(tex, "data", None), getattr(tex, "channel", "rgb")
    stamp = _file_key(tex.path) if data is None else None
    key = None if stamp is None else (stamp, tex.colorspace, channel)
    image = None if key is None else _lru_get(_IMAGES, key)
    if image is not None:
        return image
    BUILD_COUNTS["image"] += 1
    if data is None and channel == "rgb":
        image = read_texture(tex.path, tex.colorspace)
    else:               # file materials: embedded images, single channels
        image = read_texture_channels(tex.path, tex.colorspace, channel, data)
    if key is not None and isinstance(image, np.ndarray):
        image = _frozen(image)
        _lru_put(_IMAGES, key, image)
    return image


def _textures_key(texture_filter, materials):
    """Content key of the scene's texture atlas: the filter override and, per material,
    its texture slots (each texture's fields and its file's stamp) and strengths."""
    def tex(t):
        if t is None:
            return None
        stamp = (_file_key(t.path) if t.path is not None and getattr(t, "data", None) is None
                 else None)
        return (_value_key(t), stamp)

    try:
        return (texture_filter, tuple(
            (tex(m.kd_texture), tex(m.ks_texture), tex(m.bump), float(m.bump_strength),
             tex(m.normal_map), tex(getattr(m, "ke_texture", None)),
             tex(getattr(m, "alpha_texture", None)), float(getattr(m, "normal_scale", 1.0)),
             tex(getattr(m, "mr_texture", None)), _pbr_row(m))
            for m in materials))
    except TypeError:
        return None


def _finish_textures(builder: "_TextureBuilder", texture_filter, materials) -> A.Textures:
    """builder.finish(materials) through the atlas cache; the arrays returned are copies
    (the caller's to change), the cached ones read-only."""
    key = _textures_key(texture_filter, materials)
    hit = None if key is None else _lru_get(_TEXTURES, key)
    if hit is None:
        BUILD_COUNTS["textures"] += 1
        hit = builder.finish(materials)
        if key is None:
            return hit
        hit = A.Textures(*(_frozen(x) if isinstance(x, np.ndarray) else x for x in hit))
        _lru_put(_TEXTURES, key, hit)
    return A.copy_textures(hit)


def _pbr_row(m) -> tuple:
    """Textures.mat_pbr row of material m: (baseColorFactor, metallic, roughness, 1) for a
    glTF material converted per shading point, zeros otherwise."""
    pbr = getattr(m, "pbr", None)
    if pbr is None:
        return (0.0,) * 6
    base, metallic, roughness = pbr
    return (*(float(c) for c in base), float(metallic), float(roughness), 1.0)


def object_geometry(obj, colors: list | None = None, area_normals: list | None = None):
    """Object-space (positions, faces, normals|None, uvs|None) of one scene object;
    ``colors``, when given, receives the mesh file's linear vertex colours (or None),
    ``area_normals`` the vertex normals its cleaning pass computed when the file has none
    (MeshData.area_normals, or None)."""
    sub = getattr(obj, "subdivide", None)     # geometry/subdivision.py: welded, normals recomputed
    if isinstance(obj, S.MeshObject):
        if obj.animation is not None or obj.blend_shapes:
            from ..animation import blend_shapes  # glTF clips, skins, morph targets
            data = blend_shapes.object_geometry(obj)
        elif sub is None:
            data = _load_mesh_file(obj.path, obj.location)
        else:
            data = subdivide_mesh_file(obj.path, sub.scheme, sub.levels, tags=sub.tag_keys(),
                                       location=sub.location)
        for w in data.warnings:
            warnings.warn(f"{obj.location or obj.path}: {w}", stacklevel=2)
        if colors is not None:
            colors.append(data.colors)
        if area_normals is not None:
            area_normals.append(getattr(data, "area_normals", None))
        if getattr(data, "materials", ()):      # file materials (scene/file_materials.py)
            mats, groups = face_materials(obj, data, resolve(obj, data))
            if groups is not None:
                return data.positions, data.faces, data.normals, data.uvs, (groups, mats)
    elif isinstance(obj, S.ImplicitObject):
        from ..geometry.implicit import object_mesh  # marching cubes
        return object_mesh(obj.tree, obj.bounds, obj.resolution)
    elif isinstance(obj, S.CurveObject):
        return _curve_geometry(obj)
    elif isinstance(obj, S.PatchObject):
        return _patch_geometry(obj)
    elif isinstance(obj, (S.SkeletonObject, S.SkinnedObject)):
        from ..animation import rig  # posed at the scene's time (animation)
        return rig.object_geometry(obj)
    else:
        data = triangle_mesh_from_params(obj.primitive, obj.params)
        if sub is not None:
            data = subdivide_primitive(data, sub.scheme, sub.levels, tags=sub.tag_keys(),
                                       location=sub.location)
    return data.positions, data.faces, data.normals, data.uvs


def _curve_geometry(obj: S.CurveObject):
    """A curve's tube (+ control polygon, joint markers) with a 5th item: the face groups
    of geometry.bezier.curve_mesh, which index (obj.material, *obj.part_materials)."""
    return curve_mesh(obj.segments, obj.radius, obj.sides, obj.samples, obj.caps,
                      obj.control_radius, obj.joint_radius, obj.tolerance)


def _patch_geometry(obj: S.PatchObject):
    """Welded, outward-oriented tessellation of a patch file or of inline grids."""
    grids = read_patches(obj.path) if obj.path is not None else obj.grids
    v, f, n, uv, _ = tessellate_patches(grids, obj.resolution)
    return v, f, n, uv


def _group_material_ids(obj, groups, mat_index: dict, mat_list: list) -> np.ndarray:
    """Per-face material rows for an object whose faces are split into material groups."""
    rows = []
    for m in (obj.material, *obj.part_materials):
        if id(m) not in mat_index:
            mat_index[id(m)] = len(mat_list)
            mat_list.append(m)
        rows.append(mat_index[id(m)])
    return np.asarray(rows, np.int32)[np.asarray(groups)]


def to_world(m: np.ndarray, positions, faces, normals):
    """Apply the model matrix: positions by M, normals by inv(M)^T, winding kept CCW."""
    p = _world_points(m, positions)
    f = np.asarray(faces, np.int32)
    if np.linalg.det(m[:3, :3]) < 0.0:
        f = f[:, ::-1]
    n = None if normals is None else transform_normals(m, np.asarray(normals, np.float64))
    return p, np.ascontiguousarray(f), n


def analytic_sphere(obj):
    """(world centre, radius) of a sphere primitive whose model matrix is a similarity
    (rotation, uniform scale, translation), else None: a sphere under a non-uniform scale
    is an ellipsoid, which the tracer then intersects as triangles."""
    if not isinstance(obj, S.PrimitiveObject) or obj.primitive != "sphere":
        return None
    if getattr(obj, "subdivide", None) is not None:   # the subdivided mesh is what is seen
        return None
    lin = np.asarray(obj.transform, np.float64)[:3, :3]
    gram = lin.T @ lin
    s2 = gram[0, 0]
    if not np.allclose(gram, s2 * np.eye(3), rtol=1e-9, atol=1e-12 * max(s2, 1e-300)):
        return None
    center = transform_points(obj.transform, np.asarray([obj.params["center"]], np.float64))[0]
    return center, float(obj.params["radius"]) * float(np.sqrt(s2))


# --------------------------------------------------------------------------- caches
#
# Renders of one scene at other times or from other cameras rebuild little: a build keeps
# each object's world-space mesh (positions, normals, uvs as float32, local indices, face
# groups) and each mesh file as read, keyed by their *content*, never by object identity:
#
# * a mesh file by (absolute path, size, mtime_ns, inode): rewriting the file rebuilds;
# * an object's world mesh by its source (the file key and subdivision settings, or the
#   primitive and its parameters), the bytes of its model matrix and whether its material
#   reads textures, so an object loaded again with the same content hits, and a moved or
#   edited one (or one whose file changed) misses;
# * a texture file's decoded texels by (file key, colour space, channel), and the whole
#   texture atlas by the filter override and every material's texture slots (each
#   texture's fields and file key) and strengths;
# * not cached: objects posed at the scene time (skins, skeletons, glTF clips, blend
#   shapes), curves, patches, implicit surfaces, point clouds, displaced objects
#   (adaptive displacement depends on the camera) and files with their own materials
#   (their material rows depend on the scene's overrides) -- the file itself still is;
# * nor a file mesh placed by the identity whose normals are the cleaning pass's: its
#   world mesh is the cached file's arrays converted to float32, made again for each
#   build and handed to the caller as they are (_converted_file); the build that reads
#   the file takes the float32 copies load_mesh made on the way instead (its ``spare``:
#   positions, normals and, for a binary PLY of triangles the cleaning kept whole, the
#   cleaning pass's contiguous faces, the file cache then keeping the file's read-only
#   records as the faces; its byte count leaves out the rest of the file's buffer).
#
# Cached arrays are read-only (``writeable = False``) so nothing can change them behind
# the key; build_arrays concatenates them into new, writable Mesh arrays, so the arrays a
# build returns are the caller's to modify.  Each cache keeps its last CACHE_ENTRIES
# entries and at most CACHE_BYTES of arrays (LRU).  ``BUILD_COUNTS`` counts the misses
# (tests, benchmarks); :func:`clear_caches` forgets everything.

#: entries and array bytes kept by each cache (least recently used dropped first)
CACHE_ENTRIES = 32
CACHE_BYTES = 1 << 30
#: misses since import: "part" world meshes built, "file" mesh files read, "image"
#: texture files decoded, "textures" texture atlases packed
BUILD_COUNTS = {"part": 0, "file": 0, "image": 0, "textures": 0}
_PARTS: OrderedDict = OrderedDict()
_FILES: OrderedDict = OrderedDict()
_IMAGES: OrderedDict = OrderedDict()     # decoded texture files
_TEXTURES: OrderedDict = OrderedDict()   # whole texture atlases (arrays.Textures)
_LOCK = threading.Lock()


def clear_caches() -> None:
    """Forget every cached mesh file and world mesh (the next build reads and builds all)."""
    with _LOCK:
        for cache in (_PARTS, _FILES, _IMAGES, _TEXTURES):
            cache.clear()


def _lru_get(cache: OrderedDict, key):
    with _LOCK:
        hit = cache.get(key)
        if hit is None:
            return None
        cache.move_to_end(key)
        return hit[0]


def _nbytes(v) -> int:
    if isinstance(v, np.ndarray):
        return v.nbytes
    if isinstance(v, tuple):
        return sum(_nbytes(x) for x in v)
    return 0


def _lru_put(cache: OrderedDict, key, value) -> None:
    """Keep ``value``; drop the oldest entries beyond CACHE_ENTRIES or CACHE_BYTES (the
    newest entry is kept whatever its size)."""
    with _LOCK:
        cache[key] = (value, _nbytes(value))
        total = sum(b for _, b in cache.values())
        while len(cache) > 1 and (len(cache) > CACHE_ENTRIES or total > CACHE_BYTES):
            _, (_, b) = cache.popitem(last=False)
            total -= b


def _frozen(a):
    """``a`` as a read-only array (a view: the caller's array is not touched), or None."""
    if a is None:
        return None
    v = np.asarray(a).view()
    v.flags.writeable = False
    return v


def _file_key(path):
    p = os.path.abspath(os.fspath(path))
    try:
        st = os.stat(p)
    except OSError:
        return None                 # load_mesh reports the missing file
    return (p, st.st_size, st.st_mtime_ns, st.st_ino)


def _value_key(v):
    """A hashable key for a parameter value: arrays by dtype, shape and bytes, dataclasses
    by their fields (``location``, which only names the scene line, left out)."""
    if isinstance(v, np.ndarray):
        return ("nd", v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, dict):
        return ("dict", tuple(sorted((str(k), _value_key(x)) for k, x in v.items())))
    if isinstance(v, (list, tuple)):
        return tuple(_value_key(x) for x in v)
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return (type(v).__name__,) + tuple(
            (f.name, _value_key(getattr(v, f.name))) for f in dataclasses.fields(v)
            if f.name != "location")
    if isinstance(v, Path):
        return str(v)
    hash(v)                         # anything else must already be a hashable value
    return v


def _load_mesh_file(path, location, spare: dict | None = None):
    """geometry.mesh_io.load_mesh through the file cache (arrays read-only).  On a miss,
    ``spare`` (a dict) gets load_mesh's float32 spares (new arrays, not cached: the
    caller's), on a hit nothing."""
    key = _file_key(path)
    data = None if key is None else _lru_get(_FILES, key)
    if data is None:
        BUILD_COUNTS["file"] += 1
        data = load_mesh(path, location=location, spare=spare)
        data = data._replace(**{f: _frozen(getattr(data, f)) for f in (
            "positions", "faces", "normals", "uvs", "colors", "face_material",
            "area_normals")})
        if key is not None:
            _lru_put(_FILES, key, data)
    return data


def _part_key(obj):
    """The content key of ``obj``'s world mesh, or None when it is not cached (see above)."""
    material = obj.material
    if getattr(material, "displacement", None) is not None:
        return None
    sub = getattr(obj, "subdivide", None)
    try:
        if type(obj) is S.PrimitiveObject:
            source = ("primitive", obj.primitive, _value_key(obj.params))
        elif (type(obj) is S.MeshObject and obj.animation is None and not obj.blend_shapes):
            fk = _file_key(obj.path)
            if fk is None:
                return None
            if sub is None:         # a file with its own materials is not cached whole
                data = _load_mesh_file(obj.path, obj.location)
                if getattr(data, "materials", ()):
                    return None
            source = ("mesh", fk)
        else:
            return None
        return (source, _value_key(sub),
                np.ascontiguousarray(obj.transform, np.float64).tobytes(),
                bool(getattr(material, "textures", ())))
    except TypeError:               # an unhashable parameter: build it every time
        return None


def _converted_file(obj, spare: dict | None = None) -> bool:
    """True when ``obj``'s world mesh is its cached mesh file's arrays converted to float32
    and nothing else: a file mesh without normals of its own (the cleaning pass's area
    normals serve), own materials, animation, subdivision or displacement, placed by the
    identity.  Such a part is not kept in the world-mesh cache: making it again from the
    file cache costs two float64 -> float32 conversions, the same as copying a cached one
    into the new arrays would, and a cold build then hands its fresh arrays to the caller
    instead of freezing them and copying them once more (~16 MB at 1.3M triangles).
    ``spare``: given to _load_mesh_file, which fills it when it reads the file."""
    if (type(obj) is not S.MeshObject or obj.animation is not None or obj.blend_shapes
            or getattr(obj, "subdivide", None) is not None
            or getattr(obj.material, "displacement", None) is not None
            or not np.array_equal(obj.transform, _IDENTITY) or _file_key(obj.path) is None):
        return False
    data = _load_mesh_file(obj.path, obj.location, spare)
    return data.normals is None and data.area_normals is not None and not data.materials


def _cached_part(obj, oi: int, camera, textures):
    """(:func:`_world_part` of ``obj`` through the world-mesh cache, fresh): ``fresh`` when
    the part's positions and normals were made by this call for this build alone (then
    build_arrays may keep them instead of copying them)."""
    spare: dict = {}
    if _converted_file(obj, spare):
        return _world_part(obj, oi, camera, textures, spare), True
    return _cached_world_part(obj, oi, camera, textures), False


def _cached_world_part(obj, oi: int, camera, textures):
    key = _part_key(obj)
    hit = None if key is None else _lru_get(_PARTS, key)
    if hit is not None:
        part, said = hit
        for w in said:              # the file's warnings, as a fresh build gives them
            warnings.warn(w.message, w.category, stacklevel=4)
        return part
    BUILD_COUNTS["part"] += 1
    if key is None:
        return _world_part(obj, oi, camera, textures)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        part = _world_part(obj, oi, camera, textures)
    for w in said:
        warnings.warn(w.message, w.category, stacklevel=4)
    part = tuple(_frozen(x) if isinstance(x, np.ndarray) else x for x in part)
    _lru_put(_PARTS, key, (part, tuple(said)))
    return part


def _world_points(m: np.ndarray, positions) -> np.ndarray:
    """transform_points, with the identity as one addition: ``p I + 0`` is ``p + 0``
    bit for bit (products with 1 and 0 are exact; + 0 turns -0 into +0 both ways)."""
    p = np.asarray(positions, np.float64)
    if np.array_equal(m, _IDENTITY):
        return p + 0.0
    return transform_points(m, p)


_IDENTITY = np.eye(4)


def _world_points32(positions) -> np.ndarray:
    """``_world_points(identity, positions)`` rounded to float32, without the float64
    array between: np.add makes ``p + 0`` in float64 and rounds each sum to float32 in
    small buffers, so the result is ``(p + 0).astype(float32)`` bit for bit (adding 0 in
    float32 after the rounding would not be: a tiny negative p rounds to -0, + 0 gives +0)."""
    p = np.asarray(positions, np.float64)
    out = np.empty(p.shape, np.float32)
    in_row_ranges(len(p), lambda a, b: np.add(p[a:b], 0.0, out=out[a:b], casting="same_kind"))
    return out


def _filled(m: int, value: int) -> np.ndarray:
    """``np.full(m, value, np.int32)``, filled in row ranges on the thread pool; zeros
    as ``np.zeros``, whose new pages the system gives already zeroed (a read of them
    maps the shared zero page; nothing is written here)."""
    if value == 0:
        return np.zeros(m, np.int32)
    out = np.empty(m, np.int32)
    in_row_ranges(m, lambda a, b: out[a:b].fill(value))
    return out


def _as_float32(a) -> np.ndarray:
    """``np.asarray(a, np.float32)`` (a new array unless ``a`` is float32 already),
    converted in row ranges on the thread pool (mesh_io.in_row_ranges)."""
    a = np.asarray(a)
    if a.dtype == np.float32:
        return a
    out = np.empty(a.shape, np.float32)
    in_row_ranges(len(a), lambda i, j: np.copyto(out[i:j], a[i:j], casting="same_kind"))
    return out


def _world_part(obj, oi: int, camera, textures, spare: dict | None = None):
    """One object's world-space mesh -> (positions (n, 3) f4, normals (n, 3) f4, uvs
    (n, 2) f4 or None (no texture coordinates: zeros), indices (m, 3) i4 local to the
    object, face groups (m,) or None, file material groups (groups, materials) or None,
    linear vertex colours (n, 3) f4 or None): build step 4 for one object.

    ``spare``: the float32 arrays load_mesh made on the way when it read the object's
    file for this build (_converted_file), taken instead of converting the cached ones
    again where the part is exactly them (placed by the identity, not displaced)."""
    file_colors: list = []
    file_area: list = []
    positions, faces, normals, uvs, *face_groups = object_geometry(obj, file_colors, file_area)
    area = file_area[0] if file_area and normals is None else None
    material = obj.material
    if area is not None and np.array_equal(obj.transform, _IDENTITY):
        spare = spare or {}
        if getattr(material, "displacement", None) is None:
            # nothing moves and nothing needs float64 world positions: straight to float32
            p = spare.get("positions32")
            p = _world_points32(positions) if p is None else p
            f = spare.get("faces")
            if f is None:
                # the cached faces are copied: by _joined, in row ranges, when they are
                # contiguous; a PLY's records (strided) in a compiled pass
                f = faces if faces.flags.c_contiguous else contiguous_faces(faces)
            n = spare.get("normals32", area)
        else:
            p, f, _ = to_world(obj.transform, positions, faces, None)
            n = area
    else:
        # the cleaning pass's object-space sums move to world space as normals do (the
        # cross product of a face under linear part L is det(L) L^-T c; mesh_io.MeshData)
        p, f, n = to_world(obj.transform, positions, faces, normals if area is None else area)
    if n is None:
        n = vertex_normals(p, f)
    file_groups = (face_groups[0] if face_groups and isinstance(face_groups[0], tuple)
                   else None)
    groups = face_groups[0] if face_groups and file_groups is None else None
    if uvs is None and getattr(material, "textures", ()) and (
            file_groups is None or np.any(file_groups[0] == 0)):
        raise MeshError(f"object {obj.name or f'objects[{oi}]'}: material "
                        f"{material.name!r} uses textures but the object has no texture "
                        "coordinates (uvs)", location=obj.location)
    if getattr(material, "displacement", None) is not None and f.shape[0] > 0:
        if getattr(material, "displacement_edge_pixels", None) is not None:
            # adaptive: split edges by their length in this image's pixels
            p, f, n, uvs = displace_adaptive(
                p, f, n, uvs, textures.heights(material.displacement),
                material.displacement_scale, camera.proj @ camera.view, camera.width,
                camera.height, material.displacement_edge_pixels,
                material.displacement_max_levels)
        else:
            p, f, n, uvs = displace(p, f, n, uvs, textures.heights(material.displacement),
                                    material.displacement_scale,
                                    material.displacement_tessellate)
    if f.shape[0] == 0:
        raise MeshError(f"object {obj.name or oi} has no triangles", location=obj.location)
    uv32 = None if uvs is None else np.asarray(uvs, np.float32)    # None: zeros (build_arrays)
    col = file_colors[0] if file_colors else None     # displacement re-tessellates: dropped
    col = np.asarray(col, np.float32) if col is not None and len(col) == p.shape[0] else None
    return (np.asarray(p, np.float32), _as_float32(n), uv32,
            np.asarray(f, np.int32), None if groups is None else np.asarray(groups),
            file_groups, col)


def _joined(parts, dtype, fresh: bool = False) -> np.ndarray:
    """The parts concatenated as a new, writable, C-contiguous array of ``dtype``; a
    single part that is ``fresh`` (made by this build, not a cached array) and already
    so is returned as it is."""
    if len(parts) == 1:
        a = parts[0]
        if (fresh and a.dtype == dtype and a.flags.c_contiguous and a.flags.writeable
                and a.flags.owndata):
            return a
        out = np.empty(a.shape, dtype)
        in_row_ranges(len(a), lambda i, j: np.copyto(out[i:j], a[i:j], casting="unsafe"))
        return out
    return np.ascontiguousarray(np.concatenate(parts), dtype)


def build_arrays(scene: S.Scene, width: int | None = None,
                 height: int | None = None) -> A.SceneArrays:
    """Build the kernel arrays for ``scene`` (size defaults to the render settings)."""
    width = width or scene.render.width
    height = height or scene.render.height
    camera = make_camera(scene.camera, width, height)
    lights = make_lights(scene.lights)

    mat_index: dict[int, int] = {}
    mat_list = []
    textures = _TextureBuilder(getattr(scene.render, "texture_filter", None))
    parts_p, parts_n, parts_uv, parts_f, parts_m, parts_o = [], [], [], [], [], []
    parts_c = []        # per part: (n, 3) linear vertex colours or None (= white)
    parts_fresh = []    # per part: positions and normals made for this build alone
    offset = 0
    sphere_rows = []
    implicit_rows, point_parts = [], []
    for oi, obj in enumerate(scene.objects):
        key = id(obj.material)
        if key not in mat_index:
            mat_index[key] = len(mat_list)
            mat_list.append(obj.material)
        if isinstance(obj, S.PointsObject):       # splatted / traced as points, no triangles
            point_parts.append(object_points(obj, oi, mat_index, mat_list))
            continue
        if isinstance(obj, S.ImplicitObject):     # traced as the field, rasterised as its mesh
            implicit_rows.append((world_program(obj.tree, obj.transform, obj.bounds),
                                  mat_index[key], oi))
        part, fresh = _cached_part(obj, oi, camera, textures)
        parts_fresh.append(fresh)
        p, n, uvs, f, face_groups, file_groups, col = part
        parts_p.append(p)
        parts_n.append(n)
        parts_uv.append(uvs)
        parts_c.append(col)
        parts_f.append(f if offset == 0 else f + offset)
        if file_groups is not None:                               # file materials
            rows = []
            for m in file_groups[1]:
                if id(m) not in mat_index:
                    mat_index[id(m)] = len(mat_list)
                    mat_list.append(m)
                rows.append(mat_index[id(m)])
            parts_m.append(np.asarray(rows, np.int32)[file_groups[0]])
        elif face_groups is not None and len(face_groups) == f.shape[0]:  # several materials
            parts_m.append(_group_material_ids(obj, face_groups, mat_index, mat_list))
        else:
            parts_m.append(_filled(f.shape[0], mat_index[key]))
        parts_o.append(_filled(f.shape[0], oi))
        offset += p.shape[0]
        analytic = None if getattr(obj.material, "textures", ()) else analytic_sphere(obj)
        if analytic is not None:
            sphere_rows.append((*analytic, mat_index[key], oi))

    spheres = A.Spheres(
        center=np.array([c for c, _, _, _ in sphere_rows], np.float64).reshape(-1, 3),
        radius=np.array([r for _, r, _, _ in sphere_rows], np.float64),
        material_id=np.array([m for _, _, m, _ in sphere_rows], np.int32),
        object_id=np.array([o for _, _, _, o in sphere_rows], np.int32))
    if not parts_p:     # only point clouds: an empty mesh
        parts_p, parts_n, parts_uv = [np.zeros((0, 3))], [np.zeros((0, 3))], [np.zeros((0, 2))]
        parts_f = [np.zeros((0, 3), np.int32)]
        parts_m, parts_o = [np.zeros(0, np.int32)], [np.zeros(0, np.int32)]
    if all(uv is None for uv in parts_uv):      # no texture coordinates anywhere
        uvs = np.zeros((sum(len(p) for p in parts_p), 2), np.float32)
    else:
        uvs = _joined([uv if uv is not None else np.zeros((len(p), 2), np.float32)
                       for uv, p in zip(parts_uv, parts_p)], np.float32)
    mesh = A.Mesh(
        positions=_joined(parts_p, np.float32, fresh=all(parts_fresh)),
        normals=_joined(parts_n, np.float32, fresh=all(parts_fresh)),
        uvs=uvs,
        # the parts' arrays are the cached ones (read-only): copied, but for the faces a
        # file part made for this build alone (_cached_part); the id rows are made here
        indices=_joined(parts_f, np.int32, fresh=all(parts_fresh)),
        material_id=_joined(parts_m, np.int32, fresh=True),
        object_id=_joined(parts_o, np.int32, fresh=True),
    )
    if any(c is not None for c in parts_c):     # else NO_COLORS: nothing to interpolate
        mesh = mesh._replace(colors=np.ascontiguousarray(np.concatenate(
            [c if c is not None else np.ones((len(p), 3)) for c, p in zip(parts_c, parts_p)]),
            np.float32))
    return A.SceneArrays(mesh=mesh, materials=make_materials(mat_list), lights=lights,
                         camera=camera,
                         background=np.asarray(scene.render.background, np.float32),
                         spheres=spheres,
                         textures=_finish_textures(textures, getattr(
                             scene.render, "texture_filter", None), mat_list),
                         implicits=implicits_table(implicit_rows),
                         points=points_table(point_parts))
