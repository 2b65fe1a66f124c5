"""Posing the skeletons of a scene: motion, pose library, IK handles, aim constraints.

The loader has already evaluated every keyframe track at the scene's time, so a
:class:`~cgrender.scene.schema.SkeletonObject` is static data; :func:`pose` turns it into
joint transforms in this order:

1. base pose: a BVH motion sampled at ``obj.time`` (``Motion.pose_at``: slerp between
   the file's frames, translations linear), or the scene joints' local rotations;
2. the selected pose library entry replaces the local rotations of the joints it names;
   with pose weights (``pose: {relax: 0.3, reach: 0.7}``, keyframeable) the poses are
   blended instead (:func:`blend_poses`);
3. IK handles, in the order written: each rotates its chain so the end joint's origin
   reaches the target (:func:`cgrender.animation.ik.solve`).  Targets are world
   positions; they are mapped into the skeleton's space by the inverse of the object's
   transform.  The chain starts from ``obj.warm_start`` (the previous frame's solution,
   see :mod:`cgrender.animate`) when given, else from the pose of steps 1-2; joints
   outside the chain always come from steps 1-2;
4. aim constraints: each turns its joint by the shortest rotation taking the joint's
   local ``axis`` (in world terms) onto the direction to the target.

World matrices come from :meth:`Skeleton.fk` in the skeleton's space; the scene builder
moves the resulting geometry to the world with the object's transform.

Rig state for sequences (``state``): ``{object index: (J, 4) pose}``, the IK result of
the previous frame for every object with IK handles.
"""
from __future__ import annotations

import dataclasses
import functools
import os
from typing import NamedTuple

import numpy as np

from ..errors import MeshError
from . import ik as IK
from . import quaternion as Q
from .skeleton import Skeleton, stick_figure

__all__ = ["Posed", "motion", "pose", "object_geometry", "has_ik", "solve_ik", "with_warm_start"]


class Posed(NamedTuple):
    """A posed skeleton: ``pose`` (J, 4) local rotations, ``world`` (J, 4, 4) in the
    skeleton's space, ``translations`` (J, 3) local translations, and the IK report
    ``ik`` = list of (handle name, reached, error)."""

    skeleton: Skeleton
    pose: np.ndarray
    translations: np.ndarray
    world: np.ndarray
    ik: list


@functools.lru_cache(maxsize=16)
def _motion(path: str, mtime: float, scale: float, root_motion: str):
    from . import mocap

    return mocap.load(path, scale=scale, root_motion=root_motion)


def motion(path, scale: float = 1.0, root_motion: str = "keep"):
    """``mocap.load`` memoised on (path, mtime, scale, root_motion): a sequence reads each
    BVH file once (the loader and every frame's build ask for it)."""
    p = os.fspath(path)
    return _motion(p, os.path.getmtime(p), float(scale), root_motion)


def _load_motion(obj):
    return motion(obj.motion, obj.motion_scale, obj.root_motion)


def _base(obj) -> tuple[Skeleton, np.ndarray, np.ndarray]:
    """(skeleton, local rotations (J, 4), local translations (J, 3)) before any control."""
    if obj.motion is not None:
        m = _load_motion(obj)
        skel = Skeleton.from_motion(m)
        rot, trans = m.pose_at(obj.time, loop=obj.loop)
        return skel, np.array(rot, np.float64), np.array(trans, np.float64)
    names = [j.name for j in obj.joints]
    parents = [-1 if j.parent is None else names.index(j.parent) for j in obj.joints]
    offsets = np.array([j.offset for j in obj.joints], np.float64)
    limits = [None if j.limits is None else np.array(j.limits, np.float64) for j in obj.joints]
    st = [getattr(j, "swing_twist", None) for j in obj.joints]
    skel = Skeleton(names, parents, offsets, [j.order for j in obj.joints],
                    limits if any(lim is not None for lim in limits) else None,
                    swing_twist=st if any(e is not None for e in st) else None)
    rot = Q.from_matrix(np.array([j.rotation[:3, :3] for j in obj.joints]))
    return skel, rot.reshape(-1, 4), offsets.copy()


