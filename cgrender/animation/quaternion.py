"""Unit quaternions for rotations, as plain numpy arrays.

Conventions
-----------
- A quaternion is a ``(..., 4)`` float64 array ordered **(w, x, y, z)**: scalar part first,
  ``q = w + x i + y j + z k``.  Every function broadcasts over the leading axes.
- Products are Hamilton products (``i j = k``).  ``q`` rotates a vector **actively** in a
  right-handed frame by ``v' = q v q*``: the rotation by angle ``a`` about unit axis ``n``
  is ``q = (cos(a/2), sin(a/2) n)``, counter-clockwise seen from the tip of ``n``.
- ``multiply(a, b)`` composes like matrices on column vectors: rotating by
  ``multiply(a, b)`` first applies ``b``, then ``a``, and
  ``to_matrix(multiply(a, b)) == to_matrix(a) @ to_matrix(b)``.
- ``q`` and ``-q`` are the same rotation.  Functions that return quaternions do not pick
  a sign unless they say so (:func:`canonical` makes ``w >= 0``).
- Angles are radians unless a ``degrees`` flag says otherwise.

Euler angles (:func:`from_euler`, :func:`to_euler`)
---------------------------------------------------
``order`` is a string of axis letters, e.g. ``'zyx'``, with one angle per letter,
``angles[..., k]`` belonging to ``order[k]``.

- ``intrinsic=True`` (the default, and the BVH convention): rotate about the axes of the
  *moving* frame in the listed order, which as a matrix product on column vectors is the
  listed order left to right::

      order 'zyx', angles (a, b, c):   R = Rz(a) @ Ry(b) @ Rx(c)

  so the first-listed rotation is the outermost (applied last to a vector).
- ``intrinsic=False`` (extrinsic): rotate about the *fixed* world axes in the listed
  order, so the first-listed is applied first::

      order 'zyx', angles (a, b, c):   R = Rx(c) @ Ry(b) @ Rz(a)

  Intrinsic ``'abc'`` with angles (t1, t2, t3) equals extrinsic ``'cba'`` with angles
  (t3, t2, t1).

:func:`from_euler` accepts any axis string; :func:`to_euler` supports the six
Tait-Bryan orders (three distinct axes: xyz, xzy, yxz, yzx, zxy, zyx) and returns the
first and last angle in (-pi, pi] and the middle one in [-pi/2, pi/2].
"""
from __future__ import annotations

import numpy as np

# Below this norm a quaternion or axis is treated as zero (no rotation / no direction).
_TINY = 1e-300
# Above this cosine of the half angle between two quaternions slerp falls back to nlerp:
# sin(theta) ~ 1e-6 there, where the slerp weights lose precision.
_SLERP_NLERP_DOT = 1.0 - 1e-12

_AXES = {"x": 0, "y": 1, "z": 2}


def _f(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


def identity(shape=()) -> np.ndarray:
    """Identity rotations ``(*shape, 4)``: (1, 0, 0, 0)."""
    shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
    q = np.zeros(shape + (4,))
    q[..., 0] = 1.0
    return q


def normalize(q) -> np.ndarray:
    """``q / |q|``; raises ValueError for a zero or non-finite quaternion."""
    q = _f(q)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(n)) or np.any(n < _TINY):
        raise ValueError("cannot normalise a zero or non-finite quaternion")
    return q / n


def canonical(q) -> np.ndarray:
    """The same rotations with the sign chosen so that ``w >= 0``."""
    q = _f(q)
    return np.where(q[..., :1] < 0.0, -q, q)


