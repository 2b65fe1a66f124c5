"""Inverse kinematics for one joint chain: CCD, damped least squares and FABRIK.

The chain
---------
An IK handle names an **end joint** and a **chain length** n: the n ancestors of the end
joint (its parent, grandparent, ...; :meth:`.skeleton.Skeleton.chain`) are rotated, and
the **end effector** is the end joint's origin (the end joint's own rotation does not move
it and is left as it is).  A 2-link arm shoulder -> elbow -> wrist is ``end_joint='wrist',
chain_length=2``.  Joints outside the chain keep their rotations; the chain root's parent
frame is fixed.

Every solver starts from the given pose (pass the previous frame's solution: that is
what makes a sequence continuous and deterministic where a target has many solutions),
respects the skeleton's Euler joint limits (:mod:`.skeleton`), and returns
``IKResult(pose, reached, error)``: the new (J, 4) pose, ``reached = error <= tolerance``,
and ``error = |effector - target|`` in scene units.  Default tolerance: ``1e-6 *`` the
chain's reach (sum of its bone lengths).  Nothing is random.

Unreachable targets: when the target is at least the chain's reach away from the chain
root, the chain is straightened directly along the line from its root to the target
(each joint turned by the shortest rotation, so the twist about each bone is kept), which
is the closest configuration; with limits on the chain the chosen solver then continues
from there.  Such frames return ``reached=False`` and a finite pose, never NaN.

Solvers (``method=``)
---------------------
``'ccd'`` Cyclic Coordinate Descent: sweeps from the joint nearest the effector to the
    chain root, turning each joint by the shortest rotation that points its
    joint->effector vector at the target, then clamping that joint to its limits.
``'dls'`` Damped least squares (Levenberg-Marquardt on the positional Jacobian)::

        dtheta = J^T (J J^T + lambda^2 I)^-1 e,      e = clamp(target - effector, 0.25 * reach)

    ``lambda`` (``damping=``, scene units because J is length per radian) defaults to
    ``0.02 * reach``: it bounds the step near singular (straight or folded) poses.  The
    columns of J are ``axis x (effector - joint)``: for a joint without limits the three
    world axes (the step is a rotation vector), for a limited joint the three axes of its
    Euler decomposition (the step adds to the Euler angles, which are then clipped).
    Locked axes and axes pushed against their limit have their columns dropped.
``'fabrik'`` Forward And Backward Reaching IK (Aristidou & Lasenby 2011) on the joint
    positions; after each forward+backward pass the positions are turned back into
    joint rotations (shortest rotation per bone), clamped to the limits, and the next pass
    starts from the resulting positions.  With tight limits FABRIK alone may stall short
    of a reachable target (the clamping is applied after the positional pass rather than
    inside it).

Fallback (``fallback=True``, the default): when CCD or FABRIK stops (converged, stalled
or out of iterations) with the error above the tolerance, DLS continues from the best
pose they found and, if that still misses, runs from the (prepared) start pose; the
better result is kept.  On the benchmark's limited 7-joint chain this takes FABRIK from 86.7 %
to 100 % of the frames reached (benchmarks/bench_animation.py).  A frame that is still
missed returns ``reached=False``; the rig reports those per frame (``cgrender animate``
lists the missed frames of each handle).

Limits: Euler ranges (per-axis boxes) and swing-twist limits (a cone for the swing of
the twist axis, a range for the twist about it; :mod:`.skeleton`).  Every solver clamps
a joint into both after each of its per-joint updates (:func:`swing_twist_clamp`); DLS
takes its step on the joint's Euler angles (Euler-limited joints) or as a rotation
vector (others) and then clamps.

Singular starts: a straight chain whose target lies on its own line (or a chain folded
exactly onto it) has zero gradient for every joint.  Before solving, and again when CCD
or DLS stall there, each joint but the first is nudged by 0.1 rad about a fixed axis
perpendicular to the error, in the direction its limits allow (at most 4 nudges per
solve).  CCD and FABRIK alone can still end on such a saddle when a joint sits on a
one-sided limit (an elbow straight at its 0-degree stop with the target nearer than the
arm's reach: their greedy per-joint or positional steps keep straightening it); DLS,
whose joint steps are coupled, reaches those targets, and so does the DLS fallback that
CCD and FABRIK hand over to (above).  ``'dls'`` is the default.

Kernels are ``@jit`` over plain arrays, one per solver (a chain compiles only the solver
it uses); :func:`solve` is the driver.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..core.jit import jit
from . import quaternion as Q

METHODS = ("ccd", "dls", "fabrik")
_DEFAULT_ITERATIONS = {"ccd": 500, "dls": 400, "fabrik": 300}
_AXIS = {"x": 0, "y": 1, "z": 2}


class IKResult(NamedTuple):
    """``pose`` (J, 4) float64 local rotations, ``reached`` bool, ``error`` distance from
    the effector to the target (scene units)."""

    pose: np.ndarray
    reached: bool
    error: float


# --------------------------------------------------------------------------- njit helpers


@jit
def _qmul(a, b):
    out = np.empty(4)
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return out


@jit
def _qconj(a):
    out = np.empty(4)
    out[0] = a[0]
    out[1] = -a[1]
    out[2] = -a[2]
    out[3] = -a[3]
    return out


@jit
def _qnorm(a):
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3])
    out = np.empty(4)
    for k in range(4):
        out[k] = a[k] / n
    return out


@jit
def _qrot(q, v):
    # v + 2w (u x v) + 2 u x (u x v)
    tx = 2.0 * (q[2] * v[2] - q[3] * v[1])
    ty = 2.0 * (q[3] * v[0] - q[1] * v[2])
    tz = 2.0 * (q[1] * v[1] - q[2] * v[0])
    out = np.empty(3)
    out[0] = v[0] + q[0] * tx + (q[2] * tz - q[3] * ty)
    out[1] = v[1] + q[0] * ty + (q[3] * tx - q[1] * tz)
    out[2] = v[2] + q[0] * tz + (q[1] * ty - q[2] * tx)
    return out


@jit
def _norm3(v):
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@jit
def _sub3(a, b):
    """a - b of two 3-vectors (a new array).  The kernels spell vector arithmetic out in
    scalars: each NumPy array expression (``a - b``, ``v * s``, ``q[1:] = v``) compiled
    its own broadcasting loop, with shape checks, into every kernel that wrote one."""
    out = np.empty(3)
    for k in range(3):
        out[k] = a[k] - b[k]
    return out


@jit
def _set_row(dst, i, v):
    """dst[i] = v, element by element (as _sub3)."""
    for k in range(dst.shape[1]):
        dst[i, k] = v[k]


@jit
def _copy_rows(dst, src):
    """dst[:] = src for two arrays of the same (n, m) shape."""
    for i in range(dst.shape[0]):
        _set_row(dst, i, src[i])


@jit
def _div3(a, s):
    """a / s of a 3-vector and a scalar (a new array)."""
    out = np.empty(3)
    for k in range(3):
        out[k] = a[k] / s
    return out


@jit
def _cross(a, b):
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@jit
def _from_two(a, b):
    """Shortest rotation taking direction a to direction b (identity if either is ~0)."""
    q = np.zeros(4)
    q[0] = 1.0
    na, nb = _norm3(a), _norm3(b)
    if na < 1e-300 or nb < 1e-300:
        return q
    ua = _div3(a, na)
    ub = _div3(b, nb)
    d = ua[0] * ub[0] + ua[1] * ub[1] + ua[2] * ub[2]
    if d < -1.0 + 1e-12:
        h = np.zeros(3)
        if abs(ua[0]) < 0.9:
            h[0] = 1.0
        else:
            h[1] = 1.0
        p = _cross(ua, h)
        p = _div3(p, _norm3(p))
        q[0] = 0.0
        for k in range(3):
            q[1 + k] = p[k]
        return q
    c = _cross(ua, ub)
    q[0] = 1.0 + d
    for k in range(3):
        q[1 + k] = c[k]
    return _qnorm(q)


@jit
def _axis_quat(axis, angle):
    q = np.zeros(4)
    q[0] = math.cos(0.5 * angle)
    q[1 + axis] = math.sin(0.5 * angle)
    return q


@jit
def _from_euler(ang, axes):
    q = _axis_quat(axes[0], ang[0])
    q = _qmul(q, _axis_quat(axes[1], ang[1]))
    return _qmul(q, _axis_quat(axes[2], ang[2]))


@jit
def _to_euler(q, axes):
    """Intrinsic Tait-Bryan angles, the same formulas as quaternion.to_euler."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r = np.empty((3, 3))
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)
    i, j, k = axes[0], axes[1], axes[2]
    s = 1.0 if (j - i) % 3 == 1 else -1.0
    sin2 = min(max(s * r[i, k], -1.0), 1.0)
    out = np.empty(3)
    out[1] = math.asin(sin2)
    if abs(sin2) > 1.0 - 1e-14:
        out[0] = math.atan2(s * r[k, j], r[j, j])
        out[2] = 0.0
    else:
        out[0] = math.atan2(-s * r[j, k], r[k, k])
        out[2] = math.atan2(-s * r[i, j], r[i, i])
    return out


