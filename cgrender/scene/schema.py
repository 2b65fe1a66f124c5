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
LIGHT_TYPES = ("ambient", "point", "directional", "area")
MATERIAL_TYPES = ("blinn_phong",)
PRIMITIVES = ("sphere", "box", "plane", "cylinder")
TRACE_MODES = ("cast", "whitted")
ACCEL_KINDS = ("bvh", "bvh-median", "kdtree", "none")
TEXTURE_FILTERS = ("nearest", "bilinear", "trilinear", "anisotropic")
TEXTURE_WRAPS = ("repeat", "clamp", "mirror")
TEXTURE_COLORSPACES = ("srgb", "linear")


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
    texture_filter: str | None = None   # one of TEXTURE_FILTERS: overrides each texture's filter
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
    # ambient I_a, point I (W/sr-like, falls off as I/r^2), directional E
    intensity: Vec3
    position: Vec3 | None = None        # point lights
    # directional lights: the direction light travels, unit length
    direction: Vec3 | None = None
    u: Vec3 | None = None               # area lights: the rectangle's edge vectors (full lengths);
    v: Vec3 | None = None               #   it spans position +- u/2 +- v/2 and emits towards u x v
    location: Location | None = None


@dataclass(frozen=True)
class Texture:
    """A texture used by a material slot (see cgrender/textures/ for the conventions).

    kind "image": ``path`` (absolute) read through film.image_io.read_texture, 8-bit
    colour decoded from sRGB when ``colorspace`` is "srgb"; kind "checker": the
    procedural checkerboard with ``scale`` (su, sv) cells per unit uv and two colours.
    """

    kind: str = "image"                 # "image" | "checker"
    path: Path | None = None
    filter: str = "trilinear"           # one of TEXTURE_FILTERS
    wrap: str = "repeat"                # one of TEXTURE_WRAPS
    colorspace: str = "srgb"            # one of TEXTURE_COLORSPACES
    scale: tuple[float, float] = (8.0, 8.0)
    colors: tuple[Vec3, Vec3] = ((1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    location: Location | None = None
    # Textures of a mesh file's own materials (scene/file_materials.py): the encoded image
    # when it is embedded in the mesh file (``path`` is then only a name), and the channel
    # used: "rgb", or "alpha" / "red" / "green" / "blue" replicated to three channels
    # (cut-out masks).
    data: bytes | None = None
    channel: str = "rgb"


@dataclass(frozen=True)
class Material:
    name: str
    type: str = "blinn_phong"
    ka: Vec3 = (0.0, 0.0, 0.0)
    kd: Vec3 = (0.8, 0.8, 0.8)
    ks: Vec3 = (0.0, 0.0, 0.0)
    shininess: float = 32.0
    # Used by the ray tracer only; the rasterizer ignores them.
    reflectance: Vec3 = (0.0, 0.0, 0.0)
    transmission: Vec3 = (0.0, 0.0, 0.0)
    ior: float = 1.5
    # Textures; None = the constant above / no perturbation.
    kd_texture: Texture | None = None
    ks_texture: Texture | None = None
    bump: Texture | None = None         # height map (red channel)
    bump_strength: float = 1.0          # c, world units per unit of height
    normal_map: Texture | None = None   # tangent space, OpenGL convention
    displacement: Texture | None = None
    displacement_scale: float = 1.0     # world units per unit of height
    displacement_tessellate: int = 2    # midpoint subdivision levels before displacing
    displacement_edge_pixels: float | None = None   # adaptive: split edges longer than this
    displacement_max_levels: int = 8    # adaptive: most rounds of splitting
    location: Location | None = None
    # Emission and cut-outs (see scene/arrays.py for what the kernels do).
    ke: Vec3 = (0.0, 0.0, 0.0)          # emitted radiance, linear RGB
    ke_texture: Texture | None = None   # multiplies ke
    alpha: float = 1.0                  # opacity of a cut-out
    alpha_cutoff: float = 0.0           # alpha (x alpha_texture) below this is a hole; 0 = opaque
    alpha_texture: Texture | None = None    # red channel multiplies alpha
    normal_scale: float = 1.0           # glTF normalTexture.scale (x, y of the tangent normal)
    source: str = ""                    # file materials: where the file defines it
    # glTF materials with a base colour or metallicRoughness texture: (baseColorFactor,
    # metallicFactor, roughnessFactor), converted per shading point (textures/surface.py)
    pbr: tuple | None = None
    mr_texture: Texture | None = None   # metallicRoughnessTexture (G roughness, B metallic)

    @property
    def textures(self) -> tuple[Texture, ...]:
        """Every texture this material reads."""
        return tuple(t for t in (self.kd_texture, self.ks_texture, self.bump, self.normal_map,
                                 self.displacement, self.ke_texture, self.alpha_texture,
                                 self.mr_texture)
                     if t is not None)


@dataclass(frozen=True)
class Subdivision:
    """``subdivide: {scheme, levels}`` of a mesh or primitive object (geometry/subdivision.py)."""

    scheme: str                         # one of SUBDIVISION_SCHEMES
    levels: int = 1                     # 0 .. geometry.subdivision.MAX_LEVELS
    location: Location | None = None
    # tags (geometry/creases.py) on top of the mesh file's own; None = the file's / default
    creases: tuple = ()                 # ((a, b, sharpness), ...) control-mesh vertex pairs
    corners: tuple = ()                 # ((vertex, sharpness), ...)
    holes: tuple = ()                   # (face, ...)
    boundary: str | None = None         # one of SUBDIVISION_BOUNDARIES
    crease_method: str | None = None    # "uniform" | "chaikin"
    smooth_triangles: bool | None = None

    def tag_keys(self) -> dict:
        """The tags as geometry.subdivision.combine_tags takes them."""
        return {"creases": self.creases, "corners": self.corners, "holes": self.holes,
                "boundary": self.boundary, "crease_method": self.crease_method,
                "smooth_triangles": self.smooth_triangles}


SUBDIVISION_SCHEMES = ("loop", "catmull-clark")
SUBDIVISION_BOUNDARIES = ("none", "edge-only", "edge-and-corner")   # = geometry.creases (tested)
SUBDIVISION_CREASE_METHODS = ("uniform", "chaikin")
SUBDIVISION_MAX_LEVELS = 6              # = geometry.subdivision.MAX_LEVELS (tested)


@dataclass(frozen=True)
class ClipPlayback:
    """Play the glTF animation ``clip`` (None: the file's first clip, or the rest pose if it
    has none) at scene time ``time``: clip time = ``time - start``, clamped to the clip or
    wrapped (``wrap``: clamp | loop); see cgrender.animation.gltf_animation."""

    clip: str | None
    wrap: str = "clamp"
    start: float = 0.0
    time: float = 0.0
    location: Location | None = None


@dataclass(frozen=True)
class BlendShape:
    """One blend shape of a mesh object: ``target`` a mesh file with the base's topology
    (None: the glTF file's own morph target called ``name``) and ``weight`` at the scene
    time (keyframe tracks already evaluated)."""

    name: str
    weight: float
    target: Path | None = None
    location: Location | None = None


@dataclass(frozen=True)
class MeshObject:
    """A triangle mesh loaded from a file (OBJ, PLY, STL, glTF/GLB; geometry/mesh_io.py).

    Materials (scene/file_materials.py): with ``material_given`` False the file's own
    materials are used (OBJ/MTL, glTF) and ``material`` only for faces the file gives
    none; with it True ``material`` replaces them all.  ``materials_override`` maps file
    material names to scene materials, which replace those file materials either way.

    ``animation`` (glTF only) and ``blend_shapes`` deform it at the scene time
    (cgrender.animation.blend_shapes): base + sum w_i (target_i - base), then the glTF
    skin; such objects are read by cgrender's own glTF animation reader, and their
    file materials are not used.
    """

    path: Path                          # absolute
    material: Material
    transform: np.ndarray               # (4, 4) float64 object -> world
    name: str = ""
    location: Location | None = None
    subdivide: Subdivision | None = None    # applied in object space, before the transform
    animation: ClipPlayback | None = None
    blend_shapes: tuple = ()            # of BlendShape
    material_given: bool = True
    materials_override: tuple = ()      # ((file material name, Material), ...)


@dataclass(frozen=True)
class PrimitiveObject:
    """An analytic primitive; ``params`` holds its validated keys with defaults filled in.

    sphere:   radius (float), center (Vec3), segments (int, longitude count;
              latitude = segments // 2)
    box:      size (Vec3), center (Vec3)
    plane:    size ((sx, sz)), center (Vec3), segments (int per side); lies in y = center.y,
              normal +y
    cylinder: radius, height, center (Vec3), segments (int), caps (bool); axis along +y
    """

    primitive: str                      # one of PRIMITIVES
    params: dict
    material: Material
    transform: np.ndarray               # (4, 4) float64 object -> world
    name: str = ""
    location: Location | None = None
    subdivide: Subdivision | None = None    # applied in object space, before the transform


# Colours of a curve's joint markers by continuity class (the legend in docs/scene-format.md)
# and of its control polygon.
CURVE_JOINT_COLORS = {"C1": (0.1, 0.7, 0.15), "G1": (0.95, 0.7, 0.05),
                      "C0": (0.85, 0.1, 0.08), "none": (0.7, 0.15, 0.8)}
CURVE_CONTROL_COLOR = (0.45, 0.45, 0.5)


@dataclass(frozen=True)
class CurveObject:
    """A chain of Bezier segments drawn as a tube (geometry.bezier.curve_mesh).

    ``segments``: control points per segment, each (n_k+1, 3) float64 in object space
    (2D points get z = 0).  ``part_materials`` are the materials of the face groups of
    curve_mesh after the first: group 0 (the tube) uses ``material``; then the control
    polygon and the joint markers of classes C1, G1, C0, none.
    """

    segments: tuple[np.ndarray, ...]
    radius: float
    sides: int                          # the `segments` key: vertices around the tube
    samples: int                        # intervals along each Bezier segment
    caps: bool
    control_radius: float | None        # None: control polygon not drawn
    joint_radius: float | None          # None: joint markers not drawn
    tolerance: float                    # continuity tolerance (geometry.bezier.joint_continuity)
    part_materials: tuple[Material, ...]
    material: Material
    transform: np.ndarray               # (4, 4) float64 object -> world
    name: str = ""
    location: Location | None = None


@dataclass(frozen=True)
class PatchObject:
    """Bezier patches joined in one object (geometry.bezier_surface.tessellate_patches).

    Either ``path`` (a patch file, absolute; read at build time) or ``grids`` (inline
    control grids, each (n+1, m+1, 3) float64).  ``resolution`` cells per patch side.
    """

    path: Path | None
    grids: tuple[np.ndarray, ...]
    resolution: int
    material: Material
    transform: np.ndarray               # (4, 4) float64 object -> world
    name: str = ""
    location: Location | None = None


@dataclass(frozen=True)
class Joint:
    """One joint of a scene-defined skeleton, evaluated at the scene's time.

    offset: rest position in the parent's frame (a root: in the skeleton's space);
    rotation: (4, 4) local rotation at the scene time (keyframed as a whole rotation, so
    interpolated by slerp); order / limits: Euler joint limits in degrees, intrinsic
    order (cgrender.animation.skeleton), used by the IK solvers; swing_twist: a swing
    cone and twist range (degrees) about an axis (None: the bone to the first child).
    """

    name: str
    parent: str | None
    offset: Vec3
    rotation: np.ndarray
    order: str = "xyz"
    limits: tuple | None = None
    # swing-twist limit: (cone degrees | None, (twist lo, hi) degrees | None, axis | None)
    swing_twist: tuple | None = None
    location: Location | None = None


@dataclass(frozen=True)
class IKHandle:
    """Move ``end``'s origin to ``target`` (world space, at the scene time) by rotating its
    ``chain`` nearest ancestors; solver one of cgrender.animation.ik.METHODS."""

    name: str
    end: str
    chain: int
    target: Vec3
    solver: str = "dls"
    location: Location | None = None


@dataclass(frozen=True)
class AimConstraint:
    """Turn ``joint`` by the shortest rotation so its local ``axis`` points at ``target``
    (world space)."""

    joint: str
    target: Vec3
    axis: Vec3 = (0.0, 0.0, 1.0)
    location: Location | None = None


@dataclass(frozen=True)
class SkeletonObject:
    """A posed skeleton drawn as a stick figure (bones as cylinders, joints as spheres).

    Joints come from a BVH ``motion`` file (sampled at ``time`` seconds, slerp between its
    frames; ``motion_scale``, ``root_motion``, ``loop``) or from ``joints``.  Posing order:
    motion / joint keyframes -> pose library entry ``pose`` (joint -> (4, 4) rotation) ->
    weighted pose blend ``pose_weights`` (cgrender.animation.rig.blend_poses) ->
    IK handles in order (each starting from ``warm_start`` (J, 4) quaternions when set,
    else from the pose so far) -> aim constraints.  ``transform`` places the skeleton's
    space in the world.
    """

    material: Material
    transform: np.ndarray
    motion: Path | None = None
    motion_scale: float = 1.0
    root_motion: str = "keep"
    loop: bool = False
    time: float = 0.0
    joints: tuple = ()
    pose: dict = field(default_factory=dict)
    pose_weights: tuple = ()            # ((weight, {joint: (4, 4) rotation}), ...): blended poses
    ik: tuple = ()
    aim: tuple = ()
    bone_radius: float = 0.05
    joint_radius: float = 0.08
    warm_start: np.ndarray | None = None
    name: str = ""
    location: Location | None = None


@dataclass(frozen=True)
class SkinnedObject:
    """A mesh bound to ``skeleton`` (a SkeletonObject, not drawn itself) in its rest pose
    and deformed by ``method`` (lbs | dqs).  Geometry: ``path`` (a mesh file) or
    ``primitive`` + ``params``, placed in the skeleton's space by ``bind`` (4, 4).
    ``weights``: "auto" (``influences`` nearest bones) or joint name -> per-vertex weights.
    """

    skeleton: SkeletonObject
    material: Material
    transform: np.ndarray
    path: Path | None = None
    primitive: str | None = None
    params: dict = field(default_factory=dict)
    bind: np.ndarray | None = None
    method: str = "lbs"
    weights: object = "auto"
    influences: int = 4
    name: str = ""
    location: Location | None = None



@dataclass(frozen=True)
class ImplicitObject:
    """An implicit surface: ``tree`` is a geometry.implicit node in object space (SDF
    primitives, CSG, expressions, grids, per-node transforms).  ``bounds`` (lo, hi) is the
    object-space box for marching cubes and for clipping the sphere tracer (None: the
    tree's conservative bounds); ``resolution``: marching-cubes samples along the box's
    longest side."""

    tree: object
    material: Material
    transform: np.ndarray
    bounds: tuple | None = None
    resolution: int = 64
    name: str = ""
    location: Location | None = None


@dataclass(frozen=True)
class PointsObject:
    """A point cloud from a PLY / XYZ file (``path``) or ``count`` points sampled from the
    surface of the mesh file ``mesh`` with ``seed``; ``radius`` in world units."""

    material: Material
    transform: np.ndarray
    path: Path | None = None
    mesh: Path | None = None
    count: int = 0
    seed: int = 0
    radius: float = 0.01
    name: str = ""
    location: Location | None = None


SceneObject = MeshObject | PrimitiveObject


@dataclass(frozen=True)
class AnimationSettings:
    """Time of a scene (animation): keyframe times are seconds; frame k is at t = k / fps.

    ``time`` is the time this IR was evaluated at; ``time_range`` the first and last key
    time of all tracks and motions in the file (None for a static scene); ``frames`` the
    file's ``animation.frames`` [first, last] (None: derived from time_range).
    """

    fps: float = 24.0
    time: float = 0.0
    time_range: tuple[float, float] | None = None
    frames: tuple[int, int] | None = None
    location: Location | None = None


@dataclass(frozen=True)
class Scene:
    path: Path                          # the scene file, absolute
    render: RenderSettings
    camera: Camera
    lights: tuple[Light, ...]
    materials: dict[str, Material]
    objects: tuple[SceneObject, ...]
    extras: dict = field(default_factory=dict)
    animation: AnimationSettings = field(default_factory=AnimationSettings)
