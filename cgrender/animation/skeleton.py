"""Skeletons: joint hierarchies, forward kinematics, joint limits and stick figures.

Conventions
-----------
- Joints are numbered ``0 .. J-1`` in topological order: ``parents[j] < j``, and
  ``parents[j] == -1`` marks a root (joint 0 is always a root).
- ``offsets[j]`` (J, 3) is joint j's origin in its parent's frame at rest (for a root: in
  world space), in scene units.  The bone from the parent to j is that offset vector.
- A pose is ``local_rotations (..., J, 4)``: unit quaternions (w, x, y, z), see
  :mod:`.quaternion`; joint j's local rotation turns its own frame relative to the
  parent's, about joint j's origin.
- Forward kinematics, on column vectors::

      local_j = T(offsets[j] + t_j) @ R(local_rotations[j])
      world_j = world_parent(j) @ local_j        (world_root = local_root)

  ``t_j`` is zero except for the roots, which get ``root_translation``; with the
  ``translations=`` argument the caller gives each joint's whole local translation
  (J, 3) instead, which replaces ``offsets[j] + t_j``.  BVH files may carry position
  channels on any joint, and a joint's channels *are* its local translation
  (:attr:`.mocap.Motion.local_translations`; the OFFSET is used only on axes without a
  channel), so poses read from a file go through ``translations=``; the offsets stay the
  rest pose.
- The rest pose is all-identity rotations: ``world_j`` is then the translation by the
  sum of the offsets along the path from the root.

Joint limits
------------
Per-joint Euler ranges in **degrees**: ``limits[j]`` is ``(3, 2)`` ``[[lo1, hi1], [lo2,
hi2], [lo3, hi3]]`` for the three angles of ``rotation_orders[j]`` (an intrinsic
Tait-Bryan order, default ``'xyz'``; see :func:`.quaternion.from_euler`), so joint j's
rotation is ``R_a1(t1) R_a2(t2) R_a3(t3)`` with ``lo_k <= t_k <= hi_k``.  ``None`` (or a
``None`` entry) means unlimited; ``-inf``/``+inf`` leave one side open; ``lo == hi``
locks that axis (``[[0, 150], [0, 0], [0, 0]]`` is a hinge about the first axis).
The first and third ranges should lie within [-180, 180] and the second within
[-90, 90], the domain :func:`.quaternion.to_euler` decomposes into; clamping acts on that
decomposition.

Swing-twist limits (``swing_twist[j]``, optional, alongside or instead of the Euler
ranges): ``(cone, (twist_lo, twist_hi), axis)`` in **degrees**, ``axis`` a direction in
the joint's rest frame (None: the joint's first child offset, else +y).  The local
rotation is split ``q = swing @ twist`` (:func:`.quaternion.swing_twist`): ``twist`` turns
about ``axis`` by an angle in [twist_lo, twist_hi] (within [-180, 180]), ``swing`` tilts
the axis by at most ``cone`` (0..180) degrees in any direction; clamping clips the twist
angle and shortens the swing about its own axis (:func:`.quaternion.clamp_swing_twist`).
Euler ranges, when a joint has both, are applied first; the swing-twist clamp then has the
last word, so such a joint always satisfies its swing-twist limit but may end slightly
outside its Euler box.
"""
from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from . import quaternion as Q

_TB_ORDERS = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx")


class StickFigure(NamedTuple):
    """A triangle mesh: ``vertices (n, 3) float64``, ``faces (m, 3) int32`` (counter-clockwise
    from outside), ``normals (n, 3) float64`` unit vertex normals."""

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray


def forward_kinematics(parents, local_rotations, local_translations) -> np.ndarray:
    """World matrices ``(..., J, 4, 4)`` from local rotations ``(..., J, 4)`` and local
    translations ``(..., J, 3)`` (each joint's origin in its parent's frame).

    ``world_j = world_parent(j) @ T(local_translations[j]) @ R(local_rotations[j])``;
    ``parents`` must be topologically ordered (``parents[j] < j``).  Vectorised over the
    leading axes (e.g. all frames of a motion at once).
    """
    parents = np.asarray(parents)
    r = Q.to_matrix(local_rotations)
    t = np.asarray(local_translations, dtype=np.float64)
    shape = np.broadcast_shapes(r.shape[:-2], t.shape[:-1])
    local = np.zeros(shape + (4, 4))
    local[..., :3, :3] = r
    local[..., :3, 3] = t
    local[..., 3, 3] = 1.0
    world = np.empty_like(local)
    for j, p in enumerate(parents):
        world[..., j, :, :] = (local[..., j, :, :] if p < 0
                               else world[..., p, :, :] @ local[..., j, :, :])
    return world


