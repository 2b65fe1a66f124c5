"""Bezier curves of any degree: evaluation, derivatives, splitting, piecewise chains, tubes.

Arrays in, arrays out (vectorised numpy, float64).  A curve of degree n has control
points ``P`` of shape (n+1, d), d = 2 or 3 (any d works for evaluation); parameters ``t``
are a scalar or a (k,) array, and every evaluation returns (k, d).

Definitions (Farin, *Curves and Surfaces for CAGD*, ch. 4-5)::

    C(t)     = sum_{i=0}^{n} B_i^n(t) P_i,    B_i^n(t) = C(n, i) t^i (1 - t)^(n - i)
    C'(t)    = n sum_{i=0}^{n-1} B_i^{n-1}(t) (P_{i+1} - P_i)         (the hodograph)
    C'(0)    = n (P_1 - P_0),     C'(1) = n (P_n - P_{n-1})

de Casteljau's algorithm evaluates C(t) by repeated linear interpolation::

    P_i^0 = P_i,   P_i^r = (1 - t) P_i^{r-1} + t P_{i+1}^{r-1},   C(t) = P_0^n

and the triangle it builds also splits the curve at t: the left half has control points
P_0^0, P_0^1, ..., P_0^n and the right half P_0^n, P_1^{n-1}, ..., P_n^0.

Piecewise chains (:func:`joint_continuity`) give every segment its own parameter
interval [0, 1]: continuity is judged for that uniform parametrisation.  Tubes
(:func:`tube`) sweep a circle along a chain with rotation-minimising frames.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["evaluate", "bernstein", "bernstein_basis", "derivative", "split",
           "CONTINUITY_CLASSES", "Joint", "joint_continuity", "chain_continuity",
           "rotation_minimizing_frames", "tube", "polyline_tube", "sample_chain"]


# ---------------------------------------------------------------- single curves

def _points(control_points) -> np.ndarray:
    p = np.asarray(control_points, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] < 1 or p.shape[1] < 1:
        raise ValueError(f"control_points must be (n+1, d) with n >= 0, got shape {p.shape}")
    return p


def _params(t) -> np.ndarray:
    t = np.asarray(t, dtype=np.float64)
    if t.ndim > 1:
        raise ValueError(f"t must be a scalar or a (k,) array, got shape {t.shape}")
    return t.reshape(-1)


def evaluate(control_points, t) -> np.ndarray:
    """C(t) by de Casteljau's algorithm.

    control_points : (n+1, d) float;  t : float or (k,) float  ->  (k, d) float64.
    Stable for any t (values outside [0, 1] extrapolate); O(n^2 k d).
    """
    p = _points(control_points)
    t = _params(t)[:, None, None]
    level = np.broadcast_to(p, (t.shape[0],) + p.shape)
    for _ in range(p.shape[0] - 1):
        level = (1.0 - t) * level[:, :-1] + t * level[:, 1:]
    return np.ascontiguousarray(level[:, 0])


def bernstein_basis(n: int, t) -> np.ndarray:
    """B_i^n(t) for i = 0..n: (k, n+1) float64; each row is >= 0 on [0, 1] and sums to 1."""
    if n < 0:
        raise ValueError(f"degree must be >= 0, got {n}")
    t = _params(t)[:, None]
    i = np.arange(n + 1)
    binom = np.array([math.comb(n, j) for j in range(n + 1)], dtype=np.float64)
    # numpy gives 0.0 ** 0 = 1, the value B_0^n(0) = B_n^n(1) = 1 needs
    return binom * t ** i * (1.0 - t) ** (n - i)


def bernstein(control_points, t) -> np.ndarray:
    """C(t) from the Bernstein form sum_i B_i^n(t) P_i: (k, d) float64."""
    p = _points(control_points)
    return bernstein_basis(p.shape[0] - 1, t) @ p


def hodograph(control_points, order: int = 1) -> np.ndarray:
    """Control points of the ``order``-th derivative curve, degree n - order:
    Q_i = n (P_{i+1} - P_i) applied ``order`` times; ((1, d) zeros past degree n)."""
    p = _points(control_points)
    for _ in range(order):
        n = p.shape[0] - 1
        if n == 0:
            return np.zeros((1, p.shape[1]))
        p = n * np.diff(p, axis=0)
    return p


def derivative(control_points, t, order: int = 1) -> np.ndarray:
    """d^order C / dt^order at t, from the hodograph by de Casteljau: (k, d) float64."""
    if order < 0:
        raise ValueError(f"order must be >= 0, got {order}")
    return evaluate(hodograph(control_points, order), t)


def split(control_points, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Split the curve at scalar t into (left, right), each (n+1, d) float64.

    left(s) = C(t s) and right(s) = C(t + (1 - t) s) for s in [0, 1].
    """
    p = _points(control_points)
    t = float(np.asarray(t, dtype=np.float64).reshape(()))
    left, right = [p[0]], [p[-1]]
    level = p
    for _ in range(p.shape[0] - 1):
        level = (1.0 - t) * level[:-1] + t * level[1:]
        left.append(level[0])
        right.append(level[-1])
    return np.array(left), np.array(right[::-1])