@jit
def swing_twist_clamp(q, st):
    """q clamped into a swing-twist limit ``st`` (7,) = (flag, cone, twist_lo, twist_hi,
    axis x, y, z), angles in radians (unchanged when inside, or when flag == 0).

    Decomposition about the unit twist axis a (joint-local)::

        twist = normalize(w, (v . a) a)      (identity when w = v . a = 0)
        swing = q twist*                     (its axis is perpendicular to a)
        tau   = 2 atan2(v . a, w)  in (-pi, pi]   (twist with w >= 0)
        sigma = 2 acos(|swing_w|)

    tau is clipped to [twist_lo, twist_hi]; a swing beyond the cone half-angle is
    shortened to it about the same axis; then q' = swing' twist'.  The numpy twin is
    :func:`.quaternion.clamp_swing_twist` (tested against each other).
    """
    if st[0] == 0.0:
        return q
    ax = st[4:7]
    p = q[1] * ax[0] + q[2] * ax[1] + q[3] * ax[2]
    w = q[0]
    tn = math.sqrt(w * w + p * p)
    tw = np.zeros(4)
    if tn < 1e-12:
        tw[0] = 1.0
    else:
        sg = 1.0 if w >= 0.0 else -1.0
        tw[0] = sg * w / tn
        c = sg * p / tn
        for k in range(3):
            tw[1 + k] = c * ax[k]
    sw = _qmul(q, _qconj(tw))
    if sw[0] < 0.0:
        for k in range(4):
            sw[k] = -sw[k]
    tau = 2.0 * math.atan2(tw[1] * ax[0] + tw[2] * ax[1] + tw[3] * ax[2], tw[0])
    sigma = 2.0 * math.acos(min(1.0, sw[0]))
    changed = False
    t2 = min(max(tau, st[2]), st[3])
    if t2 != tau:
        changed = True
        tw[0] = math.cos(0.5 * t2)
        c = math.sin(0.5 * t2)
        for k in range(3):
            tw[1 + k] = c * ax[k]
    if sigma > st[1]:
        vn = _norm3(sw[1:])
        if vn > 1e-300:
            changed = True
            sw[0] = math.cos(0.5 * st[1])
            c = math.sin(0.5 * st[1])
            for k in range(3):
                sw[1 + k] = c * (sw[1 + k] / vn)
    if not changed:
        return q
    return _qnorm(_qmul(sw, tw))


