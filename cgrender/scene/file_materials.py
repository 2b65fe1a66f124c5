"""File materials -> scene materials: which material each face of a mesh object uses.

The rule (docs/scene-format.md, "File materials"):

1. ``materials_override: {file name: material}`` replaces the named file materials;
2. else, an object with ``material:`` uses that material for every face;
3. else each face uses its file material (OBJ ``usemtl`` + MTL, glTF ``material``),
   converted by :func:`scene_material`; faces the file gives no material use the
   object's ``material`` (the scene's ``default``).

A file material whose textures need uvs the mesh does not have loses those textures
with a warning.  :func:`resolve` returns, per file material, the scene material and a
one-line account of what happened, which ``cgrender info`` prints.
"""
from __future__ import annotations

import warnings as _warnings

import numpy as np

from ..geometry.file_material import FileMaterial, FileTexture, pbr_to_blinn_phong
from . import schema as S


def scene_texture(t: FileTexture | None) -> S.Texture | None:
    if t is None:
        return None
    return S.Texture(kind="image", path=t.path, filter=t.filter or "trilinear", wrap=t.wrap,
                     colorspace=t.colorspace, data=t.data, channel=t.channel)


def _mean_metal_rough(t: FileTexture) -> tuple[float, float] | None:
    """Mean (metallic = blue, roughness = green) of a metallicRoughnessTexture."""
    from ..errors import CgrenderError
    from ..film.image_io import read_texture_channels
    try:
        g = read_texture_channels(t.path, "linear", "green", t.data)
        b = read_texture_channels(t.path, "linear", "blue", t.data)
    except CgrenderError as e:
        _warnings.warn(f"{e}; metallicRoughnessTexture ignored", stacklevel=3)
        return None
    return float(b[:, :, 0].mean()), float(g[:, :, 0].mean())


def scene_material(fm: FileMaterial, has_uvs: bool = True) -> tuple[S.Material, list[str]]:
    """The scene material for a file material (and notes on what was dropped)."""
    notes: list[str] = list(fm.notes)
    values = dict(ka=fm.ka, kd=fm.kd, ks=fm.ks, shininess=fm.shininess,
                  reflectance=fm.reflectance, transmission=fm.transmission, ior=fm.ior)
    mr_map = fm.pbr[3] if fm.pbr is not None else None
    if mr_map is not None:
        mean = _mean_metal_rough(mr_map)
        if mean is None:
            mr_map = None
        else:
            base, metallic, roughness, _ = fm.pbr
            bp = pbr_to_blinn_phong(base, metallic * mean[0], roughness * mean[1])
            values.update(kd=bp["kd"], ks=bp["ks"], shininess=bp["shininess"],
                          reflectance=bp["reflectance"])
            notes.append(f"metallicRoughnessTexture: per texel (mean metallic "
                         f"{metallic * mean[0]:.3g}, roughness {roughness * mean[1]:.3g} for "
                         "Gouraud and the tracer's mirror term)")
    maps = dict(kd_texture=fm.kd_map, ks_texture=fm.ks_map, bump=fm.bump_map,
                normal_map=fm.normal_map, ke_texture=fm.ke_map, alpha_texture=fm.alpha_map,
                mr_texture=mr_map)
    if not has_uvs and any(m is not None for m in maps.values()):
        notes.append("textures dropped: the mesh has no texture coordinates")
        maps = {k: None for k in maps}
    # glTF with a base colour or metallicRoughness texture: kd, ks and shininess are
    # computed per shading point from the textured base colour, metallic and roughness
    # (textures/surface.surface_pbr); the constants above serve Gouraud shading
    pbr = None
    if fm.pbr is not None and (maps["kd_texture"] is not None or maps["mr_texture"] is not None):
        pbr = (tuple(float(c) for c in fm.pbr[0]), float(fm.pbr[1]), float(fm.pbr[2]))
    bump_strength = fm.bump_map.strength if fm.bump_map is not None else 1.0
    mat = S.Material(
        name=fm.name, **values,
        **{k: scene_texture(v) for k, v in maps.items()},
        bump_strength=float(bump_strength),
        normal_scale=float(fm.normal_map.strength) if fm.normal_map is not None else 1.0,
        ke=tuple(float(c) for c in fm.ke), alpha=float(fm.alpha),
        alpha_cutoff=float(fm.alpha_cutoff), source=fm.source, pbr=pbr)
    return mat, notes


def resolve(obj, data) -> list[tuple[FileMaterial, S.Material, str]]:
    """Per file material of ``data`` (a MeshData of ``obj``): (file material, the scene
    material its faces use, how it was chosen)."""
    override = dict(getattr(obj, "materials_override", ()) or ())
    out = []
    file_names = {fm.name for fm in data.materials}
    unknown = [n for n in override if n not in file_names]
    if unknown:
        where = obj.location or obj.path
        _warnings.warn(f"{where}: materials_override names "
                       f"{', '.join(map(repr, unknown))}, which {obj.path.name} does not "
                       f"define (its materials: {', '.join(sorted(file_names)) or 'none'})",
                       stacklevel=2)
    for fm in data.materials:
        if fm.name in override:
            m = override[fm.name]
            out.append((fm, m, f"overridden by {m.name!r} (materials_override)"))
        elif getattr(obj, "material_given", True):
            out.append((fm, obj.material,
                        f"replaced by the object's material {obj.material.name!r}"))
        else:
            m, notes = scene_material(fm, data.uvs is not None)
            how = "from the file" + (": " + "; ".join(notes) if notes else "")
            out.append((fm, m, how))
    return out


def face_materials(obj, data, resolved) -> tuple[list[S.Material], np.ndarray | None]:
    """(materials, groups): groups (m,) int indexes ``materials``; None = one material."""
    if data.face_material is None or not resolved:
        return [obj.material], None
    mats = [obj.material] + [m for _, m, _ in resolved]
    return mats, np.asarray(data.face_material, np.int64) + 1


def describe(obj) -> list[dict]:
    """``cgrender info`` rows for a mesh object: each file material and what it became."""
    from ..geometry.mesh_io import load_mesh
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore")
        data = load_mesh(obj.path)
        rows = resolve(obj, data)
    counts = (np.bincount(data.face_material + 1, minlength=len(rows) + 1)
              if data.face_material is not None else np.zeros(len(rows) + 1, int))
    out = [{"file_material": fm.name, "source": fm.source, "became": m.name, "how": how,
            "triangles": int(counts[i + 1])} for i, (fm, m, how) in enumerate(rows)]
    if data.face_material is not None and counts[0]:
        out.append({"file_material": None, "source": "", "became": obj.material.name,
                    "how": "faces without a file material", "triangles": int(counts[0])})
    return out
