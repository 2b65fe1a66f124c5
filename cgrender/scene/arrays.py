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
LIGHT_AREA = 3        # a one-sided emitting rectangle (shading/lights.py)

# Camera projections (Camera.projection)
PROJ_PERSPECTIVE = 0
PROJ_ORTHOGRAPHIC = 1


#: Mesh.colors of a mesh without vertex colours: zero rows, so a scene with colours and
#: one without give the kernels the same types (one compile) and the test is one branch.
#: (Writeable on purpose: Numba types a read-only array differently.)
NO_COLORS = np.zeros((0, 3), np.float32)


class Mesh(NamedTuple):
    positions: np.ndarray     # (n, 3) float32, world space
    normals: np.ndarray       # (n, 3) float32, world space, unit vertex normals
    uvs: np.ndarray           # (n, 2) float32 (zeros where the source had none)
    indices: np.ndarray       # (m, 3) int32, counter-clockwise seen from the front
    material_id: np.ndarray   # (m,) int32 index into Materials
    object_id: np.ndarray     # (m,) int32 index into the scene's objects
    # (n, 3) float32 linear vertex colours multiplying kd (interpolated like uvs), or
    # NO_COLORS (0 rows) when no object of the scene has any
    colors: np.ndarray = NO_COLORS


class Materials(NamedTuple):
    ka: np.ndarray            # (k, 3) float32
    kd: np.ndarray            # (k, 3) float32
    ks: np.ndarray            # (k, 3) float32
    shininess: np.ndarray     # (k,) float32, Blinn-Phong exponent p
    reflectance: np.ndarray   # (k, 3) float32 (tracer)
    transmission: np.ndarray  # (k, 3) float32 (tracer)
    ior: np.ndarray           # (k,) float32 (tracer)
    # Fields of materials read from mesh files (filled by scene/build.py; None in hand-built
    # arrays = the neutral value, filled in by complete_materials before the kernels run):
    ke: np.ndarray | None = None            # (k, 3) float32 emitted radiance, added to the
                                            # shaded colour: L = ke * ke_tex(uv) + Blinn-Phong
    alpha: np.ndarray | None = None         # (k,) float32 cut-out opacity (1 = opaque)
    alpha_cutoff: np.ndarray | None = None  # (k,) float32: a hit whose
                                            # alpha * alpha_tex(uv).r < alpha_cutoff is not a
                                            # hit (camera, secondary and shadow rays, raster
                                            # fragments); 0 = never cut (no texture lookup)


class Lights(NamedTuple):
    # (l,) int8: LIGHT_AMBIENT | LIGHT_POINT | LIGHT_DIRECTIONAL | LIGHT_AREA
    kind: np.ndarray
    position: np.ndarray      # (l, 3) float32 (point lights, area light centres; zeros otherwise)
    direction: np.ndarray     # (l, 3) float32 unit, direction the light travels (directional;
                              # area lights: the emitting side's normal, u x v normalised)
    intensity: np.ndarray     # (l, 3) float32 linear RGB
    u: np.ndarray             # (l, 3) float32 area lights: edge vectors (zeros otherwise)
    v: np.ndarray             # (l, 3) float32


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
    # (4, 4) float64 camera -> clip (OpenGL-style, w = depth for perspective)
    proj: np.ndarray


class View(NamedTuple):
    """The camera as the kernels read it: Camera plus the values derived from it once.

    A pixel-plane point (px, py) in [0, width] x [0, height] (row 0 at the top) maps to
    sx = 2 px / width - 1, sy = 1 - 2 py / height; the perspective ray direction is
    forward + sx tan_half aspect right + sy tan_half up, the orthographic ray starts at
    eye + sx half_height aspect right + sy half_height up and runs along forward.
    """

    projection: int           # PROJ_PERSPECTIVE | PROJ_ORTHOGRAPHIC
    eye: np.ndarray           # (3,) float64
    right: np.ndarray         # (3,) float64 unit
    up: np.ndarray            # (3,) float64 unit
    forward: np.ndarray       # (3,) float64 unit
    tan_half: float           # tan(fov_y / 2) (perspective)
    aspect: float             # width / height
    half_height: float        # ortho_height / 2 (orthographic)
    near: float
    far: float
    width: int                # pixels
    height: int


