"""Materials as mesh files describe them (OBJ/MTL, glTF), already in Blinn-Phong terms.

The readers (geometry/mtl.py, geometry/gltf.py) return :class:`FileMaterial` records;
scene/build.py turns them into scene materials.  Nothing here knows about the scene.

glTF metallic-roughness -> Blinn-Phong (:func:`pbr_to_blinn_phong`)
-------------------------------------------------------------------
With base colour ``b`` (linear), metallic ``m`` and perceptual roughness ``r``::

    alpha     = max(r, 0.03)^2                 (GGX roughness, as glTF defines it)
    shininess = 2 / alpha^2 - 2                (Blinn-Phong exponent with the same
                                                highlight width, Walter et al. 2007)
    F0        = lerp(0.04, b, m)               (the glTF specular colour at normal incidence)
    ks        = F0                             (the highlight's colour)
    kd        = b * (1 - m)                    (metals have no diffuse term)
    reflectance = m * F0 * (1 - r)^2           (tracer mirror term, metals only)
    ka        = 0

``ks = F0`` keeps the highlight colour right for metals and dielectrics.  The exponent is
clamped to [1, 10000] (the 0.03 floor on r keeps a mirror finite).  The reflectance term
lets a smooth metal mirror its surroundings in the tracer instead of looking like black
plastic; it fades out with roughness, and dielectrics get none.
A material with a baseColorTexture or a ``metallicRoughnessTexture`` (G = roughness,
B = metallic) is converted by these formulas at every shading point, from the textured b,
m and r (cgrender/textures/surface.surface_pbr); the constants this module computes (with
the metallicRoughnessTexture's mean over the image multiplying the factors) serve
Gouraud shading and the tracer's reflectance.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class FileTexture:
    """An image a file material refers to.

    ``path`` is the image file found on disk (or a name for an embedded image, whose
    encoded bytes are in ``data``).  ``channel``: "rgb", or "alpha" / "red" / "green" /
    "blue" to use one channel (replicated; cut-outs read alpha or red).  ``wrap``:
    repeat | clamp | mirror; ``filter``: None = the scene default, else a texture filter
    name.  ``uv_scale`` / ``uv_offset`` / ``uv_rotation`` (radians) and ``texcoord`` (set
    index) are the file's texture transform; mesh_io applies the one of a material's
    colour texture to the uvs.  ``strength``: bump multiplier (MTL ``-bm``) or normal
    ``scale`` (glTF).
    """

    path: Path
    data: bytes | None = None
    colorspace: str = "srgb"
    channel: str = "rgb"
    wrap: str = "repeat"
    filter: str | None = None
    uv_scale: tuple[float, float] = (1.0, 1.0)
    uv_offset: tuple[float, float] = (0.0, 0.0)
    uv_rotation: float = 0.0
    texcoord: int = 0
    strength: float = 1.0

    @property
    def has_transform(self) -> bool:
        return (self.uv_scale != (1.0, 1.0) or self.uv_offset != (0.0, 0.0)
                or self.uv_rotation != 0.0)


@dataclass(frozen=True)
class FileMaterial:
    """One material of a mesh file, in the scene's Blinn-Phong terms.

    Colours are linear RGB.  ``alpha`` is the constant opacity (MTL ``d`` / 1 - ``Tr``,
    glTF baseColorFactor[3]); ``alpha_cutoff`` > 0 makes it a cut-out (a surface point
    whose alpha, alpha x alpha texture, is below the cutoff is not there); 0 = opaque.
    ``ke`` is emitted radiance.  ``source`` says where it was defined (``file:line`` or
    ``file: materials[i]``), ``notes`` how file values were mapped (for ``cgrender info``).
    Vertex colours (MeshData.colors, scene/arrays.Mesh.colors) multiply kd.
    """

    name: str
    ka: Vec3 = (0.0, 0.0, 0.0)
    kd: Vec3 = (0.8, 0.8, 0.8)
    ks: Vec3 = (0.0, 0.0, 0.0)
    shininess: float = 32.0
    ke: Vec3 = (0.0, 0.0, 0.0)
    reflectance: Vec3 = (0.0, 0.0, 0.0)
    transmission: Vec3 = (0.0, 0.0, 0.0)
    ior: float = 1.5
    alpha: float = 1.0
    alpha_cutoff: float = 0.0
    kd_map: FileTexture | None = None
    ks_map: FileTexture | None = None
    bump_map: FileTexture | None = None
    normal_map: FileTexture | None = None
    alpha_map: FileTexture | None = None
    ke_map: FileTexture | None = None
    source: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)
    #: glTF only: (base colour, metallic, roughness, metallicRoughnessTexture or None),
    #: kept for the per-point conversion and the texture's mean (the constants)
    pbr: tuple | None = None

    @property
    def maps(self) -> tuple[FileTexture, ...]:
        return tuple(t for t in (self.kd_map, self.ks_map, self.bump_map, self.normal_map,
                                 self.alpha_map, self.ke_map) if t is not None)


#: Floor on perceptual roughness so a "mirror" gets a finite Blinn-Phong exponent.
MIN_ROUGHNESS = 0.03
MAX_SHININESS = 10000.0


def pbr_to_blinn_phong(base_color, metallic: float, roughness: float) -> dict:
    """glTF metallic-roughness -> kd, ks, shininess, reflectance (see the module docstring).

    base_color: 3 linear floats; metallic, roughness in [0, 1].  Returns a dict of tuples
    and floats ready for :class:`FileMaterial`.
    """
    b = np.clip(np.asarray(base_color, np.float64)[:3], 0.0, None)
    m = float(np.clip(metallic, 0.0, 1.0))
    r = float(np.clip(roughness, 0.0, 1.0))
    a = max(r, MIN_ROUGHNESS) ** 2
    shininess = float(np.clip(2.0 / (a * a) - 2.0, 1.0, MAX_SHININESS))
    f0 = 0.04 * (1.0 - m) + b * m
    kd = b * (1.0 - m)
    refl = f0 * m * (1.0 - r) ** 2
    t = lambda x: tuple(float(c) for c in x)     # noqa: E731
    return {"kd": t(kd), "ks": t(f0), "shininess": shininess, "reflectance": t(refl)}