def blend_poses(skeleton: Skeleton, base, weighted) -> np.ndarray:
    """Blend weighted pose-library entries over a base pose; returns (J, 4).

    base : (J, 4) local rotations; weighted : sequence of ``(w_i >= 0, {joint name:
    rotation (4, 4) or (3, 3)})``.  For every joint named by some entry::

        w_0 = max(0, 1 - sum_i w_i)          (the base pose's share)
        q_j = average([base_j, p_1j, ..., p_nj], [w_0, w_1, ..., w_n])

    where ``p_ij`` is entry i's rotation of joint j, or ``base_j`` when entry i does not
    name j, and ``average`` is the weighted quaternion average of
    :func:`.quaternion.average` (Markley's eigenvector method: sign-independent, on the
    slerp arc for two rotations).  Weights summing to more than 1 are in effect
    normalised (w_0 = 0).  A joint with a single nonzero weight takes that rotation
    exactly, so ``{relax: 1}`` is the plain ``pose: relax``; all weights 0 leave the base.
    Other joints keep the base rotation.
    """
    out = np.array(base, dtype=np.float64)
    if not weighted:
        return out
    ws = np.array([float(w) for w, _ in weighted])
    w0 = max(0.0, 1.0 - float(ws.sum()))
    joints = sorted({skeleton.index(n) for _, p in weighted for n in p})
    for j in joints:
        name = skeleton.names[j]
        qs = [out[j]] + [Q.from_matrix(np.asarray(p[name])[:3, :3]) if name in p else out[j]
                         for _, p in weighted]
        w = np.array([w0, *ws])
        nz = np.flatnonzero(w > 0)
        if len(nz) == 0:
            continue
        out[j] = qs[nz[0]] if len(nz) == 1 else Q.average(np.array(qs)[nz], w[nz])
    return out


def pose(obj) -> Posed:
    """Pose a SkeletonObject (see the module docstring for the order of the steps)."""
    skel, rot, trans = _base(obj)
    for name, m in obj.pose.items():
        rot[skel.index(name)] = Q.from_matrix(np.asarray(m)[:3, :3])
    rot = blend_poses(skel, rot, getattr(obj, "pose_weights", ()))
    to_local = np.linalg.inv(np.asarray(obj.transform, np.float64))
    report = []
    for h in obj.ik:
        start = rot.copy()
        if obj.warm_start is not None and np.shape(obj.warm_start) == rot.shape:
            chain = skel.chain(h.end, h.chain)
            start[chain] = np.asarray(obj.warm_start)[chain]
        target = to_local[:3, :3] @ np.asarray(h.target, np.float64) + to_local[:3, 3]
        # the pose's own translations (a BVH joint's position channels replace its
        # OFFSET), so the chain's bone lengths are the drawn ones
        res = IK.solve(skel, start, h.end, h.chain, target, method=h.solver,
                       translations=trans)
        rot = res.pose
        report.append((h.name, res.reached, res.error))
    world = skel.fk(rot, translations=trans)
    for a in obj.aim:
        j = skel.index(a.joint)
        target = to_local[:3, :3] @ np.asarray(a.target, np.float64) + to_local[:3, 3]
        direction = target - world[j, :3, 3]
        if np.linalg.norm(direction) < 1e-12:
            continue
        current = world[j, :3, :3] @ np.asarray(a.axis, np.float64)
        delta = Q.from_two_vectors(current, direction)
        wq = Q.multiply(delta, Q.from_matrix(world[j, :3, :3]))
        par = skel.parents[j]
        pq = Q.from_matrix(world[par, :3, :3]) if par >= 0 else Q.identity()
        rot[j] = Q.normalize(Q.multiply(Q.conjugate(pq), wq))
        world = skel.fk(rot, translations=trans)
    return Posed(skel, rot, trans, world, report)


class _Bound(NamedTuple):
    """A mesh bound to a skeleton's rest pose (the part of skinning that does not depend
    on the pose, kept across the frames of a sequence)."""

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray | None
    indices: np.ndarray
    weights: np.ndarray
    rest_world: np.ndarray


_BOUND_CACHE: dict = {}
_BOUND_CACHE_SIZE = 8