def make_view(camera: Camera) -> View:
    """The View of ``camera``."""
    import math
    f8 = np.float64
    return View(projection=int(camera.projection),
                eye=np.ascontiguousarray(camera.position, f8),
                right=np.ascontiguousarray(camera.right, f8),
                up=np.ascontiguousarray(camera.up, f8),
                forward=np.ascontiguousarray(camera.forward, f8),
                tan_half=float(math.tan(camera.fov_y / 2.0)),
                aspect=float(camera.width / camera.height),
                half_height=float(camera.ortho_height / 2.0), near=float(camera.near),
                far=float(camera.far), width=int(camera.width), height=int(camera.height))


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


# Texture kinds (Textures.kind), wrap modes (Textures.wrap) and filters (Textures.filter);
# the meaning of each is documented in cgrender/textures/lookup.py.
TEX_IMAGE = 0
TEX_CHECKER = 1
WRAP_REPEAT = 0
WRAP_CLAMP = 1
WRAP_MIRROR = 2
FILTER_NEAREST = 0
FILTER_BILINEAR = 1
FILTER_TRILINEAR = 2
FILTER_ANISOTROPIC = 3


class Textures(NamedTuple):
    """Every texture of the scene in one texel atlas, plus each material's texture slots.

    Texture i owns levels first_level[i] .. first_level[i] + n_levels[i] - 1 of the level
    table; level l is the row-major (level_height[l], level_width[l]) block of ``texels``
    starting at level_offset[l] (row 0 = the top of the image).  Procedural textures
    (kind TEX_CHECKER) own no levels and read ``params``.  Slots are texture indices,
    -1 for "use the material's constant".  See cgrender/textures/ for the conventions.
    """

    texels: np.ndarray        # (T, 3) float32 linear values of all levels of all textures
    level_offset: np.ndarray  # (L,) int64 first texel of each level
    level_width: np.ndarray   # (L,) int32
    level_height: np.ndarray  # (L,) int32
    first_level: np.ndarray   # (t,) int32 per texture
    n_levels: np.ndarray      # (t,) int32 per texture (0 for procedural textures)
    kind: np.ndarray          # (t,) int8: TEX_IMAGE | TEX_CHECKER
    wrap: np.ndarray          # (t,) int8: WRAP_*
    filter: np.ndarray        # (t,) int8: FILTER_*
    params: np.ndarray        # (t, 8) float32 checker: su, sv, colour 0 (3), colour 1 (3)
    mat_kd: np.ndarray        # (k,) int32 texture of kd per material, -1 = constant
    mat_ks: np.ndarray        # (k,) int32 texture of ks per material, -1 = constant
    mat_bump: np.ndarray      # (k,) int32 height texture for bump mapping, -1 = none
    mat_bump_strength: np.ndarray  # (k,) float32 bump strength c (world units per unit h)
    mat_normal: np.ndarray    # (k,) int32 tangent-space normal map, -1 = none
    # Texture slots of materials read from mesh files (None in hand-built arrays = all -1):
    mat_ke: np.ndarray | None = None      # (k,) int32 texture multiplying Materials.ke, -1 = none
    mat_alpha: np.ndarray | None = None   # (k,) int32 texture whose red channel multiplies
                                          # Materials.alpha, -1 = none
    mat_normal_scale: np.ndarray | None = None  # (k,) float32 glTF normalTexture.scale:
                                          # the tangent-space normal's x and y are multiplied
                                          # by it before normalising (1 = as stored)
    mat_mr: np.ndarray | None = None      # (k,) int32 glTF metallicRoughnessTexture
                                          # (G = roughness, B = metallic), -1 = none
    mat_pbr: np.ndarray | None = None     # (k, 6) float32 glTF materials converted per
                                          # shading point (textures/surface.surface_pbr):
                                          # baseColorFactor (3), metallicFactor,
                                          # roughnessFactor, 1; all 0 = not such a material
    levels: np.ndarray | None = None      # (W,) int32 the one array the compiled lookup
                                          # takes (each array a compiled call passes
                                          # costs, lookup.py): the level table, checker
                                          # params and texels as words (level_table);
                                          # None in hand-built arrays = made from them