@jit
def _clamp(q, axes, lim, limited, st):
    """q clamped into its Euler box lim (3, 2) radians, then into its swing-twist limit
    ``st`` (unchanged if inside or unlimited)."""
    if limited:
        ang = _to_euler(q, axes)
        changed = False
        for k in range(3):
            a = min(max(ang[k], lim[k, 0]), lim[k, 1])
            if a != ang[k]:
                changed = True
                ang[k] = a
        if changed:
            q = _from_euler(ang, axes)
    return swing_twist_clamp(q, st)


@jit
def _fk(base_q, base_p, trans, local, wq, wp):
    """World rotations wq (n, 4) of the chain joints and positions wp (n+1, 3): the n
    joints' origins and, last, the effector."""
    n = local.shape[0]
    pq = base_q
    pp = base_p
    for i in range(n):
        r = _qrot(pq, trans[i])
        for k in range(3):
            wp[i, k] = pp[k] + r[k]
        pq = _qmul(pq, local[i])
        for k in range(4):
            wq[i, k] = pq[k]
        pp = wp[i]
    r = _qrot(pq, trans[n])
    for k in range(3):
        wp[n, k] = pp[k] + r[k]


@jit
def _parent_q(base_q, wq, i):
    return base_q if i == 0 else wq[i - 1]