# ---------------------------------------------------------------- piecewise chains

#: Continuity classes of a joint, strongest first.
CONTINUITY_CLASSES = ("C1", "G1", "C0", "none")

#: Default tolerance of :func:`joint_continuity` (relative; see there).
CONTINUITY_TOL = 1e-6


@dataclass(frozen=True)
class Joint:
    """The joint between segment ``index`` and ``index + 1`` of a chain."""

    index: int
    continuity: str            # one of CONTINUITY_CLASSES
    position: np.ndarray       # (d,) end point of segment ``index``
    gap: float                 # |a_n - b_0|
    angle: float               # angle between the end tangents, radians (nan if undefined)


def _end_tangent(p: np.ndarray, at_end: bool) -> np.ndarray | None:
    """Unit tangent direction of the curve at t = 1 (``at_end``) or t = 0.

    When control points repeat at the end (P_n = P_{n-1}, so C'(1) = 0) the limit of
    C'(t)/|C'(t)| is the direction of the first nonzero difference P_n - P_{n-k}; None
    when the whole curve is a point.
    """
    q = p[::-1] if at_end else p
    scale = max(float(np.abs(p).max()), 1e-300)
    for k in range(1, q.shape[0]):
        d = q[k] - q[0]
        n = float(np.linalg.norm(d))
        if n > 1e-12 * scale:
            return (-d if at_end else d) / n
    return None


def joint_continuity(a, b, tol: float = CONTINUITY_TOL) -> tuple[str, float, float]:
    """Classify the joint where curve ``a`` (degree n) ends and curve ``b`` (degree m) starts.

    Returns (class, gap, angle).  With L = the largest extent of the two control polygons'
    bounding box (1 if that is 0) the tests are, in order::

        none   |a_n - b_0| >  tol L                       (the chain is broken here)
        C1     |A'(1) - B'(0)| <= tol L,  i.e. |n (a_n - a_{n-1}) - m (b_1 - b_0)| <= tol L
               (for n = m and C0 this is a_n = (a_{n-1} + b_1) / 2)
        G1     the end tangents are parallel and point the same way: the angle between
               A'(1) and B'(0) (or their limit directions when control points repeat at
               the joint) is at most tol radians
        C0     otherwise

    Degrees may differ: C1 compares the derivatives themselves, which is what parametric
    continuity means, so a line (degree 1) joined to a cubic is C1 only when the cubic's
    first leg is a third of the line's length and in line with it.  Two derivatives that
    are both zero count as C1 (equal), with an undefined angle.
    """
    a = _points(a)
    b = _points(b)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"segments of dimension {a.shape[1]} and {b.shape[1]} cannot join")
    both = np.concatenate([a, b])
    extent = float((both.max(axis=0) - both.min(axis=0)).max())
    scale = extent if extent > 0.0 else 1.0
    gap = float(np.linalg.norm(a[-1] - b[0]))
    ta, tb = _end_tangent(a, True), _end_tangent(b, False)
    angle = math.nan
    if ta is not None and tb is not None:
        # 2 atan2(|a - b|, |a + b|) keeps its precision near 0 and pi, unlike arccos(a . b)
        angle = 2.0 * math.atan2(float(np.linalg.norm(ta - tb)), float(np.linalg.norm(ta + tb)))
    if gap > tol * scale:
        return "none", gap, angle
    da = derivative(a, 1.0)[0]
    db = derivative(b, 0.0)[0]
    if float(np.linalg.norm(da - db)) <= tol * scale:
        return "C1", gap, angle
    if ta is not None and tb is not None and angle <= tol:
        return "G1", gap, angle
    return "C0", gap, angle