def no_textures(n_materials: int) -> Textures:
    """No textures: every material slot -1 (constant kd / ks, no bump or normal map)."""
    none = np.full(n_materials, -1, np.int32)
    return Textures(texels=np.zeros((0, 3), np.float32), level_offset=np.zeros(0, np.int64),
                    level_width=np.zeros(0, np.int32), level_height=np.zeros(0, np.int32),
                    first_level=np.zeros(0, np.int32), n_levels=np.zeros(0, np.int32),
                    kind=np.zeros(0, np.int8), wrap=np.zeros(0, np.int8),
                    filter=np.zeros(0, np.int8), params=np.zeros((0, 8), np.float32),
                    mat_kd=none, mat_ks=none.copy(), mat_bump=none.copy(),
                    mat_bump_strength=np.zeros(n_materials, np.float32),
                    mat_normal=none.copy(), mat_ke=none.copy(), mat_alpha=none.copy(),
                    mat_normal_scale=np.ones(n_materials, np.float32),
                    mat_mr=none.copy(), mat_pbr=np.zeros((n_materials, 6), np.float32),
                    levels=level_table(np.zeros(0, np.int64), (), ()))


def level_table(level_offset, level_width, level_height, texels=None, params=None
                ) -> np.ndarray:
    """Textures.levels: the one (W,) int32 array the compiled lookup reads
    (textures/lookup.py), made of words: word 0 = P; level l's row at 4 + 4 l = (its
    first texel's word, width, height, 0); texture t's 8 checker parameters at P + 8 t
    and then the texels, 3 words each, as float32 bits (the values of ``texels`` and
    ``params``)."""
    n = len(level_offset)
    texels = np.zeros((0, 3), np.float32) if texels is None else texels
    params = np.zeros((0, 8), np.float32) if params is None else params
    p = 4 + 4 * n
    t0 = p + 8 * len(params)
    size = t0 + 3 * len(texels)
    if size >= 2 ** 31:
        raise ValueError(f"textures too large for the lookup table: {size} words "
                         "(at most 2^31 - 1)")
    out = np.zeros(size, np.int32)
    out[0] = p
    rows = out[4:p].reshape(n, 4)
    rows[:, 0] = t0 + 3 * np.asarray(level_offset, np.int64)
    rows[:, 1] = level_width
    rows[:, 2] = level_height
    out[p:t0] = np.ascontiguousarray(params, np.float32).reshape(-1).view(np.int32)
    out[t0:] = np.ascontiguousarray(texels, np.float32).reshape(-1).view(np.int32)
    return out


def table_texels(levels: np.ndarray, n_textures: int) -> np.ndarray:
    """The (T, 3) float32 texels of a :func:`level_table` of ``n_textures`` textures, as
    a view of its words (Textures.texels is this view: one copy of the texels)."""
    t0 = int(levels[0]) + 8 * n_textures
    return levels[t0:].view(np.float32).reshape(-1, 3)


def copy_textures(textures: Textures) -> Textures:
    """A copy of every array of ``textures``; texels stay a view of the copied levels
    when they were one (:func:`table_texels`)."""
    tied = (textures.levels is not None and textures.texels.size > 0
            and np.shares_memory(textures.texels, textures.levels))
    out = Textures(*(x.copy() if isinstance(x, np.ndarray) and not (tied and k == "texels")
                     else x for k, x in zip(Textures._fields, textures)))
    if tied:
        out = out._replace(texels=table_texels(out.levels, len(out.params)))
    return out


def complete_materials(materials: Materials) -> Materials:
    """``materials`` with the optional issue-13 fields filled with their neutral values
    where a hand-built table left them None: ke = 0 (no emission), alpha = 1,
    alpha_cutoff = 0 (never cut).  The backends call it so kernels always see arrays."""
    k = materials.kd.shape[0]
    rep = {}
    if materials.ke is None:
        rep["ke"] = np.zeros((k, 3), np.float32)
    if materials.alpha is None:
        rep["alpha"] = np.ones(k, np.float32)
    if materials.alpha_cutoff is None:
        rep["alpha_cutoff"] = np.zeros(k, np.float32)
    return materials._replace(**rep) if rep else materials