@jit
def _turn(local, i, pq, delta):
    """Apply a world-frame rotation delta at joint i: local_i <- pq* delta pq local_i."""
    _set_row(local, i, _qnorm(_qmul(_qmul(_qmul(_qconj(pq), delta), pq), local[i])))


@jit
def _error(wp, target):
    n = wp.shape[0] - 1
    return _norm3(_sub3(target, wp[n]))


@jit
def _apply_positions(base_q, base_p, trans, local, axes, lim, limited, st, goal, wq, wp):
    """Turn each joint (root first) by the shortest rotation pointing its bone at the next
    goal point, clamped to its limits; wq/wp are left at the final pose."""
    n = local.shape[0]
    _fk(base_q, base_p, trans, local, wq, wp)
    for i in range(n):
        pq = _parent_q(base_q, wq, i)
        bone = _qrot(_qmul(pq, local[i]), trans[i + 1])
        want = _sub3(goal[i + 1], wp[i])
        _turn(local, i, pq, _from_two(bone, want))
        _set_row(local, i, _clamp(local[i], axes[i], lim[i], limited[i], st[i]))
        _fk(base_q, base_p, trans, local, wq, wp)


# iterations in a row without a relative improvement of 1e-12 before a solver gives up
_STALL = 20
# bend (radians) per joint that :func:`_unfold` gives a singular start
_UNFOLD_ANGLE = 0.1
# at most this many nudges per solve, so a true limit-bound minimum cannot loop
_MAX_UNFOLDS = 4


@jit
def _track(err, new, local, best, stall):
    """Keep the best pose seen: returns (best error, stall count)."""
    if new < err * (1.0 - 1e-12):
        _copy_rows(best, local)
        return new, 0
    if new < err:
        _copy_rows(best, local)
        return new, stall + 1
    return err, stall + 1


@jit
def _ccd(base_q, base_p, trans, local, axes, lim, limited, st, target, tol, max_iter, reach,
         wq, wp):
    n = local.shape[0]
    unfolds = 0
    _fk(base_q, base_p, trans, local, wq, wp)
    err = _error(wp, target)
    best = local.copy()
    stall = np.int64(0)      # typed: a literal 0 compiles _track once more
    it = 0
    while it < max_iter and err > tol:
        it += 1
        for i in range(n - 1, -1, -1):
            pq = _parent_q(base_q, wq, i)
            _turn(local, i, pq, _from_two(_sub3(wp[n], wp[i]), _sub3(target, wp[i])))
            _set_row(local, i, _clamp(local[i], axes[i], lim[i], limited[i], st[i]))
            _fk(base_q, base_p, trans, local, wq, wp)
        err, stall = _track(err, _error(wp, target), local, best, stall)
        if stall >= 2 and unfolds < _MAX_UNFOLDS and err > tol:
            unfolds += 1
            if _unfold(base_q, base_p, trans, local, axes, lim, limited, st, target, reach, wq, wp):
                stall = np.int64(0)
                continue
        if stall >= _STALL:
            break
    _copy_rows(local, best)
    _fk(base_q, base_p, trans, local, wq, wp)
    return it, _error(wp, target)


@jit
def _damped_solve(jac, e, lam):
    """y = (J J^T + lam^2 I)^-1 e for the (3, m) Jacobian J: the 3 x 3 matrix is
    symmetric positive definite for lam > 0, so a Cholesky factorisation L L^T solves
    it (written out: Numba's np.linalg and 2-d ``@`` call LAPACK / BLAS through SciPy,
    which cgrender does not depend on)."""
    a = np.zeros((3, 3))
    for r in range(3):
        for c in range(r + 1):
            acc = 0.0
            for j in range(jac.shape[1]):
                acc += jac[r, j] * jac[c, j]
            a[r, c] = acc
        a[r, r] += lam * lam
    y = np.zeros(3)
    if not a[0, 0] > 0.0:               # no damping and no lever (a chain of zero length)
        return y
    l00 = math.sqrt(a[0, 0])
    l10 = a[1, 0] / l00
    l20 = a[2, 0] / l00
    p11 = a[1, 1] - l10 * l10
    if not p11 > 0.0:
        return y
    l11 = math.sqrt(p11)
    l21 = (a[2, 1] - l20 * l10) / l11
    p22 = a[2, 2] - l20 * l20 - l21 * l21
    if not p22 > 0.0:
        return y
    l22 = math.sqrt(p22)
    z0 = e[0] / l00                     # L z = e
    z1 = (e[1] - l10 * z0) / l11
    z2 = (e[2] - l20 * z0 - l21 * z1) / l22
    y[2] = z2 / l22                     # L^T y = z
    y[1] = (z1 - l21 * y[2]) / l11
    y[0] = (z0 - l10 * y[1] - l20 * y[2]) / l00
    return y


