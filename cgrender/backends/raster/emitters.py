"""Area lights as emissive surfaces for the rasterizer (the tracer's rule EMITTER,
backends/trace/whitted.py, drawn the rasterizer's way).

Each area light (centre c, edges u, v, emitting towards n = u x v / |u x v|) becomes a
rectangle of two triangles c +- u/2 +- v/2 with a material of its own: ka = kd = ks = 0
and emitted radiance ke = I / |u x v| (a Lambertian rectangle of radiance L has the
intensity L |u x v| cos theta that shading/lights.py gives it), so its samples show
L = ke exactly.  The rectangle is one-sided, like the tracer's: it is added only when the
eye is on its emitting side (a planar rectangle faces the eye all at once: perspective
(eye - c) . n > 0, orthographic -forward . n > 0).  The rasterizer has no shadows, so the
rectangle occludes nothing's lighting; it does hide what is behind it from the camera.
"""
from __future__ import annotations

import numpy as np

from ...scene.arrays import (
    LIGHT_AREA,
    PROJ_ORTHOGRAPHIC,
    Camera,
    Lights,
    Materials,
    Mesh,
    Textures,
)


def with_area_light_rectangles(mesh: Mesh, mats: Materials, textures: Textures,
                               lights: Lights, cam: Camera):
    """(mesh, materials, textures) with the area lights the camera sees from the front
    appended as emissive rectangles (module docstring); the inputs when there are none.
    ``mats`` and ``textures`` must be complete (scene.arrays.complete_*)."""
    eye = np.asarray(cam.position, np.float64)
    forward = np.asarray(cam.forward, np.float64)
    quads = []
    for i in np.flatnonzero(np.asarray(lights.kind) == LIGHT_AREA):
        c = np.asarray(lights.position[i], np.float64)
        u = np.asarray(lights.u[i], np.float64)
        v = np.asarray(lights.v[i], np.float64)
        cross = np.cross(u, v)
        area = float(np.linalg.norm(cross))
        if area <= 0.0:
            continue
        n = cross / area
        facing = (-forward @ n) if cam.projection == PROJ_ORTHOGRAPHIC else ((eye - c) @ n)
        if facing <= 0.0:
            continue
        quads.append((c, u, v, n, np.asarray(lights.intensity[i], np.float64) / area))
    if not quads:
        return mesh, mats, textures
    nv = mesh.positions.shape[0]
    k0 = mats.kd.shape[0]
    pos, nrm, tri, ke = [], [], [], []
    for q, (c, u, v, n, radiance) in enumerate(quads):
        # corners in (u, v) order: counter-clockwise seen from n (u x v = n)
        pos += [c - u / 2 - v / 2, c + u / 2 - v / 2, c + u / 2 + v / 2, c - u / 2 + v / 2]
        nrm += [n] * 4
        b = nv + 4 * q
        tri += [[b, b + 1, b + 2], [b, b + 2, b + 3]]
        ke.append(radiance)
    nq = len(quads)
    f4, i4 = np.float32, np.int32
    mesh = Mesh(positions=np.ascontiguousarray(np.vstack([mesh.positions, pos]), f4),
                normals=np.ascontiguousarray(np.vstack([mesh.normals, nrm]), f4),
                uvs=np.ascontiguousarray(np.vstack([mesh.uvs, np.zeros((4 * nq, 2))]), f4),
                indices=np.ascontiguousarray(np.vstack([mesh.indices, tri]), i4),
                material_id=np.ascontiguousarray(np.concatenate(
                    [mesh.material_id, np.repeat(np.arange(k0, k0 + nq), 2)]), i4),
                object_id=np.ascontiguousarray(np.concatenate(
                    [mesh.object_id, np.full(2 * nq, -1)]), i4),
                colors=(mesh.colors if mesh.colors.shape[0] == 0 else np.ascontiguousarray(
                    np.vstack([mesh.colors, np.ones((4 * nq, 3))]), f4)))

    def grow(a, value):
        a = np.asarray(a)
        extra = np.broadcast_to(np.asarray(value, a.dtype), (nq,) + a.shape[1:])
        return np.ascontiguousarray(np.concatenate([a, extra]))

    mats = mats._replace(ka=grow(mats.ka, 0.0), kd=grow(mats.kd, 0.0), ks=grow(mats.ks, 0.0),
                         shininess=grow(mats.shininess, 1.0),
                         reflectance=grow(mats.reflectance, 0.0),
                         transmission=grow(mats.transmission, 0.0), ior=grow(mats.ior, 1.0),
                         ke=np.ascontiguousarray(np.vstack([mats.ke, ke]), f4),
                         alpha=grow(mats.alpha, 1.0), alpha_cutoff=grow(mats.alpha_cutoff, 0.0))
    textures = textures._replace(
        mat_kd=grow(textures.mat_kd, -1), mat_ks=grow(textures.mat_ks, -1),
        mat_bump=grow(textures.mat_bump, -1),
        mat_bump_strength=grow(textures.mat_bump_strength, 0.0),
        mat_normal=grow(textures.mat_normal, -1), mat_ke=grow(textures.mat_ke, -1),
        mat_alpha=grow(textures.mat_alpha, -1),
        mat_normal_scale=grow(textures.mat_normal_scale, 1.0),
        mat_mr=grow(textures.mat_mr, -1), mat_pbr=grow(textures.mat_pbr, 0.0))
    return mesh, mats, textures
