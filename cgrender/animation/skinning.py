"""Skinning: linear blend and dual-quaternion skinning, weight normalisation, automatic
weights.

Conventions
-----------
- A mesh is bound in its **bind pose**, where joint i has world matrix ``B_i`` (4x4).  At
  pose time joint i has world matrix ``M_i``; its **skinning matrix** is
  ``S_i = M_i @ inv(B_i)`` (:func:`skinning_matrices`), which maps bind-pose world points
  to posed world points rigidly attached to joint i.
- Weights are ``indices (V, k)`` int joint indices and ``weights (V, k)`` float, ``>= 0``,
  each row summing to 1 (:func:`normalize_weights`).  Unused slots carry weight 0 (their
  index is ignored but must be a valid joint).
- Positions ``(V, 3)`` float64 world (bind pose); normals ``(V, 3)`` unit, or None.

Linear blend skinning (LBS)::

    A   = sum_i w_i S_i                      (per vertex, 3x4)
    v'  = A[:, :3] v + A[:, 3]
    n'  = normalize(A[:, :3]^-T n)           (computed as the cofactor matrix times sign(det))

Dual-quaternion skinning (DQS, Kavan et al. 2007, "Skinning with dual quaternions"):
each rigid ``S_i`` becomes a unit dual quaternion ``q_i + eps q0_i`` with
``q0_i = 1/2 (0, t_i) q_i``; per vertex the weighted sum (each ``q_i`` sign-flipped into
the hemisphere of the vertex's heaviest joint) is divided by ``|sum w q|`` and applied as
a rigid transform, so blends of rotations stay rotations and a twisted limb keeps its
cross-section (LBS's "candy wrapper" collapse).  Only the rotation and translation of each
``S_i`` are used (a scale in ``S_i`` is ignored by DQS).  Normals are rotated by the
blended rotation.

Kernels are serial ``@jit`` loops over vertices (a 20k-vertex mesh with 4
weights per vertex skins in about a millisecond).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..core.jit import jit_numpy_errors
from . import quaternion as Q
from .skeleton import bones

LBS = "lbs"
DQS = "dqs"
METHODS = (LBS, DQS)


def skinning_matrices(world, bind_world) -> np.ndarray:
    """``S_i = world_i @ inv(bind_world_i)`` for (J, 4, 4) posed and bind-pose matrices."""
    world = np.asarray(world, dtype=np.float64)
    bind_world = np.asarray(bind_world, dtype=np.float64)
    if world.shape != bind_world.shape or world.shape[-2:] != (4, 4):
        raise ValueError(f"world and bind matrices must both be (J, 4, 4), "
                         f"got {world.shape}, {bind_world.shape}")
    return world @ np.linalg.inv(bind_world)


def normalize_weights(indices, weights, joint_count: int | None = None):
    """Checked ``(indices (V, k) int32, weights (V, k) float64)`` with rows summing to 1.

    Raises ValueError for shapes that differ, negative or non-finite weights, a row whose
    weights are all zero, or (given ``joint_count``) an index outside ``0..joint_count-1``.
    """
    idx = np.asarray(indices)
    w = np.asarray(weights, dtype=np.float64)
    if idx.ndim == 1:
        idx, w = idx[:, None], w.reshape(-1, 1)
    if idx.shape != w.shape or idx.ndim != 2:
        raise ValueError(f"indices and weights must both be (V, k), got {idx.shape} and {w.shape}")
    if not np.issubdtype(idx.dtype, np.integer):
        raise ValueError("joint indices must be integers")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError("skin weights must be finite and >= 0")
    if joint_count is not None and idx.size and (idx.min() < 0 or idx.max() >= joint_count):
        raise ValueError(f"joint index out of range 0..{joint_count - 1}")
    s = w.sum(axis=1, keepdims=True)
    if np.any(s <= 0):
        bad = int(np.flatnonzero(s[:, 0] <= 0)[0])
        raise ValueError(f"vertex {bad} has no skin weight (all weights 0)")
    return np.ascontiguousarray(idx, dtype=np.int32), np.ascontiguousarray(w / s)


# --------------------------------------------------------------------------- kernels


@jit_numpy_errors
def _lbs_kernel(pos, nrm, idx, w, mats, out_p, out_n, has_n):
    v_count, k = idx.shape
    a = np.empty((3, 4))
    for v in range(v_count):
        a[:, :] = 0.0
        for s in range(k):
            ws = w[v, s]
            if ws == 0.0:
                continue
            m = mats[idx[v, s]]
            for r in range(3):
                for c in range(4):
                    a[r, c] += ws * m[r, c]
        x, y, z = pos[v, 0], pos[v, 1], pos[v, 2]
        for r in range(3):
            out_p[v, r] = a[r, 0] * x + a[r, 1] * y + a[r, 2] * z + a[r, 3]
        if has_n:
            # cofactor matrix C = det(A) A^-T: no division, defined for singular A
            c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
            c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
            c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
            c10 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
            c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
            c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
            c20 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
            c21 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
            c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
            det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
            sg = -1.0 if det < 0.0 else 1.0
            nx, ny, nz = nrm[v, 0], nrm[v, 1], nrm[v, 2]
            tx = sg * (c00 * nx + c01 * ny + c02 * nz)
            ty = sg * (c10 * nx + c11 * ny + c12 * nz)
            tz = sg * (c20 * nx + c21 * ny + c22 * nz)
            ln = math.sqrt(tx * tx + ty * ty + tz * tz)
            if ln > 0.0:
                out_n[v, 0] = tx / ln
                out_n[v, 1] = ty / ln
                out_n[v, 2] = tz / ln
            else:
                out_n[v, 0] = nx
                out_n[v, 1] = ny
                out_n[v, 2] = nz


@jit_numpy_errors
def _dqs_kernel(pos, nrm, idx, w, dq, out_p, out_n, has_n):
    v_count, k = idx.shape
    for v in range(v_count):
        # the heaviest joint's rotation sets the hemisphere
        piv = 0
        for s in range(1, k):
            if w[v, s] > w[v, piv]:
                piv = s
        jp = idx[v, piv]
        b0 = b1 = b2 = b3 = b4 = b5 = b6 = b7 = 0.0
        for s in range(k):
            ws = w[v, s]
            if ws == 0.0:
                continue
            j = idx[v, s]
            if (dq[j, 0] * dq[jp, 0] + dq[j, 1] * dq[jp, 1] + dq[j, 2] * dq[jp, 2]
                    + dq[j, 3] * dq[jp, 3] < 0.0):
                ws = -ws
            b0 += ws * dq[j, 0]
            b1 += ws * dq[j, 1]
            b2 += ws * dq[j, 2]
            b3 += ws * dq[j, 3]
            b4 += ws * dq[j, 4]
            b5 += ws * dq[j, 5]
            b6 += ws * dq[j, 6]
            b7 += ws * dq[j, 7]
        inv = 1.0 / math.sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
        w0, x0, y0, z0 = b0 * inv, b1 * inv, b2 * inv, b3 * inv
        we, xe, ye, ze = b4 * inv, b5 * inv, b6 * inv, b7 * inv
        # rotation part: v + 2 u x (u x v + w v)
        vx, vy, vz = pos[v, 0], pos[v, 1], pos[v, 2]
        cx = y0 * vz - z0 * vy + w0 * vx
        cy = z0 * vx - x0 * vz + w0 * vy
        cz = x0 * vy - y0 * vx + w0 * vz
        # translation 2 (w0 u_e - w_e u0 + u0 x u_e)
        out_p[v, 0] = vx + 2.0 * (y0 * cz - z0 * cy) + 2.0 * (w0 * xe - we * x0 + y0 * ze - z0 * ye)
        out_p[v, 1] = vy + 2.0 * (z0 * cx - x0 * cz) + 2.0 * (w0 * ye - we * y0 + z0 * xe - x0 * ze)
        out_p[v, 2] = vz + 2.0 * (x0 * cy - y0 * cx) + 2.0 * (w0 * ze - we * z0 + x0 * ye - y0 * xe)
        if has_n:
            nx, ny, nz = nrm[v, 0], nrm[v, 1], nrm[v, 2]
            cx = y0 * nz - z0 * ny + w0 * nx
            cy = z0 * nx - x0 * nz + w0 * ny
            cz = x0 * ny - y0 * nx + w0 * nz
            tx = nx + 2.0 * (y0 * cz - z0 * cy)
            ty = ny + 2.0 * (z0 * cx - x0 * cz)
            tz = nz + 2.0 * (x0 * cy - y0 * cx)
            l2 = math.sqrt(tx * tx + ty * ty + tz * tz)
            if l2 > 0.0:
                out_n[v, 0] = tx / l2
                out_n[v, 1] = ty / l2
                out_n[v, 2] = tz / l2
            else:
                out_n[v, 0] = nx
                out_n[v, 1] = ny
                out_n[v, 2] = nz


# --------------------------------------------------------------------------- drivers


def _inputs(positions, normals, indices, weights, mats):
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"positions must be (V, 3), got {pos.shape}")
    mats = np.asarray(mats, dtype=np.float64)
    if mats.ndim != 3 or mats.shape[1:] != (4, 4):
        raise ValueError(f"skinning matrices must be (J, 4, 4), got {mats.shape}")
    idx = np.ascontiguousarray(indices, dtype=np.int32)
    w = np.ascontiguousarray(weights, dtype=np.float64)
    if idx.ndim == 1:
        idx, w = idx[:, None], w.reshape(-1, 1)
    if idx.shape != w.shape or idx.shape[0] != pos.shape[0]:
        raise ValueError(f"indices/weights must be ({pos.shape[0]}, k), "
                         f"got {idx.shape} and {w.shape}")
    if idx.size and (idx.min() < 0 or idx.max() >= mats.shape[0]):
        raise ValueError(f"joint index out of range 0..{mats.shape[0] - 1}")
    has_n = normals is not None
    nrm = np.ascontiguousarray(normals, dtype=np.float64) if has_n else np.zeros((1, 3))
    if has_n and nrm.shape != pos.shape:
        raise ValueError(f"normals must be {pos.shape}, got {nrm.shape}")
    return pos, nrm, idx, w, mats, has_n


def linear_blend(positions, normals, indices, weights, skin_matrices):
    """LBS (module docstring).  Returns ``(positions (V, 3), normals (V, 3) or None)``.

    ``skin_matrices (J, 4, 4)`` = :func:`skinning_matrices`; weights should already be
    normalised (:func:`normalize_weights`); they are used as given.
    """
    pos, nrm, idx, w, mats, has_n = _inputs(positions, normals, indices, weights, skin_matrices)
    out_p = np.empty_like(pos)
    out_n = np.empty_like(pos) if has_n else np.empty((1, 3))
    _lbs_kernel(pos, nrm, idx, w, np.ascontiguousarray(mats[:, :3, :]), out_p, out_n, has_n)
    return out_p, (out_n if has_n else None)


def dual_quaternions(skin_matrices) -> np.ndarray:
    """Unit dual quaternions ``(J, 8)``: ``(q, q0)`` with ``q`` the rotation (w, x, y, z)
    of each matrix and ``q0 = 1/2 (0, t) q``."""
    mats = np.asarray(skin_matrices, dtype=np.float64)
    q = Q.from_matrix(mats[:, :3, :3])
    t = np.concatenate([np.zeros((len(mats), 1)), mats[:, :3, 3]], axis=1)
    return np.ascontiguousarray(np.concatenate([q, 0.5 * Q.multiply(t, q)], axis=1))


def dual_quaternion(positions, normals, indices, weights, skin_matrices):
    """DQS (module docstring).  Returns ``(positions (V, 3), normals (V, 3) or None)``."""
    pos, nrm, idx, w, mats, has_n = _inputs(positions, normals, indices, weights, skin_matrices)
    out_p = np.empty_like(pos)
    out_n = np.empty_like(pos) if has_n else np.empty((1, 3))
    _dqs_kernel(pos, nrm, idx, w, dual_quaternions(mats), out_p, out_n, has_n)
    return out_p, (out_n if has_n else None)


def skin(positions, normals, indices, weights, skin_matrices, method: str = LBS):
    """:func:`linear_blend` (``'lbs'``) or :func:`dual_quaternion` (``'dqs'``)."""
    if method == LBS:
        return linear_blend(positions, normals, indices, weights, skin_matrices)
    if method == DQS:
        return dual_quaternion(positions, normals, indices, weights, skin_matrices)
    raise ValueError(f"skinning method must be one of {', '.join(METHODS)}, got {method!r}")


# --------------------------------------------------------------------------- automatic weights


def segment_distances(points, segments) -> np.ndarray:
    """Euclidean distances ``(V, B)`` from points ``(V, 3)`` to segments ``(B, 2, 3)``."""
    p = np.asarray(points, dtype=np.float64)
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 3)
    a = seg[:, 0]
    d = seg[:, 1] - a
    dd = np.einsum("bi,bi->b", d, d)
    ap = p[:, None, :] - a[None]
    t = np.einsum("vbi,bi->vb", ap, d) / np.where(dd > 0, dd, 1.0)
    t = np.clip(np.where(dd > 0, t, 0.0), 0.0, 1.0)
    closest = a[None] + t[..., None] * d[None]
    return np.linalg.norm(p[:, None, :] - closest, axis=2)


def automatic_weights(points, segments, segment_joints, k: int = 4, exponent: float = 2.0,
                      joint_count: int | None = None):
    """Inverse-distance weights to bone segments, ``k`` nearest joints, normalised.

    points : (V, 3) bind-pose vertex positions.
    segments : (B, 2, 3) bind-pose bone segments; segment_joints : (B,) the joint that
        moves each segment (a joint with several child bones owns several segments).
    With ``d_j`` the distance from the vertex to the nearest segment of joint j, the k
    joints with the smallest ``d_j`` get::

        w_j = d_j^-exponent / sum over the k of d^-exponent

    (``exponent = 2`` by default: larger values make sharper transitions between bones).
    Distances are floored at ``1e-9 *`` the segments' bounding-box diagonal so a vertex on a
    bone gets (almost) all of its weight from that bone.  Returns ``(indices (V, k)
    int32, weights (V, k) float64)`` sorted by decreasing weight; with fewer than k
    distinct joints the extra slots have weight 0.
    """
    if not exponent > 0:
        raise ValueError(f"falloff exponent must be > 0, got {exponent}")
    k = int(k)
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 3)
    own = np.asarray(segment_joints, dtype=np.int64).reshape(-1)
    if len(seg) == 0 or len(own) != len(seg):
        raise ValueError("need at least one bone segment and one joint per segment")
    dist = segment_distances(points, seg)
    joints = np.unique(own)
    per_joint = np.stack([dist[:, own == j].min(axis=1) for j in joints], axis=1)   # (V, U)
    ext = seg.reshape(-1, 3)
    floor = 1e-9 * max(float(np.linalg.norm(ext.max(0) - ext.min(0))), 1e-300)
    per_joint = np.maximum(per_joint, floor)
    kk = min(k, len(joints))
    order = np.argsort(per_joint, axis=1, kind="stable")[:, :kk]
    d = np.take_along_axis(per_joint, order, axis=1)
    # scale by the nearest distance first so d^-p cannot overflow
    inv = (d[:, :1] / d) ** float(exponent)
    w = inv / inv.sum(axis=1, keepdims=True)
    idx = joints[order]
    if kk < k:
        pad = k - kk
        idx = np.concatenate([idx, np.repeat(idx[:, :1], pad, axis=1)], axis=1)
        w = np.concatenate([w, np.zeros((len(w), pad))], axis=1)
    if joint_count is not None and idx.max() >= joint_count:
        raise ValueError(f"segment joint index out of range 0..{joint_count - 1}")
    return np.ascontiguousarray(idx, dtype=np.int32), np.ascontiguousarray(w)


def automatic_weights_for_skeleton(points, skeleton, bind_world, k: int = 4, exponent: float = 2.0):
    """:func:`automatic_weights` with the skeleton's bones in the bind pose
    (:func:`.skeleton.bones`: parent->child segments and end sites, each owned by the
    joint that moves it)."""
    seg, own = bones(skeleton, bind_world)
    return automatic_weights(points, seg, own, k, exponent, joint_count=len(skeleton))


# --------------------------------------------------------------------------- glTF skins


class GltfRig(NamedTuple):
    """A glTF skin as skeleton + weights (:func:`rig_from_gltf_skin`).

    skeleton : :class:`.skeleton.Skeleton` (joints reordered parents-first).
    rest_pose : (J, 4) the joint nodes' rest rotations (the file's TRS), as a pose.
    inverse_bind : (J, 4, 4) ``inv(B_i)`` from the file, so the skinning matrices of a
        pose are ``skeleton.fk(pose) @ inverse_bind``.
    indices, weights : (V, k) normalised, indexing the reordered joints.
    order : (J,) the file's skin-joint index of each reordered joint.
    """

    skeleton: object
    rest_pose: np.ndarray
    inverse_bind: np.ndarray
    indices: np.ndarray
    weights: np.ndarray
    order: np.ndarray


def rig_from_gltf_skin(skin) -> GltfRig:
    """Turn :func:`cgrender.geometry.mesh_io.load_gltf_skin` data into a skeleton, a rest
    pose and normalised weights.

    Joint offsets are the joint nodes' rest translations and the rest pose their rest
    rotations; a scale in a joint node is not representable by the rigid skeleton and is
    dropped (its rotation is taken from the normalised columns).  A joint whose parent node
    is not a skin joint becomes a root, placed by its own rest transform only.
    """
    from .skeleton import Skeleton

    parents = np.asarray(skin.joint_parents, dtype=np.int64)
    j = len(parents)
    depth = np.zeros(j, dtype=np.int64)
    for i in range(j):
        a, d = parents[i], 0
        while a >= 0:
            a, d = parents[a], d + 1
            if d > j:
                raise ValueError("glTF skin joints form a cycle")
        depth[i] = d
    order = np.argsort(depth, kind="stable")
    new_of = np.empty(j, dtype=np.int64)
    new_of[order] = np.arange(j)
    new_parents = np.array([-1 if parents[o] < 0 else new_of[parents[o]] for o in order],
                           dtype=np.int64)
    rest = np.asarray(skin.rest_local, dtype=np.float64)[order]
    rot = rest[:, :3, :3] / np.linalg.norm(rest[:, :3, :3], axis=1, keepdims=True)
    sk = Skeleton([skin.joint_names[o] for o in order], new_parents, rest[:, :3, 3])
    idx, w = normalize_weights(new_of[np.asarray(skin.joints)], skin.weights, j)
    return GltfRig(sk, Q.from_matrix(rot),
                   np.ascontiguousarray(np.asarray(skin.inverse_bind)[order]), idx, w, order)