def chain_continuity(segments, tol: float = CONTINUITY_TOL) -> list[Joint]:
    """One :class:`Joint` per consecutive pair of a chain of control-point arrays."""
    segs = [_points(s) for s in segments]
    out = []
    for i in range(len(segs) - 1):
        cls, gap, angle = joint_continuity(segs[i], segs[i + 1], tol)
        out.append(Joint(i, cls, segs[i][-1].copy(), gap, angle))
    return out


# ---------------------------------------------------------------- tubes

def _pad3(p: np.ndarray) -> np.ndarray:
    if p.shape[1] == 3:
        return p
    if p.shape[1] == 2:
        return np.concatenate([p, np.zeros((p.shape[0], 1))], axis=1)
    raise ValueError(f"tubes need 2D or 3D points, got dimension {p.shape[1]}")


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0.0, n, 1.0)


def _any_perpendicular(t: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to unit t: t x (the world axis least aligned with t)."""
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(t)))] = 1.0
    return _unit(np.cross(t, axis))


def rotation_minimizing_frames(points, tangents, first_normal=None) -> np.ndarray:
    """Rotation-minimising normals along a polyline, by the double-reflection method.

    points, tangents : (s, 3) (tangents unit)  ->  normals (s, 3) unit,
    normals[i] . tangents[i] = 0.

    Wang, Juttler, Zheng and Liu, "Computation of rotation minimizing frames", ACM TOG
    27(1), 2008: reflect the frame in the bisector plane of the chord p_{i+1} - p_i, then
    in the plane that maps the reflected tangent onto t_{i+1}.  The frame does not twist
    about the curve (the discrete analogue of parallel transport).  A zero chord
    (repeated samples) transports the normal by the tangent reflection alone.
    """
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(tangents, dtype=np.float64)
    s = p.shape[0]
    normals = np.empty((s, 3))
    r = _any_perpendicular(t[0]) if first_normal is None else _unit(np.asarray(first_normal, float))
    r = _unit(r - (r @ t[0]) * t[0])
    normals[0] = r
    for i in range(s - 1):
        v1 = p[i + 1] - p[i]
        c1 = v1 @ v1
        ti = t[i]
        if c1 > 1e-30:
            r = r - (2.0 / c1) * (v1 @ r) * v1
            ti = ti - (2.0 / c1) * (v1 @ ti) * v1
        v2 = t[i + 1] - ti
        c2 = v2 @ v2
        if c2 > 1e-30:
            r = r - (2.0 / c2) * (v2 @ r) * v2
        # re-orthogonalise against rounding drift over long chains
        r = _unit(r - (r @ t[i + 1]) * t[i + 1])
        normals[i + 1] = r
    return normals


def sample_chain(segments, samples: int, tol: float = CONTINUITY_TOL):
    """Points and unit tangents along a chain, ``samples`` intervals per segment.

    Returns a list of runs (points (s, 3), tangents (s, 3), mitre (s, 3)): consecutive
    segments whose joint is at least C0 share one run and one sample at the joint.  At a
    joint with end tangents t_a and t_b the sample's tangent is the bisector
    normalize(t_a + t_b) and ``mitre`` is w (1 / cos(angle / 2) - 1) with
    w = normalize(t_b - t_a), the bend direction: :func:`polyline_tube` stretches the ring
    by 1 / cos(angle / 2) along w (capped at 4), a mitre joint, so the tube keeps its
    thickness round a kink.  Elsewhere mitre is 0.  A tangent that vanishes
    (C'(t) = 0 where control points repeat) is the limit direction at a segment end and
    C''(t) inside (the limit from the right, e.g. at a cusp).
    """
    segs = [_pad3(_points(s)) for s in segments]
    joints = chain_continuity(segs, tol)
    ts = np.linspace(0.0, 1.0, samples + 1)
    runs, cur_p, cur_t, cur_m = [], [], [], []

    def tangents_of(seg, pts):
        d = derivative(seg, ts)
        n = np.linalg.norm(d, axis=1)
        scale = max(float(np.abs(seg).max()), 1e-300)
        bad = n <= 1e-12 * scale
        if bad.any():
            # C'(t0) = 0: C'(t) ~ (t - t0) C''(t0), so C'' is the limit direction from
            # the right (a cusp turns the tube round); failing that, the samples' chord
            d[bad] = derivative(seg, ts[bad], order=2)
            still = bad & (np.linalg.norm(d, axis=1) <= 1e-12 * scale)
            if still.any():
                d[still] = np.gradient(pts, axis=0)[still]
            if bad[0] and (e := _end_tangent(seg, False)) is not None:
                d[0] = e
            if bad[-1] and (e := _end_tangent(seg, True)) is not None:
                d[-1] = e
        return _unit(d)

    for i, seg in enumerate(segs):
        pts = evaluate(seg, ts)
        tan = tangents_of(seg, pts)
        mitre = np.zeros_like(pts)
        if cur_p:
            ta, tb = cur_t[-1][-1].copy(), tan[0].copy()
            bis = ta + tb
            if bis @ bis > 1e-12:
                cos_half = float(np.linalg.norm(bis)) / 2.0
                cur_t[-1][-1] = bis / np.linalg.norm(bis)
                w = tb - ta
                if w @ w > 1e-24:
                    cur_m[-1][-1] = _unit(w) * (min(1.0 / cos_half, 4.0) - 1.0)
            pts, tan, mitre = pts[1:], tan[1:], mitre[1:]
        cur_p.append(pts)
        cur_t.append(tan)
        cur_m.append(mitre)
        if i == len(segs) - 1 or joints[i].continuity == "none":
            runs.append((np.concatenate(cur_p), np.concatenate(cur_t), np.concatenate(cur_m)))
            cur_p, cur_t, cur_m = [], [], []
    return runs


def polyline_tube(points, tangents, radius: float, segments: int = 16, caps: bool = True,
                  mitre=None, closed: bool = False):
    """Tube of ``radius`` around a sampled centre line.

    points, tangents : (s, 3) float (tangents unit, s >= 2); segments : vertices around.
    Returns (vertices (V, 3), faces (F, 3) int32, normals (V, 3) unit, uvs (V, 2)).

    Ring i is the circle  c_i + radius * (r + (r . m_i) m_i / |m_i|),
    r = cos(a) N_i + sin(a) B_i,  a = 2 pi j / segments, m_i = ``mitre[i]`` (default 0;
    see :func:`sample_chain`), with N_i from :func:`rotation_minimizing_frames` and
    B_i = T_i x N_i, so (N, B, T) is right-handed and the faces, counter-clockwise seen
    from outside, have outward normals.  Each ring has segments + 1 vertices (the first
    repeated with u = 1) so that uvs are continuous: u = j / segments around,
    v = arc length / total length along.  Caps (discs with normals -T_0 and +T_{s-1})
    have their own vertices (a hard edge) and planar uvs in [0, 1]^2.

    ``closed`` (the centre line ends where it starts): the frames are turned about the
    tangent by -phi s / S (s the arc length, S the total) where phi is the angle by which
    the transported last frame misses the first, so the tube closes without a twist seam
    (the minimal total twist, spread evenly), and no caps are drawn.
    """
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(tangents, dtype=np.float64)
    s = p.shape[0]
    if s < 2:
        raise ValueError("a tube needs at least 2 centre-line samples")
    if segments < 3:
        raise ValueError(f"segments must be >= 3, got {segments}")
    m = np.zeros((s, 3)) if mitre is None else np.asarray(mitre, dtype=np.float64)
    m_len = np.linalg.norm(m, axis=1, keepdims=True)
    m_dir = m / np.where(m_len > 0.0, m_len, 1.0)
    n = rotation_minimizing_frames(p, t)
    b = np.cross(t, n)
    if closed:
        phi = math.atan2(float(b[-1] @ n[0]), float(n[-1] @ n[0]))
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        turn = phi * arc / max(arc[-1], 1e-300)
        c, s_ = np.cos(turn)[:, None], np.sin(turn)[:, None]
        n, b = c * n + s_ * b, c * b - s_ * n
        caps = False
    a = 2.0 * np.pi * np.arange(segments + 1) / segments
    ca, sa = np.cos(a), np.sin(a)
    ca[-1], sa[-1] = 1.0, 0.0          # the seam ring is exactly the first one
    radial = ca[None, :, None] * n[:, None, :] + sa[None, :, None] * b[:, None, :]   # (s, j, 3)
    along = np.einsum("sjk,sk->sj", radial, m_dir)[:, :, None]
    verts = p[:, None, :] + radius * (radial + along * m[:, None, :])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    v = arc / arc[-1] if arc[-1] > 0 else np.linspace(0.0, 1.0, s)
    u = (np.arange(segments + 1) / segments)[None, :]
    uv = np.stack(np.broadcast_arrays(u, v[:, None]), -1)
    cols = segments + 1
    i, j = np.meshgrid(np.arange(s - 1), np.arange(segments), indexing="ij")
    q00 = i * cols + j
    q01 = q00 + 1
    q10 = q00 + cols
    q11 = q10 + 1
    # d(ring)/d(angle) x T is the outward radial direction for a right-handed (N, B, T)
    # (at angle 0: B x T = N), so each face steps around first, then along:
    # (q00, q01, q11) = (i, j), (i, j+1), (i+1, j+1)
    faces = np.concatenate([np.stack([q00, q01, q11], -1).reshape(-1, 3),
                            np.stack([q00, q11, q10], -1).reshape(-1, 3)])
    V = [verts.reshape(-1, 3)]
    N = [radial.reshape(-1, 3)]
    U = [uv.reshape(-1, 2)]
    F = [faces]
    count = s * cols
    if caps:
        for end, sign in ((0, -1.0), (s - 1, 1.0)):
            ring = verts[end, :segments]
            centre = p[end]
            cv = np.concatenate([centre[None], ring])
            cn = np.broadcast_to(sign * t[end], cv.shape)
            rim = 0.5 + 0.5 * np.stack([ca[:segments], sa[:segments]], -1)
            cuv = np.concatenate([[[0.5, 0.5]], rim])
            k = np.arange(segments)
            k1 = (k + 1) % segments
            if sign > 0:       # seen from +T the ring runs counter-clockwise with the angle
                cf = np.stack([np.zeros(segments, int), 1 + k, 1 + k1], -1)
            else:
                cf = np.stack([np.zeros(segments, int), 1 + k1, 1 + k], -1)
            V.append(cv)
            N.append(cn)
            U.append(cuv)
            F.append(cf + count)
            count += cv.shape[0]
    return (np.concatenate(V), np.ascontiguousarray(np.concatenate(F), dtype=np.int32),
            np.ascontiguousarray(np.concatenate(N)), np.concatenate(U))


def tube(segments_or_points, radius: float, segments: int = 16, samples: int = 32,
         caps: bool = True, tol: float = CONTINUITY_TOL):
    """Tube around one Bezier curve ((n+1, d) control points) or a chain (a list of them).

    ``samples`` intervals per Bezier segment along, ``segments`` vertices around.  A chain
    broken at a joint (class "none" at tolerance ``tol``) gives one tube per connected
    run; a run that ends where it starts (within ``tol`` of its size) is a closed tube
    (twist spread evenly, no caps); a run that is a single point (all control points
    equal) is left out.  Returns
    (vertices (V, 3), faces (F, 3) int32, normals (V, 3), uvs (V, 2)), as
    :func:`polyline_tube`; 2D control points lie in the plane z = 0.
    """
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    chain = segments_or_points
    if isinstance(chain, np.ndarray) and chain.ndim == 2:
        chain = [chain]
    parts = []
    for p, t, m in sample_chain(chain, samples, tol):
        scale = max(float(np.abs(p).max()), 1e-300)
        if float(np.ptp(p, axis=0).max()) <= 1e-12 * scale:
            continue                 # a run that is a single point has no tube
        size = float(np.ptp(p, axis=0).max())
        closed = p.shape[0] > 2 and float(np.linalg.norm(p[-1] - p[0])) <= tol * size
        if closed:       # one tangent at the closing point: the bisector, as at a joint
            bis = t[0] + t[-1]
            if bis @ bis > 1e-12:
                t = t.copy()
                t[0] = t[-1] = bis / np.linalg.norm(bis)
        parts.append(polyline_tube(p, t, radius, segments, caps, m, closed))
    return merge_meshes(parts)


def merge_meshes(parts):
    """Concatenate (vertices, faces, normals, uvs) tuples, offsetting the face indices."""
    V, F, N, U, off = [], [], [], [], 0
    for v, f, n, u in parts:
        V.append(v)
        F.append(np.asarray(f) + off)
        N.append(n)
        U.append(u)
        off += v.shape[0]
    if not V:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int32), np.zeros((0, 3)), np.zeros((0, 2))
    return (np.concatenate(V), np.ascontiguousarray(np.concatenate(F), dtype=np.int32),
            np.concatenate(N), np.concatenate(U))


# ---------------------------------------------------------------- curve objects

#: Face groups of :func:`curve_mesh`: the curve, its control polygon, then one group per
#: continuity class in CONTINUITY_CLASSES order (joint markers).
GROUP_CURVE, GROUP_CONTROL = 0, 1
GROUP_JOINT = {c: 2 + i for i, c in enumerate(CONTINUITY_CLASSES)}


def curve_mesh(segments, radius: float, sides: int = 16, samples: int = 32, caps: bool = True,
               control_radius: float | None = None, joint_radius: float | None = None,
               tol: float = CONTINUITY_TOL, sphere_segments: int = 16):
    """The triangles of a drawn chain: its tube, optionally its control polygon and joints.

    segments : list of (n_k+1, d) control points, d = 2 (plane z = 0) or 3.
    control_radius : draw each segment's control polygon as tubes of this radius with
    spheres of twice the radius at the control points (None: not drawn).
    joint_radius : draw a sphere of this radius at each joint, grouped by its continuity
    class (a broken joint, class "none", gets one at each of the two ends).
    Returns (vertices, faces, normals, uvs, group (F,) int32), group as GROUP_*.
    """
    from .primitives import sphere

    segs = [_pad3(_points(s)) for s in segments]
    parts, groups = [], []

    def add(mesh, g):
        parts.append(mesh)
        groups.append(np.full(mesh[1].shape[0], g, np.int32))

    def ball(c, r):
        m = sphere(radius=r, center=tuple(c), segments=sphere_segments)
        return m.positions, m.faces, m.normals, m.uvs

    add(tube(segs, radius, sides, samples, caps, tol), GROUP_CURVE)
    if control_radius is not None:
        for s in segs:
            tiny = 1e-12 * max(float(np.abs(s).max()), 1e-300)
            legs = [s[k:k + 2] for k in range(s.shape[0] - 1)
                    if np.linalg.norm(s[k + 1] - s[k]) > tiny]
            if legs:
                add(tube(legs, control_radius, max(6, sides // 2), 1, True), GROUP_CONTROL)
            for p in s:
                add(ball(p, 2.0 * control_radius), GROUP_CONTROL)
    if joint_radius is not None:
        for j in chain_continuity(segs, tol):
            ends = ([segs[j.index][-1], segs[j.index + 1][0]] if j.continuity == "none"
                    else [j.position])
            for p in ends:
                add(ball(p, joint_radius), GROUP_JOINT[j.continuity])
    v, f, n, uv = merge_meshes(parts)
    return v, f, n, uv, np.concatenate(groups)
