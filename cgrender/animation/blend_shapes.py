"""Blend shapes (morph targets): a base mesh plus weighted differences to target meshes.

Formula (per vertex, column vectors)::

    p = p_base + sum_i w_i (p_i - p_base)                          positions
    n = normalize(n_base + sum_i w_i (n_i - n_base))                normals, when the base
                                                                    and every target with
                                                                    w_i != 0 carry normals;
        otherwise the area-weighted vertex normals of the blended p (recomputed)

so ``w = 0`` gives the base, ``w_i = 1`` (others 0) target i, and weights need not sum to
1 (two expressions add up; ``w < 0`` or ``> 1`` extrapolates).  Targets share the base's
topology: the same vertex count and the same faces, in the same order.  Blend shapes run
*before* skinning, as glTF (morph targets, then the skin) and Blender (shape keys, then the
armature) do; for glTF files the targets are stored as the differences ``p_i - p_base``
already (:mod:`.gltf_animation`).

Scene objects (``blend_shapes:`` and ``animation:`` on a ``mesh:`` object, see
docs/scene-format.md): weights are numbers or keyframe tracks evaluated at the scene time
by the loader; the file's own materials are not read on this path (the object's
``material`` colours the whole mesh).
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import MeshError


def blend(base, targets, weights) -> np.ndarray:
    """``base + sum_i weights[i] (targets[i] - base)``.

    base : (V, 3) float; targets : (T, V, 3) float (or a list of (V, 3)); weights : (T,).
    Returns (V, 3) float64.
    """
    base = np.asarray(base, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    out = base.copy()
    for wi, t in zip(w, targets):
        if wi != 0.0:
            out += wi * (np.asarray(t, dtype=np.float64) - base)
    return out


def blend_normals(base, targets, weights) -> np.ndarray:
    """Unit ``normalize(base + sum_i w_i (targets[i] - base))`` (V, 3); a row that blends
    to zero keeps the base normal."""
    n = blend(base, targets, weights)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(ln > 1e-12, n / np.where(ln > 1e-12, ln, 1.0),
                    np.asarray(base, dtype=np.float64))


_TARGET_CACHE: dict = {}


def _mesh(path):
    """load_mesh memoised on (path, mtime): a sequence reads each target once."""
    from ..geometry.mesh_io import load_mesh

    key = (os.fspath(path), os.path.getmtime(path))
    hit = _TARGET_CACHE.get(key)
    if hit is None:
        if len(_TARGET_CACHE) >= 32:
            _TARGET_CACHE.pop(next(iter(_TARGET_CACHE)))
        hit = _TARGET_CACHE[key] = load_mesh(path)
    return hit


def file_targets_geometry(base_path, shapes):
    """Blend an OBJ / PLY / STL base with target files: a MeshData with the base's uvs,
    colours and file materials (targets move vertices only).

    shapes : sequence of (name, target path, weight, location).  Raises MeshError naming
    the target file and the scene key when a target's topology differs from the base's.
    """
    from ..geometry.normals import vertex_normals

    base = _mesh(base_path)
    bp = np.asarray(base.positions, np.float64)
    bf = np.asarray(base.faces)
    targets, tnormals, weights = [], [], []
    for name, path, weight, loc in shapes:
        t = _mesh(path)
        tp, tf = np.asarray(t.positions), np.asarray(t.faces)
        if tp.shape != bp.shape or tf.shape != bf.shape or not np.array_equal(tf, bf):
            differ = "" if tf.shape != bf.shape else ", faces differ"
            raise MeshError(f"blend shape {name!r}: {path} has a different topology from the "
                            f"base {base_path} ({len(tp)} vertices, {len(tf)} faces vs "
                            f"{len(bp)} vertices, {len(bf)} faces{differ}); "
                            f"a target must have the base's vertices and faces in the same order",
                            location=loc)
        targets.append(tp)
        tnormals.append(None if t.normals is None else np.asarray(t.normals, np.float64))
        weights.append(weight)
    p = blend(bp, targets, weights)
    used = [i for i, w in enumerate(weights) if w != 0.0]
    if base.normals is not None and all(tnormals[i] is not None for i in used):
        n = blend_normals(base.normals, [tnormals[i] for i in used], [weights[i] for i in used])
    elif not used and base.normals is not None:
        n = np.asarray(base.normals, np.float64)
    else:
        n = vertex_normals(p, bf)
    # the cleaning pass's normal sums describe the unblended base: not these positions
    return base._replace(positions=p, normals=n, warnings=list(base.warnings),
                         area_normals=None)


def object_geometry(obj):
    """Object-space MeshData of a MeshObject with ``animation`` and/or ``blend_shapes``:
    posed positions and normals, with the file's uvs, vertex colours and materials."""
    if obj.path.suffix.lower() in (".gltf", ".glb"):
        from ..geometry.mesh_io import MeshData
        from . import gltf_animation as G

        asset = G.load(obj.path, location=obj.location)
        pb = obj.animation
        clip = asset.clip(pb.clip) if pb is not None else None
        time, wrap = (pb.time - pb.start, pb.wrap) if pb is not None else (0.0, "clamp")
        g = G.geometry(asset, clip, time, wrap, {b.name: b.weight for b in obj.blend_shapes})
        return MeshData(g.positions, g.faces, g.normals, g.uvs, list(asset.warnings),
                        g.colors, g.face_material, asset.materials)
    return file_targets_geometry(obj.path, [(b.name, b.target, b.weight, b.location)
                                            for b in obj.blend_shapes])