def conjugate(q) -> np.ndarray:
    """``(w, -x, -y, -z)``: the inverse rotation of a unit quaternion."""
    q = _f(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


inverse = conjugate


def multiply(a, b) -> np.ndarray:
    """Hamilton product ``a b`` (rotation ``b`` first, then ``a``), broadcast.

    ::

        w = aw bw - ax bx - ay by - az bz
        x = aw bx + ax bw + ay bz - az by
        y = aw by - ax bz + ay bw + az bx
        z = aw bz + ax by - ay bx + az bw
    """
    a, b = _f(a), _f(b)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def rotate(q, v) -> np.ndarray:
    """Rotate vectors ``v (..., 3)`` by unit quaternions ``q (..., 4)``: ``q v q*``.

    Uses ``v' = v + 2 w (u x v) + 2 u x (u x v)`` with ``u = (x, y, z)``.
    """
    q, v = _f(q), _f(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def from_axis_angle(axis, angle) -> np.ndarray:
    """Rotation by ``angle (...)`` radians about ``axis (..., 3)`` (normalised here).

    ``q = (cos(angle/2), sin(angle/2) axis/|axis|)``; a zero axis gives the identity.
    """
    axis, angle = _f(axis), _f(angle)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    unit = np.where(n > _TINY, axis / np.where(n > _TINY, n, 1.0), 0.0)
    half = 0.5 * angle[..., None]
    vec = np.sin(half) * unit
    q = np.concatenate([np.broadcast_to(np.cos(half), vec.shape[:-1] + (1,)), vec], axis=-1)
    return np.where(n > _TINY, q, identity())


def to_axis_angle(q) -> tuple[np.ndarray, np.ndarray]:
    """``(axis (..., 3) unit, angle (...) in [0, pi])`` of unit quaternions.

    The sign of ``q`` is chosen with ``w >= 0`` first, so the angle is the shortest one;
    the identity gives axis (1, 0, 0) and angle 0.
    """
    q = canonical(_f(q))
    s = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 0])
    safe = s > 1e-300
    axis = np.where(safe[..., None], q[..., 1:] / np.where(safe, s, 1.0)[..., None],
                    np.array([1.0, 0.0, 0.0]))
    return axis, angle


def from_rotation_vector(r) -> np.ndarray:
    """Rotation vector ``r (..., 3)`` (axis times angle, radians) to a quaternion (exp map)."""
    r = _f(r)
    angle = np.linalg.norm(r, axis=-1)
    half = 0.5 * angle
    # sin(a/2)/a, with its series near 0 so tiny rotations stay accurate
    k = np.where(angle > 1e-8, np.sin(half) / np.where(angle > 1e-8, angle, 1.0),
                 0.5 - angle * angle / 48.0)
    return np.concatenate([np.cos(half)[..., None], k[..., None] * r], axis=-1)


def to_rotation_vector(q) -> np.ndarray:
    """Axis times angle (radians, angle in [0, pi]) of unit quaternions (log map)."""
    axis, angle = to_axis_angle(q)
    return axis * angle[..., None]


def to_matrix(q) -> np.ndarray:
    """3x3 rotation matrices ``(..., 3, 3)`` of unit quaternions (acting on column vectors)."""
    q = _f(q)
    w, x, y, z = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.stack([
        1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
        2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
        2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
    ], axis=-1)
    return m.reshape(q.shape[:-1] + (3, 3))