def positions(world) -> np.ndarray:
    """Joint origins ``(..., J, 3)`` of world matrices ``(..., J, 4, 4)``."""
    return np.asarray(world)[..., :3, 3].copy()


def transform_points(matrix, points) -> np.ndarray:
    """``matrix (..., 4, 4)`` applied to points ``(..., 3)`` (w = 1)."""
    m = np.asarray(matrix, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    return np.einsum("...ij,...j->...i", m[..., :3, :3], p) + m[..., :3, 3]


class Skeleton:
    """A joint hierarchy with rest offsets, per-joint Euler orders and optional limits.

    Parameters
    ----------
    names : J joint names (unique).
    parents : (J,) int, topologically ordered, -1 for roots (joint 0 must be a root).
    offsets : (J, 3) float, rest offset of each joint in its parent's frame (scene units).
    rotation_orders : J intrinsic Tait-Bryan orders such as ``'zyx'`` (default ``'xyz'``),
        used by the Euler joint limits and by :meth:`euler_angles`.
    limits : None, or J entries each None or (3, 2) degrees (see the module docstring).
    end_sites : optional list of ``(joint, offset (3,))``: tips that move with a joint
        (BVH End Sites); drawn as bones by :func:`stick_figure`.
    """

    def __init__(self, names: Sequence[str], parents, offsets, rotation_orders=None,
                 limits=None, end_sites=None, swing_twist=None):
        self.names = [str(n) for n in names]
        j = len(self.names)
        if len(set(self.names)) != j:
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise ValueError(f"joint names must be unique, repeated: {', '.join(dup)}")
        self.parents = np.asarray(parents, dtype=np.int64).reshape(-1)
        self.offsets = np.asarray(offsets, dtype=np.float64).reshape(-1, 3).copy()
        if self.parents.shape != (j,) or self.offsets.shape != (j, 3):
            raise ValueError(f"{j} names need {j} parents and ({j}, 3) offsets, got "
                             f"{self.parents.shape} and {self.offsets.shape}")
        if j == 0:
            raise ValueError("a skeleton needs at least one joint")
        if not np.all(np.isfinite(self.offsets)):
            raise ValueError("joint offsets must be finite")
        for k, p in enumerate(self.parents):
            if not (p == -1 or 0 <= p < k):
                raise ValueError(f"joint {k} ({self.names[k]!r}) has parent {p}: parents must be "
                                 f"-1 or an earlier joint (topological order)")
        if rotation_orders is None:
            rotation_orders = ["xyz"] * j
        self.rotation_orders = [str(o).lower() for o in rotation_orders]
        if len(self.rotation_orders) != j:
            raise ValueError(f"need {j} rotation orders, got {len(self.rotation_orders)}")
        for o in self.rotation_orders:
            if o not in _TB_ORDERS:
                raise ValueError(f"rotation order must be one of {', '.join(_TB_ORDERS)}, "
                                 f"got {o!r}")
        self.limits = self._parse_limits(limits, j)
        self.end_sites = [(int(p), np.asarray(o, dtype=np.float64).reshape(3))
                          for p, o in (end_sites or [])]
        for p, _ in self.end_sites:
            if not 0 <= p < j:
                raise ValueError(f"end site parent {p} is not a joint index")
        self.children = [[] for _ in range(j)]
        for k, p in enumerate(self.parents):
            if p >= 0:
                self.children[p].append(k)
        self.swing_twist = self._parse_swing_twist(swing_twist, j)

    def _parse_swing_twist(self, entries, j) -> list:
        """J entries None or (cone rad, (lo rad, hi rad), unit axis (3,))."""
        out = [None] * j
        if entries is None:
            return out
        if len(entries) != j:
            raise ValueError(f"need {j} swing-twist entries (None for a free joint), "
                             f"got {len(entries)}")
        for k, e in enumerate(entries):
            if e is None:
                continue
            cone, tw, axis = e
            cone = 180.0 if cone is None else float(cone)
            lo, hi = (-180.0, 180.0) if tw is None else (float(tw[0]), float(tw[1]))
            if not (0.0 <= cone <= 180.0) or not (-180.0 <= lo <= hi <= 180.0):
                raise ValueError(f"swing-twist limit of joint {k} ({self.names[k]!r}): need a "
                                 f"cone in [0, 180] and -180 <= twist lo <= hi <= 180 degrees, "
                                 f"got {cone}, {lo}, {hi}")
            if axis is None:
                kids = [c for c in self.children[k] if np.linalg.norm(self.offsets[c]) > 1e-12]
                axis = self.offsets[kids[0]] if kids else (0.0, 1.0, 0.0)
            axis = np.asarray(axis, dtype=np.float64).reshape(3)
            if not np.linalg.norm(axis) > 0:
                raise ValueError(f"twist axis of joint {k} ({self.names[k]!r}) must be nonzero")
            out[k] = (np.radians(cone), (np.radians(lo), np.radians(hi)),
                      axis / np.linalg.norm(axis))
        return out

    def swing_twist_array(self) -> np.ndarray:
        """(J, 7) float64 rows (flag, cone, twist_lo, twist_hi, axis x, y, z) in radians,
        flag 0 for joints without a swing-twist limit (the IK kernels' layout)."""
        out = np.zeros((len(self.names), 7))
        for k, e in enumerate(self.swing_twist):
            if e is not None:
                out[k] = (1.0, e[0], e[1][0], e[1][1], *e[2])
        return out

    @staticmethod
    def _parse_limits(limits, j) -> np.ndarray:
        out = np.empty((j, 3, 2))
        out[..., 0] = -np.inf
        out[..., 1] = np.inf
        if limits is None:
            return out
        if len(limits) != j:
            raise ValueError(f"need {j} limit entries (None for a free joint), got {len(limits)}")
        for k, lim in enumerate(limits):
            if lim is None:
                continue
            a = np.asarray(lim, dtype=np.float64)
            if a.shape != (3, 2):
                raise ValueError(f"limits of joint {k} must be (3, 2) [[lo, hi] x 3] degrees, "
                                 f"got shape {a.shape}")
            if np.any(np.isnan(a)) or np.any(a[:, 0] > a[:, 1]):
                raise ValueError(f"limits of joint {k} need lo <= hi, got {a.tolist()}")
            out[k] = a
        return out

    # ----------------------------------------------------------------- basics

    def __len__(self) -> int:
        return len(self.names)

    @property
    def joint_count(self) -> int:
        return len(self.names)

    def index(self, name_or_index) -> int:
        """Joint index of a name (or an index, checked)."""
        if isinstance(name_or_index, (int, np.integer)):
            k = int(name_or_index)
            if not 0 <= k < len(self.names):
                raise KeyError(f"joint index {k} out of range 0..{len(self.names) - 1}")
            return k
        try:
            return self.names.index(name_or_index)
        except ValueError:
            raise KeyError(f"no joint named {name_or_index!r}") from None

    def has_limits(self, joint: int) -> bool:
        """True if the joint has Euler ranges (see also :meth:`has_swing_twist`)."""
        return bool(np.any(np.isfinite(self.limits[joint])))

    def has_swing_twist(self, joint: int) -> bool:
        return self.swing_twist[joint] is not None

    def chain(self, end_joint, length: int) -> list[int]:
        """The ``length`` ancestors of ``end_joint``, outermost first (the joints an IK
        chain of that length rotates); raises ValueError if the path to the root is shorter."""
        j = self.index(end_joint)
        out = []
        p = self.parents[j]
        while len(out) < length:
            if p < 0:
                raise ValueError(f"joint {self.names[j]!r} has only {len(out)} ancestors, "
                                 f"chain length {length} asked")
            out.append(int(p))
            p = self.parents[p]
        return out[::-1]

    def rest_pose(self) -> np.ndarray:
        """Identity local rotations (J, 4)."""
        return Q.identity(len(self.names))

    @classmethod
    def from_motion(cls, motion, limits=None) -> "Skeleton":
        """The skeleton of a :class:`.mocap.Motion`: its names, parents, offsets, end sites
        and each joint's rotation-channel order (joints without three rotation channels
        get ``'xyz'``)."""
        orders = [o if o in _TB_ORDERS else "xyz" for o in motion.rotation_orders]
        ends = list(zip(motion.end_site_parents.tolist(), motion.end_site_offsets))
        return cls(motion.joint_names, motion.parents, motion.offsets, orders, limits, ends)

    # ----------------------------------------------------------------- kinematics

    def fk(self, local_rotations, root_translation=None, *, translations=None) -> np.ndarray:
        """World matrices ``(..., J, 4, 4)`` of a pose; see the module docstring.

        local_rotations : (..., J, 4) unit quaternions.
        root_translation : (..., 3) added to the offset of every root (default 0).
        translations : (..., J, 3) full local translations (replaces offsets and
            root_translation).
        """
        rot = np.asarray(local_rotations, dtype=np.float64)
        if rot.shape[-2:] != (len(self.names), 4):
            raise ValueError(f"local_rotations must be (..., {len(self.names)}, 4), "
                             f"got {rot.shape}")
        if translations is None:
            t = np.broadcast_to(self.offsets, rot.shape[:-1] + (3,)).copy()
            if root_translation is not None:
                rt = np.asarray(root_translation, dtype=np.float64)
                for r in np.flatnonzero(self.parents < 0):
                    t[..., r, :] += rt
        else:
            t = translations
        return forward_kinematics(self.parents, rot, t)

    def joint_positions(self, local_rotations, root_translation=None) -> np.ndarray:
        """World joint origins ``(..., J, 3)`` of a pose."""
        return positions(self.fk(local_rotations, root_translation))

    def end_effector(self, world, joint, local_offset=(0.0, 0.0, 0.0)) -> np.ndarray:
        """World position ``(..., 3)`` of the point ``local_offset`` in ``joint``'s frame
        (its origin by default; pass an end-site offset for the bone's tip)."""
        return transform_points(np.asarray(world)[..., self.index(joint), :, :], local_offset)

    def end_site_positions(self, world) -> np.ndarray:
        """World positions ``(..., E, 3)`` of the end sites."""
        world = np.asarray(world)
        if not self.end_sites:
            return np.zeros(world.shape[:-3] + (0, 3))
        return np.stack([transform_points(world[..., p, :, :], o) for p, o in self.end_sites],
                        axis=-2)

    # ----------------------------------------------------------------- limits

    def euler_angles(self, local_rotations, degrees: bool = True) -> np.ndarray:
        """Each joint's rotation as Euler angles ``(..., J, 3)`` in its rotation order."""
        rot = np.asarray(local_rotations, dtype=np.float64)
        out = np.empty(rot.shape[:-1] + (3,))
        for j, o in enumerate(self.rotation_orders):
            out[..., j, :] = Q.to_euler(rot[..., j, :], o, degrees=degrees)
        return out

    def clamp_to_limits(self, pose, joints=None) -> np.ndarray:
        """A copy of ``pose (..., J, 4)`` with every limited joint (or only ``joints``)
        clamped into its Euler ranges (decompose in the joint's order, clip each angle,
        recompose) and then its swing-twist limit.  Joints within their limits are
        returned unchanged (bit for bit)."""
        pose = np.array(pose, dtype=np.float64)
        idx = range(len(self.names)) if joints is None else joints
        for j in idx:
            if self.has_limits(j):
                lim = self.limits[j]
                ang = Q.to_euler(pose[..., j, :], self.rotation_orders[j], degrees=True)
                clipped = np.clip(ang, lim[:, 0], lim[:, 1])
                changed = np.any(clipped != ang, axis=-1)
                if np.any(changed):
                    q = Q.from_euler(clipped, self.rotation_orders[j], degrees=True)
                    pose[..., j, :] = np.where(changed[..., None], q, pose[..., j, :])
            if self.has_swing_twist(j):     # after the Euler ranges, as the IK kernels do
                pose[..., j, :] = self._clamp_st(pose[..., j, :], j)
        return pose

    def _clamp_st(self, q, j):
        cone, tw, axis = self.swing_twist[j]
        return Q.clamp_swing_twist(q, axis, cone, tw)

    def within_limits(self, pose, tolerance_deg: float = 1e-6) -> bool:
        """True if every limited joint's Euler angles lie in range and its swing and twist
        angles within its swing-twist limit (within the tolerance, degrees)."""
        pose = np.asarray(pose, dtype=np.float64)
        tol = np.radians(tolerance_deg)
        for j in range(len(self.names)):
            if self.has_swing_twist(j):
                cone, (lo, hi), axis = self.swing_twist[j]
                sw, tw = Q.swing_twist(pose[..., j, :], axis)
                tau = 2.0 * np.arctan2(np.sum(tw[..., 1:] * axis, axis=-1), tw[..., 0])
                sigma = 2.0 * np.arccos(np.clip(sw[..., 0], -1.0, 1.0))
                if np.any(sigma > cone + tol) or np.any(tau < lo - tol) or np.any(tau > hi + tol):
                    return False
            if not self.has_limits(j):
                continue
            ang = Q.to_euler(pose[..., j, :], self.rotation_orders[j], degrees=True)
            lim = self.limits[j]
            if np.any(ang < lim[:, 0] - tolerance_deg) or np.any(ang > lim[:, 1] + tolerance_deg):
                return False
        return True


# --------------------------------------------------------------------------- stick figure


def _unit_templates(segments: int):
    # imported here: geometry does not depend on animation, but keeping the import local
    # avoids loading trimesh (via mesh_io) for users of the FK/IK math only
    from ..geometry.primitives import cylinder, sphere

    s = sphere(1.0, segments=segments)
    c = cylinder(1.0, 1.0, center=(0.0, 0.5, 0.0), segments=segments, caps=False)
    return s, c


def bones(skeleton: Skeleton, world, min_length: float = 1e-9):
    """World bone segments ``(B, 2, 3)`` (start, end) and the joint that moves each
    ``(B,)``: one per non-root joint (parent origin to joint origin) and one per end site;
    bones shorter than ``min_length`` are left out."""
    world = np.asarray(world, dtype=np.float64)
    p = positions(world)
    seg, own = [], []
    for j, par in enumerate(skeleton.parents):
        if par >= 0:
            seg.append((p[par], p[j]))
            own.append(par)
    for (par, _off), tip in zip(skeleton.end_sites, skeleton.end_site_positions(world)):
        seg.append((p[par], tip))
        own.append(par)
    seg = np.asarray(seg, dtype=np.float64).reshape(-1, 2, 3)
    own = np.asarray(own, dtype=np.int64)
    keep = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1) >= min_length
    return seg[keep], own[keep]