@jit
def _dls(base_q, base_p, trans, local, axes, lim, limited, st, target, tol, max_iter, lam, reach,
         wq, wp):
    n = local.shape[0]
    max_step = 0.25 * reach
    unfolds = 0
    m = 3 * n
    jac = np.zeros((3, m))
    ang = np.zeros((n, 3))
    _fk(base_q, base_p, trans, local, wq, wp)
    err = _error(wp, target)
    best = local.copy()
    it = 0
    stall = np.int64(0)
    while it < max_iter and err > tol:
        it += 1
        e = _sub3(target, wp[n])
        en = _norm3(e)
        if en > max_step:
            c = max_step / en
            for k in range(3):
                e[k] = e[k] * c
        # columns: axis x (effector - joint)
        for i in range(n):
            pq = _parent_q(base_q, wq, i)
            r = _sub3(wp[n], wp[i])
            if limited[i]:
                _set_row(ang, i, _to_euler(local[i], axes[i]))
                acc = pq
                for k in range(3):
                    ax = np.zeros(3)
                    ax[axes[i][k]] = 1.0
                    wa = _qrot(acc, ax)
                    col = _cross(wa, r)
                    # locked axes and axes pressed against a limit contribute nothing
                    g = col[0] * e[0] + col[1] * e[1] + col[2] * e[2]
                    lo, hi = lim[i, k, 0], lim[i, k, 1]
                    keep = not (lo == hi or (ang[i, k] <= lo and g < 0.0)
                                or (ang[i, k] >= hi and g > 0.0))
                    for c in range(3):
                        jac[c, 3 * i + k] = col[c] if keep else 0.0
                    acc = _qmul(acc, _axis_quat(axes[i][k], ang[i, k]))
            else:
                for k in range(3):
                    ax = np.zeros(3)
                    ax[k] = 1.0
                    col = _cross(ax, r)
                    for c in range(3):
                        jac[c, 3 * i + k] = col[c]
        y = _damped_solve(jac, e, lam)
        d = np.zeros(jac.shape[1])
        for j in range(jac.shape[1]):
            d[j] = jac[0, j] * y[0] + jac[1, j] * y[1] + jac[2, j] * y[2]
        for i in range(n):
            if limited[i]:
                for k in range(3):
                    ang[i, k] = min(max(ang[i, k] + d[3 * i + k], lim[i, k, 0]), lim[i, k, 1])
                _set_row(local, i, swing_twist_clamp(_from_euler(ang[i], axes[i]), st[i]))
            else:
                w = d[3 * i: 3 * i + 3]
                th = _norm3(w)
                if th > 0.0:
                    pq = _parent_q(base_q, wq, i)
                    dq = np.empty(4)
                    dq[0] = math.cos(0.5 * th)
                    c = math.sin(0.5 * th)
                    for k in range(3):
                        dq[1 + k] = c * w[k] / th
                    _turn(local, i, pq, dq)
                    _set_row(local, i, swing_twist_clamp(local[i], st[i]))
        # the Jacobian used the old world frames for all joints: update them together
        _fk(base_q, base_p, trans, local, wq, wp)
        err, stall = _track(err, _error(wp, target), local, best, stall)
        if stall >= 2 and unfolds < _MAX_UNFOLDS and err > tol:
            unfolds += 1
            if _unfold(base_q, base_p, trans, local, axes, lim, limited, st, target, reach, wq, wp):
                stall = np.int64(0)
                continue
        if stall >= _STALL:
            break
    _copy_rows(local, best)
    _fk(base_q, base_p, trans, local, wq, wp)
    return it, _error(wp, target)


