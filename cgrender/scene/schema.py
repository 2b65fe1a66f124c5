"""Scene IR: validated, immutable dataclasses produced by the loader.

Every value here has already been checked by :mod:`cgrender.scene.loader`; nothing
downstream validates again.  Each node keeps the :class:`~cgrender.errors.Location` of the
YAML mapping it came from so later stages (mesh loading, build) can still point at the
file and line when something goes wrong.

Conventions (see docs/conventions.md):
- world space is right-handed with +y up; lengths are in scene units;
- colours and intensities are linear RGB triples;
- angles in scene files are degrees; the IR keeps degrees where the file uses them
  (``Camera.fov``) and matrices otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import Location

Vec3 = tuple[float, float, float]

SHADING_MODES = ("flat", "gouraud", "phong")
VISIBILITY_MODES = ("zbuffer", "painter")
CULL_MODES = ("none", "back")
CAMERA_TYPES = ("perspective", "orthographic")
LIGHT_TYPES = ("ambient", "point", "directional")
MATERIAL_TYPES = ("blinn_phong",)
PRIMITIVES = ("sphere", "box", "plane", "cylinder")
TRACE_MODES = ("cast", "whitted")
ACCEL_KINDS = ("bvh", "bvh-median", "kdtree", "none")


@dataclass(frozen=True)
class RenderSettings:
    width: int = 640
    height: int = 480
    background: Vec3 = (0.0, 0.0, 0.0)
    ssaa: int = 1                       # N: N x N samples per pixel
    shading: str = "phong"              # one of SHADING_MODES
    visibility: str = "zbuffer"         # one of VISIBILITY_MODES
    cull: str = "none"                  # one of CULL_MODES
    output: Path | None = None          # absolute (resolved against the scene folder)
    seed: int = 0
    # Ray tracer settings (the rasterizer ignores them).
    spp: int = 1                        # samples per pixel (stratified, jittered when > 1)
    mode: str = "whitted"               # one of TRACE_MODES
    max_depth: int = 8                  # longest ray path (primary ray = depth 0)
    min_weight: float = 1e-3            # stop a path whose contribution falls below this
    accel: str = "bvh"                  # one of ACCEL_KINDS
    shadows: bool = True                # shadow rays towards point and directional lights
    location: Location | None = None


@dataclass(frozen=True)
class Camera:
    type: str = "perspective"           # one of CAMERA_TYPES
    position: Vec3 = (0.0, 0.0, 5.0)
    look_at: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    fov: float = 45.0                   # vertical field of view, degrees (perspective)
    height: float = 2.0                 # height of the view in world units (orthographic)
    near: float = 0.01
    far: float = 1000.0
    location: Location | None = None


@dataclass(frozen=True)
class Light:
    type: str                           # one of LIGHT_TYPES
    intensity: Vec3                     # ambient I_a, point I (W/sr-like, falls off as I/r^2), directional E
    position: Vec3 | None = None        # point lights
    direction: Vec3 | None = None       # directional lights: the direction light travels, unit length
    location: Location | None = None


@dataclass(frozen=True)
class Material:
    name: str
    type: str = "blinn_phong"
    ka: Vec3 = (0.0, 0.0, 0.0)
    kd: Vec3 = (0.8, 0.8, 0.8)
    ks: Vec3 = (0.0, 0.0, 0.0)
    shininess: float = 32.0
    # Reserved for the ray tracer (issue 3); the rasterizer ignores them.
    reflectance: Vec3 = (0.0, 0.0, 0.0)
    transmission: Vec3 = (0.0, 0.0, 0.0)
    ior: float = 1.5
    location: Location | None = None


@dataclass(frozen=True)
class MeshObject:
    """A triangle mesh loaded from a file (OBJ, PLY, STL, glTF/GLB) through trimesh."""

    path: Path                          # absolute
    material: Material
    transform: np.ndarray               # (4, 4) float64 object -> world
    name: str = ""
    location: Location | None = None


@dataclass(frozen=True)
class PrimitiveObject:
    """An analytic primitive; ``params`` holds its validated keys with defaults filled in.

    sphere:   radius (float), center (Vec3), segments (int, longitude count; latitude = segments // 2)
    box:      size (Vec3), center (Vec3)
    plane:    size ((sx, sz)), center (Vec3), segments (int per side); lies in y = center.y, normal +y
    cylinder: radius, height, center (Vec3), segments (int), caps (bool); axis along +y
    """

    primitive: str                      # one of PRIMITIVES
    params: dict
    material: Material
    transform: np.ndarray               # (4, 4) float64 object -> world
    name: str = ""
    location: Location | None = None


SceneObject = MeshObject | PrimitiveObject


@dataclass(frozen=True)
class Scene:
    path: Path                          # the scene file, absolute
    render: RenderSettings
    camera: Camera
    lights: tuple[Light, ...]
    materials: dict[str, Material]
    objects: tuple[SceneObject, ...]
    extras: dict = field(default_factory=dict)