def _bound(obj, skel: Skeleton) -> _Bound:
    """Load, place (``obj.bind``) and weight the skin's mesh; memoised on everything it
    depends on (file and its mtime, primitive parameters, bind matrix, weights, rest
    skeleton), so a sequence loads and weights each mesh once."""
    key = (None if obj.path is None else (os.fspath(obj.path), os.path.getmtime(obj.path)),
           obj.primitive, repr(sorted(obj.params.items())),
           None if obj.bind is None else np.asarray(obj.bind).tobytes(),
           repr(obj.weights), obj.influences, tuple(skel.names), skel.parents.tobytes(),
           skel.offsets.tobytes(), repr([(p, o.tobytes()) for p, o in skel.end_sites]))
    hit = _BOUND_CACHE.get(key)
    if hit is not None:
        return hit
    from ..core.transform import transform_normals, transform_points
    from ..geometry.mesh_io import load_mesh
    from ..geometry.normals import vertex_normals
    from ..geometry.primitives import triangle_mesh_from_params
    from . import skinning

    data = load_mesh(obj.path) if obj.path is not None else \
        triangle_mesh_from_params(obj.primitive, obj.params)
    p = np.asarray(data.positions, np.float64)
    faces = np.asarray(data.faces, np.int32)
    n = None if data.normals is None else np.asarray(data.normals, np.float64)
    if obj.bind is not None:
        p = transform_points(obj.bind, p)
        n = None if n is None else transform_normals(obj.bind, n)
    if n is None:
        n = vertex_normals(p, faces)
    rest_world = skel.fk(skel.rest_pose())
    if obj.weights == "auto":
        idx, w = skinning.automatic_weights_for_skeleton(p, skel, rest_world, k=obj.influences)
    else:
        dense = np.zeros((p.shape[0], len(skel)))
        for name, col in obj.weights.items():
            if len(col) != p.shape[0]:
                raise MeshError(f"skin weights for joint {name!r} list {len(col)} values but the "
                                f"mesh has {p.shape[0]} vertices", location=obj.location)
            dense[:, skel.index(name)] = col
        try:
            idx, w = skinning.normalize_weights(
                np.tile(np.arange(len(skel), dtype=np.int32), (p.shape[0], 1)), dense)
        except ValueError as e:
            raise MeshError(f"skin weights: {e}", location=obj.location) from None
    bound = _Bound(p, faces, n, data.uvs, idx, w, rest_world)
    if len(_BOUND_CACHE) >= _BOUND_CACHE_SIZE:
        _BOUND_CACHE.pop(next(iter(_BOUND_CACHE)))
    _BOUND_CACHE[key] = bound
    return bound


def _skin_geometry(obj):
    """The bound mesh deformed from the skeleton's rest pose to its current pose::

        S_i = M_i @ inv(B_i)      (B: rest-pose joint matrices, M: posed)

    then LBS or DQS with those matrices (:mod:`cgrender.animation.skinning`)."""
    from . import skinning

    posed = pose(obj.skeleton)
    b = _bound(obj, posed.skeleton)
    mats = skinning.skinning_matrices(posed.world, b.rest_world)
    v2, n2 = skinning.skin(b.positions, b.normals, b.indices, b.weights, mats, obj.method)
    return v2, b.faces, n2, b.uvs


def object_geometry(obj):
    """Geometry (positions, faces, normals, uvs|None) in the object's space of a
    SkeletonObject (its stick figure) or a SkinnedObject (the deformed mesh)."""
    if hasattr(obj, "skeleton"):
        return _skin_geometry(obj)
    posed = pose(obj)
    fig = stick_figure(posed.skeleton, posed.world, obj.bone_radius, obj.joint_radius)
    return fig.vertices, fig.faces, fig.normals, None


# ---------------------------------------------------------------- sequences

def _rigged(scene):
    """(object index, SkeletonObject with IK) pairs of a scene."""
    out = []
    for i, o in enumerate(scene.objects):
        sk = getattr(o, "skeleton", None) if not hasattr(o, "ik") else o
        if sk is not None and getattr(sk, "ik", ()):
            out.append((i, sk))
    return out


def has_ik(scene) -> bool:
    return bool(_rigged(scene))


def solve_ik(scene, state):
    """One frame of the sequential IK pre-pass: (new state, names of missed handles)."""
    state = dict(state or {})
    missed = []
    for i, sk in _rigged(scene):
        posed = pose(dataclasses.replace(sk, warm_start=state.get(i)))
        state[i] = posed.pose
        name = scene.objects[i].name or f"objects[{i}]"
        missed += [f"{name}/{h}" for h, ok, _ in posed.ik if not ok]
    return state, missed


def with_warm_start(scene, state):
    """The scene with each rigged object's IK starting from ``state`` (None: unchanged)."""
    if not state:
        return scene
    objects = list(scene.objects)
    for i, sk in _rigged(scene):
        if i not in state:
            continue
        o = objects[i]
        if hasattr(o, "ik"):
            objects[i] = dataclasses.replace(o, warm_start=state[i])
        else:
            warmed = dataclasses.replace(sk, warm_start=state[i])
            objects[i] = dataclasses.replace(o, skeleton=warmed)
    return dataclasses.replace(scene, objects=tuple(objects))