@jit
def _fabrik(base_q, base_p, trans, local, axes, lim, limited, st, target, tol, max_iter, wq, wp):
    n = local.shape[0]
    length = np.empty(n)
    for i in range(n):
        length[i] = _norm3(trans[i + 1])
    _fk(base_q, base_p, trans, local, wq, wp)
    err = _error(wp, target)
    best = local.copy()
    stall = np.int64(0)
    it = 0
    pts = np.empty((n + 1, 3))
    while it < max_iter and err > tol:
        it += 1
        _copy_rows(pts, wp)
        root = wp[0].copy()
        # backward: effector to target, each joint pulled toward its child
        _set_row(pts, n, target)
        for i in range(n - 1, -1, -1):
            d = _sub3(pts[i], pts[i + 1])
            dn = _norm3(d)
            if dn > 1e-300:
                c = length[i] / dn
                for k in range(3):
                    pts[i, k] = pts[i + 1, k] + d[k] * c
        # forward: root back in place, each child pulled toward its parent
        pts[0] = root
        for i in range(n):
            d = _sub3(pts[i + 1], pts[i])
            dn = _norm3(d)
            if dn > 1e-300:
                c = length[i] / dn
                for k in range(3):
                    pts[i + 1, k] = pts[i, k] + d[k] * c
        _apply_positions(base_q, base_p, trans, local, axes, lim, limited, st, pts, wq, wp)
        err, stall = _track(err, _error(wp, target), local, best, stall)
        if stall >= _STALL:
            break
    _copy_rows(local, best)
    _fk(base_q, base_p, trans, local, wq, wp)
    return it, _error(wp, target)


@jit
def _unfold(base_q, base_p, trans, local, axes, lim, limited, st, target, reach, wq, wp):
    """Break a singular configuration; returns True if the pose was changed.

    If every joint's turning gradient ``r_i x e`` vanishes while the target is not reached
    (a straight chain with the target on its line, or a chain folded exactly onto it), no
    joint rotation changes the error to first order and CCD / DLS would stay put (a saddle,
    e.g. an arm stretched at a one-sided elbow limit with the target nearer than its
    reach).  Each joint but the first (or the only one) is bent by ``_UNFOLD_ANGLE`` about
    one fixed axis perpendicular to the error, in the direction its limits allow: a
    deterministic nudge into a bent pose."""
    n = local.shape[0]
    _fk(base_q, base_p, trans, local, wq, wp)
    e = _sub3(target, wp[n])
    en = _norm3(e)
    if en <= 1e-12 * reach:
        return False
    for i in range(n):
        if _norm3(_cross(_sub3(wp[n], wp[i]), e)) > 1e-9 * reach * en:
            return False
    h = np.zeros(3)
    if abs(e[0]) < 0.9 * en:
        h[0] = 1.0
    else:
        h[1] = 1.0
    ax = _cross(e, h)
    ax = _div3(ax, _norm3(ax))
    changed = False
    for i in range(min(1, n - 1), n):
        _fk(base_q, base_p, trans, local, wq, wp)
        old = local[i].copy()
        moved = False
        for s in range(2):
            sign = 1.0 if s == 0 else -1.0
            dq = np.empty(4)
            dq[0] = math.cos(0.5 * _UNFOLD_ANGLE)
            c = sign * math.sin(0.5 * _UNFOLD_ANGLE)
            for k in range(3):
                dq[1 + k] = c * ax[k]
            _set_row(local, i, old)
            _turn(local, i, _parent_q(base_q, wq, i), dq)
            _set_row(local, i, _clamp(local[i], axes[i], lim[i], limited[i], st[i]))
            c = abs(old[0] * local[i, 0] + old[1] * local[i, 1] + old[2] * local[i, 2]
                    + old[3] * local[i, 3])
            if c < math.cos(0.25 * _UNFOLD_ANGLE):       # turned by more than half the nudge
                moved = True
                break
        if moved:
            changed = True
        else:
            _set_row(local, i, old)
    _fk(base_q, base_p, trans, local, wq, wp)
    return changed