def from_matrix(m) -> np.ndarray:
    """Unit quaternions (``w >= 0``) of rotation matrices ``(..., 3, 3)``.

    Shepperd's method: the largest of ``4w², 4x², 4y², 4z²`` (all read off the trace and
    diagonal) is taken as the pivot, so the division is never by a small number.  The
    result is normalised, so a slightly non-orthonormal matrix gives a nearby rotation.
    """
    m = _f(m)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    t = np.trace(m, axis1=1, axis2=2)
    d = np.stack([t, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    pivot = np.argmax(d, axis=1)
    q = np.empty((m.shape[0], 4))
    r21, r12 = m[:, 2, 1], m[:, 1, 2]
    r02, r20 = m[:, 0, 2], m[:, 2, 0]
    r10, r01 = m[:, 1, 0], m[:, 0, 1]
    for k in range(4):
        sel = pivot == k
        if not np.any(sel):
            continue
        if k == 0:
            s = 2.0 * np.sqrt(np.maximum(1.0 + t[sel], 0.0))
            q[sel] = np.stack([0.25 * s, (r21 - r12)[sel] / s, (r02 - r20)[sel] / s,
                               (r10 - r01)[sel] / s], axis=1)
        else:
            i = k - 1
            j, kk = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(np.maximum(1.0 + m[sel, i, i] - m[sel, j, j] - m[sel, kk, kk], 0.0))
            v = np.empty((int(sel.sum()), 4))
            v[:, 0] = (m[sel, kk, j] - m[sel, j, kk]) / s
            v[:, 1 + i] = 0.25 * s
            v[:, 1 + j] = (m[sel, j, i] + m[sel, i, j]) / s
            v[:, 1 + kk] = (m[sel, kk, i] + m[sel, i, kk]) / s
            q[sel] = v
    q = canonical(q / np.linalg.norm(q, axis=1, keepdims=True))
    return q.reshape(shape + (4,))


def _axis_indices(order: str) -> list[int]:
    if not isinstance(order, str) or not order:
        raise ValueError(f"Euler order must be a non-empty string of x/y/z, got {order!r}")
    try:
        return [_AXES[c] for c in order.lower()]
    except KeyError:
        raise ValueError(f"Euler order must use only the letters x, y, z, got {order!r}") from None


def from_euler(angles, order: str, *, intrinsic: bool = True, degrees: bool = False) -> np.ndarray:
    """Quaternions of Euler angles ``angles (..., len(order))``; see the module docstring.

    ``intrinsic=True``: ``R = R_order[0](angles[0]) @ R_order[1](angles[1]) @ ...``
    (moving axes; BVH's ``CHANNELS ... Zrotation Yrotation Xrotation`` is ``order='zyx'``).
    ``intrinsic=False``: fixed axes, the same product in reverse.
    """
    idx = _axis_indices(order)
    angles = _f(angles)
    if angles.shape[-1:] != (len(idx),):
        raise ValueError(f"Euler order {order!r} needs {len(idx)} angles per rotation, "
                         f"got shape {angles.shape}")
    if degrees:
        angles = np.radians(angles)
    q = identity(angles.shape[:-1])
    for k, a in enumerate(idx):
        half = 0.5 * angles[..., k]
        r = np.zeros(angles.shape[:-1] + (4,))
        r[..., 0] = np.cos(half)
        r[..., 1 + a] = np.sin(half)
        q = multiply(q, r) if intrinsic else multiply(r, q)
    return q


def to_euler(q, order: str, *, intrinsic: bool = True, degrees: bool = False) -> np.ndarray:
    """Euler angles ``(..., 3)`` of unit quaternions for a Tait-Bryan ``order``.

    Inverse of :func:`from_euler` up to the usual ambiguity: angles 1 and 3 in (-pi, pi],
    angle 2 in [-pi/2, pi/2].  In gimbal lock (|angle 2| = pi/2 to ~1e-7 rad) angle 3 is
    set to 0 and angle 1 carries the whole remaining rotation.

    For intrinsic axes (i, j, k) with parity ``s = +1`` for the cyclic orders (xyz, yzx,
    zxy) and ``-1`` otherwise, with ``R = R_i(a1) R_j(a2) R_k(a3)``::

        a2 = asin(s R[i,k])
        a1 = atan2(-s R[j,k], R[k,k])          a3 = atan2(-s R[i,j], R[i,i])
        lock: a3 = 0, a1 = atan2(s R[k,j], R[j,j])
    """
    idx = _axis_indices(order)
    if len(idx) != 3 or len(set(idx)) != 3:
        raise ValueError(f"to_euler supports the six Tait-Bryan orders (xyz, xzy, yxz, yzx, "
                         f"zxy, zyx), got {order!r}")
    if not intrinsic:
        return to_euler(q, order[::-1], intrinsic=True, degrees=degrees)[..., ::-1].copy()
    i, j, k = idx
    s = 1.0 if (j - i) % 3 == 1 else -1.0
    r = to_matrix(normalize(q))
    sin2 = np.clip(s * r[..., i, k], -1.0, 1.0)
    a2 = np.arcsin(sin2)
    lock = np.abs(sin2) > 1.0 - 1e-14
    a1 = np.where(lock, np.arctan2(s * r[..., k, j], r[..., j, j]),
                  np.arctan2(-s * r[..., j, k], r[..., k, k]))
    a3 = np.where(lock, 0.0, np.arctan2(-s * r[..., i, j], r[..., i, i]))
    out = np.stack([a1, a2, a3], axis=-1)
    return np.degrees(out) if degrees else out


def from_two_vectors(a, b) -> np.ndarray:
    """The shortest rotation taking direction ``a (..., 3)`` to direction ``b (..., 3)``.

    ``q = normalize(1 + a.b, a x b)`` for unit a, b.  Opposite vectors get a half turn
    about an axis perpendicular to ``a``; a zero vector gives the identity.
    """
    a, b = _f(a), _f(b)
    na = np.linalg.norm(a, axis=-1, keepdims=True)
    nb = np.linalg.norm(b, axis=-1, keepdims=True)
    ok = (na > _TINY) & (nb > _TINY)
    a = a / np.where(ok, na, 1.0)
    b = b / np.where(ok, nb, 1.0)
    d = np.sum(a * b, axis=-1, keepdims=True)
    c = np.cross(a, b)
    # opposite vectors: any perpendicular axis; cross with the least aligned basis axis
    helper = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]),
                      np.array([0.0, 1.0, 0.0]))
    perp = np.cross(a, helper)
    perp = perp / np.maximum(np.linalg.norm(perp, axis=-1, keepdims=True), _TINY)
    opposite = d < -1.0 + 1e-12
    q = np.where(opposite, np.concatenate([np.zeros_like(d), perp], axis=-1),
                 np.concatenate([1.0 + d, c], axis=-1))
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), _TINY)
    return np.where(ok, q, identity())