def complete_textures(textures: Textures | None, n_materials: int) -> Textures:
    """``textures`` (no_textures when None) with mat_ke / mat_alpha / mat_mr = -1,
    mat_normal_scale = 1, mat_pbr = 0 and levels from the level arrays where a
    hand-built table left them None."""
    if textures is None:
        return no_textures(n_materials)
    rep = {}
    if textures.mat_ke is None:
        rep["mat_ke"] = np.full(n_materials, -1, np.int32)
    if textures.mat_alpha is None:
        rep["mat_alpha"] = np.full(n_materials, -1, np.int32)
    if textures.mat_normal_scale is None:
        rep["mat_normal_scale"] = np.ones(n_materials, np.float32)
    if textures.mat_mr is None:
        rep["mat_mr"] = np.full(n_materials, -1, np.int32)
    if textures.mat_pbr is None:
        rep["mat_pbr"] = np.zeros((n_materials, 6), np.float32)
    if textures.levels is None:
        rep["levels"] = level_table(textures.level_offset, textures.level_width,
                                    textures.level_height, textures.texels, textures.params)
    return textures._replace(**rep) if rep else textures


class Implicits(NamedTuple):
    """Implicit surfaces for the ray tracer (geometry/implicit.py), world space: compiled
    postfix programs concatenated (implicit.concat_programs), one row per object.  They
    are also polygonised into Mesh (marching cubes, for the rasterizer); the tracer drops
    the triangles whose object_id is here and sphere-traces the fields instead."""

    op: np.ndarray            # (n,) int32 opcodes of all programs
    arg: np.ndarray           # (n,) int32 parameter index (OP_EXPR: resume op index)
    param: np.ndarray         # (p,) float64 parameters
    start: np.ndarray         # (k,) int32 first op of object k's program
    end: np.ndarray           # (k,) int32 one past its last op
    lipschitz: np.ndarray     # (k,) float64 step divisor L (step = f / L)
    lo: np.ndarray            # (k, 3) float64 world bounds the marching is clipped to
    hi: np.ndarray            # (k, 3) float64
    material_id: np.ndarray   # (k,) int32
    object_id: np.ndarray     # (k,) int32
    depth: int                # value-stack entries the largest program needs
    xdepth: int               # point-stack entries the largest program needs


def no_implicits() -> Implicits:
    """An empty Implicits table."""
    z = np.zeros(0, np.int32)
    return Implicits(op=z, arg=z, param=np.zeros(1), start=z, end=z, lipschitz=np.zeros(0),
                     lo=np.zeros((0, 3)), hi=np.zeros((0, 3)), material_id=z, object_id=z,
                     depth=1, xdepth=1)


class Points(NamedTuple):
    """Point clouds (geometry/pointcloud.py), world space: splats in the rasterizer,
    small spheres through a point BVH (accel/points.py) in the tracer."""

    center: np.ndarray        # (q, 3) float64
    radius: np.ndarray        # (q,) float64, world units
    normal: np.ndarray        # (q, 3) float64 unit shading normal, zeros where absent
    material_id: np.ndarray   # (q,) int32 (per-point colours are materials of their own)
    object_id: np.ndarray     # (q,) int32


def no_points() -> Points:
    """An empty Points table."""
    return Points(center=np.zeros((0, 3)), radius=np.zeros(0), normal=np.zeros((0, 3)),
                  material_id=np.zeros(0, np.int32), object_id=np.zeros(0, np.int32))


class SceneArrays(NamedTuple):
    mesh: Mesh
    materials: Materials
    lights: Lights
    camera: Camera
    background: np.ndarray    # (3,) float32 linear RGB
    spheres: Spheres
    textures: Textures | None = None   # None = no_textures(number of materials)
    implicits: Implicits = no_implicits()
    points: Points = no_points()