@jit
def _start(base_q, base_p, trans, local, axes, lim, limited, st, target, any_limited, wq, wp):
    """Prepare a solve: the chain's reach, and the start pose in ``local`` (out of reach:
    straightened toward the target; else unfolded if singular, :func:`_unfold`).  Returns
    (reach, done): ``done`` when the straightened pose is the answer (no limits)."""
    n = local.shape[0]
    _fk(base_q, base_p, trans, local, wq, wp)
    reach = 0.0
    for i in range(n):
        reach += _norm3(trans[i + 1])
    d = _sub3(target, wp[0])
    dist = _norm3(d)
    if dist >= reach and dist > 0.0:
        # out of reach: straight line from the chain root toward the target
        goal = np.empty((n + 1, 3))
        _set_row(goal, np.int64(0), wp[0])     # typed: a literal 0 compiles another variant
        for i in range(n):
            c = _norm3(trans[i + 1]) / dist
            for k in range(3):
                goal[i + 1, k] = goal[i, k] + d[k] * c
        _apply_positions(base_q, base_p, trans, local, axes, lim, limited, st, goal, wq, wp)
        return reach, not any_limited
    _unfold(base_q, base_p, trans, local, axes, lim, limited, st, target, reach, wq, wp)
    return reach, False


# --------------------------------------------------------------------------- driver


class _Chain(NamedTuple):
    joints: list
    base_q: np.ndarray
    base_p: np.ndarray
    trans: np.ndarray
    axes: np.ndarray
    lim: np.ndarray
    limited: np.ndarray
    st: np.ndarray
    reach: float


def _prepare(skeleton, pose, end_joint, chain_length, root_translation, translations=None):
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (len(skeleton), 4):
        raise ValueError(f"pose must be ({len(skeleton)}, 4) quaternions, got {pose.shape}")
    if not np.all(np.isfinite(pose)):
        raise ValueError("pose has non-finite values")
    chain_length = int(chain_length)
    if chain_length < 1:
        raise ValueError(f"chain length must be >= 1, got {chain_length}")
    end = skeleton.index(end_joint)
    joints = skeleton.chain(end, chain_length)
    if translations is not None:
        tr = np.asarray(translations, dtype=np.float64)
        if tr.shape != (len(skeleton), 3) or not np.all(np.isfinite(tr)):
            raise ValueError(f"translations must be ({len(skeleton)}, 3) finite numbers, "
                             f"got {tr.shape}")
        world = skeleton.fk(pose, translations=tr)
        trans = np.concatenate([tr[joints], tr[end][None]])
        root_translation = None
    else:
        world = skeleton.fk(pose, root_translation)
        trans = np.concatenate([skeleton.offsets[joints], skeleton.offsets[end][None]])
    parent = skeleton.parents[joints[0]]
    if parent >= 0:
        base_q = Q.from_matrix(world[parent, :3, :3])
        base_p = world[parent, :3, 3].copy()
    else:
        base_q = Q.identity()
        base_p = np.zeros(3)
        if root_translation is not None:
            trans[0] = trans[0] + np.asarray(root_translation, dtype=np.float64)
    axes = np.array([[_AXIS[c] for c in skeleton.rotation_orders[j]] for j in joints],
                    dtype=np.int64)
    lim = np.radians(skeleton.limits[joints])
    limited = np.array([skeleton.has_limits(j) for j in joints])
    st = np.ascontiguousarray(skeleton.swing_twist_array()[joints])
    reach = float(np.linalg.norm(trans[1:], axis=1).sum())
    return pose, _Chain(joints, base_q, base_p, np.ascontiguousarray(trans), axes,
                        np.ascontiguousarray(lim), limited, st, reach)


def _run(method, ch, local, target, tol, iters, lam, fallback) -> float:
    """Solve in place in ``local`` with ``method``; returns the error.

    Each solver is its own kernel, called from here, so a chain using one solver
    compiles only that one (and DLS only when a CCD or FABRIK solve falls back to it):
    one kernel calling all three cost the first solve the compile of all three."""
    n = local.shape[0]
    wq = np.empty((n, 4))
    wp = np.empty((n + 1, 3))
    chain = (ch.base_q, ch.base_p, ch.trans, local, ch.axes, ch.lim, ch.limited, ch.st, target)
    reach, done = _start(*chain, bool(ch.limited.any() or ch.st[:, 0].any()), wq, wp)
    if done:
        return _error(wp, target)
    if method == "dls":
        return _dls(*chain, tol, iters, lam, reach, wq, wp)[1]
    start = local.copy()
    if method == "ccd":
        err = _ccd(*chain, tol, iters, reach, wq, wp)[1]
    else:
        err = _fabrik(*chain, tol, iters, wq, wp)[1]
    if fallback and err > tol:
        # stalled short of the target (limits, a saddle): DLS, whose coupled steps slide
        # along active limits where greedy steps cannot, from the solver's best pose and,
        # if that is a limit-bound local minimum too, from the prepared start pose
        for attempt in range(2):
            trial = local.copy() if attempt == 0 else start.copy()
            err2 = _dls(ch.base_q, ch.base_p, ch.trans, trial, ch.axes, ch.lim, ch.limited,
                        ch.st, target, tol, iters, lam, reach, wq, wp)[1]
            if err2 < err:
                local[:] = trial
                err = err2
            if err <= tol:
                break
    return err