def angle_between(a, b) -> np.ndarray:
    """Rotation angle (radians, [0, pi]) of ``a* b``: the geodesic distance of two rotations."""
    r = multiply(conjugate(a), b)
    # atan2 of the vector and scalar parts stays accurate for tiny angles, unlike acos(w)
    return 2.0 * np.arctan2(np.linalg.norm(r[..., 1:], axis=-1), np.abs(r[..., 0]))


def slerp(q0, q1, t) -> np.ndarray:
    """Spherical linear interpolation from ``q0`` (t = 0) to ``q1`` (t = 1), broadcast.

    Shortest path: ``q1`` is negated when ``q0 . q1 < 0``.  With ``cos(theta) = |q0 . q1|``::

        slerp = (sin((1 - t) theta) q0 + sin(t theta) q1') / sin(theta)

    giving constant angular speed ``2 theta`` in t.  Nearly equal rotations
    (``cos(theta) > 1 - 1e-12``) use normalised lerp, which agrees there to rounding.
    ``t`` outside [0, 1] extrapolates along the same great circle.  Inputs are normalised.
    """
    q0, q1 = normalize(q0), normalize(q1)
    t = _f(t)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0.0, -q1, q1)
    d = np.abs(d)
    near = d > _SLERP_NLERP_DOT
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    st = np.sin(theta)
    st_safe = np.where(near, 1.0, st)
    w0 = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / st_safe)
    w1 = np.where(near, t, np.sin(t * theta) / st_safe)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def average(quats, weights=None) -> np.ndarray:
    """Weighted average rotation of ``quats (n, 4)`` (Markley et al. 2007, "Averaging
    Quaternions", J. Guidance Control Dyn. 30(4)): the unit eigenvector of largest
    eigenvalue of::

        M = sum_i w_i q_i q_i^T          (4 x 4; weights >= 0, not all 0)

    i.e. the rotation minimising the weighted sum of squared chordal distances between
    rotation matrices.  Independent of each q_i's sign; for two rotations with weights
    (1 - t, t) it lies on the slerp arc between them (at t = 1/2 exactly the slerp
    midpoint; elsewhere within a few degrees of ``slerp(q0, q1, t)`` for moderate angles);
    a single rotation of positive weight is returned as is (up to sign).  The sign of the
    result is chosen with ``w >= 0``.
    """
    q = normalize(np.asarray(quats, dtype=np.float64).reshape(-1, 4))
    w = np.ones(len(q)) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape != (len(q),) or np.any(w < 0) or not np.any(w > 0):
        raise ValueError("quaternion average needs one weight >= 0 per quaternion, not all 0")
    m = np.einsum("i,ij,ik->jk", w, q, q)
    vals, vecs = np.linalg.eigh(m)
    out = vecs[:, -1]
    return canonical(out / np.linalg.norm(out))


