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
   material's kd / ks / bump / normal-map / emission / cut-out slot; ``render.texture_filter`` replaces every
   texture's filter.  An object whose material reads textures must have uvs.
   Spheres with a textured material are traced as their triangles (which carry the
   uvs), not as analytic spheres.
6. implicit surfaces and point clouds (scene/shapes.py): an implicit object is compiled
   to a world-space program for the tracer (arrays.Implicits) and polygonised by
   marching cubes into the mesh for the rasterizer; a point object becomes rows of
   arrays.Points (no triangles), with a material per distinct point colour.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from ..core.transform import look_at, orthographic, perspective, transform_normals, transform_points
from ..errors import MeshError
from ..film.image_io import read_texture, read_texture_channels
from ..geometry.bezier import curve_mesh
from ..geometry.bezier_surface import read_patches, tessellate_patches
from ..geometry.displacement import displace, displace_adaptive
from ..geometry.mesh_io import load_mesh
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
            data, channel = getattr(tex, "data", None), getattr(tex, "channel", "rgb")
            if data is None and channel == "rgb":
                self.images[key] = read_texture(tex.path, tex.colorspace)
            else:               # file materials: embedded images, single channels
                self.images[key] = read_texture_channels(tex.path, tex.colorspace, channel,
                                                         data)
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


def _pbr_row(m) -> tuple:
    """Textures.mat_pbr row of material m: (baseColorFactor, metallic, roughness, 1) for a
    glTF material converted per shading point, zeros otherwise."""
    pbr = getattr(m, "pbr", None)
    if pbr is None:
        return (0.0,) * 6
    base, metallic, roughness = pbr
    return (*(float(c) for c in base), float(metallic), float(roughness), 1.0)


def object_geometry(obj, colors: list | None = None):
    """Object-space (positions, faces, normals|None, uvs|None) of one scene object;
    ``colors``, when given, receives the mesh file's linear vertex colours (or None)."""
    sub = getattr(obj, "subdivide", None)     # geometry/subdivision.py: welded, normals recomputed
    if isinstance(obj, S.MeshObject) and (obj.animation is not None or obj.blend_shapes):
        from ..animation import blend_shapes  # glTF clips, skins, morph targets (issue 14)
        return blend_shapes.object_geometry(obj)
    if isinstance(obj, S.MeshObject):
        data = (load_mesh(obj.path, location=obj.location) if sub is None else
                subdivide_mesh_file(obj.path, sub.scheme, sub.levels, tags=sub.tag_keys(),
                                    location=sub.location))
        for w in data.warnings:
            warnings.warn(f"{obj.location or obj.path}: {w}", stacklevel=2)
        if colors is not None:
            colors.append(data.colors)
        if getattr(data, "materials", ()):      # file materials (scene/file_materials.py)
            mats, groups = face_materials(obj, data, resolve(obj, data))
            if groups is not None:
                return data.positions, data.faces, data.normals, data.uvs, (groups, mats)
    elif isinstance(obj, S.ImplicitObject):
        from ..geometry.implicit import object_mesh  # marching cubes (skimage)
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
    p = transform_points(m, np.asarray(positions, np.float64))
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
        file_colors: list = []
        positions, faces, normals, uvs, *face_groups = object_geometry(obj, file_colors)
        p, f, n = to_world(obj.transform, positions, faces, normals)
        if n is None:
            n = vertex_normals(p, f)
        material = obj.material
        file_groups = (face_groups[0] if face_groups and isinstance(face_groups[0], tuple)
                       else None)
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
        if uvs is None:
            uvs = np.zeros((p.shape[0], 2))
        if f.shape[0] == 0:
            raise MeshError(f"object {obj.name or oi} has no triangles", location=obj.location)
        parts_p.append(p)
        parts_n.append(n)
        parts_uv.append(np.asarray(uvs))
        col = file_colors[0] if file_colors else None
        parts_c.append(col if col is not None and len(col) == p.shape[0] else None)
        parts_f.append(f + offset)
        if file_groups is not None:                               # file materials
            rows = []
            for m in file_groups[1]:
                if id(m) not in mat_index:
                    mat_index[id(m)] = len(mat_list)
                    mat_list.append(m)
                rows.append(mat_index[id(m)])
            parts_m.append(np.asarray(rows, np.int32)[file_groups[0]])
        elif face_groups and len(face_groups[0]) == f.shape[0]:    # several materials
            parts_m.append(_group_material_ids(obj, face_groups[0], mat_index, mat_list))
        else:
            parts_m.append(np.full(f.shape[0], mat_index[key], np.int32))
        parts_o.append(np.full(f.shape[0], oi, np.int32))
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
    mesh = A.Mesh(
        positions=np.ascontiguousarray(np.concatenate(parts_p), np.float32),
        normals=np.ascontiguousarray(np.concatenate(parts_n), np.float32),
        uvs=np.ascontiguousarray(np.concatenate(parts_uv), np.float32),
        indices=np.ascontiguousarray(np.concatenate(parts_f), np.int32),
        material_id=np.concatenate(parts_m),
        object_id=np.concatenate(parts_o),
    )
    if any(c is not None for c in parts_c):     # else NO_COLORS: nothing to interpolate
        mesh = mesh._replace(colors=np.ascontiguousarray(np.concatenate(
            [c if c is not None else np.ones((len(p), 3)) for c, p in zip(parts_c, parts_p)]),
            np.float32))
    return A.SceneArrays(mesh=mesh, materials=make_materials(mat_list), lights=lights,
                         camera=camera,
                         background=np.asarray(scene.render.background, np.float32),
                         spheres=spheres, textures=textures.finish(mat_list),
                         implicits=implicits_table(implicit_rows),
                         points=points_table(point_parts))