def solve(skeleton, pose, end_joint, chain_length: int, target, *, method: str = "dls",
          root_translation=None, tolerance: float | None = None,
          max_iterations: int | None = None, damping: float | None = None,
          translations=None, fallback: bool = True) -> IKResult:
    """Move the chain so the end joint's origin reaches ``target`` (world, scene units).

    skeleton : :class:`.skeleton.Skeleton` (its limits are respected).
    pose : (J, 4) initial local rotations (the previous frame's result for continuity).
    end_joint : name or index; chain_length : number of rotated ancestors (>= 1).
    method : 'ccd', 'dls' or 'fabrik' (module docstring).
    root_translation : (3,) as in :meth:`.skeleton.Skeleton.fk`.
    tolerance : stop (and report reached) at ``error <= tolerance``; default
        ``1e-6 * reach``.
    max_iterations : sweeps / steps / passes; defaults ccd 500, dls 400, fabrik 300.
        Every solver also stops when an iteration no longer reduces the error.
    damping : DLS lambda in scene units, default ``0.02 * reach``.
    translations : optional (J, 3) full local translations, as in
        :meth:`.skeleton.Skeleton.fk` (e.g. a Motion's ``local_translations``: each
        joint's position channels where it has them, its offset otherwise); replaces
        ``root_translation``.  The chain's bone lengths then come from these translations.
    fallback : for ``'ccd'`` and ``'fabrik'``: when the solver stops short of the target,
        continue with DLS iterations from its best pose (module docstring); False gives
        the plain solver.

    Returns :class:`IKResult` ``(pose, reached, error)``; only the chain's joints change,
    the chain joints' quaternions are renormalised.
    """
    if method not in METHODS:
        raise ValueError(f"IK method must be one of {', '.join(METHODS)}, got {method!r}")
    target = np.asarray(target, dtype=np.float64).reshape(-1)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise ValueError(f"IK target must be 3 finite numbers, got {target!r}")
    pose, ch = _prepare(skeleton, pose, end_joint, chain_length, root_translation, translations)
    tol = 1e-6 * ch.reach if tolerance is None else float(tolerance)
    iters = _DEFAULT_ITERATIONS[method] if max_iterations is None else int(max_iterations)
    lam = 0.02 * ch.reach if damping is None else float(damping)
    if not (tol >= 0 and iters >= 0 and lam > 0):
        raise ValueError("tolerance and max_iterations must be >= 0 and damping > 0")
    local = np.ascontiguousarray(Q.normalize(pose[ch.joints]))
    err = _run(method, ch, local, target, tol, iters, lam, bool(fallback))
    out = pose.copy()
    out[ch.joints] = local
    return IKResult(out, bool(err <= tol), float(err))


def solve_sequence(skeleton, initial_pose, end_joint, chain_length: int, targets, **kwargs):
    """Solve frame after frame, each starting from the previous frame's solution.

    targets : (F, 3).  Returns ``(poses (F, J, 4), reached (F,) bool, errors (F,))``;
    ``kwargs`` are those of :func:`solve` (``root_translation`` may be (3,) or (F, 3)).
    """
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    rt = kwargs.pop("root_translation", None)
    rt = None if rt is None else np.broadcast_to(np.asarray(rt, dtype=np.float64), targets.shape)
    pose = np.asarray(initial_pose, dtype=np.float64)
    poses = np.empty((len(targets),) + pose.shape)
    reached = np.zeros(len(targets), dtype=bool)
    errors = np.zeros(len(targets))
    for k, t in enumerate(targets):
        res = solve(skeleton, pose, end_joint, chain_length, t,
                    root_translation=None if rt is None else rt[k], **kwargs)
        pose = res.pose
        poses[k], reached[k], errors[k] = res.pose, res.reached, res.error
    return poses, reached, errors