def swing_twist(q, axis) -> tuple[np.ndarray, np.ndarray]:
    """Split ``q (..., 4)`` into ``(swing, twist)`` with ``q = multiply(swing, twist)``:
    ``twist`` turns about the unit ``axis (3,)`` (w >= 0), ``swing`` about an axis
    perpendicular to it (w >= 0)::

        twist = normalize(w, (v . a) a)        (identity where w = v . a = 0)
        swing = q twist*
    """
    q = normalize(q)
    a = _f(axis) / np.linalg.norm(axis)
    p = np.sum(q[..., 1:] * a, axis=-1, keepdims=True)
    w = q[..., :1]
    tn = np.sqrt(w * w + p * p)
    ok = tn >= 1e-12
    sg = np.where(w >= 0, 1.0, -1.0)
    safe = np.where(ok, tn, 1.0)
    tw = np.where(ok, np.concatenate([sg * w / safe, (sg * p / safe) * a], axis=-1),
                  identity(q.shape[:-1]))
    sw = canonical(multiply(q, conjugate(tw)))
    return sw, tw


def clamp_swing_twist(q, axis, cone, twist_range) -> np.ndarray:
    """``q (..., 4)`` limited to a swing cone and a twist range (radians): the twist angle
    ``2 atan2(v . a, w)`` in (-pi, pi] is clipped to ``twist_range (lo, hi)``, a swing of
    angle ``2 acos(swing_w)`` beyond ``cone`` is shortened to ``cone`` about the same axis,
    and ``multiply(swing, twist)`` is returned (``q`` itself where nothing was clipped)."""
    q = normalize(q)
    a = _f(axis) / np.linalg.norm(axis)
    sw, tw = swing_twist(q, a)
    tau = 2.0 * np.arctan2(np.sum(tw[..., 1:] * a, axis=-1), tw[..., 0])
    sigma = 2.0 * np.arccos(np.clip(sw[..., 0], -1.0, 1.0))
    t2 = np.clip(tau, twist_range[0], twist_range[1])
    tw2 = np.concatenate([np.cos(0.5 * t2)[..., None], np.sin(0.5 * t2)[..., None] * a], axis=-1)
    vn = np.linalg.norm(sw[..., 1:], axis=-1, keepdims=True)
    u = sw[..., 1:] / np.where(vn > _TINY, vn, 1.0)
    over = (sigma > cone) & (vn[..., 0] > _TINY)
    sw2 = np.where(over[..., None], np.concatenate([np.full(sigma.shape + (1,), np.cos(0.5 * cone)),
                                                    np.sin(0.5 * cone) * u], axis=-1), sw)
    changed = over | (t2 != tau)
    return np.where(changed[..., None], normalize(multiply(sw2, tw2)), q)
