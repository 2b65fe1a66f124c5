"""The kernel contract: NamedTuples of contiguous numpy arrays.

Kernels receive these (or their fields) and nothing else from the scene: no IR objects,
no dicts, no YAML.  Named fields, never magic columns.

All positions and directions are world space, float32 unless stated.  Colours are linear
RGB.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

# Light kinds (Lights.kind)
LIGHT_AMBIENT = 0
LIGHT_POINT = 1
LIGHT_DIRECTIONAL = 2

# Camera projections (Camera.projection)
PROJ_PERSPECTIVE = 0
PROJ_ORTHOGRAPHIC = 1


class Mesh(NamedTuple):
    positions: np.ndarray     # (n, 3) float32, world space
    normals: np.ndarray       # (n, 3) float32, world space, unit vertex normals
    uvs: np.ndarray           # (n, 2) float32 (zeros where the source had none)
    indices: np.ndarray       # (m, 3) int32, counter-clockwise seen from the front
    material_id: np.ndarray   # (m,) int32 index into Materials
    object_id: np.ndarray     # (m,) int32 index into the scene's objects


class Materials(NamedTuple):
    ka: np.ndarray            # (k, 3) float32
    kd: np.ndarray            # (k, 3) float32
    ks: np.ndarray            # (k, 3) float32
    shininess: np.ndarray     # (k,) float32, Blinn-Phong exponent p
    reflectance: np.ndarray   # (k, 3) float32 (tracer)
    transmission: np.ndarray  # (k, 3) float32 (tracer)
    ior: np.ndarray           # (k,) float32 (tracer)


class Lights(NamedTuple):
    kind: np.ndarray          # (l,) int8: LIGHT_AMBIENT | LIGHT_POINT | LIGHT_DIRECTIONAL
    position: np.ndarray      # (l, 3) float32 (point lights; zeros otherwise)
    direction: np.ndarray     # (l, 3) float32 unit, direction the light travels (directional)
    intensity: np.ndarray     # (l, 3) float32 linear RGB


class Camera(NamedTuple):
    projection: int           # PROJ_PERSPECTIVE | PROJ_ORTHOGRAPHIC
    position: np.ndarray      # (3,) float64, the eye
    right: np.ndarray         # (3,) float64 unit, camera +x in world space
    up: np.ndarray            # (3,) float64 unit, camera +y in world space
    forward: np.ndarray       # (3,) float64 unit, viewing direction (camera -z)
    fov_y: float              # vertical field of view, radians (perspective)
    ortho_height: float       # view height in world units (orthographic)
    near: float
    far: float
    width: int                # image size in pixels
    height: int
    view: np.ndarray          # (4, 4) float64 world -> camera
    proj: np.ndarray          # (4, 4) float64 camera -> clip (OpenGL-style, w = depth for perspective)


class Spheres(NamedTuple):
    """Analytic spheres for the ray tracer.  The same spheres are also tessellated into
    Mesh (for the rasterizer); the tracer drops the triangles whose object_id is here."""

    center: np.ndarray        # (s, 3) float64, world space
    radius: np.ndarray        # (s,) float64
    material_id: np.ndarray   # (s,) int32
    object_id: np.ndarray     # (s,) int32


def no_spheres() -> Spheres:
    """An empty Spheres table (scenes built by hand without analytic spheres)."""
    return Spheres(center=np.zeros((0, 3)), radius=np.zeros(0),
                   material_id=np.zeros(0, np.int32), object_id=np.zeros(0, np.int32))


class SceneArrays(NamedTuple):
    mesh: Mesh
    materials: Materials
    lights: Lights
    camera: Camera
    background: np.ndarray    # (3,) float32 linear RGB
    spheres: Spheres