def stick_figure(skeleton: Skeleton, world, bone_radius: float, joint_radius: float,
                 segments: int = 12, end_sites: bool = True) -> StickFigure:
    """Triangle mesh of a posed skeleton: an open cylinder per bone, a sphere per joint.

    world : (J, 4, 4) world matrices (from :meth:`Skeleton.fk`).
    bone_radius, joint_radius : scene units (> 0).  With ``joint_radius >= bone_radius``
        the spheres close the cylinders' ends, so each bone reads as a capsule.
    segments : longitude divisions of the template cylinder and sphere
        (:func:`cgrender.geometry.primitives.cylinder` / ``sphere``).
    end_sites : also draw bones to the skeleton's end sites (with a sphere at the tip).

    Each bone cylinder runs from its parent joint's origin to the child's; its cross
    section is oriented by the shortest rotation from +y to the bone direction.
    Zero-length bones (coincident joints, as in the CMU hips) are skipped.
    """
    if not (bone_radius > 0 and joint_radius > 0):
        raise ValueError("bone_radius and joint_radius must be > 0")
    world = np.asarray(world, dtype=np.float64)
    if world.shape != (len(skeleton), 4, 4):
        raise ValueError(f"world must be ({len(skeleton)}, 4, 4), got {world.shape}")
    sph, cyl = _unit_templates(int(segments))
    seg, _ = bones(skeleton, world)
    if not end_sites and skeleton.end_sites:
        seg, _ = bones(Skeleton(skeleton.names, skeleton.parents, skeleton.offsets,
                                skeleton.rotation_orders), world)
    centres = [positions(world)]
    if end_sites and skeleton.end_sites:
        centres.append(skeleton.end_site_positions(world))
    centres = np.concatenate(centres)

    vs, fs, ns = [], [], []
    count = 0
    if len(seg):
        d = seg[:, 1] - seg[:, 0]
        length = np.linalg.norm(d, axis=1)
        q = Q.from_two_vectors(np.array([0.0, 1.0, 0.0]), d)          # (B, 4)
        scale = np.array([bone_radius, 1.0, bone_radius])
        local = cyl.positions[None] * scale
        stretch = np.stack([np.ones_like(length), length, np.ones_like(length)], 1)
        local = local * stretch[:, None, :]
        v = Q.rotate(q[:, None, :], local) + seg[:, None, 0]
        n = Q.rotate(q[:, None, :], np.broadcast_to(cyl.normals, v.shape))
        nv = cyl.positions.shape[0]
        f = cyl.faces[None] + (np.arange(len(seg)) * nv)[:, None, None]
        vs.append(v.reshape(-1, 3))
        ns.append(n.reshape(-1, 3))
        fs.append(f.reshape(-1, 3))
        count = v.shape[0] * v.shape[1]
    nv = sph.positions.shape[0]
    vs.append((centres[:, None] + joint_radius * sph.positions[None]).reshape(-1, 3))
    ns.append(np.broadcast_to(sph.normals, (len(centres), nv, 3)).reshape(-1, 3))
    first = count + (np.arange(len(centres)) * nv)[:, None, None]
    fs.append((sph.faces[None] + first).reshape(-1, 3))
    return StickFigure(np.ascontiguousarray(np.concatenate(vs)),
                       np.ascontiguousarray(np.concatenate(fs), dtype=np.int32),
                       np.ascontiguousarray(np.concatenate(ns)))
