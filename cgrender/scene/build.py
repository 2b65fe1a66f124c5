"""Scene IR -> scene arrays (the kernel contract of :mod:`cgrender.scene.arrays`).

The build order, written out in one place:

1. camera: look-at basis, view and projection matrices for the render size;
2. materials: one row per material used, in order of first use;
3. lights: kinds, positions, unit directions, intensities;
4. objects: each mesh file (through geometry.mesh_io) or primitive (geometry.primitives)
   is moved to world space by its model matrix M (positions by M, normals by the inverse
   transpose of its linear part; a mirroring M, det < 0, reverses the winding so CCW
   stays the front), given area-weighted vertex normals where the file had none and
   zero uvs where it had no texture coordinates, and appended to one world-space mesh.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from ..core.transform import (look_at, orthographic, perspective, transform_normals,
                              transform_points)
from ..errors import MeshError
from ..geometry.mesh_io import load_mesh
from ..geometry.normals import vertex_normals
from ..geometry.primitives import triangle_mesh_from_params
from . import arrays as A
from . import schema as S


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
    codes = {"ambient": A.LIGHT_AMBIENT, "point": A.LIGHT_POINT,
             "directional": A.LIGHT_DIRECTIONAL}
    for i, light in enumerate(lights):
        kind[i] = codes[light.type]
        inten[i] = light.intensity
        if light.position is not None:
            pos[i] = light.position
        if light.direction is not None:
            d = np.asarray(light.direction, np.float64)
            direction[i] = d / np.linalg.norm(d)
    return A.Lights(kind=kind, position=pos, direction=direction, intensity=inten)


def make_materials(materials) -> A.Materials:
    f3 = lambda attr: np.array([getattr(m, attr) for m in materials], np.float32).reshape(-1, 3)
    f1 = lambda attr: np.array([getattr(m, attr) for m in materials], np.float32)
    return A.Materials(ka=f3("ka"), kd=f3("kd"), ks=f3("ks"), shininess=f1("shininess"),
                       reflectance=f3("reflectance"), transmission=f3("transmission"),
                       ior=f1("ior"))


def object_geometry(obj):
    """Object-space (positions, faces, normals|None, uvs|None) of one scene object."""
    if isinstance(obj, S.MeshObject):
        data = load_mesh(obj.path)
        for w in data.warnings:
            warnings.warn(f"{obj.location or obj.path}: {w}", stacklevel=2)
    else:
        data = triangle_mesh_from_params(obj.primitive, obj.params)
    return data.positions, data.faces, data.normals, data.uvs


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
    lin = np.asarray(obj.transform, np.float64)[:3, :3]
    gram = lin.T @ lin
    s2 = gram[0, 0]
    if not np.allclose(gram, s2 * np.eye(3), rtol=1e-9, atol=1e-12 * max(s2, 1e-300)):
        return None
    center = transform_points(obj.transform, np.asarray([obj.params["center"]], np.float64))[0]
    return center, float(obj.params["radius"]) * float(np.sqrt(s2))


def build_arrays(scene: S.Scene, width: int | None = None, height: int | None = None) -> A.SceneArrays:
    """Build the kernel arrays for ``scene`` (size defaults to the render settings)."""
    width = width or scene.render.width
    height = height or scene.render.height
    camera = make_camera(scene.camera, width, height)
    lights = make_lights(scene.lights)

    mat_index: dict[int, int] = {}
    mat_list = []
    parts_p, parts_n, parts_uv, parts_f, parts_m, parts_o = [], [], [], [], [], []
    offset = 0
    sphere_rows = []
    for oi, obj in enumerate(scene.objects):
        key = id(obj.material)
        if key not in mat_index:
            mat_index[key] = len(mat_list)
            mat_list.append(obj.material)
        positions, faces, normals, uvs = object_geometry(obj)
        p, f, n = to_world(obj.transform, positions, faces, normals)
        if n is None:
            n = vertex_normals(p, f)
        if uvs is None:
            uvs = np.zeros((p.shape[0], 2))
        if f.shape[0] == 0:
            raise MeshError(f"object {obj.name or oi} has no triangles", location=obj.location)
        parts_p.append(p)
        parts_n.append(n)
        parts_uv.append(np.asarray(uvs))
        parts_f.append(f + offset)
        parts_m.append(np.full(f.shape[0], mat_index[key], np.int32))
        parts_o.append(np.full(f.shape[0], oi, np.int32))
        offset += p.shape[0]
        analytic = analytic_sphere(obj)
        if analytic is not None:
            sphere_rows.append((*analytic, mat_index[key], oi))

    spheres = A.Spheres(
        center=np.array([c for c, _, _, _ in sphere_rows], np.float64).reshape(-1, 3),
        radius=np.array([r for _, r, _, _ in sphere_rows], np.float64),
        material_id=np.array([m for _, _, m, _ in sphere_rows], np.int32),
        object_id=np.array([o for _, _, _, o in sphere_rows], np.int32))
    mesh = A.Mesh(
        positions=np.ascontiguousarray(np.concatenate(parts_p), np.float32),
        normals=np.ascontiguousarray(np.concatenate(parts_n), np.float32),
        uvs=np.ascontiguousarray(np.concatenate(parts_uv), np.float32),
        indices=np.ascontiguousarray(np.concatenate(parts_f), np.int32),
        material_id=np.concatenate(parts_m),
        object_id=np.concatenate(parts_o),
    )
    return A.SceneArrays(mesh=mesh, materials=make_materials(mat_list), lights=lights,
                         camera=camera,
                         background=np.asarray(scene.render.background, np.float32),
                         spheres=spheres)
